"""The DBFC layer's one entry point: MuJoCo state + :class:`Command` -> joint torques + diagnostics.

One control step (Fig. 1 of the paper):

    state -> RobotModel (M, N, J, J̇q̇, C, L)
          -> centroidal model K F = u with task offsets              eq (1)-(5), (21)
          -> contact wrenches F̂ (QP, direct or least squares)        eq (6)-(15)
          -> z = [q̈, τ_ff] by the weighted pseudo-inverse            eq (19)-(20), (22), (35)
             (or q̈, τ, F together: the constrained QP of eq (18))
          -> τ = τ_ff + τ_fb, clipped to the actuator limits          eq (25)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from dbfc_gym.dbfc.centroidal import centroidal_matrix, centroidal_target
from dbfc_gym.dbfc.command import Command
from dbfc_gym.dbfc.contact import ContactSurface, foot_contacts, rotate_rows
from dbfc_gym.dbfc.contact_qp import ContactPath, ContactSolution, ContactWrenchQP
from dbfc_gym.dbfc.inverse_dynamics import DBFCInverseDynamics, InverseDynamicsSolution, PostureReference
from dbfc_gym.dbfc.native_step import NativeStep
from dbfc_gym.dbfc.output import ControlOutput
from dbfc_gym.dbfc.problem import DBFCProblem
from dbfc_gym.dbfc.whole_body_qp import WholeBodyQP
from dbfc_gym.errors import ConfigurationError, DBFCError, InvalidCommandError, UnknownFrameError
from dbfc_gym.model.native import native_module, resolve_backend, robot_model
from dbfc_gym.model.robot import RobotModel

METHODS = ("two_stage", "full_qp")
"""``two_stage``: contact QP then eq (20) (the paper's DBFC); ``full_qp``: eq (18), and the two-stage
step where eq (18) has no solution (the torque limits with (16)-(17) and the contacts; its status
then reads ``"joint QP <status>; two-stage <status>"``)."""
FRICTION_MODELS = ("pyramid", "cone")
"""``pyramid``: eq (12)-(13); ``cone``: the exact cone (11) as a second-order cone."""
_NORMAL_FORCE_ROW = np.array([[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])
"""F_z in the contact frame, the row of a :attr:`Command.normal_force_limits` bound."""


def joint_feedback(
    q: np.ndarray,
    qd: np.ndarray,
    q_target: np.ndarray,
    qd_target: np.ndarray | None,
    kp: float | np.ndarray,
    kd: float | np.ndarray,
) -> np.ndarray:
    """τ_fb = K_p (q_des - q) + K_d (q̇_des - q̇) [N·m], eq (25); K_p [N·m/rad], K_d [N·m·s/rad].

    Part of every DBFC step: it adds stiffness to the joints whose motion the centroidal model
    does not determine (``q̇_des`` None: zero)."""
    qd_err = -np.asarray(qd) if qd_target is None else np.asarray(qd_target) - qd
    return kp * (np.asarray(q_target) - q) + kd * qd_err


class DBFCController:
    """Dynamic Balance Force Control with virtual model control tasks (DBFC-VMC).

    Args:
        robot: the controller's model (:func:`~dbfc_gym.model.native.robot_model`); the bundled
            humanoid on ``backend`` by default.
        contacts: contact surfaces by name; the robot's two feet (:func:`foot_contacts`) by
            default. Hands or other surfaces may be added.
        solver: QP back-end of the python backend's contact QP (``"daqp"`` by default,
            ``"clarabel"``). With ``method="full_qp"`` the joint QP uses it too (clarabel if this is
            daqp and the friction model is the cone). The native backend uses eiquadprog.
        method: ``"two_stage"`` or ``"full_qp"`` (:data:`METHODS`).
        friction: ``"pyramid"`` or ``"cone"`` (:data:`FRICTION_MODELS`); the cone needs clarabel.
        joint_kp, joint_kd: gains of eq (25) [N·m/rad], [N·m·s/rad], scalar or (na,); the robot
            description's by default.
        default_posture: q_des [rad] of eq (25) when the command gives none; the robot's
            standing keyframe by default.
        contact_weights: diagonal of W per contact in eq (6)/(14).
        residual_weights: diagonal of Q in eq (14) on the [force; moment] rows of K F - u: how the
            least-squares fallback trades COM acceleration against angular momentum rate.
        qdd_weight, tau_weight: regularisation W of eq (20).
        posture: joints whose q̈ eq (20) pulls toward a PD of the posture instead of zero
            (:class:`~dbfc_gym.dbfc.inverse_dynamics.PostureReference`; beyond the paper); two-stage
            method only. None: the paper's eq (20).
        backend: ``"native"`` (the compiled step, :mod:`dbfc_gym.model.native`) or ``"python"``
            (the reference); by default native when it loads (else python, with one warning),
            python for what only it does (``friction="cone"``, ``solver="clarabel"``) or when
            ``robot`` is a python-backend model.
    """

    def __init__(
        self,
        robot: RobotModel | None = None,
        contacts: Mapping[str, ContactSurface] | None = None,
        solver: str | None = None,
        method: str = "two_stage",
        friction: str = "pyramid",
        joint_kp: float | np.ndarray | None = None,
        joint_kd: float | np.ndarray | None = None,
        default_posture: np.ndarray | None = None,
        contact_weights: Sequence[float] = (1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3),
        residual_weights: Sequence[float] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
        qdd_weight: float = 1e-6,
        tau_weight: float = 1e-8,
        posture: PostureReference | None = None,
        backend: str | None = None,
    ) -> None:
        if method not in METHODS:
            raise ConfigurationError(f"unknown method {method!r}; choose one of {METHODS}")
        if posture is not None and method != "two_stage":
            raise ConfigurationError("the posture reference is a term of eq (20): method='two_stage' only")
        if friction not in FRICTION_MODELS:
            raise ConfigurationError(f"unknown friction model {friction!r}; choose one of {FRICTION_MODELS}")
        self.backend = _choose_backend(backend, robot, friction, solver)
        """``"native"`` or ``"python"``: where :meth:`update` and :meth:`solve` run."""
        solver = "daqp" if solver is None else solver
        self.robot = robot if robot is not None else robot_model("humanoid", self.backend)
        if self.backend == "native" and self.robot.backend != "native":
            raise ConfigurationError("backend='native' needs a native robot model: robot_model(robot, 'native')")
        spec = self.robot.spec
        self.contacts: dict[str, ContactSurface] = dict(contacts if contacts is not None else foot_contacts(spec))
        self._contact_frames = {name: self.robot.frame_id(s.frame) for name, s in self.contacts.items()}
        self.method = method
        self.friction_cone = friction == "cone"
        self.contact_qp = ContactWrenchQP(solver, contact_weights, residual_weights)
        if self.friction_cone and not self.contact_qp.solver.supports_cones:
            raise ConfigurationError(f"friction='cone' needs a conic solver, not {solver!r}: use 'clarabel'")
        self.posture = posture
        self.posture_dofs: list[int] = []
        """Velocity indices of the posture's joints (6 + the joint's index)."""
        qdd_weights = np.full(self.robot.nv, float(qdd_weight))
        if posture is not None:
            names = self.robot.joint_names
            if unknown := [j for j in posture.joints if j not in names]:
                raise UnknownFrameError(f"posture joints {unknown} are not joints of {spec.name}")
            self.posture_dofs = [6 + names.index(j) for j in posture.joints]
            qdd_weights[self.posture_dofs] *= posture.weight
        self.inverse_dynamics = DBFCInverseDynamics(self.robot.nv, qdd_weights, tau_weight)
        full_solver = solver if not (self.friction_cone and solver == "daqp") else "clarabel"
        self.whole_body_qp = WholeBodyQP(self.contact_qp, self.robot.torque_limit, full_solver, qdd_weight, tau_weight)
        na = self.robot.na
        joint_kp = spec.joint_kp if joint_kp is None else joint_kp
        joint_kd = spec.joint_kd if joint_kd is None else joint_kd
        self.joint_kp = np.broadcast_to(np.asarray(joint_kp, dtype=float), (na,)).copy()
        self.joint_kd = np.broadcast_to(np.asarray(joint_kd, dtype=float), (na,)).copy()
        if default_posture is None:
            default_posture = self.robot.keyframes[spec.stand_keyframe][7:]
        self.default_posture = np.asarray(default_posture, dtype=float)
        self._task_frames: dict[str, int] = {}
        self._local_rows = {name: s.local_inequalities(self.friction_cone) for name, s in self.contacts.items()}
        self._native = NativeStep(self, native_module()) if self.backend == "native" else None

    def compute(self, qpos: np.ndarray, qvel: np.ndarray, command: Command) -> ControlOutput:
        """Joint torques that realise ``command`` at the MuJoCo state (qpos, qvel).

        Equivalent to :meth:`update` then :meth:`solve`; call those two separately when the
        command itself depends on the model terms (COM, L) of this state.

        Raises:
            InvalidCommandError: NaN/inf or wrongly shaped state or command entries.
            UnknownFrameError: a task frame or contact name the model does not have.
        """
        self.update(qpos, qvel)
        return self.solve(command)

    def update(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Compute the model terms at the MuJoCo state (qpos, qvel); read them from ``self.robot``."""
        self.robot.update_from_mujoco(qpos, qvel)

    def solve(self, command: Command) -> ControlOutput:
        """Joint torques for ``command`` at the state of the last :meth:`update`."""
        if self._native is not None:
            return self._native.solve(command, self.checked_supports(command))
        problem = self.formulate(command)
        if self.method == "two_stage":
            contact, dynamics = self._two_stage(problem)
        else:
            contact, dynamics = self.whole_body_qp.solve(self.robot.M, self.robot.N, problem)
            if contact.path is ContactPath.FAILED:
                # No q̈, τ, F meets (16)-(17), the contacts and the torque limits together: the
                # two-stage step (its torques clipped by finish) rather than zero torque.
                failed = contact.status
                contact, dynamics = self._two_stage(problem)
                contact = contact._replace(status=f"joint QP {failed}; two-stage {contact.status}")
        return self.finish(command, problem, contact, dynamics)

    def _two_stage(self, problem: DBFCProblem) -> tuple[ContactSolution, InverseDynamicsSolution]:
        """Stages 2 and 3 of the paper's DBFC: the contact QP (6)-(15), then eq (20)."""
        contact = self.contact_qp.solve(problem.K, problem.u, problem.B, problem.c, problem.cones)
        return contact, self.inverse_dynamics_for(problem, contact)

    @property
    def native_step(self) -> NativeStep | None:
        """The compiled step (:class:`~dbfc_gym.dbfc.native_step.NativeStep`) on the native backend,
        else None."""
        return self._native

    def formulate(self, command: Command) -> DBFCProblem:
        """Stage 1: the centroidal model (1)-(5), (21), contact constraints (8)-(13), foot and task
        Jacobians, for ``command`` at the last :meth:`update`."""
        robot = self.robot
        names = self._supports(command)
        nc = len(names)
        rows = [self._local_rows[name] for name in names]
        for name, f_max in command.normal_force_limits.items():
            B_local, c_local = self._local_rows[name]
            rows[names.index(name)] = (np.vstack([B_local, _NORMAL_FORCE_ROW]), np.append(c_local, f_max))
        n_rows = [len(c) for _, c in rows]
        B = np.zeros((sum(n_rows), 6 * nc))
        c = np.concatenate([c for _, c in rows])
        cones = []
        points, jacobians, drifts = [], [], []
        start = 0
        for i, name in enumerate(names):
            frame = self._contact_frames[name]
            rotation = robot.frame_rotation(frame)
            points.append(robot.frame_position(frame))
            jacobians.append(robot.frame_jacobian(frame))
            drifts.append(robot.frame_bias_acceleration(frame))
            B[start : start + n_rows[i], 6 * i : 6 * i + 6] = rotate_rows(rows[i][0], rotation)
            start += n_rows[i]
            if self.friction_cone:
                cone = np.zeros((3, 6 * nc))
                cone[:, 6 * i : 6 * i + 6] = self.contacts[name].cone_rows(rotation)
                cones.append(cone)
        J_contact = np.concatenate(jacobians)
        foot_acc = [np.zeros(6 * nc)]
        for name, acc in command.swing_accelerations.items():
            frame = self._contact_frames[name]
            jacobians.append(robot.frame_jacobian(frame))
            drifts.append(robot.frame_bias_acceleration(frame))
            foot_acc.append(acc)

        task_points, task_wrenches = [], []
        task_force = np.zeros(robot.nv)
        for task in command.tasks:
            frame = self.task_frame(task.frame)
            point = robot.frame_position(frame) if task.point is None else task.point
            wrench = task.wrench
            task_points.append(point)
            task_wrenches.append(wrench)
            task_force += robot.point_jacobian(frame, point).T @ wrench

        com = robot.com
        u = centroidal_target(
            robot.mass,
            robot.gravity,
            com,
            command.com_acceleration,
            command.angular_momentum_rate,
            task_points,
            task_wrenches,
        )
        reference = None
        if self.posture is not None:
            q_des = self._joint_targets(command)[0]
            q, qd = robot.joint_positions, robot.joint_velocities
            reference = self.posture.acceleration(q, qd, q_des, self.posture_dofs)
        return DBFCProblem(
            names=names,
            K=centroidal_matrix(points, com),
            u=u,
            B=B,
            c=c,
            cones=cones,
            J_contact=J_contact,
            J=J_contact if len(jacobians) == nc else np.concatenate(jacobians),
            drift=np.concatenate(drifts),
            foot_acceleration=np.concatenate(foot_acc),
            task_force=task_force,
            qdd_reference=reference,
        )

    def inverse_dynamics_for(self, problem: DBFCProblem, contact: ContactSolution) -> InverseDynamicsSolution:
        """Stage 3 of the two-stage method: eq (20) with F̂ from the contact QP."""
        robot = self.robot
        external = problem.J_contact.T @ contact.wrenches.ravel() - problem.task_force
        return self.inverse_dynamics.solve(
            robot.M, robot.N, problem.J, problem.drift, problem.foot_acceleration, external, problem.qdd_reference
        )

    def finish(
        self, command: Command, problem: DBFCProblem, contact: ContactSolution, dynamics: InverseDynamicsSolution
    ) -> ControlOutput:
        """Stage 4: add the joint feedback (25), clip to the actuator limits, package diagnostics."""
        robot = self.robot
        q_des, qd_des = self._joint_targets(command)
        tau_fb = joint_feedback(
            robot.joint_positions, robot.joint_velocities, q_des, qd_des, self.joint_kp, self.joint_kd
        )
        tau_raw = dynamics.tau + tau_fb
        if not np.isfinite(tau_raw @ tau_raw):
            raise DBFCError("non-finite torques from finite inputs: please report this state")
        limit = robot.torque_limit
        tau = np.minimum(np.maximum(tau_raw, -limit), limit)  # np.clip costs 3x more here
        return ControlOutput(
            ctrl=tau[robot.actuator_dofs],
            tau=tau,
            tau_ff=dynamics.tau,
            tau_fb=tau_fb,
            # 1 µN·m of slack: an interior-point QP that holds τ at its limit lands a hair past it.
            clipped=np.abs(tau_raw) > limit + 1e-6,
            contact=contact,
            contact_names=problem.names,
            dynamics=dynamics,
            centroidal_target=problem.u,
        )

    def contact_frame(self, name: str) -> int:
        """The model frame of contact ``name``."""
        return self._contact_frames[name]

    def task_frame(self, name: str) -> int:
        """The model frame of a task's site or body ``name`` (UnknownFrameError if absent)."""
        frame = self._task_frames.get(name)
        if frame is None:
            frame = self._task_frames[name] = self.robot.frame_id(name)
        return frame

    def _supports(self, command: Command) -> tuple[str, ...]:
        """The supporting contacts of ``command``, every contact name and force limit checked."""
        names = tuple(self.contacts) if command.contacts is None else command.contacts
        for name in (*names, *command.swing_accelerations):
            if name not in self.contacts:
                raise UnknownFrameError(f"unknown contact {name!r}; the controller has {sorted(self.contacts)}")
        if not names:
            raise InvalidCommandError("at least one supporting contact is needed")
        for name, f_max in command.normal_force_limits.items():
            if name not in names:
                raise UnknownFrameError(f"normal force limit for {name!r}, which is not a supporting contact")
            if f_max < self.contacts[name].f_min:
                raise InvalidCommandError(f"normal force limit of {name} ({f_max} N) is below its f_min")
        for task in command.tasks:
            self.task_frame(task.frame)
        return names

    def checked_supports(self, command: Command) -> tuple[str, ...]:
        """The supporting contacts of ``command``, with everything the compiled step takes on
        trust checked: contact, task and force-limit names, joint target shapes.

        Raises:
            InvalidCommandError, UnknownFrameError: as :meth:`solve`.
        """
        names = self._supports(command)
        self._joint_targets(command)
        return names

    def _joint_targets(self, command: Command) -> tuple[np.ndarray, np.ndarray | None]:
        """q_des, q̇_des of eq (25) for ``command``, their shapes checked."""
        na = self.robot.na
        q_des = self.default_posture if command.joint_targets is None else command.joint_targets
        if q_des.shape != (na,):
            raise InvalidCommandError(f"joint_targets must have shape ({na},), got {q_des.shape}")
        qd_des = command.joint_velocity_targets
        if qd_des is not None and qd_des.shape != (na,):
            raise InvalidCommandError(f"joint_velocity_targets must have shape ({na},), got {qd_des.shape}")
        return q_des, qd_des


def _choose_backend(backend: str | None, robot: RobotModel | None, friction: str, solver: str | None) -> str:
    """The backend of a controller (see :class:`DBFCController`'s ``backend``)."""
    python_only = friction == "cone" or solver == "clarabel"
    if backend is None:
        if python_only or (robot is not None and robot.backend == "python"):
            return "python"
        return resolve_backend(None)
    backend = resolve_backend(backend)
    if backend == "native" and python_only:
        raise ConfigurationError("the native backend has the friction pyramid and eiquadprog only: backend='python'")
    return backend
