"""Robotic arm (RA): a planar two-link manipulator with point masses, no gravity."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import numpy as np

from proxreg_rl.systems.base import System, TaskParams, per_task

__all__ = ["Arm", "ArmParams", "arm_accelerations", "arm_constants", "arm_derivative",
           "arm_linearisation", "arm_mass_matrix"]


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


def arm_constants(params: ArmParams, ndim: int) -> tuple[np.ndarray, ...]:
    """Return the per-task constants of :func:`arm_accelerations`, shaped for ``ndim`` axes.

    ``(m22, c, base11, bv)`` with ``m22 = m2 l2^2``, ``c = m2 l1 l2``,
    ``base11 = (m1 + m2) l1^2 + m22`` and ``bv`` the friction, each ``(n_tasks, 1, ..., 1)``.
    """
    m22 = per_task(params.m2 * params.l2**2, ndim)
    c = per_task(params.m2 * params.l1 * params.l2, ndim)
    base11 = per_task((params.m1 + params.m2) * params.l1**2, ndim) + m22
    return m22, c, base11, per_task(params.friction, ndim)


def arm_accelerations(q2, dq1, dq2, tau1, tau2, constants):
    r"""Return the joint accelerations ``(q1_ddot, q2_ddot)``: the arm's one physics.

    Every argument is an array of the same (broadcastable) shape, one component each, so the
    same formulas serve :func:`arm_derivative` (``(..., 4)`` states) and the component-major
    rollout of :mod:`proxreg_rl.rollout`.  ``constants`` is :func:`arm_constants`.

    With :math:`M(q)` of :func:`arm_mass_matrix`, :math:`h = m_2 l_1 l_2 \sin q_2`:
    :math:`M \ddot q = \tau + h\,(2\dot q_1\dot q_2 + \dot q_2^2,\; -\dot q_1^2) - B_v \dot q`,
    solved by Cramer's rule.
    """
    m22, c, base11, bv = constants
    cos2, sin2 = np.cos(q2), np.sin(q2)
    m12 = m22 + c * cos2
    m11 = base11 + 2.0 * c * cos2
    h = c * sin2
    rhs1 = tau1 + h * (2.0 * dq1 * dq2 + dq2**2) - bv * dq1
    rhs2 = tau2 - h * dq1**2 - bv * dq2
    det = m11 * m22 - m12**2
    return (m22 * rhs1 - m12 * rhs2) / det, (m11 * rhs2 - m12 * rhs1) / det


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
    ddq1, ddq2 = arm_accelerations(q2, dq1, dq2, action[..., 0], action[..., 1],
                                   arm_constants(params, q2.ndim))
    return np.stack([dq1, dq2, ddq1, ddq2], axis=-1)


def arm_linearisation(params: ArmParams) -> tuple[np.ndarray, np.ndarray]:
    """Return ``A (n_tasks, 4, 4)`` and ``B (n_tasks, 4, 2)`` of the arm linearised at 0.

    At ``q = q_dot = 0`` the Coriolis terms vanish: ``q_ddot = M(0)^{-1} (tau - B_v q_dot)``.
    """
    n = params.n_tasks
    minv = np.linalg.inv(arm_mass_matrix(np.zeros(n), params))  # (n, 2, 2)
    a = np.zeros((n, 4, 4))
    a[:, 0, 2] = a[:, 1, 3] = 1.0
    a[:, 2:, 2:] = -minv * params.friction[:, None, None]
    b = np.zeros((n, 4, 2))
    b[:, 2:, :] = minv
    return a, b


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
    torque it is conserved. Choices (the README lists these model choices, PROPOSAL; no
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
