"""What FetchPush's published budget costs: a short timed run of rl-zoo's TQC entry and of SAC and GSAC on
the same settings, and the hours that 1M steps x 3 seeds per arm take at that speed.

Every arm reads rl-zoo's TQC entry of ``FetchPush-v1`` (``--entry-from FetchPush-v4=FetchPush-v1``: HER,
(512, 512, 512) networks, batch 2048, tau 0.05, gamma 0.95; SAC and GSAC take its ``n_critics=2`` as their
twin critics) through ``sb3-delayed compare``, one run at a time and one thread, for ``--steps`` steps.
The speed is timed from the evaluations' wall clock between ``--from-step`` (past the 100 random steps
the entry starts with and the first updates) and ``--steps`` (training time only).
Run it on an otherwise idle machine:

    python benchmarks/fetch_push_cost.py --out results/fetch_push_cost

It writes ``cost.csv`` (per arm: seconds per step, hours for one run of 1M steps, hours for 3 seeds with
two local workers and with ``--ray-workers`` workers of the same speed) and ``COMMAND.txt``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script: import the repository's benchmarks package
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

from benchmarks._common import EvalHistory, run_dir, write_commented_csv  # noqa: E402

ENV_ID = "FetchPush-v4"
SOURCE_ID = "FetchPush-v1"
ARMS = ("tqc", "sac", "gsac")
PUBLISHED_STEPS = 1_000_000
SEEDS_PER_ARM = 3


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/fetch_push_cost"))
    parser.add_argument("--steps", type=int, default=1000, help="steps per timed run")
    parser.add_argument("--from-step", type=int, default=500, help="the timing starts at this evaluation")
    parser.add_argument("--ray-workers", type=int, default=9, help="workers of a Ray cluster, one run each")
    args = parser.parse_args(argv)
    if not 0 < args.from_step < args.steps or args.steps % args.from_step:
        parser.error("--from-step must be positive, below --steps and divide it")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import rl_zoo3

    from sb3_delayed.compare.sweep import compare

    tqc_file = Path(rl_zoo3.__file__).parent / "hyperparams" / "tqc.yml"
    compare(
        [ENV_ID], list(ARMS), [0], [args.steps], args.out, conf_files={arm: str(tqc_file) for arm in ARMS},
        entry_from={ENV_ID: SOURCE_ID}, gym_packages=["gymnasium_robotics"], eval_freq=args.from_step,
        eval_episodes=1, random_scores=False, report=False, progress=False, allow_different_entries=False,
    )  # fmt: skip
    rows = []
    for arm in ARMS:
        history = EvalHistory.load_csv(run_dir(args.out, ENV_ID, arm, 0) / "evaluations.csv")
        start, end = history.timesteps.index(args.from_step), history.timesteps.index(args.steps)
        seconds = (history.wall_time_s[end] - history.wall_time_s[start]) / (args.steps - args.from_step)
        one_run_h = seconds * PUBLISHED_STEPS / 3600
        runs = SEEDS_PER_ARM * len(ARMS)
        rows.append(
            dict(arm=arm, seconds_per_step=round(seconds, 4), steps_per_second=round(1 / seconds, 2),
                 one_run_hours=round(one_run_h, 1), one_arm_3_seeds_2_workers_hours=round(one_run_h * 1.5, 1),
                 all_arms_2_workers_hours=round(one_run_h * runs / 2, 1),
                 all_arms_ray_hours=round(one_run_h * -(-runs // args.ray_workers), 1))
        )  # fmt: skip
    command = "python benchmarks/fetch_push_cost.py " + " ".join(argv if argv is not None else sys.argv[1:])
    write_commented_csv(args.out / "cost.csv", rows, rows[0], command)
    print((args.out / "cost.csv").read_text(), end="")


if __name__ == "__main__":
    main()
