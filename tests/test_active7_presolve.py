"""The active-set engine's feasibility presolve: empty disjuncts dropped, empty members proved.

A member whose general search runs long is presolved: every disjunct is checked against the
polyhedron of the half-space atoms above it, and dropped when a certificate (a Farkas vector, a
Lagrangian bound of a ball's distance, a box inside a removed ball) evaluated by proxreg proves
it empty. Checked here: the certificates against an independent LP / QP (HiGHS, cvxpy), the
reduced members against the original formula on sampled points (no point lost, none added),
EMPTY and OPTIMAL answers on fresh random 6-8-D trees against SCIP, and the soak's slow EMPTY
proofs (8-D: 11 586 nodes before).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from oracle import fresh_set as fresh
from oracle import is_member, scip_project
from oracle import load_case as load
from scipy.optimize import linprog

import proxreg as pr
from proxreg.engine import active_set as AS
from proxreg.engine.options import default_options
from proxreg.engine.tree import compile_set

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import soak  # noqa: E402

DATA = Path(__file__).parent / "data"
KINDS = ("ball", "box", "box", "halfspace")


def soak_case(seed, i, lo, hi):
    """Case ``i`` of ``soak.py``'s draw (balls, boxes and half-spaces only)."""
    rng = np.random.default_rng(seed)
    for _ in range(i + 1):
        n = int(rng.integers(lo, hi + 1))
        K = pr.Box(-3 * np.ones(n), 3 * np.ones(n)) & soak.tree(rng, n, 3, kinds=KINDS)
        x = rng.uniform(-2, 2, n)
    return K, x


def members(K):
    cp = compile_set(fresh(K))
    pb = cp.problem()
    return [cp.problem(r) for r in pb.member_refs] if pb.is_or else [pb]


def presolver(n):
    """A presolver in R^n (its own member is irrelevant to the polyhedra handed to it)."""
    pb = members(pr.Box(-3 * np.ones(n), 3 * np.ones(n)) & pr.Ball(np.zeros(n), 1.0))[0]
    return AS._Presolve(pb, default_options(), "daqp", AS.Stats())


def highs_margin(G, h):
    """``min_y max_i (G_i y - h_i)`` over the box ``[-10, 10]^n`` (> 0: empty), by HiGHS."""
    m, n = G.shape
    c = np.zeros(n + 1)
    c[-1] = 1.0
    A = np.hstack([G, -np.ones((m, 1))])
    res = linprog(c, A_ub=A, b_ub=h, bounds=[(-10, 10)] * n + [(-50, 50)], method="highs")
    assert res.status == 0
    return res.fun


def random_polyhedron(rng, n):
    m = int(rng.integers(1, 10))
    G = rng.normal(size=(m, n))
    G /= np.linalg.norm(G, axis=1, keepdims=True)
    h = rng.normal(size=m) * rng.choice([0.05, 0.5, 1.0])
    box = np.vstack([np.eye(n), -np.eye(n)])
    return np.vstack([G, box]), np.concatenate([h, 3 * np.ones(2 * n)])


def test_emptiness_is_claimed_only_with_a_certificate_an_lp_confirms():
    rng = np.random.default_rng(70)
    claimed = proved = 0
    for _ in range(300):
        n = int(rng.integers(1, 5))
        G, h = random_polyhedron(rng, n)
        ok, y = presolver(n).feasible(G, h, None)
        t = highs_margin(G, h)
        if ok is False:
            claimed += 1
            assert t > 0, t  # the LP finds no point either
        elif ok is True:
            assert np.all(G @ y <= h + 1e-8)
        if t > 1e-6:
            proved += ok is False
            assert ok is not True
        if t < -1e-6:
            assert ok is not False
    assert claimed >= 30 and proved == claimed  # every clearly empty polyhedron was proved so


def test_a_farkas_vector_is_never_accepted_for_a_nonempty_polyhedron():
    rng = np.random.default_rng(71)
    tried = 0
    for _ in range(200):
        n = int(rng.integers(1, 6))
        G, h = random_polyhedron(rng, n)
        if highs_margin(G, h) > -1e-9:
            continue
        tried += 1
        for _ in range(20):  # any multipliers at all, sparse and dense
            lam = np.abs(rng.normal(size=G.shape[0])) * (rng.uniform(size=G.shape[0]) < 0.5)
            assert not AS._farkas_holds(G, h, lam)
    assert tried >= 100


def test_a_ball_is_dropped_only_when_it_misses_the_polyhedron():
    cvxpy = pytest.importorskip("cvxpy")
    rng = np.random.default_rng(72)
    n = 3
    ps = presolver(n)
    missed = 0
    for _ in range(120):
        G, h = random_polyhedron(rng, n)
        if highs_margin(G, h) > -1e-6:
            continue
        c, r = rng.uniform(-4, 4, n), float(rng.uniform(0.2, 2.0))
        y = cvxpy.Variable(n)
        prob = cvxpy.Problem(cvxpy.Minimize(cvxpy.sum_squares(y - c)), [G @ y <= h])
        prob.solve(solver="CLARABEL")
        dist = float(np.sqrt(max(prob.value, 0.0)))
        gone = ps.ball_misses(G, h, None, c, r)
        if gone:
            missed += 1
            assert dist > r, (dist, r)
        if dist > r * (1 + 1e-6) + 1e-6:
            assert gone, (dist, r)
    assert missed >= 10


def _sample(rng, n, m=6000):
    return rng.uniform(-3.2, 3.2, (m, n))


@pytest.mark.parametrize("seed", [73, 74])
def test_the_reduced_member_is_the_member(seed):
    # every member the presolve touches, against its own formula on sampled points: a point of
    # the member is in the reduced member and the other way round (margins 1e-9), and a member
    # proved empty has no sampled point
    rng = np.random.default_rng(seed)
    touched = hits = 0
    for _ in range(40):
        n = int(rng.integers(2, 6))
        K = pr.Box(-3 * np.ones(n), 3 * np.ones(n)) & soak.tree(rng, n, 3, kinds=KINDS)
        for pb in members(K):
            if not AS._presolvable(pb):
                continue
            res = AS._presolved(pb, default_options(), "daqp", AS.Stats())
            if res is None:
                continue
            touched += 1
            P = _sample(rng, n)
            v0 = pb.violation(P)
            if res == "empty":
                assert np.all(v0 > -1e-9)
                continue
            v1 = res.problem().violation(P)
            assert np.all(v1[v0 <= -1e-9] <= 1e-9)
            assert np.all(v0[v1 <= -1e-9] <= 1e-9)
            hits += int(np.sum(v0 <= -1e-9))
    assert touched >= 5 and hits > 0


def test_dead_disjuncts_are_dropped_and_live_ones_kept():
    n = 3
    B = pr.Box(-np.ones(n), np.ones(n))
    far_box = pr.Box(2 * np.ones(n), 2.5 * np.ones(n))      # misses B
    far_ball = pr.Ball(-2.5 * np.ones(n), 0.5)              # misses B
    near_ball = pr.Ball(np.array([0.9, 0.9, 0.9]), 0.3)    # meets B
    K = B & (far_box | far_ball | near_ball | pr.Halfspace(np.ones(n), -5.0))
    res = [AS._presolved(pb, default_options(), "daqp", AS.Stats()) for pb in members(K)]
    assert len(res) == 4  # the root split: one member per part of the union
    assert [r == "empty" for r in res] == [True, True, False, True]
    x = np.array([2.0, 2.0, 2.0])
    r = pr.project(K, x)
    y, d, st = scip_project(K, x, time_limit=30)
    assert st == "optimal" and r.status is pr.Status.OPTIMAL
    assert abs(r.distance - d) <= 1e-6 * (1 + d)


def test_an_empty_polyhedron_inside_a_removed_ball():
    n = 4
    K = (pr.Box(-0.2 * np.ones(n), 0.2 * np.ones(n)) - pr.Ball(np.zeros(n), 1.0)) & (
        pr.Ball(np.ones(n), 0.5) | pr.Complement(pr.Box(-np.ones(n), np.ones(n))))
    for pb in members(K):
        assert AS._presolved(pb, default_options(), "daqp", AS.Stats()) == "empty"
    r = pr.project(K, np.zeros(n))
    assert r.status is pr.Status.EMPTY


# fresh 6-8-D trees (seed 7001 of soak.py's draw) the presolve reduces or proves empty
FRESH = [5, 6, 9, 13, 14, 19, 24, 31, 38]


@pytest.mark.parametrize("i", FRESH)
def test_fresh_high_dimensional_trees_agree_with_scip(i):
    K, x = soak_case(7001, i, 6, 8)
    r = pr.project(K, x)
    y, d, st = scip_project(K, x, time_limit=60, rng=np.random.default_rng(i))
    assert st in ("optimal", "infeasible")
    if st == "infeasible":
        assert r.status is pr.Status.EMPTY, (r.status, r.distance)
    else:
        assert r.status is pr.Status.OPTIMAL, (r.status, r.nodes)
        assert is_member(K, r.x[None], 1e-8)[0]
        assert abs(r.distance - d) <= 1e-6 * (1 + d), (r.distance, d)
        assert r.lower_bound <= d + 1e-6 * (1 + d)


@pytest.mark.parametrize("name", ["active7_soak73_63_empty.json", "active7_soak73_80_empty.json"])
def test_the_soaks_slow_empty_trees(name):
    # 7-D: NODE_LIMIT at 20 000 nodes before; 8-D: EMPTY after 11 586 nodes
    K, x = load(name)
    _, d, st = scip_project(K, x, time_limit=60)
    assert st == "infeasible"
    r = pr.project(K, x)
    assert r.status is pr.Status.EMPTY, (r.status, r.nodes)
    assert r.nodes <= 1000  # the presolve's doing: not a timing, a count far from the old one
    # a moved copy too (the certificates are scale-free)
    Km = pr.from_dict(json.loads((DATA / name).read_text())["set"])
    r2 = pr.project(Km, x)
    assert r2.status is pr.Status.EMPTY


def test_nonempty_trees_are_never_declared_empty():
    # every case where a sampled point of K exists: never EMPTY, and not farther than it
    rng = np.random.default_rng(75)
    seen = 0
    for _ in range(30):
        n = int(rng.integers(5, 8))
        K = pr.Box(-3 * np.ones(n), 3 * np.ones(n)) & soak.tree(rng, n, 3, kinds=KINDS)
        x = rng.uniform(-2, 2, n)
        P = _sample(rng, n, 20000)
        inside = P[is_member(K, P, 0.0)]
        r = pr.project(K, x)
        if inside.size:
            seen += 1
            assert r.status is pr.Status.OPTIMAL, (r.status, r.nodes)
            best = float(np.min(np.linalg.norm(inside - x, axis=1)))
            assert r.distance <= best + 1e-9
    assert seen >= 10


def test_a_union_of_half_spaces_loses_its_dead_part():
    # the half-space parts of a union stay together in one member: the presolve drops the one
    # that misses the box, the member keeps the other (one atom fewer) and the same points
    n = 3
    B = pr.Box(-np.ones(n), np.ones(n))
    K = B & (pr.Halfspace(np.ones(n), -5.0) | pr.Halfspace(np.eye(n)[0], 0.5)
             | pr.Halfspace(-np.eye(n)[1], -0.8))
    (pb,) = members(K)
    res = AS._presolved(pb, default_options(), "daqp", AS.Stats())
    assert res is not None and res != "empty"
    assert res.problem().n_atoms == pb.n_atoms - 1
    P = np.random.default_rng(76).uniform(-1.2, 1.2, (20000, n))
    assert np.array_equal(pb.violation(P) <= 0, res.problem().violation(P) <= 0)


def test_a_proved_box_holds_every_point_of_the_polyhedron():
    # a rotated box (the image of a box in a metric: no axis-aligned row), empty or not: every
    # vertex an LP finds lies in the box; an unbounded polyhedron gets none
    rng = np.random.default_rng(77)
    for _ in range(30):
        n = int(rng.integers(1, 6))
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        w = rng.uniform(0.1, 2.0, n)
        c = rng.uniform(-3, 3, n)
        G = np.vstack([Q.T, -Q.T])  # the box |Qᵀ(y - c)| <= w, rotated
        h = np.concatenate([Q.T @ c + w, -(Q.T @ c) + w])
        if rng.uniform() < 0.3:  # a cut that empties it
            g = rng.normal(size=n)
            g /= np.linalg.norm(g)
            G = np.vstack([G, g])
            h = np.concatenate([h, [float(g @ c) - float(np.abs(Q @ w).sum()) - 1.0]])
        box = AS._certified_box(G, h, presolver(n)._point)
        assert box is not None
        lo, hi, sens = box
        assert sens >= 0
        for _ in range(6):
            c = rng.normal(size=n)
            res = linprog(c, A_ub=G, b_ub=h, bounds=[(None, None)] * n, method="highs")
            if res.status == 0:
                assert np.all(res.x >= lo - 1e-9) and np.all(res.x <= hi + 1e-9)
    assert AS._certified_box(np.array([[1.0, 0.0]]), np.array([1.0]), presolver(2)._point) is None


def test_the_metric_soak_tree_is_certified_through_a_proved_box():
    # 6-D tree of boxes and half-spaces in a random metric: 2 156 nodes before (a member's
    # polyhedron is empty, and in the metric no row is axis-aligned, so no box held it)
    d = json.loads((DATA / "active7_soak66_43_metric.json").read_text())
    K, x, W = pr.from_dict(d["set"]), np.array(d["x"]), np.array(d["metric"])
    _, ds, st = scip_project(K, x, metric=W, time_limit=60)
    assert st == "optimal"
    r = pr.project(K, x, metric=W)
    assert r.status is pr.Status.OPTIMAL
    assert abs(r.distance - ds) <= 1e-6 * (1 + ds), (r.distance, ds)
    assert r.nodes <= 500, r.nodes
    assert is_member(K, r.x[None], 1e-8)[0]


@pytest.mark.parametrize("metric", [False, True])
def test_a_node_with_an_empty_relaxation_is_closed_by_a_certificate(metric):
    # two half-spaces 0.1 apart inside a box, minus four boxes: the root's relaxation is empty;
    # a checked Farkas vector closes it at once (its subtree was searched without the QP
    # before: 17 nodes, and NODE_LIMIT at 20 000 in a metric, where no row is axis-aligned and
    # the proved box holds the member)
    rng = np.random.default_rng(78)
    n = 6
    a = rng.normal(size=n)
    parts = [pr.Box(-3 * np.ones(n), 3 * np.ones(n)), pr.Halfspace(a, 0.2),
             pr.Halfspace(-a, -0.2 - 0.1 * float(np.linalg.norm(a)))]
    for _ in range(4):
        c = rng.uniform(-1.5, 1.5, n)
        parts.append(pr.Complement(pr.Box(c - 0.8, c + 0.8)))
    K = pr.Intersection(*parts)
    W = None
    if metric:
        Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
        W = Q @ np.diag(rng.uniform(0.5, 5.0, n)) @ Q.T
    x = rng.uniform(-2, 2, n)
    _, d, st = scip_project(K, x, metric=W, time_limit=30)
    assert st == "infeasible"
    r = pr.project(K, x, metric=W)
    assert r.status is pr.Status.EMPTY, (r.status, r.nodes)
    assert r.nodes <= 4 and r.unknown_nodes == 0, (r.nodes, r.unknown_nodes)
