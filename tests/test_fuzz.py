"""Fuzzing with hypothesis: only ``ProxregError`` subclasses or a certified, feasible answer.

Targets: ``from_dict`` (arbitrary JSON-like values and near-valid set documents), the set
constructors (arbitrary array-likes: NaN, inf, huge, complex, ragged, strings), the options of
``project`` / ``project_batch``, and both command lines (``proxreg`` in-process with an output
file that must never be corrupted, ``proxreg-rl`` argument parsing through ``--print-config``).
Each example runs under a short time limit; the CI profile is derandomised (tests/conftest.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import proxreg as pr

FAST = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                      HealthCheck.function_scoped_fixture])

# -- values ---------------------------------------------------------------------------------------
floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-10, 10),
    st.sampled_from([0.0, -0.0, 1e-300, 1e160, -1e160, 1e100, 1e101, 5e-324]),
)
scalars = st.one_of(floats, st.integers(-10**400, 10**400), st.booleans(), st.none(),
                    st.text(max_size=4), st.complex_numbers(max_magnitude=10))
json_like = st.recursive(
    st.one_of(scalars.filter(lambda v: not isinstance(v, complex))),
    lambda kids: st.one_of(st.lists(kids, max_size=4),
                           st.dictionaries(st.text(max_size=6), kids, max_size=4)),
    max_leaves=20,
)
vec = st.one_of(st.lists(floats, min_size=0, max_size=4), st.lists(scalars, max_size=3),
                st.lists(st.lists(floats, max_size=3), max_size=3), scalars)
small_vec2 = st.lists(st.floats(-3, 3), min_size=2, max_size=2)

TYPES = ["ball", "box", "halfspace", "polytope", "ellipsoid", "quadratic", "union",
         "intersection", "complement", "difference", "cylinder", "nonsense"]
FIELDS = ["center", "radius", "lo", "hi", "a", "b", "A", "shape", "Q", "q", "c", "sets", "set",
          "type", "extra"]


@st.composite
def set_docs(draw, depth=0):
    """Near-valid interchange documents: right type names, fields of any value."""
    t = draw(st.sampled_from(TYPES))
    d = {"type": t}
    if t in ("union", "intersection", "difference") and depth < 3:
        d["sets"] = draw(st.lists(set_docs(depth + 1), min_size=0, max_size=3))
    elif t == "complement" and depth < 3:
        d["set"] = draw(set_docs(depth + 1))
    else:
        good = {"ball": {"center": small_vec2, "radius": st.floats(0, 2)},
                "box": {"lo": st.just([-1.0, -1.0]), "hi": st.just([1.0, 1.0])},
                "halfspace": {"a": small_vec2, "b": st.floats(-1, 1)},
                "ellipsoid": {"center": small_vec2, "shape": st.just([[1.0, 0.0], [0.0, 2.0]])},
                }.get(t, {})
        for k, strat in good.items():
            d[k] = draw(st.one_of(strat, vec) if draw(st.booleans()) else strat)
        for k in draw(st.lists(st.sampled_from(FIELDS), max_size=2)):
            d[k] = draw(vec)
    return d


def _certified_or_honest(K, x, r, feas_tol=None):
    """A result is either certified (feasible point at its distance) or honestly not.

    ``feas_tol``: the one passed to the call; ``None``: the default, ``1e-9·scale_of(K)``.
    """
    assert isinstance(r, pr.ProjectionResult)
    expected = 1e-9 * pr.scale_of(K) if feas_tol is None else feas_tol
    # the tolerance used: the one asked for, or the rounding floor its check needed
    assert r.feas_tol >= expected or math.isnan(r.distance), (r.feas_tol, expected)
    feas_tol = r.feas_tol
    assert r.lower_bound <= r.distance * (1 + 1e-12) + 1e-300 or math.isnan(r.distance)
    if r.status is pr.Status.OPTIMAL:
        assert np.all(np.isfinite(r.x))
        floor = 4 * float(np.spacing(np.abs(r.x).max(initial=0.0)))
        assert K.violation(r.x) <= max(feas_tol, floor) * 1.01 + 1e-12
    if np.all(np.isfinite(r.x)) and r.status is not pr.Status.EMPTY:
        assert K.violation(r.x) <= max(feas_tol, 1e-8) * 1.01


# -- from_dict ------------------------------------------------------------------------------------
@FAST
@given(st.one_of(json_like, set_docs()))
def test_from_dict_only_raises_proxreg_errors(d):
    try:
        K = pr.from_dict(d)
    except pr.ProxregError:
        return
    assert isinstance(K, pr.Set)
    assert pr.from_dict(K.to_dict()) == K  # what was read is written back the same


@FAST
@given(set_docs(), small_vec2)
def test_from_dict_sets_project_honestly(d, x):
    try:
        K = pr.from_dict(d)
        if K.dim != 2:
            return
        r = pr.project(K, x, time_limit=2.0, max_nodes=300)
    except pr.ProxregError:
        return
    _certified_or_honest(K, np.asarray(x), r)


def test_from_dict_deep_nesting_and_huge_integers():
    d = {"type": "ball", "center": [0.0, 0.0], "radius": 1.0}
    for _ in range(5000):
        d = {"type": "union", "sets": [d]}
    with pytest.raises(pr.ProxregError):
        pr.from_dict(d)
    with pytest.raises(pr.ProxregError):
        pr.from_dict({"type": "ball", "center": [0, 0], "radius": 10**400})


# -- constructors ---------------------------------------------------------------------------------
CTORS = {
    "Ball": lambda a, b, c: pr.Ball(a, b),
    "Box": lambda a, b, c: pr.Box(a, b),
    "Halfspace": lambda a, b, c: pr.Halfspace(a, b),
    "Polytope": lambda a, b, c: pr.Polytope(a, b),
    "Ellipsoid": lambda a, b, c: pr.Ellipsoid(a, b),
    "Quadratic": lambda a, b, c: pr.Quadratic(a, b, c),
    "Complement": lambda a, b, c: pr.Complement(pr.Quadratic(a, b, c)),
}


@FAST
@given(st.sampled_from(sorted(CTORS)), vec, vec, scalars)
def test_constructors_only_raise_proxreg_errors(name, a, b, c):
    try:
        K = CTORS[name](a, b, c)
    except pr.ProxregError:
        return
    assert isinstance(K, pr.Set) and K.dim >= 1
    x = np.linspace(-1.0, 1.0, K.dim)
    try:
        r = pr.project(K, x, time_limit=2.0, max_nodes=300)
    except pr.ProxregError:
        return
    _certified_or_honest(K, x, r)


# -- options --------------------------------------------------------------------------------------
option_values = st.one_of(scalars, st.just(None), st.dictionaries(st.text(max_size=8), scalars,
                                                                  max_size=2),
                          st.lists(st.lists(floats, max_size=2), max_size=2), st.just(print))
OPTION_NAMES = ["backend", "metric", "abs_gap", "rel_gap", "min_box", "max_nodes", "time_limit",
                "feas_tol", "callback", "backend_options", "bogus"]
K_FUZZ = pr.Box([-2.0, -2.0], [2.0, 2.0]) - pr.Ball([0.0, 0.0], 1.0)


@FAST
@given(st.dictionaries(st.sampled_from(OPTION_NAMES), option_values, max_size=3),
       st.one_of(small_vec2, vec), st.booleans())
def test_project_options_only_raise_proxreg_errors(opts, x, batch):
    opts.setdefault("time_limit", 2.0)
    if opts.get("time_limit") is None:
        opts["time_limit"] = 2.0
    if opts.get("callback") is print:
        opts["callback"] = None
    try:
        if batch:
            nested = isinstance(x, list) and bool(x) and isinstance(x[0], list)
            res = pr.project_batch(K_FUZZ, x if nested else [x], **opts)
            rows = [res[i] for i in range(len(res))]
            X = np.atleast_2d(np.asarray(x, dtype=float))
        else:
            rows = [pr.project(K_FUZZ, x, **opts)]
            X = np.asarray(x, dtype=float).reshape(1, -1)
    except pr.ProxregError:
        return
    for xi, r in zip(X, rows, strict=True):
        _certified_or_honest(K_FUZZ, xi, r, opts.get("feas_tol"))


# -- command lines ------------------------------------------------------------------------------
CLI_TOKENS = ["project", "info", "--set", "--point", "--points", "--format", "table", "csv",
              "json", "--output", "--backend", "daqp", "nope", "--rel-gap", "--abs-gap",
              "--max-nodes", "--time-limit", "--progress", "--no-progress", "--chunk-size",
              "1,2", "-1,0.5", "0.3,0.1", "nan,1", "1e400,0", "0", "-3", "1e-3", "x", "",
              "--help", "--version", "K.json", "bad.json", "pts.csv", "out.txt", "missing.json"]


@pytest.fixture
def cli_dir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "K.json").write_text(pr.Box([-2, -2], [2, 2]).__sub__(
        pr.Ball([0, 0], 1.0)).to_json())
    (tmp_path / "bad.json").write_text('{"type": "ball", "radius": -1}')
    (tmp_path / "pts.csv").write_text("0.3,0.1\n1,1\n")
    (tmp_path / "out.txt").write_text("ORIGINAL\n")
    return tmp_path


@settings(FAST, max_examples=60)
@given(st.lists(st.one_of(st.sampled_from(CLI_TOKENS), st.text(max_size=5).filter(
    lambda s: s not in ("-", "--scheduler", "--jobs") and not s.startswith("--sch"))),
    max_size=8))
def test_proxreg_cli_fuzz(cli_dir, capsys, argv):
    from proxreg.cli import main

    before = (cli_dir / "out.txt").read_text()
    code = main(argv)
    capsys.readouterr()
    assert code in (0, 1, 2, 130)
    after = (cli_dir / "out.txt").read_text() if (cli_dir / "out.txt").exists() else None
    if code != 0:
        assert after == before  # a failed run never touches its output file
    elif after != before:
        assert after and not after.startswith("ORIGINAL")  # replaced whole, never appended
    (cli_dir / "out.txt").write_text("ORIGINAL\n")


RL_TOKENS = ["--preset", "smoke", "paper", "bogus", "--systems", "spring_mass", "cartpole,arm",
             "nope", "--methods", "mann", "pnac", "--set", "gamma=0.5", "seeds=[1,2]", "k=x",
             "--step", "--projection", "exact", "--safeguard", "--no-safeguard", "--jobs", "0",
             "2", "--executor", "serial", "dask", "--config", "missing.toml", "--runs-per-unit",
             "-1", "--help", "", "=", "1e400"]


@settings(FAST, max_examples=60)
@given(st.lists(st.one_of(st.sampled_from(RL_TOKENS), st.text(max_size=5)), max_size=6),
       st.booleans())
def test_proxreg_rl_cli_parsing_fuzz(tmp_path, monkeypatch, capsys, argv, plot):
    from proxreg_rl.cli import main

    monkeypatch.chdir(tmp_path)
    # never start an experiment: reproduce only prints its configuration; plot reads a file
    # that does not exist
    full = (["plot", "--results", "missing.csv", "--out", "f.png", *argv] if plot
            else ["reproduce", *argv, "--print-config"])
    try:
        code = main(full)
    except SystemExit as exc:  # argparse's usage error (2) or --help (0)
        code = exc.code
    capsys.readouterr()
    assert code in (0, 2)
    assert not (tmp_path / "f.png").exists()


# -- random trees of balls and polyhedra, projected and checked against oracles -----------------
# Coordinates on a grid of step 1/4 (ties, tangencies, coincident faces are likely), leaves the
# active-set engine compiles (balls, boxes, half-spaces, triangles, round ellipsoids, quadratics
# that are balls), any nesting of unions, intersections, complements and differences. Oracles
# in 2-D, independent of proxreg: the exact candidate set (the nearest point of every boundary
# curve, every pairwise intersection of them; the projection of x onto a closed set bounded by
# lines and circles is one of these) and dense sampling (no sampled member nearer than the
# certified distance).
from oracle import member_violation  # noqa: E402

grid = st.integers(-8, 8).map(lambda k: k / 4.0)
pos = st.integers(1, 6).map(lambda k: k / 4.0)
FUZZ_COUNTS = {"inputs": 0, "errors": 0, "certified": 0, "uncertified": 0, "failures": 0}


@st.composite
def leaves2(draw):
    kind = draw(st.sampled_from(["ball", "box", "halfspace", "triangle", "ellipsoid",
                                 "quadratic"]))
    c = [draw(grid), draw(grid)]
    if kind == "ball":
        return pr.Ball(c, draw(pos))
    if kind == "box":
        return pr.Box(c, [c[0] + draw(pos) * 2, c[1] + draw(pos) * 2])
    if kind == "halfspace":
        a = draw(st.sampled_from([[1, 0], [0, 1], [-1, 0], [0, -1], [1, 1], [1, -2], [-3, 1]]))
        return pr.Halfspace(a, draw(grid))
    if kind == "triangle":
        A = [[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]] if draw(st.booleans()) else [
            [-1.0, 0.0], [0.0, -1.0], [1.0, 1.0]]
        return pr.Polytope(A, [draw(pos) + abs(c[0]), draw(pos) + abs(c[1]), draw(pos)])
    r = draw(pos)
    if kind == "ellipsoid":  # a round ellipsoid: exactly a ball
        return pr.Ellipsoid(c, np.eye(2) / (r * r))
    # 2(‖y - c‖² - r²) <= 0 written as a quadratic
    cc = np.asarray(c)
    return pr.Quadratic(2.0 * np.eye(2), -4.0 * cc, 2.0 * (float(cc @ cc) - r * r))


def trees2(max_depth=3):
    def extend(kids):
        return st.one_of(
            st.lists(kids, min_size=2, max_size=3).map(lambda s: pr.Union(*s)),
            st.lists(kids, min_size=2, max_size=3).map(lambda s: pr.Intersection(*s)),
            st.tuples(kids, kids).map(lambda ab: ab[0] - ab[1]),
            st.tuples(kids, leaves2()).map(lambda ab: ab[0] - ab[1]),
        )

    base = st.one_of(leaves2(), leaves2().map(pr.Complement))
    return st.recursive(base, extend, max_leaves=7)


def _boundaries(K):
    """Lines ``(a, b)`` (unit a) and circles ``(c, r)`` of every leaf, from the public data."""
    lines, circles = [], []
    stack = [K]
    while stack:
        s = stack.pop()
        if isinstance(s, pr.Union | pr.Intersection):
            stack.extend(s.sets)
            continue
        if isinstance(s, pr.Complement):
            s = s.set
        if isinstance(s, pr.Ball):
            circles.append((np.asarray(s.center, float), float(s.radius)))
        elif isinstance(s, pr.Ellipsoid):
            circles.append((np.asarray(s.center, float), 1.0 / math.sqrt(s.shape[0, 0])))
        elif isinstance(s, pr.Quadratic):
            al = s.Q[0, 0]
            c = -s.q / (2 * al)
            circles.append((c, math.sqrt(max(float(c @ c) - s.c / al, 0.0))))
        elif isinstance(s, pr.Box):
            for i in range(2):
                e = np.eye(2)[i]
                lines += [(e, float(s.lo[i])), (e, float(s.hi[i]))]
        elif isinstance(s, pr.Halfspace):
            n = float(np.linalg.norm(s.a))
            lines.append((np.asarray(s.a, float) / n, float(s.b) / n))
        elif isinstance(s, pr.Polytope):
            for a, b in zip(s.A, s.b, strict=True):
                n = float(np.linalg.norm(a))
                lines.append((a / n, float(b) / n))
        else:  # pragma: no cover - the strategy's leaves only
            raise TypeError(type(s).__name__)
    return lines, circles


def exact_distance_2d(K, x, point=False):
    """The distance from ``x`` to ``K`` (2-D, boundaries lines and circles) by candidates
    (with ``point``: also the nearest candidate, ``None`` when ``K`` is empty)."""
    lines, circles = _boundaries(K)
    C = [x]
    for a, b in lines:
        C.append(x - (a @ x - b) * a)
    ang = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    ring = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    for c, r in circles:
        d = x - c
        nd = float(np.linalg.norm(d))
        if nd > 1e-12:
            C.append(c + r * d / nd)
        else:  # every point of the circle is equally far
            C.extend(c + r * ring)
    for i, (a1, b1) in enumerate(lines):
        for a2, b2 in lines[i + 1:]:
            M = np.array([a1, a2])
            if abs(np.linalg.det(M)) > 1e-12:
                C.append(np.linalg.solve(M, [b1, b2]))
        for c, r in circles:
            f = c - (a1 @ c - b1) * a1
            h2 = r * r - float((a1 @ c - b1) ** 2)
            if h2 >= 0:
                t = np.array([-a1[1], a1[0]]) * math.sqrt(h2)
                C += [f + t, f - t]
    for i, (c1, r1) in enumerate(circles):
        for c2, r2 in circles[i + 1:]:
            d = c2 - c1
            dd = float(np.linalg.norm(d))
            if dd < 1e-14 or dd > r1 + r2 or dd < abs(r1 - r2):
                continue
            u = d / dd
            a = (r1 * r1 - r2 * r2 + dd * dd) / (2 * dd)
            h = math.sqrt(max(r1 * r1 - a * a, 0.0))
            m = c1 + a * u
            w = np.array([-u[1], u[0]]) * h
            C += [m + w, m - w]
    P = np.array(C)
    ok = member_violation(K, P) <= 1e-12 * (1.0 + np.abs(P).max(axis=1))
    if not ok.any():
        return (math.inf, None) if point else math.inf
    dist = np.linalg.norm(P[ok] - x, axis=1)
    i = int(np.argmin(dist))
    return (float(dist[i]), P[ok][i]) if point else float(dist[i])


def thin_at(K, y, rng, radius=1e-3) -> bool:
    """Whether ``K`` has no interior point within ``radius`` of ``y`` (a line, a point, an arc:
    rounding in the moved data can empty it or move it by more than its own size)."""
    rad = radius * np.sqrt(rng.uniform(0, 1, 400))
    th = rng.uniform(0, 2 * np.pi, 400)
    S = y + np.stack([rad * np.cos(th), rad * np.sin(th)], axis=1)
    return not bool(np.any(member_violation(K, S) < -1e-6))


def check_tree_projection(K, x, r, rng, feas_tol=None):
    """Return ``None`` or the violation found (see the section comment).

    ``feas_tol``: the one passed to the call; ``None``: the tolerance the result reports.
    """
    feas_tol = r.feas_tol if feas_tol is None else feas_tol
    if not r.lower_bound <= r.distance * (1 + 1e-12) + 1e-300:
        return f"lower bound {r.lower_bound} above the distance {r.distance}"
    fin = bool(np.all(np.isfinite(r.x)))
    if fin:
        v = float(member_violation(K, r.x[None])[0])
        if v > 1.01 * feas_tol + 1e-15:
            return f"infeasible point (violation {v:.3g})"
        d = float(np.linalg.norm(r.x - x))
        if abs(d - r.distance) > 1e-9 * (1 + d):
            return f"distance {r.distance} is not that of the point ({d})"
    elif r.status is pr.Status.OPTIMAL:
        return "OPTIMAL without a point"
    d_true = exact_distance_2d(K, x)
    if r.status is pr.Status.EMPTY and math.isfinite(d_true):
        return f"EMPTY, but a member is at distance {d_true}"
    if r.lower_bound > d_true + 1e-9 * (1 + d_true):
        return f"lower bound {r.lower_bound} above the true distance {d_true}"
    if r.status is pr.Status.OPTIMAL:
        gap = max(r.abs_gap, 1e-7 * d_true)  # the gap it was certified with (abs_gap reported)
        if r.distance > d_true + gap + 1e-9:
            return f"false certificate: {r.distance} against {d_true}"
        # dense sampling: no member nearer than the certified distance (independent of theory)
        rad = r.distance * np.sqrt(rng.uniform(0, 1, 3000))
        th = rng.uniform(0, 2 * np.pi, 3000)
        S = x + np.stack([rad * np.cos(th), rad * np.sin(th)], axis=1)
        inside = member_violation(K, S) <= -1e-9
        if inside.any():
            dm = float(np.min(np.linalg.norm(S[inside] - x, axis=1)))
            if dm < r.distance - max(1e-9, r.abs_gap):
                return f"a sampled member at {dm} is nearer than the certified {r.distance}"
    return None


def _fuzz_tree_once(K, x, eng, rng):
    from test_invariance import engine

    FUZZ_COUNTS["inputs"] += 1
    try:
        with engine(eng):
            r = pr.project(K, x, time_limit=3.0, max_nodes=5000)
    except pr.ProxregError:
        FUZZ_COUNTS["errors"] += 1
        return None
    FUZZ_COUNTS["certified" if r.status is pr.Status.OPTIMAL else "uncertified"] += 1
    problem = check_tree_projection(K, np.asarray(x, float), r, rng)
    if problem is not None:
        FUZZ_COUNTS["failures"] += 1
    return problem


xs2 = st.one_of(st.tuples(grid, grid), st.tuples(st.floats(-3, 3), st.floats(-3, 3)))


@settings(FAST, max_examples=80)
@given(trees2(), xs2)
def test_random_trees_active_set_engine(K, x):
    x = np.asarray(x, dtype=float)
    problem = _fuzz_tree_once(K, x, "active-set", np.random.default_rng(0))
    assert problem is None, (problem, repr(K), x)


@settings(FAST, max_examples=40)
@given(trees2(), xs2, st.integers(1, 4))
def test_random_trees_under_node_limits_are_honest(K, x, nodes):
    """Stopped after a few nodes: the bound still below the exact distance, any point a member."""
    from test_invariance import engine

    x = np.asarray(x, dtype=float)
    try:
        with engine("active-set"):
            r = pr.project(K, x, max_nodes=nodes)
    except pr.ProxregError:
        return
    problem = check_tree_projection(K, x, r, np.random.default_rng(0))
    assert problem is None, (problem, repr(K), x, nodes)


@settings(FAST, max_examples=30)
@given(trees2(), xs2)
def test_random_trees_general_engine(K, x):
    x = np.asarray(x, dtype=float)
    problem = _fuzz_tree_once(K, x, "general", np.random.default_rng(0))
    assert problem is None, (problem, repr(K), x)


def test_exact_distance_oracle_on_known_sets():
    """The candidate oracle itself, on answers known by hand."""
    K = pr.Box([-2, -2], [2, 2]) - pr.Ball([0, 0], 1.0)
    assert exact_distance_2d(K, np.array([0.3, 0.4])) == pytest.approx(0.5)
    assert exact_distance_2d(K, np.array([0.0, 0.0])) == pytest.approx(1.0)
    assert exact_distance_2d(K, np.array([3.0, 3.0])) == pytest.approx(math.sqrt(2))
    assert exact_distance_2d(pr.Complement(pr.Ball([0, 0], 2.0)) & pr.Box([-3, -1], [3, 1]),
                             np.array([0.0, 0.0])) == pytest.approx(2.0)
    L = pr.Ball([0, 0], 1.0) | pr.Ball([3, 0], 1.0)
    assert exact_distance_2d(L, np.array([1.4, 0.0])) == pytest.approx(0.4)
    T = pr.Polytope([[1, 0], [0, 1], [-1, -1]], [1.0, 1.0, 0.5])  # vertex (1, 1) nearest
    assert exact_distance_2d(T, np.array([2.0, 3.0])) == pytest.approx(math.sqrt(5))
    print("\nrandom trees so far:", FUZZ_COUNTS)


def check_moved_tree(K, x, t, s, eng):
    """Project ``t + s·K`` from ``t + s·x`` through ``eng``; ``None`` or the violation found.

    The reference is the exact 2-D distance of the unmoved tree at the moved point's rounded
    offset; a certified moved answer must equal ``s`` times it up to the rounding at that scale
    (``test_invariance.tolerance``), its bound must not exceed it, and its point must be in
    the moved set.
    """
    from test_invariance import engine, moved, representable, tolerance

    # the grid step (1/4) must stay far above the rounding of the moved coordinates, and the
    # set must have interior at its answer: else the moved data describe another set
    if not representable(K, t, s) or 0.25 * s < 1024 * float(np.spacing(abs(t) + 4 * s)):
        return None
    d0, y0 = exact_distance_2d(K, x, point=True)
    if y0 is None or thin_at(K, y0, np.random.default_rng(0)):
        return None
    tv = np.full(2, t)
    Km = moved(K, tv, s)
    xm = tv + s * x
    FUZZ_COUNTS["inputs"] += 1
    try:
        with engine(eng):
            r = pr.project(Km, xm, feas_tol=1e-9 * s, abs_gap=1e-9 * s, time_limit=3.0,
                           max_nodes=5000)
    except pr.ProxregError:
        FUZZ_COUNTS["errors"] += 1
        return None
    FUZZ_COUNTS["certified" if r.status is pr.Status.OPTIMAL else "uncertified"] += 1
    d = exact_distance_2d(K, (xm - tv) / s)
    if not math.isfinite(d):
        ok = r.status is not pr.Status.OPTIMAL or not np.all(np.isfinite(r.x))
        return None if ok else f"a certified point {r.x} for an empty set"
    tol = tolerance(t, s, d, float(np.abs(x).max()))
    problem = None
    if r.lower_bound > s * d + tol:
        problem = f"lower bound {r.lower_bound} above {s * d}"
    elif r.status is pr.Status.OPTIMAL:
        floor = 4 * float(np.spacing(np.abs(r.x).max()))
        v = float(member_violation(Km, r.x[None])[0])
        # below the exact distance only by what a point within feas_tol of a tangency can gain
        # (about sqrt(2·radius·feas_tol), the README's "tangency" caveat)
        tangency = s * math.sqrt(2 * 10.0 * 1e-9)
        if r.distance > s * d + tol or r.distance < s * d - tol - tangency:
            problem = f"certified {r.distance} against {s * d}"
        elif v > max(1e-9 * s, floor) * 1.01:
            problem = f"infeasible point (violation {v:.3g})"
    if problem is not None:
        FUZZ_COUNTS["failures"] += 1
    return problem


@settings(FAST, max_examples=40)
@given(trees2(max_depth=2), st.tuples(grid, grid), st.sampled_from([0.0, 1e3, 1e6]),
       st.sampled_from([1e-4, 1.0, 1e4]), st.sampled_from(["active-set", "general"]))
def test_random_trees_moved_and_scaled(K, x, t, s, eng):
    problem = check_moved_tree(K, np.asarray(x, dtype=float), t, s, eng)
    assert problem is None, (problem, repr(K), x, t, s, eng)
