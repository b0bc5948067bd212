"""Kinds the second sweep of ``benchmarks/unseen.py`` found slow, against independent oracles.

* an intersection of unions with spheres (``(∪ balls) ∩ (∪ boxes)``): the root is distributed
  into a union of products (``tree._distribute_root``); SCIP and the undistributed search agree;
* a point enclosed by many boxes in 12-30 dimensions (the disjunctive search with its cuts and
  children evaluated in array passes): SCIP, and an exact enumeration for axis-aligned boxes.
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from oracle import is_member, scip_project
from test_engine_active_searches import certified

import proxreg as pr
from proxreg.engine import tree as T
from proxreg.engine.tree import compile_set

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import families  # noqa: E402
import unseen  # noqa: E402


def close(a, b):
    return abs(a - b) <= 2e-7 * max(a, b) + 2e-9


def fresh(K):
    K.__dict__.pop("_active_compiled", None)
    K.__dict__.pop("_frame_cache", None)
    return K


def _box_near(rng, c):
    """A box around a point near ``c`` (offset and half widths drawn once)."""
    m = c + rng.normal(size=c.size) * 0.3
    half = rng.uniform(0.3, 0.8, c.size)
    return pr.Box(m - half, m + half)


def union_cap_union(rng, n):
    cs = [rng.uniform(-1.5, 1.5, n) for _ in range(int(rng.integers(2, 5)))]
    U1 = pr.Union(*[pr.Ball(c, rng.uniform(0.5, 1.0)) for c in cs])
    U2 = pr.Union(*[_box_near(rng, c) for c in cs])
    return U1 & U2 & pr.Box(-3 * np.ones(n), 3 * np.ones(n)), rng.uniform(-2, 2, n)


@pytest.mark.parametrize("seed,n", [(0, 2), (1, 3), (5, 4), (3, 4), (4, 6), (6, 8)])
def test_union_cap_union_against_scip_and_the_undistributed_search(seed, n, monkeypatch):
    K, x = union_cap_union(np.random.default_rng(seed), n)
    r = pr.project(fresh(K), x)
    assert compile_set(K).distributed
    assert r.piece == -1 or K.pieces  # no member index of the distributed form leaks out
    with monkeypatch.context() as m:
        m.setattr(T, "_DIST_MAX", 0)
        p = pr.project(fresh(K), x)
        assert not compile_set(K).distributed
    fresh(K)
    if p.status is pr.Status.EMPTY:
        assert r.status is pr.Status.EMPTY
        return
    certified(K, x, r)
    certified(K, x, p)
    assert close(r.distance, p.distance)
    _, d, st = scip_project(K, x, time_limit=20, gap=1e-8)
    assert st in ("optimal", "gaplimit")
    assert close(r.distance, d) or r.distance < d


def test_distribution_keeps_the_set():
    """The distributed formula holds exactly where the set's own formula holds."""
    rng = np.random.default_rng(11)
    n = 3
    K, _ = union_cap_union(rng, n)
    K = (K | pr.Ball(np.full(n, 2.0), 0.5)) & pr.Complement(pr.Ball(np.zeros(n), 0.3))
    nested = pr.Box(-2 * np.ones(n), 2 * np.ones(n)) - (pr.Box(-np.ones(n), np.ones(n))
                                                          - pr.Ball(np.zeros(n), 0.6))
    for S in (union_cap_union(rng, n)[0], nested, K):
        P = rng.uniform(-3, 3, (4000, n))
        cp = compile_set(fresh(S))
        got = cp.problem().violation(P) <= 0.0
        ref = is_member(S, P, 0.0)
        margin = np.abs(cp.problem().violation(P)) > 1e-9
        assert np.array_equal(got[margin], ref[margin])
        fresh(S)


def test_no_distribution_without_spheres_or_beyond_the_limit():
    n = 2
    hs = pr.Box(-np.ones(n), np.ones(n)) & (pr.Halfspace([1.0, 0.0], -0.2)
                                           | pr.Halfspace([0.0, 1.0], -0.2))
    assert not compile_set(fresh(hs)).distributed  # half-space disjunctions: branched lazily
    big = pr.Intersection(*[pr.Union(*[pr.Ball(np.full(n, float(i + j)), 0.5) for j in range(3)])
                            for i in range(4)])  # 3^4 = 81 members > _DIST_MAX
    assert not compile_set(fresh(big)).distributed
    fresh(hs), fresh(big)


def exit_boxes_exact(boxes, x):
    """The exact distance from ``x`` (inside every box) to the outside of their union.

    A point outside box ``j`` has some coordinate ``i`` at or beyond one of its faces; for every
    assignment of boxes to (coordinate, side) the nearest such point moves each coordinate to the
    farthest face assigned to it (a conflict on both sides of one coordinate is infeasible);
    enumerated over all assignments (``(2n)^m``: small instances only).
    """
    n = x.size
    best = np.inf
    faces = [(i, s) for i in range(n) for s in (-1, 1)]
    for combo in itertools.product(faces, repeat=len(boxes)):
        lo, hi = x.copy(), x.copy()
        for b, (i, s) in zip(boxes, combo, strict=True):
            if s > 0:
                hi[i] = max(hi[i], b.hi[i])
            else:
                lo[i] = min(lo[i], b.lo[i])
        if np.any((lo < x) & (hi > x)):
            continue
        d = float(np.linalg.norm(np.where(hi > x, hi - x, x - lo)))
        best = min(best, d)
    return best


@pytest.mark.parametrize("seed,n,m", [(0, 3, 4), (1, 4, 4), (2, 5, 3), (3, 3, 5)])
def test_box_enclosures_against_exact_enumeration(seed, n, m):
    rng = np.random.default_rng(seed)
    K, obs = families.remove_boxes(pr.Box(-3 * np.ones(n), 3 * np.ones(n)), rng, m, 0.1,
                                   (0.3, 0.8))
    x = rng.normal(size=n) * 0.02
    assert all(b.contains(x) for b in obs)
    r = pr.project(K, x)
    certified(K, x, r)
    assert close(r.distance, exit_boxes_exact(obs, x))


@pytest.mark.parametrize("seed,n", [(20, 12), (22, 10)])
def test_box_enclosures_in_many_dimensions_against_scip(seed, n):
    rng = np.random.default_rng(seed)
    K, obs = families.remove_boxes(pr.Box(-np.ones(n), np.ones(n)), rng, 5, 0.1, (0.2, 0.6))
    x = rng.normal(size=n) * 0.01
    r = pr.project(K, x)
    certified(K, x, r)
    _, d, st = scip_project(K, x, time_limit=120, gap=1e-8)  # SCIP's wall limit: a busy machine
    assert st in ("optimal", "gaplimit")
    assert close(r.distance, d) or r.distance < d


def test_new_unseen_kinds_build_and_are_reproducible():
    a = unseen.make_cases(4, True, set(unseen._NEW_KINDS))
    b = unseen.make_cases(4, True, set(unseen._NEW_KINDS))
    assert {c["kind"].split(" ×")[0].split(" +")[0] for c in a} == set(unseen._NEW_KINDS)
    assert len(unseen._NEW_KINDS) >= 8
    for p, q in zip(a, b, strict=True):
        assert np.array_equal(p["x"], q["x"]) and p["K"].dim == q["K"].dim


def test_cached_search_data_does_not_depend_on_the_point():
    """The disjunctive rows' data kept on the compiled set: a second point on the same set gets
    the answer a fresh set gives it (and the first point's answer is SCIP's)."""
    rng = np.random.default_rng(8)
    n = 4
    K, obs = families.remove_boxes(pr.Box(-2 * np.ones(n), 2 * np.ones(n)), rng, 12, 1.0,
                                   (0.3, 0.7))
    pts = [0.5 * (o.lo + o.hi) + rng.normal(size=n) * 0.05 for o in obs[:4]]
    shared = [pr.project(K, x) for x in pts]
    for x, r in zip(pts, shared, strict=True):
        K2, _ = families.remove_boxes(pr.Box(-2 * np.ones(n), 2 * np.ones(n)),
                                      np.random.default_rng(8), 12, 1.0, (0.3, 0.7))
        f = pr.project(K2, x)
        certified(K, x, r)
        assert close(r.distance, f.distance)
    _, d, st = scip_project(K, pts[0], time_limit=20, gap=1e-8)
    assert st in ("optimal", "gaplimit")
    assert close(shared[0].distance, d) or shared[0].distance < d
