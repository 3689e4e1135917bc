"""The scripted walker (Walk-v0, Section V-E) over seeds: survival and COM velocity tracking.

    python benchmarks/walking.py [--robot humanoid] [--speed 0.5] [--seconds 20] [--seeds 10]
                                 [--push 100] [--push-time 10] [--push-duration 0.1]
                                 [--mode dbfc_residual]
                                 [--env-kwargs '{"walking": {"step_duration": 0.5}}']

Each seed is one episode of ``--seconds`` simulated seconds from standing (the seed sets the reset
noise on the joint angles), ``action_mode=dbfc_residual`` with a zero action: the paper's
controller. ``--robot`` picks the robot (``humanoid``, ``g1``; the walker's parameters are the
robot's ``RobotSpec.walking`` updated by the ``walking`` dict of ``--env-kwargs``). ``--push F``
applies a lateral (+y, leftward) push of F newtons on the torso for ``--push-duration`` seconds
at ``--push-time`` (mid-walk; a negative F pushes to the right).
Prints per seed whether it survived, the distance walked, the mean forward COM velocity (after
the first 2 s) and the RMS velocity errors:

- ``rms(v - v_cmd)``: horizontal COM velocity minus the commanded velocity, from t = 2 s on (the
  lateral sway of walking counts as error here);
- ``rms(v - v_ref)``: COM velocity minus the preview controller's Ċ(t) (the tracking of eq 34);

and the survival count over the seeds.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import dbfc_gym  # noqa: F401
from agents.scripted import scripted_policy


def episode(speed: float, seconds: float, seed: int, push: float, push_time: float, push_duration: float,
            mode: str, env_kwargs: dict, robot: str = "humanoid") -> dict[str, float]:  # fmt: skip
    """One scripted episode; returns its summary."""
    env = gym.make(
        "dbfc_gym/Walk-v0",
        robot=robot,
        action_mode=mode,
        target_velocity=speed,
        max_episode_steps=10**6,
        **env_kwargs,
    )
    obs, _ = env.reset(seed=seed)
    unwrapped = env.unwrapped
    policy = scripted_policy(env)
    n_steps = round(seconds / unwrapped.dt)
    push_step = round(push_time / unwrapped.dt)
    times, vel, vel_ref, vel_cmd, com = [], [], [], [], []
    terminated = False
    for k in range(n_steps):
        if push and k == push_step:
            unwrapped.push(np.array([0.0, push, 0.0]), push_duration)
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        times.append(info["time"])
        vel.append(info["com_velocity"][:2])
        vel_ref.append(info["com_velocity_reference"][:2])
        vel_cmd.append(info["velocity_command"])
        com.append(info["com"][:2])
        if terminated:
            break
    env.close()
    times, vel, vel_ref, vel_cmd, com = map(np.array, (times, vel, vel_ref, vel_cmd, com))
    late = times >= 2.0
    if not np.any(late):
        late = np.ones_like(times, dtype=bool)
    return {
        "survived": float(not terminated),
        "time": float(times[-1]),
        "distance": float(com[-1, 0] - com[0, 0]),
        "mean_vx": float(np.mean(vel[late, 0])),
        "rms_cmd": float(np.sqrt(np.mean(np.sum((vel[late] - vel_cmd[late]) ** 2, axis=1)))),
        "rms_cmd_x": float(np.sqrt(np.mean((vel[late, 0] - vel_cmd[late, 0]) ** 2))),
        "rms_ref": float(np.sqrt(np.mean(np.sum((vel[late] - vel_ref[late]) ** 2, axis=1)))),
        "steps": float(unwrapped.walker.n_steps_taken["left"] + unwrapped.walker.n_steps_taken["right"]),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="humanoid", help="robot name (humanoid, g1)")
    parser.add_argument("--speed", type=float, default=0.5, help="commanded forward velocity [m/s]")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--push", type=float, default=0.0, help="lateral push force [N] (0: none)")
    parser.add_argument("--push-time", type=float, default=10.0, help="[s]")
    parser.add_argument("--push-duration", type=float, default=0.1, help="[s]")
    parser.add_argument("--mode", default="dbfc_residual", help="action mode of the scripted policy")
    parser.add_argument("--env-kwargs", type=json.loads, default={}, help="more Walk-v0 kwargs, JSON")
    args = parser.parse_args(argv)
    push = f", push {args.push:+.0f} N x {args.push_duration} s at t = {args.push_time} s" if args.push else ""
    extra = f", {json.dumps(args.env_kwargs)}" if args.env_kwargs else ""
    print(
        f"Walk-v0 scripted walker, {args.robot}, {args.speed} m/s, {args.seconds} s, {args.seeds} seeds, "
        f"{args.mode}{push}{extra}"
    )
    header = f"{'seed':>4} {'survived':>8} {'t [s]':>6} {'dist [m]':>8} {'mean vx':>8} {'rms(v-v_cmd)':>12}"
    print(header + f" {'rms(vx-v_cmd)':>13} {'rms(v-v_ref)':>12} {'steps':>5} {'wall [s]':>8}")
    results = []
    for seed in range(args.seeds):
        start = time.perf_counter()
        r = episode(
            args.speed,
            args.seconds,
            seed,
            args.push,
            args.push_time,
            args.push_duration,
            args.mode,
            args.env_kwargs,
            args.robot,
        )
        wall = time.perf_counter() - start
        results.append(r)
        print(
            f"{seed:>4} {'yes' if r['survived'] else 'no':>8} {r['time']:>6.2f} {r['distance']:>8.2f} "
            f"{r['mean_vx']:>8.3f} {r['rms_cmd']:>12.3f} {r['rms_cmd_x']:>13.3f} {r['rms_ref']:>12.3f} "
            f"{r['steps']:>5.0f} {wall:>8.1f}"
        )
    survived = sum(r["survived"] for r in results)
    mean = {k: float(np.mean([r[k] for r in results])) for k in ("mean_vx", "rms_cmd", "rms_cmd_x", "rms_ref")}
    print(
        f"survival {survived:.0f}/{len(results)}; mean over seeds: forward velocity {mean['mean_vx']:.3f} m/s, "
        f"RMS |v - v_cmd| {mean['rms_cmd']:.3f} m/s (forward only {mean['rms_cmd_x']:.3f}), "
        f"RMS |v - v_ref| {mean['rms_ref']:.3f} m/s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
