"""The projection benchmark runs (a tiny run: two families, SCIP, the table), so it cannot rot."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import projection  # noqa: E402


def test_benchmark_tiny_run(capsys):
    rows = projection.main(["--tiny", "--no-gurobi", "--scip-time", "5"])
    out = capsys.readouterr().out
    assert "| **all** |" in out and "Root-ending" in out
    assert rows and all(r["proxreg_status"] == "optimal" for r in rows)
    # every answer matches SCIP's certified optimum (or SCIP failed to certify)
    assert all(r["proxreg_match"] or r["ref_src"] != "scip" for r in rows)


def test_transform_is_an_isometry_up_to_scale():
    import numpy as np

    import proxreg as pr

    K = pr.Box([-1, -1], [1, 1]) - pr.Ball([0, 0], 0.5) | pr.Halfspace([1.0, 1.0], -3.0)
    x = np.array([0.1, 0.2])
    for s, t in ((1e-3, 0.0), (1e3, 0.0), (1.0, 1e3)):
        r0, r1 = pr.project(K, x), pr.project(projection.transform(K, s, t), x * s + t)
        assert r1.distance / s == pytest_approx(r0.distance)


def pytest_approx(v):
    import pytest

    return pytest.approx(v, rel=1e-7, abs=1e-9)
