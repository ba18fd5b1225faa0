"""DelayedNStepReplayBuffer: per-level n-step quantities against brute-force sums."""

import functools
import itertools

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer

from sb3_delayed.gsac import DelayedNStepReplayBuffer

OBS_SPACE = spaces.Box(-10, 10, (2,))
ACTION_SPACE = spaces.Box(-1, 1, (1,))


@functools.cache
def _phi_brute_force(gammas, level, t):
    """Phi_level(t): sum over a_0 + .. + a_level = t of prod_i gamma_i^a_i, by enumeration."""
    return sum(
        float(np.prod([g**a for g, a in zip(gammas, exponents, strict=False)]))
        for exponents in itertools.product(range(t + 1), repeat=level + 1)
        if sum(exponents) == t
    )


def phi_brute_force(gammas, level, t):
    return _phi_brute_force(tuple(gammas), level, t)


def fill(buffer, n_transitions, rng, p_terminated=0.1, p_truncated=0.1):
    """Random transitions; returns per-step records (rewards, terminated, truncated) in insertion order."""
    records = []
    for step in range(n_transitions):
        obs = np.full((buffer.n_envs, 2), step, dtype=np.float32)
        next_obs = obs + 0.5
        rewards = rng.normal(size=buffer.n_envs)
        terminated = rng.random(buffer.n_envs) < p_terminated
        truncated = ~terminated & (rng.random(buffer.n_envs) < p_truncated)
        infos = [{"TimeLimit.truncated": bool(flag)} for flag in truncated]
        actions = rng.uniform(-1, 1, (buffer.n_envs, 1))
        buffer.add(obs, next_obs, actions, rewards, terminated | truncated, infos)
        records.append((rewards, terminated, truncated))
    return records


def expected_window(records, n_transitions, start_step, env, n_steps, gammas):
    """Brute force: walk forward from ``start_step`` until termination, truncation, newest step or n."""
    step, k = start_step, 1
    while True:
        _, terminated, truncated = records[step]
        if terminated[env] or truncated[env] or step == n_transitions - 1 or k == n_steps:
            break
        step, k = step + 1, k + 1
    rewards = [records[start_step + t][0][env] for t in range(k)]
    level_rewards = [
        sum(phi_brute_force(gammas, d, t) * r for t, r in enumerate(rewards)) for d in range(len(gammas))
    ]
    bootstrap = np.linalg.matrix_power(np.triu(np.repeat(np.array(gammas)[:, None], len(gammas), 1)), k)
    return level_rewards, bootstrap, float(records[step][1][env]), step


@pytest.mark.parametrize("gammas, n_steps", [([0.9, 0.7], 3), ([0.95, 0.8, 0.5], 4), ([0.9], 5)])
def test_windows_against_brute_force(gammas, n_steps):
    """Full buffer (wrapped around), 2 envs, terminations and truncations at random places."""
    n_transitions = 47
    buffer = DelayedNStepReplayBuffer(60, OBS_SPACE, ACTION_SPACE, n_envs=2, n_steps=n_steps, gammas=gammas)
    buffer_size = buffer.buffer_size  # slots per env: 60 // n_envs
    records = fill(buffer, n_transitions, np.random.default_rng(1))
    assert buffer.full and buffer.pos == n_transitions % buffer_size
    batch_inds = np.arange(buffer_size)
    np.random.seed(3)
    env_indices = np.random.randint(0, high=2, size=(buffer_size,))
    np.random.seed(3)
    samples = buffer._get_samples(batch_inds)
    # slot i holds the newest step whose index is i modulo the buffer size
    steps = [max(s for s in range(n_transitions) if s % buffer_size == i) for i in batch_inds]
    for row, (step, env) in enumerate(zip(steps, env_indices, strict=True)):
        window = expected_window(records, n_transitions, step, env, n_steps, gammas)
        level_rewards, bootstrap, terminated, last = window
        np.testing.assert_allclose(samples.level_rewards[row].numpy(), level_rewards, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(samples.bootstrap_weights[row].numpy(), bootstrap, rtol=1e-5, atol=1e-7)
        assert float(samples.dones[row]) == terminated
        assert float(samples.next_observations[row, 0]) == last + 0.5
        assert float(samples.observations[row, 0]) == step


def test_delay_zero_matches_sb3_nstep_buffer():
    """For one discount the per-level quantities are SB3's n-step return and gamma^k."""
    kwargs = dict(n_envs=2)
    ours = DelayedNStepReplayBuffer(25, OBS_SPACE, ACTION_SPACE, n_steps=4, gammas=[0.9], **kwargs)
    sb3 = NStepReplayBuffer(25, OBS_SPACE, ACTION_SPACE, n_steps=4, gamma=0.9, **kwargs)
    fill(ours, 40, np.random.default_rng(5))
    fill(sb3, 40, np.random.default_rng(5))
    for seed in range(3):
        np.random.seed(seed)
        expected = sb3.sample(16)
        np.random.seed(seed)
        actual = ours.sample(16)
        for name in ("observations", "actions", "next_observations", "dones", "rewards", "discounts"):
            actual_values, expected_values = getattr(actual, name).numpy(), getattr(expected, name).numpy()
            np.testing.assert_allclose(actual_values, expected_values, rtol=1e-6)
        np.testing.assert_allclose(actual.level_rewards.numpy(), expected.rewards.numpy(), rtol=1e-6)


@pytest.mark.parametrize("k", [1, 2, 5])
def test_shift_identity(k):
    """Q_d = sum_{t<k} Phi_d(t) r_t + sum_{i<=d} (Gamma^k)[i, d] Q_i(s_k), on a finite reward sequence."""
    gammas = [0.8, 0.6, 0.5]
    rewards = np.random.default_rng(0).normal(size=12)

    def value(level, start):
        # exact: the rewards stop after the sequence
        terms = range(len(rewards) - start)
        return sum(phi_brute_force(gammas, level, t) * rewards[start + t] for t in terms)

    buffer = DelayedNStepReplayBuffer(4, OBS_SPACE, ACTION_SPACE, n_steps=k, gammas=gammas)
    head = rewards[:k] @ buffer.phi_table.T[:k]  # per-level window rewards, (D+1,)
    weights = buffer.gamma_powers[k - 1]
    for level in range(3):
        tail = sum(weights[i, level] * value(i, k) for i in range(level + 1))
        assert head[level] + tail == pytest.approx(value(level, 0), rel=1e-5)


def test_memory_does_not_grow_with_delay():
    def nbytes(buffer):
        return sum(
            getattr(buffer, name).nbytes
            for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
        )

    plain = ReplayBuffer(1000, OBS_SPACE, ACTION_SPACE)
    for gammas in ([0.99], [0.99, 0.98, 0.97, 0.96, 0.95]):
        delayed = DelayedNStepReplayBuffer(1000, OBS_SPACE, ACTION_SPACE, n_steps=5, gammas=gammas)
        assert nbytes(delayed) == nbytes(plain)


def test_rejects_bad_arguments():
    with pytest.raises(ValueError, match="n_steps"):
        DelayedNStepReplayBuffer(10, OBS_SPACE, ACTION_SPACE, n_steps=0, gammas=[0.9])
    with pytest.raises(ValueError, match="gammas"):
        DelayedNStepReplayBuffer(10, OBS_SPACE, ACTION_SPACE, n_steps=2, gammas=[0.9, 1.0])
    with pytest.raises(ValueError, match="optimize_memory_usage"):
        DelayedNStepReplayBuffer(
            10,
            OBS_SPACE,
            ACTION_SPACE,
            n_steps=2,
            gammas=[0.9],
            optimize_memory_usage=True,
            handle_timeout_termination=False,
        )
