"""Double inverted pendulum (DIP): two point-mass pendulums side by side on one cart."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from proxreg_rl.systems.base import System, TaskParams, linear_derivative
from proxreg_rl.systems.cartpole import GRAVITY

__all__ = ["DoublePendulum", "DoublePendulumParams", "double_pendulum_derivative"]


@dataclasses.dataclass(frozen=True)
class DoublePendulumParams(TaskParams):
    """Per-task parameters of the double inverted pendulum, each of shape ``(n_tasks,)``.

    Attributes
    ----------
    m0 : numpy.ndarray
        Cart mass [kg], ``U[1.5, 3.5]``.
    m1, m2 : numpy.ndarray
        Point masses at the pole tips [kg], ``U[0.055, 0.1]`` each.
    l1, l2 : numpy.ndarray
        Pole lengths [m], ``U[0.4, 0.8]`` and ``U[0.5, 0.9]``.
    mu : numpy.ndarray
        Viscous cart friction [N s/m], ``U[0.03, 0.07]`` (the code's range; not in the seed).

    """

    RANGES: ClassVar = {
        "m0": (1.5, 3.5),
        "m1": (0.055, 0.1),
        "m2": (0.055, 0.1),
        "l1": (0.4, 0.8),
        "l2": (0.5, 0.9),
        "mu": (0.03, 0.07),
    }

    m0: np.ndarray
    m1: np.ndarray
    m2: np.ndarray
    l1: np.ndarray
    l2: np.ndarray
    mu: np.ndarray

    @property
    def A(self) -> np.ndarray:  # noqa: N802 - the conventional name of the state matrix
        """State matrix ``(n_tasks, 6, 6)`` of ``[s, s_dot, phi1, phi1_dot, phi2, phi2_dot]``."""
        g = GRAVITY
        a = np.zeros((self.n_tasks, 6, 6))
        a[:, 0, 1] = a[:, 2, 3] = a[:, 4, 5] = 1.0
        # m0 s_ddot = u - mu s_dot - g (m1 phi1 + m2 phi2)
        cart = np.zeros((self.n_tasks, 6))
        cart[:, 1] = -self.mu / self.m0
        cart[:, 2] = -g * self.m1 / self.m0
        cart[:, 4] = -g * self.m2 / self.m0
        a[:, 1] = cart
        # l_i phi_i_ddot = g phi_i - s_ddot
        for row, angle, length in ((3, 2, self.l1), (5, 4, self.l2)):
            a[:, row] = -cart / length[:, None]
            a[:, row, angle] += g / length
        return a

    @property
    def B(self) -> np.ndarray:  # noqa: N802
        """Input matrix ``(n_tasks, 6, 1)``."""
        b = np.zeros((self.n_tasks, 6, 1))
        b[:, 1, 0] = 1.0 / self.m0
        b[:, 3, 0] = -1.0 / (self.m0 * self.l1)
        b[:, 5, 0] = -1.0 / (self.m0 * self.l2)
        return b


def double_pendulum_derivative(
    state: np.ndarray, action: np.ndarray, params: DoublePendulumParams
) -> np.ndarray:
    """Return the time derivative of ``[s, s_dot, phi1, phi1_dot, phi2, phi2_dot]``.

    Parameters
    ----------
    state : numpy.ndarray
        ``(n_tasks, ..., 6)``.
    action : numpy.ndarray
        ``(n_tasks, ..., 1)``: force on the cart.
    params : DoublePendulumParams
        Per-task parameters.

    Returns
    -------
    numpy.ndarray
        ``(n_tasks, ..., 6)``.

    """
    return linear_derivative(state, action, params.A, params.B)


class DoublePendulum(System):
    r"""Double inverted pendulum (DIP): two parallel pendulums on one cart, linearised.

    State ``x = [s, s_dot, phi1, phi1_dot, phi2, phi2_dot]``, action ``u`` (force on the
    cart, dimension 1). Each pole is massless with a point mass ``m_i`` at its tip.

    Parameters
    ----------
    params : DoublePendulumParams
        Per-task masses, lengths and cart friction.
    start_mean : array_like
        ``(n_tasks, 6)`` start means.

    Notes
    -----
    With point masses (``J_i = 0``, so ``lambda_i = l_i`` and ``Delta = m0``):

    .. math::

        \ddot s = \frac{u - \mu \dot s - m_1 g \phi_1 - m_2 g \phi_2}{m_0}, \qquad
        \ddot\phi_i = \frac{g \phi_i - \ddot s}{l_i} \quad (i = 1, 2).

    Choices (the README lists these model choices, PROPOSAL): the parallel reading of
    the authors' code with ``J_i = 0`` (the seed's wording); the friction sign in the pole
    rows is the physical one, ``+mu / (l_i m0)`` (the code has ``-``); ``mu ~ U[0.03, 0.07]``;
    ``g = 9.81``; forward Euler at ``dt = 0.01``; no clipping; start means ``U[0, 1]^6``;
    goal 0. Nearly equal ``l1`` and ``l2`` make the control ill-conditioned.

    """

    name = "double_pendulum"
    state_dim = 6
    action_dim = 1
    dt = 0.01
    integrator = "euler"
    start_high = 1.0
    Params = DoublePendulumParams
    physics = staticmethod(double_pendulum_derivative)
