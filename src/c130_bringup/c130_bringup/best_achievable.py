"""The limit no controller can beat, per single leak, as CSV on stdout:

    ros2 run c130_bringup best_achievable [--faults 0 1 ...] [--beam 1024] [--dt 1.0]

``fault,max_imbalance,total_imbalance``: the lowest maximum imbalance any valve sequence
reaches on the noiseless model (exact where stderr says so), and the lowest total
imbalance the search found with it (``c130_fuel_sim.limit`` says how).
"""
from __future__ import annotations

import argparse
import sys

from c130_fuel_sim import limit, model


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
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.beam < 1 or not args.dt > 0:
        parser.error("--beam must be >= 1 and --dt positive")
    print("fault,max_imbalance,total_imbalance")
    for fault, found in limits(args.faults, args.beam, args.dt).items():
        print(f"{fault},{found.max_imbalance!r},{found.total_imbalance!r}", flush=True)
        bound = limit.max_lower_bound(model.Leak(fault), dt=args.dt)
        exact = "exact" if bound >= found.max_imbalance else f"at least {bound!r}"
        print(f"best_achievable: fault {fault}: max {exact}; total from a beam of {args.beam}, "
              f"{len(found.actions)} steps", file=sys.stderr)
