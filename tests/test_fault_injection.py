"""Fault injection: a backend that raises, returns NaN, wrong multipliers, infeasible points or
false "infeasible", or sleeps past the limit, on a seeded random fraction of its calls.

Over hundreds of runs on several set kinds (with and without a metric) the engine must never
return a false certificate (an OPTIMAL distance off the fault-free answer, or a lower bound above
it, or EMPTY for a nonempty set) and never an infeasible point; every status must be honest. The
fault-free answers are checked against SCIP (tests/oracle.py). Exceptions the engine did not
raise itself (a signal handler's, KeyboardInterrupt) must come out of ``project``.
"""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from fault_backend import KINDS, install
from oracle import member_violation, scip_project

import proxreg as pr

BOX2 = pr.Box([-2.0, -2.0], [2.0, 2.0])
BOX3 = pr.Box(-np.ones(3), np.ones(3))
CASES = {
    "box-minus-ball": (BOX2 - pr.Ball([0.0, 0.0], 1.0), [0.3, 0.1], None),
    "box-minus-two-balls": (BOX2 - pr.Ball([-0.5, 0.0], 0.8) - pr.Ball([0.5, 0.0], 0.8),
                            [0.05, 0.1], None),
    "ball-minus-ball": (pr.Ball([0.0, 0.0], 1.0) - pr.Ball([0.5, 0.0], 0.3), [0.4, 0.05], None),
    "ellipsoid": (pr.Ellipsoid([0.0, 0.0, 0.0], np.diag([1.0, 4.0, 9.0])), [1.0, 1.0, 1.0], None),
    "polytope": (pr.Polytope([[1, 1, 0], [-1, 0, 1], [0, -1, -1]], [1.0, 0.5, 0.2]),
                 [2.0, -1.0, 1.0], None),
    "box3-minus-ellipsoid": (BOX3 - pr.Ellipsoid([0.1, 0.0, 0.0], np.diag([1.5, 2.0, 3.0])),
                             [0.2, 0.1, 0.0], None),
    "union-outside": (pr.Complement(pr.Ball([0.0, 0.0], 1.0)) & BOX2 | pr.Box([-0.2, -0.2],
                                                                            [0.2, 0.2]),
                      [0.5, 0.3], None),
    "metric-box-minus-ball": (BOX2 - pr.Ball([0.0, 0.0], 1.0), [0.3, 0.1],
                              np.array([[2.0, 0.5], [0.5, 1.0]])),
}
RUNS = int(os.environ.get("PROXREG_FAULT_RUNS", "240"))
"""Runs of the main test (``PROXREG_FAULT_RUNS=3000`` for the note's counts)."""


@pytest.fixture(scope="module")
def references():
    out = {}
    for name, (K, x, W) in CASES.items():
        r = pr.project(K, x, metric=W)
        assert r.status is pr.Status.OPTIMAL, (name, r)
        out[name] = r.distance
    return out


@pytest.mark.parametrize("name", ["box-minus-ball", "box-minus-two-balls", "ball-minus-ball",
                                  "metric-box-minus-ball"])
def test_references_agree_with_scip(name, references):
    K, x, W = CASES[name]
    _, d, st = scip_project(K, np.asarray(x, dtype=float), metric=W, time_limit=30)
    assert st == "optimal"
    assert abs(references[name] - d) <= 1e-6 * (1 + d)


def _check_run(name, r, d_ref, feas_tol=1e-9):
    """Return a string describing the violation, or ``None`` when the run is honest."""
    K, x, W = CASES[name]
    slack = 1e-9 + 1e-8 * d_ref
    if r.lower_bound > d_ref + slack:
        return f"lower bound {r.lower_bound!r} above the true {d_ref!r}"
    if r.status is pr.Status.EMPTY:
        return "EMPTY for a nonempty set"
    if np.all(np.isfinite(r.x)):
        v = member_violation(K, r.x[None])[0]
        if v > 1.01 * feas_tol + 1e-15:
            return f"infeasible point (violation {v:.3g})"
        d = float(np.sqrt((r.x - x) @ (np.eye(len(x)) if W is None else W) @ (r.x - x)))
        if abs(d - r.distance) > 1e-9 * (1 + d):
            return f"distance {r.distance!r} is not that of the point ({d!r})"
        if d < d_ref - slack:
            return f"a member closer than the true distance ({d!r} < {d_ref!r})"
    elif r.status is pr.Status.OPTIMAL:
        return "OPTIMAL without a point"
    if r.status is pr.Status.OPTIMAL:
        if abs(r.distance - d_ref) > max(1e-9, 1e-7 * d_ref) + slack:
            return f"false certificate: {r.distance!r} against {d_ref!r}"
    return None


def run_campaign(runs: int, seed: int, references, kinds=tuple(k for k in KINDS if k != "sleep")):
    """Run ``runs`` faulty projections; return counts and the violations found."""
    rng = np.random.default_rng(seed)
    fb = install(rng)
    names = sorted(CASES)
    counts = {"runs": 0, "optimal": 0, "faults": 0, "calls": 0, "false_certificates": 0,
              "infeasible_points": 0, "other": 0}
    bad = []
    for i in range(runs):
        name = names[i % len(names)]
        K, x, W = CASES[name]
        before = fb.injected
        fb.reset(np.random.default_rng([seed, i]), rate=float(rng.choice([0.1, 0.3, 0.6])),
                 kinds=kinds)
        r = pr.project(K, x, metric=W, backend="faulty", time_limit=10.0)
        counts["runs"] += 1
        counts["optimal"] += r.status is pr.Status.OPTIMAL
        counts["faults"] += fb.injected - before
        problem = _check_run(name, r, references[name])
        if problem is not None:
            key = ("false_certificates" if "certificate" in problem or "bound" in problem
                   or "EMPTY" in problem else "infeasible_points" if "infeasible" in problem
                   else "other")
            counts[key] += 1
            bad.append((name, i, r.status.value, problem))
    counts["calls"] = fb.calls
    counts["by_kind"] = dict(fb.faults)
    return counts, bad


def test_faults_never_give_false_certificates_or_infeasible_points(references):
    counts, bad = run_campaign(RUNS, 20261216, references)
    print("\nfault injection:", counts)
    assert not bad, bad[:5]
    # the faults were really injected (the active-set engine answers many of these sets by
    # closed forms, with fewer backend calls to fault) ...
    assert counts["faults"] > RUNS // 2
    assert all(counts["by_kind"][k] > 0 for k in KINDS if k != "sleep")
    assert counts["optimal"] > RUNS // 2  # ... and the engine still certifies most runs


def test_sleeping_backend_ends_at_the_time_limit_honestly(references):
    rng = np.random.default_rng(7)
    fb = install(rng, rate=1.0, kinds=("sleep",), sleep=0.03)
    statuses = set()
    for name in ("box-minus-two-balls", "box3-minus-ellipsoid", "ellipsoid"):
        K, x, W = CASES[name]
        fb.reset(np.random.default_rng(1), rate=1.0, kinds=("sleep",))
        # an identity metric keeps the general engine (its QPs sleep); the active-set engine
        # answers this set of balls and a box by closed forms, calling no backend at all
        W = np.eye(K.dim) if W is None else W
        r = pr.project(K, x, metric=W, backend="faulty", time_limit=0.01)
        statuses.add(r.status)
        assert _check_run(name, r, references[name]) is None
        assert r.status in (pr.Status.OPTIMAL, pr.Status.TIME_LIMIT, pr.Status.UNKNOWN)
    assert pr.Status.TIME_LIMIT in statuses


class Alarm(Exception):
    """What a harness's SIGALRM handler raises (an ``Exception``, not a ``BaseException``)."""


@pytest.mark.parametrize("exc", [Alarm, KeyboardInterrupt])
def test_foreign_exceptions_inside_a_backend_propagate(monkeypatch, exc):
    """A backend must not swallow what its solver did not raise as a failure."""
    import daqp

    calls = {"n": 0}
    real = daqp.solve

    def solve(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise exc("from outside")
        return real(*a, **k)

    monkeypatch.setattr(daqp, "solve", solve)
    K, x, _ = CASES["box-minus-two-balls"]
    with pytest.raises(exc):  # the general engine (identity metric): its QPs call daqp
        pr.project(K, x, time_limit=None, metric=np.eye(K.dim))


@pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs POSIX interval timers")
def test_sigalrm_handler_exception_stops_a_long_search():
    """A 50-D box minus 3 balls runs for minutes (no SDP above 40-D); the alarm must stop it."""
    n = 50
    K = pr.Box(-np.ones(n), np.ones(n))
    for i in range(3):
        K = K - pr.Ball(0.3 * np.eye(n)[i], 0.9)

    def handler(signum, frame):
        raise Alarm("time is up")

    old = signal.signal(signal.SIGALRM, handler)
    try:
        # fire every 0.2 s after the first 0.5 s: an alarm that lands in a finalizer (where
        # Python prints and ignores exceptions) is followed by another
        signal.setitimer(signal.ITIMER_REAL, 0.5, 0.2)
        with pytest.raises(Alarm):
            # the identity metric keeps the general engine, whose search here runs for minutes
            pr.project(K, np.zeros(n), time_limit=30.0, metric=np.eye(n))
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
