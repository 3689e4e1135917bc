"""DBFC floating-base inverse dynamics, eq (19)-(20), with VMC tasks (22) and swing feet (35).

With the desired contact wrenches F̂ fixed by the contact QP, z = [q̈; τ] solves

    [M  -S] [q̈]   [ -N + J_cᵀ F̂ - Σ J_taskᵀ W_task ]
    [J   0] [τ ] = [ P̈_des - J̇ q̇                   ]          G z = f      (19), (22), (35)

by the weighted pseudo-inverse z = (GᵀG + W)⁻¹ Gᵀ f (20). J stacks the Jacobians of every
constrained foot: supporting contacts (P̈_des = 0) and, in single support, the swing foot with its
trajectory's acceleration (35).

Sign of the task term: W_task is the wrench the robot exerts at the task point (see
:class:`~dbfc_gym.command.TaskWrench`); the ground supplies it through eq (21), and its reaction
-W_task acts on the robot, hence the minus. (The paper prints a plus, which contradicts eq (21):
it would make the lifting controller of eq (31) push the bucket down.) The joints then produce
+J_jointᵀ W_task, the Jacobian-transpose law of virtual model control.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.linalg import cho_factor, cho_solve


class InverseDynamicsSolution(NamedTuple):
    """z = [q̈; τ_ff] of eq (20) and how well it satisfies G z = f.

    Attributes:
        qdd: q̈ (nv,) [m/s², rad/s²] in Pinocchio's velocity convention.
        tau: τ_ff (na,) [N·m], feed-forward joint torques.
        residual: ||G z - f|| [N·m, m/s² mixed]: nonzero only through the regularisation W.
    """

    qdd: np.ndarray
    tau: np.ndarray
    residual: float


class DBFCInverseDynamics:
    """Pre-allocated solver of eq (19)-(20) for a fixed number of dofs.

    Args:
        nv: velocity dimension (6 + na).
        qdd_weight: diagonal of W on q̈ in eq (20): damps internal motions of the free limbs.
        tau_weight: diagonal of W on τ.
    """

    def __init__(self, nv: int, qdd_weight: float = 1e-4, tau_weight: float = 1e-6) -> None:
        self.nv = nv
        self.na = nv - 6
        self.regularization = np.concatenate([np.full(nv, qdd_weight), np.full(self.na, tau_weight)])

    def solve(
        self,
        M: np.ndarray,
        N: np.ndarray,
        J: np.ndarray,
        drift: np.ndarray,
        foot_acceleration: np.ndarray,
        contact_force: np.ndarray,
    ) -> InverseDynamicsSolution:
        """Solve eq (20).

        Args:
            M: mass matrix (nv x nv).
            N: bias forces (nv,).
            J: stacked Jacobians of constrained feet (k x nv), rows [linear; angular] per foot.
            drift: J̇ q̇ of those feet (k,).
            foot_acceleration: P̈_des (k,): zero for supports, the swing trajectory's for eq (35).
            contact_force: J_cᵀ F̂ - Σ J_taskᵀ W_task (nv,), the generalised external forces.
        """
        nv, k = self.nv, J.shape[0]
        G = np.zeros((nv + k, nv + self.na))
        G[:nv, :nv] = M
        G[6:nv, nv:] = -np.eye(self.na)
        G[nv:, :nv] = J
        f = np.empty(nv + k)
        f[:nv] = contact_force - N
        f[nv:] = foot_acceleration - drift
        A = G.T @ G
        A[np.diag_indices_from(A)] += self.regularization
        z = cho_solve(cho_factor(A, check_finite=False), G.T @ f, check_finite=False)
        return InverseDynamicsSolution(z[:nv], z[nv:], float(np.linalg.norm(G @ z - f)))
