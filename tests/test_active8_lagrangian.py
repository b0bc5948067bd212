"""A box minus many axis-aligned boxes: Lagrangian bounds of the children before they are queued.

The branch and bound over boxes (``_run_mixed``) bounds each node by a Lagrangian of the
covering constraints ("each hole is left along some coordinate"); its children are bounded at
the parent's best multipliers in one pass (``_lag_child``) and dropped or queued behind that
bound, and each child starts its own steps from the parent's multipliers. Checked here: both
bounds never exceed the exact minimum (the box programme over every hole, exhaustive over the
coordinates' candidates), on random boxes and sub-boxes; the searches against SCIP and against
the exhaustive programme; overlapping 20-D holes answered with every hole left.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from oracle import fresh_set as fresh
from oracle import grid_brute_force, is_member

import proxreg as pr
from proxreg.engine import active_set as AS
from proxreg.engine.tree import compile_set

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import families  # noqa: E402


def form_of(K):
    pb = compile_set(fresh(K)).problem()
    f = AS._boxdp_form(pb)
    assert f is not None
    return pb, AS._boxdp_branching(pb, f)


def exact(form, x, qlo, qhi):
    """``min ‖y - x‖²`` over ``[qlo, qhi]`` minus every hole (the programme, exhaustive)."""
    lo, hi, col, up, t, holes = form["dp"]
    res = AS._boxdp_solve((qlo, qhi, col, up, t, holes), x, list(range(len(holes))))
    return np.inf if res is None else res[1]


def random_case(rng, n, m):
    K, obs = families.remove_boxes(pr.Box(-np.ones(n), np.ones(n)), rng, m, 0.3, (0.2, 0.6))
    return K, rng.normal(size=n) * 0.1


def sub_box(rng, lo, hi, form):
    """A box inside ``[lo, hi]`` whose faces are holes' faces (as the search's children are)."""
    L, H = form["lag"]
    qlo, qhi = lo.copy(), hi.copy()
    for _ in range(int(rng.integers(1, 4))):
        j = int(rng.integers(lo.size))
        h = int(rng.integers(L.shape[0]))
        if rng.integers(2) and np.isfinite(L[h, j]):
            qhi[j] = min(qhi[j], L[h, j])
        elif np.isfinite(H[h, j]):
            qlo[j] = max(qlo[j], H[h, j])
    return qlo, qhi


def test_lagrangian_bounds_never_exceed_the_exact_minimum():
    rng = np.random.default_rng(8101)
    checked = tight = 0
    for _ in range(40):
        n = int(rng.integers(2, 6))
        m = int(rng.integers(4, 11))
        K, x = random_case(rng, n, m)
        pb, form = form_of(K)
        lo, hi = form["dp"][0], form["dp"][1]
        opt = exact(form, x, lo, hi)
        if not np.isfinite(opt):
            continue
        mu = np.zeros(len(form["dp"][5]))
        lq, yq, st = AS._lag_bound(form, x, lo, hi, opt, mu, keep=True)
        assert lq <= opt * (1 + 1e-12) + 1e-15
        if yq is not None:  # the candidate leaves every hole of Q: a member point
            assert pb.evaluate(pb.violations(yq[None]))[0] <= 0.0
            assert np.sum((yq - x) ** 2) >= opt * (1 - 1e-12)
        if st is None:
            continue
        for _ in range(8):
            qlo, qhi = sub_box(rng, lo, hi, form)
            if np.any(qlo > qhi):
                continue
            e = exact(form, x, qlo, qhi)
            c = AS._lag_child(form, st, x, qlo, qhi)
            assert c <= e * (1 + 1e-12) + 1e-15 or not np.isfinite(e) and np.isfinite(c)
            checked += 1
            tight += np.isfinite(e) and c >= 0.9 * e
        assert np.all(mu >= 0.0)
    assert checked >= 150 and tight >= 10


def test_child_bound_is_the_parents_at_the_same_box():
    """At the parent's own box, one pass at its best multipliers gives its best bound."""
    rng = np.random.default_rng(8102)
    for _ in range(10):
        K, x = random_case(rng, 4, 8)
        pb, form = form_of(K)
        lo, hi = form["dp"][0], form["dp"][1]
        opt = exact(form, x, lo, hi)
        if not np.isfinite(opt):
            continue
        lq, _, st = AS._lag_bound(form, x, lo, hi, opt, np.zeros(8), keep=True)
        if st is not None:
            assert abs(AS._lag_child(form, st, x, lo, hi) - lq) <= 1e-12 * (1 + lq)


def overlapping(n, m, s):
    rng = np.random.default_rng([s, n, m, 5])
    K, obs = families.remove_boxes(pr.Box(-np.ones(n), np.ones(n)), rng, m, 0.15, (0.2, 0.6))
    return K, obs, rng.normal(size=n) * 0.01


@pytest.mark.parametrize("n,m,s", [(3, 16, 2), (3, 20, 0), (3, 24, 1), (3, 30, 3)])
def test_overlapping_holes_vs_grid(n, m, s):
    """The point inside every hole (more holes than one programme takes) against the product
    grid of every face (an exhaustive oracle)."""
    K, obs, x = overlapping(n, m, s)
    assert all(np.all(o.lo < x) and np.all(x < o.hi) for o in obs)
    r = pr.project(K, x)
    d = grid_brute_force(K, pr.Box(-np.ones(n), np.ones(n)), obs, x)
    assert r.status == pr.Status.OPTIMAL
    assert abs(r.distance - d) <= 1e-9 * (1 + d)
    assert is_member(K, r.x[None])[0]


@pytest.mark.parametrize("n,m,s", [(8, 30, 2), (12, 40, 0)])
def test_overlapping_holes_same_answer_without_child_bounds(n, m, s, monkeypatch):
    """Beyond the oracles' reach (SCIP: > 60 s at 8-D): the search without the children's
    bounds and parent multipliers (the previous one) certifies the same distance."""
    K, obs, x = overlapping(n, m, s)
    r = pr.project(K, x)
    monkeypatch.setattr(AS, "_LAG_CHILD", False)
    monkeypatch.setattr(AS, "_LAG_NODE_MU", False)
    r0 = pr.project(fresh(K), x)
    assert r.status == r0.status == pr.Status.OPTIMAL
    assert abs(r.distance - r0.distance) <= 1e-9 * r0.distance
    assert all(np.any(r.x <= o.lo) or np.any(r.x >= o.hi) for o in obs)
    assert r.nodes < r0.nodes


def test_overlapping_20d_every_hole_left():
    K, obs, x = overlapping(20, 60, 0)
    r = pr.project(K, x, time_limit=60)
    assert r.status == pr.Status.OPTIMAL
    y = r.x
    assert all(np.any(y <= o.lo) or np.any(y >= o.hi) for o in obs)
    assert is_member(K, y[None])[0]
    assert r.nodes <= 400  # 403 before the children's Lagrangian bounds


def test_penalty_prefix_sums_match_the_definition():
    """``Σ_h μ_h e_hj(v)`` by sorted prefix sums equals the sum over holes, ties and missing
    faces included (holes sharing faces, faces at ``±inf``)."""
    rng = np.random.default_rng(8103)
    for _ in range(30):
        n = int(rng.integers(1, 6))
        k = int(rng.integers(1, 12))
        grid = np.round(rng.uniform(-1, 1, 7), 2)  # few values: many ties
        L = rng.choice(grid, (k, n)) - 1.0
        H = L + rng.choice([0.5, 1.0, 2.0], (k, n))
        L[rng.random((k, n)) < 0.2] = -np.inf
        H[rng.random((k, n)) < 0.2] = np.inf
        form = {"lag": (L, H)}
        data = AS._lag_data(form)
        mu = rng.random(k) * rng.choice([0.0, 1.0], k)
        pen = AS._lag_pen(mu, data)
        V, fin = data[0], data[1]
        ref = np.zeros_like(V)
        for c in range(V.shape[0]):
            for j in range(n):
                if fin[c, j]:
                    ref[c, j] = sum(mu[h] for h in range(k)
                                    if V[c, j] <= L[h, j] or V[c, j] >= H[h, j])
        assert np.allclose(pen[fin], ref[fin], rtol=1e-12, atol=1e-15)
