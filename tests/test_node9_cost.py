"""General engine: the cost of a node, without changing a single number of the search.

What changed and what these tests hold it to:

* a Lagrangian's factored Hessian (``H(μ)``, in a rotated frame ``Hu`` with its slab
  multiplier ``β``, the Cholesky factor's inverse and the condition bound) depends only on the
  piece, the frame and ``μ``; the best one of a node's ascent is handed to its children, whose
  first Lagrangian is taken at that same ``μ``. Checked: every Lagrangian that used a handed
  factor gives, bit for bit, the bound, point and values of the same call computed afresh; a
  factor made for another ``μ`` (or piece) is never used; whole searches give the same nodes,
  QPs, distances and bounds with and without the hand-over, and SCIP's distance.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

import proxreg as pr
from proxreg.engine import reverse as R

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
sys.path.insert(0, os.path.dirname(__file__))

from families import enclosing_ellipsoids  # noqa: E402
from oracle import (  # noqa: E402
    exact_unconstrained_min,
    polytope_minus_ellipsoids,
    random_spd,
    scip_project,
)


def _cases(seed: int):
    """Clusters of ellipsoids (rotated frames), balls in a metric and polytopes minus
    ellipsoids (unrotated nodes), at fresh seeds."""
    rng = np.random.default_rng(seed)
    out = []
    for n, k in ((2, 6), (3, 8), (4, 6), (5, 6)):
        K, x = enclosing_ellipsoids(rng, n, k)
        out.append((K, x, None))
    for n in (2, 3):
        K, x = enclosing_ellipsoids(rng, n, 7, balls=True)
        out.append((K, x, random_spd(rng, n, 0.5, 2.0)))
    for n in (2, 3):
        out.append((polytope_minus_ellipsoids(rng, n, 4), rng.uniform(-0.5, 0.5, n), None))
    return out


def _same(a, b) -> bool:
    """Bit-equal Lagrangian outputs (``None``, or ``(bound, y, values)``)."""
    if a is None or b is None:
        return a is None and b is None
    if a[0] != b[0] and not (np.isnan(a[0]) and np.isnan(b[0])):
        return False
    for u, v in zip(a[1:], b[1:], strict=True):
        if (u is None) != (v is None):
            return False
        if u is not None and not np.array_equal(u, v):
            return False
    return True


@pytest.mark.parametrize("seed", [90101, 90102])
def test_handed_factor_gives_the_fresh_lagrangian_bit_for_bit(monkeypatch, seed):
    used = {"frame": 0, "plain": 0}
    bad = []

    def check(name, orig):
        def wrapped(self, k, Gx, hx, mu, limit, frame=None, fac=None):
            out = orig(self, k, Gx, hx, mu, limit, frame, fac)
            if fac is None or self.last_fac is not fac:
                return out  # computed afresh (no factor, or one for another μ)
            state = (self.last_fac, self.last_beta)
            fresh = orig(self, k, Gx, hx, mu, limit, frame, None)
            if not (_same(out, fresh) and self.last_beta == state[1]):
                bad.append((name, k, mu))
            self.last_fac, self.last_beta = state
            used[name] += 1
            return out
        return wrapped

    frame_orig = R.ReverseBounds._lagrangian_frame
    direct_orig = R.ReverseBounds._lagrangian_direct
    monkeypatch.setattr(R.ReverseBounds, "_lagrangian_frame", check("frame", frame_orig))

    def direct(self, k, Gx, hx, mu, limit, frame=None, fac=None):
        if frame is not None:
            return self._lagrangian_frame(k, Gx, hx, mu, limit, frame, fac)
        return check("plain", direct_orig)(self, k, Gx, hx, mu, limit, None, fac)

    monkeypatch.setattr(R.ReverseBounds, "_lagrangian_direct", direct)
    for K, x, W in _cases(seed):
        r = pr.project(K, x, metric=W)
        assert r.status is pr.Status.OPTIMAL
    assert not bad
    assert used["frame"] > 20  # the hand-over was exercised


def test_unrotated_factor_reused_bit_for_bit():
    """Unrotated nodes (no frame): a call repeated with its own factor is the same call."""
    rng = np.random.default_rng(90104)
    calls = []
    orig = R.ReverseBounds._lagrangian_direct

    def rec(self, k, Gx, hx, mu, limit, frame=None, fac=None):
        out = orig(self, k, Gx, hx, mu, limit, frame, fac)
        if frame is None and out is not None and len(calls) < 30:
            calls.append((self, k, Gx, hx, np.array(mu), limit, self.last_fac, out))
        return out

    R.ReverseBounds._lagrangian_direct = rec
    try:
        for K, x, W in _cases(90104):
            pr.project(K, x, metric=W)
        for n in (2, 3):
            K = pr.Box(-2.0 * np.ones(n), 2.0 * np.ones(n))
            for _ in range(3):
                K = K - pr.Ball(rng.uniform(-0.5, 0.5, n), rng.uniform(0.4, 0.9))
            pr.project(K, rng.uniform(-0.5, 0.5, n), metric=random_spd(rng, n, 0.3, 3.0))
    finally:
        R.ReverseBounds._lagrangian_direct = orig
    assert len(calls) >= 5
    for self, k, Gx, hx, mu, limit, fac, out in calls:
        assert fac is not None and fac[1] is None
        again = orig(self, k, Gx, hx, mu, limit, None, fac)
        assert self.last_fac is fac  # used as it is
        assert _same(again, out)
        assert _same(orig(self, k, Gx, hx, mu, limit, None, None), out)
        assert self.last_fac is not fac  # (made afresh)


def test_a_factor_for_another_mu_is_not_used():
    rng = np.random.default_rng(90103)
    K, x = enclosing_ellipsoids(rng, 3, 8)
    calls = []
    orig = R.ReverseBounds._lagrangian_frame

    def rec(self, k, Gx, hx, mu, limit, frame, fac=None):
        out = orig(self, k, Gx, hx, mu, limit, frame, fac)
        if out is not None and len(calls) < 40:
            calls.append((self, k, Gx, hx, np.array(mu), limit, frame, self.last_fac))
        return out

    R.ReverseBounds._lagrangian_frame = rec
    try:
        pr.project(K, x)
    finally:
        R.ReverseBounds._lagrangian_frame = orig
    assert len(calls) >= 10
    checked = 0
    for (self, k, Gx, hx, mu, limit, frame, fac), other in zip(calls, calls[1:] + calls[:1],
                                                               strict=True):
        if np.array_equal(other[4], mu):
            continue
        # the factor of another μ, offered for this μ: the fresh Lagrangian of this μ
        got = orig(self, k, Gx, hx, mu, limit, frame, other[7])
        assert self.last_fac is not other[7]
        fresh = orig(self, k, Gx, hx, mu, limit, frame, None)
        assert _same(got, fresh)
        # and this μ's own factor, labelled as another piece's: not used either
        fake = (fac[0] + 1,) + fac[1:]
        assert _same(orig(self, k, Gx, hx, mu, limit, frame, fake), fresh)
        assert self.last_fac is not fake
        checked += 1
    assert checked >= 5


@pytest.mark.parametrize("seed", [90111, 90112])
def test_searches_are_the_same_without_the_hand_over(monkeypatch, seed):
    cases = _cases(seed)
    with_ = [pr.project(K, x, metric=W) for K, x, W in cases]
    lag = R.ReverseBounds.lagrangian

    def no_fac(self, k, Gx, hx, mu, limit, frame=None, fac=None):
        return lag(self, k, Gx, hx, mu, limit, frame, None)

    monkeypatch.setattr(R.ReverseBounds, "lagrangian", no_fac)
    without = [pr.project(K, x, metric=W) for K, x, W in cases]
    for a, b in zip(with_, without, strict=True):
        assert (a.status, a.nodes, a.qp_solves) == (b.status, b.nodes, b.qp_solves)
        assert a.distance == b.distance and a.lower_bound == b.lower_bound
        assert np.array_equal(a.x, b.x)


@pytest.mark.parametrize("seed", [90121])
def test_clusters_against_scip(seed):
    cases = _cases(seed)
    for K, x, W in cases[:3] + cases[4:5]:  # (2-4-D clusters, a metric: SCIP is quick there)
        r = pr.project(K, x, metric=W)
        _, ds, ss = scip_project(K, x, metric=W, time_limit=120.0, gap=1e-7)
        assert r.status is pr.Status.OPTIMAL and ss in ("optimal", "gaplimit")
        assert abs(r.distance - ds) <= 1e-6 * max(1.0, ds)
        assert r.lower_bound <= ds * (1 + 1e-6) + 1e-9


def _capture_splits(monkeypatch, cases):
    """Run projections; record each split bound with the Lagrangian problem it came from."""
    from proxreg.engine import search as S

    last = {}
    rec = []
    asc = R.ReverseBounds.ascent
    sb = R.ReverseBounds.split_bounds

    def ascent(self, k, Gx, hx, mu0, live, iters, limit, done, frame=None):
        out = asc(self, k, Gx, hx, mu0, live, iters, limit, done, frame)
        last.update(bounds=self, k=k, Gx=Gx, hx=hx, frame=frame, mu=out[1], q=out[0],
                    dual=self.node_best[1])
        return out

    def split(dual, a, beta):
        out = sb(dual, a, beta)
        if dual is last.get("dual"):
            rec.append((dict(last), a.copy(), float(beta), out))
        return out

    monkeypatch.setattr(R.ReverseBounds, "ascent", ascent)
    monkeypatch.setattr(R.ReverseBounds, "split_bounds", staticmethod(split))
    closed = []
    run = S.Search.run

    def run_(self):
        res = run(self)
        closed.append(self.split_closed)
        return res

    monkeypatch.setattr(S.Search, "run", run_)
    results = [pr.project(K, x, metric=W) for K, x, W in cases]
    return rec, results, closed


@pytest.mark.parametrize("seed", [90131, 90132])
def test_split_bounds_hold_for_each_half(monkeypatch, seed):
    """Each half's bound is at most the same Lagrangian minimised over the half (a QP):
    the parent's relaxation with the half's face added, at the parent's multipliers; and at
    least the parent's own bound (the face's multiplier may be zero)."""
    from proxreg.engine import search as S

    monkeypatch.setattr(S, "DUAL_BOX", False)  # (else the box is cut first: few halves close)
    rec, results, closed = _capture_splits(monkeypatch, _cases(seed))
    assert all(r.status is pr.Status.OPTIMAL for r in results)
    assert len(rec) >= 10 and sum(closed) > 0
    gained = 0
    for ctx, a, beta, out in rec[:200]:
        b, k, Gx, hx, frame, mu = (ctx[key] for key in ("bounds", "k", "Gx", "hx", "frame",
                                                        "mu"))
        for side, sgn in ((0, 1.0), (1, -1.0)):
            half = b.lagrangian(k, np.vstack([Gx, sgn * a[None, :]]),
                                np.concatenate([hx, [sgn * beta]]), mu, np.inf, frame)
            if half is None:
                continue
            tol = 1e-9 * (1.0 + abs(half[0]))
            assert out[side] <= half[0] + tol, (out[side], half[0])
            assert out[side] >= ctx["q"] - 1e-9 * (1.0 + abs(ctx["q"]))
            gained += out[side] > ctx["q"] + 1e-6 * (1.0 + abs(ctx["q"]))
    assert gained > 0  # the face of the half away from the QP point raises its bound


@pytest.mark.parametrize("seed", [90141, 90142])
def test_searches_agree_with_and_without_split_bounds_and_dual_boxes(monkeypatch, seed):
    from proxreg.engine import search as S

    cases = _cases(seed)
    on = [pr.project(K, x, metric=W) for K, x, W in cases]
    monkeypatch.setattr(S, "SPLIT_BOUNDS", False)
    monkeypatch.setattr(S, "DUAL_BOX", False)
    off = [pr.project(K, x, metric=W) for K, x, W in cases]
    for a, b in zip(on, off, strict=True):
        assert a.status is b.status is pr.Status.OPTIMAL
        assert abs(a.distance - b.distance) <= 1e-6 * max(1.0, b.distance)
        assert a.lower_bound <= a.distance and b.lower_bound <= b.distance
        assert a.lower_bound <= b.distance * (1 + 1e-9) and b.lower_bound <= a.distance * (1 + 1e-9)
    assert sum(a.nodes for a in on) < sum(b.nodes for b in off)


def _exact_dual(bounds, k, Gx, hx, neg, Qs, qs, cs, slab, lam, nu):
    """The dual function at ``(μ, λ, ν)`` in exact rational arithmetic (the floats as given).

    ``min_y ½(y-x)ᵀW(y-x) + Σ -μ_j g_j(y) + β Σ_i ((r_iᵀy)² - s_i r_iᵀy + p_i) + λᵀ(Gy - h) +
    νᵀ(Ay - b)``: one quadratic ``½yᵀHy + fᵀy + c``, minimised exactly (``c - ½fᵀH⁻¹f``).
    """
    from fractions import Fraction as Fr

    piece = bounds.pieces[k]
    x, W = bounds.metric.x, bounds.metric.W
    n = x.size
    G = np.vstack([piece.G, Gx])
    h = np.concatenate([piece.h, hx])
    A, b = piece.A, piece.b

    def q(v):
        return [Fr(float(t)) for t in np.ravel(v)]

    X = q(x)
    Wm = [q(W[i]) for i in range(n)]
    H = [[Wm[i][j] for j in range(n)] for i in range(n)]
    f = [-sum(Wm[i][j] * X[j] for j in range(n)) for i in range(n)]
    c = sum(Fr(1, 2) * X[i] * Wm[i][j] * X[j] for i in range(n) for j in range(n))
    for m_, Q, qq, cc in zip(neg, Qs, qs, cs, strict=True):
        m_, Q, qq = Fr(float(m_)), [q(r) for r in Q], q(qq)
        for i in range(n):
            for j in range(n):
                H[i][j] += 2 * m_ * Q[i][j]
            f[i] += m_ * qq[i]
        c += m_ * Fr(float(cc))
    if slab is not None:
        bb, Rn, s_, p_ = slab
        bb = Fr(float(bb))
        for col in range(Rn.shape[1]):
            r, si, pi = q(Rn[:, col]), Fr(float(s_[col])), Fr(float(p_[col]))
            for i in range(n):
                for j in range(n):
                    H[i][j] += 2 * bb * r[i] * r[j]
                f[i] -= bb * si * r[i]
            c += bb * pi
    lam = np.maximum(lam, 0.0)
    for row, hi, li in zip(G, h, lam, strict=True):
        li = Fr(float(li))
        if li:
            row = q(row)
            for i in range(n):
                f[i] += li * row[i]
            c -= li * Fr(float(hi))
    for row, bi, ni in zip(A, b, nu, strict=True):
        ni, row = Fr(float(ni)), q(row)
        for i in range(n):
            f[i] += ni * row[i]
        c -= ni * Fr(float(bi))
    return exact_unconstrained_min(H, f, c)


def _eccentric(seed: int):
    """A box minus rotated ellipsoids around the point, semi-axes 1e-2 … 1.2 (the first one,
    centred at the point, 0.3 … 1)."""
    rng = np.random.default_rng(seed)
    n = 2 + seed % 2
    x = rng.uniform(-0.3, 0.3, n)
    K = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    for i in range(6):
        R_, _ = np.linalg.qr(rng.standard_normal((n, n)))
        ax = rng.uniform(0.3, 1.0, n) if i == 0 else 10.0 ** rng.uniform(-2.0, 0.1, n)
        u = rng.standard_normal(n)
        c = x + (0.0 if i == 0 else rng.uniform(0.1, 0.5)) * u / np.linalg.norm(u)
        K = K - pr.Ellipsoid(c, R_ @ np.diag(1 / ax**2) @ R_.T)
    return K, x


@pytest.mark.parametrize("seed", [90151, 90167])
def test_lagrangian_bounds_below_the_exact_dual_function(monkeypatch, seed):
    """Every direct Lagrangian bound is at most the dual function at the same multipliers
    evaluated in exact rational arithmetic: the rounding margins hold, for clusters, rotated
    eccentric holes (semi-axes 1e-2 … 1.2) and both moved to ×1e3 + 1e3."""
    from families import transform

    rng = np.random.default_rng(seed)
    cases = [enclosing_ellipsoids(rng, 2, 6), enclosing_ellipsoids(rng, 3, 6),
             _eccentric(seed), _eccentric(seed + 1)]
    cases += [(transform(K, 1e3, 1e3), np.asarray(x) * 1e3 + 1e3) for K, x in cases]
    rec = []
    orig = R.ReverseBounds._polyhedral

    def spy(self, k, Gx, hx, neg, Qs, qs, cs, H, F, cond, slab, limit, err=None, qp=None):
        out = orig(self, k, Gx, hx, neg, Qs, qs, cs, H, F, cond, slab, limit, err, qp)
        if (isinstance(out, tuple) and out[1] is not None and self.last_dual is not None
                and len(rec) < per + 12):
            rec.append((self, k, Gx, hx, neg, Qs, qs, cs, slab, self.last_dual, out[0]))
        return out

    monkeypatch.setattr(R.ReverseBounds, "_polyhedral", spy)
    for i, (K, x) in enumerate(cases):
        per = 12 * i
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
    assert len(rec) >= 20
    for self, k, Gx, hx, neg, Qs, qs, cs, slab, dual, bound in rec:
        exact = _exact_dual(self, k, Gx, hx, neg, Qs, qs, cs, slab, dual[6], dual[7])
        assert bound <= exact, (bound, float(exact))


@pytest.mark.parametrize("seed", [90161, 90170])
def test_split_bounds_below_the_exact_dual_function_of_each_half(monkeypatch, seed):
    """Each half's bound is at most the half's dual function — the parent's Lagrangian with
    the half's face added at the multiplier the bound chose — in exact rational arithmetic."""
    from families import transform

    rng = np.random.default_rng(seed)
    cases = [enclosing_ellipsoids(rng, 2, 6), enclosing_ellipsoids(rng, 3, 6)]
    cases += [(transform(K, 1e3, 1e3), np.asarray(x) * 1e3 + 1e3) for K, x in cases]
    made = {}
    rec = []
    orig = R.ReverseBounds._polyhedral
    sb = R.ReverseBounds.split_bounds

    def spy(self, k, Gx, hx, neg, Qs, qs, cs, H, F, cond, slab, limit, err=None, qp=None):
        out = orig(self, k, Gx, hx, neg, Qs, qs, cs, H, F, cond, slab, limit, err, qp)
        if self.last_dual is not None:
            made[id(self.last_dual)] = (self, k, Gx, hx, neg, Qs, qs, cs, slab, self.last_dual)
        return out

    def split(dual, a, beta):
        out = sb(dual, a, beta)
        ctx = made.get(id(dual))
        if ctx is not None and ctx[-1] is dual and len(rec) < 40:
            rec.append((ctx, a.copy(), float(beta), out))
        return out

    monkeypatch.setattr(R.ReverseBounds, "_polyhedral", spy)
    monkeypatch.setattr(R.ReverseBounds, "split_bounds", staticmethod(split))
    for K, x in cases:
        assert pr.project(K, x).status is pr.Status.OPTIMAL
    assert len(rec) >= 20
    for (self, k, Gx, hx, neg, Qs, qs, cs, slab, dual), a, beta, out in rec:
        y0, z, F = dual[:3]
        w = F @ a
        for side, sgn in ((0, 1.0), (1, -1.0)):
            s_ = sgn * (float(a @ y0) - beta)
            num = s_ - sgn * float(z @ w)
            nu = num / float(w @ w) if num > 0 else 0.0
            exact = _exact_dual(self, k, np.vstack([Gx, sgn * a[None, :]]),
                                np.concatenate([hx, [sgn * beta]]), neg, Qs, qs, cs, slab,
                                np.concatenate([dual[6], [nu]]), dual[7])
            assert out[side] <= exact, (out[side], float(exact))


@pytest.mark.parametrize("seed", [90181, 90182])
def test_dual_box_cuts_off_only_parts_beyond_the_incumbent(monkeypatch, seed):
    """Each side a node's box loses to :meth:`dual_box` cuts off a part whose dual function
    (the node's best Lagrangian with that part's face, at the multiplier the bound chose),
    evaluated in exact rational arithmetic, is at least ``½ d²`` of the incumbent: no point of
    it is closer. Clusters in 2-D / 3-D, ×1 and ×1e3 + 1e3."""
    from fractions import Fraction as Fr

    from families import transform

    rng = np.random.default_rng(seed)
    cases = [enclosing_ellipsoids(rng, n, 7) for n in (2, 3, 3, 4)]
    cases += [(transform(K, 1e3, 1e3), np.asarray(x) * 1e3 + 1e3) for K, x in cases[:2]]
    made, rec = {}, []
    orig = R.ReverseBounds._polyhedral
    db = R.ReverseBounds.dual_box.__func__

    def spy(self, k, Gx, hx, neg, Qs, qs, cs, H, F, cond, slab, limit, err=None, qp=None):
        out = orig(self, k, Gx, hx, neg, Qs, qs, cs, H, F, cond, slab, limit, err, qp)
        if self.last_dual is not None:
            made[id(self.last_dual)] = (self, k, Gx, hx, neg, Qs, qs, cs, slab, self.last_dual)
        return out

    def box(cls, dual, A, lo, hi, limit):
        nlo, nhi = db(cls, dual, A, lo, hi, limit)
        ctx = made.get(id(dual))
        if ctx is not None and ctx[-1] is dual and nlo is not lo and len(rec) < 30:
            rec.append((ctx, A.copy(), lo.copy(), hi.copy(), nlo, nhi, limit))
        return nlo, nhi

    monkeypatch.setattr(R.ReverseBounds, "_polyhedral", spy)
    monkeypatch.setattr(R.ReverseBounds, "dual_box", classmethod(box))
    for K, x in cases:
        assert pr.project(K, x).status is pr.Status.OPTIMAL
    assert len(rec) >= 8
    moved = 0
    for (self, k, Gx, hx, neg, Qs, qs, cs, slab, dual), A, lo, hi, nlo, nhi, limit in rec:
        assert (nlo >= lo).all() and (nhi <= hi).all()
        y0, z, F = dual[:3]
        for i in range(A.shape[0]):
            for sgn, beta, old in ((-1.0, nhi[i], hi[i]), (1.0, nlo[i], lo[i])):
                if beta == old:
                    continue
                moved += 1
                a = A[i]
                w = F @ a
                s_ = sgn * (float(a @ y0) - beta)
                num = s_ - sgn * float(z @ w)
                nu = num / float(w @ w) if num > 0 else 0.0
                exact = _exact_dual(self, k, np.vstack([Gx, sgn * a[None, :]]),
                                    np.concatenate([hx, [sgn * beta]]), neg, Qs, qs, cs, slab,
                                    np.concatenate([dual[6], [nu]]), dual[7])
                assert exact >= Fr(limit) ** 2 / 2, (float(exact), 0.5 * limit**2)
    assert moved >= 10


def test_dual_box_leaves_a_box_it_cannot_shrink_as_it_is():
    """No side moves when the incumbent is no farther than the node's own bound allows
    (the same arrays come back), and a node wholly beyond the incumbent comes back empty."""
    n = 3
    F = np.eye(n)
    y0 = np.zeros(n)
    z = np.zeros(n)
    dual = (y0, z, F, 0.5, 1.0, 1e-14, None, None, 0.0, np.sqrt(n))  # ½d² >= 0.5 everywhere,
    # the minimiser at 0 (no rounding of r: ez = 0)
    A = np.eye(n)
    lo, hi = -np.ones(n), np.ones(n)
    assert R.ReverseBounds.dual_box(dual, A, lo, hi, 0.9)[0] is lo  # limit below the bound
    a, b = R.ReverseBounds.dual_box(dual, A, lo, hi, 1.0 + 1e-6)
    # ½|y|² + 0.5 reaches ½(1 + 1e-6)² at |y| ~ 1.4e-3: every side moves in to about there
    assert (a > lo).all() and (b < hi).all() and (a <= b).all()
    assert np.allclose(b, np.sqrt((1.0 + 1e-6) ** 2 - 1.0), rtol=1e-4)
    # a dual whose value at its minimiser is far above the limit: nothing to keep
    far = (y0, z, F, 10.0, 1.0, 1e-14, None, None, 0.0, np.sqrt(n))
    assert R.ReverseBounds.dual_box(far, A, lo, hi, 1.0)[0] is lo  # (its bound prunes it)
