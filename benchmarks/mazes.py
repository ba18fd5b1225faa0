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
3. summary (``sb3_delayed.experiments.maze_summary``) of the evaluations at ``--steps``: per-cell CSV,
   per-(maze, arm) summary CSV and Markdown, and one figure per maze (``<maze><tag>.png``).

Usage::

    python benchmarks/mazes.py --steps 30000 --seeds 0 1 2 3 4     # the sweep (resumes)
    python benchmarks/mazes.py --steps 60000 --seeds 0 1 2 3 4     # extends the 30k runs to 60k
    python benchmarks/mazes.py --summary-only                      # redraw from finished runs
    python benchmarks/mazes.py --summary-only --steps 30000        # the 30k evaluations, even if extended

The evaluations of several budgets stay side by side (``cells_30000``, ``cells_60000``): a run extended
beyond a budget keeps that budget's evaluation, and a budget below a run's steps is evaluated from the
model kept at that checkpoint. One ``--out`` folder holds one env design (``env_kwargs.json``).
"""

from __future__ import annotations

import argparse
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

import sb3_delayed  # noqa: E402, F401  (registers the maze ids)
from benchmarks._common import (  # noqa: E402
    SAC_G997_NOENT_ARGS,
    SAC_G997_NOENT_N8_ARGS,
    TOWARD_999_NOENT_ARGS,
    TOWARD_999_NOENT_N3_ARGS,
    TOWARD_999_NOENT_N8_ARGS,
    arm_spec_of,
    atomic_save,
    atomic_write_json,
    read_json,
    run_dir,
    toward_args,
)
from sb3_delayed.compare.arms import parse_arm, read_entry  # noqa: E402
from sb3_delayed.compare.models import load_run_model, run_env_wrapper  # noqa: E402
from sb3_delayed.envs.point_maze import GOAL_PAYMENTS  # noqa: E402
from sb3_delayed.evaluation import PerCellEvaluation, evaluate_per_cell  # noqa: E402
from sb3_delayed.experiments.maze_geometry import (  # noqa: E402, F401  (MAZES, contested_cells: re-exported)
    MAZES,
    SAC_GAMMA,
    contested_cells,
    measure_geometry,
    plot_geometry,
    plot_renders,
)
from sb3_delayed.experiments.maze_summary import summarize  # noqa: E402
from sb3_delayed.gsac.precision import denormals_flushed  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parent.parent
#: GSAC's default criterion ``Phi_0 + 0.1 Phi_1`` with the "mass" actor, and it counted from the episode start
W01 = {"entropy_scale": "mass", "delay_weights": [1.0, 0.1]}
W01_EPISODE = {**W01, "criterion_origin": "episode"}
#: SB3's replay buffer stores a time-limit truncation as a termination: the time limit ends the task
TIME_LIMIT_ENDS_IT = {"replay_buffer_kwargs": {"handle_timeout_termination": False}}


#: the arm ``gsac_toward997``: the horizon of gamma 0.997 from levels that bootstrap with 0.99
TOWARD_997_ARGS = toward_args(0.997)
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
    "sac_g997_tl": ("sac", {"gamma": 0.997, **TIME_LIMIT_ENDS_IT}),
    # the same with the time left observed (rl-zoo's TimeFeatureWrapper), so that its values can know it: the
    # control of gsac_episode_tl that a time-aware SAC user would set up
    "sac_g997_tl_time": (
        "sac",
        {
            "gamma": 0.997,
            **TIME_LIMIT_ENDS_IT,
            "env_wrapper": ["rl_zoo3.wrappers.TimeFeatureWrapper"],
        },
    ),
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
    "gsac_episode_tl": ("gsac", {**W01_EPISODE, **TIME_LIMIT_ENDS_IT}),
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
    # a criterion that does not rise: a decreasing eta within 6% of 0.997^t up to step 200, every level
    # bootstrapping with gamma 0.99 (stationary, no time index)
    "gsac_toward997": ("gsac", TOWARD_997_ARGS),
    # the same criterion counted from the episode start, the time limit ending it: gsac_episode_tl's deadline
    # without its rising weights
    "gsac_toward997_episode_tl": (
        "gsac",
        {**TOWARD_997_ARGS, "criterion_origin": "episode", **TIME_LIMIT_ENDS_IT},
    ),
    # the stationary candidate: a termination enters an absorbing state paying (1 - gamma_0) r per step
    "gsac_absorbing": ("gsac", {**W01, "terminal_targets": "absorbing"}),
    # the hover diagnosis (one change each against sac_g997 / gsac_w01, same seeds): SAC at gamma 0.997 as
    # GSAC delay 0 (SAC's update) with targets that do not back up the entropy bonus (the actor keeps it)
    "sac_g997_noent": ("gsac", SAC_G997_NOENT_ARGS),
    # the same with 8-step targets: a hover loop's per-sample TD error n (1 - gamma) V is then 8 times SAC's,
    # above the critic's measured error next to a goal (maze_hover.py: 0.011-0.014 from 30k on, against
    # (1 - 0.997) V = 0.003)
    "sac_g997_noent_n8": ("gsac", SAC_G997_NOENT_N8_ARGS),
    # SAC at gamma 0.997 with the learnt temperature starting at 0.01 instead of 1
    "sac_g997_alpha001": ("sac", {"gamma": 0.997, "ent_coef": "auto_0.01"}),
    # GSAC's default criterion with targets that do not back up the entropy bonus
    "gsac_w01_noent": ("gsac", {**W01, "backup_entropy": False}),
    # the decreasing far-sighted criterion with targets that do not back up the entropy bonus
    "gsac_toward997_noent": ("gsac", {**TOWARD_997_ARGS, "backup_entropy": False}),
    # the same depth aimed at gamma 0.999: the decreasing D=3 criterion that prefers the far goal from every
    # contested cell of the every-step mazes (toward 0.997 at D=3 prefers it from 6 of 8; maze_criteria.py)
    "gsac_toward999_noent": ("gsac", TOWARD_999_NOENT_ARGS),
    # the same with 8-step targets (one change, as sac_g997_noent_n8 against sac_g997_noent)
    "gsac_toward999_noent_n8": ("gsac", TOWARD_999_NOENT_N8_ARGS),
    # the same on the shared layout (one trunk per twin, a head per level), one change: 1.14x SB3 SAC's
    # env-steps/s where the separate layout makes 0.38-0.45x (docs/results/throughput.md)
    "gsac_toward999_noent_n8_shared": ("gsac", {**TOWARD_999_NOENT_N8_ARGS, "critic_layout": "shared"}),
    # the same with 3-step targets, one change: the 8-step ones undervalue Ant's start (MuJoCo study)
    "gsac_toward999_noent_n3_shared": ("gsac", {**TOWARD_999_NOENT_N3_ARGS, "critic_layout": "shared"}),
    # GSAC's default criterion on the shared layout (one trunk per twin, a head per level): issue of the
    # default layout, one change against gsac_w01
    "gsac_w01_shared": ("gsac", {**W01, "critic_layout": "shared"}),
}
ALGO_NAMES = {
    "sac": "SAC (gamma 0.99)",
    "sac_g995": "SAC (gamma 0.995)",
    "sac_g997": "SAC (gamma 0.997)",
    "sac_g997_tl": "SAC (gamma 0.997, time limit ends it)",
    "sac_g997_tl_time": "SAC (gamma 0.997, time limit ends it, time left observed)",
    "gsac": "GSAC (D=1, step)",
    "gsac_mass": "GSAC (D=1, mass)",
    "gsac_mass_n8": "GSAC (D=1, mass, n=8)",
    "gsac_n16": "GSAC (D=1, n=16)",
    "gsac_w01": "GSAC default (Phi_0 + 0.1 Phi_1)",
    "gsac_episode": "GSAC (Phi_0 + 0.1 Phi_1, from the episode start)",
    "gsac_absorbing": "GSAC (Phi_0 + 0.1 Phi_1, absorbing terminal targets)",
    "gsac_toward997": "GSAC (D=3, toward gamma 0.997: a decreasing criterion)",
    "gsac_episode_tl": "GSAC (Phi_0 + 0.1 Phi_1, from the episode start, time limit ends it)",
    "gsac_episode_last": "GSAC (Phi_0 + 0.1 Phi_1, from the episode start, truncation at its last step)",
    "gsac_toward997_episode_tl": "GSAC (D=3, toward gamma 0.997, from the episode start, time limit ends it)",
    "sac_g997_noent": "SAC (gamma 0.997, targets without the entropy bonus)",
    "sac_g997_noent_n8": "SAC (gamma 0.997, targets without the entropy bonus, 8-step targets)",
    "sac_g997_alpha001": "SAC (gamma 0.997, temperature starting at 0.01)",
    "gsac_w01_noent": "GSAC (Phi_0 + 0.1 Phi_1, targets without the entropy bonus)",
    "gsac_toward997_noent": "GSAC (D=3, toward gamma 0.997, targets without the entropy bonus)",
    "gsac_toward999_noent": "GSAC (D=3, toward gamma 0.999, targets without the entropy bonus)",
    "gsac_toward999_noent_n8": (
        "GSAC (D=3, toward gamma 0.999, targets without the entropy bonus, 8-step targets)"
    ),
    "gsac_toward999_noent_n8_shared": (
        "GSAC (D=3, toward gamma 0.999, targets without the entropy bonus, 8-step targets, shared layout)"
    ),
    "gsac_w01_shared": "GSAC default on the shared critic layout",
    "gsac_toward999_noent_n3_shared": (
        "GSAC (D=3, toward gamma 0.999, targets without the entropy bonus, 3-step targets, shared layout)"
    ),
}
ALGOS = tuple(ARMS)
#: The arms every other is tested against in the summary: GSAC's defaults (``Phi_0 + 0.1 Phi_1`` since the
#: MuJoCo study), the configuration the maze study chose (``Phi_1`` with ``"mass"``) and the GSAC option for
#: goals that end the episode (``criterion_origin="episode"``)
REFERENCE_ARMS = ("gsac_w01", "gsac_mass", "gsac_episode_tl")
#: evaluation episodes of compare's learning curve (every ``--checkpoint-every`` steps)
EVAL_EPISODES = 10


# ----------------------------------------------------------------------------------------------
# Arms as compare arm specs
# ----------------------------------------------------------------------------------------------
def arm_spec(arm: str) -> str:
    """The ``sb3-delayed compare`` spec of an arm of ``ARMS`` (``ALGO:KEY=VALUE,...@NAME``); ``ValueError``
    unless it parses back to that arm's algorithm, overrides and name."""
    algo, overrides = ARMS[arm]
    spec = arm_spec_of(algo, overrides, arm)
    parsed = parse_arm(spec)
    if (parsed.algo, parsed.overrides, parsed.name) != (algo, overrides, arm):
        raise ValueError(f"arm {arm!r}: the spec {spec!r} reads back as {parsed}")
    return spec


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
    if record is not None and not reevaluate:
        return record
    try:
        model = load_run_model(out_dir, MAZES[maze], arm, seed, steps)
    except FileNotFoundError:
        if record is None:
            print(f"{maze} {arm} seed {seed}: no model at {steps} steps to evaluate", flush=True)
        return record
    start = time.perf_counter()
    evaluation = evaluate_per_cell(
        model,
        MAZES[maze],
        episodes_per_cell=episodes,
        seed=1000 + seed,
        env_kwargs=env_kwargs,
        env_wrapper=run_env_wrapper(out_dir, MAZES[maze], arm, seed),  # the run's, if any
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
    parser = make_parser()
    args = parser.parse_args(argv)
    if not args.summary_only and (args.checkpoint_every <= 0 or args.steps % args.checkpoint_every):
        parser.error(f"--checkpoint-every ({args.checkpoint_every}) must divide --steps ({args.steps})")
    command = "python benchmarks/mazes.py " + " ".join(argv if argv is not None else sys.argv[1:])
    start = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    env_kwargs = check_env_kwargs(args.out, {"goal_payment": args.goal_payment})
    if not args.summary_only:
        draw_geometry(args)
        train(args, env_kwargs, command)
        for seed in args.seeds:
            for maze in args.mazes:
                for arm in args.algos:
                    run = (args.out, maze, arm, seed, args.steps)
                    evaluate_run(*run, args.episodes_per_cell, env_kwargs, args.reevaluate)
    runs = finished_runs(args.out, args.steps)
    arm_names = {arm: ALGO_NAMES[arm] for arm in ALGOS}
    for row in summarize(args.out, runs, args.steps, command, arm_names, REFERENCE_ARMS, args.summary_tag):
        print(row)
    print(f"wall time {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
