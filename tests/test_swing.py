"""Minimum-jerk swing-foot trajectories (dbfc_gym.walking.swing): boundary conditions, apex, derivatives
against finite differences, clamping, yaw, and the link to planned footsteps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.model.native import compiled_core
from dbfc_gym.walking.footsteps import Footstep, FootstepPlanner
from dbfc_gym.walking.swing import RetargetableSwing, SwingTrajectory, minimum_jerk

START = np.array([0.03, 0.09, 0.0])
END = np.array([0.33, 0.12, 0.04])  # forward, a bit out, onto a 4 cm step
DURATION = 0.5
T0 = 1.2


@pytest.fixture
def swing() -> SwingTrajectory:
    return SwingTrajectory(START, END, DURATION, start_yaw=0.1, end_yaw=0.4, start_time=T0)


def test_minimum_jerk_profile() -> None:
    s, ds, dds = minimum_jerk(np.array([0.0, 0.5, 1.0]))
    assert s == pytest.approx([0.0, 0.5, 1.0])
    assert ds == pytest.approx([0.0, 1.875, 0.0])  # peak velocity 15/8 at mid-time
    assert dds == pytest.approx([0.0, 0.0, 0.0])


def test_boundary_conditions(swing: SwingTrajectory) -> None:
    for t, point in ((T0, START), (T0 + DURATION, END)):
        state = swing.evaluate(t)
        assert state.position == pytest.approx(point, abs=1e-15)
        assert np.abs(state.velocity).max() < 1e-12
        assert np.abs(state.acceleration).max() < 1e-12
        assert abs(state.yaw_rate) < 1e-12 and abs(state.yaw_acceleration) < 1e-12
    assert swing.evaluate(T0).yaw == pytest.approx(0.1)
    assert swing.evaluate(T0 + DURATION).yaw == pytest.approx(0.4)
    # Just inside the ends the motion is continuous: velocity and acceleration start from zero.
    eps = 1e-6
    assert np.abs(swing.evaluate(T0 + eps).velocity).max() < 1e-9
    assert np.abs(swing.evaluate(T0 + DURATION - eps).acceleration).max() < 1e-3


def test_apex_at_mid_swing(swing: SwingTrajectory) -> None:
    mid = swing.evaluate(T0 + 0.5 * DURATION)
    apex = max(START[2], END[2]) + 0.05  # the paper's 5 cm above the higher end
    assert mid.position[2] == pytest.approx(apex)
    assert mid.velocity[2] == pytest.approx(0.0, abs=1e-12)
    assert mid.position[:2] == pytest.approx(0.5 * (START[:2] + END[:2]))
    samples = swing.sample(np.linspace(T0, T0 + DURATION, 501))
    assert samples.position[:, 2].max() == pytest.approx(apex)
    assert samples.position[:, 2].min() >= -1e-15  # never below the take-off ground
    # A 10 cm apex when asked.
    high = SwingTrajectory(START, START + np.array([0.2, 0.0, 0.0]), 0.4, apex_height=0.10)
    assert high.evaluate(0.2).position[2] == pytest.approx(0.10)


def test_derivatives_match_finite_differences(swing: SwingTrajectory) -> None:
    h = 1e-6
    for t in np.linspace(T0 + 0.01, T0 + DURATION - 0.01, 23):
        s, plus, minus = swing.evaluate(t), swing.evaluate(t + h), swing.evaluate(t - h)
        assert s.velocity == pytest.approx((plus.position - minus.position) / (2 * h), abs=1e-6)
        # abs 1e-3: at the apex the jerk jumps (~190 m/s³), an O(h·jerk) central-difference error.
        assert s.acceleration == pytest.approx((plus.velocity - minus.velocity) / (2 * h), abs=1e-3)
        assert s.yaw_rate == pytest.approx((plus.yaw - minus.yaw) / (2 * h), abs=1e-6)
        assert s.yaw_acceleration == pytest.approx((plus.yaw_rate - minus.yaw_rate) / (2 * h), abs=1e-4)
    # Acceleration is continuous through the apex (the two vertical segments join with zero).
    mid = T0 + 0.5 * DURATION
    a_minus, a_plus = swing.evaluate(mid - 1e-7).acceleration, swing.evaluate(mid + 1e-7).acceleration
    assert a_minus == pytest.approx(a_plus, abs=1e-4)


def test_clamped_outside_the_swing(swing: SwingTrajectory) -> None:
    before, after = swing.evaluate(T0 - 1.0), swing.evaluate(T0 + DURATION + 1.0)
    assert before.position == pytest.approx(START) and after.position == pytest.approx(END)
    for state in (before, after):
        assert not state.velocity.any() and not state.acceleration.any()
        assert state.yaw_rate == 0.0


def test_yaw_takes_the_short_way_round() -> None:
    swing = SwingTrajectory(START, END, DURATION, start_yaw=3.0, end_yaw=-3.0)
    assert swing.yaw_change == pytest.approx(2 * math.pi - 6.0)
    end_yaw = swing.evaluate(DURATION).yaw
    assert math.remainder(end_yaw - (-3.0), 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    yaws = swing.sample(np.linspace(0.0, DURATION, 50)).yaw
    assert np.all(np.diff(yaws) >= 0.0) and yaws.max() <= 3.0 + 0.29


def test_from_planned_step() -> None:
    planner = FootstepPlanner(step_duration=0.6, double_support_duration=0.1)
    plan = planner.plan(Footstep(0.0, 0.09, 0.0, "left"), Footstep(0.0, -0.09, 0.0, "right"), "right", vx=0.3)
    phase = plan.swing_phases()[0]
    swing = SwingTrajectory.from_swing_phase(phase)
    assert swing.start_time == pytest.approx(phase.liftoff_time)
    assert swing.end_time == pytest.approx(phase.touchdown_time)
    assert swing.evaluate(phase.touchdown_time).position == pytest.approx(phase.target.position3())
    assert swing.evaluate(phase.liftoff_time).position == pytest.approx(phase.start.position3())


def test_rejects_bad_input() -> None:
    with pytest.raises(ConfigurationError):
        SwingTrajectory(START, END, 0.0)
    with pytest.raises(ConfigurationError):
        SwingTrajectory(START, END, 0.5, apex_height=-0.01)
    with pytest.raises(InvalidCommandError):
        SwingTrajectory([0.0, np.nan, 0.0], END, 0.5)
    with pytest.raises(InvalidCommandError):
        SwingTrajectory(START[:2], END, 0.5)
    with pytest.raises(InvalidCommandError):
        SwingTrajectory(START, END, 0.5).evaluate(float("nan"))


def _retargeted_swing(rng: np.random.Generator) -> RetargetableSwing:
    start = rng.uniform(-0.3, 0.3, 3) * (1.0, 1.0, 0.1)
    end = start + rng.uniform(-0.4, 0.4, 3) * (1.0, 1.0, 0.1)
    t0, duration = float(rng.uniform(0.0, 2.0)), float(rng.uniform(0.2, 0.8))
    trajectory = SwingTrajectory(
        start, end, duration, float(rng.uniform(0.0, 0.08)), *rng.uniform(-math.pi, math.pi, 2), start_time=t0
    )
    swing = RetargetableSwing("left", trajectory)
    for t in np.sort(rng.uniform(t0, t0 + duration, int(rng.integers(0, 12)))):
        swing.retarget(float(t), swing.target[:2] + rng.uniform(-0.05, 0.05, 2))
    return swing


@pytest.mark.skipif(compiled_core() is None, reason="dbfc_native is not installed")
def test_compiled_sampling_is_the_python_reference() -> None:
    """RetargetableSwing.sample runs compiled where dbfc_native is installed: the numbers of the
    numpy reference (to round-off in the sums over the corrections) before take-off, through the
    swing and its corrections, and in the ground search after the planned touchdown."""
    rng = np.random.default_rng(11)
    for _ in range(300):
        swing = _retargeted_swing(rng)
        t0, t1 = swing.trajectory.start_time, swing.touchdown_time
        times = np.sort(rng.uniform(t0 - 0.05, t1 + 0.1, int(rng.integers(1, 12))))
        times[0] = rng.choice([t0, 0.5 * (t0 + t1), t1, times[0]])  # the profile's joints too
        compiled, reference = swing.sample(times, 0.2), swing._python_sample(times, 0.2)
        for a, b in zip(compiled, reference, strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
        for a, b in zip(swing.evaluate(times[0], 0.2), swing._python_evaluate(times[0], 0.2), strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_sampling_is_evaluation_at_each_time() -> None:
    """The numpy references of sample and evaluate agree (the compiled ones are tested against them)."""
    rng = np.random.default_rng(12)
    for _ in range(50):
        swing = _retargeted_swing(rng)
        times = np.linspace(swing.trajectory.start_time - 0.05, swing.touchdown_time + 0.1, 9)
        samples = swing._python_sample(times, 0.3)
        for k, t in enumerate(times):
            state = swing._python_evaluate(float(t), 0.3)
            for name in ("position", "velocity", "acceleration", "yaw", "yaw_rate", "yaw_acceleration"):
                np.testing.assert_allclose(getattr(samples, name)[k], getattr(state, name), rtol=0, atol=1e-12)
