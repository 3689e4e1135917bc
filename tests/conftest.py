"""Shared fixtures: the robot model, a plant, and random MuJoCo states of the humanoid."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering, before mujoco opens a GL context

import mujoco
import numpy as np
import pytest
from hypothesis import settings

from dbfc_gym import DBFCController, Plant, RobotModel
from dbfc_gym.model.native import BACKENDS, native_available, robot_model

# The same examples on every run (CI and here): a failure found once is found again; set
# HYPOTHESIS_PROFILE=explore to draw fresh examples.
settings.register_profile("ci", derandomize=True, deadline=None)
settings.register_profile("explore", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


AVAILABLE_BACKENDS = [b for b in BACKENDS if b != "native" or native_available()]
"""The backends the physics tests run on: both wherever dbfc_native is installed (the README's
commands install it; tests/test_native.py fails when it is missing unless DBFC_GYM_NO_NATIVE=1)."""


@pytest.fixture(scope="session", params=AVAILABLE_BACKENDS)
def backend(request) -> str:
    return request.param


@pytest.fixture(scope="session")
def robot(backend: str) -> RobotModel:
    return robot_model("humanoid", backend)


@pytest.fixture(scope="session")
def controller(robot: RobotModel) -> DBFCController:
    return DBFCController(robot)


@pytest.fixture
def plant() -> Plant:
    plant = Plant()
    plant.reset()
    return plant


def random_state(model: mujoco.MjModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random MuJoCo (qpos, qvel): any base pose and orientation, joints within their limits."""
    qpos = np.zeros(model.nq)
    qpos[0:3] = rng.uniform(-1.0, 1.0, 3)
    quat = rng.normal(size=4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    lo, hi = model.jnt_range[1:, 0], model.jnt_range[1:, 1]
    qpos[7:] = rng.uniform(lo, hi)
    qvel = rng.normal(scale=1.5, size=model.nv)
    return qpos, qvel
