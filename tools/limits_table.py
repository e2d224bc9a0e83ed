#!/usr/bin/env python3
"""Write the packaged table of limits: every scenario and time the packaged campaigns
(src/c130_bringup/config/*.yaml) plan, searched (c130_bringup.analysis.limits).

    source ros2_ws/setup.bash && python tools/limits_table.py [--jobs N] [--check]

An evaluation takes a limit from the table while the table is of the code that runs, and
searches it otherwise: a change to the model or the search makes the table another
code's until this writes it again (about 15 minutes on two cores; limits already in a
table of this code are kept). With ``--check`` it searches nothing and exits 1 when the
table is stale (``tests/test_limits_table.py`` runs the same check). The code is imported
from the installed workspace: build before writing.
"""
from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from c130_bringup.analysis import limits
from c130_bringup.experiment.config import load_campaign

ROOT = Path(__file__).resolve().parent.parent
TABLE = ROOT / "src" / "c130_bringup" / "c130_bringup" / "analysis" / "data" / "limits.json"
CAMPAIGNS = sorted((ROOT / "src" / "c130_bringup" / "config").glob("*.yaml"))


def planned() -> set[limits.Where]:
    return set().union(*(limits.planned_wheres(load_campaign(path)) for path in CAMPAIGNS))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="limits_table", description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 when the table is stale")
    parser.add_argument("--jobs", type=int, default=2, help="searches side by side")
    parser.add_argument("--table", type=Path, default=TABLE, help="the table's file")
    args = parser.parse_args(argv)
    wheres = planned()
    if args.check:
        reasons = limits.staleness(wheres, args.table)
        for reason in reasons:
            print(f"{args.table}: {reason}: run python tools/limits_table.py "
                  "(in the sourced workspace)", file=sys.stderr)
        return 1 if reasons else 0
    digest, kept = limits.read_table(args.table)
    kept = {w: e for w, e in kept.items() if w in wheres and digest == limits.code_digest()}
    missing = sorted(wheres - set(kept))
    print(f"{len(wheres)} limits: {len(kept)} kept, {len(missing)} to search", flush=True)
    with ProcessPoolExecutor(args.jobs) as pool:
        for i, (where, entry) in enumerate(zip(missing, pool.map(limits.searched, missing))):
            kept[where] = entry
            print(f"[{i + 1}/{len(missing)}] {where}: {entry[0].max_imbalance:.4f}", flush=True)
    args.table.parent.mkdir(parents=True, exist_ok=True)
    args.table.write_text(limits.table_json(kept))
    print(f"wrote {args.table}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
