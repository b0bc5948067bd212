from fractions import Fraction as F

import numpy as np
import pytest

from proxreg.engine.oracle import Objective, dual_bound


def _exact_min(x, c, r2, mu):
    """min over y of ½‖y - x‖² - μ(‖y - c‖² - r2), exactly (Fractions of the float inputs)."""
    x = [F(v) for v in x]
    c = [F(v) for v in c]
    mu, r2 = F(mu), F(r2)
    h = 1 - 2 * mu  # Hessian (1 - 2μ) I
    y = [(xi - 2 * mu * ci) / h for xi, ci in zip(x, c, strict=True)]
    return sum((yi - xi) ** 2 for yi, xi in zip(y, x, strict=True)) / 2 - mu * (
        sum((yi - ci) ** 2 for yi, ci in zip(y, c, strict=True)) - r2)


@pytest.mark.parametrize("seed", range(40))
def test_lagrangian_bound_margin_covers_the_rounding_of_cancelling_terms(seed):
    """A tiny hole away from the origin: the terms ‖c‖² and r² cancel in the constraint.

    The bound evaluated by proxreg in floating point must not exceed the exact minimum of the
    Lagrangian (computed in rational arithmetic from the same float inputs).
    """
    rng = np.random.default_rng(seed)
    n = 2
    c = np.array([0.5, 0.0]) + rng.uniform(-0.1, 0.1, n)
    r = 1e-8 * rng.uniform(0.5, 2.0)
    x = c + rng.uniform(-1, 1, n) * r * 0.5
    mu = float(rng.uniform(0.05, 0.45))
    Q, q, cc = np.eye(n), -2.0 * c, float(c @ c - r * r)  # g = yᵀy - 2cᵀy + ‖c‖² - r²
    obj = Objective(np.eye(n), x, stack=(np.array([-mu]), Q[None], q[None], np.array([cc])))
    y0 = np.linalg.solve(obj.H, -obj.f)
    z = np.zeros((0, n))
    bnd = dual_bound(obj, z, np.zeros(0), z, np.zeros(0), np.zeros(0), np.zeros(0), y0)
    exact = _exact_min(x, c, F(c[0]) ** 2 + F(c[1]) ** 2 - F(cc), mu)
    assert F(bnd) <= exact
