"""The MuJoCo side: the simulated humanoid, its measured foot wrenches and COPs, falls, divergence.

The controller never reads anything here except qpos/qvel; this module is what a force/torque
sensor under each foot and a fall detector would tell on the real robot. It is the one home of
the centre-of-pressure computations (eq 9-10), measured or desired.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import mujoco
import numpy as np

from dbfc_gym.errors import SimulationDivergedError
from dbfc_gym.model.robot import HUMANOID_XML
from dbfc_gym.spatial import cross

DIVERGENCE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)
"""MuJoCo warnings after which it has reset the state by itself: a divergence, never a success."""


class Plant:
    """A MuJoCo model and data of the humanoid with contact sensing.

    Args:
        xml_path: the MJCF (the bundled humanoid by default), or pass ``model`` directly.
        sole_sites: sites under which foot wrenches are measured.
        floor: name of the floor geom.
        model: an already compiled MjModel (e.g. with plant-only model error).
    """

    def __init__(
        self,
        xml_path: str | Path = HUMANOID_XML,
        sole_sites: Sequence[str] = ("l_sole", "r_sole"),
        floor: str = "floor",
        model: mujoco.MjModel | None = None,
    ) -> None:
        self.model = model if model is not None else mujoco.MjModel.from_xml_path(str(xml_path))
        self.data = mujoco.MjData(self.model)
        self.sole_sites = tuple(sole_sites)
        self._site_ids = [self.model.site(s).id for s in self.sole_sites]
        self._foot_bodies = [int(self.model.site_bodyid[i]) for i in self._site_ids]
        self.floor_geom = self.model.geom(floor).id
        self._robot_root = self.model.body("pelvis").id
        self._is_foot_geom = np.isin(self.model.geom_bodyid, self._foot_bodies)
        self._f6 = np.zeros(6)

    def reset(self, keyframe: str = "stand") -> None:
        """Reset to a named keyframe, clear applied forces and warnings, and run mj_forward."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(keyframe).id)
        mujoco.mj_forward(self.model, self.data)

    def step(self, ctrl: np.ndarray | None = None, n: int = 1) -> None:
        """Set ``ctrl`` and advance ``n`` physics steps.

        Raises:
            SimulationDivergedError: MuJoCo flagged bad accelerations/positions/velocities (it
                would have silently reset the state, which must never pass for survival).
        """
        if ctrl is not None:
            self.data.ctrl[:] = ctrl
        for _ in range(n):
            mujoco.mj_step(self.model, self.data)
        self.check_divergence()

    def check_divergence(self) -> None:
        """Raise SimulationDivergedError if MuJoCo recorded a divergence warning since reset."""
        for w in DIVERGENCE_WARNINGS:
            info = self.data.warning[w]
            if info.number > 0:
                raise SimulationDivergedError(
                    f"MuJoCo {mujoco.mjtWarning(w).name} at t={self.data.time:.4f} s (index {info.lastinfo})"
                )

    def foot_wrenches(self) -> np.ndarray:
        """Measured contact wrench under each sole site, (n_feet, 6) [N, N·m].

        Sums mj_contactForce over every contact of the foot's body with the floor: force on the
        robot in world axes and moment about the sole site, in the layout of the QP's F̂.
        """
        m, d = self.model, self.data
        out = np.zeros((len(self._site_ids), 6))
        for i, con, robot_geom, body in self._floor_contacts():
            if body not in self._foot_bodies:
                continue
            k = self._foot_bodies.index(body)
            mujoco.mj_contactForce(m, d, i, self._f6)
            frame = con.frame.reshape(3, 3)
            # mj_contactForce gives the force of geom1 on geom2 in the contact frame.
            sign = 1.0 if con.geom2 == robot_geom else -1.0
            force = sign * frame.T @ self._f6[0:3]
            torque = sign * frame.T @ self._f6[3:6]
            r = con.pos - d.site_xpos[self._site_ids[k]]
            out[k, 0:3] += force
            out[k, 3:6] += cross(r, force) + torque
        return out

    def sole_positions(self) -> np.ndarray:
        """World positions of the sole sites (n_feet, 3) [m]."""
        return self.data.site_xpos[self._site_ids].copy()

    def foot_cops(self, wrenches: np.ndarray) -> np.ndarray:
        """COP per foot of foot ``wrenches`` (n_feet, 6) (measured, or desired in the same layout),
        world [m]; a foot without load (F_z < 1 N) reports its sole centre, so the result is never
        NaN."""
        soles = self.sole_positions()
        cops = np.array([center_of_pressure(w, p) for w, p in zip(wrenches, soles, strict=True)])
        return np.where(np.isnan(cops), soles, cops)

    def total_cop(self) -> np.ndarray:
        """COP of all the foot-floor contact forces together, world [m]; NaN below 1 N of load.

        The same point as the F_z-weighted mean of the per-foot COPs of :meth:`foot_wrenches`
        (eq 9-10), from the contact normal forces directly: Σ f_z p / Σ f_z over the contact points
        (flat floor, point contacts), vectorised because it can run every physics step.
        """
        d = self.data
        if d.ncon == 0:
            return np.full(3, np.nan)
        con = d.contact
        geom = con.geom
        feet = self._is_foot_geom[geom].any(axis=1) & (geom == self.floor_geom).any(axis=1)
        feet &= con.efc_address >= 0
        if not np.any(feet):
            return np.full(3, np.nan)
        address = con.efc_address[feet]
        if self.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC:
            normal = d.efc_force[address]
        else:  # pyramidal: the normal force is the sum of the 2 (dim - 1) edge forces
            rows = np.maximum(1, 2 * (con.dim[feet] - 1))
            starts = np.cumsum(rows) - rows
            index = np.repeat(address - starts, rows) + np.arange(rows.sum())
            normal = np.add.reduceat(d.efc_force[index], starts)
        fz = normal * np.abs(con.frame[feet, 2])
        total = fz.sum()
        if total < 1.0:
            return np.full(3, np.nan)
        return fz @ con.pos[feet] / total

    def has_fallen(self) -> bool:
        """True once any robot geom other than a foot touches the floor."""
        root = self.model.body_rootid
        return any(
            body not in self._foot_bodies and root[body] == self._robot_root for *_, body in self._floor_contacts()
        )

    def _floor_contacts(self):
        """(index, contact, other geom, its body) for every active contact with the floor."""
        d, floor = self.data, self.floor_geom
        for i in range(d.ncon):
            con = d.contact[i]
            if con.geom1 == floor:
                yield i, con, con.geom2, int(self.model.geom_bodyid[con.geom2])
            elif con.geom2 == floor:
                yield i, con, con.geom1, int(self.model.geom_bodyid[con.geom1])


def center_of_pressure(wrench: np.ndarray, origin: np.ndarray, min_force: float = 1.0) -> np.ndarray:
    """COP of a wrench [F; M] taken about ``origin`` on flat ground, eq (9)-(10) [m], world.

    p = origin + (-M_y/F_z, M_x/F_z, 0); NaN where F_z < ``min_force`` [N] (no contact).
    """
    fz = wrench[2]
    if fz < min_force:
        return np.full(3, np.nan)
    return np.asarray(origin) + np.array([-wrench[4] / fz, wrench[3] / fz, 0.0])


def local_center_of_pressure(wrench: np.ndarray, rotation: np.ndarray, min_force: float = 1.0) -> np.ndarray:
    """COP (x, y) of a wrench [F; M] (world axes, moment about a sole frame's origin) in that sole
    frame of world ``rotation``, eq (9)-(10) [m]; zero where F_z <= ``min_force`` [N] (no contact)."""
    if wrench[2] <= min_force:
        return np.zeros(2)
    m_local = rotation.T @ wrench[3:6]
    return np.array([-m_local[1], m_local[0]]) / wrench[2]
