"""How concentrated trained policies are: the mean log-density of their own actions.

For the newest complete checkpoint of every run of a comparison folder (``sb3-delayed compare``,
``benchmarks/mujoco.py``; models kept under ``RESULTS/models/``), roll out the deterministic policy for
``--steps`` steps (resetting on episode end) and report, over the visited states, the mean ``log pi(a|s)``
of actions sampled from the policy (gSDE policies: one exploration matrix drawn per checkpoint), the mean
``log_std`` of its Gaussian and the share of sampled actions within 0.01 of the action bounds (tanh
saturation). ``-alpha log pi`` is the entropy bonus per step that SAC's targets back up: a positive mean
``log pi`` makes it a per-step cost, which an episode that ends stops paying. SAC's entropy target
``-dim(A)`` corresponds to a mean ``log pi`` of ``dim(A)``.

    python benchmarks/policy_entropy.py --results results/mujoco_default   # -> RESULTS/policy_entropy.csv
    python benchmarks/policy_entropy.py --results results/mountaincar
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

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch as th  # noqa: E402

from benchmarks._common import measure_checkpoints, write_commented_csv  # noqa: E402

COLUMNS = ("env", "arm", "seed", "checkpoint_steps", "mean_log_pi", "mean_log_std", "saturated_share")


def policy_statistics(model, env_id: str, steps: int, seed: int = 0) -> dict[str, float]:
    """Mean log pi, mean log_std and saturated share of sampled actions over a deterministic rollout."""
    env = gym.make(env_id)
    observation, _ = env.reset(seed=seed)
    observations = []
    for _ in range(steps):
        observations.append(observation)
        action, _ = model.predict(observation, deterministic=True)
        observation, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            observation, _ = env.reset()
    env.close()
    batch = th.as_tensor(np.asarray(observations), dtype=th.float32, device=model.device)
    if model.actor.use_sde:
        th.manual_seed(seed)
        model.actor.reset_noise()  # one exploration matrix for the whole batch, as in one rollout
    with th.no_grad():
        _, log_std, _ = model.actor.get_action_dist_params(batch)
        actions, log_prob = model.actor.action_log_prob(batch)  # actions in [-1, 1] (tanh-squashed)
    return {
        "mean_log_pi": float(log_prob.mean()),
        "mean_log_std": float(log_std.detach().mean()),
        "saturated_share": float((actions.abs() > 0.99).float().mean()),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results/mujoco_default"))
    parser.add_argument("--steps", type=int, default=500, help="rollout steps per checkpoint")
    args = parser.parse_args(argv)
    th.set_num_threads(1)
    rows = measure_checkpoints(
        args.results, lambda env_id, model, checkpoint: [policy_statistics(model, env_id, args.steps)]
    )
    arguments = " ".join(argv if argv is not None else sys.argv[1:])
    command = f"python benchmarks/policy_entropy.py {arguments}".rstrip()
    write_commented_csv(args.results / "policy_entropy.csv", rows, COLUMNS, command)
    print(f"wrote {args.results / 'policy_entropy.csv'}")


if __name__ == "__main__":
    main()
