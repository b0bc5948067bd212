"""Convex quadratic sublevel sets, and the shared machinery of curved leaves."""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_scalar, as_vector, frozen
from ..errors import InvalidSetError
from .base import ConvexSet
from .reverse import ReverseConstraint

__all__ = ["Quadratic", "QuadraticLeaf"]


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

    def f(self, Y: np.ndarray) -> np.ndarray:
        """Evaluate the defining quadratic at each row of ``Y``."""
        return np.sum((Y @ self._Q) * Y, axis=-1) + Y @ self._q + self._c

    def cut(self, y: np.ndarray, tol: float = 0.0):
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
        grad = 2.0 * (self._Q @ b) + self._q
        fb = float(self.f(b))
        rhs = float(grad @ b) - fb
        return grad, rhs + 1e-13 * (1.0 + abs(rhs))

    def complement_parts(self):
        """See :meth:`ConvexSet.complement_parts`."""
        return ("reverse", ReverseConstraint(self._Q, self._q, self._c, source=self))

    def is_empty(self) -> bool:
        """See :meth:`ConvexSet.is_empty`."""
        return self._min_value() > 1e-12 * (1.0 + abs(self._c))

    def _min_value(self) -> float:
        y = -0.5 * np.linalg.lstsq(self._Q, self._q, rcond=None)[0]
        g = 2 * self._Q @ y + self._q
        if np.linalg.norm(g) > 1e-9 * (1 + np.linalg.norm(self._q)):
            return -np.inf  # unbounded below along the null space of Q
        return float(self.f(y))

    def _violation(self, P: np.ndarray) -> np.ndarray:
        d = self.__dict__.get("_diag_cache", False)
        if d is False:  # cache diag(Q) when Q is diagonal (cylinders): an elementwise product
            Q = self._Q
            d = np.diag(Q).copy() if np.count_nonzero(Q - np.diag(np.diag(Q))) == 0 else None
            self.__dict__["_diag_cache"] = d
        PQ = P * d if d is not None else P @ self._Q
        fy = np.sum(PQ * P, axis=-1) + P @ self._q + self._c
        if fy.shape == (1,) and fy[0] <= 0:
            return fy  # inside: the sign is all that matters, skip the scaling
        grad = 2.0 * PQ + self._q
        nrm = np.maximum(np.sqrt(np.sum(grad * grad, axis=-1)), 1.0)
        return fy / nrm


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
        self.q = np.zeros(n) if q is None else np.array(as_vector(q, "q", n))
        self.q = frozen(self.q)
        self.c = as_scalar(c, "c")
        self._Q, self._q, self._c = self.Q, self.q, self.c
        y = -0.5 * np.linalg.lstsq(Q, self.q, rcond=None)[0]
        self._interior = y if float(self.f(y)) < 0 else None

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
