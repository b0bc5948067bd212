"""Convex node problems: a piece's polyhedral rows plus its curved leaves through cuts.

Curved leaves (ellipsoids, quadratic sets, cvxpy sets) enter as supporting half-spaces, kept in
a pool per piece: each cut is valid for the leaf everywhere, so later nodes reuse them. Before
any cut, a piece whose curved leaves all have quadratic forms is tried one quadric at a time
through its KKT structure (a secular equation in the leaf's multiplier on the subspace of the
active rows, accepted only when proxreg's dual bound closes the gap); a single quadratic leaf
whose cut loop goes on switches, after a few rounds, to the root of its multiplier (exact,
superlinear). Leaves are reached only through their public protocol
(:class:`proxreg.ConvexSet`): ``quadratic_form``, ``interior_point``, ``cut``, ``projection``,
``residual`` (quadric leaves of proxreg's own also share their cached pencil frame).
"""

from __future__ import annotations

import math

import numpy as np

from ..backends import QPStatus
from ..sets.quadratic import QuadraticLeaf, _two_diff, eigh_pencil, matvec_accurate
from .oracle import _EPS64, Convex, Metric, Objective, QPOracle, dual_bound

__all__ = ["ConvexSolver"]

MAX_CUT_ROUNDS = 60
SWITCH_ROUND = 4  # cut rounds before a single curved leaf switches to its multiplier root
MAX_POOL = 200
MAX_KKT_ROUNDS = 4  # active sets a single quadric leaf tries before its cut loop
MAX_KKT_LEAVES = 2  # quadric leaves of a piece tried one at a time before its cut loop
MAX_DUAL_LEAVES = 16  # at most this many quadric leaves (and no rows): Newton on their dual
MAX_DUAL_MU = 1e15  # a joint dual's multipliers beyond this: no maximiser (Newton stops)
PULL_GAP = 0.25
"""A point pulled into leaves without a quadratic form (no solve) ends the cut loop when its
objective is within ``PULL_GAP · rel_gap`` (relative) of the loop's bound (for a projection,
an eighth of the gap in distance): the outer cuts of such a leaf are padded by 1e-9 to 1e-7
(the conic solver's accuracy), so its own projection would land no closer."""


def _qvalue(form, y: np.ndarray) -> float:
    Q, q, c = form
    return float(y @ Q @ y + q @ y + c)


def _pull_quadratic(leaf, form, z):
    """``z`` moved along the segment to the leaf's interior point onto ``q <= 0`` (or ``None``)."""
    if _qvalue(form, z) <= 0:
        return z
    p = leaf.interior_point()
    if p is None:
        return None
    Q, qv, _ = form
    d = z - p
    A2 = float(d @ Q @ d)
    B1 = float(2 * p @ Q @ d + qv @ d)
    C0 = _qvalue(form, p)
    t = (-B1 + math.sqrt(max(B1 * B1 - 4 * A2 * C0, 0.0))) / (2 * A2) if A2 > 0 else (
        -C0 / B1 if B1 > 0 else 1.0)
    return p + min(max(t, 0.0), 1.0) * (1 - 1e-15) * d


def _secular_root(lam, ux, p, c):
    """Root ``μ >= 0`` of ``φ(μ) = Σ λᵢuᵢ² + pᵀu + c`` with ``u(μ) = (ux - μp)/(1 + 2μλ)``.

    ``φ`` is convex and nonincreasing (``φ' = -Σ (2λᵢuᵢ + pᵢ)²/(1 + 2μλᵢ)``). Completing the
    square, ``φ = S(μ) - r²`` with ``S = Σ λᵢaᵢ²/(1 + 2μλᵢ)²`` when ``p`` vanishes wherever
    ``λ`` does (an ellipsoid's secular equation); then the steps are Newton's on
    ``S^(-1/2) - 1/r``, nearly linear in ``μ`` (Hebden; Moré and Sorensen, "Computing a trust
    region step", 1983), else Newton's on ``φ``. Both approach the root from the left without
    crossing it; ``φ`` itself (not ``r²``, which carries cancellation) decides the side, and a
    last nudge steps onto the feasible side. Returns ``(μ, u)`` there, ``(0, ux)`` when
    ``φ(0) <= 0``, or ``None`` when no root is found (the subspace misses the leaf).
    """
    val = float(lam @ (ux * ux) + p @ ux + c)
    if val <= 0:
        return 0.0, ux
    pos = lam > 0
    r2 = 0.0
    if np.all(pos | (p == 0)):
        r2 = -(c - float(np.sum(p[pos] ** 2 / lam[pos])) / 4.0)
    scale = 1e-14 * (1.0 + abs(c) + float(np.abs(p).sum()) + float(lam @ (ux * ux)))
    lo, hi, u_hi = 0.0, math.inf, None
    v_lo, v_hi = val, -math.inf
    newton_lo = -1.0
    mu = 0.0
    lam2 = 2.0 * lam
    for _ in range(200):
        d = 1.0 + lam2 * mu
        u = (ux - mu * p) / d
        g = lam2 * u + p
        val = float(lam @ (u * u) + p @ u + c)
        if val > 0:
            lo, v_lo = mu, val
        else:
            hi, u_hi, v_hi = mu, u, val
            if val >= -scale:
                break
        dphi = -float(g @ (g / d))
        if not dphi < 0:
            step = math.inf
        else:
            step = mu - val / dphi
            if val > 0:
                newton_lo = step  # left of the root (φ convex): a safe step from lo
            if r2 > 0 and val > 1e-3 * r2:  # far from the root (near it, r²'s rounding
                # would move the root: plain Newton, quadratic there)
                S = val + r2
                step = mu + 2.0 * S * (1.0 - math.sqrt(S / r2)) / dphi
        if val > 0 and step - mu <= 1e-13 * mu:
            # converged from the left without crossing: step over the root to its feasible
            # side by growing nudges
            dm = 1e-15 * mu + 1e-300
            for _ in range(64):
                m2 = mu + dm
                if not m2 < hi:
                    break
                u = (ux - m2 * p) / (1.0 + lam2 * m2)
                if float(lam @ (u * u) + p @ u + c) <= 0:
                    hi, u_hi = m2, u
                    break
                dm *= 4.0
            break
        if not (lo < step < hi) or step == mu:
            if not math.isfinite(hi):
                step = max(4.0 * lo, 1.0)
            elif lo < newton_lo < hi and newton_lo != mu:
                step = newton_lo
            else:  # the secant of the bracket, kept off its ends
                t = v_lo / (v_lo - v_hi)
                step = lo + min(max(t, 0.01), 0.99) * (hi - lo)
        if step > 1e15:
            break
        mu = step
    if u_hi is None:
        return None
    return hi, u_hi


def _secular(H, f, form, E, e, pencil=None):
    """``min ½yᵀHy + fᵀy  s.t.  q(y) <= 0, E y = e`` (``H`` definite): ``(μ, y)`` or ``None``.

    On the affine subspace ``y = y₀ + Nz`` the problem is one quadric and a definite quadratic:
    in the frame of the pencil ``(NᵀQN, NᵀHN)`` its minimiser solves a secular equation in the
    quadric's multiplier ``μ`` (:func:`_secular_root`). ``None`` when ``E y = e`` is
    inconsistent or misses the leaf. Only a candidate: the caller checks it and bounds it.
    ``pencil``: ``(λ, V, Vᵀq)`` of ``(Q, H)`` when known (no rows: the leaf's cached frame).
    """
    Q, q, c = form
    n = H.shape[0]
    if E.shape[0]:
        U, s, Vt = np.linalg.svd(E)
        r = int(np.sum(s > 1e-11 * s[0])) if s.size and s[0] > 0 else 0
        y0 = Vt[:r].T @ ((U[:, :r].T @ e) / s[:r])
        if not np.all(np.abs(E @ y0 - e) <= 1e-9 * (1.0 + np.abs(e))):
            return None
        N = Vt[r:].T
        Hr = N.T @ H @ N
        fr = N.T @ (H @ y0 + f)
        Qr = N.T @ Q @ N
        qr = N.T @ (2.0 * (Q @ y0) + q)
        cr = _qvalue(form, y0)
    else:
        y0, N = np.zeros(n), None
        Hr, fr, Qr, qr, cr = H, f, Q, q, c
    if Hr.shape[0] == 0:
        return (0.0, y0) if cr <= 0 else None
    if pencil is not None and N is None:
        lam, V, p = pencil
        if p is None:
            p = V.T @ q
    else:
        try:
            lam, V = eigh_pencil(Qr, Hr)
        except (np.linalg.LinAlgError, ValueError):
            return None
        lam = np.maximum(lam, 0.0)
        p = V.T @ qr
    root = _secular_root(lam, -(V.T @ fr), p, cr)
    if root is None:
        return None
    mu, u = root
    z = V @ u
    return mu, (y0 + z if N is None else y0 + N @ z)


def _normal_step(leaf, form, z):
    """Return ``z`` moved inside the quadric leaf along its normal, or ``None``.

    ``f(z - t∇f) = f - t‖∇f‖² + t²·∇fᵀQ∇f`` (``f`` evaluated nearly exactly, the leaf's
    ``_f_accurate``): its smallest root ``t``, grown by margins until the leaf's own residual
    holds. The move is along the normal, which at the optimum is the direction to the point:
    the objective moves by the move's length to first order (a step towards the interior point
    of an eccentric ellipsoid runs along its long axis, and moves the objective by far more).
    ``None`` when the move would exceed 1e-6 of ``‖z‖ + 1``.
    """
    fa = getattr(leaf, "_f_accurate", None)
    if fa is None:
        return None
    Q, q, _ = form
    f = fa(z)
    if not math.isfinite(f):
        return None
    g = 2.0 * (Q @ z) + q
    gg = float(g @ g)
    gQg = float(g @ Q @ g)
    if not gg > 0:
        return None
    if f <= 0:
        t = 0.0
    else:
        disc = gg * gg - 4.0 * f * gQg
        if disc < 0:
            return None
        t = 2.0 * f / (gg + math.sqrt(disc))
    ng = math.sqrt(gg)
    cap = 1e-6 * (float(np.linalg.norm(z)) + 1.0)
    unit = 4.0 * _EPS64 * (float(np.abs(z).max()) + 1.0) / ng  # a few ulps of z, as a t
    for k in range(10):
        tk = t * (1.0 + 2.0 ** (k - 30)) + (2.0 ** k) * unit
        if tk * ng > cap:
            return None
        w = z - tk * g
        if float(leaf.residual(w.reshape(1, -1))[0]) <= 0:
            return w
    return None


def _refine_kkt(leaf, form, obj: Objective, mu: float, y: np.ndarray, pencil):
    """Newton on the KKT system of ``min obj + μq`` at ``q = 0``, with accurate residuals.

    ``obj`` is ``½(y - x)ᵀW(y - x)``. A secular candidate solved in a pencil frame is the answer
    of the frame's quadric, which for an eccentric one (semi-axes 1e-3 … 1e3) is not the leaf's:
    its small eigenvalues carry ``nε·λ_max`` of error, 1e-4 of themselves, and the candidate
    misses the leaf by far more than ``feas_tol`` (tens of its shortest semi-axes near the tip
    of its long axis). Iterative refinement (Wilkinson): the residuals ``W(y - x) + μ∇q(y)``
    and ``q(y)`` evaluated nearly exactly (:func:`~proxreg.sets.quadratic.matvec_accurate`,
    the leaf's ``_f_accurate``), the Newton step solved approximately through the pencil
    frame, ``(W + 2μQ)⁻¹ ≈ V diag(1/(1 + 2μλ)) Vᵀ``, whose error contracts the residuals by
    about ``nε·cond`` a step. Returns ``(μ, y)`` or ``None``; only a candidate (the caller
    checks it and bounds it).
    """
    fa = getattr(leaf, "_f_accurate", None)
    if fa is None or obj.mus is not None:
        return None
    Q, q, _ = form
    lam, V = pencil[0], pencil[1]
    W, x = obj.W, obj.x
    centre = getattr(leaf, "center", None)
    for _ in range(8):
        if centre is not None and getattr(leaf, "shape", None) is Q:
            d, de = _two_diff(y, centre)  # y - c exactly, as d + de
            g = 2.0 * (matvec_accurate(Q, d) + Q @ de)
        else:
            g = 2.0 * matvec_accurate(Q, y) + q
        e, ee = _two_diff(y, x)
        F1 = matvec_accurate(W, e) + W @ ee + mu * g
        F2 = fa(y)
        if not (math.isfinite(F2) and np.all(np.isfinite(F1))):
            return None
        dinv = 1.0 / (1.0 + 2.0 * mu * lam)
        a = V @ (dinv * (V.T @ F1))
        bv = V @ (dinv * (V.T @ g))
        gb = float(g @ bv)
        if not gb > 0:
            return None
        dmu = (F2 - float(g @ a)) / gb
        dy = -(a + bv * dmu)
        mu_new = mu + dmu
        if not mu_new > 0:
            return None
        y = y + dy
        done = abs(dmu) <= 1e-15 * mu and float(np.abs(dy).max()) <= 1e-15 * (
            float(np.abs(y).max()) + 1.0)
        mu = mu_new
        if done:
            break
    return mu, y


def _pencil(Q, H):
    """Return the frame ``(λ, V, None)`` of the pencil ``(Q, H)``: ``VᵀHV = I``, ``VᵀQV = diag(λ)``.

    ``None`` if the decomposition fails; the third entry (``Vᵀq``) is left to the caller.
    """
    try:
        lam, V = eigh_pencil(Q, H)
    except (np.linalg.LinAlgError, ValueError):
        return None
    return np.maximum(lam, 0.0), V, None


def _with_quadric(obj: Objective, mu: float, form, pencil) -> Objective:
    """``obj + μ q`` built from the pencil's frame: ``(H + 2μQ)⁻¹ = V diag(1/(1 + 2μλ)) Vᵀ``.

    Its condition number is bounded by ``cond(H)·max(1 + 2μλ)/min(1 + 2μλ)`` (an upper bound:
    the rounding margins it scales only grow), so no eigenvalues are computed again.
    """
    Q, q, c = form
    lam, V = pencil[0], pencil[1]
    d = 1.0 + 2.0 * mu * lam
    cond0 = max((obj.err - 1e-14) / _EPS64, 1.0)
    if obj.mus is None:
        stack = (np.array([float(mu)]), Q[None], q[None], np.array([float(c)]))
    else:
        stack = (np.append(obj.mus, mu), np.concatenate([obj.Qs, Q[None]]),
                 np.vstack([obj.qs, q]), np.append(obj.cs, c))
    return Objective.lagrangian(obj.W, obj.x, obj.W @ obj.x, stack, obj.H + 2.0 * mu * Q,
                                (V / d) @ V.T, cond0 * float(d.max() / d.min()))


def _kkt_multiplier(piece, obj, y, sol, G0):
    """Estimate the multiplier of a piece's single curved leaf at a cut loop's QP point ``y``.

    Least squares on stationarity, ``∇obj(y) + G0ᵀλ + Aᵀν + μ∇q(y) = 0``, with the QP's own
    multipliers of the core rows (the cuts stand in for ``μ∇q``). Only a starting guess for the
    root search (``None`` when it has nothing to go on).
    """
    if sol is None or sol.lam is None or y is None:
        return None
    Q, q, _ = piece.curved_forms[0]
    gq = 2.0 * (Q @ y) + q
    nq = float(gq @ gq)
    if not nq > 0:
        return None
    r = obj.grad(y)
    m0 = G0.shape[0]
    if m0:
        r = r + G0.T @ sol.lam[:m0]
    if piece.A.shape[0] and sol.nu is not None:
        r = r + piece.A.T @ sol.nu
    mu = -float(gq @ r) / nq
    return mu if math.isfinite(mu) and mu > 0 else None


class ConvexSolver:
    """Minimise a convex quadratic over one piece's core intersected with extra rows.

    Its state: one cut pool per piece (cuts valid everywhere: reused by later nodes), and the
    last node's rows stacked with its core's (a node asks for many Lagrangians over them).
    """

    def __init__(self, pieces, metric: Metric, oracle: QPOracle, feas_tol: float,
                 inf_radius: float, rel_gap: float = 1e-7):
        self.pull_gap = PULL_GAP * rel_gap
        self.pieces = pieces
        self.metric = metric
        self.oracle = oracle
        self.feas_tol = feas_tol
        self.inf_radius = inf_radius
        # outer cuts of curved core leaves, per piece; seeded with their bounding boxes (valid
        # outer approximations that also let an LP prove emptiness)
        self.pools = [list(pc.box_cuts) for pc in pieces]
        self._rows = (None, None, -1, None, None)  # the last node rows stacked with a core's
        self._leaf_px: dict = {}  # id(leaf) -> the leaf's own projection of x (x is fixed)

    def solve(self, k: int, Gx=None, hx=None, obj: Objective | None = None,
              certify: bool = True, limit: float = math.inf) -> Convex:
        """Minimise ``obj`` (default: the metric objective) over piece ``k``'s core ∩ extra rows.

        ``limit``: a problem with no point closer than this (in distance) counts as infeasible
        (the incumbent's distance); ``certify=False`` skips certificates of infeasibility (an
        incumbent search, where an infeasible QP just gives no point).
        """
        piece = self.pieces[k]
        if obj is None:
            obj = self.metric.objective
        limit = min(limit, self.inf_radius)
        H, f = obj.H, obj.f
        if Gx is None:
            G0, h0 = piece.G, piece.h
        elif self._rows[0] is Gx and self._rows[1] is hx and self._rows[2] == k:
            G0, h0 = self._rows[3], self._rows[4]  # the same node rows again (Lagrangians)
        else:
            G0, h0 = np.vstack([piece.G, Gx]), np.concatenate([piece.h, hx])
            self._rows = (Gx, hx, k, G0, h0)
        pool = self.pools[k]
        tol = 0.1 * self.feas_tol
        best_bound = -math.inf
        y = sol = None
        fallback = None
        W = self.metric.user_metric
        formless = [leaf for leaf, form in zip(piece.curved, piece.curved_forms, strict=True)
                    if form is None]
        mu_kkt = None
        if piece.curved and all(form is not None for form in piece.curved_forms):
            # one quadric leaf at a time (the others dropped: a relaxation, so its bound is
            # valid), accepted only when its answer satisfies them all: the most violated
            # leaves at the objective's own minimiser first
            order = [0]
            if len(piece.curved) > 1:
                y0 = -(obj.Hinv @ obj.f)
                viol = [float(lf.residual(y0.reshape(1, -1))[0]) for lf in piece.curved]
                order = sorted(range(len(viol)), key=lambda i: -viol[i])[:MAX_KKT_LEAVES]
            mus = []
            shared: dict = {}  # the rows' own QP, the same for every leaf tried
            for i in order:
                out, bb, mu = self._single_quadric(piece, G0, h0, obj, certify, limit, i,
                                                   shared)
                best_bound = max(best_bound, bb)
                mus.append(mu)
                if len(piece.curved) == 1:
                    mu_kkt = mu
                if out is not None:
                    return out
            if 1 < len(piece.curved) <= (MAX_DUAL_LEAVES if H.shape[0] >= 3 else 4):
                # several leaves active at once: Newton on their joint dual (with rows: on the
                # subspace of the rows active at the QP of its multipliers)
                if G0.shape[0] == 0 and piece.A.shape[0] == 0:
                    out = self._quadrics_dual(piece, obj, best_bound)[0]
                elif not (piece.reverse or piece.disjunctions):
                    # with rows: convex pieces only (in a search, nodes whose leaves are not
                    # active together, or empty, would pay its QPs for nothing)
                    out, best_bound = self._quadrics_rows(piece, G0, h0, obj, best_bound)
                else:
                    out = None
                if out is not None:
                    return out
        for rnd in range(MAX_CUT_ROUNDS):
            if rnd == SWITCH_ROUND and len(piece.curved) == 1 and piece.curved_forms[0] is not None:
                # without the cut pool: a stale cut can pin y(μ) just outside the leaf
                est = _kkt_multiplier(piece, obj, y, sol, G0)
                out = self._single_curved(piece, 0, G0, h0, obj, best_bound,
                                          est if est is not None else mu_kkt)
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
            sol = self.oracle.solve(H, f, G, h, piece.A, piece.b)
            if sol is None or sol.status is QPStatus.FAILED:
                return Convex("unknown", y, best_bound, exact=False)
            if sol.status is QPStatus.INFEASIBLE:
                if not certify:
                    return Convex("unknown", None, -math.inf, exact=False)
                verdict = self.oracle.certify_infeasible(obj, G, h, piece.A, piece.b, sol, limit)
                if verdict is None:
                    return Convex("infeasible", None, math.inf)
                if isinstance(verdict, Convex):
                    verdict.bound = max(verdict.bound, best_bound)
                    return verdict
                sol = verdict  # another backend solved it
            y = sol.y
            bnd = dual_bound(obj, G, h, piece.A, piece.b, sol.lam, sol.nu, sol.y)
            best_bound = max(best_bound, bnd)
            new = False
            if formless and self._core_ok(piece, y):
                return Convex("ok", y, best_bound, exact=True)  # as close as the bound
            if formless and max(lf.residual(y.reshape(1, -1))[0] for lf in formless) > tol:
                # cheap first (no solve): a point pulled into the leaves, which ends the loop
                # when it closes the gap (it is feasible, checked, and the bound stands); else
                # a cut the leaf found before, if it is deep (it cuts off at least half of
                # y's distance to the pulled point: a bound on y's distance to the leaf); only
                # then the leaves' own cuts
                z = self._cheap_pull(piece, y)
                if z is not None:
                    vz = obj.value(z)
                    if vz - best_bound <= self.pull_gap * max(abs(vz), abs(best_bound)):
                        return Convex("ok", z, best_bound, exact=True)
                # the first round cuts at y's own projection (for a projection, the tangent at
                # the leaf's nearest point to x: the cut that closes fastest)
                for leaf in formless if rnd else ():
                    zl = leaf.pull(y)
                    if zl is None:
                        continue
                    c = leaf.known_cut(y, max(tol, 0.5 * float(np.linalg.norm(y - zl))))
                    if c is not None:
                        pool.append(c)
                        new = True
            if not new:
                for leaf in piece.curved:
                    c = leaf.cut(y, tol, W)
                    if c is not None:
                        pool.append(c)
                        new = True
            if len(pool) > MAX_POOL:
                del pool[: len(pool) - MAX_POOL]
            if not new:
                Y = y.reshape(1, -1)
                if all(lf.residual(Y)[0] <= self.feas_tol for lf in piece.curved):
                    return Convex("ok", y, best_bound, exact=True)
                break  # no cut separates y, yet it is not inside (a solver-accuracy gap)
        out = self.pulled(piece, y, best_bound, obj)
        if fallback is not None and (not out.exact or self.metric.dist(fallback.y)
                                     < self.metric.dist(out.y)):
            fallback.bound = max(fallback.bound, out.bound)
            return fallback
        return out

    def _cheap_pull(self, piece, y):
        """``y`` pulled into each curved leaf without a solve, if that lands in the core.

        Quadratic leaves along the segment to their interior point (exact arithmetic on the
        form), the others by their own :meth:`~proxreg.ConvexSet.pull`; ``None`` when a leaf
        cannot, or the point misses the core (checked by every leaf's residual).
        """
        z = y
        for leaf, form in zip(piece.curved, piece.curved_forms, strict=True):
            if form is None:
                z = leaf.pull(z)
            else:
                z = _pull_quadratic(leaf, form, z)
            if z is None:
                return None
        return z if self._core_ok(piece, z) else None

    def _core_ok(self, piece, y) -> bool:
        Y = y.reshape(1, -1)
        return max([lf.residual(Y)[0] for lf in piece.leaves], default=-1.0) <= self.feas_tol

    def _kkt_point(self, piece, y, om, G, h, A, b, E, act, tol_r):
        """Return ``(y, bound)`` for a candidate ``y`` of the Lagrangian ``om``, or ``None``.

        ``y`` within the rows (``tol_r``) is :meth:`_nudged` into the core (``om`` may be a
        function that builds the Lagrangian: called only then); the rows' multipliers are read
        from stationarity on the active rows ``E`` (``act`` of ``G``, then
        ``A``) by least squares, and ``bound`` is proxreg's dual bound at them
        (:func:`dual_bound`: valid for any multipliers).
        """
        m = G.shape[0]
        if m and float(np.max(G @ y - h)) > tol_r:
            return None
        y = self._nudged(piece, y)
        if y is None or (m and float(np.max(G @ y - h)) > tol_r):
            return None
        if callable(om):
            om = om()  # the Lagrangian built only for a candidate that got this far
        lam = np.zeros(m)
        nu = np.zeros(A.shape[0])
        if E.shape[0]:
            w = np.linalg.lstsq(E.T, -om.grad(y), rcond=None)[0]
            na = int(act.sum())
            lam[act], nu = w[:na], w[na:]
        return y, dual_bound(om, G, h, A, b, lam, nu, y)

    def _nudged(self, piece, y):
        """Return ``y`` if it satisfies the core, else ``y`` moved a hair inside (or ``None``).

        Moved towards the curved leaves' interior points until it does (``None`` when that
        takes more than ~1e-6 of its distance to them). A candidate from a pencil frame of a
        badly conditioned quadric (semi-axes 1e-2 … 1e2) lands on the leaf to the frame's
        rounding, which the leaf's own residual can read as a violation of a few ``feas_tol``;
        the point moved inside keeps its objective to ~1e-11.
        """
        if self._core_ok(piece, y):
            return y
        z = y
        for leaf, form in zip(piece.curved, piece.curved_forms, strict=True):
            r = float(leaf.residual(z.reshape(1, -1))[0])
            if r <= 0:
                continue
            if form is not None and r <= 1e-6 * (float(np.abs(z).max()) + 1.0):
                w = _normal_step(leaf, form, z)  # (a hair outside: its residual bounds the move)
                if w is not None:
                    z = w
                    continue
            p = leaf.interior_point()
            if p is None:
                return None
            dist = float(np.linalg.norm(z - p))
            if not (dist > 0 and r <= 1e-6 * dist):
                return None
            for k in range(8):
                w = p + (1.0 - (2.0 ** k) * 2.0 * r / dist) * (z - p)
                if float(leaf.residual(w.reshape(1, -1))[0]) <= 0:
                    z = w
                    break
            else:
                return None
        return z if self._core_ok(piece, z) else None

    def _quadrics_dual(self, piece, obj: Objective, best_bound: float, G=None, h=None,
                       act=None):
        """Several quadric leaves: maximise their joint dual function by Newton.

        ``g(μ) = min_y obj(y) + Σμᵢqᵢ(y)`` (over the affine subspace of the rows ``act`` of
        ``G y <= h`` held as equalities, and the piece's equalities, when given) is concave with
        gradient ``qᵢ(y(μ))`` and Hessian ``-J M⁻¹ Jᵀ`` (``M = H + 2ΣμᵢQᵢ`` on the subspace, ``J``
        the leaves' gradients at ``y(μ)``); projected Newton steps on ``μ >= 0`` with a
        backtracking line search on ``g``. ``y(μ)`` is accepted when it satisfies every row and
        leaf and proxreg's dual bound at that ``μ`` (and the rows' multipliers from stationarity)
        closes the gap (weak duality, whatever ``μ``). Returns ``(answer or None, last μ)``; no QP.
        """
        forms = piece.curved_forms
        k = len(forms)
        Qs = np.array([f[0] for f in forms])
        qs = np.array([f[1] for f in forms])
        cs = np.array([f[2] for f in forms])
        H, f = obj.H, obj.f
        A, b = piece.A, piece.b
        if G is None:
            G = np.zeros((0, H.shape[0]))
            h = np.zeros(0)
        m = G.shape[0]
        if act is None:
            act = np.zeros(m, dtype=bool)
        E = np.vstack([G[act], A]) if A.shape[0] else G[act]
        e = np.concatenate([h[act], b]) if A.shape[0] else h[act]
        if E.shape[0]:
            # y = yp + N z on the subspace E y = e
            U, sv, Vt = np.linalg.svd(E)
            rank = int(np.sum(sv > 1e-12 * sv[0])) if sv.size else 0
            if rank == 0:
                return None, None
            yp = Vt[:rank].T @ ((U[:, :rank].T @ e) / sv[:rank])
            if float(np.max(np.abs(E @ yp - e))) > 1e-9 * (1.0 + float(np.max(np.abs(e)))):
                return None, None  # inconsistent rows
            N = Vt[rank:].T
            if N.shape[1] == 0:
                return None, None
            Hs = N.T @ H @ N
            fs = N.T @ (H @ yp + f)
            Qz = np.einsum("ji,kjl,lm->kim", N, Qs, N)
            qz = (2.0 * np.einsum("kij,j->ki", Qs, yp) + qs) @ N
        else:
            N = None
            yp = None
            Hs, fs, Qz, qz = H, f, Qs, qs
        tol_r = 0.1 * self.feas_tol
        nz = Hs.shape[0]
        Qzf = Qz.reshape(k, nz * nz)

        def at(mu):
            if not float(mu.max()) <= MAX_DUAL_MU:
                return None  # a multiplier running off: the dual has no maximiser there
            M = Hs + (2.0 * mu @ Qzf).reshape(nz, nz)
            with np.errstate(over="ignore", invalid="ignore"):
                try:
                    z = np.linalg.solve(M, -(fs + mu @ qz))
                except np.linalg.LinAlgError:
                    return None
                y = z if N is None else yp + N @ z
                if not np.all(np.isfinite(y)):
                    return None
                Qy = Qs @ y
                val = np.einsum("ki,i->k", Qy, y) + qs @ y + cs
                if not np.all(np.isfinite(val)):
                    return None
                g = obj.value(y) + float(mu @ val)
                J = 2.0 * Qy + qs
            if not math.isfinite(g):
                return None
            return M, y, val, (J if N is None else J @ N), g

        mu = np.ones(k)
        cur = at(mu)
        if cur is None:
            return None, None
        for _ in range(60):
            M, y, val, J, g = cur

            def om_of(mu=mu):
                on = mu > 0
                if not on.any():
                    return obj
                # one Lagrangian of every active leaf (its H⁻¹ and cond(H) computed once)
                st = (mu[on], Qs[on], qs[on], cs[on])
                if obj.mus is not None:  # obj's own terms kept
                    st = (np.concatenate([obj.mus, st[0]]), np.concatenate([obj.Qs, st[1]]),
                          np.vstack([obj.qs, st[2]]), np.concatenate([obj.cs, st[3]]))
                return Objective(obj.W, obj.x, stack=st)

            # a candidate is worth its Lagrangian (and its dual bound) only when it nearly
            # holds every leaf and the dual value g(μ) (the bound without its rounding
            # margin) nearly closes the gap to its value
            gn = np.sqrt(np.einsum("ij,ij->i", J, J)) if N is None else None
            v0 = obj.value(y)
            near = (v0 - g <= 1e-9 * max(abs(v0), abs(g))
                    and (gn is None or bool(np.all(val <= 1e-6 * (1.0 + float(np.abs(y).max()))
                                                   * gn))))
            got = (self._kkt_point(piece, y, om_of, G, h, A, b, E, act, tol_r) if near
                   else None)
            if got is not None:
                y, bnd = got
                bnd = max(best_bound, bnd)
                v = obj.value(y)
                if v - bnd <= 1e-10 * max(abs(v), abs(bnd)):
                    return Convex("ok", y, bnd, exact=True), mu
            free = (mu > 0) | (val > 0)
            if not free.any():
                return None, mu
            Jf = J[free]
            Hn = Jf @ np.linalg.solve(M, Jf.T)  # = -Hessian of g on the free multipliers
            try:
                if Hn.shape[0] <= Jf.shape[1] or Jf.shape[1] < 3:
                    step = np.linalg.solve(Hn, val[free])
                else:  # more free leaves than dimensions: a singular Hessian, least norm
                    step = np.linalg.lstsq(Hn, val[free], rcond=None)[0]
            except np.linalg.LinAlgError:
                return None, mu
            if not np.all(np.isfinite(step)):
                return None, mu
            d = np.zeros(k)
            d[free] = step
            # the projected full step, then the longest step that keeps every μ >= 0 (a
            # multiplier reaching 0 there, no projection bending the step), then halving
            neg = d < 0
            t_max = float(np.min(mu[neg] / -d[neg])) if neg.any() else math.inf
            trials = [1.0] + ([t_max] if 0.0 < t_max < 1.0 else [])
            trials += [0.5 ** j for j in range(1, 30)]
            for t in trials:
                nxt = at(np.maximum(mu + t * d, 0.0))
                if nxt is not None and nxt[4] >= g - 1e-15 * abs(g):
                    break
            else:
                return None, mu
            new_mu = np.maximum(mu + t * d, 0.0)
            if np.array_equal(new_mu, mu):
                return None, mu
            mu, cur = new_mu, nxt
        return None, mu

    def _quadrics_rows(self, piece, G, h, obj: Objective, best_bound: float):
        """Several quadric leaves active together with rows, by their joint dual on a subspace.

        :meth:`_quadrics_dual` on the subspace of an active set read from one QP at its last
        multipliers (the leaves alone first; up to ``MAX_KKT_ROUNDS`` active sets). Returns
        ``(answer or None, best bound)``.
        """
        forms = piece.curved_forms
        A, b = piece.A, piece.b
        m = G.shape[0]
        act = np.zeros(m, dtype=bool)
        seen = {act.tobytes()}
        best = best_bound
        for _ in range(MAX_KKT_ROUNDS):
            out, mu = self._quadrics_dual(piece, obj, best, G, h, act)
            if out is not None:
                return out, max(best, out.bound)
            if mu is None:
                break
            om = obj
            for j, mj in enumerate(mu):
                if mj > 0:
                    om = om.plus_quadratic(float(mj), *forms[j])
            sol = self.oracle.solve(om.H, om.f, G, h, A, b)
            if sol is None or sol.status is not QPStatus.OPTIMAL:
                break
            best = max(best, dual_bound(om, G, h, A, b, sol.lam, sol.nu, sol.y))
            new = sol.lam > 0
            key = new.tobytes()
            if key in seen:
                break
            seen.add(key)
            act = new
        return None, best

    def _single_quadric(self, piece, G, h, obj: Objective, certify: bool = True,
                        limit: float = math.inf, i: int = 0, shared: dict | None = None):
        """One quadric leaf ``q(y) <= 0`` and linear rows, by the structure of their KKT system.

        With the active rows ``S`` known, the minimiser is that of one quadric on the affine
        subspace ``G_S y = h_S, A y = b``: a secular equation in the quadric's multiplier ``μ``,
        no QP (:func:`_secular`). ``S`` starts empty (the leaf alone), and is otherwise read
        from one QP at the current ``μ`` (Hessian ``H + 2μQ``), whose active rows are those of
        the answer when ``μ`` is right. A candidate is accepted when it satisfies every row and
        leaf and the dual function, evaluated by proxreg at ``μ`` and the rows' multipliers
        (from stationarity), closes the gap to its value: weak duality, whatever the candidate.
        Returns ``(answer or None, best bound, last μ)``; ``None`` leaves the node to the cut
        loop (a rank-deficient or empty subspace, a failed QP, an active set seen before).
        ``i``: the piece's curved leaf taken; any others are dropped from the subproblem (a
        relaxation: the bound stays valid) and must hold at an accepted answer. ``shared``: the
        rows' own QP (without any leaf) kept across the leaves one call tries.
        """
        form = piece.curved_forms[i]
        Q, q, c = form
        A, b = piece.A, piece.b
        m = G.shape[0]
        tol_r = 0.1 * self.feas_tol
        act = np.zeros(m, dtype=bool)
        best = -math.inf
        mu = None
        seen = set()
        value = obj.value
        pencil = None
        leaf = piece.curved[i]
        if obj is self.metric.objective and isinstance(leaf, QuadraticLeaf):
            pen = leaf._pencil(self.metric.user_metric)  # cached by the leaf, per metric
            pencil = None if pen is None else pen[:3]
        else:
            pencil = _pencil(Q, obj.H)
        if pencil is None:
            return None, best, mu
        zero_first = bool(piece.reverse or piece.disjunctions)

        def attempt(act):
            """Return the secular candidate on ``act``'s subspace: (answer or None, (μ, obj+μq))."""
            nonlocal best
            E = np.vstack([G[act], A]) if A.shape[0] else G[act]
            e = np.concatenate([h[act], b]) if A.shape[0] else h[act]
            cand = _secular(obj.H, obj.f, form, E, e, pencil)
            if cand is None:
                return None, None
            mu_c, y = cand

            def closed(y, om):
                """Return the KKT point at ``y`` as the answer if its bound closes the gap."""
                nonlocal best
                got = self._kkt_point(piece, y, om, G, h, A, b, E, act, tol_r)
                if got is None:
                    return None
                y2, bnd = got
                best = max(best, bnd)
                val = value(y2)
                if val - best <= 1e-10 * max(abs(val), abs(best)):
                    return Convex("ok", y2, best, exact=True)
                return None

            om_c = _with_quadric(obj, mu_c, form, pencil) if mu_c > 0 else obj
            out = closed(y, om_c)
            if out is not None:
                return out, (mu_c, om_c)
            if (mu_c > 0 and E.shape[0] == 0 and pencil[1].shape[0] == y.shape[0]
                    and (m == 0 or float(np.max(G @ y - h)) <= tol_r)
                    and all(float(lf.residual(y.reshape(1, -1))[0]) <= self.feas_tol
                            for j, lf in enumerate(piece.curved) if j != i)):
                # the frame's candidate did not close, though it holds the rows and the other
                # leaves: refined against the leaf itself
                ref = _refine_kkt(leaf, form, obj, mu_c, y, pencil)
                if ref is not None:
                    mu_r, y_r = ref
                    om_r = _with_quadric(obj, mu_r, form, pencil)
                    out = closed(y_r, om_r)
                    if out is not None:
                        return out, (mu_r, om_r)
            return None, (mu_c, om_c)

        for rnd in range(MAX_KKT_ROUNDS):
            out, mo = attempt(act)
            if out is not None:
                return out, best, mo[0]
            if zero_first and rnd == 1:
                # the rows' own active set (read from the QP without the leaf) with the leaf
                # active too: the leaf often relieves one of those rows, and their subspace may
                # leave it no room at all (a vertex), so each subset without one row is tried
                # (no QP; its multiplier is not kept for the QP that follows)
                for j in np.flatnonzero(act):
                    sub = act.copy()
                    sub[j] = False
                    out, mo2 = attempt(sub)
                    if out is not None:
                        return out, best, mo2[0]
            if mo is None:
                break
            mu, om = mo
            # in a search (a piece with reverse constraints or unions of half-spaces, whose node
            # rows often keep the leaf inactive) the first QP is the rows' own, without the
            # leaf; else, and later, at the current μ
            qo = obj if rnd == 0 and zero_first else om
            if qo is obj and shared is not None and "rows" in shared:
                sol = shared["rows"]  # solved for another leaf of this piece already
            else:
                sol = self.oracle.solve(qo.H, qo.f, G, h, A, b)
                if qo is obj and shared is not None:
                    shared["rows"] = sol
            if sol is not None and sol.status is QPStatus.INFEASIBLE:
                # the rows alone (this QP has no leaf in it): as the cut loop would find it.
                # A bound for obj + μq (μ >= 0) is one for obj over the node (q <= 0 there)
                if not certify:
                    return Convex("unknown", None, -math.inf, exact=False), best, mu
                verdict = self.oracle.certify_infeasible(qo, G, h, A, b, sol, limit)
                if verdict is None:
                    return Convex("infeasible", None, math.inf), best, mu
                if isinstance(verdict, Convex):
                    verdict.bound = max(verdict.bound, best)
                    return verdict, best, mu
                sol = verdict  # another backend solved it
            if sol is None or sol.status is not QPStatus.OPTIMAL:
                break
            best = max(best, dual_bound(qo, G, h, A, b, sol.lam, sol.nu, sol.y))
            if (qo is obj and _qvalue(form, sol.y) <= 0
                    and self._core_ok(piece, sol.y)
                    and (m == 0 or float(np.max(G @ sol.y - h)) <= tol_r)):
                val = value(sol.y)  # the leaf is not active: the rows' own answer
                if val - best <= 1e-10 * max(abs(val), abs(best)):
                    return Convex("ok", sol.y, best, exact=True), best, mu
            new = sol.lam > 0
            key = new.tobytes()
            if key in seen:
                break
            seen.add(key)
            act = new
        return None, best, mu

    def _single_curved(self, piece, i: int, G, h, obj: Objective, best_bound, mu0=None):
        """One curved leaf ``q(y) <= 0`` and linear rows: root of ``φ(μ) = q(y(μ))``.

        ``y(μ)`` minimises ``obj(y) + μ q(y)`` over the linear rows (a QP with Hessian
        ``H + 2μQ``). ``φ`` is nonincreasing; at its root ``y(μ)`` is the solution. Every ``μ >= 0``
        gives a valid bound (the dual function, evaluated by proxreg), and every ``μ`` with
        ``φ(μ) <= 0`` gives a feasible point, so the bracket closes from both sides (Illinois
        regula falsi, superlinear). Returns ``None`` if a QP fails (the cut loop then goes on).
        """
        form = piece.curved_forms[i]
        Q, q, c = form
        A, b = piece.A, piece.b
        tol_f = 0.1 * self.feas_tol
        oracle = self.oracle

        def evaluate(mu):
            om = obj.plus_quadratic(mu, Q, q, c) if mu else obj
            sol = oracle.solve(om.H, om.f, G, h, A, b)
            if sol is None or sol.status is not QPStatus.OPTIMAL:
                return None
            bnd = dual_bound(om, G, h, A, b, sol.lam, sol.nu, sol.y)
            return _qvalue(form, sol.y), sol.y, bnd

        value = obj.value

        ev = evaluate(0.0)
        if ev is None:
            return None
        phi_lo, y_lo, bnd = ev
        best = max(best_bound, bnd)
        if phi_lo <= tol_f:
            return Convex("ok", y_lo, best, exact=True)
        lo, hi, grow = 0.0, 1.0, 8.0
        if mu0 is not None and 0.0 < mu0 < 1e11:
            # the cut loop's multiplier estimate: bracket the root tightly around it
            ev = evaluate(0.8 * mu0)
            if ev is None:
                return None
            if ev[0] > 0:
                lo, phi_lo, hi, grow = 0.8 * mu0, ev[0], 1.25 * mu0, 2.0
                best = max(best, ev[2])
            else:
                hi = 0.8 * mu0
        ev = evaluate(hi)
        if ev is None:
            return None
        while ev[0] > 0:
            lo, phi_lo = hi, ev[0]
            best = max(best, ev[2])
            hi *= grow
            if hi > 1e12:
                return None
            ev = evaluate(hi)
            if ev is None:
                return None
        phi_hi, y_hi, bnd = ev
        best = max(best, bnd)

        # best feasible point so far: y(hi), or a point of the infeasible side pulled into the
        # leaf (its violation is tiny near the root, so the pulled point is nearly optimal)
        y_best = y_hi if self._core_ok(piece, y_hi) else None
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
            cand = ym if pm <= 0 else self.pulled(piece, ym, best).y
            if cand is not None and self._core_ok(piece, cand) and (
                    y_best is None or value(cand) < value(y_best)):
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
            return Convex("ok", y_hi, best, exact=False)
        return Convex("ok", y_best, best, exact=True)

    def pulled(self, piece, y, bound, obj: Objective | None = None) -> Convex:
        """Pull ``y`` into each curved leaf along the segment to its interior point.

        Leaves without a quadratic form are pulled by their own projection (unless their
        solve-free :meth:`~proxreg.ConvexSet.pull` already lands within ``pull_gap`` of
        ``bound`` in ``obj``). Used when the cut loop stalls; the result is exact (feasible) if
        it satisfies the whole core.
        """
        cheap = None
        if obj is not None and any(form is None for form in piece.curved_forms):
            cheap = self._cheap_pull(piece, y)
            if cheap is not None:
                vz = obj.value(cheap)
                if vz - bound <= self.pull_gap * max(abs(vz), abs(bound)):
                    return Convex("ok", cheap, bound, exact=True)
        out = self._pulled_by_projection(piece, y, bound)
        if cheap is not None and (not out.exact or obj.value(cheap) < obj.value(out.y)):
            return Convex("ok", cheap, bound, exact=True)  # the closer of the two
        return out

    def _pulled_by_projection(self, piece, y, bound) -> Convex:
        z = y.copy()
        W = self.metric.user_metric
        for leaf, form in zip(piece.curved, piece.curved_forms, strict=True):
            if form is None:  # e.g. a CvxpySet: pulled without a solve, else its projection
                if leaf.residual(z.reshape(1, -1))[0] > self.feas_tol:
                    q = leaf.projection(z, W)
                    if q is not None:
                        z = q
                continue
            z2 = _pull_quadratic(leaf, form, z)
            if z2 is not None:
                z = z2
        Z = z.reshape(1, -1)
        core_v = max([lf.residual(Z)[0] for lf in piece.leaves], default=-1.0)
        for leaf, form in zip(piece.curved, piece.curved_forms, strict=True):
            if form is not None:
                continue
            # a leaf without a quadratic form (e.g. a CvxpySet): its own projection of x, if
            # the rest of the core holds there, is the core's exact answer (the core lies in
            # the leaf); the point pulled from y above is only near it
            key = id(leaf)
            if key not in self._leaf_px:  # one conic solve per leaf and search, not per node
                self._leaf_px[key] = leaf.projection(self.metric.x, W)
            q = self._leaf_px[key]
            if q is None:
                continue
            Q1 = q.reshape(1, -1)
            qv = max([lf.residual(Q1)[0] for lf in piece.leaves], default=-1.0)
            if qv <= self.feas_tol and (core_v > self.feas_tol
                                        or self.metric.dist(q) < self.metric.dist(z)):
                z, core_v = q, qv
        return Convex("ok", z if core_v <= self.feas_tol else y, bound,
                      exact=bool(core_v <= self.feas_tol))
