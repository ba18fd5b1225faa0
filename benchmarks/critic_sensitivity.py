"""How much the trained critics' values depend on the action, against the entropy coefficient.

The actor of SAC maximises ``Q(s, a) - alpha log pi(a|s)``; GSAC's maximises
``scale * sum_d w_d Q_d(s, a) - alpha log pi(a|s)`` (``scale`` = 1, or 1/M for
``entropy_scale="mass"``). What balances the two terms is how much the value term varies across
actions at a state, compared with ``alpha``. For the newest complete checkpoint of every run of
``benchmarks/mujoco.py``, this script draws ``--states`` states from the run's replay buffer and
``--actions`` uniform actions per state, and reports for every critic level ``Q_d`` (reward units,
min over the twins) and for the actor's value term: the mean value, the standard deviation across
actions (averaged over states), the standard deviation across states (of the per-state mean), and the
across-action spread divided by ``alpha``.

    python benchmarks/critic_sensitivity.py        # -> results/mujoco/critic_sensitivity.csv
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

if __package__ in (None, ""):
    # run as a script: benchmarks/mujoco.py must not shadow the ``mujoco`` package
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

import numpy as np  # noqa: E402
import torch as th  # noqa: E402

from benchmarks._common import (  # noqa: E402
    ent_coef_of,
    level_values,
    measure_checkpoints,  # noqa: E402
    write_commented_csv,
)

COLUMNS = (
    "env",
    "arm",
    "seed",
    "checkpoint_steps",
    "term",
    "mean",
    "action_std",
    "state_std",
    "ent_coef",
    "action_std_over_ent_coef",
)


def value_terms(model, observations: th.Tensor, actions: th.Tensor) -> dict[str, th.Tensor]:
    """``{"Q_d": (B,), ..., "actor": (B,)}``: every level's value in reward units and the actor's term."""
    levels = level_values(model, observations, actions)
    terms = {f"Q_{level}": values for level, values in enumerate(levels)}
    with th.no_grad():
        if hasattr(model, "_actor_value_term"):  # (a time-indexed GSAC reads n from the observations)
            terms["actor"] = model._actor_value_term(levels, observations=observations)
        else:
            terms["actor"] = levels[0]
    return terms


def critic_sensitivity(
    model, observations: np.ndarray, n_states: int = 64, n_actions: int = 128, seed: int = 0
) -> list[dict[str, float | str]]:
    """
    Per value term: mean, std across uniform actions (mean over states), std across states, and the
    across-action std divided by the entropy coefficient.

    :param model: a SAC or GSAC model (continuous actions, critics fed the [-1, 1]-scaled actions)
    :param observations: states to draw from, ``(N, obs_dim)`` (e.g. the replay buffer's)
    """
    rng = np.random.default_rng(seed)
    rows = rng.choice(len(observations), size=min(n_states, len(observations)), replace=False)
    states = th.as_tensor(observations[rows], dtype=th.float32, device=model.device)
    n_drawn = len(rows)
    action_dim = int(np.prod(model.action_space.shape))
    batch_states = states.repeat_interleave(n_actions, dim=0)
    batch_actions = th.as_tensor(
        rng.uniform(-1.0, 1.0, size=(n_drawn * n_actions, action_dim)), dtype=th.float32, device=model.device
    )
    ent_coef = ent_coef_of(model)
    results = []
    for term, values in value_terms(model, batch_states, batch_actions).items():
        grid = values.reshape(n_drawn, n_actions)
        action_std = float(grid.std(dim=1).mean())
        results.append(
            {
                "term": term,
                "mean": float(grid.mean()),
                "action_std": action_std,
                "state_std": float(grid.mean(dim=1).std()),
                "ent_coef": ent_coef,
                "action_std_over_ent_coef": action_std / ent_coef,
            }
        )
    return results


def buffer_observations(path: Path) -> np.ndarray:
    """The stored observations of a replay-buffer checkpoint (``benchmarks/_common.save_replay_buffer``)."""
    with np.load(path) as data:
        observations = data["array:observations"]
    return observations.reshape(-1, observations.shape[-1])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results/mujoco"))
    parser.add_argument("--states", type=int, default=64, help="states drawn from each replay buffer")
    parser.add_argument("--actions", type=int, default=128, help="uniform actions per state")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    rows = measure_checkpoints(
        args.results,
        lambda env_id, model, checkpoint: critic_sensitivity(
            model, buffer_observations(checkpoint / "replay_buffer.npz"), args.states, args.actions
        ),
    )
    arguments = " ".join(argv if argv is not None else sys.argv[1:])
    command = f"python benchmarks/critic_sensitivity.py {arguments}".rstrip()
    write_commented_csv(args.results / "critic_sensitivity.csv", rows, COLUMNS, command)
    print(f"wrote {args.results / 'critic_sensitivity.csv'}")


if __name__ == "__main__":
    main()
