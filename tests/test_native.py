"""The compiled DBFC step against the Python reference: same τ, F̂ and path on random states and
commands; same errors on bad input; a clear error or one warning when it is missing."""

from __future__ import annotations

import os
import warnings

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dbfc_gym import Command, DBFCController, TaskWrench
from dbfc_gym.dbfc.contact import ContactSurface, foot_contacts
from dbfc_gym.dbfc.contact_qp import ContactPath
from dbfc_gym.dbfc.inverse_dynamics import PostureReference
from dbfc_gym.errors import ConfigurationError, InvalidCommandError, UnknownFrameError
from dbfc_gym.model import native
from dbfc_gym.model.native import native_available, robot_model
from dbfc_gym.model.robots import ROBOTS

needs_native = pytest.mark.skipif(not native_available(), reason="dbfc_native is not installed")
TOL = 1e-9
"""Agreement of τ [N·m] and F̂ [N, N·m], relative to max(1, the largest entry)."""


def test_native_backend_is_installed() -> None:
    """The README's commands install dbfc_native: a missing one is a broken install, not a skip
    (set DBFC_GYM_NO_NATIVE=1 on a machine without a C++ compiler)."""
    if os.environ.get("DBFC_GYM_NO_NATIVE") == "1":
        pytest.skip("DBFC_GYM_NO_NATIVE=1: the python backend only")
    assert native_available(), native._load()[1]


def _pair(
    robot: str, contacts: dict[str, ContactSurface] | None = None, **options
) -> tuple[DBFCController, DBFCController]:
    return (
        DBFCController(robot_model(robot, "python"), contacts=contacts, **options),
        DBFCController(robot_model(robot, "native"), contacts=contacts, **options),
    )


def _state(robot, rng: np.random.Generator, spread: float, speed: float) -> tuple[np.ndarray, np.ndarray]:
    qpos = robot.keyframes[robot.spec.stand_keyframe].copy()
    qpos[7:] += rng.uniform(-spread, spread, size=robot.na)
    quat = qpos[3:7] + rng.uniform(-spread, spread, size=4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    return qpos, rng.normal(scale=speed, size=robot.nv)


def _assert_agree(a, b) -> None:
    assert a.contact.path is b.contact.path
    assert a.contact_names == b.contact_names
    F_scale = max(1.0, float(np.abs(a.contact.wrenches).max()))
    np.testing.assert_allclose(b.contact.wrenches, a.contact.wrenches, atol=TOL * F_scale, rtol=0)
    tau_scale = max(1.0, float(np.abs(a.tau_ff).max()))
    np.testing.assert_allclose(b.tau_ff, a.tau_ff, atol=TOL * tau_scale, rtol=0)
    np.testing.assert_allclose(b.tau, a.tau, atol=TOL * tau_scale, rtol=0)
    np.testing.assert_array_equal(b.clipped, a.clipped)
    np.testing.assert_allclose(b.centroidal_target, a.centroidal_target, atol=1e-9, rtol=1e-12)
    assert np.all(np.isfinite(b.ctrl))


@needs_native
@settings(max_examples=int(os.environ.get("DBFC_NATIVE_EXAMPLES", 1000)), suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    setup=st.sampled_from(["humanoid", "g1", "humanoid+hand", "humanoid+posture", "g1+posture"]),
    support=st.sampled_from(["both", "left", "right"]),
    n_tasks=st.integers(0, 2),
    spread=st.sampled_from([0.02, 0.1, 0.3]),
    demand=st.sampled_from([0.3, 3.0, 30.0]),
    limit=st.booleans(),
)
def test_native_step_equals_the_python_reference(seed, setup, support, n_tasks, spread, demand, limit) -> None:
    """Random states and commands, every option of the step (eq (20)'s posture reference too): τ
    and F̂ to 1e-9 (relative), same contact path (direct, QP, least squares), same clipping."""
    py, nat = pairs_cache()[setup]
    rng = np.random.default_rng(seed)
    robot = py.robot
    qpos, qvel = _state(robot, rng, spread, 0.1 + spread)
    names = list(py.contacts)
    feet = ["left", "right"]
    contacts = names if support == "both" else [support, *(n for n in names if n not in feet)]
    swing = {} if support == "both" else {next(f for f in feet if f != support): rng.normal(scale=demand, size=6)}
    frames = [*robot.spec.hands, robot.spec.torso_frame]
    tasks = []
    for k in range(n_tasks):
        frame = frames[rng.integers(len(frames))]
        point = None if k == 0 else robot.keyframes[robot.spec.stand_keyframe][0:3] + rng.uniform(-0.3, 0.3, 3)
        tasks.append(TaskWrench(frame, rng.normal(scale=demand * 5, size=3), rng.normal(scale=demand, size=3), point))
    limits = {contacts[0]: py.contacts[contacts[0]].f_min + rng.uniform(0.0, 400.0)} if limit else {}
    command = Command(
        rng.normal(scale=demand, size=3),
        rng.normal(scale=demand * 3, size=3),
        tasks=tasks,
        contacts=contacts,
        swing_accelerations=swing,
        normal_force_limits=limits,
        joint_targets=None if rng.random() < 0.5 else robot.keyframes[robot.spec.stand_keyframe][7:] + 0.1,
        joint_velocity_targets=None if rng.random() < 0.5 else rng.normal(size=robot.na),
    )
    a, b = py.compute(qpos, qvel, command), nat.compute(qpos, qvel, command)
    _assert_agree(a, b)


_PAIRS: dict[str, tuple[DBFCController, DBFCController]] = {}


def pairs_cache() -> dict[str, tuple[DBFCController, DBFCController]]:
    """The controller pairs, built once (fixtures do not mix with @given): each robot on its feet,
    with and without a posture reference on its waist, and the humanoid with a hand as a third
    contact."""
    if not _PAIRS:
        _PAIRS.update({name: _pair(name) for name in ROBOTS})
        for name in ROBOTS:
            waist = tuple(j for j in robot_model(name, "python").joint_names if j.startswith("waist"))
            _PAIRS[f"{name}+posture"] = _pair(name, posture=PostureReference(waist, 10.0, 100.0, 20.0))
        spec = ROBOTS["humanoid"]
        hand = ContactSurface.rectangle(spec.hands[0], 0.08, 0.08, mu=0.8, f_min=0.0)
        _PAIRS["humanoid+hand"] = _pair("humanoid", {**foot_contacts(spec), "hand": hand})
    return _PAIRS


@needs_native
def test_native_joint_qp_eq_18_equals_the_python_reference() -> None:
    py = DBFCController(robot_model("humanoid", "python"), method="full_qp")
    nat = DBFCController(robot_model("humanoid", "native"), method="full_qp")
    rng = np.random.default_rng(0)
    for _ in range(20):
        qpos, qvel = _state(py.robot, rng, 0.1, 0.3)
        command = Command(rng.normal(scale=2.0, size=3), rng.normal(scale=5.0, size=3))
        a, b = py.compute(qpos, qvel, command), nat.compute(qpos, qvel, command)
        assert a.contact.path is b.contact.path
        np.testing.assert_allclose(b.contact.wrenches, a.contact.wrenches, atol=1e-6)
        np.testing.assert_allclose(b.tau_ff, a.tau_ff, atol=1e-5)


@needs_native
def test_native_joint_qp_solves_redundant_equalities_as_the_reference() -> None:
    """Both legs straight (the zero pose): eq (18)'s equalities (16) base rows, (17) and K F = u
    are rank-deficient (23 of 24), consistent. The compiled QP eliminates them by a rank-revealing
    QR and takes the QP path as the reference's daqp does (eiquadprog on the whole problem refused
    them as redundant and fell back to the least-squares path, 1 cm·N·m off)."""
    py = DBFCController(robot_model("humanoid", "python"), method="full_qp")
    nat = DBFCController(robot_model("humanoid", "native"), method="full_qp")
    qpos = py.robot.keyframes[py.robot.spec.stand_keyframe].copy()
    qpos[7:] = 0.0
    qvel = np.zeros(py.robot.nv)
    command = Command(np.array([0.5, 0.2, 0.0]), np.array([1.0, 0.0, 2.0]))
    py.update(qpos, qvel)
    problem = py.formulate(command)
    nv, nf = py.robot.nv, problem.K.shape[1]
    CE = np.block([
        [py.robot.M[:6], -problem.J_contact[:, :6].T],
        [problem.J, np.zeros((problem.J.shape[0], nf))],
        [np.zeros((6, nv)), problem.K],
    ])  # fmt: skip
    sv = np.linalg.svd(CE, compute_uv=False)
    assert np.sum(sv > 1e-10 * sv[0]) == CE.shape[0] - 1
    a, b = py.compute(qpos, qvel, command), nat.compute(qpos, qvel, command)
    assert a.contact.path is b.contact.path is ContactPath.QP
    np.testing.assert_allclose(b.contact.wrenches, a.contact.wrenches, atol=1e-6)
    np.testing.assert_allclose(b.tau_ff, a.tau_ff, atol=1e-5)
    assert b.dynamics.residual < 1e-9


@needs_native
@pytest.mark.parametrize("kernels", ["generic", "avx2"])
@pytest.mark.parametrize("shape", [(41, 29), (47, 35), (3, 7), (13, 1), (9, 4), (11, 5), (14, 10), (40, 31), (52, 36)])
def test_eq_20_kernels_solve_the_regularized_least_squares_problem(kernels: str, shape: tuple[int, int]) -> None:
    """Each instruction-set variant of the eq (20) kernels against numpy's SVD least squares, with
    eq (20)'s structure: 6 base rows, the joint rows scaled by √γ = 1e-4, the contact rows, and
    w_q = 1e-6, at sizes n % 4 = 0-3 and below 4 (the kernels work in blocks of four columns).
    cond(XᵀX + w I) ~ 1e8 here, where the Cholesky solve alone is off by ~3e-9: the
    tolerance holds only with the refinement step."""
    from dbfc_native import _core

    rng = np.random.default_rng(shape[0])
    X = rng.normal(size=shape)
    X[6 : shape[1]] *= 1e-4
    y = rng.normal(size=shape[0])
    w = 1e-6
    try:
        q = _core.regularized_least_squares(X, y, w, kernels)
    except ValueError as error:
        if "lacks AVX2" not in str(error):
            raise  # a factorisation that fails on this SPD problem is a bug, not a skip
        pytest.skip(str(error))
    stacked = np.vstack([X, np.sqrt(w) * np.eye(shape[1])])
    exact = np.linalg.lstsq(stacked, np.concatenate([y, np.zeros(shape[1])]), rcond=None)[0]
    np.testing.assert_allclose(q, exact, atol=2e-11 * np.abs(exact).max(), rtol=0)


@needs_native
def test_eq_20_kernel_choice_is_reported_and_a_bad_one_refused() -> None:
    """DBFC_NATIVE_KERNELS forces a variant; a name that is not built is a clear error."""
    import subprocess
    import sys

    from dbfc_native import _core

    assert _core.dense_kernels() in ("avx2", "generic")
    probe = "import dbfc_native._core as c; print(c.dense_kernels())"
    run = {"capture_output": True, "text": True, "check": False}
    forced = subprocess.run([sys.executable, "-c", probe], env={**os.environ, "DBFC_NATIVE_KERNELS": "generic"}, **run)
    assert forced.stdout.strip() == "generic", forced.stderr
    bad = subprocess.run([sys.executable, "-c", probe], env={**os.environ, "DBFC_NATIVE_KERNELS": "sse9"}, **run)
    assert bad.returncode != 0 and "unknown dense kernels 'sse9'" in bad.stderr
    with pytest.raises(ValueError, match="unknown dense kernels"):
        _core.regularized_least_squares(np.eye(2), np.ones(2), 1e-6, "sse9")


@needs_native
def test_bad_input_gets_the_same_errors_on_both_backends() -> None:
    py, nat = _pair("humanoid")
    qpos, qvel = py.robot.keyframes["stand"].copy(), np.zeros(py.robot.nv)
    bad_state = qpos.copy()
    bad_state[10] = np.nan
    cases = [
        (lambda c: c.compute(bad_state, qvel, Command()), InvalidCommandError, "finite"),
        (lambda c: c.compute(qpos[:-1], qvel, Command()), InvalidCommandError, "shape"),
        (lambda c: c.compute(qpos, qvel, Command(tasks=[TaskWrench("no_such_site")])), UnknownFrameError, "no site"),
        (lambda c: c.compute(qpos, qvel, Command(contacts=("middle",))), UnknownFrameError, "unknown contact"),
        (lambda c: c.compute(qpos, qvel, Command(contacts=())), InvalidCommandError, "at least one"),
        (lambda c: c.compute(qpos, qvel, Command(joint_targets=np.zeros(3))), InvalidCommandError, "joint_targets"),
        (lambda c: c.compute(qpos, qvel, Command(normal_force_limits={"left": 1.0})), InvalidCommandError, "f_min"),
    ]
    for call, error, message in cases:
        for controller in (py, nat):
            with pytest.raises(error, match=message):
                call(controller)
    with pytest.raises(InvalidCommandError):
        Command(com_acceleration=[np.inf, 0, 0])


@needs_native
def test_native_backend_stands_and_matches_python_over_a_pushed_rollout() -> None:
    """Closed loop: the plant driven by the native torques; the reference computed on the same
    states agrees at every step, through a push that takes the QP to its least-squares path."""
    from dbfc_gym import Plant
    from dbfc_gym.laws.balance import BalanceController

    py, nat = _pair("humanoid")
    plant = Plant("humanoid")
    plant.reset()
    balance = BalanceController.over_feet(nat, plant.data.qpos, plant.data.qvel)
    torso = plant.model.body(plant.spec.push_body).id
    paths = set()
    for _ in range(1500):
        d = plant.data
        # 20 N·s, 0.8 of what this controller survives forward: 25 N·s sits on the boundary, where
        # round-off (FMA or not) decides the outcome.
        d.xfrc_applied[torso, 0] = 200.0 if 1.0 <= d.time < 1.1 else 0.0
        nat.update(d.qpos, d.qvel)
        command = balance.command()
        b = nat.solve(command)
        a = py.compute(d.qpos, d.qvel, command)
        _assert_agree(a, b)
        paths.add(b.contact.path.value)
        plant.step(b.ctrl)
        assert not plant.has_fallen(), f"fell at t = {d.time:.3f} s"
    assert {"qp", "least_squares"} <= paths


def test_native_missing_is_a_clear_error_and_the_default_falls_back_with_one_warning(monkeypatch) -> None:
    monkeypatch.setattr(native, "_load", lambda: (None, "No module named 'dbfc_native'"))
    monkeypatch.setattr(native, "_warned", False)
    with pytest.raises(ConfigurationError, match=r"pip install \./native"):
        DBFCController(backend="native")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        first, second = DBFCController(), DBFCController()
    assert first.backend == second.backend == "python"
    assert len([w for w in caught if "dbfc_native is not available" in str(w.message)]) == 1
    with pytest.raises(ConfigurationError, match="unknown backend"):
        DBFCController(backend="cuda")


@needs_native
def test_cone_and_clarabel_run_on_python_and_are_refused_by_native() -> None:
    assert DBFCController(friction="cone", solver="clarabel").backend == "python"
    with pytest.raises(ConfigurationError, match="backend='python'"):
        DBFCController(backend="native", friction="cone", solver="clarabel")


def test_native_model_has_mujocos_dimensions() -> None:
    for name, spec in ROBOTS.items():
        model = mujoco.MjModel.from_xml_path(str(spec.xml_path))
        robot = robot_model(name)
        assert (robot.nq, robot.nv) == (model.nq, model.nv)


@needs_native
@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_native_model_computes_the_dynamics_when_first_read(name: str) -> None:
    """An update with ``dynamics=False`` (the Python-side updates) gives the kinematic terms of a full
    one at once and M, N and J̇q̇ bit for bit when first read, never a previous state's."""
    spec = ROBOTS[name]
    model = mujoco.MjModel.from_xml_path(str(spec.xml_path))
    data = mujoco.MjData(model)
    full, lazy = (native.native_module().RobotModel(str(spec.xml_path)) for _ in range(2))
    rng = np.random.default_rng(5)
    frames = [f for f in range(full.nframes) if f % 7 == 0]
    for _ in range(6):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.qpos[7:] += rng.normal(scale=0.2, size=model.nq - 7)
        data.qvel[:] = rng.normal(scale=0.5, size=model.nv)
        mujoco.mj_normalizeQuat(model, data.qpos)
        full.update_from_mujoco(data.qpos, data.qvel)
        lazy.update_from_mujoco(data.qpos, data.qvel, False)
        for term in ("q", "v", "com", "com_velocity", "angular_momentum"):
            np.testing.assert_array_equal(getattr(lazy, term), getattr(full, term))
        for f in frames:
            for term in ("frame_position", "frame_rotation", "frame_velocity", "frame_jacobian"):
                np.testing.assert_array_equal(getattr(lazy, term)(f), getattr(full, term)(f))
        dynamic_terms = {
            "M": lambda r: r.M,
            "N": lambda r: r.N,
            "J̇q̇": lambda r: r.frame_bias_acceleration(frames[-1]),
            "point J̇q̇": lambda r: r.point_bias_acceleration(frames[-1], np.array([0.1, 0.0, 0.0])),
        }
        for term, read in dynamic_terms.items():  # each the first read after a kinematic update
            lazy.update_from_mujoco(data.qpos, data.qvel, False)
            np.testing.assert_array_equal(read(lazy), read(full), err_msg=term)


@needs_native
@pytest.mark.parametrize(("env_id", "robot"), [*(("Balance-v0", r) for r in sorted(ROBOTS)), ("Lift-v0", "humanoid")])
def test_native_sensors_equal_the_python_measurement(env_id: str, robot: str) -> None:
    """The compiled sensors give the reference's foot wrenches, COPs and observation terms on states
    with one foot, two feet and none loaded, with pushes on a foot (which cfrc_ext includes), and
    with a task's objects in the scene (Lift-v0: their bodies and joints after the robot's)."""
    import gymnasium as gym

    from envs.observation import NativeSensors, measure

    env = gym.make(f"dbfc_gym/{env_id}", robot=robot, action_mode="torque", random_pushes=False).unwrapped
    assert isinstance(env._sensors, NativeSensors)
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    foot = env.plant.foot_bodies[0]
    loads = set()
    for i in range(150):
        env.data.xfrc_applied[foot] = rng.normal(scale=30.0, size=6) if i % 3 == 0 else 0.0
        _, _, terminated, _, _ = env.step(rng.uniform(-0.4, 0.4, env.action_space.shape))
        reference, native_ = measure(env), env.measurement
        np.testing.assert_allclose(native_.wrenches, reference.wrenches, rtol=0, atol=1e-9)
        np.testing.assert_allclose(native_.cops, reference.cops, rtol=0, atol=1e-12)
        assert native_.sites.tobytes() == reference.sites.tobytes()
        np.testing.assert_allclose(native_.support_center, reference.support_center, rtol=0, atol=1e-12)
        np.testing.assert_allclose(native_.observation, reference.observation, rtol=0, atol=1e-12)
        loads.add(int(np.sum(reference.wrenches[:, 2] > 1.0)))
        if terminated:
            env.reset()
    assert loads == {0, 1, 2}
