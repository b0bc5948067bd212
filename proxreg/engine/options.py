"""The options of one projection: validated and frozen here, and only here."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from ..errors import DimensionError, OptionError

__all__ = ["Options", "DEFAULTS", "validate_options", "default_options"]

DEFAULTS = {
    "abs_gap": 1e-9,
    "rel_gap": 1e-7,
    "min_box": 1e-9,
    "max_nodes": 20_000,
    "time_limit": 60.0,
    "feas_tol": 1e-9,
}
"""Default options. ``rel_gap`` and ``abs_gap`` are the seed's δ, ``min_box`` its ε.

``time_limit`` is 60 s by default, so that a call with default options always returns (a hard
instance then ends ``TIME_LIMIT`` with its best point and proven bound); ``time_limit=None``
removes the limit."""

MAX_METRIC_COND = 1e12
"""Largest condition number of a metric (bounds need ``cond · ε`` well below the gap)."""

NAMES = frozenset(DEFAULTS) | {"backend", "metric", "callback", "backend_options"}
"""Every option :func:`proxreg.project` takes."""


@dataclass(frozen=True)
class Options:
    """Validated, immutable options of one projection (build them with :func:`validate_options`).

    ``W`` is the metric (read-only array) or ``None`` for the Euclidean norm.
    """

    backend: str
    W: np.ndarray | None
    abs_gap: float
    rel_gap: float
    min_box: float
    max_nodes: int
    time_limit: float | None
    feas_tol: float
    callback: object = None
    backend_options: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))

    def gap_ok(self, lb: float, ub: float) -> bool:
        """Whether ``ub - lb`` is within the requested gap (``False`` without an upper bound)."""
        if not math.isfinite(ub):
            return False
        return ub - lb <= max(self.abs_gap, self.rel_gap * ub)


def _metric(metric, dim: int) -> np.ndarray | None:
    if metric is None:
        return None
    try:
        W = np.array(metric, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise OptionError(f"`metric` must be an ({dim}, {dim}) matrix") from exc
    if W.shape != (dim, dim):
        raise DimensionError(f"`metric` must have shape ({dim}, {dim}), got {W.shape}")
    if not np.isfinite(W).all():
        raise OptionError("`metric` must be finite")
    if not np.allclose(W, W.T, atol=1e-10 * (1 + np.abs(W).max())):
        raise OptionError("`metric` must be symmetric")
    W = 0.5 * (W + W.T)
    try:
        np.linalg.cholesky(W)
    except np.linalg.LinAlgError as exc:
        raise OptionError("`metric` must be positive definite") from exc
    w = np.linalg.eigvalsh(W)
    cond = float(w[-1] / w[0]) if w[0] > 0 else math.inf
    if not cond <= MAX_METRIC_COND:
        raise OptionError(f"`metric` has condition number {cond:.3g} (> {MAX_METRIC_COND:.0e}): "
                          "distances in it cannot be certified in double precision")
    W.setflags(write=False)
    return W


def _finite(v) -> bool:
    """``math.isfinite`` that is ``False`` for integers too large for a float (10**400)."""
    try:
        return math.isfinite(v)
    except OverflowError:
        return False


DEFAULT_BACKEND = "daqp"
"""``proxreg.backends.DEFAULT_BACKEND`` (a test pins them equal): the backends package is
imported when a backend is named or validated, not with the options (the common call and a
projection that ends at the root or in closed forms never needs it)."""


def get_backend(name: str):
    """:func:`proxreg.backends.get_backend`, imported on first use."""
    from ..backends import get_backend as get

    return get(name)


def validate_options(dim: int, *, backend=None, metric=None, abs_gap=DEFAULTS["abs_gap"],
                     rel_gap=DEFAULTS["rel_gap"], min_box=DEFAULTS["min_box"],
                     max_nodes=DEFAULTS["max_nodes"], time_limit=DEFAULTS["time_limit"],
                     feas_tol=DEFAULTS["feas_tol"], callback=None,
                     backend_options=None) -> Options:
    """Validate the options of a projection in ``dim`` dimensions (messages are pinned by tests)."""
    name = DEFAULT_BACKEND if backend is None else backend
    get_backend(name)  # raises BackendError listing what is installed
    W = _metric(metric, dim)
    for nm, v in (("abs_gap", abs_gap), ("rel_gap", rel_gap), ("min_box", min_box),
                  ("feas_tol", feas_tol)):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not _finite(v) or v < 0:
            raise OptionError(f"`{nm}` must be a finite number >= 0, got {v!r}")
    if abs_gap == 0 and rel_gap == 0:
        raise OptionError("`abs_gap` and `rel_gap` must not both be 0")
    if isinstance(max_nodes, bool) or not isinstance(max_nodes, numbers.Integral) or max_nodes < 1:
        raise OptionError(f"`max_nodes` must be a positive integer, got {max_nodes!r}")
    if time_limit is not None and (isinstance(time_limit, bool) or not isinstance(
            time_limit, numbers.Real) or not _finite(time_limit) or not time_limit > 0):
        raise OptionError(f"`time_limit` must be a positive number or None, got {time_limit!r}")
    if callback is not None and not callable(callback):
        raise OptionError("`callback` must be callable(nodes, lower_bound, distance, x) -> bool")
    if backend_options is not None and not isinstance(backend_options, dict):
        raise OptionError("`backend_options` must be a dict of keyword arguments for the backend")
    allowed = getattr(get_backend(name), "OPTIONS", None)
    if backend_options and allowed is not None:
        bad = sorted(str(k) for k in backend_options if k not in allowed)
        if bad:
            raise OptionError(f"unknown `backend_options` {bad} for backend {name!r}; valid: "
                              f"{sorted(allowed)}")
    return Options(backend=name, W=W, abs_gap=float(abs_gap), rel_gap=float(rel_gap),
                   min_box=float(min_box), max_nodes=int(max_nodes),
                   time_limit=None if time_limit is None else float(time_limit),
                   feas_tol=float(feas_tol), callback=callback,
                   backend_options=MappingProxyType(dict(backend_options or {})))


_DEFAULT = Options(backend=DEFAULT_BACKEND, W=None, abs_gap=DEFAULTS["abs_gap"],
                   rel_gap=DEFAULTS["rel_gap"], min_box=DEFAULTS["min_box"],
                   max_nodes=DEFAULTS["max_nodes"], time_limit=DEFAULTS["time_limit"],
                   feas_tol=DEFAULTS["feas_tol"])


def default_options() -> Options:
    """Return the default options (validated once, at import)."""
    return _DEFAULT
