"""Evaluate a policy (a saved SB3 model or the scripted controller) on seeded episodes.

    python -m agents.evaluate --env dbfc_gym/Balance-v0 --policy scripted --episodes 10
    python -m agents.evaluate --policy runs/Balance-v0_ppo_dbfc_residual_s0/final_model.zip

The same command for both kinds of policy. Prints return, survival and task errors, and writes
``report.json`` and ``evaluation.png`` (and with ``--video``, an MP4 of the first episode) to --out.
For a saved model the env id, action mode and env kwargs are read from the run's ``run.json``
(beside the model, or one folder up for a checkpoint); ``--env-kwargs`` adds to or overrides them:

    python -m agents.evaluate --policy scripted --env dbfc_gym/Recover-v0 --episodes 50 \\
        --env-kwargs '{"push_force": [150, 600]}'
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
from tqdm import tqdm

import dbfc_gym  # noqa: F401
from agents.scripted import scripted_policy


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluation episode.

    Attributes:
        seed: reset seed. episode_return: sum of rewards. length: policy steps.
        survived: ended by the time limit, not by a fall or divergence.
        pushes: pushes that started during the episode. com_error: mean |C_xy - C_des,xy| [m].
        max_tilt: largest torso tilt [rad]. clipped_fraction: steps with clipped torques.
    """

    seed: int
    episode_return: float
    length: int
    survived: bool
    pushes: int
    com_error: float
    max_tilt: float
    clipped_fraction: float


def run_episode(
    env: gym.Env, policy: Any, seed: int, frames: list | None = None, frame_every: int = 1
) -> EpisodeResult:
    """Run one episode of ``policy`` (``predict(obs, deterministic=True)``) from ``env.reset(seed)``;
    with ``frames``, append a rendered frame every ``frame_every`` steps."""
    obs, _ = env.reset(seed=seed)
    total, steps, pushes, pushing, clipped = 0.0, 0, 0, False, 0
    com_errors, tilts = [], []
    terminated = truncated = False
    while not (terminated or truncated):
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        steps += 1
        now = bool(np.any(info["push_force"]))
        pushes += now and not pushing
        pushing = now
        clipped += info["n_clipped"] > 0
        com_errors.append(float(np.linalg.norm(info["com"][:2] - info["com_target"][:2])))
        tilts.append(info["torso_tilt"])
        if frames is not None and steps % frame_every == 0:
            frames.append(env.render())
    return EpisodeResult(
        seed, total, steps, not terminated, pushes, float(np.mean(com_errors)), float(np.max(tilts)), clipped / steps
    )


def evaluate(
    env_id: str,
    make_policy: Callable[[gym.Env], Any],
    episodes: int = 10,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    progress: bool = True,
) -> list[EpisodeResult]:
    """``episodes`` seeded episodes (seeds seed, seed + 1, ...) of the policy made for each env."""
    env = gym.make(env_id, **(env_kwargs or {}))
    policy = make_policy(env)
    results = [run_episode(env, policy, seed + i) for i in tqdm(range(episodes), desc="evaluate", disable=not progress)]
    env.close()
    return results


def summarize(results: list[EpisodeResult]) -> dict[str, float]:
    """Means over episodes: return, survival rate, pushes, COM error, max tilt, clipping."""
    arr = {k: np.array([getattr(r, k) for r in results], dtype=float) for k in asdict(results[0]) if k != "seed"}
    return {
        "episodes": len(results),
        "mean_return": float(arr["episode_return"].mean()),
        "std_return": float(arr["episode_return"].std()),
        "survival_rate": float(arr["survived"].mean()),
        "mean_length": float(arr["length"].mean()),
        "mean_pushes": float(arr["pushes"].mean()),
        "mean_com_error_m": float(arr["com_error"].mean()),
        "mean_max_tilt_rad": float(arr["max_tilt"].mean()),
        "clipped_fraction": float(arr["clipped_fraction"].mean()),
    }


def plot_results(results: list[EpisodeResult], path: Path, title: str) -> Path:
    """Bar plots of return and COM error per episode, survived episodes in colour."""
    import matplotlib.pyplot as plt

    seeds = [r.seed for r in results]
    colors = ["tab:green" if r.survived else "tab:red" for r in results]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    axes[0].bar(seeds, [r.episode_return for r in results], color=colors)
    axes[0].set_xlabel("seed")
    axes[0].set_ylabel("return")
    axes[1].bar(seeds, [100 * r.com_error for r in results], color=colors)
    axes[1].set_xlabel("seed")
    axes[1].set_ylabel("mean COM error [cm]")
    fig.suptitle(f"{title} (green: survived, red: fell)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def record_video(
    env_id: str,
    make_policy: Callable[[gym.Env], Any],
    path: Path,
    seed: int = 0,
    env_kwargs: dict[str, Any] | None = None,
    fps: int = 25,
    size: tuple[int, int] = (480, 360),
) -> Path:
    """An MP4 of one episode at ``fps`` (``render_mode="rgb_array"``; MUJOCO_GL=egl when headless).

    Software rendering costs ~50-100 ms a frame here: 25 fps at 480 x 360 keeps a 10 s episode
    to ~15 s of rendering.
    """
    import imageio.v2 as imageio

    width, height = size
    env = gym.make(env_id, render_mode="rgb_array", width=width, height=height, **(env_kwargs or {}))
    frames: list[np.ndarray] = []
    stride = max(1, round(env.metadata.get("render_fps", 50) / fps))
    run_episode(env, make_policy(env), seed, frames, stride)
    env.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    imageio.mimwrite(path, frames, fps=fps, macro_block_size=1)
    return path


def policy_factory(policy: str) -> Callable[[gym.Env], Any]:
    """``"scripted"`` -> the task's scripted controller; a path -> the saved SB3 model."""
    if policy == "scripted":
        return scripted_policy
    from agents.sb3 import TrainedPolicy

    trained = TrainedPolicy.load(policy)
    return lambda env: trained


def policy_config(policy: str) -> dict[str, Any]:
    """``"scripted"`` -> {}; a path -> what train.py recorded for the model (``run.json``: env id,
    action mode, env kwargs, ...). A scripted run never imports torch."""
    if policy == "scripted":
        return {}
    from agents.sb3 import run_config

    return run_config(policy)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="scripted", help="'scripted' or the path of a saved model (.zip)")
    parser.add_argument("--env", default=None, help="env id (default: the run's, else dbfc_gym/Balance-v0)")
    parser.add_argument("--action-mode", default=None)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--seed", type=int, default=1000, help="first evaluation seed (training uses low seeds)")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--video", action="store_true")
    parser.add_argument(
        "--env-kwargs",
        type=json.loads,
        default={},
        help="gym.make kwargs as JSON over the run's, e.g. '{\"push_force\": [150, 600]}'",
    )
    args = parser.parse_args(argv)
    if not isinstance(args.env_kwargs, dict):
        parser.error("--env-kwargs must be a JSON object")

    config = policy_config(args.policy)
    env_id = args.env or config.get("env", "dbfc_gym/Balance-v0")
    env_kwargs = {**config.get("env_kwargs", {}), **args.env_kwargs}
    env_kwargs["action_mode"] = args.action_mode or config.get("action_mode", "dbfc_residual")
    out = args.out or (Path(args.policy).parent / "eval" if args.policy != "scripted" else Path("outputs/eval"))
    make_policy = policy_factory(args.policy)
    results = evaluate(env_id, make_policy, args.episodes, args.seed, env_kwargs)
    summary = summarize(results)
    report = {"env": env_id, "policy": args.policy, "env_kwargs": env_kwargs, "summary": summary,
              "episodes": [asdict(r) for r in results]}  # fmt: skip
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=2))
    plot_results(results, out / "evaluation.png", f"{env_id} [{env_kwargs['action_mode']}] {args.policy}")
    if args.video:
        record_video(env_id, make_policy, out / "episode.mp4", args.seed, env_kwargs)
    print(f"{env_id} [{env_kwargs['action_mode']}], policy {args.policy}, {args.episodes} episodes:")
    for key, value in summary.items():
        print(f"  {key:<20} {value:.4g}")
    print(f"  report: {out / 'report.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
