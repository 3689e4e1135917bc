"""Scripted standing-balance demo: the paper's balance controller recovers from a push (Fig. 3).

    MUJOCO_GL=egl python -m dbfc_gym.demo [--push 200] [--duration 0.1] [--seconds 5] [--video PATH]

Prints what happened (COM excursion, desired vs measured contact forces, QP paths, torque
clipping, controller timing) and writes an MP4 of the rollout.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

import numpy as np

from dbfc_gym.dbfc.controller import DBFCController
from dbfc_gym.errors import SimulationDivergedError
from dbfc_gym.laws.balance import BalanceController
from dbfc_gym.sim.plant import Plant


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--push", type=float, default=200.0, help="push force from behind on the torso [N]")
    parser.add_argument("--duration", type=float, default=0.1, help="push duration [s]")
    parser.add_argument("--push-time", type=float, default=1.0, help="push start [s]")
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated time [s]")
    parser.add_argument("--solver", default="daqp", choices=["daqp", "clarabel"])
    parser.add_argument("--video", type=Path, default=Path("outputs/balance_demo.mp4"))
    parser.add_argument("--no-video", action="store_true")
    parser.add_argument("--fps", type=int, default=30)
    args = parser.parse_args(argv)

    plant = Plant()
    plant.reset()
    dbfc = DBFCController(solver=args.solver)
    balance = BalanceController.over_feet(dbfc, plant.data.qpos, plant.data.qvel)
    robot = dbfc.robot
    torso = plant.model.body(plant.spec.push_body).id
    dt = plant.model.opt.timestep
    steps = round(args.seconds / dt)
    frame_every = max(1, round(1.0 / (args.fps * dt)))

    renderer = None
    frames = []
    if not args.no_video:
        import mujoco

        renderer = mujoco.Renderer(plant.model, 480, 640)
        camera = mujoco.MjvCamera()
        camera.lookat[:] = [0.0, 0.0, 0.8]
        camera.distance, camera.azimuth, camera.elevation = 3.2, 120.0, -12.0

    paths: Counter[str] = Counter()
    max_excursion = 0.0
    clipped_steps = 0
    fz_error = []
    controller_time = 0.0
    fell = diverged = False
    for k in range(steps):
        t0 = time.perf_counter()
        out = balance.step(plant.data.qpos, plant.data.qvel)
        controller_time += time.perf_counter() - t0
        t = plant.data.time
        pushing = args.push_time <= t < args.push_time + args.duration
        plant.data.xfrc_applied[torso, 0:3] = (args.push, 0.0, 0.0) if pushing else (0.0, 0.0, 0.0)
        try:
            plant.step(out.ctrl)
        except SimulationDivergedError as err:
            print(f"simulation diverged: {err}")
            diverged = True
            break
        paths[out.contact.path.value] += 1
        clipped_steps += out.n_clipped > 0
        max_excursion = max(max_excursion, float(np.linalg.norm(robot.com[:2] - balance.com_target[:2])))
        if t > args.push_time + 1.5:
            measured = plant.foot_wrenches()
            fz_error.append(np.abs(measured[:, 2] - out.contact.wrenches[:, 2]) / out.contact.wrenches[:, 2])
        if renderer is not None and k % frame_every == 0:
            renderer.update_scene(plant.data, camera)
            frames.append(renderer.render())
        if plant.has_fallen():
            fell = True
            break

    robot.update_from_mujoco(plant.data.qpos, plant.data.qvel)
    impulse = args.push * args.duration
    print(f"dbfc-gym standing balance: {robot.mass:.1f} kg humanoid, {args.push:.0f} N x {args.duration} s push")
    print(f"  push impulse {impulse:.1f} N·s from behind at t = {args.push_time} s")
    print(f"  outcome: {'FELL' if fell else 'DIVERGED' if diverged else 'stood'} after {plant.data.time:.2f} s")
    print(
        f"  max COM excursion {100 * max_excursion:.1f} cm; final COM error "
        f"{1000 * np.linalg.norm(robot.com - balance.com_target):.2f} mm"
    )
    if fz_error:
        print(f"  steady state: measured vs desired foot F_z within {100 * np.max(fz_error):.2f} %")
    print(f"  contact QP paths: {dict(paths)}; steps with torque clipping: {clipped_steps}")
    print(f"  controller {1e6 * controller_time / max(1, sum(paths.values())):.0f} µs per 2 ms physics step")
    if frames:
        import imageio.v2 as imageio

        args.video.parent.mkdir(parents=True, exist_ok=True)
        imageio.mimwrite(args.video, frames, fps=args.fps, macro_block_size=1)
        print(f"  video: {args.video} ({len(frames)} frames)")
    return 1 if (fell or diverged) else 0


if __name__ == "__main__":
    raise SystemExit(main())
