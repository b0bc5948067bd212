"""Episodic Natural Actor-Critic (eNAC): the natural gradient by one least-squares fit."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

__all__ = ["ENACResult", "enac"]


@dataclasses.dataclass(frozen=True, repr=False)
class ENACResult:
    """The eNAC estimate for each task.

    Attributes
    ----------
    natural_gradient : numpy.ndarray
        ``(n_tasks, d)`` (``(d,)`` for unbatched input): ``w``, the natural-gradient estimate.
    baseline : numpy.ndarray
        ``(n_tasks,)`` (``()`` unbatched): ``J``, the constant baseline of the regression.
    rank : numpy.ndarray
        ``(n_tasks,)`` int (``()`` unbatched): rank of the regression matrix ``[psi, 1]``;
        below ``d + 1`` the estimate is not unique (``lstsq`` returns the minimum-norm one).
    fisher : numpy.ndarray
        ``(n_tasks, d, d)`` (``(d, d)`` unbatched): ``F = (1/E) sum_e psi_e psi_e^T``.

    """

    natural_gradient: np.ndarray
    baseline: np.ndarray
    rank: np.ndarray
    fisher: np.ndarray

    @property
    def full_rank(self) -> np.ndarray:
        """Whether the regression matrix has full column rank ``d + 1``, per task."""
        return self.rank == self.natural_gradient.shape[-1] + 1

    def __repr__(self) -> str:
        return (
            f"ENACResult(natural_gradient shape={self.natural_gradient.shape}, "
            f"rank={np.asarray(self.rank).tolist()}, d={self.natural_gradient.shape[-1]})"
        )


def _enac_iv(psi: Any, returns: Any) -> tuple[np.ndarray, np.ndarray, bool]:
    psi = np.asarray(psi, dtype=float)
    returns = np.asarray(returns, dtype=float)
    if psi.ndim not in (2, 3):
        raise ValueError(f"`psi` must have shape (n_tasks, E, d) or (E, d), got {psi.shape}")
    batched = psi.ndim == 3
    if not batched:
        psi, returns = psi[None], returns[None]
    if returns.shape != psi.shape[:2]:
        expected = psi.shape[:2] if batched else psi.shape[1:2]
        got = returns.shape if batched else returns.shape[1:]
        raise ValueError(f"`returns` must have shape {expected} to match `psi`, got {got}")
    if psi.shape[1] == 0 or psi.shape[2] == 0:
        raise ValueError(f"`psi` must have at least one episode and one parameter, got {psi.shape}")
    if not np.all(np.isfinite(psi)):
        raise ValueError("`psi` must be finite")
    if not np.all(np.isfinite(returns)):
        raise ValueError("`returns` must be finite")
    return psi, returns, batched


def enac(psi: Any, returns: Any) -> ENACResult:
    r"""Estimate the natural gradient by the eNAC regression ``R_e ~ psi_e^T w + J``.

    Parameters
    ----------
    psi : array_like
        ``(n_tasks, E, d)`` or ``(E, d)``: per-episode discounted sums of scores.
    returns : array_like
        ``(n_tasks, E)`` or ``(E,)``: per-episode discounted returns.

    Returns
    -------
    ENACResult
        ``w``, ``J``, the rank of ``[psi, 1]`` and the Fisher estimate, batched like the
        input.

    Notes
    -----
    Per task, the rows :math:`\Phi_e = [\psi_e^\top, 1]` are stacked and

    .. math::

        \begin{pmatrix} w \\ J \end{pmatrix} = \arg\min \lVert \Phi (w; J) - R \rVert_2

    is solved by :func:`numpy.linalg.lstsq` (minimum-norm solution when rank deficient).
    For conditioning each ``psi`` column is first divided by its root mean square (columns
    that are all zero are left alone); this changes neither the solution nor the rank. In
    the population limit ``w = Cov(psi)^{-1} Cov(psi, R)``, the natural gradient
    ``F^{-1} grad J`` when ``E[psi] = 0``. The Fisher estimate is
    :math:`\hat F = \frac1E \sum_e \psi_e \psi_e^\top`.

    """
    psi, returns, batched = _enac_iv(psi, returns)
    n_tasks, n_episodes, d = psi.shape
    scale = np.sqrt(np.mean(psi**2, axis=1))  # (n_tasks, d)
    scale[scale == 0.0] = 1.0
    design = np.concatenate([psi / scale[:, None, :], np.ones((n_tasks, n_episodes, 1))], -1)
    w = np.empty((n_tasks, d))
    baseline = np.empty(n_tasks)
    rank = np.empty(n_tasks, dtype=int)
    for k in range(n_tasks):  # lstsq has no stacked form; n_tasks is small
        sol, _, rank[k], _ = np.linalg.lstsq(design[k], returns[k], rcond=None)
        w[k] = sol[:d] / scale[k]
        baseline[k] = sol[d]
    fisher = np.einsum("kei,kej->kij", psi, psi) / n_episodes
    if not batched:
        return ENACResult(w[0], baseline[0], rank[0], fisher[0])
    return ENACResult(w, baseline, rank, fisher)
