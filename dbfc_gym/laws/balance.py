"""The paper's standing balance controller (Section V-A) on top of the DBFC layer.

C̈_des = K_p (C_des - C) - K_d Ċ        eq (24)
L̇_des = -K_L L                           (Section VI)
τ = τ_DBFC + K_p^q (q_des - q) - K_d^q q̇    eq (25), in :class:`~dbfc_gym.dbfc.controller.DBFCController`

:func:`balance_command` is the one home of this law: the standalone :class:`BalanceController`
and every standing environment's scripted nominal call it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from dbfc_gym.dbfc.command import Command
from dbfc_gym.dbfc.controller import ControlOutput, DBFCController
from dbfc_gym.laws.feedback import angular_momentum_damping, com_pd
from dbfc_gym.model.robot import RobotModel
from dbfc_gym.model.robots import RobotSpec


@dataclass(frozen=True)
class BalanceGains:
    """Gains of the standing balance law.

    Attributes:
        com_kp: K_p of eq (24) [1/s²].
        com_kd: K_d of eq (24) [1/s] (critically damped for K_p = 40 by default).
        angular_gain: K_L of L̇_des = -K_L L [1/s].
    """

    com_kp: float = 40.0
    com_kd: float = float(2.0 * np.sqrt(40.0))
    angular_gain: float = 5.0

    @classmethod
    def of(cls, robot: RobotSpec) -> BalanceGains:
        """The robot description's gains."""
        return cls(robot.com_kp, robot.com_kd, robot.angular_gain)


def balance_command(
    robot: RobotModel, com_target: np.ndarray, gains: BalanceGains = BalanceGains()
) -> tuple[np.ndarray, np.ndarray]:
    """(C̈_des [m/s²] of eq (24), L̇_des [N·m] = -K_L L) at the state of ``robot``'s last update,
    for C_des = ``com_target`` [m]."""
    return (
        com_pd(robot.com, robot.com_velocity, com_target, gains.com_kp, gains.com_kd),
        angular_momentum_damping(robot.angular_momentum, gains.angular_gain),
    )


def support_center(robot: RobotModel, frames: Sequence[int]) -> np.ndarray:
    """Centre of the contact frames ``frames`` at the last update [m], world: where C_des of the
    standing law sits (horizontally)."""
    total = robot.frame_position(frames[0]).copy()
    for frame in frames[1:]:
        total += robot.frame_position(frame)
    return total / len(frames)


@dataclass
class BalanceController:
    """The balance law of :func:`balance_command`, executed by DBFC.

    Attributes:
        dbfc: the DBFC layer.
        com_target: C_des [m], world.
        gains: :class:`BalanceGains`.
    """

    dbfc: DBFCController
    com_target: np.ndarray
    gains: BalanceGains = field(default_factory=BalanceGains)

    @classmethod
    def over_feet(
        cls, dbfc: DBFCController, qpos: np.ndarray, qvel: np.ndarray, gains: BalanceGains | None = None
    ) -> BalanceController:
        """C_des above the midpoint of the supporting contacts at the current COM height."""
        dbfc.update(qpos, qvel)
        robot = dbfc.robot
        centre = support_center(robot, [robot.frame_id(s.frame) for s in dbfc.contacts.values()])
        gains = gains if gains is not None else BalanceGains.of(robot.spec)
        return cls(dbfc, np.array([*centre[:2], robot.com[2]]), gains)

    def command(self) -> Command:
        """The command at the state of the DBFC layer's last update."""
        return Command(*balance_command(self.dbfc.robot, self.com_target, self.gains))

    def step(self, qpos: np.ndarray, qvel: np.ndarray) -> ControlOutput:
        """Torques for the MuJoCo state (qpos, qvel)."""
        self.dbfc.update(qpos, qvel)
        return self.dbfc.solve(self.command())
