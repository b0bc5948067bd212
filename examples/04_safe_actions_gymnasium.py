"""Safe actions in a Gymnasium environment: ProjectAction with a non-convex action set.

The spring-mass system is driven by a PD controller. An actuator with a dead zone can only
push with 0.1 <= |u| <= 2: the action set [-2, -0.1] ∪ [0.1, 2] is non-convex. ProjectAction
projects every action onto it before the environment sees it and reports, in `info`, how far
each action moved, onto which piece, and whether it was already safe.
"""

import gymnasium
import numpy as np

import proxreg
import proxreg_rl.envs  # noqa: F401  (registers proxreg_rl/SpringMass-v0 and the others)
from proxreg_rl.wrappers import ProjectAction, VectorProjectAction

K = proxreg.Box([-2.0], [-0.1]) | proxreg.Box([0.1], [2.0])  # dead zone |u| < 0.1
gain = np.array([3.0, 2.0])  # u = -gain · x  (position, velocity)

for penalty in (0.0, 1.0):
    env = ProjectAction(gymnasium.make("proxreg_rl/SpringMass-v0"), K, penalty=penalty)
    obs, _ = env.reset(seed=0)
    ret, moved, dist, pieces, done = 0.0, 0, 0.0, set(), False
    while not done:
        obs, reward, terminated, truncated, info = env.step([-gain @ obs])
        ret += reward
        moved += not info["action_was_safe"]
        dist += info["projection_distance"]
        pieces.add(info["projection_piece_label"])
        assert K.contains(env.action([-gain @ obs]))
        done = terminated or truncated
    print(f"penalty={penalty}: return {ret:8.3f}, {moved}/150 actions projected, "
          f"total distance moved {dist:.3f}, pieces used {sorted(pieces)}, "
          f"final |x| = {np.linalg.norm(obs):.3f}")
print("last info:", {k: info[k] for k in sorted(info)})

# The native vector environment: 16 tasks stepped as one System, every row projected at once.
venv = VectorProjectAction(gymnasium.make_vec("proxreg_rl/SpringMass-v0", num_envs=16), K)
obs, _ = venv.reset(seed=1)
total = np.zeros(16)
for _ in range(150):
    obs, rew, term, trunc, info = venv.step(-obs @ gain[:, None])
    total += rew
print(f"\nvector env, 16 tasks: mean return {total.mean():.3f}, "
      f"safe actions in the last step: {int(info['action_was_safe'].sum())}/16")

# A general set goes through branch and bound: a two-link arm whose torque must stay in a
# ring 0.2 <= |τ| <= 1.5 (exact projection onto the outside of the inner disc).
ring = proxreg.Ball([0, 0], 1.5) - proxreg.Ball([0, 0], 0.2)
arm = ProjectAction(gymnasium.make("proxreg_rl/Arm-v0"), ring)
obs, _ = arm.reset(seed=0)
statuses = set()
for _ in range(50):
    q, dq = obs[:2], obs[2:]
    obs, _, _, _, info = arm.step(-2.0 * q - 1.0 * dq)
    statuses.add(info["projection_status"])
r = arm.last_result
print(f"\narm with a ring of torques: statuses {statuses}; last projection: "
      f"distance {r.distance:.4f}, {r.nodes} nodes, backend {r.backend}")
