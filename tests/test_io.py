import json
import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import proxreg
from proxreg.io import from_dict, from_json, to_json

DIM = 2


def leaves():
    return [
        proxreg.Ball([1.0, -2.0], 0.5),
        proxreg.Box([-1.0, -np.inf], [2.0, np.inf]),
        proxreg.Halfspace([1.0, 2.0], 3.0),
        proxreg.Ellipsoid([0.0, 1.0], [[2.0, 0.5], [0.5, 1.0]]),
        proxreg.Polytope([[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]], [1.0, 1.0, 0.5]),
        proxreg.Quadratic(np.diag([1.0, 0.0]), [0.0, 1.0], -4.0),
    ]


@pytest.mark.parametrize("K", leaves(), ids=lambda K: type(K).__name__)
def test_leaf_round_trip(K):
    d = K.to_dict()
    K2 = from_dict(d)
    assert type(K2) is type(K)
    assert K2 == K
    assert K2.to_dict() == d
    assert from_json(K.to_json()) == K
    assert from_json(to_json(K, strict=True)) == K


@pytest.mark.parametrize("K", leaves()[:1] + leaves()[2:], ids=lambda K: type(K).__name__)
def test_complement_round_trip(K):
    C = proxreg.Complement(K)
    assert from_dict(C.to_dict()) == C
    assert from_dict(C.to_dict()).to_dict() == C.to_dict()


# a random tree of leaves and nodes (complements only of leaves, as the format says)
finite = st.floats(-5, 5, allow_nan=False, allow_infinity=False)
vec = st.lists(finite, min_size=DIM, max_size=DIM)


@st.composite
def leaf_dicts(draw):
    kind = draw(st.sampled_from(["ball", "box", "halfspace", "polytope", "ellipsoid",
                                 "quadratic"]))
    if kind == "ball":
        return {"type": "ball", "center": draw(vec), "radius": draw(st.floats(0, 3))}
    if kind == "box":
        lo = draw(st.lists(st.one_of(finite, st.just(-math.inf)), min_size=DIM, max_size=DIM))
        width = draw(st.lists(st.one_of(st.floats(0, 4), st.just(math.inf)),
                              min_size=DIM, max_size=DIM))
        hi = [(lv if math.isfinite(lv) else 0.0) + w for lv, w in zip(lo, width, strict=True)]
        return {"type": "box", "lo": lo, "hi": hi}
    if kind == "halfspace":
        a = draw(vec.filter(lambda v: any(abs(x) > 1e-3 for x in v)))
        return {"type": "halfspace", "a": a, "b": draw(finite)}
    if kind == "polytope":
        m = draw(st.integers(1, 4))
        rows = draw(st.lists(vec.filter(lambda v: any(abs(x) > 1e-3 for x in v)),
                             min_size=m, max_size=m))
        return {"type": "polytope", "A": rows, "b": draw(st.lists(finite, min_size=m,
                                                                   max_size=m))}
    M = np.array(draw(st.lists(vec, min_size=DIM, max_size=DIM)))
    P = (M @ M.T + np.eye(DIM)).tolist()
    if kind == "ellipsoid":
        return {"type": "ellipsoid", "center": draw(vec), "shape": P}
    return {"type": "quadratic", "Q": P, "q": draw(vec), "c": draw(finite)}


def tree_dicts():
    return st.recursive(
        st.one_of(leaf_dicts(), leaf_dicts().map(lambda d: {"type": "complement", "set": d})),
        lambda children: st.builds(
            lambda kind, sets: {"type": kind, "sets": sets},
            st.sampled_from(["union", "intersection"]),
            st.lists(children, min_size=1, max_size=3),
        ),
        max_leaves=6,
    )


def _normalise(d):
    """The dict with every number as a float, as to_dict writes it (Ellipsoid symmetrises)."""
    return json.loads(json.dumps(d))


def _associative(d):
    """The dict with a union's unions (an intersection's intersections) opened, recursively."""
    if d["type"] not in ("union", "intersection"):
        return d
    sets = []
    for c in map(_associative, d["sets"]):
        sets.extend(c["sets"] if c["type"] == d["type"] else [c])
    return {"type": d["type"], "sets": sets}


@settings(max_examples=60, deadline=None, derandomize=True)
@given(tree_dicts())
def test_random_tree_round_trip(d):
    K = from_dict(d)
    out = K.to_dict()
    assert out == _normalise(_associative(d))  # written with chains of one type as one node
    assert from_dict(d) == from_dict(_associative(d))  # and equal to the flat tree
    assert from_dict(out) == K
    assert from_json(json.dumps(out)) == K  # Infinity tokens for the box bounds
    assert from_json(to_json(K, strict=True)) == K
    # the same membership on a few points (the tree, not just its dict, is the same)
    P = np.random.default_rng(0).uniform(-6, 6, size=(20, DIM))
    assert np.array_equal(K.contains(P), from_dict(out).contains(P))


def test_python_algebra_round_trip():
    K = (proxreg.Box([-3, -3], [3, 3]) - proxreg.Ball([0, 0], 1)) | proxreg.Halfspace([1, 1], -5)
    assert from_dict(K.to_dict()) == K
    assert from_json(K.to_json()) == K


def test_inf_bounds_json_text():
    K = proxreg.Box([-2.0, -np.inf], [2.0, np.inf])
    text = K.to_json()
    assert "Infinity" in text and "-Infinity" in text
    assert from_json(text) == K
    strict = to_json(K, strict=True)
    assert "Infinity" not in strict and '"inf"' in strict and '"-inf"' in strict
    assert json.loads(strict)["lo"] == [-2.0, "-inf"]
    assert from_json(strict) == K
    K2 = from_dict({"type": "box", "lo": ["-inf", 0], "hi": ["inf", 1]})
    assert K2 == proxreg.Box([-np.inf, 0], [np.inf, 1])


def test_from_json_file_and_path(tmp_path):
    K = proxreg.Ball([0.0, 0.0, 1.0], 2.0)
    f = tmp_path / "k.json"
    f.write_text(K.to_json())
    assert from_json(f) == K
    assert from_json(str(f)) == K
    assert from_json(K.to_json().encode()) == K


@pytest.mark.parametrize("name", ["seed_example1", "seed_example2", "box_minus_two_balls"])
def test_example_sets_load(name):
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "sets" / f"{name}.json"
    K = from_json(path)
    assert K.dim == 2
    assert from_dict(K.to_dict()) == K


def test_example1_matches_the_seed():
    from pathlib import Path

    K = from_json(Path(__file__).resolve().parents[1] / "examples/sets/seed_example1.json")
    rng = np.random.default_rng(1)
    P = rng.uniform(-4, 6, size=(2000, 2))
    x, y = P[:, 0], P[:, 1]
    truth = (x**2 + (y - 2) ** 2 >= 4) & (np.abs(x) <= 2) & (y >= -2)
    assert np.array_equal(K.contains(P, tol=0.0), truth)


def test_example2_matches_the_seed():
    from pathlib import Path

    K = from_json(Path(__file__).resolve().parents[1] / "examples/sets/seed_example2.json")
    for v in [(0, 1), (2, 1), (2, 3), (0, 3), (4, 1), (5, 2), (4, 3), (3, 2), (1, 2), (4, 2)]:
        assert K.contains(np.array(v, dtype=float))
    for v in [(2.5, 2), (3.4, 1.4), (5, 1), (-0.1, 2), (4, 3.1)]:
        assert not K.contains(np.array(v, dtype=float))


BALL = {"type": "ball", "center": [0, 0], "radius": 1}


@pytest.mark.parametrize("d, message", [
    ({"type": "union", "sets": [BALL, {"type": "ball", "center": [0, 0], "radius": "abc"}]},
     "sets[1].radius: expected a number >= 0, got 'abc'"),
    ({"type": "ball", "center": [0, 0], "radius": -1},
     "radius: expected a number >= 0, got -1"),
    ({"type": "sphere", "center": [0], "radius": 1},
     "type: expected one of ball, box, halfspace, ellipsoid, polytope, quadratic, union, "
     "intersection, complement, difference, got 'sphere'"),
    ({"center": [0], "radius": 1}, '(root): missing key "type"'),
    ({"type": "ball", "center": [0, 0]},
     "(root): missing key(s) 'radius' for a ball (expected keys: type, center, radius)"),
    ({"type": "ball", "center": [0, 0], "radius": 1, "colour": "red"},
     "(root): unknown key(s) 'colour' for a ball (expected keys: type, center, radius)"),
    ([BALL], '(root): expected an object with a "type" key, got an array'),
    ({"type": "intersection", "sets": BALL}, "sets: expected an array of sets, got an object"),
    ({"type": "union", "sets": []}, "sets: expected a non-empty array of sets, got []"),
    ({"type": "ball", "center": "0,0", "radius": 1},
     "center: expected an array of numbers, got the string '0,0'"),
    ({"type": "ball", "center": [0, True], "radius": 1},
     "center[1]: expected a finite number, got True"),
    ({"type": "ball", "center": [0, None], "radius": 1},
     "center[1]: expected a finite number, got None"),
    ({"type": "ball", "center": [0, math.inf], "radius": 1},
     "center[1]: expected a finite number, got inf"),
    ({"type": "box", "lo": [0, None], "hi": [1, 1]},
     "lo[1]: expected a number or \"inf\"/\"-inf\", got None"),
    ({"type": "box", "lo": [0, 0], "hi": [1]},
     "hi: expected length 2 (to match lo), got 1"),
    ({"type": "box", "lo": [2, 0], "hi": [1, 1]},
     "(root): `lo` must be <= `hi` everywhere, got lo[0]=2.0 > hi[0]=1.0"),
    ({"type": "halfspace", "a": [0, 0], "b": 1}, "(root): `a` must be nonzero"),
    ({"type": "polytope", "A": [[1, 0], [0, 1, 2]], "b": [1, 1]},
     "A[1]: expected a row of length 2 (like row 0), got length 3"),
    ({"type": "polytope", "A": [[1, 0], [0, 1]], "b": [1]},
     "b: expected length 2 (to match the rows of A), got 1"),
    ({"type": "ellipsoid", "center": [0, 0], "shape": [[1, 0], [0, -1]]},
     "(root): `shape` must be positive semidefinite and nonzero, got smallest eigenvalue -1"),
    ({"type": "ellipsoid", "center": [0, 0], "shape": [[1]]},
     "shape: expected a 2x2 matrix (to match center), got 1x1"),
    ({"type": "quadratic", "Q": [[1, 0], [0, 1]], "q": [0, 0, 0], "c": 0},
     "q: expected length 2 (to match Q), got 3"),
    ({"type": "quadratic", "Q": [[1, 2], [2, 1]], "q": [0, 0], "c": 0},
     "(root): `Q` must be positive semidefinite"),
    ({"type": "complement", "set": {"type": "union", "sets": [BALL]}},
     "set: expected a leaf (ball, box, halfspace, ellipsoid, polytope, quadratic), got a union"),
    ({"type": "complement", "set": {"type": "complement", "set": BALL}},
     "set: expected a leaf"),
    ({"type": "intersection", "sets": [BALL, {"type": "ball", "center": [0, 0, 0],
                                                "radius": 1}]},
     "sets[1]: expected dimension 2 (like sets[0]), got dimension 3"),
    ({"type": "union", "sets": [BALL, {"type": "intersection", "sets": [
        BALL, {"type": "complement", "set": {"type": "ball", "center": [0, 0], "radius": []}}]}]},
     "sets[1].sets[1].set.radius: expected a number >= 0, got []"),
])
def test_malformed(d, message):
    with pytest.raises(proxreg.FormatError, match="^" + re.escape(message)):
        from_dict(d)


def test_constructor_errors_are_chained():
    with pytest.raises(proxreg.FormatError) as info:
        from_dict({"type": "box", "lo": [2, 0], "hi": [1, 1]})
    assert isinstance(info.value.__cause__, proxreg.InvalidSetError)


def test_format_error_is_a_proxreg_error():
    with pytest.raises(proxreg.ProxregError):
        from_dict({"type": "nope"})


def test_from_json_bad_text_and_path(tmp_path):
    with pytest.raises(proxreg.FormatError,
                       match=r"^<string>: invalid JSON at line 1 column 10: Expecting value"):
        from_json('{"type": }')
    with pytest.raises(proxreg.FormatError, match="is neither a JSON document nor an existing"):
        from_json(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text('{"type": "ball",\n "center": [0], "radius": x}')
    with pytest.raises(proxreg.FormatError, match=r"bad\.json: invalid JSON at line 2"):
        from_json(bad)


def test_cvxpy_set_cannot_be_written():
    import cvxpy as cp

    y = cp.Variable(2)
    K = proxreg.CvxpySet(y, [cp.norm(y, 1) <= 1])
    with pytest.raises(proxreg.FormatError):
        to_json(K)


# -- misspelt keys, differences, deep nesting, huge numbers ----------------------------------
@pytest.mark.parametrize("d, fragments", [
    ({"type": "ball", "centre": [0, 0], "radius": 1},
     ["unknown key(s) 'centre' (did you mean 'center'?) for a ball", "missing key(s) 'center'"]),
    ({"type": "box", "low": [0, 0], "hi": [1, 1]}, ["'low' (did you mean 'lo'?)"]),
    ({"type": "union", "set": [BALL]}, ["'set' (did you mean 'sets'?)"]),
    ({"tpye": "ball", "center": [0, 0], "radius": 1},
     ['missing key "type"', "unknown key 'tpye' (did you mean 'type'?)"]),
    ({"type": "bal", "center": [0, 0], "radius": 1}, ["got 'bal' (did you mean 'ball'?)"]),
    ({"type": "union", "sets": [BALL, {"type": "ball", "center": [0, 0], "radius": 1,
                                       "radious": 2}]},
     ["sets[1]: unknown key(s) 'radious' (did you mean 'radius'?)"]),
])
def test_misspelt_keys_are_named(d, fragments):
    with pytest.raises(proxreg.FormatError) as info:
        from_dict(d)
    for f in fragments:
        assert f in str(info.value)


def test_difference_node_reads_as_the_algebra():
    A = {"type": "box", "lo": [-2, -2], "hi": [2, 2]}
    B = {"type": "ball", "center": [0, 0], "radius": 1}
    C = {"type": "union", "sets": [B, {"type": "ball", "center": [1, 1], "radius": 0.5}]}
    K = from_dict({"type": "difference", "sets": [A, C, B]})
    assert K == from_dict(A) - from_dict(C) - from_dict(B)
    out = K.to_dict()  # written as the intersection it is
    assert out["type"] == "intersection"
    assert from_dict(out) == K and from_json(to_json(K)) == K
    P = np.random.default_rng(3).uniform(-3, 3, size=(400, 2))
    inside_A = np.all(np.abs(P) <= 2, axis=1)
    in_holes = (np.linalg.norm(P, axis=1) < 1) | (np.linalg.norm(P - 1, axis=1) < 0.5)
    assert np.array_equal(K.contains(P, tol=0.0), inside_A & ~in_holes)


@pytest.mark.parametrize("d, message", [
    ({"type": "difference", "sets": [BALL]}, "sets: expected at least two sets"),
    ({"type": "difference", "sets": []}, "sets: expected a non-empty array of sets"),
    ({"type": "complement", "set": {"type": "difference", "sets": [BALL, BALL]}},
     "set: expected a leaf"),
    ({"type": "difference", "sets": [BALL, {"type": "ball", "center": [0], "radius": 1}]},
     "sets[1]: expected dimension 2 (like sets[0]), got dimension 1"),
])
def test_difference_errors(d, message):
    with pytest.raises(proxreg.FormatError, match="^" + re.escape(message)):
        from_dict(d)


@pytest.mark.parametrize("depth", [proxreg.io.MAX_DEPTH + 1, 5_000, 100_000])
def test_deep_nesting_is_a_format_error(depth):
    d = BALL
    for _ in range(depth - 1):
        d = {"type": "union", "sets": [d]}
    with pytest.raises(proxreg.FormatError, match=r"nested deeper than 100 nodes"):
        from_dict(d)
    text = '{"type": "union", "sets": [' * (depth - 1) + json.dumps(BALL) + "]}" * (depth - 1)
    with pytest.raises(proxreg.FormatError, match=r"nest"):
        from_json(text)


def test_deepest_allowed_nesting_projects():
    d = BALL
    for i in range(proxreg.io.MAX_DEPTH - 1):
        d = {"type": "union" if i % 2 else "intersection", "sets": [d]}
    K = from_dict(d)
    assert from_dict(K.to_dict()) == K
    r = proxreg.project(K, [3.0, 4.0])
    assert r.success and r.distance == pytest.approx(4.0)


@pytest.mark.parametrize("d, message", [
    ({"type": "ball", "center": [0, 0], "radius": 10**400},
     "radius: expected a finite number, got an integer too large for a float (about 401 digits)"),
    ({"type": "ball", "center": [0, -10**400], "radius": 1},
     "center[1]: expected a finite number, got an integer too large for a float"),
    ({"type": "box", "lo": [0, 0], "hi": [1, 10**400]}, "hi[1]: expected a finite number"),
    ({"type": "polytope", "A": [[1, 0], [0, 10**309]], "b": [1, 1]}, "A[1][1]: expected a finite"),
])
def test_huge_integers_are_format_errors(d, message):
    with pytest.raises(proxreg.FormatError, match="^" + re.escape(message)):
        from_dict(d)


def test_huge_integer_in_json_text(tmp_path):
    with pytest.raises(proxreg.FormatError, match="radius: expected a finite number, got an "
                                                  "integer too large"):
        from_json('{"type": "ball", "center": [0, 0], "radius": 1' + "0" * 400 + "}")
    with pytest.raises(proxreg.FormatError, match="^<string>: invalid JSON"):
        from_json('{"type": "ball", "center": [0, 0], "radius": 1' + "0" * 5000 + "}")
    with pytest.raises(proxreg.FormatError, match="radius: expected a number >= 0, got inf"):
        from_json('{"type": "ball", "center": [0, 0], "radius": 1e400}')


def test_file_errors_name_the_file_once(tmp_path):
    bad = tmp_path / "k.json"
    bad.write_text(json.dumps({"type": "union", "sets": [BALL, {"type": "ball", "centre": [0, 0],
                                                                 "radius": 1}]}))
    with pytest.raises(proxreg.FormatError) as info:
        from_json(bad)
    msg = str(info.value)
    assert msg.startswith(f"{bad}: sets[1]: unknown key(s) 'centre'")
    assert msg.count("k.json") == 1
    with pytest.raises(proxreg.FormatError, match="is a directory, not a JSON file"):
        from_json(tmp_path)
