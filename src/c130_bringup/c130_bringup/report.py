"""The figures and ``report.md`` of an evaluated campaign."""
from __future__ import annotations

from collections import Counter
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from c130_fuel_sim import limit, model  # noqa: E402

from .results import PAPER_TABLE_3, Condition, action_counts  # noqa: E402


def arm(condition: Condition) -> str:
    """What acted on the measurements: the controller, and the estimator if one."""
    return condition.controller + (" + estimator" if condition.estimator != "none" else "")


class Floor:
    """The limit no controller can beat, per condition: the mean over its counted trials
    (or over ``trials``) of the best achievable maximum and total imbalance for each
    trial's scenario."""

    def __init__(self):
        self._by_scenario: dict[str, limit.Limit] = {}

    def of(self, scenario: str) -> limit.Limit:
        if scenario not in self._by_scenario:
            self._by_scenario[scenario] = limit.search(scenario, FLOOR_BEAM)
        return self._by_scenario[scenario]

    def __call__(self, condition: Condition, trials=None) -> dict[str, float]:
        counted = condition.counted() if trials is None else trials
        if not counted:
            return {"max_imbalance": float("nan"), "total_imbalance": float("nan")}
        return {metric: float(np.mean([getattr(self.of(t.fault), metric) for t in counted]))
                for metric in ("max_imbalance", "total_imbalance")}

COLOURS = {"none": "0.55", "all_open": "tab:green", "random": "tab:brown", "mpc": "tab:red",
           "offline_rl": "tab:purple", "online_rl": "tab:blue", "neural_rl": "tab:orange",
           "mpc + estimator": "darkred"}
LABELS = {"none": "none (all closed)", "all_open": "all_open", "random": "random",
          "mpc": "MPC", "offline_rl": "offline RL", "online_rl": "online RL",
          "neural_rl": "neural RL", "mpc + estimator": "MPC + estimator"}
#: The limit's search beam in reports: its maximum is exact at any beam (the lower bound
#: meets it), its total within 0.1% of a beam of 4096 here.
FLOOR_BEAM = 256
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
            [p for p in pairs if p[0].noise == 0 and p[0].paper_setting and (
                p[0].controller == "mpc" or (p[0].controller == "online_rl"
                                             and p[0].epsilon == 0.2))],
            lambda c: (c.controller, c.density)).items():
        table.setdefault(kind, {})[density] = pair
    return {k: v for k, v in table.items() if len(v) > 1}


def _sweep_figure(path: Path, sweep: dict, axis: str, title: str, floor=None) -> None:
    """``floor``: {x: {metric: value}}, drawn as the limit no controller can beat."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, (metric, label) in zip(axes, METRICS):
        if floor:
            xs = sorted(floor)
            ax.plot(xs, [floor[x][metric] for x in xs], "k--", lw=1.4, zorder=5,
                    label="best achievable (noiseless model)")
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
    counted = [t for t in condition.counted() if t.fault != "none"]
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


def _sweep_floor(sweep: dict, floor: Floor) -> dict:
    """The floor at each point of a sweep: the mean over its conditions (which share their
    trials' faults when the campaign's seeds are common, so they agree)."""
    points = {}
    for series in sweep.values():
        for x, (condition, _) in series.items():
            points.setdefault(x, []).append(floor(condition))
    return {x: {metric: float(np.mean([f[metric] for f in found])) for metric, _ in METRICS}
            for x, found in points.items()}


def _closeness(sweep: dict, floor: Floor, axis: str) -> list[str]:
    """How far above the limit each controller's means are, metric by metric."""
    values = sorted({x for points in sweep.values() for x in points})
    lines = []
    for metric, label in METRICS:
        lines += [f"**How close to the limit: {label}** (the mean / the best achievable for "
                  "the same trials' faults; 1.00 is the limit)", "",
                  "| controller | " + " | ".join(f"{axis} = {v:g}" for v in values) + " |",
                  "|---|" + "---|" * len(values)]
        for kind, points in sorted(sweep.items()):
            cells = []
            for v in values:
                if v not in points:
                    cells.append("")
                    continue
                condition, row = points[v]
                best = floor(condition)[metric]
                cells.append(f"{row[f'{metric}_mean'] / best:.2f}" if best > 0
                             else "n/a (no leak)")
            lines.append(f"| {controller_label(kind)} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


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


def _by_arm(pairs, mode: str) -> dict:
    """{arm: {sigma: pair}} of the conditions with a timely, correct diagnosis and default
    parameters, in one noise semantics."""
    sweep = {}
    for (kind, noise), pair in _first_by(
            [p for p in pairs if p[0].noise_mode == mode and p[0].default_parameters
             and not p[0].detection_delay and p[0].diagnosed_fault == -1],
            lambda c: (arm(c), c.noise)).items():
        sweep.setdefault(kind, {})[noise] = pair
    return sweep


def _diagnosis_table(pairs) -> list[str]:
    """MPC and the others with a late or wrong diagnosis, by row, at their own noise."""
    late = [p for p in pairs if p[0].detection_delay or p[0].diagnosed_fault != -1]
    if not late:
        return []
    kinds = sorted({arm(c) for c, _ in late})
    columns = sorted({(c.detection_delay, c.diagnosed_fault) for c, _ in late}, key=str)
    timely = {arm(c): (c, r) for c, r in _first_by(
        [p for p in pairs if p[0].noise == 0 and p[0].default_parameters
         and not p[0].detection_delay and p[0].diagnosed_fault == -1],
        lambda c: arm(c)).values()}

    def heading(delay, told):
        what = {-1: "", -2: "neighbour blamed", "nominal": "default magnitudes"}.get(
            told, f"told {told}")
        return ", ".join(filter(None, [f"delay {delay}" if delay else "", what]))

    lines = ["**A late or wrong diagnosis** (sigma = 0; mean maximum imbalance [95% CI]; "
             "delay in steps after the leak's onset)", "",
             "| controller | timely, correct | " + " | ".join(heading(*k) for k in columns)
             + " |", "|---|---|" + "---|" * len(columns)]
    found = {(arm(c), c.detection_delay, c.diagnosed_fault): r for c, r in late}
    for kind in kinds:
        cells = [_fmt(found[(kind, *k)], "max_imbalance") if (kind, *k) in found else ""
                 for k in columns]
        base = _fmt(timely[kind][1], "max_imbalance") if kind in timely else ""
        lines.append(f"| {controller_label(kind)} | {base} | " + " | ".join(cells) + " |")
    return lines + [""]


def _answer(sweep: dict, floor: Floor) -> list[str]:
    """The paper's question answered from this campaign's numbers."""
    sigmas = sorted({x for points in sweep.values() for x in points})
    if len(sigmas) < 2:
        return []
    low, high = sigmas[0], sigmas[-1]
    both = {k: (v[low][1]["max_imbalance_mean"], v[high][1]["max_imbalance_mean"])
            for k, v in sweep.items() if low in v and high in v}
    if not both:
        return []
    limit_max = np.mean([floor(c)["max_imbalance"] for v in sweep.values()
                         for x, (c, _) in v.items() if x == high])
    best_high = min(both, key=lambda k: both[k][1])
    lines = ["**The paper's question, answered here.** Which is more robust to noise, "
             "model-based or learning-based fault-tolerant control? Mean maximum imbalance "
             f"at sigma = {low:g} and {high:g} (sensor noise), and the growth between them:", ""]
    for kind, (a, b) in sorted(both.items(), key=lambda item: item[1][1]):
        lines.append(f"- {controller_label(kind)}: {a:.1f} -> {b:.1f} (x{b / a:.2f}; "
                     f"{b / limit_max:.2f} times the limit at sigma = {high:g})")
    lines.append("")
    raw = {k: both[k] for k in ("mpc", "neural_rl", "online_rl") if k in both}
    verdict = [f"At sigma = {high:g} the best here is {controller_label(best_high)} "
               f"({both[best_high][1]:.1f}, the limit being {limit_max:.1f})."]
    if "mpc" in raw and "neural_rl" in raw:
        learner_wins = raw["neural_rl"][1] < raw["mpc"][1]
        verdict.append(
            f"On raw measurements the learning controller (neural RL, {raw['neural_rl'][1]:.1f})"
            f" is {'more' if learner_wins else 'less'} robust than MPC ({raw['mpc'][1]:.1f}): "
            + ("it was trained on noisy measurements and learned not to chase them, while "
               "MPC takes each one at its word." if learner_wins else
               "its network acts on the same noisy measurements MPC does."))
    if "mpc + estimator" in both and "mpc" in both:
        a, b = both["mpc + estimator"]
        verdict.append(
            f"Given a state estimator, MPC goes from {a:.1f} to {b:.1f} (x{b / a:.2f}): "
            "the noise sensitivity was never model-based control's, it was acting on raw "
            "measurements; a model-based controller with the filter a control engineer would "
            "add is " + ("the most robust of all here." if best_high == "mpc + estimator"
                         else f"behind {controller_label(best_high)} here."))
    return lines + [" ".join(verdict), ""]


def _beyond(directory: Path, pairs, floor: Floor) -> list[str]:
    if not any(not c.paper_setting or c.controller == "neural_rl" for c, _ in pairs):
        return []
    lines = ["## Beyond the paper", "",
             "What a control engineer would give each side: MPC with the state estimator "
             "(`estimator: kalman`), and a learning controller whose value depends on the "
             "state (`neural_rl`, a Q-network trained ahead), beside MPC and the RL of the "
             "paper on raw measurements; then a late and a wrong diagnosis. The dashed line "
             "is the limit no controller can beat (`best_achievable`).", ""]
    sensor = {k: v for k, v in _by_arm(pairs, "sensor").items() if len(v) > 1}
    if sensor:
        _sweep_figure(directory / "fig_beyond_noise.png", sensor, "sensor noise sigma",
                      "Beyond the paper: imbalance against sensor noise",
                      _sweep_floor(sensor, floor))
        lines += ["![beyond noise](fig_beyond_noise.png)", ""]
        lines += _sweep_table(sensor, "sigma") + _closeness(sensor, floor, "sigma")
    process = _by_arm(pairs, "process")
    if process:
        lines += ["**Process noise** (the authors' semantics: the state itself is perturbed "
                  "after every step)", "", "| controller | sigma | max imbalance | "
                  "total imbalance | model evaluations / step |", "|---|---|---|---|---|"]
        for kind, points in sorted(process.items()):
            for sigma, (_, row) in sorted(points.items()):
                lines.append(f"| {controller_label(kind)} | {sigma:g} | "
                             f"{_fmt(row, 'max_imbalance')} | {_fmt(row, 'total_imbalance')} "
                             f"| {row['evaluations_per_step']:.1f} |")
        lines.append("")
    lines += _diagnosis_table(pairs)
    if sensor:
        lines += ["**What each decision cost** (sigma = 0; the same counting for all: "
                  "single-state model steps, learning at start-up included; neural RL's "
                  "training is offline, see the README)", "",
                  "| controller | model evaluations / step | decision ms |", "|---|---|---|"]
        for kind, points in sorted(sensor.items()):
            row = points[min(points)][1]
            lines.append(f"| {controller_label(kind)} | {row['evaluations_per_step']:.1f} | "
                         f"{row['mean_decision_ms']:.3f} |")
        lines += [""] + _answer(sensor, floor)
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
    floor = Floor()
    # A campaign with conditions beyond the paper's setting opens with them; the paper's
    # sections follow, drawn from the conditions in the paper's setting.
    lines += _beyond(directory, pairs, floor)
    noise, density = noise_sweep(pairs), density_sweep(pairs)
    if noise:
        _sweep_figure(directory / "fig_noise.png", noise, "sensor noise sigma",
                      "Imbalance against sensor noise (Table 1 parameters)",
                      _sweep_floor(noise, floor))
        lines += ["## Sensor noise (the paper's Figure 1)", "", "![noise](fig_noise.png)", "",
                  "The dashed line is the limit: the lowest imbalance any valve sequence "
                  "reaches on the noiseless model for the same trials' faults (`ros2 run "
                  "c130_bringup best_achievable`)."]
        lines += [""] + _sweep_table(noise, "sigma") + _closeness(noise, floor, "sigma")
    if density:
        _sweep_figure(directory / "fig_density.png", density, "sampling density rho",
                      "Imbalance against sampling density (sigma = 0, online RL epsilon = 0.2)")
        lines += ["## Sampling density (the paper's Figure 2)", "",
                  "![density](fig_density.png)", ""]
        lines += _sweep_table(density, "rho")
    combined = list(_first_by(
        [(c, r) for c, r in pairs if c.noise == 0.05 and c.paper_setting and (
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
