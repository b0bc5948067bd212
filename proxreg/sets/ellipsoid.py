"""Ellipsoids ``(y - c)ᵀ P (y - c) <= 1``, and elliptic cylinders when ``P`` is singular."""

from __future__ import annotations

import numpy as np

from .._validate import as_matrix, as_vector, frozen
from ..errors import InvalidSetError
from .quadratic import QuadraticLeaf

__all__ = ["Ellipsoid"]


class Ellipsoid(QuadraticLeaf):
    """The set ``{y : (y - c)ᵀ P (y - c) <= 1}`` with ``P`` symmetric positive semidefinite.

    With ``P`` positive definite this is an ellipsoid. With a singular ``P`` it is an elliptic
    cylinder, unbounded along the null space of ``P`` (still convex): ``P = diag(1, …, 1, 0)/k``
    is the seed's cylinder ``y₁² + … + y_{n-1}² <= k`` around ``c``.

    Parameters
    ----------
    center : array_like, shape (n,)
    shape : array_like, shape (n, n)
        The matrix ``P`` (symmetric, positive semidefinite, nonzero); its positive eigenvalues
        are ``1 / semi-axis²``, its null space the cylinder's axis directions.

    Notes
    -----
    The Euclidean projection has no closed form: it is ``(I + μP)⁻¹(x + μPc)`` for the root
    ``μ >= 0`` of a secular equation. proxreg computes it as a QP with supporting-hyperplane cuts
    (each cut tangent at the projection of the iterate onto the ellipsoid alone, in the metric of
    the projection), with a dual lower bound. The closure of the complement,
    ``{(y - c)ᵀP(y - c) >= 1}``, is reverse-convex.
    """

    def __init__(self, center, shape):
        self.center = as_vector(center, "center")
        n = self.center.size
        P = np.array(as_matrix(shape, "shape", (n, n)))
        if not np.allclose(P, P.T, atol=1e-10 * (1 + np.abs(P).max())):
            raise InvalidSetError("`shape` must be symmetric")
        P = 0.5 * (P + P.T)
        w, V = np.linalg.eigh(P)
        top = float(np.abs(w).max())
        if w.min() < -1e-12 * max(top, 1e-300) or top == 0.0:
            raise InvalidSetError(
                "`shape` must be positive semidefinite and nonzero, got smallest eigenvalue "
                f"{w.min():.3g}" if top > 0 else "`shape` must be nonzero (it is the zero matrix)"
            )
        keep = w > 1e-12 * top
        self.shape = frozen(P)
        self.dim = n
        self._Q = self.shape
        self._q = frozen(-2.0 * P @ self.center)
        self._c = float(self.center @ P @ self.center - 1.0)
        self._interior = self.center
        # smallest positive eigenvalue: the cross-section's largest semi-axis is 1/√ of it
        self._sqrt_w_min = float(np.sqrt(w[keep].min()))
        # half-widths of the bounding box: √((P⁺)_ii) along range directions, ∞ along any
        # coordinate with a component in the null space
        if keep.all():
            half = np.sqrt(np.diag(np.linalg.inv(P)))
        else:
            Vr, V0 = V[:, keep], V[:, ~keep]
            half = np.sqrt(np.maximum(np.einsum("ij,j,ij->i", Vr, 1.0 / w[keep], Vr), 0.0))
            half[np.linalg.norm(V0, axis=1) > 1e-9] = np.inf
        self._half = frozen(half)

    def _violation(self, P):
        d = P - self.center
        r = np.sqrt(np.maximum(np.einsum("...i,ij,...j->...", d, self.shape, d), 0.0))
        # (r - 1) is the violation in the ellipsoid's own scale; divide by the largest semi-axis
        # factor so that it is at most the Euclidean distance to the boundary
        return (r - 1.0) / self._sqrt_w_min

    def bounding_box(self):
        """See :meth:`Set.bounding_box` (infinite along the axis of a cylinder)."""
        return self.center - self._half, self.center + self._half

    def is_empty(self) -> bool:
        """See :meth:`ConvexSet.is_empty`."""
        return False

    def to_dict(self) -> dict:
        """See :meth:`Set.to_dict`."""
        return {"type": "ellipsoid", "center": self.center.tolist(), "shape": self.shape.tolist()}

    def __repr__(self) -> str:
        return f"Ellipsoid(center={self.center.tolist()}, shape=<{self.dim}x{self.dim}>)"
