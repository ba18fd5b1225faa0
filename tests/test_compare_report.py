"""The comparison report (sb3_delayed.compare.report) on small synthetic results folders.

The returns are integers, so the evaluation histories' CSVs hold them exactly and every statistic is
recomputed here from the generating values with numpy alone.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from sb3_delayed.compare import bootstrap, figures, report
from sb3_delayed.compare.scores import arm_colors, arm_order, time_limit
from sb3_delayed.compare.storage import EvalHistory

pytest.importorskip("rliable")

ENVS = ("EnvA-v0", "EnvB-v0")
ARMS = ("ref", "alt", "zeta")  # no arm of the MuJoCo benchmark: the report is generic over names
SEEDS = {"EnvA-v0": 4, "EnvB-v0": 3}
STEPS = [10_000 * k for k in range(1, 6)]
RANDOM_A = -100.0  # EnvA's random-policy score (random_scores.csv); EnvB has none


def _write_results(folder: Path) -> dict:
    """Histories with known integer returns, 3 episodes per evaluation; returns ``truth[(env, arm, seed, t)]``
    = the mean return of that evaluation."""
    rng = np.random.default_rng(0)
    truth = {}
    for env_id, scale in zip(ENVS, (10, 1), strict=True):
        for shift, arm in enumerate(ARMS):
            for seed in range(SEEDS[env_id]):
                returns = [
                    [int(scale * (t // 1000 + 4 * shift) + rng.integers(-30, 31)) for _ in range(3)]
                    for t in STEPS
                ]
                history = EvalHistory(
                    list(STEPS), returns, [[1000] * 3] * len(STEPS), [t / 100 for t in STEPS]
                )
                history.save_csv(folder / "runs" / env_id / arm / f"seed_{seed}" / "evaluations.csv")
                for t, r in zip(STEPS, returns, strict=True):
                    truth[(env_id, arm, seed, t)] = float(np.mean(r))
    (folder / "random_scores.csv").write_text(f"env_id,random_return,episodes\nEnvA-v0,{RANDOM_A:g},10\n")
    return truth


def _bounds(truth: dict, env_id: str, budget: int, best: float | None = None) -> tuple[float, float]:
    means = [v for (e, _, _, t), v in truth.items() if e == env_id and t <= budget]
    return (RANDOM_A if env_id == "EnvA-v0" else min(means)), (max(means) if best is None else best)


def _scores(truth: dict, arm: str, step: int, norm_budget: int, best: dict | None = None) -> np.ndarray:
    """Normalised ``(3, 2)`` scores: the first 3 seeds (EnvB's number) of each env, as rliable wants."""
    best = best or {}
    columns = []
    for env_id in ENVS:
        low, high = _bounds(truth, env_id, norm_budget, best.get(env_id))
        columns.append([(truth[(env_id, arm, s, step)] - low) / (high - low) for s in range(3)])
    return np.array(columns).T


def _iqm(scores: np.ndarray) -> float:
    x = np.sort(scores.ravel())
    cut = int(0.25 * len(x))
    return float(x[cut : len(x) - cut].mean())


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def _summary_row(rows: list[dict], budget: int, scope: str, metric: str, arm: str) -> dict:
    (match,) = [
        r for r in rows if (r["budget"], r["scope"], r["metric"], r["arm"]) == (budget, scope, metric, arm)
    ]
    return match


@pytest.fixture()
def results(tmp_path: Path) -> tuple[Path, dict]:
    folder = tmp_path / "results"
    return folder, _write_results(folder)


def test_mean_and_optimality_gap_beside_the_iqm(results, tmp_path: Path):
    folder, truth = results
    out = tmp_path / "out"
    rows = report.make_report(folder, budgets=[30_000, 50_000], reps=300, baseline="ref", out_dir=out)
    scope = "+".join(ENVS)
    for budget in (30_000, 50_000):
        for arm in ARMS:
            scores = _scores(truth, arm, budget, budget)
            expected = {
                "iqm_normalised": _iqm(scores),
                "mean_normalised": scores.mean(),
                "optimality_gap_normalised": 1.0 - np.minimum(scores, 1.0).mean(),
            }
            for metric, value in expected.items():
                row = _summary_row(rows, budget, scope, metric, arm)
                assert row["n_seeds"] == 3 and row["n_envs"] == 2
                assert row["value"] == pytest.approx(value, rel=1e-12, abs=1e-12)
                assert row["ci_low"] <= row["value"] <= row["ci_high"]
    # each arm's wider set (EnvA's 4 seeds) stays out of the shared scope: 3 seeds there
    written = {(int(r["budget"]), r["scope"], r["metric"], r["arm"]) for r in _rows(out / "summary.csv")}
    assert (50_000, scope, "optimality_gap_normalised", "zeta") in written
    assert (50_000, scope, "prob_improvement_over_ref", "alt") in written


def test_a_given_best_score_normalises_its_env(results, tmp_path: Path):
    folder, truth = results
    out = tmp_path / "out"
    best = {"EnvA-v0": 300.0, "Unreported-v0": 1.0}  # below the best seen in EnvA: scores above 1 there
    rows = report.make_report(
        folder, budgets=[50_000], reps=200, baseline="ref", out_dir=out, best_scores=best
    )
    written = {r["env_id"]: r for r in _rows(out / "normalisers.csv")}
    assert set(written) == set(ENVS)
    assert float(written["EnvA-v0"]["r_best"]) == 300.0 and written["EnvA-v0"]["best_source"] == "given"
    assert float(written["EnvA-v0"]["r_random"]) == RANDOM_A
    assert written["EnvA-v0"]["random_source"] == "random_policy"
    assert (
        written["EnvB-v0"]["best_source"] == "best_seen"
        and written["EnvB-v0"]["random_source"] == "lowest_seen"
    )
    assert float(written["EnvB-v0"]["r_best"]) == pytest.approx(_bounds(truth, "EnvB-v0", 50_000)[1])

    scores = _scores(truth, "zeta", 50_000, 50_000, best)
    assert scores.max() > 1.0  # the clipping of the optimality gap matters here
    for metric, value in (
        ("mean_normalised", scores.mean()),
        ("optimality_gap_normalised", 1.0 - np.minimum(scores, 1.0).mean()),
    ):
        assert _summary_row(rows, 50_000, "+".join(ENVS), metric, "zeta")["value"] == pytest.approx(value)
    # the probability of improvement compares runs within an env: the normalisation does not change it
    plain = report.make_report(folder, budgets=[50_000], reps=200, baseline="ref", out_dir=tmp_path / "plain")
    poi = [r for r in rows if r["metric"].startswith("prob_improvement")]
    assert poi == [r for r in plain if r["metric"].startswith("prob_improvement")]

    with pytest.raises(ValueError, match="EnvA-v0.*not above its random score"):
        report.make_report(folder, budgets=[50_000], reps=10, baseline="ref", best_scores={"EnvA-v0": -200.0})


def test_performance_profile_against_numpy():
    scores = np.array([[0.1, 0.9], [0.5, 0.2], [0.7, 1.0]])
    taus = np.array([-1.0, 0.0, 0.15, 0.5, 0.95, 1.0])
    profile, low, high = bootstrap.performance_profile(scores, taus, reps=500)
    np.testing.assert_allclose(profile, [(scores > tau).mean() for tau in taus])
    np.testing.assert_allclose(profile, [1, 1, 5 / 6, 3 / 6, 1 / 6, 0])
    assert np.all(low <= profile + 1e-12) and np.all(profile <= high + 1e-12)
    assert low[0] == high[0] == 1.0 and low[-1] == high[-1] == 0.0
    # runs identical within each task: every resample is the same, the interval collapses
    same = np.tile([[0.2, 0.8]], (5, 1))
    profile, low, high = bootstrap.performance_profile(same, taus, reps=200)
    np.testing.assert_array_equal(low, profile)
    np.testing.assert_array_equal(high, profile)


def test_profiles_and_sample_efficiency_of_a_report(results, tmp_path: Path):
    folder, truth = results
    out = tmp_path / "out"
    report.make_report(folder, budgets=[30_000, 50_000], reps=300, baseline="ref", out_dir=out)

    profiles = _rows(out / "profiles.csv")
    assert {r["arm"] for r in profiles} == set(ARMS) and {r["budget"] for r in profiles} == {"50000"}
    matrices = {arm: _scores(truth, arm, 50_000, 50_000) for arm in ARMS}
    every = np.concatenate([m.ravel() for m in matrices.values()])
    taus = np.linspace(min(0.0, every.min()), max(1.0, every.max()), 101)  # the default thresholds
    for arm, scores in matrices.items():
        points = [r for r in profiles if r["arm"] == arm]
        np.testing.assert_allclose([float(r["tau"]) for r in points], taus, rtol=1e-5, atol=1e-7)
        for tau, r in zip(taus, points, strict=True):
            assert float(r["value"]) == pytest.approx(np.mean(scores > tau), rel=1e-5)
            assert (
                float(r["ci_low"]) <= float(r["value"]) + 1e-9
                and float(r["value"]) <= float(r["ci_high"]) + 1e-9
            )
        assert float(points[0]["value"]) == 1.0 and float(points[-1]["value"]) == 0.0

    efficiency = _rows(out / "sample_efficiency.csv")
    for arm in ARMS:
        points = [r for r in efficiency if r["arm"] == arm]
        assert [int(r["steps"]) for r in points] == STEPS  # stops at the last budget
        for r in points:
            # every step normalised with the last budget's bounds
            expected = _iqm(_scores(truth, arm, int(r["steps"]), 50_000))
            assert float(r["value"]) == pytest.approx(expected, rel=1e-5, abs=1e-6)
            assert int(r["n_seeds"]) == 3 and int(r["n_envs"]) == 2
            assert (
                float(r["ci_low"]) <= float(r["value"]) + 1e-6
                and float(r["value"]) <= float(r["ci_high"]) + 1e-6
            )


def test_iqm_ci_matches_rliable_and_the_loop_bootstrap():
    from rliable import metrics

    rng = np.random.default_rng(3)
    scores = rng.normal(size=(6, 3))
    value, low, high = bootstrap.iqm_ci(scores, reps=2000)
    assert value == pytest.approx(metrics.aggregate_iqm(scores))
    _, loop_low, loop_high = bootstrap.stratified_bootstrap_ci(metrics.aggregate_iqm, scores, reps=2000)
    # two bootstraps of the same statistic (different draws): intervals close, not equal
    assert low == pytest.approx(loop_low, abs=0.15) and high == pytest.approx(loop_high, abs=0.15)


def test_every_figure_is_readable_on_its_own(results, tmp_path: Path, monkeypatch):
    folder, _ = results
    saved = {}
    original = figures._save_figure

    def keep(fig, path):
        saved[Path(path).name] = fig
        original(fig, path)

    monkeypatch.setattr(figures, "_save_figure", keep)
    out = tmp_path / "out"
    report.make_report(folder, budgets=[30_000, 50_000], reps=100, baseline="ref", out_dir=out)
    names = {"curves.png", "aggregate.png", "profiles.png", "sample_efficiency.png"}
    assert set(saved) == names
    for name in names:
        assert (out / name).stat().st_size > 0
        fig = saved[name]
        title = fig._suptitle.get_text() if fig._suptitle is not None else ""
        for ax in fig.axes:
            assert ax.get_xlabel() and ax.get_ylabel(), name
            assert title or ax.get_title(), name
            # a panel's own legend, or the one legend of the figure (the aggregates' four panels share one)
            own = ax.get_legend()
            legend = [text.get_text() for text in (own or fig.legends[0]).get_texts()]
            assert legend and all("seed" in text for text in legend), (name, legend)
            # every arm named (the baseline has no probability of improvement over itself)
            per_panel = own is not None and ax.get_ylabel().startswith("P(")
            expected = set(ARMS) - ({"ref"} if per_panel else set())
            assert {text.split(" ")[0] for text in legend} == expected, (name, legend)
    assert any("steps" in ax.get_xlabel() for ax in saved["sample_efficiency.png"].axes)
    assert "(3 seeds x 2 envs)" in " ".join(
        t.get_text() for t in saved["profiles.png"].axes[0].get_legend().get_texts()
    )


def test_summary_markdown_starts_with_the_command(results, tmp_path: Path):
    folder, _ = results
    command = "sb3-delayed report results --baseline ref"
    report.make_report(folder, budgets=[50_000], reps=50, baseline="ref", out_dir=tmp_path, command=command)
    lines = (tmp_path / "summary.md").read_text().splitlines()
    assert lines[:3] == ["```", command, "```"]
    assert any(line.startswith("| steps | scope | metric | ref | alt | zeta |") for line in lines)
    report.make_report(folder, budgets=[50_000], reps=50, baseline="ref", out_dir=tmp_path)
    assert (tmp_path / "summary.md").read_text().startswith("Cells:")


def test_any_arm_can_be_the_baseline(results, tmp_path: Path):
    folder, _ = results
    rows = report.make_report(folder, budgets=[50_000], reps=100, baseline="zeta", out_dir=tmp_path)
    poi = {r["arm"] for r in rows if r["metric"] == "prob_improvement_over_zeta"}
    assert poi == {"ref", "alt"}
    # the baseline's column first in the table, then the others by name
    assert "| steps | scope | metric | zeta | alt | ref |" in (tmp_path / "summary.md").read_text()
    with pytest.raises(ValueError, match=r"'sac'.*arms found: \['alt', 'ref', 'zeta'\]"):
        report.make_report(folder, reps=10, out_dir=tmp_path)  # the default baseline has no runs here
    with pytest.raises(ValueError, match=r"baseline 'ref'.*arms found: \['alt'\]"):
        report.make_report(folder, reps=10, baseline="ref", arms=["alt"], out_dir=tmp_path)


def test_arm_colours_follow_a_stable_order():
    assert arm_order(["b", "sac", "a"]) == ["sac", "a", "b"]
    assert arm_colors(["b", "a", "base"], baseline="base") == {"base": "C0", "a": "C1", "b": "C2"}
    many = arm_colors([f"arm{k:02d}" for k in range(14)], baseline="arm07")
    assert len(set(many.values())) == 14
    assert arm_colors(reversed(list(many)), baseline="arm07") == many


def test_the_report_command_writes_its_command_into_the_summary(results, tmp_path: Path):
    from sb3_delayed import cli

    folder, _ = results
    out = tmp_path / "out"
    argv = ["report", str(folder), "--budgets", "50000", "--reps", "50", "--baseline", "alt"]
    argv += ["--out", str(out)]
    assert cli.main(argv) in (0, None)
    assert (out / "summary.md").read_text().splitlines()[1] == "sb3-delayed " + " ".join(argv)
    assert "prob_improvement_over_alt" in (out / "summary.csv").read_text()


def test_success_rate_where_the_env_reports_it(tmp_path: Path):
    steps = [100, 200]
    successes = {0: [[0, 0], [1, 0]], 1: [[0, 1], [1, 1]]}  # seed -> per evaluation, per episode
    for seed, rows in successes.items():
        history = EvalHistory(steps, [[1.0, 2.0]] * 2, [[10, 10]] * 2, [1.0, 2.0], rows)
        history.save_csv(tmp_path / "runs" / "Reach-v0" / "ref" / f"seed_{seed}" / "evaluations.csv")
        EvalHistory(steps, [[1.0, 2.0]] * 2, [[10, 10]] * 2, [1.0, 2.0]).save_csv(
            tmp_path / "runs" / "Plain-v0" / "ref" / f"seed_{seed}" / "evaluations.csv"
        )
    # the history keeps every episode's success through its CSV and its checkpoint dict
    path = tmp_path / "runs" / "Reach-v0" / "ref" / "seed_1" / "evaluations.csv"
    header, first = path.read_text().splitlines()[:2]
    assert header.endswith(",success_rate,successes") and first.endswith(",0.5,0 1")
    loaded = EvalHistory.load_csv(path)
    assert loaded.successes == [[0.0, 1.0], [1.0, 1.0]] and loaded.success_rate(1) == 1.0
    assert EvalHistory.from_dict(loaded.to_dict()) == loaded
    plain_path = tmp_path / "runs" / "Plain-v0" / "ref" / "seed_0" / "evaluations.csv"
    plain = EvalHistory.load_csv(plain_path)
    assert plain.successes == [] and plain.success_rate(0) is None and "success" not in plain_path.read_text()
    legacy = {key: value for key, value in loaded.to_dict().items() if key != "successes"}
    assert EvalHistory.from_dict(legacy).successes == []  # checkpoints written before successes existed

    rows = report.make_report(tmp_path, budgets=[200], reps=200, baseline="ref")
    rates = {(r["scope"], r["budget"]): r for r in rows if r["metric"] == "success_rate"}
    assert set(rates) == {("Reach-v0", 200)}  # only the env that reports success, not aggregated
    assert rates[("Reach-v0", 200)]["value"] == pytest.approx(np.mean([0.5, 1.0]))
    assert rates[("Reach-v0", 200)]["n_seeds"] == 2
    assert (tmp_path / "success.png").stat().st_size > 0
    assert "| 200 | Reach-v0 | success_rate | 0.75 [" in (tmp_path / "summary.md").read_text()


def test_episode_lengths_and_the_share_ended_before_the_time_limit(tmp_path: Path):
    # MountainCarContinuous-v0 is registered with a 999-step limit; Plain-v0 is not registered
    limit = time_limit("MountainCarContinuous-v0")
    assert limit == 999 and time_limit("Plain-v0") is None
    lengths = {0: [999, 999, 999, 999], 1: [120, 999, 200, 999], 2: [100, 140, 999, 999]}  # at 200 steps
    for seed, last in lengths.items():
        for env_id in ("MountainCarContinuous-v0", "Plain-v0"):
            history = EvalHistory([100, 200], [[0.0] * 4] * 2, [[999] * 4, last], [1.0, 2.0])
            history.save_csv(tmp_path / "runs" / env_id / "ref" / f"seed_{seed}" / "evaluations.csv")
    rows = report.make_report(tmp_path, budgets=[200], reps=200, baseline="ref")
    values = {(r["scope"], r["metric"]): r for r in rows if r["budget"] == 200}
    car = "MountainCarContinuous-v0"
    mean_lengths = [np.mean(v) for v in lengths.values()]
    assert values[(car, "mean_length")]["value"] == pytest.approx(np.mean(mean_lengths))
    assert values[(car, "ended_share")]["value"] == pytest.approx(np.mean([0, 0.5, 0.5]))
    # the arrival step: over the seeds where an episode ended (seed 0's none did)
    assert values[(car, "ended_length")]["value"] == pytest.approx(np.mean([160, 120]))
    assert values[(car, "ended_length")]["n_seeds"] == 2
    assert ("Plain-v0", "mean_length") in values and ("Plain-v0", "ended_share") not in values


def test_curves_share_one_legend_only_where_every_panel_names_the_same_runs(tmp_path: Path, monkeypatch):
    saved = {}
    monkeypatch.setattr(figures, "_save_figure", lambda fig, path: saved.__setitem__(Path(path).name, fig))

    def history(steps):
        return EvalHistory(steps, [[1.0, 2.0]] * len(steps), [[10, 10]] * len(steps), [1.0] * len(steps))

    same = {env: {arm: {0: history([100, 200])} for arm in ("a", "b")} for env in ("E1", "E2")}
    figures.plot_curves(same, tmp_path / "same.png", reps=10, baseline="a")
    fig = saved["same.png"]
    assert len(fig.legends) == 1 and all(ax.get_legend() is None for ax in fig.axes)
    assert [t.get_text().split(" ")[0] for t in fig.legends[0].get_texts()] == ["a", "b"]
    # one env's runs reach further: each panel keeps its own legend, which says so
    differ = {**same, "E2": {arm: {0: history([100, 200, 300])} for arm in ("a", "b")}}
    figures.plot_curves(differ, tmp_path / "differ.png", reps=10, baseline="a")
    fig = saved["differ.png"]
    assert not fig.legends and all(ax.get_legend() is not None for ax in fig.axes)
    assert "to 300 steps" in fig.axes[1].get_legend().get_texts()[0].get_text()
