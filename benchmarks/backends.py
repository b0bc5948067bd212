"""QP backend benchmark: µs per solve of proxreg's backends and of qpsolvers, per problem class.

Usage::

    python benchmarks/backends.py [--quick] [--json FILE]

Problem classes (``min ½yᵀHy + fᵀy  s.t.  G y <= h``, H = I as in a Euclidean projection):

* dense polyhedral projection, n = 10 and n = 30 (2n random rows, the point outside);
* a node problem with many rows (n = 10, 200 rows: a pool of cuts plus a secant row);
* the same in a metric (H a random SPD matrix), n = 10.

Every solver is timed on the same instances in the same run; the ratio is to proxreg's daqp backend.
Answers are checked against daqp's objective (``wrong`` counts relative differences > 1e-6).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings

import numpy as np

from proxreg.backends import available_backends, get_backend


def instances(cls, rng, k):
    out = []
    for _ in range(k):
        if cls.startswith("dense"):
            n = int(cls.split("n=")[1])
            m = 2 * n
            G = rng.standard_normal((m, n))
            h = rng.uniform(0.5, 1.5, m)
            x = rng.standard_normal(n) * 3
            H = np.eye(n)
        elif cls.startswith("node"):
            n, m = 10, 200
            U = rng.standard_normal((m - 1, n))
            G = np.vstack([U / np.linalg.norm(U, axis=1, keepdims=True), rng.standard_normal(n)])
            h = np.r_[rng.uniform(0.8, 1.2, m - 1), 0.5]
            x = rng.standard_normal(n) * 2
            H = np.eye(n)
        else:  # metric
            n, m = 10, 20
            V, _ = np.linalg.qr(rng.standard_normal((n, n)))
            H = (V * rng.uniform(0.2, 5.0, n)) @ V.T
            G = rng.standard_normal((m, n))
            h = rng.uniform(0.5, 1.5, m)
            x = rng.standard_normal(n) * 3
        out.append((H, -H @ x, G, h, np.zeros((0, n)), np.zeros(0)))
    return out


def _time(fn, reps):
    fn()  # warm-up
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def obj(H, f, y):
    return 0.5 * y @ H @ y + f @ y


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--with-gurobi", action="store_true",
                    help="include qpsolvers' gurobi (dominated by model/env set-up: ms per call)")
    a = ap.parse_args(argv)
    k, reps = (5, 20) if a.quick else (20, 50)
    rng = np.random.default_rng(3)
    classes = ["dense n=10", "dense n=30", "node n=10, 200 rows", "metric n=10, 20 rows"]
    try:
        import qpsolvers

        qp_names = [s for s in ("daqp", "quadprog", "clarabel", "osqp", "highs", "proxqp",
                                "piqp", "scs", "gurobi") if s in qpsolvers.available_solvers
                    and (s != "gurobi" or a.with_gurobi)]
    except ImportError:
        qpsolvers, qp_names = None, []
    results = []
    for cls in classes:
        probs = instances(cls, rng, k)
        ref = []
        for P in probs:
            s = get_backend("daqp").solve(*P)
            ref.append(obj(P[0], P[1], s.y))
        solvers = [("proxreg." + b, b, None) for b in available_backends()]
        solvers += [("qpsolvers." + s, None, s) for s in qp_names]
        for label, bname, qname in solvers:
            per, wrong = [], 0
            for P, r in zip(probs, ref, strict=True):
                H, f, G, h, A, b = P
                if bname is not None:
                    be = get_backend(bname)

                    def call(be=be, P=P):
                        return be.solve(*P)

                    def yof(s):
                        return s.y
                else:
                    def call(H=H, f=f, G=G, h=h, qname=qname):
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            return qpsolvers.solve_qp(H, f, G, h, solver=qname)

                    def yof(s):
                        return s
                try:
                    t = _time(call, reps)
                    y = yof(call())
                except Exception:  # noqa: BLE001 - a solver crash counts as wrong
                    t, y = float("nan"), None
                per.append(t)
                if y is None or abs(obj(H, f, y) - r) > 1e-6 * (1 + abs(r)):
                    wrong += 1
            results.append({"class": cls, "solver": label, "us": 1e6 * statistics.median(per),
                            "wrong": wrong, "instances": k})
            print(f"{cls:22s} {label:22s} {results[-1]['us']:10.1f} µs  wrong {wrong}/{k}",
                  file=sys.stderr, flush=True)
    print("| class | solver | µs / solve | ratio to proxreg.daqp | wrong (vs daqp objective) |")
    print("|---|---|---|---|---|")
    for cls in classes:
        R = [r for r in results if r["class"] == cls]
        base = next(r["us"] for r in R if r["solver"] == "proxreg.daqp")
        for r in sorted(R, key=lambda r: r["us"]):
            print(f"| {cls} | {r['solver']} | {r['us']:.1f} | {r['us'] / base:.1f}× | "
                  f"{r['wrong']}/{r['instances']} |")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(results, fh, indent=1)


if __name__ == "__main__":
    main()
