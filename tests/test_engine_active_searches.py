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
