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
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

import dbfc_gym  # noqa: F401  (registers the ids in this process)

ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "td3": TD3}
HYPERPARAMS_DIR = Path(__file__).resolve().parent.parent / "hyperparams"
"""Where ``{algo}.yml`` hyperparameter files live (rl-baselines3-zoo style, keyed by env id)."""
_NON_ALGO_KEYS = (
    "n_timesteps",
    "n_envs",
    "normalize",
    "env_kwargs",
    "policy",
    "noise_type",
    "noise_std",
    "zero_initial_action",
    "critic_warmup_steps",
)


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
    model = ALGOS[algo](
        hyperparams.get("policy", "MlpPolicy"), venv, seed=seed, tensorboard_log=tensorboard_log, verbose=0, **kwargs
    )
    if tensorboard_log is None:
        # SB3 would otherwise open a logger folder under /tmp at every learn() (one a sweep run).
        model.set_logger(Logger(folder=None, output_formats=[]))
    if hyperparams.get("zero_initial_action"):
        zero_action_head(model)
    return model


def zero_action_head(model: BaseAlgorithm) -> None:
    """Zero the last layer of ``model``'s actor, so that its deterministic action is exactly 0 at
    every observation (``zero_initial_action: true`` in a hyperparameter file): in a residual mode
    the policy then starts as the scripted controller itself (residual RL's zero initialisation;
    SB3's default output layer, orthogonal with gain 0.01, starts a few hundredths of an action
    unit away, which on Recover-v0's step fields costs 8 of the scripted stepper's 94 % survival)."""
    import torch

    policy = model.policy
    if hasattr(policy, "action_net"):  # on-policy (PPO): the mean's linear head
        head = policy.action_net
    else:  # SAC, TD3: the actor's last linear layer before any squashing
        head = [m for m in policy.actor.mu.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        head.weight.zero_()
        head.bias.zero_()
    if hasattr(policy, "actor_target"):  # TD3 starts its target actor as a copy
        policy.actor_target.load_state_dict(policy.actor.state_dict())


class CriticWarmup(BaseCallback):
    """Train only the critic for the first ``steps`` env steps of a run (the actor frozen: PPO's
    policy layers, mean head and log std; SAC's and TD3's actor network; ``critic_warmup_steps`` in
    a hyperparameter file).

    A residual policy that starts at the scripted controller (``zero_initial_action``) is only as
    good as its first updates: with an untrained critic the advantages (PPO) or the Q gradients
    (SAC, TD3) are noise, and the actor's first steps move it away from the prior (Recover-v0, PPO:
    94 % survival at step 0, 80 % at 10k; SAC: 0 % at 10k). Residual policy learning (Silver et al.
    2018) trains the critic alone first for this reason.
    """

    def __init__(self, steps: int) -> None:
        super().__init__()
        if steps < 0:
            raise ValueError(f"critic_warmup_steps must be >= 0, got {steps}")
        self.steps = int(steps)
        self.frozen = False

    def _actor_parameters(self):
        policy = self.model.policy
        if hasattr(policy, "actor"):  # SAC, TD3: the actor network (its target follows it)
            yield from policy.actor.parameters()
            return
        yield from policy.mlp_extractor.policy_net.parameters()
        yield from policy.action_net.parameters()
        yield policy.log_std
        if not policy.share_features_extractor:
            yield from policy.pi_features_extractor.parameters()

    def _set_frozen(self, frozen: bool) -> None:
        for parameter in self._actor_parameters():
            parameter.requires_grad_(not frozen)
        self.frozen = frozen

    def _on_training_start(self) -> None:
        self._set_frozen(self.model.num_timesteps < self.steps)

    def _on_rollout_end(self) -> None:  # before each update (PPO's, or SAC's and TD3's every train_freq)
        if self.frozen and self.model.num_timesteps > self.steps:
            self._set_frozen(False)

    def _on_step(self) -> bool:
        return True


def vecnormalize_path(model_path: Path) -> Path:
    """Where the VecNormalize statistics of a saved model live (SB3's checkpoint naming)."""
    model_path = Path(model_path)
    stem = model_path.stem
    if stem.endswith("_steps"):  # CheckpointCallback: model_1000_steps.zip -> model_vecnormalize_1000_steps.pkl
        prefix, steps = stem[: -len("_steps")].rsplit("_", 1)
        return model_path.with_name(f"{prefix}_vecnormalize_{steps}_steps.pkl")
    return model_path.with_name(f"{stem}_vecnormalize.pkl")


def run_config(model_path: str | Path) -> dict[str, Any]:
    """What train.py recorded in the run's ``run.json`` (env id, algo, action mode, env kwargs, ...)
    for a saved model: beside a final model, one folder up for a checkpoint; {} without one."""
    model_path = Path(model_path)
    for meta in (model_path.parent / "run.json", model_path.parent.parent / "run.json"):
        if meta.exists():
            return json.loads(meta.read_text())
    return {}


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
        algo = run_config(model_path).get("algo") or _guess_algo(model_path)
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
