"""Time one small sweep serial, through joblib (loky) and on a Dask LocalCluster, in one run.

    python benchmarks/sweep.py [--settings 2] [--iterations 30] [--tasks 4] [--trajectories 20]
                               [--jobs 2] [--workers 4]

The sweep: ``--settings`` step sizes x 6 systems x 3 methods x ``--tasks`` tasks x one seed,
``--iterations`` iterations of ``--trajectories`` episodes of 150 steps.  Each executor writes
its own store in a temporary folder; the wall time of :func:`run_sweep` is printed with its
ratio to the serial one, and the ``results.csv`` files are checked to be byte-equal.

* ``serial``: one unit per (setting, seed, system), all its runs in one batched rollout;
* ``serial, 1 run/unit``: one run per unit (what Dask submits), the baseline of Dask's unit;
* ``loky``: joblib processes, ``--jobs`` at once, units as ``serial``;
* ``dask``: :class:`DaskExecutor` on a LocalCluster of ``--workers`` single-threaded worker
  processes, one future per run; the cluster's start-up is timed separately;
* ``dask, batched``: the same cluster, one future per (setting, seed, system) as ``serial``.

The load of the machine (``os.getloadavg``) is printed before and after: on a shared machine
the ratios, measured in the same run, are the figures to compare.
"""

from __future__ import annotations

import argparse
import logging
import os
import tempfile
import time
from pathlib import Path

from proxreg_rl import systems
from proxreg_rl.experiment.dask_executor import DaskExecutor
from proxreg_rl.experiment.sweep import parse_sweep, run_sweep


def _load() -> str:
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg()) + \
        f" ({os.cpu_count()} cores)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--settings", type=int, default=2)
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--tasks", type=int, default=4)
    ap.add_argument("--trajectories", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--workers", type=int, default=4)
    args = ap.parse_args()
    steps = [round(0.05 * (i + 1), 4) for i in range(args.settings)]
    sweep = parse_sweep({
        "seeds": [0],
        "base": {"systems": list(systems.NAMES), "tasks": args.tasks,
                 "iterations": args.iterations, "trajectories": args.trajectories},
        "grid": {"step_size": steps}})
    n = len(sweep.runs())
    print(f"sweep: {len(sweep.settings)} settings x 6 systems x 3 methods x {args.tasks} tasks "
          f"= {n} runs x {args.iterations} iterations x {args.trajectories} trajectories x 150 "
          "steps")
    print(f"before: {_load()}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        def timed(label, **kw):
            t0 = time.perf_counter()
            path = run_sweep(sweep, Path(tmp) / label.replace(" ", "_").replace("/", "_"),
                             progress=False, figure=False, **kw)
            rows.append((label, time.perf_counter() - t0, path.read_bytes()))

        timed("serial", executor="serial")
        timed("serial 1 run/unit", executor="serial", runs_per_unit=1)
        timed(f"loky {args.jobs} jobs", executor="loky", jobs=args.jobs)
        t0 = time.perf_counter()
        with DaskExecutor(args.workers, scheduler="local") as cluster:
            cluster.client.wait_for_workers(args.workers)
            startup = time.perf_counter() - t0
            logging.getLogger("distributed").setLevel(logging.ERROR)
            timed(f"dask {args.workers} workers", executor=DaskExecutor(client=cluster.client))
            timed(f"dask {args.workers} w, batched", executor=DaskExecutor(client=cluster.client),
                  runs_per_unit=10**6)
    base = rows[0][1]
    print(f"{'executor':<24}{'wall s':>9}{'vs serial':>11}{'runs/s':>9}  results.csv")
    for label, sec, data in rows:
        same = "same bytes" if data == rows[0][2] else "DIFFERENT"
        print(f"{label:<24}{sec:>9.2f}{base / sec:>10.2f}x{n / sec:>9.2f}  {same}")
    print(f"dask LocalCluster start-up ({args.workers} worker processes): {startup:.2f} s "
          "(not in the dask row)")
    print(f"after:  {_load()}")


if __name__ == "__main__":
    main()
