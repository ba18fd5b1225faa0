"""GSAC, SAC for delayed geometric discounts, laid out like sb3-contrib's algorithms."""

from sb3_delayed.gsac.buffers import DelayedNStepReplayBuffer, DelayedReplayBufferSamples
from sb3_delayed.gsac.critics import StackedLinear, VectorizedCritic
from sb3_delayed.gsac.elapsed_steps import ElapsedStepVecEnv
from sb3_delayed.gsac.gsac import GSAC
from sb3_delayed.gsac.options import default_delay_weights
from sb3_delayed.gsac.policies import CnnPolicy, GSACPolicy, MlpPolicy, MultiInputPolicy

__all__ = [
    "GSAC",
    "CnnPolicy",
    "DelayedNStepReplayBuffer",
    "DelayedReplayBufferSamples",
    "ElapsedStepVecEnv",
    "GSACPolicy",
    "MlpPolicy",
    "MultiInputPolicy",
    "StackedLinear",
    "VectorizedCritic",
    "default_delay_weights",
]
