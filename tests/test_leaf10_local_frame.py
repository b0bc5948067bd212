"""A huge curved workspace whose rim runs through tiny holes near the point, at the fine default
tolerances (``proxreg._frame.project_localised`` in the ball's own frame, ``_local_frame``).

The localised set kept the workspace's size (7.6e8): at ``2^-42`` of it the general engine's
nodes and QPs were below what they resolve, the fine solve ran its full time (1–20 s) and the
coarse answer stood (``feas_tol`` 0.5, a point in a hole "already in the set"). In the ball's
frame the workspace is a nearly flat quadratic computed without cancellation. The oracle: the
nearest point in 50-digit arithmetic (mpmath), from the candidates of a 2-D ellipse minus discs.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

import proxreg as pr
from proxreg import _frame

mp = pytest.importorskip("mpmath")
mp.mp.dps = 50


def _case(seed):
    """A 2-D ellipse of semi-axes ~1e6 … 1e9 minus 1–3 discs of 1e-3 … 1e-2 at its rim; the point
    in the first disc or beside the rim."""
    rng = np.random.default_rng([1010, 3, seed])
    L = 10 ** rng.uniform(6, 9)
    ang = rng.uniform(0, np.pi)
    V = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    ax = L * rng.uniform(0.3, 1.0, 2)
    c = rng.uniform(-1, 1, 2) * L * 0.1
    E = pr.Ellipsoid(c, (V / ax**2) @ V.T)
    t = rng.uniform(0, 2 * np.pi)
    u = c + V @ (ax * np.array([np.cos(t), np.sin(t)]))  # a rim point
    holes = []
    for _ in range(int(rng.integers(1, 4))):
        a = 10 ** rng.uniform(-3, -2)
        holes.append((u + rng.standard_normal(2) * 1.5 * a, a))
    K = E
    for hc, a in holes:
        K = K - pr.Ball(hc, a)
    if seed % 2 == 0:
        x = holes[0][0] + 0.4 * holes[0][1] * rng.standard_normal(2)
    else:
        x = u + rng.standard_normal(2) * 3e-3
    return K, x, (E.center, E.shape), holes


def _exact_distance(x, ell, holes):
    """``dist(x, E − ∪ discs)`` near the rim, in 50 digits, from every candidate.

    The optimum lies on a disc's circle (its radial point, or where the circle crosses the
    ellipse or another circle: on a circle the distance from a point grows with the angle from
    its radial point) or on the ellipse (its nearest point, or the crossings again).
    """
    c, shape = ell  # the leaf's own (rounded) data, exactly
    C = [mp.mpf(float(t)) for t in c]
    P = [[mp.mpf(float(shape[i, j])) for j in range(2)] for i in range(2)]
    ev, EV = mp.eigsy(mp.matrix(P))
    A = [1 / mp.sqrt(ev[k]) for k in range(2)]
    Vm = [[EV[i, j] for j in range(2)] for i in range(2)]
    X = [mp.mpf(float(t)) for t in x]
    H = [([mp.mpf(float(t)) for t in hc], mp.mpf(float(a))) for hc, a in holes]

    def fE(y):
        d = [y[0] - C[0], y[1] - C[1]]
        return sum(d[i] * P[i][j] * d[j] for i in range(2) for j in range(2)) - 1

    def feasible(y):
        tol = mp.mpf(10) ** -30
        if fE(y) > tol * 1e9:
            return False
        return all(mp.sqrt((y[0] - hc[0]) ** 2 + (y[1] - hc[1]) ** 2) >= a * (1 - tol)
                   for hc, a in H)

    def dist(y):
        return mp.sqrt((y[0] - X[0]) ** 2 + (y[1] - X[1]) ** 2)

    cands = []
    for hc, a in H:
        d = dist(hc)
        cands.append([hc[0] + a * (X[0] - hc[0]) / d, hc[1] + a * (X[1] - hc[1]) / d])

        def circ(th, hc=hc, a=a):
            return [hc[0] + a * mp.cos(th), hc[1] + a * mp.sin(th)]

        grid = [2 * mp.pi * k / 720 for k in range(721)]
        vals = [fE(circ(th)) for th in grid]
        for k in range(720):
            if (vals[k] > 0) != (vals[k + 1] > 0):
                lo, hi = grid[k], grid[k + 1]
                for _ in range(180):
                    mid = (lo + hi) / 2
                    if (fE(circ(mid)) > 0) == (vals[k] > 0):
                        lo = mid
                    else:
                        hi = mid
                cands.append(circ(lo))
    for i in range(len(H)):  # circle-circle crossings
        for j in range(i + 1, len(H)):
            (p0, r0), (p1, r1) = H[i], H[j]
            dx, dy = p1[0] - p0[0], p1[1] - p0[1]
            d = mp.sqrt(dx * dx + dy * dy)
            if d > r0 + r1 or d < abs(r0 - r1) or d == 0:
                continue
            a_ = (r0 * r0 - r1 * r1 + d * d) / (2 * d)
            h_ = mp.sqrt(max(r0 * r0 - a_ * a_, 0))
            mx, my = p0[0] + a_ * dx / d, p0[1] + a_ * dy / d
            cands += [[mx + h_ * dy / d, my - h_ * dx / d], [mx - h_ * dy / d, my + h_ * dx / d]]
    # the ellipse's nearest point: golden section on its angle around x's
    w = [sum(Vm[k][i] * (X[k] - C[k]) for k in range(2)) / A[i] for i in range(2)]
    t0 = mp.atan2(w[1], w[0])

    def ept(t):
        z = [A[0] * mp.cos(t), A[1] * mp.sin(t)]
        return [C[i] + Vm[i][0] * z[0] + Vm[i][1] * z[1] for i in range(2)]

    lo, hi = t0 - mp.mpf("1e-4"), t0 + mp.mpf("1e-4")
    g = (mp.sqrt(5) - 1) / 2
    for _ in range(300):
        m1, m2 = hi - g * (hi - lo), lo + g * (hi - lo)
        if dist(ept(m1)) < dist(ept(m2)):
            hi = m2
        else:
            lo = m1
    cands.append(ept((lo + hi) / 2))
    best = min((dist(y) for y in cands if feasible(y)), default=None)
    if fE(X) <= 0 and all(mp.sqrt((X[0] - hc[0]) ** 2 + (X[1] - hc[1]) ** 2) >= a
                          for hc, a in H):
        best = mp.mpf(0)
    return best


@pytest.mark.parametrize("seed", range(12))
def test_rim_of_a_huge_ellipse_through_tiny_holes_is_resolved(seed):
    """OPTIMAL at the fine default tolerance (``max(1e-9·small, 2^-42·s)``), the distance
    within ``feas_tol + abs_gap`` of the 50-digit one, the lower bound below it."""
    K, x, ell, holes = _case(seed)
    ft, ag = _frame.default_tolerances(K)
    r = pr.project(K, x)
    d = float(_exact_distance(x, ell, holes))
    assert r.status is pr.Status.OPTIMAL
    assert r.feas_tol <= ft * (1 + 1e-12)  # the fine tolerance, not 1e-9 of the workspace
    assert r.lower_bound <= d * (1 + 1e-12) + 1e-300
    assert d - r.feas_tol - 1e-12 * d <= r.distance <= d + ag + r.feas_tol
    assert K.contains(r.x, tol=r.feas_tol)


def test_without_the_local_frame_the_coarse_answer_stands(monkeypatch):
    """The mutation check: without the ball's frame, some of these draws keep the coarse
    tolerance (1e-9 of the workspace: a point in a hole counted inside the set)."""
    monkeypatch.setattr(_frame, "_local_frame", lambda KR, p, Re: None)
    monkeypatch.setattr(_frame, "LOCAL_TIME", 0.05)  # its failed solve: no need to wait 1 s
    coarse = 0
    for seed in range(0, 12, 2):
        K, x, _, _ = _case(seed)
        ft, _ = _frame.default_tolerances(K)
        coarse += pr.project(K, x).feas_tol > ft * (1 + 1e-12)
    assert coarse >= 1


@pytest.mark.parametrize("seed", range(6))
def test_the_rewritten_rim_agrees_with_the_ellipsoid(seed):
    """``_local_quadratic``: the rewritten leaf has the ellipsoid's sign at every point farther
    from its boundary than the reported shift (exact rational arithmetic), 300 points near the
    rim at 1e-12 … 1 of the ball's radius."""
    rng = np.random.default_rng([1010, 4, seed])
    K, x, (c, shape), _ = _case(seed)
    E = pr.Ellipsoid(c, shape)
    Re = 0.05
    s = 2.0 ** math.ceil(math.log2(Re))
    out = _frame._local_quadratic(E, x, s, Re / s)
    assert out is not None
    Qd, shift = out
    assert 0 < shift < 1e-6 * Re
    Pf = [[Fraction(float(v)) for v in row] for row in E.shape]
    cf = [Fraction(float(v)) for v in c]
    agree = 0
    for _ in range(300):
        y = x + rng.standard_normal(2) * Re * 10 ** rng.uniform(-12, 0) / 3
        d = [Fraction(float(y[i])) - cf[i] for i in range(2)]
        f = sum(d[i] * Pf[i][j] * d[j] for i in range(2) for j in range(2)) - 1
        g = [2 * sum(Pf[i][j] * d[j] for j in range(2)) for i in range(2)]
        gn = math.sqrt(float(g[0] ** 2 + g[1] ** 2))
        if abs(float(f)) < 2.0 * shift * gn:
            continue  # within the rewriting's rounding of the boundary: either sign
        u = (y - x) / s
        gu = float(u @ Qd.Q @ u + Qd.q @ u + Qd.c)
        assert (gu > 0) == (f > 0), (y, float(f), gu)
        agree += 1
    assert agree >= 200
