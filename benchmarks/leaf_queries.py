"""How much the general engine asks of its leaves: conic solves of ``CvxpySet`` leaves, incumbent
(CCP) runs, and the cut loop of a single curved leaf, against a baseline checkout in the same run.

Usage::

    python benchmarks/leaf_queries.py                        # this checkout only
    python benchmarks/leaf_queries.py --baseline /tmp/main   # and another checkout, same cases
    python benchmarks/leaf_queries.py --quick --repeats 1

Families (fixed seeds): a 3-D ``(1-norm ball ∩ box) − 3 balls`` with the 1-norm ball as a
``CvxpySet``; a 2-D union ``(L1 − ball) ∪ L1 ∪ ball`` of such pieces, first and warm calls; a
ball minus 6–15 rotated ellipsoids (2-D and 3-D, the point midway between two centres); a union
of PSD cylinders ∩ box with the point below the box; one rotated ellipsoid (or elliptic
cylinder) ∩ a polytope in 2–10-D, the point outside, near, at the centre or on the axis; a
union of 7 thin ellipsoids (a star), the point outside them. Each case runs in a fresh
``project`` call (``--repeats`` times; the median time is reported). Printed per family and
checkout: the cases certified ``OPTIMAL``, total nodes, QPs, conic solves (``CvxpySet``
projections and support values, counted by wrapping the leaf's methods) and the median of the
per-case median times.
Distances of the two checkouts are compared case by case (``DIFFER`` when they disagree by more
than 1e-7 relative). Times are wall clock: report ``uptime`` with them.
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


def _l1(cp, pr, n, c, r):
    y = cp.Variable(n)
    return pr.CvxpySet(y, [cp.norm(y - c, 1) <= r])


def cases(quick: bool):
    """Return ``[(family, label, K, x), ...]`` (built with the ``proxreg`` on ``sys.path``)."""
    import cvxpy as cp

    import proxreg as pr

    out = []
    seeds = range(2, 6) if quick else range(2, 10)
    for seed in seeds:
        rng = np.random.default_rng(seed)
        n = 3
        K = _l1(cp, pr, n, np.zeros(n), 1.0) & pr.Box(-np.ones(n), np.ones(n))
        u = np.abs(rng.normal(size=n))
        u /= u.sum()
        for _ in range(3):
            K = K - pr.Ball(u + rng.normal(size=n) * 0.1, rng.uniform(0.25, 0.4))
        out.append(("CvxpySet: (L1 ∩ box) − 3 balls, 3-D", f"seed {seed}", K, u * 0.98))
    for seed in seeds:
        rng = np.random.default_rng([seed, 2])
        n = 2
        c1, c2 = rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n)
        h = pr.Ball(c1 + rng.normal(size=n) * 0.05, 0.3)
        K = pr.Union(_l1(cp, pr, n, c1, 0.8) - h, _l1(cp, pr, n, c2, 0.6),
                     pr.Ball(rng.uniform(-1.5, 1.5, n), 0.5))
        for j in range(3):
            out.append(("CvxpySet: (L1 − ball) ∪ L1 ∪ ball, 2-D", f"seed {seed} point {j}", K,
                        rng.uniform(-2, 2, n)))
    for seed in seeds:
        for n in (2, 3):
            rng = np.random.default_rng([seed, n, 7])
            es = []
            for _ in range(int(rng.integers(6, 16))):
                V = np.linalg.qr(rng.normal(size=(n, n)))[0]
                S = (V * rng.uniform(0.2, 0.7, n) ** -2) @ V.T
                es.append(pr.Ellipsoid(rng.uniform(-1.5, 1.5, n), 0.5 * (S + S.T)))
            K = pr.Intersection(pr.Ball(np.zeros(n), 3.0), *[pr.Complement(e) for e in es])
            out.append(("ball minus 6–15 ellipsoids, 2–3-D", f"seed {seed} n={n}", K,
                        0.5 * (es[0].center + es[1].center)))
    for seed in seeds:
        rng = np.random.default_rng([seed, 3])
        n = 3
        cyl = []
        for _ in range(3):
            V = np.linalg.qr(rng.normal(size=(n, n)))[0]
            P = (V * np.r_[rng.uniform(0.3, 0.7, n - 1) ** -2, 0.0]) @ V.T
            cyl.append(pr.Ellipsoid(rng.uniform(-1, 1, n), 0.5 * (P + P.T)))
        K = pr.Intersection(pr.Union(*cyl), pr.Box(-2 * np.ones(n), 2 * np.ones(n)))
        out.append(("union of PSD cylinders ∩ box, 3-D", f"seed {seed}", K,
                    np.r_[rng.uniform(-1, 1, 2), -2.3]))
    for seed in seeds:
        for n in (2, 3, 5, 10):
            rng = np.random.default_rng([seed, n, 11])
            c = rng.uniform(-1, 1, n)
            V = np.linalg.qr(rng.normal(size=(n, n)))[0]
            w = rng.uniform(0.05, 1.5, n) ** -2.0
            if seed % 2:
                w[0] = 0.0  # an elliptic cylinder along V[:, 0]
            P = (V * w) @ V.T
            A = rng.normal(size=(n, n))
            A /= np.linalg.norm(A, axis=1, keepdims=True)
            K = pr.Intersection(pr.Ellipsoid(c, 0.5 * (P + P.T)),
                                pr.Polytope(A, A @ c + rng.uniform(0.0, 0.5, n)))
            u = rng.normal(size=n)
            for where, x in (("outside", c + 3.0 * u / np.linalg.norm(u)),
                             ("near", c + 0.3 * u), ("on the axis" if seed % 2 else "at the centre",
                                                     c + 2.0 * V[:, 0] * (seed % 2))):
                out.append(("one rotated ellipsoid/cylinder ∩ polytope, 2–10-D",
                            f"seed {seed} n={n} {where}", K, x))
    for seed in seeds:
        rng = np.random.default_rng([seed, 12])
        n = 2 + seed % 2
        needles = []
        for _ in range(7):
            V = np.linalg.qr(rng.normal(size=(n, n)))[0]
            w = np.r_[1.0 / rng.uniform(0.5, 0.9) ** 2, rng.uniform(0.02, 0.06, n - 1) ** -2]
            P = (V * w) @ V.T
            needles.append(pr.Ellipsoid(rng.normal(size=n) * 0.2, 0.5 * (P + P.T)))
        K = pr.Union(*needles)
        out.append(("star of 7 thin ellipsoids, 2–3-D", f"seed {seed}", K,
                    rng.normal(size=n) * 0.5 + 1.0))
    return out


def worker(quick: bool, repeats: int) -> None:
    """Run every case with the ``proxreg`` first on ``sys.path``; one JSON line per case."""
    import proxreg as pr
    from proxreg.sets.cvxpy_set import CvxpySet

    count = [0]
    for name in ("_solve", "_support_value"):
        orig = getattr(CvxpySet, name)

        def wrapped(self, *a, _orig=orig, **k):
            count[0] += 1
            return _orig(self, *a, **k)

        setattr(CvxpySet, name, wrapped)
    for family, label, K, x in cases(quick):
        times = []
        for rep in range(repeats):
            count[0] = 0
            t0 = time.perf_counter()
            r = pr.project(K, x)
            times.append(time.perf_counter() - t0)
            if rep == 0:
                first = (r.status.value, r.distance, r.nodes, r.qp_solves, count[0])
        print(json.dumps({"family": family, "label": label, "status": first[0],
                          "distance": first[1], "nodes": first[2], "qps": first[3],
                          "conic": first[4], "time": statistics.median(times)}), flush=True)


def _run(root: str, quick: bool, repeats: int):
    env = dict(os.environ, PYTHONPATH=root, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", "--repeats", str(repeats)]
    if quick:
        cmd.append("--quick")
    out = subprocess.run(cmd, env=env, cwd="/", capture_output=True, text=True, check=True)
    return [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]


def _table(rows):
    fams = {}
    for r in rows:
        fams.setdefault(r["family"], []).append(r)
    return fams


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", metavar="DIR", help="another checkout to compare against")
    ap.add_argument("--quick", action="store_true", help="fewer seeds")
    ap.add_argument("--repeats", type=int, default=3, help="calls per case (median time)")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        worker(a.quick, a.repeats)
        return 0
    this = os.path.abspath(os.path.join(HERE, ".."))
    runs = [("this", _run(this, a.quick, a.repeats))]
    if a.baseline:
        runs.append(("baseline", _run(os.path.abspath(a.baseline), a.quick, a.repeats)))
    print("| family | checkout | optimal | nodes | QPs | conic solves | median ms |")
    print("|---|---|---|---|---|---|---|")
    tables = [(name, _table(rows)) for name, rows in runs]
    for fam in tables[0][1]:
        for name, tab in tables:
            rs = tab.get(fam, [])
            print(f"| {fam} | {name} | {sum(r['status'] == 'optimal' for r in rs)}/{len(rs)} | "
                  f"{sum(r['nodes'] for r in rs)} | {sum(r['qps'] for r in rs)} | "
                  f"{sum(r['conic'] for r in rs)} | "
                  f"{statistics.median(r['time'] for r in rs) * 1e3:.1f} |")
    if len(runs) == 2:
        for r0, r1 in zip(runs[0][1], runs[1][1], strict=True):
            d0, d1 = r0["distance"], r1["distance"]
            if r0["status"] == r1["status"] == "optimal" and abs(d0 - d1) > 1e-7 * max(d0, d1):
                print(f"DIFFER {r0['family']} / {r0['label']}: {d0!r} against {d1!r}")
        t0 = sum(r["time"] for r in runs[0][1])
        t1 = sum(r["time"] for r in runs[1][1])
        print(f"total time: this {t0:.2f} s, baseline {t1:.2f} s ({t1 / t0:.1f}×)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
