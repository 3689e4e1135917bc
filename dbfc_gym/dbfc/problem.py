"""The DBFC problem at one state: what the contact QP and the inverse dynamics share (stage 1 of
the step, built by :meth:`~dbfc_gym.dbfc.controller.DBFCController.formulate`)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class DBFCProblem(NamedTuple):
    """Everything the contact QP and the inverse dynamics need at one state (stage 1's output).

    Attributes:
        names: supporting contacts, in the order of F's blocks.
        K, u: eq (5) with the task offsets (21).
        B, c: eq (8); cones: (3 x 6n) rows of the exact friction cone (11), or empty.
        J_contact: Jacobians of the supports (6n x nv), F̂'s generalised-force map J_cᵀ.
        J, drift, foot_acceleration: every constrained foot of eq (19)/(35): J, J̇q̇, P̈_des.
        task_force: Σ J_taskᵀ W_task (nv,).
        qdd_reference: q̈_ref (nv,) of eq (20)'s posture term, or None (the paper's: zero).
    """

    names: tuple[str, ...]
    K: np.ndarray
    u: np.ndarray
    B: np.ndarray
    c: np.ndarray
    cones: list[np.ndarray]
    J_contact: np.ndarray
    J: np.ndarray
    drift: np.ndarray
    foot_acceleration: np.ndarray
    task_force: np.ndarray
    qdd_reference: np.ndarray | None = None
