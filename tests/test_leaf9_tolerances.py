"""Curved sets with a tiny leaf in a huge workspace: resolved to that leaf by default.

A 1e-3 ellipsoid (or cylinder, or ball) obstacle in a ±1e5 … ±1e8 workspace. The default
tolerances of such a set were ``1e-9`` of its largest leaf (a point 6e-4 deep in the obstacle
was "already in K"), and explicit fine tolerances ran the general engine below what its QPs
resolve (``MIN_BOX`` or ``UNKNOWN`` on two overlapping holes). Now the set is localised to a
ball around the point and solved there at its own size.

Oracles, independent of proxreg: the nearest boundary point of an ellipsoid from inside it by
its secular equation (``y = c + (I - μP)⁻¹(x - c)``, ``μ ∈ [0, 1/λ_max)``) in 50-digit
arithmetic (:mod:`mpmath`); SCIP on the holes alone, scaled to size 1 (the workspace's faces are
millions of sizes away); and, for the localisation itself, sampled points of the ball.
"""

from __future__ import annotations

import math
import warnings

import mpmath as mp
import numpy as np
import pytest
from oracle import scip_project

import proxreg as pr
from proxreg._frame import ALL, FINE, NONE, _classify, localise, scale_of


def _rotation(rng, n):
    Q, R = np.linalg.qr(rng.standard_normal((n, n)))
    return Q * np.sign(np.diag(R))


def _exit_distance(E, x, dps=50):
    """The distance from ``x`` inside ``E`` to its boundary (float data taken exactly)."""
    with mp.workdps(dps):
        P = mp.matrix(E.shape.tolist())
        c = mp.matrix(E.center.tolist())
        X = mp.matrix(np.asarray(x, dtype=float).tolist())
        n = len(x)
        lam = max(mp.eigsy(P)[0])
        eye = mp.eye(n)

        def g(mu):
            d = mp.lu_solve(eye - mu * P, X - c)
            return (d.T * P * d)[0] - 1

        lo, hi = mp.mpf(0), 1 / lam
        assert g(lo) < 0
        for _ in range(3 * dps + 40):
            mid = (lo + hi) / 2
            if g(mid) < 0:
                lo = mid
            else:
                hi = mid
        y = c + mp.lu_solve(eye - hi * P, X - c)
        return float(mp.norm(y - X))


@pytest.mark.parametrize("L", [1e5, 1e6, 1e8])  # (at 1e8 the finest default, 2^-42 of the
@pytest.mark.parametrize("n", [2, 3, 5])  # workspace, is coarse for the obstacle: it warns)
def test_a_point_inside_a_tiny_ellipsoid_obstacle_is_certified_by_default(L, n):
    rng = np.random.default_rng([31, n, int(math.log10(L))])
    V = _rotation(rng, n)
    ax = 1e-3 * rng.uniform(0.4, 1.0, n)
    c = rng.uniform(-0.4, 0.4, n) * L
    E = pr.Ellipsoid(c, (V / ax**2) @ V.T)
    K = pr.Box(-L * np.ones(n), L * np.ones(n)) - E
    x = c + 0.4 * ax * rng.standard_normal(n) / math.sqrt(n)
    assert E.violation(x[None])[0] < -1e-5  # well inside the obstacle
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # resolved by default: no ToleranceWarning
        if L > 1e7:
            warnings.simplefilter("ignore", pr.ToleranceWarning)
        r = pr.project(K, x)
        assert not K.contains(x)
    ref = _exit_distance(E, x)
    t = max(1e-9 * 2.0 ** round(math.log2(ax.min())), FINE * scale_of(K))
    assert r.status is pr.Status.OPTIMAL
    assert r.feas_tol <= t
    assert r.lower_bound <= ref + r.feas_tol
    assert abs(r.distance - ref) <= r.abs_gap + 1e-7 * ref + r.feas_tol
    assert K.contains(r.x)


@pytest.mark.filterwarnings("ignore:invalid value encountered in sqrt")  # the oracle's box
@pytest.mark.parametrize("seed", range(3))
def test_overlapping_tiny_holes_in_a_huge_box_against_scip(seed):
    """A ball, an ellipsoid and a cylinder of 1e-3 overlapping, the point in two of them."""
    rng = np.random.default_rng(4100 + seed)
    n = 3
    L = 2e6
    o = rng.uniform(-0.4, 0.4, n) * L
    a = 1e-3
    V = _rotation(rng, n)
    w = 1.0 / (a * rng.uniform(0.5, 1.0, n)) ** 2
    w0 = w.copy()
    w0[-1] = 0.0
    holes_local = [pr.Ball(np.zeros(n), 1.0),
                   pr.Ellipsoid(0.6 * V[:, 0], (V * (w * a * a)) @ V.T),
                   pr.Ellipsoid(-0.5 * V[:, 1], (V * (w0 * a * a)) @ V.T)]
    x_local = 0.3 * V[:, 0] + 0.05 * rng.standard_normal(n)  # in the ball and the ellipsoid
    # the same holes at size 1e-3 around o (a power of two scale keeps them exactly the same)
    s = 2.0 ** -10
    holes = [pr.Ball(o, s), pr.Ellipsoid(o + s * 0.6 * V[:, 0], holes_local[1].shape / (s * s)),
             pr.Ellipsoid(o - s * 0.5 * V[:, 1], holes_local[2].shape / (s * s))]
    K = pr.Box(-L * np.ones(n), L * np.ones(n))
    for h in holes:
        K = K - h
    x = o + s * x_local
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    Kl = pr.Complement(holes_local[0]) & pr.Complement(holes_local[1]) & pr.Complement(
        holes_local[2])
    Kl = pr.Box(-50 * np.ones(n), 50 * np.ones(n)) & Kl  # bounded for SCIP, far from the holes
    _, ref, status = scip_project(Kl, x_local, time_limit=60)
    assert status == "optimal"
    ref *= s
    assert abs(r.distance - ref) <= 1e-6 * ref + r.abs_gap
    assert r.lower_bound <= ref * (1 + 1e-6)
    assert r.feas_tol <= max(1e-9 * s, FINE * scale_of(K))  # 4.8e-7: 2^-42 of the box
    assert K.contains(r.x)


def test_a_huge_curved_workspace_with_a_tiny_hole():
    """The workspace itself an ellipsoid of semi-axes ~1e6, the point in a 1e-3 hole; and the
    point just outside the workspace (the hole dropped, the workspace's own projection)."""
    rng = np.random.default_rng(12)
    n = 3
    V = _rotation(rng, n)
    big = 1e6 * rng.uniform(0.5, 1.0, n)
    W = pr.Ellipsoid(np.zeros(n), (V / big**2) @ V.T)
    c = 0.2 * big.min() * rng.standard_normal(n) / math.sqrt(n)
    ax = 1e-3 * rng.uniform(0.5, 1.0, n)
    U = _rotation(rng, n)
    E = pr.Ellipsoid(c, (U / ax**2) @ U.T)
    K = W - E
    x = c + 0.3 * ax * rng.standard_normal(n) / math.sqrt(n)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    assert r.feas_tol <= max(1e-9 * 2.0 ** -10, FINE * scale_of(K))  # 1.2e-7: coarse was 5e-4
    assert abs(r.distance - _exit_distance(E, x)) <= 1e-7 * r.distance + r.abs_gap
    u = rng.standard_normal(n)
    u /= math.sqrt(u @ W.shape @ u)
    x2 = u * 1.001
    r2 = pr.project(K, x2)
    r3 = pr.project(W, x2, feas_tol=r2.feas_tol, abs_gap=r2.abs_gap)
    assert r2.status is pr.Status.OPTIMAL and r3.status is pr.Status.OPTIMAL
    assert abs(r2.distance - r3.distance) <= r2.abs_gap + 1e-9 * r2.distance


def _ball_samples(rng, x, R, m):
    u = rng.standard_normal((m, x.size))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    rad = R * rng.uniform(0, 1, (m, 1)) ** (1 / x.size)
    rad[: m // 4] = R  # the sphere itself too
    return x + u * rad


def test_the_localisation_verdicts_hold_on_the_whole_ball():
    """Every leaf said to hold the ball holds every sampled point of it; every leaf said to miss
    it holds none; and the localised set agrees with the set on the ball."""
    rng = np.random.default_rng(77)
    seen = {ALL: 0, NONE: 0, None: 0}
    for _ in range(300):
        n = int(rng.integers(1, 5))
        c = rng.normal(size=n) * 10 ** rng.uniform(-2, 6)
        a = 10 ** rng.uniform(-3, 2)
        kind = rng.integers(0, 5)
        if kind == 0:
            leaf = pr.Ball(c, a)
        elif kind == 1:
            leaf = pr.Box(c - a * rng.uniform(0.2, 1, n), c + a * rng.uniform(0.2, 1, n))
        elif kind == 2:
            leaf = pr.Halfspace(rng.normal(size=n), float(rng.normal() * a))
        elif kind == 3:
            leaf = pr.Polytope(rng.normal(size=(3, n)), np.abs(rng.normal(size=3)) * a)
        else:
            V = _rotation(rng, n)
            w = 1.0 / (a * rng.uniform(0.1, 1.0, n)) ** 2
            if n > 1 and rng.uniform() < 0.3:
                w[-1] = 0.0  # a cylinder
            leaf = pr.Ellipsoid(c, (V * w) @ V.T)
        x = c + rng.normal(size=n) * a * rng.uniform(0, 3)
        R = a * 10 ** rng.uniform(-3, 0.5)
        v = _classify(leaf, x, R)
        seen[v] += 1
        if v is None:
            continue
        Y = _ball_samples(rng, x, R, 400)
        inside = leaf.violation(Y) <= 0
        if v == ALL:
            assert inside.all()
        else:
            assert not inside.any()
    assert seen[ALL] > 30 and seen[NONE] > 30 and seen[None] > 30, seen
    # the localised set agrees with the set on the ball
    n = 3
    K = (pr.Box(-1e3 * np.ones(n), 1e3 * np.ones(n)) - pr.Ball(np.zeros(n), 1.0)
         - pr.Ball(np.full(n, 500.0), 1.0)) | pr.Ball(np.full(n, -2e3), 5.0)
    x = np.array([0.9, 0.1, 0.2])
    KR = localise(K, x, 0.5)
    assert KR is not K and KR not in (ALL, NONE)
    Y = _ball_samples(rng, x, 0.5, 2000)
    assert np.array_equal(K.violation(Y) <= 0, KR.violation(Y) <= 0)
