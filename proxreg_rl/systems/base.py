"""Base classes shared by the six systems: per-task parameters and the batched system."""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from proxreg_rl.systems.integrate import apply_limits, integrate_step

__all__ = [
    "START_STD",
    "System",
    "TaskParams",
    "check_n_tasks",
    "check_rng",
    "linear_derivative",
    "per_task",
]

#: Standard deviation of every start-state component around the task's mean (variance 1e-4).
START_STD = 1e-2


def check_rng(rng: Any) -> np.random.Generator:
    """Return ``rng`` if it is a :class:`numpy.random.Generator`, else raise ``TypeError``.

    Parameters
    ----------
    rng : object
        The value passed as ``rng``.

    Returns
    -------
    numpy.random.Generator
        ``rng`` itself.

    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            "`rng` must be a numpy.random.Generator (e.g. numpy.random.default_rng(0)), "
            f"got {type(rng).__name__}"
        )
    return rng


def check_n_tasks(n_tasks: Any, name: str = "n_tasks") -> int:
    """Return ``n_tasks`` as an int if it is a positive integer, else raise ``ValueError``.

    Parameters
    ----------
    n_tasks : object
        The value to check.
    name : str, optional
        Argument name used in the error message.

    Returns
    -------
    int
        The validated count.

    """
    if isinstance(n_tasks, bool) or not isinstance(n_tasks, numbers.Integral) or n_tasks < 1:
        raise ValueError(f"`{name}` must be a positive int, got {n_tasks!r}")
    return int(n_tasks)


def per_task(value: np.ndarray, ndim: int) -> np.ndarray:
    """Reshape a per-task array ``(n_tasks,)`` so it broadcasts against ``ndim - 1`` axes.

    Parameters
    ----------
    value : numpy.ndarray
        Array of shape ``(n_tasks,)``.
    ndim : int
        Number of dimensions of the array to broadcast against (task axis plus batch
        axes, e.g. ``state[..., 0].ndim``).

    Returns
    -------
    numpy.ndarray
        A view of shape ``(n_tasks, 1, ..., 1)``.

    """
    return value.reshape((-1,) + (1,) * (ndim - 1))


def _task_index(tasks: Any) -> Any:
    # The index of ``select``: an int becomes a one-element list so the task axis is kept.
    return [tasks] if isinstance(tasks, numbers.Integral) else tasks


def linear_derivative(
    state: np.ndarray, action: np.ndarray, a: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """Evaluate ``A x + B u`` per task, batched over any middle axes.

    Parameters
    ----------
    state : numpy.ndarray
        ``(n_tasks, ..., n)``.
    action : numpy.ndarray
        ``(n_tasks, ..., m)``.
    a : numpy.ndarray
        ``(n_tasks, n, n)``.
    b : numpy.ndarray
        ``(n_tasks, n, m)``.

    Returns
    -------
    numpy.ndarray
        ``(n_tasks, ..., n)``.

    """
    return np.einsum("kij,k...j->k...i", a, state) + np.einsum("kij,k...j->k...i", b, action)


@dataclasses.dataclass(frozen=True)
class TaskParams:
    """Base for the per-system parameter dataclasses.

    Every field is a read-only float array of shape ``(n_tasks,)``; derived constants are
    properties of the subclasses. ``RANGES`` maps sampled fields to their uniform range and
    ``FIXED`` maps the remaining fields to a constant value.
    """

    RANGES: ClassVar[Mapping[str, tuple[float, float]]] = {}
    FIXED: ClassVar[Mapping[str, float]] = {}

    def __post_init__(self) -> None:
        n = None
        for field in dataclasses.fields(self):
            value = np.array(getattr(self, field.name), dtype=float)
            if value.ndim != 1 or value.size == 0:
                raise ValueError(
                    f"`{field.name}` must have shape (n_tasks,), got shape {value.shape}"
                )
            if n is not None and value.shape[0] != n:
                raise ValueError(
                    f"`{field.name}` has {value.shape[0]} tasks, the other fields have {n}"
                )
            if not np.all(np.isfinite(value)):
                raise ValueError(f"`{field.name}` must be finite")
            n = value.shape[0]
            value.setflags(write=False)
            object.__setattr__(self, field.name, value)

    @property
    def n_tasks(self) -> int:
        """Number of tasks (parameter sets) held."""
        return getattr(self, dataclasses.fields(self)[0].name).shape[0]

    @classmethod
    def sample(cls, n_tasks: int, *, rng: np.random.Generator) -> TaskParams:
        """Draw ``n_tasks`` parameter sets, each sampled field uniformly from ``RANGES``.

        Parameters
        ----------
        n_tasks : int
            Number of tasks.
        rng : numpy.random.Generator
            Source of randomness; fields are drawn in declaration order.

        Returns
        -------
        TaskParams
            An instance of ``cls``.

        """
        values = {}
        for field in dataclasses.fields(cls):
            if field.name in cls.RANGES:
                lo, hi = cls.RANGES[field.name]
                values[field.name] = rng.uniform(lo, hi, size=n_tasks)
            else:
                values[field.name] = np.full(n_tasks, cls.FIXED[field.name])
        return cls(**values)

    def select(self, tasks: Any) -> TaskParams:
        """Return the parameters of a subset of tasks.

        Parameters
        ----------
        tasks : int, slice or array of int
            Task indices; an int keeps the task axis (length 1).

        Returns
        -------
        TaskParams
            Same class, fields indexed by ``tasks``.

        """
        index = _task_index(tasks)
        return type(self)(
            **{f.name: getattr(self, f.name)[index] for f in dataclasses.fields(self)}
        )


class System:
    """A batch of tasks of one benchmark system, stepped together.

    Subclasses set the class attributes below; ``physics`` is their module-level pure
    function ``<system>_derivative(state, action, params)``, which :meth:`derivative` calls.

    Parameters
    ----------
    params : TaskParams
        One parameter set per task (the subclass's ``Params`` type).
    start_mean : array_like
        ``(n_tasks, state_dim)`` mean start state of each task.

    Attributes
    ----------
    name : str
        Registry name.
    state_dim, action_dim : int
        Dimensions.
    dt : float
        Control period in seconds (one :meth:`step`).
    integrator : {"euler", "rk4"}
        Shared integrator used by :meth:`step`.
    start_high : float
        Each task's start mean is drawn from ``U[0, start_high]^state_dim``.
    clip : mapping of int to float
        Post-step clipping ``{component: bound}``.
    wrap : tuple of int
        Components wrapped to (-pi, pi] after each step.

    Notes
    -----
    States have shape ``(n_tasks, batch, state_dim)`` and actions ``(n_tasks, batch,
    action_dim)``; any number of batch axes (including none) works. Parameters broadcast
    over the batch axes. Episodes start at ``x0 ~ N(start_mean, 1e-4 I)``, the goal is the
    origin and the reward is ``-||x - x_g||_2``.

    """

    name: ClassVar[str]
    state_dim: ClassVar[int]
    action_dim: ClassVar[int]
    dt: ClassVar[float]
    integrator: ClassVar[str]
    start_high: ClassVar[float]
    clip: ClassVar[Mapping[int, float]] = {}
    wrap: ClassVar[tuple[int, ...]] = ()
    Params: ClassVar[type[TaskParams]]
    physics: ClassVar[Callable[[np.ndarray, np.ndarray, Any], np.ndarray]]

    def __init__(self, params: TaskParams, start_mean: Any) -> None:
        if not isinstance(params, self.Params):
            raise TypeError(
                f"`params` must be a {self.Params.__name__}, got {type(params).__name__}"
            )
        start_mean = np.array(start_mean, dtype=float)
        if start_mean.shape != (params.n_tasks, self.state_dim):
            raise ValueError(
                f"`start_mean` must have shape ({params.n_tasks}, {self.state_dim}), "
                f"got {start_mean.shape}"
            )
        start_mean.setflags(write=False)
        self.params = params
        self.start_mean = start_mean

    @classmethod
    def sample(cls, n_tasks: int = 10, *, rng: np.random.Generator) -> System:
        """Draw ``n_tasks`` tasks: parameters from the table, then the start means.

        Parameters
        ----------
        n_tasks : int, optional
            Number of tasks, default 10.
        rng : numpy.random.Generator
            Source of randomness.

        Returns
        -------
        System
            An instance of ``cls``.

        """
        n_tasks = check_n_tasks(n_tasks)
        rng = check_rng(rng)
        params = cls.Params.sample(n_tasks, rng=rng)
        start_mean = rng.uniform(0.0, cls.start_high, size=(n_tasks, cls.state_dim))
        return cls(params, start_mean)

    @property
    def n_tasks(self) -> int:
        """Number of tasks held."""
        return self.params.n_tasks

    @property
    def goal(self) -> np.ndarray:
        """Goal state ``x_g``: the origin, shape ``(state_dim,)``."""
        return np.zeros(self.state_dim)

    def select(self, tasks: Any) -> System:
        """Return a system holding a subset of the tasks.

        Parameters
        ----------
        tasks : int, slice or array of int
            Task indices; an int keeps the task axis (length 1).

        Returns
        -------
        System
            Same class, with the selected parameters and start means.

        """
        index = _task_index(tasks)
        return type(self)(self.params.select(index), self.start_mean[index])

    def derivative(self, state: np.ndarray, action: np.ndarray) -> np.ndarray:
        """Return the time derivative of ``state`` under ``action``.

        Parameters
        ----------
        state : numpy.ndarray
            ``(n_tasks, ..., state_dim)``.
        action : numpy.ndarray
            ``(n_tasks, ..., action_dim)``.

        Returns
        -------
        numpy.ndarray
            ``(n_tasks, ..., state_dim)``.

        """
        return type(self).physics(state, action, self.params)

    def _check(self, state: Any, action: Any) -> tuple[np.ndarray, np.ndarray]:
        state = np.asarray(state, dtype=float)
        action = np.asarray(action, dtype=float)
        if state.ndim < 2 or state.shape[0] != self.n_tasks or state.shape[-1] != self.state_dim:
            raise ValueError(
                f"`state` must have shape ({self.n_tasks}, ..., {self.state_dim}), "
                f"got {state.shape}"
            )
        if action.shape != state.shape[:-1] + (self.action_dim,):
            raise ValueError(
                f"`action` must have shape {state.shape[:-1] + (self.action_dim,)}, "
                f"got {action.shape}"
            )
        return state, action

    def step(self, state: Any, action: Any) -> np.ndarray:
        """Advance every state by one control period ``dt``.

        Integrates :meth:`derivative` with the shared integrator (action held constant),
        then applies the system's clipping and angle wrapping.

        Parameters
        ----------
        state : array_like
            ``(n_tasks, ..., state_dim)``.
        action : array_like
            ``(n_tasks, ..., action_dim)``.

        Returns
        -------
        numpy.ndarray
            The next states, same shape as ``state``.

        """
        state, action = self._check(state, action)
        nxt = integrate_step(self.derivative, state, action, self.dt, self.integrator)
        return apply_limits(nxt, self.clip, self.wrap)

    def reset(self, n_traj: int, *, rng: np.random.Generator) -> np.ndarray:
        """Draw start states ``x0 ~ N(start_mean, 1e-4 I)``.

        Parameters
        ----------
        n_traj : int
            Trajectories per task.
        rng : numpy.random.Generator
            Source of randomness.

        Returns
        -------
        numpy.ndarray
            ``(n_tasks, n_traj, state_dim)``.

        """
        n_traj = check_n_tasks(n_traj, "n_traj")
        rng = check_rng(rng)
        noise = rng.standard_normal((self.n_tasks, n_traj, self.state_dim))
        return self.start_mean[:, None, :] + START_STD * noise

    def reward(self, state: Any, action: Any) -> np.ndarray:
        """Return the reward ``-||x - x_g||_2`` (the action is not penalised).

        Parameters
        ----------
        state : array_like
            ``(n_tasks, ..., state_dim)``.
        action : array_like
            ``(n_tasks, ..., action_dim)``; unused, accepted for a uniform signature.

        Returns
        -------
        numpy.ndarray
            ``(n_tasks, ...)``.

        """
        state, _ = self._check(state, action)
        return -np.linalg.norm(state - self.goal, axis=-1)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(n_tasks={self.n_tasks}, state_dim={self.state_dim}, "
            f"action_dim={self.action_dim}, dt={self.dt}, integrator={self.integrator!r})"
        )
