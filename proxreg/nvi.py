"""Non-convex variational inequalities: the natural residual, Mann and two-step iterations.

For an operator ``T`` and a closed set ``K`` (convex or prox-regular), ``u* ∈ K`` solves the
(non-convex) variational inequality NVI(T, K) when it is a fixed point of the projected step::

    u* = Proj_K[u* - ρ T(u*)]        (ρ > 0)

The *natural residual* ``‖u - Proj_K[u - ρT(u)]‖`` is zero exactly at such fixed points. The
solvers follow the seed paper (Algorithms 1 and 2), written for any operator ``T`` (in policy
search ``T`` is the negated gradient of the return):

* :class:`Mann`: ``u ← (1 - α_t) u + α_t Proj_K[u - ρT(u)]``;
* :class:`TwoStep`: ``μ_t = (1 - β_t) u + β_t Proj_K[u - ρT(u)]``, then
  ``u ← (1 - α_t) u + α_t Proj_K[μ_t - ρT(μ_t)]``.

Both are frozen dataclasses with ``init_state`` / ``update`` / ``run`` (the jaxopt protocol): all
progress lives in an explicit :class:`NVIState`, never on the solver object.

Membership
    The projected points ``state.projected`` always lie in ``K``. The iterates themselves are
    convex combinations of ``u`` and a projected point, so for ``α < 1`` and a non-convex ``K``
    they may leave ``K`` (a chord of a sphere passes through the excluded ball). Use ``α = 1``,
    or ``state.projected``, when every point must be feasible.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .errors import (
    DimensionError,
    InvalidPointError,
    InvalidSetError,
    OptionError,
    ProxregError,
    SolverError,
)
from .result import Status
from .sets.base import Set

__all__ = ["natural_residual", "NVIState", "Mann", "TwoStep"]

Schedule = float | Callable[[int], float]

_PROJECT_OPTIONS = {"backend", "metric", "abs_gap", "rel_gap", "min_box", "max_nodes",
                    "time_limit", "feas_tol", "callback", "backend_options"}


class NVIState(NamedTuple):
    """The state of a :class:`Mann` or :class:`TwoStep` iteration at the current ``u``.

    Attributes
    ----------
    iteration : int
        Updates done so far (0 after :meth:`Mann.init_state`).
    residual : float
        The natural residual ``‖u - Proj_K[u - ρT(u)]‖`` at the current ``u``.
    evaluations : int
        Operator calls so far.
    projections : int
        Projections so far.
    projection_distance : float
        How far the last projection moved its input point.
    uncertified : int
        Projections (through :func:`proxreg.project`) whose status was not ``OPTIMAL``; always 0
        for a callable projector.
    projected : numpy.ndarray
        ``Proj_K[u - ρT(u)]`` at the current ``u`` (a member of ``K``); the next update starts
        from it, so pass back the state returned with ``u``.

    """

    iteration: int
    residual: float
    evaluations: int
    projections: int
    projection_distance: float
    uncertified: int
    projected: np.ndarray


# -- validation ------------------------------------------------------------------------------
def _real(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise OptionError(f"`{name}` must be a finite number, got {value!r}")
    return float(value)


def _check_rho(rho) -> float:
    v = _real(rho, "rho")
    if v <= 0:
        raise OptionError(f"`rho` must be > 0, got {rho!r}")
    return v


def _check_schedule(value, name: str) -> None:
    if callable(value):
        return
    v = _real(value, name) if not isinstance(value, bool) else None
    if v is None or not 0.0 <= v <= 1.0:
        raise OptionError(
            f"`{name}` must be a number in [0, 1] or a schedule t -> float, got {value!r}"
        )


def _step(value, name: str, t: int) -> float:
    if not callable(value):
        return float(value)
    try:
        v = value(t)
    except ProxregError:
        raise
    except (TypeError, ValueError, ArithmeticError, LookupError) as exc:
        raise OptionError(f"`{name}` schedule raised {type(exc).__name__} at t={t}: {exc}") from exc
    if isinstance(v, np.ndarray) and v.shape == ():
        v = v.item()
    if (isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v)
            or not 0.0 <= v <= 1.0):
        raise OptionError(
            f"`{name}` schedule returned {v!r} at t={t}; expected a number in [0, 1]"
        )
    return float(v)


def _check_operator(operator) -> None:
    if not callable(operator):
        raise OptionError(f"`operator` must be callable u -> T(u), got {type(operator).__name__}")


def _check_projector(projector) -> None:
    if isinstance(projector, Set):
        return
    if not callable(projector):
        raise OptionError(
            "`projector` must be a proxreg Set or a callable point -> projected point, "
            f"got {type(projector).__name__}"
        )


def _check_project_options(options) -> dict:
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise OptionError(f"`project_options` must be a dict, got {type(options).__name__}")
    unknown = set(options) - _PROJECT_OPTIONS
    if unknown:
        raise OptionError(f"`project_options` has unknown option(s) {sorted(unknown)}; "
                          f"valid: {sorted(_PROJECT_OPTIONS)}")
    return dict(options)


def _as_point(u, name: str, dim: int | None) -> np.ndarray:
    try:
        a = np.array(u, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidPointError(f"`{name}` must be a 1-D array of numbers, got {u!r}") from exc
    if a.ndim != 1 or a.size == 0:
        want = f"({dim},)" if dim is not None else "(n,)"
        raise DimensionError(f"`{name}` must have shape {want}, got {a.shape}")
    if dim is not None and a.shape != (dim,):
        raise DimensionError(f"`{name}` must have shape ({dim},), got {a.shape}")
    if not np.isfinite(a).all():
        raise InvalidPointError(f"`{name}` must be finite, got NaN or infinite entries")
    return a


def _dim_of(projector) -> int | None:
    return projector.dim if isinstance(projector, Set) else None


# -- the two oracles -------------------------------------------------------------------------
def _call_checked(name: str, fn, u: np.ndarray, hint: str = "") -> np.ndarray:
    """Call ``fn(u)`` and check it returned a finite array of ``u``'s shape (named ``name``)."""
    try:
        v = np.asarray(fn(u.copy()), dtype=float)
    except ProxregError:
        raise
    except (TypeError, ValueError) as exc:
        raise InvalidPointError(f"`{name}` did not return an array of numbers: {exc}") from exc
    if v.shape != u.shape:
        raise DimensionError(f"`{name}` must return shape {u.shape}, got {v.shape}")
    if not np.isfinite(v).all():
        raise InvalidPointError(f"`{name}` returned NaN or infinite values{hint}")
    return v


def _apply_operator(operator, u: np.ndarray) -> np.ndarray:
    return _call_checked("operator", operator, u,
                         " (is rho too large, the iteration diverging?)")


def _apply_projector(projector, v: np.ndarray, options: dict) -> tuple[np.ndarray, bool]:
    """Project ``v``; return the point and whether the projection is certified."""
    if isinstance(projector, Set):
        from .project import project

        r = project(projector, v, **options)
        if r.status is Status.EMPTY:
            raise InvalidSetError(f"the projector set is empty: {r.message}")
        if not np.isfinite(r.x).all():
            raise SolverError(f"the projection found no feasible point (status "
                              f"{r.status.value}): {r.message}")
        return np.asarray(r.x, dtype=float), r.success
    y = _call_checked("projector", projector, v)
    return y, True


def natural_residual(T: Callable, u, project, rho: float, *,
                     require_certified: bool = False, **project_options) -> float:
    """Compute the natural residual ``‖u - Proj_K[u - ρT(u)]‖`` of the NVI at ``u``.

    Parameters
    ----------
    T : callable
        The operator, ``T(u) -> array`` of ``u``'s shape.
    u : array_like, shape (n,)
        The point.
    project : Set or callable
        A proxreg set (projected by :func:`proxreg.project`) or a callable ``v -> Proj_K[v]``.
    rho : float
        Step ``ρ > 0``.
    require_certified : bool
        With a set: raise :class:`~proxreg.SolverError` when the projection is not certified
        optimal (a node or time limit was reached). By default the best point found is used, as
        the solvers do (they count such projections in ``NVIState.uncertified``).
    **project_options
        Options of :func:`proxreg.project` (``backend``, ``rel_gap``, ...), with a set only.

    Returns
    -------
    float
        Zero exactly when ``u`` is a fixed point of the projected step (a solution of the NVI).

    Examples
    --------
    >>> import numpy as np, proxreg
    >>> K = proxreg.Box([0, 0], [1, 1])
    >>> float(proxreg.nvi.natural_residual(lambda u: u - 2.0, np.ones(2), K, 0.5))
    0.0

    """
    _check_operator(T)
    _check_projector(project)
    rho = _check_rho(rho)
    opts = _check_project_options(project_options)
    if opts and not isinstance(project, Set):
        raise OptionError("projection options need a proxreg Set as `project`")
    u = _as_point(u, "u", _dim_of(project))
    y, certified = _apply_projector(project, u - rho * _apply_operator(T, u), opts)
    if require_certified and not certified:
        raise SolverError("the projection is not certified optimal (a limit was reached); "
                          "raise max_nodes/time_limit or pass require_certified=False")
    return float(np.linalg.norm(u - y))


# -- solvers ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Iteration:
    operator: Callable
    projector: Set | Callable
    rho: float = 0.9
    alpha: Schedule = 0.8
    project_options: Mapping | None = field(default=None, repr=False, kw_only=True)

    def __post_init__(self):
        _check_operator(self.operator)
        _check_projector(self.projector)
        object.__setattr__(self, "rho", _check_rho(self.rho))
        _check_schedule(self.alpha, "alpha")
        opts = _check_project_options(self.project_options)
        if opts and not isinstance(self.projector, Set):
            raise OptionError("`project_options` need a proxreg Set as `projector`")
        object.__setattr__(self, "project_options", opts)

    # one projected step from a point: (Proj[v - ρT(v)], moved distance, certified)
    def _projected_step(self, v: np.ndarray):
        w = v - self.rho * _apply_operator(self.operator, v)
        y, ok = _apply_projector(self.projector, w, self.project_options)
        return y, float(np.linalg.norm(y - w)), ok

    def init_state(self, u0) -> NVIState:
        """Validate ``u0`` and return the state at it (one operator call and one projection)."""
        u = _as_point(u0, "u0", _dim_of(self.projector))
        y, moved, ok = self._projected_step(u)
        return NVIState(iteration=0, residual=float(np.linalg.norm(u - y)), evaluations=1,
                        projections=1, projection_distance=moved, uncertified=int(not ok),
                        projected=y)

    def update(self, u, state: NVIState) -> tuple[np.ndarray, NVIState]:  # pragma: no cover
        """Do one iteration from ``u`` (with the state returned with ``u``)."""
        raise NotImplementedError

    def _finish(self, u_new: np.ndarray, state: NVIState, evaluations: int, projections: int,
                uncertified: int) -> tuple[np.ndarray, NVIState]:
        y, moved, ok = self._projected_step(u_new)
        return u_new, NVIState(
            iteration=state.iteration + 1, residual=float(np.linalg.norm(u_new - y)),
            evaluations=state.evaluations + evaluations + 1,
            projections=state.projections + projections + 1, projection_distance=moved,
            uncertified=state.uncertified + uncertified + int(not ok), projected=y)

    def run(self, u0, *, max_iter: int = 1000, tol: float = 1e-8
            ) -> tuple[np.ndarray, np.ndarray]:
        """Iterate from ``u0`` until the natural residual is ``<= tol`` or ``max_iter`` updates.

        Parameters
        ----------
        u0 : array_like, shape (n,)
            Starting point.
        max_iter : int
            Largest number of updates.
        tol : float
            Stop when the natural residual at the current ``u`` is at most ``tol`` (``>= 0``).

        Returns
        -------
        u : numpy.ndarray
            The last iterate.
        history : numpy.ndarray
            The natural residual at ``u0`` and after each update (length ``updates + 1``).

        """
        if (isinstance(max_iter, bool) or not isinstance(max_iter, numbers.Integral)
                or max_iter < 0):
            raise OptionError(f"`max_iter` must be an integer >= 0, got {max_iter!r}")
        tol = _real(tol, "tol")
        if tol < 0:
            raise OptionError(f"`tol` must be >= 0, got {tol!r}")
        u = _as_point(u0, "u0", _dim_of(self.projector))
        state = self.init_state(u)
        history = [state.residual]
        while state.iteration < max_iter and state.residual > tol:
            u, state = self.update(u, state)
            history.append(state.residual)
        return u, np.asarray(history)


@dataclass(frozen=True)
class Mann(_Iteration):
    """Mann iteration for NVI(T, K) (the seed's Algorithm 1).

    ``u ← (1 - α_t) u + α_t Proj_K[u - ρT(u)]``

    Parameters
    ----------
    operator : callable
        ``T(u) -> array`` of ``u``'s shape (in policy search, minus the gradient of the return).
    projector : Set or callable
        A proxreg set, projected exactly by :func:`proxreg.project` (uncertified projections are
        counted in ``NVIState.uncertified``), or any callable ``v -> Proj_K[v]``.
    rho : float
        Step ``ρ > 0`` (the seed uses 0.9).
    alpha : float or callable
        ``α ∈ [0, 1]``, or a schedule ``t -> α_t`` (``t = 0, 1, ...``) whose values are checked
        to lie in ``[0, 1]`` (the seed uses 0.8).
    project_options : dict, optional
        Options of :func:`proxreg.project` when ``projector`` is a set.

    Notes
    -----
    The natural residual in the state is evaluated at the new iterate; its projection is reused
    by the next update, so each update costs one operator call and one projection. With
    ``α < 1`` and a non-convex set the iterate may leave ``K``; ``state.projected`` does not.

    Examples
    --------
    >>> import numpy as np, proxreg
    >>> K = proxreg.Box([-1, -1], [1, 1]) - proxreg.Ball([0, 0], 0.5)
    >>> solver = proxreg.nvi.Mann(lambda u: u - np.array([0.1, 0.0]), K, alpha=1.0)
    >>> u, hist = solver.run(np.array([0.9, 0.9]), tol=1e-10)
    >>> np.round(u, 6).tolist(), bool(hist[-1] <= 1e-10)
    ([0.5, 0.0], True)

    """

    def update(self, u, state: NVIState) -> tuple[np.ndarray, NVIState]:
        """Do one Mann step from ``u``; ``state`` must be the one returned with ``u``."""
        u = np.asarray(u, dtype=float)
        a = _step(self.alpha, "alpha", state.iteration)
        u_new = (1.0 - a) * u + a * state.projected
        return self._finish(u_new, state, 0, 0, 0)


@dataclass(frozen=True)
class TwoStep(_Iteration):
    """Two-step iteration for NVI(T, K) (the seed's Algorithm 2, after Noor).

    ``μ_t = (1 - β_t) u + β_t Proj_K[u - ρT(u)]``, then
    ``u ← (1 - α_t) u + α_t Proj_K[μ_t - ρT(μ_t)]``.

    Parameters
    ----------
    operator, projector, rho, alpha, project_options
        As in :class:`Mann`.
    beta : float or callable
        ``β ∈ [0, 1]`` or a schedule ``t -> β_t`` (the seed uses 0.8).

    Notes
    -----
    Each update costs two operator calls and two projections (one at ``μ_t``, one at the new
    iterate, whose result gives the residual and the next ``μ``).

    """

    beta: Schedule = 0.8

    def __post_init__(self):
        super().__post_init__()
        _check_schedule(self.beta, "beta")

    def update(self, u, state: NVIState) -> tuple[np.ndarray, NVIState]:
        """Do one two-step update from ``u``; ``state`` must be the one returned with ``u``."""
        u = np.asarray(u, dtype=float)
        t = state.iteration
        a = _step(self.alpha, "alpha", t)
        b = _step(self.beta, "beta", t)
        mu = (1.0 - b) * u + b * state.projected
        y, _, ok = self._projected_step(mu)
        u_new = (1.0 - a) * u + a * y
        return self._finish(u_new, state, 1, 1, int(not ok))
