"""The violation of a set tree, compiled once per set: leaves stacked by kind, a flat formula.

A tree's violation is its leaves' violations combined bottom-up, intersection = maximum and
union = minimum (a complement negates its leaf). Walking the tree on every call costs more than
the arithmetic on small sets, so :func:`plan_of` compiles it once (cached on the set, which is
immutable):

- leaves of one kind are stacked and evaluated together: boxes (``max(lo - y, y - hi)``),
  half-spaces and polytopes (``(a·y - b)/‖a‖``, one matrix product for all their rows), balls
  (``‖y - c‖ - r``), ellipsoids (``(√((y-c)ᵀP(y-c)) - 1)/√λ_min(P)``); any other leaf evaluates
  itself (:meth:`Set._violation`);
- nested unions (intersections) are flattened, and the tree becomes a list of max/min
  instructions over slots, evaluated in order (no recursion: any depth).

Every formula is the leaf's own (:meth:`Set._violation` of each leaf class), so the compiled
violation is the tree's: NaN anywhere propagates to the root as ``numpy.maximum`` /
``numpy.minimum`` propagate it. :meth:`MembershipPlan.one` evaluates one point (a ``(1, n)``
row) with Python floats after the stacked kernels; :meth:`MembershipPlan.violation` any number
of rows with arrays.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["MembershipPlan", "plan_of"]

AND, OR = 0, 1
_CHUNK = 1 << 20
"""Elements of the largest ``(rows, leaves, n)`` temporary of a batch evaluation."""

_max_reduce = np.maximum.reduce
_add_reduce = np.add.reduce


def _chunks(m: int, per_row: int):
    step = max(1, _CHUNK // max(per_row, 1))
    return range(0, m, step), step


class _Boxes:
    """Stacked boxes: ``max_i max(lo_i - y_i, y_i - hi_i)`` per box (:meth:`Box._violation`)."""

    __slots__ = ("lo", "hi", "k")

    def __init__(self, leaves):
        self.lo = np.array([b.lo for b in leaves])
        self.hi = np.array([b.hi for b in leaves])
        self.k = len(leaves)

    def one(self, P):
        return _max_reduce(np.maximum(self.lo - P, P - self.hi), axis=1).tolist()

    def batch(self, P):
        m, n = P.shape
        out = np.empty((m, self.k))
        rng, step = _chunks(m, self.k * n)
        for s in rng:
            Q = P[s:s + step, None, :]
            out[s:s + step] = _max_reduce(np.maximum(self.lo - Q, Q - self.hi), axis=2)
        return out


class _Linear:
    """Half-spaces and polytopes: ``max over rows (a·y - b)/‖a‖`` per leaf, one product."""

    __slots__ = ("AT", "b", "nrm", "starts", "k")

    def __init__(self, leaves):
        from .halfspace import Halfspace

        A, b, nrm, starts = [], [], [], []
        r = 0
        for leaf in leaves:
            starts.append(r)
            if type(leaf) is Halfspace:
                A.append(leaf.a.reshape(1, -1))
                b.append(np.array([leaf.b]))
                nrm.append(np.array([leaf._norm]))
                r += 1
            else:  # Polytope
                A.append(leaf.A)
                b.append(leaf.b)
                nrm.append(leaf._norms)
                r += leaf.A.shape[0]
        self.AT = np.ascontiguousarray(np.vstack(A).T)
        self.b = np.concatenate(b)
        self.nrm = np.concatenate(nrm)
        self.k = len(leaves)
        self.starts = None if r == self.k else np.array(starts, dtype=np.intp)

    def batch(self, P):
        R = (P @ self.AT - self.b) / self.nrm
        if self.starts is not None:
            R = np.maximum.reduceat(R, self.starts, axis=1)
        return R

    def one(self, P):
        R = (P @ self.AT - self.b) / self.nrm
        if self.starts is not None:
            R = np.maximum.reduceat(R, self.starts, axis=1)
        return R[0].tolist()


class _Balls:
    """Stacked balls: ``‖y - c‖ - r`` (:meth:`Ball._violation`)."""

    __slots__ = ("C", "r", "k")

    def __init__(self, leaves):
        self.C = np.array([b.center for b in leaves])
        self.r = np.array([b.radius for b in leaves])
        self.k = len(leaves)

    def one(self, P):
        D = P - self.C
        return (np.sqrt(_add_reduce(D * D, axis=1)) - self.r).tolist()

    def batch(self, P):
        m, n = P.shape
        out = np.empty((m, self.k))
        rng, step = _chunks(m, self.k * n)
        for s in rng:
            D = P[s:s + step, None, :] - self.C
            out[s:s + step] = np.sqrt(_add_reduce(D * D, axis=2)) - self.r
        return out


class _Each:
    """Leaves that evaluate themselves, one column each (``leaf._violation``)."""

    __slots__ = ("leaves", "ones", "k")

    def __init__(self, leaves):
        self.leaves = tuple(leaves)
        self.ones = tuple(leaf._violation1 for leaf in leaves)
        self.k = len(leaves)

    def one(self, P):
        return [f(P) for f in self.ones]

    def batch(self, P):
        out = np.empty((P.shape[0], self.k))
        for j, leaf in enumerate(self.leaves):
            out[:, j] = leaf._violation(P)
        return out


def _kind(leaf) -> str:
    from .ball import Ball
    from .box import Box
    from .halfspace import Halfspace
    from .polytope import Polytope

    t = type(leaf)  # exact types: a subclass may evaluate itself differently
    if t is Box:
        return "box"
    if t is Halfspace or t is Polytope:
        return "lin"
    if t is Ball:
        return "ball"
    return "each"


_GROUPS = {"box": _Boxes, "lin": _Linear, "ball": _Balls, "each": _Each}


class MembershipPlan:
    """The compiled violation of one set tree (build it with :func:`plan_of`).

    Attributes
    ----------
    n_leaves : int
        Leaves of the tree (a complement counts as its leaf).
    """

    __slots__ = ("groups", "sign", "neg", "ones", "prog", "root_op", "n_leaves", "root")

    def __init__(self, K):
        from .algebra import Complement, Intersection, Union, flat_members

        leaves: list = []  # (leaf, sign), in tree order
        nodes: list = []  # (op, refs); a ref is ("L", leaf index) or ("N", node index)

        def leaf_ref(s):
            if isinstance(s, Complement):
                leaves.append((s.set, -1.0))
            else:
                leaves.append((s, 1.0))
            return ("L", len(leaves) - 1)

        def members(s):
            return [c for c, _ in flat_members(s)]

        root = None
        if not isinstance(K, Union | Intersection):
            root = leaf_ref(K)
        else:
            stack = [[K, members(K), 0, []]]
            while stack:
                fr = stack[-1]
                node, mem, i, refs = fr
                if i == len(mem):
                    stack.pop()
                    nodes.append((AND if isinstance(node, Intersection) else OR, refs))
                    ref = ("N", len(nodes) - 1)
                    if stack:
                        stack[-1][3].append(ref)
                    else:
                        root = ref
                    continue
                fr[2] = i + 1
                c = mem[i]
                if isinstance(c, Union | Intersection):
                    stack.append([c, members(c), 0, []])
                else:
                    refs.append(leaf_ref(c))
        # stack the leaves kind by kind; slot = position in the concatenated group outputs
        by_kind: dict[str, list[int]] = {}
        for i, (leaf, _) in enumerate(leaves):
            by_kind.setdefault(_kind(leaf), []).append(i)
        slot = [0] * len(leaves)
        groups, sign = [], []
        pos = 0
        for kind, idx in by_kind.items():
            groups.append(_GROUPS[kind]([leaves[i][0] for i in idx]))
            for i in idx:
                slot[i] = pos
                sign.append(leaves[i][1])
                pos += 1
        L = len(leaves)
        self.n_leaves = L
        self.groups = tuple(groups)
        self.sign = np.array(sign)
        self.neg = bool(np.any(self.sign < 0))
        ones, pos = [], 0
        for g in groups:  # per group: no sign (None), all complemented (True) or each its own
            sg = sign[pos:pos + g.k]
            pos += g.k
            ones.append((g.one, None if min(sg) > 0 else True if max(sg) < 0 else tuple(sg)))
        self.ones = tuple(ones)

        def resolve(ref):
            return slot[ref[1]] if ref[0] == "L" else L + ref[1]

        prog = [(op, [resolve(r) for r in refs]) for op, refs in nodes]
        self.root = resolve(root)
        # the common shape: one node over all leaves (A ∩ B ∩ C, A - B - C, a union of leaves)
        self.root_op = None
        if len(prog) == 1 and sorted(prog[0][1]) == list(range(L)):
            self.root_op = prog[0][0]
            prog = []
        self.prog = tuple((op, tuple(kids)) for op, kids in prog)

    # -- evaluation -------------------------------------------------------------------------
    def one(self, P: np.ndarray) -> float:
        """Return the violation of the single row of ``P`` (shape ``(1, n)``), a float."""
        vals: list = []
        for g, sg in self.ones:
            v = g(P)
            if sg is None:
                vals += v
            elif sg is True:  # every leaf of the group is complemented: negate
                vals += [-a for a in v]
            else:
                vals += [a * b for a, b in zip(v, sg, strict=True)]
        s = sum(vals)
        if s != s and any(a != a for a in vals):  # NaN propagates, as numpy's max/min do
            return math.nan
        op = self.root_op
        if op is not None:
            return max(vals) if op == AND else min(vals)
        for op, kids in self.prog:
            vals.append(max([vals[k] for k in kids]) if op == AND
                        else min([vals[k] for k in kids]))
        return vals[self.root]

    def leaf_values(self, P: np.ndarray) -> np.ndarray:
        """Signed leaf violations of every row of ``P``, shape ``(m, n_leaves)`` (slot order)."""
        gs = self.groups
        V = gs[0].batch(P) if len(gs) == 1 else np.concatenate([g.batch(P) for g in gs], axis=1)
        if self.neg:
            V = V * self.sign
        return V

    def violation(self, P: np.ndarray) -> np.ndarray:
        """Return the violation of each row of ``P`` (shape ``(m, n)``), an ``(m,)`` array."""
        m = P.shape[0]
        if m == 1:
            return np.array([self.one(P)])
        V = self.leaf_values(P)
        op = self.root_op
        if op is not None:
            return (np.maximum if op == AND else np.minimum).reduce(V, axis=1)
        if not self.prog:
            return V[:, self.root].copy()
        L = self.n_leaves
        full = np.empty((m, L + len(self.prog)))
        full[:, :L] = V
        for j, (op, kids) in enumerate(self.prog):
            red = np.maximum if op == AND else np.minimum
            full[:, L + j] = red.reduce(full[:, list(kids)], axis=1)
        return full[:, self.root].copy()


def plan_of(K) -> MembershipPlan:
    """Return the compiled violation of ``K`` (built on first use, cached on the set)."""
    plan = K.__dict__.get("_membership_plan")
    if plan is None:
        plan = K.__dict__["_membership_plan"] = MembershipPlan(K)
    return plan
