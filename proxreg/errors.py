"""The exception hierarchy of proxreg.

Caller mistakes raise subclasses of :class:`ProxregError`; outcomes of a search (a reached limit, an
empty set, a numerical failure) are reported through :class:`proxreg.Status`, never by exceptions.
"""

from __future__ import annotations

__all__ = [
    "ProxregError",
    "InvalidSetError",
    "DimensionError",
    "InvalidPointError",
    "OptionError",
    "BackendError",
    "NotRepresentableError",
    "FormatError",
    "SolverError",
    "ToleranceWarning",
]


class ProxregError(ValueError):
    """Base class of every error proxreg raises on bad input."""


class InvalidSetError(ProxregError):
    """A set was built from invalid data (negative radius, ``lo > hi``, a non-PSD matrix, ...)."""


class DimensionError(ProxregError):
    """Arrays or sets of incompatible dimensions were combined."""


class InvalidPointError(ProxregError):
    """A point to project has the wrong shape or non-finite entries."""


class OptionError(ProxregError, TypeError):
    """An unknown option, or an option with an invalid value.

    Also a :class:`TypeError`, like any unexpected keyword argument in Python.
    """


class BackendError(ProxregError):
    """An unknown or uninstalled QP backend was requested."""


class NotRepresentableError(ProxregError):
    """A set operation has no exact representation in proxreg's normal form.

    For example the complement of a set defined by arbitrary cvxpy constraints: proxreg never
    approximates such a set silently.
    """


class FormatError(ProxregError):
    """A set dictionary or JSON document does not follow the interchange format."""


class SolverError(ProxregError, RuntimeError):
    """A backend crashed in a way that cannot be reported as a status (re-raised ``from`` it)."""


class ToleranceWarning(UserWarning):
    """The default tolerances of a set are a large part of one of its leaves.

    The defaults are ``1e-9`` of the set's size (its largest leaf); a leaf smaller than a
    thousand times that (a 1e-3 obstacle in a 1e6 workspace) is resolved only to a large part of
    its own size. Pass ``feas_tol`` and ``abs_gap`` (``tol`` to ``contains``) for such sets.
    """
