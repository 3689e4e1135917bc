"""The physical command the DBFC layer executes each control step.

A :class:`Command` is what an agent's action (or a scripted controller) is turned into: desired COM
acceleration C̈_des [m/s²], desired rate of change of centroidal angular momentum L̇_des [N·m],
virtual-model-control task wrenches (eq 21-23), which contacts support the robot and, for feet in
swing, their desired accelerations P̈_des (eq 35). Constructors validate: NaN/inf or wrong shapes raise
:class:`~dbfc_gym.errors.InvalidCommandError` (a ``ValueError``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from dbfc_gym.validation import finite_scalar, finite_vector


@dataclass(frozen=True)
class TaskWrench:
    """A VMC task wrench W_task = [F_task; M_task] of eq (23), world axes.

    It is the wrench the robot exerts at the point P^i of ``frame`` on its environment (a held
    object, or the virtual spring of a VMC task): the ground contacts supply it through eq (21) and
    the joints produce it through the Jacobian transpose in eq (22).

    Attributes:
        frame: MJCF site or body name the wrench acts on.
        force: F_task [N], world axes.
        torque: M_task [N·m], world axes.
        point: P^i, world position of the point of application [m]; ``None`` = frame origin.
    """

    frame: str
    force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    torque: np.ndarray = field(default_factory=lambda: np.zeros(3))
    point: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", finite_vector(self.force, 3, f"task {self.frame} force"))
        object.__setattr__(self, "torque", finite_vector(self.torque, 3, f"task {self.frame} torque"))
        if self.point is not None:
            object.__setattr__(self, "point", finite_vector(self.point, 3, f"task {self.frame} point"))

    @property
    def wrench(self) -> np.ndarray:
        """W_task = [F_task; M_task] (6,) [N, N·m]."""
        return np.concatenate([self.force, self.torque])


@dataclass(frozen=True)
class Command:
    """Desired centroidal motion, task wrenches and contact state for one control step.

    Attributes:
        com_acceleration: C̈_des [m/s²], world axes (eq 1, 24, 34).
        angular_momentum_rate: L̇_des [N·m] about the COM, world axes (eq 1).
        tasks: VMC task wrenches (eq 21-23).
        contacts: names of the contact surfaces in support; ``None`` = all of the controller's.
        swing_accelerations: P̈_des [m/s², rad/s²] (6,) per non-supporting foot, eq (35); a
            contact surface that is neither in ``contacts`` nor here is left free.
        joint_targets: q_des [rad] for the joint feedback of eq (25); ``None`` = the controller's
            default posture.
        joint_velocity_targets: q̇_des [rad/s] for eq (25); ``None`` = zero.
        normal_force_limits: an upper bound on F_z (along the surface normal) per supporting
            contact [N], one more row of B F <= c (8): how a walker shifts the weight onto and
            off a foot continuously around touchdown and lift-off. It must be >= the contact's
            f_min.
    """

    com_acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_momentum_rate: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tasks: Sequence[TaskWrench] = ()
    contacts: Sequence[str] | None = None
    swing_accelerations: Mapping[str, np.ndarray] = field(default_factory=dict)
    joint_targets: np.ndarray | None = None
    joint_velocity_targets: np.ndarray | None = None
    normal_force_limits: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "com_acceleration", finite_vector(self.com_acceleration, 3, "com_acceleration"))
        set_(
            self,
            "angular_momentum_rate",
            finite_vector(self.angular_momentum_rate, 3, "angular_momentum_rate"),
        )
        set_(self, "tasks", tuple(self.tasks))
        if self.contacts is not None:
            set_(self, "contacts", tuple(self.contacts))
        # Copies, validated (a Command is made every policy step: an empty one without a comprehension).
        swing, limits = self.swing_accelerations, self.normal_force_limits
        set_(
            self,
            "swing_accelerations",
            {k: finite_vector(a, 6, f"swing acceleration of {k}") for k, a in swing.items()} if swing else {},
        )
        set_(
            self,
            "normal_force_limits",
            {k: finite_scalar(f, f"normal force limit of {k}") for k, f in limits.items()} if limits else {},
        )
        for name in ("joint_targets", "joint_velocity_targets"):
            value = getattr(self, name)
            if value is not None:
                set_(self, name, finite_vector(value, np.size(value), name))
