"""Small spatial-algebra helpers, the yaw conventions and standard gravity."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

GRAVITY = 9.81
"""Standard gravity |g| [m/s²]: MJCF's and Pinocchio's default, for models that take a scalar g."""


def skew(r: np.ndarray) -> np.ndarray:
    """Left cross-product matrix r× of eq (3), with (r×) x = r × x."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors; np.cross costs ~10x more on single vectors (axis handling)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def rotation_error(target: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """log(R_des Rᵀ) (3,) [rad]: the rotation vector that turns ``rotation`` R into ``target`` R_des
    (world axes). R_des Rᵀ in floats, each entry summed in index order: the compiled laws (Eigen's
    3 x 3 product, no fused multiply-adds) round it the same, bit for bit, where numpy's matmul
    may fuse them (OpenBLAS), which makes its last bits depend on the machine."""
    a, b = np.asarray(target, dtype=float).tolist(), np.asarray(rotation, dtype=float).tolist()
    product = [[a[i][0] * b[j][0] + a[i][1] * b[j][1] + a[i][2] * b[j][2] for j in range(3)] for i in range(3)]
    return pin.log3(np.array(product))


def yaw_rotation(yaw: float) -> np.ndarray:
    """3 x 3 rotation by ``yaw`` [rad] about the world z axis; its top-left 2 x 2 block rotates the
    horizontal plane."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def yaw_rotations(yaws: np.ndarray) -> np.ndarray:
    """:func:`yaw_rotation` of each of K yaws [rad] at once, (K, 3, 3)."""
    yaws = np.asarray(yaws, dtype=float).reshape(-1)
    c, s = np.cos(yaws), np.sin(yaws)
    R = np.zeros((len(yaws), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def yaw_of(rotation: np.ndarray) -> float:
    """Heading [rad] of a rotation matrix: the angle of its x axis projected on the horizontal."""
    return math.atan2(rotation[1, 0], rotation[0, 0])
