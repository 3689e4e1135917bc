"""Whole-body IK (dbfc_gym.walking.ik) on the bundled humanoid: reaching COM / foot / torso targets from the
standing pose, the velocity map J v_des = ẋ_des (also against finite differences of the kinematics),
conventions, and input checks."""

from __future__ import annotations

from dataclasses import replace
from itertools import pairwise

import numpy as np
import pinocchio as pin
import pytest

from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.model.native import native_available
from dbfc_gym.model.robot import RobotModel
from dbfc_gym.spatial import yaw_rotation
from dbfc_gym.walking.ik import IKTargets, IKWeights, WholeBodyIK

NATIVE = pytest.mark.skipif(not native_available(), reason="dbfc_native is not installed")

MM = 1e-3


@pytest.fixture(scope="module")
def ik(robot: RobotModel) -> WholeBodyIK:
    """On the robot's backend (conftest runs both): the compiled IK must behave as the reference."""
    return WholeBodyIK(robot)


@pytest.fixture(scope="module")
def standing(ik: WholeBodyIK) -> IKTargets:
    return ik.targets_at(ik.nominal)


def _task_velocity(targets: IKTargets) -> np.ndarray:
    return np.concatenate(
        [targets.left_foot_velocity, targets.right_foot_velocity, targets.com_velocity,
         targets.torso_angular_velocity]
    )  # fmt: skip


def _task_positions(ik: WholeBodyIK, q: np.ndarray) -> np.ndarray:
    """[left sole, right sole, COM] positions at q (9,) [m]."""
    t = ik.targets_at(q)
    return np.concatenate([t.left_foot_position, t.right_foot_position, t.com])


def test_standing_pose_is_a_solution(ik: WholeBodyIK, standing: IKTargets) -> None:
    assert standing.left_foot_position == pytest.approx([0.03, 0.09, 0.0], abs=1e-5)
    assert standing.right_foot_position == pytest.approx([0.03, -0.09, 0.0], abs=1e-5)
    sol = ik.solve(standing)
    assert sol.converged and sol.iterations == 0
    assert np.allclose(sol.q, ik.nominal)


def test_reaches_a_shifted_com(ik: WholeBodyIK, standing: IKTargets, robot: RobotModel) -> None:
    com_before = robot.com.copy()
    target = replace(standing, com=standing.com + np.array([0.03, -0.04, -0.05]))  # forward, over the right foot, down
    sol = ik.solve(target)
    assert sol.converged
    # Measured: feet ~6 µm, COM ~2 µm, torso ~2e-6 rad after 3 iterations.
    assert sol.foot_position_error < 0.1 * MM
    assert sol.foot_orientation_error < 1e-4
    assert sol.com_error < 0.1 * MM
    assert sol.torso_orientation_error < 1e-4
    # Independent check of the reported errors through Pinocchio directly.
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, sol.q)
    com = pin.centerOfMass(robot.model, data, sol.q)
    assert np.linalg.norm(com - target.com) < MM
    for side, name in (("left", "l_sole"), ("right", "r_sole")):
        frame = data.oMf[robot.frame_id(name)]
        assert np.linalg.norm(frame.translation - getattr(target, f"{side}_foot_position")) < MM
        assert np.linalg.norm(pin.log3(frame.rotation.T @ getattr(target, f"{side}_foot_rotation"))) < 1e-3
    # Pinocchio convention: unit quaternion (x, y, z, w); the actuated parts are q[7:], v[6:].
    assert np.linalg.norm(sol.q[3:7]) == pytest.approx(1.0)
    assert np.array_equal(sol.joint_positions, sol.q[7:]) and sol.joint_positions.shape == (robot.na,)
    assert np.array_equal(sol.joint_velocities, sol.v[6:])
    # The knees bend further to lower the COM.
    knees = [robot.joint_names.index(n) for n in ("l_knee", "r_knee")]
    assert np.all(sol.joint_positions[knees] > ik.nominal[7:][knees])
    # The robot model's own cached state is untouched (the IK has its own pin.Data).
    assert np.array_equal(robot.com, com_before)
    # Warm start from the answer: nothing left to do.
    assert ik.solve(target, sol.q).iterations == 0


def test_reaches_a_swing_foot_target(ik: WholeBodyIK, standing: IKTargets) -> None:
    """Mid-swing: left sole lifted 5 cm, 15 cm forward and yawed, COM over the right foot."""
    target = replace(
        standing,
        left_foot_position=standing.left_foot_position + np.array([0.15, 0.0, 0.05]),
        left_foot_rotation=yaw_rotation(0.1),
        com=standing.com + np.array([0.02, -0.07, 0.0]),
    )
    sol = ik.solve(target)
    assert sol.converged
    assert sol.foot_position_error < 0.1 * MM and sol.com_error < 0.1 * MM
    assert sol.foot_orientation_error < 1e-4
    lower, upper = ik.model.lowerPositionLimit[7:], ik.model.upperPositionLimit[7:]
    assert np.all(sol.joint_positions >= lower - 1e-12) and np.all(sol.joint_positions <= upper + 1e-12)


def test_joint_velocities_realise_task_velocities(ik: WholeBodyIK, standing: IKTargets) -> None:
    target = replace(
        standing,
        left_foot_position=standing.left_foot_position + np.array([0.1, 0.0, 0.04]),
        com=standing.com + np.array([0.02, -0.06, -0.02]),
        com_velocity=np.array([0.3, -0.1, 0.02]),
        left_foot_velocity=np.array([0.8, 0.05, 0.1, 0.0, 0.0, 0.3]),
        torso_angular_velocity=np.array([0.0, 0.0, 0.1]),
    )
    sol = ik.solve(target)
    J = ik.task_jacobian(sol.q)
    xdot = _task_velocity(target)
    residual = np.abs(J @ sol.v - xdot).max()
    assert residual < 1e-5  # measured ~5e-7
    assert np.allclose(ik.joint_velocities(sol.q, target), sol.v)
    # Finite differences of the kinematics: q ⊕ v_des h moves the tasks by ẋ_des h.
    h = 1e-6
    moved = _task_positions(ik, pin.integrate(ik.model, sol.q, sol.v * h))
    rate = (moved - _task_positions(ik, sol.q)) / h
    expected = np.concatenate([xdot[0:3], xdot[6:9], xdot[12:15]])
    assert rate == pytest.approx(expected, abs=1e-4)
    # The stance foot stays put while the COM moves.
    assert np.abs(rate[3:6]).max() < 1e-4


def test_unreachable_target_stays_finite_and_within_limits(ik: WholeBodyIK, standing: IKTargets) -> None:
    sol = ik.solve(replace(standing, com=standing.com + np.array([0.0, 0.0, 0.5])))  # 50 cm up: legs too short
    assert not sol.converged and sol.iterations == ik.max_iterations
    assert np.isfinite(sol.q).all() and np.isfinite(sol.v).all()
    lower, upper = ik.model.lowerPositionLimit[7:], ik.model.upperPositionLimit[7:]
    assert np.all(sol.joint_positions >= lower) and np.all(sol.joint_positions <= upper)
    assert sol.com_error > 0.1


def _objective(ik: WholeBodyIK, q: np.ndarray, targets: IKTargets) -> float:
    """Φ(q) of the IK's module docstring, on the reference's kinematics."""
    reference = WholeBodyIK(ik.robot, backend="python")
    reference._kinematics(q)
    return reference._objective(q, reference._errors(targets))


def test_near_the_legs_reach_the_iteration_converges_and_never_cycles(ik: WholeBodyIK, standing: IKTargets) -> None:
    """The COM 3 cm above the standing pose: reachable with straighter legs, but the plain
    Gauss-Newton step overshoots along their weak directions into a 2-cycle (Φ 0.014 / 0.010 at
    40 / 41 iterations and still at 200, q_des swinging by 0.2 rad). A step that does not lower Φ
    is halved: it converges, and more iterations never raise Φ (7 cm up, out of reach in 50)."""
    sol = ik.solve(replace(standing, com=standing.com + np.array([0.0, 0.0, 0.03])))
    assert sol.converged and sol.iterations < ik.max_iterations
    assert sol.com_error < 1e-5 and sol.foot_position_error < 1e-5
    target = replace(standing, com=standing.com + np.array([0.0, 0.0, 0.07]))
    objectives = [
        _objective(ik, WholeBodyIK(ik.robot, max_iterations=n, backend=ik.backend).solve(target).q, target)
        for n in range(38, 44)
    ]
    assert all(b <= a for a, b in pairwise(objectives)), objectives
    assert objectives[-1] < 1e-3


def test_rejects_bad_input(ik: WholeBodyIK, standing: IKTargets, robot: RobotModel) -> None:
    with pytest.raises(InvalidCommandError):
        replace(standing, com=np.array([np.nan, 0.0, 0.9]))
    with pytest.raises(InvalidCommandError):
        replace(standing, left_foot_rotation=2.0 * np.eye(3))
    with pytest.raises(InvalidCommandError):
        replace(standing, torso_rotation=np.diag([1.0, 1.0, -1.0]))  # a reflection
    with pytest.raises(InvalidCommandError):
        replace(standing, left_foot_velocity=np.zeros(3))
    with pytest.raises(InvalidCommandError):
        ik.solve(standing, np.zeros(robot.nq))  # zero quaternion
    with pytest.raises(ConfigurationError):
        IKWeights(foot=0.0)
    with pytest.raises(ConfigurationError):
        IKWeights(posture=-1.0)
    with pytest.raises(ConfigurationError):
        WholeBodyIK(robot, max_iterations=0)


@pytest.mark.skipif(not native_available(), reason="dbfc_native is not installed")
def test_native_ik_equals_the_python_reference() -> None:
    """The compiled IK against the reference on random walking-like targets (COM, swing foot,
    headings, velocities), cold and warm started: same iterations, q_des and v_des to round-off.
    The normal matrix has cond ~1e9 (λ² = 1e-8 on the base), so either implementation's v_des is
    only defined to ~1e-7 of its size (LAPACK's LU and a Cholesky differ by ~3e-8 here)."""
    robot = RobotModel("humanoid")
    python, native = WholeBodyIK(robot, backend="python"), WholeBodyIK(robot, backend="native")
    standing = python.targets_at(python.nominal)
    rng = np.random.default_rng(7)
    q_warm = None
    for _ in range(40):
        yaw = rng.uniform(-0.3, 0.3)
        target = replace(
            standing,
            com=standing.com + rng.uniform([-0.05, -0.06, -0.06], [0.05, 0.06, 0.0]),
            left_foot_position=standing.left_foot_position + rng.uniform([-0.1, -0.02, 0.0], [0.1, 0.05, 0.06]),
            left_foot_rotation=yaw_rotation(yaw),
            torso_rotation=yaw_rotation(0.5 * yaw),
            com_velocity=rng.normal(scale=0.3, size=3),
            left_foot_velocity=rng.normal(scale=0.5, size=6),
        )
        a, b = python.solve(target, q_warm), native.solve(target, q_warm)
        assert a.iterations == b.iterations and a.converged == b.converged
        np.testing.assert_allclose(b.q, a.q, atol=1e-8, rtol=0)
        np.testing.assert_allclose(b.v, a.v, atol=1e-6 * max(1.0, np.abs(a.v).max()), rtol=0)
        assert b.com_error == pytest.approx(a.com_error, abs=1e-9)
        q_warm = a.q


@pytest.mark.parametrize("backend", ["python", pytest.param("native", marks=NATIVE)])
def test_solve_level_is_solve_on_level_targets(backend: str) -> None:
    """The walker's solve_level (native: its targets straight to the compiled solve) gives what
    solve gives on the same targets built as IKTargets; NaN targets get the same clear error."""
    robot = RobotModel("humanoid")
    ik = WholeBodyIK(robot, backend=backend)
    standing = ik.targets_at(ik.nominal)
    rng = np.random.default_rng(3)
    q = ik.nominal
    for _ in range(20):
        feet = {
            "left": standing.left_foot_position + rng.uniform([-0.1, -0.02, 0.0], [0.1, 0.05, 0.06]),
            "right": standing.right_foot_position + rng.uniform([-0.1, -0.05, 0.0], [0.1, 0.02, 0.0]),
        }
        velocities = {"left": rng.normal(scale=0.5, size=3), "right": np.zeros(3)}
        yaws = {"left": float(rng.uniform(-0.3, 0.3)), "right": float(rng.uniform(-0.3, 0.3))}
        com = standing.com + rng.uniform([-0.05, -0.06, -0.06], [0.05, 0.06, 0.0])
        com_velocity = rng.normal(scale=0.3, size=3)
        level = ik.solve_level(q, com, com_velocity, feet, velocities, yaws, 0.2)
        targets = IKTargets(
            com, feet["left"], yaw_rotation(yaws["left"]), feet["right"], yaw_rotation(yaws["right"]),
            torso_rotation=yaw_rotation(0.2), com_velocity=com_velocity,
            left_foot_velocity=np.concatenate([velocities["left"], np.zeros(3)]),
            right_foot_velocity=np.zeros(6),
        )  # fmt: skip
        full = ik.solve(targets, q)
        assert level.iterations == full.iterations and level.converged == full.converged
        # The quaternion normalised by Eigen instead of numpy: round-off through cond ~1e9 (above).
        np.testing.assert_allclose(level.q, full.q, atol=1e-8, rtol=0)
        np.testing.assert_allclose(level.v, full.v, atol=1e-6 * max(1.0, np.abs(full.v).max()), rtol=0)
        q = level.q
    with pytest.raises(InvalidCommandError, match="finite"):
        ik.solve_level(q, np.full(3, np.nan), com_velocity, feet, velocities, yaws, 0.2)
