"""The shared base of the dbfc-gym environments: MuJoCo humanoid + DBFC layer + four action modes.

The simulation runs at ``physics_frequency`` (500 Hz by default: one DBFC solve per 2 ms physics
step) and the policy acts at ``control_frequency`` (50 Hz). Every task shares this class's action
modes (:mod:`envs.actions`), observation (:mod:`envs.observation`), pushes, model error, rendering
and per-step info; a task adds its VMC command fields, nominal (scripted) command, observation
terms, reward and termination through the task interface below.

The action is always a flat ``Box(-1, 1)``, clipped to that range, NaN/inf or a wrong shape
rejected by a ``ValueError`` before anything is simulated. ``env.unwrapped.action_layout`` maps
every field name to an :class:`~envs.actions.ActionField` (slice, unit, scale, offset): physical =
offset + scale * action[slice]. :meth:`DBFCEnv.action_from_values` and
:meth:`DBFCEnv.values_from_action` convert both ways.

Construction happens in one order: the plant (with the task's scene edits), the controller's model
and the DBFC layer, the task state (:meth:`DBFCEnv._bind_task`), then the action mode and the
observation layout (whose task terms are declared, not probed).

The task interface (override in a task file; every hook has a neutral default): the hooks of
:class:`envs.task.TaskHooks`, and here :meth:`com_target`, :meth:`_steady_steps`,
:meth:`_motion_reward`, :meth:`nominal_values` / :meth:`command_from_values` when a task replaces
the standing balance law itself (walking).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np

from dbfc_gym.dbfc.command import Command
from dbfc_gym.dbfc.controller import ControlOutput, DBFCController
from dbfc_gym.dbfc.inverse_dynamics import PostureReference
from dbfc_gym.errors import ConfigurationError, InvalidCommandError, SimulationDivergedError
from dbfc_gym.laws.balance import BalanceGains, balance_command, support_center
from dbfc_gym.model.native import robot_model
from dbfc_gym.model.robots import RobotSpec, robot_spec
from dbfc_gym.sim.plant import Plant, scale_masses
from dbfc_gym.sim.pushes import PushSchedule, RandomPushes
from envs import rewards
from envs.actions import ACTION_MODES, ActionField, CommandField, DBFCMode, make_action_mode
from envs.info import step_info
from envs.observation import Measurement, make_sensors, observation_layout
from envs.rendering import RENDER_MODES, PlantRenderer
from envs.rewards import com_over_support
from envs.task import TaskHooks

__all__ = ["ACTION_MODES", "ActionField", "CommandField", "DBFCEnv"]


class DBFCEnv(TaskHooks, gym.Env):
    """Base environment; see the module docstring. Task subclasses implement the task interface.

    Args:
        robot: ``"humanoid"`` (the bundled 75.6 kg humanoid) or ``"g1"`` (the Unitree G1), or a
            :class:`~dbfc_gym.model.robots.RobotSpec`: names, feet, keyframes and default gains.
        action_mode: one of ``ACTION_MODES``.
        control_frequency: policy rate [Hz] (50).
        physics_frequency: physics and DBFC rate [Hz] (500); a multiple of control_frequency.
        dbfc_frequency: rate of the DBFC layer in the dbfc modes [Hz] (the physics rate); a
            divisor of it, the torques held in between (250: half the layer's cost per step).
        overlap_physics: each DBFC step on a second thread beside its physics step's first half
            (the native closed loop's ``overlap_addresses``: bit for bit the same; False).
        random_pushes: apply random horizontal pushes; their size, duration, interval and body
            are set by ``push_force`` (min, max) [N] (the robot's by default: 50-150 N on the
            humanoid, the same fraction of its weight on the G1), ``push_duration`` [s],
            ``push_interval`` (min, max) [s] between pushes and ``push_body`` (the robot's push
            body by default).
        mass_scale: model error: the plant's masses and inertias are multiplied by this (a float,
            or {body name: factor}); the controller's Pinocchio model is left untouched.
        reset_noise_scale: std of the joint-angle noise at reset [rad].
        backend: where the DBFC layer runs: ``"native"`` (compiled, the default when installed),
            ``"python"`` (the reference); see :mod:`dbfc_gym.model.native`.
        solver: contact-QP solver of the python backend (``"daqp"``, ``"clarabel"``).
        tilt_limit: torso tilt from upright that ends an episode [rad].
        cop_margin: how far inside the soles' edges the contact QP (eq 9-10) and the laws keep
            the COP [m]: the robot description's by default, 0 for the whole soles.
        posture: eq (20)'s posture reference (beyond the paper), a dict of the fields of
            :class:`~dbfc_gym.dbfc.inverse_dynamics.PostureReference` (``joints``: the waist by
            default), e.g. ``{"weight": 10, "kp": 100, "kd": 20}``; None: the paper's eq (20).
        pd_gain: PD-mode stiffness as a multiple of each joint's torque limit [1/rad]; the
            damping is ``pd_damping`` times the stiffness [s] (both the robot's by default).
        render_mode: ``"rgb_array"`` (headless, MUJOCO_GL=egl) or ``"human"`` (needs a display).
        width, height: rendered image size [px].
        held_fields: command fields the dbfc modes leave out of the action, each held at a zero
            action's value (the scripted nominal in ``dbfc_residual``, the field's offset in
            ``dbfc``): e.g. ``("step_trigger",)`` on Recover-v0 keeps the scripted stepper's
            decision to step while the policy shapes the rest.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": list(RENDER_MODES), "render_fps": 50}

    def __init__(
        self,
        robot: str | RobotSpec = "humanoid",
        action_mode: str = "dbfc_residual",
        control_frequency: float = 50.0,
        physics_frequency: float = 500.0,
        dbfc_frequency: float | None = None,
        overlap_physics: bool = False,
        random_pushes: bool = True,
        push_force: tuple[float, float] | None = None,
        push_duration: float = 0.1,
        push_interval: tuple[float, float] = (1.5, 3.0),
        push_body: str | None = None,
        mass_scale: float | dict[str, float] = 1.0,
        reset_noise_scale: float = 0.01,
        backend: str | None = None,
        solver: str | None = None,
        tilt_limit: float = 1.0,
        cop_margin: float | None = None,
        posture: dict[str, Any] | None = None,
        pd_gain: float | None = None,
        pd_damping: float | None = None,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        held_fields: Sequence[str] = (),
    ) -> None:
        if action_mode not in ACTION_MODES:
            raise ConfigurationError(f"unknown action_mode {action_mode!r}; choose one of {ACTION_MODES}")
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ConfigurationError(f"unknown render_mode {render_mode!r}")
        substeps = physics_frequency / control_frequency
        if control_frequency <= 0 or abs(substeps - round(substeps)) > 1e-9 or substeps < 1:
            raise ConfigurationError("physics_frequency must be a positive multiple of control_frequency")
        # Gymnasium owns ``self.spec`` (the EnvSpec): the robot description is ``self.robot.spec``.
        spec = robot_spec(robot, cop_margin)
        self.keyframe = spec.hold_keyframe if self.holds_object else spec.stand_keyframe
        """MJCF keyframe of the initial state; its joint angles are q_des of eq (25) and the PD offset."""
        self.balance_gains = BalanceGains.of(spec)
        """Gains of the nominal standing law (COM PD (24), L̇_des = -K L)."""
        self.n_substeps = round(substeps)
        every = physics_frequency / (dbfc_frequency or physics_frequency)
        if abs(every - round(every)) > 1e-9 or every < 1 or self.n_substeps % round(every):
            raise ConfigurationError("dbfc_frequency must divide physics_frequency, and its period the policy's")
        self.dbfc_every = round(every)
        """Physics steps per DBFC solve (the torques are held in between)."""
        self.overlap_physics = bool(overlap_physics)
        self.dt = 1.0 / control_frequency
        self.reset_noise_scale = float(reset_noise_scale)
        self.tilt_limit = float(tilt_limit)
        self.pd_gain = float(spec.pd_gain if pd_gain is None else pd_gain)
        self.pd_damping = float(spec.pd_damping if pd_damping is None else pd_damping)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(control_frequency)}

        # 1. The plant, with the task's plant-only objects, and model error in the plant only.
        scene = mujoco.MjSpec.from_file(str(spec.xml_path))
        self._edit_scene(scene, spec)
        model = scene.compile()
        model.opt.timestep = 1.0 / physics_frequency
        scale_masses(model, mass_scale, spec.root_body)
        self.plant = Plant(spec, model=model)
        self.push_body = push_body or spec.push_body
        push_force = spec.push_force if push_force is None else tuple(push_force)
        pushes = RandomPushes(push_force, float(push_duration), tuple(push_interval), self.push_body)
        self.pushes = PushSchedule(model, pushes if random_pushes else None)

        # 2. The controller's model and the DBFC layer.
        self.robot = robot_model(spec, backend)
        data = self.plant.data
        self._timestep = float(model.opt.timestep)
        # Views into MjData's own buffers (they live as long as it does): robot_state() runs every
        # physics step.
        self._robot_state = (data.qpos[: self.robot.nq], data.qvel[: self.robot.nv])
        self._support: tuple[int, np.ndarray] = (-1, np.zeros(3))  # (model update, support_center())
        self.nominal_joint_positions: np.ndarray = self.robot.keyframes[self.keyframe][7:].copy()
        """q_des of eq (25) and the PD-mode offset: the keyframe's joint angles [rad]."""
        self.dbfc = DBFCController(
            self.robot,
            solver=solver,
            default_posture=self.nominal_joint_positions,
            posture=None if posture is None else PostureReference.of(posture, self.plant.waist_joints),
            backend=backend,
            **self._controller_options(),
        )
        self.torso_body = self.plant.model.body(spec.torso_body).id
        self.sole_frames: list[int] = [self.robot.frame_id(s.frame) for s in self.dbfc.contacts.values()]
        """Controller-model frames of the feet, in the order of the per-foot arrays."""
        self.plant.reset(self.keyframe)
        self.robot.update_from_mujoco(*self.robot_state())
        self._model_current = False
        self.com_height = float(self.robot.com[2])
        """COM height of the keyframe [m]: the height of the nominal C_des."""

        # 3. The task state.
        self._bind_task()

        # 4. The spaces.
        self.held_fields: tuple[str, ...] = tuple(held_fields)
        """Command fields left out of the action (``held_fields``)."""
        self.actions = make_action_mode(action_mode, self)
        """The :class:`~envs.actions.ActionMode`: layout and action -> torques."""
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(self.actions.size,), dtype=np.float32)
        self.observation_layout = observation_layout(self.robot.na, len(self.sole_frames), self.task_observation_sizes)
        obs_size = max(s.stop for s in self.observation_layout.values())
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(obs_size,), dtype=np.float32)

        self._renderer = None
        if render_mode is not None:
            root, distance = self.plant.model.body(spec.root_body).id, spec.camera_distance
            self._renderer = PlantRenderer(self.model, self.data, render_mode, root, width, height, distance)
        self._sensors = make_sensors(self)
        self.measurement: Measurement = self._sensors(self)  # at the keyframe; reset() measures again
        """The plant's foot wrenches and COPs and the shared observation terms at the last
        observation (:class:`~envs.observation.Measurement`)."""
        self._inverse_ctrl_limit = 1.0 / self.robot.torque_limit[self.robot.actuator_dofs]
        self._applied_ctrl = np.zeros((self.n_substeps, len(self._inverse_ctrl_limit)))
        """The torques of each physics step of the current policy step (the effort term)."""

    # ----------------------------------------------------------------------- Gymnasium-style access
    @property
    def model(self) -> mujoco.MjModel:
        """The plant's MjModel (like Gymnasium's MujocoEnv)."""
        return self.plant.model

    @property
    def data(self) -> mujoco.MjData:
        """The plant's MjData (like Gymnasium's MujocoEnv)."""
        return self.plant.data

    @property
    def action_mode(self) -> str:
        """The action mode's name (one of ``ACTION_MODES``)."""
        return self.actions.name

    @property
    def action_layout(self) -> dict[str, ActionField]:
        """Field name -> :class:`~envs.actions.ActionField` of the action vector."""
        return self.actions.layout

    @property
    def last_output(self) -> ControlOutput | None:
        """The DBFC layer's output of the last physics step (None outside the dbfc modes)."""
        return self.actions.last_output if isinstance(self.actions, DBFCMode) else None

    @property
    def last_command_values(self) -> dict[str, np.ndarray] | None:
        """The physical command fields the DBFC layer executed last (None outside the dbfc modes)."""
        return self.actions.last_values if isinstance(self.actions, DBFCMode) else None

    @property
    def measured_wrenches(self) -> np.ndarray:
        """The plant's foot wrenches at the last observation (n_feet, 6) [N, N·m]."""
        return self.measurement.wrenches

    def robot_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The humanoid's own (qpos, qvel), before any task object's joints (views into MjData)."""
        return self._robot_state

    def action_from_values(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """The normalised action for physical field ``values`` (missing fields: offset), unclipped."""
        return self.actions.action_from_values(values)

    def values_from_action(self, action: np.ndarray) -> dict[str, np.ndarray]:
        """Physical field values of a (clipped) normalised action."""
        return self.actions.values_from_action(action)

    # -------------------------------------------------------------------------------- task hooks
    def _steady_steps(self, limit: int) -> int:
        """Physics steps from now (<= ``limit``) with no push change and no task state to advance."""
        if self._advances_every_physics_step():
            return 1
        return self.pushes.steady_steps(self.data.time, self._timestep, limit)

    def _advances_every_physics_step(self) -> bool:
        """Whether the task's ``_after_physics_step`` acts (then no two physics steps run in one call)."""
        return type(self)._after_physics_step is not TaskHooks._after_physics_step

    def com_target(self) -> np.ndarray:
        """C_des of the nominal COM PD (24) [m]: above the centre of the feet by default."""
        target = self.support_center().copy()
        target[2] = self.com_height
        return target

    # ------------------------------------------------------------------------------- commands
    def command_fields(self) -> tuple[CommandField, ...]:
        """C̈_des, L̇_des and the task's fields, with the scale of one unit of action; the forces
        and torques scaled by the robot's ``wrench_scale`` (accelerations, lengths, times are not)."""
        k = self.robot.spec.wrench_scale
        wrench = ("N", "N·m")
        return (
            CommandField("com_acceleration", "m/s²", np.array([4.0, 4.0, 3.0]), "desired COM acceleration C̈_des"),
            CommandField("angular_momentum_rate", "N·m", np.full(3, 40.0 * k), "desired rate of change of L"),
            *(replace(f, scale=f.scale * k) if f.unit in wrench else f for f in self.task_fields),
        )

    def nominal_values(self) -> dict[str, np.ndarray]:
        """The task's scripted command (the paper's controller) at the current model state."""
        acc, rate = balance_command(self.robot, self.com_target(), self.balance_gains)
        return {"com_acceleration": acc, "angular_momentum_rate": rate, **self._nominal_task_values()}

    @property
    def nominal_is_standing_law(self) -> bool:
        """The nominal is :meth:`nominal_values`' standing law alone (Balance-v0): what the compiled
        closed loop of the residual mode evaluates itself."""
        standing = (type(self).nominal_values, type(self).com_target) == (DBFCEnv.nominal_values, DBFCEnv.com_target)
        return standing and not (self.task_fields or self.command_reads_state)

    def command_from_values(self, values: dict[str, np.ndarray]) -> Command:
        """The DBFC :class:`Command` for physical command-field ``values``."""
        return Command(values["com_acceleration"], values["angular_momentum_rate"], tasks=self._task_wrenches(values))

    def support_center(self) -> np.ndarray:
        """Centre of the sole frames [m] (controller model state), read-only."""
        # The observation, the reward, the info and the nominal command all ask for it: once a
        # model update.
        updates, center = self._support
        if updates != self.robot.updates:
            center = support_center(self.robot, self.sole_frames)
            center.flags.writeable = False
            self._support = (self.robot.updates, center)
        return center

    # ----------------------------------------------------------------------------------- pushes
    def push(self, force: np.ndarray, duration: float, body: str | None = None) -> None:
        """Apply a world-frame ``force`` [N] on ``body`` (torso by default) for ``duration`` [s] from now."""
        self.pushes.add(force, self.data.time, duration, body or self.push_body)

    # ----------------------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.plant.reset(self.keyframe)
        noise = self.np_random.normal(scale=self.reset_noise_scale, size=self.robot.na)
        self.data.qpos[7 : self.robot.nq] += noise
        mujoco.mj_forward(self.model, self.data)
        self.pushes.reset(self.data.time, self.np_random)
        self._reset_task()
        mujoco.mj_forward(self.model, self.data)
        self._model_current = False
        self._sense()
        self.actions.reset()
        info = step_info(self, np.zeros(3), diverged=False, fallen=False, tilt=self.torso_tilt())
        return self._observation(), info

    def step(self, action: np.ndarray):
        action = np.asarray(action, dtype=float)
        if action.shape != self.action_space.shape:
            raise InvalidCommandError(f"action must have shape {self.action_space.shape}, got {action.shape}")
        # One dot product is NaN/inf iff an entry is (or it overflows: the exact check then).
        if not math.isfinite(action @ action) and not np.isfinite(action).all():
            raise InvalidCommandError(f"action must be finite, got {action}")
        action = action.clip(-1.0, 1.0)
        values = self.values_from_action(action)
        diverged, push_force, applied = False, np.zeros(3), self._applied_ctrl
        applied[:] = 0.0
        # Only what must happen every physics step is in this loop (it dominates a torque step).
        # Where Python computes nothing between physics steps (torque mode, the dbfc modes' closed
        # loop), they run in one call over _steady_steps; the fall is checked after the last.
        substep = 0
        self._model_current = False  # the state may have been set since the last step
        while substep < self.n_substeps:
            push_force = self.pushes.apply(self.data)
            n = self._steady_steps(self.n_substeps - substep) if self.actions.spans_physics else 1
            try:
                n = self.actions.advance(values, substep, n, applied[substep : substep + n])
            except SimulationDivergedError:
                diverged = True
                break
            finally:
                self._model_current = False
            self._after_physics_step()
            substep += n
        fallen = not diverged and self.plant.has_fallen()
        self._sense()
        tilt = self.torso_tilt()
        terminated = diverged or fallen or tilt > self.tilt_limit
        info = step_info(self, push_force, diverged=diverged, fallen=fallen or tilt > self.tilt_limit, tilt=tilt)
        scaled = applied * self._inverse_ctrl_limit
        info["effort"] = float(np.vdot(scaled, scaled)) / scaled.size
        reward_terms = rewards.reward_terms(info, self._motion_reward(info), self._task_reward(info))
        info["reward_terms"] = reward_terms
        reward = float(sum(reward_terms.values()))
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, False, info

    # --------------------------------------------------------------------------- observation
    def torso_tilt(self) -> float:
        """Angle between the torso's z axis and the world vertical [rad]."""
        cos_tilt = float(self.data.xmat[self.torso_body, 8])  # R[2, 2]: z of the torso's z axis
        return math.acos(min(1.0, max(-1.0, cos_tilt)))

    def update_model(self, dynamics: bool = False) -> None:
        """Bring the controller's model to MjData's current state unless it is there already (the
        task's hooks, the next control step and the observation read it at one state; cleared
        whenever physics runs). ``dynamics``: M, N, J̇q̇ now (else a compiled model computes them
        when first read)."""
        if not self._model_current:
            update = self.robot.update_from_mujoco if dynamics else self.robot.update_kinematics_from_mujoco
            update(*self.robot_state())
            self._model_current = True

    def _sense(self) -> None:
        """Update the controller's model from the plant and take the plant's measurements (once an
        env step: the observation, the info and the reward read them)."""
        self.update_model()
        self.measurement = self._sensors(self)
        center = self.measurement.support_center
        center.flags.writeable = False
        self._support = (self.robot.updates, center)

    def _observation(self) -> np.ndarray:
        obs = np.empty(self.observation_space.shape, dtype=np.float32)
        shared = self.measurement.observation  # the layout's first terms
        obs[: shared.size] = shared
        for name, value in self._task_observation().items():
            obs[self.observation_layout[name]] = value
        return obs

    # -------------------------------------------------------------------------------- reward
    def _motion_reward(self, info: dict[str, Any]) -> dict[str, float]:
        """The reward for where the body goes: standing tasks keep the COM over the support."""
        return {"com_over_support": com_over_support(info["com"], self.support_center())}

    # -------------------------------------------------------------------------------- render
    def render(self):
        if self._renderer is None:
            return None
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
