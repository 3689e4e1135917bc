"""Instructions per env step under callgrind: the step costs of benchmarks/env_steps.py in a unit
that machine load does not move.

    python benchmarks/instructions.py [--envs Balance-v0 Walk-v0] [--robots humanoid g1]
                                      [--modes dbfc dbfc_residual torque pd] [--steps 100]

Timings on a shared machine move by up to 2x between runs; the number of instructions an env step
executes does not (repeated runs agree to ~1e-4 with ``PYTHONHASHSEED=0``, set here). Each
env x robot x mode runs in its own process under ``valgrind --tool=callgrind`` with
instrumentation off; the scripted policy's actions are recorded first (as in env_steps.py), the
env reset and warmed up, and only the replayed ``--steps`` env steps are counted
(``callgrind_control -i on/off`` around them). Printed per mode: instructions per env step, those
inside MuJoCo's ``mj_step`` (inclusive: every physics step, from Python or from the compiled
closed loop), the step over its physics (``x mj``) and that over the torque mode's.

Instructions are not time: the DBFC layer's dense kernels retire more instructions per cycle than
the interpreter, and a cache miss costs no instruction. Use this to compare two versions of the
code (run it on both, same arguments) and env_steps.py for what a user waits. Needs valgrind
(``apt install valgrind``); ~1 min per mode at 100 steps.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODES = ("dbfc", "dbfc_residual", "torque", "pd")
WARMUP = 10
"""Env steps replayed before counting (first-call allocations, the IK's warm start)."""


def _wait_for(path: Path, process: subprocess.Popen | None = None) -> None:
    while not path.exists():
        if process is not None and process.poll() is not None:
            raise RuntimeError(f"the measured process exited with {process.returncode} before {path.name}")
        time.sleep(0.02)


def child(env_id: str, robot: str, mode: str, steps: int, sync: Path) -> None:
    """The measured process: record, reset, warm up, then the counted steps between two signals."""
    import gymnasium as gym
    from env_steps import recorded_actions

    import dbfc_gym  # noqa: F401

    env = gym.make(f"dbfc_gym/{env_id}", robot=robot, action_mode=mode)
    actions = recorded_actions(env, WARMUP + steps, seed=0)
    env.reset(seed=0)
    counted = False
    for i, action in enumerate(actions):
        if i == WARMUP:
            (sync / "ready").touch()
            _wait_for(sync / "go")
            counted = True
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    assert counted
    (sync / "done").touch()
    _wait_for(sync / "exit")


def _callgrind_control(*args: str) -> None:
    subprocess.run(["callgrind_control", *args], check=True, capture_output=True)


def measure(env_id: str, robot: str, mode: str, steps: int) -> tuple[float, float]:
    """(instructions per env step, those inside mj_step per env step) of ``mode``."""
    with tempfile.TemporaryDirectory() as tmp:
        sync = Path(tmp)
        out = sync / "callgrind.out"
        command = [
            "valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={out}",
            sys.executable, __file__, "--child", env_id, robot, mode, str(steps), str(sync),
        ]  # fmt: skip
        env = {**os.environ, "PYTHONHASHSEED": "0", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
        with open(sync / "log", "w") as log:
            process = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT)
            try:
                _wait_for(sync / "ready", process)
                _callgrind_control("-i", "on", str(process.pid))
                (sync / "go").touch()
                _wait_for(sync / "done", process)
                _callgrind_control("-i", "off", str(process.pid))
                (sync / "exit").touch()
                if process.wait() != 0:
                    log_text = (sync / "log").read_text()
                    raise RuntimeError(f"{env_id} {mode}: exited with {process.returncode}:\n{log_text}")
            finally:
                if process.poll() is None:
                    process.kill()
        total = mj_step = 0
        annotated = subprocess.run(
            ["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out)],
            check=True, capture_output=True, text=True,
        ).stdout  # fmt: skip
        for line in annotated.splitlines():
            match = re.match(r"\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.*)$", line)
            if match is None:
                continue
            count = int(match.group(1).replace(",", ""))
            if "PROGRAM TOTALS" in match.group(2):
                total = count
            elif re.search(r":mj_step \[", match.group(2)):
                mj_step = max(mj_step, count)
        if total == 0 or mj_step == 0:
            raise RuntimeError(f"{env_id} {mode}: no instructions or no mj_step in the profile {out}")
        return total / steps, mj_step / steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["Balance-v0", "Walk-v0"])
    parser.add_argument("--robots", nargs="+", default=["humanoid"])
    parser.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        env_id, robot, mode, steps, sync = args.child
        child(env_id, robot, mode, int(steps), Path(sync))
        return
    for tool in ("valgrind", "callgrind_control", "callgrind_annotate"):
        if shutil.which(tool) is None:
            sys.exit(f"{tool} not found: this benchmark needs valgrind (apt install valgrind)")
    for env_id in args.envs:
        for robot in args.robots:
            print(f"\n{env_id}, {robot}: instructions per env step ({args.steps} scripted steps, {WARMUP} warm-up)")
            print(f"  {'mode':15s} {'M instr':>9s} {'in mj_step':>11s} {'x mj':>6s} {'/ torque':>9s}")
            rows = {mode: measure(env_id, robot, mode, args.steps) for mode in args.modes}
            torque = rows["torque"][0] / rows["torque"][1] if "torque" in rows else None
            for mode, (total, physics) in rows.items():
                ratio = total / physics
                versus = f"{ratio / torque:9.2f}" if torque else f"{'':9s}"
                print(f"  {mode:15s} {total / 1e6:9.3f} {physics / 1e6:11.3f} {ratio:6.2f} {versus}", flush=True)


if __name__ == "__main__":
    main()
