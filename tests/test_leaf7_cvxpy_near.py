"""Points within 1e-3..1e-2 of a `CvxpySet` (1-norm ball, second-order cone, exponential cone,
quad_over_lin): every OPTIMAL answer against cvxpy's own projection solved directly at high
accuracy, and nearly all of them certified at the default tolerances (their support values are
bounded by a checked point of the support problem's dual cone, exact to rounding)."""

import warnings

import numpy as np
import pytest

import proxreg as pr

cp = pytest.importorskip("cvxpy")


def _shapes(y, c):
    return {
        "1-norm ball": [cp.norm(y - c, 1) <= 1.0],
        "second-order cone": [cp.norm(y[:-1] - c[:-1]) <= 0.8 * (y[-1] - c[-1]),
                              y[-1] <= c[-1] + 1.5],
        "exponential cone": [cp.sum(cp.exp(y - c)) <= 3.0, y >= c - 2],
        "quad_over_lin": [cp.quad_over_lin(y[:-1] - c[:-1], 1.0 + y[-1] - c[-1]) <= 0.6,
                          y[-1] <= c[-1] + 1.0],
    }


def _direct(y, cons, x):
    """cvxpy's projection of ``x``, solved by Clarabel at 1e-10 (independent of proxreg)."""
    prob = cp.Problem(cp.Minimize(cp.norm(y - x)), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10,
                   max_iter=400)
    assert prob.status in ("optimal", "optimal_inaccurate")
    return float(prob.value)


@pytest.mark.parametrize("n", [2, 3])
def test_points_near_cvxpy_sets_agree_with_cvxpy_and_most_are_certified(n):
    rng = np.random.default_rng(7130 + n)
    c = rng.uniform(-0.5, 0.5, n)
    y = cp.Variable(n)
    certified = total = 0
    for _name, cons in _shapes(y, c).items():
        K = pr.CvxpySet(y, cons)
        for _ in range(8):
            u = rng.normal(size=n)
            u /= np.linalg.norm(u)
            q = K.projection(c + 3.0 * u)  # a boundary point, and its outward normal
            nrm = (c + 3.0 * u - q) / np.linalg.norm(c + 3.0 * u - q)
            x = q + nrm * 10 ** rng.uniform(-3, -2)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = pr.project(K, x)
            d = _direct(y, cons, x)
            total += 1
            assert r.status in (pr.Status.OPTIMAL, pr.Status.UNKNOWN), r.message
            assert r.lower_bound <= d + 1e-9  # the bound holds whatever the status
            if r.status is pr.Status.OPTIMAL:
                certified += 1
                assert r.distance == pytest.approx(d, abs=1e-8)
                assert K.contains(r.x, tol=1e-8)
    # every one of these ended UNKNOWN (gap ~2e-9 > abs_gap) with the 1e-9 padding alone, a
    # quarter to a half with the tight support solves; nearly all with the dual certificate
    assert certified >= total - 1
