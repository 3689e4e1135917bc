"""The two-stage DBFC step (or the joint QP of eq 18) in C++: the glue between a
:class:`~dbfc_gym.dbfc.controller.DBFCController` and ``dbfc_native.Controller``.

The compiled step does the arithmetic of :meth:`DBFCController.formulate`, :class:`ContactWrenchQP`
(eiquadprog instead of daqp: the same optimum), :class:`DBFCInverseDynamics` and
:meth:`DBFCController.finish`; this module hands it the controller's configuration once (the
contact rows of eq (8)-(13) come from :meth:`ContactSurface.local_inequalities`, so they keep one
definition) and, every step, the validated :class:`Command` as arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType
from typing import TYPE_CHECKING, NamedTuple

import mujoco
import numpy as np

from dbfc_gym.dbfc.command import Command
from dbfc_gym.dbfc.contact_qp import ContactPath, ContactSolution
from dbfc_gym.dbfc.inverse_dynamics import InverseDynamicsSolution
from dbfc_gym.dbfc.output import ControlOutput
from dbfc_gym.errors import ConfigurationError, DBFCError, InvalidCommandError

if TYPE_CHECKING:
    from dbfc_gym.dbfc.controller import DBFCController


_ORIGIN = np.full(3, np.nan)
"""A task point of NaN: the compiled step applies the wrench at the frame's origin."""
_ORIGIN.flags.writeable = False


class NativeStep:
    """The compiled twin of ``controller`` (two-stage or joint QP, pyramid friction).

    Args:
        controller: the Python controller whose contacts, weights, gains and limits it shares;
            its robot must be a :class:`~dbfc_gym.model.native.NativeRobotModel`.
        module: ``dbfc_native``.
    """

    def __init__(self, controller: DBFCController, module: ModuleType) -> None:
        self.controller = controller
        names = list(controller.contacts)
        self._index = {name: i for i, name in enumerate(names)}
        qp, regularization = controller.contact_qp, controller.inverse_dynamics.regularization
        robot = controller.robot
        self.engine = module.Controller(
            robot.engine,
            [controller.contact_frame(n) for n in names],
            [controller.contacts[n].local_inequalities(False) for n in names],
            qp.weights,
            qp.residual_weights,
            qp.tolerance,
            float(regularization[0]),
            float(regularization[-1]),
            controller.joint_kp,
            controller.joint_kd,
            robot.torque_limit,
            [int(i) for i in robot.actuator_dofs],
            controller.default_posture,
            controller.posture_dofs,
            *((posture.weight, posture.kp, posture.kd) if (posture := controller.posture) else (1.0, 0.0, 0.0)),
        )
        self.module = module
        self.full_qp = controller.method == "full_qp"
        self._solve = self.engine.solve_full_qp if self.full_qp else self.engine.solve
        self._paths = tuple(ContactPath(name) for name in module.CONTACT_PATHS)
        self._supports: dict[tuple[str, ...], list[int]] = {}

    def arguments(self, command: Command, names: Sequence[str]) -> tuple:
        """The compiled step's command arguments for a validated ``command`` whose supporting
        contacts are ``names``."""
        index = self._index
        tasks = command.tasks
        # Index arguments go as lists (nanobind converts them ~4x faster than numpy int arrays),
        # empty ones as None.
        if tasks:
            frames = [self.controller.task_frame(t.frame) for t in tasks]
            points = np.array([_ORIGIN if t.point is None else t.point for t in tasks])
            wrenches = np.array([(t.force, t.torque) for t in tasks]).reshape(len(tasks), 6)  # [F; M] rows
        else:
            frames, points, wrenches = [], None, None
        swing, limits = command.swing_accelerations, command.normal_force_limits
        supports = self._supports.get(names)
        if supports is None:
            supports = self._supports[names] = [index[n] for n in names]
        return (
            supports,
            command.com_acceleration,
            command.angular_momentum_rate,
            frames,
            points,
            wrenches,
            [index[n] for n in swing] if swing else [],
            np.array(list(swing.values())) if swing else None,
            [index[n] for n in limits] if limits else [],
            np.array(list(limits.values()), dtype=float) if limits else None,
            command.joint_targets,
            command.joint_velocity_targets,
        )

    def solve(self, command: Command, names: Sequence[str]) -> ControlOutput:
        """The step for a validated ``command`` whose supporting contacts are ``names``."""
        try:
            out = self._solve(*self.arguments(command, names))
        except RuntimeError as error:  # the compiled step refuses to return a non-finite result
            raise DBFCError(f"{error}: please report this state") from error
        return NativeControlOutput(out, tuple(names), self._paths)


class ClosedLoop:
    """The DBFC step and MuJoCo's ``mj_step`` taking turns in C++ (``dbfc_native.Controller.run``):
    per physics step the model update from MjData's state, the step of
    :meth:`DBFCController.solve`, the ctrl write and ``mj_step``, with no Python in between, for a
    command that stays the same over those physics steps. The same arithmetic in the same order as
    :meth:`DBFCController.update`, :meth:`DBFCController.solve` and ``mujoco.mj_step`` called from
    Python, so the same trajectory bit for bit, without Python between physics steps (a Balance-v0
    dbfc env step 1.4x faster: ``benchmarks/env_steps.py``, its ``dbfc, py loop`` row).

    Args:
        controller: a native-backend controller; its robot's state follows the loop's updates.
        model, data: the simulation (``MjModel``, ``MjData``) of the controller's robot.
        qpos, qvel: views of the robot's state in ``data`` (a scene may hold more than the robot).
        mj_step_address: the address of MuJoCo's C function ``mj_step`` in the ``libmujoco`` the
            ``mujoco`` package loaded (:func:`dbfc_gym.sim.plant.mujoco_function_address`).
        divergence: the ``MjData.warning`` indices after which MuJoCo has reset the state itself.
        rne_post_address: that of ``mj_rnePostConstraint`` (0: none), for a :meth:`recover_nominal`
            to read the feet's loads (``cfrc_ext``) in C++.
        transform_address: that of ``mju_transformSpatial`` (0: none; needs ``rne_post_address``),
            for a ``cop_feedback`` of :meth:`run` to move the feet's loads to their soles.
        overlap_addresses: those of ``mj_step1`` and ``mj_step2`` (None: no overlap): each DBFC step
            then runs on a helper thread while the calling thread runs its physics step's
            ``mj_step1`` (positions, contacts, M, velocities: it reads neither the torques nor
            anything the step writes), then ``mj_step2`` with the torques; ``mj_step`` bit for bit
            (``native/src/overlap.hpp``); what a nominal reads of MjData beyond qpos and qvel (the
            lift's and torso's bodies, the feet's loads through ``mj_rnePostConstraint``) is read
            before ``mj_step1`` starts. It takes a second core: one process per core (a vector
            env) loses by it.

    Attributes:
        link: the ``dbfc_native.MujocoLink`` (``link.timed = True`` adds the seconds inside mj_step
            to ``link.physics_seconds``: benchmarks).
    """

    def __init__(
        self,
        controller: DBFCController,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        qpos: np.ndarray,
        qvel: np.ndarray,
        mj_step_address: int,
        divergence: Sequence[int],
        rne_post_address: int = 0,
        transform_address: int = 0,
        overlap_addresses: tuple[int, int] | None = None,
    ) -> None:
        step = controller.native_step
        if step is None:
            raise ConfigurationError("the closed loop runs the compiled step: DBFCController(..., backend='native')")
        self.controller, self._step = controller, step
        self.link = step.module.MujocoLink(
            mj_step_address, model, data, qpos, qvel, [int(w) for w in divergence], rne_post_address, transform_address
        )
        if overlap_addresses is not None:
            if model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4:
                raise ConfigurationError("mj_step1 / mj_step2 (the overlap) do not run the RK4 integrator")
            self.link.set_overlap(*overlap_addresses)
        self._held: tuple[Command, tuple[str, ...], object] | None = None
        module = step.module
        self._nominal_slot = {module.BalanceNominal: 0, module.TrackingNominal: 1, module.RecoverNominal: 2}

    def balance_nominal(
        self,
        com_kp: float,
        com_kd: float,
        angular_gain: float,
        com_height: float,
        frames: Sequence[int],
        torso: tuple[int, int, np.ndarray, float, float] | None = None,
    ) -> object:
        """The standing law of :func:`~dbfc_gym.laws.balance.balance_command` with the gains of
        :class:`~dbfc_gym.laws.balance.BalanceGains` (K_p [1/s²], K_d [1/s], K_L [1/s]) and C_des
        above the centre of the sole ``frames`` at ``com_height`` [m], for :meth:`run` to add a
        residual command to, in C++ (``dbfc_native.BalanceNominal``). ``torso`` = (MjModel body,
        controller frame, R_des, K_p, K_d): Posture-v0's torso torque of eq (26) from MuJoCo's state
        of that body, added to the command's one task wrench (its ``torso_torque`` attribute holds
        the last DBFC step's sum)."""
        body, frame, target, kp, kd = (-1, -1, np.eye(3), 0.0, 0.0) if torso is None else torso
        return self._step.module.BalanceNominal(
            float(com_kp), float(com_kd), float(angular_gain), float(com_height), list(frames), int(body), int(frame),
            np.asarray(target, dtype=float), float(kp), float(kd),
        )  # fmt: skip

    def tracking_nominal(
        self,
        residual: bool,
        com: np.ndarray,
        com_velocity: np.ndarray,
        com_acceleration: np.ndarray,
        com_kp: np.ndarray,
        com_kd: np.ndarray,
        angular_gain: float,
        torso: tuple[int, np.ndarray, float, float] | None,
        swing: tuple[str, int, tuple[np.ndarray, ...], tuple[float, float, float, float]] | None,
        joint_targets: np.ndarray,
        joint_velocity_targets: np.ndarray,
        force_limits: np.ndarray,
    ) -> object:
        """A tracking command for :meth:`run` (``dbfc_native.TrackingNominal``), one row per DBFC
        step: C̈_des = C̈(t) + K_p (C(t) - C) + K_d (Ċ(t) - Ċ) and L̇_des = -K_L L (eq 34) plus the
        command's when ``residual`` (else the command's alone), the posture torque of eq (26) on
        ``torso`` = (frame, R_des, K_p, K_d), the swing sole's P̈_des of eq (35) for ``swing`` =
        (contact, sole frame, (P, Ṗ, P̈ (rows, 3), R_des (rows, 3, 3), yaw rate, yaw acceleration
        (rows,)), (K_p, K_d, K_p rot, K_d rot)) with the task-space PD of
        :func:`~dbfc_gym.walking.swing.swing_foot_acceleration`, q_des and q̇_des (rows, na) and the
        F_z bounds (rows, supports; NaN = none), all in C++ at each DBFC step's state."""
        if swing is None:
            swing_contact, swing_frame, empty = -1, -1, np.zeros((0, 3))
            trajectory, gains = (empty, empty, empty, np.zeros((0, 9)), np.zeros(0), np.zeros(0)), (0.0,) * 4
        else:
            name, swing_frame, trajectory, gains = swing
            swing_contact = self._step._index[name]
        torso_frame, torso_target, torso_kp, torso_kd = (-1, np.eye(3), 0.0, 0.0) if torso is None else torso
        position, velocity, acceleration, rotation, yaw_rate, yaw_acceleration = trajectory
        return self._step.module.TrackingNominal(
            residual, com, com_velocity, com_acceleration, np.asarray(com_kp, dtype=float),
            np.asarray(com_kd, dtype=float), float(angular_gain), int(torso_frame), torso_target, float(torso_kp),
            float(torso_kd), int(swing_contact), int(swing_frame), position, velocity, acceleration,
            np.ascontiguousarray(rotation).reshape(-1, 9), yaw_rate, yaw_acceleration, np.asarray(gains, dtype=float),
            joint_targets, joint_velocity_targets, force_limits,
        )  # fmt: skip

    def recover_nominal(
        self, residual: bool, law: dict, trigger: dict, torso: tuple[int, float, float], step: dict
    ) -> object:
        """Recover-v0's command with its stepper standing, for :meth:`run` (``dbfc_native.RecoverNominal``):
        at each DBFC step the torso posture torque of eq (26) (``torso`` = (frame, K_p, K_d)), upright
        at the soles' mean heading; with ``residual``, C̈_des and L̇_des of the capture-point law on
        both soles (``law``: soles, half_extents, com_height [m], gravity [m/s²], gains in
        :class:`~dbfc_gym.laws.capture_point.CapturePointGains`' order) and the stepping trigger
        and target (``trigger``: foot_bodies, horizon [s], trigger_margin, step_margin [m],
        step_time [s], contact_force [N], lifted [m]) plus the command's ``step`` fields
        (step_trigger, step_target, step_duration), else the command's alone. The loop stops after
        the physics step that follows a DBFC step whose step_trigger is > 0."""
        frame, kp, kd = torso
        return self._step.module.RecoverNominal(
            residual, law["soles"], law["half_extents"], trigger["foot_bodies"], law["com_height"], law["gravity"],
            law["gains"], trigger["horizon"], trigger["trigger_margin"], trigger["step_margin"], trigger["step_time"],
            trigger["contact_force"], trigger["lifted"], int(frame), float(kp), float(kd),
            float(step["step_trigger"][0]), step["step_target"], float(step["step_duration"][0]),
        )  # fmt: skip

    @staticmethod
    def solve_steps(n: int, every: int, phase: int, previous: ControlOutput | None) -> list[int]:
        """The steps i < n of a :meth:`run` that take a DBFC step (the rows of its tracking)."""
        fresh = not isinstance(previous, NativeControlOutput)
        return [i for i in range(n) if (fresh and i == 0) or (phase + i) % every == 0]

    def run(
        self,
        command: Command,
        n: int,
        every: int,
        phase: int,
        previous: ControlOutput | None,
        applied: np.ndarray,
        nominal: object | None = None,
        cop_feedback: object | None = None,
    ) -> LoopRun:
        """``n`` physics steps under ``command``; a DBFC step at the loop's steps ``phase + i`` that
        are multiples of ``every`` (and at the first without ``previous``), ``previous``'s ctrl
        held in between, as :class:`~envs.actions.DBFCMode` does from Python.

        Args:
            applied: (>= n, nu), gets each physics step's ctrl.
            nominal: what the command's C̈_des and L̇_des (and task) are evaluated with at every
                DBFC step, or None (the command is absolute): a :meth:`balance_nominal` (residuals
                on the standing law); a :meth:`tracking_nominal` with a row per step of
                :meth:`solve_steps` (the rest of the command: only ``command``'s contacts and
                C̈_des, L̇_des are read); a :meth:`recover_nominal` (it holds the last DBFC step's
                values after the run).
            cop_feedback: a ``dbfc_native.CopFeedback`` (Lift-v0's eq 32) updated after every
                physics step, or None.
        """
        held = self._held
        if held is None or held[0] is not command:  # validated and converted once per Command
            step = self._step
            names = self.controller.checked_supports(command)
            held = self._held = (command, names, step.module.StepCommand(step.engine, *step.arguments(command, names)))
        _, names, native_command = held
        previous_out = previous._out if isinstance(previous, NativeControlOutput) else None
        nominals = [None, None, None]  # Controller.run's balance, tracking and recover nominal
        if nominal is not None:
            nominals[self._nominal_slot[type(nominal)]] = nominal
        try:
            steps, diverged, solves, out, triggered = self._step.engine.run(
                native_command, self.link, n, every, phase, previous_out, self._step.full_qp, *nominals, cop_feedback,
                applied,
            )  # fmt: skip
        except RuntimeError as error:
            raise DBFCError(f"{error}: please report this state") from error
        except ValueError as error:
            raise InvalidCommandError(str(error)) from error
        self.controller.robot.updates += solves
        output = previous if solves == 0 else NativeControlOutput(out, names, self._step._paths)
        return LoopRun(steps, diverged, output, triggered, out)


class LoopRun(NamedTuple):
    """What :meth:`ClosedLoop.run` did."""

    steps: int
    """Physics steps taken."""
    diverged: bool
    """The last one raised a divergence warning."""
    output: ControlOutput
    """The last DBFC step's output."""
    triggered: bool
    """A recover nominal's step_trigger stopped the loop after its last step."""
    result: object
    """The loop's last ``dbfc_native.SolveResult`` (the previous one's where no DBFC step ran)."""

    @property
    def com_acceleration(self) -> np.ndarray:
        """C̈_des [m/s²] the last DBFC step executed (residual and nominal)."""
        return self.result.com_acceleration

    @property
    def angular_momentum_rate(self) -> np.ndarray:
        """L̇_des [N·m] the last DBFC step executed."""
        return self.result.angular_momentum_rate


class NativeControlOutput(ControlOutput):
    """A :class:`ControlOutput` read from the compiled step's result as it is asked for: the env
    reads ``ctrl`` every physics step and the diagnostics once per policy step, so the arrays
    nobody reads are never made."""

    __slots__ = ("_out", "_paths")

    def __init__(self, out, contact_names: tuple[str, ...], paths: tuple[ContactPath, ...]) -> None:
        self._out, self._paths = out, paths
        object.__setattr__(self, "contact_names", contact_names)

    ctrl = property(lambda self: self._out.ctrl)
    tau = property(lambda self: self._out.tau)
    tau_ff = property(lambda self: self._out.tau_ff)
    tau_fb = property(lambda self: self._out.tau_fb)
    clipped = property(lambda self: self._out.clipped)
    centroidal_target = property(lambda self: self._out.centroidal_target)

    @property
    def contact(self) -> ContactSolution:
        out = self._out
        return ContactSolution(out.wrenches, self._paths[out.path], out.status, out.residual, out.violation)

    @property
    def dynamics(self) -> InverseDynamicsSolution:
        out = self._out
        return InverseDynamicsSolution(out.qdd, out.tau_ff, out.dynamics_residual)
