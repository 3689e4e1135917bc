"""Exceptions raised by dbfc-gym.

Every error that bad user input can cause derives from ``ValueError`` so that callers who do not
care about the distinction can catch the standard exception, while tests and tools can be specific.
"""

from __future__ import annotations


class DBFCError(Exception):
    """Base class of every dbfc-gym error."""


class InvalidCommandError(DBFCError, ValueError):
    """A command, action or state holds NaN/inf or has the wrong shape."""


class UnknownFrameError(DBFCError, ValueError):
    """A frame, site or body name that the robot model does not have."""


class ConfigurationError(DBFCError, ValueError):
    """A physically meaningless parameter: non-positive friction coefficient, foot size, mass..."""


class SimulationDivergedError(DBFCError, RuntimeError):
    """MuJoCo flagged an instability (it would otherwise reset the state silently)."""
