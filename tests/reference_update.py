"""The straightforward GSAC update, the oracle of the library's ``GSAC.train`` in the tests.

SB3 SAC's ``train`` with D+1 levels, written plainly: ``ReplayBuffer.sample``, the actor's distribution
objects (``actor.action_log_prob``), the temperature's loss through autograd, ``polyak_update``, and
every logged value read with ``.item()`` at each step. It draws the same batches and noise as
``GSAC.train`` from the same random state, so both give the same losses and updated weights.
"""

from __future__ import annotations

import math

import numpy as np
import torch as th
from stable_baselines3.common.utils import polyak_update

from sb3_delayed import GSAC
from sb3_delayed.gsac.critics import VectorizedCritic
from sb3_delayed.gsac.precision import denormals_flushed, matmul_precision


def _finite(what: str, value: float) -> None:
    if not math.isfinite(value):
        raise FloatingPointError(f"GSAC: {what} is {value}")


def _actor_weights(model: GSAC, observations) -> th.Tensor:
    """The actor's weights per sample ``(B, D+1)``: ``w``, or under ``criterion_origin="episode"`` the
    weights of ``discount.shifted(n)`` rescaled to ``sum_d |c_d| m_d = mass``, n read from each
    observation."""
    if not model._time_indexed:
        return model._delay_weights[None]
    feature = observations["elapsed_step"][:, 0] if isinstance(observations, dict) else observations[:, -1]
    masses, mass = model.discount.level_masses(), model.discount.mass()
    rows = []
    for n in (feature / model._step_scale).round().long().tolist():
        weights = model.discount.shifted(n).weights
        rows.append(weights * mass / (np.abs(weights) @ masses))
    return th.as_tensor(np.array(rows), dtype=th.float32)


def reference_train(model: GSAC, gradient_steps: int, batch_size: int = 64) -> None:
    """One call of ``model.train(gradient_steps, batch_size)``, the straightforward way."""
    with denormals_flushed(model.flush_denormals), matmul_precision(model.matmul_precision, model.device):
        _reference_steps(model, gradient_steps, batch_size)


def _reference_steps(model: GSAC, gradient_steps: int, batch_size: int) -> None:
    model.policy.set_training_mode(True)
    optimizers = [model.actor.optimizer, model.critic.optimizer]
    if model.ent_coef_optimizer is not None:
        optimizers += [model.ent_coef_optimizer]
    model._update_learning_rate(optimizers)

    n_levels = model.delay + 1
    scales = model._level_scales
    ent_coef_losses, ent_coefs, actor_losses = [], [], []
    level_losses_log, level_q_log = [], []

    for gradient_step in range(gradient_steps):
        update_index = model._n_updates + gradient_step
        replay_data = model.replay_buffer.sample(batch_size, env=model._vec_normalize_env)
        if model.use_sde:
            model.actor.reset_noise()

        # action by the current actor for the sampled state
        actions_pi, log_prob = model.actor.action_log_prob(replay_data.observations)
        log_prob = log_prob.reshape(-1, 1)

        # entropy coefficient, learnt or fixed, exactly as in SAC
        ent_coef_loss = None
        if model.ent_coef_optimizer is not None and model.log_ent_coef is not None:
            ent_coef = th.exp(model.log_ent_coef.detach())
            ent_coef_loss = -(model.log_ent_coef * (log_prob + model.target_entropy).detach()).mean()
            ent_coef_losses.append(ent_coef_loss.item())
        else:
            ent_coef = model.ent_coef_tensor
        ent_coefs.append(ent_coef.item())
        if ent_coef_loss is not None:
            model.ent_coef_optimizer.zero_grad()
            ent_coef_loss.backward()
            model.ent_coef_optimizer.step()

        with th.no_grad():
            target_q_values = model._critic_targets(replay_data, ent_coef)  # samples a' ~ pi(.|s') itself
            target_q_scaled = (target_q_values * scales).T.unsqueeze(1)  # (D+1, 1, B)

        current_q_values = model.critic(replay_data.observations, replay_data.actions)
        level_losses = 0.5 * (current_q_values - target_q_scaled).pow(2).mean(dim=2).sum(dim=1)
        level_loss_values = level_losses.tolist()
        for level, value in enumerate(level_loss_values):
            _finite(f"the critic loss of level {level}", value)
        level_losses_log.append(level_loss_values)
        level_q_log.append(current_q_values.detach().mean(dim=(1, 2)) / scales)

        active = model._active_levels(update_index)
        frozen_levels = [level for level in range(n_levels) if not active[level]]
        critic_loss = sum(level_losses[level] for level in range(n_levels) if active[level])

        saved = model.critic.snapshot_levels(frozen_levels, model.critic.optimizer)
        model.critic.optimizer.zero_grad()
        critic_loss.backward()
        model.critic.optimizer.step()
        VectorizedCritic.restore(saved)

        # actor loss = E[alpha * log pi(a|s) - scale * sum_d w_d min_j Q_{d,j}(s, a)]
        all_levels = model.critic(replay_data.observations, actions_pi)
        min_qf_pi = all_levels.min(dim=1).values / scales[:, None]
        weighted_q_pi = (_actor_weights(model, replay_data.observations) * min_qf_pi.T).sum(dim=1)
        weighted_q_pi = weighted_q_pi * model._actor_value_scale
        actor_loss = (ent_coef * log_prob - weighted_q_pi.reshape(-1, 1)).mean()
        _finite("the actor loss", actor_loss.item())
        actor_losses.append(actor_loss.item())
        model.actor.optimizer.zero_grad()
        actor_loss.backward()
        model.actor.optimizer.step()

        if gradient_step % model.target_update_interval == 0:
            saved = model.critic_target.snapshot_levels(frozen_levels, None)
            polyak_update(model.critic.parameters(), model.critic_target.parameters(), model.tau)
            VectorizedCritic.restore(saved)
            polyak_update(model.batch_norm_stats, model.batch_norm_stats_target, 1.0)

    model._n_updates += gradient_steps
    mean_level_losses = np.mean(level_losses_log, axis=0)
    mean_level_q = th.stack(level_q_log).mean(dim=0).tolist()
    model.logger.record("train/n_updates", model._n_updates, exclude="tensorboard")
    model.logger.record("train/ent_coef", np.mean(ent_coefs))
    model.logger.record("train/actor_loss", np.mean(actor_losses))
    model.logger.record("train/critic_loss", float(np.sum(mean_level_losses)))
    for level in range(n_levels):
        model.logger.record(f"train/critic_loss_{level}", float(mean_level_losses[level]))
        model.logger.record(f"train/q_{level}", mean_level_q[level])
    if ent_coef_losses:
        model.logger.record("train/ent_coef_loss", np.mean(ent_coef_losses))
