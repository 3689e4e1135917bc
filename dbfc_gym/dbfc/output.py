"""What one DBFC step returns: the torques for the plant and the diagnostics of every stage."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from dbfc_gym.dbfc.contact_qp import ContactSolution
from dbfc_gym.dbfc.inverse_dynamics import InverseDynamicsSolution


class ControlOutput(NamedTuple):
    """Torques for the plant and what the DBFC layer computed on the way.

    Attributes:
        ctrl: torques in MuJoCo actuator order (nu,) [N·m], clipped: write to ``data.ctrl``.
        tau: the same in joint order (na,) [N·m].
        tau_ff: DBFC feed-forward torques of eq (20) or (18), before clipping [N·m].
        tau_fb: joint feedback of eq (25) [N·m].
        clipped: joints whose τ_ff + τ_fb exceeded the actuator limit (na,) bool.
        contact: the contact-wrench solution (F̂, path, status, residual).
        contact_names: the supporting contacts, in the row order of ``contact.wrenches``.
        dynamics: q̈ and the residual of G z = f.
        centroidal_target: u of eq (5)/(21) [N, N·m].
    """

    ctrl: np.ndarray
    tau: np.ndarray
    tau_ff: np.ndarray
    tau_fb: np.ndarray
    clipped: np.ndarray
    contact: ContactSolution
    contact_names: tuple[str, ...]
    dynamics: InverseDynamicsSolution
    centroidal_target: np.ndarray

    @property
    def desired_wrenches(self) -> dict[str, np.ndarray]:
        """F̂ per supporting contact: name -> [F; M] (6,) world axes, moment about the sole."""
        return dict(zip(self.contact_names, self.contact.wrenches, strict=True))

    @property
    def n_clipped(self) -> int:
        """How many joint torques were clipped to their limits."""
        return int(np.count_nonzero(self.clipped))
