"""The corridor environment, its exact MDP, and delayed policy iteration on it."""

import gymnasium as gym
import numpy as np
import pytest

import sb3_delayed  # noqa: F401  (registers the environments)
from sb3_delayed import DelayedDiscount
from sb3_delayed.envs.corridor import CorridorEnv
from sb3_delayed.tabular import DelayedPolicyIteration, evaluate_levels, solve_corridor, success_rate


def test_registered_env_and_spaces():
    env = gym.make("sb3_delayed/Corridor-v0")
    assert env.spec.max_episode_steps == 4000
    assert env.observation_space == gym.spaces.Discrete(2000)
    assert env.action_space == gym.spaces.Discrete(2)
    corridor = env.unwrapped
    assert corridor.cell_rewards[0] == 0.9 and corridor.cell_rewards[-1] == 1.0
    assert np.all(corridor.cell_rewards[990:1011] == -1.0)
    assert corridor.cell_rewards[989] == 0.0 and corridor.cell_rewards[1011] == 0.0
    assert np.count_nonzero(corridor.cell_rewards) == 23
    np.testing.assert_array_equal(corridor.goal_states, [1999])


def test_steps_and_resets():
    env = CorridorEnv(n_states=10, penalty_cells=(4, 5))
    state, _ = env.reset(options={"state": 5})
    assert state == 5
    # the reward is the reward of the cell the agent acts in
    assert env.step(0) == (4, -1.0, False, False, {})
    assert env.step(0) == (3, -1.0, False, False, {})
    assert env.step(1) == (4, 0.0, False, False, {})
    env.reset(options={"state": 9})
    for action in (0, 1, 0):  # absorbing, and it keeps paying
        assert env.step(action) == (9, 1.0, False, False, {})
    env.reset(options={"state": 0})
    assert env.step(1) == (0, 0.9, False, False, {})
    starts = [env.reset(seed=seed)[0] for seed in range(200)]
    assert set(starts) == set(range(10))  # uniform start over every cell
    env_ansi = CorridorEnv(n_states=5, penalty_cells=None, render_mode="ansi")
    env_ansi.reset(options={"state": 2})
    assert env_ansi.render() == "+.A.+"


def test_to_mdp_matches_the_env():
    env = CorridorEnv(n_states=12, penalty_cells=(5, 6), best_reward=2.0, deceptive_reward=0.5, penalty=-3.0)
    mdp = env.to_mdp()
    assert mdp.is_deterministic and (mdp.n_states, mdp.n_actions) == (12, 2)
    np.testing.assert_allclose(mdp.initial, np.full(12, 1 / 12))
    for state in range(12):
        for action in range(2):
            env.reset(options={"state": state})
            next_state, reward, terminated, truncated, _ = env.step(action)
            assert mdp.successors[state, action] == next_state
            assert mdp.rewards[state, action] == reward
            assert not terminated and not truncated


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="n_states"):
        CorridorEnv(n_states=2)
    with pytest.raises(ValueError, match="penalty_cells"):
        CorridorEnv(n_states=100)  # the default (990, 1010) does not fit
    with pytest.raises(ValueError, match="penalty_cells"):
        CorridorEnv(n_states=10, penalty_cells=(0, 3))
    with pytest.raises(ValueError, match="penalty must be finite"):
        CorridorEnv(n_states=10, penalty_cells=None, penalty=np.nan)
    env = CorridorEnv(n_states=10, penalty_cells=None)
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"state": 10})
    env.reset()
    with pytest.raises(ValueError, match="action"):
        env.step(2)


def test_success_rate_against_rollouts():
    env = CorridorEnv(n_states=40, penalty_cells=(18, 21))
    mdp = env.to_mdp()
    policy = np.random.default_rng(0).integers(2, size=40)
    expected = []
    for state in range(40):
        env.reset(options={"state": state})
        for _ in range(40):
            state = env.step(int(policy[state]))[0]
        expected.append(state == 39)
    np.testing.assert_array_equal(success_rate(mdp, policy, env.goal_states, per_state=True), expected)


def test_geometric_solution_by_closed_form():
    """D = 0, gamma = 0.9, no penalty: go to the end with the larger gamma^distance * reward."""
    env = CorridorEnv(n_states=200, penalty_cells=None)
    mdp = env.to_mdp()
    result = DelayedPolicyIteration(mdp, DelayedDiscount([0.9]), init="random", seed=0).solve()
    assert result.converged
    cells = np.arange(1, 199)
    right, left = 0.9 ** (199 - cells) * 1.0, 0.9**cells * 0.9
    tie = np.isclose(right, left, rtol=1e-9)  # cell 99: 0.9^100 both ways, the random action stays
    assert tie.sum() == 1
    np.testing.assert_array_equal(result.policy[1:-1][~tie], (right > left)[~tie].astype(int))


def test_extreme_delay_and_gamma_converge_exactly():
    """D = 14, gamma = 1 - 1e-14: values of order 1e210, exact against the closed form of the path."""
    delay, gamma = 14, 1 - 1e-14
    solution = solve_corridor(delay, gamma, init="random", seed=0)
    assert solution.converged and not solution.cycle
    assert solution.success_rate == pytest.approx(1999 / 2000)  # every cell but the deceptive end
    np.testing.assert_array_equal(solution.policy[1:-1], 1)
    # Q_D of going right from cell s: sum_{t<n} Phi_D(t) R[s+t] + (mass - sum_{t<n} Phi_D(t)) * 1.0
    mdp = CorridorEnv().to_mdp()
    discount = DelayedDiscount([gamma] * (delay + 1))
    q_values = evaluate_levels(mdp, discount, solution.policy, method="graph")
    phi = discount.phi(2000)[delay]
    rewards = CorridorEnv().cell_rewards
    mass = discount.mass()
    for cell in (1, 500, 995, 1500, 1998):
        steps = 1999 - cell
        expected = phi[:steps] @ rewards[cell:1999] + (mass - phi[:steps].sum())
        assert q_values[delay, cell, 1] == pytest.approx(expected, rel=1e-12)
    assert 1e209 < q_values[delay].max() < 1e211


def test_solve_corridor_delay_beats_geometric():
    geometric = solve_corridor(0, 0.999, init="random", seed=1)
    delayed = solve_corridor(5, 0.999, init="random", seed=1)
    assert geometric.converged and delayed.converged
    # D = 0 at gamma = 0.999: cells left of the penalty prefer the near deceptive end
    assert geometric.success_rate < 0.6
    assert delayed.success_rate == pytest.approx(1999 / 2000)
    with pytest.raises(ValueError, match="delay"):
        solve_corridor(-1, 0.9)
