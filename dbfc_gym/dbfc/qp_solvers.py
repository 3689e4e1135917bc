"""Dense QP / SOCP back-ends behind one interface, selectable by name.

Every solver answers

    min_x ½ xᵀ H x + gᵀ x   s.t.   A_eq x = b_eq,   A_in x <= b_in,   A_k x ∈ SOC(3) for each cone k

- ``"daqp"``: DAQP, a dense dual active-set solver; the fastest here (~10 µs for the 12-variable
  contact QP). Linear constraints only.
- ``"clarabel"``: Clarabel, an interior-point conic solver; handles the exact friction cone (11).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import NamedTuple, Protocol

import clarabel
import daqp
import numpy as np
from scipy import sparse

from dbfc_gym.errors import ConfigurationError


class QPResult(NamedTuple):
    """What a solver returns: the primal solution, whether it is optimal, the solver's status."""

    x: np.ndarray
    ok: bool
    status: str


class QPSolver(Protocol):
    """Interface of a QP back-end (see module docstring)."""

    name: str
    supports_cones: bool

    def solve(
        self,
        H: np.ndarray,
        g: np.ndarray,
        A_eq: np.ndarray,
        b_eq: np.ndarray,
        A_in: np.ndarray,
        b_in: np.ndarray,
        cones: Sequence[np.ndarray] = (),
    ) -> QPResult: ...


_DAQP_STATUS = {
    1: "optimal",
    2: "soft_optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration_limit",
    -5: "nonconvex",
    -6: "initial_point_infeasible",
}


class DaqpSolver:
    """DAQP (dense dual active-set). Equalities are passed as constraints with sense 5."""

    name = "daqp"
    supports_cones = False

    def solve(self, H, g, A_eq, b_eq, A_in, b_in, cones=()) -> QPResult:
        if len(cones):
            raise ConfigurationError("daqp handles linear constraints only: use solver='clarabel' for cones")
        n_eq = len(b_eq)
        A = np.concatenate([A_eq, A_in]) if n_eq else A_in
        upper = np.concatenate([b_eq, b_in])
        lower, sense = _daqp_pattern(n_eq, len(b_in))
        lower = lower.copy()
        lower[:n_eq] = b_eq
        x, _, flag, _ = daqp.solve(H, g, A, upper, lower, sense)
        return QPResult(np.asarray(x), flag in (1, 2), _DAQP_STATUS.get(flag, f"flag_{flag}"))


@lru_cache(maxsize=16)
def _daqp_pattern(n_eq: int, n_in: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower bounds (-inf on inequalities) and sense flags (5 = equality) for DAQP."""
    lower = np.full(n_eq + n_in, -1e30)
    sense = np.zeros(n_eq + n_in, dtype=np.int32)
    sense[:n_eq] = 5
    return lower, sense


class ClarabelSolver:
    """Clarabel (interior point); P is passed as its upper triangle in CSC form."""

    name = "clarabel"
    supports_cones = True

    def __init__(self) -> None:
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False
        self.settings.presolve_enable = False
        # The least-squares fallback (14) is flat along the null space of K (curvature ~ W):
        # default tolerances stop up to a newton away from DAQP's optimum there.
        for tol in ("tol_gap_abs", "tol_gap_rel", "tol_feas", "tol_ktratio"):
            setattr(self.settings, tol, 1e-11)

    def solve(self, H, g, A_eq, b_eq, A_in, b_in, cones=()) -> QPResult:
        blocks = [A_eq, A_in, *[-c for c in cones]]
        A = sparse.csc_matrix(np.vstack([b for b in blocks if len(b)]))
        b = np.concatenate([b_eq, b_in, np.zeros(3 * len(cones))])
        cone_list = []
        if len(b_eq):
            cone_list.append(clarabel.ZeroConeT(len(b_eq)))
        if len(b_in):
            cone_list.append(clarabel.NonnegativeConeT(len(b_in)))
        cone_list += [clarabel.SecondOrderConeT(3) for _ in cones]
        P = sparse.triu(sparse.csc_matrix(H), format="csc")
        solution = clarabel.DefaultSolver(P, np.asarray(g, dtype=float), A, b, cone_list, self.settings).solve()
        status = solution.status
        ok = status in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)
        return QPResult(np.asarray(solution.x), ok, str(status))


SOLVERS: dict[str, type] = {"daqp": DaqpSolver, "clarabel": ClarabelSolver}
"""Solver back-ends by name."""


def make_solver(name: str) -> QPSolver:
    """The solver called ``name`` (one of :data:`SOLVERS`); ConfigurationError otherwise."""
    try:
        return SOLVERS[name]()
    except KeyError:
        raise ConfigurationError(f"unknown solver {name!r}; choose one of {sorted(SOLVERS)}") from None
