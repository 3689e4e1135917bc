"""Gymnasium registration of the dbfc-gym environments (``import dbfc_gym`` runs it)."""

from __future__ import annotations

import gymnasium as gym

ENV_IDS = {
    "dbfc_gym/Balance-v0": "envs.balance:BalanceEnv",
    "dbfc_gym/Posture-v0": "envs.posture:PostureEnv",
    "dbfc_gym/Lift-v0": "envs.lift:LiftEnv",
    "dbfc_gym/Walk-v0": "envs.walk:WalkEnv",
    "dbfc_gym/Recover-v0": "envs.recover:RecoverEnv",
}
"""Env id -> entry point. Episodes are truncated after 500 policy steps (10 s at 50 Hz)."""

MAX_EPISODE_STEPS = 500
EPISODE_STEPS = {"dbfc_gym/Walk-v0": 1000}
"""Ids with their own truncation (Walk-v0: 20 s)."""


def register_envs() -> None:
    """Register every id in :data:`ENV_IDS` (idempotent)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                id=env_id, entry_point=entry_point, max_episode_steps=EPISODE_STEPS.get(env_id, MAX_EPISODE_STEPS)
            )
