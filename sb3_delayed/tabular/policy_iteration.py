"""Delayed policy iteration: the tabular GSAC of the paper (known dynamics).

Each step evaluates the current deterministic policy exactly (all levels Q_0..Q_D) and moves every
state to the action maximising ``Q_eta = sum_d w_d Q_d``. For D > 0 this greedy step does not
guarantee improvement, so the iteration may cycle through policies: cycles are detected (a hash of
each visited policy, confirmed by an exact comparison) and reported, never looped over.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.tabular.evaluation import (
    EvaluationMethod,
    check_finite_values,
    check_problem,
    check_value_scale,
    evaluate_levels,
    q_from_state_levels,
    resolve_method,
)
from sb3_delayed.tabular.level_values import IncrementalGraphValues, SparseLevelValues
from sb3_delayed.tabular.mdp import TabularMDP

#: actions whose values differ by less than this (relative) are ties: the current action is kept
DEFAULT_RTOL = 1e-9


@dataclass
class PolicyIterationResult:
    """Outcome of :meth:`DelayedPolicyIteration.solve`.

    :param policy: the returned deterministic policy (S,): the fixed point when ``converged``, the
        best policy of the cycle (highest L_eta under ``initial``) when ``cycle``, else the last one.
    :param q: its exact level values ``Q_0 .. Q_D``, shape (D+1, S, A).
    :param converged: True only if ``policy`` is greedy with respect to its own ``Q_eta``.
    :param cycle: True when a policy was visited twice without converging.
    :param n_iter: number of greedy steps that changed the policy.
    :param history: ``L_eta`` under the start distribution of each visited policy (n_iter + 1 values).
    :param cycle_length: number of distinct policies in the detected cycle (0 if none).
    :param n_changes: number of states whose action changed, per greedy step.
    """

    policy: np.ndarray
    q: np.ndarray
    converged: bool
    cycle: bool
    n_iter: int
    history: np.ndarray
    cycle_length: int = 0
    n_changes: list[int] = field(default_factory=list, repr=False)


def immediate_reward_policy(mdp: TabularMDP) -> np.ndarray:
    """The policy maximising the immediate reward (first action on ties)."""
    return np.argmax(mdp.rewards, axis=1).astype(np.intp)


def geometric_optimal_policy(mdp: TabularMDP, gamma: float, method: EvaluationMethod = "auto") -> np.ndarray:
    """The optimal policy of the ordinary gamma-discounted criterion (policy iteration, D = 0)."""
    result = DelayedPolicyIteration(
        mdp, DelayedDiscount([gamma]), init=immediate_reward_policy(mdp), method=method
    ).solve()
    if not result.converged:  # D = 0 policy iteration improves monotonically: this is a bug if it happens
        raise RuntimeError(f"geometric policy iteration did not converge in {result.n_iter} steps")
    return result.policy


class DelayedPolicyIteration:
    """Policy iteration for the delayed criterion ``L_eta`` (the paper's tabular GSAC, known dynamics).

    :param mdp: the MDP.
    :param discount: the delayed discount (gammas and weights of ``eta``).
    :param init: the first policy: "geometric" (the gamma_0-optimal policy), "random" (uniform random
        actions, drawn with ``seed``) or an int array (S,) of actions.
    :param seed: seed of the random initial policy.
    :param max_iter: the most greedy steps; default ``max(1000, 4 * n_states)``.
    :param rtol: relative tolerance under which two action values are a tie (the current action stays).
    :param method: evaluation method: "graph" (closed form with incremental updates, deterministic
        MDPs), "sparse" (one sparse LU per level and step) or "auto" (graph when possible).
    """

    def __init__(
        self,
        mdp: TabularMDP,
        discount: DelayedDiscount,
        init: str | np.ndarray = "geometric",
        seed: int | None = None,
        max_iter: int | None = None,
        rtol: float = DEFAULT_RTOL,
        method: EvaluationMethod = "auto",
    ):
        check_problem(mdp, discount)
        if isinstance(init, str):
            if init not in ("geometric", "random"):
                raise ValueError(f"init must be 'geometric', 'random' or an array of actions, got {init!r}")
        else:
            init = mdp.check_policy(init, name="init")
            if init.ndim != 1:
                raise ValueError("init must be a deterministic policy: an int array (S,) of actions")
        if max_iter is None:
            max_iter = max(1000, 4 * mdp.n_states)
        if int(max_iter) < 0:
            raise ValueError(f"max_iter must be >= 0, got {max_iter}")
        if not (np.isfinite(rtol) and rtol >= 0):
            raise ValueError(f"rtol must be a finite number >= 0, got {rtol}")
        self.mdp = mdp
        self.discount = discount
        self.init = init
        self.seed = seed
        self.max_iter = int(max_iter)
        self.rtol = float(rtol)
        self.method = resolve_method(mdp, np.zeros(mdp.n_states, dtype=np.intp), method)

    def initial_policy(self) -> np.ndarray:
        """The starting policy selected by ``init``."""
        if isinstance(self.init, np.ndarray):
            return self.init.copy()
        if self.init == "random":
            rng = np.random.default_rng(self.seed)
            return rng.integers(self.mdp.n_actions, size=self.mdp.n_states).astype(np.intp)
        return geometric_optimal_policy(self.mdp, float(self.discount.gammas[0]), method=self.method)

    def solve(self) -> PolicyIterationResult:
        """Run policy iteration until a fixed point, a cycle of policies or ``max_iter`` steps."""
        mdp, discount = self.mdp, self.discount
        n_states = mdp.n_states
        check_value_scale(mdp, discount)
        policy = self.initial_policy()
        if self.method == "graph":
            levels = IncrementalGraphValues(mdp, discount, policy, self.rtol)
        else:
            levels = SparseLevelValues(mdp, discount, policy, self.rtol)

        # Zobrist hash of the policy, updated in O(changes) per step
        keys = np.random.default_rng(0x5EED).integers(
            0, 2**63, size=(n_states, mdp.n_actions), dtype=np.uint64
        )
        policy_hash = int(np.bitwise_xor.reduce(keys[np.arange(n_states), policy]))
        keys = keys.tolist()  # Python ints: cheaper than numpy for the few changes of a step
        seen = {policy_hash: 0}
        changes: list[tuple[list[int], list[int], list[int]]] = []  # (states, old actions, new actions)
        history = [self._objective(levels)]

        converged = cycle = False
        cycle_start = -1
        for _ in range(self.max_iter):
            states, old_actions, new_actions = levels.improvements()
            if not states:
                # a fixed point of the candidates: confirm on every state before saying so
                states, old_actions, new_actions = levels.improvements(every_state=True)
            if not states:
                converged = True
                break
            changes.append((states, old_actions, new_actions))
            for state, old, new in zip(states, old_actions, new_actions, strict=True):
                policy_hash ^= keys[state][old] ^ keys[state][new]
            levels.set_actions(states, new_actions)
            history.append(self._objective(levels))
            step = len(changes)
            if policy_hash in seen:
                # confirm exactly (hashes may collide): rebuild the earlier policy from the changes
                policy = levels.current_policy()
                if np.array_equal(self._policy_at(seen[policy_hash], policy, changes), policy):
                    cycle, cycle_start = True, seen[policy_hash]
                    break
            seen[policy_hash] = step
        else:
            # out of steps: the last policy may still be a fixed point (check every state)
            converged = not levels.improvements(every_state=True)[0]
            if not converged:
                warnings.warn(
                    f"DelayedPolicyIteration stopped after max_iter={self.max_iter} greedy steps without "
                    "converging or cycling; the last policy is returned",
                    stacklevel=2,
                )

        history_array = np.asarray(history)
        n_changes = [len(states) for states, _, _ in changes]
        policy = levels.current_policy()
        if cycle:
            # members of the cycle: the policies of steps cycle_start .. n_iter - 1; return the best
            last = len(changes)
            best_step = cycle_start + int(np.argmax(history_array[cycle_start:last]))
            best_policy = self._policy_at(best_step, policy, changes)
            return PolicyIterationResult(
                policy=best_policy,
                q=evaluate_levels(mdp, discount, best_policy, method=self.method),
                converged=False,
                cycle=True,
                n_iter=last,
                history=history_array,
                cycle_length=last - cycle_start,
                n_changes=n_changes,
            )
        q_values = q_from_state_levels(mdp, discount, levels.state_values())
        check_finite_values(q_values)
        return PolicyIterationResult(
            policy=policy,
            q=q_values,
            converged=converged,
            cycle=False,
            n_iter=len(changes),
            history=history_array,
            n_changes=n_changes,
        )

    def _objective(self, levels: IncrementalGraphValues | SparseLevelValues) -> float:
        """``L_eta = sum_s p_0(s) sum_d w_d V_d(s)`` of the current policy."""
        return float(self.mdp.initial @ levels.eta_value)

    @staticmethod
    def _policy_at(step: int, policy: np.ndarray, changes: list) -> np.ndarray:
        """The policy after ``step`` greedy steps, rebuilt from the current one by undoing later changes."""
        rebuilt = policy.copy()
        for states, old_actions, _ in reversed(changes[step:]):
            rebuilt[states] = old_actions
        return rebuilt
