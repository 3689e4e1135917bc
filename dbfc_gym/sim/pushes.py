"""External pushes on the plant: scheduled forces and a random push process (Balance-v0's
disturbance, the push sweep's probe)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dbfc_gym.errors import InvalidCommandError


def steps_until(t: float, timestep: float, limit: int, due: float) -> int:
    """How many physics steps from ``t`` [s] on, at most ``limit``, run before the clock reaches
    ``due`` [s]: the first step after which ``t`` (advanced as MuJoCo advances ``data.time``) is
    >= ``due``, so that a task event there falls on the same physics step as when it is checked
    after every one."""
    steps = 1
    while steps < limit:
        t += timestep
        if t >= due:
            break
        steps += 1
    return steps


@dataclass
class Push:
    """A world-frame force [N] on ``body`` from ``start`` for ``duration`` [s] of simulated time."""

    force: np.ndarray
    start: float
    duration: float
    body: str

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration


@dataclass(frozen=True)
class RandomPushes:
    """Horizontal pushes in uniformly random directions.

    Attributes:
        force: (min, max) magnitude [N].
        duration: each push's duration [s].
        interval: (min, max) time between push starts [s].
        body: the body pushed.
    """

    force: tuple[float, float]
    duration: float
    interval: tuple[float, float]
    body: str


_NO_FORCE = np.zeros(3)
_NO_FORCE.flags.writeable = False


class PushSchedule:
    """The pushes acting on ``model``'s bodies: those scheduled by :meth:`add` and, optionally, a
    :class:`RandomPushes` process drawn from a generator handed to :meth:`reset`."""

    def __init__(self, model: mujoco.MjModel, random: RandomPushes | None = None) -> None:
        self.model = model
        self.random = random
        self._pushes: list[Push] = []
        self._applied = False
        self._next_random = np.inf
        self._next_change = -np.inf
        self._total = _NO_FORCE
        self._rng: np.random.Generator | None = None
        if random is not None:
            model.body(random.body)  # KeyError for an unknown body at construction

    def reset(self, t: float, rng: np.random.Generator) -> None:
        """Clear every push; the random process (if any) draws its first push time from ``rng``."""
        self._pushes = []
        self._applied = True  # clear whatever a previous episode left in xfrc_applied
        self._next_random = np.inf
        self._next_change = -np.inf
        self._rng = rng
        if self.random is not None:
            self._schedule_random(t)

    def add(self, force: np.ndarray, t: float, duration: float, body: str) -> None:
        """A world-frame ``force`` [N] on ``body`` from time ``t`` for ``duration`` [s]."""
        force = np.asarray(force, dtype=float)
        if force.shape != (3,) or not np.all(np.isfinite(force)):
            raise InvalidCommandError(f"push force must be a finite 3-vector, got {force}")
        if not np.isfinite(duration) or duration <= 0:
            raise InvalidCommandError(f"push duration must be positive, got {duration}")
        self.model.body(body)  # raises KeyError for an unknown body before anything is scheduled
        self._pushes.append(Push(force, t, float(duration), body))
        self._next_change = min(self._next_change, t)

    def _schedule_random(self, t: float) -> None:
        lo, hi = self.random.interval
        self._next_random = t + self._rng.uniform(lo, hi)

    def apply(self, data: mujoco.MjData) -> np.ndarray:
        """Write the pushes active at ``data.time`` into ``data.xfrc_applied``; their total [N]
        (read-only: the same array until the active set changes).

        It runs every physics step, so it only does work when a push starts or ends (or the next
        random push is due); in between ``xfrc_applied`` already holds the right forces.
        """
        t = data.time
        if t < self._next_change:
            return self._total
        random = self.random
        if random is not None and t >= self._next_random:
            angle = self._rng.uniform(-np.pi, np.pi)
            magnitude = self._rng.uniform(*random.force)
            force = magnitude * np.array([np.cos(angle), np.sin(angle), 0.0])
            self._pushes.append(Push(force, t, random.duration, random.body))
            self._schedule_random(t)
        self._pushes = [p for p in self._pushes if t < p.start + p.duration]
        if self._applied or self._pushes:
            data.xfrc_applied[:] = 0.0
        total = np.zeros(3)
        for push in self._pushes:
            if push.active(t):
                data.xfrc_applied[self.model.body(push.body).id, 0:3] += push.force
                total += push.force
        self._applied = bool(self._pushes)
        total.flags.writeable = False
        self._total = total
        self._next_change = min(
            [self._next_random, *(p.start if p.start > t else p.start + p.duration for p in self._pushes)]
        )
        return total

    def steady_steps(self, t: float, timestep: float, limit: int) -> int:
        """How many physics steps from ``t`` [s] on (the one at ``t`` included, after :meth:`apply`
        at ``t``), at most ``limit``, leave ``xfrc_applied`` as it is: the simulated clock is
        advanced exactly as MuJoCo advances ``data.time``, so a push starts and ends on the same
        physics step as when :meth:`apply` runs before every one."""
        return steps_until(t, timestep, limit, self._next_change)
