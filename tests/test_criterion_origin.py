"""GSAC's criterion_origin="episode": the elapsed-step feature, the time-consistent actor, exactness.

The exactness test: on a small tabular MDP with a finite horizon, the greedy policy of GSAC's actor term
(``_actor_value_term``, the one training maximises) over the exact level values of the optimal
non-stationary policy is that policy, for every elapsed step; the stationary actor's is not.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.envs import BitFlippingEnv
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_delayed import GSAC
from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.gsac.elapsed_steps import ELAPSED_STEP_KEY, ElapsedStepVecEnv, elapsed_steps
from sb3_delayed.gsac.options import UnsupportedSpaceError

NET = {"net_arch": [16]}


class PaidOnceEnv(gym.Env):
    """Terminates after ``length`` steps paying ``reward`` then (0 before); a 1-D Box observation."""

    observation_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, length: int = 3, reward: float = 1.0, time_limit: int | None = None):
        self.length, self.reward, self.time_limit = length, reward, time_limit

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(2, np.float32), {}

    def step(self, action):
        self.t += 1
        terminated = self.t >= self.length
        truncated = self.time_limit is not None and self.t >= self.time_limit
        observation = np.array([self.t / 10, 0.0], np.float32)
        return observation, self.reward if terminated else 0.0, terminated, truncated, {}


# ----------------------------------------------------------------------------------------------
# The feature
# ----------------------------------------------------------------------------------------------
def test_elapsed_steps_are_counted_per_env_and_reset_at_episode_ends():
    venv = DummyVecEnv([lambda: PaidOnceEnv(length=3), lambda: PaidOnceEnv(length=5)])
    env = ElapsedStepVecEnv(venv, step_scale=0.5)
    assert env.observation_space.shape == (3,) and env.observation_space.high[-1] == np.inf
    observation = env.reset()
    np.testing.assert_array_equal(observation[:, -1], [0.0, 0.0])
    seen, terminal = [], []
    for _ in range(7):
        observation, _, dones, infos = env.step(np.zeros((2, 1), np.float32))
        seen.append(observation[:, -1] / 0.5)
        terminal += [(i, info["terminal_observation"][-1] / 0.5) for i, info in enumerate(infos) if dones[i]]
    np.testing.assert_array_equal(np.array(seen)[:, 0], [1, 2, 0, 1, 2, 0, 1])
    np.testing.assert_array_equal(np.array(seen)[:, 1], [1, 2, 3, 4, 0, 1, 2])
    assert terminal == [(0, 3.0), (1, 5.0), (0, 3.0)]  # the final n of each ended episode
    env.step(np.zeros((2, 1), np.float32))
    np.testing.assert_array_equal(env.reset()[:, -1], [0.0, 0.0])


@pytest.mark.parametrize("truncated_elapsed_step, final", [("next", 4.0), ("last", 3.0)])
def test_a_time_limit_truncation_carries_the_chosen_final_step(truncated_elapsed_step, final):
    # env 0 ends by its time limit at n = 4, env 1 by termination at n = 3: only the truncation moves
    venv = DummyVecEnv([lambda: PaidOnceEnv(length=9, time_limit=4), lambda: PaidOnceEnv(length=3)])
    env = ElapsedStepVecEnv(venv, step_scale=0.5, truncated_elapsed_step=truncated_elapsed_step)
    env.reset()
    terminal = {}
    for _ in range(4):
        _, _, dones, infos = env.step(np.zeros((2, 1), np.float32))
        for i in np.flatnonzero(dones):
            terminal.setdefault(int(i), infos[i]["terminal_observation"][-1] / 0.5)
    assert terminal == {0: final, 1: 3.0}
    np.testing.assert_array_equal(env.steps, [0, 1])  # the counters restart either way
    with pytest.raises(ValueError, match="truncated_elapsed_step must be one of"):
        ElapsedStepVecEnv(venv, step_scale=0.5, truncated_elapsed_step="same")


def test_dict_observations_get_a_key():
    venv = DummyVecEnv([lambda: BitFlippingEnv(n_bits=3, continuous=True, max_steps=2)])
    env = ElapsedStepVecEnv(venv, step_scale=0.25)
    assert ELAPSED_STEP_KEY in env.observation_space.spaces
    env.seed(0)  # a start that is not the goal (unseeded, 1 start in 8 ends the episode at once)
    env.reset()
    observation, _, dones, infos = env.step(np.zeros((1, 3), np.float32))
    assert not dones[0]
    assert observation[ELAPSED_STEP_KEY].shape == (1, 1) and observation[ELAPSED_STEP_KEY][0, 0] == 0.25
    assert elapsed_steps({ELAPSED_STEP_KEY: th.as_tensor(observation[ELAPSED_STEP_KEY])}, 0.25).tolist() == [
        1
    ]


@pytest.mark.parametrize(
    "space",
    [
        spaces.Box(0, 255, (8, 8, 3), np.uint8),
        spaces.Box(-1, 1, (2, 3), np.float32),
        spaces.Dict({ELAPSED_STEP_KEY: spaces.Box(0, 1, (1,))}),
    ],
    ids=["image", "2-D Box", "Dict with the key"],
)
def test_unsupported_observation_spaces(space):
    class Env(PaidOnceEnv):
        observation_space = space

        def reset(self, *, seed=None, options=None):
            return self.observation_space.sample(), {}

    with pytest.raises(UnsupportedSpaceError, match="criterion_origin='episode'"):
        GSAC(
            "MultiInputPolicy" if isinstance(space, spaces.Dict) else "MlpPolicy",
            Env(),
            criterion_origin="episode",
        )


def test_bad_values_and_vec_normalize():
    with pytest.raises(ValueError, match="criterion_origin must be one of"):
        GSAC("MlpPolicy", "Pendulum-v1", criterion_origin="start")
    with pytest.raises(ValueError, match="truncated_elapsed_step must be one of"):
        GSAC("MlpPolicy", "Pendulum-v1", criterion_origin="episode", truncated_elapsed_step=True)
    env = VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")]))
    with pytest.raises(ValueError, match="VecNormalize"):
        GSAC("MlpPolicy", env, criterion_origin="episode")


# ----------------------------------------------------------------------------------------------
# GSAC with the feature
# ----------------------------------------------------------------------------------------------
def test_the_buffer_stores_the_elapsed_steps_and_the_final_one():
    model = GSAC(
        "MlpPolicy",
        PaidOnceEnv(length=4),
        criterion_origin="episode",
        learning_starts=1000,
        policy_kwargs=NET,
    )
    assert model.observation_space.shape == (2,)  # the user's space: save/load/set_env check it
    assert model.policy.observation_space.shape == (3,) and model.get_env().observation_space.shape == (3,)
    model.learn(12)
    buffer, scale = model.replay_buffer, model._step_scale
    np.testing.assert_allclose(buffer.observations[:12, 0, -1] / scale, [0, 1, 2, 3] * 3, atol=1e-4)
    np.testing.assert_allclose(buffer.next_observations[:12, 0, -1] / scale, [1, 2, 3, 4] * 3, atol=1e-4)


def test_the_time_limit_ends_the_episode_criterion_unless_the_caller_says_otherwise(tmp_path):
    kwargs = dict(learning_starts=1000, policy_kwargs=NET)
    episode = GSAC("MlpPolicy", PaidOnceEnv(length=9, time_limit=3), criterion_origin="episode", **kwargs)
    episode.learn(6)
    buffer = episode.replay_buffer
    assert not buffer.handle_timeout_termination and buffer.timeouts[:6, 0].tolist() == [0] * 6
    assert buffer.dones[:6, 0].tolist() == [0, 0, 1] * 2  # the time limit is a termination
    episode.save(tmp_path / "episode")
    assert not GSAC.load(tmp_path / "episode").replay_buffer_kwargs["handle_timeout_termination"]
    for options in (dict(criterion_origin="state"), dict(criterion_origin="episode", delay=0)):
        # nothing time-indexed: SB3's handling of time limits, as SAC
        assert GSAC("MlpPolicy", PaidOnceEnv(), **options, **kwargs).replay_buffer.handle_timeout_termination


def test_the_model_stores_a_truncation_at_its_last_step_and_keeps_the_option_on_load(tmp_path):
    kwargs = dict(criterion_origin="episode", learning_starts=1000, policy_kwargs=NET)
    kwargs["replay_buffer_kwargs"] = dict(handle_timeout_termination=True)  # the caller's choice is kept
    model = GSAC("MlpPolicy", PaidOnceEnv(length=9, time_limit=3), truncated_elapsed_step="last", **kwargs)
    model.learn(6)
    buffer, scale = model.replay_buffer, model._step_scale
    np.testing.assert_allclose(buffer.next_observations[:6, 0, -1] / scale, [1, 2, 2] * 2, atol=1e-4)
    assert buffer.timeouts[:6, 0].tolist() == [0, 0, 1] * 2  # still bootstrapped: SB3's timeout handling
    model.save(tmp_path / "model")
    loaded = GSAC.load(tmp_path / "model", env=PaidOnceEnv(length=9, time_limit=3))
    assert loaded.get_env().truncated_elapsed_step == "last"


def test_geometric_criteria_ignore_the_option():
    # delay 0 (SAC), or weights on level 0 only: shifted(n) is the criterion itself, nothing to observe
    for kwargs in (dict(delay=0), dict(delay=1, delay_weights=[1.0, 0.0])):
        model = GSAC("MlpPolicy", "Pendulum-v1", criterion_origin="episode", policy_kwargs=NET, **kwargs)
        assert not model._time_indexed and model.policy.observation_space.shape == (3,)
        assert not isinstance(model.get_env(), ElapsedStepVecEnv)


def test_actor_weights_follow_the_shifted_criterion():
    model = GSAC("MlpPolicy", "Pendulum-v1", criterion_origin="episode", policy_kwargs=NET)
    discount = model.discount
    steps = th.tensor([0, 1, 50, 300, 20_000])
    observations = th.zeros(5, 4)
    observations[:, -1] = steps * model._step_scale
    values = th.tensor([[1.0, 2.0, -1.0, 0.5, 3.0], [10.0, -5.0, 7.0, 2.0, 1.0]])
    actual = model._actor_value_term(values, observations=observations)
    masses = discount.level_masses()
    for index, n in enumerate(steps.tolist()):
        weights = discount.shifted(min(n, 9_999)).weights  # later steps: the last row of the table
        weights = weights * discount.mass() / (np.abs(weights) @ masses)
        expected = float(weights @ values[:, index].double().numpy()) * model._actor_value_scale
        assert float(actual[index]) == pytest.approx(expected, rel=1e-5)
    assert model._actor_levels == [0, 1]
    paper = GSAC(
        "MlpPolicy", "Pendulum-v1", criterion_origin="episode", delay_weights=[0, 1], policy_kwargs=NET
    )
    assert paper._actor_levels == [0, 1]  # shifted(n) puts weight on level 0 from n = 1 on


def test_predict_takes_the_elapsed_steps_as_state():
    model = GSAC("MlpPolicy", "Pendulum-v1", criterion_origin="episode", policy_kwargs=NET, seed=1)
    observation = np.array([0.3, -0.9, 1.2], np.float32)
    timed = lambda n: np.append(observation, np.float32(n * model._step_scale))  # noqa: E731
    action, state = model.predict(observation, deterministic=True)
    assert state.tolist() == [1]
    np.testing.assert_array_equal(action, model.predict(timed(0), deterministic=True)[0])
    action, state = model.predict(observation, state=np.array([40]), deterministic=True)
    assert state.tolist() == [41]
    np.testing.assert_array_equal(action, model.predict(timed(40), deterministic=True)[0])
    batch = np.stack([observation, observation])
    actions, state = model.predict(batch, state=np.array([40, 40]), episode_start=np.array([True, False]))
    assert state.tolist() == [1, 41] and actions.shape == (2, 1)
    # evaluate_policy passes the state on: the episode's steps reach the time limit
    seen = []
    original = model.predict

    def spy(obs, state=None, episode_start=None, deterministic=False):
        actions, state = original(obs, state, episode_start, deterministic)
        seen.append(int(state[0]))
        return actions, state

    model.predict = spy
    evaluate_policy(model, gym.make("Pendulum-v1"), n_eval_episodes=1, warn=False)
    assert seen == list(range(1, 201))


def test_save_load_starts_fresh_episodes(tmp_path):
    model = GSAC(
        "MlpPolicy", PaidOnceEnv(length=5), criterion_origin="episode", learning_starts=5, policy_kwargs=NET
    )
    model.learn(13)  # stops inside an episode (n = 3)
    assert model.get_env().steps.tolist() == [3]
    model.save(tmp_path / "model")
    loaded = GSAC.load(tmp_path / "model", env=PaidOnceEnv(length=5))
    assert isinstance(loaded.get_env(), ElapsedStepVecEnv) and loaded._time_indexed
    observation = np.array([[0.1, 0.0, 2 * model._step_scale]], np.float32)
    np.testing.assert_array_equal(
        loaded.predict(observation, deterministic=True)[0], model.predict(observation, deterministic=True)[0]
    )
    loaded.learn(2, reset_num_timesteps=False)  # a fresh episode: n = 0, 1, then 2
    assert loaded.get_env().steps.tolist() == [2]
    np.testing.assert_allclose(
        loaded.replay_buffer.observations[:2, 0, -1] / model._step_scale, [0, 1], atol=1e-4
    )
    without_env = GSAC.load(tmp_path / "model")  # predict only
    np.testing.assert_array_equal(
        without_env.predict(observation, deterministic=True)[0],
        model.predict(observation, deterministic=True)[0],
    )
    loaded.set_env(model.get_env())  # the model's own (wrapped) env is accepted too
    assert isinstance(loaded.get_env(), ElapsedStepVecEnv) and loaded.get_env().venv is model.get_env().venv


# ----------------------------------------------------------------------------------------------
# The warning
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, warns",
    [
        (dict(), True),  # the default Phi_0 + 0.1 Phi_1 rises until step 88
        (dict(criterion_origin="episode"), False),
        (dict(terminal_targets="absorbing"), False),
        (dict(delay=0), False),
        (dict(delay_weights=DelayedDiscount.toward_geometric(0.99, 0.995, 1).weights.tolist()), False),
    ],
)
def test_a_rising_criterion_warns_once_on_a_paid_termination(kwargs, warns, recwarn):
    model = GSAC("MlpPolicy", PaidOnceEnv(length=3), learning_starts=4, policy_kwargs=NET, **kwargs)
    model.learn(12)
    messages = [str(w.message) for w in recwarn if "ended by termination" in str(w.message)]
    assert len(messages) == (1 if warns else 0)
    if warns:
        assert "criterion_origin='episode'" in messages[0] and "step 88" in messages[0]
        assert "time limit included" in messages[0]
        assert "may postpone it" in messages[0]
        assert "TimeFeatureWrapper" in messages[0]  # the measured alternative, named


@pytest.mark.parametrize("limit", [50, 200])
def test_the_warning_states_the_rise_within_the_env_time_limit(limit, recwarn):
    env = gym.wrappers.TimeLimit(PaidOnceEnv(length=3), max_episode_steps=limit)
    model = GSAC("MlpPolicy", env, learning_starts=4, policy_kwargs=NET)
    model.learn(12)
    messages = [str(w.message) for w in recwarn if "ended by termination" in str(w.message)]
    assert len(messages) == 1 and "step 88" in messages[0]
    eta = model.discount.eta(limit)
    within = f"{eta[limit - 1] / eta[0]:.3g} times at the last step of the time limit, {limit}"
    assert (within in messages[0]) == (limit <= 88)  # said only where the limit comes before the peak


def test_no_warning_without_a_paid_termination(recwarn):
    for env in (PaidOnceEnv(length=3, reward=0.0), PaidOnceEnv(length=50, time_limit=3)):
        GSAC("MlpPolicy", env, learning_starts=4, policy_kwargs=NET).learn(12)
    assert not [w for w in recwarn if "ended by termination" in str(w.message)]


def test_a_paid_penalty_is_named_as_such(recwarn):
    GSAC("MlpPolicy", PaidOnceEnv(length=3, reward=-1.0), learning_starts=4, policy_kwargs=NET).learn(12)
    messages = [str(w.message) for w in recwarn if "ended by termination" in str(w.message)]
    assert len(messages) == 1 and "may hurry into it" in messages[0]


# ----------------------------------------------------------------------------------------------
# Exactness on a tabular MDP with a finite horizon
# ----------------------------------------------------------------------------------------------
def optimal_episode_policy(P, r, discount, horizon):
    """Backward induction on ``E sum_{t<T} eta(t) r_t``: the optimal non-stationary policy ``(T, S)`` and
    its values ``W_n(s, a) = eta(n) r(s, a) + E W_{n+1}`` ``(T, S, A)``."""
    eta = discount.eta(horizon)
    values = np.zeros(P.shape[0])
    policy, q_values = np.zeros((horizon, P.shape[0]), int), np.zeros((horizon, *r.shape))
    for n in reversed(range(horizon)):
        q_values[n] = eta[n] * r + P @ values
        policy[n] = q_values[n].argmax(axis=1)
        values = q_values[n].max(axis=1)
    return policy, q_values


def level_values(P, r, discount, policy):
    """``Q_d^n(s, a) = r(s, a) + sum_{i<=d} gamma_i E V_i^{n+1}`` of a non-stationary policy,
    ``(T, D+1, S, A)``."""
    horizon, n_states = policy.shape
    values = np.zeros((discount.n_levels, n_states))
    out = np.zeros((horizon, discount.n_levels, *r.shape))
    for n in reversed(range(horizon)):
        bootstrap = discount.gamma_matrix.T @ values  # row d: sum_{i<=d} gamma_i V_i
        out[n] = r[None] + np.einsum("xay,dy->dxa", P, bootstrap)
        values = out[n][:, np.arange(n_states), policy[n]]
    return out


def paid_once_chain(rng):
    """Five cells and an absorbing end state: "wait" (stay), "forward" (one cell on) and "enter" (pays 1 in
    the last cell, then the end state pays 0 for ever); each move slips to a random cell with probability
    0.2, and the other (state, action) pairs pay small random rewards. ``P (S, A, S')``, ``r (S, A)``."""
    n_cells, end = 5, 5
    P = np.zeros((n_cells + 1, 3, n_cells + 1))
    r = rng.uniform(0.0, 0.02, (n_cells + 1, 3))
    for cell in range(n_cells):
        slip = np.append(rng.dirichlet(np.ones(n_cells)), 0.0)
        P[cell, 0] = 0.2 * slip + 0.8 * np.eye(n_cells + 1)[cell]
        P[cell, 1] = 0.2 * slip + 0.8 * np.eye(n_cells + 1)[min(cell + 1, n_cells - 1)]
        P[cell, 2] = 0.2 * slip + 0.8 * np.eye(n_cells + 1)[cell]
    P[n_cells - 1, 2] = np.eye(n_cells + 1)[end]
    r[n_cells - 1, 2] = 1.0
    P[end, :, end], r[end] = 1.0, 0.0
    return P, r


# Phi_1, the default for gammas 0.9 (Phi_0 + Phi_1), and a delay-2 weighting; all rise before they fall
@pytest.mark.parametrize("delay_weights", [[0.0, 1.0], [1.0, 1.0], [0.2, 0.0, 1.0]])
def test_the_time_indexed_actor_is_the_optimal_non_stationary_policy(delay_weights):
    P, r = paid_once_chain(np.random.default_rng(0))
    (n_states, n_actions), horizon = r.shape, 60
    gammas = [0.9] * len(delay_weights)
    model = GSAC(
        "MlpPolicy",
        "Pendulum-v1",
        delay=len(delay_weights) - 1,
        gammas=gammas,
        delay_weights=delay_weights,
        criterion_origin="episode",
        policy_kwargs=NET,
    )
    discount = model.discount
    assert discount.rises()  # so that the stationary actor postpones "enter"
    policy, episode_values = optimal_episode_policy(P, r, discount, horizon)
    levels = level_values(P, r, discount, policy)
    stationary_differs = 0
    for n in range(horizon):
        # the combined recursion: sum_d (Gamma^n w)_d Q_d^n = W_n (the episode criterion from step n)
        shifted = discount.shifted(n).weights
        np.testing.assert_allclose(np.einsum("d,dsa->sa", shifted, levels[n]), episode_values[n], rtol=1e-10)
        # GSAC's actor term on the exact level values, with observations carrying n
        values = th.as_tensor(levels[n].reshape(discount.n_levels, -1), dtype=th.float64)
        observations = th.zeros(values.shape[1], 4, dtype=th.float64)
        observations[:, -1] = n * model._step_scale
        term = model._actor_value_term(values.float(), observations=observations.float())
        greedy = term.reshape(n_states, n_actions).argmax(dim=1).numpy()
        np.testing.assert_array_equal(greedy, policy[n], err_msg=f"n = {n}")
        stationary = np.einsum("d,dsa->sa", discount.weights, levels[n]).argmax(axis=1)
        stationary_differs += int(np.sum(stationary != policy[n]))
    assert stationary_differs > 0  # the stationary actor re-plans: the test can tell the two apart


def test_the_models_own_env_is_accepted_and_vec_normalize_refused_before_any_change():
    model = GSAC("MlpPolicy", "Pendulum-v1", criterion_origin="episode", policy_kwargs=NET)
    wrapped = model.get_env()
    again = GSAC("MlpPolicy", wrapped, criterion_origin="episode", policy_kwargs=NET)  # given the wrapped env
    assert again.observation_space.shape == (3,) and again.policy.observation_space.shape == (4,)
    assert isinstance(again.get_env(), ElapsedStepVecEnv) and again.get_env().venv is wrapped.venv
    with pytest.raises(ValueError, match="VecNormalize"):
        again.set_env(VecNormalize(DummyVecEnv([lambda: gym.make("Pendulum-v1")])))
    assert again.get_env().venv is wrapped.venv  # unchanged
