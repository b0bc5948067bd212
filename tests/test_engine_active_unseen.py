"""``benchmarks/unseen.py`` runs (two kinds against SCIP), so it cannot rot, and its oracle
twins describe the same sets as the ``CvxpySet`` pieces they stand for."""

import sys
from pathlib import Path

import numpy as np
from oracle import is_member

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import unseen  # noqa: E402


def test_unseen_benchmark_runs_and_flags_nothing_wrong(capsys):
    rows = unseen.main(["--quick", "--kinds", "corridors,half-space unions", "--scip-time", "5",
                        "--repeats", "1"])
    out = capsys.readouterr().out
    assert "| **all** |" in out
    assert rows and all(r["certified"] for r in rows)  # OPTIMAL, or EMPTY as SCIP agrees
    assert not any(f.startswith(("WRONG", "REFUSED", "UNCERT")) for r in rows for f in r["flags"])
    assert sum(r["match"] for r in rows) >= len(rows) - 1  # SCIP may miss one at its limit


def test_kinds_are_reproducible_per_seed():
    a = unseen.make_cases(3, True, {"shell"})
    b = unseen.make_cases(3, True, {"shell", "corridors"})
    sa = [c for c in a if c["kind"] == "shell"]
    sb = [c for c in b if c["kind"] == "shell"]
    assert len(sa) == len(sb)
    assert all(np.array_equal(p["x"], q["x"]) for p, q in zip(sa, sb, strict=True))


def test_twins_agree_with_the_cvxpy_sets():
    rng = np.random.default_rng(0)
    for gen, n in ((unseen.k_l1_minus_ball, 3), (unseen.k_cone_minus_ball, 3)):
        for case in gen(rng, n):
            K = case[1]
            twin = unseen._oracle_set({"twin": case[3], "K": K})
            P = rng.uniform(-3, 3, (400, n))
            inside = K.contains(P, tol=0.0)
            twin_in = is_member(twin, P, 0.0)
            margin = np.abs(unseen.oracle.member_violation(twin, P)) > 1e-6
            assert np.array_equal(inside[margin], twin_in[margin])
