"""Defects the fourth sweep of ``benchmarks/unseen.py`` (``--new6``, ``--stream``) found.

Each is tested against an independent answer (brute force over sampled members, the membership
test of ``tests/oracle.py``); an open one is an ``xfail(strict=True)`` whose owner flips it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from oracle import brute_force_distance, is_member, rotated_spd

import proxreg as pr


def obstacle_loop(m, n=2, seed=0):
    """``K = K - obstacle`` in a loop, the way a user writes an obstacle field: a box minus
    ``m`` small balls and boxes (the tree is ``m`` intersections deep)."""
    rng = np.random.default_rng(seed)
    K = pr.Box(-10 * np.ones(n), 10 * np.ones(n))
    for j in range(m):
        c = rng.uniform(-9.5, 9.5, n)
        s = rng.uniform(0.01, 0.05)
        K = K - (pr.Ball(c, s) if j % 2 else pr.Box(c - s, c + s))
    K = K - pr.Ball(np.zeros(n), 0.5)
    return K, np.array([0.1] + [0.0] * (n - 1))


def test_obstacle_field_built_in_a_loop_round_trips_through_json():
    K, x = obstacle_loop(150)
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL and abs(r.distance - 0.4) <= 1e-9
    K2 = pr.from_json(json.dumps(K.to_dict()))  # one intersection of 152 members (associativity)
    assert K2 == K
    r2 = pr.project(K2, x)
    assert r2.status is pr.Status.OPTIMAL and abs(r2.distance - r.distance) <= 1e-12


def test_obstacle_field_below_the_depth_limit_round_trips():
    """The same kind with 60 obstacles (within the format's depth): the same answer back."""
    K, x = obstacle_loop(60)
    K2 = pr.from_json(json.dumps(K.to_dict()))
    r, r2 = pr.project(K, x), pr.project(K2, x)
    assert r.status is r2.status is pr.Status.OPTIMAL
    assert abs(r.distance - 0.4) <= 1e-9 and abs(r2.distance - r.distance) <= 1e-12


def carve_and_add(m, seed=0):
    """A 2-D field where a user carves ``m`` no-go ellipses and puts a small landing pad (box)
    back inside each, in a loop: ``K = (K - E_i) | pad_i`` (``2m`` alternations deep); the point
    in the last ellipse, 0.12 from its pad's centre."""
    rng = np.random.default_rng(seed)
    K = pr.Box(-5 * np.ones(2), 5 * np.ones(2))
    for _ in range(m):
        c = rng.uniform(-4, 4, 2)
        K = (K - pr.Ellipsoid(c, rotated_spd(rng, 2, 0.2, 0.4))) | pr.Box(c - 0.05, c + 0.05)
    return K, c + np.array([0.12, 0.0])


def _check_carve_and_add(m):
    K, x = carve_and_add(m)
    r = pr.project(K, x, time_limit=60)
    assert r.status is pr.Status.OPTIMAL, r.status
    assert is_member(K, r.x[None], 2 * r.feas_tol + 1e-9)[0]
    bd = brute_force_distance(K, x, np.random.default_rng(1), 4000)
    assert r.distance <= bd + 1e-9
    # the pad is 0.07 away along the first axis; a nearer member would be a part of the field
    assert r.distance <= 0.07 + 1e-12


def test_carve_and_add_40_ellipses_is_answered():
    _check_carve_and_add(40)


def test_carve_and_add_80_ellipses_is_answered():
    # 160 alternations of unions and intersections: refused by the normal form's old nesting
    # limit (150, NotRepresentableError); its construction is now iterative (limit 1 000)
    _check_carve_and_add(80)


def interval_set(s):
    """A 1-D soak tree (seed 64, case 81), reduced and scaled by ``s``: ``[-3, 3] ∩ {y >= 0.7274}
    ∩ ~[0.4633, 1.9049] ∩ (~[-0.770, 1.161] ∪ [-0.637, 1.215])`` = ``[1.9049, 3]``; the point
    0.4448 (its projection is the interval's left end, 1.4601 away)."""
    B = pr.Box([-3.0 * s], [3.0 * s])
    H = pr.Halfspace([-0.9731516244897848], -0.707877 * s)
    C1 = pr.Complement(pr.Box([0.4633316871549711 * s], [1.904908181605361 * s]))
    U = pr.Union(pr.Complement(pr.Box([-0.769907703116117 * s], [1.1612091406083398 * s])),
                 pr.Box([-0.6368137548449071 * s], [1.2153373428139864 * s]))
    return pr.Intersection(B, H, C1, U), np.array([0.4447942 * s])


def test_interval_set_is_certified_unscaled():
    K, x = interval_set(1.0)
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    assert abs(r.distance - (1.904908181605361 - 0.4447942)) <= 1e-12
    assert is_member(K, r.x[None], 1e-12)[0]


@pytest.mark.parametrize("s", [1e-3, 10.0, 1e2, 1e3, 1e5, 1e6, 1e8])
def test_interval_set_is_certified_at_every_scale(s):
    """Was UNKNOWN ('no feasible point was found', right bound, 1 node) at ×1e2, ×1e3, ×1e5 and
    ×1e6 (OPTIMAL at ×1, ×10, ×1e4, ×1e7); certified since the active-set engine splits the
    root through its ORs (a52631b)."""
    K, x = interval_set(s)
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL, r.message
    assert abs(r.distance - s * (1.904908181605361 - 0.4447942)) <= 1e-9 * s
    assert is_member(K, r.x[None], 2 * r.feas_tol)[0]


@pytest.mark.filterwarnings("ignore::proxreg.ToleranceWarning")  # from 1e7: finer than 1e-3
def test_small_obstacle_in_a_large_workspace_is_not_ignored():
    n = 3
    x = np.full(n, 0.3)
    c = x + 4e-4 * np.ones(n) / np.sqrt(n)
    # the defaults of a set of flat leaves follow its smallest leaf (down to 2^-42 of the
    # largest): at 1e6 x was answered as a member (feas_tol 1.05e-3, 1e-9 of the box)
    for L in (1e5, 1e6, 1e7, 1e8, 1e9):
        K = pr.Box(-L * np.ones(n), L * np.ones(n)) - pr.Ball(c, 1e-3)
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
        # the nearest point leaves the ball along c -> x: 1e-3 - 4e-4 away
        assert abs(r.distance - 6e-4) <= 1e-9, (L, r.distance, r.feas_tol)
        assert np.linalg.norm(r.x - c) >= 1e-3 - 1e-9
