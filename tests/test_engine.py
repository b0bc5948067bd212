"""The engine package: light import, leaf protocol, and the PSD ellipsoid (elliptic cylinder)."""

import json
import math
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

import proxreg as pr


def test_import_proxreg_does_not_import_heavy_modules():
    code = ("import sys, proxreg; heavy = [m for m in ('cvxpy', 'scipy.sparse', 'clarabel', "
            "'osqp', 'pyscipopt') if m in sys.modules]; print(','.join(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", out.stdout


# -- the PSD ellipsoid: an elliptic cylinder ---------------------------------------------------

def _cylinder(rng, n, rank):
    """A rotated elliptic cylinder: ``shape`` of the given rank, random axes and centre."""
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    w = np.zeros(n)
    w[:rank] = 1.0 / rng.uniform(0.5, 1.5, rank) ** 2
    P = (V * w) @ V.T
    c = rng.uniform(-0.5, 0.5, n)
    return pr.Ellipsoid(c, P), pr.Quadratic(P, -2 * P @ c, float(c @ P @ c - 1.0)), V, w


def _fisher(rng, n, cond):
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return (V * np.logspace(-math.log10(cond), 0.0, n)) @ V.T


@pytest.mark.parametrize("seed", range(3))
def test_cylinder_membership_and_bounding_box(seed):
    rng = np.random.default_rng(seed)
    n = 4
    E, Q, V, w = _cylinder(rng, n, 2)
    P = rng.normal(size=(2000, n)) * 2
    f = np.einsum("mi,ij,mj->m", P - E.center, E.shape, P - E.center) - 1.0
    clear = np.abs(f) > 1e-6
    np.testing.assert_array_equal(E.contains(P)[clear], (f <= 0)[clear])
    np.testing.assert_array_equal(E.contains(P)[clear], Q.contains(P)[clear])
    lo, hi = E.bounding_box()
    # a rotated axis reaches every coordinate: the box is unbounded in all of them ...
    assert np.all(np.isinf(lo)) and np.all(np.isinf(hi))
    # ... and points far along the axis are members
    axis = V[:, n - 1]
    assert E.contains(E.center + 1e6 * axis)


def test_axis_aligned_cylinder_box_is_unbounded_only_along_the_axis():
    E = pr.Ellipsoid([1.0, 2.0, 3.0], np.diag([4.0, 0.25, 0.0]))  # semi-axes 0.5, 2, ∞
    lo, hi = E.bounding_box()
    np.testing.assert_allclose(lo[:2], [0.5, 0.0])
    np.testing.assert_allclose(hi[:2], [1.5, 4.0])
    assert lo[2] == -np.inf and hi[2] == np.inf


@pytest.mark.parametrize("P, msg", [
    ([[1.0, 0.0], [0.0, -2.0]], "`shape` must be positive semidefinite and nonzero, got "
                                "smallest eigenvalue -2"),
    ([[0.0, 0.0], [0.0, 0.0]], "`shape` must be nonzero"),
])
def test_cylinder_rejects_indefinite_or_zero_shapes(P, msg):
    with pytest.raises(pr.InvalidSetError, match=re.escape(msg)):
        pr.Ellipsoid([0.0, 0.0], P)


def test_cylinder_in_the_json_format():
    d = {"type": "ellipsoid", "center": [0.0, 0.0, 0.0],
         "shape": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]}
    E = pr.from_json(json.dumps(d))
    assert isinstance(E, pr.Ellipsoid) and E.to_dict() == d
    assert E.contains([0.5, 0.5, 1e9])


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("weighted", [False, True])
def test_cylinder_projection_matches_cvxpy(seed, weighted):
    cp = pytest.importorskip("cvxpy")
    rng = np.random.default_rng(seed)
    n = 4
    E, _, _, _ = _cylinder(rng, n, 2 + seed % 2)
    W = _fisher(rng, n, 1e3) if weighted else np.eye(n)
    x = rng.normal(size=n) * 3
    r = pr.project(E, x, metric=W if weighted else None)
    assert r.status is pr.Status.OPTIMAL, r
    assert E.contains(r.x, tol=1e-9)
    y = cp.Variable(n)
    L = np.linalg.cholesky(W).T  # W = LᵀL
    prob = cp.Problem(cp.Minimize(cp.sum_squares(L @ (y - x))),
                      [cp.quad_form(y - E.center, cp.psd_wrap(E.shape)) <= 1])
    with warnings.catch_warnings():  # "inaccurate" at these tolerances; the value is checked
        warnings.simplefilter("ignore", UserWarning)
        prob.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    ref = math.sqrt(max(prob.value, 0.0))
    assert r.distance == pytest.approx(ref, rel=1e-6, abs=1e-8)
    assert r.lower_bound <= ref * (1 + 1e-9) + 1e-12


@pytest.mark.parametrize("seed", range(3))
def test_cylinder_cuts_are_valid_in_a_metric(seed):
    rng = np.random.default_rng(seed)
    n = 3
    E, _, V, w = _cylinder(rng, n, 2)
    W = _fisher(rng, n, 1e2)
    # members on the boundary: c + Σ_i u_i V_i / √w_i over the range, anything along the axis
    U = rng.normal(size=(500, 2))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    Z = E.center + (U / np.sqrt(w[:2])) @ V[:, :2].T + rng.normal(size=(500, 1)) * 5 * V[:, 2]
    for _ in range(20):
        y = rng.normal(size=n) * 4
        for metric in (None, W):
            cut = E.cut(y, 0.0, metric)
            if E.contains(y, tol=0.0):
                continue
            assert cut is not None
            a, b = cut
            assert float(a @ y) > b  # it separates y ...
            assert np.all(Z @ a <= b + 1e-9 * (1 + abs(b)))  # ... and keeps every member


def _scip_check(K, K_ref, x, metric=None):
    pytest.importorskip("pyscipopt")
    from oracle import scip_project

    r = pr.project(K, x, metric=metric)
    assert r.status is pr.Status.OPTIMAL, r
    assert K.contains(r.x, tol=1e-7)
    _, d, st = scip_project(K_ref, x, metric=metric, time_limit=120.0, gap=1e-7)
    assert st in ("optimal", "gaplimit"), st
    assert r.distance <= d + 1e-6 * d + 1e-7
    assert r.distance >= d - 1e-6 * d - 1e-7
    assert r.lower_bound <= d + 1e-6 * d + 1e-7


@pytest.mark.parametrize("seed", range(3))
def test_seed_set_spelled_with_a_psd_ellipsoid_agrees_with_scip_in_a_fisher_metric(seed):
    """The seed's set with its cylinder written as an ``Ellipsoid`` of singular shape.

    SCIP gets the same set with the cylinder as a ``Quadratic`` (another leaf, another path
    through the oracle), so the two formulations are independent.
    """
    rng = np.random.default_rng(seed)
    n, k = 5, 1.0
    P = np.diag([1.0] * (n - 1) + [0.0]) / k
    e = np.zeros(n)
    e[-1] = -1.0
    outside = pr.Complement(pr.Ball(np.zeros(n), math.sqrt(k)))
    half = pr.Halfspace(e, math.sqrt(k))
    K = outside & pr.Ellipsoid(np.zeros(n), P) & half
    K_ref = outside & pr.Quadratic(P * k, c=-k) & half
    x = rng.uniform(-1.2, 1.2, n)
    _scip_check(K, K_ref, x, metric=_fisher(rng, n, 1e2))


@pytest.mark.parametrize("seed", range(3))
def test_box_minus_a_cylinder_agrees_with_scip(seed):
    """The complement of an elliptic cylinder is a reverse-convex constraint of rank < n."""
    rng = np.random.default_rng(seed)
    n = 3
    E, Q, _, _ = _cylinder(rng, n, 2)
    box = pr.Box(-2.0 * np.ones(n), 2.0 * np.ones(n))
    x = E.center + rng.normal(size=n) * 0.2  # inside the hole
    _scip_check(box - E, box - Q, x)


# -- lazy disjunctions and pieces that cannot matter ------------------------------------------
def _ellipsoid_minus_boxes(rng, n, m, P=None):
    from oracle import random_spd

    E = pr.Ellipsoid(np.zeros(n), random_spd(rng, n, 0.3, 1.0) if P is None else P)
    boxes = []
    for _ in range(m):
        c = rng.uniform(-1.0, 1.0, n)
        w = rng.uniform(0.15, 0.4, n)
        boxes.append(pr.Box(c - w, c + w))
    K = pr.Intersection(E, *[pr.Complement(b) for b in boxes])  # E minus every box
    x = 0.5 * (boxes[0].lo + boxes[0].hi)  # inside a hole
    return K, x


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("n", [2, 3])
def test_ellipsoid_minus_ten_boxes_is_lazy_and_agrees_with_scip(seed, n):
    rng = np.random.default_rng(100 + seed)
    K, x = _ellipsoid_minus_boxes(rng, n, 10)
    assert len(K.pieces) == 1 and len(K.pieces[0].disjunctions) == 10  # not (2n)^10 pieces
    _scip_check(K, K, x)


@pytest.mark.parametrize("seed", range(2))
def test_cylinder_minus_boxes_in_a_fisher_metric_agrees_with_scip(seed):
    rng = np.random.default_rng(200 + seed)
    n = 3
    P = np.diag([1.0, 1.0, 0.0])
    K, x = _ellipsoid_minus_boxes(rng, n, 8, P=P)
    K_ref = pr.Quadratic(P, c=-1.0)
    # the same holes, with the cylinder as a Quadratic for SCIP
    K_ref = pr.Intersection(K_ref, *K.sets[1:])
    _scip_check(K, K_ref, x, metric=_fisher(rng, n, 1e2) + 0.1 * np.eye(n))


@pytest.mark.parametrize("seed", range(3))
def test_lazy_and_eager_normal_forms_give_the_same_projection(seed, monkeypatch):
    import proxreg.normal_form as nf

    rng = np.random.default_rng(300 + seed)
    K, x = _ellipsoid_minus_boxes(rng, 2, 3)  # 64 eager pieces: eager by default
    eager = pr.project(K, x)
    assert len(K.pieces) == 64
    monkeypatch.setattr(nf, "LAZY_PIECES", 1)
    K2, _ = _ellipsoid_minus_boxes(np.random.default_rng(300 + seed), 2, 3)
    assert len(K2.pieces) == 1
    lazy = pr.project(K2, x)
    assert eager.status is lazy.status is pr.Status.OPTIMAL
    assert lazy.distance == pytest.approx(eager.distance, rel=1e-7, abs=1e-9)
    assert K.contains(lazy.x, tol=1e-9)


def test_a_set_of_a_thousand_leaves_is_answered():
    rng = np.random.default_rng(7)
    n = 20
    K, x = _ellipsoid_minus_boxes(rng, n, 999)
    pieces = K.pieces
    assert len(pieces) == 1 and len(pieces[0].disjunctions) == 999
    r = pr.project(K, x, time_limit=30)
    assert r.status is pr.Status.OPTIMAL, r
    assert K.contains(r.x, tol=1e-9)
    # the ellipsoid alone is a relaxation: its projection bounds the answer from below
    assert r.distance >= pr.project(K.sets[0], x).distance - 1e-9


@pytest.mark.parametrize("seed", range(2))
def test_union_of_many_ellipsoids_and_polytopes_agrees_with_scip(seed):
    """Far members are skipped by their distance bound; the answer must not change."""
    from oracle import random_spd

    rng = np.random.default_rng(400 + seed)
    n, members = 3, []
    for _ in range(20):
        members.append(pr.Ellipsoid(rng.uniform(-6, 6, n), random_spd(rng, n, 1.0, 4.0)))
        A = rng.normal(size=(2 * n, n))
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        c = rng.uniform(-6, 6, n)
        members.append(pr.Polytope(A, A @ c + rng.uniform(0.3, 1.0, 2 * n)))
    U = pr.Union(*members)
    x = rng.uniform(-6, 6, n)
    r = pr.project(U, x)
    ref = min(pr.project(m, x).distance for m in members)  # each member is convex
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(ref, rel=1e-7, abs=1e-9)
    _scip_check(U, U, x)


def test_sets_nested_a_thousand_deep_are_evaluated_and_normalised():
    """``K = K - B`` in a loop nests intersections; membership and the normal form cope."""
    rng = np.random.default_rng(8)
    n = 3
    K = pr.Ball(np.zeros(n), 2.0)
    C = rng.uniform(-2, 2, (1000, n))
    for c in C:
        K = K - pr.Box(c - 0.05, c + 0.05)
    P = np.vstack([rng.uniform(-2.2, 2.2, (300, n)), C[:50]])  # some points in holes
    in_ball = np.linalg.norm(P, axis=1) <= 2.0 - 1e-6
    in_hole = (np.abs(P[:, None, :] - C[None]) < 0.05 - 1e-6).all(axis=2).any(axis=1)
    clear = in_ball & ~in_hole
    edge = np.linalg.norm(P, axis=1) > 2.0 + 1e-6
    np.testing.assert_array_equal(K.contains(P)[clear | edge], clear[clear | edge])
    assert not K.contains(C[:50]).any()  # box centres are removed
    lo, hi = K.bounding_box()
    np.testing.assert_allclose(lo, -2.0)
    assert len(K.pieces) == 1 and len(K.pieces[0].disjunctions) == 1000
