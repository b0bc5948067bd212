"""A native ``dask.distributed`` executor: one future per unit of work, results to the client.

:class:`DaskExecutor` submits every unit with :meth:`distributed.Client.submit` and yields the
results with :func:`distributed.as_completed`, in completion order.  The workers only compute:
they return each unit's :class:`~proxreg_rl.experiment.runs.RunResult` objects to the client,
which alone writes the run store, so the workers need no shared file system (only the same
``proxreg`` installed).

A worker that dies is handled twice over.  The scheduler itself recomputes the tasks a lost
worker was running or holding in memory; when it gives up on a task (after
``distributed.scheduler.allowed-failures`` worker deaths while running it, it raises
:class:`distributed.KilledWorker`), this executor submits the unit again under a new key, up to
``resubmit`` times.  Each unit's result is yielded **exactly once** (a result that arrives for a
unit already yielded is dropped), and the drivers write each run once, keyed by its identity.

``scheduler``:

* ``None``: the scheduler at ``DASK_SCHEDULER_ADDRESS`` if that is set, else a local cluster;
* ``"local"``: a :class:`distributed.LocalCluster` of ``jobs`` single-threaded worker
  processes on loopback, started on entering and closed on leaving;
* an address (``"tcp://host:8786"``): an existing cluster (``dask scheduler`` and ``dask
  worker`` processes), left running on leaving.

An existing :class:`distributed.Client` may be passed as ``client`` (it is not closed).
"""

from __future__ import annotations

import logging
import os
import uuid
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

from proxreg_rl.experiment.config import ProtocolError
from proxreg_rl.experiment.executors import Executor

__all__ = ["DaskExecutor"]

U = TypeVar("U")
R = TypeVar("R")


def _check_scheduler(scheduler: Any) -> str | None:
    if scheduler is None or scheduler == "local":
        return scheduler
    if not isinstance(scheduler, str) or "://" not in scheduler or scheduler.endswith("://"):
        raise ProtocolError(f"--scheduler must be 'local' or an address such as "
                            f"tcp://host:8786, got {scheduler!r}")
    return scheduler


class DaskExecutor(Executor):
    """Run units on a ``dask.distributed`` cluster, one future per unit.

    Parameters
    ----------
    jobs : int
        Worker processes of a local cluster (ignored for an existing cluster).
    scheduler : str, optional
        ``"local"``, a scheduler address, or ``None`` (module docstring).
    client : distributed.Client, optional
        Use this client (and its cluster) instead.
    resubmit : int
        Times a unit whose worker died is submitted again after the scheduler gave up on it.

    Attributes
    ----------
    resubmitted : int
        Units submitted again so far (because a worker was lost).
    address : str or None
        The scheduler's address while entered.

    """

    name = "dask"
    in_process = False
    #: One run per unit of work by default: a sweep can use as many workers as it has runs.
    default_runs_per_unit = 1

    def __init__(self, jobs: int = 2, scheduler: str | None = None, *, client: Any = None,
                 resubmit: int = 3) -> None:
        super().__init__(jobs)
        self.scheduler = _check_scheduler(scheduler)
        if isinstance(resubmit, bool) or not isinstance(resubmit, int) or resubmit < 0:
            raise ProtocolError(f"`resubmit` must be a non-negative integer, got {resubmit!r}")
        self.resubmit = resubmit
        self.resubmitted = 0
        self.address: str | None = None
        self._given = client
        self._client: Any = None
        self._cluster: Any = None

    @property
    def client(self) -> Any:
        """The :class:`distributed.Client` in use (``None`` outside ``with``)."""
        return self._client

    def __enter__(self) -> DaskExecutor:
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover - dask is in the test extra
            raise ProtocolError("--executor dask needs dask.distributed: pip install "
                                "'proxreg[dask]'") from exc
        if self._given is not None:
            self._client = self._given
        else:
            address = self.scheduler
            if address is None:
                address = os.environ.get("DASK_SCHEDULER_ADDRESS") or "local"
            if address == "local":
                self._cluster = LocalCluster(n_workers=self.jobs, threads_per_worker=1,
                                             processes=True, dashboard_address=None,
                                             silence_logs=logging.ERROR)
                self._client = Client(self._cluster)
            else:
                try:
                    self._client = Client(address, timeout="20s")
                except (OSError, TimeoutError) as exc:
                    raise ProtocolError(f"cannot reach the Dask scheduler at {address}: "
                                        f"{exc}") from None
        self.address = self._client.scheduler.address
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._given is None and self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        self._client = self._cluster = None
        self.address = None

    def map_unordered(self, fn: Callable[[U], R], units: Sequence[U]) -> Iterator[R]:
        """Yield ``fn(unit)`` for every unit as the workers finish, each exactly once."""
        from distributed import KilledWorker, as_completed

        if self._client is None:
            raise ProtocolError("DaskExecutor.map_unordered needs `with executor:` first")
        client = self._client
        units = list(units)
        token = uuid.uuid4().hex[:10]
        unit_of: dict[str, int] = {}
        attempts = [0] * len(units)

        def submit(i: int) -> Any:
            key = f"proxreg-rl-{token}-{i}-{attempts[i]}"
            unit_of[key] = i
            return client.submit(fn, units[i], key=key, pure=False, retries=0)

        pending = {submit(i) for i in range(len(units))}
        done: set[int] = set()
        stream = as_completed(pending)
        try:
            for fut in stream:
                pending.discard(fut)
                i = unit_of[fut.key]
                if fut.status == "finished":
                    result = fut.result()
                    fut.release()
                    if i not in done:
                        done.add(i)
                        yield result
                    continue
                error = fut.exception() if fut.status == "error" else None
                lost = fut.status in ("cancelled", "lost") or isinstance(error, KilledWorker)
                if i in done:
                    continue
                if lost and attempts[i] < self.resubmit:
                    attempts[i] += 1
                    self.resubmitted += 1
                    new = submit(i)
                    pending.add(new)
                    stream.add(new)
                    continue
                if error is not None:
                    raise error
                raise ProtocolError(f"unit {i} of the Dask run was {fut.status} "
                                    f"{attempts[i] + 1} times; giving up")
        finally:
            if pending:
                client.cancel(list(pending))
