"""MuJoCo benchmark (benchmarks/mujoco.py, a configuration of ``sb3-delayed compare``, and its report,
``sb3_delayed.compare.report``) on tiny budgets.

The runs are exercised on Pendulum-v1 with tiny networks through exactly the code a MuJoCo run takes
(rl-zoo experiment manager, EvalCallback, checkpoints: ``sb3_delayed.compare.runs``); the report on
synthetic histories whose statistics are recomputed here independently.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

REPO_ROOT = Path(__file__).resolve().parent.parent
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

from benchmarks import _common  # noqa: E402
from benchmarks import mujoco as runner  # noqa: E402
from sb3_delayed.compare import bootstrap, report, runs, scores  # noqa: E402
from sb3_delayed.discount import DelayedDiscount  # noqa: E402

TINY = """
Pendulum-v1:
  n_timesteps: 2000
  policy: MlpPolicy
  learning_starts: 100
  batch_size: 32
  buffer_size: 5000
  policy_kwargs: "dict(net_arch=[16])"
"""


@pytest.fixture()
def tiny_hyperparams(tmp_path: Path) -> Path:
    folder = tmp_path / "hyperparams"
    folder.mkdir()
    (folder / "sac.yml").write_text(TINY)
    (folder / "gsac.yml").write_text(TINY + "  delay: 1\n  gammas: [0.99, 0.99]\n")
    return folder


def _argv(results: Path, hyperparams: Path, arm: str, steps: int, ckpt: int = 200) -> list[str]:
    return [
        "--envs", "Pendulum-v1", "--arms", arm, "--seeds", "0", "--steps", str(steps),
        "--eval-freq", "200", "--eval-episodes", "2", "--checkpoint-freq", str(ckpt),
        "--results-dir", str(results), "--hyperparams-dir", str(hyperparams), "--no-random-scores",
        "--verbose", "0",
    ]  # fmt: skip


# ----------------------------------------------------------------------------------------------
# Atomic files and checkpoints
# ----------------------------------------------------------------------------------------------
def test_atomic_write_keeps_previous_file_on_crash(tmp_path: Path):
    target = tmp_path / "evaluations.csv"
    _common.atomic_write_text(target, "old\n")

    def crash(tmp: str) -> None:
        with open(tmp, "w") as handle:
            handle.write("half")
        raise RuntimeError("killed mid-write")

    with pytest.raises(RuntimeError):
        _common.atomic_save(target, crash)
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["evaluations.csv"]  # no temporary left


@pytest.mark.parametrize("n_added", [37, 73])  # partly filled, wrapped around
def test_replay_buffer_checkpoint_round_trip(tmp_path: Path, n_added: int):
    from gymnasium import spaces
    from stable_baselines3.common.buffers import ReplayBuffer

    obs_space = spaces.Box(-1, 1, (3,), np.float32)
    act_space = spaces.Box(-1, 1, (2,), np.float32)
    rng = np.random.default_rng(0)
    buffer = ReplayBuffer(50, obs_space, act_space, device="cpu")
    for _ in range(n_added):
        obs, next_obs, action = rng.normal(size=(1, 3)), rng.normal(size=(1, 3)), rng.normal(size=(1, 2))
        done = np.array([rng.random() < 0.1])
        buffer.add(obs, next_obs, action, rng.normal(size=1), done, [{"TimeLimit.truncated": False}])
    _common.save_replay_buffer(buffer, tmp_path / "buffer.npz")
    restored = ReplayBuffer(50, obs_space, act_space, device="cpu")
    _common.load_replay_buffer(restored, tmp_path / "buffer.npz")
    n_filled = min(n_added, 50)
    assert (restored.pos, restored.full) == (buffer.pos, buffer.full)
    last = (buffer.pos - 1) % 50
    for name in ("observations", "next_observations", "actions", "rewards"):
        np.testing.assert_array_equal(getattr(restored, name)[:n_filled], getattr(buffer, name)[:n_filled])
    keep = np.arange(n_filled) != last
    np.testing.assert_array_equal(restored.dones[:n_filled][keep], buffer.dones[:n_filled][keep])
    # the interrupted episode ends as a time-limit truncation: no target crosses into the next episode,
    # the one-step target still bootstraps (done * (1 - timeout) = 0)
    assert restored.dones[last, 0] == 1 and restored.timeouts[last, 0] == 1
    # only the filled rows are written
    with np.load(tmp_path / "buffer.npz") as data:
        assert data["array:observations"].shape[0] == n_filled


def test_incomplete_checkpoint_and_status_files_are_never_taken_as_done(tmp_path: Path):
    root = tmp_path / "ckpts"
    (root / "ckpt_0000000400").mkdir(parents=True)  # killed before state.json was written
    (root / "ckpt_0000000400" / "model.zip").write_bytes(b"")
    (root / ".tmp_ckpt_0000000600_1").mkdir()  # killed before the rename
    (root / ".tmp_ckpt_0000000600_1" / "state.json").write_text('{"timesteps": 600}')
    (root / "ckpt_0000000200").mkdir()
    (root / "ckpt_0000000200" / "model.zip").write_bytes(b"")
    _common.atomic_write_json(root / "ckpt_0000000200" / "state.json", {"timesteps": 200})
    path, state = runs.latest_checkpoint(root)
    assert path.name == "ckpt_0000000200" and state["timesteps"] == 200

    job = runs.Job("Pendulum-v1", "sac", 0, 1000, str(tmp_path), "sac")
    assert runs.job_status(job) == "new"
    info = _common.run_dir(tmp_path, "Pendulum-v1", "sac", 0) / "run.json"
    info.parent.mkdir(parents=True)
    info.write_text('{"timesteps": 10')  # half-written by a writer that was not atomic
    assert runs.job_status(job) == "new"
    _common.atomic_write_json(info, {"timesteps": 600})
    assert runs.job_status(job) == "partial"
    _common.atomic_write_json(info, {"timesteps": 1000})
    assert runs.job_status(job) == "done"


def test_history_without_checkpoint_is_archived_not_overwritten(tmp_path: Path):
    out_dir = tmp_path / "run"
    assert runs.archive_orphaned_history(out_dir) is None
    history = _common.EvalHistory([200], [[-1.0, -2.0]], [[200, 200]], [1.5])
    history.save_csv(out_dir / "evaluations.csv")
    _common.atomic_write_json(out_dir / "run.json", {"timesteps": 200})
    archive = runs.archive_orphaned_history(out_dir)
    assert archive == out_dir / "restarted_0" and not (out_dir / "evaluations.csv").exists()
    assert _common.EvalHistory.load_csv(archive / "evaluations.csv") == history
    assert json.loads((archive / "run.json").read_text()) == {"timesteps": 200}


def test_newest_checkpoints_of_the_chosen_runs_only(tmp_path: Path):
    runs = [("Hopper-v5", "sac", 0, 200), ("Hopper-v5", "sac", 0, 400)]
    runs += [("Hopper-v5", "gsac_d1", 1, 200), ("Ant-v5", "sac", 1, 200)]
    for env_id, arm, seed, steps in runs:
        folder = _common.checkpoint_root(tmp_path, env_id, arm, seed) / f"ckpt_{steps:010d}"
        folder.mkdir(parents=True)
        (folder / "model.zip").write_bytes(b"")
        _common.atomic_write_json(folder / "state.json", {"timesteps": steps})

    def chosen(**choose):
        return [(env, arm, seed, int(path.name[5:])) for env, arm, seed, path in
                _common.newest_checkpoints(tmp_path, **choose)]  # fmt: skip

    ant, hopper_gsac, hopper_sac = ("Ant-v5", "sac", 1, 200), ("Hopper-v5", "gsac_d1", 1, 200), runs[1]
    assert chosen() == [ant, hopper_gsac, hopper_sac]  # the newest checkpoint of each run
    assert chosen(envs=["Hopper-v5"], arms=["sac"]) == [hopper_sac]
    assert chosen(seeds=[1]) == [ant, hopper_gsac]


def test_job_validation_names_the_bad_argument(tmp_path: Path):
    with pytest.raises(ValueError, match="checkpoint_freq"):
        runs.Job("Pendulum-v1", "sac", 0, 1000, "", "sac", eval_freq=200, checkpoint_freq=300).validate()
    with pytest.raises(ValueError, match="multiple of eval_freq"):
        runs.Job("Pendulum-v1", "sac", 0, 1100, "", "sac", eval_freq=200, checkpoint_freq=200).validate()
    with pytest.raises(ValueError, match="eval_episodes"):
        runs.Job("Pendulum-v1", "sac", 0, 1000, "", "sac", eval_episodes=0).validate()


DELAYS = {
    "gsac_d1": 1,
    "gsac_d2": 2,
    "gsac_d1_mass": 1,
    "gsac_d2_mass": 2,
    "gsac_d1_bf16": 1,
    "gsac_d1_w01": 1,
}


def test_shipped_settings_differ_only_by_the_delay():
    from sb3_delayed.compare.arms import parse_arms
    from sb3_delayed.compare.sweep import arm_entries, config_files

    arms = parse_arms(list(_common.ARM_SPECS.values()))
    assert [arm.name for arm in arms] == list(_common.ARM_SPECS)
    for conf in ("paper", "default"):
        files = config_files({"sac", "gsac"}, runner.default_hyperparams_dir(conf), None)
        for env_id in _common.ALL_MUJOCO_ENVS:
            entries, notes = arm_entries(arms, env_id, files)  # refuses entries that differ beyond the delay
            assert notes == [f"{env_id}: SAC and GSAC read the same entry apart from GSAC's own keys"]
            assert entries["sac_g995"]["gamma"] == 0.995
            assert entries["sac_g997"]["gamma"] == 0.997
            # the default's candidates: SAC's update at 0.997 and the D=3 criterion toward 0.999, both without
            # the entropy bonus in their targets
            sac_noent, toward = entries["sac_g997_noent"], entries["gsac_toward999_noent"]
            assert (sac_noent["delay"], sac_noent["gammas"]) == (0, [0.997])
            assert sac_noent["backup_entropy"] is False
            assert {**sac_noent, "n_steps": 8} == entries["sac_g997_noent_n8"]  # one change: 8-step targets
            assert (toward["delay"], toward["gammas"], toward["backup_entropy"]) == (3, [0.99] * 4, False)
            expected = DelayedDiscount.toward_geometric(0.99, 0.999, 3).weights
            np.testing.assert_allclose(toward["delay_weights"], expected, rtol=1e-5)
            counterpart = entries["gsac_toward999_noent_n8_shared"]
            with_bonus = entries["gsac_toward999_n8_shared"]
            assert "backup_entropy" not in with_bonus  # one change against the counterpart: the bonus kept
            assert {**with_bonus, "backup_entropy": False} == counterpart
            one_step = entries["gsac_toward999_noent_shared"]  # one change: one-step targets
            assert "n_steps" not in one_step and {**one_step, "n_steps": 8} == counterpart
            assert {**entries["gsac_toward999_noent_n3_shared"], "n_steps": 8} == counterpart  # 3-step
            for arm, delay in DELAYS.items():
                entry = entries[arm]
                assert entry["delay"] == delay and len(entry["gammas"]) == delay + 1
                default_scale = "step" if conf == "paper" else "mass"
                assert entry.get("entropy_scale", "mass") == (
                    "mass" if arm.endswith("_mass") else default_scale
                )
                assert entry.get("matmul_precision") == ("bf16" if arm.endswith("_bf16") else None)
                # every arm pins its criterion: the paper's one-hot L_D, or Phi_0 + 0.1 Phi_1 (the default)
                one_hot = [0.0] * delay + [1.0]
                assert entry["delay_weights"] == ([1.0, 0.1] if arm.endswith("_w01") else one_hot)


# ----------------------------------------------------------------------------------------------
# Kill, resume, skip
# ----------------------------------------------------------------------------------------------
def test_killed_run_resumes_without_gap_or_duplicate(tmp_path: Path, tiny_hyperparams: Path):
    results = tmp_path / "results"
    argv = _argv(results, tiny_hyperparams, "gsac_d2", steps=800)
    ckpt_root = _common.checkpoint_root(results, "Pendulum-v1", "gsac_d2", 0)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    process = subprocess.Popen(
        [sys.executable, str(REPO_ROOT / "benchmarks" / "mujoco.py"), *argv],
        cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while not ckpt_root.is_dir() or runs.latest_checkpoint(ckpt_root) is None:
        assert process.poll() is None, process.stderr.read().decode()[-2000:]
        assert time.monotonic() < deadline, "no checkpoint within 120 s"
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    process.stderr.close()
    _, state = runs.latest_checkpoint(ckpt_root)
    killed_at = state["timesteps"]
    assert killed_at < 800, "the run finished before it could be killed"
    run_dir = _common.run_dir(results, "Pendulum-v1", "gsac_d2", 0)
    assert json.loads((run_dir / "run.json").read_text())["status"] == "running"
    assert json.loads((run_dir / "run.json").read_text())["timesteps"] < 800
    before = _common.EvalHistory.from_dict(state["evaluations"])
    assert before.timesteps == list(range(200, killed_at + 1, 200))

    assert runner.main(argv) == 0  # resume, in this process

    after = _common.EvalHistory.load_csv(run_dir / "evaluations.csv")
    assert after.timesteps == list(range(200, 801, 200))  # no gap, no duplicate
    assert all(len(r) == 2 for r in after.results)
    n_before = len(before)
    np.testing.assert_allclose(after.results[:n_before], before.results, rtol=1e-5)  # history kept
    assert np.all(np.diff(after.wall_time_s) > 0)
    info = json.loads((run_dir / "run.json").read_text())
    assert (info["status"], info["timesteps"], info["resumes"]) == ("done", 800, 1)
    assert info["hyperparams"]["delay"] == 2 and info["hyperparams"]["gammas"] == [0.99] * 3
    ckpt, final_state = runs.latest_checkpoint(ckpt_root)
    assert final_state["timesteps"] == 800
    with np.load(ckpt / "replay_buffer.npz") as data:  # the buffer was restored, not refilled from empty
        assert int(data["pos"]) == 800
    from sb3_delayed import GSAC

    model = GSAC.load(ckpt / "model.zip", device="cpu", buffer_size=1)
    assert model.num_timesteps == 800 and model.delay == 2

    # a finished run is skipped: nothing is rewritten
    stamp = (run_dir / "evaluations.csv").stat().st_mtime_ns
    assert runner.main(argv) == 0
    assert (run_dir / "evaluations.csv").stat().st_mtime_ns == stamp


def test_local_process_pool_runs_every_job(tmp_path: Path, tiny_hyperparams: Path):
    results = tmp_path / "results"
    argv = _argv(results, tiny_hyperparams, "sac", steps=200)
    argv[argv.index("--seeds") + 1] = "0"
    argv[argv.index("--seeds") + 2 : argv.index("--seeds") + 2] = ["1"]
    assert runner.main([*argv, "--workers", "2"]) == 0
    returns = []
    for seed in (0, 1):
        run_dir = _common.run_dir(results, "Pendulum-v1", "sac", seed)
        history = _common.EvalHistory.load_csv(run_dir / "evaluations.csv")
        assert history.timesteps == [200]
        assert json.loads((run_dir / "run.json").read_text())["seeds_used"] == [seed]
        returns.append(history.results[0])
    assert returns[0] != returns[1]  # two seeds, two runs


# ----------------------------------------------------------------------------------------------
# Ray launcher
# ----------------------------------------------------------------------------------------------
def test_ray_launcher_on_a_local_instance(tmp_path: Path, tiny_hyperparams: Path):
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'sb3-delayed[ray]')")
    results = tmp_path / "results"
    argv = [*_argv(results, tiny_hyperparams, "sac", steps=200), "--launcher", "ray"]
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        assert runner.main(argv) == 0
    finally:
        ray.shutdown()
    run_dir = _common.run_dir(results, "Pendulum-v1", "sac", 0)
    history = _common.EvalHistory.load_csv(run_dir / "evaluations.csv")
    assert history.timesteps == [200] and all(len(r) == 2 for r in history.results)
    assert json.loads((run_dir / "run.json").read_text())["status"] == "done"


# ----------------------------------------------------------------------------------------------
# Report on synthetic evaluation histories
# ----------------------------------------------------------------------------------------------
def _synthetic_results(folder: Path) -> dict:
    """Histories with known returns: env A seeds 0-3, env B seeds 0-2 (and one seed stopping early)."""
    rng = np.random.default_rng(1)
    truth: dict = {}
    for env_id, n_seeds, scale in (("EnvA-v0", 4, 100.0), ("EnvB-v0", 3, 10.0)):
        for arm, shift in (("sac", 0.0), ("gsac_d1", 0.5)):
            for seed in range(n_seeds):
                steps = [5_000 * k for k in range(1, 21)]
                if env_id == "EnvB-v0" and seed == 2:
                    steps = steps[:12]  # a run that only reached 60k
                history = _common.EvalHistory()
                for t in steps:
                    returns = list(scale * (t / 1e5 + shift + rng.normal(0, 0.3, size=3)))
                    history.timesteps.append(t)
                    history.results.append(returns)
                    history.ep_lengths.append([1000] * 3)
                    history.wall_time_s.append(t / 50.0)
                    truth[(env_id, arm, seed, t)] = float(np.mean(returns))
                history.save_csv(_common.run_dir(folder, env_id, arm, seed) / "evaluations.csv")
    _common.atomic_write_text(folder / "random_scores.csv", "env_id,random_return,episodes\nEnvA-v0,-50,10\n")
    return truth


def test_report_statistics_match_an_independent_computation(tmp_path: Path):
    truth = _synthetic_results(tmp_path)
    rows = report.make_report(tmp_path, reps=200)
    assert {r["budget"] for r in rows} == {50_000, 100_000}
    for name in ("curves.png", "aggregate.png", "summary.csv", "summary.md"):
        assert (tmp_path / name).stat().st_size > 0

    def row(budget, scope, metric, arm):
        (match,) = [
            r
            for r in rows
            if (r["budget"], r["scope"], r["metric"], r["arm"]) == (budget, scope, metric, arm)
        ]
        return match

    # per env: mean over the seeds that reached the budget, CI around it
    r = row(100_000, "EnvB-v0", "mean_return", "gsac_d1")
    expected = np.mean([truth[("EnvB-v0", "gsac_d1", s, 100_000)] for s in range(2)])
    assert r["n_seeds"] == 2 and r["value"] == pytest.approx(expected)
    assert r["ci_low"] <= r["value"] <= r["ci_high"]
    assert row(50_000, "EnvB-v0", "mean_return", "sac")["n_seeds"] == 3
    r = row(50_000, "EnvA-v0", "mean_return_to_budget", "sac")  # mean of the 10 evaluations up to 50k
    per_seed = [np.mean([truth[("EnvA-v0", "sac", s, 5_000 * k)] for k in range(1, 11)]) for s in range(4)]
    assert r["n_seeds"] == 4 and r["value"] == pytest.approx(np.mean(per_seed))

    # normalisation: random score -> 0 (EnvA from the file, EnvB the lowest mean seen), best mean seen by
    # the budget -> 1
    def bounds(env_id, budget):
        means = [v for (e, _, _, t), v in truth.items() if e == env_id and t <= budget]
        return (-50.0 if env_id == "EnvA-v0" else min(means)), max(means)

    def normalised(env_id, arm, seed, budget):
        low, high = bounds(env_id, budget)
        return (truth[(env_id, arm, seed, budget)] - low) / (high - low)

    written = np.genfromtxt(
        tmp_path / "normalisers.csv", delimiter=",", names=True, dtype=None, encoding=None
    )
    assert len(written) == 4
    for budget, env_id, low, high, *_sources in written:
        assert (low, high) == pytest.approx(bounds(env_id, budget), rel=1e-5)

    for budget, n_runs in ((50_000, 3), (100_000, 2)):  # common number of runs across the two envs
        scores = {
            arm: np.array(
                [[normalised(e, arm, s, budget) for e in ("EnvA-v0", "EnvB-v0")] for s in range(n_runs)]
            )
            for arm in ("sac", "gsac_d1")
        }
        iqm = row(budget, "EnvA-v0+EnvB-v0", "iqm_normalised", "gsac_d1")
        assert iqm["n_seeds"] == n_runs
        # (rel: the CSV keeps 6 significant digits of each return)
        assert iqm["value"] == pytest.approx(stats.trim_mean(scores["gsac_d1"].ravel(), 0.25), rel=1e-5)
        assert iqm["ci_low"] <= iqm["value"] <= iqm["ci_high"]
        # probability of improvement: P(X > Y) + P(X = Y) / 2 over run pairs, averaged over envs
        x, y = scores["gsac_d1"], scores["sac"]
        pairs = [
            np.mean((x[:, m, None] > y[None, :, m]) + 0.5 * (x[:, m, None] == y[None, :, m]))
            for m in range(2)
        ]
        poi = row(budget, "EnvA-v0+EnvB-v0", "prob_improvement_over_sac", "gsac_d1")
        assert poi["value"] == pytest.approx(np.mean(pairs))
        assert 0.0 <= poi["ci_low"] <= poi["value"] <= poi["ci_high"] <= 1.0


def test_a_budgets_statistics_do_not_change_when_runs_go_on_past_it(tmp_path: Path):
    _synthetic_results(tmp_path)
    before = report.make_report(tmp_path, budgets=[50_000], reps=200)
    # seed 0 of EnvA's gsac_d1 goes on to 150k with returns far above everything seen by 50k
    path = _common.run_dir(tmp_path, "EnvA-v0", "gsac_d1", 0) / "evaluations.csv"
    history = _common.EvalHistory.load_csv(path)
    for t in (105_000, 150_000):
        history.timesteps.append(t)
        history.results.append([1e4, 1e4, 1e4])
        history.ep_lengths.append([1000] * 3)
        history.wall_time_s.append(t / 50.0)
    history.save_csv(path)
    after = report.make_report(tmp_path, budgets=[50_000, 150_000], reps=200)
    assert [r for r in after if r["budget"] == 50_000] == before
    assert report.make_report(tmp_path, budgets=[50_000], reps=200) == before
    short = scores.truncated(scores.load_histories(tmp_path), 50_000)  # what the 50k figure shows
    assert (
        max(h.timesteps[-1] for arms in short.values() for runs in arms.values() for h in runs.values())
        == 50_000
    )
    with pytest.raises(ValueError, match="at or before 1000 steps"):
        report.make_report(tmp_path, budgets=[1_000], reps=10)
    (iqm,) = [r for r in after if r["budget"] == 150_000 and r["metric"] == "iqm_normalised"]
    assert iqm["scope"] == "EnvA-v0" and iqm["n_seeds"] == 1 and iqm["value"] == pytest.approx(1.0)


def test_report_compares_iqms_on_the_envs_every_arm_reached(tmp_path: Path):
    import shutil

    _synthetic_results(tmp_path)
    shutil.rmtree(tmp_path / "runs" / "EnvB-v0" / "gsac_d1")  # a partial sweep: gsac_d1 has EnvA only
    rows = report.make_report(tmp_path, budgets=[50_000], reps=200)
    iqm = {(r["scope"], r["arm"]): r for r in rows if r["metric"] == "iqm_normalised"}
    # both arms on the shared env, and SAC's wider set beside it
    assert set(iqm) == {("EnvA-v0", "sac"), ("EnvA-v0", "gsac_d1"), ("EnvA-v0+EnvB-v0", "sac")}
    assert iqm[("EnvA-v0", "sac")]["n_seeds"] == 4 and iqm[("EnvA-v0+EnvB-v0", "sac")]["n_seeds"] == 3
    (poi,) = [r for r in rows if r["metric"] == "prob_improvement_over_sac"]
    assert poi["scope"] == "EnvA-v0"


def test_report_of_chosen_arms_and_envs_into_another_folder(tmp_path: Path):
    _synthetic_results(tmp_path)
    full = report.make_report(tmp_path, budgets=[50_000], reps=200)
    out = tmp_path / "only_a"
    rows = report.make_report(tmp_path, budgets=[50_000], reps=200, envs=["EnvA-v0"], out_dir=out)
    assert {r["scope"] for r in rows} == {"EnvA-v0"}
    assert (out / "summary.md").is_file() and (out / "aggregate.png").is_file()
    # per-env rows do not depend on which other envs are reported
    key = lambda r: (r["scope"], r["metric"], r["arm"])  # noqa: E731
    per_env = {
        key(r): r["value"] for r in full if r["scope"] == "EnvA-v0" and r["metric"].startswith("mean_return")
    }
    assert per_env == {key(r): r["value"] for r in rows if r["metric"].startswith("mean_return")}
    rows = report.make_report(tmp_path, budgets=[50_000], reps=200, arms=["sac"], out_dir=out)
    assert {r["arm"] for r in rows} == {"sac"} and not any(r["metric"].startswith("prob") for r in rows)
    with pytest.raises(ValueError, match="baseline"):
        report.make_report(tmp_path, reps=10, arms=["gsac_d1"], out_dir=out)
    with pytest.raises(ValueError, match="gsac_d2"):
        report.make_report(tmp_path, reps=10, arms=["gsac_d2"], out_dir=out)


def test_report_takes_another_baseline(tmp_path: Path):
    _synthetic_results(tmp_path)
    rows = report.make_report(tmp_path, budgets=[50_000], reps=200, baseline="gsac_d1")
    poi = [r for r in rows if r["metric"].startswith("prob_improvement")]
    assert {(r["metric"], r["arm"]) for r in poi} == {("prob_improvement_over_gsac_d1", "sac")}
    # sac is below gsac_d1 by construction (shift 0.5 with noise 0.3): P(sac > gsac_d1) is small
    assert poi[0]["value"] < 0.2
    assert (tmp_path / "aggregate.png").stat().st_size > 0


def test_stratified_bootstrap_resamples_runs_within_tasks():
    # runs identical within each task: every resample gives the same statistic, the CI collapses
    constant = np.tile(np.array([[1.0, 5.0, 9.0]]), (4, 1))
    assert bootstrap.stratified_bootstrap_ci(np.mean, constant, reps=200) == (5.0, 5.0, 5.0)
    # one task of spread runs: the CI of the mean is the ordinary bootstrap's, inside [min, max]
    spread = np.arange(10.0)[:, None]
    value, low, high = bootstrap.stratified_bootstrap_ci(np.mean, spread, reps=2000)
    assert value == 4.5 and 2.0 < low < 4.5 < high < 7.0


def test_every_arm_has_its_own_figure_colour():
    from benchmarks._common import ARMS
    from sb3_delayed.compare.scores import arm_colors, arm_order

    colors = arm_colors(ARMS)
    assert set(colors) == set(ARMS) and len(set(colors.values())) == len(ARMS)
    assert arm_order(ARMS)[0] == "sac"  # the baseline first, then the other arms by name
    assert arm_colors(ARMS[:10])["sac"] == "C0"  # up to ten arms: matplotlib's cycle, the baseline blue


def test_episode_soft_level_values_by_hand():
    from benchmarks.episode_terms import soft_level_values
    from sb3_delayed.discount import DelayedDiscount

    # gammas 0.5: Phi_0(t) = 0.5^t, Phi_1(t) = (t + 1) 0.5^t
    discount = DelayedDiscount([0.5, 0.5])
    rewards, log_probs = np.array([1.0, 2.0, 4.0]), np.array([9.0, 1.0, -1.0])  # log pi_0 is not counted
    parts = soft_level_values(discount, rewards, log_probs, ent_coef=0.1, tail_values=None)
    np.testing.assert_allclose(parts["reward"], [1 + 1 + 1, 1 + 2 + 3])
    np.testing.assert_allclose(parts["entropy"], [-0.1 * (0.5 - 0.25), -0.1 * (1.0 - 0.75)])
    np.testing.assert_allclose(parts["total"], parts["reward"] + parts["entropy"])
    # cut by the time limit after 3 steps: level 0 gets 0.5^3 V_0, level 1 gets 3 * 0.5^3 V_0 + 0.5^3 V_1
    cut = soft_level_values(discount, rewards, log_probs, ent_coef=0.1, tail_values=np.array([8.0, 16.0]))
    np.testing.assert_allclose(cut["total"] - parts["total"], [0.125 * 8, 0.375 * 8 + 0.125 * 16])


def test_episode_terms_of_small_models(tmp_path: Path):
    from stable_baselines3 import SAC

    from benchmarks import episode_terms
    from sb3_delayed import GSAC

    small = {"policy_kwargs": {"net_arch": [8]}, "seed": 0}
    rows = []
    for arm, model in (("sac", SAC("MlpPolicy", "Pendulum-v1", **small)),
                       ("gsac_d1", GSAC("MlpPolicy", "Pendulum-v1", delay=1, **small))):  # fmt: skip
        term_rows, level_rows = episode_terms.episode_rows(model, "Pendulum-v1", episodes=1)
        assert [row["mode"] for row in term_rows] == ["stochastic", "deterministic"]
        assert [row["level"] for row in level_rows] == list(range(1 if arm == "sac" else 2))
        for row in term_rows:
            assert row["mean_length"] == 200 and row["terminated_share"] == 0.0  # Pendulum's time limit
            assert row["soft_reward_per_step"] == pytest.approx(
                row["reward_per_step"] + row["entropy_cost_per_step"]
            )
            assert row["reward_per_step"] < 0  # Pendulum pays only costs
            assert not any(
                key.startswith("reward_") and key.endswith("_per_step") and key != "reward_per_step"
                for key in row
            )  # fmt: skip  (Pendulum reports no reward terms)
        for row in level_rows:
            parts = row["mean_mc_reward_part"] + row["mean_mc_entropy_part"]
            assert np.isfinite(row["mean_q"]) and row["mean_mc"] != parts  # the time limit's tail is added
        rows += [{"env": "Pendulum-v1", "arm": arm, "seed": 0, **row} for row in term_rows]
    episode_terms.plot_terms(rows, tmp_path / "terms.png")
    assert (tmp_path / "terms.png").stat().st_size > 0


def test_level_bias_reads_each_arms_reference(tmp_path: Path):
    from benchmarks import episode_terms
    from benchmarks._common import write_commented_csv

    rows = [
        {"env": "Ant-v5", "arm": arm, "seed": 0, "checkpoint_steps": 50000, "level": level, "episodes": 5,
         "mean_q": q, "mean_mc": 10.0, "mean_mc_reward_part": 8.0, "mean_mc_entropy_part": 2.0}
        for arm, level, q in (("gsac_toward999_noent_n8_shared", 0, 4.0), ("sac", 0, 1.0),
                              ("gsac_toward999_noent_n8_shared", 1, -2.0), ("sac_g997", 0, 5.0))
    ]  # fmt: skip
    write_commented_csv(tmp_path / "a" / "episode_levels.csv", rows, episode_terms.LEVEL_COLUMNS, "made here")
    arms = ["sac_g997", "gsac_toward999_noent_n8_shared"]
    bias = episode_terms.level_bias([tmp_path / "a"], tmp_path / "out", "the command", ["Ant-v5"], arms)
    # the arm without the bonus in its targets against the reward part (8), SAC 0.997 against the soft value
    # (10); arms not asked for are left out, the others in the order asked
    assert [(row["arm"], row["level"], row["reference"]) for row in bias] == [
        ("sac_g997", 0, "mc_soft"),
        ("gsac_toward999_noent_n8_shared", 0, "mc_reward_part"),
        ("gsac_toward999_noent_n8_shared", 1, "mc_reward_part"),
    ]
    assert [row["q_over_reference"] for row in bias] == [0.5, 0.5, -0.25]
    lines = (tmp_path / "out" / "level_bias.csv").read_text().splitlines()
    assert lines[0] == "# the command" and len(lines) == 2 + 3
    assert (tmp_path / "out" / "level_bias.png").stat().st_size > 0


def test_her_replay_buffer_checkpoint_round_trip(tmp_path: Path):
    # HER keeps each env's episode start and per-step info dicts: a resumed buffer closes the cut episode
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.envs import BitFlippingEnv
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = DummyVecEnv([lambda: BitFlippingEnv(n_bits=4, continuous=True, max_steps=5)])

    def buffer():
        return HerReplayBuffer(100, env.observation_space, env.action_space, env=env, device="cpu")

    env.seed(0)
    original, obs = buffer(), env.reset()
    rng = np.random.default_rng(0)
    while original.pos < 13 or original._current_ep_start[0] == original.pos:  # the last one unfinished
        action = rng.uniform(-1, 1, (1, 4)).astype(np.float32)
        next_obs, reward, done, infos = env.step(action)
        stored = {k: v.copy() for k, v in next_obs.items()}
        if done[0]:
            stored = {k: v[None] for k, v in infos[0]["terminal_observation"].items()}
        original.add(obs, stored, action, reward, done, infos)
        obs = next_obs
    cut, n = int(original._current_ep_start[0]), original.pos
    _common.save_replay_buffer(original, tmp_path / "her.npz")
    restored = buffer()
    _common.load_replay_buffer(restored, tmp_path / "her.npz")
    assert restored.pos == n and restored._current_ep_start.tolist() == [n]
    np.testing.assert_array_equal(restored.ep_length[:cut, 0], original.ep_length[:cut, 0])  # finished ones
    assert (original.ep_length[:cut, 0] > 0).all()
    closed = restored.ep_length[cut:n, 0]  # the cut episode, closed at the resume
    np.testing.assert_array_equal(closed, [n - cut] * (n - cut))
    assert restored.dones[n - 1, 0] == 1 and restored.timeouts[n - 1, 0] == 1
    restored.sample(8)  # relabels goals within the stored episodes


def test_policy_entropy_statistics_of_a_small_model():
    from stable_baselines3 import SAC

    from benchmarks import policy_entropy
    from sb3_delayed import GSAC

    for model in (
        SAC("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, seed=0),
        GSAC("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, seed=0),
    ):
        entropy = policy_entropy.policy_statistics(model, "Pendulum-v1", steps=20)
        assert set(entropy) == {"mean_log_pi", "mean_log_std", "saturated_share"}
        assert np.isfinite(entropy["mean_log_pi"]) and 0.0 <= entropy["saturated_share"] <= 1.0
        assert abs(entropy["mean_log_std"]) < 1.0  # an untrained actor's log_std head starts near 0
    # gSDE (rl-zoo's MountainCar entry): log_std is the parameter matrix, untrained at log_std_init; one
    # exploration matrix per call, drawn from the seed, so two calls agree
    sde_kwargs = {"net_arch": [8], "log_std_init": -2.0}
    sde = GSAC("MlpPolicy", "Pendulum-v1", use_sde=True, policy_kwargs=sde_kwargs)
    first, second = (policy_entropy.policy_statistics(sde, "Pendulum-v1", steps=20) for _ in range(2))
    assert first == second and first["mean_log_std"] == pytest.approx(-2.0)
