"""Time one iteration of the Figure 3 protocol per system and extrapolate the full protocol.

    python benchmarks/protocol.py [--iterations 3] [--tasks 10] [--trajectories 50] [--horizon 150]

For each system, one *group* (all three methods x all tasks, stepped together in batched
rollouts, with eNAC and projections: exactly what ``proxreg-rl reproduce`` runs) is timed over a
few iterations.  The full protocol estimate is ``sum over systems of (seconds per iteration x
1000)``, serial, and divided by ``min(jobs, 6)`` for ``--jobs``.  The baseline is a
straightforward loop, per run, per trajectory, per step, calling the system's own ``step`` and
the policy's ``sample`` and ``grad_log_prob`` on one state; it is timed for a few steps and
scaled to the same work (2 rollouts for two-step, 1 for the others).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from proxreg_rl import systems
from proxreg_rl.experiment import Protocol, RunKey, run_group, task_setup
from proxreg_rl.learners import METHODS
from proxreg_rl.policies import LinearGaussianPolicy


def time_group(name: str, proto: Protocol) -> float:
    keys = [RunKey(name, m, t) for m in proto.methods for t in range(proto.tasks)]
    t0 = time.perf_counter()
    run_group(proto, name, keys)
    return (time.perf_counter() - t0) / proto.iterations


def time_naive(name: str, proto: Protocol, steps: int = 3) -> float:
    """Seconds per protocol iteration of the per-run/per-trajectory/per-step Python loop."""
    setup = task_setup(name, range(proto.tasks), proto.seed)
    rng = np.random.default_rng(0)
    n_traj = min(proto.trajectories, 10)
    t0 = time.perf_counter()
    for task in range(proto.tasks):
        one = setup.system.select(task)
        policy = LinearGaussianPolicy.for_system(one)
        theta, sigma = setup.theta0[[task]], setup.sigma[[task]]
        for _ in range(n_traj):
            x = one.reset(1, rng=rng)
            psi = np.zeros(policy.n_params)
            for t in range(steps):
                u = policy.sample(theta, x, sigma, rng=rng)
                psi += 0.9**t * policy.grad_log_prob(theta, x, u, sigma)[0, 0]
                _ = one.reward(x, u)
                x = one.step(x, u)
    per_step_traj = (time.perf_counter() - t0) / (proto.tasks * n_traj * steps)
    rollouts = sum(2 if m == "two_step" else 1 for m in proto.methods) * proto.tasks
    return per_step_traj * rollouts * proto.trajectories * proto.horizon


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--tasks", type=int, default=10)
    ap.add_argument("--trajectories", type=int, default=50)
    ap.add_argument("--horizon", type=int, default=150)
    ap.add_argument("--projection", default="exact", choices=("exact", "decomposition"))
    ap.add_argument("--systems", default=",".join(systems.NAMES))
    args = ap.parse_args()
    names = args.systems.split(",")
    proto = Protocol(systems=tuple(names), tasks=args.tasks, iterations=args.iterations,
                     trajectories=args.trajectories, horizon=args.horizon,
                     projection=args.projection)
    print(f"one iteration = {len(METHODS)} methods x {args.tasks} tasks x {args.trajectories} "
          f"trajectories x {args.horizon} steps (two-step: 2 rollouts), projection="
          f"{args.projection}")
    print(f"{'system':<20}{'s/iter':>10}{'naive s/iter':>14}{'ratio':>8}")
    total = naive_total = 0.0
    for name in names:
        sec = time_group(name, proto)
        naive = time_naive(name, proto)
        total += sec
        naive_total += naive
        print(f"{name:<20}{sec:>10.4f}{naive:>14.2f}{naive / sec:>8.0f}x")
    full = total * 1000
    print(f"full protocol (1000 iterations): {full:.0f} s serial, {full / 2:.0f} s with --jobs 2 "
          f"(ideal split); naive loop: {naive_total * 1000 / 3600:.1f} h; "
          f"ratio {naive_total / total:.0f}x")


if __name__ == "__main__":
    main()
