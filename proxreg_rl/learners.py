r"""Safe policy-search learners: the seed's Mann and two-step iterations, and PNAC.

All learners share one protocol (jaxopt style): a frozen dataclass of hyper-parameters with
``init_state(theta0)``, ``update(state, oracle, rng)`` and ``run(theta0, oracle, n, rng)``;
the state is an explicit :class:`LearnerState` NamedTuple and nothing is hidden on the learner.
Every learner works on a *batch of runs* (leading axis ``m``: one row per run, each with its own
constraint), so that many runs can share one batched rollout.

The gradient information comes from an **oracle** ``oracle(theta, rng) -> Sample``: it runs
the policies ``theta`` (``(m, d)``) and returns the eNAC statistics of the episodes.  The
learner applies its own reward shaping (PNAC's penalty) and calls :func:`proxreg_rl.enac.enac`.
An update consists of ``n_stages`` oracle queries; :meth:`query` / :meth:`advance` expose the
stages so that a driver can batch the queries of several learners into one rollout
(:mod:`proxreg_rl.experiment` does), and :meth:`update` simply chains them.

Sign convention: ``w`` is the eNAC natural gradient of the reward (an *ascent* direction), so
the seed's ``theta - rho * grad J`` (``J`` a cost) becomes ``theta + rho * w~``.

Step normalisation ``w~`` (option ``step``):

* ``"unit"`` (default): ``w~ = step_size * w / ||w||``.  Chosen by measurement (see the notes
  in the README section): the raw eNAC ``w`` spans many orders of magnitude across systems and
  iterations (clipped unstable rollouts give ``|w| ~ 1e6``), so an unnormalised step diverges,
  and the KL-bounded step ``sqrt(2 eps / w^T F w) w`` shrinks to nothing on the tasks whose
  Fisher estimate is huge (unstable start, ``psi ~ 1e6``).
* ``"kl"``: ``w~ = sqrt(2 step_size / (w^T F w)) w`` (``F`` the eNAC Fisher estimate).
* ``"raw"``: ``w~ = step_size * w`` (used by the tests with an exact gradient oracle).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import numpy as np

from proxreg_rl.constraints import PROJECTIONS, PaperConstraint, Projections
from proxreg_rl.enac import enac

__all__ = [
    "METHODS",
    "STEPS",
    "LearnerState",
    "Mann",
    "PNAC",
    "Sample",
    "TwoStep",
    "Unconstrained",
    "make_learner",
    "normalised_step",
]

#: Step normalisations accepted by the ``step`` option.
STEPS = ("unit", "kl", "raw")


class Sample(NamedTuple):
    """What an oracle returns for ``m`` policies: the statistics of their episodes.

    Attributes
    ----------
    psi : numpy.ndarray
        ``(m, E, d)`` per-episode (discounted) sums of scores.
    returns : numpy.ndarray
        ``(m, E)`` per-episode discounted returns of the task reward ``r_t = -||x_t - x_g||``.
    cost_returns : numpy.ndarray
        ``(m, E)`` per-episode discounted sums of ``||x_t - x_g||`` (PNAC's penalty base).
    reward : numpy.ndarray
        ``(m,)`` average reward per step over the episodes (the seed's ``R(tau)``).
    cost : numpy.ndarray
        ``(m,)`` average ``||x_t - x_g||`` per step.

    """

    psi: np.ndarray
    returns: np.ndarray
    cost_returns: np.ndarray
    reward: np.ndarray
    cost: np.ndarray


#: ``oracle(theta, rng) -> Sample`` with ``theta`` of shape ``(m, d)``.
Oracle = Callable[[np.ndarray, Any], Sample]


class LearnerState(NamedTuple):
    """State of a learner over a batch of ``m`` runs (all arrays have leading axis ``m``).

    Attributes
    ----------
    iteration : int
        Completed updates.
    theta : numpy.ndarray
        ``(m, d)`` current parameters.
    aux : numpy.ndarray
        ``(m, d)`` the two-step's auxiliary point ``mu`` of the current update (``theta``
        for the other learners).
    evaluations : int
        Oracle calls so far.
    residual : numpy.ndarray
        ``(m,)`` natural residual ``||theta - P(theta + rho w~(theta))||`` at the ``theta``
        of the last update (``nan`` before the first).
    reward : numpy.ndarray
        ``(m,)`` average task reward of the rollouts at the last update's ``theta``.
    learner_reward : numpy.ndarray
        ``(m,)`` the same as the learner saw it (with PNAC's penalty).
    projection_distance : numpy.ndarray
        ``(m,)`` total distance moved by the projections of the last update.
    projection_time : numpy.ndarray
        ``(m,)`` total wall seconds of those projections.
    projected : numpy.ndarray
        ``(m,)`` bool: the last update's step left the set and was projected.
    safeguarded : numpy.ndarray
        ``(m,)`` bool: a convex combination left the (non-convex) set and was re-projected.
    rank_deficient : numpy.ndarray
        ``(m,)`` bool: an eNAC regression of the last update was rank deficient.
    uncertified : numpy.ndarray
        ``(m,)`` int: projections of the last update that proxreg did not certify optimal
        (0 for the decomposition, which is exact by construction for this set).

    """

    iteration: int
    theta: np.ndarray
    aux: np.ndarray
    evaluations: int
    residual: np.ndarray
    reward: np.ndarray
    learner_reward: np.ndarray
    projection_distance: np.ndarray
    projection_time: np.ndarray
    projected: np.ndarray
    safeguarded: np.ndarray
    rank_deficient: np.ndarray
    uncertified: np.ndarray


def row_quadratic_form(w: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Return ``w_r^T M_r w_r`` per row ``r`` (``w (m, d)``, ``matrix (m, d, d)``).

    Computed with elementwise operations across the rows only, so a row's value is bitwise
    the same whatever other rows share the batch (``numpy.einsum`` does not guarantee this:
    its summation order depends on the batch size for some ``d``).
    """
    m, d = w.shape
    out = np.zeros(m)
    for i in range(d):
        row = np.zeros(m)
        for j in range(d):
            row = row + matrix[:, i, j] * w[:, j]
        out = out + w[:, i] * row
    return out


def normalised_step(w: np.ndarray, fisher: np.ndarray, kind: str, size: float) -> np.ndarray:
    """Return the normalised ascent step ``w~`` row by row.

    Parameters
    ----------
    w : numpy.ndarray
        ``(m, d)`` natural-gradient estimates.
    fisher : numpy.ndarray
        ``(m, d, d)`` Fisher estimates (used by ``"kl"``).
    kind : {"unit", "kl", "raw"}
        Normalisation (module docstring).
    size : float or numpy.ndarray
        Step length (``"unit"``), KL bound ``eps`` (``"kl"``) or multiplier (``"raw"``); an
        ``(m,)`` array gives each row its own (a per-task learning rate).

    Returns
    -------
    numpy.ndarray
        ``(m, d)``; rows with ``w = 0`` (or ``w^T F w = 0``) give a zero step.

    """
    size = np.asarray(size, dtype=float)
    if size.ndim == 1:
        size = size[:, None]
    if kind == "raw":
        return size * w
    if kind == "unit":
        norm = np.linalg.norm(w, axis=1, keepdims=True)
        return np.where(norm > 0, size * w / np.where(norm > 0, norm, 1.0), 0.0)
    if kind == "kl":
        quad = row_quadratic_form(w, fisher)[:, None]
        ok = np.isfinite(quad) & (quad > 0)
        return np.where(ok, np.sqrt(2.0 * size / np.where(ok, quad, 1.0)) * w, 0.0)
    raise ValueError(f"`step` must be one of {STEPS}, got {kind!r}")


def _as_constraints(constraint: Any) -> tuple[PaperConstraint, ...]:
    if isinstance(constraint, PaperConstraint):
        return (constraint,)
    out = tuple(constraint)
    if not out or not all(isinstance(c, PaperConstraint) for c in out):
        raise TypeError("`constraint` must be a PaperConstraint or a non-empty sequence of them")
    return out


def _merge(parts: Sequence[Projections]) -> Projections:
    return Projections(*(np.concatenate(f) for f in zip(*parts, strict=False)))


@dataclasses.dataclass(frozen=True)
class _Base:
    """Shared fields and plumbing (not public)."""

    constraint: Any
    step: str = "unit"
    step_size: float = 0.1
    projection: str = "exact"

    #: Oracle queries per update.
    n_stages = 1

    def __post_init__(self) -> None:
        object.__setattr__(self, "constraint", _as_constraints(self.constraint))
        if self.step not in STEPS:
            raise ValueError(f"`step` must be one of {STEPS}, got {self.step!r}")
        if self.projection not in PROJECTIONS:
            raise ValueError(f"`projection` must be one of {PROJECTIONS}, got {self.projection!r}")
        size = np.asarray(self.step_size, dtype=float)
        if size.ndim > 1 or not (np.all(np.isfinite(size)) and np.all(size > 0)) or size.size == 0:
            raise ValueError(f"`step_size` must be a positive number or a 1-D array of them, "
                             f"got {self.step_size!r}")
        if size.ndim == 1:
            object.__setattr__(self, "step_size", tuple(float(v) for v in size))

    # -- constraint helpers, row i uses constraint[i] (or the single one) ------------------
    def _rows(self, m: int) -> tuple[PaperConstraint, ...]:
        cs = self.constraint
        if len(cs) == 1:
            return cs * m
        if len(cs) != m:
            raise ValueError(f"the learner holds {len(cs)} constraints but `theta` has {m} rows")
        return cs

    def contains(self, theta: np.ndarray) -> np.ndarray:
        """Whether each row of ``theta`` lies in its run's constraint set ``K``."""
        theta = np.atleast_2d(theta)
        rows = self._rows(len(theta))
        return np.array([c.contains(t[None])[0] for c, t in zip(rows, theta, strict=True)])

    def _project(self, theta: np.ndarray) -> Projections:
        rows = self._rows(len(theta))
        return _merge([c.project(t[None], self.projection)
                       for c, t in zip(rows, theta, strict=True)])

    def _direction(self, sample: Sample, returns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        est = enac(sample.psi, returns)
        w = normalised_step(est.natural_gradient, est.fisher, self.step, self.step_size)
        return w, est

    # -- protocol ----------------------------------------------------------------------
    def init_state(self, theta0: Any) -> LearnerState:
        """Return the initial state; rows of ``theta0`` outside ``K`` are projected onto it.

        Parameters
        ----------
        theta0 : array_like
            ``(m, d)`` initial parameters (``(d,)`` is treated as one run).

        Returns
        -------
        LearnerState
            Iteration 0.

        """
        theta = np.atleast_2d(np.array(theta0, dtype=float))
        if not np.all(np.isfinite(theta)):
            raise ValueError("`theta0` must be finite")
        for c in self._rows(len(theta)):
            if c.dim != theta.shape[1]:
                raise ValueError(f"`theta0` has {theta.shape[1]} columns, the constraint {c.dim}")
        theta = self._init_projection(theta)
        m = theta.shape[0]
        nan = np.full(m, np.nan)
        false = np.zeros(m, dtype=bool)
        return LearnerState(0, theta, theta.copy(), 0, nan, nan, nan, np.zeros(m), np.zeros(m),
                            false, false, false, np.zeros(m, dtype=int))

    def _init_projection(self, theta: np.ndarray) -> np.ndarray:
        return self._project(theta).x

    def query(self, state: LearnerState, stage: int) -> np.ndarray:
        """Return the parameters at which stage ``stage`` of the next update needs a sample."""
        return state.theta if stage == 0 else state.aux

    def advance(self, state: LearnerState, stage: int, sample: Sample) -> LearnerState:
        """Consume the sample of stage ``stage`` and return the new state."""
        raise NotImplementedError

    def update(self, state: LearnerState, oracle: Oracle, rng: Any) -> LearnerState:
        """Perform one update: query the oracle ``n_stages`` times and advance.

        Parameters
        ----------
        state : LearnerState
            Current state.
        oracle : callable
            ``oracle(theta, rng) -> Sample``.
        rng : numpy.random.Generator or sequence of them
            Passed to the oracle unchanged (the learners themselves draw nothing).

        Returns
        -------
        LearnerState
            The state after the update.

        """
        for stage in range(self.n_stages):
            state = self.advance(state, stage, oracle(self.query(state, stage), rng))
        return state

    def run(
        self,
        theta0: Any,
        oracle: Oracle,
        n_iterations: int,
        rng: Any,
        *,
        callback: Callable[[LearnerState], None] | None = None,
    ) -> tuple[LearnerState, list[LearnerState]]:
        """Run ``n_iterations`` updates from ``theta0``.

        Returns
        -------
        state : LearnerState
            The final state.
        history : list of LearnerState
            The state after each update.

        """
        state = self.init_state(theta0)
        history = []
        for _ in range(int(n_iterations)):
            state = self.update(state, oracle, rng)
            history.append(state)
            if callback is not None:
                callback(state)
        return state, history


def _safeguard(learner: _Base, y: np.ndarray) -> tuple[np.ndarray, Projections]:
    """Re-project convex combinations that left the non-convex set (a chord through the ball)."""
    proj = learner._project(y)
    return proj.x, proj


@dataclasses.dataclass(frozen=True)
class Mann(_Base):
    r"""The seed's Algorithm 1 (Mann iteration) with an eNAC ascent direction.

    ``theta <- (1 - alpha) theta + alpha * P_K[theta + rho * w~(theta)]``.

    Parameters
    ----------
    constraint : PaperConstraint or sequence of PaperConstraint
        ``K``, one per run (row) or one shared.
    step, step_size : see the module docstring
        Normalisation of ``w``; default unit length ``0.1``.
    projection : {"exact", "decomposition"}
        How ``P_K`` is computed (:meth:`PaperConstraint.project`).
    alpha, rho : float
        The seed's ``alpha_t = 0.8`` and ``rho = 0.9``.
    safeguard : bool
        ``K`` is not convex, so the combination of two points of ``K`` may leave it (a chord
        cutting through the ball); with ``safeguard=True`` (default) such a combination is
        projected onto ``K`` again, so every iterate is feasible. The count is reported in
        ``state.safeguarded``.

    """

    alpha: float = 0.8
    rho: float = 0.9
    safeguard: bool = True

    def advance(self, state: LearnerState, stage: int, sample: Sample) -> LearnerState:
        """Consume the sample at ``theta`` and take the Mann step."""
        theta = state.theta
        w, est = self._direction(sample, sample.returns)
        proj = self._project(theta + self.rho * w)
        new = (1.0 - self.alpha) * theta + self.alpha * proj.x
        dist, ptime = proj.distance.copy(), proj.time.copy()
        uncert = (~proj.certified).astype(int)
        guarded = np.zeros(len(theta), dtype=bool)
        if self.safeguard:
            guarded = ~self.contains(new)
            if guarded.any():
                new, extra = _safeguard(self, new)
                dist, ptime = dist + extra.distance, ptime + extra.time
                uncert = uncert + (~extra.certified).astype(int)
        return LearnerState(
            iteration=state.iteration + 1, theta=new, aux=new, evaluations=state.evaluations + 1,
            residual=np.linalg.norm(theta - proj.x, axis=1), reward=sample.reward,
            learner_reward=sample.reward, projection_distance=dist, projection_time=ptime,
            projected=proj.moved, safeguarded=guarded, rank_deficient=~est.full_rank,
            uncertified=uncert,
        )


@dataclasses.dataclass(frozen=True)
class TwoStep(_Base):
    r"""The seed's Algorithm 2 (two-step iteration) with eNAC ascent directions.

    ``mu = (1 - beta) theta + beta * P_K[theta + rho * w~(theta)]``, then
    ``theta <- (1 - alpha) theta + alpha * P_K[mu + rho * w~(mu)]``.

    Parameters
    ----------
    constraint, step, step_size, projection, alpha, rho, safeguard
        As for :class:`Mann`; ``safeguard`` also re-projects ``mu``, whose policy is run.
    beta : float
        The seed's ``beta_t = 0.8``.
    reuse_gradient : bool
        ``False`` (default, the seed's algorithm): ``w~(mu)`` is a second eNAC estimate from a
        second batch of rollouts at ``mu`` (two oracle calls per update, twice the samples of
        Mann). ``True``: the cheaper variant reusing ``w~(theta)`` in the second step (one
        oracle call per update; no longer the seed's algorithm).

    """

    alpha: float = 0.8
    beta: float = 0.8
    rho: float = 0.9
    safeguard: bool = True
    reuse_gradient: bool = False

    @property
    def n_stages(self) -> int:  # type: ignore[override]
        """Two oracle queries per update, or one with ``reuse_gradient``."""
        return 1 if self.reuse_gradient else 2

    def _combine(self, theta, x, weight, dist, ptime):
        new = (1.0 - weight) * theta + weight * x
        guarded = np.zeros(len(theta), dtype=bool)
        uncert = np.zeros(len(new), dtype=int)
        if self.safeguard:
            guarded = ~self.contains(new)
            if guarded.any():
                new, extra = _safeguard(self, new)
                dist, ptime = dist + extra.distance, ptime + extra.time
                uncert = (~extra.certified).astype(int)
        return new, dist, ptime, guarded, uncert

    def advance(self, state: LearnerState, stage: int, sample: Sample) -> LearnerState:
        """Stage 0: sample at ``theta``, compute ``mu``; stage 1: sample at ``mu``, step."""
        theta = state.theta
        if stage == 0:
            w, est = self._direction(sample, sample.returns)
            proj = self._project(theta + self.rho * w)
            mu, dist, ptime, guarded, unc = self._combine(
                theta, proj.x, self.beta, proj.distance.copy(), proj.time.copy())
            state = state._replace(
                aux=mu, evaluations=state.evaluations + 1,
                residual=np.linalg.norm(theta - proj.x, axis=1), reward=sample.reward,
                learner_reward=sample.reward, projection_distance=dist, projection_time=ptime,
                projected=proj.moved, safeguarded=guarded, rank_deficient=~est.full_rank,
                uncertified=unc + (~proj.certified).astype(int))
            if not self.reuse_gradient:
                return state
            w_mu = w
        else:
            w_mu, est = self._direction(sample, sample.returns)
            state = state._replace(evaluations=state.evaluations + 1,
                                   rank_deficient=state.rank_deficient | ~est.full_rank)
        mu = state.aux
        proj = self._project(mu + self.rho * w_mu)
        new, dist, ptime, guarded, unc = self._combine(
            theta, proj.x, self.alpha, state.projection_distance + proj.distance,
            state.projection_time + proj.time)
        return state._replace(
            iteration=state.iteration + 1, theta=new, projection_distance=dist,
            projection_time=ptime, projected=state.projected | proj.moved,
            safeguarded=state.safeguarded | guarded,
            uncertified=state.uncertified + unc + (~proj.certified).astype(int))


@dataclasses.dataclass(frozen=True)
class PNAC(_Base):
    r"""Projected natural actor-critic (Thomas et al. 2013) as the seed's baseline.

    ``theta <- P^G_C[theta + step_scale * w~]`` where ``C`` is the convex part of the
    constraint (cylinder and half-space), ``G`` the eNAC Fisher estimate, and the eNAC
    regression uses the penalised reward ``r_t - penalty * ||x_t - x_g||`` whenever ``theta``
    violates the non-convex constraint ``||theta||^2 >= k`` (the seed's ``-10 ||x_t - x_g||``).

    Parameters
    ----------
    constraint, step, step_size
        As for :class:`Mann` (``projection`` is not used: PNAC always projects exactly onto
        ``C`` in the metric ``G``).
    step_scale : float
        Multiplier of ``w~``; default ``0.72 = alpha * rho`` so that, inside the set, PNAC and
        Mann take the same step.
    penalty : float
        Penalty factor, default 10.
    fisher_reg : float
        ``G = F / (tr F / d) + fisher_reg * I``: the Fisher estimate normalised to unit mean
        eigenvalue (the projection does not depend on the scale of ``G``) and regularised.

    Notes
    -----
    With ``r_t = -||x_t - x_g||`` the penalised reward is ``(1 + penalty) r_t``: a rescaling
    of every return in the batch, so the eNAC direction, and hence a ``"unit"`` or ``"kl"``
    step, is the same with or without the penalty; only ``learner_reward`` shows it.

    The start ``theta0`` is projected onto ``C`` (Euclidean), not onto ``K``: PNAC cannot
    handle the non-convex part and pays the penalty instead.

    """

    step_scale: float = 0.72
    penalty: float = 10.0
    fisher_reg: float = 1e-6

    def penalised(self, theta: np.ndarray) -> np.ndarray:
        """Whether each row violates the non-convex constraint (and so pays the penalty)."""
        theta = np.atleast_2d(theta)
        return np.array([c.violates_nonconvex(t[None])[0]
                         for c, t in zip(self._rows(len(theta)), theta, strict=False)])

    def _init_projection(self, theta: np.ndarray) -> np.ndarray:
        d = theta.shape[1]
        eye = np.broadcast_to(np.eye(d), (1, d, d))
        return _merge([c.project_convex(t[None], eye)
                       for c, t in zip(self._rows(len(theta)), theta, strict=False)]).x

    def metric(self, fisher: np.ndarray) -> np.ndarray:
        """Return the projection metric ``G`` for each ``(d, d)`` Fisher estimate."""
        d = fisher.shape[-1]
        scale = np.trace(fisher, axis1=-2, axis2=-1)[:, None, None] / d
        scale = np.where(np.isfinite(scale) & (scale > 0), scale, 1.0)
        return 0.5 * (fisher + np.swapaxes(fisher, -1, -2)) / scale + self.fisher_reg * np.eye(d)

    def advance(self, state: LearnerState, stage: int, sample: Sample) -> LearnerState:
        """Consume the sample at ``theta`` and take the projected natural-gradient step."""
        theta = state.theta
        pen = self.penalised(theta)
        returns = sample.returns - self.penalty * pen[:, None] * sample.cost_returns
        w, est = self._direction(sample, returns)
        g = self.metric(est.fisher)
        rows = self._rows(len(theta))
        proj = _merge([c.project_convex(y[None], gi[None])
                       for c, y, gi in zip(rows, theta + self.step_scale * w, g, strict=False)])
        return LearnerState(
            iteration=state.iteration + 1, theta=proj.x, aux=proj.x,
            evaluations=state.evaluations + 1, residual=np.linalg.norm(theta - proj.x, axis=1),
            reward=sample.reward, learner_reward=sample.reward - self.penalty * pen * sample.cost,
            projection_distance=proj.distance, projection_time=proj.time, projected=proj.moved,
            safeguarded=np.zeros(len(theta), dtype=bool), rank_deficient=~est.full_rank,
            uncertified=(~proj.certified).astype(int),
        )


@dataclasses.dataclass(frozen=True)
class Unconstrained(_Base):
    r"""Plain eNAC natural-gradient ascent without any constraint: the reference learner.

    ``theta <- theta + step_scale * w~``; ``step_scale`` defaults to ``0.72 = alpha * rho``,
    the step Mann and two-step take inside ``K``, so the curves differ only by the
    constraint.  The constraint is used for reporting only (``contains``: how often the
    unconstrained iterate lies in ``K``; ``projected``: whether its step left ``K``).
    """

    step_scale: float = 0.72

    def _init_projection(self, theta: np.ndarray) -> np.ndarray:
        return theta

    def advance(self, state: LearnerState, stage: int, sample: Sample) -> LearnerState:
        """Consume the sample at ``theta`` and take the natural-gradient step."""
        theta = state.theta
        w, est = self._direction(sample, sample.returns)
        new = theta + self.step_scale * w
        m = len(theta)
        return LearnerState(
            iteration=state.iteration + 1, theta=new, aux=new, evaluations=state.evaluations + 1,
            residual=np.linalg.norm(new - theta, axis=1), reward=sample.reward,
            learner_reward=sample.reward, projection_distance=np.zeros(m),
            projection_time=np.zeros(m), projected=~self.contains(new),
            safeguarded=np.zeros(m, dtype=bool), rank_deficient=~est.full_rank,
            uncertified=np.zeros(m, dtype=int),
        )


#: Method names of the protocol, in their canonical order (``enac``: the unconstrained
#: reference learner).
METHODS: dict[str, type[_Base]] = {"mann": Mann, "two_step": TwoStep, "pnac": PNAC,
                                   "enac": Unconstrained}


def make_learner(method: str, constraint: Any, **options: Any) -> _Base:
    """Create the learner called ``method`` (``mann``, ``two_step``, ``pnac``).

    ``options`` are passed to the dataclass; an unknown method or option raises ``ValueError``.
    """
    cls = METHODS.get(method)
    if cls is None:
        raise ValueError(f"unknown method {method!r}; valid names are {', '.join(METHODS)}")
    names = {f.name for f in dataclasses.fields(cls)}
    bad = sorted(set(options) - names)
    if bad:
        raise ValueError(f"unknown option(s) {bad} for {method}; valid: {sorted(names)}")
    return cls(constraint, **options)
