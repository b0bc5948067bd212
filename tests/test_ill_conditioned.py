"""Tiny projections in ill-conditioned metrics (as PNAC's Fisher matrices produce).

Regression for a loss of certificates: the dual bound used to be computed as ½xᵀWx minus terms
of the same size, which cancelled when the distance was ~1e-4 and cond(W) ~1e5–1e6.
"""

import math

import numpy as np
import pytest

import proxreg as pr


def _fisher_like(rng, n, cond):
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    w = np.logspace(-math.log10(cond), 0.0, n)
    return (V * w) @ V.T


def _cylinder_and_halfspace(n, k):
    Q = np.diag([1.0] * (n - 1) + [0.0])
    return pr.Quadratic(Q, c=-k) & pr.Halfspace(-np.eye(n)[-1], math.sqrt(k))


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("cond", [1e3, 1e5, 1e6])
def test_tiny_projection_in_an_ill_conditioned_metric_is_certified(seed, cond):
    rng = np.random.default_rng(seed)
    n, k = 8, 1.7
    K = _cylinder_and_halfspace(n, k)
    G = _fisher_like(rng, n, cond)
    head = rng.normal(size=n - 1)
    head *= math.sqrt(k) / np.linalg.norm(head) * (1 + 1e-4)  # just outside the cylinder
    x = np.concatenate([head, [rng.uniform(-1.0, 1.0)]])
    r = pr.project(K, x, metric=G)
    assert r.status is pr.Status.OPTIMAL, r
    assert K.contains(r.x, tol=1e-9)
    # independent reference: the KKT system itself. The half-space is inactive (x_n > -√k and
    # the answer keeps it), so y(μ) = (G + 2μD)⁻¹ G x with D = diag(1,…,1,0), and μ is the root of
    # ‖y(μ)_{1:n-1}‖² = k, found by brentq. (A conic solver is not precise enough here: at these
    # distances its 1e-12 objective tolerance is a 1e-3 relative error on the distance.)
    from scipy.optimize import brentq

    D = np.diag([1.0] * (n - 1) + [0.0])

    def y_of(mu):
        return np.linalg.solve(G + 2.0 * mu * D, G @ x)

    mu = brentq(lambda m: float(np.sum(y_of(m)[:-1] ** 2)) - k, 0.0, 1e3, xtol=1e-300,
                rtol=1e-15, maxiter=500)
    y = y_of(mu)
    assert y[-1] >= -math.sqrt(k)
    d = y - x
    ref = math.sqrt(float(d @ G @ d))
    assert r.lower_bound <= ref * (1 + 1e-7)
    assert r.distance == pytest.approx(ref, rel=1e-6)


@pytest.mark.parametrize("scale", [1e-7, 1e-5, 1e-3, 1.0, 1e3, 1e5])
@pytest.mark.parametrize("point", [(1.1, 1.05), (0.1, 0.05), (-0.3, 0.2)])
def test_certificates_close_at_every_scale(scale, point):
    """Regression: an absolute 1e-13 margin on ½d² kept sets of scale < 1e-4 from certifying.

    Oracle: a box minus a ball scaled by ``scale``; the distance scales with it, so it equals
    ``scale`` times the unit-scale distance (computed in closed form for these points).
    """
    K = pr.Box([-scale, -scale], [scale, scale]) - pr.Ball([0.0, 0.0], 0.5 * scale)
    p = np.array(point)
    if np.all(np.abs(p) <= 1) and np.linalg.norm(p) < 0.5:  # inside the hole: radial exit
        unit = 0.5 - np.linalg.norm(p)
    else:  # outside the box (nearest box point is outside the ball), or already inside K
        q = np.clip(p, -1, 1)
        unit = float(np.linalg.norm(q - p))
    r = pr.project(K, p * scale, feas_tol=1e-12 * scale, abs_gap=1e-12 * scale)
    assert r.status is pr.Status.OPTIMAL, r
    assert r.distance == pytest.approx(unit * scale, rel=1e-9, abs=1e-15)
    assert r.lower_bound <= unit * scale * (1 + 1e-12)
