"""SAC against GSAC (D = 1) in the continuous deceptive mazes: which goal is reached from each start cell.

Three stages, each resumable (a finished file is never recomputed, every file is written atomically):

1. ``geometry``: the scripted controller's arrival times at both goals from every cell, and the goal a
   ``gamma = 0.99`` agent and a ``Phi_1`` (GSAC) agent would prefer at those times -> ``geometry.csv``,
   ``geometry.png``, and the mazes' top views -> ``render.png``;
2. training, a configuration of ``sb3_delayed.compare.compare``: the study's arms (``ARMS``: an algorithm
   and the options it sets on its ``zoo_hyperparams/{sac,gsac}.yml`` entry, written as compare arm specs by
   :func:`arm_spec`) x ``--mazes`` x ``--seeds`` trained to ``--steps``, evaluated and checkpointed every
   ``--checkpoint-every`` steps with every checkpoint's model kept (``keep_models``). compare resumes a
   killed run from its newest checkpoint, extends a run to a larger ``--steps`` and shares a sweep between
   commands (``--workers N`` local processes); ``sb3_delayed.compare.storage`` has the layout
   (``runs/<env>/<arm>/seed_<s>/``, ``models/<env>/<arm>/seed_<s>/``, ``<env>`` e.g.
   ``sb3_delayed__UMaze-v0``). Then every run whose history reaches ``--steps`` is evaluated once per
   cell, its model at exactly that budget -> ``runs/<env>/<arm>/seed_<s>/cells_<steps>.{npz,json}``
   (``--reevaluate`` evaluates again);
3. summary (``benchmarks/maze_summary.py``) of the evaluations at ``--steps``: per-cell CSV, per-(maze,
   arm) summary CSV and Markdown, and one figure per maze (``<maze><tag>.png``).

Usage::

    python benchmarks/mazes.py --steps 30000 --seeds 0 1 2 3 4     # the sweep (resumes)
    python benchmarks/mazes.py --steps 60000 --seeds 0 1 2 3 4     # extends the 30k runs to 60k
    python benchmarks/mazes.py --summary-only                      # redraw from finished runs
    python benchmarks/mazes.py --summary-only --steps 30000        # the 30k evaluations, even if extended

The evaluations of several budgets stay side by side (``cells_30000``, ``cells_60000``): a run extended
beyond a budget keeps that budget's evaluation, and a budget below a run's steps is evaluated from the
model kept at that checkpoint. One ``--out`` folder holds one env design (``env_kwargs.json``). A folder
written by earlier versions of this script (``runs/<maze>/<algo>/seed_<s>/grid.npz``, ``budget_<S>/``,
``models/<maze>/...``) is converted once, when the script first meets it (:func:`convert_legacy`).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    # run as a script: the script's folder must not shadow the ``mujoco`` package with benchmarks/mujoco.py,
    # and ``benchmarks`` is imported as a package from the repository root
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

import sb3_delayed  # noqa: E402, F401  (registers the maze ids)
from benchmarks._common import (  # noqa: E402
    EvalHistory,
    atomic_save,
    atomic_write_json,
    checkpoint_root,
    kept_model_path,
    load_checkpoint_model,
    read_json,
    run_dir,
)
from benchmarks.maze_geometry import (  # noqa: E402, F401  (MAZES, contested_cells: re-exported)
    MAZES,
    SAC_GAMMA,
    contested_cells,
    measure_geometry,
    plot_geometry,
    plot_renders,
)
from sb3_delayed.compare.arms import parse_arm, read_entry  # noqa: E402
from sb3_delayed.discount import DelayedDiscount  # noqa: E402
from sb3_delayed.envs.point_maze import GOAL_PAYMENTS  # noqa: E402
from sb3_delayed.evaluation import PerCellEvaluation, evaluate_per_cell  # noqa: E402
from sb3_delayed.gsac.precision import denormals_flushed  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parent.parent
#: GSAC's default criterion ``Phi_0 + 0.1 Phi_1`` with the "mass" actor, and it counted from the episode start
W01 = {"entropy_scale": "mass", "delay_weights": [1.0, 0.1]}
W01_EPISODE = {**W01, "criterion_origin": "episode"}
#: ``DelayedDiscount.toward_geometric(0.99, 0.997, 3)``: the weights of the arm ``gsac_toward997``
TOWARD_997 = DelayedDiscount.toward_geometric(0.99, 0.997, 3)
#: Arms of the study: the base algorithm (its ``zoo_hyperparams`` entry) and the arguments the arm sets on
#: top of that entry. ``sac`` and ``gsac`` are the shipped entries; the others are the candidate fixes and
#: baselines of the maze study (README, "Continuous mazes"), each changing one thing.
ARMS: dict[str, tuple[str, dict[str, Any]]] = {
    "sac": ("sac", {}),
    # SAC with the horizon of Phi_1: Phi_1 / mass has mean delay 2 gamma / (1 - gamma) = 198 steps
    "sac_g995": ("sac", {"gamma": 0.995}),
    # the smallest geometric discount that prefers the best goal from every contested cell (> 0.9961)
    "sac_g997": ("sac", {"gamma": 0.997}),
    # the control of gsac_episode_tl: SAC with the long horizon and the time limit ending the episode's task
    # (a stationary critic: its values cannot know the time left)
    "sac_g997_tl": ("sac", {"gamma": 0.997, "replay_buffer_kwargs": {"handle_timeout_termination": False}}),
    # the paper's actor (GSAC's default before the maze study); gsac.yml's maze entries are "mass".
    # These arms keep the paper's criterion Phi_1 (GSAC's default when they were run)
    "gsac": ("gsac", {"entropy_scale": "step", "delay_weights": [0.0, 1.0]}),
    "gsac_mass": ("gsac", {"entropy_scale": "mass", "delay_weights": [0.0, 1.0]}),
    "gsac_mass_n8": ("gsac", {"entropy_scale": "mass", "n_steps": 8, "delay_weights": [0.0, 1.0]}),
    "gsac_n16": ("gsac", {"n_steps": 16, "delay_weights": [0.0, 1.0]}),
    # Phi_0 + 0.1 Phi_1: the far goal from every contested cell (criteria screen) with the current step
    # weighing 10 times more than under Phi_1 (the MuJoCo diagnosis of Ant)
    "gsac_w01": ("gsac", W01),
    # the same criterion counted from the episode start (time-consistent: the elapsed step is observed), the
    # time limit kept as a truncation (GSAC's behaviour under "episode" when this arm was run)
    "gsac_episode": ("gsac", {**W01_EPISODE, "replay_buffer_kwargs": {"handle_timeout_termination": True}}),
    # the time-consistent criterion on the finite horizon it is counted over: the time limit ends it (SB3's
    # replay buffer then stores time-limit truncations as terminations; GSAC's behaviour under "episode"
    # since this arm was measured), so no target bootstraps from an elapsed step the critics never trained on
    "gsac_episode_tl": (
        "gsac",
        {**W01_EPISODE, "replay_buffer_kwargs": {"handle_timeout_termination": False}},
    ),
    # the time-consistent criterion, a time-limit truncation bootstrapping from its last step's elapsed count
    # (GSAC's truncated_elapsed_step="last"), the time limit staying a truncation
    "gsac_episode_last": (
        "gsac",
        {
            **W01_EPISODE,
            "truncated_elapsed_step": "last",
            "replay_buffer_kwargs": {"handle_timeout_termination": True},
        },
    ),
    # a criterion that does not rise (TOWARD_997): a decreasing eta within 6% of 0.997^t up to step 200, every
    # level bootstrapping with gamma 0.99 (stationary, no time index)
    "gsac_toward997": (
        "gsac",
        {
            "entropy_scale": "mass",
            "delay": 3,
            "gammas": [0.99] * 4,
            "delay_weights": [float(f"{w:.6g}") for w in TOWARD_997.weights],
        },
    ),
    # the stationary candidate: a termination enters an absorbing state paying (1 - gamma_0) r per step
    "gsac_absorbing": ("gsac", {**W01, "terminal_targets": "absorbing"}),
}
ALGO_NAMES = {
    "sac": "SAC",
    "sac_g995": "SAC (gamma 0.995)",
    "sac_g997": "SAC (gamma 0.997)",
    "sac_g997_tl": "SAC (gamma 0.997, time limit ends it)",
    "gsac": "GSAC (D=1, step)",
    "gsac_mass": "GSAC (D=1, mass)",
    "gsac_mass_n8": "GSAC (D=1, mass, n=8)",
    "gsac_n16": "GSAC (D=1, n=16)",
    "gsac_w01": "GSAC (D=1, mass, Phi_0 + 0.1 Phi_1)",
    "gsac_episode": "GSAC (Phi_0 + 0.1 Phi_1, from the episode start)",
    "gsac_absorbing": "GSAC (Phi_0 + 0.1 Phi_1, absorbing terminal targets)",
    "gsac_toward997": "GSAC (D=3, toward gamma 0.997: a decreasing criterion)",
    "gsac_episode_tl": "GSAC (Phi_0 + 0.1 Phi_1, from the episode start, time limit ends it)",
    "gsac_episode_last": "GSAC (Phi_0 + 0.1 Phi_1, from the episode start, truncation at its last step)",
}
ALGOS = tuple(ARMS)
#: evaluation episodes of compare's learning curve (every ``--checkpoint-every`` steps)
EVAL_EPISODES = 10


# ----------------------------------------------------------------------------------------------
# Arms as compare arm specs
# ----------------------------------------------------------------------------------------------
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


def arm_spec(arm: str) -> str:
    """The ``sb3-delayed compare`` spec of an arm of ``ARMS`` (``ALGO:KEY=VALUE,...@NAME``); ``ValueError``
    unless it parses back to that arm's algorithm, overrides and name."""
    algo, overrides = ARMS[arm]
    options = ",".join(f"{key}={override_text(value)}" for key, value in overrides.items())
    spec = f"{algo}:{options}@{arm}" if options else f"{algo}@{arm}"
    parsed = parse_arm(spec)
    if (parsed.algo, parsed.overrides, parsed.name) != (algo, overrides, arm):
        raise ValueError(f"arm {arm!r}: the spec {spec!r} reads back as {parsed}")
    return spec


def arm_class(arm: str):
    """SAC or GSAC, the algorithm an arm trains."""
    from stable_baselines3 import SAC

    from sb3_delayed import GSAC

    return SAC if ARMS[arm][0] == "sac" else GSAC


# ----------------------------------------------------------------------------------------------
# Stage 2: training (compare), then the per-cell evaluation at the budget
# ----------------------------------------------------------------------------------------------
def train(args: argparse.Namespace, env_kwargs: dict[str, Any], command: str) -> None:
    """Train every (seed, maze, arm) of the command line to ``--steps`` with compare (seed-major), an
    evaluation and a checkpoint every ``--checkpoint-every`` steps, each checkpoint's model kept."""
    from sb3_delayed.compare.sweep import compare

    # every arm alike: denormal floats (e.g. Adam moments of dead ReLU units) flushed to zero, which GSAC's
    # train() does by itself; without it stock SAC slows down as they accumulate. (It reaches the runs of
    # this process, --workers 1; worker processes keep their default.)
    with denormals_flushed():
        compare(
            [MAZES[maze] for maze in args.mazes],
            [arm_spec(arm) for arm in args.algos],
            args.seeds,
            [args.steps],
            args.out,
            conf_dir=args.hyperparams_dir,
            env_kwargs=env_kwargs,
            eval_freq=args.checkpoint_every,
            eval_episodes=EVAL_EPISODES,
            checkpoint_freq=args.checkpoint_every,
            keep_models=True,
            workers=args.workers,
            random_scores=False,
            report=False,
            command=command,
        )


def cells_path(out_dir: Path, maze: str, arm: str, seed: int, steps: int) -> Path:
    """The per-cell evaluation of a run at ``steps`` (``.npz``; its record: the same name, ``.json``)."""
    return run_dir(out_dir, MAZES[maze], arm, seed) / f"cells_{steps}.npz"


def model_at(out_dir: Path, maze: str, arm: str, seed: int, steps: int) -> Path | None:
    """The run's model at exactly ``steps`` as :func:`load_checkpoint_model` reads it: its checkpoint there
    (a folder), else the model kept at that checkpoint (``model_<steps>.zip``); ``None`` without either."""
    checkpoint = checkpoint_root(out_dir, MAZES[maze], arm, seed) / f"ckpt_{steps:010d}"
    if (checkpoint / "model.zip").is_file():
        return checkpoint
    kept = kept_model_path(out_dir, MAZES[maze], arm, seed, steps)
    return kept if kept.is_file() else None


def evaluate_run(
    out_dir: Path,
    maze: str,
    arm: str,
    seed: int,
    steps: int,
    episodes: int,
    env_kwargs: dict[str, Any],
    reevaluate: bool = False,
) -> dict[str, Any] | None:
    """The record of the run's per-cell evaluation at ``steps``, made once (again with ``reevaluate``
    while the model is there); ``None`` while the run has no model at ``steps`` (it has not reached them,
    or kept no model there)."""
    grid_path = cells_path(out_dir, maze, arm, seed, steps)
    record = read_json(grid_path.with_suffix(".json")) if grid_path.is_file() else None
    model_path = model_at(out_dir, maze, arm, seed, steps)
    if record is not None and not (reevaluate and model_path is not None):
        return record
    if model_path is None:
        print(f"{maze} {arm} seed {seed}: no model at {steps} steps to evaluate", flush=True)
        return None
    start = time.perf_counter()
    evaluation = evaluate_per_cell(
        load_checkpoint_model(model_path),
        MAZES[maze],
        episodes_per_cell=episodes,
        seed=1000 + seed,
        env_kwargs=env_kwargs,
    )
    atomic_save(grid_path, evaluation.save)
    record = {"maze": maze, "env_id": MAZES[maze], "arm": arm, "seed": seed, "steps": steps,
              "episodes_per_cell": episodes, "eval_wall_s": round(time.perf_counter() - start, 1),
              "env_kwargs": env_kwargs}  # fmt: skip
    atomic_write_json(grid_path.with_suffix(".json"), record)
    print(f"{maze} {arm} seed {seed}: evaluated at {steps} steps ({record['eval_wall_s']} s)", flush=True)
    return record


def finished_runs(
    out_dir: Path, steps: int | None
) -> dict[tuple[str, str], list[tuple[int, PerCellEvaluation]]]:
    """Per (maze, arm), the seeds and per-cell evaluations of the runs evaluated at ``steps`` (``None``:
    each run's largest evaluated budget), seeds in the order of their folders."""
    newest: dict[Path, tuple[dict[str, Any], Path]] = {}
    for path in sorted(out_dir.glob(f"runs/*/*/seed_*/cells_{steps if steps is not None else '*'}.json")):
        record = read_json(path)
        if record is None or not path.with_suffix(".npz").is_file():
            continue
        if path.parent not in newest or record["steps"] > newest[path.parent][0]["steps"]:
            newest[path.parent] = (record, path.with_suffix(".npz"))
    runs: dict[tuple[str, str], list[tuple[int, PerCellEvaluation]]] = {}
    for record, grid_path in newest.values():
        runs.setdefault((record["maze"], record["arm"]), []).append(
            (record["seed"], PerCellEvaluation.load(str(grid_path)))
        )
    return runs


# ----------------------------------------------------------------------------------------------
# The layout of earlier versions of this script, converted once
# ----------------------------------------------------------------------------------------------
def legacy_runs(out_dir: Path) -> list[tuple[str, str, int]]:
    """``(maze, arm, seed)`` of every run still in the earlier layout (``runs/<maze>/<arm>/seed_<s>/``,
    ``models/<maze>/<arm>/seed_<s>[.zip]``)."""
    found = set()
    for path in [*out_dir.glob("runs/*/*/seed_*"), *out_dir.glob("models/*/*/seed_*")]:
        if path.parent.parent.name in MAZES:
            seed = int(path.name.removeprefix("seed_").removesuffix(".zip"))
            found.add((path.parent.parent.name, path.parent.name, seed))
    return sorted(found)


def _trained_by_a_live_process(out_dir: Path) -> list[Path]:
    """The earlier layout's run locks (``running.pid``) whose process is alive."""
    live = []
    for lock in out_dir.glob("runs/*/*/seed_*/running.pid"):
        try:
            os.kill(int(lock.read_text()), 0)
            live.append(lock)
        except (OSError, ValueError):
            pass
    return live


def legacy_entry(
    out_dir: Path, arm: str, env_id: str, hyperparams: dict[str, Any] | None, hyperparams_dir: Path
) -> dict[str, Any] | None:
    """The compare entry of a converted run: the arm's entry now where the run recorded the same
    hyperparameters, else the recorded ones (compare then refuses to extend it under this arm's name);
    ``None`` where none were recorded."""
    from sb3_delayed.compare.sweep import arm_entries, config_files

    if hyperparams is None:
        return None
    env_kwargs = read_json(out_dir / "env_kwargs.json") or {"goal_payment": "once"}  # (as check_env_kwargs)
    parsed = parse_arm(arm_spec(arm))
    files = config_files({parsed.algo}, hyperparams_dir, None)
    entry = json.loads(json.dumps(arm_entries([parsed], env_id, files, env_kwargs)[0][arm], default=str))
    trained_with = {key: value for key, value in entry.items() if key not in ("n_timesteps", "env_kwargs")}
    if trained_with == hyperparams:
        return entry
    print(f"  {env_id} {arm}: trained with {hyperparams}, not the arm's entry now: not extended by compare")
    return {**hyperparams, "env_kwargs": env_kwargs}


def convert_evaluations(out_dir: Path, maze: str, arm: str, seed: int) -> list[dict[str, Any]]:
    """Every per-cell evaluation the run holds (``grid.npz`` + ``run.json``, and those of ``budget_<S>/``)
    as ``cells_<steps>.{npz,json}``, and its ``training.csv``; returns the old records."""
    old_run = out_dir / "runs" / maze / arm / f"seed_{seed}"
    records = []
    for folder in [old_run, *sorted(old_run.glob("budget_*"))]:
        record = read_json(folder / "run.json")
        if record is None or not (folder / "grid.npz").is_file():
            continue
        grid_path = cells_path(out_dir, maze, arm, seed, int(record["steps"]))
        atomic_save(grid_path, lambda path, source=folder / "grid.npz": shutil.copyfile(source, path))
        atomic_write_json(
            grid_path.with_suffix(".json"),
            {"maze": maze, "env_id": MAZES[maze], "arm": arm, "seed": seed, "steps": int(record["steps"]),
             "episodes_per_cell": record.get("episodes_per_cell"), "eval_wall_s": record.get("eval_wall_s"),
             "env_kwargs": record.get("env_kwargs", {}), "earlier_run_json": record},
        )  # fmt: skip
        records.append(record)
    if (old_run / "training.csv").is_file():
        target = run_dir(out_dir, MAZES[maze], arm, seed) / "training.csv"
        atomic_save(target, lambda path: shutil.copyfile(old_run / "training.csv", path))
    return records


def saved_model_steps(path: Path) -> int:
    """The ``num_timesteps`` a saved SB3 model records (read from the zip; the model is not built)."""
    with zipfile.ZipFile(path) as archive:
        return int(json.loads(archive.read("data"))["num_timesteps"])


def convert_models(out_dir: Path, maze: str, arm: str, seed: int) -> None:
    """Move the run's step models (``step_<n>.zip``) to compare's ``model_<steps>.zip``."""
    for path in (out_dir / "models" / maze / arm / f"seed_{seed}").glob("step_*.zip"):
        target = kept_model_path(out_dir, MAZES[maze], arm, seed, int(path.stem.removeprefix("step_")))
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(path, target)


def resume_point(
    out_dir: Path, maze: str, arm: str, seed: int, records: list[dict[str, Any]]
) -> dict[str, Any] | None:
    """Where a converted run goes on from: the steps, the model there, the training time and the
    hyperparameters, from ``trained.json`` (else the newest ``run.json``: a finished run) or, when newer,
    ``progress.json`` (a run killed while training). The model is the step model saved at those steps, as
    compare's checkpoints hold it (before that step's gradient update), else the final ``seed_<s>.zip``
    (saved after it). ``None`` without that model or ``replay_buffer.pkl``."""
    old_models = out_dir / "models" / maze / arm / f"seed_{seed}"
    trained = read_json(old_models / "trained.json") or max(records, key=lambda r: r["steps"], default={})
    progress = read_json(old_models / "progress.json") or {}
    source = progress if progress.get("steps", 0) > trained.get("steps", 0) else trained
    steps = int(source.get("steps", 0))
    kept = kept_model_path(out_dir, MAZES[maze], arm, seed, steps)
    model = kept if kept.is_file() or source is progress else old_models.with_suffix(".zip")
    if not steps or not model.is_file() or not (old_models / "replay_buffer.pkl").is_file():
        return None
    known = [record["hyperparams"] for record in [source, *records] if record.get("hyperparams") is not None]
    return {"steps": steps, "model": model, "wall_s": float(source.get("train_wall_s") or 0.0),
            "hyperparams": known[0] if known else None, "done": source is trained}  # fmt: skip


def write_legacy_checkpoint(out_dir: Path, maze: str, arm: str, seed: int, point: dict[str, Any]) -> bool:
    """compare's checkpoint ``ckpt_<steps>/`` of a resume point (model, ``replay_buffer.npz`` from the
    earlier ``replay_buffer.pkl``, ``state.json`` with an empty evaluation history); False, and nothing
    written, unless the model and the buffer hold the point's steps."""
    from stable_baselines3.common.save_util import load_from_pkl

    from sb3_delayed.compare.runs import write_checkpoint

    steps = point["steps"]
    model = arm_class(arm).load(point["model"], device="cpu")
    buffer = load_from_pkl(out_dir / "models" / maze / arm / f"seed_{seed}" / "replay_buffer.pkl")
    held = buffer.buffer_size if buffer.full else buffer.pos
    if model.num_timesteps != steps or held != min(steps, buffer.buffer_size):
        print(
            f"  {maze} {arm} seed {seed}: model at {model.num_timesteps} steps, {held} stored: no checkpoint"
        )
        return False
    model.replay_buffer = buffer
    state = {"timesteps": steps, "evaluations": EvalHistory().to_dict(), "wall_time_s": point["wall_s"],
             "resumes": 0}  # fmt: skip
    write_checkpoint(checkpoint_root(out_dir, MAZES[maze], arm, seed), model, MAZES[maze], state)
    return True


def write_legacy_run(
    out_dir: Path, maze: str, arm: str, seed: int, point: dict[str, Any], hyperparams_dir: Path
) -> None:
    """compare's ``run.json`` of a converted run (it reached the point's steps, with the entry it was trained
    with) and its evaluation history, empty."""
    env_id, new_run = MAZES[maze], run_dir(out_dir, MAZES[maze], arm, seed)
    info = {"env_id": env_id, "arm": arm, "algo": ARMS[arm][0], "seed": seed, "seeds_used": [seed],
            "timesteps": point["steps"], "target_timesteps": point["steps"], "resumes": 0,
            "wall_time_s": point["wall_s"], "status": "done" if point["done"] else "partial",
            "converted": "from an earlier layout of benchmarks/mazes.py, history from here on"}  # fmt: skip
    entry = legacy_entry(out_dir, arm, env_id, point["hyperparams"], hyperparams_dir)
    if entry is not None:
        info["entry"] = entry
    EvalHistory().save_csv(new_run / "evaluations.csv")
    atomic_write_json(new_run / "run.json", info)


def convert_run(out_dir: Path, maze: str, arm: str, seed: int, hyperparams_dir: Path) -> None:
    """One run of the earlier layout in compare's (:func:`convert_legacy`); its old files are removed once
    the new ones are written."""
    records = convert_evaluations(out_dir, maze, arm, seed)
    convert_models(out_dir, maze, arm, seed)
    point = resume_point(out_dir, maze, arm, seed, records)
    if point is not None and write_legacy_checkpoint(out_dir, maze, arm, seed, point):
        write_legacy_run(out_dir, maze, arm, seed, point, hyperparams_dir)
    elif records:  # no checkpoint to go on from: done at its newest evaluated budget, as it was
        newest = max(records, key=lambda record: record["steps"])
        point = {"steps": int(newest["steps"]), "wall_s": float(newest.get("train_wall_s") or 0.0),
                 "hyperparams": newest.get("hyperparams"), "done": True}  # fmt: skip
        write_legacy_run(out_dir, maze, arm, seed, point, hyperparams_dir)
    final = out_dir / "models" / maze / arm / f"seed_{seed}.zip"
    if final.is_file():  # kept where no step model of its steps is
        kept = kept_model_path(out_dir, MAZES[maze], arm, seed, saved_model_steps(final))
        os.replace(final, kept) if not kept.is_file() else final.unlink()
    shutil.rmtree(out_dir / "runs" / maze / arm / f"seed_{seed}", ignore_errors=True)
    shutil.rmtree(out_dir / "models" / maze / arm / f"seed_{seed}", ignore_errors=True)


def convert_legacy(out_dir: Path, hyperparams_dir: Path = REPO_ROOT / "zoo_hyperparams") -> int:
    """
    Convert a results folder of earlier versions of this script to compare's layout, once; returns the
    number of runs converted. Per run (``runs/<maze>/<arm>/seed_<s>/`` and ``models/<maze>/...``):

    - every per-cell evaluation (``grid.npz`` + ``run.json``, and those kept in ``budget_<S>/``) ->
      ``runs/<env>/<arm>/seed_<s>/cells_<S>.{npz,json}`` (the old ``run.json`` inside the record), and
      ``training.csv`` beside them;
    - the step models ``step_<n>.zip`` and the final model -> ``models/<env>/<arm>/seed_<s>/model_<n>.zip``;
    - where the final model (or the newer checkpoint of a run killed while training) and its replay buffer
      exist: compare's checkpoint ``ckpt_<steps>/`` and a ``run.json`` saying the run reached those steps,
      so compare extends it to a larger budget instead of training it again. Its evaluation history
      (``evaluations.csv``) starts empty, at the converted step: the learning curve of an extended run
      begins there;
    - a run evaluated without the models to go on from (a folder copied without ``models/``) gets a
      ``run.json`` saying it reached its newest evaluated budget, so a command at that budget leaves it
      alone; a larger budget trains it again from the start, its evaluations kept.

    The old files of a run are removed only after its new ones are written; a folder a live process of the
    earlier script is still training (its ``running.pid``) is refused.
    """
    live = _trained_by_a_live_process(out_dir)
    if live:
        raise RuntimeError(
            f"{out_dir}: runs are being trained by the earlier script ({live[0]}): convert later"
        )
    runs = legacy_runs(out_dir)
    for maze, arm, seed in runs:
        convert_run(out_dir, maze, arm, seed, hyperparams_dir)
    for top in ("runs", "models"):
        for maze in MAZES:
            for folder in sorted((out_dir / top / maze).glob("**/"), reverse=True):
                if not any(folder.iterdir()):
                    folder.rmdir()
    return len(runs)


def draw_geometry(args: argparse.Namespace) -> None:
    """Stage 1, once per folder: ``geometry.csv`` and ``.png`` (GSAC's gammas of the S-maze entry), and
    ``render.png`` where MuJoCo can render."""
    if not (args.out / "geometry.csv").is_file():
        entry = read_entry(args.hyperparams_dir / "gsac.yml", MAZES["SMaze"])
        plot_geometry(
            measure_geometry(args.out, entry.get("gammas", [SAC_GAMMA] * 2), args.goal_payment), args.out
        )
    if not (args.out / "render.png").is_file():
        try:
            plot_renders(args.out)
        except Exception as error:  # no OpenGL back end for MuJoCo on this machine
            print(f"render.png skipped: MuJoCo rendering failed ({error})")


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


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=30_000, help="training steps per run")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    parser.add_argument("--mazes", nargs="+", default=list(MAZES), choices=list(MAZES))
    parser.add_argument("--algos", nargs="+", default=["sac", "gsac"], choices=list(ALGOS))
    parser.add_argument("--episodes-per-cell", type=int, default=10)
    parser.add_argument(
        "--checkpoint-every", type=int, default=10_000, help="steps between evaluations and checkpoints"
    )
    parser.add_argument("--workers", type=int, default=1, help="local processes, one run each")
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
    return parser


def main(argv: list[str] | None = None) -> None:
    from benchmarks.maze_summary import summarize  # (it reads this module's arm names)

    parser = make_parser()
    args = parser.parse_args(argv)
    if not args.summary_only and (args.checkpoint_every <= 0 or args.steps % args.checkpoint_every):
        parser.error(f"--checkpoint-every ({args.checkpoint_every}) must divide --steps ({args.steps})")
    command = "python benchmarks/mazes.py " + " ".join(argv if argv is not None else sys.argv[1:])
    start = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    env_kwargs = check_env_kwargs(args.out, {"goal_payment": args.goal_payment})
    if legacy_runs(args.out):
        print(f"{args.out} holds runs in the layout of an earlier version of this script: converting them")
        convert_legacy(args.out, args.hyperparams_dir)
    if not args.summary_only:
        draw_geometry(args)
        train(args, env_kwargs, command)
        for seed in args.seeds:
            for maze in args.mazes:
                for arm in args.algos:
                    run = (args.out, maze, arm, seed, args.steps)
                    evaluate_run(*run, args.episodes_per_cell, env_kwargs, args.reevaluate)
    for row in summarize(
        args.out, finished_runs(args.out, args.steps), args.steps, command, args.summary_tag
    ):
        print(row)
    print(f"wall time {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
