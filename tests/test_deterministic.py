"""Two GSAC runs with the same seed are identical; different seeds differ."""

import numpy as np
import pytest

from sb3_delayed import GSAC


def run(seed, critic_layout, n_steps):
    model = GSAC(
        "MlpPolicy",
        "Pendulum-v1",
        delay=1,
        critic_layout=critic_layout,
        n_steps=n_steps,
        learning_starts=40,
        batch_size=16,
        policy_kwargs={"net_arch": [16]},
        seed=seed,
    )
    model.learn(100)
    observations = np.linspace(-1, 1, 30, dtype=np.float32).reshape(10, 3)
    actions, _ = model.predict(observations, deterministic=False)
    rewards = model.replay_buffer.rewards[: model.replay_buffer.pos]
    return actions, model.policy.parameters_to_vector(), rewards


@pytest.mark.parametrize("critic_layout, n_steps", [("separate", 1), ("shared", 3)])
def test_same_seed_same_run(critic_layout, n_steps):
    first, second = run(3, critic_layout, n_steps), run(3, critic_layout, n_steps)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    other = run(4, critic_layout, n_steps)
    assert not np.array_equal(first[1], other[1])
