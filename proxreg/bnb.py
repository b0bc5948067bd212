"""Branch and bound for ``min ‖y - x‖_W  s.t.  y ∈ ∪ pieces`` (the seed paper's Algorithm 3).

No public API lives here; :func:`proxreg.project` drives it.

Every lower bound is computed by proxreg itself from the dual function of a convex relaxation,
evaluated at whatever multipliers the backend returned (projected onto the dual cone). Weak
duality makes that number a valid bound however inaccurate the backend was, so a bad backend
answer can weaken a bound but never prune the true answer. Infeasibility is accepted only through
a Farkas ray that proxreg evaluates itself; anything else is "unknown".
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .backends import FALLBACK_ORDER, QPStatus, available_backends, get_backend
from .result import ProjectionResult, Status
from .sets.ball import Ball

__all__: list[str] = []

_MAX_CUT_ROUNDS = 60
_ROOT_MU = (2, 20)  # (coordinate passes, bisection steps) of the multiplier search at the root
_NODE_MU = (1, 4)  # ... and at every other node, warm-started from the parent
_SDP_DEPTH, _SDP_MAX, _SDP_MISSES = 4, 16, 3  # nodes this shallow ask the Shor SDP for
# multipliers, at most _SDP_MAX times per projection (a few ms each through cvxpy), and below
# the root only until _SDP_MISSES calls in a row failed to close 5 % of the gap
_CCP_DEPTH, _CCP_EVERY = 3, 8  # inner approximation at every node this shallow, else 1 in 8
_CCP_ROOT = 30  # inner-approximation rounds from each root start (stops when converged)
_SWITCH_ROUND = 4  # cut rounds before a single curved leaf switches to its multiplier root
_MAX_POOL = 200


@dataclass
class Options:
    """Validated options of one projection."""

    backend: str
    W: np.ndarray | None
    abs_gap: float
    rel_gap: float
    min_box: float
    max_nodes: int
    time_limit: float | None
    feas_tol: float
    callback: object = None
    backend_options: dict = field(default_factory=dict)


@dataclass
class _Convex:
    """Result of a convex node problem."""

    status: str  # "ok", "infeasible", "unknown"
    y: np.ndarray | None
    bound: float  # lower bound on ½‖y - x‖²_W over the problem's feasible set (may be -inf)
    exact: bool = True  # y satisfies every curved leaf (cut loop converged)


@dataclass(order=True)
class _Node:
    bound: float  # lower bound on the distance
    seq: int
    piece: int = field(compare=False)
    boxes: list = field(compare=False)
    depth: int = field(compare=False, default=0)
    mu: np.ndarray | None = field(compare=False, default=None)


class _Metric:
    """½(y - x)ᵀW(y - x) and its pieces, with W = I by default."""

    def __init__(self, x: np.ndarray, W: np.ndarray | None):
        n = x.size
        self.x = x
        self.identity = W is None
        self.W = np.eye(n) if W is None else W
        self.Winv = np.eye(n) if W is None else np.linalg.inv(W)
        self.objective = _Objective(self.W, x, Winv=self.Winv, cond=1.0 if W is None else None)

    def dist(self, y: np.ndarray) -> float:
        d = y - self.x
        return math.sqrt(max(float(d @ self.W @ d), 0.0))



def _to_dist(q: float) -> float:
    """Turn a lower bound on ½d² into one on the distance d.

    The bound functions already carry the rounding margin; this only guards the square root.
    """
    if q == math.inf:
        return math.inf
    q = q * (1.0 - 1e-15)
    return math.sqrt(2.0 * q) if q > 0 else 0.0


class _Objective:
    """A strictly convex quadratic ``½(y - x)ᵀW(y - x) + Σ μ_i (yᵀQ_i y + q_iᵀy + c_i)``.

    It is kept by its parts, so that its value and gradient are computed without cancellation.

    The metric objective has no extra terms; Lagrangians add ``-μ_j g_j`` for reverse
    constraints and ``+μ q`` for a curved leaf. Bounds are evaluated at a primal point (the QP's
    answer), where every term is of the size of the answer: neither ``½xᵀWx`` nor a far-away
    unconstrained minimiser (when ``H`` is nearly singular) enters them.
    """

    __slots__ = ("W", "x", "quads", "H", "Hinv", "f", "err")

    def __init__(self, W, x, Winv=None, quads=(), cond=None):
        self.W, self.x, self.quads = W, x, tuple(quads)
        H = W.copy() if self.quads else W
        for mu, Q, _, _ in self.quads:
            H = H + 2.0 * mu * Q
        self.H = H
        self.Hinv = Winv if (Winv is not None and not self.quads) else np.linalg.inv(H)
        self.f = self.grad(np.zeros_like(x))  # the QP's linear term: H y + f is the gradient
        # relative rounding error of quantities computed with H⁻¹: a few ulps times cond(H),
        # which is large when a multiplier nears its limit
        if cond is None:
            w = np.linalg.eigvalsh(0.5 * (H + H.T))
            cond = float(w[-1] / w[0]) if w[0] > 0 else math.inf
        self.err = 1e-14 + 64.0 * np.finfo(float).eps * cond

    def value_scale(self, y):
        """Return the objective at ``y`` and the sum of the magnitudes of its parts."""
        d = y - self.x
        parts = [0.5 * float(d @ self.W @ d)]
        for mu, Q, q, cq in self.quads:
            parts.append(mu * (float(y @ Q @ y) + float(q @ y) + cq))
        return float(sum(parts)), float(sum(abs(t) for t in parts))

    def value(self, y) -> float:
        """Evaluate the objective at ``y``."""
        return self.value_scale(y)[0]

    def grad(self, y):
        """Return the gradient at ``y``."""
        g = self.W @ (y - self.x)
        for mu, Q, q, _ in self.quads:
            g = g + mu * (2.0 * (Q @ y) + q)
        return g

    def plus_quadratic(self, mu: float, Q, q, cq) -> _Objective:
        """``self + μ·(yᵀQy + qᵀy + cq)`` (Hessian ``H + 2μQ``, which must stay definite)."""
        return _Objective(self.W, self.x, quads=self.quads + ((mu, Q, q, cq),))


def dual_bound(obj: _Objective, G, h, A, b, lam, nu, y0=None) -> float:
    """Evaluate the dual function at ``(max(lam, 0), nu)``: a valid lower bound on ``obj``.

    For a quadratic Lagrangian ``L`` and any point ``y0``, ``min L = L(y0) - ½rᵀH⁻¹r`` with
    ``r = ∇L(y0)``. Taken at the QP's answer, ``r`` is the (small) KKT residual.
    """
    if not (np.isfinite(lam).all() and np.isfinite(nu).all()):
        lam = np.nan_to_num(lam, nan=0.0, posinf=0.0, neginf=0.0)
        nu = np.nan_to_num(nu, nan=0.0, posinf=0.0, neginf=0.0)
    lam = np.maximum(lam, 0.0)
    if y0 is None or not np.all(np.isfinite(y0)):
        y0 = obj.x
    v0, scale = obj.value_scale(y0)
    t1 = float(lam @ (G @ y0 - h))
    t2 = float(nu @ (A @ y0 - b))
    r = obj.grad(y0) + G.T @ lam + A.T @ nu
    corr = 0.5 * float(r @ obj.Hinv @ r)
    q = v0 + t1 + t2 - corr
    # rounding margin: relative to the magnitudes that cancel, and cond(H)-scaled for H⁻¹
    return q - 1e-13 * (scale + abs(t1) + abs(t2)) - obj.err * abs(corr)


def ray_bound(obj: _Objective, G, h, A, b, lam, nu) -> float:
    """Best dual value along a (possibly approximate) Farkas ray ``(lam, nu)``."""
    if lam is None:
        return -math.inf
    lam = np.maximum(np.nan_to_num(lam), 0.0)
    nu = np.nan_to_num(nu) if nu is not None else np.zeros(A.shape[0])
    y0 = obj.x
    v0, scale = obj.value_scale(y0)
    g0 = obj.grad(y0)
    sv = G.T @ lam + A.T @ nu
    beta = float(lam @ (G @ y0 - h) + nu @ (A @ y0 - b))
    alpha = float(sv @ obj.Hinv @ sv)
    gamma = float(sv @ obj.Hinv @ g0)
    if beta - gamma <= 0:
        return -math.inf
    if alpha <= 1e-300:
        return math.inf
    base = v0 - 0.5 * float(g0 @ obj.Hinv @ g0)
    gain = (beta - gamma) ** 2 / (2.0 * alpha)
    return base + gain - 1e-13 * scale - obj.err * (abs(base - v0) + 2.0 * gain)


def _farkas_lp(G, h, A, b):
    """Find a Farkas ray by linear programming (HiGHS).

    The ray satisfies ``lam >= 0, Gᵀlam + Aᵀnu = 0, hᵀlam + bᵀnu = -1``.

    Used only when the QP backends disagree or fail on an infeasible node; the ray is then checked
    by :func:`ray_bound` like any other.
    """
    from scipy.optimize import linprog

    m, p = G.shape[0], A.shape[0]
    n = G.shape[1]
    Aeq = np.vstack([np.hstack([G.T, A.T]), np.concatenate([h, b])[None, :]])
    beq = np.concatenate([np.zeros(n), [-1.0]])
    bounds = [(0, None)] * m + [(None, None)] * p
    try:
        res = linprog(np.zeros(m + p), A_eq=Aeq, b_eq=beq, bounds=bounds, method="highs")
    except Exception:  # noqa: BLE001 - a failed LP is no certificate
        return None
    if res.status != 0:
        return None
    return res.x[:m], res.x[m:]


class Engine:
    """One projection of one point onto a union of pieces."""

    def __init__(self, pieces, x: np.ndarray, opts: Options):
        self.pieces = pieces
        self.x = x
        self.n = x.size
        self.opts = opts
        self.metric = _Metric(x, opts.W)
        self.backend = opts.backend
        self.order = [opts.backend] + [b for b in FALLBACK_ORDER
                                       if b != opts.backend and b in available_backends()]
        self.qp_solves = 0
        self.nodes = 0
        self.unknown = 0
        self.used_backends: set[str] = set()
        self.best_y: np.ndarray | None = None
        self.best_d = math.inf
        self.best_piece = -1
        # outer cuts of curved core leaves, per piece; seeded with their bounding boxes (valid
        # outer approximations that also let an LP prove emptiness)
        self.pools = [list(self._box_cuts(pc)) for pc in pieces]
        self.closed_bounds: list[float] = []  # bounds of nodes closed without resolution
        self.solved_lb = math.inf  # smallest bound among pieces and nodes solved exactly
        self.settled_lb = math.inf  # smallest bound among nodes closed within the gap
        self.min_box_closed = 0  # nodes closed because their box reached min_box
        self.scale = 1.0 + float(np.abs(x).max(initial=0.0))
        self.inf_radius = 1e9 * self.scale
        self.t0 = time.perf_counter()
        self._mu_max: dict = {}
        self.sdp_calls = 0
        self.sdp_helps = True
        self.sdp_misses = 0
        self._pencils: dict = {}

    @staticmethod
    def _box_cuts(piece) -> list:
        cached = piece.__dict__.get("_box_cuts")
        if cached is not None:
            return cached
        cuts = []
        n = piece.dim
        for leaf in piece.curved:
            try:
                lo, hi = leaf.bounding_box()
            except Exception:  # noqa: BLE001 - a leaf without a box just gets no seed cuts
                continue
            for i in range(n):
                e = np.zeros(n)
                e[i] = 1.0
                if np.isfinite(hi[i]):
                    cuts.append((e, float(hi[i]) + 1e-12 * (1 + abs(hi[i]))))
                if np.isfinite(lo[i]):
                    cuts.append((-e, -float(lo[i]) + 1e-12 * (1 + abs(lo[i]))))
        piece.__dict__["_box_cuts"] = cuts  # pieces are immutable: cache on them
        return cuts

    # -- QP machinery ------------------------------------------------------------------------
    def _elastic(self, obj, G, h, A, b):
        """Dual bound for a QP that a backend called infeasible, from an always-feasible QP.

        Solves ``min obj(y) + M·1ᵀs + ½ε‖s‖²  s.t.  G y - s <= h, s >= 0`` and evaluates the dual
        function of the ORIGINAL problem at its multipliers: valid whatever they are, and large
        (→ ∞ as M grows) when the original problem is infeasible.
        """
        H, f = obj.H, obj.f
        n, m = H.shape[0], G.shape[0]
        if m == 0 or A.shape[0] > 0:
            return None
        M = 1e4 * self.scale * (1.0 + float(np.abs(h).max(initial=0.0)))
        eps = 1e-3
        H2 = np.zeros((n + m, n + m))
        H2[:n, :n] = H
        H2[n:, n:] = eps * np.eye(m)
        f2 = np.concatenate([f, np.full(m, M)])
        G2 = np.block([[G, -np.eye(m)], [np.zeros((m, n)), -np.eye(m)]])
        h2 = np.concatenate([h, np.zeros(m)])
        sol = get_backend(self.backend).solve(H2, f2, G2, h2, np.zeros((0, n + m)), np.zeros(0))
        self.qp_solves += 1
        if sol.status is not QPStatus.OPTIMAL or sol.lam is None:
            return None
        return dual_bound(obj, G, h, A, b, sol.lam[:m], np.zeros(0), sol.y[:n]), sol.y[:n]

    def _qp(self, H, f, G, h, A, b):
        """Solve one QP, falling back through the other backends on failure."""
        last = None
        for name in self.order:
            sol = get_backend(name).solve(H, f, G, h, A, b, **(
                self.opts.backend_options if name == self.backend else {}))
            self.qp_solves += 1
            self.used_backends.add(name)
            if sol.status is QPStatus.OPTIMAL and sol.y is not None and np.all(np.isfinite(sol.y)):
                return sol
            if sol.status is QPStatus.INFEASIBLE:
                return sol  # the caller asks for a certificate
            last = sol
        return last

    def _infeasible(self, obj, G, h, A, b, sol):
        """Decide what a backend's "infeasible" means. Never taken on trust.

        Returns ``None`` when proven (no point of the problem is closer than the incumbent, or
        than ``inf_radius``), another backend's optimal solution when one finds it feasible, or an
        inexact ``_Convex`` carrying the best valid bound and a point to branch on.
        """
        limit = min(self.best_d, self.inf_radius)
        best, ybr = -math.inf, None
        if sol.lam is not None:
            best = ray_bound(obj, G, h, A, b, sol.lam, sol.nu)
            if _to_dist(best) >= limit:
                return None
        el = self._elastic(obj, G, h, A, b)
        if el is not None:
            eb, ybr = el
            if _to_dist(eb) >= limit:
                return None
            best = max(best, eb)
        for name in self.order:
            if name == sol.backend:
                continue
            s2 = get_backend(name).solve(obj.H, obj.f, G, h, A, b)
            self.qp_solves += 1
            self.used_backends.add(name)
            if s2.status is QPStatus.OPTIMAL and s2.y is not None:
                return s2
            if s2.status is QPStatus.INFEASIBLE and s2.lam is not None:
                rb = ray_bound(obj, G, h, A, b, s2.lam, s2.nu)
                if _to_dist(rb) >= limit:
                    return None
                best = max(best, rb)
        ray = _farkas_lp(G, h, A, b)
        if ray is not None:
            rb = ray_bound(obj, G, h, A, b, ray[0], ray[1])
            if _to_dist(rb) >= limit:
                return None
            best = max(best, rb)
        return _Convex("unknown", ybr, best, exact=False)

    def solve_convex(self, k: int, Gx=None, hx=None, obj: _Objective | None = None,
                     certify: bool = True):
        """Minimise the (default: metric) objective over piece ``k``'s core ∩ extra rows.

        Curved core leaves enter through supporting-hyperplane cuts, kept in a pool per piece
        (each cut is valid for the core everywhere, so later nodes reuse them).
        """
        piece = self.pieces[k]
        if obj is None:
            obj = self.metric.objective
        H, f = obj.H, obj.f
        G0 = piece.G if Gx is None else np.vstack([piece.G, Gx])
        h0 = piece.h if hx is None else np.concatenate([piece.h, hx])
        pool = self.pools[k]
        tol = 0.1 * self.opts.feas_tol
        best_bound = -math.inf
        y = None
        fallback = None
        for rnd in range(_MAX_CUT_ROUNDS):
            if (rnd == _SWITCH_ROUND and len(piece.curved) == 1
                    and hasattr(piece.curved[0], "quadratic_form")):
                # without the cut pool: a stale cut can pin y(μ) just outside the leaf
                out = self._single_curved(piece, piece.curved[0], G0, h0, obj, best_bound)
                if out is not None:
                    val = obj.value(out.y)
                    if not out.exact or val - out.bound <= 1e-10 * max(abs(val),
                                                                        abs(out.bound)):
                        return out
                    # not closed (a degenerate leaf: e.g. a ball touching a half-space in one
                    # point, where the multiplier runs off to infinity): the cuts go on, and
                    # this answer stays as the fallback
                    fallback = out
                    best_bound = max(best_bound, out.bound)
            if pool:
                G = np.vstack([G0, np.array([c[0] for c in pool])])
                h = np.concatenate([h0, np.array([c[1] for c in pool])])
            else:
                G, h = G0, h0
            sol = self._qp(H, f, G, h, piece.A, piece.b)
            if sol is None or sol.status is QPStatus.FAILED:
                return _Convex("unknown", y, best_bound, exact=False)
            if sol.status is QPStatus.INFEASIBLE:
                if not certify:  # incumbent search: an infeasible QP just gives no point
                    return _Convex("unknown", None, -math.inf, exact=False)
                verdict = self._infeasible(obj, G, h, piece.A, piece.b, sol)
                if verdict is None:
                    return _Convex("infeasible", None, math.inf)
                if isinstance(verdict, _Convex):
                    verdict.bound = max(verdict.bound, best_bound)
                    return verdict
                sol = verdict  # another backend solved it
            y = sol.y
            bnd = dual_bound(obj, G, h, piece.A, piece.b, sol.lam, sol.nu, sol.y)
            best_bound = max(best_bound, bnd)
            new = False
            for leaf in piece.curved:
                c = self._cut(leaf, y, tol)
                if c is not None:
                    pool.append(c)
                    new = True
            if len(pool) > _MAX_POOL:
                del pool[: len(pool) - _MAX_POOL]
            if not new:
                if all(lf._violation(y.reshape(1, -1))[0] <= self.opts.feas_tol
                       for lf in piece.curved):
                    return _Convex("ok", y, best_bound, exact=True)
                break  # no cut separates y, yet it is not inside (a solver-accuracy gap)
        out = self._pulled(piece, y, best_bound)
        if fallback is not None and (not out.exact or self.metric.dist(fallback.y)
                                     < self.metric.dist(out.y)):
            fallback.bound = max(fallback.bound, out.bound)
            return fallback
        return out

    def _single_curved(self, piece, leaf, G, h, obj, best_bound):
        """One curved leaf ``q(y) <= 0`` and linear rows: root of ``φ(μ) = q(y(μ))``.

        ``y(μ)`` minimises ``obj(y) + μ q(y)`` over the linear rows (a QP with Hessian
        ``H + 2μQ``). ``φ`` is nonincreasing; at its root ``y(μ)`` is the solution. Every ``μ >= 0``
        gives a valid bound (the dual function, evaluated by proxreg), and every ``μ`` with
        ``φ(μ) <= 0`` gives a feasible point, so the bracket closes from both sides (Illinois
        regula falsi, superlinear). Returns ``None`` if a QP fails (the cut loop then goes on).
        """
        Q, q, c = leaf.quadratic_form()
        A, b = piece.A, piece.b
        tol_f = 0.1 * self.opts.feas_tol

        def evaluate(mu):
            om = obj.plus_quadratic(mu, Q, q, c) if mu else obj
            sol = self._qp(om.H, om.f, G, h, A, b)
            if sol is None or sol.status is not QPStatus.OPTIMAL:
                return None
            bnd = dual_bound(om, G, h, A, b, sol.lam, sol.nu, sol.y)
            return float(leaf.f(sol.y)), sol.y, bnd

        value = obj.value

        ev = evaluate(0.0)
        if ev is None:
            return None
        phi_lo, y_lo, bnd = ev
        best = max(best_bound, bnd)
        if phi_lo <= tol_f:
            return _Convex("ok", y_lo, best, exact=True)
        lo, hi = 0.0, 1.0
        ev = evaluate(hi)
        if ev is None:
            return None
        while ev[0] > 0:
            lo, phi_lo = hi, ev[0]
            best = max(best, ev[2])
            hi *= 8.0
            if hi > 1e12:
                return None
            ev = evaluate(hi)
            if ev is None:
                return None
        phi_hi, y_hi, bnd = ev
        best = max(best, bnd)

        def core_ok(y):
            return max([lf._violation(y.reshape(1, -1))[0] for lf in piece.leaves],
                       default=-1.0) <= self.opts.feas_tol

        # best feasible point so far: y(hi), or a point of the infeasible side pulled into the
        # leaf (its violation is tiny near the root, so the pulled point is nearly optimal)
        y_best = y_hi if core_ok(y_hi) else None
        side = 0
        for _ in range(80):
            if y_best is not None:
                val = value(y_best)
                if val - best <= 1e-10 * max(abs(val), abs(best)):
                    break
            if hi - lo <= 1e-15 * hi:
                break
            mu = (lo * phi_hi - hi * phi_lo) / (phi_hi - phi_lo) if phi_hi != phi_lo else 0.5 * (
                lo + hi)
            if not lo < mu < hi:
                mu = 0.5 * (lo + hi)
            ev = evaluate(mu)
            if ev is None:
                return None
            pm, ym, bm = ev
            best = max(best, bm)
            cand = ym if pm <= 0 else self._pulled(piece, ym, best).y
            if cand is not None and core_ok(cand) and (y_best is None
                                                       or value(cand) < value(y_best)):
                y_best = cand
            if pm > 0:
                lo, phi_lo = mu, pm
                if side == -1:
                    phi_hi *= 0.5
                side = -1
            else:
                hi, phi_hi, y_hi = mu, pm, ym
                if side == 1:
                    phi_lo *= 0.5
                side = 1
        if y_best is None:
            return _Convex("ok", y_hi, best, exact=False)
        return _Convex("ok", y_best, best, exact=True)

    def _cut(self, leaf, y: np.ndarray, tol: float):
        """Return an outer cut of a curved leaf violated by ``y``.

        Balls in the Euclidean metric use the radial cut (tangent at the exact projection).
        Other quadratic leaves, or any leaf in a metric, use the tangent at the exact
        ``W``-metric projection of ``y`` onto the leaf alone (a 1-D root in the frame that
        diagonalises the pencil ``(Q, W)``): a projection piece then closes in one or two rounds
        instead of converging linearly. Any point would give a valid cut (gradient inequality).
        """
        from .sets.quadratic import QuadraticLeaf

        if not isinstance(leaf, QuadraticLeaf):  # a CvxpySet: cut at its own metric projection
            return leaf.cut(y, tol, metric=None if self.metric.identity else self.metric.W)
        if self.metric.identity and isinstance(leaf, Ball):
            return leaf.cut(y, tol)
        if float(leaf.f(y)) <= tol * max(1.0, float(np.linalg.norm(2 * leaf._Q @ y + leaf._q))):
            return None
        b = self._leaf_projection(leaf, y)
        if b is None:
            return leaf.cut(y, tol)
        grad = 2.0 * (leaf._Q @ b) + leaf._q
        rhs = float(grad @ b) - float(leaf.f(b))
        return grad, rhs + 1e-13 * (1.0 + abs(rhs))

    def _leaf_projection(self, leaf, y: np.ndarray):
        """``argmin ‖z - y‖_W  s.t.  zᵀQz + qᵀz + c <= 0`` by its secular equation."""
        import scipy.linalg

        key = id(leaf)
        store = leaf.__dict__.setdefault("_pencil_cache", {}) if self.metric.identity else (
            self._pencils)
        if key not in store:
            try:
                lam, V = scipy.linalg.eigh(leaf._Q, self.metric.W)  # VᵀWV = I, VᵀQV = diag(lam)
            except (np.linalg.LinAlgError, ValueError):
                store[key] = None
                return None
            lam = np.maximum(lam, 0.0)
            store[key] = (lam, V, V.T @ leaf._q, V.T @ self.metric.W)
        pen = store[key]
        if pen is None:
            return None
        lam, V, p, VtW = pen
        ux = VtW @ y  # y = V u  ⇔  u = VᵀW y

        def u_of(mu):
            return (ux - mu * p) / (1.0 + 2.0 * mu * lam)

        def phi(mu):
            u = u_of(mu)
            return float(np.sum(lam * u * u) + p @ u + leaf._c)

        if phi(0.0) <= 0:
            return y
        pos = lam > 0
        if (not np.any(p) and leaf._c < 0 and np.any(pos)
                and float(lam[pos].max() - lam[pos].min()) <= 1e-14 * float(lam.max())):
            # isotropic in its range (ball, cylinder): φ(μ) = λ‖u‖²/(1+2μλ)² + c has a closed root
            lm = float(lam[pos][0])
            mu = (math.sqrt(lm * float(np.sum(ux[pos] ** 2)) / -leaf._c) - 1.0) / (2.0 * lm)
            return V @ u_of(max(mu, 0.0) * (1 + 1e-15))
        # Newton from the left on the convex, nonincreasing φ: monotone, quadratic; the bracket
        # [lo, hi] guards it (any point gives a valid cut, so accuracy only affects speed)
        lo, hi = 0.0, math.inf
        mu = 0.0
        scale = 1e-14 * (1.0 + abs(leaf._c) + float(np.abs(p).sum()))
        for _ in range(100):
            u = u_of(mu)
            g = 2.0 * lam * u + p
            val = float(np.sum(lam * u * u) + p @ u + leaf._c)
            if val > 0:
                lo = mu
            else:
                hi = mu
                if val >= -scale:
                    break
            dphi = -float(np.sum(g * g / (1.0 + 2.0 * mu * lam)))
            step = mu - val / dphi if dphi < 0 else math.inf
            if not (lo < step < hi) or step == mu:
                step = 0.5 * (lo + hi) if math.isfinite(hi) else max(2.0 * lo, 1.0)
            if abs(step - mu) <= 1e-15 * max(1.0, mu):
                break
            mu = step
        if not math.isfinite(hi):
            return None
        return V @ u_of(hi)

    def _pulled(self, piece, y, bound) -> _Convex:
        """Pull ``y`` into each curved leaf along the segment to its interior point.

        Used when the cut loop stalls; the result is exact (feasible) if it satisfies the whole
        core.
        """
        z = y.copy()
        for leaf in piece.curved:
            if not hasattr(leaf, "f"):  # a CvxpySet: its own (conic) projection
                if leaf._violation(z.reshape(1, -1))[0] > self.opts.feas_tol:
                    q = leaf.project_point(z, None if self.metric.identity else self.metric.W)
                    if q is not None:
                        z = q
                continue
            p = getattr(leaf, "_interior", None)
            if p is None or leaf.f(z) <= 0:
                continue
            d = z - p
            A2 = float(d @ leaf._Q @ d)
            B1 = float(2 * p @ leaf._Q @ d + leaf._q @ d)
            C0 = float(leaf.f(p))
            t = (-B1 + math.sqrt(max(B1 * B1 - 4 * A2 * C0, 0.0))) / (2 * A2) if A2 > 0 else (
                -C0 / B1 if B1 > 0 else 1.0)
            z = p + min(max(t, 0.0), 1.0) * (1 - 1e-15) * d
        core_v = max([lf._violation(z.reshape(1, -1))[0] for lf in piece.leaves], default=-1.0)
        if len(piece.leaves) == 1 and not hasattr(piece.leaves[0], "f"):
            # a lone CvxpySet: its own projection of x is the candidate answer
            q = piece.leaves[0].project_point(
                self.x, None if self.metric.identity else self.metric.W)
            if q is not None and piece.leaves[0]._violation(q.reshape(1, -1))[0] <= (
                    self.opts.feas_tol) and (core_v > self.opts.feas_tol
                                             or self.metric.dist(q) < self.metric.dist(z)):
                z, core_v = q, -1.0
        return _Convex("ok", z if core_v <= self.opts.feas_tol else y, bound,
                       exact=bool(core_v <= self.opts.feas_tol))

    # -- incumbents --------------------------------------------------------------------------
    def offer(self, k: int, y: np.ndarray) -> bool:
        """Accept ``y`` as incumbent if it is feasible for piece ``k`` and better."""
        if y is None or not np.all(np.isfinite(y)):
            return False
        if self.pieces[k].violation(y.reshape(1, -1))[0] > self.opts.feas_tol:
            return False
        d = self.metric.dist(y)
        if d < self.best_d:
            self.best_d, self.best_y, self.best_piece = d, y.copy(), k
            return True
        return False

    def _boundary_point(self, rc, y: np.ndarray) -> np.ndarray | None:
        """Return a point with ``g = 0`` near ``y``: a radial push in the constraint's frame."""
        if rc.has_linear_part or rc.c0 >= 0:
            return None
        z = rc.L @ y + rc.l
        nz = float(np.linalg.norm(z))
        if nz < 1e-12 * rc.scale:
            z = np.zeros_like(z)
            z[0] = 1.0
            nz = 1.0
        zb = z * (rc.scale / nz)
        # least-norm change of y giving that z
        dy = np.linalg.lstsq(rc.L, zb - z, rcond=None)[0]
        return y + dy

    def ccp(self, k: int, y0: np.ndarray, rounds: int = 3) -> None:
        """Inner convex approximation: linearise each reverse constraint, solve, repeat.

        Each solve gives a feasible point (the linearised half-spaces lie inside the reverse
        constraints), and the sequence decreases to a KKT point; it stops after ``rounds``
        solves or when a round gains less than 1e-10 relative, and when it is heading for a
        point no better than the incumbent.
        """
        piece = self.pieces[k]
        y = y0
        d_prev = math.inf
        for it in range(rounds):
            Gs, hs = [], []
            for rc in piece.reverse:
                at = y
                if rc.value(y.reshape(1, -1))[0] < 0:
                    bp = self._boundary_point(rc, y)
                    if bp is not None:
                        at = bp
                g, hh = rc.linearization_row(at)
                if np.linalg.norm(g) == 0:
                    return
                Gs.append(g)
                hs.append(hh)
            res = self.solve_convex(k, np.array(Gs), np.array(hs), certify=False)
            if res.status != "ok" or res.y is None:
                return
            self.offer(k, res.y)
            d = self.metric.dist(res.y)
            if d >= d_prev * (1.0 - 1e-10):
                return  # converged
            if it >= 2 and d > self.best_d * (1.0 + 1e-3):
                return  # a worse local solution: not worth more rounds
            d_prev = d
            y = res.y

    def _probe(self, k: int, y0: np.ndarray) -> None:
        """No incumbent yet: try boundary points of each reverse constraint along its axes."""
        piece = self.pieces[k]
        cands = []
        for rc in piece.reverse:
            if rc.has_linear_part or rc.c0 >= 0:
                continue
            zc = -np.linalg.lstsq(rc.L, rc.l, rcond=None)[0]  # a point with z = 0 (the centre)
            r = rc.L.shape[0]
            for i in range(r):
                for sgn in (1.0, -1.0):
                    zb = np.zeros(r)
                    zb[i] = sgn * rc.scale * (1 + 1e-12)
                    cands.append(zc + np.linalg.lstsq(rc.L, zb, rcond=None)[0])
        cands.sort(key=lambda c: self.metric.dist(c))
        for c in cands:
            self.offer(k, c)
        for c in cands[:4]:
            self.ccp(k, c, rounds=2)

    # -- bounds from one reverse constraint alone (S-lemma: exact) ---------------------------
    def floor(self, rc):
        """``min ½‖y-x‖²_W  s.t. g(y) >= 0`` by its (exact) Lagrangian dual.

        Returns ``(distance lower bound, boundary point or None)``.
        """
        m = self.metric
        x = m.x
        if m.identity:
            S = np.eye(self.n)
        else:
            S = np.linalg.cholesky(m.Winv)  # W⁻¹ = S Sᵀ, y = x + S u
        # in u: ½‖u‖² , g(x + S u) = uᵀ Qt u + qtᵀ u + ct
        Qt = S.T @ rc.Q @ S
        qt = S.T @ (2 * rc.Q @ x + rc.q)
        ct = float(x @ rc.Q @ x + rc.q @ x + rc.c)
        if ct >= 0:
            return 0.0, x.copy()
        w, U = np.linalg.eigh(0.5 * (Qt + Qt.T))
        p = U.T @ qt
        wmax = float(w.max())
        if wmax <= 1e-14:
            # g linear in u: distance to a half-space
            nq = float(np.linalg.norm(qt))
            if nq == 0:
                return math.inf, None
            u = qt * (-ct / nq**2)
            return -ct / nq * (1 - 1e-12), x + S @ u
        mu_max = 1.0 / (2.0 * wmax)
        if float(w.max() - w.min()) <= 1e-14 * wmax:
            # isotropic (outside a ball in its metric): g = w‖u - cu‖² - w R² with a closed-form
            # distance R - ‖cu‖ from u = 0 (inside, since ct < 0) and radial boundary point
            cu = -p / (2.0 * wmax)
            R = math.sqrt(max(float(cu @ cu) - ct / wmax, 0.0))
            ncu = float(np.linalg.norm(cu))
            dirn = -cu / ncu if ncu > 0 else np.eye(self.n)[0]
            uu = cu + R * (1 + 1e-15) * dirn
            return max(R - ncu, 0.0) * (1 - 1e-12), x + S @ (U @ uu)

        def u_of(mu):
            return mu * p / (1.0 - 2.0 * mu * w)

        def gval(mu):
            uu = u_of(mu)
            return float(np.sum(w * uu * uu) + p @ uu + ct), uu

        def qval(mu):
            uu = u_of(mu)
            return float(0.5 * uu @ uu - mu * (np.sum(w * uu * uu) + p @ uu + ct))

        lo, hi = 0.0, mu_max
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            gm, _ = gval(mid)
            if gm < 0:
                lo = mid
            else:
                hi = mid
        mu = lo
        bound_q = max(qval(lo), 0.0)
        uu = u_of(hi if hi < mu_max else lo)
        gv = float(np.sum(w * uu * uu) + p @ uu + ct)
        if gv < 0:  # hard case: move along the top eigenvector to the boundary
            uu = u_of(mu)
            e = np.zeros(self.n)
            e[int(np.argmax(w))] = 1.0
            a2 = float(np.sum(w * e * e))
            b1 = float(2 * np.sum(w * uu * e) + p @ e)
            c0 = float(np.sum(w * uu * uu) + p @ uu + ct)
            disc = b1 * b1 - 4 * a2 * c0
            tau = (-b1 + math.sqrt(max(disc, 0.0))) / (2 * a2)
            uu = uu + tau * e
        y = x + S @ (U @ uu)
        return _to_dist(bound_q), y

    # -- Lagrangian bounds over a node ---------------------------------------------------------
    def lagrangian(self, k: int, Gx, hx, mu: np.ndarray):
        """``min ½‖y-x‖²_W - Σ μ_j g_j(y)`` over the node's relaxation: a bound for any μ >= 0.

        For a feasible ``y`` every ``g_j(y) >= 0``, so the objective is at most ``½‖y-x‖²_W``;
        the minimum over a superset of the node is therefore a lower bound on the node (weak
        duality). Returns ``(bound on ½d², y, g values)`` or ``None`` when ``H(μ)`` is not
        positive definite or the QP fails.
        """
        piece = self.pieces[k]
        H = self.metric.W.copy()
        for mj, rc in zip(mu, piece.reverse, strict=True):
            if mj:
                H -= 2.0 * mj * rc.Q
        w = np.linalg.eigvalsh(0.5 * (H + H.T))
        if w[0] <= 1e-8 * w[-1]:
            return None  # (nearly) singular: no useful bound, and QPs that fail on every backend
        # ½(y-x)ᵀW(y-x) - Σ μ_j g_j(y), kept by its parts
        obj = _Objective(self.metric.W, self.x, quads=[
            (-float(mj), rc.Q, rc.q, rc.c) for mj, rc in zip(mu, piece.reverse, strict=True)
            if mj], cond=float(w[-1] / w[0]))
        res = self.solve_convex(k, Gx, hx, obj=obj)
        if res.status == "infeasible":
            return math.inf, None, None
        if res.status != "ok" or res.y is None:
            return None
        vals = np.array([rc.value(res.y.reshape(1, -1))[0] for rc in piece.reverse])
        return res.bound, res.y, vals

    def _sdp_multipliers(self, k: int, Gx, hx):
        """Multipliers of the reverse constraints from the Shor SDP relaxation (cvxpy/Clarabel).

        Used only as a guess: the bound is the dual function at these multipliers, evaluated by
        :meth:`lagrangian` like any other, so an inaccurate SDP cannot make a false certificate.
        Returns ``None`` when cvxpy or its solver fails.
        """
        try:
            import cvxpy as cp
        except ImportError:  # pragma: no cover - cvxpy is a dependency
            return None
        piece = self.pieces[k]
        n = self.n
        W, x = self.metric.W, self.x
        y = cp.Variable(n)
        Y = cp.Variable((n, n), symmetric=True)
        M = cp.bmat([[Y, cp.reshape(y, (n, 1), order="F")],
                     [cp.reshape(y, (1, n), order="F"), np.ones((1, 1))]])
        G = np.vstack([piece.G, Gx])
        h = np.concatenate([piece.h, hx])
        cons = [M >> 0, G @ y <= h]
        if piece.A.shape[0]:
            cons.append(piece.A @ y == piece.b)
        for leaf in piece.curved:
            if hasattr(leaf, "quadratic_form"):
                Q, q, c = leaf.quadratic_form()
                cons.append(cp.trace(Q @ Y) + q @ y + c <= 0)
        lo, hi = piece.bounding_box()
        fin = np.isfinite(lo) & np.isfinite(hi)
        if fin.any():  # RLT products of the box bounds: (hi - y)(y - lo) >= 0
            idx = np.flatnonzero(fin)
            cons.append(-cp.diag(Y)[idx] + cp.multiply(lo[idx] + hi[idx], y[idx])
                        - lo[idx] * hi[idx] >= 0)
        rev = [cp.trace(rc.Q @ Y) + rc.q @ y + rc.c >= 0 for rc in piece.reverse]
        obj = cp.Minimize(0.5 * cp.trace(W @ Y) - (W @ x) @ y + 0.5 * float(x @ W @ x))
        try:
            cp.Problem(obj, cons + rev).solve(solver="CLARABEL")
        except Exception:  # noqa: BLE001 - no guess is fine
            return None
        duals = [c.dual_value for c in rev]
        if any(d is None for d in duals):
            return None
        mu = np.maximum(np.array([float(np.squeeze(d)) for d in duals]), 0.0)
        # stay strictly inside the region where W - 2 Σ μ_j Q_j is positive definite
        for _ in range(30):
            H = W - 2.0 * sum(m * rc.Q for m, rc in zip(mu, piece.reverse, strict=True))
            try:
                np.linalg.cholesky(H)
                return mu
            except np.linalg.LinAlgError:
                mu = mu * 0.999
        return None

    def mu_max(self, rc) -> float:
        """Largest μ keeping ``W - 2μQ`` positive definite."""
        key = id(rc)
        if key not in self._mu_max:
            M = self.metric.Winv if not self.metric.identity else None
            lam = (np.linalg.eigvalsh(rc.Q).max() if M is None else
                   np.linalg.eigvals(M @ rc.Q).real.max())
            self._mu_max[key] = 0.5 / lam if lam > 1e-14 else math.inf
        return self._mu_max[key]

    def search_mu(self, k: int, Gx, hx, mu0: np.ndarray, j: int, iters: int):
        """Bisection on ``μ_j`` using the supergradient ``-g_j(y*(μ))`` of the concave dual.

        Returns ``(best bound on ½d², best μ, y at the best μ)``.
        """
        rc = self.pieces[k].reverse[j]
        # keep W - 2 Σ μ_i Q_i positive definite: μ_j's room shrinks with the others' share
        others = sum(mu0[i] / self.mu_max(r) for i, r in enumerate(self.pieces[k].reverse)
                     if i != j and mu0[i] > 0 and math.isfinite(self.mu_max(r)))
        # stop short of the limit: H(μ) must stay well conditioned for its bound to be useful
        hi = self.mu_max(rc) * max(1.0 - others, 0.0) * (1.0 - 1e-9)
        if not math.isfinite(hi):
            hi = 1e6
        lo = 0.0
        best = (-math.inf, mu0.copy(), None)
        mu = mu0.copy()
        guess = mu0[j] if 0 < mu0[j] < hi else 0.5 * hi
        for _ in range(iters):
            mu[j] = guess
            out = self.lagrangian(k, Gx, hx, mu)
            if out is None:
                hi = guess
            else:
                bnd, y, vals = out
                if bnd > best[0]:
                    best = (bnd, mu.copy(), y)
                if bnd == math.inf:
                    break
                if vals[j] < 0:
                    lo = guess
                else:
                    hi = guess
                if self._gap_ok(_to_dist(best[0])) or _to_dist(best[0]) >= self.best_d:
                    break
            guess = 0.5 * (lo + hi)
        return best

    # -- the search --------------------------------------------------------------------------
    def _initial_boxes(self, k: int):
        piece = self.pieces[k]
        blo, bhi = piece.bounding_box()
        boxes = []
        for rc in piece.reverse:
            lo = np.full(rc.L.shape[0], -np.inf)
            hi = np.full(rc.L.shape[0], np.inf)
            if np.all(np.isfinite(blo)) and np.all(np.isfinite(bhi)):
                Lp, Ln = np.maximum(rc.L, 0), np.minimum(rc.L, 0)
                lo = Lp @ blo + Ln @ bhi + rc.l
                hi = Lp @ bhi + Ln @ blo + rc.l
            boxes.append((lo, hi))
        return self._tighten(k, boxes)

    def _tighten(self, k: int, boxes):
        """Intersect each box with the range of z over the ball ``‖y - x‖_W <= best``."""
        if not math.isfinite(self.best_d):
            return boxes
        R = self.best_d * (1 + 1e-9) + 1e-12
        out = []
        for rc, (lo, hi) in zip(self.pieces[k].reverse, boxes, strict=True):
            zc = rc.L @ self.x + rc.l
            rad = R * np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", rc.L, self.metric.Winv, rc.L),
                                         0.0))
            out.append((np.maximum(lo, zc - rad), np.minimum(hi, zc + rad)))
        return out

    def _gap_ok(self, lb: float) -> bool:
        ub = self.best_d
        if not math.isfinite(ub):
            return False
        return ub - lb <= max(self.opts.abs_gap, self.opts.rel_gap * ub)

    def run(self) -> ProjectionResult:
        """Process every piece and run best-first branch and bound over the general ones."""
        heap: list[_Node] = []
        seq = itertools.count()
        m = self.metric
        for k, piece in enumerate(self.pieces):
            if piece.has_closed_form and m.identity:
                self._accept_exact(k, piece.project_closed_form(self.x.reshape(1, -1))[0])
                continue
            if (piece.kind == "leaf" and piece.leaves[0].is_polyhedral
                    and piece.G.shape[0] == 1 and piece.A.shape[0] == 0):
                a, b = piece.G[0], piece.h[0]  # a single half-space in a metric
                Wa = m.Winv @ a
                self._accept_exact(k, self.x - Wa * max(0.0, float(a @ self.x) - b)
                                   / float(a @ Wa))
                continue
            # projection onto the convex core: exact for convex pieces, a root bound otherwise
            res = self.solve_convex(k)
            self.nodes += 1
            if res.status == "infeasible":
                continue
            if res.status == "unknown":
                self.unknown += 1
            root_lb = _to_dist(res.bound)
            feasible = (res.status == "ok" and res.exact
                        and self.pieces[k].violation(res.y.reshape(1, -1))[0]
                        <= self.opts.feas_tol)
            if feasible or piece.is_convex:
                if feasible:
                    self.offer(k, res.y)
                    self.solved_lb = min(self.solved_lb, root_lb)
                else:  # the convex solve did not converge: numerical, not a box-size matter
                    self.closed_bounds.append(root_lb)
                    if res.status != "unknown":
                        self.unknown += 1
                continue
            floor_lb = 0.0
            for rc in piece.reverse:
                fl, yb = self.floor(rc)
                floor_lb = max(floor_lb, fl)
                if yb is not None and not self.offer(k, yb):
                    self.ccp(k, yb, rounds=_CCP_ROOT)
            lb0 = max(root_lb, floor_lb)
            if math.isfinite(self.best_d) and (lb0 >= self.best_d or self._gap_ok(lb0)):
                self.settled_lb = min(self.settled_lb, lb0)  # solved at the root
                continue
            if res.y is not None:
                self.ccp(k, res.y, rounds=_CCP_ROOT)
            if not math.isfinite(self.best_d):
                self._probe(k, res.y if res.y is not None else self.x)
            heapq.heappush(heap, _Node(max(root_lb, floor_lb), next(seq), k, None, 0))

        status = self._search(heap)
        lb = min([nd.bound for nd in heap] + self.closed_bounds
                 + [self.solved_lb, self.settled_lb, self.best_d])
        if status is None:
            if self.best_y is None:
                if lb == math.inf or (self.unknown == 0 and not self.closed_bounds and not heap):
                    status = Status.EMPTY
                else:
                    status = Status.UNKNOWN
            elif self._gap_ok(lb):
                status = Status.OPTIMAL
            elif self.min_box_closed and not self.unknown:
                status = Status.MIN_BOX
            else:  # the gap did not close for numerical reasons: no certificate
                status = Status.UNKNOWN
        return self._result(status, lb)

    def _accept_exact(self, k: int, y: np.ndarray) -> None:
        """Closed-form answers are exact by construction: their value is their bound."""
        d = self.metric.dist(y)
        self.solved_lb = min(self.solved_lb, d)
        if d < self.best_d:
            self.best_d, self.best_y, self.best_piece = d, y.copy(), k

    def _search(self, heap):
        opts = self.opts
        seq = itertools.count(len(heap) + 1)
        while heap:
            node = heap[0]
            if node.bound >= self.best_d:
                heap.clear()  # nothing left can beat the incumbent
                break
            if self._gap_ok(min([node.bound, self.solved_lb, self.settled_lb]
                                + self.closed_bounds)):
                return None
            if self.nodes >= opts.max_nodes:
                return Status.NODE_LIMIT
            if opts.time_limit is not None and time.perf_counter() - self.t0 > opts.time_limit:
                return Status.TIME_LIMIT
            if opts.callback is not None:
                lb = min([node.bound] + self.closed_bounds)
                if opts.callback(self.nodes, lb, self.best_d, self.best_y):
                    return Status.CALLBACK_STOP
            heapq.heappop(heap)
            self._expand(node, heap, seq)
        return None

    def _expand(self, node: _Node, heap, seq) -> None:
        k = node.piece
        piece = self.pieces[k]
        boxes = self._initial_boxes(k) if node.boxes is None else self._tighten(k, node.boxes)
        if any(np.any(lo > hi) for lo, hi in boxes):
            return  # no point of this node is closer than the incumbent
        if any(not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) for lo, hi in boxes):
            # no finite box (no incumbent and an unbounded core): no relaxation to branch on
            self.closed_bounds.append(node.bound)
            self.unknown += 1
            return
        Gs, hs = [], []
        for rc, (lo, hi) in zip(piece.reverse, boxes, strict=True):
            Gs += [rc.L, -rc.L]
            hs += [hi - rc.l, rc.l - lo]
            g, hh = rc.secant_row(lo, hi)
            Gs.append(g.reshape(1, -1))
            hs.append(np.array([hh]))
        res = self.solve_convex(k, np.vstack(Gs), np.concatenate(hs))
        self.nodes += 1
        if res.status == "infeasible":
            return
        if res.status == "unknown":
            self.unknown += 1
        lbd = max(node.bound, _to_dist(res.bound))
        if lbd >= self.best_d:
            return
        if res.y is None:
            self.closed_bounds.append(lbd)
            return
        y = res.y
        vals = np.array([rc.value(y.reshape(1, -1))[0] for rc in piece.reverse])
        if res.exact:
            if self.pieces[k].violation(y.reshape(1, -1))[0] <= self.opts.feas_tol:
                self.offer(k, y)
                self.solved_lb = min(self.solved_lb, lbd)
                return  # the relaxation's answer is feasible: this node is solved
        if node.depth <= _CCP_DEPTH or self.nodes % _CCP_EVERY == 0:
            self.ccp(k, y, rounds=1)  # deeper down, incumbents rarely improve: sample
        if lbd >= self.best_d:
            return
        j = int(np.argmin(vals / np.array([rc.scale**2 for rc in piece.reverse])))
        mu = np.zeros(len(piece.reverse)) if node.mu is None else node.mu
        if not self._gap_ok(lbd):
            Gx, hx = np.vstack(Gs), np.concatenate(hs)
            viol = [int(i) for i in np.argsort(vals) if vals[i] < 0] or [j]
            passes, iters = _ROOT_MU if node.depth == 0 else _NODE_MU
            for _ in range(passes):
                for jj in viol:
                    qb, mu, yl = self.search_mu(k, Gx, hx, mu, jj, iters)
                    lbd = max(lbd, _to_dist(qb))
                    if lbd >= self.best_d or self._gap_ok(lbd):
                        break
                if lbd >= self.best_d or self._gap_ok(lbd) or len(viol) == 1:
                    break
            if ((node.depth == 0 or (node.depth <= _SDP_DEPTH and self.sdp_helps))
                    and self.sdp_calls < _SDP_MAX and len(piece.reverse) > 1
                    and not self._gap_ok(lbd) and lbd < self.best_d):
                # coordinate ascent can stall on the nonsmooth dual: ask the SDP (Shor)
                # relaxation for joint multipliers, then evaluate them ourselves
                self.sdp_calls += 1
                mu_sdp = self._sdp_multipliers(k, Gx, hx)
                gained = False
                if mu_sdp is not None:
                    out = self.lagrangian(k, Gx, hx, mu_sdp)
                    if out is not None and _to_dist(out[0]) > lbd:
                        gained = _to_dist(out[0]) - lbd > 0.05 * (self.best_d - lbd)
                        lbd, mu = _to_dist(out[0]), mu_sdp
                        yl = out[1]
                if gained:
                    self.sdp_misses = 0
                elif node.depth > 0:
                    self.sdp_misses += 1  # below the root only while it keeps paying off
                    self.sdp_helps = self.sdp_misses < _SDP_MISSES
            if yl is not None and lbd < self.best_d:
                self.ccp(k, yl, rounds=1)
            if lbd >= self.best_d:
                return
        if self._gap_ok(lbd):
            self.settled_lb = min(self.settled_lb, lbd)  # within the gap: nothing to gain
            return
        # branch: most violated constraint, coordinate with the largest secant error
        rc = piece.reverse[j]
        lo, hi = boxes[j]
        z = rc.L @ y + rc.l
        err = (z - lo) * (hi - z)
        i = int(np.argmax(hi - lo if err.max() <= 0 else err))
        width = hi[i] - lo[i]
        if width <= self.opts.min_box * max(rc.scale, 1.0):
            self.closed_bounds.append(lbd)
            self.min_box_closed += 1
            return
        split = float(np.clip(z[i], lo[i] + 0.1 * width, hi[i] - 0.1 * width))
        for side in (0, 1):
            nlo, nhi = lo.copy(), hi.copy()
            if side == 0:
                nhi[i] = split
            else:
                nlo[i] = split
            nb = list(boxes)
            nb[j] = (nlo, nhi)
            heapq.heappush(heap, _Node(lbd, next(seq), k, nb, node.depth + 1, mu))

    def _result(self, status: Status, lb: float) -> ProjectionResult:
        y = self.best_y
        dt = time.perf_counter() - self.t0
        if y is None:
            x = np.full(self.n, np.nan)
            d = math.inf
            lb = math.inf if status is Status.EMPTY else lb
        else:
            x, d = y, self.best_d
            lb = min(lb, d)
        label = self.pieces[self.best_piece].label if self.best_piece >= 0 else ""
        if not self.used_backends:
            backend = "closed-form"
        else:
            backend = self.backend if self.backend in self.used_backends else sorted(
                self.used_backends)[0]
            if len(self.used_backends) > 1:
                backend = "+".join([self.backend] + sorted(self.used_backends - {self.backend}))
        msgs = {
            Status.OPTIMAL: "certified: the distance is within the gap of the lower bound",
            Status.NODE_LIMIT: "stopped at max_nodes; best point and proven bound reported",
            Status.TIME_LIMIT: "stopped at time_limit; best point and proven bound reported",
            Status.MIN_BOX: "boxes reached min_box before the gap closed; their bounds are counted",
            Status.CALLBACK_STOP: "the callback stopped the search",
            Status.EMPTY: "the set is empty: every piece has an infeasibility certificate",
            Status.UNKNOWN: (
                "no certificate: the gap did not close because node problems failed or were too "
                "inaccurate (see unknown_nodes); the point is feasible and the bound valid"
                if y is not None else
                "no certificate: no feasible point was found and emptiness is not proven"),
        }
        return ProjectionResult(
            x=x, distance=d, lower_bound=lb, gap=(d - lb) if y is not None else math.inf,
            status=status, nodes=self.nodes, qp_solves=self.qp_solves, piece=self.best_piece,
            piece_label=label, backend=backend, solve_time=dt, point=self.x,
            message=msgs[status], unknown_nodes=self.unknown,
        )
