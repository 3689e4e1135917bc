"""Recover-v0: push recovery beyond the ankle, with protective steps in the action space.

Balance-v0's pushes, reward and termination, but the robot may step. In the DBFC modes the action
adds three step fields to C̈_des and L̇_des (``env.unwrapped.action_layout`` documents them):

- ``step_trigger`` (1) [-]: a step starts when it is > 0 and no step is in progress (held > 0,
  the robot keeps stepping; several steps per episode are allowed);
- ``step_target`` (2) [m, scale 0.3]: the footstep (x, y) relative to the current capture point
  ξ = C + Ċ/ω, world axes;
- ``step_duration`` (1) [s, scale 0.15]: the swing time (0.35 s at a zero ``dbfc`` action; clamped
  to [0.2, 0.6] s).

The swing foot is chosen by rule: the foot on the side of the target (more than 3 cm sideways of
the centre of the feet, heading frame), else the less loaded one. The step itself runs on the
walking stack (:class:`~dbfc_gym.walking.stepping.RecoveryStepper`): weight transfer off the
foot, a minimum-jerk swing through eq (35), touchdown with ground search, weight transfer back;
after touchdown double-support balance resumes over the new feet.

The scripted nominal (``dbfc_residual`` with a zero action; ``agents.scripted``) is capture-point
stepping (Pratt 2006, Koolen 2012): step when ξ has left the support polygon (shrunk by the COP
margin) or will within the step time, at ξ predicted at touchdown plus a margin; balance with the
capture-point law (:mod:`dbfc_gym.laws.capture_point`) before and after, C_des held between the
stance foot and the target during a step.

Observation: the base observation plus ``capture_point`` (2): ξ relative to the centre of the
feet [m]; ``step_phase`` (4): one-hot standing / shifting / swinging / settling; ``step_target``
(2): the current step's target relative to the COM [m] (zero when standing).

Reward and termination: as Balance-v0. ``info`` adds ``step_phase``, ``steps_taken``,
``capture_point`` (world [m]) and ``landing_errors`` (each touchdown's distance from its target
[m]).

Kwargs: those of :class:`envs.base.DBFCEnv` (random pushes on, as Balance-v0), plus ``stepping``: a
:class:`~dbfc_gym.walking.stepping.StepParameters` or a dict of its fields, ``step_margin`` [m]
(0.05: how far past the predicted capture point the scripted step lands) and
``step_time`` [s] (0.35: the scripted steps' duration).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from dbfc_gym.dbfc.command import Command, TaskWrench
from dbfc_gym.laws.capture_point import capture_point, closest_point, inside, lipm_frequency, robot_support_polygon
from dbfc_gym.laws.feedback import torso_posture_pd
from dbfc_gym.spatial import yaw_of, yaw_rotation
from dbfc_gym.walking.gait import mean_angle
from dbfc_gym.walking.stepping import RecoveryStepper, StepParameters, StepPhase
from envs.actions import CommandField
from envs.balance import BalanceEnv

PHASES = tuple(StepPhase)


class RecoverEnv(BalanceEnv):
    """Standing push recovery with protective steps (see the module docstring)."""

    task_fields = (
        CommandField("step_trigger", "-", np.array([1.0]), "start a step when > 0 (none in progress)"),
        CommandField("step_target", "m", np.full(2, 0.3), "footstep (x, y) relative to the capture point"),
        CommandField("step_duration", "s", np.array([0.15]), "swing time of the step", np.array([0.35])),
    )
    task_observation_sizes: ClassVar[dict[str, int]] = {"capture_point": 2, "step_phase": 4, "step_target": 2}

    def __init__(
        self,
        stepping: StepParameters | dict[str, Any] | None = None,
        step_margin: float = 0.05,
        step_time: float = 0.35,
        trigger_margin: float = 0.02,
        **kwargs: Any,
    ) -> None:
        self.step_params = stepping if isinstance(stepping, StepParameters) else StepParameters(**(stepping or {}))
        self.step_margin, self.step_time = float(step_margin), float(step_time)
        self.trigger_margin = float(trigger_margin)
        super().__init__(**kwargs)

    # --------------------------------------------------------------------------------- the task
    def _bind_task(self) -> None:
        f_min = max(surface.f_min for surface in self.dbfc.contacts.values())
        self.stepper = RecoveryStepper(self.robot, self.step_params, f_min)
        self._feet = list(self.robot.spec.feet.values())
        self._side_of = dict(zip(self.robot.spec.feet, range(len(self._feet)), strict=True))

    def _reset_task(self) -> None:
        self.stepper.reset(float(self.data.time))

    def _after_physics_step(self) -> None:
        t = float(self.data.time)
        values = self.last_command_values
        if values is not None:
            self.robot.update_from_mujoco(*self.robot_state())
            target = self.capture_point() + values["step_target"]
            if not self.stepper.busy and values["step_trigger"][0] > 0.0:
                self.stepper.request(t, self.robot, self._swing_side(target), target, float(values["step_duration"][0]))
            else:  # the step follows the target (capture-point placement during the swing)
                self.stepper.retarget(t, self.robot, target)
        if self.stepper.busy:
            # Lift-off and touchdown read the state: refresh the model (in torque/pd modes it is
            # otherwise only updated once per policy step).
            self.robot.update_from_mujoco(*self.robot_state())
            contact = dict(zip(self.robot.spec.feet, self.plant.foot_wrenches()[:, 2] > 20.0, strict=True))
            self.stepper.advance(t, self.robot, contact)

    def _swing_side(self, target: np.ndarray) -> str:
        """The foot on the target's side (beyond 3 cm of the centre line, heading frame), else the
        unloaded one."""
        centre = self.support_center()[:2]
        heading = mean_angle(*(yaw_of(self.robot.frame_rotation(f)) for f in self.sole_frames))
        lateral = float(yaw_rotation(heading)[:2, 1] @ (target - centre))
        if abs(lateral) > 0.03:
            return "left" if lateral > 0.0 else "right"
        load = self.plant.foot_wrenches()[:, 2]
        return "left" if load[self._side_of["left"]] < load[self._side_of["right"]] else "right"

    # -------------------------------------------------------------------------- capture point
    def omega(self) -> float:
        """ω = sqrt(g / z₀) of the LIPM at the standing COM height [1/s]."""
        return lipm_frequency(self.com_height, self.robot.gravity_magnitude)

    def capture_point(self) -> np.ndarray:
        """ξ = C + Ċ/ω (x, y) [m], world, at the model's last update."""
        robot = self.robot
        return capture_point(robot.com, robot.com_velocity, self.com_height, robot.gravity_magnitude)

    def support_polygon(self) -> np.ndarray:
        """The supporting feet's soles shrunk by the COP margin, world xy (k, 2) [m]."""
        names = self._supports()
        frames = [self.sole_frames[self._side_of[n]] for n in names]
        feet = [self._feet[self._side_of[n]] for n in names]
        return robot_support_polygon(self.robot, frames, feet, self.robot.spec.cop_margin)

    def _supports(self) -> tuple[str, ...]:
        stance = self.stepper.stance()
        return tuple(self.robot.spec.feet) if stance is None else (stance,)

    # --------------------------------------------------------------------------------- commands
    def com_target(self) -> np.ndarray:
        """C_des: over the centre of the feet; during a step, between the stance foot and the target."""
        target = self.stepper.swing_target()
        if target is None:
            return super().com_target()
        stance = next(n for n in self.robot.spec.feet if n != self.stepper.side)
        foot = self.robot.frame_position(self.sole_frames[self._side_of[stance]])[:2]
        return np.array([*(0.5 * (foot + target)), self.com_height])

    def _nominal_task_values(self) -> dict[str, np.ndarray]:
        """Capture-point stepping: step when ξ is (or will be within the step time) outside the
        support polygon, to ξ predicted at touchdown plus ``step_margin`` along its escape."""
        xi = self.capture_point()
        polygon = self.support_polygon()
        cop = closest_point(polygon, xi)
        # ξ diverges from the COP: ξ(T) = p + (ξ - p) e^{ωT} (LIPM with the COP held at p).
        growth = math.exp(self.omega() * self.step_time)
        predicted = cop + (xi - cop) * growth
        escape = predicted - cop
        distance = float(np.linalg.norm(escape))
        # Shrunk by trigger_margin: step before ξ has used up the whole polygon.
        leaving = not inside(_shrunk(polygon, self.trigger_margin), predicted) and distance > 1e-3
        offset = predicted - xi + (self.step_margin * escape / distance if leaving else 0.0)
        return {
            "step_trigger": np.array([1.0 if leaving and not self.stepper.busy else -1.0]),
            "step_target": offset,
            "step_duration": np.array([self.step_time]),
        }

    def command_from_values(self, values: dict[str, np.ndarray]) -> Command:
        """C̈_des and L̇_des with the stepper's contacts, swing acceleration (35) and F_z bounds, and
        the torso posture torque of eq (26) holding the torso upright (as the walker does)."""
        fields = self.stepper.command_fields(float(self.data.time), self.robot)
        return Command(
            values["com_acceleration"], values["angular_momentum_rate"], tasks=(self._torso_task(),), **fields
        )

    def _torso_task(self) -> TaskWrench:
        robot, spec = self.robot, self.robot.spec
        frame = self.dbfc.task_frame(spec.torso_frame)
        yaws = [yaw_of(robot.frame_rotation(f)) for f in self.sole_frames]
        upright = yaw_rotation(mean_angle(*yaws))
        omega = robot.frame_velocity(frame)[3:6]
        torque = torso_posture_pd(robot.frame_rotation(frame), omega, upright, spec.posture_kp, spec.posture_kd)
        return TaskWrench(spec.torso_frame, torque=torque)

    def _controller_options(self) -> dict[str, Any]:
        # In single support one foot often cannot realise the whole u: weighting the moment rows of
        # the least-squares contact QP (14) keeps L̇ (the torso upright) and lets C̈ give (Walk-v0).
        return {"residual_weights": (1.0, 1.0, 1.0, 10.0, 10.0, 10.0)}

    # ------------------------------------------------------------------------ observation, info
    def _task_observation(self) -> dict[str, np.ndarray]:
        target = self.stepper.swing_target()
        return {
            "capture_point": self.capture_point() - self.support_center()[:2],
            "step_phase": np.array([float(self.stepper.phase is p) for p in PHASES]),
            "step_target": np.zeros(2) if target is None else target - self.robot.com[:2],
        }

    def _task_info(self) -> dict[str, Any]:
        return {
            "step_phase": self.stepper.phase.value,
            "steps_taken": self.stepper.steps_taken,
            "capture_point": self.capture_point(),
            "landing_errors": list(self.stepper.landing_errors),
        }


def _shrunk(polygon: np.ndarray, margin: float) -> np.ndarray:
    """``polygon`` scaled about its centroid so that its edges move inward by about ``margin`` [m]."""
    centre = polygon.mean(axis=0)
    radius = float(np.min(np.linalg.norm(polygon - centre, axis=1)))
    return centre + (polygon - centre) * max(0.0, 1.0 - margin / radius)
