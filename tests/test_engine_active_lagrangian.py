"""The Lagrangian bound over every box hole (``active_set._lag_bound``), against exact oracles.

A box minus more axis-aligned boxes that matter than one dynamic programme takes is searched by
a branch and bound over boxes; each node is bounded first by the Lagrangian relaxation of
"leave every hole" (multipliers by subgradient steps, the bound evaluated exactly at them).
Oracles: the dynamic programme over *all* the holes at once (exact, exponential: 15-18 holes),
the weak-duality inequality itself at random multipliers, and the search without the bound.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import proxreg as pr
from proxreg.engine import active_set as AS
from proxreg.engine.tree import compile_set

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import families  # noqa: E402


def fresh(K):
    for k in ("_active_compiled", "_frame_cache", "_active_metric"):
        K.__dict__.pop(k, None)
    return K


def box_minus_boxes(rng, n, m, grid=False, s=1.0, t=0.0, spread=0.2):
    """``[-1, 1]^n`` (a coordinate possibly unbounded) minus ``m`` boxes, most around 0."""
    lo0, hi0 = -np.ones(n), np.ones(n)
    if rng.uniform() < 0.3:
        lo0[int(rng.integers(n))] = -np.inf
    if rng.uniform() < 0.3:
        hi0[int(rng.integers(n))] = np.inf
    K = pr.Box(lo0 * s + t, hi0 * s + t)
    for _ in range(m):
        c = rng.uniform(-0.3, 0.3, n) if rng.uniform() < spread else np.zeros(n)
        lo, hi = c - rng.uniform(0.05, 0.8, n), c + rng.uniform(0.05, 0.8, n)
        if grid:  # shared faces and ties
            lo, hi = np.round(lo * 8) / 8, np.round(hi * 8) / 8
            hi = np.maximum(hi, lo + 0.125)
        K = K - pr.Box(lo * s + t, hi * s + t)
    x = rng.normal(size=n) * (0.02 if rng.uniform() < 1 - spread else 0.8)
    if grid and rng.uniform() < 0.5:
        x = np.round(x * 8) / 8
    return K, x * s + t


def exact(K, x):
    """The programme over every hole at once: the exact squared distance (None: empty)."""
    form = AS._boxdp_form(compile_set(K).problem())
    res = AS._boxdp_solve(form, x, list(range(len(form[5]))))
    return None if res is None else math.sqrt(res[1])


@pytest.mark.parametrize("seed", range(4))
def test_many_holes_agree_with_the_programme_over_every_hole(seed, monkeypatch):
    calls = [0]
    inner = AS._lag_bound

    def counted(*a, **k):
        calls[0] += 1
        return inner(*a, **k)

    monkeypatch.setattr(AS, "_lag_bound", counted)
    rng = np.random.default_rng([seed, 6601])
    used = 0
    for case in range(6):
        s, t = [(1.0, 0.0), (1e3, 0.0), (1e-3, 0.0), (1.0, 1e3)][case % 4]
        K, x = box_minus_boxes(rng, int(rng.integers(3, 6)), int(rng.integers(15, 17)),
                               grid=case % 3 == 0, s=s, t=t, spread=0.05)
        d = exact(K, x)
        c0 = calls[0]
        r = pr.project(fresh(K), x)
        used += calls[0] > c0
        if d is None:
            assert r.status is pr.Status.EMPTY
            continue
        assert r.status is pr.Status.OPTIMAL, (r.status, r.nodes)
        assert abs(r.distance - d) <= 1e-9 * (1 + d), (r.distance, d)
        assert r.lower_bound <= d * (1 + 1e-12) + 1e-15
        assert K.contains(r.x)
    assert used >= 2  # the bound ran on this seed's draws


@pytest.mark.parametrize("seed", range(4))
def test_the_bound_is_weak_duality_at_any_multipliers(seed, monkeypatch):
    # at random μ >= 0 and a random sub-box Q, one evaluation (no step) never exceeds the exact
    # distance over Q minus the holes
    monkeypatch.setattr(AS, "_LAG_ITERS", 1)
    rng = np.random.default_rng([seed, 6602])
    for _ in range(20):
        n, m = int(rng.integers(2, 6)), int(rng.integers(3, 12))
        K, x = box_minus_boxes(rng, n, m, grid=bool(rng.integers(2)))
        pb = compile_set(fresh(K)).problem()
        form = AS._boxdp_form(pb)
        br = AS._boxdp_branching(pb, form)
        if br["lag"] is None:
            continue
        lo, hi = form[0], form[1]
        a, b = np.maximum(lo, -1.0), np.minimum(hi, 1.0)
        u, v = np.sort(rng.uniform(a, b, (2, n)), axis=0)
        qlo = np.where(rng.uniform(size=n) < 0.5, lo, u)
        qhi = np.where(rng.uniform(size=n) < 0.5, hi, v)
        br["mu"][:] = rng.exponential(rng.uniform(0.01, 1.0), br["mu"].size)
        bound, y = AS._lag_bound(br, x, qlo, qhi, math.inf)
        res = AS._boxdp_solve((qlo, qhi) + form[2:], x, list(range(len(form[5]))))
        if res is None:
            continue  # Q has no member point: any bound holds
        assert bound <= res[1] * (1 + 1e-12) + 1e-300, (bound, res[1])
        if y is not None:  # a point said to leave every hole meeting Q does
            assert np.all(y >= qlo) and np.all(y <= qhi)
            L, H = br["lag"]
            meets = np.all((L < qhi) & (H > qlo), axis=1)
            inside = np.all((y > L) & (y < H), axis=1)
            assert not np.any(inside & meets)
        fresh(K)


def test_holes_that_can_count_twice_get_no_lagrangian():
    n = 2
    flat = pr.Box(-np.ones(n), np.ones(n)) - pr.Box([0.0, -0.5], [0.0, 0.5])  # L == H in x
    pb = compile_set(fresh(flat)).problem()
    form = AS._boxdp_form(pb)
    assert form is not None and AS._boxdp_branching(pb, form)["lag"] is None
    fresh(flat)


@pytest.mark.parametrize("n,m,seed", [(10, 60, 2), (20, 30, 1)])
def test_sixty_holes_in_10d_and_thirty_in_20d_are_certified(n, m, seed, monkeypatch):
    # the point inside every hole (mixed5's kind): was a 5 s limit (or 0.7-3.3 s) without it
    rng = np.random.default_rng([seed, n, m, 5])
    K, _ = families.remove_boxes(pr.Box(-np.ones(n), np.ones(n)), rng, m, 0.15, (0.2, 0.6))
    x = rng.normal(size=n) * 0.01
    r = pr.project(fresh(K), x)  # default options
    assert r.status is pr.Status.OPTIMAL, (r.status, r.nodes)
    assert K.contains(r.x)
    monkeypatch.setattr(AS, "_lag_holes", lambda pb, form: None)
    b = pr.project(fresh(K), x, time_limit=None, max_nodes=100_000)
    fresh(K)
    assert b.status is pr.Status.OPTIMAL
    assert abs(r.distance - b.distance) <= 1e-9 * (1 + b.distance), (r.distance, b.distance)
    assert r.lower_bound <= b.distance * (1 + 1e-12)
