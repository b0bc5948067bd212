"""QP oracle and duality certificates.

Every lower bound is computed by proxreg itself from the dual function of a convex relaxation,
evaluated at whatever multipliers the backend returned (projected onto the dual cone). Weak
duality makes that number a valid bound however inaccurate the backend was, so a bad backend
answer can weaken a bound but never prune the true answer. Infeasibility is accepted only through
a Farkas ray that proxreg evaluates itself; anything else is "unknown".
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..backends import FALLBACK_ORDER, QPSolution, QPStatus, available_backends, get_backend
from ..sets.quadratic import form_accurate, matvec_accurate

__all__ = ["Metric", "Objective", "Convex", "QPOracle", "dual_bound", "ray_bound", "rows_part",
           "to_dist"]

_EPS64 = 64.0 * float(np.finfo(float).eps)  # (64 ulps: the factor of cond(H) in Objective.err)
_EPS = float(np.finfo(float).eps) / 2.0  # the unit roundoff u


def _gamma(N: int) -> float:
    """Return ``γ_N = N u / (1 - N u)`` (``u`` the unit roundoff).

    A sum of ``N`` products is off by at most ``γ_N`` times the sum of their magnitudes
    (Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed., §3.1).
    """
    t = N * _EPS
    return t / (1.0 - t)


@dataclass
class Convex:
    """Result of a convex node problem."""

    status: str  # "ok", "infeasible", "unknown"
    y: np.ndarray | None
    bound: float  # lower bound on ½‖y - x‖²_W over the problem's feasible set (may be -inf)
    exact: bool = True  # y satisfies every curved leaf (cut loop converged)


def to_dist(q: float) -> float:
    """Turn a lower bound on ½d² into one on the distance d.

    The bound functions already carry the rounding margin; this only guards the square root.
    """
    if q == math.inf:
        return math.inf
    q = q * (1.0 - 1e-15)
    return math.sqrt(2.0 * q) if q > 0 else 0.0


class Objective:
    """A strictly convex quadratic ``½(y - x)ᵀW(y - x) + Σ μ_i (yᵀQ_i y + q_iᵀy + c_i)``.

    It is kept by its parts, so that its value and gradient are computed without cancellation.
    The extra terms are stored stacked (``mus (m,)``, ``Qs (m, n, n)``, ``qs (m, n)``,
    ``cs (m,)``) and evaluated together.

    The metric objective has no extra terms; Lagrangians add ``-μ_j g_j`` for reverse
    constraints and ``+μ q`` for a curved leaf. Bounds are evaluated at a primal point (the QP's
    answer), where every term is of the size of the answer: neither ``½xᵀWx`` nor a far-away
    unconstrained minimiser (when ``H`` is nearly singular) enters them.
    """

    __slots__ = ("W", "x", "mus", "Qs", "qs", "cs", "H", "Hinv", "f", "err", "_abs", "_aw",
                 "_hn")

    def __init__(self, W, x, Winv=None, quads=(), cond=None, stack=None, H=None, Hinv=None):
        self.W, self.x = W, x
        if stack is None and quads:
            quads = tuple(quads)
            stack = (np.array([t[0] for t in quads], dtype=float),
                     np.array([t[1] for t in quads]), np.array([t[2] for t in quads]),
                     np.array([t[3] for t in quads], dtype=float))
        if stack is not None and stack[0].size == 0:
            stack = None
        if stack is None:
            self.mus = self.Qs = self.qs = self.cs = None
            self.H = W
            self.Hinv = Winv if Winv is not None else np.linalg.inv(W)
        else:
            self.mus, self.Qs, self.qs, self.cs = stack
            self.H = W + 2.0 * np.tensordot(self.mus, self.Qs, axes=1) if H is None else H
            self.Hinv = np.linalg.inv(self.H) if Hinv is None else Hinv
        self.f = self.grad(np.zeros_like(x))  # the QP's linear term: H y + f is the gradient
        # relative rounding error of quantities computed with H⁻¹: a few ulps times cond(H),
        # which is large when a multiplier nears its limit
        if cond is None:
            w = np.linalg.eigvalsh(0.5 * (self.H + self.H.T))
            cond = float(w[-1] / w[0]) if w[0] > 0 else math.inf
        self.err = 1e-14 + _EPS64 * cond
        self._abs = None
        self._aw = self._hn = None

    @classmethod
    def lagrangian(cls, W, x, Wx, stack, H, Hinv, cond: float) -> Objective:
        """Build a Lagrangian from parts already at hand: nothing is recomputed.

        ``Wx = W @ x``; ``H``, ``H⁻¹`` and ``cond(H)`` come from the caller's
        eigendecomposition.
        """
        self = cls.__new__(cls)
        self.W, self.x = W, x
        self.H, self.Hinv = H, Hinv
        if stack[0].size == 0:
            self.mus = self.Qs = self.qs = self.cs = None
            self.f = -Wx
        else:
            self.mus, self.Qs, self.qs, self.cs = stack
            self.f = self.mus @ self.qs - Wx
        self.err = 1e-14 + _EPS64 * cond
        self._abs = None
        self._aw = self._hn = None
        return self

    def value_scale(self, y):
        """Return the objective at ``y`` and the sum of the magnitudes of its terms.

        The magnitude of each extra part counts its terms, ``|μ|·(|yᵀQy| + |qᵀy| + |c|)``, not
        their sum: the sum can be far smaller than the terms that cancel in it (a small ball
        away from the origin: ``‖c‖²`` against ``r²``), and the rounding error is that of the
        terms.
        """
        return self.value_scale_grad(y)[:2]

    def value_scale_grad(self, y, magnitudes: bool = False):
        """Return :meth:`value_scale` and the gradient at ``y``, sharing the products.

        ``magnitudes``: also the sums of the magnitudes of the gradient's terms, component by
        component (its rounding is at most ``γ_N`` times them).
        """
        d = y - self.x
        Wd = self.W @ d
        v0 = 0.5 * float(d @ Wd)
        if self.mus is None:
            if magnitudes:
                return v0, abs(v0), Wd, self._absW() @ np.abs(d)
            return v0, abs(v0), Wd
        Qy = self.Qs @ y
        quad = Qy @ y
        lin = self.qs @ y
        t = self.mus * (quad + lin + self.cs)
        am = self._abs
        if am is None:
            am = self._abs = (np.abs(self.mus), np.abs(self.cs), np.abs(self.Qs),
                              np.abs(self.qs))
        # the rounding of each part is that of its terms, |y|ᵀ|Q||y| + |q|ᵀ|y| + |c|, not of
        # |yᵀQy|: a rotated eccentric Q (semi-axes 1e-3 … 1e3) cancels 1e9 in them to 1. Where
        # they cancel by more than 2^10, the part is evaluated nearly exactly instead (its error
        # then ε·|value| + ~n²ε²·terms)
        ay = np.abs(y)
        aQy = am[2] @ ay
        terms = aQy @ ay + am[3] @ ay + am[1]
        mag = am[0] * terms
        gterms = 2.0 * aQy + am[3]  # the magnitudes of each part's gradient 2Qy + q
        big = terms > 1024.0 * (np.abs(quad) + np.abs(lin) + am[1])
        if big.any():
            # and so is its gradient 2Qy + q, whose rounding (ε·μ|Q||y|, 30 at a multiplier of
            # 1e11) the dual bound's ½rᵀH⁻¹r would otherwise take for a KKT residual
            t = t.copy()
            Qy = Qy.copy()
            for k in np.flatnonzero(big):
                val = form_accurate(y, self.Qs[k], self.qs[k], float(self.cs[k]))
                if math.isfinite(val):
                    t[k] = self.mus[k] * val
                    mag[k] = am[0][k] * (abs(val) + 2.0 ** -40 * terms[k])
                    Qy[k] = matvec_accurate(self.Qs[k], y)
                    # (its Qy nearly exact: what is left is the sum 2Qy + q)
                    gterms[k] = (2.0 * np.abs(Qy[k]) + am[3][k]
                                 + 2.0 ** -40 * (2.0 * aQy[k] + am[3][k]))
        out = (v0 + float(t.sum()), abs(v0) + float(mag.sum()),
               Wd + self.mus @ (2.0 * Qy + self.qs))
        if magnitudes:
            return out + (self._absW() @ np.abs(d) + am[0] @ gterms,)
        return out

    def _absW(self):
        """``|W|`` (kept in the slot of the absolute parts)."""
        if self._aw is None:
            self._aw = np.abs(self.W)
        return self._aw

    def hinv_norm(self) -> float:
        """Return an upper bound on ``‖H⁻¹‖₂``: its Frobenius norm (computed once)."""
        if self._hn is None:
            self._hn = math.sqrt(float(np.vdot(self.Hinv, self.Hinv)))
        return self._hn

    def value(self, y) -> float:
        """Evaluate the objective at ``y``."""
        return self.value_scale(y)[0]

    def grad(self, y):
        """Return the gradient at ``y``."""
        g = self.W @ (y - self.x)
        if self.mus is None:
            return g
        return g + self.mus @ (2.0 * (self.Qs @ y) + self.qs)

    def plus_quadratic(self, mu: float, Q, q, cq) -> Objective:
        """``self + μ·(yᵀQy + qᵀy + cq)`` (Hessian ``H + 2μQ``, which must stay definite)."""
        if self.mus is None:
            stack = (np.array([float(mu)]), Q[None], q[None], np.array([float(cq)]))
        else:
            stack = (np.append(self.mus, mu), np.concatenate([self.Qs, Q[None]]),
                     np.vstack([self.qs, q]), np.append(self.cs, cq))
        return Objective(self.W, self.x, stack=stack)


class Metric:
    """½(y - x)ᵀW(y - x) and its pieces, with W = I by default (immutable)."""

    def __init__(self, x: np.ndarray, W: np.ndarray | None):
        n = x.size
        self.x = x
        self.identity = W is None
        # a writable copy: some backends (daqp) refuse read-only buffers
        self.W = np.eye(n) if W is None else np.array(W)
        self.Winv = np.eye(n) if W is None else np.linalg.inv(W)
        self.Wx = self.W @ x
        self.objective = Objective(self.W, x, Winv=self.Winv, cond=1.0 if W is None else None)

    @property
    def user_metric(self):
        """The metric to hand to a leaf: ``None`` for the Euclidean norm, else ``W``."""
        return None if self.identity else self.W

    def dist(self, y: np.ndarray) -> float:
        """``‖y - x‖_W``."""
        d = y - self.x
        return math.sqrt(max(float(d @ self.W @ d), 0.0))


def rows_part(G, h, y, lam, aGl, ay, scale: float):
    """Return ``(λᵀ(Gy - h), its terms' magnitude)`` for the dual bound at ``y``.

    The magnitude is ``|λ|ᵀ(|G||y| + |h|)`` (``aGl = |G|ᵀ|λ|``, ``ay = |y|``): ``Gy - h`` is
    computed only to ``γ_{n+1}`` of it, which for rows far from the origin (``|h| >> |Gy - h|``
    at an active row) is far above the rest of the bound's terms (``scale``). Where it exceeds
    ``1024·scale``, the residuals of the rows with ``λ > 0`` are computed as in twice the working
    precision (:func:`~proxreg.sets.quadratic.matvec_accurate` of ``[G, -h]`` at ``(y, 1)``,
    error ``ε|Gy - h| + γ²(|G||y| + |h|)``), and the magnitude becomes ``λᵀ|Gy - h| + 2^-40``
    of the terms.
    """
    t = float(lam @ (G @ y - h))
    mag = float(aGl @ ay + np.abs(lam) @ np.abs(h))
    if not mag > 1024.0 * scale or not math.isfinite(mag):
        return t, mag
    act = np.flatnonzero(lam)
    aug = np.hstack([G[act], -h[act, None]])
    res = matvec_accurate(aug, np.append(y, 1.0))
    if not np.all(np.isfinite(res)):
        return t, mag
    la = lam[act]
    return float(la @ res), float(np.abs(la) @ np.abs(res)) + 2.0 ** -40 * mag


def dual_bound(obj: Objective, G, h, A, b, lam, nu, y0=None) -> float:
    """Evaluate the dual function at ``(max(lam, 0), nu)``: a valid lower bound on ``obj``.

    For a quadratic Lagrangian ``L`` and any point ``y0``, ``min L = L(y0) - ½rᵀH⁻¹r`` with
    ``r = ∇L(y0)``. Taken at the QP's answer, ``r`` is the (small) KKT residual.
    """
    # one sum each: any NaN or infinity (or an overflowing sum) takes the careful path
    if not math.isfinite(float(lam.sum()) + (float(nu.sum()) if nu.size else 0.0)):
        lam = np.nan_to_num(lam, nan=0.0, posinf=0.0, neginf=0.0)
        nu = np.nan_to_num(nu, nan=0.0, posinf=0.0, neginf=0.0)
    lam = np.maximum(lam, 0.0)
    if y0 is None or not math.isfinite(float(y0.sum())):
        y0 = obj.x
    v0, scale, g0, rho = obj.value_scale_grad(y0, magnitudes=True)
    ay = np.abs(y0)
    aGl = np.abs(G).T @ lam
    t1, m1 = rows_part(G, h, y0, lam, aGl, ay, scale)  # the rows' terms (see rows_part)
    rho = rho + aGl
    r = g0 + G.T @ lam
    t2 = m2 = 0.0
    if nu.size:
        aAn = np.abs(A).T @ np.abs(nu)
        t2, m2 = rows_part(A, b, y0, nu, aAn, ay, scale)
        rho = rho + aAn
        r = r + A.T @ nu
    scale += m1 + m2
    Hr = obj.Hinv @ r
    corr = 0.5 * float(r @ Hr)
    q = v0 + t1 + t2 - corr
    # the rounding of r: |fl(r) - r| <= γ ρ (ρ: the magnitudes of its terms), so with δ the
    # error the exact ½rᵀH⁻¹r is at most corr + ‖δ‖‖H⁻¹r‖ + ½‖H⁻¹‖‖δ‖², plus the rounding of
    # H⁻¹r itself, γ_n ‖H⁻¹‖_F ‖r‖²
    n = y0.size
    dl = _gamma(2 * n + G.shape[0] + A.shape[0] + (0 if obj.mus is None else obj.mus.size) + 8)
    dl *= math.sqrt(float(rho @ rho))
    hn = obj.hinv_norm()
    er = dl * math.sqrt(float(Hr @ Hr)) + 0.5 * hn * dl * dl + _gamma(n) * hn * float(r @ r)
    # rounding margin: relative to the magnitudes that cancel, and cond(H)-scaled for H⁻¹
    return q - 1e-13 * scale - obj.err * abs(corr) - er


def ray_bound(obj: Objective, G, h, A, b, lam, nu) -> float:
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


def farkas_lp(G, h, A, b):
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
    except (ValueError, ArithmeticError, RuntimeError):  # a failed LP is no certificate
        return None
    if res.status != 0:
        return None
    return res.x[:m], res.x[m:]


class QPOracle:
    """QP solves with fallback through the installed backends, and checked infeasibility.

    Its only state is its statistics (``qp_solves``, ``qp_time``, ``used_backends``).
    """

    def __init__(self, backend: str, backend_options, scale: float):
        self.backend = backend
        self.backend_options = dict(backend_options)
        self.order = [backend] + [b for b in FALLBACK_ORDER
                                  if b != backend and b in available_backends()]
        self.scale = scale
        self.qp_solves = 0
        self.qp_time = 0.0  # seconds inside the backends' solve calls
        self.used_backends: set[str] = set()
        self._first = None  # (solve, options) of the first backend, looked up once

    def _call(self, name, H, f, G, h, A, b, record=True, user_options=True):
        t0 = time.perf_counter()
        sol = get_backend(name).solve(H, f, G, h, A, b, **(
            self.backend_options if user_options and name == self.backend else {}))
        self.qp_time += time.perf_counter() - t0
        self.qp_solves += 1
        if record:
            self.used_backends.add(name)
        if name in _INEXACT and sol.status is QPStatus.OPTIMAL:
            sol = polish(H, f, G, h, A, b, sol)
        return sol

    def solve(self, H, f, G, h, A, b):
        """Solve one QP, falling back through the other backends on failure."""
        first = self._first
        if first is None:
            first = self._first = (get_backend(self.backend).solve, self.backend_options)
        # the first backend called in place (:meth:`_call`'s bookkeeping, without its lookup)
        t0 = time.perf_counter()
        sol = first[0](H, f, G, h, A, b, **first[1])
        self.qp_time += time.perf_counter() - t0
        self.qp_solves += 1
        self.used_backends.add(self.backend)
        if _final(sol):
            return sol
        last = sol
        for name in self.order[1:]:
            sol = self._call(name, H, f, G, h, A, b)
            if _final(sol):
                return sol
            last = sol
        return last

    def elastic(self, obj: Objective, G, h, A, b):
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
        sol = self._call(self.backend, H2, f2, G2, h2, np.zeros((0, n + m)), np.zeros(0),
                         record=False, user_options=False)
        if sol.status is not QPStatus.OPTIMAL or sol.lam is None:
            return None
        return dual_bound(obj, G, h, A, b, sol.lam[:m], np.zeros(0), sol.y[:n]), sol.y[:n]

    def certify_infeasible(self, obj: Objective, G, h, A, b, sol, limit: float):
        """Decide what a backend's "infeasible" means. Never taken on trust.

        Returns ``None`` when proven (no point of the problem is closer than ``limit``), another
        backend's optimal solution when one finds it feasible, or an inexact :class:`Convex`
        carrying the best valid bound and a point to branch on.
        """
        best, ybr = -math.inf, None
        if sol.lam is not None:
            best = ray_bound(obj, G, h, A, b, sol.lam, sol.nu)
            if to_dist(best) >= limit:
                return None
        el = self.elastic(obj, G, h, A, b)
        if el is not None:
            eb, ybr = el
            if to_dist(eb) >= limit:
                return None
            best = max(best, eb)
        for name in self.order:
            if name == sol.backend:
                continue
            s2 = self._call(name, obj.H, obj.f, G, h, A, b, user_options=False)
            if s2.status is QPStatus.OPTIMAL and s2.y is not None:
                return s2
            if s2.status is QPStatus.INFEASIBLE and s2.lam is not None:
                rb = ray_bound(obj, G, h, A, b, s2.lam, s2.nu)
                if to_dist(rb) >= limit:
                    return None
                best = max(best, rb)
        ray = farkas_lp(G, h, A, b)
        if ray is not None:
            rb = ray_bound(obj, G, h, A, b, ray[0], ray[1])
            if to_dist(rb) >= limit:
                return None
            best = max(best, rb)
        return Convex("unknown", ybr, best, exact=False)

    def backend_label(self) -> str:
        """Name the backend(s) that answered: ``"closed-form"`` when no QP was solved."""
        used = self.used_backends
        if not used:
            return "closed-form"
        label = self.backend if self.backend in used else sorted(used)[0]
        if len(used) > 1:
            label = "+".join([self.backend] + sorted(used - {self.backend}))
        return label


_INEXACT = frozenset({"clarabel", "osqp"})
"""Backends whose optimal answers are accurate only to their solver tolerances (interior point,
ADMM): :meth:`QPOracle._call` polishes them (:func:`polish`)."""

POLISH_ITERS = 8
"""Active-set changes :func:`polish` makes at most beyond the backend's own active rows."""


def polish(H, f, G, h, A, b, sol):
    """Return ``sol`` made exact on its active rows when that raises its dual value.

    An interior-point answer of ``min ½yᵀHy + fᵀy  s.t.  Gy <= h, Ay = b`` satisfies the KKT
    conditions to the solver's tolerance only (~1e-8): its dual bound can be well below its
    objective on an ill-conditioned ``H`` (a metric of condition 1e8 and a node cut to a sliver
    that daqp calls infeasible: the bound 6.6e-9 of the distance below the point, which left
    the gap open). From its active rows (positive multipliers, or slack within ``1e-9`` of the
    rows' magnitudes) the equality-constrained KKT system is solved directly, in a primal
    active-set loop that drops a negative multiplier or adds the most violated row (at most
    :data:`POLISH_ITERS` changes beyond the first rows). Its answer replaces the backend's
    when its multipliers are ``>= 0`` and their dual value is at least the backend's (both
    evaluated at the polished point, where the common terms cancel). Nothing is trusted: the
    engine evaluates the dual function at the multipliers returned and checks the point.
    """
    y0, lam0, nu0 = sol.y, sol.lam, sol.nu
    n, m, p = H.shape[0], G.shape[0], A.shape[0]
    if y0 is None or not np.all(np.isfinite(y0)):
        return sol
    lam0 = np.zeros(m) if lam0 is None else np.maximum(np.nan_to_num(lam0), 0.0)
    nu0 = np.zeros(p) if nu0 is None or not p else np.nan_to_num(nu0)
    if lam0.shape != (m,) or nu0.shape != (p,):
        return sol
    ah, aG = np.abs(h), np.abs(G)
    lmax = float(lam0.max(initial=0.0))
    act = lam0 > 1e-6 * lmax if lmax > 0 else np.zeros(m, bool)
    act |= h - G @ y0 <= 1e-9 * (aG @ np.abs(y0) + ah)
    act = [int(i) for i in np.flatnonzero(act)]
    if len(act) > n + POLISH_ITERS:
        return sol  # a degenerate vertex: the backend's answer stands
    out = None
    for _ in range(len(act) + POLISH_ITERS + 1):
        k = len(act)
        K = np.zeros((n + k + p, n + k + p))
        K[:n, :n] = H
        K[:n, n:n + k] = G[act].T
        K[n:n + k, :n] = G[act]
        if p:
            K[:n, n + k:] = A.T
            K[n + k:, :n] = A
        try:
            z = np.linalg.lstsq(K, np.concatenate([-f, h[act], b]), rcond=None)[0]
        except np.linalg.LinAlgError:
            return sol
        if not np.all(np.isfinite(z)):
            return sol
        y, li = z[:n], z[n:n + k]
        if k and li.min() < 0:
            act.pop(int(np.argmin(li)))
            continue
        out = (y, act, li, z[n + k:])
        excess = (G @ y - h) - 1e-12 * (aG @ np.abs(y) + ah)
        j = int(np.argmax(excess)) if m else 0
        if m and excess[j] > 0 and j not in act:
            act = act + [j]
            continue
        break  # exact (or the active rows meet only to rounding: a sliver)
    if out is None:
        return sol
    y, act, li, nu = out
    lam = np.zeros(m)
    lam[act] = li

    def score(la, nv):  # the dual function at (la, nv) less ½y'Hy + f'y, evaluated at y
        r = H @ y + f + G.T @ la
        t = float(la @ (G @ y - h))
        if p:
            r = r + A.T @ nv
            t += float(nv @ (A @ y - b))
        try:
            return t - 0.5 * float(r @ np.linalg.solve(H, r))
        except np.linalg.LinAlgError:
            return -math.inf

    if not score(lam, nu) >= score(lam0, nu0):
        return sol
    return QPSolution(QPStatus.OPTIMAL, y, lam, nu if p else sol.nu, sol.backend)


def _final(sol) -> bool:
    """Whether a backend's answer ends the backend chain.

    A finite optimum, or "infeasible" (the caller asks for a certificate). One sum checks the
    point: a NaN, an infinity or an overflowing sum tries the next backend.
    """
    if sol.status is QPStatus.OPTIMAL:
        return sol.y is not None and math.isfinite(float(sol.y.sum()))
    return sol.status is QPStatus.INFEASIBLE
