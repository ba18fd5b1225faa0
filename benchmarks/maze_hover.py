"""Why do long-horizon learners hover next to a goal that ends the episode? The critic against the truth,
over training.

For every model kept by a ``benchmarks/mazes.py`` sweep (``models/<env>/<arm>/seed_<s>/model_<steps>.zip``,
one per checkpoint) and every probe state (the ball at rest at the centre of each free cell one or two cells
from a goal, along the maze):

1. **What the critic believes**: each level's value ``min_j Q_{d,j}(s, a*)`` of the policy's deterministic
   action ``a*`` in reward units, and the twins' gap ``|Q_{d,1} - Q_{d,2}|``.
2. **What it is worth**: ``--rollouts`` Monte-Carlo rollouts of the policy from ``(s, a*)`` (sampled actions
   after the first, as the soft Bellman targets sample them), without the time limit, up to ``--horizon``
   steps or the termination. Per level the reward part ``sum_t Phi_d(t) r_t`` and the entropy part
   ``sum_{t>=1} Phi_d(t) alpha (-log pi(a_t|s_t))`` that SAC's soft targets add (``Phi_d`` the level's
   discount: ``gamma^t`` for SAC; a soft level-d value weighs the entropy at step ``t >= 1`` by ``Phi_d(t)``,
   as the reward). ``backup_entropy=False`` targets hold the reward part alone.
3. ``excess = value - (reward part + entropy part if the targets back it up)``: the critic's error at the
   probe state; ``bound``: the most a reward there can be worth, ``max_goal r * max_t Phi_d(t)``.
4. **Actor or critic** (``hover/actor_gap.csv``): the criterion the actor maximises, ``sum_d w_d min_j
   Q_{d,j}(s, a)`` in reward units (``w = [1]`` for SAC), at the policy's action and at the best action of a
   grid over the action box (``--grid`` points per dimension). A gap near zero while the policy hovers:
   the actor does what its critic asks, and the critic rates staying as high as any move (a critic
   failure); a large gap: the critic rates a move better and the actor does not find it (an actor failure).

A critic that overvalues staying (``excess > 0`` while the policy does not arrive) with a vanishing
current entropy part points at an error the critic carries, not at the present entropy bonus; a run with
``backup_entropy=False`` (same seed) tells whether that error came from the entropy bonus of early
training, when the learnt temperature starts at 1.

Usage::

    python benchmarks/maze_hover.py --out results/mazes_hover
    python benchmarks/maze_hover.py --out results/mazes_hover --arms sac_g997 sac_g997_noent --seeds 0

Writes ``hover/probes.csv`` (one row per model, probe state and level), ``hover/summary.csv`` (medians over
the probe states per model and level), ``hover/actor_gap.csv`` (one row per model and probe state),
``hover/<maze>.png`` (level 0's value, its reward and entropy parts over training, and the temperature) and
``hover/levels.png`` (every level's value over its worth, for the runs with several levels) in the results
folder, each CSV headed by the command. Models already measured are not measured again (delete
``probes.csv`` or ``actor_gap.csv`` to redo them).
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
    ent_coef_of,
    kept_models,
    level_values,
    load_model,
    read_commented_csv,
    read_json,
    write_commented_csv,
)
from benchmarks.maze_diagnostics import action_grid, model_levels  # noqa: E402
from benchmarks.mazes import ALGO_NAMES, MAZES  # noqa: E402
from sb3_delayed.discount import DelayedDiscount  # noqa: E402
from sb3_delayed.plot_layout import wrapped  # noqa: E402

PROBE_COLUMNS = [
    "maze", "arm", "seed", "steps", "row", "col", "goal_distance", "level", "alpha", "backup_entropy",
    "value", "twin_gap", "reward_part", "entropy_part", "excess", "bound", "arrived", "arrival_step",
]  # fmt: skip
SUMMARY_COLUMNS = [
    "maze", "arm", "seed", "steps", "level", "probes", "alpha", "backup_entropy", "value", "twin_gap",
    "reward_part", "entropy_part", "excess", "bound", "arrived",
]  # fmt: skip
#: probe cells: the free cells this many steps from a goal along the maze
PROBE_DISTANCES = (1, 2)
MAZE_OF_ENV = {env_id: maze for maze, env_id in MAZES.items()}
GAP_COLUMNS = [
    "maze", "arm", "seed", "steps", "row", "col", "goal_distance", "policy_value", "best_value", "gap",
    "policy_action", "best_action",
]  # fmt: skip


def model_discount(model: Any) -> DelayedDiscount:
    """The levels' discounts of a SAC (one level, ``gamma``) or GSAC model."""
    return DelayedDiscount(getattr(model, "gammas", [model.gamma]))


def twin_values(model: Any, observations: th.Tensor, actions: th.Tensor) -> th.Tensor:
    """Every level's twins ``Q_{d,j}(s, a)`` in reward units, ``(D+1, n_critics, B)``, of SAC or GSAC."""
    with th.no_grad():
        if hasattr(model, "level_values"):  # GSAC: trained units q_d = Q_d * scale_d
            return model.critic(observations, actions) / model._level_scales[:, None, None]
        return th.stack([q[:, 0] for q in model.critic(observations, actions)])[None]


def probe_cells(env: Any) -> list[tuple[tuple[int, int], int]]:
    """``((row, col), distance)`` of the free non-goal cells at ``PROBE_DISTANCES`` from the nearest goal."""
    cells = []
    for cell in env.start_cells():
        reachable = [int(d[cell]) for d in env.goal_distances.values() if d[cell] >= 0]
        distance = min(reachable)
        if distance in PROBE_DISTANCES:
            cells.append((cell, distance))
    return cells


class ProbePool:
    """The maze without its time limit, one copy per rollout of every probe cell (made once: building a
    maze's MuJoCo model costs far more than a rollout step), each put back at its cell's centre on demand."""

    def __init__(self, env_id: str, env_kwargs: dict[str, Any], n_rollouts: int):
        first = gym.make(env_id, **env_kwargs).unwrapped
        self.cells = probe_cells(first)
        self.goal_value = max(first.goal_rewards.values())
        self.n_rollouts = n_rollouts
        self.envs = [first] + [
            gym.make(env_id, **env_kwargs).unwrapped for _ in range(len(self.cells) * n_rollouts - 1)
        ]

    def reset(self) -> np.ndarray:
        """Every copy at rest at its cell's centre; the observations of the cells ``(C, obs)``."""
        starts = []
        for index, env in enumerate(self.envs):
            cell = self.cells[index // self.n_rollouts][0]
            env.reset(seed=0, options={"reset_cell": cell})
            centre = env.maze.cell_rowcol_to_xy(np.array(cell))
            observation = env.restore_observation(np.array([*centre, 0.0, 0.0]))
            if index % self.n_rollouts == 0:
                starts.append(observation)
        return np.asarray(starts, dtype=np.float32)

    def close(self) -> None:
        for env in self.envs:
            env.close()


def rollouts(model: Any, pool: ProbePool, horizon: int, seed: int) -> dict[str, np.ndarray]:
    """Monte-Carlo rollouts of the policy from every probe cell (``pool.n_rollouts`` each, batched): the
    first action the deterministic ``a*``, then sampled actions. Returns the observations ``(C, obs)``,
    ``a*`` ``(C, A)``, rewards and the entropy ``-log pi(a_t|s_t)`` ``(C, R, horizon)`` (zero after a
    termination; the entropy at ``t = 0`` is not used) and each rollout's arrival step (``-1``: none)."""
    th.manual_seed(seed)
    start_obs = pool.reset()
    n_rollouts = pool.n_rollouts
    first_actions, _ = model.predict(start_obs, deterministic=True)
    batch = len(pool.envs)
    rewards = np.zeros((batch, horizon))
    entropy = np.zeros((batch, horizon))
    arrival = -np.ones(batch, dtype=int)
    alive = np.ones(batch, dtype=bool)
    observations = np.repeat(start_obs, n_rollouts, axis=0)
    for t in range(horizon):
        if t == 0:
            actions = np.repeat(first_actions, n_rollouts, axis=0)
        else:
            with th.no_grad():
                obs_tensor = th.as_tensor(observations, dtype=th.float32, device=model.device)
                squashed, log_prob = model.actor.action_log_prob(obs_tensor)
            actions = model.policy.unscale_action(squashed.cpu().numpy())
            entropy[alive, t] = -log_prob.cpu().numpy()[alive]
        for index in np.flatnonzero(alive):
            observation, reward, terminated, truncated, _ = pool.envs[index].step(actions[index])
            observations[index] = observation
            rewards[index, t] = reward
            if terminated or truncated:
                alive[index] = False
                arrival[index] = t + 1
        if not alive.any():
            break
    shape = (len(pool.cells), n_rollouts)
    return {
        "observations": start_obs,
        "first_actions": np.asarray(first_actions, dtype=np.float32),
        "rewards": rewards.reshape(*shape, horizon),
        "entropy": entropy.reshape(*shape, horizon),
        "arrival": arrival.reshape(shape),
    }


def worth(reward_part: float, entropy_part: float, backup_entropy: bool) -> float:
    """What a critic level's value should be: its rewards' part, plus the entropy part where the targets
    back the entropy bonus up."""
    return reward_part + (entropy_part if backup_entropy else 0.0)


def check_stationary(model: Any) -> None:
    """The probes' observations carry no elapsed step: models that observe one are refused."""
    if getattr(model, "_time_indexed", False):
        raise ValueError("criterion_origin='episode' models observe the elapsed step: not probed here")


def measure_model(model: Any, pool: ProbePool, horizon: int, seed: int) -> list[dict[str, Any]]:
    """One row per probe cell and level: the critic's value, its twins' gap, the Monte-Carlo parts."""
    check_stationary(model)
    cells, goal_value = pool.cells, pool.goal_value
    result = rollouts(model, pool, horizon, seed)
    obs = th.as_tensor(result["observations"], device=model.device)
    scaled_actions = model.policy.scale_action(result["first_actions"])
    twins = twin_values(model, obs, th.as_tensor(scaled_actions, device=model.device)).cpu().numpy()
    phi = model_discount(model).phi(horizon)  # (D+1, horizon)
    alpha = ent_coef_of(model)
    backup = bool(getattr(model, "backup_entropy", True))
    reward_parts = np.einsum("crt,dt->cdr", result["rewards"], phi).mean(axis=2)  # (C, D+1)
    weights = phi.copy()
    weights[:, 0] = 0.0  # the entropy at the start is the actor's, not the target's
    entropy_parts = alpha * np.einsum("crt,dt->cdr", result["entropy"], weights).mean(axis=2)
    rows = []
    for index, (cell, distance) in enumerate(cells):
        arrivals = result["arrival"][index]
        for level in range(phi.shape[0]):
            value = float(twins[level, :, index].min())
            truth = worth(reward_parts[index, level], entropy_parts[index, level], backup)
            rows.append({
                "row": cell[0], "col": cell[1], "goal_distance": distance, "level": level, "alpha": alpha,
                "backup_entropy": backup, "value": value,
                "twin_gap": float(twins[level, :, index].max() - twins[level, :, index].min()),
                "reward_part": float(reward_parts[index, level]),
                "entropy_part": float(entropy_parts[index, level]), "excess": float(value - truth),
                "bound": float(goal_value * phi[level].max()), "arrived": float(np.mean(arrivals > 0)),
                "arrival_step": float(arrivals[arrivals > 0].mean()) if np.any(arrivals > 0) else np.nan,
            })  # fmt: skip
    return rows


def actor_gap(model: Any, pool: ProbePool, points: int) -> list[dict[str, Any]]:
    """One row per probe cell: the criterion ``sum_d w_d min_j Q_{d,j}(s, a)`` (reward units) at the policy's
    deterministic action and at the best action of a grid over the action box, and their gap."""
    check_stationary(model)
    observations = pool.reset()
    policy_actions, _ = model.predict(observations, deterministic=True)
    space = model.action_space
    grid = action_grid(space.low, space.high, points)
    _, weights, _ = model_levels(model)

    def criterion(obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        return weights @ level_values(model, obs, model.policy.scale_action(actions))

    policy_values = criterion(observations, np.asarray(policy_actions, dtype=np.float32))
    rows = []
    for index, (cell, distance) in enumerate(pool.cells):
        grid_values = criterion(np.repeat(observations[index : index + 1], len(grid), axis=0), grid)
        best = int(np.argmax(grid_values))
        rows.append({
            "row": cell[0], "col": cell[1], "goal_distance": distance,
            "policy_value": float(policy_values[index]), "best_value": float(grid_values[best]),
            "gap": float(grid_values[best] - policy_values[index]),
            "policy_action": " ".join(f"{x:.6g}" for x in policy_actions[index]),
            "best_action": " ".join(f"{x:.3g}" for x in grid[best]),
        })  # fmt: skip
    return rows


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Medians over the probe states of each (maze, arm, seed, steps, level)."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in rows:
        key = (row["maze"], row["arm"], int(row["seed"]), int(row["steps"]), int(row["level"]))
        groups.setdefault(key, []).append(row)
    summary = []
    for (maze, arm, seed, steps, level), group in sorted(groups.items()):

        def median(column: str, group: list = group) -> float:
            return float(np.nanmedian([float(row[column]) for row in group]))

        summary.append({
            "maze": maze, "arm": arm, "seed": seed, "steps": steps, "level": level, "probes": len(group),
            "alpha": median("alpha"), "backup_entropy": group[0]["backup_entropy"], "value": median("value"),
            "twin_gap": median("twin_gap"), "reward_part": median("reward_part"),
            "entropy_part": median("entropy_part"), "excess": median("excess"), "bound": median("bound"),
            "arrived": median("arrived"),
        })  # fmt: skip
    return summary


def plot(summary: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    """Per maze, one panel per run (arm, seed): level 0's value at the probe states against its reward and
    entropy parts over training, the most a reward there is worth, and the temperature on the right axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for maze in sorted({row["maze"] for row in summary}):
        runs = sorted({(row["arm"], row["seed"]) for row in summary if row["maze"] == maze})
        columns = min(3, len(runs))
        n_rows = -(-len(runs) // columns)
        figure, axes = plt.subplots(
            n_rows, columns, figsize=(max(4.6 * columns, 8.0), 3.6 * n_rows + 0.8), squeeze=False, sharey=True
        )
        for axis, (arm, seed) in zip(axes.flat, runs, strict=False):
            key = (maze, arm, seed, 0)
            rows = [r for r in summary if (r["maze"], r["arm"], r["seed"], r["level"]) == key]
            steps = np.array([r["steps"] for r in rows]) / 1000
            axis.plot(steps, [r["value"] for r in rows], "o-", color="tab:red", label="critic's value")
            for column, marker, color, label in (
                ("reward_part", "s-", "tab:blue", "rewards' worth"),
                ("entropy_part", "^-", "tab:green", "entropy's worth"),
            ):
                axis.plot(steps, [r[column] for r in rows], marker, color=color, label=label)
            axis.axhline(rows[0]["bound"], color="black", linestyle=":", label="most a goal pays")
            axis.set_title(f"{ALGO_NAMES.get(arm, arm)}\nseed {seed}", fontsize=8)
            axis.set_xlabel("training steps (thousands)")
            axis.set_yscale("symlog", linthresh=1.0)
            twin = axis.twinx()
            twin.plot(steps, [r["alpha"] for r in rows], color="grey", alpha=0.6, linestyle="--")
            twin.set_yscale("log")
            twin.set_ylabel("temperature alpha (dashed)", fontsize=8, color="grey")
        for axis in axes[:, 0]:
            axis.set_ylabel("level-0 value next to a goal\n(median over probe states)")
        for axis in list(axes.flat)[len(runs) :]:
            axis.set_visible(False)
        handles, labels = axes.flat[0].get_legend_handles_labels()
        figure.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, frameon=False)
        figure.suptitle(
            f"{maze}: the critic's value next to a goal that ends the episode,\n"
            "against what the policy's rewards and entropy bonus are worth there (Monte Carlo)",
            fontsize=10,
        )
        figure.tight_layout(rect=margins(figure, top_in=0.9, bottom_in=0.5))
        path = out_dir / f"{maze}.png"
        figure.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(figure)
        paths.append(path)
    return paths


def plot_levels(summary: list[dict[str, Any]], out_dir: Path) -> Path | None:
    """One panel per run with more than one level whose rollouts reach a goal from 30k steps on: each level's
    value at the probe states over what it is worth there (its reward part, plus its entropy part where the
    targets back it up), over training, on a log scale (1: exact); the title says how often they arrive."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def row_worth(row: dict[str, Any]) -> float:  # summary rows hold backup_entropy as read from CSV
        return worth(row["reward_part"], row["entropy_part"], str(row["backup_entropy"]) == "True")

    def run_of(row: dict[str, Any]) -> tuple:
        return row["maze"], row["arm"], row["seed"]

    # runs with several levels whose rollouts reach a goal (a ratio needs a worth above 0)
    runs = sorted({run_of(r) for r in summary if r["level"] > 0})
    late = [r for r in summary if r["steps"] >= 30_000]
    runs = [run for run in runs if all(row_worth(r) > 1e-6 for r in late if run_of(r) == run)]
    if not runs:
        return None
    columns = min(4, len(runs))
    n_rows = -(-len(runs) // columns)
    figure, axes = plt.subplots(
        n_rows, columns, figsize=(3.6 * columns, 3.0 * n_rows + 0.9), squeeze=False, sharey=True
    )
    colors = plt.get_cmap("viridis")
    n_levels = 1 + max(r["level"] for r in summary)
    for axis, (maze, arm, seed) in zip(axes.flat, runs, strict=False):
        rows = [r for r in summary if run_of(r) == (maze, arm, seed)]
        for level in sorted({r["level"] for r in rows}):
            points = sorted((r["steps"], r) for r in rows if r["level"] == level)
            steps = np.array([step for step, _ in points]) / 1000
            ratio = [r["value"] / row_worth(r) if abs(row_worth(r)) > 1e-9 else np.nan for _, r in points]
            color = colors(level / max(n_levels - 1, 1))
            axis.plot(steps, ratio, "o-", color=color, label=f"level {level}", markersize=3)
        axis.axhline(1.0, color="black", linestyle=":", linewidth=1)
        last = max(rows, key=lambda r: r["steps"])
        name = ALGO_NAMES.get(arm, arm).replace(", targets without the entropy bonus", "")
        arrived = f"probe rollouts reaching a goal: {last['arrived']:.0%}"
        title = wrapped(f"{maze}, {name}, seed {seed}", 52) + "\n" + arrived
        axis.set_title(title, fontsize=7)
        axis.set_yscale("symlog", linthresh=0.1)
        axis.set_xlabel("training steps (thousands)", fontsize=8)
    for axis in axes[:, 0]:
        axis.set_ylabel("value / Monte-Carlo worth\n(1 = exact, log scale)", fontsize=8)
    for axis in list(axes.flat)[len(runs) :]:
        axis.set_visible(False)
    handles, labels = max((a.get_legend_handles_labels() for a in axes.flat), key=lambda h: len(h[1]))
    figure.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    figure.suptitle(
        "Next to a goal that ends the episode: each critic level's value over what it is worth there,\n"
        "for the learners with several levels",
        fontsize=10,
    )
    figure.tight_layout(rect=margins(figure, top_in=0.8, bottom_in=0.4))
    path = out_dir / "levels.png"
    figure.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(figure)
    return path


def margins(figure: Any, top_in: float, bottom_in: float) -> tuple[float, float, float, float]:
    """``tight_layout``'s rect keeping ``top_in`` / ``bottom_in`` inches for the title and the legend,
    whatever the figure's height (fractions of a tall grid of panels would leave inches of blank space)."""
    height = figure.get_figheight()
    return (0.0, bottom_in / height, 1.0, 1.0 - top_in / height)


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="a benchmarks/mazes.py results folder")
    parser.add_argument("--arms", nargs="+", default=None)
    parser.add_argument("--seeds", type=int, nargs="+", default=None)
    parser.add_argument("--mazes", nargs="+", default=None, choices=list(MAZES))
    parser.add_argument("--rollouts", type=int, default=4, help="Monte-Carlo rollouts per probe state")
    parser.add_argument("--horizon", type=int, default=1000, help="steps per rollout (no time limit)")
    parser.add_argument("--grid", type=int, default=21, help="actor gap: grid points per action dimension")
    parser.add_argument("--hover-dir", default="hover", help="output folder inside --out")
    return parser


def main(argv: list[str] | None = None) -> None:
    args = make_parser().parse_args(argv)
    command = "python benchmarks/maze_hover.py " + " ".join(argv if argv is not None else sys.argv[1:])
    out_dir = args.out / args.hover_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    env_kwargs = read_json(args.out / "env_kwargs.json") or {}
    probes_path = out_dir / "probes.csv"
    gap_path = out_dir / "actor_gap.csv"
    rows, gap_rows = read_commented_csv(probes_path), read_commented_csv(gap_path)

    def measured(table: list[dict[str, Any]]) -> set[tuple[str, str, int, int]]:
        return {(r["maze"], r["arm"], int(r["seed"]), int(r["steps"])) for r in table}

    done, gap_done = measured(rows), measured(gap_rows)
    envs = None if args.mazes is None else [MAZES[maze] for maze in args.mazes]
    pools: dict[str, ProbePool] = {}
    for env_id, arm, seed, steps, path in kept_models(args.out, envs=envs, arms=args.arms, seeds=args.seeds):
        maze = MAZE_OF_ENV[env_id]
        key = (maze, arm, seed, steps)
        if key in done and key in gap_done:
            continue
        if env_id not in pools:
            pools[env_id] = ProbePool(env_id, env_kwargs, args.rollouts)
        model = load_model(path)
        if key not in gap_done:
            gaps = actor_gap(model, pools[env_id], args.grid)
            gap_rows += [{"maze": maze, "arm": arm, "seed": seed, "steps": steps, **row} for row in gaps]
            print(
                f"{maze} {arm} seed {seed} at {steps}: criterion at the policy's action "
                f"{np.median([r['policy_value'] for r in gaps]):.3g}, at the grid's best "
                f"{np.median([r['best_value'] for r in gaps]):.3g}",
                flush=True,
            )
            write_commented_csv(gap_path, gap_rows, GAP_COLUMNS, command)
        if key in done:
            continue
        new = measure_model(model, pools[env_id], args.horizon, seed=1000 + seed)
        rows += [{"maze": maze, "arm": arm, "seed": seed, "steps": steps, **row} for row in new]
        level0 = [row for row in new if row["level"] == 0]
        print(
            f"{maze} {arm} seed {seed} at {steps}: alpha {level0[0]['alpha']:.3g}, level-0 value "
            f"{np.median([r['value'] for r in level0]):.3g}, rewards' worth "
            f"{np.median([r['reward_part'] for r in level0]):.3g}, entropy's worth "
            f"{np.median([r['entropy_part'] for r in level0]):.3g}, arrived "
            f"{np.mean([r['arrived'] for r in level0]):.2f}",
            flush=True,
        )
        write_commented_csv(probes_path, rows, PROBE_COLUMNS, command)  # after every model: resumable
    if not rows:
        raise SystemExit(f"no kept model under {args.out / 'models'}")
    for pool in pools.values():
        pool.close()
    summary = summarize(rows)
    write_commented_csv(out_dir / "summary.csv", summary, SUMMARY_COLUMNS, command)
    for path in [*plot(summary, out_dir), plot_levels(summary, out_dir)]:
        if path is not None:
            print(f"wrote {path}")


if __name__ == "__main__":
    main()
