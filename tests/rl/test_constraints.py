"""Tests of the seed's constraint set, its projections and the decomposition comparison."""

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import minimize

import proxreg
from proxreg_rl.constraints import (
    PaperConstraint,
    choose_k,
    compare_projections,
    decomposition_project,
    paper_set,
)


@pytest.mark.parametrize(("n", "k"), [(2, 0.5), (4, 1.3), (6, 2.0)])
def test_membership_matches_proxreg_set(n, k):
    c = PaperConstraint(n, k)
    x = np.random.default_rng(n).normal(scale=1.5, size=(400, n))
    assert np.array_equal(c.contains(x), paper_set(n, k).contains(x))
    assert np.array_equal(c.contains(x), c.set.contains(x))


def test_membership_by_hand():
    c = PaperConstraint(3, 1.0)
    assert c.contains(np.array([[0.6, 0.0, 0.9]]))[0]       # on neither boundary
    assert not c.contains(np.array([[0.3, 0.3, 0.3]]))[0]   # inside the ball
    assert not c.contains(np.array([[1.2, 0.0, 0.0]]))[0]   # outside the cylinder
    assert not c.contains(np.array([[0.5, 0.0, -1.5]]))[0]  # below the half-space
    assert c.violates_nonconvex([[0.3, 0.3, 0.3]])[0]
    assert not c.violates_nonconvex([[1.2, 0.0, 0.0]])[0]


@pytest.mark.parametrize(("n", "k"), [(2, 0.5), (4, 1.3), (6, 2.0)])
def test_exact_projection_is_feasible_and_no_sample_is_closer(n, k):
    c = PaperConstraint(n, k)
    rng = np.random.default_rng(10 + n)
    x = rng.normal(scale=1.5, size=(30, n))
    res = c.project(x, "exact")
    assert c.set.contains(res.x).all()
    assert res.certified.all()
    assert np.array_equal(res.moved, ~c.contains(x))
    assert np.all(res.distance[~res.moved] == 0)
    members = rng.normal(scale=2.5, size=(20000, n))
    members = members[c.contains(members)]
    for xi, di in zip(x, res.distance, strict=False):
        assert di <= np.linalg.norm(members - xi, axis=1).min() + 1e-9


@pytest.mark.parametrize(("n", "k"), [(2, 0.5), (4, 1.3), (6, 2.0)])
def test_decomposition_with_the_sets_threshold_is_exact(n, k):
    c = PaperConstraint(n, k)
    x = np.random.default_rng(20 + n).normal(scale=1.5, size=(200, n))
    cmp = compare_projections(c, x)
    assert cmp.n_points == 200 and cmp.n_outside == int((~c.contains(x)).sum())
    assert cmp.n_decomposition_outside == 0
    assert cmp.n_decomposition_farther == 0
    dec = c.project(x, "decomposition")
    np.testing.assert_allclose(dec.x, c.project(x, "exact").x, atol=1e-7)


def test_comparison_counts_on_constructed_cases():
    # k = 0.04: sqrt(k) = 0.2 but the printed threshold is -2k = -0.08
    c = PaperConstraint(2, 0.04)
    a = [0.19, -0.15]  # in K; the literal rule clips theta_n to -0.08: feasible but farther
    b = [0.05, -0.30]  # outside K; the literal rule gives (0.05, -0.08), inside the ball
    d = [0.10, 0.50]   # in K, untouched
    assert c.contains(np.array([a, d])).all() and not c.contains(np.array([b]))[0]
    np.testing.assert_allclose(decomposition_project(np.array(a), 0.04, threshold="literal"),
                               [0.19, -0.08])
    cmp = compare_projections(c, [a, b, d], threshold="literal")
    assert (cmp.n_points, cmp.n_outside) == (3, 1)
    assert cmp.n_decomposition_outside == 1
    assert cmp.n_decomposition_farther == 1
    assert cmp.max_excess == pytest.approx(0.07)
    # k = 4: sqrt(k) = 2 < 2k = 8, so a point with theta_n = -3 is missed by the literal rule
    c4 = PaperConstraint(2, 4.0)
    cmp4 = compare_projections(c4, [[0.5, -3.0], [1.0, -1.0], [3.0, 0.0]], threshold="literal")
    assert (cmp4.n_outside, cmp4.n_decomposition_outside, cmp4.n_decomposition_farther) == (3, 1, 0)
    assert compare_projections(c4, [[0.5, -3.0]]).n_decomposition_outside == 0


def test_decomposition_edge_cases():
    np.testing.assert_allclose(decomposition_project(np.zeros(3), 4.0), [0, 0, 2.0])
    y = decomposition_project(np.array([0.1, 0.0, 0.1]), 1.0)
    np.testing.assert_allclose(y, np.array([1, 0, 1]) / np.sqrt(2))
    with pytest.raises(ValueError, match="threshold"):
        decomposition_project(np.zeros(3), 1.0, threshold="x")


def test_choose_k_puts_theta0_on_the_cylinder_inside_k():
    theta0 = np.random.default_rng(0).uniform(0, 1, size=(10, 4))
    k = choose_k(theta0)
    np.testing.assert_allclose(k, np.sum(theta0[:, :3] ** 2, axis=1))
    for t, ki in zip(theta0, k, strict=False):
        assert PaperConstraint(4, ki).set.contains(t)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fisher_metric_projection_onto_convex_part_matches_cvxpy(seed):
    rng = np.random.default_rng(seed)
    n, k = 4, 1.0
    c = PaperConstraint(n, k)
    a = rng.normal(size=(n, n))
    g = a @ a.T + 0.1 * np.eye(n)
    x = rng.normal(scale=2.0, size=n)
    x[-1] = -2.0  # violate the half-space for sure
    res = c.project_convex(x[None], g[None])
    y = cp.Variable(n)
    prob = cp.Problem(cp.Minimize(cp.quad_form(y - x, g)),
                      [cp.sum_squares(y[:-1]) <= k, y[-1] >= -np.sqrt(k)])
    prob.solve(solver="CLARABEL")
    # polish the conic solution with SLSQP (the conic solver stops at ~1e-8 feasibility)
    def f(z):
        return (z - x) @ g @ (z - x)
    pol = minimize(f, y.value, method="SLSQP", options={"ftol": 1e-15, "maxiter": 500},
                   constraints=[{"type": "ineq", "fun": lambda z: k - np.sum(z[:-1] ** 2)},
                                {"type": "ineq", "fun": lambda z: z[-1] + np.sqrt(k)}])
    np.testing.assert_allclose(res.x[0], y.value, atol=1e-3)
    np.testing.assert_allclose(res.x[0], pol.x, atol=1e-4)  # flat directions of G
    assert res.distance[0] ** 2 == pytest.approx(prob.value, rel=1e-6)
    assert f(res.x[0]) <= f(pol.x) * (1 + 1e-8) + 1e-12
    assert np.sum(res.x[0][:-1] ** 2) <= k + 1e-8
    assert proxreg.Halfspace(-np.eye(n)[-1], np.sqrt(k)).contains(res.x[0], tol=1e-8)


def test_bad_arguments():
    with pytest.raises(ValueError, match="`n`"):
        PaperConstraint(1, 1.0)
    with pytest.raises(ValueError, match="`k`"):
        PaperConstraint(3, -1.0)
    with pytest.raises(ValueError, match="method"):
        PaperConstraint(3, 1.0).project(np.zeros((1, 3)), "nope")
