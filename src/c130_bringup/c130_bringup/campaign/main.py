"""Run an experiment through the DDS graph (or in-process): one persistent graph per
job, serving its conditions one after another (``Graph.switch``), trials restarted
through the reset services, ``--jobs`` conditions in parallel on distinct domains.

    ros2 run c130_bringup campaign --config paper.yaml --out runs/paper [--jobs 2]
        [--transport dds|in-process]

``--transport in-process`` runs the same trials without the middleware, one process per
job, and writes the same bags (``in_process_campaign``): for sweeps whose questions do not
need DDS (timing, deadlines, dying nodes, nodes of your own do).

Every trial is recorded (``DIR/<condition>/bag``). A re-run with the same ``--out``
resumes: a condition is kept only when it finished and its identity (every resolved
parameter of every node, the seeds, trials, faults and fault draw, the project's version)
is unchanged; any other is run again from scratch, and a line says why. A condition whose
graph fails is reported and the campaign goes on; the exit code is 1 if any condition
failed. A node that dies is started again and the trial it died in runs again
(``condition.json``: ``restarts``, ``reruns``). ``DIR/campaign.json`` lists the planned conditions (written first) and what each
did (written last); SIGINT and SIGTERM stop every node before the campaign exits.
Under each condition's line at the end, every line its nodes logged at level ERROR while
it ran, after the log's path (``condition.json``: ``log_errors``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from c130_bringup.campaign.runner import run_campaign, summary_line
from c130_bringup.experiment.conditions import TRANSPORTS
from c130_bringup.experiment.config import ConfigError, load_campaign
from c130_bringup.graph.processes import sigterm_as_interrupt
from c130_fuel_sim import helptext

EXECUTORS = ("local", "ray")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="campaign", description=helptext.summary(__doc__))
    parser.add_argument("--config", required=True, help="the experiment's YAML file")
    parser.add_argument("--out", required=True, help="campaign directory (resumed if present)")
    parser.add_argument("--jobs", type=int, default=1, help="conditions run at once")
    parser.add_argument("--transport", choices=TRANSPORTS, default="dds",
                        help="dds: each condition through its own ROS graph (default); "
                        "in-process: the same trials and bags without the middleware")
    parser.add_argument("--executor", choices=EXECUTORS, default="local",
                        help="local: the conditions on this machine (default); ray: as Ray "
                        "tasks (pip install -r requirements-ray.txt), --jobs at a time")
    parser.add_argument("--address", help="with --executor ray: the cluster to join "
                        "(e.g. ray://head:10001, or auto); default: a local Ray instance")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.jobs < 1:
        parser.error("--jobs must be at least 1")
    if args.address and args.executor != "ray":
        parser.error("--address needs --executor ray")
    try:
        campaign = load_campaign(args.config)
    except ConfigError as err:
        print(f"campaign: {err}", file=sys.stderr)
        sys.exit(2)
    graph_only = [(c, c.needs_the_graph()) for c in campaign.conditions if c.needs_the_graph()]
    if args.transport == "in-process" and graph_only:
        for condition, why in graph_only:
            print(f"campaign: --transport in-process: conditions[{condition.index}] "
                  f"({condition.name}): {why} runs only through the DDS graph (--transport "
                  "dds)", file=sys.stderr)
        sys.exit(2)
    sigterm_as_interrupt()
    cluster = None
    if args.executor == "ray":  # ray is an extra: imported only when asked for
        from c130_bringup.campaign.ray_executor import RayCluster
        cluster = RayCluster(args.address)
    try:
        records = run_campaign(campaign, Path(args.out), args.jobs, args.transport, cluster)
    except KeyboardInterrupt:
        print("\ncampaign: interrupted; finished conditions are kept, a re-run resumes",
              file=sys.stderr)
        sys.exit(130)
    for record in records:
        print(summary_line(record))
        for logged in record["log_errors"]:
            print(f"    {Path(record['logs']) / logged['log']}: {logged['line']}")
    failed = [r for r in records if r["status"] != "complete"]
    print(f"campaign: {len(records) - len(failed)} of {len(records)} conditions complete; "
          f"results in {args.out}")
    sys.exit(1 if failed else 0)
