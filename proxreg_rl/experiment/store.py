"""The run store: one folder per protocol, written only by the client process.

Layout of ``<out>``::

    protocol.json          the resolved configuration (Protocol.resolved()); checked on start
    config.toml            the same as a --config file (Protocol.to_toml())
    runs/<system>/<method>/task<NN>/metrics.npz   one array per metric column
    runs/<system>/<method>/task<NN>/run.json      identity, configuration, seed; written last,
                                                  so it marks a finished run
    references/<system>/task<NN>.json             reference rewards of a task
                                                  (proxreg_rl.experiment.references)
    results.csv            every finished run of the store, in canonical order
    references.csv         every task's reference rewards
    .lock                  held (flock) while a client writes the store

Every file is written to a temporary file and ``os.replace``-d, so a crash leaves either the
old file or the new one.  Workers never touch the store: they return
:class:`~proxreg_rl.experiment.runs.RunResult` objects and the client calls
:meth:`RunStore.write`, so no shared file system is needed.

A store holds runs of one configuration (a different one is refused, naming the settings
that differ) but of any selection of systems, methods and tasks: ``results.csv`` always holds
**every** finished run of the store, so running a subset never shrinks it.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from proxreg._files import atomic_write
from proxreg_rl import systems as systems_mod
from proxreg_rl.experiment.config import Protocol, ProtocolError, RunKey
from proxreg_rl.experiment.runs import COLUMNS, INT_METRICS, METRICS, RunResult
from proxreg_rl.learners import METHODS

__all__ = ["RunStore", "WriteHook"]

#: ``hook(key, n_written)``: called after each run is completely written (tests use it to
#: simulate a crash at a chosen point; see :class:`RunStore`).
WriteHook = Callable[[RunKey, int], None]


def _json_bytes(obj: Any) -> bytes:
    return (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode()


class RunStore:
    """A run store folder for one :class:`~proxreg_rl.experiment.config.Protocol`.

    Parameters
    ----------
    out : path
        The folder (created, parents included, if missing; :attr:`created` says so).
    protocol : Protocol
        The configuration every run of the store must share.
    on_write : callable, optional
        ``on_write(key, n_written)`` after each run written by this object; an exception it
        raises propagates (after the run's files are complete), which is how the tests
        simulate a crash between two runs.

    Use it as a context manager: entering takes the store's lock (a second writer is
    refused) and checks or records the configuration.
    """

    def __init__(self, out: str | os.PathLike, protocol: Protocol, *,
                 on_write: WriteHook | None = None) -> None:
        self.out = Path(out)
        self.protocol = protocol
        self.on_write = on_write
        self.created = False
        self.n_written = 0
        self._lock: Any = None

    # -- opening ------------------------------------------------------------------------
    def __enter__(self) -> RunStore:
        if self.out.exists() and not self.out.is_dir():
            raise ProtocolError(f"--out {self.out} exists and is not a folder")
        if not self.out.exists():
            self.out.mkdir(parents=True)
            self.created = True
        self._lock = _lock(self.out)
        self._lock.__enter__()
        try:
            self._check_config()
        except BaseException:
            self._lock.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._lock is not None:
            self._lock.__exit__(*exc)
            self._lock = None

    def _check_config(self) -> None:
        path = self.out / "protocol.json"
        want = self.protocol.resolved()
        if path.exists():
            try:
                have = json.loads(path.read_text())
            except (OSError, ValueError) as exc:
                raise ProtocolError(f"cannot read {path}: {exc}") from None
            if have != want:
                raise ProtocolError(f"{self.out} holds runs of a different protocol "
                                    f"({_diff(have, want)}); use another --out or the same "
                                    "settings (its config.toml reproduces them)")
        else:
            atomic_write(path, _json_bytes(want))
        header = ("proxreg-rl protocol of this run store; pass it back with --config\n"
                  "systems, methods and tasks are the last selection run; the store may hold "
                  "more")
        atomic_write(self.out / "config.toml", self.protocol.to_toml(header=header).encode())

    # -- runs ---------------------------------------------------------------------------
    def finished(self) -> set[RunKey]:
        """Return every finished run in the store (of any selection).

        A run folder of another configuration is an error.
        """
        want = self.protocol.resolved()
        out = set()
        for info_path in sorted((self.out / "runs").glob("*/*/task*/run.json")):
            try:
                info = json.loads(info_path.read_text())
                key = RunKey(info["system"], info["method"], int(info["task"]))
            except (OSError, ValueError, KeyError, TypeError):
                continue  # unreadable: not finished (it is rewritten)
            if info.get("config") != want:
                raise ProtocolError(f"{info_path.parent} was run with different settings "
                                    f"({_diff(info.get('config') or {}, want)}); use another "
                                    "--out")
            if (info_path.parent / "metrics.npz").exists() and \
                    key.folder(self.out) == info_path.parent:
                out.add(key)
        return out

    def write(self, result: RunResult) -> None:
        """Write one run's files (``run.json`` last), then call the ``on_write`` hook."""
        key = result.key
        folder = key.folder(self.out)
        buf = io.BytesIO()
        np.savez(buf, **{c: result.metrics[c] for c in METRICS})
        atomic_write(folder / "metrics.npz", buf.getvalue())
        reward = result.metrics["reward"]
        info = {"system": key.system, "method": key.method, "task": key.task,
                "config": self.protocol.resolved(),
                "seed": {"root": self.protocol.seed,
                         "spawn_key": list(key.seed_sequence(0).spawn_key)},
                "unit_seconds": result.seconds,
                "initial_reward": float(reward[0]), "final_reward": float(reward[-1]),
                "fraction_in_set": float(np.mean(result.metrics["in_set"]))}
        atomic_write(folder / "run.json", _json_bytes(info))
        self.n_written += 1
        if self.on_write is not None:
            self.on_write(key, self.n_written)

    def read(self, key: RunKey) -> RunResult:
        """Read one finished run back."""
        with np.load(key.folder(self.out) / "metrics.npz") as data:
            return RunResult(key, {c: data[c] for c in METRICS})

    # -- references -----------------------------------------------------------------------
    def _ref_path(self, system: str, task: int) -> Path:
        return self.out / "references" / system / f"task{int(task):02d}.json"

    def references_done(self) -> set[tuple[str, int]]:
        """Return the (system, task) pairs whose references are stored."""
        out = set()
        for path in (self.out / "references").glob("*/task*.json"):
            try:
                row = json.loads(path.read_text())
                out.add((row["system"], int(row["task"])))
            except (OSError, ValueError, KeyError, TypeError):
                continue
        return out

    def write_reference(self, row: dict[str, Any]) -> None:
        """Write one task's reference rewards (client only)."""
        atomic_write(self._ref_path(row["system"], row["task"]), _json_bytes(row))

    def assemble_references(self) -> Path | None:
        """Write ``references.csv`` from every stored task; ``None`` if there is none."""
        from proxreg_rl.experiment.references import REFERENCE_COLUMNS

        rows = []
        for system, task in self.references_done():
            rows.append(json.loads(self._ref_path(system, task).read_text()))
        if not rows:
            return None
        rows.sort(key=lambda r: (systems_mod.NAMES.index(r["system"]), r["task"]))
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(REFERENCE_COLUMNS)
        for r in rows:
            w.writerow([r[c] if isinstance(r[c], str) else
                        (str(int(r[c])) if isinstance(r[c], (bool, int)) else repr(r[c]))
                        for c in REFERENCE_COLUMNS])
        path = self.out / "references.csv"
        atomic_write(path, buf.getvalue().encode())
        return path

    def assemble(self) -> tuple[Path, int]:
        """Write ``results.csv`` from every finished run; return its path and the run count."""
        keys = sorted(self.finished(), key=RunKey.sort_key)
        path = self.out / "results.csv"
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(COLUMNS)
        for key in keys:
            for row in self.read(key).rows():
                w.writerow(_fmt_row(row))
        atomic_write(path, buf.getvalue().encode())
        return path, len(keys)


def _fmt_row(row: list[Any]) -> list[str]:
    out = [str(v) for v in row[:4]]
    for c, v in zip(METRICS, row[4:], strict=True):
        out.append(str(int(v)) if c in INT_METRICS else repr(float(v)))
    return out


def _diff(have: dict[str, Any], want: dict[str, Any], prefix: str = "") -> str:
    parts = []
    for k in sorted(set(have) | set(want)):
        a, b = have.get(k), want.get(k)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict):
            parts.append(_diff(a, b, f"{prefix}{k}."))
        else:
            parts.append(f"{prefix}{k}: store has {a!r}, requested {b!r}")
    return ", ".join(p for p in parts if p)


@contextlib.contextmanager
def _lock(out: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``out`` so that two clients never write one store at once."""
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


def canonical(keys: Iterable[RunKey]) -> list[RunKey]:
    """``keys`` in canonical order (system, method, task)."""
    order = {m: i for i, m in enumerate(METHODS)}
    names = systems_mod.NAMES
    return sorted(keys, key=lambda k: (names.index(k.system), order[k.method], k.task))
