"""An Optuna search over GSAC's hyperparameters, the delay included, with the package's sampler.

    python examples/optuna_search.py --trials 20 --timesteps 5000
    python examples/optuna_search.py --storage sqlite:///gsac.db --study-name gsac   # resumable, shareable
    python examples/optuna_search.py --tiny    # 2 trials of 150 steps (also SB3_DELAYED_EXAMPLE_TINY=1)

``sample_gsac_params`` is the sampler that ``sb3-delayed train -optimize`` uses: rl-zoo's SAC space
(gamma_0, batch size, learning rate, train frequency, tau, network size) plus ``delay`` in {0, 1, 2, 3},
one extra discount per level and ``delayed_update_ratio``. Several processes (or machines) can share
one study through the same ``--storage`` and ``--study-name``, each with its own ``--seed``.
The command-line equivalent is ``sb3-delayed train --algo gsac --env Pendulum-v1 -optimize ...``.
"""

from __future__ import annotations

import argparse
import os

import gymnasium as gym
import optuna
import torch as th
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_delayed import GSAC
from sb3_delayed.zoo.tuning import sample_gsac_params


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--timesteps", type=int, default=5000)
    parser.add_argument("--eval-episodes", type=int, default=5)
    parser.add_argument("--storage", default=None, help="an Optuna storage URL; default in memory")
    parser.add_argument("--study-name", default="gsac-example")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tiny", action="store_true",
                        default=os.environ.get("SB3_DELAYED_EXAMPLE_TINY") == "1",
                        help="2 trials of 150 steps")
    args = parser.parse_args()
    if args.tiny:
        args.trials, args.timesteps, args.eval_episodes = 2, 150, 1
    th.set_num_threads(1)
    eval_env = Monitor(gym.make(args.env))
    n_actions = eval_env.action_space.shape[0]

    def objective(trial: optuna.Trial) -> float:
        # GSAC keyword arguments: gamma, gammas, delay, delayed_update_ratio, batch_size, tau, net_arch, ...
        params = sample_gsac_params(trial, n_actions, n_envs=1,
                                    additional_args={"using_her_replay_buffer": False})
        if args.tiny:  # keep the smoke run fast whatever the sampler proposes
            params.update(batch_size=32, policy_kwargs={"net_arch": [16, 16]}, train_freq=1, gradient_steps=1)
        model = GSAC("MlpPolicy", args.env, learning_starts=min(1000, args.timesteps // 2), seed=args.seed,
                     **params)
        model.learn(args.timesteps)
        mean_return, _ = evaluate_policy(model, eval_env, n_eval_episodes=args.eval_episodes)
        return float(mean_return)

    study = optuna.create_study(
        study_name=args.study_name,
        storage=args.storage,  # None: in memory; e.g. sqlite:///gsac.db to resume or share the study
        load_if_exists=True,
        direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=args.seed),  # a distinct seed per worker
    )
    study.optimize(objective, n_trials=args.trials)
    best = study.best_trial
    print(f"best trial {best.number}: return {best.value:.1f}, delay {best.params['delay']}, "
          f"gammas {best.user_attrs['gammas']}")


if __name__ == "__main__":
    main()
