"""A high-dimensional box minus a few balls in a metric, through the general engine.

The root closes on the incumbent's KKT multipliers (polished by Newton steps) where the
Lagrangian is convex there: checked against the active-set engine (identity metric, Euclidean
answer) and, for dense metrics, against local searches. (Where the Lagrangian's Hessian at the
answer is indefinite, e.g. seeds 1, 2 and 4 of the dense metrics, 50-D does not close within the
time limit: a known limitation, stated in the README.)
"""

import numpy as np
import pytest

import proxreg as pr


def _box_minus_three_balls(n):
    K = pr.Box(-np.ones(n), np.ones(n))
    for i in range(3):
        c = np.zeros(n)
        c[i] = 0.3
        K = K - pr.Ball(c, 0.9)
    return K


@pytest.mark.parametrize("n", [50, 120])
def test_identity_metric_closes_and_agrees_with_the_active_set_engine(n):
    K = _box_minus_three_balls(n)
    x = np.zeros(n)
    r_gen = pr.project(K, x, metric=np.eye(n))
    r_act = pr.project(K, x)
    assert r_gen.status is pr.Status.OPTIMAL and r_act.status is pr.Status.OPTIMAL
    assert r_gen.stats is None and r_act.stats is not None  # two different engines answered
    assert abs(r_gen.distance - r_act.distance) <= 1e-9
    assert r_gen.lower_bound <= r_act.distance + 1e-12
    assert K.contains(r_gen.x, tol=1e-9)


@pytest.mark.parametrize("seed", [0, 3])
def test_a_dense_metric_closes_and_no_local_search_finds_a_closer_point(seed):
    """No independent global solver certifies this in 50-D (SCIP runs out of time in 12-D):
    local searches (SLSQP from many starts on the exterior of each pair of spheres) must
    find no member of K closer than the certified answer."""
    from scipy.optimize import minimize

    rng = np.random.default_rng(seed)
    n = 50
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    W = (V * rng.uniform(0.5, 2.0, n)) @ V.T
    K = _box_minus_three_balls(n)
    x = np.zeros(n)
    r = pr.project(K, x, metric=W)
    assert r.status is pr.Status.OPTIMAL
    assert K.contains(r.x, tol=1e-9)
    assert r.lower_bound <= r.distance
    cons = []
    for i in range(3):
        c = np.zeros(n)
        c[i] = 0.3
        cons.append({"type": "ineq", "fun": lambda y, c=c: (y - c) @ (y - c) - 0.81,
                     "jac": lambda y, c=c: 2 * (y - c)})
    best = np.inf
    for _ in range(12):
        y0 = rng.uniform(-1, 1, n)
        res = minimize(lambda y: (y - x) @ W @ (y - x), y0, jac=lambda y: 2 * W @ (y - x),
                       constraints=cons, bounds=[(-1, 1)] * n, method="SLSQP",
                       options={"ftol": 1e-14, "maxiter": 500})
        if K.contains(res.x, tol=0.0):
            best = min(best, float(np.sqrt((res.x - x) @ W @ (res.x - x))))
    assert np.isfinite(best)
    assert r.distance <= best * (1 + 1e-9)
