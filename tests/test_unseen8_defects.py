"""What the sixth sweep (``benchmarks/unseen.py --new8``) found: what is fixed, as regressions,
and what is still open, as strict expected failures whose reasons give the limit.

* A unit ball minus one box ``[-w, w]^n`` (``w = 1.5/√n``) with the point 5 away along about
  ``(1, …, 1)``: the nearest sphere point lies in the box, the answer leaves it through one face
  (a closed form: the face of the largest coordinate). The active-set engine takes about
  ``6n + 18`` nodes (618 at 100-D, 2 s) and ends ``TIME_LIMIT`` at 200-D; a union of 5 balls
  minus 3 such boxes in 200-D ran 60 s (12 545 nodes) with an incumbent 60 % too far. Open.
* One rotated ellipsoid with semi-axes 1e-2 … 1e2 (shape condition 1e8), the point beside its
  thin side, ended ``UNKNOWN`` with no point in about 1 case in 9: fixed (0 of 240). With
  semi-axes 1e-3 … 1e3 (condition 1e12) about 1 case in 17 still did: fixed (candidates refined
  against the leaf itself, the leaf evaluated nearly exactly).
* Two curved convex leaves together with polyhedral rows (two ellipsoids ∩ a half-space through
  both) in 20-D, the point 10 or 50 away, ended ``UNKNOWN`` with no point at the cut loop's cap
  (~64 QPs): fixed (the joint dual on the active rows' subspace).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import unseen  # noqa: E402

import proxreg as pr  # noqa: E402


def _ball_minus_box(n, seed=0):
    rng = np.random.default_rng(seed)
    w = 1.5 / np.sqrt(n)
    K = pr.Ball(np.zeros(n), 1.0) - pr.Box(-w * np.ones(n), w * np.ones(n))
    x = np.ones(n) + 0.1 * rng.normal(size=n)
    x *= 5 / np.linalg.norm(x)
    return K, x, w


def _exit_one_face(x, w):
    """The distance from ``x`` to the unit ball minus ``[-w, w]^n`` when the nearest sphere
    point is in the box: over the faces ``y_i = ±w``, the nearest point of the disc the face cuts
    from the ball (by hand: move to the plane, then onto the disc of radius √(1 − w²))."""
    best = np.inf
    for i in range(x.size):
        for s in (1.0, -1.0):
            z = x.copy()
            z[i] = 0.0
            rho = np.sqrt(1 - w * w)
            nz = np.linalg.norm(z)
            t = z * min(1.0, rho / nz)
            y = t.copy()
            y[i] = s * w
            best = min(best, float(np.linalg.norm(y - x)))
    return best


@pytest.mark.parametrize("n", [5, 20])
def test_ball_minus_one_box_leaving_through_a_face_is_certified(n):
    K, x, w = _ball_minus_box(n)
    assert np.all(np.abs(x / np.linalg.norm(x)) < w)  # the sphere point is in the box
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    assert abs(r.distance - _exit_one_face(x, w)) <= 1e-9 * (1 + r.distance)


def test_ball_minus_one_box_in_50d_takes_few_nodes():
    """Was ~6n + 18 = 318 nodes (one face child at a time); the face children are now bounded
    and closed by the closed form of the ball cut by their face."""
    n = 50
    K, x, w = _ball_minus_box(n)
    r = pr.project(K, x, max_nodes=4 * n)
    assert r.status is pr.Status.OPTIMAL
    assert abs(r.distance - _exit_one_face(x, w)) <= 1e-9 * (1 + r.distance)


def _eccentric(n, seed):
    rng = np.random.default_rng(seed)
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    ax = np.logspace(-2, 2, n)
    S = (V / ax**2) @ V.T
    c = rng.uniform(-0.3, 0.3, n)
    return pr.Ellipsoid(c, 0.5 * (S + S.T)), c, V, ax


def _cvx_ellipsoid_distance(E, x, A=None, b=None, more=()):
    """The distance from ``x`` to ``E`` (∩ the ellipsoids ``more`` ∩ ``A y <= b``) by cvxpy."""
    import cvxpy as cp

    y = cp.Variable(x.size)
    cons = [cp.quad_form(y - F.center, F.shape) <= 1 for F in (E, *more)]
    if A is not None:
        cons.append(A @ y <= b)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(y - x)), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(np.sqrt(prob.value))


def test_eccentric_ellipsoid_far_and_beyond_its_long_axis_is_certified():
    for n in (3, 5, 8):
        for seed in range(2):
            E, c, V, ax = _eccentric(n, [86, n, seed])
            for x in (c + 300 * V[:, -1] / np.sqrt(2) + 300 * V[:, 0] / np.sqrt(2),
                      c + 120 * V[:, -1]):
                r = pr.project(E, x)
                assert r.status is pr.Status.OPTIMAL
                ref = _cvx_ellipsoid_distance(E, x)
                assert abs(r.distance - ref) <= 1e-6 * (1 + ref)


def test_eccentric_ellipsoid_beside_its_thin_side_is_certified():
    """(These 3-D / 5-D / 8-D cases ended UNKNOWN with no point.)"""
    bad = []
    for n, seed in ((3, 3), (5, 17), (8, 1)):
        E, c, V, ax = _eccentric(n, [87, n, seed])
        x = c + 0.5 * V[:, 0] + 3 * V[:, -1]
        r = pr.project(E, x)
        ref = _cvx_ellipsoid_distance(E, x)
        if r.status is not pr.Status.OPTIMAL or abs(r.distance - ref) > 1e-6 * (1 + ref):
            bad.append((n, r.status.value, r.distance, ref))
    assert not bad, bad


def _two_ellipsoids_and_a_halfspace(n, seed, far):
    place, K, x, _ = unseen.k_quadrics_and_rows(np.random.default_rng([88, seed]), n)[
        {2.0: 0, 10.0: 1, 50.0: 2}[far]]
    assert place.startswith("ellipsoid ∩ ellipsoid ∩ half-space")
    E1, E2, H = K.sets[0].sets + (K.sets[1],) if isinstance(K.sets[0], pr.Intersection) \
        else K.sets
    return K, x, E1, E2, H


@pytest.mark.parametrize("n", [3, 6])
def test_two_ellipsoids_and_a_halfspace_far_away_are_certified(n):
    for far in (2.0, 10.0, 50.0):
        K, x, E1, E2, H = _two_ellipsoids_and_a_halfspace(n, 0, far)
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
        ref = _cvx_ellipsoid_distance(E1, x, H.a[None], np.array([H.b]), (E2,))
        assert abs(r.distance - ref) <= 1e-6 * (1 + ref), (far, r.distance, ref)


def test_two_ellipsoids_and_a_halfspace_far_away_in_20d_are_certified():
    """(These ended UNKNOWN with no point at the cut loop's cap, ~64 QPs.)"""
    for far in (10.0, 50.0):
        K, x, E1, E2, H = _two_ellipsoids_and_a_halfspace(20, 0, far)
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
        ref = _cvx_ellipsoid_distance(E1, x, H.a[None], np.array([H.b]), (E2,))
        assert abs(r.distance - ref) <= 1e-6 * (1 + ref), (far, r.distance, ref)


def test_very_eccentric_ellipsoid_beside_its_thin_side_is_certified():
    bad = []
    for seed in (1, 9, 11):
        n = 3
        rng = np.random.default_rng([85, n, seed])
        V = unseen._rotation(rng, n)
        ax = np.logspace(-3, 3, n)
        S = (V / ax**2) @ V.T
        c = rng.uniform(-0.3, 0.3, n)
        E = pr.Ellipsoid(c, 0.5 * (S + S.T))
        x = c + 50 * ax[0] * V[:, 0] + 0.03 * ax[-1] * V[:, -1]
        r = pr.project(E, x)
        ref = _cvx_ellipsoid_distance(E, x)
        if r.status is not pr.Status.OPTIMAL or abs(r.distance - ref) > 1e-6 * (1 + ref):
            bad.append((seed, r.status.value, r.distance, ref))
    assert not bad, bad
