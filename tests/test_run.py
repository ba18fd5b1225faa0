"""GSAC runs wherever SAC runs: Box and dict observations (HER), VecEnvs, images, callbacks."""

import numpy as np
import pytest
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.envs import BitFlippingEnv, FakeImageEnv
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import configure

from sb3_delayed import GSAC
from sb3_delayed.gsac import CnnPolicy, DelayedNStepReplayBuffer, MlpPolicy, MultiInputPolicy

SMALL = dict(learning_starts=50, batch_size=16, policy_kwargs={"net_arch": [16]}, seed=0)


@pytest.mark.parametrize("critic_layout", ["separate", "shared"])
@pytest.mark.parametrize("delay", [0, 1, 2])
def test_pendulum(delay, critic_layout):
    model = GSAC("MlpPolicy", "Pendulum-v1", delay=delay, critic_layout=critic_layout, **SMALL)
    model.set_logger(configure(None, []))
    model.learn(120)
    assert model.critic.n_levels == delay + 1 and model.critic.critic_layout == critic_layout
    values = model.logger.name_to_value
    for key in ("train/actor_loss", "train/ent_coef", "train/ent_coef_loss", "train/critic_loss"):
        assert np.isfinite(values[key]), key
    for level in range(delay + 1):
        assert np.isfinite(values[f"train/critic_loss_{level}"]) and np.isfinite(values[f"train/q_{level}"])
    assert f"train/critic_loss_{delay + 1}" not in values


def test_n_steps_uses_delayed_buffer_and_options():
    model = GSAC(
        "MlpPolicy",
        "Pendulum-v1",
        delay=1,
        gammas=[0.95, 0.9],
        delay_weights=[-0.5, 1.5],
        n_steps=3,
        delayed_update_ratio=2,
        normalize_levels=False,
        ent_coef=0.1,
        target_update_interval=2,
        use_sde=True,
        **SMALL,
    )
    assert isinstance(model.replay_buffer, DelayedNStepReplayBuffer)
    assert model.replay_buffer.n_steps == 3 and model.gamma == 0.95
    model.learn(100)
    assert model._n_updates > 0


def test_vec_env_two_envs():
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=0)
    model = GSAC("MlpPolicy", env, delay=1, n_steps=2, train_freq=2, gradient_steps=-1, **SMALL)
    model.learn(120)
    assert model.num_timesteps >= 120 and model._n_updates > 0


def test_her_dict_observations():
    env = BitFlippingEnv(n_bits=4, continuous=True, max_steps=4)
    model = GSAC(
        "MultiInputPolicy",
        env,
        delay=1,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs=dict(n_sampled_goal=2, goal_selection_strategy="future"),
        **SMALL,
    )
    model.learn(70)
    assert isinstance(model.policy, MultiInputPolicy) and model._n_updates > 0


def test_cnn_policy_and_shared_extractor():
    env = FakeImageEnv(screen_height=40, screen_width=40, n_channels=1, discrete=False)
    policy_kwargs = {"net_arch": [16], "share_features_extractor": True}
    kwargs = {**SMALL, "buffer_size": 200, "policy_kwargs": policy_kwargs}
    model = GSAC("CnnPolicy", env, delay=1, critic_layout="shared", **kwargs)
    assert isinstance(model.policy, CnnPolicy)
    assert model.critic.features_extractor is model.actor.features_extractor
    model.learn(70)
    assert model._n_updates > 0


def test_callbacks_progress_bar_and_evaluation(tmp_path):
    eval_env = make_vec_env("Pendulum-v1", n_envs=1, seed=1)
    eval_callback = EvalCallback(eval_env, n_eval_episodes=1, eval_freq=60, log_path=str(tmp_path), verbose=0)
    checkpoint = CheckpointCallback(save_freq=60, save_path=str(tmp_path), name_prefix="gsac")
    model = GSAC(MlpPolicy, "Pendulum-v1", delay=1, **SMALL)
    model.learn(120, callback=[eval_callback, checkpoint], progress_bar=True)
    assert (tmp_path / "evaluations.npz").exists()
    checkpoints = sorted(p.name for p in tmp_path.glob("gsac_*_steps.zip"))
    assert checkpoints == ["gsac_120_steps.zip", "gsac_60_steps.zip"]
    mean_reward, _ = evaluate_policy(model, eval_env, n_eval_episodes=1)
    assert np.isfinite(mean_reward)
    assert isinstance(GSAC.load(tmp_path / "gsac_60_steps.zip"), GSAC)
