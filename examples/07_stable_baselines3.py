"""Stable-Baselines3 trains unchanged behind ProjectAction: every executed action is safe.

PPO and SAC learn Pendulum-v1 through a dead-zone actuator, |u| in [0.3, 2]: the set
[-2, -0.3] ∪ [0.3, 2] is not convex, so clipping cannot enforce it; ProjectAction projects
each action onto it. Then PPO trains on the project's own spring-mass environment through
``make_vec_env(..., wrapper_class=ProjectAction, wrapper_kwargs={"K": K})`` with a penalty on
the projection distance. A small logging wrapper under the projection records what the
environment executes, and proxreg checks every recorded action (tolerance 0).

Short budgets (a few thousand steps, seconds): this shows the plumbing, not a trained agent.
Needs the `rl` extra: pip install -e ".[torch,rl]".
"""

import gymnasium
import numpy as np
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.env_util import make_vec_env

import proxreg
import proxreg_rl.envs  # noqa: F401  (registers proxreg_rl/SpringMass-v0 and the others)
from proxreg_rl.wrappers import ProjectAction

torch.set_num_threads(1)
DEAD_ZONE = proxreg.Box([-2.0], [-0.3]) | proxreg.Box([0.3], [2.0])


class ActionLog(gymnasium.Wrapper):
    """Records every action the environment receives."""

    def __init__(self, env, log):
        super().__init__(env)
        self.log = log

    def step(self, action):
        self.log.append(np.array(action, copy=True))
        return self.env.step(action)


def safe(env, K, log, penalty=0.0):
    return ProjectAction(ActionLog(env, log), K, penalty=penalty)


def report(name, K, log, model, env):
    A = np.array(log, dtype=float).reshape(len(log), -1)
    inside = K.contains(A, tol=0.0)
    obs, _ = env.reset(seed=123)
    ret = 0.0
    for _ in range(200):
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, _ = env.step(action)
        ret += reward
        if terminated or truncated:
            break
    print(f"{name}: {len(A)} actions executed, all in K: {bool(inside.all())}; "
          f"smallest |u| {np.abs(A).min():.3f}; greedy episode return {ret:.1f}")
    assert inside.all()


def small():  # small networks on the CPU (a fresh dict: SB3 edits policy_kwargs)
    return {"device": "cpu", "seed": 0, "verbose": 0, "policy_kwargs": {"net_arch": [32, 32]}}


log = []
env = safe(gymnasium.make("Pendulum-v1"), DEAD_ZONE, log)
ppo = PPO("MlpPolicy", env, n_steps=512, batch_size=128, n_epochs=4, **small())
ppo.learn(total_timesteps=1024)
report("PPO on Pendulum-v1 ", DEAD_ZONE, log, ppo, env)

log = []
env = safe(gymnasium.make("Pendulum-v1"), DEAD_ZONE, log)
sac = SAC("MlpPolicy", env, learning_starts=200, batch_size=64, buffer_size=5000, **small())
sac.learn(total_timesteps=400)
report("SAC on Pendulum-v1 ", DEAD_ZONE, log, sac, env)

# the project's environment, four copies through SB3's make_vec_env; forces of at least 1 N
FORCE = proxreg.Box([-20.0], [-1.0]) | proxreg.Box([1.0], [20.0])
log = []
venv = make_vec_env("proxreg_rl/SpringMass-v0", n_envs=4, seed=0, wrapper_class=safe,
                    wrapper_kwargs={"K": FORCE, "log": log, "penalty": 0.1})
vppo = PPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=4, **small())
vppo.learn(total_timesteps=1024)
report("PPO on SpringMass  ", FORCE, log, vppo,
       safe(gymnasium.make("proxreg_rl/SpringMass-v0"), FORCE, []))
frame = venv.get_images()[0]
print(f"make_vec_env asked for render_mode='rgb_array': a frame is {frame.shape} {frame.dtype}")
