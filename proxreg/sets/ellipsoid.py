"""Ellipsoids ``(y - c)ᵀ P (y - c) <= 1``, and elliptic cylinders when ``P`` is singular."""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_matrix, as_vector, frozen
from ..errors import InvalidSetError
from .quadratic import QuadraticLeaf, centred_form_accurate
from .reverse import ZERO_EIG

__all__ = ["Ellipsoid"]

_EPS = float(np.finfo(float).eps)
_add_reduce = np.add.reduce

RESOLUTION = 2.0 ** -36
"""The float violation of an :class:`Ellipsoid` is recomputed nearly exactly where its rounding
may exceed this fraction of the shortest semi-axis (1.5e-11: below a 70th of the default
tolerance of a lone ellipsoid, ``1e-9`` of that semi-axis). A ball-like ellipsoid near its
centre rounds to ~1e-15 of it (the float path); one of semi-axes 1e-3 … 1e3, 30 along its long
axis, to 1e-7."""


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
        # eigenvalues at the rounding level of the largest are a cylinder's axis (as for the
        # outside of it, ReverseConstraint); 1e-12 of it is kept (semi-axes 1e-3 … 1e3)
        keep = w > ZERO_EIG * n * top
        self.shape = frozen(P)
        self.dim = n
        self._Q = self.shape
        self._q = frozen(-2.0 * P @ self.center)
        self._c = float(self.center @ P @ self.center - 1.0)
        self._interior = self.center
        # smallest positive eigenvalue: the cross-section's largest semi-axis is 1/√ of it
        self._sqrt_w_min = float(np.sqrt(w[keep].min()))
        # the float violation is trusted when its error bound is below RESOLUTION of the
        # shortest semi-axis 1/√λmax (else it is recomputed nearly exactly)
        self._absP = frozen(np.abs(P))
        # |d|ᵀ|P||d| <= ρ(|P|)·‖d‖²: the float violation is trusted while (n + 4)ε·ρ(|P|)‖d‖²
        # (its rounding bound on r², as a move of r over (r + 1)) stays below the above
        rho = float(np.linalg.eigvalsh(self._absP)[-1]) * (1.0 + 1e-12)
        self._dd_trust = (RESOLUTION / math.sqrt(top) * self._sqrt_w_min
                          / ((n + 4) * _EPS * rho))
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
        r2 = np.einsum("...i,ij,...j->...", d, self.shape, d)
        if r2.shape == (1,):  # one row (the engine's residual): the same arithmetic in floats
            r2f = float(r2[0])
            r = math.sqrt(r2f) if r2f > 0.0 else (0.0 if r2f <= 0.0 else math.nan)
            if float(_add_reduce(d * d, axis=-1)[0]) > self._dd_trust * (r + 1.0):
                return np.array([self._violation_accurate(P[0])])
            return np.array([(r - 1.0) / self._sqrt_w_min])
        r = np.sqrt(np.maximum(r2, 0.0))
        # (r - 1) is the violation in the ellipsoid's own scale; divided by the largest semi-axis
        # factor it bounds the Euclidean distance to the boundary from above
        v = (r - 1.0) / self._sqrt_w_min
        # the rounding of dᵀPd (and of d) is up to (n + 4)ε·|d|ᵀ|P||d|; where that moves v by
        # more than RESOLUTION of the shortest semi-axis (an eccentric ellipsoid: 1e-3 … 1e3
        # loses ~1e-7 of r beside its thin side), r is recomputed nearly exactly
        bad = _add_reduce(d * d, axis=-1) > self._dd_trust * (r + 1.0)
        if bad.any():
            v = np.array(v, dtype=float)
            if v.ndim == 0:
                return self._violation_accurate(P)
            for i in np.flatnonzero(bad):
                v[i] = self._violation_accurate(P[i])
        return v

    def _violation_accurate(self, y):
        f = centred_form_accurate(y, self.center, self.shape)  # r² - 1
        if not math.isfinite(f):
            d = y - self.center
            return float((math.sqrt(max(float(d @ self.shape @ d), 0.0)) - 1.0)
                         / self._sqrt_w_min)
        return f / (math.sqrt(max(1.0 + f, 0.0)) + 1.0) / self._sqrt_w_min  # (r - 1)/√λmin

    def _tangent(self, b: np.ndarray):
        """Return the gradient cut at ``b``, its right-hand side valid for the rounded row.

        ``f(z) >= f(b) + ∇f(b)ᵀ(z - b)`` gives, for a member ``z = c + w`` and the computed
        row ``g̃ = ∇f(b) + δ``: ``g̃ᵀz <= g̃ᵀc + 2 + f(b) + δᵀw`` (``∇f(b)ᵀ(b - c) = 2(f(b) + 1)``),
        and ``|δᵀw| <= ‖δ‖·a`` (``a`` the largest semi-axis). ``f(b)`` is evaluated nearly
        exactly: for an eccentric ellipsoid its rounding in floats (``ε·|d|ᵀ|P||d|``, 1e-7 at
        semi-axes 1e-3 … 1e3) is far more than the usual padding. The generic cut's right-hand
        side when that is larger (a well-conditioned ellipsoid: the same cut as before).
        """
        grad, rhs = super()._tangent(b)
        a_max = self.__dict__.get("_a_max")
        if a_max is None:
            # the largest semi-axis from below-rounded λ_min (its error is ~nε·λ_max)
            w = np.linalg.eigvalsh(self.shape)
            lo = float(w[0]) - 4.0 * self.dim * _EPS * float(w[-1])
            a_max = self.__dict__["_a_max"] = (1.0 / math.sqrt(lo) if lo > 0
                                               and np.all(np.isfinite(self._half)) else math.inf)
        if not math.isfinite(a_max):
            return grad, rhs  # a cylinder: the generic cut
        f = self._f_accurate(b)
        if not math.isfinite(f):
            return grad, rhs
        d = np.abs(b - self.center)
        n = self.dim
        g_err = (n + 3) * _EPS * 2.0 * float(np.linalg.norm(self._absP @ d))  # ‖δ‖
        gc = float(grad @ self.center)
        gc_err = (n + 1) * _EPS * float(np.abs(grad) @ np.abs(self.center))
        s = gc + 2.0 + f
        pad = gc_err + g_err * a_max * (1.0 + 1e-9) + 8.0 * _EPS * (abs(gc) + 2.0
                                                                                 + abs(f))
        return grad, max(rhs, s + pad)

    def _f_accurate(self, y: np.ndarray) -> float:
        """``(y - c)ᵀP(y - c) - 1`` at one point, nearly exactly (no cancellation of ``c``)."""
        return centred_form_accurate(y, self.center, self.shape)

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
