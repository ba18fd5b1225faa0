"""The pay-once warning's helpers and predict's elapsed-step batch, against hand computations."""

from types import SimpleNamespace

import numpy as np
from gymnasium import spaces

from sb3_delayed.gsac.elapsed_steps import time_indexed_batch
from sb3_delayed.gsac.pay_once import pay_once_message, terminal_rewards


def _buffer(pos: int, rewards, dones, timeouts):
    column = lambda values: np.asarray(values, dtype=np.float32).reshape(-1, 1)  # noqa: E731
    return SimpleNamespace(
        pos=pos,
        buffer_size=len(rewards),
        rewards=column(rewards),
        dones=column(dones),
        timeouts=column(timeouts),
    )


def test_terminal_rewards_reads_from_start_to_pos_across_the_wrap():
    # rows 4, 0, 1 are read (start 4, pos 2 after a wrap); row 4 a termination paying 2, row 1 a time limit
    buffer = _buffer(2, rewards=[0.0, 3.0, 0.0, 5.0, 2.0], dones=[0, 1, 0, 1, 1], timeouts=[0, 1, 0, 0, 0])
    rewards, end = terminal_rewards(buffer, 4)
    assert end == 2 and rewards.tolist() == [2.0]  # row 3 (a termination paying 5) is before start
    assert terminal_rewards(buffer, None) is None
    assert terminal_rewards(SimpleNamespace(pos=0), 0) is None  # not SB3's buffer fields


def test_pay_once_message_names_the_peak_and_the_time_limit():
    eta = np.array([1.0, 2.0, 4.0, 4.0, 3.0])
    message = pay_once_message(1.0, eta, time_limit=2)
    assert "until step 2 (4 times its weight at step 0" in message  # the first of the tied maxima
    assert "2 times at the last step of the time limit, 2" in message  # eta[1] / eta[0]
    assert "may postpone it" in message
    assert "time limit" not in pay_once_message(1.0, eta, time_limit=10).split(")")[0]
    assert "may hurry into it" in pay_once_message(-1.0, eta, None)


def test_time_indexed_batch_counts_and_resets():
    space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    one = np.zeros(2, dtype=np.float32)
    timed, steps, vectorized = time_indexed_batch(one, space, None, None, step_scale=0.5)
    assert not vectorized and steps.tolist() == [0] and timed.shape == (1, 3)
    batch = np.ones((3, 2), dtype=np.float32)
    timed, steps, vectorized = time_indexed_batch(batch, space, [4, 5, 6], np.array([0, 1, 0]), 0.5)
    assert vectorized and steps.tolist() == [4, 0, 6]
    np.testing.assert_allclose(timed[:, -1], [2.0, 0.0, 3.0])  # n * step_scale
    dict_space = spaces.Dict({"x": space})
    timed, steps, _ = time_indexed_batch({"x": one}, dict_space, [7], None, 1.0)
    assert timed["elapsed_step"].tolist() == [[7.0]] and steps.tolist() == [7]
