"""What the fifth sweep (``benchmarks/unseen.py --new7``) found, as regressions.

A far curved hole that cannot matter (an ``Ellipsoid`` 40 away) sent a set of balls and polyhedra
to the general engine: 56 fifth-sweep cases took 75 → 133 nodes and 0 → 766 QPs (up to 95× the
time). They are now answered on the relaxation without that hole (the active-set engine or the
closed forms), with the same distance as without the hole. The set read from hand-written JSON
text (a box minus a ball, a slot, a triangle and one ellipse at distance ~2) likewise: 12 nodes /
77 QPs in 2-D, 20 / 134 in 3-D, before. Two curved convex leaves intersected, with the point far
away, ended UNKNOWN at the cut loop's 60 QPs.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import unseen  # noqa: E402
from unseen_checks import certify_subset  # noqa: E402

import proxreg as pr  # noqa: E402

_KINDS = ("(A − B) ∩ (C − D)", "((A − B) ∪ C) − D", "olympic rings", "union of holey boxes",
          "thin slab with holes", "degenerate inputs", "sausage (tube of balls)")


def test_a_far_ellipsoid_hole_does_not_send_the_set_to_the_general_engine():
    cases = [c for c in unseen.make_cases(7301, True, set(_KINDS)) if "base" not in c]
    assert len(cases) >= 50
    for c in cases:
        K, x = c["K"], c["x"]
        n = K.dim
        far = pr.Ellipsoid(np.full(n, 40.0), np.diag(np.linspace(1.0, 4.0, n)))
        r0, r1 = pr.project(K, x), pr.project(K - far, x)
        assert r0.status is r1.status is pr.Status.OPTIMAL, (c["kind"], c["place"], r1)
        assert abs(r1.distance - r0.distance) <= 1e-9 * (1 + r0.distance)
        assert r1.qp_solves == 0, (c["kind"], c["place"], n, r1.nodes, r1.qp_solves)
        assert not far.contains(r1.x)


@pytest.mark.parametrize("n", [2, 3])
def test_the_hand_written_json_set_needs_no_qp(n):
    c = next(c for c in unseen.make_cases(7101, True, {"hand-written JSON"})
             if c["K"].dim == n and c["place"] == "in the ball hole")
    r = pr.project(c["K"], c["x"])
    assert r.status is pr.Status.OPTIMAL and r.qp_solves == 0
    # and the answer is a member by the independent test, no farther than a sampled member
    row = unseen.run_case(c, 0, False, 0, None)
    assert row["certified"] and not set(row["flags"]) - {"SLOW"}
    assert row["brute_dist"] >= r.distance - 1e-9


def test_two_curved_convex_leaves_with_far_points_are_certified():
    """Ellipsoid ∩ ellipsoid, the seed's cylinder ∩ a ball and a ball ∩ a paraboloid in 10-D,
    the point 2, 10 and 50 away (and ×1e-3 / ×1e3 / +1e3): every 50-away case ended UNKNOWN after
    60 QPs of the cut loop (a ball ∩ paraboloid without a point), and 639 of 2 000 far points of
    the 10-D cylinder ∩ trust region set of ``--stream``. Now certified, members by the oracle,
    no farther than a sampled member, the copies at the scaled distance."""
    kind = "two curved convex leaves (far steps)"
    cases = unseen.make_cases(7113, True, {kind})
    sub = [(i, c) for i, c in enumerate(cases) if c["K"].dim == 10]
    assert len(sub) == 36 and any("50 away" in c["place"] for _, c in sub)
    certify_subset(cases, sub)
