import re

import numpy as np
import pytest
from scipy.optimize import minimize

import proxreg
from proxreg.nvi import Mann, NVIState, TwoStep, natural_residual

N = 4
LO, HI = -np.ones(N), np.ones(N)


def affine_problem(seed=0):
    rng = np.random.default_rng(seed)
    M = 0.3 * rng.standard_normal((N, N))
    A = M @ M.T + np.eye(N)
    b = 3.0 * rng.standard_normal(N)  # large enough that some bounds are active
    return A, b


def box_vi_solution(A, b):
    """min ½uᵀAu + bᵀu over the box, by L-BFGS-B (independent of proxreg)."""
    res = minimize(lambda u: 0.5 * u @ A @ u + b @ u, np.zeros(N), jac=lambda u: A @ u + b,
                   method="L-BFGS-B", bounds=list(zip(LO, HI, strict=True)),
                   options={"ftol": 1e-15, "gtol": 1e-13, "maxiter": 10_000})
    assert res.success
    return res.x


@pytest.mark.parametrize("solver_cls", [Mann, TwoStep])
@pytest.mark.parametrize("projector", ["clip", "set"])
def test_converges_to_box_vi_solution(solver_cls, projector):
    A, b = affine_problem()
    u_ref = box_vi_solution(A, b)
    assert np.any(np.isclose(np.abs(u_ref), 1.0))  # the solution is on the boundary
    proj = (lambda v: np.clip(v, LO, HI)) if projector == "clip" else proxreg.Box(LO, HI)
    solver = solver_cls(lambda u: A @ u + b, proj)  # the seed's rho = 0.9, alpha = beta = 0.8
    u, hist = solver.run(np.full(N, 0.3), max_iter=2000, tol=1e-11)
    np.testing.assert_allclose(u, u_ref, atol=1e-7)
    assert hist[-1] <= 1e-11 < hist[0]
    assert np.all(np.diff(hist) <= 1e-12)  # the residual falls at every step
    assert natural_residual(lambda v: A @ v + b, u, proxreg.Box(LO, HI), 0.9) <= 1e-10


def test_state_counts_and_residual():
    A, b = affine_problem(1)
    calls = {"T": 0, "P": 0}

    def T(u):
        calls["T"] += 1
        return A @ u + b

    def P(v):
        calls["P"] += 1
        return np.clip(v, LO, HI)

    for solver, per_update in ((Mann(T, P), 1), (TwoStep(T, P), 2)):
        calls.update(T=0, P=0)
        u = np.zeros(N)
        state = solver.init_state(u)
        assert isinstance(state, NVIState)
        assert (state.iteration, state.evaluations, state.projections) == (0, 1, 1)
        for _ in range(5):
            u, state = solver.update(u, state)
        assert state.iteration == 5
        assert state.evaluations == calls["T"] == 1 + 5 * per_update
        assert state.projections == calls["P"] == 1 + 5 * per_update
        assert state.uncertified == 0
        # the residual in the state is the natural residual at the returned u
        assert state.residual == pytest.approx(natural_residual(T, u, P, solver.rho), abs=1e-15)
        w = u - solver.rho * (A @ u + b)
        assert state.projection_distance == pytest.approx(np.linalg.norm(np.clip(w, LO, HI) - w))


def test_mann_update_formula():
    A, b = affine_problem(2)
    T = lambda u: A @ u + b  # noqa: E731
    P = lambda v: np.clip(v, LO, HI)  # noqa: E731
    u0 = np.array([0.5, -0.2, 0.1, 0.9])
    u1, _ = Mann(T, P, rho=0.5, alpha=0.3).update(u0, Mann(T, P, 0.5, 0.3).init_state(u0))
    np.testing.assert_allclose(u1, 0.7 * u0 + 0.3 * P(u0 - 0.5 * T(u0)))
    s = TwoStep(T, P, 0.5, 0.3, 0.6)
    u1, _ = s.update(u0, s.init_state(u0))
    mu = 0.4 * u0 + 0.6 * P(u0 - 0.5 * T(u0))
    np.testing.assert_allclose(u1, 0.7 * u0 + 0.3 * P(mu - 0.5 * T(mu)))


def test_solver_objects_have_no_hidden_state():
    A, b = affine_problem()
    solver = Mann(lambda u: A @ u + b, lambda v: np.clip(v, LO, HI))
    before = dict(vars(solver))
    u1, h1 = solver.run(np.zeros(N), max_iter=30, tol=0.0)
    u2, h2 = solver.run(np.zeros(N), max_iter=30, tol=0.0)
    assert dict(vars(solver)) == before
    np.testing.assert_array_equal(u1, u2)
    np.testing.assert_array_equal(h1, h2)
    assert len(h1) == 31
    with pytest.raises(AttributeError):
        solver.rho = 0.1


def test_schedules():
    A, b = affine_problem()
    seen = []

    def alpha(t):
        seen.append(t)
        return 1.0 / (t + 2)

    solver = Mann(lambda u: A @ u + b, lambda v: np.clip(v, LO, HI), alpha=alpha)
    solver.run(np.zeros(N), max_iter=4, tol=0.0)
    assert seen == [0, 1, 2, 3]
    bad = Mann(lambda u: A @ u + b, lambda v: np.clip(v, LO, HI), alpha=lambda t: 1.5)
    with pytest.raises(proxreg.OptionError,
                       match=re.escape("`alpha` schedule returned 1.5 at t=0; expected a number "
                                       "in [0, 1]")):
        bad.run(np.zeros(N))
    bad = TwoStep(lambda u: A @ u + b, lambda v: np.clip(v, LO, HI), beta=lambda t: "x")
    with pytest.raises(proxreg.OptionError, match=r"`beta` schedule returned 'x' at t=0"):
        bad.run(np.zeros(N))


# -- non-convex: a box minus a ball, projected exactly by proxreg ----------------------------
K = proxreg.Box([-2.0, -2.0], [2.0, 2.0]) - proxreg.Ball([0.0, 0.0], 1.0)


@pytest.mark.parametrize("solver_cls", [Mann, TwoStep])
def test_nonconvex_fixed_point_inside(solver_cls):
    u_star = np.array([1.2, -0.9])
    assert K.contains(u_star)
    solver = solver_cls(lambda u: u - u_star, K, alpha=1.0, beta=1.0) if solver_cls is TwoStep \
        else solver_cls(lambda u: u - u_star, K, alpha=1.0)
    u = np.array([-1.8, 1.5])
    state = solver.init_state(u)
    for _ in range(200):
        u, state = solver.update(u, state)
        assert K.contains(u)  # alpha = 1: every iterate is a projection, so it lies in K
        assert K.contains(state.projected)
        if state.residual <= 1e-10:
            break
    assert state.residual <= 1e-10
    np.testing.assert_allclose(u, u_star, atol=1e-9)
    assert state.uncertified == 0


@pytest.mark.parametrize("solver_cls", [Mann, TwoStep])
@pytest.mark.parametrize("alpha", [1.0, 0.8])
def test_nonconvex_fixed_point_is_projection_of_outside_target(solver_cls, alpha):
    u_star = np.array([0.3, 0.2])  # inside the removed ball, so outside K
    assert not K.contains(u_star)
    expected = proxreg.project(K, u_star).x
    solver = solver_cls(lambda u: u - u_star, K, alpha=alpha)
    u, hist = solver.run(np.array([1.5, -0.5]), max_iter=500, tol=1e-10)
    assert hist[-1] <= 1e-10
    np.testing.assert_allclose(u, expected, atol=1e-8)
    assert K.contains(u, tol=1e-8)
    assert natural_residual(lambda v: v - u_star, u, K, 0.9) <= 1e-9


def test_mann_iterates_may_leave_a_nonconvex_set_when_alpha_below_one():
    # documents the module note: (1-α)u + α·Proj is a chord, which can cut the removed ball
    u_star = np.array([0.0, -0.3])
    solver = Mann(lambda u: u - u_star, K, alpha=0.5)
    u = np.array([0.0, 1.0])  # on the sphere, in K
    state = solver.init_state(u)
    u1, state = solver.update(u, state)
    assert K.contains(state.projected)
    assert not K.contains(u1)


def test_projector_set_records_uncertified(monkeypatch):
    import dataclasses
    import sys

    mod = sys.modules["proxreg.project"]
    real = mod.project
    statuses = iter([proxreg.Status.OPTIMAL, proxreg.Status.NODE_LIMIT] * 10)

    def fake(K_, x, **kw):
        return dataclasses.replace(real(K_, x, **kw), status=next(statuses))

    monkeypatch.setattr(mod, "project", fake)
    solver = Mann(lambda u: u - np.array([0.3, 0.2]), K, alpha=1.0)
    u = np.array([1.5, -0.5])
    state = solver.init_state(u)
    assert state.uncertified == 0
    u, state = solver.update(u, state)
    assert state.uncertified == 1
    u, state = solver.update(u, state)
    assert state.uncertified == 1
    u, state = solver.update(u, state)
    assert (state.uncertified, state.projections) == (2, 4)
    statuses = iter([proxreg.Status.NODE_LIMIT] * 2)
    assert natural_residual(lambda v: v, np.array([0.1, 0.1]), K, 0.9) > 0
    with pytest.raises(proxreg.SolverError, match="not certified"):
        natural_residual(lambda v: v, np.array([0.1, 0.1]), K, 0.9, require_certified=True)


def test_empty_projector_set_raises():
    empty = proxreg.Ball([0.0, 0.0], 1.0) & proxreg.Halfspace([1.0, 0.0], -2.0)
    with pytest.raises(proxreg.ProxregError, match="empty|no feasible point"):
        Mann(lambda u: u, empty).run(np.zeros(2))


# -- validation ------------------------------------------------------------------------------
def T0(u):
    return u


def P0(v):
    return v


@pytest.mark.parametrize("kwargs, exc, message", [
    ({"rho": 0.0}, proxreg.OptionError, "`rho` must be > 0, got 0.0"),
    ({"rho": -1}, proxreg.OptionError, "`rho` must be > 0, got -1"),
    ({"rho": float("nan")}, proxreg.OptionError, "`rho` must be a finite number, got nan"),
    ({"alpha": 1.5}, proxreg.OptionError,
     "`alpha` must be a number in [0, 1] or a schedule t -> float, got 1.5"),
    ({"alpha": "0.5"}, proxreg.OptionError, "`alpha` must be a finite number, got '0.5'"),
    ({"beta": -0.1}, proxreg.OptionError, "`beta` must be a number in [0, 1]"),
    ({"operator": 3}, proxreg.OptionError, "`operator` must be callable u -> T(u), got int"),
    ({"projector": "K"}, proxreg.OptionError, "`projector` must be a proxreg Set or a callable"),
    ({"project_options": {"max_nodes": 3}}, proxreg.OptionError,
     "`project_options` need a proxreg Set as `projector`"),
    ({"projector": K, "project_options": {"nodes": 3}}, proxreg.OptionError,
     "`project_options` has unknown option(s) ['nodes']"),
])
def test_constructor_validation(kwargs, exc, message):
    args = {"operator": T0, "projector": P0, **kwargs}
    with pytest.raises(exc, match="^" + re.escape(message)):
        TwoStep(**args)


@pytest.mark.parametrize("u0, exc, message", [
    (np.zeros((2, 2)), proxreg.DimensionError, "`u0` must have shape (2,), got (2, 2)"),
    (np.zeros(3), proxreg.DimensionError, "`u0` must have shape (2,), got (3,)"),
    ([0.0, np.nan], proxreg.InvalidPointError, "`u0` must be finite"),
    (["a", 1], proxreg.InvalidPointError, "`u0` must be a 1-D array of numbers"),
])
def test_u0_validation(u0, exc, message):
    with pytest.raises(exc, match="^" + re.escape(message)):
        Mann(T0, K).run(u0)


def test_run_and_oracle_validation():
    s = Mann(T0, P0)
    with pytest.raises(proxreg.OptionError, match=r"`max_iter` must be an integer >= 0"):
        s.run(np.zeros(2), max_iter=-1)
    with pytest.raises(proxreg.OptionError, match=r"`tol` must be >= 0"):
        s.run(np.zeros(2), tol=-1.0)
    with pytest.raises(proxreg.DimensionError, match=r"`operator` must return shape \(2,\)"):
        Mann(lambda u: np.zeros(3), P0).run(np.zeros(2))
    with pytest.raises(proxreg.InvalidPointError, match=r"`operator` returned NaN"):
        Mann(lambda u: u * np.nan, P0).run(np.zeros(2))
    with pytest.raises(proxreg.DimensionError, match=r"`projector` must return shape \(2,\)"):
        Mann(T0, lambda v: v[:1]).run(np.zeros(2))
    with pytest.raises(proxreg.ProxregError):
        natural_residual(T0, np.zeros(2), P0, 0.0)


def test_natural_residual_zero_exactly_at_solution():
    A, b = affine_problem()
    u_ref = box_vi_solution(A, b)
    T = lambda u: A @ u + b  # noqa: E731
    box = proxreg.Box(LO, HI)
    assert natural_residual(T, u_ref, box, 0.9) < 1e-8
    assert natural_residual(T, np.zeros(N), box, 0.9) > 0.1
    clip = lambda v: np.clip(v, LO, HI)  # noqa: E731
    for rho in (0.1, 1.0, 2.0):
        u = np.full(N, 0.25)
        assert natural_residual(T, u, clip, rho) == pytest.approx(
            np.linalg.norm(u - clip(u - rho * T(u))))
