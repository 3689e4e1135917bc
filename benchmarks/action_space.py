"""Action-space benchmark: DBFC vs torque vs PD actions, each mode tuned with an equal budget, PPO
and SAC, several tasks, on Ray (this machine or a cluster).

    python benchmarks/action_space.py all   [--plan full|small] [--out DIR] [--address HOST:PORT]
    python benchmarks/action_space.py tune  ...   # the studies only
    python benchmarks/action_space.py run   ...   # the final runs (tuned settings where a study finished)
    python benchmarks/action_space.py report ...  # tables and plots of what has finished

1. **Tuning** (``tune``): per (task, algorithm, action mode) one Optuna study run as Ray Tune trials
   (:func:`agents.sweep.tune_study`: TPE, the median stopping rule on the survival curve, the space
   of ``hyperparams/search_space.yml``), the same number of trials and steps per trial for every
   mode. The best settings go into ``OUT/tuned.yml`` (and, with ``--save-hyperparams``, the
   default for the full plan, into ``hyperparams/tuned.yml``), the trial tables into
   ``OUT/tuning``.
2. **Final runs** (``run``): every mode with its tuned setting (the hand-set ``hyperparams/*.yml``
   where no study finished, flagged in the report), ``seeds`` seeds, as Ray tasks
   (:func:`agents.sweep.run_all`); each run keeps its model, VecNormalize statistics, learning curve
   and one video under ``OUT/runs/<run>``; the scripted controller is evaluated beside them.
3. **Report** (``report``): per task and algorithm: env steps and training wall-clock to 90 %
   survival (median over seeds, how many reached it), final survival and return as interquartile
   means with bootstrap 95 % confidence intervals (rliable), the largest push (push tasks) or the
   velocity error (Walk-v0), learning curves with their IQM and CI bands; ``OUT/results.md``,
   ``OUT/<task>_<algo>.png``.

Everything finished is kept in OUT: a killed or interrupted benchmark resumes where it stopped
(finished runs are not redone, studies restore Ray Tune's state). ``ray.init()`` on this machine
by default; ``--address`` joins a cluster started with ``ray start --head`` (then ``ray start
--address HEAD:6379`` on the other machines). The ``full`` plan is sized to ~8 h on this 2-core
machine: see :data:`PLANS`.
"""

from __future__ import annotations

import argparse
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.experiment import PUSH_TASKS, WALK, RunSpec
from agents.sb3 import load_hyperparams
from envs.actions import ACTION_MODES


@dataclass(frozen=True)
class Stage:
    """A task x algorithm block of the benchmark: its tuning study and its final runs.

    Attributes:
        env, algo: the task and algorithm.
        trials, trial_steps: the study per action mode (trials x env steps each; 0 trials: none).
        seeds, timesteps: the final runs per action mode.
        eval_every, eval_episodes: the learning curve; final_episodes, directions, iterations: the
            final evaluation and push sweep; video: one video per mode (of its seed-0 run).
    """

    env: str
    algo: str
    trials: int
    trial_steps: int
    seeds: int
    timesteps: int
    eval_every: int
    eval_episodes: int = 5
    final_episodes: int = 20
    directions: int = 8
    iterations: int = 4
    video: bool = True


PLANS: dict[str, tuple[Stage, ...]] = {
    # Sized for ~8 h on 2 cores from rates measured one run at a time (a PPO run ~400 env steps/s on
    # Balance-v0 in the dbfc modes, ~250 on Walk-v0, SAC ~80 with its gradient step per env step).
    # Run two at a time on this 2-core machine it took ~14-15 h: 21.5 CPU-hours of final runs, the
    # tuning ~2.5 h (README, "Action-space benchmark").
    "full": (
        Stage("dbfc_gym/Balance-v0", "ppo", trials=6, trial_steps=60_000, seeds=5, timesteps=200_000,
              eval_every=20_000),
        Stage("dbfc_gym/Recover-v0", "ppo", trials=0, trial_steps=0, seeds=5, timesteps=200_000, eval_every=20_000),
        Stage("dbfc_gym/Walk-v0", "ppo", trials=0, trial_steps=0, seeds=3, timesteps=200_000, eval_every=40_000,
              directions=0),
        Stage("dbfc_gym/Balance-v0", "sac", trials=4, trial_steps=20_000, seeds=3, timesteps=60_000, eval_every=10_000),
    ),
    # What tests/test_sweep.py runs: 2 trials x 2k steps, then a sweep of 3 runs.
    "test": (
        Stage("dbfc_gym/Balance-v0", "ppo", trials=3, trial_steps=3072, seeds=3, timesteps=2048, eval_every=1024,
              eval_episodes=1, final_episodes=1, directions=0, video=False),
    ),
    # Minutes: every stage once, to check the machinery end to end.
    "small": (
        Stage("dbfc_gym/Balance-v0", "ppo", trials=2, trial_steps=2048, seeds=2, timesteps=4096, eval_every=2048,
              eval_episodes=2, final_episodes=2, directions=2, iterations=1),
    ),
}  # fmt: skip
"""Recover-v0 and Walk-v0 use the PPO setting tuned on Balance-v0 for the same mode (tuning each task
would triple the budget); their hand-set entries where none exists."""


def hyperparams(stage: Stage, mode: str, out: Path) -> tuple[dict, bool]:
    """The setting of ``mode`` for ``stage`` and whether it was tuned (on this task or Balance-v0)."""
    from agents.sweep import tuned_hyperparams

    for env in (stage.env, "dbfc_gym/Balance-v0"):
        tuned = tuned_hyperparams(stage.algo, env, mode, out / "tuned.yml")
        if tuned is not None:
            return tuned, True
    base_env = stage.env if stage.algo == "ppo" else "dbfc_gym/Balance-v0"
    return load_hyperparams(stage.algo, base_env), False


def specs(stage: Stage, modes: list[str], robot: str, folder: Path) -> list[RunSpec]:
    """The final runs of a stage (tuned settings from ``folder/tuned.yml``)."""
    out = []
    for mode in modes:
        setting, tuned = hyperparams(stage, mode, folder)
        out += [
            RunSpec(stage.env, mode, stage.algo, seed, stage.timesteps, setting, robot, stage.eval_every,
                    stage.eval_episodes, stage.final_episodes, stage.directions, stage.iterations,
                    stage.video and seed == 0, tuned=tuned)
            for seed in range(stage.seeds)
        ]  # fmt: skip
    return out


def tune(stages: tuple[Stage, ...], modes: list[str], robot: str, out: Path, save: bool) -> None:
    from agents.sweep import TUNED, record_tuned, tune_study

    for stage in stages:
        if not stage.trials:
            continue
        base = load_hyperparams(stage.algo, stage.env if stage.algo == "ppo" else "dbfc_gym/Balance-v0")
        for mode in modes:
            spec = RunSpec(stage.env, mode, stage.algo, 0, stage.trial_steps, base, robot, stage.eval_every,
                           stage.eval_episodes)  # fmt: skip
            print(f"tuning {stage.algo} {mode} on {stage.env}: {stage.trials} x {stage.trial_steps} steps", flush=True)
            best = tune_study(spec, stage.trials, out / "tuning", grace=2, tuned=out / "tuned.yml")
            if save:
                record_tuned(stage.algo, stage.env, mode, best, TUNED)


def run(stages: tuple[Stage, ...], modes: list[str], robot: str, out: Path) -> None:
    from agents.sweep import run_all

    every = [spec for stage in stages for spec in specs(stage, modes, robot, out)]
    print(f"{len(every)} final runs ({sum(not (out / 'runs' / s.name / 'result.json').exists() for s in every)} "
          "left)", flush=True)  # fmt: skip
    run_all(every, out / "runs", on_done=lambda spec, result: print(f"done {spec.name}", flush=True))
    for stage in stages:
        scripted_baseline(stage, robot, out)


def scripted_baseline(stage: Stage, robot: str, out: Path) -> dict:
    """The scripted controller on the stage's task (dbfc_residual, zero action), once per task."""
    from agents.evaluate import evaluate, summarize
    from agents.experiment import velocity_error
    from agents.push_sweep import sweep
    from agents.scripted import scripted_policy

    path = out / "scripted" / f"{stage.env.split('/')[-1]}_{robot}.json"
    if path.exists():
        return json.loads(path.read_text())
    kwargs = {"action_mode": "dbfc_residual", "robot": robot}
    final = summarize(evaluate(stage.env, scripted_policy, stage.final_episodes, 20_000, kwargs, progress=False))
    result = {"final_survival": final["survival_rate"], "final_return": final["mean_return"]}
    if stage.env in PUSH_TASKS and stage.directions:
        pushes = sweep(stage.env, scripted_policy, stage.directions, 0.1, stage.iterations, kwargs, progress=False)
        result["push_impulse"] = float(np.mean([r.impulse for r in pushes]))
        result["push_fraction"] = float(np.mean([r.fraction for r in pushes]))
    if stage.env == WALK:
        import gymnasium as gym

        env = gym.make(stage.env, **kwargs)
        result["velocity_error"] = velocity_error(stage.env, scripted_policy(env), kwargs, stage.final_episodes)
        env.close()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2))
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=["all", "tune", "run", "report"])
    parser.add_argument("--plan", choices=sorted(PLANS), default="small")
    parser.add_argument("--modes", nargs="*", default=list(ACTION_MODES), choices=ACTION_MODES)
    parser.add_argument("--robot", default="humanoid")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/action_space"))
    parser.add_argument("--address", default=None, help="a Ray cluster's head (host:port); default: this machine")
    parser.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: all)")
    parser.add_argument(
        "--save-hyperparams",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="also write the tuned settings into hyperparams/tuned.yml (default: with --plan full)",
    )
    args = parser.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    stages = PLANS[args.plan]
    args.out.mkdir(parents=True, exist_ok=True)
    if args.command != "report":
        from agents.sweep import connect

        connect(args.address, args.num_cpus)
    if args.command in ("all", "tune"):
        save = args.plan == "full" if args.save_hyperparams is None else args.save_hyperparams
        tune(stages, args.modes, args.robot, args.out, save)
    if args.command in ("all", "run"):
        run(stages, args.modes, args.robot, args.out)
    from agents.report import report

    blocks = list(dict.fromkeys((stage.env, stage.algo) for stage in stages))
    print(report(blocks, args.modes, args.robot, args.out))


if __name__ == "__main__":
    main()
