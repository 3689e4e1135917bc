"""Environment steps per second for each action mode, on one core, measured in one run.

    python benchmarks/env_steps.py [--env dbfc_gym/Balance-v0] [--steps 300] [--rounds 5]

Each mode gets its own env; the modes are timed round-robin in blocks of ``--steps`` policy steps
(zero actions, pushes on, episodes reset when they end), so that machine noise hits them alike.
Prints the median steps/s per mode, simulated-time speed (sim s per wall s) and the ratio
dbfc / torque (cost of the DBFC layer relative to raw torques).
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium as gym
import numpy as np

import dbfc_gym  # noqa: F401
from envs.base import ACTION_MODES


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="dbfc_gym/Balance-v0")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core

    envs = {mode: gym.make(args.env, action_mode=mode) for mode in ACTION_MODES}
    for i, env in enumerate(envs.values()):
        env.reset(seed=i)
    rates: dict[str, list[float]] = {mode: [] for mode in ACTION_MODES}
    for _ in range(args.rounds):
        for mode, env in envs.items():
            action = np.zeros(env.action_space.shape, dtype=np.float32)
            start = time.perf_counter()
            for _ in range(args.steps):
                _, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    env.reset()
            rates[mode].append(args.steps / (time.perf_counter() - start))
    dt = envs["dbfc"].unwrapped.dt
    physics_hz = envs["dbfc"].unwrapped.n_substeps / dt
    print(f"{args.env}: policy at {1 / dt:.0f} Hz, physics at {physics_hz:.0f} Hz, one core")
    print(f"{'action mode':<15}{'steps/s':>10}{'sim x realtime':>16}")
    median = {mode: float(np.median(r)) for mode, r in rates.items()}
    for mode, rate in median.items():
        print(f"{mode:<15}{rate:>10.0f}{rate * dt:>16.2f}")
    print(f"ratio dbfc / torque (time per step): {median['torque'] / median['dbfc']:.1f}")
    print(f"ratio dbfc_residual / torque: {median['torque'] / median['dbfc_residual']:.1f}")


if __name__ == "__main__":
    main()
