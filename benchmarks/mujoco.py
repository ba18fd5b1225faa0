"""
GSAC against SAC on MuJoCo locomotion: a resumable multi-seed benchmark.

A job is one (env, arm, seed) run. Arms: ``sac`` (stock SAC), ``gsac_d1`` and ``gsac_d2`` (GSAC with
delay 1 and 2), all with the hyperparameters of the package's rl-zoo files (``sac.yml`` /
``gsac.yml``) so the arms differ by the delay alone. Every run is built by rl-zoo's
``ExperimentManager``, the code path of ``sb3-delayed train``, with an ``EvalCallback`` (every
``--eval-freq`` steps, ``--eval-episodes`` deterministic episodes) whose after-evaluation hook
checkpoints model + replay buffer and writes the evaluation history atomically.

Resume: a killed run restarts from its newest complete checkpoint; the evaluation history is
truncated to that checkpoint, so it continues without gap or duplicate. A run whose history reaches
the requested budget is skipped; raising the budget later extends it from its final checkpoint.
``--steps 50000 100000`` runs every job to 50k first, then every job to 100k.

Example (the sweep of the README)::

    nice -n 10 python benchmarks/mujoco.py --envs Hopper-v5 Walker2d-v5 HalfCheetah-v5 \\
        --arms sac gsac_d1 gsac_d2 --seeds 0 1 2 --steps 50000 100000 --workers 1

    python benchmarks/mujoco.py ... --launcher ray --address auto     # same sweep on a Ray cluster
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    # run as a script: the script's folder must not shadow the ``mujoco`` package with this file, and
    # the ``benchmarks`` folder is imported as a package from the repository root
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from benchmarks._common import (  # noqa: E402
    ARM_OPTIONS,
    ARMS,
    DEFAULT_ENVS,
    EvalHistory,
    atomic_write_json,
    atomic_write_text,
    checkpoint_root,
    format_row,
    load_replay_buffer,
    read_json,
    run_dir,
    save_replay_buffer,
)

REPO_ROOT = Path(__file__).resolve().parent.parent
#: A resumed run reseeds its RNGs with ``seed + RESUME_SEED_STRIDE * n_resumes`` so that it does not
#: replay the exploration noise and env resets of its first segment.
RESUME_SEED_STRIDE = 1_000_003
#: Keys that may differ between ``sac.yml`` and ``gsac.yml`` for the same env (they only exist for GSAC).
GSAC_ONLY_KEYS = frozenset(
    {"delay", "gammas", "delay_weights", "delayed_update_ratio", "critic_layout", "normalize_levels",
     "entropy_scale", "terminal_targets"}
)  # fmt: skip


@dataclass
class Job:
    """One (env, arm, seed) run trained up to ``n_timesteps``."""

    env_id: str
    arm: str
    seed: int
    n_timesteps: int
    results_dir: str
    hyperparams_dir: str
    eval_freq: int = 5_000
    eval_episodes: int = 10
    checkpoint_freq: int = 5_000
    overrides: dict[str, Any] = field(default_factory=dict)
    device: str = "cpu"
    n_threads: int = 1
    verbose: int = 0

    @property
    def name(self) -> str:
        return f"{self.env_id}/{self.arm}/seed_{self.seed}"

    def validate(self) -> None:
        if self.arm not in ARMS:
            raise ValueError(f"arm must be one of {sorted(ARMS)}, got {self.arm!r}")
        for key in ("n_timesteps", "eval_freq", "eval_episodes", "checkpoint_freq"):
            if int(getattr(self, key)) <= 0:
                raise ValueError(f"{key} must be positive, got {getattr(self, key)}")
        if self.checkpoint_freq % self.eval_freq != 0:
            raise ValueError(
                f"checkpoint_freq ({self.checkpoint_freq}) must be a multiple of "
                f"eval_freq ({self.eval_freq}): "
                "checkpoints are taken right after an evaluation"
            )
        if self.n_timesteps % self.eval_freq != 0:
            raise ValueError(
                f"n_timesteps ({self.n_timesteps}) must be a multiple of eval_freq ({self.eval_freq})"
            )


# ----------------------------------------------------------------------------------------------
# rl-zoo wiring
# ----------------------------------------------------------------------------------------------
def register_zoo_algorithms() -> None:
    """Make ``gsac`` known to rl-zoo, as ``sb3-delayed train`` does."""
    from sb3_delayed.zoo import register_algorithms

    register_algorithms()


def default_hyperparams_dir(conf: str = "paper") -> Path:
    """The package's rl-zoo hyperparameter folder: ``paper`` settings or the ``default`` (zoo-tuned) ones."""
    from sb3_delayed.zoo import hyperparams_dir

    if conf not in ("paper", "default"):
        raise ValueError(f"conf must be 'paper' or 'default', got {conf!r}")
    return hyperparams_dir() / "paper" if conf == "paper" else hyperparams_dir()


def load_env_hyperparams(config: Path, env_id: str) -> dict[str, Any]:
    """The hyperparameters of ``env_id`` in an rl-zoo yaml file (``default`` entry as fallback)."""
    import yaml

    with open(config) as handle:
        table = yaml.safe_load(handle)
    if env_id in table:
        return dict(table[env_id])
    if "default" in table:
        return dict(table["default"])
    raise ValueError(f"no hyperparameters for env_id={env_id!r} in {config}")


def arm_hyperparams(job: Job) -> tuple[str, Path, dict[str, Any], dict[str, Any]]:
    """
    rl-zoo algorithm, config file and hyperparameter overrides of a job's arm, plus the differences
    between the SAC and GSAC settings of the env other than the delay (empty when they match).
    """
    algo, delay = ARMS[job.arm]
    hyperparams_dir = Path(job.hyperparams_dir)
    config = hyperparams_dir / f"{algo}.yml"
    if not config.is_file():
        raise ValueError(f"hyperparams_dir {hyperparams_dir} has no {config.name}")
    overrides = {**ARM_OPTIONS.get(job.arm, {}), **job.overrides}
    if delay is not None:
        overrides["delay"] = delay
        gammas = load_env_hyperparams(config, job.env_id).get("gammas")
        if (
            gammas is not None and len(gammas) != delay + 1
        ):  # e.g. delay 2 from a D = 1 entry: repeat the last
            overrides.setdefault("gammas", [*gammas[: delay + 1], *[gammas[-1]] * (delay + 1 - len(gammas))])
    differences: dict[str, Any] = {}
    sac_config = hyperparams_dir / "sac.yml"
    gsac_config = hyperparams_dir / "gsac.yml"
    if sac_config.is_file() and gsac_config.is_file():
        try:
            sac = load_env_hyperparams(sac_config, job.env_id)
            gsac = load_env_hyperparams(gsac_config, job.env_id)
        except ValueError:
            sac, gsac = {}, {}
        for key in sorted((set(sac) | set(gsac)) - GSAC_ONLY_KEYS):
            if sac.get(key) != gsac.get(key):
                differences[key] = {"sac": sac.get(key), "gsac": gsac.get(key)}
    return algo, config, overrides, differences


def build_experiment(job: Job, algo: str, config: Path, overrides: dict, seed: int, trained_agent: str):
    """The ``ExperimentManager`` of ``sb3-delayed train`` for the job (its own evaluation and saving off)."""
    from sb3_delayed.zoo.experiment import DelayedExperimentManager

    zoo_args = argparse.Namespace(
        algo=algo, env=job.env_id, seed=seed, n_timesteps=job.n_timesteps, benchmark=job.name
    )
    return DelayedExperimentManager(
        zoo_args,
        algo,
        job.env_id,
        log_folder=str(checkpoint_root(job.results_dir, job.env_id, job.arm, job.seed) / "zoo"),
        n_timesteps=job.n_timesteps,
        eval_freq=-1,
        save_freq=-1,
        hyperparams=overrides,
        trained_agent=trained_agent,
        seed=seed,
        verbose=0,
        device=job.device,
        config=str(config),
    )


# ----------------------------------------------------------------------------------------------
# Checkpoints
# ----------------------------------------------------------------------------------------------
def latest_checkpoint(root: Path) -> tuple[Path, dict[str, Any]] | None:
    """Newest complete checkpoint under ``root`` (its ``state.json`` is written last), or ``None``."""
    best: tuple[Path, dict[str, Any]] | None = None
    for path in root.glob("ckpt_*"):
        state = read_json(path / "state.json")
        if state is None or not (path / "model.zip").is_file():
            continue
        if best is None or state["timesteps"] > best[1]["timesteps"]:
            best = (path, state)
    return best


def newest_checkpoints(
    results_dir: Path,
    envs: list[str] | None = None,
    arms: list[str] | None = None,
    seeds: list[int] | None = None,
):
    """Yield ``(env_id, arm, seed, checkpoint_folder)``: the newest complete checkpoint of every run (of
    the given envs, arms and seeds only, when given)."""
    for seed_dir in sorted(Path(results_dir).glob("models/*/*/seed_*")):
        env_id, arm, seed = (
            seed_dir.parent.parent.name,
            seed_dir.parent.name,
            int(seed_dir.name.removeprefix("seed_")),
        )
        if any(chosen is not None and value not in chosen for value, chosen in
               ((env_id, envs), (arm, arms), (seed, seeds))):  # fmt: skip
            continue
        newest = latest_checkpoint(seed_dir)
        if arm in ARMS and newest is not None:
            yield env_id, arm, seed, newest[0]


def load_checkpoint_model(arm: str, checkpoint: Path, device: str = "cpu"):
    """The model of a checkpoint folder (without its replay buffer), as SAC or GSAC by its arm."""
    from stable_baselines3 import SAC

    from sb3_delayed import GSAC

    return (SAC if ARMS[arm][0] == "sac" else GSAC).load(checkpoint / "model.zip", device=device)


def measure_checkpoints(results_dir: Path, measure, **choose: list | None) -> list[dict[str, Any]]:
    """
    Rows of ``measure(env_id, model, checkpoint_folder) -> [dict, ...]`` over the newest checkpoint of
    every run (of the ``envs``, ``arms`` and ``seeds`` given in ``choose``), each prefixed with env, arm,
    seed and checkpoint_steps (printed as they come).
    """
    rows = []
    for env_id, arm, seed, checkpoint in newest_checkpoints(results_dir, **choose):
        model = load_checkpoint_model(arm, checkpoint)
        steps = int(checkpoint.name.split("_")[1])
        head = {"env": env_id, "arm": arm, "seed": seed, "checkpoint_steps": steps}
        for result in measure(env_id, model, checkpoint):
            rows.append({**head, **result})
            print(format_row(rows[-1]), flush=True)
    if not rows:
        raise SystemExit(f"no checkpoint under {Path(results_dir) / 'models'}")
    return rows


def write_checkpoint(root: Path, model, env_name: str, state: dict[str, Any]) -> Path:
    """
    Write model, replay buffer (and VecNormalize statistics) into a temporary folder, ``state.json``
    last, rename it to ``ckpt_<steps>`` and delete the older checkpoints.
    """
    steps = int(state["timesteps"])
    final = root / f"ckpt_{steps:010d}"
    tmp = root / f".tmp_ckpt_{steps:010d}_{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    model.save(tmp / "model.zip")
    if getattr(model, "replay_buffer", None) is not None:
        save_replay_buffer(model.replay_buffer, tmp / "replay_buffer.npz")
    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is not None:  # where rl-zoo looks for it when continuing training
        (tmp / env_name).mkdir()
        vec_normalize.save(str(tmp / env_name / "vecnormalize.pkl"))
    atomic_write_json(tmp / "state.json", state)
    if final.exists():
        shutil.rmtree(final)
    os.replace(tmp, final)
    for old in root.iterdir():
        if old != final and (old.name.startswith("ckpt_") or old.name.startswith(".tmp_ckpt_")):
            shutil.rmtree(old, ignore_errors=True)
    return final


def _make_callbacks(job: Job, env_name: str, bookkeeping: dict[str, Any]):
    """
    ``(after_eval, checkpointer)``: the after-evaluation hook of the ``EvalCallback`` publishes the
    history and marks a checkpoint as due; ``checkpointer`` writes it at the end of the rollout, once
    SB3 has stored the step's transition in the replay buffer (during ``on_step`` it is not there yet).
    """
    from stable_baselines3.common.callbacks import BaseCallback

    class PublishAfterEval(BaseCallback):
        def _on_step(self) -> bool:
            eval_callback = self.parent
            wall = bookkeeping["wall_offset"] + time.monotonic() - bookkeeping["start"]
            bookkeeping["wall"].append(wall)
            history = EvalHistory(
                timesteps=list(eval_callback.evaluations_timesteps),
                results=[list(map(float, r)) for r in eval_callback.evaluations_results],
                ep_lengths=[list(map(int, n)) for n in eval_callback.evaluations_length],
                wall_time_s=list(bookkeeping["wall"]),
            )
            steps = self.num_timesteps
            if steps % job.checkpoint_freq == 0 or steps >= job.n_timesteps:
                bookkeeping["due"] = history
            history.save_csv(bookkeeping["run_dir"] / "evaluations.csv")
            if job.verbose:
                print(
                    f"[{job.name}] step {steps}: eval return {np.mean(history.results[-1]):.1f}", flush=True
                )
            return True

    class CheckpointAtRolloutEnd(BaseCallback):
        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            history = bookkeeping.pop("due", None)
            if history is None:
                return
            state = {
                "timesteps": int(self.model.num_timesteps),
                "evaluations": history.to_dict(),
                "wall_time_s": history.wall_time_s[-1],
                "resumes": bookkeeping["resumes"],
            }
            write_checkpoint(bookkeeping["ckpt_root"], self.model, env_name, state)
            bookkeeping["info"].update(timesteps=state["timesteps"], wall_time_s=state["wall_time_s"])
            atomic_write_json(bookkeeping["run_dir"] / "run.json", bookkeeping["info"])

    return PublishAfterEval(), CheckpointAtRolloutEnd()


# ----------------------------------------------------------------------------------------------
# One job
# ----------------------------------------------------------------------------------------------
def job_status(job: Job) -> str:
    """``done`` (history reaches the budget), ``partial`` (some evaluations exist) or ``new``."""
    info = read_json(run_dir(job.results_dir, job.env_id, job.arm, job.seed) / "run.json")
    if info is None:
        return "new"
    return "done" if info.get("timesteps", 0) >= job.n_timesteps else "partial"


def archive_orphaned_history(out_dir: Path) -> Path | None:
    """
    A history without a checkpoint (e.g. results copied to a machine without ``models/``) cannot be
    continued: the run restarts from scratch, and the old ``evaluations.csv`` / ``run.json`` are moved
    to ``restarted_<k>/`` rather than overwritten. Returns that folder, ``None`` if there was nothing.
    """
    history_path = out_dir / "evaluations.csv"
    if not history_path.is_file() or len(EvalHistory.load_csv(history_path)) == 0:
        return None
    files = [path for path in (history_path, out_dir / "run.json") if path.is_file()]
    k = 0
    while (out_dir / f"restarted_{k}").exists():
        k += 1
    archive = out_dir / f"restarted_{k}"
    archive.mkdir()
    for path in files:
        os.replace(path, archive / path.name)
    return archive


def run_job(job: Job) -> dict[str, Any]:
    """
    Train one (env, arm, seed) run to ``job.n_timesteps``, resuming from its newest checkpoint.

    :return: the run's ``run.json`` content, with ``evaluations`` (the history) added
    """
    job.validate()
    out_dir = run_dir(job.results_dir, job.env_id, job.arm, job.seed)
    ckpt_dir = checkpoint_root(job.results_dir, job.env_id, job.arm, job.seed)
    info_path = out_dir / "run.json"
    info = read_json(info_path) or {}
    if info.get("timesteps", 0) >= job.n_timesteps and (out_dir / "evaluations.csv").is_file():
        return {
            **info,
            "skipped": True,
            "evaluations": EvalHistory.load_csv(out_dir / "evaluations.csv").to_dict(),
        }
    if info and info.get("eval_freq", job.eval_freq) != job.eval_freq:
        raise ValueError(f"{job.name} was run with eval_freq={info['eval_freq']}, not {job.eval_freq}")

    import torch as th

    th.set_num_threads(job.n_threads)
    register_zoo_algorithms()
    algo, config, overrides, differences = arm_hyperparams(job)
    if differences:
        print(
            f"[{job.name}] warning: SAC and GSAC settings differ beyond the delay: {differences}", flush=True
        )

    checkpoint = latest_checkpoint(ckpt_dir) if ckpt_dir.is_dir() else None
    if checkpoint is None:
        archived = archive_orphaned_history(out_dir)
        if archived is not None:
            print(
                f"[{job.name}] no checkpoint to continue from: restarting, old history in {archived}",
                flush=True,
            )
        history, wall_offset, resumes, trained_agent = EvalHistory(), 0.0, 0, ""
    else:
        ckpt_path, state = checkpoint
        history = EvalHistory.from_dict(state["evaluations"])
        if state["timesteps"] >= job.n_timesteps:  # already there (its run.json lagged): publish, no resume
            out_dir.mkdir(parents=True, exist_ok=True)
            history.save_csv(out_dir / "evaluations.csv")
            info.update(env_id=job.env_id, arm=job.arm, seed=job.seed, timesteps=int(state["timesteps"]))
            info.update(status="done", wall_time_s=state["wall_time_s"])
            atomic_write_json(info_path, info)
            return {**info, "skipped": True, "evaluations": history.to_dict()}
        wall_offset, resumes = float(state["wall_time_s"]), int(state.get("resumes", 0)) + 1
        trained_agent = str(ckpt_path / "model.zip")
    seed = job.seed + RESUME_SEED_STRIDE * resumes

    experiment = build_experiment(job, algo, config, overrides, seed, trained_agent)
    model, saved_hyperparams = experiment.setup_experiment()
    if checkpoint is not None and getattr(model, "replay_buffer", None) is not None:
        load_replay_buffer(model.replay_buffer, checkpoint[0] / "replay_buffer.npz")
    start_timesteps = int(model.num_timesteps)
    if checkpoint is not None and start_timesteps != checkpoint[1]["timesteps"]:
        raise RuntimeError(
            f"{job.name}: checkpoint says {checkpoint[1]['timesteps']} steps, model {start_timesteps}"
        )

    # the published history is the checkpoint's: evaluations after it are dropped, not duplicated
    out_dir.mkdir(parents=True, exist_ok=True)
    history.save_csv(out_dir / "evaluations.csv")
    info = {
        "env_id": job.env_id,
        "arm": job.arm,
        "algo": algo,
        "seed": job.seed,
        "seeds_used": [job.seed + RESUME_SEED_STRIDE * k for k in range(resumes + 1)],
        "timesteps": start_timesteps,
        "target_timesteps": job.n_timesteps,
        "eval_freq": job.eval_freq,
        "eval_episodes": job.eval_episodes,
        "resumes": resumes,
        "status": "running",
        "config": str(config.name),
        "hyperparams": {k: v for k, v in saved_hyperparams.items()},
        "hyperparams_differing_from_sac": differences,
    }
    atomic_write_json(info_path, info)

    from stable_baselines3.common.callbacks import EvalCallback

    n_envs = model.get_env().num_envs
    bookkeeping = {
        "wall_offset": wall_offset,
        "start": time.monotonic(),
        "wall": list(history.wall_time_s),
        "resumes": resumes,
        "ckpt_root": ckpt_dir,
        "run_dir": out_dir,
        "info": info,
    }
    after_eval, checkpointer = _make_callbacks(job, str(experiment.env_name), bookkeeping)
    eval_callback = EvalCallback(
        experiment.create_envs(experiment.n_eval_envs, eval_env=True),
        callback_after_eval=after_eval,
        n_eval_episodes=job.eval_episodes,
        eval_freq=max(job.eval_freq // n_envs, 1),
        log_path=experiment.save_path,
        deterministic=experiment.deterministic_eval,
        verbose=0,
    )
    eval_callback.evaluations_timesteps = list(history.timesteps)
    eval_callback.evaluations_results = [list(r) for r in history.results]
    eval_callback.evaluations_length = [list(n) for n in history.ep_lengths]
    eval_callback.n_calls = start_timesteps // n_envs  # keeps evaluations on multiples of eval_freq

    remaining = job.n_timesteps - start_timesteps
    if remaining > 0:
        model.learn(
            remaining,
            callback=[*experiment.callbacks, eval_callback, checkpointer],
            reset_num_timesteps=False,
            log_interval=None,
        )
    model.get_env().close()
    eval_callback.eval_env.close()

    final_history = EvalHistory.load_csv(out_dir / "evaluations.csv")
    info.update(
        timesteps=int(model.num_timesteps),
        status="done",
        wall_time_s=bookkeeping["wall"][-1] if bookkeeping["wall"] else wall_offset,
    )
    atomic_write_json(info_path, info)
    return {**info, "skipped": False, "evaluations": final_history.to_dict()}


def random_policy_score(env_id: str, n_episodes: int = 10, seed: int = 0) -> float:
    """Mean return of the uniform random policy (the 0 of the normalised scores)."""
    import gymnasium as gym

    env = gym.make(env_id)
    env.action_space.seed(seed)
    returns = []
    for episode in range(n_episodes):
        env.reset(seed=seed + episode)
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns))


def ensure_random_scores(results_dir: Path, env_ids: list[str], n_episodes: int = 10) -> None:
    """Measure the random-policy score of every env missing from ``random_scores.csv``."""
    import csv

    path = results_dir / "random_scores.csv"
    scores: dict[str, tuple[float, int]] = {}
    if path.is_file():
        with open(path, newline="") as handle:
            scores = {
                row["env_id"]: (float(row["random_return"]), int(row["episodes"]))
                for row in csv.DictReader(handle)
            }
    missing = [env_id for env_id in env_ids if env_id not in scores]
    for env_id in missing:
        scores[env_id] = (random_policy_score(env_id, n_episodes), n_episodes)
    if missing:
        lines = ["env_id,random_return,episodes"] + [
            f"{env},{ret:.6g},{n}" for env, (ret, n) in sorted(scores.items())
        ]
        atomic_write_text(path, "\n".join(lines) + "\n")


# ----------------------------------------------------------------------------------------------
# Launchers
# ----------------------------------------------------------------------------------------------
def _publish(job: Job, result: dict[str, Any]) -> None:
    """Write a result returned by a (possibly remote) worker into the driver's results folder."""
    out_dir = run_dir(job.results_dir, job.env_id, job.arm, job.seed)
    EvalHistory.from_dict(result["evaluations"]).save_csv(out_dir / "evaluations.csv")
    atomic_write_json(
        out_dir / "run.json", {k: v for k, v in result.items() if k not in ("evaluations", "skipped")}
    )


def run_local(jobs: list[Job], workers: int) -> list[dict[str, Any]]:
    """Run jobs in this process (``workers == 1``) or in a pool of ``workers`` processes."""
    results: list[dict[str, Any]] = []
    progress = tqdm(total=len(jobs), desc="runs", unit="run")
    if workers == 1:
        for job in jobs:
            progress.set_postfix_str(job.name)
            results.append(run_job(job))
            progress.update()
    else:
        import multiprocessing

        with ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn")
        ) as pool:
            futures = {pool.submit(run_job, job): job for job in jobs}
            for future in as_completed(futures):
                results.append(future.result())
                progress.set_postfix_str(futures[future].name)
                progress.update()
    progress.close()
    return results


def run_ray(jobs: list[Job], address: str | None, cpus_per_job: float = 1.0) -> list[dict[str, Any]]:
    """
    Run jobs as Ray tasks. ``address`` is a cluster address (``auto`` for the running cluster) or
    ``None`` for a local instance. The repository is shipped as the tasks' working dir; give an
    absolute ``--results-dir`` on a shared filesystem so that checkpoints survive a lost node. The
    driver also writes every returned evaluation history into its own results folder.
    """
    try:
        import ray
    except ImportError as error:  # pragma: no cover - depends on the optional extra
        raise ImportError("the Ray launcher needs ray: pip install 'sb3-delayed[ray]'") from error

    if not ray.is_initialized():
        ray.init(
            address=address,
            runtime_env={
                "working_dir": str(REPO_ROOT),
                "excludes": ["/results/", "/.venv/", "/.git/", "/logs/"],
            },
            include_dashboard=False,
            log_to_driver=False,
        )
    remote_job = ray.remote(num_cpus=cpus_per_job, max_retries=2)(run_job)
    pending = {remote_job.remote(job): job for job in jobs}
    results: list[dict[str, Any]] = []
    progress = tqdm(total=len(jobs), desc="runs (ray)", unit="run")
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        job = pending.pop(done[0])
        result = ray.get(done[0])
        _publish(job, result)
        results.append(result)
        progress.set_postfix_str(job.name)
        progress.update()
    progress.close()
    return results


# ----------------------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------------------
def _parse_overrides(pairs: list[str]) -> dict[str, Any]:
    import yaml

    overrides: dict[str, Any] = {}
    for pair in pairs:
        if "=" not in pair:
            raise ValueError(f"--hyperparams expects key=value, got {pair!r}")
        key, value = pair.split("=", 1)
        overrides[key] = yaml.safe_load(value)
    return overrides


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--envs", nargs="+", default=list(DEFAULT_ENVS), help="gymnasium env ids")
    parser.add_argument(
        "--arms", nargs="+", default=list(ARMS), choices=list(ARMS), help="algorithms compared"
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument(
        "--steps",
        nargs="+",
        type=int,
        default=[100_000],
        help="budget stages: every job reaches each in turn",
    )
    parser.add_argument("--eval-freq", type=int, default=5_000)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--checkpoint-freq", type=int, default=5_000, help="a multiple of --eval-freq")
    parser.add_argument("--results-dir", default=str(REPO_ROOT / "results" / "mujoco"))
    parser.add_argument(
        "--conf",
        choices=["paper", "default"],
        default="paper",
        help="shipped settings: the paper's table (default) or the zoo-tuned SAC entries",
    )
    parser.add_argument(
        "--hyperparams-dir", default=None, help="folder with sac.yml and gsac.yml (overrides --conf)"
    )
    parser.add_argument(
        "--hyperparams", nargs="*", default=[], metavar="KEY=VALUE", help="override for every arm"
    )
    parser.add_argument("--workers", type=int, default=1, help="local worker processes")
    parser.add_argument("--launcher", choices=["local", "ray"], default="local")
    parser.add_argument(
        "--address", default=None, help="Ray cluster address (default: start a local instance)"
    )
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per run")
    parser.add_argument("--no-random-scores", action="store_true", help="skip measuring random-policy scores")
    parser.add_argument("--list", action="store_true", help="print every job's status and steps, run nothing")
    parser.add_argument("--verbose", type=int, default=1)
    return parser


def make_jobs(args: argparse.Namespace, n_timesteps: int) -> list[Job]:
    hyperparams_dir = args.hyperparams_dir or str(default_hyperparams_dir(args.conf))
    overrides = _parse_overrides(args.hyperparams)
    return [
        Job(
            env_id=env_id,
            arm=arm,
            seed=seed,
            n_timesteps=n_timesteps,
            results_dir=str(Path(args.results_dir).resolve()),
            hyperparams_dir=str(Path(hyperparams_dir).resolve()),
            eval_freq=args.eval_freq,
            eval_episodes=args.eval_episodes,
            checkpoint_freq=args.checkpoint_freq,
            overrides=overrides,
            device=args.device,
            n_threads=args.threads,
            verbose=args.verbose,
        )
        for seed in args.seeds
        for env_id in args.envs
        for arm in args.arms
    ]


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    start = time.monotonic()
    results_dir = Path(args.results_dir)
    if args.list:
        for job in make_jobs(args, max(args.steps)):
            info = read_json(run_dir(job.results_dir, job.env_id, job.arm, job.seed) / "run.json") or {}
            steps = f"{info.get('timesteps', 0):>9d} / {job.n_timesteps}"
            print(f"{job.name:40s} {job_status(job):8s} {steps} steps")
        return 0
    results_dir.mkdir(parents=True, exist_ok=True)
    command = "python benchmarks/mujoco.py " + " ".join(sys.argv[1:] if argv is None else argv)
    log_path = results_dir / "COMMAND_sweep.txt"  # every sweep that wrote into this folder, in order
    previous = log_path.read_text() if log_path.is_file() else ""
    if not previous.endswith(command + "\n"):
        atomic_write_text(log_path, previous + command + "\n")
    if not args.no_random_scores:
        ensure_random_scores(results_dir, args.envs)
    for stage in sorted(args.steps):
        jobs = make_jobs(args, stage)
        for job in jobs:
            job.validate()
        todo = [job for job in jobs if job_status(job) != "done"]
        print(
            f"stage {stage} steps: {len(jobs) - len(todo)} runs already done, {len(todo)} to run", flush=True
        )
        if args.launcher == "ray":
            run_ray(todo, args.address)
        else:
            run_local(todo, args.workers)
    print(f"wall time: {time.monotonic() - start:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
