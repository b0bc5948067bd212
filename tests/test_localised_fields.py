"""A set whose normal form is huge, with curved holes (capped cylinders, ellipsoid ∩ polytope
holes in a room), is projected restricted to a ball around the point.

The oracles: the same set through its full normal form (the localisation switched off), SCIP,
and members sampled around the point; every answer is also checked for membership in ``K``
itself and its lower bound against the oracle's distance.
"""

from __future__ import annotations

import importlib
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import oracle  # noqa: E402

import proxreg as pr  # noqa: E402

prj = importlib.import_module("proxreg.project")


def _unit(rng, n):
    u = rng.standard_normal(n)
    return u / np.linalg.norm(u)


def _field(m, kind, seed, n=3):
    """A room minus ``m`` holes near each other; the hole centres (for placing points)."""
    rng = np.random.default_rng([seed, m, n])
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    centres = []
    for _ in range(m):
        c = rng.uniform(-1.5, 1.5, n)
        centres.append(c)
        if kind == "capsule":  # an infinite cylinder of radius 0.25 around an axis v, capped
            v = _unit(rng, n)
            S = np.eye(n) - np.outer(v, v)
            cyl = pr.Ellipsoid(c, S / 0.25**2)  # singular shape: unbounded along v
            h = cyl & pr.Polytope(np.vstack([v, -v]), np.r_[v @ c + 0.5, -v @ c + 0.5])
        else:  # a rotated ellipsoid ∩ 4 half-spaces through points near its centre
            Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
            semi = rng.uniform(0.3, 0.6, n)
            A = np.vstack([_unit(rng, n) for _ in range(4)])
            h = pr.Ellipsoid(c, Q @ np.diag(semi**-2) @ Q.T) & pr.Polytope(A, A @ c + 0.2)
        K = K - h
    return K, np.array(centres), rng


def _points(centres, rng):
    c0, c1 = centres[0], centres[1]
    return [c0 + 0.01 * _unit(rng, c0.size),           # deep in a hole
            0.5 * (c0 + c1),                             # between two holes (maybe in one)
            np.full(c0.size, 2.3),                       # outside the room, by a corner
            rng.uniform(-1.5, 1.5, c0.size)]             # anywhere


def _whole(K, x, monkeypatch, **kw):
    with monkeypatch.context() as m:
        m.setattr(prj, "LOCALISE_PIECES", float("inf"))
        return pr.project(K, x, **kw)


@pytest.mark.parametrize("kind", ["capsule", "cap"])
@pytest.mark.parametrize("seed", [0, 1])
def test_localised_answer_equals_the_full_normal_form(kind, seed, monkeypatch):
    # 8 holes: 3^8 / 5^8 eager pieces (> LOCALISE_PIECES), still solvable whole
    K, centres, rng = _field(8, kind, seed)
    for x in _points(centres, rng):
        r = pr.project(K, x)
        ref = _whole(K, x, monkeypatch, time_limit=120)
        assert r.status is pr.Status.OPTIMAL and ref.status is pr.Status.OPTIMAL, (r, ref)
        tol = 1e-7 * max(1.0, ref.distance)
        assert abs(r.distance - ref.distance) <= tol
        assert r.lower_bound <= ref.distance + tol  # a bound of K, not only of the ball's set
        assert K._violation(r.x.reshape(1, -1))[0] <= r.feas_tol
        st = r.stats or {}
        if ref.distance > 0 and not st.get("relaxation"):  # (the room's corner: its box)
            assert st.get("localised"), r.stats


@pytest.mark.parametrize("kind", ["capsule", "cap"])
def test_a_field_of_20_curved_holes_is_answered_and_agrees_with_scip(kind):
    # 20 holes: 3^20 / 5^20 eager pieces, refused before (NotRepresentableError)
    K, centres, rng = _field(20, kind, 7)
    x = centres[0] + 0.01 * _unit(rng, 3)
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL, r
    assert r.stats.get("localised")
    assert oracle.is_member(K, r.x[None], 2 * r.feas_tol + 1e-9)[0]
    ub, _ = oracle.brute_force_point(K, x, np.random.default_rng(1), 2000, None)
    assert ub is not None and r.distance <= np.linalg.norm(ub - x) * (1 + 1e-9) + 1e-12
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # SCIP closes the ellipsoid ∩ polytope field in about a second; on capped cylinders it
        # runs out of time, and its incumbent (a member) is still an upper bound on the distance
        _, ds, st = oracle.scip_project(K, x, time_limit=120 if kind == "cap" else 10,
                                        gap=1e-7, ub_point=r.x)
    if kind == "cap":
        assert st in ("optimal", "gaplimit"), st
        assert abs(r.distance - ds) <= 1e-6 * ds + 1e-7
    assert r.lower_bound <= ds * (1 + 1e-6) + 1e-7


def test_a_callback_keeps_the_full_normal_form():
    K, centres, rng = _field(8, "cap", 3)
    x = centres[0] + 0.01 * _unit(rng, 3)
    seen = []
    r = pr.project(K, x, callback=lambda *a: seen.append(a), time_limit=120)
    assert not (r.stats or {}).get("localised")
    loc = pr.project(K, x)
    assert loc.stats.get("localised")
    assert abs(r.distance - loc.distance) <= 1e-7 * max(1.0, loc.distance)


@pytest.mark.parametrize("kind", ["capsule", "cap"])
def test_in_a_metric_the_localised_answer_equals_the_full_normal_form(kind, monkeypatch):
    K, centres, rng = _field(8, kind, 4)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    W = Q @ np.diag([0.2, 1.0, 5.0]) @ Q.T  # condition 25, rotated
    for x in _points(centres, rng)[:2] + [centres[2] + 0.01 * _unit(rng, 3)]:
        r = pr.project(K, x, metric=W)
        ref = _whole(K, x, monkeypatch, metric=W, time_limit=120)
        assert r.status is pr.Status.OPTIMAL and ref.status is pr.Status.OPTIMAL, (r, ref)
        tol = 1e-7 * max(1.0, ref.distance)
        assert abs(r.distance - ref.distance) <= tol
        assert r.lower_bound <= ref.distance + tol
        dv = r.x - x
        assert abs(np.sqrt(dv @ W @ dv) - r.distance) <= tol  # the distance is W's
        assert K._violation(r.x.reshape(1, -1))[0] <= r.feas_tol
        if ref.distance > 0 and not (r.stats or {}).get("relaxation"):
            assert (r.stats or {}).get("localised"), r.stats
