"""Scale and translation invariance, and the regressions of the numerical hardening.

A projection is invariant under ``y ↦ t + s·y``: ``dist(t + s·x, t + s·K) = s·dist(x, K)``. The
property test builds every kind of leaf and of composite set, projects a point at the reference
frame (``t = 0, s = 1``) and again after moving set and point by ``t`` (up to 1e8) and scaling them
by ``s`` (1e-8 … 1e8), with ``feas_tol`` and ``abs_gap`` scaled by ``s``. Whenever the moved call
says OPTIMAL its distance must equal ``s`` times the reference distance up to the rounding at that
scale, and its point must lie in the moved set; any other status is allowed (honest), a wrong
OPTIMAL never is. The reference itself is checked against SCIP (tests/oracle.py) on a subset.
"""

from __future__ import annotations

import contextlib
import importlib
import math

import numpy as np
import pytest
from oracle import member_violation, scip_project

import proxreg as pr
from proxreg._frame import default_tolerances
from proxreg.engine.tree import compile_set

PROJECT = importlib.import_module("proxreg.project")
ENGINES = ("active-set", "general")


def in_active_domain(K) -> bool:
    """Whether the active-set engine can answer ``K`` (balls and polyhedra, a non-constant tree)."""
    cp = compile_set(K)
    return cp is not None and cp.constant is None


@contextlib.contextmanager
def engine(name):
    """Route every projection to one engine: ``"active-set"`` or ``"general"``.

    The dispatch (``proxreg.project._active``) is replaced: ``"general"`` never takes the
    active-set engine; ``"active-set"`` takes it for every set of its domain, lone leaves and
    unions of closed forms included (which normally keep their closed forms). The frames of
    ``proxreg._frame`` sit above the dispatch, so both engines get them.
    """
    orig = PROJECT._active
    if name == "general":
        PROJECT._active = lambda K, opts: None
    elif name == "active-set":
        def forced(K, opts):
            if opts.W is not None or not in_active_domain(K):
                return None
            return compile_set(K)

        PROJECT._active = forced
    else:
        raise ValueError(name)
    try:
        yield
    finally:
        PROJECT._active = orig

# -- moving a set -------------------------------------------------------------------------------


def moved(K, t, s):
    """``t + s·K``, built from the public constructors (independent of proxreg's own frames)."""
    if isinstance(K, pr.Ball):
        return pr.Ball(t + s * K.center, s * K.radius)
    if isinstance(K, pr.Box):
        return pr.Box(t + s * K.lo, t + s * K.hi)
    if isinstance(K, pr.Halfspace):
        return pr.Halfspace(K.a, s * K.b + float(K.a @ t))
    if isinstance(K, pr.Polytope):
        return pr.Polytope(K.A, s * K.b + K.A @ t)
    if isinstance(K, pr.Ellipsoid):
        return pr.Ellipsoid(t + s * K.center, K.shape / (s * s))
    if isinstance(K, pr.Quadratic):
        # f((y - t)/s)·s²: Q, q·s - 2Qt, c·s² - qᵀt·s + tᵀQt
        Q, q, c = K.Q, K.q, K.c
        return pr.Quadratic(Q, s * q - 2 * Q @ t, c * s * s - s * float(q @ t) + float(t @ Q @ t))
    if isinstance(K, pr.Complement):
        return pr.Complement(moved(K.set, t, s))
    if isinstance(K, pr.Union):
        return pr.Union(*[moved(c, t, s) for c in K.sets])
    if isinstance(K, pr.Intersection):
        return pr.Intersection(*[moved(c, t, s) for c in K.sets])
    raise TypeError(type(K).__name__)


def rot(th):
    return np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])


BOX = pr.Box([-2.0, -1.5], [2.0, 1.5])
SETS = {
    "ball": (pr.Ball([0.3, -0.2], 1.0), [2.0, 1.0]),
    "box": (BOX, [3.0, 0.4]),
    "halfspace": (pr.Halfspace([1.0, 2.0], 0.5), [2.0, 1.0]),
    "polytope": (pr.Polytope([[1, 0], [0, 1], [-1, -1]], [1.0, 1.0, 0.5]), [2.0, 2.0]),
    "ellipsoid": (pr.Ellipsoid([0.1, 0.0], rot(0.4) @ np.diag([1.0, 9.0]) @ rot(0.4).T),
                  [1.5, 1.0]),
    "quadratic": (pr.Quadratic(np.diag([1.0, 0.0]), c=-1.0), [2.0, 3.0]),  # a slab-like cylinder
    "union": (pr.Ball([-1.0, 0.0], 0.6) | pr.Box([0.5, -0.5], [1.5, 0.5]), [0.0, 0.9]),
    "intersection": (pr.Ball([0.0, 0.0], 1.2) & pr.Halfspace([1.0, 1.0], 0.3), [1.0, 1.0]),
    "box-minus-ball": (BOX - pr.Ball([0.0, 0.0], 1.0), [0.3, 0.1]),
    "box-minus-ellipsoid": (BOX - pr.Ellipsoid([0.0, 0.0], np.diag([1.0, 4.0])), [0.2, 0.1]),
    "ball-minus-ball": (pr.Ball([0.0, 0.0], 1.0) - pr.Ball([0.5, 0.0], 0.3), [0.4, 0.0]),
    "outside-ball": (pr.Complement(pr.Ball([0.0, 0.0], 1.0)), [0.2, 0.3]),
    "outside-box": (pr.Complement(pr.Box([-1.0, -1.0], [1.0, 1.0])), [0.2, 0.5]),
    "nested": ((BOX - pr.Ball([-0.8, 0.0], 0.5)) | (pr.Ball([1.0, 0.0], 0.8)
                                                     - pr.Ball([1.0, 0.0], 0.3)), [1.1, 0.1]),
    "two-holes": (BOX - pr.Ball([-0.6, 0.0], 0.5) - pr.Ball([0.6, 0.0], 0.5), [0.0, 0.05]),
    # leaves that are exactly balls / half-spaces (the active-set engine compiles them)
    "round-ellipsoid": (pr.Ellipsoid([0.2, 0.1], 4.0 * np.eye(2)), [1.5, 1.0]),
    "box-minus-round-quadratic": (BOX - pr.Quadratic(2.0 * np.eye(2), [0.4, 0.0], -0.5),
                                  [-0.05, 0.1]),
    "outside-polytope": (pr.Complement(pr.Polytope([[1, 0], [0, 1], [-1, -1]], [1.0, 1.0, 0.5])),
                         [0.1, 0.2]),
    "union-of-differences": ((pr.Box([-1, -1], [1, 1]) - pr.Ball([0.0, 0.0], 0.6))
                             | (pr.Ball([1.5, 0.0], 0.7) - pr.Box([1.2, -0.2], [1.8, 0.2])),
                             [1.45, 0.05]),
    # parts at very different scales: a hole of radius 1e-8 in a box of size 1e8
    "mixed-scales": (pr.Box([-1e8] * 2, [1e8] * 2) - pr.Ball([0.5, 0.0], 1e-8),
                     [0.5 + 3e-9, 1e-9]),
    "mixed-scales-union": (pr.Ball([0.0, 0.0], 1e-6) | pr.Box([1e6, 1e6], [3e6, 2e6]),
                           [3e-6, 1e-6]),
    # a point far from the set (‖x‖ ≫ its size): the search is centred at x
    "far-point": (BOX - pr.Ball([0.0, 0.0], 1.0), [4e6 / 3, 1e6 / 7]),
    "far-point-polytope": (pr.Polytope([[1, 0.3], [0, 1], [-1, -1]], [1.0, 1.0, 0.5])
                           - pr.Ball([0.0, 0.0], 0.2), [1e8 / 3 + 0.1, 0.3]),
}
# 3-D and 4-D polytopes with holes around the projection: the active-set engine's QP path
_rng = np.random.default_rng(8)
_A = _rng.standard_normal((9, 3))
_A /= np.linalg.norm(_A, axis=1, keepdims=True)
_P3 = pr.Polytope(_A, _rng.uniform(0.8, 1.5, 9))
_x3 = _rng.standard_normal(3)
_x3 *= 3.0 / np.linalg.norm(_x3)
_y3 = pr.project(_P3, _x3).x
SETS["polytope-holes-3d"] = (
    _P3 - pr.Box(_y3 - 0.3, _y3 + 0.25) - pr.Ball(_y3 + [0.2, -0.1, 0.1], 0.35)
    - pr.Box(_y3 + [0.1, 0.2, -0.3] - 0.2, _y3 + [0.1, 0.2, -0.3] + 0.3), _x3)
TRANSLATIONS = [0.0, 1e3, 1e5, 1e8]
SCALES = [1e-8, 1e-4, 1.0, 1e4, 1e8]


def tolerance(t, s, d_ref, xmax=10.0):
    """Rounding at the moved scale: the coordinates' own (ulp of |t| + s·|x|) and the gap's."""
    return 64 * np.spacing(abs(t) + s * max(xmax, 10.0)) * 4 + s * (1e-8 + 2e-7 * d_ref)


def representable(K, t, s) -> bool:
    """Whether ``moved(K, t, s)`` is ``t + s·K`` in floating point.

    A quadratic's data carry the translation in its constant ``c·s² - s·qᵀt + tᵀQt``, which
    cancels: past ``ε·tᵀQt ≈ 1e-10·s²`` the moved data describe another set (the user's data
    problem, which no engine can undo). A ball's radius must stay well above the rounding of
    its moved centre (the 1e-8 hole of ``mixed-scales`` moved to 1e5 at scale 1e-4 has radius
    1e-12 against an ulp of 1.5e-11).
    """
    if isinstance(K, pr.Quadratic):
        tv = np.full(K.dim, t)
        big = float(tv @ K.Q @ tv) + s * abs(float(K.q @ tv))
        return np.finfo(float).eps * big <= 1e-10 * s * s
    if isinstance(K, pr.Ball):
        # a ball narrower than 64 ulp of its moved centre is not carried by the moved data
        # (its centre's rounding is a sizeable part of its radius; below one ulp no point of
        # its sphere is a float at all)
        return s * K.radius >= 64 * float(np.spacing(abs(t) + s * np.abs(K.center).max()))
    for attr in ("sets",):
        if hasattr(K, attr):
            return all(representable(c, t, s) for c in K.sets)
    if isinstance(K, pr.Complement):
        return representable(K.set, t, s)
    return True


def _check(name, t, s, eng="active-set", defaults=False):
    """Return True (certified and equal), False (honest, not certified), None (not a test).

    ``defaults=False``: the reference with ``feas_tol = abs_gap = 1e-9`` passed (absolute),
    the moved call with ``1e-9·s`` passed. ``defaults=True``: both with default tolerances
    (``1e-9`` times each set's own scale, ``proxreg.scale_of``): the same problem unasked.
    """
    K, x = SETS[name]
    if not representable(K, t, s):
        return None
    if eng == "active-set" and not in_active_domain(K):
        return None
    x = np.asarray(x, dtype=float)
    tols = {} if defaults else {"feas_tol": 1e-9, "abs_gap": 1e-9}
    ref = pr.project(K, x, **tols)  # the default dispatch at the reference frame
    assert ref.status is pr.Status.OPTIMAL, (name, ref)
    tv = np.full(K.dim, t)
    Km = moved(K, tv, s)
    xm = tv + s * x
    with engine(eng):
        if defaults:
            r = pr.project(Km, xm)
            # 1e-9·scale_of, or finer for flat leaves with a tiny one (its smallest leaf)
            assert r.abs_gap == default_tolerances(Km)[1] <= 1e-9 * pr.scale_of(Km)
            assert r.feas_tol >= r.abs_gap  # more where the check needed its rounding floor
        else:
            r = pr.project(Km, xm, feas_tol=1e-9 * s, abs_gap=1e-9 * s)
    assert r.lower_bound <= r.distance + 1e-300
    if r.status is not pr.Status.OPTIMAL:
        return False
    # the reference at the moved point's actual (rounded) offset
    dx = (xm - tv) / s
    ref2 = pr.project(K, dx, **tols) if not np.array_equal(dx, x) else ref
    tol = tolerance(t, s, ref2.distance, float(np.abs(x).max()))
    if defaults:  # tolerance() allows 10 gaps of 1e-9·s; the defaults are 1e-9·scale_of(K)
        tol += 10 * s * max(ref.abs_gap, ref.feas_tol)
    assert abs(r.distance - s * ref2.distance) <= tol, (name, t, s, r, ref2.distance * s)
    assert r.lower_bound <= s * ref2.distance + tol, (name, t, s, r.lower_bound, s * ref2.distance)
    # the point is in the moved set, judged by the independent oracle, at the rounding floor
    floor = 4 * float(np.spacing(np.abs(r.x).max()))
    assert member_violation(Km, r.x[None])[0] <= max(r.feas_tol, floor) * 1.01 + 1e-300, (
        name, t, s, member_violation(Km, r.x[None]))
    return True


# the active-set engine only for the kinds in its domain (balls and polyhedra)
_CASES = [(name, eng) for name in sorted(SETS) for eng in ENGINES
          if eng != "active-set" or in_active_domain(SETS[name][0])]


@pytest.mark.parametrize(("name", "eng"), _CASES)
def test_scale_and_translation_invariance(name, eng):
    """Every leaf and composite kind, through both engines: moved OPTIMAL answers equal the
    reference; (nearly) all certify."""
    outcomes = [_check(name, t, s, eng) for t in TRANSLATIONS for s in SCALES]
    cases = [o for o in outcomes if o is not None]
    # honesty alone would allow every moved call to say UNKNOWN; the frames make them certify
    assert sum(cases) >= len(cases) - 1, outcomes


@pytest.mark.parametrize(("name", "eng"), _CASES)
def test_scale_and_translation_invariance_with_default_tolerances(name, eng):
    """The same with no tolerance passed: the defaults (1e-9 of each set's scale) make the
    moved problem the reference problem; every representable move certifies and agrees."""
    outcomes = [_check(name, t, s, eng, defaults=True) for t in TRANSLATIONS for s in SCALES]
    cases = [o for o in outcomes if o is not None]
    assert sum(cases) >= len(cases) - 1, outcomes


@pytest.mark.parametrize("name", [n for n in sorted(SETS) if in_active_domain(SETS[n][0])])
def test_both_engines_agree_at_the_reference(name):
    """The two engines give the same certified distance at ``t = 0, s = 1`` (where both apply)."""
    K, x = SETS[name]
    with engine("active-set"):
        a = pr.project(K, x)
    with engine("general"):
        g = pr.project(K, x, time_limit=30)
    assert a.status is pr.Status.OPTIMAL, a
    if g.status is pr.Status.OPTIMAL:
        assert a.distance == pytest.approx(g.distance, rel=1e-7, abs=1e-9 * (1 + g.distance))
    assert a.lower_bound <= g.distance * (1 + 1e-9) + 1e-15
    assert g.lower_bound <= a.distance * (1 + 1e-9) + 1e-15


@pytest.mark.parametrize("name", ["box-minus-ball", "ball-minus-ball", "two-holes", "nested",
                                  "box-minus-ellipsoid"])
def test_reference_against_scip(name):
    K, x = SETS[name]
    r = pr.project(K, x)
    _, d, st = scip_project(K, np.asarray(x, dtype=float), time_limit=30)
    assert st == "optimal"
    assert r.status is pr.Status.OPTIMAL
    assert abs(r.distance - d) <= 1e-6 * (1 + d)


# -- the regressions listed in the issue ------------------------------------------------------


@pytest.mark.parametrize("c", [1e7, 1e8])
def test_box_minus_unit_ball_far_away(c):
    C = np.array([c, c])
    K = pr.Box(C - 2, C + 2) - pr.Ball(C, 1.0)
    x = C + np.array([0.3, 0.1])
    r = pr.project(K, x)
    true = 1.0 - float(np.linalg.norm(x - C))  # x - C is exact (Sterbenz)
    assert r.status is pr.Status.OPTIMAL
    assert r.lower_bound <= true + 1e-12
    assert abs(r.distance - true) <= 8 * np.spacing(c)
    assert float(np.linalg.norm(r.x - C)) >= 1.0 - 4 * np.spacing(c)  # not inside the hole


@pytest.mark.parametrize("c", [1e5, 1e6])
def test_unit_ellipsoid_far_away(c):
    C = np.full(3, c)
    E = pr.Ellipsoid(C, np.eye(3))
    x = C + np.array([2.0, 1.0, 0.5])
    r = pr.project(E, x)
    true = float(np.linalg.norm(x - C)) - 1.0
    assert r.status is pr.Status.OPTIMAL
    assert abs(r.distance - true) <= 1e-9 + 1e-7 * true


def test_tiny_quadratic_membership_is_a_distance():
    disc = pr.Quadratic(1e-8 * np.eye(2), c=-1e-8)  # 1e-8 (‖y‖² - 1) <= 0
    assert not disc.contains([1.05, 0.0])
    assert not disc.contains([1.0 + 1e-6, 0.0])
    assert disc.contains([1.0 + 1e-10, 0.0])
    v = disc.violation([1.05, 0.0])
    assert 0.04 < v <= 0.05  # first-order distance, a lower bound on the true 0.05


def test_rank_zero_quadratic_is_a_halfspace():
    H = pr.Quadratic(np.zeros((2, 2)), q=[1e-6, 0.0], c=0.0)  # 1e-6·y1 <= 0
    assert H.violation([1.0, 0.0]) == pytest.approx(1.0)
    assert H.is_polyhedral
    K = pr.Box([-1, -1], [1, 1]) - H
    r = pr.project(K, [-0.5, -0.5])
    assert r.status is pr.Status.OPTIMAL and r.distance == pytest.approx(0.5, abs=1e-9)


def test_ball_minus_ball_at_scale_1e_minus_8():
    s = 1e-8
    K = pr.Ball([0, 0], s) - pr.Ball([0.5 * s, 0], 0.3 * s)
    r = pr.project(K, [0.4 * s, 0.0], feas_tol=1e-9 * s, abs_gap=1e-9 * s)
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(0.2 * s, rel=1e-7)
    assert member_violation(K, r.x[None])[0] <= 1e-9 * s


@pytest.mark.parametrize("R", [1.0, 1e4, 1e6])
def test_round_ellipsoid_hole_tolerance_is_a_distance(R):
    """The outside of a round ellipsoid of radius R has the same membership as outside a ball."""
    E = pr.Ellipsoid([0.0, 0.0], np.eye(2) / R**2)
    B = pr.Ball([0.0, 0.0], R)
    out_e = pr.Complement(E).pieces[0].reverse[0]
    out_b = pr.Complement(B).pieces[0].reverse[0]
    for depth in (1e-6, 1e-8, 1e-10):
        p = np.array([[R - depth * R, 0.0]])
        ve, vb = out_e.violation(p)[0], out_b.violation(p)[0]
        assert ve == pytest.approx(vb, rel=1e-6)
        assert ve == pytest.approx(depth * R, rel=1e-5)


@pytest.mark.parametrize("a", [1e4, 1e5, 1e6])
def test_rotated_flat_ellipsoid(a):
    P = rot(0.3) @ np.diag([1.0, 1.0 / a**2]) @ rot(0.3).T
    E = pr.Ellipsoid([0.0, 0.0], P)
    x = np.array([3.0, 2.0])
    r = pr.project(E, x)
    if r.status is pr.Status.OPTIMAL:
        assert float(np.sqrt(r.x @ P @ r.x)) - 1.0 <= 1e-9
        # against the secular equation in the eigenframe
        w, V = np.linalg.eigh(P)
        u = V.T @ x

        def phi(mu):
            return float(np.sum(w * (u / (1 + mu * w)) ** 2) - 1.0)

        lo, hi = 0.0, 1.0
        while phi(hi) > 0:
            hi *= 2
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if phi(mid) > 0 else (lo, mid)
        y = V @ (u / (1 + hi * w))
        assert r.distance == pytest.approx(float(np.linalg.norm(y - x)), rel=1e-7)


def test_cylinder_with_tiny_eigenvalue_is_refused_not_truncated():
    with pytest.raises(pr.InvalidSetError, match="condition number"):
        pr.Complement(pr.Quadratic(np.diag([1.0, 1e-13]), c=-1.0))
    # an exact zero (a true cylinder) is fine
    K = pr.Complement(pr.Quadratic(np.diag([1.0, 0.0]), c=-1.0))
    r = pr.project(K, [0.5, 3.0])
    assert r.status is pr.Status.OPTIMAL and r.distance == pytest.approx(0.5)


def test_hole_with_every_eigenvalue_below_1e_minus_12():
    hole = pr.Quadratic(1e-13 * np.eye(2), c=-1e-14)  # the disc of radius sqrt(0.1)
    r = pr.project(pr.Box([-1, -1], [1, 1]) - hole, [0.1, 0.0])
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(math.sqrt(0.1) - 0.1, rel=1e-7)


def test_difference_with_whole_space_is_empty():
    whole = pr.Quadratic(np.zeros((2, 2)), c=-1.0)  # 0 <= 1: all of R²
    K = pr.Difference(pr.Box([-1, -1], [1, 1]), whole)
    r = pr.project(K, [0.0, 0.0])
    assert r.status is pr.Status.EMPTY and not np.isfinite(r.x).any()
    b = pr.project_batch(K, np.zeros((3, 2)))
    assert all(st is pr.Status.EMPTY for st in b.status)


def test_huge_inputs_are_refused():
    with pytest.raises(pr.InvalidSetError, match="magnitude"):
        pr.Ball([0.0, 0.0], 1e160)
    with pytest.raises(pr.InvalidPointError, match="magnitude"):
        pr.project(pr.Ball([0.0, 0.0], 1.0), [1e160, 0.0])
    with pytest.raises(pr.InvalidPointError, match="magnitude"):
        pr.project_batch(pr.Ball([0.0, 0.0], 1.0), np.array([[1e300, 1e300]]))
    # the largest accepted magnitude still answers finitely
    b = pr.project_batch(pr.Ball([0.0, 0.0], 1.0), np.array([[1e99, 1e99], [2.0, 0.0]]))
    assert np.isfinite(b.x).all() and all(st is pr.Status.OPTIMAL for st in b.status)
    assert np.allclose(b.x[0], [2**-0.5, 2**-0.5])


def test_complex_point_and_data_are_errors():
    with pytest.raises(pr.InvalidPointError, match="real"):
        pr.project(pr.Ball([0.0, 0.0], 1.0), np.array([2 + 1j, 0.0]))
    with pytest.raises(pr.InvalidPointError, match="real"):
        pr.project_batch(pr.Ball([0.0, 0.0], 1.0), [[2 + 1j, 0.0]])
    with pytest.raises(pr.InvalidSetError, match="real"):
        pr.Ball([1j, 0.0], 1.0)


def test_option_errors_are_the_same_in_project_and_batch():
    K = pr.Ball([0.0, 0.0], 1.0)
    with pytest.raises(pr.OptionError, match="foo"):
        pr.project(K, [2.0, 0.0], foo=1)
    with pytest.raises(pr.OptionError, match="foo"):
        pr.project_batch(K, [[2.0, 0.0]], foo=1)
    with pytest.raises(pr.OptionError, match="primal_tolx"):
        pr.project(pr.Ellipsoid([0, 0], np.diag([1.0, 4.0])), [2.0, 0.0],
                   backend_options={"primal_tolx": 1e-9})
    r = pr.project(pr.Ellipsoid([0, 0], np.diag([1.0, 4.0])), [2.0, 0.0],
                   backend_options={"primal_tol": 1e-11})
    assert r.status is pr.Status.OPTIMAL


def test_metric_condition_number_is_validated():
    K = pr.Box([-1, -1], [1, 1]) - pr.Ball([0, 0], 0.5)
    with pytest.raises(pr.OptionError, match="condition number"):
        pr.project(K, [0.1, 0.0], metric=np.diag([1.0, 1e-13]))
    r = pr.project(K, [0.1, 0.0], metric=np.diag([1.0, 1e-6]))
    assert r.status in (pr.Status.OPTIMAL, pr.Status.UNKNOWN, pr.Status.MIN_BOX)


def test_default_time_limit_is_finite():
    assert pr.project.__kwdefaults__["time_limit"] == 60.0
    from proxreg.engine.options import default_options

    assert default_options().time_limit == 60.0


def test_line_without_interior_is_honest():
    """``y1² <= 0`` (the line y1 = 0): certified only with a point on the line within feas_tol."""
    K = pr.Quadratic(np.diag([1.0, 0.0]), c=0.0)
    r = pr.project(K, [1.0, 0.5])
    if r.status is pr.Status.OPTIMAL:
        assert abs(r.x[0]) <= 2e-9 and r.distance == pytest.approx(1.0, abs=1e-8)
    assert r.lower_bound <= 1.0 + 1e-12


@pytest.mark.parametrize("eng", ENGINES)
@pytest.mark.parametrize("big", [1.0, 1e8])
def test_tiny_hole_away_from_the_origin_in_a_large_box(big, eng):
    """A hole of radius 1e-8 at 0.5: ‖c‖² - r² rounds r² away; the bounds must not use it.

    With ``big = 1e8`` the parts live 16 orders of magnitude apart (one frame for the whole
    set): both engines must still certify 1e-8 (or say UNKNOWN).
    """
    K = pr.Box([-big] * 2, [big] * 2) - pr.Ball([0.5, 0.0], 1e-8)
    for x, d in (([0.5, 0.0], 1e-8), ([0.5 + 3e-9, 1e-9], 1e-8 - math.hypot(3e-9, 1e-9))):
        with engine(eng):
            r = pr.project(K, x, feas_tol=1e-17, abs_gap=1e-17)
        assert r.lower_bound <= d * (1 + 1e-9)  # it was 1.0537e-8, certified
        assert r.status is pr.Status.OPTIMAL
        assert r.distance == pytest.approx(d, rel=1e-6)
        assert member_violation(K, r.x[None])[0] <= 1e-16


@pytest.mark.parametrize("eng", ENGINES)
def test_far_point_answer_is_a_member_in_user_coordinates(eng):
    """A point at 3e7 from a unit set: the search is centred at it, and ``x + (y - x)`` carries
    its rounding (3.1e-9 outside the polytope, certified, before the answer was checked and
    polished in the user's coordinates)."""
    K = pr.Polytope([[1, 0.3], [0, 1], [-1, -1]], [1.0, 1.0, 0.5]) - pr.Ball([0.0, 0.0], 0.2)
    for x in ([1e8 / 3 + 0.1, 0.3], [3e7 / 7, -1e8 / 3], [1e6 + 0.1, 1e7 / 3]):
        x = np.asarray(x)
        with engine(eng):
            r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
        assert member_violation(K, r.x[None])[0] <= 1e-9
        assert r.distance == pytest.approx(float(np.linalg.norm(r.x - x)), rel=1e-15)
        assert r.lower_bound <= r.distance
