"""General engine: the in-place node kernel of pieces with a polyhedral core.

A box minus ellipsoids (ties, clusters around the point, the point enclosed) has a polyhedral
core: each Lagrangian of a node is one QP and its dual bound, evaluated in place (Cholesky
factor, the QP in the node's rotated frame) instead of through the cut loop with an
eigendecomposition. These tests hold the new kernel against

* the reference path (the cut loop, ``reverse.DIRECT = False``) on the Lagrangians and
  relaxations that real searches ask for: the same bound to rounding, the same "no bound";
* an independent evaluation of weak duality: at points sampled in each node's relaxation, the
  Lagrangian (written out here from the set's own quadratics and the slab products of the node's
  box) is never below the bound the kernel claims;
* SCIP and the reference path on whole projections, a backend that injects faults, and the
  nodes a child starts from its parent's multipliers (no plain QP).
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

import proxreg as pr
from proxreg.engine import reverse as R

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
sys.path.insert(0, os.path.dirname(__file__))

from families import ellipsoid_cluster, ellipsoid_ties, enclosing_ellipsoids  # noqa: E402
from oracle import member_violation, random_spd, scip_project  # noqa: E402


def _instances(seed: int, count: int):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        n = (2, 3, 4)[i % 3]
        kind = i % 3
        if kind == 0:
            out.append(ellipsoid_ties(rng, n))
        elif kind == 1:
            out.append(ellipsoid_cluster(rng, n, int(rng.integers(5, 9))))
        else:
            out.append(enclosing_ellipsoids(rng, n, int(rng.integers(5, 9))))
    return out


def _capture(monkeypatch, K, x, metric=None, keep=40, seed=0):
    """Run a projection; return a sample of the Lagrangians it asked for (with their context)."""
    rng = np.random.default_rng(seed)
    calls = []
    orig = R.ReverseBounds.lagrangian

    def spy(self, k, Gx, hx, mu, limit, frame=None, fac=None):
        if len(calls) < keep and rng.random() < 0.3:
            calls.append((self, k, Gx.copy(), hx.copy(), np.array(mu, dtype=float), limit,
                          frame))
        return orig(self, k, Gx, hx, mu, limit, frame, fac)

    monkeypatch.setattr(R.ReverseBounds, "lagrangian", spy)
    r = pr.project(K, x, metric=metric)
    monkeypatch.setattr(R.ReverseBounds, "lagrangian", orig)
    return r, calls


def _lagrangian_value(bounds, k, Y, mu, beta, frame):
    """``½(y-x)ᵀW(y-x) - Σ μ_j g_j(y) - β Σ_{i∈N} (r_iᵀy - lo_i)(hi_i - r_iᵀy)`` at rows of Y.

    Written from the piece's reverse constraints (``rc.value``) and the node's box, not from
    the kernel's data.
    """
    piece = bounds.pieces[k]
    m = bounds.metric
    D = Y - m.x
    val = 0.5 * np.einsum("pi,ij,pj->p", D, m.W, D)
    for j, rc in enumerate(piece.reverse):
        if mu[j] != 0:
            val -= mu[j] * rc.value(Y)
    if beta > 0:
        Rm, lo, hi, axes = frame
        U = Y @ Rm
        for i in np.flatnonzero(axes):
            val -= beta * (U[:, i] - lo[i]) * (hi[i] - U[:, i])
    return val


def _node_points(bounds, k, Gx, hx, frame, y0, rng, count=4000):
    """Points of a node's relaxation: sampled in its box, and near the kernel's minimiser."""
    piece = bounds.pieces[k]
    G, h = np.vstack([piece.G, Gx]), np.concatenate([piece.h, hx])
    n = bounds.n
    if frame is not None:
        Rm, lo, hi, _ = frame
        U = rng.uniform(lo, hi, size=(count, n))
        Y = U @ Rm.T
    else:
        lo, hi = piece.bounding_box()
        Y = rng.uniform(lo, hi, size=(count, n))
    if y0 is not None:
        scale = 1e-3 * (1.0 + float(np.abs(y0).max()))
        Y = np.vstack([Y, y0 + rng.normal(size=(count, n)) * scale, y0[None]])
    ok = np.all(Y @ G.T - h <= 1e-12 * (1.0 + np.abs(h)), axis=1)
    return Y[ok]


@pytest.mark.parametrize("seed", [7101, 7102, 7103])
def test_kernel_matches_the_cut_loop_and_its_bounds_hold(monkeypatch, seed):
    rng = np.random.default_rng(seed + 1)
    checked = sampled = 0
    for K, x in _instances(seed, 6):
        _, calls = _capture(monkeypatch, K, x, seed=seed)
        for bounds, k, Gx, hx, mu, limit, frame in calls:
            assert not bounds.pieces[k].curved
            ref = bounds._lagrangian_generic(k, Gx, hx, mu, limit, frame)
            out = bounds._lagrangian_direct(k, Gx, hx, mu, limit, frame)
            beta = bounds.last_beta
            assert (ref is None) == (out is None), (seed, ref, out)
            if out is None:
                continue
            if ref[1] is None or out[1] is None:  # an infeasible relaxation
                assert ref[0] == out[0] == math.inf
                continue
            checked += 1
            assert abs(out[0] - ref[0]) <= 1e-9 * (1.0 + abs(ref[0])), (seed, out[0], ref[0])
            assert np.allclose(out[2], bounds.values(k, out[1]), rtol=1e-12, atol=1e-14)
            # weak duality, evaluated independently at points of the node's relaxation
            Y = _node_points(bounds, k, Gx, hx, frame, out[1], rng)
            sampled += len(Y)
            if len(Y):
                vals = _lagrangian_value(bounds, k, Y, mu, beta, frame)
                assert vals.min() >= out[0] - 1e-9 * (1.0 + abs(out[0])), (seed, vals.min(),
                                                                          out[0])
    assert checked >= 20 and sampled >= 1000, (checked, sampled)


@pytest.mark.parametrize("seed", [7111, 7112])
def test_relaxation_matches_the_cut_loop(monkeypatch, seed):
    rng = np.random.default_rng(seed)
    calls = []
    orig = R.ReverseBounds.relaxation

    def spy(self, k, Gx, hx, limit):
        if len(calls) < 60 and rng.random() < 0.6:
            calls.append((self, k, Gx.copy(), hx.copy(), limit))
        return orig(self, k, Gx, hx, limit)

    from proxreg.engine import search as S

    monkeypatch.setattr(S, "WARM_CHILD", False)  # (every node's relaxation, not only some)
    monkeypatch.setattr(R.ReverseBounds, "relaxation", spy)
    for K, x in _instances(seed, 9):
        pr.project(K, x)
    monkeypatch.setattr(R.ReverseBounds, "relaxation", orig)
    assert len(calls) >= 20
    for bounds, k, Gx, hx, limit in calls:
        res, vals = bounds.relaxation(k, Gx, hx, limit)
        ref = bounds.convex.solve(k, Gx, hx, limit=limit)
        assert res.status == ref.status
        if ref.status != "ok":
            continue
        assert res.exact and ref.exact
        assert abs(res.bound - ref.bound) <= 1e-12 * (1.0 + abs(ref.bound))
        assert np.array_equal(res.y, ref.y)
        assert np.array_equal(vals, bounds.values(k, res.y))


def _cases():
    rng = np.random.default_rng(7120)
    out = [(*_instances(7121, 6)[i], None) for i in range(6)]
    for n in (2, 3):
        K, x = ellipsoid_cluster(rng, n, 5)
        out.append((K, x, random_spd(rng, n, 0.5, 2.0)))
    return out


@pytest.mark.parametrize("case", range(8))
def test_projections_agree_with_the_reference_path_and_scip(monkeypatch, case):
    K, x, W = _cases()[case]
    r = pr.project(K, x, metric=W)
    monkeypatch.setattr(R, "DIRECT", False)
    r0 = pr.project(K, x, metric=W)
    assert r.status is pr.Status.OPTIMAL and r0.status is pr.Status.OPTIMAL
    assert abs(r.distance - r0.distance) <= 1e-7 * r0.distance + 1e-12
    assert member_violation(K, r.x[None])[0] <= 1e-9
    if case in (0, 3, 6):  # SCIP on the 2-D ones (a second or so each)
        _, d, st = scip_project(K, np.asarray(x, dtype=float), metric=W, time_limit=10,
                                gap=1e-9)
        if st in ("optimal", "gaplimit"):
            assert abs(r.distance - d) <= 1e-6 * (1.0 + d), (r.distance, d)
            assert r.lower_bound <= d * (1.0 + 1e-7) + 1e-12


def test_children_from_their_parents_multipliers_change_no_answer(monkeypatch):
    """With and without the children's warm start (no plain QP): the same answers."""
    from proxreg.engine import search as S

    for K, x in _instances(7131, 6):
        r = pr.project(K, x)
        monkeypatch.setattr(S, "WARM_CHILD", False)
        r0 = pr.project(K, x)
        monkeypatch.setattr(S, "WARM_CHILD", True)
        assert r.status is pr.Status.OPTIMAL and r0.status is pr.Status.OPTIMAL
        assert abs(r.distance - r0.distance) <= 1e-7 * r0.distance + 1e-12


def test_faulty_backend_never_gives_a_false_certificate():
    """A backend that fails, lies or says "infeasible" on 20 % of its calls: honest answers."""
    from fault_backend import install

    cases = _instances(7141, 3)
    refs = [pr.project(K, x).distance for K, x in cases]
    fb = install(np.random.default_rng(7141), rate=0.2,
                 kinds=("raise", "nan", "multipliers", "point", "infeasible"))
    for run in range(24):
        fb.reset(np.random.default_rng(7141 + run))
        K, x = cases[run % len(cases)]
        d_ref = refs[run % len(cases)]
        r = pr.project(K, x, backend="faulty", time_limit=20)
        assert r.lower_bound <= d_ref * (1.0 + 1e-8) + 1e-9, (run, r.lower_bound, d_ref)
        if r.status is pr.Status.OPTIMAL:
            assert abs(r.distance - d_ref) <= 1e-6 * d_ref + 1e-9, (run, r.distance, d_ref)
        if np.all(np.isfinite(r.x)):
            assert member_violation(K, r.x[None])[0] <= 1.01e-9
        assert r.status is not pr.Status.EMPTY
    assert fb.injected > 50
