"""The incumbent (best feasible point) and the inner approximations that find one.

:class:`Incumbent` accepts a point only after checking it against the piece it belongs to. The
inner approximation (a convex-concave procedure) linearises each reverse constraint at a point:
the linearised half-space lies inside the constraint, so every solve gives a feasible point.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..backends import QPStatus
from .cuts import ConvexSolver
from .oracle import Metric

__all__ = ["Incumbent", "InnerApproximation"]

MAX_TIES = 16
TIE_APART = 1e-3  # ties closer than this (relative) are the same answer
EXTEND_ROUNDS = 30  # a run whose last round improved the incumbent goes on, up to this many
# (on pieces without curved leaves, whose rounds are one QP each)
TIE_BAND = 1e-2  # a run this close (relative) to the incumbent is heading for a tie, maybe
POLISH_BAND = 5e-2  # a root run ending this close is polished (its KKT point may be a tie)
MAX_RUNS = 4096  # inner-approximation runs remembered (then forgotten all at once)


class Incumbent:
    """The best feasible point found so far: ``y``, its distance ``d`` and its piece."""

    def __init__(self, pieces, metric: Metric, feas_tol: float):
        self.pieces = pieces
        self.metric = metric
        self.feas_tol = feas_tol
        self.y: np.ndarray | None = None
        self.d = math.inf
        self.piece = -1
        self.ties: list = []  # (piece, point): feasible points as close as the incumbent
        self._lin: dict = {}  # piece -> linear_data(piece), for violation

    def offer(self, k: int, y: np.ndarray) -> bool:
        """Accept ``y`` if it is feasible for piece ``k`` and better; return whether it was.

        A feasible point within 1e-6 (relative) of the incumbent's distance but not better is
        kept among ``ties`` (at most 16, distinct): a second answer of a tie.
        """
        if y is None or not np.all(np.isfinite(y)):
            return False
        d = self.metric.dist(y)
        if not d <= self.d * (1.0 + 1e-6):
            return False  # neither better nor a tie: no need to check it
        if self.violation(k, y) > self.feas_tol:
            return False
        return self._take(k, y, d)

    def violation(self, k: int, y: np.ndarray) -> float:
        """:meth:`~proxreg.normal_form.Piece.violation` of one point of piece ``k``.

        The same quantities (every leaf's residual, each reverse constraint's ``-g/‖∇g‖``,
        each disjunction's and mixed disjunction's least alternative violation), the reverse
        constraints evaluated with the piece's stacked frames (:func:`linear_data`) in a few
        array operations.
        """
        piece = self.pieces[k]
        if not piece.reverse:
            return float(piece.violation(y.reshape(1, -1))[0])
        data = self._lin.get(k)
        if data is None:
            data = self._lin[k] = linear_data(piece)
        Ls, C, lc, a, c0, _, _, _, linear = data
        P = y.reshape(1, -1)
        v = -math.inf
        for leaf in piece.leaves:
            v = max(v, float(leaf.residual(P)[0]))
        Z = (Ls @ (y - C)[:, :, None])[:, :, 0] + lc
        g = _add_rows(Z * Z) + (a @ y + c0 if linear else c0)
        grad = 2.0 * (Z[:, None, :] @ Ls)[:, 0, :]
        if linear:
            grad += a
        nrm = np.sqrt(_add_rows(grad * grad))
        with np.errstate(divide="ignore", invalid="ignore"):
            rv = np.where(nrm > 0, -g / np.where(nrm > 0, nrm, 1.0), -np.sign(g) * np.inf)
        rv = np.where(g == 0, 0.0, rv)
        v = max(v, float(rv.max()))
        if piece.disjunctions or piece.mixed:  # (the mixed ones' least alternative too)
            v = max(v, float(piece.disjunction_violations(y).max()))
        return v

    def offer_many(self, k: int, Y: np.ndarray) -> None:
        """:meth:`offer` each row of ``Y`` in turn, their feasibility checked all at once."""
        Y = Y[np.all(np.isfinite(Y), axis=1)]
        if not Y.shape[0]:
            return
        d = np.array([self.metric.dist(y) for y in Y])
        keep = d <= self.d * (1.0 + 1e-6)
        if not keep.any():
            return
        Y, d = Y[keep], d[keep]
        ok = self.pieces[k].violation(Y) <= self.feas_tol
        for y, dy in zip(Y[ok], d[ok], strict=True):
            if dy <= self.d * (1.0 + 1e-6):
                self._take(k, y, float(dy))

    def _take(self, k: int, y: np.ndarray, d: float) -> bool:
        """Take a feasible ``y`` within the tie band: the new incumbent if better, else a tie.

        An incumbent replaced by a point better by less than the band (the second answer of
        a tie, polished a hair closer) becomes a tie itself.
        """
        old = (self.piece, self.y, self.d)
        if self.accept(k, y, d):
            if (old[1] is not None and old[2] <= d * (1.0 + 1e-6)
                    and np.abs(old[1] - y).max() > TIE_APART * (1.0 + float(np.abs(y).max()))):
                self._tie(old[0], old[1])
            return True
        self._tie(k, y)
        return False

    def _tie(self, k: int, y: np.ndarray) -> None:
        """Keep ``y`` (feasible, within the band of the incumbent) among the ties if new.

        A point within ``TIE_APART`` (relative) of a kept tie is the same answer (a run
        converging to it offers many): it is not kept again.
        """
        if len(self.ties) < MAX_TIES:
            size = 1.0 + float(np.abs(y).max())
            if (np.abs(y - self.y).max() > TIE_APART * size
                    and all(np.abs(y - t).max() > TIE_APART * size for _, t in self.ties)):
                self.ties.append((k, y.copy()))

    def accept(self, k: int, y: np.ndarray, d: float) -> bool:
        """Take ``y`` (known feasible, at distance ``d``) if it is better."""
        if d < self.d:
            self.d, self.y, self.piece = d, y.copy(), k
            return True
        return False


def boundary_point(rc, y: np.ndarray) -> np.ndarray | None:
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


def ray_exit(piece, x: np.ndarray, y: np.ndarray) -> np.ndarray | None:
    """Return the first point past ``y`` on the ray from ``x`` outside every reverse hole.

    That is the first point of the ray from ``x`` through ``y``, from ``y`` on, that
    satisfies every reverse constraint (or ``None``). Along ``x + t(y - x)`` each ``g_j`` is
    a quadratic in ``t`` with a nonnegative leading coefficient, negative only between its two
    roots: the answer is the least ``t >= 1`` outside every such interval (pushed out by a
    relative 1e-9). Only a candidate: the incumbent checks it against the whole piece.
    """
    if not piece.reverse:
        return None
    dvec = y - x
    if not np.any(dvec):
        return None
    Ls, ls, a, c0 = piece.reverse_frames
    z0 = Ls @ x + ls
    w = Ls @ dvec
    qa = np.sum(w * w, axis=1)
    qb = 2.0 * np.sum(z0 * w, axis=1) + a @ dvec
    qc = np.sum(z0 * z0, axis=1) + a @ x + c0
    disc = qb * qb - 4.0 * qa * qc
    flat = qa == 0
    if np.any(flat & ((qb != 0) | (qc < 0))):
        return None  # linear along the ray, or the whole ray in a hole: no simple exit
    live = ~flat & (disc > 0)  # the others are >= 0 all along the ray
    if not live.any():
        return y.copy()
    # the two roots of each live quadratic without cancellation (q != 0 since disc > 0)
    sq = np.sqrt(np.where(live, disc, 1.0))
    q = np.where(live, -0.5 * (qb + np.copysign(sq, qb)), 1.0)
    r1 = np.where(live, q / np.where(live, qa, 1.0), np.inf)
    r2 = np.where(live, qc / q, np.inf)
    lo, hi = np.minimum(r1, r2), np.maximum(r1, r2)
    t = 1.0
    for _ in range(len(lo) + 1):  # each pass leaves one interval behind for good
        inside = (lo < t) & (t < hi)
        if not inside.any():
            return x + t * dvec
        t = float(hi[inside].max()) * (1.0 + 1e-9) + 1e-12
    return None


def linear_data(piece):
    """Return the data :func:`linearised_rows` reads for ``piece`` (computed once per piece).

    ``(Ls, C, lc, a, c0, scale, pushable, pinv, linear)``: the padded frames centred as
    :attr:`~proxreg.normal_form.Piece.reverse_centres` (``z_j = L_j (y - C_j) + l'_j``), the
    linear parts and constants, each constraint's length scale, which ones a radial push
    reaches the boundary of (no linear part, ``c0 < 0``), the frames' pseudo-inverses and
    whether any constraint has a linear part.
    """
    Ls, _, a, c0 = piece.reverse_frames
    C, lc = piece.reverse_centres
    linear = bool(np.any(a != 0))
    pushable = ~np.any(a != 0, axis=1) & (c0 < 0)
    return (Ls, C, lc, a, c0, np.sqrt(piece.reverse_scales2), pushable,
            piece.reverse_frame_pinv, linear)


def linearised_rows(piece, y: np.ndarray, data=None):
    """Rows ``G y <= h`` of every reverse constraint linearised, all at once.

    Each is linearised at ``y``, or where ``y`` violates it at :func:`boundary_point`:
    half-spaces inside the constraints (the inner approximation). Returns ``(None, None)`` when
    a gradient vanishes (no half-space). ``data``: :func:`linear_data` of the piece.
    """
    n = y.size
    if not piece.reverse:
        return np.zeros((0, n)), np.zeros(0)
    Ls, C, lc, a, c0, scale, pushable, pinv, linear = (
        linear_data(piece) if data is None else data)
    Z = (Ls @ (y - C)[:, :, None])[:, :, 0] + lc
    g = _add_rows(Z * Z) + (a @ y + c0 if linear else c0)
    push = pushable & (g < 0)
    at = None
    if push.any():
        idx = np.flatnonzero(push)
        Zp = Z[idx]
        nz = np.sqrt(_add_rows(Zp * Zp))
        small = nz < 1e-12 * scale[idx]
        if small.any():
            Zp[small] = 0.0
            Zp[small, 0] = 1.0
            nz[small] = 1.0
        Zb = Zp * (scale[idx] / nz)[:, None]
        at = np.empty_like(C)
        at[:] = y
        ap = y + (pinv[idx] @ (Zb - Zp)[:, :, None])[:, :, 0]
        at[idx] = ap
        Z[idx] = (Ls[idx] @ (ap - C[idx])[:, :, None])[:, :, 0] + lc[idx]
    grad = 2.0 * (Z[:, None, :] @ Ls)[:, 0, :]
    if linear:
        grad += a
    if not _add_rows(grad * grad).all():
        return None, None
    if at is None:  # linearised at y itself: g(y) - ∇g(y)ᵀy
        return -grad, _add_rows(Z * Z) + (a @ y if linear else 0.0) + c0 - grad @ y
    g0 = _add_rows(Z * Z) + (_add_rows(a * at) if linear else 0.0) + c0
    return -grad, g0 - _add_rows(grad * at)


def _add_rows(A):
    """``np.sum(A, axis=1)`` without the wrapper."""
    return np.add.reduce(A, axis=1)


class InnerApproximation:
    """Find feasible points of general pieces and offer them to the incumbent.

    Its only state: the runs already made (start, piece, rows), so that a run asked again (the
    root offers the point itself as the boundary point of every constraint it already
    satisfies) is answered from memory: its points were offered the first time.
    """

    def __init__(self, pieces, metric: Metric, convex: ConvexSolver, incumbent: Incumbent):
        self.pieces = pieces
        self.metric = metric
        self.convex = convex
        self.incumbent = incumbent
        self._runs: dict = {}
        self._lin: dict = {}  # piece -> linear_data(piece)
        self.flat: set = set()  # pieces whose curved leaves hold near the point (the search's)

    def _solve(self, k: int, G, h):
        """Return the point of one inner-approximation round, or ``None``.

        A piece without curved leaves is one QP over its core and the rows, called in place
        (what :meth:`ConvexSolver.solve <proxreg.engine.cuts.ConvexSolver.solve>` does
        for it without certificates, minus its bookkeeping and the dual bound nobody reads
        here); otherwise the convex solver's loop.
        """
        piece = self.pieces[k]
        if piece.curved and k not in self.flat:
            res = self.convex.solve(k, G, h, certify=False)
            return res.y if res.status == "ok" else None
        obj = self.metric.objective
        sol = self.convex.oracle.solve(obj.H, obj.f, np.vstack([piece.G, G]),
                                       np.concatenate([piece.h, h]), piece.A, piece.b)
        if sol is None or sol.status is not QPStatus.OPTIMAL or sol.y is None:
            return None
        return sol.y

    def ccp(self, k: int, y0: np.ndarray, rounds: int = 3, rows=None,
            deadline: float | None = None, polish: bool = False):
        """Inner convex approximation: linearise each reverse constraint, solve, repeat.

        Each solve gives a feasible point (the linearised half-spaces lie inside the reverse
        constraints), and the sequence decreases to a KKT point; it stops after ``rounds``
        solves or when a round gains less than 1e-10 relative, and when it is heading for a
        point no better than the incumbent. ``rows = (G, h)``: extra rows kept in every solve
        (a node's chosen faces). ``deadline``: a ``time.perf_counter()`` value after which no
        further round starts (the projection's time limit). ``polish``: a run that ends
        within ``POLISH_BAND`` of the incumbent without reaching it (the inner approximation
        converges linearly: a second answer of a tie is approached, not reached) has its last
        point polished to a KKT point (:func:`polish_kkt`) and offered. Returns the last point
        found (a feasible point of the piece, or ``None``).
        """
        key = (k, rounds, y0.tobytes(), None if rows is None else
               (rows[0].shape, rows[0].tobytes(), rows[1].tobytes()))
        if key in self._runs:
            # the same run again: the same points (the incumbent only got better, which can
            # only stop a run earlier), all offered already
            return self._runs[key]
        if len(self._runs) >= MAX_RUNS:
            self._runs.clear()
        out, complete = self._ccp(k, y0, rounds, rows, deadline)
        inc = self.incumbent
        if (polish and out is not None and inc.y is not None
                and self.metric.dist(out) <= inc.d * (1.0 + POLISH_BAND)):
            # a run stopped early is short of the boundary: constraints within 3 % count
            for tol in (1e-3, 3e-2):
                yp = polish_kkt(self.pieces[k], self.metric, out, tol=tol)
                if yp is not None:
                    self.incumbent.offer(k, yp)
                    break
        if complete:  # a run the deadline cut short is not remembered
            self._runs[key] = out
        return out

    def _ccp(self, k, y0, rounds, rows, deadline):
        piece = self.pieces[k]
        y = y0
        last = None
        improved = exited = False
        d_prev2 = d_prev = math.inf
        it = 0
        # rounds on curved cores cost a cut loop each: there a run is not extended, not
        # restarted, and stops once it is 0.1 % above the incumbent after three rounds
        cheap = not piece.curved or k in self.flat
        extend = EXTEND_ROUNDS if cheap else 0
        while it < rounds or (improved and it < extend):
            if deadline is not None and time.perf_counter() > deadline:
                return last, False
            data = self._lin.get(k)
            if data is None:
                data = self._lin[k] = linear_data(piece)
            Gl, hl = linearised_rows(piece, y, data)
            if Gl is None:
                return last, True
            if rows is not None and rows[0].shape[0]:
                Gl, hl = np.vstack([rows[0], Gl]), np.concatenate([rows[1], hl])
            if Gl.shape[0] == 0:
                return last, True
            yn = self._solve(k, Gl, hl)
            if yn is None:
                if it == 0 and not exited and cheap:
                    # the linearisations at the pushes out of several holes can exclude each
                    # other (a point inside two overlapping holes, pushed out of each on
                    # opposite sides): start again from where the ray from x through the
                    # point leaves every hole (a point outside all of them)
                    exited = True
                    ye = ray_exit(piece, self.metric.x, y)
                    if ye is not None:
                        self.incumbent.offer(k, ye)
                        y = ye
                        continue
                return last, True
            improved = self.incumbent.offer(k, yn)
            last = yn
            d = self.metric.dist(yn)
            if d >= d_prev * (1.0 - 1e-10):
                return last, True  # converged
            bound = self.incumbent.d * (1.0 + 1e-3)
            if it >= 2 and (d > bound if not cheap else (
                    d > self.incumbent.d * (1.0 + TIE_BAND)
                    and _limit_above(d_prev2, d_prev, d, bound))):
                return last, True  # heading for a worse local solution: not worth more rounds
            d_prev2, d_prev = d_prev, d
            y = yn
            it += 1
        return last, True

    def probe(self, k: int) -> None:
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
        if cands:
            self.incumbent.offer_many(k, np.array(cands))
        for c in cands[:4]:
            self.ccp(k, c, rounds=2)


def _limit_above(d0: float, d1: float, d2: float, bound: float) -> bool:
    """Whether a decreasing run ``d0 > d1 > d2`` is heading for a value above ``bound``.

    The run's limit is estimated by a geometric extrapolation of its last two decrements
    (``Δ2 = d1 - d2 = r Δ1``: the limit is ``d2 - Δ2 r / (1 - r)``), trusted only once they
    halve at least (``r <= 1/2``); a run whose decrements shrink slower may still go anywhere
    (a path around a hole speeds up before it settles), and is kept. Only a heuristic on when to
    stop looking: every point of the run was offered to the incumbent (checked there).
    """
    if not d2 > bound:
        return False
    s1, s2 = d0 - d1, d1 - d2
    if not (math.isfinite(s1) and s1 > 0.0) or s2 > 0.5 * s1:
        return False
    r = s2 / s1
    return d2 - s2 * r / (1.0 - r) > bound


def _active(piece, y: np.ndarray, tol: float = 1e-6):
    """Reverse constraints, core faces and quadratic curved leaves active at ``y``.

    Relative ``tol``. A curved leaf ``q(y) = yᵀQy + qᵀy + c <= 0`` enters as ``g = -q >= 0``
    (gradient ``-(2Qy + q)``, quadratic part ``-Q``): the same kind of constraint for the
    second-order arguments below, whose identities hold for any quadratic ``g``. Returns
    ``(act, rows, grads, Qs, gv, curv)``: gradients etc. in the order reverse, faces, curved.
    """
    vals = piece.reverse_values(y)
    act = np.flatnonzero(np.abs(vals / piece.reverse_scales2) <= tol)
    grads = [piece.reverse[j].gradient(y) for j in act]
    Qs = [piece.reverse[j].Q for j in act]
    gv = [float(vals[j]) for j in act]
    rows = []
    if piece.G.shape[0]:
        slack = piece.h - piece.G @ y
        for i in np.flatnonzero(np.abs(slack) <= 1e-9 * (1.0 + np.abs(piece.h))):
            grads.append(-piece.G[i])  # the face h - aᵀy >= 0
            Qs.append(None)
            gv.append(float(slack[i]))
            rows.append(int(i))
    curv = []
    for i, form in enumerate(piece.curved_forms):
        if form is None:
            continue
        Q, q, c = form
        Qy = Q @ y
        v = float(y @ Qy + q @ y + c)
        gr = 2.0 * Qy + q
        scale = float(np.linalg.norm(gr)) * (1.0 + float(np.abs(y).max()))
        if abs(v) <= tol * max(scale, 1e-300):
            grads.append(-gr)
            Qs.append(-Q)
            gv.append(-v)
            curv.append(i)
    return act, rows, grads, Qs, gv, curv


def _quadratic_curved(piece) -> bool:
    """Whether every curved leaf of the piece has a quadratic form (or there is none)."""
    return all(form is not None for form in piece.curved_forms)


def kkt_multipliers(piece, metric: Metric, y: np.ndarray):
    """Return multipliers ``μ >= 0`` of the reverse constraints at ``y`` (or ``None``).

    Least squares on the KKT stationarity of the active constraints and core faces; ``None``
    if none is active. Only a guess for the Lagrangian bound, evaluated there like anywhere.
    """
    if not piece.reverse:
        return None
    act, _, grads, _, _, _ = _active(piece, y)
    if act.size == 0 or len(grads) > y.size:
        return None
    coef = np.linalg.lstsq(np.array(grads).T, metric.W @ (y - metric.x), rcond=None)[0]
    mu = np.zeros(len(piece.reverse))
    mu[act] = np.maximum(coef[:act.size], 0.0)
    return mu if np.all(np.isfinite(mu)) else None


def polish_kkt(piece, metric: Metric, y: np.ndarray, steps: int = 8, tol: float = 1e-3):
    """Newton steps on the KKT system of the constraints active at ``y`` (as equalities).

    ``W(y - x) = Σ μ_j ∇g_j(y)``, ``g_j(y) = 0``: a local solution found by the inner
    approximation is accurate to its stopping rule only; a few Newton steps make it a KKT
    point to rounding. ``tol``: relative ``|g_j|`` (and face slack) below which a constraint
    counts as active. Returns the new point or ``None`` (the caller checks it like any other
    candidate).
    """
    if not piece.reverse or not _quadratic_curved(piece):
        return None
    W, x = metric.W, metric.x
    n = y.size
    # near-active too: an inner approximation can stop short of the boundary
    act, rows, grads, Qs, gv, curv = _active(piece, y, tol)
    forms = [piece.curved_forms[i] for i in curv]
    p = len(grads)
    if p == 0 or p > n:
        return None
    N = np.array(grads).T
    mu = np.linalg.lstsq(N, W @ (y - x), rcond=None)[0]
    for _ in range(steps):
        vals = piece.reverse_values(y)
        g = np.concatenate([vals[act], piece.h[rows] - piece.G[rows] @ y]) if rows else vals[act]
        if forms:
            g = np.concatenate([g, [-float(y @ Q @ y + q @ y + c) for Q, q, c in forms]])
        N = np.array([piece.reverse[j].gradient(y) for j in act] + [-piece.G[i] for i in rows]
                     + [-(2.0 * (Q @ y) + q) for Q, q, _ in forms]).T
        H = W.copy()
        for m_, Q in zip(mu, Qs, strict=True):
            if Q is not None:
                H = H - 2.0 * m_ * Q
        F = np.concatenate([W @ (y - x) - N @ mu, g])
        J = np.block([[H, -N], [N.T, np.zeros((p, p))]])
        try:
            step = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:
            return None
        y = y + step[:n]
        mu = mu + step[n:]
        if not np.all(np.isfinite(y)):
            return None
        if float(np.abs(step[:n]).max()) <= 1e-15 * (1.0 + float(np.abs(y).max())):
            break
    return y


def exclusion_ball(piece, metric: Metric, y: np.ndarray):
    """Return a ball around ``y`` inside which no feasible point is closer to ``x``.

    A second-order argument at a KKT point of ``min f(y) = ½(y-x)ᵀW(y-x)`` over the
    constraints active at ``y`` (reverse constraints ``g_j >= 0`` and faces of the core;
    dropping every other constraint is a relaxation). With ``δ = y' - y``, multipliers
    ``μ_j > 0`` (least squares, residual ``r``), ``N`` the active gradients, ``τ_j =
    g_j(y') >= 0`` on feasible points and ``H = W - 2Σμ_jQ_j``, the identity

        ``f(y') - f(y) = Σ μ_j (τ_j - g_j(y)) + ½δᵀHδ + rᵀδ``

    holds exactly (every g is quadratic). Split ``δ`` into ``b = |δ_N|`` along the range of
    ``N`` and ``a = |δ_T|`` across it: ``|τ| >= σ_min(N)·b - κ|δ|² - |g(y)|`` with ``κ =
    (Σ‖Q_j‖²)^½``, and ``½δᵀHδ >= ½h_T a² - η ab - ½ν b²`` (``h_T`` the smallest eigenvalue of
    ``H`` across ``N``, ``η``, ``ν`` the norms of its other blocks). Where ``σb >= 2κρ²`` the
    linear term wins for ``ρ <= μ_min σ / (2η + ν)``; elsewhere ``b < γρ²`` (``γ = 2κ/σ``) and
    the curvature ``h_T > 0`` across ``N`` wins for ``ηγρ + ½(h_T + ν)γ²ρ² <= ½h_T``. Within
    ``ρ0`` (the smaller of the two, halved for the rounding of the eigenvalues) every
    feasible point has ``f >= f(y) - Σμ_j|g_j(y)| - μ_min|g(y)| - |r|ρ0``.

    Returns ``(ρ0, bound on ½d²)`` or ``None`` (no strict KKT point, or no room).
    """
    if not piece.reverse or not _quadratic_curved(piece):
        return None
    W, x = metric.W, metric.x
    n = y.size
    _, _, grads, Qs, gv, _ = _active(piece, y)
    if not grads or len(grads) > n:
        return None
    # each active constraint divided by its gradient's length (the same feasible set): the
    # radius below mixes the constraints' gradients, multipliers and curvatures, and a face
    # (unit gradient) next to a hole whose g has units of length² would otherwise make the
    # radius depend on the set's scale
    gn = [float(np.linalg.norm(gr)) for gr in grads]
    if min(gn) == 0.0:
        return None
    grads = [gr / s_ for gr, s_ in zip(grads, gn, strict=True)]
    Qs = [None if Q is None else Q / s_ for Q, s_ in zip(Qs, gn, strict=True)]
    gv = [v / s_ for v, s_ in zip(gv, gn, strict=True)]
    N = np.array(grads).T
    gf = W @ (y - x)
    mu = np.linalg.lstsq(N, gf, rcond=None)[0]
    if not np.all(np.isfinite(mu)) or mu.min() <= 1e-9 * max(float(np.abs(mu).max()), 1e-300):
        return None  # not strictly complementary: no linear growth to rely on
    r = float(np.linalg.norm(gf - N @ mu))
    if r > 1e-8 * max(float(np.linalg.norm(gf)), 1e-300):
        return None  # not a KKT point of the active constraints
    H = W.copy()
    kap2 = 0.0
    for m_, Q in zip(mu, Qs, strict=True):
        if Q is not None:
            H = H - 2.0 * m_ * Q
            # ‖Q‖₂ of the symmetric part (the only part δᵀQδ sees)
            kap2 += float(np.abs(np.linalg.eigvalsh(0.5 * (Q + Q.T))).max()) ** 2
    H = 0.5 * (H + H.T)
    U, sv, _ = np.linalg.svd(N, full_matrices=True)
    p = N.shape[1]
    sigma = float(sv[-1])
    if sigma <= 1e-9 * float(sv[0]):
        return None
    PN, PT = U[:, :p], U[:, p:]
    HNN = PN.T @ H @ PN
    nu = max(0.0, -float(np.linalg.eigvalsh(HNN)[0]))
    kappa = math.sqrt(kap2)
    mumin = float(mu.min())
    if PT.shape[1]:
        HTT = PT.T @ H @ PT
        hT = float(np.linalg.eigvalsh(HTT)[0])
        if hT <= 1e-9 * float(np.abs(np.diag(H)).max()):
            return None  # not a strict local minimum across the active constraints
        eta = float(np.linalg.norm(PT.T @ H @ PN, 2))
    else:
        hT, eta = math.inf, 0.0
    rho1 = mumin * sigma / max(2.0 * eta + nu, 1e-300)
    if kappa == 0.0:
        rho2 = math.inf
    else:
        gam = 2.0 * kappa / sigma
        if math.isinf(hT):
            rho2 = 1.0 / gam
        else:
            A2 = 0.5 * (hT + nu) * gam * gam
            B1 = eta * gam
            rho2 = (-B1 + math.sqrt(B1 * B1 + 2.0 * A2 * hT)) / (2.0 * A2)
    # any smaller radius is as valid (both cases hold for every |δ| <= ρ0); a ball far larger
    # than the point's own scale settles nothing more, and its square must not overflow
    # (linear active constraints give ρ1 ≈ μσ/1e-300)
    cap = 1e6 * (1.0 + float(np.abs(y).max()) + float(np.abs(x).max()))
    rho0 = min(0.5 * min(rho1, rho2), cap)
    if not (rho0 > 0 and math.isfinite(rho0)):
        return None
    err = float(np.abs(mu) @ np.abs(gv)) + mumin * float(np.linalg.norm(gv)) + r * rho0
    d = y - x
    f0 = 0.5 * float(d @ W @ d)
    q = f0 - err - 1e-12 * (f0 + float(np.abs(mu).sum()) * (rho0 + kappa * rho0 ** 2))
    return rho0, q
