"""Rendering of a plant: offscreen RGB frames (``rgb_array``, headless with MUJOCO_GL=egl) or
MuJoCo's passive viewer (``human``, needs a display), from a camera tracking the robot; an
external push (``xfrc_applied``) is drawn as a red arrow ending at the body it hits."""

from __future__ import annotations

import mujoco
import numpy as np

RENDER_MODES = ("human", "rgb_array")

ARROW_LENGTH = 0.004
"""Push arrows: length per newton [m/N] (a 150 N push: 0.6 m), capped at 1 m."""
_RED = np.array([0.9, 0.1, 0.1, 1.0], dtype=np.float32)


def add_push_arrows(scene: mujoco.MjvScene, model: mujoco.MjModel, data: mujoco.MjData) -> int:
    """Append to ``scene`` one arrow per body with an applied force, pointing along the force and
    ending at the body's COM; returns how many were drawn (as many as the scene has room for)."""
    drawn = 0
    for body in np.flatnonzero(np.any(data.xfrc_applied[:, 0:3] != 0.0, axis=1)):
        if scene.ngeom >= scene.maxgeom:
            break
        force = data.xfrc_applied[body, 0:3]
        magnitude = float(np.linalg.norm(force))
        tip = data.xipos[body]
        tail = tip - force / magnitude * min(1.0, ARROW_LENGTH * magnitude)
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(), _RED)
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.03, tail, tip)
        scene.ngeom += 1
        drawn += 1
    return drawn


class PlantRenderer:
    """Renders ``model``/``data`` in ``mode`` from a camera tracking body ``track_body``.

    Args:
        model, data: the plant.
        mode: one of :data:`RENDER_MODES`.
        track_body: the body the camera follows (the robot's floating base).
        width, height: image size [px] for ``rgb_array``.
        distance: camera distance to the tracked body [m] (larger robots need more).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        mode: str,
        track_body: int,
        width: int = 640,
        height: int = 480,
        distance: float = 3.2,
    ) -> None:
        self.model, self.data, self.mode = model, data, mode
        self.camera = mujoco.MjvCamera()
        self.camera.trackbodyid = track_body
        self.camera.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        self.camera.distance, self.camera.azimuth, self.camera.elevation = distance, 120.0, -12.0
        self.width, self.height = width, height
        self._renderer: mujoco.Renderer | None = None
        self._viewer = None

    def render(self) -> np.ndarray | None:
        """An RGB frame (H, W, 3) in ``rgb_array`` mode; syncs the viewer in ``human`` mode."""
        if self.mode == "rgb_array":
            if self._renderer is None:
                self._renderer = mujoco.Renderer(self.model, self.height, self.width)
            self._renderer.update_scene(self.data, self.camera)
            add_push_arrows(self._renderer.scene, self.model, self.data)
            return self._renderer.render()
        if self._viewer is None:
            from mujoco import viewer  # needs a display: imported only for render_mode="human"

            self._viewer = viewer.launch_passive(self.model, self.data)
        with self._viewer.lock():
            self._viewer.user_scn.ngeom = 0
            add_push_arrows(self._viewer.user_scn, self.model, self.data)
        self._viewer.sync()
        return None

    def close(self) -> None:
        """Release the GL context or the viewer window."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
