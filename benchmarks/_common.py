"""Helpers shared by the MuJoCo benchmark runner (``mujoco.py``) and its report (``report.py``).

Everything a run leaves behind is written atomically (temporary file, then ``os.replace``), so a
process killed at any instant leaves either the previous version of a file or the new one, never a
half-written one. Layout of a results folder::

    <results>/runs/<env>/<arm>/seed_<s>/evaluations.csv   evaluation history (committed)
    <results>/runs/<env>/<arm>/seed_<s>/run.json          status, budget, hyperparameters, wall time
    <results>/random_scores.csv                           uniform-random policy score per env
    <results>/models/<env>/<arm>/seed_<s>/ckpt_<steps>/   model + replay buffer (bulky, not committed)
    <results>/models/<env>/<arm>/seed_<s>/model_<steps>.zip   each checkpoint's model (``keep_models``)
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from sb3_delayed.compare.report import bootstrap_mean_ci  # noqa: F401 (re-exported for the benchmarks)
from sb3_delayed.compare.storage import (  # noqa: F401 (re-exported for the benchmarks)
    HISTORY_COLUMNS,
    EvalHistory,
    atomic_save,
    atomic_write_json,
    atomic_write_text,
    checkpoint_root,
    end_last_episode,
    env_id_of,
    format_row,
    iter_runs,
    kept_model_path,
    load_replay_buffer,
    read_json,
    run_dir,
    save_replay_buffer,
    write_commented_csv,
)

#: The MuJoCo study's arms as ``sb3-delayed compare`` arm specs (``ALGO:KEY=VALUE,...@NAME``): stock SAC,
#: SAC with gamma 0.995 (the longer horizon a sceptic asks for: GSAC's criterion weighs later rewards more
#: than gamma 0.99 does), GSAC with delay 1 and 2 and the paper's one-hot criterion ``L_D`` they were run
#: with before the default changed (so a resumed sweep trains what its results hold), the ``_mass`` arms
#: (the actor's entropy per unit of criterion mass, ``entropy_scale="mass"``), ``_bf16`` (bfloat16-rounded
#: products, ``matmul_precision="bf16"``) and ``gsac_d1_w01`` (``Phi_0 + 0.1 Phi_1``, GSAC's default since
#: it was measured on the five tasks).
ARM_SPECS: dict[str, str] = {
    "sac": "sac",
    "gsac_d1": "gsac:delay=1,delay_weights=[0.0,1.0]@gsac_d1",
    "gsac_d2": "gsac:delay=2,delay_weights=[0.0,0.0,1.0]@gsac_d2",
    "gsac_d1_mass": "gsac:delay=1,entropy_scale=mass,delay_weights=[0.0,1.0]@gsac_d1_mass",
    "gsac_d2_mass": "gsac:delay=2,entropy_scale=mass,delay_weights=[0.0,0.0,1.0]@gsac_d2_mass",
    "gsac_d1_bf16": "gsac:delay=1,matmul_precision=bf16,delay_weights=[0.0,1.0]@gsac_d1_bf16",
    "sac_g995": "sac:gamma=0.995@sac_g995",
    "gsac_d1_w01": "gsac:delay=1,delay_weights=[1.0,0.1]@gsac_d1_w01",
}
ARMS = tuple(ARM_SPECS)

DEFAULT_ENVS = ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5")
ALL_MUJOCO_ENVS = ("Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5", "Humanoid-v5")


def level_values(model: Any, observations: Any, actions: Any) -> Any:
    """``min_j Q_{d,j}(s, a)`` of every level in reward units, ``(D+1, B)``: ``GSAC.level_values``, or SAC's
    twins as one level. Numpy inputs give a numpy array, tensors a tensor (no gradient)."""
    import torch as th

    as_numpy = isinstance(observations, np.ndarray)
    obs = th.as_tensor(observations, dtype=th.float32, device=model.device)
    act = th.as_tensor(actions, dtype=th.float32, device=model.device)
    with th.no_grad():
        if hasattr(model, "level_values"):
            values = model.level_values(obs, act)
        else:
            values = th.cat(model.critic(obs, act), dim=1).min(dim=1).values.reshape(1, -1)
    return values.cpu().numpy() if as_numpy else values


# ----------------------------------------------------------------------------------------------
# Checkpoints of a results folder, for the measurements that read them
# ----------------------------------------------------------------------------------------------
def newest_checkpoints(
    results_dir: str | os.PathLike,
    envs: list[str] | None = None,
    arms: list[str] | None = None,
    seeds: list[int] | None = None,
):
    """Yield ``(env_id, arm, seed, checkpoint_folder)``: the newest complete checkpoint of every run (of
    the given envs, arms and seeds only, when given)."""
    from sb3_delayed.compare.runs import latest_checkpoint

    for seed_dir in sorted(Path(results_dir).glob("models/*/*/seed_*")):
        env_id, arm = env_id_of(seed_dir.parent.parent.name), seed_dir.parent.name
        seed = int(seed_dir.name.removeprefix("seed_"))
        if any(chosen is not None and value not in chosen for value, chosen in
               ((env_id, envs), (arm, arms), (seed, seeds))):  # fmt: skip
            continue
        newest = latest_checkpoint(seed_dir)
        if newest is not None:
            yield env_id, arm, seed, newest[0]


def kept_models(
    results_dir: str | os.PathLike,
    envs: list[str] | None = None,
    arms: list[str] | None = None,
    seeds: list[int] | None = None,
):
    """Yield ``(env_id, arm, seed, steps, model_path)``: every checkpoint's model kept by ``keep_models``
    (``model_<steps>.zip``), run by run and by steps (of the given envs, arms and seeds only, when given)."""
    found = []
    for path in Path(results_dir).glob("models/*/*/seed_*/model_*.zip"):
        env_id, arm, seed = _run_of(path)[1:]
        if any(chosen is not None and value not in chosen for value, chosen in
               ((env_id, envs), (arm, arms), (seed, seeds))):  # fmt: skip
            continue
        found.append((env_id, arm, seed, int(path.stem.removeprefix("model_")), path))
    yield from sorted(found)


def load_checkpoint_model(checkpoint: Path, device: str = "cpu"):
    """The model of a checkpoint folder (without its replay buffer) or of a kept ``model_<steps>.zip``, by
    the algorithm its run recorded."""
    from sb3_delayed.zoo import register_algorithms

    register_algorithms()
    import rl_zoo3.train

    checkpoint = Path(checkpoint)
    info = read_json(Path(run_dir(*_run_of(checkpoint))) / "run.json") or {}
    algo = info.get("algo") or ("sac" if checkpoint.parent.parent.name.startswith("sac") else "gsac")
    model_file = checkpoint if checkpoint.suffix == ".zip" else checkpoint / "model.zip"
    return rl_zoo3.train.ALGOS[algo].load(model_file, device=device)


def ent_coef_of(model: Any) -> float:
    """The entropy coefficient alpha of a SAC or GSAC model, learnt or fixed."""
    log_ent_coef = getattr(model, "log_ent_coef", None)
    if log_ent_coef is not None:
        return float(log_ent_coef.detach().exp().item())
    return float(model.ent_coef_tensor.item())


def _run_of(checkpoint: Path) -> tuple[Path, str, str, int]:
    """``(results_dir, env_id, arm, seed)`` of ``<results>/models/<env>/<arm>/seed_<s>/ckpt_<steps>`` (or of
    a ``model_<steps>.zip`` beside it)."""
    seed_dir = checkpoint.parent
    return (
        seed_dir.parent.parent.parent.parent,
        env_id_of(seed_dir.parent.parent.name),
        seed_dir.parent.name,
        int(seed_dir.name.removeprefix("seed_")),
    )


def measure_checkpoints(results_dir: Path, measure, **choose: list | None) -> list[dict[str, Any]]:
    """
    Rows of ``measure(env_id, model, checkpoint_folder) -> [dict, ...]`` over the newest checkpoint of
    every run (of the ``envs``, ``arms`` and ``seeds`` given in ``choose``), each prefixed with env, arm,
    seed and checkpoint_steps (printed as they come).
    """
    rows = []
    for env_id, arm, seed, checkpoint in newest_checkpoints(results_dir, **choose):
        model = load_checkpoint_model(checkpoint)
        steps = int(checkpoint.name.split("_")[1])
        head = {"env": env_id, "arm": arm, "seed": seed, "checkpoint_steps": steps}
        for result in measure(env_id, model, checkpoint):
            rows.append({**head, **result})
            print(format_row(rows[-1]), flush=True)
    if not rows:
        raise SystemExit(f"no checkpoint under {Path(results_dir) / 'models'}")
    return rows
