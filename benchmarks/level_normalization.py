"""Choose GSAC's ``normalize_levels`` default by measurement: Pendulum-v1 learning curves, side by side.

For each seed, GSAC (delay 1) is trained with and without level normalisation, alternately, with
identical hyperparameters. Every ``eval_freq`` steps the deterministic policy is evaluated
(``evaluate_policy``) and the per-level critic losses and mean Q values are recorded. Writes
``results/level_normalization/curves.csv`` and ``curves.png``.

    python benchmarks/level_normalization.py --seeds 0 1 2 --timesteps 6000 --net-arch 64 64
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch as th  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from tqdm import tqdm  # noqa: E402

from sb3_delayed import GSAC  # noqa: E402


class CurveRecorder(BaseCallback):
    """Evaluates the policy and records the latest per-level training statistics every ``eval_freq`` steps."""

    def __init__(self, eval_env_id: str, eval_freq: int, n_eval_episodes: int, seed: int):
        super().__init__()
        self.eval_freq = eval_freq
        self.n_eval_episodes = n_eval_episodes
        self.eval_env_id = eval_env_id
        self.seed = seed
        self.rows: list[dict[str, float]] = []

    def _on_training_start(self) -> None:
        import gymnasium as gym

        self.eval_env = Monitor(gym.make(self.eval_env_id))
        self.eval_env.reset(seed=10_000 + self.seed)

    def _on_step(self) -> bool:
        if self.num_timesteps % self.eval_freq == 0:
            mean_return, _ = evaluate_policy(self.model, self.eval_env, n_eval_episodes=self.n_eval_episodes)
            values = self.model.logger.name_to_value
            row = {"timestep": self.num_timesteps, "eval_return": float(mean_return)}
            scales = self.model._level_scales.tolist()
            for level in range(self.model.delay + 1):
                loss = float(values.get(f"train/critic_loss_{level}", np.nan))
                q_value = float(values.get(f"train/q_{level}", np.nan))
                row[f"critic_loss_{level}"] = loss
                row[f"q_{level}"] = q_value
                # scale-free TD error: RMS error of one twin over |mean Q|, both in the trained units
                rms_error = np.sqrt(2.0 * loss / self.model.policy.critic.n_critics)
                row[f"relative_td_error_{level}"] = rms_error / max(abs(q_value * scales[level]), 1e-12)
            self.rows.append(row)
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--delay", type=int, default=1)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--timesteps", type=int, default=8000)
    parser.add_argument("--eval-freq", type=int, default=1000)
    parser.add_argument("--n-eval-episodes", type=int, default=5)
    parser.add_argument("--net-arch", type=int, nargs="+", default=[256, 256])
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument("--out", default="results/level_normalization")
    args = parser.parse_args()
    th.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    start = time.perf_counter()

    rows = []
    runs = [(seed, normalize) for seed in args.seeds for normalize in (True, False)]
    for seed, normalize in tqdm(runs, desc="runs"):
        model = GSAC(
            "MlpPolicy",
            args.env,
            delay=args.delay,
            # the criterion and actor this study was measured with (GSAC's defaults of the time)
            delay_weights=[0.0] * args.delay + [1.0],
            entropy_scale="step",
            normalize_levels=normalize,
            learning_starts=args.learning_starts,
            policy_kwargs={"net_arch": args.net_arch},
            seed=seed,
        )
        recorder = CurveRecorder(args.env, args.eval_freq, args.n_eval_episodes, seed)
        model.learn(args.timesteps, callback=recorder)
        rows += [{"seed": seed, "normalize_levels": normalize, **row} for row in recorder.rows]

    path = os.path.join(args.out, "curves.csv")
    with open(path, "w", newline="") as file:
        file.write(f"# command: python {' '.join(sys.argv)}\n")
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)

    fig, axes = plt.subplots(1, 2 + args.delay, figsize=(4.5 * (2 + args.delay), 3.6))
    for normalize, color in ((True, "tab:blue"), (False, "tab:orange")):
        label = f"normalize_levels={normalize}"
        for seed in args.seeds:
            seed_rows = [r for r in rows if r["seed"] == seed and r["normalize_levels"] == normalize]
            steps = [r["timestep"] for r in seed_rows]
            axes[0].plot(
                steps,
                [r["eval_return"] for r in seed_rows],
                color=color,
                alpha=0.8,
                label=label if seed == args.seeds[0] else None,
            )
            for level in range(args.delay + 1):
                errors = [r[f"relative_td_error_{level}"] for r in seed_rows]
                axes[1 + level].semilogy(steps, errors, color=color, alpha=0.8)
    axes[0].set(title=f"{args.env}, GSAC delay {args.delay}", xlabel="timestep", ylabel="evaluation return")
    axes[0].legend()
    for level in range(args.delay + 1):
        axes[1 + level].set(title=f"level {level}: RMS TD error / |mean Q|", xlabel="timestep")
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "curves.png"), dpi=120)

    print(f"{'timestep':>8} {'normalised':>22} {'unnormalised':>22}   (median [min, max] evaluation return)")
    for step in sorted({r["timestep"] for r in rows}):
        cells = []
        for normalize in (True, False):
            values = [
                r["eval_return"] for r in rows if r["timestep"] == step and r["normalize_levels"] == normalize
            ]
            cells.append(f"{np.median(values):8.1f} [{min(values):6.0f},{max(values):6.0f}]")
        print(f"{step:8d} {cells[0]:>22} {cells[1]:>22}")
    print(f"wrote {path}; wall time {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
