"""The one integrator shared by every system, plus the post-step clip and wrap.

All functions are batch-native: ``state`` has shape ``(n_tasks, ..., state_dim)`` and
``action`` ``(n_tasks, ..., action_dim)``; the action is held constant over a step
(zero-order hold).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

Derivative = Callable[[np.ndarray, np.ndarray], np.ndarray]

__all__ = ["INTEGRATORS", "apply_limits", "euler_step", "integrate_step", "rk4_step", "wrap_angle"]


def euler_step(
    derivative: Derivative, state: np.ndarray, action: np.ndarray, dt: float
) -> np.ndarray:
    """Take one forward Euler step, ``x + dt * f(x, u)``.

    Parameters
    ----------
    derivative : callable
        ``f(state, action) -> dstate/dt``, batched like ``state``.
    state, action : numpy.ndarray
        Current state and the action held over the step.
    dt : float
        Step length in seconds.

    Returns
    -------
    numpy.ndarray
        The state after ``dt``.

    """
    return state + dt * derivative(state, action)


def rk4_step(
    derivative: Derivative, state: np.ndarray, action: np.ndarray, dt: float
) -> np.ndarray:
    """Take one classical fourth-order Runge-Kutta step with the action held constant.

    Parameters
    ----------
    derivative : callable
        ``f(state, action) -> dstate/dt``, batched like ``state``.
    state, action : numpy.ndarray
        Current state and the action held over the step.
    dt : float
        Step length in seconds.

    Returns
    -------
    numpy.ndarray
        The state after ``dt``.

    """
    k1 = derivative(state, action)
    k2 = derivative(state + 0.5 * dt * k1, action)
    k3 = derivative(state + 0.5 * dt * k2, action)
    k4 = derivative(state + dt * k3, action)
    return state + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


INTEGRATORS: Mapping[str, Callable[[Derivative, np.ndarray, np.ndarray, float], np.ndarray]] = {
    "euler": euler_step,
    "rk4": rk4_step,
}


def integrate_step(
    derivative: Derivative, state: np.ndarray, action: np.ndarray, dt: float, method: str
) -> np.ndarray:
    """Advance ``state`` by ``dt`` with the integrator named ``method``.

    Parameters
    ----------
    derivative : callable
        ``f(state, action) -> dstate/dt``.
    state, action : numpy.ndarray
        Current state and the action held over the step.
    dt : float
        Step length in seconds.
    method : {"euler", "rk4"}
        Integrator name.

    Returns
    -------
    numpy.ndarray
        The state after ``dt`` (no clipping or wrapping).

    """
    try:
        stepper = INTEGRATORS[method]
    except KeyError:
        raise ValueError(f"`method` must be one of {sorted(INTEGRATORS)}, got {method!r}") from None
    return stepper(derivative, state, action, dt)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Wrap angles to the half-open interval (-pi, pi].

    Parameters
    ----------
    angle : numpy.ndarray
        Angles in radians.

    Returns
    -------
    numpy.ndarray
        ``pi - mod(pi - angle, 2 pi)``, which lies in (-pi, pi].

    """
    return np.pi - np.mod(np.pi - angle, 2.0 * np.pi)


def apply_limits(state: np.ndarray, clip: Mapping[int, float], wrap: Sequence[int]) -> np.ndarray:
    """Apply a system's post-step limits: clip some components, wrap some angles.

    Parameters
    ----------
    state : numpy.ndarray
        States of shape ``(..., state_dim)``; not modified.
    clip : mapping of int to float
        ``{component: bound}``: that component is clipped to ``[-bound, bound]``.
    wrap : sequence of int
        Components wrapped to (-pi, pi].

    Returns
    -------
    numpy.ndarray
        The limited state (the input itself when there is nothing to apply).

    """
    if not clip and not wrap:
        return state
    out = state.copy()
    for index, bound in clip.items():
        out[..., index] = np.clip(out[..., index], -bound, bound)
    for index in wrap:
        out[..., index] = wrap_angle(out[..., index])
    return out
