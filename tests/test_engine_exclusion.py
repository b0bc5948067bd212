"""Local certificates of the general engine near a crease of ellipsoid holes.

- :func:`~proxreg.engine.incumbents.polish_kkt` (Newton on the active KKT system) and
  :func:`~proxreg.engine.incumbents.exclusion_ball` (no feasible point within ``ρ0`` of a KKT
  point is closer): the ball's claim is checked by SCIP on ``K ∩ ball`` and by dense samples;
- the slab products of a rotated node box in the Lagrangian
  (:meth:`~proxreg.engine.reverse.ReverseBounds.lagrangian` with ``frame``): the bound, at
  multipliers where ``W - 2Σμ_jQ_j`` is indefinite, never exceeds SCIP's minimum over the box;
- whole projections where the rotated frame and the balls engage, against SCIP.
"""

import numpy as np
import pytest
from oracle import enclosing_ellipsoids, scip_project  # noqa: E402

import proxreg as pr
from proxreg.engine.incumbents import exclusion_ball, polish_kkt
from proxreg.engine.options import validate_options
from proxreg.engine.oracle import Metric
from proxreg.engine.search import Node, Search


def _answer(seed, n, k, metric=None):
    K, x = enclosing_ellipsoids(np.random.default_rng(seed), n, k)
    r = pr.project(K, x, metric=metric)
    assert r.status is pr.Status.OPTIMAL
    return K, x, r


@pytest.mark.parametrize("seed,n,k", [(3, 2, 7), (4, 3, 6), (12, 3, 5)])
def test_polished_point_is_a_kkt_point_and_its_exclusion_ball_holds_against_scip(seed, n, k):
    K, x, r = _answer(seed, n, k)
    (piece,) = K.pieces
    metric = Metric(x, None)
    yp = polish_kkt(piece, metric, r.x)
    assert yp is not None
    assert K.contains(yp, tol=1e-9)
    assert abs(np.linalg.norm(yp - x) - r.distance) <= 1e-7 * r.distance
    out = exclusion_ball(piece, metric, yp)
    assert out is not None
    rho, q = out
    assert 0 < rho < 1 and q <= 0.5 * float((yp - x) @ (yp - x))
    # the claim uses only the constraints active at the point: check it on the set they make
    # alone (other holes dropped, no box), where closer points exist outside the ball
    vals = piece.reverse_values(yp) / piece.reverse_scales2
    act = [rc for rc, v in zip(piece.reverse, vals, strict=True) if abs(v) <= 1e-6]
    assert len(act) >= 2
    KA = pr.Intersection(*[pr.Complement(pr.Quadratic(rc.Q, rc.q, rc.c)) for rc in act])
    _, d_ball, st = scip_project(KA & pr.Ball(yp, rho), x, time_limit=60, gap=1e-9)
    assert st in ("optimal", "gaplimit"), st
    # SCIP's feasibility tolerance is 1e-10 here: compare in relative 1e-8
    assert d_ball >= np.sqrt(2.0 * q) * (1 - 1e-8), (d_ball, np.sqrt(2 * q))
    # and dense samples of the ball, crowded towards its centre
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((60_000, n))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    Y = yp + u * (rho * rng.uniform(size=(60_000, 1)) ** 3)
    inside = KA.contains(Y, tol=0.0)
    assert inside.sum() > 100
    assert np.all(0.5 * np.sum((Y[inside] - x) ** 2, axis=1) >= q - 1e-14)


def test_no_exclusion_ball_without_strict_complementarity():
    """A point on one hole's surface that is not its local closest point gets no ball."""
    n = 2
    K = pr.Box(-3 * np.ones(n), 3 * np.ones(n)) - pr.Ellipsoid(np.zeros(n), np.diag([1.0, 4.0]))
    (piece,) = K.pieces
    x = np.zeros(n)
    y = np.array([np.cos(0.3), 0.5 * np.sin(0.3)])  # on the surface, gradient not along y - x
    assert exclusion_ball(piece, Metric(x, None), y) is None


@pytest.mark.parametrize("seed", range(4))
def test_slab_product_lagrangian_never_exceeds_scip_over_a_rotated_box(seed):
    rng = np.random.default_rng(100 + seed)
    n = 2 + seed % 2
    K, x = enclosing_ellipsoids(rng, n, 5)
    (piece,) = K.pieces
    S = Search((piece,), x, validate_options(n))
    R, _ = np.linalg.qr(rng.standard_normal((n, n)))
    c = R.T @ (x + rng.normal(size=n) * 0.4)
    w = rng.uniform(0.05, 0.4, n)
    lo, hi = c - w, c + w
    Gx = np.vstack([R.T, -R.T])
    hx = np.concatenate([hi, -lo])
    # multipliers large enough that W - 2Σμ_jQ_j is indefinite: only slab products help
    Qs = piece.reverse_quadratics[0]
    lam = np.array([np.linalg.eigvalsh(Q)[-1] for Q in Qs])
    mu = rng.uniform(0.3, 1.0, len(Qs)) / lam
    H = np.eye(n) - 2.0 * np.tensordot(mu, Qs, axes=1)
    assert np.linalg.eigvalsh(H)[0] < 0
    axes = np.ones(n, dtype=bool)
    out = S.bounds.lagrangian(0, Gx, hx, mu, np.inf, (R, lo, hi, axes))
    assert S.bounds.lagrangian(0, Gx, hx, mu, np.inf) is None  # no bound without the slabs
    assert out is not None
    bound = out[0]
    box = pr.Polytope(Gx, hx)
    _, d, st = scip_project(K & box, x, time_limit=60, gap=1e-9)
    if st == "infeasible":
        return  # any bound is valid for an empty box
    assert st in ("optimal", "gaplimit"), st
    assert bound <= 0.5 * d**2 * (1 + 1e-9) + 1e-12


@pytest.mark.parametrize("seed,n,k", [(21, 3, 8), (5, 2, 9)])
def test_projections_through_the_rotated_frame_agree_with_scip(seed, n, k):
    K, x, r = _answer(seed, n, k)
    _, d, st = scip_project(K, x, time_limit=120, gap=1e-8)
    assert st in ("optimal", "gaplimit"), st
    assert abs(r.distance - d) <= 1e-6 * d + 1e-8
    assert r.lower_bound <= d * (1 + 1e-8)
    assert K.contains(r.x, tol=1e-9)


def test_rotated_frame_engages_on_a_crease():
    """The answer where two holes cross: the engine picks the rotated frame (white box)."""
    K, x = enclosing_ellipsoids(np.random.default_rng(788), 4, 6)
    (piece,) = K.pieces
    S = Search((piece,), x, validate_options(4))
    r = S.run()
    assert r.status is pr.Status.OPTIMAL
    rot = S._rot.get(0)
    assert rot is not None and rot["axes"].any()
    R = rot["R"]
    assert np.allclose(R.T @ R, np.eye(4), atol=1e-12)


@pytest.mark.parametrize("n", [2, 3])
def test_a_tie_of_mirror_holes_gets_a_ball_at_each_answer_and_agrees_with_scip(n):
    """Two mirror-image holes, the point midway: two equal answers (±y*)."""
    from oracle import rotated_spd  # noqa: E402

    rng = np.random.default_rng(40 + n)
    S_ = rotated_spd(rng, n, 0.4, 0.8)
    e = np.zeros(n)
    e[0] = 0.3
    K = pr.Box(-2 * np.ones(n), 2 * np.ones(n)) - pr.Ellipsoid(e, S_) - pr.Ellipsoid(-e, S_)
    x = np.zeros(n)
    (piece,) = K.pieces
    S = Search((piece,), x, validate_options(n))
    r = S.run()
    assert r.status is pr.Status.OPTIMAL
    centres = [b[1] for b in S._balls]
    # a ball at the answer and one at its mirror image
    assert any(np.allclose(c, r.x, atol=1e-7) for c in centres)
    assert any(np.allclose(c, -r.x, atol=1e-7) for c in centres)
    _, d, st = scip_project(K, x, time_limit=60, gap=1e-9)
    assert st in ("optimal", "gaplimit"), st
    assert abs(r.distance - d) <= 1e-7 * d
    assert r.lower_bound <= d * (1 + 1e-8)


def _halfspace_case(seed, n, s):
    """``outside_ellipsoid_halfspace`` scaled by ``s``, its certified answer and its piece."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from families import outside_ellipsoid_halfspace, transform

    K, x = outside_ellipsoid_halfspace(np.random.default_rng(seed), n)
    K, x = transform(K, s, 0.0), x * s
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    (piece,) = K.pieces
    return K, x, r, piece


@pytest.mark.parametrize("seed,n", [(6, 2), (1, 3), (7, 3), (8, 3), (0, 4)])
def test_exclusion_ball_next_to_a_face_scales_with_the_set_and_holds_against_scip(seed, n):
    """A hole's constraint (units of length²) and a face (unit gradient) active together.

    The radius must scale with the set (it mixed the two constraints' units: at ×1e3 and
    ×1e-3 it was several hundred times smaller, relative, than at ×1); the claim is checked
    by SCIP on the active constraints alone intersected with the ball, and by dense samples.
    """
    rhos = []
    for s in (1e-3, 1.0, 1e3):
        K, x, r, piece = _halfspace_case(seed, n, s)
        metric = Metric(x, None)
        yp = polish_kkt(piece, metric, r.x)
        yp = r.x if yp is None else yp
        a, b = piece.G[0], piece.h[0]
        assert abs(a @ yp - b) <= 1e-9 * (s + abs(b))  # the answer is on the face
        out = exclusion_ball(piece, metric, yp)
        if out is None:
            rhos.append(None)
            continue
        rhos.append(out[0] / s)
        if s != 1.0:
            continue
        rho, q = out
        rc = piece.reverse[0]
        assert abs(rc.value(yp.reshape(1, -1))[0]) <= 1e-9 * rc.scale**2
        KA = pr.Complement(pr.Quadratic(rc.Q, rc.q, rc.c)) & pr.Halfspace(a, b)
        _, d_ball, st = scip_project(KA & pr.Ball(yp, rho), x, time_limit=60, gap=1e-9)
        assert st in ("optimal", "gaplimit"), st
        assert d_ball >= np.sqrt(2.0 * q) * (1 - 1e-8), (d_ball, np.sqrt(2 * q))
        rng = np.random.default_rng(seed)
        u = rng.standard_normal((40_000, n))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        Y = yp + u * (rho * rng.uniform(size=(40_000, 1)) ** 3)
        inside = KA.contains(Y, tol=0.0)
        assert np.all(0.5 * np.sum((Y[inside] - x) ** 2, axis=1) >= q - 1e-14)
    assert rhos[1] is not None
    assert rhos[0] is not None and rhos[2] is not None
    assert abs(rhos[0] - rhos[1]) <= 1e-6 * rhos[1] and abs(rhos[2] - rhos[1]) <= 1e-6 * rhos[1]


def test_exclusion_ball_at_a_corner_of_linear_faces_is_finite_and_holds():
    """Only faces active (no curvature, no cross terms): the radius bound is μσ/1e-300 and its
    square overflowed (an OverflowError out of ``project``, found by a random-tree soak). The
    ball is capped; its claim still holds by sampling, and the projection agrees with SCIP."""
    n = 2
    K = pr.Box(-np.ones(n), np.ones(n)) - pr.Ball(np.full(n, 5.0), 1.0)
    (piece,) = K.pieces
    x = np.array([2.0, 3.0])
    y = np.ones(n)  # the corner: both faces active, multipliers (1, 2)
    out = exclusion_ball(piece, Metric(x, None), y)
    assert out is not None
    rho, q = out
    assert np.isfinite(rho) and np.isfinite(q) and rho > 0
    assert q <= 0.5 * float((y - x) @ (y - x))
    rng = np.random.default_rng(0)
    Y = y + rng.uniform(-1, 1, (20_000, n)) * np.array([[2.0, 2.0]])
    inside = K.contains(Y, tol=0.0) & (np.linalg.norm(Y - y, axis=1) <= rho)
    assert inside.sum() > 100
    assert np.all(0.5 * np.sum((Y[inside] - x) ** 2, axis=1) >= q - 1e-14)
    r = pr.project(K, x)
    _, d, st = scip_project(K, x, time_limit=30)
    assert r.status is pr.Status.OPTIMAL and st == "optimal"
    assert abs(r.distance - d) <= 1e-7 * d


def _ties_piece(seed):
    """``benchmarks/families.ellipsoid_ties`` drawn as ``benchmarks``' fresh-instance scripts
    draw it (the dimension first), its piece and point."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from families import ellipsoid_ties

    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    K, x = ellipsoid_ties(rng, n)
    (piece,) = K.pieces
    return K, x, piece


@pytest.mark.parametrize("seed,rotated", [(5009, False), (5002, True), (5000, True),
                                          (5004, False)])
def test_ball_rows_keep_every_point_of_the_node_outside_the_ball(seed, rotated):
    """The secant row that leaves an exclusion ball out of a node's relaxation.

    Sampled points of the node's box (in the rotated frame's coordinates ``u = Rᵀy`` when
    the piece has one) that lie outside the ball satisfy every row; some points inside the
    ball do not (the row cuts); the ball's part of the node is settled in the ledger with
    the ball's bound.
    """
    K, x, piece = _ties_piece(seed)
    n = x.size
    S = Search((piece,), x, validate_options(n))
    rng = np.random.default_rng(seed)
    if rotated:
        R, _ = np.linalg.qr(rng.standard_normal((n, n)))
        S._rot[0] = S._rotation_data(0, R, np.arange(n) < 1, np.zeros(2))
    else:
        R = np.eye(n)
        S._rot[0] = None
    S.incumbent.d = 0.5
    rho = 0.1
    c = rng.uniform(-0.5, 0.5, n)
    q = 0.5 * 0.5 ** 2  # the ball's bound: the incumbent's distance
    S._balls = [(0, c, rho, q)]
    cu = R.T @ c
    checked = cut = 0
    for _ in range(20):
        # a box of u overlapping the ball, without its centre or with it
        lo = cu + rng.uniform(-2.0, 0.5, n) * rho
        hi = lo + rng.uniform(0.3, 3.0, n) * rho
        gap = np.clip(cu, lo, hi) - cu
        out = S._balls_in_node(0, Node(0.3, 0, 0, None, 1), (lo, hi))
        if float(gap @ gap) >= rho * rho:
            assert out is None  # the box misses the ball
            continue
        G, h = out
        U = lo + rng.uniform(size=(4000, n)) * (hi - lo)
        Y = U @ R.T
        outside = np.linalg.norm(U - cu, axis=1) >= rho
        assert np.all(Y[outside] @ G.T <= h + 1e-12)
        checked += int(outside.sum())
        cut += int(np.any(Y[~outside] @ G.T > h + 1e-12))
    assert checked > 1000 and cut > 0
    assert S.ledger.settled <= 0.5


@pytest.mark.parametrize("seed", [5009, 5013])
@pytest.mark.parametrize("root_polish", [True, False])
def test_a_tie_found_by_the_probe_gets_a_ball_at_each_answer_and_agrees_with_scip(
        seed, root_polish, monkeypatch):
    """Mirror-image holes of ``ellipsoid_ties``: the second answer is found at the root (a
    run of the inner approximation ending near the incumbent, polished by Newton on the KKT
    system) or, without that polish, by a tie probe (the inner approximation from a node's
    Lagrangian minimiser, then Newton); both answers get a ball, and the certified distance
    is SCIP's."""
    from proxreg.engine import incumbents as inc_mod
    from proxreg.engine import search as search_mod
    if not root_polish:  # the root's runs as they were: stopped once 0.1 % above the incumbent
        monkeypatch.setattr(inc_mod, "POLISH_BAND", -1.0)
        monkeypatch.setattr(inc_mod, "TIE_BAND", -1.0)
        monkeypatch.setattr(inc_mod, "_limit_above", lambda d0, d1, d2, bound: d2 > bound)
        # and the node boxes not cut by their Lagrangians (with the cuts the search is short
        # enough that a node's inner approximation may find the tie before any probe runs)
        monkeypatch.setattr(search_mod, "DUAL_BOX", False)
    K, x, piece = _ties_piece(seed)
    S = Search((piece,), x, validate_options(x.size))
    r = S.run()
    assert r.status is pr.Status.OPTIMAL
    if not root_polish:
        assert S.tie_probes >= 1
    centres = [b[1] for b in S._balls]
    assert any(np.allclose(c, r.x, atol=1e-7) for c in centres)
    assert any(np.allclose(c, -r.x, atol=1e-7) for c in centres)
    _, d, st = scip_project(K, x, time_limit=60, gap=1e-7)
    assert st in ("optimal", "gaplimit"), st
    assert abs(r.distance - d) <= 1e-6 * d
    assert r.lower_bound <= d * (1 + 1e-8)
