"""Where a trained maze agent fails: its critic levels, its actor, or what its replay buffer holds.

For every checkpoint of the runs of a ``benchmarks/mazes.py`` results folder (the model kept at each,
``models/<env>/<arm>/seed_<s>/model_<steps>.zip``, and the replay buffer of the run's newest checkpoint,
``ckpt_<steps>/replay_buffer.npz``, whose first ``t`` transitions are those stored by step ``t``), three
measurements:

1. **Critic accuracy per level.** From every start cell (cell centre) and from replay-buffer states
   seen up to the checkpoint, the current *stochastic* policy is rolled out on the environment without
   its time limit (the learners bootstrap at the time limit, so they estimate the untruncated value).
   The Monte Carlo value of level ``d`` is ``sum_t Phi_d(t) r_t - alpha sum_{t>=1} Phi_d(t) log pi_t``
   (the soft value the targets define), plus the bootstrapped tail ``sum_i (Gamma^T)[i, d] V_i(s_T)``
   at the cut ``T``. It is compared with ``Q_d(s_0, a_0)`` (min over twins, reward units): relative
   error of the per-start means and Spearman rank correlation over the starts, per level.
2. **Preference at the contested cells** (where a ``gamma = 0.99`` agent prefers the deceptive goal by
   ``geometry.csv``): the critic's level values and the actor's criterion over a grid of actions at the
   cell centre; whether the action the critic rates highest points to the best goal (its component
   along the scripted expert's best-goal action exceeds the one along its deceptive-goal action);
   whether the policy's mean action does; and the goal the deterministic policy reaches.
3. **The replay buffer:** per contested cell, how many stored transitions start there and the share of
   them whose episode went on to reach the best goal (or the deceptive one): whether exploration ever
   found the best goal from there.

``--measurements`` chooses among the three (``buffer`` alone needs no rollouts).

Usage::

    python benchmarks/maze_diagnostics.py --out results/mazes_every_step_50k            # every run
    python benchmarks/maze_diagnostics.py --out results/mazes_every_step_50k --arms gsac --seeds 0
    python benchmarks/maze_diagnostics.py --out results/mazes_once_terminal_100k --measurements buffer

Writes ``diagnostics/critic_accuracy.csv``, ``diagnostics/preference.csv``, ``diagnostics/buffer.csv``,
``diagnostics/critic_accuracy.png`` and ``diagnostics/preference.png`` in the results folder; finished
(run, checkpoint) rows are kept and not recomputed.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    # run as a script: the script's folder must not shadow the ``mujoco`` package with benchmarks/mujoco.py
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch as th  # noqa: E402

import sb3_delayed  # noqa: E402, F401  (registers the maze ids)
from benchmarks._common import (  # noqa: E402
    atomic_save,
    atomic_write_text,
    ent_coef_of,
    kept_models,
    level_values,
    load_model,
    newest_checkpoints,
    read_commented_csv,
    read_json,
)
from benchmarks.mazes import ALGO_NAMES  # noqa: E402
from sb3_delayed.discount import DelayedDiscount  # noqa: E402
from sb3_delayed.experiments.maze_geometry import MAZES, contested_cells  # noqa: E402

ACCURACY_COLUMNS = [
    "maze", "arm", "seed", "timestep", "source", "level", "ent_coef", "n_starts",
    "mean_q", "mean_mc", "mean_mc_entropy_part", "relative_error", "spearman",
]  # fmt: skip
PREFERENCE_COLUMNS = [
    "maze", "arm", "seed", "timestep", "row", "col", "level", "q_best_dir", "q_deceptive_dir",
    "critic_argmax_to_best", "actor_argmax_to_best", "policy_mean_to_best", "policy_reaches",
]  # fmt: skip
BUFFER_COLUMNS = [
    "maze", "arm", "seed", "timestep", "row", "col", "transitions", "episode_reached_best",
    "episode_reached_deceptive",
]  # fmt: skip
#: the three measurements and their tables' columns
MEASUREMENTS = {
    "critic_accuracy": ACCURACY_COLUMNS,
    "preference": PREFERENCE_COLUMNS,
    "buffer": BUFFER_COLUMNS,
}


def run_key(row: dict[str, Any]) -> tuple[str, str, str, str]:
    """The (maze, arm, seed, timestep) of a table's row, as text."""
    return tuple(str(row[name]) for name in ("maze", "arm", "seed", "timestep"))


# ----------------------------------------------------------------------------------------------
# The model's levels, in one form for SAC and GSAC
# ----------------------------------------------------------------------------------------------
def model_levels(model: Any) -> tuple[list[float], np.ndarray, float]:
    """``(gammas, actor weights w_d, actor value scale)`` of a SAC (one level) or GSAC model."""
    if hasattr(model, "delay_weights"):
        return list(model.gammas), np.asarray(model.delay_weights), float(model._actor_value_scale)
    return [float(model.gamma)], np.ones(1), 1.0


def action_grid(low: np.ndarray, high: np.ndarray, points: int) -> np.ndarray:
    """Every action of a regular grid over the box ``[low, high]``, ``points`` per dimension: ``(G, A)``."""
    axes = [np.linspace(lo, hi, points) for lo, hi in zip(low, high, strict=True)]
    return np.stack(np.meshgrid(*axes), axis=-1).reshape(-1, len(axes)).astype(np.float32)


def nan_median(values: list[float]) -> float:
    """The median of the defined (non-NaN) values; NaN when there are none."""
    defined = [value for value in values if not np.isnan(value)]
    return float(np.median(defined)) if defined else float("nan")


@th.no_grad()
def sample_actions(model: Any, observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Actions of the stochastic policy and their log-probabilities."""
    obs = th.as_tensor(observations, dtype=th.float32, device=model.device)
    actions, log_prob = model.actor.action_log_prob(obs)
    return actions.cpu().numpy(), log_prob.reshape(-1).cpu().numpy()


# ----------------------------------------------------------------------------------------------
# 1. Critic accuracy: Monte Carlo values of the stochastic policy, without the time limit
# ----------------------------------------------------------------------------------------------
def monte_carlo_values(
    model: Any, envs: list[gym.Env], start_observations: np.ndarray, horizon: int, ent_coef: float
) -> dict[str, np.ndarray]:
    """
    Roll the stochastic policy out from each start (one environment each, already in that state) for
    ``horizon`` steps and return, per start (rows): ``q`` the critic's ``Q_d(s_0, a_0)``, ``mc`` the Monte
    Carlo soft value with the bootstrapped tail, ``mc_reward`` and ``mc_entropy`` its reward and entropy
    parts (each ``(n, D+1)``).
    """
    gammas, _, _ = model_levels(model)
    discount = DelayedDiscount(gammas)
    phi = discount.phi(horizon)  # (D+1, T)
    tail_weights = np.linalg.matrix_power(discount.gamma_matrix, horizon)  # (Gamma^T)[i, d]
    n = len(envs)
    observations = np.array(start_observations, dtype=np.float32)
    actions, _ = sample_actions(model, observations)
    q_first = level_values(model, observations, actions)  # (D+1, n)
    rewards = np.zeros((n, horizon))
    log_probs = np.zeros((n, horizon))
    for t in range(horizon):
        if t > 0:
            actions, log_probs[:, t] = sample_actions(model, observations)
        for index, env in enumerate(envs):
            obs, reward, _, _, _ = env.step(actions[index])  # no time limit: only the cut at T
            observations[index], rewards[index, t] = obs, reward
    # soft value of the state reached at the cut, V_i(s_T) = min_j Q_i(s_T, a) - alpha log pi(a|s_T)
    tail_actions, tail_log_prob = sample_actions(model, observations)
    tail_values = level_values(model, observations, tail_actions) - ent_coef * tail_log_prob[None, :]
    reward_part = rewards @ phi.T  # (n, D+1)
    entropy_part = -ent_coef * (log_probs[:, 1:] @ phi[:, 1:].T)
    tail = tail_values.T @ tail_weights  # (n, D+1): sum_i V_i (Gamma^T)[i, d]
    return {
        "q": q_first.T,
        "mc": reward_part + entropy_part + tail,
        "mc_reward": reward_part,
        "mc_entropy": entropy_part,
    }


def accuracy_rows(values: dict[str, np.ndarray], groups: np.ndarray) -> list[dict[str, Any]]:
    """Per level: relative error of the per-group means and Spearman correlation over the groups."""
    from scipy.stats import spearmanr

    rows = []
    labels = np.unique(groups)
    for level in range(values["q"].shape[1]):
        q = np.array([values["q"][groups == g, level].mean() for g in labels])
        mc = np.array([values["mc"][groups == g, level].mean() for g in labels])
        entropy = np.array([values["mc_entropy"][groups == g, level].mean() for g in labels])
        relative = float(np.mean(np.abs(q - mc)) / max(np.mean(np.abs(mc)), 1e-12))
        rank = spearmanr(q, mc).statistic if len(labels) > 2 and np.ptp(mc) > 0 and np.ptp(q) > 0 else np.nan
        rows.append(
            {
                "level": level,
                "n_starts": len(labels),
                "mean_q": f"{q.mean():.4g}",
                "mean_mc": f"{mc.mean():.4g}",
                "mean_mc_entropy_part": f"{entropy.mean():.4g}",
                "relative_error": f"{relative:.4f}",
                "spearman": f"{float(rank):.4f}",
            }
        )
    return rows


def make_envs(env_id: str, count: int, env_kwargs: dict[str, Any], seed: int) -> list[gym.Env]:
    envs = []
    for index in range(count):
        env = gym.make(env_id, **env_kwargs).unwrapped  # without the time limit
        env.reset(seed=seed + index)
        envs.append(env)
    return envs


def critic_accuracy(
    model: Any,
    env_id: str,
    env_kwargs: dict[str, Any],
    buffer_observations: np.ndarray,
    rollouts: int,
    buffer_states: int,
    horizon: int,
    seed: int,
) -> list[dict[str, Any]]:
    rng = np.random.default_rng(seed)
    ent_coef = ent_coef_of(model)
    cells = gym.make(env_id, **env_kwargs).unwrapped.start_cells()
    # start cells: each cell centre (no reset noise), `rollouts` rollouts each
    envs = make_envs(env_id, len(cells) * rollouts, {**env_kwargs, "position_noise_range": 0.0}, seed)
    starts = []
    for index, env in enumerate(envs):
        obs, _ = env.reset(options={"reset_cell": cells[index // rollouts]})
        starts.append(obs)
    groups = np.repeat(np.arange(len(cells)), rollouts)
    rows = [
        {"source": "start_cells", **row}
        for row in accuracy_rows(monte_carlo_values(model, envs, np.array(starts), horizon, ent_coef), groups)
    ]
    # replay-buffer states seen up to the checkpoint, two rollouts each
    chosen = buffer_observations[rng.choice(len(buffer_observations), size=buffer_states, replace=False)]
    envs = make_envs(env_id, buffer_states * 2, env_kwargs, seed + 10_000)
    starts = [env.restore_observation(chosen[index // 2]) for index, env in enumerate(envs)]
    groups = np.repeat(np.arange(buffer_states), 2)
    rows += [
        {"source": "buffer", **row}
        for row in accuracy_rows(monte_carlo_values(model, envs, np.array(starts), horizon, ent_coef), groups)
    ]
    return [{**row, "ent_coef": f"{ent_coef:.4g}"} for row in rows]


# ----------------------------------------------------------------------------------------------
# 2. Preference at the contested cells
# ----------------------------------------------------------------------------------------------
def reached_goal(model: Any, env_id: str, env_kwargs: dict[str, Any], cell: tuple[int, int]) -> str:
    env = gym.make(env_id, **{**env_kwargs, "position_noise_range": 0.0})
    obs, _ = env.reset(seed=0, options={"reset_cell": cell})
    for _ in range(env.spec.max_episode_steps):
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        if info.get("goal") is not None:
            return info["goal"]
        if terminated or truncated:
            break
    return "none"


def preference_rows(
    model: Any, env_id: str, env_kwargs: dict[str, Any], cells: list[tuple[int, int]], grid_size: int = 21
) -> list[dict[str, Any]]:
    gammas, weights, value_scale = model_levels(model)
    env = gym.make(env_id, **{**env_kwargs, "position_noise_range": 0.0}).unwrapped
    actions = action_grid(-np.ones(2), np.ones(2), grid_size)
    rows = []
    for cell in cells:
        obs, _ = env.reset(options={"reset_cell": cell})
        to_best, to_deceptive = env.expert_action(obs, "best"), env.expert_action(obs, "deceptive")
        # an action "points to the best goal" when its component along the expert's best-goal action is
        # larger than along its deceptive-goal action
        direction = to_best - to_deceptive
        values = level_values(model, np.repeat(obs[None], len(actions), axis=0), actions)
        actor_term = weights @ values * value_scale
        route_values = level_values(model, np.stack([obs, obs]), np.stack([to_best, to_deceptive]))
        with th.no_grad():
            mean_action = model.actor(th.as_tensor(obs[None], device=model.device), deterministic=True)
        policy_to_best = bool(mean_action.cpu().numpy()[0] @ direction > 0)
        actor_to_best = bool(actions[np.argmax(actor_term)] @ direction > 0)
        reaches = reached_goal(model, env_id, env_kwargs, cell)
        for level in range(len(gammas)):
            rows.append(
                {
                    "row": cell[0],
                    "col": cell[1],
                    "level": level,
                    "q_best_dir": f"{route_values[level, 0]:.5g}",
                    "q_deceptive_dir": f"{route_values[level, 1]:.5g}",
                    "critic_argmax_to_best": int(actions[np.argmax(values[level])] @ direction > 0),
                    "actor_argmax_to_best": int(actor_to_best),
                    "policy_mean_to_best": int(policy_to_best),
                    "policy_reaches": reaches,
                }
            )
    return rows


# ----------------------------------------------------------------------------------------------
# 3. What the replay buffer holds
# ----------------------------------------------------------------------------------------------
def episode_goals(rewards: np.ndarray, dones: np.ndarray, best_reward: float) -> np.ndarray:
    """Per transition, the goal its episode reached first: 1 best, 0 deceptive, -1 none (or unfinished)."""
    outcome = np.full(len(rewards), -1)
    start = 0
    for end in np.flatnonzero(dones) + 1:
        paid = np.flatnonzero(rewards[start:end] > 0)
        if len(paid):
            outcome[start:end] = 1 if np.isclose(rewards[start + paid[0]], best_reward) else 0
        start = end
    return outcome


def buffer_rows(env: gym.Env, observations: np.ndarray, outcome: np.ndarray, cells) -> list[dict[str, Any]]:
    maze = env.unwrapped.maze
    here = np.array([maze.cell_xy_to_rowcol(position) for position in observations[:, :2]])
    rows = []
    for cell in cells:
        mask = (here[:, 0] == cell[0]) & (here[:, 1] == cell[1])
        count = int(mask.sum())
        rows.append(
            {
                "row": cell[0],
                "col": cell[1],
                "transitions": count,
                "episode_reached_best": f"{np.mean(outcome[mask] == 1):.4f}" if count else "",
                "episode_reached_deceptive": f"{np.mean(outcome[mask] == 0):.4f}" if count else "",
            }
        )
    return rows


# ----------------------------------------------------------------------------------------------
# Driver
# ----------------------------------------------------------------------------------------------
def write_rows(path: Path, columns: list[str], rows: list[dict[str, Any]], command: str) -> None:
    buffer = io.StringIO()
    buffer.write(f"# {command}\n")
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(path, buffer.getvalue())


def stored_transitions(results_dir: Path, env_id: str, arm: str, seed: int) -> dict[str, np.ndarray] | None:
    """Observations, rewards and dones (of the first env) of the replay buffer of the run's newest
    checkpoint, in the order they were stored; ``None`` without one."""
    for *_, checkpoint in newest_checkpoints(results_dir, [env_id], [arm], [seed]):
        if (checkpoint / "replay_buffer.npz").is_file():
            with np.load(checkpoint / "replay_buffer.npz") as data:
                return {name: data[f"array:{name}"][:, 0] for name in ("observations", "rewards", "dones")}
    return None


def diagnose_checkpoint(
    args: argparse.Namespace,
    env_kwargs: dict[str, Any],
    label: dict[str, Any],
    model: Any,
    replay: dict[str, np.ndarray],
) -> dict[str, list[dict[str, Any]]]:
    """The rows of the three measurements of one checkpoint (``label``: maze, arm, seed, timestep), with
    the replay buffer's first ``timestep`` transitions (those stored by then)."""
    env_id, stored = MAZES[label["maze"]], label["timestep"]
    cells = contested_cells(args.out).get(label["maze"], [])
    observations = replay["observations"][:stored]
    outcome = episode_goals(replay["rewards"][:stored], replay["dones"][:stored], 1.0)
    measure = {
        "critic_accuracy": lambda: critic_accuracy(
            model, env_id, env_kwargs, observations, args.rollouts, args.buffer_states, args.horizon,
            label["seed"],
        ),
        "preference": lambda: preference_rows(model, env_id, env_kwargs, cells),
        "buffer": lambda: buffer_rows(gym.make(env_id, **env_kwargs), observations, outcome, cells),
    }  # fmt: skip
    return {name: [{**label, **row} for row in measure[name]()] for name in args.measurements}


def curve_key(row: dict[str, Any]) -> tuple[str, str, str, str]:
    return row["maze"], row["arm"], row["source"], str(row["level"])


def plot_accuracy(rows: list[dict[str, str]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arms = sorted({(row["maze"], row["arm"]) for row in rows})
    figure, axes = plt.subplots(2, 2, figsize=(11, 7), squeeze=False)
    for column, source in enumerate(("start_cells", "buffer")):
        for maze, arm in arms:
            for level in sorted({int(row["level"]) for row in rows}):
                wanted = (maze, arm, source, str(level))
                selected = [row for row in rows if curve_key(row) == wanted]
                if not selected:
                    continue
                steps = sorted({int(row["timestep"]) for row in selected})
                for metric_row, metric in enumerate(("relative_error", "spearman")):
                    # a step where every seed's value is undefined (e.g. a rank correlation of constant
                    # values) has no median: NaN, a gap in the curve
                    median = [
                        nan_median([float(r[metric]) for r in selected if int(r["timestep"]) == step])
                        for step in steps
                    ]
                    axes[metric_row, column].plot(
                        steps, median, marker="o", linestyle="-" if level == 0 else "--",
                        label=f"{maze} {ALGO_NAMES.get(arm, arm)} level {level}",
                    )  # fmt: skip
        axes[0, column].set_title(f"critic vs Monte Carlo, from {source.replace('_', ' ')}", fontsize=9)
        axes[0, column].set_ylabel("relative error (median over seeds)")
        axes[0, column].set_yscale("log")
        axes[1, column].set_ylabel("Spearman rank correlation (median)")
        axes[1, column].set_xlabel("training steps")
    axes[0, 1].legend(fontsize=6)
    figure.tight_layout()
    atomic_save(path, lambda p: figure.savefig(p, format="png", dpi=120))
    plt.close(figure)


def plot_preference(rows: list[dict[str, str]], path: Path) -> None:
    """Per (maze, arm), against training steps: the share of contested cells where the top level's critic,
    the actor's criterion and the policy's mean action point to the best goal, and where the policy
    reaches it (mean over seeds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arms = sorted({(row["maze"], row["arm"]) for row in rows})
    columns = min(len(arms), 4)  # rows of at most four panels, each readable
    n_rows = -(-len(arms) // columns)
    figure, axes = plt.subplots(
        n_rows, columns, figsize=(3.6 * columns, 3.4 * n_rows), squeeze=False, sharey=True
    )
    for ax in axes.flat[len(arms) :]:
        ax.set_visible(False)
    for ax, (maze, arm) in zip(axes.flat[: len(arms)], arms, strict=True):
        selected = [row for row in rows if (row["maze"], row["arm"]) == (maze, arm)]
        top = max(int(row["level"]) for row in selected)
        selected = [row for row in selected if int(row["level"]) == top]
        steps = sorted({int(row["timestep"]) for row in selected})
        seeds = sorted({str(row["seed"]) for row in selected})
        measures = {
            "critic's top level argmax": lambda r: float(r["critic_argmax_to_best"]),
            "actor's criterion argmax": lambda r: float(r["actor_argmax_to_best"]),
            "policy mean action": lambda r: float(r["policy_mean_to_best"]),
            "policy reaches best": lambda r: float(r["policy_reaches"] == "best"),
        }
        for (label, measure), style in zip(measures.items(), ("--", "-.", ":", "-"), strict=True):
            shares = [np.mean([measure(r) for r in selected if int(r["timestep"]) == step]) for step in steps]
            ax.plot(steps, shares, style, marker="o", label=label)
        ax.set_title(f"{maze} {ALGO_NAMES.get(arm, arm)}\n({len(seeds)} seed(s))", fontsize=8)
        ax.set_xlabel("training steps")
        ax.set_ylim(-0.05, 1.05)
    for ax in axes[:, 0]:
        ax.set_ylabel("share of contested cells\npointing to the best goal")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    figure.tight_layout(rect=(0, 0.06, 1, 1))
    atomic_save(path, lambda p: figure.savefig(p, format="png", dpi=120))
    plt.close(figure)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="a benchmarks/mazes.py results folder")
    parser.add_argument("--mazes", nargs="+", default=list(MAZES), choices=list(MAZES))
    parser.add_argument("--arms", nargs="+", default=None, help="default: every arm found")
    parser.add_argument("--seeds", type=int, nargs="+", default=None)
    parser.add_argument(
        "--timesteps", type=int, nargs="+", default=None, help="checkpoints to diagnose (default: all)"
    )
    parser.add_argument("--rollouts", type=int, default=4, help="rollouts per start cell")
    parser.add_argument("--buffer-states", type=int, default=32)
    parser.add_argument(
        "--horizon", type=int, default=600, help="rollout length before the bootstrapped tail"
    )
    parser.add_argument(
        "--measurements",
        nargs="+",
        default=list(MEASUREMENTS),
        choices=list(MEASUREMENTS),
        help="which of the three to make (default: all)",
    )
    args = parser.parse_args(argv)
    command = "python benchmarks/maze_diagnostics.py " + " ".join(argv if argv is not None else sys.argv[1:])
    th.set_num_threads(1)
    diagnostics = args.out / "diagnostics"
    paths = {name: diagnostics / f"{name}.csv" for name in MEASUREMENTS}
    tables = {name: read_commented_csv(path) for name, path in paths.items()}
    done = set.intersection(*({run_key(r) for r in tables[name]} for name in args.measurements))
    env_kwargs = read_json(args.out / "env_kwargs.json") or {}
    maze_of = {MAZES[maze]: maze for maze in args.mazes}
    buffers: dict[tuple[str, str, int], dict[str, np.ndarray] | None] = {}
    for env_id, arm, seed, timestep, path in kept_models(args.out, list(maze_of), args.arms, args.seeds):
        maze_name = maze_of[env_id]
        key = run_key({"maze": maze_name, "arm": arm, "seed": seed, "timestep": timestep})
        if arm not in ALGO_NAMES or key in done or (args.timesteps and timestep not in args.timesteps):
            continue
        if (env_id, arm, seed) not in buffers:
            buffers[(env_id, arm, seed)] = stored_transitions(args.out, env_id, arm, seed)
        replay = buffers[(env_id, arm, seed)]
        if replay is None or timestep > len(replay["observations"]):
            continue  # a model kept after the newest checkpoint's buffer was read (a run still training)
        label = {"maze": maze_name, "arm": arm, "seed": seed, "timestep": timestep}
        rows = diagnose_checkpoint(args, env_kwargs, label, load_model(path), replay)
        for name, new_rows in rows.items():
            tables[name] = [r for r in tables[name] if run_key(r) != key] + new_rows
            write_rows(paths[name], MEASUREMENTS[name], tables[name], command)
        levels = [row for row in rows.get("critic_accuracy", []) if row["source"] == "start_cells"]
        print(
            f"{maze_name} {arm} seed {seed} step {timestep}: "
            + ", ".join(
                f"level {r['level']} rel. error {r['relative_error']} rank {r['spearman']}" for r in levels
            ),
            flush=True,
        )
    if tables["critic_accuracy"]:
        plot_accuracy(tables["critic_accuracy"], diagnostics / "critic_accuracy.png")
    if tables["preference"]:
        plot_preference(tables["preference"], diagnostics / "preference.png")


if __name__ == "__main__":
    main()
