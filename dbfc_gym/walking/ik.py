"""Whole-body inverse kinematics: desired joint angles q_des and velocities q̇_des from COM, foot and
torso targets, for the joint PD feedback of eq (25), τ_fb = K_p (q_des - q) + K_d (q̇_des - q̇), in
walking (section V-E: "Joint trajectories are calculated using inverse kinematics [14], determining
both desired joint angles and joint velocities, and tracked using low gain PD control").

Damped, weighted least squares (differential IK). With the task Jacobians J_i (LOCAL_WORLD_ALIGNED
rows [linear; angular], world axes) and errors e_i, each iteration solves

    Δq = argmin Σ_i w_i ||J_i Δq - e_i||² + w_p ||Δq_j - (q_nom - q)_j||² + λ² ||Δq||²
       = (Σ w_i J_iᵀ J_i + w_p SSᵀ + λ² I)⁻¹ (Σ w_i J_iᵀ e_i + w_p S (q_nom - q)_j)

and q ← integrate(q, Δq) (Pinocchio's Lie-group integration for the free-flyer), clipped to the
joint limits, until the task errors fall below the tolerance. A step is taken only if it lowers
the objective Φ(q) = Σ_i w_i ||e_i||² + w_p ||(q_nom - q)_j||², otherwise it is halved (backtracking,
at most ``MAX_HALVINGS`` times; then q is stationary to that resolution and the iteration stops).
Without it Gauss-Newton falls into 2-cycles near the legs' reach: the COM 5 cm above the standing
pose swings q_des by 0.24 rad from one iteration to the next and never converges (a step back
converges in ~15), a fallen robot's walking targets ran every solve to the iteration cap.
Each trial step counts as an iteration. Tasks: both feet 6D (sole position
[m] and orientation log(R_des Rᵀ) [rad]), the COM 3D [m], the torso orientation 3D [rad]; the
posture term pulls the joints (S selects q[7:] / v[6:]) gently toward a nominal pose and fixes the
redundant directions. Velocities use the same weighted problem on task velocities ẋ_i:

    v_des = (Σ w_i J_iᵀ J_i + w_p SSᵀ + λ² I)⁻¹ Σ w_i J_iᵀ ẋ_i   at q_des.

Pinocchio conventions throughout: q = [p, quaternion (x, y, z, w), joints], v = [pelvis linear and
angular velocity in pelvis axes, joints] (see :mod:`dbfc_gym.model.robot`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.model.native import native_module, resolve_backend
from dbfc_gym.model.robot import RobotModel, mujoco_to_pinocchio
from dbfc_gym.spatial import rotation_error, yaw_rotation
from dbfc_gym.validation import finite_vector, positive

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

MAX_HALVINGS = 10
"""Halvings of a Gauss-Newton step that does not lower Φ before the iteration stops (to 1/1024 of it)."""


@dataclass(frozen=True)
class IKWeights:
    """Task weights w_i (on squared errors in m² or rad²) and regularisation of the IK.

    Attributes:
        foot: weight of each foot's 6D pose task (high: the feet must be where the plan says).
        com: weight of the COM position task.
        torso: weight of the torso orientation task.
        posture: w_p, weight pulling the joints toward the nominal pose [1/rad²]; small, so the
            tasks win: the bias it leaves on them is ~1 µm (1e-4 leaves ~60 µm on the COM). It
            still settles the redundant directions since it dominates the damping λ².
        damping: λ², Levenberg-Marquardt damping on every degree of freedom.
    """

    foot: float = 100.0
    com: float = 10.0
    torso: float = 1.0
    posture: float = 1e-6
    damping: float = 1e-8

    def __post_init__(self) -> None:
        for f in fields(self):
            value = float(getattr(self, f.name))
            if f.name in ("posture", "damping"):  # may vanish; the task weights may not
                if not math.isfinite(value) or value < 0.0:
                    raise ConfigurationError(f"IK {f.name} must be a finite number >= 0, got {value}")
            else:
                positive(value, f"IK weight {f.name}")


def _zeros3() -> np.ndarray:
    return np.zeros(3)


def _zeros6() -> np.ndarray:
    return np.zeros(6)


@dataclass(frozen=True, eq=False)
class IKTargets:
    """Desired task positions and velocities, world axes.

    Attributes:
        com: COM position C(t) [m].
        left_foot_position, right_foot_position: sole site positions [m].
        left_foot_rotation, right_foot_rotation: sole orientations (3 x 3) [-].
        torso_rotation: torso body orientation (3 x 3) [-].
        com_velocity: Ċ(t) [m/s].
        left_foot_velocity, right_foot_velocity: sole [linear (m/s); angular (rad/s)] velocities.
        torso_angular_velocity: [rad/s].
    """

    com: np.ndarray
    left_foot_position: np.ndarray
    left_foot_rotation: np.ndarray
    right_foot_position: np.ndarray
    right_foot_rotation: np.ndarray
    torso_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    com_velocity: np.ndarray = field(default_factory=_zeros3)
    left_foot_velocity: np.ndarray = field(default_factory=_zeros6)
    right_foot_velocity: np.ndarray = field(default_factory=_zeros6)
    torso_angular_velocity: np.ndarray = field(default_factory=_zeros3)

    def __post_init__(self) -> None:
        sizes = {
            "com": 3,
            "left_foot_position": 3,
            "right_foot_position": 3,
            "com_velocity": 3,
            "left_foot_velocity": 6,
            "right_foot_velocity": 6,
            "torso_angular_velocity": 3,
        }
        for name, size in sizes.items():
            object.__setattr__(self, name, finite_vector(getattr(self, name), size, name).copy())
        for name in ("left_foot_rotation", "right_foot_rotation", "torso_rotation"):
            object.__setattr__(self, name, _rotation(getattr(self, name), name))


class IKSolution(NamedTuple):
    """The IK result.

    Attributes:
        q: q_des, Pinocchio configuration (nq,) [m, -, rad].
        v: v_des, Pinocchio velocity (nv,) [m/s, rad/s].
        joint_positions: q_des[7:], the actuated joints of eq (25) [rad].
        joint_velocities: v_des[6:] [rad/s].
        converged: every task error below the tolerance.
        iterations: Gauss-Newton trial steps taken, halved ones included (module docstring).
        foot_position_error: max over the feet of ||p_des - p|| [m].
        foot_orientation_error: max over the feet of ||log(R_des Rᵀ)|| [rad].
        com_error: ||C_des - C|| [m].
        torso_orientation_error: ||log(R_des Rᵀ)|| of the torso [rad].
    """

    q: np.ndarray
    v: np.ndarray
    joint_positions: np.ndarray
    joint_velocities: np.ndarray
    converged: bool
    iterations: int
    foot_position_error: float
    foot_orientation_error: float
    com_error: float
    torso_orientation_error: float


class WholeBodyIK:
    """Damped weighted least-squares IK of a biped (see the module docstring).

    Uses its own ``pin.Data``, so it never disturbs the state cached in ``robot``.

    Args:
        robot: the controller's model.
        nominal: nominal Pinocchio configuration for the posture term (nq,); default the robot's
            standing keyframe.
        weights: task weights (:class:`IKWeights`).
        left_foot, right_foot: sole sites; torso: the torso frame (the robot description's by
            default).
        tolerance: task error below which the iteration stops [m, rad].
        max_iterations: limit on the Gauss-Newton trial steps (halved ones included).
        max_step: largest ||Δq|| per iteration [rad, m]; keeps far targets from overshooting.
        backend: ``"native"`` (``dbfc_native.WholeBodyIK``: the same iterations compiled, ~10x
            faster), ``"python"`` (this class's reference loop), or None: the robot's backend.
    """

    def __init__(
        self,
        robot: RobotModel,
        nominal: np.ndarray | None = None,
        weights: IKWeights | None = None,
        left_foot: str | None = None,
        right_foot: str | None = None,
        torso: str | None = None,
        tolerance: float = 1e-5,
        max_iterations: int = 50,
        max_step: float = 0.5,
        backend: str | None = None,
    ) -> None:
        spec = robot.spec
        self.robot = robot
        self.model: pin.Model = robot.model
        self.data: pin.Data = self.model.createData()
        self.nq, self.nv = robot.nq, robot.nv
        if nominal is None:
            nominal, _ = mujoco_to_pinocchio(robot.keyframes[spec.stand_keyframe], np.zeros(self.nv))
        self.nominal = self._configuration(nominal, "nominal")
        self.weights = IKWeights() if weights is None else weights
        left_foot = spec.feet["left"].site if left_foot is None else left_foot
        right_foot = spec.feet["right"].site if right_foot is None else right_foot
        self.frames = {"left": robot.frame_id(left_foot), "right": robot.frame_id(right_foot)}
        self.torso_frame = robot.frame_id(spec.torso_frame if torso is None else torso)
        self.tolerance = positive(tolerance, "tolerance")
        if int(max_iterations) != max_iterations or max_iterations < 1:
            raise ConfigurationError(f"max_iterations must be a positive integer, got {max_iterations}")
        self.max_iterations = int(max_iterations)
        self.max_step = positive(max_step, "max_step")
        self._lower = self.model.lowerPositionLimit[7:].copy()
        self._upper = self.model.upperPositionLimit[7:].copy()
        w = self.weights
        # Row weights of the stacked task [left 6; right 6; COM 3; torso 3].
        self._row_weights = np.concatenate([np.full(12, w.foot), np.full(3, w.com), np.full(3, w.torso)])
        self._regulariser = np.full(self.nv, w.damping)
        self._regulariser[6:] += w.posture
        self.backend = resolve_backend(robot.backend if backend is None else backend)
        self._engine = None
        if self.backend == "native":
            self._engine = native_module().WholeBodyIK(
                str(robot.xml_path), self.frames["left"], self.frames["right"], self.torso_frame, self._row_weights,
                self._regulariser, w.posture, self.nominal, self.tolerance, self.max_iterations, self.max_step,
            )  # fmt: skip

    # ------------------------------------------------------------------------------- kinematics
    def _kinematics(self, q: np.ndarray) -> np.ndarray:
        """Compute the frames at q and return the stacked 18 x nv task Jacobian."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = np.empty((18, self.nv))
        J[0:6] = pin.getFrameJacobian(model, data, self.frames["left"], _LWA)
        J[6:12] = pin.getFrameJacobian(model, data, self.frames["right"], _LWA)
        J[12:15] = pin.jacobianCenterOfMass(model, data, q, False)
        J[15:18] = pin.getFrameJacobian(model, data, self.torso_frame, _LWA)[3:6]
        return J

    def _errors(self, targets: IKTargets) -> np.ndarray:
        """Stacked task errors [left pos, left rot, right pos, right rot, COM, torso rot] (18,)."""
        oMf = self.data.oMf
        e = np.empty(18)
        for k, (side, pos, rot) in enumerate(
            (
                ("left", targets.left_foot_position, targets.left_foot_rotation),
                ("right", targets.right_foot_position, targets.right_foot_rotation),
            )
        ):
            frame = oMf[self.frames[side]]
            e[6 * k : 6 * k + 3] = pos - frame.translation
            e[6 * k + 3 : 6 * k + 6] = rotation_error(rot, frame.rotation)
        e[12:15] = targets.com - self.data.com[0]
        e[15:18] = rotation_error(targets.torso_rotation, oMf[self.torso_frame].rotation)
        return e

    def task_jacobian(self, q: np.ndarray) -> np.ndarray:
        """The stacked task Jacobian at Pinocchio configuration q: rows [left foot 6; right foot 6;
        COM 3; torso angular 3], world axes (18 x nv)."""
        return self._kinematics(self._configuration(q, "q")).copy()

    def targets_at(self, q: np.ndarray) -> IKTargets:
        """The task values of configuration q (zero velocities): holding them keeps the robot at q."""
        q = self._configuration(q, "q")
        self._kinematics(q)
        oMf = self.data.oMf
        left, right = oMf[self.frames["left"]], oMf[self.frames["right"]]
        return IKTargets(
            self.data.com[0].copy(),
            left.translation.copy(),
            left.rotation.copy(),
            right.translation.copy(),
            right.rotation.copy(),
            oMf[self.torso_frame].rotation.copy(),
        )

    # ------------------------------------------------------------------------------------ solve
    def solve(self, targets: IKTargets, q_init: np.ndarray | None = None) -> IKSolution:
        """q_des reaching ``targets`` from ``q_init`` (default the nominal pose; pass the previous
        q_des to warm-start), and v_des realising the target velocities at q_des."""
        q = self.nominal.copy() if q_init is None else self._configuration(q_init, "q_init")
        if self._engine is not None:
            velocity = np.concatenate(
                [targets.left_foot_velocity, targets.right_foot_velocity, targets.com_velocity,
                 targets.torso_angular_velocity]
            )  # fmt: skip
            q, v, e, iterations = self._engine.solve(
                q, targets.com, targets.left_foot_position, targets.left_foot_rotation, targets.right_foot_position,
                targets.right_foot_rotation, targets.torso_rotation, velocity,
            )  # fmt: skip
        else:
            q, v, e, iterations = self._gauss_newton(q, targets)
        return self._solution(q, v, e, iterations)

    def solve_level(
        self,
        q_init: np.ndarray,
        com: np.ndarray,
        com_velocity: np.ndarray,
        feet: Mapping[str, np.ndarray],
        foot_velocities: Mapping[str, np.ndarray],
        yaws: Mapping[str, float],
        torso_yaw: float,
    ) -> IKSolution:
        """:meth:`solve` for the walker's targets: level soles at ``feet`` (3,) [m] moving at
        ``foot_velocities`` (3,) [m/s] with headings ``yaws`` [rad] (by side, "left" and "right"),
        the torso upright at heading ``torso_yaw`` [rad], the COM at ``com`` moving at
        ``com_velocity`` [m, m/s]; no angular rates. Warm-started from ``q_init``. On the native
        backend the targets go to the compiled solve as they are (twice a policy step, building
        and checking :class:`IKTargets` cost more than the iterations); the same numbers as
        :meth:`solve` on those targets."""
        if self._engine is None:
            targets = IKTargets(
                com, feet["left"], yaw_rotation(yaws["left"]), feet["right"], yaw_rotation(yaws["right"]),
                torso_rotation=yaw_rotation(torso_yaw), com_velocity=com_velocity,
                left_foot_velocity=np.concatenate([foot_velocities["left"], np.zeros(3)]),
                right_foot_velocity=np.concatenate([foot_velocities["right"], np.zeros(3)]),
            )  # fmt: skip
            return self.solve(targets, q_init)
        try:
            q, v, e, iterations = self._engine.solve_level(
                q_init, com, com_velocity, feet["left"], feet["right"], foot_velocities["left"],
                foot_velocities["right"], yaws["left"], yaws["right"], torso_yaw,
            )  # fmt: skip
        except (ValueError, TypeError) as error:  # a wrong size or NaN: the error solve() would raise
            raise InvalidCommandError(f"IK targets: {error}") from None
        return self._solution(q, v, e, iterations)

    def _solution(self, q: np.ndarray, v: np.ndarray, e: np.ndarray, iterations: int) -> IKSolution:
        """The :class:`IKSolution` of a solve's q_des, v_des, task errors e (18) and iterations."""
        # e's rows of 3: left foot position, orientation, right foot position, orientation, COM, torso.
        # In floats: numpy's norm and max cost more than the 18 numbers (twice per policy step).
        x = e.tolist()
        left_p, left_r, right_p, right_r, com, torso = (
            math.sqrt(a * a + b * b + c * c) for a, b, c in zip(x[0::3], x[1::3], x[2::3], strict=True)
        )
        return IKSolution(
            q,
            v,
            q[7:].copy(),
            v[6:].copy(),
            max(map(abs, x)) < self.tolerance,
            iterations,
            max(left_p, right_p),
            max(left_r, right_r),
            com,
            torso,
        )

    def _gauss_newton(self, q: np.ndarray, targets: IKTargets) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """The reference iteration (module docstring): (q_des, v_des, task errors e, iterations)."""
        J = self._kinematics(q)
        e = self._errors(targets)
        cost = self._objective(q, e)
        iterations = halvings = 0
        dq = None  # the step from q, halved while it does not lower Φ
        while self._task_error_max(e) >= self.tolerance and iterations < self.max_iterations:
            if dq is None:
                JW = J.T * self._row_weights
                g = JW @ e
                g[6:] += self.weights.posture * (self.nominal[7:] - q[7:])
                dq = np.linalg.solve(JW @ J + np.diag(self._regulariser), g)
                norm = float(np.linalg.norm(dq))
                if norm > self.max_step:
                    dq *= self.max_step / norm
            q_next = pin.integrate(self.model, q, dq)
            q_next[7:] = np.clip(q_next[7:], self._lower, self._upper)
            J_next = self._kinematics(q_next)
            e_next = self._errors(targets)
            cost_next = self._objective(q_next, e_next)
            iterations += 1
            if cost_next < cost:
                q, J, e, cost = q_next, J_next, e_next, cost_next
                dq, halvings = None, 0
            elif halvings == MAX_HALVINGS:
                break
            else:
                dq *= 0.5
                halvings += 1
        return q, self._velocities(J, targets), e, iterations

    def _objective(self, q: np.ndarray, e: np.ndarray) -> float:
        """Φ(q) of the module docstring from the task errors e at q."""
        joints = self.nominal[7:] - q[7:]
        return float(e @ (self._row_weights * e)) + self.weights.posture * float(joints @ joints)

    def joint_velocities(self, q: np.ndarray, targets: IKTargets) -> np.ndarray:
        """v_des (nv,) realising the task velocities of ``targets`` at configuration q."""
        return self._velocities(self._kinematics(self._configuration(q, "q")), targets)

    def _velocities(self, J: np.ndarray, targets: IKTargets) -> np.ndarray:
        xdot = np.concatenate(
            [targets.left_foot_velocity, targets.right_foot_velocity, targets.com_velocity,
             targets.torso_angular_velocity]
        )  # fmt: skip
        JW = J.T * self._row_weights
        return np.linalg.solve(JW @ J + np.diag(self._regulariser), JW @ xdot)

    @staticmethod
    def _task_error_max(e: np.ndarray) -> float:
        return float(np.max(np.abs(e)))

    def _configuration(self, q: object, name: str) -> np.ndarray:
        q = finite_vector(q, self.nq, name).copy()
        quaternion = q[3:7]
        norm = math.sqrt(quaternion @ quaternion)
        if not 0.5 < norm < 2.0:
            raise InvalidCommandError(f"{name}[3:7] must be a unit quaternion (x, y, z, w), norm {norm}")
        q[3:7] /= norm
        return q


def _rotation(value: object, name: str) -> np.ndarray:
    R = np.array(value, dtype=float)  # a copy
    if R.shape != (3, 3) or not all(map(math.isfinite, flat := R.ravel().tolist())):
        raise InvalidCommandError(f"{name} must be a finite 3 x 3 rotation matrix, got shape {R.shape}")
    # RᵀR = I and det R = +1 on the nine floats: numpy's calls cost ~10x more on a 3 x 3, and the
    # IK validates three rotations per solve.
    a, b, c, d, e, f, g, h, i = flat
    gram = (
        a * a + d * d + g * g - 1.0, b * b + e * e + h * h - 1.0, c * c + f * f + i * i - 1.0,
        a * b + d * e + g * h, a * c + d * f + g * i, b * c + e * f + h * i,
    )  # fmt: skip
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if max(map(abs, gram)) > 1e-6 or det < 0.0:
        raise InvalidCommandError(f"{name} is not a rotation matrix (RᵀR = I, det R = +1)")
    return R
