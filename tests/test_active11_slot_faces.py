"""Answers on the face between two adjacent boxes, at every scale.

A room × time minus obstacles that hop (a box per time slot: the slots of one obstacle share a
face) and obstacles moving at constant velocity (sheared prisms); the point on the face between
two slots, inside a mover, or on faces, edges and corners of the boxes. When an OR of a box
hole has a single member within the incumbent's reach (the face the answer lies on), the
active-set search adds that atom to the node's QP as a forced row. Over the row loosened by the
atom's tolerance the QP's minimiser lay a tolerance *inside* the neighbouring box: a member
within the search's own tolerances (``feas_tol`` plus the rounding of the centred rows) but not
within ``feas_tol``, so the frame's check in the user's coordinates dropped it and the answer
was ``UNKNOWN`` with no point (the bound the true distance) at some scales and shifts, or the
distance was the tolerance's shortcut (below the exact answer by up to a few ``feas_tol``).
The forced row now enters at its exact offset (loosened only in the check and in the
emptiness certificate).

Checked: the distance against SCIP at the set's own size (to 1e-6: SCIP's point lies off the
faces by up to its own feasibility tolerance, 2e-8 on one draw), the point a member within
``feas_tol`` by an independent membership test, and the same answer (to 1e-9 relative, and the
rounding of the moved data) at
scales 1e-6 … 1e6 and shifts ±1e3; the cases are the draws of a sweep (seeds 0–119 of the
construction below, every draw at nine scalings) that failed before the change (0 of 8 640
afterwards; fresh seeds 300–379: 0 of 5 760).
"""

from __future__ import annotations

import sys
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
from oracle import member_violation, scip_project

import proxreg as pr

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import unseen  # noqa: E402
from families import transform  # noqa: E402

SCALINGS = [(1e-6, 0.0), (1e-3, 0.0), (1e3, 0.0), (1e6, 0.0), (1.0, 1e3), (1e-3, 1e3),
            (1e3, -1e3), (0.1, 7.0)]


def _spacetime(seed: int, which: int):
    """The ``which``-th case of ``unseen.k10_spacetime`` drawn as the sweep drew it."""
    rng = np.random.default_rng([seed, zlib.crc32(b"sweep1")])
    n = int(rng.integers(2, 5))
    case = unseen.k10_spacetime(rng, n)[which]
    return case[1], np.asarray(case[2], float)


def _seed_10110():
    rng = np.random.default_rng([10110, zlib.crc32(b"space-time: moving obstacles")])
    case = unseen.k10_spacetime(rng, 3)[1]
    return case[1], np.asarray(case[2], float)


CASES = {
    "10110 slot": _seed_10110,
    "17 slot": lambda: _spacetime(17, 1),
    "18 slot": lambda: _spacetime(18, 1),
    "25 mover": lambda: _spacetime(25, 0),
    "40 slot": lambda: _spacetime(40, 1),
}


def _checked(K, x, r):
    assert r.status is pr.Status.OPTIMAL, (r.status, r.message)
    # a member within the tolerance it reports (an independent membership test)
    assert member_violation(K, r.x[None])[0] <= r.feas_tol
    assert abs(r.distance - np.linalg.norm(r.x - x)) <= 1e-12 * max(r.distance, 1e-300) + 1e-300
    assert r.lower_bound <= r.distance


@pytest.mark.parametrize("name", sorted(CASES))
def test_slot_face_answer_is_scip_and_the_same_at_every_scale(name):
    K, x = CASES[name]()
    r1 = pr.project(K, x)
    _checked(K, x, r1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, ds, st = scip_project(K, x, time_limit=30, gap=1e-9, ub_point=r1.x)
    assert st in ("optimal", "gaplimit")
    # SCIP's point sits off the faces by up to its feasibility tolerance (1e-9 … 1e-7 of its
    # own, either side): the answers agree to 1e-6
    assert abs(r1.distance - ds) <= 1e-6 * ds
    assert r1.lower_bound <= ds * (1 + 1e-6)
    for s, t in SCALINGS:
        Ks, xs = transform(K, s, t), x * s + t
        r = pr.project(Ks, xs)
        _checked(Ks, xs, r)
        # the same answer, up to the rounding of the moved data (an ulp of |t| + the room's 10 s)
        tol = 1e-9 * s * r1.distance + 4.0 * np.spacing(abs(t) + 10.0 * s)
        assert abs(r.distance - s * r1.distance) <= tol, (s, t)
