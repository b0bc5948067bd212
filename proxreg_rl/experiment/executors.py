"""Executors: map a pure function over units of work and yield the results as they finish.

An executor knows nothing about the protocol or the store.  The driver
(:func:`proxreg_rl.experiment.driver.reproduce`) gives it a picklable function and a list of
units (here: lists of :class:`~proxreg_rl.experiment.config.RunKey` of one system, see
:func:`plan_units`), receives each unit's results in the client process, and writes them to the
run store itself.  So an executor may run units anywhere (threads, processes, other machines).

Interface (:class:`Executor`)::

    with make_executor("loky", jobs=2) as ex:
        for result in ex.map_unordered(fn, units):
            ...                                      # in completion order

``jobs`` is the number of units run at once; ``in_process`` says whether ``fn`` runs in the
calling process (then the driver may pass it a progress callback).  New executors (a Dask
cluster, say) are added to :data:`EXECUTORS`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

from proxreg_rl import systems as systems_mod
from proxreg_rl.experiment.config import ProtocolError, RunKey

__all__ = ["EXECUTORS", "Executor", "JoblibExecutor", "SerialExecutor", "make_executor",
           "plan_units"]

U = TypeVar("U")
R = TypeVar("R")


class Executor:
    """Base class: ``map_unordered(fn, units)`` yields ``fn(unit)`` for every unit.

    Attributes
    ----------
    name : str
        Registry name.
    jobs : int
        Units run at once.
    in_process : bool
        ``fn`` runs in the calling process.

    """

    name = "base"
    in_process = False

    def __init__(self, jobs: int = 1) -> None:
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ProtocolError(f"`jobs` must be a positive integer, got {jobs!r}")
        self.jobs = jobs

    def map_unordered(self, fn: Callable[[U], R], units: Sequence[U]) -> Iterator[R]:
        """Yield ``fn(unit)`` for every unit, in completion order."""
        raise NotImplementedError

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: Any) -> None:
        return None

    def __repr__(self) -> str:
        return f"{type(self).__name__}(jobs={self.jobs})"


class SerialExecutor(Executor):
    """Run every unit in the calling process, in order."""

    name = "serial"
    in_process = True

    def __init__(self, jobs: int = 1) -> None:
        super().__init__(1)

    def map_unordered(self, fn: Callable[[U], R], units: Sequence[U]) -> Iterator[R]:
        """Yield ``fn(unit)`` for each unit, in order."""
        for unit in units:
            yield fn(unit)


class JoblibExecutor(Executor):
    """Run units through :class:`joblib.Parallel` (``loky`` processes or ``threading``).

    ``backend="dask"`` goes through joblib's Dask backend on a local ``dask.distributed``
    cluster of ``jobs`` single-threaded worker processes (or the scheduler at
    ``DASK_SCHEDULER_ADDRESS``).
    """

    in_process = False

    def __init__(self, jobs: int = 2, backend: str = "loky") -> None:
        super().__init__(jobs)
        if backend not in ("loky", "threading", "dask"):
            raise ProtocolError(f"joblib backend must be loky, threading or dask, got {backend!r}")
        self.backend = backend
        self.name = backend
        self._client: Any = None

    def __enter__(self) -> JoblibExecutor:
        if self.backend == "dask":
            from dask.distributed import Client

            address = os.environ.get("DASK_SCHEDULER_ADDRESS")
            self._client = Client(address) if address else Client(
                n_workers=self.jobs, threads_per_worker=1, processes=True,
                dashboard_address=None)
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def map_unordered(self, fn: Callable[[U], R], units: Sequence[U]) -> Iterator[R]:
        """Yield ``fn(unit)`` for each unit as the workers finish them."""
        import joblib

        tasks = (joblib.delayed(fn)(u) for u in units)
        if self.backend == "dask":
            with joblib.parallel_backend("dask"):
                yield from joblib.Parallel(n_jobs=self.jobs,
                                           return_as="generator_unordered")(tasks)
        else:
            yield from joblib.Parallel(n_jobs=self.jobs, backend=self.backend,
                                       return_as="generator_unordered")(tasks)

    def __repr__(self) -> str:
        return f"JoblibExecutor(jobs={self.jobs}, backend={self.backend!r})"


#: Executor factories by name: ``factory(jobs) -> Executor``.
EXECUTORS: dict[str, Callable[[int], Executor]] = {
    "serial": SerialExecutor,
    "loky": lambda jobs: JoblibExecutor(jobs, "loky"),
    "threading": lambda jobs: JoblibExecutor(jobs, "threading"),
    "dask": lambda jobs: JoblibExecutor(jobs, "dask"),
}


def make_executor(name: str = "auto", jobs: int = 1) -> Executor:
    """Return the executor ``name`` (``"auto"``: serial for one job, else loky)."""
    if name == "auto":
        name = "serial" if jobs == 1 else "loky"
    factory = EXECUTORS.get(name)
    if factory is None:
        raise ProtocolError(f"unknown executor {name!r}; valid: auto, {', '.join(EXECUTORS)}")
    return factory(jobs)


#: Relative seconds per run-iteration of each system (benchmarks/protocol.py on 2 cores);
#: only the order of the units depends on it.
COST = {"arm": 2.4, "bicycle": 1.3, "double_pendulum": 1.2, "cartpole": 1.1,
        "spring_mass": 1.0, "double_spring_mass": 0.85}


def plan_units(keys: Iterable[RunKey], runs_per_unit: int | None = None) -> list[list[RunKey]]:
    """Split runs into units of work: runs of one system, at most ``runs_per_unit`` each.

    ``None`` keeps all runs of a system together (fastest per run: one batched rollout).
    Units are ordered by estimated cost, longest first (greedy dispatch is then LPT
    scheduling).  Results do not depend on the split (:mod:`proxreg_rl.experiment.runs`).
    """
    if runs_per_unit is not None and (isinstance(runs_per_unit, bool) or not isinstance(
            runs_per_unit, int) or runs_per_unit < 1):
        raise ProtocolError(f"`runs_per_unit` must be a positive integer, got {runs_per_unit!r}")
    by_system: dict[str, list[RunKey]] = {}
    for k in sorted(set(keys), key=RunKey.sort_key):
        by_system.setdefault(k.system, []).append(k)
    units = []
    for system in systems_mod.NAMES:
        runs = by_system.get(system, [])
        if not runs:
            continue
        size = len(runs) if runs_per_unit is None else runs_per_unit
        n = math.ceil(len(runs) / size)
        units += [runs[i * size:(i + 1) * size] for i in range(n)]
    return sorted(units, key=lambda u: -COST.get(u[0].system, 1.0) * len(u))


# -- the native Dask executor (proxreg_rl.experiment.dask_executor) --------------------------
def _dask_executor(jobs: int) -> Executor:
    from proxreg_rl.experiment.dask_executor import DaskExecutor

    return DaskExecutor(jobs)


#: ``dask``: :class:`~proxreg_rl.experiment.dask_executor.DaskExecutor`, one future per run on
#: a local cluster (or ``DASK_SCHEDULER_ADDRESS``); joblib's Dask backend stays available as
#: ``JoblibExecutor(jobs, "dask")``.
EXECUTORS["dask"] = _dask_executor
