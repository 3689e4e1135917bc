"""The two-stage DBFC step (or the joint QP of eq 18) in C++: the glue between a
:class:`~dbfc_gym.dbfc.controller.DBFCController` and ``dbfc_native.Controller``.

The compiled step does the arithmetic of :meth:`DBFCController.formulate`, :class:`ContactWrenchQP`
(eiquadprog instead of daqp: the same optimum), :class:`DBFCInverseDynamics` and
:meth:`DBFCController.finish`; this module hands it the controller's configuration once (the
contact rows of eq (8)-(13) come from :meth:`ContactSurface.local_inequalities`, so they keep one
definition) and, every step, the validated :class:`Command` as arrays.
"""

from __future__ import annotations

from collections.abc import Sequence
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from dbfc_gym.dbfc.command import Command
from dbfc_gym.dbfc.contact_qp import ContactPath, ContactSolution
from dbfc_gym.dbfc.inverse_dynamics import InverseDynamicsSolution
from dbfc_gym.dbfc.output import ControlOutput
from dbfc_gym.errors import DBFCError

if TYPE_CHECKING:
    from dbfc_gym.dbfc.controller import DBFCController

_NO_INDEX = np.zeros(0, dtype=np.int64)
_NO_ROWS3, _NO_ROWS6 = np.zeros((0, 3)), np.zeros((0, 6))
_NO_VALUES = np.zeros(0)


class NativeStep:
    """The compiled twin of ``controller`` (two-stage or joint QP, pyramid friction).

    Args:
        controller: the Python controller whose contacts, weights, gains and limits it shares;
            its robot must be a :class:`~dbfc_gym.model.native.NativeRobotModel`.
        module: ``dbfc_native``.
    """

    def __init__(self, controller: DBFCController, module: ModuleType) -> None:
        self.controller = controller
        names = list(controller.contacts)
        self._index = {name: i for i, name in enumerate(names)}
        qp, regularization = controller.contact_qp, controller.inverse_dynamics.regularization
        robot = controller.robot
        self.engine = module.Controller(
            robot.engine,
            [controller.contact_frame(n) for n in names],
            [controller.contacts[n].local_inequalities(False) for n in names],
            qp.weights,
            qp.residual_weights,
            qp.tolerance,
            float(regularization[0]),
            float(regularization[-1]),
            controller.joint_kp,
            controller.joint_kd,
            robot.torque_limit,
            [int(i) for i in robot.actuator_dofs],
            controller.default_posture,
        )
        self._solve = self.engine.solve_full_qp if controller.method == "full_qp" else self.engine.solve
        self._paths = tuple(ContactPath(name) for name in module.CONTACT_PATHS)
        self._supports: dict[tuple[str, ...], np.ndarray] = {}

    def solve(self, command: Command, names: Sequence[str]) -> ControlOutput:
        """The step for a validated ``command`` whose supporting contacts are ``names``."""
        index = self._index
        tasks = command.tasks
        if tasks:
            frames = np.array([self.controller.task_frame(t.frame) for t in tasks], dtype=np.int64)
            points = np.array([np.full(3, np.nan) if t.point is None else t.point for t in tasks])
            wrenches = np.array([t.wrench for t in tasks])
        else:
            frames, points, wrenches = _NO_INDEX, _NO_ROWS3, _NO_ROWS6
        swing, limits = command.swing_accelerations, command.normal_force_limits
        supports = self._supports.get(names)
        if supports is None:
            supports = self._supports[names] = np.array([index[n] for n in names], dtype=np.int64)
        try:
            out = self._solve(
                supports,
                command.com_acceleration,
                command.angular_momentum_rate,
                frames,
                points,
                wrenches,
                np.array([index[n] for n in swing], dtype=np.int64) if swing else _NO_INDEX,
                np.array(list(swing.values())) if swing else _NO_ROWS6,
                np.array([index[n] for n in limits], dtype=np.int64) if limits else _NO_INDEX,
                np.array(list(limits.values()), dtype=float) if limits else _NO_VALUES,
                command.joint_targets,
                command.joint_velocity_targets,
            )
        except RuntimeError as error:  # the compiled step refuses to return a non-finite result
            raise DBFCError(f"{error}: please report this state") from error
        contact = ContactSolution(out.wrenches, self._paths[out.path], out.status, out.residual, out.violation)
        return ControlOutput(
            ctrl=out.ctrl,
            tau=out.tau,
            tau_ff=out.tau_ff,
            tau_fb=out.tau_fb,
            clipped=out.clipped,
            contact=contact,
            contact_names=tuple(names),
            dynamics=InverseDynamicsSolution(out.qdd, out.tau_ff, out.dynamics_residual),
            centroidal_target=out.centroidal_target,
        )
