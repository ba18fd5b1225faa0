"""Which goal each candidate criterion prefers from the contested cells of the every-step mazes (and when it
plans to arrive on the terminating ones).

A screen that needs no training: from a maze study's ``geometry.csv`` (the scripted controller's arrival
steps at both goals from every cell), the value of going to each goal under a criterion ``w(t)`` is the
tail sum of its weights from the arrival on (a goal pays every step for ever as the learners see it:
``sum_{t >= t_goal - 1} w(t)``, times 1.0 for the best goal and 0.8 for the deceptive one). The margin
``V_best / V_deceptive - 1`` is positive where the criterion prefers the best goal. Criteria: SAC's
geometric discounts, GSAC's ``Phi_1`` (equal gammas 0.99), the weightings ``Phi_0 + w Phi_1`` between the
two (delay 1, ``delay_weights=[1, w]``) and the monotone weightings
``DelayedDiscount.toward_geometric(0.99, target, D)`` (the horizon of ``target`` with the bootstraps of 0.99).

Each criterion's shape goes beside its margins: ``present_weight = w(0) / sum_t w(t)``, how much the
current step counts per unit of the criterion's mass (a per-step cost of the action being chosen weighs
this much in the actor's objective; SAC at 0.99: 0.01), ``peak_over_present = max_t w(t) / w(0)`` (1 for a
decreasing, time-consistent weighting; above 1 the current step counts less than a later one), the
step of that peak, and the mean delay ``sum_t t w(t) / sum_t w(t)`` (the horizon).

On the every-step mazes ``margin_within_limit`` is the margin of the same criterion counted only up to the
time limit ``T`` (``sum_{t_goal - 1 <= t < T} w(t)``): the objective of ``criterion_origin="episode"``, which
ends the criterion at the time limit, and of any agent for which the time limit ends the task (SAC with the
time left observed and ``handle_timeout_termination=False``). A far goal that pays for fewer steps before the
limit can lose there what it wins for ever.

On the terminating mazes (the folder's ``env_kwargs.json`` says ``goal_payment="once_terminal"``) a goal
pays once, on arrival, and ends the episode, so the value of a goal is one weight: the criterion counted
from the episode start (``criterion_origin="episode"``, the time limit ending it) can time its arrival, and
enters at ``argmax_{t_goal <= t <= T} w(t - 1)`` (``T`` the time limit), worth that weight times the goal's
reward: ``margin`` and the planned ``arrival_best`` / ``arrival_deceptive`` steps are those of that plan.
``margin_asap`` is the margin of arriving as soon as possible, the plan of a non-increasing criterion (a
stationary agent under a rising one postpones at every step instead: it has no plan).

    python benchmarks/maze_criteria.py --out results/mazes_every_step_50k
    python benchmarks/maze_criteria.py --out results/mazes_once_terminal_100k

Writes ``criteria_margins.csv`` (one row per contested cell and criterion) and ``criteria_shape.csv``
(one row per criterion: its shape and how many contested cells prefer the best goal) next to
``geometry.csv``.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

if __package__ in (None, ""):
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks._common import read_json, write_commented_csv  # noqa: E402
from sb3_delayed import DelayedDiscount  # noqa: E402
from sb3_delayed.experiments.maze_geometry import MAZES, contested_geometry  # noqa: E402

#: reward per step of the deceptive goal relative to the best goal's (the mazes' design)
DECEPTIVE_REWARD = 0.8
HORIZON = 20_000  # long enough for every tail sum here (0.997^20000 ~ 1e-26)


def criteria() -> dict[str, DelayedDiscount]:
    """The screened criteria, by name."""
    named = {f"gamma {gamma}": DelayedDiscount([gamma]) for gamma in (0.99, 0.995, 0.997)}
    named["Phi_1 (0.99, 0.99)"] = DelayedDiscount([0.99, 0.99])
    for weight in (0.02, 0.05, 0.1):
        named[f"Phi_0 + {weight} Phi_1 (0.99, 0.99)"] = DelayedDiscount([0.99, 0.99], [1.0, weight])
    for target in (0.995, 0.997):
        named[f"toward_geometric(0.99, {target}, D=5)"] = DelayedDiscount.toward_geometric(0.99, target, 5)
    # the depth trained on the mazes (D=3), the cheapest (D=1), and D=3 aimed further
    for target, depth in ((0.997, 1), (0.997, 3), (0.999, 3)):
        discount = DelayedDiscount.toward_geometric(0.99, target, depth)
        named[f"toward_geometric(0.99, {target}, D={depth})"] = discount
    return named


def margin(discount: DelayedDiscount, steps_to_best: int, steps_to_deceptive: int) -> float:
    """``V_best / V_deceptive - 1`` for goals that pay every step from their arrival on."""
    tail = np.cumsum(discount.eta(HORIZON)[::-1])[::-1]
    return float(tail[steps_to_best - 1] / (DECEPTIVE_REWARD * tail[steps_to_deceptive - 1]) - 1.0)


def margin_within_limit(
    discount: DelayedDiscount, steps_to_best: int, steps_to_deceptive: int, time_limit: int
) -> float:
    """``V_best / V_deceptive - 1`` for goals that pay every step from their arrival up to the time limit."""
    tail = np.cumsum(discount.eta(time_limit)[::-1])[::-1]
    return float(tail[steps_to_best - 1] / (DECEPTIVE_REWARD * tail[steps_to_deceptive - 1]) - 1.0)


def terminal_plan(discount: DelayedDiscount, steps_to_goal: int, time_limit: int) -> tuple[int, float]:
    """The arrival step of the episode criterion's plan for a goal paid once on arrival (the step whose
    weight is largest among those it can arrive at before the time limit) and that weight."""
    eta = discount.eta(time_limit)
    step = steps_to_goal + int(np.argmax(eta[steps_to_goal - 1 :]))
    return step, float(eta[step - 1])


def terminal_row(discount: DelayedDiscount, steps_to_best: int, steps_to_deceptive: int, limit: int) -> dict:
    """Margins and planned arrivals of a criterion for goals paid once on arrival (see the module's doc)."""
    (arrival_best, best), (arrival_deceptive, deceptive) = (
        terminal_plan(discount, steps, limit) for steps in (steps_to_best, steps_to_deceptive)
    )
    eta = discount.eta(limit)
    asap = eta[steps_to_best - 1] / (DECEPTIVE_REWARD * eta[steps_to_deceptive - 1]) - 1.0
    return {"margin": round(best / (DECEPTIVE_REWARD * deceptive) - 1.0, 4), "arrival_best": arrival_best,
            "arrival_deceptive": arrival_deceptive, "margin_asap": round(float(asap), 4)}  # fmt: skip


def shape(discount: DelayedDiscount) -> dict[str, float]:
    """The present weight, the hump (peak over present weight, peak step) and the mean delay of ``w(t)``."""
    eta = discount.eta(HORIZON)
    mass = eta.sum()
    return {
        "present_weight": round(float(eta[0] / mass), 6),
        "peak_over_present": round(float(eta.max() / eta[0]), 3),
        "peak_step": int(eta.argmax()),
        "mean_delay": round(float(np.arange(HORIZON) @ eta / mass), 1),
    }


def main(argv: list[str] | None = None) -> list[dict[str, object]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/mazes_every_step_50k", help="a maze study's folder")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if not (out / "geometry.csv").is_file():
        raise FileNotFoundError(f"{out / 'geometry.csv'} not found: run benchmarks/mazes.py there first")
    terminating = (read_json(out / "env_kwargs.json") or {}).get("goal_payment") == "once_terminal"
    rows = []
    for row in contested_geometry(out):
        steps = int(row["steps_to_best"]), int(row["steps_to_deceptive"])
        limit = gym.spec(MAZES[row["maze"]]).max_episode_steps
        for name, discount in criteria().items():
            values = (
                terminal_row(discount, *steps, limit)
                if terminating
                else {
                    "margin": margin(discount, *steps),
                    "margin_within_limit": round(margin_within_limit(discount, *steps, limit), 4),
                }
            )
            rows.append({"maze": row["maze"], "row": row["row"], "col": row["col"],
                         "steps_to_best": steps[0], "steps_to_deceptive": steps[1], "criterion": name,
                         **values, "margin": round(values["margin"], 4),
                         "prefers": "best" if values["margin"] >= 0 else "deceptive"})  # fmt: skip
    command = f"python benchmarks/maze_criteria.py {shlex.join(sys.argv[1:] if argv is None else argv)}"
    write_commented_csv(out / "criteria_margins.csv", rows, list(rows[0]), command)
    shapes = []
    for name, discount in criteria().items():
        margins = [r for r in rows if r["criterion"] == name]
        best = sum(r["prefers"] == "best" for r in margins)
        within = {} if terminating else {
            "prefer_best_within_limit": sum(r["margin_within_limit"] >= 0 for r in margins),
            "max_margin_within_limit": max(r["margin_within_limit"] for r in margins),
        }
        shapes.append({"criterion": name, **shape(discount), "contested_cells": len(margins),
                       "prefer_best": best, "min_margin": min(r["margin"] for r in margins),
                       **within})  # fmt: skip
        values = ", ".join(f"{r['margin']:+.3f}" for r in margins)
        if terminating:  # (the episode criterion's plan)
            values += "; arrival planned at the best goal: " + " ".join(
                f"{r['arrival_best']}" for r in margins
            )
        print(f"{name:<36} best goal from {best} of {len(margins)} contested cells: {values}")
    write_commented_csv(out / "criteria_shape.csv", shapes, list(shapes[0]), command)
    print(f"wrote {os.path.join(args.out, 'criteria_margins.csv')} and criteria_shape.csv")
    return rows


if __name__ == "__main__":
    main()
