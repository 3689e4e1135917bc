"""Train an SB3 agent on a dbfc-gym environment.

    python train.py                                   # PPO, Balance-v0, dbfc_residual: a few minutes on 2 cores
    python train.py --env dbfc_gym/Posture-v0 --algo sac --action-mode dbfc --timesteps 200000
    python train.py --resume runs/<run>/checkpoints/model_20000_steps.zip --timesteps 60000

Hyperparameters come from hyperparams/{algo}.yml (rl-baselines3-zoo style, one entry per env id;
--config picks another file). Everything lands in the run folder (--out, default
runs/<env>_<algo>_<action-mode>_s<seed>):

    run.json                          the effective configuration
    checkpoints/model_<N>_steps.zip   periodic checkpoints (+ model_vecnormalize_<N>_steps.pkl)
    checkpoints/interrupted.zip       written on Ctrl-C / SIGTERM (+ interrupted_vecnormalize.pkl)
    tb/                               TensorBoard logs (tensorboard --logdir runs)
    final_model.zip                   the trained model (+ final_model_vecnormalize.pkl)
    eval/report.json, eval/evaluation.png   seeded evaluation of the final model
    video.mp4                         one episode of the final policy

--resume continues a checkpoint (model, VecNormalize statistics, step count) in its run folder,
until --timesteps in total.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")  # the final video renders headless

from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
from stable_baselines3.common.vec_env import VecNormalize

from agents.evaluate import evaluate, plot_results, policy_factory, record_video, summarize
from agents.sb3 import ALGOS, CriticWarmup, build_model, load_hyperparams, make_venv, vecnormalize_path
from envs.base import ACTION_MODES


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="dbfc_gym/Balance-v0")
    parser.add_argument("--algo", default="ppo", choices=sorted(ALGOS))
    parser.add_argument("--action-mode", default="dbfc_residual", choices=ACTION_MODES)
    parser.add_argument("--timesteps", type=int, default=None, help="total env steps (default: the config's)")
    parser.add_argument("--n-envs", type=int, default=None, help="parallel envs (SubprocVecEnv if > 1)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--config", type=Path, default=None, help="zoo-style YAML (default hyperparams/<algo>.yml)")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--resume", type=Path, default=None, help="checkpoint .zip to continue from")
    parser.add_argument("--checkpoint-every", type=int, default=10_000, help="env steps between checkpoints")
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--no-video", action="store_true")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--env-kwargs", type=json.loads, default={}, help="JSON, e.g. '{\"push_force\": [50, 200]}'")
    return parser.parse_args(argv)


def train(args: argparse.Namespace, callbacks: tuple[BaseCallback, ...] = ()) -> Path:
    """Train per ``args``; returns the run folder. Ctrl-C/SIGTERM leave checkpoints/interrupted.zip."""
    if args.resume is not None:
        run_dir = args.resume.resolve().parent.parent
        config = json.loads((run_dir / "run.json").read_text())
        args.env, args.algo, args.action_mode = config["env"], config["algo"], config["action_mode"]
        args.seed, args.env_kwargs = config["seed"], config["env_kwargs"]
        hyperparams = config["hyperparams"]
    else:
        hyperparams = load_hyperparams(args.algo, args.env, args.config)
        name = f"{args.env.split('/')[-1]}_{args.algo}_{args.action_mode}_s{args.seed}"
        run_dir = args.out or Path("runs") / name
    timesteps = args.timesteps or int(hyperparams.get("n_timesteps", 100_000))
    n_envs = args.n_envs or int(hyperparams.get("n_envs", 1))
    env_kwargs = {**hyperparams.get("env_kwargs", {}), **args.env_kwargs, "action_mode": args.action_mode}
    run_dir.mkdir(parents=True, exist_ok=True)
    checkpoints = run_dir / "checkpoints"
    config = dict(env=args.env, algo=args.algo, action_mode=args.action_mode, seed=args.seed, timesteps=timesteps,
                  n_envs=n_envs, env_kwargs=env_kwargs, hyperparams=hyperparams)  # fmt: skip
    (run_dir / "run.json").write_text(json.dumps(config, indent=2, default=str))

    venv = make_venv(args.env, n_envs, args.seed, env_kwargs)
    normalize = bool(hyperparams.get("normalize", False))
    if args.resume is not None:
        if normalize:
            venv = VecNormalize.load(str(vecnormalize_path(args.resume)), venv)
        model = ALGOS[args.algo].load(args.resume, env=venv, device="cpu", tensorboard_log=str(run_dir / "tb"))
        print(f"resuming {args.resume} at step {model.num_timesteps}")
    else:
        if normalize:
            venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=hyperparams.get("gamma", 0.99))
        model = build_model(args.algo, venv, hyperparams, args.seed, str(run_dir / "tb"))
    checkpoint = CheckpointCallback(
        save_freq=max(args.checkpoint_every // n_envs, 1),
        save_path=str(checkpoints),
        name_prefix="model",
        save_vecnormalize=normalize,
    )

    def save(path: Path) -> None:
        model.save(path)
        if normalize:
            venv.save(str(vecnormalize_path(path.with_suffix(".zip"))))

    warmup = [CriticWarmup(int(hyperparams["critic_warmup_steps"]))] if hyperparams.get("critic_warmup_steps") else []
    # On-policy algorithms collect whole rollouts: round the budget up to them, so that the
    # progress bar's total is the number of steps that will run (30,720, not "30,000" overrun).
    rollout = getattr(model, "n_steps", 1) * n_envs
    timesteps = -(-timesteps // rollout) * rollout
    stop = _StopOnSignal()
    start, start_step = time.time(), model.num_timesteps
    try:
        with stop.installed():
            model.learn(
                total_timesteps=max(timesteps - model.num_timesteps, 0),
                callback=[checkpoint, *warmup, *callbacks, stop],
                progress_bar=not args.no_progress,
                reset_num_timesteps=args.resume is None,
                tb_log_name=args.algo,
            )
        if stop.signum is not None:
            raise KeyboardInterrupt
    except (KeyboardInterrupt, *_WORKER_GONE) as err:
        if not isinstance(err, KeyboardInterrupt) and stop.signum is None:
            raise  # workers died on their own; after a signal, it is that same Ctrl-C
        save(checkpoints / "interrupted")
        print(f"\ninterrupted at step {model.num_timesteps}: saved {checkpoints / 'interrupted.zip'}")
        print(f"resume with: python train.py --resume {checkpoints / 'interrupted.zip'} --timesteps {timesteps}")
        _close(venv)
        raise KeyboardInterrupt from None
    save(run_dir / "final_model")
    _close(venv)
    elapsed = time.time() - start
    trained = model.num_timesteps - start_step  # this run's steps: a resumed run counts from its checkpoint
    resumed = f" ({start_step} -> {model.num_timesteps})" if start_step else ""
    print(f"trained {trained} steps{resumed} in {elapsed:.0f} s ({trained / max(elapsed, 1e-9):.0f} steps/s)")
    report_final(run_dir, args, env_kwargs)
    return run_dir


def report_final(run_dir: Path, args: argparse.Namespace, env_kwargs: dict[str, Any]) -> None:
    """Evaluate the final model (report.json, evaluation.png) and record its video."""
    make_policy = policy_factory(str(run_dir / "final_model.zip"))
    results = evaluate(args.env, make_policy, args.eval_episodes, 1000, env_kwargs, progress=not args.no_progress)
    summary = summarize(results)
    eval_dir = run_dir / "eval"
    eval_dir.mkdir(exist_ok=True)
    report = {"env": args.env, "policy": str(run_dir / "final_model.zip"), "env_kwargs": env_kwargs,
              "summary": summary, "episodes": [asdict(r) for r in results]}  # fmt: skip
    (eval_dir / "report.json").write_text(json.dumps(report, indent=2))
    plot_results(results, eval_dir / "evaluation.png", f"{args.env} [{args.action_mode}] {args.algo}")
    print(f"evaluation over {len(results)} episodes: survival {summary['survival_rate']:.0%}, "
          f"return {summary['mean_return']:.1f} ± {summary['std_return']:.1f}")  # fmt: skip
    if not args.no_video:
        try:
            video = record_video(args.env, make_policy, run_dir / "video.mp4", 1000, env_kwargs)
            print(f"video: {video}")
        except Exception as err:
            print(f"no video ({type(err).__name__}: {err}); set MUJOCO_GL=egl or osmesa")
    print(f"run folder: {run_dir}")


# What a SubprocVecEnv raises once its workers are gone: a terminal's Ctrl-C reaches them too.
_WORKER_GONE = (EOFError, BrokenPipeError, ConnectionResetError)


class _StopOnSignal(BaseCallback):
    """SIGINT/SIGTERM during ``learn``: the first ends training at the next env step (``_on_step``
    returns False), a second raises KeyboardInterrupt at once.

    Raising from the handler at the first signal could cut a checkpoint's zip or the optimizer's
    step in half, wherever Python happened to be; stopping between env steps leaves the model
    whole for checkpoints/interrupted.zip.
    """

    def __init__(self) -> None:
        super().__init__()
        self.signum: int | None = None

    def _handle(self, signum: int, frame) -> None:
        if self.signum is not None:
            raise KeyboardInterrupt
        self.signum = signum

    def _on_step(self) -> bool:
        return self.signum is None

    @contextlib.contextmanager
    def installed(self):
        # A process started in the background by a non-interactive shell (`nohup python train.py &`)
        # inherits SIGINT ignored, and Python then leaves it ignored: a `kill -INT` would be lost.
        previous = {sig: signal.signal(sig, self._handle) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


def _close(venv) -> None:
    try:
        venv.close()
    except _WORKER_GONE:  # subprocesses already gone after Ctrl-C
        pass


def main(argv: list[str] | None = None) -> int:
    try:
        train(parse_args(argv))
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
