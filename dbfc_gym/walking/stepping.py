"""Protective steps (Recover-v0): one recovery step at a time, on the walking stack.

A step is requested with the foot that swings, its target (x, y) on the ground and its duration.
It then runs through four phases, each a piece of the walker's machinery:

- ``shifting``: both feet support; the swing foot's normal force is bounded by the gait's
  weight-transfer ramp, f_min + β m g (1 - s) over ``shift_duration`` (:func:`transfer_bound`),
  so the desired contact wrenches and the torques change continuously up to lift-off; with
  ``shift_from_load`` the ramp starts at the foot's measured load F₀ instead, f_min + (F₀ - f_min)(1 - s);
- ``swinging``: single support (K F = u on the stance foot alone); the swing foot follows a
  minimum-jerk trajectory from its measured pose to the target (:class:`SwingTrajectory`, apex
  ``apex_height``) through eq (35) with the task-space PD of :func:`swing_foot_acceleration`;
  after the planned touchdown it keeps descending until the plant reports ground contact (or
  ``touchdown_search`` runs out);
- ``settling``: both feet support again; the landed foot's normal force bound ramps up,
  f_min + β m g s over ``settle_duration``;
- ``standing``: double support, no bound: the balance law of the task resumes.

Targets are clamped to the reachable region around the stance foot (an ellipse of ``max_reach``
forward and backward, ``max_width`` sideways, and never closer than ``min_width`` sideways); a
target past the stance foot, on its far side, is a crossover step: at most ``crossover`` past its
centre line, and at least ``cross_offset`` in front of it (behind it for a target behind) so the
feet pass each other; during the first ``retarget_until`` of the swing the target may move
(:meth:`RecoveryStepper.retarget`, capture-point placement), blended in by minimum-jerk profiles.
The joint feedback of eq (25) holds the posture of the last touchdown (the standing keyframe
before the first step) and is pure damping while a foot swings, so it never pulls the swing leg
back to where it was; both switches happen where its reference equals the measured posture, so
the torques stay continuous. Nothing here touches MuJoCo.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum

import numpy as np

from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.model.robot import RobotModel
from dbfc_gym.spatial import yaw_of, yaw_rotation
from dbfc_gym.validation import positive
from dbfc_gym.walking.footsteps import Side, lateral_sign, other_side
from dbfc_gym.walking.gait import transfer_bound
from dbfc_gym.walking.preview import CLOCK_SLACK
from dbfc_gym.walking.swing import RetargetableSwing, SwingTrajectory, swing_foot_acceleration

REFERENCE_COM_HEIGHT = 0.92
"""Standing COM height above the soles [m] that the default reach belongs to (the humanoid's)."""
REFERENCE_STANCE_WIDTH = 0.18
"""Lateral distance between the humanoid's feet standing [m]; ``max_width`` reaches 0.27 m beyond."""


class StepPhase(str, Enum):
    """Where a recovery step is."""

    STANDING = "standing"
    SHIFTING = "shifting"
    SWINGING = "swinging"
    SETTLING = "settling"


@dataclass(frozen=True)
class StepParameters:
    """Timing, reach and gains of recovery steps (see the module docstring).

    Attributes:
        shift_duration, settle_duration: weight transfer before lift-off / after touchdown [s].
        min_duration, max_duration: the range of a step's swing time [s].
        apex_height: swing apex above the higher end point [m].
        max_reach: largest forward or backward distance of the target from the stance foot [m].
        max_width: largest lateral distance of the target from the stance foot [m]; between the
            two the reachable region is the ellipse (x / max_reach)² + (y / max_width)² <= 1.
        min_width: least lateral distance of the target from the stance foot, heading frame [m].
        crossover: how far past the stance foot's centre line, on its far side, a crossover step
            may land [m] (0: the feet never cross).
        cross_offset: least forward or backward distance of a crossover step from the stance foot
            [m] (the feet pass each other).
        retarget_until: fraction of the swing after which the target is frozen [-] (a late
            retarget would need a large foot acceleration over the little time left).
        swing_kp, swing_kd, swing_rot_kp, swing_rot_kd: the swing PD of eq (35) [1/s², 1/s].
        load_transfer: β of the weight-transfer bound [-].
        shift_from_load: ramp the swing foot's bound before lift-off from its load at the trigger
            (given to :meth:`RecoveryStepper.request`) instead of from f_min + β m g. From β m g the
            bound binds only in the shift's last steps and forces the load off in a few of them
            (the foot bounces, the torques swing at ~70 Hz); from the load it binds at once.
        touchdown_search, touchdown_speed: how long [s] and how fast [m/s] the swing foot keeps
            descending after the planned touchdown while the plant reports no contact.
    """

    shift_duration: float = 0.03
    settle_duration: float = 0.05
    min_duration: float = 0.15
    max_duration: float = 0.6
    apex_height: float = 0.05
    max_reach: float = 0.55
    max_width: float = 0.45
    min_width: float = 0.12
    crossover: float = 0.2
    cross_offset: float = 0.22
    retarget_until: float = 0.8
    swing_kp: float = 200.0
    swing_kd: float = 30.0
    swing_rot_kp: float = 400.0
    swing_rot_kd: float = 40.0
    load_transfer: float = 1.5
    shift_from_load: bool = False
    touchdown_search: float = 0.1
    touchdown_speed: float = 0.3

    def __post_init__(self) -> None:
        for name in ("shift_duration", "settle_duration", "min_duration", "max_duration", "max_reach", "max_width"):
            positive(getattr(self, name), name)
        if self.min_duration > self.max_duration:
            raise ConfigurationError("min_duration must not exceed max_duration")
        if not 0.0 <= self.min_width < min(self.max_reach, self.max_width):
            raise ConfigurationError("min_width must lie in [0, min(max_reach, max_width))")
        if not 0.0 <= self.crossover < self.max_width or not 0.0 <= self.cross_offset <= self.max_reach:
            raise ConfigurationError("crossover must lie in [0, max_width), cross_offset in [0, max_reach]")
        if not 0.0 <= self.retarget_until <= 1.0:
            raise ConfigurationError("retarget_until must lie in [0, 1]")

    @classmethod
    def for_robot(cls, robot: RobotModel, com_height: float, stance_width: float, **overrides: float) -> StepParameters:
        """The defaults (the bundled humanoid's) scaled to ``robot``: the forward reach and the apex
        with its standing COM height above the soles ``com_height`` [m] (about its leg length); the
        lateral reach as its standing distance between the feet ``stance_width`` [m] plus the
        humanoid's reach beyond its own stance, scaled the same way; the least width a sole width
        plus a 2 cm gap; the crossover with the leg, its offset a sole length less 2 cm. Then
        ``overrides``."""
        k = positive(com_height, "com_height") / REFERENCE_COM_HEIGHT
        width = max(foot.width for foot in robot.spec.feet.values())
        length = max(foot.length for foot in robot.spec.feet.values())
        base = cls()
        scaled = {
            "max_reach": base.max_reach * k,
            "max_width": positive(stance_width, "stance_width") + (base.max_width - REFERENCE_STANCE_WIDTH) * k,
            "apex_height": base.apex_height * k,
            "min_width": width + 0.02,
            "crossover": base.crossover * k,
            "cross_offset": length - 0.02,
        }
        return cls(**{**scaled, **overrides})


class RecoveryStepper:
    """One recovery step at a time on ``robot``'s feet (see the module docstring).

    Usage, once per physics step::

        stepper.request(t, robot, "left", target_xy, duration, load)  # when a step is wanted (ignored if busy)
        fields = stepper.command_fields(t, robot)          # contacts, swing P̈_des, F_z bounds
        ... simulate ...
        stepper.advance(t + dt, robot, foot_contact)       # lift-off, touchdown, phase changes

    Args:
        robot: the controller's model (its feet from the robot description).
        params: :class:`StepParameters`.
        f_min: the feet's least normal force, where the weight-transfer bounds end [N].
    """

    def __init__(self, robot: RobotModel, params: StepParameters | None = None, f_min: float = 10.0) -> None:
        self.params = StepParameters() if params is None else params
        self.f_min = float(f_min)
        self._frames = {side: robot.frame_id(foot.site) for side, foot in robot.spec.feet.items()}
        self._mass, self._gravity = robot.mass, robot.gravity_magnitude
        self.reset(0.0)

    def reset(self, t: float) -> None:
        """Both feet on the ground, no step in progress, none taken."""
        self.phase = StepPhase.STANDING
        self._since = t
        self.side: Side | None = None
        self.target: np.ndarray | None = None
        self._duration = 0.0
        self._shift_load = 0.0
        self._swing: RetargetableSwing | None = None
        self.steps_taken = 0
        self.posture: np.ndarray | None = None
        """q_des of eq (25) since the last touchdown (None: the controller's default posture)."""
        self.landing_errors: list[float] = []
        """Horizontal distance of each touchdown from its (clamped) target [m]."""

    @property
    def busy(self) -> bool:
        """A step is in progress (requests are ignored)."""
        return self.phase is not StepPhase.STANDING

    def reachable(self, robot: RobotModel, side: Side, target_xy: np.ndarray) -> np.ndarray:
        """``target_xy`` [m] clamped to the region the ``side`` foot can reach around the other."""
        stance = other_side(side)
        frame = self._frames[stance]
        origin = robot.frame_position(frame)[:2]
        R = yaw_rotation(yaw_of(robot.frame_rotation(frame)))[:2, :2]
        local = R.T @ (np.asarray(target_xy, dtype=float) - origin)
        p, sign = self.params, lateral_sign(side)
        if p.crossover > 0.0 and sign * local[1] < -p.min_width:
            # Past the stance foot: a crossover, as far across as allowed, in front of the stance
            # foot (behind it for a target more than half the offset behind), inside the same
            # ellipse. In front caught more sideways pushes than behind (35 vs 29 of 64 on a grid).
            local[1] = -sign * min(-sign * local[1], p.crossover)
            reach = p.max_reach * math.sqrt(1.0 - (local[1] / p.max_width) ** 2)
            front = local[0] > -0.5 * p.cross_offset
            local[0] = math.copysign(min(max(abs(local[0]), p.cross_offset), reach), 1.0 if front else -1.0)
            return origin + R @ local
        # Sideways first (never across the stance foot), then into the ellipse along the same ray,
        # then the lateral floor again with the forward reach that is left at that width.
        local[1] = sign * max(sign * local[1], p.min_width)
        size = float(np.hypot(local[0] / p.max_reach, local[1] / p.max_width))
        if size > 1.0:
            local /= size
            if sign * local[1] < p.min_width:
                local[1] = sign * p.min_width
                local[0] = math.copysign(p.max_reach * math.sqrt(1.0 - (p.min_width / p.max_width) ** 2), local[0])
        return origin + R @ local

    def request(
        self,
        t: float,
        robot: RobotModel,
        side: Side,
        target_xy: np.ndarray,
        duration: float,
        load: float | None = None,
    ) -> bool:
        """Start a step of the ``side`` foot to ``target_xy`` (world x, y [m]) lasting ``duration``
        [s] (clamped to the allowed range); ``load``: that foot's measured normal force now [N], the
        start of its weight transfer, required with ``shift_from_load``. False if one is already in
        progress."""
        if self.busy:
            return False
        target_xy = np.asarray(target_xy, dtype=float)
        if target_xy.shape != (2,) or not np.all(np.isfinite(target_xy)) or not math.isfinite(duration):
            raise InvalidCommandError(f"step target must be a finite (x, y) and duration finite, got {target_xy}")
        p = self.params
        if load is not None and not math.isfinite(load):
            raise InvalidCommandError(f"the swing foot's load must be finite, got {load}")
        if p.shift_from_load and load is None:
            raise InvalidCommandError("shift_from_load needs the swing foot's measured load")
        self._shift_load = self.f_min if load is None else max(float(load), self.f_min)
        self.side = side
        self.target = self.reachable(robot, side, target_xy)
        self._duration = min(max(float(duration), p.min_duration), p.max_duration)
        self.phase, self._since = StepPhase.SHIFTING, t
        return True

    # ----------------------------------------------------------------------------------- advance
    def advance(self, t: float, robot: RobotModel, foot_contact: Mapping[Side, bool] | None = None) -> None:
        """Move to the phase due at ``t`` [s]: lift-off, touchdown (when the plant reports the swing
        foot on the ground, ``foot_contact``; None = on schedule), end of the weight transfer."""
        p = self.params
        if self.phase is StepPhase.SHIFTING and t >= self._since + p.shift_duration - CLOCK_SLACK:
            self._lift_off(t, robot)
        elif self.phase is StepPhase.SWINGING and t >= self._swing.touchdown_time - CLOCK_SLACK:
            found = foot_contact is None or bool(foot_contact.get(self.side, True))
            if found or t >= self._swing.touchdown_time + p.touchdown_search:
                landed = robot.frame_position(self._frames[self.side])[:2]
                self.landing_errors.append(float(np.linalg.norm(landed - self.target)))
                self.steps_taken += 1
                self.posture = robot.joint_positions.copy()
                self.phase, self._since = StepPhase.SETTLING, t
        elif self.phase is StepPhase.SETTLING and t >= self._since + p.settle_duration - CLOCK_SLACK:
            self.phase, self._since = StepPhase.STANDING, t
            self._swing = None

    def retarget(self, t: float, robot: RobotModel, target_xy: np.ndarray) -> None:
        """Move the current step's target to ``target_xy`` [m] (clamped to the reach); only before
        lift-off or during the swing."""
        if self.phase not in (StepPhase.SHIFTING, StepPhase.SWINGING):
            return
        swing = self._swing
        if swing is not None and t > swing.trajectory.start_time + self.params.retarget_until * self._duration:
            return
        target = self.reachable(robot, self.side, target_xy)
        if self._swing is not None:
            self._swing.retarget(t, target)
        self.target = target

    def _lift_off(self, t: float, robot: RobotModel) -> None:
        frame = self._frames[self.side]
        start = robot.frame_position(frame).copy()
        ground = robot.frame_position(self._frames[other_side(self.side)])[2]
        start_yaw = yaw_of(robot.frame_rotation(frame))
        end = np.array([*self.target, ground])
        trajectory = SwingTrajectory(start, end, self._duration, self.params.apex_height, start_yaw, start_yaw, t)
        self._swing = RetargetableSwing(self.side, trajectory)
        self.phase, self._since = StepPhase.SWINGING, t

    # ----------------------------------------------------------------------------------- command
    def command_fields(self, t: float, robot: RobotModel) -> dict:
        """The contact part of the DBFC command now: ``contacts``, ``swing_accelerations`` (eq 35)
        and ``normal_force_limits`` (weight transfer), as :class:`~dbfc_gym.dbfc.command.Command`
        keyword arguments."""
        p = self.params
        posture = {} if self.posture is None else {"joint_targets": self.posture}
        if self.phase is StepPhase.STANDING:
            return posture
        if self.phase is StepPhase.SWINGING:
            frame = self._frames[self.side]
            acceleration = swing_foot_acceleration(
                self._swing.evaluate(t, p.touchdown_speed), robot, frame, p.swing_kp, p.swing_kd, p.swing_rot_kp,
                p.swing_rot_kd,
            )  # fmt: skip
            return {
                "contacts": (other_side(self.side),),
                "swing_accelerations": {self.side: acceleration},
                "joint_targets": robot.joint_positions.copy(),  # damping only (module docstring)
            }
        s = self.transfer_progress(t)
        if self.phase is StepPhase.SHIFTING and p.shift_from_load:
            bound = self.f_min + (self._shift_load - self.f_min) * (1.0 - s)
        else:
            share = 1.0 - s if self.phase is StepPhase.SHIFTING else s
            bound = transfer_bound(share, self._mass, self._gravity, p.load_transfer, self.f_min)
        return {"normal_force_limits": {self.side: bound}, **posture}

    def transfer_progress(self, t: float) -> float:
        """Progress s ∈ [0, 1] through the weight transfer now (shifting or settling), else 1 [-]."""
        if self.phase not in (StepPhase.SHIFTING, StepPhase.SETTLING):
            return 1.0
        duration = self.params.shift_duration if self.phase is StepPhase.SHIFTING else self.params.settle_duration
        return min(max((t - self._since) / duration, 0.0), 1.0)

    def time_to_touchdown(self, t: float) -> float | None:
        """Time [s] from ``t`` to the planned touchdown of the step in progress (the rest of the
        weight transfer plus the swing before lift-off; 0 while searching for the ground), None when
        standing or settling."""
        if self.phase is StepPhase.SHIFTING:
            return max(self._since + self.params.shift_duration - t, 0.0) + self._duration
        if self.phase is StepPhase.SWINGING:
            return max(self._swing.touchdown_time - t, 0.0)
        return None

    def stance(self) -> Side | None:
        """The only supporting foot while swinging, else None (both feet support)."""
        return other_side(self.side) if self.phase is StepPhase.SWINGING else None

    def swing_target(self) -> np.ndarray | None:
        """The current step's target (x, y) [m], None when standing."""
        return None if self.target is None or not self.busy else self.target.copy()
