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

__all__ = ["ReverseConstraint"]


@dataclass(frozen=True, eq=False)
class ReverseConstraint:
    """``{y : yᵀQy + qᵀy + c >= 0}``, the closure of the complement of a convex quadratic set.

    Attributes
    ----------
    Q, q, c : the quadratic form (``Q`` symmetric positive semidefinite).
    source : the leaf whose complement this is (for provenance and serialisation).
    sphere : ``(center, radius)`` when the constraint is the outside of a Euclidean ball (its
        projection then has a closed form), else ``None``.
    """

    Q: np.ndarray
    q: np.ndarray
    c: float
    source: object = None
    sphere: tuple | None = None
    L: np.ndarray = field(init=False, repr=False)
    l: np.ndarray = field(init=False, repr=False)  # noqa: E741 - public attribute
    a: np.ndarray = field(init=False, repr=False)
    c0: float = field(init=False, repr=False)
    scale: float = field(init=False, repr=False)

    def __post_init__(self):
        Q = 0.5 * (self.Q + self.Q.T)
        w, V = np.linalg.eigh(Q)
        tol = 1e-12 * max(1.0, float(np.abs(w).max(initial=0.0)))
        keep = w > tol
        w, Vr = w[keep], V[:, keep]
        L = np.sqrt(w)[:, None] * Vr.T
        qr = Vr.T @ self.q
        offset = 0.5 * qr / np.sqrt(w)
        a = self.q - Vr @ qr
        a[np.abs(a) < 1e-14 * (1 + np.abs(self.q).max(initial=0.0))] = 0.0
        c0 = float(self.c - 0.25 * np.sum(qr**2 / w))
        object.__setattr__(self, "L", L)
        object.__setattr__(self, "l", offset)
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "c0", c0)
        # a length scale: ‖z‖ at the boundary, used to turn g into a distance-like violation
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

    def value(self, Y: np.ndarray) -> np.ndarray:
        """``g`` at each row of ``Y`` (or at one point)."""
        Z = Y @ self.L.T + self.l
        return np.sum(Z * Z, axis=-1) + Y @ self.a + self.c0

    def gradient(self, y: np.ndarray) -> np.ndarray:
        """∇g at one point."""
        return 2.0 * (self.L.T @ (self.L @ y + self.l)) + self.a

    def violation(self, Y: np.ndarray) -> np.ndarray:
        """Distance-like violation of ``g >= 0`` (≤ 0 when satisfied)."""
        if not self.has_linear_part:
            # g = ‖z‖² - s²  →  s - ‖z‖ for an exact distance in the z frame
            Z = Y @ self.L.T + self.l
            return self.scale - np.sqrt(np.sum(Z * Z, axis=-1)) if self.c0 < 0 else (
                -np.sqrt(np.sum(Z * Z, axis=-1)) - np.sqrt(max(self.c0, 0.0))
            )
        g = self.value(Y)
        return -g / max(1.0, np.linalg.norm(self.a))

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
