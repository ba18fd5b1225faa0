"""``backup_entropy=False``: the critics' targets drop the entropy bonus,
``V_i(s') = min_j Qbar_{i,j}(s', a')``, while the actor keeps its ``alpha log pi`` term.
Hand computations against the library's targets."""

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from test_gsac_targets import gamma_power_by_hand, hand_targets, make_model

from sb3_delayed import GSAC


@pytest.mark.parametrize("value", [0, 1, "false", None])
def test_bad_backup_entropy(value):
    with pytest.raises(ValueError, match="backup_entropy"):
        GSAC("MlpPolicy", "Pendulum-v1", backup_entropy=value)


@pytest.mark.parametrize("delay, gammas", [(0, [0.95]), (1, [0.9, 0.8]), (2, [0.95, 0.7, 0.5])])
def test_targets_without_the_entropy_bonus(delay, gammas):
    model = make_model(delay, gammas, True, backup_entropy=False)
    gen = th.Generator().manual_seed(3)
    batch = 5
    obs_next = th.randn(batch, 3, generator=gen)
    rewards = th.randn(batch, 1, generator=gen)
    dones = th.tensor([[0.0], [1.0], [0.0], [0.0], [0.0]])
    data = ReplayBufferSamples(th.randn(batch, 3), th.rand(batch, 1) * 2 - 1, obs_next, dones, rewards)
    alpha = model.ent_coef_tensor
    assert float(alpha) == pytest.approx(0.3)
    th.manual_seed(6)
    with th.no_grad():
        targets = model._critic_targets(data, alpha).numpy()
    # by hand: SAC's soft targets at alpha = 0, i.e. r + (1 - done) sum_{i<=d} Gamma[i, d] min_j Qbar_{i,j}
    model.ent_coef_tensor = th.zeros_like(alpha)
    level_rewards = [[float(r)] * (delay + 1) for r in rewards]
    one_step = [gamma_power_by_hand(gammas, 1)] * batch
    expected = hand_targets(model, obs_next, level_rewards, one_step, dones[:, 0].tolist(), 6)
    np.testing.assert_allclose(targets, expected, rtol=1e-5, atol=1e-5)
    # and they differ from the soft targets by the bonus's backup, sum_{i<=d} Gamma[i, d] (-alpha log pi)
    model.ent_coef_tensor = alpha
    soft = hand_targets(model, obs_next, level_rewards, one_step, dones[:, 0].tolist(), 6)
    th.manual_seed(6)
    with th.no_grad():
        _, next_log_prob = model.actor.action_log_prob(obs_next)
    column_sums = np.asarray(one_step[0]).sum(axis=0)  # sum_{i<=d} Gamma[i, d]
    bonus = -0.3 * next_log_prob.numpy()[:, None] * column_sums[None, :] * (1 - dones.numpy())
    np.testing.assert_allclose(soft - targets, bonus, rtol=1e-4, atol=1e-5)


def test_the_actor_keeps_its_entropy_term():
    """Trained alike from the same seed: the critics differ (their targets do); the actor's loss is
    ``E[alpha log pi - sum_d w_d min_j Q_d / M]`` in both."""
    models = {
        flag: make_model(1, [0.9, 0.8], True, backup_entropy=flag, learning_starts=0)
        for flag in (True, False)
    }
    for model in models.values():
        model.learn(40)  # fills the buffer (same seed, same transitions), then updates
    losses = {}
    for flag, model in models.items():
        observations = th.as_tensor(model.replay_buffer.observations[:8, 0])
        th.manual_seed(0)
        with th.no_grad():
            actions, log_prob = model._actor_sample(observations, None)
            losses[flag] = float(model._actor_loss(observations, actions, log_prob, model.ent_coef_tensor))
            # the actor's loss by hand: E[alpha log pi - sum_d w_d min_j Q_d / M]
            values = model.level_values(observations, actions)
        by_hand = 0.3 * log_prob[:, 0] - (model._delay_weights @ values) * model._actor_value_scale
        assert losses[flag] == pytest.approx(float(by_hand.mean()), rel=1e-5, abs=1e-6)
    critic_true, critic_false = (list(models[flag].critic.parameters())[0] for flag in (True, False))
    assert not th.allclose(critic_true, critic_false)
