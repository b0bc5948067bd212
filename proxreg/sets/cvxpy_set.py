"""Convex pieces defined by cvxpy constraints."""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import FormatError, InvalidSetError, NotRepresentableError
from .base import ConvexSet


def _solver_errors() -> tuple:
    """Return what a failing cvxpy solve raises (evaluated only once something was raised)."""
    import cvxpy as cp

    return (cp.error.SolverError, cp.error.DCPError, ValueError, ArithmeticError)

__all__ = ["CvxpySet"]

MAX_STORED_CUTS = 4096
TIGHT_TRIES = 4
"""Support solves at 1e-13 (or 1e-12) a leaf fails (ends "inaccurate") before it asks for them
only as long as they succeed at least as often as they fail."""
"""Cuts a :class:`CvxpySet` keeps (the oldest half is dropped beyond)."""


class CvxpySet(ConvexSet):
    """A convex set ``{y : constraints(y)}`` given by DCP-compliant cvxpy constraints.

    Parameters
    ----------
    variable : cvxpy.Variable, shape (n,)
        The variable the constraints are written in.
    constraints : list of cvxpy constraints
        Each must be DCP (so the set is convex).
    solver : str, optional
        The cvxpy solver for the projections (default ``"CLARABEL"``).
    solver_options : dict, optional
        Keyword arguments for ``Problem.solve`` (default: Clarabel at tolerances 1e-11).

    Notes
    -----
    Projection: the conic program ``min ‖y - x‖² s.t. constraints``, solved by cvxpy. Inside the
    branch and bound the set enters through separating half-spaces ``(x - P(x))ᵀ(y - P(x)) <= 0``
    whose direction comes from such a projection and whose offset bounds the support function
    ``max a·z`` over the set: ``bᵀz`` for a point ``z`` of the dual cone of cvxpy's conic form
    of that problem, made to satisfy the dual equations exactly (rational arithmetic) and
    checked by proxreg (see ``proxreg/sets/_conic_dual.py``), so bounds involving this leaf do
    not rest on the conic solver's accuracy. Where no such point is found (PSD or power cones, a
    direction at the edge of an unbounded set's polar cone) the support value is solved and
    padded by a hundred times the gap tolerance the solver reached (1e-11 to 1e-7 relative). The
    complement of such a set cannot be represented exactly and raises
    :class:`~proxreg.NotRepresentableError`.

    Examples
    --------
    >>> import cvxpy as cp, proxreg
    >>> y = cp.Variable(2)
    >>> K = proxreg.CvxpySet(y, [cp.norm(y, 1) <= 1])
    >>> bool(K.contains([0.2, 0.3]))
    True
    """

    def __init__(self, variable, constraints, solver: str = "CLARABEL", solver_options=None):
        import cvxpy as cp

        if not isinstance(variable, cp.Variable) or len(variable.shape) != 1:
            raise InvalidSetError("`variable` must be a 1-D cvxpy.Variable")
        constraints = list(constraints)
        if not constraints:
            raise InvalidSetError("`constraints` must be a non-empty list of cvxpy constraints")
        for i, con in enumerate(constraints):
            if not isinstance(con, cp.constraints.constraint.Constraint):
                raise InvalidSetError(f"`constraints[{i}]` is not a cvxpy constraint: {con!r}")
            if not con.is_dcp():
                raise InvalidSetError(
                    f"`constraints[{i}]` is not DCP, so the set may not be convex"
                )
        self.variable = variable
        self.constraints = constraints
        self.solver = solver
        self.solver_options = dict(
            {"tol_feas": 1e-11, "tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11}
            if solver == "CLARABEL" and solver_options is None else (solver_options or {}))
        self.dim = int(variable.shape[0])
        self._param = cp.Parameter(self.dim)
        obj = cp.Minimize(cp.sum_squares(variable - self._param))
        self._problem = cp.Problem(obj, constraints)
        self._direction = cp.Parameter(self.dim)
        self._support = cp.Problem(cp.Maximize(self._direction @ variable), constraints)
        # the projection in a metric W = LᵀL: min ‖L variable - L y‖² (DPP: L and L y are
        # parameters), built on first use
        self._metric_problem = None
        # what membership checks: the constraints and the domains of their expressions (cvxpy
        # evaluates quad_over_lin(x, y) at y < 0 as a negative number, the solver imposes
        # y >= 0: without its domain such a point would count as inside)
        att = variable.attributes
        for name in ("boolean", "integer", "complex", "imag"):
            if att.get(name):
                raise InvalidSetError(
                    f"`variable` is declared {name}: the set would not be a convex set of R^n")
        # the variable's sign and bound attributes are constraints of the set (the solver
        # imposes them): membership checks them like the others
        checks = list(constraints)
        if att.get("nonneg") or att.get("pos"):
            checks.append(variable >= 0)
        if att.get("nonpos") or att.get("neg"):
            checks.append(variable <= 0)
        if att.get("bounds") is not None:
            lb, ub = att["bounds"]
            if lb is not None:
                checks.append(variable >= lb)
            if ub is not None:
                checks.append(variable <= ub)
        for c in constraints:
            for arg in c.args:
                checks.extend(arg.domain)
        self._checks = checks
        # constraints whose signed value (``<= 0`` inside, convex) cvxpy exposes: ``f <= g``,
        # ``NonPos``, ``NonNeg``; any other kind is evaluated by its (clipped) violation
        self._signed = all(isinstance(c, (cp.constraints.Inequality, cp.constraints.NonPos,
                                          cp.constraints.NonNeg)) for c in checks)
        self._params = [p for c in constraints for p in c.parameters()]
        self._reset()

    # -- what the leaf remembers: valid while the constraints' parameters keep their values ----
    def _reset(self) -> None:
        self._state = self._param_state()
        self._cut_rows: list = []  # valid supporting half-spaces (unit a, padded h), every cut
        self._cut_arrays = None
        self._interior = None  # (point, its signed value < 0), or False when none is known
        self._memo: dict = {}  # point bytes -> violation (the last few points asked)
        self._tight = [[0, 0], [0, 0]]  # support solves at 1e-13 / 1e-12: reached it, did not
        self._conic = None  # the support problem's conic form and dual certificates (lazy)
        self._fastproj = None  # the projection problem's conic form, solved directly (lazy)
        self._empty_proof = None  # a checked Farkas vector proves the set empty (lazy)
        self._empty_side = 1.0  # the side of the next cut of the empty set

    def _param_state(self):
        return tuple(None if p.value is None else np.asarray(p.value).tobytes()
                     for p in self._params)

    def _sync(self) -> None:
        """Forget the stored cuts and points when a parameter of the constraints changed."""
        if self._params and self._param_state() != self._state:
            self._reset()

    def _value(self, p) -> float:
        """Return the set's constraint function at ``p``: ``max_i f_i(p)``, ``<= 0`` inside.

        Signed (negative strictly inside) when every constraint is ``f <= g``, ``NonPos`` or
        ``NonNeg``; for other kinds the maximum of cvxpy's clipped violations (``>= 0``). A
        maximum of convex functions: convex, which :meth:`pull` relies on.
        """
        import cvxpy as cp

        try:
            self.variable.value = p
        except ValueError:  # outside the variable's attributes (checked below, as constraints)
            self.variable.save_value(np.asarray(p, dtype=float))
        out = -np.inf
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            for c in self._checks:
                if isinstance(c, cp.constraints.NonNeg):
                    v = -np.asarray(c.expr.value, dtype=float)
                elif isinstance(c, (cp.constraints.Inequality, cp.constraints.NonPos)):
                    v = np.asarray(c.expr.value, dtype=float)
                else:
                    v = np.asarray(c.violation(), dtype=float)
                if v.size:
                    m = float(np.max(v))
                    if m != m:  # NaN (outside an expression's domain): outside
                        return np.inf
                    out = max(out, m)
        return out

    def _violation(self, P):
        self._sync()
        P = np.asarray(P, dtype=float)
        out = np.empty(P.shape[0])
        memo = self._memo
        for k, p in enumerate(P):
            key = p.tobytes()
            v = memo.get(key)
            if v is None:
                v = self._value(p)
                if len(memo) >= 64:
                    memo.clear()
                memo[key] = v
            out[k] = v
        return out

    def _solve(self, y, metric=None, options=None):
        self._sync()
        if metric is None and self.solver == "CLARABEL":
            if self._fastproj is None:
                from ._conic_dual import ConicProjection

                self._fastproj = ConicProjection(self._problem, self._param, self.variable,
                                                 self.dim)
            if self._fastproj.ok:
                return self._fastproj.solve(y, options or self.solver_options)
        if metric is None:
            self._param.value = np.asarray(y, dtype=float)
            prob = self._problem
        else:
            prob = self._metric_projection(metric, y)
        try:
            with warnings.catch_warnings():  # "inaccurate" is judged by proxreg's own checks
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=self.solver, **(options or self.solver_options))
        except _solver_errors():  # a solver failure is "unknown"
            return None
        if prob.status not in ("optimal", "optimal_inaccurate"):
            return None
        return np.asarray(self.variable.value, dtype=float).copy()

    def _metric_projection(self, metric, y):
        import cvxpy as cp

        if self._metric_problem is None:
            L = cp.Parameter((self.dim, self.dim))
            Ly = cp.Parameter(self.dim)
            prob = cp.Problem(cp.Minimize(cp.sum_squares(L @ self.variable - Ly)),
                              self.constraints)
            self._metric_problem = (prob, L, Ly)
        prob, L, Ly = self._metric_problem
        Lm = np.linalg.cholesky(np.asarray(metric, dtype=float)).T  # W = LᵀL
        L.value = Lm
        Ly.value = Lm @ np.asarray(y, dtype=float)
        return prob

    def projection(self, y, metric=None):
        """Project one point, in the metric ``metric`` if given (``None`` on solver failure)."""
        return self._solve(y, metric)

    project_point = projection

    def support(self, a) -> float | None:
        """``max {a·z : z in the set}`` by cvxpy (``None`` when the solver fails)."""
        out = self._support_value(a)
        return None if out is None else out[0]

    def _support_value(self, a):
        """Return the support value and the padding that makes it an upper bound (or ``None``).

        First a certified bound (padding 0): ``bᵀz`` of a checked dual point of the support
        problem (:class:`~proxreg.sets._conic_dual.ConicSupport`, Clarabel only). Otherwise the
        padding is a hundred times the gap tolerance the solver reached, relative
        (``pad·(1 + |h|)``). Clarabel is asked first at 1e-13 and 1e-12 (padded by 1e-11 and
        1e-10: a point within the default ``abs_gap`` of the set can then be certified), each
        while this leaf's solves keep reaching it; then at the default 1e-11 (padded by 1e-9);
        where it ends "inaccurate" there too (an unbounded set such as a cone, in a direction at
        the edge of its polar cone), at 1e-9, padded by 1e-7.
        """
        self._sync()
        if self.solver == "CLARABEL":
            if self._conic is None:
                from ._conic_dual import ConicSupport

                self._conic = ConicSupport(self._support, self._direction, self.dim,
                                           self.solver_options)
            h = self._conic.bound(a)
            if h is not None:
                return h, 0.0  # exact: bᵀz of a checked dual point, rounded up
        self._direction.value = np.asarray(a, dtype=float)
        tries = [(self.solver_options, 1e-9, None)]
        if self.solver == "CLARABEL" and self.solver_options.get("tol_gap_abs") == 1e-11:
            tight = []
            for j, tol in enumerate((1e-13, 1e-12)):
                ok, failed = self._tight[j]
                if failed < TIGHT_TRIES or ok >= failed:
                    tight.append((dict(self.solver_options, tol_feas=tol, tol_gap_abs=tol,
                                       tol_gap_rel=tol), 100.0 * tol, j))
            tries = [*tight, *tries, (dict(self.solver_options, tol_feas=1e-9, tol_gap_abs=1e-9,
                                           tol_gap_rel=1e-9), 1e-7, None)]
        for options, pad, j in tries:
            try:
                with warnings.catch_warnings():  # an inaccurate status gives no cut
                    warnings.simplefilter("ignore", UserWarning)
                    self._support.solve(solver=self.solver, **options)
            except _solver_errors():  # reported as "no cut" (after a tight try: the next)
                if j is not None:
                    self._tight[j][1] += 1
                    continue
                return None
            if self._support.status == "optimal":
                if j is not None:
                    self._tight[j][0] += 1
                h = float(self._support.value)
                return h, pad * (1.0 + abs(h))
            if j is not None:
                self._tight[j][1] += 1
                continue
            if self._support.status != "optimal_inaccurate":
                return None  # unbounded or infeasible in this direction: no cut
        return None

    def cut(self, y, tol: float = 0.0, metric=None):
        """Return a supporting half-space ``a·z <= h(a)`` with ``a`` from the projection of ``y``.

        The direction comes from an (approximate) projection, solved at 1e-13 first; the offset
        bounds the support function ``h(a)``, found separately, so an inaccurate projection
        point cannot make the cut cut into the set: its validity rests on a checked dual point
        of the support problem, or else on the conic solver's optimal value padded by a hundred
        times the gap tolerance it reached (see :meth:`_support_value`). Every cut computed is
        kept for :meth:`known_cut`.
        """
        y = np.asarray(y, dtype=float)
        if self._violation(y.reshape(1, -1))[0] <= tol:
            return None
        self._sync()
        if self._empty_proof:
            return self._empty_cut()
        tries = [None]
        if self.solver == "CLARABEL" and self.solver_options.get("tol_gap_abs") == 1e-11:
            # the direction from a projection solved at 1e-13 first: the minimiser of the
            # squared distance is accurate to about the square root of the tolerance, and a
            # direction off by ε loses ~ε²·d of the cut's bound (points within 0.01 of the set);
            # at the default tolerance when that fails or its cut does not separate ``y``
            tries.insert(0, dict(self.solver_options, tol_feas=1e-13, tol_gap_abs=1e-13,
                                 tol_gap_rel=1e-13))
        for options in tries:
            q = self._solve(y, metric, options)
            if q is None:
                continue
            a = y - q if metric is None else np.asarray(metric) @ (y - q)  # the normal at q
            nrm = np.linalg.norm(a)
            if nrm == 0 or not np.isfinite(nrm):
                continue
            a = a / nrm
            out = self._support_value(a)
            if out is None:
                continue
            rhs = out[0] + out[1]
            if not np.isfinite(rhs):
                continue
            self._store(a, rhs)
            if float(a @ y) > rhs:
                return a, rhs
        if self._empty_proof is None and not self._cut_rows and self._proved_empty():
            return self._empty_cut()  # no cut anywhere yet: the set may be empty, and is
        return None

    def _proved_empty(self) -> bool:
        """Whether the set is proved empty by a checked Farkas vector (Clarabel only), cached.

        Asked only when a point needs a cut and none was found (one conic solve per parameter
        state of the leaf, not per cut).
        """
        if self._empty_proof is None:
            self._empty_proof = False
            if self.solver == "CLARABEL":
                self._sync()
                if self._conic is None:
                    from ._conic_dual import ConicSupport

                    self._conic = ConicSupport(self._support, self._direction, self.dim,
                                               self.solver_options)
                self._empty_proof = bool(self._conic.certify_empty())
        return self._empty_proof

    def _empty_cut(self):
        """Return a cut of the empty set: two exclude each other (one a call), ``±y₀ <= -1``.

        Every half-space holds the empty set; the QP oracle checks their Farkas vector (1, 1)
        itself when it declares a node infeasible.
        """
        self._empty_side = -self._empty_side
        a = np.zeros(self.dim)
        a[0] = self._empty_side
        return a, -1.0

    def _store(self, a, h) -> None:
        rows = self._cut_rows
        if len(rows) >= MAX_STORED_CUTS:
            del rows[: MAX_STORED_CUTS // 2]  # the oldest half
        rows.append((a.copy(), float(h)))
        self._cut_arrays = None

    def known_cut(self, y, tol: float = 0.0):
        """Return the stored cut ``y`` violates most, if by more than ``tol`` (else ``None``).

        Every cut :meth:`cut` computed is kept (each is valid for the whole set, so it stays valid
        for later nodes, pieces and calls); this check costs one matrix-vector product and no
        solve. The store is emptied when a parameter of the constraints changes value.
        """
        self._sync()
        if not self._cut_rows:
            return None
        if self._cut_arrays is None:
            self._cut_arrays = (np.array([c[0] for c in self._cut_rows]),
                                np.array([c[1] for c in self._cut_rows]))
        A, h = self._cut_arrays
        v = A @ np.asarray(y, dtype=float) - h
        i = int(np.argmax(v))
        if not v[i] > tol:
            return None
        return A[i].copy(), float(h[i])

    def interior_point(self):
        """Return a point strictly inside (constraint function ``< 0``), or ``None``.

        Found once by one conic solve, ``max t`` subject to ``f_i(y) + t <= 0`` and ``t <= 1``
        (the constraints and their expressions' domains written ``f <= g``, ``NonPos`` or
        ``NonNeg`` only), and checked by evaluating the constraints at the point.
        """
        out = self._interior_pair()
        return None if out is None else out[0].copy()

    def _interior_pair(self):
        self._sync()
        if self._interior is None:
            self._interior = self._find_interior() or False
        return self._interior or None

    def _find_interior(self):
        import cvxpy as cp

        if not self._signed:
            return None
        t = cp.Variable()
        cons = [t <= 1.0]
        for c in self._checks:
            e = -c.expr if isinstance(c, cp.constraints.NonNeg) else c.expr
            cons.append(e + t <= 0)
        prob = cp.Problem(cp.Maximize(t), cons)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=self.solver, **self.solver_options)
        except _solver_errors():
            return None
        if prob.status not in ("optimal", "optimal_inaccurate") or self.variable.value is None:
            return None
        p = np.asarray(self.variable.value, dtype=float).copy()
        if not np.all(np.isfinite(p)):
            return None
        f0 = self._value(p)
        if not f0 < 0:
            return None
        return p, f0

    def pull(self, y):
        """Return a point of the set between :meth:`interior_point` and ``y`` (or ``None``).

        No solve: the constraint function ``f`` is convex, so with ``f(p) < 0 < f(y)`` the
        point ``p + τ(y - p)``, ``τ = f(p)/(f(p) - f(y))``, has ``f <= 0`` (checked by evaluating
        it; rounding is absorbed by up to three more such steps). ``y`` itself when it is inside.
        ``None`` without an interior point (an equality constraint, a cone or PSD constraint).
        """
        y = np.asarray(y, dtype=float)
        f1 = self._violation(y.reshape(1, -1))[0]
        if f1 <= 0:
            return y.copy()
        pair = self._interior_pair()
        if pair is None or not np.isfinite(f1):
            return None
        p, f0 = pair
        z = y
        for _ in range(4):
            tau = f0 / (f0 - f1)
            z = p + tau * (z - p)
            f1 = self._violation(z.reshape(1, -1))[0]
            if f1 <= 0:
                return z
            if not np.isfinite(f1):
                return None
        return None

    def is_empty(self) -> bool:
        """Whether the constraints are infeasible (as the conic solver reports it)."""
        self._direction.value = np.zeros(self.dim)
        try:
            self._support.solve(solver=self.solver)
        except _solver_errors():
            return False
        return self._support.status in ("infeasible", "infeasible_inaccurate")

    def complement_parts(self):
        """Raise :class:`~proxreg.NotRepresentableError`. See :meth:`ConvexSet.complement_parts`."""
        raise NotRepresentableError(
            "the complement of a CvxpySet has no exact representation; write the set with "
            "Ball/Ellipsoid/Quadratic/Box/Halfspace/Polytope leaves to take complements"
        )

    def to_dict(self) -> dict:
        """Raise :class:`~proxreg.FormatError`: no interchange form. See :meth:`Set.to_dict`."""
        raise FormatError("a CvxpySet cannot be written in the interchange format")

    def __repr__(self) -> str:
        return f"CvxpySet(dim={self.dim}, constraints={len(self.constraints)})"
