"""Small spatial-algebra helpers."""

from __future__ import annotations

import numpy as np


def skew(r: np.ndarray) -> np.ndarray:
    """Left cross-product matrix r× of eq (3), with (r×) x = r × x."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors; np.cross costs ~10x more on single vectors (axis handling)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
