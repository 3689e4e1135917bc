"""Time one DBFC controller step on both backends, by stage, against a bare mj_step, in one run.

    python benchmarks/controller_step.py [--steps 2000] [--robots humanoid g1]

Per robot and backend, the plant stands under the paper's balance controller (that backend's
torques), pushed once (0.27 m g for 0.1 s at t = 1 s: the contact QP then takes its least-squares
path for a while). On every state the backend computes two scenarios:

- ``standing``: that balance command on two feet;
- ``single support``: the left foot only, the right one swinging (eq 35: P̈_des) and a hand task
  (a VMC force on a hand, eq 21-23), the COM and L laws as standing.

Every stage is timed on every step with time.perf_counter_ns; medians are printed with the ratios
to mj_step measured in the same loop. Then, on states recorded along the way, the python contact
QP with clarabel and the joint QP of eq (18) (python daqp and clarabel, native eiquadprog), each in
its own pass over those states; these ratios use the python pass's mj_step. Last, mj_step1 (the
part of a physics step that ``overlap_physics`` runs beside the DBFC step) on those states, as a
share of the native pass's mj_step.
"""

from __future__ import annotations

import argparse
import platform
import time
from collections.abc import Callable

import mujoco
import numpy as np

from dbfc_gym import Command, DBFCController, Plant, TaskWrench
from dbfc_gym.dbfc.contact_qp import ContactWrenchQP
from dbfc_gym.laws.balance import BalanceController
from dbfc_gym.model.native import native_available, robot_model

PYTHON_STAGES = ("model terms", "command", "formulate K,u,B,c", "contact QP (daqp)", "inverse dynamics (20)",
                 "feedback + clip")  # fmt: skip
"""The python backend's stages; "command" is the balance law generating the command (not part of the
DBFC layer's total)."""


def _scenarios(balance: BalanceController, robot) -> dict[str, Callable[[], Command]]:
    """The command of each scenario at the state of the last update."""
    hand = TaskWrench(robot.spec.hands[0], force=[0.0, 0.0, 10.0])
    swing = {"right": np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])}

    def single_support() -> Command:
        base = balance.command()
        return Command(base.com_acceleration, base.angular_momentum_rate, tasks=(hand,), contacts=("left",),
                       swing_accelerations=swing)  # fmt: skip

    return {"standing": balance.command, "single support": single_support}


def run(robot_name: str, steps: int) -> dict[str, dict[str, float]]:
    """Median µs of every stage and of mj_step, per scenario and backend, for one robot.

    Each backend gets its own closed-loop pass (the plant driven by its standing torques, the same
    start and push): interleaving the two backends' work between two mj_steps would evict each
    other's caches and slow all three about 2x."""
    times: dict[str, dict[str, list[int]]] = {"standing": {}, "single support": {}}
    recorded: list = []
    for backend in ("python", "native") if native_available() else ("python",):
        _closed_loop(robot_name, backend, steps, times, recorded)
    py = DBFCController(robot_model(robot_name, "python"), backend="python")

    def add(stage: str, dt: int) -> None:
        times["standing"].setdefault(stage, []).append(dt)

    _time_alternatives(py, recorded, add)
    _time_first_half(Plant(robot_name), recorded, add)
    return {name: {stage: float(np.median(v)) / 1e3 for stage, v in t.items()} for name, t in times.items()}


def _closed_loop(robot_name: str, backend: str, steps: int, times: dict, recorded: list) -> None:
    """One pass: per physics step, both scenarios on ``backend`` (timed by stage), then mj_step."""
    plant = Plant(robot_name)
    plant.reset()
    controller = DBFCController(robot_model(robot_name, backend), backend=backend)
    balance = BalanceController.over_feet(controller, plant.data.qpos, plant.data.qvel)
    scenarios = _scenarios(balance, controller.robot)
    m, d = plant.model, plant.data
    push_body = m.body(plant.spec.push_body).id
    push = 0.27 * controller.robot.weight
    clock = time.perf_counter_ns
    for k in range(steps):
        t0 = clock()
        controller.update(d.qpos, d.qvel)
        update = clock() - t0
        for name, command_of in scenarios.items():
            add = times[name].setdefault
            if backend == "native":
                add("native update", []).append(update)
                command = command_of()
                t0 = clock()
                out = controller.solve(command)
                add("native solve", []).append(clock() - t0)
            else:
                t1 = clock()
                command = command_of()
                t2 = clock()
                problem = controller.formulate(command)
                t3 = clock()
                contact = controller.contact_qp.solve(problem.K, problem.u, problem.B, problem.c)
                t4 = clock()
                dynamics = controller.inverse_dynamics_for(problem, contact)
                t5 = clock()
                out = controller.finish(command, problem, contact, dynamics)
                t6 = clock()
                for stage, dt in zip(PYTHON_STAGES, (update, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5), strict=True):
                    add(stage, []).append(dt)
                if name == "standing" and k % 20 == 0:
                    recorded.append((d.qpos.copy(), d.qvel.copy(), command, problem))
            if name == "standing":
                drive = out
        d.xfrc_applied[push_body, 0] = push if 1.0 <= d.time < 1.1 else 0.0
        d.ctrl[:] = drive.ctrl
        t0 = clock()
        mujoco.mj_step(m, d)
        dt = clock() - t0
        for name in scenarios:
            times[name].setdefault(f"mj_step ({backend} pass)", []).append(dt)
        plant.check_divergence()


def _time_alternatives(py: DBFCController, recorded: list, add: Callable[[str, int], None]) -> None:
    """The clarabel contact QP and the joint QP of eq (18), on recorded states."""
    clarabel_qp = ContactWrenchQP("clarabel", py.contact_qp.weights)
    robot = py.robot
    full = {
        "joint QP (18), python daqp": DBFCController(robot, method="full_qp", backend="python"),
        "joint QP (18), python clarabel": DBFCController(robot, method="full_qp", solver="clarabel"),
    }
    if native_available():
        native_robot = robot_model(robot.spec, "native")
        full["joint QP (18), native"] = DBFCController(native_robot, method="full_qp", backend="native")
    clock = time.perf_counter_ns
    # Each alternative in its own pass over the states, as its own control loop would run it:
    # interleaved per state, the solvers evict each other's caches (the native joint QP 1.5-2.5x
    # slower, an alternation of daqp, clarabel and eiquadprog no controller does).
    for *_, problem in recorded:
        t0 = clock()
        clarabel_qp.solve(problem.K, problem.u, problem.B, problem.c)
        add("contact QP (clarabel)", clock() - t0)
    for name, controller in full.items():
        for qpos, qvel, command, _ in recorded:
            controller.update(qpos, qvel)
            t0 = clock()
            controller.solve(command)
            add(name, clock() - t0)


def _time_first_half(plant: Plant, recorded: list, add: Callable[[str, int], None]) -> None:
    """mj_step1 (positions, collision, M, velocities; no ctrl) on the recorded states: the part of a
    physics step that ``overlap_physics`` runs beside the DBFC step (mj_step2 is left out: its
    solver would start from another state's warm start here)."""
    m, d = plant.model, plant.data
    clock = time.perf_counter_ns
    for qpos, qvel, *_ in recorded:
        d.qpos[:], d.qvel[:] = qpos, qvel
        t0 = clock()
        mujoco.mj_step1(m, d)
        add("mj_step1", clock() - t0)


def report(robot: str, scenario: str, med: dict[str, float]) -> None:
    mj = med["mj_step (python pass)"]
    python = sum(med[s] for s in PYTHON_STAGES if s != "command")  # the law is the policy's, not the layer's
    print(f"\n{robot}, {scenario}: median µs (ratio to mj_step in the same loop)")
    for name in PYTHON_STAGES:
        print(f"  python {name:<26}{med[name]:>9.1f}")
    print(f"  {'python controller total':<33}{python:>9.1f}   x{python / mj:.2f}   (update + solve, no command)")
    if "native solve" in med:
        mj_native = med["mj_step (native pass)"]
        native = med["native update"] + med["native solve"]
        print(f"  {'native update (model terms)':<33}{med['native update']:>9.1f}")
        print(f"  {'native solve (QP, (20), (25))':<33}{med['native solve']:>9.1f}")
        ratio = f"x{native / mj_native:.2f}   (python / native {python / native:.1f})"
        print(f"  {'native controller total':<33}{native:>9.1f}   {ratio}")
    print(f"  {'mj_step (python pass)':<33}{mj:>9.1f}")
    if "mj_step (native pass)" in med:
        print(f"  {'mj_step (native pass)':<33}{med['mj_step (native pass)']:>9.1f}")
    if "mj_step1" in med:
        share = med["mj_step1"] / med.get("mj_step (native pass)", mj)
        print(f"  {'mj_step1 (on recorded states)':<33}{med['mj_step1']:>9.1f}   x{share:.2f} of the mj_step beside it "
              f"(what overlap_physics runs beside the DBFC step)")  # fmt: skip
    for name in ("contact QP (clarabel)", "joint QP (18), python daqp", "joint QP (18), python clarabel",
                 "joint QP (18), native"):  # fmt: skip
        if name in med:
            extra = med["native update"] if "native" in name else med["model terms"]
            ratio = (med[name] + extra) / mj
            print(f"  {name:<33}{med[name]:>9.1f}   x{ratio:.2f} with the model terms (on recorded states)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--robots", nargs="+", default=["humanoid", "g1"])
    args = parser.parse_args()
    print(f"dbfc-gym controller step, {args.steps} steps, {platform.machine()}, python {platform.python_version()}, "
          f"mujoco {mujoco.__version__}, native backend {'on' if native_available() else 'NOT INSTALLED'}")  # fmt: skip
    for robot in args.robots:
        for scenario, medians in run(robot, args.steps).items():
            report(robot, scenario, medians)


if __name__ == "__main__":
    main()
