"""Every space SB3's SAC takes, GSAC takes (after SB3's own ``tests/test_spaces.py``), and ``delay=0`` is
SAC on each: flat and multidimensional ``Box`` actions and observations, float32 and float64, bounded and
unbounded observations, ``Dict``, ``MultiDiscrete``, ``MultiBinary`` and image observations."""

import copy
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.envs import FakeImageEnv
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import Logger
from test_gsac_sac_equivalence import copy_sac_into_gsac, train_alike

from sb3_delayed import GSAC
from sb3_delayed.gsac.options import UnsupportedSpaceError

BOX_32 = spaces.Box(low=-1, high=1, shape=(2,), dtype=np.float32)
BOX_64 = spaces.Box(low=-1, high=1, shape=(2,), dtype=np.float64)
NET = {"net_arch": [12]}


@dataclass
class DummyEnv(gym.Env):
    """Random observations, reward 0 (SB3's ``DummyEnv``); ``reward`` makes the critics' targets non-zero."""

    observation_space: spaces.Space
    action_space: spaces.Space
    reward: float = 0.0

    def step(self, action):
        assert self.action_space.contains(np.asarray(action, dtype=self.action_space.dtype))
        reward = self.reward * float(np.sum(action))
        return self.observation_space.sample(), reward, False, False, {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            super().reset(seed=seed)
            self.observation_space.seed(seed)
        return self.observation_space.sample(), {}


def image_env() -> gym.Env:
    return FakeImageEnv(screen_height=36, screen_width=36, n_channels=1, discrete=False)


#: name -> (observation space, action space); None: an image environment (CnnPolicy)
SPACES = {
    "box32": (BOX_32, BOX_32),
    "box64": (BOX_64, BOX_64),
    "box64-obs-box32-action": (BOX_64, BOX_32),
    "multidim-action": (BOX_32, spaces.Box(low=-1, high=1, shape=(2, 2), dtype=np.float32)),
    "multidim-obs": (spaces.Box(low=-1, high=1, shape=(2, 3), dtype=np.float32), BOX_32),
    "unbounded-obs": (spaces.Box(low=-np.inf, high=np.inf, shape=(3,), dtype=np.float32), BOX_32),
    "asymmetric-action-bounds": (
        BOX_32,
        spaces.Box(low=np.float32([0, -3]), high=np.float32([2, 5]), dtype=np.float32),
    ),
    "dict": (spaces.Dict({"a": BOX_32, "b": BOX_32}), BOX_32),
    "dict-mixed-dtypes": (spaces.Dict({"a": BOX_32, "b": BOX_64}), BOX_32),
    "multidiscrete-obs": (spaces.MultiDiscrete([4, 3]), BOX_32),
    "multibinary-obs": (spaces.MultiBinary(8), BOX_32),
    "multibinary-2d-obs": (spaces.MultiBinary((3, 2)), BOX_32),
    "image": None,
}


def make_env(name: str, reward: float = 0.0) -> gym.Env:
    if SPACES[name] is None:
        return image_env()
    observation_space, action_space = SPACES[name]
    env = DummyEnv(copy.deepcopy(observation_space), copy.deepcopy(action_space), reward)
    return gym.wrappers.TimeLimit(env, max_episode_steps=50)


def policy_of(env: gym.Env) -> str:
    if is_image_env(env):
        return "CnnPolicy"
    return "MultiInputPolicy" if isinstance(env.observation_space, spaces.Dict) else "MlpPolicy"


def is_image_env(env: gym.Env) -> bool:
    return isinstance(env.unwrapped, FakeImageEnv)


def small_kwargs(env: gym.Env) -> dict:
    kwargs = dict(learning_starts=30, train_freq=32, batch_size=16, buffer_size=500, policy_kwargs=NET)
    if is_image_env(env):
        kwargs["policy_kwargs"] = {**NET, "features_extractor_kwargs": {"features_dim": 16}}
    return kwargs


@pytest.mark.filterwarnings("ignore:.*(recommend|unconventional shape):UserWarning")
@pytest.mark.parametrize("name", [name for name in SPACES if name != "image"])
def test_the_test_envs_are_valid(name):
    check_env(make_env(name).unwrapped, skip_render_check=True)


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("name", list(SPACES))
def test_gsac_trains_where_sac_trains(name, delay):
    env = make_env(name)
    SAC(policy_of(env), env, seed=0, **small_kwargs(env)).learn(64)  # SAC takes this space
    model = GSAC(policy_of(env), env, delay=delay, seed=0, **small_kwargs(env))
    model.learn(64)
    assert model._n_updates > 0
    observation, _ = env.reset(seed=1)
    for deterministic in (False, True):
        action, _ = model.predict(observation, deterministic=deterministic)
        assert action.shape == env.action_space.shape and action.dtype == env.action_space.dtype
        assert env.action_space.contains(action)
    evaluate_policy(model, env, n_eval_episodes=2, warn=False)


#: every option whose effect vanishes at delay 0 (a geometric criterion): GSAC must still be SAC with it on
DELAY_ZERO_OPTIONS = {
    "criterion_origin": "episode",
    "terminal_targets": "absorbing",
    "truncated_elapsed_step": "last",
}


@pytest.mark.parametrize("options", [{}, DELAY_ZERO_OPTIONS], ids=["defaults", "new-options"])
@pytest.mark.parametrize("name", list(SPACES))
def test_delay_zero_is_sac_on_every_space(name, options):
    """SAC's weights copied into GSAC delay 0, the same buffer and random state: the same update."""
    env = make_env(name, reward=0.5)
    kwargs = {**small_kwargs(env), "learning_starts": 10_000}
    sac = SAC(policy_of(env), env, seed=4, **kwargs)
    sac.learn(200)  # fills the buffer without updates
    gsac = GSAC(policy_of(env), make_env(name, reward=0.5), delay=0, seed=4, **kwargs, **options)
    gsac.set_logger(Logger(folder=None, output_formats=[]))
    gsac.replay_buffer = copy.deepcopy(sac.replay_buffer)
    copy_sac_into_gsac(sac, gsac)
    logged = train_alike({"sac": sac, "gsac": gsac}, seed=9, gradient_steps=3, batch_size=16)
    for key in ("train/critic_loss", "train/actor_loss", "train/ent_coef", "train/ent_coef_loss"):
        assert logged["gsac"][key] == pytest.approx(logged["sac"][key], rel=1e-5, abs=1e-6), key
    for actual, expected in zip(gsac.actor.parameters(), sac.actor.parameters(), strict=True):
        th.testing.assert_close(actual, expected, rtol=1e-5, atol=1e-6)


def test_gsde_with_a_multidimensional_action():
    # SB3's test_sde_multi_dim, for GSAC
    env = make_env("multidim-action")
    GSAC(
        "MlpPolicy", env, learning_starts=10, use_sde=True, sde_sample_freq=2, use_sde_at_warmup=True,
        policy_kwargs=NET, batch_size=16,
    ).learn(40)  # fmt: skip


@pytest.mark.parametrize(
    "action_space",
    [
        spaces.Discrete(3),
        spaces.MultiDiscrete([3, 2]),
        spaces.MultiBinary(2),
        spaces.Box(low=-np.inf, high=np.inf, shape=(2,), dtype=np.float32),
        spaces.Box(low=np.float32([-1.0, -np.inf]), high=np.float32([1.0, 1.0]), dtype=np.float32),
    ],
    ids=["discrete", "multidiscrete", "multibinary", "unbounded-box", "half-bounded-box"],
)
def test_what_sac_refuses_gsac_refuses_with_a_clear_message(action_space):
    env = DummyEnv(BOX_32, action_space)
    with pytest.raises(AssertionError):
        SAC("MlpPolicy", env)
    with pytest.raises(UnsupportedSpaceError, match="GSAC needs a Box action space"):
        GSAC("MlpPolicy", env)
