"""One training run of the action-space benchmark: train, evaluate along the way, keep everything.

A :class:`RunSpec` names the task, robot, action mode, algorithm, seed, budget and
hyperparameters; :func:`train_run` trains it with one env and one torch thread, evaluates the
deterministic policy every ``eval_every`` env steps on ``eval_episodes`` seeded episodes (the
learning curve: steps, survival, return and the training wall-clock so far, evaluation time
excluded), then the final policy on ``final_episodes`` episodes, a push sweep on the push tasks
(largest survived impulse per direction, fraction of the LIPM ankle bound) or the velocity error
on Walk-v0, and writes the model, its VecNormalize statistics, ``result.json`` and (optionally)
one video to its folder. ``report`` (if given) receives every curve point: Ray Tune's trial
reporting and its early stopping hook in there.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize

from agents.evaluate import evaluate, record_video, summarize
from agents.push_sweep import sweep
from agents.sb3 import TrainedPolicy, build_model, make_venv

PUSH_TASKS = ("dbfc_gym/Balance-v0", "dbfc_gym/Posture-v0", "dbfc_gym/Recover-v0")
"""Tasks scored by the largest push survived (the others by their return, Walk-v0 by velocity)."""
WALK = "dbfc_gym/Walk-v0"


@dataclass(frozen=True)
class RunSpec:
    """One (task, robot, action mode, algorithm, seed) run and its budget.

    Attributes:
        env, robot, mode, algo, seed: what is trained.
        timesteps: env steps of training.
        hyperparams: zoo-style hyperparameters (``normalize`` for VecNormalize).
        eval_every, eval_episodes: the learning curve's evaluation schedule.
        final_episodes: episodes of the final evaluation; directions, iterations: the push sweep.
        video: record one episode of the final policy.
        env_kwargs: further env kwargs (the action mode and robot are set from the fields).
        tuned: whether ``hyperparams`` came from a tuning study (recorded for the report).
    """

    env: str
    mode: str
    algo: str
    seed: int
    timesteps: int
    hyperparams: dict[str, Any] = field(default_factory=dict)
    robot: str = "humanoid"
    eval_every: int = 25_000
    eval_episodes: int = 10
    final_episodes: int = 20
    directions: int = 8
    iterations: int = 4
    video: bool = True
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    tuned: bool = False

    @property
    def name(self) -> str:
        """Folder name of the run: ``Balance-v0_humanoid_ppo_dbfc_s0``."""
        return f"{self.env.split('/')[-1]}_{self.robot}_{self.algo}_{self.mode}_s{self.seed}"

    def kwargs(self) -> dict[str, Any]:
        """The env kwargs of the run."""
        return {**self.env_kwargs, "action_mode": self.mode, "robot": self.robot}


class LearningCurve(BaseCallback):
    """Evaluate the deterministic policy every ``spec.eval_every`` env steps (module docstring)."""

    def __init__(self, spec: RunSpec, report: Callable[[dict[str, float]], None] | None = None) -> None:
        super().__init__()
        self.spec, self.report = spec, report
        self.points: list[dict[str, float]] = []
        self._next = spec.eval_every
        self._start = time.perf_counter()
        self._evaluating = 0.0

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.spec.eval_every
            self.record()
        return True

    def record(self) -> dict[str, float]:
        start = time.perf_counter()
        policy = TrainedPolicy(self.model, self.model.get_vec_normalize_env())
        summary = summarize(
            evaluate(self.spec.env, lambda env: policy, self.spec.eval_episodes, 10_000, self.spec.kwargs(), False)
        )
        self._evaluating += time.perf_counter() - start
        point = {
            "steps": int(self.num_timesteps),
            "survival": summary["survival_rate"],
            "return": summary["mean_return"],
            "train_seconds": time.perf_counter() - self._start - self._evaluating,
        }
        self.points.append(point)
        if self.report is not None:
            self.report(point)
        return point


def train_run(spec: RunSpec, out: Path | None, report: Callable[[dict[str, float]], None] | None = None) -> dict:
    """Train and score ``spec`` (module docstring); with ``out``, keep its model, statistics,
    ``result.json`` and video there. Returns the result."""
    import torch

    torch.set_num_threads(1)  # one core a run: the runs themselves are spread over the cores
    hyperparams = dict(spec.hyperparams)
    venv = make_venv(spec.env, 1, spec.seed, spec.kwargs())
    if hyperparams.get("normalize", True):
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=hyperparams.get("gamma", 0.99))
    model = build_model(spec.algo, venv, hyperparams, spec.seed, None)
    curve = LearningCurve(spec, report)
    model.learn(total_timesteps=spec.timesteps, callback=curve)
    if not curve.points or curve.points[-1]["steps"] < model.num_timesteps:
        curve.record()
    train_seconds = curve.points[-1]["train_seconds"]
    normalizer = model.get_vec_normalize_env()
    if normalizer is not None:
        normalizer.training = False
    policy = TrainedPolicy(model, normalizer)
    kwargs = spec.kwargs()
    episodes = evaluate(spec.env, lambda env: policy, spec.final_episodes, 20_000, kwargs, progress=False)
    final = summarize(episodes)
    result: dict[str, Any] = {
        "spec": asdict(spec),
        "curve": curve.points,
        "final_survival": final["survival_rate"],
        "final_return": final["mean_return"],
        "train_seconds": train_seconds,
    }
    if spec.env == WALK:
        result["velocity_error"] = velocity_error(spec.env, policy, kwargs, spec.final_episodes)
    if spec.env in PUSH_TASKS and spec.directions:
        pushes = sweep(spec.env, lambda env: policy, spec.directions, 0.1, spec.iterations, kwargs, progress=False)
        result["push_impulse"] = float(np.mean([r.impulse for r in pushes]))
        result["push_fraction"] = float(np.mean([r.fraction for r in pushes]))
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        model.save(out / "model.zip")
        if normalizer is not None:
            normalizer.save(str(out / "model_vecnormalize.pkl"))
        if spec.video:
            try:
                record_video(spec.env, lambda env: policy, out / "video.mp4", 20_000, kwargs)
            except Exception as error:  # no GL context: the run is still complete
                result["video_error"] = f"{type(error).__name__}: {error}"
        (out / "result.json").write_text(json.dumps(result, indent=2))
    venv.close()
    return result


def velocity_error(env_id: str, policy: Any, kwargs: dict[str, Any], episodes: int) -> float:
    """RMS of the horizontal COM velocity minus the commanded one over ``episodes`` episodes
    (after the first 2 s of each, the start from standing) [m/s]."""
    import gymnasium as gym

    env = gym.make(env_id, **kwargs)
    errors = []
    for i in range(episodes):
        obs, _ = env.reset(seed=30_000 + i)
        terminated = truncated = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(policy.predict(obs, deterministic=True)[0])
            if info["time"] >= 2.0:
                errors.append(info["com_velocity"][:2] - info["velocity_command"])
    env.close()
    return float(np.sqrt(np.mean(np.sum(np.square(errors), axis=1)))) if errors else float("nan")


def steps_to(curve: list[dict[str, float]], level: float) -> tuple[int, float] | None:
    """(env steps, training seconds) of the first evaluation from which survival stays at or
    above ``level`` to the end of the curve; None if the last one is below. Sustained, not first
    touched: a policy whose zero action already stands (``dbfc_residual``, ``pd`` holding the
    pose) passes at its first evaluation and may unlearn it later."""
    point = None
    for p in reversed(curve):
        if p["survival"] < level:
            break
        point = p
    return None if point is None else (point["steps"], point["train_seconds"])
