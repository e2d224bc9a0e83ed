"""The figures and ``report.md`` of an evaluated campaign."""
from __future__ import annotations

from collections import Counter
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from c130_fuel_sim import model  # noqa: E402

from .results import PAPER_TABLE_3, Condition, action_counts  # noqa: E402

COLOURS = {"none": "0.55", "all_open": "tab:green", "random": "tab:brown", "mpc": "tab:red",
           "offline_rl": "tab:purple", "online_rl": "tab:blue"}
LABELS = {"none": "none (all closed)", "all_open": "all_open", "random": "random",
          "mpc": "MPC", "offline_rl": "offline RL", "online_rl": "online RL"}
METRICS = (("max_imbalance", "maximum imbalance"), ("total_imbalance", "total imbalance"))
#: Colours for controllers not above (plugins, users' nodes), handed out by name.
OTHER_COLOURS = ("tab:orange", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")


def controller_colour(kind: str) -> str:
    return COLOURS.get(kind) or OTHER_COLOURS[sum(map(ord, kind)) % len(OTHER_COLOURS)]


def controller_label(kind: str) -> str:
    return LABELS.get(kind, kind)


def _first_by(conditions, key):
    """One condition per key (the first, in name order): repeats of a condition see the
    same seeds, so they are the same trials again, not more of them."""
    chosen = {}
    for condition, row in conditions:
        chosen.setdefault(key(condition), (condition, row))
    return chosen


def noise_sweep(pairs):
    """Per controller, its Table-1 conditions under sensor noise, by sigma."""
    table = {}
    for (kind, noise), pair in _first_by(
            [p for p in pairs if p[0].noise_mode == "sensor" and p[0].family() == "table1"],
            lambda c: (c.controller, c.noise)).items():
        table.setdefault(kind, {})[noise] = pair
    return {k: v for k, v in table.items() if len(v) > 1}


def density_sweep(pairs):
    """MPC and online RL with epsilon = 0.2, noise-free, by rho."""
    table = {}
    for (kind, density), pair in _first_by(
            [p for p in pairs if p[0].noise == 0 and (
                p[0].controller == "mpc" or (p[0].controller == "online_rl"
                                             and p[0].epsilon == 0.2))],
            lambda c: (c.controller, c.density)).items():
        table.setdefault(kind, {})[density] = pair
    return {k: v for k, v in table.items() if len(v) > 1}


def _sweep_figure(path: Path, sweep: dict, axis: str, title: str) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, (metric, label) in zip(axes, METRICS):
        for kind, points in sorted(sweep.items()):
            xs = sorted(points)
            rows = [points[x][1] for x in xs]
            mean = [r[f"{metric}_mean"] for r in rows]
            ax.plot(xs, mean, "o-", color=controller_colour(kind),
                    label=controller_label(kind))
            ax.fill_between(xs, [r[f"{metric}_ci_low"] for r in rows],
                            [r[f"{metric}_ci_high"] for r in rows],
                            color=controller_colour(kind),
                            alpha=0.15)
        ax.set_xlabel(axis)
        ax.set_ylabel(f"mean {label}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _representative(condition: Condition):
    """The counted trial whose maximum imbalance is nearest the condition's median."""
    counted = [t for t in condition.counted() if t.fault]
    if not counted:
        return None
    median = np.median([t.max_imbalance for t in counted])
    return min(counted, key=lambda t: (abs(t.max_imbalance - median), t.trial))


def _trials_figure(path: Path, chosen: dict) -> None:
    kinds = sorted(chosen)
    fig, axes = plt.subplots(2, len(kinds), figsize=(3.2 * len(kinds), 5),
                             gridspec_kw={"height_ratios": [3, 1.4]}, squeeze=False)
    for column, kind in enumerate(kinds):
        trial = chosen[kind]
        top, bottom = axes[0][column], axes[1][column]
        top.plot(trial.imbalance, color=controller_colour(kind))
        top.set_title(f"{controller_label(kind)}\nfault {trial.fault} "
                      f"({model.Leak(trial.fault).tank}), "
                      f"trial {trial.trial}", fontsize=9)
        top.set_xlabel("step")
        top.set_ylabel("imbalance D" if column == 0 else "")
        top.grid(alpha=0.3)
        valves = model.ACTIONS[trial.actions].T if len(trial.actions) else np.zeros((6, 1))
        bottom.imshow(valves, aspect="auto", cmap="Greys", vmin=0, vmax=1,
                      interpolation="nearest")
        bottom.set_yticks(range(6), model.VALVES, fontsize=7)
        bottom.set_xlabel("step (black: valve open)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _bits(action: int) -> str:
    return "".join(str(int(v)) for v in model.ACTIONS[action])


def _policy_figure(path: Path, counts: dict) -> None:
    kinds = sorted(counts)
    fig, axes = plt.subplots(len(kinds), 1, figsize=(10, 1.6 * len(kinds)), sharex=True,
                             squeeze=False)
    for ax, kind in zip(axes[:, 0], kinds):
        total = sum(counts[kind].values()) or 1
        shares = [counts[kind].get(a, 0) / total for a in range(64)]
        ax.bar(range(64), shares, color=controller_colour(kind))
        ax.set_ylabel(controller_label(kind), fontsize=8, rotation=0, ha="right")
        ax.set_ylim(0, 1)
    axes[-1, 0].set_xlabel("valve configuration (action number; V1 is the high bit)")
    fig.suptitle("How often each valve configuration was chosen (all counted trials)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(row, metric):
    if row[f"{metric}_mean"] != row[f"{metric}_mean"]:
        return "no trial counted"
    return (f"{row[f'{metric}_mean']:.1f} [{row[f'{metric}_ci_low']:.1f}, "
            f"{row[f'{metric}_ci_high']:.1f}]")


def _sweep_table(sweep: dict, axis: str) -> list[str]:
    values = sorted({x for points in sweep.values() for x in points})
    lines = []
    for metric, label in METRICS:
        lines += [f"**{label.capitalize()}** (mean [95% CI], {len(values)} values of {axis})",
                  "", "| controller | " + " | ".join(f"{axis} = {v:g}" for v in values) + " |",
                  "|---|" + "---|" * len(values)]
        for kind, points in sorted(sweep.items()):
            cells = [_fmt(points[v][1], metric) if v in points else "" for v in values]
            lines.append(f"| {controller_label(kind)} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def write(directory: Path, conditions: list[Condition], summaries: list[dict]) -> dict:
    pairs = list(zip(conditions, summaries))
    shortfalls = [(c.name, c.shortfall()) for c in conditions if c.shortfall()]
    lines = ["# Evaluation of the campaign in `" + str(directory) + "`", ""]
    if shortfalls:
        lines += [f"**Missing or incomplete: {len(shortfalls)} of {len(conditions)} "
                  "conditions.** The tables below hold only what was recorded.", ""]
        lines += [f"- `{name}`: {why}" for name, why in shortfalls] + [""]
    else:
        lines += [f"Every planned condition ({len(conditions)}) is here with all its trials.",
                  ""]
    excluded = sum(row["excluded"] for row in summaries)
    lines += ["Every number below was computed from the bags alone (true levels; 95% "
              "confidence intervals by Student's t). `trials.csv` has one row per trial, "
              "`summary.csv` one per condition. "
              + (f"{excluded} trials are left out of the means, each for the reason given "
                 "in the last table and in `trials.csv`'s `excluded` column." if excluded
                 else "No trial is left out of the means."), ""]
    noise, density = noise_sweep(pairs), density_sweep(pairs)
    if noise:
        _sweep_figure(directory / "fig_noise.png", noise, "sensor noise sigma",
                      "Imbalance against sensor noise (Table 1 parameters)")
        lines += ["## Sensor noise (the paper's Figure 1)", "", "![noise](fig_noise.png)", ""]
        lines += _sweep_table(noise, "sigma")
    if density:
        _sweep_figure(directory / "fig_density.png", density, "sampling density rho",
                      "Imbalance against sampling density (sigma = 0, online RL epsilon = 0.2)")
        lines += ["## Sampling density (the paper's Figure 2)", "",
                  "![density](fig_density.png)", ""]
        lines += _sweep_table(density, "rho")
    combined = list(_first_by([(c, r) for c, r in pairs if c.noise == 0.05 and (
        c.density == 0.5 or c.controller == "all_open")],
        lambda c: (c.controller, c.noise_mode)).values())
    if combined:
        lines += ["## The combined case (the paper's Table 3: sigma = 0.05, rho = 0.5)", "",
                  "| controller | noise semantics | max imbalance | total imbalance | "
                  "paper: max | paper: total |", "|---|---|---|---|---|---|"]
        for condition, row in sorted(combined, key=lambda p: (p[0].noise_mode, p[0].controller)):
            paper = PAPER_TABLE_3.get(condition.controller, ("", ""))
            lines.append(f"| {controller_label(condition.controller)} | {condition.noise_mode} | "
                         f"{_fmt(row, 'max_imbalance')} | {_fmt(row, 'total_imbalance')} | "
                         f"{paper[0]} | {paper[1]} |")
        lines.append("")
    baseline = {c.controller: c for c, _ in _first_by(
        [p for p in pairs if p[0].noise == 0 and p[0].family() == "table1"],
        lambda c: c.controller).values()}
    chosen = {kind: t for kind, c in baseline.items() if (t := _representative(c))}
    if chosen:
        _trials_figure(directory / "fig_trials.png", chosen)
        lines += ["## A representative trial per controller (sigma = 0)", "",
                  "The leak trial nearest its condition's median maximum imbalance; under it, "
                  "the valves the controller chose.", "", "![trials](fig_trials.png)", ""]
    counts: dict[str, Counter] = {}
    for condition, _ in pairs:
        counts.setdefault(condition.controller, Counter()).update(action_counts(condition))
    if counts:
        _policy_figure(directory / "fig_policies.png", counts)
        lines += ["## What policy each controller really ran", "",
                  "Share of all decisions (every condition) per valve configuration "
                  "(V1 V2 VLA VRA V3 V4, 1 = open).", "", "![policies](fig_policies.png)", "",
                  "| controller | decisions | distinct configurations | most chosen |",
                  "|---|---|---|---|"]
        for kind, counter in sorted(counts.items()):
            total = sum(counter.values())
            top = ", ".join(f"{_bits(a)} ({n / total:.0%})" for a, n in counter.most_common(3))
            lines.append(f"| {controller_label(kind)} | {total} | {len(counter)} | {top} |")
        lines.append("")
    lines += ["## Every condition", "", "| condition | trials counted | left out (why) | "
              "max imbalance | total imbalance | decision ms | model evaluations / step | "
              "response ms (mean, max) |", "|---|---|---|---|---|---|---|---|"]
    for condition, row in pairs:
        lines.append(f"| {condition.name} | {row['trials']} | {row['excluded']}"
                     f"{' (' + row['excluded_reasons'] + ')' if row['excluded'] else ''} | "
                     f"{_fmt(row, 'max_imbalance')} | {_fmt(row, 'total_imbalance')} | "
                     f"{row['mean_decision_ms']:.3f} | {row['evaluations_per_step']:.1f} | "
                     f"{row['mean_response_ms']:.2f}, {row['max_response_ms']:.2f} |")
    report = directory / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return {"conditions": len(conditions), "report": report, "shortfalls": shortfalls,
            "trials": sum(len(c.trials) for c in conditions)}
