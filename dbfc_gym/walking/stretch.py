"""The walker's stretch compiled: :meth:`WalkingController.stretch
<dbfc_gym.walking.walker.WalkingController.stretch>` straight into the rows of the closed loop's
tracking nominal, by a ``dbfc_native.WalkerStretch`` (``native/src/walker.hpp``).

The compiled stretch samples C(t) and steps the preview controller where a sample starts inside
the stretch, samples the swing sole's trajectory and solves the IK where it falls due
(extrapolating q_des in between), with the same operations in the same order as the Python
reference, so the same rows (``tests/test_closed_loop.py`` checks the closed loop against the
walker's Python command at every physics step, bit for bit). In the closed loop it writes each
row as the loop reaches it, and takes the capture-point adaptations of the swing target that fall
due inside the stretch (:meth:`Gait.adapt <dbfc_gym.walking.gait.Gait.adapt>` on the model as the
last DBFC step left it, as :meth:`WalkingController.advance` takes them between stretches; for
that :meth:`StepLimits.clamp <dbfc_gym.walking.footsteps.StepLimits.clamp>` is plain floats), and
watches for the touchdown (the loop stops after the physics step at whose end the swing foot is
down), so that a stretch runs from one lift-off or touchdown to the next: where no event falls due
after a loop it takes the walker's step there (``continued``) and the env drives it again in the
next loop (``envs.walk.WalkEnv.tracking_command``). The state it advances (the preview track's
sample, its controller's X, X_prev and jerk, the IK's last solution, the adaptations) is the
walking package's own: it is read from those objects here and written back after the loop
(:func:`finish_stretch`), so that the walker is left where its Python stretches would have left
it. What depends on the phase alone (the supports, the swing foot, the torso's target, the
weight-transfer bounds) stays in Python (:meth:`WalkingController.stretch_frame
<dbfc_gym.walking.walker.WalkingController.stretch_frame>`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dbfc_gym.errors import InvalidCommandError
from dbfc_gym.model.native import compiled_core
from dbfc_gym.walking.footsteps import lateral_sign
from dbfc_gym.walking.preview import CLOCK_SLACK

if TYPE_CHECKING:
    from dbfc_gym.walking.walker import WalkingController

_NO_SWING = (np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0, 0.0, 0.0, np.zeros(0), np.zeros((0, 2)), 0.0)


def compiles(walker: WalkingController) -> bool:
    """Whether ``walker``'s stretch can be compiled: its IK and preview controller are compiled."""
    return walker.ik._engine is not None and walker.preview.controller._kernel is not None


def begin_stretch(
    walker: WalkingController,
    times: np.ndarray,
    nominal: object,
    step_times: np.ndarray | None = None,
    touchdown: tuple[int | None, float] = (None, 0.0),
) -> object:
    """The compiled stretch (a ``dbfc_native.WalkerStretch``) writing the rows of the tracking
    ``nominal`` (a ``dbfc_native.TrackingNominal`` built from a ``stretch_frame``: its gains, torso and
    swing settings and force limits, no rows) for the DBFC steps at ``times`` [s], from ``walker``'s
    state. With ``step_times`` (every physics step's time of the closed loop's run) the loop writes
    each row as it reaches it, after the capture-point adaptations due at the physics steps before
    it (as :meth:`WalkingController.advance` takes them: single support, ``adapt_gain`` > 0), and
    ``touchdown`` = (the swing foot's MjModel body, the F_z [N] above which the plant reports it
    down) has the loop stop after the physics step at whose end the due touchdown is found
    (:meth:`~dbfc_gym.walking.gait.Gait.touchdown_found`), and a double-support stretch can go on
    up to its lift-off; without ``step_times``, every row now, as :meth:`WalkingController.stretch`
    computes them. Either way :func:`finish_stretch` hands its
    state back to the walker afterwards."""
    track, gait, ik = walker.preview, walker.gait, walker.ik
    controller, swing, held = track.controller, gait.swing, walker._ik_solution
    if swing is None:
        side, swing_args = -1, _NO_SWING
    else:
        tr = swing.trajectory
        side = ("left", "right").index(swing.side)
        swing_args = (tr.start, tr.end, tr.duration, tr.apex, tr.start_time, tr.start_yaw, tr.yaw_change,
                      swing._starts, swing._deltas, swing.touchdown_time)  # fmt: skip
    left, right = (gait.feet[s] for s in ("left", "right"))
    plan_times, plan_points = walker.plan.zmp_breakpoints()
    no_joints = np.zeros(0)
    try:
        stretch = compiled_core().WalkerStretch(
            walker.reference_height, CLOCK_SLACK, walker.params.touchdown_speed, controller._kernel, plan_times,
            plan_points, track._t, track.dt, track._X, track._u, controller._X, controller._X_prev, controller._jerk,
            ik._engine, held is not None, walker._ik_time if held is not None else 0.0, walker.params.ik_period,
            ik.nominal if walker._ik_q is None else walker._ik_q,
            no_joints if held is None else held.joint_positions, no_joints if held is None else held.joint_velocities,
            left.position3(gait.feet_z["left"]), left.yaw, right.position3(gait.feet_z["right"]), right.yaw, side,
            *swing_args,
        )  # fmt: skip
        if step_times is None:
            stretch.fill(nominal, times)
            return stretch
        p, single = walker.params, swing is not None and not gait.double_support
        if single and p.adapt_gain > 0.0:
            adapt_time, plan = gait.adaptation_state()
            stance, limits = plan.foot(plan.stance), gait.planner.limits
            stretch.set_adaptation(
                p.adapt_gain, p.adapt_until, p.preview_dt, walker.omega, limits.max_forward, limits.max_backward,
                limits.min_width, limits.max_width, lateral_sign(plan.steps[0].side),
                np.array([stance.x, stance.y, stance.yaw]), np.array([(s.x, s.y) for s in plan.steps]),
                np.asarray(plan.zmp_start, dtype=float), plan.stop, adapt_time, swing.target[:2].copy(),
            )  # fmt: skip
        if single and touchdown[0] is not None:
            stretch.set_touchdown(touchdown[0], p.touchdown_search, touchdown[1])
        elif gait.double_support:
            stretch.set_lift_off(gait.next_event_time())
        stretch.drive(nominal, times, step_times)
    except ValueError as error:  # non-finite IK targets or walker state: the error WholeBodyIK.solve_level raises
        raise InvalidCommandError(f"walker stretch: {error}") from None
    return stretch


def finish_stretch(walker: WalkingController, stretch: object) -> None:
    """Hand ``stretch``'s state back to ``walker``: the preview controller's and the IK's, as
    :meth:`WalkingController.stretch` leaves them, and the adaptations it took
    (:meth:`~dbfc_gym.walking.gait.Gait.take_adaptations`)."""
    track, ik = walker.preview, walker.ik
    controller = track.controller
    # In place (a returned array costs more than its copy): the track's and its controller's arrays.
    track._t = stretch.preview_into(track._X, track._u, controller._X, controller._X_prev, controller._jerk)
    q, v, errors = np.empty(ik.nq), np.empty(ik.nv), np.empty(18)
    solves, ik_time, iterations = stretch.ik_into(q, v, errors)
    if solves:
        walker._ik_solution = ik._solution(q, v, errors, iterations)
        walker._ik_q = walker._ik_solution.q
        walker._ik_time = ik_time
    taken = stretch.take_adaptations()
    if taken is not None:
        _, _, t, shift = taken
        walker.gait.take_adaptations(t, shift, stretch.swing_corrections)
