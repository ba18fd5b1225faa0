"""``terminal_targets="absorbing"``: a termination enters an absorbing state that pays ``(1 - gamma_0) r`` at
every step (``r`` the last reward), so level 0 keeps SAC's target and a reward paid once is worth more the
sooner it comes at every level. Hand computations against the library's targets."""

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from test_gsac_targets import gamma_power_by_hand, hand_targets, make_model, phi_brute_force

from sb3_delayed import GSAC, DelayedDiscount


def tail_sum(gammas, level, start, horizon=4000):
    """``sum_{start <= t < horizon} Phi_level(t)`` by the level recursion written out (converged there)."""
    phi = np.zeros(horizon)
    phi[0] = 1.0
    for t in range(1, horizon):
        phi[t] = gammas[0] * phi[t - 1]
    for d in range(1, level + 1):
        previous, phi = phi, np.zeros(horizon)
        for t in range(horizon):
            phi[t] = previous[t] + (gammas[d] * phi[t - 1] if t else 0.0)
    return float(phi[start:].sum())


@pytest.mark.parametrize("value", ["zero", "Absorbing", None, 1])
def test_bad_terminal_targets(value):
    with pytest.raises(ValueError, match="terminal_targets"):
        GSAC("MlpPolicy", "Pendulum-v1", terminal_targets=value)


def test_absorbing_gains_by_hand():
    gains = DelayedDiscount([0.9, 0.8, 0.5]).absorbing_gains()
    # (1 - gamma_0) m_d - 1 with m_d = prod_{i<=d} 1 / (1 - gamma_i)
    np.testing.assert_allclose(gains, [0.0, 1 / 0.2 - 1, 1 / (0.2 * 0.5) - 1], rtol=1e-12)
    assert gains[0] == 0.0


@pytest.mark.parametrize("normalize", [False, True])
@pytest.mark.parametrize("delay, gammas", [(1, [0.9, 0.8]), (2, [0.95, 0.7, 0.5])])
def test_one_step_absorbing_targets(delay, gammas, normalize):
    model = make_model(delay, gammas, normalize, terminal_targets="absorbing")
    gen = th.Generator().manual_seed(2)
    batch = 5
    obs_next = th.randn(batch, 3, generator=gen)
    rewards = th.randn(batch, 1, generator=gen)
    dones = th.tensor([[1.0], [0.0], [1.0], [0.0], [0.0]])
    data = ReplayBufferSamples(th.randn(batch, 3), th.rand(batch, 1) * 2 - 1, obs_next, dones, rewards)
    th.manual_seed(4)
    with th.no_grad():
        targets = model._critic_targets(data, model.ent_coef_tensor).numpy()
    # not terminated: as with "cut"
    level_rewards = [[float(r)] * (delay + 1) for r in rewards]
    one_step = [gamma_power_by_hand(gammas, 1)] * batch
    expected = hand_targets(model, obs_next, level_rewards, one_step, dones[:, 0].tolist(), 4)
    np.testing.assert_allclose(targets[[1, 3, 4]], expected[[1, 3, 4]], rtol=1e-5, atol=1e-5)
    # terminated: sum_t Phi_d(t) (1 - gamma_0) r = r prod_{1<=i<=d} 1 / (1 - gamma_i); level 0 is SAC's r
    for row in (0, 2):
        r = float(rewards[row])
        by_hand = [r * float(np.prod([1 / (1 - g) for g in gammas[1 : d + 1]])) for d in range(delay + 1)]
        np.testing.assert_allclose(targets[row], by_hand, rtol=1e-5)
        assert targets[row][0] == pytest.approx(r, rel=1e-6)


@pytest.mark.parametrize("delay, gammas", [(1, [0.9, 0.8]), (2, [0.95, 0.7, 0.5])])
def test_three_step_absorbing_terms(delay, gammas):
    """A window of k steps ending in a termination: level d's target is the window's rewards before its
    last step plus the last reward paid at the rate (1 - gamma_0) from step k-1 on."""
    model = make_model(delay, gammas, True, n_steps=3, learning_starts=0, terminal_targets="absorbing")
    buffer = model.replay_buffer
    rng = np.random.default_rng(3)
    rewards = rng.normal(size=10)
    terminated = np.zeros(10, dtype=bool)
    terminated[[4, 7]] = True
    observations = rng.normal(size=(11, 3)).astype(np.float32)
    for t in range(10):
        buffer.add(observations[t][None], observations[t + 1][None], rng.uniform(-1, 1, (1, 1)),
                   np.array([rewards[t]]), np.array([terminated[t]]), [{}])  # fmt: skip
    starts = np.array([2, 3, 4, 5, 6])  # windows ending at 4 (k = 3, 2, 1) and at 7 (k = 3, 2)
    samples = buffer._get_samples(starts)
    for row, start in enumerate(starts):
        last = 4 if start <= 4 else 7
        k = last - start + 1
        c = (1 - gammas[0]) * rewards[last]
        for d in range(delay + 1):
            before_last = sum(phi_brute_force(gammas, d, s) * rewards[start + s] for s in range(k - 1))
            value = before_last + c * tail_sum(gammas, d, k - 1)
            window = float(samples.level_rewards[row, d]) + float(samples.absorbing_terms[row, d])
            assert window == pytest.approx(value, rel=1e-4, abs=1e-5), (start, d)
    np.testing.assert_array_equal(samples.absorbing_terms[:, 0].numpy(), 0.0)
    # every window here terminates: the targets are level rewards plus absorbing terms, no bootstrap
    with th.no_grad():
        targets = model._critic_targets(samples, model.ent_coef_tensor)
    th.testing.assert_close(targets, samples.level_rewards + samples.absorbing_terms, rtol=1e-6, atol=1e-6)


def test_delay_zero_and_level_zero_are_unchanged():
    for delay, gammas in ((0, [0.9]), (1, [0.9, 0.8])):
        cut = make_model(delay, gammas, True)
        absorbing = make_model(delay, gammas, True, terminal_targets="absorbing")
        absorbing.policy.load_state_dict(cut.policy.state_dict())
        obs_next = th.randn(4, 3)
        data = ReplayBufferSamples(th.randn(4, 3), th.zeros(4, 1), obs_next, th.ones(4, 1), th.randn(4, 1))
        with th.no_grad():
            targets = [model._critic_targets(data, model.ent_coef_tensor) for model in (cut, absorbing)]
        th.testing.assert_close(targets[1][:, 0], targets[0][:, 0], rtol=0, atol=0)
        if delay == 0:
            th.testing.assert_close(targets[1], targets[0], rtol=0, atol=0)


def test_under_absorbing_targets_sooner_is_better_at_every_level():
    """A reward R paid once at arrival T: under "cut" level 1 weighs it Phi_1(T), which rises until T = 99
    (gammas 0.99: its peak, tied with 98); under "absorbing" it is worth sum_{t>=T} Phi_1(t) (1 - gamma_0) R,
    which falls with T."""
    discount = DelayedDiscount([0.99, 0.99])
    phi = discount.phi(3000)  # (2, T)
    cut = phi[1]
    absorbing = (1 - 0.99) * np.cumsum(phi[:, ::-1], axis=1)[:, ::-1]
    # (t + 1) 0.99^t: equal at t = 98 and 99, the peak
    assert int(np.argmax(cut[:400])) in (98, 99) and cut[99] > 30 * cut[0]
    assert np.all(np.diff(absorbing[:, :400], axis=1) < 0)
    # and level 0 keeps SAC's geometric value of arriving at T
    np.testing.assert_allclose(absorbing[0, :400], 0.99 ** np.arange(400), rtol=1e-6)


def test_terminal_targets_are_saved(tmp_path):
    model = GSAC("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, terminal_targets="absorbing")
    model.save(tmp_path / "model.zip")
    loaded = GSAC.load(tmp_path / "model.zip")
    assert loaded.terminal_targets == "absorbing"
    th.testing.assert_close(loaded._gains, model._gains)
