"""QP backends behind one registry and one signature.

Every backend module exposes ``NAME`` and ``solve(H, f, G, h, A, b, **options) -> QPSolution``
for ``min ½yᵀHy + fᵀy  s.t.  G y <= h,  A y = b`` with dense arrays. Backends are registered only
when their package imports; :func:`get_backend` names what is installed when asked for one that
is not.
"""

from __future__ import annotations

import importlib

from ..errors import BackendError
from .base import QPSolution, QPStatus

__all__ = ["QPSolution", "QPStatus", "available_backends", "get_backend", "DEFAULT_BACKEND",
           "FALLBACK_ORDER"]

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

for _name, _mod in _MODULES.items():
    try:
        _REGISTRY[_name] = importlib.import_module(f"{__name__}.{_mod}")
    except ImportError as _exc:  # pragma: no cover - depends on the installation
        _MISSING[_name] = str(_exc)


def available_backends() -> tuple[str, ...]:
    """Names of the installed backends."""
    return tuple(_REGISTRY)


def get_backend(name: str):
    """Return the backend module called ``name``, with a clear error when unknown or missing."""
    if not isinstance(name, str):
        raise BackendError(f"`backend` must be a string, got {name!r}")
    if name in _REGISTRY:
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
