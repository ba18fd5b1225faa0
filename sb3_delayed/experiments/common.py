"""Helpers shared by the tabular experiments: mazes, the paper's discounts, metrics, output files."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.envs.grid_maze import GridMazeEnv, GridRandomMazeEnv, GridTMazeEnv, GridUMazeEnv

DEFAULT_OUT = Path("results/tabular")
#: trajectory length of every maze metric (the paper's 4000 steps from every cell)
HORIZON = 4000
MAZES: dict[str, type[GridMazeEnv]] = {
    "umaze": GridUMazeEnv,
    "tmaze": GridTMazeEnv,
    "randommaze": GridRandomMazeEnv,
}
MAZE_TITLES = {"umaze": "U-maze", "tmaze": "T-maze", "randommaze": "Random maze"}


def paper_discount(delay: int, gamma_0: float = 0.99, step: float = 1e-3) -> DelayedDiscount:
    """The maze experiments' criterion L_D with ``gamma_i = gamma_0 - i * step`` (paper: 0.99 - i/1000)."""
    if delay < 0:
        raise ValueError(f"delay must be >= 0, got {delay}")
    return DelayedDiscount(gamma_0 - step * np.arange(delay + 1))


def make_maze(name: str) -> GridMazeEnv:
    """A maze of :data:`MAZES` by name."""
    if name not in MAZES:
        raise ValueError(f"maze must be one of {sorted(MAZES)}, got {name!r}")
    return MAZES[name]()


def maze_metrics(mdp, discount: DelayedDiscount, policies, tail_policy=None) -> tuple[float, float]:
    """(average reward, normalised Phi_D-weighted return) over :data:`HORIZON` steps from a uniform start.

    The weighted return ``sum_{t<4000} eta(t) E[r_t]`` is divided by ``sum_{t<4000} eta(t)`` so that both
    metrics read in reward units (+1: in the best cell from the first step).
    """
    from sb3_delayed.tabular import average_reward, weighted_return

    average = average_reward(mdp, policies, HORIZON, tail_policy=tail_policy)
    weighted = weighted_return(mdp, discount, policies, HORIZON, tail_policy=tail_policy)
    return float(average), float(weighted) / float(discount.eta(HORIZON).sum())


def parse_int_list(text: str) -> list[int]:
    """``"0-10"``, ``"0,2,5"`` or ``"0-200:10"`` (inclusive range with a step) into a list of integers."""
    values: list[int] = []
    for part in text.split(","):
        part, _, step = part.strip().partition(":")
        low, dash, high = part.partition("-")
        try:
            if dash:
                values.extend(range(int(low), int(high) + 1, int(step or 1)))
            elif part:
                values.append(int(part))
        except ValueError as error:
            raise argparse.ArgumentTypeError(f"bad integer list {text!r}: {error}") from error
    if not values:
        raise argparse.ArgumentTypeError(f"empty integer list {text!r}")
    return values


def output_parser(description: str) -> argparse.ArgumentParser:
    """An argparse parser with the ``--out`` flag every experiment shares."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_OUT, help="output folder, default results/tabular"
    )
    return parser


class Recorder:
    """Times an experiment and writes ``<stem>_command.txt`` with the exact command and its wall time.

    :param name: the experiment module's name; :param stem: the output files' stem (default ``name``).
    """

    def __init__(self, name: str, out: Path, argv: list[str] | None = None, stem: str | None = None):
        self.name = name
        self.stem = stem or name
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        args = sys.argv[1:] if argv is None else list(argv)
        self.command = shlex.join(["python", "-m", f"sb3_delayed.experiments.{name}", *args])
        self.start = time.perf_counter()

    def finish(self, notes: str = "") -> float:
        wall = time.perf_counter() - self.start
        text = f"{self.command}\n# wall time: {wall:.1f} s\n"
        if notes:
            text += "".join(f"# {line}\n" for line in notes.strip().splitlines())
        (self.out / f"{self.stem}_command.txt").write_text(text)
        print(f"{self.name}: wall time {wall:.1f} s, outputs in {self.out}")
        return wall


def best_average_reward(maze_name: str, horizon: int = HORIZON) -> float:
    """The ceiling of the average-reward metric: ``max (1/horizon) sum_{t<horizon} E[r_t]`` over all
    non-stationary policies, from a uniform start, by backward induction on the deterministic maze."""
    env = make_maze(maze_name)
    values = np.zeros(env.n_states)
    for _ in range(horizon):
        # V_{k+1}(s) = max_a r(s, a) + V_k(next(s, a))
        values = (env.cell_rewards[:, None] + values[env.next_state]).max(axis=1)
    return float(values.mean() / horizon)
