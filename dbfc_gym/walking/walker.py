"""The scripted walking controller of section V-E: preview control + DBFC-VMC trajectory tracking.

Per physics step the controller turns the commanded walking velocity into a DBFC
:class:`~dbfc_gym.dbfc.command.Command`:

- footsteps (:mod:`dbfc_gym.walking.footsteps`): ``n_steps`` (3) ahead of the stance foot, replanned just
  after each touchdown from the measured feet, with capture-point foot placement (the next
  footstep moves by the deviation of the measured capture point ξ = C + Ċ/ω from the planned one);
- preview control (:mod:`dbfc_gym.walking.preview`), the Φ of eq (33): the COM trajectory C(t), Ċ(t), C̈(t)
  that keeps the cart-table ZMP on the footstep plan's ZMP reference. It is re-initialised from
  the measured COM state at every touchdown (Φ maps the current C, Ċ and feet to the trajectory);
  between preview samples (``preview_dt``) C(t) follows the sample's constant jerk exactly;
- COM tracking, eq (34): C̈_des = C̈(t) + K_p (C(t) - C) + K_d (Ċ(t) - Ċ), C_z(t) held at the
  initial COM height; L̇_des = -K L (section VI);
- contact phases: double support (both feet in K F = u and J) while the ZMP reference moves to the
  new stance foot; single support with the stance foot as the only contact; touchdown and lift-off
  at the planned times. Weight transfer: in double support the normal force of the unloading foot
  is bounded by f_min + β m g (1 - s) and that of the foot that just landed by f_min + β m g s
  (s: progress through the double support, β = ``load_transfer``), so the desired contact
  wrenches, and the torques, change continuously across touchdown and lift-off up to f_min;
- swing foot (:mod:`dbfc_gym.walking.swing`): minimum-jerk from its measured take-off pose to the
  footstep, 5 cm apex; its acceleration P̈(t) enters eq (35), with task-space PD feedback on the
  sole's position and orientation (kept flat, yaw interpolated) on top. A capture-point correction
  during the swing is blended in with a minimum-jerk profile, so P, Ṗ and P̈ stay continuous;
- joint targets (:mod:`dbfc_gym.walking.ik`): whole-body IK on C(t), both feet and an upright torso gives
  q_des and q̇_des for the low-gain joint PD (25), recomputed every ``ik_period`` and extrapolated
  with q̇_des in between.

Nothing here touches MuJoCo: the controller reads the controller's :class:`RobotModel` (updated by
the caller) and, optionally, which feet the plant reports in contact.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from dbfc_gym.dbfc.command import Command, TaskWrench
from dbfc_gym.laws.feedback import angular_momentum_damping, torso_posture_pd
from dbfc_gym.errors import ConfigurationError
from dbfc_gym.walking.footsteps import Footstep, FootstepPlan, FootstepPlanner, Side, StepLimits, other_side
from dbfc_gym.walking.ik import IKTargets, WholeBodyIK, yaw_rotation
from dbfc_gym.walking.preview import GRAVITY, PreviewController
from dbfc_gym.model.robot import RobotModel
from dbfc_gym.walking.swing import SwingTrajectory, minimum_jerk
from dbfc_gym.validation import positive

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_EPS = 1e-6
"""Slack on event times [s]: the simulation clock accumulates 2 ms steps in floating point."""
SOLE_FRAMES: dict[Side, str] = {"left": "l_sole", "right": "r_sole"}
"""The bundled humanoid's sole sites, named like the DBFC controller's contacts."""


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
        ik_period: IK update period [s].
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


class WalkingReference(NamedTuple):
    """The desired motion at one time (what eq (34)-(35) and the IK track).

    Attributes:
        com, com_velocity, com_acceleration: C(t), Ċ(t), C̈(t) [m, m/s, m/s²].
        zmp: the preview model's ZMP (x, y) [m]; zmp_reference: the plan's p_ref(t) [m].
        feet: desired sole positions (3,) by side [m]; foot_velocities (3,) [m/s].
        foot_yaws: desired foot headings [rad].
    """

    com: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    zmp: np.ndarray
    zmp_reference: np.ndarray
    feet: dict[Side, np.ndarray]
    foot_velocities: dict[Side, np.ndarray]
    foot_yaws: dict[Side, float]


class _Swing:
    """A minimum-jerk swing plus horizontal retargeting corrections, each blended in over
    [t_i, touchdown] by the minimum-jerk profile (continuous P, Ṗ, P̈)."""

    def __init__(self, side: Side, trajectory: SwingTrajectory) -> None:
        self.side = side
        self.trajectory = trajectory
        self.corrections: list[tuple[float, np.ndarray]] = []
        self.target = trajectory.end.copy()

    @property
    def touchdown_time(self) -> float:
        return self.trajectory.end_time

    def retarget(self, t: float, target_xy: np.ndarray) -> None:
        delta = np.asarray(target_xy, dtype=float) - self.target[:2]
        if self.touchdown_time - t > 1e-3 and np.any(delta):
            self.corrections.append((t, delta))
            self.target[:2] += delta

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float]:
        s = self.trajectory.evaluate(t)
        pos, vel, acc = s.position.copy(), s.velocity.copy(), s.acceleration.copy()
        for t0, delta in self.corrections:
            T = self.touchdown_time - t0
            tau = (t - t0) / T
            if tau <= 0.0:
                continue
            h, dh, ddh = minimum_jerk(tau)
            inside = float(tau < 1.0)
            pos[:2] += delta * h
            vel[:2] += delta * dh * inside / T
            acc[:2] += delta * ddh * inside / (T * T)
        return pos, vel, acc, s.yaw, s.yaw_rate, s.yaw_acceleration


class WalkingController:
    """Preview-control walking executed by DBFC-VMC (see the module docstring).

    Usage, once per physics step (the DBFC layer's ``update`` first)::

        walker.reset(t, robot)                        # from standing
        command = walker.command(t, robot)            # the nominal DBFC command at time t
        ... simulate one step to t + dt ...
        walker.advance(t + dt, robot, foot_contact)   # preview, lift-off / touchdown, replanning

    ``advance`` reads ``robot`` only when :meth:`event_due` (a lift-off or touchdown), so the caller
    may refresh the model just then.

    Args:
        robot: the controller's model (shared with the DBFC layer; the IK keeps its own data).
        params: :class:`WalkingParameters`.
        velocity: commanded (v_x, v_y, ω_z) in the stance foot's heading frame [m/s, m/s, rad/s].
        f_min: the feet's least normal force (:attr:`ContactSurface.f_min`), where the
            weight-transfer bounds end [N].
    """

    def __init__(
        self,
        robot: RobotModel,
        params: WalkingParameters | None = None,
        velocity: tuple[float, float, float] = (0.5, 0.0, 0.0),
        f_min: float = 10.0,
    ) -> None:
        self.robot = robot
        self.f_min = float(f_min)
        self.params = p = WalkingParameters() if params is None else params
        self.planner = FootstepPlanner(
            p.step_duration,
            p.double_support_duration,
            p.step_width,
            p.n_steps,
            limits=p.step_limits,
        )
        self.ik = WholeBodyIK(robot)
        stand = robot.keyframes["stand"]
        model_data = robot.model.createData()
        q_stand = self.ik.nominal
        pin.centerOfMass(robot.model, model_data, q_stand)
        self.com_height = float(model_data.com[0][2])
        """z_c of the preview model: the standing COM height above the soles [m]."""
        self.preview = PreviewController(self.com_height, p.preview_dt, p.preview_horizon, 1.0, p.preview_r)
        self.omega = float(np.sqrt(GRAVITY / self.com_height))
        self._frames = {side: robot.frame_id(name) for side, name in SOLE_FRAMES.items()}
        self._torso = robot.frame_id("torso")
        self._q_nominal = stand[7:].copy()
        self.set_velocity(*velocity)
        self.com_kp = np.asarray(p.com_kp, dtype=float)
        self.com_kd = np.asarray(p.com_kd, dtype=float)
        self.n_steps_taken = {"left": 0, "right": 0}
        self._plan: FootstepPlan | None = None

    # ------------------------------------------------------------------------------ command input
    def set_velocity(self, vx: float, vy: float = 0.0, wz: float = 0.0) -> None:
        """Commanded walking velocity; it applies from the next replanning (touchdown)."""
        self.velocity = np.array([vx, vy, wz], dtype=float)
        if not np.all(np.isfinite(self.velocity)):
            raise ConfigurationError(f"velocity must be finite, got {self.velocity}")

    # ------------------------------------------------------------------------------------ state
    @property
    def plan(self) -> FootstepPlan:
        """The current footstep plan."""
        if self._plan is None:
            raise ConfigurationError("WalkingController.reset() must be called first")
        return self._plan

    def reset(self, t: float, robot: RobotModel | None = None, first_swing: Side = "left") -> None:
        """Start from standing at time ``t`` [s] with the feet where ``robot`` has them."""
        robot = self.robot if robot is None else robot
        p = self.params
        feet = self._measured_feet(robot, t)
        self._z = float(robot.com[2])
        self._feet = feet
        self._feet_z = {side: float(robot.frame_position(self._frames[side])[2]) for side in feet}
        stance = other_side(first_swing)
        mid = 0.5 * (feet["left"].position + feet["right"].position)
        self._plan = self._new_plan(stance, t + p.start_delay, mid)
        self._unadapted_plan = self._plan
        self._adapt_time = -math.inf
        self._double = True
        self._landed = False
        self._swing: _Swing | None = None
        self.preview.reset(robot.com[:2], np.zeros(2))
        self._segment_start(t)
        self._ik_time = -math.inf
        self._ik_q: np.ndarray | None = None
        self._ik_solution = None
        self.n_steps_taken = {"left": 0, "right": 0}
        self.last_touchdown = {"left": t, "right": t}
        self.touchdown_heights: list[float] = []

    def _new_plan(self, stance: Side, start: float, zmp_start: np.ndarray | None) -> FootstepPlan:
        vx, vy, wz = self.velocity
        return self.planner.plan(
            self._feet["left"], self._feet["right"], stance, vx, vy, wz, start_time=start, zmp_start=zmp_start
        )

    def _measured_feet(self, robot: RobotModel, t: float) -> dict[Side, Footstep]:
        feet = {}
        for side, frame in self._frames.items():
            pos = robot.frame_position(frame)
            R = robot.frame_rotation(frame)
            feet[side] = Footstep(float(pos[0]), float(pos[1]), math.atan2(R[1, 0], R[0, 0]), side, t)
        return feet

    # --------------------------------------------------------------------------- the schedule
    def phase(self, t: float) -> GaitPhase:
        """The contact schedule now (``t`` only sets the step progress)."""
        plan = self.plan
        progress = ((t - plan.start_time) / plan.step_duration) if t >= plan.start_time else 0.0
        progress = min(max(progress, 0.0), 0.999999)
        if self._double:
            return GaitPhase(True, plan.stance, None, ("left", "right"), progress)
        assert self._swing is not None
        return GaitPhase(False, plan.stance, self._swing.side, (plan.stance,), progress)

    def next_event_time(self) -> float:
        """Lift-off (double support) or planned touchdown (single support) [s]."""
        plan = self.plan
        if self._double:
            return plan.start_time + plan.double_support_duration
        assert self._swing is not None
        return self._swing.touchdown_time

    def event_due(self, t: float) -> bool:
        """Whether :meth:`advance` to ``t`` will lift a foot off or put it down (reads the robot)."""
        return t >= self.next_event_time() - _EPS

    def next_footstep(self) -> Footstep:
        """The footstep the swing foot goes to (or the next one to lift off goes to)."""
        step = self.plan.steps[0]
        if self._swing is not None:
            return step.moved_to(self._swing.target[:2])
        return step

    # ---------------------------------------------------------------------------------- advance
    def advance(
        self, t: float, robot: RobotModel | None = None, foot_contact: Mapping[Side, bool] | None = None
    ) -> None:
        """Advance to time ``t`` [s]: preview samples, lift-off, touchdown (replanning).

        Args:
            t: the new time.
            robot: the model at (about) time t; read only at events.
            foot_contact: the plant's contact flags per foot, to delay a touchdown until the swing
                foot has found the ground (``touchdown_search``); None = trust the schedule.
        """
        robot = self.robot if robot is None else robot
        p = self.params
        while self.event_due(t):
            if self._double:
                self._lift_off(self.next_event_time(), robot)
                continue
            assert self._swing is not None
            planned = self._swing.touchdown_time
            found = foot_contact is None or p.touchdown_search == 0.0 or bool(foot_contact.get(self._swing.side, True))
            if not found and t < planned + p.touchdown_search:
                break
            self._touch_down(planned if t <= planned + 0.005 else t, t, robot)
        if not self._double and self._swing is not None and p.adapt_gain > 0.0:
            self._adapt_swing(t, robot)
        self._advance_preview(t)

    def _lift_off(self, t_event: float, robot: RobotModel) -> None:
        plan = self.plan
        step = plan.steps[0]
        side = step.side
        start = robot.frame_position(self._frames[side]).copy()
        R = robot.frame_rotation(self._frames[side])
        trajectory = SwingTrajectory(
            start,
            step.position3(self._feet_z[side]),
            step.time - t_event,
            self.params.apex_height,
            math.atan2(R[1, 0], R[0, 0]),
            step.yaw,
            t_event,
        )
        self._swing = _Swing(side, trajectory)
        self._double = False

    def _touch_down(self, t_plan: float, t: float, robot: RobotModel) -> None:
        assert self._swing is not None
        side = self._swing.side
        feet = self._measured_feet(robot, t)
        landed = feet[side]
        self.touchdown_heights.append(float(robot.frame_position(self._frames[side])[2]))
        old_stance = self.plan.stance
        # The stance foot stays where it was placed (its measured pose drifts a little with the
        # soft contact); the landed foot is taken as measured.
        self._feet = {side: landed, old_stance: self._feet[old_stance]}
        self.n_steps_taken[side] += 1
        self.last_touchdown[side] = t
        self._swing = None
        self._double = True
        self._landed = True
        self._plan = self._new_plan(side, t_plan, self._feet[old_stance].position)
        self._unadapted_plan = self._plan
        if self.params.reset_preview:
            _, _, acc = self.reference_com(t)
            self.preview.reset(robot.com[:2], robot.com_velocity[:2], acc[:2], self._seg_u)
            self._segment_start(t)

    def _adapt_swing(self, t: float, robot: RobotModel) -> None:
        """Capture-point foot placement while the swing target may still move (every preview
        sample): the plan made at touchdown, adapted to the capture-point deviation now."""
        p = self.params
        assert self._swing is not None
        swing = self._swing
        if t - swing.trajectory.start_time > p.adapt_until * swing.trajectory.duration:
            return
        if t - self._adapt_time < self.preview.dt - _EPS:
            return
        self._adapt_time = t
        com, vel, _ = self.reference_com(t)
        xi_plan = com[:2] + vel[:2] / self.omega
        xi = robot.com[:2] + robot.com_velocity[:2] / self.omega
        time_left = max(swing.touchdown_time - t, 0.0)
        adapted = self.planner.adapt(self._unadapted_plan, xi, xi_plan, self.omega, time_left, p.adapt_gain)
        target = adapted.steps[0].position
        if np.linalg.norm(target - swing.target[:2]) > 2e-3:
            swing.retarget(t, target)
            self._plan = adapted

    # -------------------------------------------------------------------------- preview segment
    def _segment_start(self, t: float) -> None:
        """Preview sample k at time t: the state X_k and its jerk u_k (the preview steps once)."""
        st = self.preview.state
        self._seg_t = t
        self._seg_X = np.stack([st.position, st.velocity, st.acceleration])
        ref = self.plan.zmp_reference(t, self.preview.n_preview + 1, self.preview.dt)
        self._seg_u = self.preview.step(ref).jerk

    def _advance_preview(self, t: float) -> None:
        dt = self.preview.dt
        while t >= self._seg_t + dt - _EPS:
            self._segment_start(self._seg_t + dt)

    def reference_com(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """C(t), Ċ(t), C̈(t) (3,) each: the preview's cart-table state inside the current sample
        (constant jerk), the height held at the initial COM height."""
        tau = min(max(t - self._seg_t, 0.0), self.preview.dt)
        x, v, a = self._seg_X
        u = self._seg_u
        pos = x + v * tau + 0.5 * a * tau * tau + u * tau**3 / 6.0
        vel = v + a * tau + 0.5 * u * tau * tau
        acc = a + u * tau
        return np.array([*pos, self._z]), np.array([*vel, 0.0]), np.array([*acc, 0.0])

    # ------------------------------------------------------------------------------ reference
    def reference(self, t: float) -> WalkingReference:
        """The desired COM and feet at time ``t`` (between two calls of :meth:`advance`)."""
        com, vel, acc = self.reference_com(t)
        zmp = com[:2] - acc[:2] * self.com_height / GRAVITY
        feet, velocities, yaws = {}, {}, {}
        for side, step in self._feet.items():
            feet[side] = step.position3(self._feet_z[side])
            velocities[side] = np.zeros(3)
            yaws[side] = step.yaw
        if self._swing is not None:
            pos, v, _, yaw, _, _ = self._swing.evaluate(t)
            side = self._swing.side
            if t > self._swing.touchdown_time:  # searching for the ground
                pos[2] -= self.params.touchdown_speed * (t - self._swing.touchdown_time)
                v = np.array([0.0, 0.0, -self.params.touchdown_speed])
            feet[side], velocities[side], yaws[side] = pos, v, yaw
        return WalkingReference(com, vel, acc, zmp, self.plan.zmp_at(t), feet, velocities, yaws)

    def command(
        self,
        t: float,
        robot: RobotModel | None = None,
        com_acceleration: np.ndarray | None = None,
        angular_momentum_rate: np.ndarray | None = None,
    ) -> Command:
        """The nominal DBFC command at time ``t`` for the model state in ``robot``.

        ``com_acceleration`` / ``angular_momentum_rate`` replace eq (34) / L̇_des = -K L (an
        agent's command); the contact schedule, swing feet and joint targets stay scripted.
        """
        robot = self.robot if robot is None else robot
        if com_acceleration is None or angular_momentum_rate is None:
            nominal_acc, nominal_rate = self.centroidal_command(t, robot)
            com_acceleration = nominal_acc if com_acceleration is None else com_acceleration
            angular_momentum_rate = nominal_rate if angular_momentum_rate is None else angular_momentum_rate
        phase = self.phase(t)
        swing = {}
        if self._swing is not None:
            swing[self._swing.side] = self._swing_acceleration(t, robot)
        q_des, qd_des = self.joint_targets(t)
        tasks = ()
        if self.params.torso_kp or self.params.torso_kd:
            tasks = (TaskWrench("torso", torque=self.torso_torque(robot)),)
        return Command(
            com_acceleration,
            angular_momentum_rate,
            tasks=tasks,
            contacts=phase.contacts,
            swing_accelerations=swing,
            joint_targets=q_des,
            joint_velocity_targets=qd_des,
            normal_force_limits=self.normal_force_limits(t, robot),
        )

    def normal_force_limits(self, t: float, robot: RobotModel | None = None) -> dict[str, float]:
        """The weight-transfer bounds on F_z in double support [N] (module docstring)."""
        robot = self.robot if robot is None else robot
        plan, beta = self.plan, self.params.load_transfer
        if not (self._double and beta) or t < plan.start_time:
            return {}
        s = min((t - plan.start_time) / plan.double_support_duration, 1.0)
        weight = beta * robot.mass * GRAVITY
        f_min = self.f_min
        limits = {other_side(plan.stance): f_min + weight * (1.0 - s)}
        if self._landed:
            limits[plan.stance] = f_min + weight * s
        return limits

    def centroidal_command(self, t: float, robot: RobotModel | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(C̈_des of eq (34), L̇_des = -K L) at time ``t`` for the model state in ``robot``."""
        robot = self.robot if robot is None else robot
        com, vel, acc = self.reference_com(t)
        com_acceleration = acc + self.com_kp * (com - robot.com) + self.com_kd * (vel - robot.com_velocity)
        return com_acceleration, angular_momentum_damping(robot.angular_momentum, self.params.angular_gain)

    @property
    def heading(self) -> float:
        """Yaw of the walking direction: the mean of the placed feet's yaws [rad]."""
        return _mean_angle(self._feet["left"].yaw, self._feet["right"].yaw)

    def torso_torque(self, robot: RobotModel | None = None) -> np.ndarray:
        """M_torso of eq (26): the torso upright, its yaw the :attr:`heading` [N·m]."""
        robot = self.robot if robot is None else robot
        omega = pin.getFrameVelocity(robot.model, robot.data, self._torso, _LWA).angular
        R = robot.frame_rotation(self._torso)
        return torso_posture_pd(R, omega, yaw_rotation(self.heading), self.params.torso_kp, self.params.torso_kd)

    def _swing_acceleration(self, t: float, robot: RobotModel) -> np.ndarray:
        """P̈_des of eq (35): the trajectory's acceleration plus PD on the sole pose (6,)."""
        p = self.params
        assert self._swing is not None
        pos, vel, acc, yaw, yaw_rate, yaw_acc = self._swing.evaluate(t)
        if t > self._swing.touchdown_time:
            pos[2] -= p.touchdown_speed * (t - self._swing.touchdown_time)
            vel = np.array([0.0, 0.0, -p.touchdown_speed])
            acc = np.zeros(3)
        frame = self._frames[self._swing.side]
        twist = pin.getFrameVelocity(robot.model, robot.data, frame, _LWA)
        linear = acc + p.swing_kp * (pos - robot.frame_position(frame)) + p.swing_kd * (vel - twist.linear)
        rot_error = pin.log3(yaw_rotation(yaw) @ robot.frame_rotation(frame).T)
        omega_des = np.array([0.0, 0.0, yaw_rate])
        angular = (
            np.array([0.0, 0.0, yaw_acc]) + p.swing_rot_kp * rot_error + p.swing_rot_kd * (omega_des - twist.angular)
        )
        return np.concatenate([linear, angular])

    def joint_targets(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """q_des, q̇_des of eq (25) from the IK (every ``ik_period``, extrapolated in between)."""
        if t - self._ik_time >= self.params.ik_period - _EPS or self._ik_solution is None:
            ref = self.reference(t)
            yaw = _mean_angle(ref.foot_yaws["left"], ref.foot_yaws["right"])
            targets = IKTargets(
                ref.com,
                ref.feet["left"],
                yaw_rotation(ref.foot_yaws["left"]),
                ref.feet["right"],
                yaw_rotation(ref.foot_yaws["right"]),
                torso_rotation=yaw_rotation(yaw),
                com_velocity=ref.com_velocity,
                left_foot_velocity=np.concatenate([ref.foot_velocities["left"], np.zeros(3)]),
                right_foot_velocity=np.concatenate([ref.foot_velocities["right"], np.zeros(3)]),
            )
            self._ik_solution = self.ik.solve(targets, self._ik_q)
            self._ik_q = self._ik_solution.q
            self._ik_time = t
        sol = self._ik_solution
        return sol.joint_positions + sol.joint_velocities * (t - self._ik_time), sol.joint_velocities


def _mean_angle(a: float, b: float) -> float:
    return a + 0.5 * math.remainder(b - a, 2.0 * math.pi)
