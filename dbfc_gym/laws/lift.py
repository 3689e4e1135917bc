"""Lifting with virtual model control and COP force feedback (Sections V-C and V-D).

- :func:`lift_force`: the lift VMC law of eq (29), F_lift = K_p (P_des - P) - K_d Ṗ + m_ff g;
- :func:`lift_task_wrenches`: F_lift as VMC task wrenches at the hands: the contacts supply it
  with its moment about the COM through eq (30), the arm joints through J_liftᵀ F_lift, eq (31);
- :class:`CopIntegrator`: the COP force feedback of eq (32), which shifts the COM target so that
  the measured COP returns to the desired one under an unmodelled load.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dbfc_gym.dbfc.command import TaskWrench
from dbfc_gym.errors import ConfigurationError


def lift_force(
    height_target: float,
    height: float,
    velocity: float,
    kp: float,
    kd: float,
    feedforward_mass: float,
    gravity: float,
) -> float:
    """F_lift [N] of eq (29) with a derivative term and a feed-forward mass.

    Args:
        height_target, height: P_des, P: the held object's height [m].
        velocity: Ṗ [m/s].
        kp: K_p [N/m]; kd: K_d [N·s/m].
        feedforward_mass: m_ff, the load expected in the hands [kg].
        gravity: |g| [m/s²].
    """
    return kp * (height_target - height) - kd * velocity + feedforward_mass * gravity


def lift_task_wrenches(force: float, hands: Sequence[str]) -> tuple[TaskWrench, ...]:
    """F_lift [N] (upward positive) shared equally by the ``hands`` frames as vertical VMC task
    forces, eq (30)-(31)."""
    share = force / len(hands)
    return tuple(TaskWrench(hand, force=[0.0, 0.0, share]) for hand in hands)


class CopIntegrator:
    """COP force feedback, eq (32): C_des = C_centre + (K_i / T_0) ∫ (COP_des - COP) dt.

    Its state is the COM target shift (x, y) [m], each component limited to ±``limit``.

    Args:
        ki: K_i [-] (0 switches the feedback off).
        t0: T_0 [s]; the time constant of the loop is T_0 / K_i.
        limit: bound on each component of the shift [m].
    """

    def __init__(self, ki: float, t0: float, limit: float) -> None:
        if t0 <= 0.0 or limit < 0.0 or not np.isfinite(ki):
            raise ConfigurationError(f"COP integrator needs T_0 > 0, limit >= 0, finite K_i; got {t0}, {limit}, {ki}")
        self.ki, self.t0, self.limit = float(ki), float(t0), float(limit)
        self.shift = np.zeros(2)

    def reset(self) -> None:
        """Zero the integral."""
        self.shift = np.zeros(2)

    def update(self, cop_target: np.ndarray, cop: np.ndarray, dt: float) -> None:
        """Integrate COP_des - COP [m] (world, x and y used) over ``dt`` [s]; a NaN COP (no contact)
        leaves the state unchanged."""
        if self.ki == 0.0 or not np.all(np.isfinite(cop)):
            return
        error = cop_target[:2] - cop[:2]
        self.shift += (self.ki / self.t0) * error * dt
        np.clip(self.shift, -self.limit, self.limit, out=self.shift)
