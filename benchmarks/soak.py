"""Random set trees against SCIP: a soak test of certificates, crashes and scale invariance.

Usage::

    python benchmarks/soak.py --seed 1 --cases 150              # 2–4-D trees against SCIP
    python benchmarks/soak.py --seed 5 --cases 120 --metric     # in a random SPD metric
    python benchmarks/soak.py --seed 8 --cases 60 --dims 5,6    # in 5-6-D
    python benchmarks/soak.py --seed 1 --cases 150 --variants   # ×1e3, ×1e-3, +1e3, ×1e3+1e3
    python benchmarks/soak.py --seed 1 --cases 150 --variants --moves 1e6,+1e6,1e-6
    python benchmarks/soak.py --seed 61 --cases 150 --case 12   # one case, with its JSON
    python benchmarks/soak.py --seed 9 --cases 100 --limits     # also under tight limits/gaps

Each case is ``[-3, 3]^n ∩ T`` (n in ``--dims``, 2–4 by default) for a random tree ``T`` of
depth 3 (balls, boxes, rotated ellipsoids and half-spaces, some complemented, joined by unions,
intersections and differences) and a random point. proxreg runs with default options (a 10 s
limit). Flagged:

* ``CRASH``: ``project`` raised anything but a :class:`proxreg.ProxregError`;
* ``WRONG``: certified (or a lower bound) above SCIP's certified optimum, or EMPTY where SCIP
  finds a point (SCIP's point counts only when it is in the set to 1e-8);
* ``INFEASIBLE``: a certified point outside the set (the independent membership test of
  ``tests/oracle.py``, 1e-7);
* with ``--variants``: ``STATUS`` / ``DIST``: a moved copy (``families.transform``) whose status
  differs from the original's, or whose certified distance is not ``s`` times it (1e-6);
* ``UNCERT``: a limit status (time or nodes) where SCIP certifies an optimum;
* with ``--limits``: ``WRONG`` also when, under a node limit of 1, 3 or 12, a 3 ms time limit,
  ``rel_gap=0.2`` or ``abs_gap=0.05``, a bound exceeds SCIP's optimum, a point is outside K or
  nearer than it, an OPTIMAL answer is farther than the gap asked for, or EMPTY is claimed;
* ``SLOW``: over 1 s.

It prints one line per flag and a summary; the exit status is 1 when anything but ``SLOW`` was
flagged. Failing cases are printed as ``proxreg.io`` JSON with their point, ready to reproduce.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from pathlib import Path

import numpy as np

sys.path[:0] = [str(Path(__file__).parent), str(Path(__file__).parent.parent / "tests")]

from families import transform  # noqa: E402
from oracle import member_violation, random_spd, scip_project  # noqa: E402

import proxreg as pr  # noqa: E402

KINDS = ("ball", "box", "box", "ellipsoid", "halfspace")
"""The leaves a random tree draws from (a box twice as often); pass fewer to ``tree``."""


def leaf(rng, n, kinds=KINDS):
    kind = rng.choice(list(kinds))
    c = rng.uniform(-1.5, 1.5, n)
    if kind == "ball":
        return pr.Ball(c, rng.uniform(0.3, 1.2))
    if kind == "box":
        h = rng.uniform(0.2, 1.0, n)
        return pr.Box(c - h, c + h)
    if kind == "ellipsoid":
        A = rng.normal(size=(n, n))
        return pr.Ellipsoid(c, A @ A.T / n + 0.5 * np.eye(n))
    a = rng.normal(size=n)
    return pr.Halfspace(a, float(a @ c))


def tree(rng, n, depth, kinds=KINDS):
    if depth == 0 or rng.uniform() < 0.3:
        lf = leaf(rng, n, kinds)
        if rng.uniform() < 0.3 and not isinstance(lf, pr.Halfspace):
            return pr.Complement(lf)
        return lf
    op = rng.choice(["union", "intersection", "difference", "difference"])
    kids = [tree(rng, n, depth - 1, kinds) for _ in range(int(rng.integers(2, 4)))]
    if op == "union":
        return pr.Union(*kids)
    if op == "intersection":
        return pr.Intersection(*kids)
    return kids[0] - (pr.Union(*kids[1:]) if len(kids) > 2 else kids[1])


def dump(K, x) -> str:
    return json.dumps({"set": K.to_dict(), "x": np.asarray(x).tolist()})


LIMITS = ({"max_nodes": 1}, {"max_nodes": 3}, {"max_nodes": 12}, {"time_limit": 0.003},
          {"rel_gap": 0.2}, {"abs_gap": 0.05})


def limited(i, K, x, G, d, flags):
    """The same case under tight limits and loose gaps (``LIMITS``): every answer must stay
    honest against SCIP's certified optimum ``d`` -- a lower bound at most ``d``, a point in K
    no nearer than ``d``, a certificate only within the gap asked for, EMPTY only if SCIP
    found the set empty."""
    tol = 1e-6 * (1 + (d if math.isfinite(d) else 0.0))
    for opts in LIMITS:
        try:
            r = pr.project(K, x, metric=G, **({"time_limit": 10} | opts))
        except pr.ProxregError:
            continue
        except Exception as exc:  # noqa: BLE001 - a crash is what this looks for
            flags.append(("CRASH", i, f"{opts} {type(exc).__name__}: {exc}", dump(K, x)))
            continue
        bad = []
        if r.status is pr.Status.EMPTY and math.isfinite(d):
            bad.append("EMPTY")
        if r.lower_bound > d + tol:
            bad.append(f"bound {r.lower_bound} above {d}")
        if np.all(np.isfinite(r.x)):
            if member_violation(K, r.x[None])[0] > max(1e-7, 2 * r.feas_tol):
                bad.append("point outside K")
            elif r.distance < d - tol:
                bad.append(f"point at {r.distance} nearer than {d}")
        if r.status is pr.Status.OPTIMAL and math.isfinite(d):
            allowed = max(opts.get("abs_gap", 0.0), opts.get("rel_gap", 1e-7) * r.distance)
            if r.distance > d + allowed + tol:
                bad.append(f"OPTIMAL at {r.distance} beyond the gap asked ({d} + {allowed})")
        if bad:
            flags.append(("WRONG", i, f"{opts}: {r.status.value}: " + "; ".join(bad), dump(K, x)))


def against_scip(i, K, x, G, r, flags, limits=False):
    y, d, st = scip_project(K, x, metric=G, time_limit=20, rng=np.random.default_rng(i))
    if st not in ("optimal", "infeasible"):
        return "scip-unsolved"
    if y is not None and member_violation(K, y[None])[0] > 1e-8:
        return "scip-bad-point"
    if limits:
        limited(i, K, x, G, d, flags)
    rd = r.distance if r.status is pr.Status.OPTIMAL else math.inf
    if (math.isinf(rd) and math.isinf(d)) or abs(rd - d) <= 1e-6 * (1 + d):
        return "match"
    if r.status not in (pr.Status.OPTIMAL, pr.Status.EMPTY):  # a limit: not wrong, unanswered
        if r.lower_bound > d + 1e-6 * (1 + d):
            flags.append(("WRONG", i, f"{r.status.value}: bound {r.lower_bound} above SCIP's {d}",
                          dump(K, x)))
            return "wrong"
        flags.append(("UNCERT", i, f"{r.status.value} after {r.nodes} nodes (point "
                      f"{r.distance}, bound {r.lower_bound}); SCIP {d}", dump(K, x)))
        return "uncertified"
    if r.lower_bound > d + 1e-6 * (1 + d) or rd > d + 1e-6 * (1 + d):
        flags.append(("WRONG", i, f"proxreg {rd} (bound {r.lower_bound}) SCIP {d}", dump(K, x)))
        return "wrong"
    return "scip-worse"


MOVES = ((1e3, 0.0), (1e-3, 0.0), (1.0, 1e3), (1e3, 1e3))


def parse_moves(text):
    """``"1e3,1e-3,+1e3,1e6+1e6"`` -> ``[(1e3, 0), (1e-3, 0), (1, 1e3), (1e6, 1e6)]``."""
    out = []
    for tok in text.split(","):
        tok = tok.strip()
        if not tok:
            continue
        parts = re.split(r"(?<![eE])\+", tok)  # a "+" not in an exponent
        if len(parts) > 2:
            raise ValueError(tok)
        s, t = (parts[0] or "1", parts[1]) if len(parts) == 2 else (tok, "0")
        out.append((float(s), float(t)))
        if not (out[-1][0] > 0 and all(map(math.isfinite, out[-1]))):
            raise ValueError(tok)
    if not out:
        raise ValueError(text)
    return tuple(out)


def variants(i, K, x, G, r0, flags, moves=MOVES):
    for s, t in moves:
        Kv, xv = transform(K, s, t), s * x + t
        t0 = time.perf_counter()
        try:
            r = pr.project(Kv, xv, time_limit=10, metric=G)
        except pr.ProxregError:
            continue
        except Exception as exc:  # noqa: BLE001 - a crash is what this looks for
            flags.append(("CRASH", i, f"×{s:g}+{t:g} {type(exc).__name__}: {exc}", dump(K, x)))
            continue
        if time.perf_counter() - t0 > 1:
            flags.append(("SLOW", i, f"×{s:g}+{t:g} {time.perf_counter() - t0:.2f} s, "
                          f"{r.nodes} nodes", dump(K, x)))
        if r.status is not r0.status:
            flags.append(("STATUS", i, f"×{s:g}+{t:g} {r.status.value} against "
                          f"{r0.status.value}", dump(K, x)))
        elif r.status is pr.Status.OPTIMAL and abs(r.distance - s * r0.distance) > 1e-6 * s * (
                1 + r0.distance):
            flags.append(("DIST", i, f"×{s:g}+{t:g} {r.distance} against {s * r0.distance}",
                          dump(K, x)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--cases", type=int, default=100)
    ap.add_argument("--dims", default="2,4", help="smallest and largest dimension (default 2,4)")
    ap.add_argument("--metric", action="store_true", help="a random SPD metric per case")
    ap.add_argument("--variants", action="store_true",
                    help="also the moved copies (against the original, no SCIP)")
    ap.add_argument("--moves", default="1e3,1e-3,+1e3,1e3+1e3",
                    help="the copies of --variants: comma-separated S (×S), +T (shift by T) or "
                    "S+T (default 1e3,1e-3,+1e3,1e3+1e3; e.g. 1e6,+1e6,1e-6)")
    ap.add_argument("--limits", action="store_true",
                    help="also every case under tight limits and loose gaps (max_nodes 1/3/12, "
                    "time_limit 3 ms, rel_gap 0.2, abs_gap 0.05): bounds and points stay honest")
    ap.add_argument("--case", type=int, default=None, metavar="I",
                    help="run only case I (the same draw as in the full run) and print its JSON")
    a = ap.parse_args(argv)
    try:
        lo, hi = (int(v) for v in a.dims.split(","))
        if not 1 <= lo <= hi:
            raise ValueError
    except ValueError:
        ap.error(f"--dims must be two integers 1 <= LO <= HI, got {a.dims!r}")
    try:
        moves = parse_moves(a.moves)
    except ValueError:
        ap.error(f"--moves must be comma-separated S, +T or S+T with S > 0, got {a.moves!r}")
    if a.case is not None and not 0 <= a.case < a.cases:
        ap.error(f"--case must be in [0, --cases), got {a.case}")
    rng = np.random.default_rng(a.seed)
    flags, counts = [], {}
    t_all = time.perf_counter()
    for i in range(a.cases):
        n = int(rng.integers(lo, hi + 1))
        K = pr.Box(-3 * np.ones(n), 3 * np.ones(n)) & tree(rng, n, 3)
        x = rng.uniform(-2, 2, n)
        G = random_spd(rng, n) if a.metric else None
        if a.case is not None and i != a.case:
            continue
        if a.case is not None:
            print(json.dumps({"set": K.to_dict(), "x": x.tolist(),
                              "metric": None if G is None else G.tolist()}), flush=True)
        first = len(flags)
        t0 = time.perf_counter()
        try:
            r = pr.project(K, x, time_limit=10, metric=G)
        except pr.ProxregError:
            counts["refused"] = counts.get("refused", 0) + 1
            continue
        except Exception as exc:  # noqa: BLE001 - a crash is what this looks for
            flags.append(("CRASH", i, f"{type(exc).__name__}: {exc}", dump(K, x)))
            print(*flags[-1], flush=True)
            continue
        dt = time.perf_counter() - t0
        counts[r.status.value] = counts.get(r.status.value, 0) + 1
        if dt > 1:
            flags.append(("SLOW", i, f"{dt:.2f} s, {r.nodes} nodes ({r.status.value})",
                          dump(K, x)))
        if r.status is pr.Status.OPTIMAL and member_violation(K, r.x[None])[0] > 1e-7:
            flags.append(("INFEASIBLE", i, "certified point outside the set", dump(K, x)))
        if a.variants:
            variants(i, K, x, G, r, flags, moves)
        else:
            v = against_scip(i, K, x, G, r, flags, a.limits)
            counts[v] = counts.get(v, 0) + 1
        for f in flags[first:]:
            print(*f, flush=True)
    print(f"{a.cases} cases in {lo}–{hi}-D, seed {a.seed}{', metric' if a.metric else ''}"
          f"{', variants' if a.variants else ''}, {time.perf_counter() - t_all:.0f} s: "
          + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    bad = [f for f in flags if f[0] != "SLOW"]
    print(f"flags: {len(bad)} (+ {len(flags) - len(bad)} SLOW)")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
