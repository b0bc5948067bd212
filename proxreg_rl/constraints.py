r"""The seed paper's non-convex constraint set, its projections, and the decomposition heuristic.

The set (seed, section 5.1) for parameters :math:`\theta \in \mathbb{R}^n` is

.. math::

    K = \{\lVert\theta\rVert^2 \ge k\} \cap \{\theta_1^2 + \dots + \theta_{n-1}^2 \le k\}
        \cap \{\theta_n \ge -\sqrt{k}\},

the closed outside of a ball (the only non-convex part) intersected with a convex part
``C`` (a cylinder around the last axis and a half-space).  :class:`PaperConstraint` holds
``K`` as a :mod:`proxreg` set together with vectorised membership tests and three projections:

* ``"exact"``: :func:`proxreg.project` (certified branch and bound), called only for the rows
  that are outside ``K``;
* ``"decomposition"``: the seed's heuristic (closed form, vectorised); see
  :func:`decomposition_project`;
* :meth:`PaperConstraint.project_convex`: the projection onto ``C`` in a metric ``G``
  (PNAC's Fisher-metric projection), by :func:`proxreg.project` with ``metric=G``.

:func:`compare_projections` counts how often the decomposition returns a point outside ``K``
or farther than the exact projection.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import Any, NamedTuple

import numpy as np

import proxreg

__all__ = [
    "PROJECTIONS",
    "PaperConstraint",
    "ProjectionComparison",
    "Projections",
    "choose_k",
    "compare_projections",
    "decomposition_project",
    "paper_set",
]

#: Valid names for the learners' ``projection`` option.
PROJECTIONS = ("exact", "decomposition")

#: Membership tolerance coefficient (proxreg's default): a :class:`PaperConstraint`'s
#: membership tests allow ``TOL * proxreg.scale_of(constraint.set)`` by default, the tolerance
#: its projections are certified with (:attr:`PaperConstraint.tol`).
TOL = 1e-9


def paper_set(n: int, k: float) -> proxreg.Set:
    """Return the seed's constraint set ``K`` in dimension ``n`` as a :mod:`proxreg` set.

    Parameters
    ----------
    n : int
        Dimension (``n >= 2``).
    k : float
        The constant ``k > 0``.

    Returns
    -------
    proxreg.Set
        ``Quadratic(diag(1,..,1,0), 0, -k) & Complement(Ball(0, sqrt k))
        & Halfspace(-e_n, sqrt k)``.

    """
    n, k = _check_nk(n, k)
    return _convex_part(n, k) & proxreg.Complement(proxreg.Ball(np.zeros(n), np.sqrt(k)))


def _convex_part(n: int, k: float) -> proxreg.Set:
    q = np.ones(n)
    q[-1] = 0.0
    e_n = np.zeros(n)
    e_n[-1] = 1.0
    return proxreg.Quadratic(np.diag(q), np.zeros(n), -k) & proxreg.Halfspace(-e_n, np.sqrt(k))


def _check_nk(n: Any, k: Any) -> tuple[int, float]:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"`n` must be an int >= 2, got {n!r}")
    try:
        k = float(k)
    except (TypeError, ValueError):
        raise ValueError(f"`k` must be a positive finite number, got {k!r}") from None
    if not (np.isfinite(k) and k > 0):
        raise ValueError(f"`k` must be a positive finite number, got {k!r}")
    return int(n), k


def choose_k(theta0: Any, scale: float = 1.0) -> np.ndarray:
    r"""Choose ``k`` per task from its initial parameters so that the constraint is active.

    ``k = scale * (theta0_1^2 + ... + theta0_{n-1}^2)``.  With the default ``scale = 1`` the
    initial ``theta0`` lies on the cylinder wall ``{theta_1^2+..+theta_{n-1}^2 = k}`` and
    (since ``theta0_n >= 0``) inside ``K``: the constraint binds from the first iteration, and
    any step that enlarges the first ``n-1`` gains, or shrinks ``||theta||`` below
    ``sqrt(k)``, has to be projected.

    Parameters
    ----------
    theta0 : array_like
        ``(n_tasks, n)`` initial parameters.
    scale : float, optional
        Multiplier, default 1.

    Returns
    -------
    numpy.ndarray
        ``(n_tasks,)`` values of ``k`` (floored at ``1e-6``).

    """
    theta0 = np.atleast_2d(np.asarray(theta0, dtype=float))
    return np.maximum(scale * np.sum(theta0[:, :-1] ** 2, axis=1), 1e-6)


def decomposition_project(theta: Any, k: float, *, threshold: str = "sqrt") -> np.ndarray:
    r"""Apply the seed's decomposition "projection" onto ``K``, vectorised over rows.

    Parameters
    ----------
    theta : array_like
        ``(m, n)`` or ``(n,)`` points.
    k : float
        The constant of the set.
    threshold : {"sqrt", "literal"}, optional
        ``"sqrt"`` (default) uses the set's half-space ``theta_n >= -sqrt(k)``; ``"literal"``
        uses ``theta_n >= -2k`` as printed in the seed's decomposition paragraph (almost
        certainly a typesetting loss of the square root; kept to show what it would do).

    Returns
    -------
    numpy.ndarray
        Same shape as ``theta``.

    Notes
    -----
    The seed (section 5.1): if ``||theta||^2 < k`` solve ``min ||y - theta||`` s.t.
    ``||y||^2 = k`` (the radial scaling ``y = sqrt(k) theta / ||theta||``); if the cylinder or
    the half-space is violated, solve ``min ||y - theta||`` over the convex part ``C`` (here in
    closed form: the cylinder constrains the first ``n-1`` coordinates and the half-space the
    last, so the projection is the radial shrink of ``theta_{1:n-1}`` and a clip of
    ``theta_n``).  The rules are applied in this order; otherwise ``theta`` is returned.

    With the ``"sqrt"`` threshold the two cases are exclusive (``||theta||^2 < k`` implies both
    convex constraints hold) and both results are the exact projection: the sphere point lies
    in ``C``, and ``P_C(theta)`` always has ``||y||^2 >= k`` (either ``||y_{1:n-1}||^2 = k`` or
    ``y_n^2 = k``).  So for this particular set the heuristic is exact; it is not for other
    thresholds or sets, which :func:`compare_projections` detects.

    """
    if threshold not in ("sqrt", "literal"):
        raise ValueError(f"`threshold` must be 'sqrt' or 'literal', got {threshold!r}")
    x = np.asarray(theta, dtype=float)
    single = x.ndim == 1
    y = np.atleast_2d(x).copy()
    floor = -np.sqrt(k) if threshold == "sqrt" else -2.0 * k
    norm = np.linalg.norm(y, axis=1)
    inside_ball = norm**2 < k
    if inside_ball.any():
        u = np.where(norm[:, None] > 0, y / np.where(norm > 0, norm, 1.0)[:, None], 0.0)
        u[(norm == 0), -1] = 1.0  # the origin: any sphere point is a projection; take +e_n
        y[inside_ball] = np.sqrt(k) * u[inside_ball]
    head = np.linalg.norm(y[:, :-1], axis=1)
    bad = (head**2 > k) | (y[:, -1] < floor)
    if bad.any():
        shrink = np.where(head > np.sqrt(k), np.sqrt(k) / np.where(head > 0, head, 1.0), 1.0)
        y[bad, :-1] *= shrink[bad, None]
        y[bad, -1] = np.maximum(y[bad, -1], floor)
    return y[0] if single else y


class Projections(NamedTuple):
    """Row-wise projections of a batch.

    Attributes
    ----------
    x : numpy.ndarray
        ``(m, n)`` projected points (the input row where it was already inside).
    distance : numpy.ndarray
        ``(m,)`` distance moved (in the metric used).
    time : numpy.ndarray
        ``(m,)`` wall seconds spent on each row's projection (0 for rows already inside).
    moved : numpy.ndarray
        ``(m,)`` bool: the row was outside and had to be projected.
    certified : numpy.ndarray
        ``(m,)`` bool: the answer is certified optimal (always true for rows already inside
        and for the decomposition's closed forms, which are exact for this set; see
        :func:`decomposition_project`).

    """

    x: np.ndarray
    distance: np.ndarray
    time: np.ndarray
    moved: np.ndarray
    certified: np.ndarray


@dataclasses.dataclass(frozen=True)
class PaperConstraint:
    """The seed's constraint set in dimension ``dim`` with constant ``k``.

    Parameters
    ----------
    dim : int
        Parameter dimension ``n >= 2``.
    k : float
        The constant ``k > 0``.

    Notes
    -----
    ``K = {||theta||^2 >= k} & {theta_1^2+..+theta_{n-1}^2 <= k} & {theta_n >= -sqrt k}``;
    ``convex_part`` is ``C`` (the last two), ``nonconvex`` the first.  Membership tests here
    are closed-form and vectorised with the default tolerance of :meth:`proxreg.Set.contains`
    (:attr:`tol`: ``1e-9`` times the set's scale, as a distance, the tolerance a default
    :func:`proxreg.project` certifies with); they agree with ``self.set.contains``.

    """

    dim: int
    k: float

    def __post_init__(self) -> None:
        n, k = _check_nk(self.dim, self.k)
        object.__setattr__(self, "dim", n)
        object.__setattr__(self, "k", k)

    @functools.cached_property
    def set(self) -> proxreg.Set:
        """``K`` as a :mod:`proxreg` set."""
        return paper_set(self.dim, self.k)

    @functools.cached_property
    def convex_part(self) -> proxreg.Set:
        """``C``: the cylinder and the half-space, as a :mod:`proxreg` set."""
        return _convex_part(self.dim, self.k)

    # -- membership ---------------------------------------------------------------------
    @functools.cached_property
    def tol(self) -> float:
        """The default membership tolerance: ``TOL * proxreg.scale_of(self.set)``."""
        return TOL * proxreg.scale_of(self.set)

    def violates_nonconvex(self, theta: Any, tol: float | None = None) -> np.ndarray:
        """Whether rows violate the non-convex constraint ``||theta|| >= sqrt(k)``."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        tol = self.tol if tol is None else tol
        return np.linalg.norm(theta, axis=1) < np.sqrt(self.k) - tol

    def in_convex_part(self, theta: Any, tol: float | None = None) -> np.ndarray:
        """Whether rows lie in the convex part ``C`` (up to ``tol`` as a distance)."""
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        tol = self.tol if tol is None else tol
        head = np.linalg.norm(theta[:, :-1], axis=1)
        return (head <= np.sqrt(self.k) + tol) & (theta[:, -1] >= -np.sqrt(self.k) - tol)

    def contains(self, theta: Any, tol: float | None = None) -> np.ndarray:
        """Whether rows lie in ``K``; ``(m,)`` bool for ``(m, n)`` input."""
        return self.in_convex_part(theta, tol) & ~self.violates_nonconvex(theta, tol)

    # -- projections --------------------------------------------------------------------
    def project(self, theta: Any, method: str = "exact") -> Projections:
        """Project every row of ``theta`` onto ``K``.

        Parameters
        ----------
        theta : array_like
            ``(m, n)`` points.
        method : {"exact", "decomposition"}
            ``"exact"`` calls :func:`proxreg.project` for each row outside ``K``;
            ``"decomposition"`` applies :func:`decomposition_project`.

        Returns
        -------
        Projections
            Points, distances, per-row times and flags.

        """
        if method not in PROJECTIONS:
            raise ValueError(f"`method` must be one of {PROJECTIONS}, got {method!r}")
        x = np.atleast_2d(np.asarray(theta, dtype=float))
        m = x.shape[0]
        y, dist, times = x.copy(), np.zeros(m), np.zeros(m)
        certified = np.ones(m, dtype=bool)
        outside = ~self.contains(x)
        if method == "decomposition":
            for i in np.flatnonzero(outside):
                t0 = time.perf_counter()
                y[i] = decomposition_project(x[i], self.k)
                times[i] = time.perf_counter() - t0
        else:
            for i in np.flatnonzero(outside):
                res = proxreg.project(self.set, x[i])
                y[i], times[i] = res.x, res.solve_time
                certified[i] = res.status.success
        dist[outside] = np.linalg.norm(y[outside] - x[outside], axis=1)
        return Projections(y, dist, times, outside, certified)

    def project_convex(self, theta: Any, metric: Any) -> Projections:
        """Project rows onto the convex part ``C`` in the metric ``G`` (PNAC's projection).

        Parameters
        ----------
        theta : array_like
            ``(m, n)`` points.
        metric : array_like
            ``(m, n, n)`` symmetric positive definite matrices, one per row.

        Returns
        -------
        Projections
            ``x`` solves ``min (y - theta)^T G (y - theta)`` over ``C``; ``distance`` is
            ``||y - theta||_G``.

        """
        x = np.atleast_2d(np.asarray(theta, dtype=float))
        metric = np.asarray(metric, dtype=float).reshape(x.shape[0], self.dim, self.dim)
        m = x.shape[0]
        y, dist, times = x.copy(), np.zeros(m), np.zeros(m)
        certified = np.ones(m, dtype=bool)
        outside = ~self.in_convex_part(x)
        for i in np.flatnonzero(outside):
            res = proxreg.project(self.convex_part, x[i], metric=metric[i])
            y[i], dist[i], times[i] = res.x, res.distance, res.solve_time
            certified[i] = res.status.success
        return Projections(y, dist, times, outside, certified)


@dataclasses.dataclass(frozen=True)
class ProjectionComparison:
    """Counts from :func:`compare_projections`.

    Attributes
    ----------
    n_points : int
        Points compared.
    n_outside : int
        Points outside ``K`` (the only ones where the two projections can differ).
    n_decomposition_outside : int
        Points whose decomposition result is not in ``K``.
    n_decomposition_farther : int
        Points whose decomposition result lies in ``K`` but farther than the exact
        projection (by more than ``tol``).
    max_excess : float
        Largest ``d_decomposition - d_exact`` over the points whose result is in ``K``.

    """

    n_points: int
    n_outside: int
    n_decomposition_outside: int
    n_decomposition_farther: int
    max_excess: float

    def as_dict(self) -> dict[str, float]:
        """Return the fields as a plain dict."""
        return dataclasses.asdict(self)


def compare_projections(
    constraint: PaperConstraint,
    points: Any,
    *,
    threshold: str = "sqrt",
    tol: float = 1e-7,
) -> ProjectionComparison:
    """Compare the seed's decomposition with the exact projection on ``points``.

    Parameters
    ----------
    constraint : PaperConstraint
        The set.
    points : array_like
        ``(m, n)`` points (e.g. a learner's pre-projection iterates, or random points).
    threshold : {"sqrt", "literal"}, optional
        Passed to :func:`decomposition_project`.
    tol : float, optional
        Slack for "farther" (absolute, in distance).

    Returns
    -------
    ProjectionComparison
        The counts.

    """
    x = np.atleast_2d(np.asarray(points, dtype=float))
    dec = decomposition_project(x, constraint.k, threshold=threshold)
    exact = constraint.project(x, "exact")
    outside = ~constraint.contains(x)
    dec_in = constraint.contains(dec, tol=1e-9)
    d_dec = np.linalg.norm(dec - x, axis=1)
    excess = np.where(dec_in, d_dec - exact.distance, -np.inf)
    return ProjectionComparison(
        n_points=int(x.shape[0]),
        n_outside=int(outside.sum()),
        n_decomposition_outside=int((~dec_in).sum()),
        n_decomposition_farther=int((excess > tol).sum()),
        max_excess=float(max(excess.max(initial=-np.inf), 0.0)),
    )
