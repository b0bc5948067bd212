"""Default tolerances too coarse for a small leaf are announced (`proxreg.ToleranceWarning`).

The defaults are 1e-9 of the set's largest leaf. A set whose smallest leaf is below 1e-6 of its
largest is resolved to its smallest leaf instead, down to ``proxreg._frame.FINE`` (2^-42) of its
largest: a set of flat leaves (balls, boxes, half-spaces, polytopes: answers exactly on faces and
spheres) directly, a set with curved leaves through the set localised to the point
(``proxreg._frame.project_localised``). Beyond that (a 1e-3 obstacle in a 1e7 workspace) the
first call warns. The oracle: the nearest point of a box minus one ball from a point inside the
ball leaves it along the ray from the centre, ``r - |x - c|`` away; minus an ellipsoid, the same
set at size 1 (where the defaults resolve every leaf).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import proxreg as pr
from proxreg._frame import FINE, scale_of

N = 3
X = np.full(N, 0.3)
C = X + 4e-4 * np.ones(N) / np.sqrt(N)
SHAPE = np.diag([1.0, 2.0, 0.5]) * 1e6  # semi-axes 1e-3, 7.1e-4, 1.4e-3


def _box(L):
    return pr.Box(-L * np.ones(N), L * np.ones(N))


@pytest.mark.parametrize("L", [1e4, 1e6, 1e8])
def test_flat_sets_are_resolved_to_their_smallest_leaf_by_default(L):
    K = _box(L) - pr.Ball(C, 1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error", pr.ToleranceWarning)  # 1e4, 1e6: fine enough, no warning
        if L > 1e7:
            warnings.simplefilter("ignore", pr.ToleranceWarning)
        r = pr.project(K, X)
        inside = K.contains(X)
    assert not inside  # 6e-4 deep in the obstacle
    assert r.status is pr.Status.OPTIMAL
    assert r.feas_tol == max(1e-9 * 2.0 ** -10, FINE * scale_of(K))
    assert abs(r.distance - 6e-4) <= r.abs_gap
    assert np.linalg.norm(r.x - C) >= 1e-3 - r.feas_tol
    assert K.contains(r.x)


@pytest.mark.parametrize("L", [1e4, 1e6])
def test_curved_sets_are_resolved_to_their_smallest_leaf_by_default(L):
    K = _box(L) - pr.Ellipsoid(C, SHAPE)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # resolved: no warning
        r = pr.project(K, X)
        inside = K.contains(X)
    assert not inside  # 6e-4 deep in the obstacle (the coarse default took it for a member)
    assert r.status is pr.Status.OPTIMAL
    assert r.feas_tol == max(1e-9 * 2.0 ** -10, FINE * scale_of(K))
    r1 = pr.project(_box(1.0) - pr.Ellipsoid(C, SHAPE), X)  # the same set at size 1
    assert abs(r.distance - r1.distance) <= r.abs_gap + 1e-12
    assert r.lower_bound <= r1.distance + 1e-12
    assert pr.Ellipsoid(C, SHAPE).violation(r.x) >= -r.feas_tol  # out of the obstacle
    assert K.contains(r.x)


@pytest.mark.parametrize("L", [1e7, 1e8])
def test_curved_sets_warn_once_and_explicit_tolerances_answer(L):
    K = _box(L) - pr.Ellipsoid(C, SHAPE)
    with pytest.warns(pr.ToleranceWarning, match="smallest leaf"):
        pr.project(K, X)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pr.project(K, X)  # once per set
        K.contains(X)
        r = pr.project(K, X, feas_tol=1e-12, abs_gap=1e-12)  # the remedy the warning names
    assert r.status is pr.Status.OPTIMAL
    # the same set at size 1 (every leaf resolved by the defaults) gives the same distance
    r1 = pr.project(_box(1.0) - pr.Ellipsoid(C, SHAPE), X)
    assert r1.status is pr.Status.OPTIMAL and 0 < r1.distance < 6e-4 + 1e-12
    assert abs(r.distance - r1.distance) <= 1e-11
    assert pr.Ellipsoid(C, SHAPE).violation(r.x) >= -1e-12  # out of the obstacle


def test_contains_warns_first_too():
    K = _box(1e7) - pr.Ellipsoid(C, SHAPE)
    with pytest.warns(pr.ToleranceWarning):
        K.contains(X)


def test_a_flat_set_beyond_the_finest_default_still_warns():
    K = _box(1e11) - pr.Ball(C, 1e-3)  # FINE·s = 0.03: coarser than the obstacle
    with pytest.warns(pr.ToleranceWarning, match="finest its largest leaf allows"):
        pr.project(K, X)


@pytest.mark.parametrize("L", [1.0, 1e2])
def test_no_warning_when_the_defaults_resolve_every_leaf(L):
    for K in (_box(L) - pr.Ball(C, 1e-3), _box(L) - pr.Ellipsoid(C, SHAPE)):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            r = pr.project(K, X)
            K.contains(X)
        assert r.status is pr.Status.OPTIMAL
        assert r.feas_tol == 1e-9 * scale_of(K)  # the plain default
    r = pr.project(_box(L) - pr.Ball(C, 1e-3), X)
    assert abs(r.distance - 6e-4) <= 1e-9
