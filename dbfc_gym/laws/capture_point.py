"""A capture-point (DCM) standing balance law: the whole support polygon, then a bounded hip strategy.

Linear inverted pendulum (LIPM) of COM height z₀ above the ground, horizontal COM C [m]:

    ω = sqrt(g / z₀) [1/s],   ξ = C + Ċ/ω [m]                     (capture point, DCM)
    ξ̇ = ω (ξ - r)                                                   (r: the CMP [m])
    C̈ = ω² (C - r),   r = p - (ẑ × L̇) / (m g)                       (p: the COP (ZMP) [m])

The law asks for the CMP r = ξ + k_ξ (ξ - ξ_des), so that ξ̇ = -ω k_ξ (ξ - ξ_des) (ξ returns to
ξ_des at the rate ω k_ξ and C follows it), and realises it with the COP first:

1. p = the closest point to r of the support polygon (both soles, shrunk by the COP margin, each
   foot keeping ``min_share`` of the load; the whole convex hull, its corners included): the
   ankle strategy;
2. while r is outside the polygon (ξ more than 1/(1 + k_ξ) of the way to the edge, where the COP
   alone recovers at less than the asked rate), the rest of r - p comes from a hip strategy
   L̇ = m g ẑ × (r - p) [N·m], bounded in size (``hip_rate_limit``) and faded out as |L| nears
   ``angular_momentum_limit`` (the upper body can only swing so far);
3. while r is inside, the room left inside the polygon damps the angular momentum,
   L̇ = -K_L L, as far as the COP can take it (the hip swing and the push's own L come back).

The COM acceleration then matches the realised CMP, C̈_xy = ω² (C - r), so that the contact QP
(6) can meet u exactly instead of falling back to the least squares of eq (14), which trades C̈
against L̇ by its weights Q (with the paper's COM PD (24) that trade tilts the torso);
vertically C̈_z = K_p (z_des - z) - K_d ż, and ω² uses g + C̈_z so that the moment about the COM
stays consistent with the vertical force. Yaw: L̇_z = -K_L L_z.

This module is meant as the one home of the LIPM capture point ξ and ω (the push sweep's
ankle-strategy bound m ω d uses them) and of the support-polygon geometry. Where ``dbfc_native``
is installed, :func:`convex_hull`, :func:`inside` and :func:`closest_point` run compiled (the law
and the stepper ask for them several times every physics step), the same numbers bit for bit as
the Python here (``_python_convex_hull``, ``_python_inside``, ``_python_closest_point``), which
``tests/test_capture_point.py`` checks. On the native robot model :func:`robot_support_polygon`
and :func:`capture_point_command` (Recover-v0's nominal, every physics step) are one compiled call
each, again the Python's numbers bit for bit: the law and the sole corners are written in float
arithmetic for that (numpy's BLAS-backed dot and norm may fuse multiply-adds, machine by machine).

Gains (:class:`CapturePointGains`, humanoid): k_ξ 0.5, height PD 40 /s² and 2√40 /s, K_L 5 /s,
|L̇_hip| <= 60 N·m, faded out at |L| = 15 N·m·s, 5 % of the load on each foot (hip bounds x the
robot's ``wrench_scale``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.model.native import compiled_core
from dbfc_gym.model.robot import RobotModel
from dbfc_gym.model.robots import FootSpec, RobotSpec
from dbfc_gym.spatial import GRAVITY
from dbfc_gym.validation import positive


# ------------------------------------------------------------------------------------ the LIPM
def lipm_frequency(com_height: float, gravity: float = GRAVITY) -> float:
    """ω = sqrt(g / z₀) [1/s] of the LIPM with COM height z₀ [m] above the ground, |g| [m/s²]."""
    return math.sqrt(positive(gravity, "gravity") / positive(com_height, "com_height"))


def capture_point(
    position: Sequence[float], velocity: Sequence[float], com_height: float, gravity: float = GRAVITY
) -> np.ndarray:
    """LIPM capture point ξ = x + ẋ/ω [m], ω = sqrt(g/z₀), of the horizontal COM state (x, y) [m],
    (ẋ, ẏ) [m/s] (only the first two entries are read)."""
    omega = lipm_frequency(com_height, gravity)
    x = np.asarray(position, dtype=float)[:2]
    xd = np.asarray(velocity, dtype=float)[:2]
    if x.shape != (2,) or xd.shape != (2,) or not all(map(math.isfinite, (*x.tolist(), *xd.tolist()))):
        raise InvalidCommandError("capture_point needs finite COM position and velocity (x, y)")
    return x + xd / omega


# ---------------------------------------------------------------------------- support polygon
def convex_hull(points: np.ndarray) -> np.ndarray:
    """Corners (k, 2) [m] of the convex hull of ``points`` (n, 2), counter-clockwise (monotone chain),
    starting at the lowest x (then y)."""
    points = np.asarray(points, dtype=float)[:, :2]
    core = compiled_core()
    return _python_convex_hull(points) if core is None else core.convex_hull(np.ascontiguousarray(points))


def _python_convex_hull(points: np.ndarray) -> np.ndarray:
    """:func:`convex_hull` in Python, the reference."""
    if len(points) > 16:
        points = points[~_inside_extremes(points)]
    pts = sorted(map(tuple, points.tolist()))

    def half(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            px, py = p
            while len(out) >= 2:
                (ox, oy), (ax, ay) = out[-2], out[-1]
                if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > 1e-12:  # a left turn o -> a -> p
                    break
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]))


_NEXT_OF_8 = np.array([1, 2, 3, 4, 5, 6, 7, 0])


def _inside_extremes(points: np.ndarray) -> np.ndarray:
    """Which ``points`` lie strictly inside the polygon of the extreme ones along x, y, x + y and
    x - y (Akl-Toussaint): inside the hull, never its corners. The law's polygon is a Minkowski
    sum of 128 points, of which this leaves the hull's few to the Python chain."""
    x, y = points[:, 0], points[:, 1]
    diff, total = x - y, x + y
    ids = np.array([x.argmin(), diff.argmin(), y.argmax(), total.argmax(), x.argmax(), diff.argmax(), y.argmin(),
                    total.argmin()])  # fmt: skip
    ox, oy = x[ids], y[ids]
    # Clockwise order around the extremes (x min, up-left, y max, ...): inside is right of every
    # edge o -> a, where (a - o) × (p - o) = e_x y - e_y x - (e_x o_y - e_y o_x) < 0.
    ex, ey = ox[_NEXT_OF_8] - ox, oy[_NEXT_OF_8] - oy
    cross = y[:, None] * ex - x[:, None] * ey - (ex * oy - ey * ox)
    return (cross < -1e-9).all(axis=1)


def support_polygon(
    positions: Sequence[np.ndarray],
    rotations: Sequence[np.ndarray],
    feet: Sequence[FootSpec],
    margin: float = 0.0,
    min_share: float = 0.0,
) -> np.ndarray:
    """Convex polygon (k, 2) [m], world xy, counter-clockwise, of the net COPs the soles ``feet`` at
    sole-frame ``positions`` / ``rotations`` (world) can make, each sole shrunk by ``margin`` [m] on
    every side (the contact's COP bounds of eq (9)-(10) with the robot's ``cop_margin``) and each
    carrying at least ``min_share`` of the total normal force.

    With ``min_share`` 0 this is the convex hull of the soles. With a share s, p = Σ λ_i c_i (c_i in
    sole i, λ_i >= s, Σ λ_i = 1) ranges over s Σ_i sole_i ⊕ (1 - n s) hull(soles): a COP that
    unloads a foot entirely would lift it (the contact QP keeps f_min on it anyway).
    """
    soles = []
    for p, R, (hx, hy) in zip(positions, rotations, sole_half_extents(feet, margin).tolist(), strict=True):
        (x, y), ((r00, r01), (r10, r11)) = np.asarray(p)[:2].tolist(), np.asarray(R)[:2, :2].tolist()
        corners = ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))
        soles.append(np.array([[x + (lx * r00 + ly * r01), y + (lx * r10 + ly * r11)] for lx, ly in corners]))
    hull = convex_hull(np.concatenate(soles))
    if min_share <= 0.0:
        return hull
    if min_share * len(soles) >= 1.0:
        raise ConfigurationError(f"min_share {min_share} leaves no free load for {len(soles)} soles")
    points = (1.0 - len(soles) * min_share) * hull
    for sole in soles:  # Minkowski sum with s·sole, vertex by vertex
        points = (points[:, None, :] + min_share * sole[None, :, :]).reshape(-1, 2)
    return convex_hull(points)


def robot_support_polygon(
    robot: RobotModel, frames: Sequence[int], feet: Sequence[FootSpec], margin: float = 0.0, min_share: float = 0.0
) -> np.ndarray:
    """:func:`support_polygon` of the sole frames ``frames`` of ``robot`` at its last update."""
    engine = getattr(robot, "engine", None)  # the native model: one compiled call
    if engine is not None:
        return compiled_core().robot_support_polygon(engine, list(frames), sole_half_extents(feet, margin), min_share)
    positions = [robot.frame_position(f) for f in frames]
    return support_polygon(positions, [robot.frame_rotation(f) for f in frames], feet, margin, min_share)


def sole_half_extents(feet: Sequence[FootSpec], margin: float) -> np.ndarray:
    """(n, 2) half length and half width [m] of the soles ``feet``, each shrunk by ``margin``."""
    return _half_extents_of(tuple(feet), float(margin))


@cache  # the same few soles and margins every physics step
def _half_extents_of(feet: tuple[FootSpec, ...], margin: float) -> np.ndarray:
    rows = [
        [positive(0.5 * f.length - margin, "half-length"), positive(0.5 * f.width - margin, "half-width")] for f in feet
    ]
    halves = np.array(rows)
    halves.flags.writeable = False
    return halves


def inside(polygon: np.ndarray, point: np.ndarray, tol: float = 1e-12) -> bool:
    """Whether ``point`` (x, y) lies in the counter-clockwise convex ``polygon`` (edges included)."""
    core = compiled_core()
    if core is None:
        return _python_inside(polygon, point, tol)
    return core.polygon_contains(np.ascontiguousarray(polygon, dtype=float), float(point[0]), float(point[1]), tol)


def _python_inside(polygon: np.ndarray, point: np.ndarray, tol: float = 1e-12) -> bool:
    """:func:`inside` in Python, the reference."""
    # On floats: the law asks this a few times every physics step, of polygons of 4-20 corners.
    x, y = float(point[0]), float(point[1])
    corners = polygon.tolist()
    ox, oy = corners[-1]
    for ax, ay in corners:  # the edge o -> a: the point must not be right of it
        if (ax - ox) * (y - oy) - (ay - oy) * (x - ox) < -tol:
            return False
        ox, oy = ax, ay
    return True


def closest_point(polygon: np.ndarray, point: np.ndarray) -> np.ndarray:
    """The point of the convex ``polygon`` nearest to ``point`` [m]: itself when inside, else its
    projection onto the nearest edge (a corner included)."""
    core = compiled_core()
    if core is None:
        return _python_closest_point(polygon, point)
    point = np.asarray(point, dtype=float)
    return core.closest_point(np.ascontiguousarray(polygon, dtype=float), float(point[0]), float(point[1]))


def _python_closest_point(polygon: np.ndarray, point: np.ndarray) -> np.ndarray:
    """:func:`closest_point` in Python, the reference."""
    point = np.asarray(point, dtype=float)[:2]
    if _python_inside(polygon, point):
        return point.copy()
    a, b = polygon, np.roll(polygon, -1, axis=0)
    edge = b - a
    t = np.clip(np.einsum("ij,ij->i", point - a, edge) / np.einsum("ij,ij->i", edge, edge), 0.0, 1.0)
    candidates = a + t[:, None] * edge
    return candidates[np.argmin(np.sum((candidates - point) ** 2, axis=1))]


def distance_to_edge(polygon: np.ndarray, point: np.ndarray, direction: np.ndarray) -> float:
    """Distance [m] from ``point`` inside the convex ``polygon`` to its edge along the unit
    ``direction``: d of the ankle-strategy push bound Δv_max = ω d."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    normal = np.stack([(b - a)[:, 1], -(b - a)[:, 0]], axis=1)  # outward for counter-clockwise
    rate = normal @ np.asarray(direction)[:2]
    slack = np.einsum("ij,ij->i", a - np.asarray(point)[:2], normal)
    ahead = rate > 1e-12
    return float(np.min(slack[ahead] / rate[ahead])) if np.any(ahead) else math.inf


# ------------------------------------------------------------------------------------- the law
@dataclass(frozen=True)
class CapturePointGains:
    """Gains of the capture-point law.

    Attributes:
        xi_gain: k_ξ of r = ξ + k_ξ (ξ - ξ_des) [-]: ξ returns at the rate ω k_ξ.
        height_kp, height_kd: the vertical COM PD [1/s², 1/s].
        angular_gain: K_L of the angular-momentum damping L̇ = -K_L L [1/s].
        hip_rate_limit: bound on |L̇| of the hip strategy [N·m].
        angular_momentum_limit: |L| at which the hip strategy has faded out [N·m·s].
        min_share: least share of the weight on each foot [-] (:func:`support_polygon`).
    """

    xi_gain: float = 0.5
    height_kp: float = 40.0
    height_kd: float = float(2.0 * np.sqrt(40.0))
    angular_gain: float = 5.0
    hip_rate_limit: float = 60.0
    angular_momentum_limit: float = 15.0
    min_share: float = 0.05

    @classmethod
    def of(cls, robot: RobotSpec) -> CapturePointGains:
        """The robot description's height PD and K_L; the hip bounds scaled by its ``wrench_scale``
        (about its mass relative to the humanoid's)."""
        k = robot.wrench_scale
        return cls(
            height_kp=robot.com_kp,
            height_kd=robot.com_kd,
            angular_gain=robot.angular_gain,
            hip_rate_limit=cls.hip_rate_limit * k,
            angular_momentum_limit=cls.angular_momentum_limit * k,
        )


@dataclass(frozen=True)
class CapturePointCommand:
    """One evaluation of the law.

    Attributes:
        com_acceleration: C̈_des (3) [m/s²], world.
        angular_momentum_rate: L̇_des (3) [N·m], world, about the COM.
        capture_point: ξ (2) [m].
        cop: p (2) [m], inside the polygon.
        cmp: the realised CMP r (2) [m] (beyond p only with the hip strategy).
        omega: ω [1/s] (with g + C̈_z).
        hip: whether the hip strategy is on (ξ's CMP target outside the polygon).
    """

    com_acceleration: np.ndarray
    angular_momentum_rate: np.ndarray
    capture_point: np.ndarray
    cop: np.ndarray
    cmp: np.ndarray
    omega: float
    hip: bool


def capture_point_law(
    com: np.ndarray,
    com_velocity: np.ndarray,
    angular_momentum: np.ndarray,
    mass: float,
    gravity: float,
    polygon: np.ndarray,
    ground_height: float,
    com_target: np.ndarray,
    gains: CapturePointGains = CapturePointGains(),
) -> CapturePointCommand:
    """The law of the module docstring at one state.

    Args:
        com, com_velocity: C [m], Ċ [m/s], world.
        angular_momentum: centroidal L [N·m·s], world.
        mass: m [kg]; gravity: |g| [m/s²].
        polygon: counter-clockwise support polygon (k, 2) [m] the COP must stay in.
        ground_height: z of the soles [m] (z₀ = C_z - ground_height).
        com_target: (ξ_des x, ξ_des y, z_des) [m]: where ξ, then C, return to; the COM height.
    """
    (cx, cy, cz), (vx, vy, vz), (Lx, Ly, Lz) = (
        np.asarray(v, dtype=float).tolist() for v in (com, com_velocity, angular_momentum)
    )
    tx, ty, tz = np.asarray(com_target, dtype=float).tolist()
    # A collapsing robot (COM near the soles) still gets a finite command: its episode ends anyway.
    height = max(cz - ground_height, 0.01)
    acc_z = gains.height_kp * (tz - cz) - gains.height_kd * vz
    # The vertical force is m (g + C̈_z): the LIPM's ω² and the CMP shift of L̇ use it, so that
    # C̈_xy and L̇ leave the contacts no moment to make up (a floor at g/10 keeps it a pendulum).
    g_eff = max(gravity + acc_z, 0.1 * gravity)
    omega = math.sqrt(g_eff / height)
    xi = (cx + vx / omega, cy + vy / omega)
    cmp = (xi[0] + gains.xi_gain * (xi[0] - tx), xi[1] + gains.xi_gain * (xi[1] - ty))
    px, py = closest_point(polygon, np.array(cmp)).tolist()
    weight = mass * g_eff
    hip = not (abs(px - cmp[0]) <= 1e-9 and abs(py - cmp[1]) <= 1e-9)
    if hip:
        # L̇ = m g ẑ × (r - p): the angular momentum rate that moves the CMP from p to r.
        rx, ry = weight * -(cmp[1] - py), weight * (cmp[0] - px)
        size = math.sqrt(rx * rx + ry * ry)
        if size > gains.hip_rate_limit:
            scale = gains.hip_rate_limit / size
            rx, ry = rx * scale, ry * scale
        if rx * Lx + ry * Ly > 0.0:  # fade the swing out as |L| grows: the trunk and arms run out of range
            fade = min(max(1.0 - math.sqrt(Lx * Lx + Ly * Ly) / gains.angular_momentum_limit, 0.0), 1.0)
            rx, ry = rx * fade, ry * fade
    else:
        # Damping only with the COP room ξ leaves: p = r + (ẑ × L̇)/(m g), kept in the polygon.
        dx, dy = -gains.angular_gain * Lx, -gains.angular_gain * Ly
        px, py = closest_point(polygon, np.array([cmp[0] + -dy / weight, cmp[1] + dx / weight])).tolist()
        rx, ry = weight * -(cmp[1] - py), weight * (cmp[0] - px)
    realised = np.array([px - -ry / weight, py - rx / weight])  # r = p - (ẑ × L̇)/(m g)
    omega2 = omega * omega
    acc = np.array([omega2 * (cx - realised[0]), omega2 * (cy - realised[1]), acc_z])
    angular = np.array([rx, ry, -gains.angular_gain * Lz])
    xi, cop = np.array(xi), np.array([px, py])
    return CapturePointCommand(acc, angular, xi, cop, realised, omega, hip)


def capture_point_command(
    robot: RobotModel,
    frames: Sequence[int],
    feet: Sequence[FootSpec] | Mapping[str, FootSpec],
    com_target: np.ndarray,
    margin: float,
    gains: CapturePointGains = CapturePointGains(),
) -> CapturePointCommand:
    """:func:`capture_point_law` at the state of ``robot``'s last update, the support polygon of its
    sole frames ``frames`` (soles ``feet``, in the same order) shrunk by ``margin`` [m]."""
    feet = list(feet.values()) if isinstance(feet, Mapping) else list(feet)
    engine = getattr(robot, "engine", None)  # the native model: one compiled call
    if engine is not None:
        g = (gains.xi_gain, gains.height_kp, gains.height_kd, gains.angular_gain, gains.hip_rate_limit,
             gains.angular_momentum_limit, gains.min_share)  # fmt: skip
        target = np.asarray(com_target, dtype=float)
        out = compiled_core().capture_point_command(
            engine, list(frames), sole_half_extents(feet, margin), target, robot.gravity_magnitude, g
        )
        return CapturePointCommand(*out)
    polygon = robot_support_polygon(robot, frames, feet, margin, gains.min_share)
    ground = float(np.mean([robot.frame_position(f)[2] for f in frames]))
    return capture_point_law(
        robot.com,
        robot.com_velocity,
        robot.angular_momentum,
        robot.mass,
        robot.gravity_magnitude,
        polygon,
        ground,
        com_target,
        gains,
    )
