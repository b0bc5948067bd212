"""Drop-in projectors for other RL code: safe actions, projected parameters.

* :class:`ProjectAction` / :class:`VectorProjectAction`: Gymnasium wrappers that project every
  action onto a proxreg set ``K`` before it reaches the environment, and report how far it moved.
* :class:`ProjectedOptimizer`: wraps any ``torch.optim.Optimizer`` so that after every
  ``step()`` the chosen parameters lie in ``K``.
* :func:`project_params`: the same projection for a plain numpy parameter array (a callback for
  any training loop).

torch is optional: it is imported when :class:`ProjectedOptimizer` is first accessed (the class,
a ``torch.optim.Optimizer``, lives in :mod:`proxreg_rl.optim`).
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode, VectorWrapper

import proxreg
from proxreg import BatchResult, ProjectionResult, Set, Status
from proxreg.fast import compile_projector

__all__ = ["ProjectAction", "VectorProjectAction", "ProjectedOptimizer", "project_params"]  # noqa: F822 - ProjectedOptimizer: module __getattr__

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


def _inside(K: Set, piece: int, Y: np.ndarray) -> np.ndarray:
    """Whether each row of ``Y`` lies in ``K`` (in piece ``piece`` when known), exactly."""
    if piece >= 0:
        return K.pieces[piece].violation(Y) <= 0.0
    return K.violation(Y) <= 0.0


_MAX_CORNER_DIM = 10

#: Up to this many sub-environments, VectorProjectAction projects row by row (compiled).
_FAST_ROWS = 64


def _round_into(K: Set, y: np.ndarray, piece: int, dtype: np.dtype) -> np.ndarray:
    """``y`` in ``dtype``, rounded so that it stays in ``K`` when a nearby ``dtype`` point allows.

    Casting a projection on a curved boundary (or on a face whose bound is not representable)
    to float32 can move it outside ``K`` by a rounding error. Among the ``2**n`` points of
    ``dtype`` around ``y`` (``n <= 10``), the one inside ``K``'s piece closest to ``y`` is
    returned. At a corner of ``K`` (two boundaries meeting at ``y``) that cell may hold no
    member: then the grids of points ``k = 1, 2, ...`` ulps of ``dtype`` around the cast, per
    coordinate, are searched (up to ``_MAX_ULPS`` ulps and ``_MAX_GRID`` points), and the
    member nearest ``y`` in the first grid that has one is returned; when none has one, the
    plain cast.
    """
    yc = y.astype(dtype)
    yb = yc.astype(np.float64)
    if (yb == y).all():  # representable: nothing moved (faces at float32 bounds, most cases)
        return yc
    if bool(_inside(K, piece, yb[None])[0]) or y.size > _MAX_CORNER_DIM:
        return yc
    lo = np.where(yb <= y, yc, np.nextafter(yc, dtype.type(-np.inf)))
    hi = np.where(yb >= y, yc, np.nextafter(yc, dtype.type(np.inf)))
    n = y.size
    bits = (np.arange(2 ** n)[:, None] >> np.arange(n)) & 1
    C = np.where(bits == 1, hi, lo)
    Cb = C.astype(np.float64)
    ok = _inside(K, piece, Cb)
    if ok.any():
        return _nearest(C[ok], Cb[ok], y)
    # a corner of K: every coordinate moved by up to k ulps of dtype, k = 1, 2, ...
    down, up = [yc], [yc]
    for k in range(1, _MAX_ULPS + 1):
        if (2 * k + 1) ** n > _MAX_GRID:
            break
        down.append(np.nextafter(down[-1], dtype.type(-np.inf)))
        up.append(np.nextafter(up[-1], dtype.type(np.inf)))
        steps = np.stack(down[:0:-1] + up)  # (2k + 1, n): yc moved by -k ... k ulps
        G = np.stack(np.meshgrid(*steps.T, indexing="ij"), axis=-1).reshape(-1, n)
        Gb = G.astype(np.float64)
        ok = _inside(K, piece, Gb)
        if ok.any():
            return _nearest(G[ok], Gb[ok], y)
    return yc


def _nearest(C: np.ndarray, Cb: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Return the row of ``C`` (``Cb`` in float64) nearest ``y``."""
    D = Cb - y
    return C[int(np.argmin(np.einsum("ij,ij->i", D, D)))]


_MAX_ULPS = 8
"""At a corner of ``K`` :func:`_round_into` searches up to this many ulps of the action's dtype
around the cast (fewer in higher dimensions: at most ``_MAX_GRID`` points)."""

_MAX_GRID = 4096


class ProjectAction(gymnasium.ActionWrapper, gymnasium.utils.RecordConstructorArgs):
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
    last_result : proxreg.ProjectionResult
        The certificate of the latest projection (built when read).

    Notes
    -----
    When every normal-form piece of ``K`` has a closed form (boxes, balls, half-spaces,
    outsides of balls and unions of these) and no ``metric`` is given, the projection is
    compiled once at construction (:func:`proxreg.fast.compile_projector`): a few
    microseconds per action, exact. Otherwise :func:`proxreg.project` runs branch and bound.
    An action already in ``K`` is passed through unchanged. ``info`` gains

    ``projection_distance`` (float), ``projection_piece`` (int, index into ``K.pieces``;
    -1 when none), ``projection_piece_label`` (str, the leaves that piece came from),
    ``action_was_safe`` (bool: the action was in ``K`` and passed through unchanged) and
    ``projection_status`` (str, a :class:`~proxreg.Status` value; ``"optimal"`` certifies the
    projection).

    The projection is computed in float64 and handed to the environment in its action
    space's dtype. For a float32 space the rounding could leave ``K`` by about ``1e-8``
    relative (a point on a sphere, a face at ``0.1``); the wrapper then picks, among the
    float32 neighbours of the projection, the nearest one inside ``K`` (for actions of up to
    10 components), so the action the environment executes is in ``K`` exactly. At a corner
    of ``K`` (two boundaries meeting at the projection) that cell of neighbours may hold no
    member; the float32 points up to 8 ulps away per component are searched then (fewer past
    3 components: at most 4 096 points). Where none of them is in ``K`` (a cusp thinner than
    that) the plain cast is executed, outside ``K`` by float32 rounding.

    If ``K`` reaches outside the environment's action box, the environment clips the projected
    action; choose ``K`` inside the box. A projection that finds no feasible point (empty ``K``)
    raises ``RuntimeError``. The constructor arguments are recorded
    (:class:`gymnasium.utils.RecordConstructorArgs`), so ``env.spec`` can re-create the
    wrapped environment and ``gymnasium.utils.env_checker.check_env`` accepts it.

    Examples
    --------
    >>> import gymnasium, proxreg, proxreg_rl.envs
    >>> K = proxreg.Box([-5], [-0.5]) | proxreg.Box([0.5], [5])   # |u| in [0.5, 5]
    >>> env = ProjectAction(gymnasium.make("proxreg_rl/SpringMass-v0"), K, penalty=0.1)
    >>> _ = env.reset(seed=0)
    >>> obs, r, term, trunc, info = env.step([0.2])
    >>> round(info["projection_distance"], 7), info["action_was_safe"]
    (0.3, False)

    """

    def __init__(self, env: gymnasium.Env, K: Set, *, penalty: float = 0.0,
                 **project_options: Any) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(self, K=K, penalty=penalty,
                                                       **project_options)
        gymnasium.ActionWrapper.__init__(self, env)
        self.K = _check_set(K)
        self._shape = env.action_space.shape
        self._dim = _action_dim(env.action_space, self.K)
        self.penalty = _check_penalty(penalty)
        _check_options(self.K, project_options)
        self.project_options = dict(project_options)
        self._fast = (compile_projector(self.K)
                      if _is_closed_form(self.K, self.project_options) else None)
        self._scalar = self._fast is not None and self._fast._intervals is not None
        self._labels = tuple(pc.label for pc in self.K.pieces)
        self._dtype = np.dtype(getattr(env.action_space, "dtype", np.float64))
        self._f32 = self._dtype != np.float64
        self._last: Any = None

    @property
    def last_result(self) -> ProjectionResult | None:
        """The certificate of the latest projection (``None`` before the first)."""
        last = self._last
        if isinstance(last, tuple):  # the compiled projector's answer, built on demand
            x, y, d, k = last
            self._last = last = self._fast.result(np.atleast_1d(np.float64(x)),
                                                  np.atleast_1d(np.float64(y)), d, k)
        return last

    def _project_scalar(self, a: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        """Project one number: the 1-D closed-form path, plain floats, no arrays."""
        v = float(a.item())
        y, dist, piece = self._fast.scalar(v)
        if piece < 0 or dist != dist:
            raise proxreg.InvalidPointError("`action` must be finite, got NaN or infinite "
                                            "entries")
        self._last = (v, y, dist, piece)
        info = {"projection_distance": dist, "projection_piece": piece,
                "projection_piece_label": self._labels[piece],
                "action_was_safe": dist == 0.0, "projection_status": "optimal"}
        dtype = self._dtype
        if self._f32 and not (dist == 0.0 and a.dtype == dtype):
            yc = dtype.type(y)
            if float(yc) != y and not self._fast.scalar_inside(piece, float(yc)):
                # the rounded value left the piece: its neighbour towards the inside
                for cand in (np.nextafter(yc, dtype.type(-np.inf)),
                             np.nextafter(yc, dtype.type(np.inf))):
                    if self._fast.scalar_inside(piece, float(cand)):
                        yc = cand
                        break
            y = yc
        out = np.array([y], dtype=dtype)
        return (out if self._shape == (1,) else out.reshape(self._shape)), info

    def _project(self, action: Any) -> tuple[np.ndarray, dict[str, Any]]:
        a = np.asarray(action)
        if self._scalar and a.size == 1:
            return self._project_scalar(a)
        exact_input = a.dtype == self._dtype  # an input already in dtype rounds back exactly
        if a.size != self._dim:
            raise ValueError(f"`action` must have shape {self._shape}, got {a.shape}")
        a = a.astype(np.float64).reshape(self._dim)
        if self._fast is not None:
            y, dist, piece = self._fast(a)
            if piece < 0 or dist != dist:  # NaN or infinite entries: no piece is nearest
                raise proxreg.InvalidPointError("`action` must be finite, got NaN or infinite "
                                                "entries")
            self._last = (a, y, dist, piece)
            status = "optimal"
        else:
            r = proxreg.project(self.K, a, **self.project_options)
            if not np.isfinite(r.x).all():
                raise _no_point(r.status)
            self._last = r
            y, dist, piece, status = r.x, r.distance, r.piece, r.status.value
        info = {"projection_distance": float(dist), "projection_piece": int(piece),
                "projection_piece_label": self._labels[piece] if piece >= 0 else "",
                "action_was_safe": dist == 0.0, "projection_status": status}
        if self._dtype == np.float64 or (dist == 0.0 and exact_input):
            out = y.astype(self._dtype, copy=False)
        else:
            out = _round_into(self.K, y, piece, self._dtype)
        return out.reshape(self._shape), info

    def action(self, action: Any) -> np.ndarray:
        """Return the projection of ``action`` onto ``K`` (the action the env executes)."""
        return self._project(action)[0]

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Project ``action``, step the environment, subtract the penalty, extend ``info``."""
        y, pinfo = self._project(action)
        obs, reward, terminated, truncated, info = self.env.step(y)
        if self.penalty:
            reward = reward - self.penalty * pinfo["projection_distance"]
        info.update(pinfo)
        return obs, reward, terminated, truncated, info


class VectorProjectAction(VectorWrapper, gymnasium.utils.RecordConstructorArgs):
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
    On a closed-form set the rows are projected by the compiled projector (up to 64
    sub-environments) or by :func:`proxreg.project_batch`'s array formula (more); other sets
    go through branch and bound row by row. ``info`` gains the fields of
    :class:`ProjectAction` as ``(num_envs,)`` arrays, each with its ``"_<name>"`` mask
    (Gymnasium's vector-info convention). Rows are handed to the environment in its action
    dtype, rounded into ``K`` as :class:`ProjectAction` does. Works with any
    :class:`gymnasium.vector.VectorEnv` (``gymnasium.make_vec``, ``SyncVectorEnv``,
    ``AsyncVectorEnv``) and any autoreset mode (the penalty assumes ``NEXT_STEP``, the
    default, unless the environment's ``metadata["autoreset_mode"]`` says otherwise).

    """

    def __init__(self, env: Any, K: Set, *, penalty: float = 0.0,
                 **project_options: Any) -> None:
        gymnasium.utils.RecordConstructorArgs.__init__(self, K=K, penalty=penalty,
                                                       **project_options)
        VectorWrapper.__init__(self, env)
        self.K = _check_set(K)
        self._shape = env.single_action_space.shape
        self._dim = _action_dim(env.single_action_space, self.K)
        self.penalty = _check_penalty(penalty)
        _check_options(self.K, project_options)
        self.project_options = dict(project_options)
        self._dtype = np.dtype(getattr(env.single_action_space, "dtype", np.float64))
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self._next_step_reset = mode in (AutoresetMode.NEXT_STEP, "NextStep", "next_step")
        self._prev_done = np.zeros(self.num_envs, dtype=bool)
        # a few rows of a closed-form set: the compiled projector row by row beats the batch
        # call's fixed cost; many rows: project_batch's array formula
        self._fast = (compile_projector(self.K) if self.num_envs <= _FAST_ROWS
                      and _is_closed_form(self.K, self.project_options) else None)
        self._labels = np.array([pc.label for pc in self.K.pieces] + [""], dtype=object)
        self._last: Any = None

    @property
    def last_result(self) -> Any:
        """The certificates of the latest projections (a :class:`proxreg.BatchResult`)."""
        last = self._last
        if isinstance(last, tuple):  # the compiled projector's answers, built on demand
            A, Y, dist, piece = last
            m = len(dist)
            self._last = last = BatchResult(
                x=Y, distance=dist, lower_bound=dist.copy(), gap=np.zeros(m),
                status=[Status.OPTIMAL] * m, success=np.ones(m, dtype=bool), piece=piece,
                nodes=np.zeros(m, dtype=int), qp_solves=np.zeros(m, dtype=int),
                solve_time=0.0, backend="closed-form",
                piece_label=[str(x) for x in self._labels[piece]])
        return last

    def _project_fast(self, A: np.ndarray) -> dict[str, Any]:
        fast, n = self._fast, A.shape[0]
        if fast._intervals is not None:
            ys, ds, ks = zip(*[fast.scalar(v) for v in A[:, 0].tolist()], strict=True)
            Y = np.array(ys).reshape(n, 1)
        else:
            rows, ds, ks = zip(*[fast(a) for a in A], strict=True)
            Y = np.array(rows)
        if min(ks) < 0 or any(d != d for d in ds):
            raise proxreg.InvalidPointError("`actions` must be finite, got NaN or infinite "
                                            "entries")
        dist = np.array(ds)
        piece = np.array(ks)
        self._last = (A, Y, dist, piece)
        return {"x": Y, "projection_distance": dist, "projection_piece": piece,
                "projection_piece_label": self._labels[piece],
                "action_was_safe": dist == 0.0,
                "projection_status": np.full(n, "optimal", dtype=object)}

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
        if self._fast is not None:
            out = self._project_fast(A)
        else:
            out = _project_rows(self.K, A, self.project_options)
            self._last = out.pop("result")
        X = out.pop("x")
        Y = X.astype(self._dtype)
        if self._dtype != np.float64:
            moved = np.flatnonzero((Y.astype(np.float64) != X).any(axis=1))  # rounded rows
            for i in moved:
                Y[i] = _round_into(self.K, X[i], int(out["projection_piece"][i]), self._dtype)
        return Y.reshape((self.num_envs,) + self._shape), out

    def actions(self, actions: Any) -> np.ndarray:
        """Return the projections of the rows of ``actions`` onto ``K``."""
        return self._project(actions)[0]

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        """Project every row, step, subtract the penalty, add the info arrays."""
        Y, out = self._project(actions)
        obs, rewards, terminated, truncated, info = self.env.step(Y)
        if self.penalty:
            # next-step autoreset: a sub-environment done last step ignored its action
            live = ~self._prev_done if self._next_step_reset else True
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


def __getattr__(name: str) -> Any:
    # ProjectedOptimizer is a torch.optim.Optimizer subclass: it exists only with torch, and
    # torch is imported on first access (`from proxreg_rl.wrappers import ProjectedOptimizer`)
    if name == "ProjectedOptimizer":
        try:
            import torch  # noqa: F401
        except ImportError:
            return _NoTorchProjectedOptimizer
        from proxreg_rl.optim import ProjectedOptimizer

        return ProjectedOptimizer
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _NoTorchProjectedOptimizer:
    """Stands for ProjectedOptimizer when torch is not installed: constructing it explains."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        raise ImportError(_TORCH_MESSAGE)
