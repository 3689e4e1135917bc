"""The paper's feedback laws that generate DBFC commands.

- :func:`com_pd`: COM PD, eq (24), with the trajectory terms of eq (34);
- :func:`angular_momentum_damping`: L̇_des = -K L (Section VI);
- :func:`torso_posture_pd`: the virtual torso torque of eq (26).

The joint feedback of eq (25) is part of the DBFC step itself
(:func:`dbfc_gym.dbfc.controller.joint_feedback`).
"""

from __future__ import annotations

import numpy as np

from dbfc_gym.spatial import rotation_error


def com_pd(
    com: np.ndarray,
    com_velocity: np.ndarray,
    com_target: np.ndarray,
    kp: float | np.ndarray,
    kd: float | np.ndarray,
    velocity_target: np.ndarray | None = None,
    acceleration_target: np.ndarray | None = None,
) -> np.ndarray:
    """C̈_des = C̈(t) + K_p (C(t) - C) + K_d (Ċ(t) - Ċ), eq (34); eq (24) with Ċ(t) = C̈(t) = 0.

    Eq (24) is printed as -K_p (C_des - C); the sign that makes it a stable PD is used here.

    Args:
        com, com_velocity: C [m], Ċ [m/s].
        com_target: C_des or C(t) [m].
        kp, kd: K_p [1/s²], K_d [1/s], scalars or per axis (3,).
        velocity_target: Ċ(t) [m/s]; zero by default.
        acceleration_target: C̈(t) [m/s²]; zero by default.

    Returns:
        C̈_des [m/s²].
    """
    acc = kp * (np.asarray(com_target) - com)
    if acceleration_target is not None:
        acc = np.asarray(acceleration_target) + acc
    if velocity_target is None:
        return acc - kd * np.asarray(com_velocity)
    return acc + kd * (np.asarray(velocity_target) - com_velocity)


def angular_momentum_damping(angular_momentum: np.ndarray, gain: float | np.ndarray) -> np.ndarray:
    """L̇_des = -K L [N·m] (Section VI): dissipates centroidal angular momentum L [N·m·s], K [1/s]."""
    return -np.asarray(gain) * np.asarray(angular_momentum)


def torso_posture_pd(
    rotation: np.ndarray,
    angular_velocity: np.ndarray,
    rotation_target: np.ndarray,
    kp: float | np.ndarray,
    kd: float | np.ndarray,
) -> np.ndarray:
    """M_torso = K_p (θ_des - θ) - K_d θ̇ [N·m], eq (26), world axes.

    The orientation error θ_des - θ is the rotation vector log(R_des Rᵀ) [rad] (exact for any
    size, equal to the angle difference for a single axis); θ̇ is the torso's angular velocity
    [rad/s]. K_p [N·m/rad], K_d [N·m·s/rad] (the paper used 150 and 150).
    """
    return kp * rotation_error(rotation_target, rotation) - kd * np.asarray(angular_velocity)
