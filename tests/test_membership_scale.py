"""``K.contains`` with its default tolerance agrees with what a default projection certifies.

A projection with default options certifies its point a member with ``feas_tol = 1e-9·s``
(``s = proxreg.scale_of(K)``), floored at the coordinates' rounding: ``K.contains`` without
``tol`` uses that same rule, so a user checking a certified answer with it gets True at every
scale, and a point ten tolerances outside gets False. A ``tol`` passed is absolute.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_scale_defaults import CASES, moved

import proxreg as pr
from proxreg._frame import membership_tol, membership_tols
from proxreg.errors import OptionError

SETS = dict(CASES)
SETS.update({
    # closed forms (no engine), a quadratic leaf (its evaluation floor), half-spaces only (s = 1)
    "union of boxes": (pr.Box([0.0, 0.0], [1.0, 1.0]) | pr.Box([1.5, -0.5], [2.5, 0.5]),
                       np.array([1.25, 0.8])),
    "ball": (pr.Ball([0.3, -0.2, 0.1], 0.7), np.array([1.4, 0.5, -0.3])),
    "quadratic cylinder minus a ball": (
        pr.Quadratic(np.diag([1.0, 1.0, 0.0]), c=-1.0) - pr.Ball([0.2, 0.1, 0.0], 0.5),
        np.array([0.25, 0.05, 0.3])),
    "outside two half-spaces": (~(pr.Halfspace([1.0, 0.0], 0.5) & pr.Halfspace([0.0, 1.0], 0.5)),
                                np.array([0.1, 0.2])),
})
VARIANTS = ((1e-3, 0.0), (1.0, 0.0), (1e3, 0.0), (1.0, 1e3))


def _outward(K, x, r, k):
    """A point ``k·feas_tol`` from the answer along the projection's normal (``x`` outside):
    at that distance from ``K`` (its projection is the answer's)."""
    u = x - r.x
    u /= np.linalg.norm(u)
    return r.x + k * r.feas_tol * u


@pytest.mark.parametrize("name", list(SETS))
@pytest.mark.parametrize("s,t", VARIANTS)
def test_certified_answers_are_members_with_the_default(name, s, t):
    K, x, *_ = SETS[name]
    Km, xm = moved(K, s, t), x * s + t
    assert not Km.contains(xm)  # every case's point is outside
    r = pr.project(Km, xm)
    assert r.status is pr.Status.OPTIMAL, (s, t, r)
    assert r.distance > 0
    # the certified point, alone and in a batch, and the batch projection's rows
    assert Km.contains(r.x), (s, t, Km.violation(r.x), r.feas_tol)
    assert Km.contains(r.x[None]).tolist() == [True]
    b = pr.project_batch(Km, np.stack([xm, r.x]))
    assert Km.contains(b.x).all()
    # ten certificate tolerances outside, along the normal: not a member (the default is not
    # looser than the certificate); half as far, still a member
    z = _outward(Km, xm, r, 10.0)
    assert not Km.contains(z), (s, t, Km.violation(z), r.feas_tol)
    # the default at the answer: 1e-9 of the set's scale, or the floor the certificate
    # needed and reported (a quadratic moved by 1e3 carries the move in its data)
    ft = 1e-9 * pr.scale_of(Km)
    assert ft <= membership_tols(Km, r.x[None])[0] <= r.feas_tol * (1 + 1e-12)


@pytest.mark.parametrize("s", [1e-3, 1e3])
def test_explicit_tolerance_stays_absolute(s):
    """``tol=`` is a distance in the user's coordinates: 1e-9 at scale 1e3 is 1e-9."""
    K = pr.Ball([0.0, 0.0], s)
    d = 1e-9 * pr.scale_of(K)  # the default
    y = np.array([s + 0.5 * d, 0.0])
    assert K.contains(y)
    assert K.contains(y, tol=1e-9) is (0.5 * d <= 1e-9)
    assert not K.contains(y, tol=0.0)
    assert K.contains(np.array([s - 1e-6 * s, 0.0]), tol=0.0)


def test_batch_default_is_per_row_and_matches_the_frame_check():
    """The vectorised tolerance is :func:`membership_tol` row by row (the projection's check)."""
    rng = np.random.default_rng(3)
    K = (pr.Quadratic(np.diag([1.0, 1.0, 0.0]), np.array([-2e3, 0.0, 0.0]), 1e6 - 1.0)
         - pr.Ball([1e3, 0.0, 0.0], 0.3))
    P = np.vstack([rng.normal(size=(5, 3)), 1e3 + rng.normal(size=(5, 3)),
                   1e6 * rng.normal(size=(3, 3))])
    ft = 1e-9 * pr.scale_of(K)
    T = membership_tols(K, P)
    for i, p in enumerate(P):
        assert T[i] == pytest.approx(membership_tol(K, p, ft), rel=1e-12)
    assert np.all(T >= ft)
    assert T[-1] > ft  # far points: the coordinates' rounding and the quadratic's floor
    v = K.violation(P)
    assert np.array_equal(K.contains(P), v <= T)


@pytest.mark.parametrize("bad", ["1e-9", [1e-9], float("nan"), True, 1j])
def test_bad_tolerance_is_a_typed_error(bad):
    K = pr.Ball([0.0, 0.0], 1.0)
    with pytest.raises(OptionError, match="tol"):
        K.contains([0.0, 0.0], tol=bad)


def test_paper_constraint_agrees_with_its_set():
    """proxreg_rl's closed-form membership uses the same default (its set's scale)."""
    from proxreg_rl.constraints import PaperConstraint

    c = PaperConstraint(3, 400.0)  # radius 20: scale 16, tolerance 1.6e-8
    assert c.tol == 1e-9 * pr.scale_of(c.set) == 1.6e-8
    rng = np.random.default_rng(0)
    u = rng.normal(size=(40, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    off = rng.choice([-5.0, -0.5, 0.5, 5.0], size=40)[:, None] * c.tol
    P = u * (20.0 + off)  # around the sphere ‖θ‖ = √k
    P[:, -1] = np.clip(P[:, -1], -15.0, None)
    assert np.array_equal(c.contains(P), c.set.contains(P))
    # the certified projection of a point in the hole is a member of both
    r = pr.project(c.set, np.array([0.5, 0.2, 0.1]))
    assert r.status is pr.Status.OPTIMAL
    assert c.contains(r.x[None])[0] and c.set.contains(r.x)


def test_a_polyhedral_set_gets_a_size_from_a_containing_box():
    """Half-spaces and polytopes alone have scale 1 (absolute 1e-9); a box containing the set
    gives it a size and relative tolerances without changing it (README's advice)."""
    A = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]])
    P = pr.Polytope(A, 1e3 * np.array([1.0, 1.0, 0.5]))  # a triangle of size ~1e3
    K = ~(pr.Polytope(A, 1e3 * np.array([0.3, 0.3, -0.1])))  # outside a smaller one
    S = P & K
    assert pr.scale_of(S) == 1.0
    lo, hi = np.array([-1.5e3, -1.5e3]), np.array([1.5e3, 1.5e3])  # contains P
    Sb = pr.Box(lo, hi) & S
    assert pr.scale_of(Sb) == 2048.0  # half-width 1500
    x = np.array([100.0, 120.0])
    r, rb = pr.project(S, x), pr.project(Sb, x)
    assert r.status is rb.status is pr.Status.OPTIMAL
    assert (r.feas_tol, rb.feas_tol) == (1e-9, 1e-9 * 2048.0)
    assert rb.distance == pytest.approx(r.distance, rel=1e-9)
    assert S.contains(rb.x, tol=rb.feas_tol) and Sb.contains(rb.x)


@pytest.mark.parametrize("t", [0.0, 1e4, 1e5, 1e6])
def test_flat_ellipsoid_hole_moved_far_is_certified(t):
    """A hole of semi-axes 1e-4 and 0.5 moved by ``t``: its violation at a point known to
    ulp(1e6) moves by √(λmax/λmin)·ulp = 5 000 ulp; the membership check allows that (and
    reports it), so the frame's right answer is kept (unseen5: UNKNOWN, no point, at 1e4–1e6)."""
    c = np.array([0.1, 0.2]) + t
    K = pr.Box(np.full(2, -1.0 + t), np.full(2, 1.0 + t)) - pr.Ellipsoid(c, np.diag([1e8, 4.0]))
    r = pr.project(K, c + np.array([0.0, 0.1]))
    assert r.status is pr.Status.OPTIMAL, r
    d0 = 1e-4 * np.sqrt(1 - 0.2 ** 2)  # the distance at t = 0: the hole's boundary at y = 0.1
    assert r.distance == pytest.approx(d0, rel=1e-5)
    assert K.contains(r.x) and K.contains(r.x, tol=r.feas_tol)
    assert r.feas_tol <= 1e-4 * max(1.0, t * 1e-6) * 0.1  # a floor, far below the hole's width
    T = membership_tols(K, r.x[None])[0]
    assert T == pytest.approx(membership_tol(K, r.x, 1e-9), rel=1e-9)
