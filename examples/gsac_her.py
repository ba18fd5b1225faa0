"""GSAC with hindsight experience replay (HER) on a goal-conditioned, dict-observation environment.

    python examples/gsac_her.py --timesteps 5000
    python examples/gsac_her.py --tiny        # 300 steps (also SB3_DELAYED_EXAMPLE_TINY=1)

SB3's ``BitFlippingEnv`` (continuous actions) observes a dict of ``observation``, ``achieved_goal`` and
``desired_goal``; ``MultiInputPolicy`` reads it, and SB3's ``HerReplayBuffer`` relabels stored
transitions with goals reached later in the episode. Both work with GSAC exactly as with SAC.
(GSAC's delayed n-step targets, ``n_steps > 1``, do not support dict observations.)
"""

from __future__ import annotations

import argparse
import os

from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.envs import BitFlippingEnv
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_delayed import GSAC


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-bits", type=int, default=8)
    parser.add_argument("--timesteps", type=int, default=5000)
    parser.add_argument("--tiny", action="store_true",
                        default=os.environ.get("SB3_DELAYED_EXAMPLE_TINY") == "1",
                        help="300 steps, small networks")
    args = parser.parse_args()
    if args.tiny:
        args.n_bits, args.timesteps = 4, 300

    # an episode lasts n_bits steps; reward 0 on reaching the goal, -1 otherwise
    env = BitFlippingEnv(n_bits=args.n_bits, continuous=True, max_steps=args.n_bits)
    model = GSAC(
        "MultiInputPolicy",
        env,
        delay=1,
        gammas=[0.95, 0.95],
        replay_buffer_class=HerReplayBuffer,
        # 4 relabelled goals per real one, drawn from the states reached later in the episode
        replay_buffer_kwargs=dict(n_sampled_goal=4, goal_selection_strategy="future"),
        learning_starts=2 * args.n_bits,  # HER needs at least one finished episode in the buffer
        policy_kwargs={"net_arch": [32, 32] if args.tiny else [256, 256]},
        seed=0,
        verbose=0,
    )
    model.learn(args.timesteps)
    eval_env = Monitor(BitFlippingEnv(n_bits=args.n_bits, continuous=True, max_steps=args.n_bits))
    mean, _ = evaluate_policy(model, eval_env, n_eval_episodes=5 if args.tiny else 20)
    # the return is minus the number of steps spent away from the goal
    print(f"mean evaluation return {mean:.2f} (0 would be: goal reached at once)")


if __name__ == "__main__":
    main()
