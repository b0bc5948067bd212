"""Figure 3 of the seed: average reward per iteration, one panel per system, one line per method."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from proxreg_rl import systems as systems_mod
from proxreg_rl.learners import METHODS

__all__ = ["LABELS", "figure3"]

#: Display names of the methods.
LABELS = {"mann": "Mann iteration", "two_step": "Two-step iteration", "pnac": "PNAC"}
_COLORS = {"mann": "tab:blue", "two_step": "tab:green", "pnac": "tab:red"}
_TITLES = {"spring_mass": "Simple mass (SM)", "double_spring_mass": "Double mass (DM)",
           "cartpole": "Cart-pole (CP)", "double_pendulum": "Double inverted pendulum (DIP)",
           "bicycle": "Bicycle (BK)", "arm": "Robotic arm (RA)"}


def _curves(data: dict[str, np.ndarray], system: str, method: str):
    sel = (data["system"] == system) & (data["method"] == method)
    if not sel.any():
        return None
    tasks = np.unique(data["task"][sel])
    iters = np.unique(data["iteration"][sel])
    grid = np.full((len(tasks), len(iters)), np.nan)
    ti = np.searchsorted(tasks, data["task"][sel])
    ii = np.searchsorted(iters, data["iteration"][sel])
    grid[ti, ii] = data["reward"][sel]
    return iters, grid


def figure3(data: dict[str, np.ndarray], path: str | os.PathLike, *, dpi: int = 120) -> Path:
    """Draw the Figure 3 panels from results columns (:func:`~proxreg_rl.experiment.read_results`).

    Each panel shows, per method, the mean over tasks of the average reward per step and a
    band of +/- one standard error of that mean over tasks.  A panel whose rewards span more
    than three orders of magnitude uses a symmetric-log y axis.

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
            got = _curves(data, name, method)
            if got is None:
                continue
            iters, grid = got
            n_tasks = max(n_tasks, grid.shape[0])
            mean = np.nanmean(grid, axis=0)
            se = (np.nanstd(grid, axis=0, ddof=1) / np.sqrt(grid.shape[0])
                  if grid.shape[0] > 1 else np.zeros_like(mean))
            ax.plot(iters, mean, color=_COLORS.get(method), lw=1.6,
                    label=LABELS.get(method, method))
            ax.fill_between(iters, mean - se, mean + se, color=_COLORS.get(method), alpha=0.2,
                            lw=0)
            lo, hi = min(lo, np.nanmin(mean - se)), max(hi, np.nanmax(mean + se))
        if np.isfinite(lo) and np.isfinite(hi) and lo < 0 and abs(lo) > 1e3 * max(abs(hi), 1e-12):
            ax.set_yscale("symlog", linthresh=max(abs(hi), 1e-3))
        ax.set_title(_TITLES.get(name, name), fontsize=11)
        ax.set_xlabel("iteration")
        ax.set_ylabel("average reward per step")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper center", ncol=len(methods), frameon=False,
               bbox_to_anchor=(0.5, 1.0))
    fig.text(0.5, 0.005, f"lines: mean over {n_tasks} tasks; shaded: ±1 standard error over tasks",
             ha="center", fontsize=9)
    fig.tight_layout(rect=(0, 0.03, 1, 0.95))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmt = path.suffix.lower().lstrip(".") or "png"
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, dpi=dpi, format=fmt)
    plt.close(fig)
    os.replace(tmp, path)
    return path

