"""Inexact QP answers polished on their active rows (``engine.oracle.polish``), and the case that
needed it: a box minus balls in a metric of condition 1e8.

A node's QP cut to a sliver (two nearly parallel secant rows) was called infeasible by daqp;
clarabel's answer (interior point, KKT to ~1e-8) then had a dual bound 6.6e-9 of the distance
below its point, the node was closed as solved with that bound and the gap stayed open: UNKNOWN
in 25 of 60 points within 1e-9 of a hole's point. The oracles here are independent of the engine:
the exact optimum of small QPs by enumerating active sets in rational arithmetic, and SCIP.
"""

from __future__ import annotations

import itertools
from fractions import Fraction

import numpy as np
import pytest
from oracle import scip_project

import proxreg as pr
from proxreg.backends import QPSolution, QPStatus, available_backends, get_backend
from proxreg.engine import oracle as engine_oracle
from proxreg.engine.oracle import polish


# -- exact rational QP oracle ----------------------------------------------------------------
def _solve_exact(M, v):
    """Solve ``M z = v`` in rationals (Gauss-Jordan); ``None`` when ``M`` is singular."""
    k = len(v)
    A = [list(row) + [v[i]] for i, row in enumerate(M)]
    for c in range(k):
        piv = next((r for r in range(c, k) if A[r][c] != 0), None)
        if piv is None:
            return None
        A[c], A[piv] = A[piv], A[c]
        for r in range(k):
            if r != c and A[r][c] != 0:
                t = A[r][c] / A[c][c]
                A[r] = [a - t * b for a, b in zip(A[r], A[c], strict=True)]
    return [A[i][k] / A[i][i] for i in range(k)]


def _fr(a):
    return [[Fraction(float(t)) for t in row] for row in np.atleast_2d(a)]


def _exact_qp(H, f, G, h):
    """The exact optimum of ``min ½yᵀHy + fᵀy  s.t.  Gy <= h`` (``H`` definite), by enumeration.

    Every set of at most ``n`` rows: its KKT system solved in rationals; the one point that
    holds every row with multipliers ``>= 0`` is the optimum (strict convexity). Returns
    ``(y, value)`` as Fractions.
    """
    n, m = H.shape[0], G.shape[0]
    Hf, Gf = _fr(H), _fr(G)
    ff = [Fraction(float(t)) for t in f]
    hf = [Fraction(float(t)) for t in h]
    for k in range(n + 1):
        for S in itertools.combinations(range(m), k):
            K = [Hf[i] + [Gf[j][i] for j in S] for i in range(n)]
            K += [Gf[j] + [Fraction(0)] * k for j in S]
            z = _solve_exact(K, [-t for t in ff] + [hf[j] for j in S])
            if z is None or any(t < 0 for t in z[n:]):
                continue
            y = z[:n]
            if all(sum(Gf[j][i] * y[i] for i in range(n)) <= hf[j] for j in range(m)):
                val = sum(Fraction(1, 2) * y[i] * Hf[i][j] * y[j]
                          for i in range(n) for j in range(n)) + sum(a * b for a, b in
                                                                     zip(ff, y, strict=True))
                return y, val
    return None, None


def _exact_dual(H, f, G, h, lam):
    """The dual function ``min_y ½yᵀHy + fᵀy + λᵀ(Gy - h)`` at ``max(λ, 0)``, in rationals."""
    n = H.shape[0]
    Hf, Gf = _fr(H), _fr(G)
    la = [Fraction(float(max(t, 0.0))) for t in lam]
    r = [Fraction(float(f[i])) + sum(Gf[j][i] * la[j] for j in range(len(la)))
         for i in range(n)]
    z = _solve_exact(Hf, r)
    return (-Fraction(1, 2) * sum(a * b for a, b in zip(r, z, strict=True))
            - sum(a * Fraction(float(b)) for a, b in zip(la, h, strict=True)))


def _random_qp(rng, n, m, cond):
    """A QP in a rotated metric of condition ``cond`` over a polytope around a point, far point."""
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    H = Q @ np.diag(np.logspace(0, np.log10(cond), n)[rng.permutation(n)]) @ Q.T
    H = 0.5 * (H + H.T) / np.sqrt(cond)
    c = rng.normal(size=n)
    G = rng.normal(size=(m, n))
    G /= np.linalg.norm(G, axis=1)[:, None]
    h = G @ c + rng.uniform(0.05, 1.0, m)
    x = c + rng.normal(size=n) * 3.0
    return H, -H @ x, G, h


needs_clarabel = pytest.mark.skipif("clarabel" not in available_backends(),
                                    reason="clarabel is not installed")


@needs_clarabel
@pytest.mark.parametrize("cond", [1.0, 1e4, 1e8])
def test_polished_clarabel_answer_is_the_exact_optimum(cond):
    """Polished answers: the exact optimum's point to rounding (``ε·cond``), a dual value within
    1e-10 of the optimum (and never below clarabel's own): against the optimum enumerated in
    rationals."""
    rng = np.random.default_rng([10_1, int(np.log10(cond))])
    checked = 0
    for _ in range(30):
        n = int(rng.integers(2, 4))
        m = int(rng.integers(n + 1, 7))
        H, f, G, h = _random_qp(rng, n, m, cond)
        sol = get_backend("clarabel").solve(H, f, G, h, np.zeros((0, n)), np.zeros(0))
        if sol.status is not QPStatus.OPTIMAL:
            continue
        ys, vs = _exact_qp(H, f, G, h)
        assert ys is not None
        p = polish(H, f, G, h, np.zeros((0, n)), np.zeros(0), sol)
        yx = np.array([float(t) for t in ys])
        # the point to rounding: f = -Hx itself carries ε·cond of x
        assert np.abs(p.y - yx).max() <= (1e-10 + 1e-14 * cond) * (1.0 + np.abs(yx).max())
        dp = _exact_dual(H, f, G, h, p.lam)
        d0 = _exact_dual(H, f, G, h, sol.lam)
        scale = 1.0 + abs(float(vs)) + float(np.abs(h).max() * np.abs(p.lam).max())
        assert dp <= vs  # weak duality (a sanity check of the oracle itself)
        assert float(vs - dp) <= 1e-10 * scale
        assert dp >= d0 - Fraction(1e-14 * scale)
        checked += 1
    assert checked >= 20


def test_polish_keeps_a_better_answer_and_refuses_bad_input():
    """A backend answer that is already exact is kept (the same multipliers' dual value); an
    answer without a finite point is returned unchanged."""
    rng = np.random.default_rng(1010)
    H, f, G, h = _random_qp(rng, 3, 5, 1e2)
    ys, vs = _exact_qp(H, f, G, h)
    y = np.array([float(t) for t in ys])
    # the exact multipliers of the optimum, by the KKT system on its active rows
    act = np.flatnonzero(G @ y - h >= -1e-12)
    lam = np.zeros(5)
    if act.size:
        lam[act] = np.linalg.lstsq(G[act].T, -(H @ y + f), rcond=None)[0]
    exact = QPSolution(QPStatus.OPTIMAL, y, lam, None, "clarabel")
    p = polish(H, f, G, h, np.zeros((0, 3)), np.zeros(0), exact)
    assert _exact_dual(H, f, G, h, p.lam) >= _exact_dual(H, f, G, h, lam) - Fraction(1e-14)
    bad = QPSolution(QPStatus.OPTIMAL, np.full(3, np.nan), lam, None, "clarabel")
    assert polish(H, f, G, h, np.zeros((0, 3)), np.zeros(0), bad) is bad


# -- the metric case ----------------------------------------------------------------------------
_W = np.array([[891.8551983747873, 2850.1132219729907],
               [2850.1132219729907, 9108.144901625212]])  # eigenvalues 1e-4, 1e4
_CENTRES = np.array([[-0.0783318478303614, 0.39693418485169074],
                     [0.2941803948534053, 0.0926636369364886],
                     [-0.2290941215934308, 0.3180013298166663]])
_X = np.array([-0.09832759639045757, 0.39652182636516253])


def _case(shift=0.0, scale=1.0):
    K = pr.Box(np.full(2, -1.0) * scale + shift, np.full(2, 1.0) * scale + shift)
    for c in _CENTRES:
        K = K - pr.Ball(c * scale + shift, 0.3 * scale)
    return K, _X * scale + shift


@pytest.fixture(scope="module")
def scip_distance():
    K, x = _case()
    _, d, st = scip_project(K, x, metric=_W, time_limit=60, gap=1e-10)
    assert st == "optimal"
    return d


@pytest.mark.parametrize("shift,scale", [(0.0, 1.0), (1e3, 1.0), (1e6, 1.0), (0.0, 1e-6)])
def test_metric_1e8_box_minus_balls_points_near_a_hole_are_certified(shift, scale,
                                                                     scip_distance):
    """24 points within 1e-9 … 1e-15 (of the set's size) of the hole's point: every one OPTIMAL,
    its bound below its distance, within 1e-6 of SCIP's distance at the unperturbed point."""
    rng = np.random.default_rng([1010, int(shift), int(-np.log10(scale))])
    K, x0 = _case(shift, scale)
    for eps in (1e-15, 1e-13, 1e-11, 1e-9):
        for _ in range(6):
            x = x0 + eps * scale * rng.standard_normal(2)
            r = pr.project(K, x, metric=_W)
            assert r.status is pr.Status.OPTIMAL, (eps, r.message)
            assert r.lower_bound <= r.distance
            # the point moved by eps·scale moves the distance by at most 100·eps·scale
            assert abs(r.distance - scip_distance * scale) <= (
                1e-6 * scip_distance + 100 * eps) * scale + 2 * r.feas_tol


def test_without_the_polish_the_case_stays_open(monkeypatch):
    """The mutation check: with clarabel's answers taken as they are, points near the hole end
    UNKNOWN again (the test above would fail)."""
    monkeypatch.setattr(engine_oracle, "_INEXACT", frozenset())
    K, x0 = _case(1e3)
    rng = np.random.default_rng(7)
    statuses = set()
    for _ in range(12):
        statuses.add(pr.project(K, x0 + 1e-11 * rng.standard_normal(2), metric=_W).status)
        if pr.Status.UNKNOWN in statuses:
            break
    assert pr.Status.UNKNOWN in statuses
