"""``sb3-delayed compare``: arms, entries, claims, and a sweep killed with SIGKILL then rerun and extended.

The sweeps train Pendulum-v1 with tiny networks (hyperparameter files written by the tests) for a few
hundred steps: they check the bookkeeping, not learning.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sb3_delayed import cli
from sb3_delayed.compare.arms import (
    Arm,
    ArmError,
    arm_entry,
    entry_differences,
    matched_gamma,
    parse_arm,
    parse_arms,
)
from sb3_delayed.compare.runs import claim_run, release_claim
from sb3_delayed.compare.storage import EvalHistory, read_json
from sb3_delayed.compare.sweep import arm_entries, config_files, record_notes
from sb3_delayed.discount import DelayedDiscount

TINY = """Pendulum-v1:
  n_timesteps: 1000
  policy: 'MlpPolicy'
  learning_starts: 50
  batch_size: 32
  buffer_size: 5000
  policy_kwargs: "dict(net_arch=[16])"
"""


@pytest.fixture
def tiny_conf(tmp_path: Path) -> Path:
    folder = tmp_path / "conf"
    folder.mkdir()
    (folder / "sac.yml").write_text(TINY)
    (folder / "gsac.yml").write_text(TINY + "  delay: 1\n  gammas: [0.99, 0.99]\n")
    return folder


# ----------------------------------------------------------------------------------------------
# Arms and entries
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "spec, expected",
    [
        ("sac", Arm("sac", "sac", {})),
        ("GSAC", Arm("gsac", "gsac", {})),
        ("sac:gamma=0.995", Arm("sac_gamma0.995", "sac", {"gamma": 0.995})),
        ("gsac:delay_weights=[0,1]@paper", Arm("paper", "gsac", {"delay_weights": [0, 1]})),
        (
            "gsac:delay=2,delay_weights=[0, 0, 1],entropy_scale=step",
            Arm(
                "gsac_delay2_delay_weights0-0-1_entropy_scalestep",
                "gsac",
                {"delay": 2, "delay_weights": [0, 0, 1], "entropy_scale": "step"},
            ),
        ),
        ("sac:matched", Arm("sac_matched", "sac", {}, matched=True)),
        ("sac:learning_rate=3e-4@fast", Arm("fast", "sac", {"learning_rate": 3e-4})),  # YAML 1.1 says str
    ],
)
def test_arm_specs(spec, expected):
    assert parse_arm(spec, {"sac", "gsac"}) == expected


@pytest.mark.parametrize(
    "spec, message",
    [
        ("ppo", "unknown algorithm 'ppo'"),
        (":gamma=1", "no algorithm"),
        ("sac:gamma", "is not KEY=VALUE"),
        ("sac:gamma=[0.9", "unbalanced"),
        ("sac:gamma=0.9)", "unbalanced"),
        ("sac:policy_kwargs={a: [b}", "unbalanced"),
        ("sac:gamma=*x", "not YAML"),
        ("sac:gamma=", "no value"),
        ("gsac:matched", "'matched' is an option of sac only"),
        ("sac:matched,gamma=0.99", "do not give both"),
        ("sac@bad/name", "letters, digits"),
    ],
)
def test_bad_arm_specs(spec, message):
    with pytest.raises(ArmError, match=message):
        parse_arm(spec, {"sac", "gsac"})


def test_arm_lists():
    with pytest.raises(ArmError, match="appear twice"):
        parse_arms(["sac", "sac"])
    with pytest.raises(ArmError, match="add a gsac arm"):
        parse_arms(["sac", "sac:matched"])
    assert [arm.name for arm in parse_arms(["sac", "sac@sac2"])] == ["sac", "sac2"]


def test_entries_and_the_matched_discount():
    # a delay override extends the entry's gammas with its last discount
    entry = arm_entry(parse_arm("gsac:delay=2"), {"delay": 1, "gammas": [0.99, 0.98], "batch_size": 64})
    assert entry == {"delay": 2, "gammas": [0.99, 0.98, 0.98], "batch_size": 64}
    assert matched_gamma({"delay": 1, "gammas": [0.99, 0.99]}) == pytest.approx(
        DelayedDiscount([0.99, 0.99], [1.0, 0.1]).matched_gamma(), abs=1e-6
    )
    assert matched_gamma({"delay": 1, "gammas": [0.99, 0.99], "delay_weights": [0, 1]}) == pytest.approx(
        198 / 199, abs=1e-6
    )
    # SAC's gamma against GSAC's gamma_0; GSAC's own keys never count
    assert (
        entry_differences({"gamma": 0.99, "tau": 0.01}, {"gammas": [0.99, 0.9], "delay": 1, "tau": 0.01})
        == {}
    )
    assert entry_differences({"gamma": 0.98}, {"gammas": [0.99, 0.99]}) == {"gamma": (0.98, 0.99)}
    assert entry_differences({"tau": 0.01}, {"tau": 0.02}) == {"tau": (0.01, 0.02)}


def test_one_sac_file_serves_both_arms(tiny_conf: Path):
    # rl-zoo's published SAC entries name `gamma` alone: GSAC takes it for every level, the matched SAC
    # arm resolves from the default criterion of those discounts
    sac_file = tiny_conf / "sac.yml"
    sac_file.write_text(TINY + "  gamma: 0.98\n")
    files = {"sac": sac_file, "gsac": sac_file}
    arms = parse_arms(["sac", "gsac:criterion_origin=episode@episode", "sac:matched"])
    entries, notes = arm_entries(arms, "Pendulum-v1", files)
    assert entries["episode"] == {**entries["sac"], "criterion_origin": "episode"}
    assert entries["sac_matched"]["gamma"] == pytest.approx(
        DelayedDiscount([0.98, 0.98], [1.0, 0.2]).matched_gamma(), abs=1e-6
    )
    assert "read the same entry apart from GSAC's own keys" in notes[0]
    # --conf-dir rl_zoo3: rl-zoo's published files, its sac.yml for GSAC too
    published = config_files({"sac", "gsac"}, "rl_zoo3", None)
    assert published["sac"] == published["gsac"] and published["sac"].parent.name == "hyperparams"
    entries, _ = arm_entries(parse_arms(["sac", "gsac"]), "MountainCarContinuous-v0", published)
    assert entries["gsac"] == entries["sac"] and entries["sac"]["gamma"] == 0.9999


def test_entries_that_differ_are_refused_by_name(tiny_conf: Path):
    (tiny_conf / "gsac.yml").write_text(TINY.replace("batch_size: 32", "batch_size: 64") + "  delay: 1\n")
    files = {"sac": tiny_conf / "sac.yml", "gsac": tiny_conf / "gsac.yml"}
    arms = parse_arms(["sac", "gsac", "sac:matched"])
    with pytest.raises(ArmError, match="batch_size: sac 32, gsac 64"):
        arm_entries(arms, "Pendulum-v1", files)
    entries, notes = arm_entries(arms, "Pendulum-v1", files, allow_different_entries=True)
    assert entries["sac_matched"]["gamma"] == matched_gamma(entries["gsac"])
    assert "differ in ['batch_size'] (allowed)" in notes[0] and "sac_matched is SAC with gamma" in notes[1]


def test_entries_can_come_from_another_env_id(tiny_conf: Path):
    # rl-zoo's files list FetchReach-v1; the runs of FetchReach-v4 take that entry, never the default
    for algo in ("sac", "gsac"):
        path = tiny_conf / f"{algo}.yml"
        path.write_text(path.read_text().replace("Pendulum-v1:", "Old-v1:") + "default:\n  batch_size: 8\n")
    files = {"sac": tiny_conf / "sac.yml", "gsac": tiny_conf / "gsac.yml"}
    arms = parse_arms(["sac", "gsac"])
    entries, notes = arm_entries(arms, "New-v4", files, entry_from="Old-v1")
    assert entries["sac"]["batch_size"] == 32 and entries["gsac"]["delay"] == 1
    note = "New-v4: every arm reads its file's entry of Old-v1 (--entry-from; gsac: gsac.yml, sac: sac.yml)"
    assert note in notes
    assert arm_entries(arms, "New-v4", files)[0]["sac"]["batch_size"] == 8  # without it: the default entry
    with pytest.raises(ArmError, match="--entry-from New-v4=Missing-v1: .* no entry for 'Missing-v1'$"):
        arm_entries(arms, "New-v4", files, entry_from="Missing-v1")


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--envs", "NoSuchEnv-v0", "--steps", "100"], "unknown environment 'NoSuchEnv-v0'"),
        (["--envs", "Pendulum-v1", "--steps", "100", "--arms", "sac", "tqcc"], "unknown algorithm 'tqcc'"),
        (["--envs", "Pendulum-v1", "--steps", "100", "--arms", "sac:gamma"], "is not KEY=VALUE"),
        (["--envs", "Pendulum-v1", "--steps", "100", "--conf-file", "sac"], "--conf-file expects KEY=VALUE"),
        (["--envs", "Pendulum-v1", "--steps", "100", "--entry-from", "Pendulum-v1"], "expects ENV=SOURCE"),
        (["--envs", "Pendulum-v1", "--steps", "100", "--entry-from", "Hopper-v5=Hopper-v4"], "not one of"),
        # refused before any run trains: a key no one knows, a text where a number goes
        (["--envs", "Pendulum-v1", "--steps", "100", "--arms", "sac:gama=0.9"], "hyperparameter 'gama'"),
        (["--envs", "Pendulum-v1", "--steps", "100", "--arms", "sac:gamma=abc"], "gamma must be a number"),
        (["--envs", "Pendulum-v1", "--steps", "100", "--arms", "gsac:tau=soft"], "tau must be a number"),
        (["--envs", "Pendulum-v1", "--steps", "100", "--arms", "gsac:delay=-1"], "delay must be >= 0"),
        (["--envs", "Pendulum-v1", "--steps", "100", "--arms", "gsac:delay_weights=[0,0]"], "all zero"),
    ],
)
def test_compare_errors_are_one_line(argv, message, capsys, tmp_path):
    assert cli.main(["compare", *argv, "--results-dir", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err.strip()
    assert (
        message in error and len(error.splitlines()) == 1 and error.startswith("sb3-delayed compare: error:")
    )
    assert not (tmp_path / "out" / "runs").exists()  # nothing trained


def test_claims(tmp_path: Path):
    root = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        root.mkdir()
        (root / "claim.json").write_text(f'{{"pid": {holder.pid}, "host": "{os.uname().nodename}"}}')
        assert not claim_run(root)  # a live holder on this host
    finally:
        holder.kill()
        holder.wait()
    assert claim_run(root)  # the holder died: taken over
    assert claim_run(root)  # ours already
    assert read_json(root / "claim.json")["pid"] == os.getpid()
    release_claim(root)
    assert not (root / "claim.json").exists()


# ----------------------------------------------------------------------------------------------
# Sweeps
# ----------------------------------------------------------------------------------------------
def compare_command(results: Path, conf: Path, steps: int, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "sb3_delayed", "compare", "--envs", "Pendulum-v1", "--arms", "sac", "gsac",
        "--seeds", "0", "--steps", str(steps), "--eval-freq", "100", "--eval-episodes", "1",
        "--results-dir", str(results), "--conf-dir", str(conf), "--no-random-scores", "--no-progress", *extra,
    ]  # fmt: skip


def histories(results: Path) -> dict[str, list[int]]:
    return {
        path.parent.parent.name: EvalHistory.load_csv(path).timesteps
        for path in sorted(results.glob("runs/Pendulum-v1/*/seed_0/evaluations.csv"))
    }


def test_a_killed_sweep_resumes_without_gap_or_duplicate_and_extends(tmp_path: Path, tiny_conf: Path):
    results = tmp_path / "results"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen(
        compare_command(results, tiny_conf, 400, "--no-report"), env=env, cwd=tmp_path,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not list(results.glob("models/Pendulum-v1/sac/seed_0/ckpt_*/state.json")):  # one checkpoint
        assert process.poll() is None and time.monotonic() < deadline, "the sweep ended before a checkpoint"
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGKILL)  # kill -9, mid-run
    process.wait()
    assert read_json(results / "runs/Pendulum-v1/sac/seed_0/run.json")["timesteps"] < 400

    run = lambda steps: subprocess.run(  # noqa: E731
        compare_command(results, tiny_conf, steps, "--no-report"), env=env, cwd=tmp_path,
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    finished = run(400)
    assert finished.returncode == 0, finished.stderr
    assert histories(results) == {"gsac": [100, 200, 300, 400], "sac": [100, 200, 300, 400]}
    resumed = read_json(results / "runs/Pendulum-v1/sac/seed_0/run.json")
    assert resumed["resumes"] == 1 and resumed["timesteps"] == 400 and resumed["status"] == "done"

    extended = run(600)  # a larger budget goes on from the final checkpoints
    assert extended.returncode == 0, extended.stderr
    assert histories(results) == {
        "gsac": [100, 200, 300, 400, 500, 600],
        "sac": [100, 200, 300, 400, 500, 600],
    }
    gsac_run = read_json(results / "runs/Pendulum-v1/gsac/seed_0/run.json")
    assert gsac_run["resumes"] >= 1
    # every option the model resolved, after defaults (the criterion's weights GSAC chose among them)
    options = gsac_run["options"]
    assert options["delay_weights"] == [1.0, 0.1] and options["backup_entropy"] is True
    assert "delay" not in resumed["options"] and resumed["options"]["gamma"] == 0.99
    assert "budget 600 steps: 0 runs done, 2 to run" in extended.stdout
    again = run(600)
    assert "budget 600 steps: 2 runs done, 0 to run" in again.stdout


def test_two_commands_on_one_folder_train_each_run_once(tmp_path: Path, tiny_conf: Path):
    results = tmp_path / "results"
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    command = compare_command(results, tiny_conf, 300, "--no-report")
    first, second = (
        subprocess.Popen(
            command, env=env, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
        )
        for _ in range(2)
    )
    outputs = [process.communicate(timeout=300)[0] for process in (first, second)]
    assert first.returncode == 0 and second.returncode == 0
    assert histories(results) == {"gsac": [100, 200, 300], "sac": [100, 200, 300]}
    # each run was set up once (rl-zoo prints this line when it builds a run)
    logs = [path.read_text() for path in results.glob("runs/Pendulum-v1/*/seed_0/train.log")]
    assert sum(log.count("Loading hyperparameters from") for log in logs) == 2
    # rl-zoo prints absolute paths; the logs name them relative to where the command ran
    assert all(str(tmp_path) not in log and "from: results/runs/Pendulum-v1/" in log for log in logs)
    for arm in ("sac", "gsac"):
        assert read_json(results / f"runs/Pendulum-v1/{arm}/seed_0/run.json")["resumes"] == 0
    assert all("budget 300 steps" in output for output in outputs)


def test_compare_writes_the_report_from_any_folder(tmp_path: Path, tiny_conf: Path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    command = compare_command(Path("out"), tiny_conf, 200)
    command[command.index("--seeds") + 1 : command.index("--seeds") + 2] = ["0", "1"]
    done = subprocess.run(command, cwd=elsewhere, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})  # fmt: skip
    assert done.returncode == 0, done.stderr
    out = elsewhere / "out"
    assert (out / "summary.md").is_file() and (out / "curves.png").is_file()
    assert "sb3-delayed compare" in (out / "COMMAND.txt").read_text()
    assert len(list(out.glob("runs/Pendulum-v1/*/seed_*/evaluations.csv"))) == 4


@pytest.mark.parametrize(
    "argv, message",
    [
        (["{tmp}"], "holds no evaluation history"),
        (["{tmp}", "--best-scores", "Hopper-v5"], "--best-scores expects KEY=VALUE"),
        (["{tmp}", "--gym-packages", "no_such_package"], "No module named 'no_such_package'"),
    ],
)
def test_report_errors_are_one_line(argv, message, capsys, tmp_path):
    assert cli.main(["report", *(arg.format(tmp=tmp_path) for arg in argv)]) == 2
    error = capsys.readouterr().err.strip()
    assert (
        message in error and len(error.splitlines()) == 1 and error.startswith("sb3-delayed report: error:")
    )


def test_namespaced_env_ids_are_one_folder(tmp_path: Path):
    from sb3_delayed.compare.storage import checkpoint_root, iter_runs, run_dir

    folder = run_dir(tmp_path, "sb3_delayed/UMaze-v0", "sac", 3)
    assert folder == tmp_path / "runs" / "sb3_delayed__UMaze-v0" / "sac" / "seed_3"
    assert (
        checkpoint_root(tmp_path, "sb3_delayed/UMaze-v0", "sac", 3).parent.parent.name
        == "sb3_delayed__UMaze-v0"
    )
    EvalHistory([100], [[1.0]], [[100]], [0.5]).save_csv(folder / "evaluations.csv")
    assert [run[:3] for run in iter_runs(tmp_path)] == [("sb3_delayed/UMaze-v0", "sac", 3)]


def test_the_sweep_bar_counts_resumed_steps_as_initial(tmp_path: Path, monkeypatch):
    """A resumed sweep's bar starts at the steps already trained, so its rate and time left count only
    the steps this sweep trains (not a jump of the resumed steps at its start)."""
    from sb3_delayed.compare import sweep
    from sb3_delayed.compare.runs import Job
    from sb3_delayed.compare.storage import run_dir

    bars = []

    class RecordedBar(sweep.tqdm):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            bars.append(self)

    monkeypatch.setattr(sweep, "tqdm", RecordedBar)
    jobs = [Job("Pendulum-v1", arm, 0, 4000, str(tmp_path), "sac") for arm in ("sac", "gsac")]
    history = run_dir(tmp_path, "Pendulum-v1", "sac", 0) / "evaluations.csv"
    EvalHistory([1000, 3000], [[1.0]] * 2, [[200]] * 2, [0.5, 1.5]).save_csv(history)
    with sweep.sweep_progress(jobs, "sweep", interval_s=60.0) as run_ended:
        (bar,) = bars
        assert (bar.initial, bar.n, bar.total) == (3000, 3000, 8000)
        EvalHistory([1000, 3000, 4000], [[1.0]] * 3, [[200]] * 3, [0.5, 1.5, 2.0]).save_csv(history)
        run_ended()
        assert (bar.initial, bar.n) == (3000, 4000)


def test_the_bars_redraw_once_a_minute_into_a_log_file(monkeypatch):
    """A background run's log (stderr not a terminal) gets a bar line a minute; a terminal twice a second."""
    from sb3_delayed.compare import sweep

    monkeypatch.setattr(sweep.sys.stderr, "isatty", lambda: False)
    assert sweep.bar_min_interval_s() == 60.0
    monkeypatch.setattr(sweep.sys.stderr, "isatty", lambda: True)
    assert sweep.bar_min_interval_s() == 0.5


def test_claim_takeover_has_one_winner(tmp_path: Path):
    root = tmp_path / "run"
    root.mkdir()
    dead = {"pid": 999999999, "host": os.uname().nodename}
    (root / "claim.json").write_text(json.dumps(dead))
    assert claim_run(root)
    assert read_json(root / "claim.json")["pid"] == os.getpid()
    assert sorted(path.name for path in root.iterdir()) == ["claim.json"]  # no private or dead files left
    (root / "claim.json").write_text("")  # a broken leftover is taken over too
    assert claim_run(root)


def test_a_changed_entry_is_not_resumed_silently(tmp_path: Path, tiny_conf: Path):
    from sb3_delayed.compare.sweep import SweepError, compare

    kwargs = dict(conf_dir=tiny_conf, eval_freq=100, eval_episodes=1, random_scores=False, report=False,
                  progress=False)  # fmt: skip
    compare(["Pendulum-v1"], ["sac"], [0], [100], tmp_path, **kwargs)
    with pytest.raises(SweepError, match="another entry"):  # the run refuses; any others would go on
        compare(["Pendulum-v1"], ["sac:batch_size=64@sac"], [0], [200], tmp_path, **kwargs)


def test_the_default_evaluation_frequency_fits_the_budgets():
    from sb3_delayed.compare.sweep import default_eval_freq

    assert default_eval_freq([2000]) == 200  # the README's example
    assert default_eval_freq([50_000, 100_000]) == 5000 and default_eval_freq([1_000_000]) == 5000
    assert default_eval_freq([1000, 1500]) == 100  # divides both, at most a tenth of the smallest
    assert default_eval_freq([7]) == 1


def test_keep_models_keeps_the_model_of_every_checkpoint(tmp_path: Path, tiny_conf: Path):
    from stable_baselines3 import SAC

    from sb3_delayed.compare.command import compare_parser
    from sb3_delayed.compare.storage import checkpoint_root, kept_model_path
    from sb3_delayed.compare.sweep import compare

    kwargs = dict(conf_dir=tiny_conf, eval_freq=100, eval_episodes=1, random_scores=False, report=False,
                  progress=False)  # fmt: skip
    compare(["Pendulum-v1"], ["sac"], [0], [200, 300], tmp_path / "kept", keep_models=True, **kwargs)
    root = checkpoint_root(tmp_path / "kept", "Pendulum-v1", "sac", 0)
    assert sorted(path.name for path in root.glob("model_*.zip")) == [
        "model_0000000100.zip", "model_0000000200.zip", "model_0000000300.zip"
    ]  # fmt: skip
    for steps in (100, 200, 300):
        model = SAC.load(kept_model_path(tmp_path / "kept", "Pendulum-v1", "sac", 0, steps))
        assert model.num_timesteps == steps
    # the newest checkpoint alone keeps a replay buffer
    assert [path.relative_to(root).as_posix() for path in root.rglob("replay_buffer*")] == [
        "ckpt_0000000300/replay_buffer.npz"
    ]
    # the readers of sb3_delayed.compare.models: newest checkpoints, kept models, a run's model by steps
    from sb3_delayed.compare.models import (
        kept_models,
        load_model,
        load_run_model,
        newest_checkpoints,
        run_env_wrapper,
    )

    assert run_env_wrapper(tmp_path / "kept", "Pendulum-v1", "sac", 0) is None  # the entry has no env_wrapper

    assert [row[:3] for row in newest_checkpoints(tmp_path / "kept")] == [("Pendulum-v1", "sac", 0)]
    assert list(newest_checkpoints(tmp_path / "kept", arms=["gsac"])) == []
    assert [row[3] for row in kept_models(tmp_path / "kept", seeds=[0])] == [100, 200, 300]
    assert isinstance(load_model(root / "ckpt_0000000300"), SAC)
    for steps, expected in ((None, 300), (300, 300), (200, 200)):
        assert load_run_model(tmp_path / "kept", "Pendulum-v1", "sac", 0, steps).num_timesteps == expected
    with pytest.raises(FileNotFoundError, match="at 150 steps"):
        load_run_model(tmp_path / "kept", "Pendulum-v1", "sac", 0, 150)
    with pytest.raises(FileNotFoundError, match="no checkpoint of Pendulum-v1 / gsac / seed 0"):
        load_run_model(tmp_path / "kept", "Pendulum-v1", "gsac", 0)
    compare(["Pendulum-v1"], ["sac"], [0], [100], tmp_path / "plain", **kwargs)
    assert not list(checkpoint_root(tmp_path / "plain", "Pendulum-v1", "sac", 0).glob("model_*"))
    flags = ["--envs", "Pendulum-v1", "--steps", "100"]
    assert compare_parser().parse_args([*flags, "--keep-models"]).keep_models
    assert not compare_parser().parse_args(flags).keep_models


def test_a_failed_run_does_not_stop_the_others(tmp_path: Path, tiny_conf: Path, capsys):
    from sb3_delayed.compare.sweep import SweepError, compare

    kwargs = dict(conf_dir=tiny_conf, eval_freq=100, eval_episodes=1, random_scores=False, report=False,
                  progress=False)  # fmt: skip
    # a train frequency unit that passes every check before the sweep and fails when the run builds its model
    arms = ["gsac:train_freq=[1,fortnight]@broken", "sac"]
    with pytest.raises(SweepError, match=r"1 runs failed .*Pendulum-v1/broken/seed_0: .*fortnight"):
        compare(["Pendulum-v1"], arms, [0], [100], tmp_path, **kwargs)
    assert read_json(tmp_path / "runs" / "Pendulum-v1" / "sac" / "seed_0" / "run.json")["status"] == "done"
    assert "fortnight" in (tmp_path / "runs" / "Pendulum-v1" / "broken" / "seed_0" / "train.log").read_text()
    code = cli.main(["compare", "--envs", "Pendulum-v1", "--arms", *arms, "--seeds", "0", "--steps", "100",
                     "--conf-dir", str(tiny_conf), "--eval-freq", "100", "--results-dir", str(tmp_path),
                     "--no-report", "--no-random-scores"])  # fmt: skip
    err = capsys.readouterr().err  # (the progress bar, then one line)
    assert code == 2 and "Traceback" not in err
    assert err.splitlines()[-1].startswith("sb3-delayed compare: error: 1 runs failed")


def test_random_scores_use_each_envs_entry_kwargs(tmp_path: Path, tiny_conf: Path, monkeypatch):
    from sb3_delayed.compare import sweep

    made = {}

    def random_policy_score(env_id, n_episodes, env_kwargs=None):
        made[env_id] = env_kwargs
        return 0.0

    monkeypatch.setattr(sweep, "random_policy_score", random_policy_score)
    (tiny_conf / "sac.yml").write_text(TINY + "  env_kwargs:\n    g: 5.0\n")
    (tiny_conf / "gsac.yml").write_text(TINY + "  env_kwargs:\n    g: 5.0\n  delay: 1\n")
    sweep.compare(["Pendulum-v1"], ["sac"], [0], [100], tmp_path, conf_dir=tiny_conf, eval_freq=100,
                  eval_episodes=1, report=False, progress=False,
                  env_kwargs={"render_mode": None})  # fmt: skip
    assert made == {"Pendulum-v1": {"g": 5.0, "render_mode": None}}  # the entry's, with the command's


def test_a_training_run_keeps_its_claim_fresh_between_evaluations(
    tmp_path: Path, tiny_conf: Path, monkeypatch
):
    from sb3_delayed.compare import runs
    from sb3_delayed.compare.sweep import compare

    refreshed = []
    monkeypatch.setattr(runs, "CLAIM_REFRESH_S", 0.0)
    monkeypatch.setattr(runs, "refresh_claim", lambda root: refreshed.append(root))
    compare(["Pendulum-v1"], ["sac"], [0], [200], tmp_path, conf_dir=tiny_conf, eval_freq=200,
            eval_episodes=1, random_scores=False, report=False, progress=False)  # fmt: skip
    assert len(refreshed) > 100  # at every step here (one evaluation only)


def test_ray_asks_a_gpu_for_cuda_runs_and_goes_on_after_a_failed_task(tmp_path: Path, monkeypatch):
    import types

    from sb3_delayed.compare import sweep
    from sb3_delayed.compare.runs import Job

    asked, refs = {}, {}

    class Task:
        def __init__(self, function):
            self.function = function

        def options(self, num_gpus):
            def remote(job):
                asked[job.arm] = num_gpus
                refs[job.arm] = job
                return job.arm  # an object ref stands for the task's result

            return types.SimpleNamespace(remote=remote)

    def get(ref):
        job = refs[ref]
        if job.arm == "broken":
            raise RuntimeError("node lost")
        return {"env_id": job.env_id, "arm": job.arm, "seed": job.seed}

    fake = types.SimpleNamespace(is_initialized=lambda: True, remote=lambda **_: Task, get=get,
                                 wait=lambda pending, num_returns: (pending[:1], pending[1:]))  # fmt: skip
    monkeypatch.setitem(sys.modules, "ray", fake)
    jobs = [Job("Pendulum-v1", arm, 0, 100, str(tmp_path), "sac", device=device)
            for arm, device in (("broken", "cpu"), ("gpu", "cuda:0"), ("cpu", "cpu"))]  # fmt: skip
    results = sweep.run_ray(jobs, "auto", progress=False)
    assert asked == {"broken": 0.0, "gpu": 1.0, "cpu": 0.0}
    assert [result["arm"] for result in results] == ["broken", "gpu", "cpu"]
    assert results[0]["failed"] == "RuntimeError: node lost" and "failed" not in results[1]


def _point_maze_conf(tmp_path: Path, learning_starts: int, extra: str = "") -> Path:
    """A conf folder whose ``sac.yml`` trains a tiny SAC on ``PointMaze_UMaze-v3`` (``extra``: more keys)."""
    conf = tmp_path / "conf"
    conf.mkdir()
    (conf / "sac.yml").write_text(
        "PointMaze_UMaze-v3:\n  n_timesteps: 1000\n  policy: 'MultiInputPolicy'\n"
        f"  learning_starts: {learning_starts}\n  batch_size: 16\n  buffer_size: 2000\n"
        f"  policy_kwargs: 'dict(net_arch=[8])'\n{extra}"
    )
    return conf


def test_success_of_a_gymnasium_robotics_maze_is_recorded_and_resumed(tmp_path: Path):
    """gymnasium-robotics' mazes report ``info["success"]`` (not SB3's ``"is_success"``): every evaluation's
    episode successes land in the history, survive a checkpoint's resume and reach the report."""
    pytest.importorskip("gymnasium_robotics")
    from sb3_delayed.compare.sweep import compare

    conf = _point_maze_conf(tmp_path, learning_starts=50)
    kwargs = dict(conf_dir=conf, eval_freq=100, eval_episodes=2, random_scores=False, progress=False,
                  gym_packages=["gymnasium_robotics"], checkpoint_freq=100)  # fmt: skip
    compare(["PointMaze_UMaze-v3"], ["sac"], [0], [100], tmp_path / "out", report=False, **kwargs)
    compare(["PointMaze_UMaze-v3"], ["sac"], [0], [200], tmp_path / "out", **kwargs)  # resumes at 100
    run = tmp_path / "out" / "runs" / "PointMaze_UMaze-v3" / "sac" / "seed_0"
    history = EvalHistory.load_csv(run / "evaluations.csv")
    assert history.timesteps == [100, 200] and read_json(run / "run.json")["resumes"] == 1
    assert [len(row) for row in history.successes] == [2, 2]
    assert all(value in (0.0, 1.0) for row in history.successes for value in row)
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "| PointMaze_UMaze-v3 | success_rate |" in summary and (tmp_path / "out" / "success.png").is_file()


def test_a_her_runs_model_loads_without_an_env(tmp_path: Path, monkeypatch):
    """A run whose entry samples with ``HerReplayBuffer`` (SB3 needs the env to build it when it loads the
    model): ``load_run_model`` makes the env from the run's id and entry, and the model acts."""
    pytest.importorskip("gymnasium_robotics")
    from stable_baselines3 import HerReplayBuffer

    from sb3_delayed.compare.models import load_run_model
    from sb3_delayed.compare.sweep import compare

    her = "  replay_buffer_class: HerReplayBuffer\n  replay_buffer_kwargs: 'dict(n_sampled_goal=2)'\n"
    her += "  normalize: True\n"  # as rl-zoo's Fetch entries: VecNormalize statistics in the checkpoint
    conf = _point_maze_conf(tmp_path, learning_starts=301, extra=her)  # HER samples after a whole episode
    compare(["PointMaze_UMaze-v3"], ["sac"], [0], [400], tmp_path / "out", conf_dir=conf, eval_freq=400,
            eval_episodes=1, random_scores=False, progress=False, report=False,
            gym_packages=["gymnasium_robotics"], checkpoint_freq=400)  # fmt: skip
    fresh = tmp_path / "fresh"  # a user's new folder: nothing of the comparison's working directory
    fresh.mkdir()
    monkeypatch.chdir(fresh)
    model = load_run_model(tmp_path / "out", "PointMaze_UMaze-v3", "sac", 0)
    assert model.num_timesteps == 400 and isinstance(model.replay_buffer, HerReplayBuffer)
    # rl-zoo's enjoy replays the final model, with its VecNormalize statistics, from the run's zoo folder
    zoo = tmp_path / "out" / "models" / "PointMaze_UMaze-v3" / "sac" / "seed_0" / "zoo"
    assert (zoo / "sac" / "PointMaze_UMaze-v3_1" / "PointMaze_UMaze-v3" / "vecnormalize.pkl").is_file()
    enjoy = ["enjoy", "--algo", "sac", "--env", "PointMaze_UMaze-v3", "-f", str(zoo), "--exp-id", "1"]
    assert cli.main([*enjoy, "-n", "20", "--no-render", "--gym-packages", "gymnasium_robotics"]) in (0, None)
    action, _ = model.predict(model.observation_space.sample(), deterministic=True)
    assert model.action_space.contains(action)
    # the PointMaze measurement reads the same model on shared starts and goals
    from sb3_delayed.experiments import pointmaze_reach

    reach = tmp_path / "reach"
    argv = ["--results", str(tmp_path / "out"), "--env", "PointMaze_UMaze-v3", "--episodes", "2"]
    pointmaze_reach.main([*argv, "--out", str(reach)])
    rows = (reach / "reach.csv").read_text().splitlines()
    assert rows[0].startswith("arm,seed,steps,episode,distance,") and len(rows) == 3
    assert (reach / "reach.png").is_file() and "--episodes 2" in (reach / "COMMAND.txt").read_text()

    def not_again(*args, **kwargs):
        raise AssertionError("a measured run was measured again")

    monkeypatch.setattr(pointmaze_reach, "rollout", not_again)
    pointmaze_reach.main([*argv, "--out", str(reach)])  # measured already: read back
    assert (reach / "reach.csv").read_text().splitlines() == rows
    assert "sac,all,1,2," in (reach / "reach_bands.csv").read_text()
    # and every run on one shared set of goals, through the checkpoint's frozen VecNormalize statistics
    from sb3_delayed.experiments import goal_success

    checkpoint = next(iter(goal_success.newest_checkpoints(tmp_path / "out")))[3]
    normalizer = goal_success.frozen_normalizer(checkpoint, "PointMaze_UMaze-v3")
    assert normalizer is not None and not normalizer.training and normalizer.obs_rms is not None
    shared = tmp_path / "shared"
    argv = ["--results", str(tmp_path / "out"), "--env", "PointMaze_UMaze-v3", "--episodes", "2"]
    goal_success.main([*argv, "--out", str(shared)])
    rows = (shared / "episodes.csv").read_text().splitlines()
    assert rows[0] == "arm,seed,steps,episode,success,length,return" and len(rows) == 3
    assert (shared / "success.png").is_file() and "sac,1," in (shared / "summary.csv").read_text()
    monkeypatch.setattr(goal_success, "play", not_again)
    goal_success.main([*argv, "--out", str(shared)])  # measured already: read back
    assert (shared / "episodes.csv").read_text().splitlines() == rows


def test_arms_notes_of_earlier_commands_are_kept(tmp_path: Path):
    notes = tmp_path / "arms.txt"
    same_entry = "Ant-v5: SAC and GSAC read the same entry apart from GSAC's own keys"
    record_notes(notes, [same_entry])
    record_notes(notes, [])  # a later command whose arms need no note (e.g. GSAC arms only)
    record_notes(notes, ["Hopper-v5: note b", same_entry, "Hopper-v5: note b"])
    assert notes.read_text().splitlines() == [same_entry, "Hopper-v5: note b"]
