"""Cart-pole (CP), linearised about upright (the authors' model with the q-fix)."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from proxreg_rl.systems.base import System, TaskParams, linear_derivative

__all__ = ["GRAVITY", "CartPole", "CartPoleParams", "cartpole_derivative"]

#: Gravitational acceleration [m/s^2].
GRAVITY = 9.81


@dataclasses.dataclass(frozen=True)
class CartPoleParams(TaskParams):
    """Per-task parameters of the cart-pole, each of shape ``(n_tasks,)``.

    Attributes
    ----------
    mc, mp : numpy.ndarray
        Cart and pole mass [kg], ``U[0.05, 1]``: the seed's ``[0, 1]`` with values below
        0.05 rejected (rejection from ``U[0, 1]`` is the same law as ``U[0.05, 1]``).
    l : numpy.ndarray
        Pivot to pole centre of mass [m], ``U[0.2, 0.8]``.
    d : numpy.ndarray
        Viscous cart friction [N s/m], ``U[0.01, 0.1]`` (not in the seed; PROPOSAL).

    """

    RANGES: ClassVar = {
        "mc": (0.05, 1.0),
        "mp": (0.05, 1.0),
        "l": (0.2, 0.8),
        "d": (0.01, 0.1),
    }

    mc: np.ndarray
    mp: np.ndarray
    l: np.ndarray  # noqa: E741 - the seed's name
    d: np.ndarray

    @property
    def inertia(self) -> np.ndarray:
        """Pole inertia about its centre of mass, ``mp l^2 / 3`` (uniform rod, half-length l)."""
        return self.mp * self.l**2 / 3.0

    @property
    def q(self) -> np.ndarray:
        """Denominator ``I (mc + mp) + mc mp l^2``."""
        return self.inertia * (self.mc + self.mp) + self.mc * self.mp * self.l**2

    @property
    def A(self) -> np.ndarray:  # noqa: N802 - the conventional name of the state matrix
        """State matrix ``(n_tasks, 4, 4)`` of ``[s, s_dot, phi, phi_dot]``."""
        g, q, j = GRAVITY, self.q, self.inertia + self.mp * self.l**2
        a = np.zeros((self.n_tasks, 4, 4))
        a[:, 0, 1] = 1.0
        a[:, 1, 1] = -j * self.d / q
        a[:, 1, 2] = self.mp**2 * g * self.l**2 / q
        a[:, 2, 3] = 1.0
        a[:, 3, 1] = -self.mp * self.l * self.d / q
        a[:, 3, 2] = self.mp * g * self.l * (self.mc + self.mp) / q
        return a

    @property
    def B(self) -> np.ndarray:  # noqa: N802
        """Input matrix ``(n_tasks, 4, 1)``."""
        b = np.zeros((self.n_tasks, 4, 1))
        b[:, 1, 0] = (self.inertia + self.mp * self.l**2) / self.q
        b[:, 3, 0] = self.mp * self.l / self.q
        return b


def cartpole_derivative(
    state: np.ndarray, action: np.ndarray, params: CartPoleParams
) -> np.ndarray:
    """Return ``d[s, s_dot, phi, phi_dot]/dt`` of the linearised cart-pole.

    Parameters
    ----------
    state : numpy.ndarray
        ``(n_tasks, ..., 4)``.
    action : numpy.ndarray
        ``(n_tasks, ..., 1)``: force on the cart.
    params : CartPoleParams
        Per-task parameters.

    Returns
    -------
    numpy.ndarray
        ``(n_tasks, ..., 4)``.

    """
    return linear_derivative(state, action, params.A, params.B)


class CartPole(System):
    r"""Cart-pole (CP), linearised about upright.

    State ``x = [s, s_dot, phi, phi_dot]`` (cart position and velocity, pole angle from
    upright and its rate; a positive force gives a positive ``phi_ddot``), action ``u``
    (force on the cart, dimension 1).

    Parameters
    ----------
    params : CartPoleParams
        Per-task masses, length and friction.
    start_mean : array_like
        ``(n_tasks, 4)`` start means.

    Notes
    -----
    With :math:`I = m_p l^2 / 3` and :math:`q = I (m_c + m_p) + m_c m_p l^2`,

    .. math::

        \ddot s = \frac{-(I + m_p l^2) d \dot s + m_p^2 g l^2 \phi + (I + m_p l^2) u}{q},
        \qquad
        \ddot\phi = \frac{-m_p l d \dot s + m_p g l (m_c + m_p) \phi + m_p l u}{q} .

    Choices (the README lists these model choices, PROPOSAL): the linearised model
    rather than the nonlinear Sutton & Barto one; the code's missing division by ``q`` in
    the ``phi`` term of ``s_ddot`` is fixed; masses from ``U[0.05, 1]``; ``I = mp l^2/3``;
    ``d ~ U[0.01, 0.1]``; ``g = 9.81``; forward Euler at ``dt = 0.05`` (the note's default;
    its fallback 0.02 is not used); after each step ``s`` is clipped to ``[-5, 5]`` and
    ``phi`` wrapped to (-pi, pi]; start means ``U[0, pi/6]^4``; goal 0.

    """

    name = "cartpole"
    state_dim = 4
    action_dim = 1
    dt = 0.05
    integrator = "euler"
    start_high = np.pi / 6.0
    clip: ClassVar = {0: 5.0}
    wrap: ClassVar = (2,)
    Params = CartPoleParams
    physics = staticmethod(cartpole_derivative)
