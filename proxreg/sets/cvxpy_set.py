"""Convex pieces defined by cvxpy constraints."""

from __future__ import annotations

import numpy as np

from ..errors import FormatError, InvalidSetError, NotRepresentableError
from .base import ConvexSet

__all__ = ["CvxpySet"]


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

    Notes
    -----
    Projection: the conic program ``min ‖y - x‖² s.t. constraints``, solved by cvxpy. Inside the
    branch and bound the set enters through separating half-spaces ``(x - P(x))ᵀ(y - P(x)) <= 0``
    built from such projections, so bounds involving this leaf are certified up to the accuracy of
    the conic solver (about 1e-8), not to machine precision as for the other leaves. The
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

    def __init__(self, variable, constraints, solver: str = "CLARABEL"):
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
                raise InvalidSetError(f"`constraints[{i}]` is not DCP, so the set may not be convex")
        self.variable = variable
        self.constraints = constraints
        self.solver = solver
        self.dim = int(variable.shape[0])
        self._param = cp.Parameter(self.dim)
        obj = cp.Minimize(cp.sum_squares(variable - self._param))
        self._problem = cp.Problem(obj, constraints)

    def _violation(self, P):
        out = np.empty(P.shape[0])
        for k, p in enumerate(P):
            self.variable.value = p
            out[k] = max(float(np.max(np.atleast_1d(c.violation()))) for c in self.constraints)
        return out

    def _solve(self, y):
        self._param.value = np.asarray(y, dtype=float)
        try:
            self._problem.solve(solver=self.solver)
        except Exception:  # noqa: BLE001 - any solver failure is reported as "unknown"
            return None
        if self._problem.status not in ("optimal", "optimal_inaccurate"):
            return None
        return np.asarray(self.variable.value, dtype=float).copy()

    def project_point(self, y):
        """Projection of one point (``None`` when the conic solver fails)."""
        return self._solve(y)

    def cut(self, y, tol: float = 0.0):
        if self._violation(np.asarray(y).reshape(1, -1))[0] <= tol:
            return None
        q = self._solve(y)
        if q is None:
            return None
        a = y - q
        nrm = np.linalg.norm(a)
        if nrm == 0:
            return None
        a = a / nrm
        rhs = float(a @ q)
        return a, rhs + 1e-8 * (1.0 + abs(rhs))

    def complement_parts(self):
        raise NotRepresentableError(
            "the complement of a CvxpySet has no exact representation; write the set with "
            "Ball/Ellipsoid/Quadratic/Box/Halfspace/Polytope leaves to take complements"
        )

    def to_dict(self) -> dict:
        raise FormatError("a CvxpySet cannot be written in the interchange format")

    def __repr__(self) -> str:
        return f"CvxpySet(dim={self.dim}, constraints={len(self.constraints)})"
