"""The scripted walking controller of section V-E: preview control + DBFC-VMC trajectory tracking.

Per physics step the controller turns the commanded walking velocity into a DBFC
:class:`~dbfc_gym.dbfc.command.Command`:

- the gait (:mod:`dbfc_gym.walking.gait`): footsteps ``n_steps`` (3) ahead, replanned after each
  touchdown, capture-point foot placement, the contact phases and the weight-transfer bounds;
- preview control (:mod:`dbfc_gym.walking.preview`), the Φ of eq (33): the COM trajectory C(t),
  Ċ(t), C̈(t) that keeps the cart-table ZMP on the footstep plan's ZMP reference. It is
  re-initialised from the measured COM state at every touchdown (Φ maps the current C, Ċ and feet
  to the trajectory); between preview samples (``preview_dt``) C(t) follows the sample's constant
  jerk exactly (:class:`~dbfc_gym.walking.preview_track.PreviewTrack`);
- COM tracking, eq (34): C̈_des = C̈(t) + K_p (C(t) - C) + K_d (Ċ(t) - Ċ)
  (:func:`~dbfc_gym.laws.feedback.com_pd`), C_z(t) held at the initial COM height; L̇_des = -K L
  (section VI); a torso posture torque (26) keeps the torso upright, heading with the feet;
- swing foot (:mod:`dbfc_gym.walking.swing`): minimum-jerk from its measured take-off pose to the
  footstep, 5 cm apex; its acceleration P̈(t) enters eq (35), with task-space PD feedback on the
  sole's position and orientation (kept flat, yaw interpolated) on top;
- joint targets (:mod:`dbfc_gym.walking.ik`): whole-body IK on C(t), both feet and an upright torso
  gives q_des and q̇_des for the low-gain joint PD (25), recomputed every ``ik_period`` and
  extrapolated with q̇_des in between.

Nothing here touches MuJoCo: the controller reads the controller's :class:`RobotModel` (updated by
the caller) and, optionally, which feet the plant reports in contact.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

from dbfc_gym.dbfc.command import Command, TaskWrench
from dbfc_gym.laws.feedback import angular_momentum_damping, com_pd, torso_posture_pd
from dbfc_gym.model.robot import RobotModel
from dbfc_gym.spatial import yaw_of, yaw_rotation, yaw_rotations
from dbfc_gym.walking.footsteps import Footstep, FootstepPlan, Side
from dbfc_gym.walking.gait import Gait, GaitPhase, WalkingParameters, mean_angle
from dbfc_gym.walking.ik import WholeBodyIK
from dbfc_gym.walking.preview import CLOCK_SLACK, PreviewController
from dbfc_gym.walking.preview_track import PreviewTrack
from dbfc_gym.walking.swing import swing_foot_acceleration

__all__ = ["GaitPhase", "WalkStretch", "WalkingController", "WalkingParameters", "WalkingReference"]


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


class WalkStretch(NamedTuple):
    """What :meth:`WalkingController.command` takes from the walker at K times of a stretch (see
    :meth:`WalkingController.steady_steps`), where it depends on time only; the rest of the
    command is state feedback on these references (eq 34, 26 and 35).

    Attributes:
        contacts: the supporting feet; swing: the swinging foot or None (the same throughout).
        com, com_velocity, com_acceleration: C(t), Ċ(t), C̈(t) (K, 3) [m, m/s, m/s²].
        torso_rotation: the torso's target orientation of eq (26) (3, 3).
        swing_position, swing_velocity, swing_acceleration: the swing sole's trajectory (K, 3)
            [m, m/s, m/s²] (zeros without a swing foot); swing_rotation (K, 3, 3): its flat
            orientation at the trajectory's yaw; swing_yaw_rate, swing_yaw_acceleration (K,)
            [rad/s, rad/s²].
        joint_targets, joint_velocity_targets: q_des, q̇_des of eq (25) (K, na) [rad, rad/s].
        normal_force_limits: the weight-transfer bound of each of ``contacts`` (K, len(contacts))
            [N], NaN where there is none.
    """

    contacts: tuple[str, ...]
    swing: Side | None
    com: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray
    torso_rotation: np.ndarray
    swing_position: np.ndarray
    swing_velocity: np.ndarray
    swing_acceleration: np.ndarray
    swing_rotation: np.ndarray
    swing_yaw_rate: np.ndarray
    swing_yaw_acceleration: np.ndarray
    joint_targets: np.ndarray
    joint_velocity_targets: np.ndarray
    normal_force_limits: np.ndarray


_NO_ROWS = (np.zeros((0, 3)),) * 11
"""The row fields of a :meth:`WalkingController.stretch_frame`: none."""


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
        self.gait = Gait(p, velocity)
        self.ik = WholeBodyIK(robot)
        self.com_height = float(robot.com_at(self.ik.nominal)[2])
        """z_c of the preview model: the standing COM height above the soles [m]."""
        self.gravity = robot.gravity_magnitude
        self.omega = float(np.sqrt(self.gravity / self.com_height))
        self.preview = PreviewTrack(
            PreviewController(self.com_height, p.preview_dt, p.preview_horizon, 1.0, p.preview_r)
        )
        self._frames = {side: robot.frame_id(foot.site) for side, foot in robot.spec.feet.items()}
        self._torso_frame = robot.spec.torso_frame
        self._torso = robot.frame_id(self._torso_frame)
        self.com_kp = np.asarray(p.com_kp, dtype=float)
        self.com_kd = np.asarray(p.com_kd, dtype=float)

    def sole_frame(self, side: Side) -> int:
        """The controller model's frame id of a foot's sole site."""
        return self._frames[side]

    @property
    def torso_frame(self) -> int:
        """The controller model's frame id of the torso (eq 26's task frame)."""
        return self._torso

    # ------------------------------------------------------------------------------ command input
    def set_velocity(self, vx: float, vy: float = 0.0, wz: float = 0.0) -> None:
        """Commanded walking velocity; it applies from the next replanning (touchdown)."""
        self.gait.set_velocity(vx, vy, wz)

    @property
    def velocity(self) -> np.ndarray:
        """The commanded (v_x, v_y, ω_z) [m/s, m/s, rad/s]."""
        return self.gait.velocity

    # ------------------------------------------------------------------------------------ state
    @property
    def plan(self) -> FootstepPlan:
        """The current footstep plan."""
        return self.gait.plan

    @property
    def n_steps_taken(self) -> dict[Side, int]:
        """Touchdowns so far, per foot."""
        return self.gait.n_steps_taken

    @property
    def touchdown_heights(self) -> list[float]:
        """Sole height of every touchdown so far [m]."""
        return self.gait.touchdown_heights

    def reset(self, t: float, robot: RobotModel | None = None, first_swing: Side = "left") -> None:
        """Start from standing at time ``t`` [s] with the feet where ``robot`` has them."""
        robot = self.robot if robot is None else robot
        self.reference_height = float(robot.com[2])  # C_z(t): the COM height at the reset, held [m]
        feet_z = {side: float(robot.frame_position(frame)[2]) for side, frame in self._frames.items()}
        self.gait.reset(t, self._measured_feet(robot, t), feet_z, first_swing)
        self.preview.reset(t, self.plan, robot.com[:2], np.zeros(2))
        self._ik_time = -math.inf
        self._ik_q: np.ndarray | None = None
        self._ik_solution = None

    def _measured_feet(self, robot: RobotModel, t: float) -> dict[Side, Footstep]:
        feet = {}
        for side, frame in self._frames.items():
            pos = robot.frame_position(frame)
            feet[side] = Footstep(float(pos[0]), float(pos[1]), yaw_of(robot.frame_rotation(frame)), side, t)
        return feet

    # --------------------------------------------------------------------------- the schedule
    def phase(self, t: float) -> GaitPhase:
        """The contact schedule now (``t`` only sets the step progress)."""
        return self.gait.phase(t)

    def event_due(self, t: float) -> bool:
        """Whether :meth:`advance` to ``t`` will lift a foot off or put it down (reads the robot)."""
        return self.gait.event_due(t)

    def next_footstep(self) -> Footstep:
        """The footstep the swing foot goes to (or the next one to lift off goes to)."""
        return self.gait.next_footstep()

    @property
    def heading(self) -> float:
        """Yaw of the walking direction: the mean of the placed feet's yaws [rad]."""
        return self.gait.heading

    # ---------------------------------------------------------------------------------- advance
    def advance(
        self, t: float, robot: RobotModel | None = None, foot_contact: Mapping[Side, bool] | None = None,
        previous: float | None = None,
    ) -> None:  # fmt: skip
        """Advance to time ``t`` [s]: preview samples, lift-off, touchdown (replanning).

        Args:
            t: the new time.
            robot: the model at (about) time t; read only at events.
            foot_contact: the plant's contact flags per foot, to delay a touchdown until the swing
                foot has found the ground (``touchdown_search``); None = trust the schedule.
            previous: the time of the physics step before ``t`` (where several ran since the last
                call): the preview samples due by then start first, as if advanced after each one.
        """
        robot, gait = self.robot if robot is None else robot, self.gait
        if previous is not None and (gait.event_due(t) or gait.adapt_due(t)):  # else one advance to t is the same
            self.preview.advance(previous, self.plan)
        while gait.event_due(t):
            if gait.double_support:
                side = gait.plan.steps[0].side
                frame = self._frames[side]
                gait.lift_off(
                    gait.next_event_time(), robot.frame_position(frame).copy(), yaw_of(robot.frame_rotation(frame))
                )
                continue
            if not gait.touchdown_found(t, foot_contact):
                break
            side = gait.swing.side
            gait.touch_down(t, self._measured_feet(robot, t)[side], float(robot.frame_position(self._frames[side])[2]))
            if self.params.reset_preview:
                _, _, acc = self.reference_com(t)
                self.preview.restart(t, self.plan, robot.com[:2], robot.com_velocity[:2], acc[:2])
        if gait.adapt_due(t):
            com, vel, _ = self.reference_com(t)
            xi_plan = com[:2] + vel[:2] / self.omega
            xi = robot.com[:2] + robot.com_velocity[:2] / self.omega
            gait.adapt(t, xi, xi_plan, self.omega)
        self.preview.advance(t, self.plan)

    def steady_steps(self, t: float, timestep: float, limit: int, compiled: bool = False) -> int:
        """How many physics steps from ``t`` [s] on (the one at ``t`` included), at most ``limit``,
        pass without :meth:`advance` reading the state after any but the last: no lift-off,
        touchdown or capture-point adaptation (the ``compiled`` stretch takes these two itself,
        :mod:`dbfc_gym.walking.stretch`) falls due, the clock advanced as MuJoCo advances it; the
        command reads the state only through the feedback laws (preview samples may start inside)."""
        gait, steps = self.gait, 1
        event, watch = gait.next_event_time() - CLOCK_SLACK, gait.double_support or not compiled  # event_due(t)
        while steps < limit:
            t += timestep
            if (watch and t >= event) or (not compiled and gait.adapt_due(t)):
                break
            steps += 1
        return steps

    def stretch(self, times: np.ndarray, robot: RobotModel | None = None) -> WalkStretch:
        """The time-dependent part of :meth:`command` at ``times`` [s] (ascending, within one
        :meth:`steady_steps` stretch; the preview's samples start and the IK runs where they fall
        due, as :meth:`advance` and :meth:`command` run them)."""
        robot = self.robot if robot is None else robot
        p, gait = self.params, self.gait
        times = np.asarray(times, dtype=float)
        k = len(times)
        frame = self.stretch_frame(times, robot)
        com, vel, acc = np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3))
        com[:, 2] = self.reference_height
        swing = gait.swing
        if swing is None:
            s_pos, s_vel, s_acc = np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3))
            yaw, s_rate, s_yaw_acc = np.zeros(k), np.zeros(k), np.zeros(k)
        else:
            _, s_pos, s_vel, s_acc, yaw, s_rate, s_yaw_acc = swing.sample(times, p.touchdown_speed)
        s_rot = yaw_rotations(yaw)
        q_des, qd_des = np.empty((k, robot.na)), np.empty((k, robot.na))
        preview = self.preview
        sampled = held = 0  # rows from here on: in the current preview sample / the last IK's
        for i, t in enumerate(times.tolist()):
            if preview.sample_due(t):
                com[sampled:i, :2], vel[sampled:i, :2], acc[sampled:i, :2] = preview.sample(times[sampled:i])
                preview.advance(t, self.plan)
                sampled = i
            if self._ik_due(t):  # after the preview: the IK's C(t) is the current sample's
                self._extrapolate(times[held:i], q_des[held:i], qd_des[held:i])
                self._solve_ik(t)
                held = i
        com[sampled:, :2], vel[sampled:, :2], acc[sampled:, :2] = preview.sample(times[sampled:])
        self._extrapolate(times[held:], q_des[held:], qd_des[held:])
        return frame._replace(
            com=com, com_velocity=vel, com_acceleration=acc, swing_position=s_pos, swing_velocity=s_vel,
            swing_acceleration=s_acc, swing_rotation=s_rot, swing_yaw_rate=s_rate, swing_yaw_acceleration=s_yaw_acc,
            joint_targets=q_des, joint_velocity_targets=qd_des,
        )  # fmt: skip

    def stretch_frame(self, times: np.ndarray, robot: RobotModel | None = None) -> WalkStretch:
        """:meth:`stretch` without its rows (each an empty (0, 3) array): what depends on the phase
        alone, the supports, the swing foot, the torso's target and the weight-transfer bounds.
        The compiled stretch (:mod:`dbfc_gym.walking.stretch`) writes the rows in C++."""
        robot = self.robot if robot is None else robot
        contacts = self.phase(float(times[0])).contacts
        limits = self.gait.normal_force_limit_rows(times, contacts, robot.mass, self.gravity, self.f_min)
        swing = None if self.gait.swing is None else self.gait.swing.side
        return WalkStretch(contacts, swing, *_NO_ROWS[:3], yaw_rotation(self.heading), *_NO_ROWS[3:], limits)

    # ------------------------------------------------------------------------------ reference
    def reference_com(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """C(t), Ċ(t), C̈(t) (3,) each: the preview's state in its sample, at :attr:`reference_height`."""
        x, y, vx, vy, ax, ay = self.preview.evaluate(t)
        return np.array([x, y, self.reference_height]), np.array([vx, vy, 0.0]), np.array([ax, ay, 0.0])

    def reference(self, t: float) -> WalkingReference:
        """The desired COM and feet at time ``t`` (between two calls of :meth:`advance`)."""
        com, vel, acc = self.reference_com(t)
        zmp = com[:2] - acc[:2] * self.com_height / self.gravity
        feet, velocities, yaws = self.gait.desired_feet(t)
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
        if self.gait.swing is not None:
            swing[self.gait.swing.side] = self._swing_acceleration(t, robot)
        q_des, qd_des = self.joint_targets(t)
        tasks = ()
        if self.params.torso_kp or self.params.torso_kd:
            tasks = (TaskWrench(self._torso_frame, torque=self.torso_torque(robot)),)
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
        """The gait's weight-transfer bounds on F_z in double support [N]."""
        robot = self.robot if robot is None else robot
        return self.gait.normal_force_limits(t, robot.mass, self.gravity, self.f_min)

    def centroidal_command(self, t: float, robot: RobotModel | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(C̈_des of eq (34), L̇_des = -K L) at time ``t`` for the model state in ``robot``."""
        robot = self.robot if robot is None else robot
        com, vel, acc = self.reference_com(t)
        com_acceleration = com_pd(robot.com, robot.com_velocity, com, self.com_kp, self.com_kd, vel, acc)
        return com_acceleration, angular_momentum_damping(robot.angular_momentum, self.params.angular_gain)

    def torso_torque(self, robot: RobotModel | None = None) -> np.ndarray:
        """M_torso of eq (26): the torso upright, its yaw the :attr:`heading` [N·m]."""
        robot = self.robot if robot is None else robot
        omega = robot.frame_velocity(self._torso)[3:6]
        R = robot.frame_rotation(self._torso)
        return torso_posture_pd(R, omega, yaw_rotation(self.heading), self.params.torso_kp, self.params.torso_kd)

    def _swing_acceleration(self, t: float, robot: RobotModel) -> np.ndarray:
        """P̈_des of eq (35) for the swinging foot (6,)."""
        p = self.params
        swing = self.gait.swing
        frame = self._frames[swing.side]
        return swing_foot_acceleration(
            swing.evaluate(t, p.touchdown_speed), robot, frame, p.swing_kp, p.swing_kd, p.swing_rot_kp, p.swing_rot_kd
        )

    def joint_targets(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """q_des, q̇_des of eq (25) from the IK (every ``ik_period``, extrapolated in between)."""
        if self._ik_due(t):
            self._solve_ik(t)
        sol = self._ik_solution
        return sol.joint_positions + sol.joint_velocities * (t - self._ik_time), sol.joint_velocities

    def _ik_due(self, t: float) -> bool:
        return self._ik_solution is None or t - self._ik_time >= self.params.ik_period - CLOCK_SLACK

    def _solve_ik(self, t: float) -> None:
        """The IK at the references of time ``t``, warm-started from the last solution."""
        com, com_velocity, _ = self.reference_com(t)
        feet, velocities, yaws = self.gait.desired_feet(t)
        q_init = self.ik.nominal if self._ik_q is None else self._ik_q
        torso_yaw = mean_angle(yaws["left"], yaws["right"])
        self._ik_solution = self.ik.solve_level(q_init, com, com_velocity, feet, velocities, yaws, torso_yaw)
        self._ik_q = self._ik_solution.q
        self._ik_time = t

    def _extrapolate(self, times: np.ndarray, q_des: np.ndarray, qd_des: np.ndarray) -> None:
        """:meth:`joint_targets` at ``times`` (no IK due among them) into rows of q_des, qd_des."""
        if len(times):
            sol = self._ik_solution
            q_des[:] = sol.joint_positions + sol.joint_velocities * (times - self._ik_time)[:, None]
            qd_des[:] = sol.joint_velocities
