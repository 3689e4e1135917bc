"""The paper's controllers as policies with an SB3-like interface.

    from agents.scripted import scripted_policy
    pi = scripted_policy(env)
    action, _ = pi.predict(obs, deterministic=True)

The scripted policy is privileged: it reads the simulation state through ``env.unwrapped`` (the
same state the DBFC layer reads), not only the observation. Per action mode (each mode class of
:mod:`envs.actions` knows its scripted action):

- ``dbfc_residual``: the zero action, i.e. the task's nominal command evaluated every physics step.
- ``dbfc``: the nominal command (balance PD (24), L̇_des = -K L, the task's VMC law: torso PD (26),
  lift force (29), COP integral (32)) normalised into the action, held for one policy step.
- ``torque``: the DBFC torques of that nominal command at the policy step, normalised by the
  actuator limits (held for one policy step, so weaker than DBFC at the physics rate).
- ``pd``: the zero action: hold the standing pose with the joint PD.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from envs.base import DBFCEnv


class ScriptedPolicy:
    """The task's scripted controller for ``env`` (any wrapper around a dbfc-gym env)."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env.unwrapped
        if not isinstance(self.env, DBFCEnv):
            raise TypeError(f"{type(self.env).__name__} is not a dbfc-gym environment")
        self.action_space = self.env.action_space

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The scripted action for the env's current state (``observation`` is not needed)."""
        action = self.env.actions.scripted_action()
        return np.clip(action, -1.0, 1.0).astype(np.float32), state


def scripted_policy(env: gym.Env) -> ScriptedPolicy:
    """The paper's controller for the task of ``env``, emitting actions in its action mode."""
    return ScriptedPolicy(env)
