"""Best-first branch and bound for ``min ‖y - x‖_W  s.t.  y ∈ ∪ pieces`` (the seed's Algorithm 3).

:class:`Search` owns the node heap and combines the collaborators: the QP oracle
(:mod:`.oracle`), the convex node problems (:mod:`.cuts`), the incumbent and its inner
approximations (:mod:`.incumbents`) and the reverse-convex bounds (:mod:`.reverse`). Every bound
that closes a node is recorded in the :class:`Ledger`; the reported lower bound is the smallest
of them, so a node is never dropped without its bound being accounted for.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..result import ProjectionResult, Status
from .cuts import ConvexSolver
from .incumbents import Incumbent, InnerApproximation
from .messages import status_message
from .options import Options
from .oracle import Metric, QPOracle, to_dist
from .reverse import ReverseBounds, SdpBudget

__all__ = ["Search", "Ledger"]

ROOT_MU = (2, 20)  # (coordinate passes, bisection steps) of the multiplier search at the root
NODE_MU = (1, 4)  # ... and at every other node, warm-started from the parent
CCP_DEPTH, CCP_EVERY = 3, 8  # inner approximation at every node this shallow, else 1 in 8
CCP_ROOT = 30  # inner-approximation rounds from each root start (stops when converged)


@dataclass(order=True)
class Node:
    """An open node: a piece, its reverse constraints' boxes, the faces chosen so far.

    ``boxes`` is ``None`` until built; ``faces`` lists ``(disjunction, face)`` pairs.
    """

    bound: float  # lower bound on the distance
    seq: int
    piece: int = field(compare=False)
    boxes: list = field(compare=False)
    depth: int = field(compare=False, default=0)
    mu: np.ndarray | None = field(compare=False, default=None)
    faces: tuple = field(compare=False, default=())  # (disjunction, face) chosen so far


class Ledger:
    """The bounds of every part of the search space that was closed, and why.

    ``solved``: pieces and nodes solved exactly; ``settled``: nodes closed within the gap;
    ``closed``: nodes closed without resolution (no finite box, min_box, failed solves);
    ``unknown``: node problems that failed.
    """

    def __init__(self):
        self.closed: list[float] = []
        self.solved = math.inf
        self.settled = math.inf
        self.min_box_closed = 0
        self.unknown = 0

    def solve(self, lb: float) -> None:
        """Record a node or piece solved exactly, with bound ``lb``."""
        self.solved = min(self.solved, lb)

    def settle(self, lb: float) -> None:
        """Record a node closed because its bound ``lb`` is within the gap."""
        self.settled = min(self.settled, lb)

    def close(self, lb: float, unknown: bool = False, min_box: bool = False) -> None:
        """Record a node closed without resolution; its bound stays in the certificate."""
        self.closed.append(lb)
        self.unknown += int(unknown)
        self.min_box_closed += int(min_box)

    def lower_bound(self, open_bounds, best_d: float) -> float:
        """Return the proven lower bound: the least over open nodes and all that was closed."""
        return min(list(open_bounds) + self.closed + [self.solved, self.settled, best_d])


class Search:
    """One projection of one point onto a union of pieces."""

    def __init__(self, pieces, x: np.ndarray, opts: Options):
        self.pieces = pieces
        self.x = x
        self.n = x.size
        self.opts = opts
        self.t0 = time.perf_counter()
        self.metric = Metric(x, opts.W)
        scale = 1.0 + float(np.abs(x).max(initial=0.0))
        self.oracle = QPOracle(opts.backend, opts.backend_options, scale)
        self.convex = ConvexSolver(pieces, self.metric, self.oracle, opts.feas_tol,
                                   inf_radius=1e9 * scale)
        self.incumbent = Incumbent(pieces, self.metric, opts.feas_tol)
        self.inner = InnerApproximation(pieces, self.metric, self.convex, self.incumbent)
        self.bounds = ReverseBounds(pieces, self.metric, self.convex)
        self.sdp = SdpBudget()
        self.ledger = Ledger()
        self.nodes = 0

    # -- small helpers ---------------------------------------------------------------------
    def _gap_ok(self, lb: float) -> bool:
        return self.opts.gap_ok(lb, self.incumbent.d)

    def _done(self, lb: float) -> bool:
        return self._gap_ok(lb) or lb >= self.incumbent.d

    def _accept_exact(self, k: int, y: np.ndarray) -> None:
        """Closed-form answers are exact by construction: their value is their bound."""
        d = self.metric.dist(y)
        self.ledger.solve(d)
        self.incumbent.accept(k, y, d)

    # -- boxes of the reverse constraints ----------------------------------------------------
    def _initial_boxes(self, k: int):
        piece = self.pieces[k]
        blo, bhi = piece.bounding_box()
        boxes = []
        for rc in piece.reverse:
            lo = np.full(rc.L.shape[0], -np.inf)
            hi = np.full(rc.L.shape[0], np.inf)
            if np.all(np.isfinite(blo)) and np.all(np.isfinite(bhi)):
                Lp, Ln = np.maximum(rc.L, 0), np.minimum(rc.L, 0)
                lo = Lp @ blo + Ln @ bhi + rc.l
                hi = Lp @ bhi + Ln @ blo + rc.l
            boxes.append((lo, hi))
        return self._tighten(k, boxes)

    def _tighten(self, k: int, boxes):
        """Intersect each box with the range of z over the ball ``‖y - x‖_W <= best``."""
        best = self.incumbent.d
        if not math.isfinite(best):
            return boxes
        R = best * (1 + 1e-9) + 1e-12
        out = []
        for rc, (lo, hi) in zip(self.pieces[k].reverse, boxes, strict=True):
            zc = rc.L @ self.x + rc.l
            rad = R * np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", rc.L, self.metric.Winv, rc.L),
                                         0.0))
            out.append((np.maximum(lo, zc - rad), np.minimum(hi, zc + rad)))
        return out

    # -- the search --------------------------------------------------------------------------
    def run(self) -> ProjectionResult:
        """Process every piece and run best-first branch and bound over the general ones."""
        heap: list[Node] = []
        seq = itertools.count()
        m = self.metric
        inc, led = self.incumbent, self.ledger
        for k in self._piece_order():
            piece = self.pieces[k]
            if self._box_bound[k] >= inc.d:
                continue  # its box is no closer than the incumbent: it cannot matter
            if piece.has_closed_form and m.identity:
                self._accept_exact(k, piece.project_closed_form(self.x.reshape(1, -1))[0])
                continue
            if piece.is_halfspace:
                a, b = piece.G[0], piece.h[0]  # a single half-space in a metric
                Wa = m.Winv @ a
                self._accept_exact(k, self.x - Wa * max(0.0, float(a @ self.x) - b)
                                   / float(a @ Wa))
                continue
            # projection onto the convex core: exact for convex pieces, a root bound otherwise
            res = self.convex.solve(k, limit=inc.d)
            self.nodes += 1
            if res.status == "infeasible":
                continue
            if res.status == "unknown":
                led.unknown += 1
            root_lb = to_dist(res.bound)
            feasible = (res.status == "ok" and res.exact
                        and piece.violation(res.y.reshape(1, -1))[0] <= self.opts.feas_tol)
            if feasible or piece.is_convex:
                if feasible:
                    inc.offer(k, res.y)
                    led.solve(root_lb)
                else:  # the convex solve did not converge: numerical, not a box-size matter
                    led.close(root_lb, unknown=res.status != "unknown")
                continue
            floor_lb = 0.0
            for rc in piece.reverse:
                fl, yb = self.bounds.floor(rc)
                floor_lb = max(floor_lb, fl)
                if yb is not None and not inc.offer(k, yb):
                    self.inner.ccp(k, yb, rounds=CCP_ROOT)
            lb0 = max(root_lb, floor_lb)
            if math.isfinite(inc.d) and (lb0 >= inc.d or self._gap_ok(lb0)):
                led.settle(lb0)  # solved at the root
                continue
            if res.y is not None:
                self.inner.ccp(k, res.y, rounds=CCP_ROOT)
            if not math.isfinite(inc.d):
                self.inner.probe(k)
            heapq.heappush(heap, Node(max(root_lb, floor_lb), next(seq), k, None, 0))

        status = self._search(heap)
        lb = led.lower_bound((nd.bound for nd in heap), inc.d)
        if status is None:
            if inc.y is None:
                if lb == math.inf or (led.unknown == 0 and not led.closed and not heap):
                    status = Status.EMPTY
                else:
                    status = Status.UNKNOWN
            elif self._gap_ok(lb):
                status = Status.OPTIMAL
            elif led.min_box_closed and not led.unknown:
                status = Status.MIN_BOX
            else:  # the gap did not close for numerical reasons: no certificate
                status = Status.UNKNOWN
        return self._result(status, lb)

    def _piece_order(self):
        """Return the pieces nearest first, by a cheap lower bound on their distance.

        The bound is the larger of the distance to the farthest of the piece's half-spaces
        (exact in the metric) and to its curved leaves' box. The incumbent found on near pieces
        then lets far ones be skipped unexamined.
        """
        P = len(self.pieces)
        self._box_bound = np.zeros(P)
        if P == 1:
            return [0]
        x, Winv = self.x, self.metric.Winv
        shrink = 1.0 if self.metric.identity else math.sqrt(
            max(float(np.linalg.eigvalsh(self.metric.W)[0]), 0.0))
        for k, pc in enumerate(self.pieces):
            lb = 0.0
            if pc.G.shape[0]:
                nrm = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", pc.G, Winv, pc.G), 1e-300))
                lb = max(lb, float(np.max((pc.G @ x - pc.h) / nrm)))
            if pc.curved:
                lo, hi = pc.curved_box
                lb = max(lb, shrink * float(np.linalg.norm(np.clip(x, lo, hi) - x)))
            self._box_bound[k] = lb * (1.0 - 1e-12)
        return [int(k) for k in np.argsort(self._box_bound, kind="stable")]

    def _face_rows(self, k: int, faces):
        piece = self.pieces[k]
        if not faces:
            return np.zeros((0, self.n)), np.zeros(0)
        G = np.array([piece.disjunctions[d][0][i] for d, i in faces])
        h = np.array([piece.disjunctions[d][1][i] for d, i in faces])
        return G, h

    def _branch_disjunction(self, node: Node, boxes, lbd: float, dv, heap, seq) -> None:
        """Branch on the most violated disjunction: one child per face that can still matter.

        A face ``aᵀy <= b`` farther than the incumbent from ``x`` (in the metric) cannot hold
        the answer; the distance to the face is a valid bound for its child.
        """
        k = node.piece
        d = int(np.argmax(dv))
        G, h = self.pieces[k].disjunctions[d]
        Winv = self.metric.Winv
        gap = G @ self.x - h
        nrm = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", G, Winv, G), 1e-300))
        fdist = np.maximum(gap, 0.0) / nrm * (1.0 - 1e-12)
        for i in np.argsort(fdist):
            cb = max(lbd, float(fdist[i]))
            if cb >= self.incumbent.d:
                break
            heapq.heappush(heap, Node(cb, next(seq), k, boxes, node.depth + 1, node.mu,
                                      node.faces + ((d, int(i)),)))

    def _search(self, heap):
        opts, inc, led = self.opts, self.incumbent, self.ledger
        seq = itertools.count(len(heap) + 1)
        while heap:
            node = heap[0]
            if node.bound >= inc.d:
                heap.clear()  # nothing left can beat the incumbent
                break
            if self._gap_ok(min([node.bound, led.solved, led.settled] + led.closed)):
                return None
            if self.nodes >= opts.max_nodes:
                return Status.NODE_LIMIT
            if opts.time_limit is not None and time.perf_counter() - self.t0 > opts.time_limit:
                return Status.TIME_LIMIT
            if opts.callback is not None:
                lb = min([node.bound] + led.closed)
                if opts.callback(self.nodes, lb, inc.d, inc.y):
                    return Status.CALLBACK_STOP
            heapq.heappop(heap)
            self._expand(node, heap, seq)
        return None

    def _expand(self, node: Node, heap, seq) -> None:
        k = node.piece
        piece = self.pieces[k]
        inc, led = self.incumbent, self.ledger
        boxes = self._initial_boxes(k) if node.boxes is None else self._tighten(k, node.boxes)
        if any(np.any(lo > hi) for lo, hi in boxes):
            return  # no point of this node is closer than the incumbent
        if any(not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) for lo, hi in boxes):
            # no finite box (no incumbent and an unbounded core): no relaxation to branch on
            led.close(node.bound, unknown=True)
            return
        Gf, hf = self._face_rows(k, node.faces)
        Gs, hs = [Gf], [hf]
        for rc, (lo, hi) in zip(piece.reverse, boxes, strict=True):
            Gs += [rc.L, -rc.L]
            hs += [hi - rc.l, rc.l - lo]
            g, hh = rc.secant_row(lo, hi)
            Gs.append(g.reshape(1, -1))
            hs.append(np.array([hh]))
        Gx, hx = np.vstack(Gs), np.concatenate(hs)
        res = self.convex.solve(k, Gx, hx, limit=inc.d)
        self.nodes += 1
        if res.status == "infeasible":
            return
        if res.status == "unknown":
            led.unknown += 1
        lbd = max(node.bound, to_dist(res.bound))
        if lbd >= inc.d:
            return
        if res.y is None:
            led.close(lbd)
            return
        y = res.y
        vals = piece.reverse_values(y)
        if res.exact:
            if piece.violation(y.reshape(1, -1))[0] <= self.opts.feas_tol:
                inc.offer(k, y)
                led.solve(lbd)
                return  # the relaxation's answer is feasible: this node is solved
        if piece.disjunctions:
            dv = piece.disjunction_violations(y)
            if dv.max() > self.opts.feas_tol:  # a hole the relaxation ignores: choose a face
                if piece.reverse and (node.depth <= CCP_DEPTH
                                      or self.nodes % CCP_EVERY == 0):
                    self.inner.ccp(k, y, rounds=1, rows=(Gf, hf))
                self._branch_disjunction(node, boxes, lbd, dv, heap, seq)
                return
            if not piece.reverse:  # every hole avoided, yet not exact: a numerical stall
                led.close(lbd, unknown=True)
                return
        if node.depth <= CCP_DEPTH or self.nodes % CCP_EVERY == 0:
            # deeper down, incumbents rarely improve: sample
            self.inner.ccp(k, y, rounds=1, rows=(Gf, hf))
        if lbd >= inc.d:
            return
        j = int(np.argmin(vals / piece.reverse_scales2))
        mu = np.zeros(len(piece.reverse)) if node.mu is None else node.mu
        if not self._gap_ok(lbd):
            viol = [int(i) for i in np.argsort(vals) if vals[i] < 0] or [j]
            passes, iters = ROOT_MU if node.depth == 0 else NODE_MU
            yl = None
            for _ in range(passes):
                for jj in viol:
                    qb, mu, yl = self.bounds.search_mu(k, Gx, hx, mu, jj, iters, inc.d,
                                                       self._done)
                    lbd = max(lbd, to_dist(qb))
                    if self._done(lbd):
                        break
                if self._done(lbd) or len(viol) == 1:
                    break
            if (self.sdp.allows(node.depth) and len(piece.reverse) > 1
                    and not self._gap_ok(lbd) and lbd < inc.d):
                # coordinate ascent can stall on the nonsmooth dual: ask the SDP (Shor)
                # relaxation for joint multipliers, then evaluate them ourselves
                mu_sdp = self.bounds.sdp_multipliers(k, Gx, hx)
                gained = False
                if mu_sdp is not None:
                    out = self.bounds.lagrangian(k, Gx, hx, mu_sdp, inc.d)
                    if out is not None and to_dist(out[0]) > lbd:
                        gained = to_dist(out[0]) - lbd > 0.05 * (inc.d - lbd)
                        lbd, mu = to_dist(out[0]), mu_sdp
                        yl = out[1]
                self.sdp.record(node.depth, gained)
            if yl is not None and lbd < inc.d:
                self.inner.ccp(k, yl, rounds=1, rows=(Gf, hf))
            if lbd >= inc.d:
                return
        if self._gap_ok(lbd):
            led.settle(lbd)  # within the gap: nothing to gain
            return
        # branch: most violated constraint, coordinate with the largest secant error
        rc = piece.reverse[j]
        lo, hi = boxes[j]
        z = rc.L @ y + rc.l
        err = (z - lo) * (hi - z)
        i = int(np.argmax(hi - lo if err.max() <= 0 else err))
        width = hi[i] - lo[i]
        if width <= self.opts.min_box * max(rc.scale, 1.0):
            led.close(lbd, min_box=True)
            return
        split = float(np.clip(z[i], lo[i] + 0.1 * width, hi[i] - 0.1 * width))
        for side in (0, 1):
            nlo, nhi = lo.copy(), hi.copy()
            if side == 0:
                nhi[i] = split
            else:
                nlo[i] = split
            nb = list(boxes)
            nb[j] = (nlo, nhi)
            heapq.heappush(heap, Node(lbd, next(seq), k, nb, node.depth + 1, mu, node.faces))

    def _result(self, status: Status, lb: float) -> ProjectionResult:
        inc = self.incumbent
        y = inc.y
        dt = time.perf_counter() - self.t0
        if y is None:
            x = np.full(self.n, np.nan)
            d = math.inf
            lb = math.inf if status is Status.EMPTY else lb
        else:
            x, d = y, inc.d
            lb = min(lb, d)
        label = self.pieces[inc.piece].label if inc.piece >= 0 else ""
        return ProjectionResult(
            x=x, distance=d, lower_bound=lb, gap=(d - lb) if y is not None else math.inf,
            status=status, nodes=self.nodes, qp_solves=self.oracle.qp_solves, piece=inc.piece,
            piece_label=label, backend=self.oracle.backend_label(), solve_time=dt, point=self.x,
            message=status_message(status, y is not None), unknown_nodes=self.ledger.unknown,
            qp_time=self.oracle.qp_time,
        )
