"""The seventh sweep's kinds of ``benchmarks/unseen.py`` (``--new9``), on a quick subset.

1-D sets of every leaf type (unions of 40 intervals, the outside of a quadratic, redundant
rows, intersections of unions of intervals), an ellipsoid minus overlapping rotated boxes,
simplices and a random polytope, the unbounded outside of three infinite cylinders (singular
ellipsoids) whose axes cross, intersections of three or four unions of mixed pieces,
complements of unions and differences of differences (islands in a hole), grids of adjacent
boxes sharing faces (and with 1e-6 gaps), duplicate and coincident leaves (and empty members),
points 1e6–1e8 away, metrics of spread 1e8, unions of 1 000 balls, rotated boxes or
ellipsoids and a box minus 1 000 balls, triangulations (a fan of triangles, a cube's Kuhn
simplices) with one simplex missing; with copies ×1e-3 / ×1e3 / +1e3.

Each answer is certified, in the set by the independent membership test of ``tests/oracle.py``,
no farther than a sampled member, a moved copy's distance is the scale times the original's;
where the kind gives an exact distance (the nearest member of a union of convex pieces, each
projected by hand; a 1-D set's nearest breakpoint) it is that within 1e-8; the empty sets are
proved empty, as SCIP does; SCIP agrees on the cases below.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import oracle  # noqa: E402
import unseen  # noqa: E402
from unseen_checks import certify_subset, check_against_scip, smallest_dim_subset  # noqa: E402

import proxreg as pr  # noqa: E402

_MANY = "1 000–5 000 leaves of other shapes"
_KINDS = tuple(k for k in unseen._NEW9_KINDS if k != _MANY)


def _is_empty_case(c):
    return "empty" in c["place"] and "member" not in c["place"]


def test_new9_kinds_build_and_are_reproducible():
    a = unseen.make_cases(5, True, set(unseen._NEW9_KINDS))
    b = unseen.make_cases(5, True, set(unseen._NEW9_KINDS))
    base = {c["kind"] for c in a if "base" not in c}
    assert base == set(unseen._NEW9_KINDS) and len(base) >= 11
    assert any("×1e-3" in c["kind"] for c in a) and any("+1e3" in c["kind"] for c in a)
    assert sum(c.get("exact") is not None for c in a) >= 80
    for p, q in zip(a, b, strict=True):
        assert p["kind"] == q["kind"] and np.array_equal(p["x"], q["x"])
        assert p["K"].to_dict() == q["K"].to_dict()
        assert (p["exact"] is None) == (q["exact"] is None)


def test_new9_quick_subset_is_certified_against_brute_force_exact_distances_and_copies():
    cases, sub = smallest_dim_subset(19, _KINDS)
    rows = certify_subset(cases, [(i, c) for i, c in sub if not _is_empty_case(c)])
    assert len(rows) >= 150
    assert sum(np.isfinite(r["brute_dist"]) for r in rows.values()) >= 100
    # the closed forms: certify_subset fails on INEXACT (1e-8 of the distance) and WRONG
    ex = [r for r in rows.values() if math.isfinite(r["exact"])]
    assert len(ex) >= 60
    for r in ex:
        assert abs(r["dist"] - r["exact"]) <= 1e-8 * max(r["exact"], r["size"]) + 2 * r[
            "feas_tol"], r


def test_new9_empty_sets_are_proved_empty_as_scip_does():
    cases = [c for c in unseen.make_cases(19, True, set(_KINDS))
             if _is_empty_case(c) and "base" not in c]
    assert len(cases) >= 3
    for c in cases:
        row = unseen.run_case(c, 20, False, 0, None)
        assert row["status"] == "empty", (c["kind"], c["place"], row)
        assert row["scip_status"] == "infeasible", (c["kind"], c["place"], row)
        assert row["certified"] and not row["flags"], row


def test_many_leaves_unions_of_balls_boxes_ellipsoids_match_their_closed_forms():
    """1 000 balls (between them, far), a box minus 1 000 disjoint balls, 1 000 rotated boxes
    and 500 ellipsoids: the distance is the nearest member's (each projected by hand)."""
    cases = unseen.make_cases(19, True, {_MANY})
    assert len(cases) == 5
    for c in cases:
        r = pr.project(c["K"], c["x"])
        assert r.status is pr.Status.OPTIMAL, (c["place"], r)
        assert abs(r.distance - c["exact"]) <= 1e-8 * max(c["exact"], 1.0) + 2 * r.feas_tol, (
            c["place"], r.distance, c["exact"])
        assert r.lower_bound <= c["exact"] + 1e-9
        assert oracle.is_member(c["K"], r.x[None], 2 * r.feas_tol + 1e-12)[0], c["place"]


def test_exact_references_are_right_on_small_cases():
    """The sweep's own closed forms against an independent convex solver (cvxpy): the
    ellipsoid projection by the secular equation, the polytope by active-set enumeration."""
    import cvxpy as cp

    rng = np.random.default_rng(91)
    for n in (2, 3, 5):
        for _ in range(3):
            c = rng.normal(size=n)
            P = unseen.rotated_spd(rng, n, 0.2, 2.0)
            x = c + 3 * rng.normal(size=n)
            y = cp.Variable(n)
            cp.Problem(cp.Minimize(cp.sum_squares(y - x)),
                       [cp.quad_form(y - c, P) <= 1]).solve(solver=cp.CLARABEL)
            assert unseen._proj_ellipsoid(x, c, P) == pytest.approx(
                float(np.linalg.norm(y.value - x)), rel=1e-6, abs=1e-6)
            S = unseen.simplex(rng, c, 0.5)
            cp.Problem(cp.Minimize(cp.sum_squares(y - x)), [S.A @ y <= S.b]).solve(
                solver=cp.CLARABEL)
            assert unseen._proj_polytope(x, S.A, S.b) == pytest.approx(
                float(np.linalg.norm(y.value - x)), rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("kind,place,n", [
    ("ellipsoid − rotated boxes, simplices, polytope", "where two rotated boxes overlap", 2),
    ("outside infinite cylinders (unbounded)", "union − balls, far off the axes", 3),
    ("∩ of 3–4 unions", "anywhere", 2),
    ("complements of unions, nested differences", "in the hole, beside an island", 2),
    ("duplicate and coincident leaves", "×3 union − ×3 hole, in the hole", 3),
    ("metrics of spread 1e8", "box − balls, in a hole, diag 1e-4…1e4", 2),
])
def test_new9_cases_agree_with_scip(kind, place, n):
    check_against_scip(19, kind, place, n)
