"""CvxpySet leaves queried cheaply: stored cuts, solve-free pulls, and answers still certified.

Oracles: the 1-norm ball's 2^n-facet polytope twin (its vertices ±r·e_i bound every support
value exactly), SCIP on the twin, and the twin projected by proxreg's polyhedral engine.
"""

import itertools

import numpy as np
import pytest

import proxreg as pr

cp = pytest.importorskip("cvxpy")


def _l1(n, c=None, r=1.0, param=False):
    y = cp.Variable(n)
    c = np.zeros(n) if c is None else np.asarray(c, dtype=float)
    if param:
        rad = cp.Parameter(nonneg=True, value=r)
        return pr.CvxpySet(y, [cp.norm(y - c, 1) <= rad]), rad
    return pr.CvxpySet(y, [cp.norm(y - c, 1) <= r])


def _twin(n, c=None, r=1.0):
    c = np.zeros(n) if c is None else np.asarray(c, dtype=float)
    S = np.array(list(itertools.product([-1.0, 1.0], repeat=n)))
    return pr.Polytope(S, r + S @ c)


def _vertices(n, c, r):
    E = np.eye(n)
    return np.vstack([c + r * E, c - r * E])


def _instance(seed, n):
    """``(1-norm ball ∩ box) − 3 balls`` near the ball's face, and its polyhedral twin."""
    rng = np.random.default_rng(seed)
    L1 = _l1(n)
    u = np.abs(rng.normal(size=n))
    u /= u.sum()
    holes = [pr.Ball(u + rng.normal(size=n) * 0.1, rng.uniform(0.25, 0.4)) for _ in range(3)]
    B = pr.Box(-np.ones(n), np.ones(n))
    K, T = L1 & B, _twin(n) & B
    for h in holes:
        K, T = K - h, T - h
    return K, T, u * 0.98


@pytest.mark.parametrize("seed", [2, 3, 7, 11])
def test_l1_box_minus_balls_agrees_with_scip_on_the_polyhedral_twin(seed):
    from oracle import scip_project

    K, T, x = _instance(seed, 3)
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL, r
    _, d_scip, st = scip_project(T, x, time_limit=30, gap=1e-9)
    assert st == "optimal"
    assert r.distance == pytest.approx(d_scip, rel=1e-6, abs=1e-9)
    assert r.lower_bound <= d_scip * (1 + 1e-7) + 1e-12  # valid bound (SCIP's own gap 1e-9)
    assert T.contains(r.x, tol=1e-8)
    ref = pr.project(T, x)
    assert ref.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(ref.distance, rel=1e-7, abs=1e-10)


def test_stored_cuts_are_valid_supporting_halfspaces_of_the_set():
    n, c, rad = 3, np.array([0.3, -0.2, 0.1]), 0.8
    L = _l1(n, c, rad)
    rng = np.random.default_rng(0)
    for _ in range(30):
        y = c + rng.normal(size=n) * 1.5
        L.cut(y, 0.0)
    A, h = np.array([a for a, _ in L._cut_rows]), np.array([b for _, b in L._cut_rows])
    assert len(h) >= 20
    assert np.allclose(np.linalg.norm(A, axis=1), 1.0)
    support = (A @ _vertices(n, c, rad).T).max(axis=1)  # exact support of the 1-norm ball
    assert np.all(support <= h)  # valid: the set lies inside every stored half-space
    assert np.all(h - support <= 1e-6 * (1 + np.abs(support)))  # and supporting (padded only)
    # a point a stored cut separates gets that cut back, without a solve
    far = c + 5.0 * A[0]
    calls = []
    orig = L._solve
    L._solve = lambda *a, **k: calls.append(1) or orig(*a, **k)
    got = L.known_cut(far, 1e-9)
    assert got is not None and float(got[0] @ far) > got[1] + 1e-9
    assert not calls
    assert L.known_cut(c, 0.0) is None  # the centre violates no valid cut


@pytest.mark.parametrize("n", [2, 3, 5])
def test_pull_lands_in_the_set_on_the_segment_to_the_interior_point(n):
    rng = np.random.default_rng(n)
    c = rng.normal(size=n) * 0.3
    L = _l1(n, c, 0.7)
    p = L.interior_point()
    assert p is not None and np.abs(p - c).sum() < 0.7  # strictly inside
    for _ in range(20):
        y = c + rng.normal(size=n) * rng.choice([1e-8, 1e-3, 1.0])
        z = L.pull(y)
        assert z is not None
        assert np.abs(z - c).sum() <= 0.7 * (1 + 1e-15)
        if np.abs(y - c).sum() <= 0.7:
            assert np.array_equal(z, y)
        else:  # on the segment [p, y]
            t = np.dot(z - p, y - p) / np.dot(y - p, y - p)
            assert 0.0 <= t <= 1.0
            assert np.allclose(p + t * (y - p), z, atol=1e-12)


def test_no_pull_without_a_strict_interior_and_answers_stay_certified():
    y = cp.Variable(3)
    flat = pr.CvxpySet(y, [cp.norm(y, 1) <= 1, y[2] == 0.25])  # no interior: equality
    assert flat.interior_point() is None
    assert flat.pull(np.array([2.0, 0.0, 0.25])) is None
    x = np.array([0.9, 0.4, 0.1])
    # (slow in the search, with or without pulls: a time limit; the bound must hold anyway)
    r = pr.project(flat - pr.Ball(np.array([0.5, 0.2, 0.25]), 0.2), x, time_limit=2)
    S = np.array(list(itertools.product([-1.0, 1.0], repeat=3)))
    twin = pr.Polytope(np.vstack([S, [[0, 0, 1.0], [0, 0, -1.0]]]),
                       np.r_[np.ones(8), 0.25, -0.25])
    ref = pr.project(twin - pr.Ball(np.array([0.5, 0.2, 0.25]), 0.2), x)
    assert ref.status is pr.Status.OPTIMAL
    if r.status is pr.Status.OPTIMAL:
        assert r.distance == pytest.approx(ref.distance, rel=1e-6)
    assert r.lower_bound <= ref.distance * (1 + 1e-7) + 1e-12
    if r.x is not None:
        assert (twin - pr.Ball(np.array([0.5, 0.2, 0.25]), 0.2)).contains(r.x, tol=1e-7)


def test_a_parameter_change_forgets_the_stored_cuts():
    n = 2
    L, rad = _l1(n, param=True)
    hole = pr.Ball(np.array([0.35, 0.3]), 0.25)
    x = np.array([0.47, 0.36])  # (0.45, 0.4) is a tie: two answers at one distance
    rng = np.random.default_rng(1)
    for radius in (0.6, 1.0, 0.6):  # a cut of the 0.6-ball would cut into the 1.0-ball
        rad.value = radius
        r = pr.project(L - hole, x)
        ref = pr.project(_twin(n, r=radius) - hole, x)
        assert r.status is pr.Status.OPTIMAL and ref.status is pr.Status.OPTIMAL
        assert r.distance == pytest.approx(ref.distance, rel=1e-7, abs=1e-10)
        assert np.abs(r.x).sum() <= radius * (1 + 1e-8)
        for _ in range(5):
            L.cut(rng.normal(size=n) * 2, 0.0)
        A = np.array([a for a, _ in L._cut_rows])
        h = np.array([b for _, b in L._cut_rows])
        assert np.all((A @ _vertices(n, np.zeros(n), radius).T).max(axis=1) <= h)


def test_a_union_of_cvxpy_pieces_agrees_with_its_twin_over_many_points():
    rng = np.random.default_rng(5)
    n = 2
    c1, c2 = np.array([-0.6, 0.2]), np.array([0.9, -0.4])
    L1, L2 = _l1(n, c1, 0.8), _l1(n, c2, 0.6)
    h = pr.Ball(c1 + np.array([0.05, -0.03]), 0.3)
    ball = pr.Ball(np.array([0.2, 1.1]), 0.5)
    K = pr.Union(L1 - h, L2, ball)
    T = pr.Union(_twin(n, c1, 0.8) - h, _twin(n, c2, 0.6), ball)
    for _ in range(12):
        x = rng.uniform(-2, 2, n)
        r, ref = pr.project(K, x), pr.project(T, x)
        assert r.status is pr.Status.OPTIMAL and ref.status is pr.Status.OPTIMAL
        assert r.distance == pytest.approx(ref.distance, rel=1e-7, abs=1e-10)
        assert r.lower_bound <= ref.distance * (1 + 1e-9) + 1e-12
        assert T.contains(r.x, tol=1e-8)


def _kinds(y):
    """CvxpySet constraint lists of several cone kinds (2-D), each a convex set near the origin,
    with the same set's membership written in numpy (the independent oracle)."""
    return {
        "log-sum-exp": ([cp.log_sum_exp(y) <= 1.0],
                        lambda P: np.log(np.exp(P).sum(axis=1)) <= 1.0),
        "inf-norm and a half-plane": (
            [cp.norm(y, "inf") <= 0.8, y[0] + 0.5 * y[1] <= 0.5],
            lambda P: (np.abs(P).max(axis=1) <= 0.8) & (P[:, 0] + 0.5 * P[:, 1] <= 0.5)),
        "quad-over-lin (its domain y > -1 implied)": (
            [cp.quad_over_lin(y[0], 1.0 + y[1]) <= 0.6, y[1] <= 0.7],
            lambda P: (P[:, 1] > -1.0) & (P[:, 1] <= 0.7)
            & (P[:, 0] ** 2 <= 0.6 * (1.0 + P[:, 1]))),
        "geo-mean (a concave >=)": (
            [cp.geo_mean(cp.hstack([y[0] + 1.0, y[1] + 1.0])) >= 0.9, cp.norm(y, 2) <= 1.0],
            lambda P: (P.min(axis=1) >= -1.0)
            & (np.sqrt(np.clip((P[:, 0] + 1) * (P[:, 1] + 1), 0, None)) >= 0.9)
            & (np.linalg.norm(P, axis=1) <= 1.0)),
        "SOC constraint object": ([cp.SOC(cp.Constant(1.0), y)],
                                  lambda P: np.linalg.norm(P, axis=1) <= 1.0),
    }


@pytest.mark.parametrize("kind", list(_kinds(cp.Variable(2))))
def test_cvxpy_sets_of_other_cones_match_cvxpy_alone_and_minus_a_ball(kind):
    """The lone set against cvxpy's own projection; minus a ball against a grid in numpy."""
    rng = np.random.default_rng(sum(map(ord, kind)))
    y = cp.Variable(2)
    cons, member = _kinds(y)[kind]
    C = pr.CvxpySet(y, cons)
    z, xp = cp.Variable(2), cp.Parameter(2)
    direct = cp.Problem(cp.Minimize(cp.sum_squares(z - xp)), _kinds(z)[kind][0])
    for _ in range(4):
        x = rng.normal(size=2) * 1.5
        r = pr.project(C, x)
        xp.value = x
        direct.solve(solver="CLARABEL")
        d = float(np.sqrt(max(direct.value, 0.0)))  # (the square root of ~1e-15 inside)
        assert r.status is pr.Status.OPTIMAL, (kind, r)
        assert r.distance == pytest.approx(d, rel=1e-6, abs=1e-7)
        assert r.lower_bound <= d + 1e-7
        assert bool(C.contains(x)) == bool(member(x[None])[0])
    hole = pr.Ball(np.array([0.1, -0.1]), 0.35)
    K = C - hole
    g = np.linspace(-2.0, 2.0, 1601)
    step = float(g[1] - g[0])
    P = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    with np.errstate(all="ignore"):
        keep = member(P) & (np.linalg.norm(P - hole.center, axis=1) >= hole.radius)
    for _ in range(3):
        x = hole.center + rng.normal(size=2) * 0.1
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL, (kind, r)
        dg = float(np.min(np.linalg.norm(P[keep] - x, axis=1)))  # a member: an upper bound
        assert dg - 1.5 * step <= r.distance <= dg + 1e-9
        assert r.lower_bound <= dg + 1e-9
        with np.errstate(all="ignore"):
            near = member(r.x[None] + rng.normal(size=(200, 2)) * 1e-7).any()
        assert near  # the answer is (to 1e-7) a member by the numpy oracle too


def test_variable_attributes_are_constraints_of_the_set():
    """``Variable(nonneg=True)`` / ``bounds``: the solver imposes them, so membership must too
    (setting a negative value on such a variable raised ``ValueError`` inside the engine)."""
    y = cp.Variable(2, nonneg=True)
    C = pr.CvxpySet(y, [cp.norm(y, 2) <= 1])
    Q = pr.Ball(np.zeros(2), 1.0) & pr.Box(np.zeros(2), np.full(2, np.inf))  # the same set
    rng = np.random.default_rng(3)
    for _ in range(6):
        x = rng.normal(size=2)
        assert bool(C.contains(x)) == bool(Q.contains(x))
        r, ref = pr.project(C, x), pr.project(Q, x)
        assert r.status is pr.Status.OPTIMAL
        assert r.distance == pytest.approx(ref.distance, rel=1e-7, abs=1e-8)
    hole = pr.Ball(np.array([0.3, 0.3]), 0.2)
    x = np.array([0.35, 0.25])
    r, ref = pr.project(C - hole, x), pr.project(Q - hole, x)
    assert r.status is pr.Status.OPTIMAL and ref.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(ref.distance, rel=1e-7, abs=1e-9)
    yb = cp.Variable(2, bounds=[np.array([-1.0, -1.0]), np.array([0.3, 2.0])])
    Cb = pr.CvxpySet(yb, [cp.norm(yb, 2) <= 1])
    assert not Cb.contains([0.8, 0.1]) and Cb.contains([0.3, 0.1])
    r = pr.project(Cb, np.array([0.8, 0.1]))
    assert r.status is pr.Status.OPTIMAL and r.distance == pytest.approx(0.5, rel=1e-7)
    for kw in ({"integer": True}, {"boolean": True}):
        with pytest.raises(pr.InvalidSetError, match="convex"):
            z = cp.Variable(2, **kw)
            pr.CvxpySet(z, [cp.norm(z, 2) <= 1])
