"""Scale benchmark: the same instance at its own size, scaled by 1e-3 and 1e3, shifted by 1e3.

Usage::

    python benchmarks/scales.py --quick                  # projection.py's --quick cases (a minute)
    python benchmarks/scales.py                          # projection.py's full draw (longer)
    python benchmarks/scales.py --quick --per-family 2   # at most 2 cases per family
    python benchmarks/scales.py --quick --tol absolute   # feas_tol = abs_gap = 1e-9 passed
    python benchmarks/scales.py --quick --tol scaled     # 1e-9·scale passed
    python benchmarks/scales.py --json out.json          # also write the raw rows

A projection is invariant under ``y ↦ t + s·y``: the moved problem is the same problem. This
script measures how far proxreg is from treating it so. Every family of
``benchmarks/projection.py`` (its case generators, its ``--quick`` or full draw) and a selection
of the kinds of ``benchmarks/unseen.py`` is run at its own size (``base``), scaled by 1e-3 and
by 1e3, shifted by 1e3 in every coordinate, and scaled by 1e3 then shifted by 1e3 (the moves of
``families.transform``). Per family and variant it prints the median nodes and time, the median
over cases of the ratio to the base case (nodes and time), the worst time and the total nodes,
how many answers are certified
``OPTIMAL``, and how many certified answers differ from ``s`` times the certified base distance
by more than ``1e-6`` relative plus ``1e-7·s`` (``mismatch``: one of the two answers is wrong
or the tolerances made them different problems).

``--tol`` chooses the tolerances: ``default`` (no ``feas_tol``/``abs_gap`` passed), ``absolute``
(``feas_tol = abs_gap = 1e-9`` passed explicitly, the defaults before they were relative to the
set's size) or ``scaled`` (``1e-9·s`` passed, the variant's scale). Every other option is the
default except ``time_limit`` (``--time-limit``, 10 s) so that a quick run stays quick.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
sys.path.insert(0, HERE)

import projection  # noqa: E402 - the families and their case generators
import unseen  # noqa: E402 - the unseen kinds
from families import fmt, transform  # noqa: E402

import proxreg as pr  # noqa: E402

VARIANTS = (("base", 1.0, 0.0), ("×1e-3", 1e-3, 0.0), ("×1e3", 1e3, 0.0), ("+1e3", 1.0, 1e3),
            ("×1e3+1e3", 1e3, 1e3))
"""``(tag, s, t)``: the instance moved by ``y ↦ s·y + t`` (``t`` in every coordinate)."""

UNSEEN_KINDS = ("cylinder minus balls", "shell", "box minus ellipsoids", "outside ellipsoid",
                "polytope obstacles", "corridors", "paraboloid", "union of (box − ball)",
                "ball minus polytope", "ball minus balls, enclosed", "metric: box minus balls",
                "ties of new kinds")
"""The kinds of ``benchmarks/unseen.py`` run here (curved leaves, cylinders, metrics, ties)."""

REL, ABS = 1e-6, 1e-7


def base_cases(quick: bool, per_family: int | None, unseen_seed: int):
    """``(family, K, x, W)``: projection.py's ``--quick`` cases and the unseen kinds' cases."""
    out, count = [], {}
    for fam, K, x in projection.make_cases(quick):
        if per_family is not None and count.get(fam, 0) >= per_family:
            continue
        count[fam] = count.get(fam, 0) + 1
        out.append((fam, K, x, None))
    for c in unseen.make_cases(unseen_seed, quick, only=set(UNSEEN_KINDS)):
        fam = "unseen: " + c["kind"]
        if c["scale"] != 1.0 or c["kind"] not in UNSEEN_KINDS:
            continue  # unseen.py's own variants: this script makes its own
        if per_family is not None and count.get(fam, 0) >= per_family:
            continue
        count[fam] = count.get(fam, 0) + 1
        out.append((fam, c["K"], c["x"], c["W"]))
    return out


def run_one(K, x, W, s, tol_mode, time_limit, repeats):
    kw = {"time_limit": time_limit}
    if W is not None:
        kw["metric"] = W
    if tol_mode == "absolute":
        kw.update(feas_tol=1e-9, abs_gap=1e-9)
    elif tol_mode == "scaled":
        kw.update(feas_tol=1e-9 * s, abs_gap=1e-9 * s)
    t0 = time.perf_counter()
    r = pr.project(K, x, **kw)
    first = time.perf_counter() - t0
    ts = [first]
    if first < 0.05:
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = pr.project(K, x, **kw)
            ts.append(time.perf_counter() - t0)
    return r, statistics.median(ts)


def run(cases, tol_mode, time_limit, repeats):
    rows = []
    for i, (fam, K, x, W) in enumerate(cases):
        base = None
        for tag, s, t in VARIANTS:
            if W is not None and s != 1.0:
                continue  # a metric is not scale-free in this sense: shifts only
            try:
                Kv = K if tag == "base" else transform(K, s, t)
            except TypeError:  # a CvxpySet: no transform
                continue
            xv = np.asarray(x, float) * s + t
            try:
                r, tp = run_one(Kv, xv, W, s, tol_mode, time_limit, repeats)
            except Exception as exc:  # noqa: BLE001 - a refusal is a finding, counted
                rows.append(dict(family=fam, variant=tag, case=i, dim=K.dim, scale=s,
                                 status=f"raised {type(exc).__name__}", nodes=0,
                                 time=math.nan, dist=math.nan, feas_tol=math.nan,
                                 abs_gap=math.nan, mismatch=False))
                continue
            row = dict(family=fam, variant=tag, case=i, dim=K.dim, scale=s,
                       status=r.status.value, nodes=r.nodes, time=tp, dist=r.distance,
                       feas_tol=getattr(r, "feas_tol", math.nan),
                       abs_gap=getattr(r, "abs_gap", math.nan), mismatch=False)
            if tag == "base":
                base = row
            elif base is not None and base["status"] == "optimal" and row["status"] == "optimal":
                ref = s * base["dist"]
                row["mismatch"] = not abs(row["dist"] - ref) <= REL * ref + ABS * s
            rows.append(row)
            print(f"[{i + 1}/{len(cases)}] {fam:34s} {tag:9s} n={K.dim:2d} "
                  f"{r.status.value:10s} nodes {r.nodes:5d} {fmt(tp):>9s} d={r.distance:.9g}"
                  + ("  MISMATCH" if row["mismatch"] else ""), file=sys.stderr, flush=True)
    return rows


def _med(v):
    v = [a for a in v if isinstance(a, int | float) and math.isfinite(a)]
    return statistics.median(v) if v else math.nan


def table(rows):
    fams = list(dict.fromkeys(r["family"] for r in rows))
    tags = [t for t, _, _ in VARIANTS]
    head = "| family | cases | " + " | ".join(
        t + ("" if t == "base" else " (×base)") for t in tags) + " |"
    out = [head, "|---|---|" + "---|" * len(tags)]
    tot = {t: [] for t in tags}

    def cell(R, B):
        if not R:
            return "–"
        nodes, times = _med([r["nodes"] for r in R]), _med([r["time"] for r in R])
        ok = sum(r["status"] == "optimal" for r in R)
        bad = sum(r["mismatch"] for r in R)
        worst = max((r["time"] for r in R if math.isfinite(r["time"])), default=math.nan)
        txt = f"{nodes:.0f} / {sum(r['nodes'] for r in R)}, {fmt(times)} / {fmt(worst)}"
        if B is not None:
            rn = _med([(r["nodes"] + 1) / (B[r["case"]]["nodes"] + 1) for r in R
                       if r["case"] in B])
            rt = _med([r["time"] / B[r["case"]]["time"] for r in R if r["case"] in B])
            txt += f" ({rn:.2g}×, {rt:.2g}×)"
        if ok < len(R):
            txt += f" **{len(R) - ok} not opt**"
        if bad:
            txt += f" **{bad} mismatch**"
        return txt

    for f in fams:
        R = [r for r in rows if r["family"] == f]
        B = {r["case"]: r for r in R if r["variant"] == "base"}
        cells = []
        for t in tags:
            Rt = [r for r in R if r["variant"] == t]
            tot[t] += Rt
            cells.append(cell(Rt, None if t == "base" else B))
        out.append(f"| {f} | {len(B)} | " + " | ".join(cells) + " |")
    Ball = {r["case"]: r for r in rows if r["variant"] == "base"}
    out.append("| **all** | " + str(len(Ball)) + " | " + " | ".join(
        cell(tot[t], None if t == "base" else Ball) for t in tags) + " |")
    summ = []
    for t in tags:
        R = tot[t]
        if not R:
            continue
        worst = max((r["time"] for r in R if math.isfinite(r["time"])), default=math.nan)
        summ.append(f"{t}: {len(R)} cases, {sum(r['status'] == 'optimal' for r in R)} optimal, "
                    f"{sum(r['mismatch'] for r in R)} mismatch, worst {fmt(worst)}, "
                    f"over 1 s: {sum(r['time'] > 1 for r in R)}, nodes total "
                    f"{sum(r['nodes'] for r in R)}")
    out += ["", "Cells: median / total nodes, median / worst time (the medians over cases of "
            "(nodes + 1) and of time relative to the base case).", ""] + summ
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="the --quick draws of both benchmarks")
    ap.add_argument("--per-family", type=int, default=None, help="cases per family (override)")
    ap.add_argument("--tol", choices=("default", "absolute", "scaled"), default="default")
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--unseen-seed", type=int, default=20261216)
    ap.add_argument("--families", default=None, help="comma-separated substrings of families")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    cases = base_cases(a.quick, a.per_family, a.unseen_seed)
    if a.families:
        keys = [k.strip() for k in a.families.split(",")]
        cases = [c for c in cases if any(k in c[0] for k in keys)]
    t0 = time.perf_counter()
    rows = run(cases, a.tol, a.time_limit, a.repeats)
    print(f"tolerances: {a.tol}; time_limit {a.time_limit} s; {len(cases)} base cases; "
          f"wall {time.perf_counter() - t0:.0f} s; load {os.getloadavg()[0]:.2f}")
    print(table(rows))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1, default=str)


if __name__ == "__main__":
    main()
