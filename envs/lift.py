"""Lift-v0: hold a bucket while masses drop into it (paper Sections V-C and V-D, Fig. 7-11).

The humanoid holds a bucket in front of its body with both hands (MJCF keyframe ``hold``: hand
sites 0.35 m in front of the pelvis, 1.00 m high, 0.40 m apart; the scene: :mod:`envs.lift_scene`).
The bucket (1.2 kg by default) hangs from the two hand sites by ball joints (MuJoCo ``connect``
equality constraints), so the hands carry only forces, as in the paper ("only a vertical force is
required"). Masses (4.5 kg each by default) are dropped into it from 22 cm above its floor at
random times; several in a row reproduce Fig. 11. The bucket and the masses exist in the MuJoCo
plant only: the controller's Pinocchio model never sees them, so their weight is an unmodelled
load on the hands.

Action (``action_mode``, see :mod:`envs.base`): in ``dbfc``/``dbfc_residual`` the Balance fields
plus ``lift_force`` (1) [N, scale 150], the vertical VMC force F_lift that the hands exert on the
bucket (upward positive), half at each hand site. The contacts supply it with its moment about the
COM through eq (30) and the arm joints produce it through J_liftᵀ F_lift, eq (31). The scripted
nominal (``dbfc_residual`` with a zero action, ``agents.scripted``; the laws live in
:mod:`dbfc_gym.laws.lift`) is

- the lift VMC of eq (29) on the bucket height P (its handle centre, read from the plant):
  F_lift = K_p (P_des - P) - K_d Ṗ + m_ff g, K_p = 1000 N/m, K_d = 0 and the feed-forward mass
  m_ff = the bucket's mass by default (``feedforward_drops=True`` adds each dropped mass once it
  has had time to land; ``lift_kp=0, lift_feedforward_mass=0`` switches the lift law off);
- the COP force feedback of eq (32): C_des = C_centre + (K_i / T_0) ∫ (COP_des - COP) dt in x and
  y, with COP measured from the MuJoCo foot contact wrenches, COP_des the centre of the soles,
  T_0 = 700 and K_i = 700 by default (time constant T_0 / K_i = 1 s; ``cop_ki=0``: no feedback),
  integrated every physics step and limited to ``com_shift_limit``;
- and the Balance law: COM PD (24) toward C_des, L̇_des = -5 L.

Observation: the base observation plus ``bucket_height_error`` (1) P - P_des [m],
``bucket_velocity`` (1) Ṗ [m/s], ``cop_error`` (2) measured total COP - centre of the soles, x and y
[m] (the input of eq 32; 0 without foot contact), ``com_shift`` (2) the integrator state
(K_i / T_0) ∫ (COP_des - COP) dt [m], ``hand_load`` (1) the vertical force of the bucket on the
hands (a wrist force sensor) / 100 N [-].

Reward per step: the Balance terms (alive 1, COM over the feet, upright, effort, -10 on a fall) plus
0.5 exp(-(|P - P_des| / 3 cm)²) and 0.5 exp(-(|COP - centre| / 3 cm)²).

Termination: as Balance (non-foot floor contact, torso tilt > ``tilt_limit``, divergence).
Truncation: 500 steps (10 s) by registration. ``info`` adds ``bucket_height``,
``bucket_height_target`` [m], ``n_dropped``, ``cop`` (measured total COP, world [m]; the centre of
the soles without foot contact) and ``lift_force`` (the last F_lift sent to the DBFC layer [N]; 0
in torque/pd modes).

Kwargs: those of :class:`envs.base.DBFCEnv` (``random_pushes`` defaults to False here: the drops
are the disturbance), plus

- ``lift_kp`` K_p [N/m] (1000), ``lift_kd`` K_d [N·s/m] (0), ``lift_feedforward_mass`` m_ff [kg]
  (None: the bucket's mass), ``feedforward_drops`` (False), ``bucket_height_target`` P_des [m]
  (None: the handle height of the ``hold`` keyframe);
- ``cop_ki`` K_i [-] (700), ``cop_t0`` T_0 [s] (700), ``com_shift_limit`` [m] (0.1), the bound
  on each component of the COM target shift;
- ``bucket_mass`` [kg] (1.2), ``n_masses`` (1), ``drop_mass`` [kg] (4.5), ``drop_height`` [m]
  (0.22: the falling mass's bottom above the bucket floor), ``first_drop`` (min, max) [s] (1, 2)
  and ``drop_interval`` (min, max) [s] (1.5, 2.5): uniform random drop times, or ``drop_times``,
  an explicit list [s] that overrides them. The class attribute ``handle_damping`` [N·m·s/rad]
  (1.0) damps the bucket's swing about its handle.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import mujoco
import numpy as np

from dbfc_gym.dbfc.command import TaskWrench
from dbfc_gym.dbfc.native_step import ClosedLoop
from dbfc_gym.errors import ConfigurationError
from dbfc_gym.laws.lift import CopIntegrator, lift_force, lift_task_wrenches
from dbfc_gym.model.native import native_module
from dbfc_gym.model.robots import RobotSpec, robot_spec
from dbfc_gym.sim.plant import mujoco_function_address, total_center_of_pressure
from dbfc_gym.sim.pushes import steps_until
from envs.base import CommandField, DBFCEnv
from envs.lift_scene import LiftScene, add_bucket_and_masses

LOADS = {"lift_kp": 1000.0, "bucket_mass": 1.2, "drop_mass": 4.5}
"""Lift gain K_p [N/m], bucket and drop masses [kg] for the humanoid; a robot description's
``lift`` overrides them."""


class LiftEnv(DBFCEnv):
    """Hold a bucket at its height while masses drop into it, with the lift VMC and COP feedback."""

    task_fields = (
        CommandField(
            "lift_force", "N", np.array([150.0]), "vertical VMC lift force F_lift on the bucket, half per hand, eq (29)"
        ),
    )
    task_observation_sizes: ClassVar[dict[str, int]] = {
        "bucket_height_error": 1,
        "bucket_velocity": 1,
        "cop_error": 2,
        "com_shift": 2,
        "hand_load": 1,
    }
    holds_object = True
    handle_damping: float = 1.0
    """Rotational damping of the bucket about its handle pivots [N·m·s/rad]: a swing of the bucket
    loaded with one mass decays with a damping ratio of about 0.5."""

    def __init__(
        self,
        lift_kp: float | None = None,
        lift_kd: float = 0.0,
        lift_feedforward_mass: float | None = None,
        feedforward_drops: bool = False,
        bucket_height_target: float | None = None,
        cop_ki: float = 700.0,
        cop_t0: float = 700.0,
        com_shift_limit: float = 0.1,
        bucket_mass: float | None = None,
        n_masses: int = 1,
        drop_mass: float | None = None,
        drop_height: float = 0.22,
        first_drop: tuple[float, float] = (1.0, 2.0),
        drop_interval: tuple[float, float] = (1.5, 2.5),
        drop_times: Sequence[float] | None = None,
        random_pushes: bool = False,
        **kwargs: Any,
    ) -> None:
        # Loads and the lift gain scale with what the robot's arms hold (its description's lift).
        loads = {**LOADS, **robot_spec(kwargs.get("robot", "humanoid")).lift}
        lift_kp = loads["lift_kp"] if lift_kp is None else lift_kp
        bucket_mass = loads["bucket_mass"] if bucket_mass is None else bucket_mass
        drop_mass = loads["drop_mass"] if drop_mass is None else drop_mass
        if bucket_mass <= 0 or drop_mass <= 0 or n_masses < 0 or drop_height < 0 or cop_t0 <= 0:
            raise ConfigurationError("bucket_mass, drop_mass, cop_t0 must be positive; n_masses, drop_height >= 0")
        if drop_times is not None and len(drop_times) != n_masses:
            raise ConfigurationError(f"drop_times needs n_masses = {n_masses} entries, got {len(drop_times)}")
        self.lift_kp, self.lift_kd = float(lift_kp), float(lift_kd)
        self.bucket_mass = float(bucket_mass)
        self.lift_feedforward_mass = self.bucket_mass if lift_feedforward_mass is None else float(lift_feedforward_mass)
        self.feedforward_drops = bool(feedforward_drops)
        self.cop_feedback = CopIntegrator(cop_ki, cop_t0, com_shift_limit)
        """Eq (32): the COM target shift from the COP integral."""
        self.n_masses, self.drop_mass, self.drop_height = int(n_masses), float(drop_mass), float(drop_height)
        self.first_drop, self.drop_interval = tuple(first_drop), tuple(drop_interval)
        self._fixed_drop_times = None if drop_times is None else np.asarray(drop_times, dtype=float)
        self._height_target_arg = bucket_height_target
        super().__init__(random_pushes=random_pushes, **kwargs)

    # ------------------------------------------------------------------------------ the plant
    def _edit_scene(self, scene: mujoco.MjSpec, robot: RobotSpec) -> None:
        """Add the bucket (hung from the hand sites) and the drop masses (parked) after the robot."""
        add_bucket_and_masses(scene, robot.hands, self.keyframe, self.bucket_mass, self.n_masses, self.drop_mass)

    def _bind_task(self) -> None:
        """The scene's addresses in the compiled plant, the keyframe's bucket height and the drop
        timing."""
        self.scene = LiftScene(self.model, self.robot.spec.hands, self.n_masses, self.handle_damping)
        self.plant.reset(self.keyframe)
        keyframe_height = self.scene.bucket_height(self.data)
        self.bucket_height_target = (
            keyframe_height if self._height_target_arg is None else float(self._height_target_arg)
        )
        self._fall_time = float(np.sqrt(2.0 * self.drop_height / self.robot.gravity_magnitude))
        self._drop_times = np.full(self.n_masses, np.inf)
        self._n_dropped = 0
        self._compiled_cop = None
        self._measured_cop: tuple[object, np.ndarray, np.ndarray] | None = None
        if self.robot.backend == "native" and self.cop_feedback.ki and mujoco_function_address() is not None:
            p, law = self.plant, self.cop_feedback
            self._compiled_cop = native_module().CopFeedback(
                law.ki / law.t0, law.limit, self.model.opt.timestep, p.foot_bodies, p.site_ids, p.root_body
            )

    # ------------------------------------------------------------------------------ task state
    def _reset_task(self) -> None:
        self.scene.hang_bucket(self.data)
        if self._fixed_drop_times is not None:
            self._drop_times = self._fixed_drop_times.copy()
        elif self.n_masses:
            first = self.np_random.uniform(*self.first_drop)
            gaps = self.np_random.uniform(*self.drop_interval, size=self.n_masses - 1)
            self._drop_times = first + np.concatenate([[0.0], np.cumsum(gaps)])
        self._n_dropped = 0
        self.cop_feedback.reset()

    def _after_physics_step(self) -> None:
        d = self.data
        while self._n_dropped < self.n_masses and d.time >= self._drop_times[self._n_dropped]:
            self.scene.drop(d, self._n_dropped, self.drop_height)
            self._n_dropped += 1
        if self._compiled_cop is not None:  # the physics steps have integrated it
            self.cop_feedback.shift[:] = self._compiled_cop.shift
        elif self.cop_feedback.ki:
            self.cop_feedback.update(self.cop_target(), self.plant.total_cop(), self.model.opt.timestep)

    def _physics_feedback(self) -> object | None:
        """Eq (32)'s integral in C++ (``dbfc_native.CopFeedback``), loaded with its state here."""
        compiled = self._compiled_cop
        if compiled is not None:
            compiled.shift = tuple(self.cop_feedback.shift.tolist())
        return compiled

    def _advances_every_physics_step(self) -> bool:
        return self._compiled_cop is None and self.cop_feedback.ki != 0.0

    def _steady_steps(self, limit: int) -> int:
        """Up to the physics step after which the next mass drops (the clock advanced as MuJoCo
        advances it), within the pushes' steady steps."""
        limit = super()._steady_steps(limit)
        if self._n_dropped >= self.n_masses:
            return limit
        return steps_until(self.data.time, self.model.opt.timestep, limit, self._drop_times[self._n_dropped])

    # ----------------------------------------------------------------------------- measurements
    def bucket_height(self) -> float:
        """P: height of the bucket's handle centre (between the hand sites) [m]."""
        return self.scene.bucket_height(self.data)

    def bucket_velocity(self) -> float:
        """Ṗ: vertical velocity of the handle centre [m/s]."""
        return self.scene.bucket_velocity(self.data)

    def hand_load(self) -> float:
        """Vertical force of the bucket on the two hands [N] (downward positive)."""
        return self.scene.hand_load(self.data)

    def n_dropped(self) -> int:
        """How many masses have been released so far."""
        return self._n_dropped

    def drop_times(self) -> np.ndarray:
        """This episode's release times of the masses [s]."""
        return self._drop_times.copy()

    def load_mass(self) -> float:
        """The bucket's mass plus the masses released so far [kg]."""
        return self.bucket_mass + self._n_dropped * self.drop_mass

    def cop_target(self) -> np.ndarray:
        """COP_des of eq (32): the centre of the sole sites in the plant [m]."""
        return self.plant.sole_positions().mean(axis=0)

    def measured_cop(self) -> np.ndarray:
        """The total COP of this env step's measurement (:attr:`measurement`'s foot wrenches), world
        [m]; NaN without foot load."""
        return self._measured()[1]

    def _cop_error(self) -> np.ndarray:
        """:meth:`measured_cop` - the centre of the sole sites, x and y [m] (0 without load)."""
        return self._measured()[2]

    def _measured(self) -> tuple[object, np.ndarray, np.ndarray]:
        # The observation, the reward and the info read them: once a measurement.
        held = self._measured_cop
        if held is None or held[0] is not self.measurement:
            m = self.measurement
            cop = total_center_of_pressure(m.wrenches, m.sites)
            error = cop[:2] - m.sites.mean(axis=0)[:2] if np.all(np.isfinite(cop)) else np.zeros(2)
            held = self._measured_cop = (m, cop, error)
        return held

    # --------------------------------------------------------------------------- command, nominal
    def com_target(self) -> np.ndarray:
        """C_des: above the centre of the feet, shifted by the COP integral of eq (32) [m]."""
        return np.array([*(self.support_center()[:2] + self.cop_feedback.shift), self.com_height])

    def _nominal_task_values(self) -> dict[str, np.ndarray]:
        """F_lift of eq (29) with a derivative term and the mass feed-forward [N]."""
        mass = self.lift_feedforward_mass
        if self.feedforward_drops:
            landed = self._drop_times[: self._n_dropped] + self._fall_time <= self.data.time
            mass += self.drop_mass * int(np.count_nonzero(landed))
        force = lift_force(
            self.bucket_height_target, self.bucket_height(), self.bucket_velocity(), self.lift_kp, self.lift_kd,
            mass, self.robot.gravity_magnitude,
        )  # fmt: skip
        return {"lift_force": np.array([force])}

    def _compiles_command(self) -> bool:
        # The residual's nominal runs in C++ (BalanceNominal.set_lift) where eq (32)'s integral does
        # and the feed-forward mass is fixed.
        return self._compiled_cop is not None and not self.feedforward_drops

    def _closed_loop_nominal(self, loop: ClosedLoop, residual: bool, values: dict[str, np.ndarray]) -> object | None:
        """:meth:`nominal_values` in C++: the standing law toward :meth:`com_target` (shifted by the
        loop's COP feedback) and :meth:`_nominal_task_values` plus the residual's F_lift."""
        if not residual:
            return None  # the absolute command holds over the policy step
        nominal = self.actions._loop_nominal()
        nominal.set_lift(
            self.scene.bucket, self.scene.bucket_dof + 2, self.bucket_height_target, self.lift_kp, self.lift_kd,
            self.lift_feedforward_mass, self.robot.gravity_magnitude, float(values["lift_force"][0]),
        )  # fmt: skip
        return nominal

    def _closed_loop_task_values(self, nominal: object | None) -> dict[str, np.ndarray]:
        return {"lift_force": np.array([nominal.lift_force])}

    def _task_wrenches(self, values: dict[str, np.ndarray]) -> tuple[TaskWrench, ...]:
        return lift_task_wrenches(float(values["lift_force"][0]), self.robot.spec.hands)

    # ------------------------------------------------------------------------ observation, reward
    def _task_observation(self) -> dict[str, np.ndarray]:
        return {
            "bucket_height_error": np.array([self.bucket_height() - self.bucket_height_target]),
            "bucket_velocity": np.array([self.bucket_velocity()]),
            "cop_error": self._cop_error(),
            "com_shift": self.cop_feedback.shift.copy(),
            "hand_load": np.array([self.hand_load() / 100.0]),
        }

    def _task_reward(self, info: dict[str, Any]) -> dict[str, float]:
        height_error = info["bucket_height"] - info["bucket_height_target"]
        cop_error = np.linalg.norm(self._cop_error())
        return {
            "bucket_height": 0.5 * float(np.exp(-((height_error / 0.03) ** 2))),
            "cop_centred": 0.5 * float(np.exp(-((cop_error / 0.03) ** 2))),
        }

    def _task_info(self) -> dict[str, Any]:
        cop = self.measured_cop()
        last = self.last_command_values
        return {
            "bucket_height": self.bucket_height(),
            "bucket_height_target": self.bucket_height_target,
            "n_dropped": self._n_dropped,
            "cop": cop if np.all(np.isfinite(cop)) else self.cop_target(),
            "lift_force": float(last["lift_force"][0]) if last is not None else 0.0,
        }
