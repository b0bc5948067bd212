"""Ellipsoids ``(y - c)ᵀ P (y - c) <= 1``."""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_vector, frozen
from ..errors import InvalidSetError
from .quadratic import QuadraticLeaf

__all__ = ["Ellipsoid"]


class Ellipsoid(QuadraticLeaf):
    """The ellipsoid ``{y : (y - c)ᵀ P (y - c) <= 1}`` with ``P`` symmetric positive definite.

    Parameters
    ----------
    center : array_like, shape (n,)
    shape : array_like, shape (n, n)
        The matrix ``P``; its eigenvalues are ``1 / semi-axis²``.

    Notes
    -----
    The Euclidean projection has no closed form: it is ``(I + μP)⁻¹(x + μPc)`` for the root
    ``μ >= 0`` of a secular equation. proxreg computes it as a QP with supporting-hyperplane cuts
    (each cut tangent at the boundary point on the segment from ``c`` to the iterate), with a dual
    lower bound. The closure of the complement, ``{(y - c)ᵀP(y - c) >= 1}``, is reverse-convex.
    """

    def __init__(self, center, shape):
        self.center = as_vector(center, "center")
        n = self.center.size
        P = np.array(as_matrix(shape, "shape", (n, n)))
        if not np.allclose(P, P.T, atol=1e-10 * (1 + np.abs(P).max())):
            raise InvalidSetError("`shape` must be symmetric")
        P = 0.5 * (P + P.T)
        w = np.linalg.eigvalsh(P)
        if w.min() <= 0:
            raise InvalidSetError(
                f"`shape` must be positive definite, got smallest eigenvalue {w.min():.3g}"
            )
        self.shape = frozen(P)
        self.dim = n
        self._Q = self.shape
        self._q = frozen(-2.0 * P @ self.center)
        self._c = float(self.center @ P @ self.center - 1.0)
        self._interior = self.center
        self._sqrt_w_min = float(np.sqrt(w.min()))

    def _violation(self, P):
        d = P - self.center
        r = np.sqrt(np.maximum(np.einsum("...i,ij,...j->...", d, self.shape, d), 0.0))
        # (r - 1) is the violation in the ellipsoid's own scale; divide by the largest semi-axis
        # factor so that it is at most the Euclidean distance to the boundary
        return (r - 1.0) / self._sqrt_w_min

    def bounding_box(self):
        """See :meth:`Set.bounding_box`."""
        half = np.sqrt(np.diag(np.linalg.inv(self.shape)))
        return self.center - half, self.center + half

    def is_empty(self) -> bool:
        """See :meth:`ConvexSet.is_empty`."""
        return False

    def to_dict(self) -> dict:
        """See :meth:`Set.to_dict`."""
        return {"type": "ellipsoid", "center": self.center.tolist(), "shape": self.shape.tolist()}

    def __repr__(self) -> str:
        return f"Ellipsoid(center={self.center.tolist()}, shape=<{self.dim}x{self.dim}>)"
