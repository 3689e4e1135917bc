"""The walking gait (section V-E): the contact schedule over a footstep plan, lift-off and touchdown,
capture-point adaptation of the swing target and the weight-transfer bounds.

- a plan (:mod:`dbfc_gym.walking.footsteps`) is made at the start from standing and replanned just
  after each touchdown from the measured feet;
- contact phases: double support (both feet in K F = u and J) while the ZMP reference moves to the
  new stance foot; single support with the stance foot as the only contact; lift-off and touchdown
  at the planned times, a touchdown delayed (``touchdown_search``) until the plant reports the swing
  foot on the ground;
- capture-point foot placement: the next footstep moves by the deviation of the measured capture
  point ξ = C + Ċ/ω from the planned one (:meth:`FootstepPlanner.placement_shift`), blended into the swing
  (:class:`~dbfc_gym.walking.swing.RetargetableSwing`);
- weight transfer: in double support the normal force of the unloading foot is bounded by
  f_min + β m g (1 - s) and that of the foot that just landed by f_min + β m g s (s: progress
  through the double support, β = ``load_transfer``), so the desired contact wrenches, and the
  torques, change continuously across touchdown and lift-off up to f_min.

The gait holds no model: the walker hands it the measured feet and capture points.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from dbfc_gym.errors import ConfigurationError
from dbfc_gym.validation import positive
from dbfc_gym.walking.footsteps import Footstep, FootstepPlan, FootstepPlanner, Side, StepLimits, other_side
from dbfc_gym.walking.preview import CLOCK_SLACK
from dbfc_gym.walking.swing import RetargetableSwing, SwingTrajectory


@dataclass(frozen=True)
class WalkingParameters:
    """Gait timing, gains and options of :class:`WalkingController`.

    Attributes:
        step_duration: T, one step (double + single support) [s].
        double_support_duration: T_ds [s].
        step_width: lateral distance between the feet [m].
        n_steps: footsteps planned ahead (the paper: 3).
        start_delay: standing time before the first step's double support, the preview's lead
            time to move the COM over the first stance foot [s].
        apex_height: swing apex above the ground [m] (the paper: 5 cm).
        com_kp, com_kd: K_p [1/s²], K_d [1/s] of eq (34), per axis (x, y, z).
        angular_gain: K of L̇_des = -K L [1/s].
        torso_kp, torso_kd: virtual torso torque of eq (26) holding the torso upright, heading
            with the feet [N·m/rad, N·m·s/rad] (0, 0: none).
        swing_kp, swing_kd: task-space PD on the swing sole position [1/s², 1/s].
        swing_rot_kp, swing_rot_kd: the same on its orientation [1/s², 1/s].
        preview_dt, preview_horizon, preview_r: sample time [s], horizon [s] and jerk weight of the
            preview controller (Q_e = 1).
        reset_preview: re-initialise the preview from the measured COM state at each touchdown.
        adapt_gain: gain of the capture-point foot placement (0: footsteps from the velocity
            command only).
        adapt_until: fraction of the single support after which the swing target is frozen [-].
        ik_period: IK update period [s]; q_des is extrapolated with q̇_des in between. 0.02 (once
            per policy step) halves the IK's cost but loses robustness: lateral 150 N pushes
            mid-walk survived 0/5 instead of 3/5 (leftward; 5/5 rightward either way).
        load_transfer: β of the weight-transfer bounds (module docstring), >= 1 so the two feet
            together can carry the weight throughout [-]; 0 switches them off.
        touchdown_search: after the planned touchdown, how long the swing foot may keep
            descending (at ``touchdown_speed`` [m/s]) to find the ground when the plant reports no
            contact [s]; 0 switches to double support at the planned time regardless.
        step_limits: kinematic limits of a footstep around the stance foot
            (:class:`~dbfc_gym.walking.footsteps.StepLimits`, or a dict of its fields).
    """

    step_duration: float = 0.6
    double_support_duration: float = 0.2
    step_width: float = 0.18
    n_steps: int = 3
    start_delay: float = 0.6
    apex_height: float = 0.05
    com_kp: tuple[float, float, float] = (40.0, 40.0, 40.0)
    com_kd: tuple[float, float, float] = (12.6, 12.6, 12.6)
    angular_gain: float = 5.0
    torso_kp: float = 150.0
    torso_kd: float = 150.0
    swing_kp: float = 100.0
    swing_kd: float = 20.0
    swing_rot_kp: float = 400.0
    swing_rot_kd: float = 40.0
    preview_dt: float = 0.01
    preview_horizon: float = 1.6
    preview_r: float = 1e-6
    reset_preview: bool = True
    adapt_gain: float = 1.0
    adapt_until: float = 0.6
    ik_period: float = 0.01
    load_transfer: float = 1.5
    touchdown_search: float = 0.1
    touchdown_speed: float = 0.2
    step_limits: StepLimits = field(default_factory=StepLimits)

    def __post_init__(self) -> None:
        if isinstance(self.step_limits, Mapping):  # from gym.make(..., walking={...}) or JSON
            object.__setattr__(self, "step_limits", StepLimits(**self.step_limits))
        positive(self.step_duration, "step_duration")
        if not 0.0 < self.double_support_duration < self.step_duration:
            raise ConfigurationError("double_support_duration must lie in (0, step_duration)")
        for name in ("preview_dt", "preview_horizon", "ik_period", "touchdown_speed"):
            positive(getattr(self, name), name)
        if self.load_transfer and self.load_transfer < 1.0:
            raise ConfigurationError(f"load_transfer must be 0 or >= 1, got {self.load_transfer}")
        if not 0.0 <= self.adapt_until < 1.0:  # the swing target freezes before the touchdown search
            raise ConfigurationError(f"adapt_until must lie in [0, 1), got {self.adapt_until}")
        for name in ("start_delay", "apex_height", "adapt_gain", "load_transfer", "touchdown_search"):
            if not math.isfinite(getattr(self, name)) or getattr(self, name) < 0.0:
                raise ConfigurationError(f"{name} must be >= 0, got {getattr(self, name)}")


class GaitPhase(NamedTuple):
    """The contact schedule at one time.

    Attributes:
        double_support: both feet support the robot.
        stance: the supporting foot (in double support: the one receiving the weight).
        swing: the foot in the air in single support, else None.
        contacts: the supporting contacts of K F = u (DBFC contact names).
        phase: progress through the current step, [0, 1) from its touchdown [-].
    """

    double_support: bool
    stance: Side
    swing: Side | None
    contacts: tuple[str, ...]
    phase: float


class Gait:
    """The contact schedule of walking and its footstep plan (module docstring).

    Args:
        params: :class:`WalkingParameters` (timing, apex height, adaptation, weight transfer).
        velocity: commanded (v_x, v_y, ω_z) in the stance foot's heading frame [m/s, m/s, rad/s].
    """

    def __init__(self, params: WalkingParameters, velocity: tuple[float, float, float] = (0.5, 0.0, 0.0)) -> None:
        self.params = p = params
        self.planner = FootstepPlanner(
            p.step_duration,
            p.double_support_duration,
            p.step_width,
            p.n_steps,
            limits=p.step_limits,
        )
        self.set_velocity(*velocity)
        self.n_steps_taken = {"left": 0, "right": 0}
        self._plan: FootstepPlan | None = None
        self.swing: RetargetableSwing | None = None

    def set_velocity(self, vx: float, vy: float = 0.0, wz: float = 0.0) -> None:
        """Commanded walking velocity; it applies from the next replanning (touchdown)."""
        self.velocity = np.array([vx, vy, wz], dtype=float)
        if not np.all(np.isfinite(self.velocity)):
            raise ConfigurationError(f"velocity must be finite, got {self.velocity}")

    @property
    def plan(self) -> FootstepPlan:
        """The current footstep plan."""
        if self._plan is None:
            raise ConfigurationError("the walker must be reset first")
        return self._plan

    @property
    def double_support(self) -> bool:
        """Both feet support the robot now."""
        return self._double

    def reset(
        self, t: float, feet: dict[Side, Footstep], feet_z: dict[Side, float], first_swing: Side = "left"
    ) -> None:
        """Start from standing at time ``t`` [s] on the measured ``feet`` (sole heights ``feet_z`` [m])."""
        self.feet = feet
        self.feet_z = feet_z
        stance = other_side(first_swing)
        mid = 0.5 * (feet["left"].position + feet["right"].position)
        self._plan = self._new_plan(stance, t + self.params.start_delay, mid)
        self._unadapted_plan = self._plan
        self._adapt_time = -math.inf
        self._double = True
        self._landed = False
        self.swing = None
        self.n_steps_taken = {"left": 0, "right": 0}
        self.last_touchdown = {"left": t, "right": t}
        self.touchdown_heights: list[float] = []

    def _new_plan(self, stance: Side, start: float, zmp_start: np.ndarray | None) -> FootstepPlan:
        vx, vy, wz = self.velocity
        return self.planner.plan(
            self.feet["left"], self.feet["right"], stance, vx, vy, wz, start_time=start, zmp_start=zmp_start
        )

    # --------------------------------------------------------------------------- the schedule
    def phase(self, t: float) -> GaitPhase:
        """The contact schedule now (``t`` only sets the step progress)."""
        plan = self.plan
        progress = ((t - plan.start_time) / plan.step_duration) if t >= plan.start_time else 0.0
        progress = min(max(progress, 0.0), 0.999999)
        if self._double:
            return GaitPhase(True, plan.stance, None, ("left", "right"), progress)
        assert self.swing is not None
        return GaitPhase(False, plan.stance, self.swing.side, (plan.stance,), progress)

    def next_event_time(self) -> float:
        """Lift-off (double support) or planned touchdown (single support) [s]."""
        plan = self.plan
        if self._double:
            return plan.start_time + plan.double_support_duration
        assert self.swing is not None
        return self.swing.touchdown_time

    def event_due(self, t: float) -> bool:
        """Whether a lift-off or touchdown is due at ``t``."""
        return t >= self.next_event_time() - CLOCK_SLACK

    def touchdown_found(self, t: float, foot_contact: Mapping[Side, bool] | None) -> bool:
        """Whether the due touchdown happens at ``t``: the plant reports the swing foot on the ground
        (``foot_contact``; None = trust the schedule) or the search time is over."""
        assert self.swing is not None
        p = self.params
        found = foot_contact is None or p.touchdown_search == 0.0 or bool(foot_contact.get(self.swing.side, True))
        return found or t >= self.swing.touchdown_time + p.touchdown_search

    def next_footstep(self) -> Footstep:
        """The footstep the swing foot goes to (or the next one to lift off goes to)."""
        step = self.plan.steps[0]
        if self.swing is not None:
            return step.moved_to(self.swing.target[:2])
        return step

    @property
    def heading(self) -> float:
        """Yaw of the walking direction: the mean of the placed feet's yaws [rad]."""
        return mean_angle(self.feet["left"].yaw, self.feet["right"].yaw)

    # ------------------------------------------------------------------------------- events
    def lift_off(self, t_event: float, start: np.ndarray, start_yaw: float) -> None:
        """The next footstep's foot leaves the ground at ``t_event`` from sole position ``start`` [m]
        and heading ``start_yaw`` [rad]: its minimum-jerk swing to the footstep begins."""
        step = self.plan.steps[0]
        side = step.side
        trajectory = SwingTrajectory(
            start,
            step.position3(self.feet_z[side]),
            step.time - t_event,
            self.params.apex_height,
            start_yaw,
            step.yaw,
            t_event,
        )
        self.swing = RetargetableSwing(side, trajectory)
        self._double = False

    def touch_down(self, t: float, landed: Footstep, landed_height: float) -> None:
        """The swing foot lands at ``t`` where it was measured (``landed``, sole height [m]); the plan
        is remade from it, starting at the planned touchdown when ``t`` is within 5 ms of it."""
        assert self.swing is not None
        side = self.swing.side
        planned = self.swing.touchdown_time
        t_plan = planned if t <= planned + 0.005 else t
        self.touchdown_heights.append(landed_height)
        old_stance = self.plan.stance
        # The stance foot stays where it was placed (its measured pose drifts a little with the
        # soft contact); the landed foot is taken as measured.
        self.feet = {side: landed, old_stance: self.feet[old_stance]}
        self.n_steps_taken[side] += 1
        self.last_touchdown[side] = t
        self.swing = None
        self._double = True
        self._landed = True
        self._plan = self._new_plan(side, t_plan, self.feet[old_stance].position)
        self._unadapted_plan = self._plan

    def adapt_due(self, t: float) -> bool:
        """Whether :meth:`adapt` would act at ``t``: in single support, before ``adapt_until`` of the
        swing, at most every ``preview_dt``."""
        p = self.params
        swing = self.swing
        if self._double or swing is None or p.adapt_gain <= 0.0:
            return False
        if t - swing.trajectory.start_time > p.adapt_until * swing.trajectory.duration:
            return False
        return t - self._adapt_time >= p.preview_dt - CLOCK_SLACK

    def adapt(self, t: float, capture_point: np.ndarray, planned_capture_point: np.ndarray, omega: float) -> None:
        """Capture-point foot placement while the swing target may still move (when
        :meth:`adapt_due`): the plan made at touchdown, adapted to the capture-point deviation now.

        Args:
            t: now [s].
            capture_point, planned_capture_point: measured and planned ξ (x, y) [m].
            omega: ω = sqrt(g / z_c) of the LIPM [1/s].
        """
        swing = self.swing
        assert swing is not None
        self._adapt_time = t
        time_left = max(swing.touchdown_time - t, 0.0)
        plan = self._unadapted_plan
        shift = self.planner.placement_shift(
            plan, capture_point, planned_capture_point, omega, time_left, self.params.adapt_gain
        )
        target = plan.steps[0].position + shift
        dx, dy = (target - swing.target[:2]).tolist()
        if math.sqrt(dx * dx + dy * dy) > 2e-3:
            swing.retarget(t, target)
            self._plan = plan.shifted(shift)

    def take_adaptations(
        self, t: float, shift: np.ndarray | None, corrections: tuple[np.ndarray, np.ndarray, np.ndarray]
    ) -> None:
        """The adaptations that the compiled stretch (``dbfc_native.WalkerStretch``: :meth:`adapt`'s
        operations) took, the last at ``t`` [s]: the swing's ``corrections`` (starts, deltas, target;
        :meth:`RetargetableSwing.set_corrections`) as they left it, the plan shifted by the last
        retargeting ``shift`` (None: none retargeted)."""
        self._adapt_time = t
        self.swing.set_corrections(*corrections)
        if shift is not None:
            self._plan = self._unadapted_plan.shifted(shift)

    def adaptation_state(self) -> tuple[float, FootstepPlan]:
        """(the last adaptation's time [s], the plan made at touchdown that adaptations shift)."""
        return self._adapt_time, self._unadapted_plan

    # ------------------------------------------------------------------------------ outputs
    def desired_feet(self, t: float) -> tuple[dict[Side, np.ndarray], dict[Side, np.ndarray], dict[Side, float]]:
        """Desired sole positions, velocities (3,) [m, m/s] and yaws [rad] by side at ``t``."""
        feet, velocities, yaws = {}, {}, {}
        for side, step in self.feet.items():
            feet[side] = step.position3(self.feet_z[side])
            velocities[side] = np.zeros(3)
            yaws[side] = step.yaw
        if self.swing is not None:
            s = self.swing.evaluate(t, self.params.touchdown_speed)
            feet[self.swing.side], velocities[self.swing.side], yaws[self.swing.side] = s.position, s.velocity, s.yaw
        return feet, velocities, yaws

    def normal_force_limits(self, t: float, mass: float, gravity: float, f_min: float) -> dict[str, float]:
        """The weight-transfer bounds on F_z in double support [N] (module docstring), for the
        robot's mass m [kg], |g| [m/s²] and the feet's least normal force ``f_min`` [N]."""
        plan, beta = self.plan, self.params.load_transfer
        if not (self._double and beta) or t < plan.start_time:
            return {}
        s = min((t - plan.start_time) / plan.double_support_duration, 1.0)
        limits = {other_side(plan.stance): transfer_bound(1.0 - s, mass, gravity, beta, f_min)}
        if self._landed:
            limits[plan.stance] = transfer_bound(s, mass, gravity, beta, f_min)
        return limits

    def normal_force_limit_rows(
        self, times: np.ndarray, contacts: tuple[str, ...], mass: float, gravity: float, f_min: float
    ) -> np.ndarray:
        """:meth:`normal_force_limits` at ``times`` [s] between two events (the phase fixed), one
        row per time and a column per name in ``contacts``, NaN where a foot has no bound (the
        same numbers, in one pass)."""
        rows = np.empty((len(times), len(contacts)))
        rows.fill(np.nan)
        plan, beta = self.plan, self.params.load_transfer
        if not (self._double and beta):
            return rows
        due = int(np.searchsorted(times, plan.start_time))  # the times ascend: from it on, t >= t_0
        s = np.minimum((times[due:] - plan.start_time) / plan.double_support_duration, 1.0)
        rows[due:, contacts.index(other_side(plan.stance))] = transfer_bound(1.0 - s, mass, gravity, beta, f_min)
        if self._landed:
            rows[due:, contacts.index(plan.stance)] = transfer_bound(s, mass, gravity, beta, f_min)
        return rows


def transfer_bound(
    share: float | np.ndarray, mass: float, gravity: float, beta: float, f_min: float
) -> float | np.ndarray:
    """The weight-transfer bound on a foot's F_z [N]: f_min + β m g ``share`` (module docstring),
    ``share`` going 1 -> 0 on the foot being unloaded and 0 -> 1 on the foot taking the weight."""
    return f_min + beta * mass * gravity * share


def mean_angle(a: float, b: float) -> float:
    """The mean of two angles along the shorter arc between them [rad]."""
    return a + 0.5 * math.remainder(b - a, 2.0 * math.pi)
