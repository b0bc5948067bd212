"""Tests of the Mann, two-step and PNAC learners with exact (quadratic) gradient oracles."""

import dataclasses

import cvxpy as cp
import numpy as np
import pytest

import proxreg
from proxreg_rl.constraints import PaperConstraint
from proxreg_rl.learners import (
    PNAC,
    LearnerState,
    Mann,
    Sample,
    TwoStep,
    make_learner,
    normalised_step,
)


def exact_sample(w, fisher_scale=1.0, cost=None):
    """A Sample whose eNAC regression gives exactly ``w`` (rows) and Fisher ``fisher_scale * I``.

    psi = +-sqrt(d * s) e_i (2d episodes), returns = psi @ w + 1: an exact linear fit.
    """
    w = np.atleast_2d(w)
    m, d = w.shape
    base = np.sqrt(d * fisher_scale) * np.concatenate([np.eye(d), -np.eye(d)])
    psi = np.broadcast_to(base, (m, 2 * d, d)).copy()
    returns = np.einsum("med,md->me", psi, w) + 1.0
    cost = np.ones(m) if cost is None else np.asarray(cost, dtype=float)
    return Sample(psi=psi, returns=returns, cost_returns=np.full((m, 2 * d), 2.0),
                  reward=-cost, cost=cost)


def quadratic_oracle(target, calls=None):
    """w(theta) = -(theta - target): the ascent direction of -||theta - target||^2 / 2."""
    def oracle(theta, rng):
        if calls is not None:
            calls.append(theta.copy())
        return exact_sample(-(theta - target))
    return oracle


K3 = PaperConstraint(3, 1.0)
THETA0 = np.array([[0.8, 0.0, 0.9]])


@pytest.mark.parametrize("learner", [
    Mann(K3, step="raw", step_size=1.0),
    TwoStep(K3, step="raw", step_size=1.0),
    TwoStep(K3, step="raw", step_size=1.0, reuse_gradient=True),
    Mann(K3, step="raw", step_size=1.0, projection="decomposition"),
], ids=["mann", "two_step", "two_step_reuse", "mann_decomposition"])
@pytest.mark.parametrize("target", [
    [0.3, 0.2, 0.4],    # inside the ball: P_K is the radial point on the sphere
    [2.0, 0.0, 1.0],    # outside the cylinder
    [0.2, -0.5, 1.5],   # inside K: the fixed point is the target itself
    [0.3, 0.1, -2.0],   # below the half-space
], ids=["in_ball", "out_cylinder", "inside", "below_halfspace"])
def test_converges_to_projection_of_target_and_stays_in_k(learner, target):
    target = np.array(target)
    expected = proxreg.project(K3.set, target).x
    state, history = learner.run(THETA0, quadratic_oracle(target), 60, np.random.default_rng(0))
    thetas = np.array([s.theta[0] for s in history])
    assert K3.set.contains(thetas).all()                         # every iterate is safe
    residuals = np.array([s.residual[0] for s in history])
    assert residuals[-1] < 1e-8 < residuals[0]
    assert np.all(residuals[10:] <= residuals[:-10] + 1e-12)     # falls (over a window)
    np.testing.assert_allclose(state.theta[0], expected, atol=1e-7)
    assert state.iteration == 60
    assert state.evaluations == 60 * learner.n_stages


def test_natural_residual_matches_definition():
    target = np.array([2.0, 0.0, 1.0])
    learner = Mann(K3, step="raw", step_size=1.0)
    s0 = learner.init_state(THETA0)
    s1 = learner.update(s0, quadratic_oracle(target), np.random.default_rng(0))
    point = THETA0 + 0.9 * (target - THETA0)
    expected = np.linalg.norm(THETA0 - proxreg.project(K3.set, point[0]).x)
    assert s1.residual[0] == pytest.approx(expected, rel=1e-9)
    natural = getattr(getattr(proxreg, "nvi", None), "natural_residual", None)
    if callable(natural):  # cross-check with proxreg.nvi (operator T = -w)
        r = natural(lambda th: th - target, THETA0[0], K3.set, 0.9)
        assert float(r) == pytest.approx(expected, rel=1e-6)


def test_two_step_queries_theta_then_mu():
    target = np.array([2.0, 0.0, 1.0])
    calls = []
    learner = TwoStep(K3, step="raw", step_size=1.0)
    state = learner.update(learner.init_state(THETA0), quadratic_oracle(target, calls), None)
    assert len(calls) == 2
    np.testing.assert_array_equal(calls[0], THETA0)
    mu = 0.2 * THETA0 + 0.8 * proxreg.project(K3.set, (THETA0 + 0.9 * (target - THETA0))[0]).x
    np.testing.assert_allclose(calls[1], mu, atol=1e-12)
    expected = 0.2 * THETA0 + 0.8 * proxreg.project(K3.set, (mu + 0.9 * (target - mu))[0]).x
    np.testing.assert_allclose(state.theta, expected, atol=1e-12)


def test_mann_safeguard_catches_chord_through_the_ball():
    # theta on the sphere, step to the opposite side: the chord passes through the ball
    k = PaperConstraint(2, 1.0)
    theta0 = np.array([[0.6, 0.8]])
    target = np.array([-0.6, 0.8])
    guarded = Mann(k, step="raw", step_size=1.0).update(
        Mann(k).init_state(theta0), quadratic_oracle(target), None)
    raw = Mann(k, step="raw", step_size=1.0, safeguard=False).update(
        Mann(k).init_state(theta0), quadratic_oracle(target), None)
    assert not k.contains(raw.theta)[0] and not raw.safeguarded[0]
    assert k.contains(guarded.theta)[0] and guarded.safeguarded[0]


def test_batch_of_runs_with_their_own_constraints():
    cons = [PaperConstraint(3, 1.0), PaperConstraint(3, 2.0)]
    target = np.array([3.0, 0.0, 0.5])
    theta0 = np.array([[0.8, 0.0, 0.9], [1.2, 0.0, 1.0]])
    state, _ = Mann(cons, step="raw", step_size=1.0).run(theta0, quadratic_oracle(target), 60, None)
    for c, th in zip(cons, state.theta, strict=False):
        np.testing.assert_allclose(th, proxreg.project(c.set, target).x, atol=1e-7)


def test_pnac_penalty_applied_exactly_when_nonconvex_constraint_violated():
    c = PaperConstraint(3, 1.0)
    learner = PNAC(c, step="raw", step_size=1.0)
    theta = np.array([[0.3, 0.2, 0.4], [0.6, 0.0, 0.9], [0.5, 0.5, 0.0]])  # in ball, in K, in ball
    assert list(learner.penalised(theta)) == [True, False, True]
    state = learner.init_state(theta)
    np.testing.assert_array_equal(state.theta, theta)  # all three lie in the convex part
    seen = []

    def oracle(th, rng):
        return exact_sample(np.zeros_like(th), cost=[1.0, 2.0, 3.0])

    orig = PNAC._direction

    def spy(self, sample, returns):
        seen.append(returns.copy())
        return orig(self, sample, returns)

    PNAC._direction = spy
    try:
        new = learner.update(state, oracle, None)
    finally:
        PNAC._direction = orig
    np.testing.assert_allclose(new.reward, [-1.0, -2.0, -3.0])
    np.testing.assert_allclose(new.learner_reward, [-11.0, -2.0, -33.0])
    sample = oracle(theta, None)
    expected = sample.returns.copy()
    expected[[0, 2]] -= 10.0 * sample.cost_returns[[0, 2]]
    np.testing.assert_allclose(seen[0], expected)


@pytest.mark.parametrize("seed", [0, 1])
def test_pnac_step_is_fisher_projection_onto_convex_part(seed):
    rng = np.random.default_rng(seed)
    n, k = 3, 1.0
    c = PaperConstraint(n, k)
    theta = np.array([[0.7, 0.1, 0.8]])
    w = np.array([[2.0, 1.5, -3.0]]) * (1 + rng.random())
    # a Sample with exact w and a non-identity Fisher: psi rows scaled per coordinate
    d = n
    scales = np.array([1.0, 3.0, 0.5]) * (1 + rng.random(3))
    psi = np.concatenate([np.diag(scales), -np.diag(scales)]) * np.sqrt(d)
    returns = psi @ w[0] + 1.0
    sample = Sample(psi[None], returns[None], np.zeros((1, 2 * d)), np.zeros(1), np.zeros(1))
    fisher = psi.T @ psi / (2 * d)
    learner = PNAC(c, step="raw", step_size=1.0)
    new = learner.advance(learner.init_state(theta), 0, sample)
    x = theta[0] + 0.72 * w[0]
    y = cp.Variable(n)
    cp.Problem(cp.Minimize(cp.quad_form(y - x, fisher)),
               [cp.sum_squares(y[:-1]) <= k, y[-1] >= -np.sqrt(k)]).solve(solver="CLARABEL")
    np.testing.assert_allclose(new.theta[0], y.value, atol=1e-4)
    assert c.in_convex_part(new.theta)[0]


def test_steps():
    w = np.array([[3.0, 4.0], [0.0, 0.0]])
    f = np.broadcast_to(np.diag([2.0, 1.0]), (2, 2, 2))
    np.testing.assert_allclose(normalised_step(w, f, "unit", 0.5), [[0.3, 0.4], [0, 0]])
    kl = normalised_step(w, f, "kl", 0.02)
    assert kl[0] @ f[0] @ kl[0] == pytest.approx(2 * 0.02)
    np.testing.assert_array_equal(kl[1], 0)
    np.testing.assert_allclose(normalised_step(w, f, "raw", 2.0), 2 * w)


def test_learners_are_frozen_and_validate():
    m = Mann(K3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.alpha = 0.5
    assert (m.alpha, m.rho) == (0.8, 0.9) and TwoStep(K3).beta == 0.8
    assert isinstance(m.init_state(THETA0), LearnerState)
    with pytest.raises(ValueError, match="step"):
        Mann(K3, step="big")
    with pytest.raises(ValueError, match="projection"):
        Mann(K3, projection="fast")
    with pytest.raises(ValueError, match="unknown method"):
        make_learner("sgd", K3)
    with pytest.raises(ValueError, match="unknown option"):
        make_learner("pnac", K3, beta=0.3)
    with pytest.raises(ValueError, match="constraints"):
        Mann([K3, K3]).init_state(np.zeros((3, 3)) + 1)
