"""Where a trained MuJoCo agent's return goes: episode length, reward terms, entropy cost, critic levels.

For the newest complete checkpoint of every run of ``benchmarks/mujoco.py`` (``--envs``, ``--arms``,
``--seeds`` select), ``--episodes`` episodes of the stochastic policy (the behaviour the critics learn
from) and as many of the deterministic one (the evaluation's), from ``env.reset(seed=k)``, k = 0, 1, ...:

- ``episode_terms.csv``, per run and mode: mean episode length and the share ended by termination
  (not the time limit); the mean per-step reward and each of its terms (the env's ``info["reward_*"]``:
  survive, forward, ctrl, contact); the entropy coefficient ``alpha``, the mean per-step entropy cost
  ``-alpha log pi(a|s)`` at the visited states (the sampled actions' own ``log pi`` in the stochastic mode,
  a fresh sample's in the deterministic one) and the soft reward ``r - alpha log pi`` the critics add up.
  A negative soft reward makes ending the episode (nothing after it) worth more than going on.
- ``episode_levels.csv``, stochastic mode, per critic level ``d``: the critic's ``Q_d(s_0, a_0)`` (min over
  twins, reward units) at the episodes' starts against the Monte Carlo soft value
  ``sum_t Phi_d(t) r_t - alpha sum_{t>=1} Phi_d(t) log pi_t``, plus the bootstrapped tail
  ``sum_i (Gamma^T)[i, d] V_i(s_T)`` when the time limit cut the episode, with its reward and entropy parts.
- ``episode_terms.png``: per env, each arm's per-step reward, control cost, entropy cost and soft reward
  (stochastic mode, mean over seeds) and its mean episode length.

``--levels-from FOLDER ...`` measures nothing: it reads those folders' ``episode_levels.csv`` and writes
``level_bias.csv`` and ``level_bias.png`` to ``--out``, each level's ``Q_d(s_0, a_0)`` over its Monte Carlo
value (the reward part for an arm whose targets drop the entropy bonus, the soft value otherwise), per run.

    python benchmarks/episode_terms.py --results results/mujoco_default --envs Ant-v5 Hopper-v5
    python benchmarks/episode_terms.py --results results/mujoco_default --seeds 0 1 --out <folder>
    python benchmarks/episode_terms.py --levels-from <folder> <folder> --envs Ant-v5 --arms ... --out <folder>
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    # run as a script: benchmarks/mujoco.py must not shadow the ``mujoco`` package
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import torch as th  # noqa: E402

from benchmarks._common import (  # noqa: E402
    ARM_SHORT_LABELS,
    ARM_SPECS,
    ent_coef_of,
    level_values,
    measure_checkpoints,  # noqa: E402
    read_commented_csv,
    write_commented_csv,
)
from benchmarks.maze_diagnostics import model_levels, sample_actions  # noqa: E402
from sb3_delayed.discount import DelayedDiscount  # noqa: E402

REWARD_TERMS = ("reward_survive", "reward_forward", "reward_ctrl", "reward_contact")
HEAD = ("env", "arm", "seed", "checkpoint_steps")
TERM_COLUMNS = (
    *HEAD, "mode", "episodes", "mean_length", "terminated_share", "mean_return", "reward_per_step",
    *(f"{term}_per_step" for term in REWARD_TERMS), "ent_coef", "entropy_cost_per_step",
    "soft_reward_per_step",
)  # fmt: skip
LEVEL_COLUMNS = (
    *HEAD,
    "level",
    "episodes",
    "mean_q",
    "mean_mc",
    "mean_mc_reward_part",
    "mean_mc_entropy_part",
)


def rollout(model: Any, env_id: str, deterministic: bool, seed: int) -> dict[str, Any]:
    """One episode (time limit kept): visited states, the actions' ``log pi``, rewards and reward terms."""
    env = gym.make(env_id)
    observation, _ = env.reset(seed=seed)
    observations, actions, log_probs, rewards = [], [], [], []
    terms: dict[str, list[float]] = defaultdict(list)
    terminated = truncated = False
    while not (terminated or truncated):
        observations.append(observation)
        if deterministic:
            with th.no_grad():
                obs = th.as_tensor(observation[None], dtype=th.float32, device=model.device)
                action = model.actor(obs, deterministic=True).cpu().numpy()[0]
            log_prob = np.nan
        else:
            sampled, sampled_log_prob = sample_actions(model, observation[None].astype(np.float32))
            action, log_prob = sampled[0], float(sampled_log_prob[0])
        actions.append(action)
        log_probs.append(log_prob)
        # the actor acts in [-1, 1]; the env in its own bounds (as SB3's predict does)
        observation, reward, terminated, truncated, info = env.step(model.policy.unscale_action(action))
        rewards.append(float(reward))
        for key, value in info.items():
            if key.startswith("reward_"):
                terms[key].append(float(value))
    env.close()
    return {
        "observations": np.asarray(observations, dtype=np.float32),
        "actions": np.asarray(actions, dtype=np.float32),
        "log_probs": np.asarray(log_probs),
        "rewards": np.asarray(rewards),
        "terms": {key: np.asarray(values) for key, values in terms.items()},
        "terminated": bool(terminated),
        "final_observation": np.asarray(observation, dtype=np.float32),
    }


def soft_level_values(
    discount: DelayedDiscount,
    rewards: np.ndarray,
    log_probs: np.ndarray,
    ent_coef: float,
    tail_values: np.ndarray | None,
) -> dict[str, np.ndarray]:
    """
    Monte Carlo soft value of every level from the episode's start, ``(D+1,)`` each: ``reward`` part
    ``sum_t Phi_d(t) r_t``, ``entropy`` part ``-alpha sum_{t>=1} Phi_d(t) log pi_t`` (the first action's
    entropy is not in ``Q(s_0, a_0)``) and ``total`` = both plus the tail ``sum_i (Gamma^T)[i, d] V_i(s_T)``
    (``tail_values`` = ``V_i(s_T)``; ``None`` for a terminated episode, after which nothing is earned).
    """
    horizon = len(rewards)
    phi = discount.phi(horizon)  # (D+1, T)
    reward_part = phi @ rewards
    entropy_part = -ent_coef * (phi[:, 1:] @ log_probs[1:])
    total = reward_part + entropy_part
    if tail_values is not None:
        total = total + np.asarray(tail_values) @ discount.gamma_power(horizon)
    return {"reward": reward_part, "entropy": entropy_part, "total": total}


def episode_rows(model: Any, env_id: str, episodes: int) -> tuple[list[dict], list[dict]]:
    """A model's rows of ``episode_terms.csv`` (one per mode) and ``episode_levels.csv`` (one per level)."""
    ent_coef = ent_coef_of(model)
    gammas, _, _ = model_levels(model)
    discount = DelayedDiscount(gammas)
    term_rows, level_parts = [], defaultdict(list)
    for mode in ("stochastic", "deterministic"):
        runs = [rollout(model, env_id, mode == "deterministic", seed) for seed in range(episodes)]
        visited = np.concatenate([run["observations"] for run in runs])
        if mode == "stochastic":
            log_probs = np.concatenate([run["log_probs"] for run in runs])
        else:  # the deterministic actions have no density: a fresh sample's log pi at the same states
            log_probs = sample_actions(model, visited)[1]
        rewards = np.concatenate([run["rewards"] for run in runs])
        entropy_cost = -ent_coef * float(log_probs.mean())
        row = {
            "mode": mode,
            "episodes": episodes,
            "mean_length": float(np.mean([len(run["rewards"]) for run in runs])),
            "terminated_share": float(np.mean([run["terminated"] for run in runs])),
            "mean_return": float(np.mean([run["rewards"].sum() for run in runs])),
            "reward_per_step": float(rewards.mean()),
            "ent_coef": ent_coef,
            "entropy_cost_per_step": entropy_cost,
            "soft_reward_per_step": float(rewards.mean()) + entropy_cost,
        }
        for term in REWARD_TERMS:
            if term in runs[0]["terms"]:
                row[f"{term}_per_step"] = float(np.concatenate([run["terms"][term] for run in runs]).mean())
        term_rows.append(row)
        if mode != "stochastic":
            continue
        for run in runs:
            q_start = level_values(model, run["observations"][:1], run["actions"][:1])[:, 0]
            tail = None
            if not run["terminated"]:  # cut by the time limit: the learner bootstraps V_i(s_T)
                final = run["final_observation"][None]
                tail_action, tail_log_prob = sample_actions(model, final)
                tail = level_values(model, final, tail_action)[:, 0] - ent_coef * tail_log_prob[0]
            parts = soft_level_values(discount, run["rewards"], run["log_probs"], ent_coef, tail)
            level_parts["q"].append(q_start)
            for name, values in parts.items():
                level_parts[name].append(values)
    means = {name: np.mean(values, axis=0) for name, values in level_parts.items()}
    level_rows = [
        {
            "level": level,
            "episodes": episodes,
            "mean_q": float(means["q"][level]),
            "mean_mc": float(means["total"][level]),
            "mean_mc_reward_part": float(means["reward"][level]),
            "mean_mc_entropy_part": float(means["entropy"][level]),
        }
        for level in range(len(gammas))
    ]
    return term_rows, level_rows


def plot_terms(rows: list[dict], path: Path) -> None:
    """Per env: every arm's per-step reward, entropy cost and soft reward (stochastic mode, seeds' mean)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stochastic = [row for row in rows if row["mode"] == "stochastic"]
    envs = sorted({row["env"] for row in stochastic})
    most_arms = max(len({row["arm"] for row in stochastic if row["env"] == env_id}) for env_id in envs)
    panel_width = max(4.2, 2.6 * most_arms)  # room for the arms' names under their bars
    fig, axes = plt.subplots(1, len(envs), figsize=(panel_width * len(envs), 3.6), squeeze=False)
    keys = (("reward_per_step", "reward"), ("reward_ctrl_per_step", "of which control cost"),
            ("entropy_cost_per_step", "-alpha log pi"), ("soft_reward_per_step", "soft reward"))  # fmt: skip
    for ax, env_id in zip(axes[0], envs, strict=True):
        arms = sorted({row["arm"] for row in stochastic if row["env"] == env_id})
        labels = []
        for index, arm in enumerate(arms):
            arm_rows = [row for row in stochastic if row["env"] == env_id and row["arm"] == arm]
            for offset, (key, label) in enumerate(keys):
                values = [row[key] for row in arm_rows if row.get(key) not in (None, "")]
                if values:
                    ax.bar(index + 0.2 * (offset - 1.5), np.mean(values), width=0.18, color=f"C{offset}",
                           label=label if index == 0 else None)  # fmt: skip
            length = np.mean([row["mean_length"] for row in arm_rows])
            labels.append(f"{ARM_SHORT_LABELS.get(arm, arm)}\nlength {length:.0f}")
        ax.axhline(0.0, color="black", linewidth=0.8)
        ax.set_xticks(range(len(arms)), labels)
        ax.set_title(env_id)
        ax.set_ylabel("per step (stochastic policy)")
    legend = {}  # every term once, in the order drawn, from whichever env has it
    for ax in axes[0]:
        legend.update(zip(*reversed(ax.get_legend_handles_labels()), strict=True))
    # one row of legend when the panels are wide enough for it, two otherwise
    columns = len(legend) if panel_width * len(envs) >= 8 else max(1, (len(legend) + 1) // 2)
    if legend:
        fig.legend(list(legend.values()), list(legend), loc="upper center", ncol=columns)
    fig.tight_layout(rect=(0, 0, 1, 0.9 if columns >= len(legend) else 0.8))
    fig.savefig(path, dpi=120)
    plt.close(fig)


BIAS_COLUMNS = (*HEAD, "level", "mean_q", "reference", "mean_reference", "q_over_reference")


def level_bias_rows(level_rows: list[dict], envs=None, arms=None) -> list[dict]:
    """Each level's critic value at the start over its Monte Carlo value: the reward part where the arm's
    targets drop the entropy bonus (``backup_entropy=false`` in its ``ARM_SPECS`` entry; the critic does not
    learn the bonus), the soft value otherwise."""
    rows = []
    for row in level_rows:
        if (envs and row["env"] not in envs) or (arms and row["arm"] not in arms):
            continue
        drops_bonus = "backup_entropy=false" in ARM_SPECS.get(row["arm"], "")
        reference = "mc_reward_part" if drops_bonus else "mc_soft"
        value = float(row["mean_mc_reward_part"] if drops_bonus else row["mean_mc"])
        q = float(row["mean_q"])
        head = {key: row[key] for key in HEAD}
        rows.append({**head, "level": int(row["level"]), "mean_q": q, "reference": reference,
                     "mean_reference": value, "q_over_reference": q / value})  # fmt: skip
    return rows


def plot_level_bias(rows: list[dict], path: Path) -> None:
    """Per env: ``Q_d / MC_d`` against the level, one line per arm (the median over seeds), seeds as dots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = sorted({row["env"] for row in rows})
    fig, axes = plt.subplots(1, len(envs), figsize=(6.4 * len(envs), 4.2), squeeze=False)
    for ax, env_id in zip(axes[0], envs, strict=True):
        arms = list(dict.fromkeys(row["arm"] for row in rows if row["env"] == env_id))
        for index, arm in enumerate(arms):
            arm_rows = [row for row in rows if row["env"] == env_id and row["arm"] == arm]
            levels = sorted({row["level"] for row in arm_rows})
            ratios = {lv: [r["q_over_reference"] for r in arm_rows if r["level"] == lv] for lv in levels}
            medians = [np.median(ratios[lv]) for lv in levels]
            label = ARM_SHORT_LABELS.get(arm, arm).replace("\n", " ")
            ax.plot(levels, medians, "-o", color=f"C{index}", label=f"{label} (median of seeds)")
            jitter = 0.06 * (index - (len(arms) - 1) / 2)
            ax.scatter([r["level"] + jitter for r in arm_rows], [r["q_over_reference"] for r in arm_rows],
                       color=f"C{index}", alpha=0.35, s=14)  # fmt: skip
        ax.axhline(1.0, color="black", linewidth=0.8, linestyle="--")
        ax.axhline(0.0, color="grey", linewidth=0.6)
        ax.set_yscale("symlog", linthresh=1.0)
        ax.set_xticks(sorted({row["level"] for row in rows if row["env"] == env_id}))
        ax.set_xlabel("critic level d (its horizon grows with d)")
        ax.set_ylabel("critic value at the start / Monte Carlo value")
        ax.set_title(f"{env_id}: 1 = the critic is right, below 1 it undervalues (dots: seeds)")
        ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def level_bias(folders: list[Path], out: Path, command: str, envs=None, arms=None) -> list[dict]:
    """``level_bias.csv`` and ``level_bias.png`` in ``out`` from the ``episode_levels.csv`` of ``folders``."""
    level_rows = [row for folder in folders for row in read_commented_csv(folder / "episode_levels.csv")]
    rows = level_bias_rows(level_rows, envs, arms)
    if arms:  # the arms in the order asked
        rows.sort(key=lambda row: (arms.index(row["arm"]), int(row["seed"]), row["level"]))
    out.mkdir(parents=True, exist_ok=True)
    write_commented_csv(out / "level_bias.csv", rows, BIAS_COLUMNS, command)
    plot_level_bias(rows, out / "level_bias.png")
    return rows


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=Path("results/mujoco"))
    parser.add_argument("--envs", nargs="+", default=None, help="only these envs (default: all)")
    parser.add_argument("--arms", nargs="+", default=None, help="only these arms (default: all)")
    parser.add_argument("--seeds", nargs="+", type=int, default=None, help="only these seeds (default: all)")
    parser.add_argument("--out", type=Path, default=None, help="folder of the outputs (default: --results)")
    parser.add_argument("--episodes", type=int, default=5, help="episodes per mode and run")
    parser.add_argument("--levels-from", nargs="+", type=Path, default=None,
                        help="no episodes: level_bias.csv/.png from their episode_levels.csv")  # fmt: skip
    args = parser.parse_args(argv)
    arguments = " ".join(argv if argv is not None else sys.argv[1:])
    command = f"python benchmarks/episode_terms.py {arguments}".rstrip()
    if args.levels_from:
        out = args.out if args.out is not None else args.levels_from[0]
        level_bias(args.levels_from, out, command, args.envs, args.arms)
        print(f"wrote {out / 'level_bias.csv'} and level_bias.png")
        return
    th.set_num_threads(1)

    def measure(env_id: str, model: Any, checkpoint: Path) -> list[dict]:
        term_rows, level_rows = episode_rows(model, env_id, args.episodes)
        return [{"table": "terms", **row} for row in term_rows] + [
            {"table": "levels", **row} for row in level_rows
        ]

    tables: dict[str, list[dict]] = defaultdict(list)
    for row in measure_checkpoints(args.results, measure, envs=args.envs, arms=args.arms, seeds=args.seeds):
        tables[row.pop("table")].append(row)
    out = args.out if args.out is not None else args.results
    out.mkdir(parents=True, exist_ok=True)
    write_commented_csv(out / "episode_terms.csv", tables["terms"], TERM_COLUMNS, command)
    write_commented_csv(out / "episode_levels.csv", tables["levels"], LEVEL_COLUMNS, command)
    plot_terms(tables["terms"], out / "episode_terms.png")
    print(f"wrote {out / 'episode_terms.csv'}, episode_levels.csv and episode_terms.png")


if __name__ == "__main__":
    main()
