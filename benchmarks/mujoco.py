"""
GSAC against SAC on MuJoCo locomotion: the study's arms as a configuration of ``sb3-delayed compare``.

The runs, checkpoints, resume, claims, launchers and progress are the package's
(``sb3_delayed.compare``); this script only names the study's arms (``ARM_SPECS``: each arm's
algorithm and the options it sets on the shipped zoo entry) and keeps the study's command line and
results folders (``results/mujoco*``: same layout, so earlier runs stay readable and resumable).

Example (the sweep of the README)::

    python benchmarks/mujoco.py --conf default --envs Hopper-v5 Walker2d-v5 HalfCheetah-v5 Ant-v5 \\
        Humanoid-v5 --arms sac sac_g995 gsac_d1_w01 --seeds 0 1 2 --steps 50000 100000 --workers 2 \\
        --results-dir results/mujoco_default

The same sweep with the package alone (``sb3-delayed compare --conf-dir ... --arms sac
sac:gamma=0.995@sac_g995 gsac:delay_weights=[1.0,0.1]@gsac_d1_w01 ...``) trains the same runs.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    # run as a script: the script's folder must not shadow the ``mujoco`` package with this file, and
    # the ``benchmarks`` folder is imported as a package from the repository root
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

from benchmarks._common import ARM_SPECS, DEFAULT_ENVS, read_json, run_dir  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parent.parent


def default_hyperparams_dir(conf: str = "paper") -> Path:
    """The package's rl-zoo hyperparameter folder: ``paper`` settings or the ``default`` (zoo-tuned) ones."""
    from sb3_delayed.zoo import hyperparams_dir

    if conf not in ("paper", "default"):
        raise ValueError(f"conf must be 'paper' or 'default', got {conf!r}")
    return hyperparams_dir() / "paper" if conf == "paper" else hyperparams_dir()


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
        "--arms", nargs="+", default=list(ARM_SPECS), choices=list(ARM_SPECS), help="algorithms compared"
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


def main(argv: list[str] | None = None) -> int:
    from sb3_delayed.compare.sweep import compare

    args = make_parser().parse_args(argv)
    hyperparams_dir = args.hyperparams_dir or str(default_hyperparams_dir(args.conf))
    if args.list:
        for seed in args.seeds:
            for env_id in args.envs:
                for arm in args.arms:
                    info = read_json(run_dir(args.results_dir, env_id, arm, seed) / "run.json") or {}
                    steps = info.get("timesteps", 0)
                    status = "new" if not info else "done" if steps >= max(args.steps) else "partial"
                    print(f"{env_id}/{arm}/seed_{seed:<24} {status:8s} {steps:>9d} / {max(args.steps)} steps")
        return 0
    start = time.monotonic()
    compare(
        args.envs,
        [ARM_SPECS[arm] for arm in args.arms],
        args.seeds,
        args.steps,
        Path(args.results_dir).resolve(),
        conf_dir=hyperparams_dir,
        overrides=_parse_overrides(args.hyperparams) or None,
        eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes,
        checkpoint_freq=args.checkpoint_freq,
        workers=args.workers,
        ray_address=(args.address or "local") if args.launcher == "ray" else None,
        device=args.device,
        threads=args.threads,
        random_scores=not args.no_random_scores,
        report=False,  # the study's reports: sb3-delayed report (docs/results/mujoco.md)
        command="python benchmarks/mujoco.py " + shlex.join(sys.argv[1:] if argv is None else argv),
        progress=bool(args.verbose),
    )
    print(f"wall time: {time.monotonic() - start:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
