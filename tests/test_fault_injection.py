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
from test_invariance import engine

import proxreg as pr

BOX2 = pr.Box([-2.0, -2.0], [2.0, 2.0])
BOX3 = pr.Box(-np.ones(3), np.ones(3))
CASES = {
    "box-minus-ball": (BOX2 - pr.Ball([0.0, 0.0], 1.0), [0.3, 0.1], None),
    "box-minus-two-balls": (BOX2 - pr.Ball([-0.5, 0.0], 0.8) - pr.Ball([0.5, 0.0], 0.8),
                            [0.05, 0.1], None),
    "ball-minus-ball": (pr.Ball([0.0, 0.0], 1.0) - pr.Ball([0.5, 0.0], 0.3), [0.4, 0.05], None),
    # with a half-space active at the answer: a lone ellipsoid needs no QP (a secular equation)
    "ellipsoid": (pr.Ellipsoid([0.0, 0.0, 0.0], np.diag([1.0, 4.0, 9.0]))
                  & pr.Halfspace([0.0, 0.0, 1.0], 0.1), [1.0, 1.0, 1.0], None),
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
    return _check(K, x, W, r, d_ref, feas_tol)


def _check(K, x, W, r, d_ref, feas_tol=1e-9):
    """The honesty of one answer ``r`` for ``x`` and ``K`` in the metric ``W`` (``None``: plain)."""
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
    """Run ``runs`` faulty projections through the general engine; counts and violations."""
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
        with engine("general"):  # the active-set engine has its own campaign below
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
    # the faults were really injected (the general engine's QPs: at the drawn rates about a
    # third of its calls, and most runs see one; the engine needs fewer QPs per run than it
    # did — a lone quadric leaf none — so not one per run on average) ...
    assert counts["faults"] > 0.2 * counts["calls"]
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


def _daqp_raises_on_third_call(monkeypatch, exc):
    """Make the third ``daqp.solve`` call raise ``exc`` (an exception daqp itself never raises);
    return the call counter."""
    import daqp

    calls = {"n": 0}
    real = daqp.solve

    def solve(*a, **k):
        calls["n"] += 1
        if calls["n"] == 3:
            raise exc("from outside")
        return real(*a, **k)

    monkeypatch.setattr(daqp, "solve", solve)
    return calls


@pytest.mark.parametrize("exc", [Alarm, KeyboardInterrupt])
def test_foreign_exceptions_inside_a_backend_propagate(monkeypatch, exc):
    """A backend must not swallow what its solver did not raise as a failure."""
    _daqp_raises_on_third_call(monkeypatch, exc)
    K, x, _ = CASES["box-minus-two-balls"]
    with pytest.raises(exc):  # the general engine (identity metric): its QPs call daqp
        pr.project(K, x, time_limit=None, metric=np.eye(K.dim))


@pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs POSIX interval timers")
def test_sigalrm_handler_exception_stops_a_long_search():
    """A 50-D box minus 3 balls in a dense metric runs to its time limit (the Lagrangian's
    Hessian at the answer is indefinite, no SDP above 40-D); the alarm must stop it."""
    n = 50
    K = pr.Box(-np.ones(n), np.ones(n))
    for i in range(3):
        K = K - pr.Ball(0.3 * np.eye(n)[i], 0.9)
    rng = np.random.default_rng(1)
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    W = (V * rng.uniform(0.5, 2.0, n)) @ V.T

    def handler(signum, frame):
        raise Alarm("time is up")

    old = signal.signal(signal.SIGALRM, handler)
    try:
        # fire every 0.2 s after the first 0.5 s: an alarm that lands in a finalizer (where
        # Python prints and ignores exceptions) is followed by another
        signal.setitimer(signal.ITIMER_REAL, 0.5, 0.2)
        with pytest.raises(Alarm):
            # a metric keeps the general engine, whose search here runs to the time limit
            pr.project(K, np.zeros(n), time_limit=30.0, metric=W)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


# -- the active-set engine ----------------------------------------------------------------------
# It calls the backend only at affine nodes where two or more rows of the mandatory polyhedron
# bind, so its cases are polytopes (not boxes) in 3-D and 4-D with holes (boxes and balls)
# around the projection onto the polytope: the search walks the polytope's faces through QPs.


def _polytope(rng, n, rows):
    A = rng.standard_normal((rows, n))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    return pr.Polytope(A, rng.uniform(0.8, 1.5, rows))


def _active_case(seed):
    rng = np.random.default_rng(seed)
    n = 3 + seed % 2
    P = _polytope(rng, n, 3 * n)
    x = rng.standard_normal(n)
    x *= 3.0 / np.linalg.norm(x)
    y0 = pr.project(P, x).x
    K = P
    for j in range(4):
        c = y0 + 0.3 * rng.standard_normal(n)
        if seed % 3 == 0 and j % 2 == 0:
            K = K - pr.Ball(c, rng.uniform(0.2, 0.5))
        else:
            K = K - pr.Box(c - rng.uniform(0.1, 0.4, n), c + rng.uniform(0.1, 0.4, n))
    return K, x


# seeds whose fault-free search solves >= 10 QPs (checked by test_active_cases_use_the_backend)
ACTIVE_SEEDS = (1, 2, 5, 8, 12, 21, 22, 24)
ACTIVE_RUNS = int(os.environ.get("PROXREG_FAULT_RUNS", "120"))  # ~70 QPs a run


@pytest.fixture(scope="module")
def active_cases():
    out = {}
    for seed in ACTIVE_SEEDS:
        K, x = _active_case(seed)
        r = pr.project(K, x)
        assert r.status is pr.Status.OPTIMAL, (seed, r)
        out[seed] = (K, x, r)
    return out


def test_active_cases_use_the_backend(active_cases):
    for seed, (_, _, r) in active_cases.items():
        assert r.stats["engine"] == "active-set", seed
        assert r.qp_solves >= 10, (seed, r.qp_solves)


@pytest.mark.parametrize("seed", [1, 8])
def test_active_references_agree_with_scip(seed, active_cases):
    K, x, r = active_cases[seed]
    _, d, st = scip_project(K, x, time_limit=60, gap=1e-8)
    assert st in ("optimal", "gaplimit")
    assert abs(r.distance - d) <= 1e-6 * (1 + d)


def _check_active(K, x, r, d_ref, feas_tol=1e-9):
    return _check(K, x, None, r, d_ref, feas_tol)


def run_active_campaign(runs: int, seed: int, cases, kinds=tuple(k for k in KINDS if k != "sleep")):
    """Faulty projections through the active-set engine; counts and the violations found."""
    rng = np.random.default_rng(seed)
    fb = install(rng)
    seeds = sorted(cases)
    counts = {"runs": 0, "optimal": 0, "faults": 0, "runs_with_faults": 0, "calls": 0,
              "false_certificates": 0, "infeasible_points": 0, "other": 0}
    bad = []
    for i in range(runs):
        K, x, ref = cases[seeds[i % len(seeds)]]
        before = fb.injected
        fb.reset(np.random.default_rng([seed, i]), rate=float(rng.choice([0.1, 0.3, 0.6])),
                 kinds=kinds)
        r = pr.project(K, x, backend="faulty", time_limit=10.0)
        assert r.stats["engine"] == "active-set"
        counts["runs"] += 1
        counts["optimal"] += r.status is pr.Status.OPTIMAL
        counts["faults"] += fb.injected - before
        counts["runs_with_faults"] += fb.injected > before
        problem = _check_active(K, x, r, ref.distance)
        if problem is not None:
            key = ("false_certificates" if "certificate" in problem or "bound" in problem
                   or "EMPTY" in problem else "infeasible_points" if "infeasible" in problem
                   else "other")
            counts[key] += 1
            bad.append((seeds[i % len(seeds)], i, r.status.value, problem))
    counts["calls"] = fb.calls
    counts["by_kind"] = dict(fb.faults)
    return counts, bad


def test_active_set_engine_under_faults(active_cases):
    """No false certificate, no infeasible point; a wrong QP point must not feed the bounds.

    (Before the backend's point was checked against its own duality gap, 38 of 160 runs with
    only "point" faults certified a distance above the true one.)
    """
    counts, bad = run_active_campaign(ACTIVE_RUNS, 20261217, active_cases)
    print("\nfault injection (active-set engine):", counts)
    assert not bad, bad[:5]
    assert counts["runs_with_faults"] > 0.9 * ACTIVE_RUNS
    assert all(counts["by_kind"][k] > 0 for k in KINDS if k != "sleep")
    assert counts["optimal"] > 0.9 * ACTIVE_RUNS


def test_active_set_wrong_points_only(active_cases):
    """Every fault a wrong point (the defect found here): still no false certificate."""
    counts, bad = run_active_campaign(48, 5, active_cases, kinds=("point",))
    assert not bad, bad[:5]
    assert counts["faults"] > 48


def test_active_set_sleeping_backend_ends_at_the_time_limit(active_cases):
    fb = install(np.random.default_rng(3), rate=1.0, kinds=("sleep",), sleep=0.03)
    statuses = set()
    for seed in (1, 5, 22):
        K, x, ref = active_cases[seed]
        fb.reset(np.random.default_rng(seed), rate=1.0, kinds=("sleep",))
        r = pr.project(K, x, backend="faulty", time_limit=0.05)
        statuses.add(r.status)
        assert _check_active(K, x, r, ref.distance) is None
    assert pr.Status.TIME_LIMIT in statuses


@pytest.mark.parametrize("exc", [Alarm, KeyboardInterrupt])
def test_foreign_exceptions_inside_the_active_set_engine_propagate(monkeypatch, exc,
                                                                   active_cases):
    calls = _daqp_raises_on_third_call(monkeypatch, exc)
    K, x, _ = active_cases[1]
    with pytest.raises(exc):
        pr.project(K, x, time_limit=None)
    assert calls["n"] == 3


@pytest.mark.skipif(not hasattr(signal, "setitimer"), reason="needs POSIX interval timers")
def test_sigalrm_handler_exception_stops_an_active_set_search():
    """Big holes cut by the faces of a 20-D box (thousands of nodes, seconds): the alarm's
    exception must come out of the active-set search itself (its traceback passes through the
    engine), not be swallowed. Projected repeatedly so that a faster engine is still hit."""
    import traceback

    rng = np.random.default_rng(1)
    n = 20
    K = pr.Box(-np.ones(n), np.ones(n))
    for _ in range(40):
        c = rng.uniform(-0.3, 0.3, n)
        c[rng.integers(n)] = rng.choice([-1, 1])
        K = K - pr.Ball(c, rng.uniform(1.2, 2.0))

    raised = {"n": 0}

    def handler(signum, frame):
        raised["n"] += 1
        raise Alarm("time is up")

    def through_engine(exc) -> bool:
        files = [f.filename for f in traceback.extract_tb(exc.__traceback__)]
        return any(os.path.join("proxreg", "engine") in f for f in files)

    # an alarm may also land in the few microseconds a call spends outside the engine: arm a
    # one-shot alarm again until one lands inside it; every alarm raised must come out
    old = signal.signal(signal.SIGALRM, handler)
    caught = []
    try:
        for attempt in range(20):
            signal.setitimer(signal.ITIMER_REAL, 0.3 if attempt == 0 else 0.02)
            try:
                for _ in range(2000):
                    pr.project(K, np.zeros(n), time_limit=60.0, max_nodes=10**9)
            except Alarm as exc:
                caught.append(exc)
            if caught and through_engine(caught[-1]):
                break
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    assert caught, "no alarm came out of 2000 projections"
    assert len(caught) == raised["n"], (len(caught), raised["n"])
    assert through_engine(caught[-1]), [f.filename for f in
                                        traceback.extract_tb(caught[-1].__traceback__)]
