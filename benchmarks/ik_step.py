"""The walker's whole-body IK on the targets of a real walk, per backend, against ``mj_step``.

    python benchmarks/ik_step.py [--robots humanoid g1] [--steps 400] [--rounds 5]

Walk-v0 runs its scripted walker (``dbfc_residual``, zero action, the Python loop) for ``--steps`` policy steps and
records every call of the walker's :meth:`~dbfc_gym.walking.ik.WholeBodyIK.solve_level` (its
warm start and targets: twice a policy step). The recorded calls are then replayed ``--rounds``
times on a python-backend and a native-backend IK of the same robot, and the env's ``mj_step`` is
timed from the recorded states (qpos, qvel; zero ctrl) in the same run. Printed: median µs a call
per backend (the native one also as the compiled call alone, without the Python wrapper that
builds the ``IKSolution``), the iterations' histogram, and the ratio to ``mj_step``.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import gymnasium as gym
import mujoco
import numpy as np

import dbfc_gym  # noqa: F401
from dbfc_gym.walking.ik import WholeBodyIK


def recorded_calls(robot: str, steps: int) -> tuple[list[tuple], list[tuple[np.ndarray, np.ndarray]], gym.Env]:
    """The walker's solve_level arguments over ``steps`` policy steps, and the states visited."""
    env = gym.make("dbfc_gym/Walk-v0", robot=robot, action_mode="dbfc_residual", random_pushes=False)
    # The Python loop: its walker calls solve_level from Python (the closed loop's compiled stretch
    # calls the IK in C++, where it cannot be recorded); the same calls, bit for bit.
    env.unwrapped.actions.closed_loop = None
    env.reset(seed=0)
    ik = env.unwrapped.walker.ik
    calls, states = [], []
    solve = ik.solve_level

    def record(*args):
        calls.append(tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args))
        return solve(*args)

    ik.solve_level = record
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        states.append((env.unwrapped.data.qpos.copy(), env.unwrapped.data.qvel.copy()))
        if terminated or truncated:
            env.reset()
    ik.solve_level = solve
    return calls, states, env


def compiled_call(ik: WholeBodyIK):
    """``ik``'s compiled solve_level called as the wrapper calls it, without building the result."""
    engine = ik._engine

    def call(q, com, com_velocity, feet, velocities, yaws, torso_yaw):
        engine.solve_level(q, com, com_velocity, feet["left"], feet["right"], velocities["left"],
                           velocities["right"], yaws["left"], yaws["right"], torso_yaw)  # fmt: skip

    return call


def median_us(fn, calls: list[tuple], rounds: int) -> float:
    times = []
    for _ in range(rounds):
        start = time.perf_counter()
        for args in calls:
            fn(*args)
        times.append((time.perf_counter() - start) / len(calls) * 1e6)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", nargs="+", default=["humanoid", "g1"])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    for robot in args.robots:
        calls, states, env = recorded_calls(robot, args.steps)
        model = env.unwrapped.walker.robot
        python, native = WholeBodyIK(model, backend="python"), WholeBodyIK(model, backend="native")
        iterations = Counter(native.solve_level(*c).iterations for c in calls)
        compiled = compiled_call(native)

        m, d = env.unwrapped.model, mujoco.MjData(env.unwrapped.model)
        mj = []
        for _ in range(args.rounds):
            start = time.perf_counter()
            for qpos, qvel in states:
                d.qpos[:], d.qvel[:] = qpos, qvel
                mujoco.mj_step(m, d)
            mj.append((time.perf_counter() - start) / len(states) * 1e6)
        mj_us = float(np.median(mj))
        rows = {
            "python": median_us(python.solve_level, calls[: max(1, len(calls) // 10)], args.rounds),
            "native": median_us(native.solve_level, calls, args.rounds),
            "native, the compiled call alone": median_us(compiled, calls, args.rounds),
        }
        hist = ", ".join(f"{k}: {v}" for k, v in sorted(iterations.items()))
        print(f"{robot}: {len(calls)} solve_level calls of a {args.steps}-step walk (iterations {hist})")
        for name, us in rows.items():
            print(f"  {name:34s} {us:7.1f} µs   x{us / mj_us:5.2f} mj_step")
        print(f"  {'mj_step (same states)':34s} {mj_us:7.1f} µs")
        env.close()


if __name__ == "__main__":
    main()
