"""The computation of runs: pure functions of a :class:`~.config.Protocol` and run identities.

:func:`run_one` is the unit of work: ``run_one(protocol, system, method, task)`` returns the
run's :class:`RunResult` (one row per iteration, the columns :data:`COLUMNS`).  It reads no
file and writes none; its randomness comes only from the protocol's root seed and the run's
identity (:meth:`~.config.RunKey.seed_sequence` for the noise, ``SeedSequence(seed,
spawn_key=(0, system, task))`` for the task), so it gives the same numbers in any process, in
any order, on any machine.

:func:`run_batch` runs several runs of **one system** together: every iteration their
parameters go through one batched rollout (:func:`proxreg_rl.rollout.batched_rollout`), which
costs far less than one rollout per run (about 2x on the linear systems and 4x on the arm for
the 30 runs of a system).  Each run still draws from its own generator and every statistic is
reduced run by run, so a run's numbers are **bitwise identical** whichever runs share its batch
(``run_batch(p, [k])[0] == run_one(p, *k)``; tested).  An executor may therefore submit one run
or any group of runs of a system as one unit of work.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from proxreg_rl import systems as systems_mod
from proxreg_rl.constraints import PaperConstraint, choose_k
from proxreg_rl.experiment.config import Protocol, ProtocolError, RunKey, SystemSettings
from proxreg_rl.learners import METHODS, Sample, make_learner, row_quadratic_form
from proxreg_rl.policies import LinearGaussianPolicy, sample_sigma
from proxreg_rl.rollout import batched_rollout, draw_noise

__all__ = [
    "COLUMNS",
    "METRICS",
    "RunResult",
    "TaskSetup",
    "run_batch",
    "run_group",
    "run_one",
    "task_setup",
]

#: Columns of ``results.csv``, in order.
COLUMNS = (
    "system", "method", "task", "iteration", "reward", "learner_reward", "in_set",
    "projection_distance", "projection_time", "projected", "safeguarded", "residual",
    "rank_deficient", "n_clipped", "uncertified",
)
#: The per-iteration metric columns (everything after the run identity and the iteration).
METRICS = COLUMNS[4:]
#: Metric columns written as integers.
INT_METRICS = frozenset({"in_set", "projected", "safeguarded", "rank_deficient", "n_clipped",
                         "uncertified"})


@dataclasses.dataclass(frozen=True)
class RunResult:
    """What one run returns: its identity, one array per metric column, its wall time.

    Attributes
    ----------
    key : RunKey
        ``(system, method, task)``.
    metrics : dict of str to numpy.ndarray
        ``{column: (iterations,) array}`` for every column of :data:`METRICS`.
    seconds : float
        Wall seconds of the unit of work that computed it (shared by the runs of a batch).

    """

    key: RunKey
    metrics: dict[str, np.ndarray]
    seconds: float = 0.0

    def rows(self) -> Iterable[list[Any]]:
        """Yield the run's CSV rows (the columns :data:`COLUMNS`), one per iteration."""
        k = self.key
        n = len(self.metrics["reward"])
        cols = [(c in INT_METRICS, self.metrics[c]) for c in METRICS]
        for it in range(n):
            yield [k.system, k.method, k.task, it] + [
                int(v[it]) if is_int else float(v[it]) for is_int, v in cols]


# -- tasks ------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class TaskSetup:
    """Everything shared by the methods on some tasks of one system (rows = tasks).

    ``theta_ref`` is the gain that set ``k`` (``k_rule = "lqr"``: the LQR gain of
    ``R = k_r I``, inside ``K``; ``"initial_gains"``: ``theta0``).
    """

    system: Any
    theta0: np.ndarray
    sigma: np.ndarray
    k: np.ndarray
    theta_ref: np.ndarray


def task_setup(name: str, tasks: Iterable[int], seed: int,
               settings: SystemSettings | None = None) -> TaskSetup:
    """Draw the tasks ``tasks`` of system ``name``: parameters, start mean, theta0, sigma, k.

    Each task has its own stream ``SeedSequence(seed, spawn_key=(0, system, task))``, so task
    ``t`` does not depend on how many tasks are drawn.  ``settings`` (default: the
    ``legacy-2026`` preset's) choose the start gains, start states and ``k``.
    """
    from proxreg_rl.experiment.references import lqr_gain

    if settings is None:
        settings = Protocol().settings(name)
    tasks = list(tasks)
    parts, theta0, sigma = [], [], []
    for t in tasks:
        rng = np.random.default_rng(np.random.SeedSequence(
            seed, spawn_key=(0, systems_mod.NAMES.index(name), t)))
        sysk = systems_mod.make(name, 1, rng=rng)  # draws the start mean U[0, start_high]
        policy = LinearGaussianPolicy.for_system(sysk)
        theta0.append(policy.initial_theta(1, rng=rng)[0])
        sigma.append(sample_sigma(1, sysk.action_dim, rng=rng)[0])
        parts.append(sysk)
    cls = type(parts[0])
    fields = [f.name for f in dataclasses.fields(parts[0].params)]
    params = type(parts[0].params)(
        **{f: np.concatenate([getattr(p.params, f) for p in parts]) for f in fields})
    start_mean = np.concatenate([p.start_mean for p in parts])
    if settings.start_scale != 1.0:
        start_mean = settings.start_scale * start_mean
    system = cls(params, start_mean)
    theta0 = np.array(theta0)
    sigma = np.array(sigma)
    if settings.sigma_scale != 1.0:
        sigma = settings.sigma_scale * sigma
    if settings.gains == "lqr":
        theta0 = lqr_gain(system, settings.gains_r)
    if settings.k_rule == "lqr":
        ref = lqr_gain(system, settings.k_r)
        k = settings.k_scale * np.maximum(np.sum(ref[:, :-1] ** 2, axis=1), ref[:, -1] ** 2)
    else:
        ref = theta0
        k = choose_k(theta0, settings.k_scale)
    return TaskSetup(system, theta0, sigma, k, ref)


def task_rates(protocol: Protocol, system: str, setup: TaskSetup, tasks: Sequence[int]
               ) -> np.ndarray:
    """Per-task learning rates of ``rate = "kl_first"`` (:data:`~.config.RATE_RULES`).

    One pilot eNAC estimate at each task's ``theta0`` (its own stream ``SeedSequence(seed,
    spawn_key=(2, system, task))``, shared by the methods): ``sqrt(2 eps / w0^T F0 w0)`` with
    ``eps = step_size``.
    """
    from proxreg_rl.enac import enac

    s = protocol.settings(system)
    rngs = [np.random.default_rng(np.random.SeedSequence(
        protocol.seed, spawn_key=(2, systems_mod.NAMES.index(system), t))) for t in tasks]
    start, action = draw_noise(rngs, setup.system, s.trajectories, s.horizon)
    sample, _ = batched_rollout(setup.system, setup.theta0, setup.sigma, start, action, s.gamma,
                                episode=s.episode, state_limit=s.state_limit or None)
    est = enac(sample.psi, sample.returns)
    w = est.natural_gradient
    quad = row_quadratic_form(w, est.fisher)
    ok = np.isfinite(quad) & (quad > 0)
    return np.where(ok, np.sqrt(2.0 * s.step_size / np.where(ok, quad, 1.0)), s.step_size)


# -- runs -------------------------------------------------------------------------------------
def run_one(protocol: Protocol, system: str, method: str, task: int) -> RunResult:
    """Run one run of ``protocol`` and return its result (the unit of work).

    Parameters
    ----------
    protocol : Protocol
        The configuration (its ``systems``, ``methods`` and ``tasks`` selection is not
        consulted: any system, method and task may be run).
    system, method : str
        Names from :data:`proxreg_rl.systems.NAMES` and :data:`proxreg_rl.learners.METHODS`.
    task : int
        Task index (``>= 0``).

    Returns
    -------
    RunResult

    """
    return run_batch(protocol, [RunKey(system, method, task)])[0]


def run_batch(protocol: Protocol, keys: Sequence[RunKey],
              progress: Callable[[int], None] | None = None) -> list[RunResult]:
    """Run the runs ``keys`` (all of one system) in one batch; results in canonical order.

    Each result is bitwise the one :func:`run_one` gives for its key (module docstring).
    ``progress(1)`` is called after every iteration.
    """
    keys = sorted(set(keys), key=RunKey.sort_key)
    if not keys:
        return []
    names = {k.system for k in keys}
    if len(names) != 1:
        raise ProtocolError(f"run_batch takes runs of one system, got {sorted(names)}")
    for k in keys:
        if k.method not in METHODS or isinstance(k.task, bool) or not isinstance(
                k.task, (int, np.integer)) or k.task < 0:
            raise ProtocolError(f"invalid run {k}")
    t0 = time.perf_counter()
    metrics = _run_group(protocol, keys[0].system, keys, progress)
    seconds = time.perf_counter() - t0
    return [RunResult(k, metrics[k], seconds) for k in keys]


def run_group(protocol: Protocol, system: str, keys: Sequence[RunKey],
              progress: Callable[[int], None] | None = None
              ) -> dict[RunKey, dict[str, np.ndarray]]:
    """Return ``{key: metrics}`` of :func:`run_batch` (the interface of earlier versions)."""
    if any(k.system != system for k in keys):
        raise ProtocolError(f"every run of the group must be of system {system!r}")
    return {r.key: r.metrics for r in run_batch(protocol, keys, progress)}


def _run_group(protocol: Protocol, system: str, keys: Sequence[RunKey],
               progress: Callable[[int], None] | None
               ) -> dict[RunKey, dict[str, np.ndarray]]:
    settings = protocol.settings(system)
    keys = sorted(keys, key=lambda k: (list(METHODS).index(k.method), k.task))
    tasks = sorted({k.task for k in keys})
    setup = task_setup(system, tasks, protocol.seed, settings)
    if settings.episode == "terminate" and not settings.state_limit > 0:
        raise ProtocolError(f"{system}: episode 'terminate' needs state_limit > 0")
    limit = settings.state_limit or None
    rates = task_rates(protocol, system, setup, tasks) if settings.rate == "kl_first" else None
    row_of_task = {t: i for i, t in enumerate(tasks)}
    n_it, n_traj, horizon = protocol.iterations, settings.trajectories, settings.horizon
    methods = [m for m in METHODS if any(k.method == m for k in keys)]
    plan = []  # (method, learner, keys, task rows)
    for method in methods:
        mkeys = [k for k in keys if k.method == method]
        rows = np.array([row_of_task[k.task] for k in mkeys])
        constraints = [PaperConstraint(setup.theta0.shape[1], float(setup.k[r])) for r in rows]
        options = settings.learner_options(method, protocol.projection, protocol.reuse_gradient)
        if rates is not None:
            options["step_size"] = rates[rows]
        plan.append((method, make_learner(method, constraints, **options), mkeys, rows))
    all_rows = np.concatenate([p[3] for p in plan])
    rngs = {k: np.random.default_rng(k.seed_sequence(protocol.seed)) for k in keys}
    states = [p[1].init_state(setup.theta0[p[3]]) for p in plan]
    sys_stage = {0: setup.system.select(all_rows)}
    sigma_all = setup.sigma[all_rows]
    metrics = {k: {c: np.empty(n_it) for c in METRICS} for k in keys}
    max_stages = max(p[1].n_stages for p in plan)
    for stage in range(1, max_stages):
        idx = [i for i, p in enumerate(plan) if p[1].n_stages > stage]
        rows = np.concatenate([plan[i][3] for i in idx])
        sys_stage[stage] = setup.system.select(rows)

    for it in range(n_it):
        in_set = [p[1].contains(s.theta) for p, s in zip(plan, states, strict=True)]
        clipped: list[Any] = [None] * len(plan)
        for stage in range(max_stages):
            idx = [i for i, p in enumerate(plan) if p[1].n_stages > stage]
            theta = np.concatenate([plan[i][1].query(states[i], stage) for i in idx])
            run_keys = [k for i in idx for k in plan[i][2]]
            rows = np.concatenate([plan[i][3] for i in idx])
            start, action = draw_noise([rngs[k] for k in run_keys], setup.system, n_traj,
                                       horizon)
            sig = sigma_all if stage == 0 else setup.sigma[rows]
            sample, n_clip = batched_rollout(sys_stage[stage], theta, sig, start, action,
                                             settings.gamma, episode=settings.episode,
                                             state_limit=limit)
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
                for c in METRICS:
                    metrics[k][c][it] = values[c][j]
        if progress is not None:
            progress(1)
    return metrics
