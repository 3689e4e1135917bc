"""Push-recovery sweep: the largest push impulse a policy survives, per direction.

    python -m agents.push_sweep --policy scripted [--env dbfc_gym/Balance-v0] [--directions 8]
    python -m agents.push_sweep --policy runs/<run>/final_model.zip

For each of ``--directions`` horizontal directions (0 = forward, i.e. a push from behind; counter-
clockwise seen from above), bisect on the force magnitude of a push of fixed ``--duration`` on the
torso after 0.5 s of standing; survival = no fall within 3 s. The result is reported in N·s and as
a fraction of the LIPM capture-point bound for ankle strategy (DESIGN.md):

    ξ = x + ẋ/ω,  ω = √(g/z₀):  Δv_max = ω d,  impulse_max = m Δv_max

with d the distance from the COM's ground projection to the edge of the support polygon (convex
hull of both feet) in the push direction. Hip/angular-momentum strategy can add some 20-40 %.
Writes ``push_sweep.json`` and a polar plot ``push_sweep.png``.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from scipy.spatial import ConvexHull
from tqdm import tqdm

import dbfc_gym  # noqa: F401

SETTLE_STEPS = 25
RECOVER_STEPS = 150


@dataclass(frozen=True)
class DirectionResult:
    """Largest survived push in one direction: angle [rad], impulse [N·s], LIPM bound [N·s]."""

    angle: float
    impulse: float
    bound: float

    @property
    def fraction(self) -> float:
        return self.impulse / self.bound


def support_polygon(env: gym.Env) -> np.ndarray:
    """Corners (k, 2) [m] of the convex hull of both foot soles, world xy."""
    unwrapped = env.unwrapped
    corners = []
    for frame, foot in zip(unwrapped.sole_frames, unwrapped.robot.spec.feet.values(), strict=True):
        R = unwrapped.robot.frame_rotation(frame)[:2, :2]
        p = unwrapped.robot.frame_position(frame)[:2]
        for sx in (-0.5, 0.5):
            for sy in (-0.5, 0.5):
                corners.append(p + R @ np.array([sx * foot.length, sy * foot.width]))
    corners = np.array(corners)
    return corners[ConvexHull(corners).vertices]


def distance_to_edge(polygon: np.ndarray, point: np.ndarray, direction: np.ndarray) -> float:
    """Distance [m] from ``point`` inside the convex ``polygon`` to its edge along ``direction``."""
    hull = ConvexHull(polygon)
    best = np.inf
    for normal_offset in hull.equations:  # n·x + b <= 0 inside
        n, b = normal_offset[:2], normal_offset[2]
        rate = n @ direction
        if rate > 1e-12:
            best = min(best, -(n @ point + b) / rate)
    return float(best)


def capture_point_bound(env: gym.Env, angle: float) -> float:
    """LIPM ankle-strategy bound m ω d [N·s] for a push at ``angle`` from the env's current state."""
    unwrapped = env.unwrapped
    robot = unwrapped.robot
    height = robot.com[2] - np.mean([robot.frame_position(f)[2] for f in unwrapped.sole_frames])
    omega = np.sqrt(robot.gravity_magnitude / height)
    direction = np.array([np.cos(angle), np.sin(angle)])
    d = distance_to_edge(support_polygon(env), robot.com[:2], direction)
    return float(robot.mass * omega * d)


def survives(env: gym.Env, policy: Any, force: np.ndarray, duration: float, seed: int) -> bool:
    """Whether ``policy`` stands 3 s after a ``force`` [N] push of ``duration`` [s] on the torso."""
    obs, _ = env.reset(seed=seed)
    for step in range(SETTLE_STEPS + RECOVER_STEPS):
        if step == SETTLE_STEPS:
            env.unwrapped.push(force, duration)
        obs, _, terminated, _, _ = env.step(policy.predict(obs, deterministic=True)[0])
        if terminated:
            return False
    return True


def sweep(
    env_id: str,
    make_policy: Callable[[gym.Env], Any],
    directions: int = 8,
    duration: float = 0.1,
    iterations: int = 6,
    env_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    progress: bool = True,
) -> list[DirectionResult]:
    """Bisect the survivable push impulse in each direction (see the module docstring)."""
    env = gym.make(env_id, random_pushes=False, max_episode_steps=10**6, **(env_kwargs or {}))
    policy = make_policy(env)
    env.reset(seed=seed)
    results = []
    for angle in tqdm(np.arange(directions) * 2 * np.pi / directions, desc="push sweep", disable=not progress):
        bound = capture_point_bound(env, angle)
        unit = np.array([np.cos(angle), np.sin(angle), 0.0])
        lo, hi = 0.0, 2.0 * bound / duration
        while survives(env, policy, hi * unit, duration, seed) and hi < 20.0 * bound / duration:
            lo, hi = hi, 2.0 * hi
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            if survives(env, policy, mid * unit, duration, seed):
                lo = mid
            else:
                hi = mid
        results.append(DirectionResult(float(angle), lo * duration, bound))
        env.reset(seed=seed)
    env.close()
    return results


def plot_sweep(results: list[DirectionResult], path: Path, title: str) -> Path:
    """Polar plot of survived impulse and the capture-point bound per direction."""
    import matplotlib.pyplot as plt

    angles = np.array([r.angle for r in results] + [results[0].angle])
    fig = plt.figure(figsize=(5.5, 5.5))
    ax = fig.add_subplot(projection="polar")
    ax.plot(angles, [r.impulse for r in results] + [results[0].impulse], "o-", label="survived impulse")
    ax.plot(angles, [r.bound for r in results] + [results[0].bound], "--", label="LIPM ankle bound m ω d")
    ax.set_title(f"{title}\npush direction (0° = from behind) [N·s]")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    from agents.evaluate import policy_factory, run_config

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="scripted")
    parser.add_argument("--env", default=None)
    parser.add_argument("--action-mode", default=None)
    parser.add_argument("--directions", type=int, default=8)
    parser.add_argument("--duration", type=float, default=0.1, help="push duration [s]")
    parser.add_argument("--iterations", type=int, default=6, help="bisection steps per direction")
    parser.add_argument("--out", type=Path, default=Path("outputs/push_sweep"))
    args = parser.parse_args(argv)
    config = {} if args.policy == "scripted" else run_config(args.policy)
    env_id = args.env or config.get("env", "dbfc_gym/Balance-v0")
    skip = ("random_pushes", "max_episode_steps")  # the sweep sets both itself
    env_kwargs = {k: v for k, v in config.get("env_kwargs", {}).items() if k not in skip}
    env_kwargs["action_mode"] = args.action_mode or config.get("action_mode", "dbfc_residual")
    results = sweep(env_id, policy_factory(args.policy), args.directions, args.duration, args.iterations, env_kwargs)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = [{**asdict(r), "fraction": r.fraction} for r in results]
    report = {"env": env_id, "policy": args.policy, "env_kwargs": env_kwargs, "results": rows}
    (args.out / "push_sweep.json").write_text(json.dumps(report, indent=2))
    plot_sweep(results, args.out / "push_sweep.png", f"{env_id} [{env_kwargs['action_mode']}] {args.policy}")
    print(f"{'direction':>10}{'impulse N·s':>13}{'bound N·s':>11}{'fraction':>10}")
    for r in results:
        print(f"{np.degrees(r.angle):>9.0f}°{r.impulse:>13.1f}{r.bound:>11.1f}{r.fraction:>10.2f}")
    print(f"mean fraction of the ankle-strategy bound: {np.mean([r.fraction for r in results]):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
