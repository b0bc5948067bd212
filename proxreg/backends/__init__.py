"""QP backends behind one registry and one signature.

Every backend module exposes ``NAME`` and ``solve(H, f, G, h, A, b, **options) -> QPSolution``
for ``min ½yᵀHy + fᵀy  s.t.  G y <= h,  A y = b`` with dense arrays. Backends are imported on
first use; :func:`get_backend` names what is installed when asked for one that
is not.
"""

from __future__ import annotations

import importlib
import importlib.util

from ..errors import BackendError
from .base import QPSolution, QPStatus

__all__ = ["QPSolution", "QPStatus", "available_backends", "get_backend", "register_backend",
           "DEFAULT_BACKEND", "FALLBACK_ORDER"]

_MODULES = {
    "daqp": "daqp_",
    "quadprog": "quadprog_",
    "clarabel": "clarabel_",
    "osqp": "osqp_",
}
_PACKAGES = {"daqp": "daqp", "quadprog": "quadprog", "clarabel": "clarabel", "osqp": "osqp"}

DEFAULT_BACKEND = "daqp"
"""Chosen by ``benchmarks/backends.py``: the fastest on the small dense QPs of projection."""

FALLBACK_ORDER = ("daqp", "clarabel", "quadprog", "osqp")
"""Order in which other backends are tried when one fails on a node problem."""

_REGISTRY: dict = {}
_MISSING: dict = {}


def _load(name: str):
    """Import backend ``name`` on first use (``None`` and a recorded reason when it fails)."""
    mod = _REGISTRY.get(name)
    if mod is None and name not in _MISSING:
        try:
            mod = _REGISTRY[name] = importlib.import_module(f"{__name__}.{_MODULES[name]}")
        except ImportError as exc:  # pragma: no cover - depends on the installation
            _MISSING[name] = str(exc)
    return mod


_FOUND: dict = {}  # package lookups, once per process: find_spec walks sys.path every time


def _installed(name: str) -> bool:
    if name in _REGISTRY:
        return True
    if name in _MISSING:
        return False
    found = _FOUND.get(name)
    if found is None:
        try:
            found = importlib.util.find_spec(_PACKAGES[name]) is not None
        except (ImportError, ValueError):  # pragma: no cover
            found = False
        _FOUND[name] = found
    return found


def available_backends() -> tuple[str, ...]:
    """Names of the installed backends (found without importing them)."""
    return tuple(name for name in _MODULES if _installed(name))


def register_backend(module) -> None:
    """Register a backend: any object with ``NAME`` and ``solve(H, f, G, h, A, b, **options)``.

    An optional ``OPTIONS`` (a set of names) lets ``backend_options`` be checked. It is not put
    in ``FALLBACK_ORDER``: it is used only when asked for by name (tests inject faults so).
    """
    name = getattr(module, "NAME", None)
    if not isinstance(name, str) or not callable(getattr(module, "solve", None)):
        raise BackendError("a backend needs a string `NAME` and a callable `solve`")
    _REGISTRY[name] = module
    _MISSING.pop(name, None)


def get_backend(name: str):
    """Return the backend module called ``name``, with a clear error when unknown or missing.

    Backend modules (and their packages) are imported on first use, so ``import proxreg`` stays
    light.
    """
    if not isinstance(name, str):
        raise BackendError(f"`backend` must be a string, got {name!r}")
    mod = _REGISTRY.get(name)
    if mod is not None:
        return mod
    if name in _MODULES and _load(name) is not None:
        return _REGISTRY[name]
    if name in _MISSING:
        raise BackendError(
            f"backend {name!r} is not installed ({_MISSING[name]}); `pip install "
            f"{_PACKAGES[name]}` adds it. Installed: {', '.join(available_backends())}"
        )
    raise BackendError(
        f"unknown backend {name!r}; installed: {', '.join(available_backends())}"
        f" (known: {', '.join(_MODULES)})"
    )
