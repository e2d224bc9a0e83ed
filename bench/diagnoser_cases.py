"""What the diagnoser finds in the closed loop, on the cases where it was found wanting: biased sensors, leaks at sensor noise 0.05, and fault-free trials.

Every trial is MPC on the estimator's levels, with the estimator and the diagnoser
configured as a campaign's in-process trial configures them (the condition's sensor
noise, every other parameter at its default; the controller seeded with the campaign
seed 2018, the plant with 2018 plus the trial's number), through the one in-process
harness ``closed_loop.simulate``:

- biased sensors: each tank, b = +10 and -10, at sigma 0 (onsets 0 and 4, one trial each)
  and at sigma 0.02 (onsets 4 and 8, two plant seeds): how many are isolated (the last
  diagnosis names the biased sensor and nothing else), and the bias it estimates;
- leaks from step 0 in each tank at sigma 0.05 (five plant seeds, or ``--leak-seeds``):
  the mean maximum and total imbalance told by the diagnoser, by the oracle on time and
  told 1, 2 and 3 steps late, and by nobody (the diagnoser's paired against nobody's); the
  leaks it isolated, the first announcements that named another fault, the trials in which
  it named a fault that is not there, and a second fault (after the right leak or after a
  wrong diagnosis); the evidence for the true leak (its log-likelihood ratio against no fault, in nats,
  after the measurements of steps 1, 2 and 3) against the diagnoser's threshold; and what
  lower thresholds (4 and 8 nats) would give, and cost in false alarms (30 fault-free
  trials);
- fault-free trials at sigma 0, 0.02 and 0.05 (ten plant seeds each): false alarms;
- the diagnoser's decision time and model evaluations a step over all of them.

    source ros2_ws/setup.bash && python bench/diagnoser_cases.py [--leak-seeds 5]

The last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from c130_fuel_sim import faults, metrics, model, parameters, protocol
from c130_fuel_sim.plant import NoiseSpec
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import ClosedLoopRun, simulate
from c130_ftc_controllers.diagnoser import DIAGNOSER, Diagnoser, DiagnoserConfig
from c130_ftc_controllers.estimator import ESTIMATOR, EstimatorConfig, LevelEstimator

#: The campaign seed: the controller's, and the first plant's (a trial adds its number).
SEED = 2018


def trial(scenario: faults.Scenario, sigma: float, number: int, diagnosis: str = "diagnoser",
          detection_delay: int = 0, threshold: float | None = None,
          **diagnoser_values) -> ClosedLoopRun:
    """Trial ``number`` of MPC + estimator on ``scenario``, told by ``diagnosis``
    (``diagnoser``, ``oracle`` or ``none``), as a campaign's in-process trial runs it;
    ``diagnoser_values``: the diagnoser's other parameters (``growing_faults``)."""
    estimator = LevelEstimator(EstimatorConfig.from_values(parameters.resolve(
        ESTIMATOR, {"sensor_noise_sigma": sigma, "process_noise_sigma": 0.0}), 1.0))
    controller = registry.build("mpc", seed=SEED, noise_sigma=sigma, noise_mode="sensor",
                                dt=1.0, measurement_topic=protocol.ESTIMATED_LEVELS)
    diagnoser = None
    if diagnosis == "diagnoser":
        values = parameters.resolve(DIAGNOSER, {"sensor_noise_sigma": sigma}
                                    | ({} if threshold is None else {"threshold": threshold})
                                    | diagnoser_values)
        diagnoser = Diagnoser(DiagnoserConfig.from_values(values, 1.0))
    return simulate(controller, scenario, NoiseSpec(sigma), SEED + number, SEED, 1.0,
                    detection_delay, "none" if diagnosis == "none" else -1, estimator,
                    diagnoser)


def announced(run: ClosedLoopRun) -> list[tuple[int, faults.Scenario]]:
    """The diagnoser's announcements: (decided step, scenario)."""
    return [(d.decided_step, d.scenario) for d in run.diagnoses if d.changed]


def verdict(truth: faults.Scenario, run: ClosedLoopRun) -> dict:
    return metrics.diagnosis_metrics(truth, [(d.decided_step, d.scenario)
                                             for d in run.diagnoses])


def costs(runs: list[ClosedLoopRun]) -> tuple[float, float]:
    """Mean decision ms and model evaluations a step of the diagnoser in ``runs``."""
    told = [d for run in runs for d in run.diagnoses if d.decided_step >= 0]
    return (float(np.mean([d.decision_ms for d in told])),
            float(np.mean([d.model_evaluations for d in told])))


def biases(sigma: float, onsets: tuple[int, ...], numbers: tuple[int, ...], runs: list) -> dict:
    """Biased sensors of each sign on each tank: isolated, and the bias estimated."""
    isolated, errors, failed = 0, [], []
    for number in numbers:
        for b in (10.0, -10.0):
            for onset in onsets:
                for tank in model.TANKS:
                    truth = faults.parse(f"sensor_bias {tank} b={b:g} onset={onset}")
                    run = trial(truth, sigma, number)
                    runs.append(run)
                    found = verdict(truth, run)
                    isolated += found["isolated"]
                    if found["isolated"]:
                        errors.append(found["magnitude_error"])
                    else:
                        failed.append(f"{truth} (trial {number}): "
                                      + ", ".join(f"{k}: {s}" for k, s in announced(run)[:3]))
    return {"trials": len(numbers) * 2 * len(onsets) * 6, "isolated": isolated,
            "bias_error_mean": float(np.mean(errors)) if errors else None, "failed": failed}


def leaks(sigma: float, numbers: tuple[int, ...], runs: list, threshold: float) -> dict:
    """Leaks from step 0: the imbalance under each way of being told, what the diagnoser
    named beyond the truth, and the true leak's evidence after steps 1-3."""
    arms = {"diagnoser": ("diagnoser", 0), "oracle": ("oracle", 0),
            **{f"oracle_late_{d}": ("oracle", d) for d in (1, 2, 3)}, "none": ("none", 0)}
    imbalance = {arm: [] for arm in arms}
    total = {arm: [] for arm in arms}
    spurious, decided, evidence = [], [], []
    isolated = first_wrong = 0
    second = {"after_the_right_leak": 0, "after_a_wrong_diagnosis": 0}
    for number in numbers:
        for tank in model.TANKS:
            truth = faults.parse(f"leak {tank}")
            for arm, (diagnosis, delay) in arms.items():
                run = trial(truth, sigma, number, diagnosis, delay)
                series = metrics.imbalance_series(run.true_levels)
                imbalance[arm].append(metrics.max_imbalance(series))
                total[arm].append(metrics.total_imbalance(series))
                if arm != "diagnoser":
                    continue
                runs.append(run)
                said = announced(run)
                decided.append(said[0][0] if said else None)
                isolated += verdict(truth, run)["isolated"]
                first_wrong += bool(said) and [(f.kind, f.component)
                                               for f in said[0][1].faults] != [("leak", tank)]
                singles = [s for _, s in said[:next(
                    (j for j, (_, s) in enumerate(said) if len(s.faults) > 1), len(said))]]
                if len(singles) < len(said):  # a second fault named, after these
                    right = bool(singles) and singles[-1].known_at(10**6) == truth
                    second["after_the_right_leak" if right else "after_a_wrong_diagnosis"] += 1
                extra = sorted({f"{f.kind} {f.component}" for _, s in said for f in s.faults
                                if (f.kind, f.component) != ("leak", tank)})
                if extra:
                    spurious.append(f"{truth} (trial {number}): {', '.join(extra)}")
                evidence.append(_evidence(truth, run, sigma))
    first = [k for k in decided if k is not None]
    evidence = np.array(evidence)
    paired = np.array(imbalance["diagnoser"]) - np.array(imbalance["none"])
    half = 1.96 * paired.std(ddof=1) / np.sqrt(len(paired))
    return {"trials": len(numbers) * 6, "isolated": isolated,
            "first_announcement_wrong": first_wrong, "second_fault_named": second,
            "max_imbalance_diagnoser_minus_none": [float(paired.mean() - half),
                                                   float(paired.mean()),
                                                   float(paired.mean() + half)],
            **{f"max_imbalance_{arm}": float(np.mean(v)) for arm, v in imbalance.items()},
            **{f"total_imbalance_{arm}": float(np.mean(v)) for arm, v in total.items()},
            "first_decided_step": {str(k): first.count(k) for k in sorted(set(first))},
            "spurious": spurious,
            **{f"evidence_step{k}_median": float(np.median(evidence[:, k - 1]))
               for k in (1, 2, 3)},
            **{f"evidence_step{k}_over_threshold": int((evidence[:, k - 1] >= threshold).sum())
               for k in (1, 2, 3)}}


def _evidence(truth: faults.Scenario, run: ClosedLoopRun, sigma: float) -> list[float]:
    """The true leak's log-likelihood ratio against no fault after the measurements of
    steps 1, 2 and 3 of ``run`` (its CUSUM in a bank that announces nothing), under the
    valves the run applied: the best a test of that one hypothesis could have."""
    core = Diagnoser(DiagnoserConfig(sensor_noise_sigma=sigma, threshold=float("inf")))
    row = core.hypotheses.index(truth.faults)
    found = []
    for k in range(4):
        core.observe(run.measured_levels[k], run.valves[k - 1] if k else np.zeros(6), k)
        if k:
            found.append(float(core.cusum[row]))
    return found


def lower_thresholds(sigma: float, thresholds: tuple[float, ...], leak_numbers: tuple[int, ...],
                     free_numbers: tuple[int, ...]) -> dict:
    """What deciding sooner would cost: at each threshold, the leaks' mean maximum
    imbalance and first announcements, and the false alarms in fault-free trials."""
    found = {}
    for threshold in thresholds:
        imbalance, first = [], []
        for number in leak_numbers:
            for tank in model.TANKS:
                run = trial(faults.parse(f"leak {tank}"), sigma, number, threshold=threshold)
                imbalance.append(metrics.max_imbalance(metrics.imbalance_series(run.true_levels)))
                said = announced(run)
                first.append(said[0][0] if said else None)
        alarms = sum(verdict(faults.NO_FAULT, trial(faults.NO_FAULT, sigma, number,
                                                    threshold=threshold))["false_alarm"]
                     for number in free_numbers)
        decided = [k for k in first if k is not None]
        found[f"{threshold:g}"] = {
            "max_imbalance": float(np.mean(imbalance)),
            "first_decided_step": {str(k): decided.count(k) for k in sorted(set(decided))},
            "false_alarms": alarms, "fault_free_trials": len(free_numbers)}
    return found


def fault_free(sigma: float, numbers: tuple[int, ...], runs: list) -> int:
    alarms = 0
    for number in numbers:
        run = trial(faults.NO_FAULT, sigma, number)
        runs.append(run)
        alarms += verdict(faults.NO_FAULT, run)["false_alarm"]
    return alarms


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--leak-seeds", type=int, default=5, help="plant seeds of the leaks")
    args = parser.parse_args(argv)
    runs: list[ClosedLoopRun] = []
    threshold = parameters.resolve(DIAGNOSER, {})["threshold"]
    figures = {"bias_sigma0": biases(0.0, (0, 4), (0,), runs),
               "bias_sigma0.02": biases(0.02, (4, 8), (0, 1), runs),
               "leak_sigma0.05": leaks(0.05, tuple(range(args.leak_seeds)), runs, threshold),
               **{f"false_alarms_sigma{s:g}": fault_free(s, tuple(range(10)), runs)
                  for s in (0.0, 0.02, 0.05)}}
    figures["decision_ms_mean"], figures["model_evaluations_per_step"] = costs(runs)
    figures["leak_sigma0.05_sooner"] = lower_thresholds(
        0.05, (4.0, 8.0), tuple(range(args.leak_seeds)), tuple(range(30)))
    for name in ("bias_sigma0", "bias_sigma0.02"):
        found = figures[name]
        print(f"{name}: {found['isolated']} of {found['trials']} isolated, bias error "
              f"{found['bias_error_mean'] or 0:.3f} (relative, mean over the isolated)")
        for line in found["failed"]:
            print(f"  not isolated: {line}")
    found = figures["leak_sigma0.05"]
    print(f"leaks from step 0 at sigma 0.05, {found['trials']} trials, mean maximum (total) "
          "imbalance: " + ", ".join(
              f"{arm} {found[f'max_imbalance_{arm}']:.2f} ({found[f'total_imbalance_{arm}']:.1f})"
              for arm in ("diagnoser", "oracle", "oracle_late_1", "oracle_late_2",
                          "oracle_late_3", "none")))
    low, mean, high = found["max_imbalance_diagnoser_minus_none"]
    print(f"  diagnoser minus none, paired: {mean:.2f} (95% interval {low:.2f} to {high:.2f}); "
          f"isolated {found['isolated']}; the first announcement not the leak in "
          f"{found['first_announcement_wrong']} (another kind or tank)")
    print(f"  first announcement at step (count): {found['first_decided_step']}; "
          f"a fault that is not there named in {len(found['spurious'])}; a second fault "
          f"named after the right leak in {found['second_fault_named']['after_the_right_leak']}"
          f", after a wrong diagnosis in {found['second_fault_named']['after_a_wrong_diagnosis']}")
    for line in found["spurious"]:
        print(f"  named beyond the leak: {line}")
    print("  the true leak's evidence (nats; threshold {:g}) after step 1, 2, 3: median "
          "{:.1f}, {:.1f}, {:.1f}; over the threshold in {}, {}, {} trials".format(
              threshold, *(found[f"evidence_step{k}_median"] for k in (1, 2, 3)),
              *(found[f"evidence_step{k}_over_threshold"] for k in (1, 2, 3))))
    for threshold, sooner in figures["leak_sigma0.05_sooner"].items():
        print(f"  at threshold {threshold}: mean maximum imbalance {sooner['max_imbalance']:.2f}, "
              f"first announcement at step (count) {sooner['first_decided_step']}, false "
              f"alarms in {sooner['false_alarms']} of {sooner['fault_free_trials']} fault-free "
              "trials")
    print("false alarms in 10 fault-free trials at sigma 0, 0.02, 0.05: " + ", ".join(
        str(figures[f"false_alarms_sigma{s:g}"]) for s in (0.0, 0.02, 0.05)))
    print(f"diagnoser decision: {figures['decision_ms_mean']:.3f} ms and "
          f"{figures['model_evaluations_per_step']:.0f} model evaluations a step")
    print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
