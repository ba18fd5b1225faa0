"""``sb3-delayed demo`` (what ``make demo`` runs): which goal SAC's and GSAC's criteria choose in a maze.

A grid maze (default the U-maze, ``sb3_delayed/GridUMaze-v0``) holds two absorbing goals that pay at every
step spent in them: the best goal (+1) behind a corridor of penalty cells (-1 each), and a deceptive
goal (+0.9) that is easier to reach. For every start cell the demo finds, exactly (delayed policy
iteration on the maze's tabular MDP, nothing sampled), the policy that is optimal under

- SAC's criterion: the geometric discount ``gamma^t``, gamma = 0.99;
- GSAC's default criterion: ``Phi_0 + 0.1 Phi_1`` with gamma_0 = gamma_1 = 0.99 (GSAC's defaults
  ``delay=1``, ``gamma=0.99`` and :func:`~sb3_delayed.gsac.default_delay_weights`), the stationary
  policy that is greedy for its own ``Q_0 + 0.1 Q_1``, as GSAC's actor is;
- for reference, a geometric discount with the same mean look-ahead as GSAC's criterion
  (:meth:`~sb3_delayed.DelayedDiscount.matched_gamma`, 0.9947): a longer horizon alone.

It counts the start cells whose policy ends in each goal, and draws ``goals_<maze>.png`` (the policies
on the maze, the weight of a reward t steps ahead under each criterion, and the counts), with
``goals_<maze>.csv`` (goal and action per cell) and ``summary.txt``. Entropy bonuses are left out: these
are the reward criteria SAC and GSAC optimise, not trained agents (``sb3-delayed demo --full`` trains both).
"""

from __future__ import annotations

import csv
import shlex
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sb3_delayed.discount import DelayedDiscount

#: the mazes the demo can draw (``--maze``), by name: gymnasium id
MAZE_IDS = {
    "umaze": "sb3_delayed/GridUMaze-v0",
    "tmaze": "sb3_delayed/GridTMaze-v0",
    "randommaze": "sb3_delayed/GridRandomMaze-v0",
}
MAZE_TITLES = {"umaze": "U-maze", "tmaze": "T-maze", "randommaze": "random maze"}
#: GSAC's default delay and discount (``GSAC(delay=1, gamma=0.99)``); SAC's criterion is gamma^t
GAMMA = 0.99
GSAC_DELAY = 1
#: steps of the long-run average reward (the tabular experiments' horizon)
AVERAGE_HORIZON = 4000
DEFAULT_OUTPUT_DIR = "logs/demo"

_REACHED_COLORS = {"best": "#c7e9c0", "deceptive": "#c6dbef", "neither": "#e0e0e0"}


@dataclass
class CriterionSolution:
    """The exact optimal stationary policy of one criterion on the maze, and where it leads."""

    key: str  #: "sac", "matched" or "gsac"
    label: str  #: plain-text name, e.g. "GSAC's criterion (Phi_0 + 0.1 Phi_1, gamma 0.99)"
    discount: DelayedDiscount
    policy: np.ndarray  #: (S,) actions: 0 up, 1 right, 2 down, 3 left
    goal: np.ndarray  #: (S,) "best", "deceptive" or "neither": the goal the policy ends in from each cell
    n_best: (
        int  #: start cells (the goal cells themselves left out) from which the policy ends in the best goal
    )
    n_deceptive: int  #: start cells from which it ends in the deceptive goal
    average_reward: float  #: exact mean reward per step over the first 4000 steps, uniform start cell
    mean_lookahead: float  #: mean of the weights eta(t) / sum_t eta(t) over t: how far ahead it looks
    converged: bool
    n_iter: int


@dataclass
class MazeDemoResult:
    """What ``sb3-delayed demo`` computed and wrote."""

    maze: str
    n_start_cells: int  #: the maze's free cells other than the two goal cells
    solutions: dict[str, CriterionSolution]  #: by key: "sac", "matched", "gsac"
    figure: Path
    table: Path
    summary: Path
    seconds: float


def gsac_default_discount() -> DelayedDiscount:
    """GSAC's default criterion: delay 1, gammas [0.99, 0.99], ``default_delay_weights``: [1, 0.1]."""
    from sb3_delayed.gsac.options import default_delay_weights

    gammas = [GAMMA] * (GSAC_DELAY + 1)
    return DelayedDiscount(gammas, default_delay_weights(gammas))


def criteria() -> dict[str, tuple[str, DelayedDiscount]]:
    """The demo's three criteria by key, each with its plain-text label."""
    gsac = gsac_default_discount()
    weight = gsac.weights[-1]
    matched = gsac.matched_gamma()
    return {
        "sac": (f"SAC's criterion (gamma {GAMMA})", DelayedDiscount([GAMMA])),
        "matched": (
            f"geometric gamma {matched:.4f} (GSAC's mean look-ahead)",
            DelayedDiscount([matched]),
        ),
        "gsac": (f"GSAC's criterion (Phi_0 + {weight:g} Phi_1, gamma {GAMMA})", gsac),
    }


def solve_criterion(env, key: str, label: str, discount: DelayedDiscount) -> CriterionSolution:
    """Delayed policy iteration from the gamma_0-optimal policy on ``env``'s exact MDP, and its goals."""
    from sb3_delayed.tabular import DelayedPolicyIteration, average_reward, success_rate

    mdp = env.to_mdp()
    result = DelayedPolicyIteration(mdp, discount, init="geometric").solve()
    to_best = np.asarray(success_rate(mdp, result.policy, [env.best_state], per_state=True), dtype=bool)
    to_deceptive = np.asarray(
        success_rate(mdp, result.policy, [env.deceptive_state], per_state=True), dtype=bool
    )
    goal = np.where(to_best, "best", np.where(to_deceptive, "deceptive", "neither"))
    starts = np.ones(mdp.n_states, dtype=bool)
    starts[[env.best_state, env.deceptive_state]] = False
    return CriterionSolution(
        key=key,
        label=label,
        discount=discount,
        policy=np.asarray(result.policy),
        goal=goal,
        n_best=int(to_best[starts].sum()),
        n_deceptive=int(to_deceptive[starts].sum()),
        average_reward=float(average_reward(mdp, result.policy, AVERAGE_HORIZON)),
        mean_lookahead=discount.mean_delay(),
        converged=bool(result.converged),
        n_iter=int(result.n_iter),
    )


def _math_label(key: str, discount: DelayedDiscount) -> str:
    """The criterion's weight eta(t) in matplotlib mathtext."""
    if key == "gsac":
        return rf"$\Phi_0(t) + {discount.weights[-1]:g}\,\Phi_1(t)$, $\gamma$ = {GAMMA}"
    return rf"${discount.gammas[0]:.4g}^t$"


def plot_goals(env, maze: str, solutions: dict[str, CriterionSolution], output: Path) -> Path:
    """The demo's figure: both policies on the maze, the criteria's weights, the start-cell counts."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from sb3_delayed.envs.rendering import BEST_COLOR, DECEPTIVE_COLOR, PENALTY_COLOR, draw_maze

    n_starts = env.n_states - 2
    sac, matched, gsac = solutions["sac"], solutions["matched"], solutions["gsac"]
    height, width = env.free_mask.shape
    maze_height = 9.6 * height / width + 0.5  # the maze at the figure's width, and its title
    figure = plt.figure(figsize=(10, 2 * maze_height + 4.6), layout="constrained")
    grid = figure.add_gridspec(3, 2, height_ratios=[maze_height, maze_height, 3.4], width_ratios=[1.15, 1])
    maze_axes = [figure.add_subplot(grid[0, :]), figure.add_subplot(grid[1, :])]
    weights_axis, counts_axis = figure.add_subplot(grid[2, 0]), figure.add_subplot(grid[2, 1])

    codes = {"best": 0, "deceptive": 1, "neither": 2}
    tints = ListedColormap([_REACHED_COLORS[name] for name in codes])
    panels = (
        (
            sac,
            f"(a) SAC's criterion, discount {GAMMA}$^t$: deceptive goal from {sac.n_deceptive} of "
            f"{n_starts} start cells, best goal from {sac.n_best}",
        ),
        (
            gsac,
            rf"(b) GSAC's criterion, $\Phi_0 + {gsac.discount.weights[-1]:g}\,\Phi_1$ ($\gamma$ = {GAMMA}): "
            f"best goal from {gsac.n_best} of {n_starts} start cells, deceptive goal from {gsac.n_deceptive}",
        ),
    )
    for axis, (solution, title) in zip(maze_axes, panels, strict=True):
        draw_maze(axis, env, policy=solution.policy, title=title)
        cells = np.full((height, width), np.nan)
        cells[env.cells[:, 0], env.cells[:, 1]] = [codes[name] for name in solution.goal]
        # the tint of the goal each start cell ends in, under the arrows and the goal markers
        axis.imshow(
            np.ma.masked_invalid(cells), cmap=tints, vmin=-0.5, vmax=2.5, interpolation="nearest", zorder=0.5
        )
        axis.title.set_fontsize(10)

    horizon = 700
    steps = np.arange(horizon)
    for solution, style in ((sac, "-"), (matched, ":"), (gsac, "-")):
        weights = solution.discount.eta(horizon) / solution.discount.mass()
        color = {"sac": "C0", "matched": "0.45", "gsac": "C3"}[solution.key]
        name = {"sac": "SAC's", "matched": "geometric", "gsac": "GSAC's"}[solution.key]
        criterion = _math_label(solution.key, solution.discount)
        label = f"{name}: {criterion} (mean {solution.mean_lookahead:.0f} steps)"
        weights_axis.plot(steps, weights, style, color=color, linewidth=2, label=label)
    weights_axis.set_xlim(0, horizon)
    weights_axis.set_ylim(0, None)
    weights_axis.set_xlabel("steps ahead t")
    weights_axis.set_ylabel("weight of a reward t steps ahead\n(each curve sums to 1)")
    weights_axis.set_title("Why: GSAC's criterion weighs rewards further ahead", fontsize=10)
    weights_axis.grid(alpha=0.3)
    weights_axis.legend(loc="upper right", fontsize=8)

    bars = (sac, matched, gsac)
    names = [
        f"SAC's criterion\n{GAMMA}$^t$",
        f"geometric {matched.discount.gammas[0]:.4f}$^t$\n(GSAC's mean look-ahead)",
        rf"GSAC's criterion" "\n" rf"$\Phi_0 + {gsac.discount.weights[-1]:g}\,\Phi_1$",
    ]
    positions = np.arange(len(bars))[::-1]
    counts_axis.barh(positions, [s.n_best for s in bars], color=BEST_COLOR, height=0.6)
    counts_axis.barh(
        positions,
        [s.n_deceptive for s in bars],
        left=[s.n_best for s in bars],
        color=DECEPTIVE_COLOR,
        height=0.6,
    )
    for position, solution in zip(positions, bars, strict=True):
        # each segment's count inside it, where it is wide enough to hold the number
        for left, count in ((0, solution.n_best), (solution.n_best, solution.n_deceptive)):
            if count >= 4:
                counts_axis.text(
                    left + count / 2,
                    position,
                    str(count),
                    ha="center",
                    va="center",
                    color="white",
                    fontsize=9,
                    fontweight="bold",
                )
    counts_axis.set_yticks(positions, names, fontsize=8)
    counts_axis.set_xlim(0, n_starts)
    counts_axis.set_xlabel(f"start cells (of {n_starts})")
    counts_axis.set_title("Where each optimal policy ends", fontsize=10)

    handles = [
        Line2D(
            [],
            [],
            marker="o",
            linestyle="",
            markersize=10,
            color=BEST_COLOR,
            markeredgecolor="white",
            label="best goal: +1 per step",
        ),
        Line2D(
            [],
            [],
            marker="o",
            linestyle="",
            markersize=10,
            color=DECEPTIVE_COLOR,
            markeredgecolor="white",
            label="deceptive goal: +0.9 per step",
        ),
        Line2D(
            [],
            [],
            marker="o",
            linestyle="",
            markersize=6,
            color=PENALTY_COLOR,
            markeredgecolor="white",
            label="penalty cell: -1",
        ),
        Patch(color=_REACHED_COLORS["best"], label="start cell ends in the best goal"),
        Patch(color=_REACHED_COLORS["deceptive"], label="start cell ends in the deceptive goal"),
    ]
    figure.legend(handles=handles, loc="outside lower center", ncols=3, fontsize=9, frameon=False)
    everywhere = f"all {n_starts}" if gsac.n_best == n_starts else f"{gsac.n_best} of {n_starts}"
    figure.suptitle(
        f"{MAZE_TITLES[maze].capitalize()}, exact optimal policies (arrows). SAC's discount: the +0.9 goal "
        f"from {sac.n_deceptive} of {n_starts} start cells, the +1 goal from {sac.n_best}.\nGSAC's delayed "
        f"discount: the +1 goal, behind the -1 cells, from {everywhere}.",
        fontsize=11,
    )
    output.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(output, dpi=110)
    plt.close(figure)
    return output


def write_table(env, solutions: dict[str, CriterionSolution], output: Path) -> Path:
    """``goals_<maze>.csv``: per cell its row, column, reward, and each criterion's action and goal."""
    with open(output, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "state",
                "row",
                "col",
                "reward",
                *[f"{key}_{what}" for key in solutions for what in ("action", "goal")],
            ]
        )
        for state, (row, col) in enumerate(env.cells):
            values = [item for s in solutions.values() for item in (int(s.policy[state]), s.goal[state])]
            writer.writerow([state, int(row), int(col), f"{env.cell_rewards[state]:g}", *values])
    return output


def run_maze_demo(
    maze: str = "umaze", output_dir: str | Path = DEFAULT_OUTPUT_DIR, command: str | None = None
) -> MazeDemoResult:
    """
    Run the demo (see the module docstring): exact solves, the figure, the table and the summary.

    :param maze: ``umaze`` (default), ``tmaze`` or ``randommaze``
    :param output_dir: folder of ``goals_<maze>.png``, ``goals_<maze>.csv`` and ``summary.txt``
        (default ``logs/demo``, git-ignored)
    :param command: the command line to record in ``summary.txt`` (default: the ``run_maze_demo`` call)
    :return: the counts, policies and written files
    """
    import gymnasium as gym
    import matplotlib

    matplotlib.use("Agg", force=False)
    if maze not in MAZE_IDS:
        raise ValueError(f"maze must be one of {sorted(MAZE_IDS)}, got {maze!r}")
    start = time.perf_counter()
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)

    import sb3_delayed.envs  # noqa: F401  (registers the mazes)

    env = gym.make(MAZE_IDS[maze]).unwrapped
    n_starts = env.n_states - 2
    n_penalty = len(env.penalty_cells)
    print(
        f"[1/3] {MAZE_TITLES[maze]} ({MAZE_IDS[maze]}): {env.n_states} cells; best goal +1 per step behind "
        f"{n_penalty} penalty cells (-1), deceptive goal +0.9 per step; both goals absorbing"
    )
    print("[2/3] exact optimal policy of each criterion (delayed policy iteration), per start cell:")
    solutions: dict[str, CriterionSolution] = {}
    width = max(len(label) for label, _ in criteria().values())
    for key, (label, discount) in criteria().items():
        solution = solve_criterion(env, key, label, discount)
        solutions[key] = solution
        print(
            f"  {label:<{width}}  best goal from {solution.n_best:>3} of {n_starts}, deceptive from "
            f"{solution.n_deceptive:>3}; reward per step over {AVERAGE_HORIZON} steps "
            f"{solution.average_reward:.3f}"
        )
    print(f"[3/3] outputs in {output_dir}")
    figure = plot_goals(env, maze, solutions, output_dir / f"goals_{maze}.png")
    table = write_table(env, solutions, output_dir / f"goals_{maze}.csv")
    seconds = time.perf_counter() - start
    sac, gsac = solutions["sac"], solutions["gsac"]
    message = (
        f"SAC's criterion takes the deceptive goal from {sac.n_deceptive} of {n_starts} start cells; "
        f"GSAC's takes the best goal from {gsac.n_best} of {n_starts}."
    )
    lines = [
        f"command: {command or f'run_maze_demo(maze={maze!r})'}",
        f"maze: {MAZE_TITLES[maze]} ({MAZE_IDS[maze]}), {n_starts} start cells (the two goal cells left out)",
        *[
            f"{s.label}: best goal from {s.n_best}, deceptive goal from {s.n_deceptive}; reward per step "
            f"over {AVERAGE_HORIZON} steps from a uniform start {s.average_reward:.4f}; mean look-ahead "
            f"{s.mean_lookahead:.1f} steps; {s.n_iter} policy iterations, converged={s.converged}"
            for s in solutions.values()
        ],
        message,
        "exact solves of the reward criteria (no entropy bonus, nothing sampled); "
        "learning runs: sb3-delayed demo --full",
        f"wall time: {seconds:.1f} s",
    ]
    summary = output_dir / "summary.txt"
    summary.write_text("\n".join(lines) + "\n")
    for path in (figure, table, summary):
        print(f"  {path}")
    print(message)
    print(
        f"Demo done in {seconds:.1f} s (GSAC and SAC training on Pendulum: sb3-delayed demo --full, minutes)"
    )
    return MazeDemoResult(
        maze=maze,
        n_start_cells=n_starts,
        solutions=solutions,
        figure=figure,
        table=table,
        summary=summary,
        seconds=seconds,
    )


def command_line(argv: Sequence[str]) -> str:
    """The ``sb3-delayed demo`` command line of ``argv``, quoted for a shell."""
    return shlex.join(["sb3-delayed", "demo", *argv])
