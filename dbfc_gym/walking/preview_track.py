"""The preview controller run along a footstep plan, one sample at a time: the walker's C(t).

A :class:`PreviewTrack` steps its :class:`~dbfc_gym.walking.preview.PreviewController` at each
sample time Δt along the plan's ZMP reference (eq 33) and evaluates the cart-table state inside the
current sample, where the jerk u_k is constant (the walker reads C(t), Ċ(t), C̈(t) at every DBFC
step, between samples).
"""

from __future__ import annotations

import numpy as np

from dbfc_gym.model.native import compiled_core
from dbfc_gym.walking.preview import CLOCK_SLACK, PreviewController


class PreviewTrack:
    """A :class:`PreviewController` run along a footstep plan's ZMP reference one sample
    (``dt``) at a time, and its cart-table state inside the current sample, where the jerk u_k is
    constant: C(t) = X_k + Ẋ_k τ + Ẍ_k τ²/2 + u_k τ³/6, τ = t - t_k.

    Args:
        controller: the preview controller (its ``dt`` is the sample time).
    """

    def __init__(self, controller: PreviewController) -> None:
        self.controller = controller
        self.dt = controller.dt

    def reset(self, t: float, plan, position: np.ndarray, velocity: np.ndarray) -> None:
        """Start at time ``t`` [s] from a COM state (x, y) [m, m/s] at rest in acceleration, along
        ``plan`` (anything with ``zmp_reference(t, n, dt)``, e.g. a FootstepPlan)."""
        self.controller.reset(position, velocity)
        self._start(t, plan)

    def restart(self, t: float, plan, position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> None:
        """Re-initialise from a measured COM state at ``t`` with a new ``plan``, continuing the
        integral action from the current sample's jerk (bumpless)."""
        self.controller.reset(position, velocity, acceleration, self._u)
        self._start(t, plan)

    def advance(self, t: float, plan) -> None:
        """Step the preview controller through every sample that starts before ``t`` [s] (where
        ``dbfc_native`` loads, all of them in one compiled call: the same steps as :meth:`_start`
        takes one by one, on ``plan.zmp_breakpoints()``)."""
        if not self.sample_due(t):
            return
        c = self.controller
        if c._kernel is None:
            while self.sample_due(t):
                self._start(self._t + self.dt, plan)
            return
        times, points = plan.zmp_breakpoints()
        # In place: the kernel writes the sample's and the controller's state into their arrays.
        self._t = c._kernel.advance(
            points, times, t, CLOCK_SLACK, self._t, self.dt, self._X, self._u, c._X, c._X_prev, c._jerk
        )

    def sample_due(self, t: float) -> bool:
        """Whether :meth:`advance` to ``t`` [s] starts a new sample."""
        return t >= self._t + self.dt - CLOCK_SLACK

    def _start(self, t: float, plan) -> None:
        """Preview sample k at time t: the state X_k and its jerk u_k (the preview steps once)."""
        self._t = t
        self._X = self.controller._X.copy()  # the state property's rows, without its copies
        self._u = self.controller.step_along(plan, t)

    def evaluate(self, t: float) -> tuple[float, float, float, float, float, float]:
        """COM position, velocity, acceleration at ``t`` [s] inside the current sample (held at its
        end after it): x, y of each [m, m/s, m/s²], six floats (one time's arithmetic in floats costs
        less than numpy's calls on 2-vectors; the env reads C(t) every step). The compiled
        :meth:`sample`'s operations in its order: the same numbers."""
        tau = min(max(t - self._t, 0.0), self.dt)
        (x, y), (vx, vy), (ax, ay) = self._X.tolist()
        ux, uy = self._u.tolist()
        tau3 = tau * tau * tau
        return (
            x + vx * tau + 0.5 * ax * tau * tau + ux * tau3 / 6.0,
            y + vy * tau + 0.5 * ay * tau * tau + uy * tau3 / 6.0,
            vx + ax * tau + 0.5 * ux * tau * tau,
            vy + ay * tau + 0.5 * uy * tau * tau,
            ax + ux * tau,
            ay + uy * tau,
        )

    def sample(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`evaluate` at K times (within the current sample) at once, (K, 2) position, velocity
        and acceleration; compiled where ``dbfc_native`` loads (the walker reads C(t) at every DBFC
        step), else :meth:`_at`."""
        tau = np.minimum(np.maximum(np.asarray(times, dtype=float) - self._t, 0.0), self.dt)
        core = compiled_core()
        if core is None:
            return self._at(tau[:, None])
        rows = core.constant_jerk(self._X, self._u, tau)
        return rows[:, 0:2], rows[:, 2:4], rows[:, 4:6]

    def _at(self, tau: float | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The constant-jerk sample at ``tau`` [s] after its start (a float, or a (K, 1) column): the
        reference of the compiled :meth:`sample`."""
        x, v, a = self._X
        u = self._u
        pos = x + v * tau + 0.5 * a * tau * tau + u * tau**3 / 6.0
        vel = v + a * tau + 0.5 * u * tau * tau
        acc = a + u * tau
        return pos, vel, acc
