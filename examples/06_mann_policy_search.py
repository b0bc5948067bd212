"""Safe policy search: the seed's Mann iteration on the spring-mass system, with its set K.

K = {‖θ‖² >= k, θ_1² + ... + θ_{n-1}² <= k, θ_n >= -√k} (the seed's section 5.1) is not
convex. Each Mann update takes an eNAC natural-gradient step and projects onto K exactly:
θ <- (1 - α) θ + α P_K[θ + ρ w], with the seed's α = 0.8 and ρ = 0.9. Every iterate stays in K.
Short run: 3 tasks, 25 updates of 50 episodes × 150 steps each.
"""

import time

import numpy as np

from proxreg_rl import systems
from proxreg_rl.constraints import PaperConstraint, choose_k
from proxreg_rl.learners import Mann, Sample
from proxreg_rl.policies import LinearGaussianPolicy, sample_sigma
from proxreg_rl.rollout import rollout

rng = np.random.default_rng(0)
system = systems.make("spring_mass", n_tasks=3, rng=rng)
policy = LinearGaussianPolicy.for_system(system)  # u = Kᵀx + σε, θ = K.ravel() (d = 2)
theta0 = policy.initial_theta(system.n_tasks, rng=rng)
sigma = sample_sigma(system.n_tasks, system.action_dim, rng=rng)
ks = choose_k(theta0)  # one k per task: the constraint binds from the start
constraints = [PaperConstraint(policy.n_params, float(k)) for k in ks]
print("k per task:", np.round(ks, 3))
print("θ0 in K:", [bool(c.contains(t[None])[0]) for c, t in zip(constraints, theta0, strict=True)])


def oracle(theta, rng):
    """Run 50 episodes of 150 steps per task at `theta`; return eNAC statistics."""
    ro = rollout(system, policy, theta, sigma, n_traj=50, horizon=150, rng=rng)
    cost = -ro.rewards
    discount = 0.9 ** np.arange(cost.shape[-1])
    return Sample(psi=ro.psi, returns=ro.returns, cost_returns=cost @ discount,
                  reward=ro.average_reward, cost=cost.mean(axis=(1, 2)))


learner = Mann(constraint=constraints, alpha=0.8, rho=0.9)
t0 = time.perf_counter()
state, history = learner.run(theta0, oracle, 25, rng)
elapsed = time.perf_counter() - t0

for s in history[::6]:  # iterations 1, 7, 13, 19, 25
    print(f"iteration {s.iteration:2d}: average reward {np.round(s.reward, 3)}, "
          f"projected {s.projected.astype(int)}, residual {np.round(s.residual, 3)}")
feasible = all(learner.contains(s.theta).all() for s in history)
print(f"\nevery iterate in K: {feasible}")
print(f"reward first -> last: {np.round(history[0].reward, 3)} -> "
      f"{np.round(history[-1].reward, 3)}")
print(f"projections: {sum(int(s.projected.sum()) for s in history)} of "
      f"{len(history) * system.n_tasks} steps left K and were projected back exactly; "
      f"{elapsed:.1f} s in all")
