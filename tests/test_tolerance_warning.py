"""Default tolerances coarse against a small leaf are announced (:class:`proxreg.ToleranceWarning`).

The defaults are 1e-9 of the set's largest leaf; a 1e-3 obstacle in a 1e6 workspace is then
resolved to ~1e-3, its own size. The oracle: the nearest point of a box minus one ball from a
point inside the ball leaves it along the ray from the centre, ``r - |x - c|`` away.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import proxreg as pr


def _workspace(L, n=3):
    x = np.full(n, 0.3)
    c = x + 4e-4 * np.ones(n) / np.sqrt(n)
    return pr.Box(-L * np.ones(n), L * np.ones(n)) - pr.Ball(c, 1e-3), x, c


@pytest.mark.parametrize("L", [1e4, 1e6, 1e7])
def test_coarse_defaults_warn_once_per_set_and_explicit_tolerances_answer(L):
    K, x, c = _workspace(L)
    with pytest.warns(pr.ToleranceWarning, match="smallest leaf"):
        pr.project(K, x)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pr.project(K, x)  # once per set
        K.contains(x)
        r = pr.project(K, x, feas_tol=1e-12, abs_gap=1e-12)  # the remedy the warning names
    assert r.status is pr.Status.OPTIMAL
    assert abs(r.distance - 6e-4) <= 1e-11
    assert np.linalg.norm(r.x - c) >= 1e-3 - 1e-12


def test_contains_warns_first_too():
    K, x, _ = _workspace(1e6)
    with pytest.warns(pr.ToleranceWarning):
        K.contains(x)


@pytest.mark.parametrize("L", [1.0, 1e2])
def test_no_warning_when_the_defaults_resolve_every_leaf(L):
    K, x, _ = _workspace(L)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = pr.project(K, x)
        K.contains(x)
    assert r.status is pr.Status.OPTIMAL and abs(r.distance - 6e-4) <= 1e-9
