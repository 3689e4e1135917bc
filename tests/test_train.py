"""train.py end to end on a tiny budget: train, save, reload, evaluate, resume, interrupt."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.callbacks import BaseCallback

import train
from agents.evaluate import evaluate, policy_factory, summarize
from agents.sb3 import ALGOS, TrainedPolicy, build_model, load_hyperparams, make_venv, run_config, vecnormalize_path
from dbfc_gym._registration import ENV_IDS

ROOT = Path(__file__).resolve().parent.parent
TINY = {
    "n_timesteps": 512,
    "n_envs": 1,
    "normalize": True,
    "policy": "MlpPolicy",
    "n_steps": 128,
    "batch_size": 64,
    "n_epochs": 2,
    "policy_kwargs": "dict(net_arch=[32, 32])",
    "env_kwargs": {"max_episode_steps": 60},
}


@pytest.fixture
def config(tmp_path: Path) -> Path:
    path = tmp_path / "ppo.yml"
    path.write_text(yaml.safe_dump({"dbfc_gym/Balance-v0": TINY}))
    return path


def _args(config: Path, out: Path, *extra: str):
    return train.parse_args(
        ["--config", str(config), "--out", str(out), "--checkpoint-every", "256", "--eval-episodes", "1",
         "--no-video", "--no-progress", *extra]
    )  # fmt: skip


def test_train_save_reload_evaluate_resume(config: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = train.train(_args(config, tmp_path / "run"))
    final = run / "final_model.zip"
    assert final.exists() and vecnormalize_path(final).exists()
    report = json.loads((run / "eval" / "report.json").read_text())
    assert report["summary"]["episodes"] == 1 and (run / "eval" / "evaluation.png").exists()
    assert json.loads((run / "run.json").read_text())["action_mode"] == "dbfc_residual"
    assert any((run / "tb").rglob("events.out.tfevents*"))

    policy = TrainedPolicy.load(final)
    assert policy.vecnormalize is not None
    obs = np.zeros(policy.model.observation_space.shape, dtype=np.float32)
    a1, _ = policy.predict(obs)
    a2, _ = TrainedPolicy.load(final).predict(obs)
    np.testing.assert_array_equal(a1, a2)  # the reloaded model acts identically (deterministic)
    results = evaluate(
        "dbfc_gym/Balance-v0", policy_factory(str(final)), 2, 5, {"max_episode_steps": 30}, progress=False
    )
    assert summarize(results)["episodes"] == 2

    checkpoint = run / "checkpoints" / "model_256_steps.zip"
    assert checkpoint.exists() and vecnormalize_path(checkpoint).exists()
    # A checkpoint is evaluated in its run's env (run.json is one folder up from it).
    assert run_config(checkpoint) == run_config(final) == json.loads((run / "run.json").read_text())
    capsys.readouterr()
    resumed = train.train(_args(config, tmp_path / "ignored", "--resume", str(checkpoint), "--timesteps", "768"))
    assert resumed == run
    assert TrainedPolicy.load(run / "final_model.zip").model.num_timesteps >= 768
    # The rate counts this run's steps, not the checkpoint's too.
    assert "trained 512 steps (256 -> 768)" in capsys.readouterr().out


class _InterruptAt(BaseCallback):
    def __init__(self, step: int) -> None:
        super().__init__()
        self.step = step

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.step:
            raise KeyboardInterrupt
        return True


def test_interrupt_leaves_a_resumable_checkpoint(config: Path, tmp_path: Path) -> None:
    with pytest.raises(KeyboardInterrupt):
        train.train(_args(config, tmp_path / "run"), callbacks=(_InterruptAt(200),))
    interrupted = tmp_path / "run" / "checkpoints" / "interrupted.zip"
    assert interrupted.exists() and vecnormalize_path(interrupted).exists()
    assert not (tmp_path / "run" / "final_model.zip").exists()
    model = TrainedPolicy.load(interrupted).model
    assert 200 <= model.num_timesteps < 512
    run = train.train(_args(config, tmp_path / "ignored", "--resume", str(interrupted), "--timesteps", "512"))
    assert TrainedPolicy.load(run / "final_model.zip").model.num_timesteps >= 512


def test_sigint_on_the_cli_saves_a_checkpoint(config: Path, tmp_path: Path) -> None:
    """A real Ctrl-C (SIGINT) to `python train.py` mid-training: exit 130 and a loadable checkpoint."""
    out = tmp_path / "run"
    cmd = [sys.executable, str(ROOT / "train.py"), "--config", str(config), "--out", str(out), "--timesteps", "100000",
           "--checkpoint-every", "128", "--no-video", "--no-progress"]  # fmt: skip
    # Started with SIGINT ignored, as `nohup python train.py &` from a script starts it: the
    # signal must still reach train.py's handler.
    ignore_sigint = lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)  # noqa: E731
    proc = subprocess.Popen(cmd, cwd=ROOT, env={**os.environ, "PYTHONUNBUFFERED": "1"}, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, preexec_fn=ignore_sigint)  # fmt: skip
    try:
        deadline = time.time() + 120
        while not list((out / "checkpoints").glob("model_*_steps.zip")) and time.time() < deadline:
            time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        output = proc.communicate(timeout=60)[0].decode(errors="replace")
        assert proc.returncode == 130, output[-3000:]  # what train.py printed, to see why
    finally:
        proc.kill()  # never leave a training process behind (a no-op once it has exited)
    assert TrainedPolicy.load(out / "checkpoints" / "interrupted.zip").model.num_timesteps >= 128


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_every_env_has_hyperparameters_for_every_algorithm(algo: str) -> None:
    for env_id in ENV_IDS:
        hyperparams = load_hyperparams(algo, env_id)
        assert hyperparams["n_timesteps"] > 0 and hyperparams["policy"] == "MlpPolicy", env_id


@pytest.mark.parametrize("algo", sorted(ALGOS))
def test_zero_initial_action_starts_the_residual_at_the_scripted_controller(algo: str) -> None:
    """``zero_initial_action: true``: the fresh model's deterministic action is exactly 0 (in
    ``dbfc_residual``, the scripted controller) whatever the observation; without it, it is not."""
    venv = make_venv("dbfc_gym/Balance-v0", 1, 0, {"max_episode_steps": 20}, subprocess=False)
    hyperparams = {**load_hyperparams(algo, "dbfc_gym/Balance-v0"), "policy_kwargs": "dict(net_arch=[16, 16])"}
    obs = np.random.default_rng(0).normal(size=(4, *venv.observation_space.shape)).astype(np.float32)
    for zero in (True, False):
        model = build_model(algo, venv, {**hyperparams, "zero_initial_action": zero}, 0, None)
        action, _ = model.predict(obs, deterministic=True)
        assert np.all(action == 0.0) == zero, algo
    venv.close()


def test_a_model_without_tensorboard_log_writes_no_logger_folder(tmp_path: Path, monkeypatch) -> None:
    """SB3 opens a logger folder under the temp directory at every learn() unless given a logger:
    build_model gives one that writes nothing (sweeps train hundreds of runs)."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    venv = make_venv("dbfc_gym/Balance-v0", 1, 0, {"max_episode_steps": 20}, subprocess=False)
    model = build_model("ppo", venv, {**TINY}, 0, None)
    model.learn(64)
    venv.close()
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith("SB3-")] == []


def test_critic_warmup_trains_the_value_function_alone_first() -> None:
    """``critic_warmup_steps``: PPO's actor (layers, head, log std) stays as built over the warm-up
    while the critic learns; after it both train."""
    import torch

    from agents.sb3 import CriticWarmup

    venv = make_venv("dbfc_gym/Balance-v0", 1, 0, {"max_episode_steps": 40}, subprocess=False)
    hyperparams = {**TINY, "zero_initial_action": True}
    model = build_model("ppo", venv, hyperparams, 0, None)
    policy = model.policy

    def actor() -> list[torch.Tensor]:
        parts = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]
        return [p.detach().clone() for p in parts]

    def critic() -> list[torch.Tensor]:
        parts = [*policy.mlp_extractor.value_net.parameters(), *policy.value_net.parameters()]
        return [p.detach().clone() for p in parts]

    actor0, critic0 = actor(), critic()
    warmup = CriticWarmup(256)
    model.learn(256, callback=warmup)
    assert all(torch.equal(a, b) for a, b in zip(actor(), actor0, strict=True))
    assert not all(torch.equal(a, b) for a, b in zip(critic(), critic0, strict=True))
    model.learn(256, callback=warmup, reset_num_timesteps=False)
    assert not warmup.frozen
    assert not all(torch.equal(a, b) for a, b in zip(actor(), actor0, strict=True))
    venv.close()


def test_critic_warmup_freezes_sac_actor_while_its_q_networks_learn() -> None:
    """The same warm-up for SAC: its actor network stays as built (the zero-initialised residual
    the stepper is) while the Q networks learn from the replay buffer; after it both train."""
    import torch

    from agents.sb3 import CriticWarmup

    venv = make_venv("dbfc_gym/Balance-v0", 1, 0, {"max_episode_steps": 40}, subprocess=False)
    hyperparams = {"normalize": True, "policy": "MlpPolicy", "zero_initial_action": True, "learning_starts": 32,
                   "batch_size": 32, "buffer_size": 1000, "ent_coef": 0.001,
                   "policy_kwargs": "dict(net_arch=[32, 32])"}  # fmt: skip
    model = build_model("sac", venv, hyperparams, 0, None)

    def snapshot(module: torch.nn.Module) -> list[torch.Tensor]:
        return [p.detach().clone() for p in module.parameters()]

    actor0, critic0 = snapshot(model.actor), snapshot(model.critic)
    warmup = CriticWarmup(96)
    model.learn(96, callback=warmup)
    assert all(torch.equal(a, b) for a, b in zip(snapshot(model.actor), actor0, strict=True))
    assert not all(torch.equal(a, b) for a, b in zip(snapshot(model.critic), critic0, strict=True))
    model.learn(32, callback=warmup, reset_num_timesteps=False)
    assert not warmup.frozen
    assert not all(torch.equal(a, b) for a, b in zip(snapshot(model.actor), actor0, strict=True))
    venv.close()
