"""Fuzz both projection engines with random trees of balls and polyhedra (a long run).

The CI runs ``tests/test_fuzz.py`` with a few dozen examples; this script runs the same
strategy (hypothesis, random seeds) for many more, in 2-D against the exact candidate oracle and
dense sampling, moved and scaled (``--moved N``: translations up to 1e8, scales 1e-8…1e8, the
certified distance against ``s`` times the unmoved exact one), and in 3-D (``--scip N``)
against SCIP's global optimum on N small trees.
It prints the counts: inputs, typed errors, certified and uncertified answers (by status),
failures (each with its set and point).

Run: ``PYTHONPATH=. python benchmarks/fuzz_engines.py --examples 2000 --moved 2000 --scip 40``.
"""

import argparse
import collections
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import proxreg as pr  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", type=int, default=1000, help="2-D examples per engine")
    ap.add_argument("--scip", type=int, default=0, help="3-D examples checked against SCIP")
    ap.add_argument("--moved", type=int, default=0,
                    help="2-D trees moved by t <= 1e8 and scaled by 1e-8..1e8, both engines")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    import test_fuzz as tf
    from oracle import member_violation, scip_project
    from test_invariance import engine

    common = dict(deadline=None, database=None, derandomize=False,
                  suppress_health_check=list(HealthCheck), print_blob=False)
    statuses = collections.Counter()
    failures = []
    def make_run(eng, rng):
        @settings(max_examples=args.examples, **common)
        @given(tf.trees2(), tf.xs2)
        def run(K, x):
            x = np.asarray(x, dtype=float)
            try:
                with engine(eng):
                    r = pr.project(K, x, time_limit=3.0, max_nodes=5000)
            except pr.ProxregError as exc:
                statuses[(eng, type(exc).__name__)] += 1
                return
            statuses[(eng, r.status.value)] += 1
            problem = tf.check_tree_projection(K, x, r, rng)
            if problem is not None:
                failures.append((eng, problem, repr(K), x.tolist()))

        return run

    for eng in ("active-set", "general"):
        t0 = time.perf_counter()
        make_run(eng, np.random.default_rng(args.seed))()
        print(f"{eng}: {args.examples} examples in {time.perf_counter() - t0:.1f} s")

    if args.moved:
        t0 = time.perf_counter()

        @settings(max_examples=args.moved, **common)
        @given(tf.trees2(), st.tuples(tf.grid, tf.grid), st.sampled_from([0.0, 1e3, 1e6, 1e8]),
               st.sampled_from([1e-8, 1e-4, 1.0, 1e4, 1e8]),
               st.sampled_from(["active-set", "general"]))
        def run_moved(K, x, t, s, eng):
            before = dict(tf.FUZZ_COUNTS)
            problem = tf.check_moved_tree(K, np.asarray(x, dtype=float), t, s, eng)
            if tf.FUZZ_COUNTS["inputs"] > before["inputs"]:
                key = ("errors" if tf.FUZZ_COUNTS["errors"] > before["errors"] else
                       "certified" if tf.FUZZ_COUNTS["certified"] > before["certified"]
                       else "uncertified")
                statuses[(eng + "/moved", key)] += 1
            if problem is not None:
                failures.append((eng, f"moved t={t} s={s}: {problem}", repr(K), list(x)))

        run_moved()
        print(f"moved and scaled: {args.moved} examples in {time.perf_counter() - t0:.1f} s")

    if args.scip:
        leaf3 = st.one_of(
            st.builds(lambda c, r: pr.Ball(c, r), st.lists(tf.grid, min_size=3, max_size=3),
                      tf.pos),
            st.builds(lambda c, w: pr.Box(c, np.add(c, w)),
                      st.lists(tf.grid, min_size=3, max_size=3),
                      st.lists(tf.pos, min_size=3, max_size=3)),
            st.builds(lambda a, b: pr.Halfspace(a, b), st.sampled_from(
                [[1, 0, 0], [0, 1, -1], [1, 1, 1], [-1, 2, 0]]), tf.grid))

        def ext(kids):
            return st.one_of(st.tuples(kids, kids).map(lambda ab: ab[0] - ab[1]),
                             st.lists(kids, min_size=2, max_size=3).map(lambda s: pr.Union(*s)),
                             st.lists(kids, min_size=2, max_size=2).map(
                                 lambda s: pr.Intersection(*s)))

        trees3 = st.recursive(st.one_of(leaf3, leaf3.map(pr.Complement)), ext, max_leaves=5)
        t0 = time.perf_counter()

        @settings(max_examples=args.scip, **common)
        @given(trees3, st.lists(tf.grid, min_size=3, max_size=3))
        def run3(K, x):
            x = np.asarray(x, dtype=float)
            for eng in ("active-set", "general"):
                try:
                    with engine(eng):
                        r = pr.project(K, x, time_limit=5.0)
                except pr.ProxregError as exc:
                    statuses[(eng + "/3-D", type(exc).__name__)] += 1
                    continue
                statuses[(eng + "/3-D", r.status.value)] += 1
                if np.all(np.isfinite(r.x)) and member_violation(K, r.x[None])[0] > 1.01e-9:
                    failures.append((eng, "infeasible point (3-D)", repr(K), x.tolist()))
                if r.status is not pr.Status.OPTIMAL:
                    continue
                _, ds, stt = scip_project(K, x, time_limit=20, gap=1e-8)
                statuses[("scip/3-D", stt)] += 1
                if stt in ("optimal", "gaplimit") and abs(r.distance - ds) > 1e-5 * (1 + ds):
                    failures.append((eng, f"SCIP {ds} against {r.distance}", repr(K),
                                     x.tolist()))

        run3()
        print(f"3-D against SCIP: {args.scip} examples in {time.perf_counter() - t0:.1f} s")
    for k in sorted(statuses):
        print(f"  {k[0]:16s} {k[1]:22s} {statuses[k]}")
    inputs = sum(v for k, v in statuses.items() if not k[0].startswith("scip"))
    print(f"inputs {inputs}  failures {len(failures)}")
    for f in failures[:20]:
        print("FAILURE", f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
