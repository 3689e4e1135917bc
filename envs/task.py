"""The task interface of :class:`envs.base.DBFCEnv`: what a task file declares and overrides,
each with its neutral default (a task without any of them is Balance-v0).

- ``task_fields``: the VMC command fields after C̈_des and L̇_des; ``task_observation_sizes``:
  name -> size of the task's observation terms; ``holds_object``, ``command_reads_state``,
  ``tracks_in_closed_loop`` (with a ``tracking_command``: see Walk-v0);
- :meth:`~TaskHooks._edit_scene` (plant-only objects), :meth:`~TaskHooks._bind_task` (their ids,
  task state), :meth:`~TaskHooks._reset_task`, :meth:`~TaskHooks._after_physics_step` with
  :meth:`~TaskHooks._physics_feedback` (its per-physics-step state in C++, see Lift-v0);
- :meth:`~TaskHooks._nominal_task_values` (the scripted VMC law), :meth:`~TaskHooks._task_wrenches`
  (command fields -> TaskWrenches); :meth:`~TaskHooks._compiles_command` with
  :meth:`~TaskHooks._closed_loop_nominal` (the command in C++, see Recover-v0);
- :meth:`~TaskHooks._task_observation`, :meth:`~TaskHooks._task_reward`,
  :meth:`~TaskHooks._task_info`, :meth:`~TaskHooks._controller_options`.
"""

from __future__ import annotations

from typing import Any, ClassVar

import mujoco
import numpy as np

from dbfc_gym.dbfc.command import TaskWrench
from dbfc_gym.dbfc.native_step import ClosedLoop
from dbfc_gym.model.robots import RobotSpec
from envs.actions import CommandField


class TaskHooks:
    """The neutral task (module docstring); :class:`envs.base.DBFCEnv` derives from it."""

    task_fields: ClassVar[tuple[CommandField, ...]] = ()
    """The task's VMC command fields, after C̈_des and L̇_des (scales for the humanoid)."""
    task_observation_sizes: ClassVar[dict[str, int]] = {}
    """The task's observation terms (name -> size), after the shared ones."""
    holds_object: ClassVar[bool] = False
    """Start from the robot's lifting keyframe (both hands in front) instead of its standing one."""
    tracks_in_closed_loop: ClassVar[bool] = False
    """The dbfc modes' closed loop runs the command itself, from the task's ``tracking_command``."""
    command_reads_state: ClassVar[bool] = False
    """Whether :meth:`command_from_values` reads the state or the time (a walker's contact phase,
    swing feet, posture tasks) besides the values; where it does not, the absolute ``dbfc`` mode
    builds the :class:`Command` once a policy step."""

    def _edit_scene(self, scene: mujoco.MjSpec, robot: RobotSpec) -> None:
        """Add task objects to the plant's MJCF of ``robot`` before compiling (the controller never
        sees them)."""

    def _bind_task(self) -> None:
        """Task state and the task objects' ids in the compiled plant (plant, robot and DBFC layer
        exist; the plant is at the keyframe)."""

    def _after_physics_step(self) -> None:
        """Advance task state (e.g. the COP integrator of eq 32) after every physics step, or after
        the last of the steps that ran in one call (where :meth:`_physics_feedback` moves it)."""

    def _physics_feedback(self) -> object | None:
        """The task state that moves after every physics step, in C++ (a ``dbfc_native.CopFeedback``,
        Lift-v0), for every physics step the env takes to update; None: no such state."""
        return None

    def _reset_task(self) -> None:
        """Task state at reset (after the robot is placed)."""

    def _compiles_command(self) -> bool:
        """Whether :meth:`_closed_loop_nominal` can run the command in C++ now (see Recover-v0)."""
        return False

    def _closed_loop_nominal(self, loop: ClosedLoop, residual: bool, values: dict[str, np.ndarray]) -> object | None:
        """The dbfc modes' closed loop's nominal for a command that reads the state (where
        :meth:`_compiles_command`): ``values`` are the action's fields, a residual or the command."""
        raise NotImplementedError

    def _closed_loop_task_values(self, nominal: object | None) -> dict[str, np.ndarray]:
        """The task fields the closed loop's residual command executed last (from its nominal)."""
        return {}

    def _task_wrenches(self, values: dict[str, np.ndarray]) -> tuple[TaskWrench, ...]:
        """VMC TaskWrenches for the task fields' physical ``values``."""
        return ()

    def _nominal_task_values(self) -> dict[str, np.ndarray]:
        """The scripted controller's task-field values at the current model state."""
        return {}

    def _task_observation(self) -> dict[str, np.ndarray]:
        """Task observation terms by name (sizes as declared in ``task_observation_sizes``)."""
        return {}

    def _task_reward(self, info: dict[str, Any]) -> dict[str, float]:
        """Task reward terms by name (summed into the reward)."""
        return {}

    def _task_info(self) -> dict[str, Any]:
        """Task entries of ``info``."""
        return {}

    def _controller_options(self) -> dict[str, Any]:
        """Extra keyword arguments of the task's :class:`DBFCController` (e.g. the gains of eq 25)."""
        return {}
