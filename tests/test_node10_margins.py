"""General engine: the rounding margins of the certified dual bounds, against exact arithmetic.

A dual bound is the dual function at the QP's multipliers, evaluated in floating point and
lowered by a margin. These tests evaluate the same dual functions in exact rational arithmetic
(the floats as given) and hold every bound below them, on the cases where the margin is
thinnest: holes whose semi-axes span 1e-3 … 1e3 (needles and discs through a cluster around
the point), and the same sets moved far from the origin (+1e3, +1e6, ×1e3 + 1e6, ×1e-3), where
a row's ``Gy - h`` is computed to ``ε|h|`` and the gradient ``r`` sums terms far larger than
itself. Each check is also run against the margin it replaced (``|λᵀ(Gy - h)|`` for the rows'
part, no term for the rounding of ``r``), which the exact values show to be too thin here:
the mutation check that the tests can fail.
"""

from __future__ import annotations

import os
import sys
from fractions import Fraction as Fr

import numpy as np
import pytest

import proxreg as pr
from proxreg.engine import oracle as O
from proxreg.engine import reverse as R

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
sys.path.insert(0, os.path.dirname(__file__))

from families import transform  # noqa: E402
from oracle import exact_unconstrained_min  # noqa: E402
from test_node9_cost import _exact_dual  # noqa: E402


def eccentric_cluster(seed: int, m: int = 7):
    """``[-3e3, 3e3]^n`` minus ``m`` rotated ellipsoids clustered around the point.

    The first is centred at the point (semi-axes 0.25 … 1); each other one, centred 0.2–0.6
    away, has one semi-axis of 1e-3 … 3e-2 (a disc) or 30 … 1e3 (a needle through the box).
    """
    rng = np.random.default_rng(seed)
    n = 2 + seed % 2
    x = rng.uniform(-0.3, 0.3, n)
    K = pr.Box(-3e3 * np.ones(n), 3e3 * np.ones(n))
    for i in range(m):
        Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
        ax = 10.0 ** rng.uniform(-0.6, 0.0, n)
        if i:
            ax[rng.integers(n)] = 10.0 ** (rng.uniform(-3, -1.5) if i % 2 else rng.uniform(1.5, 3))
        u = rng.standard_normal(n)
        u /= np.linalg.norm(u)
        c = x + (0.0 if i == 0 else rng.uniform(0.2, 0.6)) * u
        K = K - pr.Ellipsoid(c, Q @ np.diag(1 / ax**2) @ Q.T)
    return K, x


MOVES = ((1.0, 0.0), (1.0, 1e3), (1.0, 1e6), (1e3, 1e6), (1e-3, 0.0))


def _old_bound(bounds, k, Gx, hx, neg, Qs, qs, cs, slab, dual):
    """The same Lagrangian's bound as evaluated before: every part in floats, the margin
    ``1e-13 (|terms| + |t1| + |t2|)`` and ``err |corr|``, nothing for the rounding of ``r``."""
    y, z, _, _, _, err, lam, nu = dual[:8]
    G, h = bounds._rows(k, Gx, hx)
    A, b = bounds.pieces[k].A, bounds.pieces[k].b
    d = y - bounds.metric.x
    v0 = 0.5 * float(d @ bounds.metric.W @ d)
    val, mag = v0, abs(v0)
    ay = np.abs(y)
    if neg.size:
        val += float((neg * (np.einsum("kij,i,j->k", Qs, y, y) + qs @ y + cs)).sum())
        mag += float((np.abs(neg) * ((np.abs(Qs) @ ay) @ ay + np.abs(qs) @ ay
                                     + np.abs(cs))).sum())
    if slab is not None:
        bb, Rn, s_, p_ = slab
        u = Rn.T @ y
        val += bb * float((u * u - s_ * u + p_).sum())
        mag += bb * float((u * u + np.abs(s_ * u) + np.abs(p_)).sum())
    t1 = float(lam @ (G @ y - h))
    t2 = float(nu @ (A @ y - b)) if nu.size else 0.0
    corr = 0.5 * float(z @ z)
    return val + t1 + t2 - corr - 1e-13 * (mag + abs(t1) + abs(t2)) - err * abs(corr)


def _record_lagrangians(monkeypatch, cases, per_case=25):
    rec = []
    orig = R.ReverseBounds._polyhedral

    def spy(self, k, Gx, hx, neg, Qs, qs, cs, H, F, cond, slab, limit, err=None, qp=None):
        out = orig(self, k, Gx, hx, neg, Qs, qs, cs, H, F, cond, slab, limit, err, qp)
        if (isinstance(out, tuple) and out[1] is not None and self.last_dual is not None
                and len(rec) < cap[0]):
            rec.append((self, k, Gx, hx, neg, Qs, qs, cs, slab, self.last_dual, out[0]))
        return out

    monkeypatch.setattr(R.ReverseBounds, "_polyhedral", spy)
    cap = [0]
    for K, x in cases:
        cap[0] = len(rec) + per_case
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
    return rec


@pytest.mark.parametrize("seed", [6, 27])
def test_lagrangian_bounds_below_exact_far_from_the_origin(monkeypatch, seed):
    """Every direct Lagrangian bound is at most its exact dual function, on eccentric
    clusters at every move; the margin before this one is above it on some (mutation)."""
    K, x = eccentric_cluster(seed)
    cases = [(transform(K, s, t), np.asarray(x) * s + t) for s, t in MOVES]
    rec = _record_lagrangians(monkeypatch, cases)
    assert len(rec) >= 15
    old_over = raw_over = 0
    for self, k, Gx, hx, neg, Qs, qs, cs, slab, dual, bound in rec:
        exact = _exact_dual(self, k, Gx, hx, neg, Qs, qs, cs, slab, dual[6], dual[7])
        assert bound <= exact, (bound, float(exact))
        old_over += _old_bound(self, k, Gx, hx, neg, Qs, qs, cs, slab, dual) > exact
        raw_over += dual[3] - 0.5 * float(dual[1] @ dual[1]) > exact
    assert raw_over >= 5  # without any margin the float value is often above the exact one
    assert old_over >= 1  # and the margin counting |λᵀ(Gy - h)| alone is too thin at +1e3


@pytest.mark.parametrize("seed", [7, 29])
def test_split_and_box_bounds_below_exact_far_from_the_origin(monkeypatch, seed):
    """Each half's split bound and each side a box loses to the dual cuts, from eccentric
    clusters ×1e3 + 1e6 and +1e6: at most the half's exact dual function (the node's best
    Lagrangian with the half's face, at the multiplier the bound chose); a cut side's exact
    dual is at least ``½ d²`` of the incumbent."""
    K, x = eccentric_cluster(seed)
    cases = [(transform(K, s, t), np.asarray(x) * s + t) for s, t in ((1e3, 1e6), (1.0, 1e6))]
    made, splits, boxes = {}, [], []
    orig = R.ReverseBounds._polyhedral
    sb = R.ReverseBounds.split_bounds
    db = R.ReverseBounds.dual_box.__func__

    def spy(self, k, Gx, hx, neg, Qs, qs, cs, H, F, cond, slab, limit, err=None, qp=None):
        out = orig(self, k, Gx, hx, neg, Qs, qs, cs, H, F, cond, slab, limit, err, qp)
        if self.last_dual is not None:
            made[id(self.last_dual)] = (self, k, Gx, hx, neg, Qs, qs, cs, slab, self.last_dual)
        return out

    def split(dual, a, beta):
        out = sb(dual, a, beta)
        ctx = made.get(id(dual))
        if ctx is not None and ctx[-1] is dual and len(splits) < 24:
            splits.append((ctx, a.copy(), float(beta), out))
        return out

    def box(cls, dual, A, lo, hi, limit):
        nlo, nhi = db(cls, dual, A, lo, hi, limit)
        ctx = made.get(id(dual))
        if ctx is not None and ctx[-1] is dual and nlo is not lo and len(boxes) < 12:
            boxes.append((ctx, A.copy(), lo.copy(), hi.copy(), nlo, nhi, limit))
        return nlo, nhi

    monkeypatch.setattr(R.ReverseBounds, "_polyhedral", spy)
    monkeypatch.setattr(R.ReverseBounds, "split_bounds", staticmethod(split))
    monkeypatch.setattr(R.ReverseBounds, "dual_box", classmethod(box))
    for K2, x2 in cases:
        assert pr.project(K2, x2).status is pr.Status.OPTIMAL
    assert len(splits) >= 10 and len(boxes) >= 3

    def face_exact(ctx, a, beta, sgn):
        self, k, Gx, hx, neg, Qs, qs, cs, slab, dual = ctx
        y0, z, F = dual[:3]
        w = F @ a
        s_ = sgn * (float(a @ y0) - beta)
        num = s_ - sgn * float(z @ w)
        nu = num / float(w @ w) if num > 0 else 0.0
        return _exact_dual(self, k, np.vstack([Gx, sgn * a[None, :]]),
                           np.concatenate([hx, [sgn * beta]]), neg, Qs, qs, cs, slab,
                           np.concatenate([dual[6], [nu]]), dual[7])

    for ctx, a, beta, out in splits:
        for side, sgn in ((0, 1.0), (1, -1.0)):
            exact = face_exact(ctx, a, beta, sgn)
            assert out[side] <= exact, (out[side], float(exact))
    moved = 0
    for ctx, A, lo, hi, nlo, nhi, limit in boxes:
        for i in range(A.shape[0]):
            for sgn, beta, old in ((-1.0, nhi[i], hi[i]), (1.0, nlo[i], lo[i])):
                if beta != old:
                    moved += 1
                    exact = face_exact(ctx, A[i], beta, sgn)
                    assert exact >= Fr(limit) ** 2 / 2, (float(exact), 0.5 * limit**2)
    assert moved >= 3


def _exact_objective_dual(obj, G, h, A, b, lam, nu):
    """``min_y obj(y) + λᵀ(Gy - h) + νᵀ(Ay - b)`` in exact rational arithmetic."""
    n = obj.x.size

    def q(v):
        return [Fr(float(t)) for t in np.ravel(v)]

    X = q(obj.x)
    Wm = [q(obj.W[i]) for i in range(n)]
    H = [[Wm[i][j] for j in range(n)] for i in range(n)]
    f = [-sum(Wm[i][j] * X[j] for j in range(n)) for i in range(n)]
    c = sum(Fr(1, 2) * X[i] * Wm[i][j] * X[j] for i in range(n) for j in range(n))
    if obj.mus is not None:
        for m_, Q, qq, cc in zip(obj.mus, obj.Qs, obj.qs, obj.cs, strict=True):
            m_, Q, qq = Fr(float(m_)), [q(r) for r in Q], q(qq)
            for i in range(n):
                for j in range(n):
                    H[i][j] += 2 * m_ * Q[i][j]
                f[i] += m_ * qq[i]
            c += m_ * Fr(float(cc))
    for rows, rhs, mult in ((G, h, np.maximum(lam, 0.0)), (A, b, nu)):
        for row, hi, li in zip(rows, rhs, mult, strict=True):
            li = Fr(float(li))
            if li:
                row = q(row)
                for i in range(n):
                    f[i] += li * row[i]
                c -= li * Fr(float(hi))
    return exact_unconstrained_min(H, f, c)


def test_dual_bound_below_exact_next_to_far_rows():
    """:func:`~proxreg.engine.oracle.dual_bound` (the cut loop's bound) at a QP's answer:
    a metric (sometimes with a reverse ball's term) and six rows, all near a centre at +1e3 or
    +1e6, the point 1e-3 or 1 from it. Every bound is at most the exact dual function; the
    margin before (``1e-13 |λᵀ(Gy - h)|``, nothing for ``r``) is above it on some (mutation)."""
    from proxreg.backends import get_backend

    rng = np.random.default_rng(1)
    qp = get_backend("daqp")
    seen = old_over = 0
    for trial in range(120):
        n = int(rng.integers(2, 5))
        c = np.full(n, (1e3, 1e6)[trial % 2]) + rng.standard_normal(n)
        M = rng.standard_normal((n, n))
        W = M @ M.T + 0.1 * np.eye(n)
        x = c + rng.standard_normal(n) * (1e-3, 1.0)[trial % 4 // 2]
        G = rng.standard_normal((6, n))
        h = G @ c + rng.uniform(0.0, 1.0, 6)
        if trial % 3:
            obj = O.Objective(W, x)
        else:  # minus a multiple of a ball's g(y) = |y - c|² - 1/2 (H stays definite)
            mu = np.array([-0.3 * float(np.linalg.eigvalsh(W)[0])])
            obj = O.Objective(W, x, stack=(mu, np.eye(n)[None], -2.0 * c[None],
                                           np.array([float(c @ c) - 0.5])))
        A0, b0 = np.zeros((0, n)), np.zeros(0)
        sol = qp.solve(obj.H, obj.f, G, h, A0, b0)
        if sol.y is None:
            continue
        lam = np.asarray(sol.lam)
        exact = _exact_objective_dual(obj, G, h, A0, b0, lam, b0)
        got = O.dual_bound(obj, G, h, A0, b0, lam, b0, sol.y)
        assert got <= exact, (trial, got, float(exact))
        seen += 1
        la = np.maximum(lam, 0.0)
        v0, scale, g0 = obj.value_scale_grad(sol.y)
        t1 = float(la @ (G @ sol.y - h))
        r = g0 + G.T @ la
        corr = 0.5 * float(r @ obj.Hinv @ r)
        old_over += v0 + t1 - corr - 1e-13 * (scale + abs(t1)) - obj.err * abs(corr) > exact
    assert seen >= 100
    assert old_over >= 3
