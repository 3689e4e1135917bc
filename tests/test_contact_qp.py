"""Contact-wrench QP, eq (6)-(15): equality and constraints hold, paths, solvers agree, cones."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from dbfc_gym.dbfc.centroidal import centroidal_matrix, centroidal_target
from dbfc_gym.dbfc.contact import ContactSurface, foot_contacts
from dbfc_gym.dbfc.contact_qp import ContactPath, ContactWrenchQP
from dbfc_gym.errors import ConfigurationError
from dbfc_gym.model.robots import HUMANOID
from dbfc_gym.sim.plant import center_of_pressure
from dbfc_gym.spatial import yaw_rotation

MASS = 75.6
GRAVITY = np.array([0.0, 0.0, -9.81])
FEET = foot_contacts(HUMANOID)


def _problem(com, acc, ang, feet_xy, yaws, friction_cone=False, names=("left", "right")):
    points = [np.array([x, y, 0.0]) for x, y in feet_xy]
    K = centroidal_matrix(points, com)
    u = centroidal_target(MASS, GRAVITY, com, acc, ang)
    n = len(names)
    B_rows, c_rows, cones = [], [], []
    for i, (name, yaw) in enumerate(zip(names, yaws, strict=True)):
        B_i, c_i = FEET[name].inequalities(yaw_rotation(yaw), friction_cone)
        B = np.zeros((len(c_i), 6 * n))
        B[:, 6 * i : 6 * i + 6] = B_i
        B_rows.append(B)
        c_rows.append(c_i)
        if friction_cone:
            A = np.zeros((3, 6 * n))
            A[:, 6 * i : 6 * i + 6] = FEET[name].cone_rows(yaw_rotation(yaw))
            cones.append(A)
    return K, u, np.vstack(B_rows), np.concatenate(c_rows), cones


STANDING = dict(com=np.array([0.03, 0.0, 0.92]), feet_xy=[(0.03, 0.09), (0.03, -0.09)], yaws=[0.0, 0.0])


@pytest.mark.parametrize("solver", ["daqp", "clarabel"])
def test_double_support_meets_equality_and_constraints(solver: str) -> None:
    K, u, B, c, _ = _problem(acc=np.array([0.5, -0.2, 0.3]), ang=np.array([2.0, -3.0, 1.0]), **STANDING)
    sol = ContactWrenchQP(solver).solve(K, u, B, c)
    assert sol.path is ContactPath.QP
    assert sol.residual < 1e-6 * np.linalg.norm(u)
    assert sol.violation < 1e-6
    F = sol.wrenches
    assert F[:, 2].sum() == pytest.approx(MASS * (9.81 + 0.3), rel=1e-8)
    for wrench, (x, y) in zip(F, STANDING["feet_xy"], strict=True):
        cop = center_of_pressure(wrench, np.array([x, y, 0.0]))
        assert abs(cop[0] - x) <= 0.11 + 1e-6 and abs(cop[1] - y) <= 0.04 + 1e-6


def test_solvers_agree_on_the_optimum() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        K, u, B, c, _ = _problem(acc=rng.normal(scale=1.0, size=3), ang=rng.normal(scale=5.0, size=3), **STANDING)
        a, b = ContactWrenchQP("daqp").solve(K, u, B, c), ContactWrenchQP("clarabel").solve(K, u, B, c)
        assert a.path == b.path
        np.testing.assert_allclose(a.wrenches, b.wrenches, atol=1e-3 * np.abs(a.wrenches).max())


def test_single_support_is_solved_directly() -> None:
    com = np.array([0.03, 0.07, 0.92])
    K, u, B, c, _ = _problem(com, np.zeros(3), np.zeros(3), [(0.03, 0.09)], [0.0], names=("left",))
    sol = ContactWrenchQP().solve(K, u, B, c)
    assert sol.path is ContactPath.DIRECT
    np.testing.assert_allclose(K @ sol.wrenches.ravel(), u, atol=1e-9)
    # The COM is 2 cm inside the foot's centre line: the COP must be under the COM.
    cop = center_of_pressure(sol.wrenches[0], np.array([0.03, 0.09, 0.0]))
    np.testing.assert_allclose(cop[:2], com[:2], atol=1e-9)


def test_single_support_outside_the_foot_falls_back_to_least_squares() -> None:
    com = np.array([0.03, -0.05, 0.92])  # 14 cm beside the left foot: no feasible COP
    K, u, B, c, _ = _problem(com, np.zeros(3), np.zeros(3), [(0.03, 0.09)], [0.0], names=("left",))
    sol = ContactWrenchQP().solve(K, u, B, c)
    assert sol.path is ContactPath.LEAST_SQUARES
    assert sol.violation < 1e-6
    assert sol.residual > 1.0
    cop = center_of_pressure(sol.wrenches[0], np.array([0.03, 0.09, 0.0]))
    assert cop[1] == pytest.approx(0.09 - 0.04, abs=1e-5)  # pushed to the inner COP bound


@pytest.mark.parametrize("solver", ["daqp", "clarabel"])
def test_infeasible_push_uses_least_squares_fallback(solver: str) -> None:
    K, u, B, c, _ = _problem(acc=np.array([15.0, 0.0, 0.0]), ang=np.zeros(3), **STANDING)  # beyond μ g
    sol = ContactWrenchQP(solver).solve(K, u, B, c)
    assert sol.path is ContactPath.LEAST_SQUARES
    assert sol.violation < 1e-6
    assert np.all(np.isfinite(sol.wrenches))
    # The tangential force saturates at the pyramid: |F_x| = μ/√2 F_z on each foot.
    np.testing.assert_allclose(sol.wrenches[:, 0], 0.8 / np.sqrt(2) * sol.wrenches[:, 2], rtol=1e-4)


def test_exact_friction_cone_allows_force_the_pyramid_does_not() -> None:
    """0.7 g forward: inside the cone (μ = 0.8), outside the inscribed pyramid (μ/√2 = 0.57).

    The COM sits at sole height so that the horizontal force makes no moment about it: only
    friction limits the problem.
    """
    acc = np.array([0.7 * 9.81, 0.0, 0.0])
    low = dict(STANDING, com=np.array([0.03, 0.0, 0.0]))
    K, u, B, c, cones = _problem(acc=acc, ang=np.zeros(3), friction_cone=True, **low)
    cone = ContactWrenchQP("clarabel").solve(K, u, B, c, cones)
    assert cone.path is ContactPath.QP
    for F in cone.wrenches:
        assert np.hypot(F[0], F[1]) <= 0.8 * F[2] * (1 + 1e-6)
    K, u, B, c, _ = _problem(acc=acc, ang=np.zeros(3), **low)
    assert ContactWrenchQP("daqp").solve(K, u, B, c).path is ContactPath.LEAST_SQUARES
    with pytest.raises(ConfigurationError):
        ContactWrenchQP("daqp").solve(K, u, B, c, cones)


@settings(max_examples=150, deadline=None)
@given(
    com_xy=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
    com_z=st.floats(0.5, 1.1),
    acc=st.tuples(*[st.floats(-30.0, 30.0)] * 3),
    ang=st.tuples(*[st.floats(-300.0, 300.0)] * 3),
    yaws=st.tuples(st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)),
    stance=st.sampled_from([("left", "right"), ("left",), ("right",)]),
    solver=st.sampled_from(["daqp", "clarabel"]),
)
def test_random_problems_satisfy_constraints_or_report_fallback(com_xy, com_z, acc, ang, yaws, stance, solver) -> None:
    feet = {"left": ((0.03, 0.09), yaws[0]), "right": ((0.03, -0.09), yaws[1])}
    K, u, B, c, _ = _problem(
        np.array([*com_xy, com_z]),
        np.array(acc),
        np.array(ang),
        [feet[s][0] for s in stance],
        [feet[s][1] for s in stance],
        names=stance,
    )
    qp = ContactWrenchQP(solver)
    sol = qp.solve(K, u, B, c)
    assert np.all(np.isfinite(sol.wrenches))
    # Every one of these problems has a solution: the active-set solver never fails on them. The
    # interior-point one, at its 1e-11 tolerances, may stall on the flattest (a tension demand on
    # one foot); then the documented last resort must come out, finite.
    if sol.path is ContactPath.FAILED:
        assert solver == "clarabel"
        return
    assert sol.violation <= 1e-6 * max(1.0, np.abs(sol.wrenches).max())
    # An independent oracle (HiGHS' LP feasibility) decides which branch is right, away from the
    # boundary: K F = u holds exactly iff {K F = u, B F <= c} is feasible.
    margin = 1e-4 * max(1.0, np.linalg.norm(u))
    if _feasible(K, u, B, c - margin):
        assert sol.path in (ContactPath.QP, ContactPath.DIRECT)
    elif not _feasible(K, u, B, c + margin):
        assert sol.path is ContactPath.LEAST_SQUARES
    if sol.path in (ContactPath.QP, ContactPath.DIRECT):
        assert sol.residual <= 1e-6 * max(1.0, np.linalg.norm(u))
    else:
        # Eq (14) is optimal: no feasible F has a lower cost, e.g. the equal vertical load share
        # (feasible whenever each foot's share exceeds f_min).
        F = sol.wrenches.ravel()
        share = np.zeros_like(F)
        share[2::6] = u[2] / len(stance)
        if np.all(B @ share <= c):
            assert _ls_cost(qp, K, u, F) <= _ls_cost(qp, K, u, share) + 1e-9 * max(1.0, u @ u)


def _feasible(K: np.ndarray, u: np.ndarray, B: np.ndarray, c: np.ndarray) -> bool:
    n = K.shape[1]
    result = linprog(np.zeros(n), A_ub=B, b_ub=c, A_eq=K, b_eq=u, bounds=[(None, None)] * n, method="highs")
    return result.status == 0


def _ls_cost(qp: ContactWrenchQP, K: np.ndarray, u: np.ndarray, F: np.ndarray) -> float:
    r = K @ F - u
    return float(r @ (qp.residual_weights * r) + F @ (qp.weight_diagonal(len(F)) * F))


def test_contact_surface_validation() -> None:
    with pytest.raises(ValueError, match="mu"):
        ContactSurface.rectangle("l_sole", 0.24, 0.10, mu=0.0)
    with pytest.raises(ValueError, match="mu"):
        ContactSurface.rectangle("l_sole", 0.24, 0.10, mu=-0.5)
    with pytest.raises(ValueError, match="length"):
        ContactSurface.rectangle("l_sole", 0.0, 0.10, mu=0.8)
    with pytest.raises(ValueError, match="width"):
        ContactSurface.rectangle("l_sole", 0.24, -0.1, mu=0.8)
    with pytest.raises(ValueError):
        ContactSurface.rectangle("l_sole", 0.24, 0.10, mu=float("nan"))
    with pytest.raises(ValueError, match="inside"):
        ContactSurface("l_sole", 0.05, 0.1, -0.05, 0.05, mu=0.8)
    with pytest.raises(ValueError, match="f_min"):
        ContactSurface("l_sole", -0.1, 0.1, -0.05, 0.05, mu=0.8, f_min=-1.0)


def test_cop_rows_are_tight_at_the_foot_edge() -> None:
    """A wrench with its COP exactly on the front edge makes row (10) active, no more."""
    foot = ContactSurface("l_sole", -0.1, 0.12, -0.05, 0.05, mu=0.8, f_min=0.0)
    B, c = foot.local_inequalities()
    fz = 400.0
    wrench = np.array([0.0, 0.0, fz, 0.0, -0.12 * fz, 0.0])  # COP x = -M_y / F_z = 0.12
    slack = B @ wrench - c
    assert slack.max() == pytest.approx(0.0, abs=1e-9)
    wrench[4] *= 1.01
    assert (B @ wrench - c).max() > 0


def test_centroidal_matrix_sums_forces_and_moments_about_the_com() -> None:
    """K F of eq (1)-(3) equals (Σ F_i, Σ (P_i - C) × F_i + M_i) for any contacts and wrenches."""
    rng = np.random.default_rng(4)
    for n in (1, 2, 3):
        points = list(rng.normal(size=(n, 3)))
        com = rng.normal(size=3)
        F = rng.normal(size=(n, 6))
        total = np.concatenate(
            [F[:, 0:3].sum(axis=0), sum(np.cross(p - com, f[0:3]) + f[3:6] for p, f in zip(points, F, strict=True))]
        )
        np.testing.assert_allclose(centroidal_matrix(points, com) @ F.ravel(), total, atol=1e-12)


def test_centroidal_target_adds_task_wrenches_eq_21() -> None:
    com = np.array([0.0, 0.0, 0.9])
    hand = np.array([0.4, 0.0, 1.0])
    lift = np.array([0.0, 0.0, 50.0, 0.0, 0.0, 1.0])
    u = centroidal_target(MASS, GRAVITY, com, np.array([0.1, 0.0, 0.0]), np.array([0.0, 2.0, 0.0]), [hand], [lift])
    np.testing.assert_allclose(u[0:3], [MASS * 0.1, 0.0, MASS * 9.81 + 50.0])
    np.testing.assert_allclose(u[3:6], [0.0, 2.0 - 0.4 * 50.0, 1.0])


def test_yaw_rows_bound_the_yaw_moment_by_mu_times_arm_times_normal_force() -> None:
    foot = FEET["left"]
    B, c = foot.local_inequalities()
    bound = foot.mu * foot.torsion_arm * 400.0
    inside = np.array([0.0, 0.0, 400.0, 0.0, 0.0, 0.99 * bound])
    outside = np.array([0.0, 0.0, 400.0, 0.0, 0.0, -1.01 * bound])
    assert np.all(B @ inside <= c)
    violated = B @ outside > c
    assert violated.sum() == 1  # exactly one row: the yaw row of that sign
    np.testing.assert_array_equal(B[violated][0], [0, 0, -foot.mu * foot.torsion_arm, 0, 0, -1])
    # In the QP: a demanded yaw moment beyond both feet's bounds is not realised by opposite
    # moments of any size; each foot stays within its own bound.
    K, u, B2, c2, _ = _problem(np.array([0.03, 0.0, 0.9]), np.zeros(3), np.array([0.0, 0.0, 400.0]),
                                [(0.03, 0.09), (0.03, -0.09)], [0.0, 0.0])  # fmt: skip
    sol = ContactWrenchQP("daqp").solve(K, u, B2, c2)
    for wrench in sol.wrenches:
        assert abs(wrench[5]) <= foot.mu * foot.torsion_arm * wrench[2] + 1e-6
