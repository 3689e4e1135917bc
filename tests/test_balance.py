"""Standing balance in real MuJoCo physics: accuracy, force tracking, pushes, falls, divergence."""

from __future__ import annotations

import numpy as np
import pytest

from dbfc_gym import DBFCController, Plant, SimulationDivergedError, center_of_pressure
from dbfc_gym.laws.balance import BalanceController
from dbfc_gym.model.native import robot_model
from dbfc_gym.model.robots import ROBOTS

from .conftest import AVAILABLE_BACKENDS


def _simulate(plant: Plant, balance: BalanceController, seconds: float, push=None, record_from=None):
    """Run the balance controller; push = (force (3,), start [s], duration [s]) on the torso.

    Returns (fell, desired, measured): per-step desired and measured foot wrenches after
    ``record_from`` seconds.
    """
    torso = plant.model.body(plant.spec.push_body).id
    desired, measured = [], []
    for _ in range(round(seconds / plant.model.opt.timestep)):
        out = balance.step(plant.data.qpos, plant.data.qvel)
        t = plant.data.time
        active = push is not None and push[1] <= t < push[1] + push[2]
        plant.data.xfrc_applied[torso, 0:3] = push[0] if active else 0.0
        plant.step(out.ctrl)
        if plant.has_fallen():
            return True, desired, measured
        if record_from is not None and t >= record_from:
            desired.append(out.contact.wrenches.copy())
            measured.append(plant.foot_wrenches())
    return False, np.array(desired), np.array(measured)


@pytest.fixture
def balance(plant: Plant, controller: DBFCController) -> BalanceController:
    return BalanceController.over_feet(controller, plant.data.qpos, plant.data.qvel)


@pytest.fixture(params=[(r, b) for r in sorted(ROBOTS) for b in AVAILABLE_BACKENDS], ids=lambda p: "-".join(p))
def any_balance(request) -> tuple[Plant, BalanceController]:
    """A standing plant and the paper's balance controller, for every robot on every backend."""
    name, backend = request.param
    plant = Plant(name)
    plant.reset()
    controller = DBFCController(robot_model(name, backend))
    return plant, BalanceController.over_feet(controller, plant.data.qpos, plant.data.qvel)


def test_stands_10_s_and_measured_wrenches_match_desired(any_balance) -> None:
    plant, balance = any_balance
    fell, desired, measured = _simulate(plant, balance, 10.0, record_from=9.0)
    assert not fell
    balance.dbfc.update(plant.data.qpos, plant.data.qvel)
    assert np.linalg.norm(balance.dbfc.robot.com - balance.com_target) < 0.005
    soles = plant.sole_positions()
    d, m = desired.mean(axis=0), measured.mean(axis=0)
    for foot in range(2):
        assert m[foot, 2] == pytest.approx(d[foot, 2], rel=0.05)
        cop_d = center_of_pressure(d[foot], soles[foot])
        cop_m = center_of_pressure(m[foot], soles[foot])
        assert np.linalg.norm(cop_d - cop_m) < 0.01
    assert m[:, 2].sum() == pytest.approx(balance.dbfc.robot.weight, rel=0.01)


def test_survives_a_push_from_behind_of_a_quarter_of_its_weight(any_balance) -> None:
    """200 N for 0.1 s on the humanoid's torso (0.27 m g), the same fraction of the G1's weight."""
    plant, balance = any_balance
    force = 0.27 * balance.dbfc.robot.weight
    fell, _, _ = _simulate(plant, balance, 5.0, push=(np.array([force, 0.0, 0.0]), 1.0, 0.1))
    assert not fell
    balance.dbfc.update(plant.data.qpos, plant.data.qvel)
    assert np.linalg.norm(balance.dbfc.robot.com - balance.com_target) < 0.01


def test_toppling_push_is_detected_as_a_fall(plant: Plant, balance: BalanceController) -> None:
    # A fall, seen as a non-foot floor contact: not a divergence (which would raise) nor survival.
    fell, _, _ = _simulate(plant, balance, 4.0, push=(np.array([1200.0, 0.0, 0.0]), 0.5, 0.1))
    assert fell


def test_divergence_is_raised_not_silently_reset(plant: Plant) -> None:
    plant.data.qvel[:] = 1e12
    with pytest.raises(SimulationDivergedError, match="mjWARN_BAD"):
        plant.step(np.zeros(plant.model.nu))


def test_foot_normal_forces_are_the_foot_wrenches_f_z(plant) -> None:
    """The contact flags' F_z is foot_wrenches()' to the bit, pushes on a foot included."""
    rng = np.random.default_rng(0)
    foot = plant.foot_bodies[0]
    for i in range(300):
        plant.data.xfrc_applied[foot] = rng.normal(scale=40.0, size=6) if i % 2 else 0.0
        plant.step(rng.uniform(-30.0, 30.0, plant.model.nu))
        assert plant.foot_normal_forces().tobytes() == plant.foot_wrenches()[:, 2].tobytes()
