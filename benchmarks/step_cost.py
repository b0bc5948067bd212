"""Per-step cost of ProjectAction against the unwrapped environment, in the same run.

    python benchmarks/step_cost.py            # ~1 min; --quick for a smoke run

Rows (Pendulum-v1, actions uniform in [-2, 2], half of them outside each set):

* ``raw``: ``PendulumEnv.step`` (``env.unwrapped``), no wrapper at all;
* ``make``: the ``gymnasium.make("Pendulum-v1")`` stack (TimeLimit, OrderEnforcing,
  PassiveEnvChecker), what a user wraps: the baseline of the ratios;
* ``make + ProjectAction(union of two boxes)``: closed form, compiled projector;
* ``make + ProjectAction(box minus a ball)``: no closed form, branch and bound per action.

Then the projection alone (one action) through each path, and the wall time of a short PPO
run (Stable-Baselines3) wrapped and unwrapped. Each figure is the minimum over repeats of the
mean over a block of steps; the load average is printed with them.
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium
import numpy as np

import proxreg
from proxreg.fast import compile_projector
from proxreg_rl.wrappers import ProjectAction

UNION = proxreg.Box([-2.0], [-0.5]) | proxreg.Box([0.5], [2.0])
HOLE = proxreg.Box([-2.0], [2.0]) - proxreg.Ball([0.1], 0.6)


def _time_steps(env, actions, repeats):
    best = np.inf
    for _ in range(repeats):
        env.reset(seed=0)
        step = env.step
        t0 = time.perf_counter()
        for a in actions:
            step(a)
        best = min(best, (time.perf_counter() - t0) / len(actions))
    return best


def _time_calls(fn, args, repeats):
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for a in args:
            fn(a)
        best = min(best, (time.perf_counter() - t0) / len(args))
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    parser.add_argument("--no-ppo", action="store_true", help="skip the PPO timing")
    args = parser.parse_args()
    repeats = 3 if args.quick else 15
    rng = np.random.default_rng(0)
    # 199 steps: one Pendulum episode minus one, so no truncation inside a block
    actions = rng.uniform(-2, 2, size=(199, 1)).astype(np.float32)
    print(f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} "
          f"(2 cores shared); {repeats} repeats of {len(actions)} steps, min of the means")

    rows = {
        "raw PendulumEnv (env.unwrapped)": gymnasium.make("Pendulum-v1").unwrapped,
        "make (gymnasium.make stack)": gymnasium.make("Pendulum-v1"),
        "make + ProjectAction(union of two boxes)": ProjectAction(
            gymnasium.make("Pendulum-v1"), UNION),
        "make + ProjectAction(box minus a ball)": ProjectAction(
            gymnasium.make("Pendulum-v1"), HOLE),
    }
    # interleave the rows so that a load change hits all of them
    times = {k: np.inf for k in rows}
    for _ in range(repeats):
        for name, env in rows.items():
            times[name] = min(times[name], _time_steps(env, actions, 1))
    base = times["make (gymnasium.make stack)"]
    raw = times["raw PendulumEnv (env.unwrapped)"]
    print("\nper step                                    µs    × make   × raw")
    for name, t in times.items():
        print(f"  {name:<40s} {t * 1e6:7.1f}  {t / base:6.2f}  {t / raw:6.2f}")

    print("\nprojection of one action (no env)            µs")
    a64 = [a.astype(np.float64) for a in actions]
    wrapped_union = rows["make + ProjectAction(union of two boxes)"]
    wrapped_hole = rows["make + ProjectAction(box minus a ball)"]
    proj = compile_projector(UNION)
    calls = {
        "ProjectAction(union)._project (wrapper path)": (wrapped_union._project, actions),
        "compiled projector proj(x), union": (proj, a64),
        "proxreg.project(union, x)": (lambda a: proxreg.project(UNION, a), a64),
        "proxreg.project_batch(union, x[None])": (
            lambda a: proxreg.project_batch(UNION, a[None]), a64),
        "ProjectAction(box - ball)._project": (wrapped_hole._project, actions),
    }
    for name, (fn, xs) in calls.items():
        t = _time_calls(fn, xs, repeats)
        print(f"  {name:<44s} {t * 1e6:7.1f}")

    if args.no_ppo:
        return
    try:
        import torch
        from stable_baselines3 import PPO
    except ImportError:
        print("\nPPO: stable-baselines3 not installed (pip install -e '.[rl]')")
        return
    torch.set_num_threads(1)
    steps = 1024 if args.quick else 4096
    kw = {"n_steps": 512, "batch_size": 128, "n_epochs": 2, "device": "cpu", "seed": 0,
          "policy_kwargs": {"net_arch": [32, 32]}}
    wall = {"unwrapped": np.inf, "wrapped (union)": np.inf}
    for _ in range(2 if args.quick else 3):
        for name in wall:
            env = gymnasium.make("Pendulum-v1")
            if name != "unwrapped":
                env = ProjectAction(env, UNION)
            model = PPO("MlpPolicy", env, **kw)
            t0 = time.perf_counter()
            model.learn(total_timesteps=steps)
            wall[name] = min(wall[name], time.perf_counter() - t0)
    print(f"\nPPO, {steps} steps (SB3, MlpPolicy 32x32, 1 thread)     s")
    for name, t in wall.items():
        print(f"  {name:<44s} {t:7.2f}")
    print(f"  ratio wrapped / unwrapped                    "
          f"{wall['wrapped (union)'] / wall['unwrapped']:7.3f}")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
