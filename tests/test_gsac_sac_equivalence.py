"""GSAC with delay 0 is SB3's SAC: same losses and gradients on the same batches (to 1e-6)."""

import numpy as np
import pytest
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.logger import Logger

from sb3_delayed import GSAC

NET = {"net_arch": [32, 32]}


def record_gradients(optimizer: th.optim.Optimizer, store: list) -> None:
    """Wrap ``optimizer.step`` to keep a copy of every gradient it applies."""
    step = optimizer.step

    def recording_step(*args, **kwargs):
        store.append([p.grad.clone() for group in optimizer.param_groups for p in group["params"]])
        return step(*args, **kwargs)

    optimizer.step = recording_step


def copy_sac_into_gsac(sac: SAC, gsac: GSAC) -> None:
    gsac.actor.load_state_dict(sac.actor.state_dict())
    gsac.critic.load_continuous_critic(sac.critic)
    gsac.critic_target.load_continuous_critic(sac.critic_target)
    with th.no_grad():
        if sac.log_ent_coef is not None:
            gsac.log_ent_coef.copy_(sac.log_ent_coef)


def train_alike(models: dict, seed: int, gradient_steps: int, batch_size: int) -> dict[str, dict]:
    """One ``train`` call of each model from the same numpy and torch random state; their logged values."""
    logged = {}
    for name, model in models.items():
        np.random.seed(seed)
        th.manual_seed(seed)
        model.train(gradient_steps=gradient_steps, batch_size=batch_size)
        logged[name] = dict(model.logger.name_to_value)
    return logged


def stacked_from_sac(grads: list[th.Tensor], n_critics: int) -> list[th.Tensor]:
    """SAC critic gradients (qf0 layers, qf1 layers, ...) in GSAC's stacked (E, in, out) layout."""
    per_net = len(grads) // n_critics
    stacked = []
    for layer in range(per_net // 2):
        weights = [grads[net * per_net + 2 * layer].T for net in range(n_critics)]
        biases = [grads[net * per_net + 2 * layer + 1] for net in range(n_critics)]
        stacked += [th.stack(weights), th.stack(biases).unsqueeze(1)]
    return stacked


def make_pair(ent_coef, n_steps, critic_layout, with_terminations, use_sde=False):
    common = dict(
        learning_starts=10_000, batch_size=64, policy_kwargs=NET, seed=3, ent_coef=ent_coef, n_steps=n_steps,
        use_sde=use_sde,
    )  # fmt: skip
    sac = SAC("MlpPolicy", "Pendulum-v1", **common)
    sac.learn(500)  # fills the buffer, no update (learning_starts not reached)
    gsac = GSAC("MlpPolicy", "Pendulum-v1", delay=0, critic_layout=critic_layout, **common)
    gsac.set_logger(Logger(folder=None, output_formats=[]))
    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
        getattr(gsac.replay_buffer, name)[:] = getattr(sac.replay_buffer, name)
    if with_terminations:
        # Pendulum never terminates: plant terminations so that windows end early
        for buffer in (sac.replay_buffer, gsac.replay_buffer):
            buffer.dones[[7, 50, 51, 123, 300], 0] = 1.0
    gsac.replay_buffer.pos, gsac.replay_buffer.full = sac.replay_buffer.pos, sac.replay_buffer.full
    copy_sac_into_gsac(sac, gsac)
    return sac, gsac


@pytest.mark.parametrize(
    "ent_coef, n_steps, critic_layout, use_sde",
    [
        ("auto", 1, "separate", False),
        (0.2, 1, "shared", False),
        ("auto_0.5", 3, "separate", False),
        ("auto", 1, "separate", True),
        (0.2, 3, "shared", True),
    ],
)
def test_delay_zero_is_sac(ent_coef, n_steps, critic_layout, use_sde):
    sac, gsac = make_pair(ent_coef, n_steps, critic_layout, with_terminations=n_steps > 1, use_sde=use_sde)
    grads = {}
    for name, model in (("sac", sac), ("gsac", gsac)):
        grads[name] = {"actor": [], "critic": [], "ent": []}
        record_gradients(model.actor.optimizer, grads[name]["actor"])
        record_gradients(model.critic.optimizer, grads[name]["critic"])
        if model.ent_coef_optimizer is not None:
            record_gradients(model.ent_coef_optimizer, grads[name]["ent"])

    logged = train_alike({"sac": sac, "gsac": gsac}, seed=11, gradient_steps=3, batch_size=64)

    keys = ["train/critic_loss", "train/actor_loss", "train/ent_coef"]
    if sac.ent_coef_optimizer is not None:
        keys.append("train/ent_coef_loss")
    for key in keys:
        assert logged["gsac"][key] == pytest.approx(logged["sac"][key], rel=1e-6, abs=1e-6), key
    level_0_loss = logged["gsac"]["train/critic_loss_0"]
    assert level_0_loss == pytest.approx(logged["sac"]["train/critic_loss"], rel=1e-6)

    # gradients of every step: critic (in the stacked layout), actor, entropy coefficient
    assert len(grads["gsac"]["critic"]) == 3
    for sac_step, gsac_step in zip(grads["sac"]["critic"], grads["gsac"]["critic"], strict=True):
        for expected, actual in zip(stacked_from_sac(sac_step, 2), gsac_step, strict=True):
            th.testing.assert_close(actual, expected, rtol=1e-5, atol=1e-6)
    for part in ("actor", "ent"):
        for sac_step, gsac_step in zip(grads["sac"][part], grads["gsac"][part], strict=True):
            for expected, actual in zip(sac_step, gsac_step, strict=True):
                th.testing.assert_close(actual, expected, rtol=1e-5, atol=1e-6)

    # after three updates (Adam state included) the networks and targets still agree
    for actual, expected in zip(gsac.actor.parameters(), sac.actor.parameters(), strict=True):
        th.testing.assert_close(actual, expected, rtol=1e-5, atol=1e-6)
    reference = GSAC(
        "MlpPolicy", "Pendulum-v1", delay=0, policy_kwargs=NET, critic_layout=critic_layout, use_sde=use_sde
    )
    reference.critic_target.load_continuous_critic(sac.critic_target)
    expected_target = reference.critic_target.parameters()
    for actual, expected in zip(gsac.critic_target.parameters(), expected_target, strict=True):
        th.testing.assert_close(actual, expected, rtol=1e-5, atol=1e-6)
