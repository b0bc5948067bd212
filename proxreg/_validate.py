"""Shared input validation; every message names the argument and what was expected."""

from __future__ import annotations

import numbers
import sys

import numpy as np

from .errors import DimensionError, InvalidPointError, InvalidSetError

__all__ = ["as_vector", "as_matrix", "as_scalar", "as_points", "frozen", "MAX_ABS"]

MAX_ABS = 1e100
"""Largest magnitude of a finite entry of a set or a point: squares and their products must not
overflow (1e160 squared is infinite), so larger entries are refused with a typed error."""


def _real(value, name: str, err):
    """Refuse input that float conversion would misread silently.

    Complex entries (the imaginary part dropped), booleans (a mask passed for a point reads as
    0/1 coordinates), masked entries of a numpy masked array (the mask ignored) and ``None``
    (read as NaN of shape ``()``).
    """
    if value is None:
        raise err(f"`{name}` must be an array of numbers, got None")
    if isinstance(value, complex | np.complexfloating) or (
            isinstance(value, np.ndarray) and np.iscomplexobj(value)):
        raise err(f"`{name}` must be real, got complex entries")
    if isinstance(value, bool | np.bool_) or (
            isinstance(value, np.ndarray) and value.dtype.kind == "b"):
        raise err(f"`{name}` must be an array of numbers, got booleans")
    ma = sys.modules.get("numpy.ma")  # not imported: no masked array exists (np.ma costs ~9 ms)
    if ma is not None and isinstance(value, ma.MaskedArray) and ma.getmaskarray(value).any():
        raise err(f"`{name}` has masked entries; pass the values to use (e.g. `.filled(v)`)")
    if isinstance(value, list | tuple):
        for v in _flat(value):
            if isinstance(v, complex):
                raise err(f"`{name}` must be real, got complex entries")
            if isinstance(v, bool | np.bool_):
                raise err(f"`{name}` must be an array of numbers, got booleans")


def _flat(value, depth: int = 0):
    if depth > 3:
        return
    for v in value:
        if isinstance(v, list | tuple):
            yield from _flat(v, depth + 1)
        else:
            yield v


def _too_large(a: np.ndarray, name: str, err) -> None:
    big = np.abs(a[np.isfinite(a)]) > MAX_ABS
    if big.any():
        raise err(f"`{name}` has entries of magnitude above {MAX_ABS:.0e} (their squares "
                  "overflow); rescale the problem")


def frozen(a: np.ndarray) -> np.ndarray:
    """Return ``a`` marked read-only (sets are immutable)."""
    a.setflags(write=False)
    return a


def as_vector(value, name: str, dim: int | None = None, *, allow_inf: bool = False) -> np.ndarray:
    """Convert ``value`` to a finite 1-D float array, with a clear error otherwise."""
    _real(value, name, InvalidSetError)
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidSetError(f"`{name}` must be a 1-D array of numbers, got {value!r}") from exc
    if a.ndim == 0:
        a = a.reshape(1)
    if a.ndim != 1:
        raise InvalidSetError(f"`{name}` must be a 1-D array, got shape {a.shape}")
    if a.size == 0:
        raise InvalidSetError(f"`{name}` must not be empty")
    if dim is not None and a.size != dim:
        raise DimensionError(f"`{name}` must have length {dim}, got {a.size}")
    bad = np.isnan(a) if allow_inf else ~np.isfinite(a)
    if bad.any():
        what = "NaN" if allow_inf else "NaN or infinite"
        raise InvalidSetError(f"`{name}` must not contain {what} entries, got {a}")
    _too_large(a, name, InvalidSetError)
    return frozen(a)


def as_matrix(value, name: str, shape: tuple[int | None, int | None] = (None, None)) -> np.ndarray:
    """Convert ``value`` to a finite 2-D float array of the given shape (None = any)."""
    _real(value, name, InvalidSetError)
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidSetError(f"`{name}` must be a 2-D array of numbers, got {value!r}") from exc
    if a.ndim == 1 and shape[0] == 1:
        a = a.reshape(1, -1)
    if a.ndim != 2:
        raise InvalidSetError(f"`{name}` must be a 2-D array, got shape {a.shape}")
    for got, want, what in zip(a.shape, shape, ("rows", "columns"), strict=True):
        if want is not None and got != want:
            raise DimensionError(f"`{name}` must have {want} {what}, got shape {a.shape}")
    if a.size == 0:
        raise InvalidSetError(f"`{name}` must not be empty, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise InvalidSetError(f"`{name}` must not contain NaN or infinite entries")
    _too_large(a, name, InvalidSetError)
    return frozen(a)


def as_scalar(value, name: str, *, minimum: float | None = None, strict: bool = False) -> float:
    """Convert ``value`` to a finite float, optionally bounded below."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real | np.ndarray):
        raise InvalidSetError(f"`{name}` must be a real number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidSetError(f"`{name}` must be a real number, got {value!r}") from exc
    if not np.isfinite(v):
        raise InvalidSetError(f"`{name}` must be finite, got {v}")
    if abs(v) > MAX_ABS:
        raise InvalidSetError(f"`{name}` must be at most {MAX_ABS:.0e} in magnitude (its square "
                              f"overflows), got {v:.3g}")
    if minimum is not None and (v < minimum or (strict and v == minimum)):
        op = ">" if strict else ">="
        raise InvalidSetError(f"`{name}` must be {op} {minimum}, got {v}")
    return v


_F64 = np.dtype(np.float64)


def as_points(points, dim: int, name: str = "points") -> tuple[np.ndarray, bool]:
    """Return ``points`` as an ``(m, dim)`` float array and whether the input was a single point."""
    if type(points) is np.ndarray and points.dtype is _F64 and points.size:
        # the common call: a float64 array of the right shape, checked by two reductions (NaN
        # fails both comparisons); anything else takes the full path and its messages
        sh = points.shape
        if ((len(sh) == 1 and sh[0] == dim) or (len(sh) == 2 and sh[1] == dim)) and (
                np.maximum.reduce(points, axis=None) <= MAX_ABS
                and np.minimum.reduce(points, axis=None) >= -MAX_ABS):
            return (points.reshape(1, dim), True) if len(sh) == 1 else (points, False)
    _real(points, name, InvalidPointError)
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidPointError(f"`{name}` must be an array of numbers, got {points!r}") from exc
    if p.ndim == 1:
        if p.shape[0] != dim:
            raise DimensionError(f"`{name}` must have shape (m, {dim}) or ({dim},), got {p.shape}")
        single = True
        p = p.reshape(1, dim)
    elif p.ndim == 2:
        if p.shape[1] != dim:
            raise DimensionError(f"`{name}` must have shape (m, {dim}) or ({dim},), got {p.shape}")
        single = False
    else:
        raise DimensionError(f"`{name}` must have shape (m, {dim}) or ({dim},), got {p.shape}")
    if not np.isfinite(p).all():
        raise InvalidPointError(f"`{name}` must be finite, got NaN or infinite entries")
    _too_large(p, name, InvalidPointError)
    return p, single
