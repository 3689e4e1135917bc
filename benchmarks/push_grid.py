"""How many pushes of a grid the scripted stepper survives: a robustness count that does not assume
survival is monotonic in the impulse (a bisection does).

    python benchmarks/push_grid.py [--robot humanoid] [--env dbfc_gym/Recover-v0]
                                   [--fractions 0.75 2.5 0.25] [--seed 0]
                                   [--env-kwargs '{"stepping": {"crossover": 0.0}}']

For each of 8 directions, each 0.1 s torso push of every fraction (from, to, step) of that
direction's LIPM ankle-strategy bound m ω d, from the same settled state
(:func:`agents.push_sweep.survives`, exactly as the push sweep counts a push). Prints per direction
the pushes survived and the floor (the largest fraction below which every push was survived), then
the total and the mean floor. 64 pushes (the default grid) take ~80 s on this 2-core machine.
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

import dbfc_gym  # noqa: F401
from agents.provenance import provenance
from agents.push_sweep import capture_point_bound, grid_floor, settle, survives
from agents.scripted import scripted_policy

DURATION = 0.1
"""Push duration [s], the push sweep's."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="humanoid")
    parser.add_argument("--env", default="dbfc_gym/Recover-v0")
    parser.add_argument("--fractions", type=float, nargs=3, default=(0.75, 2.5, 0.25), metavar=("FROM", "TO", "STEP"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env-kwargs", type=json.loads, default={})
    args = parser.parse_args()
    start, stop, step = args.fractions
    fractions = np.arange(start, stop + 0.5 * step, step)
    env = gym.make(args.env, robot=args.robot, random_pushes=False, max_episode_steps=10**6, **args.env_kwargs)
    policy = scripted_policy(env)
    print(f"{args.env} ({args.robot}), scripted, {args.env_kwargs or 'defaults'}; {provenance()}")
    print(f"{'direction':>10}{'survived':>10}{'all below':>11}")
    total, floors = 0, []
    for k in range(8):
        angle = k * np.pi / 4
        settle(env, policy, args.seed)
        bound = capture_point_bound(env, angle)
        unit = np.array([np.cos(angle), np.sin(angle), 0.0])
        survived = [survives(env, policy, f * bound / DURATION * unit, DURATION, args.seed) for f in fractions]
        floor = grid_floor(list(zip(fractions.tolist(), survived, strict=True)))
        total += sum(survived)
        floors.append(floor)
        print(f"{45 * k:>9}°{sum(survived):>6}/{len(fractions)}{floor:>11.2f}")
    print(f"survived {total} of {8 * len(fractions)}, mean floor {np.mean(floors):.2f} x the ankle bound")
    env.close()


if __name__ == "__main__":
    main()
