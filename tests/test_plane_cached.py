"""One 2-D set, many points: the plane's enumeration with its crossings computed once per set.

The crossings of two boundaries (line-line, line-circle, circle-circle) do not depend on the
point, so the active-set engine computes them at a set's first 2-D projection and only
translates them afterwards, and it enumerates before any node of the search. Every later
point of the same set object must get the answer of the search alone (the enumeration switched
off, an independent path), on sets whose answers lie on crossings, on single boundaries, at a
circle's centre, and shifted far from the origin; a few are checked against SCIP as well.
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


def plane_set(seed, shift=0.0, scale=1.0):
    rng = np.random.default_rng([seed, 9101])
    c0 = np.full(2, shift)
    K = pr.Box(c0 - 2 * scale, c0 + 2 * scale)
    holes = []
    for _ in range(int(rng.integers(2, 9))):
        cen = c0 + scale * rng.uniform(-1.5, 1.5, 2)
        if rng.random() < 0.6:
            holes.append(pr.Ball(cen, scale * rng.uniform(0.2, 0.9)))
        else:
            w = scale * rng.uniform(0.1, 0.7, 2)
            holes.append(pr.Box(cen - w, cen + w))
    if seed % 2:
        H = holes[0]
        for h in holes[1:]:
            H = H | h
        K = K - H
    else:
        for h in holes:
            K = K - h
    pts = c0 + scale * rng.uniform(-2.3, 2.3, (12, 2))
    # a point at a hole's centre: every point of its circle is as near
    balls = [h for h in holes if isinstance(h, pr.Ball)]
    if balls:
        pts[0] = np.asarray(balls[0].center, dtype=float)
    return K, pts


def _search_alone(K, x, monkeypatch):
    with monkeypatch.context() as m:
        m.setattr(AS, "_PLANE_ON", False)
        return pr.project(fresh(K), x)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("shift,scale", [(0.0, 1.0), (1e3, 1.0), (0.0, 1e-3), (1e3, 1e3)])
def test_one_set_many_points_agree_with_the_search_alone(seed, shift, scale, monkeypatch):
    K, pts = plane_set(seed, shift, scale)
    fresh(K)
    first = [pr.project(K, x) for x in pts]  # the crossings are computed at the first point
    again = [pr.project(K, x) for x in pts[::-1]][::-1]  # ... and reused, in another order
    for x, r, r2 in zip(pts, first, again, strict=True):
        b = _search_alone(K, x, monkeypatch)
        assert b.status is pr.Status.OPTIMAL
        for got in (r, r2):
            assert got.status is pr.Status.OPTIMAL, (got.status, got.nodes)
            tol = 1e-9 * (1 + b.distance) + 1e-12 * (abs(shift) + scale)
            assert abs(got.distance - b.distance) <= tol, (x, got.distance, b.distance)
            assert got.lower_bound <= b.distance + tol
            assert is_member(K, got.x[None], 1e-7 * scale)[0]
    fresh(K)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cached_crossings_agree_with_scip(seed):
    K, pts = plane_set(seed)
    fresh(K)
    for x in pts[1:5]:  # not the centre point: SCIP's spatial branching takes long on it
        r = pr.project(K, x)
        y, ds, st = scip_project(K, x, time_limit=30)
        assert st == "optimal"
        assert r.status is pr.Status.OPTIMAL
        assert abs(r.distance - ds) <= 1e-6 * (1 + ds), (x, r.distance, ds)
