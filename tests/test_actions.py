"""Every action mode: an action reaches what the mode drives, by exactly scale x action."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import dbfc_gym  # noqa: F401  (registers the ids)
from dbfc_gym.dbfc.command import Command
from dbfc_gym.model.native import native_available
from envs.actions import ACTION_MODES

STANDING_IDS = ("dbfc_gym/Balance-v0", "dbfc_gym/Posture-v0", "dbfc_gym/Lift-v0")


def _env(env_id: str, mode: str):
    env = gym.make(env_id, action_mode=mode, random_pushes=False).unwrapped
    env.reset(seed=0)
    return env


def _recorded_control(env, action: np.ndarray) -> tuple[np.ndarray, list[Command], list]:
    """One physics step's torques for ``action`` from the env's current state, with every Command
    the DBFC layer was asked to solve and its outputs; the state is left untouched."""
    commands, outputs = [], []
    solve = env.dbfc.solve

    def recording_solve(command: Command):
        commands.append(command)
        outputs.append(solve(command))
        return outputs[-1]

    env.dbfc.solve = recording_solve
    try:
        ctrl = np.array(env.actions.control(env.values_from_action(action)), dtype=float)
    finally:
        env.dbfc.solve = solve
    return ctrl, commands, outputs


def _one_hots(env):
    for name, field in env.action_layout.items():
        for k in range(field.slice.stop - field.slice.start):
            action = np.zeros(env.action_space.shape)
            action[field.slice.start + k] = 0.5
            yield name, k, field, action


@pytest.mark.parametrize("env_id", STANDING_IDS)
@pytest.mark.parametrize("mode", ["dbfc", "dbfc_residual"])
def test_dbfc_one_hot_moves_the_command_by_scale_times_action(env_id: str, mode: str) -> None:
    env = _env(env_id, mode)
    zero = np.zeros(env.action_space.shape)
    ctrl0, (cmd0,), (out0,) = _recorded_control(env, zero)
    mass = env.robot.mass
    for name, k, field, action in _one_hots(env):
        ctrl, (cmd,), (out,) = _recorded_control(env, action)
        step = 0.5 * field.scale[k]
        expected = np.zeros(3)
        expected[k % 3] = step
        du = out.centroidal_target - out0.centroidal_target
        if name == "com_acceleration":
            np.testing.assert_allclose(cmd.com_acceleration - cmd0.com_acceleration, expected, atol=1e-12)
            np.testing.assert_allclose(du, [*(mass * expected), 0, 0, 0], atol=1e-9)
        elif name == "angular_momentum_rate":
            np.testing.assert_allclose(cmd.angular_momentum_rate - cmd0.angular_momentum_rate, expected, atol=1e-12)
            np.testing.assert_allclose(du, [0, 0, 0, *expected], atol=1e-9)
        elif name == "torso_torque":
            (task0,), (task,) = cmd0.tasks, cmd.tasks
            np.testing.assert_allclose(task.torque - task0.torque, expected, atol=1e-12)
            np.testing.assert_allclose(du, [0, 0, 0, *expected], atol=1e-9)
        else:  # lift_force: F_lift shared by the two hands, eq (30)-(31)
            assert name == "lift_force"
            df = sum(t.force for t in cmd.tasks) - sum(t.force for t in cmd0.tasks)
            np.testing.assert_allclose(df, [0.0, 0.0, step], atol=1e-12)
            np.testing.assert_allclose(du[0:3], [0.0, 0.0, step], atol=1e-9)
        assert not np.allclose(ctrl, ctrl0), f"{name}[{k}] did not change the torques"


@pytest.mark.parametrize("env_id", STANDING_IDS)
def test_torque_one_hot_sets_that_actuator_to_scale_times_action(env_id: str) -> None:
    env = _env(env_id, "torque")
    for _, k, field, action in _one_hots(env):
        ctrl, commands, _ = _recorded_control(env, action)
        assert not commands
        expected = np.zeros(env.model.nu)
        expected[k] = 0.5 * field.scale[k]
        np.testing.assert_array_equal(ctrl, expected)


@pytest.mark.parametrize("env_id", STANDING_IDS)
def test_pd_one_hot_moves_that_joint_target_by_scale_times_action(env_id: str) -> None:
    env = _env(env_id, "pd")
    zero = np.zeros(env.action_space.shape)
    ctrl0, commands, _ = _recorded_control(env, zero)
    assert not commands
    limit = env.model.actuator_ctrlrange[:, 1]
    kp = env.pd_gain * limit
    for _, k, field, action in _one_hots(env):
        ctrl, _, _ = _recorded_control(env, action)
        delta = ctrl - ctrl0
        assert field.scale[k] == 0.5
        unclipped = np.abs(ctrl0[k] + kp[k] * 0.25) < limit[k]
        if unclipped:
            assert delta[k] == pytest.approx(kp[k] * 0.5 * field.scale[k], rel=1e-12)
        np.testing.assert_array_equal(np.delete(delta, k), 0.0)


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_an_action_changes_the_next_observation(mode: str) -> None:
    def first_obs(action_value: float) -> np.ndarray:
        env = gym.make("dbfc_gym/Balance-v0", action_mode=mode, random_pushes=False)
        env.reset(seed=0)
        obs, *_ = env.step(np.full(env.action_space.shape, action_value))
        return obs

    assert not np.allclose(first_obs(0.0), first_obs(0.3))


ALL_IDS = (*STANDING_IDS, "dbfc_gym/Walk-v0", "dbfc_gym/Recover-v0")


def _fields(command: Command) -> list:
    tasks = [(t.frame, t.force, t.torque, t.point) for t in command.tasks]
    return [command.com_acceleration, command.angular_momentum_rate, tasks, command.contacts,
            command.swing_accelerations, command.joint_targets, command.normal_force_limits]  # fmt: skip


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_an_env_whose_command_reads_no_state_gives_the_same_command_in_another_state(env_id: str) -> None:
    """The absolute dbfc mode builds the Command once a policy step where ``command_reads_state``
    is False: that is only right if the same values give the same Command anywhere, anytime."""
    env = _env(env_id, "dbfc")
    values = env.values_from_action(np.full(env.action_space.shape, 0.3))
    before = _fields(env.command_from_values(values))
    for _ in range(40):  # walking starts its steps; standing tasks sway under the action
        env.step(np.full(env.action_space.shape, 0.3))
    env.robot.update_from_mujoco(*env.robot_state())
    same = repr(_fields(env.command_from_values(values))) == repr(before)
    assert same != env.command_reads_state


def test_the_absolute_mode_solves_one_command_a_policy_step_and_the_residual_mode_one_a_physics_step() -> None:
    for mode, distinct in (("dbfc", 1), ("dbfc_residual", 10)):
        env = _env("dbfc_gym/Balance-v0", mode)
        env.actions.closed_loop = None  # the Python loop, whose calls are observable
        commands = []
        solve = env.dbfc.solve
        env.dbfc.solve = lambda command, seen=commands, solve=solve: seen.append(command) or solve(command)
        env.step(np.zeros(env.action_space.shape))
        assert len(commands) == env.n_substeps == 10
        assert len({id(c) for c in commands}) == distinct


@pytest.mark.skipif(not native_available(), reason="dbfc_native is not built")
@pytest.mark.parametrize("mode", ["dbfc", "dbfc_residual"])
def test_the_closed_loop_gets_one_command_a_policy_step_and_solves_every_physics_step(mode: str) -> None:
    env = _env("dbfc_gym/Balance-v0", mode)
    loop = env.actions.closed_loop
    commands = []
    run = loop.run
    loop.run = lambda command, *args, seen=commands, run=run: seen.append(command) or run(command, *args)
    env.reset(seed=0)
    updates = env.robot.updates
    env.step(np.zeros(env.action_space.shape))
    assert len({id(c) for c in commands}) == 1  # a residual alone: its nominal is evaluated in C++
    assert env.robot.updates - updates == env.n_substeps + 1  # a solve each physics step, the env's own
