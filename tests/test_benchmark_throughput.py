"""The throughput benchmark runs its arms (GSAC's bf16 arm included) and redraws its figure from the CSV."""

import csv
import subprocess
import sys
from pathlib import Path

import pytest

from sb3_delayed.gsac.precision import cpu_supports_bf16

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "throughput.py"


def run(*args: str) -> None:
    subprocess.run([sys.executable, str(SCRIPT), *args], check=True, capture_output=True, text=True)


@pytest.mark.skipif(not cpu_supports_bf16(), reason="this CPU has no bfloat16 instructions")
def test_throughput_arms_and_plot_only(tmp_path: Path):
    arms = ["SAC", "SAC fused FTZ bf16", "GSAC d0", "GSAC d0 bf16"]
    run("--envs", "Pendulum-v1", "--rounds", "2", "--steps", "10", "--learning-starts", "64", "--no-memory",
        "--cpu", "-1", "--out", str(tmp_path), "--algorithms", *arms)  # fmt: skip
    with open(tmp_path / "summary.csv", newline="") as file:
        summary = list(csv.DictReader(file))
    assert [row["algorithm"] for row in summary] == arms
    sac = summary[0]
    assert float(sac["ratio_wall"]) == 1.0 and float(sac["ratio_cpu"]) == 1.0
    assert all(float(row["steps_per_s"]) > 0 for row in summary)
    with open(tmp_path / "throughput.csv", newline="") as file:
        assert len(list(csv.DictReader(file))) == 2 * len(arms)  # one row per arm and round
    (tmp_path / "throughput.png").unlink()
    run("--plot-only", "--out", str(tmp_path))
    assert (tmp_path / "throughput.png").stat().st_size > 0


def test_the_default_arm_and_its_guard(tmp_path: Path):
    # whatever the speeds, the guard line and the exit status follow the ratio the summary holds
    command = [sys.executable, str(SCRIPT), "--envs", "Pendulum-v1", "--rounds", "1", "--steps", "10",
               "--learning-starts", "64", "--no-memory", "--cpu", "-1", "--out", str(tmp_path), "--guard",
               "--algorithms", "SAC", "GSAC default"]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True)
    with open(tmp_path / "summary.csv", newline="") as file:
        default = {row["algorithm"]: row for row in csv.DictReader(file)}["GSAC default"]
    slower = float(default["ratio_wall"]) < 1.0
    assert ("GUARD: GSAC's default makes" in done.stdout) is slower
    assert done.returncode == (1 if slower else 0), done.stderr
