"""Many ellipsoid leaves are evaluated stacked: the membership plan's ellipsoid group and the
membership floor of :func:`proxreg._frame.membership_tol` broadcast the leaves' data instead of
looping over them (a union of 500 ellipsoids spent two thirds of a projection there).

Oracles: each leaf's own :meth:`Ellipsoid._violation` (to the bit), the leaf's formula in exact
rationals (``test_membership_floor._exact_violation``) for the floor, and the distance to each
leaf from the secular equation in 50-digit arithmetic (``test_leaf10_violation``) for the
projection onto the union.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_leaf10_violation import _eccentric, _signed_distance
from test_membership_floor import _exact_violation

import proxreg as pr
from proxreg import _frame
from proxreg.sets.membership import plan_of


def _field(rng, n, m, scale=1.0, shift=0.0):
    E = []
    for _ in range(m):
        e, _, _ = _eccentric(rng, n)
        E.append(pr.Ellipsoid(e.center * scale + shift, e.shape / scale**2))
    return E


def _near_boundaries(rng, E, k):
    """Points at 1e-15 … 1 (relative) from the boundary of random leaves, in and out."""
    out = []
    for _ in range(k):
        e = E[int(rng.integers(len(E)))]
        u = rng.standard_normal(e.dim)
        u /= math.sqrt(u @ e.shape @ u)
        out.append(e.center + u * (1 + rng.choice([-1, 1]) * 10 ** rng.uniform(-15, 0)))
    return np.array(out)


@pytest.mark.parametrize("n", [2, 3, 9])
def test_the_ellipsoid_group_is_each_leafs_own_violation_to_the_bit(n):
    rng = np.random.default_rng([11, n])
    for scale, shift in [(1.0, 0.0), (1e-3, 0.0), (1e3, 1e6)]:
        E = _field(rng, n, 12, scale, shift)
        K = pr.Union(*E) - pr.Ellipsoid(E[0].center, E[0].shape * 4.0)
        X = np.vstack([_near_boundaries(rng, E, 16), E[1].center[None],
                       E[2].center + 1e6 * scale])  # a centre, and far (the accurate path)
        plan = plan_of(K)
        assert any(type(g).__name__ == "_Ellipsoids" for g in plan.groups)
        V = plan.leaf_values(X)
        ref = np.column_stack([e._violation(X) for e in E] + [
            -pr.Ellipsoid(E[0].center, E[0].shape * 4.0)._violation(X)])
        got = np.column_stack([V[:, j] for j in range(V.shape[1])])
        assert np.array_equal(np.sort(got, axis=1), np.sort(ref, axis=1))
        W = K.violation(X)
        for i in range(len(X)):  # one row: the same numbers
            assert np.array_equal(plan.leaf_values(X[i:i + 1])[0], V[i])
            assert plan.one(X[i:i + 1]) == W[i]


@pytest.mark.parametrize("seed", range(3))
def test_the_stacked_floor_bounds_every_leafs_error(seed):
    """Each leaf's float violation against the same formula in exact rationals, within that
    leaf's stacked floor; and the floor is the loop's within rounding."""
    rng = np.random.default_rng([11, 7, seed])
    n = int(rng.integers(2, 6))
    E = _field(rng, n, 10)
    K = pr.Union(*E)
    st = _frame._ellipsoid_stack(K)
    for y in _near_boundaries(rng, E, 25):
        fl = _frame._ellipsoid_floors(y, st)
        loop = np.array([_frame._ellipsoid_floor(y[None], e)[0] for e in _frame._ellipsoids(K)])
        assert np.allclose(fl, loop, rtol=0.5, atol=0.0)
        for j, e in enumerate(E):
            err = abs(float(e._violation(y[None])[0]) - _exact_violation(e, y))
            assert err <= fl[j], (j, err, fl[j])
        assert _frame.membership_tol(K, y, 0.0) == pytest.approx(float(fl.max()), rel=1e-12)


def test_a_union_of_many_ellipsoids_is_projected_at_the_nearest_leafs_distance():
    rng = np.random.default_rng([11, 500])
    n = 3
    E = [pr.Ellipsoid(rng.uniform(-10, 10, n), _eccentric(rng, n)[0].shape * 0 + np.diag(
        1 / rng.uniform(0.3, 1.0, n) ** 2)) for _ in range(24)]
    K = pr.Union(*E)
    for x in rng.uniform(-10, 10, (3, n)):
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
        # the nearest leaf is among those whose bounding ball (a lower bound on the
        # distance) is within the least violation (an upper bound)
        vmin = min(float(e.violation(x)[0]) for e in E)
        near = [e for e in E if np.linalg.norm(x - e.center)
                - 1 / math.sqrt(np.linalg.eigvalsh(e.shape)[0]) <= vmin + 1e-9]
        d = min(_signed_distance(e, x, dps=30) for e in near)
        d = max(d, 0.0)
        assert abs(r.distance - d) <= 1e-7 * (1 + d)
        assert r.lower_bound <= d + 1e-9 * (1 + d)
        assert K.contains(r.x)
