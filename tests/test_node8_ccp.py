"""General engine: the inner approximation (CCP) that finds incumbents, on pieces with holes.

What changed and what these tests hold it to:

* a point inside two overlapping holes, pushed out of each radially, can give linearisations
  that exclude each other (an empty inner approximation): the run then starts again from where
  the ray from x through the point leaves every hole (:func:`ray_exit`) — checked against a
  dense scan of the ray;
* :func:`linearised_rows` with its per-piece data — checked against the formula written out
  here, and for the property that makes it an *inner* approximation: every point satisfying
  the rows satisfies every reverse constraint;
* a run whose round improved the incumbent goes on; a run stops early only when it is more
  than 1 % above the incumbent and its geometric extrapolation says so (:func:`_limit_above`);
  a root run ending within 1 % is polished to a KKT point (the second answer of a tie);
* the QP of a round on a piece without curved leaves is called in place — checked to give the
  convex solver's point;
* whole projections of ties and clusters at fresh seeds against SCIP (same distance), with the
  second answer of a mirror tie found at the root.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

import proxreg as pr
from proxreg.engine import incumbents as I
from proxreg.engine.options import default_options
from proxreg.engine.search import Search
from proxreg.normal_form import normal_form

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
sys.path.insert(0, os.path.dirname(__file__))

from families import ellipsoid_ties, enclosing_ellipsoids, transform  # noqa: E402
from oracle import member_violation, rotated_spd, scip_project  # noqa: E402


def _pieces(seed: int):
    """Pieces with reverse constraints: ellipsoid clusters, ties, a ball and a cylinder."""
    rng = np.random.default_rng(seed)
    sets = []
    for n in (2, 3, 5):
        sets.append(enclosing_ellipsoids(rng, n, 6)[0])
        sets.append(ellipsoid_ties(rng, n)[0])
        cyl = np.diag([1.0] * (n - 1) + [0.0]) / 0.6**2
        sets.append(pr.Box(-3 * np.ones(n), 3 * np.ones(n)) - pr.Ball(rng.normal(size=n) * 0.3, 1.0)
                    - pr.Ellipsoid(rng.normal(size=n) * 0.3, cyl)
                    - pr.Ellipsoid(rng.normal(size=n) * 0.3, rotated_spd(rng, n, 0.3, 0.9)))
    out = []
    for K in sets:
        out += [pc for pc in normal_form(K) if pc.reverse]
    return out


def _g(piece, y):
    """Every reverse constraint's value at ``y``, from the constraints themselves."""
    return np.array([float(rc.value(y.reshape(1, -1))[0]) for rc in piece.reverse])


def _reference_rows(piece, y):
    """The linearisation written out constraint by constraint (the radial push included)."""
    G, h = [], []
    for rc in piece.reverse:
        at = y
        if float(rc.value(y.reshape(1, -1))[0]) < 0 and not rc.has_linear_part and rc.c0 < 0:
            at = I.boundary_point(rc, y)
        gr = rc.gradient(at)
        if not np.any(gr):
            return None, None
        G.append(-gr)
        h.append(float(rc.value(at.reshape(1, -1))[0]) - float(gr @ at))
    return np.array(G), np.array(h)


@pytest.mark.parametrize("seed", [801, 802])
def test_linearised_rows_match_the_formula_and_lie_inside_every_hole(seed):
    rng = np.random.default_rng(seed)
    for piece in _pieces(seed):
        data = I.linear_data(piece)
        for _ in range(40):
            y = rng.normal(size=piece.dim) * rng.choice([0.02, 0.3, 1.0, 3.0])
            G, h = I.linearised_rows(piece, y, data)
            Gr, hr = _reference_rows(piece, y)
            if Gr is None:
                assert G is None
                continue
            sc = 1.0 + np.abs(Gr).max() + np.abs(hr).max()
            assert np.abs(G - Gr).max() <= 1e-9 * sc
            assert np.abs(h - hr).max() <= 1e-9 * sc
            # inner approximation: points of the rows are outside every hole
            P = y + rng.normal(size=(400, piece.dim)) * rng.choice([0.05, 0.5, 2.0])
            P = P[np.all(P @ G.T <= h, axis=1)]
            for p in P[:60]:
                g = _g(piece, p)
                assert g.min() >= -1e-9 * (1.0 + np.abs(g).max())


@pytest.mark.parametrize("seed", [803, 804])
def test_ray_exit_is_the_first_point_of_the_ray_outside_every_hole(seed):
    rng = np.random.default_rng(seed)
    checked = 0
    for piece in _pieces(seed):
        for _ in range(30):
            x = rng.normal(size=piece.dim) * 0.3
            y = x + rng.normal(size=piece.dim) * rng.choice([0.05, 0.3, 1.0])
            ye = I.ray_exit(piece, x, y)
            assert ye is not None  # bounded holes: every ray leaves them
            d = y - x
            t = float((ye - x) @ d / (d @ d))
            assert t >= 1.0 - 1e-12
            assert np.allclose(ye, x + t * d, rtol=0, atol=1e-12 * (1 + np.abs(ye).max()))
            g = _g(piece, ye)
            assert g.min() >= -1e-9 * (1.0 + np.abs(g).max())
            # a dense scan of [1, t): every point of it lies in some hole
            ts = np.linspace(1.0, t, 2001)[:-1]
            inside = [(_g(piece, x + s * d).min() < 0) for s in ts[:: 10]]
            assert all(inside[1:]) or t == 1.0
            if t > 1.0:
                checked += 1
    assert checked > 20


def test_ray_exit_refuses_a_ray_that_never_leaves_a_hole():
    # a cylinder along e_2: the ray along its axis stays inside it
    K = pr.Box(-3 * np.ones(2), 3 * np.ones(2)) - pr.Ellipsoid(np.zeros(2), np.diag([1.0, 0.0]))
    piece = [pc for pc in normal_form(K) if pc.reverse][0]
    assert I.ray_exit(piece, np.zeros(2), np.array([0.0, 0.5])) is None
    ye = I.ray_exit(piece, np.zeros(2), np.array([0.5, 0.0]))
    assert ye is not None and abs(ye[0] - 1.0) <= 1e-8 and ye[1] == 0.0


def test_limit_above_extrapolates_only_clearly_converging_runs():
    # decrements 0.1 then 0.03 (ratio 0.3): the extrapolated limit is 0.87 - 0.03·0.3/0.7
    d = [1.0, 0.9, 0.87]
    assert I._limit_above(*d, bound=0.5)
    # the same run, the bound above its limit (0.87 - 0.03·0.3/0.7 = 0.857...)
    assert not I._limit_above(*d, bound=0.86)
    # decrements that do not halve: no verdict (the run may speed up)
    assert not I._limit_above(1.0, 0.9, 0.85, bound=0.1)
    # already at or below the bound: never stop
    assert not I._limit_above(1.0, 0.5, 0.45, bound=0.45)
    assert not I._limit_above(math.inf, 1.0, 0.9, bound=0.1)


def _search(K, x):
    return Search(normal_form(K), np.asarray(x, float), default_options())


@pytest.mark.parametrize("seed", [805])
def test_the_in_place_round_gives_the_convex_solvers_point(seed):
    rng = np.random.default_rng(seed)
    compared = 0
    for piece_set in (enclosing_ellipsoids(rng, 3, 6), ellipsoid_ties(rng, 2)):
        K, x = piece_set
        s = _search(K, x)
        for k, piece in enumerate(s.pieces):
            if not piece.reverse or piece.curved:
                continue
            for _ in range(25):
                y = x + rng.normal(size=x.size) * 0.4
                G, h = I.linearised_rows(piece, y)
                if G is None:
                    continue
                res = s.convex.solve(k, G, h, certify=False)
                yp = s.inner._solve(k, G, h)
                if res.status != "ok":
                    assert yp is None
                    continue
                assert yp is not None
                assert np.array_equal(yp, res.y)
                compared += 1
    assert compared >= 20


@pytest.mark.parametrize("seed,n", [(806, 2), (807, 2), (808, 3), (809, 3)])
def test_ties_against_scip_both_answers_found_at_the_root(seed, n):
    rng = np.random.default_rng(seed)
    K, x = ellipsoid_ties(rng, n)
    for s in (1.0, 1e3):
        Ks, xs = (K, x) if s == 1.0 else (transform(K, s, 0.0), x * s)
        r = pr.project(Ks, xs)
        assert r.status is pr.Status.OPTIMAL
        assert member_violation(Ks, r.x).max() <= 1e-7 * s
        if s == 1.0:
            _, d_ref, st = scip_project(K, x, time_limit=20, gap=1e-7)
            assert st in ("optimal", "gaplimit")
            assert abs(r.distance - d_ref) <= 1e-6 * (1.0 + d_ref)
            d0 = r.distance
        else:
            assert abs(r.distance - s * d0) <= 1e-6 * s * (1.0 + d0)
    # the mirror image of the answer is the other answer: the root's runs find both
    found = []
    orig = Search._expand

    def first_node(self, node, heap, seq):
        if not found:
            found.append(len(self.incumbent.ties) + (self.incumbent.y is not None))
        return orig(self, node, heap, seq)

    Search._expand = first_node
    try:
        pr.project(K, x)
    finally:
        Search._expand = orig
    assert not found or found[0] >= 2


@pytest.mark.parametrize("seed", [810, 811])
def test_clusters_against_scip(seed):
    rng = np.random.default_rng(seed)
    for n in (2, 3):
        K, x = enclosing_ellipsoids(rng, n, int(rng.integers(6, 10)))
        r = pr.project(K, x)
        _, d_ref, st = scip_project(K, x, time_limit=20, gap=1e-7)
        assert r.status is pr.Status.OPTIMAL
        assert member_violation(K, r.x).max() <= 1e-7
        if st in ("optimal", "gaplimit"):
            assert abs(r.distance - d_ref) <= 1e-6 * (1.0 + d_ref)
        assert r.distance <= d_ref * (1 + 1e-6) + 1e-9  # never worse than SCIP's point


def test_an_incumbent_replaced_by_a_hair_becomes_a_tie():
    """The second answer of a tie polished a hair closer replaces the incumbent: the first
    answer stays a tie (and gets its own exclusion ball), a clearly worse one does not."""
    from proxreg.engine.oracle import Metric
    rng = np.random.default_rng(812)
    K, x = ellipsoid_ties(rng, 2)
    pieces = [pc for pc in normal_form(K) if pc.reverse]
    r = pr.project(K, x)
    y1 = r.x
    y2 = -y1 * (1.0 - 1e-12)  # the mirror answer, a hair closer to x = 0
    assert max(member_violation(K, y1).max(), member_violation(K, y2).max()) <= 1e-9
    inc = I.Incumbent(pieces, Metric(x, None), 1e-9)
    assert inc.offer(0, y1)
    assert inc.offer(0, y2)  # better: the new incumbent
    assert np.array_equal(inc.y, y2)
    assert len(inc.ties) == 1 and np.array_equal(inc.ties[0][1], y1)
    inc2 = I.Incumbent(pieces, Metric(x, None), 1e-9)
    far = y1 * 1.01  # feasible (outside both holes, inside the box) and 1 % farther
    assert member_violation(K, far).max() <= 0
    assert inc2.offer(0, far)
    assert inc2.offer(0, y2)
    assert inc2.ties == []


@pytest.mark.parametrize("seed", [813, 814])
def test_the_incumbents_violation_is_the_pieces(seed):
    """The incumbent's feasibility check (stacked frames) gives ``Piece.violation``'s value:
    clusters, ties, balls and cylinders, pieces with disjunctions (a hole or a half-space),
    points inside, outside and on boundaries."""
    from proxreg.engine.oracle import Metric
    rng = np.random.default_rng(seed)
    pieces = _pieces(seed)
    n = 2
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n))
    for _ in range(4):
        c = rng.uniform(-0.5, 0.5, n)
        a = rng.normal(size=n)
        K = K & (pr.Complement(pr.Ellipsoid(c, rotated_spd(rng, n, 0.2, 0.6)))
                 | pr.Halfspace(a, float(a @ c) - 0.1))
    pieces += list(normal_form(K))
    checked = 0
    for k in range(len(pieces)):
        inc = I.Incumbent(pieces, Metric(np.zeros(pieces[k].dim), None), 1e-9)
        for _ in range(30):
            y = rng.normal(size=pieces[k].dim) * rng.choice([0.05, 0.5, 2.0])
            ref = float(pieces[k].violation(y.reshape(1, -1))[0])
            got = inc.violation(k, y)
            assert abs(got - ref) <= 1e-12 * (1.0 + abs(ref)), (got, ref)
            checked += 1
        if pieces[k].reverse:  # a boundary point of a hole: g = 0 exactly counts as 0
            yb = I.boundary_point(pieces[k].reverse[0], rng.normal(size=pieces[k].dim) * 0.01)
            if yb is not None:
                ref = float(pieces[k].violation(yb.reshape(1, -1))[0])
                assert abs(inc.violation(k, yb) - ref) <= 1e-12 * (1.0 + abs(ref))
    assert checked > 300
