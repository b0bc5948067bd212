"""Cold start of the README tour set: fresh processes, whole wall time and its parts.

Each run is a fresh interpreter that imports numpy, imports proxreg, builds the tour set (a 2-D
box minus two overlapping balls) and projects one point, then once more (warm). Timed:

- ``wall``: launch to exit of the process, measured by the parent (interpreter start-up,
  ``site`` and its ``.pth`` files, every import, the call, shut-down);
- inside the process: ``import numpy``, ``import proxreg``, building the set, the first call,
  the second call;
- the same interpreter's ``python -c pass`` and ``python -c "import numpy"`` walls, so that
  proxreg's own share can be read off: ``wall(tour) - wall(import numpy)`` (medians, and
  minima, subtracted).

``--python EXE`` (repeatable) measures another interpreter, e.g. a fresh venv with proxreg
installed from a wheel (no editable-install finder in ``site``); without it the current
interpreter with this checkout first on ``PYTHONPATH``. Bytecode: an installed package has its
``.pyc`` files; for the checkout they are compiled once beforehand into a private cache
(``PYTHONPYCACHEPREFIX``, as ``families.tour_timings`` does). Report ``uptime`` with the output:
on a loaded machine every figure moves (medians and minima are printed).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
_NEUTRAL = tempfile.gettempdir()
"""The children's working directory: ``python -c`` puts it first on ``sys.path``, so a checkout
as working directory would shadow the interpreter's installed proxreg."""

TOUR = """
import time
_clock = time.{clock}
t0 = _clock()
import numpy
t1 = _clock()
import proxreg
t2 = _clock()
K = proxreg.Box([-2, -2], [2, 2]) - (proxreg.Ball([-0.5, 0], 0.9) | proxreg.Ball([0.6, 0.2], 0.8))
t3 = _clock()
r = proxreg.project(K, [0.1, 0.1])
t4 = _clock()
r2 = proxreg.project(K, [0.1, 0.1])
t5 = _clock()
assert r.success and r2.success
import sys
where = proxreg.__file__
heavy = sorted(m for m in sys.modules if m.split(".")[0] in (
    "scipy", "cvxpy", "qpsolvers", "daqp", "clarabel", "osqp", "torch", "quadprog"))

print(t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, ",".join(heavy) or "-", where)
"""


def _wall(cmd, env, runs):
    out = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(cmd, env=env, check=True, capture_output=True, cwd=_NEUTRAL)
        out.append(time.perf_counter() - t0)
    return out


def measure(python: str, env: dict, runs: int, clock: str = "perf_counter") -> dict:
    """Walls and in-process parts of ``runs`` fresh processes of ``python``."""
    tour = TOUR.replace("{clock}", clock)
    subprocess.run([python, "-c", tour], env=env, check=True, capture_output=True,
                   cwd=_NEUTRAL)  # warm caches
    parts, walls = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        p = subprocess.run([python, "-c", tour], env=env, check=True, capture_output=True,
                           text=True, cwd=_NEUTRAL)
        walls.append(time.perf_counter() - t0)
        f = p.stdout.split()
        parts.append([float(v) for v in f[:5]] + f[5:7])
    return {"wall": walls, "pass": _wall([python, "-c", "pass"], env, runs),
            "numpy": _wall([python, "-c", "import numpy"], env, runs),
            "parts": parts}


def _ms(v):
    return f"{statistics.median(v) * 1e3:.1f} ({min(v) * 1e3:.1f})"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python", action="append", default=[],
                    help="another interpreter to measure (e.g. a venv with a wheel install)")
    ap.add_argument("--runs", type=int, default=15)
    ap.add_argument("--cpu", action="store_true",
                    help="in-process parts in CPU time (time.process_time; walls stay walls)")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as cache:
        env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
        env["PYTHONPYCACHEPREFIX"] = cache
        env["PYTHONPATH"] = os.pathsep.join([os.path.dirname(HERE)] + [
            p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])
        targets = [(f"{sys.executable} + this checkout", sys.executable, env)]
        clean = {k: v for k, v in os.environ.items()
                 if k not in ("PYTHONPATH", "PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")}
        targets += [(exe, exe, clean) for exe in a.python]
        print(f"load: {os.getloadavg()}; {a.runs} runs each; median (min) in ms; in-process "
              f"parts in {'CPU' if a.cpu else 'wall'} time")
        print("| interpreter | wall: tour | wall: -c pass | wall: import numpy | tour − numpy "
              "| in-process: numpy | import proxreg | set | first call | second call | "
              "heavy modules |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        for name, exe, e in targets:
            m = measure(exe, e, a.runs, "process_time" if a.cpu else "perf_counter")
            cols = list(zip(*[p[:5] for p in m["parts"]], strict=True))
            own = (f"{(statistics.median(m['wall']) - statistics.median(m['numpy'])) * 1e3:.1f}"
                   f" ({(min(m['wall']) - min(m['numpy'])) * 1e3:.1f})")
            print(f"| {name} | {_ms(m['wall'])} | {_ms(m['pass'])} | {_ms(m['numpy'])} | "
                  f"{own} | " + " | ".join(_ms(c) for c in cols)
                  + f" | {m['parts'][0][5]} |", flush=True)
            print(f"  (proxreg imported from {m['parts'][0][6]})")
    print(f"load: {os.getloadavg()}")


if __name__ == "__main__":
    main()
