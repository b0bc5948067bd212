"""Reading ``results.csv`` back and summarising it."""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

import numpy as np

from proxreg_rl import systems as systems_mod
from proxreg_rl.experiment.config import ProtocolError
from proxreg_rl.learners import METHODS

__all__ = ["read_results", "summary", "summary_table"]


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
