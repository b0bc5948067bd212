"""What the seventh sweep (``benchmarks/unseen.py --new9``, ``--nvi9``) found: what is fixed, as
regressions, and what is still open, as strict expected failures whose reasons give the limit.

* An intersection of four unions of mixed pieces (balls, ellipsoids, rotated boxes, half-spaces)
  in 2-D, at a point a Mann iteration projected: the answer was right (OPTIMAL at SCIP's
  distance, 8 nodes) but numpy's ``RuntimeWarning: overflow encountered in dot`` / ``in matmul``
  reached the caller (the joint dual of several quadrics took a Newton step on its multipliers
  so long that ``mu + t d`` overflowed). Fixed.
* A half-space (or a polytope row) with a nonzero normal of norm below ~1e-154 (``a = (1e-200,
  0)``, ``b = 1e-200``: the set ``y_0 <= 1``) is refused with "`a` must be nonzero" (the squared
  norm underflows to 0): the message is false for that input. Fixed (such a row is stored times
  a power of two: the same set).
* A 2-D box minus three balls in a rotated metric of condition 1e8 (eigenvalues 1e-4 … 1e4),
  the point in a hole (``--new9 --extreme --seed 9108``): the set itself, ×1e-3 and ×1e6 are
  certified (5–8 nodes), the copies shifted by 1e3 and 1e6 end ``UNKNOWN`` after 10 nodes at
  the same distance with a relative gap of ~1e-6 ("node problems failed or were too
  inaccurate"). Fixed (a sliver node's QP that daqp called infeasible took clarabel's loose
  dual bound; clarabel's answers are now polished on their active rows).
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

import proxreg as pr

_CAP_OF_UNIONS = json.loads(
    '{"set":{"type":"intersection","sets":[{"type":"box","lo":[-3.0,-3.0],"hi":[3.0,3.0]},{"typ'
    'e":"union","sets":[{"type":"polytope","A":[[-0.11523602530269539,-0.9933381390404963],[-0.'
    '9933381390404963,0.11523602530269564],[0.11523602530269539,0.9933381390404963],[0.99333813'
    '90404963,-0.11523602530269564]],"b":[0.6954412015911671,0.8151164470326552,0.6563264506787'
    '849,-0.08013584120327033]},{"type":"ellipsoid","center":[0.37914410357622197,-0.6893204104'
    '851756],"shape":[[2.688729049089582,-0.08536720963809068],[-0.08536720963809068,2.67259588'
    '91496955]]}]},{"type":"union","sets":[{"type":"halfspace","a":[-0.877077147677447,0.480349'
    '53629830207],"b":0.945607185083531},{"type":"ball","center":[-1.2860110051309808,1.9124829'
    '68616183],"radius":0.719488136162685}]},{"type":"union","sets":[{"type":"polytope","A":[[-'
    '0.8925210877523355,0.4510056628440347],[0.4510056628440347,0.8925210877523359],[0.89252108'
    '77523355,-0.4510056628440347],[-0.4510056628440347,-0.8925210877523359]],"b":[0.7167835399'
    '871995,0.139246769054697,-0.10995263296308755,0.48495462789813015]},{"type":"polytope","A"'
    ':[[-0.15801923346844138,0.9874360343100947],[0.9874360343100947,0.15801923346844104],[0.15'
    '801923346844138,-0.9874360343100947],[-0.9874360343100947,-0.15801923346844104]],"b":[-1.1'
    '067318386082985,2.444968260417525,1.9344310505145839,-1.0813981644084973]}]},{"type":"unio'
    'n","sets":[{"type":"polytope","A":[[-0.8159709935476094,0.5780928452151328],[0.57809284521'
    '51328,0.8159709935476092],[0.8159709935476094,-0.5780928452151328],[-0.5780928452151328,-0'
    '.8159709935476092]],"b":[0.873386349305392,0.6033357913105365,0.10689719736042425,1.067556'
    '6474569216]},{"type":"ball","center":[0.43295816227284145,-0.20845492044432384],"radius":0'
    '.5209310072643505}]}]},"x":[1.5298287843358516,-0.9710455176164495]}')


def _cap_of_unions():
    return pr.from_dict(_CAP_OF_UNIONS["set"]), np.array(_CAP_OF_UNIONS["x"], float)


def test_cap_of_unions_nvi_point_is_right():
    K, x = _cap_of_unions()
    r = pr.project(K, x)
    assert r.status is pr.Status.OPTIMAL
    # SCIP (tests/oracle.py, gap 1e-9): 1.91330411007
    assert abs(r.distance - 1.91330411007) <= 1e-8
    assert r.lower_bound <= r.distance and K.contains(r.x, tol=2 * r.feas_tol)


def test_cap_of_unions_nvi_point_raises_no_numpy_warning():
    K, x = _cap_of_unions()
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        pr.project(K, x)


@pytest.mark.parametrize("s", [1e-200, 1e-300])
def test_tiny_but_nonzero_normal_is_accepted_or_refused_truthfully(s):
    """``a = (s, 0)``, ``b = s`` is ``y_0 <= 1``: either the projection of (5, 0) (distance 4)
    or a typed error that does not call the normal zero."""
    for make in (lambda: pr.Halfspace([s, 0.0], s),
                 lambda: pr.Polytope([[s, 0.0], [0.0, 1.0]], [s, 1.0])):
        try:
            r = pr.project(make(), np.array([5.0, 0.0]))
        except pr.InvalidSetError as exc:
            assert "nonzero" not in str(exc) and "zero row" not in str(exc), str(exc)
        else:
            assert r.status is pr.Status.OPTIMAL and abs(r.distance - 4.0) <= 1e-9


def _metric_spread_case(tag):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import unseen

    return next(c for c in unseen.make_cases(9108, True, {"metrics of spread 1e8"}, extreme=True)
                if c["place"] == "box − balls, in a hole, rotated κ=1e8" and c["K"].dim == 2
                and c["kind"] == "metrics of spread 1e8" + tag)


def test_metric_spread_1e8_unshifted_is_certified():
    c = _metric_spread_case("")
    r = pr.project(c["K"], c["x"], metric=c["W"])
    assert r.status is pr.Status.OPTIMAL and r.lower_bound <= r.distance


@pytest.mark.parametrize("tag", [" +1e3", " +1e6"])
def test_metric_spread_1e8_shifted_copy_is_certified(tag):
    c0, c = _metric_spread_case(""), _metric_spread_case(tag)
    r0 = pr.project(c0["K"], c0["x"], metric=c0["W"])
    r = pr.project(c["K"], c["x"], metric=c["W"])
    assert abs(r.distance - r0.distance) <= 1e-6 * r0.distance + 2 * r.feas_tol
    assert r.status is pr.Status.OPTIMAL
