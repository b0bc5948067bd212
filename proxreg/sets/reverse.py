"""Reverse-convex constraints ``g(y) = yᵀQy + qᵀy + c >= 0`` with ``Q`` positive semidefinite.

They are the closures of the complements of convex quadratic sets (outside a ball, an ellipsoid or
a cylinder). The engine works in the constraint's own frame ``z = L y + l`` in which

    g(y) = ‖z‖² + aᵀy + c0,

with ``L = Λ^{1/2} Vᵀ`` over the range of ``Q = V Λ Vᵀ`` and ``a`` the part of ``q`` in the null
space of ``Q``. Over a box ``lo <= z <= hi`` each ``z_i²`` is at most its secant
``(lo_i + hi_i) z_i - lo_i hi_i``, which turns ``g >= 0`` into one linear constraint: the
relaxation used for lower bounds.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidSetError

__all__ = ["ReverseConstraint", "MAX_COND", "ZERO_EIG"]

MAX_COND = 1e12
"""Largest condition number (over its range) of the matrix of a reverse-convex constraint."""
ZERO_EIG = 64 * float(np.finfo(float).eps)
"""Eigenvalues below ``ZERO_EIG · n · λ_max`` are the rounding of zeros (a cylinder's axis)."""


@dataclass(frozen=True, eq=False)
class ReverseConstraint:
    """``{y : yᵀQy + qᵀy + c >= 0}``, the closure of the complement of a convex quadratic set.

    Attributes
    ----------
    Q, q, c : the quadratic form (``Q`` symmetric positive semidefinite).
    source : the leaf whose complement this is (for provenance and serialisation).
    sphere : ``(center, radius)`` when the constraint is the outside of a Euclidean ball (its
        projection then has a closed form), else ``None``.
    centre : ``(center, c0)`` when ``g(y) = (y - center)ᵀQ(y - center) + c0`` exactly (balls and
        ellipsoids): ``g`` is then evaluated centred, without the cancellation of
        ``centerᵀQ center`` far from the origin.
    """

    Q: np.ndarray
    q: np.ndarray
    c: float
    source: object = None
    sphere: tuple | None = None
    centre: tuple | None = None
    L: np.ndarray = field(init=False, repr=False)
    l: np.ndarray = field(init=False, repr=False)  # noqa: E741 - public attribute
    a: np.ndarray = field(init=False, repr=False)
    c0: float = field(init=False, repr=False)
    scale: float = field(init=False, repr=False)

    def __post_init__(self):
        Q = 0.5 * (self.Q + self.Q.T)
        n = Q.shape[0]
        w, V = np.linalg.eigh(Q)
        wmax = float(np.abs(w).max(initial=0.0))
        if not np.all(np.isfinite(w)) or wmax == 0.0:
            raise InvalidSetError("the outside of a set whose matrix is 0 is a half-space: "
                                  "write it as a Halfspace")
        # eigenvalues at the rounding level of λ_max are zeros; the others are kept exactly, and
        # a matrix whose kept eigenvalues span more than MAX_COND is refused, never truncated
        keep = w > ZERO_EIG * n * wmax
        cond = wmax / float(w[keep].min())
        if cond > MAX_COND:
            raise InvalidSetError(
                f"the matrix of this reverse-convex constraint has condition number {cond:.3g} "
                f"over its range (> {MAX_COND:.0e}): its smallest eigenvalue "
                f"{float(w[keep].min()):.3g} "
                "can neither be dropped (that changes the set) nor kept accurately; rescale the "
                "set or write it without the near-null direction"
            )
        w, Vr = w[keep], V[:, keep]
        L = np.sqrt(w)[:, None] * Vr.T
        if self.centre is not None:
            ctr, c0 = self.centre
            ctr = np.asarray(ctr, dtype=float)
            offset = -(L @ ctr)
            a = np.zeros(n)
            c0 = float(c0)
            object.__setattr__(self, "centre", (ctr, c0))
        else:
            qr = Vr.T @ self.q
            offset = 0.5 * qr / np.sqrt(w)
            a = self.q - Vr @ qr
            a[np.abs(a) < 1e-14 * (1 + np.abs(self.q).max(initial=0.0))] = 0.0
            c0 = float(self.c - 0.25 * np.sum(qr**2 / w))
        object.__setattr__(self, "L", L)
        object.__setattr__(self, "l", offset)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "c0", c0)
        # a length scale: ‖z‖ at the boundary (in the z frame)
        scale = np.sqrt(max(abs(c0), 1e-300)) if np.all(a == 0) else 1.0
        object.__setattr__(self, "scale", float(max(scale, 1e-12)))

    @property
    def dim(self) -> int:
        """Dimension of the ambient space."""
        return self.q.shape[0]

    @property
    def has_linear_part(self) -> bool:
        """Whether ``g`` has a component along the null space of ``Q``."""
        return bool(np.any(self.a != 0))

    def _z(self, Y: np.ndarray) -> np.ndarray:
        if self.centre is not None:  # centred: no cancellation of ‖c‖² far from the origin
            return (Y - self.centre[0]) @ self.L.T
        return Y @ self.L.T + self.l

    def value(self, Y: np.ndarray) -> np.ndarray:
        """``g`` at each row of ``Y`` (or at one point)."""
        Z = self._z(Y)
        return np.sum(Z * Z, axis=-1) + Y @ self.a + self.c0

    def gradient(self, y: np.ndarray) -> np.ndarray:
        """∇g at one point."""
        return 2.0 * (self.L.T @ self._z(y)) + self.a

    def violation(self, Y: np.ndarray) -> np.ndarray:
        """Distance-like violation of ``g >= 0`` in the user's coordinates (≤ 0 when satisfied).

        ``-g(y)/‖∇g(y)‖``: since ``g`` is convex, the step of that length along ``∇g`` reaches
        ``g >= 0``, so a violation ``v`` proves a point of the set within distance ``v`` (an
        upper bound on the distance, equal to it to first order). ``+inf`` at a point where
        ``g < 0`` and ``∇g = 0`` (the centre of a hole).
        """
        Y = np.atleast_2d(Y)
        Z = self._z(Y)
        g = np.sum(Z * Z, axis=-1) + Y @ self.a + self.c0
        grad = 2.0 * Z @ self.L + self.a
        nrm = np.sqrt(np.sum(grad * grad, axis=-1))
        with np.errstate(divide="ignore", invalid="ignore"):
            v = np.where(nrm > 0, -g / np.where(nrm > 0, nrm, 1.0), -np.sign(g) * np.inf)
        return np.where(g == 0, 0.0, v)

    def secant_row(self, lo: np.ndarray, hi: np.ndarray):
        """Return the secant relaxation over ``lo <= z <= hi`` as a row ``(G, h)`` of ``G y <= h``.

        Since ``z_i² <= (lo_i + hi_i) z_i - lo_i hi_i`` on the box, ``g >= 0`` implies
        ``Σ (lo_i + hi_i) z_i - lo_i hi_i + aᵀy + c0 >= 0``.
        """
        s = lo + hi
        G = -(s @ self.L + self.a)
        h = float(s @ self.l - np.dot(lo, hi) + self.c0)
        return G, h

    def linearization_row(self, y0: np.ndarray):
        """Inner approximation at ``y0``: ``g(y0) + ∇g(y0)ᵀ(y - y0) >= 0`` as ``(G, h)``.

        Because ``g`` is convex, this half-space lies inside ``{g >= 0}``.
        """
        grad = self.gradient(y0)
        g0 = float(self.value(y0))
        return -grad, g0 - float(grad @ y0)
