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

from c130_bringup.analysis.diagnosis import Confusion
from c130_bringup.analysis.labels import controller_label
from c130_bringup.analysis.limits import METRICS
from c130_bringup.analysis.paper import Policy
from c130_bringup.analysis.results import TrialRecord
from c130_bringup.analysis.sweeps import Sweep
from c130_bringup.analysis.trade_off import Curve
from c130_fuel_sim import model

COLOURS = {"none": "0.55", "all_open": "tab:green", "random": "tab:brown", "mpc": "tab:red",
           "offline_rl": "tab:purple", "online_rl": "tab:blue", "neural_rl": "tab:orange",
           "mpc + estimator": "darkred"}
#: Colours for controllers not above (plugins, users' nodes), handed out by name.
OTHER_COLOURS = ("tab:orange", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")
#: How the figures name the metrics the limit bounds.
METRIC_NAMES = {"max_imbalance": "maximum imbalance", "total_imbalance": "total imbalance"}
DPI = 110


def controller_colour(kind: str) -> str:
    return COLOURS.get(kind) or OTHER_COLOURS[sum(map(ord, kind)) % len(OTHER_COLOURS)]


def _save(fig: Figure, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)


def sweep_figure(path: Path, sweep: Sweep, axis: str, title: str) -> None:
    """Both imbalances' means with their 95% bands against the swept value, and the
    limit as a dashed line where the sweep has one."""
    fig = Figure(figsize=(10, 4))
    axes = fig.subplots(1, 2)
    for ax, metric in zip(axes, METRICS):
        if sweep.floor:
            xs = sorted(sweep.floor)
            ax.plot(xs, [sweep.floor[x][metric] for x in xs], "k--", lw=1.4, zorder=5,
                    label="best achievable (noiseless model)")
        for kind, points in sorted(sweep.points.items()):
            xs = sorted(points)
            rows = [points[x][1] for x in xs]
            ax.plot(xs, [r[f"{metric}_mean"] for r in rows], "o-",
                    color=controller_colour(kind), label=controller_label(kind))
            ax.fill_between(xs, [r[f"{metric}_ci_low"] for r in rows],
                            [r[f"{metric}_ci_high"] for r in rows],
                            color=controller_colour(kind), alpha=0.15)
        ax.set_xlabel(axis)
        ax.set_ylabel(f"mean {METRIC_NAMES[metric]}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    _save(fig, path)


def trials_figure(path: Path, chosen: dict[str, TrialRecord]) -> None:
    """One trial per controller: its imbalance, and under it the valves it chose."""
    kinds = sorted(chosen)
    fig = Figure(figsize=(3.2 * len(kinds), 5))
    axes = fig.subplots(2, len(kinds), gridspec_kw={"height_ratios": [3, 1.4]},
                        squeeze=False)
    for column, kind in enumerate(kinds):
        trial = chosen[kind]
        top, bottom = axes[0][column], axes[1][column]
        top.plot(trial.imbalance, color=controller_colour(kind))
        top.set_title(f"{controller_label(kind)}\n{trial.fault}, trial {trial.trial}",
                      fontsize=9)
        top.set_xlabel("step")
        top.set_ylabel("imbalance D" if column == 0 else "")
        top.grid(alpha=0.3)
        valves = model.ACTIONS[trial.actions].T if len(trial.actions) else np.zeros((6, 1))
        bottom.imshow(valves, aspect="auto", cmap="Greys", vmin=0, vmax=1,
                      interpolation="nearest")
        bottom.set_yticks(range(6), model.VALVES, fontsize=7)
        bottom.set_xlabel("step (black: valve open)")
    _save(fig, path)


def policy_figure(path: Path, policies: dict[str, Policy]) -> None:
    """Per controller, the share of its decisions of each valve configuration."""
    kinds = sorted(policies)
    fig = Figure(figsize=(10, 1.6 * len(kinds)))
    axes = fig.subplots(len(kinds), 1, sharex=True, squeeze=False)
    for ax, kind in zip(axes[:, 0], kinds):
        shares = policies[kind].shares
        ax.bar(range(len(shares)), shares, color=controller_colour(kind))
        ax.set_ylabel(controller_label(kind), fontsize=8, rotation=0, ha="right")
        ax.set_ylim(0, 1)
    axes[-1, 0].set_xlabel("valve configuration (action number; V1 is the high bit)")
    fig.suptitle("How often each valve configuration was chosen (all counted trials)")
    _save(fig, path)


def confusion_figure(path: Path, confusion: Confusion) -> None:
    """True kinds against the last diagnosis's kinds, one panel per noise level."""
    sigmas = sorted(confusion.counts)
    truths, told = confusion.truths, confusion.told
    fig = Figure(figsize=(1.2 + 0.9 * len(told) * len(sigmas), 1.0 + 0.45 * len(truths)))
    axes = fig.subplots(1, len(sigmas), squeeze=False)
    for ax, sigma in zip(axes[0], sigmas):
        counts = confusion.counts[sigma]
        ax.imshow(confusion.shares[sigma], cmap="Blues", vmin=0, vmax=1, aspect="auto")
        for i in range(len(truths)):
            for j in range(len(told)):
                if counts[i, j]:
                    ax.text(j, i, f"{int(counts[i, j])}", ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(told)), told, rotation=60, ha="right", fontsize=7)
        ax.set_yticks(range(len(truths)), truths if ax is axes[0][0] else [""] * len(truths),
                      fontsize=7)
        ax.set_title(f"sigma = {sigma:g}", fontsize=9)
        ax.set_xlabel("last diagnosis", fontsize=8)
    axes[0][0].set_ylabel("true fault", fontsize=8)
    fig.suptitle("Confusion: the diagnoser's last word against the truth (trials)", fontsize=9)
    _save(fig, path)


def trade_off_figure(path: Path, curves: dict[float, Curve]) -> None:
    """Median detection delay and false-alarm share against the threshold, per noise."""
    fig = Figure(figsize=(9, 3.4))
    axes = fig.subplots(1, 2)
    for sigma, curve in curves.items():
        thresholds, delays, alarms = zip(*curve)
        axes[0].plot(thresholds, delays, "o-", label=f"sigma = {sigma:g}")
        axes[1].plot(thresholds, alarms, "o-", label=f"sigma = {sigma:g}")
    for ax, label in zip(axes, ("median detection delay (steps)", "trials with a false alarm")):
        ax.set_xscale("log")
        ax.set_xlabel("threshold (nats)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("The diagnoser's one threshold: detection delay against false alarms", fontsize=9)
    _save(fig, path)
