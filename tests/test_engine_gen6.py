"""General engine: the same search at every scale, and the hard case of one hole.

A box minus a flat ellipsoid with the point on the ellipsoid's mid-plane (the hard case of the
trust-region problem: the single-hole floor's multiplier is exactly ``1/(2 w_max)`` and the
point has two answers, ± along the thin axis). The floor is exact there, but its boundary
point used to come from ``μ/(1 - 2μw_max)`` with no digits left: an incumbent 0.1 % too far,
and the search then needed up to thousands of nodes to find the answer, differently at every
scale (a 10-D case: 2 nodes at its own size, 273 scaled by 1e3, 4 662 scaled by 0.97).
The answer has a closed form in the ellipsoid's eigenbasis (independent of the engine).
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

import proxreg as pr

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
sys.path.insert(0, os.path.dirname(__file__))

from families import transform  # noqa: E402

VARIANTS = ((1.0, 0.0), (0.97, 0.0), (1e-3, 0.0), (1e3, 0.0), (1.0, 1e3))


def thin_hole(seed):
    """A box minus a flat ellipsoid, the point on its mid-plane; with the exact distance."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 11))
    V, _ = np.linalg.qr(rng.normal(size=(n, n)))
    semi = rng.uniform(0.3, 0.6) * rng.uniform(0.7, 1.0, size=n)
    semi[-1] = 10.0 ** rng.uniform(-5, -2)  # the thin axis V[:, -1]
    P = V @ np.diag(semi ** -2) @ V.T
    c = rng.uniform(-0.3, 0.3, size=n)
    a = rng.normal(size=n - 1)
    a *= rng.uniform(0.05, 0.8) / np.linalg.norm(a / semi[:-1])  # inside the ellipsoid
    x = c + V[:, :-1] @ a
    K = pr.Box(-np.ones(n), np.ones(n)) - pr.Ellipsoid(c, P)
    # min ‖u - a‖² s.t. Σ λ_i u_i² >= 1 in the eigenbasis (u_t = 0 at x): the multiplier is
    # 1/λ_t (the largest), u_i = a_i/(1 - λ_i/λ_t) off the thin axis, u_t from the boundary
    lam, lt = semi[:-1] ** -2, semi[-1] ** -2
    u = a / (1.0 - lam / lt)
    d = float(np.sqrt(np.sum((u - a) ** 2) + (1.0 - np.sum(lam * u * u)) / lt))
    return K, x, d


@pytest.mark.parametrize("seed", [101, 103, 104, 110, 115])
def test_thin_hole_on_its_mid_plane_is_exact_and_the_same_search_at_every_scale(seed):
    K0, x0, d0 = thin_hole(seed)
    nodes = []
    for s, t in VARIANTS:
        K, x = transform(K0, s, t), x0 * s + t
        r = pr.project(K, x, time_limit=30)
        assert r.status is pr.Status.OPTIMAL, (s, t, r.status)
        assert abs(r.distance / s - d0) <= 1e-7 * d0 + 1e-12, (s, t, r.distance / s, d0)
        assert r.lower_bound / s <= d0 * (1 + 1e-9) + 1e-12
        assert K.contains(r.x)
        nodes.append(r.nodes)
    # the floor closes the root at every scale (was 2 to 384 nodes, different per scale)
    assert max(nodes) <= 2 and len(set(nodes)) == 1, nodes


def test_floor_gives_both_answers_of_the_hard_case():
    """The single-hole floor: both mid-plane answers, each on the hole's boundary."""
    from proxreg.engine.options import validate_options
    from proxreg.engine.search import Search

    K, x, d = thin_hole(104)
    (piece,) = K.pieces
    (rc,) = piece.reverse
    lb, pts = Search((piece,), x, validate_options(K.dim)).bounds.floor(rc)
    assert d * (1 - 1e-9) <= lb <= d * (1 + 1e-9)  # exact (S-lemma), to rounding
    assert len(pts) >= 2
    near = [p for p in pts if abs(float(np.linalg.norm(p - x)) - d) <= 1e-9 * d]
    assert len(near) == 2  # ± along the thin axis
    assert np.linalg.norm(near[0] - near[1]) > d
    for p in near:
        assert abs(float(rc.value(p.reshape(1, -1))[0])) <= 1e-6


def _scale_cases():
    """Fixed general-engine cases: ties, an outside ellipsoid ∩ half-space, clusters."""
    from families import ellipsoid_cluster, ellipsoid_ties, outside_ellipsoid_halfspace
    from oracle import enclosing_ellipsoids

    out = {}
    for seed in (0, 3, 4):
        rng = np.random.default_rng(seed)
        out[f"ties-2d-{seed}"] = ellipsoid_ties(rng, 2)
        ellipsoid_ties(rng, 3)  # (the stream of the benchmark-like draw)
        out[f"halfspace-2d-{seed}"] = outside_ellipsoid_halfspace(rng, 2)
        out[f"cluster-3d-{seed}"] = ellipsoid_cluster(rng, 3, 6)
        out[f"enclosing-3d-{seed}"] = enclosing_ellipsoids(rng, 3, 6)
    return out


SCALE_CASES = ("ties-2d-0", "halfspace-2d-4", "cluster-3d-4", "enclosing-3d-3")


@pytest.mark.parametrize("name", SCALE_CASES)
def test_the_same_search_scaled_by_1e3_and_1e_3_and_shifted(name):
    """The frame scales a set by its size itself: ×1e3 and ×1e-3 run the base search.

    With the power of two nearest the size (1024 for ×1e3) the engine saw a set scaled by
    1000/1024, a different search (``enclosing-3d-3`` took 33/29/33 nodes at ×1/×1e-3/×1e3).
    Shifted by 1e3 the frame is centred and the search is the one of
    the set moved by its own centre: nearly the same. The distance agrees with SCIP's.
    """
    from oracle import scip_project

    K0, x0 = _scale_cases()[name]
    r0 = pr.project(K0, x0)
    assert r0.status is pr.Status.OPTIMAL
    _, ds, st = scip_project(K0, x0, time_limit=60, gap=1e-9)
    assert st in ("optimal", "gaplimit"), st
    assert abs(r0.distance - ds) <= 1e-6 * ds + 1e-9
    for s, t in ((1e-3, 0.0), (1e3, 0.0), (1.0, 1e3), (1e3, 1e3)):
        K, x = transform(K0, s, t), x0 * s + t
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL, (s, t)
        assert abs(r.distance / s - r0.distance) <= 1e-7 * r0.distance, (s, t)
        assert r.lower_bound <= r.distance
        if t == 0.0:
            assert r.nodes == r0.nodes, (s, r.nodes, r0.nodes)
        else:  # a centred frame: the set moved by its centre's rounding
            # (node counts are chaotic in the last bits: enclosing-3d-3 takes 23 nodes at its
            # own place and 33 shifted, where the search before the in-place node kernel
            # took 29 and 33)
            assert abs(r.nodes - r0.nodes) <= max(2, 0.5 * r0.nodes), (s, t, r.nodes, r0.nodes)


JSON_CORNER = {  # unseen5's json-corner-2d: box ∩ disc − polytope − PSD cylinder, x at the corner
    "set": {"type": "intersection", "sets": [
        {"type": "intersection", "sets": [
            {"type": "box", "lo": [-2.0, -2.0], "hi": [2.0, 2.0]},
            {"type": "quadratic", "Q": [[1.0, 0.0], [0.0, 1.0]], "q": [0.0, 0.0], "c": -4.5}]},
        {"type": "intersection", "sets": [
            {"type": "complement", "set": {"type": "polytope", "A": [
                [-0.4383524193044035, 0.8988031800622293], [0.8988031800622293, 0.4383524193044037],
                [0.4383524193044035, -0.8988031800622293],
                [-0.8988031800622293, -0.4383524193044037]],
                "b": [-0.8155518134431426, 0.7801723378705654, 1.6155518134431426,
                      0.019827662129434598]}},
            {"type": "complement", "set": {"type": "ellipsoid",
                                           "center": [-0.1665756116407482, 0.32367153723791664],
                                           "shape": [[2.9404846825483544, -4.431129285211204],
                                                     [-4.431129285211204, 6.677438878967355]]}}]}]},
    "x": [1.95, 1.95]}

ELLIPSE_MINUS_DISC = {  # unseen6's ellipsoid-minus-ball-2d: the answer where two curves cross
    "set": {"type": "intersection", "sets": [
        {"type": "ellipsoid", "center": [0.2888613525618326, -0.2680108135308639],
         "shape": [[1.2257327574157348, 0.40251084084346184],
                   [0.40251084084346184, 2.3366138736834112]]},
        {"type": "complement", "set": {"type": "ball",
                                       "center": [0.4550555840358059, -0.007972436782877845],
                                       "radius": 0.4}}]},
    "x": [0.5432850663884046, 0.1161867471752671]}


@pytest.mark.parametrize("case,most", [(JSON_CORNER, 20), (ELLIPSE_MINUS_DISC, 10)])
def test_an_answer_on_a_curved_leaf_gets_an_exclusion_ball(case, most):
    """The answer on a convex quadric ∩ a hole's boundary: its ball closes the boxes around it.

    Without a ball for pieces with a curved leaf (and for the overlapping pieces of a
    polytope's complement that hold the same answer) the boxes around it were split down to
    the gap: 72–76 and 19–27 nodes at ×1/×1e-3/×1e3/+1e3.
    """
    from oracle import scip_project

    K0, x0 = pr.from_dict(case["set"]), np.array(case["x"])
    _, ds, st = scip_project(K0, x0, time_limit=60, gap=1e-9)
    assert st in ("optimal", "gaplimit"), st
    for s, t in ((1.0, 0.0), (1e-3, 0.0), (1e3, 0.0), (1.0, 1e3)):
        K, x = transform(K0, s, t), x0 * s + t
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL, (s, t)
        assert abs(r.distance / s - ds) <= 1e-6 * ds, (s, t, r.distance / s, ds)
        assert r.lower_bound <= r.distance
        assert r.nodes <= most, (s, t, r.nodes)


def test_exclusion_ball_with_a_curved_leaf_holds_on_samples():
    """No point of the piece within ρ0 of the answer is closer than the ball's claim."""
    from proxreg.engine.incumbents import exclusion_ball
    from proxreg.engine.oracle import Metric

    K, x = pr.from_dict(ELLIPSE_MINUS_DISC["set"]), np.array(ELLIPSE_MINUS_DISC["x"])
    r = pr.project(K, x)
    (piece,) = K.pieces
    assert piece.curved and piece.reverse
    out = exclusion_ball(piece, Metric(x, None), r.x)
    assert out is not None
    rho, q = out
    assert 0 < rho and q <= 0.5 * r.distance ** 2 * (1 + 1e-9)
    rng = np.random.default_rng(7)
    Y = r.x + rho * rng.uniform(-1, 1, size=(20000, 2)) / np.sqrt(2)
    inside = K._violation(Y) <= 0.0
    assert inside.sum() > 100
    d2 = 0.5 * np.sum((Y[inside] - x) ** 2, axis=1)
    assert d2.min() >= q - 1e-12
