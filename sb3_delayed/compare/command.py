"""The command lines ``sb3-delayed compare`` and ``sb3-delayed report``."""

from __future__ import annotations

import argparse
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sb3_delayed.compare.arms import ArmError, parse_value

COMPARE_EXAMPLE = """examples:
  sb3-delayed compare --envs Pendulum-v1 --arms sac gsac --seeds 0 1 --steps 2000
  sb3-delayed compare --envs Hopper-v5 Walker2d-v5 --arms sac sac:gamma=0.995 sac:matched gsac \\
      --seeds 0 1 2 --steps 50000 100000 --workers 2 --results-dir results/hopper_walker
  sb3-delayed compare --envs MyEnv-v0 --gym-packages my_package --arms sac gsac:delay_weights=[0,1]@paper

arms: ALGO[:KEY=VALUE,...][@NAME] on top of the algorithm's zoo entry for each env; sac:matched is SAC with
the discount whose mean delay equals the GSAC arm's criterion. Rerunning the same command resumes every
run from its last checkpoint; a larger --steps extends finished runs.
"""


def _key_values(pairs: Sequence[str], flag: str) -> dict[str, Any]:
    values: dict[str, Any] = {}
    for pair in pairs:
        key, equals, value = pair.partition("=")
        if not equals or not key:
            raise ArmError(f"{flag} expects KEY=VALUE, got {pair!r}")
        values[key] = parse_value(value, f"{flag} {key}")
    return values


def _env_pairs(pairs: Sequence[str], flag: str, form: str = "ENV=SOURCE") -> dict[str, str]:
    """``KEY=TEXT`` pairs as a dict of strings (env ids and labels are not YAML: ``FetchReach-v1`` stays a
    string); ``form`` names them in the error."""
    values: dict[str, str] = {}
    for pair in pairs:
        key, equals, value = pair.partition("=")
        if not equals or not key.strip() or not value.strip():
            raise ArmError(f"{flag} expects {form}, got {pair!r}")
        values[key.strip()] = value.strip()
    return values


def compare_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sb3-delayed compare",
        description="Train arms x envs x seeds through rl-zoo, resumable, then write the report.",
        epilog=COMPARE_EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--envs", nargs="+", required=True, help="gymnasium ids")
    parser.add_argument("--arms", nargs="+", default=["sac", "gsac"], help="arm specs (default: sac gsac)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--steps", nargs="+", type=int, required=True, help="budgets, reached in turn")
    parser.add_argument("--results-dir", default="compare", help="the comparison's folder (default: compare)")
    parser.add_argument(
        "--conf-dir",
        default=None,
        help="folder of <algo>.yml zoo files (default: shipped; 'paper': presets; 'rl_zoo3': rl-zoo's"
        " published files, its sac.yml for gsac too)",
    )
    parser.add_argument(
        "--conf-file", nargs="*", default=[], metavar="ALGO=PATH", help="a zoo file for one algorithm"
    )
    parser.add_argument(
        "--entry-from",
        nargs="*",
        default=[],
        metavar="ENV=SOURCE",
        help="ENV's runs take the files' entries of SOURCE (e.g. FetchReach-v4=FetchReach-v1)",
    )
    parser.add_argument("--env-kwargs", nargs="*", default=[], metavar="KEY=VALUE", help="for every env")
    parser.add_argument(
        "--gym-packages", nargs="*", default=[], help="modules to import (they register envs)"
    )
    parser.add_argument(
        "--eval-freq",
        type=int,
        default=None,
        help="default: 5000, or a tenth of a small budget dividing every budget",
    )
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--checkpoint-freq", type=int, default=None, help="a multiple of --eval-freq")
    parser.add_argument(
        "--keep-models", action="store_true", help="keep every checkpoint's model (model_<steps>.zip)"
    )
    parser.add_argument("--workers", type=int, default=1, help="local processes, one run each")
    parser.add_argument(
        "--ray", default=None, metavar="ADDRESS", help="run on Ray ('auto', an address, 'local')"
    )
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per run")
    parser.add_argument(
        "--baseline", default=None, help="the report's baseline arm (default: the first sac arm)"
    )
    parser.add_argument("--allow-different-entries", action="store_true")
    parser.add_argument("--no-random-scores", action="store_true")
    parser.add_argument("--no-report", action="store_true")
    parser.add_argument("--no-progress", action="store_true")
    return parser


def compare_main(argv: Sequence[str]) -> None:
    from sb3_delayed.compare.sweep import compare

    args = compare_parser().parse_args(list(argv))
    conf_files = {algo: path for algo, path in _key_values(args.conf_file, "--conf-file").items()}
    compare(
        args.envs,
        args.arms,
        args.seeds,
        args.steps,
        args.results_dir,
        conf_dir=args.conf_dir,
        conf_files={algo: str(path) for algo, path in conf_files.items()},
        env_kwargs=_key_values(args.env_kwargs, "--env-kwargs") or None,
        entry_from=_env_pairs(args.entry_from, "--entry-from") or None,
        gym_packages=args.gym_packages,
        eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes,
        checkpoint_freq=args.checkpoint_freq,
        keep_models=args.keep_models,
        workers=args.workers,
        ray_address=args.ray,
        device=args.device,
        threads=args.threads,
        allow_different_entries=args.allow_different_entries,
        random_scores=not args.no_random_scores,
        report=not args.no_report,
        baseline=args.baseline,
        command="sb3-delayed compare " + shlex.join(argv),
        progress=not args.no_progress,
    )
    summary = Path(args.results_dir) / "summary.md"
    if not args.no_report and summary.is_file():
        print(summary.read_text(), end="")


def add_report_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of a report (``sb3-delayed report`` and the benchmarks' report script)."""
    parser.add_argument("--baseline", default="sac", help="arm the probability of improvement is over")
    parser.add_argument("--arms", nargs="+", default=None, help="default: every arm found")
    parser.add_argument("--envs", nargs="+", default=None, help="default: every env found")
    parser.add_argument("--budgets", nargs="*", type=int, default=None, help="default: 50k, 100k, 200k, ...")
    parser.add_argument("--best-scores", nargs="*", default=[], metavar="ENV=SCORE", help="the 1 of an env")
    parser.add_argument("--reps", type=int, default=2000, help="bootstrap resamples")
    parser.add_argument(
        "--gym-packages", nargs="*", default=[], help="modules to import (their envs' time limits)"
    )
    parser.add_argument(
        "--out", default=None, help="figures and summaries go here (default: the results folder)"
    )
    parser.add_argument(
        "--labels",
        nargs="*",
        default=[],
        metavar="ARM=LABEL",
        help="names of the arms in the figures' legends, e.g. sac_g997='SAC (gamma 0.997)'",
    )


def run_report(args: argparse.Namespace, command: str) -> list[dict[str, Any]]:
    """``make_report`` with the parsed options of :func:`add_report_arguments`; prints the summary."""
    from sb3_delayed.compare.report import make_report, summary_markdown
    from sb3_delayed.envs import import_gym_packages

    import_gym_packages(args.gym_packages)
    best = {env: float(score) for env, score in _key_values(args.best_scores, "--best-scores").items()}
    rows = make_report(
        args.results_dir,
        budgets=args.budgets,
        reps=args.reps,
        baseline=args.baseline,
        arms=args.arms,
        envs=args.envs,
        out_dir=args.out,
        best_scores=best or None,
        command=command,
        labels=_env_pairs(args.labels, "--labels", "ARM=LABEL") or None,
    )
    print(summary_markdown(rows, command, args.baseline))
    return rows


def report_main(argv: Sequence[str]) -> None:
    parser = argparse.ArgumentParser(
        prog="sb3-delayed report", description="Statistics and figures of a results folder of compare."
    )
    parser.add_argument("results_dir", nargs="?", help="a compare folder (not with --at-a-glance)")
    parser.add_argument(
        "--at-a-glance",
        metavar="TASKS_YML",
        default=None,
        help="GSAC against SAC on every task of the file, one row each (sb3_delayed.compare.glance); "
        "writes gsac_vs_sac.csv/.md/.png beside it",
    )
    add_report_arguments(parser)
    args = parser.parse_args(list(argv))
    command = "sb3-delayed report " + shlex.join(argv)
    if (args.results_dir is None) == (args.at_a_glance is None):
        parser.error("give either a results folder or --at-a-glance TASKS_YML")
    if args.at_a_glance is not None:
        from sb3_delayed.compare.glance import at_a_glance, glance_markdown

        print(glance_markdown(at_a_glance(args.at_a_glance, command, args.reps), command), end="")
        return
    run_report(args, command)
