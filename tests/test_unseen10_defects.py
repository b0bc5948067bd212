"""What the eighth sweep (``benchmarks/unseen.py --new10`` and probes beside it) found: what is
fixed, as regressions, and what is still open, as strict expected failures whose reasons give
the limit. Each runs with a small node limit, so that it fails in seconds today and passes when
the engine closes the case.

* A box minus 20 holes that are each an ellipsoid ∩ a 4-row polytope (or a capped cylinder: a
  singular ellipsoid ∩ two planes) is refused: ``NotRepresentableError`` ("the normal form of
  this intersection has 1048576 pieces"); 10 such holes take 1 536 nodes, 16 the node limit
  (65 536 nodes), while the same field with ``Ball ∩ Polytope`` holes takes 1 node. SCIP answers
  the ellipsoid ∩ polytope field in about 1 s. Fixed (such a set is first projected restricted
  to a ball around the point, where only the holes near it are distributed: 30 ms).
* ``[-4, 4]^3`` minus 8 capped cylinders all within reach of the point (their union encloses
  it): 601 nodes, 13 796 QPs, 8 s (``TIME_LIMIT`` at 20 s under load; 12 of them: 4 096 nodes,
  ``TIME_LIMIT``), SCIP certifies it in 1.7 s (12: 3.6 s); 17 or more are refused as above, and
  no hole can be localised away.
* A 10-D ball minus a rotated ellipsoid, a rotated box and a ball around the point (inside all
  three): ``NODE_LIMIT`` (20 000 nodes, 25–45 s; its incumbent is SCIP's, 0.3821145, not proved;
  5-D takes 14 nodes), SCIP out of time too.
* A 30-D ellipsoid minus three eccentric rotated ellipsoids around the point: ``TIME_LIMIT`` at
  3 000–3 500 nodes with a relative gap of 1.3e-5 (20-D: 2 nodes). Fixed (5 nodes: a piece whose
  curved outer leaf holds on the whole incumbent ball drops it from its node problems).
* Moving obstacles in space-time (``unseen.k10_spacetime``, seed 10110), the point on the face
  between two time slots of a hopping obstacle, scaled by 1e-3: ``UNKNOWN`` with no point (the
  lower bound is the true distance, 1.0067e-4); at its own size and ×1e3 / +1e3 it is
  ``OPTIMAL`` in 11 nodes (active-set engine). The same at the session's start code. Fixed (the
  QP of a node took the one face of a box hole within reach loosened by its tolerance, so its
  minimiser lay a tolerance inside the neighbouring slot's box: a member only within the
  search's tolerances, dropped by the check in the user's coordinates; the face now enters at
  its exact offset, tests/test_active11_slot_faces.py).
* The benchmark's own ellipsoid cluster (``families.enclosing_ellipsoids``) drawn in 6-D: 3 383
  nodes, 5–11 s (the benchmark draws it in 2–4-D only; other 6-D and 8-D draws 2–815 nodes).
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
from families import enclosing_ellipsoids, transform  # noqa: E402

import proxreg as pr  # noqa: E402


def _certified_and_no_farther_than_a_sampled_member(K, x, r):
    assert r.status is pr.Status.OPTIMAL, r
    assert oracle.is_member(K, r.x[None], 2 * r.feas_tol + 1e-9)[0]
    ub, _ = oracle.brute_force_point(K, x, np.random.default_rng(0), 1000, None)
    if ub is not None:
        assert r.distance <= np.linalg.norm(ub - x) * (1 + 1e-6) + 1e-9


def _field_of_curved_caps(m, capsules):
    rng = np.random.default_rng(m)
    n = 3
    K = pr.Box(-4 * np.ones(n), 4 * np.ones(n))
    first = None
    for _ in range(m):
        c = rng.uniform(-3, 3, n)
        first = c if first is None else first
        unseen._unit(rng, n)
        if capsules:
            h = unseen._capsule(rng, n, c, 0.2, 0.6)
        else:
            A = np.vstack([unseen._unit(rng, n) for _ in range(4)])
            h = pr.Ellipsoid(c, unseen.rotated_spd(rng, n, 0.3, 0.5)) & pr.Polytope(A, A @ c + 0.2)
        K = K - h
    return K, first + 0.01


def test_box_minus_20_ellipsoid_cap_polytope_holes_is_answered_as_scip_does():
    K, x = _field_of_curved_caps(20, capsules=False)
    r = pr.project(K, x, max_nodes=2000, time_limit=20)
    _certified_and_no_farther_than_a_sampled_member(K, x, r)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, ds, st = oracle.scip_project(K, x, time_limit=20, gap=1e-7, ub_point=r.x)
    assert st in ("optimal", "gaplimit")
    assert abs(r.distance - ds) <= 1e-6 * ds + 1e-7
    assert r.lower_bound <= ds + 1e-6 * ds + 1e-7


def test_box_minus_20_capped_cylinders_is_answered():
    K, x = _field_of_curved_caps(20, capsules=True)
    r = pr.project(K, x, max_nodes=2000, time_limit=20)
    _certified_and_no_farther_than_a_sampled_member(K, x, r)


def _capsules_around_the_point(m):
    """``[-4, 4]^3`` minus ``m`` capped cylinders all centred within 0.4 of the origin."""
    rng = np.random.default_rng([m, 9])
    n = 3
    K = pr.Box(-4 * np.ones(n), 4 * np.ones(n))
    for _ in range(m):
        c = unseen._unit(rng, n) * rng.uniform(0.0, 0.4)
        K = K - unseen._capsule(rng, n, c, rng.uniform(0.15, 0.3), rng.uniform(0.4, 0.8))
    return K, np.zeros(n)


@pytest.mark.xfail(strict=True, reason="8 capped cylinders enclosing the point: ~100 nodes (the "
                   "localised answer; 97 as mixed disjunctions) while SCIP certifies it in ~2 s")
def test_8_capped_cylinders_enclosing_the_point_as_scip_does():
    K, x = _capsules_around_the_point(8)
    r = pr.project(K, x, max_nodes=60, time_limit=20)
    _certified_and_no_farther_than_a_sampled_member(K, x, r)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, ds, st = oracle.scip_project(K, x, time_limit=30, gap=1e-7, ub_point=r.x)
    assert st in ("optimal", "gaplimit")
    assert abs(r.distance - ds) <= 1e-6 * ds + 1e-7


@pytest.mark.xfail(strict=True, reason="17 capped cylinders enclosing the point: answered as "
                   "mixed disjunctions, but in ~360 nodes (the limit here is 100)")
def test_17_capped_cylinders_enclosing_the_point_are_answered():
    K, x = _capsules_around_the_point(17)
    r = pr.project(K, x, max_nodes=100, time_limit=20)
    _certified_and_no_farther_than_a_sampled_member(K, x, r)


def _ball_minus_three_mixed_holes(n, seed=0):
    rng = np.random.default_rng([seed, n])
    p = rng.normal(size=n) * 0.05
    E = pr.Ellipsoid(p + 0.1 * unseen._unit(rng, n), unseen.rotated_spd(rng, n, 0.3, 0.8))
    R = unseen.rotated_box(rng, p + 0.2 * unseen._unit(rng, n), rng.uniform(0.1, 0.4, n))
    B = pr.Ball(p + 0.3 * unseen._unit(rng, n), 0.5)
    return pr.Ball(np.zeros(n), 3.0) - E - R - B, p


def test_5d_ball_minus_three_mixed_holes_is_certified():
    """The 5-D case of the defect below, which closes (14 nodes; SCIP: out of time at 30 s)."""
    K, x = _ball_minus_three_mixed_holes(5)
    r = pr.project(K, x, max_nodes=2000)
    _certified_and_no_farther_than_a_sampled_member(K, x, r)


@pytest.mark.xfail(strict=True, reason="10-D ball minus a rotated ellipsoid, a rotated box and "
                   "a ball around the point: NODE_LIMIT (20 000 nodes; 5-D closes in 14)")
def test_10d_ball_minus_three_mixed_holes_is_certified():
    K, x = _ball_minus_three_mixed_holes(10)
    r = pr.project(K, x, max_nodes=300, time_limit=30)
    _certified_and_no_farther_than_a_sampled_member(K, x, r)


def test_30d_ellipsoid_minus_ellipsoids_is_certified():
    c = next(c for c in unseen.make_cases(10201, False, {"ellipsoid − ellipsoids in 10–30-D"})
             if c["K"].dim == 30 and c["place"] == "in the holes" and "base" not in c)
    r = pr.project(c["K"], c["x"], max_nodes=300, time_limit=30)
    _certified_and_no_farther_than_a_sampled_member(c["K"], c["x"], r)


@pytest.mark.xfail(strict=True, reason="the benchmark's ellipsoid cluster in 6-D: ~820 nodes "
                   "(3 383 before its frame was chosen again at the answer's corner)")
def test_benchmark_ellipsoid_cluster_in_6d_closes_within_500_nodes():
    rng = np.random.default_rng([1, 6, 555])
    K, x = enclosing_ellipsoids(rng, 6, int(rng.integers(6, 13)))
    r = pr.project(K, x, max_nodes=500, time_limit=30)
    _certified_and_no_farther_than_a_sampled_member(K, x, r)


def _spacetime_slot_boundary():
    import zlib

    rng = np.random.default_rng([10110, zlib.crc32(b"space-time: moving obstacles")])
    place, K, x = unseen.k10_spacetime(rng, 3)[1][:3]
    assert place == "at a slot boundary"
    return K, np.asarray(x, float)


def test_spacetime_slot_boundary_is_certified_at_its_own_size():
    K, x = _spacetime_slot_boundary()
    r = pr.project(K, x)
    _certified_and_no_farther_than_a_sampled_member(K, x, r)


def test_spacetime_slot_boundary_scaled_1e_3_is_certified():
    K, x = _spacetime_slot_boundary()
    r1 = pr.project(K, x)
    Ks, xs = transform(K, 1e-3, 0.0), x * 1e-3
    r = pr.project(Ks, xs)
    _certified_and_no_farther_than_a_sampled_member(Ks, xs, r)
    assert abs(r.distance - 1e-3 * r1.distance) <= 1e-9 * 1e-3 * max(1.0, r1.distance)
