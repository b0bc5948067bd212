"""The fourth sweep's kinds of ``benchmarks/unseen.py`` (``--new6``), on a quick subset.

Annuli with ball and box holes (also in 20–50-D), stars of thin rotated boxes, of polyhedral cones
and of thin ellipsoids, corridors of rotated boxes (also with ellipsoid obstacles) along a path,
a safe-RL trust region minus unsafe ellipsoids in a Fisher metric, 150 tiny far obstacles, balls
minus wedges / cones / caps, unions of ellipsoids with a polytope, doubly complemented trees
(``~~(A − B)``, ``~(A − (B − b))``),
intersections of non-convex sets, exact ties (a cube's and a regular simplex's centre, a vertex,
midway between equal balls), metrics of condition 1 to 1e6, 1-D and 100-D sets and a set read with
``from_dict``, and copies ×1e-3 / ×1e3 / +1e3. Each answer is certified, its point is in the set by
the independent membership test of ``tests/oracle.py``, its distance is no larger than a sampled
member's, SCIP agrees where it solves the case, and a moved copy's distance is the scale times the
original's.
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
    return smallest_dim_subset(12, unseen._NEW6_KINDS)


def test_new6_kinds_build_and_are_reproducible():
    a = unseen.make_cases(5, True, set(unseen._NEW6_KINDS))
    b = unseen.make_cases(5, True, set(unseen._NEW6_KINDS))
    base = {c["kind"] for c in a if "base" not in c}
    assert base == set(unseen._NEW6_KINDS) and len(base) >= 14
    assert {c["K"].dim for c in a} >= {1, 2, 3, 100}
    assert any("×1e-3" in c["kind"] for c in a) and any("+1e3" in c["kind"] for c in a)
    for p, q in zip(a, b, strict=True):
        assert p["kind"] == q["kind"] and np.array_equal(p["x"], q["x"])
        assert p["K"].to_dict() == q["K"].to_dict()


def test_new6_quick_subset_is_certified_against_brute_force_and_its_copies():
    cases, sub = _subset()
    rows = certify_subset(cases, sub)
    assert len(rows) >= 100
    assert sum(np.isfinite(r["brute_dist"]) for r in rows.values()) >= 50


@pytest.mark.parametrize("kind,place,n", [
    ("annulus with holes", "in a ring hole", 2),
    ("star of thin boxes", "between two arms", 2),
    ("ball minus half-spaces", "at the cone's apex (centre)", 2),
    ("double complements", "[-3,3]ⁿ ∩ ~(A − (B − b)), in b", 2),
    ("exact ties", "at a regular simplex hole's centre", 3),
    ("metrics of several conditions", "in a hole, κ=10000", 2),
    ("1-D sets", "in a removed interval's middle (tie)", 1),
])
def test_new6_cases_against_scip(kind, place, n):
    check_against_scip(12, kind, place, n)
