"""What the diagnoser finds of faults that grow in the closed loop (issue 31, item 3).

The issue's targets: "with the diagnoser at sigma 0.02: every growing leak and pump fault
detected before it reaches half its magnitude, no false alarm in 30 fault-free trials".

Every trial is MPC on the estimator's levels, as ``diagnoser_cases.trial`` runs it (a
campaign's in-process trial), at sensor noise 0.02 (or ``--sigma``):

- growing leaks (F=8) and pumps that fail over the ramp (``pump_degraded c=0``) on each
  tank, ramps 5, 10 and 20 from onset 0, plant seeds ``--seeds``: detected (a fault named),
  the first named on the right tank, the fraction of its full magnitude it had grown to
  when first named (``detection_fraction``), detected before half, the growth rate of the
  first right diagnosis against the true one, the magnitude error at the trial's end, and
  the maximum imbalance told by the diagnoser, by the oracle and by nobody;
- fault-free trials (``--free`` of them): false alarms;
- the true ramp's own evidence after the last measurement before it is half grown (the
  best a test at the threshold could do);
- abrupt leaks and pump failures on each tank: whether the diagnoser's announcements are
  those of the bank without faults that grow (``growing_faults`` false), trial for trial.

    source ros2_ws/setup.bash && python bench/diagnoser_wear.py [--seeds 2] [--free 30]

The last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from c130_fuel_sim import faults, metrics, model
from c130_ftc_controllers import diagnoser
from c130_ftc_controllers.diagnoser import Diagnoser, DiagnoserConfig

sys.path.insert(0, str(Path(__file__).parent))
from diagnoser_cases import announced, trial  # noqa: E402

RAMPS = (5.0, 10.0, 20.0)


def growing(kind: str, sigma: float, numbers: tuple[int, ...]) -> dict:
    rows = []
    for ramp in RAMPS:
        for tank in model.TANKS:
            text = (f"leak {tank} ramp={ramp:g}" if kind == "leak"
                    else f"pump_degraded {tank} c=0 ramp={ramp:g}")
            truth = faults.parse(text)
            true_rate = faults.growth_rate(truth.faults[0])
            for number in numbers:
                run = trial(truth, sigma, number)
                end = len(run.true_levels) - 1.0
                found = metrics.diagnosis_metrics(
                    truth, [(d.decided_step, d.scenario) for d in run.diagnoses], 1.0, end)
                said = announced(run)
                right = next(((k, s) for k, s in said if any(
                    (f.kind, f.component) == (kind, tank) for f in s.faults)), None)
                rate = None
                if right is not None:
                    fault = next(f for f in right[1].faults if (f.kind, f.component) == (kind, tank))
                    rate = faults.growth_rate(fault)
                imbalance = {arm: metrics.max_imbalance(metrics.imbalance_series(
                    (run if arm == "diagnoser" else trial(truth, sigma, number, arm)).true_levels))
                    for arm in ("diagnoser", "oracle", "none")}
                rows.append({
                    "truth": text, "trial": number, "first": [str(s) for _, s in said[:1]],
                    "first_step": said[0][0] if said else None,
                    "first_right": bool(said) and any(
                        (f.kind, f.component) == (kind, tank) for f in said[0][1].faults),
                    "detection_fraction": found["detection_fraction"],
                    "right_step": right[0] if right else None,
                    "right_fraction": faults.growth(truth.faults[0], right[0]) if right else None,
                    "rate": rate, "true_rate": true_rate,
                    "last": str(said[-1][1]) if said else "none",
                    "isolated": found["isolated"], "magnitude_error": found["magnitude_error"],
                    **{f"max_imbalance_{arm}": v for arm, v in imbalance.items()}})
    fractions = [r["detection_fraction"] for r in rows if r["detection_fraction"] != ""]
    right = [r["right_fraction"] for r in rows if r["right_fraction"] is not None]
    rates = [r["rate"] / r["true_rate"] for r in rows if r["rate"]]
    errors = [r["magnitude_error"] for r in rows if r["magnitude_error"] != ""]
    return {
        "trials": len(rows), "detected": len(fractions),
        "detected_before_half": sum(f < 0.5 for f in fractions),
        "first_named_right_tank": sum(r["first_right"] for r in rows),
        "right_tank_before_half": sum(f < 0.5 for f in right),
        "detection_fraction_mean": float(np.mean(fractions)) if fractions else None,
        "detection_fraction_max": float(np.max(fractions)) if fractions else None,
        "rate_ratio_median": float(np.median(rates)) if rates else None,
        "rate_within_factor_2": sum(0.5 <= q <= 2.0 for q in rates),
        "isolated": sum(r["isolated"] for r in rows),
        "magnitude_error_mean": float(np.mean(errors)) if errors else None,
        **{f"max_imbalance_{arm}": float(np.mean([r[f"max_imbalance_{arm}"] for r in rows]))
           for arm in ("diagnoser", "oracle", "none")},
        "by_ramp": {f"{ramp:g}": {
            "detected_before_half": sum(r["detection_fraction"] != "" and
                                        r["detection_fraction"] < 0.5 for r in rows
                                        if r["truth"].endswith(f"ramp={ramp:g}")),
            "detection_fraction_mean": float(np.mean([
                r["detection_fraction"] for r in rows if r["truth"].endswith(f"ramp={ramp:g}")
                and r["detection_fraction"] != ""] or [np.nan]))} for ramp in RAMPS},
        "rows": rows}


def evidence_before_half(sigma: float, numbers: tuple[int, ...]) -> dict:
    """The best a test at the diagnoser's threshold could do on growing leaks: the true
    ramp's own evidence (its CUSUM against no fault, in nats, in a bank that announces
    nothing, from its best onset) after the last measurement before the leak is half
    grown, under the valves each diagnosed trial applied; the growing leaks are F=8 over
    5, 10 and 20, whose rates are on the bank's grid."""
    found = {}
    for ramp in RAMPS:
        last = int(np.ceil(ramp / 2)) - 1  # phi(step) < 0.5
        values = []
        for tank in model.TANKS:
            truth = faults.parse(f"leak {tank} ramp={ramp:g}")
            rate = faults.growth_rate(truth.faults[0])
            for number in numbers:
                run = trial(truth, sigma, number)
                core = Diagnoser(DiagnoserConfig(sensor_noise_sigma=sigma,
                                                 threshold=float("inf")))
                row = core.hypotheses.index((diagnoser.growing("leak", tank, rate),))
                for k in range(last + 1):
                    core.observe(run.measured_levels[k],
                                 run.valves[k - 1] if k else np.zeros(6), k)
                values.append(float(core.cusum[row]))
        found[f"{ramp:g}"] = {"last_step_before_half": last,
                              "evidence_median": float(np.median(values)),
                              "evidence_max": float(np.max(values)),
                              "over_threshold": int(sum(v >= 12.0 for v in values)),
                              "trials": len(values)}
    return found


def abrupt_unchanged(sigma: float, numbers: tuple[int, ...]) -> dict:
    """Abrupt leaks and pump failures: the announcements with and without the faults that
    grow in the bank."""
    same, differ = 0, []
    for text in [f"leak {t}" for t in model.TANKS] + [f"pump_failure {t}" for t in model.TANKS]:
        truth = faults.parse(text)
        for number in numbers:
            on = [(k, str(s)) for k, s in announced(trial(truth, sigma, number))]
            off = [(k, str(s)) for k, s in announced(trial(truth, sigma, number, growing_faults=False))]
            if on == off:
                same += 1
            else:
                differ.append({"truth": text, "trial": number, "growing": on[:3],
                               "abrupt_only": off[:3]})
    return {"trials": same + len(differ), "same": same, "differ": differ}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sigma", type=float, default=0.02)
    parser.add_argument("--seeds", type=int, default=2, help="plant seeds per growing fault")
    parser.add_argument("--free", type=int, default=30, help="fault-free trials")
    args = parser.parse_args(argv)
    numbers = tuple(range(args.seeds))
    found = {"sigma": args.sigma}
    for kind in ("leak", "pump_degraded"):
        found[kind] = growing(kind, args.sigma, numbers)
        print(kind, {k: v for k, v in found[kind].items() if k != "rows"}, flush=True)
    alarms = []
    for number in range(args.free):
        said = announced(trial(faults.NO_FAULT, args.sigma, number))
        if said:
            alarms.append({"trial": number, "first": [k for k, _ in said[:1]],
                           "said": str(said[0][1])})
    found["fault_free"] = {"trials": args.free, "false_alarms": len(alarms), "alarms": alarms}
    print("fault_free", found["fault_free"], flush=True)
    found["evidence_before_half"] = evidence_before_half(args.sigma, numbers)
    print("evidence_before_half", found["evidence_before_half"], flush=True)
    found["abrupt"] = abrupt_unchanged(args.sigma, numbers)
    print("abrupt", {k: v for k, v in found["abrupt"].items()}, flush=True)
    print(json.dumps(found))
    return 0


if __name__ == "__main__":
    sys.exit(main())
