"""Lift-v0's plant-only objects: a bucket hung from the two hand sites and masses dropped into it.

The bucket (an open box of 5 mm walls; its frame's origin is the centre of the handle, between the
hand sites; inner floor 0.20 m below the handle, rim 0.08 m below it) hangs from the hand sites by
ball joints (MuJoCo ``connect`` equality constraints), so the hands carry only forces, as in the
paper. The masses (cubes) rest on the floor behind the robot until they are teleported above the
bucket. Neither exists in the controller's Pinocchio model: their weight is an unmodelled load.
"""

from __future__ import annotations

import mujoco
import numpy as np

HALF_X, HALF_Y, WALL = 0.12, 0.165, 0.005
"""Bucket inner half-length, half-width and wall thickness [m]."""
FLOOR_Z, RIM_Z = -0.20, -0.08
"""Heights of the bucket's inner floor and rim below its handle [m]."""
MASS_HALF = 0.045
"""Half edge of a drop mass [m]: a 9 cm cube (4.5 kg of steel is 8.3 cm)."""
_OBJECT_BITS = {"contype": 3, "conaffinity": 2}
"""contype 1|2, conaffinity 2: the bucket and masses touch each other and the floor (conaffinity 1),
never the robot (contype 1, conaffinity 0)."""


def drop_slots(n: int) -> list[np.ndarray]:
    """Drop points (x, y, extra height) in the bucket frame: up to 3 side by side per layer."""
    slots = []
    for i in range(n):
        layer, j = divmod(i, 3)
        k = min(3, n - 3 * layer)
        slots.append(np.array([0.0, (j - (k - 1) / 2) * 0.1, layer * 2 * MASS_HALF]))
    return slots


def park_position(i: int) -> np.ndarray:
    """Where drop mass ``i`` rests on the floor before its drop: 3 m behind the robot [m]."""
    return np.array([-3.0 - 0.3 * i, 0.0, MASS_HALF])


def add_bucket_and_masses(
    spec: mujoco.MjSpec, hands: tuple[str, str], keyframe: str, bucket_mass: float, n_masses: int, drop_mass: float
) -> None:
    """Add the bucket, hung from the two ``hands`` sites at their ``keyframe`` pose, and ``n_masses``
    parked masses after the robot; extend every keyframe with their states (the bucket at that
    keyframe's hands)."""
    robot_model = spec.compile()
    robot_data = mujoco.MjData(robot_model)
    handle_centres = {}
    for key in spec.keys:
        mujoco.mj_resetDataKeyframe(robot_model, robot_data, robot_model.key(key.name).id)
        mujoco.mj_kinematics(robot_model, robot_data)
        hand_positions = np.array([robot_data.site(h).xpos for h in hands])
        handle_centres[key.name] = hand_positions.mean(axis=0)
        if key.name == keyframe:
            handle_offsets = hand_positions - hand_positions.mean(axis=0)

    bucket = spec.worldbody.add_body(name="bucket", pos=handle_centres[keyframe])
    bucket.add_freejoint(name="bucket")
    bucket.explicitinertial = True
    bucket.mass = bucket_mass
    bucket.ipos, bucket.iquat = [0.0, 0.0, 0.5 * (FLOOR_Z + RIM_Z)], [1.0, 0.0, 0.0, 0.0]
    dims = np.array([2 * HALF_X, 2 * HALF_Y, RIM_Z - FLOOR_Z])
    bucket.inertia = bucket_mass / 12.0 * (np.sum(dims**2) - dims**2)  # solid box of its size
    colour = [0.85, 0.45, 0.15, 1.0]
    half_height = 0.5 * (RIM_Z - FLOOR_Z)
    z_wall = 0.5 * (RIM_Z + FLOOR_Z)
    boxes = [
        ("bucket_floor", [0, 0, FLOOR_Z - WALL], [HALF_X + WALL, HALF_Y + WALL, WALL]),
        ("bucket_front", [HALF_X + WALL, 0, z_wall], [WALL, HALF_Y + WALL, half_height]),
        ("bucket_back", [-HALF_X - WALL, 0, z_wall], [WALL, HALF_Y + WALL, half_height]),
        ("bucket_left", [0, HALF_Y + WALL, z_wall], [HALF_X + WALL, WALL, half_height]),
        ("bucket_right", [0, -HALF_Y - WALL, z_wall], [HALF_X + WALL, WALL, half_height]),
    ]
    for name, pos, size in boxes:
        bucket.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size, rgba=colour, **_OBJECT_BITS)
    for hand, offset in zip(hands, handle_offsets, strict=True):
        site = f"bucket_{hand}le"
        bucket.add_site(name=site, pos=offset, size=[0.012, 0, 0], rgba=[0.2, 0.2, 0.2, 1])
        rim = np.array([0.0, np.sign(offset[1]) * (HALF_Y + WALL), RIM_Z])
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

    h = MASS_HALF
    for i in range(n_masses):
        body = spec.worldbody.add_body(name=f"drop_mass_{i}", pos=park_position(i))
        body.add_freejoint(name=f"drop_mass_{i}")
        body.explicitinertial = True
        body.mass = drop_mass
        body.ipos, body.iquat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
        body.inertia = np.full(3, drop_mass * (2 * h) ** 2 / 6.0)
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
        for i in range(n_masses):
            extra += [*park_position(i), 1.0, 0.0, 0.0, 0.0]
        key.qpos = [*key.qpos, *extra]


class LiftScene:
    """The bucket and masses in a compiled plant: their addresses, state edits and measurements.

    Args:
        model: the compiled plant with :func:`add_bucket_and_masses`'s objects.
        hands: the hand sites holding the bucket.
        n_masses: how many masses it holds.
        handle_damping: rotational damping of the bucket about its handle pivots [N·m·s/rad].
    """

    def __init__(self, model: mujoco.MjModel, hands: tuple[str, str], n_masses: int, handle_damping: float) -> None:
        m = model
        self.bucket = m.body("bucket").id
        joint = m.joint("bucket").id
        self.bucket_qpos = int(m.jnt_qposadr[joint])
        self.bucket_dof = int(m.jnt_dofadr[joint])
        self.mass_qpos, self.mass_dof = [], []
        for i in range(n_masses):
            joint = m.joint(f"drop_mass_{i}").id
            self.mass_qpos.append(int(m.jnt_qposadr[joint]))
            self.mass_dof.append(int(m.jnt_dofadr[joint]))
        self.hand_sites = [m.site(h).id for h in hands]
        self.handle_equalities = [m.equality(f"bucket_{h}le").id for h in hands]
        self._is_handle = np.isin(np.arange(m.neq), self.handle_equalities)
        self.slots = drop_slots(n_masses)
        # Friction in the handle pivots (not set on the freejoint in the spec, where it would also
        # drag the bucket's translation).
        m.dof_damping[self.bucket_dof + 3 : self.bucket_dof + 6] = handle_damping

    def hang_bucket(self, data: mujoco.MjData) -> None:
        """The bucket at rest between the (noisy) hands, its handle along them, hanging upright;
        every mass parked."""
        d = data
        left, right = d.site_xpos[self.hand_sites]
        y = (left - right) / np.linalg.norm(left - right)
        x = np.cross(y, [0.0, 0.0, 1.0])
        x /= np.linalg.norm(x)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.column_stack([x, y, np.cross(x, y)]).ravel())
        d.qpos[self.bucket_qpos : self.bucket_qpos + 7] = [*(0.5 * (left + right)), *quat]
        d.qvel[self.bucket_dof : self.bucket_dof + 6] = 0.0
        for i, (qa, va) in enumerate(zip(self.mass_qpos, self.mass_dof, strict=True)):
            d.qpos[qa : qa + 7] = [*park_position(i), 1.0, 0.0, 0.0, 0.0]
            d.qvel[va : va + 6] = 0.0

    def drop(self, data: mujoco.MjData, i: int, height: float) -> None:
        """Teleport mass ``i`` at rest above its slot, ``height`` [m] over the bucket floor."""
        d = data
        R = d.xmat[self.bucket].reshape(3, 3)
        x, y, layer = self.slots[i]
        pos = d.xpos[self.bucket] + R @ np.array([x, y, FLOOR_Z])
        pos[2] += height + MASS_HALF + layer
        qa, va = self.mass_qpos[i], self.mass_dof[i]
        d.qpos[qa : qa + 3] = pos
        d.qpos[qa + 3 : qa + 7] = d.xquat[self.bucket]
        d.qvel[va : va + 6] = 0.0

    def bucket_height(self, data: mujoco.MjData) -> float:
        """P: height of the bucket's handle centre (between the hand sites) [m]."""
        return float(data.xpos[self.bucket][2])

    def bucket_velocity(self, data: mujoco.MjData) -> float:
        """Ṗ: vertical velocity of the handle centre [m/s]."""
        return float(data.qvel[self.bucket_dof + 2])

    def hand_load(self, data: mujoco.MjData) -> float:
        """Vertical force of the bucket on the two hands [N] (downward positive): the connect
        constraints' forces, as a wrist force sensor would measure them."""
        d = data
        # MuJoCo puts the equality rows first (d.ne of them), each with its equality's id.
        rows = self._is_handle[d.efc_id[: d.ne]]
        return float(d.efc_force[: d.ne][rows].reshape(-1, 3)[:, 2].sum())
