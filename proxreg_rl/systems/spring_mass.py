"""Simple mass (SM): a spring-mass-damper pushed by a force."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from proxreg_rl.systems.base import System, TaskParams, linear_derivative

__all__ = ["SpringMass", "SpringMassParams", "spring_mass_derivative"]


@dataclasses.dataclass(frozen=True)
class SpringMassParams(TaskParams):
    """Per-task parameters of the simple mass, each of shape ``(n_tasks,)``.

    Attributes
    ----------
    m : numpy.ndarray
        Mass [kg], ``U[3, 5]``.
    k : numpy.ndarray
        Spring constant [N/m], ``U[1, 7]``.
    d : numpy.ndarray
        Damping constant [N s/m], ``U[0.01, 0.1]``.

    """

    RANGES: ClassVar = {"m": (3.0, 5.0), "k": (1.0, 7.0), "d": (0.01, 0.1)}

    m: np.ndarray
    k: np.ndarray
    d: np.ndarray

    @property
    def A(self) -> np.ndarray:  # noqa: N802 - the conventional name of the state matrix
        """State matrix ``(n_tasks, 2, 2)`` of ``[p, v]``."""
        a = np.zeros((self.n_tasks, 2, 2))
        a[:, 0, 1] = 1.0
        a[:, 1, 0] = -self.k / self.m
        a[:, 1, 1] = -self.d / self.m
        return a

    @property
    def B(self) -> np.ndarray:  # noqa: N802
        """Input matrix ``(n_tasks, 2, 1)``."""
        b = np.zeros((self.n_tasks, 2, 1))
        b[:, 1, 0] = 1.0 / self.m
        return b


def spring_mass_derivative(
    state: np.ndarray, action: np.ndarray, params: SpringMassParams
) -> np.ndarray:
    """Return ``d[p, v]/dt`` of the simple mass.

    Parameters
    ----------
    state : numpy.ndarray
        ``(n_tasks, ..., 2)``: position and velocity.
    action : numpy.ndarray
        ``(n_tasks, ..., 1)``: force.
    params : SpringMassParams
        Per-task parameters.

    Returns
    -------
    numpy.ndarray
        ``(n_tasks, ..., 2)``.

    """
    return linear_derivative(state, action, params.A, params.B)


class SpringMass(System):
    r"""Simple mass (SM): a mass on a spring and damper, pushed by a force.

    State ``x = [p, v]`` (position, velocity), action ``u`` (a force, dimension 1).

    Parameters
    ----------
    params : SpringMassParams
        Per-task ``m``, ``k``, ``d`` (the seed's Table 1 ranges).
    start_mean : array_like
        ``(n_tasks, 2)`` start means.

    Notes
    -----
    .. math::

        \dot p = v, \qquad \dot v = (u - k p - d v) / m .

    Choices (the README lists these model choices): forward Euler at ``dt = 0.05``;
    after each step ``p`` is clipped to ``[-20, 20]``; start means ``U[0, 2]^2``; goal 0.
    Euler at this step adds a little energy (spectral radius of ``I + dt A`` up to about
    1.003), kept to match the authors' code.

    """

    name = "spring_mass"
    state_dim = 2
    action_dim = 1
    dt = 0.05
    integrator = "euler"
    start_high = 2.0
    clip: ClassVar = {0: 20.0}
    Params = SpringMassParams
    physics = staticmethod(spring_mass_derivative)
