"""Sweeps: a grid of protocol settings x seeds x systems x methods x tasks, one results table.

A sweep file (TOML) names the protocol every setting starts from, the grid of settings, and
the seeds (the replicate axis)::

    seeds = [0, 1, 2]              # replicates (default: [base seed])

    [base]                         # a --config layer: preset, any setting, [system] tables
    preset = "legacy-2026"
    systems = ["spring_mass", "cartpole"]
    tasks = 4
    iterations = 60

    [grid]                         # the Cartesian product of these lists
    step_size = [0.05, 0.1]
    "cartpole.gamma" = [0.9, 0.99] # per-system settings as dotted keys
    # preset = ["legacy-2026", ...] # presets are a grid axis too

    [[settings]]                   # optional explicit settings (each crossed with the grid)
    alpha = 0.5

A setting is the protocol ``preset -> [base] -> [[settings]] entry -> grid values``.  Any
:class:`~proxreg_rl.experiment.config.Protocol` setting may be swept except the run axes
``systems``, ``methods``, ``tasks`` (set them in ``[base]``) and ``seed`` (use ``seeds``).

**Common random numbers.**  Runs with the same seed, system and task share the task (start
gains, ``k``, system parameters) across methods and settings, and a method's noise stream
depends only on (seed, system, method, task); so comparing methods (or settings) at the same
(task, seed) is a *paired* comparison.  Different seeds are independent replicates.

**The sweep store** (``out``)::

    sweep.json                   the settings (id, values, full configuration) and requests
    sweep.toml                   the last sweep file run
    settings/<id>/seed<N>/       one run store (RunStore) per setting and seed
    results.csv                  setting, swept columns, seed, system, method, task,
                                 iteration, metrics: a pure function of the sweep file
    timings.csv                  the wall-time column ``projection_time`` of every row
    summary.csv, paired.csv, summary.md, sweep.png    the summary (:func:`summarise`)

Only the client writes the store; workers return results (any executor of
:mod:`~proxreg_rl.experiment.executors`, or
:class:`~proxreg_rl.experiment.dask_executor.DaskExecutor`).  A finished run is never
recomputed: re-running the same sweep continues it.  A *different* sweep file on the same
store is refused, naming what changed, unless ``merge=True``: then its settings are added to
the store's, and the results, summary and plot hold every finished run of every setting of
the store (never fewer than before).
"""

from __future__ import annotations

import csv
import dataclasses
import difflib
import hashlib
import io
import itertools
import json
import math
import os
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from proxreg._files import atomic_write
from proxreg_rl import systems as systems_mod
from proxreg_rl.experiment.config import (
    _SPECS,
    DEFAULT_PRESET,
    SYSTEM_FIELDS,
    Protocol,
    ProtocolError,
    RunKey,
    resolve,
)
from proxreg_rl.experiment.executors import COST, Executor, make_executor, plan_units
from proxreg_rl.experiment.results import read_columns
from proxreg_rl.experiment.runs import INT_METRICS, METRICS, RunResult, run_batch
from proxreg_rl.experiment.store import RunStore
from proxreg_rl.learners import METHODS

__all__ = [
    "Setting",
    "Sweep",
    "SweepError",
    "SweepRun",
    "load_sweep",
    "paired_table",
    "parse_sweep",
    "read_sweep_results",
    "run_sweep",
    "summarise",
    "sweep_figure",
]

#: Version of ``sweep.json``.
SWEEP_FORMAT = 1
#: Top-level keys of a sweep file.
TOP_KEYS = ("seeds", "base", "grid", "settings")
#: Settings that are run axes, not sweep settings.
_AXES = {"systems": "[base]", "methods": "[base]", "tasks": "[base]", "seed": "seeds = [...]"}
#: Wall-time columns, kept out of results.csv (which is then a function of the sweep file).
TIME_COLUMNS = ("projection_time",)
#: The per-run statistic the summary compares: the reward at the last iteration.
FINAL = "final_reward"


class SweepError(ProtocolError):
    """A malformed sweep file or a sweep store that does not match the sweep."""


@dataclasses.dataclass(frozen=True)
class Setting:
    """One point of the grid: an id, the swept values, the resolved protocol.

    ``protocol`` has the base seed; :meth:`Sweep.protocol` gives it per seed.
    """

    id: str
    preset: str
    values: Mapping[str, Any]
    protocol: Protocol

    @property
    def key(self) -> str:
        """Identity of the setting: a hash of its resolved configuration without the seed."""
        return _setting_key(self.protocol)

    def column(self, name: str) -> Any:
        """Value of the swept column ``name`` (``preset``, a flat or a dotted setting)."""
        return _column_value(self.protocol, self.preset, name)

    def label(self) -> str:
        """Short text: the id and its swept values."""
        vals = ", ".join(f"{k}={_text(v)}" for k, v in self.values.items())
        return f"{self.id} ({vals})" if vals else self.id


@dataclasses.dataclass(frozen=True, order=True)
class SweepRun:
    """Identity of one run of a sweep: setting id, seed, (system, method, task)."""

    setting: str
    seed: int
    key: RunKey


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A parsed sweep: settings, seeds, the swept column names, the run axes."""

    settings: tuple[Setting, ...]
    seeds: tuple[int, ...]
    columns: tuple[str, ...]
    source: str = "sweep"
    text: str = ""

    @property
    def systems(self) -> tuple[str, ...]:
        """Systems of every setting (from ``[base]``)."""
        return self.settings[0].protocol.systems

    @property
    def methods(self) -> tuple[str, ...]:
        """Methods of every setting."""
        return self.settings[0].protocol.methods

    @property
    def tasks(self) -> int:
        """Tasks per system."""
        return self.settings[0].protocol.tasks

    def protocol(self, setting: Setting, seed: int) -> Protocol:
        """Return the protocol of ``setting`` with root seed ``seed``."""
        return setting.protocol.replace(seed=seed)

    def runs(self) -> list[SweepRun]:
        """Every run: settings x seeds x systems x methods x tasks, in canonical order."""
        return [SweepRun(s.id, seed, RunKey(sy, m, t)) for s in self.settings
                for seed in self.seeds for sy in self.systems for m in self.methods
                for t in range(self.tasks)]


# -- parsing ------------------------------------------------------------------------------
def load_sweep(path: str | os.PathLike) -> Sweep:
    """Read and check a sweep file (module docstring); errors name the bad key."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepError(f"cannot read the sweep file {path}: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{path}: invalid TOML: {exc}") from None
    return parse_sweep(data, source=str(path), text=text)


def _hint(key: Any, valid: Sequence[str]) -> str:
    close = difflib.get_close_matches(str(key), list(valid), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _flatten(table: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``{cartpole: {gamma: v}}`` (TOML dotted keys) -> ``{"cartpole.gamma": v}``."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, Mapping):
            if key not in systems_mod.NAMES:
                raise SweepError(f"{where}.{key}: a table is only allowed for a system "
                                 f"(one of {', '.join(systems_mod.NAMES)})"
                                 f"{_hint(key, systems_mod.NAMES)}")
            for field, v in value.items():
                if isinstance(v, Mapping):
                    raise SweepError(f"{where}.{key}.{field}: expected a value, got a table")
                out[f"{key}.{field}"] = v
        else:
            out[key] = value
    return out


def _check_setting_key(key: str, where: str) -> None:
    if key == "preset":
        return
    system, _, field = key.rpartition(".")
    if key in _AXES or field in _AXES and system:
        name = field if system else key
        raise SweepError(f"{where}.{key}: `{name}` is an axis of every sweep, not a setting; "
                         f"set it in {_AXES[name]}")
    if system:
        if system not in systems_mod.NAMES:
            raise SweepError(f"{where}.{key}: unknown system {system!r}"
                             f"{_hint(system, systems_mod.NAMES)}; valid: "
                             f"{', '.join(systems_mod.NAMES)}")
        if field not in SYSTEM_FIELDS:
            raise SweepError(f"{where}.{key}: unknown per-system setting {field!r}"
                             f"{_hint(field, SYSTEM_FIELDS)}; valid: {', '.join(SYSTEM_FIELDS)}")
        return
    valid = [k for k in _SPECS if k not in _AXES]
    if key not in valid:
        raise SweepError(f"{where}.{key}: unknown setting{_hint(key, valid + ['preset'])}; "
                         f"valid: preset, {', '.join(valid)}")


def _setting_protocol(preset: str | None, layers: Sequence[tuple[str, Mapping[str, Any]]]
                      ) -> Protocol:
    try:
        return resolve(preset=preset, layers=[dict(layer) for _, layer in layers])
    except SweepError:
        raise
    except ProtocolError as exc:
        where = " + ".join(w for w, _ in layers if w)
        raise SweepError(f"{where}: {exc}") from None


def parse_sweep(data: Mapping[str, Any], *, source: str = "sweep", text: str = "") -> Sweep:
    """Check a parsed sweep file and expand its grid (see the module docstring)."""
    if not isinstance(data, Mapping):
        raise SweepError(f"{source}: a sweep file is a table, got {type(data).__name__}")
    for key in data:
        if key not in TOP_KEYS:
            raise SweepError(f"{source}: unknown key {key!r}{_hint(key, TOP_KEYS)}; a sweep file "
                             f"has {', '.join(TOP_KEYS)} (settings of every run go in [base])")
    base = data.get("base", {})
    if not isinstance(base, Mapping):
        raise SweepError(f"{source}: `base` must be a table of settings, got {base!r}")
    base = dict(base)
    preset = base.pop("preset", None)
    if preset is not None and not isinstance(preset, str):
        raise SweepError(f"{source}: base.preset must be a preset name, got {preset!r}")
    base_protocol = _setting_protocol(preset, [(f"{source}: [base]", base)])

    raw_settings = data.get("settings", [{}])
    if isinstance(raw_settings, Mapping) or not isinstance(raw_settings, list) or not all(
            isinstance(s, Mapping) for s in raw_settings) or not raw_settings:
        raise SweepError(f"{source}: `settings` must be an array of tables ([[settings]]), "
                         f"got {raw_settings!r}")
    explicit = []
    for i, entry in enumerate(raw_settings):
        where = f"settings[{i}]"
        flat = _flatten(entry, where)
        for key in flat:
            _check_setting_key(key, where)
        explicit.append((where, flat))

    grid = data.get("grid", {})
    if not isinstance(grid, Mapping):
        raise SweepError(f"{source}: `grid` must be a table of lists, got {grid!r}")
    grid = _flatten(grid, "grid")
    axes = []
    for key, values in grid.items():
        _check_setting_key(key, "grid")
        if not isinstance(values, list) or not values:
            raise SweepError(f"grid.{key}: expected a non-empty list of values, got {values!r}")
        texts = [json.dumps(v, sort_keys=True) for v in values]
        dup = [t for t in texts if texts.count(t) > 1]
        if dup:
            raise SweepError(f"grid.{key}: the value {dup[0]} is listed twice")
        axes.append((key, values))

    seeds = data.get("seeds", [base_protocol.seed])
    if not isinstance(seeds, list) or not seeds or not all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds):
        raise SweepError(f"{source}: `seeds` must be a non-empty list of non-negative integers, "
                         f"got {seeds!r}")
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"{source}: `seeds` lists a seed twice: {seeds!r}")

    columns: list[str] = []
    for _, flat in explicit:
        columns += [k for k in flat if k not in columns]
    columns += [k for k, _ in axes if k not in columns]
    combos = list(itertools.product(*[[(k, v) for v in vals] for k, vals in axes]))
    n = len(explicit) * len(combos)
    width = max(2, len(str(n - 1)))
    settings: list[Setting] = []
    seen: dict[str, str] = {}
    for (where, flat), combo in itertools.product(explicit, combos):
        chosen = {**flat, **dict(combo)}
        p_name = chosen.get("preset", preset)
        if p_name is not None and not isinstance(p_name, str):
            raise SweepError(f"{where}: `preset` must be a preset name, got {p_name!r}")
        layer = {k: v for k, v in flat.items() if k != "preset"}
        gl = {k: v for k, v in combo if k != "preset"}
        label = " ".join(f"{k}={_text(v)}" for k, v in combo)
        proto = _setting_protocol(p_name, [(f"{source}: [base]", base),
                                           (where if flat else "", layer),
                                           (f"grid {label}" if label else "", gl)])
        sid = f"s{len(settings):0{width}d}"
        s = Setting(sid, p_name or DEFAULT_PRESET, {k: chosen.get(k) for k in columns
                                                    if k in chosen}, proto)
        if s.key in seen:
            raise SweepError(f"{source}: settings {seen[s.key]} and {sid} ({s.label()}) are the "
                             "same protocol; drop one of them")
        seen[s.key] = sid
        settings.append(s)
    for s in settings:
        for axis in ("systems", "methods", "tasks"):
            if getattr(s.protocol, axis) != getattr(base_protocol, axis):  # pragma: no cover
                raise SweepError(f"{s.id}: `{axis}` differs from [base]")
    settings = [dataclasses.replace(s, values={c: s.column(c) for c in columns})
                for s in settings]
    return Sweep(tuple(settings), tuple(seeds), tuple(columns), source, text)


def _column_value(protocol: Protocol, preset: str, name: str) -> Any:
    if name == "preset":
        return preset
    system, _, field = name.rpartition(".")
    if system:
        return getattr(protocol.settings(system), field)
    return getattr(protocol, name)


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _setting_key(protocol: Protocol) -> str:
    cfg = protocol.resolved()
    cfg.pop("seed", None)
    text = json.dumps(cfg, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# -- the sweep store ----------------------------------------------------------------------
def _record_entry(s: Setting) -> dict[str, Any]:
    layer = s.protocol.layer()
    for axis in ("seed",):
        layer.pop(axis, None)
    return {"id": s.id, "key": s.key, "preset": s.preset, "layer": layer,
            "values": {k: v for k, v in s.values.items()}}


def _request(sweep: Sweep, ids: Sequence[str]) -> dict[str, Any]:
    return {"settings": list(ids), "seeds": list(sweep.seeds), "systems": list(sweep.systems),
            "methods": list(sweep.methods), "tasks": sweep.tasks}


def _entry_setting(entry: Mapping[str, Any]) -> Setting:
    layer = dict(entry["layer"])
    proto = resolve(layers=[layer])
    return Setting(entry["id"], entry["preset"], dict(entry.get("values", {})), proto)


def _reconcile(out: Path, sweep: Sweep, merge: bool) -> tuple[list[Setting], dict[str, str],
                                                                   list[str]]:
    """Check the store's record against ``sweep`` and update it.

    Returns every setting of the store, the store id of each requested setting (by the
    sweep's id), and the store's swept columns.
    """
    path = out / "sweep.json"
    if path.exists():
        try:
            record = json.loads(path.read_text())
            entries = record["settings"]
            requests = record["requests"]
            columns = list(record["columns"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SweepError(f"cannot read {path}: {exc}") from None
        if record.get("format") != SWEEP_FORMAT:
            raise SweepError(f"{path} has format {record.get('format')!r}, this version writes "
                             f"{SWEEP_FORMAT}; use another --out")
    else:
        entries, requests, columns = [], [], []
    by_key = {e["key"]: e for e in entries}
    ids = {}
    new = []
    for s in sweep.settings:
        if s.key in by_key:
            ids[s.id] = by_key[s.key]["id"]
        else:
            new.append(s)
    request = _request(sweep, [ids.get(s.id, "?") for s in sweep.settings])
    same = not new and request in requests
    if entries and not same and not merge:
        raise SweepError(f"{out} holds another sweep ({_sweep_diff(entries, requests, sweep)}); "
                         "re-run the same sweep file to continue it, pass --merge to add this "
                         "sweep's settings to the store, or use another --out")
    width = max(2, len(str(len(entries) + len(new) - 1)))
    taken = {e["id"] for e in entries}
    for s in new:
        n = len(entries)
        sid = f"s{n:0{width}d}"
        while sid in taken:  # pragma: no cover - ids are dense
            n += 1
            sid = f"s{n:0{width}d}"
        taken.add(sid)
        ids[s.id] = sid
        entries.append(_record_entry(dataclasses.replace(s, id=sid)))
    columns += [c for c in sweep.columns if c not in columns]
    columns += _identifying(entries, columns)
    request = _request(sweep, [ids[s.id] for s in sweep.settings])
    if request not in requests:
        requests.append(request)
    record = {"format": SWEEP_FORMAT, "columns": columns, "settings": entries,
              "requests": requests}
    atomic_write(path, (json.dumps(record, indent=2, sort_keys=True) + "\n").encode())
    if sweep.text:
        atomic_write(out / "sweep.toml", sweep.text.encode())
    settings = [_entry_setting(e) for e in entries]
    settings = [dataclasses.replace(s, values={c: s.column(c) for c in columns})
                for s in settings]
    return settings, ids, columns


def _identifying(entries: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> list[str]:
    """Return the settings to add as columns so that the columns tell the settings apart.

    Only a merge of sweeps with different ``[base]`` tables needs them (two settings that
    agree on every swept column): then every setting that varies across the store is added.
    """
    settings = [_entry_setting(e) for e in entries]
    rows = {tuple(json.dumps(s.column(c)) for c in columns) for s in settings}
    if len(rows) == len(settings):
        return []
    out = []
    names = ["preset"] + [f for f in _SPECS if f not in _AXES and f != "systems"]
    for name in names:
        if name not in columns and len({json.dumps(s.column(name)) for s in settings}) > 1:
            out.append(name)
    for system in systems_mod.NAMES:
        for field in SYSTEM_FIELDS:
            key = f"{system}.{field}"
            if field in out or field in columns or key in columns:
                continue
            if len({json.dumps(s.column(key)) for s in settings}) > 1:
                out.append(key)
    return out


def _sweep_diff(entries: list[dict[str, Any]], requests: list[dict[str, Any]],
                sweep: Sweep) -> str:
    have = {e["key"]: e for e in entries}
    added = [s.label() for s in sweep.settings if s.key not in have]
    parts = []
    if added:
        parts.append(f"new settings: {'; '.join(added[:4])}"
                     + (f" and {len(added) - 4} more" if len(added) > 4 else ""))
    last = requests[-1] if requests else {}
    wanted = {s.key for s in sweep.settings}
    dropped = [e["id"] for e in entries if e["key"] not in wanted]
    if dropped:
        parts.append(f"settings not in this file: {', '.join(dropped[:8])}")
    for axis in ("seeds", "systems", "methods", "tasks"):
        value = getattr(sweep, axis)
        value = list(value) if isinstance(value, tuple) else value
        if last.get(axis) != value:
            parts.append(f"{axis}: store last ran {last.get(axis)!r}, this file {value!r}")
    return "; ".join(parts) or "the same settings in another combination"


def _store_folder(out: Path, setting_id: str, seed: int) -> Path:
    return out / "settings" / setting_id / f"seed{seed}"


def _run_content(protocol: Protocol, system: str) -> str:
    """Return what a run of ``system`` depends on besides its (method, task).

    Its system's settings, the run fields and the seed (:mod:`~proxreg_rl.experiment.runs`).
    """
    cfg = protocol.resolved()
    cfg["system"] = {system: cfg["system"][system]}
    return json.dumps(cfg, sort_keys=True)


def _sweep_unit(payload: tuple[Any, Protocol, Sequence[RunKey]]) -> tuple[Any, list[RunResult]]:
    """Run one unit (what executors map): ``(tag, protocol, keys) -> (tag, results)``."""
    tag, protocol, keys = payload
    return tag, run_batch(protocol, keys)


def _unit_cost(protocol: Protocol, keys: Sequence[RunKey]) -> float:
    s = protocol.settings(keys[0].system)
    per_run = sum(2.0 if k.method == "two_step" else 1.0 for k in keys)
    return COST.get(keys[0].system, 1.0) * per_run * protocol.iterations * s.trajectories \
        * s.horizon


#: ``hook(run, n_written)`` after each run the sweep writes (tests: simulated crashes).
SweepHook = Callable[[SweepRun, int], None]


def run_sweep(sweep: Sweep | str | os.PathLike, out: str | os.PathLike, *,
              executor: str | Executor = "auto", jobs: int = 1,
              runs_per_unit: int | None = None, merge: bool = False, progress: bool = True,
              log: Callable[[str], None] | None = None, on_write: SweepHook | None = None,
              figure: bool = True, share_runs: bool = True) -> Path:
    """Run (or continue) a sweep into the store ``out``; write its results and summary.

    Parameters
    ----------
    sweep : Sweep or path
        A :class:`Sweep` or a sweep file (:func:`load_sweep`).
    out : path
        The sweep store (created with its parents if missing).
    executor : str or Executor
        As for :func:`~proxreg_rl.experiment.driver.reproduce`; a
        :class:`~proxreg_rl.experiment.dask_executor.DaskExecutor` runs one run per future.
    jobs : int
        Units run at once (for a named executor).
    runs_per_unit : int, optional
        Runs of one (setting, seed, system) batched into one unit of work; default: all of
        them, or the executor's ``default_runs_per_unit`` (Dask: 1).  Results do not depend
        on it.
    merge : bool
        Add this sweep's settings to a store that holds another sweep (else refused).
    progress : bool
        One progress bar over the whole sweep (run-iterations).
    log : callable, optional
        Receives one-line status messages.
    on_write : callable, optional
        ``on_write(run, n_written)`` after each run written (crash tests).
    share_runs : bool
        Compute once the runs that two settings share (same seed, and the same settings for
        that system: a sweep of ``cartpole.gamma`` leaves the other systems' runs the same)
        and write them to both; ``False`` computes every run (the same numbers).
    figure : bool
        Draw ``sweep.png`` (``summary.csv``, ``paired.csv`` and ``summary.md`` are always
        written).

    Returns
    -------
    pathlib.Path
        The path of ``results.csv``.

    """
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    out = Path(out)
    say = log or (lambda msg: None)
    ex = executor if isinstance(executor, Executor) else make_executor(executor, jobs)
    if runs_per_unit is None:
        runs_per_unit = getattr(ex, "default_runs_per_unit", None)
    if out.exists() and not out.is_dir():
        raise SweepError(f"--out {out} exists and is not a folder")
    if not out.exists():
        out.mkdir(parents=True)
        say(f"created the sweep store {out}")
    with _sweep_lock(out):
        settings, ids, columns = _reconcile(out, sweep, merge)
        stores: dict[tuple[str, int], RunStore] = {}
        missing: dict[tuple[str, int], list[RunKey]] = {}
        protos: dict[tuple[str, int], Protocol] = {}
        n_wanted = n_done = 0
        for s in sweep.settings:
            sid = ids[s.id]
            for seed in sweep.seeds:
                proto = sweep.protocol(s, seed)
                store = RunStore(_store_folder(out, sid, seed), proto)
                with store:  # checks and records the configuration
                    done = store.finished()
                stores[(sid, seed)] = store
                protos[(sid, seed)] = proto
                keys = [RunKey(sy, m, t) for sy in sweep.systems for m in sweep.methods
                        for t in range(sweep.tasks)]
                missing[(sid, seed)] = [k for k in keys if k not in done]
                n_wanted += len(keys)
                n_done += len(keys) - len(missing[(sid, seed)])
        # a run whose system sees the same settings in two settings (a sweep of
        # cartpole.gamma leaves the other systems alone) has the same numbers: run it once
        # and write it to every store that asks for it
        copies: dict[SweepRun, list[tuple[str, int]]] = {}
        todo: list[tuple[tuple[str, int], Protocol, list[RunKey]]] = []
        first: dict[tuple[str, RunKey], SweepRun] = {}
        compute: dict[tuple[str, int], list[RunKey]] = {}
        for tag, keys in missing.items():
            for k in keys:
                content = (_run_content(protos[tag], k.system), k) if share_runs else \
                    (f"{tag}", k)
                owner = first.setdefault(content, SweepRun(tag[0], tag[1], k))
                copies.setdefault(owner, []).append(tag)
                if owner.setting == tag[0] and owner.seed == tag[1]:
                    compute.setdefault(tag, []).append(k)
        for tag, keys in compute.items():
            for unit in plan_units(keys, runs_per_unit):
                todo.append((tag, protos[tag], unit))
        n_todo = n_wanted - n_done
        n_compute = sum(len(u) for _, _, u in todo)
        say(f"{n_done} of {n_wanted} runs of {len(sweep.settings)} settings x "
            f"{len(sweep.seeds)} seeds already finished in {out}"
            + (f"; {n_todo - n_compute} of the {n_todo} to run repeat another setting's run "
               "(same settings for that system) and are computed once" if n_compute < n_todo
               else ""))
        todo.sort(key=lambda u: -_unit_cost(u[1], u[2]))
        if todo:
            _execute(todo, stores, copies, ex, progress, on_write)
        path = _assemble(out, settings, columns)
    data = read_sweep_results(path)
    summary = summarise(data)
    _write_summary(out, summary)
    if figure and summary["methods"]:
        sweep_figure(data, out / "sweep.png", summary=summary)
    return path


def _execute(todo, stores: dict[tuple[str, int], RunStore],
             copies: dict[SweepRun, list[tuple[str, int]]], ex: Executor, progress: bool,
             on_write: SweepHook | None) -> None:
    from tqdm import tqdm

    total = sum(len(keys) * proto.iterations for _, proto, keys in todo)
    n_runs = sum(len(keys) for _, _, keys in todo)
    bar = tqdm(total=total, desc=f"sweep ({n_runs} runs)", unit="it", unit_scale=True,
               disable=not progress)
    written: set[SweepRun] = set()

    def write(tag: tuple[str, int], results: Iterable[RunResult]) -> None:
        for r in results:
            for target in copies.get(SweepRun(tag[0], tag[1], r.key), [tag]):
                run = SweepRun(target[0], target[1], r.key)
                if run in written:  # a lost worker's run computed twice: written once
                    continue
                stores[target].write(r)
                written.add(run)
                if on_write is not None:
                    on_write(run, len(written))

    try:
        with ex:
            if ex.in_process:
                def fn(unit):
                    tag, proto, keys = unit
                    return tag, run_batch(proto, keys, lambda _: bar.update(len(keys)))
                for tag, results in ex.map_unordered(fn, todo):
                    write(tag, results)
            else:
                for tag, results in ex.map_unordered(_sweep_unit, todo):
                    write(tag, results)
                    bar.update(sum(len(r.metrics["reward"]) for r in results))
    finally:
        bar.close()


def _fmt(value: Any, integer: bool = False) -> str:
    if integer:
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return _text(value)


def _assemble(out: Path, settings: Sequence[Setting], columns: Sequence[str]) -> Path:
    """Write ``results.csv`` and ``timings.csv`` from every finished run of the store."""
    metrics = [c for c in METRICS if c not in TIME_COLUMNS]
    head = ["setting", *columns, "seed", "system", "method", "task", "iteration"]
    res, tim = io.StringIO(), io.StringIO()
    wr, wt = csv.writer(res, lineterminator="\n"), csv.writer(tim, lineterminator="\n")
    wr.writerow(head + metrics)
    wt.writerow(["setting", "seed", "system", "method", "task", "iteration", *TIME_COLUMNS])
    for s in settings:
        folder = out / "settings" / s.id
        seeds = sorted(int(p.name[4:]) for p in folder.glob("seed*") if p.name[4:].isdigit())
        for seed in seeds:
            store = RunStore(_store_folder(out, s.id, seed), s.protocol.replace(seed=seed))
            fixed = [s.id, *[_text(s.column(c)) for c in columns], str(seed)]
            for key in sorted(store.finished(), key=RunKey.sort_key):
                r = store.read(key)
                n = len(r.metrics["reward"])
                for it in range(n):
                    ident = [key.system, key.method, str(key.task), str(it)]
                    wr.writerow(fixed + ident + [_fmt(r.metrics[c][it], c in INT_METRICS)
                                                 for c in metrics])
                    wt.writerow([s.id, str(seed), *ident,
                                 *[_fmt(r.metrics[c][it]) for c in TIME_COLUMNS]])
    atomic_write(out / "timings.csv", tim.getvalue().encode())
    return atomic_write(out / "results.csv", res.getvalue().encode())


class _sweep_lock:  # noqa: N801 - a context manager used like a function
    def __init__(self, out: Path) -> None:
        self.out = out
        self.fh: Any = None

    def __enter__(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - no POSIX locks (Windows): run unguarded
            return
        self.fh = open(self.out / ".lock", "a+")  # noqa: SIM115 - held for the whole sweep
        try:
            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.fh.close()
            self.fh = None
            raise SweepError(f"another `proxreg-rl sweep` is writing to {self.out}; wait for "
                             "it or use another --out") from None

    def __exit__(self, *exc: Any) -> None:
        if self.fh is not None:
            self.fh.close()
            self.fh = None


# -- reading and summarising --------------------------------------------------------------
_STRINGS = ("setting", "system", "method")


def read_sweep_results(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a sweep's ``results.csv`` into columns (numbers where a column is numeric)."""
    need = ("setting", "seed", "system", "method", "task", "iteration", "reward")
    header, data = read_columns(path, need, what="sweep results", error=SweepError,
                                strings=_STRINGS, numbers_only=False, allow_empty=True)
    data["_columns"] = np.array(header[1:header.index("seed")], dtype=str)
    return data


def _ordered(values: Iterable[str], order: Sequence[str]) -> list[str]:
    values = set(values)
    return [v for v in order if v in values] + sorted(values - set(order))


def _final_table(data: dict[str, np.ndarray]) -> dict[tuple[str, str, str], dict[tuple, float]]:
    """Return ``{(setting, system, method): {(seed, task): final reward}}``."""
    out: dict[tuple[str, str, str], dict[tuple, float]] = {}
    last: dict[tuple, float] = {}
    best: dict[tuple, float] = {}
    for st, sy, m, seed, task, it, r in zip(data["setting"], data["system"], data["method"],
                                            data["seed"], data["task"], data["iteration"],
                                            data["reward"], strict=True):
        ident = (str(st), str(sy), str(m), int(seed), int(task))
        if it >= best.get(ident, -1):
            best[ident] = it
            last[ident] = float(r)
    for (st, sy, m, seed, task), r in last.items():
        out.setdefault((st, sy, m), {})[(seed, task)] = r
    return out


def summarise(data: dict[str, np.ndarray]) -> dict[str, list[dict[str, Any]]]:
    """Per setting and system: each method's final reward, and every pair of methods paired.

    The per-run statistic is the reward at the run's last iteration.  ``methods`` rows:
    mean and standard error over the (seed, task) replicates, their count, the fraction of
    iterations with the policy in the set.  ``paired`` rows, for methods ``a`` before ``b``
    (order mann, two_step, pnac): the differences ``a - b`` over the (seed, task) pairs both
    finished: mean, standard error (sample sd / sqrt(n)), the paired t statistic and its
    two-sided p-value (:func:`scipy.stats.ttest_rel`), the two-sided Wilcoxon signed-rank
    p-value (:func:`scipy.stats.wilcoxon`), and in how many pairs ``a`` was higher.  No
    correction for multiple comparisons is applied.
    """
    from scipy import stats

    finals = _final_table(data)
    in_set: dict[tuple[str, str, str], list[float]] = {}
    if "in_set" in data:
        for st, sy, m, v in zip(data["setting"], data["system"], data["method"],
                                data["in_set"], strict=True):
            in_set.setdefault((str(st), str(sy), str(m)), []).append(float(v))
    columns = [str(c) for c in data.get("_columns", [])]
    first: dict[str, int] = {}
    for i, st in enumerate(data["setting"]):
        first.setdefault(str(st), i)
    settings = sorted(first, key=lambda s: first[s])
    systems = _ordered(data["system"], systems_mod.NAMES)
    methods = _ordered(data["method"], tuple(METHODS))

    def swept(setting: str) -> dict[str, Any]:
        i = first[setting]
        return {c: _scalar(data[c][i]) for c in columns}

    rows, pairs = [], []
    for st in settings:
        for sy in systems:
            for m in methods:
                v = finals.get((st, sy, m))
                if not v:
                    continue
                x = np.array(list(v.values()))
                rows.append({"setting": st, **swept(st), "system": sy, "method": m,
                             "n": len(x), "mean": float(x.mean()),
                             "se": float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1
                             else math.nan,
                             "in_set": float(np.mean(in_set[(st, sy, m)]))
                             if (st, sy, m) in in_set else math.nan})
            for a, b in itertools.combinations(methods, 2):
                va, vb = finals.get((st, sy, a)), finals.get((st, sy, b))
                if not va or not vb:
                    continue
                common = sorted(set(va) & set(vb))
                if not common:
                    continue
                xa = np.array([va[k] for k in common])
                xb = np.array([vb[k] for k in common])
                d = xa - xb
                n = len(d)
                se = float(d.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan
                t = p_t = p_w = math.nan
                if n > 1 and se > 0:
                    res = stats.ttest_rel(xa, xb)
                    t, p_t = float(res.statistic), float(res.pvalue)
                if n > 1 and np.any(d != 0):
                    p_w = float(stats.wilcoxon(xa, xb).pvalue)
                pairs.append({"setting": st, **swept(st), "system": sy, "a": a, "b": b,
                              "n": n, "mean_a": float(xa.mean()), "mean_b": float(xb.mean()),
                              "diff": float(d.mean()), "se": se, "t": t, "p_t": p_t,
                              "p_wilcoxon": p_w, "a_higher": int(np.sum(d > 0))})
    return {"methods": rows, "paired": pairs, "columns": columns}


def _scalar(v: Any) -> Any:
    if isinstance(v, np.floating):
        f = float(v)
        return int(f) if f.is_integer() and abs(f) < 2**53 else f
    return str(v) if isinstance(v, np.str_) else v


def _num(v: Any, spec: str = ".4g") -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else format(v, spec)
    return str(v)


def _table(rows: list[dict[str, Any]], keys: Sequence[str], specs: Mapping[str, str]) -> str:
    head = "| " + " | ".join(keys) + " |"
    rule = "|" + "|".join("---" for _ in keys) + "|"
    body = ["| " + " | ".join(_num(r[k], specs.get(k, ".4g")) for k in keys) + " |"
            for r in rows]
    return "\n".join([head, rule, *body])


def paired_table(summary: Mapping[str, Any]) -> str:
    """Format a :func:`summarise` result as Markdown: paired comparisons, per-method means."""
    cols = list(summary.get("columns", []))
    pk = ["setting", *cols, "system", "a", "b", "n", "mean_a", "mean_b", "diff", "se", "t",
          "p_t", "p_wilcoxon", "a_higher"]
    mk = ["setting", *cols, "system", "method", "n", "mean", "se", "in_set"]
    specs = {"p_t": ".3g", "p_wilcoxon": ".3g", "in_set": ".3f", "t": ".3g"}
    return ("Paired comparisons of the final reward (a - b over the (seed, task) pairs; "
            "p_t: paired t-test, p_wilcoxon: Wilcoxon signed-rank, both two-sided, "
            "uncorrected; a_higher: pairs where a beat b)\n\n"
            + _table(summary["paired"], pk, specs)
            + "\n\nFinal reward per method (mean and standard error over seeds and tasks; "
              "in_set: fraction of iterations with the policy in the set)\n\n"
            + _table(summary["methods"], mk, specs) + "\n")


def _write_summary(out: Path, summary: Mapping[str, Any]) -> None:
    for name, rows in (("summary.csv", summary["methods"]), ("paired.csv", summary["paired"])):
        buf = io.StringIO()
        if rows:
            w = csv.writer(buf, lineterminator="\n")
            w.writerow(list(rows[0]))
            for r in rows:
                w.writerow([_fmt(v) for v in r.values()])
        atomic_write(out / name, buf.getvalue().encode())
    atomic_write(out / "summary.md", paired_table(summary).encode())


_COLORS = {"mann": "tab:blue", "two_step": "tab:green", "pnac": "tab:red"}


def sweep_figure(data: dict[str, np.ndarray], path: str | os.PathLike, *,
                 summary: Mapping[str, Any] | None = None, dpi: int = 110) -> Path:
    """Draw the final reward as bars: a panel per system, settings on the x axis.

    One bar per method: the mean over seeds and tasks, +/- one standard error.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from proxreg_rl.plots import LABELS

    summary = summary or summarise(data)
    rows = summary["methods"]
    settings = list(dict.fromkeys(r["setting"] for r in rows))
    systems = _ordered({r["system"] for r in rows}, systems_mod.NAMES)
    methods = _ordered({r["method"] for r in rows}, tuple(METHODS))
    labels = {}
    for r in rows:
        vals = "\n".join(f"{c}={_num(r[c], '.3g')}" for c in summary.get("columns", []))
        labels[r["setting"]] = f"{r['setting']}\n{vals}" if vals else r["setting"]
    ncols = min(3, len(systems))
    nrows = math.ceil(len(systems) / ncols)
    width = max(4.6, 0.5 * len(settings) * len(methods) + 1.5)
    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, 3.9 * nrows), squeeze=False)
    bw = 0.8 / max(1, len(methods))
    x = np.arange(len(settings))
    for ax, sy in zip(axes.flat, systems, strict=False):
        lo, hi = np.inf, -np.inf
        for j, m in enumerate(methods):
            got = {r["setting"]: r for r in rows if r["system"] == sy and r["method"] == m}
            mean = np.array([got[s]["mean"] if s in got else np.nan for s in settings])
            se = np.array([got[s]["se"] if s in got else np.nan for s in settings])
            se = np.nan_to_num(se)
            ax.bar(x + (j - (len(methods) - 1) / 2) * bw, mean, bw, yerr=se, capsize=2,
                   color=_COLORS.get(m), label=LABELS.get(m, m))
            if np.isfinite(mean).any():
                lo = min(lo, np.nanmin(mean - se))
                hi = max(hi, np.nanmax(mean + se))
        if np.isfinite(lo) and lo < 0 and abs(lo) > 1e3 * max(abs(hi), 1e-12):
            ax.set_yscale("symlog", linthresh=max(abs(hi), 1e-3))
        ax.set_title(sy, fontsize=11)
        ax.set_xticks(x, [labels[s] for s in settings], fontsize=8)
        ax.set_ylabel("final average reward per step")
        ax.axhline(0, color="0.5", lw=0.6)
        ax.grid(alpha=0.3, axis="y")
    for ax in list(axes.flat)[len(systems):]:
        ax.set_visible(False)
    handles, labs = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labs, loc="upper center", ncol=len(methods), frameon=False,
               bbox_to_anchor=(0.5, 1.0))
    n = max((r["n"] for r in rows), default=0)
    fig.text(0.5, 0.005, f"bars: mean final reward over up to {n} (seed, task) replicates; "
             "error bars: ±1 standard error", ha="center", fontsize=9)
    fig.tight_layout(rect=(0, 0.03, 1, 0.94))
    from proxreg_rl.plots import save_figure

    return save_figure(fig, path, dpi=dpi)
