"""Minimum-jerk swing-foot trajectories P(t) for walking (section V-E): "minimum jerk trajectories
are defined between the takeoff position and desired footstep location with a predefined height of
5cm starting and ending with zero velocity". Their accelerations P̈(t) are the swing-foot task
accelerations of eq (35).

Minimum-jerk profile (the 5th-order polynomial with zero velocity and acceleration at both ends),
normalised time τ = (t - t_0)/T ∈ [0, 1], swing duration T [s]:

    s(τ) = 10 τ³ - 15 τ⁴ + 6 τ⁵,   ṡ = (30 τ² - 60 τ³ + 30 τ⁴)/T,   s̈ = (60 τ - 180 τ² + 120 τ³)/T²

- horizontal (x, y) [m]:  p(t) = p_0 + (p_1 - p_0) s(τ) over the whole swing;
- vertical z [m]: two minimum-jerk segments of T/2 each, up from z_0 to the apex
  z_apex = max(z_0, z_1) + h and down to z_1, so the apex is reached exactly at mid-swing and the
  vertical velocity and acceleration vanish at take-off, apex and touchdown;
- yaw [rad]: p_0 -> p_1 along the shorter way round with the same s(τ).

Outside [t_0, t_0 + T] the trajectory is held at its end points (zero velocity and acceleration).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.model.native import compiled_core
from dbfc_gym.model.robot import RobotModel
from dbfc_gym.spatial import rotation_error, yaw_rotation
from dbfc_gym.validation import positive
from dbfc_gym.walking.footsteps import SwingPhase

DEFAULT_APEX_HEIGHT = 0.05
"""Swing apex above the higher end point [m] (the paper's 5 cm)."""


def minimum_jerk(tau: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(s, ds/dτ, d²s/dτ²) of the minimum-jerk profile at τ, clamped to [0, 1] [-]."""
    tau = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    t2 = tau * tau
    t3 = t2 * tau
    s = t3 * (10.0 - 15.0 * tau + 6.0 * t2)
    ds = 30.0 * t2 * (1.0 - 2.0 * tau + t2)
    dds = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2)
    return s, ds, dds


def _minimum_jerk_scalar(tau: float) -> tuple[float, float, float]:
    """:func:`minimum_jerk` for one τ, in float arithmetic."""
    tau = min(max(tau, 0.0), 1.0)
    t2 = tau * tau
    return (
        t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2),
        30.0 * t2 * (1.0 - 2.0 * tau + t2),
        60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2),
    )


class SwingState(NamedTuple):
    """The swing foot's desired motion at one time.

    Attributes:
        position: sole position (x, y, z) [m].
        velocity: sole velocity [m/s].
        acceleration: sole acceleration P̈(t) of eq (35) [m/s²].
        yaw: heading about the vertical [rad].
        yaw_rate: [rad/s].
        yaw_acceleration: [rad/s²].
    """

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: float
    yaw_rate: float
    yaw_acceleration: float


class SwingSamples(NamedTuple):
    """:class:`SwingState` at K times: positions etc. (K, 3), yaws (K,)."""

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray
    yaw_acceleration: np.ndarray


class SwingTrajectory:
    """Minimum-jerk swing from ``start`` to ``end`` over ``duration``, apex ``apex_height`` above the
    higher end point at mid-swing (see the module docstring).

    Args:
        start: take-off sole position (x, y, z) [m].
        end: touchdown sole position (x, y, z) [m].
        duration: swing time T > 0 [s].
        apex_height: h >= 0 [m].
        start_yaw, end_yaw: foot heading at take-off and touchdown [rad].
        start_time: take-off time t_0 [s]; :meth:`evaluate` takes absolute time t.
    """

    def __init__(
        self,
        start: np.ndarray,
        end: np.ndarray,
        duration: float,
        apex_height: float = DEFAULT_APEX_HEIGHT,
        start_yaw: float = 0.0,
        end_yaw: float = 0.0,
        start_time: float = 0.0,
    ) -> None:
        self.start = _point(start, "start")
        self.end = _point(end, "end")
        self.duration = positive(duration, "duration")
        self.apex_height = float(apex_height)
        if not math.isfinite(self.apex_height) or self.apex_height < 0.0:
            raise ConfigurationError(f"apex_height must be a finite number >= 0, got {apex_height}")
        for name, value in (("start_yaw", start_yaw), ("end_yaw", end_yaw), ("start_time", start_time)):
            if not math.isfinite(float(value)):
                raise InvalidCommandError(f"{name} must be finite, got {value}")
        self.start_yaw = float(start_yaw)
        self.yaw_change = float(math.remainder(float(end_yaw) - self.start_yaw, 2.0 * math.pi))
        """end_yaw - start_yaw wrapped into [-π, π] [rad]."""
        self.start_time = float(start_time)
        self.apex: float = max(self.start[2], self.end[2]) + self.apex_height
        """Apex height z_apex [m]."""

    @classmethod
    def from_swing_phase(
        cls, phase: SwingPhase, apex_height: float = DEFAULT_APEX_HEIGHT, ground_height: float = 0.0
    ) -> SwingTrajectory:
        """The swing of a planned step (:meth:`dbfc_gym.walking.footsteps.FootstepPlan.swing_phases`), both
        footsteps at ``ground_height`` [m]."""
        return cls(
            phase.start.position3(ground_height),
            phase.target.position3(ground_height),
            phase.touchdown_time - phase.liftoff_time,
            apex_height,
            phase.start.yaw,
            phase.target.yaw,
            phase.liftoff_time,
        )

    @property
    def end_time(self) -> float:
        """Touchdown time t_0 + T [s]."""
        return self.start_time + self.duration

    def evaluate(self, t: float) -> SwingState:
        """Desired sole position, velocity and acceleration at absolute time ``t`` [s].

        The same numbers as :meth:`sample` at one time, in scalar arithmetic: the walker calls
        this every physics step, where array set-up would cost more than the polynomial."""
        t = float(t)
        if not math.isfinite(t):
            raise InvalidCommandError(f"t must be finite, got {t}")
        T = self.duration
        tau = (t - self.start_time) / T
        inside = 0.0 < tau < 1.0
        s, ds, dds = _minimum_jerk_scalar(tau)
        ds, dds = (ds / T, dds / (T * T)) if inside else (0.0, 0.0)
        x0, y0, z0 = self.start
        dx, dy = self.end[0] - x0, self.end[1] - y0
        # Vertical: up over [0, 1/2], down over [1/2, 1], each a minimum-jerk segment of T/2.
        up = tau < 0.5
        h, dh, ddh = _minimum_jerk_scalar(2.0 * tau if up else 2.0 * tau - 1.0)
        z_from = z0 if up else self.apex
        dz = self.apex - z0 if up else self.end[2] - self.apex
        half = 0.5 * T
        vz, az = (dz * dh / half, dz * ddh / (half * half)) if inside else (0.0, 0.0)
        yaw = self.yaw_change
        return SwingState(
            np.array([x0 + dx * s, y0 + dy * s, z_from + dz * h]),
            np.array([dx * ds, dy * ds, vz]),
            np.array([dx * dds, dy * dds, az]),
            self.start_yaw + yaw * s,
            yaw * ds,
            yaw * dds,
        )

    def sample(self, times: np.ndarray) -> SwingSamples:
        """:meth:`evaluate` at K absolute times at once (arrays (K, 3) and (K,))."""
        times = np.asarray(times, dtype=float).reshape(-1)
        T = self.duration
        tau = (times - self.start_time) / T
        inside = (tau > 0.0) & (tau < 1.0)
        # Vertical: up over [0, 1/2], down over [1/2, 1], each a minimum-jerk segment of T/2. One
        # minimum_jerk for both profiles: row 0 the horizontal one at τ, row 1 the vertical one.
        up = tau < 0.5
        (s, h_s), (ds, h_ds), (dds, h_dds) = minimum_jerk(np.stack([tau, np.where(up, 2.0 * tau, 2.0 * tau - 1.0)]))
        ds, dds = ds * inside / T, dds * inside / (T * T)

        delta = self.end - self.start
        pos = self.start + s[:, None] * delta
        vel = ds[:, None] * delta
        acc = dds[:, None] * delta
        z_from = np.where(up, self.start[2], self.apex)
        dz = np.where(up, self.apex - self.start[2], self.end[2] - self.apex)
        half = 0.5 * T
        pos[:, 2] = z_from + dz * h_s
        vel[:, 2] = dz * h_ds * inside / half
        acc[:, 2] = dz * h_dds * inside / (half * half)

        yaw = self.start_yaw + self.yaw_change * s
        return SwingSamples(times, pos, vel, acc, yaw, self.yaw_change * ds, self.yaw_change * dds)


def _point(value: object, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise InvalidCommandError(f"{name} must be a finite (x, y, z), got {value!r}")
    return arr.copy()


def swing_foot_acceleration(
    state: SwingState, robot: RobotModel, frame: int, kp: float, kd: float, rot_kp: float, rot_kd: float
) -> np.ndarray:
    """P̈_des of eq (35) (6,) [m/s², rad/s²]: the trajectory's acceleration plus task-space PD on
    the sole's measured pose (position, and orientation kept flat at the trajectory's yaw).

    Args:
        state: the desired sole motion now (:meth:`SwingTrajectory.evaluate`).
        robot: the controller's model at the last update; ``frame`` the sole's frame.
        kp, kd: position gains [1/s², 1/s]; rot_kp, rot_kd: orientation gains [1/s², 1/s].
    """
    twist = robot.frame_velocity(frame)
    linear = (
        state.acceleration + kp * (state.position - robot.frame_position(frame)) + kd * (state.velocity - twist[0:3])
    )
    rot_error = rotation_error(yaw_rotation(state.yaw), robot.frame_rotation(frame))
    omega_des = np.array([0.0, 0.0, state.yaw_rate])
    angular = np.array([0.0, 0.0, state.yaw_acceleration]) + rot_kp * rot_error + rot_kd * (omega_des - twist[3:6])
    return np.concatenate([linear, angular])


class RetargetableSwing:
    """A swing in progress: a :class:`SwingTrajectory` plus horizontal retargeting corrections
    (capture-point foot placement), each blended in over [t_i, touchdown] by the minimum-jerk
    profile so P, Ṗ and P̈ stay continuous; after the planned touchdown the foot keeps descending
    at a constant speed until it finds the ground.

    Args:
        side: the swinging foot.
        trajectory: its minimum-jerk swing from take-off.
    """

    def __init__(self, side: str, trajectory: SwingTrajectory) -> None:
        self.side = side
        self.trajectory = trajectory
        self._starts = np.zeros(0)
        self._deltas = np.zeros((0, 2))
        self.target = trajectory.end.copy()
        """The current touchdown target (x, y, z) [m]."""

    @property
    def touchdown_time(self) -> float:
        """Planned touchdown [s]."""
        return self.trajectory.end_time

    @property
    def corrections(self) -> list[tuple[float, np.ndarray]]:
        """The retargeting corrections so far: (start time [s], horizontal shift (2,) [m])."""
        return list(zip(self._starts.tolist(), self._deltas, strict=True))

    def retarget(self, t: float, target_xy: np.ndarray) -> None:
        """Move the touchdown target to ``target_xy`` [m], blended in from ``t`` [s]."""
        delta = np.asarray(target_xy, dtype=float) - self.target[:2]
        if self.touchdown_time - t > 1e-3 and np.any(delta):
            self._starts = np.append(self._starts, t)
            self._deltas = np.vstack([self._deltas, delta])
            self.target[:2] += delta

    def set_corrections(self, starts: np.ndarray, deltas: np.ndarray, target_xy: np.ndarray) -> None:
        """The corrections (start times (k,) [s], shifts (k, 2) [m]) and the target (x, y) [m] that
        :meth:`retarget` calls leave, as a compiled stretch computed them."""
        self._starts, self._deltas = np.asarray(starts, dtype=float), np.asarray(deltas, dtype=float).reshape(-1, 2)
        self.target[:2] = target_xy

    def evaluate(self, t: float, touchdown_speed: float) -> SwingState:
        """The desired sole motion at ``t`` [s]; past the planned touchdown, descending at
        ``touchdown_speed`` [m/s] with zero acceleration (the search for the ground). Compiled as
        :meth:`sample` is, else :meth:`_python_evaluate`."""
        if compiled_core() is None:
            return self._python_evaluate(t, touchdown_speed)
        t = float(t)
        if not math.isfinite(t):
            raise InvalidCommandError(f"t must be finite, got {t}")
        row = self._compiled_rows(np.array([t]), touchdown_speed)[0]
        yaw, rate, acc = row[9:12].tolist()
        return SwingState(row[0:3], row[3:6], row[6:9], yaw, rate, acc)

    def _python_evaluate(self, t: float, touchdown_speed: float) -> SwingState:
        """:meth:`evaluate` in Python, the reference."""
        s = self.trajectory.evaluate(t)
        pos, vel, acc = s.position, s.velocity, s.acceleration
        if len(self._starts):
            shift = self._corrections(np.array([t]))
            pos[:2] += shift[0][0]
            vel[:2] += shift[1][0]
            acc[:2] += shift[2][0]
        if t > self.touchdown_time:
            pos[2] -= touchdown_speed * (t - self.touchdown_time)
            vel = np.array([0.0, 0.0, -touchdown_speed])
            acc = np.zeros(3)
        return SwingState(pos, vel, acc, s.yaw, s.yaw_rate, s.yaw_acceleration)

    def sample(self, times: np.ndarray, touchdown_speed: float) -> SwingSamples:
        """:meth:`evaluate` at K times at once (arrays (K, 3) and (K,)); compiled when
        ``dbfc_native`` loads (the walker samples a swing at every DBFC step of a stretch), the same
        numbers as :meth:`_python_sample` to round-off in the sums over the corrections."""
        times = np.ascontiguousarray(times, dtype=float).reshape(-1)
        if compiled_core() is None:
            return self._python_sample(times, touchdown_speed)
        rows = self._compiled_rows(times, touchdown_speed)
        return SwingSamples(times, rows[:, 0:3], rows[:, 3:6], rows[:, 6:9], rows[:, 9], rows[:, 10], rows[:, 11])

    def _compiled_rows(self, times: np.ndarray, touchdown_speed: float) -> np.ndarray:
        """dbfc_native's swing_sample: (K, 12) rows [position, velocity, acceleration, yaw, yaw
        rate, yaw acceleration]."""
        tr = self.trajectory
        return compiled_core().swing_sample(
            times, tr.start, tr.end, tr.duration, tr.apex, tr.start_time, tr.start_yaw, tr.yaw_change,
            self._starts, self._deltas, self.touchdown_time, float(touchdown_speed),
        )  # fmt: skip

    def _python_sample(self, times: np.ndarray, touchdown_speed: float) -> SwingSamples:
        """:meth:`sample` in numpy, the reference."""
        s = self.trajectory.sample(times)
        pos, vel, acc = s.position, s.velocity, s.acceleration
        if len(self._starts):
            shift = self._corrections(times)
            pos[:, :2] += shift[0]
            vel[:, :2] += shift[1]
            acc[:, :2] += shift[2]
        late = times > self.touchdown_time
        if late.any():  # the ground search after the planned touchdown
            pos[late, 2] -= touchdown_speed * (times[late] - self.touchdown_time)
            vel[late] = (0.0, 0.0, -touchdown_speed)
            acc[late] = 0.0
        return SwingSamples(times, pos, vel, acc, s.yaw, s.yaw_rate, s.yaw_acceleration)

    def _corrections(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The retargeting corrections' horizontal position, velocity, acceleration at K times,
        (K, 2) each: every correction at once (a swing collects one per preview sample while it
        adapts), each blended in by the minimum-jerk profile over [t_i, touchdown]."""
        T = self.touchdown_time - self._starts
        tau = (times[:, None] - self._starts) / T
        h, dh, ddh = minimum_jerk(tau)
        on = (tau > 0.0).astype(float)
        inside = on * (tau < 1.0)
        return (h * on) @ self._deltas, (dh * inside / T) @ self._deltas, (ddh * inside / (T * T)) @ self._deltas
