"""A half-space or polytope row with a tiny normal (``max|a_i|`` = 1e-200, 1e-300) is the set
it says: it was refused as "zero" (its squared norm underflows). The oracle: membership decided
in exact rational arithmetic on the data as given, and the distance to the half-space
``(a·x - b)/‖a‖`` evaluated exactly (rationals, a 60-digit root)."""

from __future__ import annotations

import decimal
from fractions import Fraction

import numpy as np
import pytest

import proxreg as pr


def _exact_side(a, b, y):
    return sum(Fraction(float(ai)) * Fraction(float(yi)) for ai, yi in zip(a, y, strict=True)) \
        - Fraction(float(b))


def _exact_distance(a, b, x):
    s = _exact_side(a, b, x)
    nn = sum(Fraction(float(ai)) ** 2 for ai in a)
    with decimal.localcontext() as ctx:
        ctx.prec = 60
        num = decimal.Decimal(max(s, 0).numerator) / decimal.Decimal(max(s, 0).denominator)
        den = (decimal.Decimal(nn.numerator) / decimal.Decimal(nn.denominator)).sqrt()
        return float(num / den)


@pytest.mark.parametrize("scale", [1e-141, 1e-200, 1e-300, 3e-310])
def test_a_tiny_normal_is_the_set_it_says(scale):
    rng = np.random.default_rng(int(-np.log10(scale)))
    n = 3
    for _ in range(5):
        a = rng.normal(size=n) * scale
        b = float(rng.normal()) * scale
        H = pr.Halfspace(a, b)
        Y = rng.normal(size=(200, n)) * 3
        inside = H.contains(Y, tol=0.0)
        exact = np.array([_exact_side(a, b, y) <= 0 for y in Y])
        assert np.array_equal(inside, exact)
        for x in Y[:10]:
            r = pr.project(H, x)
            assert r.status is pr.Status.OPTIMAL
            assert r.distance == pytest.approx(_exact_distance(a, b, x), rel=1e-12, abs=1e-12)
        A = np.vstack([a, rng.normal(size=n)])
        P = pr.Polytope(A, np.array([b, 1.0]))
        x = Y[0] + 5
        r = pr.project(P, x)
        assert r.status is pr.Status.OPTIMAL and P.contains(r.x)
        assert r.distance >= max(_exact_distance(a, b, x), _exact_distance(A[1], 1.0, x)) - 1e-9


def test_a_zero_normal_is_still_refused():
    with pytest.raises(pr.InvalidSetError, match="nonzero"):
        pr.Halfspace([0.0, 0.0], 1.0)
    with pytest.raises(pr.InvalidSetError, match="zero rows"):
        pr.Polytope([[0.0, 0.0], [1.0, 0.0]], [1.0, 1.0])
