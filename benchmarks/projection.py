"""Projection benchmark: proxreg against SCIP, Gurobi and an uncertified SLSQP multistart.

Usage::

    python benchmarks/projection.py --tiny           # a smoke run (seconds; the test suite runs it)
    python benchmarks/projection.py --quick          # every family once, a few minutes
    python benchmarks/projection.py                  # full run
    python benchmarks/projection.py --json out.json  # also write the raw numbers

Families (fixed seeds): the point enclosed by 12–32 overlapping balls (3–8-D), Swiss cheese (a box
with 15–50 round holes, 2–3-D), obstacle fields (a box minus 10–30 boxes, 2–8-D), clusters of
6–12 rotated ellipsoids around the point, the outside of polytopes with 70–170 facets (10–20-D),
unions of 70–140 mostly far decoys plus a few near pieces (3–20-D), ties and tangencies, a ball
hole through the faces of a 6–30-D box (the point near the corner it contains), and the
families of the first benchmark; then every case again scaled by 1e-3 and by 1e3 and shifted by
1e3. The kinds ``benchmarks/unseen.py`` found slow or unfinished are families too: intersections of
unions of half-spaces, obstacle fields with the point in several overlapping obstacles, a ball
minus boxes, two mirror-image ellipsoid holes with the point midway, the outside of an ellipsoid
cut by a half-space, and the point enclosed by overlapping ball and box holes. Also: a set of
1 000 leaves in 50-D, set-up time and memory against the number of leaves, the README tour set
cold (a fresh process, imports included) and warm, and root-ending calls.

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
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from families import (  # noqa: E402
    ball_minus_boxes,
    decoy_union,
    ellipsoid_cluster,
    ellipsoid_ties,
    enclosed_case,
    enclosing_ellipsoids,
    fmt,
    halfspace_unions,
    mixed_holes,
    obstacle_case,
    outside_ellipsoid_halfspace,
    outside_polytope,
    overlapping_obstacles,
    swiss_cheese,
    thousand_leaves,
    tie_cases,
    time_median,
    tour_timings,
    transform,  # noqa: F401 - part of this module's interface (tests/test_engine_active_bench.py)
    with_variants,
)
from oracle import (  # noqa: E402
    box_minus_balls,
    gurobi_project,
    is_member,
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
SEED = 20240601


def make_cases(quick: bool, seed: int = SEED, tiny: bool = False):
    rng = np.random.default_rng(seed)
    cases = []

    def add(family, K, x):
        cases.append((family, K, np.asarray(x, dtype=float)))

    if tiny:
        for n in (2, 3):
            add("swiss cheese", swiss_cheese(rng, n, 15), np.full(n, 1.2))
            add("obstacle field", *obstacle_case(rng, n, 10))
        return cases
    new_families(rng, add, quick, seed)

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


def new_families(rng, add, quick, seed=SEED):
    k = 1 if quick else 3
    for n in ((3, 5, 8) if quick else (3, 4, 5, 6, 8)):
        for _ in range(k):
            K, x = enclosed_case(rng, n, int(rng.integers(12, 33)))
            add("enclosed by balls", K, x)
    for n in (2, 3):
        for _ in range(k + 1):
            K = swiss_cheese(rng, n, int(rng.integers(15, 51)))
            h = K._holes[int(rng.integers(len(K._holes)))]
            add("Swiss cheese", K, h.center + rng.uniform(-0.3, 0.3, n) * h.radius)
            add("Swiss cheese", K, rng.uniform(-1, 1, n) * 1.3 + np.sign(rng.uniform(-1, 1, n)))
    for n in ((2, 4, 8) if quick else (2, 3, 4, 6, 8)):
        for _ in range(k):
            add("obstacle field", *obstacle_case(rng, n, int(rng.integers(10, 31))))
    for n in (2, 3, 4):
        add("ellipsoid cluster", *ellipsoid_cluster(rng, n, int(rng.integers(6, 13))))
        for _ in range(1 if quick else 2):
            add("ellipsoid cluster", *enclosing_ellipsoids(rng, n, int(rng.integers(6, 13))))
    for n in ((10, 20) if quick else (10, 15, 20)):
        for _ in range(k):
            add("outside polytope", *outside_polytope(rng, n, int(rng.integers(70, 171))))
    for n in ((3, 10, 20) if quick else (3, 6, 10, 15, 20)):
        for _ in range(k):
            add("decoy union", *decoy_union(rng, n, int(rng.integers(70, 141))))
    for K, x in tie_cases():
        add("ties and tangencies", K, x)
    # own streams: the other families keep their cases; another --seed draws these afresh too
    hr = np.random.default_rng(20261216 if seed == SEED else [seed, 1])
    for n in ((8, 16) if quick else (6, 8, 12, 16, 20, 30)):
        add("hole through box faces", *corner_hole(hr, n, 3))
    # kinds benchmarks/unseen.py found slow, unfinished or slower than SCIP (own stream)
    ur = np.random.default_rng(20261217 if seed == SEED else [seed, 2])
    for n in ((3, 6, 12) if quick else (2, 3, 4, 6, 10, 20)):
        add("half-space unions", *halfspace_unions(ur, n, int(ur.integers(3, 8))))
    for n in ((4, 8) if quick else (3, 4, 6, 8)):
        for _ in range(k):
            add("overlapping obstacles", *overlapping_obstacles(ur, n, int(ur.integers(10, 31))))
    for n in ((4, 8) if quick else (3, 4, 6, 8, 10)):
        add("ball minus boxes (in one)", *ball_minus_boxes(ur, n, int(ur.integers(3, 10))))
    for n in (2, 3):
        add("ellipsoid ties", *ellipsoid_ties(ur, n))
        add("outside ellipsoid ∩ half-space", *outside_ellipsoid_halfspace(ur, n))
    for n in ((3, 5) if quick else (3, 4, 5, 6)):  # the point inside ball and box holes
        add("enclosed by balls and boxes", *mixed_holes(ur, n, 2 * n + 2))


def corner_hole(rng, n, holes):
    """``[-1, 1]^n`` minus a ball that contains the corner ``(1, …, 1)`` and ``holes - 1``
    smaller ones nearby; the point inside the big one, pushed towards the corner, so that its
    sphere's nearest point is outside every face."""
    K = pr.Box(-np.ones(n), np.ones(n))
    c0 = np.full(n, 0.8) + rng.uniform(-0.05, 0.05, n)
    K = K - pr.Ball(c0, 1.2)
    for _ in range(holes - 1):
        K = K - pr.Ball(c0 + rng.normal(size=n) * 0.3, rng.uniform(0.3, 0.8))
    return K, c0 + 0.05 + rng.uniform(-0.01, 0.01, n)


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
def _inside(K, rng):
    lo, hi = K.bounding_box()
    while True:
        x = rng.uniform(np.maximum(lo, -3), np.minimum(hi, 3))
        if K.contains(x):
            return K, x


def root_timings(repeats=2000):
    """Microseconds per projection for points that end at the root (inside a closed-form piece)."""
    rng = np.random.default_rng(1)
    cases = [
        ("Ball, inside", pr.Ball(np.zeros(10), 1.0), np.full(10, 0.1)),
        ("box minus 30 boxes (4-D), inside", *_inside(obstacle_case(rng, 4, 30)[0], rng)),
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


def _pieces_small(K, limit=60):
    from proxreg.normal_form import _count

    return _count(K) <= limit


def run(quick: bool, repeats: int, use_gurobi: bool, scip_time: float, tiny: bool = False,
        seed: int = SEED, families=None, all_variants: bool = False, slsqp: bool = True):
    cases = [c for c in make_cases(quick, seed, tiny=tiny)
             if families is None or c[0] in families]
    cases = with_variants(cases, (quick or tiny) and not all_variants)
    rng = np.random.default_rng(7)
    rows = []
    gurobi_ok = use_gurobi
    for i, (fam, K, x, scale) in enumerate(cases):
        t0 = time.perf_counter()
        r = pr.project(K, x)  # first call: compiles the tree (or builds the normal form)
        t_first = time.perf_counter() - t0
        tp, r = time_median(lambda K=K, x=x: pr.project(K, x), 1 if t_first > 0.3 else repeats)
        t0 = time.perf_counter()
        try:
            ys, ds, sst = scip_project(K, x, time_limit=scip_time, gap=GAP)
            if sst in ("optimal", "gaplimit") and not is_member(K, ys[None], 1e-8 * scale)[0]:
                sst = "bad point"  # SCIP's answer misses the set (its tolerance on squares)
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
                sg = "n/a (size limit)" if "size-limited" in str(exc) or "license" in str(
                    exc).lower() else f"error: {exc}"[:60]
            tg = time.perf_counter() - t0
        dl, tl = math.nan, math.nan
        if slsqp and not tiny and _pieces_small(K):
            t0 = time.perf_counter()
            _, dl = slsqp_multistart(K, x, rng)
            tl = time.perf_counter() - t0
        scip_ok = sst in ("optimal", "gaplimit")
        gur_ok = sg == "optimal"
        ref = ds if scip_ok else (dg if gur_ok else (r.distance if r.success else math.nan))
        ref_src = "scip" if scip_ok else ("gurobi" if gur_ok else "proxreg")
        tol = REL * (ref if math.isfinite(ref) else 0) + ABS * scale
        st = r.stats or {}
        rows.append({
            "family": fam, "dim": K.dim, "scale": scale,
            "proxreg_s": tp, "proxreg_first_s": t_first, "proxreg_status": r.status.value,
            "proxreg_dist": r.distance, "proxreg_nodes": r.nodes, "backend": r.backend,
            "us_node_qp": st.get("us_per_node_qp", math.nan),
            "us_node_other": st.get("us_per_node_other", math.nan),
            "scip_s": ts, "scip_status": sst, "scip_dist": ds,
            "gurobi_s": tg, "gurobi_status": sg, "gurobi_dist": dg,
            "slsqp_s": tl, "slsqp_dist": dl, "ref": ref, "ref_src": ref_src,
            "proxreg_match": bool(r.success and abs(r.distance - ref) <= tol),
            # closer than the reference with a point checked in K: the reference is suboptimal
            "ref_beaten": bool(r.success and r.distance < ref - tol
                               and K.contains(r.x, tol=1e-9 * scale)),
            "slsqp_wrong": bool(math.isfinite(dl) and not (dl <= ref + tol)),
        })
        print(f"[{i + 1}/{len(cases)}] {fam:30s} n={K.dim:2d} proxreg {tp * 1e3:8.2f} ms "
              f"{r.status.value:9s} nodes {r.nodes:5d} scip {ts:6.2f} s {sst:9s} "
              f"gurobi {sg:9s} d={r.distance:.9g} ref={ref:.9g}", file=sys.stderr, flush=True)
    return rows


def _med(v):
    v = [t for t in v if math.isfinite(t)]
    return statistics.median(v) if v else math.nan


def table(rows, root):
    fams = list(dict.fromkeys(r["family"] for r in rows))
    out = ["| family | cases | dims | proxreg median | proxreg worst | SCIP median | SCIP worst "
           "| Gurobi median | Gurobi worst | SCIP/proxreg | Gurobi/proxreg | certified & matching "
           "| nodes (median) | µs/node QP + rest |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def line(name, R):
        tp = [r["proxreg_s"] for r in R]
        ts = [r["scip_s"] for r in R]
        tg = [r["gurobi_s"] for r in R if r["gurobi_status"] == "optimal"]
        dims = sorted({r["dim"] for r in R})
        mp, ms, mg = _med(tp), _med(ts), _med(tg)
        qp, other = _med([r["us_node_qp"] for r in R]), _med([r["us_node_other"] for r in R])
        split = f"{qp:.0f} + {other:.0f}" if math.isfinite(other) else "n/a"
        return (f"| {name} | {len(R)} | {dims[0]}–{dims[-1]} | {fmt(mp)} | {fmt(max(tp))} | "
                f"{fmt(ms)} | {fmt(max(ts))} | "
                f"{fmt(mg) if tg else 'n/a'} ({len(tg)}/{len(R)}) | "
                f"{fmt(max(tg)) if tg else 'n/a'} | {ms / mp:.0f}× | "
                f"{(f'{mg / mp:.0f}×') if tg else 'n/a'} | "
                f"{sum(r['proxreg_match'] for r in R)}/{len(R)} | "
                f"{_med([r['proxreg_nodes'] for r in R]):.0f} | {split} |")

    for f in fams:
        out.append(line(f, [r for r in rows if r["family"] == f]))
    base = {r["family"].split(" ×")[0].split(" +")[0] for r in rows}
    out.append(line("**all**", rows))
    tp, ts = [r["proxreg_s"] for r in rows], [r["scip_s"] for r in rows]
    tg = [(r["gurobi_s"], r["proxreg_s"]) for r in rows if r["gurobi_status"] == "optimal"]
    out += ["", f"Overall ({len(rows)} cases, {len(base)} base families × scalings): proxreg "
            f"median {fmt(_med(tp))}, SCIP median {fmt(_med(ts))} "
            f"(ratio of medians {_med(ts) / _med(tp):.0f}×, median of per-case ratios "
            f"{_med([b / a for a, b in zip(tp, ts, strict=True)]):.0f}×); Gurobi (where its "
            f"licence took the model, {len(tg)} cases) median {fmt(_med([g for g, _ in tg]))}, "
            f"per-case ratio "
            f"median {_med([g / p for g, p in tg]):.0f}×; worst proxreg case {fmt(max(tp))}; "
            f"not OPTIMAL: {sum(r['proxreg_status'] != 'optimal' for r in rows)}; "
            f"over 1 s: {sum(t > 1 for t in tp)}."]
    out += ["", "Root-ending projections (point in the set, or all pieces closed form):", "",
            "| case | project() µs | project_batch µs/point | nodes | backend |",
            "|---|---|---|---|---|"]
    for c in root:
        out.append(f"| {c['case']} | {c['us']:.1f} | {c['batch_us']:.2f} | {c['nodes']} | "
                   f"{c['backend']} / {c['batch_backend']} |")
    return "\n".join(out)


def large_sets(quick):
    """1 000 leaves answered; set-up time and memory against the number of leaves."""
    import tracemalloc

    from proxreg.engine.tree import compile_set

    rng = np.random.default_rng(11)
    out = {"scaling": []}
    for leaves in ((125, 250, 500, 1000) if not quick else (250, 1000)):
        K, hs, bs = thousand_leaves(np.random.default_rng(leaves), 50, (leaves * 3) // 5,
                                    leaves - 1 - (leaves * 3) // 5)
        tracemalloc.start()
        t0 = time.perf_counter()
        cp = compile_set(K)
        cp.problem()
        ts = time.perf_counter() - t0
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        out["scaling"].append({"leaves": leaves, "atoms": cp.n_atoms, "setup_s": ts,
                               "peak_MB": peak / 1e6})
    K, hs, bs = thousand_leaves(rng)
    res = []
    for name, x in (("in a hole", hs[0].center + 0.1), ("in an obstacle", 0.5 * (bs[0].lo
                                                                                 + bs[0].hi)),
                    ("outside the box", np.full(50, 3.5))):
        t0 = time.perf_counter()
        r = pr.project(K, x)
        res.append({"point": name, "s": time.perf_counter() - t0, "status": r.status.value,
                    "nodes": r.nodes, "member": bool(K.contains(r.x, tol=1e-7))})
    out["answers"] = res
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="every family once (a few minutes)")
    ap.add_argument("--tiny", action="store_true", help="a smoke run of two small families")
    ap.add_argument("--repeats", type=int, default=None, help="proxreg timing repeats")
    ap.add_argument("--no-gurobi", action="store_true", help="skip Gurobi")
    ap.add_argument("--scip-time", type=float, default=10.0, help="SCIP/Gurobi limit per case (s)")
    ap.add_argument("--json", metavar="FILE", help="write the raw numbers as JSON")
    ap.add_argument("--seed", type=int, default=SEED,
                    help=f"instance seed (default {SEED}: the published cases; another seed draws "
                    "every family afresh)")
    ap.add_argument("--families", default="",
                    help="comma-separated families (default: all; variants follow their family)")
    ap.add_argument("--all-variants", action="store_true",
                    help="with --quick, every scale/shift variant (×1e-3, ×1e3, +1e3), not two")
    ap.add_argument("--no-slsqp", action="store_true", help="skip the SLSQP multistart baseline")
    ap.add_argument("--cases-only", action="store_true",
                    help="only the family cases (no root, tour and 1 000-leaf timings)")
    a = ap.parse_args(argv)
    repeats = a.repeats or (3 if (a.quick or a.tiny) else 5)
    fams = {f.strip() for f in a.families.split(",") if f.strip()} or None
    rows = run(a.quick, repeats, not a.no_gurobi, a.scip_time, tiny=a.tiny, seed=a.seed,
               families=fams, all_variants=a.all_variants, slsqp=not a.no_slsqp)
    if a.seed != SEED:
        print(f"seed {a.seed} (not the published cases)")
    root = [] if a.cases_only else root_timings(50 if a.tiny else (500 if a.quick else 3000))
    print(table(rows, root))
    extra = {}
    if not a.tiny and not a.cases_only:
        tour = tour_timings(3 if a.quick else 7)
        big = large_sets(a.quick)
        extra = {"tour": tour, "large": big}
        c, sc = tour["cached"], tour["source"]
        print(f"\nTour set (README): cold (fresh process, median of {len(c['all_s'])}) "
              f"{c['total_s'] * 1e3:.1f} ms = import numpy {c['numpy_s'] * 1e3:.1f} ms + import "
              f"proxreg, set and first call {c['proxreg_s'] * 1e3:.1f} ms (bytecode cached, as "
              f"installed; without bytecode {sc['total_s'] * 1e3:.1f} ms = "
              f"{sc['numpy_s'] * 1e3:.1f} + {sc['proxreg_s'] * 1e3:.1f} ms; scipy imported: "
              f"{c['scipy_imported']}); warm {tour['warm_median_s'] * 1e6:.0f} µs "
              f"({tour['warm_nodes']} nodes), point inside {tour['inside_median_s'] * 1e6:.1f} µs.")
        print("\n1 000 leaves in 50-D (a box minus 600 balls and 399 boxes):")
        for c in big["answers"]:
            print(f"- point {c['point']}: {fmt(c['s'])}, {c['status']}, {c['nodes']} nodes, "
                  f"member {c['member']}")
        print("\nSet-up (compiling the tree) against the number of leaves, 50-D:\n")
        print("| leaves | atoms | set-up | per leaf | peak memory |\n|---|---|---|---|---|")
        for c in big["scaling"]:
            print(f"| {c['leaves']} | {c['atoms']} | {fmt(c['setup_s'])} | "
                  f"{c['setup_s'] / c['leaves'] * 1e6:.0f} µs | {c['peak_MB']:.1f} MB |")
    mism = [r for r in rows if not r["proxreg_match"]]
    if mism:
        print("\nproxreg answers not certified or not matching the reference:")
        for r in mism:
            note = (" — proxreg's point is in K and closer: the reference is suboptimal"
                    if r.get("ref_beaten") else "")
            print(f"- {r['family']} n={r['dim']}: proxreg {r['proxreg_status']} "
                  f"{r['proxreg_dist']:.10g}, ref ({r['ref_src']}) {r['ref']:.10g}{note}")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"cases": rows, "root": root, "quick": a.quick, **extra,
                       "proxreg": pr.__version__}, fh, indent=1, default=float)
    return rows


if __name__ == "__main__":
    main()
