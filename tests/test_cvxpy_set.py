"""CvxpySet: user-defined convex pieces, checked against equivalent closed-form leaves."""

import itertools

import numpy as np
import pytest

import proxreg as pr

cp = pytest.importorskip("cvxpy")


def _l1_pair(n):
    y = cp.Variable(n)
    C = pr.CvxpySet(y, [cp.norm(y, 1) <= 1])
    signs = np.array(list(itertools.product([-1.0, 1.0], repeat=n)))
    return C, pr.Polytope(signs, np.ones(len(signs)))  # the same set, as A y <= b


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("n", [2, 3])
def test_lone_cvxpy_set_matches_the_equivalent_polytope(seed, n):
    rng = np.random.default_rng(seed)
    C, P = _l1_pair(n)
    x = rng.normal(size=n) * 2
    r, ref = pr.project(C, x), pr.project(P, x)
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(ref.distance, rel=1e-7, abs=1e-9)
    assert r.lower_bound <= ref.distance + 1e-12  # a valid bound, never above the truth
    assert P.contains(r.x, tol=1e-8)


@pytest.mark.parametrize("seed", range(4))
def test_cvxpy_set_minus_a_ball_matches_the_polytope_version(seed):
    rng = np.random.default_rng(seed)
    C, P = _l1_pair(2)
    B = pr.Ball(rng.uniform(-0.3, 0.3, 2), rng.uniform(0.2, 0.6))
    x = B.center + rng.normal(size=2) * 0.1
    r, ref = pr.project(C - B, x), pr.project(P - B, x)
    assert r.status is pr.Status.OPTIMAL and ref.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(ref.distance, rel=1e-7, abs=1e-9)
    assert r.lower_bound <= ref.distance + 1e-12
    assert (P - B).contains(r.x, tol=1e-8)


def test_p_norm_ball_against_cvxpy_directly():
    y = cp.Variable(3)
    C = pr.CvxpySet(y, [cp.norm(y, 3) <= 1.5])
    x = np.array([2.0, -1.0, 0.5])
    r = pr.project(C, x)
    z = cp.Variable(3)
    prob = cp.Problem(cp.Minimize(cp.norm(z - x)), [cp.norm(z, 3) <= 1.5])
    prob.solve(solver="CLARABEL")
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(prob.value, rel=1e-6)
    assert np.sum(np.abs(r.x) ** 3) ** (1 / 3) <= 1.5 + 1e-8


def test_cvxpy_set_misuse():
    y = cp.Variable(2)
    C = pr.CvxpySet(y, [cp.norm(y, 1) <= 1])
    with pytest.raises(pr.NotRepresentableError, match="complement of a CvxpySet"):
        _ = ~C
    with pytest.raises(pr.FormatError, match="interchange format"):
        C.to_dict()
    with pytest.raises(pr.InvalidSetError, match="not DCP"):
        pr.CvxpySet(y, [cp.norm(y, 1) >= 1])
    with pytest.raises(pr.InvalidSetError, match="1-D cvxpy.Variable"):
        pr.CvxpySet(cp.Variable((2, 2)), [cp.sum(y) <= 1])
    assert not C.is_empty()
    assert pr.CvxpySet(y, [y >= 1, y <= 0]).is_empty()


SQ = np.array([[-1.0, -1.0], [-1.0, 1.0], [1.0, -1.0], [1.0, 1.0]])


def test_cvxpy_set_minus_a_ball_far_away_regression():
    """Once crashed: the single-curved-leaf path assumed a quadratic leaf."""
    y = cp.Variable(2)
    c = np.array([-0.49, 0.315])
    K = pr.CvxpySet(y, [cp.norm(y - c, 1) <= 0.718]) - pr.Ball([0.05, -0.088], 0.157)
    P = pr.Polytope(SQ, 0.718 + SQ @ c) - pr.Ball([0.05, -0.088], 0.157)  # the same set
    x = np.array([2.377, 0.849])
    r, ref = pr.project(K, x), pr.project(P, x)
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(ref.distance, rel=1e-7)


@pytest.mark.parametrize("x, hole", [((-0.352, 2.014), None), ((-0.176, 1.007), (-0.435, -0.109))])
def test_cvxpy_set_in_a_metric_matches_the_polytope(x, hole):
    """Once never certified: cuts and candidates came from Euclidean projections."""
    y = cp.Variable(2)
    c = np.array([0.356, 0.086])
    G = np.array([[3.437967322869265, -0.1290565986626957],
                  [-0.1290565986626957, 0.29571415612231644]])
    K = pr.CvxpySet(y, [cp.norm(y - c, 1) <= 1.2])
    P = pr.Polytope(SQ, 1.2 + SQ @ c)
    if hole is not None:
        K, P = K - pr.Ball(hole, 0.44), P - pr.Ball(hole, 0.44)
    r, ref = pr.project(K, x, metric=G), pr.project(P, x, metric=G)
    assert r.status is pr.Status.OPTIMAL and ref.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(ref.distance, rel=1e-7)
    assert r.lower_bound <= ref.distance * (1 + 1e-9)


def test_near_singular_lagrangian_cannot_certify_a_wrong_distance():
    """Regression for a false certificate (found by a sweep on unseen sets).

    Near its limit a multiplier makes H(μ) = W - 2μQ nearly singular (cond ~1e7 here); the dual
    bound then carries rounding errors far beyond a fixed 1e-14 margin and exceeded the true
    distance by 4e-5, so the optimum's region was pruned. Oracle: the equivalent polytope, which
    SCIP agrees with (0.2053388403).
    """
    y = cp.Variable(2)
    c, r = np.array([0.009660955032930907, 0.4581298812150594]), 0.7247847953060984
    hole = pr.Ball([0.23543058450099918, 0.23952759459953077], 0.4271193873820204)
    G = np.array([[11.45006291584345, -5.257941184811648],
                  [-5.257941184811648, 2.50181555450679]])
    x = np.array([0.07341449587975646, -0.3702272402178828])
    K = pr.CvxpySet(y, [cp.norm(y - c, 1) <= r]) - hole
    ref = pr.project(pr.Polytope(SQ, r + SQ @ c) - hole, x, metric=G)
    assert ref.distance == pytest.approx(0.2053388403, rel=1e-7)
    res = pr.project(K, x, metric=G)
    assert res.lower_bound <= ref.distance * (1 + 1e-9)
    if res.status is pr.Status.OPTIMAL:
        assert res.distance == pytest.approx(ref.distance, rel=1e-6)


def _soc_projection(v):
    """Closed-form projection onto {‖u‖ <= t} (the second-order cone), v = (u, t)."""
    u, t = v[:-1], v[-1]
    nu = float(np.linalg.norm(u))
    if nu <= t:
        return v.copy()
    if nu <= -t:
        return np.zeros_like(v)
    a = 0.5 * (nu + t)
    return np.r_[a * u / nu, a]


@pytest.mark.parametrize("n, bounded", [(3, False), (4, False), (6, True)])
def test_cone_with_a_box_and_a_hole_is_certified_at_the_cone_projection(n, bounded):
    """Cone ∩ box minus a ball far from the answer: the cone's closed-form projection of x.

    The cut loop alone stalls a few 1e-7 above the bound (its point pulled onto the cone is
    not the cone's projection of x); the answer must be certified and equal the closed form.
    In 6-D the cone carries its own bounding box (its support problem then ends "inaccurate"
    at Clarabel's 1e-11 and is solved again at 1e-9); unbounded, one point of this draw stays
    UNKNOWN with a zero bound (the support in the cut direction is reported unbounded).
    """
    rng = np.random.default_rng(20261216 + n)
    y = cp.Variable(n)
    cons = [cp.norm(y[:-1]) <= y[-1]] + ([y <= 3, y >= -3] if bounded else [])
    cone = pr.CvxpySet(y, cons)
    hole = pr.Ball(np.r_[np.zeros(n - 1), 1.5] + rng.normal(size=n) * 0.05, 0.4)
    K = (cone & pr.Box(-3 * np.ones(n), 3 * np.ones(n))) - hole
    for _ in range(3):
        x = np.r_[rng.uniform(0.5, 1.2, n - 1), rng.uniform(-0.2, 0.4)]
        p = _soc_projection(x)
        assert np.all(np.abs(p) < 3) and np.linalg.norm(p - hole.center) > hole.radius + 0.1
        r = pr.project(K, x)
        exact = float(np.linalg.norm(p - x))
        assert r.status is pr.Status.OPTIMAL, (r, exact)
        assert r.lower_bound <= exact * (1 + 1e-9) + 1e-12
        assert abs(r.distance - exact) <= 1e-7 * exact + 1e-9
        assert K.contains(r.x, tol=1e-7)
