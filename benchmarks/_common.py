"""Helpers shared by the benchmarks: the MuJoCo study's arms, the critic levels of SAC or GSAC, and the
package's readers of a comparison's folder (``sb3_delayed.compare.storage`` has its layout), re-exported."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sb3_delayed.compare.bootstrap import bootstrap_mean_ci  # noqa: F401 (re-exported for the benchmarks)
from sb3_delayed.compare.models import kept_models, load_model, newest_checkpoints  # noqa: F401 (re-exported)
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
    read_commented_csv,
    read_json,
    run_dir,
    save_replay_buffer,
    write_commented_csv,
)
from sb3_delayed.discount import DelayedDiscount


def toward_args(target: float, depth: int = 3) -> dict[str, Any]:
    """GSAC's arguments for ``DelayedDiscount.toward_geometric(0.99, target, depth)``, "mass" actor."""
    discount = DelayedDiscount.toward_geometric(0.99, target, depth)
    weights = [float(f"{w:.6g}") for w in discount.weights]
    return {"entropy_scale": "mass", "delay": depth, "gammas": [0.99] * (depth + 1), "delay_weights": weights}


def override_text(value: Any) -> str:
    """An override as an arm spec writes it, in YAML flow style: ``0.995``, ``mass``, ``[1.0,0.1]``,
    ``{handle_timeout_termination: false}`` (a mapping, which rl-zoo passes on as it is)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(override_text(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ",".join(f"{key}: {override_text(item)}" for key, item in value.items()) + "}"
    return str(value)


def arm_spec_of(algo: str, overrides: dict[str, Any], name: str) -> str:
    """The ``sb3-delayed compare`` arm spec ``ALGO:KEY=VALUE,...@NAME`` of an algorithm and its overrides."""
    options = ",".join(f"{key}={override_text(value)}" for key, value in overrides.items())
    return f"{algo}:{options}@{name}" if options else f"{algo}@{name}"


#: The default's candidates, GSAC arguments shared by the maze and MuJoCo studies: SAC at gamma 0.997 as GSAC
#: delay 0 (SAC's update) and the decreasing D=3 criterion toward gamma 0.999, both with targets that do not
#: back up the entropy bonus
SAC_G997_NOENT_ARGS: dict[str, Any] = {"delay": 0, "gammas": [0.997], "backup_entropy": False}
TOWARD_999_NOENT_ARGS: dict[str, Any] = {**toward_args(0.999), "backup_entropy": False}
#: The n-step lever of the hover diagnosis: a hover's correction per sample 8 (1 - gamma) V, and the first
#: candidate with it
EIGHT_STEP_TARGETS: dict[str, Any] = {"n_steps": 8}
SAC_G997_NOENT_N8_ARGS: dict[str, Any] = {**SAC_G997_NOENT_ARGS, **EIGHT_STEP_TARGETS}
TOWARD_999_NOENT_N8_ARGS: dict[str, Any] = {**TOWARD_999_NOENT_ARGS, **EIGHT_STEP_TARGETS}
#: the shorter n between them (the counterpart's 8-step targets undervalue Ant's start, one-step ones hover)
TOWARD_999_NOENT_N3_ARGS: dict[str, Any] = {**TOWARD_999_NOENT_ARGS, "n_steps": 3}


#: The MuJoCo study's arms as ``sb3-delayed compare`` arm specs (``ALGO:KEY=VALUE,...@NAME``): stock SAC,
#: SAC with gamma 0.995 (the longer horizon a sceptic asks for: GSAC's criterion weighs later rewards more
#: than gamma 0.99 does), GSAC with delay 1 and 2 and the paper's one-hot criterion ``L_D`` they were run
#: with before the default changed (so a resumed sweep trains what its results hold), the ``_mass`` arms
#: (the actor's entropy per unit of criterion mass, ``entropy_scale="mass"``), ``_bf16`` (bfloat16-rounded
#: products, ``matmul_precision="bf16"``) and ``gsac_d1_w01`` (``Phi_0 + 0.1 Phi_1``, GSAC's default since
#: it was measured on the five tasks; ``_shared``: on the shared critic layout).
ARM_SPECS: dict[str, str] = {
    "sac": "sac",
    "gsac_d1": "gsac:delay=1,delay_weights=[0.0,1.0]@gsac_d1",
    "gsac_d2": "gsac:delay=2,delay_weights=[0.0,0.0,1.0]@gsac_d2",
    "gsac_d1_mass": "gsac:delay=1,entropy_scale=mass,delay_weights=[0.0,1.0]@gsac_d1_mass",
    "gsac_d2_mass": "gsac:delay=2,entropy_scale=mass,delay_weights=[0.0,0.0,1.0]@gsac_d2_mass",
    "gsac_d1_bf16": "gsac:delay=1,matmul_precision=bf16,delay_weights=[0.0,1.0]@gsac_d1_bf16",
    "sac_g995": "sac:gamma=0.995@sac_g995",
    "gsac_d1_w01": "gsac:delay=1,delay_weights=[1.0,0.1]@gsac_d1_w01",
    "gsac_d1_w01_shared": "gsac:delay=1,delay_weights=[1.0,0.1],critic_layout=shared@gsac_d1_w01_shared",
    # the candidates for one default (the maze study's): SAC at gamma 0.997 with and without the entropy bonus
    # in its targets (the latter as GSAC delay 0, SAC's update), and the decreasing D=3 criterion toward
    # gamma 0.999 from levels at 0.99, its targets without the bonus
    "sac_g997": "sac:gamma=0.997@sac_g997",
    # (delay_weights pinned: the paper's entries set them for delay 1)
    "sac_g997_noent": arm_spec_of("gsac", {**SAC_G997_NOENT_ARGS, "delay_weights": [1.0]}, "sac_g997_noent"),
    "gsac_toward999_noent": arm_spec_of("gsac", TOWARD_999_NOENT_ARGS, "gsac_toward999_noent"),
    "sac_g997_noent_n8": arm_spec_of(
        "gsac", {**SAC_G997_NOENT_N8_ARGS, "delay_weights": [1.0]}, "sac_g997_noent_n8"
    ),
    # its GSAC counterpart on the shared layout (the separate one makes 0.41-0.45 x SAC's env-steps/s)
    "gsac_toward999_noent_n8_shared": arm_spec_of(
        "gsac",
        {**TOWARD_999_NOENT_N8_ARGS, "critic_layout": "shared"},
        "gsac_toward999_noent_n8_shared",
    ),
    # the same with the bonus kept in its targets (one change: is the bonus what it loses HalfCheetah by?)
    "gsac_toward999_n8_shared": arm_spec_of(
        "gsac",
        {**toward_args(0.999), **EIGHT_STEP_TARGETS, "critic_layout": "shared"},
        "gsac_toward999_n8_shared",
    ),
    # the same with one-step targets (one change: are the 8-step targets what it fails Ant by?)
    "gsac_toward999_noent_shared": arm_spec_of(
        "gsac",
        {**TOWARD_999_NOENT_ARGS, "critic_layout": "shared"},
        "gsac_toward999_noent_shared",
    ),
    # the same with 3-step targets (one change: does a shorter n keep the mazes and spare Ant?)
    "gsac_toward999_noent_n3_shared": arm_spec_of(
        "gsac",
        {**TOWARD_999_NOENT_N3_ARGS, "critic_layout": "shared"},
        "gsac_toward999_noent_n3_shared",
    ),
}
ARMS = tuple(ARM_SPECS)
#: short names of the arms for figures whose room is a bar's width (an arm not listed shows its own name)
ARM_SHORT_LABELS: dict[str, str] = {
    "sac": "SAC 0.99",
    "sac_g995": "SAC 0.995",
    "sac_g997": "SAC 0.997",
    "sac_g997_noent": "SAC 0.997,\nno bonus",
    "sac_g997_noent_n8": "SAC 0.997,\nno bonus, 8-step",
    "gsac_d1": "GSAC Phi_1",
    "gsac_d1_w01": "GSAC default",
    "gsac_toward999_noent_n8_shared": "GSAC toward 0.999,\nno bonus, 8-step",
    "gsac_toward999_n8_shared": "GSAC toward 0.999,\nbonus kept, 8-step",
    "gsac_toward999_noent_shared": "GSAC toward 0.999,\nno bonus, 1-step",
    "gsac_toward999_noent_n3_shared": "GSAC toward 0.999,\nno bonus, 3-step",
}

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


def ent_coef_of(model: Any) -> float:
    """The entropy coefficient alpha of a SAC or GSAC model, learnt or fixed."""
    log_ent_coef = getattr(model, "log_ent_coef", None)
    if log_ent_coef is not None:
        return float(log_ent_coef.detach().exp().item())
    return float(model.ent_coef_tensor.item())


def measure_checkpoints(results_dir: Path, measure, **choose: list | None) -> list[dict[str, Any]]:
    """
    Rows of ``measure(env_id, model, checkpoint_folder) -> [dict, ...]`` over the newest checkpoint of
    every run (of the ``envs``, ``arms`` and ``seeds`` given in ``choose``), each prefixed with env, arm,
    seed and checkpoint_steps (printed as they come).
    """
    rows = []
    for env_id, arm, seed, checkpoint in newest_checkpoints(results_dir, **choose):
        model = load_model(checkpoint)
        steps = int(checkpoint.name.split("_")[1])
        head = {"env": env_id, "arm": arm, "seed": seed, "checkpoint_steps": steps}
        for result in measure(env_id, model, checkpoint):
            rows.append({**head, **result})
            print(format_row(rows[-1]), flush=True)
    if not rows:
        raise SystemExit(f"no checkpoint under {Path(results_dir) / 'models'}")
    return rows
