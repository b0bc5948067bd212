"""The linear Gaussian policy ``a = K^T s + sigma * eps``, batched over tasks."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from proxreg_rl.systems.base import check_n_tasks, check_rng

__all__ = ["SIGMA_RANGE", "LinearGaussianPolicy", "sample_sigma"]

#: Exploration standard deviations are drawn from ``U[SIGMA_RANGE]`` (the 0.1 floor avoids a
#: near-singular Fisher matrix; see the README).
SIGMA_RANGE = (0.1, 1.0)


def sample_sigma(n_tasks: int, action_dim: int, *, rng: np.random.Generator) -> np.ndarray:
    """Draw fixed exploration standard deviations ``sigma ~ U[0.1, 1]``.

    Parameters
    ----------
    n_tasks : int
        Number of tasks.
    action_dim : int
        Action dimension.
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    numpy.ndarray
        ``(n_tasks, action_dim)``, one standard deviation per task and action dimension.

    """
    n_tasks = check_n_tasks(n_tasks)
    action_dim = check_n_tasks(action_dim, "action_dim")
    return check_rng(rng).uniform(*SIGMA_RANGE, size=(n_tasks, action_dim))


@dataclasses.dataclass(frozen=True)
class LinearGaussianPolicy:
    r"""Linear Gaussian policy without bias, ``a ~ N(K^T s, diag(sigma^2))``.

    Parameters
    ----------
    state_dim : int
        State dimension ``N``.
    action_dim : int
        Action dimension ``M``.

    Notes
    -----
    The parameters are the gains, flattened row-major: ``theta = K.reshape(-1)`` with ``K``
    of shape ``(state_dim, action_dim)``, so ``theta[i * M + j] = K[i, j]`` and
    ``d = N M``. The exploration ``sigma`` (``(n_tasks, action_dim)``, a standard
    deviation) is fixed, not learned. The score is

    .. math::

        \frac{\partial \log\pi(a|s)}{\partial K_{ij}} = s_i \frac{a_j - (K^\top s)_j}{\sigma_j^2}.

    Every method is batched over a leading task axis: ``theta`` is ``(n_tasks, d)``,
    ``states`` ``(n_tasks, ..., state_dim)``, ``sigma`` ``(n_tasks, action_dim)``.

    """

    state_dim: int
    action_dim: int

    def __post_init__(self) -> None:
        check_n_tasks(self.state_dim, "state_dim")
        check_n_tasks(self.action_dim, "action_dim")

    @classmethod
    def for_system(cls, system: Any) -> LinearGaussianPolicy:
        """Return the policy matching ``system.state_dim`` and ``system.action_dim``.

        Parameters
        ----------
        system : System
            Any object with ``state_dim`` and ``action_dim``.

        Returns
        -------
        LinearGaussianPolicy
            The matching policy.

        """
        return cls(system.state_dim, system.action_dim)

    @property
    def n_params(self) -> int:
        """Number of parameters ``d = state_dim * action_dim``."""
        return self.state_dim * self.action_dim

    def initial_theta(self, n_tasks: int, *, rng: np.random.Generator) -> np.ndarray:
        """Draw initial gains i.i.d. ``U[0, 1]``.

        Parameters
        ----------
        n_tasks : int
            Number of tasks.
        rng : numpy.random.Generator
            Source of randomness.

        Returns
        -------
        numpy.ndarray
            ``(n_tasks, d)``.

        """
        n_tasks = check_n_tasks(n_tasks)
        return check_rng(rng).uniform(0.0, 1.0, size=(n_tasks, self.n_params))

    def gains(self, theta: Any) -> np.ndarray:
        """Return the gain matrices ``K`` of ``theta``.

        Parameters
        ----------
        theta : array_like
            ``(n_tasks, d)``.

        Returns
        -------
        numpy.ndarray
            ``(n_tasks, state_dim, action_dim)``.

        """
        theta = np.asarray(theta, dtype=float)
        if theta.ndim != 2 or theta.shape[1] != self.n_params:
            raise ValueError(
                f"`theta` must have shape (n_tasks, {self.n_params}), got {theta.shape}"
            )
        return theta.reshape(theta.shape[0], self.state_dim, self.action_dim)

    def _states_and_mean(self, theta: Any, states: Any) -> tuple[np.ndarray, np.ndarray]:
        # The checked ``states`` and the mean action ``K^T s`` (shared by every method).
        gains = self.gains(theta)
        states = np.asarray(states, dtype=float)
        n_tasks = gains.shape[0]
        if states.ndim < 2 or states.shape[0] != n_tasks or states.shape[-1] != self.state_dim:
            raise ValueError(
                f"`states` must have shape ({n_tasks}, ..., {self.state_dim}), got {states.shape}"
            )
        return states, np.einsum("kij,k...i->k...j", gains, states)

    def _check_sigma(self, sigma: Any, n_tasks: int, ndim: int) -> np.ndarray:
        sigma = np.asarray(sigma, dtype=float)
        if sigma.shape != (n_tasks, self.action_dim):
            raise ValueError(
                f"`sigma` must have shape ({n_tasks}, {self.action_dim}), got {sigma.shape}"
            )
        if not np.all(sigma > 0) or not np.all(np.isfinite(sigma)):
            raise ValueError("`sigma` must be positive and finite")
        return sigma.reshape((n_tasks,) + (1,) * (ndim - 2) + (self.action_dim,))

    def mean(self, theta: Any, states: Any) -> np.ndarray:
        """Return the mean action ``K^T s``.

        Parameters
        ----------
        theta : array_like
            ``(n_tasks, d)``.
        states : array_like
            ``(n_tasks, ..., state_dim)``.

        Returns
        -------
        numpy.ndarray
            ``(n_tasks, ..., action_dim)``.

        """
        return self._states_and_mean(theta, states)[1]

    def sample(
        self, theta: Any, states: Any, sigma: Any, *, rng: np.random.Generator | None = None,
        noise: Any = None,
    ) -> np.ndarray:
        """Draw actions ``a = K^T s + sigma * eps`` with ``eps ~ N(0, I)``.

        Parameters
        ----------
        theta : array_like
            ``(n_tasks, d)``.
        states : array_like
            ``(n_tasks, ..., state_dim)``.
        sigma : array_like
            ``(n_tasks, action_dim)`` standard deviations.
        rng : numpy.random.Generator, optional
            Source of the exploration noise; required unless ``noise`` is given.
        noise : array_like, optional
            Pre-drawn standard normal ``eps`` of shape ``(n_tasks, ..., action_dim)``, used
            instead of drawing from ``rng`` (the same numbers give the same actions).

        Returns
        -------
        numpy.ndarray
            ``(n_tasks, ..., action_dim)``.

        """
        mean = self.mean(theta, states)
        sigma = self._check_sigma(sigma, mean.shape[0], mean.ndim)
        if noise is None:
            eps = check_rng(rng).standard_normal(mean.shape)
        else:
            eps = np.asarray(noise, dtype=float)
            if eps.shape != mean.shape:
                raise ValueError(f"`noise` must have shape {mean.shape}, got {eps.shape}")
        return mean + sigma * eps

    def _residual(self, theta: Any, states: Any, actions: Any, sigma: Any) -> tuple:
        states, mean = self._states_and_mean(theta, states)
        actions = np.asarray(actions, dtype=float)
        if actions.shape != mean.shape:
            raise ValueError(f"`actions` must have shape {mean.shape}, got {actions.shape}")
        sigma = self._check_sigma(sigma, mean.shape[0], mean.ndim)
        return states, (actions - mean) / sigma, sigma

    def log_prob(self, theta: Any, states: Any, actions: Any, sigma: Any) -> np.ndarray:
        """Return ``log pi(a | s)``.

        Parameters
        ----------
        theta : array_like
            ``(n_tasks, d)``.
        states : array_like
            ``(n_tasks, ..., state_dim)``.
        actions : array_like
            ``(n_tasks, ..., action_dim)``.
        sigma : array_like
            ``(n_tasks, action_dim)`` standard deviations.

        Returns
        -------
        numpy.ndarray
            ``(n_tasks, ...)``.

        """
        _, z, sigma = self._residual(theta, states, actions, sigma)
        return np.sum(-0.5 * z**2 - np.log(sigma) - 0.5 * np.log(2.0 * np.pi), axis=-1)

    def grad_log_prob(self, theta: Any, states: Any, actions: Any, sigma: Any) -> np.ndarray:
        """Return the score ``d log pi(a | s) / d theta``.

        Parameters
        ----------
        theta : array_like
            ``(n_tasks, d)``.
        states : array_like
            ``(n_tasks, ..., state_dim)``.
        actions : array_like
            ``(n_tasks, ..., action_dim)``.
        sigma : array_like
            ``(n_tasks, action_dim)`` standard deviations.

        Returns
        -------
        numpy.ndarray
            ``(n_tasks, ..., d)``, ordered like ``theta`` (``K.reshape(-1)``).

        """
        states, z, sigma = self._residual(theta, states, actions, sigma)
        score = states[..., :, None] * (z / sigma)[..., None, :]
        return score.reshape(score.shape[:-2] + (self.n_params,))
