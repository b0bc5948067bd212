"""Convex quadratic sublevel sets, and the shared machinery of curved leaves."""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_matrix, as_scalar, as_vector, frozen
from ..errors import InvalidSetError
from .base import ConvexSet
from .reverse import ReverseConstraint

__all__ = ["Quadratic", "QuadraticLeaf"]


def eigh_pencil(Q, W=None):
    """Return ``(λ, V)`` with ``VᵀWV = I`` and ``VᵀQV = diag(λ)`` (``W`` positive definite).

    numpy only (scipy's generalized ``eigh`` costs ~0.7 s to import on a first call): ``W = LLᵀ``
    by Cholesky, ``L⁻¹QL⁻ᵀ = UΛUᵀ``, ``V = L⁻ᵀU`` (the reduction LAPACK's ``sygv`` makes too).
    ``W = None`` is the identity. Raises ``numpy.linalg.LinAlgError`` when ``W`` is not definite.
    """
    Q = np.asarray(Q, dtype=float)
    Q = 0.5 * (Q + Q.T)
    if W is None:
        return np.linalg.eigh(Q)
    W = np.asarray(W, dtype=float)
    L = np.linalg.cholesky(0.5 * (W + W.T))
    Li = np.linalg.inv(L)
    M = Li @ Q @ Li.T
    lam, U = np.linalg.eigh(0.5 * (M + M.T))
    return lam, Li.T @ U

_add_reduce = np.add.reduce

_EPS = float(np.finfo(float).eps)
_SPLIT = 134217729.0  # 2^27 + 1 (Veltkamp's split of a double)


def _split(a: np.ndarray):
    t = _SPLIT * a
    hi = t - (t - a)
    return hi, a - hi


def _two_prod(a: np.ndarray, b: np.ndarray):
    """Return ``a·b`` elementwise and its exact rounding error (Dekker's product, no FMA).

    Exact unless a product overflows or its parts underflow (``|a·b|`` within ``2^±990``).
    """
    p = a * b
    ah, al = _split(a)
    bh, bl = _split(b)
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def _two_diff(a: np.ndarray, b: np.ndarray):
    """Return ``a - b`` elementwise and its exact rounding error (Knuth's TwoSum)."""
    r = a - b
    bb = r - a
    return r, (a - (r - bb)) + (-b - bb)


def matvec_accurate(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Return ``A @ v`` as if computed in twice the working precision (Ogita-Rump-Oishi Dot2).

    Every product split exactly (Dekker), the row sums accumulated with their exact errors
    (TwoSum): the error is ``ε·|A v| + γ²·|A||v|`` instead of ``γ·|A||v|``.
    """
    m, n = A.shape
    s = np.zeros(m)
    comp = np.zeros(m)
    for j in range(n):
        p, pe = _two_prod(A[:, j], np.full(m, v[j]))
        t = s + p
        bb = t - s
        comp += ((s - (t - bb)) + (p - bb)) + pe
        s = t
    return s + comp


def centred_form_accurate(y: np.ndarray, c: np.ndarray, P: np.ndarray) -> float:
    """``(y - c)ᵀP(y - c) - 1`` to about ``ε·|result| + ε²·|d|ᵀ|P||d|`` (``d = y - c``).

    The float evaluation loses ``ε·|d|ᵀ|P||d|``, which for an eccentric ellipsoid (semi-axes
    1e-3 … 1e3) is far more than the value near its boundary: ``d = dh + dl`` exactly
    (TwoSum), every product ``P_ij·dh_i·dh_j`` split exactly into two (Dekker's product), the
    terms of ``dl`` (relative size ``ε``) in floats, and all of them summed exactly rounded
    (``math.fsum``). NaN when a product overflows.
    """
    dh, dl = _two_diff(np.asarray(y, dtype=float), c)
    a, ae = _two_prod(dh[:, None], dh[None, :])
    b, be = _two_prod(P, a)
    cross = 2.0 * (dl @ (P @ dh))
    terms = np.concatenate([b.ravel(), be.ravel(), (P * ae).ravel(), [cross, -1.0]])
    if not np.all(np.isfinite(terms)):
        return math.nan
    return math.fsum(terms.tolist())


def form_accurate(y: np.ndarray, Q: np.ndarray, q: np.ndarray, c: float) -> float:
    """``yᵀQy + qᵀy + c`` to about ``ε·|result| + ε²·(|y|ᵀ|Q||y| + |q|ᵀ|y|)`` (see above)."""
    y = np.asarray(y, dtype=float)
    a, ae = _two_prod(y[:, None], y[None, :])
    b, be = _two_prod(Q, a)
    lin, le = _two_prod(q, y)
    terms = np.concatenate([b.ravel(), be.ravel(), (Q * ae).ravel(), lin, le, [float(c)]])
    if not np.all(np.isfinite(terms)):
        return math.nan
    return math.fsum(terms.tolist())


class QuadraticLeaf(ConvexSet):
    """Base of leaves given by one convex quadratic inequality ``f(y) = yᵀQy + qᵀy + c <= 0``.

    Subclasses set ``self._Q``, ``self._q``, ``self._c`` and ``self._interior`` (a point with
    ``f < 0`` if one exists, else ``None``) in their constructor.
    """

    _Q: np.ndarray
    _q: np.ndarray
    _c: float
    _interior: np.ndarray | None

    def quadratic_form(self):
        """``(Q, q, c)`` with the leaf ``{y : yᵀQy + qᵀy + c <= 0}``."""
        return self._Q, self._q, self._c

    def interior_point(self) -> np.ndarray | None:
        """Return a point with ``f < 0`` (a minimiser of ``f``), or ``None`` if none exists."""
        return self._interior

    def f(self, Y: np.ndarray) -> np.ndarray:
        """Evaluate the defining quadratic at each row of ``Y``."""
        return np.sum((Y @ self._Q) * Y, axis=-1) + Y @ self._q + self._c

    def _f_accurate(self, y: np.ndarray) -> float:
        """``f`` at one point, nearly exactly for the float data (:func:`form_accurate`)."""
        return form_accurate(y, self._Q, self._q, self._c)

    def _segment_cut(self, y: np.ndarray, tol: float):
        """Supporting half-space at the boundary point between the interior point and ``y``.

        The gradient inequality ``f(b) + ∇f(b)ᵀ(z - b) <= f(z) <= 0`` holds for any ``b`` and any
        member ``z``, so the cut is valid whatever rounding ``b`` carries.
        """
        fy = float(self.f(y))
        if fy <= tol:
            return None
        b = y
        p = self._interior
        if p is not None:
            d = y - p
            A2 = float(d @ self._Q @ d)
            B1 = float(2 * p @ self._Q @ d + self._q @ d)
            C0 = float(self.f(p))
            if A2 > 0:
                disc = B1 * B1 - 4 * A2 * C0
                t = (-B1 + np.sqrt(max(disc, 0.0))) / (2 * A2)
            elif B1 > 0:
                t = -C0 / B1
            else:
                t = 1.0
            if 0.0 < t < 1.0:
                b = p + t * d
        return self._tangent(b)

    def _tangent(self, b: np.ndarray):
        grad = 2.0 * (self._Q @ b) + self._q
        rhs = float(grad @ b) - float(self.f(b))
        return grad, rhs + 1e-13 * (1.0 + abs(rhs))

    def cut(self, y: np.ndarray, tol: float = 0.0, metric=None):
        """Tangent half-space at the projection of ``y`` in the norm ``‖·‖_W`` (``W = metric``).

        Returns ``None`` when ``f(y) <= tol·max(1, ‖∇f(y)‖)``. At the exact projection a projection
        problem closes in one or two cut rounds instead of converging linearly. When the
        projection is not available the tangent at the boundary point on the segment from the
        interior point to ``y`` is used. Either is valid: the gradient inequality
        ``f(b) + ∇f(b)ᵀ(z - b) <= f(z) <= 0`` holds for any ``b`` and any member ``z``.
        """
        if float(self.f(y)) <= tol * float(np.linalg.norm(2 * self._Q @ y + self._q)):
            return None
        b = self.projection(y, metric)
        if b is None:
            return self._segment_cut(y, tol)
        return self._tangent(b)

    def _pencil(self, metric):
        """``(λ, V, Vᵀq, VᵀW)`` with ``VᵀWV = I``, ``VᵀQV = diag(λ)``; cached per metric."""
        cache = self.__dict__.setdefault("_pencil_cache", {})
        key = None if metric is None else np.asarray(metric, dtype=float).tobytes()
        if key in cache:
            return cache[key]
        n = self.dim
        W = np.eye(n) if metric is None else np.asarray(metric, dtype=float)
        try:
            lam, V = eigh_pencil(self._Q, None if metric is None else W)
        except (np.linalg.LinAlgError, ValueError):
            pen = None
        else:
            lam = np.maximum(lam, 0.0)
            pen = (lam, V, V.T @ self._q, V.T @ W)
        if len(cache) >= 8:  # a few metrics at a time (PNAC reuses one per policy update)
            cache.pop(next(iter(cache)))
        cache[key] = pen
        return pen

    def projection(self, y: np.ndarray, metric=None) -> np.ndarray | None:
        """``argmin ‖z - y‖_W  s.t.  zᵀQz + qᵀz + c <= 0`` by its secular equation.

        In the frame that diagonalises the pencil ``(Q, W)`` the minimiser is
        ``u(μ) = (u_y - μp)/(1 + 2μλ)`` for the root ``μ >= 0`` of the convex, nonincreasing
        ``φ(μ) = Σ λ_i u_i² + pᵀu + c`` (closed form when ``Q`` is isotropic on its range).
        Returns ``None`` when the root is not bracketed (e.g. an empty leaf).
        """
        y = np.asarray(y, dtype=float)
        pen = self._pencil(metric)
        if pen is None:
            return None
        lam, V, p, VtW = pen
        c = self._c
        ux = VtW @ y  # y = V u  ⇔  u = VᵀW y

        def u_of(mu):
            return (ux - mu * p) / (1.0 + 2.0 * mu * lam)

        if float(np.sum(lam * ux * ux) + p @ ux + c) <= 0:
            return y
        pos = lam > 0
        if (not np.any(p) and c < 0 and np.any(pos)
                and float(lam[pos].max() - lam[pos].min()) <= 1e-14 * float(lam.max())):
            # isotropic in its range (ball, cylinder): φ(μ) = λ‖u‖²/(1+2μλ)² + c has a closed root
            lm = float(lam[pos][0])
            mu = (math.sqrt(lm * float(np.sum(ux[pos] ** 2)) / -c) - 1.0) / (2.0 * lm)
            return V @ u_of(max(mu, 0.0) * (1 + 1e-15))
        # Newton from the left on the convex, nonincreasing φ: monotone, quadratic; the bracket
        # [lo, hi] guards it (any point gives a valid cut, so accuracy only affects speed)
        lo, hi = 0.0, math.inf
        mu = 0.0
        scale = 1e-14 * (1.0 + abs(c) + float(np.abs(p).sum()))
        for _ in range(100):
            u = u_of(mu)
            g = 2.0 * lam * u + p
            val = float(np.sum(lam * u * u) + p @ u + c)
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

    def complement_parts(self):
        """See :meth:`ConvexSet.complement_parts`."""
        return ("reverse", ReverseConstraint(self._Q, self._q, self._c, source=self,
                                             centre=self._centre_form()))

    def _centre_form(self):
        """``(center, c0)`` with ``f(y) = (y - center)ᵀQ(y - center) + c0`` exactly, or ``None``.

        Known exactly for ellipsoids ``(y - c)ᵀP(y - c) <= 1`` (``c0 = -1``); a general
        quadratic's constant carries whatever cancellation its data has.
        """
        center = getattr(self, "center", None)
        shape = getattr(self, "shape", None)
        if isinstance(center, np.ndarray) and isinstance(shape, np.ndarray) and shape.ndim == 2:
            return center, -1.0
        return None

    def is_empty(self) -> bool:
        """See :meth:`ConvexSet.is_empty`."""
        return self._min_value() > 1e-12 * (1.0 + abs(self._c))

    def _min_value(self) -> float:
        y = -0.5 * np.linalg.lstsq(self._Q, self._q, rcond=None)[0]
        g = 2 * self._Q @ y + self._q
        if np.linalg.norm(g) > 1e-9 * (1 + np.linalg.norm(self._q)):
            return -np.inf  # unbounded below along the null space of Q
        return float(self.f(y))

    def _violation_form(self):
        """Return ``(diag(Q) or None, q or None, c)``, cached.

        A diagonal ``Q`` (cylinders) is an elementwise product, a zero ``q`` no term at all.
        """
        form = self.__dict__.get("_violation_form_cache")
        if form is None:
            Q = self._Q
            d = np.diag(Q).copy() if np.count_nonzero(Q - np.diag(np.diag(Q))) == 0 else None
            q = self._q if np.any(self._q) else None
            form = self.__dict__["_violation_form_cache"] = (d, q, float(self._c))
        return form

    def _violation_parts(self, P: np.ndarray):
        """``(Σ (PQ)∘P + P·q, Σ ∇f²)`` at each row of ``P`` (``∇f = 2PQ + q``).

        With ``q = 0`` the gradient's square is ``4 Σ (PQ)²``: the factor, a power of two, is
        applied by the caller (exact). One function for one row and for many: the same
        arithmetic, so :meth:`_violation1` is ``_violation(P)[0]`` to the last bit.
        """
        d, q, _ = self._violation_form()
        PQ = P * d if d is not None else P @ self._Q
        s1 = _add_reduce(PQ * P, axis=-1)
        if q is None:
            return s1, _add_reduce(PQ * PQ, axis=-1)
        grad = 2.0 * PQ + q
        # P·q elementwise, not a product: a BLAS kernel picked by the number of rows would
        # round one row and many differently
        return s1 + _add_reduce(P * q, axis=-1), _add_reduce(grad * grad, axis=-1)

    def _violation(self, P: np.ndarray) -> np.ndarray:
        """``f(y)/‖∇f(y)‖``: the distance to ``{f <= 0}`` to first order, and a lower bound on it.

        In the user's coordinates whatever the scale of ``Q`` (``1e-8·(‖y‖² - 1)`` and
        ``‖y‖² - 1`` give the same violation); ``-inf`` at a minimiser of ``f`` inside, ``+inf``
        where ``f > 0`` and ``∇f = 0`` (an empty leaf).
        """
        if P.shape[0] == 1:
            return np.array([self._quadratic_violation1(P)])
        s1, g2 = self._violation_parts(P)
        _, q, c = self._violation_form()
        fy = s1 + c
        nrm = np.sqrt(g2)
        if q is None:
            nrm = 2.0 * nrm
        v = np.copysign(np.inf, fy)  # where ∇f = 0: ±inf, the sign of f
        np.divide(fy, nrm, out=v, where=nrm > 0)  # no 0/0 evaluated: no warning to silence
        v[fy != fy] = np.nan
        v[fy == 0] = 0.0
        return v

    def _violation1(self, P: np.ndarray) -> float:
        """:meth:`_violation` of the single row of ``P``, a float.

        A subclass with its own :meth:`_violation` (a ball, an ellipsoid) is evaluated by it.
        """
        if type(self)._violation is not QuadraticLeaf._violation:
            return float(self._violation(P)[0])
        return self._quadratic_violation1(P)

    def _quadratic_violation1(self, P: np.ndarray) -> float:
        """``f/‖∇f‖`` at the single row of ``P``: the arithmetic of :meth:`_violation`."""
        s1, g2 = self._violation_parts(P)
        _, q, c = self._violation_form()
        f = float(s1[0]) + c
        g = math.sqrt(g2[0]) if g2[0] >= 0 else math.nan
        if q is None:
            g = 2.0 * g
        if f == 0:
            return 0.0
        if g > 0:
            return f / g
        return math.copysign(math.inf, f) if f == f else math.nan


class Quadratic(QuadraticLeaf):
    """A convex quadratic sublevel set ``{y : yᵀQy + qᵀy + c <= 0}`` with ``Q ⪰ 0``.

    Parameters
    ----------
    Q : array_like, shape (n, n)
        Symmetric positive semidefinite matrix.
    q : array_like, shape (n,), optional
        Linear term (zeros by default).
    c : float
        Constant term.

    Notes
    -----
    Covers cylinders such as ``y₁² + … + y_{n-1}² <= k`` (``Q = diag(1, …, 1, 0)``, ``c = -k``)
    and paraboloids. There is no closed-form projection; the engine solves
    ``min ‖y - x‖²`` over it by a QP with supporting-hyperplane cuts, each cut taken at the
    boundary point on the segment from an interior point (a minimiser of the quadratic) to the
    current iterate. The closure of the complement is the reverse-convex set ``{f(y) >= 0}``.

    Examples
    --------
    >>> import numpy as np, proxreg
    >>> cyl = proxreg.Quadratic(np.diag([1.0, 1.0, 0.0]), c=-4.0)   # y1² + y2² <= 4
    >>> bool(cyl.contains([1.0, 1.0, 100.0]))
    True
    """

    def __init__(self, Q, q=None, c: float = 0.0):
        Q = np.array(as_matrix(Q, "Q"))
        n = Q.shape[0]
        if Q.shape != (n, n):
            raise InvalidSetError(f"`Q` must be square, got shape {Q.shape}")
        if not np.allclose(Q, Q.T, atol=1e-10 * (1 + np.abs(Q).max())):
            raise InvalidSetError("`Q` must be symmetric")
        Q = 0.5 * (Q + Q.T)
        w = np.linalg.eigvalsh(Q)
        if w.min() < -1e-10 * max(1.0, np.abs(w).max()):
            raise InvalidSetError(
                f"`Q` must be positive semidefinite, got smallest eigenvalue {w.min():.3g}"
            )
        self.dim = n
        self.Q = frozen(Q)
        self.q = frozen(np.zeros(n) if q is None else np.array(as_vector(q, "q", n)))
        self.c = as_scalar(c, "c")
        self._Q, self._q, self._c = self.Q, self.q, self.c
        y = -0.5 * np.linalg.lstsq(Q, self.q, rcond=None)[0]
        self._interior = y if float(self.f(y)) < 0 else None
        if not np.any(Q):
            # rank 0: the half-space qᵀy + c <= 0 (the whole space or nothing when q = 0)
            self.is_polyhedral = True
            self.has_closed_form = False

    def linear_rows(self):
        """``qᵀy <= -c`` for a quadratic with ``Q = 0`` (see :meth:`ConvexSet.linear_rows`)."""
        if not self.is_polyhedral:
            raise NotImplementedError("a quadratic with Q != 0 has no linear rows")
        n = self.dim
        if not np.any(self.q):
            if self.c <= 0:  # the whole space: no rows
                return np.zeros((0, n)), np.zeros(0), np.zeros((0, n)), np.zeros(0)
            return np.zeros((1, n)), np.array([-self.c]), np.zeros((0, n)), np.zeros(0)
        nq = float(np.linalg.norm(self.q))  # a unit row: the solvers' tolerances are distances
        return (self.q / nq).reshape(1, n), np.array([-self.c / nq]), np.zeros((0, n)), np.zeros(0)

    def complement_parts(self):
        """See :meth:`ConvexSet.complement_parts`; with ``Q = 0`` a half-space (or nothing)."""
        if not self.is_polyhedral:
            return super().complement_parts()
        from .halfspace import Halfspace

        if np.any(self.q):
            return ("union", [Halfspace(-self.q, self.c)])
        if self.c <= 0:
            return ("union", [])  # the complement of the whole space is empty
        return ("union", [Quadratic(np.zeros((self.dim, self.dim)), c=-1.0)])

    def bounding_box(self):
        """See :meth:`Set.bounding_box`."""
        Q = self.Q
        w, V = np.linalg.eigh(Q)
        if w.min() <= 1e-12 * max(1.0, w.max()):
            return super().bounding_box()
        # ellipsoid (y - c)ᵀ Q (y - c) <= r2
        ctr = -0.5 * np.linalg.solve(Q, self.q)
        r2 = float(ctr @ Q @ ctr - self.c)
        if r2 < 0:
            return np.full(self.dim, np.inf), np.full(self.dim, -np.inf)
        half = np.sqrt(r2 * np.diag(np.linalg.inv(Q)))
        return ctr - half, ctr + half

    def to_dict(self) -> dict:
        """See :meth:`Set.to_dict`."""
        return {"type": "quadratic", "Q": self.Q.tolist(), "q": self.q.tolist(), "c": self.c}

    def __repr__(self) -> str:
        return f"Quadratic(dim={self.dim}, c={self.c:g})"
