"""Tests of the linear Gaussian policy, batched rollouts and eNAC."""

import dataclasses

import numpy as np
import pytest
from scipy.stats import norm

from proxreg_rl import systems
from proxreg_rl.enac import ENACResult, enac
from proxreg_rl.policies import LinearGaussianPolicy, sample_sigma
from proxreg_rl.rollout import rollout
from proxreg_rl.systems.base import START_STD, System, TaskParams, linear_derivative

# ---------------------------------------------------------------------------------------
# policy


def _policy_case(seed, n_tasks=2, ds=3, da=2, batch=4):
    rng = np.random.default_rng(seed)
    pol = LinearGaussianPolicy(ds, da)
    theta = rng.normal(size=(n_tasks, ds * da))
    states = rng.normal(size=(n_tasks, batch, ds))
    sigma = sample_sigma(n_tasks, da, rng=rng)
    actions = pol.sample(theta, states, sigma, rng=rng)
    return pol, theta, states, actions, sigma


def test_mean_uses_row_major_gain_layout():
    pol = LinearGaussianPolicy(3, 2)
    gains = np.arange(6.0).reshape(3, 2)  # K[i, j] = theta[i * 2 + j]
    s = np.array([1.0, -2.0, 0.5])
    out = pol.mean(gains.reshape(1, -1), s[None, None, :])
    np.testing.assert_allclose(out[0, 0], gains.T @ s)
    np.testing.assert_array_equal(pol.gains(gains.reshape(1, -1))[0], gains)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_grad_log_prob_matches_finite_differences(seed):
    pol, theta, states, actions, sigma = _policy_case(seed)
    grad = pol.grad_log_prob(theta, states, actions, sigma)
    assert grad.shape == (2, 4, 6)
    h = 1e-6
    for i in range(theta.shape[1]):
        step = np.zeros_like(theta)
        step[:, i] = h
        up = pol.log_prob(theta + step, states, actions, sigma)
        down = pol.log_prob(theta - step, states, actions, sigma)
        np.testing.assert_allclose(grad[..., i], (up - down) / (2 * h), rtol=1e-6, atol=1e-6)


def test_log_prob_matches_scipy():
    pol, theta, states, actions, sigma = _policy_case(3)
    mean = pol.mean(theta, states)
    expected = norm.logpdf(actions, loc=mean, scale=sigma[:, None, :]).sum(-1)
    np.testing.assert_allclose(pol.log_prob(theta, states, actions, sigma), expected)


def test_sample_has_the_stated_mean_and_std():
    rng = np.random.default_rng(4)
    pol = LinearGaussianPolicy(2, 2)
    theta = rng.normal(size=(2, 4))
    sigma = np.array([[0.2, 0.9], [0.5, 0.1]])
    states = np.broadcast_to(np.array([1.0, -1.0]), (2, 40_000, 2))
    actions = pol.sample(theta, states, sigma, rng=rng)
    mean = pol.mean(theta, states[:, :1])[:, 0]
    n = states.shape[1]
    assert np.all(np.abs(actions.mean(1) - mean) < 5 * sigma / np.sqrt(n))
    np.testing.assert_allclose(actions.std(1), sigma, rtol=0.03)


def test_initial_theta_and_sigma_ranges():
    rng = np.random.default_rng(5)
    pol = LinearGaussianPolicy(4, 2)
    theta = pol.initial_theta(10, rng=rng)
    assert theta.shape == (10, 8) and theta.min() >= 0 and theta.max() <= 1
    sigma = sample_sigma(10, 2, rng=rng)
    assert sigma.shape == (10, 2) and sigma.min() >= 0.1 and sigma.max() <= 1
    a = sample_sigma(3, 2, rng=np.random.default_rng(9))
    np.testing.assert_array_equal(a, sample_sigma(3, 2, rng=np.random.default_rng(9)))


def test_policy_validation_messages():
    pol = LinearGaussianPolicy(2, 1)
    with pytest.raises(ValueError, match=r"`theta` must have shape \(n_tasks, 2\)"):
        pol.mean(np.zeros((1, 3)), np.zeros((1, 4, 2)))
    with pytest.raises(ValueError, match="`states` must have shape"):
        pol.mean(np.zeros((1, 2)), np.zeros((2, 4, 2)))
    with pytest.raises(ValueError, match="`sigma` must have shape"):
        pol.sample(np.zeros((1, 2)), np.zeros((1, 4, 2)), np.ones(1), rng=np.random.default_rng())
    with pytest.raises(ValueError, match="`sigma` must be positive"):
        pol.log_prob(np.zeros((1, 2)), np.zeros((1, 4, 2)), np.zeros((1, 4, 1)), np.zeros((1, 1)))
    with pytest.raises(ValueError, match="`actions` must have shape"):
        pol.log_prob(np.zeros((1, 2)), np.zeros((1, 4, 2)), np.zeros((1, 4, 2)), np.ones((1, 1)))
    with pytest.raises(TypeError, match="`rng`"):
        pol.initial_theta(2, rng=0)
    with pytest.raises(ValueError, match="`state_dim`"):
        LinearGaussianPolicy(0, 1)


# ---------------------------------------------------------------------------------------
# rollout


@pytest.mark.parametrize("name", systems.NAMES)
def test_rollout_statistics_are_consistent(name):
    rng = np.random.default_rng(6)
    system = systems.make(name, 3, rng=rng)
    pol = LinearGaussianPolicy.for_system(system)
    theta = pol.initial_theta(3, rng=rng)
    sigma = sample_sigma(3, system.action_dim, rng=rng)
    gamma, horizon = 0.8, 7
    r = rollout(system, pol, theta, sigma, n_traj=5, horizon=horizon, gamma=gamma, rng=rng)
    assert r.states.shape == (3, 5, horizon, system.state_dim)
    assert r.actions.shape == (3, 5, horizon, system.action_dim)
    assert r.rewards.shape == (3, 5, horizon) and r.returns.shape == (3, 5)
    assert r.psi.shape == (3, 5, pol.n_params) and r.average_reward.shape == (3,)
    # recompute every statistic from the stored trajectories, one step at a time
    psi = np.zeros_like(r.psi)
    ret = np.zeros_like(r.returns)
    for t in range(horizon):
        x, u = r.states[:, :, t], r.actions[:, :, t]
        psi += gamma**t * pol.grad_log_prob(theta, x, u, sigma)
        ret += gamma**t * -np.linalg.norm(x, axis=-1)
        if t + 1 < horizon:
            np.testing.assert_allclose(r.states[:, :, t + 1], system.step(x, u), rtol=1e-12)
    np.testing.assert_allclose(r.psi, psi, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.returns, ret, rtol=1e-12)
    np.testing.assert_allclose(r.average_reward, r.rewards.mean(axis=(1, 2)))
    np.testing.assert_allclose(r.rewards, -np.linalg.norm(r.states, axis=-1))


def test_rollout_validation_messages():
    rng = np.random.default_rng(7)
    system = systems.make("spring_mass", 2, rng=rng)
    pol = LinearGaussianPolicy.for_system(system)
    sigma = np.ones((2, 1))
    with pytest.raises(ValueError, match=r"`theta` must have shape \(2, 2\)"):
        rollout(system, pol, np.zeros((3, 2)), sigma, n_traj=2, horizon=3, rng=rng)
    with pytest.raises(ValueError, match="`policy` has dimensions"):
        rollout(
            system,
            LinearGaussianPolicy(4, 1),
            np.zeros((2, 4)),
            sigma,
            n_traj=2,
            horizon=3,
            rng=rng,
        )
    with pytest.raises(ValueError, match="`gamma`"):
        rollout(system, pol, np.zeros((2, 2)), sigma, n_traj=2, horizon=3, gamma=1.5, rng=rng)
    with pytest.raises(ValueError, match="`horizon`"):
        rollout(system, pol, np.zeros((2, 2)), sigma, n_traj=2, horizon=0, rng=rng)
    with pytest.raises(TypeError, match="`rng`"):
        rollout(system, pol, np.zeros((2, 2)), sigma, n_traj=2, horizon=3, rng=None)


# ---------------------------------------------------------------------------------------
# eNAC: algebraic properties


def test_enac_recovers_an_exact_linear_model():
    rng = np.random.default_rng(8)
    psi = rng.normal(size=(3, 40, 5)) * np.array([1e-3, 1.0, 1e3, 1.0, 10.0])
    w = rng.normal(size=(3, 5))
    j = rng.normal(size=3) * 100
    returns = np.einsum("ked,kd->ke", psi, w) + j[:, None]
    res = enac(psi, returns)
    assert isinstance(res, ENACResult)
    np.testing.assert_allclose(res.natural_gradient, w, rtol=1e-8)
    np.testing.assert_allclose(res.baseline, j, rtol=1e-8)
    np.testing.assert_array_equal(res.rank, [6, 6, 6])
    assert res.full_rank.all()
    np.testing.assert_allclose(res.fisher, np.einsum("kei,kej->kij", psi, psi) / 40)


def test_enac_unbatched_equals_batched():
    rng = np.random.default_rng(9)
    psi, returns = rng.normal(size=(2, 30, 3)), rng.normal(size=(2, 30))
    batched = enac(psi, returns)
    single = enac(psi[1], returns[1])
    assert single.natural_gradient.shape == (3,) and single.fisher.shape == (3, 3)
    assert np.ndim(single.baseline) == 0 and np.ndim(single.rank) == 0
    np.testing.assert_allclose(single.natural_gradient, batched.natural_gradient[1])
    np.testing.assert_allclose(single.baseline, batched.baseline[1])
    assert single.rank == batched.rank[1]


def test_enac_reports_rank_deficiency():
    rng = np.random.default_rng(10)
    d = 4
    few = enac(rng.normal(size=(d, d)), rng.normal(size=d))  # E = d < d + 1
    assert few.rank < d + 1 and not few.full_rank
    psi = rng.normal(size=(2, 50, d))
    psi[0, :, 3] = psi[0, :, 1]  # duplicated column in task 0
    psi[1, :, 2] = 0.0  # zero column in task 1
    res = enac(psi, rng.normal(size=(2, 50)))
    np.testing.assert_array_equal(res.rank, [d, d])
    assert not res.full_rank.any()
    assert np.all(np.isfinite(res.natural_gradient))
    constant = np.ones((30, 2))  # columns parallel to the baseline column
    assert enac(constant, rng.normal(size=30)).rank == 1


def test_enac_validation_messages():
    with pytest.raises(ValueError, match=r"`psi` must have shape \(n_tasks, E, d\) or \(E, d\)"):
        enac(np.zeros(5), np.zeros(5))
    with pytest.raises(ValueError, match=r"`returns` must have shape \(2, 5\)"):
        enac(np.zeros((2, 5, 3)), np.zeros((2, 4)))
    with pytest.raises(ValueError, match=r"`returns` must have shape \(5,\)"):
        enac(np.zeros((5, 3)), np.zeros(4))
    with pytest.raises(ValueError, match="`psi` must be finite"):
        enac(np.full((5, 3), np.nan), np.zeros(5))
    with pytest.raises(ValueError, match="`returns` must be finite"):
        enac(np.zeros((5, 3)), np.full(5, np.inf))


# ---------------------------------------------------------------------------------------
# eNAC against the analytic natural gradient of a linear-quadratic problem

A_D = np.array([[0.9, 0.2], [-0.1, 0.8]])  # discrete-time x_{t+1} = A_D x_t + B_D u_t
B_D = np.array([[0.1], [0.5]])


@dataclasses.dataclass(frozen=True)
class _LQParams(TaskParams):
    weight: np.ndarray  # unused: every task shares A_D, B_D

    @property
    def A(self):  # noqa: N802
        return np.broadcast_to(A_D - np.eye(2), (self.n_tasks, 2, 2))

    @property
    def B(self):  # noqa: N802
        return np.broadcast_to(B_D, (self.n_tasks, 2, 1))


def _lq_derivative(state, action, params):
    return linear_derivative(state, action, params.A, params.B)


class _LQSystem(System):
    """Euler with dt = 1 on (A_D - I) x + B_D u gives exactly x' = A_D x + B_D u."""

    name, state_dim, action_dim, dt, integrator, start_high = "lq", 2, 1, 1.0, "euler", 1.0
    Params = _LQParams
    physics = staticmethod(_lq_derivative)

    def reward(self, state, action):
        return -np.sum(np.asarray(state) ** 2, axis=-1)


def _lq_moments(gain, sigma, mean0, horizon, gamma):
    """Exact F = E[psi psi^T], g = E[psi R], E[psi], and J = E[R] for the LQ problem.

    See the docstring of ``test_enac_matches_analytic_natural_gradient`` for the derivation.
    """
    m = A_D + B_D @ gain.reshape(2, 1).T  # closed loop
    p = [np.outer(mean0, mean0) + START_STD**2 * np.eye(2)]
    for _ in range(horizon - 1):
        p.append(m @ p[-1] @ m.T + sigma**2 * B_D @ B_D.T)
    fisher = sum(gamma ** (2 * t) * p[t] for t in range(horizon)) / sigma**2
    g = np.zeros(2)
    for t in range(horizon):
        for s in range(t + 1, horizon):
            lag = np.linalg.matrix_power(m, s - t)
            g -= (
                2
                * gamma ** (t + s)
                * (p[t] @ lag.T @ np.linalg.matrix_power(m, s - t - 1) @ B_D)[:, 0]
            )
    value = -sum(gamma**s * np.trace(p[s]) for s in range(horizon))
    return fisher, g, value


GAINS = np.array([[0.3, -0.5], [-0.2, -0.8], [0.1, 0.4]])
SIGMAS = np.array([[0.5], [0.3], [0.8]])
MEANS0 = np.array([[1.0, -0.5], [0.5, 1.0], [-1.0, 0.3]])


@pytest.mark.parametrize("task", range(3))
def test_analytic_score_covariance_is_the_gradient_when_undiscounted(task):
    """With gamma = 1, E[psi R] = grad J exactly: check the formula by finite differences."""
    h = 1e-6
    _, g, _ = _lq_moments(GAINS[task], SIGMAS[task, 0], MEANS0[task], 6, 1.0)
    fd = [
        (
            _lq_moments(GAINS[task] + h * e, SIGMAS[task, 0], MEANS0[task], 6, 1.0)[2]
            - _lq_moments(GAINS[task] - h * e, SIGMAS[task, 0], MEANS0[task], 6, 1.0)[2]
        )
        / (2 * h)
        for e in np.eye(2)
    ]
    np.testing.assert_allclose(g, fd, rtol=1e-6)


def test_enac_matches_analytic_natural_gradient():
    r"""eNAC's w on many episodes matches the exact population regression coefficient.

    Problem: x_{t+1} = A x_t + B u_t, u_t = K^T x_t + sigma eps_t with eps_t ~ N(0, 1)
    i.i.d., r_t = -x_t^T x_t, x_0 ~ N(m_0, 1e-4 I), horizon H. Let M = A + B K^T and
    P_t = E[x_t x_t^T]; exactly, P_0 = m_0 m_0^T + 1e-4 I, P_{t+1} = M P_t M^T + sigma^2 B B^T.

    The score is g_t = x_t (u_t - K^T x_t) / sigma^2 = x_t eps_t / sigma, so E[g_t] = 0 and
    E[psi] = 0 for psi = sum_t gamma^t g_t. The population least-squares solution of
    R ~ psi^T w + J is w* = Cov(psi)^{-1} Cov(psi, R) = F^{-1} g with

    * F = E[psi psi^T] = sigma^-2 sum_t gamma^{2t} P_t: for s < t, eps_t is independent
      of (x_s, x_t, eps_s) and has mean zero, so cross terms vanish; E[eps_t^2] = 1.
    * g = E[psi R] = sum_{t<s} gamma^{t+s} E[g_t r_s]: for s <= t, eps_t is independent of
      x_t and x_s, so those terms vanish. For s > t write x_s = y + c eps_t with
      c = M^{s-t-1} B sigma and y independent of eps_t (y = M^{s-t} x_t + later noise); then
      E[x_t eps_t x_s^T x_s] = 2 E[x_t y^T] c = 2 P_t (M^{s-t})^T c, hence
      E[g_t r_s] = -2 P_t (M^{s-t})^T M^{s-t-1} B.

    Because psi is discounted (gamma^t on the score at t, as in the authors' code and
    mips) *and* R is discounted, g carries gamma^{t+s}, whereas grad J_gamma carries only
    gamma^s: w* is F^{-1} g, not F^{-1} grad J_gamma; the two coincide for gamma = 1,
    which the finite-difference test above uses to check the formula for g.
    The baseline converges to J = E[R] = -sum_s gamma^s tr P_s, and F-hat to F.
    """
    horizon, gamma, n_traj = 10, 0.9, 20_000
    system = _LQSystem(_LQParams(np.ones(3)), MEANS0)
    pol = LinearGaussianPolicy(2, 1)
    ro = rollout(
        system,
        pol,
        GAINS,
        SIGMAS,
        n_traj=n_traj,
        horizon=horizon,
        gamma=gamma,
        rng=np.random.default_rng(2024),
    )
    res = enac(ro.psi, ro.returns)
    for k in range(3):
        fisher, g, value = _lq_moments(GAINS[k], SIGMAS[k, 0], MEANS0[k], horizon, gamma)
        target = np.linalg.solve(fisher, g)
        w = res.natural_gradient[k]
        cosine = w @ target / (np.linalg.norm(w) * np.linalg.norm(target))
        assert cosine > 0.99, (k, w, target)
        assert np.linalg.norm(w - target) / np.linalg.norm(target) < 0.1, (k, w, target)
        np.testing.assert_allclose(res.baseline[k], value, rtol=0.02)
        np.testing.assert_allclose(
            res.fisher[k], fisher, rtol=0.1, atol=0.05 * np.abs(fisher).max()
        )
