"""Bicycle (BK): the Astrom-type second-order lean model with a fixed rider."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from proxreg_rl.systems.base import System, TaskParams, linear_derivative
from proxreg_rl.systems.cartpole import GRAVITY

__all__ = ["Bicycle", "BicycleParams", "bicycle_derivative"]


@dataclasses.dataclass(frozen=True)
class BicycleParams(TaskParams):
    """Per-task parameters of the bicycle, each of shape ``(n_tasks,)``.

    Attributes
    ----------
    m : numpy.ndarray
        Total mass [kg], ``U[10, 14]``.
    a : numpy.ndarray
        Horizontal distance rear contact to centre of mass [m], ``U[0.2, 0.6]``.
    h : numpy.ndarray
        Height of the centre of mass [m], ``U[0.4, 0.8]``.
    b : numpy.ndarray
        Wheelbase [m], ``U[0.4, 0.8]``.
    c : numpy.ndarray
        Trail [m], ``U[0.1, 1]``.
    lam : numpy.ndarray
        Head angle [rad], ``U[pi/3, 8 pi/18]``.
    speed : numpy.ndarray
        Forward speed ``V`` [m/s], fixed at 20.

    """

    RANGES: ClassVar = {
        "m": (10.0, 14.0),
        "a": (0.2, 0.6),
        "h": (0.4, 0.8),
        "b": (0.4, 0.8),
        "c": (0.1, 1.0),
        "lam": (np.pi / 3.0, 8.0 * np.pi / 18.0),
    }
    FIXED: ClassVar = {"speed": 20.0}

    m: np.ndarray
    a: np.ndarray
    h: np.ndarray
    b: np.ndarray
    c: np.ndarray
    lam: np.ndarray
    speed: np.ndarray

    @property
    def J(self) -> np.ndarray:  # noqa: N802 - the model's name
        """Lean inertia ``m h^2``."""
        return self.m * self.h**2

    @property
    def D(self) -> np.ndarray:  # noqa: N802 - the model's name
        """Product of inertia ``m a h``."""
        return self.m * self.a * self.h

    @property
    def Gamma(self) -> np.ndarray:  # noqa: N802 - the model's name
        """``V^2 sin(lambda) - b g cos(lambda)``."""
        return self.speed**2 * np.sin(self.lam) - self.b * GRAVITY * np.cos(self.lam)

    @property
    def A(self) -> np.ndarray:  # noqa: N802 - the conventional name of the state matrix
        """State matrix ``(n_tasks, 2, 2)`` of ``[phi, phi_dot]``."""
        g, v, gam = GRAVITY, self.speed, self.Gamma
        lean = self.b * self.h * np.cos(self.lam) - self.a * self.c * np.sin(self.lam)
        a = np.zeros((self.n_tasks, 2, 2))
        a[:, 0, 1] = 1.0
        a[:, 1, 0] = -self.m * g**2 * lean / (gam * self.J)
        a[:, 1, 1] = -self.D * v * g / (gam * self.J)
        return a

    @property
    def B(self) -> np.ndarray:  # noqa: N802
        """Input matrix ``(n_tasks, 2, 2)`` for the action ``[T, T_dot]``."""
        g, v, gam, ac = GRAVITY, self.speed, self.Gamma, self.a * self.c
        b = np.zeros((self.n_tasks, 2, 2))
        b[:, 1, 0] = self.b * (v**2 * self.h - ac * g) / (ac * gam * self.J)
        b[:, 1, 1] = self.D * v * self.b / (ac * self.m * gam * self.J)
        return b


def bicycle_derivative(state: np.ndarray, action: np.ndarray, params: BicycleParams) -> np.ndarray:
    """Return ``d[phi, phi_dot]/dt`` of the bicycle.

    Parameters
    ----------
    state : numpy.ndarray
        ``(n_tasks, ..., 2)``: lean angle and rate.
    action : numpy.ndarray
        ``(n_tasks, ..., 2)``: handlebar torque ``T`` and its rate ``T_dot``.
    params : BicycleParams
        Per-task parameters.

    Returns
    -------
    numpy.ndarray
        ``(n_tasks, ..., 2)``.

    """
    return linear_derivative(state, action, params.A, params.B)


class Bicycle(System):
    r"""Bicycle (BK) with a fixed rider and constant speed: the lean dynamics.

    State ``x = [phi, phi_dot]`` (lean angle and rate), action ``[T, T_dot]`` (handlebar
    torque and its rate, treated as two independent inputs as in the authors' code, so the
    linear policy has 4 gains).

    Parameters
    ----------
    params : BicycleParams
        Per-task geometry, mass and head angle; ``V = 20``.
    start_mean : array_like
        ``(n_tasks, 2)`` start means.

    Notes
    -----
    With :math:`J = m h^2`, :math:`D = m a h`, :math:`\Gamma = V^2 \sin\lambda - b g
    \cos\lambda`:

    .. math::

        J \ddot\phi = -\frac{D V g}{\Gamma} \dot\phi
            - \frac{m g^2 (b h \cos\lambda - a c \sin\lambda)}{\Gamma} \phi
            + \frac{b (V^2 h - a c g)}{a c \Gamma} T
            + \frac{D V b}{a c m \Gamma} \dot T .

    Choices (the README lists these model choices, PROPOSAL): the seed's ranges (with
    them about 71% of tasks are open-loop unstable; the code's ranges give self-stable
    bikes), ``V = 20``, ``g = 9.81``, the 2-D action, forward Euler at ``dt = 0.01``, ``phi``
    wrapped to (-pi, pi] after each step, start means ``U[0, 1]^2``, goal 0.

    """

    name = "bicycle"
    state_dim = 2
    action_dim = 2
    dt = 0.01
    integrator = "euler"
    start_high = 1.0
    wrap: ClassVar = (0,)
    Params = BicycleParams
    physics = staticmethod(bicycle_derivative)
