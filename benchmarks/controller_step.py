"""Time one DBFC controller step by stage against a bare mj_step, measured in the same run.

    python benchmarks/controller_step.py [--steps 3000]

The humanoid stands under the paper's balance controller and is pushed (200 N, 0.1 s) once, so the
least-squares fallback is exercised too. Every stage is timed on every step with
time.perf_counter_ns; medians are printed with the ratio controller / mj_step (target <= 2 with
the fast solver). Clarabel's contact QP and the joint QP of eq (18) are then timed on states
recorded during the run (separately, so their cache footprint does not slow the main loop).
"""

from __future__ import annotations

import argparse
import platform
import time

import mujoco
import numpy as np

from dbfc_gym.dbfc.contact_qp import ContactWrenchQP
from dbfc_gym.dbfc.controller import DBFCController
from dbfc_gym.laws.balance import BalanceController
from dbfc_gym.sim.plant import Plant


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--record-every", type=int, default=20, help="record a state every N steps")
    args = parser.parse_args()

    plant = Plant()
    plant.reset()
    dbfc = DBFCController(solver="daqp")
    full = DBFCController(dbfc.robot, method="full_qp", solver="clarabel")
    clarabel_qp = ContactWrenchQP("clarabel", dbfc.contact_qp.weights)
    balance = BalanceController.over_feet(dbfc, plant.data.qpos, plant.data.qvel)
    torso = plant.model.body(plant.spec.push_body).id
    m, d = plant.model, plant.data

    stages = ["model terms", "command (24)", "formulate K,u,B,c", "contact QP daqp", "inverse dynamics (20)",
              "feedback+clip", "mj_step", "contact QP clarabel", "joint QP (18) clarabel"]  # fmt: skip
    times: dict[str, list[int]] = {s: [] for s in stages}
    recorded = []
    clock = time.perf_counter_ns
    for k in range(args.steps):
        t0 = clock()
        dbfc.update(d.qpos, d.qvel)
        t1 = clock()
        command = balance.command()
        t2 = clock()
        problem = dbfc.formulate(command)
        t3 = clock()
        contact = dbfc.contact_qp.solve(problem.K, problem.u, problem.B, problem.c)
        t4 = clock()
        dynamics = dbfc.inverse_dynamics_for(problem, contact)
        t5 = clock()
        out = dbfc.finish(command, problem, contact, dynamics)
        t6 = clock()
        if k % args.record_every == 0:
            recorded.append((d.qpos.copy(), d.qvel.copy(), command, problem))
        d.xfrc_applied[torso, 0] = 200.0 if 1.0 <= d.time < 1.1 else 0.0
        d.ctrl[:] = out.ctrl
        t8 = clock()
        mujoco.mj_step(m, d)
        t9 = clock()
        plant.check_divergence()
        for name, dt in zip(stages, [t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5, t9 - t8], strict=False):
            times[name].append(dt)
    for qpos, qvel, command, problem in recorded:
        t0 = clock()
        clarabel_qp.solve(problem.K, problem.u, problem.B, problem.c)
        t1 = clock()
        full.compute(qpos, qvel, command)
        t2 = clock()
        times["contact QP clarabel"].append(t1 - t0)
        times["joint QP (18) clarabel"].append(t2 - t1)

    med = {name: float(np.median(v)) / 1e3 for name, v in times.items()}
    controller = sum(med[s] for s in stages[:6])
    print(f"dbfc-gym controller step, {args.steps} steps, {platform.processor() or platform.machine()}, "
          f"python {platform.python_version()}, mujoco {mujoco.__version__}")  # fmt: skip
    print(f"{'stage':<26}{'median µs':>10}")
    for name in stages:
        print(f"{name:<26}{med[name]:>10.1f}")
    print(f"{'controller (daqp) total':<26}{controller:>10.1f}")
    print(f"ratio controller / mj_step: {controller / med['mj_step']:.2f}  (target <= 2)")
    with_clarabel = controller - med["contact QP daqp"] + med["contact QP clarabel"]
    print(f"ratio with clarabel contact QP: {with_clarabel / med['mj_step']:.2f}")
    print(f"ratio joint QP (18) / mj_step: {(controller + med['joint QP (18) clarabel']) / med['mj_step']:.2f}")


if __name__ == "__main__":
    main()
