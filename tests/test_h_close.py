"""HCloseControl against brute-force backward induction with the exact weights eta(t)."""

import warnings

import numpy as np
import pytest

from sb3_delayed import DelayedDiscount
from sb3_delayed.tabular import (
    HCloseControl,
    TabularMDP,
    evaluate_state_levels,
    geometric_optimal_policy,
    weighted_return,
)


def random_mdp(seed, n_states=7, n_actions=3):
    rng = np.random.default_rng(seed)
    transitions = rng.random((n_states, n_actions, n_states)) ** 4
    transitions /= transitions.sum(axis=2, keepdims=True)
    return TabularMDP(transitions, rng.normal(size=(n_states, n_actions)))


def brute_force_optimal_control(mdp, discount, horizon):
    """max over action sequences of E[sum_{t<horizon} eta(t) r_t]: W_t = max_a eta(t) r + P W_{t+1}."""
    dense = mdp.transitions.toarray().reshape(mdp.n_states, mdp.n_actions, mdp.n_states)
    eta = discount.eta(horizon)
    values = np.zeros(mdp.n_states)
    for t in range(horizon - 1, -1, -1):
        q_values = eta[t] * mdp.rewards + dense @ values
        values = q_values.max(axis=1)
    return values, q_values.argmax(axis=1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_long_horizon_matches_brute_force(seed):
    mdp = random_mdp(seed)
    discount = DelayedDiscount([0.9, 0.8, 0.7])
    optimal_value, first_actions = brute_force_optimal_control(mdp, discount, 900)
    for tail in ("exact", "scaled"):
        result = HCloseControl(mdp, discount, horizon=150, tail=tail).solve()
        assert result.policies.shape == (151, 7) and result.tail_policy.shape == (7,)
        np.testing.assert_allclose(result.value, optimal_value, rtol=1e-8, atol=1e-10)
        np.testing.assert_array_equal(result.policies[0], first_actions)


def test_exact_tail_value_is_the_return_of_the_schedule():
    mdp = random_mdp(3)
    discount = DelayedDiscount([0.9, 0.85, 0.6], weights=[0.2, -0.3, 1.0])
    optimal_value, _ = brute_force_optimal_control(mdp, discount, 900)
    previous_gap = np.inf
    for horizon in (0, 3, 10, 40):
        result = HCloseControl(mdp, discount, horizon=horizon).solve()
        followed = weighted_return(
            mdp, discount, result.policies, 900, tail_policy=result.tail_policy, per_state=True
        )
        np.testing.assert_allclose(result.value, followed, rtol=1e-9, atol=1e-10)
        # a lower bound of the optimal control that tightens with the horizon
        assert np.all(result.value <= optimal_value + 1e-9)
        gap = np.max(optimal_value - result.value)
        assert gap <= previous_gap + 1e-12
        previous_gap = gap
        np.testing.assert_allclose(
            result.step_weights, discount.eta(horizon + 1), rtol=1e-12
        )  # <1, Gamma^t w> = eta(t)
    assert previous_gap < 1e-8


def test_scaled_tail_is_the_papers_formula():
    mdp = random_mdp(4)
    discount = DelayedDiscount([0.9, 0.7])
    horizon = 2
    result = HCloseControl(mdp, discount, horizon=horizon, tail="scaled").solve()
    # by hand: V_3 = ||Gamma^3 w||_1 V*_{gamma_0}, then three steps of backward induction
    pi_star = geometric_optimal_policy(mdp, 0.9)
    values = (
        np.abs(discount.gamma_power(3) @ discount.weights).sum()
        * evaluate_state_levels(mdp, DelayedDiscount([0.9]), pi_star)[0]
    )
    dense = mdp.transitions.toarray().reshape(7, 3, 7)
    for t in range(horizon, -1, -1):
        q_values = discount.eta(horizon + 1)[t] * mdp.rewards + dense @ values
        np.testing.assert_array_equal(result.policies[t], q_values.argmax(axis=1))
        values = q_values.max(axis=1)
    np.testing.assert_allclose(result.value, values, rtol=1e-12)
    np.testing.assert_array_equal(result.tail_policy, pi_star)


def test_geometric_criterion_is_stationary():
    mdp = random_mdp(5)
    result = HCloseControl(mdp, DelayedDiscount([0.9]), horizon=5).solve()
    pi_star = geometric_optimal_policy(mdp, 0.9)
    np.testing.assert_array_equal(result.policies, np.tile(pi_star, (6, 1)))
    np.testing.assert_allclose(
        result.value, evaluate_state_levels(mdp, DelayedDiscount([0.9]), pi_star)[0], rtol=1e-10
    )


def test_warnings_not_errors():
    mdp = random_mdp(6)
    with pytest.warns(UserWarning, match="not diagonalisable"):
        equal = HCloseControl(mdp, DelayedDiscount([0.9, 0.9, 0.9]), horizon=100)
    optimal_value, _ = brute_force_optimal_control(mdp, DelayedDiscount([0.9, 0.9, 0.9]), 1500)
    np.testing.assert_allclose(equal.solve().value, optimal_value, rtol=1e-6)
    with pytest.warns(UserWarning, match="gamma_0 is not the largest"):
        HCloseControl(mdp, DelayedDiscount([0.8, 0.9]), horizon=3, tail="scaled").solve()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        HCloseControl(mdp, DelayedDiscount([0.9, 0.8]), horizon=3, tail="scaled").solve()


def test_bad_arguments_raise():
    mdp = random_mdp(7)
    discount = DelayedDiscount([0.9, 0.8])
    with pytest.raises(ValueError, match="horizon"):
        HCloseControl(mdp, discount, horizon=-1)
    with pytest.raises(ValueError, match="horizon"):
        HCloseControl(mdp, discount, horizon=2.5)
    with pytest.raises(ValueError, match="tail must be"):
        HCloseControl(mdp, discount, horizon=3, tail="paper")
    with pytest.raises(ValueError, match="discount must be a DelayedDiscount"):
        HCloseControl(mdp, 0.9, horizon=3)
    with pytest.raises(ValueError, match="rtol"):
        HCloseControl(mdp, discount, horizon=3, rtol=np.nan)
