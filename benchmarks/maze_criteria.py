"""Which goal each candidate criterion prefers from the contested cells of the every-step mazes.

A screen that needs no training: from a maze study's ``geometry.csv`` (the scripted controller's arrival
steps at both goals from every cell), the value of going to each goal under a criterion ``w(t)`` is the
tail sum of its weights from the arrival on (a goal pays every step for ever as the learners see it:
``sum_{t >= t_goal - 1} w(t)``, times 1.0 for the best goal and 0.8 for the deceptive one). The margin
``V_best / V_deceptive - 1`` is positive where the criterion prefers the best goal. Criteria: SAC's
geometric discounts, GSAC's ``Phi_1`` (equal gammas 0.99) and the monotone weightings
``DelayedDiscount.toward_geometric(0.99, target, D)`` (the horizon of ``target`` with the bootstraps of 0.99).

    python benchmarks/maze_criteria.py --out results/mazes_every_step_50k

Writes ``criteria_margins.csv`` next to ``geometry.csv`` (one row per contested cell and criterion).
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import shlex
import sys
from pathlib import Path

if __package__ in (None, ""):
    _here = Path(__file__).resolve().parent
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _here]
    sys.path.insert(0, str(_here.parent))

import numpy as np  # noqa: E402

from benchmarks._common import atomic_write_text  # noqa: E402
from benchmarks.mazes import contested_geometry  # noqa: E402
from sb3_delayed import DelayedDiscount  # noqa: E402

#: reward per step of the deceptive goal relative to the best goal's (the mazes' design)
DECEPTIVE_REWARD = 0.8
HORIZON = 20_000  # long enough for every tail sum here (0.997^20000 ~ 1e-26)


def criteria() -> dict[str, DelayedDiscount]:
    """The screened criteria, by name."""
    named = {f"gamma {gamma}": DelayedDiscount([gamma]) for gamma in (0.99, 0.995, 0.997)}
    named["Phi_1 (0.99, 0.99)"] = DelayedDiscount([0.99, 0.99])
    for target in (0.995, 0.997):
        named[f"toward_geometric(0.99, {target}, D=5)"] = DelayedDiscount.toward_geometric(0.99, target, 5)
    return named


def margin(discount: DelayedDiscount, steps_to_best: int, steps_to_deceptive: int) -> float:
    """``V_best / V_deceptive - 1`` for goals that pay every step from their arrival on."""
    tail = np.cumsum(discount.eta(HORIZON)[::-1])[::-1]
    return float(tail[steps_to_best - 1] / (DECEPTIVE_REWARD * tail[steps_to_deceptive - 1]) - 1.0)


def main(argv: list[str] | None = None) -> list[dict[str, object]]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/mazes_every_step_50k", help="a maze study's folder")
    args = parser.parse_args(argv)
    out = Path(args.out)
    if not (out / "geometry.csv").is_file():
        raise FileNotFoundError(f"{out / 'geometry.csv'} not found: run benchmarks/mazes.py there first")
    rows = []
    for row in contested_geometry(out):
        steps = int(row["steps_to_best"]), int(row["steps_to_deceptive"])
        for name, discount in criteria().items():
            value = margin(discount, *steps)
            prefers = "best" if value >= 0 else "deceptive"
            rows.append({"maze": row["maze"], "row": row["row"], "col": row["col"],
                         "steps_to_best": steps[0], "steps_to_deceptive": steps[1], "criterion": name,
                         "margin": round(value, 4), "prefers": prefers})  # fmt: skip
    text = io.StringIO()
    text.write(f"# python benchmarks/maze_criteria.py {shlex.join(sys.argv[1:] if argv is None else argv)}\n")
    writer = csv.DictWriter(text, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(out / "criteria_margins.csv", text.getvalue())
    for name in criteria():
        margins = [r for r in rows if r["criterion"] == name]
        best = sum(r["prefers"] == "best" for r in margins)
        values = ", ".join(f"{r['margin']:+.3f}" for r in margins)
        print(f"{name:<36} best goal from {best} of {len(margins)} contested cells: {values}")
    print(f"wrote {os.path.join(args.out, 'criteria_margins.csv')}")
    return rows


if __name__ == "__main__":
    main()
