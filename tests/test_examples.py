"""Every script in examples/ runs to the end at its tiny budget (SB3_DELAYED_EXAMPLE_TINY=1).

Each runs in a subprocess from a temporary working directory, with ``--out`` pointing there when the
script writes files, so the checkout stays clean. The docs' examples page must show every script.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
# what each script writes into --out (checked after the run)
OUTPUTS = {
    "gsac_pendulum.py": ["gsac_pendulum.zip"],
    "point_maze_per_cell.py": ["point_maze_per_cell.png", "point_maze_sac.npz", "point_maze_gsac.npz"],
    "sac_vs_gsac.py": ["sac_vs_gsac.png", "sac_vs_gsac.csv"],
    "tabular_corridor.py": ["tabular_corridor.png"],
    "tabular_grid_maze.py": ["tabular_grid_maze.png"],
}
# optional extras an example needs
NEEDS = {"point_maze_per_cell.py": "gymnasium_robotics", "optuna_search.py": "optuna"}


def test_the_examples_are_found():
    names = {path.name for path in EXAMPLES}
    assert {"gsac_pendulum.py", "sac_vs_gsac.py", "tabular_corridor.py", "gsac_her.py"} <= names
    assert set(OUTPUTS) <= names


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda path: path.name)
def test_example_has_a_tiny_switch_and_a_docs_entry(path):
    source = path.read_text()
    assert "SB3_DELAYED_EXAMPLE_TINY" in source and "--tiny" in source, f"{path.name} needs a tiny budget"
    assert source.startswith('"""'), f"{path.name} should open with a docstring saying what it shows"
    assert f"examples/{path.name}" in (ROOT / "docs" / "examples.md").read_text(), (
        f"docs/examples.md does not show {path.name}"
    )


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda path: path.name)
def test_example_runs_at_a_tiny_budget(path, tmp_path):
    module = NEEDS.get(path.name)
    if module is not None and importlib.util.find_spec(module) is None:
        pytest.skip(f"{path.name} needs {module}")
    out = tmp_path / "out"
    command = [sys.executable, str(path)]
    if "--out" in path.read_text():
        command += ["--out", str(out)]
    env = dict(os.environ, SB3_DELAYED_EXAMPLE_TINY="1", MPLBACKEND="Agg", OMP_NUM_THREADS="1")
    completed = subprocess.run(command, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert completed.returncode == 0, (
        f"{path.name} failed ({completed.returncode}):\n"
        f"{completed.stdout[-3000:]}\n{completed.stderr[-3000:]}"
    )
    for name in OUTPUTS.get(path.name, []):
        assert (out / name).is_file(), f"{path.name} did not write {name}"
