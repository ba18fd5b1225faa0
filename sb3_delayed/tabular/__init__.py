"""Exact tabular solvers for delayed geometric discounts (known dynamics, float64, no sampling).

- :class:`TabularMDP`: transitions as a sparse (S*A, S) matrix, rewards r(s, a), start distribution.
- :func:`evaluate_levels`: exact Q_0 .. Q_D of a stationary policy (one direct solve per level).
- :class:`DelayedPolicyIteration`: stationary policies for L_eta (the tabular GSAC of the paper).
- :class:`HCloseControl`: H non-stationary steps, then the gamma_0-optimal policy (Algorithm 2).
- :func:`weighted_return`, :func:`average_reward`, :func:`success_rate`: exact metrics.
"""

from sb3_delayed.tabular.corridor import CorridorSolution, corridor_cell_rewards, corridor_mdp, solve_corridor
from sb3_delayed.tabular.evaluation import evaluate_levels, evaluate_state_levels, q_from_state_levels
from sb3_delayed.tabular.functional_graph import FunctionalGraph
from sb3_delayed.tabular.h_close import HCloseControl, HCloseResult
from sb3_delayed.tabular.mdp import TabularMDP
from sb3_delayed.tabular.metrics import average_reward, success_rate, weighted_return
from sb3_delayed.tabular.policy_iteration import (
    DelayedPolicyIteration,
    PolicyIterationResult,
    geometric_optimal_policy,
)

__all__ = [
    "CorridorSolution",
    "DelayedPolicyIteration",
    "FunctionalGraph",
    "HCloseControl",
    "HCloseResult",
    "PolicyIterationResult",
    "TabularMDP",
    "average_reward",
    "corridor_cell_rewards",
    "corridor_mdp",
    "evaluate_levels",
    "evaluate_state_levels",
    "geometric_optimal_policy",
    "q_from_state_levels",
    "solve_corridor",
    "success_rate",
    "weighted_return",
]
