"""Best-first branch and bound for ``min ‖y - x‖_W  s.t.  y ∈ ∪ pieces`` (the seed's Algorithm 3).

:class:`Search` owns the node heap and combines the collaborators: the QP oracle
(:mod:`.oracle`), the convex node problems (:mod:`.cuts`), the incumbent and its inner
approximations (:mod:`.incumbents`) and the reverse-convex bounds (:mod:`.reverse`). Every bound
that closes a node is recorded in the :class:`Ledger`; the reported lower bound is the smallest
of them, so a node is never dropped without its bound being accounted for.

Pieces with two or more reverse constraints (a box minus a cluster of ellipsoids) branch in y:
a node is a box of y, every constraint's frame box is tightened to the range of its frame over
it (interval arithmetic), a constraint whose range is nonnegative on the box is dropped from the
node, one that is negative everywhere on it closes the node (no point of it is feasible), and each
live constraint enters the node's QP through two linear relaxations (the secant in its frame and
a tangent overestimator over the box); the multipliers of the Lagrangian bound move jointly
(supergradient steps). A piece with one reverse constraint branches in that constraint's frame.

Where the answer sits on a crease (two or more holes cross), the Lagrangian's Hessian at the
answer's multipliers is indefinite along a few directions: the piece's boxes are then boxes in
the eigenbasis of that Hessian, and slab products along those few axes make the Lagrangian
convex (their cost shrinks fourfold with each split of those axes only). Around each incumbent
polished to a KKT point an exclusion ball (a second-order certificate,
:func:`~proxreg.engine.incumbents.exclusion_ball`) closes the boxes inside it, and a box holding
its centre is split into the cube inside the ball and the slabs around it.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..result import ProjectionResult, Status
from ..sets.ball import Ball
from ..sets.ellipsoid import Ellipsoid
from .cuts import ConvexSolver
from .incumbents import (
    Incumbent,
    InnerApproximation,
    exclusion_ball,
    kkt_multipliers,
    polish_kkt,
)
from .messages import status_message
from .options import Options
from .oracle import Convex, Metric, QPOracle, to_dist
from .reverse import ReverseBounds, SdpBudget

__all__ = ["Search", "Ledger"]

ROOT_MU = (1, 6)  # (coordinate passes, bisection steps) of the multiplier search at the root
NODE_MU = (1, 4)  # ... at nodes branched on one constraint's frame, warm-started from the parent
ASCENT = 3  # joint supergradient steps on the multipliers at every other node
CCP_DEPTH, CCP_EVERY = 0, 16  # inner approximation at every node this shallow, else 1 in CCP_EVERY
CCP_FRESH = 16  # the Lagrangian's minimiser starts an inner approximation at every node
# while the incumbent improved within this many nodes, else 1 in CCP_EVERY
CCP_ROOT = 30  # inner-approximation rounds from each root start (stops when converged)
CCP_STARTS = 16  # root starts of the inner approximation: the nearest boundary points
OFFER_MAX = 64  # root boundary points tried as incumbents (nearest first)
BALL_SPLIT_MAX_DIM = 8  # a box is split around an exclusion ball (2n slabs) up to this dimension
YBRANCH_MIN = 1  # live reverse constraints from which a node branches on its box of y
TIE_GAP, TIE_ROUNDS, TIE_MISSES = 1e-3, 6, 3  # a node this close to the incumbent searches
# for a tie (TIE_ROUNDS of the inner approximation), until TIE_MISSES probes in a row found none
WARM_CHILD = True  # a child of a node split in y with multipliers starts from them (no plain QP)
NODE_BALLS = 2  # exclusion balls a node's relaxation may leave out (_balls_in_node)
SPLIT_BOUNDS = True  # each half of a split in y is bounded from its parent's dual data
# (ReverseBounds.split_bounds) and closed at once when that bound prunes it
DUAL_BOX = True  # a node's box is first shrunk to where its best Lagrangian leaves room for a
# point closer than the incumbent (ReverseBounds.dual_box), then split
DERIVED_STARTS = 4  # inner-approximation starts at the root of a derived piece (_derived_root)
RAY_DIRECTIONS, RAY_GROWTH, RAY_BISECT, RAY_SEED = 64, 1.15, 30, 20261217  # _ray_members
AXIS_FIRST = 0.5  # a rotated frame splits its slab axes while they are this wide relative
REFRAME_MAX = 2  # times a piece's rotated frame may be chosen again (Search._reframe)
REFRAME_MISS = 0.5  # ... when a new incumbent's negative curvature lies this far (the spectral
# norm of its negative eigenvectors' part outside the frame's slab axes) outside the frame


@dataclass(order=True)
class Node:
    """An open node: a piece, its reverse constraints' boxes, the faces chosen so far.

    ``boxes`` is ``None`` until built, else ``(Zlo, Zhi)`` (the frame boxes, one row per reverse
    constraint) or ``(Zlo, Zhi, ylo, yhi)`` (with the node's box of y); ``faces`` lists
    ``(disjunction, face)`` pairs.
    """

    bound: float  # lower bound on the distance
    seq: int
    piece: int = field(compare=False)
    boxes: tuple | None = field(compare=False)
    depth: int = field(compare=False, default=0)
    mu: np.ndarray | None = field(compare=False, default=None)
    faces: tuple = field(compare=False, default=())  # (disjunction, face) chosen so far
    fac: tuple | None = field(compare=False, default=None)  # the factored Lagrangian at mu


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
        # the normal form's pieces, then the pieces the branching on mixed disjunctions derives
        # (Piece.commit), appended as they appear; _base maps each to its normal-form piece
        pieces = list(pieces)
        self.pieces = pieces
        self._base = list(range(len(pieces)))
        self._derived: dict = {}  # (piece, mixed disjunction, constraint) -> derived piece
        self._floors: dict = {}  # id(reverse constraint) -> bounds.floor of it
        self._rowd: dict = {}  # id(rows) -> (rows, _row_dists)
        self._rooted: set = set(range(len(pieces)))  # pieces whose root work is done
        self.x = x
        self.n = x.size
        self.opts = opts
        self.t0 = time.perf_counter()
        self.metric = Metric(x, opts.W)
        scale = 1.0 + float(np.abs(x).max(initial=0.0))
        self.oracle = QPOracle(opts.backend, opts.backend_options, scale)
        self.convex = ConvexSolver(pieces, self.metric, self.oracle, opts.feas_tol,
                                   inf_radius=1e9 * scale, rel_gap=opts.rel_gap)
        self.incumbent = Incumbent(pieces, self.metric, opts.feas_tol)
        self.inner = InnerApproximation(pieces, self.metric, self.convex, self.incumbent)
        self.bounds = ReverseBounds(pieces, self.metric, self.convex)
        self._wmin = None  # λ_min(W) (see _flat)
        self.inner.flat = self.bounds.flat
        self.sdp = SdpBudget()
        self.ledger = Ledger()
        self.nodes = 0
        self.excluded = 0  # nodes closed by an exclusion ball
        self.tie_probes = 0
        self.split_closed = 0  # halves of a split closed by split_bounds, never opened
        self.dual_cuts = 0  # sides of node boxes moved by ReverseBounds.dual_box
        self._tie_misses = 0
        self._frame_cache: dict = {}
        self._eye2 = [np.eye(self.n), -np.eye(self.n)]  # a node's box rows (unrotated)
        self._no_faces = (np.zeros((0, self.n)), np.zeros(0))
        self._inc_boxes: dict = {}  # (piece, rotated) -> (incumbent distance, boxes): see
        # _incumbent_boxes
        self._rot: dict = {}  # piece -> rotation of its spatial branching (or None)
        self._reframes: dict = {}  # piece -> times its rotation was chosen again (_reframe)
        self._balls: list = []  # (piece, centre, radius, bound on ½d²): exclusion balls
        self._ball_of = None  # the incumbent point the last ball was computed for
        self._ties_seen = 0  # the incumbent's ties given a ball so far
        self._shared: dict = {}  # piece -> how many of the balls were tried for it
        self._gain = (math.inf, 0)  # (incumbent distance, node count) at its last improvement
        self._deadline = None if opts.time_limit is None else self.t0 + opts.time_limit

    # -- small helpers ---------------------------------------------------------------------
    def _late(self) -> bool:
        return self._deadline is not None and time.perf_counter() > self._deadline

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
    # A node's boxes are two arrays ``(Zlo, Zhi)`` of shape (m, n): row j bounds constraint j's
    # frame coordinates z_j = L_j y + l_j (rows past its rank are padded with [0, 0]).
    def _frames(self, k: int):
        """Per-piece data of the reverse constraints' frames, computed once."""
        fr = self._frame_cache.get(k)
        if fr is None:
            piece = self.pieces[k]
            Ls, ls, a, c0 = piece.reverse_frames
            m, n = len(piece.reverse), self.n
            ranks = np.array([rc.L.shape[0] for rc in piece.reverse], dtype=int)
            valid = (np.arange(n)[None, :] < ranks[:, None])  # (m, n) real frame rows
            full = ranks == n
            Linv = np.zeros((m, n, n))
            for j in np.flatnonzero(full):
                Linv[j] = np.linalg.inv(Ls[j])
            Lrows = Ls[valid]  # every real frame row, constraint by constraint
            fr = self._frame_cache[k] = {
                "L": Ls, "l": ls, "a": a, "c0": c0, "valid": valid, "full": full,
                "Lp": np.maximum(Ls, 0.0), "Ln": np.minimum(Ls, 0.0),
                "Mp": np.maximum(Linv, 0.0)[full], "Mn": np.minimum(Linv, 0.0)[full],
                "pure": ~np.any(a != 0, axis=1), "Lrows": Lrows,
                "linear": bool(np.any(a != 0)),
                "absQ": np.abs(np.transpose(Ls, (0, 2, 1)) @ Ls),
                "rows": np.vstack([Lrows, -Lrows]) if m else np.zeros((0, n)),
                "bbox": piece.bounding_box(),
                "wdiag": np.sqrt(np.maximum(np.diag(self.metric.Winv), 0.0)),
                "rad": np.sqrt(np.maximum(np.sum((Ls @ self.metric.Winv) * Ls, axis=2), 0.0)),
            }
        return fr

    def _rotation(self, k: int):
        """Return the frame of piece ``k``'s spatial branching, chosen once at its first node.

        ``None`` (the axes of y) unless the incumbent lies in this piece and the Hessian of
        the Lagrangian at its KKT multipliers, ``H* = W - 2Σ μ*_j Q_j``, is indefinite (the
        answer sits where two or more holes cross, and no multiplier with a definite ``H``
        bounds the node tightly). Then the frame is ``H*``'s eigenbasis ``R``: node boxes are
        boxes of ``u = Rᵀy``, and the axes of ``H*``'s negative eigenvalues carry slab products
        in the Lagrangian (:meth:`ReverseBounds.lagrangian`), so only those few axes need
        splitting near the answer. Returns ``None`` or a dict of the frame's data.
        """
        if k in self._rot:
            return self._rot[k]
        rot = None
        self._refresh_incumbent()
        inc, piece = self.incumbent, self.pieces[k]
        if inc.y is not None and len(piece.reverse) >= YBRANCH_MIN and self._holds_incumbent(k):
            mu = kkt_multipliers(piece, self.metric, inc.y)
            if mu is not None:
                Qs = piece.reverse_quadratics[0]
                H = self.metric.W - 2.0 * np.tensordot(mu, Qs, axes=1)
                w, V = np.linalg.eigh(0.5 * (H + H.T))
                if w[0] < -1e-9 * abs(w[-1]):
                    rot = self._rotation_data(k, V, w < 0, mu)
        self._rot[k] = rot
        return rot

    def _holds_incumbent(self, k: int) -> bool:
        """Return whether the incumbent is a point of piece ``k``.

        Found in it, or in a piece derived from the same normal-form piece and a member of
        ``k`` too.
        """
        inc = self.incumbent
        if inc.y is None or inc.piece < 0:
            return False
        if inc.piece == k:
            return True
        return (self._base[inc.piece] == self._base[k]
                and self.pieces[k].violation(inc.y.reshape(1, -1))[0] <= self.opts.feas_tol)

    def _reframe(self, heap, seq) -> None:
        """Choose the incumbent's piece's frame again when the incumbent moved to another corner.

        :meth:`_rotation` fixes the frame at the first incumbent. When a better one lies where
        other holes cross, its Lagrangian's Hessian ``H*`` is indefinite along other axes, which
        the frame's slab products miss: the node bounds near the answer then rise only by
        splitting (a 6-D cluster: 3 383 nodes, 502 in the answer's frame). Called after an
        improvement of the incumbent: if the negative eigenvectors of ``H*`` at it have a part of
        spectral norm above ``REFRAME_MISS`` outside the slab axes, the piece's open nodes are
        replaced by one root node of the piece (it covers them all; its bound is its own, from
        its relaxation) searched in ``H*``'s eigenbasis. At most ``REFRAME_MAX`` times per piece.
        """
        inc = self.incumbent
        k = inc.piece
        if k < 0 or inc.y is None or k not in self._rot:
            return
        if self._reframes.get(k, 0) >= REFRAME_MAX or not any(nd.piece == k for nd in heap):
            return
        self._refresh_incumbent()
        piece = self.pieces[k]
        mu = kkt_multipliers(piece, self.metric, inc.y)
        if mu is None:
            return
        H = self.metric.W - 2.0 * np.tensordot(mu, piece.reverse_quadratics[0], axes=1)
        w, V = np.linalg.eigh(0.5 * (H + H.T))
        neg = w < -1e-9 * abs(w[-1])
        if not neg.any():
            return
        rd = self._rot[k]
        Vn = V[:, neg]
        if rd is not None:
            Rn = rd["R"][:, rd["axes"]]
            if float(np.linalg.norm(Vn - Rn @ (Rn.T @ Vn), 2)) <= REFRAME_MISS:
                return
        heap[:] = [nd for nd in heap if nd.piece != k]
        heapq.heapify(heap)
        self._rot[k] = self._rotation_data(k, V, neg, mu)
        for key in [key for key in self._inc_boxes if key[0] == k]:
            del self._inc_boxes[key]
        self._reframes[k] = self._reframes.get(k, 0) + 1
        heapq.heappush(heap, Node(0.0, next(seq), k, None, 0))

    def _rotation_data(self, k: int, R, axes, mu):
        fr = self._frames(k)
        LR = fr["L"] @ R
        return {
            "R": R, "Rt": R.T.copy(), "axes": axes, "mu": mu,
            "Rtp": np.maximum(R.T, 0.0), "Rtn": np.minimum(R.T, 0.0),
            "LRp": np.maximum(LR, 0.0), "LRn": np.minimum(LR, 0.0),
            "absQ": np.abs(np.transpose(LR, (0, 2, 1)) @ LR),
            "wdiag": np.sqrt(np.maximum(np.sum(R * (self.metric.Winv @ R), axis=0), 0.0)),
            "xu": R.T @ self.x,
        }

    def _incumbent_boxes(self, k: int, rd):
        """Return the parts of :meth:`_tighten` that only the incumbent's distance changes.

        For a node with its own box (of y, or of ``u = Rᵀy`` with the rotation ``rd``): the
        piece's box of y within reach of the incumbent, the frames' boxes of that ball and,
        rotated, the box of u over them (the same interval arithmetic, kept per piece until the
        incumbent improves). Returns ``(ylo, yhi, Zlo, Zhi, ulo, uhi)`` (``Z*`` ``None`` without
        an incumbent; ``u*`` ``None`` unrotated).
        """
        best = self.incumbent.d
        key = (k, rd is not None)
        ib = self._inc_boxes.get(key)
        if ib is not None and ib[0] == best:
            return ib[1]
        fr = self._frames(k)
        ylo, yhi = fr["bbox"]
        x = self.x
        Zlo = Zhi = None
        fin = math.isfinite(best)
        if fin:
            Rad = _reach(best)
            zc = fr["L"] @ x + fr["l"]
            ylo = np.maximum(ylo, x - Rad * fr["wdiag"])
            yhi = np.minimum(yhi, x + Rad * fr["wdiag"])
            Zlo, Zhi = zc - Rad * fr["rad"], zc + Rad * fr["rad"]
        ulo = uhi = None
        if rd is not None:
            ulo, uhi = _u_box(rd, ylo, yhi, Rad if fin else None, self.n)
        out = (ylo, yhi, Zlo, Zhi, ulo, uhi)
        self._inc_boxes[key] = (best, out)
        return out

    def _tighten_rotated(self, k: int, boxes, rd):
        """:meth:`_tighten` for a piece whose node boxes are boxes of ``u = Rᵀy``."""
        fr = self._frames(k)
        if len(boxes) > 2:  # (the common case: the incumbent's parts computed once)
            _, _, Zl0, Zh0, ulo, uhi = self._incumbent_boxes(k, rd)
            if Zl0 is None:
                Zlo, Zhi = boxes[0].copy(), boxes[1].copy()
            else:
                Zlo, Zhi = np.maximum(boxes[0], Zl0), np.minimum(boxes[1], Zh0)
            ulo, uhi = np.maximum(ulo, boxes[2]), np.minimum(uhi, boxes[3])
            return _z_from_u(rd, fr, ulo, uhi, Zlo, Zhi)
        Zlo, Zhi = boxes[0].copy(), boxes[1].copy()
        ylo, yhi = fr["bbox"]
        best = self.incumbent.d
        x = self.x
        fin = math.isfinite(best)
        if fin:
            Rad = _reach(best)
            ylo, yhi, Zlo, Zhi = _within_incumbent(fr, x, Rad, ylo, yhi, Zlo, Zhi)
        if len(boxes) == 2:
            ylo, yhi = _y_box_from_frames(fr, Zlo, Zhi, ylo, yhi)
        ulo, uhi = _u_box(rd, ylo, yhi, Rad if fin else None, self.n)
        return _z_from_u(rd, fr, ulo, uhi, Zlo, Zhi)

    def _initial_boxes(self, k: int):
        fr = self._frames(k)
        self._rotation(k)  # fixed before the first box of the piece is built
        Zlo = np.where(fr["valid"], -np.inf, 0.0)
        Zhi = np.where(fr["valid"], np.inf, 0.0)
        return self._tighten(k, (Zlo, Zhi))

    def _tighten(self, k: int, boxes):
        """Bound tightening of a node's boxes; returns ``(Zlo, Zhi, (ylo, yhi))``.

        Intersects them with the range of each z_j over a box of y that contains the node: the
        piece's box, the box of the ball ``‖y - x‖_W <= best`` (no better point lies outside it),
        and, for full-rank frames, the image ``y = L_j⁻¹(z_j - l_j)`` of each constraint's box.
        Interval arithmetic only: every point of the node keeps its z_j inside the new boxes.
        """
        rd = self._rot.get(k)
        if rd is not None:
            return self._tighten_rotated(k, boxes, rd)
        fr = self._frames(k)
        if len(boxes) > 2:  # the node's own box of y (spatial branching)
            yl0, yh0, Zl0, Zh0, _, _ = self._incumbent_boxes(k, None)
            ylo, yhi = np.maximum(yl0, boxes[2]), np.minimum(yh0, boxes[3])
            if Zl0 is None:
                Zlo, Zhi = boxes[0].copy(), boxes[1].copy()
            else:
                Zlo, Zhi = np.maximum(boxes[0], Zl0), np.minimum(boxes[1], Zh0)
        else:
            Zlo, Zhi = boxes[0].copy(), boxes[1].copy()
            ylo, yhi = fr["bbox"]
            best = self.incumbent.d
            if math.isfinite(best):
                ylo, yhi, Zlo, Zhi = _within_incumbent(fr, self.x, _reach(best), ylo, yhi, Zlo,
                                                       Zhi)
        # a node with its own box of y needs only the z ranges over it; a node branched on a
        # constraint's frame first carries the frames' boxes back to y
        for _ in range(1 if len(boxes) > 2 else 2):
            if len(boxes) == 2:
                ylo, yhi = _y_box_from_frames(fr, Zlo, Zhi, ylo, yhi)
            if not _finite(ylo, yhi):
                break
            zl = fr["Lp"] @ ylo + fr["Ln"] @ yhi + fr["l"]
            zh = fr["Lp"] @ yhi + fr["Ln"] @ ylo + fr["l"]
            pad = 1e-12 * (1.0 + np.abs(zl) + np.abs(zh))
            Zlo = np.maximum(Zlo, np.where(fr["valid"], zl - pad, 0.0))
            Zhi = np.minimum(Zhi, np.where(fr["valid"], zh + pad, 0.0))
        ybox = (ylo, yhi) if _finite(ylo, yhi) else None
        return Zlo, Zhi, ybox

    def _g_bounds(self, k: int, ybox):
        """Bounds of every ``g_j`` over a box of y, and a linear overestimator of each.

        With centre ``c``, half widths ``r`` and ``u = y - c`` (``|u| <= r``), convexity and
        ``|uᵀQu| <= Σ|Q_ik| r_i r_k`` give ``g(c) + ∇g(c)ᵀu <= g(y) <= g(c) + ∇g(c)ᵀu + rᵀ|Q|r``.
        Returns ``(lower, upper, (grad, rhs))``: ``g_j >= 0`` implies ``-grad_jᵀy <= rhs_j``.
        Each bound is padded outward for rounding.
        """
        fr = self._frames(k)
        rd = self._rot.get(k)
        c = 0.5 * (ybox[0] + ybox[1])
        r = 0.5 * (ybox[1] - ybox[0])
        absQ = fr["absQ"]
        if rd is not None:  # a box of u = Rᵀy: centre R c, |(Rδ)ᵀQ(Rδ)| <= rᵀ|RᵀQR|r
            c = rd["R"] @ c
            absQ = rd["absQ"]
        Zc = fr["L"] @ c + fr["l"]
        if fr["linear"]:
            gc = _add_rows(Zc * Zc) + fr["a"] @ c + fr["c0"]
            grad = 2.0 * np.einsum("kij,ki->kj", fr["L"], Zc) + fr["a"]
        else:  # (no linear parts: the same numbers without adding zeros)
            gc = _add_rows(Zc * Zc) + fr["c0"]
            grad = 2.0 * np.einsum("kij,ki->kj", fr["L"], Zc)
        curv = absQ.reshape(len(gc), -1) @ (r[:, None] * r).ravel()
        slope = np.abs(grad if rd is None else grad @ rd["R"]) @ r
        pad = 1e-12 * (np.abs(gc) + np.abs(grad) @ np.abs(c) + curv + np.abs(fr["c0"]) + 1.0)
        return gc - slope - pad, gc + slope + curv + pad, (grad, gc - grad @ c + curv + pad)

    def _violates(self, k: int, y, vals) -> bool:
        """Whether ``y`` violates a reverse constraint by more than the feasibility tolerance.

        A quick test before :meth:`~proxreg.normal_form.Piece.violation` (which checks every
        leaf): the constraint of least ``g_j(y)``, its
        violation ``-g_j / ‖∇g_j‖`` as the piece measures it. ``False`` says nothing (the full
        check follows), so it only saves that check where it would fail.
        """
        if not vals.size:
            return False
        j = int(np.argmin(vals))
        g = float(vals[j])
        if not g < 0:
            return False
        _, _, _, _, Ls, C, lc, a, _, _ = self.bounds._piece_data(k)
        z = Ls[j] @ (y - C[j]) + lc[j]
        grad = 2.0 * (z @ Ls[j]) + a[j]
        nrm = math.sqrt(float(grad @ grad))
        return nrm > 0 and -g > self.opts.feas_tol * nrm * (1.0 + 1e-9)

    def _status_of_constraints(self, k: int, Zlo, Zhi):
        """Which reverse constraints can still fail in the node; whether one fails everywhere.

        For a constraint without a linear part, ``g = ‖z‖² + c0``: over the node's box
        ``min ‖z‖² + c0 >= 0`` means it holds everywhere in the node (inactive), and
        ``max ‖z‖² + c0 < 0`` that no point of the node satisfies it (the node is empty).
        """
        fr = self._frames(k)
        near = np.where(Zlo > 0, Zlo, np.where(Zhi < 0, -Zhi, 0.0))
        far = np.maximum(np.abs(Zlo), np.abs(Zhi))
        mn = _add_rows(near * near)
        mx = _add_rows(far * far)
        c0 = fr["c0"]
        pure = fr["pure"]
        margin = 1e-12 * (np.abs(c0) + mx)
        inactive = pure & (mn + c0 >= margin)
        empty = bool((pure & (mx + c0 < -margin)).any())
        return ~inactive, empty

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
            cands = []
            if piece.mixed:  # the alternatives' bound and nearest points; then commit the
                # reverse constraint of every hole whose rows are all beyond the incumbent
                floor_lb, mc = self._mixed_root(k)
                mc.sort(key=lambda t: t[0])
                for fl, yb in mc[:OFFER_MAX]:
                    if fl >= inc.d:
                        break
                    inc.offer(k, yb)
                if not math.isfinite(inc.d):
                    self._ray_members(k, floor_lb)
                k = self._commit_dead(k)
                piece = self.pieces[k]
                cands = [(fl, i, yb) for i, (fl, yb) in enumerate(mc)]
            x_seen = False
            for rc in piece.reverse:
                if self._late():
                    break  # floors only raise the bound: skipping the rest is safe
                fl, ybs = self.bounds.floor(rc)
                floor_lb = max(floor_lb, fl)
                at_x = len(ybs) == 1 and np.array_equal(ybs[0], self.x)
                if at_x and x_seen:
                    continue  # x itself again (a constraint x satisfies): offered once
                x_seen = x_seen or at_x
                for yb in ybs:
                    cands.append((fl, len(cands), yb))
            # each constraint's nearest boundary point is a candidate incumbent, nearest first
            # (a membership test costs O(constraints): only the nearest few are tried), and the
            # inner approximation starts from the nearest rejected ones
            # (none once the root's bound is within the gap of the incumbent: it is solved,
            # whatever they would find)
            lb0 = max(root_lb, floor_lb)
            starts = []
            for fl, _, yb in sorted(cands, key=lambda t: t[:2])[:OFFER_MAX]:
                if fl >= inc.d or self._gap_ok(lb0) or self._late():
                    break
                if not inc.offer(k, yb):
                    starts.append(yb)
            for yb in starts[:CCP_STARTS]:
                if self._gap_ok(lb0):
                    break
                self.inner.ccp(k, yb, rounds=CCP_ROOT, deadline=self._deadline, polish=True)
            if math.isfinite(inc.d) and (lb0 >= inc.d or self._gap_ok(lb0)):
                led.settle(lb0)  # solved at the root
                continue
            if res.y is not None:
                self.inner.ccp(k, res.y, rounds=CCP_ROOT, deadline=self._deadline)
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
            return self._no_faces
        G, h = np.empty((len(faces), self.n)), np.empty(len(faces))
        for t, (d, i) in enumerate(faces):
            Gd, hd = piece.alternative_rows(d)
            if i >= 0:
                G[t], h[t] = Gd[i], hd[i]
            else:  # the complement of row ~i (a mixed disjunction's child: see below)
                G[t], h[t] = -Gd[~i], -hd[~i]
        return G, h

    def _floor(self, rc):
        """:meth:`ReverseBounds.floor` of one reverse constraint, computed once."""
        out = self._floors.get(id(rc))
        if out is None:
            out = self._floors[id(rc)] = (self.bounds.floor(rc), rc)  # (rc kept: its id)
        return out[0]

    def _commit(self, k: int, i: int, r: int | None = None, rows=(), key=None) -> int:
        """Index of the piece derived from ``k`` by :meth:`~proxreg.normal_form.Piece.commit`.

        ``key`` names the derivation (pieces are derived once per key).
        """
        key = (k, i, r) if key is None else (k, i) + key
        k2 = self._derived.get(key)
        if k2 is None:
            pc = self.pieces[k].commit(i, r, rows)
            k2 = self._derived[key] = len(self.pieces)
            self.pieces.append(pc)
            self._base.append(self._base[k])
            self.convex.pools.append(list(pc.box_cuts))
        return k2

    def _row_dists(self, G, h):
        """Distance from x to each row's half-space ``G_i y <= h_i`` (in the metric), cached."""
        out = self._rowd.get(id(G))
        if out is None or out[0] is not G:
            Winv = self.metric.Winv
            nrm = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", G, Winv, G), 1e-300))
            out = self._rowd[id(G)] = (G, np.maximum(G @ self.x - h, 0.0) / nrm * (1.0 - 1e-12))
        return out[1]

    def _commit_dead(self, k: int) -> int:
        """Piece ``k`` with every hole committed whose rows cannot hold a better point.

        A mixed disjunction of one reverse constraint whose every row's half-space is at least
        the incumbent's distance from x: only its reverse constraint can hold a point closer
        than the incumbent, so the part of the piece that matters is the derived piece's
        (no branching). Returns ``k`` itself when there is none.
        """
        piece = self.pieces[k]
        d = self.incumbent.d
        if not math.isfinite(d):
            return k
        for i, (rcs, G, h) in enumerate(piece.mixed):
            if i in piece.committed or len(rcs) != 1:
                continue
            if G.shape[0] and float(self._row_dists(G, h).min()) < d:
                continue
            k = self._commit(k, i, 0, key=("dead",))
        return k

    def _derived_root(self, k: int, rows) -> float:
        """Do the root work of a derived piece, once, at its first node: candidates and bound.

        As :meth:`run` does for a piece of the normal form: each reverse constraint's nearest
        boundary points are offered (nearest first), the inner approximation starts from the
        nearest rejected ones (``DERIVED_STARTS``, the node's faces kept: ``rows``), so that
        the incumbent may lie in the piece before its branching frame is chosen
        (:meth:`_rotation`). Returns the largest floor of its reverse constraints (a bound on
        the piece).
        """
        self._rooted.add(k)
        inc = self.incumbent
        lb, cands = 0.0, []
        for rc in self.pieces[k].reverse:
            fl, ybs = self._floor(rc)
            lb = max(lb, fl)
            cands += [(fl, len(cands), yb) for yb in ybs]
        starts = []
        for fl, _, yb in sorted(cands, key=lambda t: t[:2])[:OFFER_MAX]:
            if fl >= inc.d or self._late():
                break
            if not inc.offer(k, yb):
                starts.append(yb)
        for yb in starts[:DERIVED_STARTS]:
            if self._late():
                break
            self.inner.ccp(k, yb, rounds=CCP_ROOT, rows=rows, deadline=self._deadline,
                           polish=True)
        return lb

    def _ray_members(self, k: int, lo_r: float) -> None:
        """Offer the nearest members of piece ``k`` found along fixed rays from x.

        Its holes may enclose x (every alternative's nearest point lies in another hole):
        points ``x + t u`` along the ``±`` axes and ``RAY_DIRECTIONS`` fixed directions (unit
        in the metric), ``t`` growing by ``RAY_GROWTH`` from ``lo_r`` (no member is nearer)
        to the farthest corner of the piece's box, are tested all at once; the rays with a
        member at the least ``t`` are bisected to their holes' boundary, and the members
        offered. A heuristic for the incumbent: it proves nothing.
        """
        n, x = self.n, self.x
        piece = self.pieces[k]
        lo, hi = piece.bounding_box()
        span = np.concatenate([np.abs(x - lo), np.abs(hi - x)])
        span = span[np.isfinite(span)]
        if not span.size:
            return
        U = np.random.default_rng(RAY_SEED).standard_normal((RAY_DIRECTIONS, n))
        U = np.vstack([np.eye(n), -np.eye(n), U])
        U /= np.sqrt(np.einsum("ij,jk,ik->i", U, self.metric.W, U))[:, None]
        hi_r = float(np.sqrt(n) * span.max()) * math.sqrt(float(np.abs(self.metric.W).max()))
        lo_r = max(lo_r, 1e-9 * hi_r)
        if not hi_r > lo_r:
            return
        radii = lo_r * RAY_GROWTH ** np.arange(int(math.log(hi_r / lo_r) / math.log(RAY_GROWTH))
                                                + 2)
        Y = x + radii[:, None, None] * U[None]
        ok = (piece.violation(Y.reshape(-1, n)) <= 0.0).reshape(radii.size, -1)
        hit = np.flatnonzero(ok.any(axis=1))
        if not hit.size:
            return
        i = int(hit[0])
        dirs = np.flatnonzero(ok[i])
        a = np.full(dirs.size, radii[i - 1] if i else 0.0)
        b = np.full(dirs.size, radii[i])
        for _ in range(RAY_BISECT):
            mid = 0.5 * (a + b)
            inside = piece.violation(x + mid[:, None] * U[dirs]) <= 0.0
            b = np.where(inside, mid, b)
            a = np.where(inside, a, mid)
        self.incumbent.offer_many(k, x + b[:, None] * U[dirs])

    def _mixed_root(self, k: int):
        """Root bound and candidate points of a piece's mixed disjunctions.

        Every member satisfies one alternative of each mixed disjunction, so its distance is
        at least the least distance from x to an alternative (a reverse constraint's exact
        floor, a row's half-space), for each of them: the largest of those is a bound. The
        alternatives' nearest points are candidates. Returns ``(bound, [(distance, point)])``.
        """
        piece = self.pieces[k]
        m = self.metric
        x, Winv = self.x, m.Winv
        lb, cands = 0.0, []
        for rcs, G, h in piece.mixed:
            least = math.inf
            for rc in rcs:
                fl, ybs = self._floor(rc)
                least = min(least, fl)
                cands += [(fl, yb) for yb in ybs]
            if G.shape[0]:
                WG = G @ Winv
                gap = G @ x - h
                nrm2 = np.maximum(np.einsum("ij,ij->i", WG, G), 1e-300)
                fd = np.maximum(gap, 0.0) / np.sqrt(nrm2) * (1.0 - 1e-12)
                least = min(least, float(fd.min()))
                for i in range(G.shape[0]):
                    t = max(0.0, float(gap[i])) / float(nrm2[i]) * (1.0 + 1e-12)
                    cands.append((float(fd[i]), x - t * WG[i]))
            lb = max(lb, least)
        return lb, cands

    def _branch_disjunction(self, node: Node, boxes, lbd: float, dv, heap, seq) -> None:
        """Branch on the most violated disjunction: one child per face that can still matter.

        A face ``aᵀy <= b`` farther than the incumbent from ``x`` (in the metric) cannot hold
        the answer; the distance to the face is a valid bound for its child.
        """
        k = node.piece
        piece = self.pieces[k]
        d = int(np.argmax(dv))
        G, h = piece.alternative_rows(d)
        Winv = self.metric.Winv
        gap = G @ self.x - h
        nrm = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", G, Winv, G), 1e-300))
        fdist = np.maximum(gap, 0.0) / nrm * (1.0 - 1e-12)
        nd = len(piece.disjunctions)
        if d >= nd:
            self._branch_mixed(node, boxes, lbd, d - nd, fdist, heap, seq)
            return
        for i in np.argsort(fdist):
            cb = max(lbd, float(fdist[i]))
            if cb >= self.incumbent.d:
                break
            heapq.heappush(heap, Node(cb, next(seq), k, boxes, node.depth + 1, node.mu,
                                      node.faces + ((d, int(i)),)))

    def _branch_mixed(self, node: Node, boxes, lbd: float, i: int, fdist, heap, seq) -> None:
        """Branch on mixed disjunction ``i``: one derived piece per alternative, disjoint.

        The t-th nearest row's child holds that row and the complements of the nearer rows;
        each reverse constraint's child holds the constraint and the complements of every row
        (the same union: a point of the hole's complement beyond no nearer row is in the t-th
        row's child, or beyond none). The rows are leaves of the derived pieces (their cores:
        incumbents are polished and exclusion balls computed with them). A row's child keeps
        the node's boxes (the same reverse constraints); a reverse constraint's child starts
        at its own root, bounded by the constraint's floor.
        """
        k = node.piece
        piece = self.pieces[k]
        rcs, G, h = piece.mixed[i]
        inc = self.incumbent
        negated = []
        rd = self._rot.get(k)
        for t in np.argsort(fdist):
            t = int(t)
            cb = max(lbd, float(fdist[t]))
            if cb < inc.d:
                k2 = self._commit(k, i, None, negated + [(G[t], h[t])], key=("row", t))
                keep = boxes is not None and self._rot.setdefault(k2, rd) is rd
                heapq.heappush(heap, Node(cb, next(seq), k2, boxes if keep else None,
                                          node.depth + 1 if keep else 0,
                                          node.mu if keep else None, node.faces))
            negated.append((-G[t], -h[t]))
        for r, rc in enumerate(rcs):
            cb = max(lbd, self._floor(rc)[0])
            if cb >= inc.d:
                continue
            # (depth 0: the derived piece's first node is its root)
            heapq.heappush(heap, Node(cb, next(seq), self._commit(k, i, r, negated,
                                                                  key=("rc", r)),
                                      None, 0, None, node.faces))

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
            d0 = inc.d
            self._expand(node, heap, seq)
            if inc.d < d0:
                self._reframe(heap, seq)
        return None

    def _flat(self, k: int) -> bool:
        """Whether piece ``k``'s curved leaves hold on the whole incumbent ball.

        Every point closer than the incumbent lies in ``{‖y - x‖_W < d}``; when that ball is
        inside each curved leaf (balls and ellipsoids, bounded with a margin), no point that
        can matter meets a curved boundary, and the node problems may drop the leaves: a
        relaxation (every bound stays a bound), whose answers closer than the incumbent are
        members of the leaves. Decided once per piece (the incumbent only improves); the
        piece's own check (:meth:`~proxreg.normal_form.Piece.violation`) still judges every
        point offered.
        """
        flat = self.bounds.flat
        if k in flat:
            return True
        d = self.incumbent.d
        if not math.isfinite(d):
            return False
        if self._wmin is None:
            m = self.metric
            self._wmin = 1.0 if m.identity else float(np.linalg.eigvalsh(m.W)[0])
        if not self._wmin > 0:
            return False
        reach = d / math.sqrt(self._wmin) * (1.0 + 1e-9)  # |y - x| within the ball
        for leaf in self.pieces[k].curved:
            if isinstance(leaf, Ball):
                if not (float(np.linalg.norm(self.x - leaf.center)) + reach
                        <= leaf.radius * (1.0 - 1e-9)):
                    return False
            elif isinstance(leaf, Ellipsoid):
                P = leaf.shape
                u = self.x - leaf.center
                top = float(np.abs(P).sum(axis=1).max())  # >= λ_max(P)
                if not (math.sqrt(max(float(u @ P @ u), 0.0)) + reach * math.sqrt(top)
                        <= 1.0 - 1e-9):
                    return False
            else:
                return False
        flat.add(k)
        return True

    def _ccp_due(self) -> bool:
        """Whether a node's Lagrangian minimiser should start an inner approximation.

        At every node while the incumbent keeps improving (within ``CCP_FRESH`` nodes), else
        one node in ``CCP_EVERY``: once the incumbent is (near) the answer, they only cost.
        """
        d = self.incumbent.d
        if d < self._gain[0]:
            self._gain = (d, self.nodes)
        return self.nodes - self._gain[1] <= CCP_FRESH or self.nodes % CCP_EVERY == 0

    def _tie_probe(self, k: int, y, lbd: float, rows) -> None:
        """Look for a second answer near a Lagrangian minimiser, and offer it.

        Only away from every exclusion ball (within twice its radius the ball's own answer is
        found again). A point as far from x as the incumbent (to 1e-3) is polished to a KKT
        point at once; at a node whose bound is within ``TIE_GAP`` of the incumbent (a second
        local answer as close may lie in it), the inner approximation runs from the point
        first (``TIE_ROUNDS`` rounds, the node's faces kept) and its end point is polished. A
        polished point that is feasible and as close is a tie and gets its own ball
        (:meth:`_refresh_incumbent`); the incumbent checks it like any other candidate.
        """
        inc = self.incumbent
        close = abs(self.metric.dist(y) - inc.d) <= 1e-3 * inc.d
        if not close and not lbd >= inc.d * (1.0 - TIE_GAP):
            return
        for kb, yc, rho, _ in self._balls:
            if kb == k and float(np.linalg.norm(y - yc)) <= 2.0 * rho:
                return
        if not close:
            if self._tie_misses >= TIE_MISSES:
                return
            self.tie_probes += 1
            before = (inc.d, len(inc.ties))
            y = self.inner.ccp(k, y, rounds=TIE_ROUNDS, rows=rows)
            if y is not None:
                yp = polish_kkt(self.pieces[k], self.metric, y)
                if yp is not None:
                    inc.offer(k, yp)
            # the budget: probes stop after TIE_MISSES in a row found nothing new
            self._tie_misses = 0 if (inc.d, len(inc.ties)) != before else self._tie_misses + 1
            return
        yp = polish_kkt(self.pieces[k], self.metric, y)
        if yp is not None:
            inc.offer(k, yp)

    def _refresh_incumbent(self) -> None:
        """Polish a new incumbent to a KKT point and record its exclusion ball."""
        inc = self.incumbent
        while self._ties_seen < len(inc.ties):  # a second answer of a tie: its own ball
            kt, yt = inc.ties[self._ties_seen]
            self._ties_seen += 1
            if any(kb == kt and float(np.linalg.norm(yt - c)) <= 0.5 * r
                   for kb, c, r, _ in self._balls):
                # in the middle of a ball of its piece already (a run converging to the same
                # answer offers many points within the tie band): its own ball, centred at
                # the same KKT point once polished, would add nothing
                continue
            if self.pieces[kt].reverse:
                yp = polish_kkt(self.pieces[kt], self.metric, yt)
                yp = yt if yp is None else yp
                out = exclusion_ball(self.pieces[kt], self.metric, yp)
                if out is not None:
                    self._add_ball(kt, yp, out[0], out[1])
        if inc.y is None or inc.y is self._ball_of:
            return
        if inc.piece >= 0 and self.pieces[inc.piece].reverse:
            pc = self.pieces[inc.piece]
            for _ in range(3):  # from a point short of the boundary, the active set may settle
                yp = polish_kkt(pc, self.metric, inc.y)
                # a KKT point to rounding: usually a bit closer
                if yp is None or not inc.offer(inc.piece, yp):
                    break
            out = exclusion_ball(pc, self.metric, inc.y)
            if out is not None:
                self._add_ball(inc.piece, inc.y.copy(), out[0], out[1])
        self._ball_of = inc.y

    def _add_ball(self, k: int, c, rho: float, q: float) -> None:
        """Record an exclusion ball, unless one of the piece's covers it already.

        A new incumbent a hair better than the last one (the same point, polished) gives a
        ball of about the same centre and radius; every node would test it again. It is left
        out when a recorded ball contains it and claims at least as much (``q``): leaving a
        ball out only drops a claim (so "contains" and "at least as much" are taken to a
        relative 1e-6 and 1e-9: the same ball recomputed at a point moved by rounding).
        """
        for kb, yc, r, qb in self._balls:
            if (kb == k and qb >= q - 1e-9 * abs(q)
                    and float(np.linalg.norm(c - yc)) + rho <= r * (1.0 + 1e-6)):
                return
        self._balls.append((k, c, rho, q))

    def _share_balls(self, k: int) -> None:
        """Give piece ``k`` its own ball at every ball centre of another piece that lies in it.

        Pieces overlap (the faces of a polytope's complement, the members of a union): an
        answer found in one piece may be a point of another, whose nodes around it would
        otherwise be split down to the gap. The ball is that piece's own second-order
        certificate (:func:`~proxreg.engine.incumbents.exclusion_ball` of its constraints at
        the point), computed once per piece and centre.
        """
        piece = self.pieces[k]
        if not piece.reverse:
            return
        start, end = self._shared.get(k, 0), len(self._balls)
        if start >= end:
            return  # every ball was tried for this piece already
        self._shared[k] = end
        for i in range(start, end):
            kb, yc, _, _ = self._balls[i]
            if kb == k:
                continue
            if any(kk == k and np.array_equal(c, yc) for kk, c, _, _ in self._balls):
                continue
            if piece.violation(yc.reshape(1, -1))[0] > self.opts.feas_tol:
                continue
            out = exclusion_ball(piece, self.metric, yc)
            if out is not None:
                self._add_ball(k, yc, out[0], out[1])

    def _rotated_centre(self, rd, i: int):
        """``Rᵀc`` of exclusion ball ``i`` in the rotated frame ``rd`` (balls are only added)."""
        cs = rd.setdefault("centres", [])
        while len(cs) <= i:
            cs.append(rd["Rt"] @ self._balls[len(cs)][1])
        return cs[i]

    def _excluded(self, k: int, node: Node, ybox) -> bool:
        """Close a node whose box lies in an exclusion ball of an incumbent (settled).

        :func:`~proxreg.engine.incumbents.exclusion_ball` proves that no feasible point of the
        piece within ``ρ0`` of the incumbent is closer (up to rounding); a node inside that
        ball carries that bound. Balls of former incumbents stay valid.
        """
        inc = self.incumbent
        self._refresh_incumbent()
        if not self._balls:
            return False
        self._share_balls(k)
        rd = self._rot.get(k)
        lo, hi = ybox
        for i, (kb, yc, rho, q) in enumerate(self._balls):
            if kb != k:
                continue
            c = yc if rd is None else self._rotated_centre(rd, i)
            far = np.maximum(np.abs(lo - c), np.abs(hi - c))
            if float(far @ far) <= rho * rho:
                lb = max(node.bound, to_dist(q))
                if lb >= inc.d or self._gap_ok(lb):
                    self.ledger.settle(min(lb, inc.d))
                    self.excluded += 1
                    return True
        return False

    def _balls_in_node(self, k: int, node: Node, ybox):
        """Rows that leave out of a node's relaxation the exclusion balls meeting its box.

        A ball whose bound is within the gap (or past the incumbent) settles its own part of
        the node (recorded here, with the node's bound: the part's bound is the larger of
        the two), so the rest of the node has ``‖u - c‖ >= ρ``, and the secant of ``‖u -
        c‖²`` over the box (``(u_i - c_i)² <= (a_i + b_i)(u_i - c_i) - a_i b_i`` on ``[c_i +
        a_i, c_i + b_i]``) turns that into one linear row, padded outward for rounding (it
        cuts off the box's corner inside the ball). At most ``NODE_BALLS`` balls, newest
        first, skipping one whose centre lies within half the radius of a ball taken.
        Returns ``(rows, rhs)`` in y or ``None``.
        """
        if not self._balls:
            return None
        inc = self.incumbent
        rd = self._rot.get(k)
        lo, hi = ybox
        C, rho, G, h = [], [], [], []
        for i in range(len(self._balls) - 1, -1, -1):
            kb, yc, r, q = self._balls[i]
            if kb != k:
                continue
            lb_ball = to_dist(q)
            if not (lb_ball >= inc.d or self._gap_ok(lb_ball)):
                continue
            if any(float(np.linalg.norm(yc - c)) <= 0.5 * rr
                   for c, rr in zip(C, rho, strict=True)):
                continue
            c = yc if rd is None else self._rotated_centre(rd, i)
            a, b = lo - c, hi - c
            gap = np.where(a > 0, a, np.where(b < 0, -b, 0.0))
            if float(gap @ gap) >= r * r:
                continue  # the box misses the ball
            self.ledger.settle(min(max(node.bound, lb_ball), inc.d))
            s_ = a + b
            ab = float(a @ b)
            sc = float(s_ @ c)
            C.append(yc)
            rho.append(r)
            G.append(-s_ if rd is None else -(rd["R"] @ s_))
            h.append(-r * r - ab - sc + 1e-12 * (r * r + abs(ab) + abs(sc) + 1.0))
            if len(C) >= NODE_BALLS:
                break
        if not C:
            return None
        return np.array(G), np.array(h)

    def _split_around_ball(self, node: Node, Zlo, Zhi, ybox, lbd: float, mu, heap,
                           seq) -> bool:
        """Split a box holding an exclusion ball's centre: the cube in the ball, slabs around.

        The slabs and the cube partition the box. The cube of half width ``ρ0/√n`` about the
        centre lies in the ball: it is settled with the ball's bound. Each slab keeps the
        node's bound and is at least ``ρ0/√n`` from the centre along one axis, where the
        distance grows past the gap long before the relaxations would close a box holding the
        centre.
        """
        k = node.piece
        n = self.n
        if not self._balls or n > BALL_SPLIT_MAX_DIM:
            return False  # 2n slabs: only in low dimension
        rd = self._rot.get(k)
        lo, hi = ybox
        for i in range(len(self._balls) - 1, -1, -1):
            kb, yc, rho, q = self._balls[i]
            if kb != k:
                continue
            c = yc if rd is None else self._rotated_centre(rd, i)
            if (c < lo).any() or (c > hi).any():
                continue
            lb_ball = to_dist(q)
            if not (lb_ball >= self.incumbent.d or self._gap_ok(lb_ball)):
                continue
            s_ = rho / math.sqrt(n) * (1.0 - 1e-9)
            ilo, ihi = np.maximum(lo, c - s_), np.minimum(hi, c + s_)
            if (ilo <= lo).all() and (ihi >= hi).all():
                continue  # the box is inside the cube (closed on expansion)
            self.ledger.settle(min(max(lbd, lb_ball), self.incumbent.d))
            self.excluded += 1
            cur_lo, cur_hi = lo.copy(), hi.copy()
            for i in range(n):
                if cur_lo[i] < ilo[i]:
                    a, b = cur_lo.copy(), cur_hi.copy()
                    b[i] = ilo[i]
                    heapq.heappush(heap, Node(lbd, next(seq), k, (Zlo, Zhi, a, b),
                                              node.depth + 1, mu, node.faces))
                if cur_hi[i] > ihi[i]:
                    a, b = cur_lo.copy(), cur_hi.copy()
                    a[i] = ihi[i]
                    heapq.heappush(heap, Node(lbd, next(seq), k, (Zlo, Zhi, a, b),
                                              node.depth + 1, mu, node.faces))
                cur_lo[i], cur_hi[i] = ilo[i], ihi[i]
            return True
        return False

    def _expand(self, node: Node, heap, seq) -> None:
        k = node.piece
        piece = self.pieces[k]
        if len(piece.committed) < len(piece.mixed):
            k2 = self._commit_dead(k)
            if k2 != k:  # holes whose rows the incumbent put out of reach: commit them
                moved = self._moved(node, k2)
                if moved is not None:
                    node, k, piece = moved, k2, self.pieces[k2]
        inc, led = self.incumbent, self.ledger
        if node.boxes is None and k not in self._rooted:
            lb = self._derived_root(k, self._face_rows(k, node.faces))
            if lb >= inc.d:
                return
            if lb > node.bound:
                node = Node(lb, node.seq, k, None, node.depth, node.mu, node.faces)
        if node.boxes is None:
            Zlo, Zhi, ybox = self._initial_boxes(k)
        else:
            Zlo, Zhi, ybox = self._tighten(k, node.boxes)
        if (Zlo > Zhi).any() or (ybox is not None and (ybox[0] > ybox[1]).any()):
            return  # no point of this node is closer than the incumbent
        if not _finite(Zlo, Zhi):
            # no finite box (no incumbent and an unbounded core): no relaxation to branch on
            led.close(node.bound, unknown=True)
            return
        if ybox is not None and self._excluded(k, node, ybox):
            return
        fr = self._frames(k)
        live, empty = self._status_of_constraints(k, Zlo, Zhi)
        tangent = None
        if ybox is not None and live.any():
            gmin, gmax, row = self._g_bounds(k, ybox)
            if (live & (gmax < 0)).any():
                return  # a reverse constraint fails at every point of the box
            live &= gmin < 0  # else it holds on the whole box
            tangent = row
        if empty:
            return  # a reverse constraint fails at every point of the node
        boxes = (Zlo, Zhi)
        Gf, hf = self._face_rows(k, node.faces)
        valid = fr["valid"]
        s_ = Zlo + Zhi
        # the secant of each z_ji² over [lo, hi]: g_j >= 0 implies a linear row
        Gsec = -(np.einsum("ki,kij->kj", s_, fr["L"]) + fr["a"])
        hsec = np.einsum("ki,ki->k", s_, fr["l"]) - _add_rows(Zlo * Zhi) + fr["c0"]
        ybranch = ybox is not None and int(live.sum()) >= YBRANCH_MIN
        if ybranch:  # the box of y bounds the node
            Gs, hs = [Gf, Gsec[live]], [hf, hsec[live]]
        else:  # branched on a constraint's frame: its slabs bound the node
            Gs = [Gf, fr["rows"], Gsec[live]]
            hs = [hf, Zhi[valid] - fr["l"][valid], fr["l"][valid] - Zlo[valid], hsec[live]]
        rd = self._rot.get(k)
        frame = None
        if ybox is not None:
            if rd is None:
                Gs += self._eye2
            else:
                Gs += rd.setdefault("Rt2", [rd["Rt"], -rd["Rt"]])
            hs += [ybox[1], -ybox[0]]
            if rd is not None:
                frame = (rd["R"], ybox[0], ybox[1], rd["axes"])
            if tangent is not None and live.any():
                Gs.append(-tangent[0][live])
                hs.append(tangent[1][live])
        if ybranch and node.depth > 0:
            near = self._balls_in_node(k, node, ybox)
            if near is not None:  # the node outside them: the secant row of each
                Gs.append(near[0])
                hs.append(near[1])
        Gx, hx = np.vstack(Gs), np.concatenate(hs)
        self.bounds.node_best = (-math.inf, None)  # the Lagrangians of this node's rows only
        vals = None
        first = None  # the Lagrangian at the parent's multipliers, in place of the plain QP
        direct = self.bounds.direct and (not piece.curved or self._flat(k))
        if (WARM_CHILD and direct and ybranch and node.depth > 0 and node.mu is not None
                and not piece.disjunctions and not piece.mixed):
            mu0 = np.where(live, node.mu, 0.0)
            if mu0.any():
                first = self.bounds.lagrangian(k, Gx, hx, mu0, inc.d, frame, node.fac)
        if first is not None:
            self.nodes += 1
            if first[1] is None:
                return  # the relaxation is infeasible
            self.bounds.first = (Gx, mu0, first, self.bounds.last_beta, self.bounds.last_fac)
            res = Convex("ok", first[1], first[0], exact=False)
            vals = first[2]
        elif direct:
            res, vals = self.bounds.relaxation(k, Gx, hx, inc.d)
            self.nodes += 1
        else:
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
        if vals is None:
            vals = self.bounds.values(k, y)
        if res.exact and not self._violates(k, y, vals):
            if piece.violation(y.reshape(1, -1))[0] <= self.opts.feas_tol:
                inc.offer(k, y)
                led.solve(lbd)
                return  # the relaxation's answer is feasible: this node is solved
        if piece.disjunctions or piece.mixed:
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
        mu = np.zeros(len(piece.reverse)) if node.mu is None else node.mu.copy()
        mu[~live] = 0.0  # constraints that hold on the whole node need no multiplier
        fac = None
        if not self._gap_ok(lbd):
            passes, iters = ROOT_MU if node.depth == 0 else NODE_MU
            yl = None
            if node.depth == 0 and self._holds_incumbent(k):
                # the incumbent's KKT multipliers: exact when the Lagrangian is convex there
                self._refresh_incumbent()
                mu_k = kkt_multipliers(piece, self.metric, inc.y)
                if mu_k is not None:
                    qb, mu2, yl2 = self.bounds.ascent(k, Gx, hx, np.where(live, mu_k, 0.0),
                                                      live, ASCENT, inc.d, self._done, frame)
                    if to_dist(qb) > lbd:
                        lbd, mu, yl = to_dist(qb), mu2, yl2
                    if self._done(lbd):
                        passes = 0
            if node.depth > 0 and ybranch:
                qb, mu, yl = self.bounds.ascent(k, Gx, hx, mu, live, ASCENT, inc.d, self._done,
                                                frame)
                fac = self.bounds.best_fac  # (the children start from mu: its factor)
                lbd = max(lbd, to_dist(qb))
                passes = 0
            viol = _most_violated(vals, live, piece)[0] if passes else ()
            for _ in range(passes):
                for jj in viol:
                    qb, mu, yl = self.bounds.search_mu(k, Gx, hx, mu, jj, iters, inc.d,
                                                       self._done)
                    lbd = max(lbd, to_dist(qb))
                    if self._done(lbd):
                        break
                if self._done(lbd) or len(viol) == 1:
                    break
            if frame is not None and node.depth == 0 and not self._done(lbd):
                # from the incumbent's KKT multipliers, with slab products on the frame
                qb, mu2, yl2 = self.bounds.ascent(k, Gx, hx, rd["mu"], live, ASCENT, inc.d,
                                                  self._done, frame)
                if to_dist(qb) > lbd:
                    lbd, mu, yl = to_dist(qb), mu2, yl2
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
                if self._ccp_due():
                    self.inner.ccp(k, yl, rounds=1, rows=(Gf, hf))
                else:
                    self._tie_probe(k, yl, lbd, (Gf, hf))
            if lbd >= inc.d:
                return
        if self._gap_ok(lbd):
            led.settle(lbd)  # within the gap: nothing to gain
            return
        if ybranch:
            if self._split_around_ball(node, Zlo, Zhi, ybox, lbd, mu, heap, seq):
                return
            # spatial branching on y: every constraint's box shrinks through the tightening
            ylo, yhi = ybox
            dual = self.bounds.node_best[1]  # the node's best Lagrangian (this node's rows)
            if dual is not None and DUAL_BOX and math.isfinite(inc.d):
                # first the parts of the box that the best Lagrangian puts beyond the incumbent
                nlo, nhi = self.bounds.dual_box(
                    dual, rd["Rt"] if rd is not None else self._eye2[0], ylo, yhi, inc.d)
                if nlo is not ylo:
                    self.dual_cuts += int(np.sum(nlo != ylo) + np.sum(nhi != yhi))
                    if (nlo > nhi).any():
                        return  # every part of the node is beyond the incumbent
                    ylo, yhi = nlo, nhi
                    ybox = (ylo, yhi)
            wy = (yhi - ylo) / (fr["wdiag"] if rd is None else rd["wdiag"])
            if rd is not None:
                # the slab axes first: near the answer only they need splitting
                ax = rd["axes"]
                if wy[ax].max() >= AXIS_FIRST * wy[~ax].max(initial=0.0):
                    wy = np.where(ax, wy, 0.0)
            i = int(np.argmax(wy))
            width = yhi[i] - ylo[i]
            if width <= self.opts.min_box * max(1.0, float(np.abs(ybox).max())):
                led.close(lbd, min_box=True)
                return
            split = 0.5 * (ylo[i] + yhi[i])
            cut = None
            if dual is not None and SPLIT_BOUNDS:
                # each half's bound from the node's best Lagrangian with the half's face added
                a = rd["Rt"][i] if rd is not None else self._eye2[0][i]
                cut = self.bounds.split_bounds(dual, a, split)
            for side in (0, 1):
                cb = lbd
                if cut is not None:
                    cb = max(lbd, to_dist(cut[side]))
                    if cb >= inc.d:
                        self.split_closed += 1
                        continue  # no point of this half is closer than the incumbent
                    if self._gap_ok(cb):
                        self.split_closed += 1
                        led.settle(cb)
                        continue
                nlo, nhi = ylo.copy(), yhi.copy()
                if side == 0:
                    nhi[i] = split
                else:
                    nlo[i] = split
                heapq.heappush(heap, Node(cb, next(seq), k, (Zlo, Zhi, nlo, nhi),
                                          node.depth + 1, mu, node.faces, fac))
            return
        # branch: most violated constraint, coordinate with the largest secant error
        j = _most_violated(vals, live, piece)[1]
        rc = piece.reverse[j]
        r = rc.L.shape[0]
        lo, hi = Zlo[j, :r], Zhi[j, :r]
        z = rc.L @ y + rc.l
        err = (z - lo) * (hi - z)
        i = int(np.argmax(hi - lo if err.max() <= 0 else err))
        width = hi[i] - lo[i]
        if width <= self.opts.min_box * max(rc.scale, 1.0):
            led.close(lbd, min_box=True)
            return
        split = float(np.clip(z[i], lo[i] + 0.1 * width, hi[i] - 0.1 * width))
        for side in (0, 1):
            nlo, nhi = Zlo.copy(), Zhi.copy()
            if side == 0:
                nhi[j, i] = split
            else:
                nlo[j, i] = split
            nb = (nlo, nhi) + ((ybox[0], ybox[1]) if ybox is not None else ())
            heapq.heappush(heap, Node(lbd, next(seq), k, nb, node.depth + 1, mu, node.faces))

    def _moved(self, node: Node, k2: int):
        """``node`` as a node of the derived piece ``k2`` (``None`` when its boxes cannot move).

        The same region: a node without boxes starts as ``k2``'s root; a node with its own box
        of y (unrotated) keeps it, and ``k2`` is then branched unrotated.
        """
        if node.boxes is None:
            return Node(node.bound, node.seq, k2, None, 0, None, node.faces)
        if len(node.boxes) != 4 or self._rot.get(node.piece) is not None:
            return None
        rd = self._rot.setdefault(k2, None)
        if rd is not None:
            return None
        fr = self._frames(k2)
        Zlo = np.where(fr["valid"], -np.inf, 0.0)
        Zhi = np.where(fr["valid"], np.inf, 0.0)
        return Node(node.bound, node.seq, k2, (Zlo, Zhi, node.boxes[2], node.boxes[3]),
                    node.depth, None, node.faces)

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
        piece = self._base[inc.piece] if inc.piece >= 0 else inc.piece
        return ProjectionResult(
            x=x, distance=d, lower_bound=lb, gap=(d - lb) if y is not None else math.inf,
            status=status, nodes=self.nodes, qp_solves=self.oracle.qp_solves, piece=piece,
            piece_label=label, backend=self.oracle.backend_label(), solve_time=dt, point=self.x,
            message=status_message(status, y is not None), unknown_nodes=self.ledger.unknown,
            qp_time=self.oracle.qp_time,
        )


def _u_box(rd, ylo, yhi, Rad, n):
    """Return the box of ``u = Rᵀy`` over the box ``[ylo, yhi]``, padded for rounding.

    Within the incumbent's reach ``Rad`` of ``x`` (``None``: no incumbent).
    """
    ulo, uhi = np.full(n, -np.inf), np.full(n, np.inf)
    if _finite(ylo, yhi):
        ul = rd["Rtp"] @ ylo + rd["Rtn"] @ yhi
        uh = rd["Rtp"] @ yhi + rd["Rtn"] @ ylo
        pad = 1e-12 * (1.0 + np.abs(ul) + np.abs(uh))
        ulo, uhi = ul - pad, uh + pad
    if Rad is not None:
        ulo = np.maximum(ulo, rd["xu"] - Rad * rd["wdiag"])
        uhi = np.minimum(uhi, rd["xu"] + Rad * rd["wdiag"])
    return ulo, uhi


def _z_from_u(rd, fr, ulo, uhi, Zlo, Zhi):
    """Return ``(Zlo, Zhi, (ulo, uhi))``: the frames' boxes tightened by the box of u.

    An unbounded box of u tightens nothing and is returned as ``None``.
    """
    if not _finite(ulo, uhi):
        return Zlo, Zhi, None
    zl = rd["LRp"] @ ulo + rd["LRn"] @ uhi + fr["l"]
    zh = rd["LRp"] @ uhi + rd["LRn"] @ ulo + fr["l"]
    pad = 1e-12 * (1.0 + np.abs(zl) + np.abs(zh))
    Zlo = np.maximum(Zlo, np.where(fr["valid"], zl - pad, 0.0))
    Zhi = np.minimum(Zhi, np.where(fr["valid"], zh + pad, 0.0))
    return Zlo, Zhi, (ulo, uhi)


def _y_box_from_frames(fr, Zlo, Zhi, ylo, yhi):
    """Tighten a box of y by the boxes of the full-rank constraint frames ``z = Ly + l``.

    Each such frame maps back by interval arithmetic (``Mp``, ``Mn``: the positive and negative
    parts of ``L⁻¹``), rounded outward since the interval products are computed in floating
    point. Frames with an infinite side are skipped.
    """
    full = fr["full"]
    if not (full.any() and _finite(Zlo[full], Zhi[full])):
        return ylo, yhi
    dlo, dhi = Zlo[full] - fr["l"][full], Zhi[full] - fr["l"][full]
    Ylo = np.einsum("kij,kj->ki", fr["Mp"], dlo) + np.einsum("kij,kj->ki", fr["Mn"], dhi)
    Yhi = np.einsum("kij,kj->ki", fr["Mp"], dhi) + np.einsum("kij,kj->ki", fr["Mn"], dlo)
    pad = 1e-12 * (1.0 + np.abs(Ylo) + np.abs(Yhi))
    return np.maximum(ylo, (Ylo - pad).max(axis=0)), np.minimum(yhi, (Yhi + pad).min(axis=0))


def _most_violated(vals, live, piece):
    """Return ``(violated, j)``: the violated live constraints and the least relative one.

    ``violated``: the live constraints that ``vals`` violates, most violated first (``[j]``
    if none); ``j``: the live one of least relative value ``g_j / scale_j²`` (the constraint
    a node branched on a frame splits).
    """
    rel = np.where(live, vals / piece.reverse_scales2, np.inf)
    j = int(np.argmin(rel))
    return [int(i) for i in np.argsort(vals) if vals[i] < 0 and live[i]] or [j], j


def _add_rows(A):
    """``np.sum(A, axis=1)`` without the wrapper (the same reduction, bit for bit)."""
    return np.add.reduce(A, axis=1)


def _finite(a, b) -> bool:
    """Whether every entry of ``a`` and ``b`` is finite.

    One sum each: an infinity or NaN, or a sum that overflows, says no (every caller then
    takes the weaker path).
    """
    return math.isfinite(float(a.sum()) + float(b.sum()))


def _reach(best: float) -> float:
    """Pad the incumbent's distance for rounding: no point farther from x can matter."""
    return best * (1 + 1e-9) + 1e-12


def _within_incumbent(fr, x, R, ylo, yhi, Zlo, Zhi):
    """Tighten the boxes of y and of each frame's z to the points within ``R`` of ``x``.

    Only points nearer than the incumbent (``R`` from :func:`_reach`, in the metric) can
    matter: their coordinates lie within ``R·wdiag`` of ``x`` and each frame's within
    ``R·rad`` of its image of ``x``.
    """
    zc = fr["L"] @ x + fr["l"]
    return (np.maximum(ylo, x - R * fr["wdiag"]), np.minimum(yhi, x + R * fr["wdiag"]),
            np.maximum(Zlo, zc - R * fr["rad"]), np.minimum(Zhi, zc + R * fr["rad"]))
