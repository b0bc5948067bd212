"""Real RL code as clients of the wrappers: Stable-Baselines3 PPO and SAC, a CleanRL-style loop.

Every action that reaches the environment is recorded below the safety wrapper and checked
against ``K`` with proxreg's own membership test, at zero tolerance.
"""

import gymnasium
import numpy as np
import pytest

import proxreg
import proxreg_rl.envs  # noqa: F401  (registers the ids)
from proxreg_rl.wrappers import ProjectAction, VectorProjectAction

torch = pytest.importorskip("torch")
sb3 = pytest.importorskip("stable_baselines3")
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402

torch.set_num_threads(1)

PENDULUM_K = proxreg.Box([-2.0], [-0.5]) | proxreg.Box([0.1], [0.9])  # dead zone, asymmetric
SPRING_K = proxreg.Box([-20.0], [-1.0]) | proxreg.Box([2.0], [20.0])
ARM_K = proxreg.Ball([0, 0], 8.0) - proxreg.Ball([0, 0], 2.0)       # a ring: branch and bound


class ActionLog(gymnasium.Wrapper):
    """Appends every action that reaches the wrapped environment to ``log``."""

    def __init__(self, env, log):
        super().__init__(env)
        self.log = log

    def step(self, action):
        self.log.append(np.array(action, copy=True))
        return self.env.step(action)


def safe(env, K, log):
    """The wrapper_class for make_vec_env: log below the projection."""
    return ProjectAction(ActionLog(env, log), K)


def _all_in(K, log, n_min):
    A = np.array(log, dtype=float).reshape(len(log), -1)
    assert len(A) >= n_min
    assert K.contains(A, tol=0.0).all(), A[~K.contains(A, tol=0.0)][:5]
    return A


def small():
    """Small networks on the CPU (a fresh dict each time: SB3 edits policy_kwargs)."""
    return {"policy_kwargs": {"net_arch": [16, 16]}, "device": "cpu", "seed": 0, "verbose": 0}


def test_sb3_ppo_on_a_wrapped_pendulum():
    log = []
    env = safe(gymnasium.make("Pendulum-v1"), PENDULUM_K, log)
    model = sb3.PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=2, **small())
    model.learn(total_timesteps=256)
    A = _all_in(PENDULUM_K, log, 256)
    assert (A < 0).any() and (A > 0).any()  # both pieces used
    # the trained policy acts through the same wrapper at evaluation time
    obs, _ = env.reset(seed=1)
    for _ in range(20):
        action, _ = model.predict(obs, deterministic=True)
        obs, *_ = env.step(action)
    _all_in(PENDULUM_K, log, 276)


def test_sb3_sac_on_a_wrapped_pendulum():
    log = []
    env = safe(gymnasium.make("Pendulum-v1"), PENDULUM_K, log)
    model = sb3.SAC("MlpPolicy", env, learning_starts=64, batch_size=32, buffer_size=1000,
                    **small())
    model.learn(total_timesteps=200)
    _all_in(PENDULUM_K, log, 200)


def test_sb3_ppo_through_make_vec_env_on_a_project_env():
    log = []
    venv = make_vec_env("proxreg_rl/SpringMass-v0", n_envs=2, seed=0, wrapper_class=safe,
                        wrapper_kwargs={"K": SPRING_K, "log": log})
    model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=2, **small())
    model.learn(total_timesteps=256)
    _all_in(SPRING_K, log, 256)


def test_sb3_sac_through_make_vec_env_on_a_project_env_with_a_ring():
    log = []
    venv = make_vec_env("proxreg_rl/Arm-v0", n_envs=2, seed=0, wrapper_class=safe,
                        wrapper_kwargs={"K": ARM_K, "log": log})
    model = sb3.SAC("MlpPolicy", venv, learning_starts=40, batch_size=32, buffer_size=1000,
                    train_freq=2, **small())
    model.learn(total_timesteps=160)
    A = _all_in(ARM_K, log, 160)
    assert np.all(np.linalg.norm(A, axis=1) >= 2.0)


def test_the_issue_form_of_make_vec_env_trains():
    # exactly the call of the issue: wrapper_class=ProjectAction, wrapper_kwargs={"K": K};
    # the projection's info reaches SB3's callbacks
    seen = []

    class Check(sb3.common.callbacks.BaseCallback):
        def _on_step(self):
            for info in self.locals["infos"]:
                seen.append((info["projection_status"], info["projection_distance"]))
            return True

    venv = make_vec_env("proxreg_rl/SpringMass-v0", n_envs=2, seed=0,
                        wrapper_class=ProjectAction, wrapper_kwargs={"K": SPRING_K})
    sb3.PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, **small()).learn(
        64, callback=Check())
    assert len(seen) >= 64 and all(s == "optimal" for s, _ in seen)
    assert any(d > 0 for _, d in seen)


# -- a CleanRL-style loop (plain torch, gymnasium.vector.SyncVectorEnv) --------------------------

class Agent(torch.nn.Module):
    def __init__(self, obs_dim, act_dim):
        super().__init__()
        self.critic = torch.nn.Sequential(torch.nn.Linear(obs_dim, 32), torch.nn.Tanh(),
                                          torch.nn.Linear(32, 1))
        self.mean = torch.nn.Sequential(torch.nn.Linear(obs_dim, 32), torch.nn.Tanh(),
                                        torch.nn.Linear(32, act_dim))
        self.logstd = torch.nn.Parameter(torch.zeros(1, act_dim))

    def act(self, x, action=None):
        mean = self.mean(x)
        dist = torch.distributions.Normal(mean, self.logstd.expand_as(mean).exp())
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action).sum(1), dist.entropy().sum(1), self.critic(x)


def _cleanrl_ppo(envs, iterations=2, num_steps=64, seed=0):
    """The loop of CleanRL's ppo_continuous_action.py, shortened (GAE, clipped objective)."""
    torch.manual_seed(seed)
    n = envs.num_envs
    obs_dim = envs.single_observation_space.shape[0]
    act_dim = envs.single_action_space.shape[0]
    agent = Agent(obs_dim, act_dim)
    opt = torch.optim.Adam(agent.parameters(), lr=3e-4, eps=1e-5)
    obs_buf = torch.zeros(num_steps, n, obs_dim)
    act_buf = torch.zeros(num_steps, n, act_dim)
    logp_buf, rew_buf, done_buf, val_buf = (torch.zeros(num_steps, n) for _ in range(4))
    next_obs = torch.tensor(envs.reset(seed=seed)[0], dtype=torch.float32)
    next_done = torch.zeros(n)
    for _ in range(iterations):
        for t in range(num_steps):
            obs_buf[t], done_buf[t] = next_obs, next_done
            with torch.no_grad():
                action, logp, _, value = agent.act(next_obs)
            act_buf[t], logp_buf[t], val_buf[t] = action, logp, value.flatten()
            o, r, term, trunc, _ = envs.step(action.numpy())
            rew_buf[t] = torch.tensor(r, dtype=torch.float32)
            next_obs = torch.tensor(o, dtype=torch.float32)
            next_done = torch.tensor(np.logical_or(term, trunc), dtype=torch.float32)
        with torch.no_grad():
            next_value = agent.critic(next_obs).flatten()
            adv = torch.zeros_like(rew_buf)
            last = 0
            for t in reversed(range(num_steps)):
                nonterm = 1.0 - (next_done if t == num_steps - 1 else done_buf[t + 1])
                nv = next_value if t == num_steps - 1 else val_buf[t + 1]
                delta = rew_buf[t] + 0.99 * nv * nonterm - val_buf[t]
                adv[t] = last = delta + 0.99 * 0.95 * nonterm * last
            ret = adv + val_buf
        b_obs, b_act = obs_buf.reshape(-1, obs_dim), act_buf.reshape(-1, act_dim)
        b_logp, b_adv, b_ret = logp_buf.reshape(-1), adv.reshape(-1), ret.reshape(-1)
        for _ in range(2):
            _, newlogp, ent, newv = agent.act(b_obs, b_act)
            ratio = (newlogp - b_logp).exp()
            a = (b_adv - b_adv.mean()) / (b_adv.std() + 1e-8)
            pg = torch.max(-a * ratio, -a * ratio.clamp(0.8, 1.2)).mean()
            loss = pg + 0.5 * ((newv.flatten() - b_ret) ** 2).mean() - 0.0 * ent.mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
    return agent


def test_cleanrl_style_loop_with_the_wrapper_inside_make_env():
    log = []

    # CleanRL's make_env: the projection is the last transformation before the
    # environment (under ClipAction, which clips the raw policy output to the box)
    def make_env(env_id, K):
        def thunk():
            env = gymnasium.make(env_id)
            env = ProjectAction(ActionLog(env, log), K)
            env = gymnasium.wrappers.ClipAction(env)
            env = gymnasium.wrappers.RecordEpisodeStatistics(env)
            return gymnasium.wrappers.NormalizeObservation(env)
        return thunk

    envs = gymnasium.vector.SyncVectorEnv([make_env("Pendulum-v1", PENDULUM_K)
                                           for _ in range(2)])
    _cleanrl_ppo(envs)
    _all_in(PENDULUM_K, log, 2 * 2 * 64)


def test_cleanrl_style_loop_with_the_vector_wrapper_on_the_native_vector_env():
    from gymnasium.wrappers import vector as vw

    log = []

    class VectorLog(gymnasium.vector.VectorWrapper):
        def step(self, actions):
            log.extend(np.array(actions, copy=True))
            return self.env.step(actions)

    base = gymnasium.make_vec("proxreg_rl/SpringMass-v0", num_envs=4)
    envs = vw.NormalizeObservation(vw.RecordEpisodeStatistics(
        vw.ClipAction(VectorProjectAction(VectorLog(base), SPRING_K))))
    _cleanrl_ppo(envs)
    _all_in(SPRING_K, log, 4 * 2 * 64)
