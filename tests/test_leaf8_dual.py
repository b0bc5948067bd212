"""The certified dual bound of a ``CvxpySet``'s support problem (proxreg/sets/_conic_dual.py).

Oracles: support functions in closed form (p-norm balls, the log-sum-exp sublevel set, a
rotated ellipsoid ``‖Ly - c‖ <= r``), the exact rational equations of the corrected dual point,
cvxpy's own projection solved directly, and a dual point made wrong on purpose (the bound must
stay above the true support value whatever ``z`` is)."""

from __future__ import annotations

import warnings
from fractions import Fraction

import numpy as np
import pytest

import proxreg as pr
from proxreg.sets._conic_dual import ConicSupport, _exp_dual_margin

cp = pytest.importorskip("cvxpy")


def _sets(rng, n):
    """(name, variable, constraints, closed-form support a -> h(a) or None off its domain)."""
    out = []
    y = cp.Variable(n)
    c = rng.uniform(-1, 1, n)
    r = rng.uniform(0.5, 1.5)
    out.append(("2-norm ball", y, [cp.norm(y - c, 2) <= r],
                lambda a, c=c, r=r: a @ c + r * np.linalg.norm(a)))
    y = cp.Variable(n)
    out.append(("1-norm ball", y, [cp.norm(y - c, 1) <= r],
                lambda a, c=c, r=r: a @ c + r * np.max(np.abs(a))))
    y = cp.Variable(n)
    out.append(("3-norm ball", y, [cp.pnorm(y - c, 3) <= r],
                lambda a, c=c, r=r: a @ c + r * np.sum(np.abs(a) ** 1.5) ** (2 / 3)))
    y = cp.Variable(n)
    L = rng.normal(size=(n, n)) + 2 * np.eye(n)
    out.append(("rotated ellipsoid", y, [cp.norm(L @ y - c, 2) <= r],
                lambda a, L=L, c=c, r=r: (np.linalg.solve(L.T, a) @ c
                                          + r * np.linalg.norm(np.linalg.solve(L.T, a)))))
    y = cp.Variable(n)
    t = rng.uniform(0.5, 1.5)

    def lse(a, t=t):  # max aᵀy s.t. log Σ exp(y) <= t: finite for a >= 0 (unbounded set)
        if np.any(a < 0):
            return None
        s = a.sum()
        pos = a > 0
        return s * t + float(np.sum(a[pos] * np.log(a[pos] / s)))

    out.append(("log-sum-exp <= t", y, [cp.log_sum_exp(y) <= t], lse))
    return out


def _support_problem(y, cons):
    d = cp.Parameter(y.shape[0])
    return cp.Problem(cp.Maximize(d @ y), cons), d


@pytest.mark.parametrize("n", [2, 3, 5])
def test_certified_support_is_above_the_closed_form_and_tight(n):
    rng = np.random.default_rng([8, n])
    for name, y, cons, h in _sets(rng, n):
        P, d = _support_problem(y, cons)
        cs = ConicSupport(P, d, n, {})
        assert cs.ok, name
        certified = tried = 0
        for _ in range(12):
            a = rng.normal(size=n)
            if name.startswith("log-sum-exp"):
                a = np.abs(a)  # the support function's domain
            a /= np.linalg.norm(a)
            ref = h(a)
            out = cs.bound(a)
            tried += 1
            if out is None:
                continue
            certified += 1
            assert out >= ref, (name, out, ref)  # an upper bound: never below the truth
            assert out - ref <= 1e-9 * (1 + abs(ref)), (name, out - ref)
        assert certified >= tried - 2, (name, certified, tried)


def test_the_corrected_dual_point_solves_the_equations_exactly():
    rng = np.random.default_rng(81)
    for name, y, cons, _ in _sets(rng, 3):
        P, d = _support_problem(y, cons)
        cs = ConicSupport(P, d, 3, {})
        a = np.abs(rng.normal(size=3))
        z = rng.normal(size=cs.m)  # any z: the basis coordinates are recomputed exactly
        target = {int(j): float(v) for j, v in zip(cs.cols, a, strict=True)}
        Z, D = cs._fix(z, target)
        zq = [Fraction(v, D) for v in Z]
        A = cs.A.tocsc()
        for j in range(cs.ncol):
            lo, hi = A.indptr[j], A.indptr[j + 1]
            s = sum(Fraction(float(v)) * zq[i] for i, v in zip(A.indices[lo:hi], A.data[lo:hi],
                                                                strict=True))
            assert s == Fraction(target.get(j, 0.0)), (name, j)


def test_a_wrong_dual_point_never_gives_a_bound_below_the_support():
    rng = np.random.default_rng(82)
    used = 0
    for name, y, cons, h in _sets(rng, 3):
        P, d = _support_problem(y, cons)
        cs = ConicSupport(P, d, 3, {})
        for k in range(10):
            a = rng.normal(size=3)
            if name.startswith("log-sum-exp"):
                a = np.abs(a)
            a /= np.linalg.norm(a)
            q = np.zeros(cs.ncol)
            q[cs.cols] = -a
            sol = cs._solve_support(q, 1e-12)
            z = np.asarray(sol.z, dtype=float)
            # scaled, shifted, or noise: what a solver that lies about its answer could return
            bad = [0.5 * z, z - 1e-3 * np.abs(z), z + rng.normal(size=z.size) * 1e-4,
                   rng.normal(size=z.size)][k % 4]
            out = cs.certify(bad, a)
            if out is not None:
                used += 1
                assert out >= h(a), (name, k, out, h(a))
    assert used >= 15  # most wrong points still give a (looser) bound: the check has teeth


def test_dual_exponential_cone_membership_is_the_dual():
    """Every (u, v, w) the check accepts has ``sᵀz >= 0`` with points of Clarabel's exponential
    cone ``{(x, y, z): y·exp(x/y) <= z}`` (its boundary, where the inequality is tightest)."""
    rng = np.random.default_rng(83)
    S = []
    for _ in range(400):
        x, yv = rng.normal() * 3, np.exp(rng.normal())
        S.append((x, yv, yv * np.exp(x / yv)))
    S = np.array(S)
    accepted = 0
    for _ in range(400):
        u, v, w = -np.exp(rng.normal()), rng.normal() * 3, np.exp(rng.normal() * 2)
        if _exp_dual_margin(u, v, w) > 0:
            accepted += 1
            assert np.min(S @ np.array([u, v, w])) >= -1e-12 * (1 + abs(u) + abs(v) + abs(w))
    assert accepted > 50


def test_cone_pieces_of_the_fifth_sweep_are_certified():
    """geo_mean / 3-norm / rotated SOC pieces ended UNKNOWN at relative gaps 2e-7..1.4e-6 with
    the padded support values (one point in five); with the dual certificate all are OPTIMAL."""
    rng = np.random.default_rng(84)
    for n in (3, 5):
        lo = rng.uniform(-1.5, -0.5, n)
        c = rng.uniform(-1, 1, n)
        a0 = rng.uniform(-0.5, 0.5, n)
        y = cp.Variable(n)
        shapes = [[cp.geo_mean(y - lo) >= 1.0, y <= lo + 3.0], [cp.geo_mean(y - lo) >= 1.0],
                  [cp.pnorm(y - c, 3) <= 0.8],
                  [cp.quad_over_lin(y[:-1] - a0[:-1], y[-1] - a0[-1]) <= 1.0,
                   y[-1] - a0[-1] <= 2.0, cp.abs(y - a0) <= 2.5]]
        for cons in shapes:
            K = pr.CvxpySet(y, cons)
            for _ in range(6):
                x = rng.normal(size=n) * 1.5
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    r = pr.project(K, x)
                    p = cp.Problem(cp.Minimize(cp.norm(y - x, 2)), cons)
                    p.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10,
                            tol_feas=1e-10)
                assert r.status is pr.Status.OPTIMAL, (n, cons, x, r.gap)
                assert r.distance == pytest.approx(float(p.value), abs=1e-7 * (1 + p.value))
                assert r.lower_bound <= float(p.value) + 1e-9


def test_direct_projection_matches_cvxpy():
    """The projection solved by Clarabel on cvxpy's data made affine in the point (no cvxpy
    call per projection) against cvxpy's own solve of the norm objective: the same distance
    and a member; PSD and power-cone sets included, a variable cvxpy replaces (``nonneg``)
    falls back to cvxpy."""
    from proxreg.sets._conic_dual import ConicProjection

    rng = np.random.default_rng(85)
    cases = [(y, cons) for _, y, cons, _ in _sets(rng, 3)]
    y = cp.Variable(3)
    lo = rng.uniform(-1.5, -0.5, 3)
    cases.append((y, [cp.geo_mean(y - lo) >= 1.0, y <= lo + 3.0]))
    y = cp.Variable(3)
    M = cp.bmat([[y[0], y[1]], [y[1], y[2]]])
    cases.append((y, [M >> 0, y[0] + y[2] <= 2.0]))
    y = cp.Variable(3)
    cases.append((y, [cp.PowCone3D(y[0] + 1, y[1] + 1, y[2], 0.3), cp.norm(y, 2) <= 2]))
    for y, cons in cases:
        K = pr.CvxpySet(y, cons)
        fp = ConicProjection(K._problem, K._param, K.variable, 3)
        assert fp.ok, cons
        for _ in range(5):
            x = rng.normal(size=3) * 2
            p = fp.solve(x, K.solver_options)
            prob = cp.Problem(cp.Minimize(cp.norm(y - x, 2)), cons)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10,
                           tol_feas=1e-10)
            assert np.linalg.norm(p - x) == pytest.approx(float(prob.value), abs=1e-8)
            assert K.contains(p, tol=1e-8)
    y = cp.Variable(3, nonneg=True)
    K = pr.CvxpySet(y, [cp.norm(y - 1, 2) <= 1.5])
    assert not ConicProjection(K._problem, K._param, K.variable, 3).ok
    q = K.projection(np.array([-1.0, 2.0, 0.5]))  # through cvxpy
    assert q is not None and K.contains(q, tol=1e-8) and q.min() >= -1e-9
