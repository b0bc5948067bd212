"""Holes that are a curved leaf cut by rows, kept whole as mixed disjunctions (issue 7 item 1).

A box minus many capped cylinders, ``Ellipsoid ∩ Polytope`` or ``Ball ∩ Halfspace`` holes, all
within reach of the point: the normal form keeps each hole's complement as one mixed disjunction
(``~E ∪ ~row_1 ∪ …``) instead of distributing them, and the engine branches on them lazily.
Oracles: the set tree's own membership (``oracle.member_violation``, independent of the normal
form) and SCIP (``oracle.scip_project``) on the same tree.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import oracle  # noqa: E402
import unseen  # noqa: E402

import proxreg as pr  # noqa: E402
from proxreg.normal_form import _count, normal_form  # noqa: E402


def _capsules(rng, n, m, spread=0.4):
    K = pr.Box(-4 * np.ones(n), 4 * np.ones(n))
    for _ in range(m):
        c = unseen._unit(rng, n) * rng.uniform(0.0, spread)
        K = K - unseen._capsule(rng, n, c, rng.uniform(0.15, 0.3), rng.uniform(0.4, 0.8))
    return K


def _ellipsoid_polytopes(rng, n, m, spread=0.3):
    K = pr.Box(-4 * np.ones(n), 4 * np.ones(n))
    for _ in range(m):
        c = unseen._unit(rng, n) * rng.uniform(0.0, spread)
        A = np.vstack([unseen._unit(rng, n) for _ in range(4)])
        K = K - (pr.Ellipsoid(c, unseen.rotated_spd(rng, n, 0.3, 0.5))
                 & pr.Polytope(A, A @ c + 0.2))
    return K


def _ellipsoid_caps(rng, n, m, spread=0.3):
    K = pr.Box(-4 * np.ones(n), 4 * np.ones(n))
    for _ in range(m):
        c = unseen._unit(rng, n) * rng.uniform(0.0, spread)
        a = unseen._unit(rng, n)
        K = K - (pr.Ellipsoid(c, unseen.rotated_spd(rng, n, 0.2, 0.4))
                 & pr.Halfspace(a, float(a @ c) + 0.1))
    return K


@pytest.mark.parametrize("kind", [_capsules, _ellipsoid_polytopes, _ellipsoid_caps])
def test_mixed_normal_form_has_the_members_of_the_tree(kind):
    """One piece with one mixed disjunction per hole, whose membership is the tree's."""
    rng = np.random.default_rng(7)
    K = kind(rng, 3, 12)
    pieces = normal_form(K)
    assert len(pieces) == 1 and len(pieces[0].mixed) == 12
    P = rng.uniform(-0.7, 0.7, (4000, 3))
    v_piece = pieces[0].violation(P)
    v_tree = oracle.member_violation(K, P)
    clear = np.abs(v_tree) > 1e-9
    assert clear.sum() > 3500
    assert 100 < (v_tree[clear] <= 0).sum() < clear.sum() - 100  # members and holes both
    assert np.array_equal(v_piece[clear] <= 0, v_tree[clear] <= 0)


def test_few_holes_keep_the_eager_form():
    """Two capped cylinders (9 pieces): distributed as before, no mixed disjunction."""
    K = _capsules(np.random.default_rng(3), 3, 2)
    pieces = normal_form(K)
    assert len(pieces) == _count(K) == 9
    assert not any(pc.mixed for pc in pieces)


def test_forty_capsules_are_represented_in_linear_size():
    """3^40 eager pieces: one piece of 40 mixed disjunctions (refused before)."""
    K = _capsules(np.random.default_rng(4), 3, 40)
    (piece,) = normal_form(K)
    assert len(piece.mixed) == 40
    assert sum(G.shape[0] for _, G, _ in piece.mixed) == 80


def _scip_agrees(K, x, r, metric=None, scip_time=30):
    assert r.status is pr.Status.OPTIMAL, r
    assert oracle.is_member(K, r.x[None], 2 * r.feas_tol + 1e-9)[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, ds, st = oracle.scip_project(K, x, metric=metric, time_limit=scip_time, gap=1e-7,
                                        ub_point=r.x)
    assert st in ("optimal", "gaplimit"), st
    assert abs(r.distance - ds) <= 1e-6 * ds + 1e-9
    assert r.lower_bound <= ds * (1 + 1e-6) + 1e-9


@pytest.mark.parametrize("kind, n, m, seed", [
    (_capsules, 2, 10, 1),
    (_ellipsoid_caps, 3, 7, 1),
    (_ellipsoid_caps, 2, 10, 1),
    (_ellipsoid_polytopes, 3, 5, 2),
])
def test_holes_around_the_point_match_scip(kind, n, m, seed):
    rng = np.random.default_rng([seed, n, m, 11])
    K = kind(rng, n, m)
    x = rng.normal(size=n) * 0.02
    r = pr.project(K, x, max_nodes=3000, time_limit=30)
    _scip_agrees(K, x, r)


def test_capsules_in_a_metric_match_scip():
    rng = np.random.default_rng([5, 2, 6, 11])
    K = _capsules(rng, 2, 6)
    x = rng.normal(size=2) * 0.02
    W = oracle.random_spd(rng, 2, 0.5, 2.0)
    r = pr.project(K, x, metric=W, max_nodes=3000, time_limit=30)
    _scip_agrees(K, x, r, metric=W)
