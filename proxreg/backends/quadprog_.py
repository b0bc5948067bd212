"""quadprog: Goldfarb–Idnani dual active set for small dense QPs."""

from __future__ import annotations

import numpy as np
import quadprog  # noqa: E402

from .base import QPSolution, QPStatus

NAME = "quadprog"
OPTIONS = frozenset()
"""``quadprog.solve_qp`` takes no options."""


def solve(H, f, G, h, A, b, **options) -> QPSolution:
    """Solve with ``quadprog.solve_qp`` (constraints ``Cᵀy >= d``, first ``meq`` equalities)."""
    m, p = G.shape[0], A.shape[0]
    C = np.vstack([A, -G]).T if m + p else np.zeros((H.shape[0], 0))
    d = np.concatenate([b, -h]) if m + p else np.zeros(0)
    try:
        y, _, _, _, lag, _ = quadprog.solve_qp(
            np.ascontiguousarray(H), -np.asarray(f), np.ascontiguousarray(C), d, p
        )
    except ValueError as exc:
        if "constraints are inconsistent" in str(exc):
            return QPSolution(QPStatus.INFEASIBLE, None, None, None, NAME)
        return QPSolution(QPStatus.FAILED, None, None, None, NAME)
    except (TypeError, ArithmeticError):  # only a solver failure
        return QPSolution(QPStatus.FAILED, None, None, None, NAME)
    lag = np.asarray(lag, dtype=float)
    # quadprog's multipliers are for Cᵀy >= d: equality part sign-flipped relative to ours
    return QPSolution(QPStatus.OPTIMAL, np.asarray(y), lag[p:], -lag[:p], NAME)
