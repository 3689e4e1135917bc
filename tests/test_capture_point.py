"""The capture-point standing law: its geometry and equations without a simulator, then one push the
paper's controller does not survive and the capture-point controller does."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import dbfc_gym  # noqa: F401
from agents import push_sweep
from agents.push_sweep import DirectionResult, capture_point_bound, settle, survives, sweep
from agents.scripted import scripted_policy
from dbfc_gym.errors import ConfigurationError
from dbfc_gym.laws import capture_point as cp
from dbfc_gym.laws.capture_point import (
    CapturePointGains,
    capture_point,
    capture_point_law,
    closest_point,
    convex_hull,
    distance_to_edge,
    inside,
    lipm_frequency,
    support_polygon,
)
from dbfc_gym.model.native import compiled_core
from dbfc_gym.model.robots import FootSpec

G = 9.81
MASS = 75.0
HEIGHT = 0.9
FOOT = FootSpec("sole", 0.24, 0.10)
EYE = np.eye(3)
# Two feet 0.2 m apart: the hull spans x ∈ [-0.12, 0.12], y ∈ [-0.15, 0.15].
POLYGON = support_polygon([np.array([0.0, 0.1, 0.0]), np.array([0.0, -0.1, 0.0])], [EYE, EYE], [FOOT, FOOT])
TARGET = np.array([0.0, 0.0, HEIGHT])


def law(com_xy=(0.0, 0.0), velocity_xy=(0.0, 0.0), angular_momentum=(0.0, 0.0, 0.0), **gains):
    com = np.array([*com_xy, HEIGHT])
    velocity = np.array([*velocity_xy, 0.0])
    gains = CapturePointGains(**gains)
    return capture_point_law(com, velocity, np.array(angular_momentum), MASS, G, POLYGON, 0.0, TARGET, gains)


def test_capture_point_is_the_lipm_one() -> None:
    omega = lipm_frequency(HEIGHT, G)
    assert omega == pytest.approx(math.sqrt(G / HEIGHT))
    xi = capture_point([0.1, -0.2, 0.9], [0.5, 0.3, 0.0], HEIGHT, G)
    assert np.allclose(xi, [0.1 + 0.5 / omega, -0.2 + 0.3 / omega])
    assert law(velocity_xy=(0.3, 0.0)).capture_point == pytest.approx([0.3 / omega, 0.0])


def test_support_polygon_is_the_hull_of_the_soles_corners_included() -> None:
    assert len(POLYGON) == 4
    assert np.allclose(np.sort(POLYGON, axis=0)[[0, -1]], [[-0.12, -0.15], [0.12, 0.15]])
    assert distance_to_edge(POLYGON, np.zeros(2), np.array([1.0, 0.0])) == pytest.approx(0.12)
    diagonal = np.array([0.12, 0.15]) / np.hypot(0.12, 0.15)
    assert distance_to_edge(POLYGON, np.zeros(2), diagonal) == pytest.approx(np.hypot(0.12, 0.15))
    # A COP margin shrinks every sole; a least load share on each foot pulls the corners inwards.
    shrunk = support_polygon([np.array([0.0, 0.1, 0.0]), np.array([0.0, -0.1, 0.0])], [EYE, EYE], [FOOT] * 2, 0.01)
    assert np.allclose(np.abs(shrunk).max(axis=0), [0.11, 0.14])
    shared = support_polygon([np.array([0.0, 0.1, 0.0]), np.array([0.0, -0.1, 0.0])], [EYE] * 2, [FOOT] * 2, 0.0, 0.1)
    assert np.abs(shared[:, 1]).max() == pytest.approx(0.15 - 0.1 * 0.2)  # 10 % stays on the other foot
    with pytest.raises(ConfigurationError):
        support_polygon([np.zeros(3), np.zeros(3)], [EYE] * 2, [FOOT] * 2, 0.0, 0.5)


def test_convex_hull_and_closest_point() -> None:
    rng = np.random.default_rng(0)
    points = rng.uniform(-1.0, 1.0, (50, 2))
    hull = convex_hull(points)
    assert all(inside(hull, p) for p in points)
    edges = np.roll(hull, -1, axis=0) - hull
    assert np.all(edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0] > 0)
    assert np.allclose(closest_point(POLYGON, [0.05, 0.05]), [0.05, 0.05])
    assert np.allclose(closest_point(POLYGON, [0.5, 0.0]), [0.12, 0.0])
    assert np.allclose(closest_point(POLYGON, [0.5, 0.5]), [0.12, 0.15])  # a corner
    for p in rng.uniform(-1.0, 1.0, (50, 2)):
        q = closest_point(POLYGON, p)
        assert inside(POLYGON, q, tol=1e-9)


def test_com_acceleration_is_omega_squared_times_com_minus_cop() -> None:
    """At rest 2 cm ahead of the target: p = ξ + k_ξ (ξ - ξ_des) = 3 cm, C̈ = ω² (C - p) backwards."""
    out = law(com_xy=(0.02, 0.0))
    omega = lipm_frequency(HEIGHT, G)
    assert not out.hip
    assert out.cop == pytest.approx([0.03, 0.0])
    assert out.com_acceleration[:2] == pytest.approx(omega**2 * (np.array([0.02, 0.0]) - out.cop))
    assert out.com_acceleration[0] == pytest.approx(-(omega**2) * 0.01)
    assert out.com_acceleration[2] == pytest.approx(0.0)
    assert out.angular_momentum_rate == pytest.approx(np.zeros(3))
    # Moving forward inside the polygon: the COP goes ahead of ξ, the COM decelerates.
    moving = law(velocity_xy=(0.2, 0.0))
    assert moving.cop[0] > moving.capture_point[0] > 0.0 and moving.com_acceleration[0] < 0.0


def test_vertical_pd_on_the_com_height() -> None:
    out = capture_point_law(
        np.array([0.0, 0.0, HEIGHT - 0.01]), np.zeros(3), np.zeros(3), MASS, G, POLYGON, 0.0, TARGET
    )
    gains = CapturePointGains()
    assert out.com_acceleration[2] == pytest.approx(gains.height_kp * 0.01)
    assert out.omega == pytest.approx(math.sqrt((G + gains.height_kp * 0.01) / (HEIGHT - 0.01)))


def test_hip_strategy_only_when_the_capture_point_leaves_the_polygon() -> None:
    omega = lipm_frequency(HEIGHT, G)
    inside_push = law(velocity_xy=(0.06 * omega, 0.0))  # ξ = 6 cm, its CMP target 9 cm: inside
    assert not inside_push.hip and inside_push.angular_momentum_rate == pytest.approx(np.zeros(3))
    gains = CapturePointGains()
    far = law(velocity_xy=(0.3 * omega, 0.0))  # ξ = 30 cm: far beyond the 12 cm front edge
    assert far.hip
    assert far.cop == pytest.approx([0.12, 0.0])  # the COP on the edge
    rate = far.angular_momentum_rate
    assert rate[1] > 0.0 and abs(rate[0]) < 1e-9  # pitch forward, as a hip strategy does
    assert np.linalg.norm(rate[:2]) == pytest.approx(gains.hip_rate_limit)  # bounded
    assert far.cmp[0] > far.cop[0]  # the CMP beyond the COP: more deceleration than the ankle gives
    assert far.com_acceleration[0] == pytest.approx(omega**2 * (0.0 - far.cmp[0]))
    diagonal = law(velocity_xy=(0.3 * omega, -0.3 * omega))
    assert diagonal.hip and np.allclose(diagonal.cop, [0.12, -0.15])  # the corner is used
    assert np.linalg.norm(diagonal.angular_momentum_rate[:2]) <= gains.hip_rate_limit + 1e-9
    # The swing fades out as |L| reaches its limit in the same direction.
    spent = law(velocity_xy=(0.3 * omega, 0.0), angular_momentum=(0.0, gains.angular_momentum_limit, 0.0))
    assert spent.hip and spent.angular_momentum_rate[:2] == pytest.approx(np.zeros(2))


def test_angular_momentum_is_damped_with_the_room_left() -> None:
    gains = CapturePointGains()
    L = np.array([0.5, -1.0, 2.0])
    out = law(angular_momentum=L)
    assert not out.hip
    assert out.angular_momentum_rate == pytest.approx(-gains.angular_gain * L)
    assert inside(POLYGON, out.cop)
    assert out.com_acceleration[:2] == pytest.approx(np.zeros(2), abs=1e-9)  # ξ at its target: C̈ = 0
    # Too much to damp through the COP: damped only as far as the polygon allows.
    big = law(angular_momentum=[0.0, -200.0, 0.0])
    assert inside(POLYGON, big.cop, tol=1e-9) and 0.0 < big.angular_momentum_rate[1] < 1000.0


# ---------------------------------------------------------------------------------- in simulation
PUSH_ANGLE = 45.0  # forward-left, toward a foot's corner
PUSH_IMPULSE = 33.0  # N·s: about 0.75 of the ankle-strategy bound there (43 N·s)


def test_capture_point_controller_survives_a_diagonal_push_the_paper_controller_does_not() -> None:
    env = gym.make("dbfc_gym/Balance-v0", random_pushes=False, max_episode_steps=10**6)
    angle = math.radians(PUSH_ANGLE)
    force = PUSH_IMPULSE / 0.1 * np.array([math.cos(angle), math.sin(angle), 0.0])
    paper = scripted_policy(env)
    capture = scripted_policy(env, controller="capture_point")
    settle(env, capture, 0)
    assert 0.7 < PUSH_IMPULSE / capture_point_bound(env, angle) < 0.85
    assert not survives(env, paper, force, 0.1, 0)
    assert survives(env, capture, force, 0.1, 0)
    env.close()


@pytest.mark.parametrize("mode", ["dbfc", "dbfc_residual", "torque"])
def test_capture_point_policy_stands_in_the_dbfc_and_torque_modes(mode: str) -> None:
    env = gym.make("dbfc_gym/Balance-v0", action_mode=mode, random_pushes=False)
    obs, _ = env.reset(seed=1)
    policy = scripted_policy(env, controller="capture_point")
    for _ in range(50):
        action, _ = policy.predict(obs)
        assert env.action_space.contains(action)
        obs, _, terminated, _, info = env.step(action)
        assert not terminated
    assert info["torso_tilt"] < 0.2
    assert not policy.last_law.hip


def test_capture_point_policy_refuses_pd_mode_and_the_walker() -> None:
    with pytest.raises(ConfigurationError):
        scripted_policy(gym.make("dbfc_gym/Balance-v0", action_mode="pd"), controller="capture_point")
    with pytest.raises(ConfigurationError):
        scripted_policy(gym.make("dbfc_gym/Walk-v0"), controller="capture_point")
    with pytest.raises(ConfigurationError):
        scripted_policy(gym.make("dbfc_gym/Balance-v0"), controller="lqr")


def test_sure_impulse_stops_at_the_first_grid_push_that_fell() -> None:
    grid = ((10.0, True), (20.0, True), (30.0, False), (40.0, True))
    assert DirectionResult(0.0, 40.0, 30.0, grid=grid).sure_impulse == 20.0
    assert DirectionResult(0.0, 40.0, 30.0).sure_impulse is None
    assert DirectionResult(0.0, 5.0, 30.0, grid=((10.0, False),)).sure_impulse == 0.0


def test_push_sweep_grid_brackets_the_paper_controllers_forward_push() -> None:
    """Forward, the paper's controller survives half its ankle bound and falls at three times it;
    the grid's floor is then at least that half and below the fall."""
    (result,) = sweep("dbfc_gym/Balance-v0", scripted_policy, 1, 0.1, 2, progress=False, grid_step=0.5)
    impulses = [i for i, _ in result.grid]
    assert np.allclose(np.diff(impulses), 0.5 * result.bound) and impulses[0] == pytest.approx(0.5 * result.bound)
    assert result.grid[0][1] and not result.grid[-1][1]
    assert 0.5 * result.bound <= result.sure_impulse < impulses[[s for _, s in result.grid].index(False)]


def test_push_sweep_of_a_policy_that_does_not_stand_is_zero(monkeypatch) -> None:
    # A policy that has let its COM leave the support while settling (as SAC's pd policies on
    # Balance-v0 do) has a negative ankle bound there; bisecting from it pushed the other way and
    # reported negative impulses. It survives no push.
    monkeypatch.setattr(push_sweep, "capture_point_bound", lambda env, angle: -10.0)
    trials = []
    monkeypatch.setattr(push_sweep, "survives", lambda *args: trials.append(args) or True)
    (result,) = sweep("dbfc_gym/Balance-v0", scripted_policy, 1, 0.1, 2, progress=False)
    assert (result.impulse, result.bound, trials) == (0.0, -10.0, [])


def test_push_sweep_cli_passes_env_kwargs_to_the_env(monkeypatch, tmp_path) -> None:
    """``--env-kwargs`` reaches gym.make beside the sweep's own kwargs and is recorded in the JSON;
    anything but a JSON object, or a kwarg the sweep sets itself, is refused."""
    import json

    from agents import push_sweep

    seen = {}

    def fake_sweep(env_id, make_policy, directions, duration, iterations, env_kwargs, grid_step=0.0):
        seen.update(env_kwargs)
        return [DirectionResult(0.0, 40.0, 30.0, 60.0)]

    monkeypatch.setattr(push_sweep, "sweep", fake_sweep)
    argv = ["--env", "dbfc_gym/Recover-v0", "--env-kwargs", '{"step_time": 0.16}', "--out", str(tmp_path)]
    assert push_sweep.main(argv) == 0
    assert seen == {"action_mode": "dbfc_residual", "step_time": 0.16}
    assert json.loads((tmp_path / "push_sweep.json").read_text())["env_kwargs"]["step_time"] == 0.16
    with pytest.raises(SystemExit):
        push_sweep.main(["--env-kwargs", "[0.16]", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        push_sweep.main(["--env-kwargs", '{"random_pushes": true}', "--out", str(tmp_path)])


def test_convex_hull_keeps_every_corner_of_many_points() -> None:
    """Above 16 points the hull filters the points inside the extremes' octagon first: the corners
    must be Qhull's (general position) and of a Minkowski sum of soles (the law's polygon)."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(3)
    clouds = [rng.uniform(-1.0, 1.0, (n, 2)) for n in (17, 40, 300)]
    clouds += [(rng.uniform(-0.2, 0.2, (8, 1, 2)) + rng.uniform(-0.05, 0.05, (1, 16, 2))).reshape(-1, 2)]
    for points in clouds:
        hull = convex_hull(points)
        expected = points[ConvexHull(points).vertices]
        assert sorted(map(tuple, hull)) == sorted(map(tuple, expected))
        assert all(inside(hull, p) for p in points)


@pytest.mark.skipif(compiled_core() is None, reason="dbfc_native is not installed")
def test_compiled_geometry_is_the_python_reference_bit_for_bit() -> None:
    """convex_hull, inside and closest_point run compiled where dbfc_native is installed: the
    same corners, answers and points as the Python, on clouds with duplicates and collinear
    points and on points inside, outside and on the edges and corners."""
    rng = np.random.default_rng(7)
    for i in range(400):
        n = int(rng.integers(1, 120))
        points = rng.uniform(-1.0, 1.0, (n, 2))
        if i % 3 == 1:
            points = np.round(points, 1)  # duplicates, collinear runs
        elif i % 3 == 2:
            points = (rng.uniform(-0.2, 0.2, (8, 1, 2)) + rng.uniform(-0.05, 0.05, (1, 16, 2))).reshape(-1, 2)
        hull = convex_hull(points)
        reference = cp._python_convex_hull(points)
        assert hull.tobytes() == reference.tobytes() or hull.size == reference.size == 0
        if len(hull) < 3:
            continue
        probes = [*rng.uniform(-1.3, 1.3, (6, 2)), hull[0], 0.5 * (hull[0] + hull[1]), hull.mean(axis=0)]
        for p in probes:
            assert inside(hull, p) == cp._python_inside(hull, p)
            assert closest_point(hull, p).tobytes() == cp._python_closest_point(hull, p).tobytes()


@pytest.mark.skipif(compiled_core() is None, reason="dbfc_native is not installed")
@pytest.mark.parametrize("robot_name", ["humanoid", "g1"])
def test_compiled_law_on_the_native_model_is_the_python_reference_bit_for_bit(robot_name: str) -> None:
    """On the native model, robot_support_polygon and capture_point_command are one compiled call
    each: the same polygon and command as the Python reference (support_polygon of the frames'
    placements, capture_point_law on it) at random states, one or both soles, with and without a
    margin, the hip strategy on and off."""
    import pinocchio as pin

    from dbfc_gym.model.native import NativeRobotModel

    robot = NativeRobotModel(robot_name)
    feet = list(robot.spec.feet.values())
    frames = [robot.model.getFrameId(f.site) for f in feet]
    gains = CapturePointGains.of(robot.spec)
    rng = np.random.default_rng(3)
    q0, hips = robot.q.copy(), set()
    for k in range(300):
        robot.update(pin.integrate(robot.model, q0, rng.normal(scale=0.15, size=robot.nv)),
                     rng.normal(scale=[0.05, 0.5, 2.0][k % 3], size=robot.nv))  # fmt: skip
        chosen = [[0, 1], [0], [1]][k % 3]
        fr, ft, margin = [frames[i] for i in chosen], [feet[i] for i in chosen], [0.0, 0.01][k % 2]
        target = np.array([*rng.normal(scale=0.05, size=2), robot.com[2] + rng.normal(scale=0.05)])
        polygon = support_polygon([robot.frame_position(f) for f in fr], [robot.frame_rotation(f) for f in fr], ft,
                                  margin, gains.min_share)  # fmt: skip
        assert cp.robot_support_polygon(robot, fr, ft, margin, gains.min_share).tobytes() == polygon.tobytes()
        ground = float(np.mean([robot.frame_position(f)[2] for f in fr]))
        reference = capture_point_law(robot.com, robot.com_velocity, robot.angular_momentum, robot.mass,
                                      robot.gravity_magnitude, polygon, ground, target, gains)  # fmt: skip
        compiled = cp.capture_point_command(robot, fr, ft, target, margin, gains)
        for field in ("com_acceleration", "angular_momentum_rate", "capture_point", "cop", "cmp"):
            assert getattr(compiled, field).tobytes() == getattr(reference, field).tobytes(), field
        assert (compiled.omega, compiled.hip) == (reference.omega, reference.hip)
        hips.add(reference.hip)
    assert hips == {True, False}


def test_posture_reference_halves_the_waist_fold_of_a_torso_push() -> None:
    """A torso push (0.7 x the ankle bound toward 225°, the capture-point controller on the whole
    soles) folds the humanoid's waist: eq (25)'s feedback alone resists it, since eq (20) leaves
    the waist free in the null space of its base and foot rows. The posture reference of eq (20)
    holds the waist with the contact wrenches' own torques: the fold is under 0.65 of the paper's
    (21.7° against 42.1° at 0.85 x, where the paper's eq (20) is 3° from the tilt limit)."""
    angle = math.radians(225.0)
    unit = np.array([math.cos(angle), math.sin(angle), 0.0])
    folds = {}
    for posture in (None, {"weight": 10.0, "kp": 100.0, "kd": 20.0}):
        kwargs = {"random_pushes": False, "max_episode_steps": 10**6, "cop_margin": 0.0, "posture": posture}
        env = gym.make("dbfc_gym/Balance-v0", **kwargs)
        policy = scripted_policy(env, controller="capture_point")
        obs = settle(env, policy, seed=0)
        base, model, data = env.unwrapped, env.unwrapped.model, env.unwrapped.data
        joints = ("waist_yaw", "waist_roll", "waist_pitch")
        if posture is not None:  # by default the joints between the root and the torso
            assert base.dbfc.posture.joints == joints
        waist = [model.jnt_qposadr[model.joint(n).id] for n in joints]
        start = data.qpos[waist].copy()
        base.push(0.7 * capture_point_bound(env, angle) / 0.1 * unit, 0.1)
        fold = 0.0
        for _ in range(push_sweep.RECOVER_STEPS):
            obs, _, terminated, _, _ = env.step(policy.predict(obs)[0])
            fold = max(fold, float(np.linalg.norm(data.qpos[waist] - start)))
            assert not terminated
        folds[posture is not None] = fold
        env.close()
    assert folds[True] < 0.65 * folds[False], folds
