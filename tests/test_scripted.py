"""The paper's scripted controllers in the environments: push recovery and posture control."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import dbfc_gym  # noqa: F401
from agents.scripted import scripted_policy
from dbfc_gym.model.robots import ROBOTS
from envs.base import ACTION_MODES


def test_balance_survives_150_N_pushes_in_random_directions() -> None:
    """>= 95 % of 20 seeded 5 s episodes, each with 2-4 pushes of 150 N for 0.1 s (15 N·s)."""
    survived, pushes = 0, 0
    for seed in range(20):
        env = gym.make(
            "dbfc_gym/Balance-v0", push_force=(150.0, 150.0), push_interval=(1.0, 2.0), max_episode_steps=250
        )
        obs, _ = env.reset(seed=seed)
        policy = scripted_policy(env)
        terminated = truncated = False
        was_pushing = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            pushing = bool(np.any(info["push_force"]))
            pushes += pushing and not was_pushing
            was_pushing = pushing
        survived += not terminated
        env.close()
    assert pushes >= 40
    assert survived >= 19


def _peak_torso_error(robot: str, gains: tuple[float, float] | None, weights: float) -> tuple[float, bool]:
    """Peak torso orientation error after a 0.1 s push of ``weights`` x m g at mid-torso."""
    env = gym.make("dbfc_gym/Posture-v0", robot=robot, random_pushes=False, posture_gains=gains)
    env.reset(seed=0)
    unwrapped = env.unwrapped
    force = weights * unwrapped.robot.weight
    peak, terminated = 0.0, False
    for k in range(150):
        if k == 10:
            unwrapped.push(np.array([force, 0.0, 0.0]), 0.1)  # from behind, at mid-torso (torso COM)
        _, _, terminated, _, _ = env.step(np.zeros(env.action_space.shape))
        peak = max(peak, float(np.linalg.norm(unwrapped.orientation_error())))
        if terminated:
            break
    return peak, terminated


@pytest.mark.parametrize("robot", sorted(ROBOTS))
@pytest.mark.parametrize("weights", [0.135, 0.27])
def test_posture_control_reduces_peak_torso_deviation(robot: str, weights: float) -> None:
    """Fig. 5: without posture control the torso swings far more after a mid-torso push (100 and
    200 N on the humanoid: 0.135 and 0.27 of its weight; the same fractions on the G1)."""
    with_posture, fell_with = _peak_torso_error(robot, None, weights)
    without, fell_without = _peak_torso_error(robot, (0.0, 0.0), weights)
    assert not fell_with and not fell_without
    assert with_posture < 0.5 * without


@pytest.mark.parametrize("mode", ACTION_MODES)
def test_scripted_policy_stands_in_every_action_mode(mode: str) -> None:
    env = gym.make("dbfc_gym/Posture-v0", action_mode=mode, random_pushes=False)
    obs, _ = env.reset(seed=3)
    policy = scripted_policy(env)
    for _ in range(100):
        action, _ = policy.predict(obs, deterministic=True)
        assert env.action_space.contains(action)
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
    assert info["torso_tilt"] < 0.3
