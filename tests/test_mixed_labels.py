"""The piece a projection names for a point already in the set, when pieces carry mixed
disjunctions (holes that are a curved leaf cut by rows, kept whole): a piece ``Box & <mixed>``
has one leaf but is not the box, so a point in the box and in one of its holes is not in it.
Oracle: each normal-form piece's own violation."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_mixed11_holes import _capsules  # noqa: E402

import proxreg as pr  # noqa: E402


def test_a_point_in_a_hole_and_in_another_member_is_named_by_that_member():
    rng = np.random.default_rng([11, 3])
    K = _capsules(rng, 3, 20)
    pieces = K.pieces
    assert len(pieces) == 1 and pieces[0].mixed  # the mixed form, one leaf (the box)
    holes = [p for p in np.random.default_rng(1).uniform(-1, 1, (4000, 3))
             if pieces[0].violation(p[None])[0] > 1e-6]  # in the box, inside a hole
    assert holes
    y = holes[0]
    U = K | pr.Ball(y, 0.05)
    r = pr.project(U, y)
    assert r.distance == 0.0 and r.status is pr.Status.OPTIMAL
    named = U.pieces[r.piece]
    assert named.violation(y[None])[0] <= r.feas_tol
    assert not named.mixed  # the ball's piece, not the box with holes
