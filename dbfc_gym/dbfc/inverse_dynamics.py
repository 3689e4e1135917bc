"""DBFC floating-base inverse dynamics, eq (19)-(20), with VMC tasks (22) and swing feet (35).

With the desired contact wrenches F̂ fixed by the contact QP, z = [q̈; τ] solves

    [M  -S] [q̈]   [ -N + J_cᵀ F̂ - Σ J_taskᵀ W_task ]
    [J   0] [τ ] = [ P̈_des - J̇ q̇                   ]          G z = f      (19), (22), (35)

by the weighted pseudo-inverse z = (GᵀG + W)⁻¹ Gᵀ f (20). J stacks the Jacobians of every
constrained foot: supporting contacts (P̈_des = 0) and, in single support, the swing foot with its
trajectory's acceleration (35).

Solving (20) as written means a (nv + na)-square system (52 x 52 here). With W = diag(W_q, w_τ I)
(W_q diagonal) the τ block of the normal equations is diagonal, -M_j q̈ + (1 + w_τ) τ = -f_j
(M_j = M[6:, :], f_j the joint rows of f), so τ is eliminated exactly and q̈ solves the nv x nv
Schur complement

    (M_bᵀ M_b + γ M_jᵀ M_j + Jᵀ J + W_q) q̈ = M_bᵀ f_b + γ M_jᵀ f_j + Jᵀ f_c + W_q q̈_ref,
    τ = (M_j q̈ - f_j) / (1 + w_τ),   γ = w_τ/(1 + w_τ)

(M_b = M[:6, :], f_b the base rows, f_c the foot rows): the same z as (20), about 4x cheaper.

Beyond the paper, a posture reference: (20) is the minimum of ||G z - f||² + ||z - z_ref||²_W, the
paper's with z_ref = 0. Where G leaves q̈ free (the null space of the base and foot rows: the upper
body's joints when both feet are planted), q̈ then tracks q̈_ref = K_p (q_des - q) - K_d q̇ on the
joints of a :class:`PostureReference` instead of staying at zero: a torso pushed above the waist
is held upright by the contact wrenches' own joint torques, not only by eq (25)'s feedback, which
the contact QP does not see.

Sign of the task term: W_task is the wrench the robot exerts at the task point (see
:class:`~dbfc_gym.dbfc.command.TaskWrench`); the ground supplies it through eq (21), and its reaction
-W_task acts on the robot, hence the minus. (The paper prints a plus, which contradicts eq (21):
it would make the lifting controller of eq (31) push the bucket down.) The joints then produce
+J_jointᵀ W_task, the Jacobian-transpose law of virtual model control.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from scipy.linalg import lapack

from dbfc_gym.errors import ConfigurationError


@dataclass(frozen=True)
class PostureReference:
    """Joints whose q̈ eq (20) pulls toward q̈_ref = K_p (q_des - q) - K_d q̇ (module docstring).

    Attributes:
        joints: names of the actuated joints held (q_des: eq (25)'s targets).
        weight: their W_q as a multiple of the controller's ``qdd_weight`` [-]: the other dofs keep
            q̈_ref = 0 at ``qdd_weight``, so this sets how much of the null space the reference takes.
        kp: K_p [1/s²]; kd: K_d [1/s].
    """

    joints: tuple[str, ...]
    weight: float = 10.0
    kp: float = 100.0
    kd: float = 20.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", tuple(self.joints))
        if not self.joints or len(set(self.joints)) != len(self.joints):
            raise ConfigurationError(f"posture joints must be distinct names, at least one: {self.joints}")
        values = (self.weight, self.kp, self.kd)
        if not all(np.isfinite(values)) or self.weight <= 0.0 or self.kp < 0.0 or self.kd < 0.0:
            raise ConfigurationError(f"posture weight must be > 0 and kp, kd >= 0 (finite), got {values}")

    @classmethod
    def of(cls, fields: Mapping[str, Any], joints: Sequence[str]) -> PostureReference:
        """The reference of ``fields`` (a dict of this class's fields, as an env kwarg gives them),
        on ``joints`` unless they name their own."""
        if unknown := set(fields) - {f.name for f in dataclasses.fields(cls)}:
            raise ConfigurationError(f"posture: unknown fields {sorted(unknown)} of PostureReference")
        return cls(**{"joints": tuple(joints), **fields})

    def acceleration(self, q: np.ndarray, qd: np.ndarray, q_des: np.ndarray, dofs: Sequence[int]) -> np.ndarray:
        """q̈_ref (nv,) [rad/s²]: the PD on the joint dofs ``dofs`` (joint positions ``q``, velocities
        ``qd`` and targets ``q_des`` indexed by joint, dof = 6 + joint), zero elsewhere."""
        joints = np.asarray(dofs) - 6
        ref = np.zeros(6 + len(q))
        ref[dofs] = self.kp * (q_des[joints] - q[joints]) - self.kd * qd[joints]
        return ref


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
        qdd_weight: diagonal W_q of W on q̈ in eq (20), a scalar or (nv,): damps internal motions
            of the free limbs (toward q̈_ref, zero unless given to :meth:`solve`).
        tau_weight: diagonal of W on τ.
    """

    def __init__(self, nv: int, qdd_weight: float | np.ndarray = 1e-6, tau_weight: float = 1e-8) -> None:
        self.nv = nv
        self.na = nv - 6
        w_q = np.broadcast_to(np.asarray(qdd_weight, dtype=float), (nv,))
        self.regularization = np.concatenate([w_q, np.full(self.na, tau_weight)])

    def solve(
        self,
        M: np.ndarray,
        N: np.ndarray,
        J: np.ndarray,
        drift: np.ndarray,
        foot_acceleration: np.ndarray,
        contact_force: np.ndarray,
        qdd_reference: np.ndarray | None = None,
    ) -> InverseDynamicsSolution:
        """Solve eq (20).

        Args:
            M: mass matrix (nv x nv).
            N: bias forces (nv,).
            J: stacked Jacobians of constrained feet (k x nv), rows [linear; angular] per foot.
            drift: J̇ q̇ of those feet (k,).
            foot_acceleration: P̈_des (k,): zero for supports, the swing trajectory's for eq (35).
            contact_force: J_cᵀ F̂ - Σ J_taskᵀ W_task (nv,), the generalised external forces.
            qdd_reference: q̈_ref (nv,) of the posture term, or None (zero: the paper's (20)).
        """
        nv = self.nv
        tau_weight = self.regularization[-1]
        gamma = tau_weight / (1.0 + tau_weight)
        # X = [M_b; √γ M_j; J] and y = [f_b; √γ f_j; f_c] give A = XᵀX + w_q I, rhs = Xᵀy.
        sqrt_gamma = np.sqrt(gamma)
        X = np.empty((nv + J.shape[0], nv))
        X[:6] = M[:6]
        np.multiply(M[6:], sqrt_gamma, out=X[6:nv])
        X[nv:] = J
        f_joint = contact_force[6:] - N[6:]
        y = np.concatenate([contact_force[:6] - N[:6], sqrt_gamma * f_joint, foot_acceleration - drift])
        A = X.T @ X
        w_q = self.regularization[:nv]
        A.ravel()[:: nv + 1] += w_q
        factor, info = lapack.dpotrf(A)  # Cholesky: A is SPD by construction (w_q > 0)
        if info != 0:
            raise np.linalg.LinAlgError(f"eq (20) system is not positive definite (LAPACK info {info})")
        rhs = X.T @ y
        pull = 0.0 if qdd_reference is None else w_q * qdd_reference
        qdd, _ = lapack.dpotrs(factor, rhs + pull)
        # The normal equations have cond(A) ~ 1e10: one step of iterative refinement on their
        # residual brings τ from ~1e-7 to ~1e-11 of the exact solution (and the compiled step,
        # which does the same, to within 1e-9 of this one).
        correction, _ = lapack.dpotrs(factor, X.T @ (y - X @ qdd) - w_q * qdd + pull)
        qdd += correction
        joint_rows = M[6:] @ qdd - f_joint
        tau = joint_rows / (1.0 + tau_weight)
        # G z - f: base and foot rows are rows of X q̈ - y; joint rows are γ (M_j q̈ - f_j).
        r = X @ qdd - y
        r[6:nv] = gamma * joint_rows
        return InverseDynamicsSolution(qdd, tau, float(np.sqrt(r @ r)))

    def solve_dense(
        self,
        M: np.ndarray,
        N: np.ndarray,
        J: np.ndarray,
        drift: np.ndarray,
        foot_acceleration: np.ndarray,
        contact_force: np.ndarray,
        qdd_reference: np.ndarray | None = None,
    ) -> InverseDynamicsSolution:
        """Eq (20) exactly as printed, z = (GᵀG + W)⁻¹ (Gᵀ f + W z_ref) with z_ref = [q̈_ref; 0]:
        the reference for :meth:`solve`."""
        nv, k = self.nv, J.shape[0]
        G = np.zeros((nv + k, nv + self.na))
        G[:nv, :nv] = M
        G[6:nv, nv:] = -np.eye(self.na)
        G[nv:, :nv] = J
        f = np.concatenate([contact_force - N, foot_acceleration - drift])
        z_ref = np.zeros(nv + self.na)
        if qdd_reference is not None:
            z_ref[:nv] = qdd_reference
        W = self.regularization
        z = np.linalg.solve(G.T @ G + np.diag(W), G.T @ f + W * z_ref)
        return InverseDynamicsSolution(z[:nv], z[nv:], float(np.linalg.norm(G @ z - f)))
