"""proxreg agrees with an independent global solver (SCIP on a MIQCQP built from the set tree)."""

import numpy as np
import pytest

pytest.importorskip("pyscipopt")

from oracle import (  # noqa: E402
    box_minus_balls,
    is_member,
    outside_ellipsoid_and_box,
    polytope_minus_ellipsoids,
    random_point,
    random_spd,
    scip_project,
    seed_example1,
    seed_example2,
    seed_experiment_set,
    union_of_balls,
    union_of_boxes,
)

import proxreg as pr  # noqa: E402

REL, ABS = 1e-6, 1e-7
SCIP_GAP = 1e-7  # SCIP's certified relative gap; tighter settings stall on some instances
SCIP_TIME = 8.0


def check_against_scip(K, x, metric=None):
    x = np.asarray(x, dtype=float)
    r = pr.project(K, x, metric=metric)
    y, d, st = scip_project(K, x, metric=metric, time_limit=SCIP_TIME, gap=SCIP_GAP)
    assert st in ("optimal", "gaplimit", "timelimit"), st
    assert r.status is pr.Status.OPTIMAL, r
    assert bool(K.contains(r.x, tol=1e-7)), r
    assert is_member(K, r.x[None], 1e-7)[0], r  # the oracle's own membership test agrees
    tol = REL * d + ABS
    # SCIP's point is feasible: its distance bounds the optimum from above ...
    assert r.distance <= d + tol, (r, d)
    assert r.lower_bound <= d + tol, (r, d)
    if st in ("optimal", "gaplimit"):  # ... and when SCIP certified it, they agree
        assert abs(r.distance - d) <= tol, (r, d, st)
    return r, d


FAMILIES = {
    "union_of_boxes": lambda rng, n: union_of_boxes(rng, n, 4),
    "union_of_balls": lambda rng, n: union_of_balls(rng, n, 4),
    "box_minus_balls": lambda rng, n: box_minus_balls(rng, n, 2),
    "polytope_minus_ellipsoids": lambda rng, n: polytope_minus_ellipsoids(rng, n, 2),
    "outside_ellipsoid_and_box": outside_ellipsoid_and_box,
}


@pytest.mark.parametrize("family", sorted(FAMILIES))
@pytest.mark.parametrize("n", [2, 3, 4, 6])
@pytest.mark.parametrize("seed", range(3))
def test_random_family(family, n, seed):
    rng = np.random.default_rng([seed, n, 101])
    K = FAMILIES[family](rng, n)
    x = random_point(rng, n, 1.5)
    check_against_scip(K, x)


GRID1 = [(a, b) for a in (-3.0, -1.0, 0.5, 2.5) for b in (-3.0, 0.5, 1.5, 3.5, 5.0)]


@pytest.mark.parametrize("point", GRID1)
def test_seed_example1_grid(point):
    check_against_scip(seed_example1(), point)


GRID2 = [(a, b) for a in (-1.0, 1.0, 2.5, 3.0, 4.2, 6.0) for b in (0.0, 1.6, 2.0, 4.0)]


@pytest.mark.parametrize("point", GRID2)
def test_seed_example2_grid(point):
    check_against_scip(seed_example2(), point)


@pytest.mark.parametrize("n", range(2, 9))
@pytest.mark.parametrize("seed", range(2))
def test_seed_experiment_set(n, seed):
    rng = np.random.default_rng([seed, n, 202])
    k = float(rng.uniform(0.5, 2.0))
    x = rng.uniform(-1.5, 1.5, n) * rng.uniform(0.2, 1.2)
    check_against_scip(seed_experiment_set(n, k), x)


WEIGHTED = {
    "union_of_boxes": lambda rng, n: union_of_boxes(rng, n, 3),
    "box_minus_balls": box_minus_balls,
    "outside_ellipsoid_and_box": outside_ellipsoid_and_box,
    "halfspace": lambda rng, n: pr.Halfspace(rng.standard_normal(n), 0.3),
    "complement_of_box": lambda rng, n: pr.Complement(pr.Box(-np.ones(n), np.ones(n))),
}


@pytest.mark.parametrize("family", sorted(WEIGHTED))
@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("seed", range(2))
def test_weighted_metric(family, n, seed):
    rng = np.random.default_rng([seed, n, 303])
    G = random_spd(rng, n, 0.2, 5.0)
    K = WEIGHTED[family](rng, n)
    x = random_point(rng, n, 1.0)
    check_against_scip(K, x, metric=G)


# regression: BUG 1 in the notes (a curved leaf in a non-Euclidean metric ended UNKNOWN)
@pytest.mark.parametrize("family", ["ball", "union_of_balls", "seed_set"])
def test_weighted_metric_curved(family):
    G = np.array([[1.0, 0.5], [0.5, 1.0]])
    K = {"ball": pr.Ball([0.0, 0.0], 1.0),
         "union_of_balls": pr.Ball([0.0, 0.0], 1.0) | pr.Ball([4.0, 0.0], 0.5),
         "seed_set": seed_experiment_set(2, 1.0)}[family]
    x = {"ball": [2.0, 0.0], "union_of_balls": [2.0, 0.0], "seed_set": [0.2, 0.1]}[family]
    check_against_scip(K, x, metric=G)
