"""Sensitivity of the verdict to the protocol choices, on all six systems, in a few minutes.

    python benchmarks/sensitivity.py [--tasks 5] [--iterations 150] [--trajectories 25] [--jobs 2]

Each setting changes one choice of the ``paper`` preset (step rule and size, gamma, k scale,
start gains, safeguard) and runs Mann, two-step and PNAC on every system with fewer tasks,
iterations and episodes than the full protocol.  For each setting and system it prints, paired
over tasks (:mod:`proxreg_rl.experiment.analysis`): Mann - PNAC and two-step - PNAC at the
start (first 10 iterations) and at the end (last 30 iterations), mean ± standard error over
tasks with the paired t-test p-value, and the verdict on the seed's claim for both PNAC rewards
(without / with its penalty).  Results are those of ``proxreg-rl reproduce`` with the same
settings (the same ``run_batch``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from proxreg_rl import systems
from proxreg_rl.experiment import RunKey, resolve, run_batch
from proxreg_rl.experiment.analysis import compare, phase_scores, verdict

#: name -> overrides of the paper preset.
SETTINGS = {
    "paper": {},
    "step kl eps=0.01": {"step": "kl", "rate": "fixed", "step_size": 0.01},
    "step raw eps=0.02": {"step_size": 0.02},
    "step unit 0.1 (legacy)": {"step": "unit", "rate": "fixed", "step_size": 0.1},
    "gamma 0.9": {"gamma": 0.9},
    "k scale 0.5": {"k_scale": 0.5},
    "start gains U(0, 1)": {"gains": "uniform"},
    "no safeguard": {"safeguard": False},
}


def _unit(args):
    label, name, overrides, tasks, iterations, trajectories = args
    p = resolve("paper", overrides={**overrides, "systems": name, "tasks": tasks,
                                    "iterations": iterations, "trajectories": trajectories,
                                    "methods": "mann,two_step,pnac"})
    t0 = time.perf_counter()
    res = run_batch(p, [RunKey(name, m, t) for m in p.methods for t in range(tasks)])
    return label, name, res, time.perf_counter() - t0


def _data(results):
    cols = {c: [] for c in ("system", "method", "task", "iteration", "reward", "learner_reward",
                            "safeguarded")}
    for r in results:
        n = len(r.metrics["reward"])
        cols["system"] += [r.key.system] * n
        cols["method"] += [r.key.method] * n
        cols["task"] += [r.key.task] * n
        cols["iteration"] += list(range(n))
        for c in ("reward", "learner_reward", "safeguarded"):
            cols[c] += list(r.metrics[c])
    return {k: np.array(v) if k in ("system", "method") else np.array(v, float)
            for k, v in cols.items()}


def _cell(data, system, method, phase):
    c = compare(phase_scores(data, system, method, phase),
                phase_scores(data, system, "pnac", phase))
    return f"{c['diff']:+.3g}±{c['se']:.2g} p={c['t_p']:.2g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=5)
    ap.add_argument("--iterations", type=int, default=150)
    ap.add_argument("--trajectories", type=int, default=25)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--systems", default=",".join(systems.NAMES))
    ap.add_argument("--settings", default="|".join(SETTINGS), help="|-separated names")
    args = ap.parse_args()
    names = args.systems.split(",")
    labels = args.settings.split("|")
    units = [(lab, n, SETTINGS[lab], args.tasks, args.iterations, args.trajectories)
             for lab in labels for n in names]
    import joblib

    t0 = time.perf_counter()
    out = joblib.Parallel(n_jobs=args.jobs)(joblib.delayed(_unit)(u) for u in units)
    wall = time.perf_counter() - t0
    by = {(lab, n): res for lab, n, res, _ in out}
    # the end phase of analysis is the last 100 iterations; here: the last 30
    from proxreg_rl.experiment import analysis

    analysis.PHASES["end"] = lambda n: (max(0, n - 30), n)
    print(f"{args.tasks} tasks x {args.iterations} iterations x {args.trajectories} episodes "
          f"per setting and system; {len(units)} units in {wall:.0f} s with {args.jobs} jobs")
    head = (f"{'setting':<24}{'system':<20}{'Mann-PNAC start':<26}{'Mann-PNAC end':<26}"
            f"{'2step-PNAC start':<26}{'2step-PNAC end':<26}{'claim (r / r+pen)':<28}"
            "safeguard")
    print(head)
    print("-" * len(head))
    for lab in labels:
        for n in names:
            data = _data(by[(lab, n)])
            v = {r["pnac_reward"]: r["claim"] for r in verdict(data)}
            sel = data["method"] != "pnac"
            guard = data["safeguarded"][sel].mean()
            print(f"{lab:<24}{n:<20}"
                  + "".join(f"{_cell(data, n, m, ph):<26}" for m in ("mann", "two_step")
                            for ph in ("start", "end"))
                  + f"{v.get('reward', '-') + ' / ' + v.get('learner_reward', '-'):<28}"
                  + f"{guard:.3f}")
    print("start: first 10 iterations, end: last 30; diff ± s.e. over tasks, paired t-test p; "
          "claim: Mann and two-step ahead of PNAC at the start and over the run (p < 0.05), "
          "judged with PNAC's reward without / with its penalty; safeguard: fraction of Mann / "
          "two-step iterations whose combination was re-projected")


if __name__ == "__main__":
    main()
