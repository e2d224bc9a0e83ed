"""Print the limit no controller can beat, per fault scenario, as CSV on stdout.

    ros2 run c130_bringup best_achievable [--faults 0 2 "pump_failure T1" ...] [--beam 1024]

``fault,max_imbalance,total_imbalance``: the lowest maximum imbalance any valve sequence
reaches on the noiseless model (exact where stderr says so), and the lowest total
imbalance the search found with it (``c130_fuel_sim.limit`` says how). ``fault`` is the
scenario's canonical form; faults are paper numbers 0-6 or scenario strings.

With ``--trial``, the limit of one trial for the live view: the fields of its start event
as JSON on stdin, the answer (``for_trial``) as JSON on stdout.
"""
from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable, Sequence
from typing import Any

from c130_fuel_sim import faults, helptext, limit, model, protocol


def for_trial(trial: dict[str, str], beam: int) -> dict[str, Any]:
    """The best achievable of the trial whose start event has the fields ``trial`` (its
    scenario as the event writes it, an earlier version's paper fault number included),
    with the imbalance at each substep of the valve sequence that reaches it (one action a
    control period); ``available`` false, with the reason, for fields that name no
    scenario."""
    dt = float(trial.get("dt", 1.0))
    period = float(trial.get("control_period", dt)) or dt
    found = {"fault": trial.get("scenario", trial.get("fault", "")),
             "tank": trial.get("tank", ""), "dt": dt, "control_period": period, "beam": beam}
    try:
        scenario = protocol.scenario_of(trial)
    except ValueError as err:
        return {**found, "available": False, "reason": f"no scenario to search: {err}"}
    best = limit.search(scenario, beam=beam, dt=dt, control_period=period)
    levels = limit.replay(scenario, best.actions, dt=dt, control_period=period)
    return {**found, "fault": str(scenario), "available": True,
            "max_imbalance": best.max_imbalance, "total_imbalance": best.total_imbalance,
            "imbalance": [float(d) for d in model.imbalance(levels)]}


def limits(scenarios: Iterable[str | int | faults.Scenario], beam: int = limit.DEFAULT_BEAM,
           dt: float = 1.0) -> dict[str, limit.Limit]:
    """The limit of each scenario (anything ``faults.parse`` takes), by canonical form."""
    return {str(s): limit.search(s, beam, dt) for s in map(faults.parse, scenarios)}


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="best_achievable", description=helptext.summary(__doc__))
    parser.add_argument("--faults", nargs="+", default=[str(n) for n in range(7)],
                        metavar="FAULT", help="paper fault numbers 0 (none) to 6, or scenario "
                        "strings such as 'pump_failure T1' (default: 0-6)")
    parser.add_argument("--beam", type=int, default=limit.DEFAULT_BEAM,
                        help=f"states kept per step (default {limit.DEFAULT_BEAM})")
    parser.add_argument("--dt", type=float, default=1.0, help="step duration (default 1.0)")
    parser.add_argument("--trial", action="store_true", help="one trial's limit: its start "
                        "event's fields as JSON on stdin, the answer as JSON on stdout")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.trial:
        print(json.dumps(for_trial(json.load(sys.stdin), args.beam)))
        return
    if args.beam < 1 or not args.dt > 0:
        parser.error("--beam must be >= 1 and --dt positive")
    try:
        scenarios = [faults.parse(text) for text in args.faults]
    except faults.FaultError as err:
        parser.error(f"--faults: {err}")
    print("fault,max_imbalance,total_imbalance")
    for scenario, found in limits(scenarios, args.beam, args.dt).items():
        print(f"{scenario},{found.max_imbalance!r},{found.total_imbalance!r}", flush=True)
        bound = limit.max_lower_bound(scenario, dt=args.dt)
        exact = "exact" if bound >= found.max_imbalance else f"at least {bound!r}"
        print(f"best_achievable: {scenario}: max {exact}; total from a beam of {args.beam}, "
              f"{len(found.actions)} steps", file=sys.stderr)


if __name__ == "__main__":
    main()
