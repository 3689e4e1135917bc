"""Push-recovery sweep: the largest push impulse a policy survives, per direction.

    python -m agents.push_sweep --policy scripted [--controller paper|capture_point] [--robot humanoid|g1]
    python -m agents.push_sweep --policy runs/<run>/final_model.zip
    python -m agents.push_sweep --compare a/push_sweep.json b/push_sweep.json --out figures/x.png

For each of ``--directions`` horizontal directions (0 = forward, i.e. a push from behind; counter-
clockwise seen from above), bisect on the force magnitude of a push of fixed ``--duration`` on the
torso after 0.5 s of standing; survival = no fall within 3 s. The result is reported in N·s and as
a fraction of the LIPM capture-point bound for ankle strategy (DESIGN.md):

    ξ = x + ẋ/ω,  ω = √(g/z₀):  Δv_max = ω d,  impulse_max = m Δv_max

with d the distance from the COM's ground projection to the edge of the support polygon (convex
hull of both feet) in the push direction, taken where the push starts: after the 0.5 s of standing
under the same policy (at reset the COM is up to 1 cm off the support centre, which would bias the
bound by up to ±8 % per direction). Hip/angular-momentum strategy can add some 20-40 %. On an
env that can step (Recover-v0) the one-step capture bound of
:meth:`~envs.recover.RecoverEnv.one_step_capture_bound` is recorded beside it.
Writes ``push_sweep.json`` and a polar plot ``push_sweep.png``; ``--compare`` draws several
sweeps' JSON files on one polar plot.
"""

from __future__ import annotations

import argparse
import functools
import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import dbfc_gym  # noqa: F401
from dbfc_gym.laws.capture_point import distance_to_edge, lipm_frequency, robot_support_polygon

SETTLE_STEPS = 25
RECOVER_STEPS = 150


@dataclass(frozen=True)
class DirectionResult:
    """Largest survived push in one direction: angle [rad], impulse [N·s], LIPM ankle bound [N·s]
    and, where the env can step, the one-step capture bound [N·s]."""

    angle: float
    impulse: float
    bound: float
    step_bound: float | None = None
    grid: tuple[tuple[float, bool], ...] | None = None
    """With a grid: (impulse [N·s], survived) at each grid point, ascending."""

    @property
    def sure_impulse(self) -> float | None:
        """The largest grid impulse [N·s] below which every grid push was survived (None without
        a grid): a floor that does not assume survival is monotonic in the impulse."""
        return None if self.grid is None else grid_floor(self.grid)

    @property
    def fraction(self) -> float:
        return self.impulse / self.bound


def grid_floor(grid: Sequence[tuple[float, bool]]) -> float:
    """The largest grid value below which every push was survived (0 if the first fell), for a
    grid of (value, survived) in ascending order."""
    floor = 0.0
    for value, survived in grid:
        if not survived:
            break
        floor = value
    return floor


def support_polygon(env: gym.Env) -> np.ndarray:
    """Corners (k, 2) [m] of the convex hull of both foot soles, world xy (no COP margin)."""
    unwrapped = env.unwrapped
    feet = [unwrapped.robot.spec.feet[name] for name in unwrapped.dbfc.contacts]
    return robot_support_polygon(unwrapped.robot, unwrapped.sole_frames, feet)


def capture_point_bound(env: gym.Env, angle: float) -> float:
    """LIPM ankle-strategy bound m ω d [N·s] for a push at ``angle`` from the env's current state."""
    unwrapped = env.unwrapped
    robot = unwrapped.robot
    height = robot.com[2] - np.mean([robot.frame_position(f)[2] for f in unwrapped.sole_frames])
    omega = lipm_frequency(height, robot.gravity_magnitude)
    direction = np.array([np.cos(angle), np.sin(angle)])
    d = distance_to_edge(support_polygon(env), robot.com[:2], direction)
    return float(robot.mass * omega * d)


def settle(env: gym.Env, policy: Any, seed: int) -> np.ndarray:
    """Reset with ``seed`` and stand ``SETTLE_STEPS`` policy steps: the state a push starts from."""
    obs, _ = env.reset(seed=seed)
    for _ in range(SETTLE_STEPS):
        obs, *_ = env.step(policy.predict(obs, deterministic=True)[0])
    return obs


def survives(env: gym.Env, policy: Any, force: np.ndarray, duration: float, seed: int) -> bool:
    """Whether ``policy`` stands 3 s after a ``force`` [N] push of ``duration`` [s] on the torso."""
    obs = settle(env, policy, seed)
    env.unwrapped.push(force, duration)
    for _ in range(RECOVER_STEPS):
        obs, _, terminated, _, _ = env.step(policy.predict(obs, deterministic=True)[0])
        if terminated:
            return False
    return True


def sweep(
    env_id: str,
    make_policy: Callable[[gym.Env], Any],
    directions: int = 8,
    duration: float = 0.1,
    iterations: int = 6,
    env_kwargs: dict[str, Any] | None = None,
    seed: int = 0,
    progress: bool = True,
    grid_step: float = 0.0,
) -> list[DirectionResult]:
    """Bisect the survivable push impulse in each direction (see the module docstring); with
    ``grid_step`` > 0 also try every multiple of ``grid_step`` x the ankle bound up to 3x the bound
    (or 1.25x the bisected impulse, the larger), since on some directions survival is not
    monotonic in the impulse and the bisection then lands on one of several edges."""
    env = gym.make(env_id, random_pushes=False, max_episode_steps=10**6, **(env_kwargs or {}))
    policy = make_policy(env)
    results = []
    for angle in tqdm(np.arange(directions) * 2 * np.pi / directions, desc="push sweep", disable=not progress):
        settle(env, policy, seed)
        bound = capture_point_bound(env, angle)
        one_step = getattr(env.unwrapped, "one_step_capture_bound", None)
        step_bound = None if one_step is None else one_step(angle)
        if bound <= 0.0:
            # The COM is outside the support after settling: the policy does not stand, so it
            # survives no push (bisecting from a negative bound would push the other way).
            results.append(DirectionResult(float(angle), 0.0, bound, step_bound, None))
            continue
        unit = np.array([np.cos(angle), np.sin(angle), 0.0])
        lo, hi = 0.0, 2.0 * bound / duration
        while survives(env, policy, hi * unit, duration, seed) and hi < 20.0 * bound / duration:
            lo, hi = hi, 2.0 * hi
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            if survives(env, policy, mid * unit, duration, seed):
                lo = mid
            else:
                hi = mid
        grid = None
        if grid_step > 0.0:
            top = max(3.0 * bound, 1.25 * lo * duration)
            impulses = np.arange(1, int(top / (grid_step * bound)) + 1) * grid_step * bound
            grid = tuple((float(i), survives(env, policy, i / duration * unit, duration, seed)) for i in impulses)
        results.append(DirectionResult(float(angle), lo * duration, bound, step_bound, grid))
    env.close()
    return results


def plot_sweeps(sweeps: dict[str, list[DirectionResult]], path: Path, title: str) -> Path:
    """Polar plot of the survived impulse per direction of each sweep (label -> results), with the
    first sweep's LIPM ankle bound and any one-step capture bound."""
    import matplotlib.pyplot as plt

    def closed(values: list[float]) -> list[float]:
        return [*values, values[0]]

    fig = plt.figure(figsize=(6.0, 6.0))
    ax = fig.add_subplot(projection="polar")
    first = next(iter(sweeps.values()))
    angles = closed([r.angle for r in first])
    for label, results in sweeps.items():
        ax.plot(closed([r.angle for r in results]), closed([r.impulse for r in results]), "o-", label=label)
    ax.plot(angles, closed([r.bound for r in first]), "k--", lw=1, label="LIPM ankle bound m ω d")
    for results in sweeps.values():
        if results[0].step_bound is not None:
            ax.plot(angles, closed([r.step_bound for r in results]), "k:", lw=1, label="one-step capture bound")
            break
    ax.set_title(f"{title}\nlargest survived 0.1 s push [N·s] by direction (0° = from behind)", fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.06), ncol=2, fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def load_sweep(path: Path) -> tuple[dict[str, Any], list[DirectionResult]]:
    """A ``push_sweep.json``: its report and its results."""
    report = json.loads(Path(path).read_text())
    fields = DirectionResult.__dataclass_fields__
    return report, [DirectionResult(**{k: v for k, v in row.items() if k in fields}) for row in report["results"]]


def main(argv: list[str] | None = None) -> int:
    from agents.evaluate import policy_config, policy_factory
    from agents.provenance import provenance
    from agents.scripted import CONTROLLERS, scripted_policy

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--policy", default="scripted")
    parser.add_argument("--controller", default="paper", choices=CONTROLLERS, help="with --policy scripted")
    parser.add_argument("--robot", default=None, help="humanoid or g1 (gym.make robot=)")
    parser.add_argument("--env", default=None)
    parser.add_argument("--action-mode", default=None)
    parser.add_argument("--dbfc-frequency", type=float, default=None, help="DBFC solves a second (gym.make kwarg)")
    parser.add_argument(
        "--env-kwargs", type=json.loads, default={}, help="more gym.make kwargs as JSON, e.g. '{\"step_time\": 0.16}'"
    )
    parser.add_argument("--directions", type=int, default=8)
    parser.add_argument("--duration", type=float, default=0.1, help="push duration [s]")
    parser.add_argument("--iterations", type=int, default=6, help="bisection steps per direction")
    parser.add_argument("--out", type=Path, default=Path("outputs/push_sweep"))
    parser.add_argument("--grid-step", type=float, default=0.0, help="also a grid of this x the ankle bound")
    parser.add_argument("--compare", type=Path, nargs="+", help="push_sweep.json files: one polar plot to --out")
    parser.add_argument("--labels", nargs="+", help="with --compare: one per file (default: policy on env)")
    parser.add_argument("--title", default="push recovery", help="with --compare")
    args = parser.parse_args(argv)
    if args.compare:
        if args.labels and len(args.labels) != len(args.compare):
            parser.error("--labels needs one label per --compare file")
        sweeps = {}
        for k, path in enumerate(args.compare):
            report, results = load_sweep(path)
            sweeps[args.labels[k] if args.labels else f"{report['policy']} on {report['env'].split('/')[-1]}"] = results
        print(plot_sweeps(sweeps, args.out, args.title))
        return 0
    config = policy_config(args.policy)
    env_id = args.env or config.get("env", "dbfc_gym/Balance-v0")
    skip = ("random_pushes", "max_episode_steps")  # the sweep sets both itself
    env_kwargs = {k: v for k, v in config.get("env_kwargs", {}).items() if k not in skip}
    env_kwargs["action_mode"] = args.action_mode or config.get("action_mode", "dbfc_residual")
    if args.robot is not None:
        env_kwargs["robot"] = args.robot
    if args.dbfc_frequency is not None:
        env_kwargs["dbfc_frequency"] = args.dbfc_frequency
    if not isinstance(args.env_kwargs, dict):
        parser.error("--env-kwargs must be a JSON object")
    if set(args.env_kwargs) & set(skip):
        parser.error(f"--env-kwargs may not set {', '.join(skip)}: the sweep sets them itself")
    env_kwargs.update(args.env_kwargs)
    if args.policy == "scripted":
        make_policy = functools.partial(scripted_policy, controller=args.controller)
        # "paper" is each task's own scripted controller (on Recover-v0: the stepper).
        label = "scripted" if args.controller == "paper" else f"scripted ({args.controller})"
    else:
        make_policy, label = policy_factory(args.policy), args.policy
    source = provenance()  # the code the sweep runs, before anything changes beside it
    results = sweep(
        env_id, make_policy, args.directions, args.duration, args.iterations, env_kwargs, grid_step=args.grid_step
    )
    args.out.mkdir(parents=True, exist_ok=True)
    rows = [{**asdict(r), "fraction": r.fraction, "sure_impulse": r.sure_impulse} for r in results]
    fractions = [r.fraction for r in results]
    report = {
        "env": env_id,
        "policy": label,
        "policy_source": {"policy": args.policy, "controller": args.controller},
        "env_kwargs": env_kwargs,
        "results": rows,
        "mean_fraction": float(np.mean(fractions)),
        "min_fraction": float(np.min(fractions)),
        **source,
    }
    (args.out / "push_sweep.json").write_text(json.dumps(report, indent=2))
    robot = env_kwargs.get("robot", "humanoid")
    plot_sweeps({label: results}, args.out / "push_sweep.png", f"{env_id} ({robot}) [{env_kwargs['action_mode']}]")
    print(f"{env_id} ({robot}, {env_kwargs['action_mode']}), {label}")
    grid = results[0].grid is not None
    print(f"{'direction':>10}{'impulse N·s':>13}{'bound N·s':>11}{'fraction':>10}{'one-step N·s':>14}"
          + (f"{'all below N·s':>15}{'grid survived':>15}" if grid else ""))  # fmt: skip
    for r in results:
        step = f"{r.step_bound:>14.1f}" if r.step_bound is not None else f"{'-':>14}"
        extra = f"{r.sure_impulse:>15.1f}{sum(s for _, s in r.grid):>10}/{len(r.grid)}" if grid else ""
        print(f"{np.degrees(r.angle):>9.0f}°{r.impulse:>13.1f}{r.bound:>11.1f}{r.fraction:>10.2f}{step}{extra}")
    print(f"fraction of the ankle-strategy bound: mean {np.mean(fractions):.2f}, min {np.min(fractions):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
