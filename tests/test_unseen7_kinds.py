"""The fifth sweep's kinds of ``benchmarks/unseen.py`` (``--new7``), on a quick subset.

The seed's cylinder ``θ₁² + … + θₙ₋₁² <= k`` (a singular ``Ellipsoid``) ∩ a trust region minus
unsafe ellipsoids in a Fisher-like metric (10-D), intersections of two differences
``(A − B) ∩ (C − D)``, nested ``((A − B) ∪ C) − D``, ``Quadratic`` leaves (a paraboloid bowl, its
outside, a union of two), polytopes with 60–300 redundant rows (as the set and as a hole),
degenerate inputs (a 1e-4 hole, flat boxes, a hole written three times, a box or ball minus
itself), a set read from hand-written JSON text, crossing elliptic cylinders, a union of
shells, a checkerboard of touching boxes, a slab 2e-3 thick with holes, points on a leaf's axis
or centre, a tube of balls, diagonal and dense weighted metrics, unions of boxes with holes,
nested differences 6–10 deep, convex-hull obstacles of point clouds, rows scaled by 1e-6 … 1e6,
a tree minus itself, the whole space as ``B ∪ ~B`` minus a hole, boxes sharing a face, two curved
convex leaves intersected (3-D here: 10-D points 50 away are open, see the defects file);
and copies ×1e-3 / ×1e3 / +1e3. Each answer is certified, its point is in the set by the
independent membership test of ``tests/oracle.py``, its distance is no larger than a sampled
member's, a moved copy's distance is the scale times the original's, and SCIP agrees on the
cases below.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import unseen  # noqa: E402
from unseen_checks import certify_subset, check_against_scip, smallest_dim_subset  # noqa: E402

import proxreg as pr  # noqa: E402


def test_new7_kinds_build_and_are_reproducible():
    a = unseen.make_cases(5, True, set(unseen._NEW7_KINDS))
    b = unseen.make_cases(5, True, set(unseen._NEW7_KINDS))
    base = {c["kind"] for c in a if "base" not in c}
    assert base == set(unseen._NEW7_KINDS) and len(base) >= 20
    assert any("×1e-3" in c["kind"] for c in a) and any("+1e3" in c["kind"] for c in a)
    for p, q in zip(a, b, strict=True):
        assert p["kind"] == q["kind"] and np.array_equal(p["x"], q["x"])
        assert p["K"].to_dict() == q["K"].to_dict()


def test_new7_quick_subset_is_certified_against_brute_force_and_its_copies():
    cases, sub = smallest_dim_subset(17, unseen._NEW7_KINDS)
    rows = certify_subset(cases, sub)
    assert len(rows) >= 150
    assert sum(np.isfinite(r["brute_dist"]) for r in rows.values()) >= 100


def test_degenerate_sets_have_their_closed_form_distances():
    """A box minus itself is its surface, a ball minus itself its sphere: distances by hand."""
    rng = np.random.default_rng(3)
    for n in (2, 3, 6):
        x = rng.uniform(-0.6, 0.6, n)
        B = pr.Box(-np.ones(n), np.ones(n))
        r = pr.project(B - pr.Box(-np.ones(n), np.ones(n)), x)
        assert r.status is pr.Status.OPTIMAL
        assert abs(r.distance - (1 - np.abs(x).max())) <= 1e-9
        c = rng.normal(size=n)
        for y in (c + 0.3 * np.eye(n)[0], c + 1.5 * np.eye(n)[-1]):
            r = pr.project(pr.Ball(c, 0.8) - pr.Ball(c, 0.8), y)
            assert r.status is pr.Status.OPTIMAL
            assert abs(r.distance - abs(np.linalg.norm(y - c) - 0.8)) <= 1e-9


@pytest.mark.parametrize("kind,place,n", [
    ("(A − B) ∩ (C − D)", "in both holes", 2),
    ("((A − B) ∪ C) − D", "at the first hole's centre", 3),
    ("quadratic leaves", "in the bowl's hole", 2),
    ("redundant polytope rows", "at the redundant hole's centre", 2),
    ("hand-written JSON", "in the ball hole", 2),
    ("olympic rings", "at a ring's centre", 2),
    ("point on a leaf's axis or centre", "at a rotated box hole's centre", 2),
    ("weighted: diagonal and dense W", "in a hole, dense W", 2),
    ("matryoshka (nested differences)", "in a middle removed ring", 2),
    ("convex-hull obstacles", "in the first hull", 2),
    ("badly scaled rows", "in the scaled hole", 2),
])
def test_new7_cases_against_scip(kind, place, n):
    check_against_scip(17, kind, place, n)
