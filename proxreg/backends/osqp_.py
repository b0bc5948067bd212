"""OSQP: an operator-splitting solver, for large sparse problems (low accuracy by default)."""

from __future__ import annotations

import numpy as np
import osqp  # noqa: E402
import scipy.sparse as sp

from .base import QPSolution, QPStatus

NAME = "osqp"
OPTIONS = frozenset({
    "rho", "sigma", "scaling", "adaptive_rho", "adaptive_rho_interval", "adaptive_rho_tolerance",
    "adaptive_rho_fraction", "max_iter", "eps_abs", "eps_rel", "eps_prim_inf", "eps_dual_inf",
    "alpha", "linsys_solver", "delta", "polishing", "polish_refine_iter", "verbose",
    "scaled_termination", "check_termination", "warm_starting", "time_limit"})
"""The settings of ``osqp.OSQP.setup`` that ``backend_options`` may set."""


def solve(H, f, G, h, A, b, **options) -> QPSolution:
    """Solve with OSQP: ``l <= M y <= u``; polished, tight tolerances unless overridden."""
    m, p = G.shape[0], A.shape[0]
    n = H.shape[0]
    M = sp.csc_matrix(np.vstack([G, A])) if m + p else sp.csc_matrix((0, n))
    lo = np.concatenate([np.full(m, -np.inf), b])
    hi = np.concatenate([h, b])
    opts = {"verbose": False, "eps_abs": 1e-10, "eps_rel": 1e-10, "polishing": False,
            "max_iter": 20000}
    opts.update(options)
    try:
        solver = osqp.OSQP()
        solver.setup(sp.csc_matrix(np.triu(H)), np.asarray(f, dtype=float), M, lo, hi, **opts)
        res = solver.solve(raise_error=False)
    except (ValueError, TypeError, ArithmeticError, RuntimeError):  # only a solver failure
        return QPSolution(QPStatus.FAILED, None, None, None, NAME)
    st = str(res.info.status).lower()
    if "solved" in st and "inaccurate" not in st:
        yd = np.asarray(res.y, dtype=float)
        return QPSolution(QPStatus.OPTIMAL, np.asarray(res.x, dtype=float), np.maximum(yd[:m], 0),
                          yd[m:], NAME)
    if "primal infeasible" in st:
        return QPSolution(QPStatus.INFEASIBLE, None, None, None, NAME)
    return QPSolution(QPStatus.FAILED, None, None, None, NAME)
