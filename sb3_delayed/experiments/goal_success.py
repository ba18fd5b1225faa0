"""A goal-conditioned comparison's final models on one shared set of goals: the success of each run.

Every run of a ``compare`` folder (its newest checkpoint) plays the same deterministic episodes: episode
``k`` starts from ``env.reset(seed=k)``, so every agent meets the same goals (gymnasium-robotics draws the
goal, and the start, from the reset's seed). A run trained with ``normalize: True`` sees the observations
through its checkpoint's VecNormalize statistics, frozen. Run as a module:

    python -m sb3_delayed.experiments.goal_success --results results/fetch_reach --env FetchReach-v4

It writes under ``--out`` (default ``<results>/goal_success``) ``episodes.csv`` (one row per run and
episode: the success at the episode's end, ``info["is_success"]``), ``summary.csv`` (per arm: the mean
success over its seeds with a 95% bootstrap CI over seeds, and each seed's), ``success.png`` and
``COMMAND.txt``. ``episodes.csv`` is written after every run, and a run already in it (same arm, seed,
checkpoint and number of episodes) is not measured again.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_delayed.compare.bootstrap import bootstrap_mean_ci
from sb3_delayed.compare.models import load_model, newest_checkpoints
from sb3_delayed.compare.scores import arm_colors, arm_order
from sb3_delayed.compare.storage import atomic_save, write_csv
from sb3_delayed.experiments.episode_rows import measured_runs


def frozen_normalizer(checkpoint: Path, env_id: str) -> Any:
    """The checkpoint's VecNormalize statistics (``<checkpoint>/<env>/vecnormalize.pkl``), frozen, or
    ``None`` when the run did not normalise."""
    found = sorted(checkpoint.glob("*/vecnormalize.pkl"))
    if not found:
        return None
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    normalizer = VecNormalize.load(str(found[0]), DummyVecEnv([lambda: gym.make(env_id)]))
    normalizer.training, normalizer.norm_reward = False, False
    return normalizer


def play(model: Any, env: gym.Env, seed: int, normalizer: Any = None) -> dict[str, Any]:
    """One deterministic episode from ``env.reset(seed=seed)``: its success at the end, length and return."""
    obs, _ = env.reset(seed=seed)
    done, length, total, info = False, 0, 0.0, {}
    while not done:
        seen = normalizer.normalize_obs(obs) if normalizer is not None else obs
        action, _ = model.predict(seen, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        done, length, total = terminated or truncated, length + 1, total + float(reward)
    success = float(info.get("is_success", info.get("success", 0.0)))
    return {"success": success, "length": length, "return": total}


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per arm: the mean over seeds of each seed's success share, with its 95% bootstrap CI."""
    per_run: dict[str, dict[int, list[float]]] = defaultdict(lambda: defaultdict(list))
    for row in rows:
        per_run[row["arm"]][int(row["seed"])].append(float(row["success"]))
    summary = []
    for arm in arm_order(per_run):
        shares = [float(np.mean(values)) for _, values in sorted(per_run[arm].items())]
        mean, low, high = bootstrap_mean_ci(np.array(shares))
        summary.append(
            dict(arm=arm, seeds=len(shares), success=round(mean, 4), ci_low=round(low, 4),
                 ci_high=round(high, 4), per_seed=" ".join(f"{share:.2f}" for share in shares))
        )  # fmt: skip
    return summary


def plot(
    summary: list[dict[str, Any]],
    per_seed: dict[str, list[float]],
    title: str,
    path: Path,
    labels: dict[str, str] | None = None,
) -> None:
    """Each arm's mean success (bar, 95% CI) with its seeds as dots; arms named by ``labels`` where given."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = arm_colors([row["arm"] for row in summary])
    figure, ax = plt.subplots(figsize=(1.6 * len(summary) + 2.4, 4.0), layout="constrained")
    for k, row in enumerate(summary):
        err = [[row["success"] - row["ci_low"]], [row["ci_high"] - row["success"]]]
        ax.bar(k, row["success"], yerr=err, capsize=5, color=colors.get(row["arm"]), alpha=0.6)
        seeds = per_seed[row["arm"]]
        ax.plot(k + np.linspace(-0.15, 0.15, len(seeds)), seeds, "o", color="black", markersize=4)
    names = [(labels or {}).get(row["arm"], row["arm"]) for row in summary]
    ticks = [f"{name}\n({row['seeds']} seeds)" for name, row in zip(names, summary, strict=True)]
    ax.set_xticks(range(len(summary)), ticks)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success rate on the shared goals")
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    atomic_save(path, lambda tmp: figure.savefig(tmp, format="png", dpi=120))
    plt.close(figure)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, required=True, help="the comparison's folder")
    parser.add_argument("--env", required=True, help="the env id of its runs, e.g. FetchReach-v4")
    parser.add_argument("--arms", nargs="+", help="arms to measure (default: every run's)")
    parser.add_argument("--seeds", nargs="+", type=int, help="seeds to measure (default: all)")
    parser.add_argument("--episodes", type=int, default=100, help="shared episodes: reset seeds 0 .. N-1")
    parser.add_argument("--gym-packages", nargs="*", default=["gymnasium_robotics"])
    parser.add_argument("--out", type=Path, help="output folder (default: <results>/goal_success)")
    parser.add_argument(
        "--labels", nargs="*", default=[], metavar="ARM=LABEL", help="the arms' names in the figure"
    )
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    from sb3_delayed.envs import import_gym_packages

    import_gym_packages(args.gym_packages)
    out = args.out or args.results / "goal_success"
    out.mkdir(parents=True, exist_ok=True)
    runs = list(newest_checkpoints(args.results, envs=[args.env], arms=args.arms, seeds=args.seeds))
    if not runs:
        sys.exit(f"no checkpoint of {args.env} under {args.results}/models")
    env = gym.make(args.env)
    done = measured_runs(out / "episodes.csv", args.episodes)
    rows: list[dict[str, Any]] = []
    for _env_id, arm, seed, checkpoint in runs:
        steps = int(checkpoint.name.removeprefix("ckpt_"))
        if (arm, seed, steps) in done:
            rows += done[(arm, seed, steps)]
            continue
        model, normalizer = load_model(checkpoint), frozen_normalizer(checkpoint, args.env)
        for k in range(args.episodes):
            rows.append(dict(arm=arm, seed=seed, steps=steps, episode=k, **play(model, env, k, normalizer)))
        success = np.mean([float(row["success"]) for row in rows[-args.episodes :]])
        print(f"{arm} seed {seed} at {steps} steps: success {success:.2f} on {args.episodes} shared goals")
        write_csv(out / "episodes.csv", rows)  # after every run: a killed command resumes from here
    summary = summarise(rows)
    write_csv(out / "summary.csv", summary)
    per_seed = {row["arm"]: [float(v) for v in row["per_seed"].split()] for row in summary}
    steps_text = ", ".join(sorted({str(row["steps"]) for row in rows}, key=int))
    title = f"{args.env}: final models ({steps_text} steps), the same {args.episodes} goals, 95% CI"
    labels = dict(pair.split("=", 1) for pair in args.labels)
    plot(summary, per_seed, title, out / "success.png", labels)
    command = " ".join(argv if argv is not None else sys.argv[1:])
    (out / "COMMAND.txt").write_text(f"python -m sb3_delayed.experiments.goal_success {command}\n")
    for row in summary:
        interval = f"[{row['ci_low']:.3f}, {row['ci_high']:.3f}]"
        print(f"{row['arm']}: {row['success']:.3f} {interval} ({row['seeds']} seeds)")


if __name__ == "__main__":
    main()
