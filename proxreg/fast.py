"""A compiled single-point projector for sets whose pieces all have a closed form.

:func:`proxreg.project` and :func:`proxreg.project_batch` validate their input and build a
result object on every call: tens of microseconds that dominate when one small action is
projected per environment step. :func:`compile_projector` does that work once::

    import numpy as np, proxreg
    from proxreg.fast import compile_projector

    K = proxreg.Box([-2.0], [-0.5]) | proxreg.Box([0.5], [2.0])
    proj = compile_projector(K)
    y, distance, piece = proj(np.array([0.1]))      # y = [0.5], distance 0.4, piece 1

Only Euclidean projections onto sets whose normal-form pieces are all closed-form (boxes,
balls, half-spaces, outsides of balls, and unions of these) are compiled; for any other set
:func:`compile_projector` raises :class:`~proxreg.NotRepresentableError` and
:func:`has_closed_form` returns False (use :func:`proxreg.project`). The answer is the same
as :func:`proxreg.project`'s: the nearest point of the nearest piece, ties going to the
piece of lowest index, exact (no search, so no gap), a point of ``K`` passed through
unchanged with distance 0. :meth:`ClosedFormProjector.project`'s result reports the tolerances
:func:`proxreg.project` uses by default for ``K`` (``1e-9`` times its scale), which its exact
answers meet.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ._frame import default_tolerances
from .errors import DimensionError, InvalidPointError, NotRepresentableError
from .result import ProjectionResult, Status
from .sets.ball import Ball
from .sets.base import Set
from .sets.box import Box
from .sets.halfspace import Halfspace

__all__ = ["ClosedFormProjector", "compile_projector", "has_closed_form"]


def has_closed_form(K: Set) -> bool:
    """Whether every normal-form piece of ``K`` has a closed-form Euclidean projection."""
    if not isinstance(K, Set):
        raise TypeError(f"`K` must be a proxreg set, got {type(K).__name__}")
    return all(pc.has_closed_form for pc in K.pieces)


def _kind(pc) -> str:
    if pc.kind == "leaf":
        leaf = pc.leaves[0]
        if type(leaf) is Box:
            return "box"
        if type(leaf) is Ball:
            return "ball"
        if type(leaf) is Halfspace:
            return "halfspace"
        return "other"
    if pc.kind == "outside_ball":
        return "outside_ball"
    return "other"


_SCALAR_PIECES = 6


def _piece_function(kind: str, pc, e1: np.ndarray):
    """``f(x) -> (y, distance)``: the projection onto one closed-form piece."""
    if kind == "box":
        lo, hi = pc.leaves[0].lo, pc.leaves[0].hi

        def f(x):
            y = np.minimum(np.maximum(x, lo), hi)
            D = y - x
            return y, math.sqrt(D @ D)
    elif kind == "ball":
        c, r = pc.leaves[0].center, pc.leaves[0].radius

        def f(x):
            D = x - c
            nd = math.sqrt(D @ D)
            if nd <= r:
                return x, 0.0
            return c + D * (r / nd), nd - r
    elif kind == "halfspace":
        a, b = pc.leaves[0].a, pc.leaves[0].b
        nn = float(a @ a)
        na = math.sqrt(nn)

        def f(x):
            s = float(a @ x) - b
            if s <= 0.0:
                return x, 0.0
            return x - (s / nn) * a, s / na
    else:  # outside of a ball
        src = pc.reverse[0].source
        c, r = src.center, src.radius

        def f(x):
            D = x - c
            nd = math.sqrt(D @ D)
            if nd >= r:
                return x, 0.0
            if nd == 0.0:
                return c + r * e1, r
            return c + D * (r / nd), r - nd
    return f


def _intervals(kind: str, pc) -> tuple[tuple[float, float], ...]:
    """Return a one-dimensional closed-form piece as a union of closed intervals."""
    inf = math.inf
    if kind == "box":
        return ((float(pc.leaves[0].lo[0]), float(pc.leaves[0].hi[0])),)
    if kind == "ball":
        c, r = float(pc.leaves[0].center[0]), float(pc.leaves[0].radius)
        return ((c - r, c + r),)
    if kind == "halfspace":
        a, b = float(pc.leaves[0].a[0]), float(pc.leaves[0].b)
        return ((-inf, b / a),) if a > 0 else ((b / a, inf),)
    src = pc.reverse[0].source  # outside of a ball; its centre goes to c + r (as e1 does)
    c, r = float(src.center[0]), float(src.radius)
    return ((c + r, inf), (-inf, c - r))


class ClosedFormProjector:
    """The Euclidean projection onto a closed-form set ``K``, for one point at a time.

    Build it with :func:`compile_projector`. Calling it on a float64 array of shape
    ``(K.dim,)`` returns ``(y, distance, piece)``: the projection, ``‖y - x‖`` and the index
    of the normal-form piece ``y`` lies on (into ``K.pieces``). The input is not validated
    beyond its shape (the caller owns it); :meth:`project` validates and returns a
    :class:`~proxreg.ProjectionResult`.

    Attributes
    ----------
    K : proxreg.Set
        The set.
    dim : int
        Its dimension.
    labels : tuple of str
        ``K.pieces[k].label`` for each piece ``k``.
    """

    def __init__(self, K: Set) -> None:
        if not has_closed_form(K):
            raise NotRepresentableError(
                "compile_projector needs a set whose pieces all have a closed-form projection "
                "(boxes, balls, half-spaces, outsides of balls and their unions); "
                "use proxreg.project for this set"
            )
        self.K = K
        self.dim = K.dim
        # what proxreg.project reports with default options (the answers here are exact)
        self._feas_tol, self._abs_gap = default_tolerances(K)
        pieces = K.pieces
        self._m = len(pieces)
        self.labels = tuple(pc.label for pc in pieces)
        groups: dict[str, list[int]] = {}
        for k, pc in enumerate(pieces):
            groups.setdefault(_kind(pc), []).append(k)
        self._groups = []
        for kind, idx in groups.items():
            ix = np.array(idx)
            if kind == "box":
                data = (np.array([pieces[k].leaves[0].lo for k in idx]),
                        np.array([pieces[k].leaves[0].hi for k in idx]))
            elif kind == "ball":
                data = (np.array([pieces[k].leaves[0].center for k in idx]),
                        np.array([pieces[k].leaves[0].radius for k in idx]))
            elif kind == "halfspace":
                A = np.array([pieces[k].leaves[0].a for k in idx])
                data = (A, np.array([pieces[k].leaves[0].b for k in idx]),
                        np.sum(A * A, axis=1))
            elif kind == "outside_ball":
                data = (np.array([pieces[k].reverse[0].source.center for k in idx]),
                        np.array([pieces[k].reverse[0].source.radius for k in idx]))
            else:
                data = tuple(pieces[k] for k in idx)
            self._groups.append((kind, ix, data))
        self._single = self._groups[0] if len(self._groups) == 1 else None
        self._e1 = np.eye(self.dim)[0]
        # a few pieces: one small function per piece beats array operations over groups
        self._scalar = None
        if self._m <= _SCALAR_PIECES and all(_kind(pc) != "other" for pc in pieces):
            self._scalar = [_piece_function(_kind(pc), pc, self._e1) for pc in pieces]
        # one dimension: every closed-form piece is one interval or two (outside a ball)
        self._intervals = None
        if self.dim == 1 and all(_kind(pc) != "other" for pc in pieces):
            self._intervals = [_intervals(_kind(pc), pc) for pc in pieces]

    # -- the projection ----------------------------------------------------------------------
    def _candidates(self, kind: str, data, x: np.ndarray) -> np.ndarray:
        """Projection of ``x`` onto each piece of one group, shape ``(len(group), dim)``."""
        if kind == "box":
            lo, hi = data
            return np.minimum(np.maximum(x, lo), hi)
        if kind == "ball":
            c, r = data
            D = x - c
            nd = np.sqrt(np.sum(D * D, axis=1))
            scale = np.minimum(1.0, r / np.maximum(nd, 1e-300))
            return c + D * scale[:, None]
        if kind == "halfspace":
            A, b, nn = data
            t = np.maximum(0.0, A @ x - b) / nn
            return x - t[:, None] * A
        if kind == "outside_ball":
            c, r = data
            D = x - c
            nd = np.sqrt(np.sum(D * D, axis=1))
            U = np.where((nd > 0)[:, None], D / np.where(nd > 0, nd, 1.0)[:, None], self._e1)
            return np.where((nd >= r)[:, None], x, c + r[:, None] * U)
        P = x.reshape(1, -1)
        return np.vstack([pc.project_closed_form(P) for pc in data])

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, float, int]:
        """Project one point: return ``(y, distance, piece)``."""
        if self._scalar is not None:
            best, yb, kb = np.inf, x, -1
            for k, f in enumerate(self._scalar):
                y, d = f(x)
                if d == 0.0:
                    return x.copy(), 0.0, k
                if d < best:
                    best, yb, kb = d, y, k
            return yb, float(best), kb
        g = self._single
        if g is not None:
            Y = self._candidates(g[0], g[2], x)
            D = Y - x
            d2 = np.einsum("ij,ij->i", D, D)
            j = int(d2.argmin())
            k = int(g[1][j])
            dist = math.sqrt(d2[j])
            return (Y[j] if dist > 0 else x.copy()), dist, k
        d2 = np.empty(self._m)
        Ys = np.empty((self._m, self.dim))
        for kind, ix, data in self._groups:
            Y = self._candidates(kind, data, x)
            D = Y - x
            d2[ix] = np.einsum("ij,ij->i", D, D)
            Ys[ix] = Y
        k = int(d2.argmin())
        dist = math.sqrt(d2[k])
        return (Ys[k] if dist > 0 else x.copy()), dist, k

    def scalar(self, x: float) -> tuple[float, float, int]:
        """Project one number (sets of dimension 1): ``(y, distance, piece)``, plain floats.

        ``piece`` is -1 for a NaN input. Raises ``ValueError`` when ``dim != 1``.
        """
        ivs = self._intervals
        if ivs is None:
            raise ValueError(f"scalar() needs a set of dimension 1, this one has {self.dim}")
        best, yb, kb = math.inf, x, -1
        for k, piece in enumerate(ivs):
            for lo, hi in piece:
                y = lo if x < lo else (hi if x > hi else x)
                d = abs(y - x)
                if d == 0.0:
                    return x, 0.0, k
                if d < best:
                    best, yb, kb = d, y, k
        return yb, best, kb

    def scalar_inside(self, piece: int, y: float) -> bool:
        """Whether the number ``y`` lies in piece ``piece`` exactly (sets of dimension 1)."""
        return any(lo <= y <= hi for lo, hi in self._intervals[piece])

    def result(self, x: np.ndarray, y: np.ndarray, distance: float, piece: int,
               solve_time: float = 0.0) -> ProjectionResult:
        """Build the :class:`~proxreg.ProjectionResult` of an answer of this projector."""
        inside = distance == 0.0
        return ProjectionResult(
            x=y, distance=distance, lower_bound=distance, gap=0.0, status=Status.OPTIMAL,
            piece=piece, piece_label=self.labels[piece], backend="closed-form",
            solve_time=solve_time, point=x,
            message="the point is already in the set" if inside else "closed form: exact",
            feas_tol=self._feas_tol, abs_gap=self._abs_gap)

    def project(self, x) -> ProjectionResult:
        """Validate ``x`` (shape ``(dim,)``, finite) and return the certified result."""
        t0 = time.perf_counter()
        try:
            p = np.array(x, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidPointError(f"`x` must be an array of numbers, got {x!r}") from exc
        if p.shape != (self.dim,):
            raise DimensionError(f"`x` must have shape ({self.dim},), got {p.shape}")
        if not np.isfinite(p).all():
            raise InvalidPointError("`x` must be finite, got NaN or infinite entries")
        y, d, k = self(p)
        return self.result(p, y, d, k, time.perf_counter() - t0)

    def __repr__(self) -> str:
        kinds = ", ".join(f"{len(ix)} {kind}" for kind, ix, _ in self._groups)
        return f"ClosedFormProjector(dim={self.dim}, pieces: {kinds})"


def compile_projector(K: Set) -> ClosedFormProjector:
    """Compile the Euclidean projection onto ``K`` for fast single-point calls.

    Parameters
    ----------
    K : proxreg.Set
        A set whose normal-form pieces all have a closed form (see :func:`has_closed_form`).

    Returns
    -------
    ClosedFormProjector
        ``proj(x) -> (y, distance, piece)`` for a float64 array ``x`` of shape ``(K.dim,)``.

    Raises
    ------
    proxreg.NotRepresentableError
        If some piece of ``K`` has no closed form (use :func:`proxreg.project`).
    TypeError
        If ``K`` is not a proxreg set.

    Examples
    --------
    >>> import numpy as np, proxreg
    >>> K = proxreg.Ball([0, 0], 2.0) - proxreg.Ball([0, 0], 1.0)   # a ring: not closed form
    >>> has_closed_form(K)
    False
    >>> proj = compile_projector(proxreg.Box([-1, -1], [1, 1]) | proxreg.Ball([3, 0], 1))
    >>> y, d, k = proj(np.array([-2.0, 2.0]))
    >>> y.round(6).tolist(), round(d, 6), k
    ([-1.0, 1.0], 1.414214, 0)

    """
    return ClosedFormProjector(K)
