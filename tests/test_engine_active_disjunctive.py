"""Branching on disjunctions for polyhedral formulas (``active_set._Disjunctive``).

Kinds that ``benchmarks/unseen.py`` found slow or unfinished with the active-set search alone:
an intersection of unions of half-spaces (the optimum combines boundaries of several
disjunctions: 100-360 active-set nodes), a box minus overlapping boxes with the point in two of
them (20 000 nodes, NODE_LIMIT, on an obstacle field of the benchmark's own family drawn with
another seed; SCIP: 0.13 s) and a ball minus boxes (811 nodes). Each must be certified with
default options and agree with the active-set search without the switch, with SCIP, and under
backend faults never be certified wrong.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest
from fault_backend import install
from oracle import is_member, scip_project
from test_engine_active_searches import certified

import proxreg as pr
from proxreg.engine import active_set as AS
from proxreg.engine.tree import compile_set

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import families  # noqa: E402
import unseen  # noqa: E402


def _unit(rng, n):
    u = rng.standard_normal(n)
    return u / np.linalg.norm(u)


def halfspace_unions(rng, n, k):
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    for _ in range(k):
        K = K & (pr.Halfspace(_unit(rng, n), -0.3) | pr.Halfspace(_unit(rng, n), -0.3))
    return K, rng.normal(size=n) * 0.05


def obstacle_8d():
    """The benchmark's obstacle-field family, seed 5, fourth 8-D draw (x in two obstacles)."""
    rng = np.random.default_rng(5)
    for n in (2, 3, 4, 6, 8):
        for j in range(4):
            K, x = families.obstacle_case(rng, n, int(rng.integers(10, 31)))
            if n == 8 and j == 3:
                return K, x
    raise AssertionError


def project_mode(K, x, mode, monkeypatch, **kw):
    """``mode``: "auto" (default dispatch), "plain" (active sets only), "disjunctive" (always)."""
    with monkeypatch.context() as m:
        if mode == "plain":
            m.setattr(AS, "_DISJ_MIN", 10**9)
            m.setattr(AS, "_PLAIN_BUDGET", 10**9)
        elif mode == "disjunctive":
            m.setattr(AS, "_DISJ_MIN", 0)
        K.__dict__.pop("_active_compiled", None)
        try:
            return pr.project(K, x, **kw)
        finally:
            K.__dict__.pop("_active_compiled", None)


def project_general(K, x, monkeypatch, **kw):
    """The general engine on the normal form (no active-set engine)."""
    PROJECT = importlib.import_module("proxreg.project")
    with monkeypatch.context() as m:
        m.setattr(PROJECT, "_active", lambda K, opts: None)
        return pr.project(K, x, **kw)


def close(a, b):
    return abs(a - b) <= 2e-7 * max(a, b) + 2e-9


@pytest.mark.parametrize("seed,n,k", [(0, 2, 4), (1, 3, 5), (2, 4, 6), (3, 6, 4), (4, 10, 5),
                                      (5, 20, 6)])
def test_halfspace_unions_agree_with_the_active_set_search(seed, n, k, monkeypatch):
    K, x = halfspace_unions(np.random.default_rng(seed), n, k)
    r = project_mode(K, x, "auto", monkeypatch)
    p = project_mode(K, x, "plain", monkeypatch)
    if p.status is pr.Status.EMPTY:  # both prove it (the general engine too)
        assert r.status is pr.Status.EMPTY
        assert project_general(K, x, monkeypatch).status is pr.Status.EMPTY
        return
    certified(K, x, r)
    certified(K, x, p)
    assert close(r.distance, p.distance)


@pytest.mark.parametrize("seed,n,k", [(10, 2, 4), (11, 3, 5), (12, 4, 4)])
def test_halfspace_unions_against_scip(seed, n, k, monkeypatch):
    K, x = halfspace_unions(np.random.default_rng(seed), n, k)
    r = project_mode(K, x, "auto", monkeypatch)
    certified(K, x, r)
    _, d, st = scip_project(K, x, time_limit=20, gap=1e-8)
    assert st in ("optimal", "gaplimit")
    assert close(r.distance, d) or r.distance < d  # never above SCIP's certified optimum


def test_obstacle_field_in_two_obstacles_is_certified(monkeypatch):
    K, x = obstacle_8d()
    r = project_mode(K, x, "auto", monkeypatch)
    certified(K, x, r)
    _, d, st = scip_project(K, x, time_limit=20, gap=1e-8)
    assert st in ("optimal", "gaplimit")
    assert close(r.distance, d)


@pytest.mark.parametrize("seed", [7, 29, 31])
def test_ball_minus_boxes_with_the_ball_mandatory(seed, monkeypatch):
    """A ball minus boxes in 8-D (the ball enters the QPs through tangent half-spaces)."""
    _, K, x, _ = unseen.k_ball_minus_boxes(np.random.default_rng(seed), 8)[0]
    r = project_mode(K, x, "auto", monkeypatch)
    certified(K, x, r)
    p = project_mode(K, x, "plain", monkeypatch)
    certified(K, x, p)
    assert close(r.distance, p.distance)


def _polyhedral_cases():
    rng = np.random.default_rng(42)
    out = []
    for n in (2, 3, 4):
        out.append(families.obstacle_case(rng, n, int(rng.integers(5, 12))))
        for kind in (unseen.k_polytope_obstacles, unseen.k_union_polytopes, unseen.k_corridors,
                     unseen.k_ball_minus_boxes, unseen.k_ball_minus_polytope):
            for _, K, x, _ in kind(rng, n):
                out.append((K, x))
    return out


@pytest.mark.parametrize("case", range(len(_polyhedral_cases())))
def test_forced_disjunctive_search_agrees(case, monkeypatch):
    """The disjunctive search alone (every polyhedral member) against the active sets alone."""
    K, x = _polyhedral_cases()[case]
    pb = compile_set(K).problem()
    r = project_mode(K, x, "disjunctive", monkeypatch)
    p = project_mode(K, x, "plain", monkeypatch)
    if r.nodes == 0 and p.nodes == 0:
        assert close(r.distance, p.distance)
        return
    certified(K, x, r)
    certified(K, x, p)
    assert close(r.distance, p.distance), (pb.n_atoms, r, p)


def test_metric_obstacles_through_the_disjunctive_search(monkeypatch):
    K, x = obstacle_8d()
    W = families.fisher(np.random.default_rng(3), 8, 20.0)
    r = project_mode(K, x, "disjunctive", monkeypatch, metric=W)
    p = project_mode(K, x, "plain", monkeypatch, metric=W, max_nodes=200_000, time_limit=120)
    assert r.status is pr.Status.OPTIMAL
    assert is_member(K, r.x[None], 1e-7)[0]
    if p.status is pr.Status.OPTIMAL:
        assert close(r.distance, p.distance)
    assert r.distance <= p.distance * (1 + 2e-7) + 1e-12
    assert p.lower_bound <= r.distance * (1 + 2e-7) + 1e-12


def test_empty_and_partly_infeasible_disjunctions(monkeypatch):
    B = pr.Box([-1.0, -1.0], [1.0, 1.0])
    # both members miss the box: empty, proven by the box hull
    K = B & (pr.Halfspace([1.0, 0.0], -2.0) | pr.Halfspace([0.0, 1.0], -3.0)) & (
        pr.Halfspace([1.0, 1.0], 0.5) | pr.Halfspace([-1.0, 0.0], -0.5))
    r = project_mode(K, np.array([0.2, 0.1]), "disjunctive", monkeypatch)
    assert r.status is pr.Status.EMPTY
    # one member misses the box, the answer lies on the other
    K = B & (pr.Halfspace([1.0, 0.0], -2.0) | pr.Halfspace([0.0, 1.0], -0.5)) & (
        pr.Halfspace([1.0, 1.0], -0.2) | pr.Halfspace([-1.0, 0.0], -0.9))
    x = np.array([0.2, 0.1])
    r = project_mode(K, x, "disjunctive", monkeypatch)
    certified(K, x, r)
    # y2 <= -0.5 and (y1 + y2 <= -0.2 or y1 >= 0.9): nearest is (0.2, -0.5)
    assert np.allclose(r.x, [0.2, -0.5], atol=1e-9)


@pytest.mark.parametrize("seed", range(6))
def test_backend_faults_never_certify_a_wrong_answer(seed, monkeypatch):
    rng = np.random.default_rng(100 + seed)
    cases = [halfspace_unions(rng, 3, 5), obstacle_8d(),
             unseen.k_ball_minus_boxes(np.random.default_rng(29), 8)[0][1:3]]
    fb = install(np.random.default_rng(seed), rate=0.4,
                 kinds=("raise", "nan", "multipliers", "point", "infeasible"))
    for K, x in cases:
        ref = project_mode(K, x, "auto", monkeypatch)
        assert ref.status is pr.Status.OPTIMAL
        r = project_mode(K, x, "auto", monkeypatch, backend="faulty")
        assert r.lower_bound <= ref.distance * (1 + 1e-9) + 1e-12
        if r.status is pr.Status.OPTIMAL:
            assert is_member(K, r.x[None], 1e-7)[0]
            assert close(r.distance, ref.distance)
    assert fb.injected > 0


@pytest.mark.parametrize("seed", range(4))
def test_disjunctive_rows_in_the_active_set_search_change_no_answer(seed, monkeypatch):
    """The active-set search with and without the root disjunctions' rows in its relaxations."""
    rng = np.random.default_rng(200 + seed)
    cases = [families.obstacle_case(rng, n, int(rng.integers(8, 16))) for n in (2, 3, 4)]
    cases += [unseen.k_mixed_holes(rng, 3)[0][1:3]]
    for K, x in cases:
        r = project_mode(K, x, "plain", monkeypatch)
        with monkeypatch.context() as m:
            m.setattr(AS._Search, "_drows", lambda self: None)
            p = project_mode(K, x, "plain", monkeypatch)
        certified(K, x, r)
        certified(K, x, p)
        assert close(r.distance, p.distance)


@pytest.mark.parametrize("seed,n", [(0, 3), (1, 3), (2, 4)])
def test_enclosed_by_ball_and_box_holes_against_scip(seed, n):
    """The kind the searches still find hard in 6-8-D; small instances certified and exact."""
    K, x = families.mixed_holes(np.random.default_rng(300 + seed), n, 2 * n + 2)
    r = pr.project(K, x)
    certified(K, x, r)
    _, d, st = scip_project(K, x, time_limit=20, gap=1e-8)
    if st in ("optimal", "gaplimit"):
        assert close(r.distance, d)
    else:
        assert r.distance <= d * (1 + 1e-7) + 1e-12
