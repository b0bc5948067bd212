"""Lower bounds for reverse-convex constraints ``g_j(y) >= 0``.

- the secant of each ``z_i²`` over a node's box
  (:meth:`~proxreg.sets.reverse.ReverseConstraint.secant_row`);
- the Lagrangian ``min ½‖y-x‖²_W - Σ μ_j g_j(y)`` over a node's relaxation, a bound for any
  ``μ >= 0`` (weak duality), with ``μ`` searched by bisection on the supergradient;
- the floor of one constraint alone, ``min ½‖y-x‖²_W s.t. g(y) >= 0``, exact by the S-lemma;
- multipliers from the Shor SDP relaxation (Clarabel), used as a guess and evaluated like any
  other.
"""

from __future__ import annotations

import math

import numpy as np

from ..backends import QPStatus
from .cuts import ConvexSolver
from .oracle import _EPS64, Convex, Metric, Objective, _gamma, dual_bound, rows_part, to_dist

__all__ = ["ReverseBounds", "SdpBudget"]

FLOOR_GRID = 32  # points per step of the single-hole floor's bisection (one array evaluation)
SDP_MAX_DIM = 40  # the Shor SDP has (n+1)²/2 variables and a KKT system of about n⁴ entries:
# never built past this dimension (a 200-D instance needed more than 20 GB)
SDP_DEPTH, SDP_MAX, SDP_MISSES = 0, 0, 3  # nodes this shallow ask the Shor SDP for
# multipliers, at most SDP_MAX times per projection (about a millisecond each), and below
# the root only until SDP_MISSES calls in a row failed to close 5 % of the gap. Off by
# default: once the inner approximation finds both answers of a tie at the root, the root's
# SDP multipliers no longer pay for themselves (ties, clusters, enclosing clusters 2-6-D and
# the slow tags of the sweeps: the same or fewer nodes without it); SDP_MAX = 16 restores it


_LAPACK: tuple = ()


def _lapack():
    """LAPACK's ``dsyevd``, ``dpotrf``, ``dtrtri`` (SciPy's wrappers, imported on first use).

    On the small matrices of a node (n <= 8) ``numpy.linalg``'s checks and error-state
    context cost 3–10 times the factorisation itself. These return an ``info`` code instead
    of raising: the callers treat ``info != 0`` as a failed decomposition (no bound).
    """
    global _LAPACK
    if not _LAPACK:
        from scipy.linalg import lapack

        _LAPACK = (lapack.dsyevd, lapack.dpotrf, lapack.dtrtri)
    return _LAPACK


NEAR_HARD = 1e-6  # 1 - 2μw_max below this at the floor's multiplier: the top coordinate of
# its point has lost most of its digits (the hard case of the trust-region problem)

DIRECT = True  # pieces with a polyhedral core evaluate their Lagrangians and relaxations in
# place (:meth:`ReverseBounds._lagrangian_direct`); False: through the cut loop, as any piece
COND_MAX = 1e8  # a Lagrangian whose Hessian's condition number (bounded above) reaches this
# gives no bound: H⁻¹ is noise there, and the multiplier sits at the edge of its range
FLAT_CUTS = 2  # supporting half-spaces of the incumbent ball per Lagrangian (_lagrangian_flat)
SLAB_LIFT = 1.1  # the slab multiplier β lifts the Schur complement's least eigenvalue λ < 0 to
# (SLAB_LIFT - 1)|λ| (plus 1e-6 of the Hessian's scale) above zero
STEP_TRIES, STEP_SHRINK = 4, 0.25  # an ascent step that leaves the region where H(μ) can be
# made definite is shrunk by STEP_SHRINK, at most STEP_TRIES times


class SdpBudget:
    """When the (costly) Shor SDP is asked for multipliers: its only state is its own record."""

    def __init__(self):
        self.calls = 0
        self.helps = True
        self.misses = 0

    def allows(self, depth: int) -> bool:
        """Whether a node at ``depth`` may call the SDP."""
        return (depth == 0 or (depth <= SDP_DEPTH and self.helps)) and self.calls < SDP_MAX

    def record(self, depth: int, gained: bool) -> None:
        """Record one call and whether it closed at least 5 % of the gap."""
        self.calls += 1
        if gained:
            self.misses = 0
        elif depth > 0:
            self.misses += 1  # below the root only while it keeps paying off
            self.helps = self.misses < SDP_MISSES


class ReverseBounds:
    """Bounds for the reverse constraints of the pieces (state: a cache of ``μ`` limits)."""

    def __init__(self, pieces, metric: Metric, convex: ConvexSolver):
        self.pieces = pieces
        self.metric = metric
        self.convex = convex
        self.n = metric.x.size
        self._mu_max: dict = {}
        self._pdata: dict = {}  # piece -> its Lagrangians' fixed data (_piece_data)
        self.first = None  # (node rows, μ, lagrangian(μ), β, factor): a node's first Lagrangian
        self.direct = DIRECT  # polyhedral cores take _lagrangian_direct (False: the cut loop)
        self.flat: set = set()  # pieces whose curved leaves hold wherever a point can beat the
        # incumbent (Search._flat): their Lagrangians drop those leaves (a relaxation)
        self._mfactor = None  # (L⁻¹ with W = LLᵀ, the metric's margin, empty stacks)
        self._node_rows_u: tuple = (None, None, None)  # see _rows_in
        self._kdata: dict = {}  # (piece, rotated frame) -> _kernel_data
        self._sdata: dict = {}  # (piece, rotated frame, nonzero μ) -> _subset
        self.last_fac = None  # the factored Hessian of the last Lagrangian (_lagrangian_frame)
        self.best_fac = None  # ... of the best Lagrangian of the last ascent
        self.last_dual = None  # the last direct Lagrangian's dual data (see face_bounds)
        self.node_best = (-math.inf, None)  # (bound, dual data) of the best direct Lagrangian
        # since the search last reset it (at each node)
        self._knode: tuple = (None,)  # the last node's frame and its slab data
        self._node_rows: tuple = (None, None, -1, None, None)  # see _rows
        self._fdata: dict = {}  # rotated frame -> its slab products' fixed data (_frame_data)
        self.last_beta = 0.0  # β of the slab products in the last Lagrangian (0: none)
        self._absW = None  # |W| (the rounding of the Lagrangian's gradient)
        self._arows: tuple = (None, None, None)  # (rows G, |G|, |h|) of the last node
        self._aug: dict = {}  # id(stack of quadratics) -> it as (n+1)² forms (_augmented)
        self._ya = (np.ones(self.n + 1), np.ones(self.n + 1))  # (ŷ, |ŷ|) buffers
        self._nF: tuple = (None, 0.0)  # (F, ‖F‖_F) of the last Lagrangian
        self.best_beta = 0.0  # ... in the best Lagrangian of the last ascent

    # -- one reverse constraint alone (S-lemma: exact) ----------------------------------------
    def floor(self, rc):
        """``min ½‖y-x‖²_W  s.t. g(y) >= 0`` by its (exact) Lagrangian dual.

        Returns ``(distance lower bound, boundary points)``: the nearest point of ``g = 0``
        (two when the point lies on a mid-plane of the hole: both roots of the hard case),
        nearest first, or none.
        """
        m = self.metric
        x = m.x
        if m.identity:
            S = np.eye(self.n)
        else:
            S = np.linalg.cholesky(m.Winv)  # W⁻¹ = S Sᵀ, y = x + S u
        # in u: ½‖u‖² , g(x + S u) = uᵀ Qt u + qtᵀ u + ct
        Qt = S.T @ rc.Q @ S
        # g and ∇g at x from the constraint's own (centred) frame: the absolute form
        # xᵀQx + qᵀx + c cancels ‖c‖² against r² for a small ball away from the origin
        qt = S.T @ rc.gradient(x)
        ct = float(rc.value(x.reshape(1, -1))[0])
        if ct >= 0:
            return 0.0, [x.copy()]
        w, U = np.linalg.eigh(0.5 * (Qt + Qt.T))
        p = U.T @ qt
        wmax = float(w.max())
        if wmax <= 1e-14:
            # g linear in u: distance to a half-space
            nq = float(np.linalg.norm(qt))
            if nq == 0:
                return math.inf, []
            u = qt * (-ct / nq**2)
            return -ct / nq * (1 - 1e-12), [x + S @ u]
        mu_max = 1.0 / (2.0 * wmax)
        if float(w.max() - w.min()) <= 1e-14 * wmax:
            # isotropic (outside a ball in its metric): g = w‖u - cu‖² - w R² with a closed-form
            # distance R - ‖cu‖ from u = 0 (inside, since ct < 0) and radial boundary point
            cu = -p / (2.0 * wmax)
            R = math.sqrt(max(float(cu @ cu) - ct / wmax, 0.0))
            ncu = float(np.linalg.norm(cu))
            dirn = -cu / ncu if ncu > 0 else np.eye(self.n)[0]
            uu = cu + R * (1 + 1e-15) * dirn
            return max(R - ncu, 0.0) * (1 - 1e-12), [x + S @ (U @ uu)]

        def u_of(mu):
            return mu * p / (1.0 - 2.0 * mu * w)

        def qval(mu):
            uu = u_of(mu)
            return float(0.5 * uu @ uu - mu * (np.sum(w * uu * uu) + p @ uu + ct))

        # bisection on the increasing g(u(μ)) over [0, μ_max), FLOOR_GRID points at a time:
        # the bracket keeps g(lo) < 0 <= g(hi) (a NaN counts as >= 0), down to rounding
        lo, hi = 0.0, mu_max
        frac = np.arange(1, FLOOR_GRID) / FLOOR_GRID
        with np.errstate(all="ignore"):
            for _ in range(64):
                mids = lo + (hi - lo) * frac
                mids = mids[(mids > lo) & (mids < hi)]
                if not mids.size:
                    break
                Um = mids[:, None] * p / (1.0 - 2.0 * mids[:, None] * w)
                neg = (Um * Um) @ w + Um @ p + ct < 0
                j = int(np.argmin(neg)) if not neg.all() else mids.size
                lo_new = float(mids[j - 1]) if j > 0 else lo
                hi_new = float(mids[j]) if j < mids.size else hi
                if lo_new == lo and hi_new == hi:
                    break
                lo, hi = lo_new, hi_new
        with np.errstate(all="ignore"):
            bound_q = qval(lo)
            bound_q = bound_q if bound_q > 0 else 0.0  # (NaN: no bound)
            pts = []
            if hi < mu_max:
                uh = u_of(hi)
                if float(np.sum(w * uh * uh) + p @ uh + ct) >= 0:
                    pts.append(uh)
            # the (near-)hard case: μ* at, or within rounding of, 1/(2 w_max), where
            # 1 - 2μw_max has no digits left and u_of's top coordinates are noise. The other
            # coordinates at μ = lo are accurate; the top one is a root of g along its axis,
            # and both roots are boundary points (a point on an ellipsoid's mid-plane has two
            # answers): each is a candidate, the nearest first
            i = int(np.argmax(w))
            ul = u_of(lo) if not pts or 1.0 - 2.0 * hi * wmax < NEAR_HARD else None
        if ul is not None:
            with np.errstate(all="ignore"):
                ul[w >= wmax * (1.0 - 1e-9)] = 0.0
                rest = float(np.sum(w * ul * ul) + p @ ul + ct)
                disc = p[i] * p[i] - 4.0 * w[i] * rest
                if disc >= 0 and math.isfinite(disc):
                    sq = math.sqrt(disc)
                    # the roots without cancellation: t1·t2 = rest/w_i
                    t1 = -(p[i] + math.copysign(sq, p[i])) / (2.0 * w[i])
                    for t in (t1, (rest / w[i]) / t1 if t1 != 0 else -t1):
                        uu = ul.copy()
                        uu[i] = t
                        pts.append(uu)
        pts = [v for v in pts if math.isfinite(float(v @ v))]
        pts.sort(key=lambda v: float(v @ v))
        return to_dist(bound_q), [x + S @ (U @ v) for v in pts]

    # -- Lagrangian bounds over a node ---------------------------------------------------------
    def _piece_data(self, k: int):
        """Return piece ``k``'s fixed Lagrangian data, computed once.

        The stacked quadratics flattened (``H(μ)`` in one product) and the centred frames (the
        values ``g_j`` at a point).
        """
        pd = self._pdata.get(k)
        if pd is None:
            piece = self.pieces[k]
            Qs, qs, cs = piece.reverse_quadratics
            Ls, _, a, c0 = piece.reverse_frames
            C, lc = piece.reverse_centres
            n = self.n
            pd = self._pdata[k] = (Qs.reshape(Qs.shape[0], n * n), Qs, qs, cs, Ls, C, lc, a, c0,
                                   not (lc.any() or a.any()))
        return pd

    def values(self, k: int, y: np.ndarray) -> np.ndarray:
        """Return ``g_j(y)`` of piece ``k``'s reverse constraints at ``y``.

        In their centred frames, as :meth:`~proxreg.normal_form.Piece.reverse_values`.
        """
        _, _, _, _, Ls, C, lc, a, c0, centred = self._piece_data(k)
        if centred:  # (no offsets, no linear parts: the same numbers without adding zeros)
            Z = np.einsum("kij,kj->ki", Ls, y - C)
            return np.einsum("ki,ki->k", Z, Z) + c0
        Z = np.einsum("kij,kj->ki", Ls, y - C) + lc
        return np.einsum("ki,ki->k", Z, Z) + a.dot(y) + c0

    def _frame_data(self, R, axes):
        """Return the parts of a rotated frame's slab products that no node changes."""
        key = (id(R), axes.tobytes())
        fd = self._fdata.get(key)
        if fd is None or fd[0] is not R:
            N = np.flatnonzero(axes)
            T = np.flatnonzero(~axes)
            Rn = R[:, N]
            fd = self._fdata[key] = (R, R.T.copy(), N, T, Rn, Rn @ Rn.T,
                                     np.einsum("ik,jk->kij", Rn, Rn), np.ix_(T, T),
                                     np.ix_(T, N), np.ix_(N, N), (N, N))
        return fd

    def lagrangian(self, k: int, Gx, hx, mu: np.ndarray, limit: float, frame=None, fac=None):
        """``min ½‖y-x‖²_W - Σ μ_j g_j(y) - Σ β_i s_i(y)`` over the node's relaxation.

        For a feasible ``y`` every ``g_j(y) >= 0``, so the objective is at most ``½‖y-x‖²_W``;
        the minimum over a superset of the node is therefore a lower bound on the node (weak
        duality), for any ``μ >= 0``.

        ``frame = (R, lo, hi, axes)``: the node is a box ``lo <= Rᵀy <= hi`` (``R``
        orthonormal) and ``axes`` marks the columns of ``R`` that may carry a slab product
        ``s_i(y) = (r_iᵀy - lo_i)(hi_i - r_iᵀy) >= 0`` (a valid quadratic inequality on the node).
        When ``H(μ) = W - 2Σμ_jQ_j`` is indefinite, multipliers ``β_i >= 0`` on those products
        add ``2β_i r_i r_iᵀ`` to it (the Schur complement over the other axes decides how much):
        the bound stays weak duality, and it loses at most ``Σ β_i (hi_i - lo_i)²/4``, which
        halves the branching along those axes shrinks fourfold. Returns ``(bound on ½d², y, g
        values)`` or ``None`` when no definite ``H`` is found or the QP fails. ``limit``: the
        incumbent's distance.

        Pieces without curved leaves take :meth:`_lagrangian_direct` (one QP and its dual
        bound evaluated in place), the others :meth:`_lagrangian_generic` (the cut loop).
        ``fac``: a :attr:`last_fac` of an earlier call (its factored Hessian, used only if it
        was made for the same piece, frame and ``μ``).
        """
        if self.direct and not self.pieces[k].curved:
            return self._lagrangian_direct(k, Gx, hx, mu, limit, frame, fac)
        if self.direct and k in self.flat:
            return self._lagrangian_flat(k, Gx, hx, mu, limit, frame, fac)
        self.last_fac = None
        return self._lagrangian_generic(k, Gx, hx, mu, limit, frame)

    def _lagrangian_flat(self, k: int, Gx, hx, mu, limit: float, frame=None, fac=None):
        """:meth:`_lagrangian_direct` for a piece whose curved leaves hold on the incumbent ball.

        The leaves are dropped (a relaxation); where the QP's point lies outside the ball
        ``‖y - x‖_W <= limit``, the ball's supporting half-space at that direction (every
        point that can beat the incumbent satisfies it: the bound holds for them, which is
        all pruning needs) is added to the rows and the Lagrangian solved again, at most
        ``FLAT_CUTS`` times.
        """
        out = self._lagrangian_direct(k, Gx, hx, mu, limit, frame, fac)
        if not math.isfinite(limit):
            return out
        m = self.metric
        for _ in range(FLAT_CUTS):
            if out is None or out[1] is None:
                return out
            d = out[1] - m.x
            a = m.W @ d
            s = math.sqrt(max(float(d @ a), 0.0))
            if not s > limit * (1.0 + 1e-9):
                return out
            rhs = float(a @ m.x) + s * limit * (1.0 + 1e-9)
            rhs += 1e-12 * (float(np.abs(a) @ np.abs(m.x)) + s * limit)
            Gx = np.vstack([Gx, a[None, :]])
            hx = np.append(hx, rhs)
            fac = self.last_fac
            out = self._lagrangian_direct(k, Gx, hx, mu, limit, frame, fac)
        return out

    def _hessian(self, k: int, mu):
        """Return ``(-μ, H, Qs, qs, cs)`` of piece ``k``'s Lagrangian at ``μ``.

        ``H = W - 2 Σ μ_j Q_j`` and the stacked quadratics of the nonzero ``μ_j`` only (no copy
        of the stacked data when every ``μ_j`` is nonzero, the common case).
        """
        Qf, Qs, qs, cs, *_ = self._piece_data(k)
        W = self.metric.W
        mu = np.asarray(mu, dtype=float)
        nz = mu != 0
        n = W.shape[0]
        if mu.size and nz.all():
            neg = -mu
            return neg, W + 2.0 * (neg @ Qf).reshape(n, n), Qs, qs, cs
        neg = -mu[nz]
        H = W + 2.0 * (neg @ Qf[nz]).reshape(n, n) if neg.size else W
        return neg, H, Qs[nz], qs[nz], cs[nz]

    def _slab_shift(self, H, frame):
        """Return ``(H, Hu, β, frame data)`` with the slab products of ``frame`` added, or ``None``.

        ``Hu = RᵀHR`` (symmetrised). With slab products at hand ``H`` is mostly indefinite
        along the slab axes ``N``: the Schur complement over the other axes decides the
        shift ``β`` (no eigendecomposition of the indefinite ``H``), and ``H + 2βP`` is
        definite by that argument (the caller's factorisation checks it). ``None``: no ``β``
        makes it definite. Sets :attr:`last_beta` when ``β > 0``.
        """
        R, lo, hi, axes = frame
        fd = self._frame_data(R, axes)
        _, Rt, N, T, Rn, P, _, iTT, iTN, iNN, dNN = fd
        Hu = Rt @ H @ R
        Hu = 0.5 * (Hu + Hu.T)
        b = self._slab_beta(Hu, N, T, lo, hi, iTT, iTN, iNN)
        if b is None:
            return None
        if b > 0:
            H = H + (2.0 * b) * P
            Hu[dNN] += 2.0 * b
            self.last_beta = b
        return H, Hu, b, fd

    def _lagrangian_generic(self, k: int, Gx, hx, mu: np.ndarray, limit: float, frame=None):
        """:meth:`lagrangian` through the cut loop, for any piece (the reference path).

        One symmetric eigendecomposition decides definiteness and gives ``H⁻¹`` and its
        condition number (a second one only after slab products changed ``H``); the
        :class:`~proxreg.engine.oracle.Objective` is solved by
        :meth:`~proxreg.engine.cuts.ConvexSolver.solve`.
        """
        neg, H, Qs, qs, cs = self._hessian(k, mu)
        stack = (neg, Qs, qs, cs)
        self.last_beta = 0.0
        syevd = _lapack()[0]
        if frame is None:
            w, V, info = syevd(0.5 * (H + H.T), lower=1)
            if info != 0 or not w[0] > 1e-8 * w[-1]:
                return None  # (nearly) singular or indefinite, or failed: no useful bound
            Hinv = (V / w) @ V.T
        else:
            R, lo, hi, axes = frame
            sl = self._slab_shift(H, frame)
            if sl is None:
                return None
            H, Hu, b, fd = sl
            if b > 0:
                N, Rn, Qb = fd[2], fd[4], fd[6]
                stack = (np.concatenate([neg, np.full(N.size, b)]),
                         np.concatenate([Qs, Qb]),
                         np.concatenate([qs, -(lo[N] + hi[N])[:, None] * Rn.T]),
                         np.concatenate([cs, lo[N] * hi[N]]))
            w, V, info = syevd(Hu, lower=1)  # the eigenvalues of H, in the frame
            if info != 0 or not w[0] > 1e-8 * w[-1]:
                return None  # (nearly) singular, or failed: no useful bound
            RV = R @ V
            Hinv = (RV / w) @ RV.T
        # ½(y-x)ᵀW(y-x) - Σ μ_j g_j(y) (- Σ β_i s_i(y)), kept by its parts
        obj = Objective.lagrangian(self.metric.W, self.metric.x, self.metric.Wx, stack, H, Hinv,
                                   float(w[-1] / w[0]))
        res = self.convex.solve(k, Gx, hx, obj=obj, limit=limit)
        if res.status == "infeasible":
            return math.inf, None, None
        if res.status != "ok" or res.y is None:
            return None
        return res.bound, res.y, self.values(k, res.y)

    def _lagrangian_direct(self, k: int, Gx, hx, mu: np.ndarray, limit: float, frame=None,
                           fac=None):
        """:meth:`lagrangian` for a piece whose core is polyhedral: one QP, its dual bound.

        The same problem and the same weak-duality bound as :meth:`_lagrangian_generic` (there
        is no curved leaf, so no cut loop), with fewer array operations: definiteness comes
        from a Cholesky factorisation ``Hu = LLᵀ`` (``Hu = RᵀHR`` in a rotated frame, else
        ``H``), which also gives ``rᵀH⁻¹r = ‖L⁻¹Rᵀr‖²`` for the dual bound, and the condition
        number in its rounding margin is bounded from above by ``‖Hu‖_∞ ‖L⁻¹‖_F²`` (``λ_max
        <= ‖Hu‖_∞``, ``1/λ_min = ‖L⁻¹‖₂² <= ‖L⁻¹‖_F²``): a larger margin than the exact
        condition number gives, never a smaller one.
        """
        if frame is not None:
            return self._lagrangian_frame(k, Gx, hx, mu, limit, frame, fac)
        self.last_beta = 0.0
        mkey = np.asarray(mu, dtype=float).tobytes()
        if not (fac is not None and fac[0] == k and fac[1] is None and fac[3] == mkey):
            # (else: the factored Hessian of this piece at this μ is at hand: H depends on
            # nothing else)
            self.last_fac = None
            neg, H, Qs, qs, cs = self._hessian(k, mu)
            _, potrf, trtri = _LAPACK or _lapack()
            Hu = 0.5 * (H + H.T)
            Lc, info = potrf(Hu, lower=1)
            if info != 0:
                return None  # not (numerically) definite: no bound
            Li, info = trtri(Lc, lower=1)
            if info != 0:
                return None
            cond = float(np.abs(Hu).sum(axis=1).max()) * float((Li * Li).sum())
            if not cond < COND_MAX:
                return None  # (nearly) singular: no useful bound
            fac = (k, None, None, mkey, neg, H, Qs, qs, cs, Li, cond)  # rᵀH⁻¹r = ‖Li r‖²
        _, _, _, _, neg, H, Qs, qs, cs, F, cond = fac
        out = self._polyhedral(k, Gx, hx, neg, Qs, qs, cs, H, F, cond, None, limit)
        self.last_fac = fac
        return None if isinstance(out, Convex) else out

    def _kernel_data(self, k: int, R, axes):
        """Piece ``k``'s Lagrangian data in a rotated frame, computed once per frame.

        The frame's columns reordered so that the slab axes come last (``Rp``; their blocks
        of ``Hu`` are then plain slices), the quadratics ``Rpᵀ Q_j Rp`` and ``Rpᵀ W Rp``
        (symmetrised), ``q_jᵀ Rp`` and ``Rpᵀ W x``.
        """
        key = (k, id(R))
        kd = self._kdata.get(key)
        if kd is None or kd[0] is not R or kd[1] is not axes:
            _, Qs, qs, _, *_ = self._piece_data(k)
            N = np.flatnonzero(axes)
            T = np.flatnonzero(~axes)
            Rp = R[:, np.concatenate([T, N])]
            Rpt = Rp.T.copy()
            QR = np.einsum("ai,kab,bj->kij", Rp, Qs, Rp)
            QR = 0.5 * (QR + np.transpose(QR, (0, 2, 1)))
            WR = Rpt @ self.metric.W @ Rp
            WR = 0.5 * (WR + WR.T)
            n = self.n
            kd = self._kdata[key] = (
                R, axes, N, T.size, Rp, Rpt, Rp[:, T.size:].copy(), QR.reshape(len(Qs), n * n),
                WR, qs @ Rp, Rpt @ self.metric.Wx, [(T.size + i) * (n + 1) for i in range(N.size)])
        return kd

    def _subset(self, k: int, R, axes, nz):
        """Return :meth:`_kernel_data` and the piece's quadratics restricted to ``nz``.

        ``nz`` marks the nonzero multipliers; the restriction is kept per pattern (a node's
        Lagrangians share one: the constraints live in it). Returns ``(R, axes, N, t, Rp,
        Rpt, Rn, QRf, WR, qsR, WRx, diagN, Qs, qs, cs, all nonzero)`` (``diagN``: the flat
        positions of the slab axes' diagonal entries of ``Hu``).
        """
        key = (k, id(R), nz.tobytes())
        sd = self._sdata.get(key)
        if sd is None or sd[0] is not R or sd[1] is not axes:
            (_, _, N, t, Rp, Rpt, Rn, QRf, WR, qsR, WRx, diagN) = self._kernel_data(k, R, axes)
            _, Qs, qs, cs, *_ = self._piece_data(k)
            full = bool(nz.size and nz.all())
            if not full:
                QRf, qsR, Qs, qs, cs = QRf[nz], qsR[nz], Qs[nz], qs[nz], cs[nz]
            sd = (R, axes, N, t, Rp, Rpt, Rn, QRf, WR, qsR, WRx,
                  np.array(diagN, dtype=np.intp), Qs, qs, cs, full)
            if len(self._sdata) >= 4096:
                self._sdata.clear()
            self._sdata[key] = sd
        return sd

    def _lagrangian_frame(self, k: int, Gx, hx, mu: np.ndarray, limit: float, frame,
                          fac=None):
        """:meth:`_lagrangian_direct` on a node that is a box of a rotated frame.

        Everything is set up in the frame ``u = Rpᵀy`` (:meth:`_kernel_data`): ``Hu =
        RpᵀH(μ)Rp`` in one product, its blocks for the slab multiplier (:meth:`_slab_beta`'s
        rule) as slices, the QP solved in ``u``; its point is mapped back and the bound is
        evaluated in ``y`` (:meth:`_polyhedral`), with ``rᵀH⁻¹r = ‖L⁻¹Rpᵀr‖²`` from the
        Cholesky factor of ``Hu`` and the condition number bounded by ``tr(Hu) ‖L⁻¹‖_F²``.

        ``Hu``, the slab multiplier ``β`` (a function of ``Hu`` alone) and the factor depend
        only on the piece, the frame and ``μ``: they are recorded in :attr:`last_fac`, and a
        ``fac`` recorded for the same ``(piece, frame, μ)`` (a parent's multipliers handed to
        its children) is used as it is; only the node's slab offsets are its own.
        """
        R, lo, hi, axes = frame
        mu = np.asarray(mu, dtype=float)
        self.last_fac = None
        self.last_beta = 0.0
        mkey = mu.tobytes()
        if (fac is not None and fac[0] == k and fac[1] is R and fac[2] is axes
                and fac[3] == mkey):
            _, _, _, _, sd, neg, Hu, fu0, b, Li, cond, F = fac
            N, t, Rp, Rn = sd[2], sd[3], sd[4], sd[6]
            Qs, qs, cs = sd[12], sd[13], sd[14]
            fu, slab = fu0, None
            if b > 0:
                kn = self._node_slab(frame, N)
                if not kn[3]:
                    return None
                fu = fu0.copy()
                fu[t:] -= b * kn[1]
                self.last_beta = b
                slab = (b, Rn, kn[1], kn[2])
            out = self._polyhedral(k, Gx, hx, neg, Qs, qs, cs, None, F, cond, slab, limit,
                                   qp=(Hu, fu, Rp))
            self.last_fac = fac
            return None if isinstance(out, Convex) else out
        nz = mu != 0
        sd = self._subset(k, R, axes, nz)
        (_, _, N, t, Rp, Rpt, Rn, QRf, WR, qsR, WRx, diagN, Qs, qs, cs, full) = sd
        n = self.n
        neg = -mu if full else -mu[nz]
        Hu = WR + 2.0 * neg.dot(QRf).reshape(n, n) if neg.size else WR.copy()
        fu = neg.dot(qsR) - WRx if neg.size else -WRx
        fu0 = fu
        syevd, potrf, trtri = _LAPACK or _lapack()
        slab = None
        b = 0.0
        nN = n - t
        if nN:
            kn = self._node_slab(frame, N)
            if t:
                Lc, info = potrf(Hu[:t, :t], lower=1)
                if info != 0:
                    return None  # Hu[T, T] not definite
                Li, info = trtri(Lc, lower=1)
                if info != 0:
                    return None
                B = Li.dot(Hu[:t, t:])
                S = Hu[t:, t:] - B.T.dot(B)
            else:
                S = Hu
            if nN == 1:
                lam = float(S[0, 0])
            else:
                ws, _, info = syevd(S, compute_v=0, lower=1)
                if info != 0:
                    return None
                lam = float(ws[0])
            top = max(map(abs, Hu.diagonal().tolist()))
            if not lam >= 1e-6 * top:
                if not (math.isfinite(lam) and kn[3]):
                    return None
                b = 0.5 * (SLAB_LIFT * (-lam) + 1e-6 * top)
                Hu.reshape(-1)[diagN] += 2.0 * b
                fu0 = fu.copy()
                fu[t:] -= b * kn[1]
                self.last_beta = b
                slab = (b, Rn, kn[1], kn[2])
        Lc, info = potrf(Hu, lower=1)
        if info != 0:
            return None  # not (numerically) definite: no bound
        Li, info = trtri(Lc, lower=1)
        if info != 0:
            return None
        cond = sum(Hu.diagonal().tolist()) * float(np.vdot(Li, Li))
        if not cond < COND_MAX:
            return None  # (nearly) singular: no useful bound
        F = Li.dot(Rpt)
        out = self._polyhedral(k, Gx, hx, neg, Qs, qs, cs, None, F, cond, slab, limit,
                               qp=(Hu, fu, Rp))
        self.last_fac = (k, R, axes, mkey, sd, neg, Hu, fu0, b, Li, cond, F)
        return None if isinstance(out, Convex) else out

    def _node_slab(self, frame, N):
        """Return the node's slab offsets ``(frame, lo+hi, lo·hi, finite)`` on the axes ``N``.

        Computed once per node (its frame tuple), kept for its other Lagrangians.
        """
        kn = self._knode
        if kn[0] is not frame:
            _, lo, hi, _ = frame
            loN, hiN = lo[N], hi[N]
            sN = loN + hiN
            kn = self._knode = (frame, sN, loN * hiN, math.isfinite(float(sN.sum())))
        return kn

    def relaxation(self, k: int, Gx, hx, limit: float):
        """``min ½‖y-x‖²_W`` over a node's relaxation of a piece with a polyhedral core.

        What :meth:`~proxreg.engine.cuts.ConvexSolver.solve` returns for it (one QP, its dual
        bound, infeasibility certified), evaluated as :meth:`_polyhedral` does, plus the
        ``g_j`` values at its point: ``(Convex, values or None)``.
        """
        if self._mfactor is None:
            W = self.metric.W
            L = np.linalg.cholesky(0.5 * (W + W.T))
            Qs, qs, cs = self.pieces[k].reverse_quadratics
            self._mfactor = (np.linalg.inv(L), float(self.metric.objective.err),
                             Qs[:0], qs[:0], cs[:0])
        F, err, Q0, q0, c0 = self._mfactor
        out = self._polyhedral(k, Gx, hx, q0[:, 0], Q0, q0, c0, self.metric.W, F, None, None,
                               limit, err=err)
        if out is None:
            return Convex("unknown", None, -math.inf, exact=False), None
        if isinstance(out, Convex):
            return out, None
        if out[1] is None:
            return Convex("infeasible", None, math.inf), None
        return Convex("ok", out[1], out[0], exact=True), out[2]

    def _objective(self, neg, Qs, qs, cs, H, F, cond, slab) -> Objective:
        """Build the Lagrangian as an :class:`~proxreg.engine.oracle.Objective` (stacked)."""
        stack = (neg, Qs, qs, cs)
        if slab is not None:
            b, Rn, s_, p_ = slab
            Qb = np.einsum("ik,jk->kij", Rn, Rn)
            stack = (np.concatenate([neg, np.full(Rn.shape[1], b)]), np.concatenate([Qs, Qb]),
                     np.concatenate([qs, -s_[:, None] * Rn.T]), np.concatenate([cs, p_]))
        return Objective.lagrangian(self.metric.W, self.metric.x, self.metric.Wx, stack, H,
                                    F.T @ F, cond)

    def _rows(self, k: int, Gx, hx):
        """Return the piece's core rows stacked with a node's.

        The last node's are kept: a node asks for several Lagrangians over the same rows.
        """
        r = self._node_rows
        if r[0] is Gx and r[1] is hx and r[2] == k:
            return r[3], r[4]
        piece = self.pieces[k]
        G, h = np.concatenate([piece.G, Gx]), np.concatenate([piece.h, hx])
        self._node_rows = (Gx, hx, k, G, h)
        return G, h

    def _augmented(self, Qs, qs, cs, y, ay):
        """Return ``(Q̂, |Q̂|, ŷ, |ŷ|)``: the stacked quadratics as ``(n+1)²`` forms.

        ``Q̂_j = [[Q_j, q_j/2], [q_jᵀ/2, c_j]]`` (kept per stack: a node's Lagrangians share
        one) and ``ŷ = (y, 1)``.
        """
        a = self._aug.get(id(Qs))
        if a is None or a[0] is not Qs:
            m, n = qs.shape
            Qa = np.empty((m, n + 1, n + 1))
            Qa[:, :n, :n] = Qs
            Qa[:, :n, n] = Qa[:, n, :n] = 0.5 * qs
            Qa[:, n, n] = cs
            if len(self._aug) >= 256:
                self._aug.clear()
            a = self._aug[id(Qs)] = (Qs, Qa, np.abs(Qa))
        ya, aya = self._ya
        if ya.size != y.size + 1:
            ya, aya = self._ya = (np.ones(y.size + 1), np.ones(y.size + 1))
        ya[:-1] = y
        aya[:-1] = ay
        return a[1], a[2], ya, aya

    def _abs_rows(self, G, h):
        """Return ``|G|`` and ``|h|`` of the last node's rows (kept: its Lagrangians share them)."""
        r = self._arows
        if r[0] is not G:
            r = self._arows = (G, np.abs(G), np.abs(h))
        return r[1], r[2]

    def _rows_in(self, Rp):
        """Return the last node's rows (:meth:`_rows`) in the frame ``u = Rpᵀy``: ``G Rp``."""
        r = self._node_rows_u
        if r[0] is self._node_rows[3] and r[1] is Rp:
            return r[2]
        Gu = self._node_rows[3].dot(Rp)
        self._node_rows_u = (self._node_rows[3], Rp, Gu)
        return Gu

    def _polyhedral(self, k: int, Gx, hx, neg, Qs, qs, cs, H, F, cond, slab, limit,
                    err=None, qp=None):
        """Solve one Lagrangian's QP over a polyhedral core and evaluate its dual bound.

        The dual function at the QP's multipliers ``λ = max(lam, 0)``, ``ν`` and its point
        ``y0``: with ``r = ∇L(y0) + Gᵀλ + Aᵀν``, ``min_y L + λᵀ(Gy - h) + νᵀ(Ay - b) = L(y0) +
        λᵀ(Gy0 - h) + νᵀ(Ay0 - b) - ½rᵀH⁻¹r`` exactly (``L`` quadratic), and ``rᵀH⁻¹r =
        ‖F r‖²``. The rounding margin is :func:`~proxreg.engine.oracle.dual_bound`'s: ``1e-13``
        of the magnitudes of the terms (each ``|μ|(|y|ᵀ|Q||y| + |q|ᵀ|y| + |c|)`` counted, not
        their sum, and ``|λ|ᵀ(|G||y| + |h|)``, ``|ν|ᵀ(|A||y| + |b|)`` for the rows: rows far
        from the origin round ``Gy - h`` to ``ε|h|``; where that dominates, the residuals are
        computed nearly exactly, :func:`~proxreg.engine.oracle.rows_part`), ``(1e-14 + 64 ε
        cond)`` of the
        correction, and the rounding of ``r`` itself: with ``ρ`` the sum of the magnitudes of
        ``r``'s terms, ``|fl(r) - r| <= γ ρ`` and ``‖fl(F r) - F r‖ <= ‖F‖_F (γ ‖ρ‖ + γ_n
        ‖r‖) = ez``, so the exact correction is at most ``½(‖z‖ + ez)²``: ``ez (‖z‖ + ez/2)``
        is subtracted (``ez`` and ``‖F‖_F`` go with :attr:`last_dual` to
        :meth:`face_bounds`). A failed QP gives no bound
        (``None``); a backend's "infeasible" is certified as in the cut loop
        (:meth:`~proxreg.engine.oracle.QPOracle.certify_infeasible`). ``qp = (Hu, fu, R)``:
        the QP is solved in the frame ``u = Rᵀy`` instead (its answer is only a point and
        multipliers: the bound is evaluated in y as above). Returns ``(bound on ½d², y, g
        values)``.
        """
        piece = self.pieces[k]
        m = self.metric
        self.last_dual = None
        G, h = self._rows(k, Gx, hx)
        A, bA = piece.A, piece.b
        oracle = self.convex.oracle
        if slab is not None:
            b, Rn, s_, p_ = slab
        if qp is None:
            f = neg.dot(qs) - m.Wx if neg.size else -m.Wx
            if slab is not None:
                f = f - b * Rn.dot(s_)
            sol = oracle.solve(H, f, G, h, A, bA)
        else:  # the same QP in the frame u = Rᵀy (its point mapped back: y = R u)
            Hq, fq, Rp = qp
            sol = oracle.solve(Hq, fq, self._rows_in(Rp), h, A if not A.shape[0] else A.dot(Rp),
                               bA)
            if sol is not None and sol.y is not None:
                sol.y = Rp.dot(sol.y)
        if sol is None or sol.status is QPStatus.FAILED:
            return None
        if sol.status is QPStatus.INFEASIBLE:
            if H is None:
                H = Rp @ Hq @ Rp.T
            obj = (self.metric.objective if cond is None
                   else self._objective(neg, Qs, qs, cs, H, F, cond, slab))
            verdict = oracle.certify_infeasible(obj, G, h, A, bA, sol,
                                                min(limit, self.convex.inf_radius))
            if verdict is None:
                return math.inf, None, None
            if isinstance(verdict, Convex):
                return verdict  # unknown: its bound and point (the relaxation uses them)
            y = verdict.y
            return (dual_bound(obj, G, h, A, bA, verdict.lam, verdict.nu, y), y,
                    self.values(k, y))
        y, lam, nu = sol.y, sol.lam, sol.nu
        # one sum each: any NaN or infinity (or an overflowing sum) takes the careful path
        # (sums of Python floats: a NumPy reduction costs several µs on these short vectors)
        if not math.isfinite(sum(lam.tolist()) + (sum(nu.tolist()) if nu.size else 0.0)):
            lam = np.nan_to_num(lam, nan=0.0, posinf=0.0, neginf=0.0)
            nu = np.nan_to_num(nu, nan=0.0, posinf=0.0, neginf=0.0)
        lam = np.maximum(lam, 0.0)
        # (``a.dot(b)`` is the product ``a @ b``: the same BLAS call without the ufunc's
        # dispatch, which costs more than the product itself at these sizes)
        d = y - m.x
        Wd = m.W.dot(d)
        v0 = 0.5 * float(d.dot(Wd))
        val, mag = v0, abs(v0)
        g0 = Wd
        aW = self._absW
        if aW is None:
            aW = self._absW = np.abs(m.W)
        ay = np.abs(y)
        rho = aW.dot(np.abs(d))  # |terms| of the gradient r, component by component
        if neg.size:
            # each part yᵀQy + qᵀy + c = ŷᵀQ̂ŷ (ŷ = (y, 1), Q̂ = [[Q, q/2], [qᵀ/2, c]]); its
            # rounding is that of its terms, ŷᵀ|Q̂|ŷ = |y|ᵀ|Q||y| + |q|ᵀ|y| + |c|: a rotated
            # eccentric Q cancels them far below |yᵀQy|
            Qa, aQa, ya, aya = self._augmented(Qs, qs, cs, y, ay)
            Qy = Qa.dot(ya)  # rows (Qy + q/2, ½qᵀy + c)
            aQy = aQa.dot(aya)
            aneg = np.abs(neg)
            val += float(neg.dot(Qy.dot(ya)))
            mag += float(aneg.dot(aQy.dot(aya)))
            g0 = g0 + 2.0 * neg.dot(Qy[:, :-1])  # Σ -μ_j (2Q_j y + q_j)
            rho = rho + 2.0 * aneg.dot(aQy[:, :-1])
        if slab is not None:
            u = Rn.T.dot(y)
            lin = s_ * u
            uu = u * u
            val += b * sum((uu - lin + p_).tolist())
            mag += b * sum((uu + np.abs(lin) + np.abs(p_)).tolist())
            g0 = g0 + Rn.dot(b * (2.0 * u - s_))
            rho = rho + np.abs(Rn).dot(b * (2.0 * np.abs(u) + np.abs(s_)))
        aG, ah = self._abs_rows(G, h)
        t1 = float(lam.dot(G.dot(y) - h))
        aGl = aG.T.dot(lam)
        m1 = float(aGl.dot(ay) + lam.dot(ah))  # |λ|ᵀ(|G||y0| + |h|): the terms of t1
        if m1 > 1024.0 * mag:  # rows far from the origin: their residuals nearly exactly
            t1, m1 = rows_part(G, h, y, lam, aGl, ay, mag)
        r = g0 + G.T.dot(lam)
        rho = rho + aGl
        t2 = m2 = 0.0
        if nu.size:
            anu = np.abs(nu)
            aAn = np.abs(A).T.dot(anu)
            t2, m2 = rows_part(A, bA, y, nu, aAn, ay, mag)
            r = r + A.T.dot(nu)
            rho = rho + aAn
        z = F.dot(r)
        corr = 0.5 * float(z.dot(z))
        q = val + t1 + t2 - corr
        if err is None:
            err = 1e-14 + _EPS64 * cond
        # the rounding of r (|δ| <= γ ρ component by component) and of z = F r: ‖F δ‖ +
        # ‖fl(F r) - F r‖ <= ‖F‖_F (γ ‖ρ‖ + γ_n ‖r‖) = ez, and ½‖z_exact‖² <= ½(‖z‖ + ez)²
        nf = self._nF
        if nf[0] is not F:
            nf = self._nF = (F, math.sqrt(float(np.vdot(F, F))))
        nF = nf[1]
        gam = _gamma(2 * self.n + G.shape[0] + A.shape[0] + neg.size + 8)
        # (|fl(r)| <= (1 + γ) ρ: ‖r‖ by ‖ρ‖)
        ez = nF * math.sqrt(float(rho.dot(rho))) * (gam + _gamma(self.n) * (1.0 + gam))
        mg = mag + m1 + m2
        self.last_dual = (y, z, F, val + t1 + t2, mg, err, lam, nu, ez, nF)
        qb = q - 1e-13 * mg - err * abs(corr) - ez * (math.sqrt(2.0 * corr) + 0.5 * ez)
        if qb > self.node_best[0]:
            self.node_best = (qb, self.last_dual)
        return qb, y, self.values(k, y)

    @staticmethod
    def _row_data(dual, A):
        """Return the parts of :meth:`face_bounds` that depend on the rows ``A`` only.

        ``(A y0, (F a_i)ᵀz, ‖F a_i‖², ‖a_i‖, |A||y0|)``, shared by the two faces of each row
        (:meth:`dual_box`).
        """
        y0, z, F = dual[0], dual[1], dual[2]
        Wr = A.dot(F.T)  # rows w_i = F a_i
        one = np.ones(A.shape[1])
        return (A.dot(y0), Wr.dot(z), (Wr * Wr).dot(one), np.sqrt((A * A).dot(one)),
                np.abs(A).dot(np.abs(y0)))

    @staticmethod
    def _faces(dual, rows, beta, sgn):
        """:meth:`face_bounds` from :meth:`_row_data` (``rows``) of the faces' rows."""
        _, z, F, value, mag, err, _, _, ez, nF = dual
        Ay, zw, ww, an, aay = rows
        zz = float(z.dot(z))
        s_ = sgn * (Ay - beta)
        num = s_ - sgn * zw
        with np.errstate(divide="ignore", invalid="ignore"):
            nu = np.where((num > 0) & (ww > 0), num / ww, 0.0)
        nw = nu * ww
        corr = 0.5 * (zz + 2.0 * nu * sgn * zw + nu * nw)
        terms = 0.5 * (zz + 2.0 * nu * np.abs(zw) + nu * nw)  # (corr's, which may cancel)
        scale = aay + np.abs(beta)
        # the rounding of r (ez) and of w_i = F a_i (γ_n ‖F‖_F ‖a_i‖ each), as in _polyhedral
        e = ez + nu * (_gamma(F.shape[1]) * nF) * an
        return (value + nu * s_ - corr - 1e-13 * (mag + nu * scale) - err * terms
                - e * (np.sqrt(2.0 * np.maximum(corr, 0.0)) + 0.5 * e))

    @classmethod
    def face_bounds(cls, dual, A, beta, sgn):
        """Bounds on ``½d²`` over the node's relaxation cut by one face each, row by row.

        ``dual``: a Lagrangian's dual data from :meth:`_polyhedral` (:attr:`last_dual`: its QP
        point ``y0``, ``z = F r`` with ``r`` the gradient of the Lagrangian plus ``Gᵀλ +
        Aᵀν`` at ``y0``, ``F`` with ``FᵀF = H⁻¹``, the value ``L(y0) + λᵀ(Gy0 - h) +
        νᵀ(Ay0 - b)``, the magnitudes of its terms and the rounding factor of its correction).
        Every row and product of that Lagrangian holds on any part of its node, so adding the
        face ``sgn_i (a_iᵀy - β_i) <= 0`` with a multiplier ``ν_f >= 0`` gives that part's
        dual function ``value + ν_f s - ½‖z + ν_f sgn_i w‖²`` (``s = sgn_i (a_iᵀy0 - β_i)``,
        ``w = F a_i``): weak duality, a bound for any ``ν_f >= 0``; the one taken maximises
        it, ``ν_f = max(0, (s - sgn_i zᵀw) / ‖w‖²)``. The rounding margin is the Lagrangian's
        own (``1e-13`` of the magnitudes, now with ``ν_f (|a_i|ᵀ|y0| + |β_i|)``; the factor
        ``err`` of the correction's terms, which cancel at the best ``ν_f``; the bound ``ez``
        on the rounding of ``z``, plus ``ν_f γ_n ‖F‖_F ‖a_i‖`` for that of ``w``, entering
        as ``e (‖z + ν_f sgn_i w‖ + e/2)``). Returns one bound per row.
        """
        return cls._faces(dual, cls._row_data(dual, A), beta, sgn)

    @staticmethod
    def split_bounds(dual, a, beta):
        """Bounds on ``½d²`` over the two halves ``aᵀy <= β`` and ``aᵀy >= β`` of a node.

        :meth:`face_bounds` of the two faces (the second half's last), in floats: one row's
        two faces are scalars, where NumPy's per-call cost would be most of the work.
        """
        y0, z, F, value, mag, err, _, _, ez, nF = dual
        w = F.dot(a)
        ww = float(w.dot(w))
        zw = float(w.dot(z))
        zz = float(z.dot(z))
        ay = float(a.dot(y0))
        aay = float(np.abs(a).dot(np.abs(y0)))
        an = math.sqrt(float(a.dot(a)))
        gF = _gamma(F.shape[1]) * nF
        out = []
        for sgn in (1.0, -1.0):
            s_ = sgn * (ay - beta)
            num = s_ - sgn * zw
            nu = num / ww if (num > 0 and ww > 0) else 0.0
            nw = nu * ww
            corr = 0.5 * (zz + 2.0 * nu * sgn * zw + nu * nw)
            terms = 0.5 * (zz + 2.0 * nu * abs(zw) + nu * nw)
            e = ez + nu * gF * an
            out.append(value + nu * s_ - corr - 1e-13 * (mag + nu * (aay + abs(beta)))
                       - err * terms - e * (math.sqrt(2.0 * max(corr, 0.0)) + 0.5 * e))
        return np.array(out)

    @classmethod
    def dual_box(cls, dual, A, lo, hi, limit: float):
        """Shrink the box ``lo <= A y <= hi`` of a node to where a point may beat ``limit``.

        Lagrangian bound tightening: by :meth:`face_bounds` the part ``a_iᵀy >= β`` of the
        node has a bound growing with ``β`` past ``a_iᵀy0 - zᵀw``; the least ``β`` at which
        that bound reaches ``limit`` (the incumbent's distance) is solved for in closed form,
        checked by :meth:`face_bounds` itself, and becomes the new upper side ``hi_i`` (the
        part beyond it holds no point closer than the incumbent); the same for ``lo_i``. Sides
        whose check fails stay as they were. Returns ``(lo, hi)`` (the same arrays when no side
        moved; ``lo_i > hi_i`` when the whole node is beyond the incumbent).
        """
        z, value = dual[1], dual[3]
        rows = cls._row_data(dual, A)
        Ay, zw, ww = rows[:3]
        zz = float(z.dot(z))
        slack = 0.5 * limit * limit * (1.0 + 1e-12) - value + 0.5 * zz
        if not (slack > 0 and math.isfinite(slack)):
            return lo, hi
        reach = np.sqrt(2.0 * slack * ww) * (1.0 + 1e-9)
        c = Ay - zw
        up, down = c + reach, c - reach
        m = A.shape[0]
        q = cls._faces(dual, tuple(np.concatenate([v, v]) for v in rows),
                       np.concatenate([up, down]), cls._sides(m))
        ok = 2.0 * q * (1.0 - 1e-15) >= limit * limit  # to_dist(q) >= limit
        top = ok[:m] & (up < hi)
        bot = ok[m:] & (down > lo)
        if not (np.count_nonzero(top) or np.count_nonzero(bot)):
            return lo, hi
        return np.where(bot, down, lo), np.where(top, up, hi)

    _SIDES: dict = {}

    @classmethod
    def _sides(cls, m: int):
        """Return ``(-1, …, -1, 1, …, 1)`` (``m`` each): the faces' signs in :meth:`dual_box`."""
        s = cls._SIDES.get(m)
        if s is None:
            s = cls._SIDES[m] = np.concatenate([np.full(m, -1.0), np.ones(m)])
        return s

    @staticmethod
    def _slab_beta(Hu, N, T, lo, hi, iTT, iTN, iNN):
        """Return the multiplier ``β >= 0`` on the slab products of axes ``N`` for ``Hu``.

        ``Hu = RᵀH₀R`` (the Hessian in the frame) split into the marked axes ``N`` and the
        others ``T``: if ``Hu[T, T]`` is definite, ``H₀ + 2β Σ_{i∈N} r_i r_iᵀ`` is definite
        exactly when the Schur complement ``S = Hu[N,N] - Hu[N,T] Hu[T,T]⁻¹ Hu[T,N]`` plus
        ``2βI`` is. ``β = 0`` when ``S`` is definite already (by ``1e-6`` of ``Hu``'s scale),
        else ``β`` lifts ``S``'s smallest eigenvalue to a tenth of its size above zero. Each
        slab term is ``β (yᵀr rᵀy - (lo+hi) rᵀy + lo·hi) = -β s(y)``. Returns ``None`` when
        ``Hu[T, T]`` is not definite, or a slab is needed and one of ``N``'s is infinite.
        """
        if N.size == 0:
            return 0.0
        syevd, potrf, trtri = _lapack()
        S = Hu[iNN]
        if T.size:
            Lc, info = potrf(Hu[iTT], lower=1)
            if info != 0:
                return None  # Hu[T, T] not definite
            # L⁻¹ (a triangular inverse, BLAS-2 inside) times the block: a triangular solve
            # with several right-hand sides goes through BLAS-3 (dtrsm), which costs
            # milliseconds on these tiny blocks when the cores are busy
            Li, info = trtri(Lc, lower=1)
            if info != 0:
                return None
            B = Li @ Hu[iTN]
            S = S - B.T @ B
        if N.size == 1:
            lam = float(S[0, 0])
        else:
            ws, _, info = syevd(S, compute_v=0, lower=1)
            if info != 0:
                return None
            lam = float(ws[0])
        top = float(np.abs(np.diag(Hu)).max())
        if lam >= 1e-6 * top:
            return 0.0  # definite along N already
        if not (math.isfinite(lam) and math.isfinite(float(lo[N].sum() + hi[N].sum()))):
            return None
        return 0.5 * (SLAB_LIFT * (-lam) + 1e-6 * top)

    def sdp_multipliers(self, k: int, Gx, hx):
        """Multipliers of the reverse constraints from the Shor SDP relaxation (Clarabel).

        ``min ½⟨W, Y⟩ - (Wx)ᵀy  s.t.  [[Y, y], [yᵀ, 1]] ⪰ 0``, the node's linear rows, the curved
        leaves and the reverse constraints written in ``(y, Y)``, and the RLT products
        ``(hi - y_i)(y_i - lo_i) >= 0`` of the piece's box; solved by Clarabel's own interface
        (no modelling layer: about a millisecond in 3-D). Used only as a guess: the bound is the
        dual function at these multipliers, evaluated by :meth:`lagrangian` like any other, so an
        inaccurate SDP cannot make a false certificate. Returns ``None`` when the solver fails.
        """
        if self.n > SDP_MAX_DIM:
            return None  # memory grows like n⁴: no SDP without a budget
        piece = self.pieces[k]
        n = self.n
        W, x = self.metric.W, self.metric.x
        try:
            import clarabel
            import scipy.sparse as sp
        except ImportError:  # pragma: no cover - both are dependencies
            return None
        iu, ju = np.triu_indices(n)  # Y's free entries, i <= j
        nt = iu.size
        nv = n + nt
        sym = np.where(iu == ju, 1.0, 2.0)  # ⟨M, Y⟩ = Σ_{i<=j} sym_ij M_ij Y_ij

        def trace_row(Q):
            return Q[iu, ju] * sym

        rows_eq, rhs_eq, rows_in, rhs_in = [], [], [], []
        G = np.vstack([piece.G, Gx])
        h = np.concatenate([piece.h, hx])
        # s = b - A v >= 0 for each inequality row
        if G.shape[0]:
            rows_in.append(np.hstack([G, np.zeros((G.shape[0], nt))]))
            rhs_in.append(h)
        for form in piece.curved_forms:
            if form is not None:
                Q, q, c = form
                rows_in.append(np.concatenate([q, trace_row(Q)])[None, :])
                rhs_in.append(np.array([-c]))
        lo, hi = piece.bounding_box()
        fin = np.flatnonzero(np.isfinite(lo) & np.isfinite(hi))
        if fin.size:
            diag = np.flatnonzero(iu == ju)  # position of Y_ii among the free entries
            R = np.zeros((fin.size, nv))
            R[np.arange(fin.size), fin] = -(lo[fin] + hi[fin])
            R[np.arange(fin.size), n + diag[fin]] = 1.0
            rows_in.append(R)
            rhs_in.append(-lo[fin] * hi[fin])
        m_rev = len(piece.reverse)
        Rv = np.array([-np.concatenate([rc.q, trace_row(rc.Q)]) for rc in piece.reverse])
        rows_in.append(Rv)
        rhs_in.append(np.array([rc.c for rc in piece.reverse]))
        if piece.A.shape[0]:
            rows_eq.append(np.hstack([piece.A, np.zeros((piece.A.shape[0], nt))]))
            rhs_eq.append(piece.b)
        # the PSD block: svec of [[Y, y], [yᵀ, 1]] (upper triangle by columns, off-diagonal ×√2)
        d = n + 1
        P_rows, P_rhs = [], []
        pos = {(i, j): t for t, (i, j) in enumerate(zip(iu, ju, strict=True))}
        for j in range(d):
            for i in range(j + 1):
                row = np.zeros(nv)
                coef = 1.0 if i == j else math.sqrt(2.0)
                if j < n:
                    row[n + pos[(i, j)]] = -coef
                    P_rhs.append(0.0)
                elif i < n:
                    row[i] = -coef
                    P_rhs.append(0.0)
                else:
                    P_rhs.append(1.0)
                P_rows.append(row)
        A_eq = np.vstack(rows_eq) if rows_eq else np.zeros((0, nv))
        A_in = np.vstack(rows_in)
        A = np.vstack([A_eq, A_in, np.array(P_rows)])
        b = np.concatenate(rhs_eq + rhs_in + [np.array(P_rhs)])
        qobj = np.concatenate([-(W @ x), 0.5 * trace_row(W)])
        cones = ([clarabel.ZeroConeT(A_eq.shape[0])] if A_eq.shape[0] else []) + [
            clarabel.NonnegativeConeT(A_in.shape[0]), clarabel.PSDTriangleConeT(d)]
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        try:
            solver = clarabel.DefaultSolver(sp.csc_matrix((nv, nv)), qobj, sp.csc_matrix(A), b,
                                            cones, settings)
            sol = solver.solve()
        except (ValueError, TypeError, ArithmeticError, RuntimeError):  # no guess is fine
            return None
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return None
        z = np.asarray(sol.z, dtype=float)
        start = A_eq.shape[0] + A_in.shape[0] - m_rev
        mu = np.maximum(z[start:start + m_rev], 0.0)
        if not np.all(np.isfinite(mu)):
            return None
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

    def search_mu(self, k: int, Gx, hx, mu0: np.ndarray, j: int, iters: int, limit: float,
                  done):
        """Bisection on ``μ_j`` using the supergradient ``-g_j(y*(μ))`` of the concave dual.

        ``done(lb)`` says when a distance bound is good enough to stop. Returns ``(best bound on
        ½d², best μ, y at the best μ)``.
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
            out = self.lagrangian(k, Gx, hx, mu, limit)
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
                if done(to_dist(best[0])):
                    break
            guess = 0.5 * (lo + hi)
        return best

    def ascent(self, k: int, Gx, hx, mu0: np.ndarray, live, iters: int, limit: float, done,
               frame=None):
        """Joint supergradient ascent on the concave dual, Polyak steps toward ``½ limit²``.

        Every evaluated ``μ`` gives a valid bound (:meth:`lagrangian`); the best is kept. A
        step that leaves the region where ``H(μ)`` can be made definite is shrunk. Returns
        ``(best bound on ½d², best μ, y at the best μ)``.
        """
        mu = np.where(live, mu0, 0.0)
        best = (-math.inf, mu.copy(), None)
        self.best_beta = 0.0
        self.best_fac = None
        target = 0.5 * limit * limit if math.isfinite(limit) else None
        first, self.first = self.first, None
        if first is not None and first[0] is Gx and np.array_equal(first[1], mu):
            out = first[2]  # evaluated already (the node's relaxation)
            self.last_beta, self.last_fac = first[3], first[4]
        else:
            out = self.lagrangian(k, Gx, hx, mu, limit, frame)
        for _ in range(iters):
            if out is None:
                return best
            bnd, y, vals = out
            if bnd > best[0]:
                best = (bnd, mu.copy(), y)
                self.best_beta, self.best_fac = self.last_beta, self.last_fac
            if bnd == math.inf or done(to_dist(best[0])) or target is None:
                return best
            sg = np.where(live, -vals, 0.0)
            sg[(mu <= 0) & (sg < 0)] = 0.0  # the projection onto μ >= 0
            nrm2 = float(sg.dot(sg))
            if nrm2 <= 0:
                return best
            t = (target - bnd) / nrm2
            for _ in range(STEP_TRIES):
                trial = np.maximum(mu + t * sg, 0.0)
                out = self.lagrangian(k, Gx, hx, trial, limit, frame)
                if out is not None:
                    mu = trial
                    break
                t *= STEP_SHRINK
            else:
                return best
        if out is not None and out[0] > best[0]:
            best = (out[0], mu.copy(), out[1])
            self.best_beta, self.best_fac = self.last_beta, self.last_fac
        return best

