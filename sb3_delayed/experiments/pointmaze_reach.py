"""A PointMaze comparison's agents on shared starts and goals: which episodes fail, by maze distance.

gymnasium-robotics' PointMaze draws a start and a goal cell at every reset; ``env.reset(seed=k)`` draws the
same pair for every agent, so arms are compared on the same episodes. ``maze_distances`` gives the
shortest path between two cells (through free cells, in cells), ``rollout`` one deterministic episode's
distance, first step at the goal, steps there and success, ``summarise`` the success share per arm and
distance over seeds, ``plot`` it. Run as a module, on the newest checkpoint of every run of a comparison:

    python -m sb3_delayed.experiments.pointmaze_reach --results results/pointmaze_medium --episodes 100

it writes ``reach.csv`` (one row per run and episode), ``reach_summary.csv`` (per arm and maze distance: the
episodes, the success share at the episode's end, mean over seeds with a 95% bootstrap CI over seeds, and
the mean first step at the goal of the episodes that reached it), ``reach_bands.csv`` (the same per band of
distances, ``--bands``, and over all episodes), ``reach.png`` and ``COMMAND.txt`` under
``--out`` (default ``<results>/reach``). ``reach.csv`` is written after every run, and a run already in it
(same arm, seed, checkpoint and number of episodes) is not measured again: rerun the command to go on.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from scipy.sparse import lil_matrix
from scipy.sparse.csgraph import shortest_path
from tqdm import tqdm

from sb3_delayed.compare.bootstrap import bootstrap_mean_ci
from sb3_delayed.compare.models import load_model, newest_checkpoints
from sb3_delayed.compare.scores import arm_colors, arm_order
from sb3_delayed.compare.storage import write_csv
from sb3_delayed.compare.sweep import bar_min_interval_s
from sb3_delayed.experiments.episode_rows import measured_runs


def maze_distances(maze_map: list[list[Any]]) -> dict[tuple[int, int], dict[tuple[int, int], int]]:
    """Shortest path lengths, in cells (4-neighbour moves), between every two free cells of a maze map
    (``1`` is a wall; anything else, ``0``, ``"g"``, ``"r"`` or ``"c"``, is free)."""
    free = [(i, j) for i, row in enumerate(maze_map) for j, cell in enumerate(row) if cell != 1]
    index = {cell: k for k, cell in enumerate(free)}
    graph = lil_matrix((len(free), len(free)))
    for (i, j), k in index.items():
        for neighbour in ((i + 1, j), (i, j + 1)):
            if neighbour in index:
                graph[k, index[neighbour]] = 1.0
    lengths = shortest_path(graph.tocsr(), directed=False, unweighted=True)
    return {a: {b: int(lengths[index[a], index[b]]) for b in free} for a in free}


def rollout(model: Any, env: gym.Env, seed: int, distances: dict) -> dict[str, Any]:
    """One deterministic episode from ``env.reset(seed=seed)``: the start-goal maze distance, the first
    step at the goal (``None``: never), the steps at the goal and the success at the end."""
    obs, _ = env.reset(seed=seed)
    maze = env.unwrapped.maze
    start = tuple(int(c) for c in maze.cell_xy_to_rowcol(obs["achieved_goal"]))
    goal = tuple(int(c) for c in maze.cell_xy_to_rowcol(obs["desired_goal"]))
    first, at_goal, step, done, info = None, 0, 0, False, {}
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        done = terminated or truncated
        if reward > 0:
            at_goal += 1
            first = step if first is None else first
        step += 1
    return dict(
        distance=distances[start][goal],
        first_at_goal=first,
        steps_at_goal=at_goal,
        success=float(info.get("success", False)),
        length=step,
    )


def distance_bands(rows: list[dict[str, Any]], edges: list[int]) -> list[dict[str, Any]]:
    """``rows`` with each maze distance replaced by its band's label (``edges`` are the bands' upper ends:
    ``[3, 6]`` gives ``"1-3"``, ``"4-6"`` and ``"7-<largest>"``), and once more as ``"all"``, for
    ``summarise``."""
    largest = max(row["distance"] for row in rows)
    uppers = [edge for edge in sorted(edges) if edge < largest] + [largest]
    lowers = [0, *uppers[:-1]]

    def label(distance: int) -> str:
        low, high = next((lo, hi) for lo, hi in zip(lowers, uppers, strict=True) if distance <= hi)
        return str(high) if low + 1 == high else f"{low + 1}-{high}"

    return [{**row, "distance": label(row["distance"])} for row in rows] + [
        {**row, "distance": "all"} for row in rows
    ]


def _distance_key(distance: int | str) -> tuple[int, int]:
    """Distances in order, bands by their lower end, ``"all"`` last."""
    if distance == "all":
        return (1, 0)
    return (0, int(str(distance).split("-")[0]))


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per arm and maze distance (or band, from ``distance_bands``): episodes, success share (mean over
    seeds, 95% bootstrap CI over seeds), the mean steps at the goal (the return) and the mean first step at
    the goal of the episodes that reached it."""
    by_arm: dict[str, dict[int, dict[int, list[dict]]]] = defaultdict(
        lambda: defaultdict(lambda: defaultdict(list))
    )
    for row in rows:
        by_arm[row["arm"]][row["distance"]][row["seed"]].append(row)
    summary = []
    for arm in arm_order(by_arm):
        for distance in sorted(by_arm[arm], key=_distance_key):
            per_seed = by_arm[arm][distance]
            shares = [np.mean([r["success"] for r in episodes]) for episodes in per_seed.values()]
            mean, low, high = bootstrap_mean_ci(np.array(shares))
            arrivals = [
                r["first_at_goal"] for eps in per_seed.values() for r in eps if r["first_at_goal"] is not None
            ]
            summary.append(
                dict(
                    arm=arm,
                    distance=distance,
                    seeds=len(per_seed),
                    episodes=sum(len(eps) for eps in per_seed.values()),
                    success=round(mean, 4),
                    success_low=round(low, 4),
                    success_high=round(high, 4),
                    steps_at_goal=round(
                        float(np.mean([r["steps_at_goal"] for eps in per_seed.values() for r in eps])), 1
                    ),
                    first_at_goal=round(float(np.mean(arrivals)), 1) if arrivals else "",
                )
            )
    return summary


def plot(summary: list[dict[str, Any]], env_id: str, episodes: int, path: Path) -> None:
    """``reach.png``: the success share of ``summarise``'s rows against the maze distance, one line per arm
    with its CI over seeds (the arms side by side at each distance)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arms = arm_order({row["arm"] for row in summary})
    colors = arm_colors(arms)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for k, arm in enumerate(arms):
        rows = [row for row in summary if row["arm"] == arm]
        x = np.array([row["distance"] for row in rows]) + 0.12 * (k - (len(arms) - 1) / 2)
        y = np.array([row["success"] for row in rows])
        err = np.array(
            [[row["success"] - row["success_low"], row["success_high"] - row["success"]] for row in rows]
        ).T
        ax.errorbar(
            x,
            y,
            yerr=err,
            marker="o",
            capsize=3,
            color=colors[arm],
            label=f"{arm} ({rows[0]['seeds']} seed{'s' if rows[0]['seeds'] != 1 else ''})",
        )
    ax.set_xlabel("maze distance from start to goal (cells, shortest path)")
    ax.set_ylabel("success share at the episode's end")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title(
        f"{env_id}: newest checkpoints, {episodes} deterministic episodes per run\n"
        "mean over seeds, 95% bootstrap CI over seeds",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _parse_reach_row(row: dict[str, str]) -> dict[str, Any]:
    """A row of ``reach.csv`` with its numbers read back (``first_at_goal`` empty: None)."""
    first = row["first_at_goal"]
    return dict(
        arm=row["arm"], seed=int(row["seed"]), steps=int(row["steps"]), episode=int(row["episode"]),
        distance=int(row["distance"]), first_at_goal=int(first) if first else None,
        steps_at_goal=int(row["steps_at_goal"]), success=float(row["success"]), length=int(row["length"]),
    )  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, required=True, help="the comparison's folder")
    parser.add_argument("--env", default="PointMaze_Medium-v3", help="a gymnasium-robotics PointMaze id")
    parser.add_argument("--arms", nargs="+", help="arms to measure (default: every run's)")
    parser.add_argument("--seeds", nargs="+", type=int, help="seeds to measure (default: all)")
    parser.add_argument("--episodes", type=int, default=100, help="deterministic episodes per run")
    parser.add_argument("--bands", nargs="+", type=int, default=[3, 6], help="the distance bands' upper ends")
    parser.add_argument("--out", type=Path, help="output folder (default: <results>/reach)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    import gymnasium_robotics  # noqa: F401 (registers the mazes)

    out = args.out or args.results / "reach"
    out.mkdir(parents=True, exist_ok=True)
    env = gym.make(args.env)
    distances = maze_distances(env.unwrapped.maze.maze_map)
    runs = list(newest_checkpoints(args.results, envs=[args.env], arms=args.arms, seeds=args.seeds))
    if not runs:
        sys.exit(f"no checkpoint of {args.env} under {args.results}/models")
    done = measured_runs(out / "reach.csv", args.episodes, _parse_reach_row)
    rows: list[dict[str, Any]] = []
    for _env_id, arm, seed, checkpoint in runs:
        steps = int(checkpoint.name.removeprefix("ckpt_"))
        if (arm, seed, steps) in done:  # measured by an earlier command with as many episodes
            rows += done[(arm, seed, steps)]
            continue
        model = load_model(checkpoint)
        episodes = tqdm(range(args.episodes), desc=f"{arm} seed {seed}", unit="episode", leave=False,
                        mininterval=bar_min_interval_s())  # fmt: skip
        for k in episodes:
            rows.append(dict(arm=arm, seed=seed, steps=steps, episode=k, **rollout(model, env, k, distances)))
        success = np.mean([row["success"] for row in rows[-args.episodes :]])
        print(f"{arm} seed {seed} at {steps}: success {success:.2f}")
        write_csv(out / "reach.csv", rows)  # after every run: a killed command resumes from here
    summary = summarise(rows)
    write_csv(out / "reach_summary.csv", summary)
    write_csv(out / "reach_bands.csv", summarise(distance_bands(rows, args.bands)))
    plot(summary, args.env, args.episodes, out / "reach.png")
    command = " ".join(argv if argv is not None else sys.argv[1:])
    (out / "COMMAND.txt").write_text(f"python -m sb3_delayed.experiments.pointmaze_reach {command}\n")
    print(f"wrote {out}/reach.csv, reach_summary.csv, reach_bands.csv, reach.png")


if __name__ == "__main__":
    main()
