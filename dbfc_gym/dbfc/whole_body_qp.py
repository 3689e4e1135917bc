"""The joint constrained QP of eq (18): q̈, τ and F in one problem, with torque limits.

    min  q̈ᵀ W_q q̈ + τᵀ W_τ τ + Fᵀ W_F F
    s.t. M q̈ - S τ - J_cᵀ F = -N - Σ J_taskᵀ W_task         (16) with the VMC reaction (22)
         J q̈ = P̈_des - J̇ q̇                                   (17)
         K F = u                                            (1), (21)
         B F <= c,  |τ| <= τ_max  [, A_k F ∈ SOC(3)]          (8), actuator limits [, (11)]

If K F = u cannot hold under the constraints, it moves into the cost as in eq (14). Slower than
the two-stage DBFC (contact QP, then eq (20)) but it respects torque limits instead of clipping.
"""

from __future__ import annotations

import numpy as np

from dbfc_gym.dbfc.contact_qp import ContactPath, ContactSolution, ContactWrenchQP, contact_solution, equal_load_share
from dbfc_gym.dbfc.inverse_dynamics import InverseDynamicsSolution
from dbfc_gym.dbfc.problem import DBFCProblem
from dbfc_gym.dbfc.qp_solvers import QPSolver, make_solver


class WholeBodyQP:
    """Solver of eq (18).

    Args:
        contact_qp: supplies W_F, Q and the tolerance (shared with the two-stage method so the
            two are comparable).
        torque_limit: τ_max (na,) [N·m].
        solver: back-end name or object (``"clarabel"`` by default).
        qdd_weight, tau_weight: diagonals of W_q and W_τ.
    """

    def __init__(
        self,
        contact_qp: ContactWrenchQP,
        torque_limit: np.ndarray,
        solver: str | QPSolver = "clarabel",
        qdd_weight: float = 1e-6,
        tau_weight: float = 1e-8,
    ) -> None:
        self.contact_qp = contact_qp
        self.torque_limit = np.asarray(torque_limit, dtype=float)
        self.solver: QPSolver = make_solver(solver) if isinstance(solver, str) else solver
        self.qdd_weight = qdd_weight
        self.tau_weight = tau_weight

    def solve(
        self, M: np.ndarray, N: np.ndarray, problem: DBFCProblem
    ) -> tuple[ContactSolution, InverseDynamicsSolution]:
        """Solve eq (18) for the mass matrix ``M``, bias forces ``N`` and the ``problem`` (its
        contact model K, u, B, c, cones, the supports' Jacobians J_c, the foot constraints J, J̇q̇,
        P̈_des of eq (17) and the task forces Σ J_taskᵀ W_task)."""
        K, u, B, c, cones = problem.K, problem.u, problem.B, problem.c, problem.cones
        J_contact, J, drift = problem.J_contact, problem.J, problem.drift
        foot_acceleration, task_force = problem.foot_acceleration, problem.task_force
        nv = M.shape[0]
        na = nv - 6
        nf = K.shape[1]
        n = nv + na + nf
        iq, it, iF = slice(0, nv), slice(nv, nv + na), slice(nv + na, n)

        dyn = np.zeros((nv, n))
        dyn[:, iq] = M
        dyn[6:, it] = -np.eye(na)
        dyn[:, iF] = -J_contact.T
        kin = np.zeros((J.shape[0], n))
        kin[:, iq] = J
        com = np.zeros((6, n))
        com[:, iF] = K
        A_eq_base = np.vstack([dyn, kin])
        b_eq_base = np.concatenate([-N - task_force, foot_acceleration - drift])

        A_in = np.zeros((len(c) + 2 * na, n))
        A_in[: len(c), iF] = B
        A_in[len(c) : len(c) + na, it] = np.eye(na)
        A_in[len(c) + na :, it] = -np.eye(na)
        b_in = np.concatenate([c, self.torque_limit, self.torque_limit])
        cone_rows = []
        for A_k in cones:
            row = np.zeros((3, n))
            row[:, iF] = A_k
            cone_rows.append(row)

        diag = np.concatenate(
            [np.full(nv, self.qdd_weight), np.full(na, self.tau_weight), self.contact_qp.weight_diagonal(nf)]
        )
        H = 2.0 * np.diag(diag)
        result = self.solver.solve(
            H, np.zeros(n), np.vstack([A_eq_base, com]), np.concatenate([b_eq_base, u]), A_in, b_in, cone_rows
        )
        path = ContactPath.QP
        if not (result.ok and np.linalg.norm(K @ result.x[iF] - u) <= 1e-4 * max(1.0, np.linalg.norm(u))):
            Q = self.contact_qp.residual_weights
            H[iF, iF] += 2.0 * (K.T * Q) @ K
            g = np.zeros(n)
            g[iF] = -2.0 * (K.T * Q) @ u
            result = self.solver.solve(H, g, A_eq_base, b_eq_base, A_in, b_in, cone_rows)
            path = ContactPath.LEAST_SQUARES
        x = result.x
        if not (result.ok and np.all(np.isfinite(x))):
            path = ContactPath.FAILED
            x = np.zeros(n)
            x[iF] = equal_load_share(u, nf // 6)
        contact = contact_solution(x[iF], path, result.status, K, u, B, c)
        dynamics = InverseDynamicsSolution(x[iq], x[it], float(np.linalg.norm(A_eq_base @ x - b_eq_base)))
        return contact, dynamics
