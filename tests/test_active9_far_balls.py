"""Balls beyond the answer's reach in a metric: folded to constants, the rest searched exactly.

``active_set.solve_far_balls`` replaces every ball of a tree of balls and polyhedra by its truth
value at the point, searches the polyhedral rest in ``z = R y`` and keeps the answer only when
every sphere is proved farther from the point (in the metric) than the answer
(``_sphere_beyond``). The certificate is checked against independent distances (Clarabel for
the convex one, points on the sphere and a fine dual for the other), the answers against SCIP
and against the general engine (the previous path).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from oracle import is_member, scip_project
from scipy.optimize import minimize_scalar

import proxreg as pr
from proxreg.engine import active_set as AS


def metric(rng, n, cond):
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    g = np.geomspace(1.0 / cond, 1.0, n)
    return (Q * g) @ Q.T


def eig(W):
    g, V = np.linalg.eigh(W)
    return g, V, float(np.linalg.cond(W))


def outside_distance(W, d, r):
    u = cp.Variable(d.size)
    L = np.linalg.cholesky(W).T
    pb = cp.Problem(cp.Minimize(cp.sum_squares(L @ u)), [cp.norm(u - d) <= r])
    pb.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    return float(np.sqrt(pb.value))


def inside_distance(W, d, r):
    """min uᵀWu over ‖u - d‖ >= r (0 inside): the S-lemma's dual, maximised finely, and the
    primal point of the best multiplier pushed onto the sphere (an upper bound)."""
    g, V = np.linalg.eigh(W)
    dt = V.T @ d
    w = dt * dt

    def neg(mu):
        return -(mu * (r * r - d @ d) - mu * mu * np.sum(w / (g - mu)))

    res = minimize_scalar(neg, bounds=(0.0, g[0] * (1 - 1e-13)), method="bounded",
                          options={"xatol": 1e-14 * g[0]})
    mu = res.x
    lower = -res.fun
    u = -mu * (V @ (dt / (g - mu)))
    v = u - d
    u_on = d + r * v / np.linalg.norm(v)  # feasible: on the sphere
    upper = float(u_on @ W @ u_on)
    return float(np.sqrt(max(lower, 0.0))), float(np.sqrt(upper))


@pytest.mark.parametrize("seed", range(6))
def test_sphere_beyond_outside_is_valid_and_tight(seed):
    rng = np.random.default_rng(9100 + seed)
    n = int(rng.integers(2, 30))
    W = metric(rng, n, 10.0 ** rng.uniform(0, 4))
    g, V, cond = eig(W)
    for _ in range(4):
        d = rng.standard_normal(n)
        d *= rng.uniform(1.0, 4.0) / np.linalg.norm(d)
        r = rng.uniform(0.05, 0.9) * np.linalg.norm(d)
        true = outside_distance(W, d, r)
        assert not AS._sphere_beyond(d, r, False, true * (1 + 1e-6), g, V, cond)
        assert AS._sphere_beyond(d, r, False, true * 0.99, g, V, cond)


@pytest.mark.parametrize("seed", range(6))
def test_sphere_beyond_inside_is_valid_and_tight(seed):
    rng = np.random.default_rng(9200 + seed)
    n = int(rng.integers(2, 30))
    W = metric(rng, n, 10.0 ** rng.uniform(0, 4))
    g, V, cond = eig(W)
    for _ in range(4):
        r = rng.uniform(0.5, 3.0)
        d = rng.standard_normal(n)
        d *= rng.uniform(0.0, 0.95) * r / np.linalg.norm(d)
        lower, upper = inside_distance(W, d, r)
        assert upper <= lower * (1 + 1e-6) + 1e-12  # the test's own oracle is tight
        # points of the sphere: none nearer than a radius the certificate accepts
        U = rng.standard_normal((4000, n))
        P = d + r * U / np.linalg.norm(U, axis=1, keepdims=True)
        sampled = float(np.sqrt(np.min(np.einsum("ij,jk,ik->i", P, W, P))))
        assert upper <= sampled * (1 + 1e-9)
        assert not AS._sphere_beyond(d, r, True, upper * (1 + 1e-6), g, V, cond)
        assert AS._sphere_beyond(d, r, True, upper * 0.99, g, V, cond)


def ball_minus_boxes(rng, n, k, half=0.35, R=3.0):
    """A ball of radius R minus k boxes that all hold the point (x near their common corner)."""
    x = rng.uniform(-0.05, 0.05, n)
    holes = []
    for _ in range(k):
        c = x + rng.uniform(-0.6, 0.6, n) * half
        w = half * rng.uniform(0.7, 1.3, n)
        lo, hi = np.minimum(c - w, x - 0.01), np.maximum(c + w, x + 0.01)
        holes.append(pr.Box(lo, hi))
    K = pr.Ball(np.zeros(n), R)
    for B in holes:
        K = K - B
    return K, x


@pytest.mark.parametrize("n,k,seed", [(3, 3, 0), (3, 4, 1), (4, 3, 2), (4, 2, 3), (5, 3, 4)])
def test_ball_minus_boxes_in_a_metric_vs_scip(n, k, seed):
    rng = np.random.default_rng(9300 + seed)
    K, x = ball_minus_boxes(rng, n, k)
    W = metric(rng, n, 10.0 ** rng.uniform(1, 4))
    r = pr.project(K, x, metric=W)
    assert r.status is pr.Status.OPTIMAL
    assert (r.stats or {}).get("far_balls") == 1  # the folded search answered
    assert is_member(K, r.x[None], 1e-8)[0]
    assert r.lower_bound <= r.distance
    _, ds, st = scip_project(K, x, metric=W, time_limit=60)
    assert st == "optimal"
    assert r.distance == pytest.approx(ds, rel=1e-6, abs=1e-9)


def old_path(K, x, W, monkeypatch):
    with monkeypatch.context() as m:
        m.setattr(AS, "solve_far_balls", lambda *a, **k: None)
        return pr.project(K, x, metric=W)


@pytest.mark.parametrize("n,k,seed", [(30, 5, 0), (60, 4, 1)])
def test_high_dim_ball_minus_boxes_k1e4_matches_the_general_engine(n, k, seed, monkeypatch):
    rng = np.random.default_rng(9400 + seed)
    K, x = ball_minus_boxes(rng, n, k)
    W = metric(rng, n, 1e4)
    new = pr.project(K, x, metric=W)
    assert (new.stats or {}).get("far_balls") == 1
    old = old_path(K, x, W, monkeypatch)
    assert "far_balls" not in (old.stats or {})
    assert new.status is pr.Status.OPTIMAL and old.status is pr.Status.OPTIMAL
    assert new.distance == pytest.approx(old.distance, rel=1e-9)
    assert is_member(K, new.x[None], 1e-8)[0]
    assert new.lower_bound <= new.distance
    assert new.piece == -1 and "~K" in new.piece_label


def test_a_sphere_within_reach_goes_to_the_general_engine(monkeypatch):
    # a box minus balls: the answer is on a sphere, which no certificate can put beyond it
    rng = np.random.default_rng(9500)
    n = 3
    x = np.zeros(n)
    K = pr.Box(-np.ones(n), np.ones(n)) - pr.Ball(np.array([0.1, 0.0, 0.0]), 0.5) \
        - pr.Ball(np.array([-0.3, 0.2, 0.0]), 0.4)
    W = metric(rng, n, 100.0)
    assert AS.solve_far_balls(K, x, pr.engine.options.validate_options(n, metric=W), 0.0) \
        is None
    r = pr.project(K, x, metric=W)
    assert "far_balls" not in (r.stats or {})
    _, ds, st = scip_project(K, x, metric=W, time_limit=60)
    assert st == "optimal"
    assert r.distance == pytest.approx(ds, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("seed", range(3))
def test_union_with_a_far_ball_vs_scip(seed):
    # a far ball (false at x) in a union with a box minus boxes, and a ball the point is deep in
    rng = np.random.default_rng(9600 + seed)
    n = 3
    x = rng.uniform(-0.05, 0.05, n)
    H = pr.Box(x - rng.uniform(0.2, 0.4, n), x + rng.uniform(0.2, 0.4, n))
    H2 = pr.Box(x - rng.uniform(0.1, 0.3, n), x + rng.uniform(0.3, 0.5, n))
    far = pr.Ball(x + np.array([6.0, 0.0, 0.0]), 1.0)
    big = pr.Ball(x, 5.0)
    K = (far | ((pr.Box(x - 2, x + 2) - H - H2) & big))
    W = metric(rng, n, 10.0 ** rng.uniform(1, 3))
    r = pr.project(K, x, metric=W)
    assert r.status is pr.Status.OPTIMAL
    assert (r.stats or {}).get("far_balls") == 2
    assert is_member(K, r.x[None], 1e-8)[0]
    _, ds, st = scip_project(K, x, metric=W, time_limit=60)
    assert st == "optimal"
    assert r.distance == pytest.approx(ds, rel=1e-6, abs=1e-9)


def test_point_on_a_sphere_is_not_folded():
    n = 2
    K = pr.Ball(np.zeros(n), 1.0) - pr.Box(np.array([0.5, -0.5]), np.array([1.5, 0.5]))
    x = np.array([1.0, 0.0])  # on the sphere (and inside the hole)
    W = np.diag([1.0, 1e-3])
    assert AS.solve_far_balls(K, x, pr.engine.options.validate_options(n, metric=W), 0.0) \
        is None


@pytest.mark.parametrize("seed", range(3))
def test_sphere_reach_is_a_tight_lower_bound(seed):
    rng = np.random.default_rng(9800 + seed)
    n = int(rng.integers(2, 20))
    W = metric(rng, n, 10.0 ** rng.uniform(0, 4))
    g, V, cond = eig(W)
    for inside in (False, True):
        for _ in range(3):
            d = rng.standard_normal(n)
            if inside:
                r = rng.uniform(0.5, 3.0)
                d *= rng.uniform(0.0, 0.95) * r / np.linalg.norm(d)
                true = inside_distance(W, d, r)[1]
            else:
                d *= rng.uniform(1.0, 4.0) / np.linalg.norm(d)
                r = rng.uniform(0.05, 0.9) * np.linalg.norm(d)
                true = outside_distance(W, d, r)
            reach = AS._sphere_reach(d, r, inside, g, V, cond)
            assert 0.99 * true <= reach <= true * (1 + 1e-6)
    # the point on the sphere, or on its wrong side: nothing is certified
    d = np.zeros(n)
    d[0] = 1.0
    assert AS._sphere_reach(d, 1.0, True, g, V, cond) == 0.0
    assert AS._sphere_reach(d, 2.0, False, g, V, cond) == 0.0


@pytest.mark.parametrize("n,m", [(6, 20), (8, 30)])
def test_ball_minus_overlapping_boxes_in_a_metric_vs_the_general_engine(n, m, monkeypatch):
    sys_path_families()
    import families

    rng = np.random.default_rng([3, n, m, 5])
    K, obs = families.remove_boxes(pr.Ball(np.zeros(n), 2.0), rng, m, 0.15, (0.2, 0.6))
    x = rng.normal(size=n) * 0.01
    W = metric(rng, n, 10.0)
    new = pr.project(K, x, metric=W)
    assert (new.stats or {}).get("far_balls") == 1
    old = old_path(K, x, W, monkeypatch)
    assert "far_balls" not in (old.stats or {})
    assert new.status is pr.Status.OPTIMAL and old.status is pr.Status.OPTIMAL
    assert new.distance == pytest.approx(old.distance, rel=1e-9)
    assert is_member(K, new.x[None], 1e-8)[0]  # mapped back from z = R y: faces to rounding


def sys_path_families():
    import sys
    from pathlib import Path

    p = str(Path(__file__).resolve().parents[1] / "benchmarks")
    if p not in sys.path:
        sys.path.insert(0, p)


def test_cutoff_keeps_the_answer_below_it_and_finds_nothing_above():
    rng = np.random.default_rng(9900)
    n = 4
    K = pr.Box(-np.ones(n), np.ones(n))
    for _ in range(3):
        c = rng.uniform(-0.1, 0.1, n)
        K = K - pr.Box(c - 0.4, c + 0.4)
    x = np.zeros(n)
    W = metric(rng, n, 100.0)
    opts = pr.engine.options.validate_options(n, metric=W)
    cp = AS.compile_metric(K, W)
    assert cp is not None
    r = AS.solve(cp, x, opts, 0.0)
    assert r.status is pr.Status.OPTIMAL
    above = AS.solve(cp, x, opts, 0.0, cutoff=r.distance * 1.01)
    assert above.status is pr.Status.OPTIMAL
    assert above.distance == pytest.approx(r.distance, rel=1e-12)
    below = AS.solve(cp, x, opts, 0.0, cutoff=r.distance * 0.99)
    assert below.status is not pr.Status.OPTIMAL
    assert not np.all(np.isfinite(below.x))
