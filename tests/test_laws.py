"""The command-generating laws on their own (no MuJoCo): eq (24), (26), (29)-(32), (34)."""

from __future__ import annotations

import numpy as np
import pytest

from dbfc_gym.errors import ConfigurationError
from dbfc_gym.laws.feedback import angular_momentum_damping, com_pd, torso_posture_pd
from dbfc_gym.laws.lift import CopIntegrator, lift_force, lift_task_wrenches
from dbfc_gym.spatial import yaw_rotation


def test_com_pd_eq_24_and_its_trajectory_form_eq_34() -> None:
    com, vel = np.array([0.01, -0.02, 0.9]), np.array([0.1, 0.0, -0.05])
    target = np.array([0.0, 0.0, 0.92])
    np.testing.assert_allclose(com_pd(com, vel, target, 40.0, 12.0), 40.0 * (target - com) - 12.0 * vel)
    v_ref, a_ref = np.array([0.5, 0.1, 0.0]), np.array([0.2, -0.3, 0.0])
    np.testing.assert_allclose(
        com_pd(com, vel, target, 40.0, 12.0, v_ref, a_ref), a_ref + 40.0 * (target - com) + 12.0 * (v_ref - vel)
    )
    # Stable: the closed loop C̈ = C̈_des decays (critically damped for K_d = 2 sqrt(K_p)).
    c, v, dt = np.array([0.05, 0.0, 0.0]), np.zeros(3), 1e-3
    for _ in range(3000):
        v += dt * com_pd(c, v, np.zeros(3), 40.0, 2 * np.sqrt(40.0))
        c += dt * v
    assert np.linalg.norm(c) < 1e-4


def test_angular_momentum_damping_opposes_l() -> None:
    L = np.array([1.0, -2.0, 0.5])
    np.testing.assert_allclose(angular_momentum_damping(L, 5.0), -5.0 * L)


def test_torso_posture_pd_eq_26_is_the_angle_error_for_a_single_axis() -> None:
    R = yaw_rotation(0.3)
    torque = torso_posture_pd(R, np.array([0.0, 0.0, 0.2]), np.eye(3), 150.0, 150.0)
    np.testing.assert_allclose(torque, [0.0, 0.0, 150.0 * -0.3 - 150.0 * 0.2], atol=1e-12)


def test_lift_force_eq_29() -> None:
    assert lift_force(1.0, 0.98, 0.1, 1000.0, 20.0, 5.7, 9.81) == pytest.approx(1000.0 * 0.02 - 20.0 * 0.1 + 5.7 * 9.81)
    assert lift_force(1.0, 1.0, 0.0, 1000.0, 0.0, 0.0, 9.81) == 0.0


def test_lift_task_wrenches_share_f_lift_between_the_hands_eq_30_31() -> None:
    l_hand, r_hand = lift_task_wrenches(100.0, ("l_hand", "r_hand"))
    assert (l_hand.frame, r_hand.frame) == ("l_hand", "r_hand")
    np.testing.assert_array_equal(l_hand.force, [0.0, 0.0, 50.0])
    np.testing.assert_array_equal(l_hand.force + r_hand.force, [0.0, 0.0, 100.0])
    np.testing.assert_array_equal(l_hand.torque, 0.0)


def test_cop_integrator_eq_32_drives_the_cop_error_to_zero() -> None:
    """Closed loop with a quasi-static plant, COP = C_xy + offset: the integral removes the offset
    with the time constant T_0 / K_i (1 s for 700 / 700)."""
    integrator = CopIntegrator(ki=700.0, t0=700.0, limit=0.1)
    centre, offset, dt = np.zeros(3), np.array([0.02, -0.01, 0.0]), 0.002
    errors = []
    for k in range(5000):
        cop = np.array([*integrator.shift, 0.0]) + offset
        integrator.update(centre, cop, dt)
        errors.append(np.linalg.norm(cop[:2]))
        if k == 499:  # one time constant: e^-1 of the initial error left
            assert errors[-1] == pytest.approx(np.exp(-1.0) * errors[0], rel=0.01)
    assert errors[-1] < 1e-3 * errors[0]
    np.testing.assert_allclose(integrator.shift, -offset[:2], atol=1e-4)


def test_cop_integrator_limits_its_shift_ignores_nan_and_resets() -> None:
    integrator = CopIntegrator(ki=700.0, t0=700.0, limit=0.05)
    for _ in range(1000):
        integrator.update(np.zeros(3), np.array([1.0, -1.0, 0.0]), 0.01)
    np.testing.assert_array_equal(integrator.shift, [-0.05, 0.05])
    integrator.update(np.zeros(3), np.full(3, np.nan), 0.01)  # no foot contact: hold
    np.testing.assert_array_equal(integrator.shift, [-0.05, 0.05])
    integrator.reset()
    np.testing.assert_array_equal(integrator.shift, 0.0)
    off = CopIntegrator(ki=0.0, t0=700.0, limit=0.05)
    off.update(np.zeros(3), np.ones(3), 1.0)
    np.testing.assert_array_equal(off.shift, 0.0)
    with pytest.raises(ConfigurationError):
        CopIntegrator(ki=700.0, t0=0.0, limit=0.05)
