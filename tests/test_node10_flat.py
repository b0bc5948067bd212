"""General engine: curved leaves that hold on the whole incumbent ball are dropped from the
node problems of their piece (which then takes the direct polyhedral path).

Every point that can beat the incumbent lies in the ball ``‖y - x‖_W < d``; a ball or ellipsoid
leaf containing that ball cannot be active at such a point, so the node problems without it are
relaxations whose answers closer than the incumbent are members of the leaf. Checked: the same
certified distances as the search that keeps the leaves, and SCIP's; the lower bound below the
distance; the leaves kept where their boundary is within reach of the answer.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

import proxreg as pr
from proxreg.engine import search as S

sys.path.insert(0, os.path.dirname(__file__))

from oracle import random_spd, rotated_spd, scip_project  # noqa: E402


def _cluster(seed: int, outer_radius: float):
    """A ball (odd seeds) or an ellipsoid (even) of size ``outer_radius`` minus 3–5 rotated
    ellipsoids and balls around the point, sometimes minus a box around it."""
    rng = np.random.default_rng(seed)
    n = 2 + seed % 3
    x = rng.uniform(-0.3, 0.3, n)
    if seed % 2:
        K = pr.Ball(rng.uniform(-0.3, 0.3, n), outer_radius)
    else:  # semi-axes outer_radius … 1.3 outer_radius
        K = pr.Ellipsoid(rng.uniform(-0.3, 0.3, n),
                         rotated_spd(rng, n, outer_radius, 1.3 * outer_radius))
    for i in range(int(rng.integers(3, 6))):
        u = rng.standard_normal(n)
        u /= np.linalg.norm(u)
        c = x + (0.0 if i == 0 else rng.uniform(0.1, 0.5)) * u
        K = K - (pr.Ball(c, rng.uniform(0.3, 0.8)) if i % 2
                 else pr.Ellipsoid(c, rotated_spd(rng, n, 0.25, 0.8)))
    if seed % 3 == 0:
        K = K - pr.Box(x - rng.uniform(0.05, 0.3, n), x + rng.uniform(0.05, 0.3, n))
    W = random_spd(rng, n, 0.5, 2.0) if seed % 4 == 1 else None
    return K, x, W


def _run(monkeypatch, cases, flat: bool):
    seen = []
    orig = S.Search._flat

    def spy(self, k):
        out = orig(self, k) if flat else False
        if out:
            seen.append(k)
        return out

    monkeypatch.setattr(S.Search, "_flat", spy)
    res = [pr.project(K, x, metric=W) for K, x, W in cases]
    monkeypatch.setattr(S.Search, "_flat", orig)
    return res, len(seen)


@pytest.mark.parametrize("seeds", [(10351, 10353, 10358, 10360, 10361, 10369, 10372)])
def test_dropping_inactive_curved_leaves_keeps_the_answers(monkeypatch, seeds):
    cases = [_cluster(s, 3.0) for s in seeds]
    on, used = _run(monkeypatch, cases, True)
    off, _ = _run(monkeypatch, cases, False)
    assert used >= len(cases)  # the leaves were dropped in every search
    for a, b in zip(on, off, strict=True):
        assert a.status is b.status is pr.Status.OPTIMAL
        assert abs(a.distance - b.distance) <= 1e-7 * max(1.0, b.distance)
        assert a.lower_bound <= b.distance * (1 + 1e-9) and b.lower_bound <= a.distance * (1 + 1e-9)
    assert sum(a.nodes for a in on) < sum(b.nodes for b in off)


def test_dropping_inactive_curved_leaves_against_scip(monkeypatch):
    cases = [_cluster(s, 3.0) for s in (10353, 10360, 10369)]  # (2-D and 3-D: SCIP is quick)
    res, used = _run(monkeypatch, cases, True)
    assert used >= 3
    for (K, x, W), r in zip(cases, res, strict=True):
        _, ds, ss = scip_project(K, x, metric=W, time_limit=120.0, gap=1e-7)
        assert r.status is pr.Status.OPTIMAL and ss in ("optimal", "gaplimit")
        assert abs(r.distance - ds) <= 1e-6 * max(1.0, ds)
        assert r.lower_bound <= ds * (1 + 1e-6) + 1e-9


def test_leaves_within_reach_are_kept(monkeypatch):
    """An outer ball or ellipsoid whose boundary the answer may touch (size 0.6 around a
    cluster of holes of 0.3–0.8): the answer is SCIP's and a member of the set."""
    cases = [_cluster(s, 0.6) for s in (10371, 10372, 10373)]
    res, _ = _run(monkeypatch, cases, True)
    for (K, x, W), r in zip(cases, res, strict=True):
        assert r.status in (pr.Status.OPTIMAL, pr.Status.EMPTY)
        if r.status is pr.Status.OPTIMAL:
            _, ds, ss = scip_project(K, x, metric=W, time_limit=120.0, gap=1e-7)
            assert ss in ("optimal", "gaplimit")
            assert abs(r.distance - ds) <= 1e-6 * max(1.0, ds)
            assert K.violation(r.x.reshape(1, -1))[0] <= 1e-7
