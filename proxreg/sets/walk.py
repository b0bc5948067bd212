"""Iterative traversal of a set tree: no recursion, whatever its depth.

A set built as ``K = K - B`` (or ``K = (K - B) | C``) in a loop is a tree as deep as the loop is
long; every function that walks it must not exhaust the interpreter's recursion limit (1 000
frames by default). :func:`fold` evaluates a function bottom-up over the tree with an explicit
stack; :func:`depth` is the tree's depth.
"""

from __future__ import annotations

__all__ = ["fold", "depth"]


def fold(K, leaf, node, *, paths: bool = False, root: str = "K"):
    """Evaluate ``K`` bottom-up without recursion.

    Parameters
    ----------
    K : Set
    leaf : callable
        ``leaf(s)`` (``leaf(s, path)`` with ``paths``) for a leaf: a convex set, a complement,
        or any set that is not a union or an intersection.
    node : callable
        ``node(s, values)`` (``node(s, values, path)`` with ``paths``) for a union or an
        intersection, with the values of its members in order.
    paths : bool
        Pass each set's index path (``"K[0][2]"``, the normal form's label syntax).
    root : str
        The path of ``K`` itself.

    Returns
    -------
    The value of ``K``.
    """
    from .algebra import Intersection, Union

    out: list = []
    stack: list = [(K, root, False)]
    while stack:
        s, path, done = stack.pop()
        if isinstance(s, Union | Intersection):
            if done:
                k = len(s.sets)
                vals = out[len(out) - k:]
                del out[len(out) - k:]
                out.append(node(s, vals, path) if paths else node(s, vals))
            else:
                stack.append((s, path, True))
                kids = s.sets
                for i in range(len(kids) - 1, -1, -1):
                    stack.append((kids[i], f"{path}[{i}]" if paths else path, False))
        else:
            out.append(leaf(s, path) if paths else leaf(s))
    return out[0]


def depth(K) -> int:
    """Return the depth of ``K``'s tree (a leaf or a complement: 1), cached on each node."""
    from .algebra import Intersection, Union

    def node(s, vals):
        d = s.__dict__.get("_tree_depth")
        if d is None:
            d = s.__dict__["_tree_depth"] = 1 + max(vals)
        return d

    if isinstance(K, Union | Intersection):
        d = K.__dict__.get("_tree_depth")
        if d is not None:
            return d
    return fold(K, lambda s: 1, node)
