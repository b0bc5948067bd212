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

__all__ = ["solve", "Stats"]

AFFINE, SPHERE, POINTS = 0, 1, 2
_EPS_CF = 1e-9   # relative accuracy of closed-form candidates when deciding "violated"
_EPS_QP = 1e-7   # ... and of QP candidates
_BLOCK = 32      # children screened together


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
                 "pure", "saved", "eps")

    def __init__(self, S, last, N, p, kind, bound, q=None, rho=0.0, pts=None, pure=False):
        self.S, self.last, self.N, self.p, self.kind, self.bound = S, last, N, p, kind, bound
        self.q, self.rho, self.pts, self.pure = q, rho, pts, pure
        self.stage = 0
        self.y = None
        self.saved = None
        self.eps = _EPS_CF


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
        if out is None:  # failure: search the subtree without the QP
            node.pure = True
            node.y = None
            sh.stats.unknown_nodes += 1
            return
        y, lb = out
        node.y = y
        node.eps = _EPS_QP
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

    def _qp(self, node: _Node):
        from ..backends import QPStatus, get_backend

        sh = self.sh
        G, hc = self.G, self.hc
        keep = hc < sh.U  # rows farther than the incumbent from x cannot bind
        G, hc = G[keep], hc[keep]
        S = [j for j in node.S]
        Aeq = self.pb.A[S] if S else np.zeros((0, self.n))
        beq = self.bc[S] if S else np.zeros(0)
        t0 = time.perf_counter()
        # a backend reports its own failures as FAILED; anything it raises is not ours to hide
        sol = get_backend(self.backend).solve(np.eye(self.n), np.zeros(self.n), G, hc, Aeq, beq,
                                              **sh.opts.backend_options)
        sh.stats.qp_time += time.perf_counter() - t0
        sh.stats.qp_solves += 1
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
        return np.asarray(sol.y, dtype=float), lb

    # -- expansion ------------------------------------------------------------------------------
    def _expand(self, node: _Node, V, y, eps, saved):
        pb, sh = self.pb, self.sh
        base = np.array(self.dB)  # per atom: a bound of M(S ∪ {∂α}), for the children's bounds
        if saved is not None:
            child, fb, Ev, ebv, stv = saved
            node.saved = None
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
            if fb > node.bound and self.heap and fb > self.heap[0][0]:
                node.bound = fb
                node.stage = 2
                node.saved = (None, None, None, (child, fb, Ev, ebv, stv))
                self._push(fb, 0, node)
                return
        if Ev is not None and Ev.size:
            ok = stv == 0
            base[Ev[ok]] = np.maximum(ebv[ok], self.dB[Ev[ok]])
            base[Ev[stv == 1]] = 0.0
        E = np.flatnonzero(child)
        eb, status = self._ext(node, E)[:2]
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
        self._screen_block([node, E, eb, base, order, cb, 0])

    def _screen_block(self, raw):
        node, E, eb, base, order, cb, pos = raw
        sh = self.sh
        blk = order[pos:pos + _BLOCK]
        raw[6] = pos + _BLOCK
        keep, kb, own, rows = self._screen_children(node, E, eb, base, blk, cb)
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

    def _screen_children(self, node: _Node, E, eb, base, sel, cb):
        """Test the nearest points of a block of children at once; bound the rest by the formula.

        A child whose nearest point is feasible is closed (nothing in its subtree is nearer); a
        child of finitely many points is closed once they are tested. For the rest, an atom
        violated at the child's nearest point ``y_c`` bounds the child's subtree by
        ``dist(x, M(S ∪ {e} ∪ {∂α})) >= dist(x, M(S ∪ {∂α}))``, the parent's bound for ``α``.
        Returns the surviving children (atom indices) and their bounds.
        """
        pb, sh = self.pb, self.sh
        Es = E[sel]
        _, _, kind, ahat, s, qn, rhon = self._ext(node, Es, full=True)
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


def solve(cp, x: np.ndarray, opts, t0: float, *, metric_factor=None) -> ProjectionResult:
    """Project ``x`` onto the compiled set ``cp`` (see the module docstring)."""
    pb = cp.problem()
    n = cp.dim
    sh = _Shared(opts, n)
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
                sub = cp.problem(pb.member_refs[i])
                _Search(sub, x, sh, int(i), backend).run(float(lbs[i]))
        else:
            _Search(pb, x, sh, -1, backend).run(0.0)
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
    y = x + sh.y
    mp = cp.problem(pb.member_refs[sh.ymember]) if sh.ymember >= 0 else pb
    va = mp.violations(sh.y.reshape(1, -1), (mp.b - mp.A @ x, mp.C - x))[:, 0]
    act = np.flatnonzero(np.abs(va) <= 1e-7 * (1.0 + U))
    label = " & ".join(dict.fromkeys(mp.paths[a] for a in act))
    lb = max(min(lb, U), 0.0)
    gap = U - lb
    if status is None:
        status = Status.OPTIMAL if gap <= sh.gap(U) else Status.UNKNOWN
    msg = {Status.OPTIMAL: "certified: every open active set is bounded above the gap",
           Status.UNKNOWN: "unresolved subtrees (backend failures) keep the gap open"}.get(
        status, f"stopped: {status.value}")
    return ProjectionResult(x=y, distance=U, lower_bound=lb, gap=gap, status=status,
                            nodes=st.nodes, qp_solves=st.qp_solves, piece=sh.ymember,
                            piece_label=label,
                            backend=backend if st.qp_solves else "closed-form",
                            solve_time=total, point=x, message=msg,
                            unknown_nodes=st.unknown_nodes, qp_time=st.qp_time,
                            stats=st.as_dict(total))

