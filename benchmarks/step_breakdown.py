"""Where the time of one environment step goes, for SB3's SAC and GSAC.

Same settings as ``throughput.py`` ((256, 256) networks, batch 256, train_freq 1, gradient_steps 1,
one torch thread, one CPU core). For every arm, after a warm-up past ``learning_starts``:

- ``ms/step``: wall time of ``learn`` per environment step (no profiler attached);
- ``update``: of which in ``train`` (the gradient step), ``predict``: the policy's action,
  ``env``: the vectorised environment's ``step``; ``other``: the rest of SB3's loop (buffer ``add``,
  callbacks, bookkeeping);
- ``GFLOP``: floating-point operations of one gradient step (``torch.utils.flop_counter``: the matrix
  products of forward and backward passes, which are nearly all of it), and ``arithmetic``: the time
  those FLOPs take at this core's measured matrix-product rate (a (256, 256) x (256, 256) product, hot
  in cache, at the arm's ``matmul_precision``: the bf16 arms at the bf16 rate), i.e. the floor of an
  update that did nothing but its arithmetic; ``share`` is that floor over ``ms/step``.
- ``GEMM``: the matrix-product kernels' own time in the update under ``torch.profiler`` (profiled steps
  run slower; a rough figure, between the floor and the update time).

    python benchmarks/step_breakdown.py --envs Pendulum-v1 Hopper-v5 --steps 300

Writes ``results/throughput/breakdown.csv`` (``--out``).
"""

from __future__ import annotations

import argparse
import csv
import os
import shlex
import sys
import time

_here = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [path for path in sys.path if os.path.abspath(path or os.curdir) != _here]

import numpy as np  # noqa: E402
import torch as th  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from torch.profiler import ProfilerActivity, profile  # noqa: E402
from torch.utils.flop_counter import FlopCounterMode  # noqa: E402

from sb3_delayed import GSAC  # noqa: E402
from sb3_delayed.gsac.precision import matmul_precision  # noqa: E402

# the delay arms time the paper's one-hot criterion Phi_1, GSAC's default when they were measured; the
# default Phi_0 + 0.1 Phi_1 also evaluates level 0's twins in the actor's pass
PHI_1 = [0.0, 1.0]
ARMS: dict[str, dict | None] = {
    "SAC": None,
    "GSAC d0": dict(delay=0),
    "GSAC d1 shared": dict(delay=1, delay_weights=PHI_1, critic_layout="shared"),
    "GSAC d1 separate": dict(delay=1, delay_weights=PHI_1, critic_layout="separate"),
    "GSAC d0 bf16": dict(delay=0, matmul_precision="bf16"),
    "GSAC d1 shared bf16": dict(
        delay=1, delay_weights=PHI_1, critic_layout="shared", matmul_precision="bf16"
    ),
    "GSAC d1 separate bf16": dict(
        delay=1, delay_weights=PHI_1, critic_layout="separate", matmul_precision="bf16"
    ),
}
GEMM_OPS = ("aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm")


def make_model(name: str, env_id: str, learning_starts: int):
    common = dict(
        learning_starts=learning_starts,
        batch_size=256,
        train_freq=1,
        gradient_steps=1,
        buffer_size=100_000,
        policy_kwargs={"net_arch": [256, 256]},
        seed=0,
        verbose=0,
    )
    options = ARMS[name]
    if options is None:
        return SAC("MlpPolicy", env_id, **common)
    return GSAC("MlpPolicy", env_id, **options, **common)


def gemm_rate(precision: str | None = None) -> float:
    """FLOP/s of a hot (256, 256) x (256, 256) float32 product on this core (median of 5 runs), at the
    internal precision of GSAC's ``matmul_precision`` (None: full float32)."""
    a, b = th.randn(256, 256), th.randn(256, 256)
    rates = []
    with matmul_precision(precision):
        for _ in range(5):
            for _ in range(20):
                a @ b
            start = time.perf_counter()
            for _ in range(200):
                a @ b
            rates.append(200 * 2 * 256**3 / (time.perf_counter() - start))
    return float(np.median(rates))


class Timer:
    """Wraps ``obj.name`` to add the wall time of every call to ``self.total``."""

    def __init__(self, obj: object, name: str):
        self.obj, self.name, self.total = obj, name, 0.0
        self.original = getattr(obj, name)

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return self.original(*args, **kwargs)
            finally:
                self.total += time.perf_counter() - start

        setattr(obj, name, timed)

    def remove(self) -> None:
        setattr(self.obj, self.name, self.original)


def breakdown(name: str, env_id: str, steps: int, learning_starts: int, rates: dict) -> dict:
    model = make_model(name, env_id, learning_starts)
    rate = rates[(ARMS[name] or {}).get("matmul_precision")]
    model.learn(learning_starts + 50)
    model.learn(steps // 2, reset_num_timesteps=False)  # warm
    timers = {
        "update": Timer(model, "train"),
        "predict": Timer(model.policy, "predict"),
        "env": Timer(model.env, "step"),
    }
    start = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    total = (time.perf_counter() - start) / steps
    for timer in timers.values():
        timer.remove()
    parts = {key: timer.total / steps for key, timer in timers.items()}

    with FlopCounterMode(display=False) as counter:
        model.train(gradient_steps=1, batch_size=256)
    flops = counter.get_total_flops()

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(50):
            model.train(gradient_steps=1, batch_size=256)
    gemm = sum(event.self_cpu_time_total for event in prof.key_averages() if event.key in GEMM_OPS) / 50 / 1e6

    ms = 1e3
    return {
        "env": env_id,
        "algorithm": name,
        "steps_per_s": 1 / total,
        "ms_per_step": total * ms,
        "update_ms": parts["update"] * ms,
        "predict_ms": parts["predict"] * ms,
        "env_ms": parts["env"] * ms,
        "other_ms": (total - sum(parts.values())) * ms,
        "gflop_per_update": flops / 1e9,
        "arithmetic_ms": flops / rate * ms,
        "arithmetic_share": flops / rate / total,
        "gemm_profiled_ms": gemm * ms,
        "gemm_gflop_per_s": rate / 1e9,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=["Pendulum-v1", "Hopper-v5"])
    parser.add_argument("--algorithms", nargs="+", default=list(ARMS), choices=list(ARMS))
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--learning-starts", type=int, default=300)
    parser.add_argument("--cpu", type=int, default=0, help="CPU core to run on; -1: no pinning")
    parser.add_argument("--out", default="results/throughput")
    args = parser.parse_args()
    if args.cpu >= 0:
        os.sched_setaffinity(0, {args.cpu})
    th.set_num_threads(1)
    precisions = {(ARMS[name] or {}).get("matmul_precision") for name in args.algorithms}
    rates = {precision: gemm_rate(precision) for precision in precisions}
    for precision, rate in rates.items():
        print(f"matrix-product rate ({precision or 'float32'}): {rate / 1e9:.0f} GFLOP/s")
    rows = [
        breakdown(name, env_id, args.steps, args.learning_starts, rates)
        for env_id in args.envs
        for name in args.algorithms
    ]
    columns = [
        "steps_per_s",
        "ms_per_step",
        "update_ms",
        "predict_ms",
        "env_ms",
        "other_ms",
        "gflop_per_update",
        "arithmetic_ms",
        "arithmetic_share",
        "gemm_profiled_ms",
    ]
    print(f"{'env':<12} {'algorithm':<18} " + " ".join(f"{c[:12]:>12}" for c in columns))
    for row in rows:
        print(f"{row['env']:<12} {row['algorithm']:<18} " + " ".join(f"{row[c]:12.3f}" for c in columns))
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "breakdown.csv"), "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    with open(os.path.join(args.out, "BREAKDOWN_COMMAND.txt"), "w") as file:
        file.write("python benchmarks/step_breakdown.py " + shlex.join(sys.argv[1:]) + "\n")
        for precision, rate in rates.items():
            label = precision or "float32"
            file.write(f"matrix-product rate ({label}) {rate / 1e9:.1f} GFLOP/s (one core, one thread)\n")


if __name__ == "__main__":
    main()
