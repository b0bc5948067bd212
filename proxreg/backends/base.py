"""The one signature every QP backend implements."""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

__all__ = ["QPStatus", "QPSolution"]


class QPStatus(enum.Enum):
    """What a backend says about a QP. ``FAILED`` is never read as infeasible."""

    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    FAILED = "failed"


@dataclass
class QPSolution:
    """The answer of a backend to ``min ½yᵀHy + fᵀy  s.t.  G y <= h,  A y = b``.

    ``lam`` (inequality multipliers, ``>= 0``) and ``nu`` (equality multipliers) follow the
    Lagrangian ``½yᵀHy + fᵀy + lamᵀ(G y - h) + nuᵀ(A y - b)``. For an infeasible problem a backend
    may return a Farkas ray in ``lam``/``nu`` (``Gᵀlam + Aᵀnu ≈ 0``, ``hᵀlam + bᵀnu < 0``). The
    engine never trusts these numbers: it evaluates the dual function at them itself.
    """

    status: QPStatus
    y: np.ndarray | None
    lam: np.ndarray | None
    nu: np.ndarray | None
    backend: str
