r"""Exact projection onto sets of balls and polyhedra: best-first search over active sets.

The domain is :mod:`.tree`'s (unions, intersections and complements of balls, boxes, half-spaces
and polytopes), in the Euclidean metric, or in a metric ``G`` when every leaf is polyhedral (the
change of variables ``z = R y`` with ``G = RᵀR`` makes it Euclidean). Everything runs in
coordinates centred at the point ``x`` (``x`` is the origin).

Why an active-set search is exact
---------------------------------
Let ``y*`` be a projection of ``x`` onto ``K`` and ``A`` the atoms whose boundary (hyperplane or
sphere) contains ``y*``. On ``M(A)``, the intersection of those boundaries, every atom keeps its
truth value near ``y*`` (active atoms stay on their boundary, where both a closed atom and the
closure of its complement hold; inactive atoms keep their strict sign), so ``M(A) ⊂ K`` near
``y*`` and ``y*`` is a local minimiser of ``‖y - x‖`` on ``M(A)``. ``M(A)`` is an affine
subspace ``L`` or a sphere inside one (two spheres meet in their radical hyperplane). On a sphere
``‖y - x‖²`` is an affine function of ``y``, whose only local minimiser is the global one, so
``y*`` is *the* nearest point of ``M(A)`` (unless every point of the sphere is equally far: then
``x``'s projection onto ``L`` is its centre). The nearest point of ``M(S)`` has a closed form:
with ``p`` the projection of ``x`` onto ``L`` and ``(q, ρ)`` the sphere,
``dist² = ‖x - p‖² + (‖p - q‖ - ρ)²``. Adding a boundary to ``S`` shrinks ``M(S)``, so that
distance is a lower bound for every superset: a best-first search over the sets ``S`` (each
generated once, children adding boundaries of larger rank) meets ``y*`` and can stop at the first
feasible nearest point whose distance no open node's bound undercuts.

Two strengthenings keep the search small:

* the atoms that every point of ``K`` satisfies (the root's AND-level half-spaces: the box of an
  obstacle field, the polytope of a piece) form a polyhedron ``P``; an affine node's relaxation is
  ``min ‖y - x‖`` over ``L ∩ P`` -- closed form when ``x``'s projection onto ``L`` is in ``P``
  or one row is violated, else a QP whose lower bound is the dual function evaluated by proxreg at
  the backend's multipliers (weak duality, never the backend's objective). The boundaries of ``P``
  then never enter an affine node (a box corner in 20-D is one QP, not 2^20 nodes);
* the *formula bound*: if the relaxation's exact minimiser ``y`` violates an atom ``α``, every
  point of the relaxation satisfying ``α`` is at least ``dist(x, M(S ∪ {∂α}))`` away (on a sphere
  the feasible part of an atom is a cap, whose nearest point is on its rim; on a convex
  relaxation the constraint must be active, and a single removed ball must be too). Combining
  those atom bounds through the formula (AND = max, OR = min) bounds the node's whole subtree.

Two more make sphere nodes cheap:

* the *convex relaxation of a sphere node* (:meth:`_Search._sphere_relax`): on the sphere every
  mandatory atom is a half-space (a ball through its radical hyperplane), the squared distance is
  affine, and relaxing the sphere to its ball gives a problem whose Lagrangian dual is closed form
  at any multipliers -- evaluated by proxreg, at multipliers taken from projections onto the
  polyhedron. It bounds the node's whole subtree, proves it empty (the sphere misses the
  polyhedron), or attains its minimum on the sphere (then the node is closed by that point);
* *batched subtrees* (:meth:`_Search._subtree`): below a few dimensions every descendant of a
  sphere node is the sphere cut by a flat of radical hyperplanes, so whole levels of nodes (their
  nearest points, membership tests, formula bounds and children) are computed in single array
  passes, and the rows of a level wait in the same heap as every other node, behind their
  smallest bound, so the order stays best-first.

Two kinds of member are not searched over active sets at all: a box minus axis-aligned boxes is
solved by a dynamic programme over the coordinates (:func:`_boxdp_solve`), and a box minus
axis-aligned boxes *and* balls (or minus more boxes than one programme takes) by a branch and
bound over axis-aligned boxes (:func:`_run_mixed`) whose nodes are bounded by that programme and
by the active-set search over the node's box minus the balls alone.

A member whose search runs long is presolved once (:class:`_Presolve`): its disjuncts that miss
the polyhedron of the half-space atoms above them are dropped, and a member whose root
polyhedron is empty is not searched, each only with a certificate evaluated by proxreg.

Only boundaries that come within the incumbent's distance of ``x`` and meet the box hull of
``P`` are ever looked at; a union at the root is split into its members, visited in the order of
a vectorised lower bound and skipped once that bound reaches the incumbent. A backend failure
never prunes: the node's subtree is then searched without the QP (plain active sets, complete by
the argument above).
"""

from __future__ import annotations

import heapq
import math
import time

import numpy as np

from ..result import ProjectionResult, Status
from .tree import Problem

__all__ = ["solve", "solve_far_balls", "Stats"]

AFFINE, SPHERE, POINTS = 0, 1, 2
_EPS_CF = 1e-9   # relative accuracy of closed-form candidates when deciding "violated"
_EPS_QP = 1e-7   # ... and of QP candidates
_BLOCK = 32      # children screened together
_BATCH_DIM = 64  # sphere nodes in affine hulls of at most this dimension: batched subtrees
_SOCP_DIM = 4    # sphere nodes of larger affine hulls get the convex relaxation first
_CHUNK = 4096    # (rows × boundaries) per array pass of the batched subtree search
_MIN_ROWS = 48   # rows of a batched level processed together at least
_DISJ_MIN = 2    # polyhedral formulas with this many ORs violated at x: disjunctive branching
_DISJ_NODES = 400  # ... and at most this many internal nodes (each node walks the formula)
_BALL_ROUNDS = 30  # QP rounds per node of the disjunctive search with mandatory balls
_POOL = 200      # tangent half-spaces of mandatory balls kept (the most recent)
_PLAIN_BUDGET = 16  # nodes of the active-set search on a polyhedral formula before switching
_MIXED_ON = True  # boxes minus axis-aligned boxes and balls: branching on the boxes (_run_mixed)
_PLANE_ON = True  # 2-D members of those: their candidate points enumerated (_run_plane)
_EMPTY = "empty"  # a relaxation proved empty by a checked certificate


class Stats:
    """Counters of one projection (reported in ``ProjectionResult.stats``)."""

    __slots__ = ("nodes", "qp_solves", "qp_time", "closed_forms", "members", "pruned_members",
                 "unknown_nodes", "t0")

    def __init__(self):
        self.nodes = self.qp_solves = self.closed_forms = 0
        self.members = self.pruned_members = self.unknown_nodes = 0
        self.qp_time = 0.0
        self.t0 = time.perf_counter()

    def as_dict(self, total: float) -> dict:
        """Return the counters, with the microseconds per node split into QP and the rest."""
        n = max(self.nodes, 1)
        return {"engine": "active-set", "nodes": self.nodes, "qp_solves": self.qp_solves,
                "qp_time": self.qp_time, "total_time": total,
                "us_per_node_qp": 1e6 * self.qp_time / n,
                "us_per_node_other": 1e6 * (total - self.qp_time) / n,
                "members_searched": self.members, "members_skipped": self.pruned_members,
                "unknown_nodes": self.unknown_nodes}


class _Node:
    __slots__ = ("S", "last", "N", "p", "q", "rho", "kind", "pts", "bound", "stage", "y",
                 "pure", "saved", "eps", "cvx")

    def __init__(self, S, last, N, p, kind, bound, q=None, rho=0.0, pts=None, pure=False):
        self.S, self.last, self.N, self.p, self.kind, self.bound = S, last, N, p, kind, bound
        self.q, self.rho, self.pts, self.pure = q, rho, pts, pure
        self.stage = 0
        self.y = None
        self.saved = None
        self.eps = _EPS_CF
        self.cvx = False  # the convex relaxation of a sphere node was evaluated


class _Stop(Exception):
    def __init__(self, status):
        self.status = status


class _Shared:
    """What the member searches share: the incumbent, the bound ledger, counters and limits."""

    def __init__(self, opts, n):
        self.opts = opts
        self.U = math.inf
        self.y = None            # centred incumbent
        self.ymember = -1
        self.floor = math.inf    # bounds of subtrees left unresolved
        self.pruned = math.inf   # smallest bound pruned within the gap
        self.stats = Stats()
        self.deadline = (None if opts.time_limit is None
                         else self.stats.t0 + opts.time_limit)
        self.seq = 0
        self.n = n
        self.open_lb = math.inf  # open nodes when a limit stopped the search
        self.yabs = None         # (incumbent, its exact uncentred point) of the box DP
        self.pre_budget = None   # a node count after which a member is presolved
        self.pre_hook = None     # ... by this (True: the member changed, search it again)

    def offer_exact(self, y, x, lb, member):
        """Record a node's nearest point ``y`` in the member, found with bound ``lb``.

        ``y`` is kept exactly as computed (the box programme's point lies on the faces).
        """
        dv = y - x
        d = float(np.sqrt(np.sum(dv * dv)))
        self.pruned = min(self.pruned, lb)
        if d < self.U:
            self.U, self.y, self.ymember = d, dv, member
            self.yabs = (self.y, y)

    def offer_point(self, y, x, member):
        """Offer a member point ``y`` (uncentred, exact) as the incumbent; no node is closed."""
        dv = y - x
        d = float(np.sqrt(np.sum(dv * dv)))
        if d < self.U:
            self.U, self.y, self.ymember = d, dv, member
            self.yabs = (self.y, y)

    def gap(self, U):
        return max(self.opts.abs_gap, self.opts.rel_gap * U) if math.isfinite(U) else 0.0

    def cut(self):
        """Nodes with a bound at or above this cannot improve the incumbent by more than the gap."""
        U = self.U
        return U - self.gap(U) if math.isfinite(U) else math.inf


class _Search:
    """Best-first active-set search on one :class:`~.tree.Problem` (one member of a union)."""

    def __init__(self, pb: Problem, x: np.ndarray, sh: _Shared, member: int, backend: str):
        self.pb, self.sh, self.member, self.backend = pb, sh, member, backend
        self.x = x
        n = pb.dim
        self.n = n
        A, C = pb.A, pb.C
        self.Ax = A @ x
        self.bc = pb.b - self.Ax
        self.Cc = C - x
        nC = np.sqrt(np.sum(self.Cc * self.Cc, axis=1))
        mh = pb.mh
        dB = np.empty(pb.n_atoms)
        dB[:mh] = np.abs(self.bc)
        dB[mh:] = np.abs(nC - pb.R)
        self.dB = dB
        ft = sh.opts.feas_tol
        tol = np.empty(pb.n_atoms)
        xn = float(np.sqrt(x @ x))
        tol[:mh] = ft + 4e-16 * (np.abs(pb.b) + np.abs(self.Ax) + xn)
        tol[mh:] = ft + 4e-16 * (pb.R + np.sqrt(np.sum(C * C, axis=1)) + xn)
        self.tol = tol
        self.centred = (self.bc, self.Cc)
        # the mandatory polyhedron P in centred coordinates
        self.G = pb.G
        self.hc = pb.h - pb.G @ x if pb.G.shape[0] else np.zeros(0)
        self.heap: list = []
        self.budget = None  # a node count after which a polyhedral search switches over
        # per-problem data that does not depend on x (kept on the cached Problem)
        self._opt_cache: dict = pb.__dict__.setdefault("_search_cache", {})
        Gall = self._opt_cache.get("Gall")
        if Gall is None:  # lsgn·A, read only (16 MB at 1 000 leaves in 50-D: once per set)
            Gall = self._opt_cache["Gall"] = pb.lsgn[:, None] * A
        self.Gall, self.hall = Gall, pb.lsgn * self.bc  # Gall·y <= hall (centred)
        self._emin = None
        self._dcache = None
        self.nl = pb.n_atoms

    # -- evaluation -----------------------------------------------------------------------------
    def _viol(self, Y):
        return self.pb.violations(Y, self.centred)

    def _offer(self, Y, V=None):
        """Check the rows of ``Y`` against the formula; keep the nearest feasible one."""
        if V is None:
            V = self._viol(Y)
        ok = self.pb.evaluate(V - self.tol[:, None]) <= 0.0
        if not ok.any():
            return False
        d = np.sqrt(np.sum(Y * Y, axis=1))
        d = np.where(ok, d, np.inf)
        i = int(np.argmin(d))
        sh = self.sh
        if d[i] < sh.U:
            sh.U, sh.y, sh.ymember = float(d[i]), Y[i].copy(), self.member
        return True

    def _options(self, v):
        """Per member of the OR node ``v``: its half-space atoms (``None``: a member without)."""
        c = self._opt_cache.get(v)
        if c is None:
            pb, nl = self.pb, self.nl
            c = []
            for k in pb.kids[v - nl]:
                if k < pb.mh:
                    c.append(np.array([k], dtype=np.intp))
                elif k >= nl and pb.ops[k - nl] == 0:  # an AND: its half-space atoms
                    at = [a for a in pb.kids[k - nl] if a < pb.mh]
                    c.append(np.asarray(at, dtype=np.intp) if at else None)
                else:  # a sphere atom or a nested OR: no half-space represents it
                    c.append(None)
            self._opt_cache[v] = c
        return c

    def _gsplit(self):
        """Return ``([G⁺ G⁻],)``: positive and negative parts, for box extrema.

        Written in place into one array (no temporaries of ``G``'s size: a set of 40 000 rows
        in 50-D allocated 96 MB here, most of its first call's set-up).
        """
        c = self._opt_cache.get("gsplit")
        if c is None:
            G = self.Gall  # = lsgn·A: independent of x
            n = G.shape[1]
            GG = np.empty((G.shape[0], 2 * n))
            np.maximum(G, 0.0, out=GG[:, :n])
            np.minimum(G, 0.0, out=GG[:, n:])
            c = self._opt_cache["gsplit"] = (GG,)
        return c

    def _options_flat(self, v):
        """:meth:`_options` of ``v`` as one array: ``(atoms, member starts, all single)``.

        ``None`` when a member has no half-space atom (the OR gives no row).
        """
        key = ("flat", v)
        c = self._opt_cache.get(key, False)
        if c is False:
            opts = self._options(v)
            if any(at is None for at in opts):
                c = None
            else:
                flat = np.concatenate(opts).astype(np.intp)
                starts = np.cumsum([0] + [at.size for at in opts[:-1]]).astype(np.intp)
                c = (flat, starts, all(at.size == 1 for at in opts))
            self._opt_cache[key] = c
        return c

    def _cuts(self, opn):
        r"""Return valid rows from the open disjunctions, over the box ``B`` of better points.

        ``B`` is the mandatory box hull intersected with ``[-U, U]^n`` (centred; ``U`` the
        incumbent). A member ``f`` of an OR node is represented by one of its atoms
        ``g·y <= h`` (loosened by its tolerance), the one with the largest ``E = min_B g·y - h``;
        ``E > 0``: the member has no point in ``B`` and is dropped. Members left: none -- nothing
        in the node improves (``None`` is returned); one -- its atom is mandatory; several, each
        with ``D = max_B g·y - h > 0`` -- the disjunctive (big-M) row
        ``Σ_f (h_f - g_f·y) / D_f >= 1 - k`` holds at every point of ``B`` satisfying a member
        (its term is ``>= 1``, every other term ``>= 0`` on ``B``). Returns
        ``(forced atoms, rows, offsets)``.
        """
        n = self.n
        self._emin = None
        forced: list = []
        if not opn:
            return forced, np.zeros((0, n)), np.zeros(0)
        lo, hi = self.pb.hull
        lo, hi = lo - self.x, hi - self.x
        U = self.sh.U
        if math.isfinite(U):
            r = U * (1.0 + 1e-9) + 1e-300
            lo, hi = np.maximum(lo, -r), np.minimum(hi, r)
        G, h = self.Gall, self.hall + self.tol[:self.pb.mh]
        if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
            GG = self._gsplit()[0]  # [G⁺ G⁻] @ [[lo, hi], [hi, lo]]: both extrema at once
            ext = GG @ np.stack([np.concatenate([lo, hi]), np.concatenate([hi, lo])], axis=1)
            gmin, gmax = ext[:, 0], ext[:, 1]
        else:
            with np.errstate(invalid="ignore"):
                gmin = np.where(G > 0, G * lo, np.where(G < 0, G * hi, 0.0)).sum(axis=1)
                gmax = np.where(G > 0, G * hi, np.where(G < 0, G * lo, 0.0)).sum(axis=1)
        E, D = gmin - h, gmax - h
        self._emin = E
        rows, offs = [], []
        for v in opn:
            fl = self._options_flat(v)
            if fl is None:  # a member without a half-space atom: no row
                continue
            flat, starts, single = fl
            Ev = E[flat]
            if single:
                R = flat[Ev <= 0.0]
            else:  # per member its atom with the largest E, kept when that E <= 0
                keep = np.flatnonzero(np.maximum.reduceat(Ev, starts) <= 0.0)
                ends = np.r_[starts[1:], flat.size]
                R = np.array([flat[starts[i] + int(np.argmax(Ev[starts[i]:ends[i]]))]
                              for i in keep], dtype=np.intp)
            if R.size == 0:
                return None
            if R.size == 1:
                forced.append(int(R[0]))
                continue
            reps = R
            Dr = D[R]
            if not np.all(np.isfinite(Dr)) or np.any(Dr <= 0.0):
                continue  # a member holds on all of B (or B is unbounded along it): no row
            iD = 1.0 / Dr
            c = iD @ G[R]
            d = float(h[R] @ iD) + (len(reps) - 1)
            nc = float(np.sqrt(c @ c))
            if nc <= 1e-12 * float((iD @ np.abs(G[R])).sum()):
                continue
            # loosened by the rounding of the sums (relative to their terms' magnitudes)
            mag = float(np.abs(h[R]) @ iD) + len(reps)
            rows.append(c / nc)
            offs.append((d + 1e-12 * mag) / nc + 1e-15)
        if not rows:
            return forced, np.zeros((0, n)), np.zeros(0)
        return forced, np.array(rows), np.array(offs)

    def _drows(self):
        """Disjunctive rows of the root's OR children (see :meth:`_cuts`), cached per incumbent.

        Every point of the member that is nearer than the incumbent satisfies them, so they may
        join any relaxation of a node (affine or sphere): ``(rows, offsets, loosening, check)``
        or ``None``. A forced atom (the one member of an OR within reach) is its own row, at its
        exact offset: ``offsets + loosening`` (its tolerance) holds every point the formula
        accepts, and a relaxation's minimiser is checked against ``offsets + check``. A
        relaxation solved over the loosened row puts its minimiser a tolerance inside the atom
        (a point on the face between two adjacent boxes moved just inside one of them, a member
        only within the search's tolerances, not within ``feas_tol``: found on space-time
        obstacles scaled by 1e-3); over the exact row it lies on the face, and its bound holds
        for every point of the set. The big-M rows keep their loosened offsets (``loosening``
        0, ``check`` ``1e-9(1 + |offset|)``).
        """
        U = self.sh.U
        c = self._dcache
        if c is not None and c[0] == U:
            return c[1]
        pb = self.pb
        out = None
        if pb.n_nodes and pb.mh and pb.ops[-1] == 0:
            ors = [k for k in pb.kids[-1] if k >= pb.n_atoms and pb.ops[k - pb.n_atoms] == 1]
            if ors:
                cut = self._cuts(ors)
                if cut is not None:
                    forced, Gc, hcut = cut
                    loose = np.zeros(hcut.size)
                    chk = 1e-9 * (1.0 + np.abs(hcut))
                    if forced:
                        F = np.asarray(forced, dtype=np.intp)
                        Gc = np.vstack([Gc, self.Gall[F]])
                        hcut = np.concatenate([hcut, self.hall[F]])
                        loose = np.concatenate([loose, self.tol[F]])
                        chk = np.concatenate([chk, self.tol[F]])
                    if Gc.shape[0]:
                        out = (Gc, hcut, loose, chk)
        self._dcache = (U, out)
        return out

    # -- the search -----------------------------------------------------------------------------
    def run(self, root_bound: float):
        n = self.n
        root = _Node((), -1, np.zeros((n, 0)), np.zeros(n), AFFINE, root_bound)
        self._process(root)
        heap, sh = self.heap, self.sh
        while heap:
            top = heap[0][0]
            if top >= sh.cut():
                sh.pruned = min(sh.pruned, top)
                return
            _, _, typ, obj = heapq.heappop(heap)
            if typ == 2:
                self._screen_block(obj)
                continue
            if typ == 3:
                self._batch(*obj)
                continue
            node = self._from_cursor(obj) if typ == 1 else obj
            self._process(node)

    def _push(self, bound, typ, obj):
        sh = self.sh
        sh.seq += 1
        heapq.heappush(self.heap, (bound, sh.seq, typ, obj))

    def _limits(self, bound):
        sh = self.sh
        st = sh.stats
        st.nodes += 1
        o = sh.opts
        stop = None
        if self.budget is not None and st.nodes > self.budget:
            st.nodes -= 1
            raise _Budget
        if sh.pre_budget is not None and st.nodes > sh.pre_budget:
            sh.pre_budget = None
            if sh.pre_hook():  # the presolve changed the member: search it again
                st.nodes -= 1
                raise _PreBudget
        if st.nodes > o.max_nodes:
            stop = Status.NODE_LIMIT
        elif sh.deadline is not None and time.perf_counter() > sh.deadline:
            stop = Status.TIME_LIMIT
        elif o.callback is not None:
            lb = min(self.heap[0][0] if self.heap else math.inf, bound, sh.floor, sh.pruned, sh.U)
            if o.callback(st.nodes, lb, sh.U, None if sh.y is None else sh.y + self.x):
                stop = Status.CALLBACK_STOP
        if stop is not None:
            st.nodes -= 1
            sh.open_lb = min(bound, self.heap[0][0] if self.heap else math.inf)
            raise _Stop(stop)

    def _process(self, node: _Node):
        if node.stage == 2:  # expansion deferred behind a raised bound
            self._expand(node, *node.saved)
            return
        if node.stage == 0:
            self._limits(node.bound)
        if node.kind == POINTS:
            self._offer(node.pts)
            return
        y, eps = None, _EPS_CF
        if node.kind == AFFINE:
            y = node.p
            if not node.pure and self.G.shape[0]:
                if node.stage == 0:
                    node.stage = 1
                    self._relax(node)
                    if self.heap and node.bound > self.heap[0][0]:
                        self._push(node.bound, 0, node)
                        return
                if node.y is not None:
                    y, eps = node.y, node.eps
            if node.bound >= self.sh.cut():
                self.sh.pruned = min(self.sh.pruned, node.bound)
                return
        else:
            d = node.p - node.q
            nd = float(np.sqrt(d @ d))
            if nd > 1e-10 * (node.rho + float(np.sqrt(node.p @ node.p))):
                y = node.q + node.rho * (d / nd)
            else:  # every point of the sphere is equally far: try a few, keep enumerating
                Z = _directions(node.N, self.n)
                pts = np.vstack([node.q + node.rho * Z, node.q - node.rho * Z])
                if self._offer(pts):
                    return
        V = None
        if y is not None:
            V = self._viol(y.reshape(1, -1))
            if self._offer(y.reshape(1, -1), V):
                return
            V = V[:, 0]
        self._expand(node, V, y, eps, None)

    def _relax(self, node: _Node):
        """Min ‖y‖ over L ∩ P, then with the disjunctive rows when its minimiser violates one."""
        self._relax_p(node)
        if node.pure or node.y is None:
            return
        dr = self._drows()
        if dr is None:
            return
        if np.all(dr[0] @ node.y - dr[1] <= dr[3]):
            return
        out = self._qp(node, dr)
        if out is _EMPTY:  # no point of the node is nearer than the incumbent
            node.bound = max(node.bound, self.sh.U)
            return
        if out is None:  # the relaxation without the rows stays (valid, weaker)
            return
        y, lb, delta = out
        node.y = y
        node.eps = max(_EPS_QP, delta / (1.0 + float(np.sqrt(y @ y))))
        node.bound = max(node.bound, lb)

    def _relax_p(self, node: _Node):
        """Min ‖y‖ over L ∩ P: closed form when at most one row of P binds, else a QP."""
        G, hc = self.G, self.hc
        p = node.p
        r = G @ p - hc
        tolP = self.tol[self.pb.mand_lin]
        bad = np.flatnonzero(r > tolP)
        if bad.size == 0:
            node.y = p
            return
        sh = self.sh
        if node.S == () and self.pb.box_only:
            lo, hi = self._box_bounds()
            y = np.clip(np.zeros(self.n), lo, hi)
            node.y = y
            node.bound = max(node.bound, float(np.sqrt(y @ y)))
            sh.stats.closed_forms += 1
            return
        if bad.size == 1:  # project onto the one violated row within L
            i = bad[0]
            a = G[i] - node.N @ (node.N.T @ G[i])
            eta2 = float(a @ a)
            if eta2 > 1e-20:
                y = p - (r[i] / eta2) * a
                if np.all(G @ y - hc <= tolP):
                    node.y = y
                    node.bound = max(node.bound, float(np.sqrt(y @ y)))
                    sh.stats.closed_forms += 1
                    return
        out = self._qp(node)
        if out is _EMPTY:  # L ∩ P is empty (a checked certificate): nothing in the subtree
            node.bound = math.inf
            node.y = None
            return
        if out is None:  # failure: search the subtree without the QP
            node.pure = True
            node.y = None
            sh.stats.unknown_nodes += 1
            return
        y, lb, delta = out
        node.y = y
        # the formula bound needs the relaxation's minimiser: trust the backend's point only to
        # the distance its own duality gap proves (never the backend's word for it)
        node.eps = max(_EPS_QP, delta / (1.0 + float(np.sqrt(y @ y))))
        node.bound = max(node.bound, lb)

    def _box_bounds(self):
        c = self.__dict__.get("_boxb")
        if c is None:
            G, hc = self.G, self.hc
            lo, hi = np.full(self.n, -np.inf), np.full(self.n, np.inf)
            for k in range(G.shape[0]):
                i = int(np.flatnonzero(G[k])[0])
                v = hc[k] / G[k, i]
                if G[k, i] > 0:
                    hi[i] = min(hi[i], v)
                else:
                    lo[i] = max(lo[i], v)
            c = self._boxb = (lo, hi)
        return c

    def _qp(self, node: _Node, extra=None):
        from ..backends import QPStatus, get_backend

        sh = self.sh
        G, hc = self.G, self.hc
        tolr = self.tol[self.pb.mand_lin]
        if extra is not None:  # disjunctive rows (valid for every point nearer than U)
            G, hc = np.vstack([G, extra[0]]), np.concatenate([hc, extra[1]])
            tolr = np.concatenate([tolr, extra[3]])
        keep = hc < sh.U  # rows farther than the incumbent from x cannot bind
        G, hc, tolr = G[keep], hc[keep], tolr[keep]
        S = [j for j in node.S]
        Aeq = self.pb.A[S] if S else np.zeros((0, self.n))
        beq = self.bc[S] if S else np.zeros(0)
        t0 = time.perf_counter()
        # a backend reports its own failures as FAILED; anything it raises is not ours to hide
        sol = get_backend(self.backend).solve(np.eye(self.n), np.zeros(self.n), G, hc, Aeq, beq,
                                              **sh.opts.backend_options)
        sh.stats.qp_time += time.perf_counter() - t0
        sh.stats.qp_solves += 1
        if sol is not None and sol.status is QPStatus.INFEASIBLE and self._proved_empty(
                G, hc + tolr, Aeq, beq, self.tol[S] if S else np.zeros(0)):
            return _EMPTY
        if (sol is None or sol.status is not QPStatus.OPTIMAL or sol.y is None
                or sol.lam is None or not np.all(np.isfinite(sol.y))):
            return None
        lam = np.maximum(np.nan_to_num(sol.lam, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
        nu = (np.nan_to_num(sol.nu, nan=0.0, posinf=0.0, neginf=0.0)
              if sol.nu is not None and sol.nu.size == len(S) else np.zeros(len(S)))
        # weak duality: min_y ½‖y‖² + lamᵀ(Gy - h) + nuᵀ(Ay - b) = -½‖Gᵀlam + Aᵀnu‖² - lamᵀh - nuᵀb
        g = G.T @ lam + Aeq.T @ nu
        t1, t2 = float(lam @ hc), float(nu @ beq)
        gg = 0.5 * float(g @ g)
        val = -gg - t1 - t2
        val -= 1e-13 * (gg + abs(t1) + abs(t2))
        lb = math.sqrt(2.0 * val) if val > 0 else 0.0
        # The point: feasible for L ∩ P (within the rows' tolerances), else unusable. For a
        # feasible y, ½‖y - y*‖² <= ½‖y‖² - ½‖y*‖² <= ½‖y‖² - val (strong convexity, weak
        # duality), so y is within delta of the exact minimiser y*.
        y = np.asarray(sol.y, dtype=float)
        if (G.shape[0] and np.any(G @ y - hc > tolr)) or (
                len(S) and np.any(np.abs(Aeq @ y - beq) > self.tol[S])):
            return None
        delta = math.sqrt(max(float(y @ y) - 2.0 * val, 0.0))
        return y, lb, delta

    def _proved_empty(self, G, h, Aeq, beq, teq) -> bool:
        """Whether ``G y <= h, |Aeq y - beq| <= teq`` is proved empty by a checked Farkas vector.

        The rows are already loosened by the atoms' tolerances, so no point the search would
        accept is in them. The box of :func:`_farkas_holds` is the rows' own axis box, within
        the member's proved box when its presolve made one (moved to the centred coordinates,
        widened by that rounding).
        """
        from ..backends import get_backend

        Gf = np.vstack([G, Aeq, -Aeq]) if Aeq.shape[0] else G
        hf = np.concatenate([h, beq + teq, teq - beq]) if Aeq.shape[0] else h
        if Gf.shape[0] == 0:
            return False
        lam = self._farkas(Gf, hf, get_backend(self.backend))
        if lam is None:
            return False
        if _farkas_holds(Gf, hf, lam):  # the rows' own box suffices
            return True
        be = get_backend(self.backend)
        box = _member_box(self.pb, self.sh.opts, be, self.sh.stats)
        if box is not None:  # proved with the rows loosened by ft + 4e-16|b|; these are more
            x, pb = self.x, self.pb
            ml = pb.mand_lin
            t0 = self.sh.opts.feas_tol + 4e-16 * np.abs(pb.b[ml])
            grow = box[2] * max(float((self.tol[ml] - t0).max(initial=0.0)), 0.0)
            pad = grow + 1e-14 * (1.0 + np.abs(box[0]) + np.abs(box[1]) + np.abs(x))
            box = (box[0] - x - pad, box[1] - x + pad)
        return _farkas_holds(Gf, hf, lam, box)

    # -- the convex relaxation of a sphere node ----------------------------------------------------
    def _sphere_rows(self, node: _Node):
        """Return the mandatory atoms on the sphere as half-spaces ``U z <= tau`` (``z = y - q``).

        On a sphere ``‖z‖ = ρ`` an atom ``‖y - c‖ >= r`` is exactly ``2 (c - q)·z <= ρ² + ‖c - q‖²
        - r²`` (and ``<=`` reverses it); hyperplane atoms are linear already. Radii and offsets are
        loosened by the atoms' feasibility tolerances, so the half-spaces contain every point the
        formula accepts.
        """
        pb = self.pb
        q, rho = node.q, node.rho
        inS = node.S
        Us, ts, tt = [], [], []
        ml = pb.mand_lin
        if ml.size:
            keep = ~np.isin(ml, inS) if inS else np.ones(ml.size, dtype=bool)
            G = self.G[keep]
            Us.append(G)
            tt.append(self.hc[keep] - G @ q)
            ts.append(tt[-1] + self.tol[ml[keep]])
        msp = pb.mand_sph
        if msp.size:
            if inS:
                msp = msp[~np.isin(msp + pb.mh, inS)]
            D = self.Cc[msp] - q
            sg = pb.ssgn[msp]
            eps = self.tol[pb.mh + msp]
            rr = np.where(sg < 0, np.maximum(pb.R[msp] - eps, 0.0), pb.R[msp] + eps)
            DD = np.sum(D * D, axis=1)
            val = 0.5 * (rho * rho + DD - rr * rr)
            # OUT (sg = -1): 2 D·z >= ... reversed: D·z <= val;  IN (sg = +1): -D·z <= -val
            Us.append(-sg[:, None] * D)
            ts.append(-sg * val)
            tt.append(-sg * 0.5 * (rho * rho + DD - pb.R[msp] ** 2))
        dr = self._drows()
        if dr is not None:  # disjunctive rows: linear already (loosened by their tolerances)
            Us.append(dr[0])
            tt.append(dr[1] - dr[0] @ q)
            ts.append(tt[-1] + dr[2])
        if not Us:
            return None
        return np.concatenate(Us, axis=0), np.concatenate(ts), np.concatenate(tt)

    def _sphere_relax(self, node: _Node):
        r"""Lower bound of ``‖y‖`` over the node's sphere and the mandatory atoms, maybe attained.

        On the sphere ``M(S) = {q + z : z ∈ dir L, ‖z‖ = ρ}`` the squared distance is affine,
        ``‖y‖² = ‖p‖² + ρ² + ‖g‖² + 2 g·z`` with ``g = q - p``, and every mandatory atom is a
        half-space ``U z <= τ`` (:meth:`_sphere_rows`). Relaxing the sphere to its ball gives a
        convex problem whose Lagrangian dual at any ``λ >= 0`` is, in closed form,

        ``F(λ) = ‖p‖² + ρ² + ‖g‖² - ρ ‖Π(2g + Uᵀλ)‖ - λ·τ``   (``Π`` the projector onto dir L),

        a lower bound of ``‖y‖²`` over the node's whole subtree (weak duality; proxreg evaluates
        it). The multipliers come from projections of ``q + s (p - q)`` onto the polyhedron
        (``s = 1/μ`` for the ball's multiplier ``μ``), one QP each, refined in closed form on the
        active rows: when the projection lands on the sphere it is the relaxation's exact
        minimiser, a point of ``M(S)`` satisfying every mandatory atom (tested by the formula).
        Returns the bound on ``‖y‖`` (``inf`` when the sphere misses the polyhedron), or ``None``.
        """
        sh = self.sh
        q, rho, p = node.q, node.rho, node.p
        g = q - p
        gg = float(g @ g)
        pp = float(p @ p)
        if rho <= 0 or gg <= 1e-24 * (rho * rho + pp):
            return None  # every point of the sphere is equally far: nothing to gain
        rows = self._sphere_rows(node)
        if rows is None:
            return None
        U, tau, tau_t = rows
        k = node.N.shape[1]
        if k:
            B = _directions(node.N, self.n).T  # n × d, an orthonormal basis of dir L
            Ub, gh = U @ B, B.T @ g
        else:
            B, Ub, gh = None, U, g
        nb = np.sqrt(np.sum(Ub * Ub, axis=1))
        nU = np.sqrt(np.sum(U * U, axis=1))
        live = nb > 1e-9 * nU
        th = np.where(live, tau / np.where(live, nb, 1.0), tau)
        tht = np.where(live, tau_t / np.where(live, nb, 1.0), tau_t)
        # a constant row (normal orthogonal to L) that fails everywhere: nothing lives here
        if np.any(~live & (tau < -1e-9 * (np.abs(tau) + 1.0))):
            pass  # not claimed: left to the search (rounding of nearly parallel rows)
        live &= th < rho * (1.0 + 1e-12)  # rows the ball does not satisfy entirely
        if not live.any():
            return None
        Uh = Ub[live] / nb[live, None]
        th = th[live]
        tht = tht[live]
        if np.any(th < -rho * (1.0 + 1e-9)):
            return math.inf  # the whole ball violates one mandatory atom
        base = pp + rho * rho + gg
        a = 2.0 * gh
        best = -math.inf

        def F(lam):
            """Evaluate the dual function at ``c·lam``, the best scale ``c >= 0`` in closed form."""
            b = Uh.T @ lam
            beta = float(lam @ th)
            nbb = float(np.sqrt(b @ b))
            if nbb <= 0.0:
                return -math.inf
            kap = -beta / (rho * nbb)
            if kap > 1.0 + 1e-9:
                return math.inf  # the aggregated half-space misses the ball
            al = float(a @ b) / nbb
            gam = math.sqrt(max(float(a @ a) - al * al, 0.0))
            if kap < 1.0 - 1e-12:
                t = kap * gam / math.sqrt(1.0 - kap * kap)
            else:
                t = al + 1e6 * (abs(al) + gam + 1.0)
            c = max((t - al) / nbb, 0.0)
            v = a + c * b
            nv = float(np.sqrt(v @ v))
            cb = c * beta
            val = base - rho * nv - cb
            return val - 1e-12 * (base + rho * nv + abs(cb))

        from ..backends import QPStatus, get_backend
        backend = get_backend(self.backend)
        d = Uh.shape[1]
        eye = np.eye(d)
        s = rho / math.sqrt(gg)
        st = sh.stats
        point = None
        for _ in range(min(4 + d, 24)):  # each pass adds rows to the active set
            t0 = time.perf_counter()
            sol = backend.solve(eye, s * gh, Uh, th, np.zeros((0, d)), np.zeros(0),
                                **sh.opts.backend_options)
            st.qp_time += time.perf_counter() - t0
            st.qp_solves += 1
            if sol is not None and sol.status is QPStatus.INFEASIBLE:
                # the backend's word is not a proof: look for multipliers that make F infinite
                lam = self._farkas(Uh, th, backend)
                if lam is not None:
                    best = max(best, F(lam))
                break
            if (sol is None or sol.status is not QPStatus.OPTIMAL or sol.y is None
                    or sol.lam is None or not np.all(np.isfinite(sol.y))):
                break
            lam = np.maximum(np.nan_to_num(sol.lam, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
            best = max(best, F(lam))
            if best >= sh.cut() ** 2:
                break
            w = np.asarray(sol.y, dtype=float)
            act = np.flatnonzero((lam > 0) | (Uh @ w >= th - 1e-10 * (rho + np.abs(th))))
            # on these rows the projection of -s·gh is affine in s: w(s) = w0 - s Π_A gh
            if act.size:
                UA = Uh[act]
                Mi = np.linalg.pinv(UA @ UA.T)
                w0 = UA.T @ (Mi @ th[act])
                pg = gh - UA.T @ (Mi @ (UA @ gh))
            else:
                w0, pg = np.zeros(d), gh
            r2 = rho * rho - float(w0 @ w0)
            pgg = float(pg @ pg)
            if r2 < 0 or pgg <= 1e-24 * gg:
                if r2 > 1e-12 * rho * rho and act.size >= d:
                    # a vertex of the polyhedron strictly inside the ball: a concavity cut
                    vc = _vertex_cut(UA, th[act], tht[act], gh, base, rho)
                    if vc is not None:
                        best = max(best, vc[0])
                        point = vc[1]
                        break
                if r2 >= 0 and act.size:  # the objective is flat on this face: reach the sphere
                    point = self._face_points(UA.T @ (Mi @ tht[act]), UA, rho)
                s = s * 0.25 if r2 < 0 else s * 4.0
                if point is not None:
                    break
                continue
            s2 = math.sqrt(r2 / pgg)
            ws = w0 - s2 * pg
            lamA = -(Mi @ (th[act] + s2 * (UA @ gh))) if act.size else np.zeros(0)
            if np.all(Uh @ ws <= th + 1e-9 * (rho + np.abs(th))) and np.all(lamA >= -1e-12):
                full = np.zeros(th.size)
                full[act] = np.maximum(lamA, 0.0)
                best = max(best, F(full))
                # the candidate from the exact offsets (the loosened ones put it just outside)
                w0t = UA.T @ (Mi @ tht[act]) if act.size else np.zeros(d)
                r2t = rho * rho - float(w0t @ w0t)
                point = (w0t - math.sqrt(r2t / pgg) * pg if r2t >= 0 else ws).reshape(1, -1)
                break
            if abs(s2 - s) <= 1e-12 * s:
                break
            s = s2
        if point is not None:
            Z = point / np.sqrt(np.sum(point * point, axis=1))[:, None] * rho
            Y = q + (Z @ B.T if B is not None else Z)
            self._offer(Y)
        if best == -math.inf:
            return None
        return math.inf if best == math.inf else math.sqrt(max(best, 0.0))

    def _farkas(self, Uh, th, backend):
        """Multipliers ``λ >= 0`` with ``Uhᵀλ`` small and ``λ·th < 0`` (a candidate Farkas ray).

        The dual of the projection of the origin, regularised: ``min ½‖Uhᵀλ‖² + ½ε‖λ‖² + λ·th``
        over ``λ >= 0``; when the polyhedron is empty its minimiser is a long nearly-Farkas ray.
        Only a candidate: the caller evaluates the dual function at it.
        """
        from ..backends import QPStatus

        m = th.size
        H = Uh @ Uh.T
        H[np.diag_indices(m)] += 1e-9 * (1.0 + float(np.trace(H)) / m)
        sh = self.sh
        t0 = time.perf_counter()
        sol = backend.solve(H, th, -np.eye(m), np.zeros(m), np.zeros((0, m)), np.zeros(0),
                            **sh.opts.backend_options)
        sh.stats.qp_time += time.perf_counter() - t0
        sh.stats.qp_solves += 1
        if (sol is None or sol.status is not QPStatus.OPTIMAL or sol.y is None
                or not np.all(np.isfinite(sol.y))):
            return None
        return np.maximum(np.asarray(sol.y, dtype=float), 0.0)

    def _subtree(self, node: _Node, fb: float):
        r"""Search the whole subtree of a sphere node level by level, many nodes per array pass.

        In coordinates ``y = q + B w`` (``B`` an orthonormal basis of dir L) the node is the
        sphere ``‖w‖ = ρ`` and every candidate boundary meets it in a hyperplane ``û·w = σ`` (a
        sphere through its radical hyperplane), so a descendant ``T`` is the sphere ``‖w‖ = ρ``
        cut by the flat ``{û_e·w = σ_e, e ∈ T}``: with ``w0`` the flat's point nearest the
        origin and ``Π`` the projector onto its directions, ``M(T)`` has centre ``w0`` and radius
        ``r = √(ρ² - ‖w0‖²)``, and ``‖y‖² = base + 2 ĝ·w`` is smallest at ``w0 - r Πĝ/‖Πĝ‖``.
        Exactly the nodes of the one-at-a-time search are visited (same canonical ranks, same
        closed-form bounds, the same formula bound from the atoms violated at each nearest point);
        only the order is level by level, a whole level in one pass.
        """
        pb, sh = self.pb, self.sh
        n = self.n
        q, rho, p = node.q, node.rho, node.p
        k0 = node.N.shape[1]
        B = _directions(node.N, n).T if k0 else np.eye(n)
        d = B.shape[1]
        gh = B.T @ (q - p)
        pp = float(p @ p)
        base = pp + rho * rho + float(gh @ gh)
        scale = rho + math.sqrt(pp) + math.sqrt(float(gh @ gh))
        U = sh.U
        cand = pb.usable & (self.dB < U) if math.isfinite(U) else pb.usable.copy()
        if node.S:
            cand[list(node.S)] = False
        E = np.flatnonzero(cand)
        m = E.size
        mh = pb.mh
        Uw = np.empty((m, d))
        sg = np.empty(m)
        ih = E < mh
        if ih.any():
            eh = E[ih]
            Rw = pb.A[eh]
            Uw[ih] = Rw @ B
            sg[ih] = self.bc[eh] - Rw @ q
        if (~ih).any():
            es = E[~ih] - mh
            D = self.Cc[es] - q
            Uw[~ih] = D @ B
            sg[~ih] = 0.5 * (rho * rho + np.sum(D * D, axis=1) - pb.R[es] ** 2)
        refn = np.ones(m)
        if (~ih).any():
            refn[~ih] = np.sqrt(np.sum(D * D, axis=1)) + 1e-300
        nu = np.sqrt(np.sum(Uw * Uw, axis=1))
        par_row = nu <= 1e-12 * refn
        nus = np.where(par_row, 1.0, nu)
        Uh = Uw / nus[:, None]
        sh_ = sg / nus
        rankE = pb.rank[E]
        ctx = (q, B, base, scale, E, Uh, sh_, par_row, rankE, d, rho)
        # level 0: the node itself (Qb, w0, r2, Πĝ, last rank, bound, ĝ·w0)
        rows = (np.zeros((1, d, 0)), np.zeros((1, d)), np.array([rho * rho]), gh.reshape(1, d),
                np.array([node.last]), np.array([fb]), np.zeros(1))
        self._batch(ctx, rows, first=True)

    def _batch(self, ctx, rows, first=False):
        """Process the best rows of one level of a batched subtree; push the rest and children.

        Rows are kept sorted by bound. At least ``_MIN_ROWS`` rows (or every row whose bound is
        below the next heap entry's) are processed in one pass, so the order stays close to
        best-first while the array passes stay long.
        """
        pb, sh = self.pb, self.sh
        q, B, base, scale, E, Uh, sgE, par_row, rankE, d, rho = ctx
        bnd = rows[5]
        cut = sh.cut()
        nlive = int(np.searchsorted(bnd, cut, side="left"))
        if nlive < bnd.size:
            sh.pruned = min(sh.pruned, float(bnd[nlive]))
        if nlive == 0:
            return
        nxt_key = self.heap[0][0] if self.heap else math.inf
        c = int(np.searchsorted(bnd, nxt_key, side="right"))
        c = min(max(c, _MIN_ROWS), nlive)
        if c < nlive:  # the rest waits in the heap behind its smallest bound
            self._push(float(bnd[c]), 3, (ctx, tuple(r[c:nlive] for r in rows)))
        Qb, w0, r2, pg, last, bnd, g0 = (r[:c] for r in rows)
        m = E.size
        kq = Qb.shape[2]
        flat = d - kq                  # dimension of the flat
        r = np.sqrt(np.maximum(r2, 0.0))
        if flat == 0:  # points (tangencies): test them, nothing below
            self._offer((q + w0 @ B.T)[r2 <= 1e-11 * rho * rho])
            return
        if flat == 1:  # 0-spheres: test both points, nothing below
            Z = _complement_dir(Qb)
            W = np.concatenate([w0 + r[:, None] * Z, w0 - r[:, None] * Z], axis=0)
            self._offer(q + W @ B.T)
            return
        npg = np.sqrt(np.sum(pg * pg, axis=1))
        degen = npg <= 1e-10 * scale
        W = w0 - (r / np.where(degen, 1.0, npg))[:, None] * pg
        Y = q + W @ B.T
        V = self._viol(Y)
        ok = pb.evaluate(V - self.tol[:, None]) <= 0.0
        if ok.any():
            dd = np.where(ok, np.sqrt(np.sum(Y * Y, axis=1)), np.inf)
            i = int(np.argmin(dd))
            if dd[i] < sh.U:
                sh.U, sh.y, sh.ymember = float(dd[i]), Y[i].copy(), self.member
        openf = ~ok | degen
        if degen.any():  # equidistant spheres: a few points, and keep enumerating
            for f in np.flatnonzero(degen):
                Zf = _flat_dirs(Qb[f], d)
                P = np.vstack([w0[f] + r[f] * Zf, w0[f] - r[f] * Zf])
                if self._offer(q + P @ B.T):
                    openf[f] = False
        if not openf.any() or m == 0:
            return
        sel = np.flatnonzero(openf)
        F = sel.size
        # the rows opened here are the nodes (closed ones count as screened, as in _screen_block)
        if not first:
            budget = sh.opts.max_nodes - sh.stats.nodes
            if F > budget:  # the rows beyond the node budget go back, unopened
                back = sel[max(budget, 0):]
                o = back[np.argsort(bnd[back], kind="stable")]
                self._push(float(bnd[o[0]]), 3,
                           (ctx, tuple(a[o] for a in (Qb, w0, r2, pg, last, bnd, g0))))
                sel = sel[:max(budget, 0)]
                F = sel.size
            sh.stats.nodes += max(F, 1) - 1
            self._limits(float(bnd[sel[0]]) if F else float(bnd[o[0]]))
        step = max(1, _CHUNK // m)
        nxt = []
        for c0 in range(0, F, step):
            sl = sel[c0:c0 + step]
            t = self._subtree_level(Qb[sl], w0[sl], r2[sl], pg[sl], last[sl], bnd[sl], g0[sl],
                                    V[:, sl], W[sl], degen[sl], E, Uh, sgE, par_row, rankE,
                                    base, rho, scale, d, q, B)
            if t is not None:
                nxt.append(t)
        if not nxt:
            return
        child = tuple(np.concatenate([t[i] for t in nxt], axis=0) for i in range(7))
        o = np.argsort(child[5], kind="stable")
        child = tuple(a[o] for a in child)
        self._push(float(child[5][0]), 3, (ctx, child))

    def _subtree_level(self, Qb, w0, r2, pg, last, bnd, g0, V, W, degen, E, Uh, sg, par_row,
                       rankE, base, rho, scale, d, q, B):
        """Extend a chunk of frontier nodes by every candidate boundary at once (see _subtree)."""
        pb, sh = self.pb, self.sh
        F = bnd.size
        m = E.size
        kq = Qb.shape[2]
        if kq:
            c = np.matmul(Uh[None, :, :], Qb)  # (F, m, k): the normals' parts in the flat's normals
            e2 = 1.0 - np.sum(c * c, axis=2)
            eta = np.sqrt(np.maximum(e2, 0.0))
            small = e2 < 1e-6
            if small.any():  # exact where cancellation would lose it
                fs, es_ = np.nonzero(small)
                As = Uh[es_] - np.einsum("sdk,sk->sd", Qb[fs], c[fs, es_])
                eta[fs, es_] = np.sqrt(np.sum(As * As, axis=1))
        else:
            c = None
            eta = np.ones((F, m))
        num = sg[None, :] - w0 @ Uh.T
        par = (eta <= 1e-10) | par_row[None, :]
        red = par & (np.abs(num) <= 1e-11 * (np.abs(sg)[None, :] + scale))
        etas = np.where(par, 1.0, eta)
        sv = num / etas
        r2n = r2[:, None] - sv * sv
        tol2 = 1e-11 * rho * rho
        empty = (par & ~red) | (r2n < -tol2)
        ap = (pg @ Uh.T) / etas  # â·Πĝ (Πĝ is orthogonal to the flat's normals)
        pgn2 = np.maximum(np.sum(pg * pg, axis=1)[:, None] - ap * ap, 0.0)
        # ĝ·w0' = ĝ·w0 + sv (â·ĝ), and â·ĝ = â·Πĝ (â is orthogonal to the flat's normals)
        g1 = g0[:, None] + sv * ap
        val = base + 2.0 * (g1 - np.sqrt(np.maximum(r2n, 0.0) * pgn2))
        val = val - 1e-12 * (base + 2.0 * np.abs(g1))
        Lb = np.where(empty | red, np.inf, np.sqrt(np.maximum(val, 0.0)))
        # the formula bound from the atoms violated at each nearest point
        Y = q + W @ B.T
        yn = np.sqrt(np.sum(Y * Y, axis=1))
        viol = V > self.tol[:, None] + _EPS_CF * (1.0 + yn)[None, :]
        vals = np.broadcast_to(bnd[None, :], V.shape).copy()
        dBv = np.maximum(self.dB[:, None], bnd[None, :])
        vals = np.where(viol, dBv, vals)
        vE = viol[E, :].T  # (F, m)
        LbE = np.where(red, 0.0, Lb)
        sub = np.where(vE, np.maximum(LbE, bnd[:, None]), vals[E, :].T)
        vals[E, :] = sub.T
        fbv = np.maximum(bnd, pb.evaluate(vals))
        fbv = np.where(degen, bnd, fbv)
        cut = sh.cut()
        alive = fbv < cut
        if (~alive).any():
            sh.pruned = min(sh.pruned, float(fbv[~alive].min()))
        cb = np.maximum(Lb, fbv[:, None])
        child = (alive[:, None] & (rankE[None, :] > last[:, None]) & ~empty & ~red
                 & (cb < cut))
        over = alive[:, None] & (rankE[None, :] > last[:, None]) & ~empty & ~red & ~(cb < cut)
        if over.any():
            sh.pruned = min(sh.pruned, float(cb[over].min()))
        fi, ei = np.nonzero(child)
        if fi.size == 0:
            return None
        ahat = Uh[ei] if c is None else Uh[ei] - np.einsum("sdk,sk->sd", Qb[fi], c[fi, ei])
        ahat = ahat / etas[fi, ei][:, None]
        Qn = np.concatenate([Qb[fi], ahat[:, :, None]], axis=2)
        w0n = w0[fi] + sv[fi, ei][:, None] * ahat
        r2c = np.maximum(r2n[fi, ei], 0.0)
        pgc = pg[fi] - ap[fi, ei][:, None] * ahat
        return Qn, w0n, r2c, pgc, rankE[ei], cb[fi, ei], g1[fi, ei]

    def _face_points(self, w0, UA, rho):
        """Points of the sphere on a face where the relaxation's objective is flat (ties)."""
        d = w0.size
        Pm = np.eye(d) - UA.T @ np.linalg.pinv(UA @ UA.T) @ UA
        j = int(np.argmax(np.sum(Pm * Pm, axis=0)))
        z = Pm[:, j]
        nz = float(np.sqrt(z @ z))
        if nz <= 1e-9:
            return None
        z = z / nz
        r2 = rho * rho - float(w0 @ w0)
        t = math.sqrt(max(r2, 0.0))
        return np.vstack([w0 + t * z, w0 - t * z])

    # -- expansion ------------------------------------------------------------------------------
    def _expand(self, node: _Node, V, y, eps, saved):
        pb, sh = self.pb, self.sh
        base = np.array(self.dB)  # per atom: a bound of M(S ∪ {∂α}), for the children's bounds
        if saved is not None:
            child, fb, Ev, ebv, stv = saved
            node.saved = None
            if (node.kind == SPHERE and not node.cvx and not node.pure
                    and self.n - node.N.shape[1] > _SOCP_DIM):
                node.cvx = True
                cb_ = self._sphere_relax(node)
                if cb_ is not None and cb_ > fb:
                    fb = cb_
                    if fb >= sh.cut():
                        sh.pruned = min(sh.pruned, fb)
                        return
                    if self.heap and fb > self.heap[0][0]:
                        node.bound = fb
                        node.saved = (None, None, None, (child, fb, Ev, ebv, stv))
                        self._push(fb, 0, node)
                        return
        else:
            U = sh.U
            cand = pb.usable & (self.dB < U) if math.isfinite(U) else pb.usable.copy()
            child = cand & (pb.rank > node.last)
            if node.kind == AFFINE and not node.pure:
                child &= ~pb.mand_mask
            if node.S:
                child[list(node.S)] = False
            fb = node.bound
            Ev = ebv = stv = None
            if V is not None:
                viol = V > self.tol + eps * (1.0 + float(np.sqrt(y @ y)))
                if viol.any():
                    # the formula bound first, from the violated atoms only: often it prunes
                    Ev = np.flatnonzero(viol & cand)
                    ebv, stv = self._ext(node, Ev)[:2]
                    vals = np.full(pb.n_atoms, node.bound)
                    vals[viol] = np.maximum(self.dB[viol], node.bound)
                    ve = stv != 1
                    vals[Ev[ve]] = np.maximum(ebv[ve], node.bound)
                    fb = max(node.bound, float(pb.evaluate(vals)))
            if fb >= sh.cut():
                sh.pruned = min(sh.pruned, fb)
                return
            if (node.kind == SPHERE and not node.cvx and not node.pure
                    and self.n - node.N.shape[1] > _SOCP_DIM
                    and not (self.heap and fb > self.heap[0][0])):
                # the convex relaxation of M(S) ∩ {mandatory atoms}: closes or bounds the subtree
                node.cvx = True
                cb_ = self._sphere_relax(node)
                if cb_ is not None:
                    fb = max(fb, cb_)
                    if fb >= sh.cut():
                        sh.pruned = min(sh.pruned, fb)
                        return
            if fb > node.bound and self.heap and fb > self.heap[0][0]:
                node.bound = fb
                node.stage = 2
                node.saved = (None, None, None, (child, fb, Ev, ebv, stv))
                self._push(fb, 0, node)
                return
        if node.kind == SPHERE and 3 <= self.n - node.N.shape[1] <= _BATCH_DIM:
            # the subtree in level-wide array passes (a circle's children, points, are closed
            # by one screening pass of the plain search, which is cheaper there)
            self._subtree(node, fb)
            return
        if Ev is not None and Ev.size:
            ok = stv == 0
            base[Ev[ok]] = np.maximum(ebv[ok], self.dB[Ev[ok]])
            base[Ev[stv == 1]] = 0.0
        E = np.flatnonzero(child)
        # small candidate sets keep their full closed-form data for the screening (one pass)
        ext = self._ext(node, E, full=E.size <= 256)
        eb, status = ext[:2]
        ext = ext if E.size <= 256 else None
        ok = status == 0
        base[E[ok]] = np.maximum(eb[ok], self.dB[E[ok]])
        base[E[status == 1]] = 0.0
        cb = np.maximum(eb, fb)
        sel = np.flatnonzero(ok & (cb < sh.cut()))
        if sel.size == 0:
            return
        # children are screened in blocks, in the order of their bounds; among equal bounds the
        # child whose own manifold is farthest first (its bound is its own, not inherited)
        order = sel[np.lexsort((-eb[sel], cb[sel]))]
        self._screen_block([node, E, eb, base, order, cb, 0, ext])

    def _screen_block(self, raw):
        node, E, eb, base, order, cb, pos, ext = raw
        sh = self.sh
        blk = order[pos:pos + _BLOCK]
        raw[6] = pos + _BLOCK
        keep, kb, own, rows = self._screen_children(node, E, eb, base, blk, cb, ext)
        if keep.size:  # pushed first: it wins ties against the rest of the block
            o = np.lexsort((-own, kb))
            rows = tuple(None if r is None else r[o] for r in rows)
            self._push(float(kb[o[0]]), 1, [node, keep[o], kb[o], 0, rows])
        if raw[6] < order.size:
            nb = float(cb[order[raw[6]]])
            if nb < sh.cut():
                self._push(nb, 2, raw)
            else:
                sh.pruned = min(sh.pruned, nb)

    def _screen_children(self, node: _Node, E, eb, base, sel, cb, ext=None):
        """Test the nearest points of a block of children at once; bound the rest by the formula.

        A child whose nearest point is feasible is closed (nothing in its subtree is nearer); a
        child of finitely many points is closed once they are tested. For the rest, an atom
        violated at the child's nearest point ``y_c`` bounds the child's subtree by
        ``dist(x, M(S ∪ {e} ∪ {∂α})) >= dist(x, M(S ∪ {∂α}))``, the parent's bound for ``α``.
        Returns the surviving children (atom indices) and their bounds.
        """
        pb, sh = self.pb, self.sh
        Es = E[sel]
        if ext is None:
            _, _, kind, ahat, s, qn, rhon = self._ext(node, Es, full=True)
        else:
            kind, ahat, s, qn, rhon = (a[sel] for a in ext[2:])
        p = node.p
        m = sel.size
        mh = pb.mh
        sph_add = Es >= mh
        aff_parent = node.kind == AFFINE
        # nearest point of each child's manifold
        pc = p + s[:, None] * ahat
        if aff_parent:
            pc[sph_add] = p
            is_sph = sph_add
        else:
            is_sph = np.ones(m, dtype=bool)
        Y = pc.copy()
        degen = np.zeros(m, dtype=bool)
        if is_sph.any():
            d = pc[is_sph] - qn[is_sph]
            w = np.sqrt(np.sum(d * d, axis=1))
            rr = rhon[is_sph]
            dg = w <= 1e-10 * (rr + np.sqrt(np.sum(pc[is_sph] ** 2, axis=1)))
            ws = np.where(dg, 1.0, w)
            Y[is_sph] = qn[is_sph] + (rr / ws)[:, None] * d
            degen[is_sph] = dg
        pts_kind = kind == POINTS
        # the second points of the 0-spheres (both points when degenerate)
        extra = []
        zs = np.flatnonzero(pts_kind & is_sph & (rhon > 0))
        if zs.size:
            Z = self._line_dirs(node, ahat[zs], zs.size)
            Y[zs] = qn[zs] + rhon[zs, None] * Z
            extra.append(qn[zs] - rhon[zs, None] * Z)
            degen[zs] = False
        test = np.flatnonzero(~degen)
        Yt = Y[test]
        if extra:
            Yt = np.vstack([Yt] + extra)
        cbs = cb[sel]
        if Yt.shape[0] == 0:
            return Es, cbs, eb[sel], (kind, ahat, s, qn, rhon)
        Vt = self._viol(Yt)
        ok = pb.evaluate(Vt - self.tol[:, None]) <= 0.0
        if ok.any():
            dist = np.sqrt(np.sum(Yt * Yt, axis=1))
            dd = np.where(ok, dist, np.inf)
            i = int(np.argmin(dd))
            if dd[i] < sh.U:
                sh.U, sh.y, sh.ymember = float(dd[i]), Yt[i].copy(), self.member
        nt = test.size
        closed = np.zeros(m, dtype=bool)
        closed[test[ok[:nt]]] = True
        closed |= pts_kind
        bounds = cbs.copy()
        cut = sh.cut()
        ev = np.flatnonzero(~closed[test])  # open children among the tested columns
        if ev.size:
            cols = test[ev]
            Vc = Vt[:, ev]
            yn = np.sqrt(np.sum(Yt[ev] ** 2, axis=1))
            viol = Vc > self.tol[:, None] + _EPS_CF * (1.0 + yn)[None, :]
            bcs = bounds[cols]
            vals = np.where(viol, np.maximum(base[:, None], bcs[None, :]), bcs[None, :])
            bounds[cols] = np.maximum(bcs, pb.evaluate(vals))
        alive = np.flatnonzero(~closed)
        over = bounds[alive] >= cut
        if over.any():
            sh.pruned = min(sh.pruned, float(bounds[alive][over].min()))
        alive = alive[~over]
        return (Es[alive], bounds[alive], eb[sel][alive],
                (kind[alive], ahat[alive], s[alive], qn[alive], rhon[alive]))

    def _line_dirs(self, node, ahat, m):
        """Return the unit directions of the lines of 0-sphere children (one per ``ahat`` row)."""
        Zp = _directions(node.N, self.n)
        if Zp.shape[0] == 1:  # L is a line already (a sphere was added)
            return np.repeat(Zp, m, axis=0)
        al = ahat @ Zp.T  # a plane: the line is orthogonal to ahat within it
        Z = np.stack([-al[:, 1], al[:, 0]], axis=1) @ Zp[:2]
        return Z / np.sqrt(np.sum(Z * Z, axis=1))[:, None]

    def _from_cursor(self, cur):
        node, keep, kb, pos, rows = cur
        if pos + 1 < keep.size:
            nb = float(kb[pos + 1])
            cur[3] = pos + 1
            if nb < self.sh.cut():
                self._push(nb, 1, cur)
            else:
                self.sh.pruned = min(self.sh.pruned, nb)
        return self._child(node, int(keep[pos]), float(kb[pos]),
                           tuple(r[pos:pos + 1] for r in rows))

    def _ext(self, node: _Node, E, full: bool = False):
        """Closed-form data of ``M(S ∪ {e})`` for every boundary ``e`` in ``E``, vectorised.

        Returns ``(bound, status, kind, ahat, s, qn, rhon)``: status 0 usable, 1 redundant
        (``M`` unchanged), 2 empty.
        """
        pb = self.pb
        n = self.n
        mh = pb.mh
        N, p = node.N, node.p
        k = N.shape[1]
        pp = float(p @ p)
        m = E.size
        bound = np.full(m, np.inf)
        status = np.zeros(m, dtype=np.int8)
        kind = np.full(m, SPHERE, dtype=np.int8)
        ahat = np.zeros((m, n)) if full else None
        s = np.zeros(m)
        qn = np.zeros((m, n)) if full else None
        rhon = np.zeros(m)
        if m == 0:
            return bound, status, kind, ahat, s, qn, rhon
        ih = np.flatnonzero(E < mh)
        isp = np.flatnonzero(E >= mh)
        eh, es = E[ih], E[isp] - mh
        if node.kind == AFFINE:
            if ih.size:
                Ah = pb.A[eh]
                num = self.bc[eh] - Ah @ p
                eta, AN = _perp_norms(Ah, N)
                par = eta <= 1e-10
                red = par & (np.abs(num) <= 1e-11 * (np.abs(self.bc[eh]) + math.sqrt(pp)))
                etas = np.where(par, 1.0, eta)
                sv = num / etas
                status[ih] = np.where(par, np.where(red, 1, 2), 0)
                bound[ih] = np.where(par, np.inf, np.sqrt(pp + sv * sv))
                if full:
                    Ap = Ah - AN @ N.T if k else Ah
                    ahat[ih] = Ap / etas[:, None]
                s[ih] = sv
                kind[ih] = AFFINE if k + 1 < n else POINTS
            if isp.size:
                Cs = self.Cc[es]
                Rs = pb.R[es]
                if k:
                    dc = Cs @ N - (p @ N)
                    cL = Cs - dc @ N.T
                    dd = np.sum(dc * dc, axis=1)
                else:
                    cL, dd = Cs, np.zeros(isp.size)
                rho2 = Rs * Rs - dd
                tol2 = 1e-11 * (Rs * Rs + dd)
                empty = rho2 < -tol2
                point = (~empty) & (rho2 <= tol2)
                rho = np.where(point | empty, 0.0, np.sqrt(np.maximum(rho2, 0.0)))
                dpc = p - cL
                w = np.sqrt(np.sum(dpc * dpc, axis=1))
                status[isp] = np.where(empty, 2, 0)
                bound[isp] = np.where(empty, np.inf, np.sqrt(pp + (w - rho) ** 2))
                if full:
                    qn[isp] = cL
                rhon[isp] = rho
                kind[isp] = np.where(point | (n - k <= 1), POINTS, SPHERE)
            return bound, status, kind, ahat, s, qn, rhon
        # a sphere node (q, rho) in L: spheres enter through their radical hyperplane
        q, rho = node.q, node.rho
        rows = np.empty((m, n))
        offs = np.empty(m)
        scale = np.empty(m)
        conc = np.zeros(m, dtype=bool)
        if ih.size:
            rows[ih] = pb.A[eh]
            offs[ih] = self.bc[eh]
            scale[ih] = np.abs(self.bc[eh])
        if isp.size:
            u = self.Cc[es] - q
            nu_ = np.sqrt(np.sum(u * u, axis=1))
            Rs = pb.R[es]
            t = 0.5 * (rho * rho + nu_ * nu_ - Rs * Rs)
            conc[isp] = nu_ <= 1e-12 * (np.sqrt(np.sum(self.Cc[es] ** 2, axis=1)) + rho)
            nus = np.where(conc[isp], 1.0, nu_)
            rows[isp] = u / nus[:, None]
            uq = u @ q
            offs[isp] = (uq + t) / nus
            scale[isp] = (rho * rho + nu_ * nu_ + Rs * Rs + np.abs(uq)) / nus
        eta, RN = _perp_norms(rows, N)
        par = (eta <= 1e-10) | conc
        num = offs - rows @ p
        numq = offs - rows @ q
        red = par & (np.abs(numq) <= 1e-11 * (scale + math.sqrt(pp) + rho))
        etas = np.where(par, 1.0, eta)
        sv = num / etas
        dq = numq / etas
        rho2 = rho * rho - dq * dq
        tol2 = 1e-11 * (rho * rho + dq * dq)
        dimL = n - k - 1
        empty = par & ~red
        empty |= (~par) & (rho2 < -tol2)
        point = (~par) & (~empty) & (rho2 <= tol2)
        if dimL == 0:
            empty |= (~par) & ~point
        rn = np.where(point | empty, 0.0, np.sqrt(np.maximum(rho2, 0.0)))
        pq = p - q
        # (rows - RN Nᵀ)·pq = rows·pq since pq is a direction of L (orthogonal to N)
        apq = (rows @ pq) / etas
        dd = sv - dq
        w = np.sqrt(np.maximum(float(pq @ pq) + 2.0 * dd * apq + dd * dd, 0.0))
        status[:] = np.where(red, 1, np.where(empty, 2, 0))
        bound[:] = np.where(status == 0, np.sqrt(pp + sv * sv + (w - rn) ** 2), np.inf)
        s[:] = sv
        if full:
            ah = (rows - RN @ N.T if k else rows) / etas[:, None]
            ahat[:] = ah
            qn[:] = q + dq[:, None] * ah
        rhon[:] = rn
        kind[:] = np.where(point | (dimL <= 1), POINTS, SPHERE)
        return bound, status, kind, ahat, s, qn, rhon

    def _child(self, node: _Node, e: int, bound: float, rows) -> _Node:
        kind, ahat, s, qn, rhon = rows  # this child's closed-form data, from the screening
        S = node.S + (e,)
        last = int(self.pb.rank[e])
        N, p = node.N, node.p
        kd = int(kind[0])
        sphere_add = e >= self.pb.mh
        if node.kind == AFFINE and sphere_add:
            N2, p2 = N, p
        else:
            a = ahat[0]
            if N.shape[1]:
                a = a - N @ (N.T @ a)
            a = a / np.sqrt(a @ a)
            N2 = np.concatenate([N, a[:, None]], axis=1)
            p2 = p + s[0] * ahat[0]
        if node.kind == AFFINE and not sphere_add:
            if kd == POINTS:
                return _Node(S, last, N2, p2, POINTS, bound, pts=p2.reshape(1, -1))
            return _Node(S, last, N2, p2, AFFINE, bound, pure=node.pure)
        q, rho = qn[0], float(rhon[0])
        if kd == POINTS:
            if rho == 0.0:
                pts = q.reshape(1, -1)
            else:  # a 0-sphere: both points of a line at distance rho from q
                z = self._line_dirs(node, ahat[:1], 1)[0]
                pts = np.vstack([q + rho * z, q - rho * z])
            return _Node(S, last, N2, p2, POINTS, bound, pts=pts)
        return _Node(S, last, N2, p2, SPHERE, bound, q=q, rho=rho, pure=node.pure)


class _Disjunctive(_Search):
    r"""Best-first branching on the disjunctions of a polyhedral formula (no sphere atom).

    A node commits one member of some OR nodes of the formula; its *mandatory* atoms are those
    reached from the root through AND nodes and committed members, and its relaxation is the QP
    ``min ‖y‖ s.t. every mandatory half-space`` (centred at ``x``). Its lower bound is the dual
    function evaluated by proxreg at the backend's multipliers (weak duality). The relaxation's
    minimiser either satisfies the formula (an incumbent; the node is closed with its bound) or
    violates an uncommitted OR node, whose members become the children: every point of the node
    satisfies some member, so the children cover it. A child adding atoms violated by ``v`` at
    the parent's minimiser ``y*`` is bounded by ``sqrt(lb² + (v - δ)²)`` (strong convexity:
    ``½‖y‖² >= ½‖y*‖² + ½‖y - y*‖²`` on the parent's polyhedron; ``δ`` bounds ``‖y - y*‖`` for
    the backend's point). An empty relaxation is pruned only through a Farkas-type certificate
    evaluated by proxreg; a node it cannot resolve (a failing backend, a bound below the
    incumbent without a minimiser) hands the whole member to the active-set search, which is
    complete without any QP.

    Used for sets of half-spaces whose point violates several disjunctions at once (unions of
    half-spaces, overlapping obstacles), where the active sets of the optimum combine boundaries
    of different disjunctions and enumerating them costs far more than a few QPs.
    """

    def run(self, root_bound: float):
        pb = self.pb
        self.nl = pb.n_atoms
        lo, hi = pb.hull  # (padded) every point of the member lies in it
        far = np.maximum(np.abs(lo - self.x), np.abs(hi - self.x))
        self.rmax = float(np.sqrt(far @ far)) * (1.0 + 1e-9) if np.all(np.isfinite(far)) \
            else math.inf
        # mandatory balls (the only sphere atoms this search admits): outer approximation by
        # tangent half-spaces, valid for the whole member, kept in one pool
        self.balls = np.asarray(pb.mand_sph, dtype=np.intp)
        self.pool_G = np.zeros((0, self.n))
        self.pool_h = np.zeros(0)
        heap, sh = self.heap, self.sh
        self._node({}, root_bound)
        while heap:
            top = heap[0][0]
            if top >= sh.cut():
                sh.pruned = min(sh.pruned, top)
                return
            bound, _, _, choices = heapq.heappop(heap)
            self._node(choices, bound)

    def _walk(self, choices):
        pb, nl = self.pb, self.nl
        ops, kids = pb.ops, pb.kids
        mand, opn = [], []
        stack = [pb.root]
        while stack:
            v = stack.pop()
            if v < nl:
                mand.append(v)
                continue
            j = v - nl
            if ops[j] == 0:  # AND
                stack.extend(kids[j])
            else:
                c = choices.get(v)
                if c is None:
                    opn.append(v)
                else:
                    stack.append(c)
        return mand, opn

    def _atoms_of(self, v, choices):
        """Return the atoms a member ``v`` makes mandatory (through ANDs and commitments)."""
        if v < self.nl:
            return [v]
        pb, nl = self.pb, self.nl
        out, stack = [], [v]
        while stack:
            u = stack.pop()
            if u < nl:
                out.append(u)
                continue
            j = u - nl
            if pb.ops[j] == 0:
                stack.extend(pb.kids[j])
            elif u in choices:
                stack.append(choices[u])
        return out

    def _node(self, choices, bound):
        sh = self.sh
        self._limits(bound)
        mand, opn = self._walk(choices)
        cut = self._cuts(opn)
        if cut is None:  # an open disjunction has no member within the incumbent's reach
            sh.pruned = min(sh.pruned, max(sh.U, bound))
            return
        forced, Gc, hcut = cut
        M = np.asarray(sorted(set(mand) | set(forced)), dtype=np.intp)
        M = M[M < self.pb.mh]  # mandatory balls enter through their tangent pool
        for _ in range(_BALL_ROUNDS):
            out = self._poly_qp(M, np.vstack([Gc, self.pool_G]),
                                np.concatenate([hcut, self.pool_h]))
            if out is None:  # backend failure: the active-set search takes the member over
                raise _Budget
            y, lb, delta = out
            lbq = lb  # the QP's own bound: the children's strong-convexity step starts from it
            if y is None:  # a certificate bounds the node, no minimiser: nothing to search
                v = max(lb, bound)
                if v > self.rmax:  # farther than every point of the mandatory box: empty
                    v = math.inf
                if v < sh.cut():  # a bound below the incumbent's cut: unresolved here
                    raise _Budget
                sh.pruned = min(sh.pruned, v)
                return
            lb = max(lb, bound)
            if lb >= sh.cut():
                sh.pruned = min(sh.pruned, lb)
                return
            if not self._ball_cuts(y):
                break
            # y outside a mandatory ball: its radial projection onto the balls is a candidate;
            # when it is within the gap of the node's bound the node is closed
            z = self._pull(y)
            if self._offer(z.reshape(1, -1)) and sh.U - lb <= sh.gap(sh.U):
                sh.pruned = min(sh.pruned, lb)
                return
        V = self._viol(y.reshape(1, -1))
        if self._offer(y.reshape(1, -1), V):
            sh.pruned = min(sh.pruned, lb)  # nothing in this node is nearer than lb
            return
        vals = self.pb.evaluate(V[:, 0] - self.tol, all_nodes=True)
        cands = [v for v in opn if vals[v] > 0.0]
        if not cands:  # the point misses a mandatory row by more than its tolerance
            raise _Budget
        v = max(cands, key=lambda u: vals[u])
        Vy = V[:, 0]
        E = self._emin
        kids = self.pb.kids[v - self.nl]
        if all(k < self.nl for k in kids):  # members are atoms: their bounds in one pass
            ka = np.asarray(kids, dtype=np.intp)
            if E is not None:
                ka = ka[E[ka] <= 0.0]  # members missing the incumbent's reach: nothing there
            viol = Vy[ka] - delta
            # (the node's own bound ``lb`` may exceed the relaxation's minimum -- a union
            # member's formula bound does -- so it joins by max, never inside the square root)
            cbs = np.where(viol > 0.0, np.sqrt(lbq * lbq + np.maximum(viol, 0.0) ** 2), lbq)
            cbs = np.maximum(cbs, lb)
            cutv = sh.cut()
            far = cbs >= cutv
            if far.any():
                sh.pruned = min(sh.pruned, float(cbs[far].min()))
            for k, cb in zip(ka[~far].tolist(), cbs[~far].tolist(), strict=True):
                ch = dict(choices)
                ch[v] = k
                self._push(cb, 0, ch)
            return
        for k in kids:
            at = self._atoms_of(k, choices)
            if at and E is not None and float(E[at].max()) > 0.0:
                continue  # this member misses the incumbent's reach: nothing better there
            viol = max((float(Vy[a]) for a in at), default=0.0) - delta
            cb = max(lb, math.sqrt(lbq * lbq + viol * viol) if viol > 0 else lbq)
            if cb >= sh.cut():
                sh.pruned = min(sh.pruned, cb)
                continue
            ch = dict(choices)
            ch[v] = k
            self._push(cb, 0, ch)

    def _ball_cuts(self, y) -> bool:
        """Add tangent half-spaces of the mandatory balls that ``y`` violates (True if any).

        At the projection ``c + R u`` of ``y`` onto the ball (``u`` the unit direction from the
        centre ``c``): every point ``z`` of the ball has ``u·(z - c) <= ‖z - c‖ <= R``.
        """
        if not self.balls.size:
            return False
        mh = self.pb.mh
        C = self.Cc[self.balls]
        D = y[None, :] - C
        nd = np.sqrt(np.sum(D * D, axis=1))
        R = self.pb.R[self.balls]
        bad = nd - R > self.tol[mh + self.balls]
        if not bad.any():
            return False
        u = D[bad] / nd[bad, None]
        off = np.sum(u * C[bad], axis=1) + R[bad] * (1.0 + 1e-15) + self.tol[mh + self.balls][bad]
        self.pool_G = np.vstack([self.pool_G, u])[-_POOL:]
        self.pool_h = np.concatenate([self.pool_h, off])[-_POOL:]
        return True

    def _pull(self, y):
        """Return ``y`` moved radially onto each mandatory ball it lies outside of, in turn."""
        z = y.copy()
        for b in self.balls:
            c = self.Cc[b]
            d = z - c
            nd = float(np.sqrt(d @ d))
            R = float(self.pb.R[b])
            if nd > R:
                z = c + d * (R / nd)
        return z

    def _poly_qp(self, M, Gc=None, hcut=None):
        """Solve ``min ‖y‖`` over the atoms ``M``.

        Returns ``(y, lb, delta)``; ``(None, lb, 0)`` when a certificate bounds the node at or
        above the incumbent's cut (``lb = inf``: empty); ``None`` when nothing is usable.
        """
        from ..backends import QPStatus, get_backend

        sh = self.sh
        n = self.n
        G, hc, tolr = self.Gall[M], self.hall[M], self.tol[M]
        if Gc is not None and Gc.shape[0]:
            G, hc = np.vstack([G, Gc]), np.concatenate([hc, hcut])
            tolr = np.concatenate([tolr, 1e-9 * (1.0 + np.abs(hcut))])
        U = sh.U
        keep = hc < U  # a row farther than the incumbent cannot bind at an improving point
        G, hc, tolr = G[keep], hc[keep], tolr[keep]
        if G.shape[0] == 0 or np.all(hc >= 0.0):
            y = np.zeros(n)  # x itself satisfies every kept row
            return y, 0.0, 0.0
        backend = get_backend(self.backend)
        t0 = time.perf_counter()
        sol = backend.solve(np.eye(n), np.zeros(n), G, hc, np.zeros((0, n)), np.zeros(0),
                            **sh.opts.backend_options)
        sh.stats.qp_time += time.perf_counter() - t0
        sh.stats.qp_solves += 1
        ok = (sol is not None and sol.status is QPStatus.OPTIMAL and sol.y is not None
              and sol.lam is not None and np.all(np.isfinite(sol.y)))
        if ok:
            lam = np.maximum(np.nan_to_num(sol.lam, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
            g = G.T @ lam
            t1 = float(lam @ hc)
            gg = 0.5 * float(g @ g)
            val = -gg - t1
            val -= 1e-13 * (gg + abs(t1))
            lb = math.sqrt(2.0 * val) if val > 0 else 0.0
            y = np.asarray(sol.y, dtype=float)
            if np.any(G @ y - hc > tolr):  # the bound holds, the point is unusable
                return (None, lb, 0.0) if lb >= sh.cut() else None
            delta = math.sqrt(max(float(y @ y) - 2.0 * val, 0.0))
            return y, lb, delta
        # no minimiser: a Farkas-type ray proves the relaxation empty or far, or nothing
        lam = self._farkas(G, hc, backend)
        if lam is None:
            return None
        g = G.T @ lam
        t1 = float(lam @ hc)
        # dual at s·lam, maximised over s >= 0: (λ·h)² / (2‖Gᵀλ‖²), so ‖y‖ >= -λ·h / ‖Gᵀλ‖;
        # ‖Gᵀλ‖ rounded up by its own rounding (never zero: the bound stays finite)
        ng = float(np.sqrt(g @ g)) + 4e-16 * float(np.linalg.norm(np.abs(G).T @ lam))
        slack = 1e-12 * (float(np.abs(lam) @ np.abs(hc)) + 1e-300)
        if -t1 <= slack or ng == 0.0:
            return None
        # every point of the node is at least lb away; below the incumbent's cut that bound
        # stays in the ledger (the caller decides)
        return None, (-t1 - slack) / ng * (1.0 - 1e-12), 0.0


class _Budget(Exception):
    """A search of a polyhedral member hands it over (see :func:`_run_member`)."""


def _violated_ors(pb, x, any_sphere: bool = False) -> int:
    """Count the OR nodes of a polyhedral formula violated at ``x`` (-1: not polyhedral).

    With ``any_sphere``, removed balls are allowed too (the count of the mixed search).
    """
    if (pb.mh == 0 or pb.n_nodes == 0 or pb.n_nodes > _DISJ_NODES
            or pb.mand_sph.size != pb.ms
            or (not any_sphere and np.any(pb.ssgn[pb.mand_sph] < 0))):
        return -1  # only half-spaces, and balls every point of the member lies in
    V = pb.violations(x.reshape(1, -1))[:, 0]
    vals = pb.evaluate(V, all_nodes=True)
    nl = pb.n_atoms
    return sum(1 for j, op in enumerate(pb.ops) if op == 1 and vals[nl + j] > 0.0)


def _run_member(pb, x, sh: _Shared, member: int, backend: str, root_bound: float,
                distribute: bool = True) -> None:
    """Search one member: active sets, or branching on disjunctions for polyhedral formulas.

    A polyhedral formula whose point violates ``_DISJ_MIN`` or more OR nodes is searched by
    :class:`_Disjunctive` at once. With fewer, the active-set search usually ends in one or two
    nodes; it gets ``_PLAIN_BUDGET`` of them, and when they do not suffice the member is searched
    again from scratch by :class:`_Disjunctive` (the incumbent kept, the abandoned search's
    ledger entries dropped: the second search covers the whole member). When the disjunctive
    search meets a node it cannot resolve, the active-set search covers the member in the same
    way, without a budget.
    """
    dist = _distributed(pb) if _DIST_MAX > 0 and distribute else None
    if dist is not None:
        _run_distributed(pb, dist, x, sh, member, backend, root_bound)
        return
    mixed = _mixed_form(pb) if _MIXED_ON else None
    if mixed is not None:
        if _is_plane(pb) and _run_plane(pb, x, sh, member):
            return
        if (_violated_ors(pb, x, any_sphere=True) == 0  # in no box hole: often one node
                and _run_budgeted(pb, x, sh, member, backend, root_bound)):
            return
        floor, pruned = sh.floor, sh.pruned
        try:
            _run_mixed(pb, mixed, x, sh, member, backend, root_bound)
            return
        except _Budget:  # no template of the balls: the searches below cover the member
            sh.floor, sh.pruned = floor, pruned
    form = _boxdp_form(pb) if _BOXDP_MAX > 0 else None
    if form is not None:
        lb = _run_boxdp(pb, form, x, sh, member)
        if lb is None:
            return
        root_bound = max(root_bound, lb)  # too many holes: branch on them, from the DP's bound
        if _is_plane(pb) and _run_plane(pb, x, sh, member):
            return
        if _MIXED_ON:
            _run_mixed(pb, _boxdp_branching(pb, form), x, sh, member, backend, root_bound)
            return
    _run_general(pb, x, sh, member, backend, root_bound)


def _is_plane(pb) -> bool:
    """Whether a member is enumerated in the plane (:func:`_run_plane`)."""
    return _PLANE_ON and pb.dim == 2 and pb.n_atoms <= _PLANE_MAX


def _run_budgeted(pb, x, sh: _Shared, member: int, backend: str, root_bound: float) -> bool:
    """Search a member for at most ``_PLAIN_BUDGET`` nodes; ``False``: not done, ledger restored."""
    floor, pruned = sh.floor, sh.pruned
    s = _Search(pb, x, sh, member, backend)
    s.budget = sh.stats.nodes + _PLAIN_BUDGET
    try:
        s.run(root_bound)
        return True
    except _Budget:
        sh.floor, sh.pruned = floor, pruned
        return False


def _run_searches(pb, x, sh: _Shared, member: int, backend: str, root_bound: float) -> None:
    """Run the general searches of a member (:func:`_run_member`'s last resort)."""
    k = _violated_ors(pb, x)
    floor, pruned = sh.floor, sh.pruned
    if k < 0 or k < _DISJ_MIN:
        if _is_plane(pb) and _run_plane(pb, x, sh, member):  # the enumeration first
            return
        if k < 0:
            _Search(pb, x, sh, member, backend).run(root_bound)
            return
        if _run_budgeted(pb, x, sh, member, backend, root_bound):
            return
    try:
        _Disjunctive(pb, x, sh, member, backend).run(root_bound)
    except _Budget:  # a node it cannot resolve (a failing backend): the active-set search
        sh.floor, sh.pruned = floor, pruned  # covers the whole member, QP failures included
        _Search(pb, x, sh, member, backend).run(root_bound)


# -- the feasibility presolve: empty disjuncts dropped, empty members proved so -------------------

_PRE_BUDGET = 16    # nodes of a member's general search before its presolve runs
_PRE_QPS = 600      # QPs of one presolve at most (the rest of the formula is taken as alive)
_PRE_ATOMS = 4096   # members with more atoms (or more than _DISJ_NODES nodes) are not presolved
_PRE_DEPTH = 64     # ... nor formulas deeper than this
_PRE_LP_DIM = 30    # members without an axis box get one proved (2n QPs) up to this dimension


class _PreBudget(Exception):
    """A member's general search hands it to the presolve (see :func:`_run_general`)."""


def _farkas_holds(G, h, lam, box=None) -> bool:
    r"""Whether ``lam >= 0`` proves ``{y : G y <= h}`` empty, evaluated with its rounding.

    ``B`` is the box of the axis-aligned rows of ``G`` (every point of the polyhedron is in it),
    intersected with ``box`` when given (a box known to hold every point of the polyhedron).
    For a point ``y`` of the polyhedron ``lamᵀ(G y - h) <= 0``; so ``min_{y ∈ B} (Gᵀlam)·y -
    lamᵀh > 0`` (computed exactly over the box, coordinate by coordinate) proves it empty. The
    margin covers the rounding of the products and sums (``(m + n)`` terms of relative error
    ``ε``, with ``ε`` doubled, times the sum of their magnitudes).
    """
    lam = np.maximum(np.nan_to_num(np.asarray(lam, dtype=float), nan=0.0, posinf=0.0,
                                   neginf=0.0), 0.0)
    top = float(lam.max(initial=0.0))
    if not top > 0.0:
        return False
    lam = lam / top
    m, n = G.shape
    lo, hi = _axis_box(G, h, box)
    r = lam @ G
    need_lo, need_hi = r > 0, r < 0
    if np.any(need_lo & ~np.isfinite(lo)) or np.any(need_hi & ~np.isfinite(hi)):
        return False
    with np.errstate(invalid="ignore"):
        t = np.where(need_lo, r * lo, np.where(need_hi, r * hi, 0.0))
    val = float(t.sum()) - float(lam @ h)
    M = np.maximum(np.abs(np.where(np.isfinite(lo), lo, 0.0)),
                   np.abs(np.where(np.isfinite(hi), hi, 0.0)))
    mag = float(lam @ (np.abs(h) + np.abs(G) @ M))
    return val > 4.0 * (m + n + 8) * 2.3e-16 * mag


def _axis_box(G, h, box=None):
    """Return the box ``[lo, hi]`` of the axis-aligned rows of ``G y <= h`` (within ``box``)."""
    n = G.shape[1]
    if box is None:
        lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
    else:
        lo, hi = box[0].copy(), box[1].copy()
    nz = np.count_nonzero(G, axis=1)
    for k in np.flatnonzero(nz == 1):
        i = int(np.flatnonzero(G[k])[0])
        v = h[k] / G[k, i]
        if G[k, i] > 0:
            hi[i] = min(hi[i], v)
        else:
            lo[i] = max(lo[i], v)
    return lo, hi


def _certified_box(G, h, solve):
    """Return ``(lo, hi, sens)``: a box holding every point of ``G y <= h`` (``None``: none).

    For each bound ``s·y_i`` multipliers ``μ >= 0`` with ``Gᵀμ ≈ s e_i`` (a non-negative least
    squares problem, ``solve(H, f, G, h)`` a QP backend; they exist whatever ``h`` when the
    polyhedron's recession cone is ``{0}``, also when it is empty) give ``s·y_i = μᵀG y - εᵀy
    <= μᵀh + ‖ε‖₁ M`` with ``ε = Gᵀμ - s e_i`` (computed here, the rounding added) and
    ``M = max |y|_∞`` over the polyhedron; the largest of these ``2n`` bounds gives
    ``M <= max β / (1 - max ‖ε‖₁)``, which closes them. Only the multipliers come from the
    solver. ``sens`` bounds how far the box grows when every ``h`` is raised by one.
    """
    m, n = G.shape
    eps = 4.0 * (m + n + 8) * 2.3e-16
    beta = np.empty((2, n))
    err = np.empty((2, n))
    musum = np.empty((2, n))
    aG = np.abs(G).sum(axis=1)
    ah = np.abs(h)
    H = G @ G.T
    H[np.diag_indices(m)] += 1e-12 * (1.0 + float(np.trace(H)) / m)
    nI, z = -np.eye(m), np.zeros(m)
    for k, sgn in enumerate((1.0, -1.0)):
        for i in range(n):
            mu = solve(H, -sgn * G[:, i], nI, z)
            if mu is None:
                return None
            mu = np.maximum(np.nan_to_num(mu, nan=0.0, posinf=0.0, neginf=0.0), 0.0)
            resid = G.T @ mu
            resid[i] -= sgn
            musum[k, i] = float(mu.sum())
            beta[k, i] = float(mu @ h) + eps * float(mu @ ah)
            err[k, i] = float(np.abs(resid).sum()) + eps * (float(mu @ aG) + 1.0)
    emax = float(err.max())
    if not emax < 0.5:
        return None
    M = max(float(beta.max()), 0.0) / (1.0 - emax)
    bound = beta + err * M
    hi, lo = bound[0], -bound[1]
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        return None
    # raising every h by t moves each bound by at most sens·t (β by Σμ·t, M by max Σμ·t/(1 - emax))
    return lo, hi, 2.0 * float(musum.max()) / (1.0 - emax)


def _qp_point(be, opts, stats, H, f, G, h):
    """Return the minimiser of ``½yᵀHy + fᵀy, G y <= h`` by the backend (``None``: not optimal)."""
    from ..backends import QPStatus

    t0 = time.perf_counter()
    sol = be.solve(H, f, G, h, np.zeros((0, H.shape[0])), np.zeros(0), **opts.backend_options)
    stats.qp_time += time.perf_counter() - t0
    stats.qp_solves += 1
    if sol is None or sol.status is not QPStatus.OPTIMAL or sol.y is None:
        return None
    return np.asarray(sol.y, dtype=float)


def _member_box(pb: Problem, opts, be, stats):
    """Return the proved box of a member without a bounded axis box (cached).

    From the member's mandatory half-spaces loosened by ``feas_tol + 4e-16|b|``; ``None`` when
    the axis rows bound it already, in more than ``_PRE_LP_DIM`` dimensions, or unproved.
    """
    cache = pb.__dict__.setdefault("_search_cache", {})
    key = ("box0", opts.feas_tol)
    if key in cache:
        return cache[key]
    box = None
    ml = pb.mand_lin
    if ml.size and pb.dim <= _PRE_LP_DIM:
        G0 = pb.lsgn[ml, None] * pb.A[ml]
        h0 = pb.lsgn[ml] * pb.b[ml] + opts.feas_tol + 4e-16 * np.abs(pb.b[ml])
        lo0, hi0 = _axis_box(G0, h0)
        if not (np.all(np.isfinite(lo0)) and np.all(np.isfinite(hi0))):
            box = _certified_box(G0, h0, lambda H, f, G, h: _qp_point(be, opts, stats, H, f,
                                                                         G, h))
    cache[key] = box
    return box


class _Presolve:
    r"""Which disjuncts of a member's formula are empty, proved by certificates proxreg checks.

    Every node ``v`` of the formula is looked at within the polyhedron ``P(v)`` of the
    half-space atoms of the intersections on its path from the root (and the bounding boxes of
    their balls): a point of the member that satisfies ``v`` only matters there (outside
    ``P(v)`` an intersection above ``v`` is false whatever ``v`` is), so a disjunct ``d`` with
    ``P(d) ∩ d`` empty can be dropped from its union without changing the member, and a member
    whose root intersection is empty is empty. An intersection's polyhedron also takes the atoms
    of each of its unions left with one live member (every point of the intersection satisfies
    that member), which can empty further disjuncts. Emptiness is proved by a Farkas vector
    (:func:`_farkas_holds`), a ball's by the Lagrangian lower bound of the distance from its
    centre to the polyhedron, and a removed ball's by the polyhedron's box inside it; every
    certificate is evaluated by proxreg with the rows loosened by the search's tolerance (so no
    point the search would accept is lost). A backend that fails or answers without a checkable
    certificate leaves the disjunct alive. Everything is independent of the projected point.
    """

    def __init__(self, pb: Problem, opts, backend: str, stats):
        from ..backends import get_backend

        self.pb, self.opts, self.stats = pb, opts, stats
        self.be = get_backend(backend)
        n = pb.dim
        self.n = n
        ft = opts.feas_tol
        self.Gall = pb.lsgn[:, None] * pb.A
        self.hall = pb.lsgn * pb.b + ft + 4e-16 * np.abs(pb.b)
        lo, hi = pb.hull
        flo, fhi = np.isfinite(lo), np.isfinite(hi)
        lo0, hi0 = np.where(flo, lo, 0.0), np.where(fhi, hi, 0.0)
        self.x0 = np.where(flo & fhi, 0.5 * (lo0 + hi0), lo0 + hi0)  # a point of the hull
        self.ft = ft
        self.qps = 0
        self.box0 = _member_box(pb, opts, self.be, stats)  # None: the axis rows' box only
        self.dead: dict = {}   # OR node (local value index) -> its dead members
        self.empty = False

    # -- one polyhedron ----------------------------------------------------------------------
    def _solve(self, H, f, G, h):
        from ..backends import QPStatus

        if self.qps >= _PRE_QPS:
            return None
        self.qps += 1
        st = self.stats
        t0 = time.perf_counter()
        z = np.zeros((0, H.shape[0]))
        sol = self.be.solve(H, f, G, h, z, np.zeros(0), **self.opts.backend_options)
        st.qp_time += time.perf_counter() - t0
        st.qp_solves += 1
        if sol is None:
            return None
        return sol, QPStatus

    def _point(self, H, f, G, h):
        """Return the minimiser of a QP by the backend (``None``: not optimal)."""
        return _qp_point(self.be, self.opts, self.stats, H, f, G, h)

    def feasible(self, G, h, wit):
        """Decide whether ``G y <= h`` has a point.

        ``(True, point)``: a point within the rows' tolerance; ``(False, None)``: proved empty;
        ``(None, wit)``: undecided (taken as alive).
        """
        if wit is not None and np.all(G @ wit <= h):
            return True, wit
        lo, hi = _axis_box(G, h, self.box0)
        bad = np.flatnonzero(lo > hi)
        if bad.size:  # two faces of the box apart: their rows are the certificate
            j = int(bad[0])
            ax = np.count_nonzero(G, axis=1) == 1
            rows = np.flatnonzero(ax & (G[:, j] != 0))
            lam = np.zeros(G.shape[0])
            up = rows[G[rows, j] > 0]
            dn = rows[G[rows, j] < 0]
            if up.size and dn.size:
                iu = up[np.argmin(h[up] / G[up, j])]
                idn = dn[np.argmin(h[dn] / -G[dn, j])]
                lam[iu], lam[idn] = 1.0 / G[iu, j], -1.0 / G[idn, j]
                if _farkas_holds(G, h, lam, self.box0):
                    return False, None
        n = self.n
        out = self._solve(np.eye(n), -self.x0, G, h)
        if out is None:
            return None, wit
        sol, QPStatus = out
        if sol.status is QPStatus.OPTIMAL and sol.y is not None and np.all(np.isfinite(sol.y)):
            y = np.asarray(sol.y, dtype=float)
            if np.all(G @ y <= h + 1e-9 * (1.0 + np.abs(h))):
                return True, y
            return None, wit
        if sol.status is not QPStatus.INFEASIBLE:
            return None, wit
        # a Farkas vector candidate: the regularised dual of the projection of x0
        m = G.shape[0]
        th = h - G @ self.x0
        Hd = G @ G.T
        Hd[np.diag_indices(m)] += 1e-9 * (1.0 + float(np.trace(Hd)) / m)
        out = self._solve(Hd, th, -np.eye(m), np.zeros(m))
        if out is None:
            return None, wit
        sol, QPStatus = out
        if (sol.status is QPStatus.OPTIMAL and sol.y is not None
                and _farkas_holds(G, h, sol.y, self.box0)):
            return False, None
        return None, wit

    def ball_misses(self, G, h, wit, c, r) -> bool:
        """Whether the ball ``(c, r)`` (loosened) is proved to miss the polyhedron."""
        rr = r + self.ft
        if wit is not None:
            d = wit - c
            if float(d @ d) <= rr * rr:
                return False
        out = self._solve(np.eye(self.n), -c, G, h)
        if out is None:
            return False
        sol, QPStatus = out
        if sol.status is not QPStatus.OPTIMAL or sol.lam is None:
            return False
        lam = np.maximum(np.nan_to_num(np.asarray(sol.lam, dtype=float), nan=0.0, posinf=0.0,
                                       neginf=0.0), 0.0)
        # weak duality: dist(c, P)² >= 2 (lamᵀ(G c - h) - ½‖Gᵀlam‖²)
        g = G.T @ lam
        t1 = float(lam @ (G @ c - h))
        gg = 0.5 * float(g @ g)
        m, n = G.shape
        err = 4.0 * (m + n + 8) * 2.3e-16 * (gg + float(lam @ (np.abs(G) @ np.abs(c)
                                                                + np.abs(h))))
        val = t1 - gg - err
        return val > 0.0 and 2.0 * val > rr * rr * (1.0 + 1e-12)

    def box_in_ball(self, G, h, c, r) -> bool:
        """Whether the polyhedron's box lies inside the removed ball ``(c, r)`` (shrunk)."""
        lo, hi = _axis_box(G, h, self.box0)
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            return False
        far = np.maximum(np.abs(c - lo), np.abs(hi - c))
        return float(np.sqrt(far @ far)) * (1.0 + 1e-12) < r - self.ft

    # -- the formula ---------------------------------------------------------------------------
    def _rows(self, atoms):
        """Return the rows of the hyperplane atoms and the balls' bounding boxes in ``atoms``."""
        pb = self.pb
        Gs, hs = [], []
        lin = [a for a in atoms if a < pb.mh]
        if lin:
            Gs.append(self.Gall[lin])
            hs.append(self.hall[lin])
        for a in atoms:
            if pb.mh <= a < pb.n_atoms and pb.ssgn[a - pb.mh] > 0:
                s = a - pb.mh
                c, r = pb.C[s], pb.R[s] + self.ft
                Gs.append(np.vstack([np.eye(self.n), -np.eye(self.n)]))
                hs.append(np.concatenate([c + r, r - c]))
        return Gs, hs

    def atom_dead(self, a, G, h, wit):
        """Whether atom ``a`` is proved empty within the polyhedron ``G y <= h``."""
        pb = self.pb
        if G.shape[0] == 0:
            return False  # one atom alone (a half-space of unit normal, a ball, an outside)
        if a < pb.mh:
            ok, _ = self.feasible(np.vstack([G, self.Gall[a:a + 1]]),
                                  np.concatenate([h, self.hall[a:a + 1]]), wit)
            return ok is False
        s = a - pb.mh
        if pb.ssgn[s] > 0:
            Gs, hs = self._rows([a])
            G2, h2 = np.vstack([G] + Gs), np.concatenate([h] + hs)
            ok, w = self.feasible(G2, h2, wit)
            return ok is False or (ok is True and self.ball_misses(G, h, w, pb.C[s], pb.R[s]))
        return self.box_in_ball(G, h, pb.C[s], pb.R[s])

    def and_dead(self, v, G, h, wit, depth=0) -> bool:
        """Whether the intersection ``v`` is proved empty within ``G y <= h``.

        The dead members of its unions are recorded on the way.
        """
        pb = self.pb
        nl = pb.n_atoms
        kids = pb.kids[v - nl]
        atoms = [k for k in kids if k < nl]
        subs = [k for k in kids if k >= nl]
        Gs, hs = self._rows(atoms)
        G2, h2 = np.vstack([G] + Gs), np.concatenate([h] + hs)
        ok, wit = self.feasible(G2, h2, wit)
        if ok is False:
            return True
        for a in atoms:  # balls: the exact ball against the polyhedron
            if a >= pb.mh:
                s = a - pb.mh
                if pb.ssgn[s] > 0:
                    if ok is True and self.ball_misses(G2, h2, wit, pb.C[s], pb.R[s]):
                        return True
                elif self.box_in_ball(G2, h2, pb.C[s], pb.R[s]):
                    return True
        if depth > _PRE_DEPTH:
            return False
        promoted: set = set()
        for _ in range(4):
            grown = False
            for k in subs:
                if pb.ops[k - nl] == 0:
                    if self.and_dead(k, G2, h2, wit, depth + 1):
                        return True
                    continue
                live = self.or_live(k, G2, h2, wit, depth + 1)
                if not live:
                    return True
                if len(live) == 1 and k not in promoted:
                    c = live[0]
                    catoms = ([c] if c < nl else
                              [a for a in pb.kids[c - nl] if a < nl] if pb.ops[c - nl] == 0
                              else [])
                    Gs, hs = self._rows(catoms)
                    if Gs:
                        promoted.add(k)
                        G2, h2 = np.vstack([G2] + Gs), np.concatenate([h2] + hs)
                        grown = True
            if not grown:
                return False
            ok, wit = self.feasible(G2, h2, wit)
            if ok is False:
                return True
        return False

    def or_live(self, v, G, h, wit, depth) -> list:
        """Return the members of the union ``v`` not proved empty within ``G y <= h``."""
        pb = self.pb
        nl = pb.n_atoms
        dead = self.dead.setdefault(v, set())
        live = []
        for k in pb.kids[v - nl]:
            if k in dead:
                continue
            if k < nl:
                gone = self.atom_dead(k, G, h, wit)
            elif pb.ops[k - nl] == 0:
                gone = self.and_dead(k, G, h, wit, depth)
            else:
                gone = not self.or_live(k, G, h, wit, depth + 1)
            if gone:
                dead.add(k)
            else:
                live.append(k)
        return live

    def run(self) -> bool:
        """Presolve the member; ``True`` when something was proved empty."""
        pb = self.pb
        nl = pb.n_atoms
        z = np.zeros((0, self.n)), np.zeros(0)
        r = pb.root
        if r < nl:
            self.empty = self.atom_dead(r, z[0], z[1], None)
        elif pb.ops[r - nl] == 0:
            self.empty = self.and_dead(r, z[0], z[1], None)
        else:
            self.empty = not self.or_live(r, z[0], z[1], None, 0)
        return self.empty or any(self.dead.values())

    def reduced(self):
        """Return the member without its dead disjuncts, as a set tree."""
        return _set_tree(self.pb, self.pb.root, self.dead)


def _set_tree(pb: Problem, v: int, dead=None):
    """Return node ``v`` of ``pb``'s formula as a set tree (without ``dead[w]`` under ``w``)."""
    from ..sets.algebra import Complement, Intersection, Union
    from ..sets.ball import Ball
    from ..sets.halfspace import Halfspace

    nl = pb.n_atoms
    dead = dead or {}

    def atom(a):
        if a < pb.mh:
            hs = Halfspace(pb.A[a], float(pb.b[a]))
            return hs if pb.lsgn[a] > 0 else Complement(hs)
        s = a - pb.mh
        bl = Ball(pb.C[s], float(pb.R[s]))
        return bl if pb.ssgn[s] > 0 else Complement(bl)

    def build(v):
        if v < nl:
            return atom(v)
        j = v - nl
        dv = dead.get(v, ())
        kids = [build(k) for k in pb.kids[j] if k not in dv]
        if len(kids) == 1:
            return kids[0]
        return Intersection(*kids) if pb.ops[j] == 0 else Union(*kids)

    return build(v)


_DIST_MAX = 32  # members of a union below the root distributed over the root's other conjuncts
_DIST_ATOMS = 65536  # ... and the other conjuncts have at most this many atoms


def _distributed(pb: Problem):
    r"""Return the data of ``pb``'s root intersection distributed over one union, or ``None``.

    The kind: the root is an intersection ``U ∩ R_1 ∩ … ∩ R_m`` of exactly one union ``U`` of
    pieces (at most ``_DIST_MAX`` members, not all of them half-space atoms: those are a box's
    or a polytope's complement, which the searches branch on face by face) and conjuncts ``R_i``
    that hold no such union (atoms, and unions of half-space atoms). Then
    ``K = ∪_k (U_k ∩ R_1 ∩ … ∩ R_m)`` -- the same set, whose members
    (:func:`_run_distributed`) are searched one by one in the order of their bounds, each by
    the path its kind has (a ball minus boxes, a box minus boxes ...), and compiled only when
    they are searched (a far point's nearest member alone, as a rule). Cached on the problem.
    """
    c = pb.__dict__.get("_distributed")
    if c is not None:
        return c or None
    out = False
    nl = pb.n_atoms
    if pb.root >= nl and pb.ops[-1] == 0:
        def flat(w):  # an atom, or a union / intersection of half-space atoms
            return w < nl or all(k < pb.mh for k in pb.kids[w - nl])
        pieces = [k for k in pb.kids[-1] if k >= nl and pb.ops[k - nl] == 1 and not all(
            q < pb.mh for q in pb.kids[k - nl])]
        if len(pieces) == 1:
            u = pieces[0]
            ks = pb.kids[u - nl]
            rest = [k for k in pb.kids[-1] if k != u]
            size = sum(1 if k < nl else len(pb.kids[k - nl]) for k in rest)
            if (2 <= len(ks) <= _DIST_MAX and all(flat(k) for k in ks)
                    and all(flat(k) for k in rest) and rest and size <= _DIST_ATOMS):
                out = {"ks": list(ks), "rest": rest, "others": None, "members": {}}
    pb.__dict__["_distributed"] = out
    return out or None


def _dist_member(pb: Problem, d, i: int):
    """Compile member ``i`` of :func:`_distributed`'s union (cached); ``None``: not one."""
    m = d["members"].get(i)
    if m is None:
        from ..sets.algebra import Intersection
        from .tree import Compiled

        if d["others"] is None:
            d["others"] = [_set_tree(pb, k) for k in d["rest"]]
        try:
            cp = Compiled(Intersection(_set_tree(pb, d["ks"][i]), *d["others"]))
            m = cp.problem() if cp.constant is None else False
        except Exception:  # noqa: BLE001 - never expected; the set is then searched whole
            m = False
        d["members"][i] = m
    return m or None


def _run_distributed(pb: Problem, d, x, sh: _Shared, member: int, backend: str,
                     root_bound: float) -> None:
    """Search :func:`_distributed`'s members in the order of their formula bounds at ``x``.

    A member's bound is the largest of its parts' values (the distance to its piece of the
    union, and to each conjunct's relaxation); a member beyond the incumbent is neither
    compiled nor searched. If a member cannot be compiled on its own (the compiler folds it to
    a constant), the set is searched whole by the searches below (what the members searched so
    far found stays valid: each is a subset of the set).
    """
    V = pb.violations(x.reshape(1, -1))[:, 0]
    allv = pb.evaluate(np.maximum(V, 0.0), all_nodes=True)
    rest = max(float(allv[k]) for k in d["rest"])
    lbs = np.array([max(float(allv[k]), rest, root_bound) for k in d["ks"]])
    for i in np.argsort(lbs, kind="stable"):
        lb = float(lbs[i])
        if lb >= sh.cut():
            sh.pruned = min(sh.pruned, lb)
            continue
        sub = _dist_member(pb, d, int(i))
        if sub is None:
            _run_member(pb, x, sh, member, backend, root_bound, distribute=False)
            return
        _run_member(sub, x, sh, member, backend, lb)


def _run_split(cp, x, sh: _Shared, member: int, backend: str, root_bound: float,
               key=None) -> None:
    """Search the members of the compiled union ``cp`` in the order of their bounds."""
    rp = cp.problem()
    subs = [cp.problem(r) for r in rp.member_refs] if rp.is_or else [rp]
    if rp.is_or:
        V = rp.violations(x.reshape(1, -1))[:, 0]
        allv = rp.evaluate(np.maximum(V, 0.0), all_nodes=True)
        lbs = allv[np.asarray(rp.members, dtype=np.intp)]
    else:
        lbs = np.array([root_bound])
    for i in np.argsort(lbs, kind="stable"):
        sub = subs[i]
        if key is not None:
            sub.__dict__.setdefault("_search_cache", {})[key] = None
        lb = max(float(lbs[i]), root_bound)
        if lb >= sh.cut():
            sh.pruned = min(sh.pruned, lb)
            continue
        _run_member(sub, x, sh, member, backend, lb)


def _presolvable(pb: Problem) -> bool:
    """Whether a member gets the presolve: an intersection with a union below it.

    (A member of atoms alone has no disjunct to drop; its empty relaxation is closed by the
    search's own certificate.)
    """
    nl = pb.n_atoms
    return (pb.root >= nl and pb.ops[pb.root - nl] == 0 and nl <= _PRE_ATOMS
            and 2 <= pb.n_nodes <= _DISJ_NODES and len(pb.levels) <= _PRE_DEPTH)


def _presolved(pb: Problem, opts, backend: str, stats):
    """Return ``"empty"``, the reduced member (a :class:`~.tree.Compiled`) or ``None``."""
    from .tree import Compiled

    ps = _Presolve(pb, opts, backend, stats)
    if not ps.run():
        return None
    if ps.empty:
        return "empty"
    K = ps.reduced()
    try:
        return Compiled(K)
    except Exception:  # noqa: BLE001 - never expected; the member is then searched as it is
        return None


def _run_general(pb, x, sh: _Shared, member: int, backend: str, root_bound: float) -> None:
    """Run the general searches of a member, after its feasibility presolve when they are long.

    A member whose searches take more than ``_PRE_BUDGET`` nodes is presolved
    (:class:`_Presolve`, once per set: the result is kept on the problem) while its search
    waits; when the presolve changes nothing the search goes on, else the member is searched
    again from scratch (the incumbent kept, the abandoned searches' ledger entries dropped):
    not at all when it is proved empty, else without its empty disjuncts (a member that splits
    anew is searched member by member, in the order of their bounds).
    """
    cache = pb.__dict__.setdefault("_search_cache", {})
    key = ("presolve", sh.opts.feas_tol)
    pre = cache.get(key, False)
    if pre is False:
        if not _presolvable(pb) or sh.pre_budget is not None or sh.pre_hook is not None:
            pre = None
        else:
            def hook():
                cache[key] = _presolved(pb, sh.opts, backend, sh.stats)
                return cache[key] is not None

            floor, pruned = sh.floor, sh.pruned
            sh.pre_budget = sh.stats.nodes + _PRE_BUDGET
            sh.pre_hook = hook
            try:
                _run_searches(pb, x, sh, member, backend, root_bound)
                return
            except _PreBudget:
                sh.floor, sh.pruned = floor, pruned
            finally:
                sh.pre_budget = sh.pre_hook = None
            pre = cache[key]
    if pre is None:
        _run_searches(pb, x, sh, member, backend, root_bound)
        return
    if isinstance(pre, str):  # proved empty: nothing of the member is searched
        return
    _run_split(pre, x, sh, member, backend, root_bound, key)


# -- the plane: every active set of at most two boundaries, enumerated -------------------------

_PLANE_MAX = 64  # 2-D members with at most this many atoms: enumerated (pairs of boundaries)

def _plane_crossings(pb: Problem):
    """Return the usable boundaries of a 2-D member and their pairwise crossings (uncentred).

    A crossing of two boundaries does not depend on the point projected: it is computed once per
    set (line-line, line-circle, circle-circle; tangencies kept to the rounding) and only
    translated by each call of :func:`_run_plane`. Returns ``(lh, ls, A, b, C, R, Zx)``.
    """
    cache = pb.__dict__.setdefault("_search_cache", {})
    g = cache.get("plane")
    if g is not None:
        return g
    use = np.flatnonzero(pb.usable)
    mh = pb.mh
    lh, ls = use[use < mh], use[use >= mh] - mh
    A, b = pb.A[lh], pb.b[lh]
    C, R = pb.C[ls], pb.R[ls]
    pts = [np.zeros((0, 2))]
    # line-line
    if lh.size > 1:
        i, j = np.triu_indices(lh.size, 1)
        det = A[i, 0] * A[j, 1] - A[i, 1] * A[j, 0]
        ok = np.abs(det) > 1e-12
        i, j, det = i[ok], j[ok], det[ok]
        zx = (b[i] * A[j, 1] - b[j] * A[i, 1]) / det
        zy = (A[i, 0] * b[j] - A[j, 0] * b[i]) / det
        pts.append(np.c_[zx, zy])
    # line-circle: z = b a + s a_perp
    if lh.size and ls.size:
        i, j = np.repeat(np.arange(lh.size), ls.size), np.tile(np.arange(ls.size), lh.size)
        a = A[i]
        ap = np.c_[-a[:, 1], a[:, 0]]
        p0 = b[i, None] * a - C[j]
        bb = np.sum(p0 * ap, axis=1)
        cc = np.sum(p0 * p0, axis=1) - R[j] ** 2
        disc = bb * bb - cc
        tol = 1e-12 * (R[j] ** 2 + np.sum(p0 * p0, axis=1))
        ok = disc >= -tol
        sq = np.sqrt(np.maximum(disc[ok], 0.0))
        base = b[i[ok], None] * a[ok]
        for sg in (-1.0, 1.0):
            pts.append(base + (-bb[ok] + sg * sq)[:, None] * ap[ok])
    # circle-circle
    if ls.size > 1:
        i, j = np.triu_indices(ls.size, 1)
        d = C[j] - C[i]
        D = np.sqrt(np.sum(d * d, axis=1))
        ok = D > 1e-12 * (R[i] + R[j])
        i, j, d, D = i[ok], j[ok], d[ok], D[ok]
        a = (R[i] ** 2 - R[j] ** 2 + D * D) / (2.0 * D)
        h2 = R[i] ** 2 - a * a
        ok = h2 >= -1e-12 * (R[i] ** 2 + a * a)
        i, d, D, a = i[ok], d[ok], D[ok], a[ok]
        h = np.sqrt(np.maximum(h2[ok], 0.0))
        u = d / D[:, None]
        m = C[i] + a[:, None] * u
        up = np.c_[-u[:, 1], u[:, 0]]
        pts.append(m + h[:, None] * up)
        pts.append(m - h[:, None] * up)
    Zx = np.vstack(pts)
    Zx = Zx[np.all(np.isfinite(Zx), axis=1)]
    g = cache["plane"] = (lh, ls, A, b, C, R, Zx)
    return g


def _run_plane(pb: Problem, x, sh: _Shared, member: int) -> bool:
    r"""Project ``x`` onto a 2-D member by enumerating its candidate points; ``False``: not done.

    In the plane the nearest point ``y*`` is the nearest point of ``M(A)`` for the boundaries
    ``A`` through it (the module's argument): ``x`` itself (``A`` empty), the foot of ``x`` on one
    line or circle (every boundary of ``A`` the same curve; at a circle's centre every point of it
    is as near, and a few are taken, with the circle's crossings with every other boundary --
    the ends of its arcs in the member), or a crossing of two different boundaries. Every such
    point of the usable boundaries is computed (tangencies to the rounding kept; the crossings,
    which do not depend on ``x``, once per set by :func:`_plane_crossings`) and checked against
    the formula (the search's tolerances); the nearest member is the answer and its distance,
    less the rounding of the construction, the bound. With no member among the candidates
    nothing is concluded (``False``: the searches take the member).
    """
    lh, ls, A, b, C, R, Zx = _plane_crossings(pb)
    beta = b - A @ x
    Cc = C - x
    pts = [np.zeros((1, 2)), beta[:, None] * A]
    nc = np.sqrt(np.sum(Cc * Cc, axis=1))
    cen = nc <= 1e-12 * (R + 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        pts.append((Cc * (1.0 - R / np.where(cen, 1.0, nc))[:, None])[~cen])
    if cen.any():
        E = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
        for c, r in zip(Cc[cen], R[cen], strict=True):
            pts.append(c + r * E)
    pts.append(Zx - x)
    Z = np.vstack(pts)
    Z = Z[np.all(np.isfinite(Z), axis=1)]
    s = _Search(pb, x, sh, member, "closed-form")
    s._limits(0.0)
    sh.stats.closed_forms += 1
    # the candidates are checked nearest first, in growing chunks, until one is a member: every
    # candidate nearer than the answer is checked (the near-miss test below needs only those)
    d = np.sqrt(np.sum(Z * Z, axis=1))
    order = np.argsort(d, kind="stable")
    evs, ds = [], []
    lo, m, k = 0, 16, -1
    while lo < order.size:
        idx = order[lo:lo + m]
        V = s._viol(Z[idx])
        ok = pb.evaluate(V - s.tol[:, None]) <= 0.0
        evs.append(pb.evaluate(V))
        ds.append(d[idx])
        if ok.any():
            k = int(idx[int(np.argmax(ok))])
            break
        lo, m = lo + m, 4 * m
    if k < 0:
        return False
    U = float(d[k])
    scale = (1.0 + float(np.abs(x).max()) + float(np.abs(Z[k]).max())
             + float(np.abs(pb.C).max(initial=0.0)) + float(np.abs(pb.b).max(initial=0.0)))
    # a crossing near a tangency is computed to ~sqrt(eps) only: a candidate that misses the
    # member by less than that could stand for a nearer answer, and then nothing is concluded
    near = np.concatenate(evs) <= 1e-7 * scale
    if float(np.min(np.where(near, np.concatenate(ds), np.inf))) < U - sh.gap(U):
        return False
    lb = max(U * (1.0 - 1e-12) - 1e-13 * scale, 0.0)
    if U < sh.U:
        sh.U, sh.y, sh.ymember = U, Z[k].copy(), member
    if U - lb > sh.gap(U):  # a gap asked for below the construction's rounding: the searches
        return False        # take the member (with this incumbent)
    sh.pruned = min(sh.pruned, lb)
    return True


# -- boxes minus axis-aligned boxes: an exact dynamic programme over coordinates ----------------

_BOXDP_MAX = 14  # holes in the dynamic programme at most (2^k masks per coordinate)


def _boxdp_form(pb: Problem):
    """Return the per-coordinate data of an axis-aligned "box minus holes" formula, or ``None``.

    The kind: the root is an AND of axis-aligned half-spaces (the box ``B0``, any coordinate
    possibly unbounded) and of ORs of axis-aligned half-spaces (the closures of the complements
    of boxes, half-space unions ...), or one such OR alone. Returns ``(lo, hi, col, up, t,
    holes)``: ``B0 = [lo, hi]``; atom ``r`` of a hole is ``y[col[r]] <= t[r]`` when ``up[r]``,
    else ``y[col[r]] >= t[r]``; ``holes`` lists each OR's atoms. Cached on the problem.
    """
    c = pb.__dict__.get("_boxdp")
    if c is not None:
        return c or None
    form = False
    nl = pb.n_atoms
    if pb.ms == 0 and pb.mh and pb.n_nodes and pb.root >= nl:
        A = pb.A
        nz = np.count_nonzero(A, axis=1)
        col = np.argmax(np.abs(A), axis=1)
        a = A[np.arange(A.shape[0]), col]
        if np.all(nz == 1) and np.all(np.abs(a) == 1.0):
            up = pb.lsgn * a > 0          # lsgn·a·y_j <= lsgn·b  <=>  y_j <= t or y_j >= t
            t = a * pb.b                  # a = ±1: exact
            if pb.ops[-1] == 1:
                box, ors = [], [pb.root]
            else:
                kids = pb.kids[-1]
                box = [k for k in kids if k < nl]
                ors = [k for k in kids if k >= nl]
            holes = []
            ok = len(ors) == pb.n_nodes - (0 if pb.ops[-1] == 1 else 1)
            for v in ors:
                ks = pb.kids[v - nl]
                if pb.ops[v - nl] != 1 or any(k >= nl for k in ks):
                    ok = False
                    break
                holes.append(np.asarray(ks, dtype=np.intp))
            if ok and holes:
                n = pb.dim
                lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
                for r in box:
                    if up[r]:
                        hi[col[r]] = min(hi[col[r]], t[r])
                    else:
                        lo[col[r]] = max(lo[col[r]], t[r])
                form = (lo, hi, col, up, t, holes)
    pb.__dict__["_boxdp"] = form
    return form or None


def _boxdp_solve(form, x, act):
    """Exact ``min ‖y - x‖²`` over ``B0`` minus the holes ``act`` (indices into the form's holes).

    A point ``y`` of ``B0`` leaves a hole exactly when one of its atoms holds, and each atom
    involves one coordinate, so the problem separates given which coordinate leaves which hole.
    On coordinate ``j`` the holes left by ``y_j`` change only at the thresholds, so an optimal
    ``y_j`` is ``x_j`` clipped to ``B0`` or a threshold inside ``B0``'s range (within the
    interval of values leaving a given set of holes, the nearest one to ``x_j`` is an end of it
    or ``x_j`` itself). ``G[m]``, the least cost of the coordinates so far for leaving at least
    the holes of the mask ``m``, obeys ``G'[m] = min_c (w_c + G[m & ~S_c])`` over the candidates
    ``c`` of the next coordinate (cost ``w_c = (v_c - x_j)²``, holes left ``S_c``): exhaustive
    over the candidates, hence exact. Returns ``(y, dist²)`` (``y`` with its coordinates at the
    thresholds exactly), or ``None`` when no point of ``B0`` leaves every hole.
    """
    lo, hi, col, up, t, holes = form
    y = np.clip(x, lo, hi)
    k = len(act)
    if k == 0:
        dv = y - x
        return y, float(np.sum(dv * dv))
    full = (1 << k) - 1
    rows = [holes[i] for i in act]
    allr = np.concatenate(rows)
    bit = np.concatenate([np.full(r.size, 1 << b, dtype=np.int64) for b, r in enumerate(rows)])
    rc, rup, rt = col[allr], up[allr], t[allr]
    M = np.arange(1 << k, dtype=np.int64)
    G = np.full(1 << k, np.inf)
    G[0] = 0.0
    steps = []
    cols = np.unique(rc)
    other = np.ones(x.size, dtype=bool)
    other[cols] = False
    dv = y[other] - x[other]
    base = float(np.sum(dv * dv))
    for j in cols:
        sel = rc == j
        tj, uj, bj = rt[sel], rup[sel], bit[sel]
        cand = np.unique(np.concatenate(([y[j]], tj[(tj >= lo[j]) & (tj <= hi[j])])))
        sat = np.where(uj[None, :], cand[:, None] <= tj[None, :], cand[:, None] >= tj[None, :])
        S = np.bitwise_or.reduce(np.where(sat, bj[None, :], 0), axis=1)
        if not S.any():  # nothing to gain on this coordinate: y_j stays clipped
            base += float((y[j] - x[j]) ** 2)
            continue
        w = (cand - x[j]) ** 2
        T = w[:, None] + G[M[None, :] & ~S[:, None]]
        ch = np.argmin(T, axis=0)
        G = T[ch, M]
        steps.append((j, cand, S, ch))
    if not math.isfinite(G[full]):
        return None
    m = full
    for j, cand, S, ch in reversed(steps):
        c = ch[m]
        y[j] = cand[c]
        m &= ~int(S[c])
    if m:
        return None  # unreachable: G[full] finite means every hole is left
    return y, float(G[full]) + base


def _run_boxdp(pb, form, x, sh: _Shared, member: int):
    """Project ``x`` onto a "box minus axis-aligned holes" member by :func:`_boxdp_solve`.

    Constraint generation: the programme runs over the holes violated at ``x`` and then at
    each answer; its value is a lower bound (a relaxation: fewer holes), and an answer outside
    every hole -- checked with the formula itself, exactly -- is the member's nearest point.
    Returns ``None`` when the member is done (answer offered, its bound recorded, or it is
    empty), else the best lower bound found (more than ``_BOXDP_MAX`` holes would be needed).
    """
    lo, hi = form[0], form[1]
    if np.any(lo > hi):
        return None  # B0 is empty: so is the member
    nl = pb.n_atoms
    n = x.size
    vals = pb.evaluate(pb.violations(x.reshape(1, -1)), all_nodes=True)[:, 0]
    orv = np.array([nl + j for j, op in enumerate(pb.ops) if op == 1], dtype=np.intp)
    if pb.ops[-1] == 1:
        orv = np.array([pb.root], dtype=np.intp)
    act = sorted(int(i) for i in np.flatnonzero(vals[orv] > 0.0))
    lb = 0.0
    while len(act) <= _BOXDP_MAX:
        sh.stats.nodes += 1
        sh.stats.closed_forms += 1
        res = _boxdp_solve(form, x, act)
        if res is None:
            return None  # no point of B0 leaves these holes: the member is empty
        y, d2 = res
        # the programme's value: a lower bound on the member, rounding of its sums taken off
        lb = max(lb, math.sqrt(d2) * (1.0 - (n + 8) * 2.3e-16))
        if lb >= sh.cut():
            sh.pruned = min(sh.pruned, lb)
            return None
        vals = pb.evaluate(pb.violations(y.reshape(1, -1)), all_nodes=True)[:, 0]
        new = [i for i in np.flatnonzero(vals[orv] > 0.0) if i not in act]
        if vals[pb.root] <= 0.0 and not new:
            sh.offer_exact(y, x, lb, member)
            return None
        if not new:  # cannot happen: an answer violating no hole is in the member
            break
        act = sorted(act + [int(i) for i in new])
    return lb


# -- boxes minus axis-aligned boxes and balls: branching on the boxes, the balls solved exactly ---

_MIXED_DP_MAX = 10  # holes in a node's dynamic programme at most (its bound stays valid beyond)
_BOXDP_NODE_MAX = 10  # ... of a box minus more boxes than one programme takes (_BOXDP_MAX)
_BOXDP_LAG_MAX = 3  # ... when the Lagrangian bounds those nodes (the programme then mostly picks
#                     the hole to split: a small one is cheaper, and its trees no larger)


def _mixed_form(pb: Problem):
    r"""Return the data of a "box minus axis-aligned boxes and balls" formula, or ``None``.

    The kind: every hyperplane is axis-aligned; the root is an AND of hyperplane atoms (the box
    ``B0``), of sphere atoms (balls removed, or balls every point lies in) and of ORs of
    hyperplane atoms (the closures of the complements of boxes), with at least one sphere and
    one OR, and the box hull ``Q0`` of ``B0`` and the inner balls bounded. Returns a dict: the
    box programme's form (:func:`_boxdp_form`'s tuple with ``Q0``), the OR nodes' value
    indices, and a template :class:`~.tree.Problem` of ``Q0`` and every sphere atom (no OR),
    whose box rows :func:`_mixed_relaxation` moves to a node's box. Cached on the problem.
    """
    c = pb.__dict__.get("_mixed")
    if c is not None:
        return c or None
    form = False
    nl, mh = pb.n_atoms, pb.mh
    if pb.ms and mh and pb.n_nodes >= 2 and pb.root >= nl and pb.ops[-1] == 0:
        A = pb.A
        nz = np.count_nonzero(A, axis=1)
        col = np.argmax(np.abs(A), axis=1)
        a = A[np.arange(mh), col]
        kids = pb.kids[-1]
        ors = [k for k in kids if k >= nl]
        sph = [k - mh for k in kids if mh <= k < nl]
        ok = (np.all(nz == 1) and np.all(np.abs(a) == 1.0) and ors
              and len(ors) == pb.n_nodes - 1 and len(sph) == pb.ms)
        holes = []
        for v in ors if ok else ():
            ks = pb.kids[v - nl]
            if pb.ops[v - nl] != 1 or any(k >= mh for k in ks):
                ok = False
                break
            holes.append(np.asarray(ks, dtype=np.intp))
        if ok:
            n = pb.dim
            up = pb.lsgn * a > 0
            t = a * pb.b
            lo, hi = np.full(n, -np.inf), np.full(n, np.inf)
            for r in (k for k in kids if k < mh):
                if up[r]:
                    hi[col[r]] = min(hi[col[r]], t[r])
                else:
                    lo[col[r]] = max(lo[col[r]], t[r])
            for s in sph:
                if pb.ssgn[s] > 0:  # a ball every point lies in: its box, rounded outwards
                    lo = np.maximum(lo, np.nextafter(pb.C[s] - pb.R[s], -np.inf))
                    hi = np.minimum(hi, np.nextafter(pb.C[s] + pb.R[s], np.inf))
            if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo <= hi):
                inner = np.flatnonzero(pb.ssgn > 0)
                form = {"dp": (lo, hi, col, up, t, holes),
                        "ors": np.asarray(ors, dtype=np.intp), "tpl": False,
                        "inner": (pb.C[inner], pb.R[inner]) if inner.size else None}
    if form:
        form["pb"] = pb
    pb.__dict__["_mixed"] = form
    return form or None


def _mixed_template(pb: Problem, lo, hi):
    """Compile ``[lo, hi]`` with ``pb``'s sphere atoms; return it with its box rows."""
    from ..sets.algebra import Complement, Intersection
    from ..sets.ball import Ball
    from ..sets.box import Box
    from .tree import Compiled

    parts = [Box(lo, hi)]
    for s in range(pb.ms):
        b = Ball(pb.C[s], float(pb.R[s]))
        parts.append(b if pb.ssgn[s] > 0 else Complement(b))
    cp = Compiled(Intersection(*parts))
    if cp.constant is not None:
        return None
    q = cp.problem()
    n = pb.dim
    if q.mh != 2 * n or q.mand_lin.size != 2 * n or q.ms != pb.ms:
        return None  # the template was simplified: not the layout the nodes rely on
    col = np.argmax(np.abs(q.A), axis=1)
    if np.any(np.count_nonzero(q.A, axis=1) != 1) or np.any(q.A[np.arange(2 * n), col] != 1.0):
        return None
    upr = q.lsgn > 0
    iu, il = np.flatnonzero(upr), np.flatnonzero(~upr)
    if sorted(col[iu]) != list(range(n)) or sorted(col[il]) != list(range(n)):
        return None
    return q, iu, col[iu], il, col[il]


def _mixed_relaxation(form, qlo, qhi):
    """Move the template to the box ``[qlo, qhi]``: that box minus (and within) the balls."""
    import copy

    if form["tpl"] is False:  # compiled at the first node that needs it
        form["tpl"] = _mixed_template(form["pb"], form["dp"][0], form["dp"][1])
    if form["tpl"] is None:
        raise _Budget  # not the layout the nodes rely on: the searches take the member
    q, iu, cu, il, cl = form["tpl"]
    p = copy.copy(q)
    b = q.b.copy()
    b[iu] = qhi[cu]
    b[il] = qlo[cl]
    p.b = b
    p.h = p.lsgn[p.mand_lin] * b[p.mand_lin]
    p.__dict__.pop("_search_cache", None)
    p._hull_and_usable()
    return p


def _mixed_dp(pb, form, x, qlo, qhi, act, cap=_MIXED_DP_MAX):
    """Solve the box programme over ``[qlo, qhi]`` minus the holes, by constraint generation.

    Returns ``(y, dist², vals, holes used)`` (``vals``: every formula value at ``y``; its bound is
    valid however many holes it covered) or ``None`` when no point of the box leaves the
    holes (the node is empty).
    """
    lo, hi, col, up, t, holes = form["dp"]
    ors = form["ors"]
    dform = (qlo, qhi, col, up, t, holes)
    # holes the box lies outside of along one of their faces need no place in the programme
    act = [i for i in act if not np.any(np.where(up[holes[i]], qhi[col[holes[i]]] <= t[holes[i]],
                                                 qlo[col[holes[i]]] >= t[holes[i]]))]
    while True:
        res = _boxdp_solve(dform, x, act)
        if res is None:
            return None
        y, d2 = res
        vals = pb.evaluate(pb.violations(y.reshape(1, -1)), all_nodes=True)[:, 0]
        new = [int(i) for i in np.flatnonzero(vals[ors] > 0.0) if i not in act]
        room = cap - len(act)
        if not new or room <= 0:
            return y, d2, vals, act
        if len(new) > room:  # the deepest of them, up to the cap
            new = sorted(new, key=lambda i: -vals[ors[i]])[:room]
        act = sorted(act + new)


def _face_ball(x, C, R, j, t, up):
    r"""Bound ``min ‖y - x‖`` over each ball cut by the half-space ``y_j <= t`` (or ``>= t``).

    The balls are ``B(C_s, R_s)``; the half-space is ``y_j <= t`` when ``up``, else
    ``y_j >= t``. Each bound comes with the nearest point (closed form, exact up to rounding).

    The ball's nearest point ``p`` is the answer when it lies on the half-space's side; else the
    half-space is active at the answer (a convex problem whose constraint ``p`` violates), so
    the answer is the nearest point of the hyperplane's section of the ball, the ball of centre
    ``C_s`` with coordinate ``j`` set to ``t`` and radius ``sqrt(R_s² - (t - C_sj)²)``:
    ``dist² = (x_j - t)² + max(0, ‖x' - c'‖ - r')²`` with ``x'`` the point moved to the
    hyperplane. A ball the half-space misses gives ``inf``. The bounds are lowered by their
    rounding (the section's radius taken from an upper bound of its square, norms shrunk);
    near the switch between the two cases (``p`` within ``1e-12`` of the hyperplane) only the
    ball's own distance is used. Returns ``(bounds, points)`` (``points[s]`` the nearest point of
    ball ``s``'s relaxation, ``None`` where it is empty).
    """
    n = x.size
    eps = 2.3e-16
    sg = 1.0 if up else -1.0
    D = x[None, :] - C
    dn = np.sqrt(np.sum(D * D, axis=1))
    out = dn > R
    with np.errstate(invalid="ignore", divide="ignore"):
        P = np.where(out[:, None], C + (R / np.where(out, dn, 1.0))[:, None] * D, x[None, :])
    dball = np.maximum(dn * (1.0 - (n + 8) * eps) - R * (1.0 + 4 * eps), 0.0)
    bounds = dball.copy()
    pts = [P[s].copy() for s in range(C.shape[0])]
    s_off = sg * (C[:, j] - t)  # how far the centre lies beyond the hyperplane, on the wrong side
    scale = np.abs(C[:, j]) + abs(t) + R + 1.0
    for s in range(C.shape[0]):
        if s_off[s] - R[s] > 8 * eps * scale[s]:
            bounds[s], pts[s] = math.inf, None  # the ball lies beyond the hyperplane
            continue
        if sg * (P[s, j] - t) <= 1e-12 * scale[s]:
            continue  # the ball's nearest point is on the half-space's side (or too close to say)
        dj = t - C[s, j]
        r2hi = (R[s] * R[s] - dj * dj) + 4 * eps * (R[s] * R[s] + dj * dj)
        rp = math.sqrt(max(r2hi, 0.0)) * (1.0 + 2 * eps)
        xp = x.copy()
        xp[j] = t
        cp = C[s].copy()
        cp[j] = t
        v = xp - cp
        vn = float(np.sqrt(v @ v))
        inpl = max(vn * (1.0 - (n + 8) * eps) - rp, 0.0)
        dperp = abs(x[j] - t)
        bounds[s] = max(bounds[s], math.sqrt(dperp * dperp + inpl * inpl) * (1.0 - 8 * eps))
        r_true = math.sqrt(max(R[s] * R[s] - dj * dj, 0.0))
        y = xp if vn <= r_true else cp + (r_true * (1.0 - 4 * eps) / vn) * v
        y[j] = t
        pts[s] = y
    return bounds, pts


def _boxdp_branching(pb: Problem, form):
    """:func:`_run_mixed`'s data for a box minus boxes only (:func:`_boxdp_form`'s kind)."""
    nl = pb.n_atoms
    ors = [pb.root] if pb.ops[-1] == 1 else [k for k in pb.kids[-1] if k >= nl]
    lag = _lag_holes(pb, form)
    return {"dp": form, "ors": np.asarray(ors, dtype=np.intp), "tpl": None, "lag": lag,
            "mu": None if lag is None else np.zeros(lag[0].shape[0])}


_POLISH_ROUNDS = 2  # rounds of the incumbents' local search (_cover_polish)
_POLISH_ON = True
_POLISH_LAG = True  # ... also of the Lagrangian's minimiser, moved out of its holes
_POLISH_MISS = 32  # ... at every node until this many in a row gain nothing, then every 32nd
_POLISH_NEAR = 1.2  # ... of points within this factor of the incumbent's distance
_LAG_STEP = 1.0  # Polyak's step length toward the incumbent's squared distance
_LAG_ITERS = 24  # subgradient steps of the Lagrangian bound per node (multipliers carried over)
_LAG_NODE_MU = True  # ... from the node's parent (else from the node searched last)
_LAG_CHILD = True    # children bounded at the parent's multipliers before they are queued
_LAG_SIZE = 3_000_000  # (candidates × holes × coordinates) at most in one node's bound


def _lag_holes(pb: Problem, form):
    """Each hole as an open box ``(L, H)`` (``±inf`` where it has no face), or ``None``.

    Hole ``h`` is left along coordinate ``j`` exactly when ``y_j <= L[h, j]`` or
    ``y_j >= H[h, j]``. ``None`` when some hole has two atoms of one side on a coordinate, or
    both sides able to hold at once (``L >= H``): then one value of ``y_j`` could count twice
    in the Lagrangian below, which assumes it cannot.
    """
    c = pb.__dict__.get("_lag_holes")
    if c is not None:
        return c or None
    lo, hi, col, up, t, holes = form
    n = pb.dim
    L = np.full((len(holes), n), -np.inf)
    H = np.full((len(holes), n), np.inf)
    ok = True
    for i, r in enumerate(holes):
        for a in r:
            j = int(col[a])
            if up[a]:
                ok = ok and L[i, j] == -np.inf
                L[i, j] = t[a]
            else:
                ok = ok and H[i, j] == np.inf
                H[i, j] = t[a]
    ok = ok and bool(np.all(L < H))
    pb.__dict__["_lag_holes"] = (L, H) if ok else False
    return (L, H) if ok else None


def _lag_repair(form, x, y, qlo, qhi):
    """Move ``y`` (in ``Q``) out of the holes it is in, one face at a time: a member point or None.

    For the incumbent only: the hole ``y`` is deepest in is left through its nearest face
    inside ``Q``; at most one step per hole.
    """
    L, H = form["lag"]
    y = y.copy()
    for _ in range(L.shape[0]):
        inside = np.flatnonzero(((y > L) & (y < H)).all(axis=1))
        if inside.size == 0:
            return y
        h = int(inside[0])
        dl = np.where(L[h] >= qlo, y - L[h], np.inf)
        dh = np.where(H[h] <= qhi, H[h] - y, np.inf)
        jl, jh = int(np.argmin(dl)), int(np.argmin(dh))
        if not (math.isfinite(dl[jl]) or math.isfinite(dh[jh])):
            return None
        if dl[jl] <= dh[jh]:
            y[jl] = L[h, jl]
        else:
            y[jh] = H[h, jh]
    return None


def _cover_polish(L, H, x, y, lo, hi, rounds=_POLISH_ROUNDS):
    """Improve a point ``y`` of ``B0 = [lo, hi]`` that leaves every hole (a local search).

    Hole ``h`` is the open box ``∏_j (L[h, j], H[h, j])``; ``y`` leaves it along coordinate
    ``j`` when ``y_j <= L[h, j]`` or ``y_j >= H[h, j]``. Two moves, repeated while they gain:
    *shrink* a coordinate to the value nearest ``x_j`` that still leaves the holes it alone
    leaves, and *swap*: put a coordinate back at ``x_j`` (clipped to ``B0``) and leave the holes
    that only it left by moving one other coordinate (to its nearest value that leaves those and
    its own), when that costs less than it saves. Candidate values are ``x_j`` and the faces
    (the inner minimum of any such choice is at one of them). Returns the point (every hole
    still left, inside ``B0``) or ``None`` when ``y`` does not leave every hole. For incumbents
    only: the caller checks membership before offering it.
    """
    k, n = L.shape
    y = y.copy()
    C = (y[None, :] <= L) | (y[None, :] >= H)
    cnt = C.sum(axis=1)
    if np.any(cnt == 0):
        return None
    xc = np.clip(x, lo, hi)

    def nearest(need):  # (k, n) bool: per coordinate, the nearest value leaving `need`
        Ln = np.where(need, L, np.inf)
        Hn = np.where(need, H, -np.inf)
        u, d = xc.copy(), xc.copy()
        for _ in range(k + 1):  # up: past every needed interval holding u (closed faces)
            inn = (Ln < u) & (u < Hn)
            if not inn.any():
                break
            u = np.maximum(u, np.where(inn, Hn, -np.inf).max(axis=0))
        for _ in range(k + 1):  # down, likewise
            inn = (Ln < d) & (d < Hn)
            if not inn.any():
                break
            d = np.minimum(d, np.where(inn, Ln, np.inf).min(axis=0))
        cu = np.where(u <= hi, (u - x) ** 2, np.inf)
        cd = np.where(d >= lo, (d - x) ** 2, np.inf)
        down = cd < cu
        return np.where(down, d, u), np.where(down, cd, cu)

    def near1(j, nd):  # nearest(...) on coordinate j alone, needing the holes `nd`
        Lj, Hj = L[nd, j], H[nd, j]
        u = d = float(xc[j])
        for _ in range(Lj.size + 1):
            inn = (Lj < u) & (u < Hj)
            if not inn.any():
                break
            u = float(Hj[inn].max())
        for _ in range(Lj.size + 1):
            inn = (Lj < d) & (d < Hj)
            if not inn.any():
                break
            d = float(Lj[inn].min())
        cu = (u - x[j]) ** 2 if u <= hi[j] else math.inf
        cd = (d - x[j]) ** 2 if d >= lo[j] else math.inf
        return (d, cd) if cd < cu else (u, cu)

    def setc(j, v):
        nonlocal cnt
        y[j] = v
        nc = (v <= L[:, j]) | (v >= H[:, j])
        cnt = cnt + nc.astype(np.intp) - C[:, j].astype(np.intp)
        C[:, j] = nc

    for _ in range(rounds):
        gained = False
        # shrink: every coordinate at once would interact, so one at a time (largest first)
        for j in np.argsort(-(y - x) ** 2, kind="stable").tolist():
            v, c = near1(j, C[:, j] & (cnt == 1))
            if c < (y[j] - x[j]) ** 2:
                setc(j, v)
                gained = True
        # swap
        for j in np.argsort(-(y - x) ** 2, kind="stable"):
            saved = (y[j] - x[j]) ** 2 - (xc[j] - x[j]) ** 2
            if saved <= 0.0:
                continue
            nc = (xc[j] <= L[:, j]) | (xc[j] >= H[:, j])
            cnt2 = cnt - C[:, j] + nc
            lost = cnt2 == 0
            if not lost.any():
                setc(j, xc[j])
                gained = True
                continue
            need = (C & (cnt2 == 1)[:, None]) | lost[:, None]
            v, c = nearest(need)
            delta = c - (y - x) ** 2
            delta[j] = np.inf
            j2 = int(np.argmin(delta))
            if delta[j2] < saved * (1.0 - 1e-12):
                setc(j, xc[j])
                setc(j2, v[j2])
                gained = True
        if not gained:
            break
    if np.any(cnt == 0):
        return None
    return y


def _lag_data(form):
    """Every face of every hole as a candidate value, with how many holes each one leaves.

    ``V`` (``2k × n``: row ``h`` is hole ``h``'s lower faces ``L[h]``, row ``k + h`` its upper
    faces ``H[h]``; ``±inf`` where it has none, ``fin`` marks the others). The value ``v`` taken
    by ``y_j`` leaves hole ``h`` when ``v <= L[h, j]`` or ``v >= H[h, j]`` (never both: ``L <
    H``), so the multipliers of the holes it leaves sum to ``Σ_{L[h,j] >= v} μ_h +
    Σ_{H[h,j] <= v} μ_h``: prefix sums of ``μ`` over the holes sorted by ``L[:, j]``
    (descending) and by ``H[:, j]`` (ascending), taken at the counts of holes on each side of
    every candidate (computed once, exactly, and kept as flat indices). Cached.
    """
    c = form.get("lagd")
    if c is None:
        L, H = form["lag"]
        k, n = L.shape
        if 2 * k * k * n > 16 * _LAG_SIZE:
            c = False
        else:
            V = np.vstack([L, H])
            fin = np.isfinite(V)
            oL = np.argsort(-L, axis=0, kind="stable")
            oH = np.argsort(H, axis=0, kind="stable")
            cL = np.zeros((2 * k, n), dtype=np.intp)
            cH = np.zeros((2 * k, n), dtype=np.intp)
            for j in range(n):  # counts by exact comparisons (sorted values, right-hand ties)
                Ld = np.sort(-L[:, j])   # ascending -L: L[h] >= v  <=>  -L[h] <= -v
                Ha = np.sort(H[:, j])
                cL[:, j] = np.searchsorted(Ld, -V[:, j], side="right")
                cH[:, j] = np.searchsorted(Ha, V[:, j], side="right")
            # flat indices into the (k + 1, 2n) prefix sums: count, then coordinate and side
            j = np.arange(n)[None, :]
            c = (V, fin, np.hstack([oL, oH]), cL * (2 * n) + j, cH * (2 * n) + n + j)
        form["lagd"] = c
    return c or None


def _lag_pen(mu, data):
    """``Σ_h μ_h e_hj(V[c, j])`` for every candidate (see :func:`_lag_data`)."""
    o, iL, iH = data[2], data[3], data[4]
    S = np.empty((o.shape[0] + 1, o.shape[1]))  # per coordinate and side: 0, prefix sums
    S[0] = 0.0
    # down the columns (one vector add per hole: faster than along rows, the same sums)
    mu[o].cumsum(axis=0, out=S[1:])
    return S.take(iL) + S.take(iH)


def _lag_bound(form, x, qlo, qhi, target, mu_all=None, keep=False):
    r"""Bound ``min ‖y - x‖²`` over the box ``Q = [qlo, qhi]`` minus the holes (Lagrangian).

    Every point ``y`` of ``Q`` that leaves every hole has, for each hole ``h`` meeting ``Q``,
    ``Σ_j e_hj(y_j) >= 1`` (``e_hj = 1`` when ``y_j`` leaves ``h`` along coordinate ``j``), so
    for any ``μ >= 0``
    ``‖y - x‖² >= Σ_h μ_h + Σ_j min_{v ∈ [qlo_j, qhi_j]} ((v - x_j)² - Σ_h μ_h e_hj(v))``
    (weak duality: each added term ``μ_h (1 - Σ_j e_hj)`` is at most 0). On a coordinate the
    penalty is constant between thresholds and largest at them (the faces are closed), so the
    inner minimum is attained at ``x_j`` clipped to ``Q`` or at a face inside ``Q``: evaluated
    exactly over those candidates (every face of every hole, :func:`_lag_data`, those inside
    ``Q``). ``μ`` (zero on the holes ``Q`` misses) is improved by subgradient steps toward
    ``target`` (the incumbent's squared distance, finite), from ``mu_all`` (default
    ``form["mu"]``; updated to the best multipliers: any ``μ >= 0`` is valid). Returns
    ``(bound, y)``: the best value less its rounding (sums of at most ``k + n`` terms), and a
    candidate point that leaves every hole meeting ``Q`` (or ``None``); with ``keep``, also the
    data :func:`_lag_child` bounds sub-boxes of ``Q`` with (``None`` when there is none).
    """
    L, H = form["lag"]
    if mu_all is None:
        mu_all = form["mu"]
    Rm = ((L < qhi) & (H > qlo)).all(axis=1)  # holes meeting Q
    n = x.size
    k = int(Rm.sum())
    data = _lag_data(form)
    if k == 0 or data is None:
        return (0.0, None, None) if keep else (0.0, None)
    V, fin = data[0], data[1]
    K = L.shape[0]
    valid = fin & (V >= qlo) & (V <= qhi)
    Vs = np.where(valid, V, 0.0)
    w0 = np.where(valid, (Vs - x) ** 2, np.inf)
    c = np.clip(x, qlo, qhi)
    ec = ((c[None, :] <= L) | (c[None, :] >= H)).astype(float)  # (h, j): the clip's holes left
    wc = (c - x) ** 2
    mu = np.where(Rm, mu_all, 0.0)
    cols = np.arange(n)
    best, yfeas, st = -np.inf, None, None
    eps = 2.3e-16
    for _ in range(_LAG_ITERS):
        pen = _lag_pen(mu, data)
        W = w0 - pen
        arg = np.argmin(W, axis=0)
        val = W[arg, cols]
        pc = mu @ ec
        use = wc - pc <= val  # the clip point is the coordinate's minimiser
        val = np.where(use, wc - pc, val)
        tot = float(mu.sum())
        Lv = tot + float(val.sum())
        # rounding: every term is a sum of at most k + 2 roundings of magnitudes below these
        mag = tot + float(np.where(use, wc + pc, w0[arg, cols] + pen[arg, cols]).sum())
        Lv -= 8 * eps * (K + n + 4) * mag
        yv = np.where(use, c, Vs[arg, cols])
        # (h,): how many coordinates of the minimiser leave each hole
        cover = ((yv <= L) | (yv >= H)).sum(axis=1)
        g = np.where(Rm, 1.0 - cover, 0.0)
        if Lv > best:
            best = Lv
            mu_all[:] = mu
            if keep:
                st = (mu, valid, w0, pen)
        if yfeas is None and g.max() <= 0.0:
            yfeas = yv
        if Lv >= target:
            break
        gg = float(g @ g)
        if gg == 0.0 or not math.isfinite(target):
            break
        mu = np.maximum(0.0, mu + (_LAG_STEP * (target - Lv) / gg) * g)  # Polyak's step
    if keep:
        return max(best, 0.0), yfeas, st
    return max(best, 0.0), yfeas


def _lag_point(form, st, x, qlo, qhi):
    """Return the minimiser of :func:`_lag_bound`'s Lagrangian at ``Q``'s best multipliers.

    A point of ``Q``, usually inside some holes: a start for the incumbents' repair.
    """
    mu, valid, w0, pen = st
    L, H = form["lag"]
    V = form["lagd"][0]
    n = x.size
    c = np.clip(x, qlo, qhi)
    ec = (c[None, :] <= L) | (c[None, :] >= H)
    W = np.where(valid, w0 - pen, np.inf)
    arg = np.argmin(W, axis=0)
    cols = np.arange(n)
    use = (c - x) ** 2 - mu @ ec <= W[arg, cols]
    return np.where(use, c, V[arg, cols])


def _lag_child(form, st, x, nlo, nhi):
    """Bound ``min ‖y - x‖²`` over a box ``[nlo, nhi]`` inside ``Q`` minus the holes.

    :func:`_lag_bound`'s Lagrangian at ``Q``'s best multipliers (one pass, no steps), less its
    rounding.

    The inner minimum on coordinate ``j`` is over ``Q``'s candidates within ``[nlo_j, nhi_j]``
    and the box's own clip of ``x_j``, evaluated here; the multipliers of holes the box misses
    stay valid (every point of the box leaves them).
    """
    mu, valid, w0, pen = st
    L, H = form["lag"]
    V = form["lagd"][0]
    n = x.size
    K = L.shape[0]
    eps = 2.3e-16
    c = np.clip(x, nlo, nhi)
    ec = (c[None, :] <= L) | (c[None, :] >= H)  # (h, j)
    pc = mu @ ec  # the clip's penalty per coordinate
    wc = (c - x) ** 2
    ok = valid & (V >= nlo) & (V <= nhi)
    W = np.where(ok, w0 - pen, np.inf)
    arg = np.argmin(W, axis=0)
    cols = np.arange(n)
    val = W[arg, cols]
    use = wc - pc <= val
    vals = np.where(use, wc - pc, val)
    tot = float(mu.sum())
    Lv = tot + float(vals.sum())
    mag = tot + float(np.where(use, wc, w0[arg, cols]).sum()) + float(
        np.where(use, pc, pen[arg, cols]).sum())
    return max(Lv - 8 * eps * (K + n + 4) * mag, 0.0)


def _lag_columns(form, st, x, js, lo, hi):
    """:func:`_lag_child`'s terms of single coordinates, each over its own range.

    The Lagrangian at fixed multipliers separates over coordinates, so a box that differs from
    another on one coordinate needs that coordinate's term only. Entry ``e`` is coordinate
    ``js[e]`` over ``[lo[e], hi[e]]`` (inside ``Q``). Returns ``(val, mag)`` per entry: the
    inner minimum and the magnitude its rounding is bounded with (:func:`_lag_child` sums them,
    with ``Σ μ``, into its value and margin).
    """
    mu, valid, w0, pen = st
    L, H = form["lag"]
    V = form["lagd"][0]
    xj = x[js]
    c = np.clip(xj, lo, hi)
    pc = mu @ ((c[None, :] <= L[:, js]) | (c[None, :] >= H[:, js]))
    wc = (c - xj) ** 2
    Vj = V[:, js]
    w0j, pj = w0[:, js], pen[:, js]
    W = np.where(valid[:, js] & (Vj >= lo) & (Vj <= hi), w0j - pj, np.inf)
    arg = np.argmin(W, axis=0)
    cols = np.arange(js.size)
    val = W[arg, cols]
    use = wc - pc <= val
    return (np.where(use, wc - pc, val),
            np.where(use, wc + pc, w0j[arg, cols] + pj[arg, cols]))


def _lag_split(form, st, x, qlo, qhi, fj, ft, fup):
    """:func:`_lag_child` at every child of a split of ``Q`` along a hole's faces, at once.

    The faces ``(fj[i], ft[i], fup[i])`` in the split's order: child ``i`` is the running box
    (``Q`` narrowed to the closed other side of every face before ``i``) narrowed beyond face
    ``i`` on coordinate ``fj[i]``. So each child differs from the running box on one
    coordinate, and the running box from ``Q`` on the coordinates of earlier faces: every term
    needed is one coordinate's over one range, evaluated in one batch
    (:func:`_lag_columns`); each child's bound is then its ``n`` terms summed afresh with
    :func:`_lag_child`'s margin. Returns the bound per face (``-inf`` where the child is
    empty or the split ended before it: the running box emptied).
    """
    n = x.size
    m = len(fj)
    clo, chi = qlo.copy(), qhi.copy()
    ej, elo, ehi = list(range(n)), list(qlo), list(qhi)  # Q's own terms first
    kid = [-1] * m  # entry of child i's term
    run = [-1] * m  # entry of the running box's term on fj[i] after face i
    for i in range(m):
        j, tr = int(fj[i]), float(ft[i])
        a, b = clo[j], chi[j]
        if fup[i]:
            b = min(b, tr)
        else:
            a = max(a, tr)
        if a <= b:
            kid[i] = len(ej)
            ej.append(j), elo.append(a), ehi.append(b)
        if fup[i]:
            clo[j] = max(clo[j], tr)
        else:
            chi[j] = min(chi[j], tr)
        if clo[j] > chi[j]:
            break
        run[i] = len(ej)
        ej.append(j), elo.append(clo[j]), ehi.append(chi[j])
    val, mag = _lag_columns(form, st, x, np.asarray(ej, dtype=np.intp), np.asarray(elo),
                            np.asarray(ehi))
    tot = float(st[0].sum())
    K = form["lag"][0].shape[0]
    out = np.full(m, -np.inf)
    cv, cm = val[:n].copy(), mag[:n].copy()
    for i in range(m):
        j = int(fj[i])
        if kid[i] >= 0:
            v, g = cv.copy(), cm.copy()
            v[j], g[j] = val[kid[i]], mag[kid[i]]
            Lv = tot + float(v.sum())
            mg = tot + float(g.sum())
            out[i] = max(Lv - 8 * 2.3e-16 * (K + n + 4) * mg, 0.0)
        if run[i] < 0:
            break
        cv[j], cm[j] = val[run[i]], mag[run[i]]
    return out


def _run_mixed(pb, form, x, sh: _Shared, member: int, backend: str, root_bound: float):
    r"""Project ``x`` onto a "box minus axis-aligned boxes and balls" member (exact).

    Best-first branch and bound over axis-aligned boxes ``Q`` (the root: ``Q0``). A node's
    lower bounds are two relaxations of ``Q ∩ K``, each a superset of it: ``Q`` minus the box
    holes, solved exactly by the box programme (:func:`_boxdp_solve`), and ``Q`` minus the
    balls, solved by the active-set search on its own (:class:`_Search` on the template moved
    to ``Q``, the incumbent as its cut-off); the node's bound is the larger. A relaxation's
    answer that lies in ``K`` is ``Q ∩ K``'s nearest point, and the node is closed. Otherwise
    the balls' answer lies in a box hole ``H`` (or the node is left unresolved), and ``Q`` is
    split along ``H``'s faces into boxes outside ``H`` whose union is ``Q`` minus the open
    ``H``: child ``k`` is ``Q`` ∩ (beyond face ``k``) ∩ (the closed other sides of the faces
    before it), so the children are disjoint but for faces and every point of ``Q ∩ K`` is in
    one of them. A hole is split at most once on a path, so the tree is finite; its leaves'
    bounds go into the ledger exactly as the search's do. Without balls (a box minus more
    boxes than one programme takes) the programme's answer, which lies in a hole it had no
    room for, picks the hole to split.
    """
    lo, hi, col, up, t, holes = form["dp"]
    ors = form["ors"]
    n = x.size
    top = _Search(pb, x, sh, member, backend)  # the member's formula and tolerances
    tolv = top.tol
    cap = (_MIXED_DP_MAX if form["tpl"] is not None else
           _BOXDP_LAG_MAX if form.get("lag") is not None else _BOXDP_NODE_MAX)
    inner = form.get("inner")
    lag = form["tpl"] is None and form.get("lag") is not None
    heap = [(root_bound, 0, lo.copy(), hi.copy(), [], form["mu"] if lag else None)]
    seq = 0

    miss = [0]  # Lagrangian points repaired since the last that improved the incumbent

    def offer(yq):  # a point leaving every hole: polished (near the incumbent), then offered
        if yq is None:
            return
        if _POLISH_ON and float((yq - x) @ (yq - x)) < (_POLISH_NEAR * sh.U) ** 2:
            yp = _cover_polish(form["lag"][0], form["lag"][1], x, yq, lo, hi)
            if yp is not None and pb.evaluate(pb.violations(yp.reshape(1, -1)))[0] <= 0.0:
                yq = yp
        if pb.evaluate(pb.violations(yq.reshape(1, -1)))[0] <= 0.0:
            sh.offer_point(yq, x, member)

    shrink = 1.0 - (n + 8) * 2.3e-16  # the rounding of the programme's sums
    while heap:
        bnd, _, qlo, qhi, act, mu = heapq.heappop(heap)
        if bnd >= sh.cut():
            sh.pruned = min(sh.pruned, bnd)
            return
        top._limits(bnd)
        sh.stats.closed_forms += 1
        lst = None
        if lag and math.isfinite(sh.U):  # boxes only: every hole at once, through multipliers
            mu = mu.copy() if _LAG_NODE_MU else form["mu"]  # from the parent's best ones
            lq, yq, lst = _lag_bound(form, x, qlo, qhi, sh.U * sh.U, mu, keep=True)
            offer(yq)
            if _POLISH_LAG and lst is not None and (miss[0] < _POLISH_MISS
                                                     or miss[0] % _POLISH_MISS == 0):
                u0 = sh.U
                offer(_lag_repair(form, x, _lag_point(form, lst, x, qlo, qhi), lo, hi))
                miss[0] = 0 if sh.U < u0 else miss[0] + 1
            else:
                miss[0] += 1
            bnd = max(bnd, math.sqrt(lq))
            if bnd >= sh.cut():
                sh.pruned = min(sh.pruned, bnd)
                continue
        res = _mixed_dp(pb, form, x, qlo, qhi, act, cap)
        if res is None:
            continue  # no point of Q leaves the holes
        y, d2, vals, act = res
        lb = max(bnd, math.sqrt(d2) * shrink)
        if lb >= sh.cut():
            sh.pruned = min(sh.pruned, lb)
            continue
        if vals[pb.root] <= 0.0:  # the programme's answer is in K: Q ∩ K's nearest point
            sh.offer_exact(y, x, lb, member)
            continue
        if form["tpl"] is None:  # boxes only: the answer lies in a hole it had no room for
            if lag:  # the programme's answer moved out of its other holes: an incumbent
                offer(_lag_repair(form, x, y, qlo, qhi))
            yv, allv = y, vals
        else:  # the balls over Q, exactly (within the gap), with the incumbent as cut-off
            sub = _Shared(sh.opts, n)
            sub.stats, sub.deadline, sub.U = sh.stats, sh.deadline, sh.U
            try:
                _Search(_mixed_relaxation(form, qlo, qhi), x, sub, member, backend).run(lb)
            except _Stop:
                sh.open_lb = min(bnd, heap[0][0] if heap else math.inf)
                raise
            sh.floor = min(sh.floor, sub.floor)
            if sub.y is None:  # nothing in the relaxation beats the incumbent (minus the gap)
                sh.pruned = min(sh.pruned, sub.pruned)
                continue
            lb = max(lb, min(sub.U, sub.floor, sub.pruned))
            yc = sub.y
            V = top._viol(yc.reshape(1, -1))
            allv = pb.evaluate(V - tolv[:, None], all_nodes=True)[:, 0]
            if allv[pb.root] <= 0.0:  # in K (the search's tolerances): the node's nearest point
                top._offer(yc.reshape(1, -1), V)
                sh.pruned = min(sh.pruned, lb)
                continue
            yv = yc + x
        inside = np.flatnonzero(allv[ors] > 0.0)
        if inside.size == 0:  # outside every hole yet not in K: leave it unresolved
            sh.floor = min(sh.floor, lb)
            sh.stats.unknown_nodes += 1
            continue
        i = int(inside[np.argmax(allv[ors[inside]])])
        rows = holes[i]
        gap = np.where(up[rows], yv[col[rows]] - t[rows], t[rows] - yv[col[rows]])
        clo, chi = qlo.copy(), qhi.copy()
        order = rows[np.argsort(gap, kind="stable")]
        lsb = None  # the children's Lagrangian bounds, made at the first child that needs them
        for fi, r in enumerate(order):
            j, tr = int(col[r]), float(t[r])
            nlo, nhi = clo.copy(), chi.copy()
            if up[r]:
                nhi[j] = min(nhi[j], tr)
            else:
                nlo[j] = max(nlo[j], tr)
            if nlo[j] <= nhi[j]:
                dv = np.clip(x, nlo, nhi) - x
                cb = max(lb, float(np.sqrt(dv @ dv)) * shrink)
                if inner is not None and cb < sh.cut():  # the inner balls cut by the face
                    fb, fp = _face_ball(x, inner[0], inner[1], j, tr, bool(up[r]))
                    s = int(np.argmax(fb))
                    cb = max(cb, float(fb[s]))
                    yf = fp[s]
                    if (cb < sh.cut() and yf is not None and np.all(yf >= nlo)
                            and np.all(yf <= nhi)):
                        # the relaxation's nearest point lies in the child: if it is in K,
                        # it is the child's nearest point and the child is closed
                        yc = (yf - x).reshape(1, -1)
                        if top._offer(yc):
                            sh.pruned = min(sh.pruned, cb)
                            sh.stats.closed_forms += 1
                            cb = math.inf
                if lst is not None and _LAG_CHILD and cb < sh.cut():  # the parent's multipliers
                    if lsb is None:
                        lsb = _lag_split(form, lst, x, qlo, qhi, col[order], t[order], up[order])
                    cb = max(cb, math.sqrt(lsb[fi]))
                if cb < sh.cut():
                    seq += 1
                    heapq.heappush(heap, (cb, seq, nlo, nhi, act, mu))
                elif math.isfinite(cb):
                    sh.pruned = min(sh.pruned, cb)
            if up[r]:  # the later children lie on the closed other side of this face
                clo[j] = max(clo[j], tr)
            else:
                chi[j] = min(chi[j], tr)
            if clo[j] > chi[j]:
                break


def _perp_norms(rows, N):
    """``‖(I - NNᵀ) a‖`` for unit rows ``a`` (and ``rows @ N``), exact where it is small."""
    if N.shape[1] == 0:
        return np.sqrt(np.sum(rows * rows, axis=1)), None
    RN = rows @ N
    e2 = np.sum(rows * rows, axis=1) - np.sum(RN * RN, axis=1)
    eta = np.sqrt(np.maximum(e2, 0.0))
    small = np.flatnonzero(e2 < 1e-6)
    if small.size:
        Ap = rows[small] - RN[small] @ N.T
        eta[small] = np.sqrt(np.sum(Ap * Ap, axis=1))
    return eta, RN


def _vertex_cut(UA, tA, tT, gh, base, rho):
    r"""Bound ``base + 2 ĝ·w`` over the sphere ``‖w‖ = ρ`` near a vertex of ``UA w <= tA``.

    With ``d`` independent rows ``G`` of ``UA`` at the vertex ``v = G⁻¹τ`` (strictly inside the
    ball), every point of the polyhedron is ``w = v + Eλ`` with ``E = -G⁻¹`` and slacks
    ``λ = τ - G w >= 0``. Let ``t_i`` be where edge ``i`` meets the sphere (slightly
    shortened). If ``Σ λ_i / t_i < 1``, ``w`` is a convex combination of ``v`` and the points
    ``v + t_i E_i``, all inside the open ball, so not on the sphere (Tuy's concavity cut).
    Hence on the sphere ``ℓ(w) = ℓ(v) + c·λ >= ℓ(v) + min_i c_i t_i`` when every edge rate
    ``c_i = 2 ĝ·E_i >= 0``. Returns ``(bound on ℓ, the edge points on the sphere)`` or ``None``;
    the bound uses the loosened offsets ``tA``, the points the exact ones ``tT``.
    """
    d = gh.size
    # d independent rows, greedily
    keep, Qr = [], np.zeros((d, 0))
    for i in range(UA.shape[0]):
        u = UA[i] - Qr @ (Qr.T @ UA[i]) if Qr.shape[1] else UA[i].copy()
        nu = float(np.sqrt(u @ u))
        if nu > 1e-8:
            keep.append(i)
            Qr = np.concatenate([Qr, (u / nu)[:, None]], axis=1)
            if len(keep) == d:
                break
    if len(keep) < d:
        return None
    G, tau = UA[keep], tA[keep]
    try:
        Gi = np.linalg.inv(G)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(Gi)):
        return None
    v = Gi @ tau
    E = -Gi  # columns: the edges
    vv = float(v @ v)
    if vv >= rho * rho * (1.0 - 1e-12):
        return None
    c = 2.0 * (gh @ E)
    cs = 2.0 * float(np.sqrt(gh @ gh)) * np.sqrt(np.sum(E * E, axis=0))
    if np.any(c < -1e-12 * cs):
        return None  # not the relaxation's minimiser along every edge: no bound from here
    c = np.maximum(c, 0.0)
    a = np.sum(E * E, axis=0)
    b = 2.0 * (v @ E)
    disc = b * b - 4.0 * a * (vv - rho * rho)
    t = (-b + np.sqrt(np.maximum(disc, 0.0))) / (2.0 * a)
    ts = t * (1.0 - 1e-9)
    lv = base + 2.0 * float(gh @ v)
    val = lv + float(np.min(c * ts))
    val -= 1e-12 * (abs(base) + abs(lv) + float(np.max(c * ts)))
    v = Gi @ tT[keep]  # the candidates from the exact rows (the loosened ones leave them)
    vv = float(v @ v)
    b = 2.0 * (v @ E)
    t = (-b + np.sqrt(np.maximum(b * b - 4.0 * a * (vv - rho * rho), 0.0))) / (2.0 * a)
    return val, (v[None, :] + t[:, None] * E.T)


def _complement_dir(Qb):
    """Return unit vectors orthogonal to the ``d - 1`` orthonormal columns of each ``Qb[f]``."""
    F, d, k = Qb.shape
    Pm = np.eye(d)[None] - np.einsum("fdk,fek->fde", Qb, Qb)
    j = np.argmax(np.sum(Pm * Pm, axis=1), axis=1)
    z = Pm[np.arange(F), :, j]
    return z / np.sqrt(np.sum(z * z, axis=1))[:, None]


def _flat_dirs(Q, d):
    """Return an orthonormal basis (rows) of the orthogonal complement of the columns of ``Q``."""
    k = Q.shape[1]
    if k == 0:
        return np.eye(d)
    Qm, _ = np.linalg.qr(np.concatenate([Q, np.eye(d)], axis=1))
    return Qm[:, k:d].T


def _directions(N, n):
    """Return an orthonormal basis (rows) of the directions of ``{y : Nᵀy = const}``."""
    k = N.shape[1]
    if k == 0:
        return np.eye(n)
    Pm = np.eye(n) - N @ N.T
    if k == n - 1:
        j = int(np.argmax(np.sum(Pm * Pm, axis=0)))
        z = Pm[:, j]
        return (z / np.sqrt(z @ z)).reshape(1, -1)
    Qm, _ = np.linalg.qr(np.concatenate([N, Pm], axis=1))
    return Qm[:, k:n].T


def _polish(pb: Problem, x: np.ndarray, yc: np.ndarray, U: float, ft: float):
    """Return the answer ``x + yc`` recomputed on its active boundaries in the set's coordinates.

    The search runs centred at ``x``, so ``x + yc`` carries an absolute error of order
    ``eps·‖x‖``: nothing when ``x`` is near the set, but far more than the set's own rounding
    when ``‖x‖`` dwarfs it. The boundaries through the answer (to that error) are intersected
    in the original coordinates -- hyperplanes as they are, spheres as the first one cut by the
    radical hyperplanes of the others -- and the answer is projected onto that manifold. The
    polished point is kept only when it satisfies the formula and is no farther from ``x``
    than the rounding allows; otherwise the centred answer stands.
    """
    y = x + yc
    xn = float(np.sqrt(x @ x))
    yn = float(np.sqrt(y @ y))
    if xn <= 16.0 * yn or U == 0.0:
        return y, U  # x is not far from the answer's coordinates: nothing to gain
    err = 4e-16 * (xn + yn + U)
    mh = pb.mh
    V = pb.violations(y.reshape(1, -1))[:, 0]
    scale = np.empty(pb.n_atoms)
    scale[:mh] = np.abs(pb.b) + np.abs(pb.A @ y)
    scale[mh:] = pb.R + np.sqrt(np.sum(pb.C * pb.C, axis=1)) + yn
    act = np.abs(V) <= 8.0 * err + 8e-16 * scale
    H = np.flatnonzero(act[:mh])
    S = np.flatnonzero(act[mh:])
    if H.size + S.size == 0 or H.size + S.size > pb.dim:
        return y, U
    R = [pb.A[H]]
    t = [pb.b[H]]
    if S.size:
        c0, r0 = pb.C[S[0]], float(pb.R[S[0]])
        Cj, Rj = pb.C[S[1:]], pb.R[S[1:]]
        # radical hyperplanes 2 (c_j - c_0)·y = |c_j|² - |c_0|² - r_j² + r_0², factored
        R.append(2.0 * (Cj - c0))
        t.append(np.sum((Cj - c0) * (Cj + c0), axis=1) - (Rj - r0) * (Rj + r0))
    R = np.concatenate(R, axis=0)
    t = np.concatenate(t)
    with np.errstate(all="ignore"):
        M = R @ R.T
        if R.shape[0] and np.array_equal(M, np.eye(R.shape[0])):
            Mi = M  # orthonormal rows (distinct box faces): no factorisation
        else:
            Mi = np.linalg.pinv(M) if R.shape[0] else np.zeros((0, 0))
        if S.size:
            c1 = c0 - R.T @ (Mi @ (R @ c0 - t)) if R.shape[0] else c0
            dc = c0 - c1
            rho2 = r0 * r0 - float(dc @ dc)
            v = y - c1
            if R.shape[0]:
                v = v - R.T @ (Mi @ (R @ v))
            nv = float(np.sqrt(v @ v))
            if not (rho2 > 0 and nv > 0):
                return y, U
            yp = c1 + (math.sqrt(rho2) / nv) * v
        else:
            yp = y - R.T @ (Mi @ (R @ y - t))
    if not np.all(np.isfinite(yp)):
        return y, U
    Vp = pb.violations(yp.reshape(1, -1))[:, 0]
    tol = ft + 8e-16 * scale
    dp = float(np.sqrt(np.sum((yp - x) ** 2)))
    if pb.evaluate(Vp - tol) <= 0.0 and dp <= U + 8.0 * err:
        return yp, dp
    return y, U


def _image(K, Rinv, truth=None):
    """Return the image of ``K`` under ``z = R y``, or ``None`` outside the domain.

    Only polyhedral leaves map to leaves of the same engine (a row ``a·y <= b`` becomes
    ``(a R⁻¹)·z <= b``); a ball becomes an ellipsoid, which this engine does not search. With
    ``truth`` (a function of a ball's centre and radius returning ``True``/``False``), every ball
    is replaced by that constant and the tree folded (:func:`solve_far_balls`): the image may
    then be ``True`` (the whole space) or ``False`` (empty).
    """
    from ..sets.algebra import Complement, Intersection, Union
    from ..sets.ball import Ball
    from ..sets.box import Box
    from ..sets.halfspace import Halfspace
    from ..sets.polytope import Polytope
    from ..sets.walk import fold
    from .tree import _quadratic_as_ball_or_halfspace

    def flat(c):
        if isinstance(c, Box):
            n = c.dim
            rows, rhs = [], []
            for i in range(n):  # the order of Box.complement_parts: lower faces, then upper
                if np.isfinite(c.lo[i]):
                    rows.append(-Rinv[i])
                    rhs.append(-c.lo[i])
            for i in range(n):
                if np.isfinite(c.hi[i]):
                    rows.append(Rinv[i])
                    rhs.append(c.hi[i])
            if not rows:
                return None if truth is None else True
            return Polytope(np.array(rows), np.array(rhs))
        if isinstance(c, Halfspace):
            return Halfspace(c.a @ Rinv, c.b)
        if isinstance(c, Polytope):
            return Polytope(c.A @ Rinv, c.b)
        if truth is None:
            return None
        if isinstance(c, Ball):
            return bool(truth(c.center, float(c.radius)))
        form = _quadratic_as_ball_or_halfspace(c)
        if form is None:
            return None
        if form[0] in ("true", "false"):
            return form[0] == "true"
        if form[0] == "half":
            return Halfspace(form[1] @ Rinv, form[2])
        return bool(truth(form[1], form[2]))

    def leaf(s):
        if isinstance(s, Complement):
            c = flat(s.set)
            return c if c is None else (not c if isinstance(c, bool) else Complement(c))
        return flat(s)

    def node(s, kids):
        if any(k is None for k in kids):
            return None
        is_or = isinstance(s, Union)
        if any(k is is_or for k in kids if isinstance(k, bool)):
            return is_or  # an absorbing constant
        left = [k for k in kids if not isinstance(k, bool)]
        if not left:
            return not is_or
        if len(left) == 1 and len(left) < len(kids):
            return left[0]
        return (Union if is_or else Intersection)(*left)

    try:
        img = fold(K, leaf, node)
    except (ValueError, ArithmeticError):
        return None
    if isinstance(img, bool) and truth is None:
        return None
    return img


def compile_metric(K, W):
    """Compile ``K`` for the metric ``W`` (polyhedral trees only; cached per metric) or ``None``.

    With ``W = RᵀR`` (Cholesky), ``‖y - x‖_W = ‖R y - R x‖``: the projection is the Euclidean
    one of ``R x`` onto the image of ``K``, mapped back by ``R⁻¹``.
    """
    from .tree import compile_set

    cache = K.__dict__.setdefault("_active_metric", {})
    key = W.tobytes()
    if key in cache:
        return cache[key]
    cp = None
    orig = compile_set(K)
    if orig is not None and orig.constant is None and orig.ms == 0:
        R = np.linalg.cholesky(W).T
        Rinv = np.linalg.inv(R)
        img = _image(K, Rinv)
        cp = compile_set(img) if img is not None else None
        if cp is not None and cp.constant is None:
            cp.metric = (R, Rinv, float(np.linalg.cond(R)), orig)
        else:
            cp = None
    if len(cache) >= 8:
        cache.pop(next(iter(cache)))
    cache[key] = cp
    return cp


def violation(cp, P: np.ndarray) -> np.ndarray:
    """Return the formula violation of the rows of ``P`` (user coordinates)."""
    met = getattr(cp, "metric", None)
    return (cp if met is None else met[3]).problem().violation(P)


def solve(cp, x: np.ndarray, opts, t0: float, *, metric_factor=None,
          cutoff: float = math.inf) -> ProjectionResult:
    """Project ``x`` onto the compiled set ``cp`` (see the module docstring).

    A set compiled for a metric (:func:`compile_metric`) is searched in ``z = R y``; the answer
    is mapped back, checked against the set in the user's coordinates, its distance recomputed
    in the metric, and its lower bound lowered by the rounding of the rewritten rows
    (``16 ε·cond(R)`` relative): a gap the rounding can hide is reported, never certified.
    """
    import dataclasses

    met = getattr(cp, "metric", None)
    if met is None:
        return _solve_euclid(cp, x, opts, t0, cutoff)
    R, Rinv, cond, orig = met
    r = _solve_euclid(cp, R @ x, opts, t0, cutoff)
    lb = r.lower_bound
    if math.isfinite(lb) and lb > 0:
        lb = lb * (1.0 - 16 * 2.2e-16 * cond) - 16 * 2.2e-16 * cond * float(np.abs(R @ x).max())
        lb = max(lb, 0.0)
    if not np.all(np.isfinite(r.x)):
        return dataclasses.replace(r, point=x, lower_bound=lb,
                                   solve_time=time.perf_counter() - t0)
    y = Rinv @ r.x
    d = float(np.sqrt(np.sum((R @ (y - x)) ** 2)))
    status, msg = r.status, r.message
    tol = opts.feas_tol * float(np.linalg.norm(Rinv, 2)) + 1e-15 * (1.0 + float(np.abs(y).max()))
    if orig.problem().violation(y.reshape(1, -1))[0] > tol:
        status, msg = Status.UNKNOWN, "the answer mapped back from the metric misses the set"
    lb = min(lb, d)
    gap = d - lb
    if status is Status.OPTIMAL and gap > max(opts.abs_gap, opts.rel_gap * d):
        status, msg = Status.UNKNOWN, "the metric's rounding keeps the gap open"
    return dataclasses.replace(r, x=y, distance=d, lower_bound=lb, gap=gap, status=status,
                               message=msg, point=x, solve_time=time.perf_counter() - t0)


_FAR_SHARE = 0.5  # share of max_nodes the search with the balls folded may take: a node budget,
#                   not seconds, so that the same call takes the same path on a busy machine


def _metric_eig(W):
    """Return ``(g, V, R, Rinv, cond)``: ``W = V diag(g) Vᵀ`` (ascending ``g``) and ``W = RᵀR``."""
    g, V = np.linalg.eigh(W)
    R = np.linalg.cholesky(W).T
    return g, V, R, np.linalg.inv(R), float(np.linalg.cond(R))


def _sphere_reach(d, r: float, inside: bool, g, V, cond: float) -> float:
    """Return a distance in ``W`` from 0 that no point of the sphere ``‖u - d‖ = r`` is below.

    ``W = V diag(g) Vᵀ``; ``inside`` says 0 is inside the ball. A certificate evaluated here:
    the Euclidean distance ``s`` of 0 to the sphere with ``‖u‖_W >= sqrt(g_min)·‖u‖``, or weak
    duality of ``min uᵀWu`` over the ball (0 outside: ``φ(μ) = Σ d̃ᵢ² μgᵢ/(gᵢ+μ) - μr²``,
    ``μ >= 0``) or over its complement (0 inside: ``φ(μ) = μ(r² - ‖d‖²) - μ² Σ d̃ᵢ²/(gᵢ-μ)``,
    ``0 <= μ < g_min``, the S-lemma's dual), at a grid of multipliers refined once around its
    best. Each is lowered by its rounding (``max(1e3 ε·cond(W), 1e-9)`` relative, the
    eigenvalues by ``16 n ε·g_max``), and the root by another ``1e-9`` relative. 0 when 0 is
    on the sphere or the wrong side of it.
    """
    eps = 2.2e-16
    nd = float(np.sqrt(d @ d))
    s = (r - nd) if inside else (nd - r)
    if not s > 0:
        return 0.0
    # eigh is backward stable: W's eigenvalues are within ~n ε·g_max of g; lowering every g by
    # more keeps W ⪰ V diag(g) Vᵀ, so the bounds below are those of a smaller metric
    g = g - 16.0 * g.size * eps * float(g[-1])
    g0 = float(g[0])
    if g0 <= 0:
        return 0.0
    rel = max(1e3 * eps * cond, 1e-9)
    best = max(s - 8 * eps * (nd + r), 0.0) ** 2 * g0 * (1.0 - rel)
    dt = V.T @ d
    w = dt * dt
    gc = g[:, None]

    def low(mu):  # φ(μ) lowered by its rounding
        if inside:
            den = gc - mu[None, :]
            if np.any(den <= 0):
                return np.full(mu.size, -np.inf)
            t2 = mu * mu * (w @ (1.0 / den))
            t1 = mu * (r * r - nd * nd)
            mag = mu * (r * r + nd * nd) + t2
        else:
            t1 = w @ (mu[None, :] * gc / (gc + mu[None, :]))
            t2 = mu * r * r
            mag = t1 + t2
        v = (t1 - t2) - rel * mag
        return v - rel * np.abs(v)

    if inside:  # 0 < μ <= g_min (1 - 1e-6): W - μI stays well inside the positive cone
        mu = g0 * np.unique(np.concatenate([np.logspace(-8, 0, 24)[:-1],
                                            1.0 - np.logspace(-6, -0.3, 24)]))
    else:
        mu = g0 * np.logspace(-6, 12, 64)
    v = low(mu)
    k = int(np.argmax(v))
    # one finer pass between the best multiplier's neighbours (φ is concave in μ)
    a = mu[k - 1] if k > 0 else 0.0
    b = mu[k + 1] if k + 1 < mu.size else (g0 * (1.0 - 1e-6) if inside else 10.0 * mu[k])
    fine = np.linspace(a, b, 66)[1:-1]
    best = max(best, float(v[k]), float(low(fine).max()))
    return math.sqrt(best / (1.0 + 1e-9)) if best > 0 else 0.0


def _sphere_beyond(d, r: float, inside: bool, rho: float, g, V, cond: float) -> bool:
    """Whether every point of the sphere ``‖u - d‖ = r`` is farther than ``rho`` from 0 in ``W``.

    By :func:`_sphere_reach`'s certified bound.
    """
    return _sphere_reach(d, r, inside, g, V, cond) > rho


def solve_far_balls(K, x: np.ndarray, opts, t0: float):
    """Project ``x`` onto a tree of balls and polyhedra in the metric ``W``, or return ``None``.

    Every ball is replaced by its truth value at ``x`` (the tree folded), the polyhedral rest is
    searched in ``z = R y`` (:func:`solve`, at most ``_FAR_SHARE`` of ``max_nodes``: a node
    budget, so the same call takes the same path however busy the machine) for points
    nearer than every sphere (each sphere's distance from ``x`` in ``W`` bounded below first,
    :func:`_sphere_reach`: the search's cut-off, and no search when one is 0), and its answer
    ``y*`` at distance ``ρ`` is kept only when it is certified ``OPTIMAL`` and ``ρ`` is below
    every sphere's bound. Then the
    set and its folded tree agree on ``E = {y : ‖y - x‖_W <= ρ}``: ``y*`` is in ``K`` (also
    checked), a point of ``K`` nearer than the folded tree's lower bound would be a nearer point
    of the folded tree, and the answer and its bound hold for ``K``. ``None`` otherwise (a
    sphere within reach, the node budget, the folded tree constant or outside the domain): the
    general engine answers ``K`` as before. When the call's own ``time_limit`` runs out in the
    folded search, its result is returned (``TIME_LIMIT``, its point checked against ``K``,
    its bound lowered to the smallest sphere bound if that is smaller). The answer's ``piece``
    is -1 (the folded tree's members are not ``K``'s); ``piece_label`` names ``K``'s leaves
    whose boundary holds it.
    """
    import dataclasses

    W = opts.W
    if W is None or opts.callback is not None:
        return None
    from .tree import compile_set

    orig = compile_set(K)
    if orig is None or orig.constant is not None or orig.ms == 0:
        return None
    C, Rad = orig.C, orig.R
    D = C - x
    nd = np.sqrt(np.einsum("ij,ij->i", D, D))
    if np.any(np.abs(nd - Rad) <= 1e-12 * (1.0 + nd + Rad)):
        return None  # x (nearly) on a sphere: its truth changes within any reach
    pattern = (nd < Rad)
    cache = K.__dict__.setdefault("_active_far_balls", {})
    key = (W.tobytes(), pattern.tobytes())
    ent = cache.get(key)
    if ent is None:
        eig = _metric_eig(W)

        def truth(c, r):
            dv = c - x
            return bool(np.sqrt(dv @ dv) < r)

        img = _image(K, eig[3], truth)
        cp = None
        if img is not None and not isinstance(img, bool):
            cp = compile_set(img)
            if cp is not None and cp.constant is None and cp.ms == 0:
                cp.metric = (eig[2], eig[3], eig[4], orig)
            else:
                cp = None
        if len(cache) >= 8:
            cache.pop(next(iter(cache)))
        ent = cache[key] = (cp, eig)
    cp, (g, V, _R, _Rinv, cond) = ent
    if cp is None:
        return None
    condW = cond * cond
    reach = math.inf  # no sphere comes nearer than this (a certificate per sphere)
    for s in range(orig.ms):
        reach = min(reach, _sphere_reach(D[s], float(Rad[s]), bool(pattern[s]), g, V, condW))
        if reach <= 0.0:
            return None
    tl = opts.time_limit
    if tl is not None:  # the call's own limit, what is left of it (a limit, never a budget)
        tl = max(tl - (time.perf_counter() - t0), 1e-3)
    ro = dataclasses.replace(opts, max_nodes=max(1, int(opts.max_nodes * _FAR_SHARE)),
                             time_limit=tl)
    r = solve(cp, x, ro, t0, cutoff=reach)
    if r.status is Status.TIME_LIMIT:
        # the call's time is spent: no engine could go on. Every point of K nearer than
        # ``reach`` is a point of the folded tree, so min(its bound, reach) bounds K; its
        # point (if any) was checked against K by ``solve``
        lb = min(float(r.lower_bound), reach)
        return dataclasses.replace(r, lower_bound=lb, gap=float(r.distance) - lb, piece=-1,
                                   piece_label="", stats=dict(r.stats or {}, far_balls=orig.ms),
                                   solve_time=time.perf_counter() - t0)
    if r.status is not Status.OPTIMAL or not np.all(np.isfinite(r.x)):
        return None
    if not max(float(r.distance), float(r.lower_bound)) < reach:
        return None
    y = r.x
    va = orig.problem().violations(y.reshape(1, -1))[:, 0]
    act = np.flatnonzero(np.abs(va) <= 1e-7 * (1.0 + r.distance))
    label = " & ".join(dict.fromkeys(orig.paths[a] for a in act))
    stats = dict(r.stats or {})
    stats["far_balls"] = orig.ms
    return dataclasses.replace(r, piece=-1, piece_label=label, stats=stats,
                               solve_time=time.perf_counter() - t0)


def _solve_euclid(cp, x: np.ndarray, opts, t0: float, cutoff: float = math.inf
                  ) -> ProjectionResult:
    """Project ``x`` onto the compiled set ``cp`` in the Euclidean metric.

    With a finite ``cutoff`` only points nearer than it are looked for (the search starts with
    it as its incumbent's distance, without a point): none found ends without a point (the
    status is then not ``OPTIMAL``; :func:`solve_far_balls` uses it so).
    """
    pb = cp.problem()
    n = cp.dim
    sh = _Shared(opts, n)
    if math.isfinite(cutoff):
        sh.U = float(cutoff)
    sh.stats.t0 = t0
    status = None
    backend = opts.backend
    rest = math.inf  # the smallest bound of members not searched yet
    try:
        if pb.is_or:
            V = pb.violations(x.reshape(1, -1))[:, 0]
            allv = pb.evaluate(np.maximum(V, 0.0), all_nodes=True)
            lbs = allv[np.asarray(pb.members, dtype=np.intp)]
            order = np.argsort(lbs, kind="stable")
            for pos, i in enumerate(order):
                if lbs[i] >= sh.cut():
                    sh.pruned = min(sh.pruned, float(lbs[i]))
                    sh.stats.pruned_members += order.size - pos
                    break
                rest = float(lbs[order[pos + 1]]) if pos + 1 < order.size else math.inf
                sh.stats.members += 1
                _run_member(cp.problem(pb.member_refs[i]), x, sh, int(i), backend,
                            float(lbs[i]))
        else:
            _run_member(pb, x, sh, -1, backend, 0.0)
    except _Stop as stop:
        status = stop.status
    U = sh.U
    lb = min(U, sh.floor, sh.pruned)
    if status is not None:
        lb = min(lb, sh.open_lb, rest)
    if math.isfinite(lb) and lb > 0:
        lb = lb * (1 - 1e-12)
    total = time.perf_counter() - t0
    st = sh.stats
    if sh.y is None:
        nanx = np.full(n, np.nan)
        if status is None and not math.isfinite(sh.floor):
            status, msg = Status.EMPTY, "the set is empty: every active set was closed"
        else:
            status = status or Status.UNKNOWN
            msg = "no feasible point found"
        return ProjectionResult(x=nanx, distance=math.inf, lower_bound=max(lb, 0.0)
                                if math.isfinite(lb) else lb, gap=math.inf, status=status,
                                nodes=st.nodes, qp_solves=st.qp_solves,
                                backend=backend if st.qp_solves else "closed-form",
                                solve_time=total, point=x, message=msg,
                                unknown_nodes=st.unknown_nodes, qp_time=st.qp_time,
                            stats=st.as_dict(total))
    mp = cp.problem(pb.member_refs[sh.ymember]) if sh.ymember >= 0 else pb
    if sh.yabs is not None and sh.yabs[0] is sh.y:
        y = sh.yabs[1]  # the box DP's point: its coordinates are the thresholds themselves
    else:
        y, U = _polish(mp, x, sh.y, U, opts.feas_tol)
    va = mp.violations(y.reshape(1, -1))[:, 0]
    act = np.flatnonzero(np.abs(va) <= 1e-7 * (1.0 + U))
    label = " & ".join(dict.fromkeys(mp.paths[a] for a in act))
    total = time.perf_counter() - t0  # the polish and the label included
    lb = max(min(lb, U), 0.0)
    gap = U - lb
    if status is None:
        status = Status.OPTIMAL if gap <= sh.gap(U) else Status.UNKNOWN
    msg = {Status.OPTIMAL: "certified: every open active set is bounded above the gap",
           Status.UNKNOWN: "unresolved subtrees (backend failures) keep the gap open"}.get(
        status, f"stopped: {status.value}")
    return ProjectionResult(x=y, distance=U, lower_bound=lb, gap=gap, status=status,
                            nodes=st.nodes, qp_solves=st.qp_solves,
                            piece=-1 if getattr(cp, "distributed", False) else sh.ymember,
                            piece_label=label,
                            backend=backend if st.qp_solves else "closed-form",
                            solve_time=total, point=x, message=msg,
                            unknown_nodes=st.unknown_nodes, qp_time=st.qp_time,
                            stats=st.as_dict(total))

