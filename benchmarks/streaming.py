"""Streaming projection and CLI start-up, against baselines from the same run.

    python benchmarks/streaming.py [--rows 1000000] [--repeat 5]

Prints, for a closed-form set (a union of two boxes and a ball):
- rows/s of ``project_batch`` on the whole array (the baseline), of ``iter_project`` over a
  ``.npy`` file (chunked, no output) and of ``project_file`` to CSV, with the ratio to the
  baseline;
- the wall time of ``proxreg --version``, ``--help`` and ``info`` against ``python -c pass``
  (median of ``--repeat`` runs).
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import proxreg  # noqa: E402


def wall(cmd, repeat, env):
    times = []
    for _ in range(repeat + 1):  # the first run warms the file cache, not counted
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, env=env, cwd=tempfile.gettempdir())
        times.append(time.perf_counter() - t0)
    return statistics.median(times[1:])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}, {args.rows} rows")
    U = proxreg.Box([0, 0], [1, 1]) | proxreg.Box([3, 0], [4, 2]) | proxreg.Ball([-2, 2], 1)
    X = np.random.default_rng(0).uniform(-4, 6, size=(args.rows, 2))
    with tempfile.TemporaryDirectory() as tmp:
        np.save(Path(tmp) / "X.npy", X)
        t0 = time.perf_counter()
        proxreg.project_batch(U, X)
        base = time.perf_counter() - t0
        t0 = time.perf_counter()
        n = sum(len(b) for b in proxreg.iter_project(U, Path(tmp) / "X.npy"))
        it = time.perf_counter() - t0
        assert n == args.rows
        t0 = time.perf_counter()
        proxreg.project_file(U, Path(tmp) / "X.npy", Path(tmp) / "Y.csv")
        pf = time.perf_counter() - t0
        print(f"{'path':40s} {'rows/s':>12s} {'time / batch':>12s}")
        for name, t in [("project_batch, whole array (baseline)", base),
                        ("iter_project over .npy chunks", it),
                        ("project_file .npy -> CSV", pf)]:
            print(f"{name:40s} {args.rows / t:12.0f} {t / base:12.2f}")
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        S = str(ROOT / "examples" / "sets" / "box_minus_two_balls.json")
        ref = wall([sys.executable, "-c", "pass"], args.repeat, env)
        print(f"\n{'command':40s} {'median s':>10s} {'minus python -c pass':>22s}")
        print(f"{'python -c pass (baseline)':40s} {ref:10.3f} {0:22.3f}")
        for label, extra in [("proxreg --version", ["--version"]), ("proxreg --help", ["--help"]),
                             ("proxreg info --set ...", ["info", "--set", S])]:
            t = wall([sys.executable, "-m", "proxreg", *extra], args.repeat, env)
            print(f"{label:40s} {t:10.3f} {t - ref:22.3f}")


if __name__ == "__main__":
    main()
