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
        self._supports: dict[tuple[str, ...], list[int]] = {}

    def solve(self, command: Command, names: Sequence[str]) -> ControlOutput:
        """The step for a validated ``command`` whose supporting contacts are ``names``."""
        index = self._index
        tasks = command.tasks
        # Index arguments go as lists (nanobind converts them ~4x faster than numpy int arrays),
        # empty ones as None.
        if tasks:
            frames = [self.controller.task_frame(t.frame) for t in tasks]
            points = np.array([np.full(3, np.nan) if t.point is None else t.point for t in tasks])
            wrenches = np.array([t.wrench for t in tasks])
        else:
            frames, points, wrenches = [], None, None
        swing, limits = command.swing_accelerations, command.normal_force_limits
        supports = self._supports.get(names)
        if supports is None:
            supports = self._supports[names] = [index[n] for n in names]
        try:
            out = self._solve(
                supports,
                command.com_acceleration,
                command.angular_momentum_rate,
                frames,
                points,
                wrenches,
                [index[n] for n in swing] if swing else [],
                np.array(list(swing.values())) if swing else None,
                [index[n] for n in limits] if limits else [],
                np.array(list(limits.values()), dtype=float) if limits else None,
                command.joint_targets,
                command.joint_velocity_targets,
            )
        except RuntimeError as error:  # the compiled step refuses to return a non-finite result
            raise DBFCError(f"{error}: please report this state") from error
        return NativeControlOutput(out, tuple(names), self._paths)


class NativeControlOutput(ControlOutput):
    """A :class:`ControlOutput` read from the compiled step's result as it is asked for: the env
    reads ``ctrl`` every physics step and the diagnostics once per policy step, so the arrays
    nobody reads are never made."""

    __slots__ = ("_out", "_paths")

    def __init__(self, out, contact_names: tuple[str, ...], paths: tuple[ContactPath, ...]) -> None:
        self._out, self._paths = out, paths
        object.__setattr__(self, "contact_names", contact_names)

    ctrl = property(lambda self: self._out.ctrl)
    tau = property(lambda self: self._out.tau)
    tau_ff = property(lambda self: self._out.tau_ff)
    tau_fb = property(lambda self: self._out.tau_fb)
    clipped = property(lambda self: self._out.clipped)
    centroidal_target = property(lambda self: self._out.centroidal_target)

    @property
    def contact(self) -> ContactSolution:
        out = self._out
        return ContactSolution(out.wrenches, self._paths[out.path], out.status, out.residual, out.violation)

    @property
    def dynamics(self) -> InverseDynamicsSolution:
        out = self._out
        return InverseDynamicsSolution(out.qdd, out.tau_ff, out.dynamics_residual)
