"""H-close optimal control (the paper's Algorithm 2): a non-stationary start, then a stationary tail.

With ``v_t = Gamma^t w`` (the weights of the shifted criterion ``f^t(eta)``), step t of the optimal
control weighs its reward by ``<1, v_t> = eta(t)`` and

    V*_eta(s_0) = max_{a_0..a_H} E[ sum_{t<=H} <1, v_t> r_t + V*_{f^{H+1}(eta)}(s_{H+1}) ].

The tail value is replaced by the value of following the gamma_0-optimal policy pi* from step H+1:

- ``tail="exact"``: ``sum_d (v_{H+1})_d V_d^{pi*}(s)``, the exact value of pi* under the shifted
  criterion (level values of pi*), so ``value`` is the exact eta-return of the returned schedule;
- ``tail="scaled"`` (the paper): ``||v_{H+1}||_1 V*_{gamma_0}(s)``, exact as H -> infinity when
  ``gamma_0 > gamma_1 > .. > gamma_D`` (then ``v_t / ||v_t||`` tends to e_0).

The first H+1 steps are solved by backward dynamic programming.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sb3_delayed.discount import DelayedDiscount
from sb3_delayed.tabular.evaluation import (
    EvaluationMethod,
    check_problem,
    check_value_scale,
    evaluate_state_levels,
)
from sb3_delayed.tabular.mdp import TabularMDP
from sb3_delayed.tabular.policy_iteration import DEFAULT_RTOL, geometric_optimal_policy


@dataclass
class HCloseResult:
    """Outcome of :meth:`HCloseControl.solve`.

    :param policies: the actions of steps 0..H, shape (H+1, S).
    :param tail_policy: the gamma_0-optimal policy followed from step H+1 on, shape (S,).
    :param value: the objective at t = 0 from each state, shape (S,).
    :param step_weights: ``<1, Gamma^t w>`` for t = 0..H.
    :param tail_weights: ``Gamma^(H+1) w``, the level weights of the tail criterion.
    """

    policies: np.ndarray
    tail_policy: np.ndarray
    value: np.ndarray
    step_weights: np.ndarray
    tail_weights: np.ndarray


class HCloseControl:
    """Approximate optimal (non-stationary) control of ``L_eta`` over a horizon H, then pi*_{gamma_0}.

    :param mdp: the MDP.
    :param discount: the criterion eta (gammas and weights).
    :param horizon: H >= 0; the schedule has H+1 non-stationary steps.
    :param tail: "exact" (value of pi* under the shifted criterion) or "scaled" (the paper's
        ``||Gamma^(H+1) w||_1 V*_{gamma_0}``).
    :param rtol: relative tolerance of ties; a tie keeps the action of the following step.
    :param method: evaluation method of the tail policy ("auto", "graph" or "sparse").
    """

    def __init__(
        self,
        mdp: TabularMDP,
        discount: DelayedDiscount,
        horizon: int,
        tail: Literal["exact", "scaled"] = "exact",
        rtol: float = DEFAULT_RTOL,
        method: EvaluationMethod = "auto",
    ):
        check_problem(mdp, discount)
        if isinstance(horizon, bool) or int(horizon) != horizon or horizon < 0:
            raise ValueError(f"horizon must be an integer >= 0, got {horizon!r}")
        if tail not in ("exact", "scaled"):
            raise ValueError(f"tail must be 'exact' or 'scaled', got {tail!r}")
        if not (np.isfinite(rtol) and rtol >= 0):
            raise ValueError(f"rtol must be a finite number >= 0, got {rtol}")
        gammas = discount.gammas
        if np.unique(gammas).size < gammas.size:
            warnings.warn(
                "equal gammas: Gamma is not diagonalisable, so Gamma^t w / ||Gamma^t w|| tends to e_0 only "
                "slowly and the scaled tail needs a long horizon (the exact tail stays exact)",
                stacklevel=2,
            )
        elif tail == "scaled" and gammas.size > 1 and gammas[0] < gammas.max():
            warnings.warn(
                "gamma_0 is not the largest gamma: the scaled tail ||Gamma^(H+1) w|| V*_{gamma_0} does not "
                "tend to the optimal tail value as H grows",
                stacklevel=2,
            )
        self.mdp = mdp
        self.discount = discount
        self.horizon = int(horizon)
        self.tail = tail
        self.rtol = float(rtol)
        self.method = method

    def solve(self) -> HCloseResult:
        """Backward dynamic programming over steps H..0 from the tail value."""
        mdp, discount = self.mdp, self.discount
        check_value_scale(mdp, discount)
        gamma_matrix = discount.gamma_matrix
        # v_t = Gamma^t w for t = 0..H+1 (the weights of f^t(eta))
        level_weights = [discount.weights.copy()]
        for _ in range(self.horizon + 1):
            level_weights.append(gamma_matrix @ level_weights[-1])
        step_weights = np.array([weights.sum() for weights in level_weights[: self.horizon + 1]])  # <1, v_t>
        tail_weights = level_weights[-1]

        tail_policy = geometric_optimal_policy(mdp, float(discount.gammas[0]), method=self.method)
        if self.tail == "exact":
            tail_levels = evaluate_state_levels(mdp, discount, tail_policy, method=self.method)  # (D+1, S)
            tail_value = tail_weights @ tail_levels
        else:
            geometric_value = evaluate_state_levels(
                mdp, DelayedDiscount(discount.gammas[:1]), tail_policy, method=self.method
            )[0]
            tail_value = float(np.sum(np.abs(tail_weights))) * geometric_value

        n_states = mdp.n_states
        rows = np.arange(n_states)
        policies = np.empty((self.horizon + 1, n_states), dtype=np.intp)
        value = tail_value
        following_policy = tail_policy
        for t in range(self.horizon, -1, -1):
            # Q_t(s, a) = <1, v_t> r(s, a) + E[V_{t+1}(s')];  pi_t = argmax, ties keep pi_{t+1}
            q_values = step_weights[t] * mdp.rewards + mdp.expected_next(value)
            best_actions = np.argmax(q_values, axis=1)
            best = q_values[rows, best_actions]
            kept = q_values[rows, following_policy]
            improves = best - kept > self.rtol * np.maximum(np.abs(best), np.abs(kept))
            actions = np.where(improves, best_actions, following_policy)
            policies[t] = actions
            value = q_values[rows, actions]
            following_policy = actions
        return HCloseResult(
            policies=policies,
            tail_policy=tail_policy,
            value=value,
            step_weights=step_weights,
            tail_weights=tail_weights,
        )
