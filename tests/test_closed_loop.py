"""The compiled closed loop (the DBFC step and mj_step taking turns in C++) against the Python loop
it stands in for: the same trajectories bit for bit, the same errors, and where it is used."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import dbfc_gym  # noqa: F401
import envs.walk as walk_env
from dbfc_gym.dbfc.native_step import ClosedLoop
from dbfc_gym.errors import InvalidCommandError
from dbfc_gym.model.native import native_available, native_module
from dbfc_gym.sim.plant import DIVERGENCE_WARNINGS, mujoco_function_address
from dbfc_gym.walking.stretch import begin_stretch, finish_stretch

pytestmark = pytest.mark.skipif(not native_available(), reason="dbfc_native is not built")


def _env(mode: str, robot: str = "humanoid", closed: bool = True, env_id: str = "dbfc_gym/Balance-v0", **kwargs):
    env = gym.make(env_id, action_mode=mode, robot=robot, **kwargs).unwrapped
    if not closed:
        env.actions.closed_loop = None
    return env


def _drive(env, steps: int, record, push: float = 3.0, noise: float = 0.15, seed: int = 3) -> list[tuple]:
    """``steps`` policy steps of the scripted actions with noise (a zero action in PD mode: random
    ones), a push at step 5 that ends inside a policy step (0.056 s: after the 8th physics step of
    one, splitting its span); ``record(obs, reward, info)`` after each. Stops at termination."""
    env.reset(seed=seed)
    rng = np.random.default_rng(0)
    out = []
    for i in range(steps):
        if i == 5:
            env.push(np.array([push, push / 2, 0.0]) * env.robot.mass, 0.056)
        action = env.actions.scripted_action() + noise * rng.standard_normal(env.action_space.shape)
        obs, reward, terminated, _, info = env.step(np.clip(action, -1, 1).astype(np.float32))
        out.append(record(obs, reward, info))
        if terminated:
            break
    env.close()
    return out


def _rollout(mode: str, robot: str, closed: bool, steps: int = 40, **kwargs) -> list[tuple]:
    """Scripted actions with noise, a push that ends inside a policy step, random pushes on."""
    env = _env(mode, robot, closed, **kwargs)
    assert env.actions.spans_physics == closed

    def record(obs, reward, info):
        values = env.last_command_values or {}
        return (obs, reward, env.data.qpos.copy(), env.data.ctrl.copy(), info["effort"], info["desired_wrenches"],
                info["qp_residual"], env.robot.updates, *(np.array(v) for v in values.values()))  # fmt: skip

    return _drive(env, steps, record)


@pytest.mark.parametrize(
    ("mode", "robot", "kwargs"),
    [
        ("dbfc", "humanoid", {}),
        ("dbfc_residual", "humanoid", {}),
        ("dbfc_residual", "humanoid", {"dbfc_frequency": 250.0}),
        ("dbfc_residual", "humanoid", {"posture": {"weight": 10.0}, "cop_margin": 0.0}),
        ("dbfc", "g1", {}),
        ("dbfc_residual", "g1", {}),
        ("dbfc_residual", "humanoid", {"env_id": "dbfc_gym/Posture-v0"}),  # eq (26) on MuJoCo's torso state
        ("dbfc_residual", "g1", {"env_id": "dbfc_gym/Posture-v0", "dbfc_frequency": 250.0}),
        ("dbfc", "humanoid", {"env_id": "dbfc_gym/Posture-v0"}),
    ],
)
def test_closed_loop_is_the_python_loop_bit_for_bit(mode: str, robot: str, kwargs: dict) -> None:
    closed, python = _rollout(mode, robot, True, **kwargs), _rollout(mode, robot, False, **kwargs)
    assert len(closed) == len(python) > 10
    for a, b in zip(closed, python, strict=True):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize(
    ("env_id", "mode", "spans"),
    [
        ("dbfc_gym/Balance-v0", "dbfc", True),
        ("dbfc_gym/Balance-v0", "dbfc_residual", True),  # the standing law, evaluated in C++
        ("dbfc_gym/Posture-v0", "dbfc", True),
        ("dbfc_gym/Posture-v0", "dbfc_residual", True),  # the standing law and eq (26) in C++
        ("dbfc_gym/Lift-v0", "dbfc", True),  # eq (32)'s integral in C++ after every physics step
        ("dbfc_gym/Lift-v0", "dbfc_residual", True),  # the standing law, eq (29) and (32) in C++
        ("dbfc_gym/Walk-v0", "dbfc", True),  # the walker's tracking laws, evaluated in C++
        ("dbfc_gym/Walk-v0", "dbfc_residual", True),
        ("dbfc_gym/Recover-v0", "dbfc", True),  # standing: the law, trigger and torso task in C++
        ("dbfc_gym/Recover-v0", "dbfc_residual", True),
    ],
)
def test_where_the_closed_loop_runs(env_id: str, mode: str, spans: bool) -> None:
    """Where several physics steps run in one compiled call (at the reset state: a walker standing
    before its first step)."""
    env = _env(mode, env_id=env_id)
    assert env.actions.closed_loop is not None
    env.reset(seed=0)
    env.pushes.apply(env.data)  # as a step starts
    assert (env.actions.spans_physics and env._steady_steps(env.n_substeps) > 1) == spans
    env.step(env.actions.scripted_action())  # either path runs
    assert env.last_output is not None


def test_python_backend_has_no_closed_loop() -> None:
    env = _env("dbfc", backend="python")
    assert env.actions.closed_loop is None and not env.actions.spans_physics


@pytest.mark.parametrize("closed", [True, False])
def test_divergence_and_bad_state_are_reported_alike(closed: bool) -> None:
    env = _env("dbfc", closed=closed)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    env.reset(seed=0)
    env.data.qvel[:] = 1e12  # MuJoCo resets the state after the first physics step
    _, _, terminated, _, info = env.step(zero)
    assert terminated and info["diverged"] and env.data.time == pytest.approx(env.model.opt.timestep)
    env.reset(seed=0)
    env.data.qpos[3] = np.nan
    with pytest.raises(InvalidCommandError, match="finite"):
        env.step(zero)


@pytest.mark.parametrize(("env_id", "mode"), [("dbfc_gym/Lift-v0", "torque"), ("dbfc_gym/Lift-v0", "dbfc"),
                                              ("dbfc_gym/Balance-v0", "pd")])  # fmt: skip
def test_run_physics_stops_at_a_divergence(env_id: str, mode: str) -> None:
    """A diverging state in the compiled physics steps (run_physics, the closed loop with a COP
    feedback) ends the step after the first physics step, reported, with no NaN in the task state."""
    env = gym.make(env_id, action_mode=mode).unwrapped
    assert env.actions.spans_physics
    env.reset(seed=0)
    env.data.qvel[:] = 1e12  # MuJoCo resets the state after the first physics step
    _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert terminated and info["diverged"] and env.data.time == pytest.approx(env.model.opt.timestep)
    if env_id == "dbfc_gym/Lift-v0":
        assert np.all(np.isfinite(env.cop_feedback.shift))


def test_link_refuses_copies_and_mismatched_arrays() -> None:
    env = _env("dbfc")
    module, address = native_module(), mujoco_function_address()
    model, data = env.model, env.data
    with pytest.raises(TypeError):  # a strided view: the loop would read a copy
        module.MujocoLink(address, model, data, data.qpos[::2], data.qvel, list(DIVERGENCE_WARNINGS))
    with pytest.raises(ValueError, match="out of range"):
        module.MujocoLink(address, model, data, data.qpos, data.qvel, [99])
    short = module.MujocoLink(address, model, data, data.qpos[:7], data.qvel, list(DIVERGENCE_WARNINGS))
    loop = env.actions.closed_loop
    loop.link = short
    env.reset(seed=0)
    with pytest.raises(InvalidCommandError, match="do not match"):
        env.step(env.actions.scripted_action())


def test_timed_link_counts_the_physics() -> None:
    env = _env("dbfc", random_pushes=False)
    link = env.actions.closed_loop.link
    link.timed = True
    env.reset(seed=0)
    start = env.data.time
    env.step(env.actions.scripted_action())
    assert env.data.time == pytest.approx(start + env.dt)
    assert 0.0 < link.physics_seconds < 1.0


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="reads Linux's /proc/self/maps")
def test_mujoco_function_address_is_in_the_libmujoco_the_package_loaded() -> None:
    address = mujoco_function_address()
    maps = [line.split() for line in Path("/proc/self/maps").read_text().splitlines() if "libmujoco" in line]
    assert len({m[-1] for m in maps}) == 1  # no second copy of MuJoCo was loaded for the address
    ranges = [tuple(int(x, 16) for x in m[0].split("-")) for m in maps]
    assert any(low <= address < high for low, high in ranges)


def _count_dbfc_steps(env) -> list[int]:
    """A counter of the DBFC steps ``env`` takes from now on: its controller's solves in the Python
    loop, the model updates inside the compiled closed loop's runs (one a solve)."""
    count = [0]
    solve, loop = env.dbfc.solve, env.actions.closed_loop

    def counted_solve(command):
        count[0] += 1
        return solve(command)

    env.dbfc.solve = counted_solve
    if loop is not None:
        run = loop.run

        def counted_run(*args, **kwargs):
            before = env.robot.updates
            out = run(*args, **kwargs)
            count[0] += env.robot.updates - before
            return out

        loop.run = counted_run
    return count


@pytest.mark.parametrize(
    ("mode", "robot", "kwargs"),
    [
        ("dbfc", "humanoid", {}),
        ("dbfc_residual", "humanoid", {}),
        ("dbfc_residual", "humanoid", {"dbfc_frequency": 250.0}),
        ("dbfc_residual", "g1", {}),
    ],
)
def test_walking_closed_loop_is_the_python_loop_bit_for_bit(mode: str, robot: str, kwargs: dict, monkeypatch) -> None:
    """Walk-v0 through a lift-off, a swing, a push and a touchdown: the closed loop (the walker's references
    sampled per stretch, the capture-point adaptations inside it, the touchdown watched, the stretches
    of a swing or a double support going on from one loop to the next, its feedback laws in C++) against
    the walker's command built in Python at every physics step, bit for bit (log(R_des Rᵀ) of
    :func:`~dbfc_gym.spatial.rotation_error` rounds as Eigen's product does); the same DBFC steps
    and footsteps."""
    runs = []
    # The compiled stretches' adaptations, those that retargeted, stretches continued (in double support).
    adapted = [0, 0, 0, 0]
    finish = walk_env.finish_stretch

    def counted_finish(walker, stretch):
        adapted[2] += stretch.continued
        adapted[3] += stretch.continued and walker.gait.double_support
        taken = stretch.take_adaptations()  # what finish_stretch hands back, then again for it
        if taken is not None:
            adapted[0], adapted[1] = adapted[0] + taken[0], adapted[1] + taken[1]
            walker.gait.take_adaptations(taken[2], taken[3], stretch.swing_corrections)
        finish(walker, stretch)

    monkeypatch.setattr(walk_env, "finish_stretch", counted_finish)
    for closed in (True, False):
        env = _env(mode, robot, closed, env_id="dbfc_gym/Walk-v0", **kwargs)
        assert env.actions.spans_physics == closed
        env.reset(seed=3)
        dbfc_steps = _count_dbfc_steps(env)

        rng = np.random.default_rng(0)
        qpos = []
        for i in range(80):
            if i == 30:  # 0.05 s: ends inside a policy step, so a stretch ends on it
                env.push(np.array([0.0, 0.8, 0.0]) * env.robot.mass, 0.05)
            action = env.actions.scripted_action() + 0.1 * rng.standard_normal(env.action_space.shape)
            _, _, terminated, _, _ = env.step(np.clip(action, -1, 1).astype(np.float32))
            assert not terminated
            qpos.append(env.data.qpos.copy())
        runs.append((np.array(qpos), dbfc_steps[0], dict(env.walker.n_steps_taken)))
        env.close()
    (closed_q, closed_solves, closed_steps), (python_q, python_solves, python_steps) = runs
    assert closed_steps == python_steps and sum(closed_steps.values()) >= 1
    assert closed_solves == python_solves == 80 * env.n_substeps // env.dbfc_every
    assert adapted[0] >= 5 and adapted[1] >= 1  # inside the compiled stretches, some retargeting the swing
    assert adapted[2] >= 5  # stretches that took the walker's step after them and went on
    assert adapted[3] >= 5 and adapted[2] - adapted[3] >= 5  # in both phases
    np.testing.assert_array_equal(closed_q, python_q)


@pytest.mark.parametrize(
    ("mode", "robot"), [("dbfc", "humanoid"), ("dbfc_residual", "humanoid"), ("dbfc_residual", "g1")]
)
def test_recover_closed_loop_is_the_python_loop_bit_for_bit(mode: str, robot: str) -> None:
    """Recover-v0 with pushes that make the robot step: standing, the closed loop runs the capture-
    point law, the stepping trigger and the torso task in C++ and stops after the physics step that
    triggers a step (the stepper's phases then run in Python until it stands again); against the
    Python loop at every physics step, bit for bit, with the same steps taken."""
    runs = []
    for closed in (True, False):
        env = _env(mode, robot, closed, env_id="dbfc_gym/Recover-v0", random_pushes=False)
        env.reset(seed=5)
        dbfc_steps = _count_dbfc_steps(env)
        rng = np.random.default_rng(0)
        record, spans = [], []
        for i in range(130):
            if i in (10, 70):
                env.push(np.array([1.0, 0.4 - 0.8 * (i == 70), 0.0]) * 4.0 * env.robot.mass, 0.1)
            spans.append(env.actions.spans_physics)
            action = env.actions.scripted_action() + 0.05 * rng.standard_normal(env.action_space.shape)
            obs, reward, terminated, _, info = env.step(np.clip(action, -1, 1).astype(np.float32))
            assert not terminated
            values = env.last_command_values
            record.append((obs, reward, env.data.qpos.copy(), env.data.ctrl.copy(), info["desired_wrenches"],
                           *(np.array(v) for v in values.values())))  # fmt: skip
        runs.append((record, dbfc_steps[0], env.stepper.steps_taken, spans))
        env.close()
    (closed, closed_solves, closed_steps, closed_spans), (python, python_solves, python_steps, _) = runs
    assert closed_steps == python_steps >= 1
    assert closed_solves == python_solves == 130 * env.n_substeps
    assert any(closed_spans) and not all(closed_spans)  # in C++ standing, in Python stepping
    for a, b in zip(closed, python, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_walker_stretch_starts_the_preview_samples_inside_it() -> None:
    """A stretch runs through preview samples (only lift-off, touchdown and adaptation end one):
    its C(t) rows past a sample boundary are the new sample's, as the walker's advance makes it."""
    env = gym.make("dbfc_gym/Walk-v0", action_mode="torque", random_pushes=False).unwrapped
    env.reset(seed=0)
    walker, dt = env.walker, env._timestep
    t = float(env.data.time)
    n = walker.steady_steps(t, dt, 10)
    times = t + dt * np.arange(n)
    assert n == 10 and any(walker.preview.sample_due(s) for s in times[1:])
    twin = gym.make("dbfc_gym/Walk-v0", action_mode="torque", random_pushes=False).unwrapped
    twin.reset(seed=0)
    stretch = walker.stretch(times)
    for k, s in enumerate(times):  # the walker advanced step by step, as the Python loop does
        twin.walker.advance(float(s), twin.robot)
        np.testing.assert_allclose(stretch.com[k], twin.walker.reference_com(float(s))[0], rtol=0, atol=1e-15)


@pytest.mark.parametrize("robot", ["humanoid", "g1"])
def test_compiled_stretch_leaves_the_walker_where_the_python_stretch_does(robot: str) -> None:
    """dbfc_gym.walking.stretch's compiled stretch (the rows in C++, all at once) against WalkingController.stretch on
    twin walkers, in single support through a preview sample and an IK solve: the same preview
    state, IK solution and IK time, bit for bit (the rows themselves: the loop test above)."""
    envs = []
    for _ in range(2):
        env = _env("dbfc_residual", robot, env_id="dbfc_gym/Walk-v0", random_pushes=False)
        env.reset(seed=1)
        for _ in range(100):  # into the first swing
            env.step(env.actions.scripted_action())
            if env.walker.gait.swing is not None and env.data.time > env.walker.gait.swing.trajectory.start_time + 0.1:
                break
        envs.append(env)
    (python, compiled), dt = envs, envs[0]._timestep
    assert python.walker.gait.swing is not None
    t = float(python.data.time)
    times = t + dt * np.arange(10)  # one policy step: a preview sample and an IK solve start inside
    sample, solved = python.walker.preview._t, python.walker._ik_time
    stretch = python.walker.stretch(times)
    assert python.walker.preview._t > sample and python.walker._ik_time > solved  # both advanced inside it
    frame = compiled.walker.stretch_frame(times)
    assert frame.contacts == stretch.contacts and frame.swing == stretch.swing
    np.testing.assert_array_equal(frame.normal_force_limits, stretch.normal_force_limits)
    r = frame  # no rows: the compiled stretch writes them
    swing = (r.swing_position, r.swing_velocity, r.swing_acceleration, r.swing_rotation, r.swing_yaw_rate,
             r.swing_yaw_acceleration)  # fmt: skip
    nominal = compiled.actions.closed_loop.tracking_nominal(
        True, r.com, r.com_velocity, r.com_acceleration, compiled.walker.com_kp, compiled.walker.com_kd, 1.0, None,
        (frame.swing, compiled.walker.sole_frame(frame.swing), swing, (1.0, 1.0, 1.0, 1.0)), r.joint_targets,
        r.joint_velocity_targets, frame.normal_force_limits,
    )  # fmt: skip
    live = begin_stretch(compiled.walker, times, nominal)
    finish_stretch(compiled.walker, live)
    assert nominal.rows == len(times)
    with pytest.raises(ValueError, match="q has the wrong size"):  # the state is written in place, never resized
        live.ik_into(np.empty(3), np.empty(compiled.walker.ik.nv), np.empty(18))
    with pytest.raises(ValueError, match="lift-off ends a double support"):  # this stretch has a swing
        live.set_lift_off(t + 1.0)
    a, b = python.walker, compiled.walker
    assert a.preview._t == b.preview._t and a._ik_time == b._ik_time
    pa, pb = a.preview, b.preview
    for x, y in [(pa._X, pb._X), (pa._u, pb._u), (pa.controller._X, pb.controller._X), (a._ik_q, b._ik_q),
                 (pa.controller._X_prev, pb.controller._X_prev), (pa.controller._jerk, pb.controller._jerk),
                 (a._ik_solution.v, b._ik_solution.v)]:  # fmt: skip
        np.testing.assert_array_equal(x, y)
    assert a._ik_solution.iterations == b._ik_solution.iterations
    # A non-finite IK warm start: the same clear error as WholeBodyIK.solve_level, the walker untouched.
    b._ik_q, b._ik_time, sample = b._ik_q.copy(), -1.0, pb._t
    b._ik_q[10] = np.nan
    with pytest.raises(InvalidCommandError, match="walker stretch"):
        begin_stretch(b, times + 10 * dt, nominal)
    assert pb._t == sample and b._ik_time == -1.0


def test_recover_nominal_refuses_bad_configurations() -> None:
    """A RecoverNominal needs two soles and a torso frame in range, and, for the residual law, a link
    that reads the feet's loads (mj_rnePostConstraint): refused with a clear error, nothing run."""
    env = _env("dbfc_residual", env_id="dbfc_gym/Recover-v0", random_pushes=False)
    env.reset(seed=0)
    loop, values = env.actions.closed_loop, env.values_from_action(np.zeros(env.action_space.shape))
    command = env.actions._command(values)
    law, trigger, torso = env._loop_config
    time = env.data.time
    bad = [
        loop.recover_nominal(True, {**law, "soles": law["soles"][:1]}, trigger, torso, values),
        loop.recover_nominal(True, law, trigger, (10_000, 1.0, 1.0), values),
        loop.recover_nominal(True, law, {**trigger, "foot_bodies": [0, 10_000]}, torso, values),
    ]
    for nominal in bad:
        with pytest.raises(InvalidCommandError):
            loop.run(command, 2, 1, 0, None, np.zeros((2, env.model.nu)), nominal)
    bare = ClosedLoop(env.dbfc, env.model, env.data, *env.robot_state(), mujoco_function_address(), [])
    with pytest.raises(InvalidCommandError, match="mj_rnePostConstraint"):
        bare.run(command, 2, 1, 0, None, np.zeros((2, env.model.nu)), env._closed_loop_nominal(bare, True, values))
    assert env.data.time == time


def test_posture_nominal_refuses_a_torso_it_cannot_read() -> None:
    """Posture-v0's nominal reads MuJoCo's torso body and adds to the command's one torso task: a
    body out of range, or a command without that task, is refused before any physics step."""
    env = _env("dbfc_residual", env_id="dbfc_gym/Posture-v0", random_pushes=False)
    env.reset(seed=0)
    loop, values = env.actions.closed_loop, env.values_from_action(np.zeros(env.action_space.shape))
    command, time = env.actions._command(values), env.data.time
    frame = env.dbfc.task_frame(env.robot.spec.torso_frame)
    for body, task_frame in ((10_000, frame), (env.torso_body, frame + 1)):
        nominal = env.actions._loop_nominal((body, task_frame, np.eye(3), 1.0, 1.0))
        with pytest.raises(InvalidCommandError):
            loop.run(command, 2, 1, 0, None, np.zeros((2, env.model.nu)), nominal)
    assert env.data.time == time


def _lift_rollout(mode: str, robot: str, compiled: bool, steps: int = 60) -> list[tuple]:
    """Lift-v0 with a mass dropped inside a policy step (0.513 s) and a push: eq (32)'s integral in
    C++ after every physics step (and the residual's nominal in the closed loop), or in Python after
    each one."""
    env = gym.make("dbfc_gym/Lift-v0", action_mode=mode, robot=robot, drop_times=[0.513]).unwrapped
    assert env._physics_feedback() is not None
    if not compiled:
        env._compiled_cop = None
    assert env._advances_every_physics_step() != compiled

    def record(obs, reward, info):
        values = env.last_command_values or {}
        return (obs, reward, env.data.qpos.copy(), env.cop_feedback.shift.copy(), info["n_dropped"],
                info["lift_force"], *(np.array(v) for v in values.values()))  # fmt: skip

    return _drive(env, steps, record, push=1.0, noise=0.1)


@pytest.mark.parametrize(
    ("mode", "robot"),
    [("torque", "humanoid"), ("pd", "humanoid"), ("dbfc", "humanoid"), ("dbfc_residual", "humanoid"), ("dbfc", "g1")],
)
def test_compiled_cop_feedback_is_the_python_integral_bit_for_bit(mode: str, robot: str) -> None:
    """Lift-v0's COP feedback (eq 32) in C++ (``dbfc_native.CopFeedback``: the COP from cfrc_ext as
    Plant.total_cop measures it), run by run_physics and the closed loop over whole spans (with the
    residual's nominal of eq 24, 29 and 32: BalanceNominal.set_lift), against CopIntegrator.update
    after every physics step in Python: the same trajectory, integral, drop and command, bit for
    bit."""
    compiled, python = _lift_rollout(mode, robot, True), _lift_rollout(mode, robot, False)
    assert len(compiled) == len(python) == 60
    assert compiled[24][4] == 0 and compiled[25][4] == 1  # dropped inside the 26th policy step (0.513 s)
    assert np.abs(compiled[-1][3]).max() > 1e-4  # the integral moved
    for a, b in zip(compiled, python, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_lift_runs_in_python_where_its_nominal_is_not_compiled() -> None:
    """A feed-forward mass that grows as masses land (``feedforward_drops``) keeps the residual's
    nominal in Python, every physics step; without the integral (K_i = 0) nothing moves after a
    physics step but the drops, and the steps run in one call up to each drop."""
    fed = _env("dbfc_residual", env_id="dbfc_gym/Lift-v0", feedforward_drops=True)
    assert not fed.actions.spans_physics and fed._physics_feedback() is not None
    off = _env("dbfc_residual", env_id="dbfc_gym/Lift-v0", cop_ki=0.0, drop_times=[0.013])
    assert off._physics_feedback() is None and not off.actions.spans_physics
    torque = _env("torque", env_id="dbfc_gym/Lift-v0", cop_ki=0.0, drop_times=[0.013])
    torque.reset(seed=0)
    torque.pushes.apply(torque.data)
    assert torque._steady_steps(torque.n_substeps) == 7  # the mass drops after the 7th step (t = 0.014 s)
    torque.step(np.zeros(torque.action_space.shape))
    assert torque.n_dropped() == 1


def test_cop_feedback_refuses_what_it_cannot_read() -> None:
    env = gym.make("dbfc_gym/Lift-v0", action_mode="torque").unwrapped
    env.reset(seed=0)
    module, plant = native_module(), env.plant
    feet, sites = plant.foot_bodies, plant.site_ids
    bad = [
        module.CopFeedback(1.0, 0.1, 0.002, [env.model.nbody], sites, plant.root_body),
        module.CopFeedback(1.0, 0.1, 0.002, feet, [sites[0], env.model.nsite], plant.root_body),
        module.CopFeedback(1.0, 0.1, 0.002, feet, sites[:1], plant.root_body),
        module.CopFeedback(1.0, 0.1, 0.0, feet, sites, plant.root_body),
    ]
    qpos = env.data.qpos.copy()
    for feedback in bad:
        with pytest.raises(ValueError):
            module.run_physics(plant.native_link(), 1, feedback)
    without = module.MujocoLink(
        mujoco_function_address(), env.model, env.data, env.data.qpos, env.data.qvel, list(DIVERGENCE_WARNINGS),
        mujoco_function_address("mj_rnePostConstraint"),
    )  # fmt: skip
    with pytest.raises(ValueError, match="mju_transformSpatial"):
        module.run_physics(without, 1, module.CopFeedback(1.0, 0.1, 0.002, feet, sites, plant.root_body))
    np.testing.assert_array_equal(env.data.qpos, qpos)  # refused before any physics step


def _pd_rollout(env_id: str, robot: str, compiled: bool, steps: int = 60) -> list[tuple]:
    env = gym.make(env_id, action_mode="pd", robot=robot).unwrapped
    assert env.actions.compiled is not None
    if not compiled:
        env.actions.compiled = None
    assert env.actions.spans_physics == compiled

    def record(obs, reward, info):
        return obs, reward, env.data.qpos.copy(), env.data.ctrl.copy(), info["effort"]

    return _drive(env, steps, record, push=1.0, noise=0.3)


@pytest.mark.parametrize(
    ("env_id", "robot"),
    [("dbfc_gym/Balance-v0", "humanoid"), ("dbfc_gym/Walk-v0", "humanoid"), ("dbfc_gym/Walk-v0", "g1"),
     ("dbfc_gym/Lift-v0", "humanoid"), ("dbfc_gym/Recover-v0", "g1")],
)  # fmt: skip
def test_compiled_pd_law_is_the_python_loop_bit_for_bit(env_id: str, robot: str) -> None:
    """PD mode's law in C++ between the physics steps (``dbfc_native.PdLaw`` in run_physics, the
    steps up to the next push or task event in one call) against PDMode.control in Python at every
    physics step: the same trajectory, torques and effort. On Walk-v0 through the first lift-off
    and capture-point adaptations (whose C(t) needs the preview samples of a span's steps first)."""
    compiled, python = _pd_rollout(env_id, robot, True), _pd_rollout(env_id, robot, False)
    assert len(compiled) == len(python) >= 45
    for a, b in zip(compiled, python, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_pd_law_refuses_what_it_cannot_read() -> None:
    env = gym.make("dbfc_gym/Balance-v0", action_mode="pd").unwrapped
    env.reset(seed=0)
    module, link, nu = native_module(), env.plant.native_link(), env.model.nu
    ones, index = np.ones(nu), list(range(7, 7 + nu))
    vel = list(range(6, 6 + nu))
    applied = np.zeros((2, nu))
    qpos = env.data.qpos.copy()
    cases = [
        (module.PdLaw(ones[:-1], ones[:-1], ones[:-1], index[:-1], vel[:-1]), np.zeros(nu)),  # one actuator short
        (module.PdLaw(ones, ones, ones, [*index[:-1], env.model.nq], vel), np.zeros(nu)),  # qpos out of range
        (module.PdLaw(ones, ones, ones, index, vel), np.zeros(nu - 1)),  # a target short
        (module.PdLaw(ones, ones, ones, index, vel), None),
    ]
    for law, targets in cases:
        with pytest.raises(ValueError):
            module.run_physics(link, 2, None, law, targets, applied)
    with pytest.raises(ValueError, match="applied"):
        module.run_physics(link, 3, None, module.PdLaw(ones, ones, ones, index, vel), np.zeros(nu), applied)
    np.testing.assert_array_equal(env.data.qpos, qpos)  # refused before any physics step
