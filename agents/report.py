"""Aggregate RL runs the way a reviewer reads them: interquartile means with bootstrap confidence
intervals (rliable, Agarwal et al. 2021), steps and wall-clock to a survival level, learning curves
with bands.

Reads the ``result.json`` of every run under ``OUT/runs`` (written by
:func:`agents.experiment.train_run`), the scripted baselines under ``OUT/scripted`` and the tuning
studies' trial tables ``OUT/tuning/*_trials.csv`` (:func:`agents.sweep.tune_study`).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.experiment import steps_to

LEVEL = 0.9
"""The survival level of "steps to" and "wall-clock to"."""
LEGEND = (
    "Steps and wall-clock to 90 %: from the first evaluation after which survival stays >= 90 % to the "
    "end (`agents.experiment.steps_to`), median over the seeds that get there (how many of all); "
    "wall-clock is training time, evaluations excluded, one CPU a run. Survival and return: interquartile "
    "mean over seeds with its stratified-bootstrap 95 % interval (rliable). Push: the mean over 8 "
    "directions of the largest survived 0.1 s torso push, and its fraction of the LIPM ankle bound; "
    "scripted: the task's own scripted controller (on Recover-v0 the stepping one)."
)


def load_runs(out: Path) -> list[dict]:
    """Every finished run under ``out/runs``."""
    return [json.loads(p.read_text()) for p in sorted((Path(out) / "runs").glob("*/result.json"))]


def iqm_ci(scores: Sequence[float], reps: int = 2000, seed: int = 0) -> tuple[float, float, float]:
    """Interquartile mean of ``scores`` and its stratified-bootstrap 95 % interval (rliable)."""
    from rliable import library as rly
    from rliable import metrics

    scores = np.asarray(scores, dtype=float).reshape(-1, 1)  # runs x tasks
    if len(scores) == 1:
        value = float(scores[0, 0])
        return value, value, value
    # rliable's StratifiedBootstrap draws its resamples from numpy's global generator
    # (update_indices calls np.random.choice) whatever random_state says: seed that one too, and
    # give it back as it was, so that the same scores give the same interval in every report.
    state = np.random.get_state()  # noqa: NPY002 (the generator rliable reads)
    np.random.seed(seed)  # noqa: NPY002
    try:
        point, interval = rly.get_interval_estimates(
            {"x": scores},
            lambda s: np.array([metrics.aggregate_iqm(s)]),
            reps=reps,
            random_state=np.random.RandomState(seed),
        )
    finally:
        np.random.set_state(state)  # noqa: NPY002
    return float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0])


def _fmt(value: float, lo: float, hi: float, pct: bool = False) -> str:
    if pct:
        return f"{value:.0%} [{lo:.0%}, {hi:.0%}]"
    return f"{value:.3g} [{lo:.3g}, {hi:.3g}]"


def block_table(runs: list[dict], scripted: dict | None, modes: Sequence[str]) -> str:
    """Markdown table of one task x algorithm block (module docstring)."""
    lines = [
        "| policy | steps to 90 % (held) | wall-clock to 90 % | final survival (IQM, 95 % CI) | final return "
        "| push [N·s] (of ankle bound) | velocity error [m/s] | tuned |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for mode in modes:
        rows = [r for r in runs if r["spec"]["mode"] == mode]
        if not rows:
            continue
        reached = [steps_to(r["curve"], LEVEL) for r in rows]
        hits = [x for x in reached if x is not None]
        steps = (
            f"{np.median([s for s, _ in hits]) / 1e3:.0f}k ({len(hits)}/{len(rows)})" if hits else f"- (0/{len(rows)})"
        )
        clock = f"{np.median([t for _, t in hits]) / 60:.1f} min" if hits else "-"
        survival = _fmt(*iqm_ci([r["final_survival"] for r in rows]), pct=True)
        ret = _fmt(*iqm_ci([r["final_return"] for r in rows]))
        push = (f"{np.mean([r['push_impulse'] for r in rows]):.1f} ({np.mean([r['push_fraction'] for r in rows]):.2f})"
                if "push_impulse" in rows[0] else "-")  # fmt: skip
        velocity = f"{np.mean([r['velocity_error'] for r in rows]):.3f}" if "velocity_error" in rows[0] else "-"
        tuned = "yes" if rows[0]["spec"].get("tuned") else "hand-set"
        lines.append(f"| {rows[0]['spec']['algo'].upper()} {mode} | {steps} | {clock} | {survival} | {ret} | {push} | "
                     f"{velocity} | {tuned} |")  # fmt: skip
    if scripted:
        push = (f"{scripted['push_impulse']:.1f} ({scripted['push_fraction']:.2f})"
                if "push_impulse" in scripted else "-")  # fmt: skip
        velocity = f"{scripted['velocity_error']:.3f}" if "velocity_error" in scripted else "-"
        survival, ret = f"{scripted['final_survival']:.0%}", f"{scripted['final_return']:.3g}"
        lines.append(f"| scripted | - | - | {survival} | {ret} | {push} | {velocity} | - |")
    return "\n".join(lines)


def plot_curves(runs: list[dict], modes: Sequence[str], path: Path, title: str, scripted: dict | None) -> Path:
    """Survival against env steps and against training wall-clock, per mode: the IQM over seeds
    with its bootstrap 95 % band."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for i, mode in enumerate(modes):
        rows = [r for r in runs if r["spec"]["mode"] == mode and r["curve"]]
        if not rows:
            continue
        n = min(len(r["curve"]) for r in rows)
        survival = np.array([[p["survival"] for p in r["curve"][:n]] for r in rows])
        steps = np.array([p["steps"] for p in rows[0]["curve"][:n]])
        clock = np.median([[p["train_seconds"] for p in r["curve"][:n]] for r in rows], axis=0) / 60
        stats = np.array([iqm_ci(survival[:, k], reps=500) for k in range(n)])
        for ax, x in zip(axes, (steps, clock), strict=True):
            ax.plot(x, stats[:, 0], color=f"C{i}", label=mode)
            ax.fill_between(x, stats[:, 1], stats[:, 2], color=f"C{i}", alpha=0.2)
    for ax, label in zip(axes, ("env steps", "training wall-clock [min] (median over seeds)"), strict=True):
        if scripted:
            ax.axhline(scripted["final_survival"], color="k", ls="--", lw=1, label="scripted")
        ax.axhline(LEVEL, color="0.7", lw=0.8)
        ax.set_xlabel(label)
    axes[0].set_ylabel("survival (IQM over seeds, 95 % CI)")
    axes[0].set_ylim(-0.05, 1.05)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def best_trial(trials: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """A study's best trial: the highest last ``score`` among the trials that ran their whole
    budget (the most evaluations, ``training_iteration``; one the median rule stopped early is out,
    as Optuna leaves pruned trials out of its best). Never the best intermediate evaluation: an
    untrained policy can score well early (zero pd action holds the pose) and fall later."""
    evaluations = max(int(t["training_iteration"]) for t in trials)
    return max((t for t in trials if int(t["training_iteration"]) == evaluations), key=lambda t: float(t["score"]))


def tuning_table(out: Path) -> str:
    """Markdown table of the tuning studies under ``out/tuning``: per study the trials, how many the
    median rule stopped early, the best trial's (:func:`best_trial`) final survival and return and
    its main settings."""
    lines = [
        "| study | trials (stopped early) | best: survival | return | learning rate | log_std_init | width |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for path in sorted((Path(out) / "tuning").glob("*_trials.csv")):
        with path.open() as f:
            trials = list(csv.DictReader(f))
        if not trials:
            continue
        # A trial the rule stopped has fewer evaluations than one that ran its budget (the steps
        # themselves differ by the rounding of the budget to whole rollouts).
        evaluations = max(int(t["training_iteration"]) for t in trials)
        stopped = sum(int(t["training_iteration"]) < evaluations for t in trials)
        best = best_trial(trials)
        lines.append(
            f"| {path.name.removesuffix('_trials.csv')} | {len(trials)} ({stopped}) | {float(best['survival']):.0%} | "
            f"{float(best['return']):.0f} | {float(best['config/learning_rate']):.2g} | "
            f"{float(best['config/log_std_init']):.2f} | {best['config/net_width']} |"
        )
    return "\n".join(lines) if len(lines) > 2 else ""


def report(blocks: Sequence[tuple[str, str]], modes: Sequence[str], robot: str, out: Path) -> str:
    """``OUT/results.md`` and one plot per (task, algorithm) block; returns the markdown."""
    out = Path(out)
    runs = [r for r in load_runs(out) if r["spec"]["robot"] == robot]
    sections = []
    for env, algo in blocks:
        rows = [r for r in runs if r["spec"]["env"] == env and r["spec"]["algo"] == algo]
        if not rows:
            continue
        name = f"{env.split('/')[-1]}_{algo}"
        scripted_path = out / "scripted" / f"{env.split('/')[-1]}_{robot}.json"
        scripted = json.loads(scripted_path.read_text()) if scripted_path.exists() else None
        seeds = len({r["spec"]["seed"] for r in rows})
        steps = rows[0]["spec"]["timesteps"]
        title = f"{env} ({robot}): {algo.upper()}, {steps // 1000}k steps x {seeds} seed(s)"
        plot_curves(rows, modes, out / f"{name}.png", title, scripted)
        sections.append(f"### {title}\n\n{block_table(rows, scripted, modes)}\n\n{LEGEND}\n\n![{name}]({name}.png)\n")
    tuning = tuning_table(out)
    if tuning:
        sections.append(
            "### Tuning studies (equal budget per mode; the best trial: the highest last evaluation among "
            f"those that ran their budget)\n\n{tuning}\n"
        )
    text = "\n".join(sections) if sections else "No finished runs or studies yet.\n"
    (out / "results.md").write_text(text)
    return text
