"""What one DBFC step returns: the torques for the plant and the diagnostics of every stage."""

from __future__ import annotations

import numpy as np

from dbfc_gym.dbfc.contact_qp import ContactSolution
from dbfc_gym.dbfc.inverse_dynamics import InverseDynamicsSolution


class ControlOutput:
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

    __slots__ = ("centroidal_target", "clipped", "contact", "contact_names", "ctrl", "dynamics", "tau", "tau_fb",
                 "tau_ff")  # fmt: skip

    def __init__(
        self,
        ctrl: np.ndarray,
        tau: np.ndarray,
        tau_ff: np.ndarray,
        tau_fb: np.ndarray,
        clipped: np.ndarray,
        contact: ContactSolution,
        contact_names: tuple[str, ...],
        dynamics: InverseDynamicsSolution,
        centroidal_target: np.ndarray,
    ) -> None:
        self.ctrl, self.tau, self.tau_ff, self.tau_fb, self.clipped = ctrl, tau, tau_ff, tau_fb, clipped
        self.contact, self.contact_names, self.dynamics = contact, contact_names, dynamics
        self.centroidal_target = centroidal_target

    def __repr__(self) -> str:
        return (f"ControlOutput(path={self.contact.path.value}, n_clipped={self.n_clipped}, "
                f"contacts={self.contact_names})")  # fmt: skip

    @property
    def desired_wrenches(self) -> dict[str, np.ndarray]:
        """F̂ per supporting contact: name -> [F; M] (6,) world axes, moment about the sole."""
        return dict(zip(self.contact_names, self.contact.wrenches, strict=True))

    @property
    def n_clipped(self) -> int:
        """How many joint torques were clipped to their limits."""
        return int(np.count_nonzero(self.clipped))
