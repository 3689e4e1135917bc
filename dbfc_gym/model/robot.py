"""The controller's rigid-body model of the humanoid (Pinocchio), built from the plant's MJCF.

MuJoCo is the plant and Pinocchio the controller's model; both load the same MJCF file. This module
converts MuJoCo's state to Pinocchio's conventions and exposes the terms of the floating-base
dynamics, eq (16)-(17):

    M(q) q̈ + N(q, q̇) = S τ + Jᵀ(q) F,        J q̈ + J̇ q̇ = P̈

State conventions (Pinocchio, used everywhere in the controller):
    q = [p (3) [m], quaternion (x, y, z, w), joint angles [rad]]
    v = [pelvis linear velocity in PELVIS axes [m/s], angular velocity in PELVIS axes [rad/s],
         joint velocities [rad/s]]
MuJoCo instead stores the quaternion as (w, x, y, z) and the free-joint linear velocity in WORLD
axes, so ``qvel = T v`` with ``T = blkdiag(R, I, I)`` (R: pelvis rotation).

Jacobians of frames and points are LOCAL_WORLD_ALIGNED: rows [linear (3); angular (3)] in world
axes at the frame origin (or the given point), matching the world-axes wrenches F = [force; moment]
used by the centroidal model and the contact QP.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from dbfc_gym.errors import UnknownFrameError
from dbfc_gym.model.robots import RobotSpec, robot_spec
from dbfc_gym.spatial import cross, skew
from dbfc_gym.validation import finite_vector

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def quat_wxyz_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion stored MuJoCo-style as (w, x, y, z)."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=float))
    return mat.reshape(3, 3)


def mujoco_to_pinocchio(qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Convert a MuJoCo free-floating state (qpos, qvel) to Pinocchio's (q, v).

    Swaps the quaternion to (x, y, z, w) and rotates the free-joint linear velocity from world to
    pelvis axes (v_lin = Rᵀ qvel[0:3]); the angular velocity is already in pelvis axes in both.
    """
    q = np.array(qpos, dtype=float)
    q[3:7] = qpos[[4, 5, 6, 3]]
    v = np.array(qvel, dtype=float)
    v[0:3] = quat_wxyz_to_matrix(qpos[3:7]).T @ qvel[0:3]
    return q, v


def pinocchio_to_mujoco(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`mujoco_to_pinocchio`: (q, v) -> MuJoCo's (qpos, qvel)."""
    qpos = np.array(q, dtype=float)
    qpos[3:7] = q[[6, 3, 4, 5]]
    qvel = np.array(v, dtype=float)
    qvel[0:3] = quat_wxyz_to_matrix(qpos[3:7]) @ v[0:3]
    return qpos, qvel


def velocity_map(qpos: np.ndarray, nv: int) -> np.ndarray:
    """The matrix T with ``qvel_mujoco = T v_pinocchio``: blkdiag(R, I, I) [-].

    Quantities transform with it as M_pin = Tᵀ M_mj T and generalised forces as f_pin = Tᵀ f_mj.
    """
    T = np.eye(nv)
    T[0:3, 0:3] = quat_wxyz_to_matrix(qpos[3:7])
    return T


class RobotModel:
    """Pinocchio model of a robot and the dynamic terms the DBFC layer needs.

    This class is the Python reference (``backend = "python"``);
    :class:`~dbfc_gym.model.native.NativeRobotModel` computes the same terms in C++.

    Args:
        robot: a registered robot's name (:data:`~dbfc_gym.model.robots.ROBOTS`) or its
            :class:`~dbfc_gym.model.robots.RobotSpec`.

    Call :meth:`update` (Pinocchio state) or :meth:`update_from_mujoco` once per control step, then
    read the cached terms: ``M``, ``N``, ``com``, ``com_velocity``, ``angular_momentum`` and the frame
    quantities. ``N`` is Pinocchio's nonlinear effects plus the MJCF joint damping D q̇, so that the
    model's passive forces match the plant's.
    """

    backend = "python"
    """Where the terms are computed (see :mod:`dbfc_gym.model.native`)."""

    def __init__(self, robot: str | RobotSpec = "humanoid") -> None:
        self.spec: RobotSpec = robot_spec(robot)
        """The robot description (names, feet, keyframes, default gains)."""
        self.xml_path = Path(self.spec.xml_path)
        self.model: pin.Model = pin.buildModelFromMJCF(str(self.xml_path))
        self.data: pin.Data = self.model.createData()
        self.nq: int = self.model.nq
        self.nv: int = self.model.nv
        self.na: int = self.nv - 6
        self.mass: float = float(pin.computeTotalMass(self.model))
        self.gravity: np.ndarray = np.array(self.model.gravity.linear)
        """g [m/s²], world (MJCF default (0, 0, -9.81))."""
        self.gravity_magnitude: float = float(np.linalg.norm(self.gravity))
        """|g| [m/s²]."""
        self.weight: float = self.mass * self.gravity_magnitude
        """m |g| [N]."""
        self.joint_names: list[str] = [self.model.names[i] for i in range(2, self.model.njoints)]
        self._damping = np.array(self.model.damping)
        self._zero_v = np.zeros(self.nv)
        self.updates: int = 0
        """How many states the model has been updated to: a cache key for what is derived from one."""

        # Actuator limits live in <actuator>, which Pinocchio does not read; MuJoCo's compiler is
        # the authoritative MJCF parser, used here for names and limits only (no physics).
        mj = mujoco.MjModel.from_xml_path(str(self.xml_path))
        self.actuator_dofs = np.empty(mj.nu, dtype=int)
        self.torque_limit = np.full(self.na, np.inf)
        for i in range(mj.nu):
            dof = int(mj.jnt_dofadr[mj.actuator_trnid[i, 0]]) - 6
            self.actuator_dofs[i] = dof
            gear = float(mj.actuator_gear[i, 0])
            if mj.actuator_ctrllimited[i]:
                self.torque_limit[dof] = abs(gear) * float(np.max(np.abs(mj.actuator_ctrlrange[i])))
        self.actuator_names = [mj.actuator(i).name for i in range(mj.nu)]
        self.keyframes: dict[str, np.ndarray] = {mj.key(i).name: mj.key_qpos[i].copy() for i in range(mj.nkey)}
        """MJCF keyframes by name, as MuJoCo qpos (quaternion w, x, y, z)."""

        self.S = np.zeros((self.nv, self.na))
        """Selection matrix S = [0, I]ᵀ of eq (16): actuated dofs [-]."""
        self.S[6:, :] = np.eye(self.na)

        RobotModel._compute(self, pin.neutral(self.model), np.zeros(self.nv))

    # ----------------------------------------------------------------------------------- state
    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Compute every term at Pinocchio state (q, v): M, N, COM, L, Jacobians, J̇q̇."""
        self._compute(finite_vector(q, self.nq, "q"), finite_vector(v, self.nv, "v"))

    def update_from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Convert a MuJoCo state (see :func:`mujoco_to_pinocchio`) and :meth:`update`."""
        qpos = finite_vector(qpos, self.nq, "qpos")
        qvel = finite_vector(qvel, self.nv, "qvel")
        self._compute(*mujoco_to_pinocchio(qpos, qvel))

    def update_kinematics_from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """:meth:`update_from_mujoco` for a reader of the kinematic terms (frames, Jacobians, COM,
        L): the compiled model leaves M, N and J̇q̇ until they are first read (the same numbers)."""
        self.update_from_mujoco(qpos, qvel)

    def _compute(self, q: np.ndarray, v: np.ndarray) -> None:
        self._q, self._v = q, v
        self.updates += 1
        pin.computeAllTerms(self.model, self.data, q, v)
        # Classical accelerations with q̈ = 0 are the drift terms J̇q̇ of eq (17).
        pin.forwardKinematics(self.model, self.data, q, v, self._zero_v)
        pin.updateFramePlacements(self.model, self.data)

    @property
    def q(self) -> np.ndarray:
        """Configuration q of the last update (Pinocchio convention, see the module docstring)."""
        return self._q

    @property
    def v(self) -> np.ndarray:
        """Velocity v of the last update (Pinocchio convention) [m/s, rad/s]."""
        return self._v

    @property
    def M(self) -> np.ndarray:
        """Joint-space mass matrix M(q) of eq (16), nv x nv [kg, kg·m, kg·m²]."""
        return self.data.M

    @property
    def N(self) -> np.ndarray:
        """Bias N(q, q̇) of eq (16): Coriolis, centrifugal, gravity and joint damping [N, N·m]."""
        return self.data.nle + self._damping * self.v

    @property
    def com(self) -> np.ndarray:
        """Centre of mass C in world coordinates [m]."""
        return self.data.com[0]

    @property
    def com_velocity(self) -> np.ndarray:
        """COM velocity Ċ in world axes [m/s]."""
        return self.data.vcom[0]

    @property
    def angular_momentum(self) -> np.ndarray:
        """Centroidal angular momentum L about the COM, world axes [N·m·s]."""
        return self.data.hg.angular

    @property
    def joint_positions(self) -> np.ndarray:
        """Actuated joint angles [rad]."""
        return self.q[7:]

    @property
    def joint_velocities(self) -> np.ndarray:
        """Actuated joint velocities [rad/s]."""
        return self.v[6:]

    def com_at(self, q: np.ndarray) -> np.ndarray:
        """COM [m] of Pinocchio configuration ``q``, without touching the cached state."""
        data = self.model.createData()
        pin.centerOfMass(self.model, data, finite_vector(q, self.nq, "q"))
        return data.com[0].copy()

    # ---------------------------------------------------------------------------------- frames
    def frame_id(self, name: str) -> int:
        """Pinocchio frame index of an MJCF site or body ``name``; UnknownFrameError if absent."""
        for frame_type in (pin.FrameType.OP_FRAME, pin.FrameType.BODY):
            if self.model.existFrame(name, frame_type):
                return self.model.getFrameId(name, frame_type)
        raise UnknownFrameError(f"the robot model has no site or body named {name!r}")

    def frame_position(self, frame: int) -> np.ndarray:
        """World position of frame ``frame`` [m]."""
        return self.data.oMf[frame].translation

    def frame_rotation(self, frame: int) -> np.ndarray:
        """World rotation matrix of frame ``frame`` [-]."""
        return self.data.oMf[frame].rotation

    def frame_jacobian(self, frame: int) -> np.ndarray:
        """6 x nv Jacobian of ``frame``: [v_origin; ω] in world axes [m/s, rad/s per unit v]."""
        return pin.getFrameJacobian(self.model, self.data, frame, _LWA)

    def frame_velocity(self, frame: int) -> np.ndarray:
        """Twist of ``frame``: [v_origin; ω] in world axes (6,) [m/s, rad/s]."""
        return pin.getFrameVelocity(self.model, self.data, frame, _LWA).vector

    def frame_bias_acceleration(self, frame: int) -> np.ndarray:
        """J̇q̇ of ``frame``: classical acceleration [a_origin; α] at q̈ = 0 [m/s², rad/s²]."""
        return pin.getFrameClassicalAcceleration(self.model, self.data, frame, _LWA).vector

    def point_jacobian(self, frame: int, point: np.ndarray) -> np.ndarray:
        """6 x nv Jacobian of a world point rigidly attached to ``frame``.

        v_p = v_o + ω × (p - o), so the linear rows shift by -[p - o]× J_ω.
        """
        J = self.frame_jacobian(frame)
        r = np.asarray(point, dtype=float) - self.frame_position(frame)
        J[0:3] -= skew(r) @ J[3:6]
        return J

    def point_bias_acceleration(self, frame: int, point: np.ndarray) -> np.ndarray:
        """J̇q̇ of a world point attached to ``frame``: a_p = a_o + α × r + ω × (ω × r)."""
        acc = self.frame_bias_acceleration(frame).copy()
        r = np.asarray(point, dtype=float) - self.frame_position(frame)
        omega = self.frame_velocity(frame)[3:6]
        acc[0:3] += cross(acc[3:6], r) + cross(omega, cross(omega, r))
        return acc
