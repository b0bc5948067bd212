"""A superset of a set made of balls and polyhedra only: what the active-set engine can answer.

A set with one curved hole anywhere (the complement of an `Ellipsoid`, a `Quadratic`, ...)
goes to the general engine as a whole, even when that hole lies far beyond the answer. Its
*relaxation* drops every such hole (replaces it by the whole space). Unions and intersections
are monotone, so the result ``R`` contains ``K``: every lower bound on the distance to ``R`` is
one on the distance to ``K``, and ``R`` empty means ``K`` empty. When the nearest point of ``R``
lies in ``K`` it is the nearest point of ``K`` (`proxreg.project` checks that with ``K``'s own
membership and tolerance before it uses the answer).

Sets with a curved convex leaf (not a hole) have no relaxation here: replacing the leaf by its
bounding box gives a superset too, but where its answer lies inside the leaf the general engine
is as quick (one node, one QP), and elsewhere the attempt is wasted.
"""

from __future__ import annotations

__all__ = ["relaxation"]

_WHOLE = object()  # the whole space


class _Curved(Exception):
    """A curved convex leaf: the set has no relaxation."""


def relaxation(K):
    """Return the relaxation of ``K`` (cached on ``K``), or ``None`` when there is none to try.

    ``None``: ``K`` has no curved hole (nothing to relax), has a curved convex leaf, or its
    relaxation is the whole space.
    """
    d = K.__dict__
    if "_relaxation" in d:
        return d["_relaxation"]
    try:
        R = _relax(K)
    except _Curved:
        R = None
    d["_relaxation"] = R
    return R


def _relax(K):
    from .sets.algebra import Complement, Intersection, Union
    from .sets.ball import Ball
    from .sets.box import Box
    from .sets.halfspace import Halfspace
    from .sets.polytope import Polytope
    from .sets.walk import fold

    flat = (Ball, Box, Halfspace, Polytope)
    changed = [False]

    def leaf(s):
        if isinstance(s, Complement):
            if type(s.set) in flat:
                return s
            changed[0] = True
            return _WHOLE  # a hole with a curved boundary: dropped
        if type(s) in flat:
            return s
        raise _Curved  # a curved convex leaf: no relaxation

    def node(s, vals):
        if isinstance(s, Union):
            if any(v is _WHOLE for v in vals):
                return _WHOLE
            return vals[0] if len(vals) == 1 else Union(*vals)
        kept = [v for v in vals if v is not _WHOLE]
        if not kept:
            return _WHOLE
        return kept[0] if len(kept) == 1 else Intersection(*kept)

    R = fold(K, leaf, node)
    if not changed[0] or R is _WHOLE:
        return None
    return R
