"""Command line of sb3-delayed: ``sb3-delayed {train, enjoy, compare, report, plot, demo}`` (also
``python -m sb3_delayed``).

``train`` and ``enjoy`` are rl_zoo3's own scripts with GSAC registered, so they take every zoo flag;
``compare`` trains arms x envs x seeds (resumable) and ``report`` summarises its folder; ``plot`` draws
GSAC against SAC from a log folder; ``demo`` is the quick exact maze demo run by ``make demo``
(``--full``: the longer tour with learning runs).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence

USAGE = """usage: sb3-delayed {train,enjoy,compare,report,plot,demo} [options]

commands:
  train   train an agent with rl_zoo3 (gsac registered, every zoo algorithm and flag kept);
          default hyperparameters: the shipped zoo_hyperparams/<algo>.yml
          (--conf-file paper: the paper's settings), e.g.
              sb3-delayed train --algo gsac --env Pendulum-v1 -P
  enjoy   replay a trained agent with rl_zoo3's enjoy (-f defaults to logs), e.g.
              sb3-delayed enjoy --algo gsac --env Pendulum-v1 --no-render
  compare arms x envs x seeds through rl_zoo3, resumable (rerun = resume), then the report, e.g.
              sb3-delayed compare --envs Pendulum-v1 --arms sac gsac --seeds 0 1 --steps 2000
  report  IQM, probability of improvement, profiles and curves of a compare folder
  plot    learning curves of gsac against sac from a log folder, written to PNG
  demo    which goal SAC's and GSAC's criteria reach in a maze, solved exactly in seconds
          (make demo); --full: GSAC and SAC trained on Pendulum-v1, the corridor (minutes)

'sb3-delayed COMMAND --help' lists the options of a command.
"""


def _train(argv: Sequence[str]) -> None:
    from sb3_delayed.zoo.experiment import train

    train(argv)


def _enjoy(argv: Sequence[str]) -> None:
    from sb3_delayed.zoo.experiment import enjoy

    enjoy(argv)


def _compare(argv: Sequence[str]) -> None:
    from sb3_delayed.compare.command import compare_main

    compare_main(argv)


def _report(argv: Sequence[str]) -> None:
    from sb3_delayed.compare.command import report_main

    report_main(argv)


def _plot(argv: Sequence[str]) -> None:
    from sb3_delayed.zoo.plotting import plot_main

    plot_main(argv)


def _demo(argv: Sequence[str]) -> None:
    from sb3_delayed.zoo.demo import demo_main

    demo_main(argv)


COMMANDS: dict[str, Callable[[Sequence[str]], None]] = {
    "train": _train,
    "enjoy": _enjoy,
    "compare": _compare,
    "report": _report,
    "plot": _plot,
    "demo": _demo,
}


def main(argv: Sequence[str] | None = None) -> int:
    """
    Run one command of the ``sb3-delayed`` command line.

    :param argv: the arguments after the program name (default: ``sys.argv[1:]``)
    :return: exit status (0 success, 2 usage error or refused hyperparameters)
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE, end="")
        return 0 if argv else 2
    command, arguments = argv[0], argv[1:]
    if command not in COMMANDS:
        print(USAGE, end="", file=sys.stderr)
        choices = ", ".join(COMMANDS)
        print(f"sb3-delayed: error: unknown command {command!r} (choose from {choices})", file=sys.stderr)
        return 2

    from gymnasium.error import Error as GymError

    from sb3_delayed.compare.sweep import SweepError
    from sb3_delayed.zoo.hyperparams import HyperparameterError

    try:
        COMMANDS[command](arguments)
    except HyperparameterError as error:
        print(f"sb3-delayed {command}: error: {error}", file=sys.stderr)
        return 2
    except (ValueError, GymError, ImportError, OSError, SweepError) as error:
        # bad input met inside rl_zoo3 or an algorithm (an unknown env id, a refused hyperparameter), a
        # missing optional package, an unreadable file, or runs of a sweep that failed (each named, the
        # others trained): one line; SB3_DELAYED_TRACEBACK=1 shows where
        if os.environ.get("SB3_DELAYED_TRACEBACK"):
            raise
        message = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        message = message.replace(", you maybe meant 'no close match found...'?", "")  # rl_zoo3's, for none
        print(f"sb3-delayed {command}: error: {message}", file=sys.stderr)
        return 2
    except SystemExit as exit_:  # argparse's --help and usage errors
        return exit_.code if isinstance(exit_.code, int) else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
