"""Action-space benchmark: PPO on Balance-v0 with random pushes, the four action modes side by side.

    python benchmarks/action_space.py                      # small budget: minutes on 2 cores
    python benchmarks/action_space.py --large              # >= 300k steps x 3 seeds x 4 modes (hours)
    python benchmarks/action_space.py --large --workers 2  # two runs at a time, one core each

Every mode gets the identical budget, seeds and hyperparameters (hyperparams/ppo.yml, no per-mode
tuning: equal search effort) and random pushes (50-150 N for 0.1 s every 1.5-3 s). During training
the deterministic policy is evaluated every ``--eval-every`` steps on ``--eval-episodes`` seeded
episodes. Reported per mode, beside the scripted controller (the paper's balance controller):

- env steps to 90 % survival (first evaluation at or above it),
- final survival over ``--final-episodes`` episodes,
- largest push survived: mean over ``--directions`` directions of the bisected impulse [N·s]
  (agents.push_sweep), and its fraction of the LIPM ankle-strategy bound.

Writes learning_curves.png, results.json and results.md to --out. results.json is rewritten after
every (mode, seed) run, and a rerun with the same --out skips the runs already in it (same budget):
a long benchmark can be continued across sessions. ``--workers N`` trains N (mode, seed) runs at
once in separate processes with one env each (``--n-envs 1``, one torch thread): on a small machine
this keeps every core stepping physics, where one run with a SubprocVecEnv leaves its env processes
waiting on the learner most of the time.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from agents.evaluate import evaluate, summarize
from agents.push_sweep import sweep
from agents.sb3 import TrainedPolicy, build_model, load_hyperparams, make_venv
from agents.scripted import scripted_policy
from envs.base import ACTION_MODES


class SurvivalCurve(BaseCallback):
    """Evaluate the deterministic policy every ``every`` env steps: (steps, survival, return)."""

    def __init__(self, env_id: str, env_kwargs: dict, every: int, episodes: int) -> None:
        super().__init__()
        self.env_id, self.env_kwargs, self.every, self.episodes = env_id, env_kwargs, every, episodes
        self.points: list[tuple[int, float, float]] = []
        self._next = every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.every
            self.record()
        return True

    def record(self) -> None:
        vecnormalize = self.model.get_vec_normalize_env()
        policy = TrainedPolicy(self.model, vecnormalize)
        results = evaluate(self.env_id, lambda env: policy, self.episodes, 10_000, self.env_kwargs, progress=False)
        summary = summarize(results)
        self.points.append((self.num_timesteps, summary["survival_rate"], summary["mean_return"]))


def run_mode(args: argparse.Namespace, mode: str, seed: int) -> dict:
    hyperparams = load_hyperparams("ppo", args.env)
    env_kwargs = {"action_mode": mode, "robot": args.robot}
    venv = make_venv(args.env, args.n_envs, seed, env_kwargs)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=hyperparams.get("gamma", 0.99))
    model = build_model("ppo", venv, hyperparams, seed, None)
    curve = SurvivalCurve(args.env, env_kwargs, args.eval_every, args.eval_episodes)
    start = time.time()
    model.learn(total_timesteps=args.timesteps, callback=curve, progress_bar=not args.no_progress)
    train_seconds = time.time() - start
    policy = TrainedPolicy(model, venv)
    venv.training = False
    final = summarize(evaluate(args.env, lambda env: policy, args.final_episodes, 20_000, env_kwargs, progress=False))
    pushes = sweep(args.env, lambda env: policy, args.directions, 0.1, args.iterations, env_kwargs, progress=False)
    venv.close()
    return {
        "mode": mode,
        "seed": seed,
        "curve": curve.points,
        "final_survival": final["survival_rate"],
        "final_return": final["mean_return"],
        "push_impulse": float(np.mean([r.impulse for r in pushes])),
        "push_fraction": float(np.mean([r.fraction for r in pushes])),
        "train_seconds": train_seconds,
        "timesteps": args.timesteps,
        "n_envs": args.n_envs,
    }


def _single_threaded() -> None:
    import torch

    torch.set_num_threads(1)


def run_scripted(args: argparse.Namespace) -> dict:
    kwargs = {"action_mode": "dbfc_residual", "robot": args.robot}
    final = summarize(evaluate(args.env, scripted_policy, args.final_episodes, 20_000, kwargs, progress=False))
    pushes = sweep(args.env, scripted_policy, args.directions, 0.1, args.iterations, kwargs, progress=False)
    return {
        "mode": "scripted",
        "final_survival": final["survival_rate"],
        "final_return": final["mean_return"],
        "push_impulse": float(np.mean([r.impulse for r in pushes])),
        "push_fraction": float(np.mean([r.fraction for r in pushes])),
    }


def steps_to(curve: list, level: float) -> int | None:
    return next((steps for steps, survival, _ in curve if survival >= level), None)


def table(runs: list[dict], scripted: dict) -> str:
    lines = [
        "| policy | env steps to 90 % survival | final survival | largest push [N·s] | of LIPM bound |",
        "| --- | --- | --- | --- | --- |",
    ]
    for mode in ACTION_MODES:
        rows = [r for r in runs if r["mode"] == mode]
        if not rows:
            continue
        reached = [steps_to(r["curve"], 0.9) for r in rows]
        steps = "/".join("-" if s is None else f"{s // 1000}k" for s in reached)
        lines.append(
            f"| PPO {mode} | {steps} | {np.mean([r['final_survival'] for r in rows]):.0%} | "
            f"{np.mean([r['push_impulse'] for r in rows]):.1f} | {np.mean([r['push_fraction'] for r in rows]):.2f} |"
        )
    lines.append(
        f"| scripted (paper) | - | {scripted['final_survival']:.0%} | {scripted['push_impulse']:.1f} | "
        f"{scripted['push_fraction']:.2f} |"
    )
    return "\n".join(lines)


def plot(runs: list[dict], path: Path, scripted: dict, title: str) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, mode in enumerate(ACTION_MODES):
        rows = [r for r in runs if r["mode"] == mode and r["curve"]]
        if not rows:
            continue
        n = min(len(r["curve"]) for r in rows)
        steps = np.array([p[0] for p in rows[0]["curve"][:n]])
        survival = np.array([[p[1] for p in r["curve"][:n]] for r in rows])
        color = f"C{i}"
        ax.plot(steps, survival.mean(axis=0), color=color, label=f"PPO {mode}")
        if len(rows) > 1:
            ax.fill_between(steps, survival.min(axis=0), survival.max(axis=0), color=color, alpha=0.2)
    ax.axhline(scripted["final_survival"], color="k", ls="--", label="scripted (paper's controller)")
    ax.axhline(0.9, color="0.7", lw=0.8)
    ax.set_xlabel("env steps")
    ax.set_ylabel("survival rate (random pushes)")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="dbfc_gym/Balance-v0")
    parser.add_argument("--robot", default="humanoid", help="a robot description: humanoid, g1")
    parser.add_argument("--modes", nargs="*", default=list(ACTION_MODES), choices=ACTION_MODES)
    parser.add_argument("--timesteps", type=int, default=20_000)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--n-envs", type=int, default=2)
    parser.add_argument("--eval-every", type=int, default=5_000)
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--final-episodes", type=int, default=10)
    parser.add_argument("--directions", type=int, default=4)
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--large", action="store_true", help="300k steps x 3 seeds, 20 eval episodes, 8 directions")
    parser.add_argument("--out", type=Path, default=Path("outputs/action_space"))
    parser.add_argument("--workers", type=int, default=1, help="runs trained at once (each with --n-envs 1)")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--report-only", action="store_true", help="table and plot of the finished runs, no training")
    args = parser.parse_args()
    if args.workers > 1:
        if args.n_envs != 1:
            parser.error("--workers > 1 runs one env per run: pass --n-envs 1")
        args.no_progress = True
    if args.large:
        args.timesteps, args.seeds, args.eval_every = max(args.timesteps, 300_000), max(args.seeds, 3), 25_000
        args.eval_episodes, args.final_episodes, args.directions = 10, 20, 8
    os.environ.setdefault("MUJOCO_GL", "egl")
    args.out.mkdir(parents=True, exist_ok=True)

    results_path = args.out / "results.json"
    runs = json.loads(results_path.read_text()).get("runs", []) if results_path.exists() else []
    runs = [r for r in runs if r.get("timesteps") == args.timesteps and r.get("n_envs", 2) == args.n_envs]
    pending = []
    for seed in range(args.seeds):
        for mode in args.modes:
            if any(r["mode"] == mode and r["seed"] == seed for r in runs):
                print(f"PPO {mode}, seed {seed}: already in {results_path}")
            elif not args.report_only:
                pending.append((mode, seed))

    def done(run: dict) -> None:
        runs.append(run)
        results_path.write_text(json.dumps({"runs": runs}, indent=2))
        print(f"PPO {run['mode']}, seed {run['seed']}: final survival {run['final_survival']:.0%}, "
              f"{run['train_seconds']:.0f} s", flush=True)  # fmt: skip

    if args.workers > 1:
        with ProcessPoolExecutor(args.workers, get_context("spawn"), initializer=_single_threaded) as pool:
            futures = [pool.submit(run_mode, args, mode, seed) for mode, seed in pending]
            print(f"training {len(futures)} runs of {args.timesteps} steps, {args.workers} at a time", flush=True)
            for future in as_completed(futures):
                done(future.result())
    else:
        for mode, seed in pending:
            print(f"training PPO {mode}, seed {seed}, {args.timesteps} steps", flush=True)
            done(run_mode(args, mode, seed))
    scripted = run_scripted(args)
    report = {"runs": runs, "scripted": scripted, "args": vars(args)}
    results_path.write_text(json.dumps(report, indent=2, default=str))
    n_seeds = len({r["seed"] for r in runs})
    title = f"{args.env}: PPO, {args.timesteps // 1000}k steps x {n_seeds} seed(s)"
    plot(runs, args.out / "learning_curves.png", scripted, title)
    md = table(runs, scripted)
    (args.out / "results.md").write_text(f"{title}\n\n{md}\n")
    print(md)
    print(f"plot: {args.out / 'learning_curves.png'}")


if __name__ == "__main__":
    main()
