"""Robotic arm (RA): a planar two-link manipulator with point masses, no gravity."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from proxreg_rl.systems.base import System, TaskParams, per_task

__all__ = ["Arm", "ArmParams", "arm_derivative", "arm_mass_matrix"]


@dataclasses.dataclass(frozen=True)
class ArmParams(TaskParams):
    """Per-task parameters of the two-link arm, each of shape ``(n_tasks,)``.

    Attributes
    ----------
    l1, l2 : numpy.ndarray
        Link lengths [m], ``U[3, 5]`` each.
    m1, m2 : numpy.ndarray
        Point masses at the link ends [kg], ``U[0.05, 1]`` each (the seed's ``[0, 1]``
        floored at 0.05: the mass matrix is singular at ``m2 = 0``).
    friction : numpy.ndarray
        Viscous joint friction [N m s/rad], fixed at 0.1 (``B_v = 0.1 I``).

    """

    RANGES: ClassVar = {
        "l1": (3.0, 5.0),
        "l2": (3.0, 5.0),
        "m1": (0.05, 1.0),
        "m2": (0.05, 1.0),
    }
    FIXED: ClassVar = {"friction": 0.1}

    l1: np.ndarray
    l2: np.ndarray
    m1: np.ndarray
    m2: np.ndarray
    friction: np.ndarray


def arm_mass_matrix(q2: np.ndarray, params: ArmParams) -> np.ndarray:
    """Return the joint-space mass matrix ``M(q)``, which depends on ``q2`` only.

    Parameters
    ----------
    q2 : numpy.ndarray
        ``(n_tasks, ...)`` relative elbow angle.
    params : ArmParams
        Per-task parameters.

    Returns
    -------
    numpy.ndarray
        ``(n_tasks, ..., 2, 2)``.

    """
    nd = q2.ndim
    l1, l2, m1, m2 = (per_task(v, nd) for v in (params.l1, params.l2, params.m1, params.m2))
    cos2 = np.cos(q2)
    m22 = np.broadcast_to(m2 * l2**2, q2.shape)
    m12 = m22 + m2 * l1 * l2 * cos2
    m11 = (m1 + m2) * l1**2 + m22 + 2.0 * m2 * l1 * l2 * cos2
    return np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)


def arm_derivative(state: np.ndarray, action: np.ndarray, params: ArmParams) -> np.ndarray:
    """Return ``d[q1, q2, q1_dot, q2_dot]/dt`` of the two-link arm.

    Parameters
    ----------
    state : numpy.ndarray
        ``(n_tasks, ..., 4)``: joint angles and rates.
    action : numpy.ndarray
        ``(n_tasks, ..., 2)``: joint torques.
    params : ArmParams
        Per-task parameters.

    Returns
    -------
    numpy.ndarray
        ``(n_tasks, ..., 4)``.

    """
    q2, dq1, dq2 = state[..., 1], state[..., 2], state[..., 3]
    mass = arm_mass_matrix(q2, params)
    nd = q2.ndim
    h = per_task(params.m2 * params.l1 * params.l2, nd) * np.sin(q2)
    bv = per_task(params.friction, nd)
    rhs1 = action[..., 0] + h * (2.0 * dq1 * dq2 + dq2**2) - bv * dq1
    rhs2 = action[..., 1] - h * dq1**2 - bv * dq2
    m11, m12, m22 = mass[..., 0, 0], mass[..., 0, 1], mass[..., 1, 1]
    det = m11 * m22 - m12**2
    ddq1 = (m22 * rhs1 - m12 * rhs2) / det
    ddq2 = (m11 * rhs2 - m12 * rhs1) / det
    return np.stack([dq1, dq2, ddq1, ddq2], axis=-1)


class Arm(System):
    r"""Robotic arm (RA): planar two-link arm, point masses at the link ends, no gravity.

    State ``x = [q1, q2, q1_dot, q2_dot]`` (shoulder angle, relative elbow angle and their
    rates), action ``[tau1, tau2]`` (joint torques, dimension 2).

    Parameters
    ----------
    params : ArmParams
        Per-task lengths, masses and friction.
    start_mean : array_like
        ``(n_tasks, 4)`` start means.

    Notes
    -----
    :math:`M(q) \ddot q + c(q, \dot q) + B_v \dot q = \tau` with

    .. math::

        M = \begin{pmatrix} (m_1 + m_2) l_1^2 + m_2 l_2^2 + 2 m_2 l_1 l_2 \cos q_2 &
            m_2 l_2^2 + m_2 l_1 l_2 \cos q_2 \\
            m_2 l_2^2 + m_2 l_1 l_2 \cos q_2 & m_2 l_2^2 \end{pmatrix}, \quad
        c = m_2 l_1 l_2 \sin q_2 \begin{pmatrix} -(2 \dot q_1 \dot q_2 + \dot q_2^2) \\
            \dot q_1^2 \end{pmatrix}, \quad B_v = 0.1 I .

    The kinetic energy is :math:`\tfrac12 \dot q^\top M(q) \dot q`; with ``B_v = 0`` and no
    torque it is conserved. Choices (research note section 7 and section 11, PROPOSAL; no
    public source describes the seed's arm): horizontal plane (gravity 0) so the origin is
    an equilibrium; masses ``U[0.05, 1]``; ``B_v = 0.1 I``; RK4 at ``dt = 0.01``; angles
    are not wrapped (the reward ``-||x||`` then stays continuous); start means
    ``U[0, 1]^4``; goal 0. This is the only nonlinear system.

    """

    name = "arm"
    state_dim = 4
    action_dim = 2
    dt = 0.01
    integrator = "rk4"
    start_high = 1.0
    Params = ArmParams
    physics = staticmethod(arm_derivative)
