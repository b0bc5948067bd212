"""Axis-aligned boxes."""

from __future__ import annotations

import numpy as np

from .._validate import as_vector
from ..errors import DimensionError, InvalidSetError
from .base import ConvexSet
from .halfspace import Halfspace

__all__ = ["Box"]


class Box(ConvexSet):
    """The box ``{y : lo <= y <= hi}`` (entries of ``lo``/``hi`` may be infinite).

    Notes
    -----
    Projection (closed form): ``P(x) = clip(x, lo, hi)``. The closure of the complement is the
    union of the half-spaces ``{y_i <= lo_i}`` and ``{y_i >= hi_i}`` over finite bounds.
    """

    is_polyhedral = True
    has_closed_form = True

    def __init__(self, lo, hi):
        self.lo = as_vector(lo, "lo", allow_inf=True)
        self.hi = as_vector(hi, "hi", allow_inf=True)
        if self.lo.size != self.hi.size:
            raise DimensionError(
                f"`lo` and `hi` must have the same length, got {self.lo.size} and {self.hi.size}"
            )
        if np.any(self.lo > self.hi):
            i = int(np.flatnonzero(self.lo > self.hi)[0])
            raise InvalidSetError(
                f"`lo` must be <= `hi` everywhere, got lo[{i}]={self.lo[i]} > hi[{i}]={self.hi[i]}"
            )
        if np.any(self.lo == np.inf) or np.any(self.hi == -np.inf):
            raise InvalidSetError("`lo` must not be +inf and `hi` must not be -inf")
        self.dim = self.lo.size

    def _violation(self, P):
        return np.maximum.reduce(np.maximum(self.lo - P, P - self.hi), axis=-1)

    def project_closed_form(self, P):
        """See :meth:`ConvexSet.project_closed_form`."""
        return np.clip(P, self.lo, self.hi)

    def linear_rows(self):
        """See :meth:`ConvexSet.linear_rows`."""
        n = self.dim
        eye = np.eye(n)
        up, dn = np.isfinite(self.hi), np.isfinite(self.lo)
        G = np.vstack([eye[up], -eye[dn]])
        h = np.concatenate([self.hi[up], -self.lo[dn]])
        return G, h, np.zeros((0, n)), np.zeros(0)

    def complement_parts(self):
        """See :meth:`ConvexSet.complement_parts`."""
        n = self.dim
        eye = np.eye(n)
        parts = [Halfspace(eye[i], self.lo[i]) for i in range(n) if np.isfinite(self.lo[i])]
        parts += [Halfspace(-eye[i], -self.hi[i]) for i in range(n) if np.isfinite(self.hi[i])]
        return ("union", parts)

    def bounding_box(self):
        """See :meth:`Set.bounding_box`."""
        return self.lo.copy(), self.hi.copy()

    def to_dict(self) -> dict:
        """See :meth:`Set.to_dict`."""
        return {"type": "box", "lo": self.lo.tolist(), "hi": self.hi.tolist()}

    def __repr__(self) -> str:
        return f"Box(lo={self.lo.tolist()}, hi={self.hi.tolist()})"
