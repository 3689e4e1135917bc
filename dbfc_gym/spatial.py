"""Small spatial-algebra helpers."""

from __future__ import annotations

import numpy as np


def skew(r: np.ndarray) -> np.ndarray:
    """Left cross-product matrix r× of eq (3), with (r×) x = r × x."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
