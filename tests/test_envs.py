"""Gymnasium environments: API conformance, determinism, vector envs, action modes, bad input."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import dbfc_gym  # noqa: F401  (registers the ids)
from dbfc_gym import Command
from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.model.robots import ROBOTS
from envs.base import ACTION_MODES

IDS = ("dbfc_gym/Balance-v0", "dbfc_gym/Posture-v0", "dbfc_gym/Lift-v0", "dbfc_gym/Walk-v0", "dbfc_gym/Recover-v0")


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_gymnasium_and_sb3_check_env(env_id: str, mode: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, action_mode=mode)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=False)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_trajectory(env_id: str) -> None:
    def rollout() -> np.ndarray:
        env = gym.make(env_id, action_mode="dbfc_residual", push_interval=(0.1, 0.3), push_force=(100.0, 150.0))
        obs, _ = env.reset(seed=123)
        env.action_space.seed(7)
        trajectory = [obs]
        for _ in range(25):
            obs, *_ = env.step(0.3 * env.action_space.sample())
            trajectory.append(obs)
        env.close()
        return np.array(trajectory)

    a, b = rollout(), rollout()
    np.testing.assert_array_equal(a, b)
    env = gym.make(env_id)
    first, _ = env.reset(seed=1)
    other, _ = env.reset(seed=2)
    assert not np.array_equal(first, other)


def test_action_layout_names_every_slice_with_units() -> None:
    env = gym.make("dbfc_gym/Posture-v0", action_mode="dbfc").unwrapped
    layout = env.action_layout
    assert list(layout) == ["com_acceleration", "angular_momentum_rate", "torso_torque"]
    covered = np.concatenate([np.arange(env.action_space.shape[0])[f.slice] for f in layout.values()])
    np.testing.assert_array_equal(np.sort(covered), np.arange(env.action_space.shape[0]))
    assert layout["torso_torque"].unit == "N·m" and layout["com_acceleration"].unit == "m/s²"
    values = {"com_acceleration": np.array([1.0, -2.0, 0.5]), "torso_torque": np.array([0.0, 75.0, 0.0])}
    action = env.action_from_values(values)
    back = env.values_from_action(action)
    np.testing.assert_allclose(back["com_acceleration"], values["com_acceleration"], rtol=1e-6)
    np.testing.assert_allclose(back["torso_torque"], values["torso_torque"], rtol=1e-6)
    np.testing.assert_allclose(back["angular_momentum_rate"], 0.0)
    torque = gym.make("dbfc_gym/Balance-v0", action_mode="torque").unwrapped
    assert torque.action_layout["joint_torque"].unit == "N·m"
    np.testing.assert_allclose(torque.action_layout["joint_torque"].scale, torque.model.actuator_ctrlrange[:, 1])


def test_bad_actions_raise_and_out_of_range_is_clipped() -> None:
    env = gym.make("dbfc_gym/Balance-v0", action_mode="dbfc", random_pushes=False)
    env.reset(seed=0)
    env.step(np.zeros(6))
    data = env.unwrapped.data
    qpos, qvel, time = data.qpos.copy(), data.qvel.copy(), data.time
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(6, np.nan))
    with pytest.raises(InvalidCommandError, match="shape"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.inf, 0, 0, 0, 0, 0]))
    # Nothing was simulated by the rejected actions: the state is exactly the one before them.
    np.testing.assert_array_equal(qpos, data.qpos)
    np.testing.assert_array_equal(qvel, data.qvel)
    assert data.time == time
    env.reset(seed=0)
    big, *_ = env.step(np.array([5.0, 0, 0, 0, 0, 0]))
    env.reset(seed=0)
    one, *_ = env.step(np.array([1.0, 0, 0, 0, 0, 0]))
    env.reset(seed=0)
    none, *_ = env.step(np.zeros(6))
    np.testing.assert_array_equal(big, one)  # clipped to 1
    assert not np.allclose(one, none)  # and the clipped action acts


def test_push_is_applied_and_reported() -> None:
    def com_after(push: bool) -> tuple[np.ndarray, list[np.ndarray]]:
        env = gym.make("dbfc_gym/Balance-v0", random_pushes=False)
        env.reset(seed=0)
        if push:
            env.unwrapped.push(np.array([120.0, 0.0, 0.0]), duration=0.1)
        forces = []
        for _ in range(8):
            _, _, _, _, info = env.step(np.zeros(6))
            forces.append(info["push_force"])
        return info["com"], forces

    pushed, forces = com_after(True)
    still, _ = com_after(False)
    np.testing.assert_allclose(forces[0], [120.0, 0.0, 0.0])
    np.testing.assert_allclose(forces[-1], 0.0)  # 0.1 s = 5 policy steps
    assert pushed[0] > still[0] + 0.005  # moved forward
    env = gym.make("dbfc_gym/Balance-v0").unwrapped
    with pytest.raises(ValueError):
        env.push(np.array([np.nan, 0.0, 0.0]), 0.1)


def test_model_error_scales_plant_only_and_scripted_controller_copes() -> None:
    env = gym.make("dbfc_gym/Balance-v0", mass_scale=1.15, random_pushes=False)
    unwrapped = env.unwrapped
    assert np.sum(unwrapped.model.body_mass) == pytest.approx(1.15 * unwrapped.robot.mass)
    env.reset(seed=0)
    for _ in range(150):
        _, _, terminated, _, info = env.step(np.zeros(6))
        assert not terminated
    assert np.linalg.norm(info["com"][:2] - info["com_target"][:2]) < 0.03


def test_info_carries_wrenches_cops_and_qp_status() -> None:
    env = gym.make("dbfc_gym/Balance-v0", random_pushes=False)
    env.reset(seed=0)
    for _ in range(50):
        _, _, _, _, info = env.step(np.zeros(6))
    assert info["qp_path"] == "qp" and info["n_clipped"] == 0
    np.testing.assert_allclose(info["measured_wrenches"][:, 2], info["desired_wrenches"][:, 2], rtol=0.05)
    np.testing.assert_allclose(info["measured_cops"], info["desired_cops"], atol=0.01)


def test_make_vec_and_subproc_vec_env() -> None:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = gym.make_vec("dbfc_gym/Balance-v0", num_envs=2, vectorization_mode="sync")
    obs, _ = vec.reset(seed=0)
    obs, reward, *_ = vec.step(np.zeros((2, 6), dtype=np.float32))
    assert obs.shape == (2, *vec.single_observation_space.shape) and reward.shape == (2,)
    vec.close()
    # "module:id" makes each fresh subprocess import dbfc_gym (which registers the ids) first.
    sub = make_vec_env("dbfc_gym:dbfc_gym/Balance-v0", n_envs=2, vec_env_cls=SubprocVecEnv, seed=0)
    obs = sub.reset()
    obs, reward, _, info = sub.step(np.zeros((2, 6), dtype=np.float32))
    assert obs.shape[0] == 2 and reward.shape == (2,) and len(info) == 2
    sub.close()


def test_rgb_rendering_and_record_video(tmp_path) -> None:
    from gymnasium.wrappers import RecordVideo

    env = gym.make("dbfc_gym/Balance-v0", render_mode="rgb_array", width=160, height=120, random_pushes=False)
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda _: True, disable_logger=True)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.std() > 1.0  # an image, not a blank
    for _ in range(10):
        env.step(np.zeros(6))
    env.close()
    assert list(tmp_path.glob("*.mp4"))


def test_dbfc_frequency_solves_every_k_physics_steps_and_holds_the_torques() -> None:
    env = gym.make("dbfc_gym/Balance-v0", action_mode="dbfc", dbfc_frequency=250.0, random_pushes=False).unwrapped
    # The Python loop, whose calls are observable (the compiled one is the same, bit for bit:
    # tests/test_closed_loop.py).
    env.actions.closed_loop = None
    env.reset(seed=0)
    solves, applied = [], []
    solve, step = env.dbfc.solve, env.plant.step
    env.dbfc.solve = lambda command: solves.append(1) or solve(command)
    env.plant.step = lambda ctrl=None, n=1, feedback=None: applied.append(np.array(ctrl)) or step(ctrl, n, feedback)
    env.step(np.zeros(env.action_space.shape))
    assert len(solves) == env.n_substeps // 2 and len(applied) == env.n_substeps
    for first, second in zip(applied[0::2], applied[1::2], strict=True):
        np.testing.assert_array_equal(first, second)
    assert not np.array_equal(applied[0], applied[2])
    with pytest.raises(ValueError, match="dbfc_frequency"):
        gym.make("dbfc_gym/Balance-v0", dbfc_frequency=300.0)


@pytest.mark.parametrize("robot", ["humanoid", "g1"])
def test_torso_observation_terms_match_the_torso_frame_motion(robot: str, backend: str) -> None:
    """torso_gravity is -z_world in torso axes, and torso_angular_velocity the torso frame's ω in
    its own axes: R(t + h) ≈ R(t) exp([ω h]×), by finite differences of MuJoCo's xmat."""
    env = gym.make("dbfc_gym/Balance-v0", robot=robot, action_mode="torque", random_pushes=False, backend=backend)
    env = env.unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(3):
        env.step(rng.uniform(-0.5, 0.5, env.action_space.shape))
    model, data, torso = env.model, env.data, env.torso_body
    mujoco.mj_forward(model, data)  # xmat and cvel of this qpos (mj_step leaves the previous one's)
    env._sense()
    obs, layout = env._observation(), env.observation_layout
    R = data.xmat[torso].reshape(3, 3).copy()
    np.testing.assert_allclose(obs[layout["torso_gravity"]], -R[2], atol=1e-6)
    h = 1e-7
    qpos = data.qpos.copy()
    mujoco.mj_integratePos(model, qpos, data.qvel, h)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    R_next = data.xmat[torso].reshape(3, 3)
    skew = (R.T @ R_next - R_next.T @ R) / (2.0 * h)
    omega = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
    np.testing.assert_allclose(obs[layout["torso_angular_velocity"]], omega, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("robot", ["humanoid", "g1"])
def test_cop_margin_sets_how_near_the_sole_edges_the_contact_qp_puts_the_cop(robot: str) -> None:
    """``cop_margin`` reaches the contact QP's COP bounds (eq 9-10) and the scripted laws: asked
    for a backward COM acceleration that needs the COP past the toes (C̈ = ω² (C - p)), the QP
    puts each foot's COP at the margin, at the whole sole's edge with 0; a margin the soles
    cannot hold is refused."""
    reach = {}
    for margin in (None, 0.0):
        env = gym.make("dbfc_gym/Balance-v0", robot=robot, cop_margin=margin, random_pushes=False).unwrapped
        env.reset(seed=0)
        env.dbfc.update(*env.robot_state())
        out = env.dbfc.solve(Command(com_acceleration=[-8.0, 0.0, 0.0], angular_momentum_rate=np.zeros(3)))
        xs = []
        for name, wrench in zip(out.contact_names, out.contact.wrenches, strict=True):
            R = env.robot.frame_rotation(env.robot.frame_id(env.dbfc.contacts[name].frame))
            force, moment = R.T @ wrench[:3], R.T @ wrench[3:]
            xs.append(-moment[1] / force[2])  # eq (10): the COP along the sole [m]
        reach[margin] = max(xs)
        kept = ROBOTS[robot].cop_margin if margin is None else margin
        assert env.robot.spec.cop_margin == kept  # what the scripted laws read
        half = 0.5 * max(f.length for f in env.robot.spec.feet.values())
        np.testing.assert_allclose(reach[margin], half - kept, atol=2e-4)
    assert reach[0.0] > reach[None]
    for bad in (-0.01, float("nan"), 0.2):
        with pytest.raises(ConfigurationError):
            gym.make("dbfc_gym/Balance-v0", robot=robot, cop_margin=bad)


def test_posture_kwarg_holds_the_waist_by_default_and_refuses_unknown_fields() -> None:
    """``posture`` reaches the controller's eq (20) as a PostureReference on the joints between the
    root and the torso of each robot; unknown fields and bad values are refused."""
    for robot, waist in (("humanoid", "waist_yaw"), ("g1", "waist_yaw_joint")):
        env = gym.make("dbfc_gym/Balance-v0", robot=robot, posture={"weight": 5.0}).unwrapped
        posture = env.dbfc.posture
        assert posture.joints[0] == waist and len(posture.joints) == 3 and posture.weight == 5.0
        assert gym.make("dbfc_gym/Balance-v0", robot=robot).unwrapped.dbfc.posture is None
    for bad in ({"wieght": 5.0}, {"kp": -1.0}):
        with pytest.raises(ConfigurationError):
            gym.make("dbfc_gym/Balance-v0", posture=bad)
