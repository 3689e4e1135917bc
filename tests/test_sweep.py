"""The action-space benchmark on a local Ray (2 CPUs): a 3-trial x 3k-step tuning study and a sweep of
seeded runs end to end, and a sweep killed mid-way that resumes without redoing a finished run."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("ray", reason="the sweep extra is not installed")

from agents.experiment import steps_to
from agents.report import best_trial, iqm_ci

ROOT = Path(__file__).resolve().parents[1]
BENCHMARK = [sys.executable, str(ROOT / "benchmarks" / "action_space.py")]
COMMON = ["--plan", "test", "--modes", "dbfc", "--num-cpus", "2", "--no-save-hyperparams"]


def _run(command: str, out: Path, **kwargs) -> subprocess.Popen:
    env = {**os.environ, "MUJOCO_GL": "egl", "RAY_DEDUP_LOGS": "0"}
    return subprocess.Popen([*BENCHMARK, command, *COMMON, "--out", str(out)], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kwargs)  # fmt: skip


def test_tuning_and_sweep_end_to_end_and_resume_after_a_kill(tmp_path: Path) -> None:
    out = tmp_path / "benchmark"
    tuning = _run("tune", out)
    log, _ = tuning.communicate(timeout=600)
    assert tuning.returncode == 0, log
    tuned = yaml.safe_load((out / "tuned.yml").read_text())
    setting = tuned["ppo"]["dbfc_gym/Balance-v0"]["dbfc"]
    assert "learning_rate" in setting and "log_std_init" in setting["policy_kwargs"]
    trials = (out / "tuning" / "Balance-v0_humanoid_ppo_dbfc_trials.csv").read_text().splitlines()
    assert len(trials) == 1 + 3  # header + the three trials
    with (out / "tuning" / "Balance-v0_humanoid_ppo_dbfc_trials.csv").open() as f:
        best = best_trial(list(csv.DictReader(f)))
    assert setting["learning_rate"] == pytest.approx(float(best["config/learning_rate"]), rel=1e-12)
    # 3 trials on 2 CPUs, the median rule from 2048 steps: no trial is paused and restarted from zero.
    for progress in (out / "tuning" / "Balance-v0_humanoid_ppo_dbfc").glob("*/progress.csv"):
        steps = [int(line.split(",")[0]) for line in progress.read_text().splitlines()[1:]]
        assert steps == sorted(set(steps)), (progress.parent.name, steps)

    # The sweep: 3 runs on 2 CPUs; killed once the first run has finished, then resumed.
    runs = out / "runs"
    sweep = _run("run", out, start_new_session=True)
    deadline = time.time() + 600
    while not list(runs.glob("*/result.json")):
        assert sweep.poll() is None and time.time() < deadline, sweep.communicate()[0]
        time.sleep(0.5)
    os.killpg(sweep.pid, signal.SIGKILL)  # the driver and its Ray workers
    sweep.wait()
    finished = {p.parent.name: p.stat().st_mtime_ns for p in runs.glob("*/result.json")}
    assert 1 <= len(finished) < 3
    resumed = _run("run", out)
    log, _ = resumed.communicate(timeout=600)
    assert resumed.returncode == 0, log
    results = sorted(runs.glob("*/result.json"))
    assert len(results) == 3
    for path in results:
        if path.parent.name in finished:  # not redone
            assert path.stat().st_mtime_ns == finished[path.parent.name]
        result = json.loads(path.read_text())
        assert result["spec"]["tuned"] and result["curve"] and result["train_seconds"] > 0
        assert (path.parent / "model.zip").exists() and (path.parent / "model_vecnormalize.pkl").exists()
    text = (out / "results.md").read_text()
    assert "PPO dbfc" in text
    assert "| Balance-v0_humanoid_ppo_dbfc | 3 (" in text  # the tuning study's row


def test_the_best_trial_ran_its_budget_and_is_judged_by_its_last_evaluation() -> None:
    trials = [
        {"trial": "stopped early, best score", "training_iteration": 2, "score": 1.09},
        {"trial": "stood early, fell at the end", "training_iteration": 4, "score": 0.03},
        {"trial": "stands at the end", "training_iteration": 4, "score": 1.05},
    ]
    assert best_trial(trials)["trial"] == "stands at the end"
    assert best_trial(trials[:1])["trial"] == "stopped early, best score"  # all stopped: the best of them


def test_the_iqm_interval_is_the_same_in_every_report() -> None:
    """rliable resamples with numpy's global generator: whatever state a report leaves it in, the
    same scores give the same interval, and the caller's generator is left as it was."""
    scores = [0.0, 0.2, 0.6, 1.0, 1.0]
    np.random.seed(1)  # noqa: NPY002 (the generator rliable reads)
    first = iqm_ci(scores, reps=200)
    np.random.seed(2)  # noqa: NPY002
    after = np.random.get_state()[1].copy()  # noqa: NPY002
    assert iqm_ci(scores, reps=200) == first
    np.testing.assert_array_equal(np.random.get_state()[1], after)  # noqa: NPY002
    assert first[1] < first[0] < first[2]


def test_steps_to_a_level_counts_from_where_survival_stays_above_it() -> None:
    curve = [
        {"steps": k * 10, "survival": s, "train_seconds": float(k)} for k, s in enumerate([1.0, 1.0, 0.4, 0.9, 1.0], 1)
    ]
    assert steps_to(curve, 0.9) == (40, 4.0)  # not the first evaluation: it fell below again
    assert steps_to(curve[:3], 0.9) is None  # ends below
    assert steps_to(curve[:2], 0.9) == (10, 1.0)


def test_a_finished_run_of_another_spec_is_not_taken_for_the_one_asked(tmp_path: Path) -> None:
    from agents.experiment import RunSpec
    from agents.sweep import run_all
    from dbfc_gym.errors import ConfigurationError

    spec = RunSpec("dbfc_gym/Balance-v0", "dbfc", "ppo", 0, 2048, {"learning_rate": 3e-4})
    folder = tmp_path / spec.name
    folder.mkdir()
    (folder / "result.json").write_text(json.dumps({"spec": asdict(spec), "curve": []}))
    assert run_all([spec], tmp_path) == [{"spec": json.loads(json.dumps(asdict(spec))), "curve": []}]
    with pytest.raises(ConfigurationError, match="timesteps"):
        run_all([replace(spec, timesteps=4096)], tmp_path)
