"""The paper's standing balance controller (Section V-A) on top of the DBFC layer.

C̈_des = K_p (C_des - C) - K_d Ċ        eq (24)
L̇_des = -K_L L                           (Section VI)
τ = τ_DBFC + K_p^q (q_des - q) - K_d^q q̇    eq (25), in :class:`~dbfc_gym.dbfc.controller.DBFCController`
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dbfc_gym.dbfc.command import Command
from dbfc_gym.laws.feedback import angular_momentum_damping, com_pd
from dbfc_gym.dbfc.controller import ControlOutput, DBFCController


@dataclass
class BalanceController:
    """COM PD (24) with angular-momentum damping, executed by DBFC.

    Attributes:
        dbfc: the DBFC layer.
        com_target: C_des [m], world.
        kp: K_p [1/s²]; kd: K_d [1/s] (critically damped by default); k_angular: K_L [1/s].
    """

    dbfc: DBFCController
    com_target: np.ndarray
    kp: float = 40.0
    kd: float = field(default=float(2.0 * np.sqrt(40.0)))
    k_angular: float = 5.0

    @classmethod
    def over_feet(cls, dbfc: DBFCController, qpos: np.ndarray, qvel: np.ndarray, **gains: float) -> BalanceController:
        """C_des above the midpoint of the supporting contacts at the current COM height."""
        dbfc.update(qpos, qvel)
        robot = dbfc.robot
        soles = np.array([robot.frame_position(robot.frame_id(s.frame)) for s in dbfc.contacts.values()])
        target = np.array([*soles[:, :2].mean(axis=0), robot.com[2]])
        return cls(dbfc, target, **gains)

    def command(self) -> Command:
        """The command at the state of the DBFC layer's last update."""
        robot = self.dbfc.robot
        return Command(
            com_pd(robot.com, robot.com_velocity, self.com_target, self.kp, self.kd),
            angular_momentum_damping(robot.angular_momentum, self.k_angular),
        )

    def step(self, qpos: np.ndarray, qvel: np.ndarray) -> ControlOutput:
        """Torques for the MuJoCo state (qpos, qvel)."""
        self.dbfc.update(qpos, qvel)
        return self.dbfc.solve(self.command())
