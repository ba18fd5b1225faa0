"""Vectorised multi-level critic for GSAC: (delay+1) x n_critics Q-networks in one module.

Every layer holds the weights of all ensemble members stacked, shape ``(E, in, out)``, and runs as
one batched matrix product, so adding levels adds arithmetic, not Python-level loops or kernel
launches. The output always has shape ``(n_levels, n_critics, batch)``.
"""

from __future__ import annotations

import math

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import BaseModel, ContinuousCritic
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

CRITIC_LAYOUTS = ("separate", "shared")


class StackedLinear(nn.Module):
    """``E`` independent linear layers ``x_e @ W_e + b_e`` computed by one batched matmul.

    Initialised member by member like ``nn.Linear`` (uniform in ``+-1/sqrt(in_features)``).

    :param n_members: number of stacked layers ``E``
    :param in_features: input size of each layer
    :param out_features: output size of each layer
    """

    def __init__(self, n_members: int, in_features: int, out_features: int):
        super().__init__()
        self.n_members = n_members
        self.in_features = in_features
        self.out_features = out_features
        self.weight = nn.Parameter(th.empty(n_members, in_features, out_features))
        self.bias = nn.Parameter(th.empty(n_members, 1, out_features))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        bound = 1.0 / math.sqrt(self.in_features) if self.in_features > 0 else 0.0
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(
        self, inputs: th.Tensor, weight: th.Tensor | None = None, bias: th.Tensor | None = None
    ) -> th.Tensor:
        """
        :param inputs: ``(B, in)`` (the same input for every member) or ``(E, B, in)``
        :param weight: optional replacement weight (e.g. a detached or sliced view), ``(E', in, out)``
        :param bias: optional replacement bias, ``(E', 1, out)``
        :return: ``(E', B, out)``
        """
        weight = self.weight if weight is None else weight
        bias = self.bias if bias is None else bias
        if inputs.dim() == 2:
            # shared input, broadcast to every member without a copy: the output is contiguous
            # (E, B, out), so the next layers and their backward need no layout copies either
            inputs = inputs.expand(weight.shape[0], *inputs.shape)
        # y_e = b_e + x_e @ W_e for every member e at once
        return th.baddbmm(bias, inputs, weight)

    def extra_repr(self) -> str:
        return f"n_members={self.n_members}, in_features={self.in_features}, out_features={self.out_features}"


class VectorizedCritic(BaseModel):
    """
    Multi-level twin critic of GSAC: ``Q_{d,j}(s, a)`` for levels ``d = 0..D`` and heads ``j``.

    Features extraction is handled as in SB3's ``ContinuousCritic`` (the extractor may be shared
    with the actor, in which case it is not trained by the critic loss).

    :param observation_space: Observation space
    :param action_space: Action space
    :param net_arch: Hidden layer sizes of each Q-network
    :param features_extractor: Network to extract features
    :param features_dim: Number of features
    :param activation_fn: Activation function
    :param normalize_images: Whether to normalize images or not, dividing by 255.0
    :param n_critics: Number of twin heads per level (clipped double-Q takes their minimum)
    :param n_levels: Number of delay levels ``D + 1``
    :param critic_layout: ``"separate"``: one network per (level, head), ``E = n_levels * n_critics``;
        ``"shared"``: one trunk per head with ``n_levels`` outputs, ``E = n_critics``.
    :param share_features_extractor: Whether the features extractor is shared with the actor
    """

    features_extractor: BaseFeaturesExtractor

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: BaseFeaturesExtractor,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        n_critics: int = 2,
        n_levels: int = 2,
        critic_layout: str = "separate",
        share_features_extractor: bool = True,
    ):
        super().__init__(
            observation_space,
            action_space,
            features_extractor=features_extractor,
            normalize_images=normalize_images,
        )
        if critic_layout not in CRITIC_LAYOUTS:
            raise ValueError(f"critic_layout must be one of {CRITIC_LAYOUTS}, got {critic_layout!r}")
        if n_levels < 1:
            raise ValueError(f"n_levels must be >= 1, got {n_levels}")
        if n_critics < 1:
            raise ValueError(f"n_critics must be >= 1, got {n_critics}")
        action_dim = get_action_dim(self.action_space)
        self.share_features_extractor = share_features_extractor
        self.n_critics = n_critics
        self.n_levels = n_levels
        self.critic_layout = critic_layout
        if critic_layout == "separate":
            self.n_members, self.out_per_member = n_levels * n_critics, 1
        else:
            self.n_members, self.out_per_member = n_critics, n_levels
        sizes = [features_dim + action_dim, *net_arch, self.out_per_member]
        self.layers = nn.ModuleList(
            StackedLinear(self.n_members, n_in, n_out)
            for n_in, n_out in zip(sizes[:-1], sizes[1:], strict=True)
        )
        self.activation = activation_fn()
        if isinstance(self.activation, nn.ReLU):
            # the layer outputs are fresh tensors that no backward needs: rectify them in place
            self.activation.inplace = True

    def _q_input(self, obs: th.Tensor, actions: th.Tensor) -> th.Tensor:
        # Learn the features extractor using the policy loss only
        # when the features_extractor is shared with the actor
        with th.set_grad_enabled(not self.share_features_extractor):
            features = self.extract_features(obs, self.features_extractor)
        return th.cat([features, actions], dim=1)

    def member_indices(self, levels: list[int]) -> list[int]:
        """Stacked member indices of the networks that compute ``levels`` (separate layout)."""
        return [level * self.n_critics + head for level in levels for head in range(self.n_critics)]

    def forward(
        self,
        obs: th.Tensor,
        actions: th.Tensor,
        levels: list[int] | None = None,
        detach_weights: bool = False,
    ) -> th.Tensor:
        """
        :param obs: observations
        :param actions: actions, ``(B, action_dim)``
        :param levels: compute only these levels (all when None); with the separate layout the
            other levels' networks are skipped entirely.
        :param detach_weights: do not back-propagate into the critic weights (used by the actor
            loss, which only needs gradients with respect to the actions)
        :return: ``Q[d, j, b]`` of shape ``(len(levels), n_critics, B)``
        """
        hidden = self._q_input(obs, actions)
        members: slice | th.Tensor | None = None
        if levels is not None and self.critic_layout == "separate" and len(levels) < self.n_levels:
            indices = self.member_indices(levels)
            if indices == list(range(indices[0], indices[0] + len(indices))):
                members = slice(indices[0], indices[0] + len(indices))  # consecutive levels: a view, no copy
            else:
                members = th.as_tensor(indices, device=hidden.device)
        last = len(self.layers) - 1
        for layer_index, layer in enumerate(self.layers):
            weight, bias = layer.weight, layer.bias
            if detach_weights:
                weight, bias = weight.detach(), bias.detach()
            if isinstance(members, slice):
                weight, bias = weight[members], bias[members]
            elif members is not None:
                weight, bias = weight.index_select(0, members), bias.index_select(0, members)
            hidden = layer(hidden, weight, bias)
            if layer_index < last:
                hidden = self.activation(hidden)
        # hidden: (E', B, out_per_member)
        batch_size = hidden.shape[1]
        if self.critic_layout == "separate":
            q_values = hidden.view(-1, self.n_critics, batch_size)
        else:
            q_values = hidden.permute(2, 0, 1)
            if levels is not None and len(levels) < self.n_levels:
                q_values = q_values[levels]
        return q_values

    def level_slices(self, level: int) -> list[tuple[nn.Parameter, tuple]]:
        """The parameter entries that belong to ``level`` alone, as ``(parameter, index)`` pairs.

        Separate layout: the level's stacked members in every layer. Shared layout: the level's
        output column of the last layer (the trunk is shared by all levels).
        """
        if self.critic_layout == "separate":
            members = slice(level * self.n_critics, (level + 1) * self.n_critics)
            return [(param, (members,)) for layer in self.layers for param in (layer.weight, layer.bias)]
        last, column = self.layers[-1], (Ellipsis, slice(level, level + 1))
        return [(last.weight, column), (last.bias, column)]

    def snapshot_levels(
        self, levels: list[int], optimizer: th.optim.Optimizer | None = None
    ) -> list[tuple[th.Tensor, tuple, th.Tensor]]:
        """Copies of the entries of ``levels`` (parameters and, with ``optimizer``, their per-entry optimizer
        state such as Adam's moments) for ``restore``: how a level is kept out of an update."""
        saved = []
        for level in levels:
            for param, index in self.level_slices(level):
                tensors = [param.data]
                if optimizer is not None:
                    state = optimizer.state.get(param, {})
                    tensors += [m for m in state.values() if th.is_tensor(m) and m.shape == param.shape]
                saved += [(tensor, index, tensor[index].clone()) for tensor in tensors]
        return saved

    @staticmethod
    def restore(saved: list[tuple[th.Tensor, tuple, th.Tensor]]) -> None:
        """Write back what ``snapshot_levels`` copied."""
        for tensor, index, value in saved:
            tensor[index] = value

    @th.no_grad()
    def load_continuous_critic(self, critic: ContinuousCritic, level: int = 0) -> None:
        """Copy the twin Q-networks of an SB3 ``ContinuousCritic`` (e.g. a trained SAC's) into ``level``.

        Only for the separate layout, or the shared layout with a single level; the features
        extractor is copied as well.

        :param critic: SB3 critic with ``n_critics`` MLPs of this critic's architecture
        :param level: the level whose networks receive the weights
        """
        if self.critic_layout == "shared" and self.n_levels > 1:
            raise ValueError("load_continuous_critic needs critic_layout='separate' (or a single level)")
        if critic.n_critics != self.n_critics:
            raise ValueError(f"critic has {critic.n_critics} Q-networks, this one {self.n_critics} per level")
        self.features_extractor.load_state_dict(critic.features_extractor.state_dict())
        for head, q_net in enumerate(critic.q_networks):
            linears = [module for module in q_net if isinstance(module, nn.Linear)]
            if len(linears) != len(self.layers):
                raise ValueError(f"critic has {len(linears)} linear layers, this critic {len(self.layers)}")
            member = self.member_indices([level])[head] if self.critic_layout == "separate" else head
            for layer, linear in zip(self.layers, linears, strict=True):
                # nn.Linear computes x @ weight.T + bias
                layer.weight[member].copy_(linear.weight.T)
                layer.bias[member, 0].copy_(linear.bias)
