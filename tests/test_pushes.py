"""Pushes. The schedule against a direct evaluation: at every physics step ``xfrc_applied`` and the
reported total are exactly what the active pushes add up to (the schedule only does work when a
push starts or ends or a random push is due, so this checks its bookkeeping of those events);
the arrow that draws a push in rendered frames."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from dbfc_gym.sim.pushes import PushSchedule, RandomPushes

XML = """<mujoco><option timestep="0.002"/><worldbody>
<body name="a"><freejoint/><geom size="0.1"/></body>
<body name="b" pos="1 0 0"><freejoint/><geom size="0.1"/></body>
</worldbody></mujoco>"""


@pytest.mark.parametrize("seed", range(5))
def test_applied_forces_are_the_active_pushes_at_every_physics_step(seed: int) -> None:
    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    a, b = model.body("a").id, model.body("b").id
    rng = np.random.default_rng(seed)
    # Random pushes on b (0.03 s, never overlapping), overlapping scheduled ones on a.
    schedule = PushSchedule(model, RandomPushes((10.0, 50.0), 0.03, (0.05, 0.1), "b"))
    schedule.reset(0.0, np.random.default_rng(seed))
    data.xfrc_applied[:] = 7.0  # whatever a previous episode left is cleared
    scheduled = []
    for _ in range(6):
        force, start, duration = rng.normal(size=3), rng.uniform(0.0, 0.4), rng.uniform(0.004, 0.1)
        schedule.add(force, start, duration, "a")
        scheduled.append((force, start, start + duration))
    on_b = []
    for step in range(300):
        if step == 230:  # a push added mid-way, starting now (as env.push does)
            schedule.add(np.array([3.0, 0.0, 0.0]), data.time, 0.05, "a")
            scheduled.append((np.array([3.0, 0.0, 0.0]), data.time, data.time + 0.05))
        total = schedule.apply(data)
        expected_a = sum((f for f, start, end in scheduled if start <= data.time < end), np.zeros(3))
        np.testing.assert_array_equal(data.xfrc_applied[a], [*expected_a, 0, 0, 0])
        np.testing.assert_array_equal(data.xfrc_applied[0], 0.0)
        np.testing.assert_array_equal(data.xfrc_applied[b, 3:], 0.0)
        np.testing.assert_allclose(total, data.xfrc_applied[:, 0:3].sum(axis=0), atol=1e-12)
        on_b.append(data.xfrc_applied[b, 0:3].copy())
        mujoco.mj_step(model, data)
    # Each random push: horizontal, 10-50 N, constant for 0.03 s (15 physics steps), then nothing.
    runs, current = [], None
    for force in on_b:
        if current is not None and np.array_equal(force, current[0]):
            current[1] += 1
            continue
        if current is not None and np.any(current[0]):
            runs.append(current)
        current = [force, 1]
    assert len(runs) >= 5
    for force, steps in runs:
        assert force[2] == 0.0 and 10.0 <= np.linalg.norm(force) <= 50.0
        assert steps in (15, 16)  # 0.03 s / 2 ms, up to the rounding of the end time


def test_a_push_is_drawn_as_an_arrow_ending_at_the_body_it_hits() -> None:
    from envs.rendering import ARROW_LENGTH, add_push_arrows

    model = mujoco.MjModel.from_xml_string(XML)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    scene = mujoco.MjvScene(model, maxgeom=50)
    mujoco.mjv_updateScene(model, data, mujoco.MjvOption(), None, mujoco.MjvCamera(), mujoco.mjtCatBit.mjCAT_ALL, scene)
    before = scene.ngeom
    assert add_push_arrows(scene, model, data) == 0 and scene.ngeom == before
    b = model.body("b").id
    data.xfrc_applied[b, 0:3] = [0.0, 100.0, 0.0]
    assert add_push_arrows(scene, model, data) == 1 and scene.ngeom == before + 1
    arrow = scene.geoms[before]
    assert arrow.type == mujoco.mjtGeom.mjGEOM_ARROW
    # The connector starts at the tail, ARROW_LENGTH per newton back along the force, and its
    # z axis points along the force.
    np.testing.assert_allclose(arrow.pos, data.xipos[b] - [0.0, 100.0 * ARROW_LENGTH, 0.0], atol=1e-6)
    np.testing.assert_allclose(arrow.mat.reshape(3, 3)[:, 2], [0.0, 1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(arrow.size[2], 100.0 * ARROW_LENGTH, rtol=1e-5)


@pytest.mark.parametrize("seed", range(3))
def test_steady_steps_batch_the_physics_exactly_between_push_events(seed: int) -> None:
    """Physics run in batches of ``steady_steps`` (as a torque-mode env step does) is bit-identical
    to applying the schedule before every physics step, and each batch stops at a push event."""
    model = mujoco.MjModel.from_xml_string(XML)
    runs = []
    for batched in (False, True):
        data = mujoco.MjData(model)
        schedule = PushSchedule(model, RandomPushes((10.0, 50.0), 0.013, (0.02, 0.05), "b"))
        schedule.reset(0.0, np.random.default_rng(seed))
        schedule.add(np.array([5.0, 1.0, 0.0]), 0.0071, 0.0333, "a")
        forces, batches, step = [], [], 0
        while step < 400:
            schedule.apply(data)
            n = schedule.steady_steps(data.time, model.opt.timestep, min(10, 400 - step)) if batched else 1
            forces += [data.xfrc_applied.copy()] * n
            batches.append(n)
            mujoco.mj_step(model, data, nstep=n)
            step += n
        runs.append((np.array(forces), data.qpos.copy(), data.time, batches))
    (f_one, q_one, t_one, _), (f_batch, q_batch, t_batch, batches) = runs
    np.testing.assert_array_equal(f_batch, f_one)
    np.testing.assert_array_equal(q_batch, q_one)
    assert t_batch == t_one
    assert max(batches) == 10 and len(batches) < 150  # it did batch, and split at the ~30 events
    changes = np.flatnonzero(np.any(np.diff(f_one, axis=0) != 0, axis=(1, 2))) + 1
    starts = set(np.cumsum([0, *batches[:-1]]))
    assert set(changes) <= starts  # every change of the applied force starts a batch
