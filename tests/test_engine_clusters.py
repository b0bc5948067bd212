"""The general engine on sets of many reverse-convex constraints (clusters of ellipsoid holes).

The bounds used at every node (ranges of each ``g_j`` over a box of y, the linear overestimator,
the tightened frame boxes) are checked against dense samples of the box, and whole projections
against SCIP (``tests/oracle.py``).
"""

import math

import numpy as np
import pytest
from oracle import enclosing_ellipsoids as cluster  # noqa: E402
from oracle import rotated_spd  # noqa: E402

import proxreg as pr
from proxreg.engine.options import validate_options
from proxreg.engine.search import Search


def _mixed_piece(rng, n):
    """A piece with ellipsoid, cylinder and linear-part reverse constraints."""
    K = pr.Box(-2.0 * np.ones(n), 2.0 * np.ones(n))
    for _ in range(3):
        K = K - pr.Ellipsoid(rng.normal(size=n) * 0.5, rotated_spd(rng, n, 0.3, 1.0))
    P = np.diag([1.0] * (n - 1) + [0.0])
    K = K - pr.Ellipsoid(rng.normal(size=n) * 0.3, P)  # a cylinder: rank n - 1
    q = np.zeros(n)
    q[-1] = 1.0
    K = K - pr.Quadratic(np.diag([2.0] + [0.5] * (n - 1)), q, -0.7)  # g with a linear part
    (piece,) = K.pieces
    return piece


def _search(piece, x, **options):
    return Search((piece,), x, validate_options(piece.dim, **options))


def _box_samples(rng, lo, hi, m=3000):
    n = lo.size
    corners = np.array(np.meshgrid(*[[0, 1]] * n)).reshape(n, -1).T
    V = np.where(corners == 1, hi, lo)  # the vertices exactly
    return np.vstack([V, np.clip(lo + rng.uniform(size=(m, n)) * (hi - lo), lo, hi)])


@pytest.mark.parametrize("seed", range(6))
def test_bounds_of_each_constraint_over_a_box_hold_at_every_sample(seed):
    rng = np.random.default_rng(seed)
    n = 2 + seed % 3
    piece = _mixed_piece(rng, n)
    S = _search(piece, np.zeros(n))
    for _ in range(10):
        c = rng.uniform(-1.5, 1.5, n)
        r = rng.uniform(0.01, 1.0, n) * rng.choice([0.05, 1.0])
        lo, hi = c - r, c + r
        gmin, gmax, (grad, rhs) = S._g_bounds(0, (lo, hi))
        Y = _box_samples(rng, lo, hi)
        G = np.array([rc.value(Y) for rc in piece.reverse]).T  # (samples, constraints)
        assert np.all(G >= gmin), (G.min(axis=0) - gmin).min()
        assert np.all(G <= gmax), (gmax - G.max(axis=0)).min()
        # the overestimator: g_j(y) <= grad_jᵀy + rhs_j on the box, so g_j >= 0 keeps the row
        assert np.all(G <= Y @ grad.T + rhs)


@pytest.mark.parametrize("seed", range(4))
def test_tightened_frame_boxes_contain_every_point_of_the_node(seed):
    rng = np.random.default_rng(10 + seed)
    n = 2 + seed % 3
    piece = _mixed_piece(rng, n)
    x = rng.uniform(-1, 1, n)
    S = _search(piece, x)
    S.incumbent.d = 1.3  # the ball ‖y - x‖ <= 1.3 bounds every better point
    lo, hi = x - rng.uniform(0.1, 1.5, n), x + rng.uniform(0.1, 1.5, n)
    Zlo0, Zhi0, _ = S._initial_boxes(0)
    Zlo, Zhi, (ylo, yhi) = S._tighten(0, (Zlo0, Zhi0, lo, hi))
    assert np.all(ylo >= lo) and np.all(yhi <= hi)
    Y = _box_samples(rng, lo, hi)
    blo, bhi = piece.bounding_box()
    Y = Y[(np.linalg.norm(Y - x, axis=1) <= 1.3)  # the node's points that can still matter
          & np.all((Y >= blo) & (Y <= bhi), axis=1)]
    assert len(Y) > 10
    for j, rc in enumerate(piece.reverse):
        rk = rc.L.shape[0]
        Z = Y @ rc.L.T + rc.l
        assert np.all(Z >= Zlo[j, :rk]) and np.all(Z <= Zhi[j, :rk])
    assert np.all((Y >= ylo) & (Y <= yhi))


def _agrees_with_scip(K, x, metric=None, time_limit=120.0):
    pytest.importorskip("pyscipopt")
    from oracle import scip_project

    r = pr.project(K, x, metric=metric)
    assert r.status is pr.Status.OPTIMAL, r
    assert K.contains(r.x, tol=1e-7)
    _, d, st = scip_project(K, x, metric=metric, time_limit=time_limit, gap=1e-7)
    assert st in ("optimal", "gaplimit"), st
    tol = 1e-6 * d + 1e-7
    assert abs(r.distance - d) <= tol, (r.distance, d)
    assert r.lower_bound <= d + tol
    return r


@pytest.mark.parametrize("seed,n,k", [(0, 2, 9), (1, 3, 6), (2, 3, 9)])
def test_box_minus_an_enclosing_cluster_of_ellipsoids_agrees_with_scip(seed, n, k):
    K, x = cluster(np.random.default_rng(seed), n, k)
    _agrees_with_scip(K, x)


def test_polytope_minus_ellipsoids_and_balls_in_a_metric_agrees_with_scip():
    rng = np.random.default_rng(5)
    n = 3
    A = rng.standard_normal((12, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    K, x = cluster(rng, n, 6, outer=pr.Polytope(A, rng.uniform(2.0, 3.0, 12)), balls=True)
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    W = (V * np.array([0.5, 1.0, 2.0])) @ V.T
    _agrees_with_scip(K, x, metric=W)


def test_a_cluster_answer_is_no_farther_than_dense_sampling():
    """An independent check without SCIP: no sampled member of K is closer than the answer."""
    rng = np.random.default_rng(3)
    K, x = cluster(rng, 2, 8)
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    Y = x + rng.uniform(-1.5, 1.5, size=(200_000, 2))
    inside = K.contains(Y) if np.ndim(K.contains(Y)) else np.array([K.contains(y) for y in Y])
    d = np.linalg.norm(Y[inside] - x, axis=1).min()
    assert r.distance <= d + 1e-12
    assert d - r.distance < 0.02  # the samples come close: the answer is not a far point
    assert math.isfinite(r.lower_bound) and r.lower_bound <= r.distance


def test_hundreds_of_small_holes_in_a_metric_agree_with_the_euclidean_engine():
    """Box minus 300 small balls: the general engine (identity metric) against the active-set
    engine (Euclidean), two independent searches over the same set."""
    rng = np.random.default_rng(0)
    cs = rng.uniform(-9, 9, size=(300, 2))
    K = pr.Intersection(pr.Box([-10.0] * 2, [10.0] * 2),
                        *[pr.Complement(pr.Ball(c, 0.01)) for c in cs])
    x = cs[150] + 0.001
    r_gen = pr.project(K, x, metric=np.eye(2))
    r_act = pr.project(K, x)
    assert r_gen.status is pr.Status.OPTIMAL and r_act.status is pr.Status.OPTIMAL
    assert r_gen.stats is None and r_act.stats is not None  # two different engines answered
    assert abs(r_gen.distance - r_act.distance) <= 1e-9
    assert K.contains(r_gen.x, tol=1e-9)


def test_the_inner_approximation_starts_no_round_past_its_deadline():
    K, x = cluster(np.random.default_rng(1), 3, 6)
    (piece,) = K.pieces
    S = _search(piece, x)
    y0 = x + 0.3
    before = S.oracle.qp_solves
    S.inner.ccp(0, y0, rounds=5, deadline=0.0)  # perf_counter() is past 0: nothing runs
    assert S.oracle.qp_solves == before
    S.inner.ccp(0, y0, rounds=5, deadline=None)
    assert S.oracle.qp_solves > before
