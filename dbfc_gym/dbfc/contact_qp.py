"""Desired contact wrenches F̂ from the COM dynamics: the QP of eq (6)-(8) and its fallbacks.

    F̂ = argmin_F Fᵀ W F   s.t.  K F = u  (7),  B F <= c  (8)                          (6)

- single support: K is 6 x 6 and invertible, F̂ = K⁻¹ u directly when it satisfies B F <= c;
- when K F = u and B F <= c cannot hold together (a large push), the constrained least squares

    F̂ = argmin_F (K F - u)ᵀ Q (K F - u) + Fᵀ W F   s.t.  B F <= c                    (14)-(15)

  always has a solution (Q = I in the paper; here a diagonal weight on [force; moment] rows);
- should a solver still fail, each contact carries an equal share of the vertical load and the
  solution says so: no NaN ever leaves this module.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum
from typing import NamedTuple

import numpy as np

from dbfc_gym.dbfc.qp_solvers import QPSolver, make_solver


class ContactPath(str, Enum):
    """Which branch produced F̂."""

    DIRECT = "single_support_direct"
    """Single support: F̂ = K⁻¹ u, feasible."""
    QP = "qp"
    """Eq (6)-(8): K F = u held exactly."""
    LEAST_SQUARES = "least_squares"
    """Eq (14)-(15): K F = u infeasible under the constraints; the closest feasible F̂."""
    FAILED = "failed"
    """Every solver failed: equal vertical load share (never NaN)."""


class ContactSolution(NamedTuple):
    """The result of the contact-wrench optimisation.

    Attributes:
        wrenches: F̂ as (n_contacts, 6) rows [F_x, F_y, F_z, M_x, M_y, M_z] [N, N·m], world axes,
            moments about each contact frame origin.
        path: the branch taken (:class:`ContactPath`).
        status: the solver's own status string.
        residual: ||K F̂ - u|| [N, N·m mixed].
        violation: max(B F̂ - c, 0) over the linear constraints [N, N·m mixed].
    """

    wrenches: np.ndarray
    path: ContactPath
    status: str
    residual: float
    violation: float


class ContactWrenchQP:
    """Solver of eq (6)-(15) for any number of contacts.

    Args:
        solver: back-end name (``"daqp"`` or ``"clarabel"``) or a solver object.
        weights: diagonal of the per-contact W block (6,) [1/N², 1/(N·m)²]; scale-free for eq (6),
            and small so that it only regularises eq (14).
        residual_weights: diagonal of Q in eq (14) on [force; moment] rows.
        tolerance: feasibility tolerance for the direct single-support solution and the residual
            below which the QP path counts as exact.
    """

    def __init__(
        self,
        solver: str | QPSolver = "daqp",
        weights: Sequence[float] = (1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3),
        residual_weights: Sequence[float] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
        tolerance: float = 1e-6,
    ) -> None:
        self.solver: QPSolver = make_solver(solver) if isinstance(solver, str) else solver
        self.weights = np.asarray(weights, dtype=float)
        self.residual_weights = np.asarray(residual_weights, dtype=float)
        self.tolerance = float(tolerance)
        self._weights_by_size: dict[int, np.ndarray] = {}
        self._hessians: dict[int, np.ndarray] = {}

    def solve(
        self,
        K: np.ndarray,
        u: np.ndarray,
        B: np.ndarray,
        c: np.ndarray,
        cones: Sequence[np.ndarray] = (),
    ) -> ContactSolution:
        """F̂ for K F = u (5) under B F <= c (8) and, optionally, second-order cones A_k F ∈ SOC(3).

        Args:
            K: 6 x 6n centroidal matrix.
            u: (6,) centroidal target.
            B, c: linear inequality rows over all 6n wrench components.
            cones: (3 x 6n) matrices of the exact friction cone (11), empty for the pyramid.
        """
        n = K.shape[1]
        W = self.weight_diagonal(n)
        if n == 6:
            F = np.linalg.solve(K, u)
            if (B @ F - c).max() <= self.tolerance and _in_cones(cones, F, self.tolerance):
                return contact_solution(F, ContactPath.DIRECT, "direct", K, u, B, c)
        else:
            result = self.solver.solve(self._hessians[n], np.zeros(n), K, u, B, c, cones)
            if result.ok:
                solution = contact_solution(result.x, ContactPath.QP, result.status, K, u, B, c)
                if solution.residual <= self.tolerance * max(1.0, np.sqrt(u @ u)):
                    return solution
        KtQ = K.T * self.residual_weights
        H = 2.0 * (KtQ @ K + np.diag(W))
        result = self.solver.solve(H, -2.0 * KtQ @ u, np.zeros((0, n)), np.zeros(0), B, c, cones)
        if result.ok and np.all(np.isfinite(result.x)):
            return contact_solution(result.x, ContactPath.LEAST_SQUARES, result.status, K, u, B, c)
        return contact_solution(equal_load_share(u, n // 6), ContactPath.FAILED, result.status, K, u, B, c)

    def weight_diagonal(self, n: int) -> np.ndarray:
        """diag(W) for n wrench components (n/6 contacts); caches the Hessian 2W of eq (6)."""
        if n not in self._weights_by_size:
            self._weights_by_size[n] = np.tile(self.weights, n // 6)
            self._hessians[n] = 2.0 * np.diag(self._weights_by_size[n])
        return self._weights_by_size[n]


def contact_solution(
    F: np.ndarray, path: ContactPath, status: str, K: np.ndarray, u: np.ndarray, B: np.ndarray, c: np.ndarray
) -> ContactSolution:
    """Package F̂ (6n,) with its residual ||K F̂ - u|| and constraint violation."""
    violation = max(float((B @ F - c).max()), 0.0) if len(c) else 0.0
    r = K @ F - u
    return ContactSolution(F.reshape(-1, 6), path, status, float(np.sqrt(r @ r)), violation)


def equal_load_share(u: np.ndarray, n_contacts: int) -> np.ndarray:
    """The last-resort F̂ (6n,): each contact carries an equal share of the vertical load u_z."""
    F = np.zeros(6 * n_contacts)
    F[2::6] = max(u[2], 0.0) / n_contacts
    return F


def _in_cones(cones: Sequence[np.ndarray], F: np.ndarray, tol: float) -> bool:
    """Whether A_k F ∈ SOC(3) (||s[1:]|| <= s[0]) for every cone, to ``tol``."""
    for A in cones:
        s = A @ F
        if np.linalg.norm(s[1:]) > s[0] + tol:
            return False
    return True
