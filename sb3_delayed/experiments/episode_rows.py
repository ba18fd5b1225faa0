"""The per-episode CSVs of the final-model studies (``goal_success``, ``pointmaze_reach``): what an earlier
command measured, so that a rerun measures only the runs it lacks."""

from __future__ import annotations

import csv
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any


def measured_runs(
    path: Path, episodes: int, parse: Callable[[dict[str, str]], dict[str, Any]] | None = None
) -> dict[tuple[str, int, int], list[dict[str, Any]]]:
    """The rows of ``path`` by run ``(arm, seed, steps)``, each row through ``parse`` (as read when None):
    only the runs measured on the same number of ``episodes``; nothing when the file is missing."""
    if not path.is_file():
        return {}
    by_run: dict[tuple[str, int, int], list[dict[str, Any]]] = defaultdict(list)
    with open(path, newline="") as handle:
        for row in csv.DictReader(handle):
            parsed = row if parse is None else parse(row)
            by_run[(row["arm"], int(row["seed"]), int(row["steps"]))].append(parsed)
    return {run: rows for run, rows in by_run.items() if len(rows) == episodes}
