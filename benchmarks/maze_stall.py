"""Does a trained maze agent stall in front of a goal it could enter? Two measurements per run.

For the newest checkpoint of every run of a ``benchmarks/mazes.py`` results folder
(``models/<env>/<arm>/seed_<s>/ckpt_<steps>/``):

1. **Distance over an episode.** From every free cell that is not a goal, deterministic episodes of the
   registered length: at each step the ball's distance along the maze (in cells, ``goal_distances``) to
   the nearest goal, and when a goal is reached. A stall is time spent next to a goal (distance <= 1)
   without entering it: ``steps_adjacent_before_arrival`` (or to the time limit when it never arrives).
2. **"Enter now" against "wait".** At every visited state next to a goal (distance <= 1, not yet
   arrived): the actor's criterion (GSAC: ``scale * sum_d w_d min_j Q_{d,j}``; SAC: ``min_j Q_j``) and each
   level's value for the scripted action that enters that goal (``expert_action``) and for the zero
   action (wait). ``margin = enter - wait``: negative where the agent's own values say waiting is better.
3. **The values themselves.** At the same states: each level's value of the policy's own (deterministic)
   action and the policy's entropy ``-log pi`` (mean of 64 samples), with the run's ``alpha``; a goal pays
   at most 1 once, so a level-0 value above 1 is an overestimate. For a time-indexed GSAC
   (``criterion_origin="episode"``) the same values at the first 20 such states with the elapsed step set
   to each of ``ELAPSED_GRID`` (the state held fixed): values that climb with ``n`` bootstrap from an
   elapsed step the critics never train on.

Usage::

    python benchmarks/maze_stall.py --out results/mazes_once_100k
    python benchmarks/maze_stall.py --out results/mazes_once_100k --arms gsac_w01 --seeds 0
    python benchmarks/maze_stall.py --out results/mazes_once_100k --arms sac --seeds 1 2 --stall-dir stall_sac

Writes ``stall/episodes.csv`` (one row per episode), ``stall/margins.csv`` (one row per state next to a
goal), ``stall/values.csv`` (one row per run: the medians of 3.) and ``stall/distance.png`` (median
distance to the nearest goal over the episode, per arm) in the results folder, each CSV headed by the
command; ``--stall-dir`` names another folder than ``stall`` (a subset measured apart from the rest).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script: import the repository's benchmarks package
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch as th  # noqa: E402

import sb3_delayed  # noqa: E402, F401  (registers the maze ids)
from benchmarks._common import (  # noqa: E402
    atomic_save,
    ent_coef_of,
    level_values,
    load_model,
    newest_checkpoints,
    read_json,
    write_commented_csv,
)
from benchmarks.maze_diagnostics import model_levels  # noqa: E402
from benchmarks.mazes import ALGO_NAMES, MAZES  # noqa: E402
from sb3_delayed.compare.models import run_env_wrapper  # noqa: E402
from sb3_delayed.gsac.elapsed_steps import add_elapsed_steps  # noqa: E402

EPISODE_COLUMNS = [
    "maze", "arm", "seed", "checkpoint_steps", "row", "col", "episode", "goal", "arrival_step",
    "steps_adjacent_before_arrival", "start_distance_nearest",
]  # fmt: skip
MARGIN_COLUMNS = [
    "maze", "arm", "seed", "checkpoint_steps", "row", "col", "episode", "step", "goal", "distance",
    "criterion_enter", "criterion_wait", "margin", "level_margins", "policy_levels", "entropy",
]  # fmt: skip
VALUE_COLUMNS = ["maze", "arm", "seed", "checkpoint_steps", "states", "alpha", "entropy", "policy_levels"]
#: elapsed steps at which a time-indexed model's values are read at fixed states (3.)
ELAPSED_GRID = (0, 25, 50, 75, 99, 100, 150)


def timed(model: Any, observation: np.ndarray, elapsed: int) -> np.ndarray:
    """The model's observation: the user's, with the elapsed step for GSAC(criterion_origin="episode")."""
    if not getattr(model, "_time_indexed", False):
        return observation
    return add_elapsed_steps(observation[None], np.array([elapsed]), model._step_scale)[0]


def criterion(
    model: Any, observation: np.ndarray, actions: np.ndarray, elapsed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """The actor's value term and every level's value (reward units) for ``actions`` at one state, after
    ``elapsed`` steps of the episode (only a time-indexed GSAC's criterion depends on it)."""
    _, weights, scale = model_levels(model)
    observations = np.repeat(timed(model, observation, elapsed)[None], len(actions), axis=0)
    levels = level_values(model, observations, actions)  # (D+1, n)
    if getattr(model, "_time_indexed", False):  # the weights of shifted(n)
        table = model._shifted_weights.cpu().numpy()
        weights = table[min(elapsed, len(table) - 1)]
    return scale * (weights @ levels), levels


def own_values(model: Any, observation: np.ndarray, elapsed: int) -> tuple[np.ndarray, float]:
    """Every level's value (reward units) of the policy's deterministic action at one state after
    ``elapsed`` steps, and the policy's entropy there (``-log pi``, mean over 64 samples)."""
    timed_observation = timed(model, observation, elapsed)
    action, _ = model.predict(observation, state=np.array([elapsed]), deterministic=True)
    levels = level_values(model, timed_observation[None], np.asarray(action)[None])[:, 0]
    batch = th.as_tensor(np.repeat(timed_observation[None], 64, axis=0), dtype=th.float32)
    with th.no_grad():
        _, log_prob = model.actor.action_log_prob(batch)
    return levels, float(-log_prob.mean())


def value_rows(model: Any, margins: list[dict], head: dict) -> list[dict]:
    """One row of medians over the states next to a goal (3.), then, for a time-indexed model, one row per
    elapsed step of ``ELAPSED_GRID`` over its first 20 such states."""
    if not margins:
        return []
    levels = np.array([[float(v) for v in row["policy_levels"].split()] for row in margins])
    alpha = ent_coef_of(model)
    entropy = float(np.median([row["entropy"] for row in margins]))
    rows = [{**head, "states": len(margins), "alpha": alpha, "entropy": entropy,
             "policy_levels": " ".join(f"{v:.4g}" for v in np.median(levels, axis=0))}]  # fmt: skip
    if getattr(model, "_time_indexed", False):
        for elapsed in ELAPSED_GRID:
            at_n = np.array([own_values(model, row["observation"], elapsed)[0] for row in margins[:20]])
            rows.append({**head, "states": f"first {len(at_n)}, n = {elapsed}", "alpha": alpha, "entropy": "",
                         "policy_levels": " ".join(f"{v:.4g}" for v in np.median(at_n, axis=0))})  # fmt: skip
    return rows


def measure_run(
    model: Any, env_id: str, env_kwargs: dict, episodes: int, head: dict, env_wrapper: Any = None
) -> tuple[list, list]:
    """Episode rows and margin rows of one model (see the module docstring), on the maze in the wrapper
    the model was trained with (``env_wrapper``, if any)."""
    env = gym.make(env_id, **env_kwargs)
    env = env_wrapper(env) if env_wrapper is not None else env
    maze = env.unwrapped
    time_limit = env.spec.max_episode_steps  # the registered episode length
    goals = list(maze.goal_cells)
    episode_rows, margin_rows = [], []
    cells = [cell for cell in maze.start_cells() if cell not in maze.goal_cells.values()]
    for index, cell in enumerate(cells):
        for episode in range(episodes):
            observation, _ = env.reset(seed=10_000 * index + episode, options={"reset_cell": cell})
            arrival, goal, adjacent, start_distance = None, None, 0, None
            for step in range(1, time_limit + 1):
                here = tuple(int(v) for v in maze.maze.cell_xy_to_rowcol(observation[:2]))
                distances = {name: int(maze.goal_distances[name][here]) for name in goals}
                nearest = min(goals, key=lambda name: distances[name])
                start_distance = distances[nearest] if start_distance is None else start_distance
                if distances[nearest] <= 1:
                    adjacent += 1
                    enter = maze.expert_action(observation, nearest)
                    stay = np.zeros(2, np.float32)
                    values, levels = criterion(model, observation, np.stack([enter, stay]), step - 1)
                    policy_levels, entropy = own_values(model, observation, step - 1)
                    margin_rows.append(
                        {**head, "row": cell[0], "col": cell[1], "episode": episode, "step": step,
                         "goal": nearest, "distance": distances[nearest], "criterion_enter": values[0],
                         "criterion_wait": values[1], "margin": values[0] - values[1],
                         "level_margins": " ".join(f"{v:.4g}" for v in levels[:, 0] - levels[:, 1]),
                         "policy_levels": " ".join(f"{v:.4g}" for v in policy_levels), "entropy": entropy,
                         "observation": observation}
                    )  # fmt: skip
                action, _ = model.predict(observation, state=np.array([step - 1]), deterministic=True)
                observation, _, terminated, truncated, info = env.step(action)
                if info.get("goal") is not None:
                    arrival, goal = step, info["goal"]
                    break
                if terminated or truncated:
                    break
            episode_rows.append(
                {**head, "row": cell[0], "col": cell[1], "episode": episode, "goal": goal or "",
                 "arrival_step": arrival if arrival is not None else "",
                 "steps_adjacent_before_arrival": adjacent, "start_distance_nearest": start_distance}
            )  # fmt: skip
    env.close()
    return episode_rows, margin_rows


def plot_distance(episodes_by_arm: dict[str, list[dict]], path: Path) -> None:
    """Share of episodes that arrive, and steps next to a goal before arriving, over the start's distance
    to the nearest goal, one line per maze and arm (labels as keys)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for arm, rows in episodes_by_arm.items():
        distances = sorted({int(row["start_distance_nearest"]) for row in rows})
        arrived = [np.mean([row["goal"] != "" for row in rows if int(row["start_distance_nearest"]) == d])
                   for d in distances]  # fmt: skip
        waited = [np.mean([row["steps_adjacent_before_arrival"] for row in rows
                           if int(row["start_distance_nearest"]) == d]) for d in distances]  # fmt: skip
        axes[0].plot(distances, arrived, marker="o", label=arm)
        axes[1].plot(distances, waited, marker="o", label=arm)
    axes[0].set_xlabel("start: cells to the nearest goal")
    axes[0].set_ylabel("share of episodes reaching a goal")
    axes[1].set_xlabel("start: cells to the nearest goal")
    axes[1].set_ylabel("steps next to a goal before arriving\n(or to the time limit)")
    axes[0].legend(fontsize=7)
    figure.suptitle("Stalling in front of a goal (deterministic policy, every start cell)", fontsize=10)
    figure.tight_layout()
    atomic_save(path, lambda target: figure.savefig(target, format="png", dpi=120))
    plt.close(figure)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="a benchmarks/mazes.py results folder")
    parser.add_argument("--arms", nargs="+", default=None, help="default: every arm with a checkpoint")
    parser.add_argument("--seeds", type=int, nargs="+", default=None)
    parser.add_argument("--episodes", type=int, default=2, help="episodes per start cell")
    parser.add_argument(
        "--stall-dir", default="stall", help="folder under --out for the outputs (default: stall)"
    )
    args = parser.parse_args(argv)
    command = "python benchmarks/maze_stall.py " + " ".join(sys.argv[1:] if argv is None else argv)
    env_kwargs = read_json(args.out / "env_kwargs.json") or {}
    th.set_num_threads(1)
    all_episodes, all_margins, all_values, by_arm = [], [], [], {}
    maze_of = {env_id: maze for maze, env_id in MAZES.items()}
    for env_id, arm, seed, checkpoint in newest_checkpoints(args.out, list(maze_of), args.arms, args.seeds):
        model, maze = load_model(checkpoint), maze_of[env_id]
        th.manual_seed(seed)  # the entropy's samples: the same numbers at every rerun
        steps = int(checkpoint.name.removeprefix("ckpt_"))
        head = {"maze": maze, "arm": arm, "seed": seed, "checkpoint_steps": steps}
        wrapper = run_env_wrapper(args.out, env_id, arm, seed)  # e.g. a time feature the run was trained with
        episodes, margins = measure_run(model, MAZES[maze], env_kwargs, args.episodes, head, wrapper)
        all_values += value_rows(model, margins, head)
        for row in margins:
            del row["observation"]  # (kept for value_rows only)
        all_episodes += episodes
        all_margins += margins
        by_arm.setdefault(f"{maze} {ALGO_NAMES.get(arm, arm)}", []).extend(episodes)
        arrived = np.mean([row["goal"] != "" for row in episodes])
        negative = np.mean([row["margin"] < 0 for row in margins]) if margins else float("nan")
        print(
            f"{maze} {arm} seed {seed} at {steps}: arrived in {arrived:.0%} of {len(episodes)} episodes; "
            f"waiting rated above entering at {negative:.0%} of {len(margins)} states next to a goal"
        )
    if not all_episodes:
        raise SystemExit(f"no checkpoint under {args.out / 'models'}")
    stall = args.out / args.stall_dir
    stall.mkdir(exist_ok=True)
    write_commented_csv(stall / "episodes.csv", all_episodes, EPISODE_COLUMNS, command)
    write_commented_csv(stall / "margins.csv", all_margins, MARGIN_COLUMNS, command)
    write_commented_csv(stall / "values.csv", all_values, VALUE_COLUMNS, command)
    plot_distance(by_arm, stall / "distance.png")


if __name__ == "__main__":
    main()
