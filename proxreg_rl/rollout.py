"""The one batched rollout of linear Gaussian policies on the systems.

Every rollout of the project goes through the kernels of this module (:func:`simulate`):

* ``"linear"`` for Euler-integrated linear systems: the policy folded into the closed-loop
  matrix ``I + dt (A + B K^T)`` of the system's own ``A`` and ``B``;
* ``"arm"`` for the arm: RK4 of :func:`proxreg_rl.systems.arm.arm_accelerations` (the arm's one
  physics, also behind ``Arm.derivative``) on component-major arrays, ~8x faster than the
  ``(..., 4)`` layout;
* ``"generic"`` for anything else: the system's ``derivative`` through the shared integrator.

Episode handling (``episode``):

* ``"legacy"``: after each step the system's clip and angle wrap, then every component is
  clipped to ``[-STATE_BOUND, STATE_BOUND]`` (counted in ``n_clipped``); a NaN raises
  ``FloatingPointError`` (:func:`bound_states`, the one state bound);
* ``"terminate"``: no clip and no wrap (a wrap has no meaning in a linearised model); an
  episode ends at the first state with ``||x|| > state_limit``; from then on each step costs
  ``state_limit`` (an absorbing state at the limit) and adds no score.  So no diverging
  state weighs more than ``state_limit`` per step.  ``n_clipped`` counts the terminated
  (trajectory, step) pairs.

:func:`rollout` returns whole trajectories from a policy object and a generator;
:func:`batched_rollout` returns only the eNAC statistics of ``m`` runs from pre-drawn noise
(:func:`draw_noise`), with every per-run sum reduced run by run so that a run's numbers do not
depend on the other runs of the batch.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from proxreg_rl.systems.base import START_STD, check_n_tasks, check_rng
from proxreg_rl.systems.integrate import apply_limits, integrate_step

if TYPE_CHECKING:
    from proxreg_rl.learners import Sample

__all__ = ["EPISODES", "STATE_BOUND", "Rollouts", "batched_rollout", "bound_states", "draw_noise",
           "rollout", "rollout_path", "simulate"]

#: Episode handling rules (module docstring).
EPISODES = ("legacy", "terminate")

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
    episode: str = "legacy",
    state_limit: float | None = None,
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
    episode, state_limit : str, float, optional
        Episode handling (module docstring); ``state_limit`` is needed by ``"terminate"``.
    start_states : array_like, optional
        ``(n_tasks, n_traj, state_dim)`` start states ``x_0``, used instead of
        ``system.reset(n_traj, rng=rng)``.

    Returns
    -------
    Rollouts
        States, actions, rewards and the eNAC statistics ``psi`` and ``returns``.

    Notes
    -----
    The states come from :func:`simulate` (one kernel for every rollout of the project). With
    the default ``episode="legacy"`` every state is clipped to ``|x| <= STATE_BOUND`` after
    each step and the clipped rows are counted in ``n_clipped``; a NaN raises
    ``FloatingPointError``. The noise is drawn from ``rng`` as the start states
    ``(n_tasks, n_traj, state_dim)`` and then ``(n_tasks, n_traj, action_dim)`` per step.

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
    sigma = policy._check_sigma(sigma, n_tasks, 2)
    if start_states is None:
        x = system.reset(n_traj, rng=rng)
    else:
        x = np.array(start_states, dtype=float)
        if x.shape != (n_tasks, n_traj, ds):
            raise ValueError(f"`start_states` must have shape ({n_tasks}, {n_traj}, {ds}), "
                             f"got {x.shape}")
    if noise is None:
        eps = rng.standard_normal((horizon, n_tasks, n_traj, da))  # the per-step draws, at once
    else:
        noise = np.asarray(noise, dtype=float)
        if noise.shape != (n_tasks, n_traj, horizon, da):
            raise ValueError(f"`noise` must have shape ({n_tasks}, {n_traj}, {horizon}, {da}), "
                             f"got {noise.shape}")
        eps = noise.transpose(2, 0, 1, 3)
    gains = theta.reshape(n_tasks, ds, da)
    sig = sigma[:, None, :]
    states, n_clipped, t_end = simulate(system, gains, sig, x, eps, episode=episode,
                                        state_limit=state_limit)
    states = states.transpose(1, 2, 0, 3)  # (n_tasks, E, H, ds)
    eps = eps.transpose(1, 2, 0, 3)
    actions = np.einsum("kij,keti->ketj", gains, states) + sig[:, :, None, :] * eps
    alive = np.arange(horizon) < t_end[..., None]  # (n_tasks, E, H)
    rewards = np.where(alive, system.reward(states, actions), -_limit(episode, state_limit))
    disc = float(gamma) ** np.arange(horizon)
    z = np.where(alive[..., None], eps / sig[:, :, None, :], 0.0)
    psi = np.einsum("keti,ketj,t->keij", states, z, disc).reshape(n_tasks, n_traj, -1)
    returns = rewards @ disc
    return Rollouts(states=states, actions=actions, rewards=rewards, psi=psi, returns=returns,
                    average_reward=rewards.mean(axis=(1, 2)), n_clipped=n_clipped)


def _limit(episode: str, state_limit: float | None) -> float:
    if episode not in EPISODES:
        raise ValueError(f"`episode` must be one of {EPISODES}, got {episode!r}")
    if episode == "legacy":
        return 0.0
    if state_limit is None or not (np.isfinite(state_limit) and state_limit > 0):
        raise ValueError(f"episode 'terminate' needs a positive finite `state_limit`, got "
                         f"{state_limit!r}")
    return float(state_limit)


def bound_states(x: np.ndarray, n_clipped: np.ndarray | None = None) -> np.ndarray:
    """Clip every component to ``[-STATE_BOUND, STATE_BOUND]``; the one state bound.

    ``x`` is ``(m, ..., state_dim)``; ``n_clipped`` (``(m,)`` int, updated in place) counts the
    rows (all but the first and last axes) that had a component beyond the bound or infinite.
    A NaN raises ``FloatingPointError`` (a policy whose states overflow is not representable).
    Returns ``x`` itself when nothing is out of bound.
    """
    if x.max() <= STATE_BOUND and x.min() >= -STATE_BOUND:  # fast check (False on NaN)
        return x
    if np.isnan(x).any():
        raise FloatingPointError(
            "a system step produced NaN; the policy parameters are probably non-finite or "
            "too large for the state bound to contain")
    bad = ~(np.abs(x) <= STATE_BOUND)
    if n_clipped is not None:
        n_clipped += bad.any(axis=-1).reshape(x.shape[0], -1).sum(axis=1)
    return np.clip(x, -STATE_BOUND, STATE_BOUND)


class _Episode:
    """Post-step handling of a batch (module docstring); ``after(x_next, x, t)``."""

    def __init__(self, system: Any, episode: str, state_limit: float | None, m: int,
                 n_traj: int, horizon: int) -> None:
        self.limit = _limit(episode, state_limit)
        self.legacy = episode == "legacy"
        self.clip, self.wrap = system.clip, system.wrap
        self.n_clipped = np.zeros(m, dtype=int)
        self.t_end = np.full((m, n_traj), horizon, dtype=int)
        self.alive = np.ones((m, n_traj), dtype=bool)
        self.horizon = horizon
        # |x_i| <= box for every i implies ||x|| <= limit (with a margin for rounding)
        self.box = self.limit / np.sqrt(system.state_dim) * (1.0 - 1e-9)

    def after(self, x_next: np.ndarray, x: np.ndarray, t: int) -> np.ndarray:
        if self.legacy:
            return bound_states(apply_limits(x_next, self.clip, self.wrap), self.n_clipped)
        if x_next.max() <= self.box and x_next.min() >= -self.box:  # no ||x|| beyond the limit
            return x_next  # (False on NaN)
        sq = x_next[..., 0] * x_next[..., 0]  # elementwise, row by row: batch invariant
        for i in range(1, x_next.shape[-1]):
            sq += x_next[..., i] * x_next[..., i]
        over = ~(sq <= self.limit**2)  # NaN and inf terminate too
        if not over.any():
            return x_next
        ended = over & self.alive
        if ended.any():
            self.t_end[ended] = t + 1
            self.alive &= ~over
        # ended episodes keep their last state (in place: x_next is the caller's new buffer)
        np.copyto(x_next, x, where=~self.alive[..., None])
        return x_next

    def finish(self) -> None:
        if not self.legacy:
            self.n_clipped[:] = (self.horizon - self.t_end).sum(axis=1)


def _states_linear(system, gains, sig, x, action_noise, states, ep):
    # x' = x + dt (A x + B u), u = K^T x + sigma eps  =>  x' = M x + dt B sigma eps
    horizon = states.shape[0]
    a, b, dt = system.params.A, system.params.B, system.dt
    ds = a.shape[-1]
    mt = np.swapaxes(np.eye(ds) + dt * (a + b @ np.swapaxes(gains, 1, 2)), 1, 2).copy()
    bj = [b[:, None, :, j] for j in range(b.shape[-1])]
    scaled = sig * action_noise  # (H, m, E, da)
    drive = np.empty_like(x)
    term = np.empty_like(x)
    states[0] = x
    for t in range(horizon - 1):
        # dt B sigma eps_t, step by step in place (the operations of one (H, m, E, ds) array,
        # without its memory traffic)
        np.multiply(bj[0], scaled[t, ..., 0, None], out=drive)
        for j in range(1, len(bj)):
            drive += np.multiply(bj[j], scaled[t, ..., j, None], out=term)
        drive *= dt
        nxt = np.matmul(states[t], mt, out=states[t + 1])
        nxt += drive
        res = ep.after(nxt, states[t], t)
        if res is not nxt:
            states[t + 1] = res


def _states_arm(system, gains, sig, x, action_noise, states, ep):
    from proxreg_rl.systems.arm import arm_accelerations, arm_constants

    const = arm_constants(system.params, 2)
    dt = system.dt
    horizon = states.shape[0]

    def f(q2, dq1, dq2, tau1, tau2):
        return (dq1, dq2) + arm_accelerations(q2, dq1, dq2, tau1, tau2, const)

    q = [np.ascontiguousarray(x[..., i]) for i in range(4)]
    g = [[gains[:, i, j, None] for j in range(2)] for i in range(4)]
    # the bound on every component below which ep.after changes nothing (False on NaN)
    fast = ep.box if not ep.legacy else (STATE_BOUND if not ep.clip and not ep.wrap else None)
    for t in range(horizon):
        states[t] = np.stack(q, axis=-1)
        if t + 1 == horizon:
            break
        tau = [g[0][j] * q[0] + g[1][j] * q[1] + g[2][j] * q[2] + g[3][j] * q[3]
               + sig[:, :, j] * action_noise[t, :, :, j] for j in range(2)]
        k1 = f(q[1], q[2], q[3], *tau)
        s2 = [qi + 0.5 * dt * ki for qi, ki in zip(q, k1, strict=True)]
        k2 = f(s2[1], s2[2], s2[3], *tau)
        s3 = [qi + 0.5 * dt * ki for qi, ki in zip(q, k2, strict=True)]
        k3 = f(s3[1], s3[2], s3[3], *tau)
        s4 = [qi + dt * ki for qi, ki in zip(q, k3, strict=True)]
        k4 = f(s4[1], s4[2], s4[3], *tau)
        new = [qi + (dt / 6.0) * (a + 2.0 * b + 2.0 * cc + d)
               for qi, a, b, cc, d in zip(q, k1, k2, k3, k4, strict=True)]
        if fast is not None and all(qi.max() <= fast and qi.min() >= -fast for qi in new):
            q = new  # nothing to clip or terminate: ep.after would return the states as they are
            continue
        xs = ep.after(np.stack(new, axis=-1), states[t], t)
        q = [np.ascontiguousarray(xs[..., i]) for i in range(4)]


def _states_generic(system, gains, sig, x, action_noise, states, ep):
    horizon = states.shape[0]
    for t in range(horizon):
        states[t] = x
        if t + 1 == horizon:
            break
        u = np.einsum("kij,kei->kej", gains, x) + sig * action_noise[t]
        nxt = integrate_step(system.derivative, x, u, system.dt, system.integrator)
        x = ep.after(nxt, x, t)


_PATHS = {"generic": _states_generic, "linear": _states_linear, "arm": _states_arm}


def simulate(system: Any, gains: np.ndarray, sig: np.ndarray, x0: np.ndarray,
             action_noise: np.ndarray, *, episode: str = "legacy",
             state_limit: float | None = None, path: str | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Simulate ``m`` closed loops ``u = K^T x + sigma eps``: the one kernel of every rollout.

    Parameters
    ----------
    system : System
        ``m`` rows (tasks, possibly repeated).
    gains : numpy.ndarray
        ``(m, state_dim, action_dim)``: ``K`` per row.
    sig : numpy.ndarray
        ``(m, 1, action_dim)`` standard deviations.
    x0 : numpy.ndarray
        ``(m, n_traj, state_dim)`` start states.
    action_noise : numpy.ndarray
        ``(horizon, m, n_traj, action_dim)`` standard normal ``eps``.
    episode, state_limit : str, float
        Episode handling (module docstring).
    path : {"linear", "arm", "generic"}, optional
        Kernel (default :func:`rollout_path`); all agree to rounding.

    Returns
    -------
    states : numpy.ndarray
        ``(horizon, m, n_traj, state_dim)``.
    n_clipped : numpy.ndarray
        ``(m,)`` clipped (legacy) or terminated (terminate) (trajectory, step) pairs.
    t_end : numpy.ndarray
        ``(m, n_traj)``: the steps before termination (``horizon`` if none).

    """
    horizon, m, n_traj, _ = action_noise.shape
    states = np.empty((horizon, m, n_traj, system.state_dim))
    ep = _Episode(system, episode, state_limit, m, n_traj, horizon)
    with np.errstate(over="ignore", invalid="ignore"):
        _PATHS[path or rollout_path(system)](system, gains, sig, np.asarray(x0, dtype=float),
                                             action_noise, states, ep)
    ep.finish()
    return states, ep.n_clipped, ep.t_end


# -- the protocol's batched rollout -------------------------------------------------------
def draw_noise(rngs: Sequence[np.random.Generator], system: Any, n_traj: int, horizon: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """Draw each run's start and action noise from its own generator, in one call per run.

    Returns ``start (m, n_traj, state_dim)`` and ``action (horizon, m, n_traj, action_dim)``;
    for one run the order (start noise first, then step by step) is the order in which
    :func:`rollout` draws, so a single run reproduces it exactly.
    """
    ds, da = system.state_dim, system.action_dim
    n0 = n_traj * ds
    flat = np.empty((len(rngs), n0 + horizon * n_traj * da))
    for row, r in zip(flat, rngs, strict=True):
        r.standard_normal(out=row)  # the same numbers as r.standard_normal(len(row))
    start = flat[:, :n0].reshape(len(rngs), n_traj, ds)
    # time-major and contiguous: the simulation reads one (m, n_traj, da) slice per step
    action = np.ascontiguousarray(
        flat[:, n0:].reshape(len(rngs), horizon, n_traj, da).transpose(1, 0, 2, 3))
    return start, action


def rollout_path(system: Any) -> str:
    """Which kernel :func:`simulate` uses for ``system``.

    ``"linear"`` for Euler-integrated systems whose parameters expose ``A`` and ``B`` (the
    derivative is ``A x + B u``; checked by the tests for every such system), ``"arm"`` for
    the robotic arm, ``"generic"`` otherwise.
    """
    if system.integrator == "euler" and hasattr(system.params, "A") and hasattr(system.params, "B"):
        return "linear"
    if system.name == "arm" and system.integrator == "rk4":
        return "arm"
    return "generic"


def batched_rollout(system: Any, theta: np.ndarray, sigma: np.ndarray, start_noise: np.ndarray,
                    action_noise: np.ndarray, gamma: float, *, path: str | None = None,
                    episode: str = "legacy", state_limit: float | None = None
                    ) -> tuple[Sample, np.ndarray]:
    """Roll out ``m`` linear Gaussian policies on the ``m`` rows of ``system`` with given noise.

    The noise is an input (so that each run's noise comes from its own generator), and only
    what eNAC needs is kept: per episode the discounted score sum ``psi`` (score
    ``x_i eps_j / sigma_j``), the discounted return and cost return, and per row the mean
    reward per step.  Every per-run statistic is an elementwise product followed by a sum along
    the last, contiguous axis of a run-major array, so a run's numbers do not depend on which
    (or how many) other runs share the batch: bitwise reproducible under resume and batching.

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
        Kernel of :func:`simulate` (default :func:`rollout_path`).
    episode, state_limit : str, float, optional
        Episode handling (module docstring).

    Returns
    -------
    sample : Sample
        eNAC statistics per row.
    n_clipped : numpy.ndarray
        ``(m,)`` clipped or terminated (trajectory, step) pairs.

    """
    from proxreg_rl.learners import Sample  # lazily: learners imports proxreg

    m, n_traj, ds = start_noise.shape
    horizon, da = action_noise.shape[0], action_noise.shape[-1]
    gains = theta.reshape(m, ds, da)
    sig = sigma[:, None, :]
    x = system.start_mean[:, None, :] + START_STD * start_noise
    states, n_clipped, t_end = simulate(system, gains, sig, x, action_noise, episode=episode,
                                        state_limit=state_limit, path=path)
    disc = float(gamma) ** np.arange(horizon)
    # "legacy" keeps the summation order of the first reproduction (its numbers reproduce)
    stats = _statistics_legacy if episode == "legacy" else _statistics
    psi, cost_returns, mean_cost = stats(states, action_noise, sig, disc, t_end, episode,
                                         state_limit)
    sample = Sample(psi=psi.reshape(m, n_traj, ds * da), returns=-cost_returns,
                    cost_returns=cost_returns, reward=-mean_cost, cost=mean_cost)
    return sample, n_clipped


def _statistics_legacy(states, action_noise, sig, disc, t_end, episode, state_limit):
    """:func:`_statistics` in the run-major layout and summation order of the first version.

    Used for ``episode="legacy"`` so that the ``legacy-2026`` preset reproduces its numbers
    (every sum is along the last, contiguous axis of a run-major copy: also batch invariant).
    """
    horizon, m, n_traj, ds = states.shape
    da = action_noise.shape[-1]
    s_r = np.ascontiguousarray(states.transpose(1, 2, 3, 0))  # (m, E, ds, H)
    z_r = np.ascontiguousarray((action_noise / sig).transpose(1, 2, 3, 0))  # (m, E, da, H)
    # the score of K_ij is s_i (a_j - (K^T s)_j) / sigma_j^2 = s_i z_j with z = eps / sigma
    sq = s_r[:, :, 0] ** 2
    for i in range(1, ds):
        sq = sq + s_r[:, :, i] ** 2
    cost = np.sqrt(sq)  # ||x_t - x_g|| with the goal at the origin; (m, E, H)
    if episode != "legacy" and (t_end < horizon).any():
        alive = np.arange(horizon) < t_end[..., None]  # (m, E, H)
        cost = np.where(alive, cost, _limit(episode, state_limit))
        z_r = z_r * alive[:, :, None, :]
    cost_returns = np.sum(cost * disc, axis=-1)
    s_disc = s_r * disc
    psi = np.empty((m, n_traj, ds, da))
    for i in range(ds):
        for j in range(da):
            psi[:, :, i, j] = np.sum(s_disc[:, :, i] * z_r[:, :, j], axis=-1)
    mean_cost = np.mean(cost.reshape(m, -1), axis=-1)
    return psi, cost_returns, mean_cost


def _time_sum(a: np.ndarray) -> np.ndarray:
    # sum over the leading (time) axis, slice after slice: the same order for every element
    # whatever the other axes are (numpy's own reduction switches to pairwise summation
    # when the other axes have size 1)
    out = a[0].copy()
    for t in range(1, a.shape[0]):
        out += a[t]
    return out


def _statistics(states, action_noise, sig, disc, t_end, episode, state_limit):
    """Return the eNAC statistics of ``states (H, m, E, ds)`` and ``action_noise (H, m, E, da)``.

    Returns ``psi (m, E, ds, da)``, the discounted cost returns ``(m, E)`` and the mean cost
    per step ``(m,)``.  Every operation is elementwise or a sum over time in time order
    (:func:`_time_sum`), so a run's numbers do not depend on the other runs of the batch
    (tested bitwise), and nothing is copied into a run-major layout.
    """
    horizon, m, n_traj, ds = states.shape
    sq = np.multiply(states[..., 0], states[..., 0])
    tmp = np.empty_like(sq)
    for i in range(1, ds):
        sq += np.multiply(states[..., i], states[..., i], out=tmp)
    cost = np.sqrt(sq, out=sq)  # ||x_t - x_g|| with the goal at the origin; (H, m, E)
    # the score of K_ij is s_i (a_j - (K^T s)_j) / sigma_j^2 = s_i z_j with z = eps / sigma
    tdisc = disc[:, None, None]
    if episode != "legacy" and (t_end < horizon).any():
        alive = np.arange(horizon)[:, None, None] < t_end  # (H, m, E)
        cost = np.where(alive, cost, _limit(episode, state_limit))
        zd = action_noise / sig * (tdisc * alive)[..., None]
    else:
        zd = action_noise / sig * tdisc[..., None]  # (H, m, E, da)
    cost_returns = _time_sum(cost * tdisc)  # (m, E)
    mean_cost = np.sum(_time_sum(cost), axis=-1) / (n_traj * horizon)
    psi = np.empty((m, n_traj, ds, zd.shape[-1]))
    prod = np.empty((m, n_traj, ds))
    for j in range(zd.shape[-1]):
        zj = np.ascontiguousarray(zd[..., j, None])  # (H, m, E, 1)
        acc = states[0] * zj[0]
        for t in range(1, horizon):
            acc += np.multiply(states[t], zj[t], out=prod)
        psi[..., j] = acc
    return psi, cost_returns, mean_cost
