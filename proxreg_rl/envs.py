"""Gymnasium environments for the six benchmark systems, registered on import.

``import proxreg_rl.envs`` registers one environment per system (``proxreg_rl`` itself never
imports gymnasium)::

    import gymnasium
    import proxreg_rl.envs  # noqa: F401  (registers the ids below)

    env = gymnasium.make("proxreg_rl/SpringMass-v0")            # one episode = 150 steps
    envs = gymnasium.make_vec("proxreg_rl/CartPole-v0", num_envs=8)  # native, one System

Without the import, ``gymnasium.make("proxreg_rl.envs:proxreg_rl/SpringMass-v0")`` imports the
module itself.

========================================  ======================  =====  ======
id                                        system                  obs    action
========================================  ======================  =====  ======
``proxreg_rl/SpringMass-v0``              ``spring_mass``         2      1
``proxreg_rl/DoubleSpringMass-v0``        ``double_spring_mass``  4      1
``proxreg_rl/CartPole-v0``                ``cartpole``            4      1
``proxreg_rl/DoublePendulum-v0``          ``double_pendulum``     6      1
``proxreg_rl/Bicycle-v0``                 ``bicycle``             2      2
``proxreg_rl/Arm-v0``                     ``arm``                 4      2
========================================  ======================  =====  ======

Semantics (shared by :class:`SystemEnv` and :class:`SystemVectorEnv`):

* **Spaces**: float32 boxes (Gymnasium's convention; ``dtype=np.float64`` keeps full
  precision). The observation is the full state ``x`` in ``Box(-STATE_BOUND, STATE_BOUND)``;
  like :func:`proxreg_rl.rollout.rollout`, every state is clipped to ``|x| <= STATE_BOUND``
  (1e6) after a step, so an unstable controller gives large finite observations. The
  dynamics run in float64 whatever the dtype.
* **Action**: ``Box(-action_bound, action_bound)``; actions outside are clipped to it. The
  seed's model has no action limits; the default ``action_bound`` is a physical actuator
  limit per system (:data:`ACTION_BOUNDS`, proxreg_rl's choice, a few times the largest force
  a Table 1 task needs to hold its start state):

  ======================  ============================================  ===========
  system                  action                                        bound
  ======================  ============================================  ===========
  ``spring_mass``         force on the mass [N]                         20
  ``double_spring_mass``  force on mass 2 [N]                           50
  ``cartpole``            force on the cart [N]                         20
  ``double_pendulum``     force on the cart [N]                         50
  ``bicycle``             handlebar torque [N m] and its rate [N m/s]   10, 10
  ``arm``                 joint torques [N m] (no gravity)              10, 10
  ======================  ============================================  ===========

  ``action_bound=None`` (or ``"paper"``) is the seed's unbounded setting: an unbounded box,
  no clipping (agents that need a bounded box, such as SAC, refuse it); a number sets
  another bound. Gymnasium's checker recommends ``[-1, 1]`` actions; wrap with
  ``gymnasium.wrappers.RescaleAction`` if an agent needs that.
* **Rendering**: ``render_mode="rgb_array"`` returns a plot of the episode so far (states and
  actions against time) as an ``(360, 480, 3)`` uint8 array; ``"human"`` shows it in a
  matplotlib window at ``metadata["render_fps"] = 1 / dt`` (headless: one warning, nothing
  shown). Recording costs one list append per step; drawing happens only in ``render()``.
* **Reward**: ``-‖x_t‖`` of the state the action is taken in (the goal is the origin), as in
  :func:`~proxreg_rl.rollout.rollout`, so an episode's rewards are the rollout's ``rewards``.
* **Episodes** never terminate; they are truncated after ``max_episode_steps = 150`` steps
  (the seed's horizon; ``gymnasium.make(id, max_episode_steps=...)`` changes it).
* **Tasks**: each ``reset`` draws a fresh task (the system's parameters and start mean, from the
  seed's Table 1) from the environment's generator, then the start state
  ``x0 ~ N(start_mean, 1e-4 I)``. ``reset(seed=s)`` makes both reproducible. To fix the task,
  pass ``task=`` (a one-task :class:`~proxreg_rl.systems.System`, e.g.
  ``systems.make("cartpole", 10, rng=rng).select(3)``) to the constructor (every episode) or
  ``options={"task": system}`` to ``reset`` (that episode). ``options={"state": x0}`` sets the
  start state. ``env.unwrapped.system`` is the current task.
* **Vector version**: sub-environment ``i`` of ``make_vec(..., num_envs=n)`` reset with
  ``seed=s`` behaves exactly like the single environment reset with ``seed=s + i`` (the
  convention of :class:`gymnasium.vector.SyncVectorEnv`), but all sub-environments are one
  :class:`~proxreg_rl.systems.System` holding ``n`` tasks, stepped in one call. Finished
  sub-environments reset on the next step (``AutoresetMode.NEXT_STEP``).
"""

from __future__ import annotations

import dataclasses
import numbers
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from proxreg_rl import systems
from proxreg_rl.render import RENDER_MODES, EpisodePlot, check_render_mode
from proxreg_rl.rollout import STATE_BOUND
from proxreg_rl.systems import System

__all__ = [
    "ACTION_BOUNDS",
    "ENV_IDS",
    "MAX_EPISODE_STEPS",
    "STATE_BOUND",
    "SystemEnv",
    "SystemVectorEnv",
    "register_envs",
]

#: Default action bound of each system: a physical actuator limit (see the module docstring).
ACTION_BOUNDS: dict[str, float] = {
    "spring_mass": 20.0,
    "double_spring_mass": 50.0,
    "cartpole": 20.0,
    "double_pendulum": 50.0,
    "bicycle": 10.0,
    "arm": 10.0,
}

#: Default episode length (the seed's horizon).
MAX_EPISODE_STEPS = 150

#: Gymnasium id of each system, in the order of :data:`proxreg_rl.systems.NAMES`.
ENV_IDS: dict[str, str] = {
    "spring_mass": "proxreg_rl/SpringMass-v0",
    "double_spring_mass": "proxreg_rl/DoubleSpringMass-v0",
    "cartpole": "proxreg_rl/CartPole-v0",
    "double_pendulum": "proxreg_rl/DoublePendulum-v0",
    "bicycle": "proxreg_rl/Bicycle-v0",
    "arm": "proxreg_rl/Arm-v0",
}


def _system_class(name: Any) -> type[System]:
    cls = systems.SYSTEMS.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ValueError(f"unknown system {name!r}; valid names are {', '.join(systems.NAMES)}")
    return cls


def _check_bound(action_bound: Any, name: str) -> float:
    """Return the action box half-width: the system's default, ``inf`` for the paper's."""
    if isinstance(action_bound, str) and action_bound == "default":
        return ACTION_BOUNDS[name]
    if action_bound is None or (isinstance(action_bound, str) and action_bound == "paper"):
        return float("inf")
    if (isinstance(action_bound, bool) or not isinstance(action_bound, numbers.Real)
            or not np.isfinite(action_bound) or action_bound <= 0):
        raise ValueError(f"`action_bound` must be a finite number > 0, 'default', or None / "
                         f"'paper' (unbounded), got {action_bound!r}")
    return float(action_bound)


def _check_dtype(dtype: Any) -> np.dtype:
    dt = np.dtype(dtype) if dtype in (np.float32, np.float64, "float32", "float64") else None
    if dt is None:
        raise ValueError(f"`dtype` must be numpy.float32 or numpy.float64, got {dtype!r}")
    return dt


def _check_task(task: Any, cls: type[System], n_tasks: int | tuple[int, ...], where: str) -> System:
    allowed = (n_tasks,) if isinstance(n_tasks, int) else n_tasks
    if not isinstance(task, cls) or task.n_tasks not in allowed:
        got = f"{type(task).__name__} with {getattr(task, 'n_tasks', '?')} task(s)"
        want = " or ".join(str(k) for k in allowed)
        raise ValueError(f"{where} must be a {cls.__name__} holding {want} task(s), got {got}")
    return task


def _spaces(cls: type[System], action_bound: float,
            dtype: np.dtype) -> tuple[spaces.Box, spaces.Box]:
    obs = spaces.Box(-STATE_BOUND, STATE_BOUND, shape=(cls.state_dim,), dtype=dtype)
    act = spaces.Box(-action_bound, action_bound, shape=(cls.action_dim,), dtype=dtype)
    return obs, act


def _fps(cls: type[System]) -> int:
    return max(1, round(1.0 / cls.dt))


def _draw_task(cls: type[System], rng: np.random.Generator, fixed: System | None) -> System:
    return fixed if fixed is not None else cls.sample(1, rng=rng)


def _stack(tasks: list[System]) -> System:
    """One System holding the single tasks of ``tasks``, in order."""
    first = tasks[0]
    fields = {f.name: np.concatenate([getattr(t.params, f.name) for t in tasks])
              for f in dataclasses.fields(first.params)}
    return type(first)(type(first.params)(**fields),
                       np.concatenate([t.start_mean for t in tasks]))


def _bound(x: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        return np.clip(np.nan_to_num(x, nan=0.0, posinf=STATE_BOUND, neginf=-STATE_BOUND),
                       -STATE_BOUND, STATE_BOUND)


class SystemEnv(gymnasium.Env[np.ndarray, np.ndarray]):
    """One benchmark system as a Gymnasium environment (see the module docstring).

    Parameters
    ----------
    system : str
        A name of :data:`proxreg_rl.systems.NAMES`.
    task : System, optional
        A one-task system: used for every episode. Default: a new task at every reset.
    action_bound : float, "default", "paper" or None, optional
        Half-width of the action box: ``"default"`` is the system's :data:`ACTION_BOUNDS`
        entry; ``None`` or ``"paper"`` an unbounded box (the seed's setting, no clipping).
    render_mode : {None, "rgb_array", "human"}, optional
        ``"rgb_array"``: :meth:`render` returns a plot of the episode; ``"human"``: shown in
        a window at every step (see the module docstring).
    dtype : numpy.float32 or numpy.float64, optional
        dtype of the spaces (and of the observations); default float32.

    Attributes
    ----------
    system : System
        The current task (one task), set by :meth:`reset`.
    state : numpy.ndarray
        The current state, shape ``(state_dim,)``.

    """

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 20}

    def __init__(self, system: str = "spring_mass", *, task: System | None = None,
                 action_bound: float | str | None = "default", render_mode: str | None = None,
                 dtype: Any = np.float32) -> None:
        self._cls = _system_class(system)
        self.render_mode = check_render_mode(render_mode)
        self.metadata = {"render_modes": list(RENDER_MODES), "render_fps": _fps(self._cls)}
        self._fixed = None if task is None else _check_task(task, self._cls, 1, "`task`")
        self.action_bound = _check_bound(action_bound, system)
        self._dtype = _check_dtype(dtype)
        self.observation_space, self.action_space = _spaces(self._cls, self.action_bound,
                                                            self._dtype)
        self._low = self.action_space.low.astype(np.float64)
        self._high = self.action_space.high.astype(np.float64)
        self._plot = (None if self.render_mode is None else
                      EpisodePlot(system, self._cls.dt, self._cls.state_dim,
                                  self._cls.action_dim, self.action_bound))
        self.system: System | None = None
        self.state: np.ndarray | None = None

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Draw a task (unless fixed) and a start state; return ``(observation, info)``.

        ``options`` may hold ``"task"`` (a one-task System for this episode) and ``"state"``
        (the start state, shape ``(state_dim,)``). ``info`` is ``{}``.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = set(options) - {"task", "state"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; valid: 'task', 'state'")
        fixed = self._fixed
        if options.get("task") is not None:
            fixed = _check_task(options["task"], self._cls, 1, "options['task']")
        self.system = _draw_task(self._cls, self.np_random, fixed)
        x0 = self.system.reset(1, rng=self.np_random)[0, 0]
        if options.get("state") is not None:
            x0 = np.array(options["state"], dtype=float)
            if x0.shape != (self._cls.state_dim,) or not np.isfinite(x0).all():
                raise ValueError(f"options['state'] must be finite with shape "
                                 f"({self._cls.state_dim},), got {x0.shape}")
        self.state = _bound(x0)
        if self._plot is not None:
            self._plot.start(self.state)
            if self.render_mode == "human":
                self.render()
        return self.state.astype(self._dtype), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply ``action`` for one control period ``dt``.

        Returns ``(observation, reward, terminated, truncated, info)`` with ``reward = -‖x_t‖``
        of the state before the step; ``terminated`` and ``truncated`` are always False (the
        time limit is the ``TimeLimit`` wrapper's); ``info`` is ``{}``.
        """
        if self.state is None or self.system is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        u = np.asarray(action, dtype=float).reshape(self.action_space.shape)
        u = np.clip(u, self._low, self._high)
        x, u = self.state[None, None], u[None, None]
        reward = float(self.system.reward(x, u)[0, 0])
        with np.errstate(over="ignore", invalid="ignore"):
            self.state = _bound(self.system.step(x, u)[0, 0])
        if self._plot is not None:
            self._plot.record(u[0, 0], self.state)
            if self.render_mode == "human":
                self.render()
        return self.state.astype(self._dtype), reward, False, False, {}

    def render(self) -> np.ndarray | None:
        """Draw the episode so far: an RGB array (``"rgb_array"``) or a window (``"human"``).

        Returns ``None`` when ``render_mode`` is None or ``"human"``.
        """
        if self._plot is None:
            return None
        if self.state is None:
            raise gymnasium.error.ResetNeeded("call reset() before render()")
        if self.render_mode == "rgb_array":
            return self._plot.rgb_array()
        self._plot.human(self.metadata["render_fps"])
        return None

    def close(self) -> None:
        """Close the render window, if any."""
        if self._plot is not None:
            self._plot.close()


class SystemVectorEnv(VectorEnv):
    """``num_envs`` copies of one system, stepped as one batch-native System.

    Sub-environment ``i`` reset with ``seed=s`` matches :class:`SystemEnv` reset with
    ``seed=s + i`` (``seed`` may also be a list of ``num_envs`` seeds). Episodes are truncated
    after ``max_episode_steps``; a finished sub-environment is reset by the next ``step``, which
    ignores its action and returns reward 0 (``AutoresetMode.NEXT_STEP``).

    Parameters
    ----------
    num_envs : int
        Number of sub-environments.
    system : str
        A name of :data:`proxreg_rl.systems.NAMES`.
    max_episode_steps : int, optional
        Episode length, default 150.
    task : System, optional
        Fixed tasks: a System holding ``num_envs`` tasks (one per sub-environment) or one task
        (shared). Default: each sub-environment draws a new task at each of its resets.
    action_bound : float, "default", "paper" or None, optional
        As for :class:`SystemEnv`.
    render_mode : {None, "rgb_array", "human"}, optional
        ``"rgb_array"``: :meth:`render` returns a tuple with one frame per sub-environment
        (as :class:`gymnasium.vector.SyncVectorEnv` does); ``"human"`` shows sub-environment
        0 in a window.
    dtype : numpy.float32 or numpy.float64, optional
        dtype of the spaces; default float32.

    Attributes
    ----------
    system : System
        The current tasks, one per sub-environment (``system.n_tasks == num_envs``).
    state : numpy.ndarray
        ``(num_envs, state_dim)``.

    """

    metadata: dict[str, Any] = {"render_modes": list(RENDER_MODES), "render_fps": 20,
                                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, system: str = "spring_mass", *,
                 max_episode_steps: int = MAX_EPISODE_STEPS, task: System | None = None,
                 action_bound: float | str | None = "default", render_mode: str | None = None,
                 dtype: Any = np.float32) -> None:
        self._cls = _system_class(system)
        self.num_envs = systems.base.check_n_tasks(num_envs, "num_envs")
        self.max_episode_steps = systems.base.check_n_tasks(max_episode_steps,
                                                            "max_episode_steps")
        self.render_mode = check_render_mode(render_mode)
        self.metadata = {"render_modes": list(RENDER_MODES), "render_fps": _fps(self._cls),
                         "autoreset_mode": AutoresetMode.NEXT_STEP}
        self._fixed: list[System] | None = None
        if task is not None:
            _check_task(task, self._cls, (1, self.num_envs), "`task`")
            self._fixed = [task.select(0 if task.n_tasks == 1 else i)
                           for i in range(self.num_envs)]
        self.action_bound = _check_bound(action_bound, system)
        self._dtype = _check_dtype(dtype)
        obs, act = _spaces(self._cls, self.action_bound, self._dtype)
        self._low = act.low.astype(np.float64)
        self._high = act.high.astype(np.float64)
        self._plots = ([] if self.render_mode is None else
                       [EpisodePlot(f"{system} [{i}]", self._cls.dt, self._cls.state_dim,
                                    self._cls.action_dim, self.action_bound)
                        for i in range(self.num_envs)])
        self.single_observation_space, self.single_action_space = obs, act
        self.observation_space = batch_space(obs, self.num_envs)
        self.action_space = batch_space(act, self.num_envs)
        self._rngs: list[np.random.Generator] | None = None
        self._tasks: list[System] = []
        self.system: System | None = None
        self.state: np.ndarray | None = None
        self._steps = np.zeros(self.num_envs, dtype=int)
        self._prev_done = np.zeros(self.num_envs, dtype=bool)

    def _reset_one(self, i: int, task: System | None = None) -> np.ndarray:
        rng = self._rngs[i]
        fixed = task if task is not None else (None if self._fixed is None else self._fixed[i])
        self._tasks[i] = _draw_task(self._cls, rng, fixed)
        return self._tasks[i].reset(1, rng=rng)[0, 0]

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every sub-environment; return ``(observations (num_envs, state_dim), {})``.

        ``options`` may hold ``"task"`` (a System with ``num_envs`` tasks, or one shared task,
        for these episodes) and ``"state"`` (start states ``(num_envs, state_dim)``).
        """
        n = self.num_envs
        if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
            seeds: list[int | None] = [int(seed) + i for i in range(n)]
        elif seed is None:
            seeds = [None] * n
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"`seed` must be an int or a list of {n} seeds, "
                                 f"got {len(seeds)} seeds")
        super().reset(seed=None if seed is None else seeds[0])
        if self._rngs is None:
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        else:
            self._rngs = [r if s is None else seeding.np_random(s)[0]
                          for r, s in zip(self._rngs, seeds, strict=True)]
        options = dict(options or {})
        unknown = set(options) - {"task", "state"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; valid: 'task', 'state'")
        tasks: list[System | None] = [None] * n
        if options.get("task") is not None:
            t = _check_task(options["task"], self._cls, (1, n), "options['task']")
            tasks = [t.select(0 if t.n_tasks == 1 else i) for i in range(n)]
        self._tasks = [None] * n  # type: ignore[list-item]
        x0 = np.stack([self._reset_one(i, tasks[i]) for i in range(n)])
        if options.get("state") is not None:
            x0 = np.array(options["state"], dtype=float)
            if x0.shape != (n, self._cls.state_dim) or not np.isfinite(x0).all():
                raise ValueError(f"options['state'] must be finite with shape "
                                 f"({n}, {self._cls.state_dim}), got {x0.shape}")
        self.system = _stack(self._tasks)
        self.state = _bound(x0)
        self._steps[:] = 0
        self._prev_done[:] = False
        for plot, x in zip(self._plots, self.state, strict=False):
            plot.start(x)
        if self.render_mode == "human":
            self.render()
        return self.state.astype(self._dtype), {}

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                          dict[str, Any]]:
        """Step every sub-environment at once (``actions``: ``(num_envs, action_dim)``).

        Returns ``(observations, rewards, terminated, truncated, info)``; ``info`` is ``{}``.
        """
        if self.state is None or self.system is None:
            raise gymnasium.error.ResetNeeded("call reset() before step()")
        shape = self.action_space.shape
        u = np.asarray(actions, dtype=float)
        if u.shape != shape:
            raise ValueError(f"`actions` must have shape {shape}, got {u.shape}")
        u = np.clip(u, self._low, self._high)
        x = self.state[:, None]
        rewards = self.system.reward(x, u[:, None])[:, 0]
        with np.errstate(over="ignore", invalid="ignore"):
            nxt = _bound(self.system.step(x, u[:, None])[:, 0])
        self._steps += 1
        done = self._prev_done
        if done.any():
            for i in np.flatnonzero(done):
                nxt[i] = _bound(self._reset_one(int(i)))
            self.system = _stack(self._tasks)
            rewards[done] = 0.0
            self._steps[done] = 0
        self.state = nxt
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = self._steps >= self.max_episode_steps
        for i, plot in enumerate(self._plots):
            if done[i]:
                plot.start(nxt[i])
            else:
                plot.record(u[i], nxt[i])
        if self.render_mode == "human":
            self.render()
        self._prev_done = truncated.copy()
        return self.state.astype(self._dtype), rewards, terminated, truncated, {}

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One frame per sub-environment (``"rgb_array"``), or a window of sub-environment 0."""
        if not self._plots:
            return None
        if self.state is None:
            raise gymnasium.error.ResetNeeded("call reset() before render()")
        if self.render_mode == "rgb_array":
            return tuple(plot.rgb_array() for plot in self._plots)
        self._plots[0].human(self.metadata["render_fps"])
        return None

    def close_extras(self, **kwargs: Any) -> None:
        """Close the render window, if any."""
        for plot in self._plots:
            plot.close()


def register_envs() -> None:
    """Register the six environments with Gymnasium (idempotent; done on import)."""
    for name, env_id in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="proxreg_rl.envs:SystemEnv",
            vector_entry_point="proxreg_rl.envs:SystemVectorEnv",
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs={"system": name},
        )


register_envs()
