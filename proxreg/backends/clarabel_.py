"""Clarabel: an interior-point conic solver; robust, and it returns infeasibility certificates."""

from __future__ import annotations

import clarabel  # noqa: E402
import numpy as np
import scipy.sparse as sp

from .base import QPSolution, QPStatus

NAME = "clarabel"
OPTIONS = frozenset(a for a in dir(clarabel.DefaultSettings()) if not a.startswith("_"))
"""The attributes of ``clarabel.DefaultSettings`` that ``backend_options`` may set."""


def solve(H, f, G, h, A, b, **options) -> QPSolution:
    """Solve with Clarabel.

    Clarabel's constraints are ``A y + s = b`` with ``s`` in the zero cone (equalities) and
    ``s >= 0``.
    """
    m, p = G.shape[0], A.shape[0]
    n = H.shape[0]
    M = sp.csc_matrix(np.vstack([A, G])) if m + p else sp.csc_matrix((0, n))
    rhs = np.concatenate([b, h])
    cones = []
    if p:
        cones.append(clarabel.ZeroConeT(p))
    if m:
        cones.append(clarabel.NonnegativeConeT(m))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    # Clarabel's defaults (1e-8) are too loose for certified bounds at rel_gap 1e-7
    settings.tol_gap_abs = settings.tol_gap_rel = 1e-12
    settings.tol_feas = settings.tol_ktratio = 1e-12
    for k, v in options.items():
        setattr(settings, k, v)
    try:
        solver = clarabel.DefaultSolver(sp.csc_matrix(np.triu(H)), np.asarray(f, dtype=float),
                                        M, rhs, cones, settings)
        sol = solver.solve()
    except (ValueError, TypeError, ArithmeticError, RuntimeError):  # only a solver failure
        return QPSolution(QPStatus.FAILED, None, None, None, NAME)
    z = np.asarray(sol.z, dtype=float)
    status = str(sol.status)
    if status in ("Solved", "AlmostSolved"):
        return QPSolution(QPStatus.OPTIMAL, np.asarray(sol.x, dtype=float), z[p:], z[:p], NAME)
    if status in ("PrimalInfeasible", "AlmostPrimalInfeasible"):
        return QPSolution(QPStatus.INFEASIBLE, None, z[p:], z[:p], NAME)
    return QPSolution(QPStatus.FAILED, None, None, None, NAME)
