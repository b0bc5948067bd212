"""The general engine's cost per node, and the families only it answers, against SCIP.

Usage::

    python benchmarks/engine_nodes.py            # about two minutes
    python benchmarks/engine_nodes.py --quick    # fewer cases
    python benchmarks/engine_nodes.py --quick --no-scip --baseline /tmp/main
        # and every case with the proxreg of another checkout (e.g. ``git worktree add
        # /tmp/main main``), case by case in the same run

With ``--baseline DIR`` a second interpreter imports ``proxreg`` from ``DIR`` and times each case
right after this one does (same cases, same repeats, alternating), and the table gains the
baseline's median time, its µs per node (QP + rest) and the node counts of both.

For each family (generated with fixed seeds) it prints proxreg's median and worst time (median of
``--repeats`` warm calls per case), SCIP's on the same cases in the same run (``tests/oracle.py``,
same relative gap), their ratio, how many answers are certified and agree with SCIP, and the cost
per node split into the time inside the QP backends and everything else. It also times the tour
set (a 2-D box minus two overlapping balls) cold, in a fresh interpreter including the import of
proxreg, and warm. The families come from ``benchmarks/families.py`` and ``tests/oracle.py``
(shared with ``benchmarks/projection.py`` and the tests).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
sys.path.insert(0, HERE)

from families import enclosing_ellipsoids, fisher, time_median, tour_timings  # noqa: E402
from oracle import (  # noqa: E402
    polytope_minus_ellipsoids,
    random_spd,
    scip_project,
    seed_experiment_set,
)

import proxreg as pr  # noqa: E402

REL = 1e-7


def _polytope(rng, n):
    A = rng.standard_normal((3 * n + 4, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    return pr.Polytope(A, rng.uniform(2.0, 3.0, A.shape[0]))


def cases(quick: bool):
    rng = np.random.default_rng(20261216)
    out = []
    reps = 1 if quick else 2
    for n in (2, 3, 4):
        for k in (6, 9, 12):
            for _ in range(reps):
                K, x = enclosing_ellipsoids(rng, n, k)
                out.append(("ellipsoid cluster (6-12, 2-4-D)", K, x, None))
    for n, k in ((5, 6), (5, 9), (6, 6)) if quick else ((5, 6), (5, 9), (5, 12), (6, 6), (6, 9)):
        K, x = enclosing_ellipsoids(rng, n, k)
        out.append(("ellipsoid cluster (5-6-D)", K, x, None))
    for n in (2, 3, 4):
        for _ in range(reps):
            K, x = enclosing_ellipsoids(rng, n, int(rng.integers(6, 11)), outer=_polytope(rng, n))
            out.append(("polytope minus an ellipsoid cluster", K, x, None))
    for n in (2, 3, 4):
        for _ in range(reps):
            K, x = enclosing_ellipsoids(rng, n, int(rng.integers(6, 11)), balls=True)
            out.append(("balls and ellipsoids, weighted metric", K, x,
                        random_spd(rng, n, 0.5, 2.0)))
    for n in (2, 3, 4):
        for m in (3, 5):
            for _ in range(reps):
                K = polytope_minus_ellipsoids(rng, n, m)
                x = rng.uniform(-0.5, 0.5, n)
                out.append(("polytope minus ellipsoids", K, x, None))
    for n in (4, 6, 8):
        for _ in range(2 * reps):
            K = seed_experiment_set(n, 1.0)
            x = rng.uniform(-1.2, 1.2, n)
            out.append(("seed set, Fisher metric", K, x, fisher(rng, n, 1e3)))
    for n in (2, 3, 5):
        for _ in range(2 * reps):
            K = pr.Box(-2.0 * np.ones(n), 2.0 * np.ones(n))
            for _ in range(3):
                K = K - pr.Ball(rng.uniform(-0.5, 0.5, n), rng.uniform(0.4, 0.9))
            x = rng.uniform(-0.5, 0.5, n)
            out.append(("box minus balls, weighted metric", K, x, random_spd(rng, n, 0.3, 3.0)))
    return out


def _run_case(case, repeats):
    """Warm up, then the median of ``repeats`` timed projections: ``(seconds, result)``."""
    _, K, x, W = case
    pr.project(K, x, metric=W, rel_gap=REL)  # warm (normal form cached)
    return time_median(lambda: pr.project(K, x, metric=W, rel_gap=REL), repeats)


def _worker(quick: bool, repeats: int) -> None:
    """Baseline mode: time the case whose index arrives on stdin, answer one JSON line."""
    cs = cases(quick)
    print(json.dumps({"proxreg": pr.__file__}), flush=True)
    for line in sys.stdin:
        t, r = _run_case(cs[int(line)], repeats)
        print(json.dumps({"t": t, "nodes": r.nodes, "qp": r.qp_time, "solve": r.solve_time,
                          "d": r.distance, "status": r.status.value}), flush=True)


class _Baseline:
    """A second interpreter importing proxreg from another checkout, one case at a time."""

    def __init__(self, path: str, quick: bool, repeats: int):
        env = dict(os.environ, PYTHONPATH=os.path.abspath(path))
        argv = [sys.executable, os.path.abspath(__file__), "--worker", "--repeats", str(repeats)]
        self.p = subprocess.Popen(argv + (["--quick"] if quick else []), env=env, text=True,
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.where = json.loads(self.p.stdout.readline())["proxreg"]

    def run(self, i: int) -> dict:
        self.p.stdin.write(f"{i}\n")
        self.p.stdin.flush()
        return json.loads(self.p.stdout.readline())

    def close(self) -> None:
        self.p.stdin.close()
        self.p.wait()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scip-time", type=float, default=30.0)
    ap.add_argument("--no-scip", action="store_true", help="skip SCIP (and the tour set)")
    ap.add_argument("--baseline", metavar="DIR",
                    help="also time every case with the proxreg package in DIR")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return _worker(args.quick, args.repeats)
    print(f"load: {os.getloadavg()[0]:.2f} (1 min)")
    if args.no_scip:
        return _compare(args)
    tour = tour_timings(3, 500)
    c = tour["cached"]
    print(f"tour set: cold {1e3 * c['total_s']:.1f} ms (import numpy {1e3 * c['numpy_s']:.1f} ms, "
          f"import proxreg + first call {1e3 * c['proxreg_s']:.1f} ms; scipy imported: "
          f"{c['scipy_imported']}), warm {1e3 * tour['warm_median_s']:.2f} ms "
          f"({tour['warm_nodes']} nodes)")
    rows = {}
    for fam, K, x, W in cases(args.quick):
        pr.project(K, x, metric=W, rel_gap=REL)  # warm (normal form cached)
        t, r = time_median(lambda: pr.project(K, x, metric=W, rel_gap=REL), args.repeats)  # noqa: B023
        t0 = time.perf_counter()
        _, ds, ss = scip_project(K, x, metric=W, time_limit=args.scip_time, gap=REL)
        ts = time.perf_counter() - t0
        agree = (r.success and ss in ("optimal", "gaplimit")
                 and abs(r.distance - ds) <= 1e-6 * max(1.0, ds))
        rows.setdefault(fam, []).append((t, ts, r, agree, ss))
    print()
    hdr = (f"{'family':36s} {'cases':>5s} {'proxreg med/worst':>19s} {'SCIP med/worst':>17s} "
           f"{'SCIP÷proxreg':>12s} {'cert+agree':>10s} {'nodes med':>9s} {'µs/node QP+rest':>16s}")
    print(hdr)
    print("-" * len(hdr))
    allp, alls = [], []
    for fam, rs in rows.items():
        tp = [a[0] for a in rs]
        tsc = [a[1] for a in rs]
        allp += tp
        alls += tsc
        nodes = [a[2].nodes for a in rs]
        tot_nodes = sum(max(n, 1) for n in nodes)
        qp = sum(a[2].qp_time for a in rs)
        tot = sum(a[2].solve_time for a in rs)
        print(f"{fam:36s} {len(rs):5d} {1e3 * statistics.median(tp):8.2f}/{1e3 * max(tp):8.1f}ms "
              f"{1e3 * statistics.median(tsc):7.1f}/{1e3 * max(tsc):7.0f}ms "
              f"{statistics.median(tsc) / statistics.median(tp):11.1f}× "
              f"{sum(a[3] for a in rs):4d}/{len(rs):<5d} {statistics.median(nodes):9.0f} "
              f"{1e6 * qp / tot_nodes:7.0f}+{1e6 * (tot - qp) / tot_nodes:<7.0f}")
        for a in rs:
            if not a[3]:
                print(f"    disagreement: proxreg {a[2].status.value} {a[2].distance:.9g}, "
                      f"SCIP {a[4]}")
    print(f"{'overall':36s} {len(allp):5d} {1e3 * statistics.median(allp):8.2f} ms"
          f"{'':10s} {1e3 * statistics.median(alls):7.1f} ms{'':9s}"
          f"{statistics.median(alls) / statistics.median(allp):11.1f}×")


def _compare(args) -> None:
    """Per family: this proxreg against the baseline's (if any), node counts and µs per node."""
    base = _Baseline(args.baseline, args.quick, args.repeats) if args.baseline else None
    print(f"proxreg: {pr.__file__}" + (f"; baseline: {base.where}" if base else ""))
    rows: dict = {}
    for i, case in enumerate(cases(args.quick)):
        t, r = _run_case(case, args.repeats)
        b = base.run(i) if base else None
        rows.setdefault(case[0], []).append((t, r, b))
    if base:
        base.close()
    hdr = (f"{'family':36s} {'cases':>5s} {'median/worst ms':>16s} {'nodes':>6s} "
           f"{'µs/node QP+rest':>16s}")
    if base:
        hdr += f" | {'base med/worst':>15s} {'nodes':>6s} {'µs/node QP+rest':>16s} {'speed-up':>8s}"
    print(hdr)
    print("-" * len(hdr))
    for fam, rs in rows.items():
        tp = [a[0] for a in rs]
        nn = sum(max(a[1].nodes, 1) for a in rs)
        qp = sum(a[1].qp_time for a in rs)
        rest = sum(a[1].solve_time for a in rs) - qp
        line = (f"{fam:36s} {len(rs):5d} {1e3 * statistics.median(tp):7.2f}/{1e3 * max(tp):8.1f} "
                f"{sum(a[1].nodes for a in rs):6d} {1e6 * qp / nn:7.0f}+{1e6 * rest / nn:<8.0f}")
        if base:
            tb = [a[2]["t"] for a in rs]
            nb = sum(max(a[2]["nodes"], 1) for a in rs)
            qb = sum(a[2]["qp"] for a in rs)
            rb = sum(a[2]["solve"] for a in rs) - qb
            line += (f" | {1e3 * statistics.median(tb):6.2f}/{1e3 * max(tb):8.1f} "
                     f"{sum(a[2]['nodes'] for a in rs):6d} "
                     f"{1e6 * qb / nb:7.0f}+{1e6 * rb / nb:<8.0f}"
                     f" {sum(tb) / sum(tp):7.2f}×")
        print(line)
        for t, r, b in rs:
            if b and (b["status"] != r.status.value
                      or abs(b["d"] - r.distance) > 1e-6 * max(1.0, r.distance)):
                print(f"    differs: {r.status.value} {r.distance:.9g} vs baseline "
                      f"{b['status']} {b['d']:.9g}")
            if not r.success:
                print(f"    not certified: {r.status.value} ({t * 1e3:.0f} ms)")
    print(f"load: {os.getloadavg()[0]:.2f} (1 min)")


if __name__ == "__main__":
    main()
