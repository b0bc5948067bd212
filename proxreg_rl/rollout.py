"""Batched rollouts of a policy on every task of a system at once."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from proxreg_rl.systems.base import check_n_tasks, check_rng

__all__ = ["STATE_BOUND", "Rollouts", "rollout"]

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
        (:func:`proxreg_rl.experiment.batched_rollout`).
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
