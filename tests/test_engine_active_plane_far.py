"""A point 20-130 away from a 2-D ball minus 4-8 polytopes (some unbounded, cutting the sphere).

The answer lies on the ball's sphere or on a facet near where the ray from the point enters;
every active set near it has a bound within O(1) of the optimum (1e-9 relative gap at 50-130
away), so the search hands the member to the plane's enumeration after 2 nodes. Checked
against SCIP and against the search alone (the enumeration switched off).
"""

from __future__ import annotations

import numpy as np
import pytest
from oracle import is_member, scip_project

import proxreg as pr
from proxreg.engine import active_set as AS


def fresh(K):
    K.__dict__.pop("_active_compiled", None)
    K.__dict__.pop("_frame_cache", None)
    return K


def _unit(rng, n):
    u = rng.normal(size=n)
    return u / np.linalg.norm(u)


def far_case(seed):
    rng = np.random.default_rng([seed, 3303])
    n = 2
    K = pr.Ball(np.zeros(n), 3.0)
    for _ in range(int(rng.integers(4, 9))):
        rows = int(rng.integers(2, 9))
        if rows >= 3:
            A = rng.standard_normal((rows, n))
            A /= np.linalg.norm(A, axis=1, keepdims=True)
            c = rng.normal(size=n) * 1.5
            K = K - pr.Polytope(A, rng.uniform(0.3, 1.5, rows) + A @ c)
        else:  # an unbounded polytope: one half-plane cutting the disc
            K = K - pr.Polytope(_unit(rng, n)[None, :], np.array([rng.uniform(0.5, 2.5)]))
    return K, _unit(rng, n) * rng.uniform(20, 130)


@pytest.mark.parametrize("seed", [0, 3, 7, 11, 19])
def test_far_point_on_a_ball_minus_polytopes_agrees_with_scip_and_the_search(seed, monkeypatch):
    K, x = far_case(seed)
    r = pr.project(fresh(K), x)
    y, ds, st = scip_project(K, x, time_limit=30)
    if st == "infeasible":
        assert r.status is pr.Status.EMPTY
        return
    assert st == "optimal"
    assert r.status is pr.Status.OPTIMAL, (r.status, r.nodes)
    assert abs(r.distance - ds) <= 1e-6 * (1 + ds), (r.distance, ds)
    assert is_member(K, r.x[None], 1e-7)[0]
    with monkeypatch.context() as m:
        m.setattr(AS, "_PLANE_ON", False)
        b = pr.project(fresh(K), x)
    fresh(K)
    assert b.status is pr.Status.OPTIMAL
    assert abs(r.distance - b.distance) <= 1e-9 * (1 + b.distance), (r.distance, b.distance)
