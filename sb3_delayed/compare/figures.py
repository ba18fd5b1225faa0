"""
The comparison report's figures (matplotlib, Agg): per-env curves of the evaluation return and the success
rate, the aggregates at each budget, performance profiles and sample-efficiency curves. Every figure
names its arms with their seeds, its axes and what its normalised score means, so it reads on its own.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from sb3_delayed.compare.scores import (
    BEST_GIVEN,
    BEST_SEEN,
    DEFAULT_BASELINE,
    Histories,
    Normaliser,
    arm_colors,
    arm_order,
    arms_of,
    curve,
    format_steps,
    score_at,
    success_at,
)
from sb3_delayed.compare.storage import EvalHistory, atomic_save


def _seeds_text(counts: Iterable[int]) -> str:
    """``[3, 3] -> '3 seeds'``, ``[1] -> '1 seed'``, ``[2, 3] -> '2-3 seeds'``."""
    counts = [int(n) for n in counts]
    low, high = min(counts), max(counts)
    if low == high:
        return f"{high} seed{'s' * (high != 1)}"
    return f"{low}-{high} seeds"


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _steps_formatter() -> Any:
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda x, _: format_steps(int(round(x))))


def _save_figure(fig: Any, path: Path) -> None:
    atomic_save(path, lambda tmp: fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight"))


def _label(arm: str, labels: dict[str, str] | None) -> str:
    """The arm's name in the figures: its label where one is given (``--labels``), else its folder name."""
    return (labels or {}).get(arm, arm)


def _normalised_text(norm: dict[str, Normaliser] | None = None) -> str:
    sources = {n.best_source for n in (norm or {}).values()}
    best = {
        frozenset({BEST_GIVEN}): "best score given",
        frozenset({BEST_SEEN}): "best seen",
    }.get(frozenset(sources), "best score given or seen")
    return f"0 = random policy, 1 = {best} (normalisers.csv)"


def _plot_per_env(
    histories: Histories,
    envs: list[str],
    path: Path,
    reps: int,
    colors: dict[str, str] | None,
    baseline: str,
    measure: Callable[[EvalHistory, int], float | None],
    ylabel: str,
    title: str,
    labels: dict[str, str] | None = None,
) -> None:
    """One panel per env of ``envs``: each arm's mean ``measure`` against training steps with its CI."""
    plt = _pyplot()
    colors = colors or arm_colors(arms_of(histories), baseline)
    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 3.8), squeeze=False)
    for ax, env_id in zip(axes[0], envs, strict=True):
        for arm in arm_order(histories[env_id], baseline):
            c = curve(histories[env_id][arm], reps, measure)
            if not len(c["steps"]):
                continue
            to_steps = format_steps(int(c["steps"].max()))
            label = f"{_label(arm, labels)} ({_seeds_text(c['n'])}, to {to_steps} steps)"
            ax.plot(c["steps"], c["mean"], label=label, color=colors.get(arm))
            ax.fill_between(c["steps"], c["low"], c["high"], alpha=0.25, color=colors.get(arm))
        ax.set_title(env_id)
        ax.set_xlabel("training steps (environment steps)")
        ax.xaxis.set_major_formatter(_steps_formatter())
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    fig.subplots_adjust(wspace=0.3)  # each y-label clear of the previous panel's tick labels
    handles, texts = axes[0, 0].get_legend_handles_labels()
    if len(envs) > 1 and texts and all(ax.get_legend_handles_labels()[1] == texts for ax in axes[0]):
        # every panel has the same arms, seeds and steps: one legend below the row
        fig.legend(handles, texts, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, 0.0),
                   ncol=min(3, len(texts)), frameon=False)  # fmt: skip
    else:
        for ax in axes[0]:  # below each panel, where it covers no curve
            ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), frameon=False)
    fig.suptitle(title, fontsize=10)
    _save_figure(fig, path)
    plt.close(fig)


def plot_curves(
    histories: Histories,
    path: Path,
    reps: int,
    colors: dict[str, str] | None = None,
    baseline: str = DEFAULT_BASELINE,
    labels: dict[str, str] | None = None,
) -> None:
    """``curves.png``: per env, each arm's mean evaluation return against training steps with its CI."""
    _plot_per_env(
        histories, sorted(histories), path, reps, colors, baseline, score_at,
        "evaluation return (sum of rewards)",
        "Mean evaluation return (deterministic episodes), 95% bootstrap CI over seeds", labels,
    )  # fmt: skip


def plot_success(
    histories: Histories,
    path: Path,
    reps: int,
    colors: dict[str, str] | None = None,
    baseline: str = DEFAULT_BASELINE,
    labels: dict[str, str] | None = None,
) -> bool:
    """``success.png``: per env whose runs report success, each arm's mean success rate of the evaluation
    episodes against training steps with its CI; ``False`` (no figure) where no env reports success."""
    envs = [
        env_id
        for env_id in sorted(histories)
        if any(h.reports_success for runs in histories[env_id].values() for h in runs.values())
    ]
    if envs:
        _plot_per_env(
            histories, envs, path, reps, colors, baseline, success_at,
            "success rate of the evaluation episodes",
            "Mean success rate (deterministic episodes), 95% bootstrap CI over seeds", labels,
        )  # fmt: skip
    return bool(envs)


def plot_aggregate(
    rows: list[dict],
    path: Path,
    baseline: str = DEFAULT_BASELINE,
    colors: dict[str, str] | None = None,
    norm: dict[str, Normaliser] | None = None,
    labels: dict[str, str] | None = None,
) -> None:
    """``aggregate.png``: IQM, mean, optimality gap and probability of improvement at each budget."""
    plt = _pyplot()
    colors = colors or arm_colors({r["arm"] for r in rows}, baseline)
    panels = (
        ("iqm_normalised", "IQM of normalised score"),
        ("mean_normalised", "mean normalised score"),
        ("optimality_gap_normalised", "optimality gap (1 - mean of min(score, 1))"),
        (f"prob_improvement_over_{baseline}", f"P(arm > {_label(baseline, labels)})"),
    )
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.6))
    budgets = sorted({r["budget"] for r in rows})
    for ax, (metric, ylabel) in zip(axes.ravel(), panels, strict=True):
        selected = [r for r in rows if r["metric"] == metric]
        # per arm and budget, the value on the envs every arm reached (the fewest envs): comparable points
        narrowest: dict[tuple, dict] = {}
        for r in selected:
            key = (r["arm"], r["budget"])
            if key not in narrowest or r["n_envs"] < narrowest[key]["n_envs"]:
                narrowest[key] = r
        selected = list(narrowest.values())
        arms = arm_order({r["arm"] for r in selected}, baseline)
        width = 0.8 / max(len(arms), 1)
        for k, arm in enumerate(arms):
            points = [r for r in selected if r["arm"] == arm]
            label = f"{_label(arm, labels)} ({_seeds_text(r['n_seeds'] for r in points)} per env)"
            for index, r in enumerate(sorted(points, key=lambda r: r["budget"])):
                x = budgets.index(r["budget"]) + (k - (len(arms) - 1) / 2) * width
                err = [[r["value"] - r["ci_low"]], [r["ci_high"] - r["value"]]]
                ax.errorbar(
                    x, r["value"], yerr=err, fmt="o", capsize=4, color=colors.get(arm),
                    label=label if index == 0 else None,
                )  # fmt: skip
                ax.annotate(
                    f"{r['n_seeds']}s/{r['n_envs']}e",
                    (x, r["ci_high"]),
                    fontsize=7,
                    ha="center",
                    xytext=(0, 3),
                    textcoords="offset points",
                )
        ax.margins(y=0.12)  # headroom for the labels above the highest interval
        ax.set_xticks(range(len(budgets)), [format_steps(b) for b in budgets])
        ax.set_xlabel("budget (training steps); labels: seeds per env / envs")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[1, 1].axhline(0.5, color="gray", linestyle="--", linewidth=1)
    axes[1, 1].set_ylim(-0.05, 1.1)
    fig.suptitle(
        "Aggregates on the envs every arm reached, 95% stratified-bootstrap CI\n"
        f"normalised score: {_normalised_text(norm)}",
        fontsize=10,
    )
    # one legend for the four panels, below them (inside a panel it would cover the points' labels)
    handles, legend_labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.tight_layout(rect=(0, 0.06, 1, 1))
        ncol = min(len(legend_labels), 3)
        fig.legend(handles, legend_labels, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    _save_figure(fig, path)
    plt.close(fig)


def _line_with_band(ax: Any, x: list, points: list[dict], color: str | None, label: str) -> None:
    """One arm's ``value`` rows against ``x`` as a line, and their ``[ci_low, ci_high]`` as a band."""
    ax.plot(x, [r["value"] for r in points], color=color, label=label)
    ax.fill_between(x, [r["ci_low"] for r in points], [r["ci_high"] for r in points], color=color, alpha=0.2)


def plot_profiles(
    rows: list[dict],
    path: Path,
    colors: dict[str, str] | None = None,
    baseline: str = DEFAULT_BASELINE,
    norm: dict[str, Normaliser] | None = None,
    labels: dict[str, str] | None = None,
) -> None:
    """``profiles.png``: each arm's fraction of runs above a normalised score ``tau``, with its CI."""
    plt = _pyplot()
    colors = colors or arm_colors({r["arm"] for r in rows}, baseline)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for arm in arm_order({r["arm"] for r in rows}, baseline):
        points = [r for r in rows if r["arm"] == arm]
        tau = [r["tau"] for r in points]
        label = f"{_label(arm, labels)} ({_seeds_text([points[0]['n_seeds']])} x {points[0]['n_envs']} envs)"
        _line_with_band(ax, tau, points, colors.get(arm), label)
    ax.set_xlabel(r"normalised score $\tau$" + f" ({_normalised_text(norm)})")
    ax.set_ylabel(r"fraction of runs with score $> \tau$")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    budget, scope = rows[0]["budget"], rows[0]["scope"]
    ax.set_title(
        f"Performance profiles at {format_steps(budget)} training steps on {scope.replace('+', ', ')}\n"
        "95% stratified-bootstrap CI",
        fontsize=10,
    )
    _save_figure(fig, path)
    plt.close(fig)


def plot_sample_efficiency(
    rows: list[dict],
    path: Path,
    colors: dict[str, str] | None = None,
    baseline: str = DEFAULT_BASELINE,
    norm: dict[str, Normaliser] | None = None,
    normalised_at: int | None = None,
    labels: dict[str, str] | None = None,
) -> None:
    """``sample_efficiency.png``: each arm's IQM of normalised scores against training steps, with its CI.

    :param normalised_at: the budget whose normalisation every step uses (shown in the title)
    """
    plt = _pyplot()
    colors = colors or arm_colors({r["arm"] for r in rows}, baseline)
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for arm in arm_order({r["arm"] for r in rows}, baseline):
        points = sorted((r for r in rows if r["arm"] == arm), key=lambda r: r["steps"])
        steps = [r["steps"] for r in points]
        label = f"{_label(arm, labels)} ({_seeds_text(r['n_seeds'] for r in points)} per env)"
        _line_with_band(ax, steps, points, colors.get(arm), label)
    ax.set_xlabel("training steps (environment steps)")
    ax.xaxis.set_major_formatter(_steps_formatter())
    ax.set_ylabel("IQM of normalised score")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    scope = rows[0]["scope"].replace("+", ", ")
    at = f" (bounds at {format_steps(normalised_at)} steps)" if normalised_at is not None else ""
    ax.set_title(
        f"Sample efficiency on {scope}, 95% stratified-bootstrap CI\n"
        f"normalised score{at}: {_normalised_text(norm)}",
        fontsize=9,
    )
    _save_figure(fig, path)
    plt.close(fig)
