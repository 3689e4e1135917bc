"""Posture-v0: balance with torso posture control by a virtual torso torque (Section V-B, Fig. 5).

Action: the Balance fields plus ``torso_torque`` (3) [N·m, scale 150], the VMC torque M_torso on
the torso (eq 26-28): the contacts supply it through eq (27), the joints through J_torsoᵀ (28).
The scripted nominal adds the torso PD of eq (26), K_p = K_d = 150 by default
(``posture_gains=(0, 0)`` gives the balance controller without posture control).

Observation: the base observation plus ``torso_orientation_error`` (3): log(R_des R_torsoᵀ) [rad].

Reward: the Balance terms plus 0.5 exp(-(|orientation error| / 0.1)²).

Termination and truncation: as Balance. Pushes default to the torso body (its COM is the
``mid_torso`` site).

Kwargs: those of :class:`envs.base.DBFCEnv`, plus ``torso_pitch_target`` θ_des [rad] (0: upright;
positive leans forward) and ``posture_gains`` (K_p [N·m/rad], K_d [N·m·s/rad]).
"""

from __future__ import annotations

from typing import Any, ClassVar

import mujoco
import numpy as np
import pinocchio as pin

from dbfc_gym.dbfc.command import TaskWrench
from dbfc_gym.dbfc.native_step import ClosedLoop
from dbfc_gym.laws.feedback import torso_posture_pd
from dbfc_gym.model.robots import robot_spec
from dbfc_gym.spatial import rotation_error
from envs.base import CommandField, DBFCEnv


class PostureEnv(DBFCEnv):
    """Push recovery with a virtual torso torque holding the torso at θ_des."""

    task_fields = (CommandField("torso_torque", "N·m", np.full(3, 150.0), "virtual torso torque M_torso, eq (26)"),)
    task_observation_sizes: ClassVar[dict[str, int]] = {"torso_orientation_error": 3}

    def __init__(
        self, torso_pitch_target: float = 0.0, posture_gains: tuple[float, float] | None = None, **kwargs: Any
    ) -> None:
        self.torso_pitch_target = float(torso_pitch_target)
        if posture_gains is None:
            spec = robot_spec(kwargs.get("robot", "humanoid"))
            posture_gains = (spec.posture_kp, spec.posture_kd)
        self.posture_kp, self.posture_kd = (float(g) for g in posture_gains)
        self._rotation_target = pin.utils.rpyToMatrix(0.0, self.torso_pitch_target, 0.0)
        super().__init__(**kwargs)

    def _torso_state(self) -> tuple[np.ndarray, np.ndarray]:
        """World rotation and angular velocity [rad/s] of the torso (plant state)."""
        R = self.data.xmat[self.torso_body].reshape(3, 3)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self.torso_body, vel, 0)
        return R, vel[0:3]

    def orientation_error(self) -> np.ndarray:
        """θ_des - θ as log(R_des Rᵀ) [rad], world axes."""
        R, _ = self._torso_state()
        return rotation_error(self._rotation_target, R)

    def _nominal_task_values(self) -> dict[str, np.ndarray]:
        R, omega = self._torso_state()
        return {"torso_torque": torso_posture_pd(R, omega, self._rotation_target, self.posture_kp, self.posture_kd)}

    def _compiles_command(self) -> bool:
        # The residual's nominal, the standing law and eq (26) on MuJoCo's torso state, runs in C++.
        return True

    def _closed_loop_nominal(self, loop: ClosedLoop, residual: bool, values: dict[str, np.ndarray]) -> object | None:
        if not residual:
            return None  # the absolute command holds over the policy step
        frame = self.dbfc.task_frame(self.robot.spec.torso_frame)
        return self.actions._loop_nominal(
            (self.torso_body, frame, self._rotation_target, self.posture_kp, self.posture_kd)
        )

    def _closed_loop_task_values(self, nominal: object | None) -> dict[str, np.ndarray]:
        return {"torso_torque": nominal.torso_torque}

    def _task_wrenches(self, values: dict[str, np.ndarray]) -> tuple[TaskWrench, ...]:
        return (TaskWrench(self.robot.spec.torso_frame, torque=values["torso_torque"]),)

    def _task_observation(self) -> dict[str, np.ndarray]:
        return {"torso_orientation_error": self.orientation_error()}

    def _task_reward(self, info: dict[str, Any]) -> dict[str, float]:
        return {"posture": 0.5 * float(np.exp(-((np.linalg.norm(self.orientation_error()) / 0.1) ** 2)))}
