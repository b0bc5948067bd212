"""Print the invariance table, for both engines.

For each set kind, translation t and scale s, and engine (``A`` the active-set engine for sets
of balls and polyhedra, ``G`` the general engine), whether the moved projection is certified and
equal to the reference at that scale (=), honest but not certified (u), not a test (-: not
representable in floating point after the move, or outside the engine's domain), or WRONG (a
certified answer that differs, a lower bound above the truth, or an infeasible point).

The moved call passes ``feas_tol = abs_gap = 1e-9·s`` (the reference ``1e-9``); with
``--defaults`` neither call passes a tolerance: the defaults are ``1e-9`` times each set's own
scale (``proxreg.scale_of``), so the moved problem is the reference problem unasked.

Run: ``PYTHONPATH=. python benchmarks/invariance_table.py [--defaults]`` (uses
tests/test_invariance.py).
"""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))

import test_invariance as ti  # noqa: E402


def main(argv=None):
    defaults = "--defaults" in (sys.argv[1:] if argv is None else argv)
    print("tolerances: " + ("defaults (1e-9·scale_of(K))" if defaults else "1e-9·s passed"))
    cols = [(t, s) for t in ti.TRANSLATIONS for s in ti.SCALES]
    print("t:                             " + " ".join(f"{t:>5.0e}" for t, _ in cols))
    print("s:                             " + " ".join(f"{s:>5.0e}" for _, s in cols))
    totals = {}
    for name in sorted(ti.SETS):
        for eng in ti.ENGINES:
            row = []
            tot = totals.setdefault(eng, {"cases": 0, "=": 0, "u": 0, "WRONG": 0, "-": 0})
            for t, s in cols:
                try:
                    ok = ti._check(name, t, s, eng, defaults=defaults)
                    c = "-" if ok is None else "=" if ok else "u"
                except AssertionError:
                    c = "WRONG"
                row.append(c)
                tot[c] += 1
                tot["cases"] += c != "-"
            print(f"{name:26s} {eng[0].upper()}   " + " ".join(f"{c:>5s}" for c in row))
    for eng, tot in totals.items():
        print(f"{eng:10s}: cases {tot['cases']}  certified-and-equal {tot['=']}  "
              f"honest-uncertified {tot['u']}  wrong {tot['WRONG']}  not-a-test {tot['-']}")


if __name__ == "__main__":
    main()
