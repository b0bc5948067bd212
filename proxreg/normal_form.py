"""Rewrite a set tree into its normal form: a union of pieces.

A :class:`Piece` is a convex core (an intersection of convex leaves) plus reverse-convex
constraints ``g_j(y) >= 0`` (outside a ball, ellipsoid or convex quadratic set). Complements of
half-spaces, boxes and polytopes become disjunctions of half-spaces; intersections distribute
over unions. Each piece records which leaves it came from (``label``), so a result can say where
the projection landed.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .errors import NotRepresentableError
from .sets.algebra import Complement, Union
from .sets.base import ConvexSet, Set
from .sets.reverse import ReverseConstraint

__all__ = ["Piece", "normal_form", "MAX_PIECES", "LAZY_PIECES", "MIXED_PIECES"]

MAX_PIECES = 100_000
"""Distributing intersections over unions may multiply pieces; past this count proxreg refuses."""


@dataclass(frozen=True, eq=False)
class Piece:
    """One member of the normal form: ``core ∩ {g_j >= 0 for all j}``.

    Attributes
    ----------
    leaves : tuple of ConvexSet
        The convex core is their intersection (may be empty: the core is then R^n).
    reverse : tuple of ReverseConstraint
        Reverse-convex constraints.
    label : str
        Provenance: the path of each leaf in the original tree.
    disjunctions : tuple of (G, h)
        Unions of half-spaces kept whole (complements of boxes and polytopes, when distributing
        them would multiply pieces): a member satisfies at least one row of each ``G y <= h``.
        The engine branches on them lazily, one face at a time.
    mixed : tuple of (rcs, G, h)
        Holes that are a curved leaf cut by rows (``~(E ∩ P) = ~E ∪ ~row_1 ∪ …``), kept whole
        when distributing them would multiply pieces: a member satisfies ``g >= 0`` of at least
        one reverse constraint in ``rcs`` or at least one row of ``G y <= h``. The engine
        branches on them lazily: one child per row, one per reverse constraint (committed).
    committed : frozenset of int
        The mixed disjunctions whose reverse constraint this piece holds among ``reverse``
        (a piece derived by the engine's branching; they need no branching again).
    """

    leaves: tuple
    reverse: tuple
    label: str
    dim: int
    disjunctions: tuple = ()
    mixed: tuple = ()
    committed: frozenset = frozenset()
    G: np.ndarray = field(init=False, repr=False)
    h: np.ndarray = field(init=False, repr=False)
    A: np.ndarray = field(init=False, repr=False)
    b: np.ndarray = field(init=False, repr=False)
    curved: tuple = field(init=False, repr=False)
    kind: str = field(init=False)

    def __post_init__(self):
        n = self.dim
        Gs, hs, As, bs, curved = [np.zeros((0, n))], [np.zeros(0)], [np.zeros((0, n))], [
            np.zeros(0)], []
        for leaf in self.leaves:
            if leaf.is_polyhedral:
                G, h, A, b = leaf.linear_rows()
                Gs.append(G)
                hs.append(h)
                As.append(A)
                bs.append(b)
            else:
                curved.append(leaf)
        object.__setattr__(self, "G", np.vstack(Gs))
        object.__setattr__(self, "h", np.concatenate(hs))
        object.__setattr__(self, "A", np.vstack(As))
        object.__setattr__(self, "b", np.concatenate(bs))
        object.__setattr__(self, "curved", tuple(curved))
        if self.disjunctions or self.mixed:
            kind = "general"
        elif not self.reverse and len(self.leaves) == 1 and self.leaves[0].has_closed_form:
            kind = "leaf"
        elif not self.leaves and len(self.reverse) == 1 and self.reverse[0].sphere is not None:
            kind = "outside_ball"
        elif not self.reverse and not self.curved:
            kind = "polyhedral"
        elif not self.reverse:
            kind = "convex"
        else:
            kind = "general"
        object.__setattr__(self, "kind", kind)

    @property
    def has_closed_form(self) -> bool:
        """Whether the Euclidean projection onto the piece has a closed form."""
        return self.kind in ("leaf", "outside_ball")

    def project_closed_form(self, P: np.ndarray) -> np.ndarray:
        """Euclidean projection of each row of ``P`` (pieces with ``has_closed_form`` only).

        A single leaf uses its own formula; the outside of a ball ``{‖y - c‖ >= r}`` maps
        ``x`` to ``c + r (x - c)/‖x - c‖`` when ``‖x - c‖ < r`` (``c + r e₁`` at the centre).
        """
        if self.kind == "leaf":
            return self.leaves[0].project_closed_form(P)
        center, radius = self.reverse[0].sphere
        D = P - center
        nd = np.sqrt(np.sum(D * D, axis=1, keepdims=True))
        U = np.where(nd > 0, D / np.where(nd > 0, nd, 1.0), np.eye(P.shape[1])[0])
        return np.where(nd >= radius, P, center + radius * U)

    # -- data the engine reads on every node, computed once ---------------------------------
    @cached_property
    def curved_forms(self) -> tuple:
        """``quadratic_form()`` of each curved leaf (``None`` for leaves without one)."""
        return tuple(leaf.quadratic_form() for leaf in self.curved)

    @cached_property
    def is_halfspace(self) -> bool:
        """Whether the piece is a single half-space (a closed form in any metric)."""
        return (self.kind == "leaf" and self.leaves[0].is_polyhedral
                and self.G.shape[0] == 1 and self.A.shape[0] == 0)

    @cached_property
    def reverse_scales2(self) -> np.ndarray:
        """Squared length scale of each reverse constraint (to compare their violations)."""
        return np.array([rc.scale**2 for rc in self.reverse])

    @cached_property
    def reverse_quadratics(self) -> tuple:
        """The reverse constraints stacked: ``(Qs (k, n, n), qs (k, n), cs (k,))``."""
        n = self.dim
        if not self.reverse:
            return np.zeros((0, n, n)), np.zeros((0, n)), np.zeros(0)
        return (np.array([rc.Q for rc in self.reverse]), np.array([rc.q for rc in self.reverse]),
                np.array([rc.c for rc in self.reverse], dtype=float))

    @cached_property
    def reverse_frames(self) -> tuple:
        """Each reverse constraint's frame ``z = L y + l`` padded with zero rows to ``n``.

        ``(Ls (k, n, n), ls (k, n), as (k, n), c0s (k,))``: ``g_j = ‖z_j‖² + a_jᵀy + c0_j``.
        """
        n, k = self.dim, len(self.reverse)
        Ls, ls = np.zeros((k, n, n)), np.zeros((k, n))
        for j, rc in enumerate(self.reverse):
            r = rc.L.shape[0]
            Ls[j, :r], ls[j, :r] = rc.L, rc.l
        return (Ls, ls, np.array([rc.a for rc in self.reverse]).reshape(k, n),
                np.array([rc.c0 for rc in self.reverse], dtype=float))

    @cached_property
    def reverse_centres(self) -> tuple:
        """``(C, l')`` with ``z_j = L_j (y - C_j) + l'_j``: centred for balls and ellipsoids.

        ``C_j`` is the centre and ``l'_j = 0`` where the constraint has one (evaluated as
        :class:`~proxreg.sets.reverse.ReverseConstraint` does, without cancellation), else
        ``C_j = 0`` and ``l'_j = l_j``.
        """
        n, k = self.dim, len(self.reverse)
        C, lc = np.zeros((k, n)), self.reverse_frames[1].copy()
        for j, rc in enumerate(self.reverse):
            if rc.centre is not None:
                C[j], lc[j] = rc.centre[0], 0.0
        return C, lc

    @cached_property
    def reverse_frame_pinv(self) -> np.ndarray:
        """Pseudo-inverse of each padded frame matrix ``L_j``: ``(k, n, n)``."""
        Ls = self.reverse_frames[0]
        return np.linalg.pinv(Ls) if len(self.reverse) else np.zeros((0, self.dim, self.dim))

    def reverse_z(self, P: np.ndarray) -> np.ndarray:
        """Frame coordinates of every reverse constraint at the rows of ``P``: ``(p, k, n)``."""
        Ls = self.reverse_frames[0]
        C, lc = self.reverse_centres
        return np.einsum("kij,pkj->pki", Ls, P[:, None, :] - C[None]) + lc

    def reverse_values(self, y: np.ndarray) -> np.ndarray:
        """``g_j(y)`` of every reverse constraint at one point (as ``rc.value``, all at once)."""
        _, _, a, c0 = self.reverse_frames
        Z = self.reverse_z(y.reshape(1, -1))[0]
        return np.sum(Z * Z, axis=1) + a @ y + c0

    def reverse_violations(self, P: np.ndarray) -> np.ndarray:
        """``rc.violation`` of every reverse constraint at the rows of ``P``: ``(p, k)``."""
        Ls, _, a, c0 = self.reverse_frames
        Z = self.reverse_z(P)
        g = np.sum(Z * Z, axis=2) + P @ a.T + c0
        grad = 2.0 * np.einsum("pki,kij->pkj", Z, Ls) + a
        nrm = np.sqrt(np.sum(grad * grad, axis=2))
        with np.errstate(divide="ignore", invalid="ignore"):
            v = np.where(nrm > 0, -g / np.where(nrm > 0, nrm, 1.0), -np.sign(g) * np.inf)
        return np.where(g == 0, 0.0, v)

    @cached_property
    def box_cuts(self) -> tuple:
        """Half-spaces of the curved leaves' bounding boxes: valid outer cuts of the core."""
        cuts = []
        n = self.dim
        for leaf in self.curved:
            try:
                lo, hi = leaf.bounding_box()
            except (NotImplementedError, ValueError, ArithmeticError):  # no box: no seed cuts
                continue
            for i in range(n):
                e = np.zeros(n)
                e[i] = 1.0
                if np.isfinite(hi[i]):
                    cuts.append((e, float(hi[i]) + 1e-12 * (1 + abs(hi[i]))))
                if np.isfinite(lo[i]):
                    cuts.append((-e, -float(lo[i]) + 1e-12 * (1 + abs(lo[i]))))
        return tuple(cuts)

    @property
    def is_convex(self) -> bool:
        """Whether the piece has no reverse-convex constraint and no disjunction."""
        return not self.reverse and not self.disjunctions and not self.mixed

    @cached_property
    def _disjunction_norms(self) -> tuple:
        return tuple(np.maximum(np.linalg.norm(G, axis=1), 1e-300)
                     for G, _ in self.disjunctions + tuple((G, h) for _, G, h in self.mixed))

    def alternative_rows(self, d: int) -> tuple:
        """``(G, h)`` of disjunction ``d``: the half-space ones first, then the mixed ones' rows."""
        nd = len(self.disjunctions)
        if d < nd:
            return self.disjunctions[d]
        _, G, h = self.mixed[d - nd]
        return G, h

    def disjunction_violations(self, y: np.ndarray) -> np.ndarray:
        """Violation of each disjunction at one point: the least over its faces (≤ 0 inside).

        The half-space disjunctions first, then the mixed ones (the least over their rows and
        their reverse constraints; ``-inf`` for a committed one, whose constraint is among
        ``reverse``).
        """
        nrms = self._disjunction_norms
        out = [float(np.min((G @ y - h) / nrm)) if G.shape[0] else math.inf
               for (G, h), nrm in zip(self.disjunctions, nrms, strict=False)]
        if self.mixed:
            v = self.mixed_violations(y.reshape(1, -1))[0]
            if self.committed:
                v[list(self.committed)] = -math.inf
            out += v.tolist()
        return np.array(out)

    @cached_property
    def _mixed_stack(self):
        """Return the mixed disjunctions' alternatives stacked.

        Their reverse constraints as one piece (its vectorised violations), the start of each
        disjunction's among them, the rows normalised and the start of each disjunction's rows
        (entries without any get none).
        """
        rcs, rstart, Gs, hs, gstart = [], [], [], [], []
        for r, G, h in self.mixed:
            rstart.append(len(rcs))
            gstart.append(sum(g.shape[0] for g in Gs))
            rcs += list(r)
            nrm = np.maximum(np.linalg.norm(G, axis=1), 1e-300)
            Gs.append(G / nrm[:, None])
            hs.append(h / nrm)
        stack = Piece(leaves=(), reverse=tuple(rcs), label="", dim=self.dim)
        counts_r = np.array([len(r) for r, _, _ in self.mixed])
        counts_g = np.array([G.shape[0] for _, G, _ in self.mixed])
        return (stack, np.array(rstart), counts_r, np.vstack(Gs), np.concatenate(hs),
                np.array(gstart), counts_g)

    def mixed_violations(self, P: np.ndarray) -> np.ndarray:
        """Violation of each mixed disjunction at the rows of ``P``: ``(p, m)`` (≤ 0 inside).

        The least over its alternatives: each row's ``(Gy - h)/‖G_i‖`` and each reverse
        constraint's ``-g/‖∇g‖`` (as :meth:`violation` measures them).
        """
        stack, rstart, cr, G, h, gstart, cg = self._mixed_stack
        out = np.full((P.shape[0], len(self.mixed)), np.inf)
        if G.shape[0]:
            R = P @ G.T - h
            has = cg > 0
            out[:, has] = np.minimum.reduceat(R, gstart[has], axis=1)
        if stack.reverse:
            V = stack.reverse_violations(P)
            has = cr > 0
            out[:, has] = np.minimum(out[:, has], np.minimum.reduceat(V, rstart[has], axis=1))
        return out

    def commit(self, i: int, r: int | None = None, rows=()) -> Piece:
        """Return the piece of the members that hold an alternative of mixed disjunction ``i``.

        Its reverse constraint ``r`` (appended to ``reverse``; ``None``: none) and the
        half-spaces ``rows`` (pairs ``(a, b)`` of ``aᵀy <= b``, added to the leaves). The same
        disjunctions and mixed disjunctions (indices unchanged), ``i`` among ``committed``.
        """
        from .sets.halfspace import Halfspace

        rev = self.reverse if r is None else self.reverse + (self.mixed[i][0][r],)
        leaves = self.leaves + tuple(Halfspace(a, b) for a, b in rows)
        return Piece(leaves=leaves, reverse=rev, label=self.label, dim=self.dim,
                     disjunctions=self.disjunctions, mixed=self.mixed,
                     committed=self.committed | {i})

    def violation(self, P: np.ndarray) -> np.ndarray:
        """Largest constraint violation of each row of ``P`` (≤ 0 inside)."""
        v = np.full(P.shape[0], -np.inf)
        for leaf in self.leaves:
            v = np.maximum(v, leaf.residual(P))
        if self.reverse:
            v = np.maximum(v, self.reverse_violations(P).max(axis=1))
        nrms = self._disjunction_norms
        for (G, h), nrm in zip(self.disjunctions, nrms, strict=False):
            v = np.maximum(v, np.min((P @ G.T - h) / nrm, axis=1))
        if self.mixed:
            v = np.maximum(v, self.mixed_violations(P).max(axis=1))
        return v

    def bounding_box(self):
        """Return a box containing the piece (from its leaves; entries may be infinite)."""
        box = self.__dict__.get("_bbox")
        if box is None:  # leaves are immutable: computed once (a polytope's costs 2n LPs)
            lo, hi = np.full(self.dim, -np.inf), np.full(self.dim, np.inf)
            for leaf in self.leaves:
                a, c = leaf.bounding_box()
                lo, hi = np.maximum(lo, a), np.minimum(hi, c)
            box = self.__dict__["_bbox"] = (lo, hi)
        return box[0].copy(), box[1].copy()

    @cached_property
    def curved_box(self) -> tuple:
        """A box containing the curved leaves (their boxes are closed forms; may be infinite)."""
        lo, hi = np.full(self.dim, -np.inf), np.full(self.dim, np.inf)
        for leaf in self.curved:
            try:
                a, c = leaf.bounding_box()
            except (NotImplementedError, ValueError, ArithmeticError):  # no box: no bound
                continue
            lo, hi = np.maximum(lo, a), np.minimum(hi, c)
        return lo, hi


LAZY_PIECES = 64
"""Above this many pieces, complements of boxes and polytopes stay whole (lazy disjunctions)."""

MIXED_PIECES = 16
"""Above this many pieces of the lazy form, a hole that is a curved leaf cut by rows (its
complement a union of reverse constraints and half-spaces) stays whole too: a mixed
disjunction, branched on lazily (memory linear in the number of leaves)."""


MAX_NESTING = 1000
"""The deepest alternation of unions and intersections the normal form is built for. Its
construction has no recursion; the limit bounds its size: a set that alternates ``d`` times
(``K = (K - B) | C`` in a loop) has about ``d/2`` pieces of up to ``d`` leaves each."""


def _alternations(s: Set) -> int:
    """Return how many times unions and intersections alternate along the deepest branch."""
    from .sets.walk import fold

    def node(c, vals):
        kind = type(c)
        return (max(d + (k is not kind) for d, k in vals), kind)

    return fold(s, lambda c: (0, None), node)[0]  # iterative: any depth


def _count(s: Set) -> float:
    """Count the pieces of the eager normal form of ``s`` (without building them; any depth)."""
    from .sets.walk import fold

    def leaf(c) -> float:
        if isinstance(c, ConvexSet):
            return 1.0
        if isinstance(c, Complement):
            return float(c.part_count())  # without building a polyhedron's half-spaces
        raise NotRepresentableError(f"cannot normalise a {type(c).__name__}")

    def node(c, vals) -> float:
        return float(sum(vals)) if isinstance(c, Union) else float(math.prod(vals))

    return fold(s, leaf, node)


def _count_lazy(s: Set) -> float:
    """Count the pieces of the lazy normal form (every complement one piece; any depth)."""
    from .sets.walk import fold

    def leaf(c) -> float:
        if isinstance(c, (ConvexSet, Complement)):
            return 1.0
        raise NotRepresentableError(f"cannot normalise a {type(c).__name__}")

    def node(c, vals) -> float:
        return float(sum(vals)) if isinstance(c, Union) else float(math.prod(vals))

    return fold(s, leaf, node)


def _atom(t):
    """``(rcs, G, h)`` of a conjunction that is one alternative of a hole, else ``None``.

    One reverse constraint alone, one half-space alone, or one disjunction of half-spaces alone
    (the complement of a ball or ellipsoid, of a half-space, of a polytope).
    """
    leaves, rev, _, dis = t
    if len(leaves) + len(rev) + len(dis) != 1:
        return None
    if rev:
        return rev, None, None
    if dis:
        return (), dis[0][0], dis[0][1]
    leaf = leaves[0]
    if not leaf.is_polyhedral:
        return None
    G, h, A, _ = leaf.linear_rows()
    if A.shape[0] or G.shape[0] != 1:
        return None
    return (), G, h


def _mixed_union(lists, p: str, dim: int):
    """One conjunction holding a union of alternatives as a mixed disjunction, or ``None``.

    A union whose members are each one reverse constraint, one half-space or one disjunction of
    half-spaces, with at least one reverse constraint: the complement of a curved leaf cut by
    rows (``~(E ∩ P) = ~E ∪ ~row_1 ∪ …``).
    """
    items = [t for sub in lists for t in sub]
    if len(items) < 2:
        return None
    atoms = [_atom(t) for t in items]
    if any(a is None for a in atoms) or not any(a[0] for a in atoms):
        return None
    rcs = tuple(rc for a in atoms for rc in a[0])
    Gs = [a[1] for a in atoms if a[1] is not None]
    G = np.vstack(Gs) if Gs else np.zeros((0, dim))
    h = np.concatenate([a[2] for a in atoms if a[2] is not None]) if Gs else np.zeros(0)
    return [((), (), ("~" + p,), ()), (rcs, G, h)]


def _conjunctions(s: Set, path: str, lazy: bool = False, mixed: bool = False):
    """Return a list of ``(leaves, reverses, labels, disjunctions, mixed)`` whose union is ``s``.

    Bottom-up over the tree with an explicit stack (:func:`~.sets.walk.fold`): a union is the
    concatenation of its members' lists, an intersection their product (nested operators of one
    kind give the same pieces in the same order as flattened ones), at any depth. With
    ``mixed``, a union of a hole's alternatives (:func:`_mixed_union`) is one conjunction with a
    mixed disjunction.
    """
    from .sets.walk import fold

    def leaf(c, p):
        if isinstance(c, ConvexSet):
            return [((c,), (), (p,), (), ())]
        if isinstance(c, Complement):
            kind, parts = c.parts
            if kind == "reverse":
                assert isinstance(parts, ReverseConstraint)
                return [((), (parts,), ("~" + p,), (), ())]
            if lazy and len(parts) > 1:
                rows = [hs.linear_rows() for hs in parts]
                G = np.vstack([r[0] for r in rows])
                h = np.concatenate([r[1] for r in rows])
                return [((), (), ("~" + p,), ((G, h),), ())]
            return [((hs,), (), (f"~{p}.face[{i}]",), (), ()) for i, hs in enumerate(parts)]
        raise NotRepresentableError(f"cannot normalise a {type(c).__name__}")

    def node(c, lists, p):
        if isinstance(c, Union):
            if mixed and not any(t[4] for sub in lists for t in sub):
                mu = _mixed_union([[t[:4] for t in sub] for sub in lists], p, s.dim)
                if mu is not None:
                    t, md = mu
                    return [t + ((md,),)]
            return [t for sub in lists for t in sub]
        count = int(np.prod([len(x) for x in lists], dtype=float))
        if count > MAX_PIECES:
            raise NotRepresentableError(
                f"the normal form of this intersection has {count} pieces (> {MAX_PIECES}); "
                "simplify the set"
            )
        out = []
        for combo in itertools.product(*lists):
            leaves = tuple(itertools.chain.from_iterable(t[0] for t in combo))
            rev = tuple(itertools.chain.from_iterable(t[1] for t in combo))
            lab = tuple(itertools.chain.from_iterable(t[2] for t in combo))
            dis = tuple(itertools.chain.from_iterable(t[3] for t in combo))
            mix = tuple(itertools.chain.from_iterable(t[4] for t in combo))
            out.append((leaves, rev, lab, dis, mix))
        return out

    return fold(s, leaf, node, paths=True, root=path)


def normal_form(s: Set) -> tuple[Piece, ...]:
    """Return the normal form of ``s``: a tuple of :class:`Piece` whose union is ``s``.

    Intersections distribute over unions. When that would make more than :data:`LAZY_PIECES`
    pieces, the complements of boxes and polytopes are kept whole as disjunctions of their
    faces, which the engine branches on lazily (memory linear in the number of leaves).
    """
    nest = _alternations(s)
    if nest > MAX_NESTING:
        raise NotRepresentableError(
            f"the set alternates unions and intersections {nest} levels deep (> {MAX_NESTING}, "
            "proxreg.normal_form.MAX_NESTING); its normal form is not built. Sets of balls and "
            "polyhedra in the Euclidean norm are projected without it, at any depth"
        )
    lazy = _count(s) > LAZY_PIECES
    conj = _conjunctions(s, "K", lazy=lazy, mixed=lazy and _count_lazy(s) > MIXED_PIECES)
    if len(conj) > MAX_PIECES:
        raise NotRepresentableError(
            f"the normal form has {len(conj)} pieces (> {MAX_PIECES}); simplify the set"
        )
    return tuple(
        Piece(leaves=lv, reverse=rv, label=" & ".join(lb), dim=s.dim, disjunctions=ds,
              mixed=mx)
        for lv, rv, lb, ds, mx in conj
    )
