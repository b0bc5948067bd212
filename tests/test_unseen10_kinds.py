"""The eighth sweep's kinds of ``benchmarks/unseen.py`` (``--new10``), on a quick subset.

Moving obstacles in space-time (boxes per time slot, sheared prisms, a metric that makes time
dear), intersections of 3–6 ellipsoids (and their outside), a 50-D ball minus a few mixed holes,
obstacle fields of mixed shapes (boxes, rotated boxes, balls, ellipsoids, capped cylinders,
polytopes), parking lots of rotated boxes, unions of slabs in a box, a robot arm's workspace
(an annulus ∩ a sector minus obstacles), natural-gradient steps in a logistic regression's
Fisher metric, 10–20-D polytope holes, sensor coverage (unions of sectors and lenses), range
rings (intersections of spherical shells), consecutive points along a path, a CPO-like step
(a Fisher-shaped trust region ∩ cost half-spaces), ellipsoids ∩ a polytope, unions of
ellipsoids and an ellipsoid minus ellipsoids in 10-D; with copies ×1e-3 / ×1e3 / +1e3.

Each answer is certified, in the set by the independent membership test of ``tests/oracle.py``,
no farther than a sampled member, a moved copy's distance is the scale times the original's;
SCIP agrees on the cases below. What is still open (a 50-D point enclosed by three holes, holes
that are an ellipsoid ∩ rows) is in ``tests/test_unseen10_defects.py``.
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

_HIGH = "50–200-D with few mixed holes"
_KINDS = tuple(k for k in unseen._NEW10_KINDS if k != _HIGH)


def test_new10_kinds_build_and_are_reproducible():
    a = unseen.make_cases(5, True, set(unseen._NEW10_KINDS))
    b = unseen.make_cases(5, True, set(unseen._NEW10_KINDS))
    base = {c["kind"] for c in a if "base" not in c}
    assert base == set(unseen._NEW10_KINDS) and len(base) >= 16
    assert any("×1e-3" in c["kind"] for c in a) and any("+1e3" in c["kind"] for c in a)
    assert not any(c["kind"].startswith(_HIGH + " ") for c in a)  # no copies in quick mode
    for p, q in zip(a, b, strict=True):
        assert p["kind"] == q["kind"] and np.array_equal(p["x"], q["x"])
        assert p["K"].to_dict() == q["K"].to_dict()
        assert (p["W"] is None) == (q["W"] is None)


def test_new10_quick_subset_is_certified_against_brute_force_and_copies():
    cases, sub = smallest_dim_subset(29, _KINDS)
    rows = certify_subset(cases, sub)
    assert len(rows) >= 200
    assert sum(np.isfinite(r["brute_dist"]) for r in rows.values()) >= 120
    assert {r["engine"] for r in rows.values()} >= {"active-set", "closed-form", "daqp"}


def test_new10_high_dim_ball_minus_few_holes_outside_and_in_one_hole():
    """The 50-D ball minus a rotated ellipsoid, a rotated box and a ball (maybe a simplex):
    the point outside the ball, and in the ball hole only."""
    cases = [c for c in unseen.make_cases(29, True, {_HIGH}) if c["place"] != "in the holes"]
    rows = certify_subset(cases, list(enumerate(cases)))
    assert len(rows) == 2


@pytest.mark.parametrize("kind,place,n", [
    ("space-time: moving obstacles", "inside a moving obstacle", 3),
    ("∩ of 3–6 ellipsoids", "far", 2),
    ("parking lot of rotated boxes", "in a car", 2),
    ("unions of slabs in a box", "at a crossing", 2),
    ("arm workspace: annulus ∩ sector − obstacles", "in an obstacle", 2),
    ("range rings (∩ of shells)", "at a beacon", 2),
    ("a path through obstacles", "step 2 of 8", 2),
    ("∩ of ellipsoids ∩ polytope", "just outside", 3),
])
def test_new10_cases_agree_with_scip(kind, place, n):
    check_against_scip(29, kind, place, n)


def test_capped_cylinder_boundary_samples_lie_on_it():
    """The harness's boundary sampler of a singular ellipsoid (an infinite cylinder, as the
    capped cylinders use) gives points on the cylinder, the first one beside the point."""
    rng = np.random.default_rng(3)
    for n in (2, 3, 5):
        v = unseen._unit(rng, n)
        C = unseen._line_cylinder(rng.normal(size=n), v, 0.3)
        x = C.center + 2.0 * v + 0.1 * unseen._perp(rng, v)
        P = unseen._boundary_points(C, x, rng, 20)
        assert P.shape == (21, n) and np.all(np.isfinite(P))
        Z = P - C.center
        np.testing.assert_allclose(np.einsum("ij,jk,ik->i", Z, C.shape, Z), 1.0, rtol=1e-9)
        assert np.linalg.norm(P[0] - x) == pytest.approx(0.3 - 0.1, rel=1e-9)
        assert pr.Complement(C).contains(P[0] + 1e-6 * (P[0] - x))
