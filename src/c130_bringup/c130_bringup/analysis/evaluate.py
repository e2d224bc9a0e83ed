"""Evaluate a campaign from its bags: ``trials.csv``, ``summary.csv``, ``scoreboard.csv``,
the paper's figures and ``report.md``, written into the campaign directory.

    ros2 run c130_bringup evaluate runs/paper [more campaign directories ...]

The numbers come from ``<DIR>/<condition>/bag`` alone: the condition from the bag's own
metadata, the trials from /trial/events, the metrics from the true levels
(/fuel/true_levels), the cost of each decision from /controller/decisions. What the
campaign plans (``campaign.json``) and how its graph saw each trial (``condition.json``)
say what is missing and why a trial is left out; a condition directory the campaign no
longer plans (an earlier config's) is left out and named. Nothing is dropped silently: every
trial is a row of ``trials.csv``, and one the summary does not count says why.

It refuses to put together what was not run together: bags of one condition with
different identities, or conditions run with different seeds, faults or code versions.
Exit code 1 when a directory could not be evaluated or its report lists missing or
incomplete conditions (the report is written all the same).
"""
from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from c130_bringup.analysis.evaluation import evaluation
from c130_bringup.analysis.reading import EvaluationError, read_campaign
from c130_bringup.analysis.scoreboard import COLUMNS as SCOREBOARD_COLUMNS
from c130_bringup.analysis.summary import (
    SUMMARY_COLUMNS,
    TRIAL_COLUMNS,
    summarize,
    trial_row,
    write_csv,
)
from c130_fuel_sim import helptext


def _jobs(text: str) -> int:
    jobs = int(text)
    if jobs < 1:
        raise argparse.ArgumentTypeError(f"--jobs must be at least 1, not {jobs}")
    return jobs


def evaluate(directory: Path, jobs: int = 1) -> dict[str, Any]:
    """Read every condition of ``directory``, write the CSVs, compute the report's numbers
    (in ``jobs`` processes) and write the figures and report: what was written, with the
    counts and shortfalls ``main`` prints."""
    from c130_bringup.analysis.report import document  # matplotlib is only needed here

    conditions, leftovers = read_campaign(directory, jobs)
    write_csv(directory / "trials.csv", TRIAL_COLUMNS,
              [trial_row(t) for c in conditions for t in c.trials])
    summaries = [summarize(c) for c in conditions]
    write_csv(directory / "summary.csv", SUMMARY_COLUMNS, summaries)
    numbers = evaluation(directory, conditions, summaries, jobs, leftovers)
    write_csv(directory / "scoreboard.csv", SCOREBOARD_COLUMNS,
              [score.row() for score in numbers.scoreboard.scores])
    return {"conditions": len(conditions), "trials": numbers.trials,
            "limits_searched": numbers.limits_searched,
            "shortfalls": numbers.shortfalls, "leftovers": leftovers,
            "report": document.write(numbers)}


def _what_evaluate_reads(directory: Path) -> str:
    """What to say after 'no condition bags under DIR': what evaluate reads, and for a
    bringup's directory (DIR/bag), how to make a campaign directory of it."""
    said = ("; evaluate reads a campaign directory, DIR/<condition>/bag for each condition, "
            "as `campaign --out DIR` writes it")
    bags = [bag for bag in sorted(directory.glob("*")) if any(bag.glob("*.mcap"))]
    if bags:
        made = directory.parent / f"{directory.name}-campaign"
        said += (f". {bags[0]} is a bag of its own (a bringup's): put it in a campaign "
                 f"directory, `mkdir -p {made / directory.name} && cp -r {bags[0]} "
                 f"{made / directory.name / 'bag'}`, and evaluate {made}")
    return said


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="evaluate", description=helptext.summary(__doc__))
    parser.add_argument("directories", nargs="+", metavar="DIR", help="campaign directories")
    parser.add_argument("--jobs", type=_jobs, default=1, metavar="N",
                        help="read the conditions' bags, search the limits and replay "
                             "the diagnoser in N processes (default 1; the files written "
                             "are the same for every N)")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    status = 0
    for directory in map(Path, args.directories):
        try:
            written = evaluate(directory, args.jobs)
        except FileNotFoundError as err:
            print(f"evaluate: {err}{_what_evaluate_reads(directory)}", file=sys.stderr)
            status = 1
            continue
        except EvaluationError as err:
            print(f"evaluate: {err}", file=sys.stderr)
            status = 1
            continue
        searched = (f", {written['limits_searched']} limits searched (the packaged table "
                    "holds the packaged campaigns')") if written["limits_searched"] else ""
        print(f"evaluate: {directory}: {written['conditions']} conditions, {written['trials']} "
              f"trials{searched}; report: {written['report']}")
        if written["leftovers"]:
            print(f"evaluate: {directory}: left out, as campaign.json does not plan them: "
                  + ", ".join(written["leftovers"]), file=sys.stderr)
        if written["shortfalls"]:
            print(f"evaluate: {directory}: {len(written['shortfalls'])} conditions missing or "
                  "incomplete (listed at the top of the report)", file=sys.stderr)
            status = 1
    sys.exit(status)
