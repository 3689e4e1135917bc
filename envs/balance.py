"""Balance-v0: stand and recover from pushes (paper Section V-A, Fig. 3).

Action (``action_mode``, see :mod:`envs.base`): ``dbfc``/``dbfc_residual`` fields
``com_acceleration`` (3) [m/s², scale 4, 4, 3] and ``angular_momentum_rate`` (3) [N·m, scale 40];
``torque`` (23) [N·m] or ``pd`` (23) [rad]. The scripted nominal is the paper's balance controller:
COM PD (24) with K_p = 40 /s², K_d = 2√K_p, and L̇_des = -5 L.

Observation: the shared base observation (:mod:`envs.base`), no task terms.

Reward per step: 1 (alive) + 0.5 exp(-(|C_xy - feet centre| / 5 cm)²) + 0.5 exp(-(tilt / 0.2)²)
- 0.1 mean((τ/τ_max)²); -10 on a fall or simulator divergence.

Termination: any non-foot contact with the floor, torso tilt > ``tilt_limit`` (1 rad), or a MuJoCo
divergence (``info["diverged"]``). Truncation: 500 steps (10 s) by registration.

Kwargs: those of :class:`envs.base.DBFCEnv` (pushes: 50-150 N for 0.1 s every 1.5-3 s at random
horizontal directions by default; ``random_pushes=False`` switches them off).
"""

from __future__ import annotations

from envs.base import DBFCEnv


class BalanceEnv(DBFCEnv):
    """Standing push recovery with the DBFC action space."""
