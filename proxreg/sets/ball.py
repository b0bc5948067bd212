"""Euclidean balls."""

from __future__ import annotations

import numpy as np

from .._validate import as_scalar, as_vector, frozen
from .quadratic import QuadraticLeaf
from .reverse import ReverseConstraint

__all__ = ["Ball"]


class Ball(QuadraticLeaf):
    """The closed ball ``{y : ‖y - c‖ <= r}``.

    Parameters
    ----------
    center : array_like, shape (n,)
    radius : float, ``>= 0``

    Notes
    -----
    Projection (closed form): ``P(x) = c + (x - c) · min(1, r / ‖x - c‖)``.
    The closure of its complement, ``{‖y - c‖ >= r}``, is reverse-convex; its projection is
    ``c + r (x - c) / ‖x - c‖`` for ``‖x - c‖ < r`` (any point of the sphere when ``x = c``; proxreg
    returns ``c + r e₁``).
    """

    has_closed_form = True

    def __init__(self, center, radius: float):
        self.center = as_vector(center, "center")
        self.radius = as_scalar(radius, "radius", minimum=0.0)
        self.dim = self.center.size
        n = self.dim
        self._Q = frozen(np.eye(n))
        self._q = frozen(-2.0 * self.center)
        self._c = float(self.center @ self.center - self.radius**2)
        self._interior = self.center if self.radius > 0 else None

    def _violation(self, P):
        D = P - self.center
        return np.sqrt(np.add.reduce(D * D, axis=-1)) - self.radius

    def project_closed_form(self, P):
        """See :meth:`ConvexSet.project_closed_form`."""
        d = P - self.center
        nrm = np.linalg.norm(d, axis=-1, keepdims=True)
        scale = np.minimum(1.0, self.radius / np.maximum(nrm, 1e-300))
        return self.center + d * scale

    def cut(self, y, tol: float = 0.0, metric=None):
        """See :meth:`ConvexSet.cut`: the radial cut (tangent at the Euclidean projection)."""
        if metric is not None:
            return super().cut(y, tol, metric)
        d = y - self.center
        nrm = float(np.linalg.norm(d))
        if nrm - self.radius <= tol:
            return None
        u = d / nrm
        rhs = float(u @ self.center) + self.radius
        return u, rhs + 1e-13 * (1.0 + abs(rhs))

    def complement_parts(self):
        """See :meth:`ConvexSet.complement_parts`: outside the ball, with its sphere."""
        return ("reverse", ReverseConstraint(self._Q, self._q, self._c, source=self,
                                             sphere=(self.center, self.radius),
                                             centre=(self.center, -self.radius**2)))

    def is_empty(self) -> bool:
        """See :meth:`ConvexSet.is_empty`."""
        return False

    def bounding_box(self):
        """See :meth:`Set.bounding_box`."""
        return self.center - self.radius, self.center + self.radius

    def to_dict(self) -> dict:
        """See :meth:`Set.to_dict`."""
        return {"type": "ball", "center": self.center.tolist(), "radius": self.radius}

    def __repr__(self) -> str:
        return f"Ball(center={self.center.tolist()}, radius={self.radius:g})"
