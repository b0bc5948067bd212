"""Balls minus boxes in high dimension: closed-form face children, unions distributed.

A box hole's children in the active-set engine's branch and bound over boxes (``_run_mixed``)
each lie beyond one face of the hole; within an inner ball, each is bounded by the closed-form
distance to the ball cut by that face (and closed outright when that nearest point is a member).
A root intersection holding one union of pieces is distributed over the union, so each member
(a ball minus boxes, ...) takes its own path. Checked here: the closed form against cvxpy
(Clarabel) on random balls, faces and points; a ball minus one box in 20-200-D against the
face-by-face enumeration by cvxpy (and SCIP at 6-D); unions of balls minus boxes against SCIP
and against the enumeration; the distributed formula against the original on sampled points.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from oracle import fresh_set as fresh
from oracle import is_member, scip_project

import proxreg as pr
from proxreg.engine import active_set as AS
from proxreg.engine import tree
from proxreg.engine.tree import compile_set


def ball_face_dist(c, r, j, t, up, x):
    """``min ‖y - x‖`` over the ball ``B(c, r)`` ∩ ``{y_j <= t}`` (or ``>= t``), by Clarabel."""
    y = cp.Variable(x.size)
    cons = [cp.sum_squares(y - c) <= r * r, (y[j] <= t) if up else (y[j] >= t)]
    pb = cp.Problem(cp.Minimize(cp.sum_squares(y - x)), cons)
    pb.solve(solver=cp.CLARABEL)
    if pb.status in ("infeasible", "infeasible_inaccurate"):
        return np.inf
    assert pb.status == "optimal", pb.status
    return float(np.sqrt(max(pb.value, 0.0)))


def test_face_ball_closed_form_matches_clarabel():
    rng = np.random.default_rng(8001)
    checked = empty = 0
    for _ in range(120):
        n = int(rng.integers(2, 9))
        m = int(rng.integers(1, 4))
        C = rng.normal(size=(m, n))
        R = rng.uniform(0.3, 2.0, m)
        x = rng.normal(size=n) * rng.choice([0.5, 2.0, 6.0])
        j = int(rng.integers(n))
        up = bool(rng.integers(2))
        t = float(C[0, j] + rng.uniform(-2.5, 2.5))
        fb, fp = AS._face_ball(x, C, R, j, t, up)
        for s in range(m):
            ref = ball_face_dist(C[s], R[s], j, t, up, x)
            if not np.isfinite(ref):
                assert fb[s] == np.inf or fb[s] <= 1e-6  # never a finite bound above nothing
                empty += fb[s] == np.inf
                continue
            assert fb[s] <= ref + 1e-7 * (1 + ref)  # a lower bound (Clarabel's accuracy)
            assert fb[s] >= ref - 1e-6 * (1 + ref)  # and tight
            y = fp[s]
            assert y is not None
            assert np.linalg.norm(y - C[s]) <= R[s] * (1 + 1e-12)
            assert (y[j] <= t) if up else (y[j] >= t)
            assert abs(np.linalg.norm(y - x) - ref) <= 1e-6 * (1 + ref)
            checked += 1
    assert checked > 150 and empty > 0


def test_face_ball_empty_only_when_disjoint():
    """``inf`` exactly when the ball lies strictly beyond the hyperplane."""
    C = np.zeros((1, 3))
    R = np.array([1.0])
    x = np.array([5.0, 0.0, 0.0])
    assert AS._face_ball(x, C, R, 0, 1.5, False)[0][0] == np.inf   # y_0 >= 1.5: disjoint
    assert AS._face_ball(x, C, R, 0, -1.5, True)[0][0] == np.inf   # y_0 <= -1.5: disjoint
    b, p = AS._face_ball(x, C, R, 0, 1.0, False)                   # tangent: the point e_0
    assert abs(b[0] - 4.0) <= 1e-12 and np.allclose(p[0], [1.0, 0, 0])


def sphere_point_in_box(n, rng):
    """The unit ball minus the box ``[-w, w]^n`` (``w = 1.5/√n``), ``x`` 5 away along ≈ 1."""
    w = 1.5 / np.sqrt(n)
    d = np.ones(n) + rng.uniform(-0.2, 0.2, n)
    x = 5.0 * d / np.linalg.norm(d)
    K = pr.Ball(np.zeros(n), 1.0) - pr.Box(-w * np.ones(n), w * np.ones(n))
    return K, x, w


def enumerate_faces(c, r, lo, hi, x):
    """``dist(x, B(c, r) minus the open box [lo, hi])``: the best face, each by Clarabel."""
    best = np.inf
    for j in range(x.size):
        best = min(best, ball_face_dist(c, r, j, lo[j], True, x),
                   ball_face_dist(c, r, j, hi[j], False, x))
    return best


@pytest.mark.parametrize("n", [20, 60])
def test_ball_minus_box_sphere_point_in_box(n):
    rng = np.random.default_rng([8002, n])
    K, x, w = sphere_point_in_box(n, rng)
    assert np.all(np.abs(x / np.linalg.norm(x)) < w)  # the sphere's nearest point is in the box
    r = pr.project(K, x)
    ref = enumerate_faces(np.zeros(n), 1.0, -w * np.ones(n), w * np.ones(n), x)
    assert r.status == pr.Status.OPTIMAL
    assert abs(r.distance - ref) <= 1e-6 * ref
    assert r.lower_bound <= ref + 1e-6 * ref
    assert is_member(K, r.x[None])[0]
    assert r.nodes <= 60  # was 6n + 18: every face child searched


@pytest.mark.parametrize("n", [100, 200])
def test_ball_minus_box_high_dim_closed_form(n):
    """100-200-D: the answer exits the face of the largest coordinate (checked face by face
    with the closed form of the ball's section, evaluated here in full precision)."""
    rng = np.random.default_rng([8003, n])
    K, x, w = sphere_point_in_box(n, rng)
    r = pr.project(K, x, time_limit=30)
    assert r.status == pr.Status.OPTIMAL
    # every face y_j >= w: the section's nearest point (the answer lies on the hyperplane)
    best = np.inf
    for j in range(n):
        xp = x.copy()
        xp[j] = w
        cp_ = np.zeros(n)
        cp_[j] = w
        rp = np.sqrt(1 - w * w)
        v = xp - cp_
        d = np.sqrt((x[j] - w) ** 2 + max(np.linalg.norm(v) - rp, 0.0) ** 2)
        best = min(best, d)
    assert abs(r.distance - best) <= 1e-9 * best
    assert is_member(K, r.x[None])[0]
    assert r.nodes <= 60


def union_balls_minus_boxes(rng, n, k=5, holes=3, far=5.0, half=0.3):
    """``k`` disjoint unit balls minus ``holes`` boxes (half-width ``half``) around some of them;
    ``x`` at ``far`` from ball 0's sphere, along a direction of near-equal coordinates."""
    C = np.zeros((k, n))
    for i in range(1, k):
        C[i] = C[i - 1] + 0.0
        C[i, i % n] += 3.0
    C += rng.normal(size=(k, n)) * 0.1
    U = pr.Union(*[pr.Ball(C[i], 1.0) for i in range(k)])
    K = U
    boxes = []
    for i in range(holes):
        c = C[i] + rng.normal(size=n) * 0.01
        b = pr.Box(c - half, c + half)
        boxes.append(b)
        K = K - b
    d = rng.choice([-1.0, 1.0], n) * rng.uniform(0.9, 1.1, n)
    x = C[0] + (1.0 + far) * d / np.linalg.norm(d)
    return K, x, C, boxes


@pytest.mark.parametrize("n,seed", [(3, 1), (4, 2), (6, 3)])
def test_union_of_balls_minus_boxes_vs_scip(n, seed):
    rng = np.random.default_rng([8004, seed])
    K, x, C, boxes = union_balls_minus_boxes(rng, n, far=float(rng.uniform(0.5, 3.0)))
    r = pr.project(K, x)
    y, d, st = scip_project(K, x, time_limit=30)
    assert st == "optimal"
    assert r.status == pr.Status.OPTIMAL
    assert abs(r.distance - d) <= 1e-6 * (1 + d)
    assert is_member(K, r.x[None])[0]


@pytest.mark.parametrize("n", [30, 200])
def test_union_of_balls_minus_boxes_far_high_dim(n):
    """Far from the union, the nearest sphere point inside its box: the answer is a face point
    (was: TIME_LIMIT at 200-D after 12 000 nodes of the general search)."""
    rng = np.random.default_rng([8005, n])
    K, x, C, boxes = union_balls_minus_boxes(rng, n)
    u = (x - C[0]) / np.linalg.norm(x - C[0])
    assert np.all(boxes[0].lo < C[0] + u) and np.all(C[0] + u < boxes[0].hi)  # in the box
    r = pr.project(K, x, time_limit=30)
    assert r.status == pr.Status.OPTIMAL
    assert is_member(K, r.x[None])[0]
    # each ball meets only its own box: its part of K is that ball minus that box
    for i, b in enumerate(boxes):
        assert all(np.any(b.hi < C[k] - 1.0) or np.any(b.lo > C[k] + 1.0)
                   for k in range(C.shape[0]) if k != i)
    if n <= 30:  # the face enumeration (Clarabel) of every ball
        ref = min(enumerate_faces(C[i], 1.0, boxes[i].lo, boxes[i].hi, x) if i < len(boxes)
                  else max(np.linalg.norm(x - C[i]) - 1.0, 0.0) for i in range(C.shape[0]))
        assert abs(r.distance - ref) <= 1e-6 * ref
    else:  # a lower bound of every member: its ball; ball 0's member is the nearest one
        assert r.distance >= np.linalg.norm(x - C[0]) - 1.0
        assert r.distance <= min(np.linalg.norm(x - C[i]) - 1.0 for i in range(1, C.shape[0]))
    assert r.nodes <= 200


def test_distributed_formula_is_the_set(monkeypatch):
    """The distributed members hold exactly the points of the original formula (the sets are
    compiled without the compiler's own split of the root, which takes these small ones)."""
    monkeypatch.setattr(tree, "_DIST_MAX", 1)
    rng = np.random.default_rng(8006)
    done = inside = 0
    for _ in range(30):
        n = int(rng.integers(2, 5))
        k = int(rng.integers(2, 5))
        pieces = []
        for _ in range(k):
            c = rng.uniform(-1, 1, n)
            pieces.append(pr.Ball(c, float(rng.uniform(0.3, 1.0))) if rng.integers(2)
                          else pr.Box(c - rng.uniform(0.2, 0.8, n), c + rng.uniform(0.2, 0.8, n)))
        K = pr.Union(*pieces)
        for _ in range(int(rng.integers(1, 4))):
            c = rng.uniform(-1, 1, n)
            K = K - (pr.Box(c - 0.3, c + 0.3) if rng.integers(2) else pr.Ball(c, 0.4))
        if rng.integers(2):
            K = K & pr.Halfspace(rng.normal(size=n), 0.3)
        pb = compile_set(fresh(K)).problem()
        dist = AS._distributed(pb)
        if dist is None:
            continue
        done += 1
        subs = [AS._dist_member(pb, dist, i) for i in range(len(dist["ks"]))]
        assert len(subs) >= 2 and all(q is not None for q in subs)
        P = rng.uniform(-1.5, 1.5, (4000, n))
        a = pb.evaluate(pb.violations(P)) <= 0.0
        b = np.zeros(P.shape[0], dtype=bool)
        for q in subs:
            b |= q.evaluate(q.violations(P)) <= 0.0
        assert np.array_equal(a, b)
        inside += int(a.sum())
    assert done >= 15 and inside >= 1000


def test_box_complements_are_not_distributed():
    """A box minus boxes keeps its form (the face-by-face paths), nothing is distributed."""
    n = 4
    K = pr.Box(-np.ones(n), np.ones(n)) - pr.Box(-0.2 * np.ones(n), 0.3 * np.ones(n)) - pr.Box(
        0.1 * np.ones(n), 0.6 * np.ones(n))
    assert AS._distributed(compile_set(fresh(K)).problem()) is None
