"""CPU seconds of the ``paper`` protocol: this checkout against a baseline revision, same run.

    python benchmarks/protocol_speed.py [--baseline REV] [--iterations 20] [--systems LIST]

For each system, a representative subset of the full protocol is run in a fresh process:
every method x every task for ``--iterations`` iterations (the full run has 1000), plus the
task references.  The same subset is run by the code of ``--baseline`` (a git revision of this
repository, unpacked with ``git archive`` into a temporary folder) and by this checkout,
alternately, so both see the same machine load.  Reported: CPU seconds (user + system) of each
process, their ratio, and the full protocol extrapolated from them (iterations scaled to
1000; references once), serial and ideally split over two cores.  The machine load
(``os.getloadavg``) is printed with every line: on a shared machine wall time means little,
CPU seconds of the process are what the code costs.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SYSTEMS = ("spring_mass", "double_spring_mass", "cartpole", "double_pendulum", "bicycle", "arm")

CHILD = r"""
import resource, sys, time
from proxreg_rl.experiment.config import RunKey, resolve
from proxreg_rl.experiment.references import task_references
from proxreg_rl.experiment.runs import run_batch

system, iterations = sys.argv[1], int(sys.argv[2])
p = resolve("paper", overrides={"iterations": iterations})

def cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime

keys = [RunKey(system, m, t) for m in p.methods for t in range(p.tasks)]
c0 = cpu()
task_references(p, system, range(p.tasks))
c1 = cpu()
run_batch(p.replace(iterations=1), keys)  # the per-run setup and one iteration
c2 = cpu()
run_batch(p, keys)
c3 = cpu()
print(c1 - c0, c2 - c1, c3 - c2)
"""


def unpack(rev: str, into: Path) -> Path:
    """Write the tree of ``rev`` into ``into`` (``git archive``) and return it."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev],
                          check=True, capture_output=True).stdout
    tar = into / "src.tar"
    tar.write_bytes(data)
    with tarfile.open(tar) as fh:
        fh.extractall(into, filter="data")
    return into


def measure(code: Path, system: str, iterations: int) -> tuple[float, float]:
    """Return CPU seconds of ``code``: (references, the runs extrapolated to 1000 iterations).

    The runs are timed at 1 and at ``iterations`` iterations; the difference gives the cost
    per iteration, the rest the per-run setup (task draw, LQR gains, pilot rate).
    """
    env = dict(os.environ, PYTHONPATH=str(code))
    out = subprocess.run([sys.executable, "-c", CHILD, system, str(iterations)], env=env,
                         check=True, capture_output=True, text=True, cwd=code).stdout
    refs, one, many = (float(v) for v in out.split())
    per_iteration = (many - one) / (iterations - 1)
    return refs, one - per_iteration + 1000 * per_iteration


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="50b84bc",
                    help="git revision to compare with (default: before the rollout and "
                         "projection-lookup optimisations)")
    ap.add_argument("--iterations", type=int, default=20, help="at least 2")
    ap.add_argument("--systems", default=",".join(SYSTEMS))
    args = ap.parse_args()
    names = args.systems.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        base = unpack(args.baseline, Path(tmp))
        print(f"paper preset, every method x 10 tasks, {args.iterations} iterations per run, "
              f"+ references; CPU seconds per process, runs extrapolated to 1000 "
              f"iterations; baseline {args.baseline}")
        print(f"{'system':<20}{'base refs':>10}{'base runs':>10}{'new refs':>10}"
              f"{'new runs':>10}{'runs ratio':>11}   load (1/5/15 min)")
        tot = {"base": [0.0, 0.0], "new": [0.0, 0.0]}
        for name in names:
            b = measure(base, name, args.iterations)
            n = measure(ROOT, name, args.iterations)
            for key, v in (("base", b), ("new", n)):
                tot[key][0] += v[0]
                tot[key][1] += v[1]
            load = " ".join(f"{x:.1f}" for x in os.getloadavg())
            print(f"{name:<20}{b[0]:>10.2f}{b[1]:>10.2f}{n[0]:>10.2f}{n[1]:>10.2f}"
                  f"{b[1] / n[1]:>10.2f}x   {load}")
        for key in ("base", "new"):
            refs, runs = tot[key]
            full = refs + runs
            print(f"{key:>4}: full protocol extrapolated {full:.0f} CPU s "
                  f"(runs {runs:.0f} + references {refs:.0f}); "
                  f"{full / 2:.0f} s on two idle cores")
        print(f"runs ratio baseline / new: {tot['base'][1] / tot['new'][1]:.2f}x; "
              f"children CPU {sum(resource.getrusage(resource.RUSAGE_CHILDREN)[:2]):.0f} s")


if __name__ == "__main__":
    main()
