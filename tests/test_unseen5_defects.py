"""Defects the third sweep of ``benchmarks/unseen.py`` found, each against an independent answer.

A case still open is tested for honesty (a valid bound and a member point), and listed in the
README's "Hard cases".
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from oracle import is_member

import proxreg as pr


def flat_hole(t):
    """A box minus a flat ellipsoid (semi-axes 1e-4 and 0.5), every coordinate moved by ``t``;
    the point inside the hole, 0.1 from its centre along the long axis."""
    c = np.array([0.1, 0.2]) + t
    K = pr.Box(np.full(2, -1.0 + t), np.full(2, 1.0 + t)) - pr.Ellipsoid(c, np.diag([1e8, 4.0]))
    return K, c + np.array([0.0, 0.1])


def test_flat_ellipsoid_hole_moved_far_is_certified():
    """Was UNKNOWN (no point) at +1e6: the user-frame check rejected the right point."""
    K0, x0 = flat_hole(0.0)
    r0 = pr.project(K0, x0)
    # the optimum leaves along the flat axis: distance 1e-4·sqrt(1 - (0.1/0.5)²)
    assert r0.status is pr.Status.OPTIMAL
    assert abs(r0.distance - 1e-4 * np.sqrt(1 - 0.2**2)) <= 1e-12
    K, x = flat_hole(1e6)
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL, r.message
    assert abs(r.distance - r0.distance) <= 1e-9 + 2 * r.feas_tol
    assert is_member(K0, (r.x - 1e6)[None], 2 * r.feas_tol)[0]


def test_random_8d_tree_of_balls_and_boxes_is_certified_within_1500_nodes():
    """An 8-D random tree (box ∩ a union of ball/box differences) that the active-set engine
    did not certify in 1 500 nodes (5 871 nodes in 60 s, bound 1.513; SCIP certifies 1.54365 in
    ~1 s); certified since the root is split through its ORs (a52631b): OPTIMAL at SCIP's
    distance, its point in K."""
    from oracle import scip_project

    d = json.loads((Path(__file__).parent / "data" / "unseen5_soak47_66.json").read_text())
    K, x = pr.from_dict(d["set"]), np.array(d["x"])
    y, ds, st = scip_project(K, x, time_limit=60)
    assert st == "optimal" and is_member(K, y[None], 1e-8)[0]
    r = pr.project(K, x, max_nodes=1500, time_limit=None)
    tol = 1e-6 * (1 + ds)
    assert r.status is pr.Status.OPTIMAL, (r.status, r.nodes)
    assert r.lower_bound <= ds + tol, (r.lower_bound, ds)
    assert K.contains(r.x) and is_member(K, r.x[None], 1e-8)[0]
    assert abs(r.distance - ds) <= tol, (r.distance, ds)
