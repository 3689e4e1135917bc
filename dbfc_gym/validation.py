"""Input checks shared by the command, controller and environments."""

from __future__ import annotations

import math

import numpy as np

from dbfc_gym.errors import ConfigurationError, InvalidCommandError


def finite_vector(value: object, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a float vector of length ``size``; raise on NaN/inf or wrong shape."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise InvalidCommandError(f"{name} must have shape ({size},), got {arr.shape}")
    # One dot product is NaN/inf iff an entry is (or it overflows, hence the exact re-check):
    # this runs several times per control step, where np.isfinite(...).all() costs 3x more.
    if not math.isfinite(arr @ arr) and not np.isfinite(arr).all():
        raise InvalidCommandError(f"{name} must be finite, got {arr}")
    return arr


def finite_scalar(value: object, name: str) -> float:
    """Return ``value`` as a float; raise InvalidCommandError on NaN/inf or a non-number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidCommandError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise InvalidCommandError(f"{name} must be finite, got {number}")
    return number


def positive(value: float, name: str) -> float:
    """Return ``value`` as a float; raise ConfigurationError unless it is finite and > 0."""
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ConfigurationError(f"{name} must be a finite positive number, got {value}")
    return value
