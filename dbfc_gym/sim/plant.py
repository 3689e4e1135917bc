"""The MuJoCo side: the simulated humanoid, its measured foot wrenches and COPs, falls, divergence.

The controller never reads anything here except qpos/qvel; this module is what a force/torque
sensor under each foot and a fall detector would tell on the real robot. It is the one home of
the centre-of-pressure computations (eq 9-10), measured or desired; the envs' once-a-step
measurement has a compiled twin of :meth:`Plant.foot_wrenches` and :meth:`Plant.foot_cops`
(``dbfc_native.Sensors``, see :mod:`envs.observation`), tested against them.
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import mujoco
import numpy as np

from dbfc_gym.errors import ConfigurationError, SimulationDivergedError
from dbfc_gym.model.native import native_module
from dbfc_gym.model.robots import RobotSpec, robot_spec

DIVERGENCE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)
"""MuJoCo warnings after which it has reset the state by itself: a divergence, never a success."""
_IDENTITY = np.eye(3).ravel()


@functools.cache
def mujoco_function_address(name: str = "mj_step") -> int | None:
    """The address of MuJoCo's C function ``name`` (``mj_step``, ``mj_rnePostConstraint``) in the
    ``libmujoco`` the ``mujoco`` package loaded (compiled code can then step an ``MjData`` without
    a Python call), or None where that library is not found next to the package."""
    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        for path in sorted(folder.glob(pattern)):
            # The path the package's extensions loaded it from: dlopen returns that same copy.
            return ctypes.cast(getattr(ctypes.CDLL(str(path)), name), ctypes.c_void_p).value
    return None


def total_center_of_pressure(wrenches: np.ndarray, sites: np.ndarray, min_load: float = 1.0) -> np.ndarray:
    """COP of the feet's ``wrenches`` (n_feet, 6: [F; M about the foot's sole site], world axes)
    together, world [m]: the F_z-weighted mean of the per-foot COPs of eq (9)-(10), written without
    the per-foot division, Σ (F_z p + (-M_y, M_x, 0)) / Σ F_z with p the ``sites`` (n_feet, 3);
    NaN below ``min_load`` [N] of F_z. In plain floats, in the order the compiled COP feedback
    (``dbfc_native.CopFeedback``) sums them, since Lift-v0 integrates it every physics step."""
    load = x = y = z = 0.0
    for w, p in zip(wrenches.tolist(), sites.tolist(), strict=True):
        fz = w[2]
        load += fz
        x += fz * p[0] - w[4]
        y += fz * p[1] + w[3]
        z += fz * p[2]
    if not load >= min_load:
        return np.full(3, np.nan)
    return np.array([x / load, y / load, z / load])


class Plant:
    """A MuJoCo model and data of a robot with contact sensing.

    Args:
        robot: the robot (a registered name or a :class:`~dbfc_gym.model.robots.RobotSpec`): its
            MJCF, sole sites (where foot wrenches are measured), root body and floor geom.
        model: an already compiled MjModel of that robot (e.g. with plant-only model error or
            task objects), instead of the robot's MJCF.
    """

    def __init__(self, robot: str | RobotSpec = "humanoid", model: mujoco.MjModel | None = None) -> None:
        self.spec = robot_spec(robot)
        self.model = model if model is not None else mujoco.MjModel.from_xml_path(str(self.spec.xml_path))
        self.data = mujoco.MjData(self.model)
        self.sole_sites = self.spec.sole_sites
        self.site_ids: list[int] = [self.model.site(s).id for s in self.sole_sites]
        """MuJoCo ids of the sole sites, per foot."""
        self.foot_bodies: list[int] = [int(self.model.site_bodyid[i]) for i in self.site_ids]
        """MuJoCo ids of the foot bodies (those the sole sites are on), per foot."""
        self.root_body = int(self.model.body(self.spec.root_body).id)
        """MuJoCo id of the robot's root body."""
        self.floor_geom = self.model.geom(self.spec.floor).id
        m = self.model
        robot = m.body_rootid[m.geom_bodyid] == self.root_body
        self._is_foot_geom = np.isin(m.geom_bodyid, self.foot_bodies)
        # Per-substep checks run on tiny arrays, where plain Python beats numpy's call overhead.
        self._falls_on_touch: list[bool] = (robot & ~self._is_foot_geom).tolist()
        """Per geom: a robot geom other than a foot (its floor contact is a fall)."""
        self._warning_counts = self.data.warning.number  # a view into MjData: always current
        self._divergence = [int(w) for w in DIVERGENCE_WARNINGS]
        self._link: object | None = None

    @property
    def waist_joints(self) -> tuple[str, ...]:
        """The joints between the root body and the torso body (the waist), root side first."""
        m, joints = self.model, []
        body = m.body(self.spec.torso_body).id
        while body != self.root_body:
            adr = m.body_jntadr[body]
            joints[:0] = [m.joint(j).name for j in range(adr, adr + m.body_jntnum[body])]
            body = m.body_parentid[body]
        return tuple(joints)

    def reset(self, keyframe: str | None = None) -> None:
        """Reset to a named keyframe (the robot's standing one by default), clear applied forces and
        warnings, and run mj_forward."""
        keyframe = self.spec.stand_keyframe if keyframe is None else keyframe
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(keyframe).id)
        mujoco.mj_forward(self.model, self.data)

    def step(self, ctrl: np.ndarray | None = None, n: int = 1, cop_feedback: object | None = None) -> None:
        """Set ``ctrl`` and advance ``n`` physics steps.

        Args:
            cop_feedback: a task state that moves after every physics step, in C++ (a
                ``dbfc_native.CopFeedback``, Lift-v0's eq 32): the steps then run in
                ``dbfc_native.run_physics``, which updates it after each (and stops at a divergence).

        Raises:
            SimulationDivergedError: MuJoCo flagged bad accelerations/positions/velocities (it
                would have silently reset the state, which must never pass for survival).
        """
        if ctrl is not None:
            self.data.ctrl[:] = ctrl
        if cop_feedback is None:
            mujoco.mj_step(self.model, self.data, nstep=n)
        else:
            native_module().run_physics(self.native_link(), n, cop_feedback)
        self.check_divergence()

    def step_pd(
        self, law: object, targets: np.ndarray, n: int, applied: np.ndarray, cop_feedback: object | None = None
    ) -> None:
        """``n`` physics steps in ``dbfc_native.run_physics`` under a compiled PD ``law``
        (``dbfc_native.PdLaw``) toward ``targets`` (one per actuator [rad]), which writes the ctrl
        before each step (into ``applied``'s rows too, (>= n, nu)); ``cop_feedback`` as in :meth:`step`.

        Raises:
            SimulationDivergedError: as :meth:`step` (the steps stop at the diverging one).
        """
        native_module().run_physics(self.native_link(), n, cop_feedback, law, targets, applied)
        self.check_divergence()

    def native_link(self) -> object:
        """This plant's ``dbfc_native.MujocoLink`` (made once), for compiled code that steps it:
        ``mj_step``, ``mj_rnePostConstraint`` and ``mju_transformSpatial`` by their addresses."""
        if self._link is None:
            d = self.data
            self._link = native_module().MujocoLink(
                mujoco_function_address(), self.model, d, d.qpos, d.qvel, self._divergence,
                mujoco_function_address("mj_rnePostConstraint"), mujoco_function_address("mju_transformSpatial"),
            )  # fmt: skip
        return self._link

    def check_divergence(self) -> None:
        """Raise SimulationDivergedError if MuJoCo recorded a divergence warning since reset."""
        counts = self._warning_counts
        if not any(counts[w] for w in self._divergence):
            return
        for w in DIVERGENCE_WARNINGS:
            info = self.data.warning[w]
            if info.number > 0:
                raise SimulationDivergedError(
                    f"MuJoCo {mujoco.mjtWarning(w).name} at t={self.data.time:.4f} s (index {info.lastinfo})"
                )

    def foot_wrenches(self) -> np.ndarray:
        """Measured contact wrench under each sole site, (n_feet, 6) [N, N·m].

        The sum of every contact force on the foot's body (only the floor touches a foot: robot
        geoms collide with the floor alone), as MuJoCo's mj_rnePostConstraint collects them in
        ``cfrc_ext`` (equal to summing mj_contactForce over the contacts, to ~1e-14): force on the
        robot in world axes and moment about the sole site, in the layout of the QP's F̂. A push
        applied to a foot (``xfrc_applied``) is not a contact and is taken out again.
        """
        m, d = self.model, self.data
        mujoco.mj_rnePostConstraint(m, d)
        com = d.subtree_com[self.root_body]
        out = np.empty((len(self.foot_bodies), 6))
        spatial = np.empty(6)
        for k, (body, site) in enumerate(zip(self.foot_bodies, self.site_ids, strict=True)):
            ext = d.cfrc_ext[body]  # [moment about the tree's COM; force], world axes
            applied = d.xfrc_applied[body]
            if applied.any():  # [force; torque] at the body's COM, included in cfrc_ext
                pushed = np.empty(6)
                mujoco.mju_transformSpatial(
                    pushed, np.concatenate([applied[3:6], applied[0:3]]), 1, com, d.xipos[body], _IDENTITY
                )
                ext = ext - pushed
            mujoco.mju_transformSpatial(spatial, ext, 1, d.site_xpos[site], com, _IDENTITY)
            out[k, 0:3], out[k, 3:6] = spatial[3:6], spatial[0:3]
        return out

    def foot_normal_forces(self) -> np.ndarray:
        """F_z of :meth:`foot_wrenches` (n_feet,) [N], without the moments: the same numbers (a
        moment's transport leaves the force as it is) at a fraction of the cost, for the contact
        flags read every physics step."""
        d = self.data
        mujoco.mj_rnePostConstraint(self.model, d)
        bodies = self.foot_bodies
        return d.cfrc_ext[bodies, 5] - d.xfrc_applied[bodies, 2]

    def sole_positions(self) -> np.ndarray:
        """World positions of the sole sites (n_feet, 3) [m]."""
        return self.data.site_xpos[self.site_ids].copy()

    def foot_cops(self, wrenches: np.ndarray, min_force: float = 1.0, sites: np.ndarray | None = None) -> np.ndarray:
        """COP per foot of foot ``wrenches`` (n_feet, 6) (measured, or desired in the same layout),
        world [m], eq (9)-(10) as in :func:`center_of_pressure`; a foot without load
        (F_z < ``min_force`` [N]) reports its sole centre, so the result is never NaN. ``sites``:
        the sole sites' positions (n_feet, 3) where the caller has them (:meth:`sole_positions`)."""
        cops = self.data.site_xpos[self.site_ids] if sites is None else sites.copy()  # copies
        for cop, w in zip(cops, wrenches.tolist(), strict=True):
            fz = w[2]
            if fz >= min_force:
                cop[0] -= w[4] / fz
                cop[1] += w[3] / fz
        return cops

    def total_cop(self) -> np.ndarray:
        """COP of all the foot-floor contact forces together, world [m]; NaN below 1 N of load:
        :func:`total_center_of_pressure` of :meth:`foot_wrenches` about the sole sites."""
        return total_center_of_pressure(self.foot_wrenches(), self.data.site_xpos[self.site_ids])

    def has_fallen(self) -> bool:
        """True once any robot geom other than a foot touches the floor."""
        d = self.data
        if d.ncon == 0:
            return False
        floor, falls = self.floor_geom, self._falls_on_touch
        for g1, g2 in d.contact.geom.tolist():
            if (g1 == floor and falls[g2]) or (g2 == floor and falls[g1]):
                return True
        return False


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


def scale_masses(model: mujoco.MjModel, mass_scale: float | dict[str, float], root_body: str) -> None:
    """Model error in the plant only: multiply masses and inertias of {body name: factor}, or of
    every body of the robot (rooted at ``root_body``; a task's objects keep theirs) by one factor.
    The controller's model keeps the nominal values (the paper's discussion: model error)."""
    if not isinstance(mass_scale, dict):
        root = model.body(root_body).id
        mass_scale = {model.body(i).name: mass_scale for i in range(1, model.nbody) if model.body_rootid[i] == root}
    for name, factor in mass_scale.items():
        if not np.isfinite(factor) or factor <= 0:
            raise ConfigurationError(f"mass_scale must be positive, got {factor}")
        i = model.body(name).id
        model.body_mass[i] *= factor
        model.body_inertia[i] *= factor
