"""GSAC policies: SB3's SAC policies with the vectorised multi-level critic swapped in."""

from __future__ import annotations

from typing import Any

import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution
from stable_baselines3.common.torch_layers import (
    BaseFeaturesExtractor,
    CombinedExtractor,
    FlattenExtractor,
    NatureCNN,
)
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from stable_baselines3.sac.policies import SACPolicy
from torch import nn

from sb3_delayed.gsac.critics import VectorizedCritic


class GSACPolicy(SACPolicy):
    """
    Policy class (actor and multi-level critic) for GSAC.

    Same arguments as SB3's ``SACPolicy`` plus the ones below. Adam (the default ``optimizer_class``)
    runs fused (``optimizer_kwargs={"fused": True}``) unless ``optimizer_kwargs`` are given.

    :param n_levels: Number of critic levels ``D + 1`` (set by GSAC from its ``delay``)
    :param critic_layout: ``"separate"`` (one network per level and head, as in the paper) or
        ``"shared"`` (one trunk per head with one output per level)
    """

    critic: VectorizedCritic
    critic_target: VectorizedCritic

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.ReLU,
        use_sde: bool = False,
        log_std_init: float = -3,
        use_expln: bool = False,
        clip_mean: float = 2.0,
        features_extractor_class: type[BaseFeaturesExtractor] = FlattenExtractor,
        features_extractor_kwargs: dict[str, Any] | None = None,
        normalize_images: bool = True,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        n_critics: int = 2,
        share_features_extractor: bool = False,
        n_levels: int = 2,
        critic_layout: str = "separate",
    ):
        if optimizer_kwargs is None and optimizer_class in (th.optim.Adam, th.optim.AdamW):
            # the same Adam update, as one fused kernel per step over the stacked level weights
            optimizer_kwargs = {"fused": True}
        # set before SACPolicy.__init__, which builds the critic through make_critic
        self.n_levels = n_levels
        self.critic_layout = critic_layout
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch,
            activation_fn,
            use_sde,
            log_std_init,
            use_expln,
            clip_mean,
            features_extractor_class,
            features_extractor_kwargs,
            normalize_images,
            optimizer_class,
            optimizer_kwargs,
            n_critics,
            share_features_extractor,
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(
            n_levels=self.n_levels,
            critic_layout=self.critic_layout,
            share_features_extractor=self.share_features_extractor,
        )
        return data

    def set_training_mode(self, mode: bool) -> None:
        """SAC's ``set_training_mode``, skipped when the actor and critic are already in that mode (it walks
        every submodule, and SB3 calls it at every environment step and every ``train``)."""
        if self.training == mode and self.actor.training == mode and self.critic.training == mode:
            return
        super().set_training_mode(mode)

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        """The actor's action (as ``Actor.forward``: the same arithmetic and random draw), without SB3's
        distribution objects; gSDE keeps SAC's path."""
        if self.actor.use_sde or not isinstance(self.actor.action_dist, SquashedDiagGaussianDistribution):
            return super()._predict(observation, deterministic)
        mean_actions, log_std, _ = self.actor.get_action_dist_params(observation)
        if deterministic:
            return th.tanh(mean_actions)
        return th.tanh(mean_actions + th.empty_like(mean_actions).normal_() * log_std.exp())

    def make_critic(self, features_extractor: BaseFeaturesExtractor | None = None) -> VectorizedCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        critic_kwargs.update(n_levels=self.n_levels, critic_layout=self.critic_layout)
        return VectorizedCritic(**critic_kwargs).to(self.device)


MlpPolicy = GSACPolicy


class CnnPolicy(GSACPolicy):
    """GSAC policy for image observations (``NatureCNN`` features by default); see ``GSACPolicy``."""

    def __init__(
        self, *args: Any, features_extractor_class: type[BaseFeaturesExtractor] = NatureCNN, **kwargs: Any
    ):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)


class MultiInputPolicy(GSACPolicy):
    """GSAC policy for dict observations (``CombinedExtractor``, e.g. with HER); see ``GSACPolicy``."""

    def __init__(
        self,
        *args: Any,
        features_extractor_class: type[BaseFeaturesExtractor] = CombinedExtractor,
        **kwargs: Any,
    ):
        super().__init__(*args, features_extractor_class=features_extractor_class, **kwargs)
