"""The ninth sweep's kinds of ``benchmarks/unseen.py`` (``--new11``), on a quick subset.

A convex polygonal room (or an L of two boxes) minus 10–40 rotated rectangles, a maze whose free
space is a union of corridor boxes, a configuration space (joint-limit box) minus ellipsoidal
and two-joint cylindrical self-collision zones, a field-of-view cone (a tilted second-order cone
as a ``CvxpySet``) ∩ a box minus occluders, a union of convex hulls of point clouds, an
off-centre annulus and points exactly on boundaries, corners and tangencies (exact distances),
a trust region ∩ linearised rows minus obstacles, tiny (1e-3) and huge (300) holes together in
a ±1e3 box, a point inside 10–30 overlapping holes of four shapes, 500–2 000 holes mostly far,
the probability simplex (an affine slice, no interior) and the budget set minus forbidden
mixtures, a linear Gaussian policy's natural-gradient step in its Fisher metric, the free space
of a lidar scan (a union of 36–180 triangles), 50-D budgets minus holes, and a multi-agent
safety filter (pairwise separations as outsides of elliptic cylinders); with copies ×1e-3 /
×1e3 / +1e3.

Each answer is certified, in the set by the independent membership test of ``tests/oracle.py``,
no farther than a sampled member, equal to the closed form where a kind has one, and a moved
copy's distance is the scale times the original's; SCIP agrees on the cases below (SCIP runs
out of time on the cone and the multi-agent sets: those are judged by sampled members and, in
``tests/test_unseen11_defects.py``, closed forms); the lidar fan against the exact distance to
each triangle, the 500-hole field against SCIP on the holes near the point. What is still open
is in ``tests/test_unseen11_defects.py``.
"""

from __future__ import annotations

import sys
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import oracle  # noqa: E402
import unseen  # noqa: E402
from unseen_checks import certify_subset, check_against_scip, smallest_dim_subset  # noqa: E402

import proxreg as pr  # noqa: E402

_FAR = "500–2 000 holes, mostly far"
_LIDAR = "lidar fan (union of triangles)"
_KINDS = tuple(k for k in unseen._NEW11_KINDS if k not in (_FAR, _LIDAR))


def test_new11_kinds_build_and_are_reproducible():
    # (the kinds cheapest to build: the others' generators share the same per-kind streams)
    kinds = set(unseen._NEW11_KINDS) - {_FAR, _LIDAR, "field-of-view cone (CvxpySet) − occluders",
                                        "polygon room − rotated rectangles"}
    a = unseen.make_cases(5, True, kinds)
    b = unseen.make_cases(5, True, kinds)
    base = {c["kind"] for c in a if "base" not in c}
    assert base == kinds and len(unseen._NEW11_KINDS) >= 16
    assert not any(c["kind"].startswith("50–200-D") and "base" in c for c in a)  # no copies
    assert any("×1e-3" in c["kind"] for c in a) and any("+1e3" in c["kind"] for c in a)
    for p, q in zip(a, b, strict=True):
        assert p["kind"] == q["kind"] and np.array_equal(p["x"], q["x"])
        assert (p["W"] is None) == (q["W"] is None)
        assert p["K"].to_dict() == q["K"].to_dict()


# kinds whose oracle is slow (a box per polytope, 2n LPs each): their first two placements only
_TWO_PLACES = {"union of convex hulls", "polygon room − rotated rectangles"}


@pytest.mark.parametrize("kind", _KINDS)
def test_new11_kind_is_certified_against_brute_force_closed_forms_and_copies(kind):
    cases, sub = smallest_dim_subset(29, [kind])
    if kind in _TWO_PLACES:
        places = list(dict.fromkeys(c["place"] for _, c in sub))[:2]
        sub = [(i, c) for i, c in sub if c["place"] in places]
    rows = certify_subset(cases, sub)
    assert len(rows) >= 2
    if "(exact)" in kind:
        assert all(np.isfinite(r["exact"]) for r in rows.values())


def _dist_triangle(x, T):
    """The exact distance from ``x`` to the triangle ``T`` (a 3-row polytope): 0 inside, else
    the nearest of its three edges (segments between the rows' pairwise crossings)."""
    A, b = T.A, T.b
    if np.all(A @ x <= b):
        return 0.0
    V = [np.linalg.solve(A[[i, j]], b[[i, j]]) for i, j in ((0, 1), (1, 2), (2, 0))]
    best = np.inf
    for i in range(3):
        p, q = V[i], V[(i + 1) % 3]
        t = np.clip((x - p) @ (q - p) / ((q - p) @ (q - p)), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(x - p - t * (q - p))))
    return best


def test_lidar_fan_against_the_exact_distance_to_each_triangle():
    rng = np.random.default_rng([29, zlib.crc32(_LIDAR.encode())])
    for place, K, x, _ in unseen.k11_lidar_fan(rng, 2) + unseen.k11_lidar_fan(rng, 2):
        exact = min(_dist_triangle(x, T) for T in K.sets)
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL, (place, r)
        assert abs(r.distance - exact) <= 1e-9 * max(1.0, exact), (place, r.distance, exact)
        assert r.lower_bound <= exact + 1e-12
        assert oracle.is_member(K, r.x[None], 2 * r.feas_tol)[0]


def test_many_far_holes_against_scip_on_the_holes_near_the_point():
    """A ±50 box minus ~600 holes: SCIP on the box minus the holes within reach of the answer
    (a superset of K that agrees with it on that ball); its answer lies in K, so it is K's."""
    rng = np.random.default_rng([4, zlib.crc32(_FAR.encode())])
    place, K, x, _ = unseen.k11_many_far_holes(rng, 2)[0]
    assert place == "in a near hole" and len(K.sets) > 500
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL, r
    assert oracle.is_member(K, r.x[None], 2 * r.feas_tol)[0]
    box, holes = K.sets[0], [c.set for c in K.sets[1:]]
    reach = r.distance + 0.5
    near = [h for h in holes if np.linalg.norm(np.clip(x, *(
        (h.lo, h.hi) if isinstance(h, pr.Box) else (h.center - h.radius, h.center + h.radius)))
        - x) <= reach]
    assert 3 <= len(near) < 20
    Kl = pr.Intersection(box, *[pr.Complement(h) for h in near])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ys, ds, st = oracle.scip_project(Kl, x, time_limit=20, gap=1e-9, ub_point=r.x)
    assert st in ("optimal", "gaplimit") and ds <= reach
    assert oracle.is_member(K, np.asarray(ys, float)[None], 1e-7)[0]
    assert abs(r.distance - ds) <= 1e-6 * ds + 1e-7
    assert r.lower_bound <= ds + 1e-6 * ds + 1e-7


@pytest.mark.parametrize("kind,place,n", [
    ("polygon room − rotated rectangles", "in the overlap of two", 2),
    ("maze (union of corridor boxes)", "in a wall", 3),
    ("C-space: joint limits − self-collision", "between two zones", 3),
    ("union of convex hulls", "far", 2),
    ("trust region ∩ rows − obstacles", "the gradient step", 3),
    ("tiny and huge features", "in the huge hole", 2),
    ("tiny and huge features", "in a tiny hole", 2),
    ("probability simplex − forbidden mixtures", "logits off the simplex", 3),
    ("probability simplex − forbidden mixtures", "in a forbidden mixture", 3),
    ("Gaussian-policy Fisher step", "natural-gradient step", 6),
])
def test_new11_cases_agree_with_scip(kind, place, n):
    check_against_scip(29, kind, place, n)
