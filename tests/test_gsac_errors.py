"""Bad GSAC arguments raise a ValueError naming the argument; non-finite losses stop training."""

import gymnasium as gym
import numpy as np
import pytest

from sb3_delayed import GSAC

SMALL = dict(learning_starts=10, batch_size=8, policy_kwargs={"net_arch": [8]}, seed=0)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(delay=-1), "delay"),
        (dict(delay=1.5), "delay"),
        (dict(delay=1, gammas=[0.9]), "gammas"),
        (dict(delay=1, gammas=[0.9, 1.0]), r"gammas\[1\]"),
        (dict(delay=1, gammas=[0.0, 0.9]), r"gammas\[0\]"),
        (dict(delay=1, gammas=[0.9, float("nan")]), r"gammas\[1\]"),
        (dict(delay=1, gamma=1.0), "gamma"),
        (dict(delay=1, gammas=[0.9, 0.8], gamma=0.95), "gamma"),
        (dict(delay=1, delay_weights=[1.0]), "delay_weights"),
        (dict(delay=1, delay_weights=[1.0, float("inf")]), "delay_weights"),
        (dict(delay=1, delay_weights=[0.0, 0.0]), "delay_weights"),
        (dict(delayed_update_ratio=0), "delayed_update_ratio"),
        (dict(n_steps=0), "n_steps"),
        (dict(critic_layout="stacked"), "critic_layout"),
        (dict(normalize_levels="yes"), "normalize_levels"),
        (dict(entropy_scale="per_step"), "entropy_scale"),
        (dict(delay=1, delay_weights=[1.0, -1.0], entropy_scale="mass"), "entropy_scale"),
        (dict(policy_kwargs={"n_levels": 5}), "n_levels"),
    ],
)
def test_bad_arguments(kwargs, name):
    with pytest.raises(ValueError, match=name):
        GSAC("MlpPolicy", "Pendulum-v1", **{**SMALL, **kwargs})


def test_gamma_equal_to_first_discount_is_accepted():
    model = GSAC("MlpPolicy", "Pendulum-v1", delay=1, gammas=[0.9, 0.8], gamma=0.9, **SMALL)
    assert model.gamma == 0.9 and model.gammas == [0.9, 0.8]


def test_action_space_must_be_box():
    with pytest.raises(ValueError, match="Box action space"):
        GSAC("MlpPolicy", "CartPole-v1", **SMALL)
    # SAC raises AssertionError there: callers written for SAC catch GSAC's error too
    with pytest.raises(AssertionError, match="Box action space"):
        GSAC("MlpPolicy", "CartPole-v1", **SMALL)


def test_n_steps_with_dict_observations():
    from stable_baselines3.common.envs import BitFlippingEnv

    with pytest.raises(ValueError, match="n_steps"):
        GSAC("MultiInputPolicy", BitFlippingEnv(n_bits=3, continuous=True), n_steps=3, **SMALL)


class ExplodingReward(gym.Wrapper):
    """Returns a non-finite reward from step ``at`` on."""

    def __init__(self, env, at):
        super().__init__(env)
        self.at, self.steps = at, 0

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        return observation, (np.inf if self.steps >= self.at else reward), terminated, truncated, info


def test_non_finite_loss_names_level_and_step():
    model = GSAC("MlpPolicy", ExplodingReward(gym.make("Pendulum-v1"), at=25), delay=1, **SMALL)
    with pytest.raises(FloatingPointError, match=r"critic loss of level 0 is (inf|nan) at gradient step \d+"):
        model.learn(200)
    # the weights were not updated with the non-finite loss
    assert np.all(np.isfinite(model.policy.parameters_to_vector()))


def test_documented_defaults():
    """The defaults the documentation's option table states are the constructor's."""
    import inspect
    from pathlib import Path

    defaults = {
        name: parameter.default
        for name, parameter in inspect.signature(GSAC.__init__).parameters.items()
        if parameter.default is not inspect.Parameter.empty
    }
    table = (Path(__file__).resolve().parent.parent / "docs" / "gsac.md").read_text()
    names = ("entropy_scale", "critic_layout", "normalize_levels", "delay", "n_steps", "fast_update")
    for name in (*names, "compile_update", "flush_denormals", "matmul_precision"):
        value = defaults[name]
        shown = f'`"{value}"`' if isinstance(value, str) else f"`{value}`"
        assert f"| `{name}` | {shown} |" in table, (name, shown)
    assert defaults["entropy_scale"] == "mass" and defaults["ent_coef"] == "auto"


def test_readme_states_the_defaults():
    """The README's sentence on GSAC's defaults names what ``GSAC("MlpPolicy", env)`` builds."""
    from pathlib import Path

    model = GSAC("MlpPolicy", "Pendulum-v1")
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    (sentence,) = [p for p in readme.split("\n\n") if p.startswith("The defaults are SAC's")]
    sentence = " ".join(sentence.split())
    assert f"`delay={model.delay}`" in sentence
    assert f"`gammas=[{', '.join(str(g) for g in model.gammas)}]`" in sentence
    assert f'`entropy_scale="{model.entropy_scale}"`' in sentence and model.ent_coef == "auto"
    assert f"`delay_weights=[{', '.join(f'{w:g}' for w in model.delay_weights)}]`" in sentence
    assert model.policy_kwargs.get("net_arch") is None  # SB3's (256, 256)
    assert "(256, 256) networks" in sentence


def test_default_delay_weights_put_ten_times_level_0s_mass_on_the_last_level():
    from sb3_delayed import DelayedDiscount
    from sb3_delayed.gsac import default_delay_weights

    assert default_delay_weights([0.99]) == [1.0]  # delay 0: SAC
    assert default_delay_weights([0.99, 0.99]) == [1.0, 0.1]  # Phi_0 + 0.1 Phi_1
    assert default_delay_weights([0.99, 0.98]) == [1.0, 0.2]
    weights = default_delay_weights([0.99, 0.9, 0.8])
    assert weights[:2] == [1.0, 0.0]
    masses = [DelayedDiscount([0.99, 0.9, 0.8][: d + 1], [0.0] * d + [1.0]).mass() for d in range(3)]
    np.testing.assert_allclose(weights[2] * masses[2], 10.0 * masses[0], rtol=1e-10)
    with pytest.raises(ValueError, match="gammas"):
        default_delay_weights([0.99, 1.0])


def test_gsac_defaults_to_default_delay_weights_and_keeps_explicit_ones():
    from sb3_delayed.gsac import default_delay_weights

    assert GSAC("MlpPolicy", "Pendulum-v1").delay_weights == [1.0, 0.1]
    assert GSAC("MlpPolicy", "Pendulum-v1", delay=0).delay_weights == [1.0]
    model = GSAC("MlpPolicy", "Pendulum-v1", delay=2, gammas=[0.99, 0.95, 0.9])
    assert model.delay_weights == default_delay_weights([0.99, 0.95, 0.9])
    paper = GSAC("MlpPolicy", "Pendulum-v1", delay_weights=[0.0, 1.0])
    assert paper.delay_weights == [0.0, 1.0] and paper._actor_levels == [1]
