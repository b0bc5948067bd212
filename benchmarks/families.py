"""Instance families and timing helpers shared by the benchmarks (fixed seeds, no I/O).

``benchmarks/projection.py`` (the issue-7 suite against SCIP and Gurobi) and
``benchmarks/engine_nodes.py`` (the general engine's cost per node) draw their cases from here,
so that a family means the same sets in both. Families also used by the tests live in
``tests/oracle.py`` and are re-exported.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

from oracle import enclosing_ellipsoids, random_spd, rotated_spd  # noqa: E402

import proxreg as pr  # noqa: E402

__all__ = ["remove_boxes", "enclosed_case", "swiss_cheese", "obstacle_case", "ellipsoid_cluster",
           "enclosing_ellipsoids", "outside_polytope", "decoy_union", "tie_cases", "transform",
           "halfspace_unions", "overlapping_obstacles", "ball_minus_boxes", "ellipsoid_ties",
           "outside_ellipsoid_halfspace", "mixed_holes",
           "VARIANTS", "with_variants", "fisher", "random_spd", "rotated_spd", "thousand_leaves",
           "time_median", "fmt", "TOUR", "tour_timings"]


# -- families -----------------------------------------------------------------------------------
def enclosed_case(rng, n, m):
    """The origin (jittered) inside at least one of ``m`` overlapping balls, in a far box."""
    K = pr.Box(-4 * np.ones(n), 4 * np.ones(n))
    for j in range(m):
        c = rng.normal(size=n) * (0.15 if j == 0 else 0.5)
        K = K - pr.Ball(c, rng.uniform(0.5, 1.0))
    return K, rng.normal(size=n) * 0.05


def swiss_cheese(rng, n, m):
    """``[-1, 1]^n`` minus ``m`` round holes."""
    K = pr.Box(-np.ones(n), np.ones(n))
    holes = []
    for _ in range(m):
        h = pr.Ball(rng.uniform(-1, 1, n), rng.uniform(0.05, 0.3))
        holes.append(h)
        K = K - h
    K._holes = holes  # for placing points
    return K


def remove_boxes(K, rng, m, spread, half):
    """``K`` minus ``m`` boxes centred in ``[-spread, spread]^n``, half widths in ``half``.

    Returns the set and the obstacles (in the order drawn).
    """
    n = K.dim
    obs = []
    for _ in range(m):
        c = rng.uniform(-spread, spread, n)
        b = pr.Box(c - rng.uniform(*half, n), c + rng.uniform(*half, n))
        obs.append(b)
        K = K - b
    return K, obs


def obstacle_case(rng, n, m):
    """``[-2, 2]^n`` minus ``m`` boxes; the point inside one obstacle."""
    K, obs = remove_boxes(pr.Box(-2 * np.ones(n), 2 * np.ones(n)), rng, m, 2, (0.1, 0.6))
    o = obs[int(rng.integers(m))]
    return K, o.lo + rng.uniform(0.2, 0.8, n) * (o.hi - o.lo)


def ellipsoid_cluster(rng, n, m):
    """A box minus ``m`` rotated ellipsoids around the origin."""
    K = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    for _ in range(m):
        K = K - pr.Ellipsoid(rng.normal(size=n) * 0.3, random_spd(rng, n, 1.0, 6.0))
    return K, rng.normal(size=n) * 0.05


def outside_polytope(rng, n, rows):
    """The closure of the outside of a polytope with ``rows`` facets; the point inside."""
    A = rng.standard_normal((rows, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    return pr.Complement(pr.Polytope(A, rng.uniform(0.8, 1.5, rows))), rng.normal(size=n) * 0.1


def decoy_union(rng, n, m, near=3):
    """``m`` far decoys (balls, boxes, boxes minus balls) and ``near`` pieces near the origin."""
    members = []
    for j in range(m):
        c = rng.uniform(-3, 3, n)
        c *= rng.uniform(8, 30) / np.linalg.norm(c)
        kind = j % 3
        if kind == 0:
            members.append(pr.Ball(c, rng.uniform(0.5, 2.0)))
        elif kind == 1:
            members.append(pr.Box(c - rng.uniform(0.3, 1.5, n), c + rng.uniform(0.3, 1.5, n)))
        else:
            members.append(pr.Box(c - 1.0, c + 1.0) - pr.Ball(c, 0.8))
    for _ in range(near):
        c = rng.uniform(-1, 1, n) * 1.5
        b = pr.Box(c - rng.uniform(0.2, 0.8, n), c + rng.uniform(0.2, 0.8, n))
        if rng.random() < 0.5:
            b = b - pr.Ball(c, 0.2)
        members.insert(int(rng.integers(len(members) + 1)), b)
    return pr.Union(*members), rng.normal(size=n) * 0.2


def tie_cases():
    """Ties and tangencies: equidistant answers, tangent holes, coincident faces."""
    out = []
    out.append((pr.Box([-2, -2, -2], [2, 2, 2]) - pr.Ball([0, 0, 0], 1.0), [0.0, 0.0, 0.0]))
    K = (pr.Box([-2, -2, -2], [2, 2, 2]) - pr.Ball([0, 0, 0], 1.0) - pr.Ball([1, 0, 0], 0.4)
         - pr.Ball([-1, 0, 0], 0.4) - pr.Ball([0, 1, 0], 0.4) - pr.Ball([0, -1, 0], 0.4))
    out.append((K, [0.0, 0.0, 0.0]))
    K = pr.Box([-3, -3], [3, 3]) - pr.Ball([-1, 0], 1.0) - pr.Ball([1, 0], 1.0)
    out.append((K, [0.3, 0.05]))
    out.append((pr.Ball([-1, 0], 1.0) | pr.Ball([1, 0], 1.0), [0.0, 0.3]))
    out.append((pr.Ball([-1, 0, 0], 1.0) | pr.Ball([1, 0, 0], 1.0), [0.0, 0.0, 2.0]))
    K = pr.Box([-1, -1], [1, 1]) - pr.Box([-1, -0.5], [0, 0.5]) - pr.Box([0, -0.5], [1, 0.5])
    out.append((K, [0.3, 0.1]))
    out.append((pr.Box(-np.ones(4), np.ones(4)) - pr.Box(-0.5 * np.ones(4), 0.5 * np.ones(4)),
                np.zeros(4)))
    K = pr.Box(-2 * np.ones(3), 2 * np.ones(3))
    for c in np.vstack([np.eye(3), -np.eye(3)]):
        K = K - pr.Ball(0.6 * c, 0.75)
    out.append((K, np.zeros(3)))
    return out


def halfspace_unions(rng, n, k):
    """``[-2, 2]^n`` ∩ ``k`` unions of two half-spaces ``a·y <= -0.3`` (unit ``a``); the point
    near the origin violates every union, and the optimum combines faces of several."""
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    for _ in range(k):
        a1, a2 = rng.standard_normal(n), rng.standard_normal(n)
        K = K & (pr.Halfspace(a1 / np.linalg.norm(a1), -0.3)
                 | pr.Halfspace(a2 / np.linalg.norm(a2), -0.3))
    return K, rng.normal(size=n) * 0.05


def overlapping_obstacles(rng, n, m, inside=3):
    """``[-2, 2]^n`` minus ``m`` boxes, ``inside`` of which overlap around the point."""
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    x = rng.uniform(-1, 1, n)
    for j in range(m):
        c = x + rng.uniform(-0.3, 0.3, n) if j < inside else rng.uniform(-2, 2, n)
        K = K - pr.Box(c - rng.uniform(0.1, 0.6, n), c + rng.uniform(0.1, 0.6, n))
    return K, x


def ball_minus_boxes(rng, n, m):
    """A ball of radius 2 minus ``m`` boxes; the point inside the first one."""
    K = pr.Ball(np.zeros(n), 2.0)
    first = None
    for _ in range(m):
        c = rng.uniform(-1.2, 1.2, n)
        b = pr.Box(c - rng.uniform(0.1, 0.6, n), c + rng.uniform(0.1, 0.6, n))
        first = b if first is None else first
        K = K - b
    return K, first.lo + rng.uniform(0.2, 0.8, n) * (first.hi - first.lo)


def ellipsoid_ties(rng, n):
    """A box minus two mirror-image ellipsoid holes, the point midway (two equal answers)."""
    S = rotated_spd(rng, n, 0.4, 0.8)
    e = np.zeros(n)
    e[0] = 0.3
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n)) - pr.Ellipsoid(e, S) - pr.Ellipsoid(-e, S)
    return K, np.zeros(n)


def outside_ellipsoid_halfspace(rng, n):
    """The outside of a rotated ellipsoid ∩ a half-space near its centre; the point inside."""
    c = rng.uniform(-1, 1, n)
    a = rng.standard_normal(n)
    a /= np.linalg.norm(a)
    K = pr.Complement(pr.Ellipsoid(c, rotated_spd(rng, n, 0.3, 2.0))) & pr.Halfspace(
        a, float(a @ c) + 0.2)
    return K, c + rng.normal(size=n) * 0.1


def mixed_holes(rng, n, m):
    """``[-3, 3]^n`` minus ``m`` alternating balls and boxes overlapping around the point."""
    K = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    for j in range(m):
        c = rng.normal(size=n) * 0.4
        K = K - (pr.Ball(c, rng.uniform(0.5, 1.0)) if j % 2 else
                 pr.Box(c - rng.uniform(0.3, 0.8, n), c + rng.uniform(0.3, 0.8, n)))
    return K, rng.normal(size=n) * 0.05


def fisher(rng, n, cond):
    """A Fisher-like metric: random rotation, eigenvalues log-spaced over ``cond``."""
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return (V * np.logspace(-math.log10(cond), 0.0, n)) @ V.T


def transform(K, s: float, t: float):
    """The image of ``K`` under ``y -> s y + t`` (every coordinate shifted by ``t``)."""
    if isinstance(K, pr.Union):
        return pr.Union(*[transform(c, s, t) for c in K.sets])
    if isinstance(K, pr.Intersection):
        return pr.Intersection(*[transform(c, s, t) for c in K.sets])
    if isinstance(K, pr.Complement):
        return pr.Complement(transform(K.set, s, t))
    n = K.dim
    tv = np.full(n, float(t))
    if isinstance(K, pr.Ball):
        return pr.Ball(K.center * s + tv, K.radius * s)
    if isinstance(K, pr.Box):
        return pr.Box(K.lo * s + tv, K.hi * s + tv)
    if isinstance(K, pr.Halfspace):
        return pr.Halfspace(K.a, K.b * s + float(K.a @ tv))
    if isinstance(K, pr.Polytope):
        return pr.Polytope(K.A, K.b * s + K.A @ tv)
    if isinstance(K, pr.Ellipsoid):
        return pr.Ellipsoid(K.center * s + tv, K.shape / s**2)
    if isinstance(K, pr.Quadratic):  # f((y - t)/s)
        Q, q, c = K.Q / s**2, K.q / s, K.c
        return pr.Quadratic(Q, q - 2 * Q @ tv, float(tv @ Q @ tv - q @ tv + c))
    raise TypeError(type(K).__name__)


VARIANTS = (("", 1.0, 0.0), (" ×1e-3", 1e-3, 0.0), (" ×1e3", 1e3, 0.0), (" +1e3", 1.0, 1e3))


def with_variants(cases, quick):
    out = []
    for fam, K, x in cases:
        for tag, s, t in (VARIANTS if not quick else VARIANTS[:1] + VARIANTS[2:3]):
            if tag:
                out.append((fam + tag, transform(K, s, t), x * s + t, s))
            else:
                out.append((fam, K, x, 1.0))
    return out


def thousand_leaves(rng, n=50, holes=600, boxes=399):
    """A 50-D box minus ``holes`` balls and ``boxes`` boxes."""
    hs = [pr.Ball(rng.uniform(-2, 2, n), rng.uniform(0.5, 1.0)) for _ in range(holes)]
    bs = []
    for _ in range(boxes):
        c = rng.uniform(-2.5, 2.5, n)
        bs.append(pr.Box(c - rng.uniform(0.2, 0.5, n), c + rng.uniform(0.2, 0.5, n)))
    K = pr.Intersection(pr.Box(-3 * np.ones(n), 3 * np.ones(n)),
                        *[pr.Complement(h) for h in hs], *[~b for b in bs])
    return K, hs, bs


# -- timing -------------------------------------------------------------------------------------
def fmt(t):
    """A time in seconds as µs, ms or s (``n/a`` when not finite), for the benchmark tables."""
    if not math.isfinite(t):
        return "n/a"
    if t < 1e-3:
        return f"{t * 1e6:.0f} µs"
    return f"{t * 1e3:.2f} ms" if t < 1 else f"{t:.2f} s"


def time_median(fn, repeats):
    """Median wall time of ``repeats`` calls of ``fn`` and its last result."""
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), out


TOUR = ("import proxreg\n"
        "K = proxreg.Box([-2, -2], [2, 2]) - (proxreg.Ball([-0.5, 0], 0.9) "
        "| proxreg.Ball([0.6, 0.2], 0.8))\n"
        "r = proxreg.project(K, [0.1, 0.1])\n")
"""The README tour set (a 2-D box minus two overlapping balls) and its first projection."""

_COLD = """
import time
t0 = time.perf_counter()
import numpy
t1 = time.perf_counter()
{tour}t2 = time.perf_counter()
assert r.success
print(t1 - t0, t2 - t1, int("scipy" in __import__("sys").modules))
"""


def tour_timings(runs=5, warm_calls=2000):
    """The README tour set: cold (fresh processes) and warm, in microseconds and milliseconds.

    Cold is a fresh interpreter per run: ``import numpy`` is timed on its own, then ``import
    proxreg`` + building the set + the first projection. Bytecode is compiled once beforehand
    into a private cache (as an installed package has it; this machine sets
    ``PYTHONDONTWRITEBYTECODE``), and the same runs are repeated without any bytecode cache
    (every module compiled from source). Warm: the median over ``warm_calls`` later calls.
    """
    import tempfile

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [os.path.join(HERE, "..")] + [p for p in os.environ.get("PYTHONPATH", "").split(
            os.pathsep) if p])}
    code = _COLD.format(tour=TOUR)
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        cached = {k: v for k, v in env.items() if k != "PYTHONDONTWRITEBYTECODE"}
        cached["PYTHONPYCACHEPREFIX"] = cache
        source = {**env, "PYTHONDONTWRITEBYTECODE": "1"}
        source.pop("PYTHONPYCACHEPREFIX", None)
        subprocess.run([sys.executable, "-c", code], env=cached, check=True,
                       capture_output=True)  # fills the bytecode cache
        for tag, e in (("cached", cached), ("source", source)):
            rows = []
            for _ in range(runs):
                res = subprocess.run([sys.executable, "-c", code], capture_output=True,
                                     text=True, env=e, check=True)
                a, b, sc = res.stdout.split()
                rows.append((float(a), float(b), bool(int(sc))))
            out[tag] = {"numpy_s": statistics.median(r[0] for r in rows),
                        "proxreg_s": statistics.median(r[1] for r in rows),
                        "total_s": statistics.median(r[0] + r[1] for r in rows),
                        "all_s": [r[0] + r[1] for r in rows],
                        "scipy_imported": any(r[2] for r in rows)}
    ns: dict = {}
    exec(TOUR, ns)  # noqa: S102 - our own snippet
    K, ppr = ns["K"], ns["proxreg"]
    x = np.array([0.1, 0.1])
    ts = []
    for _ in range(warm_calls):
        t0 = time.perf_counter()
        r = ppr.project(K, x)
        ts.append(time.perf_counter() - t0)
    inside = np.array([1.8, -1.8])
    ti = []
    for _ in range(warm_calls):
        t0 = time.perf_counter()
        ppr.project(K, inside)
        ti.append(time.perf_counter() - t0)
    out.update({"warm_median_s": statistics.median(ts), "warm_nodes": r.nodes,
                "inside_median_s": statistics.median(ti)})
    return out
