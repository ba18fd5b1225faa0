"""``compare``: arms x envs x seeds, each run through rl-zoo's ExperimentManager, resumable, then the report.

Every run is a :class:`~sb3_delayed.compare.runs.Job`; the sweep builds them (one stage per budget: every
run reaches the first budget before any goes on to the next), runs those not done in a local process pool
(``workers``) or on Ray (``ray_address``), shows the progress of the whole sweep (steps of all runs,
steps/s, time left) and writes the report at the end. Rerunning the same call resumes it; a larger budget
extends it.
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from sb3_delayed.compare.arms import (
    GSAC_ONLY_KEYS,
    Arm,
    ArmError,
    arm_entry,
    entry_differences,
    matched_gamma,
    parse_arms,
    read_entry,
)
from sb3_delayed.compare.runs import Job, job_status, run_job
from sb3_delayed.compare.storage import (
    EvalHistory,
    atomic_write_json,
    atomic_write_text,
    run_dir,
)

#: ``conf_dir`` naming rl-zoo's published hyperparameter files
PUBLISHED = "rl_zoo3"
#: Keys of an entry that decide what is compared, not how an algorithm learns: never compared.
_RUN_KEYS = frozenset({"n_timesteps"})


def config_files(
    algos: set[str], conf_dir: str | Path | None, conf_files: dict[str, str] | None
) -> dict[str, Path]:
    """The hyperparameter file of each algorithm: ``conf_files[algo]``, else ``<conf_dir>/<algo>.yml``
    (default: the shipped ``zoo_hyperparams``; ``"paper"``: the shipped paper presets; ``"rl_zoo3"``:
    rl-zoo's published files, its ``sac.yml`` for GSAC too, so both arms read SAC's tuned entry)."""
    from sb3_delayed.zoo.hyperparams import PAPER_CONFIG, hyperparams_dir

    if conf_dir == PUBLISHED:
        import rl_zoo3

        folder = Path(rl_zoo3.__file__).parent / "hyperparams"
    elif conf_dir == PAPER_CONFIG:
        folder = hyperparams_dir() / PAPER_CONFIG
    else:
        folder = Path(conf_dir) if conf_dir else hyperparams_dir()
    files = {}
    for algo in sorted(algos):
        name = "sac" if conf_dir == PUBLISHED and algo == "gsac" else algo
        path = Path((conf_files or {}).get(algo) or folder / f"{name}.yml")
        if not path.is_file():
            raise ArmError(
                f"no hyperparameter file for {algo!r}: {path} does not exist (give --conf-file {algo}=PATH)"
            )
        files[algo] = path
    unused = set(conf_files or {}) - algos
    if unused:
        raise ArmError(f"--conf-file names algorithms no arm uses: {sorted(unused)}")
    return files


def arm_entries(
    arms: Sequence[Arm],
    env_id: str,
    files: dict[str, Path],
    env_kwargs: dict[str, Any] | None = None,
    allow_different_entries: bool = False,
    overrides: dict[str, Any] | None = None,
    entry_from: str | None = None,
) -> tuple[dict[str, dict[str, Any]], list[str]]:
    """Each arm's entry for ``env_id`` and the lines saying how the SAC and GSAC entries relate.

    Raises ``ArmError`` naming the keys when the SAC and GSAC entries differ beyond GSAC's own keys
    (unless ``allow_different_entries``).

    :param entry_from: read the files' entries of this id instead (e.g. ``"FetchReach-v1"`` for
        ``FetchReach-v4``, a version rl-zoo's files do not list): each file must have it (no ``default``
        entry stands in), and a note says so
    """
    notes = []
    if entry_from is None:
        base = {algo: read_entry(path, env_id) for algo, path in files.items()}
    else:
        try:
            base = {algo: read_entry(path, entry_from, use_default=False) for algo, path in files.items()}
        except ArmError as error:
            raise ArmError(f"--entry-from {env_id}={entry_from}: {error}") from None
        sources = ", ".join(f"{algo}: {path.name}" for algo, path in sorted(files.items()))
        notes.append(f"{env_id}: every arm reads its file's entry of {entry_from} (--entry-from; {sources})")
    if env_kwargs:
        base = {
            algo: {**entry, "env_kwargs": {**entry.get("env_kwargs", {}), **env_kwargs}}
            for algo, entry in base.items()
        }
    if "sac" in base and "gsac" in base:
        differences = {
            key: values
            for key, values in entry_differences(base["sac"], base["gsac"]).items()
            if key not in _RUN_KEYS
        }
        if differences and not allow_different_entries:
            listed = "; ".join(
                f"{key}: sac {sac!r}, gsac {gsac!r}" for key, (sac, gsac) in differences.items()
            )
            raise ArmError(
                f"{env_id}: the SAC entry ({files['sac']}) and the GSAC entry ({files['gsac']}) differ "
                f"beyond GSAC's own keys: {listed} (make them equal, or pass --allow-different-entries)"
            )
        notes.append(
            f"{env_id}: SAC and GSAC read the same entry apart from GSAC's own keys"
            if not differences
            else f"{env_id}: SAC and GSAC entries differ in {sorted(differences)} (allowed)"
        )
    entries = {arm.name: arm_entry(arm, {**base[arm.algo], **(overrides or {})}) for arm in arms}
    for arm in arms:  # a bad key or value stops the sweep here, before any run trains
        check_arm_entry(arm, env_id, entries[arm.name], files.get(arm.algo))
    gsac_arms = [arm for arm in arms if arm.is_gsac]
    for arm in arms:
        if arm.matched:
            gamma = matched_gamma(entries[gsac_arms[0].name])
            entries[arm.name]["gamma"] = gamma
            notes.append(
                f"{env_id}: {arm.name} is SAC with gamma {gamma}, the geometric discount with the mean delay "
                f"of {gsac_arms[0].name}'s criterion"
            )
    return entries, notes


def check_arm_entry(arm: Arm, env_id: str, entry: dict[str, Any], source: Path | None) -> None:
    """Raise ``ArmError`` (one line) when ``arm``'s entry for ``env_id`` has a key its algorithm and rl-zoo do
    not know, a text value where the algorithm expects a number or a boolean, or options GSAC refuses."""
    import rl_zoo3.train

    from sb3_delayed.zoo import register_algorithms
    from sb3_delayed.zoo.hyperparams import (
        HyperparameterError,
        check_hyperparameter_names,
        check_hyperparameter_values,
    )

    register_algorithms()  # idempotent: rl-zoo's table then knows gsac
    algo_class = rl_zoo3.train.ALGOS[arm.algo]
    origin = f"arm {arm.name!r} ({source or 'no zoo file'}{' + overrides' if arm.overrides else ''})"
    try:
        check_hyperparameter_names(arm.algo, algo_class, env_id, entry, origin)
        check_hyperparameter_values(arm.algo, algo_class, env_id, entry, origin)
    except HyperparameterError as error:
        raise ArmError(str(error)) from None
    if arm.is_gsac:  # GSAC checks its own options before it needs an env: build it without one
        options = {key: entry[key] for key in entry if key in GSAC_ONLY_KEYS or key == "gamma"}
        try:
            algo_class("MlpPolicy", None, _init_setup_model=False, **options)
        except (ValueError, TypeError) as error:
            raise ArmError(f"{origin}: entry {env_id!r}: {error}") from None


def default_eval_freq(steps: Sequence[int]) -> int:
    """The largest divisor of every budget that is at most 5,000 and at most a tenth of the smallest budget
    (every budget is then reached at an evaluation, with at least ten evaluations before the first)."""
    budgets = [int(step) for step in steps]
    common = math.gcd(*budgets)
    cap = max(1, min(5_000, min(budgets) // 10))
    return max(divisor for divisor in range(1, min(common, cap) + 1) if common % divisor == 0)


def make_jobs(
    arms: Sequence[Arm],
    envs: Sequence[str],
    seeds: Sequence[int],
    n_timesteps: int,
    results_dir: str | Path,
    entries: dict[str, dict[str, dict[str, Any]]],
    **job_options: Any,
) -> list[Job]:
    """The jobs of one budget stage, seed-major (every arm and env of seed 0 first)."""
    return [
        Job(
            env_id=env_id,
            arm=arm.name,
            seed=int(seed),
            n_timesteps=int(n_timesteps),
            results_dir=str(Path(results_dir).resolve()),
            algo=arm.algo,
            entry=entries[env_id][arm.name],
            **job_options,
        )
        for seed in seeds
        for env_id in envs
        for arm in arms
    ]


# ----------------------------------------------------------------------------------------------
# Random-policy scores (the 0 of the normalised scores)
# ----------------------------------------------------------------------------------------------
def random_policy_score(
    env_id: str, n_episodes: int = 10, seed: int = 0, env_kwargs: dict | None = None
) -> float:
    """Mean return of the uniform random policy over ``n_episodes`` episodes."""
    import gymnasium as gym

    env = gym.make(env_id, **(env_kwargs or {}))
    env.action_space.seed(seed)
    returns = []
    for episode in range(n_episodes):
        env.reset(seed=seed + episode)
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns))


def ensure_random_scores(
    results_dir: Path,
    env_ids: Sequence[str],
    n_episodes: int = 10,
    env_kwargs: dict[str, dict[str, Any]] | None = None,
) -> None:
    """Measure the random-policy score of every env missing from ``random_scores.csv``, each env made with
    its keyword arguments ``env_kwargs[env_id]`` (those its runs train on)."""
    path = results_dir / "random_scores.csv"
    scores: dict[str, tuple[float, int]] = {}
    if path.is_file():
        with open(path, newline="") as handle:
            scores = {
                row["env_id"]: (float(row["random_return"]), int(row["episodes"]))
                for row in csv.DictReader(handle)
            }
    missing = [env_id for env_id in env_ids if env_id not in scores]
    for env_id in missing:
        kwargs = (env_kwargs or {}).get(env_id)
        scores[env_id] = (random_policy_score(env_id, n_episodes, env_kwargs=kwargs), n_episodes)
    if missing:
        lines = ["env_id,random_return,episodes"] + [
            f"{env},{ret:.6g},{n}" for env, (ret, n) in sorted(scores.items())
        ]
        atomic_write_text(path, "\n".join(lines) + "\n")


# ----------------------------------------------------------------------------------------------
# Launchers
# ----------------------------------------------------------------------------------------------
class RelativePathsLog(io.TextIOBase):
    """A text stream writing to ``handle`` with the working directory's prefix cut from every path
    (rl-zoo prints absolute paths), so that a results folder's logs name paths relative to where the
    command ran and read the same on every machine."""

    def __init__(self, handle: Any) -> None:
        self.handle = handle
        self.prefix = str(Path.cwd()) + os.sep

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        self.handle.write(text.replace(self.prefix, ""))
        return len(text)

    def flush(self) -> None:
        self.handle.flush()


def run_logged(job: Job) -> dict[str, Any]:
    """``run_job`` with the run's output (and the traceback of an error) appended to
    ``runs/<env>/<arm>/seed_<s>/train.log``, paths relative to the working directory."""
    log = run_dir(job.results_dir, job.env_id, job.arm, job.seed) / "train.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as file:
        handle = RelativePathsLog(file)
        with contextlib.redirect_stdout(handle), contextlib.redirect_stderr(handle):
            try:
                return run_job(job)
            except Exception:
                traceback.print_exc()  # into the log; the sweep names the run and goes on
                raise


def _steps_done(job: Job) -> int:
    path = run_dir(job.results_dir, job.env_id, job.arm, job.seed) / "evaluations.csv"
    try:
        history = EvalHistory.load_csv(path)
    except (OSError, KeyError, ValueError):
        return 0
    return min(history.timesteps[-1], job.n_timesteps) if len(history) else 0


def bar_min_interval_s() -> float:
    """How often a tqdm bar may redraw: twice a second on a terminal, once a minute in a log file (a
    background run's log then gets a line a minute, not a line per update)."""
    return 0.5 if sys.stderr.isatty() else 60.0


@contextlib.contextmanager
def sweep_progress(jobs: Sequence[Job], desc: str, enabled: bool = True, interval_s: float = 2.0):
    """A tqdm bar over the steps of all ``jobs`` (read from their evaluation histories every
    ``interval_s``), with the runs finished; yields a function to call when a run ends. Steps trained
    before this sweep started (resumed runs) are the bar's ``initial``: its rate and time left count only
    the steps this sweep trains."""
    bar = tqdm(
        total=sum(job.n_timesteps for job in jobs),
        initial=sum(_steps_done(job) for job in jobs),
        desc=desc,
        unit="step",
        disable=not enabled,
        smoothing=0.05,
        mininterval=bar_min_interval_s(),
    )
    finished = {"runs": 0}
    stop = threading.Event()
    shown = {"state": (bar.n, 0)}

    def refresh() -> None:
        steps = sum(_steps_done(job) for job in jobs)
        if (steps, finished["runs"]) == shown["state"]:
            return
        shown["state"] = (steps, finished["runs"])
        bar.set_postfix_str(f"runs done {finished['runs']}/{len(jobs)}", refresh=False)
        bar.update(steps - bar.n)

    def poll() -> None:
        while not stop.wait(interval_s):
            refresh()

    thread = threading.Thread(target=poll, daemon=True)
    thread.start()

    def run_ended() -> None:
        finished["runs"] += 1
        refresh()

    try:
        yield run_ended
    finally:
        stop.set()
        thread.join()
        refresh()
        bar.close()


def run_local(jobs: Sequence[Job], workers: int, progress: bool = True) -> list[dict[str, Any]]:
    """Run jobs in this process (``workers == 1``) or in a pool of ``workers`` processes."""
    results: list[dict[str, Any]] = []
    with sweep_progress(jobs, "sweep", progress) as run_ended:
        if workers == 1:
            for job in jobs:
                results.append(result_or_failure(job, lambda job=job: run_logged(job)))
                run_ended()
        else:
            import multiprocessing

            context = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
                futures = {pool.submit(run_logged, job): job for job in jobs}
                for future in as_completed(futures):
                    results.append(result_or_failure(futures[future], future.result))
                    run_ended()
    return results


def result_or_failure(job: Job, result: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """``result()``, or the failure it raised: compare goes on with the other runs and names the failed
    ones at the end (the traceback is in the run's ``train.log``)."""
    try:
        return result()
    except Exception as error:
        failed = f"{type(error).__name__}: {error}"
        return {"env_id": job.env_id, "arm": job.arm, "seed": job.seed, "failed": failed}


class SweepError(RuntimeError):
    """Runs of a sweep failed (each named with its error); the others were trained and reported."""


def _publish(job: Job, result: dict[str, Any]) -> None:
    """Write a result returned by a (possibly remote) worker into the driver's results folder."""
    if "evaluations" not in result:  # claimed by another command: nothing of ours to publish
        return
    out_dir = run_dir(job.results_dir, job.env_id, job.arm, job.seed)
    EvalHistory.from_dict(result["evaluations"]).save_csv(out_dir / "evaluations.csv")
    atomic_write_json(
        out_dir / "run.json", {k: v for k, v in result.items() if k not in ("evaluations", "skipped")}
    )


def run_ray(
    jobs: Sequence[Job],
    address: str | None,
    cpus_per_job: float = 1.0,
    runtime_env: dict[str, Any] | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run jobs as Ray tasks on the cluster at ``address`` (``"auto"``: the running one; ``"local"``: a
    local instance). The nodes need sb3-delayed installed (or ``runtime_env`` shipping it); give a
    ``results_dir`` on a shared filesystem so that checkpoints survive a lost node. The driver also writes
    every returned history into its own results folder."""
    try:
        import ray
    except ImportError as error:  # pragma: no cover - depends on the optional extra
        raise ImportError("the Ray launcher needs ray: pip install 'sb3-delayed[ray]'") from error

    if not ray.is_initialized():
        ray.init(
            address=None if address == "local" else address,
            runtime_env=runtime_env,
            include_dashboard=False,
            log_to_driver=False,
        )
    # a run on a CUDA device asks Ray for a GPU, so that Ray does not put two such runs on one GPU
    gpus = {job.name: 1.0 if str(job.device).startswith("cuda") else 0.0 for job in jobs}
    remote_job = ray.remote(num_cpus=cpus_per_job, max_retries=2)(run_logged)
    pending = {remote_job.options(num_gpus=gpus[job.name]).remote(job): job for job in jobs}
    results: list[dict[str, Any]] = []
    with sweep_progress(jobs, "sweep (ray)", progress) as run_ended:
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            job = pending.pop(done[0])
            result = result_or_failure(job, lambda ref=done[0]: ray.get(ref))  # (after Ray's retries)
            _publish(job, result)
            results.append(result)
            run_ended()
    return results


# ----------------------------------------------------------------------------------------------
# The comparison
# ----------------------------------------------------------------------------------------------
def compare(
    envs: Sequence[str],
    arms: Sequence[str],
    seeds: Sequence[int],
    steps: Sequence[int],
    results_dir: str | Path,
    *,
    conf_dir: str | Path | None = None,
    conf_files: dict[str, str] | None = None,
    env_kwargs: dict[str, Any] | None = None,
    overrides: dict[str, Any] | None = None,
    entry_from: dict[str, str] | None = None,
    gym_packages: Sequence[str] = (),
    eval_freq: int | None = None,
    eval_episodes: int = 10,
    checkpoint_freq: int | None = None,
    keep_models: bool = False,
    workers: int = 1,
    ray_address: str | None = None,
    device: str = "cpu",
    threads: int = 1,
    allow_different_entries: bool = False,
    random_scores: bool = True,
    report: bool = True,
    baseline: str | None = None,
    command: str | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """
    Train every (env, arm, seed) to each budget of ``steps`` in turn, resuming what exists, then write the
    report (``sb3_delayed.compare.report``) into ``results_dir``.

    :param envs: gymnasium ids (``gym_packages`` are imported first, in the driver and in every worker)
    :param arms: arm specs (``sb3_delayed.compare.arms``): ``sac``, ``gsac``, ``sac:gamma=0.995``,
        ``sac:matched``
    :param seeds: seeds of every (env, arm)
    :param steps: budgets; every run reaches each in turn
    :param results_dir: the comparison's folder (``sb3_delayed.compare.storage`` has its layout)
    :param conf_dir: folder of ``<algo>.yml`` rl-zoo files (default: the shipped ones; ``"paper"``: presets;
        ``"rl_zoo3"``: rl-zoo's published files, see ``config_files``)
    :param conf_files: ``{algo: path}`` files replacing those of ``conf_dir``
    :param env_kwargs: keyword arguments of every env (merged into the entries' ``env_kwargs``)
    :param overrides: hyperparameters set for every arm (under each arm's own overrides)
    :param entry_from: ``{env_id: source_id}``: the env's runs take the files' entries of ``source_id``
        (``{"FetchReach-v4": "FetchReach-v1"}``: rl-zoo's files list the older version only); stated in
        ``arms.txt``
    :param eval_freq: steps between evaluations (``eval_episodes`` deterministic episodes each); default
        ``default_eval_freq`` of the budgets (5,000 for budgets of 50k and 100k, 200 for 2,000)
    :param checkpoint_freq: steps between checkpoints, a multiple of ``eval_freq`` (default: ``eval_freq``)
    :param keep_models: keep each checkpoint's model (``models/<env>/<arm>/seed_<s>/model_<steps>.zip``;
        only the newest checkpoint is kept otherwise)
    :param workers: local processes (one run each)
    :param ray_address: run on Ray instead (``"auto"``, an address, or ``"local"``)
    :param allow_different_entries: train even where the SAC and GSAC entries differ beyond GSAC's keys
    :param random_scores: measure the uniform-random policy's score per env (the report's 0)
    :param report: write the report at the end
    :param baseline: the report's baseline arm (default: the first SAC arm, else the first arm)
    :param command: the command line to record (``COMMAND.txt`` and the report)
    :return: the runs' results (``run.json`` contents) of the last stage
    """
    from sb3_delayed.zoo import register_algorithms

    register_algorithms()
    import rl_zoo3.train

    from sb3_delayed.envs import import_gym_packages

    import_gym_packages(gym_packages)  # (gymnasium-robotics patched where this MuJoCo needs it)
    if not envs or not arms or not seeds or not steps:
        raise ArmError("compare needs at least one env, arm, seed and budget")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ArmError(f"workers must be an integer >= 1, got {workers!r}")
    _check_envs(envs)
    entry_from = _check_entry_from(entry_from, envs)
    _check_packages(report, ray_address)
    parsed = parse_arms(list(arms), set(rl_zoo3.train.ALGOS))
    files = config_files({arm.algo for arm in parsed}, conf_dir, conf_files)
    entries, notes = {}, []
    for env_id in envs:
        entries[env_id], env_notes = arm_entries(
            parsed, env_id, files, env_kwargs, allow_different_entries, overrides, entry_from.get(env_id)
        )
        notes += env_notes
    for line in notes:
        print(line, flush=True)

    results_dir = Path(results_dir)
    results_dir.mkdir(parents=True, exist_ok=True)
    if command:
        log = results_dir / "COMMAND.txt"  # every command that wrote into this folder, in order
        previous = log.read_text() if log.is_file() else ""
        if not previous.endswith(command + "\n"):
            atomic_write_text(log, previous + command + "\n")
    record_notes(results_dir / "arms.txt", notes)
    if random_scores:
        # each env as its runs make it: the entry's env_kwargs (the same for every arm), with the command's
        kwargs_of = {env: dict(next(iter(entries[env].values())).get("env_kwargs") or {}) for env in envs}
        ensure_random_scores(results_dir, envs, env_kwargs=kwargs_of)
    eval_freq = eval_freq or default_eval_freq(steps)
    options = dict(
        eval_freq=eval_freq,
        eval_episodes=eval_episodes,
        checkpoint_freq=checkpoint_freq or eval_freq,
        keep_models=bool(keep_models),
        gym_packages=tuple(gym_packages),
        device=device,
        n_threads=threads,
    )
    results: list[dict[str, Any]] = []
    failed: list[dict[str, Any]] = []  # runs that raised, every stage
    for stage in sorted(set(int(step) for step in steps)):
        jobs = make_jobs(parsed, envs, seeds, stage, results_dir, entries, **options)
        for job in jobs:
            job.validate()
        todo = [job for job in jobs if job_status(job) != "done"]
        print(f"budget {stage} steps: {len(jobs) - len(todo)} runs done, {len(todo)} to run", flush=True)
        if ray_address:
            results = run_ray(todo, ray_address, progress=progress)
        else:
            results = run_local(todo, workers, progress=progress)
        failed += [result for result in results if result.get("failed")]
        claimed = [result for result in results if result.get("claimed")]
        if claimed:
            print(f"{len(claimed)} runs were being trained by another command: left to it", flush=True)
    if report:
        from sb3_delayed.compare.report import make_report

        names = [arm.name for arm in parsed]
        chosen = baseline or next((arm.name for arm in parsed if arm.algo == "sac"), names[0])
        budgets = sorted(set(int(step) for step in steps))
        make_report(results_dir, budgets, arms=names, envs=list(envs), baseline=chosen, command=command)
    if failed:
        listed = "; ".join(f"{r['env_id']}/{r['arm']}/seed_{r['seed']}: {r['failed']}" for r in failed)
        raise SweepError(
            f"{len(failed)} runs failed (each run's train.log has the traceback; rerun to resume): {listed}"
        )
    return results


def record_notes(path: Path, notes: Sequence[str]) -> None:
    """Add a command's notes on its arms to ``path`` (``arms.txt``): every note of every command that wrote
    into the folder, each once, in the order they first came (a later command keeps the earlier ones)."""
    lines = path.read_text().splitlines() if path.is_file() else []
    lines += [line for line in dict.fromkeys(notes) if line not in lines]
    atomic_write_text(path, "".join(f"{line}\n" for line in lines))


def _check_packages(report: bool, ray_address: str | None) -> None:
    """The optional packages the call needs, before anything is trained (an ImportError naming the extra)."""
    import importlib.util

    needed = {
        "rliable": ("plots", report),
        "matplotlib": ("plots", report),
        "ray": ("ray", bool(ray_address)),
    }
    for package, (extra, wanted) in needed.items():
        if wanted and importlib.util.find_spec(package) is None:
            raise ImportError(f"{package} is needed here: pip install 'sb3-delayed[{extra}]'")


def _check_entry_from(entry_from: dict[str, str] | None, envs: Sequence[str]) -> dict[str, str]:
    """``entry_from`` checked: ids of compared envs mapped to non-empty ids (``ArmError`` otherwise)."""
    if entry_from is None:
        return {}
    if not isinstance(entry_from, dict):
        raise ArmError(f"entry_from must map env ids to the ids whose entries they take, got {entry_from!r}")
    for env_id, source in entry_from.items():
        if env_id not in envs:
            raise ArmError(f"--entry-from names {env_id!r}, not one of the compared envs {list(envs)}")
        if not isinstance(source, str) or not source.strip():
            raise ArmError(f"--entry-from {env_id}=...: the source must be an env id, got {source!r}")
    return {env_id: source.strip() for env_id, source in entry_from.items()}


def _check_envs(envs: Sequence[str]) -> None:
    """Every env id must be registered (a one-line error naming the close ones otherwise)."""
    import difflib

    import gymnasium as gym

    for env_id in envs:
        if env_id not in gym.registry:
            close = difflib.get_close_matches(env_id, list(gym.registry), n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else " (register it with --gym-packages)"
            raise ArmError(f"unknown environment {env_id!r}{hint}")
