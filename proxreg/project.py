"""Public entry points: :func:`project` and :func:`project_batch`."""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass

import numpy as np

from ._validate import as_points
from .backends import DEFAULT_BACKEND, get_backend
from .bnb import Engine, Options
from .errors import DimensionError, InvalidPointError, OptionError
from .result import ProjectionResult, Status
from .sets.base import Set

__all__ = ["project", "project_batch", "BatchResult", "DEFAULTS"]

DEFAULTS = {
    "abs_gap": 1e-9,
    "rel_gap": 1e-7,
    "min_box": 1e-9,
    "max_nodes": 20_000,
    "time_limit": None,
    "feas_tol": 1e-9,
}
"""Default options. ``rel_gap`` and ``abs_gap`` are the seed's δ, ``min_box`` its ε."""


def _validate_options(K, *, backend, metric, abs_gap, rel_gap, min_box, max_nodes, time_limit,
                      feas_tol, callback, backend_options) -> Options:
    """Validate :func:`project`'s options, the single validator (messages are pinned by tests)."""
    if not isinstance(K, Set):
        raise OptionError(f"`K` must be a proxreg set, got {type(K).__name__}")
    name = DEFAULT_BACKEND if backend is None else backend
    get_backend(name)  # raises BackendError listing what is installed
    W = None
    if metric is not None:
        try:
            W = np.array(metric, dtype=float)
        except (TypeError, ValueError) as exc:
            raise OptionError(f"`metric` must be an ({K.dim}, {K.dim}) matrix") from exc
        if W.shape != (K.dim, K.dim):
            raise DimensionError(f"`metric` must have shape ({K.dim}, {K.dim}), got {W.shape}")
        if not np.isfinite(W).all():
            raise OptionError("`metric` must be finite")
        if not np.allclose(W, W.T, atol=1e-10 * (1 + np.abs(W).max())):
            raise OptionError("`metric` must be symmetric")
        W = 0.5 * (W + W.T)
        try:
            np.linalg.cholesky(W)
        except np.linalg.LinAlgError as exc:
            raise OptionError("`metric` must be positive definite") from exc
    for nm, v in (("abs_gap", abs_gap), ("rel_gap", rel_gap), ("min_box", min_box),
                  ("feas_tol", feas_tol)):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v) or v < 0:
            raise OptionError(f"`{nm}` must be a finite number >= 0, got {v!r}")
    if abs_gap == 0 and rel_gap == 0:
        raise OptionError("`abs_gap` and `rel_gap` must not both be 0")
    if isinstance(max_nodes, bool) or not isinstance(max_nodes, numbers.Integral) or max_nodes < 1:
        raise OptionError(f"`max_nodes` must be a positive integer, got {max_nodes!r}")
    if time_limit is not None and (isinstance(time_limit, bool) or not isinstance(
            time_limit, numbers.Real) or not time_limit > 0):
        raise OptionError(f"`time_limit` must be a positive number or None, got {time_limit!r}")
    if callback is not None and not callable(callback):
        raise OptionError("`callback` must be callable(nodes, lower_bound, distance, x) -> bool")
    if backend_options is not None and not isinstance(backend_options, dict):
        raise OptionError("`backend_options` must be a dict of keyword arguments for the backend")
    return Options(backend=name, W=W, abs_gap=float(abs_gap), rel_gap=float(rel_gap),
                   min_box=float(min_box), max_nodes=int(max_nodes),
                   time_limit=None if time_limit is None else float(time_limit),
                   feas_tol=float(feas_tol), callback=callback,
                   backend_options=dict(backend_options or {}))


def _point(K: Set, x) -> np.ndarray:
    if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (K.dim,):
        if np.isfinite(x).all():
            return x
        raise InvalidPointError("`x` must be finite, got NaN or infinite entries")
    try:
        p = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidPointError(f"`x` must be an array of numbers, got {x!r}") from exc
    if p.shape != (K.dim,):
        raise DimensionError(f"`x` must have shape ({K.dim},), got {p.shape}")
    if not np.isfinite(p).all():
        raise InvalidPointError("`x` must be finite, got NaN or infinite entries")
    return p


def project(K: Set, x, *, backend: str | None = None, metric=None,
            abs_gap: float = DEFAULTS["abs_gap"], rel_gap: float = DEFAULTS["rel_gap"],
            min_box: float = DEFAULTS["min_box"], max_nodes: int = DEFAULTS["max_nodes"],
            time_limit: float | None = None, feas_tol: float = DEFAULTS["feas_tol"],
            callback=None, backend_options: dict | None = None) -> ProjectionResult:
    """Project ``x`` onto ``K`` exactly, with a certificate.

    Solves ``min ‖y - x‖  s.t.  y ∈ K`` (in the norm ``‖v‖_G = sqrt(vᵀGv)`` when ``metric=G``)
    by branch and bound over convex QP relaxations of ``K``'s normal form.

    Parameters
    ----------
    K : Set
        The set (any union / intersection / complement of convex leaves).
    x : array_like, shape (n,)
        The point to project.
    backend : str, optional
        QP backend for the node problems (``proxreg.available_backends()``); default ``"daqp"``.
        Other installed backends are tried when it fails on a node.
    metric : array_like, shape (n, n), optional
        Symmetric positive definite ``G`` of the weighted norm (e.g. a Fisher matrix).
    abs_gap, rel_gap : float
        Stop when ``distance - lower_bound <= max(abs_gap, rel_gap * distance)`` (the seed's δ).
    min_box : float
        Boxes narrower than this (relative to the constraint's scale) are not split further; their
        bound stays in the certificate (the seed's ε).
    max_nodes : int
        Node limit. ``time_limit`` : float or None, seconds.
    feas_tol : float
        A point counts as a member when every constraint is violated by at most this much.
    callback : callable, optional
        ``callback(nodes, lower_bound, distance, x) -> bool``; returning True stops the search
        with status ``CALLBACK_STOP``.
    backend_options : dict, optional
        Keyword arguments passed to the chosen backend.

    Returns
    -------
    ProjectionResult
        ``x``, ``distance``, ``lower_bound``, ``gap``, ``status`` and search statistics. Only
        ``status == Status.OPTIMAL`` certifies the answer; a limit returns the best point found
        and the proven bound; an empty set returns ``Status.EMPTY`` with NaN ``x``.

    Examples
    --------
    >>> import proxreg
    >>> K = proxreg.Box([-1, -1], [1, 1]) - proxreg.Ball([0, 0], 0.5)
    >>> r = proxreg.project(K, [0.1, 0.0])
    >>> r.status.value, round(r.distance, 6)
    ('optimal', 0.4)
    """
    if (backend is None and metric is None and abs_gap == DEFAULTS["abs_gap"]
            and rel_gap == DEFAULTS["rel_gap"] and min_box == DEFAULTS["min_box"]
            and max_nodes == DEFAULTS["max_nodes"] and time_limit is None
            and feas_tol == DEFAULTS["feas_tol"] and callback is None and not backend_options
            and isinstance(K, Set)):
        opts = _DEFAULT_OPTIONS  # the common call: validated once at import
    else:
        opts = _validate_options(K, backend=backend, metric=metric, abs_gap=abs_gap,
                                 rel_gap=rel_gap, min_box=min_box, max_nodes=max_nodes,
                                 time_limit=time_limit, feas_tol=feas_tol, callback=callback,
                                 backend_options=backend_options)
    p = _point(K, x)
    return _project_one(K, p, opts)


def _project_one(K: Set, p: np.ndarray, opts: Options) -> ProjectionResult:
    t0 = time.perf_counter()
    P = p.reshape(1, -1)
    stacked = getattr(K, "_stacked", None)
    if opts.W is None and stacked is not None:
        return _stacked_closed_form(K, stacked, p, t0)
    viol = K._violation(P)[0]
    if viol <= opts.feas_tol:
        return ProjectionResult(x=p.copy(), distance=0.0, lower_bound=0.0, gap=0.0,
                                status=Status.OPTIMAL, piece=_inside_piece(K, p, opts),
                                backend="closed-form", solve_time=time.perf_counter() - t0,
                                point=p, message="the point is already in the set")
    pieces = K.pieces
    if opts.W is None and _all_closed_form(K):
        best, y, idx = np.inf, None, -1
        for k, pc in enumerate(pieces):
            yk = pc.project_closed_form(P)[0]
            dk = float(np.sqrt(np.dot(yk - p, yk - p)))
            if dk < best:
                best, y, idx = dk, yk, k
        return ProjectionResult(x=y, distance=best, lower_bound=best, gap=0.0,
                                status=Status.OPTIMAL, piece=idx, piece_label=pieces[idx].label,
                                backend="closed-form", solve_time=time.perf_counter() - t0,
                                point=p, message="closed form: exact")
    return Engine(pieces, p, opts).run()


def _stacked_closed_form(K: Set, stacked, p: np.ndarray, t0: float) -> ProjectionResult:
    """Project onto every member of a union of boxes or of balls at once (inside: distance 0)."""
    kind, a, b = stacked
    if kind == "box":
        D = np.clip(p, a, b) - p
    else:
        D = a - p
        nd = np.sqrt(np.sum(D * D, axis=1))
        D = D * (np.maximum(nd - b, 0.0) / np.maximum(nd, 1e-300))[:, None]
    d = np.sqrt(np.sum(D * D, axis=1))
    idx = int(np.argmin(d))
    dist = float(d[idx])
    return ProjectionResult(x=p + D[idx] if dist > 0 else p.copy(), distance=dist,
                            lower_bound=dist, gap=0.0, status=Status.OPTIMAL, piece=idx,
                            piece_label=K.pieces[idx].label, backend="closed-form",
                            solve_time=time.perf_counter() - t0, point=p,
                            message="closed form: exact" if dist > 0
                            else "the point is already in the set")


def _all_closed_form(K: Set) -> bool:
    flag = K.__dict__.get("_closed_form_flag")
    if flag is None:
        flag = all(pc.has_closed_form for pc in K.pieces)
        K.__dict__["_closed_form_flag"] = flag
    return flag


def _inside_piece(K, p, opts) -> int:
    if len(K.pieces) == 1:
        return 0
    for k, pc in enumerate(K.pieces):
        if pc.violation(p.reshape(1, -1))[0] <= opts.feas_tol:
            return k
    return -1


_DEFAULT_OPTIONS = Options(backend=DEFAULT_BACKEND, W=None, abs_gap=DEFAULTS["abs_gap"],
                           rel_gap=DEFAULTS["rel_gap"], min_box=DEFAULTS["min_box"],
                           max_nodes=DEFAULTS["max_nodes"], time_limit=None,
                           feas_tol=DEFAULTS["feas_tol"])


@dataclass(frozen=True)
class BatchResult:
    """Results of :func:`project_batch`, one row per point.

    Attributes
    ----------
    x : (m, n) projected points; distance, lower_bound, gap : (m,) arrays;
    status : list of Status; success : (m,) bool; piece : (m,) int; nodes, qp_solves : (m,) int;
    solve_time : float, total seconds; backend : str or "mixed".
    """

    x: np.ndarray
    distance: np.ndarray
    lower_bound: np.ndarray
    gap: np.ndarray
    status: list
    success: np.ndarray
    piece: np.ndarray
    nodes: np.ndarray
    qp_solves: np.ndarray
    solve_time: float
    backend: str
    piece_label: list = None  # type: ignore[assignment]

    def __len__(self) -> int:
        return self.x.shape[0]

    def __getitem__(self, i: int) -> ProjectionResult:
        return ProjectionResult(x=self.x[i], distance=float(self.distance[i]),
                                lower_bound=float(self.lower_bound[i]), gap=float(self.gap[i]),
                                status=self.status[i], nodes=int(self.nodes[i]),
                                qp_solves=int(self.qp_solves[i]), piece=int(self.piece[i]),
                                piece_label=(self.piece_label or [""] * len(self))[i],
                                backend=self.backend)


def project_batch(K: Set, X, **options) -> BatchResult:
    """Project every row of ``X`` (shape ``(m, n)``) onto ``K``.

    Takes the options of :func:`project`. When every piece of ``K`` has a closed form (boxes,
    balls, half-spaces, outsides of balls and their unions) and no metric is given, all points
    are projected at once with array operations; otherwise each point goes through
    :func:`project`.
    """
    unknown = set(options) - set(DEFAULTS) - {"backend", "metric", "callback", "backend_options"}
    if unknown:
        raise OptionError(f"unknown option(s) {sorted(unknown)}; valid: "
                          f"{sorted(set(DEFAULTS) | {'backend', 'metric', 'callback'})}")
    kw = {**DEFAULTS, "backend": None, "metric": None, "callback": None, "backend_options": None}
    kw.update(options)
    opts = _validate_options(K, **kw)
    P, _ = as_points(X, K.dim, "X")
    t0 = time.perf_counter()
    pieces = K.pieces
    if opts.W is None and all(pc.has_closed_form for pc in pieces):
        return _batch_closed_form(pieces, P, t0)
    results = [_project_one(K, p, opts) for p in P]
    m = len(results)
    backends = {r.backend for r in results}
    return BatchResult(
        x=np.array([r.x for r in results]).reshape(m, K.dim),
        distance=np.array([r.distance for r in results]),
        lower_bound=np.array([r.lower_bound for r in results]),
        gap=np.array([r.gap for r in results]),
        status=[r.status for r in results],
        success=np.array([r.success for r in results], dtype=bool),
        piece=np.array([r.piece for r in results], dtype=int),
        nodes=np.array([r.nodes for r in results], dtype=int),
        qp_solves=np.array([r.qp_solves for r in results], dtype=int),
        solve_time=time.perf_counter() - t0,
        backend=backends.pop() if len(backends) == 1 else "mixed",
        piece_label=[r.piece_label for r in results],
    )


def _batch_closed_form(pieces, P: np.ndarray, t0: float) -> BatchResult:
    m, n = P.shape
    best = np.full(m, np.inf)
    Y = np.empty_like(P)
    idx = np.full(m, -1)
    for k, pc in enumerate(pieces):
        Yk = pc.project_closed_form(P)
        dk = np.linalg.norm(Yk - P, axis=1)
        better = dk < best
        best = np.where(better, dk, best)
        Y[better] = Yk[better]
        idx[better] = k
    return BatchResult(x=Y, distance=best, lower_bound=best.copy(), gap=np.zeros(m),
                       status=[Status.OPTIMAL] * m, success=np.ones(m, dtype=bool), piece=idx,
                       nodes=np.zeros(m, dtype=int), qp_solves=np.zeros(m, dtype=int),
                       solve_time=time.perf_counter() - t0, backend="closed-form",
                       piece_label=[pieces[k].label if k >= 0 else "" for k in idx])
