"""DBFC inverse dynamics (19)-(23), (35), the joint QP (18), and the controller's input checks."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dbfc_gym import Command, DBFCController, RobotModel, TaskWrench
from dbfc_gym.dbfc.contact_qp import ContactPath
from dbfc_gym.dbfc.controller import joint_feedback
from dbfc_gym.dbfc.inverse_dynamics import DBFCInverseDynamics, PostureReference
from dbfc_gym.errors import ConfigurationError, InvalidCommandError, UnknownFrameError
from dbfc_gym.model.native import robot_model
from dbfc_gym.model.robot import quat_wxyz_to_matrix, velocity_map
from dbfc_gym.model.robots import HUMANOID

from .conftest import AVAILABLE_BACKENDS


def _standing_state(robot: RobotModel, rng: np.random.Generator, speed: float = 0.2):
    qpos = robot.keyframes["stand"].copy()
    qpos[7:] += rng.normal(scale=0.05, size=robot.na)
    qvel = rng.normal(scale=speed, size=robot.nv)
    return qpos, qvel


LIFT = (
    TaskWrench("l_hand", force=np.array([0.0, 0.0, 40.0])),
    TaskWrench("r_hand", force=np.array([0.0, 0.0, 40.0])),
)


def test_schur_solution_equals_printed_pseudo_inverse() -> None:
    rng = np.random.default_rng(1)
    nv = 29
    A = rng.normal(size=(nv, nv))
    M = A @ A.T + np.eye(nv)
    args = (M, rng.normal(size=nv), rng.normal(size=(12, nv)), rng.normal(size=12), np.zeros(12), rng.normal(size=nv))
    solver = DBFCInverseDynamics(nv)
    fast, dense = solver.solve(*args), solver.solve_dense(*args)
    # The dense normal equations have cond ~1e10 at the default W: agreement to ~1e-7 relative.
    np.testing.assert_allclose(fast.qdd, dense.qdd, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(fast.tau, dense.tau, rtol=1e-5, atol=1e-6)
    assert fast.residual <= dense.residual * (1 + 1e-3) + 1e-9


def test_posture_reference_solves_the_regularised_problem_of_eq_20_with_a_reference() -> None:
    """With per-dof W_q and q̈_ref, the Schur path equals z = (GᵀG + W)⁻¹ (Gᵀf + W z_ref), and a
    reference on dofs G leaves free is tracked there (a random G with more unknowns than rows)."""
    rng = np.random.default_rng(2)
    nv = 29
    A = rng.normal(size=(nv, nv))
    M = A @ A.T + np.eye(nv)
    args = (M, rng.normal(size=nv), rng.normal(size=(12, nv)), rng.normal(size=12), np.zeros(12), rng.normal(size=nv))
    weights = np.full(nv, 1e-6)
    weights[6:9] *= 10.0
    reference = np.zeros(nv)
    reference[6:9] = rng.normal(scale=50.0, size=3)
    solver = DBFCInverseDynamics(nv, weights)
    fast, dense = solver.solve(*args, reference), solver.solve_dense(*args, reference)
    np.testing.assert_allclose(fast.qdd, dense.qdd, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(fast.tau, dense.tau, rtol=1e-5, atol=1e-6)
    plain = solver.solve(*args)
    assert not np.allclose(fast.qdd, plain.qdd)  # the reference moves the solution
    # ... and only through W: the paper's problem at the same weights is the reference at zero.
    np.testing.assert_allclose(solver.solve(*args, np.zeros(nv)).qdd, plain.qdd, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("backend", AVAILABLE_BACKENDS)
def test_posture_reference_holds_the_waist_where_eq_20_leaves_it_free(backend: str) -> None:
    """Both feet planted, the waist's joints are in the null space of the base and foot rows: the
    paper's eq (20) gives them a small q̈ whatever their velocity, the posture reference most of the
    PD's q̈_ref (the rest is the base and leg accelerations it costs, weighted by W_q too), and
    both realise the same contact wrenches (the reference moves no row of G z = f)."""
    waist = ("waist_yaw", "waist_roll", "waist_pitch")
    posture = PostureReference(waist, weight=10.0, kp=100.0, kd=20.0)
    held = DBFCController(robot_model("humanoid", backend), posture=posture, backend=backend)
    paper = DBFCController(robot_model("humanoid", backend), backend=backend)
    qpos = held.robot.keyframes["stand"].copy()
    dofs = [6 + held.robot.joint_names.index(j) for j in waist]
    qpos[[d + 1 for d in dofs]] += [0.05, -0.1, 0.2]  # qpos: 7 + joint, dof: 6 + joint
    qvel = np.zeros(held.robot.nv)
    qvel[dofs] = [0.5, 1.0, -2.0]
    command = Command(np.zeros(3), np.zeros(3))
    a, b = held.compute(qpos, qvel, command), paper.compute(qpos, qvel, command)
    reference = posture.kp * (-np.array([0.05, -0.1, 0.2])) - posture.kd * qvel[dofs]
    tracked = a.dynamics.qdd[dofs]
    assert tracked @ reference / (np.linalg.norm(tracked) * np.linalg.norm(reference)) > 0.99
    assert 0.75 < np.linalg.norm(tracked) / np.linalg.norm(reference) < 1.0
    assert np.linalg.norm(b.dynamics.qdd[dofs] - reference) > 0.8 * np.linalg.norm(reference)
    np.testing.assert_allclose(a.contact.wrenches, b.contact.wrenches, atol=1e-9)
    assert a.dynamics.residual < 1e-3  # ||G z - f|| [N·m, m/s²]: W's pull on the rows stays tiny


def test_bad_posture_references_raise() -> None:
    with pytest.raises(ConfigurationError):
        PostureReference((), 10.0)
    with pytest.raises(ConfigurationError):
        PostureReference(("waist_yaw", "waist_yaw"))
    for weight, kp, kd in ((0.0, 1.0, 1.0), (1.0, -1.0, 1.0), (1.0, 1.0, float("nan"))):
        with pytest.raises(ConfigurationError):
            PostureReference(("waist_yaw",), weight, kp, kd)
    robot = robot_model("humanoid", "python")
    with pytest.raises(UnknownFrameError, match="elbow_z"):
        DBFCController(robot, posture=PostureReference(("elbow_z",)), backend="python")
    with pytest.raises(ConfigurationError, match="two_stage"):
        DBFCController(robot, method="full_qp", posture=PostureReference(("waist_yaw",)), backend="python")


@pytest.mark.parametrize("seed", range(5))
def test_torques_and_wrenches_satisfy_mujoco_inverse_dynamics(controller: DBFCController, seed: int) -> None:
    """M q̈ + N = S τ + J_cᵀ F̂ - J_taskᵀ W, checked with MuJoCo's own mj_inverse (contacts off)."""
    robot = controller.robot
    rng = np.random.default_rng(seed)
    qpos, qvel = _standing_state(robot, rng)
    command = Command(rng.normal(scale=0.5, size=3), rng.normal(scale=2.0, size=3), tasks=LIFT)
    out = controller.compute(qpos, qvel, command)
    assert out.contact.path is ContactPath.QP

    model = mujoco.MjModel.from_xml_path(str(robot.xml_path))
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = qpos, qvel
    v = robot.v
    T = velocity_map(qpos, robot.nv)
    tdot_v = np.zeros(robot.nv)
    tdot_v[0:3] = quat_wxyz_to_matrix(qpos[3:7]) @ np.cross(v[3:6], v[0:3])
    data.qacc[:] = T @ out.dynamics.qdd + tdot_v
    mujoco.mj_inverse(model, data)
    generalized = T.T @ data.qfrc_inverse

    external = np.zeros(robot.nv)
    for name, wrench in out.desired_wrenches.items():
        external += robot.frame_jacobian(controller.contact_frame(name)).T @ wrench
    for task in command.tasks:
        external -= robot.frame_jacobian(robot.frame_id(task.frame)).T @ task.wrench
    expected = external.copy()
    expected[6:] += out.tau_ff
    np.testing.assert_allclose(generalized, expected, atol=5e-3 * np.abs(expected).max())
    # Supporting feet do not accelerate: J q̈ + J̇ q̇ = 0.
    for name in out.contact_names:
        frame = controller.contact_frame(name)
        acc = robot.frame_jacobian(frame) @ out.dynamics.qdd + robot.frame_bias_acceleration(frame)
        np.testing.assert_allclose(acc, 0.0, atol=1e-3)


def test_vmc_task_wrench_offsets_contacts_by_eq_21(controller: DBFCController) -> None:
    robot = controller.robot
    qpos, qvel = robot.keyframes["stand"], np.zeros(robot.nv)
    plain = controller.compute(qpos, qvel, Command())
    lift = controller.compute(qpos, qvel, Command(tasks=LIFT))
    total = lambda out: sum(out.desired_wrenches.values())  # noqa: E731
    np.testing.assert_allclose(total(plain)[0:3], [0.0, 0.0, robot.mass * 9.81], atol=1e-6)
    np.testing.assert_allclose(total(lift)[0:3] - total(plain)[0:3], [0.0, 0.0, 80.0], atol=1e-6)
    # The joints realise the lift force by the Jacobian transpose: at rest the elbow/shoulder
    # torques change by J_armᵀ F (the arms' own inertia barely couples at zero velocity).
    frame = robot.frame_id("l_hand")
    arm = slice(3, 7)  # l_shoulder_pitch ... l_elbow in joint order
    expected = (robot.frame_jacobian(frame).T @ LIFT[0].wrench)[6:][arm]
    np.testing.assert_allclose((lift.tau_ff - plain.tau_ff)[arm], expected, atol=0.05 * np.abs(expected).max())


def test_swing_foot_follows_desired_acceleration_eq_35(controller: DBFCController) -> None:
    robot = controller.robot
    qpos, qvel = _standing_state(robot, np.random.default_rng(3), speed=0.1)
    swing = np.array([0.5, 0.0, 2.0, 0.0, 0.0, 0.0])
    out = controller.compute(qpos, qvel, Command(contacts=("left",), swing_accelerations={"right": swing}))
    assert out.contact_names == ("left",)
    frame = controller.contact_frame("right")
    acc = robot.frame_jacobian(frame) @ out.dynamics.qdd + robot.frame_bias_acceleration(frame)
    np.testing.assert_allclose(acc, swing, atol=1e-3)


def test_full_qp_agrees_with_two_stage_when_no_limit_binds(controller: DBFCController) -> None:
    robot = controller.robot
    full = DBFCController(robot, method="full_qp")
    rng = np.random.default_rng(5)
    for _ in range(3):
        qpos, qvel = _standing_state(robot, rng)
        command = Command(rng.normal(scale=0.3, size=3), rng.normal(scale=1.0, size=3), tasks=LIFT)
        a, b = controller.compute(qpos, qvel, command), full.compute(qpos, qvel, command)
        assert a.contact.path is b.contact.path is ContactPath.QP
        np.testing.assert_allclose(a.contact.wrenches, b.contact.wrenches, atol=0.5)
        np.testing.assert_allclose(a.tau_ff, b.tau_ff, atol=0.5)
        assert b.dynamics.residual < 1e-5


def test_full_qp_respects_torque_limits_that_two_stage_clips(backend: str) -> None:
    robot = robot_model("humanoid", backend)
    robot.torque_limit = robot.torque_limit * 0.12
    heavy = (TaskWrench("l_hand", force=[0.0, 0.0, 120.0]), TaskWrench("r_hand", force=[0.0, 0.0, 120.0]))
    command = Command(np.array([0.0, 0.0, 1.0]), tasks=heavy)
    qpos, qvel = robot.keyframes["stand"], np.zeros(robot.nv)
    two = DBFCController(robot, joint_kp=0.0, joint_kd=0.0).compute(qpos, qvel, command)
    full = DBFCController(robot, method="full_qp", joint_kp=0.0, joint_kd=0.0).compute(qpos, qvel, command)
    assert two.n_clipped > 0
    assert full.n_clipped == 0
    assert np.all(np.abs(full.tau_ff) <= robot.torque_limit + 1e-6)
    assert full.dynamics.residual < 1e-4


def test_full_qp_falls_back_to_the_two_stage_step_where_torque_limits_leave_no_solution(backend: str) -> None:
    """Torque limits at 10 % and a swing foot asked for 10 m/s² upward in single support leave eq
    (18) no solution, its least-squares form included (the stance leg cannot produce it): the joint
    QP returns the two-stage step, its torques clipped to the limits, and says so in its status,
    instead of zero torque."""
    robot = robot_model("humanoid", backend)
    robot.torque_limit = robot.torque_limit * 0.1
    swing = {"right": np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0])}
    command = Command(np.zeros(3), contacts=("left",), swing_accelerations=swing)
    qpos, qvel = robot.keyframes["stand"], np.zeros(robot.nv)
    two = DBFCController(robot).compute(qpos, qvel, command)
    full = DBFCController(robot, method="full_qp").compute(qpos, qvel, command)
    assert full.contact.status.startswith("joint QP infeasible")
    assert full.contact.status.endswith(f"; two-stage {two.contact.status}")
    assert full.contact.path is two.contact.path is not ContactPath.FAILED
    np.testing.assert_array_equal(full.contact.wrenches, two.contact.wrenches)
    np.testing.assert_array_equal(full.tau, two.tau)
    assert full.n_clipped > 0 and np.all(np.abs(full.tau) <= robot.torque_limit) and np.any(full.tau != 0.0)


@pytest.mark.parametrize("friction", ["pyramid", "cone"])
def test_clarabel_controller_matches_daqp(controller: DBFCController, friction: str) -> None:
    robot = controller.robot
    qpos, qvel = _standing_state(robot, np.random.default_rng(9))
    command = Command(np.array([0.3, 0.1, 0.0]), np.array([0.5, 1.0, 0.0]))
    other = DBFCController(robot, solver="clarabel", friction=friction)
    a, b = controller.compute(qpos, qvel, command), other.compute(qpos, qvel, command)
    # A small horizontal demand leaves friction inactive: cone and pyramid give the same optimum.
    np.testing.assert_allclose(a.contact.wrenches, b.contact.wrenches, atol=1e-3)


def test_bad_input_raises_clear_value_errors(controller: DBFCController) -> None:
    robot = controller.robot
    qpos, qvel = robot.keyframes["stand"], np.zeros(robot.nv)
    with pytest.raises(InvalidCommandError, match="com_acceleration"):
        Command(com_acceleration=[np.nan, 0.0, 0.0])
    with pytest.raises(InvalidCommandError, match="angular_momentum_rate"):
        Command(angular_momentum_rate=[np.inf, 0.0, 0.0])
    with pytest.raises(InvalidCommandError, match="shape"):
        Command(com_acceleration=[0.0, 0.0])
    with pytest.raises(InvalidCommandError, match="force"):
        TaskWrench("l_hand", force=[0.0, np.nan, 0.0])
    with pytest.raises(InvalidCommandError, match="swing"):
        Command(swing_accelerations={"right": np.zeros(3)})
    with pytest.raises(UnknownFrameError):
        controller.compute(qpos, qvel, Command(tasks=(TaskWrench("tail"),)))
    with pytest.raises(UnknownFrameError):
        controller.compute(qpos, qvel, Command(contacts=("left", "middle")))
    with pytest.raises(InvalidCommandError, match="joint_targets"):
        controller.compute(qpos, qvel, Command(joint_targets=np.zeros(3)))
    bad = qvel.copy()
    bad[7] = np.inf
    with pytest.raises(InvalidCommandError, match="qvel"):
        controller.compute(qpos, bad, Command())
    for kwargs in ({"solver": "gurobi"}, {"method": "magic"}, {"friction": "viscous"}, {"friction": "cone"}):
        with pytest.raises(ConfigurationError):
            DBFCController(robot, **kwargs)
    for error in (InvalidCommandError, UnknownFrameError, ConfigurationError):
        assert issubclass(error, ValueError)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    acc_scale=st.floats(0.0, 50.0),
    ang_scale=st.floats(0.0, 500.0),
    task_scale=st.floats(0.0, 500.0),
    stance=st.sampled_from([None, ("left",), ("right",)]),
)
def test_random_states_and_commands_never_give_nan(controller, seed, acc_scale, ang_scale, task_scale, stance) -> None:
    """Any finite state and command: finite, limited torques and a constraint-satisfying F̂ or fallback."""
    robot = controller.robot
    rng = np.random.default_rng(seed)
    qpos, qvel = _standing_state(robot, rng, speed=rng.uniform(0.0, 3.0))
    qpos[3:7] = rng.normal(size=4)
    qpos[3:7] /= np.linalg.norm(qpos[3:7])
    tasks = (TaskWrench("mid_torso", force=task_scale * rng.normal(size=3), torque=task_scale * rng.normal(size=3)),)
    swing = {} if stance is None else {"right" if stance == ("left",) else "left": rng.normal(size=6)}
    command = Command(
        acc_scale * rng.normal(size=3),
        ang_scale * rng.normal(size=3),
        tasks,
        contacts=stance,
        swing_accelerations=swing,
    )
    out = controller.compute(qpos, qvel, command)
    assert np.all(np.isfinite(out.ctrl)) and np.all(np.isfinite(out.contact.wrenches))
    assert np.all(np.abs(out.tau) <= robot.torque_limit)
    if out.contact.path is not ContactPath.FAILED:
        assert out.contact.violation <= 1e-6 * max(1.0, np.abs(out.contact.wrenches).max())


def test_hand_contact_takes_part_of_the_load(robot: RobotModel) -> None:
    """Contacts are not limited to feet: a hand braced on a support (normal along the hand site's z)."""
    from dbfc_gym.dbfc.contact import ContactSurface, foot_contacts

    qpos, qvel = robot.keyframes["stand"], np.zeros(robot.nv)
    robot.update_from_mujoco(qpos, qvel)
    contacts = {**foot_contacts(HUMANOID), "hand": ContactSurface.rectangle("l_hand", 0.08, 0.08, mu=0.8, f_min=0.0)}
    controller = DBFCController(robot, contacts=contacts)
    out = controller.compute(qpos, qvel, Command(com_acceleration=[0.0, 0.0, 0.0]))
    assert out.contact_names == ("left", "right", "hand")
    total = sum(out.desired_wrenches.values())
    np.testing.assert_allclose(total[0:3], [0.0, 0.0, robot.mass * 9.81], atol=1e-6)
    assert out.contact.path is ContactPath.QP and out.contact.violation < 1e-6
    assert out.desired_wrenches["hand"][2] > 100.0  # min Fᵀ W F spreads the weight over all three


def test_normal_force_limit_shifts_the_load_and_keeps_k_f_equal_u(controller: DBFCController) -> None:
    """A bound on one foot's F_z (weight transfer) moves the load to the other foot, K F = u still
    (C̈_y to the left puts the ZMP near the right foot, where the right foot alone can hold it)."""
    robot = controller.robot
    qpos, qvel = _standing_state(robot, np.random.default_rng(3), speed=0.0)
    accelerate_left = np.array([0.0, 0.8, 0.0])
    free = controller.compute(qpos, qvel, Command(accelerate_left))
    assert free.desired_wrenches["left"][2] > 100.0
    out = controller.compute(qpos, qvel, Command(accelerate_left, normal_force_limits={"left": 60.0}))
    left, right = out.desired_wrenches["left"], out.desired_wrenches["right"]
    assert out.contact.path is ContactPath.QP and out.contact.residual < 1e-6
    normal = robot.frame_rotation(robot.frame_id("l_sole"))[:, 2]  # the sole is tilted a little
    assert normal @ left[:3] == pytest.approx(60.0, abs=1e-6)
    assert left[2] + right[2] == pytest.approx(free.desired_wrenches["left"][2] + free.desired_wrenches["right"][2])


def test_bad_normal_force_limits_raise(controller: DBFCController) -> None:
    robot = controller.robot
    qpos, qvel = _standing_state(robot, np.random.default_rng(4), speed=0.0)
    with pytest.raises(InvalidCommandError):
        controller.compute(qpos, qvel, Command(normal_force_limits={"left": 1.0}))  # below f_min
    with pytest.raises(InvalidCommandError):
        Command(normal_force_limits={"left": float("nan")})
    with pytest.raises(UnknownFrameError):
        controller.compute(qpos, qvel, Command(contacts=("right",), normal_force_limits={"left": 50.0}))


def test_joint_feedback_eq_25_stiffness_and_damping() -> None:
    q, qd = np.array([0.1, -0.2]), np.array([0.5, -1.0])
    q_des, qd_des = np.array([0.3, 0.0]), np.array([0.2, 0.4])
    kp, kd = np.array([20.0, 10.0]), np.array([2.0, 3.0])
    np.testing.assert_allclose(joint_feedback(q, qd, q_des, None, kp, kd), kp * (q_des - q) - kd * qd)
    np.testing.assert_allclose(joint_feedback(q, qd, q_des, qd_des, kp, kd), kp * (q_des - q) + kd * (qd_des - qd))
    np.testing.assert_allclose(joint_feedback(q_des, qd, q_des, None, kp, kd), -kd * qd)  # pure damping


def test_controller_adds_joint_damping_of_eq_25(backend: str) -> None:
    robot = robot_model("humanoid", backend)
    controller = DBFCController(robot, joint_kp=20.0, joint_kd=2.0)
    qpos, qvel = _standing_state(robot, np.random.default_rng(3), speed=0.5)
    out = controller.compute(qpos, qvel, Command())
    expected = 20.0 * (controller.default_posture - robot.joint_positions) - 2.0 * robot.joint_velocities
    np.testing.assert_allclose(out.tau_fb, expected, atol=1e-12)
    np.testing.assert_allclose(out.tau, np.clip(out.tau_ff + out.tau_fb, -robot.torque_limit, robot.torque_limit))


def test_torques_beyond_the_actuator_limits_are_clipped_and_reported(backend: str) -> None:
    robot = robot_model("humanoid", backend)
    controller = DBFCController(robot)
    qpos, qvel = _standing_state(robot, np.random.default_rng(4))
    out = controller.compute(qpos, qvel, Command(com_acceleration=[0.0, 0.0, 40.0], tasks=LIFT))
    raw = out.tau_ff + out.tau_fb
    limit = robot.torque_limit
    assert out.n_clipped > 0
    np.testing.assert_array_equal(out.clipped, np.abs(raw) > limit + 1e-6)
    np.testing.assert_array_equal(out.tau, np.minimum(np.maximum(raw, -limit), limit))
    assert np.all(np.abs(out.tau) <= limit)
    np.testing.assert_array_equal(out.ctrl, out.tau[robot.actuator_dofs])
    ok = ~out.clipped
    np.testing.assert_array_equal(out.tau[ok], raw[ok])
