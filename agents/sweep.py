"""Ray as the action-space benchmark's engine: tuning studies as Ray Tune trials, final runs as Ray
tasks, on this machine (``ray.init()``, no set-up) or a cluster (``address``).

- :func:`tune_study`: one (task, action mode, algorithm) study: Optuna's TPE sampler through Ray
  Tune's ``OptunaSearch``, the median stopping rule on the survival curve (a trial whose survival
  falls below the median of the others at the same step is stopped: Optuna's median pruner), the
  search space of ``hyperparams/search_space.yml``; every trial the same steps. Its state lives in
  ``out`` (Ray Tune's experiment folder): a killed study resumes where it stopped. TPE draws its
  first 10 trials at random (Optuna's startup), from the same sampler seed in every study: a study
  of at most 10 trials tries every mode on the same random settings, a paired comparison.
- :func:`run_all`: the seeded runs, one Ray task each (one CPU, one env, one torch thread); a run
  whose ``result.json`` exists is never redone, so a killed sweep resumes. The workers send their
  result and files back, so no shared file system is needed on a cluster.

Ray is the ``sweep`` extra (``pip install -e ".[sweep]"``); nothing else in the project imports
this module.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import yaml

from agents.experiment import RunSpec, train_run
from agents.report import best_trial
from agents.sb3 import HYPERPARAMS_DIR
from dbfc_gym.errors import ConfigurationError

SEARCH_SPACE = HYPERPARAMS_DIR / "search_space.yml"
TUNED = HYPERPARAMS_DIR / "tuned.yml"
"""The best setting of every finished study: {algo: {env id: {action mode: hyperparameters}}}."""


def connect(address: str | None = None, num_cpus: int | None = None) -> None:
    """``ray.init()`` on this machine (``num_cpus`` of it), or join the cluster at ``address``."""
    import ray

    if ray.is_initialized():
        return
    if address:
        ray.init(address=address, log_to_driver=False)
    else:
        ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)


# ------------------------------------------------------------------------------------ tuning
def search_space(algo: str, path: Path = SEARCH_SPACE) -> dict[str, Any]:
    """The Ray Tune search space of ``algo`` from its YAML description."""
    from ray import tune

    makers = {"loguniform": tune.loguniform, "uniform": tune.uniform, "choice": tune.choice}
    table = yaml.safe_load(Path(path).read_text())[algo]
    space = {}
    for name, description in table.items():
        ((kind, values),) = description.items()
        space[name] = makers[kind](values) if kind == "choice" else makers[kind](*values)
    return space


def hyperparams_of(algo: str, sample: dict[str, Any], base: dict[str, Any]) -> dict[str, Any]:
    """Zoo-style hyperparameters: ``base`` with a sample of the search space (``net_width`` and
    ``log_std_init`` into policy_kwargs), one env (as every trial and run of the benchmark trains:
    a rollout of ``n_steps`` means the same with ``train.py``)."""
    sample = dict(sample)
    width = int(sample.pop("net_width", 128))
    log_std = float(sample.pop("log_std_init", -1.0))
    net = f"dict(pi=[{width}, {width}], vf=[{width}, {width}])" if algo == "ppo" else f"[{width}, {width}]"
    if algo == "sac":
        sample["gradient_steps"] = sample.get("train_freq", 1)
    return {**base, **sample, "n_envs": 1, "policy_kwargs": f"dict(net_arch={net}, log_std_init={log_std})"}


def tune_study(
    spec: RunSpec,
    n_trials: int,
    out: Path,
    seed: int = 0,
    grace: int = 2,
    concurrency: int | None = None,
    tuned: Path = TUNED,
) -> dict[str, Any]:
    """Tune ``spec``'s algorithm for its task and mode (module docstring): ``n_trials`` trials of
    ``spec.timesteps`` steps each, the median rule after ``grace`` evaluations. Returns the best
    hyperparameters; writes ``<study>_trials.csv`` to ``out`` and the best into ``tuned``."""
    import optuna
    from ray import tune
    from ray.tune.schedulers import MedianStoppingRule
    from ray.tune.search import ConcurrencyLimiter
    from ray.tune.search.optuna import OptunaSearch

    out = Path(out).resolve()
    base = dict(spec.hyperparams)
    trial_spec = replace(spec, video=False, directions=0, final_episodes=1)

    def trainable(config: dict[str, Any]) -> None:
        run = replace(trial_spec, hyperparams=hyperparams_of(spec.algo, config, base))
        train_run(run, None, report=lambda point: tune.report(_score(point)))

    trainable = tune.with_resources(trainable, {"cpu": 1})
    name = spec.name.rsplit("_s", 1)[0]
    if tune.Tuner.can_restore(str(out / name)):
        tuner = tune.Tuner.restore(str(out / name), trainable, resume_errored=True, restart_errored=True)
    else:
        searcher = OptunaSearch(metric="score", mode="max", sampler=optuna.samplers.TPESampler(seed=seed))
        if concurrency:
            searcher = ConcurrencyLimiter(searcher, max_concurrent=concurrency)
        # An infinite min_time_slice: a trial with too few others to compare against keeps running
        # instead of pausing (Ray's last-pause time starts at -inf), since a paused function
        # trainable without checkpoints restarts from zero.
        scheduler = MedianStoppingRule(
            time_attr="steps",
            metric="score",
            mode="max",
            grace_period=grace * spec.eval_every,
            min_samples_required=2,
            min_time_slice=math.inf,
        )
        tuner = tune.Tuner(
            trainable,
            param_space=search_space(spec.algo),
            tune_config=tune.TuneConfig(search_alg=searcher, scheduler=scheduler, num_samples=n_trials),
            run_config=tune.RunConfig(name=name, storage_path=str(out), verbose=0),
        )
    results = tuner.fit()
    table = results.get_dataframe()
    table.to_csv(out / f"{name}_trials.csv", index=False)
    trials = [{**r.metrics, "config": r.config} for r in results if r.metrics]
    best = best_trial(trials)
    hyperparams = hyperparams_of(spec.algo, best["config"], base)
    record_tuned(spec.algo, spec.env, spec.mode, hyperparams, tuned)
    return hyperparams


def _score(point: dict[str, float]) -> dict[str, float]:
    """What a trial reports: survival first, the return breaking ties (it is ~1e3 per episode)."""
    return {**point, "score": point["survival"] + point["return"] / 1e4}


def record_tuned(algo: str, env: str, mode: str, hyperparams: dict[str, Any], path: Path = TUNED) -> None:
    """Store a study's best setting in ``path`` ({algo: {env: {mode: hyperparameters}}})."""
    table = yaml.safe_load(path.read_text()) if path.exists() else {}
    table = table or {}
    table.setdefault(algo, {}).setdefault(env, {})[mode] = hyperparams
    path.write_text(yaml.safe_dump(table, sort_keys=True))


def tuned_hyperparams(algo: str, env: str, mode: str, path: Path = TUNED) -> dict[str, Any] | None:
    """The stored best setting, or None if that study has not finished."""
    if not path.exists():
        return None
    return ((yaml.safe_load(path.read_text()) or {}).get(algo, {}).get(env, {}) or {}).get(mode)


# -------------------------------------------------------------------------------------- runs
def _remote_run(spec_fields: dict[str, Any]) -> tuple[dict, dict[str, bytes]]:
    """A Ray task: train one run in a scratch folder, hand back its result and files."""
    scratch = Path(tempfile.mkdtemp(prefix="dbfc_run_"))
    try:
        result = train_run(RunSpec(**spec_fields), scratch)
        files = {p.name: p.read_bytes() for p in scratch.iterdir() if p.is_file()}
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return result, files


def run_all(specs: Sequence[RunSpec], out: Path, on_done: Callable[[RunSpec, dict], None] | None = None) -> list[dict]:
    """Every run of ``specs`` whose ``out/<name>/result.json`` does not exist yet, as Ray tasks;
    each finished run's files are written as soon as it returns. Returns all results.

    Raises:
        ConfigurationError: a finished run in ``out`` was made with another spec (budget, setting,
            evaluation) than asked for now: resuming would mix the two silently.
    """
    import ray

    out = Path(out)
    todo = []
    for spec in specs:
        path = out / spec.name / "result.json"
        if not path.exists():
            todo.append(spec)
            continue
        stored, wanted = json.loads(path.read_text())["spec"], json.loads(json.dumps(asdict(spec)))
        if stored != wanted:
            changed = sorted(k for k in wanted.keys() | stored.keys() if stored.get(k) != wanted.get(k))
            raise ConfigurationError(
                f"{path} was run with other {', '.join(changed)} than asked for now; "
                "use another output folder or remove that run"
            )
    remote = ray.remote(num_cpus=1)(_remote_run)
    pending = {remote.remote(asdict(spec)): spec for spec in todo}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        spec = pending.pop(done[0])
        result, files = ray.get(done[0])
        folder = out / spec.name
        folder.mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            if name != "result.json":
                (folder / name).write_bytes(data)
        # result.json last: its presence marks the run finished (a kill in between redoes it).
        (folder / "result.json").write_text(json.dumps(result, indent=2))
        if on_done is not None:
            on_done(spec, result)
    return [json.loads((out / s.name / "result.json").read_text()) for s in specs]
