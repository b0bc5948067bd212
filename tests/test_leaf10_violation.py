"""An ellipsoid's violation is tight: an upper bound on the distance that is the distance to
first order near the boundary, on every side of an eccentric ellipsoid.

It was ``(‖y - c‖_P - 1)·a_max``, which beside the thin side of semi-axes 1e-3 … 1e3 overstates
the distance a millionfold, so one ulp of the coordinates moved it by ~1e-7 and the reported
``feas_tol`` there was 2e-5 of the thin semi-axis. The oracles: the distance from the secular
equation in 50-digit arithmetic (mpmath), and the leaf's formula in exact rationals
(``tests/test_membership_floor.py``'s ``_exact_violation``) for the membership floor.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_membership_floor import _exact_violation

import proxreg as pr
from proxreg._frame import membership_tol, membership_tols

mp = pytest.importorskip("mpmath")


def _signed_distance(E, y, dps=50):
    """The distance from ``y`` to ``E`` (outside) or minus the distance to its boundary (inside),
    for the float data taken exactly: the secular equation of the nearest boundary point."""
    with mp.workdps(dps):
        ev, V = mp.eigsy(mp.matrix(E.shape.tolist()))
        n = len(y)
        z = V.T * (mp.matrix([float(t) for t in y]) - mp.matrix(E.center.tolist()))
        f = sum(ev[i] * z[i] ** 2 for i in range(n)) - 1
        if f == 0:
            return 0.0

        def g(mu):
            return sum(ev[i] * z[i] ** 2 / (1 + mu * ev[i]) ** 2 for i in range(n)) - 1

        if f > 0:
            lo, hi = mp.mpf(0), mp.mpf(1)
            while g(hi) > 0:
                hi *= 2
        else:
            lo, hi = -1 / max(ev) * (1 - mp.mpf(10) ** -(dps - 5)), mp.mpf(0)
        for _ in range(4 * dps):
            mid = (lo + hi) / 2
            if g(mid) > 0:
                lo = mid
            else:
                hi = mid
        mu = (lo + hi) / 2
        d = mp.sqrt(sum((z[i] / (1 + mu * ev[i]) - z[i]) ** 2 for i in range(n)))
        return float(d if f > 0 else -d)


def _eccentric(rng, n):
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    ax = 10 ** rng.uniform(-3, 3, n)
    E = pr.Ellipsoid(rng.uniform(-1, 1, n) * 10, (V / ax**2) @ V.T)
    return E, V, ax


@pytest.mark.parametrize("seed", range(4))
def test_the_violation_bounds_the_distance_and_is_tight_near_the_boundary(seed):
    """60 points per seed at 1e-12 … 1 (relative) from the boundary of ellipsoids of semi-axes
    1e-3 … 1e3, in and out, a third beside the thin side: ``|v| >= |dist|`` (up to the
    membership floor), the sign right beyond it, and ``|v| <= 1.001·|dist|`` within 1e-6."""
    rng = np.random.default_rng([1010, 6, seed])
    for k in range(60):
        n = int(rng.integers(2, 4))
        E, V, ax = _eccentric(rng, n)
        u = V[:, np.argmin(ax)] + 1e-3 * rng.standard_normal(n) if k % 3 == 0 else \
            rng.standard_normal(n)
        u /= math.sqrt(u @ E.shape @ u)
        t = 1 + rng.choice([-1, 1]) * 10 ** rng.uniform(-12, 0)
        y = E.center + u * t
        v = float(E.violation(y[None])[0])
        assert E._violation1(y[None]) == v  # one row and many: the same arithmetic
        dist = _signed_distance(E, y)
        floor = membership_tol(E, y, 0.0)
        assert abs(v) >= abs(dist) - floor, (v, dist, floor)
        if abs(dist) > floor:
            assert (v > 0) == (dist > 0)
        if abs(t - 1) < 1e-6 and abs(dist) > 2 * floor:
            assert abs(v) <= 1.001 * abs(dist) + floor, (v, dist)


@pytest.mark.parametrize("seed", range(3))
def test_the_floor_bounds_the_error_of_the_tight_violation(seed):
    """The float violation against the same formula in exact rationals, within the floor; the
    floor beside the thin side far below the old one (2e-5 of the thin semi-axis)."""
    rng = np.random.default_rng([1010, 7, seed])
    beside = []
    for k in range(60):
        n = int(rng.integers(2, 6))
        E, V, ax = _eccentric(rng, n)
        u = V[:, np.argmin(ax)] + 1e-3 * rng.standard_normal(n) if k % 3 == 0 else \
            rng.standard_normal(n)
        u /= math.sqrt(u @ E.shape @ u)
        t = 1 + rng.choice([-1, 1]) * 10 ** rng.uniform(-15, 0)
        y = E.center + u * t
        err = abs(float(E._violation(y[None])[0]) - _exact_violation(E, y))
        tol = membership_tol(E, y, 0.0)
        assert err <= tol and err <= membership_tols(E, y[None], 0.0)[0], (err, tol)
        if k % 3 == 0 and abs(t - 1) < 1e-6:
            beside.append(tol / ax.min())
    assert beside and float(np.median(beside)) < 1e-9


def test_an_eccentric_ellipsoid_reports_the_default_tolerance_beside_its_thin_side():
    """Semi-axes 1e-3 … 1e3 (rotated, 3-D/5-D/8-D), points beside the thin side: OPTIMAL at the
    50-digit distance with ``feas_tol`` the default ``1e-9`` of the leaf's scale (was 2e-5 of
    the thin semi-axis: 2e-8 absolute)."""
    from test_leaf9_eccentric import _case, _distance

    for n in (3, 5, 8):
        for seed in range(3):
            E, x = _case(n, seed, "beside")
            r = pr.project(E, x)
            d = float(_distance(E, x))
            assert r.status is pr.Status.OPTIMAL
            assert r.lower_bound <= d * (1 + 1e-15)
            assert abs(r.distance - d) <= 1e-9 * d
            assert r.feas_tol <= 1e-9 * 2.0 ** -9  # 1e-9 of the scale 2^-10 (≈ 1e-3)
            assert E.contains(r.x, tol=r.feas_tol)
