"""DelayedPolicyIteration: D = 0 against value iteration and pymdptoolbox, fixed points, cycles."""

import warnings

import numpy as np
import pytest
from random_mdps import random_transitions

from sb3_delayed import DelayedDiscount
from sb3_delayed.tabular import DelayedPolicyIteration, TabularMDP, evaluate_levels, geometric_optimal_policy


def random_mdp(seed, n_states=8, n_actions=3, deterministic=False):
    rng = np.random.default_rng(seed)
    transitions = random_transitions(rng, n_states, n_actions, deterministic)
    return TabularMDP(transitions, rng.normal(size=(n_states, n_actions)))


def value_iteration(mdp, gamma, sweeps=2000):
    dense = mdp.transitions.toarray().reshape(mdp.n_states, mdp.n_actions, mdp.n_states)
    values = np.zeros(mdp.n_states)
    for _ in range(sweeps):
        q_values = mdp.rewards + gamma * dense @ values
        values = q_values.max(axis=1)
    return q_values


def greedy_step(mdp, discount, policy):
    """One greedy step computed from the sparse evaluation (ties keep the current action)."""
    q_eta = np.tensordot(discount.weights, evaluate_levels(mdp, discount, policy, method="sparse"), axes=1)
    rows = np.arange(mdp.n_states)
    best = q_eta.argmax(axis=1)
    gain = q_eta[rows, best] - q_eta[rows, policy]
    return np.where(gain > 1e-9 * np.abs(q_eta).max(axis=1), best, policy)


@pytest.mark.parametrize("deterministic", [False, True])
def test_geometric_policy_iteration_matches_value_iteration(deterministic):
    for seed in range(4):
        mdp = random_mdp(seed, deterministic=deterministic)
        q_star = value_iteration(mdp, 0.9)
        result = DelayedPolicyIteration(mdp, DelayedDiscount([0.9]), init="random", seed=seed).solve()
        assert result.converged and not result.cycle
        np.testing.assert_array_equal(result.policy, q_star.argmax(axis=1))
        np.testing.assert_allclose(result.q[0], q_star, rtol=1e-9, atol=1e-9)
        # D = 0 policy iteration improves monotonically
        assert np.all(np.diff(result.history) >= -1e-9 * np.abs(result.history).max())


def test_geometric_policy_iteration_matches_pymdptoolbox():
    mdptoolbox = pytest.importorskip("mdptoolbox.mdp")
    for seed in range(3):
        mdp = random_mdp(30 + seed, n_states=12)
        dense = mdp.transitions.toarray().reshape(12, 3, 12)
        reference = mdptoolbox.PolicyIteration(np.transpose(dense, (1, 0, 2)), mdp.rewards, 0.95)
        reference.run()
        start = np.argmax(mdp.rewards, axis=1)  # pymdptoolbox's start: greedy in the immediate reward
        result = DelayedPolicyIteration(mdp, DelayedDiscount([0.95]), init=start).solve()
        np.testing.assert_array_equal(result.policy, np.asarray(reference.policy))
        np.testing.assert_allclose(result.q[0][np.arange(12), result.policy], reference.V, rtol=1e-9)


@pytest.mark.parametrize("deterministic", [False, True])
def test_result_is_an_exact_fixed_point(deterministic):
    discount = DelayedDiscount([0.9, 0.85, 0.8])
    checked = 0
    for seed in range(6):
        mdp = random_mdp(40 + seed, deterministic=deterministic)
        result = DelayedPolicyIteration(mdp, discount, init="random", seed=seed).solve()
        # q are the exact level values of the returned policy
        np.testing.assert_allclose(
            result.q, evaluate_levels(mdp, discount, result.policy, method="sparse"), rtol=1e-9, atol=1e-9
        )
        assert result.history.shape == (result.n_iter + 1,)
        expected_objective = mdp.initial @ (discount.weights @ result.q[:, np.arange(8), result.policy])
        if result.converged:
            np.testing.assert_array_equal(greedy_step(mdp, discount, result.policy), result.policy)
            assert result.history[-1] == pytest.approx(expected_objective, rel=1e-9)
            checked += 1
        else:
            assert result.cycle
    assert checked > 0


def test_graph_and_sparse_methods_take_the_same_steps():
    discount = DelayedDiscount([0.95, 0.9, 0.97])
    for seed in range(4):
        mdp = random_mdp(50 + seed, n_states=60, n_actions=3, deterministic=True)
        graph = DelayedPolicyIteration(mdp, discount, init="random", seed=seed, method="graph").solve()
        sparse = DelayedPolicyIteration(mdp, discount, init="random", seed=seed, method="sparse").solve()
        np.testing.assert_array_equal(graph.policy, sparse.policy)
        assert (graph.n_iter, graph.converged, graph.cycle) == (sparse.n_iter, sparse.converged, sparse.cycle)
        np.testing.assert_allclose(graph.history, sparse.history, rtol=1e-8)
        np.testing.assert_allclose(graph.q, sparse.q, rtol=1e-8, atol=1e-9)


def test_incremental_updates_match_full_solves():
    """Forcing a full re-solve at every step (max_affected=0) must not change anything."""
    from sb3_delayed.tabular import level_values

    discount = DelayedDiscount([0.99, 0.98])
    mdp = random_mdp(60, n_states=200, n_actions=2, deterministic=True)
    incremental = DelayedPolicyIteration(mdp, discount, init="random", seed=1).solve()
    original = level_values.IncrementalGraphValues.__init__

    def always_full(self, *args, **kwargs):
        original(self, *args, **kwargs)
        self.max_affected = 0

    level_values.IncrementalGraphValues.__init__ = always_full
    try:
        full = DelayedPolicyIteration(mdp, discount, init="random", seed=1).solve()
    finally:
        level_values.IncrementalGraphValues.__init__ = original
    np.testing.assert_array_equal(incremental.policy, full.policy)
    assert incremental.n_iter == full.n_iter
    np.testing.assert_allclose(incremental.q, full.q, rtol=1e-11, atol=1e-11)


def test_cycles_are_detected_and_real():
    """A 3-state MDP where the greedy step of L_1 cycles between policies."""
    rng = np.random.default_rng(27)
    n_states = int(rng.integers(3, 7))
    successors = rng.integers(n_states, size=(n_states, 2))
    transitions = np.zeros((n_states, 2, n_states))
    transitions[np.arange(n_states)[:, None], np.arange(2)[None, :], successors] = 1
    mdp = TabularMDP(transitions, rng.normal(size=(n_states, 2)))
    discount = DelayedDiscount(rng.uniform(0.5, 0.99, size=int(rng.integers(1, 4)) + 1))
    for method in ("graph", "sparse"):
        result = DelayedPolicyIteration(mdp, discount, init="random", seed=0, method=method).solve()
        assert result.cycle and not result.converged
        assert result.cycle_length >= 2
        # independent check: greedy steps from the returned policy come back to it, never at a fixed point
        policy = result.policy
        for _ in range(result.cycle_length):
            following = greedy_step(mdp, discount, policy)
            assert not np.array_equal(following, policy)
            policy = following
        np.testing.assert_array_equal(policy, result.policy)
        np.testing.assert_allclose(result.q, evaluate_levels(mdp, discount, result.policy, method="sparse"))


def test_ties_keep_the_current_action():
    # two identical actions everywhere: any start is already optimal
    transitions = np.zeros((4, 2, 4))
    transitions[:, :, 0] = 1.0
    mdp = TabularMDP(transitions, np.ones((4, 2)))
    start = np.array([1, 0, 1, 1])
    result = DelayedPolicyIteration(mdp, DelayedDiscount([0.9, 0.8]), init=start).solve()
    assert result.converged and result.n_iter == 0
    np.testing.assert_array_equal(result.policy, start)


def test_initialisations_and_max_iter():
    mdp = random_mdp(70, deterministic=True)
    discount = DelayedDiscount([0.9, 0.8])
    first = DelayedPolicyIteration(mdp, discount, init="random", seed=3).initial_policy()
    np.testing.assert_array_equal(
        first, DelayedPolicyIteration(mdp, discount, init="random", seed=3).initial_policy()
    )
    geometric = DelayedPolicyIteration(mdp, discount, init="geometric").initial_policy()
    np.testing.assert_array_equal(geometric, value_iteration(mdp, 0.9).argmax(axis=1))
    np.testing.assert_array_equal(geometric, geometric_optimal_policy(mdp, 0.9))
    # max_iter = 0 from a non-greedy start: not converged, with a warning, never silently "converged"
    start = np.zeros(8, dtype=int)
    with pytest.warns(UserWarning, match="max_iter"):
        stopped = DelayedPolicyIteration(mdp, DelayedDiscount([0.9]), init=start, max_iter=0).solve()
    assert not stopped.converged and not stopped.cycle and stopped.n_iter == 0
    # max_iter = 0 from the optimum: converged
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        done = DelayedPolicyIteration(mdp, DelayedDiscount([0.9]), init=geometric, max_iter=0).solve()
    assert done.converged


def test_bad_arguments_raise():
    mdp = random_mdp(80)
    discount = DelayedDiscount([0.9, 0.8])
    with pytest.raises(ValueError, match="init must be"):
        DelayedPolicyIteration(mdp, discount, init="greedy")
    with pytest.raises(ValueError, match=r"init must have shape \(8,\)"):
        DelayedPolicyIteration(mdp, discount, init=np.zeros(3, dtype=int))
    with pytest.raises(ValueError, match="init must be a deterministic policy"):
        DelayedPolicyIteration(mdp, discount, init=np.full((8, 3), 1 / 3))
    with pytest.raises(ValueError, match="max_iter"):
        DelayedPolicyIteration(mdp, discount, max_iter=-1)
    with pytest.raises(ValueError, match="rtol"):
        DelayedPolicyIteration(mdp, discount, rtol=-1.0)
    with pytest.raises(ValueError, match="discount must be a DelayedDiscount"):
        DelayedPolicyIteration(mdp, [0.9, 0.8])
    with pytest.raises(ValueError, match="mdp must be a TabularMDP"):
        DelayedPolicyIteration(None, discount)
    with pytest.raises(ValueError, match="method='graph' needs a deterministic MDP"):
        DelayedPolicyIteration(mdp, discount, method="graph")
