"""GSAC's update gives the losses and updated weights of the straightforward step (the oracle).

The oracle is ``tests/reference_update.py`` (SB3 SAC's ``train`` with D+1 levels, written plainly); both
runs start from the same weights, buffer and random state, so they draw the same batches and noise.
Tolerances as in the delay-0 = SAC test. The compiled update is checked on fewer cases (compiling
takes a few seconds per model).
"""

import copy

import numpy as np
import pytest
import torch as th
from reference_update import reference_train
from stable_baselines3 import HerReplayBuffer
from stable_baselines3.common.envs import BitFlippingEnv
from stable_baselines3.common.logger import Logger
from stable_baselines3.sac.policies import Actor

from sb3_delayed import GSAC
from sb3_delayed.gsac.policies import GSACPolicy
from sb3_delayed.gsac.precision import cpu_supports_bf16, denormals_flushed, flushing_denormals
from sb3_delayed.gsac.update_ops import ForeachPolyak, TensorReplaySampler, squashed_gaussian

NET = {"net_arch": [32, 32]}
# the oracle tests plant terminations in Pendulum's buffer, paid with its negative rewards: GSAC's warning
# about paid terminations under a rising criterion is right there, and not what these tests look at
pytestmark = pytest.mark.filterwarnings("ignore:GSAC. an episode ended by termination")
LOG_KEYS = ("train/critic_loss", "train/actor_loss", "train/ent_coef")


class ClampedActor(Actor):
    """A custom actor class: SAC's, with its Gaussian means clamped (another forward than SB3's)."""

    def get_action_dist_params(self, obs):
        mean_actions, log_std, kwargs = super().get_action_dist_params(obs)
        return mean_actions.clamp(-1.5, 1.5), log_std, kwargs


class ClampedActorPolicy(GSACPolicy):
    def make_actor(self, features_extractor=None):
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return ClampedActor(**actor_kwargs).to(self.device)


def make_model(compile_update: bool = False, n_steps: int = 1, env="Pendulum-v1", **kwargs) -> GSAC:
    policy = kwargs.pop("policy", "MlpPolicy")
    model = GSAC(
        policy,
        env,
        learning_starts=10_000,
        batch_size=64,
        policy_kwargs=NET,
        seed=5,
        n_steps=n_steps,
        compile_update=compile_update,
        **kwargs,
    )
    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def paired_models(compile_update: bool = False, n_steps: int = 1, **kwargs) -> tuple[GSAC, GSAC]:
    """A model with a filled buffer for the oracle, and one with the same weights and buffer for ``train``."""
    her = kwargs.get("replay_buffer_class") is HerReplayBuffer
    if her:
        kwargs = {**kwargs, "env": BitFlippingEnv(n_bits=4, continuous=True, max_steps=4)}
        kwargs["policy"] = "MultiInputPolicy"
    reference = make_model(n_steps=n_steps, **copy.copy(kwargs))
    reference.learn(400)  # fills the buffer; no update (learning_starts not reached)
    buffer = reference.replay_buffer
    if not her:
        buffer.dones[[9, 60, 61, 200], 0] = 1.0  # Pendulum never terminates: plant terminations
    if her:
        kwargs["env"] = BitFlippingEnv(n_bits=4, continuous=True, max_steps=4)
    library = make_model(compile_update, n_steps=n_steps, **kwargs)
    library.policy.load_state_dict(reference.policy.state_dict())
    library.replay_buffer = copy.deepcopy(buffer)
    if her:
        library.replay_buffer.set_env(library.get_env())
    with th.no_grad():
        if reference.log_ent_coef is not None:
            library.log_ent_coef.copy_(reference.log_ent_coef)
    return reference, library


def train_both(reference: GSAC, library: GSAC, gradient_steps: int = 3, calls: int = 2) -> list[dict]:
    logged = []
    for model in (reference, library):
        np.random.seed(17)
        th.manual_seed(17)
        values = []
        for _ in range(calls):
            if model is reference:
                reference_train(model, gradient_steps=gradient_steps, batch_size=64)
            else:
                model.train(gradient_steps=gradient_steps, batch_size=64)
            values.append(dict(model.logger.name_to_value))
        logged.append(values)
    return logged


def assert_same(reference: GSAC, library: GSAC, logged: list[dict]) -> None:
    n_levels = reference.delay + 1
    keys = [
        *LOG_KEYS,
        *(f"train/critic_loss_{d}" for d in range(n_levels)),
        *(f"train/q_{d}" for d in range(n_levels)),
    ]
    if reference.ent_coef_optimizer is not None:
        keys.append("train/ent_coef_loss")
    for reference_values, library_values in zip(*logged, strict=True):
        for key in keys:
            assert library_values[key] == pytest.approx(reference_values[key], rel=1e-5, abs=1e-6), key
    assert library._n_updates == reference._n_updates
    for module in ("actor", "critic", "critic_target"):
        expected = getattr(reference, module).state_dict()
        for name, actual in getattr(library, module).state_dict().items():
            th.testing.assert_close(actual, expected[name], rtol=1e-5, atol=1e-6, msg=f"{module}.{name}")
    # optimizer moments too (the next updates depend on them)
    for optimizer in ("actor", "critic"):
        expected = getattr(reference, optimizer).optimizer.state_dict()["state"]
        actual = getattr(library, optimizer).optimizer.state_dict()["state"]
        for index, moments in expected.items():
            for key, value in moments.items():
                th.testing.assert_close(actual[index][key], value, rtol=1e-5, atol=1e-6)
    if reference.log_ent_coef is not None:
        th.testing.assert_close(library.log_ent_coef, reference.log_ent_coef, rtol=1e-5, atol=1e-6)


CASES = [
    dict(delay=0, critic_layout="separate"),
    dict(delay=0, critic_layout="shared", ent_coef=0.2),
    dict(delay=1, critic_layout="separate"),
    dict(delay=1, critic_layout="shared"),
    dict(delay=2, critic_layout="separate", delay_weights=[0.5, -0.25, 1.0]),
    dict(delay=2, critic_layout="shared", entropy_scale="mass", ent_coef="auto_0.3"),
    dict(delay=2, critic_layout="separate", delayed_update_ratio=2),
    dict(delay=1, critic_layout="shared", n_steps=3),
    dict(
        delay=1,
        critic_layout="separate",
        optimize_memory_usage=True,
        replay_buffer_kwargs={"handle_timeout_termination": False},
    ),
    dict(delay=0, critic_layout="separate", use_sde=True),
    dict(delay=1, critic_layout="shared", use_sde=True),
    dict(delay=2, critic_layout="separate", use_sde=True, delayed_update_ratio=2),
    dict(delay=1, critic_layout="separate", policy=ClampedActorPolicy),
    dict(delay=1, critic_layout="separate", replay_buffer_class=HerReplayBuffer),
    dict(delay=2, critic_layout="shared", replay_buffer_class=HerReplayBuffer, use_sde=True),
    dict(delay=1, critic_layout="separate", criterion_origin="episode"),
    dict(delay=2, critic_layout="shared", n_steps=3, criterion_origin="episode", delay_weights=[0, 0, 1]),
    dict(delay=1, critic_layout="shared", use_sde=True, criterion_origin="episode"),
    dict(delay=1, critic_layout="separate", replay_buffer_class=HerReplayBuffer, criterion_origin="episode"),
]


def case_id(options: dict) -> str:
    named = {k: getattr(v, "__name__", v) for k, v in options.items()}
    return "-".join(f"{k}={v}" for k, v in named.items())


@pytest.mark.parametrize("options", CASES, ids=case_id)
def test_update_equals_the_oracle(options):
    reference, library = paired_models(**options)
    logged = train_both(reference, library)
    assert_same(reference, library, logged)


@pytest.mark.compile
@pytest.mark.parametrize(
    "options",
    [
        dict(delay=0, critic_layout="separate"),
        dict(delay=1, critic_layout="shared"),
        dict(delay=2, critic_layout="separate", ent_coef=0.1),
    ],
    ids=["d0-separate", "d1-shared", "d2-separate"],
)
def test_compiled_update_equals_the_oracle(options):
    reference, library = paired_models(compile_update=True, **options)
    logged = train_both(reference, library, gradient_steps=2, calls=2)
    assert_same(reference, library, logged)


def test_update_learns_and_saves(tmp_path):
    model = GSAC(
        "MlpPolicy", "Pendulum-v1", delay=1, learning_starts=50, batch_size=32, policy_kwargs=NET, seed=0
    )
    model.learn(120)
    assert not model.compile_update
    model.save(tmp_path / "model")
    loaded = GSAC.load(tmp_path / "model")
    assert "_update_cache" not in vars(loaded)
    loaded.set_env(model.get_env())
    loaded.learn(60, reset_num_timesteps=False)


def test_squashed_gaussian_is_sb3s_distribution():
    from stable_baselines3.common.distributions import SquashedDiagGaussianDistribution

    mean = th.randn(50, 3, requires_grad=True)
    log_std = th.randn(50, 3).clamp(-5, 1).requires_grad_(True)
    th.manual_seed(0)
    expected_actions, expected_log_prob = SquashedDiagGaussianDistribution(3).log_prob_from_params(
        mean, log_std
    )
    th.manual_seed(0)
    actions, log_prob = squashed_gaussian(mean, log_std)
    th.testing.assert_close(actions, expected_actions, rtol=0, atol=0)
    th.testing.assert_close(log_prob, expected_log_prob, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("optimize_memory_usage", [False, True])
def test_tensor_sampler_draws_the_buffers_batch(optimize_memory_usage):
    model = GSAC(
        "MlpPolicy",
        "Pendulum-v1",
        delay=0,
        buffer_size=300,
        learning_starts=10_000,
        policy_kwargs=NET,
        optimize_memory_usage=optimize_memory_usage,
        replay_buffer_kwargs={"handle_timeout_termination": not optimize_memory_usage},
    )
    model.learn(450)  # wraps around: the buffer is full
    buffer = model.replay_buffer
    buffer.dones[[3, 40], 0] = 1.0
    buffer.timeouts[[40], 0] = 1.0
    sampler = TensorReplaySampler(buffer)
    np.random.seed(3)
    expected = buffer.sample(64)
    np.random.seed(3)
    actual = sampler.sample(64)
    for field, value in zip(expected._fields, expected, strict=True):
        if value is not None:
            th.testing.assert_close(getattr(actual, field), value, rtol=0, atol=0, msg=field)


def test_foreach_polyak_is_sb3s_polyak_update():
    from stable_baselines3.common.utils import polyak_update

    params = [th.randn(5, 4), th.randn(7)]
    targets = [th.randn(5, 4), th.randn(7)]
    expected = [target.clone() for target in targets]
    polyak_update(params, expected, 0.05)
    ForeachPolyak(params, targets)(0.05)
    for actual, value in zip(targets, expected, strict=True):
        th.testing.assert_close(actual, value, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize(
    "name, value", [("fast_update", 1), ("compile_update", "yes"), ("flush_denormals", None)]
)
def test_bad_update_options(name, value):
    with pytest.raises(ValueError, match=name):
        GSAC("MlpPolicy", "Pendulum-v1", **{name: value})


def test_compile_needs_the_tanh_gaussian_actor():
    with pytest.raises(ValueError, match="compile_update"):
        GSAC("MlpPolicy", "Pendulum-v1", use_sde=True, compile_update=True)


@pytest.mark.parametrize("fast_update", [True, False])
def test_fast_update_is_a_deprecated_no_op(fast_update):
    with pytest.warns(FutureWarning, match="fast_update is deprecated"):
        model = GSAC("MlpPolicy", "Pendulum-v1", policy_kwargs=NET, fast_update=fast_update)
    assert not hasattr(model, "fast_update")


@pytest.mark.parametrize("deterministic", [False, True])
def test_light_predict_is_the_actors_action(deterministic):
    model = GSAC("MlpPolicy", "Pendulum-v1", delay=1, policy_kwargs=NET, seed=2)
    observations = th.randn(7, 3)
    th.manual_seed(4)
    expected = model.actor(observations, deterministic=deterministic)
    th.manual_seed(4)
    actual = model.policy._predict(observations, deterministic=deterministic)
    th.testing.assert_close(actual, expected, rtol=0, atol=0)


def test_set_training_mode_still_switches():
    model = GSAC("MlpPolicy", "Pendulum-v1", delay=1, policy_kwargs=NET)
    for mode in (False, False, True, True, False):
        model.policy.set_training_mode(mode)
        assert all(module.training == mode for module in model.actor.modules())
        assert all(module.training == mode for module in model.critic.modules())


@pytest.mark.parametrize("flush_denormals", [True, False])
def test_train_flushes_denormals_and_restores_the_setting(flush_denormals, monkeypatch):
    model = GSAC(
        "MlpPolicy",
        "Pendulum-v1",
        delay=1,
        learning_starts=50,
        batch_size=32,
        policy_kwargs=NET,
        flush_denormals=flush_denormals,
    )
    seen = []
    step = model.critic.optimizer.step
    monkeypatch.setattr(
        model.critic.optimizer, "step", lambda: (seen.append(flushing_denormals()), step())[1]
    )
    assert not flushing_denormals()
    model.learn(60)
    assert seen and all(flag == flush_denormals for flag in seen)
    assert not flushing_denormals()


def test_denormals_flushed_keeps_a_callers_setting():
    th.set_flush_denormal(True)
    try:
        with denormals_flushed():
            assert flushing_denormals()
        assert flushing_denormals()
    finally:
        th.set_flush_denormal(False)
    with denormals_flushed(False):
        assert not flushing_denormals()


def test_update_state_follows_a_replaced_buffer():
    model = GSAC("MlpPolicy", "Pendulum-v1", delay=0, learning_starts=40, batch_size=16, policy_kwargs=NET)
    model.learn(50)
    first = model._update_state()["sampler"]
    assert first.buffer is model.replay_buffer
    model.replay_buffer = copy.deepcopy(model.replay_buffer)
    model.train(gradient_steps=1, batch_size=16)
    assert model._update_state()["sampler"].buffer is model.replay_buffer


@pytest.mark.skipif(not cpu_supports_bf16(), reason="this CPU has no bfloat16 instructions")
@pytest.mark.parametrize(
    "options",
    [
        dict(delay=0, critic_layout="separate"),
        dict(delay=1, critic_layout="shared"),
        dict(delay=2, critic_layout="separate"),
    ],
    ids=["d0-separate", "d1-shared", "d2-separate"],
)
def test_update_equals_the_oracle_with_bf16_products(options):
    # both steps round the same float32 operands to bfloat16: they agree as closely as in float32
    reference, library = paired_models(matmul_precision="bf16", **options)
    logged = train_both(reference, library)
    assert_same(reference, library, logged)
