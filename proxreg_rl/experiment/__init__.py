"""The seed's Figure 3 protocol: configuration, runs, run store, executors, driver.

The parts, each usable alone:

* :mod:`~proxreg_rl.experiment.config`: :class:`Protocol` (every choice of a run, frozen),
  named :data:`PRESETS`, TOML files and ``KEY=VALUE`` overrides (:func:`resolve`);
* :mod:`~proxreg_rl.experiment.runs`: the pure unit of work :func:`run_one` (and
  :func:`run_batch`, several runs of one system in one batched rollout, bitwise the same);
* :mod:`~proxreg_rl.experiment.store`: :class:`RunStore`, the folder only the client writes;
* :mod:`~proxreg_rl.experiment.executors`: serial and joblib executors that map a function over
  units of work and yield results as they finish (:func:`make_executor`, :func:`plan_units`);
* :mod:`~proxreg_rl.experiment.driver`: :func:`reproduce`, which ties them together;
* :mod:`~proxreg_rl.experiment.results`: reading ``results.csv`` and summarising it.

Randomness: task ``t`` of a system comes from ``SeedSequence(seed, spawn_key=(0, system,
task))`` and is shared by the methods; run (system, method, task) draws all its noise from
``SeedSequence(seed, spawn_key=(1, system, method, task))``.  A run's numbers depend only on
the configuration and its identity, not on the executor, the batching, or resuming.
"""

from proxreg_rl.experiment.config import (
    DEFAULT_PRESET,
    PRESETS,
    RUN_FIELDS,
    SYSTEM_FIELDS,
    Preset,
    Protocol,
    ProtocolError,
    RunKey,
    SystemSettings,
    parse_assignment,
    resolve,
)
from proxreg_rl.experiment.driver import reproduce, requested_runs, run_unit
from proxreg_rl.experiment.executors import (
    EXECUTORS,
    Executor,
    JoblibExecutor,
    SerialExecutor,
    make_executor,
    plan_units,
)
from proxreg_rl.experiment.results import read_results, summary, summary_table
from proxreg_rl.experiment.runs import (
    COLUMNS,
    METRICS,
    RunResult,
    TaskSetup,
    run_batch,
    run_group,
    run_one,
    task_setup,
)
from proxreg_rl.experiment.store import RunStore
from proxreg_rl.rollout import batched_rollout, draw_noise, rollout_path

__all__ = [
    "COLUMNS", "DEFAULT_PRESET", "EXECUTORS", "METRICS", "PRESETS", "RUN_FIELDS",
    "SYSTEM_FIELDS", "Executor", "JoblibExecutor", "Preset", "Protocol", "ProtocolError",
    "RunKey", "RunResult", "RunStore", "SerialExecutor", "SystemSettings", "TaskSetup",
    "batched_rollout", "draw_noise", "make_executor", "parse_assignment", "plan_units",
    "read_results", "reproduce", "requested_runs", "resolve", "rollout_path", "run_batch",
    "run_group", "run_one", "run_unit", "summary", "summary_table", "task_setup",
]
