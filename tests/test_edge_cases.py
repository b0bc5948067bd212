"""One exact test per edge case of :func:`proxreg.project` and :func:`proxreg.project_batch`."""

import math
import re

import numpy as np
import pytest

import proxreg as pr

BOX_MINUS_BALL = pr.Box([-1.0, -1.0], [1.0, 1.0]) - pr.Ball([0.0, 0.0], 0.5)

# a box minus six overlapping holes in 3-D (from the adversarial sweep): it needs real branching
HARD = (pr.Box([-1.5, -1.5, -1.5], [1.5, 1.5, 1.5])
        - pr.Ellipsoid([0.21224492148870389, 0.38484668290283197, 0.20784659377537507],
                       [[1.9955625147785425, -1.0377755308547467, 3.7251228606149938],
                         [-1.0377755308547467, 11.342653777563052, 0.3071545043521404],
                         [3.7251228606149938, 0.3071545043521404, 12.200893144317646]])
        - pr.Ball([-0.3304548728862235, -0.4850833255503985, -0.4332211614035421],
                  0.5655633142290293)
        - pr.Ellipsoid([0.13479043847648597, 0.3141238495200508, 0.5480060817747857],
                       [[3.9900841048827713, -4.912770395830813, 1.542082137704553],
                         [-4.912770395830813, 8.416252627294782, -3.618107259199957],
                         [1.542082137704553, -3.618107259199957, 5.150021807502326]])
        - pr.Ball([0.4073642682297124, -0.13474647347026286, -0.4355479828315574],
                  0.6203745837682243)
        - pr.Ellipsoid([0.4886421702582776, -0.4338936954947387, -0.045412001191036055],
                       [[1.1893552933965998, 0.2270234456341309, 1.9006509518105483],
                         [0.2270234456341309, 13.315472132135046, 0.6928666145894702],
                         [1.9006509518105483, 0.6928666145894702, 7.639060626950537]])
        - pr.Ellipsoid([-0.06155214313353086, -0.3636564651793701, 0.094634550790482],
                       [[6.411292529853224, 1.8142764121425365, -4.039828349773245],
                         [1.8142764121425365, 5.148589989274797, 3.799735640700219],
                         [-4.039828349773245, 3.799735640700219, 10.11440956488114]]))
HARD_X = np.array([-0.07182727949361477, -0.4427132815238548, 0.013105013249997813])
HARD_DIST = 0.250724208  # SCIP: 0.25072420808; proxreg: 0.25072420707


# -- fast paths ---------------------------------------------------------------------------------
def test_point_inside_is_returned_by_the_closed_form_path():
    x = np.array([0.8, -0.9])
    r = pr.project(BOX_MINUS_BALL, x)
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == 0.0 and r.lower_bound == 0.0 and r.gap == 0.0
    assert r.nodes == 0 and r.qp_solves == 0
    assert r.backend == "closed-form"
    np.testing.assert_array_equal(r.x, x)
    assert r.x is not x  # a copy, not the caller's array


@pytest.mark.parametrize("K, x", [
    (pr.Ball([0.0, 0.0], 1.0), [1.0, 0.0]),
    (pr.Complement(pr.Ball([0.0, 0.0], 1.0)), [0.0, 1.0]),
    (pr.Box([0.0, 0.0], [1.0, 1.0]), [1.0, 0.5]),
    (pr.Ellipsoid([0.0, 0.0], np.diag([1.0, 4.0])), [0.0, 0.5]),
    (BOX_MINUS_BALL, [0.5, 0.0]),
], ids=["ball", "outside-ball", "box", "ellipsoid", "box-minus-ball"])
def test_point_on_the_boundary(K, x):
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == 0.0 and r.nodes == 0 and r.backend == "closed-form"
    np.testing.assert_array_equal(r.x, x)


def test_point_at_the_centre_of_a_removed_ball():
    r = pr.project(BOX_MINUS_BALL, [0.0, 0.0])  # every point of the sphere is a projection
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(0.5, abs=1e-9)
    assert np.linalg.norm(r.x) == pytest.approx(0.5, abs=1e-9)


def test_radius_zero_ball_is_a_point():
    r = pr.project(pr.Ball([1.0, 2.0], 0.0), [4.0, 6.0])
    assert r.status is pr.Status.OPTIMAL and r.distance == pytest.approx(5.0)
    np.testing.assert_allclose(r.x, [1.0, 2.0])


# -- empty sets -------------------------------------------------------------------------------
def _assert_empty(r):
    assert r.status is pr.Status.EMPTY, r
    assert np.all(np.isnan(r.x)) and r.x.shape == (2,)
    assert math.isinf(r.distance) and not r.success


@pytest.mark.parametrize("K", [
    pr.Ball([0.0, 0.0], 1.0) - pr.Ball([0.0, 0.0], 2.0),
    pr.Box([0.0, 0.0], [1.0, 1.0]) & pr.Box([2.0, 2.0], [3.0, 3.0]),
    pr.Polytope([[1.0, 0.0], [-1.0, 0.0]], [0.0, -1.0]),
], ids=["ball-minus-bigger-ball", "disjoint-boxes", "infeasible-polytope"])
def test_empty_set_reports_empty_with_nan(K):
    _assert_empty(pr.project(K, [0.5, 0.5]))


def test_empty_set_seen_from_outside():  # regression: BUG 2 in the notes
    _assert_empty(pr.project(pr.Ball([0.0, 0.0], 1.0) - pr.Ball([0.0, 0.0], 2.0), [5.0, 5.0],
                             max_nodes=50))


def test_empty_ball_and_disjoint_halfspace():  # regression: BUG 3
    _assert_empty(pr.project(pr.Ball([0.0, 0.0], 1.0) & pr.Halfspace([1.0, 0.0], -2.0),
                             [0.5, 0.5]))


def test_empty_set_in_a_batch():
    K = pr.Box([0.0, 0.0], [1.0, 1.0]) & pr.Box([2.0, 2.0], [3.0, 3.0])
    res = pr.project_batch(K, [[0.5, 0.5], [9.0, 9.0]])
    assert res.status == [pr.Status.EMPTY, pr.Status.EMPTY]
    assert np.all(np.isnan(res.x)) and res.x.shape == (2, 2)
    assert not res.success.any()


# -- shapes -----------------------------------------------------------------------------------
def test_single_point_versus_batch_shapes():
    K = pr.Ball([0.0, 0.0, 0.0], 1.0)
    assert pr.project(K, [2.0, 0.0, 0.0]).x.shape == (3,)
    assert K.project([2.0, 0.0, 0.0]).shape == (3,)
    assert K.project([[2.0, 0.0, 0.0]]).shape == (1, 3)
    assert K.project(np.ones((5, 3))).shape == (5, 3)
    assert pr.project_batch(K, np.ones((5, 3))).x.shape == (5, 3)
    assert len(pr.project_batch(K, np.ones((5, 3)))) == 5
    assert pr.project_batch(K, np.zeros((0, 3))).x.shape == (0, 3)
    assert pr.project_batch(BOX_MINUS_BALL, np.zeros((0, 2))).x.shape == (0, 2)


def test_project_rejects_a_batch():
    with pytest.raises(pr.DimensionError, match=re.escape("`x` must have shape (2,), got (1, 2)")):
        pr.project(BOX_MINUS_BALL, [[2.0, 0.0]])


def test_one_dimensional_set():
    K = pr.Box([0.0], [1.0]) - pr.Ball([0.5], 0.2)
    r = pr.project(K, [0.55])
    assert r.status is pr.Status.OPTIMAL and r.x.shape == (1,)
    assert r.x[0] == pytest.approx(0.7) and r.distance == pytest.approx(0.15)


# -- invalid points ---------------------------------------------------------------------------
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_point(bad):
    with pytest.raises(pr.InvalidPointError, match="`x` must be finite"):
        pr.project(BOX_MINUS_BALL, [bad, 0.0])
    with pytest.raises(pr.InvalidPointError, match="`X` must be finite"):
        pr.project_batch(BOX_MINUS_BALL, [[0.0, 0.0], [bad, 0.0]])


def test_non_numeric_point():
    with pytest.raises(pr.InvalidPointError, match="`x` must be an array of numbers"):
        pr.project(BOX_MINUS_BALL, "ab")


def test_wrong_dimension():
    with pytest.raises(pr.DimensionError, match=re.escape("`x` must have shape (2,), got (3,)")):
        pr.project(BOX_MINUS_BALL, [1.0, 2.0, 3.0])
    with pytest.raises(pr.DimensionError, match=re.escape("`X` must have shape (m, 2)")):
        pr.project_batch(BOX_MINUS_BALL, [[1.0, 2.0, 3.0]])


# -- invalid sets -----------------------------------------------------------------------------
def test_negative_radius():
    with pytest.raises(pr.InvalidSetError, match="`radius` must be >= 0"):
        pr.Ball([0.0, 0.0], -1.0)


def test_lo_greater_than_hi():
    with pytest.raises(pr.InvalidSetError, match=re.escape("`lo` must be <= `hi`")):
        pr.Box([0.0, 1.0], [1.0, 0.0])


def test_non_psd_quadratic():
    with pytest.raises(pr.InvalidSetError, match="`Q` must be positive semidefinite"):
        pr.Quadratic([[1.0, 0.0], [0.0, -1.0]])


@pytest.mark.parametrize("P, msg", [
    ([[0.0, 0.0], [0.0, 0.0]], "`shape` must be nonzero"),  # a singular PSD shape is a cylinder
    ([[1.0, 0.0], [0.0, -2.0]], "`shape` must be positive semidefinite"),
    ([[1.0, 0.5], [0.0, 1.0]], "`shape` must be symmetric"),
])
def test_ellipsoid_shape_not_positive_definite(P, msg):
    with pytest.raises(pr.InvalidSetError, match=msg):
        pr.Ellipsoid([0.0, 0.0], P)


def test_zero_halfspace_normal():
    with pytest.raises(pr.InvalidSetError, match="`a` must be nonzero"):
        pr.Halfspace([0.0, 0.0], 1.0)


@pytest.mark.parametrize("combine", [
    lambda a, b: a | b, lambda a, b: a & b, lambda a, b: a - b,
    lambda a, b: pr.Union(a, b), lambda a, b: pr.Intersection(a, b),
    lambda a, b: pr.Difference(a, b),
], ids=["|", "&", "-", "Union", "Intersection", "Difference"])
def test_sets_of_different_dimensions(combine):
    with pytest.raises(pr.DimensionError, match="different dimensions"):
        combine(pr.Ball([0.0, 0.0], 1.0), pr.Ball([0.0, 0.0, 0.0], 1.0))


# -- options ----------------------------------------------------------------------------------
def test_unknown_option():
    with pytest.raises(TypeError, match="foo"):
        pr.project(BOX_MINUS_BALL, [0.1, 0.0], foo=1)
    with pytest.raises(pr.OptionError, match=re.escape("unknown option(s) ['foo']")):
        pr.project_batch(BOX_MINUS_BALL, [[0.1, 0.0]], foo=1)


@pytest.mark.parametrize("opt, value, msg", [
    ("max_nodes", 0, "`max_nodes` must be a positive integer"),
    ("time_limit", 0, "`time_limit` must be a positive number"),
    ("abs_gap", -1.0, "`abs_gap` must be a finite number >= 0"),
    ("rel_gap", math.nan, "`rel_gap` must be a finite number >= 0"),
    ("metric", [[1.0, 2.0], [2.0, 1.0]], "`metric` must be positive definite"),
    ("metric", np.eye(3), re.escape("`metric` must have shape (2, 2)")),
])
def test_invalid_option_value_names_the_argument(opt, value, msg):
    with pytest.raises(pr.ProxregError, match=msg):
        pr.project(BOX_MINUS_BALL, [0.1, 0.0], **{opt: value})


def test_unknown_backend_lists_installed():
    installed = ", ".join(pr.available_backends())
    with pytest.raises(pr.BackendError, match=re.escape(f"unknown backend 'nope'; installed: "
                                                        f"{installed}")):
        pr.project(BOX_MINUS_BALL, [0.1, 0.0], backend="nope")
    with pytest.raises(pr.BackendError, match="unknown backend 'nope'"):
        pr.project_batch(BOX_MINUS_BALL, [[0.1, 0.0]], backend="nope")


@pytest.mark.parametrize("backend", pr.available_backends())
def test_every_backend_gives_the_same_answer(backend):
    ref = pr.project(BOX_MINUS_BALL, [0.1, 0.05])
    r = pr.project(BOX_MINUS_BALL, [0.1, 0.05], backend=backend)
    assert r.status is pr.Status.OPTIMAL
    # the backend that answered is named; closed forms (no QP at all) say so
    assert backend in r.backend or (r.qp_solves == 0 and r.backend == "closed-form")
    assert r.distance == pytest.approx(0.5 - math.hypot(0.1, 0.05), abs=1e-7)
    assert r.distance == pytest.approx(ref.distance, abs=1e-7)
    np.testing.assert_allclose(r.x, ref.x, atol=1e-6)


# -- limits -----------------------------------------------------------------------------------
def test_hard_case_reference():
    r = pr.project(HARD, HARD_X)
    assert r.status is pr.Status.OPTIMAL and r.nodes > 5
    assert r.distance == pytest.approx(HARD_DIST, rel=1e-6)


def _assert_valid_partial(r, status):
    assert r.status in (status, pr.Status.OPTIMAL), r
    assert r.lower_bound <= HARD_DIST + 1e-7
    if r.status is pr.Status.OPTIMAL:
        assert r.distance == pytest.approx(HARD_DIST, rel=1e-6)
    elif np.all(np.isfinite(r.x)):
        assert HARD.contains(r.x, tol=1e-7)
        assert r.distance >= HARD_DIST - 1e-7
        assert r.distance == pytest.approx(np.linalg.norm(r.x - HARD_X))


def test_node_limit():
    r = pr.project(HARD, HARD_X, max_nodes=1)
    assert r.status is pr.Status.NODE_LIMIT
    _assert_valid_partial(r, pr.Status.NODE_LIMIT)


def test_time_limit():
    r = pr.project(HARD, HARD_X, time_limit=1e-6)
    _assert_valid_partial(r, pr.Status.TIME_LIMIT)
    assert r.status is pr.Status.TIME_LIMIT


def test_callback_stop():
    calls = []

    def stop(nodes, lower_bound, distance, x):
        calls.append((nodes, lower_bound, distance))
        return True

    r = pr.project(HARD, HARD_X, callback=stop)
    assert r.status is pr.Status.CALLBACK_STOP
    assert len(calls) == 1
    _assert_valid_partial(r, pr.Status.CALLBACK_STOP)


def test_two_outsides_on_the_line_of_centres():  # regression: BUG 4 in the notes
    K = pr.Complement(pr.Ball([0.0, 0.0], 1.0)) & pr.Complement(pr.Ball([1.0, 0.0], 1.0))
    r = pr.project(K, [0.5, 0.0])
    assert r.status is pr.Status.OPTIMAL
    assert r.distance == pytest.approx(math.sqrt(0.75), rel=1e-7)


def test_equal_sets_hash_equal():
    a, b = pr.Ball([0.0, 0.0], 1.0), pr.Ball([0.0, 0.0], 1.0)
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    assert pr.Ball([0.0, 0.0], 2.0) != a


def test_batch_rows_carry_their_piece_label():
    K = pr.Ball([0.0, 0.0], 2.0) - pr.Ball([0.0, 0.0], 0.5)
    batch = pr.project_batch(K, [[3.0, 0.0], [0.1, 0.0]])
    for i, x in enumerate([[3.0, 0.0], [0.1, 0.0]]):
        one = pr.project(K, x)
        assert batch[i].piece_label == one.piece_label == K.pieces[one.piece].label
        assert batch[i].distance == pytest.approx(one.distance, abs=1e-12)


@pytest.mark.parametrize("bad, says", [
    (None, "got None"),
    (np.array([True, False]), "got booleans"),
    (np.ma.array([0.1, 0.2], mask=[False, True]), "masked entries"),
])
def test_points_that_float_conversion_would_misread_are_refused(bad, says):
    K = pr.Box([-1.0, -1.0], [1.0, 1.0]) - pr.Ball([0.0, 0.0], 0.5)
    with pytest.raises(pr.InvalidPointError, match=says):
        pr.project(K, bad)
    with pytest.raises(pr.InvalidPointError, match=says):
        pr.project_batch(K, bad if bad is not None else None)
    # an unmasked masked array and plain numbers are points
    assert pr.project(K, np.ma.array([0.1, 0.2])).distance == pytest.approx(
        0.5 - np.hypot(0.1, 0.2), abs=1e-12)
