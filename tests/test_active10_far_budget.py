"""The folded search of balls in a metric is bounded by nodes, not by the machine's clock.

``active_set.solve_far_balls`` searches the polyhedral rest of a tree whose balls are folded to
their truth values. Its budget is a share of ``max_nodes``; only the call's own ``time_limit``
(a limit the user set) stops it on time. So on a machine slow enough that the call takes
minutes it takes the same path, nodes and answer as on an idle one, and a call whose own time
runs out in it ends ``TIME_LIMIT`` with an honest bound (checked here against SCIP).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from oracle import is_member, scip_project

import proxreg as pr
from proxreg.engine import active_set as AS


def metric(rng, n, cond):
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return (Q * np.geomspace(1.0 / cond, 1.0, n)) @ Q.T


def ball_minus_boxes(rng, n, k, half=0.35, R=3.0):
    x = rng.uniform(-0.05, 0.05, n)
    K = pr.Ball(np.zeros(n), R)
    for _ in range(k):
        c = x + rng.uniform(-0.6, 0.6, n) * half
        w = half * rng.uniform(0.7, 1.3, n)
        K = K - pr.Box(np.minimum(c - w, x - 0.01), np.maximum(c + w, x + 0.01))
    return K, x


class SlowClock:
    """``time.perf_counter`` of a machine where every reading is ``step`` seconds after the last."""

    def __init__(self, step):
        self.t = itertools.count()
        self.step = step

    def __call__(self):
        return 1e4 + self.step * next(self.t)


@pytest.mark.parametrize("n,k,seed", [(6, 20, 0), (8, 30, 1)])
def test_same_path_on_a_slow_machine(n, k, seed, monkeypatch):
    rng = np.random.default_rng(10100 + seed)
    K, x = ball_minus_boxes(rng, n, k)
    W = metric(rng, n, 10.0)
    fast = pr.project(K, x, metric=W, time_limit=None)
    assert fast.status is pr.Status.OPTIMAL and (fast.stats or {}).get("far_balls") == 1
    with monkeypatch.context() as m:  # every clock reading 2 s later: minutes
        m.setattr(AS.time, "perf_counter", SlowClock(2.0))
        K2, x2 = ball_minus_boxes(np.random.default_rng(10100 + seed), n, k)
        slow = pr.project(K2, x2, metric=W, time_limit=None)
    assert slow.status is pr.Status.OPTIMAL and (slow.stats or {}).get("far_balls") == 1
    assert slow.nodes == fast.nodes and slow.qp_solves == fast.qp_solves
    assert np.array_equal(slow.x, fast.x)
    assert slow.solve_time > 20.0  # the clock did run slow (the old window was 10 s)


def test_own_time_limit_in_the_folded_search_is_honest(monkeypatch):
    rng = np.random.default_rng(10202)
    n, k = 5, 8
    K, x = ball_minus_boxes(rng, n, k)
    W = metric(rng, n, 100.0)
    _, ds, st = scip_project(K, x, metric=W, time_limit=60)
    assert st == "optimal"
    ref = pr.project(K, x, metric=W)
    assert ref.status is pr.Status.OPTIMAL and ref.distance == pytest.approx(ds, rel=1e-6)
    seen = []
    for step in (0.01, 0.05, 0.5, 2.0):
        with monkeypatch.context() as m:
            m.setattr(AS.time, "perf_counter", SlowClock(step))
            r = pr.project(K, x, metric=W, time_limit=5.0)
        seen.append(r.status)
        # never above the true distance (SCIP's, to its tolerance; the certified one exactly)
        assert r.lower_bound <= ds * (1 + 1e-6) and r.lower_bound <= ref.distance
        if r.status is pr.Status.OPTIMAL:
            assert r.distance == pytest.approx(ds, rel=1e-6)
        else:
            assert r.status is pr.Status.TIME_LIMIT
        if np.all(np.isfinite(r.x)):
            assert is_member(K, r.x[None], 1e-8)[0]
            assert r.distance >= r.lower_bound
    assert pr.Status.TIME_LIMIT in seen  # the limit did bind in the folded search
