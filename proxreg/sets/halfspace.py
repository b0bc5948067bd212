"""Half-spaces ``a·y <= b``."""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_scalar, as_vector, frozen
from ..errors import InvalidSetError
from .base import ConvexSet

__all__ = ["Halfspace"]

SCALE_LO, SCALE_HI = 1e-140, 1e140
"""A normal (a row) whose largest entry is outside this range is rescaled by a power of two: its
squared norm would underflow or overflow (``Halfspace([1e-200, 0], 1e-200)`` was refused as
"zero")."""


class Halfspace(ConvexSet):
    """The half-space ``{y : a·y <= b}``.

    Parameters
    ----------
    a : array_like, shape (n,), nonzero
        (with ``max|a_i|`` below 1e-140 or above 1e140, ``a`` and ``b`` are stored times the power
        of two that brings it into [0.5, 1): the same set)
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
        a = as_vector(a, "a")
        b = as_scalar(b, "b")
        top = float(np.abs(a).max())
        if top == 0:
            raise InvalidSetError("`a` must be nonzero")
        if not SCALE_LO <= top <= SCALE_HI:
            # a normal whose norm would underflow or overflow (1e-200): the same set exactly,
            # written with a and b times the power of two that brings max|a| into [0.5, 1)
            k = -math.frexp(top)[1]
            a2, b2 = np.ldexp(a, k), math.ldexp(b, k)
            if not (np.all(np.isfinite(a2)) and math.isfinite(b2)):
                raise InvalidSetError("`a` and `b` cannot be rescaled into floating point: "
                                      f"max|a| = {top:.3g}, b = {b:.3g}")
            a, b = frozen(a2), float(b2)
        self.a = a
        self.b = b
        self._norm = float(np.linalg.norm(self.a))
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
