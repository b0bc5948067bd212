"""Very eccentric ellipsoids (semi-axes 1e-3 … 1e3, shape condition 1e12): certified answers.

The oracles are independent of proxreg: the projection by the secular equation solved in
50-digit arithmetic (:mod:`mpmath`, bisection on the multiplier with a direct linear solve, no
eigendecomposition) from the float data; the leaf's support function ``gᵀc + √(gᵀP⁻¹g)`` in the
same arithmetic for its cuts; the violation in exact rationals (:mod:`fractions`).

What went wrong before: a secular candidate solved in the leaf's pencil frame missed the leaf by
far more than ``feas_tol`` (the frame's small eigenvalues carry ``nε·λ_max`` of error); the
leaf's own violation lost ``ε·|d|ᵀ|P||d|`` to rounding; the frame rescaled the shape by a
non-power of two (a different set by ~1e-6 at 3 000 away); tangent cuts were padded for a
well-conditioned leaf only. Together: 24 of 180 draws (3/5/8-D, three placements) UNKNOWN, and
certified lower bounds up to 1.2e-6 above the true distance.
"""

from __future__ import annotations

import math
from fractions import Fraction

import mpmath as mp
import numpy as np
import pytest

import proxreg as pr
from proxreg._frame import frame_of


def _rotation(rng, n):
    Q, R = np.linalg.qr(rng.standard_normal((n, n)))
    return Q * np.sign(np.diag(R))


def _case(n, seed, place, k=3.0):
    rng = np.random.default_rng([919, n, seed])
    V = _rotation(rng, n)
    ax = np.logspace(-k, k, n)
    S = (V / ax**2) @ V.T
    c = rng.uniform(-0.3, 0.3, n)
    E = pr.Ellipsoid(c, 0.5 * (S + S.T))
    if place == "beside":  # beside the thin side, well along the long axis
        x = c + 50 * ax[0] * V[:, 0] + 0.03 * ax[-1] * V[:, -1]
    elif place == "far":  # a few longest semi-axes away, any direction
        x = c + 3 * ax[-1] * rng.standard_normal(n)
    else:  # just outside, anywhere on the boundary
        u = rng.standard_normal(n)
        u /= math.sqrt(u @ E.shape @ u)
        x = c + u * (1 + 1e-3) + 1e-3 * ax[0] * rng.standard_normal(n)
    return E, x


def _distance(E, x, dps=50):
    """The distance from ``x`` to ``E`` (float data taken exactly), to ``dps`` digits."""
    with mp.workdps(dps):
        P = mp.matrix(E.shape.tolist())
        c = mp.matrix(E.center.tolist())
        X = mp.matrix(np.asarray(x, dtype=float).tolist())
        eye = mp.eye(len(x))

        def y_of(mu):
            return c + mp.lu_solve(eye + mu * P, X - c)

        def g(mu):
            d = y_of(mu) - c
            return (d.T * P * d)[0] - 1

        if g(0) <= 0:
            return 0.0
        lo, hi = mp.mpf(0), mp.mpf(1)
        while g(hi) > 0:
            lo, hi = hi, 2 * hi
        for _ in range(3 * dps + 20):
            mid = (lo + hi) / 2
            if g(mid) > 0:
                lo = mid
            else:
                hi = mid
        return float(mp.norm(y_of(hi) - X))


@pytest.mark.parametrize("place,n,seed", [
    ("beside", 3, 1), ("beside", 3, 2), ("beside", 5, 3), ("beside", 8, 0),
    ("far", 3, 0), ("far", 3, 4), ("far", 5, 1), ("far", 8, 2),
    ("near", 3, 5), ("near", 5, 6), ("near", 8, 7)])
def test_eccentric_ellipsoid_is_certified_at_the_true_distance(place, n, seed):
    E, x = _case(n, seed, place)
    ref = _distance(E, x)
    r = pr.project(E, x)
    assert r.status is pr.Status.OPTIMAL, (r.status, r.distance, ref)
    # the certificate: a member within the gap of a lower bound that is one
    assert r.lower_bound <= ref * (1 + 1e-14), (r.lower_bound, ref)
    assert r.distance - r.lower_bound <= max(1e-9 * r.feas_tol, 1e-7 * r.distance) + 1e-300
    assert abs(r.distance - ref) <= 1e-7 * ref
    assert E.contains(r.x)


def test_eccentric_draws_against_the_oracle():
    """Many draws, all three placements: every one OPTIMAL, no bound above the distance."""
    bad = []
    for n in (3, 5):
        for seed in range(8, 14):
            for place in ("beside", "far", "near"):
                E, x = _case(n, seed, place)
                r = pr.project(E, x)
                ref = _distance(E, x, dps=30)
                if (r.status is not pr.Status.OPTIMAL or abs(r.distance - ref) > 1e-7 * ref
                        or r.lower_bound > ref * (1 + 1e-13)):
                    bad.append((n, seed, place, r.status.value, r.distance, r.lower_bound, ref))
    assert not bad, bad


def test_the_frame_of_an_eccentric_ellipsoid_is_exact():
    """Its frame scales by a power of two: the frame's set is the user's set, exactly."""
    E, x = _case(3, 0, "far")
    fr = frame_of(E)
    assert fr is not None and math.frexp(fr.s)[0] == 0.5  # a power of two
    assert np.array_equal(fr.K.shape, E.shape * (fr.s * fr.s))
    assert np.array_equal(fr.K.shape / (fr.s * fr.s), E.shape)
    u = (x - fr.o) / fr.s
    assert _distance(fr.K, u, dps=30) * fr.s == pytest.approx(_distance(E, x, dps=30),
                                                              rel=1e-14)
    # a moderately eccentric one keeps the frame of its own size (the same search at any scale)
    E2 = pr.Ellipsoid(np.full(3, 40.0), np.diag([1.0, 4.0, 9.0]))
    assert frame_of(E2).s == 1.0 / 3.0


def _support(E, g, dps=50):
    with mp.workdps(dps):
        P = mp.matrix(E.shape.tolist())
        G = mp.matrix(np.asarray(g, dtype=float).tolist())
        c = mp.matrix(E.center.tolist())
        return (G.T * c)[0] + mp.sqrt((G.T * mp.inverse(P) * G)[0])


@pytest.mark.parametrize("seed", range(3))
def test_cuts_of_an_eccentric_ellipsoid_are_valid(seed):
    """Every tangent cut ``gᵀy <= h`` holds on the whole leaf: ``h >= gᵀc + √(gᵀP⁻¹g)``."""
    rng = np.random.default_rng(7700 + seed)
    for n in (3, 5):
        E, _ = _case(n, seed, "far")
        Ef = frame_of(E).K
        for leaf in (E, Ef):
            for _ in range(6):
                u = rng.standard_normal(n)
                x = leaf.center + 3e3 * u * np.sqrt(1.0 / np.linalg.eigvalsh(leaf.shape)[0])
                cut = leaf.cut(x)
                assert cut is not None
                g, h = cut
                with mp.workdps(50):
                    assert mp.mpf(float(h)) >= _support(leaf, g), (n, seed)


def _exact_violation(E, y):
    """The leaf's violation formula at the float data, exactly (rationals, 40-digit roots).

    The least of the radial move ``‖d‖·|r - 1|/r`` and the gradient move
    (``Ellipsoid._violation``; the one of ``tests/test_membership_floor.py``).
    """
    n = len(y)
    d = [Fraction(float(a)) - Fraction(float(b)) for a, b in zip(y, E.center, strict=True)]
    P = [[Fraction(float(v)) for v in row] for row in E.shape]
    Pd = [sum(P[j][i] * d[j] for j in range(n)) for i in range(n)]
    f = sum(d[i] * Pd[i] for i in range(n)) - 1
    if f == 0:
        return 0.0
    gn2 = sum(t * t for t in Pd)
    lam = Fraction(float(E._w_top))
    with mp.workdps(40):
        def q(x):
            return mp.mpf(x.numerator) / x.denominator

        af = abs(q(f))
        r = mp.sqrt(q(f) + 1)
        best = mp.sqrt(q(sum(t * t for t in d))) * af / (r * (r + 1))
        if f > 0 and gn2 * (gn2 - lam * f) >= 0:
            best = min(best, af * mp.sqrt(q(gn2)) / (q(gn2) + mp.sqrt(q(gn2 * (gn2 - lam * f)))))
        elif f < 0:
            best = min(best, af / (2 * mp.sqrt(q(gn2))))
        return float(best if f > 0 else -best)


def test_the_violation_of_an_eccentric_ellipsoid_is_accurate():
    """Near the boundary, where the float ``dᵀPd`` loses ~1e-7 of itself, the leaf's violation
    agrees with the exact one to ``RESOLUTION`` of the shortest semi-axis (or to its own
    relative rounding); the batch and the single-row forms agree."""
    RESOLUTION = 2.0 ** -36  # proxreg.sets.ellipsoid.RESOLUTION (checked below)
    rng = np.random.default_rng(5)
    for n in (3, 5, 8):
        E, _ = _case(n, 1, "beside")
        a_min = 1.0 / math.sqrt(np.linalg.eigvalsh(E.shape)[-1])
        for _ in range(10):
            u = rng.standard_normal(n)
            u /= math.sqrt(u @ E.shape @ u)
            Y = E.center + u * (1 + rng.uniform(-1e-9, 1e-9, (4, 1)))
            v = E._violation(Y)
            for j in range(4):
                ex = _exact_violation(E, Y[j])
                assert abs(v[j] - ex) <= RESOLUTION * a_min + 1e-14 * abs(ex), (n, v[j], ex)
                assert E._violation1(Y[j:j + 1]) == v[j]
    from proxreg._frame import _RES
    from proxreg.sets.ellipsoid import RESOLUTION as RES

    assert _RES == RES == RESOLUTION  # the membership floor's copy of the constant
