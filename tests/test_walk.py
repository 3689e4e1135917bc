"""Walk-v0 and the scripted walker of section V-E, in real MuJoCo physics."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest

import dbfc_gym  # noqa: F401  (registers the ids)
from agents.scripted import scripted_policy
from dbfc_gym.errors import ConfigurationError
from dbfc_gym.walking.walker import WalkingParameters


def walk(seconds: float, push: float = 0.0, push_time: float = 3.0, **kwargs) -> tuple[list[dict], bool, gym.Env]:
    """A scripted Walk-v0 rollout; an optional lateral torso push of ``push`` N x 0.1 s."""
    env = gym.make("dbfc_gym/Walk-v0", max_episode_steps=10**6, **kwargs)
    obs, _ = env.reset(seed=0)
    policy = scripted_policy(env)
    infos = []
    for k in range(round(seconds / env.unwrapped.dt)):
        if push and k == round(push_time / env.unwrapped.dt):
            env.unwrapped.push(np.array([0.0, push, 0.0]), 0.1)
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        infos.append(info)
        if terminated:
            break
    return infos, terminated, env


TRACKING = {"humanoid": 0.05, "g1": 0.06}
"""RMS of Ċ - Ċ(t) allowed [m/s]: the G1's arms swing more (its 25 N·m shoulders clip)."""


@pytest.mark.parametrize("robot", sorted(TRACKING))
def test_scripted_walker_walks_at_the_commanded_velocity(robot: str) -> None:
    infos, fell, env = walk(6.0, robot=robot)
    assert not fell
    time = np.array([i["time"] for i in infos])
    late = time >= 2.0
    velocity = np.array([i["com_velocity"][:2] for i in infos])[late]
    reference = np.array([i["com_velocity_reference"][:2] for i in infos])[late]
    assert abs(velocity[:, 0].mean() - 0.5) < 0.05
    # eq (34) tracks the preview controller's COM velocity to a few cm/s
    assert np.sqrt(np.mean(np.sum((velocity - reference) ** 2, axis=1))) < TRACKING[robot]
    steps = env.unwrapped.walker.n_steps_taken
    assert steps["left"] >= 4 and steps["right"] >= 4
    distance = infos[-1]["com"][0] - infos[0]["com"][0]
    assert 2.0 < distance < 3.0
    # in single support the swing foot carries nothing, desired or measured (``info`` holds the
    # wrenches the last physics step was commanded with, and the phase after it: skip lift-off)
    single = [i for prev, i in itertools.pairwise(infos) if not (i["double_support"] or prev["double_support"])]
    assert len(single) > 0.4 * len(infos)
    for info in single:
        swing = 1 - ("left", "right").index(info["stance"])
        assert np.all(info["desired_wrenches"][swing] == 0.0)
    measured_swing = [i["measured_wrenches"][1 - ("left", "right").index(i["stance"]), 2] for i in single]
    assert np.median(measured_swing) < 1.0
    env.close()


def test_weight_transfer_and_torques_are_continuous_at_touchdown_and_lift_off() -> None:
    """Every physics step recorded: at lift-off the unloading foot carries only about f_min, at
    touchdown the landing foot starts from about f_min, and the torques change at those events by
    no more than they do in an ordinary step."""
    env = gym.make("dbfc_gym/Walk-v0", control_frequency=500.0, max_episode_steps=10**6)
    env.reset(seed=0)
    fz, tau, double = [], [], []
    for _ in range(1500):  # 3 s: start, two and a half steps
        _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
        assert not terminated
        fz.append(info["desired_wrenches"][:, 2])
        tau.append(env.unwrapped.last_output.tau.copy())
        double.append(info["double_support"])
    fz, tau, double = np.array(fz), np.array(tau), np.array(double)
    f_min = env.unwrapped.walker.f_min
    events = np.flatnonzero(np.diff(double.astype(int)))
    assert len(events) >= 4
    supported = fz > 0.0
    switches = np.argwhere(np.diff(supported.astype(int), axis=0))
    assert len(switches) >= 4
    for k, foot in switches:
        before, after = fz[k, foot], fz[k + 1, foot]
        assert max(before, after) < 3.5 * f_min, (k, foot, before, after)
    jumps = np.abs(np.diff(tau, axis=0)).max(axis=1)
    ordinary = np.delete(jumps, events)
    assert jumps[events].max() <= np.percentile(ordinary, 99.5)
    env.close()


def test_weight_transfer_rows_of_a_stretch_equal_the_bounds_at_each_time() -> None:
    """The stretch's F_z bounds in one pass (``normal_force_limit_rows``) are the per-time
    ``normal_force_limits``, in both halves of a double support (before and after touchdown)."""
    env = gym.make("dbfc_gym/Walk-v0", max_episode_steps=10**6)
    obs, _ = env.reset(seed=0)
    policy, walk_env = scripted_policy(env), env.unwrapped
    walker, dt = walk_env.walker, walk_env.model.opt.timestep
    seen = set()
    for _ in range(150):  # 3 s
        t = float(walk_env.data.time)
        n = walker.steady_steps(t, dt, 10)
        times = t + dt * np.arange(n)
        contacts = walker.phase(t).contacts
        robot = walk_env.robot
        rows = walker.gait.normal_force_limit_rows(times, contacts, robot.mass, walker.gravity, walker.f_min)
        for row, time in zip(rows, times, strict=True):
            expected = np.full(len(contacts), np.nan)
            for name, bound in walker.normal_force_limits(float(time), robot).items():
                expected[contacts.index(name)] = bound
            np.testing.assert_array_equal(row, expected)
            seen.add(int(np.isfinite(row).sum()))
        obs, _, terminated, _, _ = env.step(policy.predict(obs)[0])
        assert not terminated
    assert seen == {0, 1, 2}  # no bound, the unloading foot's, both feet's
    env.close()


@pytest.mark.parametrize("force", [100.0, -100.0])
def test_lateral_push_mid_walk_is_survived(force: float) -> None:
    """The issue's extra: a 0.1 s, 100 N push to either side at t = 3 s, walking on to 6 s."""
    infos, fell, env = walk(6.0, push=force, push_time=3.0)
    assert not fell
    pushed = [i for i in infos if np.linalg.norm(i["push_force"]) > 0]
    assert pushed and np.all([np.sign(i["push_force"][1]) == np.sign(force) for i in pushed])
    assert infos[-1]["com"][0] - infos[0]["com"][0] > 2.0  # it kept walking
    env.close()


def test_moment_weighted_least_squares_survives_a_push_that_topples_the_paper_weights() -> None:
    """150 N x 0.1 s to the right at t = 3 s (right foot in stance): Walk-v0's Q of eq (14), moment
    rows 10x, keeps the torso upright and walks on; with the paper's Q = I the robot falls."""
    _, fell, env = walk(5.0, push=-150.0, push_time=3.0)
    env.close()
    _, fell_identity, env = walk(5.0, push=-150.0, push_time=3.0, residual_weights=(1.0,) * 6)
    env.close()
    assert not fell
    assert fell_identity


def test_observation_carries_command_phase_and_footstep() -> None:
    env = gym.make("dbfc_gym/Walk-v0", target_velocity=0.3)
    obs, _ = env.reset(seed=0)
    layout = env.unwrapped.observation_layout
    np.testing.assert_allclose(obs[layout["commanded_velocity"]], [0.3, 0.0, 0.0])
    for name in ("velocity_error", "gait_phase", "stance", "next_footstep"):
        assert name in layout
    np.testing.assert_allclose(np.sum(obs[layout["gait_phase"]] ** 2), 1.0, atol=1e-6)
    np.testing.assert_array_equal(obs[layout["stance"]], [1.0, 1.0])  # starts in double support
    env.close()


def test_observation_and_info_are_the_heading_frame_terms() -> None:
    """Turning (the heading frame rotates with the feet): the observation's velocity error and
    next footstep are R(heading)ᵀ (v_xy - ...) and R(heading)ᵀ (footstep - C_xy), the info's
    velocity command R(heading) v_cmd and its references the walker's C(t), Ċ(t), against numpy."""
    env = gym.make("dbfc_gym/Walk-v0", target_velocity=0.3, turn_rate=0.4)
    obs, _ = env.reset(seed=0)
    policy, walk_env = scripted_policy(env), env.unwrapped
    layout, walker, command = walk_env.observation_layout, walk_env.walker, walk_env.velocity_command
    headings = []
    for _ in range(150):
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        assert not terminated
        c, s = np.cos(walker.heading), np.sin(walker.heading)
        R = np.array([[c, -s], [s, c]])
        robot, t = walk_env.robot, float(walk_env.data.time)
        np.testing.assert_allclose(obs[layout["velocity_error"]], R.T @ robot.com_velocity[:2] - command[:2], atol=1e-6)
        step = walker.next_footstep().position - robot.com[:2]
        np.testing.assert_allclose(obs[layout["next_footstep"]], R.T @ step, atol=1e-6)
        np.testing.assert_allclose(info["velocity_command"], R @ command[:2], rtol=0, atol=1e-15)
        com, velocity, _ = walker.reference_com(t)
        np.testing.assert_array_equal(info["com_reference"], com)
        np.testing.assert_array_equal(info["com_target"], com)
        np.testing.assert_array_equal(info["com_velocity_reference"], velocity)
        phase = walker.phase(t)
        np.testing.assert_array_equal(obs[layout["stance"]], [float(f in phase.contacts) for f in ("left", "right")])
        headings.append(walker.heading)
    assert max(np.abs(headings)) > 0.1  # the frame did turn
    env.close()


@pytest.mark.parametrize(
    "fields",
    [{"step_duration": -0.5}, {"double_support_duration": 0.7}, {"load_transfer": 0.5}, {"apex_height": -1},
     {"adapt_until": 1.0}, {"adapt_until": -0.1}],
)  # fmt: skip
def test_bad_walking_parameters_raise(fields: dict) -> None:
    with pytest.raises(ConfigurationError):
        WalkingParameters(**fields)
    with pytest.raises(ConfigurationError):
        gym.make("dbfc_gym/Walk-v0", walking=fields)


def test_nan_velocity_command_raises() -> None:
    env = gym.make("dbfc_gym/Walk-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.unwrapped.set_velocity(float("nan"))
    env.close()
