"""Branch and bound for a box minus axis-aligned boxes and balls (``active_set._run_mixed``).

Oracles: the active-set search without it (``_MIXED_ON = False``, a different algorithm over
the same sets); SCIP as a global solver; in 2-D, a dense enumeration of boundary points (every
circle at fine angles, every box face at fine steps, every circle-circle, circle-line and
line-line crossing) filtered by the oracle's own membership code, so a certified distance above
the true one fails the test.
"""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest
from oracle import grid_brute_force, is_member, scip_project
from test_engine_active_searches import certified

import proxreg as pr
from proxreg.engine import active_set as AS
from proxreg.engine.tree import compile_set

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import families  # noqa: E402


def close(a, b):
    return abs(a - b) <= 2e-7 * max(a, b) + 2e-9


def fresh(K):
    for k in ("_active_compiled", "_frame_cache", "_active_metric"):
        K.__dict__.pop(k, None)
    return K


def check(K, x, r):
    if r.distance == 0.0:
        assert r.status is pr.Status.OPTIMAL and is_member(K, x[None], 1e-9)[0]
        return
    certified(K, x, r)


def without_mixed(K, x, monkeypatch, **kw):
    monkeypatch.setattr(AS, "_MIXED_ON", False)
    r = pr.project(fresh(K), x, **kw)
    monkeypatch.undo()
    fresh(K)
    return r


def is_mixed(K):
    return AS._mixed_form(compile_set(fresh(K)).problem()) is not None


def mixed_instance(rng, n, m, spread=0.4, outer="box"):
    """``outer`` minus ``m`` alternating boxes and balls around the origin; the holes."""
    K = (pr.Box(-3 * np.ones(n), 3 * np.ones(n)) if outer == "box"
         else pr.Ball(np.zeros(n), 2.0))
    holes = []
    for j in range(m):
        c = rng.normal(size=n) * spread
        h = (pr.Ball(c, rng.uniform(0.5, 1.0)) if j % 2 else
             pr.Box(c - rng.uniform(0.3, 0.8, n), c + rng.uniform(0.3, 0.8, n)))
        holes.append(h)
        K = K - h
    return K, holes


POINTS = ("enclosed", "origin", "far", "outside")


def point(rng, n, where):
    if where == "enclosed":
        return rng.normal(size=n) * 0.05
    if where == "origin":
        return np.zeros(n)
    if where == "far":
        return rng.normal(size=n) * 1.5
    return np.full(n, 3.5) + rng.normal(size=n) * 0.1  # outside the outer box


@pytest.mark.parametrize("seed,n,m", [(1, 2, 6), (2, 3, 10), (3, 3, 12), (4, 4, 12),
                                      (5, 4, 14), (6, 5, 14), (7, 5, 16), (8, 6, 16)])
@pytest.mark.parametrize("where", POINTS)
def test_mixed_against_the_search_without_it(seed, n, m, where, monkeypatch):
    rng = np.random.default_rng([seed, n, m])
    K, _ = mixed_instance(rng, n, m)
    x = point(rng, n, where)
    assert is_mixed(K)
    r = pr.project(fresh(K), x)
    check(K, x, r)
    ref = without_mixed(K, x, monkeypatch)
    check(K, x, ref)
    assert close(r.distance, ref.distance), (r.distance, ref.distance)


@pytest.mark.parametrize("seed,n", [(11, 2), (12, 3), (13, 4)])
def test_ball_minus_boxes_and_balls_against_the_search(seed, n, monkeypatch):
    """An outer ball instead of a box (``Q0`` from its box hull)."""
    rng = np.random.default_rng(seed)
    K, _ = mixed_instance(rng, n, 2 * n + 4, outer="ball")
    assert is_mixed(K)
    for where in ("enclosed", "far", "outside"):
        x = point(rng, n, where) if where != "outside" else np.full(n, 2.5)
        r = pr.project(fresh(K), x)
        check(K, x, r)
        ref = without_mixed(K, x, monkeypatch)
        assert close(r.distance, ref.distance), (where, r.distance, ref.distance)


def boundary_points_2d(B0, holes, k=1440):
    """Dense boundary points of a 2-D box minus boxes and balls, crossings included."""
    pts = []
    lines = []  # (axis, value, lo, hi of the other coordinate)
    for b in [B0] + [h for h in holes if isinstance(h, pr.Box)]:
        for ax in range(2):
            o = 1 - ax
            for v in (b.lo[ax], b.hi[ax]):
                lines.append((ax, float(v)))
                s = np.linspace(b.lo[o], b.hi[o], k)
                P = np.empty((k, 2))
                P[:, ax], P[:, o] = v, s
                pts.append(P)
    circles = [(h.center, float(h.radius)) for h in holes if isinstance(h, pr.Ball)]
    th = np.linspace(0, 2 * np.pi, 4 * k, endpoint=False)
    for c, r in circles:
        pts.append(c + r * np.c_[np.cos(th), np.sin(th)])
    # crossings: line-line (corners), circle-line, circle-circle
    xs = sorted({v for ax, v in lines if ax == 0})
    ys = sorted({v for ax, v in lines if ax == 1})
    pts.append(np.array(list(itertools.product(xs, ys))))
    for c, r in circles:
        for ax, v in lines:
            d = v - c[ax]
            if abs(d) <= r:
                w = np.sqrt(r * r - d * d)
                for s in (-w, w):
                    p = np.empty(2)
                    p[ax], p[1 - ax] = v, c[1 - ax] + s
                    pts.append(p[None])
    for (c1, r1), (c2, r2) in itertools.combinations(circles, 2):
        dv = c2 - c1
        dd = float(np.linalg.norm(dv))
        if 0 < dd <= r1 + r2 and dd >= abs(r1 - r2):
            a = (r1 * r1 - r2 * r2 + dd * dd) / (2 * dd)
            hgt = np.sqrt(max(r1 * r1 - a * a, 0.0))
            m = c1 + a * dv / dd
            perp = np.array([-dv[1], dv[0]]) / dd
            pts.append(np.array([m + hgt * perp, m - hgt * perp]))
    return np.vstack(pts)


@pytest.mark.parametrize("seed", range(6))
def test_2d_against_dense_boundary_enumeration(seed):
    rng = np.random.default_rng([seed, 77])
    K, holes = mixed_instance(rng, 2, 8)
    B0 = pr.Box(-3 * np.ones(2), 3 * np.ones(2))
    x = rng.normal(size=2) * 0.05
    r = pr.project(fresh(K), x)
    check(K, x, r)
    P = boundary_points_2d(B0, holes)
    # members up to a tolerance far below the sampling step's effect on the distance
    P = P[is_member(K, P, 1e-12)]
    d = float(np.min(np.linalg.norm(P - x, axis=1)))
    # the optimum is a boundary point: the enumeration comes within its step of it, and never
    # below the certified distance (else the bound would be wrong)
    assert r.distance <= d + 1e-9
    assert d <= r.distance + 2 * np.pi * 1.0 / (4 * 1440) + 1e-9


@pytest.mark.parametrize("seed,n", [(21, 3), (22, 4), (23, 5)])
def test_mixed_against_scip(seed, n):
    rng = np.random.default_rng(seed)
    K, x = families.mixed_holes(rng, n, 2 * n + 6)
    r = pr.project(fresh(K), x)
    check(K, x, r)
    _, d, st = scip_project(K, x, time_limit=60, gap=1e-8)
    assert st in ("optimal", "gaplimit")
    assert close(r.distance, d) or (st == "gaplimit" and r.distance <= d)


def test_variants_scale_and_shift():
    rng = np.random.default_rng(31)
    K, x = families.mixed_holes(rng, 4, 12)
    base = pr.project(fresh(K), x)
    check(K, x, base)
    for s, t in ((1e-3, 0.0), (1e3, 0.0), (1.0, 1e3)):
        Kv = families.transform(K, s, t)
        r = pr.project(Kv, x * s + t)
        assert r.status is pr.Status.OPTIMAL
        assert is_member(Kv, r.x[None], 1e-7 * s)[0]
        assert abs(r.distance - s * base.distance) <= 1e-7 * s * base.distance


def test_empty_and_covered(monkeypatch):
    n = 3
    B0 = pr.Box(-np.ones(n), np.ones(n))
    # a box hole covering the left half and a ball covering the rest: empty
    K = B0 - pr.Box(np.array([-2.0, -2, -2]), np.array([0.2, 2, 2])) - pr.Ball(
        np.array([0.6, 0, 0]), 2.0)
    assert is_mixed(K)
    r = pr.project(fresh(K), np.zeros(n))
    assert r.status is pr.Status.EMPTY
    assert without_mixed(K, np.zeros(n), monkeypatch).status is pr.Status.EMPTY
    # the same with the ball a little smaller: one corner region is left
    K = B0 - pr.Box(np.array([-2.0, -2, -2]), np.array([0.2, 2, 2])) - pr.Ball(
        np.array([0.2, 0, 0]), 1.3)
    x = np.zeros(n)
    r = pr.project(fresh(K), x)
    check(K, x, r)
    assert close(r.distance, without_mixed(K, x, monkeypatch).distance)


def test_point_on_faces_and_spheres_and_member():
    n = 3
    B0 = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    hole = pr.Box(-0.5 * np.ones(n), 0.5 * np.ones(n))
    ball = pr.Ball(np.array([1.0, 0, 0]), 0.5)
    K = B0 - hole - ball
    for x in (np.array([0.5, 0.1, 0.0]), np.array([1.0, 0.5, 0.0]), np.array([-1.5, 1.0, 1.0])):
        r = pr.project(fresh(K), x)
        assert r.status is pr.Status.OPTIMAL and r.distance == 0.0
        assert is_member(K, r.x[None], 0.0)[0]


def test_union_of_two_mixed_members(monkeypatch):
    rng = np.random.default_rng(41)
    K1, _ = mixed_instance(rng, 3, 10)
    K2, _ = mixed_instance(rng, 3, 8, spread=0.3)
    K = pr.Union(K1, families.transform(K2, 1.0, 0.3))
    x = rng.normal(size=3) * 0.05 + 0.1
    r = pr.project(fresh(K), x)
    check(K, x, r)
    assert close(r.distance, without_mixed(K, x, monkeypatch).distance)


def test_limits_stop_honestly():
    rng = np.random.default_rng(51)
    K, x = families.mixed_holes(rng, 5, 16)
    full = pr.project(fresh(K), x)
    check(K, x, full)
    for kw in ({"max_nodes": 3}, {"time_limit": 1e-4}):
        r = pr.project(fresh(K), x, **kw)
        if r.status is pr.Status.OPTIMAL:
            assert close(r.distance, full.distance)
        else:
            assert r.status in (pr.Status.NODE_LIMIT, pr.Status.TIME_LIMIT), r
            assert r.lower_bound <= full.distance + 1e-12
            if np.all(np.isfinite(r.x)):
                assert is_member(K, r.x[None], 1e-7)[0]
                assert r.distance >= full.distance - 1e-12


def test_form_is_not_taken_for_other_kinds():
    n = 3
    B0 = pr.Box(-np.ones(n), np.ones(n))
    ball = pr.Ball(np.zeros(n), 0.5)
    box = pr.Box(-0.3 * np.ones(n), 0.4 * np.ones(n))
    assert is_mixed(B0 - box - ball)
    assert not is_mixed(B0 - box)            # boxes only: the box programme
    assert not is_mixed(B0 - ball)           # balls only: the active-set search
    assert is_mixed(B0 - (box | ball))       # the same set (a union of holes)
    assert not is_mixed(B0 - (box & ball))   # a hole's complement mixing faces and a sphere
    rot = pr.Halfspace(np.array([1.0, 1.0, 0.0]), 0.2)
    assert not is_mixed((B0 & rot) - box - ball)  # a hyperplane not axis-aligned
    inf = np.full(n, np.inf)
    assert not is_mixed(pr.Box(-inf, inf) - box - ball)  # no bounded box hull


# -- a box minus more boxes than one programme takes: the same branching, boxes only ---------

def many_boxes(rng, n, m, unbounded=False):
    lo, hi = -np.ones(n), np.ones(n)
    if unbounded:
        lo[0], hi[-1] = -np.inf, np.inf
    B0 = pr.Box(lo, hi)
    K, holes = families.remove_boxes(B0, rng, m, 0.15, (0.2, 0.6))
    return K, B0, holes


@pytest.mark.parametrize("seed,n,m", [(0, 2, 18), (1, 2, 30), (2, 3, 16), (3, 3, 22)])
@pytest.mark.parametrize("unbounded", [False, True])
def test_more_boxes_than_one_programme_against_grid(seed, n, m, unbounded):
    rng = np.random.default_rng([seed, 3])
    K, B0, holes = many_boxes(rng, n, m, unbounded)
    for x in (rng.normal(size=n) * 0.01, np.zeros(n), rng.uniform(-0.3, 0.3, n)):
        inside = sum(bool(np.all(x > h.lo) and np.all(x < h.hi)) for h in holes)
        r = pr.project(fresh(K), x)
        check(K, x, r)
        assert is_member(K, r.x[None], 0.0)[0]  # on the faces exactly
        assert close(r.distance, grid_brute_force(K, B0, holes, x)), inside


@pytest.mark.parametrize("seed,n,m", [(4, 5, 20), (5, 6, 24), (6, 8, 18)])
def test_more_boxes_than_one_programme_against_the_search(seed, n, m, monkeypatch):
    rng = np.random.default_rng([seed, 4])
    K, _, holes = many_boxes(rng, n, m)
    x = rng.normal(size=n) * 0.01
    assert sum(bool(np.all(x > h.lo) and np.all(x < h.hi)) for h in holes) > AS._BOXDP_MAX
    r = pr.project(fresh(K), x)
    check(K, x, r)
    ref = without_mixed(K, x, monkeypatch)
    check(K, x, ref)
    assert close(r.distance, ref.distance)


def test_more_boxes_than_one_programme_against_scip():
    rng = np.random.default_rng(61)
    K, _, holes = many_boxes(rng, 4, 20)
    x = rng.normal(size=4) * 0.01
    r = pr.project(fresh(K), x)
    check(K, x, r)
    _, d, st = scip_project(K, x, time_limit=60, gap=1e-8)
    assert st in ("optimal", "gaplimit")
    assert close(r.distance, d) or (st == "gaplimit" and r.distance <= d)


def test_without_a_template_the_searches_take_the_member(monkeypatch):
    rng = np.random.default_rng(71)
    K, x = families.mixed_holes(rng, 3, 10)
    ref = pr.project(fresh(K), x)
    check(K, x, ref)
    monkeypatch.setattr(AS, "_mixed_template", lambda *a: None)
    r = pr.project(fresh(K), x)
    check(K, x, r)
    assert close(r.distance, ref.distance)


# -- the plane: candidate points enumerated ----------------------------------------------------

def without_plane(K, x, monkeypatch, **kw):
    monkeypatch.setattr(AS, "_PLANE_ON", False)
    r = pr.project(fresh(K), x, **kw)
    monkeypatch.undo()
    fresh(K)
    return r


@pytest.mark.parametrize("seed", range(8))
def test_plane_against_the_searches(seed, monkeypatch):
    rng = np.random.default_rng([seed, 2])
    m, spread = int(rng.integers(6, 15)), float(rng.choice([0.2, 0.5]))
    K, _ = mixed_instance(rng, 2, m, spread=spread)
    for where in POINTS:
        x = point(rng, 2, where)
        r = pr.project(fresh(K), x)
        check(K, x, r)
        ref = without_plane(K, x, monkeypatch)
        check(K, x, ref)
        assert close(r.distance, ref.distance), (where, r.distance, ref.distance)


def test_plane_tangent_hole_faces_and_centres(monkeypatch):
    B0 = pr.Box(-3 * np.ones(2), 3 * np.ones(2))
    # a box hole whose face is tangent to a ball hole: the touching point is in the set
    K = B0 - pr.Ball(np.zeros(2), 1.0) - pr.Box(np.array([-2.0, 1.0]), np.array([2.0, 2.0]))
    x = np.array([0.0, 0.5])
    r = pr.project(fresh(K), x)
    check(K, x, r)
    assert abs(r.distance - 0.5) <= 1e-12 and np.allclose(r.x, [0.0, 1.0], atol=1e-12)
    # the point at a ball's centre (every point of its circle as near), inside a box too
    K = B0 - pr.Ball(np.zeros(2), 1.0) - pr.Box(np.array([-0.5, -0.5]), np.array([0.5, 1.5]))
    x = np.zeros(2)
    r = pr.project(fresh(K), x)
    check(K, x, r)
    assert close(r.distance, 1.0)
    assert close(r.distance, without_plane(K, x, monkeypatch).distance)
    # two tangent ball holes and a box: the answer at their tangency is a member
    K = (B0 - pr.Ball(np.array([-1.0, 0.0]), 1.0) - pr.Ball(np.array([1.0, 0.0]), 1.0)
         - pr.Box(np.array([-0.2, -3.0]), np.array([0.2, -0.1])))
    x = np.array([0.0, -0.05])
    r = pr.project(fresh(K), x)
    check(K, x, r)
    assert close(r.distance, without_plane(K, x, monkeypatch).distance)


def random_tree_2d(rng, depth):
    u = rng.random()
    if depth == 0 or u < 0.3:
        v = rng.random()
        if v < 0.35:
            return pr.Ball(rng.integers(-6, 7, 2) * 0.25, 0.25 * int(rng.integers(1, 6)))
        if v < 0.7:
            a = rng.integers(-6, 5, 2) * 0.25
            return pr.Box(a, a + rng.integers(1, 6, 2) * 0.25)
        if v < 0.85:
            return pr.Halfspace(rng.normal(size=2), float(rng.normal()))
        A = rng.normal(size=(int(rng.integers(3, 6)), 2))
        return pr.Polytope(A, rng.uniform(0.3, 1.2, A.shape[0]))
    kids = [random_tree_2d(rng, depth - 1) for _ in range(int(rng.integers(2, 4)))]
    if u < 0.5:
        return pr.Union(*kids)
    if u < 0.75:
        return pr.Intersection(*kids)
    return kids[0] - kids[1] if u < 0.92 else ~kids[0]


@pytest.mark.parametrize("seed", range(4))
def test_plane_random_trees_against_the_searches(seed, monkeypatch):
    """Any 2-D formula the searches do not finish in a few nodes goes to the enumeration."""
    for k in range(12):
        rng = np.random.default_rng([seed, k, 9])
        K = pr.Box(-3 * np.ones(2), 3 * np.ones(2)) & random_tree_2d(rng, 3)
        x = rng.integers(-16, 17, 2) / 8.0
        r = pr.project(fresh(K), x)
        ref = without_plane(K, x, monkeypatch)
        assert r.status is ref.status, (k, r, ref)
        if r.status is pr.Status.OPTIMAL:
            check(K, x, r)
            assert close(r.distance, ref.distance), (k, r.distance, ref.distance)


def test_plane_far_point_on_a_ball_minus_polytopes(monkeypatch):
    rng = np.random.default_rng(81)
    K = pr.Ball(np.zeros(2), 3.0)
    for _ in range(6):
        A = rng.normal(size=(int(rng.integers(2, 5)), 2))
        c = rng.uniform(-2.5, 2.5, 2)
        K = K - pr.Polytope(A, A @ c + rng.uniform(0.3, 0.8, A.shape[0]))
    for x in (np.array([2.5, -51.9]), np.array([-40.0, 30.0]), np.array([0.1, 0.2])):
        r = pr.project(fresh(K), x)
        check(K, x, r)
        ref = without_plane(K, x, monkeypatch)
        assert close(r.distance, ref.distance)
    _, d, st = scip_project(K, np.array([2.5, -51.9]), time_limit=30, gap=1e-9)
    r = pr.project(fresh(K), np.array([2.5, -51.9]))
    assert st in ("optimal", "gaplimit") and close(r.distance, d)
