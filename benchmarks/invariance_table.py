"""Print the invariance table: for each set kind, translation t and scale s, whether the moved
projection is certified (C), certified and equal to the reference at that scale (=), honest but
not certified (u), not representable in floating point (-: a quadratic's constant cancels
in the moved data), or WRONG (a certified answer that differs, or an infeasible point).

Run: ``PYTHONPATH=. python benchmarks/invariance_table.py`` (uses tests/test_invariance.py).
"""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))

import test_invariance as ti  # noqa: E402


def main():
    cols = [(t, s) for t in ti.TRANSLATIONS for s in ti.SCALES]
    print("t:     " + " ".join(f"{t:>5.0e}" for t, _ in cols))
    print("s:     " + " ".join(f"{s:>5.0e}" for _, s in cols))
    wrong = cert = total = 0
    for name in sorted(ti.SETS):
        row = []
        for t, s in cols:
            total += 1
            try:
                ok = ti._check(name, t, s)
                if ok is None:
                    row.append("-")
                    total -= 1
                    continue
                row.append("=" if ok else "u")
                cert += ok
            except AssertionError:
                row.append("WRONG")
                wrong += 1
        print(f"{name:20s} " + " ".join(f"{c:>5s}" for c in row))
    print(f"cases {total}  certified-and-equal {cert}  honest-uncertified {total - cert - wrong}"
          f"  wrong {wrong}")


if __name__ == "__main__":
    main()
