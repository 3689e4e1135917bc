"""A film strip of a push sweep's largest survived pushes: one row per direction, frames from the
push to the recovery, the push drawn as an arrow on the body it hits; and the same as a video.

    python -m agents.push_strip benchmarks/results/push_recovery/stepping_humanoid/push_sweep.json \\
        [--directions 0 180 90] [--out figures/push_recovery_strip.png]

Each row replays :func:`agents.push_sweep.survives` for that direction at the sweep's largest
survived impulse (same env, policy, settling and seed), so what it shows is what the sweep counted.
"""

from __future__ import annotations

import argparse
import functools
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import numpy as np

from agents.push_sweep import load_sweep, settle

FRAME_TIMES = (0.04, 0.3, 0.6, 1.0, 1.6, 2.6)
"""Seconds after the push starts of the strip's frames (the first during the push)."""
DIRECTION_NAMES = {0: "forward", 90: "leftward", 180: "backward", 270: "rightward"}


def push_frames(
    env: gym.Env, policy, force: np.ndarray, duration: float, seed: int, seconds: float, stride: int
) -> tuple[list[np.ndarray], list[float]]:
    """Frames (every ``stride`` policy steps) of ``seconds`` after a ``force`` [N] push of
    ``duration`` [s] from the sweep's settled state, and their times since the push [s]."""
    obs = settle(env, policy, seed)
    start = float(env.unwrapped.data.time)
    env.unwrapped.push(force, duration)
    frames, times = [], []
    for step in range(round(seconds * env.metadata["render_fps"])):
        obs, _, terminated, _, _ = env.step(policy.predict(obs, deterministic=True)[0])
        if step % stride == 0:
            frames.append(env.render())
            times.append(float(env.unwrapped.data.time) - start)
        if terminated:
            break
    return frames, times


def main(argv: list[str] | None = None) -> int:
    import imageio.v2 as imageio
    import matplotlib.pyplot as plt

    from agents.evaluate import policy_factory
    from agents.scripted import scripted_policy

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sweep", type=Path, help="a push_sweep.json")
    parser.add_argument("--directions", type=float, nargs="+", default=[0.0, 180.0, 90.0], help="[deg]")
    parser.add_argument("--duration", type=float, default=0.1, help="push duration [s] (the sweep's)")
    parser.add_argument("--out", type=Path, default=Path("figures/push_recovery_strip.png"))
    parser.add_argument("--video", type=Path, default=None, help="MP4 of the rows in turn (default: none)")
    args = parser.parse_args(argv)
    report, results = load_sweep(args.sweep)
    source = report.get("policy_source", {"policy": "scripted", "controller": "paper"})
    if source["policy"] == "scripted":
        make_policy = functools.partial(scripted_policy, controller=source["controller"])
    else:
        make_policy = policy_factory(source["policy"])
    env = gym.make(
        report["env"], render_mode="rgb_array", width=320, height=300, random_pushes=False,
        max_episode_steps=10**6, **report["env_kwargs"],
    )  # fmt: skip
    policy = make_policy(env)
    by_angle = {round(np.degrees(r.angle)) % 360: r for r in results}
    rows, video = [], []
    for degrees in args.directions:
        result = by_angle[round(degrees) % 360]
        unit = np.array([np.cos(result.angle), np.sin(result.angle), 0.0])
        frames, times = push_frames(env, policy, result.impulse / args.duration * unit, args.duration, 0, 3.0, 1)
        video += frames
        picks = [int(np.argmin(np.abs(np.array(times) - t))) for t in FRAME_TIMES if t <= times[-1] + 0.02]
        rows.append((degrees, result, [(frames[k], times[k]) for k in picks]))
    env.close()

    cols = len(FRAME_TIMES)
    fig, axes = plt.subplots(len(rows), cols, figsize=(2.2 * cols, 2.2 * len(rows) + 0.4), squeeze=False)
    for r, (degrees, result, shots) in enumerate(rows):
        for c in range(cols):
            ax = axes[r, c]
            ax.set_axis_off()
            if c < len(shots):
                frame, t = shots[c]
                ax.imshow(frame)
                ax.set_title(f"t = {t:.2f} s", fontsize=8)
        name = DIRECTION_NAMES.get(round(degrees) % 360, f"{degrees:.0f}°")
        axes[r, 0].text(
            -0.08, 0.5, f"{name}\n{result.impulse:.0f} N·s\n= {result.fraction:.2f} x ankle", fontsize=8,
            transform=axes[r, 0].transAxes, ha="right", va="center",
        )  # fmt: skip
    robot = report["env_kwargs"].get("robot", "humanoid")
    fig.suptitle(f"{report['policy']} on {report['env']} ({robot}): largest survived 0.1 s pushes", fontsize=10)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100)
    plt.close(fig)
    print(args.out)
    if args.video is not None:
        imageio.mimwrite(args.video, video, fps=env.metadata["render_fps"], macro_block_size=1)
        print(args.video)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
