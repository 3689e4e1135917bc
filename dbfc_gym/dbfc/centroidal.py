"""COM dynamics model, eq (1)-(5), with the VMC task-wrench offsets of eq (21).

With C the COM [m], P_i the contact points relative to the COM and F = [F_1; M_1; ...; F_n; M_n]
the contact wrenches (world axes, moments about each P_i),

    [D_1]       ( m C̈ + F_g + Σ F_task          )
    [D_2] F  =  ( L̇ + Σ (P^j - C) × F_task + M_task )          i.e.  K F = u      (5)

with D_1 = [I 0 I 0 ...] (2) and D_2 = [(P_1)× I (P_2)× I ...] (3). F_g = -m g is the weight
carried by the contacts (+m·9.81 along z for gravity along -z).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from dbfc_gym.spatial import cross


def centroidal_matrix(contact_points: Sequence[np.ndarray], com: np.ndarray) -> np.ndarray:
    """K = [D_1; D_2] of eq (1)-(3), 6 x 6n for n contacts at world points ``contact_points`` [m]."""
    r = np.asarray(contact_points) - com
    n = len(r)
    K = _identity_blocks(n).copy()
    # (P_i - C)× = [[0, -r_z, r_y], [r_z, 0, -r_x], [-r_y, r_x, 0]] in rows 3-5, columns 6i..6i+2.
    blocks = K.reshape(6, n, 6)
    blocks[3, :, 1] = -r[:, 2]
    blocks[3, :, 2] = r[:, 1]
    blocks[4, :, 0] = r[:, 2]
    blocks[4, :, 2] = -r[:, 0]
    blocks[5, :, 0] = -r[:, 1]
    blocks[5, :, 1] = r[:, 0]
    return K


@lru_cache(maxsize=8)
def _identity_blocks(n: int) -> np.ndarray:
    """The constant part of K for n contacts: the identity blocks of D_1 and D_2."""
    K = np.zeros((6, 6 * n))
    for i in range(n):
        K[0:3, 6 * i : 6 * i + 3] = np.eye(3)
        K[3:6, 6 * i + 3 : 6 * i + 6] = np.eye(3)
    return K


def centroidal_target(
    mass: float,
    gravity: np.ndarray,
    com: np.ndarray,
    com_acceleration: np.ndarray,
    angular_momentum_rate: np.ndarray,
    task_points: Sequence[np.ndarray] = (),
    task_wrenches: Sequence[np.ndarray] = (),
) -> np.ndarray:
    """u of eq (5) with the task offsets of eq (21).

    Args:
        mass: m [kg].
        gravity: g vector [m/s²] (e.g. (0, 0, -9.81)); F_g = -m g.
        com: C [m].
        com_acceleration: C̈_des [m/s²].
        angular_momentum_rate: L̇_des [N·m].
        task_points: P^j, world points of application [m].
        task_wrenches: W_task^j = [F_task; M_task] [N, N·m].

    Returns:
        u (6,) [N, N·m]: the total wrench the contacts must apply, moment about the COM.
    """
    u = np.empty(6)
    u[0:3] = mass * (np.asarray(com_acceleration) - gravity)
    u[3:6] = angular_momentum_rate
    for p, w in zip(task_points, task_wrenches, strict=True):
        u[0:3] += w[0:3]
        u[3:6] += cross(np.asarray(p) - com, w[0:3]) + w[3:6]
    return u
