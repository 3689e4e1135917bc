"""Walk-v0: walk at a commanded velocity (paper Section V-E, Figs. 12-14).

The scripted walker (:class:`dbfc_gym.walking.WalkingController`) plans footsteps 3 steps ahead
(replanned after each touchdown, capture-point foot placement), generates the COM trajectory C(t)
by ZMP preview control (eq 33), and tracks it with DBFC-VMC: C̈_des = C̈(t) + K_p (C(t) - C) +
K_d (Ċ(t) - Ċ) (eq 34), L̇_des = -K L, the swing foot's minimum-jerk acceleration in eq (35) and the
IK joint targets in the joint PD (25). The walker's clock is the simulation time; it advances after
every physics step in every action mode (so the observation's gait phase is always meaningful).

Action (``action_mode``, see :mod:`envs.base`): the Balance fields C̈_des [m/s²] and L̇_des [N·m].
On the native backend the dbfc modes run in the compiled closed loop: from one lift-off or
touchdown to the next (``WalkingController.steady_steps``) a compiled stretch
(:mod:`dbfc_gym.walking.stretch`) writes the walker's references as the loop reaches each DBFC
step, its preview samples and IK solves started inside, takes the capture-point adaptations due
inside and watches for the touchdown, and eq (34), L̇_des = -K L, eq (26) and eq (35)'s PD run in
C++ at every DBFC step (``dbfc_native.TrackingNominal``); ``tests/test_closed_loop.py`` checks it
against the walker's command built in Python at every physics step. The torque and pd modes run
a policy step's physics in one call between walker events too.

- ``dbfc_residual``: added to the walker's eq (34) and L̇_des = -K L; a zero action is the
  scripted walker, re-evaluated every physics step.
- ``dbfc``: the action's C̈_des and L̇_des replace the walker's; the contact schedule (which feet
  support the robot), the swing-foot accelerations of eq (35) and the joint targets q_des, q̇_des
  of eq (25) stay scripted (the footstep plan follows the clock, not the agent).
- ``torque`` / ``pd``: raw joint torques / joint position targets; the walker only supplies the
  observation's gait phase and footsteps (the scripted policy cannot walk in these modes: its
  torques are held for a whole policy step, and ``pd`` holds the standing pose).

Observation: the base observation plus ``commanded_velocity`` (3) (v_x, v_y, ω_z) [m/s, rad/s] in
the heading frame (the stance foot's yaw); ``velocity_error`` (2): horizontal COM velocity minus the
commanded one, heading frame [m/s]; ``gait_phase`` (2): sin and cos of 2π times the progress
through the current step; ``stance`` (2): the scheduled support of the left and right foot (1:
supporting); ``next_footstep`` (2): the next footstep relative to the COM, heading frame [m].

Reward per step: alive 1, velocity tracking exp(-(|v_xy - v_cmd| / 0.25)²), uprightness
0.5 exp(-(tilt / 0.2)²), effort -0.1 mean (τ / τ_max)², and -10 on a fall.

Termination: a non-foot floor contact, torso tilt > ``tilt_limit``, divergence. Truncation: 1000
steps (20 s) by registration. ``info`` adds ``com_reference``, ``com_velocity``,
``com_velocity_reference``, ``zmp_reference`` [m, m/s], ``velocity_command`` (world v_x, v_y),
``double_support``, ``stance`` and ``steps_taken`` (per foot).

Kwargs: those of :class:`envs.base.DBFCEnv` (``random_pushes`` defaults to False here), plus
``target_velocity`` v_x [m/s] (0.5), ``lateral_velocity`` v_y [m/s] (0), ``turn_rate`` ω_z [rad/s]
(0), ``walking``: a :class:`~dbfc_gym.walking.WalkingParameters` or a dict of its fields (gait
timing, gains, ``step_limits``), ``joint_kp``, ``joint_kd``: gains of eq (25) [N·m/rad, N·m·s/rad],
and ``residual_weights``: Q of the least-squares contact QP (14) on [force; moment] rows. In single
support one foot often cannot realise the whole u (K F = u infeasible); weighting the moment rows
10x keeps the angular momentum rate, so the torso stays upright, and lets the COM acceleration
give (``benchmarks/walking.py``, 0.1 s lateral push of 150 N at t = 10 s, 5 seeds per side:
8/10 survive, 5/10 with Q = I).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, NamedTuple

import numpy as np

from dbfc_gym.dbfc.command import Command
from dbfc_gym.dbfc.native_step import ClosedLoop
from dbfc_gym.model.robots import robot_spec
from dbfc_gym.walking.gait import GaitPhase
from dbfc_gym.walking.stretch import begin_stretch, compiles, finish_stretch
from dbfc_gym.walking.walker import WalkingController, WalkingParameters
from envs.base import DBFCEnv

CONTACT_FORCE = 20.0
"""F_z [N] above which the plant reports a foot on the ground (the walker's touchdown search)."""


class _WalkerNow(NamedTuple):
    """The walker at one env step, in floats (what the observation, reward and info read)."""

    phase: GaitPhase
    com: np.ndarray  # C(t) [m] (reference_com's: copy before handing out)
    com_velocity: np.ndarray  # Ċ(t) [m/s]
    velocity_error: tuple[float, float]  # horizontal COM velocity minus the command, heading frame [m/s]
    world_command: tuple[float, float]  # the commanded (v_x, v_y) in world axes [m/s]
    next_footstep: tuple[float, float]  # the next footstep relative to the COM, heading frame [m]


class WalkEnv(DBFCEnv):
    """Walk at a commanded velocity with the preview-control / DBFC-VMC walker of Section V-E."""

    command_reads_state = True  # the walker's contact phase, swing feet and IK targets
    tracks_in_closed_loop = True
    task_observation_sizes: ClassVar[dict[str, int]] = {
        "commanded_velocity": 3,
        "velocity_error": 2,
        "gait_phase": 2,
        "stance": 2,
        "next_footstep": 2,
    }

    def __init__(
        self,
        target_velocity: float = 0.5,
        lateral_velocity: float = 0.0,
        turn_rate: float = 0.0,
        walking: WalkingParameters | dict[str, Any] | None = None,
        joint_kp: float | np.ndarray | None = None,
        joint_kd: float | np.ndarray | None = None,
        residual_weights: tuple[float, ...] = (1.0, 1.0, 1.0, 10.0, 10.0, 10.0),
        random_pushes: bool = False,
        **kwargs: Any,
    ) -> None:
        self.velocity_command = np.array([target_velocity, lateral_velocity, turn_rate], dtype=float)
        if not isinstance(walking, WalkingParameters):
            # The robot's own gait scale (step width, lengths, timing), then the user's fields.
            defaults = robot_spec(kwargs.get("robot", "humanoid")).walking
            walking = WalkingParameters(**{**defaults, **(walking or {})})
        self.walking_params = walking
        self._controller_kwargs = {"joint_kp": joint_kp, "joint_kd": joint_kd, "residual_weights": residual_weights}
        self._held_command: tuple[dict, tuple[str, ...], Command] | None = None
        self._now_cache: tuple[tuple, _WalkerNow] | None = None
        self._live_stretch: tuple[object, object, tuple[str, ...]] | None = None
        """The compiled stretch the closed loop ran last (with its tracking nominal and contacts),
        until its state is back in the walker."""
        self._continued: tuple | None = None
        """(its phase's key, that stretch, nominal, contacts) where it took the walker's step after
        its loop (no event then): the next stretch of the same phase goes on in it."""
        super().__init__(random_pushes=random_pushes, **kwargs)

    # ------------------------------------------------------------------------------ the walker
    def _controller_options(self) -> dict[str, Any]:
        return dict(self._controller_kwargs)

    def _bind_task(self) -> None:
        """Build the walker (it needs the controller's model) and start it at the keyframe."""
        f_min = max(surface.f_min for surface in self.dbfc.contacts.values())
        self.walker = WalkingController(self.robot, self.walking_params, tuple(self.velocity_command), f_min)
        self.walker.reset(float(self.data.time), self.robot)

    def _reset_task(self) -> None:
        self._live_stretch = self._continued = None
        self.robot.update_from_mujoco(*self.robot_state())
        self.walker.set_velocity(*self.velocity_command)
        self.walker.reset(float(self.data.time), self.robot)

    def _after_physics_step(self) -> None:
        self._continued = None
        if self._live_stretch is not None:  # the closed loop's compiled stretch: its state back first
            live = self._live_stretch[0]
            finish_stretch(self.walker, live)
            if live.continued:  # it took the walker's step at this time: the next stretch can go on in it
                self._continued = (self._phase_key(), *self._live_stretch)
            self._live_stretch = None
        t = float(self.data.time)
        contact = None
        if self.walker.event_due(t):
            # Lift-off / touchdown read the state: refresh the model (in torque/pd modes it is
            # otherwise only updated once per policy step).
            self.update_model()
            loaded = self.plant.foot_normal_forces() > CONTACT_FORCE
            contact = dict(zip(("left", "right"), loaded, strict=True))
        self.walker.advance(t, self.robot, contact, t - self._timestep)

    def _steady_steps(self, limit: int) -> int:
        """Up to the next push change, lift-off, touchdown or foot adaptation (the closed loop's
        compiled stretch takes the adaptations and watches for the touchdown itself)."""
        t = float(self.data.time)
        pushes = self.pushes.steady_steps(t, self._timestep, limit)
        return self.walker.steady_steps(t, self._timestep, pushes, self._compiled_stretch())

    def _compiled_stretch(self) -> bool:
        """Whether the stretches run in the closed loop's compiled stretch (dbfc modes, native)."""
        return getattr(self.actions, "closed_loop", None) is not None and compiles(self.walker)

    def tracking_command(
        self, values: dict[str, np.ndarray], rows: list[int], residual: bool, loop: ClosedLoop, steps: int
    ) -> tuple[Command, object | None]:
        """The walker's :meth:`command_from_values` for the closed loop: the Command of the action's
        C̈_des, L̇_des and the phase's contacts, and ``loop``'s tracking nominal with the walker's
        references at the DBFC steps ``rows`` physics steps from now (within one stretch of
        :meth:`_steady_steps`, ``steps`` physics steps)."""
        walker, p = self.walker, self.walking_params
        t, times, wanted, step_times = float(self.data.time), [], set(rows), []
        for i in range(steps + 1):  # the clock as MuJoCo advances it, to the time after the stretch
            if i in wanted:
                times.append(t)
            step_times.append(t)
            t += self._timestep
        if not times:  # no DBFC step in this stretch: its torques are held, no command is read
            return self._loop_command(values, walker.phase(float(self.data.time)).contacts), None
        times = np.array(times)
        held = self._continued
        if held is not None and held[0] is self._phase_key():  # the last stretch goes on, in C++
            _, live, tracking, contacts = held
            limits = walker.gait.normal_force_limit_rows(times, contacts, self.robot.mass, walker.gravity, walker.f_min)
            live.drive(tracking, times, np.array(step_times), limits)
            self._live_stretch = (live, tracking, contacts)
            return self._loop_command(values, contacts), tracking
        compiled = compiles(walker)  # the rows written in C++ as the loop runs, else the Python stretch's
        stretch = walker.stretch_frame(times) if compiled else walker.stretch(times)
        command = self._loop_command(values, stretch.contacts)
        swing = None
        if stretch.swing is not None:
            trajectory = (stretch.swing_position, stretch.swing_velocity, stretch.swing_acceleration,
                          stretch.swing_rotation, stretch.swing_yaw_rate, stretch.swing_yaw_acceleration)  # fmt: skip
            gains = (p.swing_kp, p.swing_kd, p.swing_rot_kp, p.swing_rot_kd)
            swing = (stretch.swing, walker.sole_frame(stretch.swing), trajectory, gains)
        torso = (
            (walker.torso_frame, stretch.torso_rotation, p.torso_kp, p.torso_kd) if p.torso_kp or p.torso_kd else None
        )
        tracking = loop.tracking_nominal(
            residual, stretch.com, stretch.com_velocity, stretch.com_acceleration, walker.com_kp, walker.com_kd,
            p.angular_gain, torso, swing, stretch.joint_targets, stretch.joint_velocity_targets,
            stretch.normal_force_limits,
        )  # fmt: skip
        if compiled:
            foot = None if stretch.swing is None else self.plant.foot_bodies[("left", "right").index(stretch.swing)]
            live = begin_stretch(walker, times, tracking, np.array(step_times), (foot, CONTACT_FORCE))
            self._live_stretch = (live, tracking, stretch.contacts)
        return command, tracking

    def _phase_key(self) -> object:
        """What a stretch goes on in: the swing in single support, the footstep plan in double
        support (a touchdown makes a new one; a lift-off, a swing)."""
        gait = self.walker.gait
        return gait.plan if gait.swing is None else gait.swing

    def _loop_command(self, values: dict[str, np.ndarray], contacts: tuple[str, ...]) -> Command:
        """The action's C̈_des, L̇_des on ``contacts``: one Command while both stay (the closed loop
        converts a Command once)."""
        held = self._held_command
        if held is None or held[0] is not values or held[1] != contacts:
            command = Command(values["com_acceleration"], values["angular_momentum_rate"], contacts=contacts)
            held = self._held_command = (values, contacts, command)
        return held[2]

    def set_velocity(self, vx: float, vy: float = 0.0, wz: float = 0.0) -> None:
        """Change the commanded velocity (applies from the next touchdown)."""
        self.velocity_command = np.array([vx, vy, wz], dtype=float)
        self.walker.set_velocity(vx, vy, wz)

    # --------------------------------------------------------------------------------- command
    def com_target(self) -> np.ndarray:
        """C(t) of the preview controller [m]."""
        return self._now().com.copy()

    def nominal_values(self) -> dict[str, np.ndarray]:
        """Eq (34) and L̇_des = -K L at the current model state and time."""
        acc, rate = self.walker.centroidal_command(float(self.data.time), self.robot)
        return {"com_acceleration": acc, "angular_momentum_rate": rate}

    def command_from_values(self, values: dict[str, np.ndarray]) -> Command:
        """The walker's command (contact phase, swing feet of eq (35), IK joint targets) with the
        centroidal fields ``values`` (see the module docstring for the action modes)."""
        return self.walker.command(
            float(self.data.time), self.robot, values["com_acceleration"], values["angular_momentum_rate"]
        )

    # ------------------------------------------------------------------------ observation, reward
    def heading(self) -> float:
        """Yaw of the heading frame: the walker's, the mean of the placed feet's yaws [rad]."""
        return self.walker.heading

    def _now(self) -> _WalkerNow:
        """What the observation, the reward and the info read of the walker at the model's state,
        once an env step (cached on the model's update count, the time and the velocity command)."""
        walker, robot, t = self.walker, self.robot, float(self.data.time)
        key = (robot.updates, t, self.velocity_command)
        cached = self._now_cache
        if cached is not None and cached[0][:2] == key[:2] and cached[0][2] is key[2]:
            return cached[1]
        com, com_velocity, _ = walker.reference_com(t)
        c, s = math.cos(walker.heading), math.sin(walker.heading)
        com_x, com_y, _ = robot.com.tolist()
        v_x, v_y, _ = robot.com_velocity.tolist()
        cmd_x, cmd_y, _ = self.velocity_command.tolist()
        step_x, step_y = walker.next_footstep().position.tolist()
        dx, dy = step_x - com_x, step_y - com_y
        now = _WalkerNow(
            walker.phase(t), com, com_velocity,
            (c * v_x + s * v_y - cmd_x, -s * v_x + c * v_y - cmd_y),  # Rᵀ v_xy - v_cmd, heading frame
            (c * cmd_x - s * cmd_y, s * cmd_x + c * cmd_y),  # R v_cmd, world
            (c * dx + s * dy, -s * dx + c * dy),
        )  # fmt: skip
        self._now_cache = (key, now)
        return now

    def _task_observation(self) -> dict[str, object]:
        now = self._now()
        phase = now.phase
        return {
            "commanded_velocity": self.velocity_command,
            "velocity_error": now.velocity_error,
            "gait_phase": (math.sin(2 * math.pi * phase.phase), math.cos(2 * math.pi * phase.phase)),
            "stance": (float("left" in phase.contacts), float("right" in phase.contacts)),
            "next_footstep": now.next_footstep,
        }

    def _motion_reward(self, info: dict[str, Any]) -> dict[str, float]:
        """Velocity tracking, in place of the standing tasks' COM over the support."""
        error = math.hypot(*self._now().velocity_error)
        return {"velocity": math.exp(-((error / 0.25) ** 2))}

    def _task_info(self) -> dict[str, Any]:
        now = self._now()
        phase = now.phase
        return {
            "com_reference": now.com.copy(),
            "com_velocity": self.robot.com_velocity.copy(),
            "com_velocity_reference": now.com_velocity.copy(),
            "zmp_reference": self.walker.plan.zmp_at(float(self.data.time)),
            "velocity_command": np.array(now.world_command),
            "double_support": phase.double_support,
            "stance": phase.stance,
            "steps_taken": dict(self.walker.n_steps_taken),
        }
