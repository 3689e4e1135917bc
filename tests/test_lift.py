"""Lift-v0: the bucket and drop masses in the plant, the lift VMC (eq 29-31), COP feedback (eq 32)."""

from __future__ import annotations

from functools import cache

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import dbfc_gym  # noqa: F401  (registers the ids)

ENV_ID = "dbfc_gym/Lift-v0"
NO_VMC = {"lift_kp": 0.0, "lift_feedforward_mass": 0.0}
"""Kwargs that switch the lift law (29) off: no position feedback and no feed-forward."""


@cache
def _rollout(seconds: float = 4.0, **kwargs) -> dict[str, np.ndarray]:
    """The scripted controller (dbfc_residual, zero action), one mass dropped at 1.0 s.

    Returns per policy step: bucket height error [m], total COP and robot COM x relative to the
    centre of the soles [m], torso tilt [rad]; and whether the episode terminated.
    """
    kwargs = {"drop_times": (1.0,), **kwargs}
    env = gym.make(ENV_ID, action_mode="dbfc_residual", **kwargs)
    env.reset(seed=0)
    lift = env.unwrapped
    rows, terminated = [], False
    for _ in range(round(seconds / lift.dt)):
        _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
        centre = lift.plant.sole_positions().mean(axis=0)
        rows.append(
            (
                info["bucket_height"] - info["bucket_height_target"],
                info["cop"][0] - centre[0],
                info["com"][0] - centre[0],
                info["torso_tilt"],
            )
        )
        if terminated:
            break
    env.close()
    out = dict(zip(("height_error", "cop_x", "com_x", "tilt"), np.array(rows).T, strict=True))
    out["terminated"] = terminated
    return out


def _steady(run: dict[str, np.ndarray], key: str, steps: int = 25) -> float:
    """Mean of ``key`` over the last ``steps`` policy steps (0.5 s)."""
    return float(np.mean(run[key][-steps:]))


def test_plant_holds_bucket_and_masses_after_the_robot() -> None:
    env = gym.make(ENV_ID, n_masses=2).unwrapped
    m, robot = env.model, env.robot
    # The robot's coordinates come first; then the bucket's and each mass's freejoint.
    assert m.nq == robot.nq + 3 * 7 and m.nv == robot.nv + 3 * 6
    assert m.jnt_qposadr[m.joint("bucket").id] == robot.nq
    # The objects are in the plant only: the controller's model keeps the robot's 75.6 kg.
    assert robot.mass == pytest.approx(75.6, abs=0.05)
    assert np.sum(m.body_mass) == pytest.approx(robot.mass + 1.2 + 2 * 4.5)
    # Both keyframes still load; their robot part is the MJCF's.
    for key in ("stand", "hold"):
        env.plant.reset(key)
        np.testing.assert_allclose(env.data.qpos[: robot.nq], robot.keyframes[key])
    # "hold": soles on the floor, hands 0.35 m in front of the pelvis, 1.0 m high, 0.40 m apart.
    env.reset(seed=0)
    d = env.data
    assert np.all(np.abs(env.plant.sole_positions()[:, 2]) < 0.002)
    hands = np.array([d.site("l_hand").xpos, d.site("r_hand").xpos])
    np.testing.assert_allclose(hands[:, 0] - d.qpos[0], 0.35, atol=0.02)
    np.testing.assert_allclose(hands[:, 2], 1.0, atol=0.02)
    assert hands[0, 1] - hands[1, 1] == pytest.approx(0.40, abs=0.01)
    # The bucket hangs from the hand sites (to the few mm by which the reset noise moves the hands
    # apart), its handle centre at the target height.
    for hand in ("l_hand", "r_hand"):
        assert np.linalg.norm(d.site(f"bucket_{hand}le").xpos - d.site(hand).xpos) < 0.01
    assert env.bucket_height() == pytest.approx(env.bucket_height_target, abs=0.01)
    # Collision filtering: objects touch each other and the floor, never the robot.
    root = m.body("pelvis").id
    robot_geoms = [g for g in range(m.ngeom) if m.body_rootid[m.geom_bodyid[g]] == root]
    object_geoms = [g for g in range(m.ngeom) if m.body_rootid[m.geom_bodyid[g]] not in (0, root)]
    object_geoms = [g for g in object_geoms if m.geom_contype[g] or m.geom_conaffinity[g]]

    def collide(a: int, b: int) -> bool:
        return bool(m.geom_contype[a] & m.geom_conaffinity[b] or m.geom_contype[b] & m.geom_conaffinity[a])

    floor, mass, bucket_floor = m.geom("floor").id, m.geom("drop_mass_0").id, m.geom("bucket_floor").id
    assert not any(collide(r, o) for r in robot_geoms for o in object_geoms)
    assert collide(mass, floor) and collide(mass, bucket_floor) and collide(mass, m.geom("drop_mass_1").id)


def test_lift_field_is_split_between_the_hands_and_nominal_is_eq_29() -> None:
    env = gym.make(ENV_ID, action_mode="dbfc", lift_kp=800.0).unwrapped
    env.reset(seed=0)
    assert env.action_layout["lift_force"].unit == "N"
    command = env.command_from_values({**env.values_from_action(np.zeros(7)), "lift_force": np.array([100.0])})
    assert [t.frame for t in command.tasks] == ["l_hand", "r_hand"]
    for task in command.tasks:
        np.testing.assert_allclose(task.force, [0.0, 0.0, 50.0])
        np.testing.assert_allclose(task.torque, 0.0)
    # F_lift = K_p (P_des - P) + m_bucket g at the current bucket height.
    expected = 800.0 * (env.bucket_height_target - env.bucket_height()) + 1.2 * 9.81
    assert env.nominal_values()["lift_force"][0] == pytest.approx(expected)
    env.data.qpos[env.robot.nq + 2] -= 0.05  # the bucket 5 cm low: 40 N more
    mujoco.mj_kinematics(env.model, env.data)
    assert env.nominal_values()["lift_force"][0] == pytest.approx(expected + 40.0, abs=0.5)


UNPOWERED = {"humanoid": (-0.15, 0.3), "g1": (-0.12, 0.25)}
"""Without the lift VMC: the least steady height loss [m] and torso tilt [rad] after the drop."""


@pytest.mark.parametrize("robot", sorted(UNPOWERED))
def test_lift_vmc_keeps_bucket_height_and_balance_after_a_drop(robot: str) -> None:
    """Fig. 8: one mass dropped from 22 cm into the bucket (at 1.0 s): 4.5 kg for the humanoid,
    2 kg for the G1 (its robot description's load, with K_p = 1000 and 500 N/m).

    With the VMC (bucket-mass feed-forward) the robot stays balanced and the bucket settles about
    m g / K_p = 4 cm low. Without it (K_p = 0, no feed-forward) the simulated robot does not
    topple (the DBFC balance law keeps its COM over the feet even with two or three masses), but
    it loses the bucket height badly (18 cm on the humanoid, 14 cm on the G1) and folds forward at
    the waist (torso tilt ~0.45 and ~0.31 rad): the unmodelled load drags arms and torso down, the
    paper's "falls forward". With the dropped mass also fed forward, the height error nearly
    vanishes.
    """
    vmc, off = _rollout(robot=robot), _rollout(robot=robot, **NO_VMC)
    assert not vmc["terminated"] and not off["terminated"]
    assert -0.05 < _steady(vmc, "height_error") < -0.02
    assert np.min(vmc["height_error"]) > -0.12
    assert np.max(vmc["tilt"]) < 0.15
    loss, tilt = UNPOWERED[robot]
    assert _steady(off, "height_error") < loss
    assert _steady(off, "tilt") > tilt
    feedforward = _rollout(robot=robot, feedforward_drops=True)
    assert not feedforward["terminated"]
    assert abs(_steady(feedforward, "height_error")) < 0.015


def test_cop_feedback_moves_cop_to_the_foot_centre_and_com_backward() -> None:
    """Fig. 10: after the drop, K_i = 0 leaves the COP ~2 cm in front of the centre of the feet;
    K_i = 700 (T_0 = 700) brings it back to the centre by moving the COM ~2 cm backward."""
    without, with_ = _rollout(5.0, cop_ki=0.0), _rollout(5.0)
    assert not without["terminated"] and not with_["terminated"]
    cop_without, cop_with = _steady(without, "cop_x"), _steady(with_, "cop_x")
    assert cop_without > 0.012  # the load in front pushes the COP forward
    assert abs(cop_with) < 0.3 * cop_without
    assert _steady(with_, "com_x") < _steady(without, "com_x") - 0.01


def test_two_masses_cop_feedback_regulates_cop_while_com_moves_back_with_each_weight() -> None:
    """Fig. 11: two masses, at 1.0 s and 2.5 s. Without force feedback the COP moves forward with
    each weight while the COM stays over the feet; with it the COM moves backward with each weight
    and the COP ends at the centre of the feet."""
    runs = {ki: _rollout(5.0, cop_ki=ki, n_masses=2, drop_times=(1.0, 2.5)) for ki in (0.0, 700.0)}
    assert not any(run["terminated"] for run in runs.values())
    windows = {"before": slice(40, 50), "first": slice(100, 125), "second": slice(225, 250)}

    def at(run: dict[str, np.ndarray], key: str) -> list[float]:
        return [float(np.mean(run[key][w])) for w in windows.values()]

    cop, com = at(runs[0.0], "cop_x"), at(runs[0.0], "com_x")
    assert cop[0] + 0.01 < cop[1] < cop[2]
    assert np.all(np.abs(com) < 0.005)
    cop, com = at(runs[700.0], "cop_x"), at(runs[700.0], "com_x")
    assert com[0] > com[1] + 0.005 > com[2] + 0.01
    assert abs(cop[2]) < 0.01
    assert -0.09 < _steady(runs[700.0], "height_error") < -0.05  # 2 x 4.5 kg g / K_p, less the joint PD


def test_total_cop_matches_the_foot_wrench_sensors() -> None:
    env = gym.make(ENV_ID, action_mode="dbfc", drop_times=[0.1]).unwrapped
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(20):
        _, _, terminated, _, info = env.step(0.3 * rng.uniform(-1, 1, env.action_space.shape))
        wrenches = env.plant.foot_wrenches()
        reference = wrenches[:, 2] @ env.plant.foot_cops(wrenches) / wrenches[:, 2].sum()
        np.testing.assert_allclose(info["cop"][:2], reference[:2], atol=1e-3)
        if terminated:
            break
    obs = env._observation()
    centre = env.plant.sole_positions().mean(axis=0)
    np.testing.assert_allclose(obs[env.observation_layout["cop_error"]], info["cop"][:2] - centre[:2], atol=1e-5)


def test_same_seed_same_trajectory_with_random_drop_times() -> None:
    def rollout(seed: int) -> tuple[np.ndarray, int, np.ndarray]:
        env = gym.make(ENV_ID, n_masses=2, first_drop=(0.1, 0.3), drop_interval=(0.1, 0.2))
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(7)
        trajectory = [obs]
        for _ in range(30):
            obs, _, _, _, info = env.step(0.3 * env.action_space.sample())
            trajectory.append(obs)
        env.close()
        return np.array(trajectory), info["n_dropped"], env.unwrapped.drop_times()

    (a, dropped, times), (b, _, _) = rollout(123), rollout(123)
    np.testing.assert_array_equal(a, b)
    assert dropped == 2 and 0.1 <= times[0] <= 0.3
    _, _, other_times = rollout(124)
    assert not np.array_equal(times, other_times)
