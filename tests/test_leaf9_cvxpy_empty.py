"""An empty ``CvxpySet`` is proved empty by a checked Farkas vector of its conic form.

``z ∈ K*``, ``Aᵀz = 0`` exactly and ``bᵀz < 0`` (evaluated exactly) prove that the conic form
``A x + s = b, s ∈ K`` has no point; the leaf then gives cuts that exclude each other, so the
QP oracle's own infeasibility check closes its piece. Before, such a set gave no cut: its
projection ended ``UNKNOWN`` (no point, emptiness not proven), and a union with it ``UNKNOWN``
with the right point. (The conic form must constrain every coordinate — a free coordinate
leaves no exact basis for the correction — else the set is treated as before.) The oracles:
cvxpy's own verdict on each set's feasibility (Clarabel and SCS must both say infeasible for
the empty ones, and find a point of the others), and the closed form of the ball in the union.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

import proxreg as pr


def _sets(n):
    y = cp.Variable(n)
    c = np.arange(1, n + 1) / n
    empty = {
        "soc": [cp.norm(y, 2) <= 1, y[0] >= 2],
        "l1-and-halfspace": [cp.norm(y, 1) <= 1, cp.sum(y) >= 1.5],
        "exp": [cp.exp(y[0]) <= 0.5, y[0] >= 0, cp.norm(y, 2) <= 5],
        "equality": [y[0] + y[1] == 1, y[0] + y[1] == 2, cp.norm(y, 2) <= 10],
        "two-balls": [cp.norm(y - c, 2) <= 0.4, cp.norm(y + c, 2) <= 0.4],
    }
    nonempty = {
        "a-point": [cp.norm(y - c, 2) <= 0],  # one point: no Farkas vector exists
        "tangent-balls": [cp.norm(y - c, 2) <= 1, cp.norm(y + c, 2) <= np.linalg.norm(c) * 2 - 1],
        "thin-slab": [cp.norm(y, 2) <= 1, y[0] >= 1 - 1e-9],
        "exp-edge": [cp.exp(y[0]) <= 1, y[0] >= 0, cp.norm(y, 2) <= 5],
    }
    return y, empty, nonempty


def _cvxpy_feasible(y, cons):
    verdicts = []
    for solver in (cp.CLARABEL, cp.SCS):
        prob = cp.Problem(cp.Minimize(0), cons)
        try:
            prob.solve(solver=solver)
        except cp.SolverError:
            verdicts.append(None)
            continue
        verdicts.append(prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE))
    return verdicts


@pytest.mark.parametrize("n", [2, 3])
def test_empty_cvxpy_sets_are_proved_empty_and_nonempty_ones_never(n):
    y, empty, nonempty = _sets(n)
    x = np.full(n, 0.3)
    for name, cons in empty.items():
        assert _cvxpy_feasible(y, cons) == [False, False], name
        r = pr.project(pr.CvxpySet(y, cons), x)
        assert r.status is pr.Status.EMPTY, (name, r.status)
        assert r.distance == np.inf and np.all(np.isnan(r.x))
    for name, cons in nonempty.items():
        assert True in _cvxpy_feasible(y, cons), name
        K = pr.CvxpySet(y, cons)
        assert not K._proved_empty(), name
        r = pr.project(K, x)
        assert r.status is not pr.Status.EMPTY, (name, r.status)


def test_a_union_with_an_empty_cvxpy_set_is_certified():
    y = cp.Variable(2)
    ball = pr.Ball(np.array([5.0, 5.0]), 1.0)
    for cons in ([cp.norm(y, 2) <= 1, y[0] >= 2],
                 [cp.exp(y[0]) <= 0.5, y[0] >= 0, cp.norm(y, 2) <= 5]):
        K = pr.CvxpySet(y, cons) | ball
        for x in (np.array([0.5, 0.5]), np.array([3.0, -1.0])):
            r = pr.project(K, x)
            ref = np.linalg.norm(x - ball.center) - ball.radius
            assert r.status is pr.Status.OPTIMAL
            assert abs(r.distance - ref) <= 1e-9 * (1 + ref)
            assert r.lower_bound <= ref + 1e-12


def test_the_farkas_vector_is_checked_not_trusted():
    """A set the solver calls infeasible only to its tolerance (two balls 1e-12 apart, an
    overlap of 1e-12) is never certified empty: the corrected vector must prove it."""
    y = cp.Variable(2)
    c = np.array([1.0, 0.0])
    overlap = [cp.norm(y - c, 2) <= 1 + 1e-12, cp.norm(y + c, 2) <= 1 + 1e-12]  # nonempty
    K = pr.CvxpySet(y, overlap)
    assert not K._proved_empty()
    r = pr.project(K, np.array([0.0, 0.5]))
    assert r.status is not pr.Status.EMPTY
