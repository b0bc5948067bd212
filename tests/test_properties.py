"""Property tests (hypothesis) of :func:`proxreg.project` on random sets of every family.

Hypothesis draws the family, the dimension and a seed; the set and the point are then built with
an explicit ``numpy.random.Generator`` from that seed, so every failure is reproducible from the
printed example.
"""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from oracle import (
    box_minus_balls,
    brute_force_distance,
    is_member,
    outside_ellipsoid_and_box,
    polytope_minus_ellipsoids,
    random_spd,
    seed_experiment_set,
    union_of_balls,
    union_of_boxes,
)

import proxreg as pr


def union_of_halfspaces(rng, n, m):
    return pr.Union(*[pr.Halfspace(rng.standard_normal(n), rng.uniform(-2.0, 0.0))
                      for _ in range(m)])


def mixed_union(rng, n, m):
    """Boxes, balls, a box minus a ball: members of different kinds."""
    kinds = [lambda: union_of_boxes(rng, n, 1).sets[0], lambda: union_of_balls(rng, n, 1).sets[0],
             lambda: box_minus_balls(rng, n, 1)]
    return pr.Union(*[kinds[int(rng.integers(3))]() for _ in range(m)])


# family -> (builder(rng, n, m), max dimension, min dimension)
FAMILIES = {
    "union_of_boxes": (union_of_boxes, 20, 1),
    "union_of_balls": (union_of_balls, 20, 1),
    "union_of_halfspaces": (union_of_halfspaces, 20, 1),
    "seed_experiment_set": (lambda rng, n, m: seed_experiment_set(n, rng.uniform(0.5, 2.0)), 20, 2),
    "box_minus_balls": (lambda rng, n, m: box_minus_balls(rng, n, min(m, 2)), 8, 1),
    "polytope_minus_ellipsoids": (lambda rng, n, m: polytope_minus_ellipsoids(rng, n, 1), 5, 2),
    "outside_ellipsoid_and_box": (lambda rng, n, m: outside_ellipsoid_and_box(rng, n), 8, 1),
    "mixed_union": (lambda rng, n, m: mixed_union(rng, n, m), 6, 1),
}
UNIONS = ["union_of_boxes", "union_of_balls", "union_of_halfspaces", "mixed_union"]


@st.composite
def instances(draw, families=tuple(FAMILIES)):
    fam = draw(st.sampled_from(sorted(families)))
    build, nmax, nmin = FAMILIES[fam]
    n = draw(st.integers(nmin, nmax))
    m = draw(st.integers(1, 5))
    seed = draw(st.integers(0, 2**32 - 1))
    scale = draw(st.sampled_from([0.3, 1.0, 2.5]))
    rng = np.random.default_rng(seed)
    K = build(rng, n, m)
    x = rng.uniform(-scale, scale, n)
    return fam, K, x, seed


def _check_certificate(r):
    assert r.status is pr.Status.OPTIMAL, r
    assert r.lower_bound <= r.distance + 1e-12
    assert r.distance <= r.lower_bound + r.gap + 1e-12
    assert r.gap <= max(1e-9, 1e-7 * r.distance) + 1e-12


@given(instances())
def test_projection_is_a_certified_member(inst):
    fam, K, x, seed = inst
    r = pr.project(K, x)
    _check_certificate(r)
    assert K.contains(r.x, tol=1e-7)
    assert is_member(K, r.x[None], 1e-7)[0]
    assert r.distance == pytest.approx(np.linalg.norm(r.x - x), rel=1e-9, abs=1e-12)
    np.testing.assert_array_equal(r.point, x)


@given(instances())
def test_projecting_twice_changes_nothing(inst):
    fam, K, x, seed = inst
    y = pr.project(K, x).x
    r2 = pr.project(K, y)
    assert r2.status is pr.Status.OPTIMAL
    assert r2.distance <= 1e-9
    np.testing.assert_allclose(r2.x, y, atol=1e-9)


@given(instances())
def test_no_sampled_member_is_closer(inst):
    fam, K, x, seed = inst
    r = pr.project(K, x)
    ub = brute_force_distance(K, x, np.random.default_rng(seed + 1), n_samples=1500)
    assert r.distance <= ub + 1e-7 * (1 + ub)


@given(instances(families=UNIONS))
def test_union_distance_is_the_minimum_over_members(inst):
    fam, K, x, seed = inst
    r = pr.project(K, x)
    members = [pr.project(s, x) for s in K.sets]
    assert all(m.status is pr.Status.OPTIMAL for m in members)
    best = min(m.distance for m in members)
    assert r.distance == pytest.approx(best, rel=1e-7, abs=1e-9)


@given(instances(), st.integers(1, 6))
def test_batch_agrees_with_single_projections(inst, m):
    fam, K, x, seed = inst
    rng = np.random.default_rng(seed + 2)
    X = np.vstack([x, rng.uniform(-2.0, 2.0, (m - 1, K.dim))])
    res = pr.project_batch(K, X)
    assert len(res) == m
    for i in range(m):
        ri = pr.project(K, X[i])
        assert res.status[i] is ri.status is pr.Status.OPTIMAL
        assert res.distance[i] == pytest.approx(ri.distance, rel=1e-7, abs=1e-9)
        assert res.lower_bound[i] <= res.distance[i] + 1e-12
        assert K.contains(res.x[i], tol=1e-7)


# -- weighted metric on convex sets, against cvxpy ----------------------------------------------
def _convex_set(rng, n, kind):
    if kind == "box":
        c = rng.uniform(-1, 1, n)
        return pr.Box(c - 0.5, c + 0.5)
    if kind == "ball":
        return pr.Ball(rng.uniform(-1, 1, n), rng.uniform(0.3, 1.0))
    if kind == "ellipsoid":
        return pr.Ellipsoid(rng.uniform(-1, 1, n), random_spd(rng, n, 0.5, 4.0))
    if kind == "polytope":
        A = rng.standard_normal((2 * n + 1, n))
        return pr.Polytope(A, rng.uniform(0.5, 1.5, 2 * n + 1))
    if kind == "halfspace":
        return pr.Halfspace(rng.standard_normal(n), 0.2)
    # box ∩ ball
    return pr.Box(-0.8 * np.ones(n), 0.8 * np.ones(n)) & pr.Ball(rng.uniform(-0.5, 0.5, n), 1.0)


def _cvxpy_constraints(K, y):
    if isinstance(K, pr.Intersection):
        return [c for s in K.sets for c in _cvxpy_constraints(s, y)]
    if isinstance(K, pr.Box):
        return [y >= K.lo, y <= K.hi]
    if isinstance(K, pr.Ball):
        return [cp.norm(y - K.center) <= K.radius]
    if isinstance(K, pr.Ellipsoid):
        L = np.linalg.cholesky(K.shape)
        return [cp.norm(L.T @ (y - K.center)) <= 1]
    if isinstance(K, pr.Polytope):
        return [K.A @ y <= K.b]
    if isinstance(K, pr.Halfspace):
        return [K.a @ y <= K.b]
    raise TypeError(type(K))


cp = pytest.importorskip("cvxpy")


@given(st.sampled_from(["box", "ball", "ellipsoid", "polytope", "halfspace", "box&ball"]),
       st.integers(1, 12), st.integers(0, 2**32 - 1))
def test_weighted_projection_onto_a_convex_set_matches_cvxpy(kind, n, seed):
    rng = np.random.default_rng(seed)
    K = _convex_set(rng, n, kind)
    G = random_spd(rng, n, 0.2, 5.0)
    x = rng.uniform(-2.5, 2.5, n)
    r = pr.project(K, x, metric=G)
    _check_certificate(r)
    assert K.contains(r.x, tol=1e-7)
    y = cp.Variable(n)
    C = np.linalg.cholesky(G).T
    prob = cp.Problem(cp.Minimize(cp.norm(C @ (y - x))), _cvxpy_constraints(K, y))
    prob.solve(solver=cp.CLARABEL)
    assert prob.status == "optimal"
    ref = float(prob.value)
    assert r.distance == pytest.approx(ref, rel=1e-5, abs=1e-6)
    assert r.lower_bound <= ref + 1e-6
    d = r.x - x
    assert r.distance == pytest.approx(math.sqrt(d @ G @ d), rel=1e-9, abs=1e-12)


def test_weighted_ball_8d_against_the_secular_equation():
    """Formerly BUG 5 (MIN_BOX after 60 cut rounds). The oracle is the KKT system itself:
    y(μ) = (G + μI)⁻¹(Gx + μc) with ‖y(μ) − c‖ = r, solved by brentq to machine precision
    (the value first pinned here, 5.172097677, came from SCIP/cvxpy at 1e-7 and was 4e-8 high)."""
    from scipy.optimize import brentq

    rng = np.random.default_rng(8)
    n = 8
    K = pr.Ball(rng.uniform(-1, 1, n), rng.uniform(0.3, 1.0))
    G = random_spd(rng, n, 0.2, 5.0)
    x = rng.uniform(-2.5, 2.5, n)
    r = pr.project(K, x, metric=G)
    assert r.status is pr.Status.OPTIMAL

    def y_of(mu):
        return np.linalg.solve(G + mu * np.eye(n), G @ x + mu * K.center)

    mu = brentq(lambda m: np.linalg.norm(y_of(m) - K.center) - K.radius, 0.0, 1e9,
                xtol=1e-15, rtol=1e-15)
    d = y_of(mu) - x
    ref = math.sqrt(d @ G @ d)
    assert r.distance == pytest.approx(ref, rel=1e-10)
    assert r.lower_bound <= ref * (1 + 1e-12)
