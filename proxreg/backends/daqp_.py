"""daqp: a dual active-set solver for small dense QPs (the default; about 5 µs per call here)."""

from __future__ import annotations

import daqp  # noqa: E402  (ImportError handled by the registry)
import numpy as np

from .base import QPSolution, QPStatus

NAME = "daqp"
_INF = 1e30
_DEFAULTS = {"primal_tol": 1e-11, "dual_tol": 1e-12}
OPTIONS = frozenset({
    "primal_tol", "dual_tol", "zero_tol", "pivot_tol", "progress_tol", "cycle_tol", "iter_limit",
    "fval_bound", "eps_prox", "eta_prox", "rho_soft", "w_soft", "rel_subopt", "abs_subopt",
    "sing_tol", "refactor_tol", "time_limit", "eq_reduction", "presolve"})
"""The keyword arguments of ``daqp.solve`` that ``backend_options`` may set."""
"""daqp's own default primal tolerance (1e-6) is too loose for certified bounds."""


_FIXED: dict = {}  # (m, p) -> (lower bounds of the inequality rows, sense flags); daqp
# needs writable buffers but does not write these (checked after each call in the tests)


def _fixed(m: int, p: int):
    out = _FIXED.get((m, p))
    if out is None:
        bl = np.full(m, -_INF)
        sense = np.zeros(m + p, dtype=np.int32)
        sense[m:] = 5
        out = (bl, sense)
        if len(_FIXED) < 4096:
            _FIXED[(m, p)] = out
    return out


def solve(H, f, G, h, A, b, **options) -> QPSolution:
    """Solve the QP with ``daqp.solve``; equality rows use daqp's sense flag 5."""
    m, p = G.shape[0], A.shape[0]
    M = np.vstack([G, A]) if p else G
    bu = np.concatenate([h, b]) if p else h
    bl0, sense = _fixed(m, p)
    bl = np.concatenate([bl0, b]) if p else bl0
    if m + p == 0:
        y = np.linalg.solve(H, -f)
        return QPSolution(QPStatus.OPTIMAL, y, np.zeros(0), np.zeros(0), NAME)
    try:
        y, _, flag, info = daqp.solve(
            np.ascontiguousarray(H), np.ascontiguousarray(f), np.ascontiguousarray(M),
            np.ascontiguousarray(bu), bl, sense, **({**_DEFAULTS, **options} if options
                                                   else _DEFAULTS)
        )
    except (ValueError, TypeError, ArithmeticError):  # a failure, never "infeasible"
        return QPSolution(QPStatus.FAILED, None, None, None, NAME)
    if flag == 1 or flag == 2:
        lam = np.asarray(info["lam"], dtype=float)
        return QPSolution(QPStatus.OPTIMAL, np.asarray(y, dtype=float), lam[:m], lam[m:], NAME)
    if flag == -1:
        return QPSolution(QPStatus.INFEASIBLE, None, None, None, NAME)
    return QPSolution(QPStatus.FAILED, None, None, None, NAME)
