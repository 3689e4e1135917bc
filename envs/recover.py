"""Recover-v0: push recovery beyond the ankle, with protective steps in the action space.

Balance-v0's pushes, reward and termination, but the robot may step. In the DBFC modes the action
adds three step fields to C̈_des and L̇_des (``env.unwrapped.action_layout`` documents them):

- ``step_trigger`` (1) [-]: a step starts when it is > 0 and no step is in progress (held > 0,
  the robot keeps stepping; several steps per episode are allowed);
- ``step_target`` (2) [m, scale 0.3]: the footstep (x, y) relative to the current capture point
  ξ = C + Ċ/ω, world axes;
- ``step_duration`` (1) [s, scale 0.15]: the swing time (``STEP_TIME`` = 0.2 s at a zero ``dbfc``
  action; clamped to the stepper's [min_duration, max_duration], 0.15-0.6 s).

The swing foot is chosen by rule (:meth:`RecoverEnv._swing_side`): among the feet whose step
moves them at least ``min_progress``, the one whose step leaves ξ, predicted at touchdown with the
COP on the other foot, nearest the new polygon (so a side step clamped by the reach is followed by
the other foot coming in or across, never the same foot again, and the foot under ξ stays down);
ties: the target's side, else the unloaded foot. The step itself runs on the walking stack
(:class:`~dbfc_gym.walking.stepping.RecoveryStepper`): weight transfer off the foot, a
minimum-jerk swing through eq (35) (retargeted during its first 80 %), touchdown with ground
search, weight transfer back; the reach (an ellipse around the stance foot, and crossover steps
past it) scales with the robot's COM height and stance width
(:meth:`~dbfc_gym.walking.stepping.StepParameters.for_robot`).

The scripted nominal (``dbfc_residual`` with a zero action; ``agents.scripted``) is capture-point
stepping (Pratt 2006, Koolen 2012): step when ξ, predicted at the touchdown of a step started now
(ξ(T) = p + (ξ - p) e^{ωT}, p the COP nearest ξ on the feet on the ground: loaded, or resting
within ``LIFTED`` of the lowest sole), leaves the polygon shrunk by ``trigger_margin``; target
that ξ plus ``step_margin`` along its escape, re-predicted every physics step with the time left
and the stance foot. Standing, it balances with the capture-point law
(:mod:`dbfc_gym.laws.capture_point`); during a step with the paper's COM PD (24) towards the stance
foot and L̇_des = -K L; blended over the weight transfers.
:meth:`RecoverEnv.one_step_capture_bound` is the impulse one step can capture, m ω (l + d) e^{-ωT}.

Observation: the base observation plus ``capture_point`` (2): ξ relative to the centre of the
feet [m]; ``step_phase`` (4): one-hot standing / shifting / swinging / settling; ``step_target``
(2): the current step's target relative to the COM [m] (zero when standing).

Reward and termination: as Balance-v0. ``info`` adds ``step_phase``, ``steps_taken``,
``capture_point`` (world [m]) and ``landing_errors`` (each touchdown's distance from its target
[m]).

Kwargs: those of :class:`envs.base.DBFCEnv` (random pushes on, as Balance-v0), plus ``stepping``: a
:class:`~dbfc_gym.walking.stepping.StepParameters` or a dict of its fields, ``step_margin`` [m]
(0.05: how far past the predicted capture point the scripted step lands) and
``step_time`` [s] (0.2: the scripted steps' swing time), ``trigger_margin`` [m] (0.02) and
``min_progress`` [m] (0.03: the least foot displacement that counts as a step).
"""

from __future__ import annotations

import math
from dataclasses import astuple
from typing import Any, ClassVar

import numpy as np

from dbfc_gym.dbfc.command import Command, TaskWrench
from dbfc_gym.dbfc.native_step import ClosedLoop
from dbfc_gym.laws.balance import balance_command
from dbfc_gym.laws.capture_point import (
    CapturePointCommand,
    CapturePointGains,
    capture_point,
    capture_point_command,
    closest_point,
    inside,
    lipm_frequency,
    robot_support_polygon,
    sole_half_extents,
    support_polygon,
)
from dbfc_gym.laws.feedback import torso_posture_pd
from dbfc_gym.spatial import yaw_of, yaw_rotation
from dbfc_gym.walking.footsteps import other_side
from dbfc_gym.walking.gait import mean_angle
from dbfc_gym.walking.stepping import RecoveryStepper, StepParameters, StepPhase
from envs.actions import CommandField
from envs.balance import BalanceEnv

PHASES = tuple(StepPhase)
CONTACT_FORCE = 20.0
"""Measured F_z [N] above which a foot counts as loaded (touchdown; with ``LIFTED``, the support)."""
LIFTED = 0.01
"""Height [m] of a sole above the lowest one beyond which it is off the ground (not a support)."""
STEP_TIME = 0.2
"""The scripted steps' swing time and the ``step_duration`` of a zero ``dbfc`` action [s]."""


class RecoverEnv(BalanceEnv):
    """Standing push recovery with protective steps (see the module docstring)."""

    task_fields = (
        CommandField("step_trigger", "-", np.array([1.0]), "start a step when > 0 (none in progress)"),
        CommandField("step_target", "m", np.full(2, 0.3), "footstep (x, y) relative to the capture point"),
        CommandField("step_duration", "s", np.array([0.15]), "swing time of the step", np.array([STEP_TIME])),
    )
    command_reads_state = True  # the stepper's contacts and swing foot, the torso task
    task_observation_sizes: ClassVar[dict[str, int]] = {"capture_point": 2, "step_phase": 4, "step_target": 2}

    def __init__(
        self,
        stepping: StepParameters | dict[str, Any] | None = None,
        step_margin: float = 0.05,
        step_time: float = STEP_TIME,
        trigger_margin: float = 0.02,
        min_progress: float = 0.03,
        **kwargs: Any,
    ) -> None:
        self._stepping = stepping
        self.step_margin, self.step_time = float(step_margin), float(step_time)
        self.trigger_margin = float(trigger_margin)
        self.min_progress = float(min_progress)
        self._xi: tuple[int, np.ndarray] | None = None  # ξ at a model update (capture_point)
        super().__init__(**kwargs)

    # --------------------------------------------------------------------------------- the task
    def _bind_task(self) -> None:
        f_min = max(surface.f_min for surface in self.dbfc.contacts.values())
        if isinstance(self._stepping, StepParameters):
            self.step_params = self._stepping
        else:
            soles = np.array([self.robot.frame_position(f) for f in self.sole_frames])
            height = self.com_height - float(soles[:, 2].mean())
            width = float(np.linalg.norm(soles[0, :2] - soles[1, :2]))
            self.step_params = StepParameters.for_robot(self.robot, height, width, **(self._stepping or {}))
        self.stepper = RecoveryStepper(self.robot, self.step_params, f_min)
        self.balance_law_gains = CapturePointGains.of(self.robot.spec)
        """Gains of the capture-point law that balances before, during and after the steps."""
        self._feet = list(self.robot.spec.feet.values())
        self._side_of = dict(zip(self.robot.spec.feet, range(len(self._feet)), strict=True))
        spec = self.robot.spec
        law = {
            "soles": list(self.sole_frames),
            "half_extents": sole_half_extents(self._feet, spec.cop_margin).tolist(),
            "com_height": self.com_height,
            "gravity": self.robot.gravity_magnitude,
            "gains": astuple(self.balance_law_gains),
        }
        trigger = {
            "foot_bodies": list(self.plant.foot_bodies),
            "horizon": self.step_params.shift_duration + self.step_time,
            "trigger_margin": self.trigger_margin,
            "step_margin": self.step_margin,
            "step_time": self.step_time,
            "contact_force": CONTACT_FORCE,
            "lifted": LIFTED,
        }
        self._loop_config = (law, trigger, (self.dbfc.task_frame(spec.torso_frame), spec.posture_kp, spec.posture_kd))
        """The closed loop's nominal (:meth:`_closed_loop_nominal`) but for the action's step fields."""

    def _reset_task(self) -> None:
        self.stepper.reset(float(self.data.time))

    def _after_physics_step(self) -> None:
        t = float(self.data.time)
        values = self.last_command_values  # standing with no step asked for: nothing to retarget
        if values is not None and (self.stepper.busy or values["step_trigger"][0] > 0.0):
            self.update_model()
            target = self.capture_point() + values["step_target"]
            if not self.stepper.busy and values["step_trigger"][0] > 0.0:
                duration = float(values["step_duration"][0])
                side = self._swing_side(target, duration)
                load = float(self.plant.foot_normal_forces()[self._side_of[side]])
                self.stepper.request(t, self.robot, side, target, duration, load)
            else:  # the step follows the target (capture-point placement during the swing)
                self.stepper.retarget(t, self.robot, target)
        if self.stepper.busy:
            # Lift-off and touchdown read the state: refresh the model (in torque/pd modes it is
            # otherwise only updated once per policy step).
            self.update_model()
            contact = dict(zip(self.robot.spec.feet, self.plant.foot_normal_forces() > CONTACT_FORCE, strict=True))
            self.stepper.advance(t, self.robot, contact)

    def _advances_every_physics_step(self) -> bool:
        # Only the dbfc modes drive the stepper (a step requested, retargeted and advanced every
        # physics step); in the torque and pd modes, and in the dbfc modes' closed loop while the
        # stepper stands (it stops when a step triggers), the physics runs to the next push change.
        return self.actions.commands and self.stepper.busy

    def _compiles_command(self) -> bool:
        # Standing, the command is the law, the trigger and the torso task: native/src/recover.cpp.
        return not self.stepper.busy

    def _closed_loop_nominal(self, loop: ClosedLoop, residual: bool, values: dict[str, np.ndarray]) -> object:
        """:meth:`nominal_values`, :meth:`_nominal_task_values`, :meth:`_torso_task` in C++, standing."""
        return loop.recover_nominal(residual, *self._loop_config, values)

    def _closed_loop_task_values(self, nominal: object | None) -> dict[str, np.ndarray]:
        target, duration = nominal.step_target, np.array([nominal.step_duration])
        return {"step_trigger": np.array([nominal.step_trigger]), "step_target": target, "step_duration": duration}

    def _swing_side(self, target: np.ndarray, duration: float) -> str:
        """Which foot steps to ``target`` (clamped to its reach around the other foot), among those
        that the step moves by at least ``min_progress`` (a foot already at the edge of its reach
        makes no progress: the other one steps, e.g. in after a wide side step):

        the foot whose step leaves ξ, predicted at touchdown with the COP on the *other* foot
        (ξ(T) = p + (ξ - p) e^{ωT}), nearest the new support polygon: a stance foot far from ξ
        lets it diverge faster (scoring by the landing's distance to ``target`` while ξ was still
        inside the feet lifted the foot under ξ: 35 vs 40 of 64 grid pushes survived);

        on a tie (1 cm) the foot on the target's side of the centre line, else the unloaded one."""
        xi = self.capture_point()
        horizon = self.step_params.shift_duration + duration
        score, moves = {}, {}
        for side in self.robot.spec.feet:
            stance = other_side(side)
            landing = self.stepper.reachable(self.robot, side, target)
            moves[side] = float(np.linalg.norm(landing - self.robot.frame_position(self._sole(side))[:2]))
            predicted, _ = self._predict(xi, self._polygon((stance,)), horizon)
            frames = [self._sole(stance), self._sole(side)]
            positions = [self.robot.frame_position(frames[0]), landing]
            rotations = [self.robot.frame_rotation(f) for f in frames]
            feet = [self._feet[self._side_of[n]] for n in (stance, side)]
            polygon = support_polygon(positions, rotations, feet, self.robot.spec.cop_margin)
            score[side] = float(np.linalg.norm(predicted - closest_point(polygon, predicted)))
        candidates = [s for s in score if moves[s] >= self.min_progress] or list(score)
        best = min(candidates, key=score.get)
        if all(score[s] <= score[best] + 0.01 for s in candidates):
            centre = self.support_center()[:2]
            heading = mean_angle(*(yaw_of(self.robot.frame_rotation(f)) for f in self.sole_frames))
            lateral = float(yaw_rotation(heading)[:2, 1] @ (target - centre))
            if abs(lateral) > 0.03:
                side = "left" if lateral > 0.0 else "right"
            else:
                load = self.plant.foot_normal_forces()
                side = "left" if load[self._side_of["left"]] < load[self._side_of["right"]] else "right"
            best = side if side in candidates else best
        return best

    def _sole(self, side: str) -> int:
        """The controller-model sole frame of foot ``side``."""
        return self.sole_frames[self._side_of[side]]

    # -------------------------------------------------------------------------- capture point
    def omega(self) -> float:
        """ω = sqrt(g / z₀) of the LIPM at the standing COM height [1/s]."""
        return lipm_frequency(self.com_height, self.robot.gravity_magnitude)

    def capture_point(self) -> np.ndarray:
        """ξ = C + Ċ/ω (x, y) [m], world, at the model's last update (read-only)."""
        # The trigger, the step's retarget and the observation all ask for it: once a model update.
        robot = self.robot
        if self._xi is None or self._xi[0] != robot.updates:
            xi = capture_point(robot.com, robot.com_velocity, self.com_height, robot.gravity_magnitude)
            xi.flags.writeable = False
            self._xi = (robot.updates, xi)
        return self._xi[1]

    def one_step_capture_bound(self, angle: float) -> float:
        """The push impulse [N·s] one protective step can capture, for a push at ``angle`` [rad]
        (world, 0 = +x) from the current state, beside the ankle bound m ω d:

            Δv_max = ω (l + d) e^{-ω T},   impulse = m Δv_max

        with T = ``shift_duration`` + ``step_time`` (trigger to touchdown) [s], l [m] the reach of
        the better foot along the push from the COM (the stepper's clamp of a far target) and d [m]
        the sole's half extent along it, less the COP margin. LIPM with the COP held under the COM
        (no braking by the stance foot, no hip strategy, the push taken as instantaneous)."""
        robot = self.robot
        u = np.array([math.cos(angle), math.sin(angle)])
        com, margin = robot.com[:2], robot.spec.cop_margin
        reach = 0.0
        for side in robot.spec.feet:
            landing = self.stepper.reachable(robot, side, com + 10.0 * u)
            foot = self._feet[self._side_of[side]]
            axes = robot.frame_rotation(self._sole(side))[:2, :2]
            half = np.array([0.5 * foot.length - margin, 0.5 * foot.width - margin])
            d = float(np.abs(axes.T @ u) @ half)  # the rectangle's support function along u
            reach = max(reach, float(u @ (landing - com)) + d)
        T = self.step_params.shift_duration + self.step_time
        omega = self.omega()
        return float(robot.mass * omega * reach * math.exp(-omega * T))

    def _predict(self, xi: np.ndarray, polygon: np.ndarray, horizon: float) -> tuple[np.ndarray, np.ndarray]:
        """(ξ(T), p): ξ after ``horizon`` T [s] with the COP held at the point p of ``polygon``
        nearest to ξ, ξ(T) = p + (ξ - p) e^{ωT} (the LIPM's divergence, ξ̇ = ω (ξ - p))."""
        cop = closest_point(polygon, xi)
        (x, y), (px, py), growth = xi.tolist(), cop.tolist(), math.exp(self.omega() * horizon)
        return np.array([px + (x - px) * growth, py + (y - py) * growth]), cop

    def _polygon(self, names: tuple[str, ...]) -> np.ndarray:
        """The soles ``names`` shrunk by the COP margin, world xy (k, 2) [m]."""
        frames = [self.sole_frames[self._side_of[n]] for n in names]
        feet = [self._feet[self._side_of[n]] for n in names]
        return robot_support_polygon(self.robot, frames, feet, self.robot.spec.cop_margin)

    def support_polygon(self) -> np.ndarray:
        """The supporting feet's soles shrunk by the COP margin, world xy (k, 2) [m]."""
        return self._polygon(self._supports())

    def _grounded_feet(self) -> tuple[str, ...]:
        """The loaded feet and those resting on the ground unloaded (sole within ``LIFTED`` of the
        lowest): a foot the capture-point law has unloaded can take the weight back, one the push
        lifted cannot."""
        load = self.plant.foot_normal_forces()
        heights = {n: self.robot.frame_position(self._sole(n))[2] for n in self.robot.spec.feet}
        ground = min(heights.values())
        names = tuple(
            n for n in self.robot.spec.feet if load[self._side_of[n]] > CONTACT_FORCE or heights[n] - ground <= LIFTED
        )
        return names or tuple(self.robot.spec.feet)

    def _supports(self) -> tuple[str, ...]:
        stance = self.stepper.stance()
        return tuple(self.robot.spec.feet) if stance is None else (stance,)

    # --------------------------------------------------------------------------------- commands
    def com_target(self) -> np.ndarray:
        """ξ_des and z_des of the balance law: over the centre of the feet; during a step, over the
        stance foot (the law then brakes ξ as hard as the stance foot and the hip allow)."""
        if not self.stepper.busy or self.stepper.phase is StepPhase.SETTLING:
            return super().com_target()
        stance = other_side(self.stepper.side)
        foot = self.robot.frame_position(self.sole_frames[self._side_of[stance]])[:2]
        return np.array([*foot, self.com_height])

    def _law(self, names: tuple[str, ...], target: np.ndarray) -> CapturePointCommand:
        frames = [self.sole_frames[self._side_of[n]] for n in names]
        feet = [self._feet[self._side_of[n]] for n in names]
        margin = self.robot.spec.cop_margin
        return capture_point_command(self.robot, frames, feet, target, margin, self.balance_law_gains)

    def nominal_values(self) -> dict[str, np.ndarray]:
        """Standing: C̈_des and L̇_des of the capture-point law (:mod:`dbfc_gym.laws.capture_point`)
        on both soles; during a step the paper's COM PD (24) towards :meth:`com_target` with
        L̇_des = -K L (braking with the stance foot alone, the law's hip strategy tilted the torso and
        lost 10-30 % of the survived push); the two blended over each weight transfer, so the command
        is continuous at the trigger, lift-off, touchdown and the end of the step. Then the step fields."""
        stepper = self.stepper
        if stepper.phase is StepPhase.SWINGING:
            acc, rate = balance_command(self.robot, self.com_target(), self.balance_gains)
        else:
            s = stepper.transfer_progress(float(self.data.time))
            w = {StepPhase.STANDING: 1.0, StepPhase.SHIFTING: 1.0 - s, StepPhase.SETTLING: s}[stepper.phase]
            law = self._law(tuple(self.robot.spec.feet), super().com_target())
            if w == 1.0:  # standing, most physics steps: the law alone
                acc, rate = law.com_acceleration, law.angular_momentum_rate
            else:
                acc, rate = balance_command(self.robot, self.com_target(), self.balance_gains)
                acc = w * law.com_acceleration + (1.0 - w) * acc
                rate = w * law.angular_momentum_rate + (1.0 - w) * rate
        return {"com_acceleration": acc, "angular_momentum_rate": rate, **self._nominal_task_values()}

    def _nominal_task_values(self) -> dict[str, np.ndarray]:
        """Capture-point stepping: step when ξ, predicted at the touchdown of a step started now,
        leaves the support polygon (shrunk by ``trigger_margin``), to that ξ plus ``step_margin``
        along its escape; during the step the prediction uses the time left and the stance foot."""
        xi = self.capture_point()
        stepper = self.stepper
        left = stepper.time_to_touchdown(float(self.data.time))
        if left is not None:
            predicted, cop = self._predict(xi, self._polygon((other_side(stepper.side),)), left)
            leaving = True
        else:
            polygon = self._polygon(self._grounded_feet())
            predicted, cop = self._predict(xi, polygon, self.step_params.shift_duration + self.step_time)
            leaving = not stepper.busy and not inside(_shrunk(polygon, self.trigger_margin), predicted)
        # The margin points along ξ's escape from the COP; while ξ is still inside the polygon (a
        # trigger by the shrunk polygon), along its way out from the centre of the feet. In floats:
        # 2-vectors, every physics step.
        (x, y), (qx, qy) = predicted.tolist(), cop.tolist()
        ex, ey = x - qx, y - qy
        if not math.sqrt(ex * ex + ey * ey) > 1e-3:
            cx, cy, _ = self.support_center().tolist()
            ex, ey = x - cx, y - cy
        distance = math.sqrt(ex * ex + ey * ey)
        mx = my = 0.0
        if leaving and distance > 1e-3:
            mx, my = self.step_margin * ex / distance, self.step_margin * ey / distance
        (xx, xy) = xi.tolist()
        return {
            "step_trigger": np.array([1.0 if leaving and not stepper.busy else -1.0]),
            "step_target": np.array([x - xx + mx, y - xy + my]),
            "step_duration": np.array([self.step_time]),
        }

    def command_from_values(self, values: dict[str, np.ndarray]) -> Command:
        """C̈_des and L̇_des with the stepper's contacts, swing acceleration (35) and F_z bounds, and
        the torso posture torque of eq (26) holding the torso upright (as the walker does)."""
        fields = self.stepper.command_fields(float(self.data.time), self.robot)
        # Standing, the closed loop's RecoverNominal writes the torso torque at each DBFC step.
        loop = self._compiles_command() and getattr(self.actions, "closed_loop", None) is not None
        torso = TaskWrench(self.robot.spec.torso_frame) if loop else self._torso_task()
        return Command(values["com_acceleration"], values["angular_momentum_rate"], tasks=(torso,), **fields)

    def _torso_task(self) -> TaskWrench:
        robot, spec = self.robot, self.robot.spec
        frame = self.dbfc.task_frame(spec.torso_frame)
        upright = yaw_rotation(mean_angle(*[yaw_of(robot.frame_rotation(f)) for f in self.sole_frames]))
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
    # On floats, every physics step: numpy's mean over the corners and its row norms sum in this
    # order, so the corners are the same to the bit.
    corners = polygon.tolist()
    cx = cy = 0.0
    for x, y in corners:
        cx += x
        cy += y
    cx, cy = cx / len(corners), cy / len(corners)
    radius = min(math.sqrt((x - cx) * (x - cx) + (y - cy) * (y - cy)) for x, y in corners)
    scale = max(0.0, 1.0 - margin / radius)
    return np.array([[cx + (x - cx) * scale, cy + (y - cy) * scale] for x, y in corners])
