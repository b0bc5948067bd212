"""Half-spaces ``a·y <= b``."""

from __future__ import annotations

import numpy as np

from .._validate import as_scalar, as_vector
from ..errors import InvalidSetError
from .base import ConvexSet

__all__ = ["Halfspace"]


class Halfspace(ConvexSet):
    """The half-space ``{y : a·y <= b}``.

    Parameters
    ----------
    a : array_like, shape (n,), nonzero
    b : float

    Notes
    -----
    Projection (closed form): ``P(x) = x - a · max(0, a·x - b) / ‖a‖²``; in a metric ``G``:
    ``x - G⁻¹a · max(0, a·x - b) / (aᵀG⁻¹a)``. The closure of the complement is the half-space
    ``{a·y >= b}``.
    """

    is_polyhedral = True
    has_closed_form = True

    def __init__(self, a, b: float):
        self.a = as_vector(a, "a")
        self.b = as_scalar(b, "b")
        self._norm = float(np.linalg.norm(self.a))
        if self._norm == 0:
            raise InvalidSetError("`a` must be nonzero")
        self.dim = self.a.size

    def _violation(self, P):
        return (P @ self.a - self.b) / self._norm

    def project_closed_form(self, P):
        """See :meth:`ConvexSet.project_closed_form`."""
        t = np.maximum(0.0, P @ self.a - self.b) / self._norm**2
        return P - t[:, None] * self.a

    def linear_rows(self):
        """See :meth:`ConvexSet.linear_rows`: the row scaled to unit norm.

        Solvers' row tolerances are then distances, whatever the scale of ``a``.
        """
        n = self.dim
        return ((self.a / self._norm).reshape(1, n), np.array([self.b / self._norm]),
                np.zeros((0, n)), np.zeros(0))

    def complement_parts(self):
        """See :meth:`ConvexSet.complement_parts`."""
        return ("union", [Halfspace(-self.a, -self.b)])

    def bounding_box(self):
        """See :meth:`Set.bounding_box`."""
        n = self.dim
        lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
        nz = np.flatnonzero(self.a)
        if nz.size == 1:
            i = nz[0]
            if self.a[i] > 0:
                hi[i] = self.b / self.a[i]
            else:
                lo[i] = self.b / self.a[i]
        return lo, hi

    def to_dict(self) -> dict:
        """See :meth:`Set.to_dict`."""
        return {"type": "halfspace", "a": self.a.tolist(), "b": self.b}

    def __repr__(self) -> str:
        return f"Halfspace(a={self.a.tolist()}, b={self.b:g})"
