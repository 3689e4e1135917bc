"""The shared base of the dbfc-gym environments: MuJoCo humanoid + DBFC layer + four action modes.

The simulation runs at ``physics_frequency`` (500 Hz by default: one DBFC solve per 2 ms physics
step) and the policy acts at ``control_frequency`` (50 Hz). Every task shares this class's
action modes, observation, pushes, model error, rendering and per-step info; a task adds its VMC
command fields, nominal (scripted) command, observation terms, reward and termination.

Action modes (``gym.make(id, action_mode=...)``); the action is always a flat ``Box(-1, 1)``,
clipped to that range, with NaN/inf rejected by a ``ValueError``:

- ``"dbfc"``: the DBFC command, absolute: C̈_des [m/s²], L̇_des [N·m] and the task's VMC fields.
- ``"dbfc_residual"``: the same fields added to the task's scripted nominal command (the paper's
  controller, re-evaluated every physics step); a zero action is the paper's controller.
- ``"torque"``: joint torques, scaled by the actuator limits [N·m].
- ``"pd"``: joint position targets around the standing pose [rad], tracked by a joint PD at the
  physics rate.

``env.unwrapped.action_layout`` maps every field name to an :class:`ActionField` (slice, unit,
scale, offset): physical = offset + scale * action[slice]. :meth:`DBFCEnv.action_from_values` and
:meth:`DBFCEnv.values_from_action` convert both ways.

Observation (the same in every action mode; ``env.unwrapped.observation_layout`` names the slices):
COM position relative to the centre of the feet [m] and velocity [m/s]; centroidal angular
momentum / mass [m²/s]; gravity direction in the torso frame [-] and torso angular velocity
[rad/s]; joint angles relative to the standing pose [rad] and velocities [rad/s]; measured foot
wrenches / (m g) [-]; the measured COP of each foot in its sole frame [m]; then task terms.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np

from dbfc_gym.dbfc.command import Command
from dbfc_gym.laws.feedback import angular_momentum_damping, com_pd
from dbfc_gym.dbfc.controller import ControlOutput, DBFCController
from dbfc_gym.errors import ConfigurationError, InvalidCommandError, SimulationDivergedError
from dbfc_gym.sim.plant import Plant, center_of_pressure
from dbfc_gym.model.robot import HUMANOID_XML, RobotModel

ACTION_MODES = ("dbfc", "dbfc_residual", "torque", "pd")


@dataclass(frozen=True)
class ActionField:
    """One named part of the action vector: physical = offset + scale * action[slice]."""

    slice: slice
    unit: str
    scale: np.ndarray
    offset: np.ndarray
    description: str


@dataclass(frozen=True)
class CommandField:
    """A physical DBFC command field of a task: name, unit, scale of one unit of action, meaning."""

    name: str
    unit: str
    scale: np.ndarray
    description: str


@dataclass
class Push:
    """A world-frame force [N] on ``body`` from ``start`` for ``duration`` [s] of simulated time."""

    force: np.ndarray
    start: float
    duration: float
    body: str = "torso"

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration


class DBFCEnv(gym.Env):
    """Base environment; see the module docstring. Task subclasses set the hooks below.

    Args:
        action_mode: one of ``ACTION_MODES``.
        control_frequency: policy rate [Hz] (50).
        physics_frequency: physics and DBFC rate [Hz] (500); a multiple of control_frequency.
        random_pushes: apply random horizontal pushes; their size, duration, interval and body
            are set by ``push_force`` (min, max) [N], ``push_duration`` [s], ``push_interval``
            (min, max) [s] between pushes and ``push_body``.
        mass_scale: model error: the plant's masses and inertias are multiplied by this (a float,
            or {body name: factor}); the controller's Pinocchio model is left untouched.
        reset_noise_scale: std of the joint-angle noise at reset [rad].
        solver: contact-QP solver of the DBFC layer (``"daqp"``, ``"clarabel"``).
        tilt_limit: torso tilt from upright that ends an episode [rad].
        pd_gain: PD-mode stiffness as a multiple of each joint's torque limit [1/rad]; the
            damping is ``pd_damping`` times the stiffness [s].
        render_mode: ``"rgb_array"`` (headless, MUJOCO_GL=egl) or ``"human"`` (needs a display).
        width, height: rendered image size [px].
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 50}
    task_fields: ClassVar[tuple[CommandField, ...]] = ()
    """The task's VMC command fields, after C̈_des and L̇_des."""
    default_push_body: ClassVar[str] = "torso"
    keyframe: ClassVar[str] = "stand"
    """MJCF keyframe of the initial state; its joint angles are q_des of eq (25) and the PD offset."""
    com_kp: ClassVar[float] = 40.0
    """K_p of the nominal COM PD (24) [1/s²]."""
    com_kd: ClassVar[float] = float(2.0 * np.sqrt(40.0))
    """K_d of the nominal COM PD (24) [1/s]."""
    angular_gain: ClassVar[float] = 5.0
    """K of L̇_des = -K L [1/s]."""

    def __init__(
        self,
        action_mode: str = "dbfc_residual",
        control_frequency: float = 50.0,
        physics_frequency: float = 500.0,
        random_pushes: bool = True,
        push_force: tuple[float, float] = (50.0, 150.0),
        push_duration: float = 0.1,
        push_interval: tuple[float, float] = (1.5, 3.0),
        push_body: str | None = None,
        mass_scale: float | dict[str, float] = 1.0,
        reset_noise_scale: float = 0.01,
        solver: str = "daqp",
        tilt_limit: float = 1.0,
        pd_gain: float = 5.0,
        pd_damping: float = 0.05,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
    ) -> None:
        if action_mode not in ACTION_MODES:
            raise ConfigurationError(f"unknown action_mode {action_mode!r}; choose one of {ACTION_MODES}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigurationError(f"unknown render_mode {render_mode!r}")
        substeps = physics_frequency / control_frequency
        if control_frequency <= 0 or abs(substeps - round(substeps)) > 1e-9 or substeps < 1:
            raise ConfigurationError("physics_frequency must be a positive multiple of control_frequency")
        self.action_mode = action_mode
        self.n_substeps = round(substeps)
        self.dt = 1.0 / control_frequency
        self.random_pushes = random_pushes
        self.push_force_range = tuple(push_force)
        self.push_duration = float(push_duration)
        self.push_interval = tuple(push_interval)
        self.push_body = push_body or self.default_push_body
        self.reset_noise_scale = float(reset_noise_scale)
        self.tilt_limit = float(tilt_limit)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(control_frequency)}

        spec = mujoco.MjSpec.from_file(str(HUMANOID_XML))
        self._edit_spec(spec)
        model = spec.compile()
        model.opt.timestep = 1.0 / physics_frequency
        self._apply_mass_scale(model, mass_scale)
        self.plant = Plant(model=model)
        self.robot = RobotModel()
        self._nominal_q = self.robot.keyframes[self.keyframe][7:].copy()
        self.dbfc = DBFCController(
            self.robot, solver=solver, default_posture=self._nominal_q, **self._controller_options()
        )
        self._torso = self.plant.model.body("torso").id
        self._pelvis = self.plant.model.body("pelvis").id
        self._sole_frames = [self.robot.frame_id(s.frame) for s in self.dbfc.contacts.values()]
        self._bind_plant()
        limit = self.robot.torque_limit
        self._pd_kp = pd_gain * limit
        self._pd_kd = pd_damping * self._pd_kp

        self.action_layout = self._build_action_layout()
        size = max(f.slice.stop for f in self.action_layout.values())
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(size,), dtype=np.float32)
        self.observation_layout = self._build_observation_layout()
        obs_size = max(s.stop for s in self.observation_layout.values())
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(obs_size,), dtype=np.float32)

        self._pushes: list[Push] = []
        self._next_random_push = np.inf
        self._renderer: mujoco.Renderer | None = None
        self._viewer = None
        self._camera = mujoco.MjvCamera()
        self._camera.trackbodyid = self._pelvis
        self._camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self._camera.distance, self._camera.azimuth, self._camera.elevation = 3.2, 120.0, -12.0
        self._width, self._height = width, height
        self._last_output: ControlOutput | None = None
        self._last_ctrl = np.zeros(self.plant.model.nu)
        self._measured = np.zeros((len(self._sole_frames), 6))

    # ----------------------------------------------------------------------- Gymnasium-style access
    @property
    def model(self) -> mujoco.MjModel:
        """The plant's MjModel (like Gymnasium's MujocoEnv)."""
        return self.plant.model

    @property
    def data(self) -> mujoco.MjData:
        """The plant's MjData (like Gymnasium's MujocoEnv)."""
        return self.plant.data

    def robot_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The humanoid's own (qpos, qvel): the first entries, before any task object's joints."""
        return self.data.qpos[: self.robot.nq], self.data.qvel[: self.robot.nv]

    # -------------------------------------------------------------------------------- task hooks
    def _edit_spec(self, spec: mujoco.MjSpec) -> None:
        """Add task objects to the plant's MJCF before compiling (the controller never sees them)."""

    def _bind_plant(self) -> None:
        """Look up the task objects' ids in the compiled plant (before the layouts are built)."""

    def _after_physics_step(self) -> None:
        """Advance task state (e.g. the COP integrator of eq 32) after every physics step."""

    def _reset_task(self) -> None:
        """Task state at reset (after the robot is placed)."""

    def _task_command(self, values: dict[str, np.ndarray]) -> tuple:
        """VMC TaskWrenches for the task fields' physical ``values``."""
        return ()

    def _nominal_task_values(self) -> dict[str, np.ndarray]:
        """The scripted controller's task-field values at the current model state."""
        return {}

    def _task_observation(self) -> dict[str, np.ndarray]:
        """Task observation terms by name (fixed sizes)."""
        return {}

    def _task_reward(self, info: dict[str, Any]) -> dict[str, float]:
        """Task reward terms by name (summed into the reward)."""
        return {}

    def com_target(self) -> np.ndarray:
        """C_des of the nominal COM PD (24) [m]: above the centre of the feet by default."""
        return np.array([*self._support_center()[:2], self._com_height])

    # ------------------------------------------------------------------------------ layouts
    def _command_fields(self) -> tuple[CommandField, ...]:
        return (
            CommandField("com_acceleration", "m/s²", np.array([4.0, 4.0, 3.0]), "desired COM acceleration C̈_des"),
            CommandField("angular_momentum_rate", "N·m", np.full(3, 40.0), "desired rate of change of L"),
            *self.task_fields,
        )

    def _build_action_layout(self) -> dict[str, ActionField]:
        layout: dict[str, ActionField] = {}
        if self.action_mode in ("dbfc", "dbfc_residual"):
            start = 0
            for f in self._command_fields():
                n = len(f.scale)
                desc = f.description + (
                    " (added to the scripted nominal)" if self.action_mode == "dbfc_residual" else ""
                )
                layout[f.name] = ActionField(slice(start, start + n), f.unit, f.scale, np.zeros(n), desc)
                start += n
        elif self.action_mode == "torque":
            limit = self.robot.torque_limit[self.robot.actuator_dofs]
            layout["joint_torque"] = ActionField(slice(0, len(limit)), "N·m", limit, np.zeros(len(limit)),
                                                 "joint torques in actuator order")  # fmt: skip
        else:
            nu = len(self.robot.actuator_dofs)
            layout["joint_position"] = ActionField(slice(0, nu), "rad", np.full(nu, 0.5),
                                                   self._nominal_q[self.robot.actuator_dofs],
                                                   "joint position targets in actuator order")  # fmt: skip
        return layout

    def _build_observation_layout(self) -> dict[str, slice]:
        sizes = {
            "com_position": 3,
            "com_velocity": 3,
            "angular_momentum": 3,
            "torso_gravity": 3,
            "torso_angular_velocity": 3,
            "joint_positions": self.robot.na,
            "joint_velocities": self.robot.na,
            "foot_wrenches": 6 * len(self._sole_frames),
            "foot_cops": 2 * len(self._sole_frames),
        }
        self.plant.reset(self.keyframe)
        self.robot.update_from_mujoco(*self.robot_state())
        self._com_height = float(self.robot.com[2])
        for name, value in self._task_observation().items():
            sizes[name] = len(value)
        layout, start = {}, 0
        for name, n in sizes.items():
            layout[name] = slice(start, start + n)
            start += n
        return layout

    def action_from_values(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """The normalised action for physical field ``values`` (missing fields: offset), unclipped."""
        action = np.zeros(self.action_space.shape, dtype=np.float32)
        for name, field in self.action_layout.items():
            if name in values:
                action[field.slice] = (np.asarray(values[name]) - field.offset) / field.scale
        return action

    def values_from_action(self, action: np.ndarray) -> dict[str, np.ndarray]:
        """Physical field values of a (clipped) normalised action."""
        return {n: f.offset + f.scale * action[f.slice] for n, f in self.action_layout.items()}

    def _controller_options(self) -> dict[str, Any]:
        """Extra keyword arguments of the task's :class:`DBFCController` (e.g. the gains of eq 25)."""
        return {}

    # ------------------------------------------------------------------------------- nominal
    def nominal_values(self) -> dict[str, np.ndarray]:
        """The task's scripted command (the paper's controller) at the current model state."""
        robot = self.robot
        values = {
            "com_acceleration": com_pd(robot.com, robot.com_velocity, self.com_target(), self.com_kp, self.com_kd),
            "angular_momentum_rate": angular_momentum_damping(robot.angular_momentum, self.angular_gain),
        }
        values.update(self._nominal_task_values())
        return values

    def command_from_values(self, values: dict[str, np.ndarray]) -> Command:
        """The DBFC :class:`Command` for physical command-field ``values``."""
        return Command(values["com_acceleration"], values["angular_momentum_rate"], tasks=self._task_command(values))

    # ----------------------------------------------------------------------------------- pushes
    def push(self, force: np.ndarray, duration: float, body: str | None = None) -> None:
        """Apply a world-frame ``force`` [N] on ``body`` (torso by default) for ``duration`` [s] from now."""
        force = np.asarray(force, dtype=float)
        if force.shape != (3,) or not np.all(np.isfinite(force)):
            raise InvalidCommandError(f"push force must be a finite 3-vector, got {force}")
        if not np.isfinite(duration) or duration <= 0:
            raise InvalidCommandError(f"push duration must be positive, got {duration}")
        body = body or self.push_body
        self.model.body(body)  # raises KeyError for an unknown body before anything is scheduled
        self._pushes.append(Push(force, self.data.time, float(duration), body))

    def _schedule_random_push(self) -> None:
        lo, hi = self.push_interval
        self._next_random_push = self.data.time + self.np_random.uniform(lo, hi)

    def _apply_pushes(self) -> np.ndarray:
        t = self.data.time
        if self.random_pushes and t >= self._next_random_push:
            angle = self.np_random.uniform(-np.pi, np.pi)
            magnitude = self.np_random.uniform(*self.push_force_range)
            force = magnitude * np.array([np.cos(angle), np.sin(angle), 0.0])
            self._pushes.append(Push(force, t, self.push_duration, self.push_body))
            self._schedule_random_push()
        self.data.xfrc_applied[:] = 0.0
        total = np.zeros(3)
        for push in self._pushes:
            if push.active(t):
                self.data.xfrc_applied[self.model.body(push.body).id, 0:3] += push.force
                total += push.force
        self._pushes = [p for p in self._pushes if t < p.start + p.duration]
        return total

    # ----------------------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.plant.reset(self.keyframe)
        noise = self.np_random.normal(scale=self.reset_noise_scale, size=self.robot.na)
        self.data.qpos[7 : self.robot.nq] += noise
        mujoco.mj_forward(self.model, self.data)
        self._pushes = []
        self._next_random_push = np.inf
        if self.random_pushes:
            self._schedule_random_push()
        self._reset_task()
        mujoco.mj_forward(self.model, self.data)
        self.robot.update_from_mujoco(*self.robot_state())
        self._measured = self.plant.foot_wrenches()
        self._last_output = None
        self._last_ctrl[:] = 0.0
        info = self._info(np.zeros(3), diverged=False, fallen=False)
        return self._observation(), info

    def step(self, action: np.ndarray):
        action = np.asarray(action, dtype=float)
        if action.shape != self.action_space.shape:
            raise InvalidCommandError(f"action must have shape {self.action_space.shape}, got {action.shape}")
        if not np.all(np.isfinite(action)):
            raise InvalidCommandError(f"action must be finite, got {action}")
        action = np.clip(action, -1.0, 1.0)
        values = self.values_from_action(action)
        diverged = fallen = False
        push_force = np.zeros(3)
        effort = 0.0
        for _ in range(self.n_substeps):
            ctrl = self._control(values)
            push_force = self._apply_pushes()
            try:
                self.plant.step(ctrl)
            except SimulationDivergedError:
                diverged = True
                break
            self._after_physics_step()
            effort += float(np.mean((ctrl / self.robot.torque_limit[self.robot.actuator_dofs]) ** 2))
            if self.plant.has_fallen():
                fallen = True
                break
        self.robot.update_from_mujoco(*self.robot_state())
        self._measured = self.plant.foot_wrenches()
        tilt = self.torso_tilt()
        terminated = diverged or fallen or tilt > self.tilt_limit
        info = self._info(push_force, diverged=diverged, fallen=fallen or tilt > self.tilt_limit)
        info["effort"] = effort / self.n_substeps
        reward_terms = self._reward_terms(info)
        info["reward_terms"] = reward_terms
        reward = float(sum(reward_terms.values()))
        if self.render_mode == "human":
            self.render()
        return self._observation(), reward, terminated, False, info

    def _control(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """Actuator torques for one physics step from the action's field values."""
        if self.action_mode == "torque":
            ctrl = values["joint_torque"]
        elif self.action_mode == "pd":
            dofs = self.robot.actuator_dofs
            q, qd = self.data.qpos[7 : self.robot.nq][dofs], self.data.qvel[6 : self.robot.nv][dofs]
            kp, kd = self._pd_kp[dofs], self._pd_kd[dofs]
            limit = self.robot.torque_limit[dofs]
            ctrl = np.clip(kp * (values["joint_position"] - q) - kd * qd, -limit, limit)
        else:
            self.dbfc.update(*self.robot_state())
            if self.action_mode == "dbfc_residual":
                nominal = self.nominal_values()
                values = {name: nominal[name] + values[name] for name in values}
            out = self.dbfc.solve(self.command_from_values(values))
            self._last_output = out
            ctrl = out.ctrl
        self._last_ctrl = ctrl
        return ctrl

    # --------------------------------------------------------------------------- observation
    def _support_center(self) -> np.ndarray:
        """Centre of the sole sites [m] (controller model state)."""
        total = np.zeros(3)
        for frame in self._sole_frames:
            total += self.robot.frame_position(frame)
        return total / len(self._sole_frames)

    def torso_tilt(self) -> float:
        """Angle between the torso's z axis and the world vertical [rad]."""
        z = self.data.xmat[self._torso].reshape(3, 3)[:, 2]
        return float(np.arccos(np.clip(z[2], -1.0, 1.0)))

    def measured_cops(self, wrenches: np.ndarray) -> np.ndarray:
        """COP per foot in world coordinates [m]; a foot without contact (F_z < 1 N) reports its sole
        centre, so that info stays NaN-free (comparable for determinism checks)."""
        return self._cops(wrenches)

    def _cops(self, wrenches: np.ndarray) -> np.ndarray:
        soles = self.plant.sole_positions()
        cops = np.array([center_of_pressure(w, p) for w, p in zip(wrenches, soles, strict=True)])
        return np.where(np.isnan(cops), soles, cops)

    def _observation(self) -> np.ndarray:
        robot, data = self.robot, self.data
        R_torso = data.xmat[self._torso].reshape(3, 3)
        torso_omega = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, data, mujoco.mjtObj.mjOBJ_BODY, self._torso, torso_omega, 1)
        wrenches = self._measured
        weight = robot.mass * 9.81
        cops = []
        for wrench, frame in zip(wrenches, self._sole_frames, strict=True):
            local = np.zeros(2)
            if wrench[2] > 1.0:
                R = robot.frame_rotation(frame)
                m_local = R.T @ wrench[3:6]
                local = np.array([-m_local[1], m_local[0]]) / wrench[2]
            cops.append(local)
        parts = {
            "com_position": robot.com - self._support_center(),
            "com_velocity": robot.com_velocity,
            "angular_momentum": robot.angular_momentum / robot.mass,
            "torso_gravity": R_torso.T @ np.array([0.0, 0.0, -1.0]),
            "torso_angular_velocity": torso_omega[0:3],
            "joint_positions": robot.joint_positions - self._nominal_q,
            "joint_velocities": robot.joint_velocities,
            "foot_wrenches": wrenches.ravel() / weight,
            "foot_cops": np.concatenate(cops),
            **self._task_observation(),
        }
        obs = np.empty(self.observation_space.shape, dtype=np.float32)
        for name, value in parts.items():
            obs[self.observation_layout[name]] = value
        return obs

    def _info(self, push_force: np.ndarray, diverged: bool, fallen: bool) -> dict[str, Any]:
        measured = self._measured
        out = self._last_output
        desired = np.zeros_like(measured)  # per foot, zero for a foot not in support (in swing)
        if out is not None:
            names = list(self.dbfc.contacts)
            for name, wrench in zip(out.contact_names, out.contact.wrenches, strict=True):
                desired[names.index(name)] = wrench
        return {
            "desired_wrenches": desired,
            "measured_wrenches": measured,
            "foot_contact": measured[:, 2] > 1.0,
            "desired_cops": self._cops(desired),
            "measured_cops": self._cops(measured),
            "qp_path": out.contact.path.value if out is not None else "none",
            "qp_status": out.contact.status if out is not None else "none",
            "qp_residual": out.contact.residual if out is not None else 0.0,
            "n_clipped": out.n_clipped if out is not None else 0,
            "push_force": push_force,
            "com": self.robot.com.copy(),
            "com_target": self.com_target(),
            "torso_tilt": self.torso_tilt(),
            "diverged": diverged,
            "fallen": fallen,
            "time": float(self.data.time),
        }

    # -------------------------------------------------------------------------------- reward
    def _motion_reward(self, info: dict[str, Any]) -> dict[str, float]:
        """The reward for where the body goes: standing tasks keep the COM over the support."""
        com_error = np.linalg.norm(info["com"][:2] - self._support_center()[:2])
        return {"com_over_support": 0.5 * float(np.exp(-((com_error / 0.05) ** 2)))}

    def _reward_terms(self, info: dict[str, Any]) -> dict[str, float]:
        """alive 1, :meth:`_motion_reward`, uprightness, effort, the task's terms; -10 on a fall or
        divergence."""
        terms = {
            "alive": 1.0,
            **self._motion_reward(info),
            "upright": 0.5 * float(np.exp(-((info["torso_tilt"] / 0.2) ** 2))),
            "effort": -0.1 * info.get("effort", 0.0),
            **self._task_reward(info),
        }
        if info["fallen"] or info["diverged"]:
            terms["fall"] = -10.0
        return terms

    # -------------------------------------------------------------------------------- render
    def render(self):
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                self._renderer = mujoco.Renderer(self.model, self._height, self._width)
            self._renderer.update_scene(self.data, self._camera)
            return self._renderer.render()
        if self.render_mode == "human":
            if self._viewer is None:
                from mujoco import viewer  # needs a display: imported only for render_mode="human"

                self._viewer = viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    # ------------------------------------------------------------------------------ helpers
    @staticmethod
    def _apply_mass_scale(model: mujoco.MjModel, mass_scale: float | dict[str, float]) -> None:
        scales = mass_scale if isinstance(mass_scale, dict) else {None: mass_scale}
        for name, factor in scales.items():
            if not np.isfinite(factor) or factor <= 0:
                raise ConfigurationError(f"mass_scale must be positive, got {factor}")
            ids = range(1, model.nbody) if name is None else [model.body(name).id]
            for i in ids:
                model.body_mass[i] *= factor
                model.body_inertia[i] *= factor
