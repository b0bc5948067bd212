"""Several quadric leaves active together with polyhedral rows (proxreg/engine/cuts.py's joint
dual on the subspace of the active rows), and the single-quadric solve's active sets in a search.

Oracles: cvxpy/Clarabel on the convex problem ``min ‖y - x‖`` (norm objective, 1e-10), SCIP on
the json corner of the third sweep. Before the joint dual on a subspace, two ellipsoids ∩ a
half-space with the point 50 away in 10-D ended ``UNKNOWN`` at the cut loop's 60-round cap
(4–7 of 8 draws)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import proxreg as pr

cp = pytest.importorskip("cvxpy")

ROOT = Path(__file__).resolve().parent


def _rot(rng, n):
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    return Q


def _ellipsoid(rng, n, c):
    R = _rot(rng, n)
    ax = rng.uniform(0.6, 1.4, n)
    return pr.Ellipsoid(c, R @ np.diag(1 / ax**2) @ R.T)


def _case(rng, n, kind):
    c = np.zeros(n)
    u = rng.normal(size=n)
    u /= np.linalg.norm(u)
    if kind == "cylinder ∩ ball":
        P = np.eye(n)
        P[-1, -1] = 0.0
        L = [pr.Ellipsoid(c, P), pr.Ball(c + 0.3 * np.eye(n)[-1], 1.2)]
    else:
        L = [_ellipsoid(rng, n, rng.uniform(-0.2, 0.2, n))
             for _ in range(3 if kind == "three ellipsoids" else 2)]
    if kind == "two ellipsoids ∩ box":
        L.append(pr.Box(-0.5 * np.ones(n), 0.5 * np.ones(n)))
    else:  # a half-space facing the point, through the leaves
        L.append(pr.Halfspace(-u + 0.3 * rng.normal(size=n), -0.1))
    K = L[0]
    for M in L[1:]:
        K = K & M
    return K, L, u


def _cvx(L, x):
    n = x.size
    y = cp.Variable(n)
    cons = []
    for S in L:
        if isinstance(S, pr.Ball):
            cons.append(cp.sum_squares(y - S.center) <= S.radius**2)
        elif isinstance(S, pr.Ellipsoid):
            cons.append(cp.quad_form(y - S.center, cp.psd_wrap(S.shape)) <= 1.0)
        elif isinstance(S, pr.Box):
            cons += [y >= S.lo, y <= S.hi]
        else:
            cons.append(S.a @ y <= S.b)
    p = cp.Problem(cp.Minimize(cp.norm(y - x, 2)), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    assert p.status in ("optimal", "optimal_inaccurate")
    return float(p.value)


@pytest.mark.parametrize("kind", ["two ellipsoids ∩ half-space", "cylinder ∩ ball",
                                  "two ellipsoids ∩ box", "three ellipsoids"])
@pytest.mark.parametrize("n", [3, 10])
def test_several_quadrics_with_rows_far_and_near(kind, n):
    for s in range(4):
        rng = np.random.default_rng([n, s, len(kind)])
        K, L, u = _case(rng, n, kind)
        for dist in (50.0, 2.0):
            x = dist * u
            r = pr.project(K, x)
            ref = _cvx(L, x)
            assert r.lower_bound <= ref + 1e-8 * (1 + ref)
            assert r.status is pr.Status.OPTIMAL, (kind, n, s, dist, r.gap, r.qp_solves)
            assert r.distance == pytest.approx(ref, rel=1e-7, abs=1e-9)
            assert K.contains(r.x, tol=1e-8)
            if dist == 50.0:
                # the cut loop took its 60-round cap here; the joint dual a few QPs
                assert r.qp_solves <= 12, (kind, n, s, r.qp_solves)


def test_json_corner_single_quadric_active_sets():
    """Box ∩ disc minus a polytope and an ellipsoid (2-D): the single-quadric solve reads the
    rows' own active set first; where that is a vertex it tries it without each row (no QP)
    instead of leaving the node to the cut loop (69 QPs with the rows-first QP alone, 35 before
    it; the same 11 nodes). SCIP's distance is the oracle."""
    d = json.loads((ROOT / "data" / "leaf8_json_corner_2d.json").read_text())
    K = pr.from_dict(d["set"])
    x = np.array(d["x"])
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(d["scip"], abs=1e-8)
    assert r.qp_solves <= 55, r.qp_solves


@pytest.mark.parametrize("decades", [1.5, 2])
def test_eccentric_ellipsoid_beside_its_thin_side(decades):
    """One rotated ellipsoid with semi-axes 10^-d … 10^d and the point beside its thin side:
    the secular candidate lands on the leaf to the pencil frame's rounding, which the leaf's
    own residual read as a violation of a few ``feas_tol`` (``UNKNOWN`` with no point, 7 of 60
    draws at d = 2). cvxpy (Clarabel, norm objective) is the oracle."""
    for n in (3, 5, 8):
        for s in range(8):
            rng = np.random.default_rng([int(10 * decades), n, s])
            R = _rot(rng, n)
            ax = np.logspace(-decades, decades, n)
            c = rng.uniform(-0.2, 0.2, n)
            K = pr.Ellipsoid(c, R @ np.diag(1 / ax**2) @ R.T)
            for x in (c + 0.5 * R[:, 0] + 3 * R[:, -1], c + 2.0 * R[:, 0] - 0.5 * R[:, -1]):
                r = pr.project(K, x)
                ref = _cvx([K], x)
                assert r.status is pr.Status.OPTIMAL, (n, s, r.message)
                assert r.distance == pytest.approx(ref, rel=1e-6, abs=1e-9)
                assert r.lower_bound <= ref + 1e-7 * (1 + ref)


def test_a_union_of_ellipsoids_does_not_import_scipy(tmp_path):
    """The pencil frames of quadric leaves are numpy's (Cholesky and ``eigh``): scipy's
    generalized ``eigh`` cost ~0.7 s of import on the first call of a union of two ellipsoids."""
    import os
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code = (
        "import sys, numpy as np, proxreg as pr\n"
        "E = pr.Ellipsoid\n"
        "K = E([0, 0], np.diag([1.0, 4.0])) | E([1.5, 0], np.diag([4.0, 1.0]))\n"
        "r = pr.project(K, [3.0, 3.0])\n"
        "assert r.status is pr.Status.OPTIMAL, r\n"
        "W = np.array([[2.0, 0.3], [0.3, 1.0]])\n"
        "r = pr.project(K, [3.0, 3.0], metric=W)\n"
        "assert r.status is pr.Status.OPTIMAL, r\n"
        "print(' '.join(sorted(sys.modules)))\n")
    env = dict(os.environ, PYTHONPATH=root)
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path, check=True,
                         capture_output=True, text=True).stdout.split()
    assert "proxreg.project" in out
    assert [m for m in out if m.split(".")[0] == "scipy"] == []


def test_numpy_pencil_frame():
    from proxreg.sets.quadratic import eigh_pencil

    rng = np.random.default_rng(86)
    for n in (2, 5, 9):
        A = rng.normal(size=(n, n))
        Q = A @ A.T * np.diag(np.logspace(-3, 3, n)).sum() / n
        B = rng.normal(size=(n, n))
        W = B @ B.T + 0.1 * np.eye(n)
        for WW in (None, W):
            lam, V = eigh_pencil(Q, WW)
            Wm = np.eye(n) if WW is None else WW
            assert np.allclose(V.T @ Wm @ V, np.eye(n), atol=1e-10)
            assert np.allclose(V.T @ Q @ V, np.diag(lam), atol=1e-9 * np.abs(lam).max())
    with pytest.raises(np.linalg.LinAlgError):
        eigh_pencil(np.eye(2), -np.eye(2))
