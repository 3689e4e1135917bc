"""Recover-v0: protective steps beyond the ankle strategy, on the walking stack."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import dbfc_gym  # noqa: F401
from agents.push_sweep import survives
from agents.scripted import scripted_policy
from dbfc_gym.spatial import yaw_of, yaw_rotation
from envs.recover import _shrunk

PUSH_START, PUSH_DURATION = 0.5, 0.1


def push_run(env_id: str, impulse: float, robot: str = "humanoid", control_frequency: float = 50.0, **env_kwargs):
    """The scripted policy after a forward (+x) torso push of ``impulse`` [N·s] at 0.5 s, to 3 s:
    (survived, last info, τ per policy step, step phase per policy step)."""
    env = gym.make(
        env_id, robot=robot, random_pushes=False, control_frequency=control_frequency, max_episode_steps=10**6,
        **env_kwargs,
    )  # fmt: skip
    policy = scripted_policy(env)
    obs, info = env.reset(seed=0)
    taus, phases = [], []
    for k in range(round(3.0 * control_frequency)):
        if k == round(PUSH_START * control_frequency):
            env.unwrapped.push(np.array([impulse / PUSH_DURATION, 0.0, 0.0]), PUSH_DURATION)
        obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
        taus.append(env.unwrapped.last_output.tau.copy())
        phases.append(info.get("step_phase"))
        if terminated:
            break
    env.close()
    return not terminated, info, np.array(taus), phases


@pytest.fixture(scope="module")
def recovery():
    """A 35 N·s forward push (above the humanoid's ankle-strategy bound m ω d ≈ 34 N·s) on
    Recover-v0, every physics step recorded."""
    return push_run("dbfc_gym/Recover-v0", 35.0, control_frequency=500.0)


def test_a_push_balance_cannot_survive_is_survived_by_a_step(recovery) -> None:
    survived, _, _, _ = push_run("dbfc_gym/Balance-v0", 35.0)
    assert not survived
    survived, info, _, _ = recovery
    assert survived
    assert info["steps_taken"] >= 1
    assert info["com"][0] > 0.15  # it stepped forward with the push instead of staying over the feet
    # It ends standing: ξ back over the new support, not still running away.
    assert np.linalg.norm(info["capture_point"] - info["com"][:2]) < 0.05


def test_the_swing_foot_lands_within_2_cm_of_its_target(recovery) -> None:
    _, info, _, _ = recovery
    assert info["landing_errors"]
    assert max(info["landing_errors"]) < 0.02


def test_torques_are_continuous_at_lift_off_and_touchdown(recovery) -> None:
    """Lift-off and touchdown happen at about f_min on the foot (the weight transfer before and
    after), so they add no jump of their own: the largest per-physics-step change of τ within one
    step of each event stays within 3x the 95th percentile of the changes during the rest of the
    step (weight transfers and swing; an unramped lift-off of a loaded foot jumps by hundreds of N·m)."""
    _, _, tau, phases = recovery
    events = [
        k
        for k in range(len(phases) - 1)
        if (phases[k], phases[k + 1]) in (("shifting", "swinging"), ("swinging", "settling"))
    ]
    assert len(events) >= 2
    jumps = np.abs(np.diff(tau, axis=0)).max(axis=1)
    near = sorted({j for k in events for j in range(k - 1, k + 2) if 0 <= j < len(jumps)})
    stepping = [k for k in range(len(jumps)) if phases[k] != "standing" and k not in near]
    assert jumps[near].max() <= 3.0 * np.percentile(jumps[stepping], 95)


def test_a_weight_shift_from_the_load_has_no_oscillation(recovery) -> None:
    """``shift_from_load``: the swing foot's F_z bound ramps down from its load at the trigger, so it
    binds at once. The default ramp from f_min + β m g binds only in the shift's last steps and
    forces ~600 N off in a few of them: the foot bounces and the torques swing (on this push the
    largest per-physics-step change of τ during the shift is 151 N·m, 4 N·m from the load)."""

    def largest_shift_change(tau: np.ndarray, phases: list[str]) -> float:
        jumps = np.abs(np.diff(tau, axis=0)).max(axis=1)
        return max(jumps[k] for k in range(len(jumps)) if phases[k] == "shifting")

    _, _, tau, phases = recovery
    survived, info, tau_load, phases_load = push_run(
        "dbfc_gym/Recover-v0", 35.0, control_frequency=500.0, stepping={"shift_from_load": True}
    )
    assert survived and info["steps_taken"] >= 1
    assert largest_shift_change(tau_load, phases_load) < 0.2 * largest_shift_change(tau, phases)


def test_a_shift_from_the_load_refuses_a_request_without_one() -> None:
    from dbfc_gym.errors import InvalidCommandError
    from dbfc_gym.model.robot import RobotModel
    from dbfc_gym.walking.stepping import RecoveryStepper, StepParameters

    robot = RobotModel("humanoid")
    stepper = RecoveryStepper(robot, StepParameters(shift_from_load=True))
    with pytest.raises(InvalidCommandError, match="measured load"):
        stepper.request(0.0, robot, "left", np.array([0.1, 0.2]), 0.2)
    with pytest.raises(InvalidCommandError, match="finite"):
        stepper.request(0.0, robot, "left", np.array([0.1, 0.2]), 0.2, float("nan"))
    assert not stepper.busy
    assert stepper.request(0.0, robot, "left", np.array([0.1, 0.2]), 0.2, 400.0) and stepper.busy


def test_step_fields_are_in_the_action_layout_with_units() -> None:
    env = gym.make("dbfc_gym/Recover-v0", action_mode="dbfc")
    layout = env.unwrapped.action_layout
    expected = {"step_trigger": ("-", 1), "step_target": ("m", 2), "step_duration": ("s", 1)}
    for name, (unit, size) in expected.items():
        field = layout[name]
        assert field.unit == unit
        assert field.slice.stop - field.slice.start == size
        assert np.all(field.scale > 0)
    # A zero dbfc action asks for a positive swing time, and no step.
    assert layout["step_duration"].offset[0] > 0.0
    assert layout["step_trigger"].offset[0] <= 0.0
    env.close()


def test_a_held_step_trigger_leaves_the_action_and_keeps_the_scripted_decision() -> None:
    """``held_fields=("step_trigger",)``: the field leaves the action (the others keep their order)
    and a residual action of zeros on the rest runs the scripted stepper's rollout to the bit,
    the step it takes after a push included; a held field outside the dbfc modes, or one the
    task lacks, is refused."""
    from gymnasium.utils.env_checker import check_env

    from dbfc_gym.errors import ConfigurationError

    kwargs = dict(random_pushes=False, max_episode_steps=10**6)
    full = gym.make("dbfc_gym/Recover-v0", **kwargs)
    held = gym.make("dbfc_gym/Recover-v0", held_fields=("step_trigger",), **kwargs)
    assert "step_trigger" not in held.unwrapped.action_layout
    assert held.action_space.shape[0] == full.action_space.shape[0] - 1
    assert list(held.unwrapped.action_layout) == [n for n in full.unwrapped.action_layout if n != "step_trigger"]
    check_env(held.unwrapped, skip_render_check=True)
    infos = []
    for env in (full, held):
        env.reset(seed=0)
        trace = []
        for k in range(60):
            if k == 10:
                env.unwrapped.push(np.array([400.0, 0.0, 0.0]), 0.1)
            _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
            trace.append(env.unwrapped.data.qpos.copy())
            assert not terminated
        infos.append((np.array(trace), info["steps_taken"]))
        env.close()
    np.testing.assert_array_equal(infos[0][0], infos[1][0])
    assert infos[1][1] >= 1
    with pytest.raises(ConfigurationError, match="dbfc modes"):
        gym.make("dbfc_gym/Recover-v0", action_mode="torque", held_fields=("step_trigger",))
    with pytest.raises(ConfigurationError, match="not command fields"):
        gym.make("dbfc_gym/Balance-v0", held_fields=("step_trigger",))


def test_a_one_hot_step_trigger_starts_a_step_in_dbfc_mode() -> None:
    env = gym.make("dbfc_gym/Recover-v0", action_mode="dbfc", random_pushes=False)
    env.reset(seed=0)
    layout = env.unwrapped.action_layout
    trigger = np.zeros(env.action_space.shape, dtype=np.float32)
    trigger[layout["step_trigger"].slice] = 1.0
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert info["step_phase"] == "standing"  # no step without the trigger
    feet_before = [env.unwrapped.robot.frame_position(f).copy() for f in env.unwrapped.sole_frames]
    _, _, _, _, info = env.step(trigger)
    assert info["step_phase"] in ("shifting", "swinging")
    for _ in range(25):  # 0.5 s, trigger released: the step runs to its touchdown
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert info["steps_taken"] == 1
    feet_after = [env.unwrapped.robot.frame_position(f) for f in env.unwrapped.sole_frames]
    moved = max(np.linalg.norm((a - b)[:2]) for a, b in zip(feet_after, feet_before, strict=True))
    assert moved > 0.02  # a foot was lifted and put down elsewhere (the target is clamped to the reach)
    env.close()


def test_the_g1_steps_out_of_a_push_its_balance_controller_cannot_survive() -> None:
    """The G1 (reach scaled from its COM height and stance): a 14 N·s forward push, above its
    ankle-strategy bound (about 11 N·s)."""
    survived, _, _, _ = push_run("dbfc_gym/Balance-v0", 14.0, robot="g1")
    assert not survived
    survived, info, _, _ = push_run("dbfc_gym/Recover-v0", 14.0, robot="g1")
    assert survived
    assert info["steps_taken"] >= 1


@pytest.mark.parametrize("robot", ["humanoid", "g1"])
def test_standing_without_a_push_takes_no_step(robot: str) -> None:
    """From the reset's joint noise a foot's load can dip below the contact threshold while it rests
    on the ground: it still supports (the G1 used to step in place here, narrowing its stance)."""
    env = gym.make("dbfc_gym/Recover-v0", robot=robot, random_pushes=False)
    policy = scripted_policy(env)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        for _ in range(60):
            obs, _, terminated, _, info = env.step(policy.predict(obs)[0])
            assert not terminated
        assert info["steps_taken"] == 0, seed


def test_a_target_past_the_stance_foot_is_a_crossover_in_front_or_behind_within_the_reach() -> None:
    env = gym.make("dbfc_gym/Recover-v0", random_pushes=False)
    env.reset(seed=0)
    recover = env.unwrapped
    stepper, robot, p = recover.stepper, recover.robot, recover.step_params
    stance = robot.frame_position(recover._sole("left"))[:2]
    heading = yaw_rotation(yaw_of(robot.frame_rotation(recover._sole("left"))))[:2, :2]
    for target, behind in ((stance + np.array([0.0, 0.5]), False), (stance + np.array([-0.4, 0.3]), True)):
        local = heading.T @ (stepper.reachable(robot, "right", target) - stance)  # the right foot, past the left
        assert 0.0 < local[1] <= p.crossover + 1e-12  # across, no further than allowed
        assert abs(local[0]) >= p.cross_offset - 1e-12 and (local[0] < 0.0) == behind
        assert (local[0] / p.max_reach) ** 2 + (local[1] / p.max_width) ** 2 <= 1.0 + 1e-9
    no_cross = gym.make("dbfc_gym/Recover-v0", random_pushes=False, stepping={"crossover": 0.0}).unwrapped
    no_cross.reset(seed=0)
    landing = heading.T @ (no_cross.stepper.reachable(no_cross.robot, "right", stance + np.array([0.0, 0.5])) - stance)
    assert landing[1] == pytest.approx(-no_cross.step_params.min_width)  # stays on its own side


def test_a_sideways_push_one_outward_step_cannot_catch_is_caught_by_a_crossover() -> None:
    """Leftward, 40 N·s (1.3x the ankle bound): the left foot's step is reach-limited and ξ ends past
    it; bringing the right foot alongside cannot move the support past ξ (the robot falls without
    crossovers), crossing it in front of the left foot can."""
    force = np.array([0.0, 40.0 / PUSH_DURATION, 0.0])
    outcomes = {}
    for crossover in (0.0, None):
        stepping = None if crossover is None else {"crossover": crossover}
        env = gym.make("dbfc_gym/Recover-v0", random_pushes=False, max_episode_steps=10**6, stepping=stepping)
        recover = env.unwrapped
        crossed = []
        advance = recover.stepper.advance

        def recording_advance(t, robot, contact=None, recover=recover, crossed=crossed, advance=advance):
            stepper = recover.stepper
            before = stepper.steps_taken
            advance(t, robot, contact)
            if stepper.steps_taken > before:  # a touchdown: is the landed foot past the other one?
                y = {s: robot.frame_position(recover._sole(s))[1] for s in robot.spec.feet}
                crossed.append(y["right"] > y["left"])

        recover.stepper.advance = recording_advance
        outcomes[crossover] = (survives(env, scripted_policy(env), force, PUSH_DURATION, 0), any(crossed))
    assert outcomes[0.0] == (False, False)
    assert outcomes[None] == (True, True)


def test_the_foot_under_the_capture_point_stays_down() -> None:
    """Rightward, 33 N·s (1.0x the ankle bound). Scored by its landing alone, the right foot stepped
    out and then again, leaving the robot on its far left foot while ξ ran away (it fell); scored
    by where ξ goes with the COP on the stance foot, the feet alternate (here: the left crosses in
    front of the right, the right steps out behind) and the robot recovers."""
    env = gym.make("dbfc_gym/Recover-v0", random_pushes=False, max_episode_steps=10**6)
    recover = env.unwrapped
    sides = []
    request = recover.stepper.request

    def recording_request(t, robot, side, target, duration, load):
        accepted = request(t, robot, side, target, duration, load)
        if accepted:
            sides.append(side)
        return accepted

    recover.stepper.request = recording_request
    assert survives(env, scripted_policy(env), np.array([0.0, -330.0, 0.0]), PUSH_DURATION, 0)
    assert len(sides) >= 2 and sides[0] != sides[1]


def test_shrunk_polygon_is_numpys_to_the_bit() -> None:
    """The trigger's shrunk polygon runs on floats every physics step: the corners numpy's mean and
    row norms give, bit for bit (the trigger's decisions must not move)."""
    rng = np.random.default_rng(0)
    for _ in range(500):
        polygon, margin = rng.uniform(-0.5, 0.5, (int(rng.integers(3, 12)), 2)), float(rng.uniform(0.0, 0.05))
        centre = polygon.mean(axis=0)
        radius = float(np.min(np.linalg.norm(polygon - centre, axis=1)))
        expected = centre + (polygon - centre) * max(0.0, 1.0 - margin / radius)
        assert _shrunk(polygon, margin).tobytes() == expected.tobytes()
