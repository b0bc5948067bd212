"""Random trees of balls, boxes, half-spaces and their complements (``benchmarks/soak.py``'s kind).

The root ``[-3, 3]^n ∩ T`` is split into a union through its ORs that hold spheres, recursively
into members that are again intersections with such ORs (``tree._distribute_root``); the
half-space parts of such an OR stay together as one member. Checked against SCIP (the 6-8-D
reproducers the soak found), against the same search without the split, and against sampled
members (an upper bound on the distance no certificate may exceed).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from oracle import brute_force_point, is_member, scip_project
from oracle import fresh_set as fresh
from oracle import load_case as load

import proxreg as pr
from proxreg.engine import tree as T
from proxreg.engine.tree import compile_set

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import soak  # noqa: E402

DATA = Path(__file__).parent / "data"


def tree(rng, n, depth):
    """``benchmarks/soak.py``'s random tree of balls, boxes and half-spaces (no ellipsoids)."""
    return soak.tree(rng, n, depth, kinds=("ball", "box", "box", "halfspace"))


def random_case(rng, n):
    K = pr.Box(-3 * np.ones(n), 3 * np.ones(n)) & tree(rng, n, 3)
    return K, rng.uniform(-2, 2, n)


@pytest.mark.parametrize("name", ["unseen5_soak47_66.json", "active6_soak50_4.json"])
def test_soak_trees_in_8d_are_optimal_at_scips_distance(name):
    # 47_66: SCIP's point is the box projection onto one member's box (5 faces active), which
    # the search over the whole tree never reached (5 871 nodes, TIME_LIMIT); 50_4: the answer
    # is the nearest point of a ball in a union with a box, whose face-by-face bound stayed
    # below it (NODE_LIMIT at 20 000 nodes)
    K, x = load(name)
    y, ds, st = scip_project(K, x, time_limit=60)
    assert st == "optimal" and is_member(K, y[None], 1e-7)[0]  # 50_4: SCIP's point 1.5e-8 out
    r = pr.project(K, x)  # default options
    assert r.status is pr.Status.OPTIMAL, (r.status, r.nodes, r.distance, r.lower_bound)
    assert abs(r.distance - ds) <= 1e-6 * (1 + ds), (r.distance, ds)
    assert is_member(K, r.x[None], 1e-8)[0]
    assert r.lower_bound <= ds + 1e-6 * (1 + ds)


def test_soak_tree_empty_in_8d_agrees_with_scip():
    K, x = load("active6_soak54_7.json")  # was NODE_LIMIT at 20 000 nodes
    _, ds, st = scip_project(K, x, time_limit=60)
    assert st == "infeasible" and ds == np.inf
    r = pr.project(K, x)
    assert r.status is pr.Status.EMPTY, (r.status, r.nodes)


def test_the_split_recurses_and_keeps_half_space_parts_together():
    n = 3
    B = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    inner = pr.Box(-np.ones(n), np.ones(n)) & (pr.Ball(np.zeros(n), 0.5)
                                              | pr.Ball(np.ones(n), 0.5))
    K = B & (inner | pr.Complement(pr.Box(-2 * np.ones(n), 2 * np.ones(n)))
             | pr.Ball(np.full(n, 2.0), 0.4))
    cp = compile_set(fresh(K))
    assert cp.distributed
    pb = cp.problem()
    assert pb.is_or
    # inner splits into its two balls; the ball is a member; the complement's 6 half-spaces
    # stay one member (an OR of half-spaces)
    assert len(pb.members) == 4
    P = np.random.default_rng(0).uniform(-3.5, 3.5, (20000, n))
    v = pb.violation(P)
    ref = is_member(K, P, 0.0)
    margin = np.abs(v) > 1e-9
    assert np.array_equal((v <= 0)[margin], ref[margin])
    fresh(K)


def test_no_split_beyond_the_member_limit():
    n = 2
    big = pr.Intersection(*[pr.Union(*[pr.Ball(np.full(n, float(i + j)), 0.5) for j in range(3)])
                            for i in range(4)])  # 3^4 = 81 members > _DIST_MAX
    assert not compile_set(fresh(big)).distributed
    fresh(big)


def _solve_both(K, x, monkeypatch):
    a = pr.project(fresh(K), x, time_limit=None, max_nodes=200_000)
    with monkeypatch.context() as m:
        m.setattr(T, "_distribute_root", lambda e: e)
        b = pr.project(fresh(K), x, time_limit=None, max_nodes=200_000)
    fresh(K)
    return a, b


@pytest.mark.parametrize("seed", range(4))
def test_random_trees_split_or_not_agree_and_beat_no_sampled_member(seed, monkeypatch):
    rng = np.random.default_rng([seed, 6006])
    split = 0
    for _ in range(12):
        n = int(rng.integers(2, 5))
        K, x = random_case(rng, n)
        split += compile_set(fresh(K)).distributed
        a, b = _solve_both(K, x, monkeypatch)
        assert a.status is b.status, (a.status, b.status)
        if a.status is pr.Status.EMPTY:
            continue
        assert a.status is pr.Status.OPTIMAL
        assert abs(a.distance - b.distance) <= 1e-7 * (1 + b.distance), (a.distance, b.distance)
        assert is_member(K, a.x[None], 1e-8)[0]
        yb, db = brute_force_point(K, x, np.random.default_rng(seed), 3000)
        if yb is not None:  # a sampled member: the certified distance cannot exceed it
            assert a.distance <= db + 1e-9 * (1 + db) and a.lower_bound <= db + 1e-9
    assert split >= 3  # the kind is exercised


@pytest.mark.parametrize("seed,n", [(0, 6), (3, 7), (2, 8)])
def test_random_trees_in_6_to_8d_against_scip(seed, n):
    rng = np.random.default_rng([seed, 6008])
    done = 0
    for _ in range(8):
        K, x = random_case(rng, n)
        r = pr.project(K, x)
        y, ds, st = scip_project(K, x, time_limit=20)
        if st == "infeasible":
            assert r.status is pr.Status.EMPTY, (r.status, r.nodes)
            continue
        if st != "optimal" or not is_member(K, y[None], 1e-8)[0]:
            continue
        assert r.status is pr.Status.OPTIMAL, (r.status, r.nodes, r.distance, ds)
        assert abs(r.distance - ds) <= 1e-6 * (1 + ds), (r.distance, ds)
        assert is_member(K, r.x[None], 1e-8)[0]
        done += 1
    assert done >= 3


def test_tree_7d_with_removed_balls_is_certified():
    # members with removed balls and complements of boxes: the search found SCIP's point early
    # but its bound stalled (20 000 nodes, NODE_LIMIT); the feasibility presolve drops their
    # empty disjuncts and the bound closes (1 900 nodes)
    K, x = load("active6_tree7d_removed_balls.json")  # drawn by the test above, seed (1, 7)
    r = pr.project(K, x, max_nodes=5000)
    ds = 4.178425763182306  # SCIP's optimum
    assert r.lower_bound <= ds * (1 + 1e-6)
    assert r.status is pr.Status.OPTIMAL, (r.status, r.nodes, r.lower_bound)
    assert abs(r.distance - ds) <= 1e-6 * (1 + ds)
    assert is_member(K, r.x[None], 1e-8)[0]
