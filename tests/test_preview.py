"""Kajita's ZMP preview controller (dbfc_gym.walking.preview): gains, tracking of a footstep ZMP reference,
equivalence with the incremental (Katayama) optimal law, origin invariance, restarts."""

from __future__ import annotations

import numpy as np
import pytest

from dbfc_gym.errors import ConfigurationError, InvalidCommandError
from dbfc_gym.model.native import compiled_core
from dbfc_gym.walking.footsteps import Footstep, FootstepPlanner
from dbfc_gym.walking.preview import PreviewController
from dbfc_gym.walking.preview_track import PreviewTrack

Z_C = 0.92  # the bundled humanoid's standing COM height [m]
VX = 0.3


@pytest.fixture(scope="module")
def plan():
    """8 steps at 0.3 m/s from standing, starting 1 s in (the preview needs lead time), then stop."""
    planner = FootstepPlanner(step_duration=0.6, double_support_duration=0.1, step_width=0.18, n_steps=8)
    left, right = Footstep(0.03, 0.09, 0.0, "left"), Footstep(0.03, -0.09, 0.0, "right")
    return planner.plan(left, right, "right", vx=VX, start_time=1.0, zmp_start=[0.03, 0.0], stop=True)


@pytest.fixture(scope="module", params=[0.01, 0.002], ids=["dt=0.01", "dt=0.002"])
def controller(request) -> PreviewController:
    return PreviewController(Z_C, dt=request.param)


def _walk(controller: PreviewController, plan, duration: float = 8.5):
    dt = controller.dt
    ref = plan.zmp_reference(0.0, round(duration / dt), dt)
    controller.reset([0.03, 0.0])
    return controller.rollout(ref)


def test_gains_solve_riccati_and_decay(controller: PreviewController) -> None:
    pc = controller
    assert pc.n_preview == round(1.6 / pc.dt)
    # P solves the DARE of the augmented system.
    At = np.zeros((4, 4))
    At[0, 0], At[0, 1:], At[1:, 1:] = 1.0, pc.C @ pc.A, pc.A
    Bt = np.concatenate([[pc.C @ pc.B], pc.B])[:, None]
    P = pc.riccati
    S = pc.r + (Bt.T @ P @ Bt).item()
    Q = np.diag([pc.q_e, 0.0, 0.0, 0.0])
    residual = At.T @ P @ At - P - (At.T @ P @ Bt) @ (Bt.T @ P @ At) / S + Q
    assert np.abs(residual).max() < 1e-8 * np.abs(P).max()
    # The closed loop of the augmented system is stable.
    K = np.concatenate([[pc.gain_integral], pc.gain_state])
    assert np.abs(np.linalg.eigvals(At - Bt @ K[None])).max() < 1.0

    gp = pc.gain_preview
    assert gp[0] == pytest.approx(-pc.gain_integral)
    peak = int(np.argmax(np.abs(gp)))
    assert peak * pc.dt < 0.1  # the nearest future matters most
    # Monotone decay after the peak, to < 1 % of the peak by the end of the 1.6 s horizon.
    assert np.all(np.diff(np.abs(gp[peak:])) <= 0.0)
    assert abs(gp[-1]) < 0.01 * abs(gp[peak])
    # A longer horizon has the same leading gains, and its preview gains sum to -G_x[0] (the
    # steady state of a held reference needs no integrator).
    longer = PreviewController(Z_C, dt=pc.dt, horizon=4.0)
    assert np.allclose(longer.gain_preview[: pc.n_preview], gp, rtol=1e-6)
    assert abs(longer.gain_state[0] + longer.gain_preview.sum()) < 1e-3 * abs(pc.gain_state[0])


def test_zmp_tracks_footstep_reference(controller: PreviewController, plan) -> None:
    tr = _walk(controller, plan)
    err = np.abs(tr.zmp - tr.zmp_reference).max(axis=1)
    single = np.array([not plan.support_phase(t).double_support for t in tr.time])
    # Measured max: 6.3 mm (dt 0.01) / 5.8 mm (dt 0.002); in single support 6.3 / 3.4 mm.
    assert err.max() < 0.01
    assert err[single].max() < 0.008
    # Smooth COM: bounded jerk and acceleration (measured 17.9 m/s³, 0.94 m/s²).
    assert np.abs(tr.jerk).max() < 30.0
    assert np.abs(tr.acceleration).max() < 1.2
    # It comes to rest over the feet's final midpoint.
    final = 0.5 * (plan.steps[-1].position + plan.steps[-2].position)
    assert np.allclose(tr.position[-1], final, atol=1e-3)
    assert np.abs(tr.velocity[-1]).max() < 1e-3


def test_com_follows_the_feet(controller: PreviewController, plan) -> None:
    tr = _walk(controller, plan)
    # Lateral sway stays well inside the feet (±0.09 m) and is centred on the walking line.
    assert np.abs(tr.position[:, 1]).max() < 0.05
    walking = (tr.time > 2.0) & (tr.time < 5.0)
    assert abs(tr.position[walking, 1].mean()) < 0.01
    # Forward speed averages vx = step length / T over whole steps.
    t0, t1 = 2.0, 2.0 + 4 * plan.step_duration
    k0, k1 = round(t0 / controller.dt), round(t1 / controller.dt)
    assert (tr.position[k1, 0] - tr.position[k0, 0]) / (t1 - t0) == pytest.approx(VX, rel=0.02)
    # At every touchdown the COM lies between the old and the new support, forward.
    supports = plan.supports()
    for i, step in enumerate(plan.steps[:-1]):
        x = tr.position[round(step.time / controller.dt), 0]
        assert supports[i].x < x < step.x


def test_matches_kajitas_summed_law_from_the_origin(controller: PreviewController, plan) -> None:
    """The incremental law == Kajita 2003 eq (14), u_k = -G_i Σe - G_x X_k - Σ_j G_p(j) p_ref(k+j),
    implemented independently here, for a start at rest at the origin (with the reference constant
    over the first horizon, the history that eq (14)'s zero integrator assumes)."""
    pc = controller
    dt, N = pc.dt, pc.n_preview
    ref = plan.zmp_reference(-1.0, round(4.0 / dt), dt) - [0.03, 0.0]  # 2 s of standing first
    padded = np.concatenate([ref, np.repeat(ref[-1:], N + 1, axis=0)])
    X = np.zeros((3, 2))
    error_sum = np.zeros(2)
    positions = []
    for k in range(len(ref)):
        positions.append(X[0].copy())
        error_sum += pc.C @ X - ref[k]
        u = -pc.gain_integral * error_sum - pc.gain_state @ X - pc.gain_preview @ padded[k + 1 : k + N + 1]
        X = pc.A @ X + np.outer(pc.B, u)
    pc.reset([0.0, 0.0])
    tr = pc.rollout(ref)
    assert np.abs(tr.position - np.array(positions)).max() < 1e-9
    assert np.abs(tr.position).max() > 0.3  # it did walk


def test_invariant_to_the_origin(controller: PreviewController, plan) -> None:
    tr = _walk(controller, plan, duration=4.0)
    shift = np.array([5.0, -3.0])
    controller.reset([0.03 + shift[0], shift[1]])
    shifted = controller.rollout(tr.zmp_reference + shift)
    assert np.abs(shifted.position - (tr.position + shift)).max() < 1e-9
    # Standing still far from the origin: nothing moves.
    controller.reset(shift)
    still = controller.rollout(np.tile(shift, (200, 1)))
    assert np.abs(still.position - shift).max() < 1e-12
    assert np.abs(still.jerk).max() < 1e-9


def test_step_matches_rollout_and_pads_the_reference(controller: PreviewController, plan) -> None:
    dt = controller.dt
    ref = plan.zmp_reference(0.0, round(2.5 / dt), dt)
    controller.reset([0.03, 0.0])
    tr = controller.rollout(ref)
    controller.reset([0.03, 0.0])
    stepped = [controller.step(ref[k:]) for k in range(len(ref) - 1)]
    assert np.abs(np.array([s.position for s in stepped]) - tr.position[1:]).max() < 1e-12
    assert np.abs(np.array([s.zmp for s in stepped]) - tr.zmp[1:]).max() < 1e-12
    assert np.allclose(controller.state.position, tr.position[-1])
    after = controller.step(ref[-1:])
    # rollout(advance=True) leaves the controller where K steps would.
    controller.reset([0.03, 0.0])
    controller.rollout(ref, advance=True)
    assert np.allclose(controller.state.position, after.position, rtol=0.0, atol=1e-12)
    assert np.allclose(controller.jerk, after.jerk, rtol=0.0, atol=1e-9)
    # A short reference is held at its last row: same as passing the held rows explicitly.
    a = PreviewController(Z_C, dt=dt)
    b = PreviewController(Z_C, dt=dt)
    short = np.array([[0.0, 0.0], [0.05, 0.02]])
    held = np.concatenate([short, np.repeat(short[-1:], a.n_preview + 5, axis=0)])
    sa, sb = a.step(short), b.step(held)
    assert np.allclose(sa.jerk, sb.jerk) and np.allclose(sa.position, sb.position)


def test_restart_from_a_measured_state(plan) -> None:
    pc = PreviewController(Z_C, dt=0.01)
    ref = plan.zmp_reference(0.0, 850, 0.01)
    pc.reset([0.03, 0.0])
    nominal = pc.rollout(ref)
    k = 250  # mid-walk
    # Restarting on the nominal state (and its last jerk) continues the nominal exactly.
    pc.reset(nominal.position[k], nominal.velocity[k], nominal.acceleration[k], nominal.jerk[k - 1])
    assert np.abs(pc.rollout(ref[k:]).position - nominal.position[k:]).max() < 1e-12
    # A push (+0.1 m/s on both axes): the ZMP deviates, then returns to tracking, and the COM
    # ends where the nominal does.
    pc.reset(nominal.position[k], nominal.velocity[k] + [0.1, 0.1], nominal.acceleration[k])
    pushed = pc.rollout(ref[k:])
    err = np.abs(pushed.zmp - ref[k:]).max(axis=1)
    assert err[:20].max() > 0.03
    assert err[100:].max() < 0.01  # measured 8.6 mm (59 mm just after the push)
    assert np.allclose(pushed.position[-1], nominal.position[-1], atol=1e-6)
    assert np.allclose(pc.capture_point(), pc.state.position + pc.state.velocity / pc.omega)


def test_fine_sample_time_gives_a_stable_long_preview() -> None:
    """At the physics rate (2 ms) the 1.6 s horizon is 800 samples; the gains stay well posed."""
    pc = PreviewController(Z_C, dt=0.002)
    assert pc.n_preview == 800
    gp = pc.gain_preview
    assert np.all(np.isfinite(gp)) and abs(gp[-1]) < 0.01 * np.abs(gp).max()


def test_rejects_bad_configuration_and_input() -> None:
    for kwargs in ({"com_height": 0.0}, {"com_height": 0.9, "dt": -0.01}, {"com_height": 0.9, "r": 0.0}):
        with pytest.raises(ConfigurationError):
            PreviewController(**kwargs)
    with pytest.raises(ConfigurationError):
        PreviewController(0.9, dt=0.01, horizon=0.001)
    pc = PreviewController(0.9)
    with pytest.raises(InvalidCommandError):
        pc.step(np.zeros((10, 3)))
    with pytest.raises(InvalidCommandError):
        pc.step(np.full((10, 2), np.nan))
    with pytest.raises(InvalidCommandError):
        pc.rollout(np.zeros((0, 2)))
    with pytest.raises(InvalidCommandError):
        pc.reset([np.inf, 0.0])
    assert issubclass(ConfigurationError, ValueError) and issubclass(InvalidCommandError, ValueError)


@pytest.mark.skipif(compiled_core() is None, reason="dbfc_native is not installed")
def test_compiled_step_and_sample_are_the_python_reference(plan) -> None:
    """The walker's compiled preview: ``step_along`` (the reference interpolated from the plan's
    breakpoints in C++, as np.interp does) against :meth:`step` on ``zmp_reference``, sample by
    sample through a whole walk, started before the plan and run past its end (the reference held
    at both ends); PreviewTrack.sample against its numpy reference _at, and evaluate (one time, in
    floats) against sample."""
    compiled, python = PreviewController(Z_C), PreviewController(Z_C)
    for pc in (compiled, python):
        pc.reset([0.03, 0.01], [0.1, -0.05], [0.2, 0.0], [1.0, -2.0])
    for k in range(1100):
        t = -1.0 + 0.01 * k
        u = compiled.step_along(plan, t)
        expected = python.step(plan.zmp_reference(t, python.n_preview + 1, python.dt))
        np.testing.assert_allclose(u, expected.jerk, rtol=0, atol=1e-9)  # [m/s³], sums of ~1e3 terms
        np.testing.assert_allclose(compiled.state.position, expected.position, rtol=0, atol=1e-12)
    track, rng = PreviewTrack(PreviewController(Z_C)), np.random.default_rng(3)
    track.reset(0.9, plan, [0.03, 0.0], [0.0, 0.0])
    for k in range(100):
        t = 0.9 + 0.01 * k
        track.advance(t, plan)
        times = t + rng.uniform(-0.002, 0.012, 7)
        tau = np.minimum(np.maximum(times - track._t, 0.0), track.dt)[:, None]
        sampled = track.sample(times)
        for got, want in zip(sampled, track._at(tau), strict=True):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
        # One time in floats (the walker's C(t)): the compiled sample's numbers exactly.
        assert [track.evaluate(float(s)) for s in times] == [tuple(r) for r in np.hstack(sampled).tolist()]


@pytest.mark.skipif(compiled_core() is None, reason="dbfc_native is not installed")
def test_compiled_advance_is_the_samples_one_by_one(plan) -> None:
    """PreviewTrack.advance over several samples in one compiled call (written into the track's
    arrays in place): the state of the samples started one by one through ``_start`` (the compiled
    step) exactly, and of the python track to round-off, at irregular advance times (0 to 4
    samples at once, times off the sample grid); a call with no sample due changes nothing."""
    tracks = [PreviewTrack(PreviewController(Z_C)) for _ in range(3)]
    tracks[2].controller._kernel = None  # the python reference
    for track in tracks:
        track.reset(0.9, plan, [0.03, 0.0], [0.05, -0.02])
    rng = np.random.default_rng(7)
    t, batches = 0.9, 0
    while t < 9.5:
        t += rng.choice([0.0, 0.004, 0.01, 0.02, 0.035])
        due = tracks[0].sample_due(t)
        batches += due and t - tracks[0]._t >= 0.02
        tracks[0].advance(t, plan)
        while tracks[1].sample_due(t):
            tracks[1]._start(tracks[1]._t + tracks[1].dt, plan)
        tracks[2].advance(t, plan)
        batched, single, python = tracks
        assert batched._t == single._t == python._t
        for name in ("_X", "_u"):
            np.testing.assert_array_equal(getattr(batched, name), getattr(single, name))
            np.testing.assert_allclose(getattr(batched, name), getattr(python, name), rtol=0, atol=1e-9)
        for name in ("_X", "_X_prev", "_jerk"):
            np.testing.assert_array_equal(getattr(batched.controller, name), getattr(single.controller, name))
    assert batches > 50
    kernel, c = tracks[0].controller._kernel, tracks[0].controller
    times, points = plan.zmp_breakpoints()
    with pytest.raises(ValueError, match="no preview sample is due"):
        kernel.advance(
            points, times, tracks[0]._t, 1e-9, tracks[0]._t, c.dt, tracks[0]._X, tracks[0]._u, c._X, c._X_prev, c._jerk
        )
    with pytest.raises(TypeError):  # a read-only (or converted) state array would lose the result
        frozen = c._X.copy()
        frozen.flags.writeable = False
        kernel.advance(
            points, times, 20.0, 1e-9, tracks[0]._t, c.dt, tracks[0]._X, tracks[0]._u, frozen, c._X_prev, c._jerk
        )
