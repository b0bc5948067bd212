"""Reading ``results.csv`` back and summarising it."""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from proxreg_rl import systems as systems_mod
from proxreg_rl.experiment.config import ProtocolError
from proxreg_rl.learners import METHODS

__all__ = ["read_columns", "read_results", "summary", "summary_table"]


def read_columns(path: str | os.PathLike, required: Sequence[str], *, what: str,
                 error: type[Exception] = ProtocolError, strings: Sequence[str] = (),
                 numbers_only: bool = True, allow_empty: bool = False
                 ) -> tuple[list[str], dict[str, np.ndarray]]:
    """Read a CSV with a header into ``(header, {column: array})``.

    Columns named in ``strings`` are string arrays; the others are float arrays, or (with
    ``numbers_only=False``) string arrays when not numeric.  Errors (an unreadable file, a
    missing ``required`` column, no rows unless ``allow_empty``, a non-numeric column) raise
    ``error`` naming the file and ``what`` it should be.
    """
    path = Path(path)
    try:
        with open(path, newline="") as fh:
            reader = csv.reader(fh)
            header = next(reader)
            rows = list(reader)
    except (OSError, StopIteration, UnicodeDecodeError) as exc:
        raise error(f"cannot read {what} from {path}: {exc or 'empty file'}") from None
    missing = [c for c in required if c not in header]
    if missing:
        raise error(f"{path} is not a {what} CSV (missing columns {missing})")
    if not rows and not allow_empty:
        raise error(f"{path} has no rows")
    if any(len(r) != len(header) for r in rows):
        raise error(f"{path}: every row must have the {len(header)} columns of the header")
    cols = list(zip(*rows, strict=True)) if rows else [()] * len(header)
    data: dict[str, np.ndarray] = {}
    for name, values in zip(header, cols, strict=True):
        if name in strings:
            data[name] = np.array(values, dtype=str)
            continue
        try:
            data[name] = np.array(values, dtype=float)
        except ValueError:
            if numbers_only:
                raise error(f"{path}: column {name!r} is not numeric") from None
            data[name] = np.array(values, dtype=str)
    return header, data


def read_results(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a ``results.csv`` into columns (strings for system/method, numbers otherwise)."""
    return read_columns(path, ("system", "method", "task", "iteration", "reward"),
                        what="results", strings=("system", "method"))[1]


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
