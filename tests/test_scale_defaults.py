"""Default tolerances relative to the set's size, explicit tolerances absolute.

With no ``feas_tol`` / ``abs_gap`` passed, :func:`proxreg.project` uses ``1e-9·s`` for both,
``s = proxreg.scale_of(K)`` the power of two nearest the set's size, and projects in the frame
``(K - o)/s``: a set scaled by a power of two is then the same problem bit for bit (same
nodes, distance exactly scaled), and a set scaled by 1e3 the same problem up to rounding.
Values passed keep their absolute meaning. The references are independent: SCIP on the
MIQCQP of ``tests/oracle.py``, closed forms, and the oracle's own membership test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from oracle import member_violation, scip_project
from test_invariance import moved as _moved

import proxreg as pr
from proxreg.errors import OptionError


def moved(K, s, t=0.0):
    """``s·K + t`` (every coordinate shifted by ``t``), from the public constructors."""
    return _moved(K, np.full(K.dim, float(t)), s)


def _cylinder_minus_balls(seed, n):
    """A singular ellipsoid (cylinder along the last axis) ∩ a box minus balls, the point in a
    hole (``benchmarks/unseen.py``'s kind; in 5-D, ×1e3 ran into a 10 s limit after ~400
    nodes with the old absolute 1e-9 defaults, 2 nodes at its own size)."""
    rng = np.random.default_rng(seed)
    P = np.diag([1.0] * (n - 1) + [0.0]) / 1.5**2
    box = pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    K = pr.Ellipsoid(np.zeros(n), P) & box
    twin = pr.Quadratic(P, c=-1.0) & box  # the same set, as SCIP's oracle writes it
    holes = [pr.Ball(rng.uniform(-1, 1, n) * np.r_[np.ones(n - 1), 2.0], rng.uniform(0.3, 0.7))
             for _ in range(3)]
    for h in holes:
        K, twin = K - h, twin - h
    return K, holes[0].center + rng.normal(size=n) * 0.05, twin


CASES = {
    # (set, point[, the set as the oracle writes it]): curved leaves (general engine), balls
    # and boxes (active-set engine)
    "cylinder minus balls": _cylinder_minus_balls(4, 3),
    "outside ellipsoid ∩ half-space": (
        pr.Complement(pr.Ellipsoid([0.0, 0.0, 0.0], np.diag([4.0, 1.0, 9.0])))
        & pr.Halfspace([1.0, 1.0, 0.0], 0.4) & pr.Box([-2.0] * 3, [2.0] * 3),
        np.array([0.1, 0.05, 0.02])),
    "box minus two balls": (pr.Box([-3.0, -3.0], [3.0, 3.0]) - pr.Ball([-0.5, 0.0], 0.9)
                            - pr.Ball([0.6, 0.2], 0.8), np.array([0.1, 0.1])),
    "ball minus boxes": (pr.Ball([0.0, 0.0, 0.0], 2.0) - pr.Box([-0.5] * 3, [0.6] * 3)
                         - pr.Box([0.2, -0.8, -0.3], [1.2, 0.4, 0.5]),
                         np.array([0.15, -0.05, 0.1])),
}


@pytest.fixture(scope="module")
def scip_reference():
    """SCIP's certified distance of every case at its own size (searching the ball through
    proxreg's answer, checked a member by the oracle: SCIP certifies its own bound)."""
    out = {}
    for name, (K, x, *twin) in CASES.items():
        Ko = twin[0] if twin else K
        y = pr.project(K, x).x
        assert member_violation(Ko, y[None])[0] <= 1e-9
        _, d, st = scip_project(Ko, x, time_limit=60, gap=1e-7, ub_point=y)
        assert st in ("optimal", "gaplimit"), (name, st)
        out[name] = d
    return out


def test_scale_is_the_power_of_two_nearest_the_size():
    assert pr.scale_of(pr.Ball([0.0, 0.0], 1.0)) == 1.0
    assert pr.scale_of(pr.Ball([0.0, 0.0], 3.0)) == 4.0  # log2 3 = 1.58
    assert pr.scale_of(pr.Ball([0.0, 0.0], 1e3)) == 1024.0
    assert pr.scale_of(pr.Box([-5e-4] * 2, [5e-4] * 2)) == 2.0 ** -11  # half-width 5e-4
    # the largest leaf sets it; a leaf unbounded in some direction has no size
    assert pr.scale_of(pr.Box([-8.0] * 2, [8.0] * 2) - pr.Ball([0.0, 0.0], 0.01)) == 8.0
    assert pr.scale_of(pr.Halfspace([1.0, 0.0], 1e6)) == 1.0
    assert pr.scale_of(pr.Box([0.0, -np.inf], [1e6, np.inf])) == 1.0
    # an ellipsoid: its smallest semi-axis (the cylinder's radius, 1.5·1e3)
    assert pr.scale_of(moved(_cylinder_minus_balls(4, 3)[0], 1e3)) == 4096.0  # the box: 3e3


@pytest.mark.parametrize("name", list(CASES))
def test_default_answers_are_certified_and_scale(name, scip_reference):
    """Default calls at ×1e-3, ×1e3, +1e3 and ×1e3+1e3: OPTIMAL, s times SCIP's distance,
    a member of the moved set (independent membership) at the reported tolerance."""
    K, x, *twin = CASES[name]
    d_ref = scip_reference[name]
    base = pr.project(K, x)
    assert base.status is pr.Status.OPTIMAL, base
    assert base.distance == pytest.approx(d_ref, rel=1e-6, abs=1e-8)
    for s, t in ((1e-3, 0.0), (1e3, 0.0), (1.0, 1e3), (1e3, 1e3)):
        Km, xm = moved(K, s, t), x * s + t
        r = pr.project(Km, xm)
        assert r.status is pr.Status.OPTIMAL, (s, t, r)
        assert r.feas_tol == 1e-9 * pr.scale_of(Km) == r.abs_gap
        assert r.distance == pytest.approx(s * d_ref, rel=1e-6, abs=1e-8 * s)
        assert r.lower_bound <= r.distance
        assert r.gap <= max(r.abs_gap, 1e-7 * r.distance) * (1 + 1e-9)
        floor = 4 * float(np.spacing(np.abs(r.x).max()))
        Ko = moved(twin[0], s, t) if twin else Km
        assert member_violation(Ko, r.x[None])[0] <= max(r.feas_tol, floor) * 1.01, (s, t)
        # the same problem: the nodes of the moved search are those at the set's own size
        # (±1: the data of s·K + t are rounded, not exactly the base set's)
        assert abs(r.nodes - base.nodes) <= max(1, base.nodes // 10), (s, t, r.nodes, base.nodes)


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("k", [-10, 10])
def test_power_of_two_scaling_is_the_same_problem_bit_for_bit(name, k):
    """``2^k·K``: the frame problem is the base one exactly, so nodes, point and distance are
    exactly the base answer's scaled by ``2^k``."""
    K, x, *_ = CASES[name]
    s = 2.0 ** k
    base = pr.project(K, x)
    r = pr.project(moved(K, s), x * s)
    assert r.status is base.status is pr.Status.OPTIMAL
    assert r.nodes == base.nodes
    assert r.distance == s * base.distance
    assert r.lower_bound == s * base.lower_bound
    assert np.array_equal(r.x, s * base.x)
    assert (r.feas_tol, r.abs_gap) == (s * base.feas_tol, s * base.abs_gap)


def test_the_cylinder_scaled_by_1e3_is_the_base_problem():
    """The issue's example in 5-D: the old absolute 1e-9 defaults ran into a 10 s limit after
    ~400 nodes; 1e-9 of the set's size is the base problem (2 nodes)."""
    K, x, _ = _cylinder_minus_balls(4, 5)
    base = pr.project(K, x)
    assert base.status is pr.Status.OPTIMAL and base.nodes == 2
    r = pr.project(moved(K, 1e3), x * 1e3)
    assert r.status is pr.Status.OPTIMAL
    assert r.nodes == base.nodes
    assert r.distance == pytest.approx(1e3 * base.distance, rel=1e-8)
    assert r.lower_bound <= r.distance


def test_explicit_tolerances_are_absolute():
    """A point 5e-7 outside a ball of radius 1e3: inside with the default feas_tol
    (1e-9·1024), outside with an explicit 1e-9, at the closed-form distance."""
    B = pr.Ball([0.0, 0.0], 1e3)
    x = np.array([1e3 + 5e-7, 0.0])
    r = pr.project(B, x)
    assert r.feas_tol == 1.024e-6 and r.abs_gap == 1.024e-6
    assert r.distance == 0.0 and np.array_equal(r.x, x)
    assert B.contains(x, tol=r.feas_tol) and not B.contains(x, tol=1e-9)
    r = pr.project(B, x, feas_tol=1e-9)
    assert r.feas_tol == 1e-9 and r.abs_gap == 1.024e-6  # the other one stays the default
    assert r.distance == pytest.approx(5e-7, rel=1e-6)
    r = pr.project(B, x, feas_tol=1e-9, abs_gap=1e-12)
    assert (r.feas_tol, r.abs_gap) == (1e-9, 1e-12)
    # None is the default, spelled out
    assert pr.project(B, x, feas_tol=None).feas_tol == 1.024e-6


def test_explicit_abs_gap_is_honoured_at_a_large_scale():
    """A large set with an explicit tiny abs_gap: the gap is closed to that (or rel_gap)."""
    K, x = CASES["box minus two balls"]
    Km, xm = moved(K, 1e3), x * 1e3
    r = pr.project(Km, xm, abs_gap=1e-9, rel_gap=1e-12)
    assert r.abs_gap == 1e-9 and r.feas_tol == 1e-9 * 4096
    assert r.status is pr.Status.OPTIMAL
    assert r.gap <= max(1e-9, 1e-12 * r.distance) * (1 + 1e-9)


def test_small_sets_are_certified_to_relative_digits():
    """A set of size 1e-4: the default gap is 1e-9 of its size (the old absolute 1e-9 was
    1e-5 of it). The distance agrees with the closed form to 1e-9 relative."""
    K = pr.Box([-1e-4, -1e-4], [1e-4, 1e-4]) - pr.Ball([0.0, 0.0], 5e-5)
    x = np.array([1e-5, 2e-5])
    r = pr.project(K, x)
    true = 5e-5 - math.hypot(1e-5, 2e-5)
    assert r.status is pr.Status.OPTIMAL
    assert r.abs_gap == 2.0 ** -13 * 1e-9
    assert r.distance == pytest.approx(true, rel=1e-9)
    assert r.lower_bound <= true * (1 + 1e-12)


def test_batch_and_fast_path_report_the_same_tolerances():
    K = pr.Box([-300.0] * 3, [300.0] * 3) - pr.Ball([0.0] * 3, 100.0)
    X = np.array([[10.0, 0.0, 0.0], [250.0, 0.0, 0.0], [0.0, 1.0, 2.0]])
    b = pr.project_batch(K, X)
    assert b.feas_tol == b.abs_gap == 256e-9
    for i in range(len(X)):
        r = pr.project(K, X[i])
        assert (b[i].feas_tol, b[i].abs_gap) == (r.feas_tol, r.abs_gap)
        assert b.distance[i] == pytest.approx(r.distance, rel=1e-12)
        assert b.distance[i] == pytest.approx(max(100.0 - np.linalg.norm(X[i]), 0.0), rel=1e-9)
    b = pr.project_batch(K, X, feas_tol=1e-9)
    assert (b.feas_tol, b.abs_gap) == (1e-9, 256e-9)
    # closed-form sets: the vectorised batch and the compiled projector
    from proxreg.fast import compile_projector

    U = pr.Box([-300.0] * 2, [-100.0] * 2) | pr.Ball([200.0, 0.0], 50.0)
    b = pr.project_batch(U, [[0.0, 0.0], [300.0, 0.0]])
    r = compile_projector(U).project([300.0, 0.0])
    assert b.feas_tol == r.feas_tol == pr.project(U, [300.0, 0.0]).feas_tol == 128e-9
    assert b.distance[1] == r.distance == 50.0


@pytest.mark.parametrize("kw, word", [
    ({"feas_tol": -1.0}, "feas_tol"), ({"feas_tol": float("nan")}, "feas_tol"),
    ({"feas_tol": "1e-9"}, "feas_tol"), ({"abs_gap": True}, "abs_gap"),
    ({"abs_gap": -1e-9}, "abs_gap"), ({"abs_gap": 0.0, "rel_gap": 0.0}, "abs_gap"),
])
def test_bad_tolerances_still_raise_typed_errors(kw, word):
    K = pr.Ball([0.0, 0.0], 1e3)
    with pytest.raises(OptionError, match=word):
        pr.project(K, [2e3, 0.0], **kw)
    with pytest.raises(OptionError, match=word):
        pr.project_batch(K, [[2e3, 0.0]], **kw)


@pytest.mark.parametrize("n", [5, 25])
def test_seed_set_moved_by_1e3_is_certified_at_its_unmoved_answer(n):
    """The seed set (outside a ball ∩ a cylinder ∩ a half-space) moved by 1e3 in every
    coordinate: its quadratic's data carry the move (terms of ~1e3²·n that cancel), so its
    violation at the answer is known only to about 4ε·(their magnitude)/‖∇f‖, more than
    1e-9; the membership check in the user's coordinates allows that and reports it (it was
    ``UNKNOWN`` after the whole time limit in 25-D with the point at the ball's centre)."""
    from oracle import seed_experiment_set
    from test_invariance import moved as moved_t

    K = seed_experiment_set(n, 1.120770216919901 ** 2)  # unseen4's reproducer (25-D failed)
    t = np.full(n, 1e3)
    Km = moved_t(K, t, 1.0)
    rng = np.random.default_rng(n)
    for x in (np.zeros(n), rng.uniform(-0.5, 0.5, n), np.r_[np.full(n - 1, 0.3), 1.5]):
        ref = pr.project(K, x)
        r = pr.project(Km, x + t, time_limit=20)
        assert ref.status is r.status is pr.Status.OPTIMAL, (x, r)
        assert r.distance == pytest.approx(ref.distance, rel=1e-7, abs=1e-7)
        assert r.lower_bound <= r.distance
        # a member of the moved set up to the tolerance it reports (at least the default)
        assert r.feas_tol >= 1e-9 * pr.scale_of(Km)
        assert Km.violation(r.x)[0] <= r.feas_tol
        assert member_violation(Km, r.x[None])[0] <= max(r.feas_tol, 1e-9) * 1.01


@pytest.mark.parametrize("n, j", [(4, 4), (20, 1), (20, 5)])
def test_a_quadratic_scaled_by_a_power_of_two_is_the_same_search(n, j):
    """A ``Quadratic`` written for the scaled set as ``f(y/s) <= 0`` (``Q/s²``, ``c``) is put
    in a canonical form in the frame (``Q`` divided by the power of two nearest its largest
    eigenvalue): the scaled seed set takes the base search's nodes and QPs and the same
    distance (it took 18–22 QPs against 2, the cut loop following the magnitude of ``f``, and
    differed by up to 7e-11). SCIP agrees with the base distance in 4-D."""
    from oracle import seed_experiment_set

    K = seed_experiment_set(n, 1.7)
    rng = np.random.default_rng(3)
    for _ in range(j + 1):
        x = rng.uniform(-1.5, 1.5, n) * rng.uniform(0.2, 1.2)
    base = pr.project(K, x)
    # at most 2 QPs (the cut loop's; the single quadric's secular solve needs none)
    assert base.status is pr.Status.OPTIMAL and base.qp_solves <= 2
    if n <= 4:
        _, d, st = scip_project(K, x, time_limit=30, gap=1e-7)
        assert st in ("optimal", "gaplimit")
        assert base.distance == pytest.approx(d, rel=1e-6)
    for s in (1024.0, 2.0 ** -10):
        r = pr.project(moved(K, s), x * s)
        assert r.status is pr.Status.OPTIMAL
        assert (r.nodes, r.qp_solves) == (base.nodes, base.qp_solves), s
        assert r.distance == s * base.distance
    r = pr.project(moved(K, 1e3), x * 1e3)
    assert r.status is pr.Status.OPTIMAL and r.nodes == base.nodes
    assert r.distance == pytest.approx(1e3 * base.distance, rel=1e-9)
