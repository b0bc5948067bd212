"""Train a torch policy whose weights must stay in a non-convex set, at every step.

A linear policy u = W x + b is fitted (by regression) to imitate an LQR-like controller on the
spring-mass system. Its weights W must satisfy 0.5 <= ‖W‖ and |W_ij| <= 2: inside a box,
outside a ball, a non-convex set. ProjectedOptimizer wraps SGD and projects W onto it after
every step; the bias b is not constrained and is left to SGD alone.
"""

import numpy as np
import torch

import proxreg
from proxreg_rl import systems
from proxreg_rl.wrappers import ProjectedOptimizer

torch.manual_seed(0)
torch.set_num_threads(1)  # tiny tensors: threads only add overhead
rng = np.random.default_rng(0)
system = systems.make("spring_mass", 1, rng=rng)

# data: states of the system and the "teacher" actions of a small gain controller
X = rng.uniform(-2, 2, size=(512, 2))
teacher = np.array([[-0.2, -0.3]])
U = X @ teacher.T + 0.05
Xt, Ut = torch.tensor(X), torch.tensor(U)

K = proxreg.Box([-2, -2], [2, 2]) - proxreg.Ball([0, 0], 0.5)  # ‖W‖ >= 0.5, |W_ij| <= 2
print(f"teacher gain {teacher.ravel()} has norm {np.linalg.norm(teacher):.3f} < 0.5: "
      "it is not allowed")

policy = torch.nn.Linear(2, 1, dtype=torch.float64)
with torch.no_grad():
    policy.weight.copy_(torch.tensor([[0.05, -0.05]]))  # starts inside the forbidden ball
opt = ProjectedOptimizer(torch.optim.SGD(policy.parameters(), lr=0.2), [policy.weight], K)
print(f"initial weight projected onto K at construction: moved {opt.last_result.distance:.3f}")

norms, moved = [], []
for step in range(100):
    opt.zero_grad()
    loss = torch.mean((policy(Xt) - Ut) ** 2)
    loss.backward()
    opt.step()
    W = policy.weight.detach().numpy().ravel()
    assert K.contains(W), f"constraint violated at step {step}"
    norms.append(np.linalg.norm(W))
    moved.append(opt.last_result.distance)
    if step % 25 == 0 or step == 99:
        print(f"step {step:3d}: loss {loss.item():.5f}, W = {np.round(W, 4)}, "
              f"‖W‖ = {norms[-1]:.4f}, projection moved {moved[-1]:.4f} "
              f"({opt.last_result.status.value})")

print(f"\nthe constraint held at all {len(norms)} steps: min ‖W‖ = {min(norms):.6f} >= 0.5")
print(f"steps where the projection was active: {sum(m > 0 for m in moved)}")
print(f"the learned W lies on the sphere ‖W‖ = 0.5 closest to the teacher's direction: "
      f"{np.round(policy.weight.detach().numpy().ravel() / 0.5, 3)} vs "
      f"{np.round(teacher.ravel() / np.linalg.norm(teacher), 3)}")
print(f"the unconstrained bias was learned freely: b = {policy.bias.item():.4f} "
      "(teacher 0.05; it also absorbs part of the constrained fit's residual)")
