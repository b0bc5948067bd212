"""Several quadric leaves: the joint dual's Newton raises no floating-point warning.

A 2-D intersection of four unions (balls, ellipsoids, rotated boxes, half-spaces) at a point of
a Mann iteration (the seventh sweep): the joint dual of its quadrics on a subspace has no
maximiser, and its Newton steps ran the multipliers to 1e300 (numpy's overflow warnings reached
the caller, nine of them). The answer was right and stays right: checked against SCIP.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
from oracle import scip_project

import proxreg as pr

DATA = Path(__file__).resolve().parent / "data" / "leaf9_quadrics_dual_overflow.json"


def test_a_joint_dual_without_maximiser_raises_no_warning():
    d = json.loads(DATA.read_text())
    K, x = pr.from_dict(d["set"]), np.array(d["x"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any RuntimeWarning (overflow, invalid) fails the test
        r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    _, ref, status = scip_project(pr.from_dict(d["set"]), x, time_limit=30)
    assert status == "optimal"
    assert abs(r.distance - ref) <= 1e-6 * (1 + ref)
    assert r.lower_bound <= ref + 1e-6 * (1 + ref)
    assert K.contains(r.x)


SOAK = Path(__file__).resolve().parent / "data" / "leaf9_soak8101_37.json"


def test_an_empty_tree_with_curved_cores_asks_each_rows_qp_once():
    """A 2-D EMPTY soak tree (seed 8101, case 37: a ball ∪ (ellipsoid − boxes) core under holes
    and unions): each of its pieces' convex solves tries its quadric leaves one at a time, and
    each try began with the same QP of the rows without any leaf (917 QPs, 671 of them there);
    that QP is now solved once per call (677 QPs, the same 81 nodes). EMPTY against SCIP."""
    d = json.loads(SOAK.read_text())
    K, x = pr.from_dict(d["set"]), np.array(d["x"])
    r = pr.project(K, x)
    assert r.status is pr.Status.EMPTY
    assert r.qp_solves <= 720, r.qp_solves
    _, ref, status = scip_project(pr.from_dict(d["set"]), x, time_limit=30)
    assert status == "infeasible" and ref == np.inf
