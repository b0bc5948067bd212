"""The normal form at depth: built without recursion, the same set, refused only past its limit.

``K = (K - E_i) | pad_i`` in a loop alternates unions and intersections ``2m`` times; the
normal form (the general engine's) was built by recursion and refused more than 150
alternations. Checked here: its pieces' union against the set's own membership on sampled
points, at depths past the old limit, for random trees and for such loops, and the typed
refusal past :data:`proxreg.normal_form.MAX_NESTING`.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import proxreg as pr
from proxreg import normal_form as NF

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import soak  # noqa: E402


def pieces_contain(pieces, P, tol=1e-12):
    v = np.min(np.stack([pc.violation(P) for pc in pieces]), axis=0)
    return v <= tol


def carve(m, rng, n=2):
    K = pr.Box(-5 * np.ones(n), 5 * np.ones(n))
    for _ in range(m):
        c = rng.uniform(-4, 4, n)
        A = rng.normal(size=(n, n))
        K = (K - pr.Ellipsoid(c, A @ A.T + 0.5 * np.eye(n))) | pr.Box(c - 0.3, c + 0.3)
    return K


@pytest.mark.parametrize("m", [3, 80])
def test_the_pieces_of_an_alternating_loop_are_the_set(m):
    rng = np.random.default_rng(m)
    K = carve(m, rng)
    pcs = NF.normal_form(K)
    assert len(pcs) == m + 1  # the box minus every ellipse, and each pad minus the later ones
    P = rng.uniform(-5.5, 5.5, (800, 2))
    inside = K.contains(P)
    assert 0 < inside.sum() < len(P)
    assert np.array_equal(pieces_contain(pcs, P), inside)
    labels = [pc.label for pc in pcs]
    assert len(set(labels)) == len(labels)


def test_the_pieces_of_random_trees_are_the_sets():
    rng = np.random.default_rng(77)
    for _ in range(40):
        n = int(rng.integers(1, 4))
        K = pr.Box(-3 * np.ones(n), 3 * np.ones(n)) & soak.tree(rng, n, 3)
        P = rng.uniform(-3.3, 3.3, (3000, n))
        assert np.array_equal(pieces_contain(NF.normal_form(K), P), K.contains(P))


def test_past_the_limit_the_refusal_is_typed_and_names_the_depth():
    K = carve(NF.MAX_NESTING // 2 + 1, np.random.default_rng(0))
    with pytest.raises(pr.NotRepresentableError, match=r"\d+ levels deep"):
        NF.normal_form(K)


def test_eighty_carved_ellipses_in_a_metric():
    # the general engine (a metric sends it there) answers the 160-deep loop: at most the
    # nearest sampled member, and a member
    rng = np.random.default_rng(5)
    K = carve(80, rng)
    x = np.array([0.3, -0.2])
    W = np.array([[2.0, 0.3], [0.3, 1.0]])
    r = pr.project(K, x, metric=W, time_limit=60)
    assert r.status is pr.Status.OPTIMAL
    assert float(np.min([pc.violation(r.x[None])[0] for pc in NF.normal_form(K)])) <= 1e-7
    P = rng.uniform(-5, 5, (20000, 2))
    P = P[K.contains(P)]
    D = P - x
    best = float(np.sqrt(np.min(np.einsum("ij,jk,ik->i", D, W, D))))
    assert r.distance <= best + 1e-9
