"""``overlap_physics``: each DBFC step of the compiled closed loop on a helper thread beside its
physics step's mj_step1 (``native/src/overlap.hpp``), against the closed loop without it: the same
trajectories bit for bit (seen failing with mj_step1 skipped on odd steps, with the Lift and
Posture nominals reading their bodies while mj_step1 runs, and crashing with the Recover nominal's
mj_rnePostConstraint beside it), the same errors, a helper that survives a fork."""

from __future__ import annotations

import multiprocessing
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import dbfc_gym  # noqa: F401
from dbfc_gym.dbfc.native_step import ClosedLoop
from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.model.native import native_available
from dbfc_gym.sim.plant import DIVERGENCE_WARNINGS, mujoco_function_address

pytestmark = pytest.mark.skipif(not native_available(), reason="dbfc_native is not built")

HALVES = (mujoco_function_address("mj_step1"), mujoco_function_address("mj_step2"))


def _threads() -> int:
    return len(list(Path("/proc/self/task").iterdir()))


def _rollout(env_id: str, mode: str, robot: str, overlap: bool, steps: int = 50, **kwargs) -> list[tuple]:
    """Scripted actions with noise and a push that ends inside a policy step."""
    env = gym.make(env_id, action_mode=mode, robot=robot, overlap_physics=overlap, **kwargs).unwrapped
    assert env.actions.closed_loop.link.overlapped == overlap
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    out = []
    for i in range(steps):
        if i == 5:
            env.push(np.array([2.0, 1.0, 0.0]) * env.robot.mass, 0.056)
        action = env.actions.scripted_action() + 0.1 * rng.standard_normal(env.action_space.shape)
        obs, reward, terminated, _, info = env.step(np.clip(action, -1, 1).astype(np.float32))
        out.append((obs, reward, env.data.qpos.copy(), env.data.ctrl.copy(), info["desired_wrenches"],
                    info["qp_residual"], env.robot.updates))  # fmt: skip
        if terminated:
            break
    env.close()
    return out


@pytest.mark.parametrize(
    ("env_id", "mode", "robot", "kwargs"),
    [
        ("dbfc_gym/Balance-v0", "dbfc", "humanoid", {}),
        ("dbfc_gym/Balance-v0", "dbfc_residual", "g1", {}),
        ("dbfc_gym/Balance-v0", "dbfc_residual", "humanoid", {"dbfc_frequency": 250.0}),  # held steps: mj_step
        ("dbfc_gym/Walk-v0", "dbfc", "humanoid", {}),  # the walker's stretch on the helper, its watch here
        ("dbfc_gym/Walk-v0", "dbfc_residual", "g1", {}),
        # Nominals that read MjData beyond qpos and qvel (the bucket's height, the torso, the feet's
        # loads) read it before mj_step1 starts:
        ("dbfc_gym/Lift-v0", "dbfc_residual", "humanoid", {}),
        ("dbfc_gym/Posture-v0", "dbfc_residual", "humanoid", {}),
        ("dbfc_gym/Recover-v0", "dbfc_residual", "humanoid", {"random_pushes": False}),
    ],
)
def test_overlap_is_the_closed_loop_bit_for_bit(env_id: str, mode: str, robot: str, kwargs: dict) -> None:
    overlapped, plain = _rollout(env_id, mode, robot, True, **kwargs), _rollout(env_id, mode, robot, False, **kwargs)
    assert len(overlapped) == len(plain) > 20
    for a, b in zip(overlapped, plain, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="counts Linux's /proc/self/task")
def test_the_helper_thread_starts_at_the_first_overlapped_step() -> None:
    env = gym.make("dbfc_gym/Balance-v0", action_mode="dbfc", overlap_physics=True).unwrapped
    env.reset(seed=0)
    before = _threads()
    env.step(env.actions.scripted_action())
    assert _threads() == before + 1
    env.step(env.actions.scripted_action())
    assert _threads() == before + 1  # one helper for the env's life
    env.actions.closed_loop.link.set_overlap(0, 0)  # stopped and joined
    assert _threads() == before and not env.actions.closed_loop.link.overlapped


def _loop_error(overlap: bool) -> tuple[str, np.ndarray, float]:
    """A tracking nominal with one row for three DBFC steps: the second raises inside the loop (on
    the helper thread where overlapped), after one physics step."""
    env = gym.make("dbfc_gym/Balance-v0", action_mode="dbfc", overlap_physics=overlap).unwrapped
    env.reset(seed=0)
    loop, robot = env.actions.closed_loop, env.robot
    command = env.command_from_values(env.nominal_values())
    one = np.zeros((1, 3))
    tracking = loop.tracking_nominal(
        False, one + robot.com, one, one, np.full(3, 40.0), np.full(3, 12.0), 1.0, None, None,
        env.nominal_joint_positions[None, :], np.zeros((1, robot.na)), np.full((1, 2), np.nan),
    )  # fmt: skip
    start = env.data.time
    with pytest.raises(InvalidCommandError, match="too few") as error:
        loop.run(command, 3, 1, 0, None, np.zeros((3, env.model.nu)), nominal=tracking)
    assert env.data.time == pytest.approx(start + env.model.opt.timestep)  # the first physics step ran
    return str(error.value), env.data.qpos.copy(), env.data.time


def test_an_error_inside_the_helper_comes_back_as_without() -> None:
    (message_a, qpos_a, time_a), (message_b, qpos_b, time_b) = _loop_error(True), _loop_error(False)
    assert message_a == message_b and time_a == time_b
    np.testing.assert_array_equal(qpos_a, qpos_b)


def _forked_child(holder: list, results) -> None:
    inherited, fresh = holder
    # The parent's helper is not in this process: dropping its copy must not wait for it (it
    # would wait forever on the parent's condition variable), and a step starts a helper here.
    inherited.actions.closed_loop.link.set_overlap(0, 0)
    fresh.step(fresh.actions.scripted_action())
    obs, *_ = fresh.step(fresh.actions.scripted_action())
    results.put(obs)


def test_overlap_survives_a_fork() -> None:
    """An env copied into a forked process (a vector env's worker collecting its parent's garbage)
    never touches its parent's helper thread, and steps there as in the parent."""
    holder = [gym.make("dbfc_gym/Balance-v0", action_mode="dbfc", overlap_physics=True).unwrapped for _ in range(2)]
    for env in holder:
        env.reset(seed=0)
        env.step(env.actions.scripted_action())  # the helpers run (then spin or sleep) at the fork
    context = multiprocessing.get_context("fork")
    results = context.Queue()
    child = context.Process(target=_forked_child, args=(holder, results))
    child.start()
    child.join(timeout=30)
    if child.is_alive():
        child.kill()
        pytest.fail("the forked child hung on its copies of the parent's helpers")
    assert child.exitcode == 0
    fresh = holder[1]
    fresh.step(fresh.actions.scripted_action())
    obs, *_ = fresh.step(fresh.actions.scripted_action())
    np.testing.assert_array_equal(results.get(timeout=10), obs)  # the same steps in the parent


def test_overlap_refuses_rk4_and_is_off_without_the_native_loop() -> None:
    env = gym.make("dbfc_gym/Balance-v0", action_mode="dbfc").unwrapped
    env.model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    with pytest.raises(ConfigurationError, match="RK4"):
        ClosedLoop(env.dbfc, env.model, env.data, *env.robot_state(), mujoco_function_address(),
                   DIVERGENCE_WARNINGS, overlap_addresses=HALVES)  # fmt: skip
    with pytest.warns(UserWarning, match="overlap_physics"):
        python = gym.make("dbfc_gym/Balance-v0", action_mode="dbfc", backend="python", overlap_physics=True)
    assert python.unwrapped.actions.closed_loop is None
