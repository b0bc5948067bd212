"""Batched rollouts of a policy on every task of a system at once.

:func:`rollout` runs a policy with its own sampling; :func:`batched_rollout` runs the policies
of ``m`` runs with pre-drawn noise (:func:`draw_noise`) and returns the eNAC statistics the
learners need.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from proxreg_rl.policies import LinearGaussianPolicy
from proxreg_rl.systems.base import START_STD, check_n_tasks, check_rng
from proxreg_rl.systems.integrate import apply_limits

if TYPE_CHECKING:
    from proxreg_rl.learners import Sample

__all__ = ["STATE_BOUND", "Rollouts", "batched_rollout", "draw_noise", "rollout", "rollout_path"]

#: Every state component is clipped to ``[-STATE_BOUND, STATE_BOUND]`` after each step, so a
#: wildly unstable policy gives large but finite states, rewards and scores, never NaN.
STATE_BOUND = 1e6


@dataclasses.dataclass(frozen=True, repr=False)
class Rollouts:
    """Trajectories of ``n_traj`` episodes per task, and their eNAC statistics.

    Attributes
    ----------
    states : numpy.ndarray
        ``(n_tasks, n_traj, horizon, state_dim)``: ``x_t`` for ``t = 0 .. horizon-1``.
    actions : numpy.ndarray
        ``(n_tasks, n_traj, horizon, action_dim)``: ``u_t`` taken in ``x_t``.
    rewards : numpy.ndarray
        ``(n_tasks, n_traj, horizon)``: ``r_t = r(x_t, u_t)``.
    psi : numpy.ndarray
        ``(n_tasks, n_traj, d)``: discounted sum of scores ``sum_t gamma^t grad log pi``.
    returns : numpy.ndarray
        ``(n_tasks, n_traj)``: discounted return ``sum_t gamma^t r_t``.
    average_reward : numpy.ndarray
        ``(n_tasks,)``: mean over trajectories of the undiscounted mean reward per step
        (the seed's ``R(tau)``).
    n_clipped : numpy.ndarray
        ``(n_tasks,)`` int: number of (trajectory, step) pairs whose next state had a
        component beyond :data:`STATE_BOUND` (or non-finite) and was clipped.

    """

    states: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    psi: np.ndarray
    returns: np.ndarray
    average_reward: np.ndarray
    n_clipped: np.ndarray

    def __repr__(self) -> str:
        n_tasks, n_traj, horizon, _ = self.states.shape
        return (
            f"Rollouts(n_tasks={n_tasks}, n_traj={n_traj}, horizon={horizon}, "
            f"average_reward={np.array2string(self.average_reward, precision=4)}, "
            f"n_clipped={self.n_clipped.tolist()})"
        )


def _bound_states(states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Clip states to the finite bound; return them and the per-task count of clipped rows."""
    if np.isnan(states).any():
        raise FloatingPointError(
            "a system step produced NaN; the policy parameters are probably non-finite or "
            "too large for the state bound to contain"
        )
    out_of_bound = np.abs(states) > STATE_BOUND
    if not out_of_bound.any():
        return states, np.zeros(states.shape[0], dtype=int)
    counts = out_of_bound.any(axis=-1).sum(axis=tuple(range(1, states.ndim - 1)))
    return np.clip(states, -STATE_BOUND, STATE_BOUND), counts


def rollout(
    system: Any,
    policy: Any,
    theta: Any,
    sigma: Any,
    *,
    n_traj: int,
    horizon: int,
    gamma: float = 0.9,
    rng: np.random.Generator | None = None,
    noise: Any = None,
    start_states: Any = None,
) -> Rollouts:
    """Run ``n_traj`` episodes of ``horizon`` steps on every task of ``system``.

    Parameters
    ----------
    system : System
        The tasks to run (``n_tasks`` of them).
    policy : LinearGaussianPolicy
        The policy; its dimensions must match the system's.
    theta : array_like
        ``(n_tasks, d)`` policy parameters, one row per task.
    sigma : array_like
        ``(n_tasks, action_dim)`` exploration standard deviations.
    n_traj : int
        Episodes per task.
    horizon : int
        Steps per episode.
    gamma : float, optional
        Discount in ``[0, 1]`` for ``psi`` and ``returns``, default 0.9.
    rng : numpy.random.Generator, optional
        Source of the start states and the exploration noise; required unless both
        ``start_states`` and ``noise`` are given.
    noise : array_like, optional
        Pre-drawn standard normal exploration noise ``(n_tasks, n_traj, horizon, action_dim)``:
        step ``t`` takes ``u_t = K^T x_t + sigma * noise[:, :, t]`` instead of drawing from
        ``rng``. Lets a caller give each task its own random stream
        (:func:`batched_rollout`).
    start_states : array_like, optional
        ``(n_tasks, n_traj, state_dim)`` start states ``x_0``, used instead of
        ``system.reset(n_traj, rng=rng)``.

    Returns
    -------
    Rollouts
        States, actions, rewards and the eNAC statistics ``psi`` and ``returns``.

    Notes
    -----
    The loop over time is a Python loop; each step is vectorised over tasks and
    trajectories. After every step the state is clipped to ``|x| <= STATE_BOUND`` and the
    clipped rows are counted in ``n_clipped``; a NaN raises ``FloatingPointError``.

    """
    if noise is None or start_states is None:
        rng = check_rng(rng)
    n_traj = check_n_tasks(n_traj, "n_traj")
    horizon = check_n_tasks(horizon, "horizon")
    if not (np.isscalar(gamma) and 0.0 <= float(gamma) <= 1.0):
        raise ValueError(f"`gamma` must be a float in [0, 1], got {gamma!r}")
    if (policy.state_dim, policy.action_dim) != (system.state_dim, system.action_dim):
        raise ValueError(
            f"`policy` has dimensions ({policy.state_dim}, {policy.action_dim}) but `system` "
            f"has ({system.state_dim}, {system.action_dim})"
        )
    theta = np.asarray(theta, dtype=float)
    if theta.shape != (system.n_tasks, policy.n_params):
        raise ValueError(
            f"`theta` must have shape ({system.n_tasks}, {policy.n_params}), got {theta.shape}"
        )
    if not np.all(np.isfinite(theta)):
        raise ValueError("`theta` must be finite")

    n_tasks, ds, da = system.n_tasks, system.state_dim, system.action_dim
    if noise is not None:
        noise = np.asarray(noise, dtype=float)
        if noise.shape != (n_tasks, n_traj, horizon, da):
            raise ValueError(f"`noise` must have shape ({n_tasks}, {n_traj}, {horizon}, {da}), "
                             f"got {noise.shape}")
    if start_states is None:
        x = system.reset(n_traj, rng=rng)
    else:
        x = np.array(start_states, dtype=float)
        if x.shape != (n_tasks, n_traj, ds):
            raise ValueError(f"`start_states` must have shape ({n_tasks}, {n_traj}, {ds}), "
                             f"got {x.shape}")
    states = np.empty((n_tasks, n_traj, horizon, ds))
    actions = np.empty((n_tasks, n_traj, horizon, da))
    rewards = np.empty((n_tasks, n_traj, horizon))
    psi = np.zeros((n_tasks, n_traj, policy.n_params))
    n_clipped = np.zeros(n_tasks, dtype=int)

    discount = 1.0
    with np.errstate(over="ignore"):
        for t in range(horizon):
            eps = None if noise is None else noise[:, :, t]
            u = policy.sample(theta, x, sigma, rng=rng, noise=eps)
            states[:, :, t] = x
            actions[:, :, t] = u
            rewards[:, :, t] = system.reward(x, u)
            psi += discount * policy.grad_log_prob(theta, x, u, sigma)
            discount *= gamma
            if t + 1 < horizon:
                x, clipped = _bound_states(system.step(x, u))
                n_clipped += clipped

    returns = rewards @ (float(gamma) ** np.arange(horizon))
    return Rollouts(
        states=states,
        actions=actions,
        rewards=rewards,
        psi=psi,
        returns=returns,
        average_reward=rewards.mean(axis=(1, 2)),
        n_clipped=n_clipped,
    )


# -- the protocol's batched rollout -------------------------------------------------------
def draw_noise(rngs: Sequence[np.random.Generator], system: Any, n_traj: int, horizon: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """Draw each run's start and action noise from its own generator, in one call per run.

    Returns ``start (m, n_traj, state_dim)`` and ``action (horizon, m, n_traj, action_dim)``;
    the order within a run's draw (start noise first, then step by step) is the order in which
    :func:`proxreg_rl.rollout.rollout` draws, so a single run reproduces it exactly.
    """
    ds, da = system.state_dim, system.action_dim
    n0 = n_traj * ds
    flat = np.stack([r.standard_normal(n0 + horizon * n_traj * da) for r in rngs])
    start = flat[:, :n0].reshape(len(rngs), n_traj, ds)
    action = flat[:, n0:].reshape(len(rngs), horizon, n_traj, da).transpose(1, 0, 2, 3)
    return start, action


def rollout_path(system: Any) -> str:
    """Which implementation :func:`batched_rollout` uses for ``system``.

    ``"linear"`` for Euler-integrated systems whose parameters expose ``A`` and ``B`` (the
    derivative is ``A x + B u``; checked by the tests for every such system), ``"arm"`` for
    the robotic arm, ``"generic"`` otherwise.
    """
    if system.integrator == "euler" and hasattr(system.params, "A") and hasattr(system.params, "B"):
        return "linear"
    if system.name == "arm" and not system.clip and not system.wrap:
        return "arm"
    return "generic"


def _bound(x: np.ndarray, n_clipped: np.ndarray) -> np.ndarray:
    if x.max() <= STATE_BOUND and x.min() >= -STATE_BOUND:  # fast check (False on NaN)
        return x
    bad = ~(np.abs(x) <= STATE_BOUND)
    if bad.any():
        if np.isnan(x).any():
            raise FloatingPointError("a system step produced NaN")
        n_clipped += bad.any(axis=-1).sum(axis=1)
        x = np.clip(x, -STATE_BOUND, STATE_BOUND)
    return x


def _states_generic(system, gains, sig, x, action_noise, states, n_clipped):
    # The shared rollout (proxreg_rl.rollout.rollout) with this batch's pre-drawn noise: the
    # policy's own sampling, the system's own step and limits, the same state bound.
    horizon, m, n_traj, da = action_noise.shape
    policy = LinearGaussianPolicy(states.shape[-1], da)
    ro = rollout(system, policy, gains.reshape(m, -1), sig[:, 0, :], n_traj=n_traj,
                 horizon=horizon, noise=action_noise.transpose(1, 2, 0, 3), start_states=x)
    states[...] = ro.states.transpose(2, 0, 1, 3)
    n_clipped += ro.n_clipped


def _states_linear(system, gains, sig, x, action_noise, states, n_clipped):
    # x' = x + dt (A x + B u), u = K^T x + sigma eps  =>  x' = M x + dt B sigma eps
    horizon = states.shape[0]
    a, b, dt = system.params.A, system.params.B, system.dt
    ds = a.shape[-1]
    mt = np.swapaxes(np.eye(ds) + dt * (a + b @ np.swapaxes(gains, 1, 2)), 1, 2).copy()
    scaled = sig * action_noise  # (H, m, E, da)
    drive = b[None, :, None, :, 0] * scaled[..., 0, None]
    for j in range(1, b.shape[-1]):
        drive = drive + b[None, :, None, :, j] * scaled[..., j, None]
    drive *= dt  # dt B sigma eps, (H, m, E, ds)
    clip, wrap = system.clip, system.wrap
    for t in range(horizon):
        states[t] = x
        if t + 1 == horizon:
            break
        x = _bound(apply_limits(np.matmul(x, mt) + drive[t], clip, wrap), n_clipped)


def _states_arm(system, gains, sig, x, action_noise, states, n_clipped):
    # The arm's equations (proxreg_rl.systems.arm.arm_derivative) in component-major form:
    # the same formulas on contiguous (m, E) arrays, ~8x faster than the (m, E, 4) layout.
    # tests/rl/test_experiment.py checks it against arm_derivative.
    p = system.params
    def col(v):
        return (np.asarray(v, dtype=float)[:, None])
    m22 = col(p.m2 * p.l2**2)
    c = col(p.m2 * p.l1 * p.l2)
    base11 = col((p.m1 + p.m2) * p.l1**2) + m22
    bv = col(p.friction)
    dt = system.dt
    horizon = states.shape[0]

    def f(q2, dq1, dq2, tau1, tau2):
        cos2, sin2 = np.cos(q2), np.sin(q2)
        m12 = m22 + c * cos2
        m11 = base11 + 2.0 * c * cos2
        h = c * sin2
        rhs1 = tau1 + h * (2.0 * dq1 * dq2 + dq2**2) - bv * dq1
        rhs2 = tau2 - h * dq1**2 - bv * dq2
        det = m11 * m22 - m12**2
        return dq1, dq2, (m22 * rhs1 - m12 * rhs2) / det, (m11 * rhs2 - m12 * rhs1) / det

    q = [np.ascontiguousarray(x[..., i]) for i in range(4)]
    g = [[gains[:, i, j, None] for j in range(2)] for i in range(4)]
    for t in range(horizon):
        states[t] = np.stack(q, axis=-1)
        if t + 1 == horizon:
            break
        tau = [g[0][j] * q[0] + g[1][j] * q[1] + g[2][j] * q[2] + g[3][j] * q[3]
               + sig[:, :, j] * action_noise[t, :, :, j] for j in range(2)]
        k1 = f(q[1], q[2], q[3], *tau)
        s2 = [qi + 0.5 * dt * ki for qi, ki in zip(q, k1, strict=False)]
        k2 = f(s2[1], s2[2], s2[3], *tau)
        s3 = [qi + 0.5 * dt * ki for qi, ki in zip(q, k2, strict=False)]
        k3 = f(s3[1], s3[2], s3[3], *tau)
        s4 = [qi + dt * ki for qi, ki in zip(q, k3, strict=False)]
        k4 = f(s4[1], s4[2], s4[3], *tau)
        q = [qi + (dt / 6.0) * (a + 2.0 * b + 2.0 * cc + d)
             for qi, a, b, cc, d in zip(q, k1, k2, k3, k4, strict=False)]
        worst = np.maximum.reduce([np.abs(qi) for qi in q])
        if not (worst <= STATE_BOUND).all():
            xs = _bound(np.stack(q, axis=-1), n_clipped)
            q = [np.ascontiguousarray(xs[..., i]) for i in range(4)]


_PATHS = {"generic": _states_generic, "linear": _states_linear, "arm": _states_arm}


def batched_rollout(system: Any, theta: np.ndarray, sigma: np.ndarray, start_noise: np.ndarray,
                    action_noise: np.ndarray, gamma: float, *, path: str | None = None
                    ) -> tuple[Sample, np.ndarray]:
    """Roll out ``m`` linear Gaussian policies on the ``m`` rows of ``system`` with given noise.

    The noise is an input (so that each run's noise comes from its own generator), and only
    what eNAC needs is kept.  The ``"generic"`` path is :func:`proxreg_rl.rollout.rollout` itself
    (given that noise and the start states); the statistics are then formed here from the states
    and the noise (score ``s_i eps_j / sigma_j``) as run-major sums, so that a run's numbers do
    not depend on the other runs in the batch.

    Why the two fast paths exist: the protocol's systems all take them (five linear systems and
    the arm), and they are 2-3x faster per rollout than the shared path (measured with 30 runs x
    50 trajectories x 150 steps: spring_mass 32 vs 105 ms, cartpole 54 vs 134 ms, arm 95 vs
    212 ms). The linear path's closed-loop matrix also rounds differently from ``x + dt (A x +
    B u)`` (relative 1e-16 to 1e-8 on ``psi``), so switching the linear systems to the shared
    path would change the published protocol numbers. Both fast paths are checked against the
    shared one by ``tests/rl/test_experiment.py``.

    Parameters
    ----------
    system : System
        ``m`` rows (tasks, possibly repeated).
    theta : numpy.ndarray
        ``(m, d)`` parameters.
    sigma : numpy.ndarray
        ``(m, action_dim)``.
    start_noise, action_noise : numpy.ndarray
        From :func:`draw_noise`.
    gamma : float
        Discount.
    path : {"generic", "linear", "arm"}, optional
        Implementation (default :func:`rollout_path`).  ``"generic"`` steps the system's own
        ``derivative`` with the shared integrator; ``"linear"`` folds the policy into the
        closed-loop matrix ``I + dt (A + B K^T)`` of the system's ``A``, ``B``; ``"arm"`` runs
        the arm's equations on component-major arrays. All agree to rounding.

    Returns
    -------
    sample : Sample
        eNAC statistics per row.
    n_clipped : numpy.ndarray
        ``(m,)`` (trajectory, step) pairs clipped at the state bound.

    """
    from proxreg_rl.learners import Sample  # lazily: learners imports proxreg

    m, n_traj, ds = start_noise.shape
    horizon, da = action_noise.shape[0], action_noise.shape[-1]
    gains = theta.reshape(m, ds, da)
    sig = sigma[:, None, :]
    x = system.start_mean[:, None, :] + START_STD * start_noise
    states = np.empty((horizon, m, n_traj, ds))
    n_clipped = np.zeros(m, dtype=int)
    run = _PATHS[path or rollout_path(system)]
    with np.errstate(over="ignore", invalid="ignore"):
        run(system, gains, sig, x, action_noise, states, n_clipped)
    # Every per-run statistic below is an elementwise product followed by a sum along the
    # last, contiguous axis of a run-major array, so that a run's numbers do not depend on
    # which (or how many) other runs share the batch: bitwise reproducible under resume.
    disc = float(gamma) ** np.arange(horizon)
    s_r = np.ascontiguousarray(states.transpose(1, 2, 3, 0))  # (m, E, ds, H)
    z_r = np.ascontiguousarray((action_noise / sig).transpose(1, 2, 3, 0))  # (m, E, da, H)
    # the score of K_ij is s_i (a_j - (K^T s)_j) / sigma_j^2 = s_i z_j with z = eps / sigma
    sq = s_r[:, :, 0] ** 2
    for i in range(1, ds):
        sq = sq + s_r[:, :, i] ** 2
    cost = np.sqrt(sq)  # ||x_t - x_g|| with the goal at the origin; (m, E, H)
    cost_returns = np.sum(cost * disc, axis=-1)
    s_disc = s_r * disc
    psi = np.empty((m, n_traj, ds, da))
    for i in range(ds):
        for j in range(da):
            psi[:, :, i, j] = np.sum(s_disc[:, :, i] * z_r[:, :, j], axis=-1)
    mean_cost = np.mean(cost.reshape(m, -1), axis=-1)
    sample = Sample(psi=psi.reshape(m, n_traj, ds * da), returns=-cost_returns,
                    cost_returns=cost_returns, reward=-mean_cost, cost=mean_cost)
    return sample, n_clipped


