"""The projection engine: branch and bound over convex relaxations of a set's pieces.

No public API lives here; :func:`proxreg.project` drives it. The modules, each one collaborator:

- :mod:`.options` -- the options of one projection, validated and frozen in one place;
- :mod:`.messages` -- the status messages, one table;
- :mod:`.oracle` -- QP solves through the backends, dual bounds evaluated by proxreg (weak
  duality), infeasibility only through a checked Farkas certificate;
- :mod:`.cuts` -- convex node problems: polyhedral rows plus curved leaves through cuts;
- :mod:`.incumbents` -- the best feasible point, and the inner approximations that find it;
- :mod:`.reverse` -- lower bounds for reverse-convex constraints (secants, Lagrangians, the
  S-lemma floor, the Shor SDP);
- :mod:`.search` -- the best-first search, its bound ledger and statistics;
- :mod:`.tree` -- compiles a set tree whose leaves are balls, boxes, half-spaces and polytopes
  into arrays: hyperplanes, spheres, and a monotone Boolean formula over closed atoms;
- :mod:`.active_set` -- the exact search on that compiled tree (used first when it applies):
  best-first over active sets of atom boundaries, closed-form bounds, QPs for the polyhedral
  part common to every piece.
"""
