"""The sixth sweep's kinds of ``benchmarks/unseen.py`` (``--new8``), on a quick subset.

Lenses (intersections of 3–12 balls), two curved convex leaves with polyhedral rows and the
point far away, unions of curved pieces (ellipsoids, a rotated elliptic cylinder) with holes,
ellipsoidal shells, a box minus ``n + 1`` balls whose spheres meet in one isolated point, a set
read from JSON with every leaf and node type, dense convex hulls (hundreds of facets),
rank-deficient ellipsoids (slabs, cylinders around planes), very eccentric ellipsoids,
lower-dimensional polytopes written as rows, and points exactly on holes' boundaries; with
copies ×1e-3 / ×1e3 / +1e3. Each answer is certified, in the set by the independent membership
test of ``tests/oracle.py``, no farther than a sampled member, a moved copy's distance is the
scale times the original's; where a closed form or an independent convex solver (cvxpy) gives
the distance, it is that; SCIP agrees on the cases below. (The 200–500-D kind is in
``test_unseen8_defects.py``.)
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

_KINDS = tuple(k for k in unseen._NEW8_KINDS if k != "200–500-D")


def test_new8_kinds_build_and_are_reproducible():
    a = unseen.make_cases(5, True, set(unseen._NEW8_KINDS))
    b = unseen.make_cases(5, True, set(unseen._NEW8_KINDS))
    base = {c["kind"] for c in a if "base" not in c}
    assert base == set(unseen._NEW8_KINDS) and len(base) >= 12
    assert any("×1e-3" in c["kind"] for c in a) and any("+1e3" in c["kind"] for c in a)
    for p, q in zip(a, b, strict=True):
        assert p["kind"] == q["kind"] and np.array_equal(p["x"], q["x"])
        assert p["K"].to_dict() == q["K"].to_dict()


def test_new8_quick_subset_is_certified_against_brute_force_and_its_copies():
    cases, sub = smallest_dim_subset(18, _KINDS)
    # (an eccentric ellipsoid's tolerance is judged against its longest semi-axis below)
    rows = certify_subset(cases, sub, allow={"eccentric ellipsoids": {"LOOSE"}})
    assert len(rows) >= 150
    assert sum(np.isfinite(r["brute_dist"]) for r in rows.values()) >= 100


def _cvx_distance(x, balls=(), ellipsoids=(), A=None, b=None):
    """The distance from ``x`` to an intersection of balls, ellipsoids and rows ``A y <= b``,
    by cvxpy (Clarabel): an independent convex solver."""
    import cvxpy as cp

    y = cp.Variable(x.size)
    cons = [cp.norm(y - B.center) <= B.radius for B in balls]
    cons += [cp.quad_form(y - E.center, E.shape) <= 1 for E in ellipsoids]
    if A is not None:
        cons.append(A @ y <= b)
    prob = cp.Problem(cp.Minimize(cp.sum_squares(y - x)), cons)
    prob.solve(solver=cp.CLARABEL)
    return float(np.sqrt(max(prob.value, 0.0)))


@pytest.mark.parametrize("n", [2, 3, 6])
def test_lenses_and_curved_leaves_with_rows_match_an_independent_convex_solver(n):
    """A lens of m balls and two ellipsoids ∩ a half-space: convex, so cvxpy's answer is the
    distance (to its own accuracy, 1e-6 relative)."""

    rng = np.random.default_rng([8, n])
    for _ in range(3):
        c0 = rng.uniform(-0.5, 0.5, n)
        m = int(rng.integers(3, 10))
        L = unseen._ball_lens(rng, n, m, c0)
        balls = _lens_balls(L)
        assert len(balls) == m
        E1 = pr.Ellipsoid(c0, unseen.rotated_spd(rng, n, 0.6, 1.4))
        E2 = pr.Ellipsoid(c0 + 0.3 * unseen._unit(rng, n), unseen.rotated_spd(rng, n, 0.6, 1.4))
        a = unseen._unit(rng, n)
        K = E1 & E2 & pr.Halfspace(a, float(a @ c0))
        for far in (1.5, 10.0, 50.0):
            x = c0 + far * unseen._unit(rng, n)
            r = pr.project(L, x)
            ref = _cvx_distance(x, balls=balls)
            assert r.status is pr.Status.OPTIMAL
            assert abs(r.distance - ref) <= 1e-6 * (1 + ref), (n, far, r.distance, ref)
            r = pr.project(K, x)
            ref = _cvx_distance(x, ellipsoids=(E1, E2), A=a[None], b=np.array([a @ c0]))
            assert r.status is pr.Status.OPTIMAL
            assert abs(r.distance - ref) <= 1e-6 * (1 + ref), (n, far, r.distance, ref)
            assert bool(K.contains(r.x, tol=r.feas_tol))


def _lens_balls(L):
    """Every ball of a (nested) intersection of balls."""
    out = []
    for S in L.sets:
        out += _lens_balls(S) if isinstance(S, pr.Intersection) else [S]
    return out


@pytest.mark.parametrize("n", [2, 3, 5, 10])
def test_closed_form_distances_of_the_new_kinds(n):
    """Distances known by hand: the centre of an ellipsoidal shell whose inner ellipsoid is the
    outer one halved (the inner shortest semi-axis), a box minus a slab from its mid-plane (the
    slab's half-width), the isolated point of n + 1 holes from a point near it (the distance to
    it), a flat polygon from a point off its plane (the offset, when the foot is inside)."""
    rng = np.random.default_rng([81, n])
    for _ in range(3):
        # ellipsoidal shell: an ellipsoid minus its copy at half size, from the centre
        c = rng.uniform(-0.5, 0.5, n)
        S = unseen.rotated_spd(rng, n, 1.0, 2.0)
        r = pr.project(pr.Ellipsoid(c, S) - pr.Ellipsoid(c, 4.0 * S), c)
        assert r.status is pr.Status.OPTIMAL
        assert abs(r.distance - 0.5 / np.sqrt(np.linalg.eigvalsh(S).max())) <= 1e-9
        # box minus a slab (a rank-1 ellipsoid), from its mid-plane
        a = unseen._unit(rng, n)
        w = rng.uniform(0.1, 0.3)
        x = 0.2 * unseen._perp(rng, a) * (n > 1)
        r = pr.project(pr.Box(-np.ones(n), np.ones(n)) - pr.Ellipsoid(np.zeros(n),
                                                                       np.outer(a, a) / w**2), x)
        assert r.status is pr.Status.OPTIMAL
        assert abs(r.distance - w) <= 1e-9, (r.distance, w)
        # the isolated point p of n + 1 holes whose spheres pass through it
        p = rng.uniform(-0.3, 0.3, n)
        U = rng.standard_normal((n + 1, n))
        U -= U.mean(axis=0)
        U /= np.linalg.norm(U, axis=1, keepdims=True)
        K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
        for u in U:
            rad = rng.uniform(0.5, 0.9)
            K = K - pr.Ball(p + rad * u, rad)
        x = p + 1e-3 * unseen._unit(rng, n)
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
        if not K.contains(x):
            assert abs(r.distance - np.linalg.norm(x - p)) <= 1e-9, (r.distance, r.x, p)
            assert np.linalg.norm(r.x - p) <= 1e-7


@pytest.mark.parametrize("n", [3, 4, 6])
def test_flat_polytope_distances_match_a_qp(n):
    """A polygon in a rotated plane written as rows (pairs ``a·y <= b``, ``−a·y <= −b``): the
    distance from points off the plane against cvxpy's QP, and the answer on the plane."""
    rng = np.random.default_rng([82, n])
    for _ in range(4):
        place, F, x, _ = unseen.k_flat_polytope(rng, n)[0]
        r = pr.project(F, x)
        ref = _cvx_distance(x, A=F.A, b=F.b)
        assert r.status is pr.Status.OPTIMAL
        assert abs(r.distance - ref) <= 1e-6 * (1 + ref), (r.distance, ref)
        assert np.abs(F.A @ r.x - F.b).min() <= 1e-9 and np.all(F.A @ r.x <= F.b + 1e-9)


@pytest.mark.parametrize("n", [2, 3, 5])
def test_eccentric_ellipsoids_are_certified_to_their_own_size(n):
    """Semi-axes 1e-2 … 1e2 (shape condition 1e8): the distance from far points agrees with
    cvxpy, and the tolerance certified with is below 1e-7 of the longest semi-axis (the default
    ``1e-9·scale_of(K)`` is set by the shortest one, 1e-2, and is not reachable in the ulps of
    coordinates 1e2 long)."""
    rng = np.random.default_rng([84, n])
    for _ in range(3):
        for place, E, x, _ in unseen.k_eccentric(rng, n)[:3]:
            r = pr.project(E, x)
            ref = _cvx_distance(x, ellipsoids=(E,))
            assert r.status is pr.Status.OPTIMAL, place
            assert abs(r.distance - ref) <= 1e-6 * (1 + ref), (place, r.distance, ref)
            assert r.feas_tol <= 1e-7 * 1e2, (place, r.feas_tol)
            assert bool(E.contains(r.x, tol=r.feas_tol))


@pytest.mark.parametrize("kind,place,n", [
    ("lenses (intersections of balls)", "outside, near", 3),
    ("curved leaves with rows (far steps)", "ellipsoid ∩ ellipsoid ∩ half-space, 50 away", 6),
    ("curved leaves with rows (far steps)", "cylinder ∩ ball ∩ 2 half-spaces, 10 away", 3),
    ("union of curved pieces − holes", "in the box hole", 2),
    ("ellipsoidal shells", "rotated inner, at its centre", 2),
    ("isolated corner of n+1 holes", "near the isolated point", 3),
    ("JSON with every leaf type", "in the ellipsoid hole", 2),
    ("dense convex hulls", "outside the hull, near a vertex", 4),
    ("rank-deficient ellipsoids", "box − slab, on the mid-plane (a tie)", 2),
    ("rank-deficient ellipsoids", "slab ∩ ball, far along a", 3),
    ("flat polytopes", "between the polygon and a ball", 3),
])
def test_new8_cases_against_scip(kind, place, n):
    check_against_scip(18, kind, place, n)


def test_metric_per_call_and_in_place_buffers_change_nothing():
    """One set object, four metrics interleaved call after call, and one metric buffer rewritten
    in place between calls: every answer equals a fresh set's in that metric."""
    rng = np.random.default_rng(83)
    for kind in ("union of curved pieces − holes", "isolated corner of n+1 holes",
                 "rank-deficient ellipsoids"):
        c = next(c for c in unseen.make_cases(18, True, {kind}) if "base" not in c)
        K, n = c["K"], c["K"].dim
        Ws = [unseen.fisher(np.random.default_rng([j, n]), n, cond)
              for j, cond in enumerate((1.0, 1e2, 1e4))]
        buf = np.empty((n, n))
        for x in (c["x"], c["x"] + rng.normal(size=n) * 0.2):
            for j in (0, 1, 2, 1, 0, 2):
                fresh = pr.project(pr.from_dict(K.to_dict()), x, metric=Ws[j])
                buf[...] = Ws[j]
                for r in (pr.project(K, x, metric=Ws[j]), pr.project(K, x, metric=buf)):
                    assert r.status is fresh.status is pr.Status.OPTIMAL
                    assert abs(r.distance - fresh.distance) <= 1e-9 * (1 + fresh.distance)
