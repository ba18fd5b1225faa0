"""TabularMDP validation, exact level evaluation and the exact metrics, against direct computations."""

import numpy as np
import pytest
import scipy.sparse as sp
from random_mdps import random_transitions

from sb3_delayed import DelayedDiscount
from sb3_delayed.tabular import (
    FunctionalGraph,
    TabularMDP,
    average_reward,
    evaluate_levels,
    evaluate_state_levels,
    success_rate,
    weighted_return,
)


def random_mdp(seed, n_states=6, n_actions=3, deterministic=False):
    rng = np.random.default_rng(seed)
    transitions = random_transitions(rng, n_states, n_actions, deterministic)
    rewards = rng.normal(size=(n_states, n_actions))
    initial = rng.random(n_states)
    return TabularMDP(transitions, rewards, initial / initial.sum())


def state_distributions(mdp, policy, horizon):
    """mu_t(s, a) = P(s_t = s, a_t = a) for t < horizon, from each start state: (S0, T, S, A)."""
    n, k = mdp.n_states, mdp.n_actions
    pi = np.zeros((n, k))
    if policy.ndim == 1:
        pi[np.arange(n), policy] = 1.0
    else:
        pi = policy
    dense = mdp.transitions.toarray().reshape(n, k, n)
    out = np.zeros((n, horizon, n, k))
    for start in range(n):
        mu = np.zeros(n)
        mu[start] = 1.0
        for t in range(horizon):
            out[start, t] = mu[:, None] * pi
            mu = np.einsum("sa,sap->p", out[start, t], dense)
    return out


# ---------------------------------------------------------------------------- construction


def test_dense_and_sparse_transitions_agree():
    mdp = random_mdp(0)
    dense = mdp.transitions.toarray().reshape(6, 3, 6)
    again = TabularMDP(sp.csr_matrix(dense.reshape(18, 6)), mdp.rewards)
    np.testing.assert_array_equal(again.transitions.toarray(), mdp.transitions.toarray())
    assert again.n_states == 6 and again.n_actions == 3
    np.testing.assert_allclose(again.initial, np.full(6, 1 / 6))
    assert not again.is_deterministic
    assert random_mdp(1, deterministic=True).is_deterministic


def test_bad_mdps_raise():
    good = np.full((3, 2, 3), 1 / 3)
    rewards = np.zeros((3, 2))
    with pytest.raises(ValueError, match="rewards must have shape"):
        TabularMDP(good, np.zeros(3))
    with pytest.raises(ValueError, match=r"rewards\[1, 0\]"):
        TabularMDP(good, np.array([[0, 0], [np.inf, 0], [0, 0]]))
    with pytest.raises(ValueError, match="dense transitions must have shape"):
        TabularMDP(np.full((3, 3, 3), 1 / 3), rewards)
    with pytest.raises(ValueError, match="sparse transitions must have shape"):
        TabularMDP(sp.csr_matrix(np.full((3, 3), 1 / 3)), rewards)
    bad = good.copy()
    bad[2, 1] = [0.5, 0.2, 0.2]
    with pytest.raises(ValueError, match="state 2, action 1 sums to"):
        TabularMDP(bad, rewards)
    bad = good.copy()
    bad[1, 0] = [1.5, -0.5, 0.0]
    with pytest.raises(ValueError, match="state 1, action 0 holds a negative"):
        TabularMDP(bad, rewards)
    bad = good.copy()
    bad[0, 1, 0] = np.nan
    with pytest.raises(ValueError, match="state 0, action 1 holds a value that is not finite"):
        TabularMDP(bad, rewards)
    with pytest.raises(ValueError, match="state 0, action 1 holds a negative"):
        TabularMDP(sp.csr_matrix(np.where(np.arange(6)[:, None] == 1, [[2.0, -1.0, 0.0]], 1 / 3)), rewards)
    with pytest.raises(ValueError, match="initial must have shape"):
        TabularMDP(good, rewards, initial=np.ones(2) / 2)
    with pytest.raises(ValueError, match="initial.*sums to"):
        TabularMDP(good, rewards, initial=np.ones(3))
    mdp = TabularMDP(good, rewards)
    with pytest.raises(ValueError, match=r"policy\[1\] = 2 is not an action"):
        mdp.policy_rewards(np.array([0, 2, 1]))
    with pytest.raises(ValueError, match="policy must have shape"):
        mdp.policy_rewards(np.array([0, 1]))
    with pytest.raises(ValueError, match="policy: the row of state 0 sums to"):
        mdp.policy_matrix(np.ones((3, 2)))
    with pytest.raises(ValueError, match="successors is defined only"):
        _ = mdp.successors


def test_policy_matrix_and_rewards():
    mdp = random_mdp(2)
    dense = mdp.transitions.toarray().reshape(6, 3, 6)
    policy = np.array([0, 1, 2, 2, 1, 0])
    np.testing.assert_allclose(mdp.policy_matrix(policy).toarray(), dense[np.arange(6), policy])
    np.testing.assert_allclose(mdp.policy_rewards(policy), mdp.rewards[np.arange(6), policy])
    stochastic = np.random.default_rng(0).dirichlet(np.ones(3), size=6)
    np.testing.assert_allclose(
        mdp.policy_matrix(stochastic).toarray(), np.einsum("sa,sap->sp", stochastic, dense)
    )
    np.testing.assert_allclose(mdp.policy_rewards(stochastic), (stochastic * mdp.rewards).sum(axis=1))


# ---------------------------------------------------------------------------- evaluation


@pytest.mark.parametrize("deterministic", [False, True])
@pytest.mark.parametrize("stochastic_policy", [False, True])
def test_level_values_match_truncated_sums(deterministic, stochastic_policy):
    """Q_d(s, a) = sum_t Phi_d(t) E[r_t | s, a], the sum truncated where Phi_d(t) < 1e-13."""
    mdp = random_mdp(3, deterministic=deterministic)
    discount = DelayedDiscount([0.7, 0.6, 0.75])
    rng = np.random.default_rng(1)
    policy = rng.dirichlet(np.ones(3), size=6) if stochastic_policy else rng.integers(3, size=6)
    horizon = 400
    phi = discount.phi(horizon)
    q_values = evaluate_levels(mdp, discount, policy)
    assert q_values.shape == (3, 6, 3)
    # start with (s, a): the first step is forced, then the policy: E[r_t] from the distributions
    dense = mdp.transitions.toarray().reshape(6, 3, 6)
    later = state_distributions(mdp, policy, horizon - 1)  # from each next state
    expected_rewards_from = np.einsum("ztsa,sa->zt", later, mdp.rewards)  # (S, T-1)
    for s in range(6):
        for a in range(3):
            rewards_t = np.concatenate([[mdp.rewards[s, a]], dense[s, a] @ expected_rewards_from])
            np.testing.assert_allclose(q_values[:, s, a], phi @ rewards_t, rtol=1e-10, atol=1e-10)
    state_values = evaluate_state_levels(mdp, discount, policy)
    if stochastic_policy:
        np.testing.assert_allclose(state_values, np.einsum("dsa,sa->ds", q_values, policy), rtol=1e-12)
    else:
        np.testing.assert_allclose(state_values, q_values[:, np.arange(6), policy], rtol=1e-12)


@pytest.mark.parametrize("gamma", [0.5, 0.99, 0.999999])
def test_functional_graph_solve_matches_dense_solve(gamma):
    rng = np.random.default_rng(4)
    for n_states in (1, 2, 7, 60):
        next_state = rng.integers(n_states, size=n_states)
        rhs = rng.normal(size=n_states)
        graph = FunctionalGraph(next_state)
        matrix = np.eye(n_states)
        matrix[np.arange(n_states), next_state] -= gamma
        expected = np.linalg.solve(matrix, rhs)
        np.testing.assert_allclose(
            graph.solve(rhs, gamma), expected, rtol=1e-8, atol=1e-9 * np.abs(expected).max()
        )
        # structure: steps = cycle length on cycles, depth above the cycle on trees
        for s in range(n_states):
            path = [s]
            while path.count(path[-1]) < 2:
                path.append(int(next_state[path[-1]]))
            first_repeat = path.index(path[-1])
            on_cycle = first_repeat == 0
            assert graph.on_cycle[s] == on_cycle
            assert graph.steps[s] == (len(path) - 1 if on_cycle else first_repeat)


@pytest.mark.parametrize("gammas", [[0.9, 0.8, 0.95], [0.999] * 4, [1 - 1e-6] * 3])
def test_graph_and_sparse_evaluations_agree(gammas):
    discount = DelayedDiscount(gammas)
    for seed in range(3):
        mdp = random_mdp(10 + seed, n_states=40, n_actions=2, deterministic=True)
        policy = np.random.default_rng(seed).integers(2, size=40)
        graph = evaluate_levels(mdp, discount, policy, method="graph")
        sparse = evaluate_levels(mdp, discount, policy, method="sparse")
        for level_graph, level_sparse in zip(graph, sparse, strict=True):
            scale = np.abs(level_sparse).max()
            np.testing.assert_allclose(level_graph, level_sparse, rtol=1e-7, atol=1e-9 * scale)


def test_method_and_overflow_errors():
    mdp = random_mdp(5)
    with pytest.raises(ValueError, match="method='graph' needs a deterministic MDP"):
        evaluate_levels(mdp, DelayedDiscount([0.9]), np.zeros(6, dtype=int), method="graph")
    with pytest.raises(ValueError, match="method must be"):
        evaluate_levels(mdp, DelayedDiscount([0.9]), np.zeros(6, dtype=int), method="lu")
    with pytest.raises(OverflowError, match="overflow float64"):
        evaluate_levels(mdp, DelayedDiscount([1 - 1e-14] * 25), np.zeros(6, dtype=int))


# ---------------------------------------------------------------------------- metrics


def test_weighted_return_and_average_reward_of_schedules():
    mdp = random_mdp(6)
    discount = DelayedDiscount([0.9, 0.8], weights=[0.5, 1.0])
    rng = np.random.default_rng(2)
    schedule = rng.integers(3, size=(4, 6))
    tail = rng.integers(3, size=6)
    horizon = 12
    eta = discount.eta(horizon)
    # forward: follow schedule[t] for t < 4, then the tail, from each start state
    per_state = np.zeros(6)
    averages = np.zeros(6)
    dense = mdp.transitions.toarray().reshape(6, 3, 6)
    for start in range(6):
        mu = np.zeros(6)
        mu[start] = 1.0
        for t in range(horizon):
            actions = schedule[t] if t < 4 else tail
            expected_reward = mu @ mdp.rewards[np.arange(6), actions]
            per_state[start] += eta[t] * expected_reward
            averages[start] += expected_reward / horizon
            mu = mu @ dense[np.arange(6), actions]
    np.testing.assert_allclose(
        weighted_return(mdp, discount, schedule, horizon, tail_policy=tail, per_state=True),
        per_state,
        rtol=1e-12,
    )
    assert weighted_return(mdp, discount, schedule, horizon, tail_policy=tail) == pytest.approx(
        mdp.initial @ per_state, rel=1e-12
    )
    uniform = np.full(6, 1 / 6)
    assert average_reward(mdp, schedule, horizon, tail_policy=tail, initial=uniform) == pytest.approx(
        averages.mean(), rel=1e-12
    )
    # a stationary policy is a schedule of one step followed by itself
    assert weighted_return(mdp, discount, tail, horizon) == pytest.approx(
        weighted_return(mdp, discount, tail[None, :], horizon), rel=1e-14
    )
    # long horizon: the weighted return tends to the exact level values
    long_run = weighted_return(mdp, discount, tail, 600, per_state=True)
    levels = evaluate_state_levels(mdp, discount, tail)
    np.testing.assert_allclose(long_run, discount.weights @ levels, rtol=1e-10)
    with pytest.raises(ValueError, match="horizon"):
        average_reward(mdp, tail, 0)
    with pytest.raises(ValueError, match="horizon"):
        weighted_return(mdp, discount, tail, -3)


def test_success_rate_against_walking_the_policy():
    rng = np.random.default_rng(7)
    for seed in range(3):
        mdp = random_mdp(20 + seed, n_states=30, n_actions=2, deterministic=True)
        policy = rng.integers(2, size=30)
        goals = np.array([3, 17])
        successors = mdp.successors
        for horizon in (None, 0, 1, 5):
            steps = 30 if horizon is None else horizon
            expected = np.zeros(30, dtype=bool)
            for start in range(30):
                state = start
                for _ in range(steps + 1):
                    if state in goals:
                        expected[start] = True
                        break
                    state = successors[state, policy[state]]
            mask = success_rate(mdp, policy, goals, horizon=horizon, per_state=True)
            np.testing.assert_array_equal(mask, expected)
            assert success_rate(mdp, policy, goals, horizon=horizon) == pytest.approx(expected.mean())
    with pytest.raises(ValueError, match="goal_states"):
        success_rate(mdp, policy, [])
    with pytest.raises(ValueError, match="deterministic policy"):
        success_rate(mdp, np.full((30, 2), 0.5), [1])


def test_success_probability_in_a_stochastic_mdp():
    # a chain 0 -> 1 -> 2 (goal) that slips back to 0 with probability 0.5
    transitions = np.zeros((3, 1, 3))
    transitions[0, 0, 1] = 1.0
    transitions[1, 0] = [0.5, 0.0, 0.5]
    transitions[2, 0, 2] = 1.0
    mdp = TabularMDP(transitions, np.zeros((3, 1)))
    probabilities = success_rate(mdp, np.zeros(3, dtype=int), [2], horizon=4, per_state=True)
    # from 0: reach 2 at step 2 (1/2) or step 4 (1/4); from 1: step 1 (1/2) or step 3 (1/4)
    np.testing.assert_allclose(probabilities, [0.75, 0.75, 1.0])
