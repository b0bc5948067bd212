"""General engine: a piece's rotated frame is chosen again when the incumbent moves corners.

The frame of the spatial branching (the eigenbasis of the Lagrangian's Hessian at the incumbent's
KKT multipliers, slab products on its negative axes) is fixed at the first incumbent. On this 6-D
cluster of rotated ellipsoids around the point the first incumbent sits where one hole's boundary
bends away (one negative axis); the answer, found later, where five holes cross (three negative
axes), which the first frame's slab products miss: 3 383 nodes. Chosen again at the answer's
corner: about 820. The oracles are sampled members (SCIP does not finish this draw in 30 s): none
near the answer, and no brute-force member, is closer than the certificate. Mutation check: with
``REFRAME_MAX = 0`` (never chosen again) the search stops at the node limit and the test fails.
"""

from __future__ import annotations

import os
import sys

import numpy as np

import proxreg as pr

sys.path.insert(0, os.path.dirname(__file__))

import oracle  # noqa: E402


def test_6d_cluster_reframed_at_the_answers_corner_closes():
    rng = np.random.default_rng([1, 6, 555])
    K, x = oracle.enclosing_ellipsoids(rng, 6, int(rng.integers(6, 13)))
    r = pr.project(K, x, max_nodes=1500, time_limit=60)
    assert r.status is pr.Status.OPTIMAL, (r.status, r.nodes)
    assert oracle.is_member(K, r.x[None], 2 * r.feas_tol + 1e-9)[0]
    ub, _ = oracle.brute_force_point(K, x, np.random.default_rng(0), 1000, None)
    assert ub is not None and r.distance <= np.linalg.norm(ub - x) * (1 + 1e-6) + 1e-9
    # no member sampled around the answer is closer than the certified distance
    samp = np.random.default_rng(7)
    Y = r.x + 0.05 * samp.standard_normal((20000, x.size))
    inside = oracle.is_member(K, Y, 0.0)
    if inside.any():
        assert np.linalg.norm(Y[inside] - x, axis=1).min() >= r.lower_bound * (1 - 1e-9)
