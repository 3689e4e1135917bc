"""Action modes: one class per action space (robosuite's controllers), each owning its layout and
its action -> actuator-torque map.

Every mode sees the same flat ``Box(-1, 1)`` action, named by its :attr:`ActionMode.layout`
(physical = offset + scale * action[slice]):

- :class:`DBFCMode` (``"dbfc"``): the DBFC command, absolute: C̈_des [m/s²], L̇_des [N·m] and the
  task's VMC fields;
- :class:`DBFCResidualMode` (``"dbfc_residual"``): the same fields added to the task's scripted
  nominal command, re-evaluated every physics step; a zero action is the paper's controller;
- :class:`TorqueMode` (``"torque"``): joint torques scaled by the actuator limits [N·m];
- :class:`PDMode` (``"pd"``): joint position targets around the standing pose [rad], tracked by a
  joint PD at the physics rate.

A mode also knows its scripted action (:meth:`ActionMode.scripted_action`): what the paper's
controller looks like in that action space (used by :mod:`agents.scripted`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from dbfc_gym.dbfc.command import Command
from dbfc_gym.dbfc.controller import ControlOutput
from dbfc_gym.dbfc.native_step import ClosedLoop
from dbfc_gym.errors import ConfigurationError
from dbfc_gym.model.native import native_module
from dbfc_gym.sim.plant import DIVERGENCE_WARNINGS, mujoco_function_address

if TYPE_CHECKING:
    from envs.base import DBFCEnv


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
    """A physical DBFC command field of a task: name, unit, scale of one unit of action, meaning,
    and the value of a zero action in the absolute ``dbfc`` mode (``offset``; a residual is always
    centred on the scripted nominal)."""

    name: str
    unit: str
    scale: np.ndarray
    description: str
    offset: np.ndarray | None = None


class ActionMode:
    """How a normalised action drives the robot; subclasses set :attr:`name` and the hooks.

    Args:
        env: the environment (its plant, controller and task).
    """

    name: ClassVar[str]
    holds_control: ClassVar[bool] = False
    """The ctrl is the action's alone, the same every physics step of a policy step."""
    commands: ClassVar[bool] = False
    """The action is the task's command fields (so some may be held, ``held_fields``)."""

    def __init__(self, env: DBFCEnv) -> None:
        self.env = env
        if env.held_fields and not self.commands:
            raise ConfigurationError(f"held_fields are command fields of the dbfc modes, not of {self.name!r}")
        self.layout: dict[str, ActionField] = self._layout()
        self.size = max(f.slice.stop for f in self.layout.values())

    def _layout(self) -> dict[str, ActionField]:
        raise NotImplementedError

    def control(self, values: dict[str, np.ndarray], substep: int = 0) -> np.ndarray:
        """Actuator torques [N·m] for physics step ``substep`` of the policy step from the action's
        physical field ``values``."""
        raise NotImplementedError

    @property
    def spans_physics(self) -> bool:
        """:meth:`advance` may run several physics steps in one call: nothing Python computes
        changes between them (the env then runs up to the next push event at once)."""
        return self.holds_control

    def advance(self, values: dict[str, np.ndarray], substep: int, n: int, applied: np.ndarray) -> int:
        """Run physics steps ``substep`` ... ``substep + n - 1`` of the policy step under the action's
        ``values``, each one's ctrl into ``applied[:n]``; returns how many ran (fewer than ``n``
        where the task asked to take over, e.g. a step triggered in the closed loop).

        Raises:
            SimulationDivergedError: MuJoCo flagged a divergence.
        """
        ctrl = self.control(values, substep)
        applied[:n] = ctrl
        self.env.plant.step(ctrl, n, self.env._physics_feedback())
        return n

    def scripted_action(self) -> np.ndarray:
        """The task's scripted controller expressed as an action of this mode (unclipped)."""
        return np.zeros(self.size, dtype=np.float32)

    def reset(self) -> None:
        """Forget per-episode state (the last command applied)."""

    # ------------------------------------------------------------------------- conversions
    def action_from_values(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """The normalised action for physical field ``values`` (missing fields: offset), unclipped."""
        action = np.zeros(self.size, dtype=np.float32)
        for name, field in self.layout.items():
            if name in values:
                action[field.slice] = (np.asarray(values[name]) - field.offset) / field.scale
        return action

    def values_from_action(self, action: np.ndarray) -> dict[str, np.ndarray]:
        """Physical field values of a (clipped) normalised action."""
        return {n: f.offset + f.scale * action[f.slice] for n, f in self.layout.items()}


class DBFCMode(ActionMode):
    """The DBFC command, absolute (module docstring). :attr:`last_output` holds the last control
    step's :class:`ControlOutput`, :attr:`last_values` the command fields it executed.

    On the native backend the physics steps of a policy step whose command reads no state run in
    :attr:`closed_loop` (:class:`~dbfc_gym.dbfc.native_step.ClosedLoop`: controller and mj_step
    in C++, the same trajectory as the Python loop), and so do a tracking task's
    (``tracks_in_closed_loop``: the walker's references sampled per stretch, its feedback laws in
    C++), and so does a command the task compiles while it can (``_compiles_command``, e.g.
    Recover-v0 standing); None where it is not available.
    """

    name = "dbfc"
    commands = True
    _description_suffix = ""
    _residual = False

    def __init__(self, env: DBFCEnv) -> None:
        super().__init__(env)
        self.last_output: ControlOutput | None = None
        self._last_values: dict[str, np.ndarray] | None = None
        self._loop_values: tuple[object, object] | None = None
        """The closed loop's (run, nominal) whose executed fields :attr:`last_values` reads, when asked."""
        self._values_in: dict[str, np.ndarray] | None = None
        self._last_command: Command | None = None
        self.closed_loop: ClosedLoop | None = None
        address = mujoco_function_address()
        if env.dbfc.backend == "native" and address is not None:
            plant = env.plant
            halves = None
            if env.overlap_physics:  # the two halves of mj_step (ClosedLoop's overlap_addresses)
                halves = (mujoco_function_address("mj_step1"), mujoco_function_address("mj_step2"))
            self.closed_loop = ClosedLoop(
                env.dbfc, plant.model, plant.data, *env.robot_state(), address, DIVERGENCE_WARNINGS,
                mujoco_function_address("mj_rnePostConstraint") or 0,
                mujoco_function_address("mju_transformSpatial") or 0, halves,
            )  # fmt: skip
        elif env.overlap_physics:
            warnings.warn("overlap_physics runs in the native backend's closed loop: off here", stacklevel=2)

    def _layout(self) -> dict[str, ActionField]:
        fields = self.env.command_fields()
        held, names = set(self.env.held_fields), {f.name for f in fields}
        if unknown := held - names:
            raise ConfigurationError(f"held_fields {sorted(unknown)} are not command fields of this task")
        if held >= names:
            raise ConfigurationError("held_fields leave no command field in the action")
        layout, start = {}, 0
        self._held: dict[str, np.ndarray] = {}
        """The values of the held fields: a zero action's."""
        for f in fields:
            n = len(f.scale)
            desc = f.description + self._description_suffix
            offset = np.zeros(n) if f.offset is None or self._residual else np.asarray(f.offset, dtype=float)
            if f.name in held:
                self._held[f.name] = offset
                continue
            layout[f.name] = ActionField(slice(start, start + n), f.unit, f.scale, offset, desc)
            start += n
        return layout

    def values_from_action(self, action: np.ndarray) -> dict[str, np.ndarray]:
        values = super().values_from_action(action)
        values.update({name: value.copy() for name, value in self._held.items()})
        return values

    @property
    def last_values(self) -> dict[str, np.ndarray] | None:
        """The command fields the last control step executed."""
        if self._loop_values is not None:  # read from the loop's result once asked (few steps ask)
            run, nominal = self._loop_values
            self._loop_values = None
            self._last_values = {
                "com_acceleration": run.com_acceleration,
                "angular_momentum_rate": run.angular_momentum_rate,
                **self.env._closed_loop_task_values(nominal),
            }
        return self._last_values

    @last_values.setter
    def last_values(self, values: dict[str, np.ndarray] | None) -> None:
        self._last_values, self._loop_values = values, None

    def reset(self) -> None:
        self.last_output = None
        self.last_values = None
        self._values_in = None

    def _command_values(self, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return values

    def control(self, values: dict[str, np.ndarray], substep: int = 0) -> np.ndarray:
        env = self.env
        if substep % env.dbfc_every and self.last_output is not None:
            return self.last_output.ctrl  # held between DBFC solves (dbfc_frequency)
        env.update_model(dynamics=True)
        self.last_output = env.dbfc.solve(self._command(values))
        return self.last_output.ctrl

    @property
    def spans_physics(self) -> bool:
        env = self.env
        return self.closed_loop is not None and (
            env.tracks_in_closed_loop or env._compiles_command() or not (self._residual or env.command_reads_state)
        )

    def advance(self, values: dict[str, np.ndarray], substep: int, n: int, applied: np.ndarray) -> int:
        if not self.spans_physics:
            return super().advance(values, substep, n, applied)
        env, loop = self.env, self.closed_loop
        if env.tracks_in_closed_loop:
            rows = loop.solve_steps(n, env.dbfc_every, substep, self.last_output)
            command, nominal = env.tracking_command(values, rows, self._residual, loop, n)
        elif env._compiles_command():
            command, nominal = self._command(values), env._closed_loop_nominal(loop, self._residual, values)
        else:
            command, nominal = self._command(values), self._loop_nominal()
        run = loop.run(command, n, env.dbfc_every, substep, self.last_output, applied, nominal, env._physics_feedback())
        self.last_output = run.output
        if self._residual or (env.tracks_in_closed_loop and nominal is not None):  # what the loop executed last
            self._loop_values = (run, nominal)  # both stay as the loop left them until its next run
        if run.diverged:
            env.plant.check_divergence()
        return run.steps

    def _loop_nominal(self) -> object | None:
        """What the closed loop adds the command to (None: nothing, the command is absolute)."""
        return None

    def _command(self, values: dict[str, np.ndarray]) -> Command:
        """The Command of this control step. The action's ``values`` are one dict a policy step:
        where neither the command fields (a residual adds the state's nominal) nor the env's
        command read the state, the Command is built once for the policy step."""
        if values is self._values_in and not (self._residual or self.env.command_reads_state):
            return self._last_command
        self._values_in = values
        self.last_values = self._command_values(values)
        self._last_command = self.env.command_from_values(self.last_values)
        return self._last_command

    def scripted_action(self) -> np.ndarray:
        env = self.env
        env.dbfc.update(*env.robot_state())
        return self.action_from_values(env.nominal_values())


class DBFCResidualMode(DBFCMode):
    """The DBFC command as a residual on the task's scripted nominal (module docstring)."""

    name = "dbfc_residual"
    _description_suffix = " (added to the scripted nominal)"
    _residual = True
    _residual_command: tuple[dict[str, np.ndarray], Command] | None = None
    """The closed loop's command of the residual alone, and the action values it was built from."""

    def _command_values(self, values: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        nominal = self.env.nominal_values()
        return {name: nominal[name] + values[name] for name in values}

    @property
    def spans_physics(self) -> bool:
        # The closed loop evaluates the standing law, the task's tracking law or a task's compiled
        # command (Recover-v0 standing, Posture-v0) in C++; any other nominal runs in Python every
        # physics step.
        env = self.env
        return self.closed_loop is not None and (
            env.nominal_is_standing_law or env.tracks_in_closed_loop or env._compiles_command()
        )

    def _command(self, values: dict[str, np.ndarray]) -> Command:
        if not self.spans_physics:
            return super()._command(values)
        # The residual alone: the closed loop adds the nominal at every DBFC step. Its own cache:
        # within a policy step the Python path (a Recover-v0 step) may have built the whole command.
        held = self._residual_command
        if held is None or held[0] is not values:
            held = self._residual_command = (values, self.env.command_from_values(values))
        return held[1]

    def reset(self) -> None:
        super().reset()
        self._residual_command = None

    def _loop_nominal(self, torso: tuple | None = None) -> object:
        env = self.env
        gains = env.balance_gains
        return self.closed_loop.balance_nominal(
            gains.com_kp, gains.com_kd, gains.angular_gain, env.com_height, env.sole_frames, torso
        )

    def scripted_action(self) -> np.ndarray:
        return np.zeros(self.size, dtype=np.float32)


class TorqueMode(ActionMode):
    """Joint torques in actuator order, scaled by the actuator limits."""

    name = "torque"
    holds_control = True

    def _layout(self) -> dict[str, ActionField]:
        robot = self.env.robot
        limit = robot.torque_limit[robot.actuator_dofs]
        return {
            "joint_torque": ActionField(
                slice(0, len(limit)), "N·m", limit, np.zeros(len(limit)), "joint torques in actuator order"
            )
        }

    def control(self, values: dict[str, np.ndarray], substep: int = 0) -> np.ndarray:
        return values["joint_torque"]

    def scripted_action(self) -> np.ndarray:
        """The DBFC torques of the nominal command at this state, held for the policy step (so
        weaker than DBFC at the physics rate)."""
        env = self.env
        env.dbfc.update(*env.robot_state())
        out = env.dbfc.solve(env.command_from_values(env.nominal_values()))
        return self.action_from_values({"joint_torque": out.ctrl})


class PDMode(ActionMode):
    """Joint position targets around the standing pose (±0.5 rad), PD at the physics rate with
    stiffness ``pd_gain`` x each joint's torque limit and damping ``pd_damping`` x the stiffness;
    the scripted action (zero) holds the standing pose. On the native backend the law runs in C++
    between the physics steps (``dbfc_native.PdLaw`` in ``run_physics``, the same operations as
    :meth:`control`, the reference), so they run in one call."""

    name = "pd"

    def __init__(self, env: DBFCEnv) -> None:
        super().__init__(env)
        robot = env.robot
        dofs = robot.actuator_dofs
        limit = robot.torque_limit
        self._kp = (env.pd_gain * limit)[dofs]
        self._kd = (env.pd_damping * (env.pd_gain * limit))[dofs]
        self._limit = limit[dofs]
        self._dofs = dofs
        self.compiled: object | None = None
        """The compiled law (None: the Python loop calls :meth:`control` every physics step)."""
        if robot.backend == "native" and mujoco_function_address() is not None:
            self.compiled = native_module().PdLaw(
                self._kp, self._kd, self._limit, [7 + int(i) for i in dofs], [6 + int(i) for i in dofs]
            )

    def _layout(self) -> dict[str, ActionField]:
        env = self.env
        nu = len(env.robot.actuator_dofs)
        return {
            "joint_position": ActionField(
                slice(0, nu), "rad", np.full(nu, 0.5), env.nominal_joint_positions[env.robot.actuator_dofs],
                "joint position targets in actuator order",
            )
        }  # fmt: skip

    def control(self, values: dict[str, np.ndarray], substep: int = 0) -> np.ndarray:
        qpos, qvel = self.env.robot_state()
        q, qd = qpos[7:][self._dofs], qvel[6:][self._dofs]
        return np.clip(self._kp * (values["joint_position"] - q) - self._kd * qd, -self._limit, self._limit)

    @property
    def spans_physics(self) -> bool:
        return self.compiled is not None

    def advance(self, values: dict[str, np.ndarray], substep: int, n: int, applied: np.ndarray) -> int:
        if self.compiled is None:
            return super().advance(values, substep, n, applied)
        env = self.env
        env.plant.step_pd(self.compiled, values["joint_position"], n, applied[:n], env._physics_feedback())
        return n


ACTION_MODE_CLASSES: dict[str, type[ActionMode]] = {m.name: m for m in (DBFCMode, DBFCResidualMode, TorqueMode, PDMode)}
"""Action-mode classes by name (``gym.make(id, action_mode=name)``)."""


ACTION_MODES: tuple[str, ...] = tuple(ACTION_MODE_CLASSES)
"""The action-mode names."""


def make_action_mode(name: str, env: DBFCEnv) -> ActionMode:
    """The action mode called ``name`` for ``env``; ConfigurationError for an unknown name."""
    try:
        cls = ACTION_MODE_CLASSES[name]
    except KeyError:
        raise ConfigurationError(f"unknown action_mode {name!r}; choose one of {ACTION_MODES}") from None
    return cls(env)
