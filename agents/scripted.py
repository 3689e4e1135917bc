"""Scripted controllers as policies with an SB3-like interface.

    from agents.scripted import scripted_policy
    pi = scripted_policy(env)                               # the paper's controller
    pi = scripted_policy(env, controller="capture_point")   # the capture-point standing law
    action, _ = pi.predict(obs, deterministic=True)

The scripted policy is privileged: it reads the simulation state through ``env.unwrapped`` (the
same state the DBFC layer reads), not only the observation.

``controller="paper"`` (the default): the task's own scripted controller; per action mode (each
mode class of :mod:`envs.actions` knows its scripted action):

- ``dbfc_residual``: the zero action, i.e. the task's nominal command evaluated every physics step.
- ``dbfc``: the nominal command (balance PD (24), L̇_des = -K L, the task's VMC law: torso PD (26),
  lift force (29), COP integral (32)) normalised into the action, held for one policy step.
- ``torque``: the DBFC torques of that nominal command at the policy step, normalised by the
  actuator limits (held for one policy step, so weaker than DBFC at the physics rate).
- ``pd``: the zero action: hold the standing pose with the joint PD.

``controller="capture_point"``: C̈_des and L̇_des of :mod:`dbfc_gym.laws.capture_point` (COP on
the whole support polygon, bounded hip strategy, angular-momentum damping) in place of the paper's
COM PD (24) and L̇_des = -K L, the task's VMC fields as in its nominal, evaluated at the policy
step and held for it (the action is one command per policy step):

- ``dbfc``: those command values normalised into the action (absolute fields);
- ``dbfc_residual``: their difference from the task's nominal at the policy step;
- ``torque``: the DBFC torques of that command at the policy step;
- ``pd``: not supported (a joint-position action has no COM command): ConfigurationError.

Standing tasks only (Balance, Posture, Lift): the walker replaces the standing law with its own.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from dbfc_gym.errors import ConfigurationError
from dbfc_gym.laws.capture_point import CapturePointCommand, CapturePointGains, capture_point_command
from envs.base import DBFCEnv

CONTROLLERS = ("paper", "capture_point")
"""The scripted controllers: the paper's (each task's nominal) and the capture-point standing law."""


class ScriptedPolicy:
    """The task's scripted controller for ``env`` (any wrapper around a dbfc-gym env).

    Args:
        env: the environment.
        controller: one of :data:`CONTROLLERS` (module docstring).
        gains: the capture-point law's gains (the robot's, :meth:`CapturePointGains.of`, by default).
    """

    def __init__(self, env: gym.Env, controller: str = "paper", gains: CapturePointGains | None = None) -> None:
        self.env = env.unwrapped
        if not isinstance(self.env, DBFCEnv):
            raise TypeError(f"{type(self.env).__name__} is not a dbfc-gym environment")
        if controller not in CONTROLLERS:
            raise ConfigurationError(f"unknown controller {controller!r}; choose one of {CONTROLLERS}")
        self.controller = controller
        self.action_space = self.env.action_space
        spec = self.env.robot.spec
        self.gains = gains if gains is not None else CapturePointGains.of(spec)
        self.last_law: CapturePointCommand | None = None
        """The capture-point law's last evaluation (ξ, COP, CMP, hip flag), None before the first."""
        if controller == "capture_point":
            if self.env.action_mode == "pd":
                raise ConfigurationError("the capture-point controller commands C̈_des and L̇_des: not in 'pd' mode")
            if type(self.env).nominal_values is not DBFCEnv.nominal_values:
                raise ConfigurationError(
                    f"{type(self.env).__name__} replaces the standing law: capture_point is not for it"
                )
            self._feet = [spec.feet[name] for name in self.env.dbfc.contacts]

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """The scripted action for the env's current state (``observation`` is not needed)."""
        if self.controller == "paper":
            action = self.env.actions.scripted_action()
        else:
            action = self._capture_point_action()
        return np.clip(action, -1.0, 1.0).astype(np.float32), state

    def _capture_point_action(self) -> np.ndarray:
        env = self.env
        env.dbfc.update(*env.robot_state())
        margin = env.robot.spec.cop_margin  # the contact QP's own COP bounds: p is then realisable
        law = capture_point_command(env.robot, env.sole_frames, self._feet, env.com_target(), margin, self.gains)
        self.last_law = law
        nominal = env.nominal_values()
        values = {
            **nominal,
            "com_acceleration": law.com_acceleration,
            "angular_momentum_rate": law.angular_momentum_rate,
        }
        if env.action_mode == "dbfc":
            return env.action_from_values(values)
        if env.action_mode == "dbfc_residual":
            return env.action_from_values({name: values[name] - nominal[name] for name in values})
        out = env.dbfc.solve(env.command_from_values(values))  # torque mode
        return env.action_from_values({"joint_torque": out.ctrl})


def scripted_policy(env: gym.Env, controller: str = "paper", gains: CapturePointGains | None = None) -> ScriptedPolicy:
    """The scripted ``controller`` (:data:`CONTROLLERS`) for the task of ``env``, emitting actions in
    its action mode."""
    return ScriptedPolicy(env, controller, gains)
