"""Figure 3 of the seed: average reward per iteration, one panel per system, one line per method."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from proxreg_rl import systems as systems_mod
from proxreg_rl.learners import METHODS

__all__ = ["LABELS", "figure3", "read_references", "save_figure"]

#: Display names of the methods.
LABELS = {"mann": "Mann iteration", "two_step": "Two-step iteration", "pnac": "PNAC",
          "enac": "eNAC, unconstrained (reference)"}
_COLORS = {"mann": "tab:blue", "two_step": "tab:green", "pnac": "tab:red", "enac": "0.45"}
_STYLES = {"enac": "--"}
#: Reference lines drawn from ``references.csv`` (column, label, style).
REFERENCE_LINES = (("best_linear", "best linear policy", ("k", ":")),
                   ("best_in_k", "best policy in K", ("tab:purple", "-.")),
                   ("zero", "zero action", ("0.6", (0, (1, 3)))))
_TITLES = {"spring_mass": "Simple mass (SM)", "double_spring_mass": "Double mass (DM)",
           "cartpole": "Cart-pole (CP)", "double_pendulum": "Double inverted pendulum (DIP)",
           "bicycle": "Bicycle (BK)", "arm": "Robotic arm (RA)"}


def _curves(data: dict[str, np.ndarray], system: str, method: str, column: str = "reward"):
    sel = (data["system"] == system) & (data["method"] == method)
    if not sel.any():
        return None
    tasks = np.unique(data["task"][sel])
    iters = np.unique(data["iteration"][sel])
    grid = np.full((len(tasks), len(iters)), np.nan)
    ti = np.searchsorted(tasks, data["task"][sel])
    ii = np.searchsorted(iters, data["iteration"][sel])
    grid[ti, ii] = data[column][sel]
    return iters, grid


def read_references(path: str | os.PathLike) -> dict[str, np.ndarray] | None:
    """Read a ``references.csv`` (None if it does not exist)."""
    import csv

    path = Path(path)
    if not path.exists():
        return None
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return None
    return {k: (np.array([r[k] for r in rows]) if k == "system" else
                np.array([float(r[k]) for r in rows])) for k in rows[0]}


def figure3(data: dict[str, np.ndarray], path: str | os.PathLike, *, dpi: int = 120,
            references: dict[str, np.ndarray] | None = None, column: str = "reward",
            title: str | None = None) -> Path:
    """Draw the Figure 3 panels from results columns (:func:`~proxreg_rl.experiment.read_results`).

    Each panel shows, per method, the mean over tasks of ``column`` (``reward``: the average
    reward per step; ``learner_reward``: the same with PNAC's penalty, what PNAC optimises) and a
    band of +/- one standard error of that mean over tasks; the unconstrained eNAC learner is
    dashed grey.  With ``references`` (:func:`read_references`) each panel also shows the mean
    over the panel's tasks of the zero-action, best-linear and best-in-K rewards.  A panel
    whose rewards span more than three orders of magnitude uses a symmetric-log y axis.  The
    format follows the suffix of ``path`` (png, pdf, svg).

    Returns
    -------
    pathlib.Path
        ``path``.

    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    present = set(data["system"])
    names = [s for s in systems_mod.NAMES if s in present]
    names += sorted(present - set(systems_mod.NAMES))
    methods = [m for m in METHODS if m in set(data["method"])]
    n = len(names)
    ncols = min(3, n)
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 3.5 * nrows), squeeze=False)
    n_tasks = 0
    for ax, name in zip(axes.flat, names, strict=False):
        lo, hi = np.inf, -np.inf
        for method in methods:
            got = _curves(data, name, method, column)
            if got is None:
                continue
            iters, grid = got
            n_tasks = max(n_tasks, grid.shape[0])
            mean = np.nanmean(grid, axis=0)
            se = (np.nanstd(grid, axis=0, ddof=1) / np.sqrt(grid.shape[0])
                  if grid.shape[0] > 1 else np.zeros_like(mean))
            ax.plot(iters, mean, color=_COLORS.get(method), lw=1.6,
                    ls=_STYLES.get(method, "-"), label=LABELS.get(method, method))
            ax.fill_between(iters, mean - se, mean + se, color=_COLORS.get(method), alpha=0.2,
                            lw=0)
            lo, hi = min(lo, np.nanmin(mean - se)), max(hi, np.nanmax(mean + se))
        if references is not None:
            sel = references["system"] == name
            tasks_here = np.unique(data["task"][data["system"] == name])
            sel &= np.isin(references["task"], tasks_here)
            if sel.any():
                for col, label, (color, ls) in REFERENCE_LINES:
                    v = float(np.mean(references[col][sel]))
                    ax.axhline(v, color=color, ls=ls, lw=1.1, label=label)
                    lo, hi = min(lo, v), max(hi, v)
        if np.isfinite(lo) and np.isfinite(hi) and lo < 0 and abs(lo) > 1e3 * max(abs(hi), 1e-12):
            ax.set_yscale("symlog", linthresh=max(abs(hi), 1e-3))
        ax.set_title(_TITLES.get(name, name), fontsize=11)
        ax.set_xlabel("iteration")
        ax.set_ylabel("average reward per step")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=min(len(labels), 4), frameon=False,
               bbox_to_anchor=(0.5, 1.0), fontsize=9)
    what = ("reward the learner optimises (PNAC: with its penalty)" if column == "learner_reward"
            else "average reward per step (no penalty)")
    fig.text(0.5, 0.005, f"{title + ': ' if title else ''}{what}; lines: mean over {n_tasks} "
             "tasks; shaded: ±1 standard error over tasks", ha="center", fontsize=9)
    top = 0.95 if len(labels) <= 4 else 0.91
    fig.tight_layout(rect=(0, 0.03, 1, top))
    return save_figure(fig, path, dpi=dpi)


def save_figure(fig, path: str | os.PathLike, *, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` atomically (format from the suffix, default PNG); close it.

    Missing parent folders are created; the figure is written to a hidden temporary file
    beside ``path`` and moved into place, so a reader never sees half a file.
    """
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = path.suffix.lower().lstrip(".") or "png"
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, dpi=dpi, format=fmt)
    plt.close(fig)
    os.replace(tmp, path)
    return path

