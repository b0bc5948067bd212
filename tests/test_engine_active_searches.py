"""The active-set engine's three ways through a sphere node agree, and agree with SCIP.

A sphere node's subtree can be searched one node at a time (the plain active-set search), after
the convex relaxation of the sphere and its mandatory half-spaces (``_sphere_relax``: a weak-duality
bound that may close or empty the subtree), or in batches of whole levels (``_subtree``). Each is
a complete search on its own; switching the other two off must not change a certified answer.
SCIP (tests/oracle.py) is the independent global optimum on instances small enough for it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracle import brute_force_distance, is_member, scip_project

import proxreg as pr
from proxreg.engine import active_set as AS


def enclosed(rng, n, m, spread):
    """A point near the origin inside ``m`` overlapping balls of a far box (issue 7's family)."""
    K = pr.Box(-4 * np.ones(n), 4 * np.ones(n))
    for j in range(m):
        c = rng.normal(size=n) * (0.15 if j == 0 else spread)
        K = K - pr.Ball(c, rng.uniform(0.5, 1.0))
    return K, rng.normal(size=n) * 0.05


MODES = {
    "plain": {"_BATCH_DIM": -1, "_SOCP_DIM": 10**6},       # one node at a time, no relaxation
    "relaxation": {"_BATCH_DIM": -1, "_SOCP_DIM": -1},     # the convex relaxation everywhere
    "batched": {"_BATCH_DIM": 10**6, "_SOCP_DIM": 10**6},  # whole subtrees in level passes
}


def project_with(mode, K, x, monkeypatch, **kw):
    with monkeypatch.context() as m:
        for k, v in MODES[mode].items():
            m.setattr(AS, k, v)
        return pr.project(K, x, **kw)


def certified(K, x, r):
    assert r.status is pr.Status.OPTIMAL, r
    assert r.stats["engine"] == "active-set"
    assert is_member(K, r.x[None], 1e-7)[0]
    assert r.lower_bound <= r.distance <= r.lower_bound + max(1e-9, 1e-7 * r.distance) + 1e-15
    assert math.isclose(r.distance, float(np.linalg.norm(r.x - x)), rel_tol=1e-9)


# instances where even the plain search is quick: (seed, n, m, spread)
CASES = [(1000, 3, 17, 0.5), (1001, 4, 23, 0.7), (1003, 5, 23, 0.5), (1002, 6, 24, 0.35),
         (1006, 3, 26, 0.35), (1009, 4, 14, 0.5)]


@pytest.mark.parametrize("seed,n,m,spread", CASES)
def test_enclosed_by_balls_every_search_agrees(seed, n, m, spread, monkeypatch):
    K, x = enclosed(np.random.default_rng(seed), n, m, spread)
    default = pr.project(K, x)
    certified(K, x, default)
    for mode in MODES:
        r = project_with(mode, K, x, monkeypatch)
        certified(K, x, r)
        assert r.distance == pytest.approx(default.distance, rel=2e-7, abs=1e-12), mode
    if n == 3:  # dense sampling: no sampled member is closer
        rng = np.random.default_rng(seed)
        assert default.distance <= brute_force_distance(K, x, rng, 4000) + 1e-9


@pytest.mark.parametrize("seed,n,m", [(3, 4, 12), (1, 3, 12)])
def test_enclosed_by_balls_against_scip(seed, n, m):
    K, x = enclosed(np.random.default_rng(seed), n, m, 0.35)
    r = pr.project(K, x)
    certified(K, x, r)
    _, ds, status = scip_project(K, x, time_limit=30, gap=1e-8)
    assert status in ("optimal", "gaplimit")
    assert r.distance == pytest.approx(ds, rel=1e-6, abs=1e-8)


@pytest.mark.parametrize("n,spread", [(9, 0.3), (10, 0.4)])
def test_high_dimensional_clusters_relaxation_against_batches(n, spread, monkeypatch):
    # above the batch dimension the relaxation closes sphere nodes; the batched search alone
    # (no relaxation at all) must find the same optimum
    rng = np.random.default_rng(509 + n)
    K, x = enclosed(rng, n, int(rng.integers(12, 41)), spread)
    r = pr.project(K, x)
    certified(K, x, r)
    b = project_with("batched", K, x, monkeypatch)
    certified(K, x, b)
    assert r.distance == pytest.approx(b.distance, rel=2e-7)


def test_limits_inside_a_batched_subtree_are_honest(monkeypatch):
    K, x = enclosed(np.random.default_rng(1007), 5, 34, 0.35)
    full = pr.project(K, x)
    certified(K, x, full)
    for mode in ("batched", "relaxation"):
        for k in (5, 60):
            r = project_with(mode, K, x, monkeypatch, max_nodes=k)
            assert r.status is pr.Status.NODE_LIMIT
            assert r.nodes <= k
            assert r.lower_bound <= full.distance + 1e-12
            if np.all(np.isfinite(r.x)):
                assert r.distance >= full.distance - 1e-12
                assert is_member(K, r.x[None], 1e-7)[0]
    seen = []
    r = pr.project(K, x, callback=lambda k, lb, d, y: seen.append(lb) or k >= 3)
    assert r.status is pr.Status.CALLBACK_STOP and seen
    assert all(lb <= full.distance + 1e-12 for lb in seen)


def test_a_sphere_covered_by_the_others_is_proven_empty(monkeypatch):
    # the middle ball's sphere lies inside the union of two others: its node has no feasible
    # point, which the relaxation proves with a Farkas-type multiplier (not by the backend's word)
    K = (pr.Box(-3 * np.ones(3), 3 * np.ones(3)) - pr.Ball([0, 0, 0], 0.5)
         - pr.Ball([0.45, 0, 0], 0.8) - pr.Ball([-0.45, 0, 0], 0.8))
    x = np.array([0.01, 0.02, 0.0])
    for mode in MODES:
        r = project_with(mode, K, x, monkeypatch)
        certified(K, x, r)
        # the answer is on the rim where the two big spheres meet, or on one of them
        assert r.distance <= 0.8 + 0.45 + 1e-9
    ref = project_with("plain", K, x, monkeypatch)
    assert pr.project(K, x).distance == pytest.approx(ref.distance, rel=1e-9)


# -- far points: the answer in the set's own coordinates ---------------------------------------
@pytest.mark.parametrize("far", [1e6, 1e8, 1e12])
def test_far_points_land_exactly_on_their_boundary(far):
    # the search runs centred at x; the answer is recomputed on its active boundaries, so its
    # absolute error is the set's rounding, not eps·‖x‖ (before: 3e-9 at 1e8, 5e-5 at 1e12)
    K = pr.Box([-1, -1], [0.7, 1]) - pr.Ball([0, 0], 0.5)
    r = pr.project(K, [far, 0.3])
    assert r.status is pr.Status.OPTIMAL
    assert r.x[0] == 0.7 and r.x[1] == 0.3
    assert r.distance == pytest.approx(far - 0.7, rel=1e-15)
    c = np.array([0.1, 0.2, 0.3])
    K2 = pr.Ball(c, 0.7) & pr.Halfspace([1.0, 1.0, 1.0], 0.5)
    x = np.array([far, -0.3 * far, 0.1 * far])
    r = pr.project(K2, x)
    assert r.status is pr.Status.OPTIMAL
    assert r.stats["engine"] == "active-set"
    assert abs(float(np.linalg.norm(r.x - c)) - 0.7) <= 4e-16
    assert r.x.sum() <= 0.5 + 4e-16
    # the nearest point of the cap: on both boundaries (the rim), by the geometry of this x
    assert abs(r.x.sum() - 0.5) <= 4e-16
    assert r.distance == pytest.approx(float(np.linalg.norm(r.x - x)), rel=1e-15)
    # two holes and a box: the answer lies on a sphere and box faces
    K3 = pr.Box(-np.ones(3), np.ones(3)) - pr.Ball([1, 1, 1], 0.9) - pr.Ball([1, 0.9, 0.5], 0.8)
    x3 = np.array([far, far, 0.9 * far])
    r = pr.project(K3, x3)
    assert r.status is pr.Status.OPTIMAL and is_member(K3, r.x[None], 1e-15)[0]
    assert r.distance == pytest.approx(float(np.linalg.norm(r.x - x3)), rel=1e-15)


# -- a hole through the faces of a high-dimensional box ----------------------------------------
def corner_hole(rng, n, holes):
    """``[-1, 1]^n`` minus a ball around a point near the corner ``(0.8, …)`` that contains the
    corner, and ``holes - 1`` smaller balls; the point inside, pushed towards the corner."""
    K = pr.Box(-np.ones(n), np.ones(n))
    c0 = np.full(n, 0.8) + rng.uniform(-0.05, 0.05, n)
    K = K - pr.Ball(c0, 1.2)
    for _ in range(holes - 1):
        K = K - pr.Ball(c0 + rng.normal(size=n) * 0.3, rng.uniform(0.3, 0.8))
    return K, c0 + 0.05 + rng.uniform(-0.01, 0.01, n), c0


@pytest.mark.parametrize("n,holes", [(6, 1), (10, 1), (10, 3), (12, 3)])
def test_hole_through_many_box_faces(n, holes, monkeypatch):
    # the sphere's own nearest point is outside all n faces and the corner is inside the hole:
    # the plain search enumerates subsets of faces (2^n); the vertex cut closes it in a few nodes
    K, x, _ = corner_hole(np.random.default_rng(10 * n + holes), n, holes)
    r = pr.project(K, x)
    certified(K, x, r)
    assert r.nodes <= 10
    ref = project_with("batched", K, x, monkeypatch)
    certified(K, x, ref)
    assert ref.nodes > 2 ** (n - 1) - 10  # the subsets of faces, without the relaxation
    assert r.distance == pytest.approx(ref.distance, rel=2e-7)
    if n == 6:
        _, ds, status = scip_project(K, x, time_limit=30, gap=1e-8)
        assert status in ("optimal", "gaplimit")
        assert r.distance == pytest.approx(ds, rel=1e-6)


@pytest.mark.parametrize("n", [16, 30])
def test_hole_through_the_faces_of_a_big_box_is_certified(n, monkeypatch):
    K, x, c0 = corner_hole(np.random.default_rng(n), n, 3)
    r = pr.project(K, x)
    certified(K, x, r)
    assert r.nodes <= 10
    if n == 16:  # the subsets of faces without the relaxation: 2^15 nodes, in batches
        ref = project_with("batched", K, x, monkeypatch, max_nodes=200_000)
        certified(K, x, ref)
        assert r.distance == pytest.approx(ref.distance, rel=2e-7)
    # members of the big hole's sphere inside the box: all coordinates but one just below the
    # upper face, the last one where the sphere is (the shape of the answer); none is nearer
    rad = 1.2
    rng = np.random.default_rng(1)
    Y = np.repeat(1.0 - rng.uniform(0, 0.05, (n, 1)) ** 2 * rng.uniform(0, 1, (n, n)), 1, axis=0)
    j = np.arange(n)
    Y[j, j] = 0.0
    rest = np.sum((Y - c0) ** 2, axis=1) - (0.0 - c0[j]) ** 2
    Y[j, j] = c0[j] - np.sqrt(np.maximum(rad * rad - rest, 0.0))
    ok = is_member(K, Y, 1e-12)
    assert np.min(np.linalg.norm(Y[ok] - x, axis=1)) >= r.distance - 1e-12


# -- a metric on polyhedral trees ----------------------------------------------------------------
def general_engine(K, x, **kw):
    import importlib

    project = importlib.import_module("proxreg.project")
    old = project._active
    project._active = lambda K, opts: None
    try:
        return pr.project(K, x, **kw)
    finally:
        project._active = old


def obstacle_metric_case(rng, n, polytope):
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    for _ in range(int(rng.integers(2, 5))):
        c = rng.uniform(-2, 2, n)
        K = K - pr.Box(c - rng.uniform(0.2, 0.8, n), c + rng.uniform(0.2, 0.8, n))
    if polytope:
        K = K - pr.Polytope(rng.normal(size=(n + 3, n)), rng.uniform(0.3, 1, n + 3))
    M = rng.normal(size=(n, n))
    return K, M @ M.T + 0.3 * np.eye(n)


@pytest.mark.parametrize("seed,n,polytope", [(0, 2, True), (1, 3, False), (2, 4, False),
                                             (3, 3, True), (4, 2, False)])
def test_polyhedral_trees_in_a_metric_against_the_general_engine(seed, n, polytope):
    rng = np.random.default_rng(seed)
    K, W = obstacle_metric_case(rng, n, polytope)
    done = 0
    for _ in range(6):
        x = rng.uniform(-2.5, 2.5, n)
        if K.contains(x):
            continue
        r = pr.project(K, x, metric=W)
        assert r.status is pr.Status.OPTIMAL, r
        assert r.stats["engine"] == "active-set"
        assert is_member(K, r.x[None], 1e-7)[0]
        d = r.x - x
        assert r.distance == pytest.approx(math.sqrt(d @ W @ d), rel=1e-12)
        assert r.lower_bound <= r.distance
        g = general_engine(K, x, metric=W, time_limit=30)
        assert g.status is pr.Status.OPTIMAL
        assert r.distance == pytest.approx(g.distance, rel=1e-7, abs=1e-10)
        done += 1
    assert done
    b = pr.project_batch(K, rng.uniform(-2.5, 2.5, (4, n)), metric=W)
    assert all(s is pr.Status.OPTIMAL for s in b.status)


def test_curved_leaves_in_a_metric_stay_with_the_general_engine():
    K = pr.Box([-2, -2], [2, 2]) - pr.Ball([0, 0], 0.5)
    W = np.array([[2.0, 0.3], [0.3, 1.0]])
    r = pr.project(K, [0.1, 0.05], metric=W)
    assert r.success and (r.stats or {}).get("engine") != "active-set"


def test_an_ill_conditioned_metric_is_honest():
    rng = np.random.default_rng(7)
    K, _ = obstacle_metric_case(rng, 3, False)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    W = Q @ np.diag([1e-5, 1.0, 1e5]) @ Q.T  # condition 1e10
    x = np.array([0.3, -0.2, 2.4])
    r = pr.project(K, x, metric=W)
    g = general_engine(K, x, metric=W, time_limit=30)
    assert r.lower_bound <= g.distance * (1 + 1e-9) + 1e-12
    if r.success:
        assert r.distance == pytest.approx(g.distance, rel=1e-6)
        assert is_member(K, r.x[None], 1e-6)[0]


def faces_case(rng, n, kind):
    """A ball hole cutting many faces of ``[-1, 1]^n`` in three placements, 0–3 more holes."""
    K = pr.Box(-np.ones(n), np.ones(n))
    if kind == "corner":
        c0, r = np.full(n, 0.9) + rng.uniform(-0.1, 0.1, n), rng.uniform(0.8, 1.5)
    elif kind == "half the faces":
        c0, r = np.concatenate([np.full(n // 2, 0.85), rng.uniform(-0.3, 0.3, n - n // 2)]), 1.0
    else:  # a big ball at the centre through every face
        c0, r = rng.uniform(-0.1, 0.1, n), 1.05 * np.sqrt(n) * rng.uniform(0.6, 0.95)
    K = K - pr.Ball(c0, r)
    for _ in range(int(rng.integers(0, 4))):
        K = K - pr.Ball(c0 + rng.normal(size=n) * 0.4, rng.uniform(0.3, 0.8))
    return K, c0 + rng.normal(size=n) * 0.05 * r


@pytest.mark.parametrize("kind", ["corner", "half the faces", "centre"])
@pytest.mark.parametrize("n", [10, 24])
def test_balls_through_many_faces_in_other_placements(kind, n, monkeypatch):
    K, x = faces_case(np.random.default_rng(n + len(kind)), n, kind)
    r = pr.project(K, x)
    certified(K, x, r)
    assert r.nodes <= 10
    if n == 10:  # the enumeration of face subsets, batched, without any relaxation
        ref = project_with("batched", K, x, monkeypatch, max_nodes=100_000)
        certified(K, x, ref)
        assert r.distance == pytest.approx(ref.distance, rel=2e-7)


def test_a_big_ball_through_every_face_against_scip():
    K, x = faces_case(np.random.default_rng(6 + len("centre")), 6, "centre")
    r = pr.project(K, x)
    certified(K, x, r)
    _, ds, status = scip_project(K, x, time_limit=30, gap=1e-8)
    assert status in ("optimal", "gaplimit")
    assert r.distance == pytest.approx(ds, rel=1e-6)
