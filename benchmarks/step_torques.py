"""How smoothly the scripted stepper's torques change: per-physics-step changes of τ during steps.

    python benchmarks/step_torques.py [--robot humanoid] [--impulses 35 50 65]
                                      [--env-kwargs '{"stepping": {"shift_duration": 0.02}}']

Recover-v0 with the scripted stepper, control at the physics rate (500 Hz, so every physics step's
τ is seen), a forward 0.1 s torso push of each impulse [N·s] at 0.5 s, 3 s in all. Printed per
push: survived or not, the steps taken, and over the physics steps spent stepping (shifting,
swinging, settling) the 95th and 99th percentiles and the largest of max_i |τ_i(k+1) - τ_i(k)|
[N·m per physics step], and the largest during the weight shifts before lift-off alone (where the
README's open oscillation sits).
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np

import dbfc_gym  # noqa: F401
from agents.scripted import scripted_policy

PUSH_START, PUSH_DURATION, SECONDS, RATE = 0.5, 0.1, 3.0, 500.0


def torque_changes(robot: str, impulse: float, env_kwargs: dict) -> tuple[bool, int, np.ndarray, list[str]]:
    """(survived, steps taken, per-physics-step largest |Δτ| [N·m], step phase before each change)."""
    env = gym.make(
        "dbfc_gym/Recover-v0", robot=robot, random_pushes=False, control_frequency=RATE,
        max_episode_steps=10**6, **env_kwargs,
    )  # fmt: skip
    policy = scripted_policy(env)
    obs, info = env.reset(seed=0)
    taus, phases, terminated = [], [], False
    for k in range(round(SECONDS * RATE)):
        if k == round(PUSH_START * RATE):
            env.unwrapped.push(np.array([impulse / PUSH_DURATION, 0.0, 0.0]), PUSH_DURATION)
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        taus.append(env.unwrapped.last_output.tau.copy())
        phases.append(info["step_phase"])
        if terminated:
            break
    env.close()
    return not terminated, info["steps_taken"], np.abs(np.diff(np.array(taus), axis=0)).max(axis=1), phases


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="humanoid")
    parser.add_argument("--impulses", type=float, nargs="+", default=[35.0, 50.0, 65.0])
    parser.add_argument("--env-kwargs", type=json.loads, default={})
    args = parser.parse_args()
    print(f"Recover-v0 ({args.robot}), scripted stepper, {args.env_kwargs or 'defaults'}; "
          "largest |Δτ| per physics step [N·m]")  # fmt: skip
    print(f"{'push N·s':>9} {'outcome':>9} {'steps':>6} {'p95':>6} {'p99':>6} {'max':>6} {'shift max':>10}")
    for impulse in args.impulses:
        survived, steps, jumps, phases = torque_changes(args.robot, impulse, args.env_kwargs)
        stepping = jumps[[k for k in range(len(jumps)) if phases[k] != "standing"]]
        shifting = jumps[[k for k in range(len(jumps)) if phases[k] == "shifting"]]
        if not len(stepping):
            print(f"{impulse:>9.1f} {'survived' if survived else 'fell':>9} {steps:>6}   (no step)")
            continue
        p95, p99 = np.percentile(stepping, [95, 99])
        shift = shifting.max() if len(shifting) else 0.0
        print(
            f"{impulse:>9.1f} {'survived' if survived else 'fell':>9} {steps:>6} {p95:>6.0f} {p99:>6.0f} "
            f"{stepping.max():>6.0f} {shift:>10.0f}"
        )


if __name__ == "__main__":
    main()
