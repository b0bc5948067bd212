"""Public entry points: :func:`project` and :func:`project_batch`."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ._frame import (
    ALL,
    FAR_POINT,
    NONE,
    checked_far_point,
    default_tolerances,
    euclidean_radius,
    frame_of,
    local_coarse,
    local_options,
    localise,
    membership_tol,
    project_in_frame,
    project_localised,
    scale_of,
)
from ._relax import relaxation as _relaxation
from ._validate import MAX_ABS, _real, _too_large, as_points
from .engine import active_set as _active_set
from .engine.messages import CLOSED_FORM, INSIDE, status_message
from .engine.options import DEFAULTS, NAMES, Options, default_options, validate_options
from .engine.tree import compile_set as _compile_set
from .errors import DimensionError, InvalidPointError, OptionError
from .result import ProjectionResult, Status
from .sets.base import ConvexSet, Set

__all__ = ["project", "project_batch", "BatchResult", "DEFAULTS", "scale_of"]

_F64 = np.dtype(np.float64)
_max_reduce = np.maximum.reduce
_min_reduce = np.minimum.reduce


def _plain(a: np.ndarray) -> bool:
    """Whether every entry is finite and at most :data:`MAX_ABS` in magnitude.

    Two reductions (NaN fails both comparisons), no temporary and no floating-point warning.
    """
    return a.size > 0 and _max_reduce(a) <= MAX_ABS and _min_reduce(a) >= -MAX_ABS


def _point(K: Set, x) -> np.ndarray:
    """``x`` as a float64 array of shape ``(K.dim,)``, checked (typed errors otherwise)."""
    t = type(x)
    if t is np.ndarray and x.dtype is _F64 and x.shape == (K.dim,):
        if _plain(x):  # the common call
            return x
        if np.isfinite(x).all() and float(np.abs(x).max(initial=0.0)) <= MAX_ABS:
            return x
        _too_large(x, "x", InvalidPointError)
        raise InvalidPointError("`x` must be finite, got NaN or infinite entries")
    if t is list or t is tuple:  # plain numbers: converted at once; anything odd, the full path
        try:
            a = np.array(x)
        except (TypeError, ValueError, OverflowError):
            a = None
        if a is not None and a.dtype.kind in "fiu" and a.shape == (K.dim,):
            if a.dtype is not _F64:
                a = a.astype(np.float64)
            if _plain(a):
                return a
    _real(x, "x", InvalidPointError)
    try:
        p = np.asarray(x, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidPointError(f"`x` must be an array of numbers, got {x!r}") from exc
    if p.shape != (K.dim,):
        raise DimensionError(f"`x` must have shape ({K.dim},), got {p.shape}")
    if not np.isfinite(p).all():
        raise InvalidPointError("`x` must be finite, got NaN or infinite entries")
    _too_large(p, "x", InvalidPointError)
    return p


def project(K: Set, x, *, backend: str | None = None, metric=None,
            abs_gap: float | None = None, rel_gap: float = DEFAULTS["rel_gap"],
            min_box: float = DEFAULTS["min_box"], max_nodes: int = DEFAULTS["max_nodes"],
            time_limit: float | None = DEFAULTS["time_limit"],
            feas_tol: float | None = None,
            callback=None, backend_options: dict | None = None, **unknown) -> ProjectionResult:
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
        ``rel_gap`` defaults to 1e-7. ``abs_gap`` not given (or ``None``): ``1e-9·s``, where
        ``s`` is the set's scale (the power of two nearest its size,
        :func:`proxreg.scale_of`), so that a set scaled by 1e3 is certified to the same
        relative digits as the original; a value passed is absolute (your coordinates).
    min_box : float
        Boxes narrower than this (relative to the constraint's scale) are not split further; their
        bound stays in the certificate (the seed's ε).
    max_nodes : int
        Node limit. ``time_limit`` : float or None, seconds (default 60; ``None``: no limit).
    feas_tol : float
        A point counts as a member when every leaf's violation is at most ``feas_tol``, a
        distance in the user's coordinates: for a box, half-space or polytope the distance to
        the violated face, for a ball the distance to the sphere, for a curved leaf
        ``f(y)/‖∇f(y)‖`` (the distance to first order, whatever the scale of ``f``), for the
        outside of a curved leaf ``-g(y)/‖∇g(y)‖`` (at least the distance to it). Membership of
        ``x``, the returned point and the certificate all use it. Far from the origin it is
        floored at 4 ulp of the coordinates (their own rounding). Not given (or ``None``):
        ``1e-9·s`` with the set's scale ``s`` as for ``abs_gap`` (1e-9 for a set of size
        about 1, or with no bounded leaf); a value passed is absolute. The result reports
        the values used (``feas_tol``, ``abs_gap``).
    callback : callable, optional
        ``callback(nodes, lower_bound, distance, x) -> bool``; returning True stops the search
        with status ``CALLBACK_STOP``.
    backend_options : dict, optional
        Keyword arguments passed to the chosen backend.

    Returns
    -------
    ProjectionResult
        ``x``, ``distance``, ``lower_bound``, ``gap``, ``status``, the tolerances used and
        search statistics. Only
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
    if unknown:
        _unknown_options(unknown)
    if (backend is None and metric is None and abs_gap is None
            and rel_gap == DEFAULTS["rel_gap"] and min_box == DEFAULTS["min_box"]
            and max_nodes == DEFAULTS["max_nodes"] and time_limit == DEFAULTS["time_limit"]
            and feas_tol is None and callback is None and not backend_options
            and isinstance(K, Set)):
        sc = K.__dict__.get("_defaults_scale")  # the common call: validated once per scale
        opts = _DEFAULT_BY_SCALE.get(sc)  # (keyed by the tolerances: a fine set has its own)
        if opts is None:
            opts = _default_options_of(K)
    else:
        opts = _options(K, backend, metric, abs_gap, rel_gap, min_box, max_nodes, time_limit,
                        feas_tol, callback, backend_options)
    if type(x) is np.ndarray and x.dtype is _F64 and x.shape == (K.dim,):
        hi, lo = _max_reduce(x), _min_reduce(x)  # the common call: two reductions check x
        if hi <= MAX_ABS and lo >= -MAX_ABS:
            return _project_one(K, x, opts, max(hi, -lo))
    return _project_one(K, _point(K, x), opts)


_DEFAULT_BY_SCALE: dict = {}
"""The default options by the set's default tolerances (``1e-9`` times a power of two, so few of
them). Kept
here, not on the set: sets are pickled and copied, options hold a mapping proxy."""


def _default_options_of(K: Set) -> Options:
    """Return the default options of ``K``: its :func:`default_tolerances`.

    ``1e-9·scale_of(K)``, or finer for a set of flat leaves with a tiny one.
    """
    ft, ag = default_tolerances(K)  # once per set (it warns of coarse defaults)
    sc = (ft, ag)
    K.__dict__["_defaults_scale"] = sc
    opts = _DEFAULT_BY_SCALE.get(sc)
    if opts is None:
        opts = default_options()
        if ft != opts.feas_tol or ag != opts.abs_gap:
            opts = replace(opts, feas_tol=ft, abs_gap=ag)
        if len(_DEFAULT_BY_SCALE) < 4096:
            _DEFAULT_BY_SCALE[sc] = opts
    return opts


_OPTIONS_CACHE: dict = {}
_OPTIONS_CACHE_SIZE = 32


def _options(K, backend=None, metric=None, abs_gap=None,
             rel_gap=DEFAULTS["rel_gap"], min_box=DEFAULTS["min_box"],
             max_nodes=DEFAULTS["max_nodes"], time_limit=DEFAULTS["time_limit"],
             feas_tol=None, callback=None, backend_options=None) -> Options:
    """:func:`validate_options`, remembered for repeated non-default calls (e.g. one metric).

    ``feas_tol`` / ``abs_gap`` of ``None`` are the set's defaults (:func:`default_tolerances`),
    resolved here: the options hold absolute tolerances only.

    The key holds each option's type and value, and the metric's bytes (a real ndarray only;
    any other spelling is validated every time), so a hit is exactly the options a validation
    would return. ``backend_options`` (a mutable dict) is never cached. Errors are never cached.
    """
    if not isinstance(K, Set):
        raise OptionError(f"`K` must be a proxreg set, got {type(K).__name__}")
    if feas_tol is None or abs_gap is None:
        ft, ag = default_tolerances(K)
        feas_tol = ft if feas_tol is None else feas_tol
        abs_gap = ag if abs_gap is None else abs_gap
    if metric is None:
        mkey = None
    elif type(metric) is np.ndarray and metric.dtype.kind in "fiu":
        mkey = (metric.dtype.str, metric.shape, metric.tobytes())
    else:
        mkey = False
    if mkey is not False and backend_options is None:
        key = (K.dim, mkey, id(callback), backend, type(abs_gap), abs_gap, type(rel_gap),
               rel_gap, type(min_box), min_box, type(max_nodes), max_nodes, type(time_limit),
               time_limit, type(feas_tol), feas_tol)
        try:
            hit = _OPTIONS_CACHE.get(key)
        except TypeError:  # an unhashable option value: validation names it
            key = hit = None
        if hit is not None and hit.callback is callback:
            return hit
    else:
        key = None
    opts = validate_options(K.dim, backend=backend, metric=metric, abs_gap=abs_gap,
                            rel_gap=rel_gap, min_box=min_box, max_nodes=max_nodes,
                            time_limit=time_limit, feas_tol=feas_tol, callback=callback,
                            backend_options=backend_options)
    if key is not None:
        if len(_OPTIONS_CACHE) >= _OPTIONS_CACHE_SIZE:
            _OPTIONS_CACHE.pop(next(iter(_OPTIONS_CACHE)))
        _OPTIONS_CACHE[key] = opts
    return opts


def _unknown_options(unknown) -> None:
    """Raise the one error of an unknown keyword, in :func:`project` and :func:`project_batch`."""
    raise OptionError(f"unknown option(s) {sorted(map(str, unknown))}; valid: {sorted(NAMES)}")


_NO_FRAME = object()


def _project_one(K: Set, p: np.ndarray, opts: Options, big=None) -> ProjectionResult:
    """Project the checked point ``p`` (``big``: ``max|p|`` when known).

    The result reports the tolerances of ``opts`` (absolute, in the user's coordinates). A set
    with curved leaves and a tiny one, at tolerances finer than ``1e-9`` of its largest leaf, is
    localised to the point first (:func:`proxreg._frame.project_localised`).
    """
    lc = K.__dict__.get("_local_coarse_v", False)
    if lc is False:
        lc = local_coarse(K)
    if lc is not None and opts.feas_tol < lc[0] and opts.callback is None:
        return project_localised(K, p, opts, _project_plain, _inside_piece)
    return _project_plain(K, p, opts, big)


def _project_plain(K: Set, p: np.ndarray, opts: Options, big=None) -> ProjectionResult:
    """:func:`_project_one` without localising."""
    d = K.__dict__
    fr = d.get("_frame_cache", _NO_FRAME)
    if fr is _NO_FRAME:
        fr = frame_of(K)
    if fr is not None and (fr.centred or not _closed_form_set(K, opts)):
        # far from the origin or not of unit size: centre and scale it first (a set every
        # point of which has an exact closed form needs no scaling: the same numbers)
        if not fr.centred and K._violation1(p.reshape(1, -1)) <= opts.feas_tol:
            # a scaling by a power of two scales every violation exactly: a member is one
            # in the user's coordinates too, answered there without mapping the point
            r = _inside_result(K, p, opts, time.perf_counter())
        else:
            r = project_in_frame(fr, K, p, opts, _project_direct)
    else:
        r = _project_direct(K, p, opts)
        if big is None:
            big = max(_max_reduce(p), -_min_reduce(p))
        if big > FAR_POINT * opts.feas_tol:
            r = checked_far_point(K, p, opts, r, _project_direct)  # its rounding vs feas_tol
    rd = r.__dict__  # a result built for this call: the tolerances it was certified with
    if not rd.get("feas_tol", math.nan) > opts.feas_tol:  # (or the floor its check needed)
        rd["feas_tol"] = opts.feas_tol
    rd["abs_gap"] = opts.abs_gap
    return r


def _closed_form_set(K: Set, opts: Options) -> bool:
    """Whether ``_project_direct`` answers ``K`` by a closed form only (Euclidean).

    A stacked union of boxes or balls, a closed-form leaf, a union of them: no engine and no
    tolerance beyond membership.
    """
    if opts.W is not None:
        return False
    flag = K.__dict__.get("_closed_form_set")
    if flag is None:
        flag = K.__dict__["_closed_form_set"] = bool(
            K.__dict__.get("_stacked") is not None
            or (isinstance(K, ConvexSet) and K.has_closed_form) or _union_of_closed_forms(K))
    return flag


def _project_direct(K: Set, p: np.ndarray, opts: Options) -> ProjectionResult:
    t0 = time.perf_counter()
    P = p.reshape(1, -1)
    if opts.W is None:
        stacked = K.__dict__.get("_stacked")
        if stacked is not None:
            return _stacked_closed_form(K, stacked, p, t0)
    # membership first, with the set's compiled violation: a point inside ends here
    if K._violation1(P) <= opts.feas_tol:
        return _inside_result(K, p, opts, t0)
    cp = _active(K, opts)
    if cp is not None:  # balls and polyhedra: the compiled formula, never the normal form
        return _with_piece(K, _active_set.solve(cp, p, opts, t0), opts)
    t1 = time.perf_counter()
    if opts.W is not None:  # balls beyond the answer's reach folded to constants (metric)
        r = _active_set.solve_far_balls(K, p, opts, t0)
        if r is not None:
            return _with_piece(K, r, opts)
    # curved holes only: their relaxation first, before the normal form is built
    r = _relaxed_answer(K, p, opts, t0)
    if r is not None:
        return r
    r = _localised_answer(K, p, opts, t0)
    if r is not None:
        return r
    spent = time.perf_counter() - t1  # a failed attempt counts against the call's limit
    pieces = K.pieces
    if not pieces:  # e.g. Difference(K, whole space): the normal form has no piece
        return ProjectionResult(x=np.full_like(p, np.nan), distance=np.inf, lower_bound=np.inf,
                                gap=np.inf, status=Status.EMPTY, point=p,
                                solve_time=time.perf_counter() - t0,
                                message=status_message(Status.EMPTY, False))
    if opts.W is None and _all_closed_form(K):
        best, y, idx = np.inf, None, -1
        for k, pc in enumerate(pieces):
            yk = pc.project_closed_form(P)[0]
            dv = yk - p
            dk = float(np.sqrt(np.add.reduce(dv * dv)))  # project_batch's arithmetic
            if dk < best:
                best, y, idx = dk, yk, k
        return ProjectionResult._exact(y, best, idx, pieces[idx].label,
                                       time.perf_counter() - t0, p, CLOSED_FORM)
    if opts.time_limit is not None and spent > 1e-3:
        opts = replace(opts, time_limit=max(opts.time_limit - spent, 1e-3))
    from .engine.search import Search  # the general engine: not imported on closed-form paths

    return Search(pieces, p, opts).run()


LOCALISE_PIECES = 4096
"""Above this many pieces of the eager normal form, a projection with curved leaves is first tried
on the set restricted to a ball around the point (:func:`_localised_answer`)."""

LOCALISE_DIRECTIONS = 64
"""Fixed directions (besides the coordinate axes) along which :func:`_member_radius` samples."""


def _member_radius(K: Set, p: np.ndarray, lo_r: float, hi_r: float, W=None):
    """Return the distance from ``p`` of a point of ``K`` on a sphere around ``p`` (or ``None``).

    The distance is in the metric ``W`` when it is given (the spheres are Euclidean).

    Spheres of radii ``lo_r · 1.25^k`` up to ``hi_r``, each sampled along the coordinate axes
    and :data:`LOCALISE_DIRECTIONS` fixed directions, a few radii per membership call; the
    first radius with a point of violation ``<= 0`` is returned (the point's exact distance).
    """
    n = p.size
    rng = np.random.default_rng(20261217)  # fixed: the same directions on every call
    U = rng.standard_normal((LOCALISE_DIRECTIONS, n))
    U /= np.sqrt(np.einsum("ij,ij->i", U, U))[:, None]
    U = np.vstack([np.eye(n), -np.eye(n), U])
    radii = lo_r * 1.25 ** np.arange(int(math.log(hi_r / lo_r) / math.log(1.25)) + 2)
    for start in range(0, radii.size, 8):
        rs = radii[start:start + 8]
        Y = (p[None, None, :] + rs[:, None, None] * U[None, :, :]).reshape(-1, n)
        v = K._violation(Y)
        hit = np.flatnonzero(v <= 0.0)
        if hit.size:
            dv = Y[hit] - p
            dw = dv if W is None else dv @ W
            return float(np.min(np.sqrt(np.einsum("ij,ij->i", dw, dv))))
    return None


def _localised_answer(K: Set, p: np.ndarray, opts: Options, t0: float):
    """Answer ``K`` through its restriction to a ball around ``p`` when its normal form is large.

    A point of ``K`` found at distance ``r`` from ``p`` (:func:`_member_radius`) bounds the
    answer's distance; leaves proved to hold or to miss the ball ``B(p, R)``, ``R`` just above
    ``r``, are folded away (:func:`proxreg._frame.localise`: a box minus many capped cylinders
    keeps the few near the point). ``K`` and the restricted set ``K_R`` agree on the ball, so
    every point of ``K`` is either outside the ball or in ``K_R``:
    ``dist(p, K) >= min(dist(p, K_R), R)``. The answer onto ``K_R`` is kept only when it is
    certified ``OPTIMAL``, its lower bound is at most ``R`` (so it bounds ``dist(p, K)``), and its
    point passes ``K``'s own membership check; anything else returns ``None`` (the normal form
    of ``K`` as before). In a metric ``W``, ``r`` and ``R`` are ``W``-distances and the leaves
    are classified against the Euclidean ball of radius ``R/√λmin(W)``, which holds the
    ``W``-ball. Not with a callback (it would see ``K_R``'s incumbents).
    """
    if opts.callback is not None or K.__dict__.get("_localised"):
        return None
    from .errors import NotRepresentableError
    from .normal_form import _count

    d = K.__dict__
    cnt = d.get("_piece_count")
    if cnt is None:
        try:
            cnt = d["_piece_count"] = _count(K)
        except NotRepresentableError:
            return None
    if not cnt > LOCALISE_PIECES:
        return None
    s = scale_of(K)
    lo, hi = K.bounding_box()
    span = np.concatenate([np.abs(p - lo), np.abs(hi - p)])
    span = span[np.isfinite(span)]
    hi_r = 4.0 * max(float(np.max(span)) if span.size else 0.0, s)
    W = opts.W
    r = _member_radius(K, p, max(1e-6 * s, 4.0 * opts.feas_tol), hi_r, W)
    if r is None:
        return None
    R = r * (1.0 + 1e-9) + opts.feas_tol  # in the norm of the answer (W's, if any)
    Re = euclidean_radius(R, W)  # the Euclidean ball that holds the W-ball
    if Re is None:
        return None
    KR = localise(K, p, Re)
    if KR is ALL or KR is NONE or KR is K:
        return None
    KR.__dict__["_localised"] = True
    lopts = opts
    if opts.time_limit is not None:
        left = opts.time_limit - (time.perf_counter() - t0)
        if left <= 0:
            return None
        lopts = replace(opts, time_limit=left)
    res = _project_direct(KR, p, lopts)
    y = res.x
    if not (res.status is Status.OPTIMAL and np.all(np.isfinite(y)) and res.lower_bound <= R):
        return None
    tol = membership_tol(K, y, opts.feas_tol)
    if K._violation(y.reshape(1, -1))[0] > tol:
        return None
    stats = dict(res.stats or {}, localised=True)
    return replace(res, piece=-1, piece_label="", stats=stats,
                   solve_time=time.perf_counter() - t0)


RELAX_SHARE = 0.25
"""The share of ``time_limit`` (and of ``max_nodes``) a relaxation's attempt may take."""

RELAX_TIME = 1.0
"""A relaxation's attempt takes at most this many seconds (a relaxation that hard rarely
settles ``K``; the general engine then gets the rest of the call's limit)."""


def _relaxed_answer(K: Set, p: np.ndarray, opts: Options, t0: float):
    """Answer ``K`` through its relaxation (:mod:`proxreg._relax`) when that settles it.

    The active-set engine (or a closed form) projects ``p`` onto ``R ⊇ K`` (curved holes
    dropped). Its lower bound holds for ``K``; its answer is kept only
    when it is certified ``OPTIMAL`` for ``R`` and is a member of ``K`` (``K``'s own violation
    within ``feas_tol``): then it is the nearest point of ``K`` within the same gap. ``R``
    certified empty makes ``K`` empty. Anything else returns ``None``: the general engine
    answers ``K`` as before.
    """
    if opts.callback is not None:
        return None  # a callback would see incumbents of R that are not in K
    R = _relaxation(K)
    if R is None:
        return None
    P = p.reshape(1, -1)
    if R._violation1(P) <= opts.feas_tol:
        return None  # p is in R (and not in K): R's answer would be p itself
    if _active(R, opts) is None and not _closed_form_set(R, opts):
        return None  # R would need the general engine too
    ro = replace(opts, callback=None, max_nodes=max(1, int(opts.max_nodes * RELAX_SHARE)),
                 time_limit=RELAX_TIME if opts.time_limit is None
                 else min(RELAX_TIME, opts.time_limit * RELAX_SHARE))
    r = _project_direct(R, p, ro)  # the active-set engine or closed forms (R has no curved hole)
    empty = r.status is Status.EMPTY  # certified for R, so for K
    if not empty:
        if r.status is not Status.OPTIMAL or not np.all(np.isfinite(r.x)):
            return None
        if K._violation1(r.x.reshape(1, -1)) > opts.feas_tol:
            return None
    stats = dict(r.stats or {})
    stats["relaxation"] = True
    r = replace(r, stats=stats, solve_time=time.perf_counter() - t0)
    return r if empty else _with_piece(K, r, opts)


def _inside_result(K, p, opts, t0) -> ProjectionResult:
    k, label = _inside_piece(K, p, opts)
    return ProjectionResult._exact(p.copy(), 0.0, k, label, time.perf_counter() - t0, p, INSIDE)


def _active(K: Set, opts: Options):
    """Return the compiled tree when the active-set engine applies (else ``None``)."""
    if isinstance(K, ConvexSet):
        return None  # a lone leaf keeps its own closed form (or QP)
    if opts.W is not None:  # polyhedral trees in z = R y; anything curved: the general engine
        return _active_set.compile_metric(K, opts.W)
    if _union_of_closed_forms(K):
        return None  # projecting onto every member at once is cheaper than any search
    cp = _compile_set(K)
    if cp is None or cp.constant is not None:
        return None
    return cp


def _union_of_closed_forms(K: Set) -> bool:
    """Whether ``K`` is a union (of unions) of leaves that each have a closed-form projection."""
    flag = K.__dict__.get("_union_closed_flag")
    if flag is None:
        from .sets.algebra import Union
        from .sets.walk import fold

        flag = K.__dict__["_union_closed_flag"] = isinstance(K, Union) and fold(
            K, lambda s: isinstance(s, ConvexSet) and s.has_closed_form,
            lambda s, vals: isinstance(s, Union) and all(vals))
    return flag


_SMALL_NORMAL_FORM = 16


def _small_normal_form(K) -> bool:
    cnt = K.__dict__.get("_piece_count")
    if cnt is None:
        from .normal_form import _count

        cnt = K.__dict__["_piece_count"] = _count(K)
    return cnt <= _SMALL_NORMAL_FORM


def _with_piece(K: Set, res: ProjectionResult, opts: Options) -> ProjectionResult:
    """Name the normal-form piece of the answer when the normal form is small.

    The active-set engine never builds the normal form; for small sets it is built (once, cached)
    so that ``piece`` keeps indexing ``K.pieces``. For larger sets ``piece`` is the union member
    (or -1) and ``piece_label`` names the leaves whose boundary holds the answer.
    """
    if not np.all(np.isfinite(res.x)) or not _small_normal_form(K):
        return res
    pieces = K.pieces
    if not pieces:
        return res
    k = 0
    if len(pieces) > 1:
        Y = res.x.reshape(1, -1)
        v = [float(pc.violation(Y)[0]) for pc in pieces]
        k = int(np.argmin(v))
    return replace(res, piece=k, piece_label=pieces[k].label)


def _stacked_closed_form(K: Set, stacked, p: np.ndarray, t0: float) -> ProjectionResult:
    """Project onto every member of a union of boxes or of balls at once (inside: distance 0)."""
    kind, a, b = stacked
    labels = _piece_labels(K)
    if kind == "box":
        # per box and coordinate max(lo - p, p - hi): <= 0 everywhere exactly when p is in the
        # box (distance 0); else its positive part is |clip(p, lo, hi) - p|, the same numbers
        aT, bT, tiny = _box_columns(K, a, b)
        pc = p[:, None]
        ins = aT <= pc
        ins &= pc <= bT
        ins = _and_reduce(ins, axis=0)  # the members holding p exactly (distance 0)
        idx = int(ins.argmax())
        # the first of them is argmin of the distances, unless an earlier member's distance
        # underflows to 0 (a coordinate within 1e-162 of a face: tiny bounds or coordinates)
        if ins[idx] and (idx == 0 or not (tiny or _tiny_entries(p))):
            return ProjectionResult._exact(p.copy(), 0.0, idx, labels[idx],
                                           time.perf_counter() - t0, p, INSIDE)
        M = np.maximum(a - p, p - b)
        E = np.maximum(M, 0.0)
        d = np.sqrt(np.add.reduce(E * E, axis=1))
        idx = int(d.argmin())
        dist = float(d[idx])
        y = p + (np.minimum(np.maximum(p, a[idx]), b[idx]) - p) if dist > 0 else p.copy()
        return ProjectionResult._exact(y, dist, idx, labels[idx], time.perf_counter() - t0, p,
                                       CLOSED_FORM if dist > 0 else INSIDE)
    D = a - p
    nd = np.sqrt(np.add.reduce(D * D, axis=1))
    D = D * (np.maximum(nd - b, 0.0) / np.maximum(nd, 1e-300))[:, None]
    d = np.sqrt(np.add.reduce(D * D, axis=1))
    idx = int(d.argmin())
    dist = float(d[idx])
    if dist > 0:
        return ProjectionResult._exact(p + D[idx], dist, idx, labels[idx],
                                       time.perf_counter() - t0, p, CLOSED_FORM)
    return ProjectionResult._exact(p.copy(), 0.0, idx, labels[idx], time.perf_counter() - t0,
                                   p, INSIDE)


_and_reduce = np.logical_and.reduce


def _box_columns(K, a, b):
    """Return ``(loᵀ, hiᵀ, tiny)`` of a union of boxes (cached).

    Coordinates by rows (a reduction over the members runs along contiguous memory), and
    whether a finite bound is nonzero and below 1e-140 in magnitude.
    """
    cols = K.__dict__.get("_box_columns")
    if cols is None:
        fin = np.concatenate([a[np.isfinite(a)], b[np.isfinite(b)]])
        tiny = bool(np.any((fin != 0) & (np.abs(fin) < 1e-140)))
        cols = K.__dict__["_box_columns"] = (np.ascontiguousarray(a.T),
                                             np.ascontiguousarray(b.T), tiny)
    return cols


def _tiny_entries(p: np.ndarray) -> bool:
    """Whether a coordinate is nonzero and below 1e-140 in magnitude."""
    pa = np.abs(p)
    if _min_reduce(pa) >= 1e-140:
        return False
    return bool(np.any((pa > 0) & (pa < 1e-140)))


def _piece_labels(K) -> tuple:
    labels = K.__dict__.get("_piece_labels")
    if labels is None:
        labels = K.__dict__["_piece_labels"] = tuple(pc.label for pc in K.pieces)
    return labels


def _all_closed_form(K: Set) -> bool:
    flag = K.__dict__.get("_closed_form_flag")
    if flag is None:
        flag = all(pc.has_closed_form for pc in K.pieces)
        K.__dict__["_closed_form_flag"] = flag
    return flag


def _inside_piece(K, p, opts) -> tuple[int, str]:
    """``(k, label)`` of the first normal-form piece holding ``p`` (``(-1, "")`` when none)."""
    d = K.__dict__
    one = d.get("_one_piece_label")
    if one is not None:  # a normal form of one piece: the answer whatever the point
        return 0, one
    if not _small_normal_form(K) and _active(K, opts) is not None:
        return -1, ""  # the normal form is never built for large sets of balls and polyhedra
    pieces = K.pieces
    if len(pieces) == 1:
        d["_one_piece_label"] = pieces[0].label
        return 0, pieces[0].label
    k = _first_piece(K, pieces, p.reshape(1, -1), opts.feas_tol)
    return (k, pieces[k].label) if k >= 0 else (-1, "")


def _first_piece(K, pieces, P: np.ndarray, tol: float) -> int:
    """Index of the first piece with ``pc.violation(P)[0] <= tol`` (``-1`` when none).

    Runs of pieces that are one box, one ball or one half-space are evaluated together:
    boxes and balls with the same elementwise arithmetic as each leaf (the same numbers),
    half-spaces with one matrix product whose rounding can differ from a lone half-space's in
    the last bits: a piece within that rounding of ``tol`` is re-checked on its own.
    """
    blocks = K.__dict__.get("_piece_blocks")
    if blocks is None:
        blocks = K.__dict__["_piece_blocks"] = _piece_blocks(pieces)
    for kind, start, data in blocks:
        if kind == "one":
            if data(P) <= tol:
                return start
        elif kind == "half":
            AT, b, nrm, bn, leaves, eps = data
            r = ((P @ AT - b) / nrm)[0]
            pn = eps * math.sqrt(float(P[0] @ P[0])) + 1e-300
            if len(leaves) > 32:  # many: the candidates first, with arrays
                m = eps * bn + pn
                js = np.nonzero(r <= tol + m)[0].tolist()
                r, m = r.tolist(), m.tolist()
            else:
                r = r.tolist()
                js = range(len(r))
                m = [eps * c + pn for c in bn.tolist()]
            for j in js:
                v, mj = r[j], m[j]
                if v <= tol + mj and (v < tol - mj or leaves[j]._violation1(P) <= tol):
                    return start + j
        else:  # stacked boxes or balls: the leaves' own numbers
            for j, v in enumerate(data.one(P)):
                if v <= tol:
                    return start + j
    return -1


def _piece_blocks(pieces) -> tuple:
    from .sets.ball import Ball
    from .sets.base import ConvexSet
    from .sets.box import Box
    from .sets.halfspace import Halfspace
    from .sets.membership import _Balls, _Boxes

    def kind(pc):
        leaf = pc.leaves[0] if len(pc.leaves) == 1 else None
        if (leaf is None or pc.reverse or pc.disjunctions or pc.mixed
                or type(leaf).residual is not ConvexSet.residual):
            return "one"
        t = type(leaf)
        return {Box: "box", Ball: "ball", Halfspace: "half"}.get(t, "leaf")

    out, k = [], 0
    while k < len(pieces):
        kd = kind(pieces[k])
        j = k + 1
        while kd in ("box", "ball", "half") and j < len(pieces) and kind(pieces[j]) == kd:
            j += 1
        leaves = [pc.leaves[0] for pc in pieces[k:j]] if kd != "one" else []
        if j - k >= 2:
            if kd == "half":
                nrm = np.array([h._norm for h in leaves])
                b = np.array([h.b for h in leaves])
                A = np.array([h.a for h in leaves])
                # |a·p - b| carries at most (n + 2)ε(‖a‖‖p‖ + |b|) of rounding in either
                # evaluation, after the division by ‖a‖ (itself within ε): twice that, padded
                eps = 4.0 * (A.shape[1] + 4) * float(np.finfo(float).eps)
                out.append(("half", k, (np.ascontiguousarray(A.T), b, nrm, np.abs(b) / nrm,
                                        leaves, eps)))
            else:
                out.append((kd, k, (_Boxes if kd == "box" else _Balls)(leaves, False)))
        elif kd == "one":
            pc = pieces[k]
            out.append(("one", k, lambda P, pc=pc: float(pc.violation(P)[0])))
        else:  # a lone leaf piece: max(-inf, v) is v (NaN included)
            out.append(("one", k, leaves[0]._violation1))
        k = j
    return tuple(out)


@dataclass(frozen=True, repr=False)
class BatchResult:
    """Results of :func:`project_batch`, one row per point.

    Attributes
    ----------
    x : numpy.ndarray, shape (m, n)
        The projected points.
    distance, lower_bound, gap : numpy.ndarray, shape (m,)
        Per row, as in :class:`ProjectionResult`.
    status : list of Status
        Per row; only ``Status.OPTIMAL`` certifies a row.
    success : numpy.ndarray of bool, shape (m,)
        ``status == Status.OPTIMAL`` per row.
    piece : numpy.ndarray of int, shape (m,)
        The normal-form piece each answer lies on (``-1`` when none).
    nodes, qp_solves : numpy.ndarray of int, shape (m,)
        Search statistics per row.
    solve_time : float
        Total wall time in seconds.
    backend : str
        The backend of every row, or ``"mixed"`` when rows used different ones (see
        :attr:`backends`).
    piece_label : list of str, optional
        The label of each row's piece.
    backends : tuple of str, optional
        The backend of each row, when known (``None``: every row used :attr:`backend`).
    feas_tol, abs_gap : float
        The tolerances asked of every row, absolute (a row's membership check may have needed
        a floor above ``feas_tol``: :attr:`ProjectionResult.feas_tol`).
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
    backends: tuple | None = None
    feas_tol: float = math.nan
    abs_gap: float = math.nan

    def __len__(self) -> int:
        return self.x.shape[0]

    def row_backend(self, i: int) -> str:
        """Return the backend that answered row ``i``."""
        return self.backend if self.backends is None else self.backends[i]

    def __getitem__(self, i: int) -> ProjectionResult:
        return ProjectionResult(x=self.x[i], distance=float(self.distance[i]),
                                lower_bound=float(self.lower_bound[i]), gap=float(self.gap[i]),
                                status=self.status[i], nodes=int(self.nodes[i]),
                                qp_solves=int(self.qp_solves[i]), piece=int(self.piece[i]),
                                piece_label=(self.piece_label or [""] * len(self))[i],
                                backend=self.row_backend(i), feas_tol=self.feas_tol,
                                abs_gap=self.abs_gap)

    def __repr__(self) -> str:
        m = len(self)
        n = self.x.shape[1] if self.x.ndim == 2 else 0
        counts: dict[str, int] = {}
        for s in self.status:
            counts[s.value] = counts.get(s.value, 0) + 1
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
        dist = np.asarray(self.distance, dtype=float)
        finite = dist[np.isfinite(dist)]
        span = (f", distance {finite.min():.6g}..{finite.max():.6g}" if finite.size else "")
        return (f"BatchResult({m} points in {n}-D: {statuses or 'none'}{span}, "
                f"backend {self.backend}, {self.solve_time * 1e3:.3f} ms)")


def project_batch(K: Set, X, **options) -> BatchResult:
    """Project every row of ``X`` (shape ``(m, n)``) onto ``K``.

    Takes the options of :func:`project`. When every piece of ``K`` has a closed form (boxes,
    balls, half-spaces, outsides of balls and their unions) and no metric is given, all points
    are projected at once with array operations; otherwise each point goes through
    :func:`project`.
    """
    unknown = set(options) - NAMES
    if unknown:
        _unknown_options(unknown)
    kw = {**DEFAULTS, "backend": None, "metric": None, "callback": None, "backend_options": None,
          "feas_tol": None, "abs_gap": None}  # None: the set's defaults (1e-9·its scale)
    kw.update(options)
    opts = _options(K, **kw)
    P, _ = as_points(X, K.dim, "X")
    t0 = time.perf_counter()
    cp = None if K.__dict__.get("_stacked") is not None else _active(K, opts)
    if cp is None:
        pieces = K.pieces
        if opts.W is None and pieces and all(pc.has_closed_form for pc in pieces):
            return replace(_batch_closed_form(pieces, P, t0), feas_tol=opts.feas_tol,
                           abs_gap=opts.abs_gap)
    m, n = P.shape
    # membership of every row at once (the set's compiled violation, in its frame when it has
    # one, as project() decides it), then the other rows one by one
    fr = frame_of(K)
    Kc, U, oc = K, P, opts
    if fr is not None:
        Kc, U, oc = fr.K, (P - fr.o) / fr.s, local_options(fr, opts)
    inside = np.zeros(m, dtype=bool)
    if m:
        ok = np.abs(U).max(axis=1) <= 1e100  # (a frame's coordinates may overflow)
        v = np.full(m, np.inf)
        v[ok] = Kc._violation(U[ok])
        # a row within the rounding of a matrix product of feas_tol: decided on its own
        near = np.abs(v - oc.feas_tol) <= 1e-12 * (1.0 + np.abs(v) + np.abs(U).max(axis=1))
        for i in np.nonzero(near & ok)[0].tolist():
            v[i] = Kc._violation1(U[i:i + 1])
        inside = v <= oc.feas_tol
    results = [None if i else _project_one(K, p, opts) for p, i in zip(P, inside, strict=True)]
    pieces_in = [_inside_piece(Kc, u, oc) if i else None for u, i in zip(U, inside, strict=True)]
    out = [r for r in results if r is not None]
    backends = {r.backend for r in out} | ({"closed-form"} if inside.any() else set())
    x = P.copy()
    for i, r in enumerate(results):
        if r is not None:
            x[i] = r.x
    zero = np.zeros(m)

    def col(name, fill, dtype=float):
        if not out:
            return np.full(m, fill, dtype=dtype)
        return np.array([fill if r is None else getattr(r, name) for r in results], dtype=dtype)

    return BatchResult(
        x=x, distance=col("distance", 0.0), lower_bound=col("lower_bound", 0.0),
        gap=col("gap", 0.0),
        status=[Status.OPTIMAL if r is None else r.status for r in results],
        success=np.array([True if r is None else r.success for r in results], dtype=bool),
        piece=np.array([pk[0] if r is None else r.piece for r, pk in zip(results, pieces_in,
                                                                         strict=True)],
                       dtype=int).reshape(m),
        nodes=col("nodes", 0, int), qp_solves=col("qp_solves", 0, int),
        solve_time=time.perf_counter() - t0,
        backend=backends.pop() if len(backends) == 1 else "mixed",
        piece_label=[pk[1] if r is None else r.piece_label for r, pk in zip(results, pieces_in,
                                                                             strict=True)],
        feas_tol=opts.feas_tol, abs_gap=opts.abs_gap,
    ) if m else replace(_empty_batch(n, t0, zero), feas_tol=opts.feas_tol, abs_gap=opts.abs_gap)


def _empty_batch(n: int, t0: float, zero) -> BatchResult:
    return BatchResult(x=np.zeros((0, n)), distance=zero, lower_bound=zero, gap=zero, status=[],
                       success=np.zeros(0, dtype=bool), piece=np.zeros(0, dtype=int),
                       nodes=np.zeros(0, dtype=int), qp_solves=np.zeros(0, dtype=int),
                       solve_time=time.perf_counter() - t0, backend="mixed", piece_label=[])


def _batch_closed_form(pieces, P: np.ndarray, t0: float) -> BatchResult:
    m, n = P.shape
    best = np.full(m, np.inf)
    Y = np.full_like(P, np.nan)  # a row no piece answered stays NaN, never uninitialised memory
    idx = np.full(m, -1)
    for k, pc in enumerate(pieces):
        Yk = pc.project_closed_form(P)
        dk = np.linalg.norm(Yk - P, axis=1)
        better = dk < best
        best = np.where(better, dk, best)
        Y[better] = Yk[better]
        idx[better] = k
    ok = idx >= 0
    return BatchResult(x=Y, distance=best, lower_bound=np.where(ok, best, 0.0),
                       gap=np.where(ok, 0.0, np.inf),
                       status=[Status.OPTIMAL if o else Status.UNKNOWN for o in ok],
                       success=ok.copy(), piece=idx,
                       nodes=np.zeros(m, dtype=int), qp_solves=np.zeros(m, dtype=int),
                       solve_time=time.perf_counter() - t0, backend="closed-form",
                       piece_label=[pieces[k].label if k >= 0 else "" for k in idx])
