"""Double mass (DM): two masses in a chain of springs and dampers, force on mass 2."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from proxreg_rl.systems.base import System, TaskParams, linear_derivative

__all__ = ["DoubleSpringMass", "DoubleSpringMassParams", "double_spring_mass_derivative"]


@dataclasses.dataclass(frozen=True)
class DoubleSpringMassParams(TaskParams):
    """Per-task parameters of the double mass, each of shape ``(n_tasks,)``.

    Attributes
    ----------
    m1, m2 : numpy.ndarray
        Masses [kg], ``U[1, 7]`` and ``U[1, 10]``.
    k1, k2 : numpy.ndarray
        Spring constants [N/m], ``U[1, 5]`` and ``U[1, 7]``.
    d1, d2 : numpy.ndarray
        Damping constants [N s/m], ``U[0.01, 0.1]`` each.

    """

    RANGES: ClassVar = {
        "m1": (1.0, 7.0),
        "m2": (1.0, 10.0),
        "k1": (1.0, 5.0),
        "k2": (1.0, 7.0),
        "d1": (0.01, 0.1),
        "d2": (0.01, 0.1),
    }

    m1: np.ndarray
    m2: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    d1: np.ndarray
    d2: np.ndarray

    @property
    def A(self) -> np.ndarray:  # noqa: N802 - the conventional name of the state matrix
        """State matrix ``(n_tasks, 4, 4)`` of ``[p1, p2, v1, v2]``."""
        a = np.zeros((self.n_tasks, 4, 4))
        a[:, 0, 2] = 1.0
        a[:, 1, 3] = 1.0
        # m1 dv1 = -k1 p1 - d1 v1 + k2 (p2 - p1) + d2 (v2 - v1)
        a[:, 2, 0] = -(self.k1 + self.k2) / self.m1
        a[:, 2, 1] = self.k2 / self.m1
        a[:, 2, 2] = -(self.d1 + self.d2) / self.m1
        a[:, 2, 3] = self.d2 / self.m1
        # m2 dv2 = -k2 (p2 - p1) - d2 (v2 - v1) + u
        a[:, 3, 0] = self.k2 / self.m2
        a[:, 3, 1] = -self.k2 / self.m2
        a[:, 3, 2] = self.d2 / self.m2
        a[:, 3, 3] = -self.d2 / self.m2
        return a

    @property
    def B(self) -> np.ndarray:  # noqa: N802
        """Input matrix ``(n_tasks, 4, 1)``: the force acts on mass 2."""
        b = np.zeros((self.n_tasks, 4, 1))
        b[:, 3, 0] = 1.0 / self.m2
        return b


def double_spring_mass_derivative(
    state: np.ndarray, action: np.ndarray, params: DoubleSpringMassParams
) -> np.ndarray:
    """Return ``d[p1, p2, v1, v2]/dt`` of the double mass.

    Parameters
    ----------
    state : numpy.ndarray
        ``(n_tasks, ..., 4)``.
    action : numpy.ndarray
        ``(n_tasks, ..., 1)``: force on mass 2.
    params : DoubleSpringMassParams
        Per-task parameters.

    Returns
    -------
    numpy.ndarray
        ``(n_tasks, ..., 4)``.

    """
    return linear_derivative(state, action, params.A, params.B)


class DoubleSpringMass(System):
    r"""Double mass (DM): wall -(k1, d1)- mass 1 -(k2, d2)- mass 2, force on mass 2.

    State ``x = [p1, p2, v1, v2]`` (the authors' code order, not the seed's
    ``(x1, v1, x2, v2)``), action ``u`` (force on mass 2, dimension 1).

    Parameters
    ----------
    params : DoubleSpringMassParams
        Per-task masses, springs and dampers (the seed's Table 1 ranges).
    start_mean : array_like
        ``(n_tasks, 4)`` start means.

    Notes
    -----
    .. math::

        m_1 \dot v_1 = -k_1 p_1 - d_1 v_1 + k_2 (p_2 - p_1) + d_2 (v_2 - v_1), \\
        m_2 \dot v_2 = -k_2 (p_2 - p_1) - d_2 (v_2 - v_1) + u, \qquad \dot p_i = v_i .

    Choices (the README lists these model choices): the seed's ranges (wider than the
    code's), forward Euler at ``dt = 0.05``, no clipping, start means ``U[0, 5]^4``, goal 0.
    Euler can grow the open-loop state by up to about 6.5x over 150 steps.

    """

    name = "double_spring_mass"
    state_dim = 4
    action_dim = 1
    dt = 0.05
    integrator = "euler"
    start_high = 5.0
    Params = DoubleSpringMassParams
    physics = staticmethod(double_spring_mass_derivative)
