"""Footstep planning (dbfc_gym.walking.footsteps): plans for commanded velocities, the ZMP reference, support
phases, and capture-point foot placement."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.laws.capture_point import capture_point
from dbfc_gym.spatial import yaw_rotation, yaw_rotations
from dbfc_gym.walking.footsteps import Footstep, FootstepPlan, FootstepPlanner, StepLimits, other_side

T, T_DS, WIDTH = 0.6, 0.1, 0.18
LEFT = Footstep(0.03, 0.09, 0.0, "left")
RIGHT = Footstep(0.03, -0.09, 0.0, "right")


@pytest.fixture
def planner() -> FootstepPlanner:
    return FootstepPlanner(step_duration=T, double_support_duration=T_DS, step_width=WIDTH)


def _in_frame(step: Footstep, stance: Footstep) -> np.ndarray:
    """Offset of ``step`` in the frame of ``stance`` [m]."""
    return yaw_rotation(stance.yaw)[:2, :2].T @ (step.position - stance.position)


def test_forward_plan(planner: FootstepPlanner) -> None:
    plan = planner.plan(LEFT, RIGHT, "right", vx=0.3, start_time=2.0)
    steps = plan.steps
    assert len(steps) == 3  # the paper's 3 steps ahead
    assert [s.side for s in steps] == ["left", "right", "left"]
    assert [s.time for s in steps] == pytest.approx([2.0 + T, 2.0 + 2 * T, 2.0 + 3 * T])
    xs = [RIGHT.x] + [s.x for s in steps]
    assert np.diff(xs) == pytest.approx([0.3 * T] * 3)  # step length vx T
    assert [s.y for s in steps] == pytest.approx([0.09, -0.09, 0.09])  # step width
    assert all(s.yaw == 0.0 for s in steps)
    # Stepping in place: the swing foot lands beside the stance foot.
    still = planner.plan(LEFT, RIGHT, "left").steps
    assert np.allclose([s.position for s in still], [(0.03, -0.09), (0.03, 0.09), (0.03, -0.09)])
    assert len(FootstepPlanner(n_steps=5).plan(LEFT, RIGHT, "left").steps) == 5


def test_steps_are_clamped_and_never_cross(planner: FootstepPlanner) -> None:
    fast = planner.plan(LEFT, RIGHT, "right", vx=3.0).steps
    assert np.diff([RIGHT.x] + [s.x for s in fast]) == pytest.approx([planner.limits.max_forward] * 3)
    back = planner.plan(LEFT, RIGHT, "right", vx=-3.0).steps
    assert np.diff([RIGHT.x] + [s.x for s in back]) == pytest.approx([-planner.limits.max_backward] * 3)
    # Sideways to the left: the centre path moves vy T per step; every step keeps its side.
    side = planner.plan(LEFT, RIGHT, "right", vy=0.1).steps
    assert side[-1].y - side[0].y == pytest.approx(2 * 0.1 * T)
    for vy in (0.1, 1.0, -1.0):
        plan = planner.plan(LEFT, RIGHT, "right", vy=vy)
        supports = plan.supports()
        for prev, step in itertools.pairwise(supports):
            lateral = _in_frame(step, prev)[1] * (1.0 if step.side == "left" else -1.0)
            assert planner.limits.min_width - 1e-12 <= lateral <= planner.limits.max_width + 1e-12


def test_turning_rotates_the_steps(planner: FootstepPlanner) -> None:
    wz = 0.5
    plan = planner.plan(LEFT, RIGHT, "right", vx=0.2, wz=wz)
    yaws = [s.yaw for s in plan.steps]
    assert yaws == pytest.approx([wz * T, 2 * wz * T, 3 * wz * T])
    assert all(np.diff([s.y for s in plan.steps[::2]]) > 0.0)  # curving to the left
    # Turning in place: the feet stay w/2 either side of a fixed centre, rotated with the heading.
    turn = planner.plan(LEFT, RIGHT, "right", wz=-0.5)
    centre = np.array([0.03, 0.0])
    for s in turn.steps:
        offset = s.position - centre
        assert np.linalg.norm(offset) == pytest.approx(WIDTH / 2)
        normal = yaw_rotation(s.yaw)[:2, :2] @ np.array([0.0, 1.0 if s.side == "left" else -1.0])
        assert offset / np.linalg.norm(offset) == pytest.approx(normal)
    assert turn.steps[-1].yaw == pytest.approx(-3 * 0.5 * T)
    # The turn rate per step is clamped.
    assert planner.plan(LEFT, RIGHT, "right", wz=10.0).steps[0].yaw == pytest.approx(planner.max_turn)


def test_zmp_reference(planner: FootstepPlanner) -> None:
    t0 = 1.0
    plan = planner.plan(LEFT, RIGHT, "right", vx=0.3, start_time=t0, zmp_start=[0.03, 0.0])
    s1, s2, s3 = plan.steps
    # Before t0 and at t0: the start; then a linear transfer onto the stance foot.
    assert plan.zmp_at(0.0) == pytest.approx([0.03, 0.0])
    assert plan.zmp_at(t0 + 0.5 * T_DS) == pytest.approx([0.03, -0.045])
    # Single support: at the stance foot for the whole phase.
    for t in np.linspace(t0 + T_DS, t0 + T, 5):
        assert plan.zmp_at(t) == pytest.approx(RIGHT.position)
    # Double support after each touchdown: linear from the old to the new support.
    for a, b, touchdown in ((RIGHT, s1, s1.time), (s1, s2, s2.time), (s2, s3, s3.time)):
        for frac in (0.25, 0.5, 0.75):
            expected = (1 - frac) * a.position + frac * b.position
            assert plan.zmp_at(touchdown + frac * T_DS) == pytest.approx(expected)
        assert plan.zmp_at(touchdown + T_DS + 0.2) == pytest.approx(b.position)
    # Held on the last footstep; or, when stopping, moved between the last two.
    assert plan.zmp_at(plan.end_time + 5.0) == pytest.approx(s3.position)
    stop = planner.plan(LEFT, RIGHT, "right", vx=0.3, start_time=t0, stop=True)
    assert stop.zmp_at(stop.end_time) == pytest.approx(0.5 * (s2.position + s3.position))
    # The sampled reference for the preview controller.
    ref = plan.zmp_reference(0.0, 400, 0.01)
    assert ref.shape == (400, 2)
    assert ref[150] == pytest.approx(plan.zmp_at(1.5))
    # Default start: the foot about to swing (where the ZMP is at the stance foot's touchdown).
    assert planner.plan(LEFT, RIGHT, "right").zmp_start == pytest.approx(LEFT.position)


def test_support_phases_and_swings(planner: FootstepPlanner) -> None:
    plan = planner.plan(LEFT, RIGHT, "right", vx=0.3, start_time=0.0)
    assert plan.support_phase(0.05) == (True, "right", None)
    assert plan.support_phase(0.3) == (False, "right", 0)
    assert plan.support_phase(T + 0.05) == (True, "left", None)
    assert plan.support_phase(T + 0.3) == (False, "left", 1)
    assert plan.support_phase(10.0).double_support
    swings = plan.swing_phases()
    assert [s.side for s in swings] == ["left", "right", "left"]
    assert swings[0].start == LEFT and swings[0].target == plan.steps[0]
    assert swings[1].start == RIGHT and swings[2].start == plan.steps[0]
    for s in swings:
        assert s.touchdown_time - s.liftoff_time == pytest.approx(T - T_DS)


def test_capture_point() -> None:
    z_c, g = 0.9, 9.81
    omega = math.sqrt(g / z_c)
    xi = capture_point([0.1, -0.2, 0.9], [0.5, 0.3, 0.0], z_c, g)
    assert xi == pytest.approx([0.1 + 0.5 / omega, -0.2 + 0.3 / omega])


def _adapt(planner: FootstepPlanner, plan: FootstepPlan, *args, **kwargs) -> FootstepPlan:
    """The plan adapted by capture-point placement, as the walker builds it on a retarget."""
    return plan.shifted(planner.placement_shift(plan, *args, **kwargs))


def test_adaptation_follows_a_disturbance(planner: FootstepPlanner) -> None:
    plan = planner.plan(LEFT, RIGHT, "right", vx=0.2)
    xi_plan = np.array([0.10, -0.02])
    # A forward push: the next step lands further forward by the capture point deviation, and the
    # later steps move with it (step lengths and widths kept).
    pushed = _adapt(planner, plan, xi_plan + np.array([0.08, 0.0]), xi_plan)
    shift = pushed.steps[0].position - plan.steps[0].position
    assert shift == pytest.approx([0.08, 0.0])
    for a, b in zip(plan.steps, pushed.steps, strict=True):
        assert b.position - a.position == pytest.approx(shift)
        assert (b.side, b.yaw, b.time) == (a.side, a.yaw, a.time)
    # Sideways push to the left: the left foot steps out to the left.
    out = _adapt(planner, plan, xi_plan + np.array([0.0, 0.05]), xi_plan)
    assert out.steps[0].y == pytest.approx(plan.steps[0].y + 0.05)
    # The deviation grows by e^{ω Δt} until touchdown.
    omega = 3.3
    grown = _adapt(planner, plan, xi_plan + np.array([0.02, 0.0]), xi_plan, omega=omega, time_to_touchdown=0.2)
    assert grown.steps[0].x - plan.steps[0].x == pytest.approx(0.02 * math.exp(omega * 0.2))
    # Clamped: a big forward push stops at max_forward ahead of the stance foot; a push to the
    # right (toward the stance foot) never puts the left foot across it.
    huge = _adapt(planner, plan, xi_plan + np.array([1.0, 0.0]), xi_plan)
    assert _in_frame(huge.steps[0], RIGHT)[0] == pytest.approx(planner.limits.max_forward)
    inward = _adapt(planner, plan, xi_plan + np.array([0.0, -0.5]), xi_plan)
    assert _in_frame(inward.steps[0], RIGHT)[1] == pytest.approx(planner.limits.min_width)
    wide = _adapt(planner, plan, xi_plan + np.array([0.0, 2.0]), xi_plan)
    assert _in_frame(wide.steps[0], RIGHT)[1] == pytest.approx(planner.limits.max_width)
    # The ZMP reference follows the moved footsteps.
    t = pushed.steps[0].time + T_DS + 0.1
    assert pushed.zmp_at(t) == pytest.approx(pushed.steps[0].position)


def test_rejects_bad_input(planner: FootstepPlanner) -> None:
    with pytest.raises(InvalidCommandError):
        Footstep(0.0, 0.0, 0.0, "middle")  # type: ignore[arg-type]
    with pytest.raises(InvalidCommandError):
        Footstep(float("nan"), 0.0)
    with pytest.raises(InvalidCommandError):
        other_side("up")  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError):
        FootstepPlanner(step_duration=0.5, double_support_duration=0.5)
    with pytest.raises(ConfigurationError):
        FootstepPlanner(step_duration=-0.5)
    with pytest.raises(ConfigurationError):
        FootstepPlanner(step_width=0.05)  # below min_width: feet would overlap
    with pytest.raises(ConfigurationError):
        FootstepPlanner(n_steps=0)
    with pytest.raises(ConfigurationError):
        StepLimits(min_width=0.3, max_width=0.2)
    with pytest.raises(InvalidCommandError):
        planner.plan(RIGHT, LEFT, "right")
    with pytest.raises(InvalidCommandError):
        planner.plan(LEFT, RIGHT, "right", vx=float("inf"))
    with pytest.raises(InvalidCommandError):
        planner.plan(LEFT, RIGHT, "both")  # type: ignore[arg-type]
    plan = planner.plan(LEFT, RIGHT, "right")
    with pytest.raises(InvalidCommandError):
        _adapt(planner, plan, [np.nan, 0.0], [0.0, 0.0])
    with pytest.raises(InvalidCommandError):
        _adapt(planner, plan, [0.1, 0.0], [0.0, 0.0], time_to_touchdown=0.2)  # needs omega
    with pytest.raises(InvalidCommandError):
        plan.zmp_reference(0.0, 0, 0.01)


def test_yaw_rotations_are_yaw_rotation_of_each() -> None:
    yaws = np.array([-3.0, -0.4, 0.0, 1.2, 3.1])
    stacked = yaw_rotations(yaws)
    for yaw, R in zip(yaws, stacked, strict=True):
        np.testing.assert_allclose(R, yaw_rotation(float(yaw)), rtol=0, atol=1e-15)
