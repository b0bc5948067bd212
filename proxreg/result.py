"""Results of a projection: :class:`Status` and :class:`ProjectionResult`."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Status", "ProjectionResult"]


class Status(enum.Enum):
    """How a projection ended.

    Only ``OPTIMAL`` carries a proof that ``x`` is within the requested gap of the true projection;
    every other status still reports the best feasible point found (if any) and a valid lower bound.
    """

    OPTIMAL = "optimal"
    """``distance - lower_bound <= max(abs_gap, rel_gap * distance)``: certified."""
    NODE_LIMIT = "node_limit"
    """``max_nodes`` was reached before the gap closed."""
    TIME_LIMIT = "time_limit"
    """``time_limit`` was reached before the gap closed."""
    MIN_BOX = "min_box"
    """Every open box shrank below ``min_box`` before the gap closed; their bounds are counted."""
    CALLBACK_STOP = "callback_stop"
    """The user's callback asked the search to stop."""
    EMPTY = "empty"
    """The set is empty: every piece was closed by an infeasibility certificate."""
    UNKNOWN = "unknown"
    """No feasible point was found and emptiness could not be proven (numerical trouble)."""

    @property
    def success(self) -> bool:
        """Whether the status certifies optimality within the gap."""
        return self is Status.OPTIMAL


@dataclass(frozen=True, repr=False)
class ProjectionResult:
    """The outcome of :func:`proxreg.project`.

    Attributes
    ----------
    x : numpy.ndarray
        The projected point (best feasible point found). All NaN when no feasible point is known
        (status ``EMPTY`` or ``UNKNOWN``).
    distance : float
        ``‖x - point‖`` in the metric of the projection (Euclidean unless ``metric`` was given);
        ``inf`` when no feasible point is known.
    lower_bound : float
        A proven lower bound on the distance from ``point`` to the set, in the same metric.
    gap : float
        ``distance - lower_bound`` (``inf`` without a feasible point).
    status : Status
        How the search ended.
    nodes : int
        Branch-and-bound nodes evaluated (0 when a fast path answered).
    qp_solves : int
        Convex QP subproblems solved.
    piece : int
        Index of the normal-form piece ``x`` lies on (``-1`` when none).
    piece_label : str
        Human-readable provenance of that piece (which leaves it came from).
    backend : str
        The QP backend that solved the subproblems, or ``"closed-form"`` for a fast path.
    solve_time : float
        Wall time in seconds.
    point : numpy.ndarray
        The point that was projected.
    message : str
        A sentence explaining the status.
    unknown_nodes : int
        Node problems whose solver failed on every backend; their parent's bound was kept.
    qp_time : float
        Seconds of ``solve_time`` spent inside the QP backends (the rest is proxreg's own work).
    stats : dict or None
        Search counters of the engine that answered (for the active-set engine: nodes, QP
        solves, QP time and the rest, microseconds per node), or ``None`` for fast paths.
    feas_tol, abs_gap : float
        The tolerances this answer was certified with, absolute (your coordinates): the ones
        passed, or the defaults ``1e-9·s`` for the set's scale ``s``
        (:func:`proxreg.scale_of`). ``feas_tol`` is more where the membership check of ``x``
        needed a floor above it: a few ulp of coordinates far from the origin, or a
        ``Quadratic`` leaf's own evaluation error at ``x`` (its data moved far from the origin
        cancel). ``x`` is a member up to ``feas_tol`` (``K.contains(x, tol=feas_tol)``) and an
        ``OPTIMAL`` gap is at most ``max(abs_gap, rel_gap·distance)``. NaN on a result not made
        by :func:`proxreg.project`.
    """

    x: np.ndarray
    distance: float
    lower_bound: float
    gap: float
    status: Status
    nodes: int = 0
    qp_solves: int = 0
    piece: int = -1
    piece_label: str = ""
    backend: str = "closed-form"
    solve_time: float = 0.0
    point: np.ndarray = field(default_factory=lambda: np.empty(0))
    message: str = ""
    unknown_nodes: int = 0
    qp_time: float = 0.0
    stats: dict | None = None
    feas_tol: float = math.nan
    abs_gap: float = math.nan

    @classmethod
    def _exact(cls, x: np.ndarray, distance: float, piece: int, piece_label: str,
               solve_time: float, point: np.ndarray, message: str) -> ProjectionResult:
        """Build an exact answer without a search (inside, or a closed form).

        ``lower_bound = distance``, ``gap = 0``, status ``OPTIMAL``, backend ``closed-form``.

        The same object as the constructor builds (every field set), without its per-field
        checks of a frozen dataclass: the fast paths build one per call.
        """
        r = object.__new__(cls)
        r.__dict__.update(x=x, distance=distance, lower_bound=distance, gap=0.0,
                          status=Status.OPTIMAL, nodes=0, qp_solves=0, piece=piece,
                          piece_label=piece_label, backend="closed-form", solve_time=solve_time,
                          point=point, message=message, unknown_nodes=0, qp_time=0.0, stats=None,
                          feas_tol=math.nan, abs_gap=math.nan)
        return r

    @property
    def success(self) -> bool:
        """``True`` when the result is certified optimal within the requested gap."""
        return self.status is Status.OPTIMAL

    def __repr__(self) -> str:
        with np.printoptions(precision=6, threshold=8, edgeitems=3):
            x = np.array2string(np.asarray(self.x), separator=", ")
        return (
            f"ProjectionResult(status={self.status.value}, distance={self.distance:.9g}, "
            f"lower_bound={self.lower_bound:.9g}, gap={self.gap:.3g}, x={x}, "
            f"piece={self.piece}, nodes={self.nodes}, qp_solves={self.qp_solves}, "
            f"backend={self.backend!r}, solve_time={self.solve_time * 1e3:.3f} ms)"
        )
