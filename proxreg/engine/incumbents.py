"""The incumbent (best feasible point) and the inner approximations that find one.

:class:`Incumbent` accepts a point only after checking it against the piece it belongs to. The
inner approximation (a convex-concave procedure) linearises each reverse constraint at a point:
the linearised half-space lies inside the constraint, so every solve gives a feasible point.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .cuts import ConvexSolver
from .oracle import Metric

__all__ = ["Incumbent", "InnerApproximation"]


class Incumbent:
    """The best feasible point found so far: ``y``, its distance ``d`` and its piece."""

    def __init__(self, pieces, metric: Metric, feas_tol: float):
        self.pieces = pieces
        self.metric = metric
        self.feas_tol = feas_tol
        self.y: np.ndarray | None = None
        self.d = math.inf
        self.piece = -1

    def offer(self, k: int, y: np.ndarray) -> bool:
        """Accept ``y`` if it is feasible for piece ``k`` and better; return whether it was."""
        if y is None or not np.all(np.isfinite(y)):
            return False
        if self.pieces[k].violation(y.reshape(1, -1))[0] > self.feas_tol:
            return False
        return self.accept(k, y, self.metric.dist(y))

    def accept(self, k: int, y: np.ndarray, d: float) -> bool:
        """Take ``y`` (known feasible, at distance ``d``) if it is better."""
        if d < self.d:
            self.d, self.y, self.piece = d, y.copy(), k
            return True
        return False


def boundary_point(rc, y: np.ndarray) -> np.ndarray | None:
    """Return a point with ``g = 0`` near ``y``: a radial push in the constraint's frame."""
    if rc.has_linear_part or rc.c0 >= 0:
        return None
    z = rc.L @ y + rc.l
    nz = float(np.linalg.norm(z))
    if nz < 1e-12 * rc.scale:
        z = np.zeros_like(z)
        z[0] = 1.0
        nz = 1.0
    zb = z * (rc.scale / nz)
    # least-norm change of y giving that z
    dy = np.linalg.lstsq(rc.L, zb - z, rcond=None)[0]
    return y + dy


def linearised_rows(piece, y: np.ndarray):
    """Rows ``G y <= h`` of every reverse constraint linearised, all at once.

    Each is linearised at ``y``, or where ``y`` violates it at :func:`boundary_point`:
    half-spaces inside the constraints (the inner approximation). Returns ``(None, None)`` when
    a gradient vanishes (no half-space).
    """
    n = y.size
    if not piece.reverse:
        return np.zeros((0, n)), np.zeros(0)
    Ls, ls, a, c0 = piece.reverse_frames
    scale = piece.reverse_scales2 ** 0.5
    Z = Ls @ y + ls  # the frames of boundary_point
    g = piece.reverse_values(y)
    push = (g < 0) & ~np.any(a != 0, axis=1) & (c0 < 0)
    at = np.broadcast_to(y, (len(piece.reverse), n)).copy()
    if push.any():
        Zp = Z[push]
        nz = np.sqrt(np.sum(Zp * Zp, axis=1))
        small = nz < 1e-12 * scale[push]
        if small.any():
            Zp[small] = 0.0
            Zp[small, 0] = 1.0
            nz[small] = 1.0
        Zb = Zp * (scale[push] / nz)[:, None]
        at[push] = y + np.einsum("kij,kj->ki", piece.reverse_frame_pinv[push], Zb - Zp)
    C, lc = piece.reverse_centres
    Za = np.einsum("kij,kj->ki", Ls, at - C) + lc
    grad = 2.0 * np.einsum("kij,ki->kj", Ls, Za) + a
    if np.any(np.sum(grad * grad, axis=1) == 0):
        return None, None
    g0 = np.sum(Za * Za, axis=1) + np.sum(a * at, axis=1) + c0
    return -grad, g0 - np.sum(grad * at, axis=1)


class InnerApproximation:
    """Find feasible points of general pieces and offer them to the incumbent (no own state)."""

    def __init__(self, pieces, metric: Metric, convex: ConvexSolver, incumbent: Incumbent):
        self.pieces = pieces
        self.metric = metric
        self.convex = convex
        self.incumbent = incumbent

    def ccp(self, k: int, y0: np.ndarray, rounds: int = 3, rows=None,
            deadline: float | None = None) -> None:
        """Inner convex approximation: linearise each reverse constraint, solve, repeat.

        Each solve gives a feasible point (the linearised half-spaces lie inside the reverse
        constraints), and the sequence decreases to a KKT point; it stops after ``rounds``
        solves or when a round gains less than 1e-10 relative, and when it is heading for a
        point no better than the incumbent. ``rows = (G, h)``: extra rows kept in every solve
        (a node's chosen faces). ``deadline``: a ``time.perf_counter()`` value after which no
        further round starts (the projection's time limit).
        """
        piece = self.pieces[k]
        y = y0
        d_prev = math.inf
        for it in range(rounds):
            if deadline is not None and time.perf_counter() > deadline:
                return
            Gl, hl = linearised_rows(piece, y)
            if Gl is None:
                return
            if rows is not None and rows[0].shape[0]:
                Gl, hl = np.vstack([rows[0], Gl]), np.concatenate([rows[1], hl])
            if Gl.shape[0] == 0:
                return
            res = self.convex.solve(k, Gl, hl, certify=False)
            if res.status != "ok" or res.y is None:
                return
            self.incumbent.offer(k, res.y)
            d = self.metric.dist(res.y)
            if d >= d_prev * (1.0 - 1e-10):
                return  # converged
            if it >= 2 and d > self.incumbent.d * (1.0 + 1e-3):
                return  # a worse local solution: not worth more rounds
            d_prev = d
            y = res.y

    def probe(self, k: int) -> None:
        """No incumbent yet: try boundary points of each reverse constraint along its axes."""
        piece = self.pieces[k]
        cands = []
        for rc in piece.reverse:
            if rc.has_linear_part or rc.c0 >= 0:
                continue
            zc = -np.linalg.lstsq(rc.L, rc.l, rcond=None)[0]  # a point with z = 0 (the centre)
            r = rc.L.shape[0]
            for i in range(r):
                for sgn in (1.0, -1.0):
                    zb = np.zeros(r)
                    zb[i] = sgn * rc.scale * (1 + 1e-12)
                    cands.append(zc + np.linalg.lstsq(rc.L, zb, rcond=None)[0])
        cands.sort(key=lambda c: self.metric.dist(c))
        for c in cands:
            self.incumbent.offer(k, c)
        for c in cands[:4]:
            self.ccp(k, c, rounds=2)
