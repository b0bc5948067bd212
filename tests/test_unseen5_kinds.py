"""The third sweep's kinds of ``benchmarks/unseen.py`` (``--new5``), on a quick subset.

Rotated-box and polytope holes, an ill-conditioned metric, unions of cylinders (positive
semidefinite ``Ellipsoid`` shapes) and cylindrical tunnels, shells in 10-30-D, many ellipsoid
complements, ``CvxpySet`` pieces in unions, nested differences, near-degenerate holes and points
exactly at a hole's centre, and their copies ×1e-6 / ×1e6. Each answer is certified, its point is
in the set by the independent membership test of ``tests/oracle.py``, its distance is no larger
than a sampled member's, SCIP agrees where it solves the case quickly, and a moved copy's
distance is the scale times the original's.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import unseen  # noqa: E402
from unseen_checks import certify_subset, check_against_scip, smallest_dim_subset  # noqa: E402


def _subset():
    return smallest_dim_subset(11, unseen._NEW5_KINDS)


def test_new5_kinds_build_and_are_reproducible():
    a = unseen.make_cases(4, True, set(unseen._NEW5_KINDS))
    b = unseen.make_cases(4, True, set(unseen._NEW5_KINDS))
    base = {c["kind"] for c in a if "base" not in c}
    assert base == set(unseen._NEW5_KINDS) and len(base) >= 12
    assert any("×1e-6" in c["kind"] for c in a) and any("×1e6" in c["kind"] for c in a)
    for p, q in zip(a, b, strict=True):
        assert p["kind"] == q["kind"] and np.array_equal(p["x"], q["x"])
        assert p["K"].to_dict() == q["K"].to_dict() if p["twin"] is None else True


def test_new5_quick_subset_is_certified_against_brute_force_and_its_copies():
    cases, sub = _subset()
    rows = certify_subset(cases, sub)
    assert len(rows) >= 40
    assert sum(np.isfinite(r["brute_dist"]) for r in rows.values()) >= 20


@pytest.mark.parametrize("kind,place,n", [
    ("enclosed by rotated boxes", "enclosed by rotated boxes", 2),
    ("nested differences", "in the removed shell", 2),
    ("point at a hole's centre", "at the centre of a box hole", 2),
    ("shells in 10–50-D", "outside", 10),
    ("polytope holes in a ball", "outside the ball", 2),
])
def test_new5_cases_against_scip(kind, place, n):
    check_against_scip(11, kind, place, n)
