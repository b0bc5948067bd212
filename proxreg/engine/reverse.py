"""Lower bounds for reverse-convex constraints ``g_j(y) >= 0``.

- the secant of each ``z_i²`` over a node's box
  (:meth:`~proxreg.sets.reverse.ReverseConstraint.secant_row`);
- the Lagrangian ``min ½‖y-x‖²_W - Σ μ_j g_j(y)`` over a node's relaxation, a bound for any
  ``μ >= 0`` (weak duality), with ``μ`` searched by bisection on the supergradient;
- the floor of one constraint alone, ``min ½‖y-x‖²_W s.t. g(y) >= 0``, exact by the S-lemma;
- multipliers from the Shor SDP relaxation, used as a guess and evaluated like any other.
"""

from __future__ import annotations

import math

import numpy as np

from .cuts import ConvexSolver
from .oracle import Metric, Objective, to_dist

__all__ = ["ReverseBounds", "SdpBudget"]

SDP_DEPTH, SDP_MAX, SDP_MISSES = 4, 16, 3  # nodes this shallow ask the Shor SDP for
# multipliers, at most SDP_MAX times per projection (a few ms each through cvxpy), and below
# the root only until SDP_MISSES calls in a row failed to close 5 % of the gap


class SdpBudget:
    """When the (costly) Shor SDP is asked for multipliers: its only state is its own record."""

    def __init__(self):
        self.calls = 0
        self.helps = True
        self.misses = 0

    def allows(self, depth: int) -> bool:
        """Whether a node at ``depth`` may call the SDP."""
        return (depth == 0 or (depth <= SDP_DEPTH and self.helps)) and self.calls < SDP_MAX

    def record(self, depth: int, gained: bool) -> None:
        """Record one call and whether it closed at least 5 % of the gap."""
        self.calls += 1
        if gained:
            self.misses = 0
        elif depth > 0:
            self.misses += 1  # below the root only while it keeps paying off
            self.helps = self.misses < SDP_MISSES


class ReverseBounds:
    """Bounds for the reverse constraints of the pieces (state: a cache of ``μ`` limits)."""

    def __init__(self, pieces, metric: Metric, convex: ConvexSolver):
        self.pieces = pieces
        self.metric = metric
        self.convex = convex
        self.n = metric.x.size
        self._mu_max: dict = {}

    # -- one reverse constraint alone (S-lemma: exact) ----------------------------------------
    def floor(self, rc):
        """``min ½‖y-x‖²_W  s.t. g(y) >= 0`` by its (exact) Lagrangian dual.

        Returns ``(distance lower bound, boundary point or None)``.
        """
        m = self.metric
        x = m.x
        if m.identity:
            S = np.eye(self.n)
        else:
            S = np.linalg.cholesky(m.Winv)  # W⁻¹ = S Sᵀ, y = x + S u
        # in u: ½‖u‖² , g(x + S u) = uᵀ Qt u + qtᵀ u + ct
        Qt = S.T @ rc.Q @ S
        qt = S.T @ (2 * rc.Q @ x + rc.q)
        ct = float(x @ rc.Q @ x + rc.q @ x + rc.c)
        if ct >= 0:
            return 0.0, x.copy()
        w, U = np.linalg.eigh(0.5 * (Qt + Qt.T))
        p = U.T @ qt
        wmax = float(w.max())
        if wmax <= 1e-14:
            # g linear in u: distance to a half-space
            nq = float(np.linalg.norm(qt))
            if nq == 0:
                return math.inf, None
            u = qt * (-ct / nq**2)
            return -ct / nq * (1 - 1e-12), x + S @ u
        mu_max = 1.0 / (2.0 * wmax)
        if float(w.max() - w.min()) <= 1e-14 * wmax:
            # isotropic (outside a ball in its metric): g = w‖u - cu‖² - w R² with a closed-form
            # distance R - ‖cu‖ from u = 0 (inside, since ct < 0) and radial boundary point
            cu = -p / (2.0 * wmax)
            R = math.sqrt(max(float(cu @ cu) - ct / wmax, 0.0))
            ncu = float(np.linalg.norm(cu))
            dirn = -cu / ncu if ncu > 0 else np.eye(self.n)[0]
            uu = cu + R * (1 + 1e-15) * dirn
            return max(R - ncu, 0.0) * (1 - 1e-12), x + S @ (U @ uu)

        def u_of(mu):
            return mu * p / (1.0 - 2.0 * mu * w)

        def gval(mu):
            uu = u_of(mu)
            return float(np.sum(w * uu * uu) + p @ uu + ct), uu

        def qval(mu):
            uu = u_of(mu)
            return float(0.5 * uu @ uu - mu * (np.sum(w * uu * uu) + p @ uu + ct))

        lo, hi = 0.0, mu_max
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            gm, _ = gval(mid)
            if gm < 0:
                lo = mid
            else:
                hi = mid
        mu = lo
        bound_q = max(qval(lo), 0.0)
        uu = u_of(hi if hi < mu_max else lo)
        gv = float(np.sum(w * uu * uu) + p @ uu + ct)
        if gv < 0:  # hard case: move along the top eigenvector to the boundary
            uu = u_of(mu)
            e = np.zeros(self.n)
            e[int(np.argmax(w))] = 1.0
            a2 = float(np.sum(w * e * e))
            b1 = float(2 * np.sum(w * uu * e) + p @ e)
            c0 = float(np.sum(w * uu * uu) + p @ uu + ct)
            disc = b1 * b1 - 4 * a2 * c0
            tau = (-b1 + math.sqrt(max(disc, 0.0))) / (2 * a2)
            uu = uu + tau * e
        y = x + S @ (U @ uu)
        return to_dist(bound_q), y

    # -- Lagrangian bounds over a node ---------------------------------------------------------
    def lagrangian(self, k: int, Gx, hx, mu: np.ndarray, limit: float):
        """``min ½‖y-x‖²_W - Σ μ_j g_j(y)`` over the node's relaxation: a bound for any μ >= 0.

        For a feasible ``y`` every ``g_j(y) >= 0``, so the objective is at most ``½‖y-x‖²_W``;
        the minimum over a superset of the node is therefore a lower bound on the node (weak
        duality). Returns ``(bound on ½d², y, g values)`` or ``None`` when ``H(μ)`` is not
        positive definite or the QP fails. ``limit``: the incumbent's distance.
        """
        piece = self.pieces[k]
        W = self.metric.W
        H = W.copy()
        for mj, rc in zip(mu, piece.reverse, strict=True):
            if mj:
                H -= 2.0 * mj * rc.Q
        w = np.linalg.eigvalsh(0.5 * (H + H.T))
        if w[0] <= 1e-8 * w[-1]:
            return None  # (nearly) singular: no useful bound, and QPs that fail on every backend
        # ½(y-x)ᵀW(y-x) - Σ μ_j g_j(y), kept by its parts
        obj = Objective(W, self.metric.x, quads=[
            (-float(mj), rc.Q, rc.q, rc.c) for mj, rc in zip(mu, piece.reverse, strict=True)
            if mj], cond=float(w[-1] / w[0]))
        res = self.convex.solve(k, Gx, hx, obj=obj, limit=limit)
        if res.status == "infeasible":
            return math.inf, None, None
        if res.status != "ok" or res.y is None:
            return None
        vals = np.array([rc.value(res.y.reshape(1, -1))[0] for rc in piece.reverse])
        return res.bound, res.y, vals

    def sdp_multipliers(self, k: int, Gx, hx):
        """Multipliers of the reverse constraints from the Shor SDP relaxation (cvxpy/Clarabel).

        Used only as a guess: the bound is the dual function at these multipliers, evaluated by
        :meth:`lagrangian` like any other, so an inaccurate SDP cannot make a false certificate.
        Returns ``None`` when cvxpy or its solver fails.
        """
        try:
            import cvxpy as cp
        except ImportError:  # pragma: no cover - cvxpy is a dependency
            return None
        piece = self.pieces[k]
        n = self.n
        W, x = self.metric.W, self.metric.x
        y = cp.Variable(n)
        Y = cp.Variable((n, n), symmetric=True)
        M = cp.bmat([[Y, cp.reshape(y, (n, 1), order="F")],
                     [cp.reshape(y, (1, n), order="F"), np.ones((1, 1))]])
        G = np.vstack([piece.G, Gx])
        h = np.concatenate([piece.h, hx])
        cons = [M >> 0, G @ y <= h]
        if piece.A.shape[0]:
            cons.append(piece.A @ y == piece.b)
        for form in piece.curved_forms:
            if form is not None:
                Q, q, c = form
                cons.append(cp.trace(Q @ Y) + q @ y + c <= 0)
        lo, hi = piece.bounding_box()
        fin = np.isfinite(lo) & np.isfinite(hi)
        if fin.any():  # RLT products of the box bounds: (hi - y)(y - lo) >= 0
            idx = np.flatnonzero(fin)
            cons.append(-cp.diag(Y)[idx] + cp.multiply(lo[idx] + hi[idx], y[idx])
                        - lo[idx] * hi[idx] >= 0)
        rev = [cp.trace(rc.Q @ Y) + rc.q @ y + rc.c >= 0 for rc in piece.reverse]
        obj = cp.Minimize(0.5 * cp.trace(W @ Y) - (W @ x) @ y + 0.5 * float(x @ W @ x))
        try:
            cp.Problem(obj, cons + rev).solve(solver="CLARABEL")
        except Exception:  # noqa: BLE001 - no guess is fine
            return None
        duals = [c.dual_value for c in rev]
        if any(d is None for d in duals):
            return None
        mu = np.maximum(np.array([float(np.squeeze(d)) for d in duals]), 0.0)
        # stay strictly inside the region where W - 2 Σ μ_j Q_j is positive definite
        for _ in range(30):
            H = W - 2.0 * sum(m * rc.Q for m, rc in zip(mu, piece.reverse, strict=True))
            try:
                np.linalg.cholesky(H)
                return mu
            except np.linalg.LinAlgError:
                mu = mu * 0.999
        return None

    def mu_max(self, rc) -> float:
        """Largest μ keeping ``W - 2μQ`` positive definite."""
        key = id(rc)
        if key not in self._mu_max:
            M = self.metric.Winv if not self.metric.identity else None
            lam = (np.linalg.eigvalsh(rc.Q).max() if M is None else
                   np.linalg.eigvals(M @ rc.Q).real.max())
            self._mu_max[key] = 0.5 / lam if lam > 1e-14 else math.inf
        return self._mu_max[key]

    def search_mu(self, k: int, Gx, hx, mu0: np.ndarray, j: int, iters: int, limit: float,
                  done):
        """Bisection on ``μ_j`` using the supergradient ``-g_j(y*(μ))`` of the concave dual.

        ``done(lb)`` says when a distance bound is good enough to stop. Returns ``(best bound on
        ½d², best μ, y at the best μ)``.
        """
        rc = self.pieces[k].reverse[j]
        # keep W - 2 Σ μ_i Q_i positive definite: μ_j's room shrinks with the others' share
        others = sum(mu0[i] / self.mu_max(r) for i, r in enumerate(self.pieces[k].reverse)
                     if i != j and mu0[i] > 0 and math.isfinite(self.mu_max(r)))
        # stop short of the limit: H(μ) must stay well conditioned for its bound to be useful
        hi = self.mu_max(rc) * max(1.0 - others, 0.0) * (1.0 - 1e-9)
        if not math.isfinite(hi):
            hi = 1e6
        lo = 0.0
        best = (-math.inf, mu0.copy(), None)
        mu = mu0.copy()
        guess = mu0[j] if 0 < mu0[j] < hi else 0.5 * hi
        for _ in range(iters):
            mu[j] = guess
            out = self.lagrangian(k, Gx, hx, mu, limit)
            if out is None:
                hi = guess
            else:
                bnd, y, vals = out
                if bnd > best[0]:
                    best = (bnd, mu.copy(), y)
                if bnd == math.inf:
                    break
                if vals[j] < 0:
                    lo = guess
                else:
                    hi = guess
                if done(to_dist(best[0])):
                    break
            guess = 0.5 * (lo + hi)
        return best
