"""A frame centred and scaled for a set: ``y = o + s·u``, and the set's size ``s``.

Far from the origin (``‖o‖ ≫`` the set's size) or at scales far from 1, the engine's quantities
in absolute coordinates cancel: ``‖c‖² - r² - ‖c‖²`` loses ``r²`` at ``‖c‖ = 1e8``, and absolute
constants (cut padding, box widths) dominate a set of size ``1e-8``. A projection is invariant
under ``y ↦ o + s·u`` (``s > 0``): ``dist(x, K) = s · dist((x - o)/s, (K - o)/s)``, in any metric.
:func:`frame_of` finds ``(o, s)`` for a set once (cached on it): ``o`` a centre of its leaves and
``s`` its size itself (:func:`_frame_scale`), and the set rewritten in the frame, leaf by leaf.
A set of size 1 near the origin keeps the identity frame; every other set is projected in its
frame, so the engine always sees a set of size 1 near the origin, whatever its scale: a set
scaled by any factor is the same search, to the rounding of its data (one ulp each).

The default tolerances of :func:`proxreg.project` (``feas_tol``, ``abs_gap``) are ``1e-9`` times
:func:`scale_of`, the power of two nearest the set's size: between ``0.7e-9`` and ``1.4e-9`` in
the frame, whatever the set's scale (see :func:`default_tolerances`).
"""

from __future__ import annotations

import math
import time

import numpy as np

from .result import ProjectionResult, Status

__all__ = ["Frame", "frame_of", "scale_of", "default_tolerances", "membership_tol",
           "membership_tols", "localise", "project_localised"]

_max_reduce = np.maximum.reduce
_min_reduce = np.minimum.reduce

FAR = 10.0
"""A frame is used when the set's centre is farther than ``FAR`` sizes from the origin, or when
its scale (:func:`scale_of`) is not 1 (a set of size 500 projected in the user's coordinates let
the general engine's absolute constants make an outside-ellipsoid ∩ half-space scaled by 1e3 take
70 nodes against 12 in its frame).

A cylinder minus balls in 5-D closes in 6 nodes 100 sizes away but runs into the time limit 300
sizes away (the general engine's cuts of quadratics that lost ``(d/size)²·ε`` to cancellation);
in a frame it closes in 2 nodes at any offset."""


class Frame:
    """``y = o + s·u`` and the set ``(K - o)/s``."""

    __slots__ = ("o", "s", "K", "centred", "_last")

    def __init__(self, o: np.ndarray, s: float, K):
        self.o, self.s, self.K = o, s, K
        self.centred = bool(np.any(o != 0))  # False: a scaling only
        self._last = None  # (options, the frame's options) of the last call without callback

    def __reduce__(self):
        # pickled and copied with its set (sets carry their frame): without the remembered
        # options, which hold a mapping proxy (and a callback) that cannot be pickled
        return (Frame, (self.o, self.s, self.K))

    def to_local(self, P: np.ndarray) -> np.ndarray:
        """Map points (rows) of the user's coordinates into the frame."""
        return (P - self.o) / self.s

    def to_user(self, U: np.ndarray) -> np.ndarray:
        """Map points (rows) of the frame back to the user's coordinates."""
        return self.o + self.s * U


def _leaf_extent(leaf):
    """``(centre or None, size or None)`` of one leaf, from its public data."""
    from .sets.ball import Ball
    from .sets.box import Box
    from .sets.ellipsoid import Ellipsoid
    from .sets.quadratic import Quadratic

    if isinstance(leaf, Ball):
        return leaf.center, leaf.radius if leaf.radius > 0 else None
    if isinstance(leaf, Ellipsoid):
        w = np.linalg.eigvalsh(leaf.shape)
        return leaf.center, float(1.0 / math.sqrt(w[-1])) if w[-1] > 0 else None
    if isinstance(leaf, Box):
        fin = np.isfinite(leaf.lo) & np.isfinite(leaf.hi)
        if fin.all():
            w = leaf.hi - leaf.lo
            return 0.5 * (leaf.lo + leaf.hi), float(w.max()) / 2 if w.max() > 0 else None
        return None, None
    if isinstance(leaf, Quadratic):
        return _quadratic_extent(leaf)
    return None, None


def _quadratic_extent(leaf):
    """Return ``(centre, size)`` of ``yᵀQy + qᵀy + c <= 0`` (``(None, None)`` without one).

    When ``q`` lies in the range of ``Q`` the set is an ellipsoid or elliptic cylinder
    ``(y - y0)ᵀQ(y - y0) <= ρ`` with ``y0 = -Q⁺q/2``, ``ρ = y0ᵀQy0 - c``; its size is the
    smallest semi-axis ``sqrt(ρ/λ_max)`` (as for an :class:`~proxreg.Ellipsoid`), its centre
    ``y0`` when ``Q`` is definite (a cylinder has none: ``y0`` is arbitrary along its axis). A
    paraboloid (``q`` outside the range) or an empty or degenerate set has neither.
    """
    w, V = np.linalg.eigh(leaf.Q)
    if not w[-1] > 0:
        return None, None
    keep = w > 1e-12 * w[-1]
    qv = V.T @ leaf.q
    if np.any(np.abs(qv[~keep]) > 1e-12 * (np.abs(qv).max() + 1e-300)):
        return None, None  # a linear term along the null space: a paraboloid
    z = np.where(keep, -0.5 * qv / np.where(keep, w, 1.0), 0.0)
    rho = float(z[keep] @ (w[keep] * z[keep])) - float(leaf.c)
    if not (rho > 0 and math.isfinite(rho)):
        return None, None
    # a cylinder's y0 is arbitrary along its axis (the least-norm point): no centre, a size
    return (V @ z if keep.all() else None), float(math.sqrt(rho / w[-1]))


def _leaves(K, out):
    from .sets.algebra import Complement
    from .sets.base import ConvexSet
    from .sets.walk import fold

    def leaf(s):
        if isinstance(s, ConvexSet):
            out.append(s)
        elif isinstance(s, Complement):
            out.append(s.set)
        else:  # pragma: no cover - every Set is one of these
            raise TypeError(type(s).__name__)

    fold(K, leaf, lambda s, vals: None)  # iterative: any depth
    return out


def _map_leaf(leaf, o, s):
    """Return the leaf ``(leaf - o)/s``, or ``None`` when the leaf cannot be rewritten."""
    from .sets.ball import Ball
    from .sets.box import Box
    from .sets.ellipsoid import Ellipsoid
    from .sets.halfspace import Halfspace
    from .sets.polytope import Polytope
    from .sets.quadratic import Quadratic

    t = type(leaf)
    if t is Ball:
        return Ball((leaf.center - o) / s, leaf.radius / s)
    if t is Box:
        return Box((leaf.lo - o) / s, (leaf.hi - o) / s)
    if t is Halfspace:
        return Halfspace(leaf.a, (leaf.b - float(leaf.a @ o)) / s)
    if t is Polytope:
        return Polytope(leaf.A, (leaf.b - leaf.A @ o) / s)
    if t is Ellipsoid:
        return Ellipsoid((leaf.center - o) / s, leaf.shape * (s * s))
    if t is Quadratic:
        # f(o + s u) / (s²·m) = uᵀ(Q/m)u + ((2Qo + q)/(s·m))ᵀu + f(o)/(s²·m), with m the power
        # of two nearest Q's largest eigenvalue: the same set, in a canonical form whatever the
        # scale of the user's f (a set scaled by 1024 written as Q/1024² is then the base data
        # exactly; the engine's cut loop is not indifferent to the magnitude of f)
        w = float(np.linalg.eigvalsh(leaf.Q)[-1])
        m = 2.0 ** round(math.log2(w)) if w > 0 and math.isfinite(w) else 1.0
        fo = float(o @ leaf.Q @ o + leaf.q @ o + leaf.c)
        return Quadratic(leaf.Q / m, (2.0 * leaf.Q @ o + leaf.q) / (s * m), fo / (s * s * m))
    return None


def _map(K, o, s):
    from .sets.algebra import Complement, Intersection, Union
    from .sets.base import ConvexSet
    from .sets.walk import fold

    def leaf(c):
        if isinstance(c, ConvexSet):
            return _map_leaf(c, o, s)
        if isinstance(c, Complement):
            inner = _map_leaf(c.set, o, s)
            return None if inner is None else Complement(inner)
        return None

    def node(c, kids):
        if any(k is None for k in kids):
            return None
        return (Union if isinstance(c, Union) else Intersection)(*kids)

    return fold(K, leaf, node)  # iterative: any depth


def _extent(K):
    """Return ``(o, size)`` of ``K`` from its leaves (cached on it).

    ``o`` is the mean of the leaves' centres (``None`` when no leaf has one), ``size`` the
    largest leaf's size (``None`` when no leaf is bounded: half-spaces, quadratics, unbounded
    boxes only).
    """
    cache = K.__dict__
    if "_extent_cache" in cache:
        return cache["_extent_cache"]
    out = (None, None)
    try:
        centres, sizes = [], []
        for leaf in _leaves(K, []):
            c, r = _leaf_extent(leaf)
            if c is not None:
                centres.append(c)
            if r is not None and math.isfinite(r) and r > 0:
                sizes.append(r)
        o = np.mean(centres, axis=0) if centres else None
        out = (o if o is None or np.all(np.isfinite(o)) else None,
               max(sizes) if sizes else None)
        cache["_extent_small"] = min(sizes) if sizes else None
        cache["_extent_flat"] = all(type(leaf).__name__ in _FLAT for leaf in _leaves(K, []))
        cache["_extent_eccentric"] = any(_eccentric(leaf) for leaf in _leaves(K, []))
    except (ArithmeticError, ValueError):  # a set whose leaves cannot be measured: no frame
        out = (None, None)
    cache["_extent_cache"] = out
    return out


ECCENTRIC = 2.0 ** 20
"""An :class:`~proxreg.Ellipsoid` whose shape has a condition number above this is mapped into a
frame by a power of two only (exact): scaling its shape by any other factor rounds each entry,
which moves ``(y - c)ᵀP(y - c)`` by ``ε·|d|ᵀ|P||d|``, up to ``ε·n·cond`` of it. At semi-axes
1e-3 … 1e3 (condition 1e12), 3 000 away, the frame's set was 1e-6 farther from the point than the
user's, and its certified lower bound above the user's distance."""


def _eccentric(leaf) -> bool:
    from .sets.ellipsoid import Ellipsoid

    if not isinstance(leaf, Ellipsoid):
        return False
    w = np.linalg.eigvalsh(leaf.shape)
    return bool(w[-1] > ECCENTRIC * max(w[0], 0.0))


def scale_of(K) -> float:
    """Return the scale of ``K``: the power of two nearest its size, 1 when it has none.

    The size is the largest size of a bounded leaf (a ball's radius, an ellipsoid's smallest
    semi-axis, half the largest width of a finite box); sets of half-spaces, quadratics and
    unbounded boxes only have none. A power of two (few distinct defaults); cached on the set.
    The default tolerances are ``1e-9`` times it (:func:`default_tolerances`); the frame of
    :func:`frame_of` scales by the size itself.
    """
    cache = K.__dict__
    s = cache.get("_scale_cache")
    if s is None:
        size = _extent(K)[1]
        s = 1.0
        if size is not None:
            e = round(math.log2(size))
            s = 2.0 ** max(-1000, min(1000, e))  # sizes within 1e±300: a normal power of two
        cache["_scale_cache"] = s
    return s


_FLAT = frozenset({"Ball", "Box", "Halfspace", "Polytope"})
"""Leaves whose sets the active-set engine answers exactly on their faces and spheres: a set of
these only keeps the power-of-two frame (exact), so its answers stay exactly on the faces."""

SPAN = 1e-6
"""A set whose smallest bounded leaf is smaller than ``SPAN`` times its largest is scaled by the
power of two nearest its size (exact) rather than by its size: the rounding of the data by any
other factor (an ulp of the largest coordinates) would be a sizeable part of its smallest leaf
(a hole of radius 1e-8 in a box of half-width 1e8, certified to 1e-17)."""


def _frame_scale(size: float, small: float | None = None, exact: bool = False) -> float:
    """Return the scale of a set's frame: its size itself (``(K - o)/s`` has size 1).

    Not :func:`scale_of`'s power of two: the frame of a set scaled by 1e3 is then the set at
    its own size to rounding (its data within an ulp), and the engine runs the same search
    (with ``s = 1024`` it saw the set scaled by 1000/1024, a different search: 2 against 273
    nodes on a 10-D flat hole, 433 against 610 on an 8-D box minus tunnels). Sizes beyond
    ``2^±1000``, or whose smallest leaf is below :data:`SPAN` of it, keep the power of two,
    and so does ``exact`` (a set of balls, boxes, half-spaces and polytopes only: the active-set
    engine's answers lie exactly on their faces, which a rounding scaling would lose; or a set
    with an eccentric ellipsoid, :data:`ECCENTRIC`).
    """
    if (exact or not (2.0 ** -1000 <= size <= 2.0 ** 1000)
            or (small is not None and small < SPAN * size)):
        e = round(math.log2(size)) if size > 0 and math.isfinite(size) else 0
        return 2.0 ** max(-1000, min(1000, e))
    return float(size)


def default_tolerances(K) -> tuple[float, float]:
    """``(feas_tol, abs_gap)`` of a call that passes neither: ``1e-9·s``, ``s = scale_of(K)``.

    1e-9 of the set's size: the same relative accuracy at every scale (a set scaled by 1e3 is
    the same problem, certified to the same relative digits), the way SCIP makes its
    feasibility tolerance relative to the magnitude of a constraint's sides; unlike SCIP's
    ``max(1, |side|)`` there is no floor at 1, because the size of a set (unlike a constraint's
    side) is never zero and does not grow with the set's distance from the origin. A set with
    no bounded leaf has ``s = 1``: 1e-9 absolute, as before.

    A set of balls, boxes, half-spaces and polytopes only whose smallest leaf is below 1e-6 of
    its largest (a 1e-3 obstacle in a ±1e6 workspace) is resolved to its smallest leaf instead:
    ``max(1e-9·small, FINE·s)`` (``small`` as a power of two). Its answers lie exactly on faces
    and spheres (the active-set engine, closed forms; exact power-of-two frame), so the finer
    tolerance costs nothing there. A set with curved leaves gets the same defaults, reached
    through the set localised to the point (:func:`project_localised`: the general engine works
    to the relative accuracy of its QPs, so it sees only the leaves near the point, at their own
    size); where that fails the answer keeps ``1e-9·s`` and says so in its ``feas_tol``.
    """
    from .engine.options import DEFAULTS

    s = scale_of(K)
    ft = DEFAULTS["feas_tol"] * s
    d = K.__dict__
    fine = d.get("_fine_tolerances")
    if fine is not None:
        return fine
    small = d.get("_extent_small")
    if small is not None and small < COARSE * ft:
        # resolved to its smallest leaf, down to FINE of its largest: a set of balls, boxes,
        # half-spaces and polytopes only directly (the active-set engine's and the closed forms'
        # answers lie exactly on their faces and spheres, in a power-of-two frame); a set with
        # curved leaves through the set localised to the point (project_localised)
        e = round(math.log2(small))
        t = max(DEFAULTS["feas_tol"] * 2.0 ** max(-1000, e), FINE * s)
        fine = d["_fine_tolerances"] = (t, t * DEFAULTS["abs_gap"] / DEFAULTS["feas_tol"])
        ft = t
    if "_coarse_checked" not in d:
        d["_coarse_checked"] = True
        if small is not None and small < COARSE * ft:
            import warnings

            from .errors import ToleranceWarning

            warnings.warn(ToleranceWarning(
                f"the default tolerances of this set (feas_tol = abs_gap = {ft:.3g}, "
                + ("the finest its largest leaf allows" if fine is not None else
                   "1e-9 of its largest leaf")
                + f") are more than 1/{COARSE:g} of its smallest leaf ({small:.3g}): "
                "memberships and distances are resolved only to that tolerance (a point that "
                "deep inside an obstacle may count as outside it); pass feas_tol and abs_gap "
                "(tol to contains) suited to the smallest leaf"), stacklevel=3)
    if fine is not None:
        return fine
    return ft, DEFAULTS["abs_gap"] * s


FINE = 2.0 ** -42
"""The finest default tolerance of a set of balls, boxes, half-spaces and polytopes, relative to
its largest leaf (2.3e-13, about a thousand ulps): one whose smallest leaf is below
``COARSE``·1e-9 of its largest gets ``max(1e-9·small, FINE·s)`` instead of ``1e-9·s``."""

COARSE = 1e3
""":func:`default_tolerances` warns (:class:`~proxreg.ToleranceWarning`, once per set) when a
bounded leaf is smaller than ``COARSE`` times the default ``feas_tol``."""


def frame_of(K) -> Frame | None:
    """Return the frame of ``K`` (cached on it), or ``None`` when the identity frame is right."""
    cache = K.__dict__
    if "_frame_cache" in cache:
        return cache["_frame_cache"]
    fr = None
    try:
        o, size = _extent(K)
        if o is not None or size is not None:
            o = np.zeros(K.dim) if o is None else o
            s = (_frame_scale(size, cache.get("_extent_small"),
                              cache.get("_extent_flat", True)
                              or cache.get("_extent_eccentric", False))
                 if size is not None else 1.0)
            far = float(np.abs(o).max()) > FAR * (size if size is not None else 1.0)
            if far or s != 1.0:
                if not far:
                    o = np.zeros(K.dim)
                Kf = _map(K, o, s)
                if Kf is not None:
                    fr = Frame(o, s, Kf)
                    if "_active_compiled" in cache:  # compiled already: mapped, not again
                        cp = cache["_active_compiled"]
                        Kf.__dict__["_active_compiled"] = None if cp is None else cp.mapped(o, s)
    except (ArithmeticError, ValueError):  # a set that cannot be rewritten keeps its frame
        fr = None
    cache["_frame_cache"] = fr
    return fr


def _two_diff(a: np.ndarray, b: np.ndarray):
    """Return ``a - b`` and its exact rounding error (Knuth's TwoSum)."""
    r = a - b
    bb = r - a
    err = (a - (r - bb)) + (-b - bb)
    return r, err


_SPLIT = 134217729.0  # 2^27 + 1 (Veltkamp's split of a double)


def _two_prod(a: float, b: np.ndarray):
    """Return ``a·b`` and its exact rounding error (Dekker's product, no FMA).

    Exact unless ``a·b`` overflows or its parts underflow (``|a·b|`` within ``2^±990``).
    """
    p = a * b
    t = _SPLIT * a
    ah = t - (t - a)
    al = a - ah
    t = _SPLIT * b
    bh = t - (t - b)
    bl = b - bh
    err = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, err


def rounding_floor(Y: np.ndarray) -> float:
    """Return the membership tolerance floor at these coordinates: 4 ulp of the largest."""
    m = float(np.abs(Y).max(initial=0.0))
    return 4.0 * float(np.spacing(m)) if math.isfinite(m) else math.inf


_EPS = float(np.finfo(float).eps)
_RES = 2.0 ** -36  # proxreg.sets.ellipsoid.RESOLUTION (not imported: no sets on this path)


def membership_tol(K, y: np.ndarray, feas_tol: float) -> float:
    """Return the tolerance of the membership check of ``y`` in ``K``, in the user's coordinates.

    ``feas_tol``, floored at :func:`rounding_floor` (the coordinates' own rounding) and at the
    evaluation error of each :class:`~proxreg.Quadratic` leaf at ``y``:
    ``4ε·(|y|ᵀ|Q||y| + |q|ᵀ|y| + |c|)/‖∇f(y)‖``. A quadratic carries a translation in its
    data, which cancel (``f = yᵀQy + qᵀy + c`` with terms of 2.4e7 for a cylinder moved by 1e3
    in 25-D): its violation at ``y`` is known no better than that, whatever ``feas_tol`` asks;
    and at each :class:`~proxreg.Ellipsoid` leaf's resolution (:func:`_ellipsoids`).
    """
    tol = max(feas_tol, rounding_floor(y))
    quads = K.__dict__.get("_quadratic_leaves")
    if quads is None:
        from .sets.quadratic import Quadratic

        quads = K.__dict__["_quadratic_leaves"] = tuple(
            leaf for leaf in _leaves(K, []) if isinstance(leaf, Quadratic))
    if quads:
        ay = np.abs(y)
        for leaf in quads:
            Q, q = leaf.Q, leaf.q
            mag = float(ay @ (np.abs(Q) @ ay)) + float(np.abs(q) @ ay) + abs(float(leaf.c))
            g = float(np.linalg.norm(2.0 * (Q @ y) + q))
            if g > 0 and math.isfinite(mag):
                tol = max(tol, 4.0 * _EPS * mag / g)
    ells = _ellipsoids(K)
    if ells and len(ells) >= _stack_ellipsoids():  # many: one broadcast evaluation
        fl = _ellipsoid_floors(y, _ellipsoid_stack(K))
        fl = fl[np.isfinite(fl)]
        if fl.size:
            tol = max(tol, float(fl.max()))
    elif ells:
        Y = y.reshape(1, -1)
        yl = y.tolist() if y.size < 8 else None
        for ell in ells:
            fl = (_ellipsoid_floor1(yl, ell) if yl is not None
                  else float(_ellipsoid_floor(Y, ell)[0]))
            if math.isfinite(fl):
                tol = max(tol, fl)
    return tol


def _ellipsoid_floor1(y: list, ell) -> float:
    """:func:`_ellipsoid_floor` of one point (a list of fewer than 8 floats), in Python floats.

    The same bound, evaluated without arrays (a projection's answer is checked against every
    ellipsoid of its set: 7 leaves cost 7 small array programs otherwise).
    """
    c, P, absP, rmax, rmin, trust, kappa = ell[:7]
    n = len(y)
    cl, Pl, Al = ell[7] if len(ell) > 7 else (c.tolist(), P.tolist(), absP.tolist())
    d = [a - b for a, b in zip(y, cl, strict=True)]
    ad = [abs(t) for t in d]
    Pd = [sum([Pl[i][j] * d[i] for i in range(n)]) for j in range(n)]
    r2 = sum([a * b for a, b in zip(d, Pd, strict=True)])
    f = r2 - 1.0
    dd = sum([a * a for a in d])
    dn = math.sqrt(dd)
    gn2 = sum([b * b for b in Pd])
    gn = math.sqrt(gn2)
    mag = sum([ad[i] * sum([Al[i][j] * ad[j] for j in range(n)]) for i in range(n)])
    if not (math.isfinite(f) and math.isfinite(mag)):
        return math.inf
    r = math.sqrt(max(r2, 0.0))
    acc = dd > trust * (r + 1.0)
    if acc:  # the leaf's own f there: nearly exact
        from .sets.quadratic import centred_form_accurate

        fi = centred_form_accurate(np.array(y), c, P)
        if math.isfinite(fi):
            f = fi
        r = math.sqrt(max(f + 1.0, 0.0))
    af = abs(f)
    df = (8.0 * _EPS * af + 4.0 * n * n * _EPS * _EPS * mag if acc
          else (n + 4) * _EPS * mag) + 1e-300
    amax = 1.0 / rmin
    if r > 0:
        rr = r * (r + 1.0)
        v_rad = dn * af / rr
        e_rad = 2.0 * dn * df / rr + 8.0 * _EPS * v_rad
    else:  # the centre: |r - 1|·a_max
        v_rad = af / (r + 1.0) * amax
        e_rad = df / (r + 1.0) * amax * 2.0 + 8.0 * _EPS * v_rad
    wtop = rmax * rmax * (1.0 + 1e-12) + 4.0 * n * _EPS * rmax * rmax
    disc = gn2 * (gn2 - wtop * f)
    ok = gn2 > 0 and (f <= 0 or disc >= 0.25 * gn2 * gn2)
    v_g = e_g = math.inf
    if ok:
        den = gn2 + math.sqrt(max(disc, 0.0)) if f > 0 else 2.0 * gn2
        v_g = af * gn / den
        kap = kappa * n * _EPS + 2.0 * _EPS if acc else kappa
        safe = kap * dn / gn + 16.0 * _EPS
        e_g = 2.0 * df * gn / den + 2.0 * safe * v_g
    if v_rad <= v_g:
        best, e_best = v_rad, e_rad
    else:
        best, e_best = v_g, e_g
    near_r = v_rad - e_rad <= best + e_best
    near_g = v_g - e_g <= best + e_best
    err = max(e_rad if near_r else 0.0, e_g if near_g else 0.0)
    slope_o = rmax / rmin
    slope_g = 2.0 * (1.0 + af * rmax * rmax / (2.0 * gn2)) if gn2 > 0 else slope_o
    slope_r = 2.0 * (1.0 + dn * gn / r) if r > 0 else slope_o
    if near_g and not near_r:
        slope = slope_g
    else:
        slope = max(slope_r, slope_g if near_g else 0.0)
    slope = min(slope if r > 0 else slope_o, slope_o)
    e = math.sqrt(sum([(float(np.spacing(abs(a))) + float(np.spacing(abs(b)))) ** 2
                       for a, b in zip(y, cl, strict=True)]))
    return 4.0 * (slope * e + err)


def _ellipsoid_floor(Y: np.ndarray, ell) -> np.ndarray:
    """Bound the error of an :class:`~proxreg.Ellipsoid` leaf's violation at each row of ``Y``.

    The violation (``Ellipsoid._violation``) is the least of two lengths of moves onto the
    boundary computed from ``f = dᵀPd - 1``: the radial ``‖d‖·|r - 1|/r`` and the gradient
    move ``|f|·‖Pd‖/(‖Pd‖² + √(‖Pd‖²(‖Pd‖² - λmax f)))`` outside, ``|f|/(2‖Pd‖)`` inside
    (``a_max`` at the centre). ``f`` rounds by
    ``(n + 4)ε·|d|ᵀ|P||d|`` in floats (``8ε|f|`` and ``ε²`` of that where the leaf evaluates
    it nearly exactly); each length moves by ``Δf`` times its derivative in ``f``, plus a few
    ulps of itself (and the gradient move's rounding safety). The least moves by at most the
    largest error among the lengths within reach of it. Then 4 times that, plus the move of
    the violation when the coordinates are off by an ulp (``‖ulp(y) + ulp(c)‖`` times its
    slope: about 1 for the gradient move near the boundary, ``a_max/a_min`` for the first): the
    nearest representable point of the boundary may be that far.
    """
    c, P, absP, rmax, rmin, trust, kappa = ell[:7]
    with np.errstate(all="ignore"):
        D = Y - c
        AD = np.abs(D)
        Pd = D @ P
        mag = np.einsum("ij,ij->i", AD @ absP, AD)  # |d|ᵀ|P||d|

        def accurate(i):
            from .sets.quadratic import centred_form_accurate

            return centred_form_accurate(Y[i], c, P)

        return _floor_of(D, Pd, mag, np.spacing(np.abs(Y)) + np.spacing(np.abs(c)), rmax, rmin,
                         trust, kappa, accurate)


def _ellipsoid_floors(y: np.ndarray, st) -> np.ndarray:
    """:func:`_ellipsoid_floor` of one point ``y`` at every ellipsoid of a stack, ``(k,)``.

    ``st``: :func:`_ellipsoid_stack` (centres ``(k, n)``, shapes and ``|P|`` ``(k, n, n)``, each
    leaf's constants ``(k,)``). The same bound, the leaves' data broadcast instead of looped.
    """
    C, Ps, As, rmax, rmin, trust, kappa = st
    with np.errstate(all="ignore"):
        D = y - C
        AD = np.abs(D)
        Pd = np.einsum("ki,kij->kj", D, Ps)
        mag = np.einsum("kj,kj->k", np.einsum("ki,kij->kj", AD, As), AD)

        def accurate(i):
            from .sets.quadratic import centred_form_accurate

            return centred_form_accurate(y, C[i], Ps[i])

        return _floor_of(D, Pd, mag, np.spacing(np.abs(y)) + np.spacing(np.abs(C)), rmax, rmin,
                         trust, kappa, accurate)


def _floor_of(D, Pd, mag, ulps, rmax, rmin, trust, kappa, accurate):
    """Return the floor of :func:`_ellipsoid_floor` from ``d``, ``Pd``, ``|d|ᵀ|P||d|`` of each row.

    ``ulps``: ``ulp(y) + ulp(c)`` per row and coordinate; ``rmax``, ``rmin``, ``trust``,
    ``kappa``: scalars or one per row; ``accurate(i)``: row ``i``'s ``f`` nearly exactly.
    """
    n = D.shape[1]
    r2 = np.einsum("ij,ij->i", D, Pd)
    f = r2 - 1.0
    dd = np.einsum("ij,ij->i", D, D)
    dn = np.sqrt(dd)
    gn2 = np.einsum("ij,ij->i", Pd, Pd)
    gn = np.sqrt(gn2)
    r = np.sqrt(np.maximum(r2, 0.0))
    acc = dd > trust * (r + 1.0)
    if acc.any():  # the leaf's own f there: nearly exact
        f = f.copy()
        for i in np.flatnonzero(acc):
            fi = accurate(i)
            if math.isfinite(fi):
                f[i] = fi
        r = np.sqrt(np.maximum(f + 1.0, 0.0))
    af = np.abs(f)
    df = np.where(acc, 8.0 * _EPS * af + 4.0 * n * n * _EPS * _EPS * mag,
                  (n + 4) * _EPS * mag) + 1e-300
    amax = 1.0 / rmin
    v_old = af / (r + 1.0) * amax
    e_old = df / (r + 1.0) * amax * 2.0 + 8.0 * _EPS * v_old
    rr = r * (r + 1.0)
    v_rad = np.where(r > 0, dn * af / np.where(rr > 0, rr, 1.0), np.inf)
    e_rad = np.where(r > 0, 2.0 * dn * df / np.where(rr > 0, rr, 1.0) + 8.0 * _EPS * np.where(
        r > 0, v_rad, 0.0), np.inf)
    wtop = rmax * rmax * (1.0 + 1e-12) + 4.0 * n * _EPS * rmax * rmax  # Ellipsoid._w_top
    disc = gn2 * (gn2 - wtop * f)
    ok = (gn2 > 0) & ((f <= 0) | (disc >= 0.25 * gn2 * gn2))  # (else: error not bounded)
    den = np.where(f > 0, gn2 + np.sqrt(np.maximum(disc, 0.0)), 2.0 * gn2)
    den = np.where(ok, den, 1.0)
    v_g = np.where(ok, af * gn / den, np.inf)
    kap = np.where(acc, kappa * n * _EPS + 2.0 * _EPS, kappa)  # (Ellipsoid._tight's)
    safe = kap * dn / np.where(gn > 0, gn, 1.0) + 16.0 * _EPS
    e_g = np.where(ok, 2.0 * df * gn / den + 2.0 * safe * v_g, np.inf)
    # (|r - 1|·a_max never beats the radial move; it is the centre's alone)
    v_rad = np.where(r > 0, v_rad, v_old)
    e_rad = np.where(r > 0, e_rad, e_old)
    vals = np.stack([v_rad, v_g])
    errs = np.stack([e_rad, e_g])
    best = np.min(vals, axis=0)
    k = np.argmin(vals, axis=0)
    e_best = np.take_along_axis(errs, k[None], 0)[0]
    near = vals - errs <= best + e_best
    err = np.max(np.where(near, errs, 0.0), axis=0)
    # the slope of the chosen length in y (an ulp of the coordinates moves it by that)
    slope_g = 2.0 * (1.0 + af * rmax * rmax / np.where(gn2 > 0, 2.0 * gn2, 1.0))
    slope_r = 2.0 * (1.0 + dn * gn / np.where(r > 0, r, 1.0))
    slope_o = rmax / rmin
    slope = np.where(near[1] & ~near[0], slope_g, np.maximum(
        slope_r, np.where(near[1], slope_g, 0.0)))
    slope = np.minimum(np.where(r > 0, slope, slope_o), slope_o)
    e = np.sqrt(_add_rows(np.square(ulps)))
    return 4.0 * (slope * e + err)


def _ellipsoids(K) -> tuple:
    """Return ``(centre, P, |P|, √λmax(P), √λmin⁺(P), trust, κ, lists)`` of each ellipsoid leaf.

    Cached on the set, for the floor of :func:`membership_tol` (:func:`_ellipsoid_floor`);
    ``trust`` and ``κ`` are the leaf's own (where it evaluates itself nearly exactly, and the
    relative rounding of its ``Pd`` per ``‖d‖/‖Pd‖``); ``lists``: the centre, ``P`` and ``|P|``
    as Python lists (:func:`_ellipsoid_floor1`).
    """
    ells = K.__dict__.get("_ellipsoid_floors")
    if ells is None:
        from .sets.ellipsoid import Ellipsoid

        out = []
        for leaf in _leaves(K, []):
            if isinstance(leaf, Ellipsoid):
                w = np.linalg.eigvalsh(leaf.shape)
                out.append((leaf.center, leaf.shape, np.abs(leaf.shape),
                            float(np.sqrt(max(w[-1], 0.0))), leaf._sqrt_w_min,
                            leaf._dd_trust, leaf._kappa,
                            (leaf.center.tolist(), leaf.shape.tolist(),
                             np.abs(leaf.shape).tolist())))
        ells = K.__dict__["_ellipsoid_floors"] = tuple(out)
    return ells


def _stack_ellipsoids() -> int:
    from .sets.membership import STACK_ELLIPSOIDS  # (sets are loaded: K has ellipsoids)

    return STACK_ELLIPSOIDS


def _ellipsoid_stack(K) -> tuple:
    """:func:`_ellipsoids` of ``K`` stacked leaf by leaf (for :func:`_ellipsoid_floors`), cached."""
    st = K.__dict__.get("_ellipsoid_stack")
    if st is None:
        ells = _ellipsoids(K)
        st = K.__dict__["_ellipsoid_stack"] = tuple(
            np.array([e[i] for e in ells]) for i in range(7))
    return st


def membership_tols(K, P: np.ndarray, feas_tol: float | None = None) -> np.ndarray:
    """Return :func:`membership_tol` of every row of ``P`` (``(m,)``), vectorised.

    ``feas_tol`` ``None``: the set's default, ``1e-9·scale_of(K)`` (:func:`default_tolerances`),
    so that :meth:`proxreg.Set.contains` with its default tolerance accepts every point a
    projection with default options certified. A row with a non-finite coordinate gets
    ``feas_tol`` alone (its floors would be infinite or NaN and accept anything).
    """
    if feas_tol is None:
        feas_tol = default_tolerances(K)[0]
    d = K.__dict__
    if (not d.get("_quadratic_leaves", True) and not d.get("_ellipsoid_floors", True)
            and P.size and 4.0 * float(np.spacing(max(_max_reduce(P, axis=None),
                                                      -_min_reduce(P, axis=None)))) <= feas_tol):
        return np.full(P.shape[0], feas_tol)  # no floor above feas_tol anywhere: one reduction
    A = np.abs(P)
    big = _max_reduce(A, axis=1) if P.shape[1] else np.zeros(P.shape[0])
    fin = np.isfinite(big)
    big = np.where(fin, big, 0.0)
    tol = np.maximum(feas_tol, 4.0 * np.spacing(big))
    quads = K.__dict__.get("_quadratic_leaves")
    if quads is None:
        from .sets.quadratic import Quadratic

        quads = K.__dict__["_quadratic_leaves"] = tuple(
            leaf for leaf in _leaves(K, []) if isinstance(leaf, Quadratic))
    if quads:
        Af = np.where(fin[:, None], A, 0.0)
        Pf = np.where(fin[:, None], P, 0.0)
        with np.errstate(all="ignore"):
            for leaf in quads:
                Q, q = leaf.Q, leaf.q
                mag = (np.einsum("ij,ij->i", Af @ np.abs(Q), Af) + Af @ np.abs(q)
                       + abs(float(leaf.c)))
                g = np.sqrt(_add_rows(np.square(2.0 * (Pf @ Q) + q)))
                fl = np.where((g > 0) & np.isfinite(mag), 4.0 * _EPS * mag / np.where(
                    g > 0, g, 1.0), 0.0)
                tol = np.maximum(tol, np.where(fin, fl, 0.0))
    ells = _ellipsoids(K)
    if ells:
        Pf = np.where(fin[:, None], P, 0.0)
        for ell in ells:
            fl = _ellipsoid_floor(Pf, ell)
            tol = np.maximum(tol, np.where(fin & np.isfinite(fl), fl, 0.0))
    return tol


def _add_rows(A: np.ndarray) -> np.ndarray:
    return np.add.reduce(A, axis=1)


def project_in_frame(fr: Frame, K, p: np.ndarray, opts, project_one):
    """Project ``p`` onto ``K`` through the frame ``fr``; the answer in the user's coordinates.

    The frame's problem has ``feas_tol/s`` and ``abs_gap/s``. Its lower bound maps back by
    ``s·lb`` less the (exactly computed) rounding of ``(p - o)/s``; the distance is that of the
    returned point, recomputed in the user's coordinates, and that point is checked against
    ``K`` itself with ``feas_tol`` (floored at the rounding of its coordinates,
    :func:`rounding_floor`). A point that fails the check is not returned. The gap of an
    OPTIMAL answer is ``max(abs_gap, rel_gap·d)`` or, when that is below what the coordinates
    can resolve, 8 times the rounding floor.
    """
    s, o = fr.s, fr.o
    r_ = p - o
    u = r_ / s  # its rounding (none for a power of two) is accounted for below
    if not (_max_reduce(u) <= 1e100 and _min_reduce(u) >= -1e100):
        # the point is so far from a tiny set that its frame coordinates overflow: the frame
        # has nothing to offer there (the distance dwarfs the set), project directly
        return project_one(K, p, opts)
    r = project_one(fr.K, u, local_options(fr, opts))
    if (r.distance == 0 and r.lower_bound == 0 and r.status is Status.OPTIMAL and r.nodes == 0
            and r.stats is None and r.backend == "closed-form"):
        # inside (found at the root): the answer is p itself, every other field as computed
        return ProjectionResult._exact(p.copy(), 0.0, r.piece, r.piece_label, r.solve_time, p,
                                       r.message)
    import dataclasses

    from .engine.messages import status_message

    _, e_ = _two_diff(p, o)  # r_ and the exact rounding error of p - o
    W = opts.W
    # ‖(p - o)/s - u‖ in the metric, from the exact errors of the subtraction and of the
    # division (its remainder r_ - s·u, with s·u split exactly: Dekker's product)
    ph, pl = _two_prod(s, u)
    e = (e_ + ((r_ - ph) - pl)) / s
    # each component's own rounding in that sum, bounded: |e| + 4ε|e| + the tiniest normal
    ea = np.abs(e) * (1.0 + 4.0 * _EPS) + 1e-300 * np.any(e != 0)
    shift = float(math.sqrt(max(float(ea @ (ea if W is None else np.abs(W) @ ea)), 0.0)))
    shift = shift * (1 + 1e-12) + (0.0 if shift == 0 else 1e-300)
    lb = max(s * (r.lower_bound - shift), 0.0) if math.isfinite(r.lower_bound) else r.lower_bound
    x = r.x
    status = r.status
    tol = opts.feas_tol
    if r.distance == 0 and np.all(np.isfinite(x)):
        y, d = p.copy(), 0.0  # inside
    elif np.all(np.isfinite(x)):
        y = fr.to_user(x)
        tol = membership_tol(K, y, opts.feas_tol)
        if K._violation(y.reshape(1, -1))[0] > tol:
            y = _polish(K, y, opts, project_one)
            tol = membership_tol(K, y, opts.feas_tol) if np.all(np.isfinite(y)) else tol
        d_vec = y - p
        d = float(math.sqrt(max(float(d_vec @ (d_vec if W is None else W @ d_vec)), 0.0)))
    else:
        y, d = np.full_like(p, np.nan), math.inf
    if not math.isfinite(d):
        y, d = np.full_like(p, np.nan), math.inf
        if status is Status.OPTIMAL:  # its point was lost: no certificate (a limit stays one)
            status = Status.UNKNOWN
    lb = min(lb, d)
    if status is Status.OPTIMAL and not opts.gap_ok(lb, d) and not (
            d - lb <= 8.0 * rounding_floor(np.concatenate([p, y]))):
        status = Status.UNKNOWN  # the rounding of the frame ate the gap: no certificate
    gap = d - lb if math.isfinite(d) else math.inf
    msg = r.message if status is r.status else status_message(status, math.isfinite(d))
    out = dataclasses.replace(r, x=y, distance=d, lower_bound=lb, gap=gap, status=status,
                              point=p, message=msg)
    if math.isfinite(d) and tol > opts.feas_tol:
        out.__dict__["feas_tol"] = tol  # the point is a member up to this (reported as used)
    return out


def local_options(fr: Frame, opts):
    """Return the options of the frame's problem: ``feas_tol/s``, ``abs_gap/s``, callback mapped.

    Remembered on the frame for the last options seen without a callback (the common call
    repeats them).
    """
    import dataclasses

    s = fr.s
    cb = opts.callback
    if cb is None:
        last = fr._last
        if last is not None and last[0] is opts:
            return last[1]
        lopts = dataclasses.replace(opts, feas_tol=opts.feas_tol / s, abs_gap=opts.abs_gap / s)
        fr._last = (opts, lopts)
        return lopts

    def cb_local(nodes, lb, d, y, _cb=cb):
        return _cb(nodes, s * lb, s * d, None if y is None else fr.to_user(y))

    return dataclasses.replace(opts, feas_tol=opts.feas_tol / s, abs_gap=opts.abs_gap / s,
                               callback=cb_local)


def _polish(K, y: np.ndarray, opts, project_one) -> np.ndarray:
    """Return a member of ``K`` next to ``y`` (a near-member), or NaN when none is certified.

    A search centred at a point far from ``K`` returns ``x + (y - x)``, which carries the
    rounding of ``x``'s coordinates (about ``ε·‖x‖``), more than ``feas_tol`` when ``‖x‖`` is
    large. Projecting ``y`` itself (within that rounding of ``K``) gives a member ``y'`` in
    ``K``'s own coordinates with ``‖y' - y*‖ <= 2‖y - y*‖``: the distance from ``x`` moves by
    no more than the rounding already in it.
    """
    import dataclasses

    from .result import Status

    nan = np.full_like(y, np.nan)
    # a repair, not a second search: a few seconds at most of the caller's time limit
    limit = POLISH_TIME if opts.time_limit is None else min(opts.time_limit, POLISH_TIME)
    r = project_one(K, y, dataclasses.replace(opts, callback=None, time_limit=limit))
    if r.status is not Status.OPTIMAL or not np.all(np.isfinite(r.x)):
        return nan
    tol = membership_tol(K, r.x, opts.feas_tol)
    return r.x if K._violation(r.x.reshape(1, -1))[0] <= tol else nan


POLISH_TIME = 2.0
"""Seconds a :func:`_polish` search may take (it starts within rounding of the set)."""


FAR_POINT = 1e13
"""A point with ``max|x| > FAR_POINT·feas_tol`` has its answer checked against the set in the
user's coordinates (its own rounding could exceed ``feas_tol``)."""


def checked_far_point(K, p: np.ndarray, opts, r, project_one):
    """Return ``r`` with its point checked (and if need be polished) in the user's coordinates.

    Used for points far from the origin (see :data:`FAR_POINT`): the returned point must be a
    member with ``feas_tol`` (floored at its coordinates' rounding); one that is not is
    replaced by :func:`_polish`'s member (the distance recomputed, the gap re-judged), or the
    answer loses its point and its certificate.
    """
    import dataclasses

    from .engine.messages import status_message
    from .result import Status

    y = r.x
    if r.distance == 0 or not np.all(np.isfinite(y)):
        return r
    tol = membership_tol(K, y, opts.feas_tol)
    if K._violation(y.reshape(1, -1))[0] <= tol:
        if tol > opts.feas_tol:
            r.__dict__["feas_tol"] = tol  # a member up to this (reported as used)
        return r
    y = _polish(K, y, opts, project_one)
    W = opts.W
    status = r.status
    if np.all(np.isfinite(y)):
        dv = y - p
        d = float(math.sqrt(max(float(dv @ (dv if W is None else W @ dv)), 0.0)))
    else:
        d = math.inf
        if status is Status.OPTIMAL:  # its point was lost: no certificate (a limit stays one)
            status = Status.UNKNOWN
    lb = min(r.lower_bound, d)
    if status is Status.OPTIMAL and not opts.gap_ok(lb, d) and not (
            d - lb <= 8.0 * rounding_floor(np.concatenate([p, y]))):
        status = Status.UNKNOWN
    gap = d - lb if math.isfinite(d) else math.inf
    msg = r.message if status is r.status else status_message(status, math.isfinite(d))
    return dataclasses.replace(r, x=y, distance=d, lower_bound=lb, gap=gap, status=status,
                               message=msg)


# -- localisation: the set restricted to a ball around the point ------------------------------

ALL = "all"
NONE = "none"
"""Markers of :func:`localise`: the ball lies in the set, or misses it."""

LOCAL_TIME = 5.0
"""Seconds the fine solve of :func:`project_localised` may take (at least; or 20 times the
coarse solve), within the caller's time limit, besides :data:`LOCAL_NODES`: the coarse answer
stands when it ends. It was 1 s: on a loaded machine (load 8 on 2 cores) a cold first call ran
past that and kept the coarse ``feas_tol``, so the answer depended on the load."""


def _classify(leaf, x: np.ndarray, R: float):
    """Return :data:`ALL` if the ball ``B(x, R)`` lies in the leaf, :data:`NONE` if it misses it.

    ``None`` when neither is proved (or the leaf is of another kind). Each test holds with a
    margin of several times the rounding of its terms, so a verdict is never a rounding's.
    """
    from .sets.ball import Ball
    from .sets.box import Box
    from .sets.ellipsoid import Ellipsoid
    from .sets.halfspace import Halfspace
    from .sets.polytope import Polytope

    t = type(leaf)
    n = x.size
    ax = np.abs(x)
    if t is Box:
        lo, hi = leaf.lo, leaf.hi
        with np.errstate(invalid="ignore"):
            a = x - lo
            b = hi - x
            sa = 8.0 * _EPS * (ax + np.where(np.isfinite(lo), np.abs(lo), 0.0))
            sb = 8.0 * _EPS * (ax + np.where(np.isfinite(hi), np.abs(hi), 0.0))
        Rm = R * (1.0 + 8.0 * _EPS)
        if np.all(a >= Rm + sa) and np.all(b >= Rm + sb):
            return ALL
        g = np.maximum(np.maximum(-a - sa, -b - sb), 0.0)
        if float(np.linalg.norm(g)) * (1.0 - 8.0 * _EPS * n) > Rm:
            return NONE
        return None
    if t is Ball:
        d = float(np.linalg.norm(x - leaf.center))
        sl = 8.0 * _EPS * (math.sqrt(n) * float(np.maximum(ax, np.abs(leaf.center)).max())
                           + d + leaf.radius) * n
        if d + R * (1.0 + 8.0 * _EPS) <= leaf.radius - sl:
            return ALL
        if d - leaf.radius > R * (1.0 + 8.0 * _EPS) + sl:
            return NONE
        return None
    if t is Halfspace or t is Polytope:
        A = leaf.a[None] if t is Halfspace else leaf.A
        b = np.atleast_1d(leaf.b)
        v = A @ x
        na = np.linalg.norm(A, axis=1) * (1.0 + 8.0 * _EPS * n)
        sl = 8.0 * _EPS * n * (np.abs(A) @ ax + np.abs(b))
        if np.all(v + R * na <= b - sl):
            return ALL
        if np.any(v - R * na > b + sl):
            return NONE
        return None
    if t is Ellipsoid:
        from .sets.quadratic import centred_form_accurate

        f = centred_form_accurate(x, leaf.center, leaf.shape)  # ‖x - c‖²_P - 1
        if not math.isfinite(f):
            return None
        r = math.sqrt(max(1.0 + f, 0.0)) * (1.0 + 4.0 * _EPS)
        r_lo = math.sqrt(max(1.0 + f, 0.0)) * (1.0 - 4.0 * _EPS)
        w_top = leaf.__dict__.get("_w_top")
        if w_top is None:
            w_top = leaf.__dict__["_w_top"] = float(np.linalg.eigvalsh(leaf.shape)[-1]) * (
                1.0 + 8.0 * n * _EPS)
        sq = math.sqrt(w_top)
        # ‖y - c‖_P <= ‖x - c‖_P + √λmax‖y - x‖, and the distance from x to the leaf is at least
        # (‖x - c‖_P - 1)/√λmax (a cylinder too)
        if r + R * sq * (1.0 + 8.0 * _EPS) <= 1.0 - 8.0 * _EPS:
            return ALL
        if (r_lo - 1.0 - 8.0 * _EPS) / sq * (1.0 - 8.0 * _EPS) > R:
            return NONE
        return None
    return None


def localise(K, x: np.ndarray, R: float):
    """Return ``K`` restricted to the ball ``B(x, R)``: a set that agrees with ``K`` on the ball.

    Leaves that contain the ball or miss it (proved by :func:`_classify`) are replaced by the
    whole space or the empty set and folded away (``A ∩ everything = A``, ``A ∪ nothing = A``,
    a complement swaps them). Returns :data:`ALL` (the ball lies in ``K``), :data:`NONE` (it
    misses ``K``), ``K`` itself when nothing was dropped, or the smaller set.
    """
    from .sets.algebra import Complement, Intersection, Union
    from .sets.base import ConvexSet
    from .sets.walk import fold

    changed = [False]

    def leaf(c):
        inner = c if isinstance(c, ConvexSet) else c.set
        v = _classify(inner, x, R)
        if v is None:
            return c
        changed[0] = True
        if isinstance(c, Complement):
            return NONE if v == ALL else ALL
        return v

    def node(c, kids):
        if isinstance(c, Union):
            if any(k is ALL for k in kids):
                return ALL
            kids = [k for k in kids if k is not NONE]
            if not kids:
                return NONE
        else:
            if any(k is NONE for k in kids):
                return NONE
            kids = [k for k in kids if k is not ALL]
            if not kids:
                return ALL
        if len(kids) == 1:
            return kids[0]
        return (Union if isinstance(c, Union) else Intersection)(*kids)

    out = fold(K, leaf, node)
    return out if changed[0] else K


LOCAL_SPAN = 2.0 ** 10
""":func:`project_localised` solves the localised set in a frame of its own ball
(:func:`_local_frame`) when its scale is more than this many times the ball's radius: a huge
curved leaf (a workspace of 1e9 whose rim runs through the holes near the point) left the
localised set at the workspace's size, where the fine tolerance is ``2^-42`` of it and the search
failed after its full time (1–15 s) and kept the coarse answer."""

LOCAL_NODES = 2000
"""Nodes the fine solve of :func:`project_localised` may take (within the caller's limit): such
a solve takes 1–20 nodes (leaf9's sweeps, the rim cases), so it is bounded by nodes first."""

FLAT = 0.5
"""A curved leaf is rewritten as a quadratic of the ball's frame (:func:`_local_quadratic`) when
its gradient varies by less than this fraction over the ball (nearly a half-space there)."""


def _local_quadratic(leaf, o: np.ndarray, s: float, rho: float):
    """Return ``(Quadratic, shift)``: a huge ball or ellipsoid in the frame ``y = o + s·u``.

    ``f(y) = (y - c)ᵀP(y - c) - 1`` (a ball: ``‖y - c‖² - r²``) is ``f(o + su) = s²uᵀPu +
    2s(o - c)ᵀPu + f(o)``, with ``f(o)`` evaluated nearly exactly
    (:func:`~proxreg.sets.quadratic.centred_form_accurate`): the frame's coefficients are
    then small numbers computed without cancellation, where the leaf mapped as an ellipsoid
    keeps a centre ``1e9`` sizes away and a constant ``c'ᵀP'c' - 1`` that cancels to its last
    digits. Divided by the power of two nearest ``‖2sP(o - c)‖``. ``shift`` bounds (in the
    user's units) how far the rounding of those coefficients moves the leaf's boundary inside
    the ball ``‖u‖ <= rho``: their error over the ball divided by the least gradient there.
    ``None`` when the leaf is not nearly flat on the ball (:data:`FLAT`) or a number overflows.
    """
    from .sets.ball import Ball
    from .sets.quadratic import Quadratic

    n = o.size
    if type(leaf) is Ball:
        r = float(leaf.radius)
        if not r > 0:
            return None
        P, c = None, leaf.center
    else:
        P, c = leaf.shape, leaf.center
    dh, dl = _two_diff(o, c)  # o - c = dh + dl exactly
    with np.errstate(all="ignore"):
        if P is None:
            sq, sqe = _two_prod(dh, dh)
            rr, rre = _two_prod(r, np.array([r]))
            terms = np.concatenate([sq, sqe, 2.0 * dh * dl, dl * dl, -rr, -rre])
            fo = math.fsum(terms.tolist()) if np.all(np.isfinite(terms)) else math.nan
            Pd = dh
            Pn = 1.0
            absPd = np.abs(dh)
            Q = np.eye(n) * (s * s)
        else:
            from .sets.quadratic import centred_form_accurate

            fo = centred_form_accurate(o, c, P)
            Pd = P @ dh
            Pn = float(np.linalg.eigvalsh(P)[-1])
            absPd = np.abs(P) @ np.abs(dh)
            Q = P * (s * s)
        q = 2.0 * s * Pd
        nq = float(np.linalg.norm(q))
    if not (math.isfinite(fo) and math.isfinite(nq) and nq > 0 and math.isfinite(Pn)):
        return None
    # the gradient 2Q'u + q over the ball: at least ‖q‖ - 2‖Q‖ρ
    curv = 2.0 * s * s * Pn * rho
    if not curv <= FLAT * nq:
        return None
    m = 2.0 ** round(math.log2(nq))
    # the rounding of q (of o - c, the product, its scaling by 2s: exact) and of f(o)
    dq = 2.0 * s * ((n + 2) * _EPS * absPd + (0.0 if P is None else
                                              (np.abs(P) @ np.abs(dl))))
    err = float(np.linalg.norm(dq)) * rho + 4.0 * _EPS * abs(fo) + 1e-300
    grad_lo = nq - curv - float(np.linalg.norm(dq))
    if not grad_lo > 0:
        return None
    shift = s * err / grad_lo * (1.0 + 1e-6)
    try:
        leafq = Quadratic(Q / m, q / m, fo / m)
    except (ValueError, ArithmeticError):
        return None
    return leafq, shift


def _huge_curved(K, size: float) -> bool:
    """Whether ``K`` has a huge curved leaf that its own frame leaves to the general engine.

    An :class:`~proxreg.Ellipsoid` larger than ``size``, or a :class:`~proxreg.Ball` larger
    than that in a set with other curved leaves. A set of balls, boxes and polyhedra only keeps
    its own frame when localised (the active-set engine and the closed forms resolve it at any
    size: a huge ball's rim through round holes is answered in a millisecond there).
    """
    from .sets.ball import Ball
    from .sets.ellipsoid import Ellipsoid

    leaves = _leaves(K, [])
    flat = all(type(leaf).__name__ in _FLAT for leaf in leaves)
    for leaf in leaves:
        t = type(leaf)
        if t is Ellipsoid or (t is Ball and not flat):
            sz = _leaf_extent(leaf)[1]
            if sz is not None and sz > size:
                return True
    return False


def _local_frame(KR, p: np.ndarray, Re: float):
    """Return ``(Frame, shift)``: ``KR`` in the frame of the ball ``B(p, Re)``, or ``None``.

    ``y = p + s·u`` with ``s`` the power of two at or above ``Re`` (exact scaling). Each leaf
    mapped as by :func:`frame_of` (:func:`_map_leaf`), except a huge ball or ellipsoid nearly
    flat on the ball, rewritten as a quadratic of the frame (:func:`_local_quadratic`), and a
    box, whose faces beyond ``2s`` are moved to ``2s`` (the leaf changes only outside the ball's
    box, where ``KR`` need not agree with ``K``: in either polarity). The frame's set gets no
    frame of its own (it is at its size already). ``shift`` bounds how far the rewritten
    leaves' rounding moves their boundaries (a lower bound of the frame's set, less ``shift``,
    is one for ``KR`` on the ball).
    """
    from .sets.algebra import Complement, Intersection, Union
    from .sets.ball import Ball
    from .sets.base import ConvexSet
    from .sets.box import Box
    from .sets.ellipsoid import Ellipsoid
    from .sets.walk import fold

    s = 2.0 ** math.ceil(math.log2(Re)) if Re > 0 and math.isfinite(Re) else 0.0
    if not 2.0 ** -1000 <= s <= 2.0 ** 1000:
        return None
    o = np.array(p, dtype=float)
    rho = Re / s
    shift = [0.0]

    def one(leaf):
        t = type(leaf)
        if t is Ellipsoid or t is Ball:
            size = _leaf_extent(leaf)[1]
            if size is not None and size > LOCAL_SPAN * s:
                out = _local_quadratic(leaf, o, s, rho)
                if out is not None:
                    shift[0] += out[1]
                    return out[0]
        if t is Box:
            lo = np.maximum(leaf.lo, o - 2.0 * s)
            hi = np.minimum(leaf.hi, o + 2.0 * s)
            if np.all(lo <= hi):
                leaf = Box(lo, hi)
        return _map_leaf(leaf, o, s)

    def leaf(c):
        if isinstance(c, ConvexSet):
            return one(c)
        if isinstance(c, Complement):
            inner = one(c.set)
            return None if inner is None else Complement(inner)
        return None

    def node(c, kids):
        if any(k is None for k in kids):
            return None
        return (Union if isinstance(c, Union) else Intersection)(*kids)

    try:
        Kf = fold(KR, leaf, node)
    except (ArithmeticError, ValueError):
        return None
    if Kf is None:
        return None
    Kf.__dict__["_frame_cache"] = None  # at its own size already
    return Frame(o, s, Kf), shift[0]


def local_coarse(K):
    """``(feas_tol, abs_gap)`` below which a projection onto ``K`` is localised, or ``None``.

    ``1e-9·s`` (the defaults of its largest leaf) for a set with curved leaves and a leaf below
    :data:`COARSE` of that (:func:`default_tolerances` resolves such a set to its smallest leaf
    through :func:`project_localised`); ``None`` for any other set. Cached on the set.
    """
    d = K.__dict__
    v = d.get("_local_coarse_v", False)
    if v is False:
        from .engine.options import DEFAULTS

        s = scale_of(K)  # (measures the leaves: _extent_small, _extent_flat)
        small = d.get("_extent_small")
        v = None
        if (small is not None and not d.get("_extent_flat", False)
                and small < COARSE * DEFAULTS["feas_tol"] * s):
            v = (DEFAULTS["feas_tol"] * s, DEFAULTS["abs_gap"] * s)
        d["_local_coarse_v"] = v
    return v


def euclidean_radius(R: float, W) -> float | None:
    """Return the radius of a Euclidean ball holding the ball of radius ``R`` in the metric ``W``.

    ``‖y - x‖_W <= R`` implies ``‖y - x‖ <= R/√λmin(W)`` (``λmin`` rounded down); ``R`` itself
    without a metric, ``None`` when ``W`` is not positive definite.
    """
    if W is None:
        return R
    wl = float(np.linalg.eigvalsh(W)[0]) * (1.0 - 1e-12)
    if not wl > 0:
        return None
    return R / math.sqrt(wl)


def project_localised(K, p: np.ndarray, opts, project_one, piece_of):
    """Project ``p`` onto ``K`` (curved leaves, a tiny one) at tolerances finer than ``1e-9·s``.

    The general engine's QPs work to a relative accuracy of their problem's size (a set of size
    ``s`` with a 1e-3 hole in a 1e6 box: at ``2^-42·s`` its node boxes and rows are below what
    they resolve, and a search ends at ``min_box`` or ``UNKNOWN``). So the set is solved first
    at ``1e-9·s``; its answer, ``d₀`` away, bounds the radius ``R = d₀(1 + 1e-6) + 4t₀`` of a
    ball around the point, and the set restricted to that ball (:func:`localise`: the
    workspace's faces, holes far away dropped) is solved at the requested tolerances, in its own
    frame, at its own size. Its answer is ``K``'s when it lies inside the ball: ``K`` and the
    localised set agree on the ball, so its point (checked against ``K`` itself) is a member of
    ``K``, and its lower bound, below ``R``, bounds ``K``'s distance too
    (``dist(x, K) >= min(dist(x, K_R), R)``). Otherwise the first answer is returned, with its
    coarser ``feas_tol`` (so it is when the fine solve ends at its time limit,
    :data:`LOCAL_TIME`: a set with nothing to drop is tried whole).

    ``project_one(K, p, opts)`` projects without localising; ``piece_of(K, y, opts)`` is the
    ``(piece, label)`` of ``K``'s normal form holding ``y``.
    """
    import dataclasses

    from .result import Status

    t0 = time.perf_counter()
    ft_c, ag_c = local_coarse(K)
    coarse = dataclasses.replace(opts, feas_tol=max(opts.feas_tol, ft_c),
                                 abs_gap=max(opts.abs_gap, ag_c))
    r0 = project_one(K, p, coarse)
    r0.__dict__["feas_tol"] = max(r0.__dict__.get("feas_tol", 0.0), coarse.feas_tol)
    t_coarse = time.perf_counter() - t0
    if not math.isfinite(r0.distance):
        return r0
    # a member of K within the coarse tolerance of the coarse answer: within R, up to a margin
    # (the verdict does not depend on it: an answer beyond R is not taken)
    R = r0.distance * (1.0 + 1e-6) + 4.0 * coarse.feas_tol
    Re = euclidean_radius(R, opts.W)
    if Re is None:
        return r0
    KR = localise(K, p, Re)
    if KR is ALL:  # the ball lies in K: p is a member, exactly
        if r0.distance == 0 and r0.status is Status.OPTIMAL:
            r0.__dict__["feas_tol"] = opts.feas_tol
        return r0
    if KR is NONE:
        return r0
    limit = opts.time_limit
    from .engine import search  # noqa: F401  (imported before its time counts: ~0.7 s cold)

    # a solve that usually takes a few dozen nodes: bounded by nodes, with a wall limit that
    # leaves room for a cold first call on a loaded machine (at 1 s such calls lost their answer)
    local_limit = max(LOCAL_TIME, 20.0 * t_coarse)
    if limit is not None:
        local_limit = min(local_limit, max(limit - t_coarse, 0.0))
        if local_limit <= 0:
            return r0
    lopts = dataclasses.replace(opts, time_limit=local_limit,
                                max_nodes=min(opts.max_nodes, LOCAL_NODES))
    local = None
    if scale_of(KR) > LOCAL_SPAN * Re and _huge_curved(KR, LOCAL_SPAN * Re):
        local = _local_frame(KR, p, Re)  # a huge curved leaf's rim in the ball: its frame
    if local is not None:
        sf = local[0].s

        def in_frame(Kf, u, fopts):  # its reported feas_tol in the user's units
            r = project_one(Kf, u, fopts)
            ft = r.__dict__.get("feas_tol", math.nan)
            if math.isfinite(ft):
                r.__dict__["feas_tol"] = ft * sf
            return r

        r1 = project_in_frame(local[0], KR, p, lopts, in_frame)
        if local[1] > 0 and math.isfinite(r1.lower_bound):
            lb1 = max(r1.lower_bound - local[1], 0.0)
            r1 = dataclasses.replace(r1, lower_bound=lb1, gap=r1.distance - lb1)
            if not opts.gap_ok(lb1, r1.distance):
                return r0
        rd = r1.__dict__  # the tolerances it was certified with, as _project_plain reports
        if not rd.get("feas_tol", math.nan) > opts.feas_tol:
            rd["feas_tol"] = opts.feas_tol
        rd["abs_gap"] = opts.abs_gap
    else:
        r1 = project_one(KR, p, lopts)
    y = r1.x
    if not (r1.status is Status.OPTIMAL and np.all(np.isfinite(y))
            and r1.distance <= R * (1.0 - 1e-9) and r1.lower_bound <= r1.distance):
        return r0
    tol = membership_tol(K, y, opts.feas_tol)
    if K._violation(y.reshape(1, -1))[0] > tol:
        return r0
    k, label = piece_of(K, y, opts)
    out = dataclasses.replace(r1, piece=k, piece_label=label, nodes=r0.nodes + r1.nodes,
                              qp_solves=r0.qp_solves + r1.qp_solves,
                              solve_time=time.perf_counter() - t0)
    out.__dict__["feas_tol"] = max(r1.__dict__.get("feas_tol", opts.feas_tol), tol)
    return out
