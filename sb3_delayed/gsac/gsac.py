"""GSAC: Soft Actor-Critic for delayed geometric discounts (Algorithm 1 of the paper)."""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import NStepReplayBuffer, ReplayBuffer
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import polyak_update

from sb3_delayed.discount import DelayedDiscount, check_gammas, check_weights
from sb3_delayed.gsac.buffers import DelayedNStepReplayBuffer
from sb3_delayed.gsac.critics import CRITIC_LAYOUTS, VectorizedCritic
from sb3_delayed.gsac.fast import (
    ForeachPolyak,
    TensorReplaySampler,
    check_matmul_precision,
    denormals_flushed,
    matmul_precision,
    squashed_gaussian,
)
from sb3_delayed.gsac.policies import CnnPolicy, GSACPolicy, MlpPolicy, MultiInputPolicy

SelfGSAC = TypeVar("SelfGSAC", bound="GSAC")

_DEFAULT_GAMMA = 0.99


def _check_int(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)


def _check_gammas(gammas: Sequence[float] | None, gamma: float, delay: int) -> list[float]:
    if gammas is None:
        return check_gammas([gamma], name="gamma").tolist() * (delay + 1)
    values = check_gammas(gammas, n_levels=delay + 1)
    if gamma != _DEFAULT_GAMMA and gamma != values[0]:
        raise ValueError(f"gamma ({gamma}) must be left at its default or equal gammas[0] ({values[0]})")
    return values.tolist()


#: In GSAC's default criterion ``Phi_0 + w_D Phi_D`` the last level carries this many times level 0's
#: discount mass: the current step keeps a weight of order ``1 / (1 + ratio)`` of SAC's (measured on the
#: five MuJoCo tasks, where the paper's one-hot ``Phi_D`` lets the action's own cost go unseen).
DEFAULT_LAST_LEVEL_MASS_RATIO = 10.0


def default_delay_weights(gammas: Sequence[float]) -> list[float]:
    """
    GSAC's default ``delay_weights`` for discounts ``gamma_0 .. gamma_D``: ``w_0 = 1``,
    ``w_D = r * prod_{1<=i<=D} (1 - gamma_i)`` with ``r = DEFAULT_LAST_LEVEL_MASS_RATIO = 10`` (level D's
    mass ``sum_t w_D Phi_D(t)`` is ten times level 0's), zeros between; ``[1.0]`` for ``D = 0`` (SAC).
    For ``D = 1`` and gammas 0.99: ``[1, 0.1]``, the criterion ``Phi_0 + 0.1 Phi_1``.
    The paper's criterion ``L_D`` is the one-hot ``[0, .., 0, 1]``.

    :param gammas: The D+1 discounts, each in (0, 1)
    :return: D+1 weights
    """
    masses = DelayedDiscount(check_gammas(gammas)).level_masses()
    weights = [0.0] * len(masses)
    weights[0] = 1.0
    if len(masses) > 1:
        # w_D m_D = ratio * m_0 with the level masses m_d; 12 digits so that gammas 0.99 give exactly 0.1
        weights[-1] = float(f"{DEFAULT_LAST_LEVEL_MASS_RATIO * masses[0] / masses[-1]:.12g}")
    return weights


def _check_delay_weights(delay_weights: Sequence[float] | None, gammas: Sequence[float]) -> list[float]:
    """Validated weights for the (already validated) ``gammas``; None gives ``default_delay_weights``."""
    if delay_weights is None:
        return default_delay_weights(gammas)
    values = check_weights(delay_weights, len(gammas), name="delay_weights")
    if not np.any(values != 0.0):
        raise ValueError("delay_weights must not be all zero (the actor would have no objective)")
    return values.tolist()


class UnsupportedSpaceError(ValueError, AssertionError):
    """An action space GSAC cannot use. Both a ``ValueError`` (with a clear message) and the
    ``AssertionError`` that SB3's ``SAC`` raises, so callers written for either catch it."""


#: Weight of the actor's entropy term: per step of reward (the paper) or per unit of criterion mass.
ENTROPY_SCALES = ("step", "mass")


class GSAC(SAC):
    """
    Generalised Soft Actor-Critic (GSAC) for the delayed geometric discount
    ``Phi_D(t) = sum_{a_0+..+a_D=t} prod_d gamma_d^a_d`` (Algorithm 1 of "Delayed Geometric Discounts").

    D+1 levels of twin critics ``Q_d`` (each with its Polyak target) are learnt by the per-level soft
    Bellman equations ``Q_d(s,a) = r + E[sum_{i<=d} gamma_i V_i(s')]``; the actor maximises
    ``sum_d w_d min_j Q_{d,j}`` plus the entropy bonus. With ``delay=0`` this is SB3's SAC.
    All levels live in one vectorised critic module (see ``VectorizedCritic``).

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, MultiInputPolicy)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param delay: The delay D >= 0 (number of critic levels minus one)
    :param gammas: The D+1 discounts ``gamma_0 .. gamma_D``, each in (0, 1);
        default ``[gamma] * (delay + 1)``. ``gamma`` must then be left at its default or equal ``gammas[0]``.
    :param delay_weights: Real weights ``w_d`` of the criterion ``sum_d w_d Q_d`` maximised by the actor;
        default ``default_delay_weights(gammas)``: ``[1, 0.1]`` for ``delay=1`` and gammas 0.99 (the
        criterion ``Phi_0 + 0.1 Phi_1``), measured better than the paper's one-hot ``[0, 1]`` (``L_D``,
        under which the current step's reward weighs 1 in the criterion's mass of 10,000) on the five
        MuJoCo tasks; pass ``[0, .., 0, 1]`` for the paper's criterion.
    :param delayed_update_ratio: Level d+1 is updated (critic step and target update) once for every
        ``delayed_update_ratio`` updates of level d (the paper uses 1).
    :param critic_layout: ``"separate"``: one network per level and twin (the paper);
        ``"shared"``: one trunk per twin with D+1 output heads (cheaper).
    :param normalize_levels: Train the rescaled values ``q_d = Q_d * prod_{1<=i<=d} (1 - gamma_i)``, which
        keeps every level at the scale of level 0 (SAC's critic, ``r / (1 - gamma_0)``) instead of growing
        ``1 / (1 - gamma_d)`` times per level; targets and the actor use the values ``Q_d`` themselves.
    :param entropy_scale: Weight of the actor's entropy term against the criterion ``sum_d w_d Q_d``.
        ``"mass"`` (default): ``alpha`` times the criterion's weight mass relative to level 0,
        ``M = sum_d w_d prod_{1<=i<=d} 1 / (1 - gamma_i)`` (the actor maximises
        ``sum_d w_d Q_d / M - alpha * log pi``), i.e. SAC's trade-off between reward and entropy per unit of
        discount mass, so a learnt ``alpha`` stays at SAC's scale. ``"step"`` (the paper): ``alpha``, as for
        one step of reward, so the actor's temperature relative to the values falls by ``1 / (1 - gamma_d)``
        per level (a learnt ``alpha`` then settles about ``M`` times higher and the targets charge that much
        more entropy). The critics' targets are the same for both. ``delay=0``: no difference.
    :param fast_update: Run the update of ``train`` with less work per step (replay batches gathered from
        tensor views of the buffer, the tanh-Gaussian sample and log-probability without distribution
        objects, the temperature's gradient without autograd, one ``_foreach`` Polyak update, losses logged
        as tensors); the same losses and updated weights as the straightforward step (``False``, kept as the
        reference: ``_train_reference``). gSDE always takes the reference step.
    :param compile_update: ``torch.compile`` the update's loss computations (forward and backward; needs a
        C++ compiler; the first steps compile). Only with ``fast_update``.
    :param flush_denormals: Run ``train`` with denormal floats (below 1.2e-38 in magnitude) flushed to zero
        (``torch.set_flush_denormal``; the caller's setting is restored after every call). Adam's first
        moments of units whose gradient is exactly zero (dead ReLUs) decay through the denormal range, where
        every CPU operation on them is many times slower: without this an update slows down by a sixth
        within a few thousand steps. Values above that range are unchanged.
    :param matmul_precision: Internal precision of the float32 matrix products of ``train`` (forward and
        backward passes; the caller's setting is restored after every call): None (default) leaves torch's
        setting as it is (full float32 unless changed); ``"ieee"`` full float32; ``"bf16"`` (CPU with
        AVX512-BF16 or AMX) products of bfloat16-rounded inputs accumulated in float32, several times faster
        and about 3 significant digits per product; ``"tf32"`` (CUDA) TensorFloat-32. Weights, optimizer
        states and every other operation stay float32.
    :param n_steps: Window length of the exact delayed n-step targets (``DelayedNStepReplayBuffer``);
        not supported with dict observations.

    All other parameters are SAC's, with the same meaning and defaults (see ``stable_baselines3.SAC``).
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "MlpPolicy": MlpPolicy,
        "CnnPolicy": CnnPolicy,
        "MultiInputPolicy": MultiInputPolicy,
    }
    policy: GSACPolicy
    critic: VectorizedCritic
    critic_target: VectorizedCritic

    def __init__(
        self,
        policy: str | type[GSACPolicy],
        env: GymEnv | str,
        delay: int = 1,
        gammas: Sequence[float] | None = None,
        delay_weights: Sequence[float] | None = None,
        delayed_update_ratio: int = 1,
        critic_layout: str = "separate",
        normalize_levels: bool = True,
        entropy_scale: str = "mass",
        fast_update: bool = True,
        compile_update: bool = False,
        flush_denormals: bool = True,
        matmul_precision: str | None = None,
        learning_rate: float | Schedule = 3e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 256,
        tau: float = 0.005,
        gamma: float = _DEFAULT_GAMMA,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        action_noise: ActionNoise | None = None,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        n_steps: int = 1,
        ent_coef: str | float = "auto",
        target_update_interval: int = 1,
        target_entropy: str | float = "auto",
        use_sde: bool = False,
        sde_sample_freq: int = -1,
        use_sde_at_warmup: bool = False,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        _init_setup_model: bool = True,
    ):
        self.delay = _check_int(delay, "delay", 0)
        self.gammas = _check_gammas(gammas, gamma, self.delay)
        self.delay_weights = _check_delay_weights(delay_weights, self.gammas)
        self.delayed_update_ratio = _check_int(delayed_update_ratio, "delayed_update_ratio", 1)
        if critic_layout not in CRITIC_LAYOUTS:
            raise ValueError(f"critic_layout must be one of {CRITIC_LAYOUTS}, got {critic_layout!r}")
        self.critic_layout = critic_layout
        if not isinstance(normalize_levels, (bool, np.bool_)):
            raise ValueError(f"normalize_levels must be a bool, got {normalize_levels!r}")
        self.normalize_levels = bool(normalize_levels)
        if entropy_scale not in ENTROPY_SCALES:
            raise ValueError(f"entropy_scale must be one of {ENTROPY_SCALES}, got {entropy_scale!r}")
        self.entropy_scale = entropy_scale
        switches = {"fast_update": fast_update, "compile_update": compile_update}
        switches["flush_denormals"] = flush_denormals
        for name, value in switches.items():
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{name} must be a bool, got {value!r}")
        if compile_update and not fast_update:
            raise ValueError("compile_update=True needs fast_update=True (it compiles the fast step)")
        self.fast_update = bool(fast_update)
        self.compile_update = bool(compile_update)
        self.flush_denormals = bool(flush_denormals)
        _check_int(n_steps, "n_steps", 1)
        try:
            super().__init__(
                policy,
                env,
                learning_rate=learning_rate,
                buffer_size=buffer_size,
                learning_starts=learning_starts,
                batch_size=batch_size,
                tau=tau,
                gamma=self.gammas[0],
                train_freq=train_freq,
                gradient_steps=gradient_steps,
                action_noise=action_noise,
                replay_buffer_class=replay_buffer_class,
                replay_buffer_kwargs=replay_buffer_kwargs,
                optimize_memory_usage=optimize_memory_usage,
                n_steps=n_steps,
                ent_coef=ent_coef,
                target_update_interval=target_update_interval,
                target_entropy=target_entropy,
                use_sde=use_sde,
                sde_sample_freq=sde_sample_freq,
                use_sde_at_warmup=use_sde_at_warmup,
                stats_window_size=stats_window_size,
                tensorboard_log=tensorboard_log,
                policy_kwargs=policy_kwargs,
                verbose=verbose,
                seed=seed,
                device=device,
                _init_setup_model=False,
            )
        except AssertionError as error:
            action_space = getattr(self, "action_space", None)
            if action_space is not None and not isinstance(action_space, spaces.Box):
                message = f"GSAC needs a Box action space (env), got {action_space}"
                raise UnsupportedSpaceError(message) from error
            raise
        self.matmul_precision = check_matmul_precision(matmul_precision, self.device)
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        n_levels = self.delay + 1
        if self.replay_buffer_class is None and self.n_steps > 1:
            if isinstance(self.observation_space, spaces.Dict):
                raise ValueError("n_steps > 1 is not supported for dict observation spaces; use n_steps=1")
            self.replay_buffer_class = DelayedNStepReplayBuffer
        buffer_class = self.replay_buffer_class or ReplayBuffer
        delayed_buffer = issubclass(buffer_class, DelayedNStepReplayBuffer)
        if delayed_buffer:
            # a copy, not the caller's dict
            window = {"n_steps": self.n_steps, "gammas": self.gammas}
            self.replay_buffer_kwargs = {**self.replay_buffer_kwargs, **window}
        elif issubclass(buffer_class, NStepReplayBuffer):
            raise ValueError(
                "replay_buffer_class=NStepReplayBuffer discounts with one gamma; GSAC needs the per-level "
                "quantities of DelayedNStepReplayBuffer (set n_steps instead)"
            )
        level_kwargs = {"n_levels": n_levels, "critic_layout": self.critic_layout}
        for key, value in level_kwargs.items():
            if self.policy_kwargs.get(key, value) != value:
                raise ValueError(f"policy_kwargs[{key!r}] is set by GSAC; got {self.policy_kwargs[key]!r}")
        # a copy: the caller's dict may be reused for another model
        self.policy_kwargs = {**self.policy_kwargs, **level_kwargs}

        with warnings.catch_warnings():
            if delayed_buffer:
                # SB3 warns that n_steps is ignored by custom buffers; this one does use it
                warnings.filterwarnings("ignore", message=r".*is ignored because a custom `replay_buffer_cl")
            super()._setup_model()

        # again here: a loaded model may run on another device or CPU than the one it was saved from
        self.matmul_precision = check_matmul_precision(getattr(self, "matmul_precision", None), self.device)
        self.discount = DelayedDiscount(self.gammas, self.delay_weights)
        as_tensor = lambda array: th.as_tensor(np.asarray(array), dtype=th.float32, device=self.device)  # noqa: E731
        self._gamma_matrix = as_tensor(self.discount.gamma_matrix)
        # normalised levels train q_d = Q_d * prod_{1<=i<=d} (1 - gamma_i): every level at the scale of
        # level 0, which is SAC's critic unchanged (so delay 0 is SAC whatever the option)
        scales = np.cumprod(1.0 - np.asarray(self.gammas)) / (1.0 - self.gammas[0])
        scales = scales if self.normalize_levels else np.ones(n_levels)
        self._level_scales = as_tensor(scales)
        self._delay_weights = as_tensor(self.delay_weights)
        self._actor_levels = [level for level, weight in enumerate(self.delay_weights) if weight != 0.0]
        # "mass": the actor maximises sum_d w_d Q_d / M - alpha log pi, with the criterion's relative
        # mass M = sum_d w_d m_d / m_0 and the level masses m_d = sum_t Phi_d(t) = prod_{i<=d} 1/(1-gamma_i)
        criterion_mass = self.discount.mass() * (1.0 - self.gammas[0])
        if self.entropy_scale == "mass" and criterion_mass <= 0.0:
            raise ValueError(
                f"entropy_scale='mass' needs a positive criterion mass sum_d w_d m_d, got {criterion_mass} "
                f"for delay_weights={self.delay_weights}"
            )
        self._actor_value_scale = 1.0 / criterion_mass if self.entropy_scale == "mass" else 1.0

    def _actor_value_term(self, level_values: th.Tensor, levels: list[int] | None = None) -> th.Tensor:
        """The actor's value term ``scale * sum_d w_d Q_d``, ``(B,)``, from values ``(len(levels), B)``
        of the given levels (all by default) in reward units; ``scale`` is 1, or 1/M for ``"mass"``."""
        weights = self._delay_weights if levels is None else self._delay_weights[levels]
        return weights @ level_values * self._actor_value_scale

    def _level_terms(self, replay_data: Any) -> tuple[th.Tensor, th.Tensor]:
        """Per-level rewards ``(B, D+1)`` and bootstrap weights ``(B or 1, D+1, D+1)`` of a batch."""
        level_rewards = getattr(replay_data, "level_rewards", None)
        if level_rewards is not None:
            return level_rewards, replay_data.bootstrap_weights
        # one step: sum_{t<1} Phi_d(t) r_t = r for every level, Gamma^1 = Gamma
        n_levels = self.delay + 1
        return replay_data.rewards.expand(-1, n_levels), self._gamma_matrix.unsqueeze(0)

    def _critic_targets(
        self,
        replay_data: Any,
        ent_coef: th.Tensor,
        next_actions: th.Tensor | None = None,
        next_log_prob: th.Tensor | None = None,
    ) -> th.Tensor:
        """Soft targets of every level for a replay batch, ``(B, D+1)``, in reward units (``Q_d``).

        ``next_actions`` and ``next_log_prob`` (``(B, A)``, ``(B,)``): the actor's sample at the next
        observations, drawn here when not given."""
        level_rewards, bootstrap_weights = self._level_terms(replay_data)
        if next_actions is None or next_log_prob is None:
            next_actions, next_log_prob = self.actor.action_log_prob(replay_data.next_observations)
        # V_i(s') = min_j Qbar_{i,j}(s', a') - alpha * log pi(a'|s'),  (D+1, B)
        next_q_values = self.critic_target(replay_data.next_observations, next_actions)
        next_min_q = next_q_values.min(dim=1).values / self._level_scales[:, None]
        next_values = next_min_q - ent_coef * next_log_prob.reshape(1, -1)
        # target_d = R_d + (1 - terminated) * sum_{i<=d} W[i, d] * V_i(s_k),  (B, D+1)
        bootstrap = th.matmul(next_values.T.unsqueeze(1), bootstrap_weights).squeeze(1)
        return level_rewards + (1 - replay_data.dones) * bootstrap

    def _active_levels(self, update_index: int) -> list[bool]:
        """Level d is updated when ``update_index`` is a multiple of ``delayed_update_ratio ** d``."""
        ratio = self.delayed_update_ratio
        return [update_index % (ratio**level) == 0 for level in range(self.delay + 1)]

    @staticmethod
    def _snapshot_levels(
        critic: VectorizedCritic, levels: list[int], optimizer: th.optim.Optimizer | None
    ) -> list[tuple[th.Tensor, tuple, th.Tensor]]:
        """Copies of the entries of ``levels`` (parameters and optimizer moments) to restore later."""
        saved = []
        for level in levels:
            for param, index in critic.level_slices(level):
                tensors = [param.data]
                if optimizer is not None:
                    state = optimizer.state.get(param, {})
                    # per-entry optimizer state (e.g. Adam's moments) has the parameter's shape
                    tensors += [m for m in state.values() if th.is_tensor(m) and m.shape == param.shape]
                saved += [(tensor, index, tensor[index].clone()) for tensor in tensors]
        return saved

    @staticmethod
    def _restore(saved: list) -> None:
        for tensor, index, value in saved:
            tensor[index] = value

    def _raise_if_not_finite(self, what: str, value: float, update_index: int) -> None:
        if not math.isfinite(value):
            raise FloatingPointError(
                f"GSAC: {what} is {value} at gradient step {update_index} (timestep {self.num_timesteps}); "
                "check the reward scale, the learning rate and normalize_levels"
            )

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        flush, precision = getattr(self, "flush_denormals", True), getattr(self, "matmul_precision", None)
        with denormals_flushed(flush), matmul_precision(precision, self.device):
            if self._fast_step_applies():
                self._train_fast(gradient_steps, batch_size)
            else:
                self._train_reference(gradient_steps, batch_size)

    def _start_updates(self) -> None:
        """Train mode (batch norm / dropout) and this call's learning rates, as SAC's ``train`` begins."""
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)

    def _train_reference(self, gradient_steps: int, batch_size: int = 64) -> None:
        """The straightforward update (SB3 SAC's ``train`` with D+1 levels): the reference of the fast one."""
        self._start_updates()

        n_levels = self.delay + 1
        scales = self._level_scales
        ent_coef_losses, ent_coefs, actor_losses = [], [], []
        level_losses_log, level_q_log = [], []

        for gradient_step in range(gradient_steps):
            update_index = self._n_updates + gradient_step
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]

            # We need to sample because `log_std` may have changed between two gradient steps
            if self.use_sde:
                self.actor.reset_noise()

            # Action by the current actor for the sampled state
            actions_pi, log_prob = self.actor.action_log_prob(replay_data.observations)
            log_prob = log_prob.reshape(-1, 1)

            # Entropy coefficient (alpha), learnt or fixed, exactly as in SAC
            ent_coef_loss = None
            if self.ent_coef_optimizer is not None and self.log_ent_coef is not None:
                ent_coef = th.exp(self.log_ent_coef.detach())
                assert isinstance(self.target_entropy, float)
                ent_coef_loss = -(self.log_ent_coef * (log_prob + self.target_entropy).detach()).mean()
                ent_coef_losses.append(ent_coef_loss.item())
            else:
                ent_coef = self.ent_coef_tensor
            ent_coefs.append(ent_coef.item())
            if ent_coef_loss is not None and self.ent_coef_optimizer is not None:
                self.ent_coef_optimizer.zero_grad()
                ent_coef_loss.backward()
                self.ent_coef_optimizer.step()

            with th.no_grad():
                target_q_values = self._critic_targets(replay_data, ent_coef)
                # trained units: q_d = Q_d * scale_d
                target_q_scaled = (target_q_values * scales).T.unsqueeze(1)  # (D+1, 1, B)

            # current estimates of every level and twin, (D+1, n_critics, B)
            current_q_values = self.critic(replay_data.observations, replay_data.actions)
            # critic loss of level d: 0.5 * sum_j mean_b (q_{d,j} - target_d)^2
            level_losses = 0.5 * (current_q_values - target_q_scaled).pow(2).mean(dim=2).sum(dim=1)
            level_loss_values = level_losses.tolist()
            for level, value in enumerate(level_loss_values):
                self._raise_if_not_finite(f"the critic loss of level {level}", value, update_index)
            level_losses_log.append(level_loss_values)
            level_q_log.append(current_q_values.detach().mean(dim=(1, 2)) / scales)

            active = self._active_levels(update_index)
            frozen_levels = [level for level in range(n_levels) if not active[level]]
            if frozen_levels:
                critic_loss = level_losses[th.tensor(active, device=level_losses.device)].sum()
            else:
                critic_loss = level_losses.sum()

            # Optimize the critic (levels not due for an update are kept as they were)
            saved = self._snapshot_levels(self.critic, frozen_levels, self.critic.optimizer)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            self._restore(saved)

            # actor loss = E[alpha * log pi(a|s) - sum_d w_d min_j Q_{d,j}(s, a)], a ~ pi(.|s)
            q_values_pi = self.critic(
                replay_data.observations, actions_pi, levels=self._actor_levels, detach_weights=True
            )
            min_qf_pi = q_values_pi.min(dim=1).values / scales[self._actor_levels, None]
            weighted_q_pi = self._actor_value_term(min_qf_pi, self._actor_levels)
            # ("mass": divided by the criterion's relative mass M, so alpha weighs entropy as in SAC)
            actor_loss = (ent_coef * log_prob - weighted_q_pi.reshape(-1, 1)).mean()
            actor_loss_value = actor_loss.item()
            self._raise_if_not_finite("the actor loss", actor_loss_value, update_index)
            actor_losses.append(actor_loss_value)

            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()

            # Update target networks (every level has its own Polyak target, updated)
            if gradient_step % self.target_update_interval == 0:
                saved = self._snapshot_levels(self.critic_target, frozen_levels, None)
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                self._restore(saved)
                # Copy running stats, see SB3 GH issue #996
                polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps

        mean_level_losses = np.mean(level_losses_log, axis=0)
        mean_level_q = th.stack(level_q_log).mean(dim=0).tolist()
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", np.mean(ent_coefs))
        self.logger.record("train/actor_loss", np.mean(actor_losses))
        self.logger.record("train/critic_loss", float(np.sum(mean_level_losses)))
        for level in range(n_levels):
            self.logger.record(f"train/critic_loss_{level}", float(mean_level_losses[level]))
            self.logger.record(f"train/q_{level}", mean_level_q[level])
        if len(ent_coef_losses) > 0:
            self.logger.record("train/ent_coef_loss", np.mean(ent_coef_losses))

    def _fast_step_applies(self) -> bool:
        """Whether ``train`` takes the fast step (``fast_update``, no gSDE, SB3's squashed Gaussian actor)."""
        return (
            getattr(self, "fast_update", True)
            and not self.use_sde
            and isinstance(self.actor.action_dist, SquashedDiagGaussianDistribution)
        )

    def _fast_state(self) -> dict[str, Any]:
        """Objects the fast step reuses, rebuilt when the policy or the replay buffer is replaced."""
        cache = getattr(self, "_fast_cache", None)
        # the objects themselves (not their ids, which a new object may reuse)
        key = (self.policy, self.replay_buffer, self._vec_normalize_env)
        if cache is None or any(new is not old for new, old in zip(key, cache["key"], strict=True)):
            use_sampler = self._vec_normalize_env is None and TensorReplaySampler.supports(self.replay_buffer)
            cache = {
                "key": key,
                "sampler": TensorReplaySampler(self.replay_buffer, self.device) if use_sampler else None,
                "polyak": ForeachPolyak(
                    list(self.critic.parameters()), list(self.critic_target.parameters())
                ),
            }
            self._fast_cache = cache
        return cache

    def _check_finite(self, what: Callable[[int], str], values: th.Tensor, update_index: int) -> None:
        """One read of ``isfinite(values).all()``; names the first non-finite entry only when there is one."""
        if not bool(th.isfinite(values).all()):
            flat = values.detach().reshape(-1).tolist()
            entry = next(index for index, value in enumerate(flat) if not math.isfinite(value))
            self._raise_if_not_finite(what(entry), flat[entry], update_index)

    def _fast_targets(self, replay_data: Any, ent_coef: th.Tensor, next_noise: th.Tensor) -> th.Tensor:
        """Targets of every level in trained units ``(D+1, 1, B)`` from the actor's sample at s'."""
        with th.no_grad():
            next_mean, next_log_std, _ = self.actor.get_action_dist_params(replay_data.next_observations)
            epsilon = self.actor.action_dist.epsilon
            next_actions, next_log_prob = squashed_gaussian(next_mean, next_log_std, epsilon, next_noise)
            target_q_values = self._critic_targets(replay_data, ent_coef, next_actions, next_log_prob)
            # trained units: q_d = Q_d * scale_d
            return (target_q_values * self._level_scales).T.unsqueeze(1)

    def _fast_critic_losses(
        self, replay_data: Any, target_q_scaled: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor]:
        """Critic loss of every level ``(D+1,)`` and the mean value of every level (reward units)."""
        current_q_values = self.critic(replay_data.observations, replay_data.actions)
        # critic loss of level d: 0.5 * sum_j mean_b (q_{d,j} - target_d)^2
        level_losses = 0.5 * (current_q_values - target_q_scaled).pow(2).mean(dim=2).sum(dim=1)
        return level_losses, current_q_values.detach().mean(dim=(1, 2)) / self._level_scales

    def _fast_actor_loss(
        self, observations: th.Tensor, noise: th.Tensor, ent_coef: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor]:
        """Actor loss and the (detached) log-probabilities ``(B, 1)`` of the actor's sample at s."""
        mean_actions, log_std, _ = self.actor.get_action_dist_params(observations)
        actions_pi, log_prob = squashed_gaussian(mean_actions, log_std, self.actor.action_dist.epsilon, noise)
        log_prob = log_prob.reshape(-1, 1)
        # actor loss = E[alpha * log pi(a|s) - sum_d w_d min_j Q_{d,j}(s, a)], a ~ pi(.|s)
        q_values_pi = self.critic(observations, actions_pi, levels=self._actor_levels, detach_weights=True)
        min_qf_pi = q_values_pi.min(dim=1).values / self._level_scales[self._actor_levels, None]
        weighted_q_pi = self._actor_value_term(min_qf_pi, self._actor_levels)
        actor_loss = (ent_coef * log_prob - weighted_q_pi.reshape(-1, 1)).mean()
        return actor_loss, log_prob.detach()

    def _fast_steps(self) -> dict[str, Callable]:
        """The three loss computations of the fast step, compiled with ``torch.compile`` if asked."""
        state = self._fast_state()
        if "steps" not in state:
            steps = {
                "targets": self._fast_targets,
                "critic_losses": self._fast_critic_losses,
                "actor_loss": self._fast_actor_loss,
            }
            if self.compile_update:
                steps = {name: th.compile(step, dynamic=False) for name, step in steps.items()}
            state["steps"] = steps
        return state["steps"]

    def _train_fast(self, gradient_steps: int, batch_size: int = 64) -> None:
        """``_train_reference`` with less work per step: the same batches, draws, losses and updates.

        The actor's sample at s is drawn first (as in the reference) but its forward pass runs after the
        critic update, next to the actor loss that needs it: the actor's weights are the same then, so
        are its actions, and the temperature's update (whose inputs do not change either) comes last.
        """
        self._start_updates()

        n_levels = self.delay + 1
        state = self._fast_state()
        steps = self._fast_steps()
        sampler: TensorReplaySampler | None = state["sampler"]
        learn_ent_coef = self.ent_coef_optimizer is not None and self.log_ent_coef is not None
        action_shape = (batch_size, *self.action_space.shape)  # type: ignore[misc]
        # per step: level losses (D+1), level values (D+1), actor loss, alpha[, alpha loss]
        logs = []

        for gradient_step in range(gradient_steps):
            update_index = self._n_updates + gradient_step
            if sampler is not None:
                replay_data = sampler.sample(batch_size)
            else:
                replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            # the reference's two draws, in its order: the actor's sample at s, then at s'
            noise = th.empty(action_shape, device=self.device).normal_()
            next_noise = th.empty(action_shape, device=self.device).normal_()

            if learn_ent_coef:
                assert self.log_ent_coef is not None
                ent_coef = th.exp(self.log_ent_coef.detach())
            else:
                ent_coef = self.ent_coef_tensor

            target_q_scaled = steps["targets"](replay_data, ent_coef, next_noise)
            level_losses, level_q = steps["critic_losses"](replay_data, target_q_scaled)
            self._check_finite(lambda level: f"the critic loss of level {level}", level_losses, update_index)

            active = self._active_levels(update_index)
            frozen_levels = [level for level in range(n_levels) if not active[level]]
            if frozen_levels:
                critic_loss = level_losses[th.tensor(active, device=level_losses.device)].sum()
            else:
                critic_loss = level_losses.sum()
            # Optimize the critic (levels not due for an update are kept as they were)
            saved = []
            if frozen_levels:
                saved = self._snapshot_levels(self.critic, frozen_levels, self.critic.optimizer)
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            self._restore(saved)

            actor_loss, log_prob = steps["actor_loss"](replay_data.observations, noise, ent_coef)
            self._check_finite(lambda _: "the actor loss", actor_loss, update_index)
            self.actor.optimizer.zero_grad()
            actor_loss.backward()
            self.actor.optimizer.step()

            entries = [level_losses.detach(), level_q, actor_loss.detach().reshape(1)]
            entries.append(ent_coef.detach().reshape(1))
            if learn_ent_coef:
                assert self.log_ent_coef is not None and self.ent_coef_optimizer is not None
                entropy_error = log_prob + self.target_entropy
                with th.no_grad():
                    entries.append(-(self.log_ent_coef * entropy_error).mean().reshape(1))
                # gradient of -(log_alpha * error).mean() with respect to log_alpha, without autograd
                self.log_ent_coef.grad = -entropy_error.mean().reshape(1)
                self.ent_coef_optimizer.step()
            logs.append(th.cat(entries))

            # Update target networks (every level has its own Polyak target, updated)
            if gradient_step % self.target_update_interval == 0:
                if frozen_levels:
                    saved = self._snapshot_levels(self.critic_target, frozen_levels, None)
                    polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                    self._restore(saved)
                else:
                    state["polyak"](self.tau)
                if self.batch_norm_stats:
                    polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)

        self._n_updates += gradient_steps

        # one read of every logged value of this call
        means = th.stack(logs).double().mean(dim=0).tolist()
        level_losses_mean, level_q_mean = means[:n_levels], means[n_levels : 2 * n_levels]
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/ent_coef", means[2 * n_levels + 1])
        self.logger.record("train/actor_loss", means[2 * n_levels])
        self.logger.record("train/critic_loss", float(np.sum(level_losses_mean)))
        for level in range(n_levels):
            self.logger.record(f"train/critic_loss_{level}", level_losses_mean[level])
            self.logger.record(f"train/q_{level}", level_q_mean[level])
        if learn_ent_coef:
            self.logger.record("train/ent_coef_loss", means[2 * n_levels + 2])

    def learn(
        self: SelfGSAC,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "GSAC",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfGSAC:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    def _excluded_save_params(self) -> list[str]:
        # tensors and objects rebuilt by _setup_model from delay, gammas and delay_weights
        rebuilt = [
            "discount",
            "_gamma_matrix",
            "_level_scales",
            "_delay_weights",
            "_actor_levels",
            "_actor_value_scale",
            "_fast_cache",
        ]
        return [*super()._excluded_save_params(), *rebuilt]
