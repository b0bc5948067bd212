"""Drop-in projectors for other RL code: safe actions, projected parameters.

* :class:`ProjectAction` / :class:`VectorProjectAction`: Gymnasium wrappers that project every
  action onto a proxreg set ``K`` before it reaches the environment, and report how far it moved.
* :class:`ProjectedOptimizer`: wraps any ``torch.optim.Optimizer`` so that after every
  ``step()`` the chosen parameters lie in ``K``.
* :func:`project_params`: the same projection for a plain numpy parameter array (a callback for
  any training loop).

torch is optional: it is imported only when a :class:`ProjectedOptimizer` is created.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import VectorWrapper

import proxreg
from proxreg import ProjectionResult, Set, Status

__all__ = ["ProjectAction", "VectorProjectAction", "ProjectedOptimizer", "project_params"]

_TORCH_MESSAGE = "ProjectedOptimizer needs torch: pip install 'proxreg[torch]'"


def _check_set(K: Any) -> Set:
    if not isinstance(K, Set):
        raise TypeError(f"`K` must be a proxreg set, got {type(K).__name__}")
    return K


def _check_penalty(penalty: Any) -> float:
    if (isinstance(penalty, bool) or not isinstance(penalty, numbers.Real)
            or not math.isfinite(penalty) or penalty < 0):
        raise ValueError(f"`penalty` must be a finite number >= 0, got {penalty!r}")
    return float(penalty)


def _action_dim(space: Any, K: Set) -> int:
    from gymnasium import spaces

    if not isinstance(space, spaces.Box):
        raise TypeError(f"the action space must be a gymnasium.spaces.Box, got {space!r}")
    dim = int(np.prod(space.shape))
    if K.dim != dim:
        raise proxreg.DimensionError(
            f"`K` has dimension {K.dim} but the action space {space} has {dim} components"
        )
    return dim


def _is_closed_form(K: Set, options: dict) -> bool:
    return options.get("metric") is None and all(
        pc.kind in ("leaf", "outside_ball") for pc in K.pieces
    )


def _check_options(K: Set, options: dict) -> None:
    """Validate ``options`` once, at construction, through proxreg's own validator."""
    proxreg.project_batch(K, np.zeros((0, K.dim)), **options)


def _labels(K: Set, piece: np.ndarray) -> list[str]:
    pieces = K.pieces
    return [pieces[k].label if k >= 0 else "" for k in np.asarray(piece).tolist()]


def _no_point(status: Status) -> RuntimeError:
    return RuntimeError(
        f"the projection onto `K` found no feasible point (status {status.value!r}); "
        "is `K` empty, or are the limits (max_nodes, time_limit) too tight?"
    )


def _project_rows(K: Set, A: np.ndarray, options: dict) -> dict[str, Any]:
    """Project the rows of ``A`` onto ``K``; return the projections and the info arrays."""
    res = proxreg.project_batch(K, A, **options)
    if not np.isfinite(res.x).all():
        bad = int(np.flatnonzero(~np.isfinite(res.x).all(axis=1))[0])
        raise _no_point(res.status[bad])
    return {
        "result": res,
        "x": res.x,
        "projection_distance": res.distance,
        "projection_piece": res.piece,
        "projection_piece_label": np.array(_labels(K, res.piece), dtype=object),
        "action_was_safe": res.distance == 0.0,
        "projection_status": np.array([s.value for s in res.status], dtype=object),
    }


class ProjectAction(gymnasium.ActionWrapper):
    """Project every action onto a proxreg set ``K`` before the environment sees it.

    Parameters
    ----------
    env : gymnasium.Env
        An environment with a ``Box`` action space of ``K.dim`` components (flattened).
    K : proxreg.Set
        The safe actions (any union / intersection / complement of convex leaves).
    penalty : float, optional
        ``reward - penalty * projection_distance`` is returned; default 0.
    **project_options
        Options of :func:`proxreg.project` (``max_nodes``, ``rel_gap``, ``metric``, ...),
        validated at construction.

    Attributes
    ----------
    K : proxreg.Set
        The safe set.
    last_result : proxreg.ProjectionResult or proxreg.BatchResult
        The certificate of the latest projection.

    Notes
    -----
    When every normal-form piece of ``K`` has a closed form (boxes, balls, half-spaces,
    outsides of balls and unions of these) the projection is :func:`proxreg.project_batch`'s
    array formula (microseconds); otherwise :func:`proxreg.project` runs branch and bound. An
    action already in ``K`` is passed through unchanged. ``info`` gains

    ``projection_distance`` (float), ``projection_piece`` (int, index into ``K.pieces``;
    -1 when none), ``projection_piece_label`` (str, the leaves that piece came from),
    ``action_was_safe`` (bool: the action was in ``K`` and passed through unchanged) and
    ``projection_status`` (str, a :class:`~proxreg.Status` value; ``"optimal"`` certifies the
    projection).

    If ``K`` reaches outside the environment's action box, the environment clips the projected
    action; choose ``K`` inside the box. A projection that finds no feasible point (empty ``K``)
    raises ``RuntimeError``.

    Examples
    --------
    >>> import gymnasium, proxreg, proxreg_rl.envs
    >>> K = proxreg.Box([-5], [-0.5]) | proxreg.Box([0.5], [5])   # |u| in [0.5, 5]
    >>> env = ProjectAction(gymnasium.make("proxreg_rl/SpringMass-v0"), K, penalty=0.1)
    >>> _ = env.reset(seed=0)
    >>> obs, r, term, trunc, info = env.step([0.2])
    >>> round(info["projection_distance"], 12), info["action_was_safe"]
    (0.3, False)

    """

    def __init__(self, env: gymnasium.Env, K: Set, *, penalty: float = 0.0,
                 **project_options: Any) -> None:
        super().__init__(env)
        self.K = _check_set(K)
        self._shape = env.action_space.shape
        self._dim = _action_dim(env.action_space, self.K)
        self.penalty = _check_penalty(penalty)
        _check_options(self.K, project_options)
        self.project_options = dict(project_options)
        self._closed_form = _is_closed_form(self.K, self.project_options)
        self.last_result: Any = None

    def _project(self, action: Any) -> tuple[np.ndarray, dict[str, Any]]:
        a = np.asarray(action, dtype=float)
        if a.size != self._dim:
            raise ValueError(f"`action` must have shape {self._shape}, got {a.shape}")
        a = a.reshape(self._dim)
        if self._closed_form:
            out = _project_rows(self.K, a[None], self.project_options)
            self.last_result = out.pop("result")
            y = out.pop("x")[0]
            info = {k: v[0] for k, v in out.items()}
        else:
            r = proxreg.project(self.K, a, **self.project_options)
            if not np.isfinite(r.x).all():
                raise _no_point(r.status)
            self.last_result = r
            y = r.x
            info = {"projection_distance": r.distance, "projection_piece": r.piece,
                    "projection_piece_label": _labels(self.K, np.array([r.piece]))[0],
                    "action_was_safe": r.distance == 0.0,
                    "projection_status": r.status.value}
        info = {"projection_distance": float(info["projection_distance"]),
                "projection_piece": int(info["projection_piece"]),
                "projection_piece_label": str(info["projection_piece_label"]),
                "action_was_safe": bool(info["action_was_safe"]),
                "projection_status": str(info["projection_status"])}
        dtype = getattr(self.env.action_space, "dtype", np.float64)
        return y.reshape(self._shape).astype(dtype, copy=False), info

    def action(self, action: Any) -> np.ndarray:
        """Return the projection of ``action`` onto ``K``."""
        return self._project(action)[0]

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Project ``action``, step the environment, subtract the penalty, extend ``info``."""
        y, pinfo = self._project(action)
        obs, reward, terminated, truncated, info = self.env.step(y)
        if self.penalty:
            reward = reward - self.penalty * pinfo["projection_distance"]
        return obs, reward, terminated, truncated, {**info, **pinfo}


class VectorProjectAction(VectorWrapper):
    """The vector-environment version of :class:`ProjectAction`.

    Parameters
    ----------
    env : gymnasium.vector.VectorEnv
        A vector environment whose ``single_action_space`` is a ``Box`` of ``K.dim`` components.
    K : proxreg.Set
        The safe actions.
    penalty : float, optional
        ``rewards - penalty * projection_distance`` (not applied to a sub-environment that
        is being auto-reset, whose action is ignored); default 0.
    **project_options
        Options of :func:`proxreg.project`.

    Attributes
    ----------
    K : proxreg.Set
        The safe set.
    last_result : proxreg.BatchResult
        The certificates of the latest projections.

    Notes
    -----
    All rows are projected by one :func:`proxreg.project_batch` call: array operations for
    closed-form sets, branch and bound row by row otherwise. ``info`` gains the fields of
    :class:`ProjectAction` as ``(num_envs,)`` arrays, each with its ``"_<name>"`` mask
    (Gymnasium's vector-info convention).

    """

    def __init__(self, env: Any, K: Set, *, penalty: float = 0.0,
                 **project_options: Any) -> None:
        super().__init__(env)
        self.K = _check_set(K)
        self._shape = env.single_action_space.shape
        self._dim = _action_dim(env.single_action_space, self.K)
        self.penalty = _check_penalty(penalty)
        _check_options(self.K, project_options)
        self.project_options = dict(project_options)
        self._prev_done = np.zeros(self.num_envs, dtype=bool)
        self.last_result: Any = None

    def reset(self, *, seed: Any = None, options: dict[str, Any] | None = None) -> Any:
        """Reset the environments (and forget which ones were done)."""
        self._prev_done[:] = False
        return self.env.reset(seed=seed, options=options)

    def _project(self, actions: Any) -> tuple[np.ndarray, dict[str, Any]]:
        A = np.asarray(actions, dtype=float)
        if A.size != self.num_envs * self._dim:
            raise ValueError(f"`actions` must have shape {(self.num_envs,) + self._shape}, "
                             f"got {A.shape}")
        A = A.reshape(self.num_envs, self._dim)
        out = _project_rows(self.K, A, self.project_options)
        self.last_result = out.pop("result")
        dtype = getattr(self.env.single_action_space, "dtype", np.float64)
        Y = out.pop("x").reshape((self.num_envs,) + self._shape).astype(dtype, copy=False)
        return Y, out

    def actions(self, actions: Any) -> np.ndarray:
        """Return the projections of the rows of ``actions`` onto ``K``."""
        return self._project(actions)[0]

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        """Project every row, step, subtract the penalty, add the info arrays."""
        Y, out = self._project(actions)
        obs, rewards, terminated, truncated, info = self.env.step(Y)
        if self.penalty:
            # next-step autoreset: a sub-environment done last step ignored its action
            live = ~self._prev_done
            rewards = rewards - self.penalty * out["projection_distance"] * live
        self._prev_done = np.logical_or(terminated, truncated)
        info = dict(info)
        for k, v in out.items():
            info[k] = v
            info["_" + k] = np.ones(self.num_envs, dtype=bool)
        return obs, rewards, terminated, truncated, info


# -- parameters ------------------------------------------------------------------------------

def project_params(theta: Any, K: Set, **project_options: Any) -> tuple[np.ndarray,
                                                                         ProjectionResult]:
    """Project a parameter array onto ``K`` (flattened, row-major).

    Parameters
    ----------
    theta : array_like
        Parameters of any shape with ``K.dim`` entries in total.
    K : proxreg.Set
        The constraint set.
    **project_options
        Options of :func:`proxreg.project`.

    Returns
    -------
    theta_projected : numpy.ndarray
        Same shape as ``theta``: ``proxreg.project(K, theta.ravel()).x`` reshaped.
    result : proxreg.ProjectionResult
        The certificate (``distance``, ``status``, ``piece``...).

    Raises
    ------
    proxreg.DimensionError
        If ``theta`` does not have ``K.dim`` entries.
    RuntimeError
        If no feasible point was found (``K`` empty, or limits too tight).

    Examples
    --------
    >>> import numpy as np, proxreg
    >>> K = proxreg.Box([-1, -1], [1, 1]) - proxreg.Ball([0, 0], 0.5)
    >>> theta, res = project_params(np.array([[0.1, 0.0]]), K)
    >>> theta.round(6).tolist(), res.status.value
    ([[0.5, 0.0]], 'optimal')

    """
    _check_set(K)
    t = np.asarray(theta, dtype=float)
    if t.size != K.dim:
        raise proxreg.DimensionError(
            f"`theta` must have {K.dim} entries in total (K.dim), got shape {t.shape}"
        )
    res = proxreg.project(K, t.reshape(-1), **project_options)
    if not np.isfinite(res.x).all():
        raise _no_point(res.status)
    return np.asarray(res.x).reshape(t.shape), res


def _require_torch():
    try:
        import torch
    except ImportError as exc:
        raise ImportError(_TORCH_MESSAGE) from exc
    return torch


class ProjectedOptimizer:
    """Keep chosen parameters of a torch model in a proxreg set ``K`` while training.

    After every ``step()`` of the wrapped optimizer, the parameters in ``params`` (flattened
    and concatenated in the order given) are replaced, under ``torch.no_grad()``, by their
    Euclidean projection onto ``K``. The parameters are also projected once at construction, so
    the constraint holds from the first forward pass.

    Parameters
    ----------
    optimizer : torch.optim.Optimizer
        Any optimizer; it still owns the update rule, its state and its ``param_groups``.
    params : iterable of torch.Tensor
        The constrained parameters (a subset of the optimizer's); their total number of
        entries must be ``K.dim``. Other parameters are left to the optimizer alone.
    K : proxreg.Set
        The constraint set.
    **project_options
        Options of :func:`proxreg.project` (``max_nodes``, ``rel_gap``, ``metric``, ...).

    Attributes
    ----------
    optimizer : torch.optim.Optimizer
        The wrapped optimizer (give this one to a learning-rate scheduler).
    params : list of torch.Tensor
        The constrained parameters.
    last_result : proxreg.ProjectionResult
        The certificate of the latest projection (``distance`` is how far it moved them).

    Notes
    -----
    The projection is computed in float64 and written back in the parameters' dtype: float32
    parameters satisfy ``K`` up to float32 rounding (about 1e-7 relative); use float64
    parameters when membership must hold to ``feas_tol``. Anything else (``zero_grad``,
    ``state_dict``, ``param_groups``, ...) is forwarded to ``optimizer``.

    Examples
    --------
    >>> import torch, proxreg
    >>> w = torch.nn.Parameter(torch.zeros(2, dtype=torch.float64))
    >>> K = proxreg.Box([-1, -1], [1, 1]) - proxreg.Ball([0, 0], 0.5)   # non-convex
    >>> opt = ProjectedOptimizer(torch.optim.SGD([w], lr=0.1), [w], K)
    >>> bool(K.contains(w.detach().numpy()))
    True

    """

    def __init__(self, optimizer: Any, params: Iterable[Any], K: Set,
                 **project_options: Any) -> None:
        torch = _require_torch()
        if not isinstance(optimizer, torch.optim.Optimizer):
            raise TypeError(f"`optimizer` must be a torch.optim.Optimizer, "
                            f"got {type(optimizer).__name__}")
        self.optimizer = optimizer
        self.params = list(params)
        if not self.params:
            raise ValueError("`params` must contain at least one tensor")
        for i, p in enumerate(self.params):
            if not isinstance(p, torch.Tensor):
                raise TypeError(f"`params[{i}]` must be a torch.Tensor, got {type(p).__name__}")
        owned = {id(p) for g in optimizer.param_groups for p in g["params"]}
        if any(id(p) not in owned for p in self.params):
            raise ValueError("every tensor in `params` must be one of the optimizer's parameters")
        self.K = _check_set(K)
        total = sum(p.numel() for p in self.params)
        if total != self.K.dim:
            raise proxreg.DimensionError(
                f"`params` have {total} entries in total but `K` has dimension {self.K.dim}"
            )
        _check_options(self.K, project_options)
        self.project_options = dict(project_options)
        self.last_result: ProjectionResult = self.project()

    def project(self) -> ProjectionResult:
        """Project the constrained parameters onto ``K`` now; return the certificate."""
        torch = _require_torch()
        with torch.no_grad():
            theta = np.concatenate([p.detach().cpu().double().reshape(-1).numpy()
                                    for p in self.params])
            y, res = project_params(theta, self.K, **self.project_options)
            if res.distance > 0:
                start = 0
                for p in self.params:
                    n = p.numel()
                    p.copy_(torch.from_numpy(y[start:start + n]).reshape(p.shape))
                    start += n
        self.last_result = res
        return res

    def step(self, closure: Any = None) -> Any:
        """Take the optimizer's step, then project; return the closure's loss (if any)."""
        loss = self.optimizer.step() if closure is None else self.optimizer.step(closure)
        self.project()
        return loss

    def zero_grad(self, set_to_none: bool = True) -> None:
        """Forward to ``optimizer.zero_grad``."""
        self.optimizer.zero_grad(set_to_none=set_to_none)

    def __getattr__(self, name: str) -> Any:
        if name == "optimizer":  # not yet set (during __init__)
            raise AttributeError(name)
        return getattr(self.optimizer, name)

    def __repr__(self) -> str:
        return (f"ProjectedOptimizer({type(self.optimizer).__name__}, "
                f"{len(self.params)} tensor(s), K.dim={self.K.dim})")
