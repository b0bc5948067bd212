"""Compile a set tree into arrays: hyperplanes, spheres and a monotone formula over closed atoms.

The domain: any tree of unions, intersections and complements whose leaves are
:class:`~proxreg.Ball`, :class:`~proxreg.Box`, :class:`~proxreg.Halfspace`,
:class:`~proxreg.Polytope`, or quadratic leaves that are exactly a ball (``Q = αI``, ``α > 0``) or
a half-space (``Q = 0``). Each leaf becomes closed *atoms*:

=====================  =================================  ==================================
leaf                   the leaf                           closure of its complement
=====================  =================================  ==================================
half-space ``a·y<=b``  ``a·y <= b``                       ``a·y >= b``
box ``[lo, hi]``       AND of ``y_i<=hi_i``, ``y_i>=lo_i``  OR of ``y_i<=lo_i``, ``y_i>=hi_i``
polytope ``Ay <= b``   AND of its rows                    OR of the reversed rows
ball ``(c, r)``        ``‖y - c‖ <= r``                   ``‖y - c‖ >= r``
=====================  =================================  ==================================

(infinite box bounds give no atom). Unions become OR, intersections AND; nested operators of
the same kind are flattened. A point is in the set exactly when the formula is true, and the
formula is *monotone* in the atoms, so it can be evaluated on signed violations: an atom's value
is its violation in distance units (``<= 0`` when it holds), AND takes the maximum and OR the
minimum. The same bottom-up pass evaluates lower bounds (AND = max, OR = min) in the search.

Every atom has its own boundary (a hyperplane of unit normal, or a sphere), so atoms and
boundaries share one index: hyperplanes first, then spheres, each block in depth-first order of
the tree, so that every subtree owns contiguous index ranges. Memory and set-up time are linear
in the number of atoms.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

__all__ = ["NotInDomain", "Compiled", "Problem", "compile_set"]

LE, GE, IN, OUT = 0, 1, 2, 3
AND, OR = 0, 1
_EVAL_CHUNK = 1 << 19
"""Elements of the value array of one column block in :meth:`Problem.evaluate` (4 MB)."""


class NotInDomain(Exception):
    """The set has a leaf outside this engine's domain (it goes to the general engine)."""


def _quadratic_as_ball_or_halfspace(leaf):
    """``("ball", c, r)``, ``("half", a, b)``, ``("true"|"false",)`` or ``None``."""
    qf = getattr(leaf, "quadratic_form", None)
    form = qf() if qf is not None else None
    if form is None:  # the leaf protocol: no quadratic form (e.g. a CvxpySet)
        return None
    Q, q, c = form
    Q = np.asarray(Q, dtype=float)
    q = np.asarray(q, dtype=float)
    c = float(c)
    d = np.diag(Q)
    if np.count_nonzero(Q - np.diag(d)):
        return None
    if np.all(d == 0):
        nq = float(np.linalg.norm(q))
        if nq == 0:
            return ("true",) if c <= 0 else ("false",)
        return ("half", q / nq, -c / nq)
    if d.min() <= 0 or d.max() != d.min():
        return None
    alpha = float(d[0])
    center = -q / (2.0 * alpha)
    r2 = float(center @ center) - c / alpha
    if r2 < 0:
        return ("false",)
    return ("ball", center, float(np.sqrt(r2)))


def _leaf_expr(leaf, neg: bool, path: str):
    from ..sets.ball import Ball
    from ..sets.box import Box
    from ..sets.halfspace import Halfspace
    from ..sets.polytope import Polytope

    n = leaf.dim
    if isinstance(leaf, Box):
        lo, hi = leaf.lo, leaf.hi
        atoms = []
        if neg:  # the order of Box.complement_parts: lower faces, then upper faces
            j = 0
            for i in range(n):
                if np.isfinite(lo[i]):
                    atoms.append(("atom", LE, _unit(n, i), float(lo[i]), f"~{path}.face[{j}]"))
                    j += 1
            for i in range(n):
                if np.isfinite(hi[i]):
                    atoms.append(("atom", GE, _unit(n, i), float(hi[i]), f"~{path}.face[{j}]"))
                    j += 1
            return ("or", atoms)
        for i in range(n):
            if np.isfinite(hi[i]):
                atoms.append(("atom", LE, _unit(n, i), float(hi[i]), path))
            if np.isfinite(lo[i]):
                atoms.append(("atom", GE, _unit(n, i), float(lo[i]), path))
        return ("and", atoms)
    if isinstance(leaf, Halfspace):
        nrm = float(np.linalg.norm(leaf.a))
        a, b = leaf.a / nrm, leaf.b / nrm
        if neg:
            return ("atom", GE, a, b, f"~{path}.face[0]")
        return ("atom", LE, a, b, path)
    if isinstance(leaf, Polytope):
        A, b = leaf.A, leaf.b
        nr = np.linalg.norm(A, axis=1)
        rows = []
        for i in range(A.shape[0]):
            if neg:
                rows.append(("atom", GE, A[i] / nr[i], b[i] / nr[i], f"~{path}.face[{i}]"))
            else:
                rows.append(("atom", LE, A[i] / nr[i], b[i] / nr[i], path))
        return ("or" if neg else "and", rows)
    if isinstance(leaf, Ball):
        c, r = leaf.center, float(leaf.radius)
        return ("atom", OUT, c, r, "~" + path) if neg else ("atom", IN, c, r, path)
    form = _quadratic_as_ball_or_halfspace(leaf)
    if form is None:
        raise NotInDomain(type(leaf).__name__)
    if form[0] in ("true", "false"):
        truth = (form[0] == "true") != neg
        return ("true",) if truth else ("false",)
    if form[0] == "half":
        _, a, b = form
        return ("atom", GE, a, b, f"~{path}.face[0]") if neg else ("atom", LE, a, b, path)
    _, c, r = form
    return ("atom", OUT, c, r, "~" + path) if neg else ("atom", IN, c, r, path)


_EYE: dict = {}


def _unit(n, i):
    """Return the ``i``-th unit vector of R^n: a read-only row of a cached identity."""
    eye = _EYE.get(n)
    if eye is None:
        eye = np.eye(n)
        eye.setflags(write=False)
        if len(_EYE) < 64:
            _EYE[n] = eye
    return eye[i]


def _expr(s, path: str):
    from ..sets.algebra import Complement, Union
    from ..sets.base import ConvexSet
    from ..sets.walk import fold

    def leaf(c, p):
        if isinstance(c, Complement):
            return _leaf_expr(c.set, True, p)
        if isinstance(c, ConvexSet):
            return _leaf_expr(c, False, p)
        raise NotInDomain(type(c).__name__)

    def node(c, kids, p):
        return ("or" if isinstance(c, Union) else "and", kids)

    return fold(s, leaf, node, paths=True, root=path)  # iterative: any depth


def _simplify(e):
    """Flatten nested operators of one kind and fold constants (iteratively: any depth)."""
    out: list = []
    stack: list = [(e, False)]
    while stack:
        x, done = stack.pop()
        tag = x[0]
        if tag in ("atom", "true", "false"):
            out.append(x)
            continue
        if not done:
            stack.append((x, True))
            stack.extend((k, False) for k in reversed(x[1]))
            continue
        nk = len(x[1])
        absorbing, neutral = ("false", "true") if tag == "and" else ("true", "false")
        if nk == 0:  # an operator without members (a box unbounded in every coordinate)
            out.append((neutral,))
            continue
        simple = out[len(out) - nk:]
        del out[len(out) - nk:]
        # a simplified member of the same kind has no constants left: its list is taken over
        # (it was built here, nothing else holds it), so a chain of any length is linear
        kids = simple[0][1] if simple[0][0] == tag else []
        absorbed = False
        for k in simple[1:] if simple[0][0] == tag else simple:
            if k[0] == tag:
                kids.extend(k[1])
            elif k[0] == absorbing:
                absorbed = True
                break
            elif k[0] != neutral:
                kids.append(k)
        if absorbed:
            out.append((absorbing,))
        elif not kids:
            out.append((neutral,))
        elif len(kids) == 1:
            out.append(kids[0])
        else:
            out.append((tag, kids))
    return out[0]


_DIST_MAX = 32  # members a root split into through ORs with spheres may have at most
_SPLIT_AND = True  # an OR's intersections (boxes, polytopes) become members of their own
_DIST_ATOMS = 4096  # ... and atoms (copies included) at most this many, or twice the tree's


def _has_sphere(e) -> bool:
    """Whether the expression ``e`` has a sphere atom anywhere (iteratively: any depth)."""
    stack = [e]
    while stack:
        x = stack.pop()
        if x[0] == "atom":
            if x[1] in (IN, OUT):
                return True
        elif x[0] in ("and", "or"):
            stack.extend(x[1])
    return False


def _own(e) -> bool:
    """Whether a part of an OR becomes a member of its own when the OR is split.

    A part with a sphere, or an intersection (a box, a polytope, a box minus balls: its
    half-spaces then bound the member's relaxation); single half-spaces stay together.
    """
    return (_SPLIT_AND and e[0] == "and") or _has_sphere(e)


def _n_atoms(e) -> int:
    n, stack = 0, [e]
    while stack:
        x = stack.pop()
        if x[0] == "atom":
            n += 1
        elif x[0] in ("and", "or"):
            stack.extend(x[1])
    return n


def _distribute_root(e):
    """Split the root into a small union through its ORs that hold spheres.

    ``A ∩ (B1 ∪ B2) ∩ (C1 ∪ C2)`` becomes ``∪ (A ∩ Bi ∩ Cj)``, and a member that is again an
    intersection with such an OR among its parts is split the same way (a union at the root is
    already a list of members): the search then visits members in the order of their lower
    bounds and skips those the incumbent beats, and the half-spaces of each member's
    intersection (the box of ``B1`` in ``[-3, 3]^n ∩ (B1 ∪ ...)``) bound its relaxation, instead
    of a search through every active set of the whole tree. Only ORs with a sphere somewhere
    below them are split, into one member per part with a sphere and one for all the others
    together (disjunctions of half-spaces alone, the complement of a box, are branched on
    lazily), and only while the union has at most ``_DIST_MAX`` members and
    ``max(_DIST_ATOMS, 2 × the tree's)`` atoms; the rest of a member stays as it is.
    """
    if e[0] == "and":
        members = [e]
    elif e[0] == "or":
        members = list(e[1])
    else:
        return e
    budget = max(_DIST_ATOMS, 2 * _n_atoms(e))
    sizes = [_n_atoms(m) for m in members]
    total = sum(sizes)
    tried: set = set()
    changed = True
    while changed:
        changed = False
        for pos, m in enumerate(members):
            if m[0] != "and" or id(m) in tried:
                continue
            tried.add(id(m))
            ks = [k for k in m[1] if k[0] == "or" and any(_own(b) for b in k[1])]
            if not ks:
                continue
            rest = [c for c in m[1] if not any(c is k for k in ks)]
            choices = []
            for k in ks:
                flat = [b for b in k[1] if not _own(b)]  # kept together: one member
                parts = [b for b in k[1] if _own(b)]
                if len(flat) == 1:
                    parts.append(flat[0])
                elif flat:
                    parts.append(("or", flat))
                choices.append(parts)
            if len(members) - 1 + math.prod(len(c) for c in choices) > _DIST_MAX:
                continue
            new = []
            for combo in itertools.product(*choices):
                kids = list(rest)
                for b in combo:
                    kids.extend(b[1] if b[0] == "and" else [b])
                new.append(("and", kids) if len(kids) > 1 else kids[0])
            nsz = [_n_atoms(c) for c in new]
            if total + sum(nsz) - sizes[pos] > budget:
                continue
            members[pos:pos + 1] = new
            total += sum(nsz) - sizes[pos]
            sizes[pos:pos + 1] = nsz
            changed = True
            break
    if len(members) == 1:
        return e  # nothing split (a root AND whose sphere ORs would make too many members)
    if e[0] == "or" and len(members) == len(e[1]):
        return e  # a root union none of whose members was split
    return ("or", members)


class Compiled:
    """The arrays of one set tree (see the module docstring).

    Attributes
    ----------
    dim : int
    A, b, lsgn : hyperplanes ``A[h]·y = b[h]`` (unit rows); atom ``h`` is
        ``lsgn[h] * (A[h]·y - b[h]) <= 0`` (``lsgn = +1`` for ``<=``, ``-1`` for ``>=``).
    C, R, ssgn : spheres; atom ``mh + s`` is ``ssgn[s] * (‖y - C[s]‖ - R[s]) <= 0``.
    paths : the leaf path (in the normal form's label syntax) of every atom.
    op, kids : internal nodes in post-order, ``kids[i]`` are value indices (atoms first).
    ranges : per internal node ``(h0, h1, s0, s1, i0)``: its subtree's hyperplanes, spheres and
        first internal node (the node itself is the last one of its subtree).
    root : the value index of the root, or ``"true"`` / ``"false"`` for a constant set.
    distributed : whether a root intersection was distributed over its unions
        (:func:`_distribute_root`); the root's members are then products of members.
    """

    def __init__(self, K):
        e0 = _simplify(_expr(K, "K"))
        e = _distribute_root(e0)
        self.distributed = e is not e0  # the root's members are not the set's own members
        self.dim = n = K.dim
        lin, sph = [], []
        self.op: list[int] = []
        kids_raw: list[list] = []
        ranges: list[tuple] = []

        def walk(e):  # depth-first, left to right, with an explicit stack (any depth)
            res: list = []
            stack: list = [(e, None)]
            while stack:
                x, entry = stack.pop()
                tag = x[0]
                if tag == "atom":
                    if x[1] in (LE, GE):
                        lin.append(x)
                        res.append(("h", len(lin) - 1))
                    else:
                        sph.append(x)
                        res.append(("s", len(sph) - 1))
                    continue
                if entry is None:
                    stack.append((x, (len(lin), len(sph), len(self.op))))
                    stack.extend((k, None) for k in reversed(x[1]))
                    continue
                h0, s0, i0 = entry
                nk = len(x[1])
                refs = res[len(res) - nk:]
                del res[len(res) - nk:]
                self.op.append(AND if tag == "and" else OR)
                kids_raw.append(refs)
                ranges.append((h0, len(lin), s0, len(sph), i0))
                res.append(("n", len(self.op) - 1))
            return res[0]

        if e[0] in ("true", "false"):
            self.root = e[0]
            top = None
        else:
            top = walk(e)
        mh, ms = len(lin), len(sph)
        self.mh, self.ms, self.n_atoms = mh, ms, mh + ms
        self.A = np.array([x[2] for x in lin], dtype=float).reshape(mh, n)
        self.b = np.array([x[3] for x in lin], dtype=float)
        self.lsgn = np.array([1.0 if x[1] == LE else -1.0 for x in lin])
        self.C = np.array([x[2] for x in sph], dtype=float).reshape(ms, n)
        self.R = np.array([x[3] for x in sph], dtype=float)
        self.ssgn = np.array([1.0 if x[1] == IN else -1.0 for x in sph])
        self.paths = [x[4] for x in lin] + [x[4] for x in sph]

        def vidx(ref):
            t, i = ref
            return i if t == "h" else (mh + i if t == "s" else mh + ms + i)

        self.kids = [[vidx(r) for r in refs] for refs in kids_raw]
        self.ranges = ranges
        if top is not None:
            self.root = vidx(top)
        self._problems: dict = {}

    _STRUCTURE = ("distributed", "dim", "op", "kids", "ranges", "root", "mh", "ms", "n_atoms",
                  "A", "lsgn", "ssgn", "paths")
    """What :meth:`mapped` shares: everything but the offsets and spheres (and no caches)."""

    def mapped(self, o: np.ndarray, s: float) -> Compiled:
        """Return the compiled tree of ``(K - o)/s`` (``s > 0``), from this one's arrays.

        The same formula and atoms (a hyperplane keeps its unit normal): ``b' = (b - A·o)/s``,
        ``C' = (C - o)/s``, ``R' = R/s``; the structure is shared (it is never modified), the
        problems and their caches are not. Linear in the atoms, and no Python work per atom:
        a frame reuses the tree compiled in the user's coordinates instead of compiling its
        rewritten set again (and the other way round, with ``(-o/s, 1/s)``).
        """
        new = object.__new__(Compiled)
        d = new.__dict__
        for k in self._STRUCTURE:
            d[k] = self.__dict__[k]
        d["b"] = (self.b - self.A @ o) / s if np.any(o) else self.b / s
        d["C"] = (self.C - o) / s
        d["R"] = self.R / s
        d["_problems"] = {}
        return new

    @property
    def constant(self):
        """``"true"`` (the whole space), ``"false"`` (empty) or ``None``."""
        return self.root if isinstance(self.root, str) else None

    def problem(self, ref: int | None = None) -> Problem:
        """Return the sub-problem rooted at value index ``ref`` (default: the root), cached."""
        ref = self.root if ref is None else ref
        pb = self._problems.get(ref)
        if pb is None:
            pb = self._problems[ref] = Problem(self, ref)
        return pb


class Problem:
    """A subtree of a :class:`Compiled` tree with its own local arrays and formula levels.

    Local value indices: the subtree's hyperplane atoms, then its sphere atoms, then its internal
    nodes in post-order.
    """

    def __init__(self, cp: Compiled, ref: int):
        n = cp.dim
        mh, na = cp.mh, cp.n_atoms
        self.dim = n
        if ref < mh:
            h0, h1, s0, s1, i0, i1 = ref, ref + 1, 0, 0, 0, 0
        elif ref < na:
            h0, h1, s0, s1, i0, i1 = 0, 0, ref - mh, ref - mh + 1, 0, 0
        else:
            i1 = ref - na + 1
            h0, h1, s0, s1, i0 = cp.ranges[i1 - 1]
        self.A = cp.A[h0:h1]
        self.b = cp.b[h0:h1]
        self.lsgn = cp.lsgn[h0:h1]
        self.C = cp.C[s0:s1]
        self.R = cp.R[s0:s1]
        self.ssgn = cp.ssgn[s0:s1]
        self.mh, self.ms = h1 - h0, s1 - s0
        self.n_atoms = self.mh + self.ms
        self.paths = cp.paths[h0:h1] + cp.paths[mh + s0:mh + s1]
        nl = self.n_atoms

        def local(v):
            if v < mh:
                return v - h0
            if v < na:
                return self.mh + v - mh - s0
            return nl + v - na - i0

        self.n_nodes = i1 - i0
        ops = cp.op[i0:i1]
        kids = [[local(v) for v in cp.kids[i]] for i in range(i0, i1)]
        self.root = local(ref)
        self.ops, self.kids = ops, kids  # per internal node (local index minus n_atoms)
        # formula levels: every node after all of its children
        height = np.zeros(nl + self.n_nodes, dtype=int)
        for j, ks in enumerate(kids):
            height[nl + j] = 1 + max(height[k] for k in ks)
        self.levels = []
        groups: dict = {}
        for j in range(self.n_nodes):
            groups.setdefault((int(height[nl + j]), ops[j]), []).append(j)
        for hgt in range(1, int(height.max(initial=0)) + 1):
            for op in (AND, OR):
                tg = groups.get((hgt, op))
                if not tg:
                    continue
                idx = np.concatenate([np.asarray(kids[j], dtype=np.intp) for j in tg])
                starts = np.cumsum([0] + [len(kids[j]) for j in tg[:-1]]).astype(np.intp)
                self.levels.append((op, nl + np.asarray(tg, dtype=np.intp), idx, starts))
        # the atoms every member must satisfy: the root itself or the root AND's atom children
        if self.root < nl:
            mand = [self.root]
        elif ops[-1] == AND:
            mand = [k for k in kids[-1] if k < nl]
        else:
            mand = []
        self.is_or = self.root >= nl and ops[-1] == OR
        self.members = kids[-1] if self.is_or else []
        self.member_refs = [self._global(cp, v, h0, s0, i0) for v in self.members]
        mand = np.asarray(mand, dtype=np.intp)
        self.mand_lin = mand[mand < self.mh]
        self.mand_sph = mand[mand >= self.mh] - self.mh
        self.G = self.lsgn[self.mand_lin, None] * self.A[self.mand_lin]
        self.h = self.lsgn[self.mand_lin] * self.b[self.mand_lin]
        self._hull_and_usable()
        # canonical order of boundaries: the others in index order, then the mandatory hyperplanes
        rank = np.arange(nl)
        ml = np.zeros(nl, dtype=bool)
        ml[self.mand_lin] = True
        self.mand_mask = ml
        rank[ml] = nl + np.arange(int(ml.sum()))
        self.rank = rank
        # axis-aligned mandatory rows: the root relaxation is then a clip
        G = self.G
        self.box_only = bool(G.shape[0]) and bool(np.all(np.count_nonzero(G, axis=1) == 1))

    def _global(self, cp, v, h0, s0, i0):
        mh, nl = self.mh, self.n_atoms
        if v < mh:
            return v + h0
        if v < nl:
            return cp.mh + s0 + v - mh
        return cp.n_atoms + i0 + v - nl

    def _hull_and_usable(self):
        """Box hull of the mandatory part; boundaries that cannot meet it are never active."""
        n = self.dim
        lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
        G, h = self.G, self.h
        for r in range(G.shape[0]):
            nz = np.flatnonzero(G[r])
            if nz.size == 1:
                i = nz[0]
                v = h[r] / G[r, i]
                if G[r, i] > 0:
                    hi[i] = min(hi[i], v)
                else:
                    lo[i] = max(lo[i], v)
        for s in self.mand_sph:
            if self.ssgn[s] > 0:
                lo = np.maximum(lo, self.C[s] - self.R[s])
                hi = np.minimum(hi, self.C[s] + self.R[s])
        pad = 1e-9 * (1.0 + np.maximum(np.abs(np.where(np.isfinite(lo), lo, 0)),
                                       np.abs(np.where(np.isfinite(hi), hi, 0))))
        lo, hi = lo - pad, hi + pad
        self.hull = (lo, hi)
        self.hull_empty = bool(np.any(lo > hi))
        usable = np.ones(self.n_atoms, dtype=bool)
        if np.isfinite(lo).any() or np.isfinite(hi).any():
            amin, amax = _row_ranges(self.A, lo, hi)
            tol = 1e-9 * (1.0 + np.abs(self.b))
            usable[:self.mh] = (amin <= self.b + tol) & (amax >= self.b - tol)
            C, R = self.C, self.R
            near = np.clip(C, lo, hi) - C
            dmin = np.sqrt(np.sum(near * near, axis=1))
            far = np.maximum(np.abs(C - lo), np.abs(hi - C))
            dmax = np.sqrt(np.sum(far * far, axis=1))
            tol = 1e-9 * (1.0 + R)
            usable[self.mh:] = (dmin <= R + tol) & (dmax >= R - tol)
        self.usable = usable

    # -- evaluation -------------------------------------------------------------------------
    def evaluate(self, vals: np.ndarray, all_nodes: bool = False):
        """Evaluate the formula bottom-up on atom values: AND = max, OR = min.

        ``vals`` has shape ``(n_atoms,)`` or ``(n_atoms, m)``. Returns the root's value (or every
        value when ``all_nodes``).
        """
        nl = self.n_atoms
        if not self.levels:
            return vals if all_nodes else vals[self.root]
        if vals.ndim == 2 and not all_nodes:
            m = vals.shape[1]
            step = max(1, _EVAL_CHUNK // (nl + self.n_nodes))
            if m > step:  # column blocks: temporaries of a block, not of every column
                out = np.empty(m)
                for k in range(0, m, step):
                    out[k:k + step] = self.evaluate(vals[:, k:k + step])
                return out
        V = np.empty((nl + self.n_nodes,) + vals.shape[1:])
        V[:nl] = vals
        for op, tg, idx, starts in self.levels:
            red = np.maximum if op == AND else np.minimum
            V[tg] = red.reduceat(V[idx], starts, axis=0)
        return V if all_nodes else V[self.root]

    def violations(self, Y: np.ndarray, xc: np.ndarray | None = None) -> np.ndarray:
        """Atom violations at the rows of ``Y`` (shape ``(n_atoms, m)``), in distance units.

        With ``xc`` given, ``Y`` is in coordinates centred at ``xc`` and the centred data
        ``(bc, Cc)`` of :meth:`centred` is used.
        """
        if xc is None:
            b, C = self.b, self.C
        else:
            b, C = xc
        m = Y.shape[0]
        out = np.empty((self.n_atoms, m))
        if self.mh:
            out[:self.mh] = self.lsgn[:, None] * (self.A @ Y.T - b[:, None])
        if self.ms:
            step = max(1, 2_000_000 // (self.ms * self.dim))
            for k in range(0, m, step):
                D = C[:, None, :] - Y[None, k:k + step, :]
                out[self.mh:, k:k + step] = self.ssgn[:, None] * (
                    np.sqrt(np.sum(D * D, axis=2)) - self.R[:, None])
        return out

    def violation(self, Y: np.ndarray) -> np.ndarray:
        """Return the formula violation of each row of ``Y`` (original coordinates)."""
        return self.evaluate(self.violations(Y))


def _row_ranges(A: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Return ``(min, max)`` of ``A[r]·y`` over the box ``[lo, hi]`` for every row (``inf·0 = 0``).

    ``A·mid ∓ |A|·half`` over the finite coordinates (two products, one temporary of ``A``'s
    size: linear in the rows), plus the unbounded coordinates' infinite contributions from the
    signs of their columns only.
    """
    fin = np.isfinite(lo) & np.isfinite(hi)
    if fin.all():
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        c, w = A @ mid, np.abs(A) @ half
        return c - w, c + w
    F = np.flatnonzero(fin)
    Af = A[:, F]
    mid, half = 0.5 * (lo[F] + hi[F]), 0.5 * (hi[F] - lo[F])
    c, w = Af @ mid, np.abs(Af) @ half
    amin, amax = c - w, c + w
    for j in np.flatnonzero(~fin):  # a coordinate with an infinite bound: its column's signs
        a = A[:, j]
        pos, neg = a > 0, a < 0
        # a_j·y_j over [lo_j, hi_j]: [a·lo, a·hi] for a > 0, [a·hi, a·lo] for a < 0, 0 for a = 0
        with np.errstate(invalid="ignore"):
            tlo = np.where(pos, a * lo[j], np.where(neg, a * hi[j], 0.0))
            thi = np.where(pos, a * hi[j], np.where(neg, a * lo[j], 0.0))
        amin, amax = amin + tlo, amax + thi
    return amin, amax


def compile_set(K) -> Compiled | None:
    """Compile ``K`` (cached on the set); ``None`` when a leaf is outside the domain.

    A set whose frame (``proxreg._frame.frame_of``) already holds a compiled tree gets that
    tree mapped back to the user's coordinates (:meth:`Compiled.mapped`) instead of a second
    compilation; ``frame_of`` does the converse.
    """
    d = K.__dict__
    if "_active_compiled" in d:
        return d["_active_compiled"]
    fr = d.get("_frame_cache")
    if fr is not None and "_active_compiled" in fr.K.__dict__:
        cpf = fr.K.__dict__["_active_compiled"]
        cp = None if cpf is None else cpf.mapped(-fr.o / fr.s, 1.0 / fr.s)
    else:
        try:
            cp = Compiled(K)
        except NotInDomain:
            cp = None
    d["_active_compiled"] = cp
    return cp
