"""Kinds of sets the projection benchmark does not contain, tried as a new user would.

Usage::

    python benchmarks/unseen.py --quick                 # every kind, a few minutes
    python benchmarks/unseen.py --quick --seed 7        # the same kinds, other instances
    python benchmarks/unseen.py --kinds shell,corridors # some kinds only
    python benchmarks/unseen.py --json out.json         # also write the raw numbers

``benchmarks/projection.py`` measures the families issue 7 named, with fixed seeds. This script
draws *other kinds* of sets (spherical shells, points enclosed by mixed ball and box holes, by the
holes of a ball or of a polytope, boxes minus ellipsoids, the outside of an
ellipsoid, balls minus boxes, polytopes minus balls, gaps between boxes, unions of polytopes and of
boxes minus balls, polytope obstacles, corridors, cylinders minus balls, paraboloids, unions of
half-spaces, nested complements, ``CvxpySet`` pieces with holes, weighted metrics, ties of new
kinds, ...), each in several dimensions, with the point placed inside the set, just outside, far
away, on a boundary, in a hole and at a tie, and again scaled by 1e3 and shifted by 1e3. The seed
is a command-line argument: every run can draw fresh instances of every kind.

On every case, in the same run: proxreg with default options (first call and the median of warm
calls), SCIP on the MIQCQP that ``tests/oracle.py`` writes from the set tree (``--scip-time``
limit, 1 thread), optionally Gurobi (``--gurobi``). Per kind it prints the median and worst times,
the ratio of SCIP's median to proxreg's, how many answers are certified (``OPTIMAL``, or ``EMPTY``
where SCIP proves the set infeasible), how many
match SCIP's (or Gurobi's) certified optimum, and it flags every case that is

* ``WRONG``: certified while SCIP's certified optimum is lower, a lower bound above it, a point
  that the independent membership test of ``tests/oracle.py`` rejects, or (``WRONG(brute)``) a
  distance above that of a sampled member of the set;
* ``UNCERT``: any status but ``OPTIMAL``;
* ``REFUSED``: ``project`` raised;
* ``SLOW``: less than 10× faster than SCIP (on a case SCIP certified, with proxreg's answer);
* ``SCALE``: a moved copy (×1e3, +1e3, and with ``--extreme`` ×1e-6, ×1e6, +1e6) whose status
  differs from the original's, or whose certified distance is not the scale times it (1e-6,
  plus twice the tolerance the copy reports it was certified with);
* ``REFTOL``: farther than SCIP's (or Gurobi's) answer whose point lies outside the set by more
  than twice the tolerance proxreg certified with (no evidence: near a cusp such a point buys
  distance);
* ``LOOSE``: certified with a feasibility tolerance (``r.feas_tol``) over 1e-6 of the set's size
  (a shifted ``Quadratic`` whose own evaluation error is that large).
  SCIP is no reference at ×1e-6 (its absolute tolerances are the set's size there): this is.

``--batch M`` instead runs ``project_batch`` on ``M`` points per set against ``project`` point by
point; ``--cli`` sends every set through ``proxreg.io`` JSON and the command line.
``--metric-cond C`` adds every case again in a random metric of condition number ``C``.
``--new5`` … ``--new8`` run the kinds each later sweep added (``--new8``: lenses of many balls,
curved convex leaves with rows and far points, unions of curved pieces with holes, ellipsoidal
shells, an isolated corner of ``n + 1`` holes, JSON with every leaf type, dense convex hulls,
200–500-D, rank-deficient and very eccentric ellipsoids, flat polytopes, points on holes'
boundaries); ``--calls8`` checks call patterns (a metric per call, buffers rewritten in place,
10 000-point batches) and ``--rl8`` proxreg_rl on the sixth sweep's sets.
``--new9``: 1-D sets, polytope holes, the unbounded outside of infinite cylinders, intersections
of 3–4 unions, complements of unions, grids of adjacent boxes, duplicate leaves, points 1e6–1e8
away, metrics of spread 1e8, 1 000–5 000 leaves, triangulations; a kind may carry an exact
distance (a closed form, no solver), then the reference (``INEXACT``: a certified distance more
than 1e-8 from it). ``--nvi9`` checks every projection of ``proxreg.nvi`` iterations on them.
``--new10``: moving obstacles in space-time, intersections of 3–6 ellipsoids, a 50–200-D ball
minus a few mixed holes, obstacle fields of mixed shapes (capped cylinders among them), parking
lots of rotated boxes, unions of slabs, a robot arm's workspace, natural-gradient steps in a
logistic regression's Fisher metric, 10–20-D polytope holes, sensor coverage, range rings,
consecutive points along a path, a CPO-like trust-region step, ellipsoids ∩ a polytope, unions
of ellipsoids and an ellipsoid minus ellipsoids in 10–30-D.
``--new11``: a convex polygonal room minus 10–40 rotated rectangles, mazes (unions of corridor
boxes), configuration spaces minus ellipsoidal and two-joint cylindrical self-collision zones, a
field-of-view cone (``CvxpySet``) minus occluders, unions of convex hulls, off-centre annuli and
points exactly on boundaries, corners and tangencies (exact distances), trust regions ∩ rows minus
obstacles, tiny and huge holes together, points inside 10–30 overlapping holes of four shapes,
500–2 000 holes mostly far, the probability simplex (no interior) and budgets minus holes, a
Gaussian policy's natural-gradient step in its Fisher metric, lidar scans (unions of triangles),
50–200-D budgets, multi-agent separation constraints. ``--variants-only`` (with ``--metric-cond``
or ``--extreme``) runs only the metric cases and the ×1e-6 / ×1e6 / +1e6 copies (with their
originals).

A ``CvxpySet`` cannot be written for SCIP; such cases carry an equivalent twin of oracle leaves
(a 1-norm ball as its 2^n facets, a second-order cone as ``‖y'‖² <= t²`` with ``t >= 0``).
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
import zlib

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))
sys.path.insert(0, HERE)

import oracle  # noqa: E402
from families import fisher, fmt, random_spd, remove_boxes, rotated_spd, transform  # noqa: E402

import proxreg as pr  # noqa: E402

REL, ABS = 1e-6, 1e-7


# -- oracle twin of a second-order cone ----------------------------------------------------------
class IndefiniteQuadratic:
    """``yᵀQy + qᵀy + c <= 0`` with an indefinite ``Q``: a leaf only the SCIP oracle reads.

    Used (at the top level of an intersection, never complemented) to write a second-order cone
    for SCIP. Not a proxreg set.
    """

    def __init__(self, Q, q, c):
        self.Q, self.q, self.c = np.asarray(Q, float), np.asarray(q, float), float(c)
        self.dim = self.Q.shape[0]


_orig_leaf_f, _orig_leaf_box, _orig_bp = oracle._leaf_f, oracle._leaf_box, oracle._boundary_points
_orig_builder_leaf = oracle._Builder.leaf


def _leaf_f(leaf, P):
    if isinstance(leaf, IndefiniteQuadratic):
        f = np.einsum("mi,ij,mj->m", P, leaf.Q, P) + P @ leaf.q + leaf.c
        g = np.linalg.norm(2 * P @ leaf.Q + leaf.q, axis=-1)
        return f / np.maximum(g, 1.0)
    return _orig_leaf_f(leaf, P)


def _leaf_box(leaf):
    if isinstance(leaf, IndefiniteQuadratic):
        return np.full(leaf.dim, -np.inf), np.full(leaf.dim, np.inf)
    if isinstance(leaf, pr.Ellipsoid):  # a singular shape (a cylinder): unbounded along its axes
        w, V = np.linalg.eigh(leaf.shape)
        null = w <= 1e-12 * w.max()
        if null.any():
            free = np.abs(V[:, null]).max(axis=1) > 1e-12
            half = np.sqrt((V[:, ~null] ** 2 / w[~null]) @ np.ones(int((~null).sum())))
            half = np.where(free, np.inf, half)
            return leaf.center - half, leaf.center + half
    return _orig_leaf_box(leaf)


def _boundary_points(leaf, x, rng, m):
    if isinstance(leaf, IndefiniteQuadratic):
        return np.zeros((0, leaf.dim))
    if isinstance(leaf, pr.Ellipsoid):  # a singular shape (a cylinder): its axes at x's place
        w, V = np.linalg.eigh(leaf.shape)
        null = w <= 1e-12 * w.max()
        if null.any():
            Vr, Vn, sr = V[:, ~null], V[:, null], 1 / np.sqrt(w[~null])
            d = x - leaf.center
            U = rng.standard_normal((m, Vr.shape[1]))
            zr = (Vr.T @ d) / sr
            if np.linalg.norm(zr) > 0:
                U = np.vstack([zr, U])
            U /= np.linalg.norm(U, axis=1, keepdims=True)
            T = (Vn.T @ d) + rng.normal(size=(U.shape[0], Vn.shape[1])) * 0.5 * sr.max()
            T[0] = Vn.T @ d
            return leaf.center + (U * sr) @ Vr.T + T @ Vn.T
    return _orig_bp(leaf, x, rng, m)


def _builder_leaf(self, s, z, comp):
    if isinstance(s, IndefiniteQuadratic):
        if z is not None or comp:
            raise TypeError("an indefinite quadratic only at the top level, not complemented")
        lo, hi = self.ylo, self.yhi
        mag = np.maximum(np.abs(lo), np.abs(hi))
        lin_lo = float(np.sum(np.minimum(s.q * lo, s.q * hi)))
        lin_hi = float(np.sum(np.maximum(s.q * lo, s.q * hi)))
        quad = float(mag @ np.abs(s.Q) @ mag)
        self.api.quad(s.Q, s.q, s.c, self.y, 1, None, s.c + lin_lo - quad, s.c + lin_hi + quad)
        return
    _orig_builder_leaf(self, s, z, comp)


oracle._leaf_f, oracle._leaf_box, oracle._boundary_points = _leaf_f, _leaf_box, _boundary_points
oracle._Builder.leaf = _builder_leaf


# -- building blocks -------------------------------------------------------------------------------
def _unit(rng, n):
    u = rng.standard_normal(n)
    return u / np.linalg.norm(u)


def _rotation(rng, n):
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return V


def rotated_box(rng, c, half):
    """A randomly rotated box (a polytope with 2n facets) centred at ``c``."""
    n = c.size
    V = _rotation(rng, n)
    A = np.vstack([V.T, -V.T])
    return pr.Polytope(A, np.r_[half, half] + A @ c)


def random_polytope(rng, c, r_lo, r_hi, rows):
    """A polytope around ``c`` with unit facet normals at distances in ``[r_lo, r_hi]``."""
    n = c.size
    A = rng.standard_normal((rows, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    return pr.Polytope(A, rng.uniform(r_lo, r_hi, rows) + A @ c)


def simplex(rng, c, r):
    """A random simplex (n + 1 facets) containing the ball of radius ``r`` around ``c``."""
    n = c.size
    A = rng.standard_normal((n + 1, n))
    A -= A.mean(axis=0)  # normals that positively span: bounded
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    return pr.Polytope(A, r + A @ c)


def l1_ball(c, r):
    """The 1-norm ball as a CvxpySet, with its 2^n-facet twin for the oracle."""
    import cvxpy as cp

    n = c.size
    y = cp.Variable(n)
    K = pr.CvxpySet(y, [cp.norm(y - c, 1) <= r])
    S = np.array(np.meshgrid(*[[-1.0, 1.0]] * n)).reshape(n, -1).T
    return K, pr.Polytope(S, r + S @ c)


def soc(n, apex, scale=1.0):
    """``{‖y' - apex'‖ <= scale (y_n - apex_n)}`` as a CvxpySet, and its oracle twin."""
    import cvxpy as cp

    y = cp.Variable(n)
    K = pr.CvxpySet(y, [cp.norm(y[:-1] - apex[:-1]) <= scale * (y[-1] - apex[-1])])
    Q = np.eye(n)
    Q[-1, -1] = -scale**2
    q = -2 * Q @ apex
    c = float(apex @ Q @ apex)
    e = np.zeros(n)
    e[-1] = -1.0
    twin = pr.Intersection(pr.Halfspace(e, -apex[-1]), pr.Box(np.full(n, -1e3), np.full(n, 1e3)))
    return K, (twin, IndefiniteQuadratic(Q, q, c))


def _member_near(K, x0, rng, spread, tries=200):
    for _ in range(tries):
        y = x0 + rng.normal(size=x0.size) * spread
        if K.contains(y):
            return y
    return x0


# -- kinds -----------------------------------------------------------------------------------------
# Each kind is a function (rng, n) -> list of (placement, K, x, twin or None); dims per kind below.
def k_shell(rng, n):
    c = rng.uniform(-1, 1, n)
    R = rng.uniform(1.5, 3.0)
    r = R * rng.uniform(0.3, 0.8)
    off = _unit(rng, n) * rng.uniform(0.0, 0.5) * (R - r)
    K = pr.Ball(c, R) - pr.Ball(c + off, r)
    u = _unit(rng, n)
    return [("in the hole", K, c + off + rng.normal(size=n) * 0.1 * r, None),
            ("outside, near", K, c + u * R * 1.05, None),
            ("far away", K, c + u * R * 40, None),
            ("on the inner sphere", K, c + off + u * r, None),
            ("in the shell", K, c + off + u * 0.5 * (r + R - np.linalg.norm(off)), None)]


def k_shell_tie(rng, n):
    c = rng.uniform(-1, 1, n)
    K = pr.Ball(c, 2.0) - pr.Ball(c, 1.0)
    return [("concentric, at the centre", K, c.copy(), None)]


def k_box_minus_ellipsoids(rng, n):
    K = pr.Box(-np.ones(n), np.ones(n))
    holes = []
    for _ in range(int(rng.integers(2, 6))):
        E = pr.Ellipsoid(rng.uniform(-0.7, 0.7, n), rotated_spd(rng, n, 0.15, 0.5))
        holes.append(E)
        K = K - E
    h = holes[0]
    return [("in a hole", K, h.center + rng.normal(size=n) * 0.03, None),
            ("outside the box", K, rng.uniform(-1, 1, n) + 1.5 * _unit(rng, n), None)]


def k_outside_ellipsoid(rng, n):
    c = rng.uniform(-1, 1, n)
    E = pr.Ellipsoid(c, rotated_spd(rng, n, 0.3, 2.0))
    K = pr.Complement(E)
    return [("inside, near the centre", K, c + rng.normal(size=n) * 0.05, None),
            ("at the centre", K, c.copy(), None)]


def k_outside_ellipsoid_halfspace(rng, n):
    c = rng.uniform(-1, 1, n)
    E = pr.Ellipsoid(c, rotated_spd(rng, n, 0.3, 2.0))
    a = _unit(rng, n)
    K = pr.Complement(E) & pr.Halfspace(a, float(a @ c) + 0.2)
    return [("inside the ellipsoid", K, c + rng.normal(size=n) * 0.1, None)]


def k_ball_minus_boxes(rng, n):
    K, obs = remove_boxes(pr.Ball(np.zeros(n), 2.0), rng, int(rng.integers(3, 9)), 1.2,
                          (0.1, 0.6))
    o = obs[0]
    return [("in an obstacle", K, o.lo + rng.uniform(0.2, 0.8, n) * (o.hi - o.lo), None),
            ("outside the ball", K, _unit(rng, n) * 2.5, None)]


def k_polytope_minus_balls(rng, n):
    P = random_polytope(rng, np.zeros(n), 1.0, 2.0, 2 * n + 4)
    K = P
    holes = []
    for _ in range(int(rng.integers(2, 7))):
        h = pr.Ball(rng.uniform(-0.8, 0.8, n), rng.uniform(0.2, 0.6))
        holes.append(h)
        K = K - h
    return [("in a hole", K, holes[0].center + rng.normal(size=n) * 0.05, None),
            ("outside the polytope", K, _unit(rng, n) * 3.0, None)]


def k_box_gap(rng, n):
    """A grid of boxes with gaps; the point in a gap (equidistant between two, jittered)."""
    boxes = []
    g = 0.2
    for i in range(3):
        lo = np.full(n, -1.0)
        hi = np.full(n, 1.0)
        lo[0], hi[0] = -3 + 2 * i + g / 2, -1 + 2 * i - g / 2
        boxes.append(pr.Box(lo, hi))
    x = np.zeros(n)
    x[0] = -1 + 1e-3 * rng.uniform(-1, 1)
    x[1:] = rng.uniform(-0.5, 0.5, n - 1)
    return [("in a gap", pr.Union(*boxes), x, None),
            ("at the gap's middle (tie)", pr.Union(*boxes), np.r_[-1.0, x[1:]], None)]


def k_union_polytopes(rng, n):
    mem = [simplex(rng, rng.uniform(-2, 2, n), rng.uniform(0.3, 0.8))
           for _ in range(int(rng.integers(3, 9)))]
    K = pr.Union(*mem)
    return [("between them", K, rng.uniform(-1, 1, n), None),
            ("far away", K, _unit(rng, n) * 30, None)]


def k_union_box_minus_ball(rng, n):
    mem, hs = [], []
    for _ in range(int(rng.integers(2, 5))):
        c = rng.uniform(-2, 2, n)
        h = pr.Ball(c + rng.normal(size=n) * 0.1, rng.uniform(0.3, 0.7))
        hs.append(h)
        mem.append(pr.Box(c - 0.8, c + 0.8) - h)
    K = pr.Union(*mem)
    return [("in a hole", K, hs[0].center + rng.normal(size=n) * 0.02, None),
            ("between rooms", K, rng.uniform(-2, 2, n), None)]


def k_polytope_obstacles(rng, n):
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    obs = []
    for j in range(int(rng.integers(3, 10))):
        c = rng.uniform(-1.5, 1.5, n)
        o = (rotated_box(rng, c, rng.uniform(0.2, 0.6, n)) if j % 2 else
             simplex(rng, c, rng.uniform(0.2, 0.5)))
        obs.append((o, c))
        K = K - o
    o, c = obs[0]
    return [("in an obstacle", K, c + rng.normal(size=n) * 0.02, None),
            ("outside the box", K, np.full(n, 2.5), None)]


def k_corridors(rng, n):
    """A union of thin rotated slabs (corridors through the origin's neighbourhood)."""
    mem = []
    for _ in range(int(rng.integers(2, 6))):
        c = rng.uniform(-1, 1, n)
        half = np.full(n, 2.0)
        half[int(rng.integers(n))] = 0.05
        mem.append(rotated_box(rng, c, half))
    K = pr.Union(*mem)
    return [("off the corridors", K, rng.uniform(-1, 1, n), None)]


def k_cylinder_minus_balls(rng, n):
    P = np.diag([1.0] * (n - 1) + [0.0]) / 1.5**2
    cyl = pr.Ellipsoid(np.zeros(n), P)
    K = cyl & pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    hs = []
    for _ in range(int(rng.integers(2, 5))):
        h = pr.Ball(rng.uniform(-1, 1, n) * np.r_[np.ones(n - 1), 2.0], rng.uniform(0.3, 0.7))
        hs.append(h)
        K = K - h
    twin_cyl = pr.Quadratic(P, -2 * P @ np.zeros(n), -1.0)
    twin = twin_cyl & pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    for h in hs:
        twin = twin - h
    return [("in a hole", K, hs[0].center + rng.normal(size=n) * 0.05, twin),
            ("outside the cylinder", K, np.r_[np.full(n - 1, 2.0), 0.5], twin)]


def k_paraboloid(rng, n):
    """``y_n >= ‖y'‖²`` minus a ball; and its outside."""
    Q = np.diag([1.0] * (n - 1) + [0.0])
    q = np.zeros(n)
    q[-1] = -1.0
    par = pr.Quadratic(Q, q, 0.0)
    hole = pr.Ball(np.r_[np.zeros(n - 1), 1.0] + rng.normal(size=n) * 0.1, 0.5)
    return [("in the hole", par - hole, hole.center + rng.normal(size=n) * 0.02, None),
            ("outside the paraboloid, inside it", pr.Complement(par),
             np.r_[rng.normal(size=n - 1) * 0.2, 1.5], None)]


def k_halfspace_unions(rng, n):
    """An intersection of k unions of two half-spaces (2^k pieces), inside a box."""
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    for _ in range(int(rng.integers(3, 7))):
        a1, a2 = _unit(rng, n), _unit(rng, n)
        K = K & (pr.Halfspace(a1, -0.3) | pr.Halfspace(a2, -0.3))
    return [("at the origin", K, rng.normal(size=n) * 0.05, None)]


def k_nested_complement(rng, n):
    """``B1 - (B2 - ball)``, and one level deeper ``B1 - (B2 - (B3 - ball))``."""
    B1 = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    B2 = pr.Box(-np.ones(n), np.ones(n))
    ball = pr.Ball(rng.uniform(-0.3, 0.3, n), rng.uniform(0.4, 0.8))
    K1 = B1 - (B2 - ball)
    B3 = pr.Box(-0.6 * np.ones(n), 0.6 * np.ones(n))
    K2 = B1 - (B2 - (B3 - ball))
    x = rng.uniform(0.6, 0.95, n) * np.sign(rng.uniform(-1, 1, n))
    inner = np.clip(ball.center + 1.2 * ball.radius * _unit(rng, n), -0.55, 0.55)
    return [("in the removed shell", K1, x, None),
            ("deeper, in the inner box", K2, inner, None)]


def k_l1_minus_ball(rng, n):
    c = rng.uniform(-0.2, 0.2, n)
    K1, twin1 = l1_ball(c, 1.5)
    h = pr.Ball(c + rng.normal(size=n) * 0.1, 0.5)
    return [("in the hole", K1 - h, h.center + rng.normal(size=n) * 0.02, twin1 - h),
            ("outside", K1 - h, c + 2.0 * _unit(rng, n), twin1 - h)]


def k_cone_minus_ball(rng, n):
    apex = np.zeros(n)
    K, (tw, iq) = soc(n, apex)
    h = pr.Ball(np.r_[np.zeros(n - 1), 1.5] + rng.normal(size=n) * 0.05, 0.4)
    Kh = (K & pr.Box(-3 * np.ones(n), 3 * np.ones(n))) - h
    twin = pr.Intersection(tw, pr.Box(-3 * np.ones(n), 3 * np.ones(n)), pr.Complement(h))
    twin._iq = iq
    return [("in the hole", Kh, h.center + rng.normal(size=n) * 0.02, twin),
            ("outside the cone", Kh, np.r_[np.full(n - 1, 1.0), 0.3], twin)]


def k_metric_box_minus_balls(rng, n):
    K = pr.Box(-1.5 * np.ones(n), 1.5 * np.ones(n))
    hs = []
    for _ in range(int(rng.integers(1, 4))):
        h = pr.Ball(rng.uniform(-1, 1, n), rng.uniform(0.3, 0.9))
        hs.append(h)
        K = K - h
    W = fisher(rng, n, 10.0)
    return [("in a hole, metric", K, hs[0].center + rng.normal(size=n) * 0.05, None, W)]


def k_metric_shell(rng, n):
    K = pr.Ball(np.zeros(n), 2.0) - pr.Ball(rng.normal(size=n) * 0.1, 1.0)
    W = random_spd(rng, n, 0.5, 2.0)
    return [("in the hole, metric", K, rng.normal(size=n) * 0.05, None, W)]


def k_metric_obstacles(rng, n):
    K, obs = remove_boxes(pr.Box(-2 * np.ones(n), 2 * np.ones(n)), rng,
                          int(rng.integers(3, 9)), 1.5, (0.2, 0.6))
    o = obs[0]
    W = fisher(rng, n, 30.0)
    return [("in an obstacle, metric", K, o.lo + rng.uniform(0.2, 0.8, n) * (o.hi - o.lo),
             None, W)]


def k_metric_union_balls(rng, n):
    K = pr.Union(*[pr.Ball(rng.uniform(-2, 2, n), rng.uniform(0.3, 1.0)) for _ in range(4)])
    W = random_spd(rng, n, 0.3, 3.0)
    return [("outside, metric", K, rng.uniform(-3, 3, n), None, W)]


def k_ties(rng, n):
    out = []
    # a box minus a centred ball wider than the box's half-width along some axes
    K = pr.Box(-np.ones(n), np.ones(n)) - pr.Ball(np.zeros(n), 1.2)
    out.append(("box corner region, centre", K, np.zeros(n), None))
    # two mirror-image polytope obstacles, the point on the mirror plane
    A = rng.standard_normal((n + 3, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    b = rng.uniform(0.4, 0.8, n + 3)
    c1 = np.zeros(n)
    c1[0] = 0.5
    Am = A * np.r_[-1.0, np.ones(n - 1)]
    P1, P2 = pr.Polytope(A, b + A @ c1), pr.Polytope(Am, b + Am @ (-c1))
    out.append(("mirror polytopes, on the mirror", pr.Union(P1, P2), np.r_[0.0, rng.normal(
        size=n - 1) * 0.05], None))
    # two equal ellipsoid holes, the point midway
    S = rotated_spd(rng, n, 0.4, 0.8)
    e = np.zeros(n)
    e[0] = 0.3
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n)) - pr.Ellipsoid(e, S) - pr.Ellipsoid(-e, S)
    out.append(("two equal ellipsoid holes, midway", K, np.zeros(n), None))
    # a point exactly on a hole's sphere and on an obstacle face
    h = pr.Ball(np.zeros(n), 0.5)
    K = pr.Box(-np.ones(n), np.ones(n)) - h - pr.Box(np.full(n, 0.5), np.full(n, 0.9))
    out.append(("on a hole's sphere", K, np.r_[0.5, np.zeros(n - 1)], None))
    # tangent spherical shells: two shells touching, point at the touching point's inside
    K = (pr.Ball(np.zeros(n), 1.0) - pr.Ball(np.zeros(n), 0.5)) | (
        pr.Ball(np.r_[2.0, np.zeros(n - 1)], 1.0) - pr.Ball(np.r_[2.0, np.zeros(n - 1)], 0.5))
    out.append(("tangent shells, at the tangency", K, np.r_[1.0, np.zeros(n - 1)], None))
    return out


def k_big_holes_highdim(rng, n):
    """A box minus a few big balls in many dimensions (an RL action space with no-go zones)."""
    K = pr.Box(-np.ones(n), np.ones(n))
    hs = []
    for _ in range(int(rng.integers(2, 6))):
        h = pr.Ball(rng.uniform(-0.5, 0.5, n), rng.uniform(0.8, 1.6))
        hs.append(h)
        K = K - h
    return [("in the holes", K, hs[0].center * 0.5 + rng.normal(size=n) * 0.02, None),
            ("outside the box", K, rng.uniform(-1, 1, n) * 1.5, None)]


def k_ball_minus_polytope(rng, n):
    P = random_polytope(rng, rng.uniform(-0.3, 0.3, n), 0.4, 0.9, n + 4)
    K = pr.Ball(np.zeros(n), 2.0) - P
    return [("in the obstacle", K, rng.normal(size=n) * 0.05, None)]


def k_complement_intersection(rng, n):
    """The outside of (ball ∩ box), i.e. a union of two outsides; the point inside both."""
    c = rng.uniform(-0.3, 0.3, n)
    K = ~(pr.Ball(c, 1.0) & pr.Box(c - 0.7, c + 0.8))
    return [("inside the intersection", K, c + rng.normal(size=n) * 0.05, None)]


def k_mixed_holes(rng, n):
    """A box minus alternating balls and boxes overlapping around the point (it must exit)."""
    K = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    for j in range(int(rng.integers(2 * n + 4, 2 * n + 10))):
        c = rng.normal(size=n) * 0.4
        K = K - (pr.Ball(c, rng.uniform(0.5, 1.0)) if j % 2 else
                 pr.Box(c - rng.uniform(0.3, 0.8, n), c + rng.uniform(0.3, 0.8, n)))
    return [("enclosed by balls and boxes", K, rng.normal(size=n) * 0.05, None)]


def k_ball_minus_balls(rng, n):
    """A ball minus overlapping balls around the point."""
    K = pr.Ball(np.zeros(n), 2.0)
    for _ in range(int(rng.integers(2 * n + 4, 3 * n + 8))):
        K = K - pr.Ball(rng.normal(size=n) * 0.4, rng.uniform(0.5, 1.0))
    return [("enclosed", K, rng.normal(size=n) * 0.05, None)]


def k_polytope_enclosed(rng, n):
    """A polytope minus overlapping balls around the point."""
    A = rng.standard_normal((2 * n + 4, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    K = pr.Polytope(A, rng.uniform(1.0, 1.6, 2 * n + 4))
    for _ in range(int(rng.integers(2 * n + 4, 3 * n + 6))):
        K = K - pr.Ball(rng.normal(size=n) * 0.4, rng.uniform(0.4, 0.9))
    return [("enclosed", K, rng.normal(size=n) * 0.05, None)]


# -- kinds added in the second sweep (what a user would write next) --------------------------------
def k_union_ellipsoids(rng, n):
    """A union of rotated ellipsoids (reachable regions, sensor footprints)."""
    mem = [pr.Ellipsoid(rng.uniform(-1.5, 1.5, n), rotated_spd(rng, n, 0.2, 0.9))
           for _ in range(int(rng.integers(3, 8)))]
    K = pr.Union(*mem)
    mid = 0.5 * (mem[0].center + mem[1].center)
    return [("between them", K, rng.uniform(-1.5, 1.5, n), None),
            ("midway between two centres", K, mid, None),
            ("far away", K, _unit(rng, n) * 20, None)]


def _polytope_obstacles(rng, n, m, spread):
    obs = []
    for j in range(m):
        c = rng.uniform(-spread, spread, n)
        obs.append((rotated_box(rng, c, rng.uniform(0.3, 0.7, n)) if j % 2 == 0 else
                    simplex(rng, c, rng.uniform(0.3, 0.6)), c))
    return obs


def k_outside_polytopes(rng, n):
    """Outside several polytope obstacles with no bounding box (unbounded), and inside a ball."""
    obs = _polytope_obstacles(rng, n, int(rng.integers(3, 8)), 1.2)
    free = pr.Intersection(*[pr.Complement(o) for o, _ in obs])
    ball = pr.Ball(np.zeros(n), 3.0)
    inb = pr.Intersection(ball, *[pr.Complement(o) for o, _ in obs])
    return [("in an obstacle, unbounded", free, obs[0][1] + rng.normal(size=n) * 0.02, None),
            ("between obstacles, unbounded", free, 0.5 * (obs[0][1] + obs[1][1]), None),
            ("in an obstacle, in a ball", inb, obs[1][1] + rng.normal(size=n) * 0.02, None),
            ("outside the ball", inb, _unit(rng, n) * 3.5, None)]


def k_shell_minus_boxes(rng, n):
    """A spherical shell (annulus in 2-D) minus box obstacles."""
    K = pr.Ball(np.zeros(n), 2.0) - pr.Ball(rng.normal(size=n) * 0.05, 1.0)
    obs = []
    for _ in range(int(rng.integers(2, 7))):
        c = _unit(rng, n) * rng.uniform(1.1, 1.9)
        b = pr.Box(c - rng.uniform(0.1, 0.4, n), c + rng.uniform(0.1, 0.4, n))
        obs.append(b)
        K = K - b
    o = obs[0]
    return [("in an obstacle", K, 0.5 * (o.lo + o.hi) + rng.normal(size=n) * 0.01, None),
            ("in the inner hole", K, rng.normal(size=n) * 0.1, None),
            ("outside the shell", K, _unit(rng, n) * 2.4, None)]


def _box_near(rng, c):
    """A box around a point near ``c`` (offset and half widths drawn once)."""
    m = c + rng.normal(size=c.size) * 0.3
    half = rng.uniform(0.3, 0.8, c.size)
    return pr.Box(m - half, m + half)


def k_union_cap_union(rng, n):
    """(union of balls) ∩ (union of boxes): the intersection of two unions."""
    cs = [rng.uniform(-1.5, 1.5, n) for _ in range(int(rng.integers(2, 5)))]
    U1 = pr.Union(*[pr.Ball(c, rng.uniform(0.5, 1.0)) for c in cs])
    U2 = pr.Union(*[_box_near(rng, c) for c in cs])
    K = U1 & U2
    return [("anywhere", K, rng.uniform(-2, 2, n), None),
            ("near a ball centre", K, cs[0] + rng.normal(size=n) * 0.3, None)]


def k_union_polytope_minus_ellipsoid(rng, n):
    """A union of (polytope − ellipsoid) rooms."""
    mem, hs = [], []
    for _ in range(int(rng.integers(2, 5))):
        c = rng.uniform(-2, 2, n)
        E = pr.Ellipsoid(c + rng.normal(size=n) * 0.1, rotated_spd(rng, n, 0.2, 0.5))
        hs.append(E)
        mem.append(random_polytope(rng, c, 0.6, 1.0, 2 * n + 2) - E)
    K = pr.Union(*mem)
    return [("in a hole", K, hs[0].center + rng.normal(size=n) * 0.02, None),
            ("between rooms", K, rng.uniform(-2, 2, n), None)]


def k_walls_with_doors(rng, n):
    """A room ``[-2, 2]^n`` with walls (thin slabs across it), each with a door cut through."""
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    walls = []
    for j in range(int(rng.integers(2, 5))):
        i = j % n
        pos = rng.uniform(-1.5, 1.5)
        lo, hi = np.full(n, -2.0), np.full(n, 2.0)
        lo[i], hi[i] = pos - 0.05, pos + 0.05
        wall = pr.Box(lo, hi)
        dc = rng.uniform(-1.4, 1.4, n)
        dc[i] = pos
        dh = np.full(n, 0.3)
        dh[i] = 0.2
        door = pr.Box(dc - dh, dc + dh)
        walls.append((wall, dc, i))
        K = K - (wall - door)
    wall, dc, i = walls[0]
    x_far = rng.uniform(-1.9, 1.9, n)
    x_far[i] = dc[i] + rng.uniform(-0.02, 0.02)
    x_near = dc.copy()
    x_near[(i + 1) % n] += 0.32  # just past the door's edge, in the wall
    x_near[i] += 0.01
    return [("in a wall", K, x_far, None), ("in a wall, by the door", K, x_near, None)]


def k_pillars(rng, n):
    """A box minus pillars: cylinders (a singular ``Ellipsoid``) cut by two half-spaces."""
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    twin = K
    pil = []
    e = np.zeros(n)
    e[-1] = 1.0
    for _ in range(int(rng.integers(2, 5))):
        c = np.r_[rng.uniform(-1.5, 1.5, n - 1), 0.0]
        P = np.diag([1.0] * (n - 1) + [0.0]) / rng.uniform(0.2, 0.5) ** 2
        top = rng.uniform(0.0, 1.5)
        cap = pr.Halfspace(e, top) & pr.Halfspace(-e, 2.0)
        K = K - (pr.Ellipsoid(c, P) & cap)
        twin = twin - (pr.Quadratic(P, -2 * P @ c, float(c @ P @ c) - 1.0) & cap)
        pil.append((c, top))
    c, top = pil[0]
    return [("in a pillar", K, np.r_[c[:-1] + rng.normal(size=n - 1) * 0.02, top - 0.3], twin),
            ("above a pillar", K, np.r_[c[:-1], top + 0.1], twin)]


def k_dense_cheese(rng, n):
    """A box minus hundreds of tiny round holes (2-D: a dense Swiss cheese)."""
    m = int(rng.integers(100, 501)) if n == 2 else int(rng.integers(100, 201))
    K = pr.Box(-np.ones(n), np.ones(n))
    hs = [pr.Ball(rng.uniform(-1, 1, n), rng.uniform(0.01, 0.05)) for _ in range(m)]
    K = pr.Intersection(K, *[pr.Complement(h) for h in hs])
    h = hs[0]
    return [("in a hole", K, h.center + rng.uniform(-0.3, 0.3, n) * h.radius, None),
            ("outside the box", K, rng.uniform(-1, 1, n) * 1.2 + 0.1, None)]


def k_holes_highdim(rng, n):
    """A 30–100-D action box minus overlapping balls around the point (or boxes)."""
    K = pr.Box(-np.ones(n), np.ones(n))
    for _ in range(int(rng.integers(4, 12))):
        K = K - pr.Ball(rng.normal(size=n) * 0.05, rng.uniform(0.3, 0.9))
    Kb, _ = remove_boxes(pr.Box(-np.ones(n), np.ones(n)), rng, int(rng.integers(4, 12)), 0.1,
                         (0.2, 0.6))
    return [("enclosed by balls", K, rng.normal(size=n) * 0.01, None),
            ("enclosed by boxes", Kb, rng.normal(size=n) * 0.01, None)]


def k_boundary_points(rng, n):
    """Points exactly on a boundary, at a corner, 1e6 away, and at a tie of three pieces."""
    c = rng.uniform(-0.3, 0.3, n)
    K = pr.Box(-np.ones(n), np.ones(n)) - pr.Ball(c, 0.4)
    u = _unit(rng, n)
    face = rng.uniform(-0.9, 0.9, n)
    face[0] = 1.0
    out = [("on the box's corner", K, np.ones(n), None),
           ("on a face", K, face, None),
           ("on the hole's sphere", K, c + 0.4 * u, None),
           ("1e6 away", K, u * 1e6, None)]
    # three equal balls around x at the same distance (three minimisers); in 2-D symmetric
    x = rng.uniform(-1, 1, n)
    V = _rotation(rng, n)
    ang = 2 * np.pi * np.arange(3) / 3
    dirs = [np.cos(a) * V[:, 0] + np.sin(a) * V[:, 1] for a in ang]
    U3 = pr.Union(*[pr.Ball(x + 1.5 * d, 0.5) for d in dirs])
    out.append(("tie of three balls", U3, x, None))
    B3 = pr.Union(*[pr.Box(x + 1.5 * d - 0.5, x + 1.5 * d + 0.5) for d in (V[:, 0], -V[:, 0])]
                  + [pr.Box(x + np.r_[0.0, 1.5, np.zeros(n - 2)] - 0.5,
                            x + np.r_[0.0, 1.5, np.zeros(n - 2)] + 0.5)])
    out.append(("near-tie of three boxes", B3, x, None))
    return out


def k_seed_other(rng, n):
    """The seed paper's set (outside a ball, in a cylinder, above a plane) in other dims."""
    k = float(rng.uniform(0.3, 3.0))
    r = math.sqrt(k)
    K = oracle.seed_experiment_set(n, k)
    cyl = np.r_[_unit(rng, n - 1) * r * 1.5, rng.uniform(-r, r)]
    return [("in the removed ball", K, rng.normal(size=n) * 0.2 * r, None),
            ("outside the cylinder", K, cyl, None),
            ("below the plane", K, np.r_[rng.normal(size=n - 1) * 0.3 * r, -2 * r], None),
            ("at the origin", K, np.zeros(n), None)]


def k_touching_holes(rng, n):
    """Degenerate holes: tangent to each other, nested, tangent to a face, sharing a face."""
    B = pr.Box(-np.ones(n), np.ones(n))
    u = _unit(rng, n)
    c1 = -0.35 * u
    c2 = 0.35 * u
    out = [("tangent balls, near the contact", B - pr.Ball(c1, 0.35) - pr.Ball(c2, 0.35),
            rng.normal(size=n) * 0.01, None)]
    cb = rng.uniform(-0.2, 0.2, n)
    out.append(("nested holes", B - pr.Ball(cb, 0.7) - pr.Ball(cb + 0.1 * u, 0.3),
                cb + 0.1 * u + rng.normal(size=n) * 0.02, None))
    ct = np.r_[1.0 - 0.4, rng.uniform(-0.5, 0.5, n - 1)]
    out.append(("hole tangent to a face", B - pr.Ball(ct, 0.4),
                ct + rng.normal(size=n) * 0.05, None))
    lo = -np.ones(n) * 0.5
    lo[0] = 0.6
    hi = np.ones(n) * 0.5
    hi[0] = 1.0
    out.append(("hole sharing a face", B - pr.Box(lo, hi),
                0.5 * (lo + hi) + rng.normal(size=n) * 0.01, None))
    lo2, hi2 = -np.ones(n), np.ones(n)
    lo2[0] = 0.8
    out.append(("hole equal to an end of the box", B - pr.Box(lo2, hi2),
                np.r_[0.9, rng.uniform(-0.9, 0.9, n - 1)], None))
    return out


def k_json_room(rng, n):
    """A room read from JSON as a user writes it: a box minus a union of furniture."""
    from proxreg.io import from_json

    def box(c, h):
        return {"type": "box", "lo": list(c - h), "hi": list(c + h)}

    furn = [box(rng.uniform(-1.5, 1.5, n), rng.uniform(0.2, 0.5, n)) for _ in range(3)]
    furn.append({"type": "ball", "center": list(rng.uniform(-1.5, 1.5, n)),
                 "radius": float(rng.uniform(0.3, 0.6))})
    S = rotated_spd(rng, n, 0.2, 0.5)
    furn.append({"type": "ellipsoid", "center": list(rng.uniform(-1.5, 1.5, n)),
                 "shape": S.tolist()})
    doc = {"type": "difference",
           "sets": [box(np.zeros(n), np.full(n, 2.0)), {"type": "union", "sets": furn}]}
    K = from_json(json.dumps(doc))
    f0 = furn[0]
    c0 = 0.5 * (np.array(f0["lo"]) + np.array(f0["hi"]))
    cb = np.array(furn[3]["center"])
    return [("in a piece of furniture", K, c0 + rng.normal(size=n) * 0.02, None),
            ("in the round table", K, cb + rng.normal(size=n) * 0.02, None),
            ("outside the room", K, np.full(n, 2.3), None)]


# -- kinds added in the third sweep (unseen5: obstacles not axis-aligned, cylinders, thin holes,
# centres, nested differences, CvxpySet pieces in unions, tiny and huge scales) ------------------
def _cylinder(rng, n, c, r, k=1):
    """An infinite elliptic cylinder around ``c``: a PSD ``Ellipsoid`` free along ``k`` random
    directions, and its ``Quadratic`` twin for the oracle."""
    V = _rotation(rng, n)
    w = np.r_[1.0 / (r * rng.uniform(0.7, 1.3, n - k)) ** 2, np.zeros(k)]
    P = (V * w) @ V.T
    P = 0.5 * (P + P.T)
    return pr.Ellipsoid(c, P), pr.Quadratic(P, -2 * P @ c, float(c @ P @ c) - 1.0), V[:, -k:]


def k_enclosed_rotated_boxes(rng, n):
    """A box minus overlapping rotated boxes around the point (not axis-aligned: not the DP)."""
    K = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    obs = []
    for _ in range(int(rng.integers(n + 2, 2 * n + 5))):
        c = rng.normal(size=n) * 0.3
        o = rotated_box(rng, c, rng.uniform(0.3, 0.8, n))
        obs.append((o, c))
        K = K - o
    return [("enclosed by rotated boxes", K, rng.normal(size=n) * 0.05, None),
            ("at an obstacle's centre", K, obs[0][1].copy(), None)]


def k_polytope_holes_in_ball(rng, n):
    """A ball minus overlapping general polytopes (n + 2 … 2n + 4 facets) around the point."""
    K = pr.Ball(np.zeros(n), 3.0)
    for _ in range(int(rng.integers(3, n + 5))):
        K = K - random_polytope(rng, rng.normal(size=n) * 0.3, 0.3, 0.9,
                                int(rng.integers(n + 2, 2 * n + 5)))
    x = rng.normal(size=n) * 0.05
    K = K - random_polytope(rng, x, 0.3, 0.9, 2 * n)  # one of them holds the point
    return [("enclosed by polytopes", K, x, None),
            ("outside the ball", K, _unit(rng, n) * 3.3, None)]


def k_metric_box_minus_rot_ellipsoids(rng, n):
    """A box minus rotated ellipsoids in an ill-conditioned metric (condition 1e3)."""
    K = pr.Box(-np.ones(n), np.ones(n))
    hs = []
    for _ in range(int(rng.integers(2, 6))):
        E = pr.Ellipsoid(rng.uniform(-0.6, 0.6, n), rotated_spd(rng, n, 0.15, 0.6))
        hs.append(E)
        K = K - E
    W = fisher(rng, n, 1e3)
    return [("in a hole, metric κ=1e3", K, hs[0].center + rng.normal(size=n) * 0.03, None, W),
            ("at a hole's centre, metric κ=1e3", K, hs[1].center.copy(), None, W),
            ("outside the box, metric κ=1e3", K, _unit(rng, n) * 1.6, None, W)]


def k_union_cylinders(rng, n):
    """A union of rotated infinite cylinders (PSD ``Ellipsoid``), cut by a box."""
    B = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    mem, tw = [], []
    for _ in range(int(rng.integers(2, 5))):
        E, Q, _ = _cylinder(rng, n, rng.uniform(-1, 1, n), rng.uniform(0.2, 0.5),
                            int(rng.integers(1, max(2, n - 1))))
        mem.append(E)
        tw.append(Q)
    K = pr.Union(*mem) & B
    twin = pr.Union(*tw) & B
    return [("between cylinders", K, rng.uniform(-1.5, 1.5, n), twin),
            ("outside the box", K, _unit(rng, n) * 2.6, twin)]


def k_box_minus_tunnels(rng, n):
    """A box minus rotated cylindrical tunnels; the point in a tunnel and exactly on its axis."""
    K = pr.Box(-np.ones(n), np.ones(n))
    twin = K
    tun = []
    for _ in range(int(rng.integers(1, 4))):
        c = rng.uniform(-0.5, 0.5, n)
        E, Q, D = _cylinder(rng, n, c, rng.uniform(0.15, 0.35))
        tun.append((c, D))
        K, twin = K - E, twin - Q
    c, D = tun[0]
    return [("in a tunnel", K, c + rng.normal(size=n) * 0.02, twin),
            ("on a tunnel's axis", K, c + 0.3 * D[:, 0], twin)]


def k_shells_many_dims(rng, n):
    """Off-centre spherical shells in 10–50-D, and a union of two of them."""
    c = rng.uniform(-0.5, 0.5, n)
    off = _unit(rng, n) * rng.uniform(0.1, 0.4)
    K = pr.Ball(c, 2.0) - pr.Ball(c + off, 1.0)
    c2 = c + _unit(rng, n) * 3.5
    K2 = K | (pr.Ball(c2, 1.5) - pr.Ball(c2 + 0.1 * _unit(rng, n), 0.8))
    return [("at the hole's centre", K, c + off, None),
            ("in the hole", K, c + off + rng.normal(size=n) * 0.05, None),
            ("outside", K, c + _unit(rng, n) * 2.2, None),
            ("between two shells", K2, 0.5 * (c + c2), None)]


def k_outside_many_ellipsoids(rng, n):
    """A ball with many rotated ellipsoids removed (an intersection of their complements)."""
    es = [pr.Ellipsoid(rng.uniform(-1.5, 1.5, n), rotated_spd(rng, n, 0.2, 0.7))
          for _ in range(int(rng.integers(6, 16)))]
    K = pr.Intersection(pr.Ball(np.zeros(n), 3.0), *[pr.Complement(e) for e in es])
    mid = 0.5 * (es[0].center + es[1].center)
    return [("in an ellipsoid", K, es[0].center + rng.normal(size=n) * 0.05, None),
            ("midway between two centres", K, mid, None),
            ("anywhere", K, rng.uniform(-2, 2, n), None)]


def k_outside_or_beyond(rng, n):
    """An intersection of (outside an ellipsoid, or beyond a plane) conditions, in a box."""
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    for _ in range(int(rng.integers(3, 7))):
        c = rng.normal(size=n) * 0.4
        a = _unit(rng, n)
        K = K & (pr.Complement(pr.Ellipsoid(c, rotated_spd(rng, n, 0.3, 0.8)))
                 | pr.Halfspace(a, float(a @ c) - 0.1))
    return [("near the origin", K, rng.normal(size=n) * 0.05, None)]


def k_cvxpy_in_unions(rng, n):
    """``CvxpySet`` pieces (1-norm balls, a cone) in unions and differences."""
    c1, c2 = rng.uniform(-1.5, 1.5, n), rng.uniform(-1.5, 1.5, n)
    L1, T1 = l1_ball(c1, 0.8)
    L2, T2 = l1_ball(c2, 0.6)
    h = pr.Ball(c1 + rng.normal(size=n) * 0.05, 0.3)
    ball = pr.Ball(rng.uniform(-1.5, 1.5, n), 0.5)
    K = pr.Union(L1 - h, L2, ball)
    twin = pr.Union(T1 - h, T2, ball)
    out = [("in the hole of a 1-norm ball", K, h.center + rng.normal(size=n) * 0.02, twin),
           ("between the pieces", K, rng.uniform(-2, 2, n), twin)]
    B = pr.Box(-np.ones(n), np.ones(n))
    hs = [pr.Ball(rng.uniform(-0.6, 0.6, n), rng.uniform(0.2, 0.4)) for _ in range(3)]
    L3, T3 = l1_ball(np.zeros(n), 1.2)
    out.append(("(1-norm ball ∩ box) − balls", (L3 & B) - pr.Union(*hs),
                hs[0].center + rng.normal(size=n) * 0.02, (T3 & B) - pr.Union(*hs)))
    return out


def k_nested_differences(rng, n):
    """``box − (ball − box)``, ``ball − (box − (ball − box))`` and a union of two such holes."""
    c = rng.uniform(-0.2, 0.2, n)
    B1 = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    ball = pr.Ball(c, 1.2)
    inner = pr.Box(c - 0.5, c + 0.5)
    K1 = B1 - (ball - inner)
    big = pr.Ball(np.zeros(n), 2.5)
    K2 = big - (B1 - (ball - inner))
    c2 = c + 2.6 * _unit(rng, n) / math.sqrt(n)
    second = pr.Ball(c2, 1.0) - pr.Box(c2 - 0.3, c2 + 0.3)
    K3 = pr.Box(-4 * np.ones(n), 4 * np.ones(n)) - ((ball - inner) | second)
    u = _unit(rng, n)
    return [("in the removed shell", K1, c + 0.85 * u, None),
            ("in the kept core", K1, c + 0.2 * u, None),
            ("deeper, between box and ball", K2, np.clip(c + 1.6 * u, -1.95, 1.95), None),
            ("in one of two removed shells", K3, c2 + 0.65 * u, None)]


def k_thin_holes(rng, n):
    """Near-degenerate holes: rotated slabs 2e-4 thick, an ellipsoid with a 1e-4 semi-axis,
    balls of radius 1e-5; the point inside (on the slab's mid-plane)."""
    out = []
    c = rng.uniform(-0.5, 0.5, n)
    half = np.full(n, 0.6)
    half[0] = 1e-4
    V = _rotation(rng, n)
    A = np.vstack([V.T, -V.T])
    slab = pr.Polytope(A, np.r_[half, half] + A @ c)
    K = pr.Box(-np.ones(n), np.ones(n)) - slab
    out.append(("on a thin slab's mid-plane", K, c + 0.2 * V[:, 1], None))
    S = (V * np.r_[1e-4, np.full(n - 1, 0.5)] ** -2) @ V.T
    E = pr.Ellipsoid(c, 0.5 * (S + S.T))
    out.append(("in a flat ellipsoid", pr.Box(-np.ones(n), np.ones(n)) - E, c + 0.1 * V[:, 1],
                None))
    tiny = [pr.Ball(c + rng.normal(size=n) * 1e-5, 1e-5) for _ in range(3)]
    Kt = pr.Box(-np.ones(n), np.ones(n))
    for h in tiny:
        Kt = Kt - h
    out.append(("in tiny balls (r 1e-5)", Kt, tiny[0].center.copy(), None))
    return out


def k_hole_centres(rng, n):
    """The point exactly at a hole's centre: a sphere of minimisers, cut by other holes/faces."""
    B = pr.Box(-np.ones(n), np.ones(n))
    c = rng.uniform(-0.4, 0.4, n)
    hs = [pr.Ball(c, 0.5)] + [pr.Ball(c + 0.5 * _unit(rng, n), rng.uniform(0.2, 0.4))
                              for _ in range(int(rng.integers(1, 4)))]
    K = B
    for h in hs:
        K = K - h
    E = pr.Ellipsoid(c, rotated_spd(rng, n, 0.3, 0.6))
    P = random_polytope(rng, np.zeros(n), 1.0, 1.5, 2 * n + 2)
    return [("at the centre of overlapping balls", K, c.copy(), None),
            ("at an ellipsoid hole's centre", B - E, c.copy(), None),
            ("at a ball's centre, in a polytope", P - pr.Ball(np.zeros(n), 0.7), np.zeros(n),
             None),
            ("at the centre of a box hole", B - pr.Box(c - 0.3, c + 0.3), c.copy(), None)]


def k_json_polytopes_cylinders(rng, n):
    """A set read from JSON with polytope obstacles, a cylinder (PSD shape) and a quadratic."""
    from proxreg.io import from_json

    V = _rotation(rng, n)
    A = np.vstack([V.T, -V.T])
    c0 = rng.uniform(-1, 1, n)
    poly = {"type": "polytope", "A": A.tolist(), "b": list(0.4 + A @ c0)}
    E, Q, _ = _cylinder(rng, n, rng.uniform(-1, 1, n), 0.3)
    cyl = {"type": "ellipsoid", "center": list(E.center), "shape": np.asarray(E.shape).tolist()}
    Qb = np.eye(n)
    quad = {"type": "quadratic", "Q": Qb.tolist(), "q": [0.0] * n, "c": -4.5}  # ball of r 2.12
    doc = {"type": "difference",
           "sets": [{"type": "intersection",
                     "sets": [{"type": "box", "lo": [-2.0] * n, "hi": [2.0] * n}, quad]},
                    {"type": "union", "sets": [poly, cyl]}]}
    K = from_json(json.dumps(doc))
    twin = (pr.Box(-2 * np.ones(n), 2 * np.ones(n)) & pr.Quadratic(Qb, np.zeros(n), -4.5)) - (
        pr.Polytope(A, 0.4 + A @ c0) | Q)
    return [("in a polytope obstacle", K, c0 + rng.normal(size=n) * 0.02, twin),
            ("in the cylinder", K, E.center + rng.normal(size=n) * 0.02, twin),
            ("in a corner", K, np.full(n, 1.95), twin)]


_NEW5 = {
    "enclosed by rotated boxes": (k_enclosed_rotated_boxes, (2, 3, 5), (2, 3, 4, 6, 8)),
    "polytope holes in a ball": (k_polytope_holes_in_ball, (2, 3, 5), (2, 3, 4, 6, 10)),
    "metric κ=1e3: box − rotated ellipsoids": (k_metric_box_minus_rot_ellipsoids, (2, 4),
                                               (2, 3, 5, 8)),
    "union of cylinders": (k_union_cylinders, (3, 4), (3, 4, 6, 10)),
    "box minus tunnels": (k_box_minus_tunnels, (3, 5), (2, 3, 5, 8)),
    "shells in 10–50-D": (k_shells_many_dims, (10, 30), (10, 20, 30, 50)),
    "outside many ellipsoids": (k_outside_many_ellipsoids, (2, 3), (2, 3, 5, 8)),
    "outside-or-beyond conditions": (k_outside_or_beyond, (2, 4), (2, 3, 4, 6)),
    "CvxpySet pieces in unions": (k_cvxpy_in_unions, (2, 3), (2, 3, 4)),
    "nested differences": (k_nested_differences, (2, 5), (2, 3, 5, 8)),
    "thin holes": (k_thin_holes, (2, 3), (2, 3, 6, 10)),
    "point at a hole's centre": (k_hole_centres, (2, 5), (2, 3, 5, 10)),
    "JSON polytopes and cylinders": (k_json_polytopes_cylinders, (3,), (2, 3, 5)),
}


# -- kinds added in the fourth sweep (unseen6: annuli with holes, stars of thin boxes and of
# cones, rotated-box corridors along a path, many tiny far obstacles, balls minus half-spaces,
# unions of ellipsoids with a polytope, doubly complemented differences, intersections of
# non-convex sets, exact ties at vertices and centres of symmetry, metrics of several
# conditions, 1-D and 100-D, sets read with from_dict) -------------------------------------------
def k_annulus_with_holes(rng, n):
    """An annulus (ball minus a concentric ball) with small ball and box holes in its ring."""
    c = rng.uniform(-0.5, 0.5, n)
    R, r = 2.0, 1.0
    K = pr.Ball(c, R) - pr.Ball(c, r)
    holes = []
    for j in range(int(rng.integers(3, 8))):
        u = _unit(rng, n)
        h = c + u * rng.uniform(1.2, 1.8)
        if j % 2:
            w = rng.uniform(0.1, 0.25)
            K = K - pr.Box(h - w, h + w)
        else:
            K = K - pr.Ball(h, rng.uniform(0.1, 0.3))
        holes.append(h)
    u = _unit(rng, n)
    return [("at the centre (sphere of ties)", K, c.copy(), None),
            ("in a ring hole", K, holes[0] + rng.normal(size=n) * 0.02, None),
            ("in the inner hole, off-centre", K, c + 0.4 * u, None),
            ("just outside", K, c + 2.1 * u, None)]


def k_star_of_thin_boxes(rng, n):
    """A star: the union of 6–16 thin rotated boxes through one centre (non-convex, star-shaped)."""
    c = rng.uniform(-0.3, 0.3, n)
    arms = []
    for _ in range(int(rng.integers(6, 17))):
        half = np.full(n, rng.uniform(0.03, 0.08))
        half[0] = rng.uniform(1.0, 2.0)
        arms.append(rotated_box(rng, c, half))
    K = pr.Union(*arms)
    return [("between two arms", K, c + 0.8 * _unit(rng, n), None),
            ("at the centre (inside)", K, c.copy(), None),
            ("far away", K, c + 6.0 * _unit(rng, n), None)]


def _cone(rng, apex, axis, tilt):
    """A polyhedral cone with apex ``apex`` around ``axis``: n + 1 half-spaces (unbounded)."""
    n = apex.size
    rows = []
    for _ in range(n + 1):
        v = _unit(rng, n)
        v -= (v @ axis) * axis
        v /= np.linalg.norm(v)
        # a facet normal tilted away from the axis: a·(y - apex) <= 0 keeps the axis inside
        rows.append(v * tilt - axis * math.sqrt(1 - tilt**2))
    A = np.array(rows)
    return pr.Polytope(A, A @ apex)


def k_star_of_cones(rng, n):
    """A union of polyhedral cones with a common apex, cut by a ball (a star of wedges)."""
    apex = rng.uniform(-0.3, 0.3, n)
    cones = [_cone(rng, apex, _unit(rng, n), rng.uniform(0.3, 0.6))
             for _ in range(int(rng.integers(3, 7)))]
    K = pr.Union(*cones) & pr.Ball(apex, 3.0)
    return [("between the cones", K, apex + 1.5 * _unit(rng, n), None),
            ("near the apex", K, apex + 0.05 * _unit(rng, n), None),
            ("outside the ball", K, apex + 3.5 * _unit(rng, n), None)]


def _path_boxes(rng, n, pts, w):
    """Rotated boxes (polytopes) of half-width ``w`` around each segment of the polyline ``pts``."""
    segs = []
    for p, q in zip(pts[:-1], pts[1:], strict=True):
        d = q - p
        L = np.linalg.norm(d)
        V = _rotation(rng, n)
        V[:, 0] = d / L
        V, _ = np.linalg.qr(V)
        A = np.vstack([V.T, -V.T])
        half = np.full(n, w)
        half[0] = 0.5 * L + w
        segs.append(pr.Polytope(A, np.r_[half, half] + A @ (0.5 * (p + q))))
    return segs


def k_rotated_corridor(rng, n):
    """A corridor: the union of rotated boxes along a random polyline (each segment a box)."""
    pts = [np.zeros(n)]
    for _ in range(int(rng.integers(4, 9))):
        pts.append(pts[-1] + _unit(rng, n) * rng.uniform(0.8, 1.5))
    w = rng.uniform(0.08, 0.2)
    K = pr.Union(*_path_boxes(rng, n, pts, w))
    mid = 0.5 * (pts[1] + pts[2])
    return [("off a bend", K, pts[1] + 0.5 * _unit(rng, n), None),
            ("on the path", K, mid, None),
            ("far from the path", K, pts[-1] + 4 * _unit(rng, n), None)]


def k_tiny_far_obstacles(rng, n):
    """A box minus 150 tiny far obstacles (balls and boxes) and 3 near ones; the point in one."""
    K = pr.Box(-10 * np.ones(n), 10 * np.ones(n))
    for j in range(150):
        c = rng.uniform(-9.5, 9.5, n)
        while np.linalg.norm(c) < 3:
            c = rng.uniform(-9.5, 9.5, n)
        s = rng.uniform(0.01, 0.05)
        K = K - (pr.Ball(c, s) if j % 2 else pr.Box(c - s, c + s))
    near = []
    for j in range(3):
        c = rng.normal(size=n) * 0.3
        s = rng.uniform(0.3, 0.6)
        near.append(c)
        K = K - (pr.Ball(c, s) if j % 2 else pr.Box(c - s, c + s))
    return [("in a near obstacle", K, near[0] + rng.normal(size=n) * 0.05, None),
            ("among the far ones", K, 0.9 * np.ones(n) * 9 / math.sqrt(n), None)]


def k_ball_minus_halfspaces(rng, n):
    """A ball minus a wedge (two half-spaces' intersection), minus a polyhedral cone, minus a
    union of half-spaces (a convex cap)."""
    c = rng.uniform(-0.5, 0.5, n)
    B = pr.Ball(c, 2.0)
    a1, a2 = _unit(rng, n), _unit(rng, n)
    wedge = pr.Intersection(pr.Halfspace(a1, float(a1 @ c)), pr.Halfspace(a2, float(a2 @ c)))
    K1 = B - wedge
    axis = _unit(rng, n)
    cone = _cone(rng, c, axis, 0.5)
    K2 = B - cone
    a3 = _unit(rng, n)
    K3 = B - pr.Union(pr.Halfspace(-a1, float(-a1 @ c) - 1.0),
                      pr.Halfspace(-a3, float(-a3 @ c) - 1.2))
    inside_w = c - 0.7 * (a1 + a2) / max(np.linalg.norm(a1 + a2), 1e-9)
    return [("in the removed wedge", K1, inside_w, None),
            ("at the wedge's apex (centre)", K1, c.copy(), None),
            ("at the cone's apex (centre)", K2, c.copy(), None),
            ("in the removed cone", K2, c + 0.5 * axis, None),
            ("in a removed cap", K3, c + 1.9 * a1, None)]



def k_ellipsoids_with_polytope(rng, n):
    """A union of 3–6 rotated ellipsoids and one random polytope."""
    es = [pr.Ellipsoid(rng.uniform(-2, 2, n), rotated_spd(rng, n, 0.3, 1.0))
          for _ in range(int(rng.integers(3, 7)))]
    P = random_polytope(rng, rng.uniform(-1, 1, n), 0.5, 1.2, 2 * n + 2)
    K = pr.Union(*es, P)
    return [("between the pieces", K, rng.uniform(-2, 2, n), None),
            ("far away", K, 8 * _unit(rng, n), None),
            ("in the polytope", K, _member_near(P, rng.uniform(-1, 1, n), rng, 0.3), None)]


def k_double_complements(rng, n):
    """``~~(A − B)``, ``~(~A ∪ ~B) − C`` and ``~(~(A − B) ∩ ~C)`` (De Morgan at depth 3–4)."""
    A = pr.Box(-np.ones(n), np.ones(n))
    cb = rng.uniform(-0.3, 0.3, n)
    Bh = pr.Ball(cb, 0.5)
    C = pr.Ball(rng.uniform(-0.5, 0.5, n), 0.4)
    E = pr.Ellipsoid(rng.uniform(-0.3, 0.3, n), rotated_spd(rng, n, 0.6, 1.4))
    # (pr.Complement takes a convex leaf; ``~S`` complements a tree by De Morgan)
    K1 = ~~(A - Bh)
    K2 = ~(~A | ~E) - C
    far = pr.Ball(2.5 * np.ones(n) / math.sqrt(n), 0.6)
    K3 = ~(~(A - Bh) & ~far)
    small = pr.Box(cb - 0.15, cb + 0.15)
    K4 = pr.Box(-3 * np.ones(n), 3 * np.ones(n)) & ~(A - (Bh - small))
    return [("~~(box − ball), in the hole", K1, cb + rng.normal(size=n) * 0.05, None),
            ("[-3,3]ⁿ ∩ ~(A − (B − b)), in A", K4, cb + 0.9 * _unit(rng, n) * 0.5, None),
            ("[-3,3]ⁿ ∩ ~(A − (B − b)), in b", K4, cb + rng.normal(size=n) * 0.02, None),
            ("~(~A ∪ ~E) − C, in C", K2, C.center + rng.normal(size=n) * 0.05, None),
            ("~(~(A − B) ∩ ~C), between", K3, 1.6 * np.ones(n) / math.sqrt(n), None)]


def k_intersect_nonconvex(rng, n):
    """An intersection of 2–4 non-convex sets: boxes minus balls, a shell, a union of boxes."""
    parts = []
    for _ in range(int(rng.integers(2, 5))):
        t = rng.integers(3)
        if t == 0:
            parts.append(pr.Box(-2 * np.ones(n), 2 * np.ones(n))
                         - pr.Ball(rng.normal(size=n) * 0.4, rng.uniform(0.4, 0.9)))
        elif t == 1:
            cc = rng.normal(size=n) * 0.3
            parts.append(pr.Ball(cc, 2.5) - pr.Ball(cc, rng.uniform(0.5, 1.0)))
        else:
            parts.append(pr.Union(*[pr.Box(c - 1.0, c + 1.0) for c in rng.uniform(-1, 1, (3, n))]))
    K = pr.Intersection(*parts)
    return [("near the origin", K, rng.normal(size=n) * 0.1, None),
            ("outside", K, 2.5 * _unit(rng, n), None)]


def k_exact_ties(rng, n):
    """Exact ties: the point at a box hole's centre (2n equal faces), at a regular simplex
    hole's centre (n + 1 faces), at a vertex of a box hole, midway between two equal balls of
    a union, on a hole's boundary, and at the centre of a shell of two concentric holes."""
    B = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    c = rng.uniform(-0.5, 0.5, n)
    out = [("at a cube hole's centre (2n faces)", B - pr.Box(c - 0.5, c + 0.5), c.copy(), None)]
    # a regular simplex: n + 1 unit normals summing to 0 (the centred standard basis of R^{n+1})
    E = np.eye(n + 1) - 1.0 / (n + 1)
    U, _, _ = np.linalg.svd(E)
    A = E @ U[:, :n]
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    out.append(("at a regular simplex hole's centre", B - pr.Polytope(A, 0.6 + A @ c), c.copy(),
                None))
    out.append(("at a vertex of a box hole", B - pr.Box(c - 0.5, c + 0.5), c + 0.5, None))
    u = _unit(rng, n)
    U2 = pr.Ball(c + u, 0.5) | pr.Ball(c - u, 0.5)
    out.append(("midway between two equal balls", U2, c.copy(), None))
    out.append(("on a hole's sphere", B - pr.Ball(c, 0.7), c + 0.7 * u, None))
    out.append(("at a vertex of the outer box", B - pr.Ball(c, 0.7), 2 * np.ones(n), None))
    out.append(("outside a vertex of the box", B - pr.Ball(c, 0.7), 2.5 * np.ones(n), None))
    return out


def k_metrics_several(rng, n):
    """A box minus balls and a rotated box in metrics of condition 1, 10, 1e2, 1e4 and 1e6."""
    K = pr.Box(-np.ones(n), np.ones(n))
    cs = []
    for _ in range(int(rng.integers(2, 5))):
        c = rng.uniform(-0.6, 0.6, n)
        cs.append(c)
        K = K - pr.Ball(c, rng.uniform(0.2, 0.45))
    K = K - rotated_box(rng, rng.uniform(-0.5, 0.5, n), rng.uniform(0.1, 0.3, n))
    x = cs[0] + rng.normal(size=n) * 0.02
    out = []
    for cond in (1.0, 10.0, 1e2, 1e4, 1e6):
        W = fisher(rng, n, cond) * rng.uniform(0.1, 10)
        out.append((f"in a hole, κ={cond:g}", K, x, None, W))
    out.append(("outside, κ=1e6", K, 1.5 * _unit(rng, n), None, fisher(rng, n, 1e6)))
    return out


def k_one_dim(rng, n):
    """1-D: an interval minus intervals and balls, a union of intervals, the outside of one."""
    del n
    lo, hi = -5.0, 5.0
    K = pr.Box([lo], [hi])
    cuts = np.sort(rng.uniform(lo, hi, 8))
    for a, b in zip(cuts[::2], cuts[1::2], strict=True):
        K = K - pr.Box([a], [b])
    U = pr.Union(*[pr.Box([a], [a + rng.uniform(0.1, 0.5)]) for a in rng.uniform(-4, 4, 6)])
    mid = 0.5 * (cuts[0] + cuts[1])
    return [("in a removed interval's middle (tie)", K, np.array([mid]), None),
            ("in a removed interval", K, np.array([cuts[2] + 0.3 * (cuts[3] - cuts[2])]), None),
            ("between union members", U, np.array([rng.uniform(-4, 4)]), None),
            ("outside an interval, inside it", pr.Complement(pr.Box([-1.0], [2.0])),
             np.array([0.2]), None),
            ("ball minus ball (1-D annulus)", pr.Ball([0.0], 2.0) - pr.Ball([0.3], 0.5),
             np.array([0.3]), None)]


def k_hundred_dims(rng, n):
    """100-D: a ball minus boxes around the point, a union of far balls, a box minus a shell."""
    c = rng.normal(size=n) * 0.1
    K = pr.Ball(np.zeros(n), 3.0)
    for _ in range(5):
        cc = c + rng.normal(size=n) * 0.05
        K = K - pr.Box(cc - rng.uniform(0.2, 0.5, n), cc + rng.uniform(0.2, 0.5, n))
    U = pr.Union(*[pr.Ball(rng.normal(size=n), rng.uniform(0.5, 1.5)) for _ in range(20)])
    S = pr.Box(-np.ones(n), np.ones(n)) - (pr.Ball(c, 0.9) - pr.Ball(c, 0.5))
    return [("in box holes of a ball", K, c.copy(), None),
            ("between far balls", U, np.zeros(n), None),
            ("in a removed shell", S, c + 0.7 * _unit(rng, n), None)]


def k_from_dict_warehouse(rng, n):
    """A warehouse read with ``from_dict``: a floor box minus shelves (boxes), a round pillar,
    a rotated crate (polytope) and a no-go ellipsoid, with an allowed doorway (union)."""
    shelves = []
    for j in range(int(rng.integers(4, 9))):
        c = rng.uniform(-3, 3, n)
        h = rng.uniform(0.2, 0.9, n)
        h[j % n] = rng.uniform(1.0, 2.0)
        shelves.append({"type": "box", "lo": list(c - h), "hi": list(c + h)})
    V = _rotation(rng, n)
    A = np.vstack([V.T, -V.T])
    cc = rng.uniform(-2, 2, n)
    crate = {"type": "polytope", "A": A.tolist(), "b": list(0.5 + A @ cc)}
    ce = rng.uniform(-2, 2, n)
    nogo = {"type": "ellipsoid", "center": list(ce),
            "shape": rotated_spd(rng, n, 0.4, 0.9).tolist()}
    cp_ = rng.uniform(-2, 2, n)
    pillar = {"type": "ball", "center": list(cp_), "radius": 0.4}
    door = {"type": "box", "lo": [3.9] + [-0.5] * (n - 1), "hi": [5.0] + [0.5] * (n - 1)}
    doc = {"type": "union", "sets": [
        {"type": "difference", "sets": [
            {"type": "box", "lo": [-4.0] * n, "hi": [4.0] * n},
            {"type": "union", "sets": [*shelves, crate, nogo, pillar]}]},
        door]}
    K = pr.from_dict(json.loads(json.dumps(doc)))
    s0 = shelves[0]
    return [("in a shelf", K, 0.5 * (np.array(s0["lo"]) + np.array(s0["hi"])), None),
            ("in the crate", K, cc + rng.normal(size=n) * 0.05, None),
            ("at the no-go centre", K, ce.copy(), None),
            ("outside, by the door", K, np.r_[5.5, rng.uniform(-1, 1, n - 1)], None)]


def k_corridor_with_ellipsoids(rng, n):
    """A corridor of rotated boxes along a path with rotated ellipsoid obstacles inside it."""
    pts = [np.zeros(n)]
    for _ in range(int(rng.integers(3, 6))):
        pts.append(pts[-1] + _unit(rng, n) * rng.uniform(1.0, 1.5))
    w = rng.uniform(0.25, 0.4)
    K = pr.Union(*_path_boxes(rng, n, pts, w))
    obs = []
    for p, q in zip(pts[:-1], pts[1:], strict=True):
        c = p + rng.uniform(0.3, 0.7) * (q - p)
        obs.append(c)
        K = K - pr.Ellipsoid(c, rotated_spd(rng, n, 0.08, 0.2))
    return [("at an obstacle's centre", K, obs[0].copy(), None),
            ("next to an obstacle", K, obs[1] + 0.1 * _unit(rng, n), None),
            ("off the path", K, pts[1] + 1.0 * _unit(rng, n), None)]


def k_trust_region_fisher(rng, n):
    """Safe RL: a trust region (ball around the current policy) minus unsafe ellipsoids (around
    bad policies), in the policy's Fisher metric; the step's target inside an unsafe region."""
    th0 = rng.normal(size=n) * 0.3
    K = pr.Ball(th0, 1.0)
    bad = []
    for _ in range(int(rng.integers(2, 5))):
        c = th0 + _unit(rng, n) * rng.uniform(0.3, 0.8)
        bad.append(c)
        K = K - pr.Ellipsoid(c, rotated_spd(rng, n, 0.15, 0.4))
    F = fisher(rng, n, 1e2)
    return [("target in an unsafe region, Fisher κ=1e2", K, bad[0] + rng.normal(size=n) * 0.02,
             None, F),
            ("target outside the trust region, Fisher κ=1e2", K, th0 + 1.4 * _unit(rng, n), None,
             F),
            ("target in an unsafe region, Euclidean", K, bad[0] + rng.normal(size=n) * 0.02, None)]


def k_star_of_thin_ellipsoids(rng, n):
    """A union of 5–10 thin rotated ellipsoids (needles) through one centre."""
    c = rng.uniform(-0.3, 0.3, n)
    arms = []
    for _ in range(int(rng.integers(5, 11))):
        V = _rotation(rng, n)
        ax = np.full(n, rng.uniform(0.04, 0.1))
        ax[0] = rng.uniform(1.0, 2.0)
        S = (V * ax**-2) @ V.T
        arms.append(pr.Ellipsoid(c, 0.5 * (S + S.T)))
    K = pr.Union(*arms)
    return [("between two needles", K, c + 0.7 * _unit(rng, n), None),
            ("far away", K, c + 5.0 * _unit(rng, n), None)]


def k_annulus_highdim(rng, n):
    """A shell in 20–50-D with box and ball holes in its ring; the point in a ring hole, and at
    the centre (a sphere of ties cut by the holes)."""
    c = rng.uniform(-0.3, 0.3, n)
    K = pr.Ball(c, 2.0) - pr.Ball(c, 1.0)
    hs = []
    for j in range(6):
        h = c + _unit(rng, n) * rng.uniform(1.2, 1.8)
        hs.append(h)
        K = K - (pr.Box(h - 0.2, h + 0.2) if j % 2 else pr.Ball(h, 0.3))
    return [("in a ring hole", K, hs[0] + rng.normal(size=n) * 0.01, None),
            ("at the centre", K, c.copy(), None),
            ("in a box hole of the ring", K, hs[1].copy(), None)]


_NEW6 = {
    "annulus with holes": (k_annulus_with_holes, (2, 3), (2, 3, 5, 10)),
    "star of thin boxes": (k_star_of_thin_boxes, (2, 3), (2, 3, 5, 8)),
    "star of cones": (k_star_of_cones, (2, 3), (2, 3, 4, 6)),
    "rotated-box corridor": (k_rotated_corridor, (2, 3), (2, 3, 5, 8)),
    "tiny far obstacles": (k_tiny_far_obstacles, (2, 5), (2, 3, 5, 10, 20)),
    "ball minus half-spaces": (k_ball_minus_halfspaces, (2, 4), (2, 3, 4, 8, 30)),
    "ellipsoids ∪ polytope": (k_ellipsoids_with_polytope, (2, 3), (2, 3, 5, 10)),
    "double complements": (k_double_complements, (2, 3), (2, 3, 5, 10)),
    "intersection of non-convex sets": (k_intersect_nonconvex, (2, 3), (2, 3, 4, 6)),
    "exact ties": (k_exact_ties, (2, 3), (2, 3, 5, 10, 30)),
    "metrics of several conditions": (k_metrics_several, (2, 4), (2, 3, 4, 8)),
    "1-D sets": (k_one_dim, (1,), (1,)),
    "100-D": (k_hundred_dims, (100,), (30, 50, 100)),
    "from_dict warehouse": (k_from_dict_warehouse, (2, 3), (2, 3, 5)),
    "corridor with ellipsoid obstacles": (k_corridor_with_ellipsoids, (2, 3), (2, 3, 5)),
    "trust region − unsafe ellipsoids": (k_trust_region_fisher, (4, 10), (4, 10, 30)),
    "star of thin ellipsoids": (k_star_of_thin_ellipsoids, (2, 3), (2, 3, 5)),
    "annulus with holes in 20–50-D": (k_annulus_highdim, (20,), (20, 50)),
}


# -- the fifth sweep (--new7) ---------------------------------------------------------------------
def _quad_twin(K):
    """``K`` with every singular ``Ellipsoid`` (an elliptic cylinder) written as its
    ``Quadratic`` (the oracle's bounding box and samples need an invertible shape)."""
    if isinstance(K, pr.Union | pr.Intersection):
        return type(K)(*[_quad_twin(s) for s in K.sets])
    if isinstance(K, pr.Complement):
        return pr.Complement(_quad_twin(K.set))
    if isinstance(K, pr.Ellipsoid):
        w = np.linalg.eigvalsh(K.shape)
        if w.min() <= 1e-12 * w.max():
            P, c = K.shape, K.center
            return pr.Quadratic(P, -2 * P @ c, float(c @ P @ c) - 1.0)
    return K


def k_rl_cylinder_trust(rng, n):
    """The seed's cylinder ``θ₁² + … + θₙ₋₁² <= k`` (a singular ``Ellipsoid``) ∩ a trust region
    (ball) around the current policy, minus 3–6 unsafe ellipsoids, in a Fisher-like metric."""
    k = float(rng.uniform(0.5, 2.0))
    P = np.diag(np.r_[np.full(n - 1, 1.0 / k), 0.0])
    cyl = pr.Ellipsoid(np.zeros(n), P)
    th0 = np.r_[rng.normal(size=n - 1) * 0.25 * math.sqrt(k / n), rng.normal()]
    K = cyl & pr.Ball(th0, 1.2)
    bad = []
    for _ in range(int(rng.integers(3, 7))):
        c = th0 + _unit(rng, n) * rng.uniform(0.2, 0.7)
        bad.append(c)
        K = K - pr.Ellipsoid(c, rotated_spd(rng, n, 0.1, 0.3))
    F = fisher(rng, n, 1e2) * rng.uniform(0.5, 5.0)
    tw = _quad_twin(K)
    axis = th0.copy()
    axis[:-1] = 0.0  # on the cylinder's axis
    return [("step into an unsafe region, Fisher κ=1e2", K, bad[0] + rng.normal(size=n) * 0.01,
             tw, F),
            ("step out of the cylinder, Fisher κ=1e2", K,
             np.r_[2.0 * math.sqrt(k) * _unit(rng, n - 1), th0[-1]], tw, F),
            ("on the cylinder's axis, Euclidean", K, axis, tw),
            ("step out of the trust region, Euclidean", K, th0 + 1.6 * _unit(rng, n), tw)]


def k_diff_cap_diff(rng, n):
    """Two non-convex sets intersected: ``(A − B) ∩ (C − D)`` with overlapping convex A, C
    (box, ball) and holes B, D (ball, rotated box) that overlap."""
    A = pr.Box(-1.5 * np.ones(n), 1.5 * np.ones(n))
    C = pr.Ball(rng.normal(size=n) * 0.2, 1.8)
    cb = rng.uniform(-0.4, 0.4, n)
    B = pr.Ball(cb, rng.uniform(0.4, 0.7))
    cd = cb + _unit(rng, n) * 0.35
    D = rotated_box(rng, cd, rng.uniform(0.25, 0.5, n))
    K = (A - B) & (C - D)
    return [("in both holes", K, 0.5 * (cb + cd), None),
            ("in B only", K, cb - 0.3 * (cd - cb), None),
            ("outside A and C", K, 2.3 * _unit(rng, n), None),
            ("at B's centre", K, cb.copy(), None)]


def k_nested_diff_union(rng, n):
    """``((A − B) ∪ C) − D``: a box with a hole, a ball put back across the hole's rim, and a
    second hole cut through both."""
    A = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    cb = rng.uniform(-0.3, 0.3, n)
    B = pr.Ball(cb, 1.0)
    u = _unit(rng, n)
    C = pr.Ball(cb + 0.9 * u, 0.45)
    cd = cb + 0.9 * u + 0.3 * _unit(rng, n)
    D = pr.Box(cd - 0.2, cd + 0.2)
    K = ((A - B) | C) - D
    return [("at the first hole's centre", K, cb.copy(), None),
            ("in the second hole", K, cd + rng.normal(size=n) * 0.02, None),
            ("in the ball put back", K, cb + 0.9 * u, None),
            ("outside", K, cb + 3.0 * _unit(rng, n), None)]


def k_quadratic_leaves(rng, n):
    """``Quadratic`` leaves: a paraboloid bowl ∩ box minus balls; the outside of a paraboloid
    (its complement) ∩ box; a union of two rotated paraboloids cut by a ball."""
    a = rng.uniform(0.5, 2.0)
    Q = np.diag(np.r_[np.full(n - 1, a), 0.0])
    q = np.zeros(n)
    q[-1] = -1.0
    bowl = pr.Quadratic(Q, q, 0.0)  # y_n >= a‖y'‖²
    B = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    h = np.r_[rng.normal(size=n - 1) * 0.1, 1.0]
    K1 = (bowl & B) - pr.Ball(h, 0.4)
    K2 = B & ~bowl
    V = _rotation(rng, n)
    Q2 = V @ Q @ V.T
    q2 = V @ q
    p2 = pr.Quadratic(0.5 * (Q2 + Q2.T), q2, -0.2)
    K3 = (bowl | p2) & pr.Ball(np.zeros(n), 2.5)
    return [("in the bowl's hole", K1, h + rng.normal(size=n) * 0.02, None),
            ("below the bowl's vertex", K1, np.r_[np.zeros(n - 1), -0.5], None),
            ("inside the bowl (outside of it wanted)", K2, np.r_[np.zeros(n - 1), 1.0], None),
            ("between two paraboloids", K3, -0.8 * (V[:, -1] + np.eye(n)[-1]), None)]


def k_redundant_rows(rng, n):
    """Polytopes with many redundant rows (duplicates, scaled copies, looser offsets, 60–300
    rows for a 2n-facet box), as the set and as a hole."""
    m = int(rng.integers(60, 300))
    E = np.vstack([np.eye(n), -np.eye(n)])
    A = [E, 3.0 * E, E]  # exact duplicates and scaled copies of the facets
    b = [np.ones(2 * n), 3.0 * np.ones(2 * n), np.ones(2 * n)]
    R = rng.standard_normal((m, n))
    R /= np.linalg.norm(R, axis=1, keepdims=True)
    A.append(R)
    b.append(np.abs(R).sum(axis=1) + rng.uniform(0.0, 0.5, m))  # >= the box's support: redundant
    A, b = np.vstack(A), np.concatenate(b)
    P = pr.Polytope(A, b)
    c = rng.uniform(-0.3, 0.3, n)
    K1 = P - pr.Ball(c, 0.5)
    k = rng.uniform(0.5, 2.0, A.shape[0])
    hole = pr.Polytope(A * k[:, None], 0.4 * b * k + (A * k[:, None]) @ c)
    K2 = pr.Box(-2 * np.ones(n), 2 * np.ones(n)) - hole
    return [("outside the polytope", K1, 1.6 * _unit(rng, n) + 0.3, None),
            ("in the ball hole", K1, c + rng.normal(size=n) * 0.02, None),
            ("at the redundant hole's centre", K2, c.copy(), None),
            ("near the redundant hole's vertex", K2, c + 0.37 * np.sign(rng.normal(size=n)),
             None)]


def k_degenerate(rng, n):
    """Degenerate inputs: a hole of radius 1e-4, flat boxes (lo == hi on some axes) in a union,
    duplicate leaves, a hole identical to the set (what is left is its boundary)."""
    c = rng.uniform(-0.5, 0.5, n)
    B = pr.Box(-np.ones(n), np.ones(n))
    K1 = B - pr.Ball(c, 1e-4)
    lo, hi = rng.uniform(-1, 0, n), rng.uniform(0, 1, n)
    lo[0] = hi[0] = rng.uniform(-0.5, 0.5)  # a flat plate
    lo2, hi2 = rng.uniform(-1, 0, n), rng.uniform(0, 1, n)
    lo2[1:] = hi2[1:] = rng.uniform(-0.5, 0.5)  # a segment along axis 0
    K2 = pr.Box(lo, hi) | pr.Box(lo2, hi2)
    hb = pr.Ball(c, 0.4)
    K3 = B - hb - hb - pr.Ball(c.copy(), 0.4)  # the same hole three times
    K4 = B - pr.Box(-np.ones(n), np.ones(n))  # the box's surface
    K5 = pr.Ball(c, 0.8) - pr.Ball(c, 0.8)  # a sphere
    x2 = 0.5 * (lo + hi) + rng.normal(size=n) * 0.3
    return [("in a 1e-4 hole", K1, c + 3e-5 * _unit(rng, n), None),
            ("near a plate and a segment", K2, x2, None),
            ("in a hole written three times", K3, c + rng.normal(size=n) * 0.05, None),
            ("box minus itself, inside", K4, rng.uniform(-0.6, 0.6, n), None),
            ("box minus itself, at the centre", K4, np.zeros(n), None),
            ("ball minus itself, off-centre", K5, c + 0.3 * _unit(rng, n), None),
            ("ball minus itself, outside", K5, c + 1.5 * _unit(rng, n), None)]


_JSON_TEXTS: dict[int, str] = {}
_JSON_ODD = """
{ "sets" : [
    {"hi": [ 3, 3e0 %s ], "type": "box", "lo": [-3.0, -3 %s]},
    {"type": "difference", "sets": [
        {"type": "union", "sets": [{"type": "halfspace", "a": [1, 0 %s], "b": 1E1}]},
        {"type": "ball", "radius": 1, "center": [%s, 0 %s]},
        {"type": "box", "lo": ["-inf", -0.25 %s], "hi": [-1.5, 0.25 %s]},
        {"type": "intersection", "sets": [
            {"type": "ellipsoid", "center": [1.0, 1 %s], "shape": %s}]}
    ]},
    {"type": "complement", "set": {"type": "polytope", "A": %s, "b": [0.5, 0.5, 0.5 %s]}}
  ],
  "type" : "intersection"
}
"""


def k_json_hand_written(rng, n):
    """A set read from JSON text written by hand: integers, ``3e0`` / ``1E1``, ``"-inf"``,
    keys in any order, a one-member union and intersection, a four-set ``difference``, the
    complement of a polytope (a triangle's outside)."""
    extra = lambda v: "".join(f", {v}" for _ in range(n - 2))  # noqa: E731
    z = extra(0)
    cx = round(float(rng.uniform(-1.2, -0.8)), 3)
    S = np.eye(n)
    S[0, 0], S[1, 1] = 4.0, 1.0
    tri = np.zeros((3, n))
    tri[:, :2] = [[1, 0], [-0.5, 0.866], [-0.5, -0.866]]
    text = _JSON_ODD % (extra(3), extra(-3), z, cx, z, extra("-0.25"), extra("0.25"), z,
                        json.dumps(S.astype(int).tolist()), json.dumps(tri.tolist()), "")
    K = pr.from_json(text)
    _JSON_TEXTS[id(K)] = text  # --cli sends the hand-written text itself
    return [("in the ball hole", K, np.r_[cx + 0.1, 0.05, np.zeros(n - 2)], None),
            ("at the triangle's centre", K, np.zeros(n), None),
            ("in the ellipsoid hole", K, np.r_[1.0, 1.0, np.zeros(n - 2)], None),
            ("in the half-open slot", K, np.r_[-2.5, 0.1, np.zeros(n - 2)], None),
            ("beyond the half-space", K, np.r_[2.9, -2.9, np.full(n - 2, 2.9)], None)]


def k_crossing_cylinders(rng, n):
    """Elliptic cylinders (singular ``Ellipsoid`` shapes) along different axes ∩ a box, minus
    a ball where they cross: a 3-way pipe junction."""
    c = rng.uniform(-0.3, 0.3, n)
    cyls = []
    for _ in range(int(rng.integers(2, 4))):
        V = _rotation(rng, n)
        w = np.r_[1.0 / rng.uniform(0.2, 0.4, n - 1) ** 2, 0.0]
        P = (V * w) @ V.T
        cyls.append(pr.Ellipsoid(c, 0.5 * (P + P.T)))
    K = pr.Union(*cyls) & pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    Kh = K - pr.Ball(c, 0.15)
    tw, twh = _quad_twin(K), _quad_twin(Kh)
    return [("at the junction's centre (a hole)", Kh, c.copy(), twh),
            ("between the pipes", K, c + 1.2 * _unit(rng, n), tw),
            ("outside the box, on no axis", K, 2.5 * np.ones(n), tw),
            ("near the hole", Kh, c + 0.05 * _unit(rng, n), twh)]


def k_olympic_rings(rng, n):
    """A union of 3–5 overlapping shells (annuli); the point at a ring's centre (a sphere of
    ties), midway between two centres, and far."""
    cs = [np.zeros(n)]
    for _ in range(int(rng.integers(2, 5))):
        cs.append(cs[-1] + _unit(rng, n) * rng.uniform(1.2, 1.8))
    rings = [pr.Ball(c, 1.0) - pr.Ball(c, 0.7) for c in cs]
    K = pr.Union(*rings)
    return [("at a ring's centre", K, cs[0].copy(), None),
            ("midway between two centres", K, 0.5 * (cs[0] + cs[1]), None),
            ("at the last ring's centre", K, cs[-1].copy(), None),
            ("far", K, cs[-1] + 4.0 * _unit(rng, n), None)]


def k_checkerboard(rng, n):
    """The black cells of a grid (a union of 8–14 unit boxes in 2-D, 3×3×3 alternating in
    3-D); the point at a grid vertex (touching cells: a tie), in a white cell's centre."""
    m = 4 if n == 2 else 3
    cells = []
    for idx in np.ndindex(*([m] * min(n, 3))):
        if sum(idx) % 2 == 0:
            lo = np.zeros(n)
            lo[:len(idx)] = idx
            hi = lo + 1.0
            if n > 3:
                lo[3:], hi[3:] = -0.5, 0.5
            cells.append(pr.Box(lo, hi))
    K = pr.Union(*cells)
    white = np.zeros(n)
    white[:2] = [1.5, 0.5]
    white[2:min(n, 3)] = 0.5
    v = np.zeros(n)
    v[:min(n, 3)] = 1.0
    return [("in a white cell's centre", K, white, None),
            ("at a grid vertex", K, v, None),
            ("outside the board", K, np.r_[-0.7, rng.uniform(0, m, n - 1)], None)]


def k_thin_slab(rng, n):
    """An anisotropic set: a slab 2e-3 thick (a box flat in one axis) minus balls that go
    through it; the point in a hole, above the slab, at a hole's centre."""
    h = np.ones(n)
    h[-1] = 1e-3
    K = pr.Box(-h, h)
    cs = []
    for _ in range(int(rng.integers(2, 6))):
        c = np.r_[rng.uniform(-0.7, 0.7, n - 1), 0.0]
        cs.append(c)
        K = K - pr.Ball(c, rng.uniform(0.1, 0.3))
    return [("at a hole's centre", K, cs[0].copy(), None),
            ("above a hole", K, cs[0] + np.r_[np.zeros(n - 1), 0.05], None),
            ("above the slab", K, np.r_[rng.uniform(-0.5, 0.5, n - 1), 0.3], None)]


def k_on_axis(rng, n):
    """The point on a leaf's axis or at its centre: a box minus an ellipsoid with two equal
    short semi-axes (a circle of ties), minus a cylinder (the point on its axis), a ball
    minus a rotated box at its centre, a ball minus an ellipsoid of revolution at its centre."""
    B = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    c = rng.uniform(-0.3, 0.3, n)
    V = _rotation(rng, n)
    ax = np.full(n, 1.0)
    ax[0] = ax[1] = 0.4  # two equal short axes
    E = pr.Ellipsoid(c, 0.5 * ((V * ax**-2) @ V.T + ((V * ax**-2) @ V.T).T))
    cyl, cq, _ = _cylinder(rng, n, c, 0.5)
    Bc = B - cyl
    return [("at an ellipsoid hole's centre (circle of ties)", B - E, c.copy(), None),
            ("on a cylinder hole's axis", Bc, c.copy(), _quad_twin(Bc)),
            ("at a rotated box hole's centre", pr.Ball(c, 2.0) - rotated_box(
                rng, c, np.full(n, 0.5)), c.copy(), None),
            ("on an ellipsoid hole's long axis", B - E, c + 0.3 * V[:, -1], None)]


def k_sausage(rng, n):
    """A tube: the union of 10–20 overlapping balls along a random smooth curve, minus balls
    on the curve; the point on the curve in a hole, between two bends, far."""
    m = int(rng.integers(10, 21))
    t = np.linspace(0, 1, m)
    a, b = rng.normal(size=n), rng.normal(size=n)
    P = np.outer(np.sin(3 * t), a) + np.outer(np.cos(2 * t), b)
    r = 0.25
    K = pr.Union(*[pr.Ball(p, r) for p in P])
    j = int(rng.integers(2, m - 2))
    K = K - pr.Ball(P[j], 0.15)
    return [("on the curve in a hole", K, P[j].copy(), None),
            ("beside the tube", K, P[m // 2] + 0.6 * _unit(rng, n), None),
            ("far", K, P.mean(axis=0) + 5.0 * _unit(rng, n), None)]


def k_weighted_diag_dense(rng, n):
    """A box minus ellipsoids and boxes in a diagonal metric (weights over 1e-2 … 1e2) and in
    a dense one (rotated, κ=1e3)."""
    K = pr.Box(-np.ones(n), np.ones(n))
    cs = []
    for j in range(int(rng.integers(2, 5))):
        c = rng.uniform(-0.6, 0.6, n)
        cs.append(c)
        K = K - (pr.Ellipsoid(c, rotated_spd(rng, n, 0.15, 0.35)) if j % 2 == 0
                 else pr.Box(c - rng.uniform(0.1, 0.3, n), c + rng.uniform(0.1, 0.3, n)))
    D = np.diag(np.logspace(-2, 2, n)[rng.permutation(n)])
    G = fisher(rng, n, 1e3)
    x = cs[0] + rng.normal(size=n) * 0.02
    return [("in a hole, diagonal W", K, x, None, D),
            ("in a hole, dense W", K, x, None, G),
            ("outside, diagonal W", K, 1.5 * _unit(rng, n), None, D),
            ("in a box hole, dense W", K, cs[1 % len(cs)].copy(), None, G)]


def k_union_of_holey(rng, n):
    """A union of 3–5 boxes each with a ball hole, overlapping so that one's hole is covered
    by another; the point in a covered hole, in an uncovered one, far."""
    pieces, hs = [], []
    for _ in range(int(rng.integers(3, 6))):
        c = rng.uniform(-1.0, 1.0, n)
        h = c + rng.normal(size=n) * 0.1
        hs.append(h)
        pieces.append(pr.Box(c - 0.8, c + 0.8) - pr.Ball(h, rng.uniform(0.3, 0.5)))
    K = pr.Union(*pieces)
    return [("in the first hole", K, hs[0].copy(), None),
            ("in the last hole", K, hs[-1] + rng.normal(size=n) * 0.03, None),
            ("far", K, 3.0 * _unit(rng, n), None)]


def k_matryoshka(rng, n):
    """Nested differences 6–10 deep: ``B1 − (B2 − (B3 − …))`` of concentric-ish balls and
    boxes (alternating rings); the point at the common centre, in a ring, outside."""
    depth = int(rng.integers(6, 11))
    c = rng.uniform(-0.2, 0.2, n)
    radii = np.sort(rng.uniform(0.2, 3.0, depth))[::-1]
    radii = np.maximum(radii, np.linspace(3.0, 0.3, depth))  # distinct, decreasing
    sets = []
    for j, r in enumerate(radii):
        cj = c + rng.normal(size=n) * 0.02
        sets.append(pr.Ball(cj, r) if j % 3 else pr.Box(cj - r / math.sqrt(n), cj + r
                                                        / math.sqrt(n)) | pr.Ball(cj, 0.9 * r))
    K = sets[-1]
    for s in sets[-2::-1]:
        K = s - K
    w = _unit(rng, n)
    out_pts = [c + t * w for t in np.linspace(0.0, 3.0, 121) if not K.contains(c + t * w)]
    return [("at the centre", K, c.copy(), None),
            ("in the innermost removed ring", K, out_pts[0], None),
            ("in a middle removed ring", K, out_pts[len(out_pts) // 2], None),
            ("outside", K, c + 3.5 * _unit(rng, n), None)]


def k_hull_obstacles(rng, n):
    """Obstacles given as point clouds: a box minus the convex hulls (``scipy.spatial.
    ConvexHull``: many small, nearly coplanar facets) of 3–6 random clouds of 12–40 points."""
    from scipy.spatial import ConvexHull

    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    cs = []
    for _ in range(int(rng.integers(3, 7))):
        c = rng.uniform(-1.2, 1.2, n)
        cs.append(c)
        P = c + rng.normal(size=(int(rng.integers(12, 41)), n)) * rng.uniform(0.1, 0.4, n)
        H = ConvexHull(P)
        A, b = H.equations[:, :-1], -H.equations[:, -1]
        K = K - pr.Polytope(A, b)
    return [("in the first hull", K, cs[0] + rng.normal(size=n) * 0.02, None),
            ("between hulls", K, 0.5 * (cs[0] + cs[1]), None),
            ("outside the box", K, 2.6 * _unit(rng, n), None)]


def k_badly_scaled_rows(rng, n):
    """The same polyhedral set written with rows scaled by 1e-6 … 1e6 (a half-space, a
    polytope hole and a polytope member of a union, each row times a random power of ten)."""
    def rows(A, b):
        s = 10.0 ** rng.integers(-6, 7, A.shape[0])
        return A * s[:, None], b * s

    c = rng.uniform(-0.5, 0.5, n)
    E = np.vstack([np.eye(n), -np.eye(n)])
    hole = pr.Polytope(*rows(E, 0.4 + E @ c))
    a = _unit(rng, n)
    sa = 10.0 ** rng.integers(-6, 7)
    H = pr.Halfspace(a * sa, 1.5 * sa)
    R = random_polytope(rng, c + 1.5 * a, 0.3, 0.6, 2 * n + 2)
    K = (pr.Box(-2 * np.ones(n), 2 * np.ones(n)) & H) - hole
    K = K | pr.Polytope(*rows(R.A, R.b))
    return [("in the scaled hole", K, c + rng.normal(size=n) * 0.02, None),
            ("beyond the scaled half-space", K, c + 3.0 * a, None),
            ("at the hole's centre", K, c.copy(), None)]


def k_self_and_whole(rng, n):
    """A tree minus itself (``K − K``: its boundary), the whole space written as ``B ∪ ~B``
    minus a hole, two boxes sharing a face minus a ball centred on it, and a far point."""
    A = pr.Box(-np.ones(n), np.ones(n)) - pr.Ball(rng.uniform(-0.3, 0.3, n), 0.5)
    B = pr.Ball(np.zeros(n), 1.0)
    e = np.eye(n)[0]
    lo2, hi2 = -np.ones(n), np.ones(n)
    lo2[0], hi2[0] = 1.0, 3.0
    U = pr.Box(-np.ones(n), np.ones(n)) | pr.Box(lo2, hi2)
    return [("K − K, inside K", A - A, rng.uniform(-0.8, 0.8, n), None),
            ("(K − K) ∪ small ball", (A - A) | pr.Ball(np.zeros(n), 0.05),
             rng.uniform(-0.5, 0.5, n), None),
            ("(B ∪ ~B) − hole, in the hole", (B | ~B) - pr.Ball(0.9 * e, 0.3), 0.95 * e, None),
            ("shared face − ball on it", U - pr.Ball(e, 0.4), e + 0.01 * rng.normal(size=n), None),
            ("far point (1e8)", A, 1e8 * _unit(rng, n), None)]


def k_two_quadrics(rng, n):
    """A trust region or ellipsoid intersected with one more curved convex constraint (a
    rotated ellipsoid, the seed's cylinder, a paraboloid bowl): convex sets; the point near, 10
    and 50 away (a long policy-gradient step)."""
    c1 = rng.normal(size=n) * 0.3
    c2 = c1 + rng.normal(size=n) * 0.3
    E1 = pr.Ellipsoid(c1, rotated_spd(rng, n, 0.6, 1.4))
    E2 = pr.Ellipsoid(c2, rotated_spd(rng, n, 0.6, 1.4))
    cyl = pr.Ellipsoid(np.zeros(n), np.diag(np.r_[np.ones(n - 1), 0.0]))
    bowl = pr.Quadratic(np.diag(np.r_[np.ones(n - 1), 0.0]), -np.eye(n)[-1], 0.0)
    out = []
    for tag, K in (("ellipsoid ∩ ellipsoid", E1 & E2), ("cylinder ∩ ball", cyl & pr.Ball(
            c2, 1.2)), ("ball ∩ paraboloid", pr.Ball(c2 + np.eye(n)[-1], 1.0) & bowl)):
        for far in (2.0, 10.0, 50.0):
            out.append((f"{tag}, {far:g} away", K, c1 + far * _unit(rng, n), _quad_twin(K)))
    return out


_NEW7 = {
    "safe-RL cylinder ∩ trust region − unsafe": (k_rl_cylinder_trust, (10,), (10, 20, 50)),
    "(A − B) ∩ (C − D)": (k_diff_cap_diff, (2, 3), (2, 3, 5, 8)),
    "((A − B) ∪ C) − D": (k_nested_diff_union, (2, 3), (2, 3, 5, 8)),
    "quadratic leaves": (k_quadratic_leaves, (2, 3), (2, 3, 5)),
    "redundant polytope rows": (k_redundant_rows, (2, 4), (2, 4, 8, 15)),
    "degenerate inputs": (k_degenerate, (2, 3), (2, 3, 5, 10)),
    "hand-written JSON": (k_json_hand_written, (2, 3), (2, 3, 5)),
    "crossing cylinders": (k_crossing_cylinders, (3,), (3, 4, 6)),
    "olympic rings": (k_olympic_rings, (2, 3), (2, 3, 5)),
    "checkerboard": (k_checkerboard, (2, 3), (2, 3, 5)),
    "thin slab with holes": (k_thin_slab, (2, 3), (2, 3, 5)),
    "point on a leaf's axis or centre": (k_on_axis, (2, 3), (2, 3, 5, 8)),
    "sausage (tube of balls)": (k_sausage, (2, 3), (2, 3, 6)),
    "weighted: diagonal and dense W": (k_weighted_diag_dense, (2, 3), (2, 3, 5, 8)),
    "union of holey boxes": (k_union_of_holey, (2, 3), (2, 3, 5)),
    "matryoshka (nested differences)": (k_matryoshka, (2, 3), (2, 3, 5, 8)),
    "convex-hull obstacles": (k_hull_obstacles, (2, 3), (2, 3, 4)),
    "badly scaled rows": (k_badly_scaled_rows, (2, 3), (2, 3, 5, 10)),
    "K − K; B ∪ ~B; shared faces": (k_self_and_whole, (2, 3), (2, 3, 5, 8)),
    "two curved convex leaves (far steps)": (k_two_quadrics, (3, 10), (3, 6, 10, 20)),
}
_VARIANT7_QUICK = set(_NEW7)



# -- the sixth sweep (--new8) ---------------------------------------------------------------------
def _ball_lens(rng, n, m, c0):
    """``m`` balls all containing ``c0`` whose intersection is a lens around it."""
    K = None
    for _ in range(m):
        d = rng.uniform(0.3, 1.2)
        B = pr.Ball(c0 + d * _unit(rng, n), d + rng.uniform(0.4, 0.9))
        K = B if K is None else K & B
    return K


def k_lens(rng, n):
    """Lenses: the intersection of 3–12 balls (a convex set with many curved faces), the point
    outside near, 10 and 50 away; a lens minus a ball at its centre; a union of two lenses."""
    c0 = rng.uniform(-0.5, 0.5, n)
    L = _ball_lens(rng, n, int(rng.integers(3, 13)), c0)
    c1 = c0 + 1.2 * _unit(rng, n)
    U = L | _ball_lens(rng, n, int(rng.integers(3, 7)), c1)
    u = _unit(rng, n)
    return [("outside, near", L, c0 + 1.3 * u, None),
            ("10 away", L, c0 + 10 * u, None),
            ("50 away", L, c0 + 50 * _unit(rng, n), None),
            ("at the centre of a hole in the lens", L - pr.Ball(c0, 0.25), c0.copy(), None),
            ("between two lenses", U, 0.5 * (c0 + c1) + 0.3 * _unit(rng, n), None)]


def k_quadrics_and_rows(rng, n):
    """Two or three curved convex leaves active together *with* polyhedral rows: two ellipsoids
    ∩ a half-space through both, the seed's cylinder ∩ a ball ∩ two half-spaces, a lens of
    three balls ∩ a box; the point 2, 10 and 50 away."""
    c1 = rng.normal(size=n) * 0.3
    c2 = c1 + rng.normal(size=n) * 0.3
    E1 = pr.Ellipsoid(c1, rotated_spd(rng, n, 0.6, 1.4))
    E2 = pr.Ellipsoid(c2, rotated_spd(rng, n, 0.6, 1.4))
    a = _unit(rng, n)
    H = pr.Halfspace(a, float(a @ (0.5 * (c1 + c2))))
    cyl = pr.Ellipsoid(np.zeros(n), np.diag(np.r_[np.ones(n - 1), 0.0]))
    a2 = _unit(rng, n)
    Kc = cyl & pr.Ball(c2, 1.2) & pr.Halfspace(a, float(a @ c2) + 0.3) & pr.Halfspace(
        a2, float(a2 @ c2) + 0.2)
    L = _ball_lens(rng, n, 3, c1) & pr.Box(c1 - 0.6, c1 + 0.6)
    out = []
    for tag, K in (("ellipsoid ∩ ellipsoid ∩ half-space", E1 & E2 & H),
                   ("cylinder ∩ ball ∩ 2 half-spaces", Kc), ("3-ball lens ∩ box", L)):
        for far in (2.0, 10.0, 50.0):
            out.append((f"{tag}, {far:g} away", K, c1 + far * _unit(rng, n), _quad_twin(K)))
    return out


def k_union_curved_holey(rng, n):
    """A union of curved pieces (rotated ellipsoids, a rotated elliptic cylinder cut by a box,
    a ball) minus holes (balls, a rotated box) placed across the members' rims."""
    V = _rotation(rng, n)
    P = (V * np.r_[0.0, np.full(n - 1, 1 / 0.35**2)]) @ V.T  # a cylinder along V[:, 0]
    cyl = pr.Ellipsoid(np.zeros(n), 0.5 * (P + P.T)) & pr.Box(-1.5 * np.ones(n), 1.5 * np.ones(n))
    cs = [rng.uniform(-0.8, 0.8, n) for _ in range(3)]
    E = [pr.Ellipsoid(c, rotated_spd(rng, n, 0.4, 0.9)) for c in cs[:2]]
    U = E[0] | E[1] | cyl | pr.Ball(cs[2], 0.6)
    h1 = 0.5 * (cs[0] + cs[1])
    h2 = cs[2] + 0.5 * _unit(rng, n)
    K = U - pr.Ball(h1, 0.35) - rotated_box(rng, h2, rng.uniform(0.15, 0.3, n)) - pr.Ball(
        0.8 * V[:, 0], 0.3)
    tw = _quad_twin(K)
    return [("in the hole across two ellipsoids", K, h1 + rng.normal(size=n) * 0.02, tw),
            ("in the box hole", K, h2.copy(), tw),
            ("in the hole on the cylinder's axis", K, 0.8 * V[:, 0], tw),
            ("outside every member", K, 2.2 * _unit(rng, n), tw)]


def k_ellipsoidal_shell(rng, n):
    """Ellipsoidal shells: an ellipsoid minus a concentric similar one half its size (the point
    at the centre: a tie at ± the inner shortest semi-axis), and minus a rotated non-similar
    inner one (the point at its centre, and far)."""
    c = rng.uniform(-0.5, 0.5, n)
    S = rotated_spd(rng, n, 1.0, 2.0)  # semi-axes
    Eo = pr.Ellipsoid(c, S)
    K1 = Eo - pr.Ellipsoid(c, 4.0 * S)
    off = c + 0.1 * _unit(rng, n)
    K2 = Eo - pr.Ellipsoid(off, rotated_spd(rng, n, 0.3, 0.7))
    u = _unit(rng, n)
    return [("similar, at the centre (a tie)", K1, c.copy(), None),
            ("similar, in the hole", K1, c + 0.05 * u, None),
            ("rotated inner, at its centre", K2, off.copy(), None),
            ("rotated inner, far", K2, c + 20 * u, None)]


def k_isolated_corner(rng, n):
    """A box minus ``n + 1`` balls whose spheres all pass through one point ``p`` with outward
    normals that positively span: ``p`` is an isolated point of the set (a corner of many holes).
    The point near ``p`` (the answer is ``p``), at ``p`` itself, at a hole's centre; and with
    ``n`` balls only (a thin cusp left open)."""
    p = rng.uniform(-0.3, 0.3, n)
    U = rng.standard_normal((n + 1, n))
    U -= U.mean(axis=0)
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    B = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    K = B
    cs = []
    for u in U:
        r = rng.uniform(0.5, 0.9)
        cs.append(p + r * u)
        K = K - pr.Ball(p + r * u, r)
    K2 = B
    for cc in cs[:n]:
        K2 = K2 - pr.Ball(cc, float(np.linalg.norm(cc - p)))
    return [("near the isolated point", K, p + 0.01 * _unit(rng, n), None),
            ("at the isolated point", K, p.copy(), None),
            ("at a hole's centre", K, cs[0].copy(), None),
            ("n holes: near the cusp", K2, p + 0.01 * _unit(rng, n), None)]


def _leaf_json(rng, n, kind, at=None):
    c = [round(float(v), 3) for v in (rng.uniform(-0.6, 0.6, n) if at is None else at)]
    if kind == "ball":
        return {"type": "ball", "center": c, "radius": round(float(rng.uniform(0.2, 0.4)), 3)}
    if kind == "box":
        w = rng.uniform(0.1, 0.3, n)
        return {"type": "box", "lo": (np.array(c) - w).tolist(), "hi": (np.array(c) + w).tolist()}
    if kind == "halfspace":
        a = _unit(rng, n)
        return {"type": "halfspace", "a": a.tolist(), "b": float(a @ c) - 1.2}
    if kind == "polytope":
        return {"type": "polytope", "A": (-np.vstack([np.eye(n), -np.ones((1, n))])).tolist(),
                "b": (-np.r_[np.array(c) - 0.3, -(np.sum(c) + 0.3)]).tolist()}
    if kind == "ellipsoid":
        return {"type": "ellipsoid", "center": c, "shape": rotated_spd(rng, n, 0.2, 0.4).tolist()}
    if kind == "cylinder":
        v = _unit(rng, n)
        P = (np.eye(n) - np.outer(v, v)) / 0.15**2
        return {"type": "ellipsoid", "center": c, "shape": P.tolist()}
    if kind == "quadratic":  # a rotated paraboloid's inside, vertex near c
        Q = np.diag(np.r_[np.full(n - 1, 4.0), 0.0])
        q = np.zeros(n)
        q[-1] = -1.0
        return {"type": "quadratic", "Q": Q.tolist(), "q": q.tolist(), "c": c[-1] - 0.3}
    raise ValueError(kind)


def k_json_every_leaf(rng, n):
    """A set read from JSON with every leaf type of the format (ball, box, half-space,
    polytope, ellipsoid, elliptic cylinder = a PSD shape, quadratic) and every node type
    (union, intersection, complement, difference), nested three deep."""
    lf = {k: _leaf_json(rng, n, k) for k in ("ball", "box", "halfspace", "ellipsoid",
                                             "quadratic")}
    mid = np.r_[1.45, rng.uniform(-0.3, 0.3, n - 1)]  # the third member's box [1, 1.9] × ...
    lf["polytope"] = _leaf_json(rng, n, "polytope", mid)
    lf["cylinder"] = _leaf_json(rng, n, "cylinder", mid)
    room = {"type": "box", "lo": [-2.0] * n, "hi": [2.0] * n}
    d = {"type": "intersection", "sets": [
        room,
        {"type": "complement", "set": lf["halfspace"]},
        {"type": "union", "sets": [
            {"type": "difference", "sets": [
                {"type": "ball", "center": [0.0] * n, "radius": 1.5},
                lf["ball"], lf["box"], lf["ellipsoid"]]},
            {"type": "intersection", "sets": [lf["quadratic"], {"type": "box", "lo": [-0.4] * n,
                                                                 "hi": [0.4] * n}]},
            {"type": "difference", "sets": [
                {"type": "box", "lo": [1.0] + [-1.0] * (n - 1), "hi": [1.9] + [1.0] * (n - 1)},
                lf["polytope"], {"type": "complement", "set": lf["cylinder"]}]}]}]}
    text = json.dumps(d, indent=1)
    K = pr.from_json(text)
    _JSON_TEXTS[id(K)] = text
    tw = _quad_twin(K)
    return [("in the ball hole", K, np.asarray(lf["ball"]["center"], float), tw),
            ("in the ellipsoid hole", K, np.asarray(lf["ellipsoid"]["center"], float), tw),
            ("at the polytope hole's corner", K, np.round(mid, 3) - 0.3, tw),
            ("outside the room", K, 2.5 * _unit(rng, n), tw)]


def k_dense_hulls(rng, n):
    """Polytopes given as the convex hull of 25–60 random points in 4–7-D (hundreds of dense
    facets, ``scipy.spatial.ConvexHull``): the hull minus a ball, and a box minus the hull."""
    from scipy.spatial import ConvexHull

    P = rng.normal(size=(int(rng.integers(25, 61)), n)) * rng.uniform(0.5, 1.0, n)
    H = ConvexHull(P)
    A, b = H.equations[:, :-1], -H.equations[:, -1]
    hull = pr.Polytope(A, b)
    m = P.mean(axis=0)
    K1 = hull - pr.Ball(m, 0.3)
    K2 = pr.Box(m - 4.0, m + 4.0) - hull
    v = P[H.vertices[0]]
    return [("outside the hull, near a vertex", K1, m + 1.2 * (v - m), None),
            ("far from the hull", K1, m + 20 * _unit(rng, n), None),
            ("in the ball hole", K1, m + 0.05 * _unit(rng, n), None),
            ("inside the hull hole, at its mean", K2, m.copy(), None),
            ("at a vertex of the hull hole", K2, v.copy(), None)]


def k_very_high_dim(rng, n):
    """200–500-D: a union of 5 balls minus 3 boxes, a box minus 10 balls; the point in a
    hole, far."""
    cs = [rng.normal(size=n) * 0.3 for _ in range(5)]
    U = pr.Union(*[pr.Ball(c, 1.0) for c in cs])
    hs = [cs[j] + 0.3 * _unit(rng, n) for j in range(3)]
    for h in hs:
        U = U - pr.Box(h - 0.2, h + 0.2)
    B = pr.Box(-np.ones(n), np.ones(n))
    hb = [rng.uniform(-0.5, 0.5, n) for _ in range(10)]
    K2 = B
    for h in hb:
        K2 = K2 - pr.Ball(h, 0.8)
    return [("in a box hole of the union", U, hs[0].copy(), None),
            ("far from the union", U, cs[0] + 5.0 * _unit(rng, n), None),
            ("at a ball hole's centre", K2, hb[0].copy(), None),
            ("outside the box", K2, 1.5 * _unit(rng, n) * math.sqrt(n), None)]


def k_rank_deficient(rng, n):
    """Ellipsoids of rank 1 (a slab ``|a·(y − c)| <= w``) and rank ``n − 2`` (a cylinder
    around a plane): as the set and as holes (a box minus a slab is two pieces)."""
    a = _unit(rng, n)
    c = rng.uniform(-0.3, 0.3, n)
    w = rng.uniform(0.2, 0.4)
    slab = pr.Ellipsoid(c, np.outer(a, a) / w**2)
    B = pr.Box(-np.ones(n), np.ones(n))
    K1 = slab & pr.Ball(c, 1.0) - pr.Ball(c, 0.15)
    K2 = B - slab
    out = [("slab ∩ ball − ball, at the centre", K1, c.copy(), _quad_twin(K1)),
           ("slab ∩ ball, far along a", K1, c + 5 * a, _quad_twin(K1)),
           ("box − slab, on the mid-plane (a tie)", K2, c + 0.3 * _perp(rng, a),
            _quad_twin(K2))]
    if n >= 3:
        V = _rotation(rng, n)
        P = (V[:, :2] @ V[:, :2].T) / 0.3**2  # rank 2: a cylinder around an (n−2)-plane
        cyl = pr.Ellipsoid(c, 0.5 * (P + P.T))
        K3 = (cyl & B) - pr.Ball(c + 0.2 * V[:, 2], 0.2)
        out += [("plane-cylinder ∩ box − ball, in the hole", K3, c + 0.2 * V[:, 2],
                 _quad_twin(K3)),
                ("box − plane-cylinder, on its plane", B - cyl, c + 0.3 * V[:, 2],
                 _quad_twin(B - cyl))]
    return out


def k_eccentric(rng, n):
    """Very eccentric rotated ellipsoids (semi-axes 1e-2 … 1e2): as the set (the point far,
    on the long axis, near the thin side) and as a hole in a box (the point at its centre)."""
    V = _rotation(rng, n)
    ax = np.logspace(-2, 2, n)
    S = (V / ax**2) @ V.T
    c = rng.uniform(-0.3, 0.3, n)
    E = pr.Ellipsoid(c, 0.5 * (S + S.T))
    ax2 = np.logspace(-2, 0, n) * 0.5
    S2 = (V / ax2**2) @ V.T
    H = pr.Ellipsoid(c, 0.5 * (S2 + S2.T))
    B = pr.Box(-np.ones(n), np.ones(n))
    return [("far, off every axis", E, c + 300 * _unit(rng, n), None),
            ("beyond the long axis", E, c + 120 * V[:, -1], None),
            ("beside the thin side", E, c + 0.5 * V[:, 0] + 3 * V[:, -1], None),
            ("at a needle hole's centre", B - H, c.copy(), None)]


def k_flat_polytope(rng, n):
    """Lower-dimensional polytopes written as rows (``a·y <= b`` and ``−a·y <= −b``): a polygon
    in a rotated plane of 3–6-D, alone, minus a ball, and in a union with a ball."""
    V = _rotation(rng, n)
    c = rng.uniform(-0.3, 0.3, n)
    N = V[:, 2:]  # normals of the plane spanned by V[:, :2]
    k = int(rng.integers(5, 9))
    ang = np.sort(rng.uniform(0, 2 * np.pi, k))
    D = np.cos(ang)[:, None] * V[:, 0] + np.sin(ang)[:, None] * V[:, 1]
    A = np.vstack([N.T, -N.T, D])
    b = np.r_[N.T @ c, -N.T @ c, 0.8 + D @ c]
    F = pr.Polytope(A, b)
    u = V[:, 0] * 0.3
    return [("off the plane", F, c + 0.5 * V[:, -1] + 0.2 * V[:, 0], None),
            ("in the plane, in a hole", F - pr.Ball(c + u, 0.2), c + u, None),
            ("between the polygon and a ball", F | pr.Ball(c + 2.0 * V[:, -1], 0.5),
             c + 1.1 * V[:, -1], None)]


def _perp(rng, a):
    """A unit vector orthogonal to the unit vector ``a``."""
    w = rng.standard_normal(a.size)
    w -= (w @ a) * a
    return w / np.linalg.norm(w)


def k_on_hole_boundaries(rng, n):
    """The point exactly on boundaries: where two ball holes' spheres meet, on a box hole's
    corner inside a ball hole's rim, on a polytope hole's vertex (distance 0: a member), and
    1e-9 inside both of two holes."""
    B = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    c1 = rng.uniform(-0.5, 0.5, n)
    u = _unit(rng, n)
    r1, r2 = 0.6, 0.5
    d = 0.8
    c2 = c1 + d * u
    K = B - pr.Ball(c1, r1) - pr.Ball(c2, r2)
    t = (d * d + r1 * r1 - r2 * r2) / (2 * d)  # the spheres' meeting circle: along u at t
    w = _perp(rng, u)
    p = c1 + t * u + math.sqrt(r1 * r1 - t * t) * w
    lo = c1 + 0.1
    Kb = B - pr.Box(lo, lo + 0.5) - pr.Ball(lo + 0.5, 0.3)
    S = simplex(rng, np.zeros(n), 0.4)
    from scipy.optimize import linprog

    vtx = linprog(S.A[0], A_ub=S.A, b_ub=S.b, bounds=[(None, None)] * n).x
    return [("on the circle where two holes meet", K, p, None),
            ("1e-9 inside both holes", K, p - 1e-9 * (w + u), None),
            ("at a ball hole's centre on a box hole's corner", Kb, lo + 0.5, None),
            ("on a simplex hole's vertex", B - S, vtx, None)]


_NEW8 = {
    "lenses (intersections of balls)": (k_lens, (2, 3), (2, 3, 5, 10, 20)),
    "curved leaves with rows (far steps)": (k_quadrics_and_rows, (3, 6), (3, 6, 10, 20)),
    "union of curved pieces − holes": (k_union_curved_holey, (2, 3), (2, 3, 5, 8)),
    "ellipsoidal shells": (k_ellipsoidal_shell, (2, 3), (2, 3, 5, 10, 30)),
    "isolated corner of n+1 holes": (k_isolated_corner, (2, 3), (2, 3, 4, 6)),
    "JSON with every leaf type": (k_json_every_leaf, (2, 3), (2, 3, 5)),
    "dense convex hulls": (k_dense_hulls, (4,), (4, 5, 6, 7)),
    "200–500-D": (k_very_high_dim, (200,), (200, 500)),
    "rank-deficient ellipsoids": (k_rank_deficient, (2, 3), (2, 3, 5, 10)),
    "eccentric ellipsoids": (k_eccentric, (2, 3), (2, 3, 5, 10)),
    "flat polytopes": (k_flat_polytope, (3,), (3, 4, 6)),
    "points on hole boundaries": (k_on_hole_boundaries, (2, 3), (2, 3, 5, 10)),
}
_VARIANT8_QUICK = set(_NEW8) - {"200–500-D"}


# -- the seventh sweep (--new9) -------------------------------------------------------------------
# Some kinds carry an exact distance (a sixth item): a closed form or an enumeration that uses
# no solver (the nearest member of a union of convex pieces, each projected by hand; 1-D sets
# by their breakpoints). It is the reference where it exists; SCIP is still run beside it.
def _proj_ellipsoid(x, c, P):
    """The distance from ``x`` to ``{(y − c)ᵀP(y − c) <= 1}`` (``P`` PSD, maybe singular): the
    multiplier of the one constraint by bisection on the secular equation (no solver)."""
    w, V = np.linalg.eigh(0.5 * (P + P.T))
    w = np.maximum(w, 0.0)
    z = V.T @ (np.asarray(x, float) - c)
    if float(np.sum(w * z * z)) <= 1.0:
        return 0.0

    def g(lam):
        return float(np.sum(w * (z / (1.0 + lam * w)) ** 2)) - 1.0

    lo, hi = 0.0, 1.0
    while g(hi) > 0:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if g(mid) > 0:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-16 * hi:
            break
    lam = hi
    return float(np.linalg.norm(z - z / (1.0 + lam * w)))


def _proj_polytope(x, A, b):
    """The distance from ``x`` to ``{A y <= b}`` (small ``n``, few rows) by enumerating the
    active sets: each subset of at most ``n`` rows, its equality-constrained projection, kept
    when feasible with non-negative multipliers (KKT of a convex QP: the optimum)."""
    import itertools

    x = np.asarray(x, float)
    if np.all(A @ x <= b + 1e-12 * (1 + np.abs(b))):
        return 0.0
    m, n = A.shape
    best = math.inf
    for k in range(1, min(n, m) + 1):
        for S in itertools.combinations(range(m), k):
            As = A[list(S)]
            G = As @ As.T
            if np.linalg.matrix_rank(G) < k:
                continue
            lam = np.linalg.solve(G, As @ x - b[list(S)])
            if np.any(lam < -1e-12):
                continue
            y = x - As.T @ lam
            if np.all(A @ y <= b + 1e-9 * (1 + np.abs(b))):
                best = min(best, float(np.linalg.norm(y - x)))
        if math.isfinite(best):
            return best
    return best


class _RotBox:
    """A rotated box kept with its frame (centre, rotation, half widths), as a ``Polytope``."""

    def __init__(self, rng, c, half):
        self.c, self.half = np.asarray(c, float), np.asarray(half, float)
        self.V = _rotation(rng, self.c.size)
        A = np.vstack([self.V.T, -self.V.T])
        self.K = pr.Polytope(A, np.r_[self.half, self.half] + A @ self.c)

    def dist(self, x):
        z = self.V.T @ (np.asarray(x, float) - self.c)
        return float(np.linalg.norm(z - np.clip(z, -self.half, self.half)))


def _dist_box(x, lo, hi):
    return float(np.linalg.norm(x - np.clip(x, lo, hi)))


def _leaf_breaks(leaf):
    """The points of the line where a 1-D leaf's membership can change."""
    if isinstance(leaf, pr.Box):
        return [float(leaf.lo[0]), float(leaf.hi[0])]
    if isinstance(leaf, pr.Ball):
        c, r = float(leaf.center[0]), float(leaf.radius)
        return [c - r, c + r]
    if isinstance(leaf, pr.Ellipsoid):
        c, h = float(leaf.center[0]), 1.0 / math.sqrt(float(leaf.shape[0, 0]))
        return [c - h, c + h]
    if isinstance(leaf, pr.Halfspace):
        return [float(leaf.b) / float(leaf.a[0])]
    if isinstance(leaf, pr.Polytope):
        return [float(bi) / float(ai) for ai, bi in zip(leaf.A[:, 0], leaf.b, strict=True)
                if ai != 0]
    if isinstance(leaf, pr.Quadratic):
        Q, q, c = float(leaf.Q[0, 0]), float(leaf.q[0]), float(leaf.c)
        if Q == 0:
            return [-c / q] if q else []
        disc = q * q - 4 * Q * c
        if disc < 0:
            return []
        s = math.sqrt(disc)
        return [(-q - s) / (2 * Q), (-q + s) / (2 * Q)]
    raise TypeError(type(leaf).__name__)


def _exact_1d(K, x):
    """The distance from ``x`` to a 1-D set: ``x`` itself if a member, else the nearest member
    among the leaves' breakpoints (a closed 1-D set's nearest point is ``x`` or on a breakpoint);
    membership by ``tests/oracle.py``."""
    x = float(np.asarray(x, float).reshape(-1)[0])
    cands = [x] + [p for leaf in oracle._leaves(K) for p in _leaf_breaks(leaf)]
    P = np.array(cands)[:, None]
    ok = oracle.is_member(K, P, 1e-12 * (1.0 + np.abs(P[:, 0]).max()))
    d = [abs(p - x) for p, m in zip(cands, ok, strict=True) if m]
    return min(d) if d else math.inf


def _intervals(rng, m, lo, hi, wmax):
    a = np.sort(rng.uniform(lo, hi, m))
    return [pr.Box([v], [v + rng.uniform(0.02, wmax)]) for v in a]


def k9_one_dim(rng, n):
    """1-D everything: a union of 40 intervals (the point in a gap's middle: a tie), an
    interval minus the complement of a union, a 1-D ellipsoid minus a ball, the outside of a
    quadratic ``y² <= 1`` ∩ a half-line, a polytope of redundant rows, intersections of unions
    of intervals, and a point 1e7 away. Exact distances by the breakpoints."""
    del n
    I1 = _intervals(rng, 40, -20, 20, 0.6)
    U = pr.Union(*I1)
    gaps = [(float(a.hi[0]), float(b.lo[0])) for a, b in zip(I1, I1[1:], strict=False)
            if b.lo[0] > a.hi[0] + 0.05]
    g = gaps[int(rng.integers(len(gaps)))]
    I2 = pr.Union(*_intervals(rng, 6, -3, 3, 0.8))
    K2 = pr.Box([-4.0], [4.0]) - ~I2  # = the box ∩ the union
    hb = pr.Ball([rng.uniform(-1, 1)], 0.4)
    E = pr.Ellipsoid([0.3], [[1 / 2.5**2]]) - hb
    Q = pr.Complement(pr.Quadratic([[1.0]], [0.0], -1.0)) & pr.Halfspace([1.0], 3.0)
    P = pr.Polytope([[1.0], [2.0], [-1.0], [-3.0], [1.0]], [2.0, 3.0, 1.5, 6.0, 5.0])
    A = pr.Union(*_intervals(rng, 8, -5, 5, 1.5))
    B = pr.Union(*_intervals(rng, 8, -5, 5, 1.5))
    C = pr.Union(*_intervals(rng, 8, -5, 5, 1.5)) | pr.Ball([0.0], 0.2)
    AB = pr.Box([-6.0], [6.0]) & (A | pr.Ball([0.0], 0.3)) & (B | pr.Box([-0.25], [0.25])) & C
    out = [("in a gap's middle (a tie)", U, np.array([0.5 * (g[0] + g[1])])),
           ("in a gap, off-centre", U, np.array([g[0] + 0.3 * (g[1] - g[0])])),
           ("1e7 away from the union", U, np.array([1e7])),
           ("box − complement of a union", K2, np.array([rng.uniform(-4, 4)])),
           ("ellipsoid − ball, in the hole", E, hb.center + 0.1),
           ("outside y² <= 1, ∩ y <= 3: at 0", Q, np.array([0.0])),
           ("redundant rows, beyond", P, np.array([4.0])),
           ("∩ of 3 unions of intervals", AB, np.array([rng.uniform(-5, 5)]))]
    return [(p, K, x, None, None, _exact_1d(K, x)) for p, K, x in out]


def k9_polytope_holes(rng, n):
    """An ellipsoid minus rotated boxes, simplices and a random polytope that overlap; the
    point where two holes overlap, at a simplex's centre, at a rotated box's centre, and far."""
    c = rng.uniform(-0.3, 0.3, n)
    E = pr.Ellipsoid(c, rotated_spd(rng, n, 1.5, 2.5))
    h = [c + rng.uniform(-0.6, 0.6, n) for _ in range(5)]
    R1 = rotated_box(rng, h[0], rng.uniform(0.2, 0.4, n))
    R2 = rotated_box(rng, h[0] + 0.25 * _unit(rng, n), rng.uniform(0.2, 0.4, n))
    S1 = simplex(rng, h[1], 0.25)
    S2 = simplex(rng, h[1] + 0.2 * _unit(rng, n), 0.2)
    P = random_polytope(rng, h[2], 0.2, 0.35, 2 * n + 2)
    K = E - R1 - R2 - S1 - S2 - P
    return [("where two rotated boxes overlap", K, h[0] + 0.12 * _unit(rng, n), None),
            ("at a simplex's centre", K, h[1].copy(), None),
            ("at the random polytope's centre", K, h[2].copy(), None),
            ("far", K, c + 8.0 * _unit(rng, n), None)]


def _line_cylinder(c, v, r):
    """The infinite cylinder of radius ``r`` around the line ``c + t v`` (a singular ellipsoid)."""
    v = v / np.linalg.norm(v)
    P = (np.eye(v.size) - np.outer(v, v)) / r**2
    return pr.Ellipsoid(c, 0.5 * (P + P.T))


def k9_cylinder_obstacles(rng, n):
    """Unbounded sets: the outside of three infinite cylinders whose axes cross at one point
    (the point there, on one axis, between them), that ∩ a half-space, and a union of two
    infinite cylinders minus balls on their axes (the point in a hole, far off every axis)."""
    p = rng.uniform(-0.5, 0.5, n)
    vs = [_unit(rng, n) for _ in range(3)]
    Cs = [_line_cylinder(p, v, rng.uniform(0.2, 0.5)) for v in vs]
    K = pr.Intersection(*[pr.Complement(C) for C in Cs])
    a = _unit(rng, n)
    Kh = K & pr.Halfspace(a, float(a @ p) + 0.3)
    U = (Cs[0] | Cs[1]) - pr.Ball(p + 1.5 * vs[0], 0.6) - pr.Ball(p - 1.0 * vs[1], 0.7)
    out = [("where the axes cross", K, p.copy(), None),
           ("on one axis, away from the crossing", K, p + 2.0 * vs[0], None),
           ("∩ half-space, at the crossing", Kh, p.copy(), None),
           ("union − balls, in a hole on an axis", U, p + 1.5 * vs[0], None),
           ("union − balls, far off the axes", U, p + 6.0 * _unit(rng, n), None)]
    return [(pl, Ks, x, _quad_twin(Ks)) for pl, Ks, x, _ in out]


def _piece(rng, n, c, r):
    """A random convex piece containing the ball of radius ``r`` around ``c``."""
    t = int(rng.integers(4))
    if t == 0:
        return pr.Ball(c + 0.3 * r * _unit(rng, n), 1.3 * r + rng.uniform(0, 0.5))
    if t == 1:
        return rotated_box(rng, c, r + rng.uniform(0, 0.6, n))
    if t == 2:
        return pr.Ellipsoid(c, rotated_spd(rng, n, r, r + 0.8))
    a = _unit(rng, n)
    return pr.Halfspace(a, float(a @ c) + r + rng.uniform(0, 0.5))


def k9_cap_of_unions(rng, n):
    """``(A ∪ B) ∩ (C ∪ D) ∩ (E ∪ F) [∩ (G ∪ H)]`` of mixed convex pieces (balls, rotated
    boxes, ellipsoids, half-spaces), each union holding one piece around a common point; and one
    whose unions hold no common point by construction (maybe empty: EMPTY must be proved)."""
    c0 = rng.uniform(-0.5, 0.5, n)
    k = int(rng.integers(3, 5))
    room = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    U = [pr.Union(_piece(rng, n, c0, 0.3), _piece(rng, n, rng.uniform(-2, 2, n), 0.4))
         for _ in range(k)]
    K = pr.Intersection(room, *U)
    V = [pr.Union(*[pr.Ball(rng.uniform(-2, 2, n), rng.uniform(0.3, 0.9)) for _ in range(2)])
         for _ in range(3)]
    K2 = pr.Intersection(room, *V)
    return [("anywhere", K, rng.uniform(-2.5, 2.5, n), None),
            ("near the common point", K, c0 + 0.5 * _unit(rng, n), None),
            ("far", K, c0 + 12 * _unit(rng, n), None),
            ("∩ of unions of random balls (maybe empty)", K2, rng.uniform(-2, 2, n), None)]


def k9_complement_unions(rng, n):
    """Complements of unions and differences of differences: a box ∩ ~(ball ∪ ball ∪
    ellipsoid), a box − (ball − (ball ∪ box)) (islands in a hole), (A ∪ B) − (C ∩ D) (a lens
    hole), ~(~A ∪ ~B) (De Morgan); the point in the holes and on an island."""
    B = pr.Box(-np.ones(n), np.ones(n))
    cs = [rng.uniform(-0.5, 0.5, n) for _ in range(3)]
    H = pr.Union(pr.Ball(cs[0], 0.35), pr.Ball(cs[1], 0.3),
                 pr.Ellipsoid(cs[2], rotated_spd(rng, n, 0.2, 0.4)))
    K1 = B & ~H
    c = rng.uniform(-0.2, 0.2, n)
    isl = c + 0.3 * _unit(rng, n)
    K2 = B - (pr.Ball(c, 0.7) - (pr.Ball(isl, 0.12) | pr.Box(c - 0.08, c + 0.08)))
    u = _unit(rng, n)
    A1, A2 = pr.Ball(c - 0.4 * u, 0.8), pr.Ball(c + 0.4 * u, 0.8)
    L = pr.Ball(c + 0.3 * u, 0.5) & pr.Ball(c - 0.3 * u, 0.5)  # a lens around c
    K3 = (A1 | A2) - L
    K4 = ~(~A1 | ~B) - pr.Ball(c - 0.4 * u, 0.3)
    return [("in a ball of the complemented union", K1, cs[0] + 0.02 * _unit(rng, n), None),
            ("in the ellipsoid of the complemented union", K1, cs[2].copy(), None),
            ("in the hole, beside an island", K2, isl + 0.2 * _unit(rng, n), None),
            ("on the box island's centre", K2, c.copy(), None),
            ("at the lens hole's centre", K3, c.copy(), None),
            ("De Morgan ∩ − ball, in the hole", K4, c - 0.4 * u, None)]


def _grid(n, m, drop, gap=0.0):
    """The cells of an ``m^k`` grid in the first ``k = min(n, 3)`` coordinates (the others in
    [−0.5, 0.5]) but those in ``drop``, each shrunk by ``gap`` on every side."""
    k = min(n, 3)
    cells = []
    for idx in np.ndindex(*([m] * k)):
        if idx in drop:
            continue
        lo, hi = -0.5 * np.ones(n), 0.5 * np.ones(n)
        lo[:k], hi[:k] = np.array(idx, float), np.array(idx, float) + 1.0
        cells.append((lo + gap * (np.arange(n) < k), hi - gap * (np.arange(n) < k)))
    return cells


def k9_tessellation(rng, n):
    """Grids of adjacent boxes sharing faces exactly: a 4×4(×4) grid with a few cells missing
    (the point at a missing cell's centre, a tie between its neighbours' faces; off-centre; on a
    shared face), and the same grid with 1e-6 gaps between cells (the point in a gap).
    Exact distances: the nearest cell."""
    k = min(n, 3)
    m = 4
    interior = [idx for idx in np.ndindex(*([m] * k)) if all(0 < i < m - 1 for i in idx)]
    drop = {interior[int(rng.integers(len(interior)))]}
    while len(drop) < 3:
        drop.add(tuple(int(v) for v in rng.integers(0, m, k)))
    cells = _grid(n, m, drop)
    K = pr.Union(*[pr.Box(lo, hi) for lo, hi in cells])
    hole = np.zeros(n)
    hole[:k] = np.array(sorted(drop & set(interior))[0], float) + 0.5
    face = np.zeros(n)
    face[:k] = rng.integers(0, m, k) + 0.5
    face[0] = float(rng.integers(1, m))
    g = 1e-6
    cg = _grid(n, m, set(), g)
    Kg = pr.Union(*[pr.Box(lo, hi) for lo, hi in cg])
    gp = np.zeros(n)
    gp[:k] = rng.integers(0, m, k) + 0.5
    gp[0] = float(rng.integers(1, m))

    def ex(C, x):
        return min(_dist_box(x, lo, hi) for lo, hi in C)

    off = hole + 0.2 * _unit(rng, n)
    out = [("at a missing cell's centre (a tie)", K, hole, cells),
           ("in a missing cell, off-centre", K, off, cells),
           ("on a shared face", K, face, cells),
           ("in a 1e-6 gap between cells", Kg, gp, cg),
           ("outside the grid", K, np.r_[-0.4, rng.uniform(0, m, n - 1)], cells)]
    return [(p, Ks, x, None, None, ex(C, x)) for p, Ks, x, C in out]


def k9_duplicates(rng, n):
    """Duplicate and coincident leaves: a union of one ball three times minus one hole three
    times, a ball ∪ the same ball as an ellipsoid, a box ∩ itself as a polytope minus a box
    hole written as a box and as a polytope, a union with an empty member (two disjoint balls'
    intersection), and an empty set (two disjoint balls ∩ each other, minus a hole)."""
    c = rng.uniform(-0.5, 0.5, n)
    r = rng.uniform(0.8, 1.2)
    Bl = pr.Ball(c, r)
    h = c + 0.3 * _unit(rng, n)
    H = pr.Ball(h, 0.3)
    K1 = pr.Union(Bl, pr.Ball(c, r), pr.Ball(c, r)) - H - pr.Ball(h, 0.3) - H
    K2 = (Bl | pr.Ellipsoid(c, np.eye(n) / r**2)) - pr.Ball(h, 0.3)
    lo, hi = -np.ones(n), np.ones(n)
    Bx = pr.Box(lo, hi)
    Px = pr.Polytope(np.vstack([np.eye(n), -np.eye(n)]), np.r_[hi, -lo])
    hl, hh = c - 0.2, c + 0.2
    K3 = (Bx & Px) - pr.Box(hl, hh) - pr.Polytope(np.vstack([np.eye(n), -np.eye(n)]),
                                                   np.r_[hh, -hl])
    u = _unit(rng, n)
    empty = pr.Ball(c + 2 * u, 0.5) & pr.Ball(c - 2 * u, 0.5)
    K4 = pr.Union(empty, pr.Ball(c + 3 * u, 0.4))
    K5 = empty - pr.Ball(c, 0.1)
    return [("×3 union − ×3 hole, in the hole", K1, h + 0.05 * _unit(rng, n), None),
            ("ball ∪ the same ellipsoid − hole", K2, h.copy(), None),
            ("box ∩ its polytope − hole twice, at its centre", K3, c.copy(), None),
            ("a union with an empty member", K4, c.copy(), None),
            ("an empty intersection − hole", K5, c.copy(), None)]


def k9_far_points(rng, n):
    """The point 1e6, 1e7 and 1e8 away from a box minus interior balls, a union of rotated
    ellipsoids, a spherical shell; exact distances (the box's clip, the nearest ellipsoid, the
    outer sphere)."""
    B = pr.Box(-np.ones(n), np.ones(n))
    K1 = B
    for _ in range(3):
        K1 = K1 - pr.Ball(rng.uniform(-0.4, 0.4, n), 0.3)
    Es = [(rng.uniform(-1, 1, n), rotated_spd(rng, n, 0.3, 1.0)) for _ in range(3)]
    K2 = pr.Union(*[pr.Ellipsoid(cc, P) for cc, P in Es])
    cs = rng.uniform(-0.5, 0.5, n)
    K3 = pr.Ball(cs, 1.5) - pr.Ball(cs, 1.0)
    out = []
    for far in (1e6, 1e7, 1e8):
        x = far * _unit(rng, n)
        out += [(f"box − balls, {far:.0e} away", K1, x, None, None,
                 float(np.linalg.norm(x - np.clip(x, -1, 1)))),
                (f"union of ellipsoids, {far:.0e} away", K2, x, None, None,
                 min(_proj_ellipsoid(x, cc, P) for cc, P in Es)),
                (f"shell, {far:.0e} away", K3, x, None, None,
                 float(np.linalg.norm(x - cs)) - 1.5)]
    return out


def k9_metric_spread(rng, n):
    """Diagonal metrics of huge spread (weights log-spaced 1e-4 … 1e4, permuted; condition
    1e8) and a rotated one of condition 1e8: a box minus balls, a union of ellipsoids, a
    polytope minus a ball; the point in a hole and outside."""
    d = rng.permutation(np.logspace(-4, 4, n))
    Wd = np.diag(d)
    Wr = fisher(rng, n, 1e8) * 1e4
    K1 = pr.Box(-np.ones(n), np.ones(n))
    hs = [rng.uniform(-0.5, 0.5, n) for _ in range(3)]
    for hc in hs:
        K1 = K1 - pr.Ball(hc, 0.3)
    K2 = pr.Union(*[pr.Ellipsoid(rng.uniform(-1, 1, n), rotated_spd(rng, n, 0.3, 1.0))
                    for _ in range(3)])
    pc = rng.uniform(-0.3, 0.3, n)
    K3 = random_polytope(rng, pc, 0.8, 1.2, 2 * n + 2) - pr.Ball(pc, 0.3)
    out = []
    for tag, W in (("diag 1e-4…1e4", Wd), ("rotated κ=1e8", Wr)):
        out += [(f"box − balls, in a hole, {tag}", K1, hs[0] + 0.02 * _unit(rng, n), None, W),
                (f"box − balls, outside, {tag}", K1, 1.6 * _unit(rng, n), None, W),
                (f"union of ellipsoids, between, {tag}", K2, rng.uniform(-1.5, 1.5, n), None, W),
                (f"polytope − ball, at its centre, {tag}", K3, pc.copy(), None, W)]
    return out


def k9_many_leaves(rng, n):
    """Sets of 1 000–5 000 leaves of shapes the benchmark has not: a union of small balls on a
    jittered grid (the point between them, far), a box minus as many disjoint small balls (the
    point in one), a union of 1 000 rotated boxes, a union of 500 ellipsoids. Exact distances:
    the nearest member; the sphere of the hole the point is in (the holes are disjoint)."""
    m = {2: 5000, 3: 1000}.get(n, 2000)
    k = int(math.ceil(m ** (1 / min(n, 3))))
    idx = np.array(list(np.ndindex(*([k] * min(n, 3)))))[:m]
    s = 1.0
    C = np.zeros((len(idx), n))
    C[:, :idx.shape[1]] = idx * s
    C += rng.uniform(-0.1, 0.1, C.shape) * s
    R = rng.uniform(0.15, 0.3, len(C)) * s
    U = pr.Union(*[pr.Ball(c, r) for c, r in zip(C, R, strict=True)])
    mid = C[len(C) // 2] + 0.5 * s * np.r_[1.0, np.zeros(n - 1)] + 0.1 * _unit(rng, n)
    far = C.mean(axis=0) + 50 * _unit(rng, n)

    def d_balls(x):
        return float(max(0.0, (np.linalg.norm(C - x, axis=1) - R).min()))

    lo, hi = C.min(axis=0) - 0.6, C.max(axis=0) + 0.6
    Kh = pr.Intersection(pr.Box(lo, hi), *[~pr.Ball(c, r) for c, r in zip(C, R, strict=True)])
    j = len(C) // 3
    xin = C[j] + 0.3 * R[j] * _unit(rng, n)
    d_in = float(R[j] - np.linalg.norm(xin - C[j]))
    nb = 1000 if n >= 3 else 1500
    Bs = [_RotBox(rng, C[i % len(C)] + rng.uniform(-0.2, 0.2, n), rng.uniform(0.05, 0.25, n))
          for i in range(nb)]
    UB = pr.Union(*[b.K for b in Bs])
    xb = C[7] + 0.5 * _unit(rng, n)
    ne = 500
    Es = [(C[i] + rng.uniform(-0.2, 0.2, n), rotated_spd(rng, n, 0.08, 0.3)) for i in range(ne)]
    UE = pr.Union(*[pr.Ellipsoid(c, P) for c, P in Es])
    xe = C[11] + 0.45 * _unit(rng, n)
    return [(f"{len(C)} balls, between them", U, mid, None, None, d_balls(mid)),
            (f"{len(C)} balls, far", U, far, None, None, d_balls(far)),
            (f"box − {len(C)} balls, in a hole", Kh, xin, None, None, d_in),
            (f"{nb} rotated boxes, between", UB, xb, None, None, min(b.dist(xb) for b in Bs)),
            (f"{ne} ellipsoids, between", UE, xe, None, None,
             min(_proj_ellipsoid(xe, c, P) for c, P in Es))]


def _simplices_of_cube(n, lo=0.0, w=1.0):
    """The ``n!`` simplices of the Kuhn triangulation of the cube ``[lo, lo + w]^n``
    (``y_{σ1} >= … >= y_{σn}``), as (A, b) with ``A y <= b``."""
    import itertools

    out = []
    for perm in itertools.permutations(range(n)):
        rows, rhs = [], []
        e = np.eye(n)
        rows.append(e[perm[0]])  # y_{σ1} <= lo + w
        rhs.append(lo + w)
        for a, b in zip(perm, perm[1:], strict=False):  # y_b - y_a <= 0
            rows.append(e[b] - e[a])
            rhs.append(0.0)
        rows.append(-e[perm[-1]])  # y_{σn} >= lo
        rhs.append(-lo)
        out.append((np.array(rows), np.array(rhs)))
    return out


def k9_simplicial(rng, n):
    """Triangulations: a polygon (2-D) as a fan of 6–10 triangles with one missing, a cube as
    the union of its Kuhn simplices (3-D: 6) with one missing; the point in the missing one,
    on a shared facet, outside. Exact distances: the nearest simplex, by active-set
    enumeration."""
    if n == 2:
        k = int(rng.integers(6, 11))
        ang = np.sort(rng.uniform(0, 2 * np.pi, k))
        rad = rng.uniform(0.8, 1.5, k)
        V = np.c_[rad * np.cos(ang), rad * np.sin(ang)]
        simp = []
        for i in range(k):
            T = np.array([[0.0, 0.0], V[i], V[(i + 1) % k]])
            e1, e2 = T[1] - T[0], T[2] - T[0]
            if e1[0] * e2[1] - e1[1] * e2[0] <= 0:
                continue
            A, b = [], []
            for a_, b_ in ((0, 1), (1, 2), (2, 0)):
                e = T[b_] - T[a_]
                nrm = np.array([e[1], -e[0]])
                nrm /= np.linalg.norm(nrm)
                A.append(nrm)
                b.append(float(nrm @ T[a_]))
            simp.append((np.array(A), np.array(b), T.mean(axis=0)))
        miss = int(rng.integers(len(simp)))
        mc = simp[miss][2]
        shared = 0.5 * V[(miss + 3) % k] * rng.uniform(0.2, 0.8)
    else:
        simp = [(A, b, None) for A, b in _simplices_of_cube(n)]
        miss = int(rng.integers(len(simp)))
        A, b, _ = simp[miss]
        # the barycentre of the missing simplex: the mean of its vertices (cube corners)
        verts = [p for p in np.ndindex(*([2] * n))
                 if np.all(A @ np.array(p, float) <= b + 1e-12)]
        mc = np.mean(np.array(verts, float), axis=0)
        shared = np.full(n, 0.5)
        shared[0] = 0.7
        shared[1] = 0.7  # on the facet y_0 = y_1 of two simplices
    rest = [s for i, s in enumerate(simp) if i != miss]
    K = pr.Union(*[pr.Polytope(A, b) for A, b, _ in rest])
    Kall = pr.Union(*[pr.Polytope(A, b) for A, b, _ in simp]) - pr.Ball(mc, 0.05)

    def ex(S, x):
        return min(_proj_polytope(x, A, b) for A, b, _ in S)

    xo = 3.0 * _unit(rng, n) + (0.5 if n > 2 else 0.0)
    out = [("at the missing simplex's centre", K, mc, rest),
           ("on a shared facet", K, shared, rest),
           ("outside", K, xo, rest)]
    res = [(p, Ks, x, None, None, ex(S, x)) for p, Ks, x, S in out]
    res.append(("whole triangulation − ball at a centre", Kall, mc + 0.01 * _unit(rng, n),
                None))
    return res


_NEW9 = {
    "1-D everything": (k9_one_dim, (1,), (1,)),
    "ellipsoid − rotated boxes, simplices, polytope": (k9_polytope_holes, (2, 3), (2, 3, 4, 6)),
    "outside infinite cylinders (unbounded)": (k9_cylinder_obstacles, (3,), (3, 4, 6, 10)),
    "∩ of 3–4 unions": (k9_cap_of_unions, (2, 3), (2, 3, 5, 8)),
    "complements of unions, nested differences": (k9_complement_unions, (2, 3), (2, 3, 5, 8)),
    "tessellations of adjacent boxes": (k9_tessellation, (2, 3), (2, 3, 4, 6)),
    "duplicate and coincident leaves": (k9_duplicates, (2, 3), (2, 3, 5, 10)),
    "points 1e6–1e8 away": (k9_far_points, (2, 3), (2, 3, 5, 10)),
    "metrics of spread 1e8": (k9_metric_spread, (2, 3), (2, 3, 5, 10)),
    "1 000–5 000 leaves of other shapes": (k9_many_leaves, (3,), (2, 3, 5)),
    "simplicial tessellations": (k9_simplicial, (2, 3), (2, 3)),
}
_VARIANT9_QUICK = set(_NEW9) - {"1 000–5 000 leaves of other shapes", "points 1e6–1e8 away"}


# -- the eighth sweep (--new10) -------------------------------------------------------------------
def k10_spacetime(rng, n):
    """Moving obstacles in space-time ``(y, t)``: an (n−1)-D room × [0, 10] minus obstacles that
    hop (a box per 2-s slot, a union over time of box × interval) and obstacles moving at constant
    velocity (sheared prisms: ``|y − c − v t| <= h`` per axis, a polytope in ``(y, t)``). The
    planned state inside a moving obstacle, at a slot boundary, and beyond the horizon; once in a
    metric that makes time 100× dearer than space (a schedule that may barely move)."""
    d = n - 1
    T = 10.0
    room = pr.Box(np.r_[-3 * np.ones(d), 0.0], np.r_[3 * np.ones(d), T])
    K = room
    slot_c = None
    for _ in range(int(rng.integers(2, 5))):
        c, v, h = rng.uniform(-2, 2, d), rng.normal(size=d) * 0.3, rng.uniform(0.2, 0.5, d)
        for s in range(0, 10, 2):
            cs = c + v * s
            K = K - pr.Box(np.r_[cs - h, s], np.r_[cs + h, s + 2])
            if slot_c is None:
                slot_c = np.r_[cs, 2.0]  # on the boundary between two slots
    movers = []
    for _ in range(int(rng.integers(2, 4))):
        c, v, h = rng.uniform(-2, 2, d), rng.normal(size=d) * 0.3, rng.uniform(0.3, 0.6, d)
        e = np.zeros(d + 1)
        e[-1] = 1.0
        A = np.vstack([np.c_[np.eye(d), -v], np.c_[-np.eye(d), v], e, -e])
        b = np.r_[h + c, h - c, T, 0.0]
        movers.append((c, v))
        K = K - pr.Polytope(A, b)
    c, v = movers[0]
    t0 = rng.uniform(2, 8)
    W = np.diag(np.r_[np.ones(d), 100.0])
    return [("inside a moving obstacle", K, np.r_[c + v * t0, t0] + 0.05 * _unit(rng, n), None),
            ("at a slot boundary", K, slot_c, None),
            ("beyond the horizon", K, np.r_[rng.uniform(-2, 2, d), 12.0], None),
            ("inside a mover, time 100× dearer", K, np.r_[c + v * t0, t0], None, W)]


def k10_ellipsoid_caps(rng, n):
    """Intersections of 3–6 ellipsoids (sets defined by several quadratic constraints, a common
    core by construction): the point far and just outside; the same minus two balls near the
    point; the outside of such an intersection (a union of ellipsoid complements)."""
    c0 = rng.uniform(-0.5, 0.5, n)
    m = int(rng.integers(3, 7))
    Es = [pr.Ellipsoid(c0 + 0.3 * _unit(rng, n), rotated_spd(rng, n, 0.6, 2.0)) for _ in range(m)]
    K = pr.Intersection(*Es)
    u = _unit(rng, n)
    y = _member_near(K, c0, rng, 0.3)
    Kh = K - pr.Ball(y, 0.25) - pr.Ball(y + 0.2 * u, 0.2)
    Ko = ~K & pr.Box(-5 * np.ones(n), 5 * np.ones(n))
    return [("far", K, c0 + 8 * u, None),
            ("just outside", K, c0 + 2.2 * u, None),
            ("minus two balls, in a hole", Kh, y + 0.01 * _unit(rng, n), None),
            ("outside of the ∩, at the core", Ko, c0.copy(), None)]


def k10_highdim_few(rng, n):
    """50–200-D: a ball minus 2–4 holes of mixed shapes (a rotated ellipsoid, a rotated box, a
    ball, a simplex) near the centre; the point in a hole, in two overlapping holes, outside."""
    K = pr.Ball(np.zeros(n), 3.0)
    p = rng.normal(size=n) * 0.05
    holes = [pr.Ellipsoid(p + 0.1 * _unit(rng, n), rotated_spd(rng, n, 0.3, 0.8)),
             rotated_box(rng, p + 0.2 * _unit(rng, n), rng.uniform(0.1, 0.4, n)),
             pr.Ball(p + 0.3 * _unit(rng, n), 0.5)]
    if rng.random() < 0.5:
        holes.append(simplex(rng, p, 0.3))
    for h in holes:
        K = K - h
    return [("in the holes", K, p.copy(), None),
            ("in the ball hole only", K, p + 0.3 * _unit(rng, n) + 0.01, None),
            ("outside", K, 3.5 * _unit(rng, n), None)]


def _capsule(rng, n, c, r, L):
    """A capped cylinder: an infinite cylinder ∩ two planes across its axis."""
    v = _unit(rng, n)
    return pr.Intersection(_line_cylinder(c, v, r),
                           pr.Polytope(np.vstack([v, -v]), np.r_[v @ c + L, -v @ c + L]))


def k10_field(rng, n):
    """An obstacle field of mixed shapes: a room minus 15–40 boxes, rotated boxes, balls,
    ellipsoids, capped cylinders and random polytopes; the point in one, in the overlap of two,
    between them, outside the room."""
    room = pr.Box(-4 * np.ones(n), 4 * np.ones(n))
    K = room
    obs = []
    for j in range(int(rng.integers(15, 41))):
        c = rng.uniform(-3.5, 3.5, n)
        t = j % 6
        if t == 0:
            h = rng.uniform(0.2, 0.6, n)
            o = pr.Box(c - h, c + h)
        elif t == 1:
            o = rotated_box(rng, c, rng.uniform(0.2, 0.6, n))
        elif t == 2:
            o = pr.Ball(c, rng.uniform(0.2, 0.6))
        elif t == 3:
            o = pr.Ellipsoid(c, rotated_spd(rng, n, 0.15, 0.7))
        elif t == 4:
            o = _capsule(rng, n, c, rng.uniform(0.1, 0.3), rng.uniform(0.3, 1.0))
        else:
            o = random_polytope(rng, c, 0.2, 0.5, n + 3)
        obs.append((c, o))
        K = K - o
    c1 = obs[1][0]
    c2 = obs[2][0]
    mid = 0.5 * (c1 + c2)
    return [("in a rotated box", K, c1 + 0.05 * _unit(rng, n), None),
            ("in a ball", K, c2.copy(), None),
            ("in a capped cylinder", K, obs[4][0].copy(), None),
            ("between two obstacles", K, mid, None),
            ("outside the room", K, 5.0 * _unit(rng, n), None)]


def k10_parking(rng, n):
    """A parking lot / warehouse: a box minus rows of rotated rectangles (cars, shelves, 30–80),
    some touching; the point in a car, in the gap between two, in the aisle."""
    cols, rows = (10, 4) if n == 2 else (5, 3)
    K = pr.Box(-np.ones(n), np.r_[cols * 1.0 + 1, rows * 3.0 + 1, np.full(n - 2, 3.0)])
    cars = []
    for i in range(cols):
        for j in range(rows):
            if rng.random() < 0.15:
                continue
            c = np.r_[i * 1.0 + 0.5, j * 3.0 + 1.0, np.full(n - 2, 1.0)]
            c[:2] += rng.normal(size=2) * 0.03
            half = np.r_[0.45, 0.9, np.full(n - 2, 0.8)]
            V = np.eye(n)
            a = rng.normal() * 0.08
            V[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
            A = np.vstack([V.T, -V.T])
            car = pr.Polytope(A, np.r_[half, half] + A @ c)
            cars.append(c)
            K = K - car
    c = cars[len(cars) // 2]
    gap = c + np.r_[0.5, 0.0, np.zeros(n - 2)]
    aisle = c + np.r_[0.1, 1.5, np.zeros(n - 2)]
    return [("in a car", K, c + 0.02 * _unit(rng, n), None),
            ("in the gap between two", K, gap, None),
            ("in the aisle", K, aisle, None)]


def _slab(a, b, w):
    return pr.Polytope(np.vstack([a, -a]), np.r_[b + w, w - b])


def k10_slabs(rng, n):
    """Corridors as unions of slabs ``|aᵀy − b| <= w`` inside a box (unbounded pieces cut by
    the box), the same minus pillars (boxes); the point off every slab, at a crossing, far."""
    m = int(rng.integers(3, 7))
    sl = []
    for _ in range(m):
        a = _unit(rng, n)
        sl.append((a, float(rng.uniform(-1, 1)), float(rng.uniform(0.05, 0.2))))
    U = pr.Union(*[_slab(a, b, w) for a, b, w in sl])
    room = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    K = room & U
    Kp, _ = remove_boxes(K, rng, 6, 2.0, (0.05, 0.2))
    x = rng.uniform(-2, 2, n)
    a0, b0, _ = sl[0]
    a1, b1, _ = sl[1]
    # a crossing of the first two slabs' middle planes, near x
    M = np.vstack([a0, a1])
    cr = x + np.linalg.lstsq(M, np.r_[b0, b1] - M @ x, rcond=None)[0]
    return [("off the slabs", K, x, None),
            ("at a crossing", K, cr, None),
            ("minus pillars, off the slabs", Kp, x, None),
            ("far", K, 8 * _unit(rng, n), None)]


def k10_arm(rng, n):
    """A robot arm's reachable workspace: an annulus (ball minus ball) ∩ joint-limit
    half-spaces (a sector) minus 2–5 obstacle balls and boxes; the point at the base, beyond
    reach, in an obstacle, behind the sector."""
    R, r = rng.uniform(1.5, 2.5), rng.uniform(0.3, 0.6)
    u1, u2 = _unit(rng, n), _unit(rng, n)
    K = (pr.Ball(np.zeros(n), R) - pr.Ball(np.zeros(n), r)) & pr.Halfspace(u1, 0.3) \
        & pr.Halfspace(u2, 0.3)
    obs = []
    for _ in range(int(rng.integers(2, 6))):
        c = _member_near(K, -(u1 + u2) * 0.5, rng, 0.8)
        if rng.random() < 0.5:
            o = pr.Ball(c, rng.uniform(0.15, 0.35))
        else:
            h = rng.uniform(0.1, 0.3, n)
            o = pr.Box(c - h, c + h)
        obs.append(c)
        K = K - o
    return [("at the base", K, 0.01 * _unit(rng, n), None),
            ("beyond reach", K, -(u1 + u2) / np.linalg.norm(u1 + u2) * (R + 0.5), None),
            ("in an obstacle", K, obs[0] + 0.02 * _unit(rng, n), None),
            ("behind the sector", K, (u1 + u2) * 1.2, None)]


def _logistic_fisher(rng, n, N=400):
    """The Fisher information of a logistic regression at random correlated data (the metric a
    natural-gradient step uses), damped by 1e-6."""
    L = rng.normal(size=(n, n)) * 0.4 + np.eye(n)
    X = rng.normal(size=(N, n)) @ L
    th = rng.normal(size=n) * 0.5
    p = 1 / (1 + np.exp(-X @ th))
    F = (X * (p * (1 - p))[:, None]).T @ X / N + 1e-6 * np.eye(n)
    return 0.5 * (F + F.T), th


def k10_fisher(rng, n):
    """Natural-gradient steps: a trust region minus unsafe ellipsoids and a box minus balls, in
    the Fisher metric of a logistic regression on correlated data; the step inside an unsafe
    region, outside the trust region."""
    F, th = _logistic_fisher(rng, n)
    K = pr.Ball(th, 1.0)
    bad = []
    for _ in range(int(rng.integers(2, 5))):
        c = th + _unit(rng, n) * rng.uniform(0.2, 0.6)
        bad.append(c)
        K = K - pr.Ellipsoid(c, rotated_spd(rng, n, 0.1, 0.3))
    K2 = pr.Box(th - 1.0, th + 1.0)
    for _ in range(4):
        K2 = K2 - pr.Ball(th + rng.uniform(-0.5, 0.5, n), 0.25)
    w, V = np.linalg.eigh(F)
    return [("step into an unsafe region", K, bad[0] + 0.01 * _unit(rng, n), None, F),
            ("step along the flattest direction", K, th + 3.0 * V[:, 0], None, F),
            ("box − balls, at the centre", K2, th.copy(), None, F)]


def k10_polytope_holes(rng, n):
    """10–20-D: a box minus 3–8 simplices and random polytopes near the point (keep-out
    polytopes in a configuration space); the point in one, in the overlap, outside."""
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    p = rng.normal(size=n) * 0.05
    cs = []
    for j in range(int(rng.integers(3, 9))):
        c = p + _unit(rng, n) * rng.uniform(0.0, 0.4)
        cs.append(c)
        K = K - (simplex(rng, c, 0.3) if j % 2 == 0 else random_polytope(rng, c, 0.25, 0.5,
                                                                         n + 4))
    return [("in the overlap", K, p.copy(), None),
            ("in one", K, cs[-1] + 0.01 * _unit(rng, n), None),
            ("outside", K, 2.5 * _unit(rng, n), None)]


def k10_sensor_cover(rng, n):
    """Sensor coverage: the union of 8–25 sensor footprints, each a ball ∩ two half-spaces
    (a sector) or a lens of two balls; the point in a coverage gap, far."""
    pieces = []
    for _ in range(int(rng.integers(8, 26))):
        c = rng.uniform(-3, 3, n)
        if rng.random() < 0.6:
            a1, a2 = _unit(rng, n), _unit(rng, n)
            pieces.append(pr.Ball(c, rng.uniform(0.5, 1.2)) & pr.Halfspace(a1, float(a1 @ c) + 0.1)
                          & pr.Halfspace(a2, float(a2 @ c) + 0.1))
        else:
            u = _unit(rng, n)
            pieces.append(pr.Ball(c + 0.3 * u, 0.8) & pr.Ball(c - 0.3 * u, 0.8))
    K = pr.Union(*pieces)
    return [("in a gap", K, rng.uniform(-2, 2, n), None),
            ("far", K, 9 * _unit(rng, n), None)]


def k10_range_rings(rng, n):
    """Range-only localisation: the intersection of 2–4 spherical shells (distance to each
    beacon within [r, R]) and a box; the noisy estimate inside a shell's hole, outside every
    ring, near where rings cross."""
    truth = rng.uniform(-1, 1, n)
    rings, beacons = [], []
    for _ in range(int(rng.integers(2, 5))):
        b = rng.uniform(-4, 4, n)
        beacons.append(b)
        d = float(np.linalg.norm(truth - b))
        e = rng.uniform(0.05, 0.2)
        rings.append(pr.Ball(b, d + e) - pr.Ball(b, max(d - e, 1e-3)))
    K = pr.Intersection(pr.Box(-5 * np.ones(n), 5 * np.ones(n)), *rings)
    return [("noisy estimate", K, truth + rng.normal(size=n) * 0.4, None),
            ("near the truth", K, truth + rng.normal(size=n) * 0.05, None),
            ("at a beacon", K, beacons[0].copy(), None)]


def k10_path(rng, n):
    """A point moving along a straight path through a box minus 20 balls and boxes: eight
    consecutive nearby points (the projection a controller asks for at every step)."""
    K = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    K, _ = remove_boxes(K, rng, 10, 2.5, (0.1, 0.5))
    p0, p1 = rng.uniform(-2.5, 2.5, n), rng.uniform(-2.5, 2.5, n)
    hole = []
    for _ in range(10):
        c = p0 + rng.uniform(0, 1) * (p1 - p0) + rng.normal(size=n) * 0.2
        hole.append(c)
        K = K - pr.Ball(c, rng.uniform(0.2, 0.5))
    return [(f"step {i} of 8", K, p0 + (i / 7) * (p1 - p0), None) for i in range(8)]


def k10_cpo_step(rng, n):
    """A constrained policy step (CPO-like): the KL trust region (an ellipsoid shaped by a
    Fisher matrix) ∩ 1–3 linearised cost constraints (half-spaces), 20–100-D; the same minus an
    unsafe ball; the gradient step far outside."""
    F, th = _logistic_fisher(rng, n)
    E = pr.Ellipsoid(th, F / 0.01)
    hs = []
    for _ in range(int(rng.integers(1, 4))):
        a = _unit(rng, n)
        hs.append(pr.Halfspace(a, float(a @ th) + rng.uniform(0.0, 0.05)))
    K = pr.Intersection(E, *hs)
    g = rng.normal(size=n)
    y = _member_near(K, th, rng, 0.01)
    Kh = K - pr.Ball(y, 0.02)
    return [("the gradient step", K, th + g, None),
            ("a short step", K, th + 0.05 * g / np.linalg.norm(g), None),
            ("minus an unsafe ball, in it", Kh, y + 0.001 * _unit(rng, n), None)]


def k10_caps_rows(rng, n):
    """∩ of 2–4 rotated ellipsoids ∩ a polytope of n + 2 … 2n rows (a common core), 3–10-D;
    the point far and just outside."""
    c0 = rng.uniform(-0.5, 0.5, n)
    Es = [pr.Ellipsoid(c0 + 0.3 * _unit(rng, n), rotated_spd(rng, n, 0.6, 2.0))
          for _ in range(int(rng.integers(2, 5)))]
    P = random_polytope(rng, c0, 0.5, 1.2, int(rng.integers(n + 2, 2 * n + 1)))
    K = pr.Intersection(*Es, P)
    u = _unit(rng, n)
    return [("far", K, c0 + 8 * u, None), ("just outside", K, c0 + 1.5 * u, None)]


def k10_union_ellipsoids_hd(rng, n):
    """A union of 4–8 rotated ellipsoids in 10–30-D (reachable sets of several modes); the point
    between them, far."""
    Es = [pr.Ellipsoid(rng.uniform(-1, 1, n), rotated_spd(rng, n, 0.2, 1.0))
          for _ in range(int(rng.integers(4, 9)))]
    K = pr.Union(*Es)
    return [("between", K, rng.uniform(-1, 1, n), None), ("far", K, 6 * _unit(rng, n), None)]


def k10_ellipsoid_minus_ellipsoids(rng, n):
    """An ellipsoid minus 1–3 eccentric rotated ellipsoids, 10–30-D; the point in a hole, in
    two, outside."""
    E = pr.Ellipsoid(np.zeros(n), rotated_spd(rng, n, 1.5, 3.0))
    p = rng.normal(size=n) * 0.05
    K = E
    for _ in range(int(rng.integers(1, 4))):
        K = K - pr.Ellipsoid(p + 0.2 * _unit(rng, n), rotated_spd(rng, n, 0.1, 0.8))
    return [("in the holes", K, p.copy(), None), ("outside", K, 4 * _unit(rng, n), None)]


_NEW10 = {
    "space-time: moving obstacles": (k10_spacetime, (3,), (2, 3, 4)),
    "∩ of 3–6 ellipsoids": (k10_ellipsoid_caps, (2, 5), (2, 3, 5, 10)),
    "50–200-D with few mixed holes": (k10_highdim_few, (50,), (50, 100, 200)),
    "obstacle field of mixed shapes": (k10_field, (3,), (2, 3, 4)),
    "parking lot of rotated boxes": (k10_parking, (2, 3), (2, 3)),
    "unions of slabs in a box": (k10_slabs, (2, 4), (2, 3, 6, 10)),
    "arm workspace: annulus ∩ sector − obstacles": (k10_arm, (2, 3), (2, 3, 6)),
    "logistic Fisher metric": (k10_fisher, (4, 10), (4, 10, 20, 50)),
    "10–20-D polytope holes": (k10_polytope_holes, (10,), (10, 20)),
    "sensor coverage (union of sectors and lenses)": (k10_sensor_cover, (2, 3), (2, 3, 5)),
    "range rings (∩ of shells)": (k10_range_rings, (2, 3), (2, 3, 5)),
    "a path through obstacles": (k10_path, (2, 3), (2, 3, 6)),
    "CPO step: KL ellipsoid ∩ cost half-spaces": (k10_cpo_step, (20,), (20, 50, 100)),
    "∩ of ellipsoids ∩ polytope": (k10_caps_rows, (3, 6), (3, 6, 10)),
    "union of ellipsoids in 10–30-D": (k10_union_ellipsoids_hd, (10,), (10, 20, 30)),
    "ellipsoid − ellipsoids in 10–30-D": (k10_ellipsoid_minus_ellipsoids, (10,), (10, 20, 30)),
}
_VARIANT10_QUICK = set(_NEW10) - {"50–200-D with few mixed holes"}


# -- the ninth sweep (--new11) --------------------------------------------------------------------
def _triangle(p0, p1, p2):
    """The triangle with vertices ``p0, p1, p2`` (2-D) as a 3-row ``Polytope``."""
    V = np.array([p0, p1, p2], float)
    A, b = [], []
    for i in range(3):
        a, c = V[i], V[(i + 1) % 3]
        nrm = np.array([c[1] - a[1], a[0] - c[0]])
        if nrm @ (V[(i + 2) % 3] - a) > 0:
            nrm = -nrm
        nrm /= np.linalg.norm(nrm)
        A.append(nrm)
        b.append(nrm @ a)
    return pr.Polytope(np.array(A), np.array(b))


def k11_polygon_room(rng, n):
    """A 2-D room: a convex polygon of 6–12 walls (or an L of two boxes in 3-D) minus 10–40
    rotated rectangles (furniture, some overlapping); the point in one, in the overlap of two,
    exactly at a rectangle's corner, outside the room."""
    if n == 2:
        ang = np.sort(rng.uniform(0, 2 * np.pi, int(rng.integers(6, 13))))
        P = np.c_[np.cos(ang), np.sin(ang)] * rng.uniform(4.0, 5.0, (ang.size, 1))
        from scipy.spatial import ConvexHull

        H = ConvexHull(P)
        room = pr.Polytope(H.equations[:, :-1], -H.equations[:, -1])
    else:
        room = pr.Box(-3 * np.ones(n), 3 * np.ones(n)) | pr.Box(
            np.r_[-3.0, 0.0, -3 * np.ones(n - 2)], np.r_[6.0, 3.0, 3 * np.ones(n - 2)])
    K = room
    rects = []
    for j in range(int(rng.integers(10, 41))):
        c = rng.uniform(-2.5, 2.5, n) if j != 1 else rects[0][0] + 0.3 * _unit(rng, n)
        half = rng.uniform(0.15, 0.6, n)
        V = _rotation(rng, n)
        A = np.vstack([V.T, -V.T])
        K = K - pr.Polytope(A, np.r_[half, half] + A @ c)
        rects.append((c, V, half))
    c0, V0, h0 = rects[2]
    corner = c0 + V0 @ h0  # a vertex of the third rectangle
    return [("in a rectangle", K, rects[3][0] + 0.02 * _unit(rng, n), None),
            ("in the overlap of two", K, 0.5 * (rects[0][0] + rects[1][0]), None),
            ("at a rectangle's corner", K, corner, None),
            ("outside the room", K, 7.0 * _unit(rng, n), None)]


def _maze(rng, shape, w=0.2):
    """A random maze on a grid of cells (depth-first spanning tree): the free space is the union
    of a box per cell (half width ``w`` around its centre) and a box per passage."""
    shape = tuple(shape)
    cells = list(np.ndindex(*shape))
    seen, stack, boxes, passages = {cells[0]}, [cells[0]], [], []
    while stack:
        c = stack[-1]
        nb = []
        for ax in range(len(shape)):
            for s in (-1, 1):
                d = list(c)
                d[ax] += s
                d = tuple(d)
                if 0 <= d[ax] < shape[ax] and d not in seen:
                    nb.append(d)
        if not nb:
            stack.pop()
            continue
        d = nb[int(rng.integers(len(nb)))]
        seen.add(d)
        stack.append(d)
        passages.append((c, d))
    for c in cells:
        p = np.array(c, float)
        boxes.append(pr.Box(p - w, p + w))
    for c, d in passages:
        p, q = np.array(c, float), np.array(d, float)
        boxes.append(pr.Box(np.minimum(p, q) - w, np.maximum(p, q) + w))
    return pr.Union(*boxes), passages


def k11_maze(rng, n):
    """A maze: free space = the union of corridor boxes (5×5 … 7×7 cells in 2-D, 3×3×3 in 3-D;
    49–97 boxes); the point in a wall between two corridors, at the centre of a grid square
    (equidistant from its four corridors), far outside, and on a corridor's wall exactly."""
    m = int(rng.integers(5, 8)) if n == 2 else 3
    K, passages = _maze(rng, (m,) * n)
    cells = {tuple(c) for c in np.ndindex(*(m,) * n)}
    linked = {frozenset(p) for p in passages}
    # two neighbouring cells with no passage between them: the wall between them
    wall = None
    for c in sorted(cells):
        for ax in range(n):
            d = list(c)
            d[ax] += 1
            if tuple(d) in cells and frozenset((c, tuple(d))) not in linked:
                wall = 0.5 * (np.array(c, float) + np.array(d, float))
                break
        if wall is not None:
            break
    if wall is None:
        wall = np.full(n, 0.5)
    sq = np.full(n, 0.5) + np.floor(rng.uniform(0, m - 1, n))
    on = np.zeros(n)
    on[0] = 0.2
    return [("in a wall", K, wall + 0.03 * _unit(rng, n), None),
            ("at a grid square's centre", K, sq, None),
            ("far outside", K, np.full(n, (m - 1) / 2) + 3.0 * m * _unit(rng, n), None),
            ("on a corridor's wall", K, on, None)]


def k11_cspace(rng, n):
    """A manipulator's configuration space: joint limits (a box, 3–7 joints) minus self-collision
    zones — rotated ellipsoids over all joints, and elliptic cylinders over two joints (free in
    the others: a singular ``Ellipsoid``); the configuration in a zone, in two, beyond a limit."""
    lo, hi = -rng.uniform(2.0, 3.1, n), rng.uniform(2.0, 3.1, n)
    K = pr.Box(lo, hi)
    zones = []
    for j in range(int(rng.integers(3, 8))):
        c = rng.uniform(0.6 * lo, 0.6 * hi)
        if j % 2 == 0:
            E = pr.Ellipsoid(c, rotated_spd(rng, n, 0.3, 1.2))
        else:
            i, k = rng.choice(n, 2, replace=False)
            S = np.zeros((n, n))
            S[np.ix_([i, k], [i, k])] = rotated_spd(rng, 2, 0.2, 0.8)
            E = pr.Ellipsoid(c, S)
        zones.append(c)
        K = K - E
    beyond = hi.copy()
    beyond[0] += 0.5
    return [("in a zone", K, zones[0] + 0.02 * _unit(rng, n), None),
            ("between two zones", K, 0.5 * (zones[0] + zones[1]), None),
            ("beyond a joint limit", K, beyond, None)]


def _tilted_cone(rng, n, apex, axis, slope):
    """``{‖(I − aaᵀ)(y − p)‖ <= slope · aᵀ(y − p)}`` (a unit axis ``a``) as a CvxpySet, and the
    oracle's pieces: the half-space ``aᵀ(y − p) >= 0`` and the indefinite quadratic."""
    import cvxpy as cp

    a = axis / np.linalg.norm(axis)
    Pm = np.eye(n) - np.outer(a, a)
    y = cp.Variable(n)
    K = pr.CvxpySet(y, [cp.norm(Pm @ (y - apex)) <= slope * (a @ (y - apex))])
    Q = Pm - slope**2 * np.outer(a, a)
    iq = IndefiniteQuadratic(Q, -2 * Q @ apex, float(apex @ Q @ apex))
    return K, pr.Halfspace(-a, -float(a @ apex)), iq


def k11_view_cone(rng, n):
    """A camera's field of view: a tilted second-order cone (``CvxpySet``) ∩ a box, minus an
    occluding ball and a box; the target behind the camera, in the occluder, beside the cone."""
    apex = rng.uniform(-0.5, 0.5, n)
    a = _unit(rng, n)
    slope = rng.uniform(0.4, 1.0)
    C, hs, iq = _tilted_cone(rng, n, apex, a, slope)
    B = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    c = apex + 1.5 * a
    h1 = pr.Ball(c, 0.3)
    d = apex + 2.2 * a + 0.2 * _perp(rng, a)
    h2 = pr.Box(d - 0.2, d + 0.2)
    K = (C & B) - h1 - h2
    twin = pr.Intersection(hs, B, pr.Complement(h1), pr.Complement(h2))
    twin._iq = iq
    return [("behind the camera", K, apex - 0.7 * a + 0.1 * _perp(rng, a), twin),
            ("in the occluding ball", K, c + 0.02 * _unit(rng, n), twin),
            ("beside the cone", K, apex + 1.0 * a + 2.0 * _perp(rng, a), twin)]


def k11_hull_union(rng, n):
    """A navigable region given as the union of 4–10 convex hulls of point clouds (each a
    ``Polytope`` from ``scipy.spatial.ConvexHull``); the point between hulls, far, inside one."""
    from scipy.spatial import ConvexHull

    hulls, cs = [], []
    for _ in range(int(rng.integers(4, 11))):
        c = rng.uniform(-2, 2, n)
        P = c + rng.normal(size=(int(rng.integers(n + 3, 25)), n)) * rng.uniform(0.2, 0.6, n)
        H = ConvexHull(P)
        hulls.append(pr.Polytope(H.equations[:, :-1], -H.equations[:, -1]))
        cs.append(c)
    K = pr.Union(*hulls)
    return [("between hulls", K, 0.5 * (cs[0] + cs[1]) + 0.3 * _unit(rng, n), None),
            ("far", K, 8.0 * _unit(rng, n), None),
            ("inside one", K, cs[0].copy(), None)]


def k11_offcentre_annulus(rng, n):
    """A ball minus an off-centre ball inside it (a torus-like eccentric annulus), and minus one
    tangent to its sphere from inside; exact distances (the hole's or the outer sphere's):
    the point in the hole, at the hole's centre, on the thin side, outside."""
    R = rng.uniform(1.5, 3.0)
    c1 = rng.uniform(-1, 1, n)
    u = _unit(rng, n)
    r = rng.uniform(0.3, 0.6) * R
    off = rng.uniform(0.2, 0.9) * (R - r)
    c2 = c1 + off * u
    K = pr.Ball(c1, R) - pr.Ball(c2, r)
    c3 = c1 + (R - r) * u  # tangent to the outer sphere at c1 + R u
    Kt = pr.Ball(c1, R) - pr.Ball(c3, r)
    v = _perp(rng, u)
    x1 = c2 + 0.4 * r * _unit(rng, n)
    x3 = c1 + (R - 0.1 * r) * u  # in the tangent hole, beside the tangency
    xo = c1 + (R + 0.7) * v
    return [("in the hole", K, x1, None, None, r - float(np.linalg.norm(x1 - c2))),
            ("at the hole's centre", K, c2.copy(), None, None, r),
            ("outside", K, xo, None, None, float(np.linalg.norm(xo - c1)) - R),
            ("tangent hole, beside the tangency", Kt, x3, None, None,
             r - float(np.linalg.norm(x3 - c3))),
            ("tangent hole, at the tangency", Kt, c1 + R * u, None, None, 0.0)]


def k11_trust_polytope(rng, n):
    """A trust region ∩ linearised constraints (a ball ∩ 2–6 half-spaces, one polytope) minus
    2–5 obstacles (balls, boxes, rotated ellipsoids); the gradient step far outside, a short
    step into an obstacle."""
    th = rng.normal(size=n) * 0.3
    rows = int(rng.integers(2, 7))
    A = rng.normal(size=(rows, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    T = pr.Ball(th, 1.0) & pr.Polytope(A, A @ th + rng.uniform(0.05, 0.5, rows))
    K = T
    obs = []
    for j in range(int(rng.integers(2, 6))):
        c = _member_near(T, th, rng, 0.4)
        t = j % 3
        if t == 0:
            o = pr.Ball(c, rng.uniform(0.1, 0.25))
        elif t == 1:
            h = rng.uniform(0.05, 0.2, n)
            o = pr.Box(c - h, c + h)
        else:
            o = pr.Ellipsoid(c, rotated_spd(rng, n, 0.05, 0.25))
        obs.append(c)
        K = K - o
    g = rng.normal(size=n)
    return [("the gradient step", K, th + 3.0 * g / np.linalg.norm(g), None),
            ("a step into an obstacle", K, obs[0] + 0.01 * _unit(rng, n), None),
            ("at the current point", K, th.copy(), None)]


def k11_tiny_huge(rng, n):
    """Tiny and huge features together: a ±1e3 box minus a ball of radius 300, holes of 1e-3 …
    1e-2 (balls, boxes, an ellipsoid) on and near its rim and far away; the point in a tiny
    hole, in the huge one, just inside the huge one's sphere under a tiny hole on it."""
    B = pr.Box(-1e3 * np.ones(n), 1e3 * np.ones(n))
    cH = rng.uniform(-100, 100, n)
    H = pr.Ball(cH, 300.0)
    u = _unit(rng, n)
    rim = cH + 300.0 * u
    K = B - H
    tiny = []
    for j in range(int(rng.integers(3, 8))):
        if j == 0:
            c = rim.copy()  # a tiny hole straddling the huge one's sphere
        elif j < 3:
            c = rim + (0.02 + 0.01 * j) * _unit(rng, n)
        else:
            c = rng.uniform(-900, 900, n)
        t = j % 3
        if t == 0:
            o = pr.Ball(c, rng.uniform(1e-3, 1e-2))
        elif t == 1:
            h = rng.uniform(1e-3, 1e-2, n)
            o = pr.Box(c - h, c + h)
        else:
            o = pr.Ellipsoid(c, rotated_spd(rng, n, 1e-3, 1e-2))
        tiny.append(c)
        K = K - o
    return [("in a tiny hole", K, tiny[1] + 1e-4 * _unit(rng, n), None),
            ("in the huge hole", K, cH + 250.0 * u, None),
            ("just inside the rim, under a tiny hole", K, rim - 1e-3 * u, None),
            ("in a far tiny box", K, tiny[-1].copy(), None)]


def k11_exact_points(rng, n):
    """Points exactly on boundaries, corners and tangencies, with exact distances: a box minus a
    ball tangent to a face (the point at the tangency: 0; at the ball's centre: r), minus a ball
    centred at a corner (the point at the corner: r), minus a cube hole (the point at its
    centre: its half width; at its corner: 0), two tangent ball holes (the point of contact: 0)."""
    B = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    r = rng.uniform(0.3, 0.8)
    e = np.zeros(n)
    e[0] = 1.0
    c = rng.uniform(-0.8, 0.8, n)
    c[0] = 2.0 - r  # tangent to the face y_0 = 2
    K1 = B - pr.Ball(c, r)
    rc = rng.uniform(0.5, 1.0)
    corner = np.full(n, 2.0)
    K2 = B - pr.Ball(corner, rc)
    h = rng.uniform(0.2, 0.5)
    cc = rng.uniform(-1, 1, n)
    K3 = B - pr.Box(cc - h, cc + h)
    u = _unit(rng, n)
    a, b = rng.uniform(0.3, 0.6), rng.uniform(0.3, 0.6)
    ca = rng.uniform(-0.5, 0.5, n)
    cb = ca + (a + b) * u
    K4 = B - pr.Ball(ca, a) - pr.Ball(cb, b)
    return [("at a hole's tangency with a face", K1, c + r * e, None, None, 0.0),
            ("at the tangent hole's centre", K1, c.copy(), None, None, r),
            ("at a corner, a hole centred there", K2, corner, None, None, rc),
            ("at a cube hole's centre", K3, cc.copy(), None, None, h),
            ("at a cube hole's corner", K3, cc + h, None, None, 0.0),
            ("at two holes' point of contact", K4, ca + a * u, None, None, 0.0),
            ("beside the contact, in hole a", K4, ca + 0.9 * a * u, None, None, 0.1 * a)]


def k11_overlapping_holes(rng, n):
    """A box minus 10–30 holes of mixed shapes (balls, boxes, rotated boxes, rotated ellipsoids)
    that all contain the point, of radii 0.2–1.0 around it; the point, and a point 0.1 off."""
    x = rng.uniform(-0.5, 0.5, n)
    K = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    for j in range(int(rng.integers(10, 31))):
        c = x + rng.uniform(0.0, 0.15) * _unit(rng, n)
        s = rng.uniform(0.2, 1.0)
        t = j % 4
        if t == 0:
            o = pr.Ball(c, s)
        elif t == 1:
            o = pr.Box(c - s * rng.uniform(0.5, 1, n), c + s * rng.uniform(0.5, 1, n))
        elif t == 2:
            o = rotated_box(rng, c, s * rng.uniform(0.5, 1, n))
        else:
            o = pr.Ellipsoid(c, rotated_spd(rng, n, 0.5 * s, s))
        K = K - o
    return [("inside all of them", K, x, None),
            ("0.1 off", K, x + 0.1 * _unit(rng, n), None)]


def k11_many_far_holes(rng, n):
    """A ±50 box minus 500–2 000 small holes (balls and boxes of 0.1–0.5) scattered over it,
    and three near the point; the point in a near hole, between holes, outside the box."""
    K = pr.Box(-50 * np.ones(n), 50 * np.ones(n))
    x = rng.uniform(-40, 40, n)
    m = int(rng.integers(500, 2001))
    hs = []
    for j in range(m):
        c = rng.uniform(-49, 49, n)
        if np.linalg.norm(c - x) < 3.0:
            continue
        s = rng.uniform(0.1, 0.5)
        hs.append(pr.Ball(c, s) if j % 2 else pr.Box(c - s, c + s))
    near = []
    for _ in range(3):
        c = x + rng.uniform(0.0, 0.3) * _unit(rng, n)
        near.append(c)
        hs.append(pr.Ball(c, rng.uniform(0.2, 0.4)))
    K = pr.Intersection(K, *[pr.Complement(h) for h in hs])
    return [("in a near hole", K, x, None),
            ("between holes", K, x + 1.5 * _unit(rng, n), None),
            ("outside the box", K, np.full(n, 55.0), None)]


def k11_simplex_slice(rng, n):
    """Actions on the probability simplex (``y >= 0``, ``Σy = 1`` written as two rows: no
    interior) minus 2–4 balls centred on it (forbidden mixtures), and the budget set
    ``y >= 0, Σy <= 1`` minus the same balls; logits-like points off the plane, in a hole."""
    one = np.ones(n)
    S = pr.Polytope(np.vstack([-np.eye(n), one, -one]), np.r_[np.zeros(n), 1.0, -1.0])
    Bud = pr.Polytope(np.vstack([-np.eye(n), one]), np.r_[np.zeros(n), 1.0])
    cs = []
    for _ in range(int(rng.integers(2, 5))):
        w = rng.dirichlet(np.ones(n))
        cs.append(w)
    rs = rng.uniform(0.05, 0.15, len(cs))
    holes = [pr.Ball(c, r) for c, r in zip(cs, rs, strict=True)]
    K, Kb = S, Bud
    for h in holes:
        K, Kb = K - h, Kb - h
    z = rng.normal(size=n)
    return [("logits off the simplex", K, z, None),
            ("in a forbidden mixture", K, cs[0] + 0.01 * _perp(rng, one / math.sqrt(n)), None),
            ("budget set, in a forbidden mixture", Kb, cs[0] + 0.005 * _unit(rng, n), None),
            ("budget set, logits", Kb, z, None)]


def _gaussian_policy_fisher(rng, ds, da, N=500):
    """The Fisher information of a linear Gaussian policy ``a ~ N(Wᵀs, diag σ²)`` in the
    parameters ``θ = (vec W, log σ)``: block diagonal, ``E[ssᵀ]/σ_j²`` per action and 2 per
    log standard deviation (states drawn from a correlated Gaussian)."""
    L = rng.normal(size=(ds, ds)) * 0.5 + np.eye(ds)
    S = rng.normal(size=(N, ds)) @ L
    C = S.T @ S / N
    sig = np.exp(rng.uniform(-1.0, 0.5, da))
    blocks = [C / s**2 for s in sig] + [2.0 * np.eye(da)]
    n = ds * da + da
    F = np.zeros((n, n))
    i = 0
    for Bk in blocks:
        k = Bk.shape[0]
        F[i:i + k, i:i + k] = Bk
        i += k
    return 0.5 * (F + F.T), np.r_[rng.normal(size=ds * da) * 0.3, np.log(sig)]


_GAUSS_DIMS = {6: (2, 2), 12: (3, 3), 30: (4, 6)}


def k11_gaussian_fisher(rng, n):
    """A natural-gradient step of a linear Gaussian policy, projected in its Fisher metric onto
    parameter limits (a box) ∩ a trust region (a ball), minus unsafe parameter regions (balls
    and a box); the step ``θ + η F⁻¹g`` far out, a short step into an unsafe region."""
    ds, da = _GAUSS_DIMS[n]
    F, th = _gaussian_policy_fisher(rng, ds, da)
    lim = pr.Box(np.r_[-2 * np.ones(ds * da), -3 * np.ones(da)],
                 np.r_[2 * np.ones(ds * da), 1 * np.ones(da)])
    K = lim & pr.Ball(th, 1.0)
    bad = []
    for j in range(int(rng.integers(2, 5))):
        c = th + _unit(rng, n) * rng.uniform(0.2, 0.6)
        bad.append(c)
        if j == 1:
            K = K - pr.Box(c - 0.15, c + 0.15)
        else:
            K = K - pr.Ball(c, rng.uniform(0.1, 0.3))
    g = rng.normal(size=n)
    step = np.linalg.solve(F, g)
    return [("natural-gradient step", K, th + 2.0 * step / math.sqrt(step @ F @ step), None, F),
            ("a short step into an unsafe region", K, bad[0] + 0.01 * _unit(rng, n), None, F),
            ("at θ", K, th.copy(), None, F)]


def k11_lidar_fan(rng, n):
    """Free space seen by a lidar: the union of 36–180 triangles fanning out from the robot
    (ray ranges 0.5–3, smoothed); the goal beyond a wall, far away, at the robot, at a ray's
    tip exactly."""
    m = int(rng.integers(36, 181))
    p = rng.uniform(-1, 1, 2)
    ang = np.linspace(0, 2 * np.pi, m, endpoint=False)
    rr = 0.5 + 2.5 * rng.random(m)
    rr = np.convolve(np.r_[rr[-2:], rr, rr[:2]], np.ones(5) / 5, mode="valid")
    tips = p + rr[:, None] * np.c_[np.cos(ang), np.sin(ang)]
    K = pr.Union(*[_triangle(p, tips[i], tips[(i + 1) % m]) for i in range(m)])
    k = int(rng.integers(m))
    u = np.r_[np.cos(ang[k] + np.pi / m), np.sin(ang[k] + np.pi / m)]
    return [("beyond a wall", K, p + (rr[k] + 0.5) * u, None),
            ("far", K, p + 10 * _unit(rng, 2), None),
            ("at the robot", K, p.copy(), None),
            ("at a ray's tip", K, tips[k].copy(), None)]


def k11_budget_highdim(rng, n):
    """50–200-D allocations: ``[0, 1]^n`` ∩ a budget ``Σy <= B`` ∩ 1–3 sector caps (rows),
    minus 2–3 holes (a ball, a rotated ellipsoid, a box) near the point; the point over budget,
    in a hole."""
    Bgt = n / 4
    A = [np.ones(n)]
    b = [Bgt]
    for _ in range(int(rng.integers(1, 4))):
        msk = (rng.random(n) < 0.3).astype(float)
        A.append(msk)
        b.append(0.6 * Bgt * msk.sum() / n + 1.0)
    K = pr.Box(np.zeros(n), np.ones(n)) & pr.Polytope(np.array(A), np.array(b))
    p = _member_near(K, np.full(n, 0.2), rng, 0.02)
    holes = [pr.Ball(p, 0.3), pr.Ellipsoid(p + 0.05 * _unit(rng, n), rotated_spd(rng, n, 0.1, 0.3))]
    if rng.random() < 0.5:
        holes.append(pr.Box(p - 0.1, p + 0.1))
    for h in holes:
        K = K - h
    return [("over budget", K, np.full(n, 0.6), None),
            ("in the holes", K, p + 0.01 * _unit(rng, n), None)]


def agents_apart(N, d):
    """``[-3, 3]^(2N)`` minus, for every pair of ``N`` agents in the plane, the cylinder
    ``‖p_i − p_j‖ < d`` (an ``Ellipsoid`` whose shape is singular along the pair's common
    motion)."""
    n = 2 * N
    K = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    for i in range(N):
        for j in range(i + 1, N):
            D = np.zeros((N, N))
            D[i, i] = D[j, j] = 1.0
            D[i, j] = D[j, i] = -1.0
            K = K - pr.Ellipsoid(np.zeros(n), np.kron(D, np.eye(2)) / d**2)
    return K


def k11_multi_agent(rng, n):
    """A multi-agent safety filter: ``N = n/2`` discs in a 2-D room, the joint positions ``y`` in
    ``R^n``; each pair kept ``d`` apart (``‖p_i − p_j‖ >= d``: the outside of an elliptic cylinder,
    a singular ``Ellipsoid`` free along the pair's common motion), each agent outside two static
    discs (cylinders in the other agents' coordinates); the agents' desired positions bunched at
    one goal, two agents swapping places through the centre, all at one point."""
    N = n // 2
    d = rng.uniform(0.3, 0.6)
    K = agents_apart(N, d)
    obs = [rng.uniform(-2, 2, 2) for _ in range(2)]
    for i in range(N):
        for o in obs:
            S = np.zeros((n, n))
            S[2 * i:2 * i + 2, 2 * i:2 * i + 2] = np.eye(2) / 0.4**2
            c = np.zeros(n)
            c[2 * i:2 * i + 2] = o
            K = K - pr.Ellipsoid(c, S)
    goal = rng.uniform(-1.5, 1.5, 2)
    bunched = np.tile(goal, N) + rng.normal(size=n) * 0.05
    swap = np.zeros(n)
    swap[:4] = np.r_[0.05, 0.0, -0.05, 0.01]
    return [("bunched at one goal", K, bunched, None),
            ("two swapping through the centre", K, swap, None),
            ("all at one point", K, np.tile(goal, N), None)]


_NEW11 = {
    "polygon room − rotated rectangles": (k11_polygon_room, (2, 3), (2, 3, 4)),
    "maze (union of corridor boxes)": (k11_maze, (2, 3), (2, 2, 3)),
    "C-space: joint limits − self-collision": (k11_cspace, (3, 6), (3, 4, 6, 7)),
    "field-of-view cone (CvxpySet) − occluders": (k11_view_cone, (3,), (2, 3, 4)),
    "union of convex hulls": (k11_hull_union, (2, 3), (2, 3, 5)),
    "off-centre annulus (exact)": (k11_offcentre_annulus, (2, 3), (2, 3, 5, 10)),
    "trust region ∩ rows − obstacles": (k11_trust_polytope, (3, 8), (3, 5, 8, 20)),
    "tiny and huge features": (k11_tiny_huge, (2, 3), (2, 3, 5)),
    "boundary/corner/tangency points (exact)": (k11_exact_points, (2, 3), (2, 3, 5, 10)),
    "inside 10–30 overlapping mixed holes": (k11_overlapping_holes, (2, 3), (2, 3, 4)),
    "500–2 000 holes, mostly far": (k11_many_far_holes, (2, 3), (2, 3, 10)),
    "probability simplex − forbidden mixtures": (k11_simplex_slice, (3, 6), (3, 6, 10)),
    "Gaussian-policy Fisher step": (k11_gaussian_fisher, (6, 12), (6, 12, 30)),
    "lidar fan (union of triangles)": (k11_lidar_fan, (2,), (2, 2)),
    "50–200-D budget − holes": (k11_budget_highdim, (50,), (50, 100, 200)),
    "multi-agent separation (pairwise cylinders)": (k11_multi_agent, (4, 6), (4, 6, 8)),
}
_VARIANT11_QUICK = set(_NEW11) - {"50–200-D budget − holes", "500–2 000 holes, mostly far",
                                  "field-of-view cone (CvxpySet) − occluders"}


KINDS = {
    "shell": (k_shell, (2, 3, 10, 50), (2, 3, 5, 10, 20, 50)),
    "shell tie": (k_shell_tie, (2, 5), (2, 3, 5, 10)),
    "box minus ellipsoids": (k_box_minus_ellipsoids, (2, 3, 5), (2, 3, 4, 5, 8)),
    "outside ellipsoid": (k_outside_ellipsoid, (2, 5, 20), (2, 3, 5, 10, 20)),
    "outside ellipsoid ∩ half-space": (k_outside_ellipsoid_halfspace, (2, 5), (2, 3, 5, 10)),
    "ball minus boxes": (k_ball_minus_boxes, (2, 4, 8), (2, 3, 4, 6, 8)),
    "polytope minus balls": (k_polytope_minus_balls, (2, 4, 8), (2, 3, 4, 6, 8)),
    "boxes with a gap": (k_box_gap, (2, 10), (2, 5, 10, 20)),
    "union of polytopes": (k_union_polytopes, (2, 5, 10), (2, 3, 5, 10, 20)),
    "union of (box − ball)": (k_union_box_minus_ball, (2, 3, 6), (2, 3, 4, 6, 10)),
    "polytope obstacles": (k_polytope_obstacles, (2, 3, 6), (2, 3, 4, 6, 8)),
    "corridors": (k_corridors, (2, 3, 8), (2, 3, 5, 8, 12)),
    "cylinder minus balls": (k_cylinder_minus_balls, (3, 5), (3, 4, 5, 8, 10)),
    "paraboloid": (k_paraboloid, (2, 4), (2, 3, 4, 6)),
    "half-space unions": (k_halfspace_unions, (2, 4, 10), (2, 3, 4, 6, 10, 20)),
    "nested complements": (k_nested_complement, (2, 4), (2, 3, 4, 6)),
    "1-norm ball minus ball": (k_l1_minus_ball, (2, 4), (2, 3, 4, 6)),
    "cone minus ball": (k_cone_minus_ball, (3, 4), (3, 4, 6)),
    "metric: box minus balls": (k_metric_box_minus_balls, (2, 4, 10), (2, 3, 4, 6, 10, 20)),
    "metric: shell": (k_metric_shell, (2, 4), (2, 3, 5, 10)),
    "metric: obstacle boxes": (k_metric_obstacles, (2, 4), (2, 3, 4, 6)),
    "metric: union of balls": (k_metric_union_balls, (2, 5), (2, 3, 5, 10)),
    "ties of new kinds": (k_ties, (2, 3), (2, 3, 4, 6)),
    "big holes, many dims": (k_big_holes_highdim, (10, 30), (10, 20, 30, 50)),
    "ball minus polytope": (k_ball_minus_polytope, (2, 5, 10), (2, 3, 5, 10, 20)),
    "outside of (ball ∩ box)": (k_complement_intersection, (2, 5), (2, 3, 5, 10)),
    "enclosed by balls and boxes": (k_mixed_holes, (3, 5), (2, 3, 4, 5, 8)),
    "ball minus balls, enclosed": (k_ball_minus_balls, (3, 5, 8), (3, 4, 5, 8, 12)),
    "polytope minus balls, enclosed": (k_polytope_enclosed, (3, 5), (3, 4, 5, 8, 12)),
    "union of ellipsoids": (k_union_ellipsoids, (2, 3, 6), (2, 3, 4, 6, 10)),
    "outside polytopes": (k_outside_polytopes, (2, 4, 6), (2, 3, 4, 6, 8)),
    "shell minus boxes": (k_shell_minus_boxes, (2, 3, 5), (2, 3, 4, 5, 8)),
    "union ∩ union": (k_union_cap_union, (2, 4, 8), (2, 3, 4, 6, 8)),
    "union of (polytope − ellipsoid)": (k_union_polytope_minus_ellipsoid, (2, 4), (2, 3, 4, 6)),
    "walls with doors": (k_walls_with_doors, (2, 3, 5), (2, 3, 4, 5, 8)),
    "pillars (capped cylinders)": (k_pillars, (3, 4), (3, 4, 5, 6)),
    "dense Swiss cheese": (k_dense_cheese, (2,), (2, 2, 3)),
    "holes in 30–100-D": (k_holes_highdim, (30, 100), (30, 50, 100)),
    "boundary/corner/far points; 3-way tie": (k_boundary_points, (2, 4), (2, 3, 4, 6, 10)),
    "seed set in other dims": (k_seed_other, (3, 25), (3, 6, 25, 40)),
    "touching and nested holes": (k_touching_holes, (2, 4), (2, 3, 4, 6)),
    "JSON room": (k_json_room, (2, 3), (2, 3, 5, 8)),
}
_NEW_KINDS = tuple(list(KINDS)[-13:])
KINDS.update(_NEW5)
_NEW5_KINDS = tuple(_NEW5)
KINDS.update(_NEW6)
_NEW6_KINDS = tuple(_NEW6)
KINDS.update(_NEW7)
_NEW7_KINDS = tuple(_NEW7)
KINDS.update(_NEW8)
_NEW8_KINDS = tuple(_NEW8)
KINDS.update(_NEW9)
_NEW9_KINDS = tuple(_NEW9)
KINDS.update(_NEW10)
_NEW10_KINDS = tuple(_NEW10)
KINDS.update(_NEW11)
_NEW11_KINDS = tuple(_NEW11)

# the kinds scaled by 1e3 and shifted by 1e3 in --quick (all of them in a full run)
_VARIANT_KINDS_QUICK = {"shell", "box minus ellipsoids", "polytope obstacles", "corridors",
                        "cylinder minus balls", "half-space unions", "metric: obstacle boxes",
                        "union of (box − ball)", "ties of new kinds", "outside ellipsoid",
                        "outside polytopes", "walls with doors", "pillars (capped cylinders)",
                        "boundary/corner/far points; 3-way tie", "touching and nested holes",
                        "union ∩ union"}


# the third sweep's kinds get tiny and huge copies (×1e-6, ×1e6) in --quick; --extreme adds
# ×1e-6, ×1e6 and +1e6 to every kind
_VARIANT5_QUICK = {"enclosed by rotated boxes", "union of cylinders", "box minus tunnels",
                   "outside many ellipsoids", "nested differences", "thin holes",
                   "point at a hole's centre", "metric κ=1e3: box − rotated ellipsoids"}
_MOVES = (("×1e3", 1e3, 0.0), ("+1e3", 1.0, 1e3))
# the fourth sweep's kinds with moved copies in --quick (×1e-3, ×1e3, +1e3)
_VARIANT6_QUICK = {"annulus with holes", "star of thin boxes", "rotated-box corridor",
                   "ball minus half-spaces", "exact ties", "double complements",
                   "from_dict warehouse", "intersection of non-convex sets", "star of cones"}
_SMALL = (("×1e-3", 1e-3, 0.0),)
_EXTREME = (("×1e-6", 1e-6, 0.0), ("×1e6", 1e6, 0.0), ("+1e6", 1.0, 1e6))


def make_cases(seed: int, quick: bool, only=None, extreme=False, metric_cond=None):
    """The cases of the kinds in ``only`` (all by default), drawn from ``seed``.

    ``extreme``: also every case ×1e-6, ×1e6 and +1e6. ``metric_cond``: also every case without
    a metric in a random metric of that condition number (``families.fisher``).
    """
    cases = []
    for kind, (gen, qdims, fdims) in KINDS.items():
        if only and kind not in only:
            continue
        # a stream per kind: a kind's instances do not depend on which other kinds run
        rng = np.random.default_rng([seed, zlib.crc32(kind.encode())])
        for n in (qdims if quick else fdims):
            for item in gen(rng, n):
                place, K, x, twin = item[:4]
                W = item[4] if len(item) > 4 else None
                exact = item[5] if len(item) > 5 else None
                base = len(cases)
                cases.append(dict(kind=kind, place=place, K=K, x=np.asarray(x, float),
                                  twin=twin, W=W, scale=1.0, exact=exact))
                if metric_cond is not None and W is None:
                    Wc = fisher(np.random.default_rng([seed, n, len(cases)]), n, metric_cond)
                    cases.append(dict(kind=f"{kind} metric κ={metric_cond:g}", place=place, K=K,
                                      x=np.asarray(x, float), twin=twin, W=Wc, scale=1.0))
                moves = ()
                if kind in _VARIANT_KINDS_QUICK or not quick:
                    moves += _MOVES
                if kind in _VARIANT5_QUICK and quick:
                    moves += _EXTREME[:2]
                if kind in _NEW6:
                    moves = (_MOVES + _SMALL) if (kind in _VARIANT6_QUICK or not quick) else ()
                if kind in _NEW7:
                    moves = (_MOVES + _SMALL) if (kind in _VARIANT7_QUICK or not quick) else ()
                if kind in _NEW8:
                    moves = (_MOVES + _SMALL) if (kind in _VARIANT8_QUICK or not quick) else ()
                if kind in _NEW9:
                    moves = (_MOVES + _SMALL) if (kind in _VARIANT9_QUICK or not quick) else ()
                if kind in _NEW10:
                    moves = (_MOVES + _SMALL) if (kind in _VARIANT10_QUICK or not quick) else ()
                if kind in _NEW11:
                    moves = (_MOVES + _SMALL) if (kind in _VARIANT11_QUICK or not quick) else ()
                if extreme:
                    moves = tuple(dict.fromkeys(moves + _EXTREME))
                if moves:
                    if twin is not None and not isinstance(twin, pr.Set):
                        continue
                    for tag, s, t in moves:
                        try:
                            Kt = transform(K, s, t)
                            tw = None if twin is None else transform(twin, s, t)
                        except TypeError:  # a CvxpySet: no transform
                            continue
                        if W is not None and t == 0.0 and (tag, s, t) in _MOVES:
                            continue  # a metric is scale-free: the shift is the variant
                        cases.append(dict(kind=f"{kind} {tag}", place=place, K=Kt,
                                          x=np.asarray(x, float) * s + t, twin=tw, W=W,
                                          scale=s, shift=t, base=base,
                                          exact=None if exact is None else exact * s))
    return cases


def variants_only(cases):
    """The metric cases (``metric κ=``) and the ×1e-6 / ×1e6 / +1e6 copies of ``cases``, with the
    originals those copies are judged against (``base`` indices renumbered)."""
    ext = tuple(tag for tag, _, _ in _EXTREME)
    keep = [i for i, c in enumerate(cases)
            if " metric κ=" in c["kind"] or c["kind"].endswith(ext)]
    need = sorted(set(keep) | {cases[i]["base"] for i in keep if "base" in cases[i]})
    new = {old: j for j, old in enumerate(need)}
    out = []
    for old in need:
        c = dict(cases[old])
        if "base" in c:
            c["base"] = new[c["base"]]
        out.append(c)
    return out


# -- running ---------------------------------------------------------------------------------------
def _oracle_set(case):
    tw = case["twin"]
    if tw is None:
        return case["K"]
    iq = getattr(tw, "_iq", None)
    if iq is None:
        return tw
    node = object.__new__(pr.Intersection)  # for the oracle only: it reads .sets and .dim
    node.__dict__.update(sets=(*tw.sets, iq), dim=tw.dim)
    return node


def run_case(case, scip_time, use_gurobi, repeats, time_limit, base=None):
    K, x, W = case["K"], case["x"], case["W"]
    kw = {} if W is None else {"metric": W}
    if time_limit is not None:
        kw["time_limit"] = time_limit
    row = {"kind": case["kind"], "place": case["place"], "dim": K.dim, "scale": case["scale"]}
    try:
        t0 = time.perf_counter()
        r = pr.project(K, x, **kw)
        row["first_s"] = time.perf_counter() - t0
        ts = []
        for _ in range(repeats if row["first_s"] < 0.3 else 0):
            t0 = time.perf_counter()
            r = pr.project(K, x, **kw)
            ts.append(time.perf_counter() - t0)
        row["proxreg_s"] = statistics.median(ts) if ts else row["first_s"]
        row.update(status=r.status.value, dist=r.distance, lb=r.lower_bound, nodes=r.nodes,
                   engine=(r.stats or {}).get("engine", r.backend), refused="",
                   feas_tol=float(r.feas_tol), size=float(pr.scale_of(K)))
        y = r.x
    except Exception as exc:  # noqa: BLE001 - a refusal is a finding, counted
        row.update(first_s=math.nan, proxreg_s=math.nan, status="raised", dist=math.nan,
                   lb=math.nan, nodes=0, engine="", refused=f"{type(exc).__name__}: {exc}"[:120],
                   feas_tol=math.nan, size=math.nan)
        y = None
    Ko = _oracle_set(case)
    # SCIP's search box: through a sampled member (as benchmarks/projection.py), else through
    # proxreg's answer when the independent membership test accepts it
    ub, _ = oracle.brute_force_point(Ko, x, np.random.default_rng(0), 1000, W)
    if ub is None and y is not None and np.all(np.isfinite(y)) and oracle.is_member(
            Ko, y[None], 1e-9 * case["scale"])[0]:
        ub = y
    # a sampled member's distance bounds the optimum from above (brute force, no solver)
    row["brute_dist"] = math.nan
    ok_ub = ub is not None and oracle.is_member(Ko, np.asarray(ub, float)[None], 0.0)[0]
    if ok_ub and base is not None:  # (a moved quadratic twin cancels: the original decides)
        ok_ub = oracle.is_member(_oracle_set(base), ((np.asarray(ub, float) - case["shift"])
                                                    / case["scale"])[None], 1e-12)[0]
    if ok_ub:
        e = np.asarray(ub, float) - x
        row["brute_dist"] = float(math.sqrt(e @ (e if W is None else W @ e)))
    t0 = time.perf_counter()
    row["ref_viol"] = math.nan  # how far the reference solver's point lies outside K
    try:
        if scip_time <= 0:
            raise RuntimeError("skipped")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ys, ds, sst = oracle.scip_project(Ko, x, metric=W, time_limit=scip_time, gap=1e-7,
                                              ub_point=ub)
        if sst in ("optimal", "gaplimit") and not oracle.is_member(
                Ko, np.asarray(ys, float)[None], 1e-8 * case["scale"])[0]:
            sst = "bad point"  # SCIP's answer misses the set (its tolerance on squares)
        if sst in ("optimal", "gaplimit"):
            row["ref_viol"] = float(oracle.member_violation(Ko, np.asarray(ys, float))[0])
    except Exception as exc:  # noqa: BLE001 - SCIP failures are counted, not fatal
        ds, sst = math.nan, f"error: {exc}"[:50]
    row.update(scip_s=time.perf_counter() - t0, scip_status=sst, scip_dist=ds)
    row.update(gurobi_s=math.nan, gurobi_status="skipped", gurobi_dist=math.nan)
    if use_gurobi:
        t0 = time.perf_counter()
        try:
            yg, dg, sg = oracle.gurobi_project(Ko, x, metric=W, time_limit=scip_time, gap=1e-7,
                                               ub_point=ub)
            if sg == "optimal" and not oracle.is_member(
                    Ko, np.asarray(yg, float)[None], 1e-8 * case["scale"])[0]:
                sg = "bad point"  # as SCIP's: Gurobi's answer misses the set (its tolerances)
            if sg == "optimal" and sst not in ("optimal", "gaplimit"):
                row["ref_viol"] = float(oracle.member_violation(Ko, np.asarray(yg, float))[0])
        except Exception as exc:  # noqa: BLE001
            dg, sg = math.nan, "n/a" if "size" in str(exc).lower() else f"error: {exc}"[:40]
        row.update(gurobi_s=time.perf_counter() - t0, gurobi_status=sg, gurobi_dist=dg)
    # verdicts
    scip_ok = sst in ("optimal", "gaplimit")
    gur_ok = row["gurobi_status"] == "optimal"
    ref = ds if scip_ok else (row["gurobi_dist"] if gur_ok else math.nan)
    ref = ref if math.isfinite(ref) else math.nan
    ex = case.get("exact")
    row["exact"] = math.nan if ex is None else float(ex)
    if math.isfinite(row["exact"]):
        ref = row["exact"]  # a closed form beats a solver's tolerance
        row["ref_viol"] = math.nan
    row["ref"] = ref
    tol = REL * (ref if math.isfinite(ref) else 0.0) + ABS * case["scale"]
    cert = row["status"] == "optimal"
    empty_ok = row["status"] == "empty" and sst == "infeasible"  # both prove K empty
    flags = []
    if row["refused"]:
        flags.append("REFUSED")
    elif not cert and not empty_ok:
        flags.append("UNCERT")
    if cert:
        # (proxreg reports the tolerance it certified with: a point within twice that passes,
        # and LOOSE says when that tolerance is over 1e-6 of the set's size)
        ptol = max(1e-6 * case["scale"], 2 * row["feas_tol"])
        if row["feas_tol"] > 1e-6 * row["size"]:
            flags.append("LOOSE")
        member = y is not None and bool(oracle.is_member(Ko, y[None], ptol)[0])
        if not member and y is not None and base is not None:
            # a moved copy's quadratic twin cancels (a ×1 +1e6 Quadratic's value is ~1e12):
            # judge the point moved back, in the original's set
            s, t = case["scale"], case["shift"]
            member = bool(oracle.is_member(_oracle_set(base), ((y - t) / s)[None],
                                           ptol / s)[0])
        if not member:
            flags.append("WRONG(point)")
        far = math.isfinite(ref) and (row["dist"] > ref + tol or row["lb"] > ref + tol)
        if far and row["ref_viol"] > 2 * row["feas_tol"]:
            # the solver's point is outside K by more than proxreg's tolerance (in a cusp that
            # buys distance): no evidence against the certificate, but shown
            flags.append("REFTOL")
        elif far:
            if row["dist"] > ref + tol:
                flags.append("WRONG(dist)")
            if row["lb"] > ref + tol:
                flags.append("WRONG(bound)")
        bd = row["brute_dist"]
        if math.isfinite(bd) and row["dist"] > bd + REL * bd + ABS * case["scale"]:
            flags.append("WRONG(brute)")
    if row["status"] == "empty" and math.isfinite(ref):
        flags.append("WRONG(empty)")
    # against a closed form, tighter than the match: 1e-8 of the distance (or of the set's
    # size) plus twice the tolerance proxreg certified with
    if cert and math.isfinite(row["exact"]) and "WRONG(dist)" not in flags and abs(
            row["dist"] - row["exact"]) > 1e-8 * max(row["exact"], row["size"]) + 2 * row[
            "feas_tol"]:
        flags.append("INEXACT")
    row["match"] = bool((cert and math.isfinite(ref) and abs(row["dist"] - ref) <= tol)
                        or empty_ok)
    row["certified"] = bool(cert or empty_ok)
    row["ref_beaten"] = bool(cert and math.isfinite(ref) and row["dist"] < ref - tol
                             and "WRONG(point)" not in flags)
    # SCIP answers a member of K without a solve (tests/oracle.py): no ratio for those
    row["solved"] = bool(scip_ok and ds > 0)
    # (a race only when SCIP's answer is the right one: at ×1e-6 it often is not)
    if (row["solved"] and row["match"] and math.isfinite(row["proxreg_s"])
            and row["scip_s"] < 10 * row["proxreg_s"]):
        flags.append("SLOW")
    row["flags"] = flags
    return row


def scale_flags(row, r0, s):
    """A moved copy's answer against its original's: the same status, ``s`` times the distance."""
    if (r0["status"] == "optimal") != (row["status"] == "optimal"):
        return ["SCALE(status)"]
    if row["status"] == "optimal" and abs(row["dist"] - s * r0["dist"]) > (
            1e-6 * s * (r0["dist"] + 1e-3) + 2 * row.get("feas_tol", 0.0)):
        return ["SCALE(dist)"]
    return []


def _med(v):
    v = [t for t in v if isinstance(t, float | int) and math.isfinite(t)]
    return statistics.median(v) if v else math.nan


def table(rows):
    kinds = list(dict.fromkeys(r["kind"] for r in rows))
    out = ["| kind | cases | dims | engine | proxreg median | proxreg worst | first call worst "
           "| SCIP median | SCIP worst | SCIP/proxreg | certified | matching | flags |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def line(name, R):
        tp = [r["proxreg_s"] for r in R]
        tf = [r["first_s"] for r in R]
        ts = [r["scip_s"] for r in R]
        dims = sorted({r["dim"] for r in R})
        eng = ",".join(sorted({r["engine"] for r in R if r["engine"]})) or "-"
        mp, ms = _med(tp), _med(ts)
        fl: dict[str, int] = {}
        for r in R:
            for f in r["flags"]:
                fl[f] = fl.get(f, 0) + 1
        flags = " ".join(f"{k}×{v}" for k, v in sorted(fl.items())) or "-"
        wp = max((t for t in tp if math.isfinite(t)), default=math.nan)
        wf = max((t for t in tf if math.isfinite(t)), default=math.nan)
        ratio = f"{ms / mp:.0f}×" if math.isfinite(mp) and mp > 0 else "n/a"
        return (f"| {name} | {len(R)} | {dims[0]}–{dims[-1]} | {eng} | {fmt(mp)} | {fmt(wp)} | "
                f"{fmt(wf)} | {fmt(ms)} | {fmt(max(ts))} | {ratio} | "
                f"{sum(r['certified'] for r in R)}/{len(R)} | "
                f"{sum(r['match'] for r in R)}/"
                f"{sum(math.isfinite(r['ref']) or r['scip_status'] == 'infeasible' for r in R)} | "
                f"{flags} |")

    for k in kinds:
        out.append(line(k, [r for r in rows if r["kind"] == k]))
    out.append(line("**all**", rows))
    tp, ts = [r["proxreg_s"] for r in rows], [r["scip_s"] for r in rows]
    if all(str(r["scip_status"]).startswith("error: skipped") for r in rows):
        out += ["", f"Overall {len(rows)} cases: proxreg median {fmt(_med(tp))}, worst "
                f"{fmt(max((t for t in tp if math.isfinite(t)), default=math.nan))}; SCIP not run "
                "(--scip-time 0): no ratios."]
        return "\n".join(out)
    pairs = [(a, b) for a, b in zip(tp, ts, strict=True) if math.isfinite(a)]
    out += ["", f"Overall {len(rows)} cases: proxreg median {fmt(_med(tp))}, SCIP median "
            f"{fmt(_med(ts))} (ratio of medians {_med(ts) / _med(tp):.0f}×, median per-case "
            f"ratio {_med([b / a for a, b in pairs]):.0f}×); kinds with a median ratio below 10×: "
            + (", ".join(k for k in kinds if _kind_ratio(rows, k) < 10) or "none") + "."]
    return "\n".join(out)


def _kind_ratio(rows, k):
    R = [r for r in rows if r["kind"] == k]
    return _med([r["scip_s"] for r in R]) / _med([r["proxreg_s"] for r in R])


# -- project_batch and the CLI against project, on the third sweep's sets ------------------------
def _points_around(rng, K, x, m):
    """``m`` points: around the case's point, around the set's bounding box, far away."""
    n = K.dim
    try:
        lo, hi = oracle.tree_bounding_box(K)
    except TypeError:  # a CvxpySet piece: around the point
        lo, hi = x - 3.0, x + 3.0
    lo = np.where(np.isfinite(lo), lo, x - 3.0)
    hi = np.where(np.isfinite(hi), hi, x + 3.0)
    w = np.maximum(hi - lo, 1e-9)
    k = m // 3
    near = x + rng.normal(size=(k, n)) * 0.05 * w
    box = lo - 0.2 * w + rng.uniform(size=(k, n)) * 1.4 * w
    far = 0.5 * (lo + hi) + rng.standard_normal((m - 2 * k, n)) * 10 * w
    return np.vstack([near, box, far])


def batch_check(seed, m, only=None, out=print):
    """``project_batch`` on ``m`` points per set against ``project`` point by point.

    Flags a row whose status differs, or whose certified distance differs by more than 1e-9 of
    the set's size plus 1e-7 relative. Returns the rows of the table (one per set).
    """
    rng = np.random.default_rng([seed, 5])
    rows = []
    seen = set()
    for c in make_cases(seed, True, only or set(_NEW5_KINDS)):
        key = (c["kind"], id(c["K"]))
        if key in seen or " ×" in c["kind"] or " +" in c["kind"]:
            continue
        seen.add(key)
        K, W = c["K"], c["W"]
        kw = {} if W is None else {"metric": W}
        X = _points_around(rng, K, c["x"], m)
        t0 = time.perf_counter()
        try:
            B = pr.project_batch(K, X, **kw)
        except Exception as exc:  # noqa: BLE001 - a refusal is a finding
            out(f"BATCH RAISED {c['kind']} / {c['place']} n={K.dim}: {type(exc).__name__}: {exc}")
            rows.append(dict(kind=c["kind"], place=c["place"], dim=K.dim, m=m, batch_s=math.nan,
                             single_s=math.nan, diff=-1, uncert=-1))
            continue
        tb = time.perf_counter() - t0
        t0 = time.perf_counter()
        R = [pr.project(K, p, **kw) for p in X]
        ts = time.perf_counter() - t0
        tol = 1e-9 * pr.scale_of(K)
        diff = 0
        for i, r in enumerate(R):
            same = r.status is B.status[i]
            if same and r.status is pr.Status.OPTIMAL:
                same = abs(r.distance - B.distance[i]) <= tol + 1e-7 * r.distance
            if not same:
                diff += 1
                if diff <= 3:
                    out(f"BATCH DIFFERS {c['kind']} / {c['place']} n={K.dim} row {i}: batch "
                        f"{B.status[i].value} {B.distance[i]!r}, project {r.status.value} "
                        f"{r.distance!r}; x={X[i].tolist()}")
        unc = sum(r.status is not pr.Status.OPTIMAL for r in R)
        rows.append(dict(kind=c["kind"], place=c["place"], dim=K.dim, m=m, batch_s=tb,
                         single_s=ts, diff=diff, uncert=unc))
        out(f"{c['kind'][:34]:34s} {c['place'][:30]:30s} n={K.dim:2d} batch {fmt(tb):>9s} "
            f"per point {fmt(ts):>9s} ({ts / tb:.1f}×) differ {diff} not optimal {unc}")
    return rows


def cli_check(seed, only=None, out=print):
    """Each base case's set through ``proxreg.io`` JSON and the command line, against project.

    Returns ``(cases, mismatches)``; a ``CvxpySet`` (no JSON form) is skipped.
    """
    import subprocess
    import tempfile

    cases = [c for c in make_cases(seed, True, only or set(_NEW5_KINDS))
             if " ×" not in c["kind"] and " +" not in c["kind"] and c["W"] is None]
    bad = done = 0
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, PYTHONPATH=os.path.join(HERE, "..") + os.pathsep
                   + os.environ.get("PYTHONPATH", ""))
        for j, c in enumerate(cases):
            try:
                doc = c["K"].to_dict()
            except Exception:  # noqa: BLE001 - a CvxpySet has no interchange form
                continue
            try:
                K2 = pr.from_json(json.dumps(doc))
            except pr.FormatError as exc:  # a set the format refuses (its depth): a finding
                bad += 1
                done += 1
                out(f"CLI REFUSED {c['kind']} / {c['place']} n={c['K'].dim}: from_json: "
                    f"{str(exc)[-120:]}")
                continue
            f, xf = os.path.join(d, f"K{j}.json"), os.path.join(d, f"X{j}.csv")
            with open(f, "w") as fh:
                if id(c["K"]) in _JSON_TEXTS:
                    fh.write(_JSON_TEXTS[id(c["K"])])
                else:
                    json.dump(doc, fh)
            np.savetxt(xf, c["x"][None], delimiter=",", fmt="%.17g")
            p = subprocess.run([sys.executable, "-m", "proxreg.cli", "project", "--set", f,
                                "--points", xf, "--format", "json"], capture_output=True,
                               text=True, env=env, timeout=120)
            r = pr.project(c["K"], c["x"])
            r2 = pr.project(K2, c["x"])
            done += 1
            try:
                got = json.loads(p.stdout.strip().splitlines()[-1])
            except (ValueError, IndexError):
                got = {"status": f"rc {p.returncode}: {p.stderr.strip()[-200:]}",
                       "distance": math.nan}
            if (r.status is pr.Status.EMPTY and p.returncode == 1 and "empty" in p.stderr
                    and r2.status is pr.Status.EMPTY):
                got = {"status": "empty", "distance": r.distance}  # the CLI's documented exit 1
            tol = 1e-9 * pr.scale_of(c["K"]) + 1e-7 * r.distance
            ok = (got["status"] == r.status.value == r2.status.value
                  and (r.status is pr.Status.EMPTY
                       or (abs(got["distance"] - r.distance) <= tol
                           and abs(r2.distance - r.distance) <= tol)))
            if not ok:
                bad += 1
                out(f"CLI DIFFERS {c['kind']} / {c['place']} n={c['K'].dim}: cli {got['status']} "
                    f"{got['distance']!r}, from_json {r2.status.value} {r2.distance!r}, project "
                    f"{r.status.value} {r.distance!r}")
    out(f"CLI: {done} sets through JSON and the command line, {bad} differ from project")
    return done, bad


# -- the fourth sweep's batch / streaming CLI and RL checks ----------------------------------------
def stream_check(seed, m, only=None, scip_points=8, scip_time=5.0, out=print):
    """One set per kind: ``m`` points through ``project_batch``, through the streaming command
    line (``proxreg project --points X.csv --format csv``) and through ``project``, row by row;
    and ``scip_points`` of them against SCIP. Returns the rows (one per set)."""
    import csv
    import io as _io
    import subprocess
    import tempfile

    rng = np.random.default_rng([seed, 6])
    rows, seen = [], set()
    env = dict(os.environ, PYTHONPATH=os.path.join(HERE, "..") + os.pathsep
               + os.environ.get("PYTHONPATH", ""))
    for c in make_cases(seed, True, only or set(_NEW6_KINDS)):
        if c["kind"] in seen or "base" in c or c["W"] is not None:
            continue
        seen.add(c["kind"])
        K = c["K"]
        X = _points_around(rng, K, c["x"], m)
        row = dict(kind=c["kind"], place=c["place"], dim=K.dim, m=m)
        pr.project(K, X[0])  # the set's first call (compilation) is timed by neither
        t0 = time.perf_counter()
        B = pr.project_batch(K, X)
        row["batch_s"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        R = [pr.project(K, p) for p in X]
        row["single_s"] = time.perf_counter() - t0
        tol = 1e-9 * pr.scale_of(K)
        diff = [i for i, r in enumerate(R) if not (
            r.status is B.status[i] and (r.status is not pr.Status.OPTIMAL
                                         or abs(r.distance - B.distance[i])
                                         <= tol + 1e-7 * r.distance))]
        row["batch_diff"] = len(diff)
        row["uncert"] = int(sum(r.status is not pr.Status.OPTIMAL for r in R))
        # the streaming command line on the same points
        with tempfile.TemporaryDirectory() as d:
            f, xf = os.path.join(d, "K.json"), os.path.join(d, "X.csv")
            with open(f, "w") as fh:
                json.dump(K.to_dict(), fh)
            np.savetxt(xf, X, delimiter=",", fmt="%.17g")
            t0 = time.perf_counter()
            p = subprocess.run([sys.executable, "-m", "proxreg.cli", "project", "--set", f,
                                "--points", xf, "--format", "csv"], capture_output=True,
                               text=True, env=env, timeout=3600)
            row["cli_s"] = time.perf_counter() - t0
        try:
            recs = list(csv.DictReader(_io.StringIO(p.stdout)))
            cl = [(r["status"], float(r["distance"])) for r in recs]
        except (KeyError, ValueError):
            cl = []
        cdiff = 0 if len(cl) == m else m
        for i, (st, dd) in enumerate(cl):
            r = R[i]
            if st != r.status.value or (st == "optimal" and abs(dd - r.distance)
                                         > tol + 1e-7 * r.distance):
                cdiff += 1
        row["cli_diff"], row["cli_rc"] = cdiff, p.returncode
        if cdiff and not cl:
            out(f"CLI OUTPUT UNREADABLE rc {p.returncode}: {p.stderr[-300:]} / {p.stdout[:300]}")
        # a sample against SCIP
        wrong = solved = 0
        for i in rng.choice(m, size=min(scip_points, m), replace=False):
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    ys, ds, sst = oracle.scip_project(K, X[i], time_limit=scip_time, gap=1e-7)
            except Exception:  # noqa: BLE001 - SCIP's failures are not proxreg's
                continue
            if sst not in ("optimal", "gaplimit") or not oracle.is_member(
                    K, np.asarray(ys, float)[None], 1e-8)[0]:
                continue
            solved += 1
            r = R[i]
            if r.status is pr.Status.OPTIMAL and (r.distance > ds + REL * ds + ABS
                                                  or r.lower_bound > ds + REL * ds + ABS):
                wrong += 1
                out(f"WRONG vs SCIP {c['kind']} row {i}: proxreg {r.distance!r} (lb "
                    f"{r.lower_bound!r}) SCIP {ds!r}; x={X[i].tolist()}")
        row["scip_solved"], row["scip_wrong"] = solved, wrong
        row["worst_point_s"] = max(r.solve_time for r in R)
        rows.append(row)
        out(f"{c['kind'][:32]:32s} n={K.dim:3d} m={m}: batch {fmt(row['batch_s']):>9s} "
            f"({fmt(row['batch_s'] / m)}/pt), project loop {fmt(row['single_s']):>9s}, CLI "
            f"{fmt(row['cli_s']):>9s} (rc {p.returncode}); worst point "
            f"{fmt(row['worst_point_s'])}; not optimal {row['uncert']}; batch differs "
            f"{len(diff)}, CLI differs {cdiff}; SCIP {solved} solved, {wrong} wrong")
    return rows


def rl_check(seed, out=print, scip_time=5.0):
    """proxreg_rl's projectors on policy parameter vectors, against SCIP and the closed forms.

    ``PaperConstraint.project`` (exact and the seed's decomposition) on 200 parameter vectors
    of linear policies (n = 4 … 50), ``project_convex`` in a Fisher-like metric, and
    ``project_params`` / ``ProjectedOptimizer`` keeping a torch policy's weights in a box
    minus balls. Prints one line per check and returns a list of (check, ok, text)."""
    from proxreg_rl.constraints import PaperConstraint

    rng = np.random.default_rng([seed, 7])
    res = []

    def note(name, ok, text):
        res.append((name, ok, text))
        out(f"{'ok  ' if ok else 'BAD '} {name}: {text}")

    for n in (4, 8, 30, 50):
        k = float(rng.uniform(0.5, 3.0))
        pc = PaperConstraint(n, k)
        th = rng.normal(size=(200, n)) * math.sqrt(k) * rng.uniform(0.2, 1.5, (200, 1))
        t0 = time.perf_counter()
        ex = pc.project(th, "exact")
        te = time.perf_counter() - t0
        dc = pc.project(th, "decomposition")
        inside = bool(pc.contains(ex.x).all())
        worse = int(np.sum(ex.distance > dc.distance + 1e-9 * (1 + dc.distance)))
        mv = int(ex.moved.sum())
        cert = int(ex.certified.sum())
        # a few rows against SCIP
        wrong = solved = 0
        for i in np.flatnonzero(ex.moved)[:4]:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                _, ds, sst = oracle.scip_project(pc.set, th[i], time_limit=scip_time, gap=1e-7)
            if sst in ("optimal", "gaplimit"):
                solved += 1
                wrong += ex.distance[i] > ds + REL * ds + ABS
        note(f"PaperConstraint({n}, {k:.2f}).project exact", inside and cert == 200
             and worse == 0 and wrong == 0,
             f"200 rows, {mv} moved, {cert} certified, all in K: {inside}, {worse} farther than "
             f"the decomposition, {fmt(te)} ({fmt(te / max(mv, 1))}/moved row), max "
             f"{fmt(float(ex.time.max()))}; SCIP {solved} solved, {wrong} below proxreg")
        G = np.stack([fisher(rng, n, 1e3) for _ in range(20)])
        t0 = time.perf_counter()
        cv = pc.project_convex(th[:20], G)
        tc = time.perf_counter() - t0
        ok = bool(cv.certified.all()) and bool(pc.in_convex_part(cv.x).all())
        note(f"PaperConstraint({n}).project_convex κ=1e3", ok,
             f"20 rows, {int(cv.moved.sum())} moved, {fmt(tc)}")
    try:
        import torch

        from proxreg_rl.optim import ProjectedOptimizer
        from proxreg_rl.wrappers import project_params
    except ImportError as exc:
        note("torch", False, f"not importable: {exc}")
        return res
    for n_in, n_out in ((4, 2), (10, 3), (25, 4)):
        torch.manual_seed(seed)
        pol = torch.nn.Linear(n_in, n_out, bias=False).double()
        d = n_in * n_out
        theta = pol.weight.detach().numpy().copy()
        K = pr.Box(-np.ones(d), np.ones(d))
        for _ in range(4):  # holes around the initial weights: the first projection moves them
            K = K - pr.Ball(theta.ravel() + rng.normal(size=d) * 0.05, rng.uniform(0.2, 0.5))
        t0 = time.perf_counter()
        y, r = project_params(theta, K)
        tp = time.perf_counter() - t0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _, ds, sst = oracle.scip_project(K, theta.ravel(), time_limit=scip_time, gap=1e-7)
        ok = r.status is pr.Status.OPTIMAL and bool(K.contains(y.ravel())) and (
            sst not in ("optimal", "gaplimit") or r.distance <= ds + REL * ds + ABS)
        note(f"project_params Linear({n_in},{n_out}) (d={d}) box − 4 balls", ok,
             f"{r.status.value} {r.distance:.9g} ({r.nodes} nodes, {fmt(tp)}); SCIP {sst} "
             f"{ds:.9g}")
        opt = ProjectedOptimizer(torch.optim.SGD(pol.parameters(), lr=0.5), [pol.weight], K)
        worst, bad = 0.0, 0
        for _ in range(20):
            opt.zero_grad()
            loss = (pol(torch.randn(16, n_in, dtype=torch.float64)) ** 2).sum()
            loss.backward()
            t0 = time.perf_counter()
            opt.step()
            worst = max(worst, time.perf_counter() - t0)
            w = pol.weight.detach().numpy().ravel()
            bad += not K.contains(w) or opt.last_result.status is not pr.Status.OPTIMAL
        note(f"ProjectedOptimizer Linear({n_in},{n_out}) 20 SGD steps", bad == 0,
             f"{bad} steps left K or uncertified; worst step {fmt(worst)}")
    return res


# -- the fifth sweep's RL, torch and conic checks ------------------------------------------------
def _action_sets(rng):
    """Safe-action sets of the 2-D Bicycle action box ``[-10, 10]²`` the earlier sweeps did not
    use: a box minus a rotated ellipse and two boxes; a (box − ball) ∩ (box − rotated box); a
    union of two rings with a dead zone."""
    B = pr.Box([-10.0, -10.0], [10.0, 10.0])
    K1 = B - pr.Ellipsoid(rng.uniform(-2, 2, 2), rotated_spd(rng, 2, 1.0, 3.0))
    for _ in range(2):
        c = rng.uniform(-7, 7, 2)
        K1 = K1 - pr.Box(c - 1.0, c + 1.0)
    K2 = (B - pr.Ball(rng.uniform(-2, 2, 2), 3.0)) & (B - rotated_box(rng, rng.uniform(-3, 3, 2),
                                                                      np.array([2.0, 1.0])))
    c = rng.uniform(-3, 3, 2)
    K3 = ((pr.Ball(c, 6.0) - pr.Ball(c, 2.0)) | (pr.Ball(-c, 5.0) - pr.Ball(-c, 1.5))) & B
    return [("box − ellipse − 2 boxes", K1), ("(box − ball) ∩ (box − rotated box)", K2),
            ("two rings ∩ box", K3)]


class _Seen:
    """A Gymnasium action wrapper (made on first use) recording the action the environment
    executes (under the projection)."""

    def __new__(cls, env):
        import gymnasium

        class Seen(gymnasium.ActionWrapper):
            def __init__(self, env):
                super().__init__(env)
                self.seen = []

            def action(self, a):
                self.seen.append(np.array(a, dtype=np.float64))
                return a

        return Seen(env)


def _wrapper_checks(seed, rng, name, K, note, scip_time, steps):
    """``ProjectAction`` on float32 Bicycle actions (the executed action in K, info equal to
    ``project``'s answer, a few against SCIP) and ``VectorProjectAction`` on ``make_vec(8)``."""
    import gymnasium

    from proxreg_rl.wrappers import ProjectAction, VectorProjectAction

    inner = _Seen(gymnasium.make("proxreg_rl/Bicycle-v0"))
    env = ProjectAction(inner, K, penalty=0.1)
    env.reset(seed=seed)
    A = np.vstack([rng.uniform(-12, 12, (steps // 2, 2)),
                   rng.normal(size=(steps - steps // 2, 2)) * 2]).astype(np.float32)
    bad_in = bad_d = bad_st = rounded_out = 0
    worst = 0.0
    for a in A:
        t0 = time.perf_counter()
        _, _, term, trunc, info = env.step(a)
        worst = max(worst, time.perf_counter() - t0)
        r = pr.project(K, np.asarray(a, np.float64))
        ya = inner.seen[-1]
        # outside K at all (the docstring promises none), and beyond float32 rounding
        rounded_out += not bool(K.contains(ya, tol=0.0))
        bad_in += not bool(K.contains(ya, tol=2.0**-22 * (1.0 + np.abs(ya).max())))
        bad_st += info["projection_status"] != "optimal"
        bad_d += abs(info["projection_distance"] - r.distance) > 1e-9 * (1 + r.distance)
        if term or trunc:
            env.reset()
    wrong = solved = 0
    for a in A[:4]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _, ds, sst = oracle.scip_project(K, np.asarray(a, np.float64),
                                             time_limit=scip_time, gap=1e-7)
        if sst in ("optimal", "gaplimit"):
            solved += 1
            wrong += pr.project(K, np.asarray(a, np.float64)).distance > ds + REL * ds + ABS
    note(f"ProjectAction Bicycle, {name}", bad_in == bad_d == bad_st == wrong == 0,
         f"{steps} float32 steps: {rounded_out} executed outside K ({bad_in} beyond float32 "
         f"rounding), {bad_st} uncertified, "
         f"{bad_d} distances differ from project; worst step {fmt(worst)}; SCIP {solved} "
         f"solved, {wrong} below proxreg")
    venv = VectorProjectAction(gymnasium.make_vec("proxreg_rl/Bicycle-v0", num_envs=8), K)
    venv.reset(seed=seed)
    bad = 0
    for _ in range(10):
        Av = rng.uniform(-12, 12, (8, 2)).astype(np.float32)
        _, _, _, _, info = venv.step(Av)
        Y = np.array([pr.project(K, a.astype(np.float64)).distance for a in Av])
        bad += int(np.sum(np.abs(np.asarray(info["projection_distance"]) - Y)
                          > 1e-9 * (1 + Y)))
    note(f"VectorProjectAction make_vec(8), {name}", bad == 0,
         f"80 actions, {bad} distances differ from project")
    venv.close()


def _ppo_check(seed, name, K, note):
    """Stable-Baselines3 PPO, 256 steps on a wrapped Bicycle: every executed action in K."""
    import gymnasium

    from proxreg_rl.wrappers import ProjectAction

    try:
        from stable_baselines3 import PPO
    except ImportError as exc:
        note("stable-baselines3", False, f"not importable: {exc}")
        return
    inner = _Seen(gymnasium.make("proxreg_rl/Bicycle-v0"))
    env = ProjectAction(inner, K, penalty=0.1)
    t0 = time.perf_counter()
    PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=seed,
        device="cpu").learn(256)
    tt = time.perf_counter() - t0
    out_k = sum(not bool(K.contains(a)) for a in inner.seen)
    note(f"SB3 PPO 256 steps, {name}", out_k == 0 and len(inner.seen) >= 256,
         f"{len(inner.seen)} executed actions, {out_k} outside K; {fmt(tt)}")


def _torch_checks(seed, rng, kinds, note):
    """``proxreg.torch.project`` on cases of ``kinds`` (kind, dim): certified rows, vᵀJ against
    central differences of the certified projection."""
    import torch

    import proxreg.torch as prt

    for kind, n in kinds:
        c = next(c for c in make_cases(seed, True, {kind}) if c["kind"] == kind
                 and c["K"].dim == n)
        K, W = c["K"], c["W"]
        kw = {} if W is None else {"metric": W}
        X = c["x"] + rng.normal(size=(16, n)) * 0.3
        xt = torch.tensor(X, dtype=torch.float64, requires_grad=True)
        try:
            Y = prt.project(K, xt, **kw)
        except Exception as exc:  # noqa: BLE001 - a refusal is a finding
            note(f"proxreg.torch.project {kind} n={n}", False, f"{type(exc).__name__}: {exc}")
            continue
        v = rng.normal(size=n)
        (Y @ torch.tensor(v)).sum().backward()
        G = xt.grad.numpy()
        worst = 0.0
        used = 0
        for i in range(X.shape[0]):
            # central differences of the certified projection (skipped near a tie: the two
            # sides land on different pieces)
            h = 1e-6
            J = np.zeros(n)
            ok = True
            for j in range(n):
                e = np.zeros(n)
                e[j] = h
                rp, rm = pr.project(K, X[i] + e, **kw), pr.project(K, X[i] - e, **kw)
                if rp.piece != rm.piece:
                    ok = False
                    break
                J[j] = v @ (rp.x - rm.x) / (2 * h)
            if ok:
                used += 1
                worst = max(worst, float(np.abs(J - G[i]).max() / (1 + np.abs(J).max())))
        note(f"proxreg.torch.project {kind} n={n}", worst < 1e-4 and used >= 8,
             f"16 rows certified; vᵀJ against central differences on {used} rows: worst "
             f"relative error {worst:.1e}")


def _noter(res, out):
    def note(name, ok, text):
        res.append((name, ok, text))
        out(f"{'ok  ' if ok else 'BAD '} {name}: {text}")
    return note


def rl7_check(seed, out=print, scip_time=5.0, steps=200):
    """proxreg_rl's Gymnasium wrappers, Stable-Baselines3 and ``proxreg.torch`` on sets of
    kinds the earlier RL checks did not use. Prints one line per check; returns the list of
    ``(check, ok, text)``."""
    import proxreg_rl.envs  # noqa: F401 - registers the ids
    from proxreg_rl.wrappers import project_params

    rng = np.random.default_rng([seed, 71])
    res = []
    note = _noter(res, out)
    for name, K in _action_sets(rng):
        _wrapper_checks(seed, rng, name, K, note, scip_time, steps)
    _ppo_check(seed, *_action_sets(np.random.default_rng([seed, 72]))[1], note)
    _torch_checks(seed, rng, (("(A − B) ∩ (C − D)", 3), ("quadratic leaves", 2),
                              ("weighted: diagonal and dense W", 3), ("crossing cylinders", 3)),
                  note)
    # project_params on the seed's cylinder ∩ trust region − unsafe ellipsoids, Fisher metric
    c = next(c for c in make_cases(seed, True, {"safe-RL cylinder ∩ trust region − unsafe"})
             if c["W"] is not None and "base" not in c)
    K, W = c["K"], c["W"]
    theta = c["x"].reshape(2, -1)
    y, r = project_params(theta, K, metric=W)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, ds, sst = oracle.scip_project(_oracle_set(c), c["x"], metric=W,
                                         time_limit=scip_time, gap=1e-7)
    ok = r.status is pr.Status.OPTIMAL and bool(K.contains(y.ravel())) and y.shape == (2, K.dim
                                                                                      // 2)
    ok = ok and (sst not in ("optimal", "gaplimit") or r.distance <= ds + REL * ds + ABS)
    note(f"project_params (2, {K.dim // 2}) weights, seed cylinder ∩ trust region, Fisher", ok,
         f"{r.status.value} {r.distance:.9g} ({r.nodes} nodes); SCIP {sst} {ds:.9g}")
    return res


def _action_sets8(rng):
    """Safe-action sets of the Bicycle action box ``[-10, 10]²`` of the sixth sweep's kinds: a
    lens of four balls ∩ the box, the box minus three balls meeting in a cusp, an ellipsoidal
    shell ∩ the box, a union of two ellipses minus a ball across both."""
    B = pr.Box([-10.0, -10.0], [10.0, 10.0])
    L = B
    c0 = rng.uniform(-2, 2, 2)
    for _ in range(4):
        d = rng.uniform(2.0, 5.0)
        L = L & pr.Ball(c0 + d * _unit(rng, 2), d + rng.uniform(3.0, 6.0))
    p = rng.uniform(-3, 3, 2)
    Kc = B
    for ang in (0.3, 2.4):
        u = np.array([math.cos(ang), math.sin(ang)])
        r = rng.uniform(2.0, 4.0)
        Kc = Kc - pr.Ball(p + r * u, r)
    Kc = Kc - pr.Ball(p + 3.0 * np.array([0.0, -1.0]) + 0.5, 2.0)
    S = rotated_spd(rng, 2, 5.0, 9.0)
    Ks = B & (pr.Ellipsoid(np.zeros(2), S) - pr.Ellipsoid(rng.uniform(-1, 1, 2), 4.0 * S))
    E1 = pr.Ellipsoid(rng.uniform(-4, 0, 2), rotated_spd(rng, 2, 2.0, 5.0))
    E2 = pr.Ellipsoid(rng.uniform(0, 4, 2), rotated_spd(rng, 2, 2.0, 5.0))
    Ku = (E1 | E2) - pr.Ball(0.5 * (E1.center + E2.center), 1.5)
    return [("lens of 4 balls ∩ box", L), ("box − balls meeting in a cusp", Kc),
            ("ellipsoidal shell ∩ box", Ks), ("two ellipses − a ball across both", Ku)]


def rl8_check(seed, out=print, scip_time=5.0, steps=200):
    """proxreg_rl on the sixth sweep's sets: Gymnasium's environment checker on a wrapped
    env, ``ProjectAction`` / ``VectorProjectAction`` on float32 actions, SB3 PPO, a
    ``ProjectedOptimizer`` under a learning-rate scheduler with a checkpoint round trip, and
    ``proxreg.torch`` derivatives. Returns ``[(check, ok, text)]``."""
    import gymnasium
    import torch
    from gymnasium.utils.env_checker import check_env

    import proxreg_rl.envs  # noqa: F401 - registers the ids
    from proxreg_rl.optim import ProjectedOptimizer
    from proxreg_rl.wrappers import ProjectAction

    rng = np.random.default_rng([seed, 82])
    res = []
    note = _noter(res, out)
    sets = _action_sets8(rng)
    for name, K in sets:
        env = ProjectAction(gymnasium.make("proxreg_rl/Bicycle-v0"), K, penalty=0.1)
        try:
            with warnings.catch_warnings(record=True) as w:
                warnings.simplefilter("always")
                check_env(env, skip_render_check=True)
            msgs = sorted({str(m.message)[:80] for m in w})
            note(f"gymnasium check_env, {name}", True, f"passed; warnings: {msgs or 'none'}")
        except Exception as exc:  # noqa: BLE001 - a failure of the checker is a finding
            note(f"gymnasium check_env, {name}", False, f"{type(exc).__name__}: {exc}"[:200])
        _wrapper_checks(seed, rng, name, K, note, scip_time, steps)
    _ppo_check(seed, *sets[0], note)
    # ProjectedOptimizer: a linear model's weights kept in a 6-D lens minus a ball, Adam under
    # StepLR, a checkpoint (state_dict) loaded into a fresh wrapper mid-run
    n = 6
    c0 = rng.uniform(-0.5, 0.5, n)
    K = _ball_lens(rng, n, 5, c0) - pr.Ball(c0, 0.2)
    torch.manual_seed(seed)
    model = torch.nn.Linear(n, 1, bias=False).double()
    opt = ProjectedOptimizer(torch.optim.Adam(model.parameters(), lr=0.3), [model.weight], K)
    sched = torch.optim.lr_scheduler.StepLR(opt, step_size=5, gamma=0.5)
    Xd = torch.tensor(rng.normal(size=(64, n)))
    yd = Xd @ torch.tensor(c0 + 3.0 * _unit(rng, n)) + 0.01 * torch.tensor(rng.normal(size=64))
    outside = uncert = 0
    lrs = []
    for it in range(20):
        opt.zero_grad()
        loss = ((model(Xd).squeeze(-1) - yd) ** 2).mean()
        loss.backward()
        opt.step()
        sched.step()
        lrs.append(opt.param_groups[0]["lr"])
        w = model.weight.detach().numpy().ravel()
        outside += not bool(K.contains(w, tol=1e-9))
        uncert += opt.last_result.status is not pr.Status.OPTIMAL
        if it == 9:
            sd = opt.state_dict()
            opt2 = ProjectedOptimizer(torch.optim.Adam(model.parameters(), lr=0.3),
                                      [model.weight], K)
            opt2.load_state_dict(sd)
            same = opt2.param_groups[0]["lr"] == opt.param_groups[0]["lr"]
    note("ProjectedOptimizer Adam + StepLR, 6-D lens − ball", outside == uncert == 0 and same
         and lrs[4] == 0.15 and lrs[-1] < lrs[0],
         f"20 steps: {outside} weights outside K, {uncert} uncertified; lr {lrs[0]:g} → "
         f"{lrs[-1]:g}; checkpoint reloaded with its lr: {same}")
    _torch_checks(seed, rng, (("lenses (intersections of balls)", 3),
                              ("ellipsoidal shells", 3), ("rank-deficient ellipsoids", 3),
                              ("union of curved pieces − holes", 2)), note)
    return res


def _cone_pieces(rng, n):
    """``CvxpySet`` pieces of cone types the earlier sweeps did not use, each with its cvxpy
    variable and constraints (for the reference solves): a 3-norm ball (power cone), a
    log-sum-exp sublevel set (exponential cone), a geometric-mean hypograph cut by a box, a
    rotated second-order cone (``quad_over_lin``) cut by a box, and in 3-D a 2×2 PSD cone cut by
    a trace bound."""
    import cvxpy as cp

    out = []
    y = cp.Variable(n)
    c = rng.uniform(-1, 1, n)
    r = rng.uniform(0.6, 1.0)
    out.append(("3-norm ball", y, [cp.pnorm(y - c, 3) <= r], dict(c=c, r=r)))
    y = cp.Variable(n)
    s = rng.uniform(-1, 1, n)
    t = rng.uniform(0.5, 1.5)
    out.append(("log-sum-exp ≤ t", y, [cp.log_sum_exp(y - s) <= t], dict(s=s, t=t)))
    y = cp.Variable(n)
    lo = rng.uniform(-1.5, -0.5, n)
    out.append(("geometric mean ≥ 1 ∩ box", y, [cp.geo_mean(y - lo) >= 1.0, y <= lo + 3.0],
                dict(lo=lo)))
    y = cp.Variable(n)
    a = rng.uniform(-0.5, 0.5, n)
    out.append(("rotated SOC ∩ box", y, [cp.quad_over_lin(y[:-1] - a[:-1], y[-1] - a[-1]) <= 1.0,
                                          y[-1] - a[-1] <= 2.0, cp.abs(y - a) <= 2.5],
                dict(a=a)))
    if n == 3:
        y = cp.Variable(3)
        M = cp.bmat([[y[0], y[1]], [y[1], y[2]]])
        out.append(("2×2 PSD cone, trace ≤ 2", y, [M >> 0, y[0] + y[2] <= 2.0], {}))
    return out


def _cvx_project(y, cons, x):
    """Independent reference: ``min ‖z − x‖ s.t. cons`` by one cvxpy solve (Clarabel)."""
    import cvxpy as cp

    # (the norm, not its square: a squared objective solved to 1e-8 gives distances to 1e-4)
    p = cp.Problem(cp.Minimize(cp.norm(y - x, 2)), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        p.solve(solver="CLARABEL")
    return (None, math.inf) if y.value is None else (np.array(y.value),
                                                     float(np.linalg.norm(y.value - x)))


def _cvx_member(y, cons, z, tol):
    y.value = np.asarray(z, float)
    return all(float(np.max(np.atleast_1d(c.violation()))) <= tol for c in cons)


def cones_check(seed, out=print):
    """``CvxpySet`` pieces of other cone types (power, exponential, geometric mean, rotated
    second-order, PSD) projected one by one, in unions, and with a ball hole, against one
    cvxpy solve per convex piece (a union's projection is its nearest piece's) and, for a hole,
    against the nearest sampled member on the hole's sphere. Returns the rows."""
    rng = np.random.default_rng([seed, 73])
    rows = []
    for n in (2, 3, 5):
        pieces = _cone_pieces(rng, n)
        sets = [(name, pr.CvxpySet(y, cons), y, cons) for name, y, cons, _ in pieces]
        par = {name: {k: np.asarray(v).tolist() for k, v in p.items()}
               for name, _, _, p in pieces}
        # each piece alone and a union of all, at points inside, near and far
        for tag, K, parts in [*((nm, S, [(y, cs)]) for nm, S, y, cs in sets),
                              ("union of all", pr.Union(*[S for _, S, _, _ in sets]),
                               [(y, cs) for _, _, y, cs in sets])]:
            for place, x in (("near", rng.normal(size=n) * 0.8), ("far", 6 * _unit(rng, n)),
                             ("inside a piece", None)):
                if x is None:
                    x = _cvx_project(*parts[0], rng.normal(size=n))[0]
                t0 = time.perf_counter()
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        r = pr.project(K, x)
                    st, d, yx = r.status.value, r.distance, r.x
                except Exception as exc:  # noqa: BLE001 - a refusal is a finding
                    st, d, yx = f"raised {type(exc).__name__}: {exc}"[:80], math.nan, None
                tp = time.perf_counter() - t0
                t0 = time.perf_counter()
                ref = min(_cvx_project(yv, cs, x)[1] for yv, cs in parts)
                tr = time.perf_counter() - t0
                mem = yx is not None and any(_cvx_member(yv, cs, yx, 1e-6) for yv, cs in parts)
                flag = "" if (st == "optimal" and mem and abs(d - ref) <= 1e-5 * (1 + ref)) \
                    else ("WRONG" if st == "optimal" else "UNCERT")
                rows.append(dict(set=tag, n=n, place=place, status=st, dist=d, ref=ref,
                                 proxreg_s=tp, ref_s=tr, member=mem, flag=flag, x=x.tolist(),
                                 params=par.get(tag)))
                out(f"{tag[:28]:28s} n={n} {place:15s} {st[:40]:9s} d={d:.9g} cvxpy {ref:.9g} "
                    f"proxreg {fmt(tp):>9s} cvxpy {fmt(tr):>9s} {flag}")
        # a piece minus a ball hole around a point inside it
        for nm, S, yv, cs in sets[:3]:
            z, _ = _cvx_project(yv, cs, rng.normal(size=n) * 0.3)
            hole = pr.Ball(z, 0.3)
            K = S - hole
            x = z + rng.normal(size=n) * 0.05
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                r = pr.project(K, x)
            tp = time.perf_counter() - t0
            U = rng.standard_normal((4000, n))
            U = z + 0.3 * U / np.linalg.norm(U, axis=1, keepdims=True)
            ok = [u for u in U if _cvx_member(yv, cs, u, 0.0)]
            ub = min((float(np.linalg.norm(u - x)) for u in ok), default=math.inf)
            mem = r.x is not None and _cvx_member(yv, cs, r.x, 1e-6) and float(
                np.linalg.norm(r.x - z)) >= 0.3 - 1e-6
            good = r.status is pr.Status.OPTIMAL and mem and r.distance <= ub + 1e-6 and \
                r.distance >= 0.3 - float(np.linalg.norm(x - z)) - 1e-9
            flag = "" if good else ("WRONG" if r.status is pr.Status.OPTIMAL else "UNCERT")
            rows.append(dict(set=f"{nm} − ball", n=n, place="in the hole", status=r.status.value,
                             dist=r.distance, ref=ub, proxreg_s=tp, ref_s=math.nan, member=mem,
                             flag=flag, x=x.tolist(), params=dict(par[nm], hole=z.tolist()),
                             nodes=r.nodes))
            out(f"{(nm + ' − ball')[:28]:28s} n={n} in the hole     {r.status.value:9s} "
                f"d={r.distance:.9g} sampled {ub:.9g} proxreg {fmt(tp):>9s} nodes {r.nodes} {flag}")
    bad = [r for r in rows if r["flag"]]
    for r in bad:
        out(f"{r['flag']} {r['set']} n={r['n']} {r['place']}: {r['status']} {r['dist']!r}, cvxpy "
            f"{r['ref']!r}; x={r['x']} params={r['params']}")
    out(f"cones: {len(rows)} projections, {len(bad)} flagged; proxreg median "
        f"{fmt(_med([r['proxreg_s'] for r in rows]))}, one cvxpy solve per piece median "
        f"{fmt(_med([r['ref_s'] for r in rows]))}")
    return rows



# -- the sixth sweep's call patterns (--calls8) ---------------------------------------------------
def _same(r, s, size):
    """Two results of one projection agree: status, and distance to 1e-9 of the set's size."""
    if r.status is not s.status:
        return False
    return r.status is not pr.Status.OPTIMAL or abs(r.distance - s.distance) <= (
        1e-9 * size + 1e-7 * s.distance)


def calls8_check(seed, out=print, m=10_000, scip_points=8, scip_time=5.0):
    """Call patterns of a user rather than sets: a metric that differs per call on one set
    object (and one metric buffer overwritten in place between calls), arrays a set was built
    from and a point's buffer mutated after the call, results that must not alias the input,
    and ``project_batch`` on ``m`` points (a sample of them against ``project`` and SCIP).
    Returns ``[(check, ok, text)]``."""
    rng = np.random.default_rng([seed, 81])
    res = []

    def note(name, ok, text):
        res.append((name, ok, text))
        out(f"{'ok  ' if ok else 'BAD '} {name}: {text}")

    bases = [c for c in make_cases(seed, True, set(_NEW8_KINDS)) if "base" not in c
             and c["W"] is None and c["K"].dim <= 5]
    picked = {}
    for c in bases:
        picked.setdefault(c["kind"], c)
    # 1. a metric per call: the same set object, metrics interleaved, against a fresh copy of
    # the set per (point, metric); and a buffer overwritten in place
    for kind, c in picked.items():
        K, n = c["K"], c["K"].dim
        Ws = [fisher(np.random.default_rng([seed, j, n]), n, cond) for j, cond in
              enumerate((1.0, 1e2, 1e4, 10.0))]
        X = [c["x"]] + [c["x"] + rng.normal(size=n) * 0.2 for _ in range(2)]
        size = float(pr.scale_of(K))
        bad = unc = 0
        buf = np.empty((n, n))
        for x in X:
            for j in (0, 1, 2, 3, 1, 0, 3, 2):
                r = pr.project(K, x, metric=Ws[j])
                fresh = pr.project(pr.from_dict(K.to_dict()) if kind != "JSON with every leaf "
                                   "type" else pr.from_json(_JSON_TEXTS[id(K)]), x, metric=Ws[j])
                buf[...] = Ws[j]  # one buffer, rewritten in place before each call
                rb = pr.project(K, x, metric=buf)
                bad += (not _same(r, fresh, size)) + (not _same(rb, fresh, size))
                unc += fresh.status is not pr.Status.OPTIMAL
        note(f"metric per call, {kind} n={n}", bad == 0,
             f"{len(X)} points × 8 calls (4 metrics κ 1–1e4, interleaved, and one buffer "
             f"rewritten in place): {bad} differ from a fresh set, {unc} not optimal")
    # 2. arrays mutated after construction / after the call; results must not alias inputs
    n = 3
    c, lo, hi = rng.uniform(-0.3, 0.3, n), -np.ones(n), np.ones(n)
    S = rotated_spd(rng, n, 1.0, 3.0)
    A = np.vstack([np.eye(n), -np.eye(n)])
    b = np.r_[np.full(n, 3.0), np.full(n, -2.0)]  # the box [2, 3]^n as rows
    K = (pr.Box(lo, hi) - pr.Ball(c, 0.4) - pr.Ellipsoid(c + 0.5, S)) | pr.Polytope(A, b)
    x = c + 0.05
    r0 = pr.project(K, x)
    d0 = K.to_dict()
    for arr in (c, lo, hi, S, A, b):
        arr += 0.37
    r1 = pr.project(K, x)
    note("set arrays mutated after construction", _same(r0, r1, 2.0) and K.to_dict() == d0,
         f"before {r0.status.value} {r0.distance:.12g}, after {r1.status.value} "
         f"{r1.distance:.12g}; the set's JSON form unchanged: {K.to_dict() == d0}")
    xin = np.array([0.9, 0.9, 0.9])  # a member: the answer is the point itself
    r = pr.project(K, xin)
    keep = r.x.copy()
    xin[:] = 5.0
    note("a member's answer does not alias the point", np.array_equal(r.x, keep),
         f"r.x after the caller rewrote x: {r.x.tolist()}")
    X = rng.uniform(-1.2, 1.2, (50, n))
    X[0] = [0.9, 0.9, 0.9]
    B = pr.project_batch(K, X)
    keep = np.array(B.x, copy=True)
    X[:] = 7.0
    note("a batch's answers do not alias the points", np.array_equal(B.x, keep), "")
    # 3. project_batch on m points: a sample against project, a few against SCIP
    for kind in ("isolated corner of n+1 holes", "lenses (intersections of balls)",
                 "union of curved pieces − holes", "JSON with every leaf type"):
        c = picked[kind]
        K, n = c["K"], c["K"].dim
        X = _points_around(rng, K, c["x"], m)
        t0 = time.perf_counter()
        Bt = pr.project_batch(K, X)
        tb = time.perf_counter() - t0
        idx = rng.choice(m, 300, replace=False)
        t0 = time.perf_counter()
        R = [pr.project(K, X[i]) for i in idx]
        ts = (time.perf_counter() - t0) / len(idx) * m
        size = float(pr.scale_of(K))
        diff = sum(not (R[k].status is Bt.status[i] and (
            R[k].status is not pr.Status.OPTIMAL or abs(R[k].distance - Bt.distance[i])
            <= 1e-9 * size + 1e-7 * R[k].distance)) for k, i in enumerate(idx))
        unc = int(sum(s is not pr.Status.OPTIMAL for s in Bt.status))
        outside = int(sum(not oracle.is_member(_oracle_set(c), Bt.x[i][None], 1e-7 * size)[0]
                          for i in range(m) if Bt.status[i] is pr.Status.OPTIMAL))
        wrong = solved = 0
        for i in idx[:scip_points]:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                _, ds, sst = oracle.scip_project(_oracle_set(c), X[i], time_limit=scip_time,
                                                 gap=1e-7)
            if sst in ("optimal", "gaplimit"):
                solved += 1
                wrong += Bt.distance[i] > ds + REL * ds + ABS
        note(f"project_batch {m} points, {kind} n={n}",
             diff == unc == outside == wrong == 0,
             f"{fmt(tb)} ({fmt(tb / m)} per point; project ≈ {fmt(ts)} for all); {unc} not "
             f"optimal, {outside} answers outside K, 300 sampled: {diff} differ from project; "
             f"SCIP {solved} solved, {wrong} below proxreg")
    return res


# -- the seventh sweep's solver sequences (--nvi9) ----------------------------------------------
def _skew_operator(rng, n, t, skew=0.5):
    """``T(u) = M (u − t)`` with ``M = I + skew·S`` (``S`` skew-symmetric, unit spectral norm):
    strongly monotone, not a gradient, so the projected steps walk along the set's boundary."""
    S = rng.standard_normal((n, n))
    S = S - S.T
    S /= max(np.linalg.norm(S, 2), 1e-12)
    M = np.eye(n) + skew * S
    return lambda u: M @ (np.asarray(u, float) - t)


def nvi9_check(seed, only=None, out=print, scip_time=3.0, iters=40, scip_points=4):
    """``proxreg.nvi.Mann`` and ``TwoStep`` (the seed's ρ = 0.9, α = β = 0.8) on one set per
    kind of the seventh sweep (``only``: other kinds), ``T(u) = (I + ½S)(u − t)``; every
    projection along the way recorded. Checks: the iterates with the set as projector equal
    those with a recording projector (``proxreg.project`` per call); none uncertified; every
    projected point a member of the set by ``tests/oracle.py``; ``scip_points`` projections
    per run against SCIP (distance and lower bound). Returns the rows (one per set and method).
    """
    from proxreg import nvi

    rng = np.random.default_rng([seed, 9])
    rows, seen = [], set()
    for c in make_cases(seed, True, only or set(_NEW9_KINDS)):
        key = c["kind"]
        if key in seen or "base" in c or c["W"] is not None or not isinstance(
                c["twin"] if c["twin"] is not None else c["K"], pr.Set):
            continue
        K, x = c["K"], c["x"]
        Ko = _oracle_set(c)  # (a singular ellipsoid's quadratic twin for the oracle)
        r0 = pr.project(K, x)
        if r0.status is not pr.Status.OPTIMAL:  # an empty set: no iteration to run
            continue
        seen.add(key)
        n = K.dim
        size = float(pr.scale_of(K))
        t = x + 0.5 * size * _unit(rng, n)
        T = _skew_operator(rng, n, t)
        for name, cls, kw in (("Mann", nvi.Mann, {}), ("TwoStep", nvi.TwoStep, {"beta": 0.8})):
            log = []

            def proj(v, log=log, K=K):
                r = pr.project(K, v)
                log.append((np.array(v, float), r))
                return np.asarray(r.x, float)

            t0 = time.perf_counter()
            sA = cls(T, K, rho=0.9, alpha=0.8, **kw)
            uA, hA = sA.run(x, max_iter=iters, tol=0.0)
            ts = time.perf_counter() - t0
            sB = cls(T, proj, rho=0.9, alpha=0.8, **kw)
            uB, hB = sB.run(x, max_iter=iters, tol=0.0)
            same = bool(np.array_equal(uA, uB) and np.array_equal(hA, hB))
            unc = sum(r.status is not pr.Status.OPTIMAL for _, r in log)
            P = np.array([np.asarray(r.x, float) for _, r in log])
            tol = np.array([max(2 * float(r.feas_tol), 1e-9 * size) for _, r in log])
            mem = np.array([bool(oracle.is_member(Ko, P[i:i + 1], tol[i])[0])
                            for i in range(len(P))])
            wrong = solved = 0
            for i in rng.choice(len(log), size=min(scip_points, len(log)), replace=False):
                v, r = log[i]
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        ys, ds, sst = oracle.scip_project(Ko, v, time_limit=scip_time,
                                                          gap=1e-7, ub_point=np.asarray(r.x))
                except Exception:  # noqa: BLE001 - SCIP's failures are not proxreg's
                    continue
                if sst not in ("optimal", "gaplimit") or not oracle.is_member(
                        Ko, np.asarray(ys, float)[None], 1e-8 * size)[0]:
                    continue
                solved += 1
                if r.distance > ds + REL * ds + ABS * size or r.lower_bound > ds + REL * ds + \
                        ABS * size:
                    wrong += 1
                    out(f"WRONG vs SCIP {key} {name} projection {i}: proxreg {r.distance!r} "
                        f"(lb {r.lower_bound!r}) SCIP {ds!r}; v={v.tolist()}")
            row = dict(kind=key, method=name, dim=n, projections=len(log), same=same,
                       uncert=int(unc), outside=int((~mem).sum()),
                       res0=float(hA[0]), res=float(hA[-1]), scip_solved=solved,
                       scip_wrong=wrong, seconds=ts)
            rows.append(row)
            ok = same and not unc and not row["outside"] and not wrong
            out(f"{'ok  ' if ok else 'BAD '} {key[:40]:40s} n={n} {name:7s}: {len(log)} "
                f"projections in {fmt(ts)}, residual {hA[0]:.3g} -> {hA[-1]:.3g}, same iterates "
                f"{same}, uncertified {unc}, outside K {row['outside']}, SCIP {solved} solved, "
                f"{wrong} wrong")
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer dimensions and variants")
    ap.add_argument("--seed", type=int, default=20261216, help="instance seed (fresh sets)")
    ap.add_argument("--kinds", default="", help="comma-separated kinds (default: all)")
    ap.add_argument("--new", action="store_true", help="only the kinds added in the second sweep")
    ap.add_argument("--new5", action="store_true", help="only the kinds added in the third sweep")
    ap.add_argument("--new6", action="store_true", help="only the kinds added in the fourth sweep")
    ap.add_argument("--new7", action="store_true", help="only the kinds added in the fifth sweep")
    ap.add_argument("--new8", action="store_true", help="only the kinds added in the sixth sweep")
    ap.add_argument("--new9", action="store_true",
                    help="only the kinds added in the seventh sweep")
    ap.add_argument("--new10", action="store_true",
                    help="only the kinds added in the eighth sweep")
    ap.add_argument("--new11", action="store_true",
                    help="only the kinds added in the ninth sweep")
    ap.add_argument("--variants-only", action="store_true",
                    help="with --metric-cond or --extreme: run only the metric cases and the "
                    "×1e-6 / ×1e6 / +1e6 copies (and the originals those copies are judged "
                    "against), not the other moved copies")
    ap.add_argument("--extreme", action="store_true",
                    help="also every case ×1e-6, ×1e6 and +1e6")
    ap.add_argument("--metric-cond", type=float, default=None, metavar="C",
                    help="also every case in a random metric of condition number C")
    ap.add_argument("--scip-time", type=float, default=5.0,
                    help="SCIP/Gurobi limit per case (s); 0: no SCIP (brute force and the "
                    "moved copies' SCALE check only)")
    ap.add_argument("--gurobi", action="store_true", help="also run Gurobi (size-limited licence)")
    ap.add_argument("--repeats", type=int, default=3, help="warm proxreg calls timed per case")
    ap.add_argument("--time-limit", type=float, default=None,
                    help="proxreg time limit (default: proxreg's default)")
    ap.add_argument("--json", metavar="FILE", help="write the raw rows as JSON")
    ap.add_argument("--list", action="store_true", help="list the kinds and exit")
    ap.add_argument("--batch", type=int, default=0, metavar="M",
                    help="instead: project_batch on M points per set against project, and exit")
    ap.add_argument("--cli", action="store_true",
                    help="instead: every set through JSON and the command line, and exit")
    ap.add_argument("--stream", type=int, default=0, metavar="M",
                    help="instead: one set per kind, M points through project_batch, the "
                    "streaming command line and project, a sample against SCIP, and exit")
    ap.add_argument("--rl", action="store_true",
                    help="instead: proxreg_rl's projectors on policy parameters, and exit")
    ap.add_argument("--rl7", action="store_true",
                    help="instead: proxreg_rl's Gymnasium wrappers, Stable-Baselines3 and "
                    "proxreg.torch on the fifth sweep's sets, and exit")
    ap.add_argument("--rl8", action="store_true",
                    help="instead: proxreg_rl (Gymnasium checker, wrappers, SB3, a projected "
                    "optimizer under a scheduler, proxreg.torch) on the sixth sweep's sets")
    ap.add_argument("--calls8", action="store_true",
                    help="instead: metrics per call, mutated buffers and 10 000-point batches "
                    "on the sixth sweep's sets, and exit")
    ap.add_argument("--nvi9", action="store_true",
                    help="instead: Mann and two-step iterations (proxreg.nvi) on the seventh "
                    "sweep's sets, every projection checked, a sample against SCIP, and exit")
    ap.add_argument("--cones", action="store_true",
                    help="instead: CvxpySet pieces of other cone types against cvxpy, and exit")
    ap.add_argument("--table", metavar="FILE", help="print the table of a --json file and exit")
    a = ap.parse_args(argv)
    if a.table:
        with open(a.table) as fh:
            d = json.load(fh)
        print(f"seed {d['seed']}, quick {d['quick']}, {len(d['rows'])} cases (from {a.table})")
        print(table(d["rows"]))
        return d["rows"]
    if a.list:
        for k, (_, q, f) in KINDS.items():
            print(f"{k}: quick dims {q}, full dims {f}")
        return []
    only = {s.strip() for s in a.kinds.split(",") if s.strip()} or None
    if a.new:
        only = (only or set()) | set(_NEW_KINDS)
    if a.new5:
        only = (only or set()) | set(_NEW5_KINDS)
    if a.new6:
        only = (only or set()) | set(_NEW6_KINDS)
    if a.new7:
        only = (only or set()) | set(_NEW7_KINDS)
    if a.new8:
        only = (only or set()) | set(_NEW8_KINDS)
    if a.new9:
        only = (only or set()) | set(_NEW9_KINDS)
    if a.new10:
        only = (only or set()) | set(_NEW10_KINDS)
    if a.new11:
        only = (only or set()) | set(_NEW11_KINDS)
    if only and not only <= set(KINDS):
        ap.error(f"unknown kinds {sorted(only - set(KINDS))}; see --list")
    if a.metric_cond is not None and not a.metric_cond >= 1:
        ap.error(f"--metric-cond must be a number >= 1, got {a.metric_cond}")
    if a.batch:
        return batch_check(a.seed, a.batch, only)
    if a.cli:
        return cli_check(a.seed, only)
    if a.stream:
        return stream_check(a.seed, a.stream, only, scip_time=a.scip_time)
    if a.rl:
        return rl_check(a.seed, scip_time=a.scip_time)
    if a.rl7:
        return rl7_check(a.seed, scip_time=a.scip_time)
    if a.cones:
        return cones_check(a.seed)
    if a.rl8:
        return rl8_check(a.seed, scip_time=a.scip_time)
    if a.calls8:
        return calls8_check(a.seed, scip_time=a.scip_time)
    if a.nvi9:
        return nvi9_check(a.seed, only, scip_time=a.scip_time)
    cases = make_cases(a.seed, a.quick, only, a.extreme, a.metric_cond)
    if a.variants_only:
        cases = variants_only(cases)
    rows = []
    for i, c in enumerate(cases):
        b = c.get("base")
        row = run_case(c, a.scip_time, a.gurobi, a.repeats, a.time_limit,
                       None if b is None else cases[b])
        if b is not None and b < len(rows):
            row["flags"] += scale_flags(row, rows[b], c["scale"])
        rows.append(row)
        print(f"[{i + 1}/{len(cases)}] {row['kind']:34s} {row['place'][:28]:28s} n={row['dim']:2d} "
              f"proxreg {fmt(row['proxreg_s']):>9s} {row['status']:9s} {row['engine']:10s} "
              f"nodes {row['nodes']:5d} scip {fmt(row['scip_s']):>9s} {row['scip_status'][:10]:10s}"
              f" d={row['dist']:.9g} ref={row['ref']:.9g} {' '.join(row['flags'])}"
              f"{(' ' + row['refused']) if row['refused'] else ''}", file=sys.stderr, flush=True)
        if a.json:  # after every case: a run cut short keeps its rows (--table FILE rebuilds)
            _dump(a, rows)
    print(f"seed {a.seed}, quick {a.quick}, SCIP limit {a.scip_time} s")
    print(table(rows))
    bad = [r for r in rows if set(r["flags"]) - {"SLOW"}]
    if bad:
        print("\nFlagged cases (other than SLOW):")
        for r in bad:
            print(f"- {r['kind']} / {r['place']} n={r['dim']}: {' '.join(r['flags'])} proxreg "
                  f"{r['status']} {r['dist']:.10g} (lb {r['lb']:.10g}), SCIP {r['scip_status']} "
                  f"{r['scip_dist']:.10g} {r['refused']}")
    return rows


def _dump(a, rows):
    with open(a.json + ".tmp", "w") as fh:
        json.dump({"seed": a.seed, "quick": a.quick, "rows": rows}, fh, default=float)
    os.replace(a.json + ".tmp", a.json)


if __name__ == "__main__":
    main()
