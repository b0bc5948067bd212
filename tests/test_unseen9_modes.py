"""Sequences of projections from the solvers on the seventh sweep's sets
(``benchmarks/unseen.py --nvi9``): ``proxreg.nvi.Mann`` and ``TwoStep`` with the seed's
ρ = 0.9, α = β = 0.8 and a strongly monotone, non-symmetric operator ``T(u) = (I + ½S)(u − t)``
(``S`` skew), so that the projected steps walk along the sets' boundaries.

Every projection along the way is recorded: the iterates with the set as the projector equal
those with a recording callable projector (``proxreg.project`` per call), none is uncertified,
every projected point is in the set by the independent membership test of ``tests/oracle.py``;
a sample of the projections is checked against brute force (a sampled member is never nearer).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import oracle  # noqa: E402
import unseen  # noqa: E402

import proxreg as pr  # noqa: E402
from proxreg import nvi  # noqa: E402

_KINDS = ("ellipsoid − rotated boxes, simplices, polytope",
          "complements of unions, nested differences", "tessellations of adjacent boxes",
          "outside infinite cylinders (unbounded)", "1-D everything")


def test_nvi_sequences_on_new9_sets_are_certified_members_and_reproducible():
    rows = unseen.nvi9_check(93, set(_KINDS), out=lambda s: None, iters=15, scip_points=0)
    assert {r["kind"] for r in rows} == set(_KINDS)
    for r in rows:
        assert r["same"], r
        assert r["uncert"] == 0 and r["outside"] == 0, r
        assert r["projections"] >= 15, r
        assert np.isfinite(r["res"]), r  # (K is not convex: no monotone residual)


def test_nvi_projections_are_never_beaten_by_a_sampled_member():
    rng = np.random.default_rng(94)
    c = next(c for c in unseen.make_cases(94, True, {_KINDS[0]}) if "base" not in c)
    K, x = c["K"], c["x"]
    log = []

    def proj(v):
        r = pr.project(K, v)
        log.append((np.array(v, float), r))
        return r.x

    T = unseen._skew_operator(rng, K.dim, x + 0.5 * unseen._unit(rng, K.dim))
    nvi.TwoStep(T, proj, rho=0.9, alpha=0.8, beta=0.8).run(x, max_iter=10, tol=0.0)
    assert len(log) == 21
    for v, r in log[::4]:
        assert r.status is pr.Status.OPTIMAL
        d = oracle.brute_force_distance(K, v, np.random.default_rng(0), 3000)
        assert r.distance <= d + 1e-9, (v, r.distance, d)
        assert r.lower_bound <= r.distance + 1e-12
