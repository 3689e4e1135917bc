"""The compiled backend: the DBFC step in C++ (``dbfc_native``, its own distribution in ``native/``).

``backend="native"`` (the default) runs the model terms and the two-stage DBFC step of eq (1)-(25)
in C++ on Pinocchio and eiquadprog; ``backend="python"`` runs the readable reference in
:mod:`dbfc_gym.dbfc`, which the compiled step is tested against (τ and F̂ to 1e-9). When
``dbfc_native`` is not installed or does not load, ``backend="native"`` raises
:class:`~dbfc_gym.errors.ConfigurationError` naming the fix, and the default (``backend=None``)
falls back to ``"python"`` with one warning.
"""

from __future__ import annotations

import warnings
from functools import cache
from types import ModuleType

import numpy as np

from dbfc_gym.errors import ConfigurationError
from dbfc_gym.model.robot import RobotModel
from dbfc_gym.model.robots import RobotSpec
from dbfc_gym.validation import finite_vector

BACKENDS = ("native", "python")
INSTALL_HINT = "pip install ./native (from the dbfc-gym checkout; needs g++ and the Python headers)"


@cache
def _load() -> tuple[ModuleType | None, str]:
    """The ``dbfc_native`` module, or None and why it could not be loaded."""
    try:
        import dbfc_native
    except ImportError as error:  # not installed, or built against another Pinocchio
        return None, str(error)
    return dbfc_native, ""


def native_available() -> bool:
    """Whether ``dbfc_native`` loads here."""
    return _load()[0] is not None


def native_module() -> ModuleType:
    """``dbfc_native``; ConfigurationError naming the fix when it is missing or fails to load."""
    module, why = _load()
    if module is None:
        raise ConfigurationError(f"backend='native' needs the compiled step: {INSTALL_HINT} ({why})")
    return module


def compiled_core() -> ModuleType | None:
    """``dbfc_native``'s extension for the compiled helpers that have a Python reference beside
    them (polygon geometry, swing sampling): used whenever it loads, whatever the backend."""
    module = _load()[0]
    return None if module is None else module._core


_warned = False


def resolve_backend(backend: str | None) -> str:
    """``"native"`` or ``"python"``: ``None`` is native when it loads, else python with one warning."""
    global _warned
    if backend is None:
        module, why = _load()
        if module is not None:
            return "native"
        if not _warned:
            _warned = True
            warnings.warn(
                f"dbfc_native is not available ({why}); using the python backend, ~5x slower: {INSTALL_HINT}",
                RuntimeWarning,
                stacklevel=3,
            )
        return "python"
    if backend not in BACKENDS:
        raise ConfigurationError(f"unknown backend {backend!r}; choose one of {BACKENDS}")
    if backend == "native":
        native_module()
    return backend


class NativeRobotModel(RobotModel):
    """:class:`RobotModel` whose per-step terms come from the compiled model.

    The Pinocchio model of the base class is still built (the IK, keyframes and limits use it);
    :meth:`update_from_mujoco` and every accessor of the terms run in C++ on a model built from the
    same MJCF, with the same frame ids. ``data`` (Pinocchio's, from the base class) is not updated
    after construction: read the terms through the accessors. After
    :meth:`update_kinematics_from_mujoco` the compiled model computes M, N and J̇q̇ on their first
    read (the same numbers as a full update).
    """

    backend = "native"

    def __init__(self, robot: str | RobotSpec = "humanoid") -> None:
        super().__init__(robot)
        self.engine = native_module().RobotModel(str(self.xml_path))
        """The compiled model (``dbfc_native.RobotModel``)."""
        if (self.engine.nq, self.engine.nv, self.engine.nframes) != (self.nq, self.nv, self.model.nframes):
            raise ConfigurationError(f"the compiled model of {self.xml_path} differs from Pinocchio's")
        self.engine.update(self._q, self._v)

    def _compute(self, q: np.ndarray, v: np.ndarray) -> None:
        self.engine.update(q, v)
        self.updates += 1

    def update_from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        self._update_from_mujoco(qpos, qvel, True)

    def update_kinematics_from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> None:
        # M, N and J̇q̇ on their first read: ~2.5 µs less where nothing reads them (an observation).
        self._update_from_mujoco(qpos, qvel, False)

    def _update_from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray, dynamics: bool) -> None:
        # The compiled model checks shapes and finiteness itself (every physics step, so not twice);
        # anything it refuses goes through the Python checks for the same error as the reference.
        try:
            self.engine.update_from_mujoco(qpos, qvel, dynamics)
        except (TypeError, ValueError):
            qpos, qvel = finite_vector(qpos, self.nq, "qpos"), finite_vector(qvel, self.nv, "qvel")
            self.engine.update_from_mujoco(qpos, qvel, dynamics)
        self.updates += 1

    q = property(lambda self: self.engine.q, doc=RobotModel.q.__doc__)
    v = property(lambda self: self.engine.v, doc=RobotModel.v.__doc__)
    M = property(lambda self: self.engine.M, doc=RobotModel.M.__doc__)
    N = property(lambda self: self.engine.N, doc=RobotModel.N.__doc__)
    com = property(lambda self: self.engine.com, doc=RobotModel.com.__doc__)
    com_velocity = property(lambda self: self.engine.com_velocity, doc=RobotModel.com_velocity.__doc__)
    angular_momentum = property(lambda self: self.engine.angular_momentum, doc=RobotModel.angular_momentum.__doc__)

    def frame_position(self, frame: int) -> np.ndarray:
        return self.engine.frame_position(frame)

    def frame_rotation(self, frame: int) -> np.ndarray:
        return self.engine.frame_rotation(frame)

    def frame_jacobian(self, frame: int) -> np.ndarray:
        return self.engine.frame_jacobian(frame)

    def frame_velocity(self, frame: int) -> np.ndarray:
        return self.engine.frame_velocity(frame)

    def frame_bias_acceleration(self, frame: int) -> np.ndarray:
        return self.engine.frame_bias_acceleration(frame)

    def point_jacobian(self, frame: int, point: np.ndarray) -> np.ndarray:
        return self.engine.point_jacobian(frame, finite_vector(point, 3, "point"))

    def point_bias_acceleration(self, frame: int, point: np.ndarray) -> np.ndarray:
        return self.engine.point_bias_acceleration(frame, finite_vector(point, 3, "point"))


def robot_model(robot: str | RobotSpec = "humanoid", backend: str | None = None) -> RobotModel:
    """The controller's model of ``robot`` on ``backend`` (see the module docstring)."""
    return NativeRobotModel(robot) if resolve_backend(backend) == "native" else RobotModel(robot)
