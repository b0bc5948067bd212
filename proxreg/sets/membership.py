"""The violation of a set tree, compiled once per set: leaves stacked by kind, a flat formula.

A tree's violation is its leaves' violations combined bottom-up, intersection = maximum and
union = minimum (a complement negates its leaf). Walking the tree on every call costs more than
the arithmetic on small sets, so :func:`plan_of` compiles it once (cached on the set, which is
immutable):

- leaves of one kind are stacked and evaluated together: boxes (``max(lo - y, y - hi)``),
  half-spaces and polytopes (``(a·y - b)/‖a‖``, one matrix product for all their rows), balls
  (``‖y - c‖ - r``), ellipsoids (the shorter of the radial and the gradient move onto the
  boundary, with each leaf's constants); any other leaf evaluates itself
  (:meth:`Set._violation`);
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
STACK_ELLIPSOIDS = 8
"""From this many ellipsoid leaves (of one sign) on, they are evaluated as one stacked group."""
_CHUNK = 1 << 20
"""Elements of the largest ``(rows, leaves, n)`` temporary of a batch evaluation."""

_max_reduce = np.maximum.reduce
_min_reduce = np.minimum.reduce
_add_reduce = np.add.reduce


def _chunks(m: int, per_row: int):
    step = max(1, _CHUNK // max(per_row, 1))
    return range(0, m, step), step


class _Boxes:
    """Stacked boxes: ``max_i max(lo_i - y_i, y_i - hi_i)`` per box (:meth:`Box._violation`).

    Complemented (``neg``): ``min_i min(y_i - lo_i, hi_i - y_i)``, the same numbers negated.
    """

    __slots__ = ("lo", "hi", "k", "neg")

    def __init__(self, leaves, neg):
        self.lo = np.array([b.lo for b in leaves])
        self.hi = np.array([b.hi for b in leaves])
        self.k, self.neg = len(leaves), neg

    def one(self, P):
        if self.neg:
            return _min_reduce(np.minimum(P - self.lo, self.hi - P), axis=1).tolist()
        return _max_reduce(np.maximum(self.lo - P, P - self.hi), axis=1).tolist()

    def batch(self, P):
        m, n = P.shape
        out = np.empty((m, self.k))
        rng, step = _chunks(m, self.k * n)
        for s in rng:
            Q = P[s:s + step, None, :]
            if self.neg:
                out[s:s + step] = _min_reduce(np.minimum(Q - self.lo, self.hi - Q), axis=2)
            else:
                out[s:s + step] = _max_reduce(np.maximum(self.lo - Q, Q - self.hi), axis=2)
        return out


class _Linear:
    """Half-spaces and polytopes: ``max over rows (a·y - b)/‖a‖`` per leaf, one product.

    Complemented: ``min over rows (b - a·y)/‖a‖``.
    """

    __slots__ = ("AT", "b", "nrm", "starts", "k", "neg", "a1")

    def __init__(self, leaves, neg):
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
        self.k, self.neg = len(leaves), neg
        self.starts = None if r == self.k else np.array(starts, dtype=np.intp)

    def batch(self, P):
        R = ((self.b - P @ self.AT) if self.neg else (P @ self.AT - self.b)) / self.nrm
        if self.starts is not None:
            R = (np.minimum if self.neg else np.maximum).reduceat(R, self.starts, axis=1)
        return R

    def one(self, P):
        return self.batch(P)[0].tolist()


class _Balls:
    """Stacked balls: ``‖y - c‖ - r`` (:meth:`Ball._violation`); complemented ``r - ‖y - c‖``."""

    __slots__ = ("C", "r", "k", "neg")

    def __init__(self, leaves, neg):
        self.C = np.array([b.center for b in leaves])
        self.r = np.array([b.radius for b in leaves])
        self.k, self.neg = len(leaves), neg

    def one(self, P):
        D = P - self.C
        d = np.sqrt(_add_reduce(D * D, axis=1))
        return (self.r - d if self.neg else d - self.r).tolist()

    def batch(self, P):
        m, n = P.shape
        out = np.empty((m, self.k))
        rng, step = _chunks(m, self.k * n)
        for s in rng:
            D = P[s:s + step, None, :] - self.C
            d = np.sqrt(_add_reduce(D * D, axis=2))
            out[s:s + step] = self.r - d if self.neg else d - self.r
        return out


class _Ellipsoids:
    """Stacked ellipsoids: :meth:`Ellipsoid._violation` of every leaf at once, its arithmetic.

    ``d = y - c``, ``Pd`` (one ``einsum``), ``dᵀPd``, ``‖d‖²`` and ``‖Pd‖²`` (sums over the last
    axis), then the leaf's shorter of the radial and the gradient move elementwise with each
    leaf's constants; a row a leaf would evaluate nearly exactly (its ``dᵀPd`` may round by
    more than its resolution) is handed to that leaf. Complemented: negated.
    """

    __slots__ = ("leaves", "C", "P", "trust", "kappa", "wtop", "swmin", "k", "neg", "tight")

    def __init__(self, leaves, neg):
        from .ellipsoid import tight_rows

        self.tight = tight_rows
        self.leaves = tuple(leaves)
        self.C = np.array([e.center for e in leaves])
        self.P = np.array([e.shape for e in leaves])
        self.trust = np.array([e._dd_trust for e in leaves])
        self.kappa = np.array([e._kappa for e in leaves])
        self.wtop = np.array([e._w_top for e in leaves])
        self.swmin = np.array([e._sqrt_w_min for e in leaves])
        self.k, self.neg = len(leaves), neg

    def _values(self, Y):
        """Violations of the rows of ``Y`` (``(m, n)``), shape ``(m, k)``."""
        D = Y[:, None, :] - self.C
        Pd = np.einsum("mki,kij->mkj", D, self.P)
        r2 = _add_reduce(D * Pd, axis=-1)
        dd = _add_reduce(D * D, axis=-1)
        gn2 = _add_reduce(Pd * Pd, axis=-1)
        v, bad = self.tight(r2, dd, gn2, self.trust, self.kappa, self.wtop, self.swmin)
        if bad.any():
            for i, j in zip(*np.nonzero(bad), strict=True):
                v[i, j] = self.leaves[j]._violation_accurate(Y[i])
        return -v if self.neg else v

    def one(self, P):
        return self._values(P)[0].tolist()

    def batch(self, P):
        m, n = P.shape
        out = np.empty((m, self.k))
        rng, step = _chunks(m, self.k * n)
        for s in rng:
            out[s:s + step] = self._values(P[s:s + step])
        return out


class _Each:
    """Leaves that evaluate themselves, one column each (``leaf._violation``).

    Complemented: negated.
    """

    __slots__ = ("leaves", "ones", "k", "neg")

    def __init__(self, leaves, neg):
        from .quadratic import QuadraticLeaf

        self.leaves = tuple(leaves)
        self.ones = tuple(leaf._quadratic_violation1 if isinstance(leaf, QuadraticLeaf)
                          and type(leaf)._violation is QuadraticLeaf._violation
                          else leaf._violation1 for leaf in leaves)
        self.k, self.neg = len(leaves), neg

    def one(self, P):
        if self.neg:
            return [-f(P) for f in self.ones]
        return [f(P) for f in self.ones]

    def batch(self, P):
        out = np.empty((P.shape[0], self.k))
        for j, leaf in enumerate(self.leaves):
            out[:, j] = leaf._violation(P)
        return -out if self.neg else out


def _kind(leaf) -> str:
    from .ball import Ball
    from .box import Box
    from .ellipsoid import Ellipsoid
    from .halfspace import Halfspace
    from .polytope import Polytope

    t = type(leaf)  # exact types: a subclass may evaluate itself differently
    if t is Box:
        return "box"
    if t is Halfspace or t is Polytope:
        return "lin"
    if t is Ball:
        return "ball"
    if t is Ellipsoid:
        return "ell"
    return "each"


_GROUPS = {"box": _Boxes, "lin": _Linear, "ball": _Balls, "ell": _Ellipsoids, "each": _Each}


class MembershipPlan:
    """The compiled violation of one set tree (build it with :func:`plan_of`).

    Attributes
    ----------
    n_leaves : int
        Leaves of the tree (a complement counts as its leaf).
    """

    __slots__ = ("groups", "ones", "prog", "root_op", "n_leaves", "root")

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
        by_kind: dict[tuple, list[int]] = {}
        for i, (leaf, sg) in enumerate(leaves):  # a group: one kind, all or none complemented
            by_kind.setdefault((_kind(leaf), sg < 0), []).append(i)
        slot = [0] * len(leaves)
        groups = []
        pos = 0
        for (kind, neg), idx in by_kind.items():
            if kind == "ell" and len(idx) < STACK_ELLIPSOIDS:
                kind = "each"  # a few: each leaf's one-row path in floats is cheaper
            groups.append(_GROUPS[kind]([leaves[i][0] for i in idx], neg))
            for i in idx:
                slot[i] = pos
                pos += 1
        L = len(leaves)
        self.n_leaves = L
        self.groups = tuple(groups)
        self.ones = tuple(g.one for g in groups)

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
        ones = self.ones
        vals = ones[0](P)
        for f in ones[1:]:
            vals += f(P)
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
        return gs[0].batch(P) if len(gs) == 1 else np.concatenate([g.batch(P) for g in gs],
                                                                  axis=1)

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
