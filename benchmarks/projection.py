"""Projection benchmark: proxreg against SCIP, Gurobi and an uncertified SLSQP multistart.

Usage::

    python benchmarks/projection.py --quick          # about a minute
    python benchmarks/projection.py                  # full run, a few minutes
    python benchmarks/projection.py --json out.json  # also write the raw numbers

Every figure is measured in the same run: proxreg's time is the median of ``--repeats`` calls,
SCIP and Gurobi (if its size-limited licence accepts the model) solve the MIQCQP written from the
set tree by ``tests/oracle.py`` with the same relative gap and a 10 s limit, SLSQP runs 10 starts
on every normal-form piece (capped) and keeps the best feasible point. The reference optimum is
SCIP's when SCIP certified it, else Gurobi's, else proxreg's certified answer.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))

from oracle import (  # noqa: E402
    box_minus_balls,
    gurobi_project,
    outside_ellipsoid_and_box,
    polytope_minus_ellipsoids,
    scip_project,
    seed_example1,
    seed_example2,
    seed_experiment_set,
    union_of_balls,
    union_of_boxes,
)

import proxreg as pr  # noqa: E402

REL, ABS = 1e-6, 1e-7
GAP = 1e-7


# -- cases ------------------------------------------------------------------------------------
def make_cases(quick: bool, seed: int = 20240601):
    rng = np.random.default_rng(seed)
    cases = []

    def add(family, K, x):
        cases.append((family, K, np.asarray(x, dtype=float)))

    g1 = [(a, b) for a in np.linspace(-3, 3, 4 if quick else 7)
          for b in np.linspace(-3, 5, 3 if quick else 6)]
    for a, b in g1:
        add("seed Example 1", seed_example1(), [a + 0.013, b + 0.007])
    for a, b in g1:
        add("seed Example 2", seed_example2(), [a + 2.013, b + 0.007])
    for n in ((2, 4, 8, 12) if quick else (2, 4, 8, 12, 16, 20)):
        for _ in range(2 if quick else 3):
            add("seed experiment set", seed_experiment_set(n, float(rng.uniform(0.5, 2))),
                rng.uniform(-1.5, 1.5, n) * rng.uniform(0.2, 1.2))
    dims = (2, 10, 30) if not quick else (2, 10)
    counts = (5, 20, 50) if not quick else (5, 20)
    for n in dims:
        for m in counts:
            add("union of boxes", union_of_boxes(rng, n, m), rng.uniform(-3, 3, n))
            add("union of balls", union_of_balls(rng, n, m), rng.uniform(-3, 3, n))
    for n in ((2, 4) if quick else (2, 4, 6, 8)):
        for _ in range(2 if quick else 3):
            add("box minus balls", box_minus_balls(rng, n, int(rng.integers(1, 4))),
                rng.uniform(-1.5, 1.5, n))
    for n in ((2, 4) if quick else (2, 4, 6, 10)):
        for _ in range(2 if quick else 3):
            add("polytope minus ellipsoids", polytope_minus_ellipsoids(rng, n, 2),
                rng.uniform(-1.5, 1.5, n))
    for n in ((2, 4) if quick else (2, 4, 6, 8)):
        for _ in range(2 if quick else 3):
            add("outside ellipsoid ∩ box", outside_ellipsoid_and_box(rng, n),
                rng.uniform(-1, 1, n) * 0.5)
    return cases


# -- the uncertified baseline -----------------------------------------------------------------
def slsqp_multistart(K, x, rng, starts: int = 10, max_pieces: int = 50):
    """Best feasible SLSQP answer over ``starts`` starts on each normal-form piece."""
    from scipy.optimize import minimize

    n = x.size
    best = (None, math.inf)
    for pc in K.pieces[:max_pieces]:
        cons = []
        if pc.G.shape[0]:
            cons.append({"type": "ineq", "fun": lambda y, pc=pc: pc.h - pc.G @ y,
                         "jac": lambda y, pc=pc: -pc.G})
        if pc.A.shape[0]:
            cons.append({"type": "eq", "fun": lambda y, pc=pc: pc.A @ y - pc.b,
                         "jac": lambda y, pc=pc: pc.A})
        for leaf in pc.curved:
            Q, q, c = leaf.quadratic_form()
            cons.append({"type": "ineq", "fun": lambda y, Q=Q, q=q, c=c: -(y @ Q @ y + q @ y + c),
                         "jac": lambda y, Q=Q, q=q: -(2 * Q @ y + q)})
        for rc in pc.reverse:
            cons.append({"type": "ineq", "fun": lambda y, rc=rc: float(rc.value(y)),
                         "jac": lambda y, rc=rc: rc.gradient(y)})
        for s in range(starts):
            y0 = x if s == 0 else x + rng.standard_normal(n) * (0.5 + s * 0.3)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = minimize(lambda y: float((y - x) @ (y - x)), y0,
                               jac=lambda y: 2 * (y - x), constraints=cons, method="SLSQP",
                               options={"ftol": 1e-12, "maxiter": 200})
            y = res.x
            if np.all(np.isfinite(y)) and K.contains(y, tol=1e-6):
                d = float(np.linalg.norm(y - x))
                if d < best[1]:
                    best = (y, d)
    return best


# -- timing -----------------------------------------------------------------------------------
def time_median(fn, repeats):
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


def root_timings(repeats=2000):
    """Microseconds per projection for points that end at the root (inside a closed-form piece)."""
    rng = np.random.default_rng(1)
    cases = [
        ("Ball, inside", pr.Ball(np.zeros(10), 1.0), np.full(10, 0.1)),
        ("Box − Ball, inside", pr.Box(-np.ones(2), np.ones(2)) - pr.Ball(np.zeros(2), 0.5),
         np.array([0.8, 0.8])),
        ("union of 50 boxes (30-D), inside", union_of_boxes(rng, 30, 50), None),
        ("seed set n=20, inside", seed_experiment_set(20, 1.0), np.r_[np.zeros(19), 2.0]),
        ("union of 5 balls, outside (closed form)", union_of_balls(rng, 5, 5), np.full(5, 4.0)),
    ]
    out = []
    for name, K, x in cases:
        if x is None:
            b = K.sets[0]
            x = 0.5 * (b.lo + b.hi)
        pr.project(K, x)  # warm up (normal form is cached)
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = pr.project(K, x)
            ts.append(time.perf_counter() - t0)
        X = np.tile(x, (1000, 1))
        pr.project_batch(K, X)
        t0 = time.perf_counter()
        rb = pr.project_batch(K, X)
        tb = (time.perf_counter() - t0) / 1000
        out.append({"case": name, "us": 1e6 * statistics.median(ts), "batch_us": 1e6 * tb,
                    "nodes": r.nodes, "backend": r.backend, "status": r.status.value,
                    "batch_backend": rb.backend})
    return out


def run(quick: bool, repeats: int, use_gurobi: bool, scip_time: float):
    cases = make_cases(quick)
    rng = np.random.default_rng(7)
    rows = []
    gurobi_ok = use_gurobi
    for i, (fam, K, x) in enumerate(cases):
        pr.project(K, x)  # warm-up: caches the normal form
        tp, r = time_median(lambda K=K, x=x: pr.project(K, x), repeats)
        t0 = time.perf_counter()
        try:
            _, ds, sst = scip_project(K, x, time_limit=scip_time, gap=GAP)
        except Exception as exc:  # noqa: BLE001 - SCIP failures are counted, not fatal
            ds, sst = math.nan, f"error: {exc}"[:60]
        ts = time.perf_counter() - t0
        dg, sg, tg = math.nan, "skipped", math.nan
        if gurobi_ok:
            t0 = time.perf_counter()
            try:
                _, dg, sg = gurobi_project(K, x, time_limit=scip_time, gap=GAP)
            except ImportError:
                gurobi_ok, sg = False, "not installed"
            except Exception as exc:  # noqa: BLE001 - licence limits
                sg = "licence/size limit" if "size-limited" in str(exc) or "license" in str(
                    exc).lower() else f"error: {exc}"[:60]
            tg = time.perf_counter() - t0
        t0 = time.perf_counter()
        _, dl = slsqp_multistart(K, x, rng)
        tl = time.perf_counter() - t0
        scip_ok = sst in ("optimal", "gaplimit")
        gur_ok = sg == "optimal"
        ref = ds if scip_ok else (dg if gur_ok else (r.distance if r.success else math.nan))
        ref_src = "scip" if scip_ok else ("gurobi" if gur_ok else "proxreg")
        tol = REL * (ref if math.isfinite(ref) else 0) + ABS
        rows.append({
            "family": fam, "dim": K.dim, "pieces": len(K.pieces),
            "proxreg_s": tp, "proxreg_status": r.status.value, "proxreg_dist": r.distance,
            "proxreg_nodes": r.nodes, "scip_s": ts, "scip_status": sst, "scip_dist": ds,
            "gurobi_s": tg, "gurobi_status": sg, "gurobi_dist": dg,
            "slsqp_s": tl, "slsqp_dist": dl, "ref": ref, "ref_src": ref_src,
            "proxreg_match": bool(r.success and abs(r.distance - ref) <= tol),
            "slsqp_wrong": bool(not (dl <= ref + tol)),
        })
        print(f"[{i + 1}/{len(cases)}] {fam:28s} n={K.dim:2d} proxreg {tp * 1e3:8.2f} ms "
              f"{r.status.value:9s} scip {ts:6.2f} s {sst:9s} gurobi {sg:9s} "
              f"d={r.distance:.9g} ref={ref:.9g}", file=sys.stderr, flush=True)
    return rows


def table(rows, root):
    fams = list(dict.fromkeys(r["family"] for r in rows))
    out = ["| family | cases | dims | proxreg median | proxreg worst | SCIP median | SCIP worst "
           "| SCIP/proxreg (medians) | Gurobi median | proxreg certified & matching | "
           "SLSQP wrong | SCIP not certified |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for f in fams:
        R = [r for r in rows if r["family"] == f]
        tp = [r["proxreg_s"] for r in R]
        ts = [r["scip_s"] for r in R]
        tg = [r["gurobi_s"] for r in R if r["gurobi_status"] == "optimal"]
        dims = sorted({r["dim"] for r in R})
        mp, ms = statistics.median(tp), statistics.median(ts)
        out.append(
            f"| {f} | {len(R)} | {dims[0]}–{dims[-1]} | {fmt(mp)} | {fmt(max(tp))} | {fmt(ms)} | "
            f"{fmt(max(ts))} | {ms / mp:.0f}× | "
            f"{fmt(statistics.median(tg)) if tg else 'n/a'} ({len(tg)}/{len(R)}) | "
            f"{sum(r['proxreg_match'] for r in R)}/{len(R)} | "
            f"{sum(r['slsqp_wrong'] for r in R)}/{len(R)} | "
            f"{sum(r['scip_status'] not in ('optimal', 'gaplimit') for r in R)} |")
    out += ["", "Root-ending projections (point in the set, or all pieces closed form):", "",
            "| case | project() µs | project_batch µs/point | nodes | backend |",
            "|---|---|---|---|---|"]
    for c in root:
        out.append(f"| {c['case']} | {c['us']:.1f} | {c['batch_us']:.2f} | {c['nodes']} | "
                   f"{c['backend']} / {c['batch_backend']} |")
    return "\n".join(out)


def fmt(t):
    return f"{t * 1e3:.2f} ms" if t < 1 else f"{t:.2f} s"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a small run (about a minute)")
    ap.add_argument("--repeats", type=int, default=None, help="proxreg timing repeats")
    ap.add_argument("--no-gurobi", action="store_true", help="skip Gurobi")
    ap.add_argument("--scip-time", type=float, default=10.0, help="SCIP/Gurobi limit per case (s)")
    ap.add_argument("--json", metavar="FILE", help="write the raw numbers as JSON")
    a = ap.parse_args(argv)
    repeats = a.repeats or (3 if a.quick else 5)
    rows = run(a.quick, repeats, not a.no_gurobi, a.scip_time)
    root = root_timings(500 if a.quick else 3000)
    print(table(rows, root))
    mism = [r for r in rows if not r["proxreg_match"]]
    if mism:
        print("\nproxreg answers not certified or not matching the reference:")
        for r in mism:
            print(f"- {r['family']} n={r['dim']}: proxreg {r['proxreg_status']} "
                  f"{r['proxreg_dist']:.10g}, ref ({r['ref_src']}) {r['ref']:.10g}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"cases": rows, "root": root, "quick": a.quick,
                       "proxreg": pr.__version__}, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
