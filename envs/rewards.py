"""The reward shared by every dbfc-gym task: alive, the motion term, uprightness, effort, the task's
terms, and a penalty on a fall or a simulator divergence."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np


def com_over_support(com: np.ndarray, support_center: np.ndarray) -> float:
    """Standing tasks' motion term: 0.5 exp(-(|C_xy - centre of the feet| / 5 cm)²)."""
    error = math.hypot(com[0] - support_center[0], com[1] - support_center[1])
    return 0.5 * math.exp(-((error / 0.05) ** 2))


def reward_terms(info: dict[str, Any], motion: dict[str, float], task: dict[str, float]) -> dict[str, float]:
    """alive 1, ``motion``, 0.5 exp(-(tilt / 0.2)²), -0.1 mean (τ/τ_max)², the ``task`` terms; -10
    on a fall or divergence."""
    terms = {
        "alive": 1.0,
        **motion,
        "upright": 0.5 * math.exp(-((info["torso_tilt"] / 0.2) ** 2)),
        "effort": -0.1 * info.get("effort", 0.0),
        **task,
    }
    if info["fallen"] or info["diverged"]:
        terms["fall"] = -10.0
    return terms
