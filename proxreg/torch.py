r"""A differentiable certified projection for torch: :func:`project` and :class:`ProjectionLayer`.

``proxreg.torch.project(K, x)`` projects every row of ``x`` onto ``K`` with
:func:`proxreg.project_batch` (certified) and is differentiable: its backward pass is the
derivative of the projection on the piece the answer lies on, found by implicit
differentiation of that piece's KKT system. It is a safety layer for end-to-end training onto
non-convex sets (unions, holes), where a convex differentiable-optimisation layer does not
apply::

    import torch, proxreg, proxreg.torch
    K = proxreg.Box([-1, -1], [1, 1]) - proxreg.Ball([0, 0], 0.5)
    x = torch.tensor([[0.1, 0.2], [2.0, 0.3]], dtype=torch.float64, requires_grad=True)
    y = proxreg.torch.project(K, x)          # certified projections, rows in K
    y.sum().backward()                        # x.grad: the derivative on the active piece

The derivative
--------------
Let ``y`` be the projection of ``x`` in the norm ``‖v‖_W² = vᵀWv`` (``W = I`` unless a
``metric`` is given) and write the constraints of the piece ``y`` lies on as ``c_i(y) <= 0``:
rows ``g·y <= h`` of polyhedral leaves (faces; equality rows ``a·y = b`` count as always
active), ``yᵀQy + qᵀy + c0 <= 0`` of quadratic leaves (balls, ellipsoids, quadratic sets),
and ``-(yᵀQy + qᵀy + c0) <= 0`` of the outsides of those (holes). At a local minimiser with
linearly independent active gradients there are multipliers ``μ_i >= 0`` with

.. math::

    W (y - x) + \sum_i \mu_i \nabla c_i(y) = 0, \qquad c_i(y) = 0 \ (i \text{ active}).

``proxreg.torch`` finds the active constraints at ``y`` (``|c_i(y)| / ‖∇c_i(y)‖ <= 1e-7``
relative to the scale of the point), computes ``μ`` by non-negative least squares on the
stationarity equation and keeps the constraints with ``μ_i > 0`` (strictly active).
Differentiating the two equations with respect to ``x`` gives, with
``H = W + Σ μ_i ∇²c_i`` and ``A`` the matrix of the kept gradients ``∇c_iᵀ``:

.. math::

    \begin{pmatrix} H & A^\top \\ A & 0 \end{pmatrix}
    \begin{pmatrix} dy \\ d\mu \end{pmatrix} = \begin{pmatrix} W\,dx \\ 0 \end{pmatrix},
    \qquad\text{so}\qquad
    J = \frac{\partial y}{\partial x} = P\,(P^\top H P)^{-1} P^\top W

where ``P`` is an orthonormal basis of the tangent space ``{v : A v = 0}``: the projection's
derivative is the inverse of the Lagrangian's Hessian restricted to the tangent space of the
active manifold. For a face of a box, ``J`` zeroes the normal component; for a sphere of
radius ``r`` at distance ``d`` from its centre (from outside onto a ball or from inside onto
a hole), ``H = (d/r) I`` and ``J = (r/d)(I - uuᵀ)``; inside ``K`` (distance 0), ``J = I``.
The backward pass returns the vector-Jacobian product ``Jᵀ v = W P (PᵀHP)^{-1} Pᵀ v``,
solved from the symmetric KKT matrix.

Ties and kinks
--------------
The projection is piecewise smooth. Where it is not differentiable, the returned gradient is
that of one smooth branch, and which one is fixed:

* **ties** (two pieces at the same distance, e.g. the midpoint between two boxes, or the
  centre of a ball-shaped hole, where every point of the sphere is nearest): the projection
  jumps there; the derivative returned is that of the piece :func:`proxreg.project_batch`
  chose (``result.piece``), as if the point were moved slightly towards that piece.
* **kinks** (a constraint active with zero multiplier: ``x`` on the boundary of ``K``, or on
  the edge of a face's normal cone): the constraint is treated as inactive, so the gradient
  is the one-sided derivative from the side where it does not bind; this is the convention
  of ``torch.clamp`` (gradient 1 at the bounds), and inside or on the boundary of ``K`` the
  derivative is the identity.
* **degenerate** active sets (gradients linearly dependent, or ``PᵀHP`` singular, as at the
  centre of a hole) are solved in the least-squares sense and reported by a
  :class:`NonDifferentiableWarning`.

Leaves without a known constraint function (``CvxpySet``) raise ``NotImplementedError`` in
backward when the answer is on their boundary (inside them they are inactive and fine).

Certification
-------------
Forward refuses rows that :func:`proxreg.project_batch` did not certify optimal:
``uncertified="raise"`` (default) raises :class:`UncertifiedProjectionError` naming the rows
and statuses; ``"warn"`` returns the best point found with a warning; ``"ignore"`` returns it
silently. Rows without any feasible point (an empty ``K``) always raise.
:class:`ProjectionLayer` keeps the latest :class:`~proxreg.BatchResult` as ``last_result``.
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any

import numpy as np
import torch
from scipy.optimize import nnls

from .engine.options import DEFAULTS
from .errors import DimensionError, OptionError, ProxregError
from .project import BatchResult, project_batch
from .sets.base import Set

__all__ = [
    "NonDifferentiableWarning",
    "ProjectionLayer",
    "UncertifiedProjectionError",
    "jacobian",
    "project",
]

_ACTIVE_TOL = 1e-7
_MODES = ("raise", "warn", "ignore")


class UncertifiedProjectionError(ProxregError, RuntimeError):
    """Some rows of a batch were not certified optimal (or have no feasible point)."""


class NonDifferentiableWarning(UserWarning):
    """The projection is not differentiable at a point; a least-squares derivative is used."""


# -- the active constraints of a piece at a point ----------------------------------------------

class _Linear:
    """``g·y - h <= 0`` (or ``= 0``)."""

    hessian = None

    def __init__(self, g, h, equality=False):
        self.g, self.h, self.equality = g, float(h), equality

    def value(self, y):
        return float(self.g @ y) - self.h

    def grad(self, y):
        return self.g


class _Quadratic:
    """``sign * (yᵀQy + qᵀy + c0) <= 0``: a quadratic leaf (+1) or its outside (-1)."""

    equality = False

    def __init__(self, Q, q, c0, sign):
        self.Q, self.q, self.c0, self.sign = Q, q, float(c0), float(sign)
        self.hessian = 2.0 * self.sign * Q

    def value(self, y):
        return self.sign * (float(y @ self.Q @ y + self.q @ y) + self.c0)

    def grad(self, y):
        return self.sign * (2.0 * (self.Q @ y) + self.q)


def _constraints(piece, y: np.ndarray, tol: float) -> list:
    """Return the constraints of ``piece`` active at ``y`` (within ``tol``, a distance)."""
    out = []

    def near(c):
        return abs(c.value(y)) <= tol * max(float(np.linalg.norm(c.grad(y))), 1e-300)

    for leaf in piece.leaves:
        if leaf.is_polyhedral:
            G, h, A, b = leaf.linear_rows()
            out.extend(c for c in (_Linear(g, hh) for g, hh in zip(G, h, strict=True))
                       if near(c))
            out.extend(_Linear(a, bb, equality=True) for a, bb in zip(A, b, strict=True))
            continue
        form = leaf.quadratic_form()
        if form is None:
            if leaf.violation(y[None])[0] >= -tol:
                raise NotImplementedError(
                    f"the projection lies on the boundary of a {type(leaf).__name__}, whose "
                    "constraint function proxreg does not know: no derivative is available")
            continue
        c = _Quadratic(*form, sign=1.0)
        if near(c):
            out.append(c)
    for rc in piece.reverse:
        c = _Quadratic(rc.Q, rc.q, rc.c, sign=-1.0)
        if near(c):
            out.append(c)
    return out


def _multipliers(cons: list, x, y, W):
    """Multipliers ``μ`` (NNLS on the stationarity equation) and its relative residual."""
    r = (x - y) if W is None else W @ (x - y)      # = Σ μ_i ∇c_i(y)
    Gm = np.array([c.grad(y) for c in cons]).T    # (n, m)
    eq = np.array([c.equality for c in cons])
    B = np.hstack([Gm, -Gm[:, eq]])               # free multipliers of equalities: μ⁺ - μ⁻
    coef, _ = nnls(B, r, maxiter=50 * B.shape[1] + 50)
    mu = coef[:Gm.shape[1]].copy()
    mu[eq] -= coef[Gm.shape[1]:]
    rnorm = float(np.linalg.norm(r))
    keep = eq | (mu * np.linalg.norm(Gm, axis=0) > 1e-9 * max(rnorm, 1e-300))
    return mu, keep, float(np.linalg.norm(Gm @ mu - r)), rnorm


def _hessian(cons, mu, W, n):
    H = np.eye(n) if W is None else W.copy()
    for c, m in zip(cons, mu, strict=True):
        if c.hessian is not None:
            H = H + m * c.hessian
    return H


def _kkt(piece, x: np.ndarray, y: np.ndarray, W: np.ndarray | None):
    """``(H, A, degenerate)``: the Lagrangian's Hessian and the strictly active gradients."""
    n = x.size
    scale = 1.0 + float(np.max(np.abs(y)))
    cons = _constraints(piece, y, _ACTIVE_TOL * scale)
    if not cons:
        return (np.eye(n) if W is None else W), np.zeros((0, n)), False
    mu, keep, resid, rnorm = _multipliers(cons, x, y, W)
    kept = [c for c, k in zip(cons, keep, strict=True) if k]
    H = _hessian(kept, mu[keep], W, n)
    A = np.array([c.grad(y) for c in kept]).reshape(-1, n)
    degenerate = resid > 1e-5 * max(rnorm, 1e-12 * scale)
    return H, A, degenerate


def _polish(piece, x, y, W, iters: int = 8):
    """Newton's method on the strictly active piece's KKT equations, from ``y``.

    Returns the refined point, or ``None`` when Newton does not converge or a multiplier
    changes sign (the active set was wrong).
    """
    n = x.size
    scale = 1.0 + float(np.max(np.abs(y)))
    cons = _constraints(piece, y, _ACTIVE_TOL * scale)
    if not cons:
        return None
    mu, keep, _, _ = _multipliers(cons, x, y, W)
    cons = [c for c, k in zip(cons, keep, strict=True) if k]
    mu = mu[keep]
    if not cons:
        return None
    k = len(cons)
    z = y.copy()
    for _ in range(iters):
        A = np.array([c.grad(z) for c in cons])
        F1 = ((z - x) if W is None else W @ (z - x)) + A.T @ mu
        F2 = np.array([c.value(z) for c in cons])
        if max(np.abs(F1).max(), np.abs(F2).max()) <= 1e-15 * scale:
            break
        M = np.zeros((n + k, n + k))
        M[:n, :n] = _hessian(cons, mu, W, n)
        M[:n, n:] = A.T
        M[n:, :n] = A
        try:
            step = np.linalg.solve(M, -np.concatenate([F1, F2]))
        except np.linalg.LinAlgError:
            return None
        z = z + step[:n]
        mu = mu + step[n:]
    else:
        A = np.array([c.grad(z) for c in cons])
        F1 = ((z - x) if W is None else W @ (z - x)) + A.T @ mu
        if np.abs(F1).max() > 1e-12 * scale:
            return None
    ineq = np.array([not c.equality for c in cons])
    if np.any(mu[ineq] < 0):
        return None
    return z


def _vjp_row(piece, x, y, v, W):
    """``Jᵀ v`` at one row (see the module docstring)."""
    n = x.size
    H, A, degenerate = _kkt(piece, x, y, W)
    k = A.shape[0]
    if k == 0 and W is None and np.array_equal(H, np.eye(n)):
        return v.copy(), degenerate
    M = np.zeros((n + k, n + k))
    M[:n, :n] = H
    M[:n, n:] = A.T
    M[n:, :n] = A
    rhs = np.concatenate([v, np.zeros(k)])
    sv = np.linalg.svd(M, compute_uv=False)
    if sv[-1] > 1e-10 * sv[0]:
        sol = np.linalg.solve(M, rhs)
    else:  # dependent active gradients, or a singular tangent Hessian
        sol = np.linalg.lstsq(M, rhs, rcond=None)[0]
        degenerate = True
    s = sol[:n]
    return (s if W is None else W @ s), degenerate


def _vjp(K: Set, X, Y, piece, dist, G, W):
    pieces = K.pieces
    out = np.empty_like(G)
    bad = []
    for i in range(X.shape[0]):
        if dist[i] == 0.0 or piece[i] < 0:
            out[i] = G[i]       # inside K: the identity
            continue
        out[i], degenerate = _vjp_row(pieces[piece[i]], X[i], Y[i], G[i], W)
        if degenerate:
            bad.append(i)
    if bad:
        warnings.warn(
            f"the projection is not differentiable at row(s) {bad[:10]}"
            f"{' ...' if len(bad) > 10 else ''} (linearly dependent active constraints, or a "
            "centre of curvature such as the centre of a hole); a least-squares derivative "
            "is returned", NonDifferentiableWarning, stacklevel=3)
    return out


# -- the autograd function ---------------------------------------------------------------------

def _check_mode(uncertified: Any) -> str:
    if uncertified not in _MODES:
        raise OptionError(f"`uncertified` must be 'raise', 'warn' or 'ignore', "
                          f"got {uncertified!r}")
    return uncertified


def _polish_rows(K: Set, X: np.ndarray, res: BatchResult, options: dict) -> BatchResult:
    """Refine certified answers on curved pieces by Newton on their KKT system.

    A refined point replaces the engine's only when it is feasible (``feas_tol``) and its
    distance is within the requested gap of the proven lower bound: the certificate stays
    true, and the point is accurate to rounding, as finite differences and the implicit
    derivative need (the engine certifies the distance; its point may be ``1e-6`` off along
    a curved boundary while the distance is exact to ``1e-12``, and it may be infeasible by
    up to ``feas_tol``, which makes it slightly closer than the true projection).
    """
    W = options.get("metric")
    W = None if W is None else np.array(W, dtype=float)
    rel_gap = options.get("rel_gap", DEFAULTS["rel_gap"])
    abs_gap, feas_tol = res.abs_gap, res.feas_tol  # the tolerances the rows were certified with
    pieces = K.pieces
    Y, dist = res.x.copy(), res.distance.copy()
    changed = False
    for i in range(X.shape[0]):
        k = int(res.piece[i])
        if not res.success[i] or dist[i] == 0.0 or k < 0 or (
                pieces[k].has_closed_form and W is None):
            continue
        try:
            z = _polish(pieces[k], X[i], Y[i], W)
        except NotImplementedError:
            continue
        if z is None or not np.isfinite(z).all():
            continue
        d = z - X[i]
        dz = float(np.sqrt(d @ d if W is None else d @ W @ d))
        if (dz - res.lower_bound[i] <= max(abs_gap, rel_gap * dz)
                and K.violation(z[None])[0] <= feas_tol):
            Y[i], dist[i], changed = z, dz, True
    if not changed:
        return res
    return dataclasses.replace(res, x=Y, distance=dist, gap=dist - res.lower_bound)


def _forward(K: Set, x: torch.Tensor, options: dict, uncertified: str, polish: bool = True):
    if not isinstance(K, Set):
        raise TypeError(f"`K` must be a proxreg set, got {type(K).__name__}")
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"`x` must be a torch.Tensor, got {type(x).__name__}")
    if not x.is_floating_point():
        raise TypeError(f"`x` must be a floating-point tensor, got {x.dtype}")
    if x.ndim == 0 or x.shape[-1] != K.dim:
        raise DimensionError(f"`x` must have shape (..., {K.dim}) (K.dim = {K.dim}), "
                             f"got {tuple(x.shape)}")
    X = x.detach().to("cpu", torch.float64).reshape(-1, K.dim).numpy().copy()
    res = project_batch(K, X, **options)
    finite = np.isfinite(res.x).all(axis=1)
    bad = [i for i in range(len(res)) if not res.success[i]]
    if bad:
        what = ", ".join(f"row {i}: {res.status[i].value}" for i in bad[:10])
        more = f" and {len(bad) - 10} more" if len(bad) > 10 else ""
        msg = f"{len(bad)} of {len(res)} projection(s) not certified optimal ({what}{more})"
        if not finite.all():
            raise UncertifiedProjectionError(msg + "; some rows have no feasible point")
        if uncertified == "raise":
            raise UncertifiedProjectionError(
                msg + "; raise max_nodes / time_limit, or pass uncertified='warn'")
        if uncertified == "warn":
            warnings.warn(msg + "; the best points found are returned", UserWarning,
                          stacklevel=4)
    if polish:
        res = _polish_rows(K, X, res, options)
    return X, res


class _Project(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x, K, options, uncertified, holder, polish):  # noqa: D102
        X, res = _forward(K, x, options, uncertified, polish)
        if holder is not None:
            holder.last_result = res
        ctx.K = K
        ctx.W = (None if options.get("metric") is None
                 else np.array(options["metric"], dtype=float))
        ctx.data = (X, res.x, res.piece, res.distance)
        return torch.from_numpy(res.x.copy()).to(dtype=x.dtype, device=x.device).reshape(
            x.shape)

    @staticmethod
    def backward(ctx, grad):  # noqa: D102
        X, Y, piece, dist = ctx.data
        G = grad.detach().to("cpu", torch.float64).reshape(-1, X.shape[1]).numpy()
        W = None if ctx.W is None else 0.5 * (ctx.W + ctx.W.T)
        out = _vjp(ctx.K, X, Y, piece, dist, G, W)
        gx = torch.from_numpy(out).to(dtype=grad.dtype, device=grad.device).reshape(grad.shape)
        return gx, None, None, None, None, None


def project(K: Set, x: torch.Tensor, *, uncertified: str = "raise",
            return_result: bool = False, polish: bool = True, **options: Any):
    """Project ``x`` (shape ``(..., K.dim)``) onto ``K``, differentiably.

    Parameters
    ----------
    K : proxreg.Set
        The set.
    x : torch.Tensor
        Floating-point points, last axis ``K.dim`` (any leading shape, any device; computed
        in float64 on the CPU and returned in ``x``'s dtype and device).
    uncertified : {"raise", "warn", "ignore"}
        What to do with rows not certified optimal (see the module docstring).
    return_result : bool
        Also return the :class:`~proxreg.BatchResult` (the certificates).
    polish : bool
        Refine answers on curved pieces by Newton's method on the active piece's KKT system
        (kept only when feasible and within the certified gap; default True).
    **options
        Options of :func:`proxreg.project` (``metric``, ``max_nodes``, ``rel_gap``, ...).

    Returns
    -------
    torch.Tensor, or (torch.Tensor, proxreg.BatchResult)
        The projections, shape of ``x``; differentiable with respect to ``x``.

    Raises
    ------
    UncertifiedProjectionError
        Rows not certified (``uncertified="raise"``) or without a feasible point.
    proxreg.DimensionError
        If the last axis of ``x`` is not ``K.dim``.

    Examples
    --------
    >>> import torch, proxreg, proxreg.torch
    >>> K = proxreg.Ball([0.0, 0.0], 1.0)
    >>> x = torch.tensor([2.0, 0.0], dtype=torch.float64, requires_grad=True)
    >>> y = proxreg.torch.project(K, x)
    >>> y.detach().tolist()
    [1.0, 0.0]
    >>> y[1].backward()          # moving x sideways moves y by r/d = 1/2 as much
    >>> x.grad.tolist()
    [0.0, 0.5]

    """
    _check_mode(uncertified)
    holder = _Holder() if return_result else None
    y = _Project.apply(x, K, dict(options), uncertified, holder, bool(polish))
    return (y, holder.last_result) if return_result else y


class _Holder:
    last_result: BatchResult | None = None


def jacobian(K: Set, x, *, polish: bool = True, **options: Any) -> np.ndarray:
    """Return the derivative ``∂y/∂x`` of the projection at one point, an ``(n, n)`` array.

    The matrix whose vector products the backward pass of :func:`project` computes (with the
    conventions of the module docstring at ties and kinks). Takes the options of
    :func:`project`.
    """
    xt = torch.as_tensor(np.asarray(x, dtype=float)).reshape(1, -1)
    X, res = _forward(K, xt, options, "raise", polish)
    W = options.get("metric")
    W = None if W is None else np.array(W, dtype=float)
    n = K.dim
    # row i of the vector-Jacobian products with e_i is e_iᵀ J: the rows of J
    return _vjp(K, np.repeat(X, n, 0), np.repeat(res.x, n, 0), np.repeat(res.piece, n),
                np.repeat(res.distance, n), np.eye(n), W)


class ProjectionLayer(torch.nn.Module):
    """A module whose forward is :func:`project` onto a fixed set ``K``.

    Parameters
    ----------
    K : proxreg.Set
        The set every input row is projected onto.
    uncertified : {"raise", "warn", "ignore"}
        See :func:`project`.
    polish : bool
        See :func:`project`.
    **options
        Options of :func:`proxreg.project`, validated now.

    Attributes
    ----------
    K : proxreg.Set
        The set.
    last_result : proxreg.BatchResult or None
        The certificates of the latest forward pass.

    Examples
    --------
    >>> import torch, proxreg
    >>> from proxreg.torch import ProjectionLayer
    >>> safe = ProjectionLayer(proxreg.Box([-1, -1], [1, 1]) - proxreg.Ball([0, 0], 0.5))
    >>> policy = torch.nn.Sequential(torch.nn.Linear(3, 2), safe)
    >>> u = policy(torch.zeros(4, 3))
    >>> bool(safe.last_result.success.all()), tuple(u.shape)
    (True, (4, 2))

    """

    def __init__(self, K: Set, *, uncertified: str = "raise", polish: bool = True,
                 **options: Any) -> None:
        super().__init__()
        if not isinstance(K, Set):
            raise TypeError(f"`K` must be a proxreg set, got {type(K).__name__}")
        self.K = K
        self.uncertified = _check_mode(uncertified)
        project_batch(K, np.zeros((0, K.dim)), **options)  # validates the options
        self.options = dict(options)
        self.polish = bool(polish)
        self.last_result: BatchResult | None = None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Project every row of ``x`` onto ``K`` (certified; differentiable)."""
        return _Project.apply(x, self.K, self.options, self.uncertified, self, self.polish)

    def extra_repr(self) -> str:  # noqa: D102
        return f"K.dim={self.K.dim}, pieces={len(self.K.pieces)}"
