"""Lift-v0: hold a bucket while masses drop into it (paper Sections V-C and V-D, Fig. 7-11).

The humanoid holds a bucket in front of its body with both hands (MJCF keyframe ``hold``: hand
sites 0.35 m in front of the pelvis, 1.00 m high, 0.40 m apart). The bucket (1.2 kg by default)
hangs from the two hand sites by ball joints (MuJoCo ``connect`` equality constraints), so the
hands carry only forces, as in the paper ("only a vertical force is required"). Masses (4.5 kg
each by default) are dropped into it from 22 cm above its floor at random times; several in a row
reproduce Fig. 11. The bucket and the masses exist in the MuJoCo plant only: the controller's
Pinocchio model never sees them, so their weight is an unmodelled load on the hands.

Action (``action_mode``, see :mod:`envs.base`): in ``dbfc``/``dbfc_residual`` the Balance fields
plus ``lift_force`` (1) [N, scale 150], the vertical VMC force F_lift that the hands exert on the
bucket (upward positive), half at each hand site. The contacts supply it with its moment about the
COM through eq (30) and the arm joints produce it through J_liftᵀ F_lift, eq (31). The scripted
nominal (``dbfc_residual`` with a zero action, ``agents.scripted``) is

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
from typing import Any

import mujoco
import numpy as np

from dbfc_gym.dbfc.command import TaskWrench
from dbfc_gym.errors import ConfigurationError
from envs.base import CommandField, DBFCEnv

_HANDS = ("l_hand", "r_hand")
_GRAVITY = 9.81

# Bucket geometry in the bucket frame (origin: the centre of the handle, between the hand sites):
# an open box of 5 mm walls, inner floor 0.20 m below the handle, rim 0.08 m below it.
_HALF_X, _HALF_Y, _WALL = 0.12, 0.165, 0.005
_FLOOR_Z, _RIM_Z = -0.20, -0.08
_MASS_HALF = 0.045
"""Half edge of a drop mass [m]: a 9 cm cube (4.5 kg of steel is 8.3 cm)."""
_OBJECT_BITS = {"contype": 3, "conaffinity": 2}
"""contype 1|2, conaffinity 2: the bucket and masses touch each other and the floor (conaffinity 1),
never the robot (contype 1, conaffinity 0)."""


class LiftEnv(DBFCEnv):
    """Hold a bucket at its height while masses drop into it, with the lift VMC and COP feedback."""

    task_fields = (
        CommandField(
            "lift_force", "N", np.array([150.0]), "vertical VMC lift force F_lift on the bucket, half per hand, eq (29)"
        ),
    )
    keyframe = "hold"
    handle_damping: float = 1.0
    """Rotational damping of the bucket about its handle pivots [N·m·s/rad]: a swing of the bucket
    loaded with one mass decays with a damping ratio of about 0.5."""

    def __init__(
        self,
        lift_kp: float = 1000.0,
        lift_kd: float = 0.0,
        lift_feedforward_mass: float | None = None,
        feedforward_drops: bool = False,
        bucket_height_target: float | None = None,
        cop_ki: float = 700.0,
        cop_t0: float = 700.0,
        com_shift_limit: float = 0.1,
        bucket_mass: float = 1.2,
        n_masses: int = 1,
        drop_mass: float = 4.5,
        drop_height: float = 0.22,
        first_drop: tuple[float, float] = (1.0, 2.0),
        drop_interval: tuple[float, float] = (1.5, 2.5),
        drop_times: Sequence[float] | None = None,
        random_pushes: bool = False,
        **kwargs: Any,
    ) -> None:
        if bucket_mass <= 0 or drop_mass <= 0 or n_masses < 0 or drop_height < 0 or cop_t0 <= 0:
            raise ConfigurationError("bucket_mass, drop_mass, cop_t0 must be positive; n_masses, drop_height >= 0")
        if drop_times is not None and len(drop_times) != n_masses:
            raise ConfigurationError(f"drop_times needs n_masses = {n_masses} entries, got {len(drop_times)}")
        self.lift_kp, self.lift_kd = float(lift_kp), float(lift_kd)
        self.bucket_mass = float(bucket_mass)
        self.lift_feedforward_mass = self.bucket_mass if lift_feedforward_mass is None else float(lift_feedforward_mass)
        self.feedforward_drops = bool(feedforward_drops)
        self.cop_ki, self.cop_t0 = float(cop_ki), float(cop_t0)
        self.com_shift_limit = float(com_shift_limit)
        self.n_masses, self.drop_mass, self.drop_height = int(n_masses), float(drop_mass), float(drop_height)
        self.first_drop, self.drop_interval = tuple(first_drop), tuple(drop_interval)
        self._fixed_drop_times = None if drop_times is None else np.asarray(drop_times, dtype=float)
        self._height_target_arg = bucket_height_target
        self._fall_time = float(np.sqrt(2.0 * self.drop_height / _GRAVITY))
        self._drop_slots = self._slots(self.n_masses)
        # Task state (set properly by _reset_task; defined here for the base constructor's use).
        self._drop_times = np.full(self.n_masses, np.inf)
        self._n_dropped = 0
        self._com_shift = np.zeros(2)
        self._last_lift_force = 0.0
        super().__init__(random_pushes=random_pushes, **kwargs)

    # ------------------------------------------------------------------------------ the plant
    @staticmethod
    def _slots(n: int) -> list[np.ndarray]:
        """Drop points (x, y, extra height) in the bucket frame: up to 3 side by side per layer."""
        slots = []
        for i in range(n):
            layer, j = divmod(i, 3)
            k = min(3, n - 3 * layer)
            slots.append(np.array([0.0, (j - (k - 1) / 2) * 0.1, layer * 2 * _MASS_HALF]))
        return slots

    def _edit_spec(self, spec: mujoco.MjSpec) -> None:
        """Add the bucket (hung from the hand sites) and the drop masses (parked) after the robot."""
        robot_model = spec.compile()
        robot_data = mujoco.MjData(robot_model)
        handle_centres = {}
        for key in spec.keys:
            mujoco.mj_resetDataKeyframe(robot_model, robot_data, robot_model.key(key.name).id)
            mujoco.mj_kinematics(robot_model, robot_data)
            hands = np.array([robot_data.site(h).xpos for h in _HANDS])
            handle_centres[key.name] = hands.mean(axis=0)
            if key.name == self.keyframe:
                handle_offsets = hands - hands.mean(axis=0)

        bucket = spec.worldbody.add_body(name="bucket", pos=handle_centres[self.keyframe])
        bucket.add_freejoint(name="bucket")
        bucket.explicitinertial = True
        bucket.mass = self.bucket_mass
        bucket.ipos, bucket.iquat = [0.0, 0.0, 0.5 * (_FLOOR_Z + _RIM_Z)], [1.0, 0.0, 0.0, 0.0]
        dims = np.array([2 * _HALF_X, 2 * _HALF_Y, _RIM_Z - _FLOOR_Z])
        bucket.inertia = self.bucket_mass / 12.0 * (np.sum(dims**2) - dims**2)  # solid box of its size
        colour = [0.85, 0.45, 0.15, 1.0]
        half_height = 0.5 * (_RIM_Z - _FLOOR_Z)
        z_wall = 0.5 * (_RIM_Z + _FLOOR_Z)
        boxes = [
            ("bucket_floor", [0, 0, _FLOOR_Z - _WALL], [_HALF_X + _WALL, _HALF_Y + _WALL, _WALL]),
            ("bucket_front", [_HALF_X + _WALL, 0, z_wall], [_WALL, _HALF_Y + _WALL, half_height]),
            ("bucket_back", [-_HALF_X - _WALL, 0, z_wall], [_WALL, _HALF_Y + _WALL, half_height]),
            ("bucket_left", [0, _HALF_Y + _WALL, z_wall], [_HALF_X + _WALL, _WALL, half_height]),
            ("bucket_right", [0, -_HALF_Y - _WALL, z_wall], [_HALF_X + _WALL, _WALL, half_height]),
        ]
        for name, pos, size in boxes:
            bucket.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size, rgba=colour, **_OBJECT_BITS)
        for hand, offset in zip(_HANDS, handle_offsets, strict=True):
            site = f"bucket_{hand}le"
            bucket.add_site(name=site, pos=offset, size=[0.012, 0, 0], rgba=[0.2, 0.2, 0.2, 1])
            rim = np.array([0.0, np.sign(offset[1]) * (_HALF_Y + _WALL), _RIM_Z])
            bucket.add_geom(
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[*offset, *rim],
                size=[0.006, 0, 0],
                rgba=[0.2, 0.2, 0.2, 1],
                contype=0,
                conaffinity=0,
            )
            spec.add_equality(
                name=site, type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_SITE, name1=site, name2=hand
            )

        h = _MASS_HALF
        for i in range(self.n_masses):
            body = spec.worldbody.add_body(name=f"drop_mass_{i}", pos=self._park_position(i))
            body.add_freejoint(name=f"drop_mass_{i}")
            body.explicitinertial = True
            body.mass = self.drop_mass
            body.ipos, body.iquat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
            body.inertia = np.full(3, self.drop_mass * (2 * h) ** 2 / 6.0)
            body.add_geom(
                name=f"drop_mass_{i}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[h, h, h],
                rgba=[0.3, 0.3, 0.35, 1.0],
                **_OBJECT_BITS,
            )

        # Keyframes: the robot's qpos, then the bucket at that pose's hands, then the parked masses.
        for key in spec.keys:
            extra = [*handle_centres[key.name], 1.0, 0.0, 0.0, 0.0]
            for i in range(self.n_masses):
                extra += [*self._park_position(i), 1.0, 0.0, 0.0, 0.0]
            key.qpos = [*key.qpos, *extra]

    @staticmethod
    def _park_position(i: int) -> np.ndarray:
        """Where drop mass ``i`` rests on the floor before its drop: 3 m behind the robot [m]."""
        return np.array([-3.0 - 0.3 * i, 0.0, _MASS_HALF])

    def _apply_mass_scale(self, model: mujoco.MjModel, mass_scale: float | dict[str, float]) -> None:
        """Model error on the robot's bodies only: the bucket and the masses keep their mass."""
        if not isinstance(mass_scale, dict):
            root = model.body("pelvis").id
            mass_scale = {model.body(i).name: mass_scale for i in range(1, model.nbody) if model.body_rootid[i] == root}
        DBFCEnv._apply_mass_scale(model, mass_scale)

    def _bind_plant(self) -> None:
        """Addresses of the task bodies in the compiled plant and the keyframe's bucket height."""
        m = self.model
        self._bucket = m.body("bucket").id
        joint = m.joint("bucket").id
        self._bucket_qpos = int(m.jnt_qposadr[joint])
        self._bucket_dof = int(m.jnt_dofadr[joint])
        self._mass_qpos, self._mass_dof = [], []
        for i in range(self.n_masses):
            joint = m.joint(f"drop_mass_{i}").id
            self._mass_qpos.append(int(m.jnt_qposadr[joint]))
            self._mass_dof.append(int(m.jnt_dofadr[joint]))
        self._hand_sites = [m.site(h).id for h in _HANDS]
        self._handle_eqs = [m.equality(f"bucket_{h}le").id for h in _HANDS]
        foot_bodies = [m.site_bodyid[m.site(s).id] for s in self.plant.sole_sites]
        self._is_foot_geom = np.isin(m.geom_bodyid, foot_bodies)
        # Friction in the handle pivots: rotational damping of the bucket [N·m·s/rad] (not set on
        # the freejoint in the spec, where it would also drag the bucket's translation).
        m.dof_damping[self._bucket_dof + 3 : self._bucket_dof + 6] = self.handle_damping
        self.plant.reset(self.keyframe)
        keyframe_height = float(self.data.xpos[self._bucket][2])
        self.bucket_height_target = (
            keyframe_height if self._height_target_arg is None else float(self._height_target_arg)
        )

    # ------------------------------------------------------------------------------ task state
    def _reset_task(self) -> None:
        d = self.data
        # The bucket at rest between the (noisy) hands, its handle along them, hanging upright.
        left, right = d.site_xpos[self._hand_sites]
        y = (left - right) / np.linalg.norm(left - right)
        x = np.cross(y, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.column_stack([x, y, np.cross(x, y)]).ravel())
        d.qpos[self._bucket_qpos : self._bucket_qpos + 7] = [*(0.5 * (left + right)), *quat]
        d.qvel[self._bucket_dof : self._bucket_dof + 6] = 0.0
        for i, (qa, va) in enumerate(zip(self._mass_qpos, self._mass_dof, strict=True)):
            d.qpos[qa : qa + 7] = [*self._park_position(i), 1.0, 0.0, 0.0, 0.0]
            d.qvel[va : va + 6] = 0.0
        if self._fixed_drop_times is not None:
            self._drop_times = self._fixed_drop_times.copy()
        elif self.n_masses:
            first = self.np_random.uniform(*self.first_drop)
            gaps = self.np_random.uniform(*self.drop_interval, size=self.n_masses - 1)
            self._drop_times = first + np.concatenate([[0.0], np.cumsum(gaps)])
        self._n_dropped = 0
        self._com_shift = np.zeros(2)
        self._last_lift_force = 0.0

    def _after_physics_step(self) -> None:
        d = self.data
        while self._n_dropped < self.n_masses and d.time >= self._drop_times[self._n_dropped]:
            self._drop(self._n_dropped)
            self._n_dropped += 1
        # Eq (32): integrate COP_des - COP (COP_des: centre of the soles) into the COM target shift.
        if self.cop_ki == 0.0:
            return
        cop = self.measured_total_cop()
        if np.all(np.isfinite(cop)):
            error = self._support_centre_plant()[:2] - cop[:2]
            self._com_shift += (self.cop_ki / self.cop_t0) * error * self.model.opt.timestep
            np.clip(self._com_shift, -self.com_shift_limit, self.com_shift_limit, out=self._com_shift)

    def _drop(self, i: int) -> None:
        """Teleport mass ``i`` at rest above its slot, ``drop_height`` over the bucket floor."""
        d = self.data
        R = d.xmat[self._bucket].reshape(3, 3)
        x, y, layer = self._drop_slots[i]
        pos = d.xpos[self._bucket] + R @ np.array([x, y, _FLOOR_Z])
        pos[2] += self.drop_height + _MASS_HALF + layer
        qa, va = self._mass_qpos[i], self._mass_dof[i]
        d.qpos[qa : qa + 3] = pos
        d.qpos[qa + 3 : qa + 7] = d.xquat[self._bucket]
        d.qvel[va : va + 6] = 0.0

    # ----------------------------------------------------------------------------- measurements
    def bucket_height(self) -> float:
        """P: height of the bucket's handle centre (between the hand sites) [m]."""
        return float(self.data.xpos[self._bucket][2])

    def bucket_velocity(self) -> float:
        """Ṗ: vertical velocity of the handle centre [m/s]."""
        return float(self.data.qvel[self._bucket_dof + 2])

    def n_dropped(self) -> int:
        """How many masses have been released so far."""
        return self._n_dropped

    def load_mass(self) -> float:
        """The bucket's mass plus the masses released so far [kg]."""
        return self.bucket_mass + self._n_dropped * self.drop_mass

    def hand_load(self) -> float:
        """Vertical force of the bucket on the two hands [N] (downward positive): the connect
        constraints' forces, as a wrist force sensor would measure them."""
        d = self.data
        rows = (d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & np.isin(d.efc_id, self._handle_eqs)
        return float(d.efc_force[rows].reshape(-1, 3)[:, 2].sum())

    def _support_centre_plant(self) -> np.ndarray:
        """Centre of the sole sites in the plant [m] (COP_des of eq 32)."""
        return self.plant.sole_positions().mean(axis=0)

    def measured_total_cop(self) -> np.ndarray:
        """COP of all the foot-floor contact forces together, world [m]; NaN below 1 N of load.

        The same point as the F_z-weighted mean of the per-foot COPs of ``plant.foot_wrenches()``
        (eq 9-10), from the contact normal forces directly: Σ f_z p / Σ f_z over the contact points
        (flat floor, point contacts), vectorised because it runs every physics step.
        """
        d = self.data
        if d.ncon == 0:
            return np.full(3, np.nan)
        con = d.contact
        geom = con.geom
        feet = self._is_foot_geom[geom].any(axis=1) & (geom == self.plant.floor_geom).any(axis=1)
        feet &= con.efc_address >= 0
        if not np.any(feet):
            return np.full(3, np.nan)
        address = con.efc_address[feet]
        if self.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC:
            normal = d.efc_force[address]
        else:  # pyramidal: the normal force is the sum of the 2 (dim - 1) edge forces
            rows = np.maximum(1, 2 * (con.dim[feet] - 1))
            starts = np.cumsum(rows) - rows
            index = np.repeat(address - starts, rows) + np.arange(rows.sum())
            normal = np.add.reduceat(d.efc_force[index], starts)
        fz = normal * np.abs(con.frame[feet, 2])
        total = fz.sum()
        if total < 1.0:
            return np.full(3, np.nan)
        return fz @ con.pos[feet] / total

    def _cop_error(self) -> np.ndarray:
        cop = self.measured_total_cop()
        if not np.all(np.isfinite(cop)):
            return np.zeros(2)
        return cop[:2] - self._support_centre_plant()[:2]

    # --------------------------------------------------------------------------- command, nominal
    def com_target(self) -> np.ndarray:
        """C_des: above the centre of the feet, shifted by the COP integral of eq (32) [m]."""
        return np.array([*(self._support_center()[:2] + self._com_shift), self._com_height])

    def _nominal_task_values(self) -> dict[str, np.ndarray]:
        """F_lift of eq (29) with a derivative term and the mass feed-forward [N]."""
        mass = self.lift_feedforward_mass
        if self.feedforward_drops:
            landed = self._drop_times[: self._n_dropped] + self._fall_time <= self.data.time
            mass += self.drop_mass * int(np.count_nonzero(landed))
        error = self.bucket_height_target - self.bucket_height()
        force = self.lift_kp * error - self.lift_kd * self.bucket_velocity() + mass * _GRAVITY
        return {"lift_force": np.array([force])}

    def _task_command(self, values: dict[str, np.ndarray]) -> tuple[TaskWrench, ...]:
        force = float(values["lift_force"][0])
        self._last_lift_force = force
        return tuple(TaskWrench(hand, force=[0.0, 0.0, 0.5 * force]) for hand in _HANDS)

    # ------------------------------------------------------------------------ observation, reward
    def _task_observation(self) -> dict[str, np.ndarray]:
        return {
            "bucket_height_error": np.array([self.bucket_height() - self.bucket_height_target]),
            "bucket_velocity": np.array([self.bucket_velocity()]),
            "cop_error": self._cop_error(),
            "com_shift": self._com_shift.copy(),
            "hand_load": np.array([self.hand_load() / 100.0]),
        }

    def _task_reward(self, info: dict[str, Any]) -> dict[str, float]:
        height_error = info["bucket_height"] - info["bucket_height_target"]
        cop_error = np.linalg.norm(self._cop_error())
        return {
            "bucket_height": 0.5 * float(np.exp(-((height_error / 0.03) ** 2))),
            "cop_centred": 0.5 * float(np.exp(-((cop_error / 0.03) ** 2))),
        }

    def _info(self, push_force: np.ndarray, diverged: bool, fallen: bool) -> dict[str, Any]:
        info = super()._info(push_force, diverged=diverged, fallen=fallen)
        cop = self.measured_total_cop()
        info.update(
            bucket_height=self.bucket_height(),
            bucket_height_target=self.bucket_height_target,
            n_dropped=self._n_dropped,
            cop=cop if np.all(np.isfinite(cop)) else self._support_centre_plant(),
            lift_force=self._last_lift_force,
        )
        return info
