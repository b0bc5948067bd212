"""The seed's Figure 3 protocol: systems x methods x tasks, a resumable run store, executors.

Execution unit
--------------
A *group* is one system with all its requested (method, task) runs.  All runs of a group step
together: at every iteration the parameters of every run (``m = methods x tasks`` rows) go
through **one** batched rollout (:func:`batched_rollout`, arrays ``(m, n_traj, dim)``), then
each learner consumes its rows; the two-step's second query (at ``mu``) is a second batched
rollout over the two-step rows only.  This removes the per-run Python loop over time, which is
what dominates a rollout's cost.

Randomness
----------
Every run (system, method, task) has its own :class:`numpy.random.Generator`, spawned from the
root seed by ``SeedSequence(seed, spawn_key=(1, system, method, task))``; every rollout of a
run draws its start noise and all its action noise from that generator in one call and the
noise is fed into the batched rollout.  Each task's parameters, start mean, ``theta0``,
``sigma`` and ``k`` come from ``SeedSequence(seed, spawn_key=(0, system, task))`` and are shared
by the methods.  So a run's numbers do not depend on which other runs share its batch, on
``--jobs``, or on resuming.

Run store
---------
``<out>/protocol.json`` (the protocol's settings, checked on every start: a mismatch is an
error), ``<out>/runs/<system>/<method>/task<NN>/{metrics.npz,run.json}`` (``run.json`` written
last, so it marks a finished run), ``<out>/results.csv`` assembled from the run folders in
canonical order at the end.  Every file is written to a temporary file and ``os.replace``-d.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import os
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from proxreg._files import atomic_write
from proxreg_rl import systems as systems_mod
from proxreg_rl.constraints import PROJECTIONS, PaperConstraint, choose_k
from proxreg_rl.learners import METHODS, STEPS, Sample, make_learner
from proxreg_rl.policies import LinearGaussianPolicy, sample_sigma
from proxreg_rl.rollout import STATE_BOUND, rollout
from proxreg_rl.systems.base import START_STD
from proxreg_rl.systems.integrate import apply_limits

__all__ = [
    "COLUMNS",
    "Protocol",
    "ProtocolError",
    "RunKey",
    "assemble",
    "batched_rollout",
    "rollout_path",
    "read_results",
    "reproduce",
    "run_group",
    "summary",
    "summary_table",
    "task_setup",
]

#: Columns of ``results.csv``, in order.
COLUMNS = (
    "system", "method", "task", "iteration", "reward", "learner_reward", "in_set",
    "projection_distance", "projection_time", "projected", "safeguarded", "residual",
    "rank_deficient", "n_clipped", "uncertified",
)
_METRICS = COLUMNS[4:]
_FORMAT_VERSION = 2  # 2: the uncertified column


class ProtocolError(ValueError):
    """Bad protocol input or a run store that does not match the requested protocol."""


@dataclasses.dataclass(frozen=True)
class Protocol:
    """Settings of a reproduce run (defaults: the seed's protocol).

    Parameters
    ----------
    systems, methods : tuple of str
        Which systems (:data:`proxreg_rl.systems.NAMES`) and methods (``mann``, ``two_step``,
        ``pnac``) to run.
    tasks : int
        Tasks per system (10).  Task ``t`` is the same whatever ``tasks`` is.
    iterations, trajectories, horizon : int
        1000 updates, 50 episodes of 150 steps per eNAC estimate.
    seed : int
        Root seed.
    gamma : float
        Discount of ``psi`` and the returns (0.9).
    step, step_size : str, float
        Step normalisation of the learners (:mod:`proxreg_rl.learners`).
    projection : {"exact", "decomposition"}
        Projection of Mann and two-step.
    k_scale : float
        ``k = k_scale * ||theta0_{1:n-1}||^2`` per task (:func:`~proxreg_rl.constraints.choose_k`).
    reuse_gradient : bool
        Two-step's cheap variant (one eNAC estimate per update).

    """

    systems: tuple[str, ...] = systems_mod.NAMES
    methods: tuple[str, ...] = tuple(METHODS)
    tasks: int = 10
    iterations: int = 1000
    trajectories: int = 50
    horizon: int = 150
    seed: int = 0
    gamma: float = 0.9
    step: str = "unit"
    step_size: float = 0.1
    projection: str = "exact"
    k_scale: float = 1.0
    reuse_gradient: bool = False

    def __post_init__(self) -> None:
        systems = tuple(self.systems)
        methods = tuple(self.methods)
        for name in systems:
            if name not in systems_mod.NAMES:
                raise ProtocolError(
                    f"unknown system {name!r}; valid: {', '.join(systems_mod.NAMES)}")
        for name in methods:
            if name not in METHODS:
                raise ProtocolError(f"unknown method {name!r}; valid: {', '.join(METHODS)}")
        if not systems or not methods:
            raise ProtocolError("at least one system and one method are needed")
        if len(set(systems)) != len(systems) or len(set(methods)) != len(methods):
            raise ProtocolError("systems and methods must not repeat")
        # canonical order, so that the CSV order does not depend on how they were listed
        object.__setattr__(self, "systems", tuple(n for n in systems_mod.NAMES if n in systems))
        object.__setattr__(self, "methods", tuple(n for n in METHODS if n in methods))
        for name in ("tasks", "iterations", "trajectories", "horizon"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ProtocolError(f"`{name}` must be a positive integer, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise ProtocolError(f"`seed` must be a non-negative integer, got {self.seed!r}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ProtocolError(f"`gamma` must be in [0, 1], got {self.gamma!r}")
        if self.step not in STEPS:
            raise ProtocolError(f"`step` must be one of {STEPS}, got {self.step!r}")
        if self.projection not in PROJECTIONS:
            raise ProtocolError(f"`projection` must be one of {PROJECTIONS}")
        if not (self.step_size > 0 and self.k_scale > 0):
            raise ProtocolError("`step_size` and `k_scale` must be positive")

    def store_config(self) -> dict[str, Any]:
        """Return the settings every run of a store must share (not systems/methods/tasks)."""
        d = dataclasses.asdict(self)
        for name in ("systems", "methods", "tasks"):
            d.pop(name)
        d["format"] = _FORMAT_VERSION
        return d

    def learner_options(self, method: str) -> dict[str, Any]:
        """Options passed to :func:`proxreg_rl.learners.make_learner` for ``method``."""
        opts: dict[str, Any] = {"step": self.step, "step_size": self.step_size}
        if method != "pnac":
            opts["projection"] = self.projection
        if method == "two_step":
            opts["reuse_gradient"] = self.reuse_gradient
        return opts


@dataclasses.dataclass(frozen=True, order=True)
class RunKey:
    """One run: (system, method, task)."""

    system: str
    method: str
    task: int

    def folder(self, out: Path) -> Path:
        """Return the run's folder in the store under ``out``."""
        return Path(out) / "runs" / self.system / self.method / f"task{self.task:02d}"

    def seed_sequence(self, seed: int) -> np.random.SeedSequence:
        """Seed of the run's own noise stream (keyed by system, method, task)."""
        return np.random.SeedSequence(seed, spawn_key=(
            1, systems_mod.NAMES.index(self.system), list(METHODS).index(self.method), self.task))


# -- tasks --------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class TaskSetup:
    """Everything shared by the methods on one group's tasks (rows = tasks)."""

    system: Any
    theta0: np.ndarray
    sigma: np.ndarray
    k: np.ndarray


def task_setup(name: str, tasks: Iterable[int], seed: int) -> TaskSetup:
    """Draw the tasks ``tasks`` of system ``name``: parameters, start mean, theta0, sigma, k.

    Each task has its own stream ``SeedSequence(seed, spawn_key=(0, system, task))``, so task
    ``t`` does not depend on how many tasks are drawn.
    """
    tasks = list(tasks)
    parts, theta0, sigma = [], [], []
    for t in tasks:
        rng = np.random.default_rng(np.random.SeedSequence(
            seed, spawn_key=(0, systems_mod.NAMES.index(name), t)))
        sysk = systems_mod.make(name, 1, rng=rng)
        policy = LinearGaussianPolicy.for_system(sysk)
        theta0.append(policy.initial_theta(1, rng=rng)[0])
        sigma.append(sample_sigma(1, sysk.action_dim, rng=rng)[0])
        parts.append(sysk)
    cls = type(parts[0])
    fields = [f.name for f in dataclasses.fields(parts[0].params)]
    params = type(parts[0].params)(
        **{f: np.concatenate([getattr(p.params, f) for p in parts]) for f in fields})
    system = cls(params, np.concatenate([p.start_mean for p in parts]))
    theta0 = np.array(theta0)
    return TaskSetup(system, theta0, np.array(sigma), choose_k(theta0))


# -- rollouts -----------------------------------------------------------------------------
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


# -- one group ----------------------------------------------------------------------------
def run_group(protocol: Protocol, system: str, keys: Sequence[RunKey],
              progress: Callable[[int], None] | None = None) -> dict[RunKey, dict[str, np.ndarray]]:
    """Run the runs ``keys`` (all of system ``system``) together; return their metrics.

    Returns ``{key: {column: (iterations,) array}}`` for the metric columns.
    """
    keys = sorted(keys, key=lambda k: (list(METHODS).index(k.method), k.task))
    tasks = sorted({k.task for k in keys})
    setup = task_setup(system, tasks, protocol.seed)
    row_of_task = {t: i for i, t in enumerate(tasks)}
    n_it, E, H = protocol.iterations, protocol.trajectories, protocol.horizon
    methods = [m for m in METHODS if any(k.method == m for k in keys)]
    plan = []  # (method, learner, keys, task rows)
    for method in methods:
        mkeys = [k for k in keys if k.method == method]
        rows = np.array([row_of_task[k.task] for k in mkeys])
        constraints = [PaperConstraint(setup.theta0.shape[1], float(setup.k[r])) for r in rows]
        learner = make_learner(method, constraints, **protocol.learner_options(method))
        plan.append((method, learner, mkeys, rows))
    all_rows = np.concatenate([p[3] for p in plan])
    rngs = {k: np.random.default_rng(k.seed_sequence(protocol.seed)) for k in keys}
    states = [p[1].init_state(setup.theta0[p[3]]) for p in plan]
    sys_stage = {0: setup.system.select(all_rows)}
    sigma_all = setup.sigma[all_rows]
    metrics = {k: {c: np.empty(n_it) for c in _METRICS} for k in keys}
    offsets = np.cumsum([0] + [len(p[2]) for p in plan])
    max_stages = max(p[1].n_stages for p in plan)
    for stage in range(1, max_stages):
        idx = [i for i, p in enumerate(plan) if p[1].n_stages > stage]
        rows = np.concatenate([plan[i][3] for i in idx])
        sys_stage[stage] = setup.system.select(rows)

    for it in range(n_it):
        in_set = [p[1].contains(s.theta) for p, s in zip(plan, states, strict=False)]
        clipped = [None] * len(plan)
        for stage in range(max_stages):
            idx = [i for i, p in enumerate(plan) if p[1].n_stages > stage]
            theta = np.concatenate([plan[i][1].query(states[i], stage) for i in idx])
            run_keys = [k for i in idx for k in plan[i][2]]
            rows = np.concatenate([plan[i][3] for i in idx])
            start, action = draw_noise([rngs[k] for k in run_keys], setup.system, E, H)
            sig = sigma_all if stage == 0 else setup.sigma[rows]
            sample, n_clip = batched_rollout(sys_stage[stage], theta, sig, start, action,
                                             protocol.gamma)
            lo = 0
            for i in idx:
                n = len(plan[i][2])
                part = Sample(*(f[lo:lo + n] for f in sample))
                if stage == 0:
                    clipped[i] = n_clip[lo:lo + n]
                states[i] = plan[i][1].advance(states[i], stage, part)
                lo += n
        for i, (_, _, mkeys, _) in enumerate(plan):
            s = states[i]
            values = {"reward": s.reward, "learner_reward": s.learner_reward,
                      "in_set": in_set[i], "projection_distance": s.projection_distance,
                      "projection_time": s.projection_time, "projected": s.projected,
                      "safeguarded": s.safeguarded, "residual": s.residual,
                      "rank_deficient": s.rank_deficient, "n_clipped": clipped[i],
                      "uncertified": s.uncertified}
            for j, k in enumerate(mkeys):
                for c in _METRICS:
                    metrics[k][c][it] = values[c][j]
        if progress is not None:
            progress(1)
    del offsets
    return metrics


# -- the store ----------------------------------------------------------------------------
def _atomic_write(path: Path, data: bytes) -> None:
    atomic_write(path, data)


def _json_bytes(obj: Any) -> bytes:
    return (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode()


def _check_store(out: Path, protocol: Protocol) -> None:
    path = out / "protocol.json"
    want = protocol.store_config()
    if path.exists():
        try:
            have = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ProtocolError(f"cannot read {path}: {exc}") from None
        if have != want:
            diff = sorted(k for k in set(have) | set(want) if have.get(k) != want.get(k))
            details = ", ".join(f"{k}: store has {have.get(k)!r}, requested {want.get(k)!r}"
                                for k in diff)
            raise ProtocolError(f"{out} holds runs of a different protocol ({details}); "
                                "use another --out or the same settings")
    else:
        _atomic_write(path, _json_bytes(want))


def is_finished(out: Path, key: RunKey, protocol: Protocol) -> bool:
    """Whether the run ``key`` has a complete folder matching ``protocol``."""
    folder = key.folder(out)
    try:
        info = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        return False
    if info.get("config") != protocol.store_config():
        raise ProtocolError(f"{folder} was run with different settings; use another --out")
    return (folder / "metrics.npz").exists()


def _write_run(out: Path, key: RunKey, protocol: Protocol, values: dict[str, np.ndarray],
               elapsed: float) -> None:
    folder = key.folder(out)
    buf = io.BytesIO()
    np.savez(buf, **values)
    _atomic_write(folder / "metrics.npz", buf.getvalue())
    info = {"system": key.system, "method": key.method, "task": key.task,
            "config": protocol.store_config(),
            "seed": {"root": protocol.seed, "spawn_key": list(key.seed_sequence(0).spawn_key)},
            "group_seconds": elapsed,
            "final_reward": float(values["reward"][-1]),
            "initial_reward": float(values["reward"][0]),
            "fraction_in_set": float(np.mean(values["in_set"]))}
    _atomic_write(folder / "run.json", _json_bytes(info))


def _execute_group(protocol: Protocol, out: str, system: str, keys: list[RunKey],
                   show_progress: bool = False) -> str:
    """Run one group and write its run folders (the unit of work of every executor)."""
    t0 = time.perf_counter()
    bar = None
    if show_progress:
        from tqdm import tqdm
        bar = tqdm(total=protocol.iterations, desc=system, unit="it", leave=False)
    try:
        metrics = run_group(protocol, system, keys, None if bar is None else bar.update)
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - t0
    fail_after = os.environ.get("PROXREG_RL_FAIL_AFTER_RUNS")  # test hook: simulate a crash
    for key in sorted(metrics):
        _write_run(Path(out), key, protocol, metrics[key], elapsed)
        if fail_after is not None:
            counter = Path(out) / ".runs_written"
            n = int(counter.read_text()) + 1 if counter.exists() else 1
            counter.write_text(str(n))
            if n >= int(fail_after):
                os._exit(17)
    return system


def reproduce(protocol: Protocol, out: str | os.PathLike, *, jobs: int = 1,
              backend: str = "loky", progress: bool = True,
              log: Callable[[str], None] | None = None) -> Path:
    """Run (or resume) the protocol into ``out`` and write ``results.csv``.

    Parameters
    ----------
    protocol : Protocol
        What to run.
    out : path
        The run store (created if missing).
    jobs : int
        Number of groups run in parallel through joblib (1: in this process).
    backend : {"loky", "threading", "dask"}
        joblib backend; ``"dask"`` starts a local ``dask.distributed`` cluster with ``jobs``
        workers (or connects to ``DASK_SCHEDULER_ADDRESS`` if set).
    progress : bool
        Show tqdm progress bars.
    log : callable, optional
        Receives one-line status messages.

    Returns
    -------
    pathlib.Path
        The path of ``results.csv``.

    """
    out = Path(out)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ProtocolError(f"`jobs` must be a positive integer, got {jobs!r}")
    if backend not in ("loky", "threading", "dask"):
        raise ProtocolError(f"`backend` must be loky, threading or dask, got {backend!r}")
    out.mkdir(parents=True, exist_ok=True)
    with _store_lock(out):
        return _reproduce_locked(protocol, out, jobs, backend, progress, log)


@contextlib.contextmanager
def _store_lock(out: Path):
    """Hold an exclusive lock on ``out`` so that two runs never write one store at once."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - no POSIX locks (Windows): run unguarded
        yield
        return
    fh = open(out / ".lock", "a+")  # noqa: SIM115 - held for the whole run
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            raise ProtocolError(
                f"another `proxreg-rl reproduce` is writing to {out}; wait for it or use "
                "another --out") from exc
        yield
    finally:
        fh.close()


def _reproduce_locked(protocol, out: Path, jobs, backend, progress, log) -> Path:
    _check_store(out, protocol)
    all_keys = [RunKey(s, m, t) for s in protocol.systems for m in protocol.methods
                for t in range(protocol.tasks)]
    todo = [k for k in all_keys if not is_finished(out, k, protocol)]
    if log is not None:
        log(f"{len(all_keys) - len(todo)} of {len(all_keys)} runs already finished in {out}")
    groups = [(s, [k for k in todo if k.system == s]) for s in protocol.systems]
    # longest first (measured by benchmarks/protocol.py): greedy dispatch is then LPT scheduling
    groups = sorted((g for g in groups if g[1]),
                    key=lambda g: -_GROUP_COST.get(g[0], 1.0) * len(g[1]))
    if groups:
        if jobs == 1:
            from tqdm import tqdm
            bar = tqdm(total=len(groups), desc="systems", unit="system", disable=not progress)
            for system, keys in groups:
                _execute_group(protocol, str(out), system, keys, show_progress=progress)
                bar.update(1)
            bar.close()
        else:
            _parallel(protocol, out, groups, jobs, backend, progress)
    path = out / "results.csv"
    assemble(out, all_keys, path)
    return path


_GROUP_COST = {"arm": 2.4, "bicycle": 1.3, "double_pendulum": 1.2, "cartpole": 1.1,
               "spring_mass": 1.0, "double_spring_mass": 0.85}
"""Relative seconds per run-iteration of each system (benchmarks/protocol.py on 2 cores)."""


def _parallel(protocol, out, groups, jobs, backend, progress) -> None:
    import joblib
    from tqdm import tqdm

    tasks = (joblib.delayed(_execute_group)(protocol, str(out), s, k) for s, k in groups)
    bar = tqdm(total=len(groups), desc="systems", unit="system", disable=not progress)
    if backend == "dask":
        from dask.distributed import Client

        address = os.environ.get("DASK_SCHEDULER_ADDRESS")
        client = Client(address) if address else Client(
            n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None)
        try:
            with joblib.parallel_backend("dask"):
                for _ in joblib.Parallel(n_jobs=jobs, return_as="generator_unordered")(tasks):
                    bar.update(1)
        finally:
            client.close()
    else:
        for _ in joblib.Parallel(n_jobs=jobs, backend=backend,
                                 return_as="generator_unordered")(tasks):
            bar.update(1)
    bar.close()


def _fmt(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    return repr(float(value))


def assemble(out: Path, keys: Sequence[RunKey], path: Path) -> None:
    """Write ``results.csv`` from the run folders of ``keys``, in canonical order."""
    order = {m: i for i, m in enumerate(METHODS)}
    names = systems_mod.NAMES
    keys = sorted(keys, key=lambda k: (names.index(k.system), order[k.method], k.task))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    ints = {"in_set", "projected", "safeguarded", "rank_deficient", "n_clipped", "uncertified"}
    for key in keys:
        with np.load(key.folder(out) / "metrics.npz") as data:
            cols = {c: data[c] for c in _METRICS}
        n = len(cols["reward"])
        for it in range(n):
            row = [key.system, key.method, key.task, it]
            for c in _METRICS:
                v = cols[c][it]
                row.append(str(int(v)) if c in ints else repr(float(v)))
            w.writerow(row)
    _atomic_write(path, buf.getvalue().encode())


def read_results(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a ``results.csv`` into columns (strings for system/method, numbers otherwise)."""
    path = Path(path)
    try:
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader)
            rows = list(reader)
    except (OSError, StopIteration, UnicodeDecodeError) as exc:
        raise ProtocolError(f"cannot read results from {path}: {exc or 'empty file'}") from None
    missing = [c for c in ("system", "method", "task", "iteration", "reward") if c not in header]
    if missing:
        raise ProtocolError(f"{path} is not a results CSV (missing columns {missing})")
    if not rows:
        raise ProtocolError(f"{path} has no rows")
    cols = list(zip(*rows, strict=False))
    data: dict[str, np.ndarray] = {}
    for name, values in zip(header, cols, strict=False):
        if name in ("system", "method"):
            data[name] = np.array(values)
        else:
            try:
                data[name] = np.array(values, dtype=float)
            except ValueError:
                raise ProtocolError(f"{path}: column {name!r} is not numeric") from None
    return data


def summary(data: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """Per system and method: initial and final mean reward over tasks, fraction in the set."""
    out = []
    systems = [s for s in systems_mod.NAMES if s in set(data["system"])]
    systems += sorted(set(data["system"]) - set(systems))
    methods = [m for m in METHODS if m in set(data["method"])]
    for s in systems:
        for m in methods:
            sel = (data["system"] == s) & (data["method"] == m)
            if not sel.any():
                continue
            it = data["iteration"][sel]
            r = data["reward"][sel]
            row = {"system": s, "method": m, "tasks": len(set(data["task"][sel])),
                   "initial": float(r[it == it.min()].mean()),
                   "final": float(r[it == it.max()].mean())}
            if "in_set" in data:
                row["in_set"] = float(data["in_set"][sel].mean())
            if "projected" in data:
                row["projected"] = float(data["projected"][sel].mean())
            out.append(row)
    return out


def summary_table(data: dict[str, np.ndarray]) -> str:
    """Format :func:`summary` as a fixed-width text table."""
    rows = summary(data)
    head = f"{'system':<20}{'method':<10}{'tasks':>6}{'initial':>14}{'final':>14}" \
           f"{'in set':>9}{'left set':>10}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(f"{r['system']:<20}{r['method']:<10}{r['tasks']:>6}{r['initial']:>14.4g}"
                     f"{r['final']:>14.4g}{r.get('in_set', float('nan')):>9.3f}"
                     f"{r.get('projected', float('nan')):>10.3f}")
    lines.append("initial/final: mean reward over tasks at the first/last iteration; in set: "
                 "fraction of iterations with theta in K; left set: fraction of updates whose "
                 "unprojected step left the set")
    return "\n".join(lines)
