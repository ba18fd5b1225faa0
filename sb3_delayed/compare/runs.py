"""One run of a comparison: an (env, arm, seed) trained to a budget through rl-zoo's ExperimentManager.

A run evaluates every ``eval_freq`` steps (SB3's ``EvalCallback``) and, every ``checkpoint_freq`` steps,
writes model + replay buffer (+ VecNormalize statistics) and its evaluation history into a checkpoint
(``storage`` explains the layout; every file is written atomically). A checkpoint replaces the previous
one; with ``keep_models`` each checkpoint's model also stays, as ``model_<steps>.zip`` beside them.

- **Resume**: a killed run restarts from its newest complete checkpoint; the history is cut back to that
  checkpoint, so it goes on without gap or duplicate. Its RNGs are reseeded with
  ``seed + RESUME_SEED_STRIDE * resumes``, so that it does not replay the first segment's noise.
- **Extend**: a run whose history reaches the budget is skipped; a larger budget continues it from its
  final checkpoint.
- **Claims**: a run being trained holds ``models/<env>/<arm>/seed_<s>/claim.json`` (created exclusively):
  a second command on the same folder skips it while the holder lives (same host: its process exists;
  another host: the claim was refreshed within ``CLAIM_STALE_S``; a training run refreshes it every
  ``CLAIM_REFRESH_S``), and takes over a dead holder's run.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import shutil
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from sb3_delayed.compare.storage import (
    EvalHistory,
    atomic_write_json,
    checkpoint_root,
    keep_file,
    kept_model_path,
    load_replay_buffer,
    read_json,
    run_dir,
    save_replay_buffer,
)
from sb3_delayed.envs import import_gym_packages

#: A resumed run reseeds its RNGs with ``seed + RESUME_SEED_STRIDE * n_resumes``.
RESUME_SEED_STRIDE = 1_000_003
#: A claim of another host not refreshed for this long is taken to be dead.
CLAIM_STALE_S = 1800.0
#: A training run refreshes its claim at most this often (while it trains; also after each evaluation).
CLAIM_REFRESH_S = 60.0


@dataclass
class Job:
    """One (env, arm, seed) run trained up to ``n_timesteps`` with the hyperparameters ``entry``.

    :param env_id: a registered gymnasium id (``gym_packages`` are imported first to register it)
    :param arm: the arm's name (its folder under ``runs/<env>/``)
    :param seed: the run's seed
    :param n_timesteps: the budget
    :param results_dir: the comparison's folder
    :param algo: the rl-zoo algorithm (``sac``, ``gsac``, ...)
    :param entry: the run's rl-zoo entry (the file's, with the arm's overrides), written to the run's
        ``hyperparams.yml`` and read from there by the ExperimentManager
    :param keep_models: keep every checkpoint's model as ``models/<env>/<arm>/seed_<s>/model_<steps>.zip``
        (hard-linked to the checkpoint's ``model.zip``; never the replay buffer), for measurements that
        read the model at each checkpoint
    """

    env_id: str
    arm: str
    seed: int
    n_timesteps: int
    results_dir: str
    algo: str
    entry: dict[str, Any] = field(default_factory=dict)
    eval_freq: int = 5_000
    eval_episodes: int = 10
    checkpoint_freq: int = 5_000
    gym_packages: tuple[str, ...] = ()
    device: str = "cpu"
    n_threads: int = 1
    verbose: int = 0
    keep_models: bool = False

    @property
    def name(self) -> str:
        return f"{self.env_id}/{self.arm}/seed_{self.seed}"

    def validate(self) -> None:
        for key in ("n_timesteps", "eval_freq", "eval_episodes", "checkpoint_freq"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise ValueError(f"{key} must be a positive integer, got {value!r}")
        if self.checkpoint_freq % self.eval_freq != 0:
            raise ValueError(
                f"checkpoint_freq ({self.checkpoint_freq}) must be a multiple of eval_freq "
                f"({self.eval_freq}): checkpoints are taken right after an evaluation"
            )
        if self.n_timesteps % self.eval_freq != 0:
            raise ValueError(
                f"the budget ({self.n_timesteps}) must be a multiple of eval_freq ({self.eval_freq}, "
                "--eval-freq)"
            )


# ----------------------------------------------------------------------------------------------
# rl-zoo wiring
# ----------------------------------------------------------------------------------------------
def build_experiment(job: Job, seed: int, trained_agent: str):
    """The ``ExperimentManager`` of ``sb3-delayed train`` for the job (its own evaluation and saving off),
    reading the job's entry from ``hyperparams.yml`` in the run's folder."""
    from sb3_delayed.zoo import register_algorithms
    from sb3_delayed.zoo.experiment import DelayedExperimentManager

    register_algorithms()
    import_gym_packages(job.gym_packages)
    config = run_dir(job.results_dir, job.env_id, job.arm, job.seed) / "hyperparams.yml"
    config.parent.mkdir(parents=True, exist_ok=True)
    config.write_text(entry_yaml(job.env_id, job.entry))
    # (args.yml: what rl-zoo's enjoy reads back, the env's keyword arguments included)
    zoo_args = argparse.Namespace(
        algo=job.algo, env=job.env_id, seed=seed, n_timesteps=job.n_timesteps, benchmark=job.name,
        env_kwargs=job.entry.get("env_kwargs"),
    )  # fmt: skip
    return DelayedExperimentManager(
        zoo_args,
        job.algo,
        job.env_id,
        log_folder=str(checkpoint_root(job.results_dir, job.env_id, job.arm, job.seed) / "zoo"),
        n_timesteps=job.n_timesteps,
        eval_freq=-1,
        save_freq=-1,
        trained_agent=trained_agent,
        seed=seed,
        verbose=0,
        device=job.device,
        config=str(config),
    )


def entry_yaml(env_id: str, entry: dict[str, Any]) -> str:
    """The rl-zoo file of one entry (rl-zoo reads it with PyYAML's full loader, so python-tagged values as
    rl-zoo's own files hold them are written as such)."""
    return yaml.dump({env_id: entry}, sort_keys=True)


# ----------------------------------------------------------------------------------------------
# Claims
# ----------------------------------------------------------------------------------------------
def _claim_is_alive(claim: dict[str, Any], path: Path) -> bool:
    if claim.get("host") == socket.gethostname():
        try:
            os.kill(int(claim["pid"]), 0)
        except (ProcessLookupError, ValueError, KeyError):
            return False
        except PermissionError:
            return True
        return True
    return time.time() - path.stat().st_mtime < CLAIM_STALE_S


def claim_run(root: Path) -> bool:
    """Take the run's claim (``root/claim.json``); False when a live process holds it.

    The claim appears with its content in one step (written to a private file, then hard-linked to its
    name, which fails if the name exists), and a dead holder's claim is moved away by one rename before it
    is replaced, so two takers cannot both win."""
    root.mkdir(parents=True, exist_ok=True)
    path = root / "claim.json"
    mine = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.time()}
    private = root / f".claim.{mine['host']}.{os.getpid()}"
    private.write_text(json.dumps(mine))
    try:
        for _ in range(3):
            try:
                os.link(private, path)
                return True
            except FileExistsError:
                pass
            claim = read_json(path)
            if claim is not None and claim.get("pid") == os.getpid() and claim.get("host") == mine["host"]:
                return True
            if claim is not None and _claim_is_alive(claim, path):
                return False  # (a claim appears whole: an unreadable one is a broken leftover)
            try:  # dead: move it away (one of several takers wins the rename), then try again
                os.rename(path, root / f".dead-claim.{mine['host']}.{os.getpid()}")
            except FileNotFoundError:
                pass
        return False
    finally:
        private.unlink(missing_ok=True)
        for dead in root.glob(f".dead-claim.{mine['host']}.{os.getpid()}"):
            dead.unlink(missing_ok=True)


def refresh_claim(root: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.utime(root / "claim.json")


def release_claim(root: Path) -> None:
    path = root / "claim.json"
    claim = read_json(path)
    if claim is not None and claim.get("pid") == os.getpid() and claim.get("host") == socket.gethostname():
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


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
                successes=[list(map(float, s)) for s in eval_callback.evaluations_successes],
            )
            steps = self.num_timesteps
            if steps % job.checkpoint_freq == 0 or steps >= job.n_timesteps:
                bookkeeping["due"] = history
            history.save_csv(bookkeeping["run_dir"] / "evaluations.csv")
            refresh_claim(bookkeeping["ckpt_root"])
            if job.verbose:
                print(
                    f"[{job.name}] step {steps}: eval return {np.mean(history.results[-1]):.1f}", flush=True
                )
            return True

    class CheckpointAtRolloutEnd(BaseCallback):
        def _on_step(self) -> bool:
            # keep the claim fresh however far apart the evaluations are (another host reads its age)
            if time.monotonic() - bookkeeping["claim_refreshed"] >= CLAIM_REFRESH_S:
                refresh_claim(bookkeeping["ckpt_root"])
                bookkeeping["claim_refreshed"] = time.monotonic()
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
            checkpoint = write_checkpoint(bookkeeping["ckpt_root"], self.model, env_name, state)
            if job.keep_models:
                kept = kept_model_path(job.results_dir, job.env_id, job.arm, job.seed, state["timesteps"])
                keep_file(checkpoint / "model.zip", kept)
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
    Train one (env, arm, seed) run to ``job.n_timesteps``, resuming from its newest checkpoint; skipped
    (``"skipped": True``) when it is done or another live process holds its claim.

    :return: the run's ``run.json`` content, with ``evaluations`` (the history) added
    """
    job.validate()
    ckpt_dir = checkpoint_root(job.results_dir, job.env_id, job.arm, job.seed)
    if job_status(job) != "done" and not claim_run(ckpt_dir):
        return {"env_id": job.env_id, "arm": job.arm, "seed": job.seed, "skipped": True, "claimed": True}
    try:
        return _run_claimed_job(job)
    finally:
        release_claim(ckpt_dir)


#: Constructor arguments that are not options of the learner (the env, logging, the device, the seed)
_NOT_OPTIONS = frozenset(
    {"self", "policy", "env", "verbose", "seed", "device", "tensorboard_log", "_init_setup_model"}
    | {"fast_update"}
)


def resolved_options(model: Any) -> dict[str, Any]:
    """Every constructor option of ``model``'s algorithm as the model resolved it (after defaults, e.g.
    GSAC's ``delay_weights`` or a learnt ``ent_coef``'s start): one entry per argument of its class's
    ``__init__`` (and its bases') that the model holds under that name, in JSON-safe form (other objects
    as their ``repr``), so that a run's ``run.json`` says what trained even after a default changes."""
    import enum
    import inspect

    def json_safe(value: Any) -> Any:
        if value is None or isinstance(value, (bool, int, float, str)):
            return value
        if isinstance(value, (list, tuple)):
            return [json_safe(item) for item in value]
        if isinstance(value, dict):
            return {str(key): json_safe(item) for key, item in value.items()}
        if isinstance(value, type):
            return value.__name__
        if isinstance(value, enum.Enum):
            return json_safe(value.value)
        if isinstance(value, np.generic):
            return value.item()
        return repr(value)

    options: dict[str, Any] = {}
    for cls in type(model).__mro__:
        init = vars(cls).get("__init__")
        if init is None or cls is object:
            continue
        for name in inspect.signature(init).parameters:
            if name in options or name in _NOT_OPTIONS or name.startswith("*") or not hasattr(model, name):
                continue
            options[name] = json_safe(getattr(model, name))
    return dict(sorted(options.items()))


def _run_claimed_job(job: Job) -> dict[str, Any]:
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
    if info.get("entry") is not None and info["entry"] != json.loads(json.dumps(job.entry, default=str)):
        raise ValueError(
            f"{job.name} was trained with another entry than the one now given (its run.json has "
            f"the old one): name the changed arm differently (@NAME) or use another results folder"
        )

    import torch as th

    th.set_num_threads(job.n_threads)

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
        kept = kept_model_path(job.results_dir, job.env_id, job.arm, job.seed, state["timesteps"])
        if job.keep_models and not kept.is_file():  # killed between the checkpoint and its copy
            keep_file(trained_agent, kept)
    seed = job.seed + RESUME_SEED_STRIDE * resumes

    experiment = build_experiment(job, seed, trained_agent)
    model, saved_hyperparams = experiment.setup_experiment()
    n_envs = model.get_env().num_envs
    if job.eval_freq % n_envs:  # evaluations (and so checkpoints) come every eval_freq // n_envs calls
        raise ValueError(f"{job.name}: eval_freq ({job.eval_freq}) must be a multiple of n_envs ({n_envs})")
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
        "algo": job.algo,
        "seed": job.seed,
        "seeds_used": [job.seed + RESUME_SEED_STRIDE * k for k in range(resumes + 1)],
        "timesteps": start_timesteps,
        "target_timesteps": job.n_timesteps,
        "eval_freq": job.eval_freq,
        "eval_episodes": job.eval_episodes,
        "resumes": resumes,
        "status": "running",
        "config": "hyperparams.yml",
        "entry": json.loads(json.dumps(job.entry, default=str)),
        "hyperparams": {k: v for k, v in saved_hyperparams.items()},
        "options": resolved_options(model),
    }
    atomic_write_json(info_path, info)

    from stable_baselines3.common.callbacks import EvalCallback

    class SuccessEvalCallback(EvalCallback):
        """SB3's ``EvalCallback``, also reading success from ``info["success"]`` (gymnasium-robotics' mazes)
        where an episode's last ``info`` has no ``"is_success"``."""

        def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
            info = locals_["info"]
            if locals_["done"] and "is_success" not in info and "success" in info:
                locals_ = {**locals_, "info": {**info, "is_success": info["success"]}}
            super()._log_success_callback(locals_, globals_)

    n_envs = model.get_env().num_envs
    bookkeeping = {
        "wall_offset": wall_offset,
        "start": time.monotonic(),
        "claim_refreshed": time.monotonic(),
        "wall": list(history.wall_time_s),
        "resumes": resumes,
        "ckpt_root": ckpt_dir,
        "run_dir": out_dir,
        "info": info,
    }
    after_eval, checkpointer = _make_callbacks(job, str(experiment.env_name), bookkeeping)
    eval_callback = SuccessEvalCallback(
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
    eval_callback.evaluations_successes = [list(s) for s in history.successes]
    eval_callback.n_calls = start_timesteps // n_envs  # keeps evaluations on multiples of eval_freq

    remaining = job.n_timesteps - start_timesteps
    if remaining > 0:
        model.learn(
            remaining,
            callback=[*experiment.callbacks, eval_callback, checkpointer],
            reset_num_timesteps=False,
            log_interval=None,
        )
    # the final model where rl-zoo's enjoy looks for it (``<models>/<env>/<arm>/seed_<s>/zoo``, exp-id 1),
    # with its VecNormalize statistics: ``sb3-delayed enjoy -f <that folder> --algo A --env E --exp-id 1``
    with contextlib.redirect_stdout(io.StringIO()):
        experiment.save_trained_model(model)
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
