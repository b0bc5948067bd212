"""What the ninth sweep (``benchmarks/unseen.py --new11``, and ``--metric-cond`` / ``--extreme``
on the eighth sweep's kinds) found: what is still open, as strict expected failures whose
reasons give the limit, each with a small node or time limit so that it fails in seconds today
and passes when the engine closes the case; and the neighbouring cases that work, as tests.

* A ball minus a ball, the point at the hole's centre, in a rotated metric of condition 1e6
  (3-D; ``tests/data/unseen11_ball_minus_ball_metric.json``, reduced from the range rings of
  ``--new10 --metric-cond 1e6 --seed 11011``, where the whole set, a box ∩ three shells, ended
  ``TIME_LIMIT`` at 60 s, 743 nodes, bound 1.930 for SCIP's 2.0640106 in 69 ms): ``OPTIMAL`` in
  ~94 nodes and ~1 150 QPs (7–9 s; condition 1e2: 112 nodes), SCIP 0.5 s. In the Euclidean norm
  the active-set engine answers it in 1 node.
* Three discs that must stay ``d`` apart (a multi-agent safety filter: the joint positions in
  ``R^6`` outside three elliptic cylinders ``‖p_i − p_j‖ >= d``), all wanting the same point:
  the nearest configurations are every rotation of an equilateral triangle of side ``d`` (a
  circle of minimisers; the distance is exactly ``d``). ``NODE_LIMIT`` at 400 nodes with a
  relative gap of 2e-3 (the benchmark's draw with static obstacles: 1 872 nodes and 10 s, ×1e3
  7 040 nodes and 56 s, +1e3 and ×1e-3 ``TIME_LIMIT`` at 60 s); SCIP out of time at 5 s too.
  Jittered by 1e-3 (one minimiser), or two agents (a circle of minimisers in ``R^4``, one
  cylinder): 1–2 nodes.
* The same in 2-D: a box minus a ball centred at its corner, the point at that corner, in a
  metric of condition 1e6 (``--new11 --metric-cond 1e6 --seed 11031``): 397 nodes, 2.6–3.0 s;
  SCIP 63 ms. (Euclidean: 1–2 nodes, exact.)
* The probability simplex (``y >= 0``, ``Σy = 1`` as two rows) minus forbidden mixtures (balls),
  6-D, the point in one, in a metric of condition 1e6: 2 549 nodes, 8 000 QPs, 14–19 s (SCIP
  3 s, with a distance 1 % above proxreg's checked member: SCIP is no reference there).
* A trust region ∩ rows (a ball ∩ a polytope) minus a ball, a box and an ellipsoid, 3-D, a short
  step into an obstacle, in a metric of condition 1e6: 1 098 nodes, 4 000 QPs, 14 s
  (``TIME_LIMIT`` at the benchmark's 20 s); SCIP out of time at 3 s.
* A field-of-view cone (a tilted second-order cone as a ``CvxpySet``) ∩ a box minus two
  occluders, the point beside the cone, in a metric of condition 1e6: ``UNKNOWN`` after 6 nodes
  with a relative gap of 2.7e-4 (1.4e-5 on later calls; with ``backend="clarabel"`` or
  ``abs_gap=1e-6`` too;
  ``rel_gap=1e-3`` certifies it: the first call's gap is 2.7e-4, later calls on the same leaf
  reuse its cuts); Euclidean: ``OPTIMAL`` in 3 nodes.
"""

from __future__ import annotations

import json
import sys
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import oracle  # noqa: E402
import unseen  # noqa: E402

import proxreg as pr  # noqa: E402

DATA = Path(__file__).resolve().parent / "data"


def _load(name):
    d = json.loads((DATA / name).read_text())
    return pr.from_dict(d["K"]), np.asarray(d["x"], float), np.asarray(d["metric"], float), d


def _w_norm(W, v):
    return float(np.sqrt(v @ W @ v))


def test_ball_minus_ball_in_a_metric_data_is_scip_s_case():
    """The reproducer as stored: the point is the hole's centre, SCIP's distance is that of a
    member (checked independently) and no sampled member is nearer."""
    K, x, W, d = _load("unseen11_ball_minus_ball_metric.json")
    hole = next(s.set for s in K.sets if isinstance(s, pr.Complement))
    assert np.array_equal(hole.center, x)
    assert np.linalg.cond(W) == pytest.approx(1e6, rel=1e-6)
    ub, _ = oracle.brute_force_point(K, x, np.random.default_rng(0), 2000, W)
    assert ub is not None and _w_norm(W, ub - x) >= d["scip_distance"] * (1 - 1e-9)


@pytest.mark.xfail(strict=True, reason="a ball minus a ball, the point at the hole's centre, in "
                   "a metric of condition 1e6 (3-D): ~94 nodes and ~1 150 QPs, 7-9 s; SCIP 0.5 s")
def test_ball_minus_ball_in_a_metric_closes_within_20_nodes():
    K, x, W, d = _load("unseen11_ball_minus_ball_metric.json")
    r = pr.project(K, x, metric=W, max_nodes=20, time_limit=10)
    assert r.status is pr.Status.OPTIMAL, r
    assert oracle.is_member(K, r.x[None], 2 * r.feas_tol + 1e-9)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, ds, st = oracle.scip_project(K, x, metric=W, time_limit=20, gap=1e-9, ub_point=r.x)
    assert st in ("optimal", "gaplimit")
    assert abs(r.distance - ds) <= 1e-6 * ds + 1e-7


def _agents(N, d):
    return unseen.agents_apart(N, d)


def test_two_agents_at_one_point_move_apart_by_half_the_separation_each():
    """Two agents at one point: each moves ``d/2`` (a circle of minimisers), distance ``d/√2``."""
    d = 0.45
    K = _agents(2, d)
    for x in (np.zeros(4), np.tile([0.3, -1.2], 2)):
        r = pr.project(K, x, max_nodes=200)
        assert r.status is pr.Status.OPTIMAL, r
        assert abs(r.distance - d / np.sqrt(2)) <= 1e-9
        p1, p2 = r.x[:2], r.x[2:]
        assert np.linalg.norm(p1 - p2) >= d - 2 * r.feas_tol


def test_three_agents_jittered_are_certified_no_farther_than_the_triangle():
    d = 0.45
    K = _agents(3, d)
    x = np.random.default_rng(1).normal(size=6) * 1e-3
    r = pr.project(K, x, max_nodes=200)
    assert r.status is pr.Status.OPTIMAL, r
    assert oracle.is_member(K, r.x[None], 2 * r.feas_tol + 1e-12)[0]
    # an equilateral triangle of side d around the agents' mean is a member at most d away
    m = x.reshape(3, 2).mean(axis=0)
    ang = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
    tri = (m + d / np.sqrt(3) * np.c_[np.cos(ang), np.sin(ang)]).ravel()
    assert oracle.is_member(K, tri[None], 1e-12)[0]
    assert r.distance <= np.linalg.norm(tri - x) + 1e-12


@pytest.mark.xfail(strict=True, reason="three agents at one point (a circle of minimisers, "
                   "distance exactly d): NODE_LIMIT at 400 nodes, relative gap 2e-3")
def test_three_agents_at_one_point_are_certified_at_the_separation():
    d = 0.45
    K = _agents(3, d)
    r = pr.project(K, np.zeros(6), max_nodes=200, time_limit=10)
    assert r.status is pr.Status.OPTIMAL, r
    assert abs(r.distance - d) <= 1e-9


def _certified_member_no_farther_than_sampled(K, x, W, r):
    assert r.status is pr.Status.OPTIMAL, r
    assert oracle.is_member(K, r.x[None], 2 * r.feas_tol + 1e-12)[0]
    ub, _ = oracle.brute_force_point(K, x, np.random.default_rng(0), 1000, W)
    if ub is not None:
        assert r.distance <= _w_norm(W, ub - x) * (1 + 1e-6) + 1e-12


@pytest.mark.xfail(strict=True, reason="a box minus a ball centred at its corner, the point at "
                   "the corner, metric of condition 1e6 (2-D): 397 nodes, ~3 s; SCIP 63 ms")
def test_corner_hole_in_a_metric_closes_within_60_nodes():
    K, x, W, _ = _load("unseen11_corner_hole_metric.json")
    r = pr.project(K, x, metric=W, max_nodes=60, time_limit=10)
    _certified_member_no_farther_than_sampled(K, x, W, r)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, ds, st = oracle.scip_project(K, x, metric=W, time_limit=20, gap=1e-9, ub_point=r.x)
    assert st in ("optimal", "gaplimit")
    assert abs(r.distance - ds) <= 1e-6 * ds + 1e-9


@pytest.mark.xfail(strict=True, reason="the probability simplex minus balls, 6-D, metric of "
                   "condition 1e6: 2 549 nodes, 14-19 s")
def test_simplex_minus_balls_in_a_metric_closes_within_300_nodes():
    K, x, W, _ = _load("unseen11_simplex_metric.json")
    r = pr.project(K, x, metric=W, max_nodes=300, time_limit=10)
    _certified_member_no_farther_than_sampled(K, x, W, r)


@pytest.mark.xfail(strict=True, reason="a ball ∩ polytope minus a ball, a box and an ellipsoid, "
                   "3-D, metric of condition 1e6: 1 098 nodes, 14 s")
def test_trust_region_rows_minus_obstacles_in_a_metric_closes_within_150_nodes():
    K, x, W, _ = _load("unseen11_trust_rows_metric.json")
    r = pr.project(K, x, metric=W, max_nodes=150, time_limit=10)
    _certified_member_no_farther_than_sampled(K, x, W, r)


def _view_cone_case():
    d = json.loads((DATA / "unseen11_view_cone_metric.json").read_text())
    kind = "field-of-view cone (CvxpySet) − occluders"
    rng = np.random.default_rng([d["seed"], zlib.crc32(kind.encode())])
    place, K, x, twin = unseen.k11_view_cone(rng, 3)[2]
    assert place == "beside the cone" and np.array_equal(x, d["x"])
    return K, x, np.asarray(d["metric"], float), twin


def test_view_cone_in_a_metric_is_certified_at_a_loose_gap():
    """The neighbour that works: the same call with ``rel_gap=1e-3`` is certified, its point in
    the cone's oracle twin (``‖P(y − p)‖² <= s²(a·(y − p))²``, ``a·(y − p) >= 0``)."""
    K, x, W, twin = _view_cone_case()
    r = pr.project(K, x, metric=W, rel_gap=1e-3)
    assert r.status is pr.Status.OPTIMAL, r
    assert oracle.is_member(twin, r.x[None], 1e-7)[0]
    iq = twin._iq
    assert r.x @ iq.Q @ r.x + iq.q @ r.x + iq.c <= 1e-7


@pytest.mark.xfail(strict=True, reason="a CvxpySet cone ∩ box minus occluders in a metric of "
                   "condition 1e6: UNKNOWN after 6 nodes at a relative gap of 2.7e-4")
def test_view_cone_in_a_metric_is_certified_at_the_default_gap():
    K, x, W, _ = _view_cone_case()
    r = pr.project(K, x, metric=W, time_limit=20)
    assert r.status is pr.Status.OPTIMAL, r
