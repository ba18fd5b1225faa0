"""Training throughput of SB3's SAC, SBX's SAC (JAX) and GSAC (delay 0, 1, 2; both layouts), side by side.

Every model is built with the same networks (256, 256), batch 256, train_freq 1 and gradient_steps 1,
warmed up past ``learning_starts``, then timed for ``--steps`` environment steps per round. The
algorithms are alternated inside each round (in a rotated order) so that a varying machine load
hits all of them alike; ratios to SAC (and to SBX SAC) are taken within a round and their median is
reported. The process runs on one CPU core (``--cpu``; every arm alike, so that neither JAX's asynchronous
dispatch nor a second BLAS thread can use the other core), with one torch thread and XLA's CPU client
restricted to one thread (``XLA_FLAGS``, set before JAX is imported). The SBX arm needs the ``perf``
extra (``pip install .[perf]``, i.e. ``sbx-rl``); without JAX it is skipped with a message.
Peak memory is the peak resident set size of a fresh process per algorithm whose replay buffer
(``--buffer-size`` transitions) has been written in full, after a few hundred updates.

    python benchmarks/throughput.py --envs Pendulum-v1 Hopper-v5 --rounds 3 --steps 300

Writes ``results/throughput/throughput.csv``, ``memory.csv``, ``throughput.png`` and ``COMMAND.txt``.
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import os
import subprocess
import sys
import time

# benchmarks/ holds scripts named like libraries (e.g. mujoco.py): keep them from shadowing imports
_here = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [path for path in sys.path if os.path.abspath(path or os.curdir) != _here]
sys.path.insert(0, os.path.dirname(_here))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch as th  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from tqdm import tqdm  # noqa: E402

from benchmarks._common import SAC_G997_NOENT_N8_ARGS, TOWARD_999_NOENT_N8_ARGS  # noqa: E402
from sb3_delayed import GSAC  # noqa: E402
from sb3_delayed.gsac.precision import denormals_flushed, matmul_precision  # noqa: E402

# one XLA CPU thread (must be set before jax is imported, which happens only for the SBX arm, so
# that the other arms' processes do not carry JAX's memory)
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
HAVE_SBX = all(importlib.util.find_spec(module) is not None for module in ("jax", "sbx"))

# name -> GSAC arguments (None: SB3's SAC). GSAC's Adam runs fused and its train() flushes denormals by
# default; "SAC fused" gives stock SAC the same optimizer option and "SAC fused FTZ" both, to show how
# much of a ratio these generic options explain (the targets are against stock SAC). "bf16": float32
# matrix products of bfloat16-rounded inputs inside train() (GSAC's matmul_precision="bf16"), given to
# SAC as well ("SAC fused FTZ bf16") for the same reason.

# the delay arms time the paper's one-hot criterion Phi_D, GSAC's default when they were measured; the
# default Phi_0 + 0.1 Phi_1 also evaluates level 0's twins in the actor's pass
PHI_1, PHI_2 = [0.0, 1.0], [0.0, 0.0, 1.0]
ALGORITHMS: dict[str, dict | None] = {
    "SAC": None,
    "SAC fused": None,
    "SAC fused FTZ": None,
    "SAC fused FTZ bf16": None,
    "SBX SAC": None,
    "GSAC default": dict(),  # GSAC("MlpPolicy", env): what a user who swaps SAC for GSAC gets
    "GSAC default shared": dict(critic_layout="shared"),
    "GSAC d0": dict(delay=0),
    # the maze study's best candidate for one default: SAC's update at gamma 0.997, targets without the
    # entropy bonus, 8-step windows (their sampling is the cost it adds)
    "GSAC d0 noent n8": dict(SAC_G997_NOENT_N8_ARGS),
    # its GSAC counterpart: the decreasing D=3 criterion toward gamma 0.999 from 0.99 levels, same two changes
    "GSAC d3 toward999 noent n8": dict(TOWARD_999_NOENT_N8_ARGS),
    "GSAC d3 toward999 noent n8 shared": dict(TOWARD_999_NOENT_N8_ARGS, critic_layout="shared"),
    "GSAC d1 separate": dict(delay=1, delay_weights=PHI_1, critic_layout="separate"),
    "GSAC d1 shared": dict(delay=1, delay_weights=PHI_1, critic_layout="shared"),
    "GSAC d2 separate": dict(delay=2, delay_weights=PHI_2, critic_layout="separate"),
    "GSAC d2 shared": dict(delay=2, delay_weights=PHI_2, critic_layout="shared"),
    "GSAC d0 bf16": dict(delay=0, matmul_precision="bf16"),
    "GSAC d1 separate bf16": dict(
        delay=1, delay_weights=PHI_1, critic_layout="separate", matmul_precision="bf16"
    ),
    "GSAC d1 shared bf16": dict(
        delay=1, delay_weights=PHI_1, critic_layout="shared", matmul_precision="bf16"
    ),
}
TARGETS = {"GSAC d0": 1.5, "GSAC d1 shared": 1.3, "GSAC d1 separate": 1.0, "GSAC default": 1.0}
#: the quick run a user can make in about two minutes (``--quick``): Pendulum, no memory processes
QUICK = dict(envs=["Pendulum-v1"], rounds=3, steps=200, learning_starts=300, buffer_size=100_000)
QUICK_ALGORITHMS = ["SAC", "GSAC default", "GSAC default shared", "GSAC d1 separate", "GSAC d0", "SBX SAC"]
TARGETS.update({f"{name} bf16": target for name, target in TARGETS.items()})


class FlushingSAC(SAC):
    """SB3's SAC whose ``train`` flushes denormal floats, as GSAC's does by default, and runs its matrix
    products at ``matmul_precision`` (None: torch's setting) as GSAC's option does (reference arms)."""

    matmul_precision: str | None = None

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        with denormals_flushed(), matmul_precision(self.matmul_precision):
            super().train(gradient_steps, batch_size)


def make_model(name: str, env_id: str, learning_starts: int, buffer_size: int, seed: int = 0):
    common = dict(
        learning_starts=learning_starts,
        batch_size=256,
        train_freq=1,
        gradient_steps=1,
        buffer_size=buffer_size,
        policy_kwargs={"net_arch": [256, 256]},
        seed=seed,
        verbose=0,
    )
    if name == "SBX SAC":
        from sbx import SAC as SBXSAC

        return SBXSAC("MlpPolicy", env_id, **common)
    options = ALGORITHMS[name]
    if options is None:
        if name.startswith("SAC fused"):
            common["policy_kwargs"] = {**common["policy_kwargs"], "optimizer_kwargs": {"fused": True}}
        if not name.startswith("SAC fused FTZ"):
            return SAC("MlpPolicy", env_id, **common)
        model = FlushingSAC("MlpPolicy", env_id, **common)
        model.matmul_precision = "bf16" if name.endswith("bf16") else None
        return model
    return GSAC("MlpPolicy", env_id, **options, **common)


def memory_child(name: str, env_id: str, buffer_size: int, learning_starts: int) -> None:
    """Runs in a fresh process: fill the buffer's memory, train, print the peak RSS (MiB) as JSON."""
    th.set_num_threads(1)
    model = make_model(name, env_id, learning_starts, buffer_size)
    buffer = model.replay_buffer
    for array in (
        buffer.observations,
        buffer.next_observations,
        buffer.actions,
        buffer.rewards,
        buffer.dones,
        buffer.timeouts,
    ):
        array.fill(0)  # makes every page resident, as a full buffer would be
    model.learn(learning_starts + 200)
    # VmHWM: peak RSS of this process image (ru_maxrss would carry the forking parent's peak over exec)
    with open("/proc/self/status") as status:
        fields = dict(line.split(":", 1) for line in status)
    print(json.dumps({"peak_rss_mib": int(fields["VmHWM"].split()[0]) / 1024}))


def measure_memory(
    names: list[str], env_id: str, buffer_size: int, learning_starts: int, cpu: int
) -> dict[str, float]:
    peaks = {}
    for name in names:
        command = [
            sys.executable,
            __file__,
            "--memory-child",
            name,
            "--envs",
            env_id,
            "--cpu",
            str(cpu),
            "--buffer-size",
            str(buffer_size),
            "--learning-starts",
            str(learning_starts),
        ]
        output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
        peaks[name] = json.loads(output.strip().splitlines()[-1])["peak_rss_mib"]
    return peaks


def plot_summary(summary: list[dict], path: str) -> None:
    """Bars of every arm's median per-round ratio to SAC (wall clock and CPU time), targets as black lines."""
    envs = list(dict.fromkeys(entry["env"] for entry in summary))
    n_arms = max(sum(entry["env"] == env_id for entry in summary) for env_id in envs)
    width = max(5.5, 0.6 * n_arms + 1.5)
    fig, axes = plt.subplots(1, len(envs), figsize=(width * len(envs), 4.6), squeeze=False)
    for axis, env_id in zip(axes[0], envs, strict=True):
        entries = [e for e in summary if e["env"] == env_id]
        positions = np.arange(len(entries))
        axis.bar(positions - 0.2, [float(e["ratio_wall"]) for e in entries], 0.4, label="wall clock")
        axis.bar(positions + 0.2, [float(e["ratio_cpu"]) for e in entries], 0.4, label="process CPU time")
        for position, entry in zip(positions, entries, strict=True):
            if entry["algorithm"] in TARGETS:
                axis.hlines(TARGETS[entry["algorithm"]], position - 0.45, position + 0.45, colors="k")
        labels = [e["algorithm"].replace("GSAC ", "") for e in entries]
        axis.set_xticks(positions, labels, rotation=40, ha="right", rotation_mode="anchor")
        axis.set(title=f"{env_id}: env-steps/s relative to SAC", ylabel="ratio (median of rounds)")
        axis.axhline(1.0, color="grey", lw=0.5)
        axis.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=["Pendulum-v1", "Hopper-v5"])
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--steps", type=int, default=300, help="env steps timed per algorithm and round")
    parser.add_argument("--learning-starts", type=int, default=300)
    parser.add_argument("--buffer-size", type=int, default=1_000_000)
    parser.add_argument("--out", default="results/throughput")
    parser.add_argument(
        "--note",
        default="the machine was shared with other jobs",
        help="what else ran on the machine, written to COMMAND.txt",
    )
    parser.add_argument(
        "--algorithms",
        nargs="+",
        default=None,
        choices=list(ALGORITHMS),
        help="arms to run (default: all of ALGORITHMS, SBX SAC if installed)",
    )
    parser.add_argument(
        "--cpu",
        type=int,
        default=0,
        help="run on this CPU core only (every arm and memory child alike); -1: no pinning",
    )
    parser.add_argument("--no-memory", action="store_true", help="skip the peak-memory processes")
    parser.add_argument("--memory-child", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--plot-only", action="store_true", help="redraw throughput.png from summary.csv")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="about two minutes: Pendulum-v1, 3 rounds of 200 steps, GSAC's default and layouts, delay 0, "
        "SAC (and SBX where installed), no memory processes, into logs/throughput unless --out is given",
    )
    parser.add_argument(
        "--guard", action="store_true", help="exit with status 1 when GSAC's default is slower than SB3 SAC"
    )
    args = parser.parse_args()
    if args.quick:
        for key, value in QUICK.items():
            setattr(args, key, value)
        args.algorithms = args.algorithms or QUICK_ALGORITHMS
        args.no_memory = True
        if args.out == parser.get_default("out"):
            args.out = "logs/throughput"
    if args.plot_only:
        with open(os.path.join(args.out, "summary.csv"), newline="") as file:
            plot_summary(list(csv.DictReader(file)), os.path.join(args.out, "throughput.png"))
        return
    if args.cpu >= 0:
        os.sched_setaffinity(0, {args.cpu})
    if args.memory_child is not None:
        memory_child(args.memory_child, args.envs[0], args.buffer_size, args.learning_starts)
        return

    th.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    start = time.perf_counter()
    names = list(args.algorithms or ALGORITHMS)
    if "SBX SAC" in names and not HAVE_SBX:
        print("SBX SAC skipped: jax / sbx-rl are not installed (pip install .[perf])")
        names.remove("SBX SAC")
    rows, memory_rows = [], []
    for env_id in args.envs:
        models = {}
        for name in tqdm(names, desc=f"{env_id}: warm-up"):
            models[name] = make_model(name, env_id, args.learning_starts, args.buffer_size)
            models[name].learn(args.learning_starts + 50)  # past learning_starts: every step trains
        for round_index in tqdm(range(args.rounds), desc=f"{env_id}: rounds"):
            shift = round_index % len(names)
            for name in names[shift:] + names[:shift]:
                wall, cpu = time.perf_counter(), time.process_time()
                models[name].learn(args.steps, reset_num_timesteps=False)
                wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
                rows.append(
                    {
                        "env": env_id,
                        "round": round_index,
                        "algorithm": name,
                        "steps_per_s": args.steps / wall,
                        "cpu_steps_per_s": args.steps / cpu,
                    }
                )
        del models
        if args.no_memory:
            continue
        peaks = measure_memory(names, env_id, args.buffer_size, args.learning_starts, args.cpu)
        memory_rows += [{"env": env_id, "algorithm": k, "peak_rss_mib": mib} for k, mib in peaks.items()]

    with open(os.path.join(args.out, "throughput.csv"), "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    if memory_rows:
        with open(os.path.join(args.out, "memory.csv"), "w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=list(memory_rows[0]))
            writer.writeheader()
            writer.writerows(memory_rows)
    with open(os.path.join(args.out, "COMMAND.txt"), "w") as file:
        command = " ".join(arg if " " not in arg else repr(arg) for arg in sys.argv)
        file.write(f"python {command}\n")
        pinned = f"pinned to CPU {args.cpu}" if args.cpu >= 0 else "not pinned"
        file.write(
            f"torch threads: {th.get_num_threads()}; CPU count: {os.cpu_count()}, {pinned}; "
            f"XLA_FLAGS={os.environ.get('XLA_FLAGS')!r}; {args.note}\n"
        )

    def ratio(env_id: str, name: str, key: str, base: str) -> float:
        per_round = []
        for round_index in range(args.rounds):
            value = {r["algorithm"]: r[key] for r in rows if r["env"] == env_id and r["round"] == round_index}
            per_round.append(value[name] / value[base])
        return float(np.median(per_round))

    with_sbx = "SBX SAC" in names
    summary = []
    header = (
        f"{'env':<12} {'algorithm':<18} {'steps/s':>8} {'x SAC (wall)':>12} {'x SAC (cpu)':>11} "
        f"{'x SBX':>6} {'target':>6} {'peak MiB':>9} {'x SAC':>6}"
    )
    print(header)
    for env_id in args.envs:
        peaks = {r["algorithm"]: r["peak_rss_mib"] for r in memory_rows if r["env"] == env_id}
        for name in names:
            speeds = [r["steps_per_s"] for r in rows if r["env"] == env_id and r["algorithm"] == name]
            speed = float(np.median(speeds))
            peak = peaks.get(name, float("nan"))
            entry = {
                "env": env_id,
                "algorithm": name,
                "steps_per_s": speed,
                "ratio_wall": ratio(env_id, name, "steps_per_s", "SAC"),
                "ratio_cpu": ratio(env_id, name, "cpu_steps_per_s", "SAC"),
                "ratio_sbx_wall": ratio(env_id, name, "steps_per_s", "SBX SAC") if with_sbx else np.nan,
                "peak_rss_mib": peak,
                "memory_ratio": peak / peaks.get("SAC", float("nan")),
            }
            summary.append(entry)
            target = f"{TARGETS[name]:.2f}" if name in TARGETS else ""
            print(
                f"{env_id:<12} {name:<18} {speed:8.1f} {entry['ratio_wall']:12.3f} "
                f"{entry['ratio_cpu']:11.3f} {entry['ratio_sbx_wall']:6.3f} {target:>6} {peak:9.0f} "
                f"{entry['memory_ratio']:6.3f}"
            )
    with open(os.path.join(args.out, "summary.csv"), "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(summary[0]))
        writer.writeheader()
        writer.writerows(summary)

    plot_summary(summary, os.path.join(args.out, "throughput.png"))
    print(f"wrote {args.out}; wall time {time.perf_counter() - start:.0f} s")
    slower = [row for row in summary if row["algorithm"] == "GSAC default" and row["ratio_wall"] < 1.0]
    for row in slower:  # the guard: a change that makes the default slower than SAC shows here
        ratio = f"{row['ratio_wall']:.2f}x"
        print(f"GUARD: GSAC's default makes {ratio} SB3 SAC's env-steps/s on {row['env']} (< 1.0)")
    if slower and args.guard:
        sys.exit(1)


if __name__ == "__main__":
    main()
