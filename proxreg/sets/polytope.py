"""Polytopes (polyhedra) ``A y <= b``."""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_vector, frozen
from ..errors import InvalidSetError
from .base import ConvexSet
from .halfspace import SCALE_HI, SCALE_LO, Halfspace

__all__ = ["Polytope"]


class Polytope(ConvexSet):
    """The polyhedron ``{y : A y <= b}`` (bounded or not).

    Notes
    -----
    The Euclidean projection is the QP ``min ‖y - x‖² s.t. A y <= b``, solved by the default
    backend with a dual lower bound. The closure of the complement is the union over rows of the
    half-spaces ``{a_i·y >= b_i}``.
    """

    is_polyhedral = True

    def __init__(self, A, b):
        A = as_matrix(A, "A")
        b = as_vector(b, "b", A.shape[0])
        top = np.abs(A).max(axis=1) if A.size else np.zeros(A.shape[0])
        if np.any(top == 0):
            raise InvalidSetError(f"`A` must have no zero rows, row {int(np.argmin(top))} is 0")
        odd = (top < SCALE_LO) | (top > SCALE_HI)
        if odd.any():
            # rows whose norms would underflow or overflow: the same rows times the power of
            # two that brings their largest entry into [0.5, 1) (as a Halfspace does)
            k = -np.frexp(top)[1] * odd
            A2, b2 = np.ldexp(A, k[:, None]), np.ldexp(b, k)
            if not (np.all(np.isfinite(A2)) and np.all(np.isfinite(b2))):
                raise InvalidSetError("`A` and `b` cannot be rescaled into floating point")
            A, b = frozen(A2), frozen(b2)
        self.A = A
        self.b = b
        norms = np.linalg.norm(A, axis=1)
        self._norms = norms
        self.dim = A.shape[1]

    def _violation(self, P):
        return np.maximum.reduce((P @ self.A.T - self.b) / self._norms, axis=-1)

    def linear_rows(self):
        """See :meth:`ConvexSet.linear_rows`: unit rows (tolerances are distances)."""
        n = self.dim
        return (self.A / self._norms[:, None], self.b / self._norms, np.zeros((0, n)),
                np.zeros(0))

    def complement_parts(self):
        """See :meth:`ConvexSet.complement_parts`."""
        return ("union", [Halfspace(-self.A[i], -self.b[i]) for i in range(self.A.shape[0])])

    def is_empty(self) -> bool:
        """See :meth:`ConvexSet.is_empty`."""
        from scipy.optimize import linprog

        res = linprog(np.zeros(self.dim), A_ub=self.A, b_ub=self.b, bounds=(None, None),
                      method="highs")
        return res.status == 2

    def bounding_box(self):
        """See :meth:`Set.bounding_box`."""
        from scipy.optimize import linprog

        n = self.dim
        lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
        for i in range(n):
            for sign, out in ((1.0, lo), (-1.0, hi)):
                c = np.zeros(n)
                c[i] = sign
                res = linprog(c, A_ub=self.A, b_ub=self.b, bounds=(None, None), method="highs")
                if res.status == 0:  # pad: an LP solution carries the solver's tolerance
                    out[i] = res.x[i] - sign * 1e-7 * (1.0 + abs(res.x[i]))
        return lo, hi

    def to_dict(self) -> dict:
        """See :meth:`Set.to_dict`."""
        return {"type": "polytope", "A": self.A.tolist(), "b": self.b.tolist()}

    def __repr__(self) -> str:
        return f"Polytope(rows={self.A.shape[0]}, dim={self.dim})"
