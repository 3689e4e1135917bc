"""Environment step cost per action mode and backend, against the physics it drives, in one run.

    python benchmarks/env_steps.py [--envs Balance-v0 Walk-v0] [--robots humanoid g1]
                                   [--backends native python] [--steps 300] [--rounds 3]
                                   [--processes 1 2] [--memory 100000] [--dbfc-frequency 250]
                                   [--actions scripted|random]

For every env x robot x backend, each action mode gets its own env. The actions are the scripted
policy's (``--actions random``: seeded samples of the action space, what a policy trained from
scratch sends at first, falls and resets included), recorded first (untimed) and then replayed in
``--rounds`` timed blocks of ``--steps`` policy steps, round-robin over the modes so that machine
noise hits them alike; episodes reset when they end. Every mj_step inside the env is timed too (in
Python, and in the compiled closed loop of the dbfc mode by its own clock), so each mode's step is
also reported as a multiple of its own physics (``x mj``: an env step over the mj_steps it ran).
Printed: median µs per step, steps/s, ``x mj``, and each mode's ``x mj`` over the torque mode's:
the cost of a step relative to a torque step at equal physics (the modes' trajectories differ: a
falling robot has more contacts and costlier mj_steps, which the raw times would count against the
mode that stands). For the closed loop: the DBFC layer's time a physics step, as a multiple L of its
mj_step, and the least ``/ torque`` a dbfc step could have with no Python beyond the torque step's,
(x_torque + L) / x_torque (the layer's share no Python change can take away). On the native
backend two more rows: ``dbfc, py loop`` (the same mode with its physics steps driven from Python)
and ``dbfc, overlap``, ``dbfc_residual, overlap`` (``overlap_physics=True``: each DBFC step on a
second thread beside its physics step's mj_step1; their L is what the loop takes beyond its
physics).

``--processes``: steps/s of ``gym.make_vec(..., vectorization_mode="async")`` with that many
worker processes (dbfc, torque and dbfc overlap, zero actions). ``--memory N``: RSS growth over N dbfc-mode
env steps (the memory of the compiled step and the env must stay flat).
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import time

import gymnasium as gym
import mujoco
import numpy as np

import dbfc_gym  # noqa: F401
from agents.scripted import scripted_policy
from dbfc_gym.dbfc.native_step import ClosedLoop
from dbfc_gym.model.native import native_available
from dbfc_gym.sim.plant import Plant
from envs.actions import ACTION_MODES

PYTHON_LOOP = "dbfc, py loop"
"""The dbfc mode on the native backend without its closed loop (controller and mj_step in C++)."""
OVERLAP = "dbfc, overlap"
"""The dbfc mode with each DBFC step on a second thread beside its physics step's mj_step1
(``overlap_physics=True``; the same trajectory)."""
RESIDUAL_OVERLAP = "dbfc_residual, overlap"
"""The dbfc_residual mode with ``overlap_physics=True``."""

_physics = [0.0]
"""Seconds spent in mj_step since the last reset of the counter."""
_in_loop = [0.0]
"""Seconds spent in ClosedLoop.run since the last reset of the counter."""
_loop_run = ClosedLoop.run
_plant_step, _plant_step_pd = Plant.step, Plant.step_pd


def _timed_run(self: ClosedLoop, *args, **kwargs):
    """ClosedLoop.run timed (the physics inside it is timed by its link)."""
    start = time.perf_counter()
    out = _loop_run(self, *args, **kwargs)
    _in_loop[0] += time.perf_counter() - start
    return out


def _timed_step(self: Plant, ctrl: np.ndarray | None = None, n: int = 1, cop_feedback: object | None = None) -> None:
    """Plant.step with its mj_steps timed (the same work, two clock reads around the physics; in
    run_physics, by the link's own clock)."""
    if cop_feedback is not None:
        _linked(self, _plant_step, ctrl, n, cop_feedback)
        return
    if ctrl is not None:
        self.data.ctrl[:] = ctrl
    start = time.perf_counter()
    mujoco.mj_step(self.model, self.data, nstep=n)
    _physics[0] += time.perf_counter() - start
    self.check_divergence()


def _timed_step_pd(self: Plant, *args, **kwargs) -> None:
    """Plant.step_pd with its mj_steps timed by the link's clock."""
    _linked(self, _plant_step_pd, *args, **kwargs)


def _linked(plant: Plant, step, *args, **kwargs) -> None:
    """``step`` (a Plant method that runs dbfc_native.run_physics) with the link's clock on."""
    link = plant.native_link()
    link.timed, before = True, link.physics_seconds
    step(plant, *args, **kwargs)
    _physics[0] += link.physics_seconds - before


def recorded_actions(env: gym.Env, steps: int, seed: int, source: str = "scripted") -> list[np.ndarray]:
    if source == "random":
        env.action_space.seed(seed)
        return [env.action_space.sample() for _ in range(steps)]
    policy = scripted_policy(env)
    obs, _ = env.reset(seed=seed)
    actions = []
    for _ in range(steps):
        action, _ = policy.predict(obs)
        actions.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            obs, _ = env.reset()
    return actions


def step_costs(
    env_id: str, robot: str, backend: str, steps: int, rounds: int, actions: str = "scripted", **env_kwargs
) -> tuple[dict[str, tuple[float, float]], dict[str, tuple[float, float]]]:
    """Mode -> (median seconds per env step, median env step / its mj_steps); and, for the modes
    that ran the compiled closed loop, mode -> (median seconds of the DBFC layer a physics step
    inside it, that over its mj_step)."""
    kwargs = {"robot": robot, "backend": backend, **env_kwargs}
    envs = {mode: gym.make(env_id, action_mode=mode, **kwargs) for mode in ACTION_MODES}
    if envs["dbfc"].unwrapped.actions.spans_physics:
        # The same mode with its physics steps driven from Python: what the closed loop saves.
        envs[PYTHON_LOOP] = gym.make(env_id, action_mode="dbfc", **kwargs)
        envs[PYTHON_LOOP].unwrapped.actions.closed_loop = None
        envs[OVERLAP] = gym.make(env_id, action_mode="dbfc", overlap_physics=True, **kwargs)
        envs[RESIDUAL_OVERLAP] = gym.make(env_id, action_mode="dbfc_residual", overlap_physics=True, **kwargs)
    # The variants of a mode replay its own actions (seed): the same trajectories.
    seeds = {mode: ACTION_MODES.index(mode.split(",")[0]) for mode in envs}
    recorded = {mode: recorded_actions(env, steps, seeds[mode], actions) for mode, env in envs.items()}
    links = {mode: getattr(env.unwrapped.actions, "closed_loop", None) for mode, env in envs.items()}
    links = {mode: loop.link for mode, loop in links.items() if loop is not None}
    for link in links.values():
        link.timed = True
    per_step: dict[str, list[float]] = {mode: [] for mode in envs}
    per_physics: dict[str, list[float]] = {mode: [] for mode in envs}
    layer: dict[str, list[tuple[float, float]]] = {mode: [] for mode in links}
    for _ in range(rounds):
        for mode, env in envs.items():
            env.reset(seed=seeds[mode])
            elapsed = 0.0
            _physics[0] = _in_loop[0] = 0.0
            if mode in links:
                links[mode].physics_seconds = 0.0
            for action in recorded[mode]:
                start = time.perf_counter()
                _, _, terminated, truncated, _ = env.step(action)
                elapsed += time.perf_counter() - start
                if terminated or truncated:
                    env.reset()
            looped = links[mode].physics_seconds if mode in links else 0.0
            physics = _physics[0] + looped
            per_step[mode].append(elapsed / steps)
            per_physics[mode].append(elapsed / physics)
            if looped > 0.0:
                physics_steps = steps * env.unwrapped.n_substeps
                layer[mode].append(((_in_loop[0] - looped) / physics_steps, (_in_loop[0] - looped) / looped))
    for env in envs.values():
        env.close()
    costs = {mode: (float(np.median(per_step[mode])), float(np.median(per_physics[mode]))) for mode in envs}
    return costs, {mode: tuple(np.median(np.array(v), axis=0)) for mode, v in layer.items() if v}


def vector_rate(env_id: str, robot: str, backend: str, mode: str, processes: int, steps: int) -> float:
    """Env steps per second of an async vector env with ``processes`` workers (``mode`` OVERLAP:
    dbfc with ``overlap_physics``)."""
    kwargs = {"action_mode": "dbfc", "overlap_physics": True} if mode == OVERLAP else {"action_mode": mode}
    vec = gym.make_vec(f"dbfc_gym:{env_id}", num_envs=processes, vectorization_mode="async",
                       robot=robot, backend=backend, **kwargs)  # fmt: skip
    vec.reset(seed=0)
    action = np.zeros(vec.action_space.shape, dtype=np.float32)
    for _ in range(10):
        vec.step(action)
    start = time.perf_counter()
    for _ in range(steps):
        vec.step(action)
    rate = processes * steps / (time.perf_counter() - start)
    vec.close()
    return rate


def rss_mb() -> float:
    """Resident set size of this process [MB]."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def memory_growth(env_id: str, robot: str, backend: str, steps: int) -> tuple[float, float]:
    """RSS after 1000 warm-up steps and its growth over ``steps`` more dbfc-mode steps [MB]."""
    env = gym.make(env_id, robot=robot, backend=backend, action_mode="dbfc")
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)

    def run(n: int) -> None:
        for _ in range(n):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()

    run(1000)
    before = rss_mb()
    run(steps)
    return before, rss_mb() - before


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["Balance-v0", "Walk-v0"])
    parser.add_argument("--robots", nargs="+", default=["humanoid", "g1"])
    parser.add_argument("--backends", nargs="+", default=["native", "python"] if native_available() else ["python"])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--processes", type=int, nargs="*", default=[1, 2])
    parser.add_argument("--memory", type=int, default=0, help="dbfc-mode steps for the RSS growth check")
    parser.add_argument(
        "--dbfc-frequency", type=float, default=None, help="DBFC solves a second (default: physics rate)"
    )
    parser.add_argument("--actions", choices=["scripted", "random"], default="scripted")
    args = parser.parse_args()
    Plant.step, Plant.step_pd = _timed_step, _timed_step_pd
    ClosedLoop.run = _timed_run
    print(f"dbfc-gym env steps, {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}, "
          f"mujoco {mujoco.__version__}; policy 50 Hz, physics 500 Hz, DBFC {args.dbfc_frequency or 500:g} Hz; "
          f"one process unless said; {args.actions} actions")  # fmt: skip
    for name in args.envs:
        env_id = f"dbfc_gym/{name}"
        for robot in args.robots:
            for backend in args.backends:
                extra = {} if args.dbfc_frequency is None else {"dbfc_frequency": args.dbfc_frequency}
                costs, layer = step_costs(env_id, robot, backend, args.steps, args.rounds, args.actions, **extra)
                torque = costs["torque"][1]
                print(f"\n{name}, {robot}, {backend} backend")
                print(f"  {'mode':<24}{'µs/step':>9}{'steps/s':>9}{'x mj':>7}{'/ torque':>10}")
                for mode, (seconds, physics) in costs.items():
                    print(
                        f"  {mode:<24}{seconds * 1e6:>9.0f}{1 / seconds:>9.0f}{physics:>7.2f}{physics / torque:>10.2f}"
                    )
                # What else runs between the mj_steps of the loop, in the layer's figure.
                extra = {"Walk-v0": " and the walker's stretch", "Lift-v0": " and eq (32)'s update"}.get(name, "")
                # A step of this mode costs at least its physics, its layer and the torque step's Python:
                # (torque's x mj + layer) / torque's x mj over the torque step, what Python alone cannot lower.
                for mode, (seconds, ratio) in layer.items():
                    # Overlapped, the loop's time beyond its physics is what the DBFC step adds to it.
                    overlapped = mode.endswith(", overlap")
                    what = f"the loop beyond its physics{extra}" if overlapped else f"the DBFC layer{extra}"
                    print(f"  {mode} closed loop: {what} {seconds * 1e6:.1f} µs a physics step, "
                          f"x{ratio:.2f} its mj_step; / torque >= {(torque + ratio) / torque:.2f} with no Python "
                          f"beyond the torque step's")  # fmt: skip
                vector_modes = ("dbfc", "torque", OVERLAP) if OVERLAP in costs else ("dbfc", "torque")
                for processes in args.processes:
                    rates = {m: vector_rate(env_id, robot, backend, m, processes, args.steps) for m in vector_modes}
                    overlapped = f", dbfc overlap {rates[OVERLAP]:.0f}" if OVERLAP in rates else ""
                    print(f"  {processes} process(es), async vector env: dbfc {rates['dbfc']:.0f} steps/s, "
                          f"torque {rates['torque']:.0f} steps/s{overlapped}")  # fmt: skip
                if args.memory:
                    before, growth = memory_growth(env_id, robot, backend, args.memory)
                    print(f"  RSS {before:.0f} MB, +{growth:.1f} MB over {args.memory} dbfc steps")
    # ru_maxrss is in kB on Linux: the peak of the whole run.
    print(f"\npeak RSS of this run: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


if __name__ == "__main__":
    main()
