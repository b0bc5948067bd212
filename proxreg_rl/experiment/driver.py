"""The driver: plan the runs of a protocol, hand them to an executor, write what comes back.

:func:`reproduce` is what ``proxreg-rl reproduce`` calls.  Only this client process writes the
run store (:class:`~proxreg_rl.experiment.store.RunStore`); the executor's workers compute
:func:`~proxreg_rl.experiment.runs.run_batch` and return the results.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Callable, Sequence
from pathlib import Path

from proxreg_rl.experiment.config import Protocol, RunKey
from proxreg_rl.experiment.executors import Executor, make_executor, plan_units
from proxreg_rl.experiment.runs import RunResult, run_batch
from proxreg_rl.experiment.store import RunStore, WriteHook

__all__ = ["reproduce", "requested_runs", "run_unit"]


def requested_runs(protocol: Protocol) -> list[RunKey]:
    """Return the runs a protocol asks for: systems x methods x tasks, in canonical order."""
    return [RunKey(s, m, t) for s in protocol.systems for m in protocol.methods
            for t in range(protocol.tasks)]


def run_unit(protocol: Protocol, keys: Sequence[RunKey],
             progress: Callable[[int], None] | None = None) -> list[RunResult]:
    """Run one unit of work (what executors map): :func:`~.runs.run_batch`."""
    return run_batch(protocol, keys, progress)


@dataclasses.dataclass(frozen=True)
class ReferenceUnit:
    """A unit of work computing the reference rewards of some tasks of one system."""

    system: str
    tasks: tuple[int, ...]


def _work(protocol: Protocol, unit, progress: Callable[[int], None] | None = None):
    if isinstance(unit, ReferenceUnit):
        from proxreg_rl.experiment.references import task_references

        return task_references(protocol, unit.system, unit.tasks)
    return run_unit(protocol, unit, progress)


def reproduce(protocol: Protocol, out: str | os.PathLike, *,
              executor: str | Executor = "auto", jobs: int = 1,
              runs_per_unit: int | None = None, progress: bool = True,
              log: Callable[[str], None] | None = None,
              on_write: WriteHook | None = None) -> Path:
    """Run (or resume) ``protocol`` into the run store ``out`` and write ``results.csv``.

    Parameters
    ----------
    protocol : Protocol
        What to run.
    out : path
        The run store (created with its parents if missing, with a log message).  Finished
        runs in it are kept; a store of another configuration is refused.
    executor : str or Executor
        ``"auto"`` (serial for ``jobs=1``, else ``loky``), a name in
        :data:`~proxreg_rl.experiment.executors.EXECUTORS`, or an executor object.
    jobs : int
        Units run at once (for a named executor).
    runs_per_unit : int, optional
        Runs of one system batched into one unit of work (default: all of them, or the
        executor's ``default_runs_per_unit``: one run for Dask); results do not depend on it.
    progress : bool
        Show a progress bar (run-iterations).
    log : callable, optional
        Receives one-line status messages.
    on_write : callable, optional
        Passed to :class:`~proxreg_rl.experiment.store.RunStore` (crash tests).

    Returns
    -------
    pathlib.Path
        The path of ``results.csv``, which holds every finished run of the store.

    """
    out = Path(out)
    ex = executor if isinstance(executor, Executor) else make_executor(executor, jobs)
    say = log or (lambda msg: None)
    wanted = requested_runs(protocol)
    with RunStore(out, protocol, on_write=on_write) as store:
        if store.created:
            say(f"created the run store {out}")
        done = store.finished()
        todo = [k for k in wanted if k not in done]
        say(f"{len(wanted) - len(todo)} of {len(wanted)} runs already finished in {out}")
        if runs_per_unit is None:  # the executor's preferred unit (Dask: one run)
            runs_per_unit = getattr(ex, "default_runs_per_unit", None)
        units: list = plan_units(todo, runs_per_unit)
        have_refs = store.references_done()
        for system in protocol.systems:
            missing = tuple(t for t in range(protocol.tasks) if (system, t) not in have_refs)
            if missing:
                units.append(ReferenceUnit(system, missing))
        if units:
            _execute(protocol, store, ex, units, progress)
        path, n_runs = store.assemble()
        store.assemble_references()
    extra = n_runs - len(wanted)
    if extra > 0:
        say(f"results.csv holds all {n_runs} runs of the store: the {len(wanted)} requested "
            f"and {extra} from earlier selections (systems, methods or tasks) of the same "
            "protocol")
    return path


def _execute(protocol: Protocol, store: RunStore, ex: Executor, units: list[list[RunKey]],
             progress: bool) -> None:
    from tqdm import tqdm

    total = sum(len(u) for u in units if not isinstance(u, ReferenceUnit)) * protocol.iterations
    written: set = set()  # a run (or a task's references) computed twice is written once
    bar = tqdm(total=total, desc="runs x iterations", unit="it", disable=not progress,
               unit_scale=True)

    def take(results) -> None:
        for r in results:
            ident = r.key if isinstance(r, RunResult) else ("references", r["system"], r["task"])
            if ident in written:
                continue
            written.add(ident)
            if isinstance(r, RunResult):
                store.write(r)
            else:
                store.write_reference(r)

    try:
        with ex:
            if ex.in_process:
                def fn(unit):
                    n = 0 if isinstance(unit, ReferenceUnit) else len(unit)
                    return _work(protocol, unit, lambda _: bar.update(n))
                for results in ex.map_unordered(fn, units):
                    take(results)
            else:
                for results in ex.map_unordered(functools.partial(_work, protocol), units):
                    take(results)
                    bar.update(sum(protocol.iterations for r in results
                                   if isinstance(r, RunResult)))
    finally:
        bar.close()
