"""The root-ending fast path agrees with an independent reference.

A point already in the set ends a projection at the root: the set's compiled violation
(:mod:`proxreg.sets.membership`) decides it, the stacked union-of-boxes formula and the piece
blocks name the piece. Here each is checked against references written from the definitions
in this file (per point, per leaf, in plain Python floats with ``math.fsum``), on random trees
of every leaf kind and on points placed within a few ``feas_tol`` of a boundary, where a wrong
formula or a wrong tolerance flips the answer.
"""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from oracle import seed_experiment_set

import proxreg as pr
from proxreg.engine.messages import INSIDE
from proxreg.errors import DimensionError, InvalidPointError, OptionError
from proxreg.sets.algebra import Complement, Intersection, Union
from proxreg.sets.membership import plan_of
from proxreg.sets.walk import fold

TOL = 1e-9  # proxreg's default feas_tol


# -- the reference: each leaf's violation from its definition, one point at a time ----------
def _dot(u, v):
    return math.fsum(float(a) * float(b) for a, b in zip(u, v, strict=True))


def ref_leaf(s, y) -> float:
    if isinstance(s, pr.Box):
        return max(max(float(lo) - float(t), float(t) - float(hi))
                   for lo, hi, t in zip(s.lo, s.hi, y, strict=True))
    if isinstance(s, pr.Halfspace):
        return (_dot(s.a, y) - s.b) / math.sqrt(_dot(s.a, s.a))
    if isinstance(s, pr.Polytope):
        return max((_dot(row, y) - bi) / math.sqrt(_dot(row, row)) for row, bi in zip(s.A, s.b,
                                                                                    strict=True))
    if isinstance(s, pr.Ball):
        d = [float(t) - float(c) for t, c in zip(y, s.center, strict=True)]
        return math.sqrt(_dot(d, d)) - s.radius
    if isinstance(s, pr.Ellipsoid):
        # the shorter of the radial and the gradient move onto the boundary (Ellipsoid._violation)
        d = [float(t) - float(c) for t, c in zip(y, s.center, strict=True)]
        Pd = [_dot(row, d) for row in s.shape]
        f = _dot(d, Pd) - 1.0
        if f == 0:
            return 0.0
        w = np.linalg.eigvalsh(s.shape)
        r = math.sqrt(max(f + 1.0, 0.0))
        if r == 0:
            return math.copysign(abs(f) / math.sqrt(float(w[w > 1e-12 * w.max()].min())), f)
        best = math.sqrt(_dot(d, d)) * abs(f) / (r * (r + 1.0))
        gn2 = _dot(Pd, Pd)
        if gn2 > 0:
            disc = gn2 * (gn2 - float(w.max()) * f)
            if f < 0:
                best = min(best, -f / (2.0 * math.sqrt(gn2)))
            elif disc >= 0:
                best = min(best, f * math.sqrt(gn2) / (gn2 + math.sqrt(disc)))
        return math.copysign(best, f)
    if isinstance(s, pr.Quadratic):
        Qy = [_dot(row, y) for row in s.Q]
        f = _dot(y, Qy) + _dot(s.q, y) + s.c
        g = [2.0 * a + b for a, b in zip(Qy, s.q, strict=True)]
        gn = math.sqrt(_dot(g, g))
        if f == 0:
            return 0.0
        return f / gn if gn > 0 else math.copysign(math.inf, f)
    if isinstance(s, Complement):
        return -ref_leaf(s.set, y)
    if isinstance(s, Union):
        return min(ref_leaf(c, y) for c in s.sets)
    if isinstance(s, Intersection):
        return max(ref_leaf(c, y) for c in s.sets)
    raise TypeError(type(s).__name__)


# -- random trees of every leaf kind ---------------------------------------------------------
def random_leaf(rng, n):
    kind = int(rng.integers(7))
    c = rng.uniform(-1, 1, n)
    if kind == 0:
        w = rng.uniform(0.2, 1.5, n)
        return pr.Box(c - w, c + w)
    if kind == 1:
        return pr.Ball(c, float(rng.uniform(0.3, 1.5)))
    if kind == 2:
        return pr.Halfspace(rng.standard_normal(n), float(rng.uniform(-0.5, 0.5)))
    if kind == 3:
        return pr.Polytope(rng.standard_normal((n + 2, n)), rng.uniform(0.5, 1.5, n + 2))
    if kind == 4:
        V, _ = np.linalg.qr(rng.standard_normal((n, n)))
        return pr.Ellipsoid(c, (V * rng.uniform(0.5, 3.0, n)) @ V.T)
    if kind == 5:  # a cylinder (diagonal, singular Q, no linear term)
        d = rng.uniform(0.5, 2.0, n)
        d[int(rng.integers(n))] = 0.0
        return pr.Quadratic(np.diag(d), c=-float(rng.uniform(0.3, 1.5)))
    M = rng.standard_normal((n, n))  # a general quadratic with a linear term
    return pr.Quadratic(M @ M.T + 0.1 * np.eye(n), rng.standard_normal(n), -1.0)


def random_tree(rng, n, leaves):
    items = [random_leaf(rng, n) for _ in range(leaves)]
    items = [pr.Complement(s) if rng.random() < 0.35 else s for s in items]
    while len(items) > 1:
        k = int(rng.integers(2, min(4, len(items)) + 1))
        group, items = items[:k], items[k:]
        node = (pr.Union if rng.random() < 0.5 else pr.Intersection)(*group)
        items.insert(int(rng.integers(len(items) + 1)), node)
    return items[0]


def leaves_of(K):
    if isinstance(K, Union | Intersection):
        return [leaf for c in K.sets for leaf in leaves_of(c)]
    return [K.set if isinstance(K, Complement) else K]


def boundary_point(rng, leaf, n):
    """A point on the boundary of ``leaf`` (by bisection on the segment from inside out)."""
    inner = {pr.Ball: lambda s: s.center, pr.Ellipsoid: lambda s: s.center,
             pr.Box: lambda s: 0.5 * (s.lo + s.hi)}.get(type(leaf))
    if isinstance(leaf, pr.Halfspace):
        return leaf.a * (leaf.b / float(leaf.a @ leaf.a)) + _tangent(rng, leaf.a)
    if inner is None:  # polytopes and quadratics: start from a member if one is near
        a = rng.uniform(-1, 1, n)
        for _ in range(200):
            if leaf.contains(a, tol=0.0):
                break
            a = 0.5 * a
        else:
            return rng.uniform(-1, 1, n)
    else:
        a = inner(leaf)
    u = rng.standard_normal(n)
    b = a + 10.0 * u / np.linalg.norm(u)
    for _ in range(80):
        m = 0.5 * (a + b)
        a, b = (m, b) if ref_leaf(leaf, m) <= 0 else (a, m)
    return 0.5 * (a + b)


def _tangent(rng, a):
    t = rng.standard_normal(a.size)
    return t - a * (t @ a) / (a @ a)


@st.composite
def tree_and_points(draw):
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(1, 6))
    leaves = draw(st.integers(1, 7))
    rng = np.random.default_rng(seed)
    K = random_tree(rng, n, leaves)
    pts = [rng.uniform(-2, 2, n) for _ in range(4)]
    for leaf in leaves_of(K)[:4]:  # near a boundary: within a few feas_tol either side
        y = boundary_point(rng, leaf, n)
        u = rng.standard_normal(n)
        for t in (-3.0, -0.5, 0.5, 0.99, 1.01, 3.0):
            pts.append(y + t * TOL * u / np.linalg.norm(u))
    return K, np.array(pts)


def _band(y, ref) -> float:
    """The rounding the two evaluations may differ by (data and coordinates are O(1) here)."""
    return 1e-12 * (1.0 + abs(ref)) * (1.0 + float(np.abs(y).max()))


@given(tree_and_points())
def test_compiled_violation_matches_the_definition(case):
    K, X = case
    V = K.violation(X)
    for y, v in zip(X, V, strict=True):
        ref = ref_leaf(K, y)
        one = K.violation(y)[0]
        # one row = that row of many (to the bit but for the rounding of a matrix product,
        # whose kernel depends on the number of rows)
        assert one == v or (math.isnan(one) and math.isnan(v)) or abs(one - v) <= 1e-14 * (
            1.0 + abs(v)) * (1.0 + float(np.abs(y).max()))
        if math.isinf(ref):
            assert v == ref
            continue
        band = _band(y, ref)
        assert abs(v - ref) <= band, (v, ref)
        if abs(ref - TOL) > band:  # away from the rounding: membership is exact
            assert bool(K.contains(y, tol=TOL)) == (ref <= TOL)  # a tolerance passed: absolute
        tol = TOL * pr.scale_of(K)  # the default: 1e-9 of the set's scale
        if abs(ref - tol) > band:
            assert bool(K.contains(y)) == (ref <= tol)


@given(tree_and_points())
def test_inside_points_end_at_the_root_with_the_reference_fields(case):
    K, X = case
    tol = TOL * pr.scale_of(K)  # the default feas_tol: 1e-9 of the set's scale
    for y in X:
        ref = ref_leaf(K, y)
        if ref > tol - _band(y, ref):
            continue  # outside (or in the rounding band): a search, tested elsewhere
        r = pr.project(K, y)
        assert r.feas_tol == tol
        assert r.status is pr.Status.OPTIMAL and r.distance == 0.0 and r.lower_bound == 0.0
        assert r.gap == 0.0 and r.nodes == 0 and r.qp_solves == 0
        assert r.backend == "closed-form" and r.message == INSIDE
        assert np.array_equal(r.x, y) and r.x is not y
        # the piece: the first normal-form piece holding y (when the normal form is built)
        if r.piece >= 0:
            P = y.reshape(1, -1)
            first = next(k for k, pc in enumerate(K.pieces) if pc.violation(P)[0] <= tol)
            assert r.piece == first and r.piece_label == K.pieces[first].label


def test_batch_rows_equal_single_rows_to_the_bit():
    """Boxes, balls and quadratics are stacked with the leaves' own elementwise arithmetic."""
    rng = np.random.default_rng(3)
    n = 5
    K = pr.Union(*[pr.Box(c - 0.4, c + 0.4) for c in rng.uniform(-1, 1, (6, n))])
    K = (K - pr.Ball(np.zeros(n), 0.5)) | pr.Intersection(
        pr.Ball(rng.uniform(-1, 1, n), 0.8), pr.Quadratic(np.diag([1.0] * (n - 1) + [0.0]),
                                                         c=-1.0),
        pr.Complement(pr.Quadratic(np.eye(n) * 2.0, rng.standard_normal(n), -0.5)))
    X = rng.uniform(-1.5, 1.5, (300, n))
    V = K.violation(X)
    assert np.array_equal(V, np.array([K.violation(x)[0] for x in X]))
    for leaf in leaves_of(K):  # and every leaf alone gives the numbers the tree uses
        assert np.array_equal(leaf.violation(X), np.array([leaf.violation(x)[0] for x in X]))


def test_nan_propagates_like_numpy_max_and_min():
    n = 2
    q = pr.Quadratic(np.eye(n), c=-1.0)
    K = pr.Union(pr.Box(-np.ones(n), np.ones(n)), q)
    y = np.array([[1e160, 1e160]])  # f and ∇f overflow: inf/inf is NaN (unchecked entry point)
    with np.errstate(over="ignore", invalid="ignore"):
        assert math.isnan(q._violation(y)[0])
        assert math.isnan(K._violation(y)[0])
        assert math.isnan(K._violation(np.vstack([y, y]))[0])
        assert math.isnan(K._violation1(y))


def test_deep_trees_evaluate_without_recursion():
    rng = np.random.default_rng(0)
    K = pr.Box(-np.ones(3), np.ones(3))
    for i in range(3000):
        K = K - pr.Ball(rng.uniform(-1, 1, 3), 0.01) if i % 2 else (K - pr.Ball(
            rng.uniform(-1, 1, 3), 0.01)) | pr.Ball(rng.uniform(5, 6, 3), 0.1)
    X = rng.uniform(-1.2, 1.2, (20, 3))
    V = K.violation(X)
    for y, v in zip(X, V, strict=True):
        assert v == K.violation(y)[0]
        ref = fold(K, lambda s, y=y: ref_leaf(s, y),  # proxreg's iterative walk, our leaves
                   lambda s, vals: min(vals) if isinstance(s, Union) else max(vals))
        assert abs(v - ref) <= _band(y, ref)
    assert plan_of(K).n_leaves == 1 + 3000 + 1500


# -- the stacked union of boxes --------------------------------------------------------------
def _old_stacked_boxes(K, p):
    """The previous formula: clip onto every box, the first nearest."""
    a = np.array([b.lo for b in K.sets])
    b = np.array([b.hi for b in K.sets])
    D = np.clip(p, a, b) - p
    d = np.sqrt(np.sum(D * D, axis=1))
    i = int(np.argmin(d))
    return i, float(d[i]), (p + D[i] if d[i] > 0 else p.copy())


@pytest.mark.parametrize("seed", range(4))
def test_union_of_boxes_matches_the_clip_formula(seed):
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(1, 30)), int(rng.integers(3, 60))
    lo = rng.uniform(-1, 1, (m, n))
    K = pr.Union(*[pr.Box(a, a + rng.uniform(0.05, 1.0, n)) for a in lo])
    pts = [rng.uniform(-1.5, 1.5, n) for _ in range(30)]
    pts += [0.5 * (s.lo + s.hi) for s in K.sets[:5]]
    pts += [s.hi + 1e-10 for s in K.sets[:3]] + [s.lo for s in K.sets[:3]]
    for p in pts:
        r = pr.project(K, p)
        i, d, y = _old_stacked_boxes(K, p)
        assert (r.piece, r.distance) == (i, d) and np.array_equal(r.x, y)
        assert r.message == (INSIDE if d == 0 else r.message) and r.status is pr.Status.OPTIMAL


def test_union_of_boxes_with_tiny_bounds_keeps_the_first_zero_distance():
    # box 0 misses p by 1e-170 (its distance underflows to 0), box 1 holds p: piece 0, as before
    K = pr.Union(pr.Box([1e-170, -1.0], [1.0, 1.0]), pr.Box([-1.0, -1.0], [1.0, 1.0]),
                 pr.Box([5.0, 5.0], [6.0, 6.0]))
    p = np.array([0.0, 0.0])
    r = pr.project(K, p)
    i, d, _ = _old_stacked_boxes(K, p)
    assert (r.piece, r.distance) == (i, d) == (0, 0.0)


# -- the piece of an inside point -----------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_first_piece_of_halfspace_pieces_near_the_tolerance(seed):
    rng = np.random.default_rng(seed)
    n, m = 8, 12
    A = rng.standard_normal((m, n)) * rng.uniform(0.01, 100, (m, 1))
    K = pr.Complement(pr.Polytope(A, rng.uniform(0.5, 2, m)))
    for _ in range(40):
        j = int(rng.integers(m))
        a, b = -A[j], -K.set.b[j]  # piece j is {a·y <= b}
        y = a * (b / (a @ a)) + _tangent(rng, a) * rng.uniform(0, 3)
        y = y + a / np.linalg.norm(a) * TOL * rng.choice([-1.0, 0.999999, 1.0, 1.000001, 2.0])
        r = pr.project(K, y)
        P = y.reshape(1, -1)
        ks = [k for k, pc in enumerate(K.pieces) if pc.violation(P)[0] <= TOL]
        if K._violation(P)[0] <= TOL:
            assert r.distance == 0.0 and r.piece == (ks[0] if ks else -1)


def test_exact_result_is_the_constructors_result():
    x = np.array([1.0, 2.0])
    a = pr.ProjectionResult._exact(x, 0.5, 3, "K[1]", 1e-6, x, "m")
    b = pr.ProjectionResult(x=x, distance=0.5, lower_bound=0.5, gap=0.0,
                            status=pr.Status.OPTIMAL, piece=3, piece_label="K[1]",
                            backend="closed-form", solve_time=1e-6, point=x, message="m")
    for f in dataclasses.fields(pr.ProjectionResult):
        assert getattr(a, f.name) is getattr(b, f.name) or getattr(a, f.name) == getattr(
            b, f.name), f.name
    assert dataclasses.replace(a, gap=1.0).gap == 1.0 and repr(a) == repr(b)
    with pytest.raises(dataclasses.FrozenInstanceError):
        a.distance = 1.0


# -- input checks on the fast paths ---------------------------------------------------------
@pytest.mark.parametrize(("x", "err", "text"), [
    ([0.1, 1j], InvalidPointError, "must be real"),
    (np.array([0.1, 1j]), InvalidPointError, "must be real"),
    ([0.1, float("nan")], InvalidPointError, "must be finite"),
    (np.array([0.1, np.inf]), InvalidPointError, "must be finite"),
    ([0.1, 1e101], InvalidPointError, "magnitude above"),
    (np.array([0.1, -1e300]), InvalidPointError, "magnitude above"),
    ([0.1, 0.2, 0.3], DimensionError, "must have shape (2,)"),
    (np.zeros(3), DimensionError, "must have shape (2,)"),
    (["a", "b"], InvalidPointError, "array of numbers"),
    ([[0.1], [0.2]], DimensionError, "must have shape (2,)"),
    ([10**400, 0], InvalidPointError, "array of numbers"),
])
def test_bad_points_get_the_typed_error(x, err, text):
    K = pr.Box(-np.ones(2), np.ones(2)) - pr.Ball(np.zeros(2), 0.5)
    with pytest.raises(err) as info:
        pr.project(K, x)
    assert text in str(info.value)


def test_plain_lists_and_integer_arrays_are_points():
    K = seed_experiment_set(4, 1.0)
    ref = pr.project(K, np.array([0.0, 0.0, 0.0, 2.0]))
    for x in ([0, 0, 0, 2], (0.0, 0.0, 0.0, 2.0), np.array([0, 0, 0, 2]),
              np.array([0, 0, 0, 2], dtype=np.float32), [True, False, False, 2]):
        r = pr.project(K, x)
        assert r.distance == ref.distance == 0.0 and r.x.dtype == np.float64
        assert np.array_equal(r.x, [float(v) for v in np.asarray(x, dtype=float)])


def test_validated_metrics_are_remembered_by_content_not_by_object():
    K = pr.Box(-np.ones(2), np.ones(2)) - pr.Ball(np.zeros(2), 0.5)
    W = np.diag([1.0, 2.0])
    x = np.array([0.8, 0.8])
    assert pr.project(K, x, metric=W).distance == 0.0
    W[0, 1] = W[1, 0] = 5.0  # the same array, now indefinite: validated again, refused
    with pytest.raises(OptionError, match="positive definite"):
        pr.project(K, x, metric=W)
    with pytest.raises(OptionError, match="positive definite"):  # and refused every time
        pr.project(K, x, metric=W)
    W[0, 1] = W[1, 0] = 0.0
    a = pr.project(K, np.array([0.1, 0.0]), metric=W)
    b = pr.project(K, np.array([0.1, 0.0]), metric=W.tolist())  # a list: validated each time
    assert a.distance == b.distance and a.status is b.status
    with pytest.raises(OptionError, match="feas_tol"):
        pr.project(K, x, feas_tol=-1.0)
    assert pr.project(K, x, max_nodes=1).distance == 0.0
    with pytest.raises(OptionError, match="max_nodes"):  # True == 1, but not a node count
        pr.project(K, x, max_nodes=True)


# -- project_batch: every row as project() answers it ---------------------------------------
def transform(K, s, t):
    """The image of ``K`` under ``y -> s y + t`` (``t`` added to every coordinate)."""
    if isinstance(K, Union | Intersection):
        return type(K)(*[transform(c, s, t) for c in K.sets])
    if isinstance(K, Complement):
        return pr.Complement(transform(K.set, s, t))
    if isinstance(K, pr.Ball):
        return pr.Ball(K.center * s + t, K.radius * s)
    if isinstance(K, pr.Box):
        return pr.Box(K.lo * s + t, K.hi * s + t)
    if isinstance(K, pr.Polytope):  # A(y - t)/s <= b
        return pr.Polytope(K.A, K.b * s + K.A @ np.full(K.dim, float(t)))
    raise TypeError(type(K).__name__)


def _frame_variants(K, x):
    yield K, x
    yield transform(K, 1.0, 1e4), x + 1e4  # far from the origin: a frame
    yield transform(K, 1e-4, 0.0), x * 1e-4  # tiny: a frame


@pytest.mark.parametrize("seed", range(3))
def test_batch_rows_are_single_projections(seed):
    rng = np.random.default_rng(seed)
    n = 3
    base = [pr.Box(-np.ones(n), np.ones(n)) - pr.Ball(np.zeros(n), 0.5),  # active-set engine
            pr.Complement(pr.Polytope(rng.standard_normal((6, n)), np.ones(6))),
            pr.Union(pr.Ball(np.zeros(n), 1.0), pr.Box(np.ones(n), 2 * np.ones(n)))]
    for K0 in base:
        for K, shift in _frame_variants(K0, np.zeros(n)):
            s = float(np.abs(K.bounding_box()[1] - K.bounding_box()[0]).max()) if np.isfinite(
                K.bounding_box()[0]).all() else 1.0
            X = shift + rng.uniform(-1.5, 1.5, (12, n)) * (s / 2 if s < 1 else 1.0)
            for kw in ({}, {"metric": np.diag(rng.uniform(0.5, 2.0, n))}):
                B = pr.project_batch(K, X, **kw)
                for i, x in enumerate(X):
                    r = pr.project(K, x, **kw)
                    assert (B.status[i], B.piece[i], B.piece_label[i], B.nodes[i]) == (
                        r.status, r.piece, r.piece_label, r.nodes)
                    if r.distance == 0:  # inside: the very point, to the bit
                        assert B.distance[i] == 0 and np.array_equal(B.x[i], r.x)
                    else:  # a closed-form union of a far set: batch skips the frame
                        assert B.distance[i] == pytest.approx(r.distance, rel=1e-12, abs=1e-300)
                        assert np.allclose(B.x[i], r.x, rtol=1e-12, atol=0)
                    assert B.row_backend(i) == r.backend or B.backend == "mixed"


def test_first_piece_of_ball_and_box_runs():
    rng = np.random.default_rng(11)
    n = 3
    K = pr.Union(*[pr.Ball(c, 0.6) for c in rng.uniform(-1, 1, (4, n))],
                 pr.Box(-np.ones(n), np.ones(n)) - pr.Ball(np.zeros(n), 0.3),
                 *[pr.Box(c - 0.5, c + 0.5) for c in rng.uniform(-1, 1, (4, n))])
    kinds = [pc.kind for pc in K.pieces]
    assert kinds[:4] == ["leaf"] * 4 and kinds[5:] == ["leaf"] * 4
    for y in rng.uniform(-1.5, 1.5, (200, n)):
        P = y.reshape(1, -1)
        ks = [k for k, pc in enumerate(K.pieces) if pc.violation(P)[0] <= TOL]
        r = pr.project(K, y)
        if K._violation(P)[0] <= TOL:
            assert r.distance == 0.0 and r.piece == (ks[0] if ks else -1)


def test_sets_refuse_rebinding_their_data_so_cached_plans_cannot_go_stale():
    b = pr.Ball([0.0, 0.0], 1.0)
    K = b - pr.Box([0.5, 0.5], [1.0, 1.0])
    assert K.contains([0.0, 0.9])  # compiles and caches the violation
    for obj, name, value in ((b, "radius", 2.0), (b, "center", np.ones(2)), (K, "sets", ()),
                             (K.sets[1], "set", b)):
        with pytest.raises(AttributeError, match="immutable"):
            setattr(obj, name, value)
    with pytest.raises(AttributeError, match="immutable"):
        del b.radius
    with pytest.raises(ValueError):  # the data arrays are read-only
        b.center[0] = 5.0
    assert K.contains([0.0, 0.9]) and not K.contains([0.0, 1.1])


def test_a_set_tens_of_sizes_from_the_origin_is_projected_in_its_frame():
    """A 5-D cylinder ∩ box minus 3 balls moved by 300 (100 sizes): certified, as at the origin."""
    from proxreg._frame import frame_of

    rng = np.random.default_rng(20261216)
    n = 5
    cyl = pr.Ellipsoid(np.zeros(n), np.diag([1.0] * (n - 1) + [0.0]) / 1.5**2)
    K0 = cyl & pr.Box(-3 * np.ones(n), 3 * np.ones(n))
    holes = [pr.Ball(rng.uniform(-1, 1, n), float(rng.uniform(0.4, 0.6))) for _ in range(3)]
    for h in holes:
        K0 = K0 - h
    x0 = holes[0].center + 0.05 * rng.standard_normal(n)

    def moved(K, t):
        if isinstance(K, Union | Intersection):
            return type(K)(*[moved(c, t) for c in K.sets])
        if isinstance(K, Complement):
            return pr.Complement(moved(K.set, t))
        if isinstance(K, pr.Ellipsoid):
            return pr.Ellipsoid(K.center + t, K.shape)
        return transform(K, 1.0, t)

    r0 = pr.project(K0, x0)
    K = moved(K0, 300.0)
    assert frame_of(K) is not None
    r = pr.project(K, x0 + 300.0)
    assert r0.success and r.success
    assert r.distance == pytest.approx(r0.distance, rel=2e-7)
