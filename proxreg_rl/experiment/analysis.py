"""Paired statistics over tasks: who is ahead, by how much, and is it more than noise.

Every comparison is **paired by task**: methods share each task's parameters, start and
constraint, so the per-task difference removes the task-to-task spread.  For a phase of the
run (``start``: the first 10 iterations; ``speed``: all iterations, the area under the learning
curve; ``end``: the last 100), each method's score on a task is its mean reward over the phase;
the table reports the mean over tasks of the difference, its standard error, and two-sided
p-values of the paired t-test and of the Wilcoxon signed-rank test (:mod:`scipy.stats`).

The seed's claim, "Mann and two-step outperform PNAC both in initial performance and learning
speed", is judged per system and per PNAC reward (``reward``, the task's; ``learner_reward``,
PNAC's own with the penalty): it *holds* when both Mann and two-step are ahead of PNAC in the
``start`` and ``speed`` phases with paired t-test p < 0.05, is *contradicted* when PNAC is
ahead in one of them with p < 0.05, and is *not shown* otherwise.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from proxreg_rl import systems as systems_mod

__all__ = ["PHASES", "compare", "gap_closed", "phase_scores", "verdict", "verdict_table"]

#: Phases: name -> (first iteration, last iteration) as a function of the run length.
PHASES = {"start": lambda n: (0, min(10, n)), "speed": lambda n: (0, n),
          "end": lambda n: (max(0, n - 100), n)}


def phase_scores(data: dict[str, np.ndarray], system: str, method: str, phase: str,
                 column: str = "reward") -> dict[int, float]:
    """Return each task's mean of ``column`` over ``phase`` for one system and method."""
    sel = (data["system"] == system) & (data["method"] == method)
    if not sel.any():
        return {}
    it = data["iteration"][sel]
    lo, hi = PHASES[phase](int(it.max()) + 1)
    keep = (it >= lo) & (it < hi)
    tasks = data["task"][sel][keep].astype(int)
    vals = data[column][sel][keep]
    return {int(t): float(vals[tasks == t].mean()) for t in np.unique(tasks)}


def compare(a: dict[int, float], b: dict[int, float]) -> dict[str, Any]:
    """Paired comparison of two per-task score dicts: ``a - b``."""
    from scipy import stats

    tasks = sorted(set(a) & set(b))
    d = np.array([a[t] - b[t] for t in tasks])
    n = len(d)
    out = {"n": n, "diff": float(d.mean()) if n else float("nan"),
           "se": float(d.std(ddof=1) / np.sqrt(n)) if n > 1 else float("nan"),
           "wins": int((d > 0).sum()), "t_p": float("nan"), "w_p": float("nan")}
    if n > 1 and np.any(d != 0):
        if np.ptp(d) <= 1e-12 * np.abs(d).max():
            out["t_p"] = 0.0  # the same nonzero difference on every task: |t| is infinite
        else:
            out["t_p"] = float(stats.ttest_rel([a[t] for t in tasks],
                                               [b[t] for t in tasks]).pvalue)
        try:
            out["w_p"] = float(stats.wilcoxon(d).pvalue)
        except ValueError:
            pass
    return out


def _systems(data) -> list[str]:
    present = set(data["system"])
    return [s for s in systems_mod.NAMES if s in present]


def verdict(data: dict[str, np.ndarray], alpha: float = 0.05) -> list[dict[str, Any]]:
    """Judge the seed's claim per system and PNAC reward (module docstring), with statistics."""
    rows = []
    for system in _systems(data):
        methods = set(data["method"][data["system"] == system])
        if not {"pnac"} <= methods or not ({"mann", "two_step"} & methods):
            continue
        for pnac_col in ("reward", "learner_reward"):
            row: dict[str, Any] = {"system": system, "pnac_reward": pnac_col}
            ahead, behind = True, False
            for phase in ("start", "speed", "end"):
                p = phase_scores(data, system, "pnac", phase, pnac_col)
                for m in ("mann", "two_step"):
                    if m not in methods:
                        continue
                    c = compare(phase_scores(data, system, m, phase), p)
                    row[f"{m}_{phase}"] = c
                    if phase != "end":
                        sig = c["t_p"] < alpha
                        ahead &= bool(sig and c["diff"] > 0)
                        behind |= bool(sig and c["diff"] < 0)
            row["claim"] = "holds" if ahead else ("contradicted" if behind else "not shown")
            rows.append(row)
    return rows


def gap_closed(data: dict[str, np.ndarray], refs: dict[str, np.ndarray] | None,
               system: str, method: str) -> dict[str, float] | None:
    """Fraction of the gap from the start reward to the best linear reward closed at the end.

    Per task ``(end - start) / (best_linear - start)`` with ``start`` the reference value of
    the start gain (``references.csv``) and ``end`` the mean over the last 100 iterations;
    mean and standard error over tasks.
    """
    if refs is None:
        return None
    end = phase_scores(data, system, method, "end")
    sel = refs["system"] == system
    vals = []
    for t, e in end.items():
        i = np.flatnonzero(sel & (refs["task"] == t))
        if len(i):
            s0, best = refs["start"][i[0]], refs["best_linear"][i[0]]
            if best > s0:
                vals.append((e - s0) / (best - s0))
    if not vals:
        return None
    v = np.array(vals)
    return {"mean": float(v.mean()),
            "se": float(v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else float("nan"),
            "n": len(v)}


def _fmt(c: dict[str, Any]) -> str:
    return f"{c['diff']:+.3g}±{c['se']:.2g} (p={c['t_p']:.2g}, {c['wins']}/{c['n']})"


def verdict_table(data: dict[str, np.ndarray], refs: dict[str, np.ndarray] | None = None) -> str:
    """Format :func:`verdict` (and the gaps closed, with references) as text."""
    lines = ["Seed's claim (Mann and two-step beat PNAC in initial performance and learning "
             "speed), paired over tasks:",
             f"{'system':<19}{'PNAC reward':<15}{'Mann-PNAC start':<31}{'Mann-PNAC speed':<31}"
             f"{'2step-PNAC start':<31}{'2step-PNAC speed':<31}claim"]
    for r in verdict(data):
        cells = [_fmt(r[k]) if k in r else "-" for k in
                 ("mann_start", "mann_speed", "two_step_start", "two_step_speed")]
        lines.append(f"{r['system']:<19}{r['pnac_reward']:<15}" +
                     "".join(f"{c:<31}" for c in cells) + r["claim"])
    lines.append("start: first 10 iterations; speed: mean over all iterations (area under the "
                 "curve); diff ± s.e. over tasks (paired t-test p, tasks where the first is "
                 "ahead)")
    if refs is not None:
        lines.append("")
        lines.append("Gap closed (end - start) / (best linear - start), mean ± s.e. over tasks:")
        for system in _systems(data):
            parts = []
            for m in ("mann", "two_step", "pnac", "enac"):
                g = gap_closed(data, refs, system, m)
                if g is not None:
                    parts.append(f"{m} {g['mean']:.2f}±{g['se']:.2f}")
            if parts:
                lines.append(f"  {system:<19}" + ", ".join(parts))
    return "\n".join(lines)


def _mean_se(v: np.ndarray) -> str:
    v = np.asarray(v, dtype=float)
    se = v.std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else float("nan")
    return f"{v.mean():.4g} ± {se:.2g}"


def markdown_report(data: dict[str, np.ndarray], refs: dict[str, np.ndarray] | None = None
                    ) -> str:
    """Return Markdown tables of a results CSV: per method, references, verdict.

    Per system and method: mean reward per step over the first 10 and the last 100
    iterations (mean ± s.e. over tasks), fraction of iterations in K, fraction of updates whose
    step left K (the constraint binding), fraction safeguarded, clipped or terminated
    (trajectory, step) pairs per iteration over the last 100 iterations, and the gap closed.
    """
    out = ["| system | method | first 10 iterations | last 100 iterations | in K | step left K "
           "| safeguarded | clipped / ended steps per iteration, last 100 | gap closed |",
           "|---|---|---|---|---|---|---|---|---|"]
    for system in _systems(data):
        for m in ("mann", "two_step", "pnac", "enac"):
            sel = (data["system"] == system) & (data["method"] == m)
            if not sel.any():
                continue
            start = np.array(list(phase_scores(data, system, m, "start").values()))
            end = np.array(list(phase_scores(data, system, m, "end").values()))
            it = data["iteration"][sel]
            last = it >= it.max() - 99
            g = gap_closed(data, refs, system, m)
            gap = f"{g['mean']:.2f} ± {g['se']:.2f}" if g else "-"
            out.append(
                f"| {system} | {m} | {_mean_se(start)} | {_mean_se(end)} | "
                f"{data['in_set'][sel].mean():.3f} | {data['projected'][sel].mean():.3f} | "
                f"{data['safeguarded'][sel].mean():.3f} | "
                f"{data['n_clipped'][sel][last].mean():.3g} | {gap} |")
    if refs is not None:
        out += ["", "| system | zero action | start θ₀ | start projected onto K | LQR | "
                "best linear | best in K | best in K / best linear | LQR gain in K |",
                "|---|---|---|---|---|---|---|---|---|"]
        for system in _systems(data):
            sel = refs["system"] == system
            if not sel.any():
                continue
            r = {c: refs[c][sel] for c in refs if c != "system"}
            ratio = np.mean(r["best_in_k"]) / np.mean(r["best_linear"])
            out.append(f"| {system} | " + " | ".join(
                f"{np.mean(r[c]):.4g}" for c in ("zero", "start", "start_in_k", "lqr",
                                                  "best_linear", "best_in_k"))
                + f" | {ratio:.3f} | {int(np.sum(r['lqr_in_k']))}/{int(sel.sum())} |")
    out += ["", "| system | PNAC reward | Mann − PNAC, start | Mann − PNAC, speed | "
            "two-step − PNAC, start | two-step − PNAC, speed | claim |",
            "|---|---|---|---|---|---|---|"]
    for r in verdict(data):
        cells = [_fmt(r[k]) if k in r else "-" for k in
                 ("mann_start", "mann_speed", "two_step_start", "two_step_speed")]
        label = "with penalty" if r["pnac_reward"] == "learner_reward" else "without penalty"
        out.append(f"| {r['system']} | {label} | " + " | ".join(cells) + f" | {r['claim']} |")
    return "\n".join(out)
