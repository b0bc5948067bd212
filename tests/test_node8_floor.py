"""General engine: the single-hole floor (``ReverseBounds.floor``), its bisection vectorised.

``min ½‖y - x‖²_W  s.t.  g(y) >= 0`` for one hole is solved through its exact Lagrangian dual:
a bisection on the multiplier, now 31 points of the bracket per array evaluation instead of one.
Held against the scalar bisection written out here (the same bound to rounding, the same
boundary points) and against the boundary itself, sampled densely: the bound never exceeds the
distance to a sampled boundary point and comes within the sampling's resolution of the nearest.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

import proxreg as pr
from proxreg.engine.oracle import Metric
from proxreg.engine.reverse import ReverseBounds
from proxreg.normal_form import normal_form

sys.path.insert(0, os.path.dirname(__file__))

from oracle import random_spd, rotated_spd  # noqa: E402


def _scalar_floor(rc, metric):
    """The floor by one-point bisection (as the engine computed it before), bound only."""
    x = metric.x
    S = np.eye(x.size) if metric.identity else np.linalg.cholesky(metric.Winv)
    Qt = S.T @ rc.Q @ S
    qt = S.T @ rc.gradient(x)
    ct = float(rc.value(x.reshape(1, -1))[0])
    if ct >= 0:
        return 0.0
    w, U = np.linalg.eigh(0.5 * (Qt + Qt.T))
    p = U.T @ qt
    mu_max = 1.0 / (2.0 * float(w.max()))

    def g(mu):
        u = mu * p / (1.0 - 2.0 * mu * w)
        return float(np.sum(w * u * u) + p @ u + ct)

    lo, hi = 0.0, mu_max
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if g(mid) < 0:
            lo = mid
        else:
            hi = mid
    u = lo * p / (1.0 - 2.0 * lo * w)
    q = 0.5 * u @ u - lo * (np.sum(w * u * u) + p @ u + ct)
    return math.sqrt(2.0 * max(q, 0.0))


def _cases(seed):
    rng = np.random.default_rng(seed)
    out = []
    for n in (2, 3, 5, 8):
        for _ in range(6):
            c = rng.normal(size=n) * 0.3
            hole = (pr.Ellipsoid(c, rotated_spd(rng, n, 0.1, 2.0)) if rng.random() < 0.7
                    else pr.Ball(c, rng.uniform(0.2, 2.0)))
            K = pr.Box(-5 * np.ones(n), 5 * np.ones(n)) - hole
            x = c + rng.normal(size=n) * rng.choice([0.01, 0.2, 0.6])
            W = None if rng.random() < 0.5 else random_spd(rng, n, 0.3, 3.0)
            out.append((K, x, W))
    return out


@pytest.mark.parametrize("seed", [821, 822])
def test_the_vectorised_floor_is_the_scalar_bisection(seed):
    inside = 0
    for K, x, W in _cases(seed):
        piece = [pc for pc in normal_form(K) if pc.reverse][0]
        m = Metric(x, W)
        rb = ReverseBounds([piece], m, None)
        for rc in piece.reverse:
            d, pts = rb.floor(rc)
            ref = _scalar_floor(rc, m)
            assert abs(d - ref) <= 1e-9 * (1.0 + ref), (d, ref)
            if ref > 0:
                inside += 1
                assert pts, "a boundary point for a point inside the hole"
                for y in pts:
                    assert abs(float(rc.value(y.reshape(1, -1))[0])) <= 1e-7 * rc.scale ** 2
                    assert m.dist(y) >= d * (1 - 1e-9)
                assert m.dist(pts[0]) <= d * (1 + 1e-6) + 1e-12
    assert inside >= 10


def test_the_floor_is_below_every_sampled_boundary_point_and_near_the_nearest():
    rng = np.random.default_rng(823)
    for _ in range(20):
        S = rotated_spd(rng, 2, 0.2, 1.5)
        c = rng.normal(size=2) * 0.2
        K = pr.Box(-5 * np.ones(2), 5 * np.ones(2)) - pr.Ellipsoid(c, S)
        x = c + rng.normal(size=2) * 0.1
        piece = [pc for pc in normal_form(K) if pc.reverse][0]
        m = Metric(x, None)
        d, _ = ReverseBounds([piece], m, None).floor(piece.reverse[0])
        # the boundary: c + L⁻¹(cos t, sin t) with S = LᵀL
        L = np.linalg.cholesky(S).T
        t = np.linspace(0, 2 * np.pi, 200001)
        B = c + np.linalg.solve(L, np.vstack([np.cos(t), np.sin(t)])).T
        dist = np.linalg.norm(B - x, axis=1)
        assert d <= dist.min() * (1 + 1e-12)
        assert d >= dist.min() * (1 - 1e-6)
