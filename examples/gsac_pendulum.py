"""Drop-in GSAC: an SB3 SAC script where one import and one class name changed.

    python examples/gsac_pendulum.py --timesteps 10000
    python examples/gsac_pendulum.py --tiny      # 150 steps (also SB3_DELAYED_EXAMPLE_TINY=1)

The model is saved under ``--out`` (default ``results/examples/models/``, not committed) and loaded
back. Loading a model file unpickles Python objects: load only files you trust.
"""

import argparse
import os

import gymnasium as gym
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_delayed import GSAC  # was: from stable_baselines3 import SAC

parser = argparse.ArgumentParser(description="GSAC on Pendulum-v1")
parser.add_argument("--timesteps", type=int, default=10_000)
parser.add_argument("--delay", type=int, default=1)
parser.add_argument("--out", default="results/examples/models")
parser.add_argument("--tiny", action="store_true",
                    default=os.environ.get("SB3_DELAYED_EXAMPLE_TINY") == "1",
                    help="150 steps, 1 evaluation episode")
args = parser.parse_args()
timesteps, episodes = (150, 1) if args.tiny else (args.timesteps, 5)
os.makedirs(args.out, exist_ok=True)
path = os.path.join(args.out, "gsac_pendulum")

# was: SAC("MlpPolicy", "Pendulum-v1", verbose=1); delay=1 adds one level of twin critics
model = GSAC("MlpPolicy", "Pendulum-v1", delay=args.delay, verbose=1)
model.learn(total_timesteps=timesteps, progress_bar=not args.tiny)
model.save(path)

model = GSAC.load(path)
mean_return, std_return = evaluate_policy(model, Monitor(gym.make("Pendulum-v1")), n_eval_episodes=episodes)
print(f"evaluation return: {mean_return:.1f} +- {std_return:.1f}")
