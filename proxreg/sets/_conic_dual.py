"""Certified upper bounds of a :class:`~proxreg.CvxpySet`'s support function from its conic dual.

cvxpy writes the support problem ``max aᵀy s.t. constraints`` as ``min cᵀx s.t. Ax + s = b,
s ∈ K`` (``x`` holds ``y`` and cvxpy's auxiliary variables, ``c = -a`` on ``y``'s columns and
``0`` elsewhere). For every ``z`` in the dual cone ``K*`` with ``Aᵀz = -c`` exactly and every
feasible ``x``: ``aᵀy = (Aᵀz)ᵀx = zᵀ(b - s) <= bᵀz`` since ``zᵀs >= 0``. So ``bᵀz``, evaluated in
exact rational arithmetic and rounded up, is an upper bound of ``max aᵀy`` over the set that
rests on no accuracy claim of the conic solver: only on ``z`` being checked.

The conic solver's ``z`` satisfies ``Aᵀz = -c`` to about its tolerance. It is corrected exactly:
``n`` of its coordinates (``n`` the columns of ``A``, a well-conditioned basis chosen once) are
recomputed in rational arithmetic from the others so that ``Aᵀz = -c`` holds exactly. The
correction is tiny but may push a component near the boundary of ``K*`` out of it; then a
multiple ``θ`` of a fixed point ``z₀`` strictly inside ``K*`` with ``Aᵀz₀ = 0`` (exactly) is
added, which keeps the equations and costs ``θ·bᵀz₀`` in the bound. ``z₀`` exists when the
lifted set ``{x : b - Ax ∈ K}`` is bounded (it is found once by one conic solve and checked the
same way); without it a corrected ``z`` that leaves ``K*`` gives no certificate.

Membership of ``K*`` is checked exactly for the zero cone (free), the nonnegative orthant and
second-order cones (squares of rationals), and for exponential cones
(``K*_exp = {(u, v, w): u < 0, -u·e^(v/u) <= e·w}``) in floating point with a margin of
``1e-12`` relative (a thousand times the rounding of ``log``). PSD and power cones are not
handled: such a set keeps the padded bound of the solver's optimal value.
"""

from __future__ import annotations

import math
import warnings
from fractions import Fraction

import numpy as np

_EXP_MARGIN = 1e-12


def _frac_inverse(M):
    """Exact inverse of a square float matrix (Gauss-Jordan in rationals), or ``None``."""
    n = len(M)
    aug = [[Fraction(float(v)) for v in row] + [Fraction(int(i == j)) for j in range(n)]
           for i, row in enumerate(M)]
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(aug[r][col]))
        if aug[piv][col] == 0:
            return None
        aug[col], aug[piv] = aug[piv], aug[col]
        prow = aug[col]
        inv = 1 / prow[col]
        prow = [v * inv for v in prow]
        aug[col] = prow
        for r in range(n):
            if r != col:
                f = aug[r][col]
                if f:
                    row = aug[r]
                    aug[r] = [v - f * p if p else v for v, p in zip(row, prow, strict=True)]
    inv = [row[n:] for row in aug]
    # one common denominator: integer matrix / d
    d = 1
    for row in inv:
        for v in row:
            d = d * v.denominator // math.gcd(d, v.denominator)
    return [[int(v * d) for v in row] for row in inv], d


def _exp_dual_margin(u: float, v: float, w: float) -> float:
    """``(1 + log(w/(-u))) - v/u`` scaled: positive strictly inside ``K*_exp`` (floats)."""
    if not (u < 0 and w > 0):
        return -math.inf
    lhs = 1.0 + math.log(w / (-u))
    r = v / u
    return (lhs - r) / (1.0 + abs(lhs) + abs(r))


class ConicSupport:
    """The support problem of one cvxpy set in conic form, with exact dual certificates.

    ``ok`` is false when the set's conic form has cones this module does not check, or its
    variable's columns are not found; :meth:`bound` then returns ``None``.
    """

    def __init__(self, problem, direction, dim: int, solver_options: dict):
        self.ok = False
        self.stats = [0, 0, 0]  # certified, certified with the interior push, failed
        try:
            self._build(problem, direction, dim, solver_options)
        except Exception:  # noqa: BLE001 - any failure to build: no certificate, the old path
            self.ok = False

    def _build(self, problem, direction, dim, solver_options):
        import clarabel
        import cvxpy as cp
        import scipy.linalg
        import scipy.sparse as sp

        probe = np.arange(1, dim + 1, dtype=float) + 0.25
        direction.value = probe
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            data, _, _ = problem.get_problem_data(cp.CLARABEL)
        c = np.asarray(data["c"], dtype=float)
        P = data.get("P")
        if P is not None and sp.csc_array(P).nnz:
            return
        cols = np.empty(dim, dtype=int)
        for i in range(dim):
            hit = np.flatnonzero(c == -probe[i])
            if hit.size != 1:
                return
            cols[i] = hit[0]
        rest = np.ones(c.size, dtype=bool)
        rest[cols] = False
        if np.any(c[rest] != 0):
            return
        dims = data["dims"]
        if dims.psd or dims.p3d or dims.pnd:
            return
        A = sp.csr_array(data["A"], dtype=float)
        b = np.asarray(data["b"], dtype=float)
        m, ncol = A.shape
        if not (np.all(np.isfinite(A.data)) and np.all(np.isfinite(b))) or m < ncol:
            return
        blocks = []  # (kind, start, size)
        pos = 0
        if dims.zero:
            blocks.append(("zero", pos, dims.zero))
            pos += dims.zero
        if dims.nonneg:
            blocks.append(("nonneg", pos, dims.nonneg))
            pos += dims.nonneg
        for k in dims.soc:
            blocks.append(("soc", pos, int(k)))
            pos += int(k)
        for _ in range(dims.exp):
            blocks.append(("exp", pos, 3))
            pos += 3
        if pos != m:
            return
        cones = []
        for kind, _, k in blocks:
            cones.append({"zero": clarabel.ZeroConeT, "nonneg": clarabel.NonnegativeConeT,
                          "soc": clarabel.SecondOrderConeT}[kind](k) if kind != "exp"
                         else clarabel.ExponentialConeT())
        # a basis: ncol coordinates of z whose rows of A are well conditioned
        self._Ad = A.toarray()
        Md = self._Ad.T  # ncol x m
        _, R, piv = scipy.linalg.qr(Md, pivoting=True, mode="economic")
        dR = np.abs(np.diag(R))
        if dR.size < ncol or not dR[ncol - 1] > 1e-9 * dR[0]:
            return
        basis = np.sort(piv[:ncol])
        inv = _frac_inverse(Md[:, basis])
        if inv is None:
            return
        self._inv_int, self._inv_d = inv
        self._basis = basis
        nonb = np.ones(m, dtype=bool)
        nonb[basis] = False
        self._nonbasis = np.flatnonzero(nonb)
        # rows of A (as exact rationals) of the non-basis coordinates: z_N's contribution to Aᵀz
        Acsr = A
        self._rows = {}
        for i in self._nonbasis:
            lo, hi = Acsr.indptr[i], Acsr.indptr[i + 1]
            self._rows[int(i)] = [(int(j), *float(v).as_integer_ratio()) for j, v in
                                  zip(Acsr.indices[lo:hi], Acsr.data[lo:hi], strict=True) if v]
        self.A, self.b, self.cones, self.blocks = sp.csc_matrix(A), b, cones, blocks
        self.cols, self.m, self.ncol = cols, m, ncol
        bq = [float(v).as_integer_ratio() for v in b]
        self._bden = max(d for _, d in bq)  # a power of two
        self._bint = [n * (self._bden // d) for n, d in bq]  # b = _bint / _bden exactly
        self._settings = dict(solver_options)
        self.z0 = None
        self._z0_tried = False  # z₀ is looked for the first time a dual point needs a push
        self.ok = True

    # -- exact algebra -----------------------------------------------------------------------
    def _fix(self, z, target):
        """``z`` (floats) with its basis coordinates recomputed so that ``Aᵀz = target`` exactly.

        ``target``: a dict column -> float (other columns 0). Returns ``(Z, D)``: integers over
        one positive denominator (every float is a dyadic rational, so the sums are exact in
        integers; only the basis inverse brings an odd denominator).
        """
        terms = [[] for _ in range(self.ncol)]  # (numerator, power-of-two denominator)
        for j, t in target.items():
            terms[j].append(float(t).as_integer_ratio())
        zn = {}
        for i in self._nonbasis:
            zi = float(z[i])
            if not zi:
                continue
            n_i, d_i = zi.as_integer_ratio()
            zn[int(i)] = (n_i, d_i)
            for j, na, da in self._rows[int(i)]:
                terms[j].append((-na * n_i, da * d_i))
        dacc = max((d for col in terms for _, d in col), default=1)
        acc = [sum(n * (dacc // d) for n, d in col) for col in terms]
        DB = dacc * self._inv_d
        D = DB
        for _, d_i in zn.values():
            if D % d_i:
                D = D * d_i // math.gcd(D, d_i)
        fb = D // DB
        Z = [0] * self.m
        for r, i in enumerate(self._basis):
            Z[i] = fb * sum(a * x for a, x in zip(self._inv_int[r], acc, strict=True) if a)
        for i, (n_i, d_i) in zn.items():
            Z[i] = n_i * (D // d_i)
        return Z, D

    @staticmethod
    def _floats(zq):
        Z, D = zq
        return np.array([v / D for v in Z])

    def _margins(self, zf):
        """Per block: a float margin (>= 0 inside ``K*``, the larger the deeper; ``-inf`` out)."""
        out = []
        for kind, s, k in self.blocks:
            if kind == "zero":
                out.append(math.inf)
            elif kind == "nonneg":
                out.append(float(np.min(zf[s:s + k])))
            elif kind == "soc":
                out.append(float(zf[s] - np.linalg.norm(zf[s + 1:s + k])))
            else:
                out.append(_exp_dual_margin(*(float(v) for v in zf[s:s + 3])))
        return out

    def _inside(self, zq) -> bool:
        """Exact membership of ``zq = (Z, D)`` in ``K*`` (exp cones: with a margin)."""
        z, D = zq
        for kind, s, k in self.blocks:
            if kind == "nonneg":
                if any(v < 0 for v in z[s:s + k]):
                    return False
            elif kind == "soc":
                h = z[s]
                if h < 0 or h * h < sum(v * v for v in z[s + 1:s + k]):
                    return False
            elif kind == "exp":
                u, v, w = z[s:s + 3]
                if not (u < 0 and w > 0):
                    return False
                if not _exp_dual_margin(u / D, v / D, w / D) > _EXP_MARGIN:
                    return False
        return True

    def _solve(self, q, settings):
        import clarabel
        import scipy.sparse as sp

        st = clarabel.DefaultSettings()
        st.verbose = False
        for key, val in settings.items():
            setattr(st, key, val)
        n = q.size
        if getattr(self, "_P0", None) is None:
            self._P0 = sp.csc_matrix((n, n))
        try:
            solver = clarabel.DefaultSolver(self._P0, q, self.A, self.b, self.cones, st)
            return solver.solve()
        except Exception:  # noqa: BLE001 - a failed solve gives no certificate
            return None

    def _interior_dual(self):
        """Find ``z₀`` strictly inside ``K*`` with ``Aᵀz₀ = 0`` exactly (once), if there is one."""
        self._z0_tried = True
        out = self._dual_point({}, np.zeros(self.ncol), 1.0)
        if out is not None:
            self.z0, self._z0f, self._z0marg = out

    def _dual_point(self, target: dict, tvec, t: float, tol: float | None = None):
        """Return ``z`` with ``Aᵀz = target`` exactly and ``z - t·e ∈ K*`` (about), or ``None``.

        One conic solve: ``min bᵀz`` s.t. ``Aᵀz = target``, ``z - t·e ∈ K*`` (``e`` the cones'
        centres: 1, (1, 0, …), (-1, 0, 1) for the dual exponential cone), then ``z`` corrected
        exactly and checked strictly inside ``K*``. Returns ``(z rationals, z floats, margins)``.
        """
        import clarabel
        import scipy.sparse as sp

        m, ncol = self.m, self.ncol
        rows = [self._Ad.T]
        rhs = [np.asarray(tvec, dtype=float)]
        cones = [clarabel.ZeroConeT(ncol)]
        for kind, s, k in self.blocks:
            if kind == "zero":
                continue
            sel = np.zeros((k, m))
            if kind in ("nonneg", "soc"):
                sel[:, s:s + k] = -np.eye(k)
                cen = np.zeros(k)
                cen[0 if kind == "soc" else slice(None)] = t
                rows.append(sel)
                rhs.append(-cen)
                cones.append(clarabel.NonnegativeConeT(k) if kind == "nonneg"
                             else clarabel.SecondOrderConeT(k))
            else:
                # z = (u, v, w) ∈ K*_exp  <=>  (-v, -u, e·w) ∈ K_exp
                T = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, math.e]])
                cen = np.array([-t, 0.0, t])
                sel[:, s:s + 3] = -T
                rows.append(sel)
                rhs.append(-T @ cen)
                cones.append(clarabel.ExponentialConeT())
        Ac = sp.csc_matrix(np.vstack(rows))
        bc = np.concatenate(rhs)
        st = clarabel.DefaultSettings()
        st.verbose = False
        if tol is not None:
            st.tol_feas = st.tol_gap_abs = st.tol_gap_rel = tol
        try:
            sol = clarabel.DefaultSolver(sp.csc_matrix((m, m)), self.b.copy(), Ac, bc, cones,
                                         st).solve()
        except Exception:  # noqa: BLE001 - a failed solve: no such point
            return None
        if sol is None or not str(sol.status).endswith("Solved"):
            return None
        z = np.asarray(sol.x, dtype=float)
        if z.size != m or not np.all(np.isfinite(z)):
            return None
        zq = self._fix(z, target)
        if not self._inside(zq):
            return None
        zf = self._floats(zq)
        marg = self._margins(zf)
        if not all(mg > 0 for mg in marg):
            return None
        return zq, zf, marg

    def _push(self, zq, zf, z0, z0f, z0marg, convex: bool):
        """Return ``zq + θ·z0`` (``(1-θ)·zq + θ·z0``: ``convex``) inside ``K*``, or ``None``."""
        need = 0.0
        for mg, mg0, (kind, s, _) in zip(self._margins(zf), z0marg, self.blocks, strict=True):
            if kind == "exp":
                # the margin is not linear in θ: the smallest doubling that clears it
                th = 1e-16
                while th < 1.0:
                    w = (1 - th) * zf[s:s + 3] + th * z0f[s:s + 3] if convex else \
                        zf[s:s + 3] + th * z0f[s:s + 3]
                    if _exp_dual_margin(*w) > 4 * _EXP_MARGIN:
                        break
                    th *= 2.0
                need = max(need, th)
            elif mg < 0:
                need = max(need, -mg / (mg0 - mg) if convex else -mg / mg0)
        theta = min(2.0 * need + 1e-300, 1.0)
        (Z, D), (Z0, D0) = zq, z0
        for _ in range(8):
            tn, td = theta.as_integer_ratio()
            a = (td - tn) * D0 if convex else td * D0
            bz = tn * D
            zt = ([a * u + bz * v for u, v in zip(Z, Z0, strict=True)], D * D0 * td)
            if self._inside(zt):
                return zt
            theta = min(theta * 4.0, 1.0)
        return None

    # -- the certificate ---------------------------------------------------------------------
    def bound(self, a, tol: float = 1e-12):
        """Return a certified upper bound of ``max aᵀy`` over the set, or ``None``.

        One conic solve of the support problem (at ``tol``; any answer with a finite ``z``,
        "inaccurate" included, since the bound rests on the check of ``z`` alone), then
        :meth:`certify`.
        """
        if not self.ok:
            return None
        a = np.asarray(a, dtype=float)
        q = np.zeros(self.ncol)
        q[self.cols] = -a
        sol = self._solve_support(q, tol)
        out = None if sol is None else self.certify(np.asarray(sol.z, dtype=float), a, tol)
        if out is None:
            self.stats[2] += 1
        return out

    def certify(self, z, a, tol: float = 1e-12):
        """``bᵀz'`` rounded up, ``z'`` a point of ``K*`` with ``Aᵀz' = -c`` exactly made from ``z``.

        Valid whatever ``z`` is (a wrong ``z`` gives a loose bound or ``None``, never a wrong
        one): ``z'`` is ``z`` with its basis coordinates recomputed exactly, pushed into ``K*``
        if needed (towards ``z₀``, or towards a point strictly inside this direction's dual
        feasible set found by one more solve) and checked.
        """
        a = np.asarray(a, dtype=float)
        z = np.asarray(z, dtype=float)
        if z.shape != (self.m,) or not np.all(np.isfinite(z)) or a.shape != (self.cols.size,):
            return None
        target = {int(j): float(v) for j, v in zip(self.cols, a, strict=True) if v}
        zq = self._fix(z, target)
        pushed = False
        if not self._inside(zq):
            zf = self._floats(zq)
            zt = None
            if not self._z0_tried:
                self._interior_dual()
            if self.z0 is not None:
                zt = self._push(zq, zf, self.z0, self._z0f, self._z0marg, False)
            if zt is None:
                # a point strictly inside the dual feasible set of this direction (one more
                # solve), with a small margin: the convex combination costs little
                scale = 1e-6 * (1.0 + float(np.max(np.abs(zf))))
                tvec = np.zeros(self.ncol)
                tvec[self.cols] = a
                zs = self._dual_point(target, tvec, scale, tol)
                if zs is not None:
                    zt = self._push(zq, zf, *zs, True)
            if zt is None:
                return None
            zq, pushed = zt, True
        Z, D = zq
        h = Fraction(sum(bi * zi for bi, zi in zip(self._bint, Z, strict=True) if zi),
                     self._bden * D)
        hf = float(h)
        if Fraction(hf) < h:
            hf = math.nextafter(hf, math.inf)
        if not math.isfinite(hf):
            return None
        self.stats[1 if pushed else 0] += 1
        return hf

    def certify_empty(self) -> bool:
        """Whether the set is proved empty by a checked Farkas vector of its conic form.

        ``z ∈ K*`` with ``Aᵀz = 0`` and ``bᵀz < 0`` proves that ``A x + s = b``, ``s ∈ K`` has
        no solution (``0 <= sᵀz = bᵀz - xᵀAᵀz = bᵀz``). Clarabel's certificate of primal
        infeasibility is corrected exactly (``Aᵀz = 0`` in rationals), pushed into ``K*`` towards
        ``z₀`` if needed, checked, and ``bᵀz`` evaluated exactly. ``False`` when any step fails
        (the set is then treated as it was: no cut).
        """
        if not self.ok:
            return False
        st = dict(self._settings, tol_feas=1e-9, tol_gap_abs=1e-9, tol_gap_rel=1e-9)
        sol = self._solve(np.zeros(self.ncol), st)
        if sol is None or "Infeasible" not in str(sol.status) or "Dual" in str(sol.status):
            return False
        z = np.asarray(sol.z, dtype=float)
        if z.shape != (self.m,) or not np.all(np.isfinite(z)) or not np.any(z):
            return False
        z = z / float(np.max(np.abs(z)))
        zq = self._fix(z, {})
        if not self._inside(zq):
            if not self._z0_tried:
                self._interior_dual()
            if self.z0 is None:
                return False
            zq = self._push(zq, self._floats(zq), self.z0, self._z0f, self._z0marg, False)
            if zq is None:
                return False
        Z, _ = zq
        return sum(bi * zi for bi, zi in zip(self._bint, Z, strict=True) if zi) < 0

    def _solve_support(self, q, tol):
        settings = dict(self._settings, tol_feas=tol, tol_gap_abs=tol, tol_gap_rel=tol)
        sol = self._solve(q, settings)
        if sol is None:
            return None
        status = str(sol.status)
        if not (status.endswith("Solved") or "MaxIter" in status or "Insufficient" in status
                or "Time" in status):
            return None  # infeasible / unbounded: no finite bound in this direction
        return sol


class ConicProjection:
    """The Euclidean projection problem of one cvxpy set in conic form, solved by Clarabel directly.

    cvxpy's data of ``min ‖y - p‖² s.t. constraints`` (a DPP problem in the parameter ``p``) is
    affine in ``p``: ``A`` and ``P`` do not change, ``q(p) = q₀ + Q₁p`` and ``b(p) = b₀ + B₁p``
    are read from ``n + 1`` compilations (``p = 0`` and the unit vectors) and checked at one
    more point. A projection is then one Clarabel solve without cvxpy's per-call work (about a
    tenth of the time in 2–5-D). ``ok`` is false when the data is not of that form (a variable
    that cvxpy replaces, a cone type not mapped): the caller solves through cvxpy.
    """

    def __init__(self, problem, param, variable, dim: int):
        self.ok = False
        try:
            self._build(problem, param, variable, dim)
        except Exception:  # noqa: BLE001 - any failure to build: cvxpy's own path
            self.ok = False

    def _build(self, problem, param, variable, dim):
        import clarabel
        import cvxpy as cp
        import scipy.sparse as sp

        def data_at(v):
            param.value = v
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return problem.get_problem_data(cp.CLARABEL)

        d0, _, inv = data_at(np.zeros(dim))
        last = None  # the offsets of the stuffed problem's variables: the last such map
        for item in inv:
            vo = getattr(item, "var_offsets", None)
            if vo:
                last = vo
        if last is None or variable.id not in last:
            return  # cvxpy replaced the variable (e.g. for its sign attribute)
        off = int(last[variable.id])
        dims = d0["dims"]
        if dims.pnd:
            return
        A0 = sp.csc_matrix(d0["A"], dtype=float)
        P0 = d0.get("P")
        nv = np.asarray(d0["c"]).size
        P0 = sp.csc_matrix((nv, nv)) if P0 is None else sp.csc_matrix(sp.triu(P0), dtype=float)
        b0 = np.asarray(d0["b"], dtype=float).copy()
        c0 = np.asarray(d0["c"], dtype=float).copy()
        B1 = np.zeros((b0.size, dim))
        C1 = np.zeros((c0.size, dim))

        def same(M, N):
            return M.shape == N.shape and (M != N).nnz == 0

        for i in range(dim):
            e = np.zeros(dim)
            e[i] = 1.0
            di, _, _ = data_at(e)
            Pi = di.get("P")
            Pi = sp.csc_matrix((nv, nv)) if Pi is None else sp.csc_matrix(sp.triu(Pi))
            if not (same(sp.csc_matrix(di["A"]), A0) and same(Pi, P0)):
                return
            B1[:, i] = np.asarray(di["b"], dtype=float) - b0
            C1[:, i] = np.asarray(di["c"], dtype=float) - c0
        v = np.linspace(-0.7, 1.3, dim) + 0.1
        dv, _, _ = data_at(v)
        for got, want in ((np.asarray(dv["b"], dtype=float), b0 + B1 @ v),
                          (np.asarray(dv["c"], dtype=float), c0 + C1 @ v)):
            if np.max(np.abs(got - want), initial=0.0) > 1e-12 * (1.0 + np.max(np.abs(got),
                                                                                 initial=0.0)):
                return
        cones = []
        if dims.zero:
            cones.append(clarabel.ZeroConeT(dims.zero))
        if dims.nonneg:
            cones.append(clarabel.NonnegativeConeT(dims.nonneg))
        cones += [clarabel.SecondOrderConeT(int(k)) for k in dims.soc]
        cones += [clarabel.PSDTriangleConeT(int(k)) for k in dims.psd]
        cones += [clarabel.ExponentialConeT() for _ in range(dims.exp)]
        cones += [clarabel.PowerConeT(float(a)) for a in dims.p3d]
        self.P, self.A, self.cones = P0, A0, cones
        self.b0, self.B1, self.c0, self.C1 = b0, B1, c0, C1
        self.off, self.dim = off, dim
        self.ok = True

    def solve(self, y, options: dict):
        """Return the projection of ``y`` (Clarabel "solved" or "almost solved"), or ``None``."""
        import clarabel

        if not self.ok:
            return None
        y = np.asarray(y, dtype=float)
        st = clarabel.DefaultSettings()
        st.verbose = False
        try:
            for key, val in options.items():
                setattr(st, key, val)
            sol = clarabel.DefaultSolver(self.P, self.c0 + self.C1 @ y, self.A,
                                         self.b0 + self.B1 @ y, self.cones, st).solve()
        except Exception:  # noqa: BLE001 - a failed solve: None, as cvxpy's failure would be
            return None
        if not str(sol.status).endswith("Solved"):
            return None
        x = np.asarray(sol.x, dtype=float)[self.off:self.off + self.dim]
        return x.copy() if np.all(np.isfinite(x)) else None
