"""stable-baselines3 helpers: hyperparameter files, vectorised envs, models and trained policies.

Needs the ``train`` extra (stable-baselines3, torch); nothing in ``dbfc_gym`` or ``envs`` imports
this module.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

import dbfc_gym  # noqa: F401  (registers the ids in this process)

ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "td3": TD3}
HYPERPARAMS_DIR = Path(__file__).resolve().parent.parent / "hyperparams"
"""Where ``{algo}.yml`` hyperparameter files live (rl-baselines3-zoo style, keyed by env id)."""
_NON_ALGO_KEYS = ("n_timesteps", "n_envs", "normalize", "env_kwargs", "policy", "noise_type", "noise_std")


def load_hyperparams(algo: str, env_id: str, path: Path | None = None) -> dict[str, Any]:
    """The hyperparameters of ``algo`` for ``env_id`` from ``path`` (default hyperparams/{algo}.yml)."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {sorted(ALGOS)}")
    path = path or HYPERPARAMS_DIR / f"{algo}.yml"
    table = yaml.safe_load(Path(path).read_text())
    if env_id not in table:
        raise ValueError(f"{path} has no entry for {env_id!r} (has {sorted(table)})")
    return dict(table[env_id])


def make_venv(
    env_id: str, n_envs: int, seed: int, env_kwargs: dict[str, Any] | None = None, subprocess: bool = True
) -> VecEnv:
    """n_envs monitored copies of ``env_id`` (SubprocVecEnv when n_envs > 1 and ``subprocess``)."""
    # "module:id" makes every fresh subprocess import dbfc_gym, which registers the ids.
    return make_vec_env(
        f"dbfc_gym:{env_id}",
        n_envs=n_envs,
        seed=seed,
        env_kwargs=env_kwargs or {},
        vec_env_cls=SubprocVecEnv if (subprocess and n_envs > 1) else DummyVecEnv,
    )


def policy_kwargs(value: str | dict | None) -> dict[str, Any]:
    """``policy_kwargs`` as written in a zoo-style file: a dict, or a string like "dict(net_arch=...)"."""
    if value is None:
        return {}
    if isinstance(value, dict):
        return value
    import torch

    return eval(value, {"__builtins__": {}}, {"dict": dict, "nn": torch.nn})  # zoo-style config string


def build_model(
    algo: str, venv: VecEnv, hyperparams: dict[str, Any], seed: int, tensorboard_log: str | None
) -> BaseAlgorithm:
    """A fresh SB3 model of ``algo`` from zoo-style ``hyperparams``."""
    kwargs = {k: v for k, v in hyperparams.items() if k not in _NON_ALGO_KEYS}
    kwargs["policy_kwargs"] = policy_kwargs(kwargs.get("policy_kwargs"))
    if hyperparams.get("noise_type") == "normal":
        n = venv.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n), hyperparams.get("noise_std", 0.1) * np.ones(n))
    return ALGOS[algo](
        hyperparams.get("policy", "MlpPolicy"), venv, seed=seed, tensorboard_log=tensorboard_log, verbose=0, **kwargs
    )


def vecnormalize_path(model_path: Path) -> Path:
    """Where the VecNormalize statistics of a saved model live (SB3's checkpoint naming)."""
    model_path = Path(model_path)
    stem = model_path.stem
    if stem.endswith("_steps"):  # CheckpointCallback: model_1000_steps.zip -> model_vecnormalize_1000_steps.pkl
        prefix, steps = stem[: -len("_steps")].rsplit("_", 1)
        return model_path.with_name(f"{prefix}_vecnormalize_{steps}_steps.pkl")
    return model_path.with_name(f"{stem}_vecnormalize.pkl")


class TrainedPolicy:
    """An SB3 model with its observation normalisation, usable on a plain (non-vector) env.

    ``predict(obs, deterministic=True) -> (action, state)`` like the SB3 model itself. Build it
    from a live model and its VecNormalize (``TrainedPolicy(model, vecnormalize)``) or from a saved
    run (:meth:`load`).
    """

    def __init__(self, model: BaseAlgorithm, vecnormalize: VecNormalize | None = None) -> None:
        self.model = model
        self.vecnormalize = vecnormalize

    @classmethod
    def load(cls, model_path: str | Path) -> TrainedPolicy:
        """A saved model (.zip) and, if present beside it, its VecNormalize statistics."""
        model_path = Path(model_path)
        meta_path = model_path.parent / "run.json"
        if not meta_path.exists():  # a checkpoint: run.json is one folder up
            meta_path = model_path.parent.parent / "run.json"
        meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
        algo = meta.get("algo") or _guess_algo(model_path)
        model = ALGOS[algo].load(model_path, device="cpu")
        stats = vecnormalize_path(model_path)
        vecnormalize = None
        if stats.exists():
            dummy = DummyVecEnv([lambda: _SpaceOnlyEnv(model.observation_space, model.action_space)])
            vecnormalize = VecNormalize.load(str(stats), dummy)
            vecnormalize.training = False
        return cls(model, vecnormalize)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        if self.vecnormalize is not None:
            observation = self.vecnormalize.normalize_obs(observation)
        return self.model.predict(observation, state, episode_start, deterministic)


def _guess_algo(path: Path) -> str:
    for name, cls in ALGOS.items():
        try:
            cls.load(path, device="cpu")
            return name
        except Exception:
            continue
    raise ValueError(f"{path} is not a PPO, SAC or TD3 model")


class _SpaceOnlyEnv(gym.Env):
    """A stand-in env with the right spaces, to load VecNormalize statistics without the simulator."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed=None, options=None):
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, True, False, {}
