"""Regenerate the paper's figures as PNGs from real rollouts.

    python -m agents.figures [--out figures] [--only fig3 fig5 ...]

- fig3: push from behind on the torso: desired vs measured total F_x and M_y, COM after the push.
- fig5: torso angle with and without posture control (eq 26) for several push sizes.
- fig9: lifting (eq 29) with a range of K_p: bucket height and lift force after a 4.5 kg drop.
- fig10: COP feedback (eq 32) with a range of K_i: COP and COM.
- fig11: several weights added one at a time, with and without feedback.
- fig13: walking at 0.5 m/s: desired (preview control) and actual COM position and velocity.
- fig14: walking at 0.5 m/s: desired (QP) and measured contact forces per foot.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt  # picks the non-interactive Agg backend on a headless machine
import numpy as np
from tqdm import tqdm

import dbfc_gym  # noqa: F401
from dbfc_gym.dbfc.controller import DBFCController
from dbfc_gym.laws.balance import BalanceController
from dbfc_gym.sim.plant import Plant
from dbfc_gym.spatial import cross


def total_wrench(wrenches: np.ndarray, soles: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Sum of per-foot wrenches [F; M about each sole] as one wrench about ``point`` [N, N·m]."""
    total = np.zeros(6)
    for w, p in zip(wrenches, soles, strict=True):
        total[0:3] += w[0:3]
        total[3:6] += w[3:6] + cross(p - point, w[0:3])
    return total


def fig3(out: Path, push: float = 200.0, duration: float = 0.1) -> Path:
    """Fig. 3: a push from behind: total desired vs measured F_x, M_y (about the feet centre), COM."""
    plant = Plant()
    plant.reset()
    dbfc = DBFCController()
    balance = BalanceController.over_feet(dbfc, plant.data.qpos, plant.data.qvel)
    torso = plant.model.body(plant.spec.push_body).id
    t, desired, measured, com = [], [], [], []
    centre = plant.sole_positions().mean(axis=0)
    for _ in tqdm(range(int(3.0 / plant.model.opt.timestep)), desc="fig3", leave=False):
        control = balance.step(plant.data.qpos, plant.data.qvel)
        plant.data.xfrc_applied[torso, 0] = push if 0.5 <= plant.data.time < 0.5 + duration else 0.0
        plant.step(control.ctrl)
        soles = plant.sole_positions()
        t.append(plant.data.time)
        desired.append(total_wrench(control.contact.wrenches, soles, centre))
        measured.append(total_wrench(plant.foot_wrenches(), soles, centre))
        com.append(dbfc.robot.com - balance.com_target)
    t, desired, measured, com = map(np.array, (t, desired, measured, com))
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for ax, k, label in ((axes[0], 0, "F_x [N]"), (axes[1], 4, "M_y [N·m]")):
        ax.plot(t, desired[:, k], "--", label="desired (QP)")
        ax.plot(t, measured[:, k], label="measured (MuJoCo contacts)")
        ax.axvspan(0.5, 0.5 + duration, color="0.9")
        ax.set_ylabel(label)
        ax.legend(loc="upper right")
    axes[2].plot(t, 100 * com[:, 0], label="x")
    axes[2].plot(t, 100 * com[:, 2], label="z")
    axes[2].axvspan(0.5, 0.5 + duration, color="0.9")
    axes[2].set_ylabel("COM - C_des [cm]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="upper right")
    fig.suptitle(f"Fig. 3: DBFC push recovery, {push:.0f} N x {duration} s from behind")
    return _save(fig, out / "fig3_push_recovery.png")


def fig5(out: Path, pushes: tuple[float, ...] = (100.0, 150.0, 200.0, 250.0)) -> Path:
    """Fig. 5: torso pitch after mid-torso pushes, without and with posture control (K_p = K_d = 150)."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, gains, title in ((axes[0], (0.0, 0.0), "no posture control"), (axes[1], (150.0, 150.0), "posture control")):
        for force in tqdm(pushes, desc=f"fig5 {title}", leave=False):
            env = gym.make("dbfc_gym/Posture-v0", random_pushes=False, posture_gains=gains)
            env.reset(seed=0)
            unwrapped = env.unwrapped
            t, pitch = [], []
            for k in range(150):
                if k == 10:
                    unwrapped.push(np.array([force, 0.0, 0.0]), 0.1)
                _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
                t.append(info["time"])
                pitch.append(-unwrapped.orientation_error()[1])  # torso pitch, forward positive
                if terminated:
                    break
            ax.plot(t, np.degrees(pitch), label=f"{force:.0f} N x 0.1 s" + (" (fell)" if terminated else ""))
            env.close()
        ax.set_title(title)
        ax.set_xlabel("time [s]")
        ax.legend()
    axes[0].set_ylabel("torso pitch [deg]")
    fig.suptitle("Fig. 5: torso angle after a push at mid-torso")
    return _save(fig, out / "fig5_posture.png")


def record_rollout(env: gym.Env, seconds: float, keys: tuple[str, ...], desc: str) -> dict[str, np.ndarray]:
    """Zero ``dbfc_residual`` actions (the scripted controller) for ``seconds`` from ``env.reset(seed=0)``
    or until a fall: the ``info`` entries ``keys`` as arrays over time, the sole positions and ``fell``."""
    env.reset(seed=0)
    series: dict[str, list] = {k: [] for k in (*keys, "soles")}
    terminated = False
    for _ in tqdm(range(round(seconds / env.unwrapped.dt)), desc=desc, leave=False):
        _, _, terminated, _, info = env.step(np.zeros(env.action_space.shape))
        for k in keys:
            series[k].append(info[k])
        series["soles"].append(env.unwrapped.plant.sole_positions())
        if terminated:
            break
    out = {k: np.array(v) for k, v in series.items()}
    out["fell"] = np.array(terminated)
    return out


def lift_rollout(seconds: float, **kwargs) -> dict[str, np.ndarray]:
    """A scripted Lift-v0 rollout: bucket, lift force, COP, COM and tilt over time."""
    env = gym.make("dbfc_gym/Lift-v0", max_episode_steps=10**6, **kwargs)
    keys = ("time", "bucket_height", "lift_force", "cop", "com", "torso_tilt", "bucket_height_target")
    out = record_rollout(env, seconds, keys, "lift")
    out["bucket_height_target"] = out["bucket_height_target"][-1]
    out["centre_x"] = np.array(env.unwrapped.cop_target()[0])
    env.close()
    return out


def fig9(out: Path, gains: tuple[float, ...] = (0.0, 250.0, 500.0, 1000.0, 2000.0)) -> Path:
    """Fig. 9: a 4.5 kg drop at t = 1 s with a range of lift gains K_p (eq 29), no COP feedback."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for kp in tqdm(gains, desc="fig9", leave=False):
        ff = None if kp > 0 else 0.0  # K_p = 0: no lift VMC at all (not even the bucket's weight)
        run = lift_rollout(5.0, lift_kp=kp, lift_feedforward_mass=ff, cop_ki=0.0, drop_times=[1.0])
        label = f"K_p = {kp:.0f}" + (" (fell)" if run["fell"] else "")
        axes[0].plot(run["time"], 100 * (run["bucket_height"] - run["bucket_height_target"]), label=label)
        axes[1].plot(run["time"], run["lift_force"], label=label)
    axes[0].set_ylabel("bucket height error [cm]")
    axes[1].set_ylabel("F_lift [N]")
    axes[1].set_xlabel("time [s]")
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 9: lifting a 4.5 kg drop with a range of K_p")
    return _save(fig, out / "fig9_lift_gains.png")


def fig10(out: Path, gains: tuple[float, ...] = (0.0, 350.0, 700.0, 1400.0)) -> Path:
    """Fig. 10: COP force feedback (eq 32) with a range of K_i; K_p = 1000, T_0 = 700."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for ki in tqdm(gains, desc="fig10", leave=False):
        run = lift_rollout(6.0, lift_kp=1000.0, cop_ki=ki, cop_t0=700.0, drop_times=[1.0])
        label = f"K_i = {ki:.0f}" + (" (fell)" if run["fell"] else "")
        axes[0].plot(run["time"], 100 * (run["cop"][:, 0] - run["centre_x"]), label=label)
        axes[1].plot(run["time"], 100 * (run["com"][:, 0] - run["centre_x"]), label=label)
    axes[0].set_ylabel("COP x - foot centre [cm]")
    axes[1].set_ylabel("COM x - foot centre [cm]")
    axes[1].set_xlabel("time [s]")
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 10: COP feedback after a 4.5 kg drop (K_p = 1000, T_0 = 700)")
    return _save(fig, out / "fig10_cop_feedback.png")


def fig11(out: Path) -> Path:
    """Fig. 11: three 4.5 kg weights added one at a time, with and without lift VMC / COP feedback."""
    cases = (
        ("K_p = 0, K_i = 0", 0.0, 0.0),
        ("K_p = 2000, K_i = 0", 2000.0, 0.0),
        ("K_p = 2000, K_i = 700", 2000.0, 700.0),
    )
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for label, kp, ki in tqdm(cases, desc="fig11", leave=False):
        ff = None if kp > 0 else 0.0
        run = lift_rollout(8.0, lift_kp=kp, lift_feedforward_mass=ff, cop_ki=ki, n_masses=3, drop_times=[1.0, 3.0, 5.0])
        label += " (fell)" if run["fell"] else ""
        axes[0].plot(run["time"], 100 * (run["bucket_height"] - run["bucket_height_target"]), label=label)
        axes[1].plot(run["time"], 100 * (run["cop"][:, 0] - run["centre_x"]), label=label)
        axes[2].plot(run["time"], 100 * (run["com"][:, 0] - run["centre_x"]), label=label)
    for ax, name in zip(
        axes, ("bucket height error [cm]", "COP x - foot centre [cm]", "COM x - foot centre [cm]"), strict=True
    ):
        ax.set_ylabel(name)
        for t in (1.0, 3.0, 5.0):
            ax.axvline(t, color="0.8", lw=0.8)
    axes[2].set_xlabel("time [s]")
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 11: three 4.5 kg weights added one at a time")
    return _save(fig, out / "fig11_multiple_weights.png")


def walk_rollout(seconds: float, speed: float = 0.5) -> dict[str, np.ndarray]:
    """The scripted walker on Walk-v0, recorded every physics step."""
    env = gym.make("dbfc_gym/Walk-v0", target_velocity=speed, control_frequency=500.0, max_episode_steps=10**6)
    keys = ("time", "com", "com_reference", "com_velocity", "com_velocity_reference", "zmp_reference",
            "desired_wrenches", "measured_wrenches", "stance", "double_support")  # fmt: skip
    out = record_rollout(env, seconds, keys, f"walk {speed} m/s")
    env.close()
    return out


def fig13(out: Path, seconds: float = 8.0, speed: float = 0.5) -> Path:
    """Fig. 13: desired (preview control, eq 33) and actual COM in the horizontal plane while walking."""
    run = walk_rollout(seconds, speed)
    t = run["time"]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    ax = axes[0, 0]
    feet_down = run["measured_wrenches"][:, :, 2] > 20.0
    for i, name in enumerate(("left", "right")):
        sole = run["soles"][feet_down[:, i], i]
        ax.plot(sole[:, 0], sole[:, 1], "s", ms=3, color=f"C{i + 2}", alpha=0.3, label=f"{name} sole (in contact)")
    ax.plot(run["com_reference"][:, 0], run["com_reference"][:, 1], "--", label="desired C(t)")
    ax.plot(run["com"][:, 0], run["com"][:, 1], label="actual")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("COM and feet, top view")
    ax.legend(fontsize=8)
    for ax, k, name in ((axes[0, 1], 1, "y"), (axes[1, 0], 0, "x")):
        ax.plot(t, run["com_reference"][:, k], "--", label=f"desired C_{name}(t)")
        ax.plot(t, run["com"][:, k], label=f"actual C_{name}")
        ax.plot(t, run["zmp_reference"][:, k], ":", color="0.4", label=f"ZMP reference p_{name}")
        ax.set_ylabel(f"{name} [m]")
        ax.legend(fontsize=8)
    axes[1, 0].set_xlabel("time [s]")
    ax = axes[1, 1]
    for k, name in ((0, "x"), (1, "y")):
        ax.plot(t, run["com_velocity_reference"][:, k], "--", color=f"C{k}", label=f"desired Ċ_{name}(t)")
        ax.plot(t, run["com_velocity"][:, k], color=f"C{k}", alpha=0.7, label=f"actual Ċ_{name}")
    ax.axhline(speed, color="0.7", lw=0.8)
    ax.set_ylabel("COM velocity [m/s]")
    ax.set_xlabel("time [s]")
    ax.legend(fontsize=8)
    fell = " (fell)" if run["fell"] else ""
    fig.suptitle(f"Fig. 13: walking at {speed} m/s, desired and actual COM{fell}")
    return _save(fig, out / "fig13_walking_com.png")


def fig14(out: Path, seconds: float = 6.0, speed: float = 0.5, window: tuple[float, float] = (3.0, 6.0)) -> Path:
    """Fig. 14: desired (contact QP) and measured (MuJoCo) contact forces per foot while walking."""
    run = walk_rollout(seconds, speed)
    t = run["time"]
    shown = (t >= window[0]) & (t <= window[1])
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for ax, k, name in zip(axes, (2, 0, 1), ("F_z [N]", "F_x [N]", "F_y [N]"), strict=True):
        for i, foot in enumerate(("left", "right")):
            ax.plot(t[shown], run["desired_wrenches"][shown, i, k], "--", color=f"C{i}", label=f"{foot} desired")
            ax.plot(t[shown], run["measured_wrenches"][shown, i, k], color=f"C{i}", alpha=0.7, label=f"{foot} measured")
        ax.set_ylabel(name)
        single = shown & ~run["double_support"]
        ax.fill_between(t[shown], 0, 1, where=single[shown], color="0.93", transform=ax.get_xaxis_transform())
    axes[0].legend(fontsize=8, ncol=2)
    axes[2].set_xlabel("time [s] (shaded: single support)")
    fig.suptitle(f"Fig. 14: contact forces while walking at {speed} m/s")
    return _save(fig, out / "fig14_walking_forces.png")


def _save(fig: plt.Figure, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


FIGURES: dict[str, Callable[[Path], Path]] = {
    "fig3": fig3,
    "fig5": fig5,
    "fig9": fig9,
    "fig10": fig10,
    "fig11": fig11,
    "fig13": fig13,
    "fig14": fig14,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("figures"))
    parser.add_argument("--only", nargs="*", choices=sorted(FIGURES), default=None)
    args = parser.parse_args(argv)
    for name in args.only or FIGURES:
        print(f"{name}: {FIGURES[name](args.out)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
