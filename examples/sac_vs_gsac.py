"""SAC and GSAC with the same seeds and hyperparameters: one plot of both learning curves.

    python examples/sac_vs_gsac.py --env Pendulum-v1 --seeds 0 1 2 --timesteps 6000 --net-arch 64 64
    python examples/sac_vs_gsac.py --tiny --out /tmp/sac_vs_gsac   # one seed, 300 steps (seconds)

Writes ``results/examples/sac_vs_gsac.csv`` and ``sac_vs_gsac.png`` (deterministic evaluation return,
median and range over seeds).
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import tempfile
import time

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch as th  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from stable_baselines3.common.callbacks import EvalCallback  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402

from sb3_delayed import GSAC  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--delay", type=int, default=1)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--timesteps", type=int, default=6000)
    parser.add_argument("--eval-freq", type=int, default=1000)
    parser.add_argument("--n-eval-episodes", type=int, default=5)
    parser.add_argument("--net-arch", type=int, nargs="+", default=[256, 256])
    parser.add_argument("--learning-starts", type=int, default=1000)
    parser.add_argument("--out", default="results/examples")
    parser.add_argument("--tiny", action="store_true",
                        default=os.environ.get("SB3_DELAYED_EXAMPLE_TINY") == "1",
                        help="one seed, 300 steps, small networks (also SB3_DELAYED_EXAMPLE_TINY=1)")
    args = parser.parse_args()
    if args.tiny:  # a smoke run of the whole script, not a measurement
        args.seeds, args.timesteps, args.eval_freq, args.n_eval_episodes = [0], 300, 150, 1
        args.net_arch, args.learning_starts = [16, 16], 100
    th.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    start = time.perf_counter()

    # identical for both algorithms; GSAC only adds its delay
    hyperparameters = dict(learning_starts=args.learning_starts, policy_kwargs={"net_arch": args.net_arch})
    algorithms = {"SAC": lambda seed: SAC("MlpPolicy", args.env, seed=seed, **hyperparameters),
                  f"GSAC (delay {args.delay})": lambda seed: GSAC(
                      "MlpPolicy", args.env, delay=args.delay, seed=seed, **hyperparameters)}
    rows = []
    for seed in args.seeds:
        for name, make in algorithms.items():
            eval_env = Monitor(gym.make(args.env))
            eval_env.reset(seed=1000 + seed)
            # EvalCallback keeps its history only with a log_path
            with tempfile.TemporaryDirectory() as log_path:
                callback = EvalCallback(eval_env, n_eval_episodes=args.n_eval_episodes,
                                        eval_freq=args.eval_freq, log_path=log_path, verbose=0)
                make(seed).learn(args.timesteps, callback=callback)
            history = zip(callback.evaluations_timesteps, callback.evaluations_results, strict=True)
            rows += [
                {"algorithm": name, "seed": seed, "timestep": int(t), "eval_return": float(np.mean(returns))}
                for t, returns in history
            ]
            print(f"{name} seed {seed}: final evaluation return {rows[-1]['eval_return']:.1f}")

    with open(os.path.join(args.out, "sac_vs_gsac.csv"), "w", newline="") as file:
        file.write(f"# command: python {' '.join(sys.argv)}\n")
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)

    fig, axis = plt.subplots(figsize=(6, 4))
    for name in algorithms:
        steps = sorted({r["timestep"] for r in rows if r["algorithm"] == name})
        mine = [r for r in rows if r["algorithm"] == name]
        per_step = [[r["eval_return"] for r in mine if r["timestep"] == step] for step in steps]
        axis.plot(steps, [np.median(v) for v in per_step], label=name)
        axis.fill_between(steps, [min(v) for v in per_step], [max(v) for v in per_step], alpha=0.2)
    axis.set(xlabel="timestep", ylabel="evaluation return",
             title=f"{args.env}: median and range over {len(args.seeds)} seeds")
    axis.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "sac_vs_gsac.png"), dpi=120)
    print(f"wrote {args.out}/sac_vs_gsac.png; wall time {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
