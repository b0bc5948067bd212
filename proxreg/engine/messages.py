"""Every message a projection result can carry, in one table."""

from __future__ import annotations

from ..result import Status

__all__ = ["STATUS_MESSAGES", "INSIDE", "CLOSED_FORM", "status_message"]

INSIDE = "the point is already in the set"
CLOSED_FORM = "closed form: exact"

STATUS_MESSAGES = {
    Status.OPTIMAL: "certified: the distance is within the gap of the lower bound",
    Status.NODE_LIMIT: "stopped at max_nodes; best point and proven bound reported",
    Status.TIME_LIMIT: "stopped at time_limit; best point and proven bound reported",
    Status.MIN_BOX: "boxes reached min_box before the gap closed; their bounds are counted",
    Status.CALLBACK_STOP: "the callback stopped the search",
    Status.EMPTY: "the set is empty: every piece has an infeasibility certificate",
    Status.UNKNOWN: ("no certificate: the gap did not close because node problems failed or were "
                     "too inaccurate (see unknown_nodes); the point is feasible and the bound "
                     "valid"),
}
"""Message of each status when the search ends with a feasible point."""

_UNKNOWN_NO_POINT = "no certificate: no feasible point was found and emptiness is not proven"


def status_message(status: Status, has_point: bool) -> str:
    """Return the sentence explaining ``status`` (``has_point``: a feasible point is known)."""
    if status is Status.UNKNOWN and not has_point:
        return _UNKNOWN_NO_POINT
    return STATUS_MESSAGES[status]
