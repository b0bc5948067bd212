"""Ellipsoids ``(y - c)ᵀ P (y - c) <= 1``, and elliptic cylinders when ``P`` is singular."""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_matrix, as_vector, frozen
from ..errors import InvalidSetError
from .quadratic import QuadraticLeaf, _two_diff, centred_form_accurate, matvec_accurate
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


def tight_rows(r2, dd, gn2, trust, kappa, w_top, sqrt_w_min):
    """Return :meth:`Ellipsoid._violation` of many rows from ``dᵀPd``, ``‖d‖²``, ``‖Pd‖²``.

    The leaf's constants (``trust``, ``kappa``, ``w_top``, ``sqrt_w_min``) are scalars, or arrays
    that broadcast against the rows (many leaves at once,
    :class:`proxreg.sets.membership._Ellipsoids`). Also returns the mask of the rows whose
    float ``dᵀPd`` is not trusted (to be evaluated nearly exactly by their leaf).
    """
    with np.errstate(all="ignore"):
        f = r2 - 1.0
        af = np.abs(f)
        r = np.sqrt(np.maximum(r2, 0.0))
        bad = dd > trust * (r + 1.0)
        dn = np.sqrt(dd)
        gn = np.sqrt(gn2)
        outside = f > 0.0
        disc = gn2 * (gn2 - w_top * f)
        den = np.where(outside, gn2 + np.sqrt(disc), 2.0 * gn2)  # (NaN: no gradient move)
        best = np.fmin(dn * af / (r * (r + 1.0)),  # the radial move (NaN at the centre)
                       af * (gn + kappa * dn + 16.0 * _EPS * gn) / den)
        best = np.where(r > 0.0, best, af / sqrt_w_min)  # the centre: a_max
        v = np.where(outside, best, -best)
        v[f == 0.0] = 0.0
    return v, bad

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
        self._kappa = (n + 2) * _EPS * rho  # (times ‖d‖/‖Pd‖: the rounding of Pd, relative)
        self._w_top = top * (1.0 + 1e-12) + 4.0 * n * _EPS * top  # >= λmax (rounding of eigh)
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
        """Return the signed distance bound of each row, tight to first order at the boundary.

        Outside: an upper bound on the distance to the leaf; inside: minus one on the distance
        to its boundary. With ``d = y - c``, ``f = dᵀPd - 1`` and ``r = √(dᵀPd)``, the least of
        three lengths of moves that reach the boundary: ``|r - 1|`` times the largest semi-axis,
        the radial move to ``c + d/r`` (``‖d‖·|r - 1|/r``), and the move along the gradient:
        ``f(y ∓ τPd) = f ∓ 2τ‖Pd‖² + τ²(Pd)ᵀP(Pd)`` with ``(Pd)ᵀP(Pd)`` between 0 and
        ``λmax‖Pd‖²``, so outside ``τ = f/(‖Pd‖² + √(‖Pd‖²(‖Pd‖² - λmax f)))`` reaches the leaf
        and inside ``τ = |f|/(2‖Pd‖²)`` reaches the boundary or beyond: ``τ‖Pd‖``, which is
        ``|f|/‖∇f‖`` to first order (exactly so inside), times its rounding safety (of ``Pd``:
        ``(n + 2)ε·ρ(|P|)‖d‖/‖Pd‖``). Beside the thin side of an eccentric ellipsoid (semi-axes
        1e-3 … 1e3) ``(r - 1)·a_max`` alone overstated the distance a millionfold. Rows whose
        float ``dᵀPd`` may round by more than :data:`RESOLUTION` of the shortest semi-axis are
        evaluated nearly exactly (``f`` by
        :func:`~proxreg.sets.quadratic.centred_form_accurate`, ``Pd`` by a twice-precision
        product). One row or many: the same arithmetic (bitwise).
        """
        d = P - self.center
        Pd = np.einsum("...i,ij->...j", d, self.shape)
        if P.shape[0] == 1 and self.dim < 8:
            # one row (the engine's residual): the same arithmetic in floats (numpy sums fewer
            # than 8 terms left to right from 0, as Python does)
            dl, pl = d[0].tolist(), Pd[0].tolist()
            r2f = sum([a * b for a, b in zip(dl, pl, strict=True)])
            ddf = sum([a * a for a in dl])
            gn2f = sum([b * b for b in pl])
            r = math.sqrt(r2f) if r2f > 0.0 else (0.0 if r2f <= 0.0 else math.nan)
            if ddf > self._dd_trust * (r + 1.0):
                return np.array([self._violation_accurate(P[0])])
            return np.array([self._tight(r2f - 1.0, math.sqrt(ddf), gn2f, self._kappa, r)])
        r2 = _add_reduce(d * Pd, axis=-1)
        dd = _add_reduce(d * d, axis=-1)
        gn2 = _add_reduce(Pd * Pd, axis=-1)
        if r2.shape == (1,):  # one row (the engine's residual): the same arithmetic in floats
            r2f = float(r2[0])
            r = math.sqrt(r2f) if r2f > 0.0 else (0.0 if r2f <= 0.0 else math.nan)
            ddf = float(dd[0])
            if ddf > self._dd_trust * (r + 1.0):
                return np.array([self._violation_accurate(P[0])])
            return np.array([self._tight(r2f - 1.0, math.sqrt(ddf), float(gn2[0]),
                                         self._kappa, r)])
        v, bad = tight_rows(r2, dd, gn2, self._dd_trust, self._kappa, self._w_top,
                            self._sqrt_w_min)
        if bad.any():
            v = np.array(v, dtype=float)
            for i in np.flatnonzero(bad):
                v[i] = self._violation_accurate(P[i])
        return v

    def _tight(self, f: float, dn: float, gn2: float, kappa: float, r: float | None = None
               ) -> float:
        """Return :meth:`_violation` of one row from ``f``, ``‖d‖``, ``‖Pd‖²`` (same arithmetic).

        ``kappa``: the relative rounding of ``Pd`` per ``‖d‖/‖Pd‖`` (floats or twice
        precision); ``r``: ``√(f + 1)`` as the caller computed it.
        """
        if f == 0.0:
            return 0.0
        if not (f == f and dn == dn and gn2 == gn2):
            return math.nan
        af = abs(f)
        if r is None:
            r = math.sqrt(max(1.0 + f, 0.0))
        if not r > 0.0:
            return math.copysign(af / self._sqrt_w_min, f)  # the centre: a_max
        best = dn * af / (r * (r + 1.0))  # the radial move (never longer than |r - 1|·a_max)
        if gn2 > 0.0:
            gn = math.sqrt(gn2)
            if f > 0.0:
                disc = gn2 * (gn2 - self._w_top * f)
                den = gn2 + math.sqrt(disc) if disc >= 0.0 else math.nan
            else:
                den = 2.0 * gn2
            if den == den:
                best = min(best, af * (gn + kappa * dn + 16.0 * _EPS * gn) / den)
        return best if f > 0.0 else -best

    def _violation_accurate(self, y):
        f = centred_form_accurate(y, self.center, self.shape)  # r² - 1
        d = y - self.center
        if not math.isfinite(f):
            return float((math.sqrt(max(float(d @ self.shape @ d), 0.0)) - 1.0)
                         / self._sqrt_w_min)
        dh, dl = _two_diff(np.asarray(y, dtype=float), self.center)
        Pd = matvec_accurate(self.shape, dh) + self.shape @ dl
        dn = math.sqrt(float(dh @ dh))
        # Pd in twice the precision: relative 2ε + (nε)²ρ(|P|)‖d‖/‖Pd‖ (the float's κ·nε)
        return self._tight(f, dn, float(Pd @ Pd), self._kappa * self.dim * _EPS + 2.0 * _EPS)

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
