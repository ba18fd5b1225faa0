"""Where the time of one environment step goes, for SB3's SAC and GSAC (its default and the layouts).

Same settings as ``throughput.py`` ((256, 256) networks, batch 256, train_freq 1, gradient_steps 1,
one torch thread, one CPU core). For every arm, after a warm-up past ``learning_starts``:

- ``ms_per_step``: wall time of ``learn`` per environment step (no profiler attached), of which
  ``update_ms`` in ``train`` (the gradient step), ``predict_ms`` the policy's action, ``env_ms`` the
  vectorised environment's ``step`` and ``other_ms`` the rest of SB3's loop (buffer ``add``, callbacks);
- ``gflop_per_update``: floating-point operations of one gradient step (``torch.utils.flop_counter``: the
  matrix products of the forward and backward passes) and ``arithmetic_ms`` the time they take at this
  core's rate for a hot (256, 256) x (256, 256) float32 product: the floor of an update that did nothing
  but its arithmetic;
- under ``torch.profiler`` (profiled updates run slower: compare these columns within a row):
  ``gemm_ms`` the matrix-product kernels' own time per update, ``optimizer_ms`` the optimisers' ``step``
  (Adam), ``rest_ms`` the update's time outside both (elementwise kernels, autograd, Python).

It imports nothing of the package but ``GSAC``, so it times an older checkout as well:

    python benchmarks/step_breakdown.py --envs Pendulum-v1 Hopper-v5 --steps 300
    mkdir -p /tmp/old && git archive <commit> sb3_delayed | tar -x -C /tmp/old
    PYTHONPATH=/tmp/old python benchmarks/step_breakdown.py --out results/throughput/breakdown_<commit>

Writes ``breakdown.csv`` and ``BREAKDOWN_COMMAND.txt`` under ``--out`` (``results/throughput/breakdown``).

``--ratio-rounds N`` measures instead the ratio of GSAC's default to SAC in env-steps/s, the two models
alternating (in a rotated order) over N rounds of 200 steps in one process, and prints one JSON line with the
per-round ratios and their median: the before/after comparison of two checkouts, run alternately.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import shlex
import sys
import time

# benchmarks/ holds scripts named like libraries (e.g. mujoco.py): keep them from shadowing imports
_here = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [path for path in sys.path if os.path.abspath(path or os.curdir) != _here]

import numpy as np  # noqa: E402
import torch as th  # noqa: E402
from stable_baselines3 import SAC  # noqa: E402
from torch.profiler import ProfilerActivity, profile  # noqa: E402
from torch.utils.flop_counter import FlopCounterMode  # noqa: E402

import sb3_delayed  # noqa: E402
from sb3_delayed import GSAC  # noqa: E402

# arm -> GSAC arguments (None: SB3's SAC); "d1 separate" is the paper's one-hot Phi_1, whose actor pass
# skips level 0 (GSAC's default Phi_0 + 0.1 Phi_1 evaluates every level's twins there)
ARMS: dict[str, dict | None] = {
    "SAC": None,
    "GSAC default": dict(),
    "GSAC default shared": dict(critic_layout="shared"),
    "GSAC d0": dict(delay=0),
    "GSAC d1 separate": dict(delay=1, delay_weights=[0.0, 1.0], critic_layout="separate"),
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


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` where there is one)."""
    try:
        with open("/proc/cpuinfo") as file:
            names = [line.split(":", 1)[1].strip() for line in file if line.startswith("model name")]
        return names[0] if names else platform.machine()
    except OSError:
        return platform.processor() or platform.machine()


def gemm_rate() -> float:
    """FLOP/s of a hot (256, 256) x (256, 256) float32 product on this core (median of 5 runs)."""
    a, b = th.randn(256, 256), th.randn(256, 256)
    rates = []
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


def breakdown(name: str, env_id: str, steps: int, learning_starts: int, rate: float) -> dict:
    model = make_model(name, env_id, learning_starts)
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

    n_profiled = 50
    start = time.perf_counter()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(n_profiled):
            model.train(gradient_steps=1, batch_size=256)
    profiled = (time.perf_counter() - start) / n_profiled
    events = prof.key_averages()
    gemm = sum(event.self_cpu_time_total for event in events if event.key in GEMM_OPS) / n_profiled / 1e6
    steps_of_optimizers = [event for event in events if event.key.startswith("Optimizer.step#")]
    optimizer = sum(event.cpu_time_total for event in steps_of_optimizers) / n_profiled / 1e6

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
        "profiled_update_ms": profiled * ms,
        "gemm_ms": gemm * ms,
        "optimizer_ms": optimizer * ms,
        "rest_ms": (profiled - gemm - optimizer) * ms,
    }


def default_to_sac_ratios(env_id: str, rounds: int, steps: int = 200) -> list[float]:
    """Per round, GSAC's default env-steps/s over SAC's, the two alternating within the round."""
    models = {name: make_model(name, env_id, learning_starts=300) for name in ("SAC", "GSAC default")}
    for model in models.values():
        model.learn(400)
    ratios = []
    for round_index in range(rounds):
        speed = {}
        for name in list(models) if round_index % 2 == 0 else list(models)[::-1]:
            start = time.perf_counter()
            models[name].learn(steps, reset_num_timesteps=False)
            speed[name] = steps / (time.perf_counter() - start)
        ratios.append(speed["GSAC default"] / speed["SAC"])
    return ratios


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--envs", nargs="+", default=["Pendulum-v1", "Hopper-v5"])
    parser.add_argument("--algorithms", nargs="+", default=list(ARMS), choices=list(ARMS))
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--learning-starts", type=int, default=300)
    parser.add_argument("--cpu", type=int, default=0, help="CPU core to run on; -1: no pinning")
    parser.add_argument("--out", default="results/throughput/breakdown")
    parser.add_argument("--note", default="", help="a line for BREAKDOWN_COMMAND.txt (e.g. the commit timed)")
    parser.add_argument("--ratio-rounds", type=int, default=0, help="only the default-to-SAC ratio (above)")
    args = parser.parse_args()
    if args.cpu >= 0:
        os.sched_setaffinity(0, {args.cpu})
    th.set_num_threads(1)
    if args.ratio_rounds:
        for env_id in args.envs:
            ratios = default_to_sac_ratios(env_id, args.ratio_rounds)
            print(json.dumps({"env": env_id, "ratios": ratios, "median": float(np.median(ratios))}))
        return
    rate = gemm_rate()
    print(f"float32 matrix-product rate: {rate / 1e9:.0f} GFLOP/s")
    rows = [
        breakdown(name, env_id, args.steps, args.learning_starts, rate)
        for env_id in args.envs
        for name in args.algorithms
    ]
    columns = [key for key in rows[0] if key not in ("env", "algorithm")]
    print(f"{'env':<12} {'algorithm':<20} " + " ".join(f"{c[:11]:>11}" for c in columns))
    for row in rows:
        print(f"{row['env']:<12} {row['algorithm']:<20} " + " ".join(f"{row[c]:11.3f}" for c in columns))
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "breakdown.csv"), "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    with open(os.path.join(args.out, "BREAKDOWN_COMMAND.txt"), "w") as file:
        file.write("python benchmarks/step_breakdown.py " + shlex.join(sys.argv[1:]) + "\n")
        file.write(f"sb3_delayed {getattr(sb3_delayed, '__version__', '?')}; CPU: {cpu_model()}, one core, ")
        file.write("one torch thread; ")
        file.write(f"float32 matrix-product rate {rate / 1e9:.1f} GFLOP/s\n")
        if args.note:
            file.write(args.note + "\n")


if __name__ == "__main__":
    main()
