"""The observation shared by every dbfc-gym task (the same in every action mode).

Terms, in order (``env.unwrapped.observation_layout`` names the slices):

- ``com_position`` (3): COM relative to the centre of the feet [m]; ``com_velocity`` (3) [m/s];
- ``angular_momentum`` (3): centroidal angular momentum / mass [m²/s];
- ``torso_gravity`` (3): gravity direction in the torso frame [-]; ``torso_angular_velocity`` (3)
  [rad/s], torso axes;
- ``joint_positions`` (na): joint angles relative to the standing pose [rad]; ``joint_velocities``
  (na) [rad/s];
- ``foot_wrenches`` (6 per foot): measured foot wrenches / (m g) [-];
- ``foot_cops`` (2 per foot): the measured COP of each foot in its sole frame [m] (0 without load);

then the task's terms (:attr:`DBFCEnv.task_observation_sizes`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from dbfc_gym.sim.plant import local_center_of_pressure

if TYPE_CHECKING:
    from envs.base import DBFCEnv


def observation_layout(na: int, n_feet: int, task_sizes: Mapping[str, int]) -> dict[str, slice]:
    """Name -> slice of the observation vector for ``na`` joints, ``n_feet`` feet and the task's
    terms ``task_sizes``."""
    sizes = {
        "com_position": 3,
        "com_velocity": 3,
        "angular_momentum": 3,
        "torso_gravity": 3,
        "torso_angular_velocity": 3,
        "joint_positions": na,
        "joint_velocities": na,
        "foot_wrenches": 6 * n_feet,
        "foot_cops": 2 * n_feet,
        **task_sizes,
    }
    layout, start = {}, 0
    for name, n in sizes.items():
        layout[name] = slice(start, start + n)
        start += n
    return layout


def base_observation(env: DBFCEnv) -> dict[str, np.ndarray]:
    """The shared terms (module docstring) at the env's current state: the controller's model after
    its last update, the plant's torso and the measured foot wrenches."""
    robot, data = env.robot, env.data
    torso = env.torso_body
    R_torso = data.xmat[torso].reshape(3, 3)
    torso_omega = np.zeros(6)
    mujoco.mj_objectVelocity(env.model, data, mujoco.mjtObj.mjOBJ_BODY, torso, torso_omega, 1)
    wrenches = env.measured_wrenches
    cops = [
        local_center_of_pressure(wrench, robot.frame_rotation(frame))
        for wrench, frame in zip(wrenches, env.sole_frames, strict=True)
    ]
    return {
        "com_position": robot.com - env.support_center(),
        "com_velocity": robot.com_velocity,
        "angular_momentum": robot.angular_momentum / robot.mass,
        "torso_gravity": R_torso.T @ np.array([0.0, 0.0, -1.0]),
        "torso_angular_velocity": torso_omega[0:3],
        "joint_positions": robot.joint_positions - env.nominal_joint_positions,
        "joint_velocities": robot.joint_velocities,
        "foot_wrenches": wrenches.ravel() / robot.weight,
        "foot_cops": np.concatenate(cops),
    }
