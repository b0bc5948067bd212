"""Polytopes (polyhedra) ``A y <= b``."""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_vector
from ..errors import InvalidSetError
from .base import ConvexSet
from .halfspace import Halfspace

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
        self.A = A
        self.b = as_vector(b, "b", A.shape[0])
        norms = np.linalg.norm(A, axis=1)
        if np.any(norms == 0):
            raise InvalidSetError(f"`A` must have no zero rows, row {int(np.argmin(norms))} is 0")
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
