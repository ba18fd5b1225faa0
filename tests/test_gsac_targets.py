"""GSAC's per-level targets against a hand computation, and the target networks of every level."""

import itertools

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.type_aliases import ReplayBufferSamples

from sb3_delayed import GSAC

NET = {"net_arch": [16]}


def phi_brute_force(gammas, level, t):
    """Phi_level(t) by enumerating every (a_0..a_level) with a_0 + .. + a_level = t."""
    total = 0.0
    for exponents in itertools.product(range(t + 1), repeat=level + 1):
        if sum(exponents) == t:
            total += float(np.prod([g**a for g, a in zip(gammas, exponents, strict=False)]))
    return total


def gamma_power_by_hand(gammas, k):
    """Gamma^k by repeated products of Gamma[i, j] = gamma_i (j >= i), with Python lists."""
    size = len(gammas)
    gamma = [[gammas[i] if j >= i else 0.0 for j in range(size)] for i in range(size)]
    power = [[float(i == j) for j in range(size)] for i in range(size)]
    for _ in range(k):
        power = [
            [sum(power[i][m] * gamma[m][j] for m in range(size)) for j in range(size)] for i in range(size)
        ]
    return power


def q_by_hand(critic, obs, actions):
    """Q[d][j] (B,) member by member, with the layout written out explicitly."""
    inputs = th.cat([obs, actions], dim=1)
    n_levels, n_critics = critic.n_levels, critic.n_critics

    def member_output(member):
        hidden = inputs
        for index, layer in enumerate(critic.layers):
            hidden = hidden @ layer.weight[member] + layer.bias[member, 0]
            if index < len(critic.layers) - 1:
                hidden = th.relu(hidden)
        return hidden

    if critic.critic_layout == "separate":
        return [[member_output(d * n_critics + j)[:, 0] for j in range(n_critics)] for d in range(n_levels)]
    return [[member_output(j)[:, d] for j in range(n_critics)] for d in range(n_levels)]


def hand_targets(model, obs_next, rewards_per_level, bootstrap, dones, seed):
    """target_d = R_d + (1 - done) * sum_{i<=d} W[i][d] * (min_j Qbar_{i,j} / c_i - alpha log pi)."""
    gammas = model.gammas
    scales = [
        float(np.prod([1.0 - g for g in gammas[1 : i + 1]])) if model.normalize_levels else 1.0
        for i in range(len(gammas))
    ]
    alpha = float(model.ent_coef_tensor)
    th.manual_seed(seed)
    with th.no_grad():
        next_actions, next_log_prob = model.actor.action_log_prob(obs_next)
        q_target = q_by_hand(model.critic_target, obs_next, next_actions)
    batch = obs_next.shape[0]
    targets = np.zeros((batch, len(gammas)))
    for b in range(batch):
        values = [
            min(float(q[b]) for q in q_target[i]) / scales[i] - alpha * float(next_log_prob[b])
            for i in range(len(gammas))
        ]
        for d in range(len(gammas)):
            tail = sum(bootstrap[b][i][d] * values[i] for i in range(d + 1))
            targets[b, d] = rewards_per_level[b][d] + (1.0 - dones[b]) * tail
    return targets


def make_model(delay, gammas, normalize, layout="separate", n_steps=1, **kwargs):
    model = GSAC(
        "MlpPolicy",
        "Pendulum-v1",
        delay=delay,
        gammas=gammas,
        normalize_levels=normalize,
        critic_layout=layout,
        ent_coef=0.3,
        n_steps=n_steps,
        policy_kwargs=NET,
        seed=0,
        **kwargs,
    )
    # targets differ from the online critic, so that a test would see a mix-up of the two
    with th.no_grad():
        for param in model.critic_target.parameters():
            param.add_(0.2 * th.randn_like(param))
    return model


@pytest.mark.parametrize("normalize", [False, True])
@pytest.mark.parametrize(
    "delay, gammas, layout",
    [(1, [0.9, 0.8], "separate"), (2, [0.95, 0.7, 0.5], "separate"), (2, [0.9, 0.8, 0.6], "shared")],
)
def test_one_step_targets(delay, gammas, layout, normalize):
    model = make_model(delay, gammas, normalize, layout)
    gen = th.Generator().manual_seed(1)
    batch = 6
    obs_next = th.randn(batch, 3, generator=gen)
    rewards = th.randn(batch, 1, generator=gen)
    dones = th.tensor([[0.0], [1.0], [0.0], [0.0], [1.0], [0.0]])
    data = ReplayBufferSamples(th.randn(batch, 3), th.rand(batch, 1) * 2 - 1, obs_next, dones, rewards)
    th.manual_seed(5)
    with th.no_grad():
        targets = model._critic_targets(data, model.ent_coef_tensor).numpy()
    one_step = gamma_power_by_hand(gammas, 1)
    level_rewards = [[float(r)] * (delay + 1) for r in rewards]
    expected = hand_targets(model, obs_next, level_rewards, [one_step] * batch, dones[:, 0].tolist(), 5)
    np.testing.assert_allclose(targets, expected, rtol=1e-5, atol=1e-5)
    # terminated transitions: the target is the reward, at every level
    np.testing.assert_allclose(targets[1], [float(rewards[1])] * (delay + 1), rtol=1e-6)


@pytest.mark.parametrize("normalize", [False, True])
@pytest.mark.parametrize("delay, gammas", [(1, [0.9, 0.8]), (2, [0.95, 0.7, 0.5])])
def test_three_step_targets_with_termination(delay, gammas, normalize):
    model = make_model(delay, gammas, normalize, n_steps=3, learning_starts=0)
    buffer = model.replay_buffer
    rng = np.random.default_rng(0)
    n_transitions = 12
    rewards = rng.normal(size=n_transitions)
    terminated = np.zeros(n_transitions, dtype=bool)
    terminated[[4, 9]] = True
    truncated = np.zeros(n_transitions, dtype=bool)
    truncated[6] = True
    observations = rng.normal(size=(n_transitions + 1, 3)).astype(np.float32)
    for t in range(n_transitions):
        infos = [{"TimeLimit.truncated": bool(truncated[t])}]
        buffer.add(
            observations[t][None],
            observations[t + 1][None],
            rng.uniform(-1, 1, (1, 1)),
            np.array([rewards[t]]),
            np.array([terminated[t] or truncated[t]]),
            infos,
        )
    starts = np.arange(n_transitions)
    samples = buffer._get_samples(starts)
    th.manual_seed(9)
    with th.no_grad():
        targets = model._critic_targets(samples, model.ent_coef_tensor).numpy()

    level_rewards, bootstrap, dones, last_steps = [], [], [], []
    for start in starts:
        t = start
        while t < start + 2 and not (terminated[t] or truncated[t]) and t < n_transitions - 1:
            t += 1
        k = t - start + 1
        level_rewards.append(
            [
                sum(phi_brute_force(gammas, d, s) * rewards[start + s] for s in range(k))
                for d in range(delay + 1)
            ]
        )
        bootstrap.append(gamma_power_by_hand(gammas, k))
        dones.append(float(terminated[t]))
        last_steps.append(t)
    np.testing.assert_allclose(samples.level_rewards.numpy(), level_rewards, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(samples.bootstrap_weights.numpy(), bootstrap, rtol=1e-5, atol=1e-7)
    # window from 3 ends at the termination at 4; from 5 at the truncation at 6 (bootstrapped)
    assert last_steps[3] == 4 and dones[3] == 1.0 and last_steps[5] == 6 and dones[5] == 0.0
    obs_next = th.as_tensor(observations[np.array(last_steps) + 1])
    np.testing.assert_allclose(samples.next_observations.numpy(), obs_next.numpy())
    expected = hand_targets(model, obs_next, level_rewards, bootstrap, dones, 9)
    np.testing.assert_allclose(targets, expected, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("layout", ["separate", "shared"])
def test_every_level_target_moves(layout):
    """Each level's Polyak target follows its own online critic."""
    model = make_model(2, [0.9, 0.8, 0.7], True, layout, learning_starts=0, batch_size=8, tau=0.1)
    model.learn(20)  # fills the buffer and trains
    before = [p.detach().clone() for p in model.critic_target.parameters()]
    model.train(1, 8)
    after_online = list(model.critic.parameters())
    targets = list(model.critic_target.parameters())
    for old, new, online in zip(before, targets, after_online, strict=True):
        np.testing.assert_allclose(new.detach(), 0.9 * old + 0.1 * online.detach(), rtol=1e-5, atol=1e-6)
    for level in range(3):
        for param, index in model.critic_target.level_slices(level):
            position = [p is param for p in targets].index(True)
            assert not th.equal(param[index], before[position][index]), f"level {level}'s target did not move"


def test_delayed_update_ratio():
    """Level d is updated (critic and target) only on updates that are multiples of ratio**d."""
    model = make_model(2, [0.9, 0.8, 0.7], True, learning_starts=0, batch_size=8, delayed_update_ratio=2)
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(16)
    for update_index in range(1, 6):
        model._n_updates = update_index
        snapshots = {
            name: [[p[i].detach().clone() for p, i in critic.level_slices(level)] for level in range(3)]
            for name, critic in (("online", model.critic), ("target", model.critic_target))
        }
        model.train(1, 8)
        for name, critic in (("online", model.critic), ("target", model.critic_target)):
            for level in range(3):
                due = update_index % (2**level) == 0
                changed = any(
                    not th.equal(p[i], old)
                    for (p, i), old in zip(critic.level_slices(level), snapshots[name][level], strict=True)
                )
                assert changed == due, (name, update_index, level)


def _actor_loss_after_one_update(entropy_scale: str, delay: int, **kwargs) -> float:
    model = GSAC(
        "MlpPolicy",
        "Pendulum-v1",
        delay=delay,
        entropy_scale=entropy_scale,
        ent_coef=0.0,
        learning_starts=10_000,
        batch_size=32,
        policy_kwargs={"net_arch": [16]},
        seed=5,
        **kwargs,
    )
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(200)  # fills the buffer only
    th.manual_seed(0)
    model.replay_buffer.sample = _fixed_sampler(model.replay_buffer.sample)
    model.train(gradient_steps=1, batch_size=32)
    return model.logger.name_to_value["train/actor_loss"]


def _fixed_sampler(sample):
    def fixed(batch_size, env=None):
        np.random.seed(0)
        return sample(batch_size, env=env)

    return fixed


def test_mass_entropy_scale_divides_the_actor_values_by_the_criterion_mass():
    # M = sum_d w_d prod_{1<=i<=d} 1/(1-gamma_i) = 0.5 * 1 + 1.0 * 1/(1-0.8) = 5.5
    kwargs = dict(gammas=[0.9, 0.8], delay_weights=[0.5, 1.0])
    step = _actor_loss_after_one_update("step", 1, **kwargs)
    mass = _actor_loss_after_one_update("mass", 1, **kwargs)
    # with alpha = 0 the actor loss is -E[sum_d w_d min_j Q_dj] / M, the critics being the same
    assert mass == pytest.approx(step / 5.5, rel=1e-5)
    assert step != pytest.approx(mass, rel=1e-3)


def test_mass_entropy_scale_is_sac_at_delay_zero():
    assert _actor_loss_after_one_update("mass", 0) == pytest.approx(_actor_loss_after_one_update("step", 0))
