"""Gymnasium citizenship: check_env on wrapped envs, vector checks, rendering, make_vec_env."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import proxreg
import proxreg_rl.envs as envs
from proxreg_rl.wrappers import ProjectAction, VectorProjectAction

HEADLESS = "render_mode='human' needs an interactive matplotlib backend"
EXPECTED = ("we recommend using a symmetric and normalized space",  # Box not in [-1, 1]
            "is different from the unwrapped version",  # check_env of a wrapper: by design
            HEADLESS)

INTERVALS = proxreg.Box([-2.0], [-0.5]) | proxreg.Box([0.1], [0.9])   # closed form, 0.1 inexact
HOLE = proxreg.Box([-1.0], [1.0]) - proxreg.Ball([0.3], 0.25)        # branch and bound
RING = proxreg.Ball([0, 0], 3.0) - proxreg.Ball([0, 0], 1.0)          # 2-D, curved, B&B
DISC = proxreg.Ball([0.3, -0.2], 0.7) | proxreg.Box([2, 2], [3, 3])    # 2-D, closed form


def _checked(env, *, skip_render_check=False):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=skip_render_check)
    return [str(w.message) for w in caught if not any(e in str(w.message) for e in EXPECTED)]


@pytest.mark.parametrize("env_id, K", [
    ("Pendulum-v1", INTERVALS), ("Pendulum-v1", HOLE), ("MountainCarContinuous-v0", INTERVALS),
    ("proxreg_rl/SpringMass-v0", INTERVALS), ("proxreg_rl/CartPole-v0", HOLE),
    ("proxreg_rl/Arm-v0", RING), ("proxreg_rl/Bicycle-v0", DISC)])
def test_check_env_passes_on_the_wrapped_env(env_id, K):
    # Gymnasium's classic-control renderers need pygame (not a dependency): their render
    # modes are not ours to check; ours are checked in full
    third_party = not env_id.startswith("proxreg_rl/")
    env = ProjectAction(gymnasium.make(env_id), K, penalty=0.1)
    assert _checked(env, skip_render_check=third_party) == []
    # the recorded constructor arguments re-create the wrapper through the spec
    spec = env.spec
    assert spec.additional_wrappers[-1].name == "ProjectAction"
    again = spec.make()
    assert isinstance(again, ProjectAction) and again.K == K and again.penalty == 0.1


def test_check_env_passes_on_every_project_env_unwrapped_and_wrapped():
    for name, env_id in envs.ENV_IDS.items():
        dim = envs.systems.SYSTEMS[name].action_dim
        K = proxreg.Box([-1.0] * dim, [1.0] * dim) - proxreg.Ball([0.0] * dim, 0.5)
        assert _checked(gymnasium.make(env_id).unwrapped) == []
        assert _checked(ProjectAction(gymnasium.make(env_id), K)) == []


def _check_vector_env(venv, seed=3, steps=6):
    """The checks check_env makes, for a vector env (Gymnasium has no vector checker)."""
    n = venv.num_envs
    assert venv.observation_space.shape == (n,) + venv.single_observation_space.shape
    assert venv.action_space.shape == (n,) + venv.single_action_space.shape
    obs1, info1 = venv.reset(seed=seed)
    assert isinstance(info1, dict) and venv.observation_space.contains(obs1)
    rng = np.random.default_rng(0)
    low = np.maximum(venv.single_action_space.low, -3.0)
    high = np.minimum(venv.single_action_space.high, 3.0)
    actions = rng.uniform(low, high, size=(steps, n) + venv.single_action_space.shape)
    actions = actions.astype(venv.single_action_space.dtype)
    run1 = []
    for a in actions:
        obs, rew, term, trunc, info = venv.step(a)
        assert venv.observation_space.contains(obs)
        assert rew.shape == (n,) and term.shape == (n,) and trunc.shape == (n,)
        assert term.dtype == bool and trunc.dtype == bool
        for key, value in info.items():
            if not key.startswith("_") and isinstance(value, np.ndarray):
                assert value.shape[0] == n and info["_" + key].shape == (n,), key
        run1.append((obs.copy(), rew.copy(), info))
    # determinism under the same seed, and returned arrays are not reused
    obs2, _ = venv.reset(seed=seed)
    np.testing.assert_array_equal(obs1, obs2)
    assert obs1 is not obs2
    for a, (o1, r1, i1) in zip(actions, run1, strict=True):
        o2, r2, _, _, i2 = venv.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        for key in ("projection_distance", "projection_piece"):
            if key in i1:
                np.testing.assert_array_equal(i1[key], i2[key])
    venv.close()


class _VectorRecorder(gymnasium.vector.VectorWrapper):
    """Keeps every batch of actions that reached the vector environment."""

    def __init__(self, env):
        super().__init__(env)
        self.actions = []

    def step(self, actions):
        self.actions.append(np.array(actions))
        return self.env.step(actions)


@pytest.mark.parametrize("make", [
    lambda: gymnasium.make_vec("Pendulum-v1", num_envs=3, vectorization_mode="sync"),
    lambda: gymnasium.make_vec("proxreg_rl/SpringMass-v0", num_envs=3),   # native
    lambda: gymnasium.make_vec("proxreg_rl/SpringMass-v0", num_envs=3,
                               vectorization_mode="sync"),
])
def test_vector_wrapper_passes_the_vector_checks_and_keeps_actions_in_K(make):
    rec = _VectorRecorder(make())
    venv = VectorProjectAction(rec, INTERVALS, penalty=0.5)
    _check_vector_env(venv)
    A = np.concatenate(rec.actions)
    assert A.dtype == np.float32
    assert INTERVALS.contains(A.reshape(-1, 1).astype(float), tol=0.0).all()


def test_vector_wrapper_composes_with_gymnasium_vector_wrappers():
    from gymnasium.wrappers import vector as vw

    base = gymnasium.make_vec("proxreg_rl/Arm-v0", num_envs=4)
    rec = _VectorRecorder(base)
    venv = vw.RecordEpisodeStatistics(vw.NormalizeObservation(
        VectorProjectAction(vw.ClipAction(rec), RING)))
    venv.reset(seed=0)
    rng = np.random.default_rng(1)
    for _ in range(160):   # past one 150-step episode: the statistics wrapper reports it
        _, _, _, _, info = venv.step(rng.uniform(-2, 2, size=(4, 2)).astype(np.float32))
        if "episode" in info:
            break
    assert "episode" in info and info["_episode"].all()
    A = np.concatenate(rec.actions)
    assert RING.contains(A.astype(float), tol=0.0).all()
    # and the constructor arguments are recorded
    inner = venv.env.env
    assert isinstance(inner, VectorProjectAction) and inner._saved_kwargs["K"] == RING


# -- rendering --------------------------------------------------------------------------------

@pytest.mark.parametrize("env_id", list(envs.ENV_IDS.values()))
def test_rgb_array_render_is_a_plot_of_the_episode(env_id):
    env = gymnasium.make(env_id, render_mode="rgb_array")
    assert set(env.metadata["render_modes"]) == {"human", "rgb_array"}
    assert env.metadata["render_fps"] == round(1 / env.unwrapped._cls.dt)
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.shape == (360, 480, 3)
    assert first.std() > 0  # not a blank frame
    for _ in range(5):
        env.step(env.action_space.sample())
    assert not np.array_equal(env.render(), first)  # the curves grew
    env.close()


def test_human_render_degrades_with_one_clear_warning_when_headless():
    import matplotlib

    if matplotlib.get_backend().lower() != "agg":
        pytest.skip("an interactive matplotlib backend is available")
    env = gymnasium.make("proxreg_rl/SpringMass-v0", render_mode="human")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env.reset(seed=0)
        for _ in range(3):
            env.step(np.zeros(1, dtype=np.float32))
        assert env.render() is None
    msgs = [str(w.message) for w in caught if HEADLESS in str(w.message)]
    assert len(msgs) == 1 and "rgb_array" in msgs[0]
    env.close()


def test_render_mode_is_validated_and_none_renders_nothing():
    with pytest.raises(ValueError, match="`render_mode` must be None, 'human' or 'rgb_array'"):
        envs.SystemEnv("arm", render_mode="ansi")
    env = gymnasium.make("proxreg_rl/Arm-v0")
    env.reset(seed=0)
    assert env.render() is None


def test_vector_env_renders_one_frame_per_sub_environment():
    venv = gymnasium.make_vec("proxreg_rl/Bicycle-v0", num_envs=2, render_mode="rgb_array")
    venv.reset(seed=0)
    venv.step(np.zeros((2, 2), dtype=np.float32))
    frames = venv.render()
    assert len(frames) == 2 and all(f.shape == (360, 480, 3) for f in frames)


# -- float32 rounding ------------------------------------------------------------------------

def test_float32_actions_are_rounded_into_K():
    # projections onto a circle or onto the face at 0.1 are not float32 numbers: the plain
    # cast leaves K for some of them; the wrapper's rounding never does
    circle = proxreg.Ball([0.1, 0.2], 0.7)
    rng = np.random.default_rng(0)
    plain_outside = 0
    one_d = (INTERVALS, ~proxreg.Ball([0.05], 0.3), proxreg.Ball([0.1], 0.7) | proxreg.Halfspace(
        [-3.0], 3.3))   # the wrapper's scalar path
    cases = [(circle, 2), (~proxreg.Ball([0, 0], 0.3), 2)] + [(K, 1) for K in one_d]
    for K, dim in cases:
        env = ProjectAction(gymnasium.make("proxreg_rl/Arm-v0" if dim == 2 else
                                           "proxreg_rl/SpringMass-v0"), K)
        for a in rng.uniform(-1.5, 1.5, size=(300, dim)):
            y = env.action(a)
            assert y.dtype == np.float32
            assert K.contains(y.astype(float), tol=0.0)
            cast = proxreg.project(K, a).x.astype(np.float32).astype(float)
            plain_outside += not K.contains(cast, tol=0.0)
            assert np.max(np.abs(y - cast)) <= 2 * np.spacing(np.float32(np.max(np.abs(cast))))
    assert plain_outside > 0  # the rounding had something to do


# -- Stable-Baselines3's make_vec_env ---------------------------------------------------------

@pytest.mark.parametrize("env_id, K", [("proxreg_rl/SpringMass-v0", INTERVALS),
                                        ("Pendulum-v1", INTERVALS)])
def test_make_vec_env_accepts_the_wrapper(env_id, K):
    env_util = pytest.importorskip("stable_baselines3.common.env_util")
    venv = env_util.make_vec_env(env_id, n_envs=3, seed=0, wrapper_class=ProjectAction,
                                 wrapper_kwargs={"K": K})
    obs = venv.reset()
    assert obs.shape == (3,) + venv.observation_space.shape
    for _ in range(3):
        obs, rew, done, infos = venv.step(np.full((3, 1), 0.05, dtype=np.float32))
        assert all(i["projection_distance"] == pytest.approx(0.05, abs=1e-7) for i in infos)
    if env_id.startswith("proxreg_rl/"):
        assert venv.render_mode == "rgb_array"  # what make_vec_env asks for
        assert venv.get_images()[0].shape == (360, 480, 3)
    venv.close()


@pytest.mark.parametrize("K", [INTERVALS, DISC, ~proxreg.Ball([0.0], 0.4)])
def test_vector_compiled_rows_agree_with_the_batch_path(K):
    n = 6
    env_id = "proxreg_rl/SpringMass-v0" if K.dim == 1 else "proxreg_rl/Arm-v0"
    fast = VectorProjectAction(gymnasium.make_vec(env_id, num_envs=n), K)
    batch = VectorProjectAction(gymnasium.make_vec(env_id, num_envs=n), K)
    batch._fast = None  # as for more than 64 sub-environments: project_batch
    assert fast._fast is not None
    rng = np.random.default_rng(3)
    for _ in range(20):
        A = rng.uniform(-3, 3, size=(n, K.dim)).astype(np.float32)
        Yf, infof = fast._project(A)
        Yb, infob = batch._project(A)
        np.testing.assert_array_equal(Yf, Yb)
        for key in ("projection_distance", "projection_piece"):
            np.testing.assert_allclose(infof[key], infob[key], atol=1e-12)
        # the compiled rows pass a member through exactly (the batch formula of a ball may
        # move it by a rounding error, 1e-17, and then calls it unsafe)
        safe = K.contains(A.astype(float), tol=0.0)
        np.testing.assert_array_equal(infof["action_was_safe"], safe)
        np.testing.assert_array_equal(Yf[safe], A[safe])
        assert list(infof["projection_piece_label"]) == list(infob["projection_piece_label"])
        rf, rb = fast.last_result, batch.last_result
        assert rf.success.all() and len(rf) == n
        np.testing.assert_allclose(rf.x, rb.x, atol=1e-12)
        assert rf.piece_label == rb.piece_label
    with pytest.raises(proxreg.InvalidPointError, match="finite"):
        fast._project(np.full((n, K.dim), np.nan))
