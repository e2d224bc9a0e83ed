"""The limit no controller can beat, per single leak, as CSV on stdout:

    ros2 run c130_bringup best_achievable [--faults 0 1 ...] [--beam 1024] [--dt 1.0]

``fault,max_imbalance,total_imbalance``: the lowest maximum imbalance any valve sequence
reaches on the noiseless model (exact where stderr says so), and the lowest total
imbalance the search found with it (``c130_fuel_sim.limit`` says how).

With ``--trial``, the limit of one trial for the live view: the fields of its start event
as JSON on stdin, the answer (``for_trial``) as JSON on stdout.
"""
from __future__ import annotations

import argparse
import json
import re
import sys

from c130_fuel_sim import fuel_system, limit, model

_LEAK_SCENARIO = re.compile(r"^\s*leak\s+(\w+)\s*$", re.IGNORECASE)


def leak_of(fault: str) -> int | None:
    """The single leak a trial's ``fault`` field names, as the model's fault number: the
    number itself (``2``, as the trial events carry it today), ``none``, or a scenario
    string ``leak T2``; None for a scenario the limit search cannot model (several faults,
    a pump or valve failure). The one place to teach new scenario strings to."""
    text = fault.strip()
    if text.isdigit() and 0 <= int(text) <= fuel_system.N_TANKS:
        return int(text)
    if text.lower() in ("", "none", "no leak", "nominal"):
        return 0
    found = _LEAK_SCENARIO.match(text)
    if found and found.group(1).upper() in fuel_system.TANKS:
        return fuel_system.TANKS.index(found.group(1).upper()) + 1
    return None


def for_trial(trial: dict[str, str], beam: int) -> dict:
    """The best achievable of the trial whose start event has the fields ``trial`` (its
    ``fault`` read as text), with the imbalance at each step of the valve sequence that
    reaches it; ``available`` false, with the reason, for a scenario the search cannot
    model. When faults become scenarios (``pump_failure T1 + ...``), this is what changes."""
    found = {"fault": trial.get("fault", ""), "tank": trial.get("tank", ""),
             "dt": float(trial.get("dt", 1.0)), "beam": beam}
    fault = leak_of(found["fault"])
    if fault is None:
        return {**found, "available": False,
                "reason": f"no limit search for the scenario {found['fault']!r}"}
    leak = model.Leak(fault, float(trial.get("leak_constant", model.DEFAULT_LEAK_CONSTANT)),
                      int(trial.get("onset_step", 0)))
    best = limit.search(leak, beam=beam, dt=found["dt"])
    levels = limit.replay(leak, best.actions, dt=found["dt"])
    return {**found, "available": True, "max_imbalance": best.max_imbalance,
            "total_imbalance": best.total_imbalance,
            "imbalance": [float(d) for d in model.imbalance(levels)]}


def limits(faults, beam: int = limit.DEFAULT_BEAM, dt: float = 1.0) -> dict[int, limit.Limit]:
    return {fault: limit.search(model.Leak(fault), beam, dt) for fault in faults}


def main(argv=None):
    parser = argparse.ArgumentParser(prog="best_achievable", description=__doc__.splitlines()[0])
    parser.add_argument("--faults", type=int, nargs="+", default=list(range(model.N_TANKS + 1)),
                        choices=range(model.N_TANKS + 1), metavar="FAULT",
                        help="faults 0 (none) to 6 (default: all)")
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
    print("fault,max_imbalance,total_imbalance")
    for fault, found in limits(args.faults, args.beam, args.dt).items():
        print(f"{fault},{found.max_imbalance!r},{found.total_imbalance!r}", flush=True)
        bound = limit.max_lower_bound(model.Leak(fault), dt=args.dt)
        exact = "exact" if bound >= found.max_imbalance else f"at least {bound!r}"
        print(f"best_achievable: fault {fault}: max {exact}; total from a beam of {args.beam}, "
              f"{len(found.actions)} steps", file=sys.stderr)


if __name__ == "__main__":
    main()
