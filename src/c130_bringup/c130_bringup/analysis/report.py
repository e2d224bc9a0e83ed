"""The figures and ``report.md`` of an evaluated campaign."""
from __future__ import annotations

from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from c130_bringup.analysis.results import PAPER_TABLE_3, Condition, action_counts  # noqa: E402
from c130_fuel_sim import faults, limit, metrics, model  # noqa: E402


def arm(condition: Condition) -> str:
    """What acted on the measurements: the controller, and the estimator if one."""
    return condition.controller + (" + estimator" if condition.estimator != "none" else "")


def arm_label(condition: Condition) -> str:
    """``arm`` as the tables name it, with MPC's horizon where it is not the paper's."""
    horizon = f" N={condition.horizon}" if condition.horizon not in ("", 1) else ""
    label = controller_label(condition.controller) + horizon
    return label + (" + estimator" if condition.estimator != "none" else "")


def _floor_limit(scenario: str) -> limit.Limit:
    found = limit.search(scenario, FLOOR_BEAM)
    if limit.max_lower_bound(scenario) < found.max_imbalance:  # not exact: search on
        found = limit.search(scenario, WIDE_BEAM)
    return found


class Floor:
    """The limit no controller can beat, per condition: the mean over its counted trials
    (or over ``trials``) of the best achievable maximum and total imbalance for each
    trial's scenario. With ``jobs`` > 1 the limits of ``scenarios`` are searched first,
    side by side in that many processes (each is the same search wherever it runs)."""

    def __init__(self, scenarios=(), jobs: int = 1):
        self._by_scenario: dict[str, limit.Limit] = {}
        wanted = sorted(set(scenarios))
        if jobs > 1 and len(wanted) > 1:
            with ProcessPoolExecutor(min(jobs, len(wanted))) as pool:
                self._by_scenario = dict(zip(wanted, pool.map(_floor_limit, wanted)))

    def of(self, scenario: str) -> limit.Limit:
        if scenario not in self._by_scenario:
            self._by_scenario[scenario] = _floor_limit(scenario)
        return self._by_scenario[scenario]

    def exact(self, scenario: str) -> bool:
        """Whether the limit's maximum is exact (the lower bound meets it) or a beam's."""
        return limit.max_lower_bound(scenario) >= self.of(scenario).max_imbalance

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
#: The limit's search beam in reports: for every leak its maximum is exact at any beam
#: (the lower bound meets it), its total within 0.1% of a beam of 4096 here.
FLOOR_BEAM = 256
#: Where the lower bound does not meet it (a pump failure: the worst imbalance comes at
#: the end), the beam's maximum is an upper bound; pump failure T1 at 256 / 1024 / 4096:
#: 22.19 / 19.87 / 19.87, T2 15.37 / 13.60 / 13.44 (measured).
WIDE_BEAM = 1024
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


def paired(first, second, metric: str = "max_imbalance") -> tuple | None:
    """(mean, low, high, trials) of ``first - second`` in ``metric``, paired trial by trial:
    over the trials both count that ran the same scenario with the same plant seed (a
    campaign's trial k of every condition does: common random numbers). ``first`` and
    ``second`` are conditions or lists of trials; None under two such pairs."""
    first = first.counted() if isinstance(first, Condition) else first
    second = second.counted() if isinstance(second, Condition) else second
    theirs = {t.trial: t for t in second if t.counted}
    matched = [(t, theirs[t.trial]) for t in first if t.counted and t.trial in theirs
               and (theirs[t.trial].seed, theirs[t.trial].fault) == (t.seed, t.fault)]
    if len(matched) < 2:
        return None
    return (*metrics.paired_difference([getattr(a, metric) for a, _ in matched],
                                       [getattr(b, metric) for _, b in matched]), len(matched))


def interval_words(difference) -> tuple[str, str]:
    """("lower" / "higher" / "", the interval in words) of a difference (first - second):
    ``paired``'s (with its count of paired trials) or an unpaired one (mean, low, high).
    The words follow the interval, and "" says none was found (it holds 0)."""
    mean, low, high, *n = difference
    where = f"{n[0]} paired trials" if n else "unpaired trials"
    text = f"difference {mean:+.1f} [{low:+.1f}, {high:+.1f}], {where}"
    return ("lower" if high < 0 else "higher" if low > 0 else ""), text


def _answer(sweep: dict, floor: Floor) -> list[str]:
    """The paper's question answered from this campaign's numbers: every comparison in
    words is a paired difference whose interval decides the words."""
    sigmas = sorted({x for points in sweep.values() for x in points})
    if len(sigmas) < 2:
        return []
    low, high = sigmas[0], sigmas[-1]
    both = {k: (v[low][1]["max_imbalance_mean"], v[high][1]["max_imbalance_mean"])
            for k, v in sweep.items() if low in v and high in v}
    if not both:
        return []
    at_high = {k: sweep[k][high][0] for k in both}
    limit_max = np.mean([floor(c)["max_imbalance"] for v in sweep.values()
                         for x, (c, _) in v.items() if x == high])
    ranked = sorted(both, key=lambda k: both[k][1])
    best_high = ranked[0]
    lines = ["**The paper's question, answered here.** Which is more robust to noise, "
             "model-based or learning-based fault-tolerant control? Mean maximum imbalance "
             f"at sigma = {low:g} and {high:g} (sensor noise), and the growth between them:", ""]
    for kind, (a, b) in sorted(both.items(), key=lambda item: item[1][1]):
        lines.append(f"- {controller_label(kind)}: {a:.1f} -> {b:.1f} (x{b / a:.2f}; "
                     f"{b / limit_max:.2f} times the limit at sigma = {high:g})")
    lines += ["", "Each comparison below is the paired difference in maximum imbalance at "
              f"sigma = {high:g} (the same trials: the same faults and noise draws) with its "
              "95% interval; where the interval holds 0, no difference is found.", ""]
    verdict = [f"At sigma = {high:g} the lowest mean here is {controller_label(best_high)}'s "
               f"({both[best_high][1]:.1f}, the limit being {limit_max:.1f})"]
    runner = ranked[1] if len(ranked) > 1 else None
    against = paired(at_high[best_high], at_high[runner]) if runner else None
    if against is not None:
        side, text = interval_words(against)
        verdict[-1] += (f", below the next, {controller_label(runner)} ({text})." if side
                        else f"; against the next, {controller_label(runner)}, no difference "
                        f"is found ({text}).")
    else:
        verdict[-1] += "."
    raw = {k: both[k] for k in ("mpc", "neural_rl", "online_rl") if k in both}
    if "mpc" in raw and "neural_rl" in raw:
        learner = paired(at_high["neural_rl"], at_high["mpc"])
        side, text = interval_words(learner) if learner else ("", "no paired trials")
        head = (f"On raw measurements the learning controller (neural RL, "
                f"{raw['neural_rl'][1]:.1f}) ")
        verdict.append(
            head + f"is more robust than MPC ({raw['mpc'][1]:.1f}; {text}): it was trained "
            "on noisy measurements and learned not to chase them, while MPC takes each one at "
            "its word." if side == "lower" else
            head + f"is less robust than MPC ({raw['mpc'][1]:.1f}; {text}): its network "
            "acts on the same noisy measurements MPC does." if side == "higher" else
            head + f"and MPC ({raw['mpc'][1]:.1f}) cannot be told apart on this campaign's "
            f"trials ({text}).")
    if "mpc + estimator" in both and "mpc" in both:
        a, b = both["mpc + estimator"]
        filtered = paired(at_high["mpc + estimator"], at_high["mpc"])
        side, text = interval_words(filtered) if filtered else ("", "no paired trials")
        if best_high == "mpc + estimator":
            ending = ("the most robust of all here." if against is None
                      or interval_words(against)[0] else
                      f"level with {controller_label(runner)} here (no difference found).")
        else:
            ahead = paired(at_high["mpc + estimator"], at_high[best_high])
            ending = (f"behind {controller_label(best_high)} here ({interval_words(ahead)[1]})."
                      if ahead is not None and interval_words(ahead)[0] else
                      f"level with {controller_label(best_high)} here (no difference found).")
        verdict.append(
            f"Given a state estimator, MPC goes from {a:.1f} to {b:.1f} (x{b / a:.2f}; "
            + (f"{side} than MPC on raw measurements: {text})" if side else
               f"no different from MPC on raw measurements: {text})")
            + (": the noise sensitivity was never model-based control's, it was acting on "
               "raw measurements; a model-based controller with the filter a control "
               "engineer would add is " + ending if side == "lower" else "."))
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
                  "training is offline, see docs/beyond.md)", "",
                  "| controller | model evaluations / step | decision ms |", "|---|---|---|"]
        for kind, points in sorted(sensor.items()):
            row = points[min(points)][1]
            lines.append(f"| {controller_label(kind)} | {row['evaluations_per_step']:.1f} | "
                         f"{row['mean_decision_ms']:.3f} |")
        lines += [""] + _answer(sensor, floor)
    return lines


PAPER_SCENARIOS = {str(faults.paper_scenario(n)) for n in range(7)}


def fault_class(scenario: str) -> str:
    """A scenario without its components and onsets (``leak F=4 + valve_stuck_closed``):
    what the report's rows compare across tanks."""
    parts = [" ".join([f.kind] + [w for w in str(f).split()[2:] if not w.startswith("onset=")])
             for f in faults.parse(scenario).faults]
    return " + ".join(parts) or "none"


def _sensor_twin(label: str) -> str:
    """The class without its sensor faults (``none`` for a sensor fault alone)."""
    kept = [part for part in label.split(" + ") if not part.startswith("sensor_")]
    return " + ".join(kept) or "none"


def _class_cells(pairs, floor: Floor) -> dict:
    """{(sigma, diagnosis, arm label): {class: (mean max, mean total, mean stranded, limit
    max, limit total, trials counted, trials refused, the counted trials)}} over the
    conditions in sensor noise with default parameters but MPC's horizon, no detection
    delay."""
    cells = {}
    for condition, _ in pairs:
        if condition.noise_mode != "sensor" or condition.detection_delay \
                or condition.diagnosed_fault not in (-1, "nominal"):
            continue
        key = (condition.noise, condition.diagnosed_fault, arm_label(condition))
        if key in cells:
            continue
        by_class = {}
        for trial in condition.trials:
            by_class.setdefault(fault_class(trial.fault), []).append(trial)
        cells[key] = {}
        for label, trials in by_class.items():
            counted = [t for t in trials if t.counted]
            refused = sum(t.excluded.startswith("controller refused") for t in trials)
            found = floor(condition, counted) if counted else {}
            cells[key][label] = (
                *(float(np.mean([getattr(t, m) for t in counted])) if counted else float("nan")
                  for m in ("max_imbalance", "total_imbalance", "stranded_fuel")),
                found.get("max_imbalance", float("nan")),
                found.get("total_imbalance", float("nan")), len(counted), refused, counted)
    return cells


def _ratio(value: float, best: float) -> str:
    return f"{value / best:.2f}" if best > 0 else "-"


def _faults_section(pairs, floor: Floor) -> list[str]:
    """Per fault class: each arm's imbalances and stranded fuel against the limit, what a
    wrong magnitude and a stuck or biased sensor cost, and the findings in words."""
    cells = _class_cells(pairs, floor)
    if not cells:
        return []
    classes = list(dict.fromkeys(label for found in cells.values() for label in found))
    arms = sorted({a for _, _, a in cells}, key=lambda a: (a.split()[0], a))
    sigmas = sorted({s for s, _, _ in cells})
    scenarios = sorted({t.fault for c, _ in pairs for t in c.trials})
    inexact = [s for s in scenarios if not floor.exact(s)]
    lines = ["## Faults beyond leaks", "",
             "Each fault class the paper names (model.md, \"Faults beyond leaks\"): leaks of "
             "other sizes, pump failures, valves stuck or degraded beside a leak, biased and "
             "stuck sensors alone and beside a leak; every controller told the true scenario "
             "unless a table says otherwise. A cell is the mean over the class's counted "
             "trials, with its ratio to the limit for the same trials (1.00 is the limit; - "
             "where the limit is 0); *refused* where the controller refuses the class. "
             "The limit's maximum is exact where its lower bound meets it"
             + (f"; for {', '.join(inexact)} it is the best a beam of {WIDE_BEAM} found (an "
                "achievable sequence: the true limit may be lower, the ratios higher)"
                if inexact else "") + ".", ""]

    def cell(found, metric):
        if found is None:
            return ""
        mean_max, mean_total, stranded, best_max, best_total, counted, refused = found[:7]
        if not counted:
            return "refused" if refused else "no trial counted"
        value, best = {"max": (mean_max, best_max), "total": (mean_total, best_total),
                       "stranded": (stranded, None)}[metric]
        return f"{value:.1f}" + (f" ({_ratio(value, best)})" if best is not None else "")

    for sigma in sigmas:
        present = [a for a in arms if (sigma, -1, a) in cells]
        if not present:
            continue
        trials = {cells[(sigma, -1, a)][c][5] + cells[(sigma, -1, a)][c][6]
                  for a in present for c in cells[(sigma, -1, a)]}
        for metric, what in (("max", "maximum imbalance (ratio to the limit)"),
                             ("total", "total imbalance (ratio to the limit)"),
                             ("stranded", "stranded fuel (left at the end)")):
            lines += [f"**Sigma = {sigma:g}, the true diagnosis: {what}** "
                      f"({'/'.join(map(str, sorted(trials)))} trials per class)", "",
                      "| fault class | " + " | ".join(present) + " |",
                      "|---|" + "---|" * len(present)]
            for label in classes:
                lines.append(f"| {label} | " + " | ".join(
                    cell(cells[(sigma, -1, a)].get(label), metric) for a in present) + " |")
            lines.append("")
    # a wrong magnitude: the nominal diagnosis against the truth, where they differ
    sized = [c for c in classes if "=" in c]
    told = [a for a in arms if any((s, "nominal", a) in cells for s in sigmas)]
    if sized and told:
        lines += ["**A wrong magnitude** (mean maximum imbalance: the true diagnosis -> the "
                  "nominal one, the right faults with their default magnitudes)", "",
                  "| fault class | sigma | " + " | ".join(told) + " |",
                  "|---|---|" + "---|" * len(told)]
        for label in sized:
            for sigma in sigmas:
                row = []
                for a in told:
                    truth = cells.get((sigma, -1, a), {}).get(label)
                    wrong = cells.get((sigma, "nominal", a), {}).get(label)
                    row.append(f"{truth[0]:.1f} -> {wrong[0]:.1f}" if truth and wrong
                               and truth[5] and wrong[5] else "")
                lines.append(f"| {label} | {sigma:g} | " + " | ".join(row) + " |")
        lines.append("")
    # a sensor fault against its twin without it, each arm
    sensed = [c for c in classes if "sensor_" in c and _sensor_twin(c) in classes]
    if sensed:
        lines += ["**What a faulty sensor costs** (mean maximum imbalance: the same class "
                  "without the sensor fault -> with it; the true diagnosis)", "",
                  "| fault class | sigma | " + " | ".join(arms) + " |",
                  "|---|---|" + "---|" * len(arms)]
        for label in sensed:
            for sigma in sigmas:
                row = []
                for a in arms:
                    found = cells.get((sigma, -1, a), {})
                    twin, faulty = found.get(_sensor_twin(label)), found.get(label)
                    row.append(f"{twin[0]:.1f} -> {faulty[0]:.1f}" if twin and faulty
                               and twin[5] and faulty[5] else "")
                lines.append(f"| {label} | {sigma:g} | " + " | ".join(row) + " |")
        lines.append("")
    return lines + _fault_findings(cells, classes, arms, sigmas, sized, sensed)


def _fault_findings(cells, classes, arms, sigmas, sized, sensed) -> list[str]:
    """The section's findings, in words computed from its tables; a comparison of two arms
    or two diagnoses is the paired difference over the same trials, a sensor fault's cost
    the unpaired one against its twin class, and the words follow the interval."""
    words = []
    low = sigmas[0]
    mpc = controller_label("mpc")
    base = cells.get((low, -1, mpc), {})
    # tank and valve faults here; what a sensor fault costs is said below
    acting = {label: found for label, found in base.items() if "sensor_" not in label}
    short = sorted(((found[0] / found[3], label) for label, found in acting.items()
                    if found[5] and found[3] > 0 and found[0] > 1.05 * found[3]), reverse=True)
    if short:
        worst_ratio, worst = short[0]
        rivals = {a: cells[(low, -1, a)][worst] for a in arms
                  if worst in cells.get((low, -1, a), {}) and cells[(low, -1, a)][worst][5]}
        ranked = sorted(rivals, key=lambda a: rivals[a][0])
        best_arm = ranked[0]
        words.append(
            f"**Findings.** At sigma = {low:g}, told the truth, N = 1 MPC falls short of the "
            "limit on the tank and valve faults most on "
            + ", ".join(f"{label} ({ratio:.2f} times)" for ratio, label in short[:3])
            + f"; the lowest mean on {worst} is {best_arm}'s "
            f"({rivals[best_arm][0]:.1f}, {rivals[best_arm][0] / rivals[best_arm][3]:.2f} "
            f"times the limit of {rivals[best_arm][3]:.1f})")
        against = paired(rivals[best_arm][7], rivals[ranked[1]][7]) if len(ranked) > 1 \
            else None
        if against is not None:
            side, text = interval_words(against)
            words[-1] += (f", below the next, {ranked[1]} ({text})." if side else
                          f"; against the next, {ranked[1]}, no difference is found ({text}).")
        else:
            words[-1] += "."
    at_limit = [label for label, found in acting.items()
                if found[5] and found[3] > 0 and found[0] <= 1.05 * found[3]]
    if at_limit:
        words.append(f"It is within 5% of the limit on {', '.join(at_limit)}.")
    for label in sized:
        truth = cells.get((low, -1, mpc), {}).get(label)
        wrong = cells.get((low, "nominal", mpc), {}).get(label)
        if truth and wrong and truth[5] and wrong[5]:
            cost = paired(wrong[7], truth[7])
            side, text = interval_words(cost) if cost else ("", "no paired trials")
            words.append(f"Told the wrong magnitude on {label}, MPC goes from {truth[0]:.1f} "
                         f"to {wrong[0]:.1f}: " + (f"{side} ({text})." if side else
                                                   f"no difference found ({text})."))
    for label in sensed:
        costs = []
        for a in arms:
            found = cells.get((low, -1, a), {})
            twin, faulty = found.get(_sensor_twin(label)), found.get(label)
            if twin and faulty and twin[5] and faulty[5]:
                mean, lo, hi = metrics.unpaired_difference(
                    [t.max_imbalance for t in faulty[7]], [t.max_imbalance for t in twin[7]])
                costs.append(f"{a} {mean:+.1f} [{lo:+.1f}, {hi:+.1f}]"
                             + ("" if lo > 0 or hi < 0 else " (none found)"))
        if costs:
            words.append(f"A {label} costs (sigma = {low:g}, maximum imbalance: the "
                         "difference from the same class without it, over different trials, "
                         "with Welch's 95% interval): " + ", ".join(costs) + ".")
    return [" ".join(words), ""] if words else []


#: Thresholds the report's trade-off figure replays the diagnoser at, over recorded trials.
TRADE_OFF_THRESHOLDS = (2.0, 4.0, 8.0, 12.0, 24.0, 48.0)


def kinds_of(scenario: str) -> str:
    """A scenario's kinds alone (``leak + sensor_stuck``): the diagnosis tables' rows."""
    return " + ".join(faults.parse(scenario).kinds) or "none"


def _diagnosis_rows(pairs) -> dict:
    """{(truth's kinds, sigma): [trial, ...]} over the conditions whose diagnoser is ours
    or a user's (diagnosis: diagnoser)."""
    rows = {}
    for condition, _ in pairs:
        if condition.diagnosis != "diagnoser":
            continue
        for trial in condition.trials:
            if trial.diagnosis:
                rows.setdefault((kinds_of(trial.fault), condition.noise), []).append(trial)
    return rows


def _rate(values) -> str:
    return f"{np.mean(values):.0%}" if len(values) else ""


def _detection_table(rows) -> list[str]:
    lines = ["| true fault | sigma | trials | detected | median delay | 90% delay | isolated | "
             "false alarms |", "|---|---|---|---|---|---|---|---|"]
    for (kinds, sigma), trials in sorted(rows.items(), key=lambda item: (item[0][1],
                                                                          item[0][0])):
        told = [t.diagnosis for t in trials]
        delays = [d["detection_delay_steps"] for d in told if d["detection_delay_steps"] != ""]
        detected = [d["detection_step"] != "" for d in told] if kinds != "none" else []
        lines.append(
            f"| {kinds} | {sigma:g} | {len(trials)} | {_rate(detected) or '-'} | "
            + (f"{np.median(delays):g} | {np.percentile(delays, 90):g}" if delays else "- | -")
            + f" | {_rate([d['isolated'] for d in told])} | "
            f"{sum(d['false_alarm'] for d in told)} of {len(told)} |")
    return lines + [""]


def _confusion_figure(path: Path, rows) -> None:
    """True kinds against the last diagnosis's kinds, one panel per noise level."""
    sigmas = sorted({sigma for _, sigma in rows})
    truths = sorted({kinds for kinds, _ in rows}, key=lambda k: (k != "none", k))
    told = sorted({kinds_of(t.diagnosed or "none") for trials in rows.values()
                   for t in trials}, key=lambda k: (k != "none", k))
    fig, axes = plt.subplots(1, len(sigmas), figsize=(1.2 + 0.9 * len(told) * len(sigmas),
                                                      1.0 + 0.45 * len(truths)), squeeze=False)
    for ax, sigma in zip(axes[0], sigmas):
        counts = np.zeros((len(truths), len(told)))
        for (kinds, at), trials in rows.items():
            if at == sigma:
                for t in trials:
                    counts[truths.index(kinds), told.index(kinds_of(t.diagnosed or "none"))] += 1
        shares = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
        ax.imshow(shares, cmap="Blues", vmin=0, vmax=1, aspect="auto")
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _threshold_trade_off(directory: Path, pairs) -> dict:
    """{sigma: [(threshold, median detection delay, false-alarm share)]}: our diagnoser
    replayed over the recorded inputs of the first diagnoser condition at each noise level
    (open loop: the trials were flown with the threshold they were run at)."""
    from c130_bringup.bags.reader import Bag
    from c130_bringup.bags.trials import recorded_inputs
    from c130_ftc_controllers.diagnoser import Diagnoser, DiagnoserConfig
    chosen = {}
    for condition, _ in pairs:
        if condition.diagnosis == "diagnoser" and condition.noise_mode == "sensor":
            chosen.setdefault(condition.noise, condition)
    curves = {}
    for sigma, condition in sorted(chosen.items()):
        inputs = {}
        for bag_dir in sorted((directory / condition.name).glob("bag*")):
            inputs.update(recorded_inputs(Bag(bag_dir)))
        trials = [t for t in condition.trials if t.trial in inputs]
        curve = []
        for threshold in TRADE_OFF_THRESHOLDS:
            found = []
            for trial in trials:
                core = Diagnoser(DiagnoserConfig(threshold=threshold, sensor_noise_sigma=sigma))
                told = [(core.told.decided_step, core.told.scenario)]
                for k, (z, valves) in enumerate(zip(*inputs[trial.trial])):
                    said = core.observe(z, valves, k)
                    told.append((said.decided_step, said.scenario))
                found.append(metrics.diagnosis_metrics(faults.parse(trial.fault), told))
            delays = [d["detection_delay_steps"] for d in found
                      if d["detection_delay_steps"] != "" and d["detection_delay_steps"] >= 0]
            curve.append((threshold, float(np.median(delays)) if delays else float("nan"),
                          float(np.mean([d["false_alarm"] for d in found]))))
        curves[sigma] = curve
    return curves


def _trade_off_figure(path: Path, curves: dict) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _outcome_table(pairs) -> list[str]:
    """Each arm's mean maximum imbalance with no diagnosis, the diagnoser and the oracle, on
    the trials counted in all three (one refused, say, is left out of the others too)."""
    found = {}
    for condition, _ in pairs:
        if condition.noise_mode != "sensor" or condition.detection_delay \
                or condition.diagnosed_fault != -1:
            continue
        found.setdefault((arm_label(condition), condition.noise), {}).setdefault(
            condition.diagnosis, condition)
    lines = ["| controller | sigma | trials | no diagnosis | diagnoser | oracle | "
             "diagnoser / oracle |", "|---|---|---|---|---|---|---|"]
    for (label, sigma), arms in sorted(found.items(), key=lambda item: (item[0][1], item[0][0])):
        if "diagnoser" not in arms:
            continue
        common = set.intersection(*({t.trial for t in c.counted()} for c in arms.values()))
        means = {}
        for name in ("none", "diagnoser", "oracle"):
            if name in arms:
                values = [t.max_imbalance for t in arms[name].counted() if t.trial in common]
                means[name] = metrics.mean_ci95(values)
        cells = [f"{m[0]:.1f} [{m[1]:.1f}, {m[2]:.1f}]" if (m := means.get(name)) else ""
                 for name in ("none", "diagnoser", "oracle")]
        ratio = (f"{means['diagnoser'][0] / means['oracle'][0]:.2f}"
                 if "oracle" in means and means["oracle"][0] > 0 else "")
        lines.append(f"| {label} | {sigma:g} | {len(common)} | " + " | ".join(cells)
                     + f" | {ratio} |")
    return lines + [""]


def _isolability_lines() -> list[str]:
    from c130_ftc_controllers import isolability
    rows = isolability.by_kind(isolability.table())
    policies = list(isolability.POLICIES)
    lines = ["**What the sensors can tell apart** (from the model, noiseless, every fault from "
             "the start: the first step at which it changes a measurement, over its six "
             "components, under three ways of flying the valves; `isolability.py`)", "",
             "| fault | " + " | ".join(policies) + " | reads the same as, always |",
             "|---|" + "---|" * (len(policies) + 1)]
    for kind, steps, same in rows:
        lines.append(f"| {kind} | " + " | ".join(steps[p] for p in policies)
                     + f" | {same or '-'} |")
    return lines + [""]


def _diagnosis_section(directory: Path, pairs) -> list[str]:
    rows = _diagnosis_rows(pairs)
    if not rows:
        return []
    lines = ["## Diagnosis", "",
             "The controllers told what a diagnoser finds in the data (`diagnosis: diagnoser`), "
             "beside the oracle (the fault injector tells the truth) and no diagnosis at all. "
             "Per trial, with the diagnostic competitions' definitions: detected (a fault "
             "named, in a faulty trial), the delay from the true onset to the first fault "
             "named (steps), isolated (the last diagnosis names the true kinds and "
             "components), false alarms (a fault named in a fault-free trial or before the "
             "onset).", ""] + _isolability_lines()
    lines += ["**The diagnoser, per true fault and noise**", ""] + _detection_table(rows)
    _confusion_figure(directory / "fig_confusion.png", rows)
    lines += ["![confusion](fig_confusion.png)", ""]
    curves = _threshold_trade_off(directory, pairs)
    if curves:
        _trade_off_figure(directory / "fig_threshold.png", curves)
        lines += ["![threshold](fig_threshold.png)", "",
                  "The trade-off is the diagnoser replayed at each threshold over the recorded "
                  "measurements of one diagnoser condition per noise level (open loop).", ""]
    lines += ["**What each controller makes of it** (mean maximum imbalance [95% CI], on the "
              "trials all three arms counted)", ""] + _outcome_table(pairs)
    costs = [(r["diagnosis_ms"], r["diagnosis_evaluations"]) for c, r in pairs
             if c.diagnosis == "diagnoser" and r["diagnosis_ms"] != ""]
    if costs:
        ms, evaluations = np.mean(costs, axis=0)
        lines += [f"The diagnoser's decision cost: {ms:.3f} ms and {evaluations:.0f} model "
                  "evaluations a step (mean over its conditions), counted as a controller's "
                  "are.", ""]
    return lines


def write(directory: Path, conditions: list[Condition], summaries: list[dict],
          jobs: int = 1) -> dict:
    """The figures and report.md; ``jobs`` processes search the limits."""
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
    floor = Floor([t.fault for c in conditions for t in c.counted()], jobs)
    # A campaign with faults or conditions beyond the paper's opens with them; the paper's
    # sections follow, drawn from the conditions in the paper's setting.
    papers_faults = all(t.fault in PAPER_SCENARIOS for c, _ in pairs for t in c.trials)
    if not papers_faults:  # the paper's and the beyond sections are about the paper's faults
        lines += _faults_section(pairs, floor)
        pairs_of_papers_faults = []
    else:
        lines += _beyond(directory, pairs, floor)
        pairs_of_papers_faults = pairs
    noise, density = noise_sweep(pairs_of_papers_faults), density_sweep(pairs_of_papers_faults)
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
        [(c, r) for c, r in pairs_of_papers_faults if c.noise == 0.05 and c.paper_setting and (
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
    lines += _diagnosis_section(directory, pairs)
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
