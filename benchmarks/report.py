"""
Statistics and figures of the MuJoCo benchmark (``benchmarks/mujoco.py``): the arms against a baseline.

A command line around :func:`sb3_delayed.compare.report.make_report`, which computes everything (per-env
curves, IQM / mean / optimality gap, probability of improvement, performance profiles, sample-efficiency
curves; see that module for the statistics and the normalisation).

Example::

    python benchmarks/report.py --results-dir results/mujoco
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script: import ``benchmarks`` from the repository root
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

from sb3_delayed.compare.command import add_report_arguments, run_report  # noqa: E402
from sb3_delayed.compare.report import (  # noqa: E402, F401 (re-exported for the benchmark's tests)
    DEFAULT_BASELINE,
    load_histories,
    make_report,
    stratified_bootstrap_ci,
    summary_markdown,
    truncated,
)
from sb3_delayed.compare.storage import atomic_write_text  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--results-dir", default=str(Path(__file__).resolve().parent.parent / "results" / "mujoco")
    )
    add_report_arguments(parser)
    args = parser.parse_args(argv)
    command = shlex.join(["python", "benchmarks/report.py", *(sys.argv[1:] if argv is None else argv)])
    start = time.monotonic()
    run_report(args, command)
    atomic_write_text(Path(args.out or args.results_dir) / "COMMAND_report.txt", command + "\n")
    print(f"wall time: {time.monotonic() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
