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

The shared terms and the plant's foot measurements are taken once per env step by a sensor
(:func:`make_sensors`): :func:`measure` in Python, the reference, or its compiled twin
:class:`NativeSensors` on the native backend (the same :class:`Measurement` to round-off).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, NamedTuple

import mujoco
import numpy as np

from dbfc_gym.laws.balance import support_center
from dbfc_gym.model.native import native_module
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


class Measurement(NamedTuple):
    """What the plant's sensors and the controller's model tell at one state."""

    wrenches: np.ndarray
    """The plant's foot wrenches (n_feet, 6): [F; M about the sole site], world axes [N, N·m]."""
    cops: np.ndarray
    """Their COPs (n_feet, 3), world [m]: the sole site for a foot without load."""
    sites: np.ndarray
    """The plant's sole sites (n_feet, 3), world [m]: where the wrenches' moments are taken."""
    support_center: np.ndarray
    """The centre of the controller model's sole frames (3,) [m] (:meth:`DBFCEnv.support_center`)."""
    observation: np.ndarray
    """The shared observation terms, concatenated in layout order (float64)."""


def base_observation(env: DBFCEnv, wrenches: np.ndarray, center: np.ndarray) -> dict[str, np.ndarray]:
    """The shared terms (module docstring) at the env's current state: the controller's model after
    its last update (``center``: its sole frames' centre), the plant's torso and the measured foot
    ``wrenches``."""
    robot, data = env.robot, env.data
    torso = env.torso_body
    R_torso = data.xmat[torso].reshape(3, 3)
    torso_omega = np.zeros(6)
    # XBODY: the body frame's axes (those of R_torso); BODY would give its inertia's principal axes.
    mujoco.mj_objectVelocity(env.model, data, mujoco.mjtObj.mjOBJ_XBODY, torso, torso_omega, 1)
    cops = [
        local_center_of_pressure(wrench, robot.frame_rotation(frame))
        for wrench, frame in zip(wrenches, env.sole_frames, strict=True)
    ]
    return {
        "com_position": robot.com - center,
        "com_velocity": robot.com_velocity,
        "angular_momentum": robot.angular_momentum / robot.mass,
        "torso_gravity": R_torso.T @ np.array([0.0, 0.0, -1.0]),
        "torso_angular_velocity": torso_omega[0:3],
        "joint_positions": robot.joint_positions - env.nominal_joint_positions,
        "joint_velocities": robot.joint_velocities,
        "foot_wrenches": wrenches.ravel() / robot.weight,
        "foot_cops": np.concatenate(cops),
    }


def measure(env: DBFCEnv) -> Measurement:
    """The :class:`Measurement` at the env's current state (the controller's model updated from
    it): the Python reference."""
    plant = env.plant
    wrenches, sites = plant.foot_wrenches(), plant.sole_positions()
    center = support_center(env.robot, env.sole_frames)
    observation = np.concatenate(list(base_observation(env, wrenches, center).values()))
    return Measurement(wrenches, plant.foot_cops(wrenches, sites=sites), sites, center, observation)


class NativeSensors:
    """:func:`measure` in one compiled call (``dbfc_native.Sensors``) on a native-backend env."""

    def __init__(self, env: DBFCEnv) -> None:
        plant = env.plant
        self._model, self._data = plant.model, plant.data
        self._n_feet = len(env.sole_frames)
        self.engine = native_module().Sensors(
            env.robot.engine,
            plant.data,
            plant.root_body,
            env.torso_body,
            plant.foot_bodies,
            plant.site_ids,
            env.sole_frames,
            env.nominal_joint_positions,
            env.robot.weight,
        )
        """The compiled sensors (views of the plant's MjData)."""

    def __call__(self, env: DBFCEnv) -> Measurement:
        mujoco.mj_rnePostConstraint(self._model, self._data)
        n = self._n_feet
        size = self.engine.observation_size
        out = Measurement(np.empty((n, 6)), np.empty((n, 3)), np.empty((n, 3)), np.empty(3), np.empty(size))
        self.engine.measure(*out)
        return out


def make_sensors(env: DBFCEnv) -> Callable[[DBFCEnv], Measurement]:
    """The env's sensor: :class:`NativeSensors` on the native backend, else :func:`measure`."""
    return NativeSensors(env) if env.robot.backend == "native" else measure
