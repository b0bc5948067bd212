"""One quadric leaf (ellipsoid, elliptic cylinder, ball, quadratic) with polyhedral rows, solved
through its KKT structure (a secular equation per active set): the answers against cvxpy solved
directly at high accuracy, SCIP when reverse constraints enter, and the acceptance by
certificate only (a wrong multiplier is caught, never trusted)."""

import math

import numpy as np
import pytest
from oracle import scip_project

import proxreg as pr
import proxreg.engine.cuts as cuts

cp = pytest.importorskip("cvxpy")


def _spd(rng, n, lo, hi, singular=0):
    V = np.linalg.qr(rng.normal(size=(n, n)))[0]
    w = rng.uniform(lo, hi, n) ** -2.0
    w[:singular] = 0.0
    P = (V * w) @ V.T
    return 0.5 * (P + P.T), V, w


def _cvxpy_distance(c, P, A, b, x, W=None):
    """``min ‖y - x‖_W  s.t.  (y - c)ᵀP(y - c) <= 1, A y <= b`` by Clarabel; ``inf`` if empty."""
    import warnings

    n = x.size
    w, V = np.linalg.eigh(P)
    L = (V * np.sqrt(np.maximum(w, 0.0))).T  # P = LᵀL, also when P is singular
    y = cp.Variable(n)
    R = np.eye(n) if W is None else np.linalg.cholesky(W).T
    cons = [cp.norm(L @ (y - c)) <= 1.0]
    if A is not None:
        cons.append(A @ y <= b)
    prob = cp.Problem(cp.Minimize(cp.norm(R @ (y - x))), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # cvxpy's "may be inaccurate"
        prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10,
                   max_iter=400)
    if prob.status in ("infeasible", "infeasible_inaccurate"):
        return math.inf
    # "inaccurate" at these tolerances is still ~1e-9 relative: far inside the comparisons
    assert prob.status in ("optimal", "optimal_inaccurate"), prob.status
    return max(float(prob.value), 0.0)


def _cases(seed):
    """Random rotated ellipsoids / cylinders / balls ∩ polytopes in 2–10-D, with points outside,
    near, at the centre and on a cylinder's axis; some in a metric."""
    rng = np.random.default_rng(seed)
    out = []
    for n in (2, 3, 4, 6, 10):
        c = rng.uniform(-1, 1, n)
        u = rng.normal(size=n)
        u /= np.linalg.norm(u)
        P, V, w = _spd(rng, n, 0.05, 1.5)
        rows = int(rng.integers(1, 2 * n + 1))
        A = rng.normal(size=(rows, n))
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        b = A @ c + rng.uniform(-0.2, 0.5, rows) / math.sqrt(w.min())
        W = _spd(rng, n, 0.3, 3.0)[0] if n <= 6 else None
        out.append((c, P, None, None, c + u * rng.uniform(1.6, 4.0), None))
        for x in (c + u * rng.uniform(1.6, 4.0), c.copy(), c + rng.normal(size=n) * 0.3):
            out.append((c, P, A, b, x, None))
        out.append((c, P, A, b, c + u * 2.5, W))
        Pc, Vc, _ = _spd(rng, n, 0.2, 1.0, singular=1)  # an elliptic cylinder, axis Vc[:, 0]
        Ab = np.vstack([np.eye(n), -np.eye(n)])
        bb = np.r_[c + 1.5, 1.5 - c]
        out.append((c, Pc, Ab, bb, c + 2.5 * Vc[:, 0], None))  # on the axis, beyond the box
        out.append((c, Pc, Ab, bb, c + 3.0 * u, None))
    return out


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_one_quadric_and_rows_agree_with_cvxpy(seed):
    for c, P, A, b, x, W in _cases(7100 + seed):
        E = pr.Ellipsoid(c, P)
        K = E if A is None else pr.Intersection(E, pr.Polytope(A, b))
        r = pr.project(K, x, metric=W)
        d = _cvxpy_distance(c, P, A, b, x, W)
        if d == math.inf:
            assert r.status is pr.Status.EMPTY
            continue
        assert r.status is pr.Status.OPTIMAL, r.message
        assert r.distance == pytest.approx(d, rel=1e-6, abs=1e-8)
        assert r.lower_bound <= d * (1 + 1e-7) + 1e-10
        assert K.contains(r.x)


def test_a_ball_and_a_quadratic_cylinder_with_rows_agree_with_cvxpy():
    rng = np.random.default_rng(7105)
    for n in (2, 3, 5, 8):
        c = rng.uniform(-1, 1, n)
        A = rng.normal(size=(n, n))
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        b = A @ c + rng.uniform(-0.3, 0.6, n)
        x = c + rng.normal(size=n) * 2.0
        r = pr.project(pr.Intersection(pr.Ball(c, 1.0), pr.Polytope(A, b)), x)
        d = _cvxpy_distance(c, np.eye(n), A, b, x)
        assert r.status is pr.Status.OPTIMAL
        assert r.distance == pytest.approx(d, rel=1e-6, abs=1e-8)
        # the same cylinder as a general Quadratic (no ellipsoid structure known to the engine)
        Pc = _spd(rng, n, 0.3, 1.0, singular=1)[0]
        Qd = pr.Quadratic(Pc, -2.0 * Pc @ c, float(c @ Pc @ c) - 1.0)
        K = pr.Intersection(Qd, pr.Polytope(A, b))
        r = pr.project(K, x)
        d = _cvxpy_distance(c, Pc, A, b, x)
        assert r.status is pr.Status.OPTIMAL
        assert r.distance == pytest.approx(d, rel=1e-6, abs=1e-8)
        assert K.contains(r.x)


def test_one_ellipsoid_needs_no_qp_and_one_with_rows_needs_few():
    rng = np.random.default_rng(7106)
    for n in (2, 3, 5, 10):
        c = rng.uniform(-1, 1, n)
        P = _spd(rng, n, 0.05, 1.5)[0]
        x = c + 3.0 * rng.normal(size=n)
        r = pr.project(pr.Ellipsoid(c, P), x)
        assert r.status is pr.Status.OPTIMAL
        assert r.qp_solves == 0  # the secular equation alone, with its dual bound
        assert r.distance == pytest.approx(_cvxpy_distance(c, P, None, None, x), rel=1e-6)
        a = rng.normal(size=n)
        a /= np.linalg.norm(a)
        K = pr.Intersection(pr.Ellipsoid(c, P), pr.Halfspace(a, float(a @ c)))
        r = pr.project(K, c + 3.0 * a)  # the half-space is active at the answer
        assert r.status is pr.Status.OPTIMAL
        assert r.qp_solves <= 2


def test_a_wrong_multiplier_is_caught_by_the_certificate(monkeypatch):
    """The candidate is accepted only when proxreg's dual bound closes the gap: a secular
    solver returning a multiplier 10 % off gives no false answer (the cut loop takes over)."""
    real = cuts._secular

    def off(*args, **kw):
        out = real(*args, **kw)
        if out is None or out[0] == 0.0:
            return out
        mu = 1.1 * out[0]
        H, f, (Q, q, _), E, e = args[:5]
        if E.shape[0]:
            return out  # only the rowless solve is perturbed
        y = np.linalg.solve(H + 2.0 * mu * Q, -(f + mu * q))  # y(1.1 μ): inside, not optimal
        return mu, y

    monkeypatch.setattr(cuts, "_secular", off)
    for c, P, A, b, x, W in _cases(7107)[:12]:
        E = pr.Ellipsoid(c, P)
        K = E if A is None else pr.Intersection(E, pr.Polytope(A, b))
        r = pr.project(K, x, metric=W)
        d = _cvxpy_distance(c, P, A, b, x, W)
        if d == math.inf:
            continue
        assert r.status is pr.Status.OPTIMAL
        assert r.distance == pytest.approx(d, rel=1e-6, abs=1e-8)
        assert r.lower_bound <= d * (1 + 1e-7) + 1e-10


def test_secular_root_against_a_bracketing_root_finder():
    from scipy.optimize import brentq

    rng = np.random.default_rng(7108)
    for trial in range(200):
        n = int(rng.integers(1, 11))
        lam = rng.uniform(0.05, 1.5, n) ** -2.0
        ux = rng.normal(size=n) * 3.0
        p = rng.normal(size=n) * 2.0
        if trial % 3 == 0:  # a cylinder's axis: λ = 0 (with or without a linear term there)
            lam[0] = 0.0
            p[0] = 0.0 if trial % 2 else 0.3
        pos = lam > 0
        c = float(np.sum(p[pos] ** 2 / lam[pos])) / 4.0 - rng.uniform(0.1, 2.0)

        def phi(m, lam=lam, ux=ux, p=p, c=c):
            u = (ux - m * p) / (1.0 + 2.0 * m * lam)
            return float(lam @ (u * u) + p @ u + c)

        out = cuts._secular_root(lam, ux, p, c)
        if phi(0.0) <= 0:
            assert out is not None and out[0] == 0.0
            continue
        hi = 1.0
        while phi(hi) > 0 and hi < 1e12:
            hi *= 4.0
        if phi(hi) > 0:
            continue  # no root in reach (a linear term along the axis can keep φ positive)
        ref = brentq(phi, 0.0, hi, xtol=1e-15, rtol=1e-15, maxiter=500)
        assert out is not None
        mu, u = out
        assert phi(mu) <= 0  # the feasible side
        assert mu == pytest.approx(ref, rel=1e-9, abs=1e-14)
        np.testing.assert_allclose(u, (ux - mu * p) / (1.0 + 2.0 * mu * lam), rtol=1e-12,
                                   atol=1e-14)


@pytest.mark.parametrize("seed", [1, 2])
def test_an_ellipsoid_minus_balls_and_rows_agrees_with_scip(seed):
    """Reverse constraints make the node objectives Lagrangians (other Hessians than the
    metric's): the secular solves run in their frames."""
    pytest.importorskip("pyscipopt")
    rng = np.random.default_rng(7110 + seed)
    for n in (2, 3):
        c = rng.uniform(-0.5, 0.5, n)
        P = _spd(rng, n, 0.5, 1.5)[0]
        a = rng.normal(size=n)
        a /= np.linalg.norm(a)
        K = pr.Intersection(pr.Ellipsoid(c, P), pr.Halfspace(a, float(a @ c) + 0.3))
        u = rng.normal(size=n)
        u /= np.linalg.norm(u)
        t = 1.0 / math.sqrt(float(u @ P @ u))  # c + t u is on the ellipsoid's boundary
        for _ in range(2):  # holes at the boundary, near where x projects
            K = K - pr.Ball(c + t * u + rng.normal(size=n) * 0.2, rng.uniform(0.2, 0.4))
        x = c + 1.5 * t * u
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
        _, d, st = scip_project(K, x, time_limit=30, gap=1e-9, ub_point=r.x)
        assert st == "optimal"
        # SCIP's own feasibility tolerance (~1e-9 on the constraints) moves its distance by
        # as much: the comparisons allow it
        assert r.distance == pytest.approx(d, rel=1e-6, abs=1e-8)
        assert r.lower_bound <= d * (1 + 1e-7) + 1e-8
        assert K.contains(r.x)


def test_empty_intersections_are_certified_empty():
    """Rows that miss the ellipsoid, and rows empty by themselves: EMPTY through a checked
    certificate (the secular path hands both to the certificate of the rows' QP or the cuts)."""
    rng = np.random.default_rng(7112)
    for n in (2, 3, 6):
        c = rng.uniform(-1, 1, n)
        P = _spd(rng, n, 0.2, 1.0)[0]
        a = rng.normal(size=n)
        a /= np.linalg.norm(a)
        far = pr.Halfspace(-a, -float(a @ c) - 5.0)  # a·y >= a·c + 5: beyond the ellipsoid
        r = pr.project(pr.Intersection(pr.Ellipsoid(c, P), far), c + a)
        assert r.status is pr.Status.EMPTY
        assert _cvxpy_distance(c, P, -a[None], np.array([-float(a @ c) - 5.0]), c + a) == \
            math.inf
        none = pr.Polytope(np.vstack([a, -a]), np.array([float(a @ c) - 1.0,
                                                          -float(a @ c) - 1.0]))
        r = pr.project(pr.Intersection(pr.Ellipsoid(c, P), none), c + 2 * a)
        assert r.status is pr.Status.EMPTY


def _cvxpy_two(leaves, A, b, x):
    """``min ‖y - x‖`` over quadric leaves ``(c, P)`` (``(y - c)ᵀP(y - c) <= 1``) and rows."""
    import warnings

    y = cp.Variable(x.size)
    cons = []
    for c, P in leaves:
        w, V = np.linalg.eigh(P)
        L = (V * np.sqrt(np.maximum(w, 0.0))).T
        cons.append(cp.norm(L @ (y - c)) <= 1.0)
    if A is not None:
        cons.append(A @ y <= b)
    prob = cp.Problem(cp.Minimize(cp.norm(y - x)), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10,
                   max_iter=400)
    if prob.status in ("infeasible", "infeasible_inaccurate"):
        return math.inf
    assert prob.status in ("optimal", "optimal_inaccurate"), prob.status
    return max(float(prob.value), 0.0)


@pytest.mark.parametrize("seed", [1, 2])
def test_two_quadric_leaves_and_rows_agree_with_cvxpy(seed):
    """A cylinder ∩ a ball (the safe-RL trust region) and an ellipsoid ∩ an ellipsoid, with
    rows: one leaf at a time is tried with the other dropped (a relaxation: its bound stays
    valid), and kept only when its answer satisfies both; else the cuts decide."""
    rng = np.random.default_rng(7120 + seed)
    for n in (2, 3, 5, 8):
        c = rng.uniform(-1, 1, n)
        Pc, Vc, _ = _spd(rng, n, 0.3, 1.0, singular=1)
        P2 = _spd(rng, n, 0.3, 1.2)[0]
        c2 = c + rng.normal(size=n) * 0.3
        a = rng.normal(size=n)
        a /= np.linalg.norm(a)
        A, b = a[None], np.array([float(a @ c) + 0.2])
        for leaves in (((c, Pc), (c + 0.2 * Vc[:, 0], np.eye(n) / 1.5 ** 2)),
                       ((c, P2), (c2, _spd(rng, n, 0.4, 1.5)[0]))):
            K = pr.Intersection(*[pr.Ellipsoid(cc, PP) for cc, PP in leaves],
                                pr.Polytope(A, b))
            for x in (c + 3.0 * rng.normal(size=n), c + 0.5 * rng.normal(size=n)):
                r = pr.project(K, x)
                d = _cvxpy_two(leaves, A, b, x)
                if d == math.inf:
                    assert r.status is pr.Status.EMPTY
                    continue
                assert r.status is pr.Status.OPTIMAL, r.message
                assert r.distance == pytest.approx(d, rel=1e-6, abs=1e-8)
                assert r.lower_bound <= d * (1 + 1e-7) + 1e-10
                assert K.contains(r.x)


@pytest.mark.parametrize("n", [3, 6, 10])
def test_the_seeds_cylinder_and_a_ball_far_away_agree_with_cvxpy(n):
    """The seed's convex part, cylinder ``θ₁²+…+θₙ₋₁² <= k`` ∩ a ball, for points 3–50 away:
    both leaves active at the answer, which the joint dual's Newton steps find (they ended
    UNKNOWN after 60 cut rounds in 10-D); every answer against cvxpy."""
    rng = np.random.default_rng(7140 + n)
    P = np.diag(np.r_[np.ones(n - 1), 0.0])
    cen = np.r_[np.zeros(n - 1), 0.3]
    K = pr.Intersection(pr.Ellipsoid(np.zeros(n), P), pr.Ball(cen, 1.2))
    for far in (3.0, 10.0, 50.0, 50.0):
        u = rng.normal(size=n)
        u /= np.linalg.norm(u)
        x = cen + far * u
        r = pr.project(K, x)
        d = _cvxpy_two(((np.zeros(n), P), (cen, np.eye(n) / 1.44)), None, None, x)
        assert r.status is pr.Status.OPTIMAL, r.message
        assert r.distance == pytest.approx(d, rel=1e-7, abs=1e-8)
        assert r.lower_bound <= d * (1 + 1e-7) + 1e-10
        assert K.contains(r.x)
