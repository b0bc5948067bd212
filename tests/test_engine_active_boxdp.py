"""The exact dynamic programme for a box minus axis-aligned boxes (``active_set._boxdp_solve``).

Oracles: a brute-force enumeration over the product grid of every face value, ``x``'s
coordinates and the outer box's faces, filtered by the oracle's own membership code (2-4-D);
the active-set search without the programme (``_BOXDP_MAX = 0``); SCIP (10-15-D).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from oracle import grid_brute_force, is_member, scip_project
from test_engine_active_searches import certified

import proxreg as pr
from proxreg.engine import active_set as AS

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import families  # noqa: E402


def close(a, b):
    return abs(a - b) <= 2e-7 * max(a, b) + 2e-9


def check(K, x, r):
    """Certified by the active-set engine, or ``x`` itself a member (answered before it)."""
    if r.distance == 0.0:
        assert r.status is pr.Status.OPTIMAL and is_member(K, x[None], 1e-9)[0]
        return
    certified(K, x, r)


def fresh(K):
    for k in ("_active_compiled", "_frame_cache", "_active_metric"):
        K.__dict__.pop(k, None)
    return K


def without_dp(K, x, monkeypatch, **kw):
    monkeypatch.setattr(AS, "_BOXDP_MAX", 0)
    r = pr.project(fresh(K), x, **kw)
    monkeypatch.undo()
    fresh(K)
    return r


def random_instance(rng, n, k, unbounded=False):
    lo, hi = -np.ones(n), np.ones(n)
    if unbounded:
        lo[0], hi[-1] = -np.inf, np.inf
    B0 = pr.Box(lo, hi)
    holes = []
    for _ in range(k):
        c = rng.uniform(-0.6, 0.6, n)
        h = rng.uniform(0.2, 0.7, n)
        a, b = c - h, c + h
        if rng.random() < 0.3:  # a hole reaching out of B0: B0's faces bind
            b[int(rng.integers(n))] = 1.5
        holes.append(pr.Box(a, b))
    K = B0
    for h in holes:
        K = K - h
    return K, B0, holes


def points(rng, B0, holes, n):
    """Inside one / several / all holes, outside B0, on a hole's face, at a hole's centre."""
    pts = [rng.uniform(-1.3, 1.3, n) for _ in range(3)]
    h = holes[0]
    c = np.clip((h.lo + h.hi) / 2, -1, 1)
    pts.append(c)                                  # a tie between opposite faces (if centred)
    f = c.copy()
    f[0] = h.lo[0]
    pts.append(f)                                  # on a face of a hole
    inall = np.max([hh.lo for hh in holes], axis=0), np.min([hh.hi for hh in holes], axis=0)
    if np.all(inall[0] < inall[1]):
        pts.append((inall[0] + inall[1]) / 2)      # inside every hole
    return pts


@pytest.mark.parametrize("seed,n,k", [(0, 2, 3), (1, 2, 5), (2, 3, 3), (3, 3, 6), (4, 4, 4),
                                      (5, 3, 8), (6, 2, 7)])
@pytest.mark.parametrize("unbounded", [False, True])
def test_boxdp_against_grid_brute_force_and_the_search(seed, n, k, unbounded, monkeypatch):
    rng = np.random.default_rng(seed)
    K, B0, holes = random_instance(rng, n, k, unbounded)
    for x in points(rng, B0, holes, n):
        r = pr.project(fresh(K), x)
        ref = grid_brute_force(K, B0, holes, x)
        check(K, x, r)
        assert close(r.distance, ref), (x, r.distance, ref)
        assert is_member(K, r.x[None], 0.0)[0]  # exactly in the set: on the faces themselves
        assert close(without_dp(K, x, monkeypatch).distance, ref)


def test_centred_cube_hole_ties_and_faces():
    n = 3
    K = pr.Box(-np.ones(n), np.ones(n)) - pr.Box(-0.5 * np.ones(n), 0.5 * np.ones(n))
    r = pr.project(fresh(K), np.zeros(n))  # a 2n-fold tie
    certified(K, np.zeros(n), r)
    assert close(r.distance, 0.5) and np.sum(np.abs(np.abs(r.x) - 0.5) == 0.0) == 1
    y = np.array([0.5, 0.1, -0.2])  # on a face of the (open) hole: a member, distance 0
    assert pr.project(fresh(K), y).distance == 0.0
    # the hole as wide as B0 along axis 0: leaving by axis 0 is impossible inside B0
    K2 = pr.Box(-np.ones(n), np.ones(n)) - pr.Box(np.array([-2.0, -0.3, -0.3]),
                                                  np.array([2.0, 0.3, 0.4]))
    x = np.array([0.9, 0.0, 0.05])
    r = pr.project(fresh(K2), x)
    certified(K2, x, r)
    assert close(r.distance, 0.3) and r.x[0] == 0.9


def test_empty_when_the_holes_cover_b0():
    n = 3
    K = pr.Box(-np.ones(n), np.ones(n)) - pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    r = pr.project(fresh(K), np.zeros(n))
    assert r.status is pr.Status.EMPTY


def test_union_of_two_box_minus_boxes_members(monkeypatch):
    """Also the disjunctive search on a union member (without the programme): its children's
    bounds once started from the member's formula bound instead of the relaxation's minimum and
    certified 0.48698 for x = 0 here (the truth, by the grid and SCIP: 0.43509)."""
    rng = np.random.default_rng(11)
    K1, B1, h1 = random_instance(rng, 3, 4)
    B2, h2 = pr.Box(np.full(3, 1.2), np.full(3, 2.0)), pr.Box(np.full(3, 1.1), np.full(3, 1.6))
    K2 = B2 - h2
    K = K1 | K2
    for x in (np.full(3, 1.3), np.zeros(3), rng.uniform(-1, 2, 3)):
        ref = min(grid_brute_force(K1, B1, h1, x), grid_brute_force(K2, B2, [h2], x))
        r = pr.project(fresh(K), x)
        check(K, x, r)
        assert close(r.distance, ref)
        r0 = without_dp(K, x, monkeypatch)
        check(K, x, r0)
        assert close(r0.distance, ref)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_diagonal_metric_against_grid_brute_force(seed, monkeypatch):
    rng = np.random.default_rng(40 + seed)
    n = 3
    K, B0, holes = random_instance(rng, n, 4)
    W = np.diag(rng.uniform(0.3, 3.0, n))
    for x in points(rng, B0, holes, n)[:4]:
        r = pr.project(fresh(K), x, metric=W)
        assert r.status is pr.Status.OPTIMAL
        assert is_member(K, r.x[None], 1e-9)[0]
        assert close(r.distance, grid_brute_force(K, B0, holes, x, metric=W))
        assert close(without_dp(K, x, monkeypatch, metric=W).distance, r.distance)


def test_more_holes_than_the_programme_takes_fall_back_to_the_search(monkeypatch):
    rng = np.random.default_rng(7)
    n = 3
    K = pr.Box(-np.ones(n), np.ones(n))
    holes = []
    for _ in range(6):
        c = rng.normal(size=n) * 0.05
        h = rng.uniform(0.2, 0.6, n)
        holes.append(pr.Box(c - h, c + h))
        K = K - holes[-1]
    x = np.zeros(n)
    monkeypatch.setattr(AS, "_BOXDP_MAX", 3)  # x is in 6 holes: the search answers
    r = pr.project(fresh(K), x)
    monkeypatch.undo()
    certified(K, x, r)
    assert close(r.distance, grid_brute_force(K, pr.Box(-np.ones(n), np.ones(n)), holes, x))


@pytest.mark.parametrize("seed,n,k", [(20, 12, 6), (21, 15, 5)])
def test_box_enclosures_against_scip(seed, n, k):
    rng = np.random.default_rng(seed)
    K, obs = families.remove_boxes(pr.Box(-np.ones(n), np.ones(n)), rng, k, 0.1, (0.2, 0.6))
    x = rng.normal(size=n) * 0.01
    r = pr.project(fresh(K), x)
    certified(K, x, r)
    assert r.nodes <= k + 1  # the programme's rounds, not a search
    _, d, st = scip_project(K, x, time_limit=30, gap=1e-8)
    assert st in ("optimal", "gaplimit")
    assert close(r.distance, d) or (st == "gaplimit" and r.distance <= d)


def test_whole_space_box_minus_boxes():
    """A box unbounded in every coordinate compiles to ``true`` (it raised IndexError)."""
    n = 2
    inf = np.full(n, np.inf)
    hole = pr.Box(np.array([-0.5, -0.2]), np.array([0.5, 0.3]))
    K = pr.Box(-inf, inf) - hole
    x = np.array([0.1, 0.0])
    r = pr.project(fresh(K), x)
    check(K, x, r)
    assert close(r.distance, 0.2) and is_member(K, r.x[None], 0.0)[0]
    r = pr.project(fresh(pr.Box(-inf, inf) - pr.Box(-inf, inf)), x)
    assert r.status is pr.Status.EMPTY
