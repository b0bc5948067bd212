"""A differentiable safety layer in plain torch, and a CleanRL-style loop behind the wrapper.

Part 1 (proxreg.torch): a policy head ends in ``ProjectionLayer(K)``, the certified
projection onto a non-convex set of torques (a ring 0.5 <= ‖u‖ <= 2 minus a forbidden
sector box). Its backward pass is the derivative of the projection on the active piece,
so the network trains end to end through the constraint: a behaviour-cloning fit of a
teacher whose actions lie in K, and every output of the network is in K at every step.
The gradient is checked once against central differences.

Part 2 (CleanRL style): a Gaussian policy trained by REINFORCE on the project's arm
environment, with ``ProjectAction`` inside ``make_env`` as CleanRL builds its vector
environments, and the same ring as the safe set; every executed action is checked.
"""

import gymnasium
import numpy as np
import torch

import proxreg
import proxreg.torch
import proxreg_rl.envs  # noqa: F401  (registers proxreg_rl/Arm-v0)
from proxreg_rl.wrappers import ProjectAction

torch.manual_seed(0)
torch.set_num_threads(1)
rng = np.random.default_rng(0)

K = (proxreg.Ball([0, 0], 2.0) - proxreg.Ball([0, 0], 0.5)) - proxreg.Box([0.2, 0.2], [3, 3])
print(f"K has {len(K.pieces)} normal-form pieces (a ring minus a box: not convex)")

# -- part 1: end-to-end training through the projection ---------------------------------------
states = torch.tensor(rng.normal(size=(32, 4)))
teacher = proxreg.torch.project(K, states[:, :2] * 1.5 - states[:, 2:] * 0.5)  # actions in K
layer = proxreg.torch.ProjectionLayer(K)
policy = torch.nn.Sequential(torch.nn.Linear(4, 32, dtype=torch.float64), torch.nn.Tanh(),
                             torch.nn.Linear(32, 2, dtype=torch.float64), layer)
opt = torch.optim.Adam(policy.parameters(), lr=0.02)
for step in range(30):
    opt.zero_grad()
    u = policy(states)
    loss = ((u - teacher) ** 2).sum(dim=1).mean()
    loss.backward()
    opt.step()
    assert K.contains(u.detach().numpy(), tol=1e-9).all()
    assert layer.last_result.success.all()
    if step % 10 == 0 or step == 29:
        print(f"step {step:2d}: imitation loss {loss.item():.4f}, "
              f"outputs in K {len(u)}/{len(u)}, certified {int(layer.last_result.success.sum())}")

x = torch.tensor([[0.1, -0.3], [1.0, 0.6], [-3.0, 0.2]], dtype=torch.float64,
                 requires_grad=True)
J = [proxreg.torch.jacobian(K, row) for row in x.detach().numpy()]
eps = 1e-6
fd = [np.column_stack([(proxreg.torch.project(K, torch.tensor(r + eps * e)[None])
                        - proxreg.torch.project(K, torch.tensor(r - eps * e)[None]))
                       .numpy()[0] / (2 * eps) for e in np.eye(2)])
      for r in x.detach().numpy()]
err = max(np.abs(a - b).max() for a, b in zip(J, fd, strict=True))
print(f"Jacobians at three points against central differences: max abs error {err:.1e}")

# -- part 2: a CleanRL-style REINFORCE loop behind ProjectAction --------------------------------
RING = proxreg.Ball([0, 0], 2.0) - proxreg.Ball([0, 0], 0.5)
executed = []


class ActionLog(gymnasium.Wrapper):
    def step(self, action):
        executed.append(np.array(action, copy=True))
        return self.env.step(action)


def make_env(env_id, seed):
    def thunk():
        env = gymnasium.make(env_id, max_episode_steps=50)
        env = ProjectAction(ActionLog(env), RING)      # the last transformation before the env
        env = gymnasium.wrappers.RecordEpisodeStatistics(env)
        env.action_space.seed(seed)
        return env
    return thunk


envs = gymnasium.vector.SyncVectorEnv([make_env("proxreg_rl/Arm-v0", i) for i in range(4)])
mean = torch.nn.Linear(4, 2)
log_std = torch.nn.Parameter(torch.zeros(2))
opt = torch.optim.Adam([*mean.parameters(), log_std], lr=0.02)
obs, _ = envs.reset(seed=0)
for it in range(4):
    logps, rewards = [], []
    for _ in range(50):
        o = torch.tensor(obs, dtype=torch.float32)
        dist = torch.distributions.Normal(mean(o), log_std.exp())
        a = dist.sample()
        logps.append(dist.log_prob(a).sum(1))
        obs, r, term, trunc, info = envs.step(a.numpy())
        rewards.append(torch.tensor(r, dtype=torch.float32))
    R = torch.stack(rewards).flip(0).cumsum(0).flip(0)          # returns to go
    adv = (R - R.mean()) / (R.std() + 1e-8)
    loss = -(torch.stack(logps) * adv).mean()
    opt.zero_grad()
    loss.backward()
    opt.step()
    print(f"iteration {it}: mean reward {torch.stack(rewards).mean().item():8.3f}, "
          f"projected {int((~info['action_was_safe']).sum())}/4 actions in the last step")
A = np.array(executed, dtype=float)
print(f"{len(A)} executed actions, all in the ring: {bool(RING.contains(A, tol=0.0).all())}; "
      f"‖u‖ in [{np.linalg.norm(A, axis=1).min():.3f}, {np.linalg.norm(A, axis=1).max():.3f}]")
assert RING.contains(A, tol=0.0).all()
