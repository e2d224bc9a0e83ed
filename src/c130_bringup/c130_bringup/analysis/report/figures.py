"""The report's figures, each drawn from numbers already computed (``analysis.sweeps``,
``paper``, ``diagnosis``) into a PNG file.

Every figure is a ``matplotlib.figure.Figure`` of its own, saved with ``savefig``: no
pyplot, no global backend, so importing this changes nothing for a program that draws
figures of its own. Only the report's section modules import it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

from c130_bringup.analysis.diagnosis import Confusion
from c130_bringup.analysis.in_time import ComputePoint
from c130_bringup.analysis.labels import controller_label
from c130_bringup.analysis.limits import METRICS
from c130_bringup.analysis.paper import Policy
from c130_bringup.analysis.results import Evaluated, TrialRecord
from c130_bringup.analysis.summary import bounded
from c130_bringup.analysis.sweeps import Sweep
from c130_bringup.analysis.trade_off import Curve
from c130_fuel_sim import model

#: By arm, as the report labels it.
COLOURS = {controller_label(kind): shade for kind, shade in (
    ("none", "0.55"), ("all_open", "tab:green"), ("random", "tab:brown"), ("mpc", "tab:red"),
    ("offline_rl", "tab:purple"), ("online_rl", "tab:blue"), ("neural_rl", "tab:orange"),
    ("mpc + estimator", "darkred"))}
#: Colours for arms not above (plugins, users' nodes, other settings), handed out by label.
OTHER_COLOURS = ("tab:orange", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")
#: How the figures name the metrics the limit bounds.
METRIC_NAMES = {"max_imbalance": "maximum imbalance", "total_imbalance": "total imbalance"}
DPI = 110


def colour(label: str) -> str:
    """An arm's colour, by its label."""
    return COLOURS.get(label) or OTHER_COLOURS[sum(map(ord, label)) % len(OTHER_COLOURS)]


def _save(fig: Figure, path: Path) -> Figure:
    """``fig`` laid out and saved into ``path``; returned, for a look at what it holds."""
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    return fig


def sweep_figure(path: Path, sweep: Sweep, axis: str, title: str) -> Figure:
    """Both imbalances' means with their 95% bands against the swept value, and the
    limit as a dashed line where the sweep has one."""
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2)
    for ax, metric in zip(axes, METRICS):
        if sweep.floor:
            xs = sorted(sweep.floor)
            ax.plot(xs, [sweep.floor[x][metric] for x in xs], "k--", lw=1.4, zorder=5,
                    label="best achievable (noiseless model)")
        for label, points in sweep.points.items():
            xs = sorted(points)
            bands = [bounded(r[f"{metric}_mean"], r[f"{metric}_ci_low"],
                             r[f"{metric}_ci_high"]) for r in (points[x][1] for x in xs)]
            ax.plot(xs, [mean for mean, _, _, _ in bands], "o-", color=colour(label),
                    label=label)
            ax.fill_between(xs, [low for _, low, _, _ in bands],
                            [high for _, _, high, _ in bands], color=colour(label), alpha=0.15)
        ax.set_xlabel(axis)
        ax.set_ylabel(f"mean {METRIC_NAMES[metric]}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    return _save(fig, path)


def trials_figure(path: Path, chosen: dict[str, TrialRecord]) -> Figure:
    """One trial per controller (by label, in order): its imbalance, and under it the
    valves it chose (or, for a node of the user's, the plant applied)."""
    fig = Figure(figsize=(3.2 * len(chosen), 5))
    axes = fig.subplots(2, len(chosen), gridspec_kw={"height_ratios": [3, 1.4]},
                        squeeze=False)
    for column, (label, trial) in enumerate(chosen.items()):
        top, bottom = axes[0][column], axes[1][column]
        top.plot(trial.imbalance, color=colour(label))
        top.set_title(f"{label}\n{trial.fault}, trial {trial.trial}", fontsize=9)
        top.set_xlabel("step")
        top.set_ylabel("imbalance D" if column == 0 else "")
        top.grid(alpha=0.3)
        valves = model.ACTIONS[trial.actions].T if len(trial.actions) else np.zeros((6, 1))
        bottom.imshow(valves, aspect="auto", cmap="Greys", vmin=0, vmax=1,
                      interpolation="nearest")
        bottom.set_yticks(range(6), model.VALVES, fontsize=7)
        bottom.set_xlabel("step (black: valve open)")
    return _save(fig, path)


def policy_figure(path: Path, policies: dict[str, Policy]) -> Figure:
    """Per arm (by label, in order), the share of its decisions of each valve
    configuration."""
    fig = Figure(figsize=(10, 1.6 * len(policies)))
    axes = fig.subplots(len(policies), 1, sharex=True, squeeze=False)
    for ax, (label, policy) in zip(axes[:, 0], policies.items()):
        ax.bar(range(len(policy.shares)), policy.shares, color=colour(label))
        ax.set_ylabel(label, fontsize=8, rotation=0, ha="right")
        ax.set_ylim(0, 1)
    axes[-1, 0].set_xlabel("valve configuration (action number; V1 is the high bit)")
    fig.suptitle("How often each valve configuration was chosen (all counted trials)")
    return _save(fig, path)


def confusion_figure(path: Path, confusion: Confusion) -> Figure:
    """True kinds against the last diagnosis's kinds, one panel per diagnoser and noise
    level."""
    panels = list(confusion.counts)
    truths, told = confusion.truths, confusion.told
    fig = Figure(figsize=(1.2 + 0.9 * len(told) * len(panels), 1.0 + 0.45 * len(truths)))
    axes = fig.subplots(1, len(panels), squeeze=False)
    for ax, (diagnoser, sigma) in zip(axes[0], panels):
        counts = confusion.counts[(diagnoser, sigma)]
        ax.imshow(confusion.shares[(diagnoser, sigma)], cmap="Blues", vmin=0, vmax=1,
                  aspect="auto")
        for i in range(len(truths)):
            for j in range(len(told)):
                if counts[i, j]:
                    ax.text(j, i, f"{int(counts[i, j])}", ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(told)), told, rotation=60, ha="right", fontsize=7)
        ax.set_yticks(range(len(truths)), truths if ax is axes[0][0] else [""] * len(truths),
                      fontsize=7)
        ax.set_title(f"{diagnoser}\nsigma = {sigma:g}", fontsize=9)
        ax.set_xlabel("last diagnosis", fontsize=8)
    axes[0][0].set_ylabel("true fault", fontsize=8)
    fig.suptitle("Confusion: each diagnoser's last word against the truth (trials)",
                 fontsize=9)
    return _save(fig, path)


def trade_off_figure(path: Path, curves: dict[float, Curve]) -> Figure:
    """Median detection delay and false-alarm share against the threshold, per noise; the
    thresholds replayed are the axis's ticks (a log axis's own labels overlap here)."""
    fig = Figure(figsize=(9, 3.4))
    axes = fig.subplots(1, 2)
    thresholds: tuple[float, ...] = ()
    for sigma, curve in curves.items():
        thresholds, delays, alarms = zip(*curve)
        axes[0].plot(thresholds, delays, "o-", label=f"sigma = {sigma:g}")
        axes[1].plot(thresholds, alarms, "o-", label=f"sigma = {sigma:g}")
    for ax, label in zip(axes, ("median detection delay (steps)", "trials with a false alarm")):
        ax.set_xscale("log")
        ax.set_xticks(thresholds, [f"{t:g}" for t in thresholds])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("threshold (nats)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Our diagnoser's one threshold: detection delay against false alarms",
                 fontsize=9)
    return _save(fig, path)


def conditions_figure(path: Path, pairs: list[Evaluated],
                      limits: dict[str, dict[str, float]]) -> Figure:
    """Each condition's mean of both imbalances as a bar with its 95% interval (cut at 0),
    and the limit for the same trials (``limits``, by condition) as a black tick."""
    fig = Figure(figsize=(11, 1.2 + 0.28 * len(pairs)))
    axes = fig.subplots(1, 2, sharey=True)
    ys = np.arange(len(pairs))[::-1]
    for ax, metric in zip(axes, METRICS):
        found = [bounded(row[f"{metric}_mean"], row[f"{metric}_ci_low"],
                         row[f"{metric}_ci_high"]) for _, row in pairs]
        means = np.array([mean for mean, _, _, _ in found])
        errors = np.nan_to_num(np.array([[mean - low, high - mean]
                                         for mean, low, high, _ in found]).T)  # 1 trial: none
        ax.barh(ys, means, xerr=errors, color=[colour(c.arm_label) for c, _ in pairs],
                alpha=0.8, error_kw={"lw": 1, "capsize": 2})
        ax.plot([limits[c.name][metric] for c, _ in pairs], ys, "k|", ms=12, mew=2,
                label="best achievable (noiseless model)")
        ax.set_xlabel(f"mean {METRIC_NAMES[metric]}")
        ax.grid(alpha=0.3, axis="x")
    axes[0].set_yticks(ys, [f"{c.full_label}, sigma {c.noise:g}"
                            + (" (process)" if c.noise_mode == "process" else "")
                            for c, _ in pairs], fontsize=7)
    axes[1].legend(fontsize=7, loc="lower right")
    fig.suptitle("Each condition: mean imbalance with its 95% interval, and the limit")
    return _save(fig, path)


def _finite_axis(values: list[float]) -> tuple[dict[float, float], dict[float, str]]:
    """Where each value goes on an axis, an infinite one (no budget) one doubling past the
    largest finite value; and the tick labels."""
    finite = [v for v in values if np.isfinite(v)]
    beyond = 2 * max(finite) if finite else 1.0
    where = {v: (v if np.isfinite(v) else beyond) for v in values}
    return where, {where[v]: (f"{v:g}" if np.isfinite(v) else "none") for v in values}


def time_figure(path: Path, sweeps: list[tuple[str, Sweep]]) -> Figure:
    """Per knob of time (by its axis words), each arm's mean maximum imbalance with its
    95% band against the knob's value, and the limit at each value (dashed)."""
    fig = Figure(figsize=(5 * len(sweeps), 4.2))
    axes = fig.subplots(1, len(sweeps), squeeze=False)[0]
    for ax, (axis, sweep) in zip(axes, sweeps):
        where, ticks = _finite_axis(sweep.values)
        if sweep.floor:
            xs = sorted(sweep.floor)
            ax.plot([where[x] for x in xs], [sweep.floor[x]["max_imbalance"] for x in xs],
                    "k--", lw=1.4, zorder=5, label="best achievable at that period")
        for label, points in sweep.points.items():
            xs = sorted(points)
            bands = [bounded(r["max_imbalance_mean"], r["max_imbalance_ci_low"],
                             r["max_imbalance_ci_high"]) for r in (points[x][1] for x in xs)]
            ax.plot([where[x] for x in xs], [mean for mean, _, _, _ in bands], "o-",
                    color=colour(label.split(",")[0]), label=label)
            ax.fill_between([where[x] for x in xs], [low for _, low, _, _ in bands],
                            [high for _, _, high, _ in bands],
                            color=colour(label.split(",")[0]), alpha=0.12)
        if all(x > 0 for x in where.values()) and max(where.values()) / min(where.values()) > 8:
            ax.set_xscale("log")
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xticks(list(ticks), list(ticks.values()), fontsize=8)
        ax.set_xlabel(axis)
        ax.set_ylabel("mean maximum imbalance")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6)
    return _save(fig, path)


def compute_figure(path: Path, points: list[ComputePoint]) -> Figure:
    """Score (mean maximum imbalance over the limit) against model evaluations a
    decision, every condition a dot and each controller's Pareto front a line."""
    fig = Figure(figsize=(7.5, 4.8))
    ax = fig.subplots()
    for controller in dict.fromkeys(p.controller for p in points):
        # each point with its score, which is known here (None: a condition with no score)
        mine = [(p, p.score) for p in points if p.controller == controller and p.score is not None]
        label = controller_label(controller)
        ax.scatter([max(p.evaluations, 0.5) for p, _ in mine], [score for _, score in mine],
                   color=colour(label), s=18, alpha=0.6)
        front = sorted(((p, score) for p, score in mine if p.front),
                       key=lambda point: point[0].evaluations)
        ax.plot([max(p.evaluations, 0.5) for p, _ in front], [score for _, score in front],
                "o-", color=colour(label), label=label)
    ax.set_xscale("log")
    ax.axhline(1.0, color="k", ls="--", lw=1.2, label="the limit")
    ax.set_xlabel("model evaluations a decision (0 drawn at 0.5)")
    ax.set_ylabel("mean maximum imbalance / the limit")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)
