"""SAC against GSAC (D = 1) in the continuous deceptive mazes: which goal is reached from each start cell.

Three stages, each resumable (a finished file is never recomputed, every file is written atomically):

1. ``geometry``: the scripted controller's arrival times at both goals from every cell, and the goal a
   ``gamma = 0.99`` agent and a ``Phi_1`` (GSAC) agent would prefer at those times -> ``geometry.csv``,
   ``geometry.png``;
2. training: SAC and GSAC with the rl-zoo hyperparameters of ``zoo_hyperparams/{sac,gsac}.yml`` (identical
   apart from the delay keys; the step budget is ``--steps``), then ``evaluate_per_cell`` ->
   ``runs/<maze>/<algo>/seed_<s>/{grid.npz,run.json}`` and ``models/...`` (not committed);
3. summary: per-cell CSV, per-(maze, algo) summary CSV, and one figure per maze (``<maze>.png``) with
   the seed-averaged mean return and best-goal share of SAC and GSAC.

Usage::

    python benchmarks/mazes.py --steps 30000 --seeds 0 1 2 3 4     # the sweep (resumes)
    python benchmarks/mazes.py --steps 60000 --seeds 0 1 2 3 4     # extends the 30k runs to 60k
    python benchmarks/mazes.py --summary-only                      # redraw from finished runs
    python benchmarks/mazes.py --summary-only --steps 30000        # the 30k evaluations, even if extended

A larger ``--steps`` than a run was trained to *extends* that run from its saved model and replay buffer
(``models/<maze>/<algo>/seed_<s>.zip`` and ``.../seed_<s>/replay_buffer.pkl``; the episode in progress
at the old budget is ended as a truncation) instead of training it again; the evaluation of the old budget
is kept in ``runs/<maze>/<algo>/seed_<s>/budget_<old steps>/`` and ``--steps <old steps>`` still
summarises it. A run is never shortened: a ``--steps`` below a run's trained budget is refused (unless
that budget's evaluation was kept in ``budget_<steps>/``), use another ``--out`` folder.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    # run as a script: the script's folder must not shadow the ``mujoco`` package with benchmarks/mujoco.py,
    # and ``benchmarks`` is imported as a package from the repository root
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

import sb3_delayed  # noqa: E402, F401  (registers the maze ids)
from benchmarks._common import (  # noqa: E402
    atomic_save,
    atomic_write_json,
    atomic_write_text,
    bootstrap_mean_ci,
    end_last_episode,
    read_json,
)
from sb3_delayed.compare.arms import GSAC_ONLY_KEYS  # noqa: E402
from sb3_delayed.discount import DelayedDiscount  # noqa: E402
from sb3_delayed.envs.point_maze import GOAL_PAYMENTS  # noqa: E402
from sb3_delayed.evaluation import GOALS, PerCellEvaluation, evaluate_per_cell, plot_per_cell  # noqa: E402
from sb3_delayed.gsac.precision import denormals_flushed  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parent.parent
MAZES = {"SMaze": "sb3_delayed/SMaze-v0", "UMaze": "sb3_delayed/UMaze-v0"}
#: Arms of the study: the base algorithm (its ``zoo_hyperparams`` entry) and the arguments the arm sets on
#: top of that entry. ``sac`` and ``gsac`` are the shipped entries; the others are the candidate fixes and
#: baselines of the maze study (README, "Continuous mazes"), each changing one thing.
ARMS: dict[str, tuple[str, dict[str, Any]]] = {
    "sac": ("sac", {}),
    # SAC with the horizon of Phi_1: Phi_1 / mass has mean delay 2 gamma / (1 - gamma) = 198 steps
    "sac_g995": ("sac", {"gamma": 0.995}),
    # the smallest geometric discount that prefers the best goal from every contested cell (> 0.9961)
    "sac_g997": ("sac", {"gamma": 0.997}),
    # the paper's actor (GSAC's default before the maze study); gsac.yml's maze entries are "mass".
    # These arms keep the paper's criterion Phi_1 (GSAC's default when they were run)
    "gsac": ("gsac", {"entropy_scale": "step", "delay_weights": [0.0, 1.0]}),
    "gsac_mass": ("gsac", {"entropy_scale": "mass", "delay_weights": [0.0, 1.0]}),
    "gsac_mass_n8": ("gsac", {"entropy_scale": "mass", "n_steps": 8, "delay_weights": [0.0, 1.0]}),
    "gsac_n16": ("gsac", {"n_steps": 16, "delay_weights": [0.0, 1.0]}),
    # Phi_0 + 0.1 Phi_1: the far goal from every contested cell (criteria screen) with the current step
    # weighing 10 times more than under Phi_1 (the MuJoCo diagnosis of Ant)
    "gsac_w01": ("gsac", {"entropy_scale": "mass", "delay_weights": [1.0, 0.1]}),
    # the same criterion counted from the episode start (time-consistent: the elapsed step is observed)
    "gsac_episode": (
        "gsac",
        {"entropy_scale": "mass", "delay_weights": [1.0, 0.1], "criterion_origin": "episode"},
    ),
    # the time-consistent criterion on the finite horizon it is counted over: the time limit ends it (SB3's
    # replay buffer then stores time-limit truncations as terminations), so no target bootstraps from an
    # elapsed step the critics never trained on
    "gsac_episode_tl": (
        "gsac",
        {
            "entropy_scale": "mass",
            "delay_weights": [1.0, 0.1],
            "criterion_origin": "episode",
            "replay_buffer_kwargs": {"handle_timeout_termination": False},
        },
    ),
    # the stationary candidate: a termination enters an absorbing state paying (1 - gamma_0) r per step
    "gsac_absorbing": (
        "gsac",
        {"entropy_scale": "mass", "delay_weights": [1.0, 0.1], "terminal_targets": "absorbing"},
    ),
}
ALGOS = tuple(ARMS)
#: The arms every other is tested against in the summary: GSAC's defaults (``Phi_0 + 0.1 Phi_1`` since the
#: MuJoCo study), then the configuration the maze study chose (``Phi_1`` with ``"mass"``)
REFERENCE_ARMS = ("gsac_w01", "gsac_mass")
ALGO_NAMES = {
    "sac": "SAC",
    "sac_g995": "SAC (gamma 0.995)",
    "sac_g997": "SAC (gamma 0.997)",
    "gsac": "GSAC (D=1, step)",
    "gsac_mass": "GSAC (D=1, mass)",
    "gsac_mass_n8": "GSAC (D=1, mass, n=8)",
    "gsac_n16": "GSAC (D=1, n=16)",
    "gsac_w01": "GSAC (D=1, mass, Phi_0 + 0.1 Phi_1)",
    "gsac_episode": "GSAC (Phi_0 + 0.1 Phi_1, from the episode start)",
    "gsac_absorbing": "GSAC (Phi_0 + 0.1 Phi_1, absorbing terminal targets)",
    "gsac_episode_tl": "GSAC (Phi_0 + 0.1 Phi_1, from the episode start, time limit ends it)",
}
DELAY_KEYS = GSAC_ONLY_KEYS  # the keys by which a GSAC entry may differ from the SAC one
SAC_GAMMA = 0.99


# ----------------------------------------------------------------------------------------------
# Hyperparameters
# ----------------------------------------------------------------------------------------------
def load_hyperparams(algo: str, env_id: str, hyperparams_dir: Path) -> dict[str, Any]:
    """The rl-zoo entry of ``env_id`` in ``<hyperparams_dir>/<algo>.yml``, without ``n_timesteps``."""
    import yaml

    with open(hyperparams_dir / f"{algo}.yml") as handle:
        table = yaml.safe_load(handle)
    if env_id not in table:
        raise ValueError(f"no entry for env_id={env_id!r} in {hyperparams_dir / f'{algo}.yml'}")
    hyperparams = dict(table[env_id])
    hyperparams.pop("n_timesteps", None)
    return hyperparams


def checked_hyperparams(env_id: str, hyperparams_dir: Path) -> dict[str, dict[str, Any]]:
    """SAC's and GSAC's settings for ``env_id``; ``ValueError`` unless they differ only by the delay."""
    settings = {algo: load_hyperparams(algo, env_id, hyperparams_dir) for algo in ("sac", "gsac")}
    common = {algo: {k: v for k, v in hp.items() if k not in DELAY_KEYS} for algo, hp in settings.items()}
    if common["sac"] != common["gsac"]:
        raise ValueError(f"SAC and GSAC hyperparameters of {env_id} differ beyond the delay: {common}")
    if settings["gsac"].get("delay", 1) != 1:
        raise ValueError(f"this benchmark compares GSAC with delay 1, got {settings['gsac']['delay']}")
    base_settings = dict(settings)
    for arm, (base, options) in ARMS.items():
        settings[arm] = {**base_settings[base], **options}
    return settings


def arm_class(arm: str):
    """SAC or GSAC, the algorithm an arm trains."""
    from stable_baselines3 import SAC

    from sb3_delayed import GSAC

    return SAC if ARMS[arm][0] == "sac" else GSAC


def make_model(
    algo: str, env_id: str, seed: int, hyperparams: dict[str, Any], env_kwargs: dict[str, Any] | None = None
):
    hyperparams = dict(hyperparams)
    policy = hyperparams.pop("policy", "MlpPolicy")
    algo_class = arm_class(algo)
    return algo_class(policy, gym.make(env_id, **(env_kwargs or {})), seed=seed, verbose=0, **hyperparams)


# ----------------------------------------------------------------------------------------------
# Stage 1: geometry, measured with the scripted controller
# ----------------------------------------------------------------------------------------------
def scripted_arrival(env: gym.Env, cell: tuple[int, int], goal: str) -> tuple[int | None, str | None]:
    """Step at which the scripted controller, started at ``cell``'s centre, reaches a goal, and which."""
    obs, _ = env.reset(options={"reset_cell": cell})
    for step in range(1, env.spec.max_episode_steps + 1):
        obs, _, terminated, truncated, info = env.step(env.unwrapped.expert_action(obs, goal))
        if info["goal"] is not None:
            return step, info["goal"]
        if terminated or truncated:
            break
    return None, None


def measure_geometry(
    out_dir: Path, gsac_gammas: list[float], goal_payment: str = "once"
) -> list[dict[str, Any]]:
    """Arrival times at both goals from every cell (no reset noise) and the goal each criterion prefers."""
    discount = DelayedDiscount(gsac_gammas)
    horizon = gym.spec(MAZES["SMaze"]).max_episode_steps
    phi = discount.eta(horizon)
    # goal_payment="every_step": arriving at step t pays from weight t-1 on, for ever as the learners see it
    # (the time limit truncates and they bootstrap): tail sums of the weights over a long horizon
    long_horizon = 20 * horizon
    tail_phi = np.cumsum(discount.eta(long_horizon)[::-1])[::-1]
    tail_gamma = SAC_GAMMA ** np.arange(long_horizon) / (1.0 - SAC_GAMMA)
    rows = []
    for maze_name, env_id in MAZES.items():
        env = gym.make(env_id, position_noise_range=0.0, goal_payment=goal_payment)
        maze = env.unwrapped
        for cell in maze.start_cells():
            if cell in maze.goal_cells.values():
                continue
            arrival = {goal: scripted_arrival(env, cell, goal) for goal in GOALS}
            t_best, t_deceptive = arrival["best"][0], arrival["deceptive"][0]
            row = {
                "maze": maze_name,
                "row": cell[0],
                "col": cell[1],
                "cells_to_best": int(maze.goal_distances["best"][cell]),
                "cells_to_deceptive": int(maze.goal_distances["deceptive"][cell]),
                "steps_to_best": t_best,
                "steps_to_deceptive": t_deceptive,
            }
            if t_best is not None and t_deceptive is not None:
                # a reward arriving at step t is weighted gamma^(t-1) (SAC) or Phi_1(t-1) (GSAC). gamma^t
                # decreases, so SAC's best plan is the fastest arrival; Phi_1 rises up to t ~ 1/(1-gamma), so
                # GSAC's best plan arrives at the latest step <= horizon that maximises it (the ball can wait)
                best_weight = phi[t_best - 1 : horizon].max()
                deceptive_weight = phi[t_deceptive - 1 : horizon].max()
                sac_values = (1.0 * SAC_GAMMA ** (t_best - 1), 0.8 * SAC_GAMMA ** (t_deceptive - 1))
                if goal_payment == "every_step":
                    # a paying absorbing goal: tail sums decrease, both criteria arrive as fast as they can
                    best_weight, deceptive_weight = tail_phi[t_best - 1], tail_phi[t_deceptive - 1]
                    sac_values = (tail_gamma[t_best - 1], 0.8 * tail_gamma[t_deceptive - 1])
                gsac_values = (1.0 * best_weight, 0.8 * deceptive_weight)
                row["sac_prefers"] = "best" if sac_values[0] >= sac_values[1] else "deceptive"
                row["gsac_prefers"] = "best" if gsac_values[0] >= gsac_values[1] else "deceptive"
            rows.append(row)
        env.close()
    columns = list(rows[0])[:7]
    buffer = io.StringIO()
    buffer.write(
        f"# scripted controller, no reset noise, action_repeat={maze.action_repeat}; SAC gamma={SAC_GAMMA}; "
        f"GSAC gammas={gsac_gammas} (arrival at the best step <= {horizon}); goal_payment={goal_payment}\n"
    )
    writer = csv.DictWriter(buffer, fieldnames=columns + ["sac_prefers", "gsac_prefers"], lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(out_dir / "geometry.csv", buffer.getvalue())
    return rows


def plot_geometry(rows: list[dict[str, Any]], out_dir: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 4, figsize=(11, 4.2))
    for maze_index, (maze_name, env_id) in enumerate(MAZES.items()):
        maze = gym.make(env_id).unwrapped
        for algo_index, algo in enumerate(("sac", "gsac")):  # the criteria: gamma = 0.99 and Phi_1
            value = np.full(np.shape(maze.maze_map), np.nan)
            for row in rows:
                if row["maze"] == maze_name and row.get(f"{algo}_prefers"):
                    value[row["row"], row["col"]] = 1.0 if row[f"{algo}_prefers"] == "best" else 0.8
            for goal, cell in maze.goal_cells.items():
                value[cell] = maze.goal_rewards[goal]
            no_share = {goal: np.full_like(value, np.nan) for goal in GOALS}
            grid = PerCellEvaluation(
                env_id, np.asarray(maze.maze_map), dict(maze.goal_cells), value, no_share, 0
            )
            label = "gamma=0.99" if algo == "sac" else "Phi_1 (GSAC)"
            plot_per_cell(
                grid,
                ax=axes[2 * maze_index + algo_index],
                vmin=0.7,
                vmax=1.0,
                title=f"{maze_name}: goal preferred by\n{label} (scripted times)",
            )
    figure.tight_layout()
    atomic_save(out_dir / "geometry.png", lambda path: figure.savefig(path, format="png", dpi=130))
    plt.close(figure)


def plot_renders(out_dir: Path) -> None:
    """MuJoCo top views of both mazes (``render_mode="rgb_array"``), the ball in a middle free cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, len(MAZES), figsize=(3.2 * len(MAZES), 3.4))
    for ax, (maze_name, env_id) in zip(axes, MAZES.items(), strict=True):
        env = gym.make(env_id, render_mode="rgb_array")
        cells = env.unwrapped.start_cells()
        env.reset(seed=0, options={"reset_cell": cells[len(cells) // 2]})
        ax.imshow(env.render())
        ax.set_title(f"{maze_name}: best goal green, deceptive blue, ball orange", fontsize=7)
        ax.axis("off")
        env.close()
    figure.tight_layout()
    atomic_save(out_dir / "render.png", lambda path: figure.savefig(path, format="png", dpi=130))
    plt.close(figure)


# ----------------------------------------------------------------------------------------------
# Stage 2: training and per-cell evaluation of one run
# ----------------------------------------------------------------------------------------------
def run_one(
    out_dir: Path,
    maze_name: str,
    algo: str,
    seed: int,
    steps: int,
    hyperparams: dict[str, Any],
    episodes: int,
    reevaluate: bool = False,
    env_kwargs: dict[str, Any] | None = None,
    checkpoint_every: int = 10_000,
) -> dict[str, Any]:
    """Train one model and evaluate it per cell, unless that run already finished with this budget.

    Besides the final model, ``models/<maze>/<algo>/seed_<s>/`` receives a checkpoint every
    ``checkpoint_every`` steps and the final replay buffer (for ``benchmarks/maze_diagnostics.py``; the
    buffer at step t is the final buffer's first t transitions); ``training.csv`` in the run folder logs
    the entropy coefficient and the mean training return every 1000 steps.

    A run trained to a smaller budget S (its ``trained.json`` or finished ``run.json``) whose model and
    replay buffer were saved is extended from them by ``steps - S`` steps (see :func:`extend_model`), its
    evaluation at S first copied to ``budget_<S>/``; ``run.json`` then records ``extended_from: S`` and the
    total training time. A run killed while training goes on from its last checkpoint, saved with the
    replay buffer and ``progress.json`` (``run.json`` records ``resumed_from``; the random draws after the
    checkpoint differ from those of an uninterrupted run). A run trained to more than ``steps`` is
    refused (``ValueError``) unless its evaluation at ``steps`` was kept in ``budget_<steps>/``, which is
    returned.
    """
    run_dir = out_dir / "runs" / maze_name / algo / f"seed_{seed}"
    status = read_json(run_dir / "run.json")
    model_path = out_dir / "models" / maze_name / algo / f"seed_{seed}.zip"
    if status is not None and status.get("steps") == steps and (run_dir / "grid.npz").is_file():
        if reevaluate and model_path.is_file():
            # a finished run, evaluated again from its saved model (e.g. after the evaluator gained a grid)
            model = arm_class(algo).load(model_path)
            start = time.perf_counter()
            evaluation = evaluate_per_cell(
                model, MAZES[maze_name], episodes_per_cell=episodes, seed=1000 + seed, env_kwargs=env_kwargs
            )
            atomic_save(run_dir / "grid.npz", evaluation.save)
            status.update(episodes_per_cell=episodes, eval_wall_s=round(time.perf_counter() - start, 1))
            atomic_write_json(run_dir / "run.json", status)
        return status
    archived = read_json(run_dir / f"budget_{steps}" / "run.json")
    if archived is not None and (run_dir / f"budget_{steps}" / "grid.npz").is_file():
        # evaluated at this budget before the run was extended beyond it (its model is gone: no reevaluate)
        return archived
    env_id = MAZES[maze_name]
    checkpoint_dir = model_path.with_suffix("")
    trained = read_json(checkpoint_dir / "trained.json")
    earlier = trained if trained is not None else status
    earlier_steps = earlier.get("steps") if earlier is not None else None
    if isinstance(earlier_steps, int) and earlier_steps > steps:
        raise ValueError(
            f"{maze_name} {algo} seed {seed} in {out_dir} was trained to {earlier_steps} steps, more than "
            f"--steps {steps}: a run is never shortened (its evaluations at smaller budgets are kept in "
            f"budget_<steps>/ only when it was extended from them); use --steps {earlier_steps} or more, "
            "or another --out folder"
        )
    if not claim_run(run_dir):
        return {"steps": steps, "steps_per_s": None, "train_wall_s": None, "busy": True}
    if status is not None and isinstance(status.get("steps"), int) and (run_dir / "grid.npz").is_file():
        # the evaluation at the smaller budget is kept (the run extended or trained again, it stays valid)
        archive_evaluation(run_dir, status["steps"])
    extended_from = None
    if trained is not None and trained.get("steps") == steps and model_path.is_file():
        # trained to this budget, stopped before its evaluation was written: evaluate the saved model
        model = arm_class(algo).load(model_path)
        train_s = float(trained["train_wall_s"])
        extended_from = trained.get("extended_from")
    else:
        model, start_steps, earlier_train_s, rows, resumed_from = None, 0, 0.0, [], None
        progress = read_json(checkpoint_dir / "progress.json")
        floor = earlier_steps if isinstance(earlier_steps, int) else 0
        if progress is not None and floor < progress["steps"] < steps:
            # killed while training: go on from its last checkpoint and the buffer saved with it
            model = extend_model(
                algo,
                env_id,
                seed,
                progress["steps"],
                checkpoint_dir / f"step_{progress['steps']}.zip",
                hyperparams,
                env_kwargs,
                progress,
                buffer_path=checkpoint_dir / "replay_buffer.pkl",
            )
            if model is not None:
                start_steps = resumed_from = progress["steps"]
                extended_from = progress.get("extended_from")
                earlier_train_s, rows = float(progress["train_wall_s"]), progress["rows"]
                print(
                    f"  {maze_name} {algo} seed {seed}: resuming at {start_steps} -> {steps} steps",
                    flush=True,
                )
        if model is None and 0 < floor < steps:
            try:
                model = extend_model(
                    algo, env_id, seed, earlier_steps, model_path, hyperparams, env_kwargs, status
                )
            except ValueError:
                (run_dir / "running.pid").unlink(missing_ok=True)
                raise
            if model is not None:
                start_steps = extended_from = earlier_steps
                earlier_train_s = float(earlier.get("train_wall_s") or 0.0)
                rows = read_training_rows(run_dir / "training.csv", earlier_steps)
                print(
                    f"  {maze_name} {algo} seed {seed}: extending {earlier_steps} -> {steps} steps",
                    flush=True,
                )
        if model is None:
            model = make_model(algo, env_id, seed, hyperparams, env_kwargs)
        recorder = TrainingRecorder(
            checkpoint_dir,
            checkpoint_every,
            progress={"hyperparams": hyperparams, "extended_from": extended_from},
            earlier_train_s=earlier_train_s,
        )
        recorder.rows = rows
        start = time.perf_counter()
        model.learn(
            total_timesteps=steps - start_steps,
            callback=[ProgressPrinter(f"{maze_name} {algo} seed {seed}"), recorder],
            reset_num_timesteps=start_steps == 0,
        )
        train_s = earlier_train_s + time.perf_counter() - start
        atomic_save(model_path, model.save)
        atomic_save(checkpoint_dir / "replay_buffer.pkl", model.save_replay_buffer)
        atomic_write_text(run_dir / "training.csv", recorder.csv_text())
        trained = {"steps": steps, "train_wall_s": round(train_s, 1)}
        if extended_from is not None:
            trained["extended_from"] = extended_from
        if resumed_from is not None:
            trained["resumed_from"] = resumed_from
        atomic_write_json(checkpoint_dir / "trained.json", trained)
        (checkpoint_dir / "progress.json").unlink(missing_ok=True)
    start = time.perf_counter()
    evaluation = evaluate_per_cell(
        model, env_id, episodes_per_cell=episodes, seed=1000 + seed, env_kwargs=env_kwargs
    )
    eval_s = time.perf_counter() - start
    atomic_save(run_dir / "grid.npz", evaluation.save)
    status = {
        "maze": maze_name,
        "env_id": env_id,
        "algo": algo,
        "seed": seed,
        "steps": steps,
        "episodes_per_cell": episodes,
        "hyperparams": hyperparams,
        "env_kwargs": env_kwargs or {},
        "train_wall_s": round(train_s, 1),
        "steps_per_s": round(steps / train_s, 2),
        "eval_wall_s": round(eval_s, 1),
    }
    if extended_from is not None:
        status["extended_from"] = extended_from
    if trained.get("resumed_from") is not None:
        status["resumed_from"] = trained["resumed_from"]
    atomic_write_json(run_dir / "run.json", status)
    (run_dir / "running.pid").unlink(missing_ok=True)
    return status


def archive_evaluation(run_dir: Path, steps: int) -> None:
    """Copy a finished run's ``grid.npz`` and ``run.json`` (budget ``steps``) to ``budget_<steps>/``."""
    for name in ("grid.npz", "run.json"):
        atomic_save(
            run_dir / f"budget_{steps}" / name,
            lambda path, source=run_dir / name: shutil.copyfile(source, path),
        )


def extend_model(
    algo: str,
    env_id: str,
    seed: int,
    trained_steps: int,
    model_path: Path,
    hyperparams: dict[str, Any],
    env_kwargs: dict[str, Any] | None,
    status: dict[str, Any] | None,
    buffer_path: Path | None = None,
):
    """The saved model of a run trained to ``trained_steps``, with its replay buffer (``buffer_path``, by
    default ``replay_buffer.pkl`` in the model's checkpoint folder), ready to train on
    (``learn(..., reset_num_timesteps=False)``); ``None`` (train from scratch) when the model or the buffer
    is missing or does not hold ``trained_steps`` steps. ``ValueError`` if ``status`` (the run's
    ``run.json`` or ``progress.json``) records other hyperparameters than ``hyperparams``.

    The random generators are seeded again from ``(seed, trained_steps)``: the saved model keeps its seed,
    not the generators' states, and the extension should not replay the first steps' random draws.
    """
    buffer_path = buffer_path or model_path.with_suffix("") / "replay_buffer.pkl"
    if not (model_path.is_file() and buffer_path.is_file()):
        print(
            f"  {model_path}: no saved model and replay buffer to extend, training from scratch", flush=True
        )
        return None
    recorded = (status or {}).get("hyperparams")
    if recorded is not None and recorded != json.loads(json.dumps(hyperparams, default=str)):
        raise ValueError(
            f"{model_path} was trained with {recorded}, not the current {hyperparams}: not extended; "
            "use another --out folder"
        )
    model = arm_class(algo).load(model_path, env=gym.make(env_id, **(env_kwargs or {})))
    model.load_replay_buffer(buffer_path)
    buffer = model.replay_buffer
    held = buffer.buffer_size if buffer.full else buffer.pos
    if model.num_timesteps != trained_steps or held != min(trained_steps, buffer.buffer_size):
        print(
            f"  {model_path}: model at {model.num_timesteps} steps, buffer of {held} transitions, not "
            f"{trained_steps}: training from scratch",
            flush=True,
        )
        return None
    end_last_episode(buffer)
    model.set_random_seed(int(np.random.SeedSequence([seed, trained_steps]).generate_state(1)[0]))
    return model


def read_training_rows(path: Path, up_to: int) -> list[dict[str, Any]]:
    """The rows of a run's ``training.csv`` up to step ``up_to`` (empty if there is none)."""
    if not path.is_file():
        return []
    with open(path, newline="") as handle:
        return [row for row in csv.DictReader(handle) if int(row["timestep"]) <= up_to]


def claim_run(run_dir: Path) -> bool:
    """Mark ``run_dir`` as being trained by this process; ``False`` if a live process already holds it."""
    run_dir.mkdir(parents=True, exist_ok=True)
    lock = run_dir / "running.pid"
    try:
        holder = int(lock.read_text())
        os.kill(holder, 0)  # raises if no such process
        if holder != os.getpid():
            return False
    except (OSError, ValueError):
        pass  # no lock, unreadable, or its process is gone: take the run over
    atomic_write_text(lock, str(os.getpid()))
    return True


class ProgressPrinter(BaseCallback):
    """Print the step count and speed every ``every`` steps (a log-friendly progress line)."""

    def __init__(self, name: str, every: int = 2000) -> None:
        super().__init__()
        self.name, self.every = name, every
        self.start, self.start_steps = time.perf_counter(), 0

    def _on_training_start(self) -> None:
        # an extended run starts at its earlier budget: the speed counts this call's steps only
        self.start, self.start_steps = time.perf_counter(), self.model.num_timesteps

    def _on_step(self) -> bool:
        if self.num_timesteps % self.every == 0:
            elapsed = time.perf_counter() - self.start
            speed = (self.num_timesteps - self.start_steps) / elapsed
            episodes = [info["r"] for info in self.model.ep_info_buffer or []]
            recent = f"{np.mean(episodes):.3f}" if episodes else "n/a"
            print(
                f"  {self.name}: {self.num_timesteps} steps, {speed:.1f} steps/s, "
                f"mean return of the last {len(episodes)} training episodes {recent}",
                flush=True,
            )
        return True


def ent_coef_of(model: Any) -> float:
    """The entropy coefficient alpha of a SAC or GSAC model, learnt or fixed."""
    log_ent_coef = getattr(model, "log_ent_coef", None)
    if log_ent_coef is not None:
        return float(log_ent_coef.detach().exp().item())
    return float(model.ent_coef_tensor.item())


class TrainingRecorder(BaseCallback):
    """Every ``every`` steps: the entropy coefficient and mean training return; a checkpoint every
    ``checkpoint_every`` steps (``<checkpoint_dir>/step_<n>.zip``), saved with the replay buffer
    (``replay_buffer.pkl``) and ``progress.json`` (``progress`` plus the step, the training time so far
    counting ``earlier_train_s``, and the rows), from which a killed run goes on."""

    def __init__(
        self,
        checkpoint_dir: Path,
        checkpoint_every: int,
        every: int = 1000,
        progress: dict[str, Any] | None = None,
        earlier_train_s: float = 0.0,
    ) -> None:
        super().__init__()
        self.checkpoint_dir, self.checkpoint_every, self.every = checkpoint_dir, checkpoint_every, every
        self.progress, self.earlier_train_s = progress or {}, earlier_train_s
        self.rows: list[dict[str, Any]] = []
        self.start, self.saved_at = time.perf_counter(), None

    def _on_training_start(self) -> None:
        self.start = time.perf_counter()

    def _on_step(self) -> bool:
        steps = self.num_timesteps
        if steps % self.every == 0:
            ent_coef = ent_coef_of(self.model)
            episodes = [info["r"] for info in self.model.ep_info_buffer or []]
            self.rows.append(
                {
                    "timestep": steps,
                    "ent_coef": f"{ent_coef:.5g}",
                    "train_return": f"{np.mean(episodes):.4f}" if episodes else "",
                }
            )
        if self.checkpoint_every > 0 and steps % self.checkpoint_every == 0:
            atomic_save(self.checkpoint_dir / f"step_{steps}.zip", self.model.save)
            self.saved_at = steps
        return True

    def _on_rollout_end(self) -> None:
        # a step's transition is stored after on_step, before the next update: the buffer now matches the
        # checkpoint saved at this step (with a train_freq that does not divide checkpoint_every: no resume)
        steps = self.num_timesteps
        if self.saved_at == steps:
            train_s = self.earlier_train_s + time.perf_counter() - self.start
            atomic_save(self.checkpoint_dir / "replay_buffer.pkl", self.model.save_replay_buffer)
            progress = {**self.progress, "steps": steps, "train_wall_s": round(train_s, 1), "rows": self.rows}
            atomic_write_json(self.checkpoint_dir / "progress.json", progress)

    def csv_text(self) -> str:
        buffer = io.StringIO()
        columns = ["timestep", "ent_coef", "train_return"]
        writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        return buffer.getvalue()


# ----------------------------------------------------------------------------------------------
# Stage 3: CSV and figures from the finished runs
# ----------------------------------------------------------------------------------------------
def finished_runs(
    out_dir: Path, steps: int | None
) -> dict[tuple[str, str], list[tuple[int, PerCellEvaluation]]]:
    """Per (maze, algo), the seeds and per-cell evaluations of the runs finished at ``steps`` (any budget
    if ``None``): a run's ``run.json`` and ``grid.npz``, or, for a run extended beyond ``steps``, those it
    kept in ``budget_<steps>/``."""
    runs: dict[tuple[str, str], list[tuple[int, PerCellEvaluation]]] = {}
    for status_path in sorted(out_dir.glob("runs/*/*/seed_*/run.json")):
        status = read_json(status_path)
        if steps is not None and (status is None or status["steps"] != steps):
            status_path = status_path.parent / f"budget_{steps}" / "run.json"
            status = read_json(status_path)
        grid_path = status_path.parent / "grid.npz"
        if status is None or not grid_path.is_file() or (steps is not None and status["steps"] != steps):
            continue
        runs.setdefault((status["maze"], status["algo"]), []).append(
            (status["seed"], PerCellEvaluation.load(str(grid_path)))
        )
    return runs


def contested_geometry(out_dir: Path) -> list[dict[str, str]]:
    """The rows of the folder's ``geometry.csv`` whose cell makes a ``gamma = 0.99`` agent prefer the
    deceptive goal (where SAC is expected to be deceived), by maze, nearest the best goal first; none
    without ``geometry.csv``."""
    path = out_dir / "geometry.csv"
    if not path.is_file():
        return []
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    rows = [row for row in csv.DictReader(lines) if row.get("sac_prefers") == "deceptive"]
    return sorted(rows, key=lambda row: (row["maze"], int(row.get("cells_to_best") or 0)))


def contested_cells(out_dir: Path) -> dict[str, list[tuple[int, int]]]:
    """Per maze, the contested cells of :func:`contested_geometry`, as (row, col)."""
    cells: dict[str, list[tuple[int, int]]] = {}
    for row in contested_geometry(out_dir):
        cells.setdefault(row["maze"], []).append((int(row["row"]), int(row["col"])))
    return cells


def run_metrics(grid: PerCellEvaluation, contested: list[tuple[int, int]]) -> dict[str, float]:
    """One run's share of episodes reaching the best goal from the contested cells (absent without
    contested cells), share reaching some goal (all cells), mean return (all cells) and mean arrival step
    (absent for evaluations written before arrival steps were measured)."""
    free = np.isfinite(grid.mean_return)
    reached = grid.goal_share["best"] + grid.goal_share["deceptive"]
    metrics = {}
    if contested:
        metrics["contested_best"] = float(np.mean([grid.goal_share["best"][cell] for cell in contested]))
    metrics["any_goal"] = float(np.mean(reached[free]))
    metrics["return"] = float(np.mean(grid.mean_return[free]))
    # the mean arrival step over the cells some episode reached a goal from (evaluations that measured it)
    if grid.arrival_step is not None and np.any(np.isfinite(grid.arrival_step)):
        metrics["arrival_step"] = float(np.nanmean(grid.arrival_step))
    return metrics


def mean_ci_text(per_run: dict[str, list[float]]) -> dict[str, str]:
    """``"mean [low, high]"`` (95% bootstrap CI over runs) of each metric's per-run values."""
    metrics = {}
    for name, values in per_run.items():
        if values:
            mean, low, high = bootstrap_mean_ci(np.array(values))
            metrics[name] = f"{mean:.3f} [{low:.3f}, {high:.3f}]"
        else:
            metrics[name] = ""
    return metrics


def metrics_over_runs(runs: list[tuple[PerCellEvaluation, list[tuple[int, int]]]]) -> dict[str, str]:
    """``"mean [low, high]"`` over runs of :func:`run_metrics`, each run with its maze's contested cells."""
    per_run: dict[str, list[float]] = {"contested_best": [], "any_goal": [], "return": [], "arrival_step": []}
    for grid, contested in runs:
        for name, value in run_metrics(grid, contested).items():
            per_run[name].append(value)
    return mean_ci_text(per_run)


def headline_metrics(grids: list[PerCellEvaluation], contested: list[tuple[int, int]]) -> dict[str, str]:
    """Mean over seeds and 95% bootstrap CI over seeds of: the share of episodes reaching the best goal
    from the contested cells, the share reaching some goal (all cells), the mean return (all cells)."""
    return metrics_over_runs([(grid, contested) for grid in grids])


def runs_of_both_mazes(
    runs: dict[tuple[str, str], list[tuple[int, PerCellEvaluation]]], contested: dict[str, list], algo: str
) -> list[tuple[str, PerCellEvaluation, list]] | None:
    """Every run of ``algo`` in both mazes as (label, grid, its maze's contested cells), labels like
    ``U0`` / ``S3``; ``None`` unless ``algo`` has runs in every maze."""
    if not all((maze_name, algo) in runs for maze_name in MAZES):
        return None
    return [
        (f"{maze_name[0]}{seed}", grid, contested.get(maze_name, []))
        for maze_name in MAZES
        for seed, grid in runs[(maze_name, algo)]
    ]


def pooled_rows(
    runs: dict[tuple[str, str], list[tuple[int, PerCellEvaluation]]], contested: dict[str, list]
) -> list[dict[str, Any]]:
    """Per arm, the headline metrics over every run of both mazes (each run weighs the same; bootstrap
    over runs): the average "over the seeds and both mazes" of the study's criterion."""
    rows = []
    for algo in ALGOS:
        labelled = runs_of_both_mazes(runs, contested, algo)
        if labelled is None:
            continue
        metrics = metrics_over_runs([(grid, cells) for _, grid, cells in labelled])
        rows.append({"algo": algo, "runs": " ".join(label for label, _, _ in labelled), **metrics})
    return rows


def comparison_rows(
    runs: dict[tuple[str, str], list[tuple[int, PerCellEvaluation]]],
    contested: dict[str, list],
    reference: str = "gsac_mass",
    n_resamples: int = 100_000,
) -> list[dict[str, Any]]:
    """Per arm other than ``reference`` (one of ``REFERENCE_ARMS``), over every run of both mazes: the
    per-run share of the contested cells' episodes reaching the best goal, the difference of means
    (reference minus arm) and one-sided p-values that the reference's runs reach it more often (a
    permutation test of that difference and a Mann-Whitney U test)."""
    from scipy import stats

    def per_run(algo: str) -> list[float] | None:
        labelled = runs_of_both_mazes(runs, contested, algo)
        if labelled is None:
            return None
        return [run_metrics(grid, cells).get("contested_best", np.nan) for _, grid, cells in labelled]

    ours = per_run(reference)
    rows: list[dict[str, Any]] = []
    if ours is None or not np.all(np.isfinite(ours)):
        return rows
    for algo in ALGOS:
        theirs = per_run(algo) if algo != reference else None
        if theirs is None or not np.all(np.isfinite(theirs)):
            continue
        x, y = np.array(ours), np.array(theirs)
        permutation = stats.permutation_test(
            (x, y),
            lambda a, b, axis: np.mean(a, axis=axis) - np.mean(b, axis=axis),
            alternative="greater",
            n_resamples=n_resamples,
            vectorized=True,
            random_state=0,
        )
        mann_whitney = stats.mannwhitneyu(x, y, alternative="greater") if np.ptp(np.r_[x, y]) > 0 else None
        rows.append(
            {
                "algo": algo,
                "reference": reference,
                "runs": f"{len(x)} / {len(y)}",
                "reference_mean": float(x.mean()),
                "mean": float(y.mean()),
                "difference": float(x.mean() - y.mean()),
                "permutation_p": float(permutation.pvalue),
                "mann_whitney_p": float(mann_whitney.pvalue) if mann_whitney is not None else 1.0,
            }
        )
    return rows


def comparison_markdown(rows: list[dict[str, Any]]) -> str:
    """The table of :func:`comparison_rows`."""
    if not rows:
        return ""
    reference = ALGO_NAMES[rows[0]["reference"]]
    lines = [
        f"\nAgainst {reference}, both mazes: share of a run's contested-cell episodes that reach the best "
        f"goal, mean over runs; one-sided p-values that {reference} reaches it more often:\n\n",
        f"| arm | runs ({reference} / arm) | {reference} | arm | difference | permutation p "
        "| Mann-Whitney p |\n|---|---|---|---|---|---|---|\n",
    ]
    for row in rows:
        lines.append(
            f"| {ALGO_NAMES[row['algo']]} | {row['runs']} | {row['reference_mean']:.3f} | {row['mean']:.3f} "
            f"| {row['difference']:+.3f} | {row['permutation_p']:.2g} | {row['mann_whitney_p']:.2g} |\n"
        )
    return "".join(lines)


def _share_text(value: float) -> str:
    return f"{value:.2f}".rstrip("0").rstrip(".")


def contested_cell_markdown(
    runs: dict[tuple[str, str], list[tuple[int, PerCellEvaluation]]], contested: dict[str, list]
) -> str:
    """Per maze, a table of each arm's share of episodes reaching the best goal from every contested
    cell (nearest the best goal first), seed by seed in the order of the seeds column."""
    lines = []
    for maze_name in MAZES:
        cells = contested.get(maze_name, [])
        arms = [algo for algo in ALGOS if (maze_name, algo) in runs]
        if not cells or not arms:
            continue
        lines.append(
            f"\n{maze_name}, share of the episodes from each contested cell (row, col) that reach the best "
            "goal, nearest the best goal first:\n\n"
        )
        lines.append("| arm | seeds | " + " | ".join(f"({row}, {col})" for row, col in cells) + " |\n")
        lines.append("|---|---|" + "---|" * len(cells) + "\n")
        for algo in arms:
            seeds = runs[(maze_name, algo)]
            entries = []
            for cell in cells:
                values = [_share_text(float(grid.goal_share["best"][cell])) for _, grid in seeds]
                same = len(values) > 1 and len(set(values)) == 1
                entries.append(f"{values[0]} ({len(values)} seeds)" if same else ", ".join(values))
            seed_text = " ".join(str(seed) for seed, _ in seeds)
            lines.append(f"| {ALGO_NAMES[algo]} | {seed_text} | " + " | ".join(entries) + " |\n")
    return "".join(lines)


def summary_markdown(
    summary_rows: list[dict[str, Any]],
    pooled: list[dict[str, Any]],
    command: str,
    steps: int | None,
    cell_table: str = "",
) -> str:
    """The summary as Markdown tables (per maze and arm, then per arm over both mazes), for the docs."""
    header = (
        "| {first} | arm | {runs} | best goal from the contested cells | some goal (all cells) "
        "| mean 100-step return | mean arrival step |\n|---|---|---|---|---|---|---|\n"
    )
    lines = [f"<!-- {command} -->\n", f"Per maze, {steps or 'any number of'} steps:\n\n"]
    lines.append(header.format(first="maze", runs="seeds"))
    for row in summary_rows:
        lines.append(
            f"| {row['maze']} | {ALGO_NAMES[row['algo']]} | {row['seeds']} | {row['contested_best']} "
            f"| {row['any_goal']} | {row['return']} | {row.get('arrival_step', '')} |\n"
        )
    if pooled:
        lines.append("\nBoth mazes together (each run weighs the same; U = UMaze, S = SMaze seeds):\n\n")
        lines.append(header.format(first="mazes", runs="runs"))
        for row in pooled:
            lines.append(
                f"| both | {ALGO_NAMES[row['algo']]} | {row['runs']} | {row['contested_best']} "
                f"| {row['any_goal']} | {row['return']} | {row.get('arrival_step', '')} |\n"
            )
    lines.append(cell_table)
    return "".join(lines)


def summarize(out_dir: Path, steps: int | None, command: str, tag: str = "") -> list[dict[str, Any]]:
    """``per_cell<tag>.csv``, ``summary<tag>.csv`` and ``<maze><tag>.png`` of a budget's finished runs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = finished_runs(out_dir, steps)
    contested = contested_cells(out_dir)
    per_cell = io.StringIO()
    per_cell.write(f"# {command}\n")
    cell_writer = csv.writer(per_cell, lineterminator="\n")
    cell_writer.writerow(
        ["maze", "algo", "seed", "row", "col", "mean_return", "best_share", "deceptive_share"]
    )
    summary_rows = []
    for (maze_name, algo), seeds in sorted(
        runs.items(), key=lambda item: (item[0][0], ALGOS.index(item[0][1]))
    ):
        for seed, grid in seeds:
            for row, col in zip(*np.nonzero(np.isfinite(grid.mean_return)), strict=True):
                cell_writer.writerow(
                    [
                        maze_name,
                        algo,
                        seed,
                        row,
                        col,
                        f"{grid.mean_return[row, col]:.4f}",
                        f"{grid.goal_share['best'][row, col]:.4f}",
                        f"{grid.goal_share['deceptive'][row, col]:.4f}",
                    ]
                )
        average = PerCellEvaluation.average([grid for _, grid in seeds])
        free = np.isfinite(average.mean_return)
        per_seed_best = [float(np.mean(grid.goal_share["best"][free] > 0.5)) for _, grid in seeds]
        summary_rows.append(
            {
                "maze": maze_name,
                "algo": algo,
                "n_seeds": len(seeds),
                "seeds": " ".join(str(seed) for seed, _ in seeds),
                **headline_metrics([grid for _, grid in seeds], contested.get(maze_name, [])),
                "mean_return": round(float(np.mean(average.mean_return[free])), 4),
                "best_share": round(float(np.mean(average.goal_share["best"][free])), 4),
                "deceptive_share": round(float(np.mean(average.goal_share["deceptive"][free])), 4),
                "ends_nearer_best_share": round(float(np.mean(average.nearer_share["best"][free])), 4)
                if "best" in average.nearer_share
                else "",
                "no_goal_share": round(
                    float(
                        1 - np.mean(average.goal_share["best"][free] + average.goal_share["deceptive"][free])
                    ),
                    4,
                ),
                "cells_mostly_best_per_seed": " ".join(f"{v:.3f}" for v in per_seed_best),
            }
        )
    atomic_write_text(out_dir / f"per_cell{tag}.csv", per_cell.getvalue())
    if summary_rows:
        summary = io.StringIO()
        summary.write(f"# {command}\n")
        writer = csv.DictWriter(summary, fieldnames=list(summary_rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(summary_rows)
        atomic_write_text(out_dir / f"summary{tag}.csv", summary.getvalue())
        atomic_write_text(
            out_dir / f"summary{tag}.md",
            summary_markdown(
                summary_rows,
                pooled_rows(runs, contested),
                command,
                steps,
                "".join(comparison_markdown(comparison_rows(runs, contested, arm)) for arm in REFERENCE_ARMS)
                + contested_cell_markdown(runs, contested),
            ),
        )

    for maze_name in MAZES:
        arms = [(algo, runs[(maze_name, algo)]) for algo in ALGOS if (maze_name, algo) in runs]
        if not arms:
            continue
        figure, axes = plt.subplots(3, len(arms), figsize=(3.4 * len(arms) + 1.2, 10.6), squeeze=False)
        # one colour scale for every arm: 0 .. the largest mean return (above 1 when goals pay every step)
        largest = max(float(np.nanmax(grid.mean_return)) for _, seeds in arms for _, grid in seeds)
        return_scale = max(1.0, largest)
        for column, (algo, seeds) in enumerate(arms):
            average = PerCellEvaluation.average([grid for _, grid in seeds])
            name = ALGO_NAMES[algo]
            footer = f"{len(seeds)} seed(s), {steps or '?'} steps"
            image = plot_per_cell(
                average, ax=axes[0, column], vmax=return_scale, title=f"{name}: mean return\n{footer}"
            )
            share = plot_per_cell(
                average,
                ax=axes[1, column],
                quantity="best_share",
                cmap="RdYlGn",
                title=f"{name}: share reaching best goal\n{footer}",
            )
            if "best" in average.nearer_share:
                plot_per_cell(
                    average,
                    ax=axes[2, column],
                    quantity="best_nearer_share",
                    cmap="RdYlGn",
                    title=f"{name}: share ending nearer\nbest goal (reached or not)",
                )
        figure.colorbar(image, ax=axes[0, :].tolist(), shrink=0.8)
        figure.colorbar(share, ax=axes[1, :].tolist(), shrink=0.8)
        figure.colorbar(share, ax=axes[2, :].tolist(), shrink=0.8)
        atomic_save(
            out_dir / f"{maze_name}{tag}.png", lambda path, f=figure: f.savefig(path, format="png", dpi=130)
        )
        plt.close(figure)
    return summary_rows


def check_env_kwargs(out_dir: Path, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """One results folder holds one env design: ``env_kwargs.json`` records it, a mismatch is refused."""
    recorded = read_json(out_dir / "env_kwargs.json")
    if recorded is None:
        # folders from before the option hold goal_payment="once" runs
        recorded = {"goal_payment": "once"} if any(out_dir.glob("runs/*/*/seed_*/run.json")) else None
    if recorded is not None and recorded != env_kwargs:
        raise ValueError(
            f"--out {out_dir} holds runs made with {recorded}, not {env_kwargs}: choose another --out folder"
        )
    atomic_write_json(out_dir / "env_kwargs.json", env_kwargs)
    return env_kwargs


def run_sweep(
    args: argparse.Namespace, settings: dict[str, dict[str, Any]], env_kwargs: dict[str, Any]
) -> None:
    """Train and evaluate every (seed, maze, arm) of the command line, seed-major."""
    for seed in args.seeds:
        for maze_name in args.mazes:
            for algo in args.algos:
                status = run_one(
                    args.out,
                    maze_name,
                    algo,
                    seed,
                    args.steps,
                    settings[maze_name][algo],
                    args.episodes_per_cell,
                    args.reevaluate,
                    env_kwargs,
                    args.checkpoint_every,
                )
                if status.get("busy"):
                    print(f"{maze_name} {algo} seed {seed}: being trained by another process, skipped")
                    continue
                print(
                    f"{maze_name} {algo} seed {seed}: {status['steps']} steps, "
                    f"{status['steps_per_s']} steps/s, train {status['train_wall_s']} s",
                    flush=True,
                )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=30_000, help="training steps per run")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--mazes", nargs="+", default=list(MAZES), choices=list(MAZES))
    parser.add_argument("--algos", nargs="+", default=["sac", "gsac"], choices=list(ALGOS))
    parser.add_argument("--episodes-per-cell", type=int, default=10)
    parser.add_argument(
        "--checkpoint-every", type=int, default=10_000, help="steps between saved checkpoints (0: none)"
    )
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "results" / "mazes")
    parser.add_argument("--hyperparams-dir", type=Path, default=REPO_ROOT / "zoo_hyperparams")
    parser.add_argument(
        "--goal-payment",
        default="once",
        choices=list(GOAL_PAYMENTS),
        help="how a reached goal pays (env argument goal_payment); one --out folder holds one choice",
    )
    parser.add_argument("--summary-only", action="store_true", help="only redraw CSV and figures")
    parser.add_argument(
        "--summary-tag",
        default="",
        help="suffix of the summary files (e.g. _50k), to keep the summaries of several budgets side by side",
    )
    parser.add_argument(
        "--reevaluate", action="store_true", help="re-run the per-cell evaluation of finished runs"
    )
    args = parser.parse_args(argv)
    command = "python benchmarks/mazes.py " + " ".join(argv if argv is not None else sys.argv[1:])
    start = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)

    import torch

    torch.set_num_threads(1)
    settings = {maze: checked_hyperparams(env_id, args.hyperparams_dir) for maze, env_id in MAZES.items()}
    env_kwargs = check_env_kwargs(args.out, {"goal_payment": args.goal_payment})
    if not args.summary_only:
        if not (args.out / "geometry.csv").is_file():
            gammas = settings["SMaze"]["gsac"].get("gammas", [SAC_GAMMA] * 2)
            rows = measure_geometry(args.out, gammas, args.goal_payment)
            plot_geometry(rows, args.out)
        if not (args.out / "render.png").is_file():
            try:
                plot_renders(args.out)
            except Exception as error:  # no OpenGL back end for MuJoCo on this machine
                print(f"render.png skipped: MuJoCo rendering failed ({error})")
        # every command that trained runs into this folder (workers may run side by side), once each
        commands_path = args.out / "COMMAND.txt"
        commands = commands_path.read_text().splitlines() if commands_path.is_file() else []
        if command not in commands:
            atomic_write_text(commands_path, "\n".join(commands + [command]) + "\n")
        # seed-major order: both algorithms on both mazes get their first seeds before anyone gets a fifth
        # every arm alike: denormal floats (e.g. Adam moments of dead ReLU units) flushed to zero, which
        # GSAC's train() does by itself (flush_denormals=True); without it stock SAC slows down as they
        # accumulate. The caller's setting is restored afterwards.
        with denormals_flushed():
            run_sweep(args, settings, env_kwargs)
    for row in summarize(args.out, args.steps, command, args.summary_tag):
        print(row)
    print(f"wall time {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
