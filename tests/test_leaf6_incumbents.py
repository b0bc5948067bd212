"""Incumbent runs answered from memory, and the single-curved-leaf root search started from the
cut loop's multiplier: same certified answers (SCIP as the oracle), fewer QPs."""

import numpy as np
import pytest
from oracle import rotated_spd, scip_project

import proxreg as pr
import proxreg.engine.cuts as cuts
from proxreg.engine.options import validate_options
from proxreg.engine.search import Search

pytest.importorskip("pyscipopt")


def _ball_minus_ellipsoids(seed, n):
    rng = np.random.default_rng(seed)
    es = [pr.Ellipsoid(rng.uniform(-1.5, 1.5, n), rotated_spd(rng, n, 0.2, 0.7))
          for _ in range(int(rng.integers(6, 16)))]
    K = pr.Intersection(pr.Ball(np.zeros(n), 3.0), *[pr.Complement(e) for e in es])
    return K, es


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_ball_minus_many_ellipsoids_agrees_with_scip(seed):
    K, es = _ball_minus_ellipsoids(7000 + seed, 2)
    for x in (0.5 * (es[0].center + es[1].center), es[2].center + 0.01):
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
        _, d, st = scip_project(K, x, time_limit=30, gap=1e-9)
        assert st == "optimal"
        assert r.distance == pytest.approx(d, rel=1e-6, abs=1e-9)
        assert r.lower_bound <= d * (1 + 1e-7) + 1e-12
        assert K.contains(r.x)


def test_an_inner_approximation_run_asked_again_solves_nothing():
    K, es = _ball_minus_ellipsoids(7001, 2)
    (piece,) = K.pieces
    x = 0.5 * (es[0].center + es[1].center)
    S = Search((piece,), x, validate_options(2))
    y0 = x + 0.2
    first = S.inner.ccp(0, y0, rounds=6)
    before = S.oracle.qp_solves
    assert before > 0
    again = S.inner.ccp(0, y0.copy(), rounds=6)  # an equal start (another array)
    assert S.oracle.qp_solves == before
    assert (first is None and again is None) or np.array_equal(first, again)
    S.inner.ccp(0, y0 + 1e-3, rounds=6)  # another start runs
    assert S.oracle.qp_solves > before


def _cylinders(seed, n=3):
    rng = np.random.default_rng(seed)
    cyls, twins = [], []
    for _ in range(3):
        V = np.linalg.qr(rng.normal(size=(n, n)))[0]
        w = np.r_[1.0 / rng.uniform(0.3, 0.7, n - 1) ** 2, 0.0]  # singular: a cylinder
        P, c = (V * w) @ V.T, rng.uniform(-1, 1, n)
        P = 0.5 * (P + P.T)
        cyls.append(pr.Ellipsoid(c, P))
        twins.append(pr.Quadratic(P, -2.0 * P @ c, float(c @ P @ c) - 1.0))  # for SCIP
    box = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    return pr.Intersection(pr.Union(*cyls), box), pr.Intersection(pr.Union(*twins), box)


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_cylinders_in_a_box_with_and_without_the_multiplier_start_agree_with_scip(
        seed, monkeypatch):
    K, twin = _cylinders(seed)
    rng = np.random.default_rng(seed)
    x = np.r_[rng.uniform(-1, 1, 2), -2.3]  # below the box: box and cylinder both active
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    _, d, st = scip_project(twin, x, time_limit=30, gap=1e-9, ub_point=r.x)
    assert st == "optimal"
    assert r.distance == pytest.approx(d, rel=1e-7, abs=1e-10)
    assert r.lower_bound <= d * (1 + 1e-7) + 1e-12
    monkeypatch.setattr(cuts, "_kkt_multiplier", lambda *a: None)  # the plain bracket
    r0 = pr.project(K, x)
    assert r0.status is pr.Status.OPTIMAL
    assert r0.distance == pytest.approx(r.distance, rel=1e-9, abs=1e-12)
