"""Sets nested thousands of levels deep: answers or typed errors, never ``RecursionError``.

``K = K - B`` in a loop builds a tree as deep as the loop is long (each difference is an
intersection whose first member is the previous set); ``K = (K - B) | C`` alternates unions and
intersections all the way down. Every walk of the tree (membership, the frame, the compiled
tree, the normal form, ``to_dict``/``==``/``hash``/``repr``, the interchange format and the CLI)
must answer or raise a :class:`~proxreg.ProxregError`. The oracle here is the list of balls the
test built, not the tree.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import proxreg as pr
from proxreg import _frame
from proxreg.engine.tree import compile_set
from proxreg.sets.walk import depth

DEPTH = 5000
R = 0.01


def _chain(n, rng, offset=0.0, alternate=False):
    """Return ``(K, centres, extra_balls)``: a box minus ``n`` small balls, built in a loop."""
    box = pr.Box([offset - 10.0] * 2, [offset + 10.0] * 2)
    K = box
    centres, extra = [], []
    for i in range(n):
        c = offset + rng.uniform(-9, 9, 2)
        centres.append(c)
        if alternate and i % 2:
            e = offset + rng.uniform(-9, 9, 2)
            extra.append(e)
            K = (K - pr.Ball(c, R)) | pr.Ball(e, R)
        elif alternate:
            K = (K & box) - pr.Ball(c, R)
        else:
            K = K - pr.Ball(c, R)
    return K, np.array(centres), np.array(extra).reshape(-1, 2)


@pytest.fixture(scope="module")
def chain():
    return _chain(DEPTH, np.random.default_rng(0))


def _nearest_exit(x, centres):
    """The projection of ``x`` (inside exactly one hole, isolated) onto the chain set."""
    d = np.linalg.norm(centres - x, axis=1)
    k = int(np.argmin(d))
    assert d[k] < R and np.sort(d)[1] > 3 * R  # the test's own assumption
    c = centres[k]
    return c + R * (x - c) / d[k], R - d[k]


def test_the_chain_is_deep(chain):
    K, _, _ = chain
    assert depth(K) == DEPTH + 1


def test_membership_of_a_deep_chain(chain):
    K, centres, _ = chain
    rng = np.random.default_rng(1)
    P = np.vstack([rng.uniform(-10, 10, (200, 2)), centres[:50] + 0.5 * R])
    inside = (np.min(np.linalg.norm(P[:, None] - centres[None], axis=2), axis=1) >= R) & (
        np.abs(P).max(axis=1) <= 10)
    assert np.array_equal(K.contains(P), inside)
    cp = compile_set(K)
    assert cp is not None
    assert np.array_equal(cp.problem().violation(P) <= 1e-12, inside)


def test_deep_chain_is_projected_by_the_active_set_engine(chain):
    K, centres, _ = chain
    for k in (7, DEPTH // 2, DEPTH - 3):
        x = centres[k] + np.array([0.003, -0.002])
        try:
            y, d = _nearest_exit(x, centres)
        except AssertionError:
            continue  # this hole has a neighbour: not the test's case
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL
        assert r.stats["engine"] == "active-set"
        assert r.distance == pytest.approx(d, rel=1e-9)
        assert np.allclose(r.x, y, atol=1e-12)


def test_deep_chain_far_from_the_origin_goes_through_the_frame():
    K, centres, _ = _chain(DEPTH, np.random.default_rng(0), offset=1e7)
    fr = _frame.frame_of(K)
    assert fr is not None and np.all(np.abs(fr.o - 1e7) < 10)
    assert depth(fr.K) == DEPTH + 1
    x = centres[11] + np.array([0.003, -0.002])
    y, d = _nearest_exit(x, centres)
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(d, rel=1e-6)


def test_deep_chain_batch(chain):
    K, centres, _ = chain
    X = np.vstack([centres[3] + [0.002, 0.0], [0.5, 0.5], [20.0, 0.0]])
    b = pr.project_batch(K, X)
    assert all(s is pr.Status.OPTIMAL for s in b.status)
    assert b.distance[2] == pytest.approx(10.0)


def test_alternating_deep_set():
    K, centres, extra = _chain(DEPTH, np.random.default_rng(2), alternate=True)
    assert depth(K) > DEPTH
    # membership against the test's own description: the box minus every hole, with the union
    # balls added at their step (a union ball is removed again by the holes after it)
    rng = np.random.default_rng(3)
    P = rng.uniform(-10, 10, (50, 2))
    inside = np.ones(len(P), dtype=bool)
    j = 0
    for i in range(DEPTH):
        inside &= np.linalg.norm(P - centres[i], axis=1) >= R
        if i % 2:
            inside |= np.linalg.norm(P - extra[j], axis=1) <= R
            j += 1
    assert np.array_equal(K.contains(P), inside)
    r = pr.project(K, [0.3, 0.2])
    assert r.status is pr.Status.OPTIMAL and K.contains(r.x)
    # the normal form (the general engine's, with a metric) refuses, naming the depth
    with pytest.raises(pr.NotRepresentableError, match=r"\d+ levels deep"):
        pr.project(K, [0.3, 0.2], metric=np.eye(2))


def test_dict_equality_hash_repr_of_a_deep_chain(chain):
    K, centres, _ = chain
    # written as one intersection (associativity): the box, then the 5 000 complements in order
    d = K.to_dict()
    assert d["type"] == "intersection" and len(d["sets"]) == DEPTH + 1
    assert d["sets"][0]["type"] == "box"
    assert [c["type"] for c in d["sets"][1:]] == ["complement"] * DEPTH
    assert np.allclose([c["set"]["center"] for c in d["sets"][1:]], centres)
    K2, _, _ = _chain(DEPTH, np.random.default_rng(0))
    assert K2 == K and hash(K2) == hash(K)
    flat = pr.Intersection(pr.Box([-10.0] * 2, [10.0] * 2), *(~pr.Ball(c, R) for c in centres))
    assert flat == K and hash(flat) == hash(K)
    K3, _, _ = _chain(DEPTH, np.random.default_rng(9))
    assert K3 != K
    assert repr(K).startswith("Intersection(Intersection(")


def test_interchange_format_takes_a_long_chain_and_refuses_deep_alternations(chain):
    K, centres, _ = chain
    K2 = pr.from_json(K.to_json())  # a loop of differences is one intersection: depth 3
    assert K2 == K
    P = np.vstack([centres[:50] + 0.5 * R, np.random.default_rng(3).uniform(-10, 10, (50, 2))])
    assert np.array_equal(K2.contains(P), K.contains(P))
    # unions and intersections alternating all the way down cannot be opened: a typed error
    A, _, _ = _chain(200, np.random.default_rng(5), alternate=True)
    with pytest.raises(pr.FormatError, match=r"nested \d+ nodes deep"):
        A.to_json()
    with pytest.raises(pr.FormatError, match="nested deeper"):
        pr.from_dict(A.to_dict())


def test_cli_on_a_deep_document(tmp_path, monkeypatch, capsys):
    from proxreg.cli import main

    monkeypatch.chdir(tmp_path)
    leaf = json.dumps({"type": "ball", "center": [0.0, 0.0], "radius": 0.5})
    text = leaf
    for _ in range(DEPTH):  # written as text: json.dumps itself cannot nest this deep
        text = ('{"type": "difference", "sets": [' + text
                + ', {"type": "ball", "center": [0.1, 0.0], "radius": 0.01}]}')
    (tmp_path / "deep.json").write_text(text)
    (tmp_path / "out.txt").write_text("ORIGINAL\n")
    code = main(["project", "--set", "deep.json", "--point", "0.2,0.1", "--output", "out.txt"])
    err = capsys.readouterr().err
    assert code != 0 and "nested" in err and "Traceback" not in err
    assert (tmp_path / "out.txt").read_text() == "ORIGINAL\n"


def test_deep_chain_through_the_general_engine():
    """A metric sends the chain to the general engine (normal form: one piece, 1 000 holes)."""
    K, centres, _ = _chain(1000, np.random.default_rng(4))
    x = centres[500] + np.array([0.003, -0.002])
    y, d = _nearest_exit(x, centres)
    r = pr.project(K, x, metric=np.eye(2), time_limit=60)
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(d, rel=1e-7)
    assert np.allclose(r.x, y, atol=1e-9)
