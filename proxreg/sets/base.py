"""Base classes of the set algebra: :class:`Set` (any set) and :class:`ConvexSet` (a leaf)."""

from __future__ import annotations

import numbers
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from .._validate import as_points
from ..errors import DimensionError, NotRepresentableError

if TYPE_CHECKING:  # pragma: no cover
    from ..normal_form import Piece

__all__ = ["Set", "ConvexSet", "DEFAULT_TOL"]

DEFAULT_TOL = 1e-9
"""The default membership tolerance relative to the set's size: :meth:`Set.contains` without
``tol`` allows a violation of ``DEFAULT_TOL·scale_of(K)`` (in distance units), as a projection
with default options certifies (the same coefficient as ``DEFAULTS["feas_tol"]``)."""


def _membership_tol_arg(tol) -> float:
    """Return a tolerance passed to :meth:`Set.contains` as a float (a typed error otherwise)."""
    from ..errors import OptionError

    if isinstance(tol, bool) or not isinstance(tol, numbers.Real):
        raise OptionError(f"`tol` must be a real number (a distance) or None, got {tol!r}")
    t = float(tol)
    if t != t:
        raise OptionError("`tol` must not be NaN")
    return t


class Set:
    """A closed subset of R^n built from convex leaves by union, intersection and complement.

    Sets are immutable. ``a | b`` is a union, ``a & b`` an intersection, ``~a`` the closure of the
    complement and ``a - b`` the closure of ``a`` minus ``b``.
    """

    dim: int

    # -- immutability: what is computed from a set once (its compiled violation, frame, normal
    # form) is kept on it, so its data are never rebound (the arrays are read-only) ----------
    def __setattr__(self, name: str, value) -> None:
        if name in self.__dict__ and not name.startswith("_"):
            raise AttributeError(f"proxreg sets are immutable: `{name}` cannot be reassigned "
                                 "(build a new set)")
        object.__setattr__(self, name, value)

    def __delattr__(self, name: str) -> None:
        if not name.startswith("_"):
            raise AttributeError(f"proxreg sets are immutable: `{name}` cannot be deleted")
        object.__delattr__(self, name)

    # -- membership -------------------------------------------------------------------------
    def contains(self, points, tol: float | None = None):
        """Whether ``points`` lie in the set, up to a violation of ``tol``.

        Parameters
        ----------
        points : array_like, shape (n,) or (m, n)
            One point or a batch of points.
        tol : float, optional
            Allowed constraint violation, measured approximately as a distance (see
            :meth:`violation`), absolute: in your coordinates. Not given (or ``None``): the
            tolerance :func:`proxreg.project` certifies with by default, ``1e-9·s`` with the
            set's scale ``s`` (:func:`proxreg.scale_of`, the power of two nearest its size; 1 for
            a set of half-spaces or polytopes only), floored, as that certificate is, at
            4 ulp of the point's largest coordinate, at a
            :class:`~proxreg.Quadratic` leaf's evaluation error and at an
            :class:`~proxreg.Ellipsoid` leaf's resolution there. So every answer a
            default projection certifies is ``contains`` with the default, at every scale.

        Returns
        -------
        bool or numpy.ndarray of bool
            A bool for one point, an ``(m,)`` array for a batch.

        Examples
        --------
        >>> import proxreg
        >>> K = proxreg.Ball([0.0, 0.0], 1000.0)      # scale 1024: tolerance 1.024e-6
        >>> K.contains([1000.0 + 5e-7, 0.0]), K.contains([1000.0 + 5e-7, 0.0], tol=1e-9)
        (True, False)
        """
        P, single = as_points(points, self.dim)
        inside = self._violation(P) <= self._membership_tols(P, tol)
        return bool(inside[0]) if single else inside

    def _membership_tols(self, P, tol):
        """Return the tolerance :meth:`contains` allows at each row of ``P`` (checked, (m, n))."""
        if tol is None:
            from .._frame import membership_tols

            return membership_tols(self, P)
        return _membership_tol_arg(tol)

    def violation(self, points) -> np.ndarray:
        """Signed constraint violation of each point (≤ 0 inside), approximately a distance."""
        P, _ = as_points(points, self.dim)
        return self._violation(P)

    def _violation(self, P: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _violation1(self, P: np.ndarray) -> float:
        """Return the violation of the single row of ``P`` (shape ``(1, n)``) as a float.

        Unchecked input.

        Equal to ``_violation(P)[0]``; trees and curved leaves compute it without arrays of
        results (the fast path of a projection that ends at the root).
        """
        return float(self._violation(P)[0])

    # -- structure --------------------------------------------------------------------------
    def is_convex(self) -> bool:
        """Whether the set is convex by construction (a rule, not a geometric test)."""
        return False

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Return a box ``(lo, hi)`` containing the set; entries may be infinite."""
        n = self.dim
        return np.full(n, -np.inf), np.full(n, np.inf)

    @cached_property
    def pieces(self) -> tuple[Piece, ...]:
        """The normal form: a union of pieces (convex core ∩ reverse-convex constraints)."""
        from ..normal_form import normal_form

        return normal_form(self)

    def to_dict(self) -> dict:  # pragma: no cover - abstract
        """Return the set in the interchange format (plain dicts and lists)."""
        raise NotImplementedError

    def to_json(self, **kwargs) -> str:
        """Return the set as a JSON document in the interchange format (see ``io.to_json``)."""
        from ..io import to_json

        return to_json(self, **kwargs)

    def project(self, points, **options):
        """Project one point or a batch onto the set (see :func:`proxreg.project_batch`).

        Returns the projected point(s) as an array; use :func:`proxreg.project` for the
        certificate.
        """
        from ..project import project_batch

        P, single = as_points(points, self.dim)
        res = project_batch(self, P, **options)
        return res.x[0] if single else res.x

    # -- algebra ----------------------------------------------------------------------------
    def _check_same_dim(self, other) -> None:
        if not isinstance(other, Set):
            raise TypeError(f"cannot combine a proxreg set with {type(other).__name__}")
        if other.dim != self.dim:
            raise DimensionError(
                f"cannot combine sets of different dimensions: {self.dim} and {other.dim}"
            )

    def __or__(self, other: Set) -> Set:
        from .algebra import Union

        self._check_same_dim(other)
        return Union(self, other)

    def __and__(self, other: Set) -> Set:
        from .algebra import Intersection

        self._check_same_dim(other)
        return Intersection(self, other)

    def __sub__(self, other: Set) -> Set:
        from .algebra import Difference

        self._check_same_dim(other)
        return Difference(self, other)

    def __invert__(self) -> Set:
        from .algebra import complement

        return complement(self)

    def _tokens(self) -> tuple:
        """Return the tree in pre-order, one token per node (iterative: any depth), cached.

        A union or an intersection is its type and member count (nested unions of a union,
        intersections of an intersection opened, as :meth:`to_dict` writes them), a leaf or a
        complement its interchange dict as sorted JSON: equal tokens are equal interchange dicts.
        """
        toks = self.__dict__.get("_eq_tokens")
        if toks is None:
            import json

            from .algebra import Intersection, Union, _flat_members

            out, stack = [], [self]
            while stack:
                s = stack.pop()
                if isinstance(s, Union | Intersection):
                    flat = _flat_members(s)
                    out.append((type(s).__name__, len(flat)))
                    stack.extend(reversed(flat))
                else:
                    out.append(json.dumps(s.to_dict(), sort_keys=True))
            toks = self.__dict__["_eq_tokens"] = tuple(out)
        return toks

    def __eq__(self, other) -> bool:
        return isinstance(other, Set) and type(other) is type(self) and (
            self._tokens() == other._tokens()
        )

    def __hash__(self) -> int:
        # consistent with __eq__: equal sets have equal tokens (equal interchange dicts)
        try:
            return hash((type(self).__name__, self._tokens()))
        except (NotImplementedError, TypeError, ValueError):  # no dict form (CvxpySet): identity
            return id(self)


class ConvexSet(Set):
    """A convex leaf.

    Subclasses give the engine their constraints: polyhedral leaves as linear rows
    (:meth:`linear_rows`), curved leaves through supporting-hyperplane cuts (:meth:`cut`), and an
    exact description of the closure of their complement (:meth:`complement_parts`).
    """

    is_polyhedral: bool = False
    has_closed_form: bool = False

    def is_convex(self) -> bool:
        """Return ``True``: a leaf is convex. See :meth:`Set.is_convex`."""
        return True

    def is_empty(self) -> bool:
        """Whether the leaf is empty."""
        return False

    def linear_rows(self):
        """``(G, h, A, b)``: the leaf is ``{y : G y <= h, A y = b}`` (polyhedral leaves only)."""
        raise NotImplementedError

    # -- the leaf protocol: all the engine asks of a leaf ------------------------------------
    def residual(self, P: np.ndarray) -> np.ndarray:
        """Violation of each row of ``P``, an ``(m, n)`` float array (no input checks).

        The unchecked form of :meth:`Set.violation`, for the engine's inner loops.
        """
        return self._violation(P)

    def quadratic_form(self):
        """``(Q, q, c)`` when the leaf is ``{y : yᵀQy + qᵀy + c <= 0}``, else ``None``."""
        return None

    def interior_point(self) -> np.ndarray | None:
        """Return a point strictly inside the leaf, or ``None`` when none is known."""
        return None

    def cut(self, y: np.ndarray, tol: float = 0.0, metric=None):
        """Return a half-space ``(a, b)`` with ``a·z <= b`` on the whole set, violated by ``y``.

        Returns ``None`` when ``y`` is inside (within ``tol``). Only curved leaves need it. With
        ``metric=W`` the cut should be the tangent at the projection of ``y`` in the norm
        ``‖·‖_W`` (any valid cut is correct; that one makes projection problems close fastest).
        """
        raise NotImplementedError

    def known_cut(self, y: np.ndarray, tol: float = 0.0):
        """Return a cut found before that ``y`` violates by more than ``tol``, or ``None``.

        Optional and cheap (no solve): a leaf whose :meth:`cut` is expensive (a conic solve)
        keeps its cuts and answers from them here; the engine asks this first.
        """
        return None

    def pull(self, y: np.ndarray) -> np.ndarray | None:
        """Return a point of the leaf near ``y`` found without a solve, or ``None``.

        Optional: the engine uses it to make a point of an outer approximation feasible before
        asking for the (expensive) :meth:`projection`; the point is checked like any other.
        """
        return None

    def projection(self, y: np.ndarray, metric=None) -> np.ndarray | None:
        """Projection of one point onto the leaf in the norm ``‖·‖_W`` (``W = metric``, default I).

        Returns ``None`` when the leaf cannot compute it (the engine then works without it).
        """
        if self.has_closed_form and metric is None:
            return self.project_closed_form(np.asarray(y, dtype=float).reshape(1, -1))[0]
        return None

    def complement_parts(self):
        """Return the closure of the complement, exactly.

        Returns ``("reverse", ReverseConstraint)`` for the outside of a convex quadratic set, or
        ``("union", [ConvexSet, ...])`` for a union of half-spaces.
        """
        raise NotRepresentableError(
            f"the complement of a {type(self).__name__} has no exact representation"
        )

    def project_closed_form(self, P: np.ndarray) -> np.ndarray:
        """Euclidean projection of each row of ``P`` (leaves with ``has_closed_form`` only)."""
        raise NotImplementedError

    def project(self, points, **options):
        """Project onto the leaf: closed form when available, otherwise a convex QP."""
        if self.has_closed_form and not options:
            P, single = as_points(points, self.dim)
            Y = self.project_closed_form(P)
            return Y[0] if single else Y
        return super().project(points, **options)
