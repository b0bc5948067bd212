"""Sets of balls and polyhedra with a few curved leaves: answered through their relaxation.

`proxreg.project` projects onto the relaxation (curved holes dropped, curved leaves by their
bounding boxes: a superset, answered by the active-set engine) and keeps that answer only when
it lies in the set. Checked against SCIP and against the general engine (the same calls with
the relaxation switched off): the same distances, every relaxed answer a member of the set,
fall-back whenever a curved leaf matters, EMPTY only for empty sets.
"""

import importlib

import numpy as np
import pytest
from oracle import is_member, sample_members

import proxreg as pr

PROJECT = importlib.import_module("proxreg.project")


def _general(K, x, **kw):
    """The same call with the relaxation switched off: the general engine's answer."""
    orig = PROJECT._relaxed_answer
    PROJECT._relaxed_answer = lambda *a: None
    try:
        return pr.project(K, x, **kw)
    finally:
        PROJECT._relaxed_answer = orig


def _relaxed(r) -> bool:
    return bool((r.stats or {}).get("relaxation"))


def _rot(rng, n):
    q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return q


def _flat_set(rng, n):
    """A box minus 2-5 balls and 0-2 boxes around the origin, and the holes' centres."""
    K = pr.Box(-np.ones(n), np.ones(n))
    centres = []
    for _ in range(int(rng.integers(2, 6))):
        centres.append(rng.uniform(-0.6, 0.6, n))
        K = K - pr.Ball(centres[-1], float(rng.uniform(0.2, 0.5)))
    for _ in range(int(rng.integers(0, 3))):
        c = rng.uniform(-0.6, 0.6, n)
        h = rng.uniform(0.05, 0.3, n)
        K = K - pr.Box(c - h, c + h)
    return K, centres


def _draw(rng, n):
    """The flat set minus a far ellipsoid; the point in one of its ball holes."""
    K, centres = _flat_set(rng, n)
    far = rng.normal(size=n)
    far *= float(rng.uniform(3.0, 6.0)) / np.linalg.norm(far)
    E = pr.Ellipsoid(far, np.diag(rng.uniform(0.5, 2.0, n)))
    c = centres[int(rng.integers(len(centres)))]
    return K - E, c + rng.uniform(-0.1, 0.1, n)


@pytest.mark.parametrize("seed", range(4))
def test_far_curved_holes_answered_by_the_relaxation_as_the_general_engine(seed):
    rng = np.random.default_rng(9100 + seed)
    used = 0
    for _ in range(12):
        n = int(rng.integers(2, 5))
        K, x = _draw(rng, n)
        r = pr.project(K, x)
        g = _general(K, x)
        assert r.status is pr.Status.OPTIMAL and g.status is pr.Status.OPTIMAL
        assert abs(r.distance - g.distance) <= 2e-8 * (1 + g.distance), (r.distance, g.distance)
        assert r.lower_bound <= g.distance + 1e-9 and r.lower_bound <= r.distance
        assert is_member(K, r.x[None], 1e-8)[0]
        used += _relaxed(r)
        if r.distance > 0:
            # no sampled member of K is closer than the certified bound
            S = sample_members(K, x, rng, 1500)
            if len(S):
                assert np.linalg.norm(S - x, axis=1).min() >= r.lower_bound - 1e-9
    assert used >= 10, used  # the far hole never matters: the calls take the relaxation


def test_against_scip():
    from oracle import scip_project

    rng = np.random.default_rng(9200)
    for _ in range(6):
        n = int(rng.integers(2, 4))
        K, x = _draw(rng, n)
        r = pr.project(K, x)
        _, ds, st = scip_project(K, x, time_limit=30, gap=1e-9)
        assert r.status is pr.Status.OPTIMAL
        if st == "optimal":
            assert abs(r.distance - ds) <= 1e-6 * (1 + ds), (r.distance, ds)


@pytest.mark.parametrize("seed", range(3))
def test_a_curved_hole_that_matters_falls_back(seed):
    """The ellipsoid hole covers the relaxation's answer: the general engine answers."""
    rng = np.random.default_rng(9300 + seed)
    n = 2 + seed
    K0 = pr.Box(-np.ones(n), np.ones(n)) - pr.Ball(np.zeros(n), 0.5)
    x = np.zeros(n)
    x[0] = 0.1
    y0 = pr.project(K0, x).x  # on the sphere, near +e0
    R = _rot(rng, n)
    E = pr.Ellipsoid(y0, R @ np.diag(rng.uniform(5.0, 30.0, n)) @ R.T)  # small, around y0
    K = K0 - E
    r = pr.project(K, x)
    g = _general(K, x)
    assert not _relaxed(r)
    assert r.status is pr.Status.OPTIMAL
    assert abs(r.distance - g.distance) <= 1e-9 * (1 + g.distance)
    assert r.distance > pr.project(K0, x).distance + 1e-6  # the hole moved the answer
    assert is_member(K, r.x[None], 1e-8)[0]


def test_a_curved_convex_leaf_is_not_relaxed():
    """A large ellipsoid ∩ box minus balls: no relaxation (the general engine is as quick)."""
    rng = np.random.default_rng(9400)
    for _ in range(4):
        n = int(rng.integers(2, 5))
        R = _rot(rng, n)
        E = pr.Ellipsoid(np.zeros(n), R @ np.diag(rng.uniform(0.02, 0.05, n)) @ R.T)  # radii 4.5-7
        K = (E & pr.Box(-np.ones(n), np.ones(n))) - pr.Ball(np.zeros(n), 0.4)
        x = rng.uniform(-0.2, 0.2, n)
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL and not _relaxed(r)
        assert abs(r.distance - (0.4 - np.linalg.norm(x))) <= 1e-9


def test_an_empty_relaxation_is_an_empty_set():
    n = 3
    A = pr.Box(-np.ones(n), np.ones(n))
    cover = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    E = pr.Ellipsoid(np.full(n, 0.5), np.diag([1.0, 2.0, 3.0]))
    K = (A - cover) - E  # empty: A is covered; its relaxation A - cover is empty too
    r = pr.project(K, np.full(n, 3.0))
    assert r.status is pr.Status.EMPTY and _relaxed(r)
    assert not np.isfinite(r.distance)
    g = _general(K, np.full(n, 3.0))
    assert g.status is pr.Status.EMPTY


def test_batch_rows_equal_project_and_metric_and_callback():
    rng = np.random.default_rng(9500)
    K, _ = _draw(rng, 3)
    X = rng.uniform(-0.9, 0.9, size=(40, 3))  # inside, in holes, outside
    b = pr.project_batch(K, X)
    for i in range(len(X)):
        r = pr.project(K, X[i])
        assert b.status[i] is r.status
        assert abs(b.distance[i] - r.distance) <= 1e-12 * (1 + r.distance)
    # a callback sees the general engine's search only (never an incumbent outside K)
    seen = []
    r = pr.project(K, X[0], callback=lambda info: seen.append(info))
    assert not _relaxed(r)
    # a metric: polyhedral sets compile in it, balls do not: a ball beyond the answer's reach
    # is folded to its truth value (active_set.solve_far_balls), else the relaxation answers
    W = np.diag([1.0, 4.0, 9.0])
    P = pr.Box(-np.ones(3), np.ones(3)) - pr.Box(-0.5 * np.ones(3), 0.5 * np.ones(3))
    Kp = P - pr.Ellipsoid(np.full(3, 5.0), np.eye(3))
    x = np.array([0.1, 0.2, -0.1])
    r, g = pr.project(Kp, x, metric=W), _general(Kp, x, metric=W)
    assert r.status is pr.Status.OPTIMAL and (_relaxed(r) or (r.stats or {}).get("far_balls"))
    assert abs(r.distance - g.distance) <= 1e-8 * (1 + g.distance)


def test_closed_form_relaxations():
    """A union of boxes, or one box, minus a far ellipsoid: the closed forms answer."""
    rng = np.random.default_rng(9600)
    E = pr.Ellipsoid(np.full(2, 40.0), np.diag([1.0, 3.0]))
    U = pr.Box([0.0, 0.0], [1.0, 1.0]) | pr.Box([2.0, 0.0], [3.0, 1.0])
    for K0 in (U, pr.Box([0.0, 0.0], [1.0, 1.0])):
        K = K0 - E
        for x in rng.uniform(-2.0, 5.0, size=(10, 2)):
            r, g = pr.project(K, x), _general(K, x)
            assert r.status is pr.Status.OPTIMAL
            assert abs(r.distance - pr.project(K0, x).distance) <= 1e-12
            assert abs(r.distance - g.distance) <= 1e-9 * (1 + g.distance)
            assert _relaxed(r) or r.distance == 0.0
    # an ellipse over the nearest face: the hole matters, the general engine answers
    E2 = pr.Ellipsoid(np.array([1.0, 0.5]), np.diag([25.0, 4.0]))  # semi-axes 0.2, 0.5
    x = np.array([1.3, 0.5])
    r, g = pr.project(U - E2, x), _general(U - E2, x)
    assert not _relaxed(r) and r.status is pr.Status.OPTIMAL
    assert abs(r.distance - g.distance) <= 1e-9 and r.distance > 0.3 + 1e-3
