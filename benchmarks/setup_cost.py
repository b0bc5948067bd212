"""Set-up cost of large sets against the number of leaves: time and peak memory per leaf.

The set is ``families.thousand_leaves`` (a 50-D box minus 3/5 balls and 2/5 boxes, as in
``benchmarks/projection.py``'s 1 000-leaf case) at 125 … 2 000 leaves. Per size, in a fresh
process each (so that nothing is cached and the peaks do not mix):

Times are the child's CPU time (``time.process_time``; ``--wall`` for wall-clock), each the
least of ``--repeats`` processes.

- ``build``: constructing the set (``families.thousand_leaves``);
- ``compile``: ``compile_set(K)`` and its root problem (what ``projection.py`` reports);
- ``first``: the first ``proxreg.project`` on a fresh set (compile, frame, membership, search:
  everything a user pays), ``again``: the second call (the search alone), and ``set-up`` =
  first - again;
- ``peak``: ``tracemalloc``'s peak during the first call on a fresh set (a separate process:
  tracing slows Python down, so the times are taken without it).

``--baseline DIR`` runs the same measurements with the proxreg of another checkout (e.g. a
``git worktree`` of the previous release) in the same run and prints both, with the ratios.
Report ``uptime`` with it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))

_CHILD = r"""
import json, sys, time, tracemalloc
import numpy as np
sys.path.insert(0, {here!r})
import proxreg as pr
from families import thousand_leaves
from proxreg.engine.tree import compile_set

leaves, what = {leaves}, {what!r}
_clock = time.process_time if {cpu!r} else time.perf_counter
t0 = _clock()
K, hs, bs = thousand_leaves(np.random.default_rng(leaves), 50, (leaves * 3) // 5,
                            leaves - 1 - (leaves * 3) // 5)
out = {{"build": _clock() - t0}}
x = hs[0].center + 0.1
if what == "compile":
    t0 = _clock()
    cp = compile_set(K)
    cp.problem()
    out["compile"] = _clock() - t0
    t0 = _clock()
    r = pr.project(K, x)
    out["first_after_compile"] = _clock() - t0
elif what == "first":
    t0 = _clock()
    r = pr.project(K, x)
    out["first"] = _clock() - t0
    t0 = _clock()
    r = pr.project(K, x)
    out["again"] = _clock() - t0
    out["status"], out["nodes"] = r.status.value, r.nodes
else:
    tracemalloc.start()
    r = pr.project(K, x)
    out["peak"] = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
print(json.dumps(out))
"""


def measure(root: str, leaves: int, cpu: bool = True, repeats: int = 1) -> dict:
    """Run the three fresh-process measurements with the proxreg at ``root`` (each time the
    least of ``repeats`` processes: the run least disturbed by the rest of the machine)."""
    env = dict(os.environ, PYTHONPATH=root)
    out: dict = {}
    for what in ("compile", "first", "peak"):
        code = _CHILD.format(here=HERE, leaves=leaves, what=what, cpu=cpu)
        for _ in range(repeats):
            # cwd = root: ``python -c`` puts the working directory first on sys.path
            p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                               text=True, check=True, cwd=root)
            for k, v in json.loads(p.stdout.strip().splitlines()[-1]).items():
                if k == "build" and what != "first":
                    continue
                out[k] = min(out[k], v) if isinstance(v, float) and k in out else v
    return out


def _row(name, leaves, m):
    setup = m["first"] - m["again"]
    return (f"| {name} | {leaves} | {m['build'] * 1e3:.0f} ms | {m['compile'] * 1e3:.0f} ms | "
            f"{m['compile'] / leaves * 1e6:.0f} µs | {m['first'] * 1e3:.0f} ms | "
            f"{m['first_after_compile'] * 1e3:.0f} ms | {m['again'] * 1e3:.0f} ms | "
            f"{setup / leaves * 1e6:.0f} µs | {m['peak'] / 1e6:.1f} MB | "
            f"{m['peak'] / leaves / 1e3:.1f} kB | {m['status']} {m['nodes']} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--leaves", type=int, nargs="+", default=[125, 250, 500, 1000, 2000])
    ap.add_argument("--baseline", metavar="DIR", help="another checkout's root, measured too")
    ap.add_argument("--repeats", type=int, default=3, help="processes per measurement (least)")
    ap.add_argument("--wall", action="store_true",
                    help="wall-clock times (default: the process's CPU time, less sensitive to "
                         "other processes on a loaded machine)")
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args(argv)
    roots = [("this", os.path.dirname(HERE))]
    if a.baseline:
        roots.insert(0, ("baseline", os.path.abspath(a.baseline)))
    res = {name: {} for name, _ in roots}
    print(f"load: {os.getloadavg()}; times: {'wall' if a.wall else 'CPU (process_time)'}")
    print("| tree | leaves | build the set | compile | per leaf | first call | "
          "first after compile | again | set-up per leaf | peak (first call) | peak per leaf "
          "| answer |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for leaves in a.leaves:
        for name, root in roots:
            m = res[name][leaves] = measure(root, leaves, not a.wall, a.repeats)
            print(_row(name, leaves, m), flush=True)
    if a.baseline:
        print("\nratios baseline / this (compile, set-up of the first call, peak):")
        for leaves in a.leaves:
            b, t = res["baseline"][leaves], res["this"][leaves]
            print(f"  {leaves:5d} leaves: build {b['build'] / t['build']:.2f}×, "
                  f"compile {b['compile'] / t['compile']:.2f}×, set-up "
                  f"{(b['first'] - b['again']) / (t['first'] - t['again']):.2f}×, peak "
                  f"{b['peak'] / t['peak']:.2f}×")
    for name, _ in roots:
        ls = a.leaves
        if len(ls) > 1:
            m0, m1 = res[name][ls[0]], res[name][ls[-1]]
            k = ls[-1] / ls[0]
            print(f"{name}: {ls[0]} → {ls[-1]} leaves ({k:.0f}×): compile "
                  f"{m1['compile'] / m0['compile']:.1f}×, set-up "
                  f"{(m1['first'] - m1['again']) / (m0['first'] - m0['again']):.1f}×, peak "
                  f"{m1['peak'] / m0['peak']:.1f}×")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    print(f"load: {os.getloadavg()}")


if __name__ == "__main__":
    main()
