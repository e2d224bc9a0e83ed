"""How a campaign's cost grows: trials per second against --jobs (1, 2), the transport
(dds, in-process) and the executor (local, ray: Ray workers on this machine), all on one
campaign in one run, with the bag size per trial.

Ray's rows include starting and stopping the local Ray instance, a few seconds.

    source ros2_ws/setup.bash && python bench/scaling.py [--conditions 8] [--trials 20]

The campaign is MPC over sensor noise and density (the cheapest controller, so what is
measured is the transport's cost and the conditions' overhead, not a controller's
compute). The last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml


def config(conditions: int, trials: int) -> dict:
    grid = itertools.product((0.0, 0.01, 0.02, 0.05, 0.1), (1.0, 0.5, 0.25))
    return {"trials": trials, "seed": 0, "faults": list(range(7)), "fault_draw": "random",
            "conditions": [{"controller": "mpc", "noise": noise, "density": density}
                           for noise, density in itertools.islice(grid, conditions)]}


RUNS = [("local", transport, jobs) for transport in ("dds", "in-process") for jobs in (1, 2)] \
    + [("ray", "in-process", 1), ("ray", "in-process", 2), ("ray", "dds", 2)]


def run(path: Path, executor: str, transport: str, jobs: int) -> dict:
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        subprocess.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(path),
                        "--out", out, "--jobs", str(jobs), "--transport", transport,
                        "--executor", executor],
                       check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.perf_counter() - started
        trials = sum(len(json.loads(m.read_text())["trials"])
                     for m in Path(out).glob("*/condition.json"))
        size = sum(f.stat().st_size for f in Path(out).glob("*/bag/*.mcap"))
    return {"wall_s": wall, "trials": trials, "trials_per_s": trials / wall,
            "bag_kib_per_trial": size / trials / 1024}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--conditions", type=int, default=8)
    parser.add_argument("--trials", type=int, default=20)
    args = parser.parse_args(argv)
    figures = {}
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "scaling.yaml"
        path.write_text(yaml.safe_dump(config(args.conditions, args.trials)))
        for executor, transport, jobs in RUNS:
            found = run(path, executor, transport, jobs)
            figures[f"{executor}_{transport}_jobs{jobs}"] = found
            print(f"{executor:5s} {transport:10s} --jobs {jobs}: {found['trials']} trials in "
                  f"{found['wall_s']:.1f} s, {found['trials_per_s']:.1f} trials/s, "
                  f"bag {found['bag_kib_per_trial']:.1f} KiB/trial", flush=True)
    for executor, transport in (("local", "dds"), ("local", "in-process"),
                                ("ray", "in-process")):
        key = f"{executor}_{transport}"
        gain = figures[f"{key}_jobs2"]["trials_per_s"] / figures[f"{key}_jobs1"]["trials_per_s"]
        figures[f"{key}_jobs2_over_jobs1"] = gain
        print(f"{executor} {transport}: --jobs 2 gives x{gain:.2f} the trials/s of --jobs 1")
    print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
