"""What the critics learn for a reached goal of the pay-once mazes (``goal_payment="once"``), checkpoint by
checkpoint.

With ``"once"`` a reached goal holds the ball, pays 0 and truncates the next step, so every learner
bootstraps from the held goal state, whose only transition is a self-loop paying 0: its true value is the
entropy bonus alone (about 0 with the learnt temperatures here). Nothing anchors a critic's value there but
the self-loop target itself. For every checkpoint's model (``models/<env>/<arm>/seed_<s>/
model_<steps>.zip``, kept by ``benchmarks/mazes.py``) this measures, per goal, the critics' value of the
held state (``min_j Q_j`` for SAC, level 0 and the actor's criterion for GSAC; mean over five actions), the
value of arriving (the goal's reward plus ``gamma`` times the held state's level-0 value), and from every
non-goal cell one deterministic episode: whether it reaches a goal.

Usage::

    python benchmarks/maze_held_state.py --out results/mazes_once_100k --arms sac gsac_w01 --seeds 0

Writes ``held_state/held_state.csv`` and ``held_state/held_state.png`` in the results folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script: import the repository's benchmarks package
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks._common import (  # noqa: E402
    kept_models,
    level_values,
    load_model,
    read_json,
    write_commented_csv,
)
from benchmarks.maze_diagnostics import model_levels  # noqa: E402
from benchmarks.maze_stall import timed  # noqa: E402
from benchmarks.mazes import ALGO_NAMES, MAZES  # noqa: E402

COLUMNS = (
    "maze", "arm", "seed", "step", "goal", "held_q0", "held_criterion", "arrival_q0", "cells_arriving",
)  # fmt: skip
#: actions at which the held state's value is read (the ball does not move there, whatever the action)
ACTIONS = np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]], np.float32)


def measure(model, env: gym.Env, gamma: float) -> tuple[list[dict], int]:
    """Per goal the held state's values and the value of arriving; the number of non-goal cells whose
    deterministic episode reaches a goal."""
    maze = env.unwrapped
    _, weights, scale = model_levels(model)
    rows = []
    for goal, position in maze.goal_positions.items():
        # (a time-indexed GSAC's values are read at elapsed step 0)
        held = timed(model, np.concatenate([position, [0.0, 0.0]]).astype(np.float32), 0)
        held = np.tile(held, (len(ACTIONS), 1))
        levels = level_values(model, held, ACTIONS).mean(axis=1)  # (D+1,)
        rows.append(
            {"goal": goal, "held_q0": float(levels[0]), "held_criterion": float(scale * weights @ levels),
             "arrival_q0": maze.goal_rewards[goal] + gamma * float(levels[0])}
        )  # fmt: skip
    arriving = 0
    cells = [cell for cell in maze.start_cells() if cell not in maze.goal_cells.values()]
    for index, cell in enumerate(cells):
        observation, _ = env.reset(seed=index, options={"reset_cell": cell})
        for step in range(env.spec.max_episode_steps):
            action, _ = model.predict(observation, state=np.array([step]), deterministic=True)
            observation, _, terminated, truncated, info = env.step(action)
            if info.get("goal") is not None:
                arriving += 1
                break
            if terminated or truncated:
                break
    return rows, arriving


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    runs = sorted({(row["maze"], row["arm"], row["seed"]) for row in rows})
    for index, run in enumerate(runs):
        mine = [row for row in rows if (row["maze"], row["arm"], row["seed"]) == run]
        label = f"{run[0]} {ALGO_NAMES.get(run[1], run[1])} seed {run[2]}"
        for goal, style in (("best", "-"), ("deceptive", ":")):
            points = [(row["step"], row["held_q0"]) for row in mine if row["goal"] == goal]
            axes[0].plot(*zip(*points, strict=True), style, color=f"C{index}", label=f"{label}, {goal}")
        points = sorted({(row["step"], row["cells_arriving"]) for row in mine})
        axes[1].plot(*zip(*points, strict=True), "o-", color=f"C{index}", label=label)
    axes[0].axhline(0.0, color="grey", lw=0.8)
    axes[0].set(xlabel="training steps", ylabel="level-0 value of the held goal state",
                title="The held goal state's value (true value about 0)")  # fmt: skip
    axes[1].set(xlabel="training steps", ylabel="non-goal cells whose episode reaches a goal",
                title="Deterministic episodes from the 12 non-goal cells")  # fmt: skip
    for axis in axes:
        axis.legend(fontsize=6)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="a results folder of benchmarks/mazes.py")
    parser.add_argument("--arms", nargs="*", default=None)
    parser.add_argument("--seeds", nargs="*", type=int, default=None)
    args = parser.parse_args(argv)
    out_dir = Path(args.out)
    env_kwargs = read_json(out_dir / "env_kwargs.json") or {}
    rows = []
    maze_of = {env_id: maze for maze, env_id in MAZES.items()}
    for env_id, arm, seed, step, path in kept_models(
        out_dir, list(maze_of), args.arms or None, args.seeds or None
    ):
        model, maze = load_model(path), maze_of[env_id]
        env = gym.make(MAZES[maze], **env_kwargs)
        goal_rows, arriving = measure(model, env, float(model.gamma))
        env.close()
        for row in goal_rows:
            rows.append(
                {"maze": maze, "arm": arm, "seed": seed, "step": step, **row, "cells_arriving": arriving}
            )
        print(
            maze,
            arm,
            seed,
            step,
            [f"{r['goal']} {r['held_q0']:.3f}" for r in goal_rows],
            arriving,
            flush=True,
        )
    if not rows:
        raise SystemExit(f"no checkpoint under {out_dir / 'models'}")
    folder = out_dir / "held_state"
    folder.mkdir(exist_ok=True)
    command = "python benchmarks/maze_held_state.py " + " ".join(sys.argv[1:] if argv is None else argv)
    write_commented_csv(folder / "held_state.csv", rows, COLUMNS, command)
    plot(rows, folder / "held_state.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
