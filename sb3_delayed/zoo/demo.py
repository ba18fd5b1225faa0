"""``sb3-delayed demo --full`` (``make demo DEMO_ARGS=--full``): a few minutes' tour with learning runs.

``sb3-delayed demo`` without ``--full`` (what ``make demo`` runs) is the seconds-long exact maze demo of
:mod:`sb3_delayed.zoo.maze_demo`; :func:`demo_main` picks between the two. With ``--full``:

1. GSAC with delay D = 1 and stock SAC train on Pendulum-v1 for the same few thousand steps and seed,
   both through the same code path as ``sb3-delayed train`` (rl_zoo3, the shipped
   ``zoo_hyperparams/gsac.yml`` and ``zoo_hyperparams/sac.yml``), with a progress bar; both saved models
   are evaluated on the same episodes, next to random actions on those episodes.
2. The 2000-cell corridor (``sb3_delayed/Corridor-v0``: deceptive 0.9 at cell 0, best 1.0 at the last
   cell, penalty -1 on cells 990..1010) is solved exactly by delayed policy iteration with the geometric
   discount (D = 0) and a delayed one (D = 5, all gamma_d equal), from the gamma_0-optimal policy; the
   success rate is the share of start cells from which the policy ends in the best cell.
3. Figures go to the output folder (default ``logs/demo/``, git-ignored; the figures committed under
   ``results/demo/`` are made by the explicit ``sb3-delayed demo --full -o results/demo``):
   ``pendulum_gsac_vs_sac.png`` (learning curves of both algorithms), ``corridor.png`` (discount weights
   and per-cell success), with ``full_summary.txt``.
"""

from __future__ import annotations

import argparse
import inspect
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from sb3_delayed.zoo.maze_demo import (
    DEFAULT_OUTPUT_DIR,
    MAZE_IDS,
    MazeDemoResult,
    command_line,
    run_maze_demo,
)

ENV_ID = "Pendulum-v1"
#: the demo's Pendulum algorithms, in training order (rl_zoo3 names): stock SAC, then GSAC
ALGOS = ("sac", "gsac")
CORRIDOR_ID = "sb3_delayed/Corridor-v0"
#: the full demo's summary file (``summary.txt`` is the maze demo's)
FULL_SUMMARY = "full_summary.txt"


@dataclass
class CorridorResult:
    """Delayed policy iteration on the corridor for one delay."""

    delay: int
    policy: np.ndarray  # (S,) actions, 0 = left, 1 = right
    success: np.ndarray  # (S,) bool: the policy started there ends in the best cell
    success_rate: float
    converged: bool
    n_iter: int


@dataclass
class DemoResult:
    """What the demo measured and wrote (``mean_return``, ``std_return``, ``save_path``: GSAC's)."""

    mean_return: float
    std_return: float
    random_mean_return: float
    corridor: list[CorridorResult]
    figures: list[Path]
    save_path: Path
    seconds: float
    #: stock SAC, same steps, seed and evaluation episodes as GSAC
    sac_mean_return: float
    sac_std_return: float
    sac_save_path: Path


def _algo_class(algo: str) -> type:
    from sb3_delayed.zoo.registry import register_algorithms

    return register_algorithms()[algo]


def evaluate_pendulum(
    save_path: Path, n_episodes: int, seed: int, algo: str = "gsac"
) -> tuple[float, float, float]:
    """
    Mean and std of the deterministic return of the saved model, and the random-action mean, same seeds.

    :param save_path: the run folder (holds ``Pendulum-v1.zip``)
    :param n_episodes: evaluation episodes
    :param seed: seed of the evaluation environment (the same episodes for every model)
    :param algo: the rl_zoo3 name of the model's algorithm (``gsac``, ``sac``, ...)
    """
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    model = _algo_class(algo).load(save_path / f"{ENV_ID}.zip", buffer_size=1, device="cpu")
    env = make_vec_env(ENV_ID, n_envs=1, seed=seed)
    mean_return, std_return = evaluate_policy(model, env, n_eval_episodes=n_episodes, deterministic=True)

    class RandomActions:
        def __init__(self, action_space: gym.spaces.Box):
            self.action_space = action_space

        def predict(self, observation, state=None, episode_start=None, deterministic=False):
            return np.stack([self.action_space.sample() for _ in range(len(observation))]), None

    env = make_vec_env(ENV_ID, n_envs=1, seed=seed)
    env.action_space.seed(seed)
    random_mean, _ = evaluate_policy(RandomActions(env.action_space), env, n_eval_episodes=n_episodes)
    return float(mean_return), float(std_return), float(random_mean)


def solve_corridor_delays(delays: Sequence[int], gamma: float) -> tuple[list[CorridorResult], object]:
    """Delayed policy iteration on the registered corridor, once per delay (all discounts ``gamma``)."""
    from sb3_delayed.discount import DelayedDiscount
    from sb3_delayed.tabular import DelayedPolicyIteration, success_rate

    corridor = gym.make(CORRIDOR_ID).unwrapped
    mdp = corridor.to_mdp()
    results = []
    for delay in delays:
        discount = DelayedDiscount([gamma] * (delay + 1))
        solution = DelayedPolicyIteration(mdp, discount, init="geometric").solve()
        success = np.asarray(
            success_rate(mdp, solution.policy, corridor.goal_states, per_state=True), dtype=bool
        )
        rate = float(success_rate(mdp, solution.policy, corridor.goal_states))
        results.append(
            CorridorResult(delay, solution.policy, success, rate, solution.converged, solution.n_iter)
        )
    return results, corridor


def plot_pendulum(runs: dict[str, Path], output: Path, title: str) -> Path:
    """Learning curves (training episodes, deterministic evaluations) of each labelled run on one axis."""
    import matplotlib.pyplot as plt

    from sb3_delayed.zoo.plotting import load_run

    figure, axis = plt.subplots(figsize=(6.5, 4))
    for index, (label, save_path) in enumerate(runs.items()):
        run = load_run(save_path, episode_window=1)
        color = f"C{index}"
        if run.train_timesteps is not None:
            axis.plot(
                run.train_timesteps,
                run.train_returns,
                "o-",
                color=color,
                alpha=0.35,
                markersize=3,
                label=f"{label}: training episodes",
            )
        if run.eval_timesteps is not None:
            axis.plot(
                run.eval_timesteps,
                run.eval_returns,
                "s-",
                color=color,
                linewidth=2,
                label=f"{label}: evaluation (deterministic)",
            )
    axis.set_xlabel("timesteps")
    axis.set_ylabel("episode return")
    axis.set_title(title)
    axis.grid(alpha=0.3)
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    plt.close(figure)
    return output


def plot_corridor(results: Sequence[CorridorResult], corridor, gamma: float, output: Path) -> Path:
    import matplotlib.pyplot as plt

    from sb3_delayed.discount import DelayedDiscount

    n_states = corridor.n_states
    figure, (weights_axis, success_axis) = plt.subplots(2, 1, figsize=(9, 6.5))
    horizon = 4 * n_states
    steps = np.arange(horizon)
    for result in results:
        discount = DelayedDiscount([gamma] * (result.delay + 1))
        weights = discount.eta(horizon) / discount.mass()  # normalised Phi_D(t)
        weights_axis.plot(steps, weights, label=f"D = {result.delay}")
    weights_axis.set_xlabel("t")
    weights_axis.set_ylabel("Phi_D(t) / sum_t Phi_D(t)")
    weights_axis.set_title(f"Weight of the reward at step t (all gamma_d = {gamma})")
    weights_axis.legend()
    weights_axis.grid(alpha=0.3)

    cells = np.arange(n_states)
    for index, result in enumerate(results):
        success_axis.fill_between(
            cells,
            index,
            index + 0.8 * result.success,
            step="mid",
            alpha=0.7,
            label=f"D = {result.delay}: success rate {result.success_rate:.4f}",
        )
    if corridor.penalty_cells is not None:
        first, last = corridor.penalty_cells
        success_axis.axvspan(first, last, color="red", alpha=0.3, label="penalty -1")
    success_axis.set_yticks(
        [index + 0.4 for index in range(len(results))], [f"D = {r.delay}" for r in results]
    )
    success_axis.set_xlabel("start cell (cell 0: deceptive 0.9, last cell: best 1.0)")
    success_axis.set_title("Start cells from which the policy reaches the best cell")
    success_axis.legend(loc="lower left", fontsize=8)
    figure.tight_layout()
    figure.savefig(output, dpi=120)
    plt.close(figure)
    return output


def run_demo(
    n_timesteps: int = 6000,
    seed: int = 0,
    eval_episodes: int = 10,
    output_dir: str | Path = DEFAULT_OUTPUT_DIR,
    log_folder: str | Path = "logs",
    corridor_delay: int = 5,
    corridor_gamma: float = 0.999,
    num_threads: int = 1,
    training_evals: int = 5,
    command: str | None = None,
) -> DemoResult:
    """
    Run the demo (see the module docstring).

    :param n_timesteps: training steps on Pendulum-v1 (GSAC and SAC each)
    :param seed: seed of training and evaluation
    :param eval_episodes: episodes of the final evaluation
    :param output_dir: folder of the figures and ``full_summary.txt`` (default ``logs/demo``, git-ignored)
    :param log_folder: rl_zoo3 log folder of the training runs (``sb3-delayed enjoy -f`` replays them)
    :param corridor_delay: the delayed criterion's D on the corridor (compared with D = 0)
    :param corridor_gamma: the corridor's common discount gamma_0 = .. = gamma_D
    :param num_threads: torch threads (1 is fastest for these small networks on a few cores)
    :param training_evals: evaluations (2 episodes each) during training, for the learning curve
    :param command: the command line to record in ``full_summary.txt`` (default: the ``run_demo`` call)
    :return: the measured numbers and the written files
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from sb3_delayed.zoo.experiment import train

    if n_timesteps < 1:
        raise ValueError(f"n_timesteps must be >= 1, got {n_timesteps}")
    if corridor_delay < 1:
        raise ValueError(f"corridor_delay must be >= 1 (it is compared with D = 0), got {corridor_delay}")
    start = time.perf_counter()
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)

    if training_evals < 1:
        raise ValueError(f"training_evals must be >= 1, got {training_evals}")
    eval_freq = max(n_timesteps // training_evals, 1)
    names = {"sac": "SAC", "gsac": "GSAC"}
    save_paths: dict[str, Path] = {}
    returns: dict[str, tuple[float, float]] = {}
    random_mean = float("nan")
    discount_text = ""
    print(f"[1/3] SAC and GSAC (delay 1) on {ENV_ID}: {n_timesteps} steps each with sb3-delayed train")
    for algo in ALGOS:
        print(f"  {names[algo]}: training")
        manager = train(
            [
                "--algo",
                algo,
                "--env",
                ENV_ID,
                "-n",
                str(n_timesteps),
                "-f",
                str(log_folder),
                "--seed",
                str(seed),
                "-P",
                "--eval-freq",
                str(eval_freq),
                "--eval-episodes",
                "2",
                "--num-threads",
                str(num_threads),
                "--verbose",
                "0",
            ]
        )
        assert manager is not None
        save_paths[algo] = Path(manager.save_path)
        mean, std, random_mean = evaluate_pendulum(save_paths[algo], eval_episodes, seed=seed + 1, algo=algo)
        returns[algo] = (mean, std)
        if algo == "gsac":
            from sb3_delayed.gsac import default_delay_weights

            config = manager.saved_config
            weights = config.get("delay_weights") or default_delay_weights(config["gammas"])
            discount_text = f"D = {config['delay']}, gammas = {config['gammas']}, delay_weights = {weights}"
    for algo in ALGOS:
        mean, std = returns[algo]
        print(
            f"{names[algo]} mean return over {eval_episodes} episodes: {mean:.1f} +/- {std:.1f}; "
            f"model in {save_paths[algo]}"
        )
    print(f"random actions on the same episodes: {random_mean:.1f}")
    mean_return, std_return = returns["gsac"]
    sac_mean, sac_std = returns["sac"]

    print(f"[2/3] Corridor ({CORRIDOR_ID}): delayed policy iteration, all gamma_d = {corridor_gamma}")
    corridor_results, corridor = solve_corridor_delays([0, corridor_delay], corridor_gamma)
    for result in corridor_results:
        kind = "geometric" if result.delay == 0 else "delayed"
        print(
            f"  D = {result.delay} ({kind}): success rate {result.success_rate:.4f} "
            f"({int(result.success.sum())} of {corridor.n_states} start cells), "
            f"{result.n_iter} policy iterations, converged={result.converged}"
        )

    print(f"[3/3] Figures in {output_dir}")
    figures = [
        plot_pendulum(
            {f"GSAC ({discount_text})": save_paths["gsac"], "SAC": save_paths["sac"]},
            output_dir / "pendulum_gsac_vs_sac.png",
            f"GSAC against SAC on {ENV_ID}, {n_timesteps} steps, seed {seed}",
        ),
        plot_corridor(corridor_results, corridor, corridor_gamma, output_dir / "corridor.png"),
    ]
    for figure in figures:
        print(f"  {figure}")
    seconds = time.perf_counter() - start
    summary = output_dir / FULL_SUMMARY
    lines = [
        f"command: {command or f'run_demo(n_timesteps={n_timesteps}, seed={seed})'}",
        f"GSAC ({discount_text}) on {ENV_ID}, {n_timesteps} steps, seed {seed}: mean return over "
        f"{eval_episodes} episodes {mean_return:.1f} +/- {std_return:.1f}",
        f"SAC on {ENV_ID}, {n_timesteps} steps, seed {seed}: mean return over "
        f"{eval_episodes} episodes {sac_mean:.1f} +/- {sac_std:.1f}",
        f"random actions on the same {eval_episodes} episodes: mean return {random_mean:.1f}",
    ]
    lines += [
        f"corridor, gamma_d = {corridor_gamma}, D = {result.delay}: success rate {result.success_rate:.4f} "
        f"({result.n_iter} policy iterations, converged={result.converged})"
        for result in corridor_results
    ]
    lines.append(f"wall time: {seconds:.0f} s")
    summary.write_text("\n".join(lines) + "\n")
    print(f"  {summary}")
    print(f"Demo done in {seconds:.0f} s")
    return DemoResult(
        mean_return=mean_return,
        std_return=std_return,
        random_mean_return=random_mean,
        corridor=corridor_results,
        figures=figures,
        save_path=save_paths["gsac"],
        seconds=seconds,
        sac_mean_return=sac_mean,
        sac_std_return=sac_std,
        sac_save_path=save_paths["sac"],
    )


#: the options of the full demo (``--full``) and their defaults: :func:`run_demo`'s own
FULL_DEFAULTS = {
    name: parameter.default
    for name, parameter in inspect.signature(run_demo).parameters.items()
    if name not in ("output_dir", "command")
}


def demo_main(argv: Sequence[str]) -> MazeDemoResult | DemoResult:
    """
    ``sb3-delayed demo``: parse ``argv``, then run the exact maze demo
    (:func:`~sb3_delayed.zoo.maze_demo.run_maze_demo`), or with ``--full`` the longer tour with learning
    runs (:func:`run_demo`).
    """
    parser = argparse.ArgumentParser(
        prog="sb3-delayed demo",
        description=(
            "Which goal SAC's criterion (gamma 0.99) and GSAC's (Phi_0 + 0.1 Phi_1) choose from every start "
            "cell of a grid maze, solved exactly in seconds; --full: GSAC and SAC training on Pendulum-v1 "
            "and the corridor (minutes)."
        ),
    )
    parser.add_argument(
        "--full",
        action="store_true",
        help="the longer tour: GSAC and SAC trained on Pendulum-v1, then the corridor solved (minutes)",
    )
    parser.add_argument(
        "--maze",
        choices=sorted(MAZE_IDS),
        default=None,
        help="the maze of the exact demo (default umaze)",
    )
    parser.add_argument(
        "-o",
        "--output-dir",
        default=DEFAULT_OUTPUT_DIR,
        help=f"folder of the figures and summary (default {DEFAULT_OUTPUT_DIR}, git-ignored)",
    )
    full = parser.add_argument_group("options of --full")
    for flags, kind, help_text in (
        (("-n", "--n-timesteps"), int, "training steps on Pendulum-v1 (GSAC and SAC each)"),
        (("--seed",), int, "seed of training and evaluation"),
        (("--eval-episodes",), int, "episodes of the final evaluation"),
        (("-f", "--log-folder"), str, "rl_zoo3 log folder of the training runs"),
        (("--corridor-delay",), int, "D of the delayed corridor criterion"),
        (("--corridor-gamma",), float, "common discount on the corridor"),
        (("--num-threads",), int, "torch threads"),
        (("--training-evals",), int, "evaluations during training"),
    ):
        default = FULL_DEFAULTS[flags[-1][2:].replace("-", "_")]
        full.add_argument(*flags, type=kind, help=f"{help_text} (default {default})")
    args = parser.parse_args(list(argv))
    command = command_line(argv)
    given = {name: getattr(args, name) for name in FULL_DEFAULTS if getattr(args, name) is not None}
    if not args.full:
        if given:
            flags = ", ".join("--" + name.replace("_", "-") for name in given)
            parser.error(f"{flags}: only with --full (the learning runs)")
        return run_maze_demo(args.maze or "umaze", args.output_dir, command=command)
    if args.maze is not None:
        parser.error("--maze: only without --full (the exact maze demo)")
    options = {**FULL_DEFAULTS, **given}
    return run_demo(output_dir=args.output_dir, command=command, **options)
