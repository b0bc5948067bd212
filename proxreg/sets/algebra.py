"""The algebra nodes.

:class:`Union`, :class:`Intersection`, :class:`Complement` and :class:`Difference`.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ..errors import DimensionError, InvalidSetError
from .base import ConvexSet, Set
from .membership import plan_of

__all__ = ["Union", "Intersection", "Complement", "Difference", "complement"]


def _check_children(sets, kind: str) -> tuple[Set, ...]:
    if len(sets) == 1 and isinstance(sets[0], list | tuple):
        sets = tuple(sets[0])
    if len(sets) == 0:
        raise InvalidSetError(f"`{kind}` needs at least one set")
    for i, s in enumerate(sets):
        if not isinstance(s, Set):
            raise InvalidSetError(f"`sets[{i}]` of {kind} must be a proxreg set, got {s!r}")
    dims = {s.dim for s in sets}
    if len(dims) != 1:
        raise DimensionError(
            f"cannot combine sets of different dimensions in {kind}: {sorted(dims)}"
        )
    return tuple(sets)


def flat_members(s: Set) -> list:
    """Members of a union (or intersection) with nested unions (intersections) expanded.

    Returns ``[(member, path), ...]`` in order, where ``path`` is the index path below ``s``
    (a string such as ``"[0][1]"``). Iterative, so a set built as ``K = K - B`` in a loop of any
    length does not exhaust the interpreter's recursion limit.
    """
    kind = type(s)
    out, stack = [], [(s, "")]
    while stack:
        node, path = stack.pop()
        if type(node) is kind:
            stack.extend((c, f"{path}[{i}]") for i, c in reversed(list(enumerate(node.sets))))
        else:
            out.append((node, path))
    return out


class Union(Set):
    """The union of sets: ``{y : y ∈ S_1 or … or y ∈ S_k}``.

    Notes
    -----
    ``dist(x, ∪ S_i) = min_i dist(x, S_i)``: the projection is the projection onto the closest
    member. When every member has a closed form this is computed for all points at once.
    """

    def __init__(self, *sets: Set):
        self.sets = _check_children(sets, "Union")
        self.dim = self.sets[0].dim
        # unions of many boxes or balls: stack their data once, evaluate all at once
        from .ball import Ball
        from .box import Box

        self._stacked = None
        if len(self.sets) > 2 and all(type(c) is Box for c in self.sets):
            self._stacked = ("box", np.array([c.lo for c in self.sets]),
                             np.array([c.hi for c in self.sets]))
        elif len(self.sets) > 2 and all(type(c) is Ball for c in self.sets):
            self._stacked = ("ball", np.array([c.center for c in self.sets]),
                             np.array([c.radius for c in self.sets]))

    def _violation(self, P):
        return plan_of(self).violation(P)

    def _violation1(self, P):
        return plan_of(self).one(P)

    def is_convex(self) -> bool:
        """Return whether the union has a single, convex member. See :meth:`Set.is_convex`."""
        return len(self.sets) == 1 and self.sets[0].is_convex()

    def bounding_box(self):
        """Return the box hull of the members' boxes. See :meth:`Set.bounding_box`."""
        return _tree_bounding_box(self)

    def to_dict(self) -> dict:
        """See :meth:`Set.to_dict`."""
        return _tree_to_dict(self)

    def __repr__(self) -> str:
        return _tree_repr(self)


class Intersection(Set):
    """The intersection of sets: ``{y : y ∈ S_i for every i}``.

    Notes
    -----
    Convex when every member is. Intersections distribute over unions in the normal form.
    """

    def __init__(self, *sets: Set):
        self.sets = _check_children(sets, "Intersection")
        self.dim = self.sets[0].dim

    def _violation(self, P):
        return plan_of(self).violation(P)

    def _violation1(self, P):
        return plan_of(self).one(P)

    def is_convex(self) -> bool:
        """Return whether every member is convex. See :meth:`Set.is_convex`."""
        from .walk import fold

        return fold(self, lambda c: c.is_convex(),
                    lambda c, vals: all(vals) if isinstance(c, Intersection)
                    else len(vals) == 1 and vals[0])

    def bounding_box(self):
        """Return the intersection of the members' boxes. See :meth:`Set.bounding_box`."""
        return _tree_bounding_box(self)

    def to_dict(self) -> dict:
        """See :meth:`Set.to_dict`."""
        return _tree_to_dict(self)

    def __repr__(self) -> str:
        return _tree_repr(self)


# -- iterative walks (a set built in a loop is as deep as the loop is long) --------------------
def _tree_bounding_box(K):
    from .walk import fold

    def node(c, boxes):
        lo = np.array([b[0] for b in boxes])
        hi = np.array([b[1] for b in boxes])
        if isinstance(c, Union):
            return lo.min(axis=0), hi.max(axis=0)
        return lo.max(axis=0), hi.min(axis=0)

    return fold(K, lambda c: c.bounding_box(), node)


def _flat_members(s) -> list:
    """Return the members of a union (an intersection) with nested unions (intersections) opened.

    Both are associative, so the flat list describes the same set: ``K = K - B`` in a loop is
    one intersection of the box and the complements, however long the loop.
    """
    cls = type(s)
    out, stack = [], list(reversed(s.sets))
    while stack:
        c = stack.pop()
        if type(c) is cls:
            stack.extend(reversed(c.sets))
        else:
            out.append(c)
    return out


def _tree_to_dict(K):
    """Write ``K`` without recursion, chains of the same node type as one node (associativity).

    The document is then only as deep as the tree's alternations of unions and intersections.
    """
    out: list = []
    stack: list = [(K, None)]
    while stack:
        s, flat = stack.pop()
        if not isinstance(s, Union | Intersection):
            out.append(s.to_dict())
        elif flat is not None:
            k = len(flat)
            vals = out[len(out) - k:]
            del out[len(out) - k:]
            out.append({"type": "union" if isinstance(s, Union) else "intersection", "sets": vals})
        else:
            flat = _flat_members(s)
            stack.append((s, flat))
            stack.extend((c, None) for c in reversed(flat))
    return out[0]


def _tree_repr(K):
    from .walk import fold

    return fold(K, repr, lambda c, vals: ("Union(" if isinstance(c, Union) else "Intersection(")
                + ", ".join(vals) + ")")


_LAZY: tuple = ()


def _lazy_parts() -> tuple:
    """Leaf types whose complement is always a union of half-spaces (:attr:`Complement.parts`)."""
    global _LAZY
    if not _LAZY:
        from .box import Box
        from .halfspace import Halfspace
        from .polytope import Polytope

        _LAZY = (Box, Halfspace, Polytope)
    return _LAZY


class Complement(Set):
    r"""The closure of the complement of a convex leaf: ``cl(R^n \ C)``.

    Notes
    -----
    Outside a ball, ellipsoid or convex quadratic set this is the reverse-convex set
    ``{f(y) >= 0}``; outside a half-space, box or polytope it is a union of half-spaces. A leaf
    whose complement has no exact representation (:class:`~proxreg.CvxpySet`) raises
    :class:`~proxreg.NotRepresentableError` at construction. Use ``~S`` on any set: it applies
    De Morgan's laws down to the leaves.
    """

    def __init__(self, set: ConvexSet):  # noqa: A002 - the interchange format's key
        if not isinstance(set, ConvexSet):
            raise InvalidSetError(
                f"`set` of Complement must be a convex leaf, got {type(set).__name__}; "
                "use ~S to complement unions and intersections"
            )
        self.set = set
        self.dim = set.dim
        if type(set) not in _lazy_parts():
            self.parts = set.complement_parts()  # NotRepresentableError here, at construction

    @cached_property
    def parts(self):
        """``set.complement_parts()``, kept.

        Computed on first use for boxes, half-spaces and polytopes (always a union of
        half-spaces: a box minus 1 000 boxes in 50-D would build 100 000 half-space objects
        that only the general engine's normal form reads).
        """
        return self.set.complement_parts()

    def part_count(self) -> int:
        """``len(self.parts[1])`` (1 for a reverse-convex part), without building the parts.

        A box counts its finite bounds, a half-space 1, a polytope its rows (what
        ``complement_parts`` returns); other leaves count the parts they were built with.
        """
        d = self.__dict__
        if "parts" not in d:
            from .box import Box
            from .halfspace import Halfspace
            from .polytope import Polytope

            leaf, t = self.set, type(self.set)
            if t is Box:
                return int(np.isfinite(leaf.lo).sum() + np.isfinite(leaf.hi).sum())
            if t is Halfspace:
                return 1
            if t is Polytope:
                return int(leaf.A.shape[0])
        kind, parts = self.parts
        return 1 if kind == "reverse" else len(parts)

    def _violation(self, P):
        return -self.set._violation(P)

    def _violation1(self, P):
        return -self.set._violation1(P)

    def to_dict(self) -> dict:
        """See :meth:`Set.to_dict`."""
        return {"type": "complement", "set": self.set.to_dict()}

    def __invert__(self) -> Set:
        return self.set

    def __repr__(self) -> str:
        return f"Complement({self.set!r})"


def complement(s: Set) -> Set:
    """Return the closure of the complement of ``s``, with De Morgan's laws down to the leaves."""
    if isinstance(s, ConvexSet):
        return Complement(s)
    if isinstance(s, Complement):
        return s.set
    if isinstance(s, Union):
        return Intersection(*[complement(c) for c in s.sets])
    if isinstance(s, Intersection):
        return Union(*[complement(c) for c in s.sets])
    raise InvalidSetError(f"cannot complement {type(s).__name__}")


def Difference(a: Set, b: Set) -> Set:  # noqa: N802 - reads as a set constructor
    r"""Return the closure of ``a`` minus ``b``: ``a ∩ cl(R^n \ b)``."""
    if not isinstance(a, Set) or not isinstance(b, Set):
        raise InvalidSetError("both arguments of Difference must be proxreg sets")
    if a.dim != b.dim:
        raise DimensionError(f"cannot combine sets of different dimensions: {a.dim} and {b.dim}")
    return Intersection(a, complement(b))
