"""The ellipsoid floor of the membership check is sound and does not grow with the distance.

An :class:`~proxreg.Ellipsoid` leaf's violation (the least of three lengths of moves onto its
boundary, computed from ``dᵀPd``) is computed in floating point;
:func:`proxreg._frame.membership_tol` floors the check's tolerance at a bound of that
computation's error. The oracle: the same violation in exact rational arithmetic
(:mod:`fractions`, the square roots to 60 digits by :mod:`decimal`) at the float coordinates.
"""

from __future__ import annotations

import decimal
from fractions import Fraction

import numpy as np
import pytest
from oracle import rotated_spd

import proxreg as pr
from proxreg._frame import membership_tol, membership_tols


def _exact_violation(E, y):
    """The leaf's violation formula at the float data, exactly (rationals, 60-digit roots).

    With ``f = dᵀPd - 1``, ``r = √(f + 1)``: the least of the radial move ``‖d‖·|r - 1|/r``
    and the gradient move ``|f|·‖Pd‖/(‖Pd‖² + √(‖Pd‖²(‖Pd‖² - λ f)))`` outside (``λ`` the
    leaf's bound on ``λmax``), ``|f|/(2‖Pd‖)`` inside; ``a_max`` at the centre; signed as ``f``
    (see ``Ellipsoid._violation``; its rounding safety is not part of it).
    """
    n = len(y)
    d = [Fraction(float(a)) - Fraction(float(b)) for a, b in zip(y, E.center, strict=True)]
    P = [[Fraction(float(v)) for v in row] for row in E.shape]
    Pd = [sum(P[j][i] * d[j] for j in range(n)) for i in range(n)]
    f = sum(d[i] * Pd[i] for i in range(n)) - 1
    if f == 0:
        return 0.0
    gn2 = sum(t * t for t in Pd)
    dd = sum(t * t for t in d)
    lam = Fraction(float(E._w_top))
    with decimal.localcontext() as ctx:
        ctx.prec = 60

        def D(q):
            return decimal.Decimal(q.numerator) / decimal.Decimal(q.denominator)

        af = abs(D(f))
        r = (D(f) + 1).sqrt() if f > -1 else decimal.Decimal(0)
        if r == 0:
            best = af / decimal.Decimal(float(E._sqrt_w_min))
        else:
            best = D(dd).sqrt() * af / (r * (r + 1))
            if gn2 > 0:
                if f > 0:
                    disc = gn2 * (gn2 - lam * f)
                    if disc >= 0:
                        best = min(best, af * D(gn2).sqrt() / (D(gn2) + D(disc).sqrt()))
                else:
                    best = min(best, af / (2 * D(gn2).sqrt()))
        return float(best if f > 0 else -best)


@pytest.mark.parametrize("seed", range(6))
def test_the_floor_bounds_the_error_of_the_computed_violation(seed):
    rng = np.random.default_rng(9100 + seed)
    n = int(rng.integers(2, 6))
    for scale in (1e-3, 1.0, 1e3):
        E = pr.Ellipsoid(rng.uniform(-1, 1, n) * 1e3, rotated_spd(rng, n, 0.1 * scale, 10 * scale))
        for far in (0.0, 1.0, 1e3, 1e6):
            # near the boundary (the case the floor is for) and far from it
            u = rng.normal(size=n)
            u /= np.sqrt(u @ E.shape @ u)
            y = E.center + u * (1.0 + far)
            v = float(E._violation(y[None])[0])
            err = abs(v - _exact_violation(E, y))
            tol = membership_tol(E, y, 0.0)
            assert err <= tol, (scale, far, err, tol)
            assert membership_tols(E, y[None], 0.0)[0] >= err


@pytest.mark.filterwarnings("ignore::proxreg.ToleranceWarning")  # the 1e6 box: coarse defaults
def test_a_far_answer_keeps_the_requested_tolerance():
    # a box minus a 1e-3 ellipsoid, the point far outside the box: the answer is on the box's
    # face, far from the hole, and the result's feas_tol is the one asked (it was 1.26 — the
    # rounding of dᵀPd taken as the error of √(dᵀPd) — so a point 1 outside the box passed)
    n = 3
    for L in (1e4, 1e6):
        K = pr.Box(-L * np.ones(n), L * np.ones(n)) - pr.Ellipsoid(
            np.array([0.2, -0.3, 0.1]), np.diag([1.0, 2.0, 0.5]) * 1e6)
        x = np.array([1.5 * L, 0.2, 0.1])
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
        assert r.distance == pytest.approx(0.5 * L, rel=1e-12)
        ft = 1e-9 * 2.0 ** np.ceil(np.log2(L))  # the default: 1e-9 of the box's scale
        assert r.feas_tol <= ft, (L, r.feas_tol)
        y = r.x + np.array([100 * ft, 0.0, 0.0])  # 100 tolerances outside the box
        assert not K.contains(y)
        assert membership_tol(K, y, r.feas_tol) <= ft
