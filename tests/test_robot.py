"""The controller's Pinocchio model against MuJoCo (after the convention conversion) and against
finite differences, on random states: M, N, Jacobians, J̇q̇, COM, L, mass; for every robot."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from dbfc_gym.errors import InvalidCommandError, UnknownFrameError
from dbfc_gym.model.native import robot_model
from dbfc_gym.model.robot import RobotModel, mujoco_to_pinocchio, quat_wxyz_to_matrix, velocity_map
from dbfc_gym.model.robots import ROBOTS

from .conftest import AVAILABLE_BACKENDS, random_state

TOL = 1e-8


@pytest.fixture(
    scope="module", params=[(r, b) for r in sorted(ROBOTS) for b in AVAILABLE_BACKENDS], ids=lambda p: "-".join(p)
)
def robot(request) -> RobotModel:
    """Every robot the descriptions know, on every backend (the tests below hold for each)."""
    return robot_model(*request.param)


@pytest.fixture(scope="module")
def mj(robot: RobotModel):
    model = mujoco.MjModel.from_xml_path(str(robot.xml_path))
    return model, mujoco.MjData(model)


def _sites(model: mujoco.MjModel) -> list[str]:
    """Every site of the robot: soles, hands, torso, head, IMUs."""
    return [model.site(i).name for i in range(model.nsite) if model.site(i).name]


def _set_state(robot: RobotModel, model, data, qpos, qvel) -> None:
    data.qpos[:] = qpos
    data.qvel[:] = qvel
    mujoco.mj_forward(model, data)
    mujoco.mj_subtreeVel(model, data)
    robot.update_from_mujoco(qpos, qvel)


def _tdot_v(qpos: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Ṫv with qvel = T v: the world-frame linear part d/dt(R v_b) - R v̇_b = R (ω × v_b)."""
    out = np.zeros_like(v)
    out[0:3] = quat_wxyz_to_matrix(qpos[3:7]) @ np.cross(v[3:6], v[0:3])
    return out


def test_dimensions_and_mass(robot: RobotModel, mj) -> None:
    model, _ = mj
    assert (robot.nq, robot.nv, robot.na) == (model.nq, model.nv, model.nu)
    assert robot.mass == pytest.approx(float(np.sum(model.body_mass)), abs=1e-12)
    assert 20.0 <= robot.mass <= 95.0
    assert robot.joint_names == [model.joint(i).name for i in range(1, model.njnt)]
    np.testing.assert_array_equal(robot.torque_limit[robot.actuator_dofs], np.abs(model.actuator_ctrlrange[:, 1]))


@pytest.mark.parametrize("seed", range(8))
def test_dynamics_terms_match_mujoco(robot: RobotModel, mj, seed: int) -> None:
    model, data = mj
    qpos, qvel = random_state(model, np.random.default_rng(seed))
    _set_state(robot, model, data, qpos, qvel)
    T = velocity_map(qpos, model.nv)
    M_mj = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M_mj)
    v = robot.v
    np.testing.assert_allclose(robot.M, T.T @ M_mj @ T, atol=TOL, rtol=0)
    nle = T.T @ (data.qfrc_bias + M_mj @ _tdot_v(qpos, v))
    # N = nle + D v: the joint damping that MuJoCo applies as a passive force.
    damping = -T.T @ data.qfrc_damper
    np.testing.assert_allclose(robot.N - damping, nle, atol=TOL * 1e2, rtol=1e-10)
    np.testing.assert_allclose(damping, np.asarray(robot.model.damping) * v, atol=TOL)
    np.testing.assert_allclose(robot.com, data.subtree_com[0], atol=TOL)
    np.testing.assert_allclose(robot.com_velocity, data.subtree_linvel[1], atol=TOL)
    np.testing.assert_allclose(robot.angular_momentum, data.subtree_angmom[1], atol=TOL)


@pytest.mark.parametrize("seed", range(8))
def test_site_jacobians_and_drift_match_mujoco(robot: RobotModel, mj, seed: int) -> None:
    model, data = mj
    qpos, qvel = random_state(model, np.random.default_rng(100 + seed))
    _set_state(robot, model, data, qpos, qvel)
    T = velocity_map(qpos, model.nv)
    tdot_v = _tdot_v(qpos, robot.v)
    for site in _sites(model):
        sid = model.site(site).id
        body = int(model.site_bodyid[sid])
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, jacr, sid)
        frame = robot.frame_id(site)
        J = robot.frame_jacobian(frame)
        np.testing.assert_allclose(J, np.vstack([jacp, jacr]) @ T, atol=TOL)
        np.testing.assert_allclose(robot.frame_position(frame), data.site_xpos[sid], atol=TOL)
        # a = J_mj qacc + J̇_mj qvel with qacc = T a + Ṫv: the drift at a = 0 is J_mj Ṫv + J̇_mj qvel.
        djacp, djacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacDot(model, data, djacp, djacr, data.site_xpos[sid], body)
        drift = np.vstack([jacp, jacr]) @ tdot_v + np.vstack([djacp, djacr]) @ qvel
        np.testing.assert_allclose(robot.frame_bias_acceleration(frame), drift, atol=1e-7)


@pytest.mark.parametrize("seed", range(4))
def test_jacobian_and_drift_against_finite_differences(robot: RobotModel, mj, seed: int) -> None:
    """J v and J̇ v from central differences along the a = 0 path q(t) = q ⊕ t v."""
    model, _ = mj
    qpos, qvel = random_state(model, np.random.default_rng(200 + seed))
    q, v = mujoco_to_pinocchio(qpos, qvel)
    h = 1e-6
    q_plus, q_minus = pin.integrate(robot.model, q, v * h), pin.integrate(robot.model, q, -v * h)

    def kinematics(q_at: np.ndarray, frame: int):
        robot.update(q_at, v)
        return robot.frame_position(frame).copy(), robot.frame_rotation(frame).copy(), robot.frame_jacobian(frame) @ v

    for site in _sites(model):
        frame = robot.frame_id(site)
        p_plus, R_plus, Jv_plus = kinematics(q_plus, frame)
        p_minus, R_minus, Jv_minus = kinematics(q_minus, frame)
        robot.update(q, v)
        Jv = robot.frame_jacobian(frame) @ v
        np.testing.assert_allclose(Jv[0:3], (p_plus - p_minus) / (2 * h), atol=1e-6)
        omega = pin.log3(R_plus @ R_minus.T) / (2 * h)
        np.testing.assert_allclose(Jv[3:6], omega, atol=1e-6)
        point_drift = (Jv_plus - Jv_minus) / (2 * h)
        np.testing.assert_allclose(robot.frame_bias_acceleration(frame), point_drift, atol=1e-4, rtol=1e-6)


def test_point_jacobian_and_drift_match_mujoco(robot: RobotModel, mj) -> None:
    """A point 10 cm in front of the hand, attached to the forearm (VMC task points)."""
    model, data = mj
    qpos, qvel = random_state(model, np.random.default_rng(7))
    _set_state(robot, model, data, qpos, qvel)
    hand = robot.spec.hands[0]
    frame = robot.frame_id(hand)
    point = robot.frame_position(frame) + np.array([0.1, 0.0, 0.0])
    body = int(model.site_bodyid[model.site(hand).id])
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jac(model, data, jacp, jacr, point, body)
    T = velocity_map(qpos, model.nv)
    np.testing.assert_allclose(robot.point_jacobian(frame, point), np.vstack([jacp, jacr]) @ T, atol=TOL)
    djacp, djacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacDot(model, data, djacp, djacr, point, body)
    drift = np.vstack([jacp, jacr]) @ _tdot_v(qpos, robot.v) + np.vstack([djacp, djacr]) @ qvel
    np.testing.assert_allclose(robot.point_bias_acceleration(frame, point), drift, atol=1e-7)


def test_bad_state_and_frame_raise(robot: RobotModel) -> None:
    qpos = robot.keyframes[robot.spec.stand_keyframe].copy()
    qvel = np.zeros(robot.nv)
    qpos[9] = np.nan
    with pytest.raises(InvalidCommandError):
        robot.update_from_mujoco(qpos, qvel)
    with pytest.raises(ValueError, match="shape"):
        robot.update_from_mujoco(qpos[:-1], qvel)
    with pytest.raises(UnknownFrameError):
        robot.frame_id("no_such_site")
