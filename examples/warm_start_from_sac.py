"""Warm-start GSAC from a trained SAC: its actor and its twin critic become GSAC's policy and level 0.

    python examples/warm_start_from_sac.py --sac-timesteps 6000 --gsac-timesteps 4000
    python examples/warm_start_from_sac.py --tiny       # 150 + 150 steps (also SB3_DELAYED_EXAMPLE_TINY=1)

Level 0 of GSAC is SAC's own critic (the gamma_0 value, never rescaled), so a trained SAC's actor and
critic can seed it; the higher levels start from scratch and learn from level 0's values. Both models
need the same network sizes, and GSAC the "separate" critic layout.
"""

from __future__ import annotations

import argparse
import os

import gymnasium as gym
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_delayed import GSAC


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="Pendulum-v1")
    parser.add_argument("--sac-timesteps", type=int, default=6000)
    parser.add_argument("--gsac-timesteps", type=int, default=4000)
    parser.add_argument("--tiny", action="store_true",
                        default=os.environ.get("SB3_DELAYED_EXAMPLE_TINY") == "1",
                        help="150 + 150 steps, small networks")
    args = parser.parse_args()
    net_arch = [16, 16] if args.tiny else [64, 64]
    if args.tiny:
        args.sac_timesteps = args.gsac_timesteps = 150
    settings = dict(policy_kwargs={"net_arch": net_arch}, learning_starts=100, seed=0)

    # 1. an ordinary SAC
    sac = SAC("MlpPolicy", args.env, **settings)
    sac.learn(args.sac_timesteps)

    # 2. GSAC with the same networks; one extra level (delay 1)
    gsac = GSAC("MlpPolicy", args.env, delay=1, critic_layout="separate", **settings)
    gsac.policy.actor.load_state_dict(sac.policy.actor.state_dict())  # the same actor class as SAC's
    gsac.critic.load_continuous_critic(sac.critic, level=0)  # SAC's twin Q-networks -> level 0
    gsac.critic_target.load_continuous_critic(sac.critic_target, level=0)  # and its Polyak target
    with th.no_grad():  # the same temperature (both learn it: ent_coef="auto" is the default)
        gsac.log_ent_coef.copy_(sac.log_ent_coef)

    # level 0 of GSAC now computes SAC's Q-values (the output is (levels, twins, batch))
    obs = th.as_tensor(gsac.env.observation_space.sample()[None], dtype=th.float32)
    action = th.as_tensor(gsac.env.action_space.sample()[None], dtype=th.float32)
    with th.no_grad():
        sac_q = th.cat(sac.critic(obs, action), dim=1)[0]
        gsac_q = gsac.critic(obs, action, levels=[0])[0, :, 0]
    print(f"SAC's twin Q: {sac_q.tolist()}; GSAC level 0: {gsac_q.tolist()}")
    assert th.allclose(sac_q, gsac_q, atol=1e-5), "level 0 should reproduce SAC's critic"

    # 3. continue with GSAC; its replay buffer starts empty, so it collects learning_starts steps first
    gsac.learn(args.gsac_timesteps)
    env = Monitor(gym.make(args.env))
    for name, model in (("SAC", sac), ("GSAC, warm-started", gsac)):
        mean, std = evaluate_policy(model, env, n_eval_episodes=1 if args.tiny else 5)
        print(f"{name}: evaluation return {mean:.1f} +- {std:.1f}")


if __name__ == "__main__":
    main()
