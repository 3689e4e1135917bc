"""Footstep planning for walking (section V-E): footsteps for a commanded velocity, the ZMP reference
that the preview controller (:mod:`dbfc_gym.walking.preview`) tracks, and capture-point foot placement.

The paper plans footsteps 3 steps into the future and replans just after each touchdown; its foot
placement is adaptive [13]. Here:

- a plan starts at t_0, the touchdown of the current stance foot (or the start from standing);
  each step lasts T (``step_duration``): a double support of T_ds, during which the ZMP moves
  linearly from the previous support to the stance foot, then a single support of T - T_ds while
  the other foot swings to the next footstep, which touches down at t_0 + i T (i = 1..N);
- footsteps follow a centre path advanced by (v_x T, v_y T) in the heading frame and turned by
  ω_z T per step, each foot ±w/2 (``step_width``) beside it, so consecutive footsteps are v_x T apart;
- adaptive placement uses the LIPM capture point ξ = x + ẋ/ω, ω = sqrt(g/z_c): a deviation of ξ from
  the plan, grown by e^{ω Δt} to touchdown, shifts the next footstep by the same amount (the new
  support then holds the deviation instead of letting it diverge), within kinematic step limits.

Coordinates: world x, y [m] on flat ground, yaw [rad] about z, times [s].
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import Literal, NamedTuple

import numpy as np

from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.spatial import yaw_rotation
from dbfc_gym.validation import positive

Side = Literal["left", "right"]
SIDES: tuple[Side, Side] = ("left", "right")


def other_side(side: Side) -> Side:
    """The opposite foot: ``"left"`` <-> ``"right"``."""
    _check_side(side)
    return "right" if side == "left" else "left"


def lateral_sign(side: Side) -> float:
    """+1 for the left foot (it lies on +y of the heading frame), -1 for the right [-]."""
    _check_side(side)
    return 1.0 if side == "left" else -1.0


@dataclass(frozen=True)
class Footstep:
    """A foot placement on flat ground.

    Attributes:
        x, y: position of the sole centre (the ``l_sole``/``r_sole`` site) in world axes [m].
        yaw: heading of the foot about the vertical [rad].
        side: ``"left"`` or ``"right"``.
        time: touchdown time [s] (for the current feet: when they were placed, 0 if unknown).
    """

    x: float
    y: float
    yaw: float = 0.0
    side: Side = "left"
    time: float = 0.0

    def __post_init__(self) -> None:
        _check_side(self.side)
        for name in ("x", "y", "yaw", "time"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise InvalidCommandError(f"footstep {name} must be finite, got {value}")
            object.__setattr__(self, name, value)

    @property
    def position(self) -> np.ndarray:
        """(x, y) [m]."""
        return np.array([self.x, self.y])

    def position3(self, z: float = 0.0) -> np.ndarray:
        """(x, y, z) [m] with the given sole height (0 on the ground)."""
        return np.array([self.x, self.y, z])

    def moved_to(self, position: Sequence[float]) -> Footstep:
        """The same footstep at another (x, y) [m]."""
        return Footstep(float(position[0]), float(position[1]), self.yaw, self.side, self.time)


@dataclass(frozen=True)
class StepLimits:
    """Kinematic limits of a footstep relative to the stance foot, in the stance foot's frame.

    Attributes:
        max_forward: largest forward offset of the swing foot [m].
        max_backward: largest backward offset [m] (>= 0).
        min_width: least lateral distance between the feet [m] (> 0: a foot never crosses the
            stance foot's line; the bundled feet are 0.10 m wide).
        max_width: largest lateral distance [m].
    """

    max_forward: float = 0.40
    max_backward: float = 0.20
    min_width: float = 0.12
    max_width: float = 0.40

    def __post_init__(self) -> None:
        positive(self.max_forward, "max_forward")
        if not math.isfinite(self.max_backward) or self.max_backward < 0.0:
            raise ConfigurationError(f"max_backward must be >= 0, got {self.max_backward}")
        positive(self.min_width, "min_width")
        if not (math.isfinite(self.max_width) and self.max_width > self.min_width):
            raise ConfigurationError(f"max_width {self.max_width} must exceed min_width {self.min_width}")

    def clamp(self, position: np.ndarray, stance: Footstep, side: Side) -> np.ndarray:
        """``position`` (x, y) of a ``side`` footstep clamped into these limits around ``stance``."""
        # Plain floats (numpy's matmul may fuse a multiply-add), as native/src/walker.cpp computes it.
        c, s = math.cos(stance.yaw), math.sin(stance.yaw)  # yaw_rotation's
        dx, dy = float(position[0]) - stance.x, float(position[1]) - stance.y
        forward = min(max(c * dx + s * dy, -self.max_backward), self.max_forward)
        sign = lateral_sign(side)
        lateral = sign * min(max(sign * (c * dy - s * dx), self.min_width), self.max_width)
        return np.array([stance.x + (c * forward - s * lateral), stance.y + (s * forward + c * lateral)])


class SwingPhase(NamedTuple):
    """One planned step: ``side`` swings from ``start`` to ``target`` in [liftoff_time, touchdown_time]."""

    side: Side
    start: Footstep
    target: Footstep
    liftoff_time: float
    touchdown_time: float


class SupportPhase(NamedTuple):
    """Contact state at a time t of a plan.

    Attributes:
        double_support: both feet on the ground.
        stance: the supporting foot of the current step (in double support: the foot receiving the ZMP).
        swing_index: index into ``plan.steps`` of the step in flight (single support), else None.
    """

    double_support: bool
    stance: Side
    swing_index: int | None


@dataclass(frozen=True, eq=False)
class FootstepPlan:
    """N footsteps ahead of the current stance and the timing of the steps (see the module doc).

    Attributes:
        steps: the planned footsteps, alternating sides, ``steps[i].time`` = t_0 + (i+1) T [s].
        left, right: where the feet are at t_0.
        stance: the foot supporting at t_0; ``steps[0]`` is for the other foot.
        start_time: t_0 [s].
        step_duration: T [s].
        double_support_duration: T_ds [s].
        zmp_start: ZMP reference (x, y) at t_0 [m] (the previous support, or the feet's midpoint).
        stop: after the last step, the ZMP moves to the midpoint of the last two footsteps
            (coming to a standstill) instead of onto the last footstep.
    """

    steps: tuple[Footstep, ...]
    left: Footstep
    right: Footstep
    stance: Side
    start_time: float
    step_duration: float
    double_support_duration: float
    zmp_start: np.ndarray
    stop: bool = False

    @property
    def single_support_duration(self) -> float:
        """T - T_ds [s]."""
        return self.step_duration - self.double_support_duration

    @property
    def end_time(self) -> float:
        """When the ZMP reaches its final position (the last double support ends) [s]."""
        return self.start_time + len(self.steps) * self.step_duration + self.double_support_duration

    def foot(self, side: Side) -> Footstep:
        """The initial footstep of ``side``."""
        return self.left if side == "left" else self.right

    def shifted(self, offset: np.ndarray) -> FootstepPlan:
        """The plan with every footstep moved by ``offset`` (x, y) [m]."""
        dx, dy = float(offset[0]), float(offset[1])
        return replace(self, steps=tuple(s.moved_to((s.x + dx, s.y + dy)) for s in self.steps))

    def supports(self) -> list[Footstep]:
        """The supporting footsteps in order: the initial stance foot, then ``steps``."""
        return [self.foot(self.stance), *self.steps]

    def swing_phases(self) -> list[SwingPhase]:
        """Each planned step as a swing from the foot's previous footstep to its target."""
        T_ss = self.single_support_duration
        previous = {"left": self.left, "right": self.right}
        phases = []
        for step in self.steps:
            phases.append(SwingPhase(step.side, previous[step.side], step, step.time - T_ss, step.time))
            previous[step.side] = step
        return phases

    def support_phase(self, t: float) -> SupportPhase:
        """Which feet support the robot at time ``t`` [s] (before t_0: the initial double support;
        after the last touchdown: double support on the last footstep)."""
        supports = self.supports()
        k = math.floor((t - self.start_time) / self.step_duration)
        if k < 0:
            return SupportPhase(True, self.stance, None)
        if k >= len(self.steps):
            return SupportPhase(True, supports[-1].side, None)
        phase_time = t - self.start_time - k * self.step_duration
        if phase_time < self.double_support_duration:
            return SupportPhase(True, supports[k].side, None)
        return SupportPhase(False, supports[k].side, k)

    def zmp_breakpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """(times (M,), ZMP (M, 2)) of the piecewise-linear ZMP reference [s, m].

        Single support: the ZMP at the stance foot; double support: linear transfer from the
        previous support to the new stance foot; held before t_0 and after :attr:`end_time`.
        """
        return self._breakpoints

    @cached_property
    def _breakpoints(self) -> tuple[np.ndarray, np.ndarray]:
        # Once a plan (it is immutable): the preview reads the reference every 10 ms.
        T, T_ds = self.step_duration, self.double_support_duration
        supports = self.supports()
        times = [self.start_time]
        points = [np.asarray(self.zmp_start, dtype=float)]
        for i, foot in enumerate(supports):
            t_start = self.start_time + i * T
            target = foot.position
            if i == len(supports) - 1 and self.stop and len(supports) >= 2:
                target = 0.5 * (supports[-1].position + supports[-2].position)
            if i > 0:
                times.append(t_start)
                points.append(points[-1])
            times.append(t_start + T_ds)
            points.append(target)
        times_array, points_array = np.array(times), np.array(points)
        times_array.flags.writeable = points_array.flags.writeable = False
        return times_array, points_array

    def zmp_at(self, t: float | np.ndarray) -> np.ndarray:
        """ZMP reference p_ref(t) [m]: (2,) for a scalar ``t`` [s], (K, 2) for K times."""
        if isinstance(t, float | int):  # one time (the env's info, every step): np.interp's arithmetic
            times, points = self._breakpoint_lists
            j = bisect.bisect_right(times, t) - 1
            if j < 0 or j >= len(times) - 1 or times[j] == t:
                return np.array(points[min(max(j, 0), len(times) - 1)])
            (x0, y0), (x1, y1), dt = points[j], points[j + 1], times[j + 1] - times[j]
            return np.array([(x1 - x0) / dt * (t - times[j]) + x0, (y1 - y0) / dt * (t - times[j]) + y0])
        times, points = self.zmp_breakpoints()
        t_arr = np.asarray(t, dtype=float)
        return np.stack([np.interp(t_arr, times, points[:, a]) for a in range(2)], axis=-1)

    @cached_property
    def _breakpoint_lists(self) -> tuple[list[float], list[list[float]]]:
        return self._breakpoints[0].tolist(), self._breakpoints[1].tolist()

    def zmp_reference(self, t_start: float, n_samples: int, dt: float) -> np.ndarray:
        """The sampled reference p_ref(t_start + k dt), k = 0..n_samples-1, (n_samples, 2) [m]: the
        input of :meth:`dbfc_gym.walking.preview.PreviewController.step` / ``rollout``."""
        if n_samples < 1:
            raise InvalidCommandError(f"n_samples must be >= 1, got {n_samples}")
        dt = positive(dt, "dt")
        return self.zmp_at(t_start + dt * np.arange(n_samples))


class FootstepPlanner:
    """Plans ``n_steps`` footsteps for a commanded walking velocity (see the module docstring).

    Args:
        step_duration: T, time of one step (double plus single support) [s].
        double_support_duration: T_ds, 0 <= T_ds < T [s].
        step_width: w, lateral distance between the feet [m].
        n_steps: N, footsteps planned ahead (the paper: 3).
        max_turn: largest yaw change per step [rad].
        max_lateral: largest lateral displacement of the centre path per step [m].
        limits: kinematic limits of each footstep around its stance foot (:class:`StepLimits`).
    """

    def __init__(
        self,
        step_duration: float = 0.6,
        double_support_duration: float = 0.1,
        step_width: float = 0.18,
        n_steps: int = 3,
        max_turn: float = 0.35,
        max_lateral: float = 0.15,
        limits: StepLimits | None = None,
    ) -> None:
        self.step_duration = positive(step_duration, "step_duration")
        self.double_support_duration = float(double_support_duration)
        if not (0.0 <= self.double_support_duration < self.step_duration):
            raise ConfigurationError(
                f"double_support_duration must lie in [0, step_duration={step_duration}), got {double_support_duration}"
            )
        self.step_width = positive(step_width, "step_width")
        if int(n_steps) != n_steps or n_steps < 1:
            raise ConfigurationError(f"n_steps must be a positive integer, got {n_steps}")
        self.n_steps = int(n_steps)
        self.max_turn = positive(max_turn, "max_turn")
        self.max_lateral = positive(max_lateral, "max_lateral")
        self.limits = StepLimits() if limits is None else limits
        if not (self.limits.min_width <= self.step_width <= self.limits.max_width):
            raise ConfigurationError(
                f"step_width {step_width} must lie in [{self.limits.min_width}, {self.limits.max_width}]"
            )

    @property
    def single_support_duration(self) -> float:
        """T - T_ds [s]."""
        return self.step_duration - self.double_support_duration

    def plan(
        self,
        left: Footstep,
        right: Footstep,
        stance: Side,
        vx: float = 0.0,
        vy: float = 0.0,
        wz: float = 0.0,
        start_time: float = 0.0,
        zmp_start: Sequence[float] | None = None,
        stop: bool = False,
    ) -> FootstepPlan:
        """Plan ``n_steps`` footsteps from the current feet.

        Args:
            left, right: current footsteps (their ``side`` must match).
            stance: the supporting foot at ``start_time``; the first step moves the other foot.
            vx, vy: commanded forward / leftward velocity in the stance foot's heading frame [m/s].
            wz: commanded turning rate [rad/s] (positive: to the left).
            start_time: t_0 [s], normally the stance foot's touchdown.
            zmp_start: ZMP reference at t_0 [m]; default the other (about to swing) foot, where the
                ZMP is at a touchdown. Pass the feet's midpoint when starting from standing.
            stop: end with the ZMP between the last two footsteps (see :class:`FootstepPlan`).
        """
        if left.side != "left" or right.side != "right":
            raise InvalidCommandError("plan(left, right, ...) needs a left and a right footstep")
        _check_side(stance)
        vx, vy, wz, start_time = (_finite(v, n) for v, n in ((vx, "vx"), (vy, "vy"), (wz, "wz"), (start_time, "t")))
        T = self.step_duration
        d_forward = float(np.clip(vx * T, -self.limits.max_backward, self.limits.max_forward))
        d_lateral = float(np.clip(vy * T, -self.max_lateral, self.max_lateral))
        d_yaw = float(np.clip(wz * T, -self.max_turn, self.max_turn))

        feet = {"left": left, "right": right}
        previous = feet[stance]
        heading = previous.yaw
        half = 0.5 * self.step_width
        centre = previous.position - yaw_rotation(heading)[:2, :2] @ np.array([0.0, lateral_sign(stance) * half])
        side: Side = other_side(stance)
        steps = []
        for i in range(1, self.n_steps + 1):
            centre = centre + yaw_rotation(heading + 0.5 * d_yaw)[:2, :2] @ np.array([d_forward, d_lateral])
            heading += d_yaw
            target = centre + yaw_rotation(heading)[:2, :2] @ np.array([0.0, lateral_sign(side) * half])
            target = self.limits.clamp(target, previous, side)
            step = Footstep(float(target[0]), float(target[1]), heading, side, start_time + i * T)
            # Rebuild the centre from the (possibly clamped) footstep so later steps follow it.
            centre = step.position - yaw_rotation(heading)[:2, :2] @ np.array([0.0, lateral_sign(side) * half])
            steps.append(step)
            previous, side = step, other_side(side)
        if zmp_start is None:
            start = feet[other_side(stance)].position
        else:
            start = np.asarray(zmp_start, dtype=float)
            if start.shape != (2,) or not np.isfinite(start).all():
                raise InvalidCommandError(f"zmp_start must be a finite (x, y), got {zmp_start!r}")
        return FootstepPlan(
            tuple(steps), left, right, stance, start_time, T, self.double_support_duration, start.copy(), stop
        )

    def placement_shift(
        self,
        plan: FootstepPlan,
        capture_point_measured: Sequence[float],
        capture_point_planned: Sequence[float],
        omega: float | None = None,
        time_to_touchdown: float = 0.0,
        gain: float = 1.0,
    ) -> np.ndarray:
        """Capture-point foot placement: the (x, y) displacement [m] of the next footstep
        (``plan.steps[0]``) by the capture point deviation,

        Δ = gain · (ξ_measured - ξ_planned) · e^{ω Δt}   (Δt = ``time_to_touchdown``; ω needed if > 0),

        the moved footstep clamped to :attr:`limits` around the stance foot (never crossing it
        laterally). ``plan.shifted(Δ)`` is the adapted plan: the later steps move by the same
        displacement, so their step lengths and widths are kept (the walker builds it only when the
        swing retargets).
        """
        points = [list(map(float, p[:2])) for p in (capture_point_measured, capture_point_planned)]
        if any(len(p) != 2 or not all(map(math.isfinite, p)) for p in points):
            raise InvalidCommandError("capture points must be finite (x, y) vectors")
        (mx, my), (px, py) = points
        gain = _finite(gain, "gain")
        growth = 1.0
        if time_to_touchdown:
            if omega is None:
                raise InvalidCommandError("placement_shift(time_to_touchdown > 0) needs the LIPM omega")
            growth = math.exp(positive(omega, "omega") * max(_finite(time_to_touchdown, "time_to_touchdown"), 0.0))
        scale = gain * growth  # in floats, as StepLimits.clamp: the same operations as on 2-vectors
        first = plan.steps[0]
        moved = self.limits.clamp(
            (first.x + scale * (mx - px), first.y + scale * (my - py)), plan.foot(plan.stance), first.side
        )
        return np.array([moved[0] - first.x, moved[1] - first.y])


def _check_side(side: object) -> None:
    if side not in SIDES:
        raise InvalidCommandError(f"side must be 'left' or 'right', got {side!r}")


def _finite(value: object, name: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise InvalidCommandError(f"{name} must be finite, got {value}")
    return value
