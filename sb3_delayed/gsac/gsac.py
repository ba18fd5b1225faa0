"""GSAC: Soft Actor-Critic for delayed geometric discounts (Algorithm 1 of the paper)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any, ClassVar, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import polyak_update
from stable_baselines3.common.vec_env import VecEnv, unwrap_vec_normalize

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.gsac.buffers import DelayedNStepReplayBuffer, level_replay_buffer
from sb3_delayed.gsac.critics import CRITIC_LAYOUTS, VectorizedCritic
from sb3_delayed.gsac.elapsed_steps import (
    ElapsedStepVecEnv,
    check_time_indexed_space,
    elapsed_steps,
    is_time_indexed,
    time_indexed_batch,
    time_indexed_space,
    with_elapsed_steps,
)
from sb3_delayed.gsac.options import (
    _DEFAULT_GAMMA,
    CRITERION_ORIGINS,
    ENTROPY_SCALES,
    TERMINAL_TARGETS,
    TIME_INDEX_HORIZON,
    TRUNCATED_ELAPSED_STEPS,
    UnsupportedSpaceError,
    actor_value_scale,
    check_bool,
    check_choice,
    check_delay_weights,
    check_int,
    check_level_gammas,
    level_scales,
)
from sb3_delayed.gsac.pay_once import pay_once_message, terminal_rewards
from sb3_delayed.gsac.policies import CnnPolicy, GSACPolicy, MlpPolicy, MultiInputPolicy
from sb3_delayed.gsac.precision import check_matmul_precision, denormals_flushed, matmul_precision
from sb3_delayed.gsac.update_ops import ForeachPolyak, TensorReplaySampler, check_finite, squashed_gaussian

SelfGSAC = TypeVar("SelfGSAC", bound="GSAC")


class GSAC(SAC):
    """
    Generalised Soft Actor-Critic (GSAC) for the delayed geometric discount
    ``Phi_D(t) = sum_{a_0+..+a_D=t} prod_d gamma_d^a_d`` (Algorithm 1 of "Delayed Geometric Discounts").

    D+1 levels of twin critics ``Q_d`` (each with its Polyak target) are learnt by the per-level soft
    Bellman equations ``Q_d(s,a) = r + E[sum_{i<=d} gamma_i V_i(s')]``; the actor maximises
    ``sum_d w_d min_j Q_{d,j}`` plus the entropy bonus (all levels in one ``VectorizedCritic``). With
    ``delay=0`` this is SB3's SAC.

    :param policy: The policy model to use (MlpPolicy, CnnPolicy, MultiInputPolicy)
    :param env: The environment to learn from (if registered in Gym, can be str)
    :param delay: The delay D >= 0 (number of critic levels minus one)
    :param gammas: The D+1 discounts ``gamma_0 .. gamma_D``, each in (0, 1);
        default ``[gamma] * (delay + 1)``. ``gamma`` must then be left at its default or equal ``gammas[0]``.
    :param delay_weights: Real weights ``w_d`` of the criterion ``sum_d w_d Q_d`` maximised by the actor;
        default ``default_delay_weights(gammas)``: ``[1, 0.1]`` for ``delay=1`` and gammas 0.99
        (``Phi_0 + 0.1 Phi_1``, measured better than the paper's one-hot ``[0, .., 0, 1]`` on MuJoCo).
    :param delayed_update_ratio: Level d+1 is updated (critic step and target update) once for every
        ``delayed_update_ratio`` updates of level d (the paper uses 1).
    :param critic_layout: ``"separate"``: one network per level and twin (the paper);
        ``"shared"``: one trunk per twin with D+1 output heads (cheaper).
    :param normalize_levels: Train ``q_d = Q_d * prod_{1<=i<=d} (1 - gamma_i)``, every level at the scale of
        level 0 (SAC's critic); targets and the actor use the values ``Q_d`` themselves.
    :param entropy_scale: Weight of the actor's entropy term against ``sum_d w_d Q_d``: ``"mass"`` (default)
        maximises ``sum_d w_d Q_d / M - alpha log pi`` with the criterion's mass relative to level 0,
        ``M = sum_d w_d prod_{1<=i<=d} 1 / (1 - gamma_i)`` (a learnt ``alpha`` stays at SAC's scale);
        ``"step"`` (the paper) drops the ``1 / M``. The critics' targets are the same for both.
    :param compile_update: ``torch.compile`` the update's four computations (needs a C++ compiler; not gSDE).
    :param flush_denormals: Run ``train`` with denormal floats flushed to zero (Adam's moments of dead ReLU
        units decay through the denormal range, where CPU arithmetic is many times slower).
    :param matmul_precision: Internal precision of the float32 matrix products of ``train`` (the caller's
        setting is restored): None leaves torch's setting; ``"ieee"`` full float32; ``"bf16"`` (CPU with
        AVX512-BF16 or AMX) bfloat16-rounded inputs, float32 accumulation; ``"tf32"`` (CUDA) TensorFloat-32.
    :param n_steps: Window length of the exact delayed n-step targets (``DelayedNStepReplayBuffer``);
        not supported with dict observations.
    :param terminal_targets: After a termination ``"cut"`` (SAC's: nothing) or ``"absorbing"``: an absorbing
        state paying ``(1 - gamma_0) r`` per step (``r`` the last reward; level 0 keeps SAC's target).
    :param criterion_origin: Where the criterion's clock starts: ``"state"`` (the paper: every state is a
        new origin, a stationary policy) or ``"episode"``: the criterion is counted from the episode start,
        GSAC adds each environment's elapsed step ``n`` to the observations (``ElapsedStepVecEnv``) and
        the actor maximises the shifted criterion ``DelayedDiscount.shifted(n)`` (time-consistent: the
        agent keeps the plan it made; exact on a tabular chain). The criterion then ends with the episode,
        its time limit included: time-limit truncations are stored as terminations unless
        ``replay_buffer_kwargs`` sets ``handle_timeout_termination`` (docs/gsac.md: with the time limit
        as a truncation the time-indexed values climbed with the elapsed step and the agent did not
        arrive; with it as the end it did). No effect where the criterion is geometric (``delay=0``).
        ``predict`` on the user's observations then takes the elapsed steps as ``state``
        (``evaluate_policy`` passes it on).
    :param truncated_elapsed_step: Under ``criterion_origin="episode"`` with time-limit truncations kept as
        truncations (``replay_buffer_kwargs=dict(handle_timeout_termination=True)``), the elapsed step
        that the final observation of an episode cut by its time limit carries, from which that truncation
        bootstraps: ``"next"`` (its count ``n + 1``) or ``"last"`` (``n``, the last step's: at a fixed time
        limit no transition starts at ``n + 1``). Measured not to help (docs/gsac.md).
    :param backup_entropy: Whether the critics' targets back up the entropy bonus (SAC's soft value
        ``V(s') = min_j Qbar(s', a') - alpha log pi(a'|s')``); False drops it from the targets,
        ``V(s') = min_j Qbar(s', a')``, while the actor keeps its ``alpha log pi`` term. A termination then
        forfeits no entropy stream (worth about ``alpha H / (1 - gamma)`` with a learnt temperature that
        starts at 1): docs/gsac.md, "The hover next to a goal that ends the episode".
    :param fast_update: Deprecated, no effect: GSAC has one update (the former fast step).

    Why the defaults are what they are, with the measurements: ``docs/gsac.md``.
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
        terminal_targets: str = "cut",
        criterion_origin: str = "state",
        truncated_elapsed_step: str = "next",
        backup_entropy: bool = True,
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
        fast_update: bool | None = None,
        _init_setup_model: bool = True,
    ):
        self.delay = check_int(delay, "delay", 0)
        self.gammas = check_level_gammas(gammas, gamma, self.delay)
        self.delay_weights = check_delay_weights(delay_weights, self.gammas)
        self.delayed_update_ratio = check_int(delayed_update_ratio, "delayed_update_ratio", 1)
        self.critic_layout = check_choice(critic_layout, "critic_layout", CRITIC_LAYOUTS)
        self.normalize_levels = check_bool(normalize_levels, "normalize_levels")
        self.entropy_scale = check_choice(entropy_scale, "entropy_scale", ENTROPY_SCALES)
        self.terminal_targets = check_choice(terminal_targets, "terminal_targets", TERMINAL_TARGETS)
        self.criterion_origin = check_choice(criterion_origin, "criterion_origin", CRITERION_ORIGINS)
        self.truncated_elapsed_step = check_choice(
            truncated_elapsed_step, "truncated_elapsed_step", TRUNCATED_ELAPSED_STEPS
        )
        self.backup_entropy = check_bool(backup_entropy, "backup_entropy")
        self.compile_update = check_bool(compile_update, "compile_update")
        self.flush_denormals = check_bool(flush_denormals, "flush_denormals")
        if fast_update is not None:
            check_bool(fast_update, "fast_update")
            warnings.warn(
                "GSAC's fast_update is deprecated and has no effect: GSAC has one update", FutureWarning
            )
        check_int(n_steps, "n_steps", 1)
        try:
            # fmt: off
            super().__init__(
                policy, env, learning_rate=learning_rate, buffer_size=buffer_size,
                learning_starts=learning_starts, batch_size=batch_size, tau=tau, gamma=self.gammas[0],
                train_freq=train_freq, gradient_steps=gradient_steps, action_noise=action_noise,
                replay_buffer_class=replay_buffer_class, replay_buffer_kwargs=replay_buffer_kwargs,
                optimize_memory_usage=optimize_memory_usage, n_steps=n_steps, ent_coef=ent_coef,
                target_update_interval=target_update_interval, target_entropy=target_entropy,
                use_sde=use_sde, sde_sample_freq=sde_sample_freq, use_sde_at_warmup=use_sde_at_warmup,
                stats_window_size=stats_window_size, tensorboard_log=tensorboard_log,
                policy_kwargs=policy_kwargs, verbose=verbose, seed=seed, device=device,
                _init_setup_model=False,
            )
            # fmt: on
        except AssertionError as error:
            action_space = getattr(self, "action_space", None)
            if not isinstance(action_space, spaces.Box) or not action_space.is_bounded():
                message = f"GSAC needs a Box action space with finite bounds (SAC's), got {action_space}"
                raise UnsupportedSpaceError(message) from error
            raise
        self.matmul_precision = check_matmul_precision(matmul_precision, self.device)
        if _init_setup_model:
            self._setup_model()

    def _setup_model(self) -> None:
        n_levels = self.delay + 1
        self.discount = DelayedDiscount(self.gammas, self.delay_weights)
        # criterion_origin="episode": the policy, critics and buffer see the elapsed step (the user's
        # observation_space is kept as the model's, so that save/load/set_env check the user's env)
        self._time_indexed = self.criterion_origin == "episode" and not self.discount.is_time_consistent()
        buffer_kwargs = dict(self.replay_buffer_kwargs)
        if self._time_indexed:
            # the criterion counted from the episode start ends with the episode, time limit included: a
            # time-limit truncation is stored as a termination unless the caller says otherwise (bootstrapping
            # there left the time-indexed values unanchored, climbing with the elapsed step: docs/gsac.md)
            buffer_kwargs.setdefault("handle_timeout_termination", False)
        self.replay_buffer_class, self.replay_buffer_kwargs = level_replay_buffer(
            self.replay_buffer_class, buffer_kwargs, self.n_steps, self.gammas,
            isinstance(self.observation_space, spaces.Dict),
        )  # fmt: skip
        delayed_buffer = issubclass(self.replay_buffer_class or ReplayBuffer, DelayedNStepReplayBuffer)
        level_kwargs = {"n_levels": n_levels, "critic_layout": self.critic_layout}
        for key, value in level_kwargs.items():
            if self.policy_kwargs.get(key, value) != value:
                raise ValueError(f"policy_kwargs[{key!r}] is set by GSAC; got {self.policy_kwargs[key]!r}")
        # a copy: the caller's dict may be reused for another model
        self.policy_kwargs = {**self.policy_kwargs, **level_kwargs}

        if self._time_indexed and isinstance(self.env, ElapsedStepVecEnv):  # given the model's own env
            self.env = self.env.venv
            self.observation_space = self.env.observation_space
        user_space = self.observation_space
        if self._time_indexed:
            check_time_indexed_space(user_space)
            self._step_scale = 1.0 / max(self.discount.mean_delay(), 1.0)  # n in units of the mean delay
            if self.env is not None:
                self.env = self._time_indexed_env(self.env)
            self.observation_space = time_indexed_space(user_space)
        try:
            with warnings.catch_warnings():
                if delayed_buffer:
                    # SB3 warns that n_steps is ignored by custom buffers; this one does use it
                    warnings.filterwarnings(
                        "ignore", message=r".*is ignored because a custom `replay_buffer_cl"
                    )
                super()._setup_model()
        finally:
            self.observation_space = user_space

        if self.compile_update and (
            self.use_sde or not isinstance(self.actor.action_dist, SquashedDiagGaussianDistribution)
        ):
            raise ValueError("compile_update=True needs SB3's tanh-Gaussian actor (not gSDE)")
        # again here: a loaded model may run on another device or CPU than the one it was saved from
        self.matmul_precision = check_matmul_precision(getattr(self, "matmul_precision", None), self.device)
        as_tensor = lambda array: th.as_tensor(np.asarray(array), dtype=th.float32, device=self.device)  # noqa: E731
        self._gamma_matrix = as_tensor(self.discount.gamma_matrix)
        # normalised levels train q_d = Q_d * prod_{1<=i<=d} (1 - gamma_i) (level 0: SAC's critic unchanged)
        self._level_scales = as_tensor(level_scales(self.gammas, self.normalize_levels))
        self._delay_weights = as_tensor(self.delay_weights)
        self._gains = as_tensor(self.discount.absorbing_gains())  # (1 - gamma_0) m_d - 1
        self._actor_value_scale = actor_value_scale(self.discount, self.entropy_scale)  # "mass": 1 / M
        # the actor's weights after n steps (row n; "episode" only): shifted(n) at the mass of w
        shifted = self.discount.shifted_weights(TIME_INDEX_HORIZON) if self._time_indexed else None
        self._shifted_weights = None if shifted is None else as_tensor(shifted)
        used = (
            np.any(shifted != 0.0, axis=0) if shifted is not None else np.asarray(self.delay_weights) != 0.0
        )
        self._actor_levels = np.flatnonzero(used).tolist()
        # the pay-once warning: a stationary criterion that rises, with SAC's cut after a termination
        rising = not self._time_indexed and self.terminal_targets == "cut" and self.discount.rises()
        self._unchecked_from = 0 if rising else None  # the buffer position from which to look

    def _actor_value_term(
        self,
        level_values: th.Tensor,
        levels: list[int] | None = None,
        observations: th.Tensor | dict[str, th.Tensor] | None = None,
    ) -> th.Tensor:
        """The actor's value term ``scale * sum_d w_d Q_d``, ``(B,)``, from values ``(len(levels), B)``
        of the given levels (all by default) in reward units; ``scale`` is 1, or 1/M for ``"mass"``.
        Under ``criterion_origin="episode"`` the weights are those of ``shifted(n)``, n read from the
        (time-indexed) ``observations``."""
        levels = list(range(self.delay + 1)) if levels is None else levels
        if self._shifted_weights is None:
            return self._delay_weights[levels] @ level_values * self._actor_value_scale
        if observations is None:
            raise ValueError("criterion_origin='episode': the actor's weights need the observations (n)")
        # c(n): the weights of shifted(n) at the mass of w (DelayedDiscount.shifted_weights), (B, levels)
        steps = elapsed_steps(observations, self._step_scale).clamp(0, self._shifted_weights.shape[0] - 1)
        weights = self._shifted_weights[steps][:, levels]
        return (weights * level_values.T).sum(dim=1) * self._actor_value_scale

    def level_values(self, observations: th.Tensor, actions: th.Tensor) -> th.Tensor:
        """``min_j Q_{d,j}(s, a)`` of every level in reward units, ``(D+1, B)`` (critic, not its target)."""
        return self.critic(observations, actions).min(dim=1).values / self._level_scales[:, None]

    def _level_terms(self, replay_data: Any) -> tuple[th.Tensor, th.Tensor]:
        """Per-level rewards ``(B, D+1)`` and bootstrap weights ``(B or 1, D+1, D+1)`` of a batch."""
        if getattr(replay_data, "level_rewards", None) is not None:
            return replay_data.level_rewards, replay_data.bootstrap_weights
        # one step: sum_{t<1} Phi_d(t) r_t = r for every level, Gamma^1 = Gamma
        return replay_data.rewards.expand(-1, self.delay + 1), self._gamma_matrix.unsqueeze(0)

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
        next_values = next_q_values.min(dim=1).values / self._level_scales[:, None]
        if getattr(self, "backup_entropy", True):  # backup_entropy=False: V_i(s') = min_j Qbar_{i,j}(s', a')
            next_values = next_values - ent_coef * next_log_prob.reshape(1, -1)
        # target_d = R_d + (1 - terminated) * sum_{i<=d} W[i, d] * V_i(s_k),  (B, D+1)
        bootstrap = th.matmul(next_values.T.unsqueeze(1), bootstrap_weights).squeeze(1)
        if self.terminal_targets == "absorbing":  # + terminated * r_last (g Gamma^{k-1})_d; level 0: + 0
            absorbing_terms = getattr(replay_data, "absorbing_terms", None)  # the n-step buffer's
            if absorbing_terms is None:  # one step: r * g_d (Gamma^0 = I)
                absorbing_terms = replay_data.rewards * self._gains
            level_rewards = level_rewards + replay_data.dones * absorbing_terms
        return level_rewards + (1 - replay_data.dones) * bootstrap

    # ------------------------------------------------------------------------------------------
    # The update: four computations (compiled together if asked), then train()
    # ------------------------------------------------------------------------------------------
    def _actor_sample(self, observations: th.Tensor, noise: th.Tensor | None) -> tuple[th.Tensor, th.Tensor]:
        """``a ~ pi(.|s)`` and ``log pi(a|s)`` as ``(B, 1)``: SB3's tanh-Gaussian from the given standard
        normal ``noise`` ``(B, A)``, or the actor's own sampler when ``noise`` is None (gSDE, or an actor
        with another distribution), exactly as SAC calls it."""
        if noise is None:
            actions, log_prob = self.actor.action_log_prob(observations)
        else:
            mean, log_std, _ = self.actor.get_action_dist_params(observations)
            actions, log_prob = squashed_gaussian(mean, log_std, self.actor.action_dist.epsilon, noise)
        return actions, log_prob.reshape(-1, 1)

    def _scaled_targets(
        self, replay_data: Any, ent_coef: th.Tensor, next_noise: th.Tensor | None
    ) -> th.Tensor:
        """Targets of every level in trained units ``(D+1, 1, B)``, from the actor's sample at s'."""
        with th.no_grad():
            next_actions, next_log_prob = self._actor_sample(replay_data.next_observations, next_noise)
            target_q_values = self._critic_targets(replay_data, ent_coef, next_actions, next_log_prob)
            # trained units: q_d = Q_d * scale_d
            return (target_q_values * self._level_scales).T.unsqueeze(1)

    def _critic_losses(self, replay_data: Any, target_q_scaled: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Critic loss of every level ``(D+1,)`` and the mean value of every level (reward units)."""
        current_q_values = self.critic(replay_data.observations, replay_data.actions)
        # critic loss of level d: 0.5 * sum_j mean_b (q_{d,j} - target_d)^2
        level_losses = 0.5 * (current_q_values - target_q_scaled).pow(2).mean(dim=2).sum(dim=1)
        return level_losses, current_q_values.detach().mean(dim=(1, 2)) / self._level_scales

    def _actor_loss(
        self, observations: th.Tensor, actions_pi: th.Tensor, log_prob: th.Tensor, ent_coef: th.Tensor
    ) -> th.Tensor:
        """``E[alpha * log pi(a|s) - scale * sum_d w_d min_j Q_{d,j}(s, a)]``, ``a ~ pi(.|s)``."""
        q_values_pi = self.critic(observations, actions_pi, levels=self._actor_levels, detach_weights=True)
        min_qf_pi = q_values_pi.min(dim=1).values / self._level_scales[self._actor_levels, None]
        # ("mass": scale = 1/M, the criterion's relative mass, so alpha weighs entropy as in SAC)
        weighted_q_pi = self._actor_value_term(min_qf_pi, self._actor_levels, observations)
        return (ent_coef * log_prob - weighted_q_pi.reshape(-1, 1)).mean()

    def _update_state(self) -> dict[str, Any]:
        """Objects the update reuses, rebuilt when the policy or the replay buffer is replaced."""
        cache = getattr(self, "_update_cache", None)
        # the objects themselves (not their ids, which a new object may reuse)
        key = (self.policy, self.replay_buffer, self._vec_normalize_env)
        if cache is None or any(new is not old for new, old in zip(key, cache["key"], strict=True)):
            use_sampler = self._vec_normalize_env is None and TensorReplaySampler.supports(self.replay_buffer)
            steps = {
                "actor_sample": self._actor_sample,
                "targets": self._scaled_targets,
                "critic_losses": self._critic_losses,
                "actor_loss": self._actor_loss,
            }
            if self.compile_update:
                steps = {name: th.compile(step, dynamic=False) for name, step in steps.items()}
            sampler = TensorReplaySampler(self.replay_buffer, self.device) if use_sampler else None
            polyak = ForeachPolyak(list(self.critic.parameters()), list(self.critic_target.parameters()))
            # SB3's tanh-Gaussian: sampled from noise drawn in train(); otherwise the actor's own sampler
            squashed = not self.use_sde and isinstance(
                self.actor.action_dist, SquashedDiagGaussianDistribution
            )
            cache = {"key": key, "sampler": sampler, "polyak": polyak, "squashed": squashed, "steps": steps}
            self._update_cache = cache
        return cache

    def _active_levels(self, update_index: int) -> list[bool]:
        """Level d is updated when ``update_index`` is a multiple of ``delayed_update_ratio ** d``."""
        ratio = self.delayed_update_ratio
        return [update_index % (ratio**level) == 0 for level in range(self.delay + 1)]

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        # Switch to train mode (this affects batch norm / dropout), then this call's learning rates
        self.policy.set_training_mode(True)
        optimizers = [self.actor.optimizer, self.critic.optimizer]
        if self.ent_coef_optimizer is not None:
            optimizers += [self.ent_coef_optimizer]
        self._update_learning_rate(optimizers)

        n_levels = self.delay + 1
        self._warn_if_paid_once()
        state = self._update_state()
        steps, sampler = state["steps"], state["sampler"]
        learn_ent_coef = self.ent_coef_optimizer is not None and self.log_ent_coef is not None
        noise_shape = (batch_size, get_action_dim(self.action_space))  # the actor's flat actions
        logs = []  # per step: level losses (D+1), level values (D+1), actor loss, alpha[, alpha loss]

        flush, precision = getattr(self, "flush_denormals", True), getattr(self, "matmul_precision", None)
        with denormals_flushed(flush), matmul_precision(precision, self.device):
            for gradient_step in range(gradient_steps):
                update_index = self._n_updates + gradient_step
                if sampler is not None:  # the same batch as ReplayBuffer.sample, without its copies
                    replay_data = sampler.sample(batch_size)
                else:
                    replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]

                # SAC's draws in SAC's order: (gSDE: exploration matrices), a ~ pi(.|s), then a' ~ pi(.|s')
                if self.use_sde:
                    self.actor.reset_noise()
                noise = next_noise = None
                if state["squashed"]:
                    noise = th.empty(noise_shape, device=self.device).normal_()
                    next_noise = th.empty(noise_shape, device=self.device).normal_()
                actions_pi, log_prob = steps["actor_sample"](replay_data.observations, noise)

                # Entropy coefficient alpha, learnt (as SAC: the value before this step's update) or fixed
                ent_coef = th.exp(self.log_ent_coef.detach()) if learn_ent_coef else self.ent_coef_tensor
                entries = [ent_coef.detach().reshape(1)]
                if learn_ent_coef:
                    # alpha loss = -log_alpha * (log pi(a|s) + target entropy); its gradient in log_alpha
                    # is -(log pi + target).mean(), set directly (no autograd graph)
                    entropy_error = log_prob.detach() + self.target_entropy
                    with th.no_grad():
                        entries.append(-(self.log_ent_coef * entropy_error).mean().reshape(1))
                    self.log_ent_coef.grad = -entropy_error.mean().reshape(1)
                    self.ent_coef_optimizer.step()

                # target_d = R_d + (1 - terminated) * sum_{i<=d} W[i, d] V_i(s'), every level at once
                target_q_scaled = steps["targets"](replay_data, ent_coef, next_noise)
                level_losses, level_q = steps["critic_losses"](replay_data, target_q_scaled)
                check_finite(level_losses, "the critic loss of level {}", update_index, self.num_timesteps)

                # Optimize the critic; levels not due (delayed_update_ratio) are kept as they were
                active = self._active_levels(update_index)
                frozen_levels = [level for level in range(n_levels) if not active[level]]
                critic_loss = level_losses[th.tensor(active)].sum() if frozen_levels else level_losses.sum()
                saved = self.critic.snapshot_levels(frozen_levels, self.critic.optimizer)
                self.critic.optimizer.zero_grad()
                critic_loss.backward()
                self.critic.optimizer.step()
                VectorizedCritic.restore(saved)

                # Optimize the actor on the updated critic: max sum_d w_d min_j Q_{d,j}(s, a) + entropy
                actor_loss = steps["actor_loss"](replay_data.observations, actions_pi, log_prob, ent_coef)
                check_finite(actor_loss, "the actor loss", update_index, self.num_timesteps)
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                logs.append(
                    th.cat([level_losses.detach(), level_q, actor_loss.detach().reshape(1), *entries])
                )

                # Update target networks: Qbar_d <- (1 - tau) Qbar_d + tau Q_d, for the levels just updated
                if gradient_step % self.target_update_interval == 0:
                    if frozen_levels:
                        saved = self.critic_target.snapshot_levels(frozen_levels, None)
                        polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                        VectorizedCritic.restore(saved)
                    else:
                        state["polyak"](self.tau)
                    # Copy running stats, see SB3 GH issue #996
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

    def _warn_if_paid_once(self) -> None:
        """Warn once when a transition stored since the last call ended its episode by termination with a
        non-zero reward while the stationary criterion rises (SPEC section 8: it postpones such rewards)."""
        found = terminal_rewards(self.replay_buffer, getattr(self, "_unchecked_from", None))
        if found is None:
            return
        rewards, self._unchecked_from = found
        if rewards.size:
            eta = self.discount.eta(TIME_INDEX_HORIZON)
            message = pay_once_message(float(rewards[0]), eta, self._env_time_limit())
            warnings.warn(message, UserWarning, stacklevel=2)
            self._unchecked_from = None

    def _env_time_limit(self) -> int | None:
        """The longest time limit (gymnasium's ``TimeLimit``) of the envs, None where none has one."""
        env = self.env
        if env is None or not env.has_attr("_max_episode_steps"):
            return None
        limits = [int(limit) for limit in env.get_attr("_max_episode_steps") if limit is not None]
        return max(limits) if limits else None

    def _time_indexed_env(self, env: VecEnv) -> VecEnv:
        """``env`` with the elapsed-step feature (``criterion_origin="episode"``)."""
        # (models saved before the option existed counted truncations as "next")
        return with_elapsed_steps(env, self._step_scale, getattr(self, "truncated_elapsed_step", "next"))

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """SB3's ``set_env``; under ``criterion_origin="episode"`` the env gets the elapsed-step feature."""
        if isinstance(env, ElapsedStepVecEnv):
            env = env.venv  # the user's env is checked against the model's (the user's) space
        if getattr(self, "_time_indexed", False) and unwrap_vec_normalize(env) is not None:
            self._time_indexed_env(env)  # refuses VecNormalize before anything is replaced
        super().set_env(env, force_reset)
        if getattr(self, "_time_indexed", False):
            self.env = self._time_indexed_env(self.env)

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | np.ndarray | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, Any]:
        """SB3's ``predict``. Under ``criterion_origin="episode"``, for observations of the user's env (not
        the model's own env, whose observations carry it), ``state`` is the elapsed step of each env:
        None or 0 at an episode's first observation (``episode_start`` True resets it), and the returned
        state is the next one, to pass back at the next call as ``evaluate_policy`` does."""
        if not getattr(self, "_time_indexed", False) or is_time_indexed(observation, self.observation_space):
            return super().predict(observation, state, episode_start, deterministic)
        timed, steps, vectorized = time_indexed_batch(
            observation, self.observation_space, state, episode_start, self._step_scale
        )
        actions, _ = super().predict(timed, None, None, deterministic)
        return (actions if vectorized else actions[0]), steps + 1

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
        rebuilt = ["discount", "_gamma_matrix", "_level_scales", "_delay_weights", "_actor_levels", "_gains"]
        rebuilt += ["_time_indexed", "_step_scale", "_shifted_weights", "_unchecked_from"]
        return [*super()._excluded_save_params(), *rebuilt, "_actor_value_scale", "_update_cache"]
