"""proxreg_rl.envs (Gymnasium adapter) and proxreg_rl.wrappers (safe actions, projected params)."""

import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import proxreg
import proxreg_rl.envs as envs
from proxreg_rl import systems
from proxreg_rl.wrappers import (
    ProjectAction,
    ProjectedOptimizer,
    VectorProjectAction,
    project_params,
)

IDS = list(envs.ENV_IDS.values())
NORMALISED = "we recommend using a symmetric and normalized space"
HEADLESS = "render_mode='human' needs an interactive matplotlib backend"


# -- environments ---------------------------------------------------------------------------

@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes(env_id):
    env = gymnasium.make(env_id)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # the only remarks are the documented ones: the action box is not [-1, 1]; and (check_env
    # makes one env per render mode) "human" on a headless machine shows nothing
    others = [str(w.message) for w in caught
              if NORMALISED not in str(w.message) and HEADLESS not in str(w.message)]
    assert others == []
    assert env.spec.max_episode_steps == 150


@pytest.mark.parametrize("name", systems.NAMES)
def test_spaces_match_the_system(name):
    env = gymnasium.make(envs.ENV_IDS[name])
    cls = systems.SYSTEMS[name]
    assert env.observation_space.shape == (cls.state_dim,)
    assert env.action_space.shape == (cls.action_dim,)
    assert env.action_space.dtype == np.float32 and env.observation_space.dtype == np.float32
    assert np.all(env.action_space.high == envs.ACTION_BOUNDS[name])
    assert np.all(env.action_space.low == -envs.ACTION_BOUNDS[name])
    assert np.all(env.observation_space.high == envs.STATE_BOUND)
    small = gymnasium.make(envs.ENV_IDS[name], action_bound=2.0)
    assert np.all(small.action_space.high == 2.0)
    for paper in (None, "paper"):
        free = gymnasium.make(envs.ENV_IDS[name], action_bound=paper)
        assert np.all(np.isinf(free.action_space.high)) and not free.action_space.is_bounded()
    wide = gymnasium.make(envs.ENV_IDS[name], dtype=np.float64)
    assert wide.action_space.dtype == np.float64 and wide.observation_space.dtype == np.float64
    with pytest.raises(ValueError, match="`action_bound` must be"):
        gymnasium.make(envs.ENV_IDS[name], action_bound=-1.0)
    with pytest.raises(ValueError, match="`dtype` must be"):
        gymnasium.make(envs.ENV_IDS[name], dtype=np.int32)


def test_episode_is_150_steps_with_reward_minus_norm_of_the_state():
    env = gymnasium.make("proxreg_rl/SpringMass-v0")
    obs, info = env.reset(seed=3)
    assert info == {}
    rewards, n = [], 0
    while True:
        prev = obs
        obs, r, terminated, truncated, _ = env.step(np.array([0.5]))
        rewards.append(r)
        assert r == pytest.approx(-np.linalg.norm(prev))
        assert not terminated
        n += 1
        if truncated:
            break
    assert n == 150


def test_float32_observations_are_the_float64_state_rounded():
    env = gymnasium.make("proxreg_rl/CartPole-v0").unwrapped
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        assert obs.dtype == np.float32 and env.observation_space.contains(obs)
        np.testing.assert_array_equal(obs, env.state.astype(np.float32))
        assert env.state.dtype == np.float64  # the dynamics run in float64
        obs, *_ = env.step(np.array([-0.3], dtype=np.float32))


def test_episode_rewards_equal_a_rollout_of_the_same_task():
    env = gymnasium.make("proxreg_rl/CartPole-v0", dtype=np.float64).unwrapped
    obs, _ = env.reset(seed=0)
    system = env.system
    xs, rs = [obs], []
    for _ in range(20):
        obs, r, *_ = env.step(np.array([-0.3]))
        xs.append(obs)
        rs.append(r)
    x = xs[0][None, None]
    for t in range(20):
        assert rs[t] == pytest.approx(float(system.reward(x, np.full((1, 1, 1), -0.3))[0, 0]))
        x = system.step(x, np.full((1, 1, 1), -0.3))
        np.testing.assert_allclose(x[0, 0], xs[t + 1])


def test_seed_fixes_task_and_start_and_the_task_option_fixes_the_task():
    env = gymnasium.make("proxreg_rl/Arm-v0").unwrapped
    a, _ = env.reset(seed=7)
    params_a = env.system.params
    b, _ = env.reset(seed=7)
    np.testing.assert_array_equal(a, b)
    c, _ = env.reset(seed=8)
    assert not np.array_equal(a, c)
    assert env.system.params.m1[0] != params_a.m1[0]  # a new task per reset

    task = systems.make("arm", 5, rng=np.random.default_rng(0)).select(2)
    env.reset(seed=1, options={"task": task})
    assert env.system is task
    fixed = gymnasium.make("proxreg_rl/Arm-v0", task=task).unwrapped
    for s in range(3):
        fixed.reset(seed=s)
        assert fixed.system is task
    x0 = np.array([0.1, 0.2, 0.0, 0.0])
    obs, _ = env.reset(options={"state": x0})
    np.testing.assert_array_equal(obs, x0.astype(np.float32))
    np.testing.assert_array_equal(env.state, x0)
    with pytest.raises(ValueError, match="holding 1 task"):
        env.reset(options={"task": systems.make("arm", 2, rng=np.random.default_rng(0))})
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"goal": 1})
    with pytest.raises(ValueError, match="unknown system"):
        envs.SystemEnv("pendulum")


def test_states_stay_finite_and_in_the_observation_space_under_huge_actions():
    env = gymnasium.make("proxreg_rl/CartPole-v0")
    env.reset(seed=0)
    for _ in range(150):
        obs, r, *_ = env.step(env.action_space.high)
        assert env.observation_space.contains(obs) and np.isfinite(r)


@pytest.mark.parametrize("env_id", IDS)
def test_vector_env_is_native_and_matches_the_single_env(env_id):
    n = 3
    venv = gymnasium.make_vec(env_id, num_envs=n)
    assert isinstance(venv.unwrapped, envs.SystemVectorEnv)
    env = gymnasium.make(env_id)
    obs, _ = venv.reset(seed=11)
    assert obs.shape == (n,) + env.observation_space.shape
    assert venv.unwrapped.system.n_tasks == n  # one System steps every sub-environment
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(5, n) + env.action_space.shape)
    v_steps = [venv.step(a) for a in actions]
    for i in range(n):
        o, _ = env.reset(seed=11 + i)
        np.testing.assert_array_equal(o, obs[i])
        for t in range(5):
            o, r, term, trunc, _ = env.step(actions[t, i])
            np.testing.assert_allclose(o, v_steps[t][0][i], rtol=1e-12, atol=1e-12)
            assert r == pytest.approx(v_steps[t][1][i], rel=1e-12)
            assert term == v_steps[t][2][i] and trunc == v_steps[t][3][i]


def test_vector_env_truncates_then_autoresets_on_the_next_step():
    venv = gymnasium.make_vec("proxreg_rl/SpringMass-v0", num_envs=2, max_episode_steps=4)
    venv.reset(seed=0)
    tasks_before = venv.unwrapped.system.params.m.copy()
    for t in range(4):
        _, _, term, trunc, _ = venv.step(np.zeros((2, 1)))
        assert not term.any()
        assert trunc.all() == (t == 3)
    obs, rew, term, trunc, _ = venv.step(np.zeros((2, 1)))
    np.testing.assert_array_equal(rew, 0.0)
    assert not trunc.any() and not term.any()
    assert not np.array_equal(venv.unwrapped.system.params.m, tasks_before)  # new tasks
    np.testing.assert_array_equal(obs, venv.unwrapped.state.astype(np.float32))


def test_vector_env_fixed_task_and_seed_list():
    task = systems.make("bicycle", 2, rng=np.random.default_rng(0))
    venv = envs.SystemVectorEnv(2, "bicycle", task=task)
    a, _ = venv.reset(seed=[5, 9])
    np.testing.assert_array_equal(venv.system.params.m, task.params.m)
    env = envs.SystemEnv("bicycle", task=task.select(1))
    b, _ = env.reset(seed=9)
    np.testing.assert_array_equal(a[1], b)
    with pytest.raises(ValueError, match="list of 2 seeds"):
        venv.reset(seed=[1, 2, 3])


# -- ProjectAction -----------------------------------------------------------------------------

class Recorder(gymnasium.Wrapper):
    """Remembers the action that reached the environment."""

    def step(self, action):
        self.last_action = np.array(action)  # a copy, in the dtype it arrived in
        return self.env.step(action)


UNION_OF_INTERVALS = proxreg.Box([-3], [-0.5]) | proxreg.Box([0.5], [3])  # closed form
NONCONVEX_GENERAL = proxreg.Box([-3], [3]) - proxreg.Ball([0.2], 0.5)    # branch and bound
ARM_SET = proxreg.Ball([0, 0], 2) - (proxreg.Ball([0, 0], 0.5) | proxreg.Box([1, -2], [2, 0]))
FIELDS = {"projection_distance": float, "projection_piece": int, "projection_piece_label": str,
          "action_was_safe": bool, "projection_status": str}


@pytest.mark.parametrize("env_id, K", [("proxreg_rl/SpringMass-v0", UNION_OF_INTERVALS),
                                        ("proxreg_rl/SpringMass-v0", NONCONVEX_GENERAL),
                                        ("proxreg_rl/Arm-v0", ARM_SET)])
def test_projected_actions_lie_in_K_and_safe_actions_pass_unchanged(env_id, K):
    rec = Recorder(gymnasium.make(env_id))
    env = ProjectAction(rec, K)
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    for a in rng.uniform(-4, 4, size=(15, K.dim)):
        _, _, _, _, info = env.step(a)
        for key, typ in FIELDS.items():
            assert isinstance(info[key], typ), key
        assert rec.last_action.dtype == np.float32  # the env's dtype
        assert K.contains(rec.last_action.astype(float), tol=0.0)  # in K exactly, after rounding
        moved = np.linalg.norm(rec.last_action - a)
        assert info["projection_distance"] == pytest.approx(moved, abs=1e-6)
        assert info["projection_status"] == "optimal"
        assert info["action_was_safe"] == bool(K.contains(a, tol=0.0)) or moved < 1e-9
        if info["action_was_safe"]:
            np.testing.assert_array_equal(rec.last_action, a.astype(np.float32))
        assert 0 <= info["projection_piece"] < len(K.pieces)
        assert info["projection_piece_label"] == K.pieces[info["projection_piece"]].label
    safe = np.full(K.dim, 1.0)
    assert K.contains(safe)
    _, _, _, _, info = env.step(safe)
    assert info["action_was_safe"] and info["projection_distance"] == 0.0
    np.testing.assert_array_equal(rec.last_action, safe)


def test_projection_is_the_nearest_safe_action():
    env = ProjectAction(gymnasium.make("proxreg_rl/SpringMass-v0"), NONCONVEX_GENERAL)
    grid = np.linspace(-3, 3, 60001)[:, None]
    members = grid[NONCONVEX_GENERAL.contains(grid)]
    for a in (0.1, 0.3, 0.69, -0.29, 5.0):
        y = env.action(np.array([a]))
        assert y.dtype == np.float32  # the env's action dtype: float32 rounding
        assert abs(float(y[0]) - a) <= np.min(np.abs(members[:, 0] - a)) + 1e-7
        assert NONCONVEX_GENERAL.contains(y.astype(float), tol=0.0)


CUSP = (proxreg.Box([-10.0, -10.0], [10.0, 10.0])
        - proxreg.Ball([0.8606536802343496, 2.4235462481411156], 2.598946744840146)
        - proxreg.Ball([-3.8044240029423593, 3.654439618534033], 2.959353976776117)
        - proxreg.Ball([-1.1222149784056576, -0.8444950309958603], 2.0))
"""A box minus three balls whose spheres meet pairwise near (-1.62, 1.66): projections onto
that corner, where no float32 cell corner around the answer is in K."""


def _float32_grid(y, k):
    """Every float32 point within ``k`` ulps of ``y`` per coordinate, by integer steps of the
    ordered bit patterns (independent of ``numpy.nextafter``)."""
    b = y.astype(np.float32).view(np.int32).astype(np.int64)
    o = np.where(b >= 0, b, -(b & 0x7FFFFFFF))  # monotone in the float's value
    axes = [oi + np.arange(-k, k + 1) for oi in o]
    G = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, y.size)
    bits = np.where(G >= 0, G, (-G) | 0x80000000).astype(np.uint32).view(np.int32)
    return bits.view(np.float32).astype(np.float64)


def test_actions_at_a_corner_of_K_are_float32_members():
    env = ProjectAction(gymnasium.make("proxreg_rl/Bicycle-v0"), CUSP)
    rng = np.random.default_rng(8103)
    corner = 0
    for a in np.array([-1.62, 1.66]) + rng.uniform(-0.3, 0.3, size=(300, 2)):
        a32 = a.astype(np.float32)
        r = proxreg.project(CUSP, a32.astype(np.float64))
        plain = r.x.astype(np.float32).astype(np.float64)
        y = env.action(a32).astype(np.float64)
        if CUSP.contains(y, tol=0.0) and not CUSP.contains(plain, tol=0.0):
            corner += 1
        G = _float32_grid(r.x, 8)
        if CUSP.contains(G, tol=0.0).any():  # a float32 member within 8 ulps: executed in K
            assert CUSP.contains(y, tol=0.0), (a32, y, CUSP.violation(y))
        assert np.max(np.abs(y - r.x) / np.spacing(np.abs(r.x).astype(np.float32))) <= 8.5
    assert corner >= 1  # the draw reaches corners where the cast alone leaves K


def test_penalty_subtracts_penalty_times_distance():
    plain = ProjectAction(gymnasium.make("proxreg_rl/SpringMass-v0"), UNION_OF_INTERVALS)
    penal = ProjectAction(gymnasium.make("proxreg_rl/SpringMass-v0"), UNION_OF_INTERVALS,
                          penalty=2.5)
    plain.reset(seed=4)
    penal.reset(seed=4)
    for a in (0.1, 1.0, -0.2, 7.0):
        _, r0, *_, i0 = plain.step(np.array([a]))
        _, r1, *_, i1 = penal.step(np.array([a]))
        assert r1 == pytest.approx(r0 - 2.5 * i0["projection_distance"])
    assert i1["projection_distance"] == pytest.approx(4.0)


def test_project_action_validates_K_penalty_and_options():
    env = gymnasium.make("proxreg_rl/Arm-v0")
    with pytest.raises(proxreg.DimensionError, match="dimension 1 but the action space"):
        ProjectAction(env, UNION_OF_INTERVALS)
    with pytest.raises(TypeError, match="proxreg set"):
        ProjectAction(env, [0, 1])
    with pytest.raises(ValueError, match="penalty"):
        ProjectAction(env, ARM_SET, penalty=-1)
    with pytest.raises(proxreg.OptionError, match="unknown option"):
        ProjectAction(env, ARM_SET, max_node=3)
    with pytest.raises(TypeError, match="Box"):
        ProjectAction(gymnasium.make("CartPole-v1"), UNION_OF_INTERVALS)


def test_vector_project_action_projects_every_row_and_reports_arrays():
    n = 4
    venv = VectorProjectAction(gymnasium.make_vec("proxreg_rl/Arm-v0", num_envs=n), ARM_SET,
                               penalty=1.0)
    plain = gymnasium.make_vec("proxreg_rl/Arm-v0", num_envs=n)
    venv.reset(seed=2)
    plain.reset(seed=2)
    A = np.array([[0.1, 0.0], [3.0, 0.0], [-1.0, 1.0], [1.5, -1.0]])
    Y = venv.actions(A)
    assert ARM_SET.contains(Y, tol=1e-7).all()
    np.testing.assert_array_equal(Y[2], A[2])  # already safe
    obs, rew, term, trunc, info = venv.step(A)
    _, rew0, *_ = plain.step(Y)
    np.testing.assert_allclose(rew, rew0 - info["projection_distance"])
    np.testing.assert_allclose(info["projection_distance"], np.linalg.norm(Y - A, axis=1))
    assert info["action_was_safe"].tolist() == [False, False, True, False]
    for key in FIELDS:
        assert info[key].shape == (n,) and info["_" + key].all()
    assert list(info["projection_status"]) == ["optimal"] * n


def test_vector_penalty_skips_sub_environments_being_reset():
    venv = VectorProjectAction(
        gymnasium.make_vec("proxreg_rl/SpringMass-v0", num_envs=2, max_episode_steps=2),
        UNION_OF_INTERVALS, penalty=10.0)
    venv.reset(seed=0)
    venv.step(np.zeros((2, 1)))
    venv.step(np.zeros((2, 1)))       # truncated
    _, rew, *_ = venv.step(np.zeros((2, 1)))  # autoreset step: action ignored, reward 0
    np.testing.assert_array_equal(rew, 0.0)


# -- parameters --------------------------------------------------------------------------------

PARAM_SET = proxreg.Box([-1] * 4, [1] * 4) - proxreg.Ball([0] * 4, 0.9)  # non-convex


def test_project_params_agrees_with_project_and_keeps_the_shape():
    rng = np.random.default_rng(0)
    for theta in rng.uniform(-1.5, 1.5, size=(10, 2, 2)):
        y, res = project_params(theta, PARAM_SET)
        ref = proxreg.project(PARAM_SET, theta.reshape(-1))
        assert y.shape == (2, 2)
        np.testing.assert_allclose(y.reshape(-1), ref.x, atol=1e-9)
        assert res.distance == pytest.approx(ref.distance, abs=1e-9)
        assert PARAM_SET.contains(y.reshape(-1), tol=1e-7)
    with pytest.raises(proxreg.DimensionError, match="4 entries"):
        project_params(np.zeros(3), PARAM_SET)


def _training(projected: bool, K, dtype):
    torch = pytest.importorskip("torch")
    gen = torch.Generator().manual_seed(0)
    w = torch.nn.Parameter(torch.rand(2, 2, generator=gen, dtype=dtype) * 0.2)  # inside the hole
    b = torch.nn.Parameter(torch.randn(3, generator=gen, dtype=dtype))
    target_w = torch.tensor([[0.1, -0.2], [0.05, 0.3]], dtype=dtype)  # inside the ball: unsafe
    target_b = torch.tensor([1.0, -2.0, 0.5], dtype=dtype)
    inner = torch.optim.Adam([w, b], lr=0.05)
    opt = ProjectedOptimizer(inner, [w], K) if projected else inner
    ws, bs, results = [w.detach().clone()], [b.detach().clone()], []
    for _ in range(40):
        opt.zero_grad()
        loss = ((w - target_w) ** 2).sum() + ((b - target_b) ** 2).sum()  # separable
        loss.backward()
        opt.step()
        ws.append(w.detach().clone())
        bs.append(b.detach().clone())
        if projected:
            results.append(opt.last_result)
    return ws, bs, results


@pytest.mark.parametrize("dtype_name, tol", [("float64", 1e-9), ("float32", 1e-6)])
def test_projected_optimizer_keeps_params_in_K_every_step(dtype_name, tol):
    torch = pytest.importorskip("torch")
    dtype = getattr(torch, dtype_name)
    ws, bs, results = _training(True, PARAM_SET, dtype)
    for w in ws[1:]:
        assert PARAM_SET.contains(w.double().reshape(-1).numpy(), tol=tol)
    assert all(isinstance(r, proxreg.ProjectionResult) and r.success for r in results)
    assert any(r.distance > 0 for r in results)  # the constraint was active
    # the unconstrained parameters follow exactly the plain optimizer's path
    _, bs_plain, _ = _training(False, PARAM_SET, dtype)
    for b, b_plain in zip(bs, bs_plain, strict=True):
        assert torch.equal(b, b_plain)


def test_projected_optimizer_validates_and_forwards():
    torch = pytest.importorskip("torch")
    w = torch.nn.Parameter(torch.zeros(4, dtype=torch.float64))
    other = torch.nn.Parameter(torch.zeros(4, dtype=torch.float64))
    inner = torch.optim.SGD([w], lr=0.1)
    opt = ProjectedOptimizer(inner, [w], PARAM_SET)
    assert PARAM_SET.contains(w.detach().numpy())  # projected at construction
    assert opt.last_result.distance == pytest.approx(0.9)
    assert opt.param_groups is inner.param_groups
    assert opt.state_dict().keys() == inner.state_dict().keys()
    with pytest.raises(proxreg.DimensionError, match="8 entries in total but `K` has dimension 4"):
        ProjectedOptimizer(torch.optim.SGD([w, other], lr=0.1), [w, other], PARAM_SET)
    with pytest.raises(ValueError, match="optimizer's parameters"):
        ProjectedOptimizer(inner, [other], PARAM_SET)
    with pytest.raises(TypeError, match="torch.optim.Optimizer"):
        ProjectedOptimizer("sgd", [w], PARAM_SET)
    # a closure is passed through and its loss returned
    loss = opt.step(lambda: torch.tensor(3.0))
    assert float(loss) == 3.0


def test_imports_without_torch_and_the_error_names_the_extra():
    code = """
import sys
sys.modules["torch"] = None   # make `import torch` fail
import proxreg, proxreg_rl, proxreg_rl.wrappers, proxreg_rl.envs
from proxreg_rl.wrappers import ProjectedOptimizer
try:
    ProjectedOptimizer(None, [], proxreg.Ball([0], 1))
except ImportError as exc:
    assert str(exc) == "ProjectedOptimizer needs torch: pip install 'proxreg[torch]'", exc
else:
    raise SystemExit("no ImportError")
"""
    subprocess.run([sys.executable, "-c", code], check=True)


def test_import_proxreg_rl_does_not_import_gymnasium():
    code = "import sys, proxreg_rl; assert 'gymnasium' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)
