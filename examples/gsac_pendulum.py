"""Drop-in GSAC: an SB3 SAC script where one import and one class name changed.

    python examples/gsac_pendulum.py --timesteps 10000
"""

import argparse

import gymnasium as gym
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_delayed import GSAC  # was: from stable_baselines3 import SAC

parser = argparse.ArgumentParser(description="GSAC on Pendulum-v1")
parser.add_argument("--timesteps", type=int, default=10_000)
parser.add_argument("--delay", type=int, default=1)
args = parser.parse_args()

# was: SAC("MlpPolicy", "Pendulum-v1", verbose=1); delay=1 adds one level of twin critics
model = GSAC("MlpPolicy", "Pendulum-v1", delay=args.delay, verbose=1)
model.learn(total_timesteps=args.timesteps, progress_bar=True)
model.save("gsac_pendulum")

model = GSAC.load("gsac_pendulum")
mean_return, std_return = evaluate_policy(model, Monitor(gym.make("Pendulum-v1")), n_eval_episodes=5)
print(f"evaluation return: {mean_return:.1f} +- {std_return:.1f}")
