"""The per-step ``info`` shared by every dbfc-gym task (``reset`` and ``step`` return it).

Keys: ``desired_wrenches`` / ``measured_wrenches`` (n_feet, 6) [N, N·m] (the DBFC layer's F̂ per
foot, zero for a foot out of support or outside the dbfc modes; the plant's contact wrenches),
``foot_contact`` (n_feet,) [bool], ``desired_cops`` / ``measured_cops`` (n_feet, 3) [m] (a foot
without load reports its sole centre), ``qp_path``, ``qp_status``, ``qp_residual``, ``n_clipped``
(the last DBFC solve's diagnostics), ``push_force`` (3,) [N], ``com``, ``com_target`` (3,) [m],
``torso_tilt`` [rad], ``diverged``, ``fallen``, ``time`` [s]; then the task's own
(:meth:`~envs.base.DBFCEnv._task_info`). ``step`` adds ``effort`` and ``reward_terms``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from envs.base import DBFCEnv


def step_info(env: DBFCEnv, push_force: np.ndarray, diverged: bool, fallen: bool, tilt: float) -> dict[str, Any]:
    """The info at the env's current state (module docstring); every array a fresh one."""
    measured = env.measured_wrenches
    out = env.last_output
    desired = np.zeros(measured.shape)
    contact = out.contact if out is not None else None  # built on each access by the native output
    if out is None:  # no desired load: each foot reports its sole centre
        desired_cops = env.measurement.sites.copy()
    else:
        names = list(env.dbfc.contacts)
        for name, wrench in zip(out.contact_names, contact.wrenches, strict=True):
            desired[names.index(name)] = wrench
        desired_cops = env.plant.foot_cops(desired, sites=env.measurement.sites)
    return {
        "desired_wrenches": desired,
        "measured_wrenches": measured,
        "foot_contact": measured[:, 2] > 1.0,
        "desired_cops": desired_cops,
        "measured_cops": env.measurement.cops,
        "qp_path": contact.path.value if out is not None else "none",
        "qp_status": contact.status if out is not None else "none",
        "qp_residual": contact.residual if out is not None else 0.0,
        "n_clipped": out.n_clipped if out is not None else 0,
        "push_force": np.array(push_force),  # a copy: the push schedule's total is shared
        "com": env.robot.com.copy(),
        "com_target": env.com_target(),
        "torso_tilt": tilt,
        "diverged": diverged,
        "fallen": fallen,
        "time": float(env.data.time),
        **env._task_info(),
    }
