"""Independent global oracles for proxreg's projections.

Nothing here uses proxreg's normal form, engine or membership code: the oracles walk the set tree
themselves (leaves, ``Union``, ``Intersection``, ``Complement``) and read only the leaves' public
data (``Ball.center``/``radius``, ``Box.lo``/``hi``, ``Halfspace.a``/``b``, ``Polytope.A``/``b``,
``Ellipsoid.center``/``shape``, ``Quadratic.Q``/``q``/``c``).

* :func:`scip_project` builds the (non-convex) mixed-integer QCQP of the projection directly from
  the tree and solves it to global optimality with SCIP (spatial branch and bound).
* :func:`brute_force_distance` samples members of the set; the closest one is an upper bound on
  the true distance.
* :func:`gurobi_project` is the same formulation for Gurobi (benchmarks only).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

import proxreg as pr

__all__ = [
    "member_violation",
    "is_member",
    "tree_bounding_box",
    "sample_members",
    "brute_force_distance",
    "brute_force_point",
    "scip_project",
    "gurobi_project",
    "seed_example1",
    "seed_example2",
    "seed_experiment_set",
    "random_spd",
    "union_of_boxes",
    "union_of_balls",
    "box_minus_balls",
    "polytope_minus_ellipsoids",
    "outside_ellipsoid_and_box",
    "random_point",
]


# ---------------------------------------------------------------------------------------------
# Independent membership
# ---------------------------------------------------------------------------------------------
def _leaf_f(leaf, P):
    """A defining function of a leaf, ``<= 0`` inside; scaled to be roughly a distance."""
    if isinstance(leaf, pr.Box):
        return np.max(np.maximum(leaf.lo - P, P - leaf.hi), axis=-1)
    if isinstance(leaf, pr.Ball):
        return np.linalg.norm(P - leaf.center, axis=-1) - leaf.radius
    if isinstance(leaf, pr.Halfspace):
        return (P @ leaf.a - leaf.b) / np.linalg.norm(leaf.a)
    if isinstance(leaf, pr.Polytope):
        return np.max((P @ leaf.A.T - leaf.b) / np.linalg.norm(leaf.A, axis=1), axis=-1)
    if isinstance(leaf, pr.Ellipsoid):
        return _ellipsoid_signed(leaf, P)
    if isinstance(leaf, pr.Quadratic):
        f = np.einsum("mi,ij,mj->m", P, leaf.Q, P) + P @ leaf.q + leaf.c
        g = np.linalg.norm(2 * P @ leaf.Q + leaf.q, axis=-1)
        return f / np.maximum(g, 1.0)
    raise TypeError(f"oracle: unsupported leaf {type(leaf).__name__}")


def _ellipsoid_signed(leaf, P):
    # (r - 1) in the ellipsoid's own scale times the smallest semi-axis: a conservative distance
    D = P - leaf.center
    r = np.sqrt(np.maximum(np.einsum("mi,ij,mj->m", D, leaf.shape, D), 0.0))
    return (r - 1.0) / math.sqrt(np.linalg.eigvalsh(leaf.shape).max())


def member_violation(K, P) -> np.ndarray:
    """Signed violation of each row of ``P`` (``<= 0`` inside), computed from the tree."""
    P = np.atleast_2d(np.asarray(P, dtype=float))
    if isinstance(K, pr.Union):
        return np.min([member_violation(s, P) for s in K.sets], axis=0)
    if isinstance(K, pr.Intersection):
        return np.max([member_violation(s, P) for s in K.sets], axis=0)
    if isinstance(K, pr.Complement):
        return -_leaf_f(K.set, P)
    return _leaf_f(K, P)


def is_member(K, P, tol: float = 1e-7):
    """Whether each row of ``P`` is in ``K`` up to ``tol`` (independent of proxreg)."""
    return member_violation(K, P) <= tol


# ---------------------------------------------------------------------------------------------
# Bounding boxes from the tree
# ---------------------------------------------------------------------------------------------
def _leaf_box(leaf):
    n = leaf.dim
    inf = np.full(n, np.inf)
    if isinstance(leaf, pr.Box):
        return np.array(leaf.lo, float), np.array(leaf.hi, float)
    if isinstance(leaf, pr.Ball):
        return leaf.center - leaf.radius, leaf.center + leaf.radius
    if isinstance(leaf, pr.Ellipsoid):
        half = np.sqrt(np.diag(np.linalg.inv(leaf.shape)))
        return leaf.center - half, leaf.center + half
    if isinstance(leaf, pr.Halfspace):
        lo, hi = -inf.copy(), inf.copy()
        nz = np.flatnonzero(leaf.a)
        if nz.size == 1:
            i = nz[0]
            if leaf.a[i] > 0:
                hi[i] = leaf.b / leaf.a[i]
            else:
                lo[i] = leaf.b / leaf.a[i]
        return lo, hi
    if isinstance(leaf, pr.Polytope):
        from scipy.optimize import linprog

        lo, hi = -inf.copy(), inf.copy()
        for i in range(n):
            for sign in (1.0, -1.0):
                c = np.zeros(n)
                c[i] = sign
                r = linprog(c, A_ub=leaf.A, b_ub=leaf.b, bounds=(None, None), method="highs")
                if r.status == 0:
                    v = r.x[i]
                    if sign > 0:
                        lo[i] = v - 1e-6 * (1 + abs(v))
                    else:
                        hi[i] = v + 1e-6 * (1 + abs(v))
        return lo, hi
    if isinstance(leaf, pr.Quadratic):
        w = np.linalg.eigvalsh(leaf.Q)
        if w.min() <= 1e-12 * max(1.0, w.max()):
            return -inf.copy(), inf.copy()
        ctr = -0.5 * np.linalg.solve(leaf.Q, leaf.q)
        r2 = float(ctr @ leaf.Q @ ctr - leaf.c)
        half = np.sqrt(max(r2, 0.0) * np.diag(np.linalg.inv(leaf.Q)))
        return ctr - half, ctr + half
    raise TypeError(f"oracle: unsupported leaf {type(leaf).__name__}")


def tree_bounding_box(K):
    """A box containing ``K`` (entries may be infinite), from the tree."""
    n = K.dim
    if isinstance(K, pr.Union):
        bs = [tree_bounding_box(s) for s in K.sets]
        return np.min([b[0] for b in bs], axis=0), np.max([b[1] for b in bs], axis=0)
    if isinstance(K, pr.Intersection):
        bs = [tree_bounding_box(s) for s in K.sets]
        return np.max([b[0] for b in bs], axis=0), np.min([b[1] for b in bs], axis=0)
    if isinstance(K, pr.Complement):
        s = K.set
        if isinstance(s, pr.Halfspace):
            return _leaf_box(pr.Halfspace(-s.a, -s.b))
        return np.full(n, -np.inf), np.full(n, np.inf)
    return _leaf_box(K)


# ---------------------------------------------------------------------------------------------
# Sampling members (brute force upper bound)
# ---------------------------------------------------------------------------------------------
def _leaves(K):
    if isinstance(K, pr.Union | pr.Intersection):
        for s in K.sets:
            yield from _leaves(s)
    elif isinstance(K, pr.Complement):
        yield K.set
    else:
        yield K


def _unit(rng, m, n):
    U = rng.standard_normal((m, n))
    return U / np.linalg.norm(U, axis=1, keepdims=True)


def _boundary_points(leaf, x, rng, m):
    """Points on the boundary of a leaf: toward ``x`` and in random directions."""
    n = leaf.dim
    if isinstance(leaf, pr.Ball):
        d = x - leaf.center
        nd = np.linalg.norm(d)
        U = _unit(rng, m, n)
        if nd > 0:
            U = np.vstack([d / nd, U])
            # directions near the one toward x
            U = np.vstack([U, _unit(rng, m, n) * 0.1 + d / nd])
            U /= np.linalg.norm(U, axis=1, keepdims=True)
        return leaf.center + leaf.radius * U
    if isinstance(leaf, pr.Ellipsoid):
        w, V = np.linalg.eigh(leaf.shape)
        S = V @ np.diag(1 / np.sqrt(w)) @ V.T
        U = _unit(rng, m, n)
        z = np.linalg.solve(S, x - leaf.center)
        if np.linalg.norm(z) > 0:
            U = np.vstack([z / np.linalg.norm(z), U])
        return leaf.center + U @ S.T
    if isinstance(leaf, pr.Box):
        lo, hi = leaf.lo, leaf.hi
        base = np.clip(x, lo, hi)
        out = [base]
        for i in range(n):
            for v in (lo[i], hi[i]):
                if np.isfinite(v):
                    y = base.copy()
                    y[i] = v
                    out.append(y)
        flo = np.where(np.isfinite(lo), lo, x - 10)
        fhi = np.where(np.isfinite(hi), hi, x + 10)
        R = flo + rng.random((m, n)) * (fhi - flo)
        face = rng.integers(0, n, m)
        side = rng.random(m) < 0.5
        R[np.arange(m), face] = np.where(side, flo[face], fhi[face])
        return np.vstack([np.array(out), R])
    if isinstance(leaf, pr.Halfspace):
        a, b = leaf.a, leaf.b
        y0 = x - a * (a @ x - b) / (a @ a)
        T = rng.standard_normal((m, n)) * rng.exponential(1.0, (m, 1))
        T -= np.outer(T @ a, a) / (a @ a)
        return np.vstack([y0, y0 + T])
    if isinstance(leaf, pr.Polytope):
        return np.vstack([_boundary_points(pr.Halfspace(leaf.A[i], leaf.b[i]), x, rng,
                                           max(4, m // leaf.A.shape[0]))
                          for i in range(leaf.A.shape[0])])
    if isinstance(leaf, pr.Quadratic):
        Q, q, c = leaf.Q, leaf.q, leaf.c
        p = -0.5 * np.linalg.lstsq(Q, q, rcond=None)[0]
        fp = float(p @ Q @ p + q @ p + c)
        if fp >= 0:
            return np.zeros((0, n))
        D = np.vstack([x - p, _unit(rng, m, n)])
        out = []
        for d in D:
            A2 = float(d @ Q @ d)
            B1 = float(2 * p @ Q @ d + q @ d)
            if A2 > 1e-14:
                t = (-B1 + math.sqrt(B1 * B1 - 4 * A2 * fp)) / (2 * A2)
                out.append(p + t * d)
        # slide along the null space of Q toward x
        w, V = np.linalg.eigh(Q)
        N = V[:, w <= 1e-12 * max(1.0, w.max())]
        out = np.array(out).reshape(-1, n)
        if N.shape[1] and out.size:
            out = out + ((x - out) @ N) @ N.T
        return out
    raise TypeError(f"oracle: unsupported leaf {type(leaf).__name__}")


def sample_members(K, x, rng, n_samples: int = 2000, radius: float | None = None,
                   tol: float = 1e-9) -> np.ndarray:
    """Sampled members of ``K``: leaf boundary points and rejection samples near ``x``."""
    x = np.asarray(x, dtype=float)
    n = K.dim
    cands = [x.reshape(1, n)]
    leaves = list(_leaves(K))
    per = max(8, n_samples // (2 * max(1, len(leaves))))
    for leaf in leaves:
        cands.append(_boundary_points(leaf, x, rng, per))
    lo, hi = tree_bounding_box(K)
    R = radius if radius is not None else 2.0 + 2.0 * float(np.abs(x).max())
    slo = np.where(np.isfinite(lo), np.maximum(lo, x - R), x - R)
    shi = np.where(np.isfinite(hi), np.minimum(hi, x + R), x + R)
    shi = np.maximum(shi, slo)
    cands.append(slo + rng.random((n_samples, n)) * (shi - slo))
    # gaussian cloud around x at several scales
    for s in (0.1, 0.5, 2.0):
        cands.append(x + s * rng.standard_normal((n_samples // 4, n)))
    C = np.vstack(cands)
    return C[is_member(K, C, tol)]


def brute_force_point(K, x, rng, n_samples: int = 2000, metric=None):
    """The closest sampled member of ``K`` and its distance (``(None, inf)`` if none found)."""
    x = np.asarray(x, dtype=float)
    M = sample_members(K, x, rng, n_samples)
    if M.shape[0] == 0:
        return None, math.inf
    D = M - x
    d2 = np.einsum("mi,ij,mj->m", D, metric, D) if metric is not None else np.sum(D * D, 1)
    i = int(np.argmin(d2))
    return M[i], float(math.sqrt(max(d2[i], 0.0)))


def brute_force_distance(K, x, rng, n_samples: int = 2000, metric=None) -> float:
    """Upper bound on ``dist(x, K)``: the distance to the closest sampled member."""
    return brute_force_point(K, x, rng, n_samples, metric)[1]


# ---------------------------------------------------------------------------------------------
# The MIQCQP formulation, written for a generic modelling layer
# ---------------------------------------------------------------------------------------------
class _Builder:
    """Builds ``min (y-x)ᵀG(y-x)  s.t.  y ∈ K`` from the tree.

    Each conditional constraint "leaf holds when binary ``z`` is 1" is written with an auxiliary
    variable ``t`` bounded by the leaf's function (``t >= f(y)`` for a leaf, ``t <= f(y)`` for its
    complement, both valid unconditionally) plus an indicator ``z = 1 → t <= 0`` (resp.
    ``t >= 0``). A union gets one binary per member, summing to its parent's indicator.
    """

    def __init__(self, api, x, ylo, yhi):
        self.api = api
        self.x = x
        self.ylo, self.yhi = ylo, yhi
        self.y = api.vars(ylo, yhi)

    def fbounds(self, Q, q, c):
        """Bounds of ``yᵀQy + qᵀy + c`` over the y-box (interval arithmetic)."""
        lo, hi = self.ylo, self.yhi
        lin_lo = float(np.sum(np.minimum(q * lo, q * hi)))
        lin_hi = float(np.sum(np.maximum(q * lo, q * hi)))
        mag = np.maximum(np.abs(lo), np.abs(hi))
        quad_hi = float(mag @ np.abs(Q) @ mag)
        return c + lin_lo, c + quad_hi + lin_hi  # yᵀQy >= 0 since Q is PSD

    def lin(self, a, b, z, sense):
        """``a·y <= b`` (sense +1) or ``a·y >= b`` (sense -1), conditional on ``z``."""
        lo, hi = self.ylo, self.yhi
        amin = float(np.sum(np.minimum(a * lo, a * hi)))
        amax = float(np.sum(np.maximum(a * lo, a * hi)))
        if sense > 0 and amax <= b:
            return
        if sense < 0 and amin >= b:
            return
        if z is None:
            self.api.lin(a, self.y, b, sense)
        else:
            self.api.ind_lin(a, self.y, b, sense, z, amin, amax)

    def quad(self, Q, q, c, z, sense):
        """``f(y) <= 0`` (sense +1) or ``f(y) >= 0`` (sense -1), conditional on ``z``."""
        flo, fhi = self.fbounds(Q, q, c)
        if sense > 0 and fhi <= 0:
            return
        if sense < 0 and flo >= 0:
            return
        if z is None:
            self.api.quad(Q, q, c, self.y, sense, None, flo, fhi)
        else:
            self.api.quad(Q, q, c, self.y, sense, z, flo, fhi)

    def leaf(self, s, z, comp: bool):
        sense = -1 if comp else 1
        if isinstance(s, pr.Halfspace):
            self.lin(np.asarray(s.a), float(s.b), z, sense)
        elif isinstance(s, pr.Box | pr.Polytope):
            if isinstance(s, pr.Box):
                rows = []
                for i in range(s.dim):
                    e = np.zeros(s.dim)
                    e[i] = 1.0
                    if np.isfinite(s.hi[i]):
                        rows.append((e, float(s.hi[i])))
                    if np.isfinite(s.lo[i]):
                        rows.append((-e, float(-s.lo[i])))
            else:
                rows = [(np.asarray(s.A[i]), float(s.b[i])) for i in range(s.A.shape[0])]
            if not comp:
                for a, b in rows:
                    self.lin(a, b, z, 1)
            else:  # closure of the complement: some row reversed
                zs = self.api.binaries(len(rows))
                self.api.sum_eq(zs, z)
                for (a, b), zi in zip(rows, zs, strict=True):
                    self.lin(a, b, zi, -1)
        elif isinstance(s, pr.Ball):
            n = s.dim
            c = np.asarray(s.center)
            self.quad(np.eye(n), -2 * c, float(c @ c - s.radius**2), z, sense)
        elif isinstance(s, pr.Ellipsoid):
            P, c = np.asarray(s.shape), np.asarray(s.center)
            self.quad(P, -2 * P @ c, float(c @ P @ c - 1.0), z, sense)
        elif isinstance(s, pr.Quadratic):
            self.quad(np.asarray(s.Q), np.asarray(s.q), float(s.c), z, sense)
        else:
            raise TypeError(f"oracle: unsupported leaf {type(s).__name__}")

    def walk(self, K, z):
        if isinstance(K, pr.Union):
            zs = self.api.binaries(len(K.sets))
            self.api.sum_eq(zs, z)
            for s, zi in zip(K.sets, zs, strict=True):
                self.walk(s, zi)
        elif isinstance(K, pr.Intersection):
            for s in K.sets:
                self.walk(s, z)
        elif isinstance(K, pr.Complement):
            self.leaf(K.set, z, True)
        else:
            self.leaf(K, z, False)


def _search_box(K, x, metric, ub_point):
    """Bounds for y: the tree's bounding box ∩ the ball around x through a known member."""
    n = K.dim
    lo, hi = tree_bounding_box(K)
    if ub_point is not None:
        D = ub_point - x
        R = float(math.sqrt(D @ (metric if metric is not None else np.eye(n)) @ D))
        R = R * (1 + 1e-6) + 1e-6
        if metric is not None:
            half = R * np.sqrt(np.diag(np.linalg.inv(metric)))
        else:
            half = np.full(n, R)
        lo, hi = np.maximum(lo, x - half), np.minimum(hi, x + half)
    big = 1e3 * (1 + float(np.abs(x).max()))
    lo = np.where(np.isfinite(lo), lo, x - big)
    hi = np.where(np.isfinite(hi), hi, x + big)
    return lo, hi


class _ScipAPI:
    def __init__(self, model):
        self.m = model
        self.k = 0

    def _name(self, p):
        self.k += 1
        return f"{p}{self.k}"

    def vars(self, lo, hi):
        return [self.m.addVar(self._name("y"), lb=float(a), ub=float(b))
                for a, b in zip(lo, hi, strict=True)]

    def binaries(self, k):
        return [self.m.addVar(self._name("z"), vtype="B") for _ in range(k)]

    def sum_eq(self, zs, z):
        from pyscipopt import quicksum

        self.m.addCons(quicksum(zs) == (1 if z is None else z))

    def _expr(self, a, y):
        from pyscipopt import quicksum

        return quicksum(float(a[i]) * y[i] for i in range(len(y)) if a[i] != 0)

    def lin(self, a, y, b, sense):
        e = self._expr(a, y)
        self.m.addCons(e <= b if sense > 0 else e >= b)

    def ind_lin(self, a, y, b, sense, z, amin, amax):
        # z = 1  →  a·y <= b   written as  (-a)·y >= -b  for sense < 0
        from pyscipopt import quicksum

        aa = a if sense > 0 else -a
        bb = b if sense > 0 else -b
        self.m.addConsIndicator(quicksum(float(aa[i]) * y[i] for i in range(len(y))
                                         if aa[i] != 0) <= bb, binvar=z)

    def quad(self, Q, q, c, y, sense, z, flo, fhi):
        from pyscipopt import quicksum

        n = len(y)
        terms = [float(Q[i, j]) * y[i] * y[j] for i in range(n) for j in range(n) if Q[i, j] != 0]
        f = quicksum(terms) + quicksum(float(q[i]) * y[i] for i in range(n) if q[i] != 0) + c
        if z is None:
            self.m.addCons(f <= 0 if sense > 0 else f >= 0)
            return
        t = self.m.addVar(self._name("t"), lb=float(flo), ub=float(fhi))
        if sense > 0:
            self.m.addCons(t >= f)
            self.m.addConsIndicator(t <= 0, binvar=z)
        else:
            self.m.addCons(t <= f)
            self.m.addConsIndicator(-t <= 0, binvar=z)


def scip_project(K, x, *, metric=None, time_limit: float = 60, gap: float = 1e-9,
                 ub_point=None, rng=None, threads: int = 1):
    """Globally optimal projection of ``x`` onto ``K`` by SCIP, formulated from the set tree.

    Parameters
    ----------
    K : proxreg set
    x : (n,) point
    metric : (n, n) SPD matrix or None
        Minimise ``(y - x)ᵀG(y - x)`` instead of ``‖y - x‖²``.
    time_limit, gap : SCIP's time limit (s) and relative gap.
    ub_point : a known member of ``K`` (bounds the search box); found by sampling if None.

    Returns
    -------
    (y, distance, status) : the optimal point (None if infeasible), ``‖y - x‖`` (in the metric;
        ``inf`` if infeasible) and SCIP's status string ("optimal", "infeasible", "timelimit", ...).
    """
    x = np.asarray(x, dtype=float)
    G = None if metric is None else np.asarray(metric, dtype=float)
    if ub_point is None:
        rng = np.random.default_rng(0) if rng is None else rng
        ub_point, _ = brute_force_point(K, x, rng, 1000, G)
    lo, hi = _search_box(K, x, G, ub_point)
    if np.any(lo > hi):  # the tree's box is empty or misses the ball: nothing closer
        if ub_point is None:
            return None, math.inf, "infeasible"
        lo, hi = _search_box(K, x, G, None)
    if is_member(K, x[None], 0.0)[0]:
        return x.copy(), 0.0, "optimal"
    last_exc = None
    for feastol in (1e-9, 1e-8, 1e-7):  # SCIP can abort on LP trouble at the tightest setting
        try:
            return _scip_solve(K, x, G, lo, hi, time_limit, gap, threads, feastol, ub_point)
        except Exception as exc:  # noqa: BLE001 - SCIP raises a bare Exception on LP errors
            last_exc = exc
    raise RuntimeError(f"SCIP failed at every tolerance: {last_exc}")


def _scip_solve(K, x, G, lo, hi, time_limit, gap, threads, feastol, ub_point):
    from pyscipopt import Model, quicksum

    n = x.size
    m = Model()
    m.hideOutput()
    m.setParam("numerics/feastol", feastol)
    m.setParam("limits/gap", gap)
    m.setParam("limits/absgap", 1e-10)
    m.setParam("limits/time", float(time_limit))
    m.setParam("timing/clocktype", 1)  # CPU seconds: the limit does not depend on the load
    m.setParam("parallel/maxnthreads", threads)
    api = _ScipAPI(m)
    b = _Builder(api, x, lo, hi)
    b.walk(K, None)
    y = b.y
    # minimise the distance itself (a second-order cone), not its square: an absolute gap on the
    # square would become a large error on the distance near 0
    s = m.addVar("s", lb=0.0)
    if G is None:
        D = [y[i] - float(x[i]) for i in range(n)]
    else:
        C = np.linalg.cholesky(G).T  # G = CᵀC, ‖C(y - x)‖² = (y-x)ᵀG(y-x)
        D = [quicksum(float(C[i, j]) * y[j] for j in range(n) if C[i, j] != 0)
             - float(C[i] @ x) for i in range(n)]
    m.addCons(s * s >= quicksum(D[i] * D[i] for i in range(n)))
    m.setObjective(s, "minimize")
    m.optimize()
    status = m.getStatus()
    if m.getNSols() == 0:
        if status == "infeasible" and ub_point is not None:
            status = "inconsistent"  # a sampled member exists: the search box was wrong
        return None, math.inf, status
    sol = m.getBestSol()
    yv = np.array([sol[v] for v in y])
    d = yv - x
    dist = float(math.sqrt(d @ (G if G is not None else np.eye(n)) @ d))
    return yv, dist, status


class _GurobiAPI:
    def __init__(self, model):
        import gurobipy as gp

        self.gp = gp
        self.m = model

    def vars(self, lo, hi):
        return [self.m.addVar(lb=float(a), ub=float(b)) for a, b in zip(lo, hi, strict=True)]

    def binaries(self, k):
        return [self.m.addVar(vtype="B") for _ in range(k)]

    def sum_eq(self, zs, z):
        self.m.addConstr(self.gp.quicksum(zs) == (1 if z is None else z))

    def lin(self, a, y, b, sense):
        e = self.gp.quicksum(float(a[i]) * y[i] for i in range(len(y)) if a[i] != 0)
        self.m.addConstr(e <= b if sense > 0 else e >= b)

    def ind_lin(self, a, y, b, sense, z, amin, amax):
        aa = a if sense > 0 else -a
        bb = b if sense > 0 else -b
        e = self.gp.quicksum(float(aa[i]) * y[i] for i in range(len(y)) if aa[i] != 0)
        self.m.addGenConstrIndicator(z, True, e <= bb)

    def quad(self, Q, q, c, y, sense, z, flo, fhi):
        gp = self.gp
        n = len(y)
        f = gp.QuadExpr()
        for i in range(n):
            for j in range(n):
                if Q[i, j] != 0:
                    f += float(Q[i, j]) * y[i] * y[j]
        f += gp.quicksum(float(q[i]) * y[i] for i in range(n) if q[i] != 0) + c
        if z is None:
            self.m.addQConstr(f <= 0 if sense > 0 else f >= 0)
            return
        t = self.m.addVar(lb=float(flo), ub=float(fhi))
        if sense > 0:
            self.m.addQConstr(t >= f)
            self.m.addGenConstrIndicator(z, True, t <= 0)
        else:
            self.m.addQConstr(t <= f)
            self.m.addGenConstrIndicator(z, True, -t <= 0)


def gurobi_project(K, x, *, metric=None, time_limit: float = 60, gap: float = 1e-9,
                   ub_point=None, rng=None):
    """The formulation of :func:`scip_project` solved by Gurobi (``NonConvex=2``).

    Raises ``ImportError`` if gurobipy is missing and ``gurobipy.GurobiError`` when the model is
    too large for the size-limited licence.
    """
    import gurobipy as gp

    x = np.asarray(x, dtype=float)
    n = x.size
    G = None if metric is None else np.asarray(metric, dtype=float)
    if ub_point is None:
        rng = np.random.default_rng(0) if rng is None else rng
        ub_point, _ = brute_force_point(K, x, rng, 1000, G)
    lo, hi = _search_box(K, x, G, ub_point)
    if np.any(lo > hi):
        lo, hi = _search_box(K, x, G, None)
    env = gp.Env(empty=True)
    env.setParam("OutputFlag", 0)
    env.start()
    m = gp.Model(env=env)
    m.Params.NonConvex = 2
    m.Params.FeasibilityTol = 1e-9
    m.Params.IntFeasTol = 1e-9
    m.Params.MIPGap = gap
    m.Params.MIPGapAbs = 1e-12
    m.Params.TimeLimit = float(time_limit)
    m.Params.Threads = 1
    api = _GurobiAPI(m)
    b = _Builder(api, x, lo, hi)
    b.walk(K, None)
    y = b.y
    Gm = np.eye(n) if G is None else G
    obj = gp.QuadExpr()
    for i in range(n):
        for j in range(n):
            if Gm[i, j] != 0:
                obj += float(Gm[i, j]) * (y[i] - float(x[i])) * (y[j] - float(x[j]))
    m.setObjective(obj, gp.GRB.MINIMIZE)
    m.optimize()
    codes = {gp.GRB.OPTIMAL: "optimal", gp.GRB.INFEASIBLE: "infeasible",
             gp.GRB.TIME_LIMIT: "timelimit"}
    status = codes.get(m.Status, f"status{m.Status}")
    if m.SolCount == 0:
        return None, math.inf, status
    yv = np.array([v.X for v in y])
    d = yv - x
    return yv, float(math.sqrt(d @ Gm @ d)), status


# ---------------------------------------------------------------------------------------------
# The seed paper's sets
# ---------------------------------------------------------------------------------------------

def exact_unconstrained_min(H, f, c):
    """Return ``c - ½ fᵀH⁻¹f`` in exact rational arithmetic (``H``: lists of ``Fraction``, SPD).

    The minimum over ``y`` of ``½ yᵀHy - fᵀy + c``, by Gaussian elimination on ``[H | f]``; the
    reference value of a Lagrangian's dual function in the exact-rational tests.
    """
    from fractions import Fraction

    n = len(f)
    M = [list(H[i]) + [f[i]] for i in range(n)]
    for col in range(n):
        piv = next(r for r in range(col, n) if M[r][col] != 0)
        M[col], M[piv] = M[piv], M[col]
        for r in range(n):
            if r != col and M[r][col] != 0:
                t = M[r][col] / M[col][col]
                M[r] = [a - t * bcol for a, bcol in zip(M[r], M[col], strict=True)]
    v = [M[i][n] / M[i][i] for i in range(n)]
    return c - Fraction(1, 2) * sum(fi * vi for fi, vi in zip(f, v, strict=True))

def seed_example1():
    """Example 1: ``{x² + (y - 2)² >= 4, -2 <= x <= 2, y >= -2}``."""
    return pr.Complement(pr.Ball([0.0, 2.0], 2.0)) & pr.Box([-2.0, -2.0], [2.0, np.inf])


def seed_example2():
    """Example 2: the square with corners (0,1),(2,1),(2,3),(0,3) ∪ the diamond centred at (4,2)."""
    A = pr.Box([0.0, 1.0], [2.0, 3.0])
    B = pr.Polytope([[1, 1], [1, -1], [-1, 1], [-1, -1]], [7.0, 3.0, -1.0, -5.0])
    return A | B


def seed_experiment_set(n: int, k: float = 1.0):
    """``{‖θ‖² >= k} ∩ {θ₁² + … + θ_{n-1}² <= k} ∩ {θ_n >= -√k}``."""
    Q = np.diag([1.0] * (n - 1) + [0.0])
    e = np.zeros(n)
    e[-1] = -1.0
    return (pr.Complement(pr.Ball(np.zeros(n), math.sqrt(k))) & pr.Quadratic(Q, c=-k)
            & pr.Halfspace(e, math.sqrt(k)))


# ---------------------------------------------------------------------------------------------
# Random instance families (shared by tests and benchmarks)
# ---------------------------------------------------------------------------------------------
def random_spd(rng, n, lo=0.3, hi=3.0):
    """A random SPD matrix with eigenvalues in ``[lo, hi]``."""
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return (V * rng.uniform(lo, hi, n)) @ V.T


def rotated_spd(rng, n, semi_lo, semi_hi):
    """Shape of a randomly rotated ellipsoid with semi-axes in ``[semi_lo, semi_hi]``."""
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    semi = rng.uniform(semi_lo, semi_hi, n)
    return (V / semi**2) @ V.T


def enclosing_ellipsoids(rng, n, k, outer=None, balls=False):
    """``outer`` (default ``[-3, 3]^n``) minus ``k`` rotated ellipsoids around the point ``x``.

    The first hole is centred at ``x``, the others within 0.2–0.6 of it (semi-axes 0.25–0.8),
    so ``x`` must leave through the boundary of their union. ``balls=True`` makes every other
    hole a ball. Returns ``(K, x)``.
    """
    x = rng.uniform(-0.3, 0.3, n)
    K = pr.Box(-3.0 * np.ones(n), 3.0 * np.ones(n)) if outer is None else outer
    for i in range(k):
        u = rng.standard_normal(n)
        u /= np.linalg.norm(u)
        c = x + (0.0 if i == 0 else rng.uniform(0.2, 0.6)) * u
        if balls and i % 2:
            K = K - pr.Ball(c, rng.uniform(0.3, 0.7))
        else:
            K = K - pr.Ellipsoid(c, rotated_spd(rng, n, 0.25, 0.8))
    return K, x


def union_of_boxes(rng, n, m=3):
    """``m`` random boxes in ``[-3, 3]^n``."""
    boxes = []
    for _ in range(m):
        c = rng.uniform(-2, 2, n)
        w = rng.uniform(0.2, 1.0, n)
        boxes.append(pr.Box(c - w, c + w))
    return pr.Union(*boxes)


def union_of_balls(rng, n, m=3):
    """``m`` random balls."""
    return pr.Union(*[pr.Ball(rng.uniform(-2, 2, n), rng.uniform(0.3, 1.2)) for _ in range(m)])


def box_minus_balls(rng, n, m=2):
    """``[-1.5, 1.5]^n`` minus ``m`` balls centred inside it."""
    K = pr.Box(-1.5 * np.ones(n), 1.5 * np.ones(n))
    for _ in range(m):
        K = K - pr.Ball(rng.uniform(-1, 1, n), rng.uniform(0.3, 0.9))
    return K


def polytope_minus_ellipsoids(rng, n, m=2, rows=None):
    """A random polytope around the origin minus ``m`` ellipsoids."""
    rows = 2 * n + 2 if rows is None else rows
    A = rng.standard_normal((rows, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    b = rng.uniform(1.0, 2.0, rows)
    K = pr.Polytope(A, b)
    for _ in range(m):
        K = K - pr.Ellipsoid(rng.uniform(-0.6, 0.6, n), random_spd(rng, n, 1.5, 8.0))
    return K


def outside_ellipsoid_and_box(rng, n):
    """The closure of the outside of an ellipsoid, inside a box."""
    E = pr.Ellipsoid(rng.uniform(-0.3, 0.3, n), random_spd(rng, n, 0.8, 4.0))
    return pr.Complement(E) & pr.Box(-2 * np.ones(n), 2 * np.ones(n))


def random_point(rng, n, scale=2.0):
    """A point in ``[-scale, scale]^n``."""
    return rng.uniform(-scale, scale, n)


def grid_brute_force(K, B0, holes, x, metric=None):
    """min over the product grid {x_j, faces of every box on axis j} of the members (oracle)."""
    n = x.size
    axes = []
    for j in range(n):
        v = {float(x[j])}
        for b in [B0, *holes]:
            for t in (b.lo[j], b.hi[j]):
                if np.isfinite(t):
                    v.add(float(t))
        axes.append(sorted(v))
    P = np.array(list(itertools.product(*axes)))
    P = P[is_member(K, P, 0.0)]
    D = P - x
    G = np.eye(n) if metric is None else metric
    d = np.sqrt(np.einsum("ij,jk,ik->i", D, G, D))
    return float(d.min()) if d.size else np.inf


def fresh_set(K):
    """``K`` with its compiled tree and frame forgotten (the next call compiles it again)."""
    K.__dict__.pop("_active_compiled", None)
    K.__dict__.pop("_frame_cache", None)
    return K


def load_case(name):
    """``(K, x)`` of a JSON case ``{"set": ..., "x": ...}`` in ``tests/data``."""
    import json
    from pathlib import Path

    d = json.loads((Path(__file__).parent / "data" / name).read_text())
    return pr.from_dict(d["set"]), np.array(d["x"])
