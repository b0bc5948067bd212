"""A convex intersection of 5–6 rotated ellipsoids (no rows) by the joint dual of its quadrics.

It went to the cut loop (the joint dual took at most 4 leaves, and with more leaves than
dimensions its Newton system is singular): 38–64 QPs, 10-D 150 ms and 20-D 300 ms against SCIP's
240 / 720 ms. The joint dual now takes up to 16 leaves in 3-D and up, with least-norm Newton steps
when more leaves are free than dimensions. Oracle: cvxpy's second-order-cone form solved by
Clarabel at tight tolerances (independent of the engine).
"""

from __future__ import annotations

import numpy as np
import pytest

import proxreg as pr
from proxreg.engine import cuts

cp = pytest.importorskip("cvxpy")


def _caps(seed, n, k, place):
    rng = np.random.default_rng([1010, 5, seed, n, k])
    leaves = []
    for _ in range(k):
        V, _ = np.linalg.qr(rng.standard_normal((n, n)))
        ax = rng.uniform(0.6, 2.0, n)
        leaves.append(pr.Ellipsoid(rng.uniform(-0.3, 0.3, n), (V / ax**2) @ V.T))
    K = leaves[0]
    for leaf in leaves[1:]:
        K = K & leaf
    u = rng.standard_normal(n)
    u /= np.linalg.norm(u)
    if place == "far":
        x = 8.0 * u
    else:  # just outside: along u past the boundary (bisection on membership)
        t, s = 0.0, 4.0
        for _ in range(60):
            if all(leaf.contains(u * (t + s)) for leaf in leaves):
                t += s
            s /= 2
        x = u * (t + rng.uniform(0.01, 0.2))
    return K, x, leaves


def _cvxpy_distance(leaves, x):
    y = cp.Variable(x.size)
    cons = [cp.norm(np.linalg.cholesky(leaf.shape).T @ (y - leaf.center)) <= 1
            for leaf in leaves]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(y - x)), cons)
    prob.solve(solver="CLARABEL", tol_gap_abs=1e-11, tol_gap_rel=1e-11, tol_feas=1e-11)
    assert prob.status in ("optimal", "optimal_inaccurate")
    return float(np.linalg.norm(y.value - x))


CASES = [(seed, n, k, place) for seed, n, k in [(0, 5, 6), (1, 5, 5), (2, 10, 6), (3, 20, 6),
                                                  (4, 3, 6), (5, 10, 5)]
         for place in ("far", "near")]


@pytest.mark.parametrize("seed,n,k,place", CASES)
def test_intersection_of_many_ellipsoids_closes_by_the_joint_dual(seed, n, k, place):
    """OPTIMAL at cvxpy's distance (1e-6), the bound below it, in a few QPs (was 38–64)."""
    K, x, leaves = _caps(seed, n, k, place)
    r = pr.project(K, x)
    d = _cvxpy_distance(leaves, x)
    assert r.status is pr.Status.OPTIMAL
    assert abs(r.distance - d) <= 1e-6 * (1.0 + d)
    assert r.lower_bound <= d + 1e-6 * (1.0 + d)
    assert all(leaf.contains(r.x, tol=r.feas_tol) for leaf in leaves)
    assert r.qp_solves <= 8


def test_without_the_wider_joint_dual_the_cut_loop_returns(monkeypatch):
    """The mutation check: with the old limit of 4 leaves, these cases need the cut loop's
    QPs again (more than 8 each, in total more than twice as many)."""
    monkeypatch.setattr(cuts, "MAX_DUAL_LEAVES", 4)
    qps = 0
    for seed, n, k, place in CASES[:6]:
        K, x, _ = _caps(seed, n, k, place)
        qps += pr.project(K, x).qp_solves
    assert qps > 2 * 8 * 6
