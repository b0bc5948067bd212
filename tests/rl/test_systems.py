"""Tests of the six benchmark systems and the shared integrator."""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from proxreg_rl import systems
from proxreg_rl.policies import LinearGaussianPolicy, sample_sigma
from proxreg_rl.rollout import STATE_BOUND, rollout
from proxreg_rl.systems.arm import Arm
from proxreg_rl.systems.integrate import euler_step, integrate_step, rk4_step, wrap_angle

NAMES = systems.NAMES
LINEAR = [name for name in NAMES if name != "arm"]
G = 9.81
PI = np.pi

# Written out from the seed's Table 1 and the README's model choices (floors, fixed
# values), independently of the library's RANGES tables.
TABLE = {
    "spring_mass": {"m": (3, 5), "k": (1, 7), "d": (0.01, 0.1)},
    "double_spring_mass": {
        "m1": (1, 7),
        "m2": (1, 10),
        "k1": (1, 5),
        "k2": (1, 7),
        "d1": (0.01, 0.1),
        "d2": (0.01, 0.1),
    },
    "cartpole": {"mc": (0.05, 1), "mp": (0.05, 1), "l": (0.2, 0.8), "d": (0.01, 0.1)},
    "double_pendulum": {
        "m0": (1.5, 3.5),
        "m1": (0.055, 0.1),
        "m2": (0.055, 0.1),
        "l1": (0.4, 0.8),
        "l2": (0.5, 0.9),
        "mu": (0.03, 0.07),
    },
    "bicycle": {
        "m": (10, 14),
        "a": (0.2, 0.6),
        "h": (0.4, 0.8),
        "b": (0.4, 0.8),
        "c": (0.1, 1),
        "lam": (PI / 3, 8 * PI / 18),
        "speed": (20, 20),
    },
    "arm": {"l1": (3, 5), "l2": (3, 5), "m1": (0.05, 1), "m2": (0.05, 1), "friction": (0.1, 0.1)},
}
# name: (state_dim, action_dim, dt, integrator, start box upper end)
SPEC = {
    "spring_mass": (2, 1, 0.05, euler_step, 2.0),
    "double_spring_mass": (4, 1, 0.05, euler_step, 5.0),
    "cartpole": (4, 1, 0.05, euler_step, PI / 6),
    "double_pendulum": (6, 1, 0.01, euler_step, 1.0),
    "bicycle": (2, 2, 0.01, euler_step, 1.0),
    "arm": (4, 2, 0.01, rk4_step, 1.0),
}


def test_names_in_order():
    assert NAMES == (
        "spring_mass",
        "double_spring_mass",
        "cartpole",
        "double_pendulum",
        "bicycle",
        "arm",
    )


def test_make_validates_its_arguments():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="valid names are spring_mass, double_spring_mass"):
        systems.make("pendulum", rng=rng)
    for bad in (0, -1, 2.5, True, "3"):
        with pytest.raises(ValueError, match="`n_tasks` must be a positive int"):
            systems.make("arm", bad, rng=rng)
    for bad in (None, 0, np.random.RandomState(0)):
        with pytest.raises(TypeError, match="`rng` must be a numpy.random.Generator"):
            systems.make("arm", 2, rng=bad)


@pytest.mark.parametrize("name", NAMES)
def test_dimensions_shapes_and_start_states(name):
    ds, da, dt, _, high = SPEC[name]
    rng = np.random.default_rng(1)
    system = systems.make(name, 4, rng=rng)
    assert (system.name, system.state_dim, system.action_dim, system.dt) == (name, ds, da, dt)
    assert system.n_tasks == 4 and system.start_mean.shape == (4, ds)
    assert np.all((system.start_mean >= 0) & (system.start_mean <= high))
    np.testing.assert_array_equal(system.goal, np.zeros(ds))
    x = system.reset(20_000, rng=rng)
    assert x.shape == (4, 20_000, ds)
    np.testing.assert_allclose(x.mean(1), system.start_mean, atol=5e-4)
    np.testing.assert_allclose(x.std(1), 1e-2, rtol=0.05)
    u = rng.normal(size=(4, 20_000, da))
    np.testing.assert_allclose(system.reward(x, u), -np.linalg.norm(x, axis=-1))
    assert system.step(x, u).shape == x.shape
    with pytest.raises(ValueError, match="`state` must have shape"):
        system.step(x[:2], u[:2])
    with pytest.raises(ValueError, match="`action` must have shape"):
        system.step(x, u[..., :1] if da > 1 else np.concatenate([u, u], -1))


@pytest.mark.parametrize("name", NAMES)
def test_parameters_lie_in_table_ranges(name):
    system = systems.make(name, 300, rng=np.random.default_rng(2))
    params = system.params
    assert {f.name for f in dataclasses.fields(params)} == set(TABLE[name])
    for field, (lo, hi) in TABLE[name].items():
        value = getattr(params, field)
        assert value.shape == (300,)
        assert value.min() >= lo and value.max() <= hi, field
        if hi > lo:  # sampled, not fixed: it should fill the range
            assert value.max() - value.min() > 0.9 * (hi - lo), field
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.__setattr__(dataclasses.fields(params)[0].name, np.zeros(300))
    with pytest.raises(ValueError, match="read-only"):
        getattr(params, dataclasses.fields(params)[0].name)[0] = 1.0


@pytest.mark.parametrize("name", NAMES)
def test_batched_step_equals_row_by_row_step(name):
    rng = np.random.default_rng(3)
    system = systems.make(name, 3, rng=rng)
    x = system.reset(4, rng=rng) + rng.normal(scale=3.0, size=(3, 4, system.state_dim))
    x[:, 0] *= 40.0  # exercise clipping and angle wrapping
    u = rng.normal(scale=5.0, size=(3, 4, system.action_dim))
    batched = system.step(x, u)
    for k in range(3):
        one_task = system.select(k)
        for b in range(4):
            row = one_task.step(x[k : k + 1, b : b + 1], u[k : k + 1, b : b + 1])
            np.testing.assert_allclose(batched[k, b], row[0, 0], rtol=1e-12, atol=1e-12)
            # also without a batch axis
            flat = one_task.derivative(x[k : k + 1, b], u[k : k + 1, b])
            np.testing.assert_allclose(system.derivative(x, u)[k, b], flat[0], rtol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_step_uses_the_documented_integrator(name):
    _, _, dt, stepper, _ = SPEC[name]
    rng = np.random.default_rng(4)
    system = systems.make(name, 2, rng=rng)
    x = system.reset(3, rng=rng)  # small states: no clipping or wrapping is triggered
    u = rng.normal(size=(2, 3, system.action_dim))
    np.testing.assert_allclose(system.step(x, u), stepper(system.derivative, x, u, dt))


def test_post_step_limits():
    rng = np.random.default_rng(5)
    sm = systems.make("spring_mass", 1, rng=rng)
    out = sm.step(np.array([[[100.0, 0.0], [-100.0, 0.0]]]), np.zeros((1, 2, 1)))
    np.testing.assert_array_equal(out[0, :, 0], [20.0, -20.0])
    cp = systems.make("cartpole", 1, rng=rng)
    out = cp.step(np.array([[[9.0, 0.0, 3 * PI, 0.0]]]), np.zeros((1, 1, 1)))
    assert out[0, 0, 0] == 5.0 and -PI < out[0, 0, 2] <= PI
    bk = systems.make("bicycle", 1, rng=rng)
    out = bk.step(np.array([[[-7.0, 0.0]]]), np.zeros((1, 1, 2)))
    assert -PI < out[0, 0, 0] <= PI
    angles = np.linspace(-20, 20, 1001)
    wrapped = wrap_angle(angles)
    assert np.all((wrapped > -PI) & (wrapped <= PI))
    np.testing.assert_allclose(np.exp(1j * wrapped), np.exp(1j * angles), atol=1e-12)
    assert wrap_angle(np.array(PI)) == PI and wrap_angle(np.array(-PI)) == PI
    with pytest.raises(ValueError, match="`method` must be one of"):
        integrate_step(sm.derivative, np.zeros((1, 2)), np.zeros((1, 1)), 0.1, "leapfrog")


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_rollout(name):
    def run(seed):
        rng = np.random.default_rng(seed)
        system = systems.make(name, 2, rng=rng)
        pol = LinearGaussianPolicy.for_system(system)
        theta = pol.initial_theta(2, rng=rng)
        sigma = sample_sigma(2, system.action_dim, rng=rng)
        return rollout(system, pol, theta, sigma, n_traj=3, horizon=20, rng=rng)

    a, b, c = run(11), run(11), run(12)
    for field in ("states", "actions", "rewards", "psi", "returns", "average_reward"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert not np.array_equal(a.states, c.states)


@pytest.mark.parametrize("name", NAMES)
def test_shared_integrator_agrees_with_solve_ivp(name):
    rng = np.random.default_rng(6)
    system = systems.make(name, 2, rng=rng)
    x0 = system.reset(3, rng=rng)
    u = rng.normal(size=(2, 3, system.action_dim))  # held constant over the interval
    horizon, dt = 1.0, 1e-3
    x = x0
    for _ in range(round(horizon / dt)):
        x = rk4_step(system.derivative, x, u, dt)
    ref = (
        solve_ivp(
            lambda t, y: system.derivative(y.reshape(x0.shape), u).ravel(),
            (0.0, horizon),
            x0.ravel(),
            method="RK45",
            rtol=1e-10,
            atol=1e-12,
        )
        .y[:, -1]
        .reshape(x0.shape)
    )
    scale = np.abs(ref).max()
    np.testing.assert_allclose(x, ref, rtol=1e-7, atol=1e-8 * scale)


def _task_params(system, k):
    return {
        f.name: float(getattr(system.params, f.name)[k]) for f in dataclasses.fields(system.params)
    }


def _ab_spring_mass(p):
    m, k, d = p["m"], p["k"], p["d"]
    return np.array([[0, 1], [-k / m, -d / m]]), np.array([[0], [1 / m]])


def _ab_double_spring_mass(p):
    m1, m2, k1, k2, d1, d2 = (p[n] for n in ("m1", "m2", "k1", "k2", "d1", "d2"))
    a = np.array(
        [
            [0, 0, 1, 0],
            [0, 0, 0, 1],
            [-(k1 + k2) / m1, k2 / m1, -(d1 + d2) / m1, d2 / m1],
            [k2 / m2, -k2 / m2, d2 / m2, -d2 / m2],
        ]
    )
    return a, np.array([[0], [0], [0], [1 / m2]])


def _ab_cartpole(p):
    mc, mp, l, d = p["mc"], p["mp"], p["l"], p["d"]  # noqa: E741
    inertia = mp * l**2 / 3
    q = inertia * (mc + mp) + mc * mp * l**2
    a = np.array(
        [
            [0, 1, 0, 0],
            [0, -(inertia + mp * l**2) * d / q, mp**2 * G * l**2 / q, 0],
            [0, 0, 0, 1],
            [0, -mp * l * d / q, mp * G * l * (mc + mp) / q, 0],
        ]
    )
    return a, np.array([[0], [(inertia + mp * l**2) / q], [0], [mp * l / q]])


def _ab_double_pendulum(p):
    m0, m1, m2, l1, l2, mu = (p[n] for n in ("m0", "m1", "m2", "l1", "l2", "mu"))
    a = np.array(
        [
            [0, 1, 0, 0, 0, 0],
            [0, -mu / m0, -m1 * G / m0, 0, -m2 * G / m0, 0],
            [0, 0, 0, 1, 0, 0],
            [0, mu / (l1 * m0), G / l1 * (1 + m1 / m0), 0, m2 * G / (l1 * m0), 0],
            [0, 0, 0, 0, 0, 1],
            [0, mu / (l2 * m0), m1 * G / (l2 * m0), 0, G / l2 * (1 + m2 / m0), 0],
        ]
    )
    b = np.array([[0], [1 / m0], [0], [-1 / (m0 * l1)], [0], [-1 / (m0 * l2)]])
    return a, b


def _ab_bicycle(p):
    m, a_, h, b_, c, lam, v = (p[n] for n in ("m", "a", "h", "b", "c", "lam", "speed"))
    j, d = m * h**2, m * a_ * h
    gam = v**2 * np.sin(lam) - b_ * G * np.cos(lam)
    a = np.array(
        [
            [0, 1],
            [
                -m * G**2 * (b_ * h * np.cos(lam) - a_ * c * np.sin(lam)) / (gam * j),
                -d * v * G / (gam * j),
            ],
        ]
    )
    b = np.array(
        [
            [0, 0],
            [
                b_ * (v**2 * h - a_ * c * G) / (a_ * c * gam * j),
                d * v * b_ / (a_ * c * m * gam * j),
            ],
        ]
    )
    return a, b


AB = {
    "spring_mass": _ab_spring_mass,
    "double_spring_mass": _ab_double_spring_mass,
    "cartpole": _ab_cartpole,
    "double_pendulum": _ab_double_pendulum,
    "bicycle": _ab_bicycle,
}


@pytest.mark.parametrize("name", LINEAR)
def test_linear_derivative_matches_the_equations(name):
    rng = np.random.default_rng(7)
    system = systems.make(name, 3, rng=rng)
    k = 1
    a, b = AB[name](_task_params(system, k))
    x = rng.normal(size=(3, 5, system.state_dim))
    u = rng.normal(size=(3, 5, system.action_dim))
    expected = x[k] @ a.T + u[k] @ b.T
    np.testing.assert_allclose(system.derivative(x, u)[k], expected, rtol=1e-12, atol=1e-12)


def _arm_energy_cartesian(x, p):
    """Kinetic energy of the two point masses from their Cartesian velocities."""
    q1, q2, dq1, dq2 = np.moveaxis(x, -1, 0)
    l1, l2, m1, m2 = (p[n][:, None] for n in ("l1", "l2", "m1", "m2"))
    l1, l2 = l1[..., None], l2[..., None]  # broadcast against the Cartesian axis
    v1 = l1 * dq1[..., None] * np.stack([-np.sin(q1), np.cos(q1)], -1)
    v2 = v1 + l2 * (dq1 + dq2)[..., None] * np.stack([-np.sin(q1 + q2), np.cos(q1 + q2)], -1)
    return 0.5 * m1 * np.sum(v1**2, -1) + 0.5 * m2 * np.sum(v2**2, -1)


def _arm_energy_mass_matrix(x, p):
    """Kinetic energy 1/2 qdot^T M(q) qdot, M written out from the arm's equations of motion."""
    q2, dq1, dq2 = x[..., 1], x[..., 2], x[..., 3]
    l1, l2, m1, m2 = (p[n][:, None] for n in ("l1", "l2", "m1", "m2"))
    c = np.cos(q2)
    m11 = (m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c
    m12 = m2 * l2**2 + m2 * l1 * l2 * c
    m22 = m2 * l2**2
    return 0.5 * (m11 * dq1**2 + 2 * m12 * dq1 * dq2 + m22 * dq2**2)


def test_arm_conserves_energy_without_friction_or_torque():
    rng = np.random.default_rng(8)
    base = systems.make("arm", 3, rng=rng)
    params = dataclasses.replace(base.params, friction=np.zeros(3))
    arm = Arm(params, base.start_mean)
    p = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    x0 = arm.reset(4, rng=rng) + rng.normal(size=(3, 4, 4))  # generic angles and rates
    u = np.zeros((3, 4, 2))
    e0 = _arm_energy_cartesian(x0, p)
    np.testing.assert_allclose(_arm_energy_mass_matrix(x0, p), e0, rtol=1e-12)
    x = x0
    for _ in range(1000):
        x = rk4_step(arm.derivative, x, u, 1e-3)
    np.testing.assert_allclose(_arm_energy_cartesian(x, p), e0, rtol=1e-8)
    ref = (
        solve_ivp(
            lambda t, y: arm.derivative(y.reshape(x0.shape), u).ravel(),
            (0.0, 1.0),
            x0.ravel(),
            method="RK45",
            rtol=1e-11,
            atol=1e-12,
        )
        .y[:, -1]
        .reshape(x0.shape)
    )
    np.testing.assert_allclose(_arm_energy_cartesian(ref, p), e0, rtol=1e-8)
    # with the default friction the energy decays monotonically
    energies = [e0]
    x = x0
    for _ in range(100):
        x = base.step(x, u)
        energies.append(_arm_energy_cartesian(x, p))
    assert np.all(np.diff(np.array(energies), axis=0) < 0)


@pytest.mark.parametrize("name", NAMES)
def test_unstable_policy_gives_finite_clipped_rollouts(name):
    rng = np.random.default_rng(9)
    system = systems.make(name, 2, rng=rng)
    pol = LinearGaussianPolicy.for_system(system)
    theta = np.full((2, pol.n_params), 1e3)
    sigma = sample_sigma(2, system.action_dim, rng=rng)
    with np.errstate(all="raise"):
        r = rollout(system, pol, theta, sigma, n_traj=4, horizon=100, rng=rng)
    for field in ("states", "actions", "rewards", "psi", "returns", "average_reward"):
        assert np.all(np.isfinite(getattr(r, field))), field
    assert np.abs(r.states).max() <= STATE_BOUND
    assert np.all(r.n_clipped > 0)
