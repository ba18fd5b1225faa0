"""Save / load of GSAC: identical predictions, replay buffers, continued training, space checks."""

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.env_util import make_vec_env

from sb3_delayed import GSAC
from sb3_delayed.gsac import DelayedNStepReplayBuffer

SMALL = dict(learning_starts=30, batch_size=16, policy_kwargs={"net_arch": [16]}, seed=0)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(delay=2, gammas=[0.9, 0.8, 0.7], critic_layout="separate", ent_coef="auto"),
        dict(
            delay=1,
            critic_layout="shared",
            delay_weights=[0.3, 0.7],
            normalize_levels=False,
            ent_coef=0.1,
            entropy_scale="mass",
            n_steps=3,
            delayed_update_ratio=2,
        ),
    ],
)
def test_round_trip(tmp_path, kwargs):
    model = GSAC("MlpPolicy", "Pendulum-v1", **kwargs, **SMALL)
    model.learn(60)
    observations = np.random.default_rng(0).uniform(-1, 1, (20, 3)).astype(np.float32)
    actions, _ = model.predict(observations, deterministic=True)
    model.save(tmp_path / "gsac.zip")
    model.save_replay_buffer(tmp_path / "buffer.pkl")

    loaded = GSAC.load(tmp_path / "gsac.zip", env=make_vec_env("Pendulum-v1", n_envs=1))
    loaded_actions, _ = loaded.predict(observations, deterministic=True)
    np.testing.assert_array_equal(loaded_actions, actions)
    options = ("delay", "gammas", "delay_weights", "critic_layout", "normalize_levels", "entropy_scale")
    for name in (*options, "delayed_update_ratio", "n_steps"):
        assert getattr(loaded, name) == getattr(model, name), name
    saved_state, restored_state = model.policy.state_dict(), loaded.policy.state_dict()
    assert list(saved_state) == list(restored_state)
    for name in saved_state:
        assert th.equal(saved_state[name], restored_state[name]), name
    th.testing.assert_close(loaded._level_scales, model._level_scales)
    if model.ent_coef_optimizer is not None:
        assert th.equal(loaded.log_ent_coef.detach(), model.log_ent_coef.detach())

    loaded.load_replay_buffer(tmp_path / "buffer.pkl")
    assert loaded.replay_buffer.pos == model.replay_buffer.pos
    np.testing.assert_array_equal(loaded.replay_buffer.rewards, model.replay_buffer.rewards)
    if model.n_steps > 1:
        assert isinstance(loaded.replay_buffer, DelayedNStepReplayBuffer)
    updates = loaded._n_updates
    loaded.learn(40, reset_num_timesteps=False)
    assert loaded.num_timesteps == 100 and loaded._n_updates == updates + 40


def test_load_checks_spaces(tmp_path):
    model = GSAC("MlpPolicy", "Pendulum-v1", delay=1, **SMALL)
    model.save(tmp_path / "gsac.zip")
    with pytest.raises(ValueError, match="Observation spaces do not match"):
        GSAC.load(tmp_path / "gsac.zip", env=make_vec_env("MountainCarContinuous-v0", n_envs=1))


def test_policy_save_load(tmp_path):
    model = GSAC("MlpPolicy", "Pendulum-v1", delay=1, critic_layout="shared", **SMALL)
    model.policy.save(tmp_path / "policy.pth")
    policy = type(model.policy).load(tmp_path / "policy.pth")
    assert policy.critic.n_levels == 2 and policy.critic.critic_layout == "shared"
    observation = np.zeros((1, 3), dtype=np.float32)
    np.testing.assert_array_equal(
        policy.predict(observation, deterministic=True)[0], model.predict(observation, deterministic=True)[0]
    )
