"""The active-set engine (balls and polyhedra) against independent oracles.

Oracles: SCIP's global optimum of the MIQCQP written from the set tree (tests/oracle.py), dense
sampling of members (an upper bound on the distance), the tree walked by tests/oracle.py for
membership, and the general engine (``bnb``) where both apply.
"""

from __future__ import annotations

import importlib
import math
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from oracle import (
    box_minus_balls,
    brute_force_distance,
    is_member,
    scip_project,
    union_of_balls,
    union_of_boxes,
)

import proxreg as pr
from proxreg.engine.tree import compile_set

PROJECT = importlib.import_module("proxreg.project")


def general_engine(K, x, monkeypatch, **kw):
    """The same projection through the general engine (the active-set hook switched off)."""
    with monkeypatch.context() as m:
        m.setattr(PROJECT, "_active", lambda K, opts: None)
        return pr.project(K, x, **kw)


# -- families ---------------------------------------------------------------------------------
def enclosed(rng, n, m):
    """A point at the origin inside ``m`` overlapping balls, inside a big box."""
    K = pr.Box(-4 * np.ones(n), 4 * np.ones(n))
    for _ in range(m):
        K = K - pr.Ball(rng.normal(size=n) * 0.5, rng.uniform(0.5, 1.0))
    return K


def swiss_cheese(rng, n, m):
    K = pr.Box(-np.ones(n), np.ones(n))
    for _ in range(m):
        K = K - pr.Ball(rng.uniform(-1, 1, n), rng.uniform(0.05, 0.3))
    return K


def obstacles(rng, n, m):
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    for _ in range(m):
        c = rng.uniform(-2, 2, n)
        K = K - pr.Box(c - rng.uniform(0.1, 0.6, n), c + rng.uniform(0.1, 0.6, n))
    return K


def outside_polytope(rng, n, rows):
    A = rng.standard_normal((rows, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    return pr.Complement(pr.Polytope(A, rng.uniform(0.8, 1.5, rows)))


def decoys(rng, n, m):
    near = [pr.Box(rng.uniform(-1.5, -0.5, n), rng.uniform(0.5, 1.5, n))
            - pr.Ball(rng.uniform(-0.3, 0.3, n), 0.4)]
    far = []
    for _ in range(m):
        c = rng.uniform(-30, 30, n)
        far.append(pr.Ball(c, rng.uniform(0.5, 2)) if rng.random() < 0.5
                   else pr.Box(c - 1, c + 1))
    return pr.Union(*(far[: m // 2] + near + far[m // 2:]))


FAMILIES = {
    "enclosed": lambda rng, n: enclosed(rng, n, 8),
    "swiss cheese": lambda rng, n: swiss_cheese(rng, n, 12),
    "obstacles": lambda rng, n: obstacles(rng, n, 6),
    "outside polytope": lambda rng, n: outside_polytope(rng, n, 3 * n + 4),
    "decoys": lambda rng, n: decoys(rng, n, 10),
    "box minus balls": lambda rng, n: box_minus_balls(rng, n, 3),
    "union of boxes and a ball": lambda rng, n: pr.Union(union_of_boxes(rng, n, 2),
                                                         union_of_balls(rng, n, 2)),
}


def check(K, x, r, rng, samples=3000):
    assert r.status is pr.Status.OPTIMAL, r
    if isinstance(K, pr.Union) and all(isinstance(c, pr.Union) for c in K.sets):
        assert r.backend == "closed-form", r  # a union of closed forms: every member at once
    else:
        assert r.stats["engine"] == "active-set", r
    assert is_member(K, r.x[None], 1e-7)[0]
    assert r.lower_bound <= r.distance + 1e-15
    assert r.distance - r.lower_bound <= max(1e-9, 1e-7 * r.distance) + 1e-15
    assert math.isclose(r.distance, float(np.linalg.norm(r.x - x)), rel_tol=1e-9, abs_tol=1e-12)
    if K.dim <= 3:  # dense sampling: no sampled member is closer than the certified optimum
        assert r.distance <= brute_force_distance(K, x, rng, samples) + 1e-9


@pytest.mark.parametrize("family", list(FAMILIES))
@pytest.mark.parametrize("n", [2, 3])
def test_families_against_sampling_and_general_engine(family, n, monkeypatch):
    rng = np.random.default_rng([zlib.crc32(family.encode()), n])  # stable across processes
    for _ in range(3):
        K = FAMILIES[family](rng, n)
        for x in (np.zeros(n), rng.uniform(-2.5, 2.5, n), rng.uniform(-1, 1, n) * 0.3):
            if K.contains(x):
                continue
            r = pr.project(K, x)
            check(K, x, r, rng)
            if family in ("obstacles",) and len(K.sets) > 4:
                continue  # the general engine's normal form is too large here
            o = general_engine(K, x, monkeypatch, time_limit=20)
            if o.success:
                assert r.distance == pytest.approx(o.distance, rel=1e-6, abs=1e-8)


@pytest.mark.parametrize("family", list(FAMILIES))
def test_families_against_scip(family):
    rng = np.random.default_rng([zlib.crc32(family.encode()), 1])
    n = 3 if family != "outside polytope" else 5
    K = FAMILIES[family](rng, n)
    x = rng.uniform(-1, 1, n) * 0.5
    if K.contains(x):
        x = x + 3.0
    r = pr.project(K, x)
    _, ds, status = scip_project(K, x, time_limit=30, gap=1e-8)
    assert status in ("optimal", "gaplimit")
    assert r.success
    assert r.distance == pytest.approx(ds, rel=1e-5, abs=1e-7)
    assert is_member(K, r.x[None], 1e-7)[0]


def test_obstacle_field_is_no_longer_refused():
    rng = np.random.default_rng(3)
    K = obstacles(rng, 4, 30)
    x = np.zeros(4)
    r = pr.project(K, x)
    assert r.success and is_member(K, r.x[None], 1e-7)[0]
    b = pr.project_batch(K, np.vstack([x, x + 0.1, [9.0, 0, 0, 0]]))
    assert all(s is pr.Status.OPTIMAL for s in b.status)
    assert b.distance[0] == pytest.approx(r.distance, abs=1e-12)


def thousand_leaves(rng, n=50):
    """A 50-D box minus 600 balls and 399 boxes: 1 000 leaves, 40 600 atoms."""
    holes = [pr.Ball(rng.uniform(-2, 2, n), rng.uniform(0.5, 1.0)) for _ in range(600)]
    boxes = []
    for _ in range(399):
        c = rng.uniform(-2.5, 2.5, n)
        boxes.append(pr.Box(c - rng.uniform(0.2, 0.5, n), c + rng.uniform(0.2, 0.5, n)))
    K = pr.Intersection(pr.Box(-3 * np.ones(n), 3 * np.ones(n)),
                        *[pr.Complement(h) for h in holes], *[~b for b in boxes])
    return K, holes, boxes


def test_thousand_leaves_in_50d():
    rng = np.random.default_rng(11)
    n = 50
    K, holes, boxes = thousand_leaves(rng, n)
    cp = compile_set(K)
    assert cp.n_atoms == 2 * n + 600 + 399 * 2 * n
    for x in (holes[0].center + 0.1, 0.5 * (boxes[0].lo + boxes[0].hi), np.full(n, 3.5)):
        r = pr.project(K, x)
        assert r.success
        assert is_member(K, r.x[None], 1e-7)[0]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), fam=st.sampled_from(["swiss cheese", "obstacles",
                                                         "enclosed", "decoys"]))
def test_property_member_bound_and_batch(seed, fam):
    rng = np.random.default_rng(seed)
    K = FAMILIES[fam](rng, 2)
    X = rng.uniform(-2.5, 2.5, (4, 2))
    b = pr.project_batch(K, X)
    for i, x in enumerate(X):
        r = pr.project(K, x)
        assert r.success
        assert is_member(K, r.x[None], 1e-7)[0]
        assert r.lower_bound <= r.distance <= r.lower_bound + r.gap + 1e-15
        assert b.distance[i] == pytest.approx(r.distance, abs=1e-12)
        assert b.status[i] is r.status
    assert np.all(b.distance <= [brute_force_distance(K, x, rng, 1500) + 1e-9 for x in X])


# -- degenerate cases -------------------------------------------------------------------------
def test_point_at_a_sphere_centre():
    K = pr.Box([-2, -2, -2], [2, 2, 2]) - pr.Ball([0, 0, 0], 1.0)
    r = pr.project(K, [0.0, 0.0, 0.0])
    assert r.success and r.distance == pytest.approx(1.0, abs=1e-12)
    assert is_member(K, r.x[None], 1e-9)[0]
    # centre covered on the axis directions: the equidistant sphere must be searched further
    K2 = K - pr.Ball([1, 0, 0], 0.3) - pr.Ball([-1, 0, 0], 0.3)
    r2 = pr.project(K2, [0.0, 0.0, 0.0])
    assert r2.success and r2.distance == pytest.approx(1.0, abs=1e-9)
    assert is_member(K2, r2.x[None], 1e-9)[0]


def test_tangent_balls_and_a_cusp():
    # two tangent holes: the point between them must leave through the other sides
    K = pr.Box([-3, -3], [3, 3]) - pr.Ball([-1, 0], 1.0) - pr.Ball([1, 0], 1.0)
    r = pr.project(K, [0.0, 0.0])
    assert r.success and r.distance == pytest.approx(0.0, abs=1e-9)  # the tangency point
    r = pr.project(K, [0.1, 0.1])
    rng = np.random.default_rng(0)
    check(K, np.array([0.1, 0.1]), r, rng)
    # union of two tangent balls, point outside near the cusp
    U = pr.Ball([-1, 0], 1.0) | pr.Ball([1, 0], 1.0)
    r = pr.project(U, [0.0, 0.3])
    assert r.success and r.distance == pytest.approx(math.sqrt(1 + 0.09) - 1, rel=1e-9)


def test_coincident_faces():
    K = pr.Box([-1, -1], [1, 1]) - pr.Box([-1, -0.5], [0, 0.5]) - pr.Box([0, -0.5], [1, 0.5])
    x = np.array([0.1, 0.1])
    r = pr.project(K, x)
    rng = np.random.default_rng(1)
    check(K, x, r, rng)
    # each difference is a closure: the shared face x = 0 belongs to both, hence to K
    assert r.distance == pytest.approx(0.1, abs=1e-12)
    H = pr.Halfspace([1.0, 0.0], 0.0) & pr.Halfspace([2.0, 0.0], 0.0) & ~pr.Ball([0, 0], 1)
    r = pr.project(H, [-0.5, 0.0])
    assert r.success and r.distance == pytest.approx(0.5, abs=1e-12)


@pytest.mark.parametrize("scale,shift", [(1e-3, 0.0), (1e3, 0.0), (1.0, 1e3), (1.0, 1e6)])
def test_scaling_and_translation(scale, shift):
    rng = np.random.default_rng(4)
    n = 3
    holes = [(rng.uniform(-1, 1, n), rng.uniform(0.2, 0.6)) for _ in range(10)]
    obst = [(rng.uniform(-1, 1, n), rng.uniform(0.1, 0.3, n)) for _ in range(5)]

    def build(s, t):
        K = pr.Box((-1.2 * np.ones(n)) * s + t, (1.2 * np.ones(n)) * s + t)
        for c, r in holes:
            K = K - pr.Ball(c * s + t, r * s)
        for c, w in obst:
            K = K - pr.Box((c - w) * s + t, (c + w) * s + t)
        return K

    base = build(1.0, 0.0)
    for x in (np.zeros(n), rng.uniform(-1.5, 1.5, n), holes[0][0]):
        r0 = pr.project(base, x)
        r1 = pr.project(build(scale, shift), x * scale + shift)
        assert r0.success and r1.success
        tol = 1e-9 * (1 + shift / scale)
        assert r1.distance / scale == pytest.approx(r0.distance, rel=1e-7, abs=tol)


# -- honesty ----------------------------------------------------------------------------------
def test_limits_and_callback_are_honest():
    rng = np.random.default_rng(3)
    K = pr.Box(-5 * np.ones(3), 5 * np.ones(3))
    for _ in range(24):
        K = K - pr.Ball(rng.normal(size=3) * 0.6, rng.uniform(0.6, 1.2))
    x = np.zeros(3)
    full = pr.project(K, x)
    assert full.success and full.nodes > 2
    r = pr.project(K, x, max_nodes=2)
    assert r.status is pr.Status.NODE_LIMIT
    assert r.lower_bound <= full.distance + 1e-12
    assert not np.all(np.isfinite(r.x)) or r.distance >= full.distance - 1e-12
    seen = []
    r = pr.project(K, x, callback=lambda k, lb, d, y: seen.append((k, lb)) or k >= 2)
    assert r.status is pr.Status.CALLBACK_STOP and seen
    assert all(lb <= full.distance + 1e-12 for _, lb in seen)


def test_empty_set_is_proven():
    K = pr.Box([0, 0], [1, 1]) & pr.Halfspace([1.0, 0.0], -1.0) - pr.Ball([5, 5], 1)
    r = pr.project(K, [3.0, 3.0])
    assert r.status is pr.Status.EMPTY
    assert not np.isfinite(r.x).any()


def test_outside_the_domain_goes_to_the_general_engine():
    E = pr.Ellipsoid([0.0, 0.0], np.diag([1.0, 4.0]))
    K = pr.Box([-2, -2], [2, 2]) - E
    r = pr.project(K, [0.1, 0.1])
    assert r.success and (r.stats or {}).get("engine") != "active-set"
    # an isotropic ellipsoid is a ball, in the domain
    K2 = pr.Box([-2, -2], [2, 2]) - pr.Ellipsoid([0.0, 0.0], np.eye(2) * 4.0)
    r2 = pr.project(K2, [0.1, 0.0])
    assert r2.stats["engine"] == "active-set" and r2.distance == pytest.approx(0.4)


def test_small_sets_keep_indexing_the_normal_form():
    K = pr.Ball([0.0, 0.0], 2.0) - pr.Ball([0.0, 0.0], 0.5)
    r = pr.project(K, [0.1, 0.0])
    assert r.stats["engine"] == "active-set"
    assert K.pieces[r.piece].label == r.piece_label
    assert r.stats["nodes"] == r.nodes and r.stats["us_per_node_qp"] >= 0
