"""A box minus many overlapping boxes: incumbents improved by a local search (``_cover_polish``).

The branch and bound over boxes (``_run_mixed``) offers points that leave every hole (the
Lagrangian's feasible iterates, its minimiser and the programme's answer moved out of their
holes); each is first improved by shrinking coordinates towards the point and by swapping one
coordinate's move for another's. Checked here: the polished point still leaves every hole, stays
in the box, is no farther, and no single coordinate can move closer (brute force over every
candidate value); the searches against the exhaustive grid of faces and against the search
without the polish (the previous one).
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


def holes_of(K):
    pb = compile_set(fresh(K)).problem()
    f = AS._boxdp_form(pb)
    form = AS._boxdp_branching(pb, f)
    assert form["lag"] is not None
    return f[0], f[1], form["lag"]


def leaves_all(L, H, y):
    return bool(np.all(np.any((y[None, :] <= L) | (y[None, :] >= H), axis=1)))


def random_member(rng, lo, hi, L, H):
    for _ in range(10000):
        y = rng.uniform(lo, hi)
        if rng.integers(2):  # or on faces, as the engine's points are
            j = int(rng.integers(lo.size))
            h = int(rng.integers(L.shape[0]))
            v = L[h, j] if rng.integers(2) else H[h, j]
            if np.isfinite(v) and lo[j] <= v <= hi[j]:
                y[j] = v
        if leaves_all(L, H, y):
            return y
    return None


@pytest.mark.parametrize("seed", range(8))
def test_polish_keeps_every_hole_left_and_is_locally_optimal(seed):
    rng = np.random.default_rng(9700 + seed)
    n = int(rng.integers(2, 7))
    m = int(rng.integers(4, 20))
    K, _ = families.remove_boxes(pr.Box(-np.ones(n), np.ones(n)), rng, m, 0.4, (0.1, 0.5))
    lo, hi, (L, H) = holes_of(K)
    for _ in range(10):
        x = rng.uniform(-0.8, 0.8, n)
        y0 = random_member(rng, lo, hi, L, H)
        if y0 is None:
            continue
        y = AS._cover_polish(L, H, x, y0, lo, hi)
        assert y is not None
        assert leaves_all(L, H, y)
        assert np.all(y >= lo) and np.all(y <= hi)
        assert is_member(K, y[None], 0.0)[0]
        assert np.sum((y - x) ** 2) <= np.sum((y0 - x) ** 2) * (1 + 1e-15)
        # no coordinate alone can move closer to x (every candidate value tried)
        for j in range(n):
            cands = np.concatenate([[np.clip(x[j], lo[j], hi[j])], L[:, j], H[:, j]])
            cands = cands[np.isfinite(cands) & (cands >= lo[j]) & (cands <= hi[j])]
            for v in cands:
                if (v - x[j]) ** 2 < (y[j] - x[j]) ** 2 * (1 - 1e-12):
                    z = y.copy()
                    z[j] = v
                    assert not leaves_all(L, H, z), (j, v)


def test_polish_refuses_a_point_in_a_hole():
    n = 3
    K = pr.Box(-np.ones(n), np.ones(n)) - pr.Box(-0.5 * np.ones(n), 0.5 * np.ones(n))
    lo, hi, (L, H) = holes_of(K)
    assert AS._cover_polish(L, H, np.zeros(n), np.full(n, 0.1), lo, hi) is None
    y = AS._cover_polish(L, H, np.zeros(n), np.array([0.9, -0.7, 0.6]), lo, hi)
    assert y is not None and np.sum(y * y) == pytest.approx(0.25)  # one face, the others back


def overlapping(n, m, s):
    rng = np.random.default_rng([s, n, m, 5])
    K, obs = families.remove_boxes(pr.Box(-np.ones(n), np.ones(n)), rng, m, 0.15, (0.2, 0.6))
    return K, obs, rng.normal(size=n) * 0.01


@pytest.mark.parametrize("n,m,s", [(3, 30, 7), (4, 12, 8), (3, 24, 9)])
def test_overlapping_holes_with_polish_vs_grid(n, m, s):
    K, obs, x = overlapping(n, m, s)
    r = pr.project(K, x)
    d = grid_brute_force(K, pr.Box(-np.ones(n), np.ones(n)), obs, x)
    assert r.status == pr.Status.OPTIMAL
    assert abs(r.distance - d) <= 1e-9 * (1 + d)
    assert is_member(K, r.x[None])[0]


@pytest.mark.parametrize("n,m,s", [(12, 40, 3), (20, 60, 0), (20, 60, 1)])
def test_overlapping_holes_same_answer_without_polish(n, m, s, monkeypatch):
    K, obs, x = overlapping(n, m, s)
    r = pr.project(K, x, time_limit=60)
    monkeypatch.setattr(AS, "_POLISH_ON", False)
    monkeypatch.setattr(AS, "_POLISH_LAG", False)
    r0 = pr.project(fresh(K), x, time_limit=60)
    assert r.status == r0.status == pr.Status.OPTIMAL
    assert abs(r.distance - r0.distance) <= 1e-9 * r0.distance
    assert all(np.any(r.x <= o.lo) or np.any(r.x >= o.hi) for o in obs)
    assert r.nodes <= r0.nodes


def test_overlapping_30d_80_holes():
    K, obs, x = overlapping(30, 80, 0)
    r = pr.project(K, x, time_limit=120)
    assert r.status == pr.Status.OPTIMAL
    assert all(np.any(r.x <= o.lo) or np.any(r.x >= o.hi) for o in obs)
    assert is_member(K, r.x[None])[0]
    assert r.nodes <= 1800  # 2 300 without the polish
