"""A large sweep end to end: an in-process campaign of 20 conditions (every controller,
noise, density, estimator, late and wrong diagnoses) run locally and on a local Ray
instance, each then evaluated from its bags; and, side by side in the same run, the
10,000-trial campaign of the evaluation's target (evaluate at most a third of the
campaign's wall time).

    source ros2_ws/setup.bash && python bench/sweep.py [--trials 5000] [--jobs 2]

For each run: wall time and trials/s of the campaign, the peak memory of its whole
process tree (sampled every 0.1 s), disk per trial, the evaluation's wall time (with
``--jobs``) and its ratio to the campaign's; then the estimate for a million trials on a
cluster of K workers (the method is printed with it). The last line of output is one
JSON object with the figures.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import yaml

#: The conditions of the sweep: what makes a campaign's cost (every controller, the
#: estimator, process noise, late and wrong diagnoses), 20 of them.
CONDITIONS = [
    {"controller": "none", "noise": 0}, {"controller": "all_open", "noise": 0},
    {"controller": "mpc", "noise": 0}, {"controller": "mpc", "noise": 0.02},
    {"controller": "mpc", "noise": 0.05}, {"controller": "mpc", "noise": 0.1},
    {"controller": "mpc", "noise": 0.05, "estimator": "kalman"},
    {"controller": "mpc", "noise": 0.1, "estimator": "kalman"},
    {"controller": "mpc", "density": 0.5}, {"controller": "mpc", "density": 0.2},
    {"controller": "online_rl", "noise": 0}, {"controller": "online_rl", "noise": 0.05},
    {"controller": "neural_rl", "noise": 0}, {"controller": "neural_rl", "noise": 0.05},
    {"controller": "neural_rl", "noise": 0.1},
    {"controller": "all_open", "noise": 0.05, "noise_mode": "process"},
    {"controller": "mpc", "noise": 0.05, "noise_mode": "process"},
    {"controller": "mpc", "detection_delay": 2}, {"controller": "mpc", "diagnosed_fault": -2},
    {"controller": "random", "noise": 0}]


def config(trials_per_condition: int) -> dict:
    return {"trials": trials_per_condition, "seed": 7, "faults": list(range(7)),
            "fault_draw": "random", "conditions": CONDITIONS}


def _tree_rss(root: int) -> int:
    """Resident bytes of ``root`` and every process below it."""
    parents: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as stat:
                    ppid = int(stat.read().rpartition(")")[2].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            parents.setdefault(ppid, []).append(int(entry))
    total, todo = 0, [root]
    while todo:
        pid = todo.pop()
        todo += parents.get(pid, [])
        try:
            with open(f"/proc/{pid}/statm") as statm:
                total += int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except (OSError, ValueError, IndexError):
            continue
    return total


def measured(argv: list[str]) -> dict:
    """Wall time and peak tree memory of a command (which must succeed)."""
    started = time.perf_counter()
    process = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               text=True)
    peak, done = [0], threading.Event()

    def sample():
        while not done.wait(0.1):
            peak[0] = max(peak[0], _tree_rss(process.pid))
    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    _, errors = process.communicate()
    wall = time.perf_counter() - started
    done.set()
    sampler.join()
    if process.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed ({process.returncode}):\n{errors[-3000:]}")
    return {"wall_s": wall, "peak_mib": peak[0] / 2**20}


def sweep(path: Path, out: Path, executor: str, jobs: int) -> dict:
    campaign = measured(["ros2", "run", "c130_bringup", "campaign", "--config", str(path),
                         "--out", str(out), "--jobs", str(jobs), "--transport", "in-process",
                         "--executor", executor])
    trials = sum(len(json.loads(m.read_text())["trials"]) for m in out.glob("*/condition.json"))
    disk = sum(f.stat().st_size for f in out.glob("*/bag*/*"))
    evaluation = measured(["ros2", "run", "c130_bringup", "evaluate", "--jobs", str(jobs),
                           str(out)])
    with open(out / "trials.csv") as rows:
        evaluated = sum(1 for _ in rows) - 1
    if evaluated != trials:
        raise RuntimeError(f"{out}: evaluate wrote {evaluated} trials of {trials}")
    return {"executor": executor, "trials": trials, "campaign_s": campaign["wall_s"],
            "trials_per_s": trials / campaign["wall_s"], "campaign_peak_mib": campaign["peak_mib"],
            "disk_kib_per_trial": disk / trials / 1024, "evaluate_s": evaluation["wall_s"],
            "evaluate_peak_mib": evaluation["peak_mib"],
            "evaluate_over_campaign": evaluation["wall_s"] / campaign["wall_s"]}


def million_estimate(small: dict, large: dict, jobs: int, workers: int) -> dict:
    """A million trials on ``workers`` Ray workers, from this machine's figures: each
    worker runs conditions at the large local run's rate per job, so the campaign takes
    1e6 / (rate per job x workers) (a condition is the unit of work: the sweep needs at
    least ``workers`` conditions); the bags come back to the driver's disk, and the
    evaluation reads them there: its time per trial and its fixed part (the report's
    limits and figures) from the two local runs' evaluations."""
    per_job = large["trials_per_s"] / jobs
    campaign = 1e6 / (per_job * workers)
    per_trial = (large["evaluate_s"] - small["evaluate_s"]) / (large["trials"] - small["trials"])
    fixed = small["evaluate_s"] - per_trial * small["trials"]
    return {"workers": workers, "campaign_s": campaign,
            "disk_gib": large["disk_kib_per_trial"] * 1e6 / 2**20,
            "driver_write_mib_per_s": large["disk_kib_per_trial"] * 1e6 / campaign / 1024,
            "evaluate_fixed_s": fixed, "evaluate_ms_per_trial": per_trial * 1e3,
            "evaluate_s": fixed + per_trial * 1e6}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=5000,
                        help="trials per condition of the large sweep (default 5000: "
                             "100,000 trials)")
    parser.add_argument("--target-trials", type=int, default=500,
                        help="trials per condition of the target's campaign (default 500: "
                             "10,000 trials)")
    parser.add_argument("--jobs", type=int, default=2, help="--jobs of campaign and evaluate")
    parser.add_argument("--runs", nargs="+", choices=("target", "local", "ray"),
                        default=["target", "local", "ray"],
                        help="which runs (default all; the estimate needs target and local)")
    parser.add_argument("--workers", type=int, default=64,
                        help="K of the million-trial estimate (default 64)")
    args = parser.parse_args(argv)
    figures = {}
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        runs = [("target", "local", args.target_trials), ("local", "local", args.trials),
                ("ray", "ray", args.trials)]
        for name, executor, trials in [r for r in runs if r[0] in args.runs]:
            path = scratch / f"{name}.yaml"
            path.write_text(yaml.safe_dump(config(trials)))
            found = figures[name] = sweep(path, scratch / name, executor, args.jobs)
            print(f"{name:>7}: {found['trials']} trials ({executor}, --jobs {args.jobs}): "
                  f"{found['campaign_s']:.1f} s, {found['trials_per_s']:.0f} trials/s, "
                  f"peak {found['campaign_peak_mib']:.0f} MiB, "
                  f"{found['disk_kib_per_trial']:.2f} KiB/trial; evaluate "
                  f"{found['evaluate_s']:.1f} s (peak {found['evaluate_peak_mib']:.0f} MiB) = "
                  f"{found['evaluate_over_campaign']:.2f} of the campaign", flush=True)
            subprocess.run(["rm", "-rf", str(scratch / name)], check=True)
    if "target" in figures:
        target = figures["target"]["evaluate_over_campaign"]
        print(f"target: evaluate / campaign on {figures['target']['trials']} trials = "
              f"{target:.2f} (at most 0.33 on 10,000: "
              f"{'met' if target <= 1 / 3 else 'missed'})")
    if "target" not in figures or "local" not in figures:
        print(json.dumps(figures))
        return
    estimate = figures["million"] = million_estimate(figures["target"], figures["local"],
                                                     args.jobs, args.workers)
    print(f"a million trials on {args.workers} workers: campaign about "
          f"{estimate['campaign_s'] / 60:.1f} min ({figures['local']['trials_per_s'] / args.jobs:.0f} "
          f"trials/s a worker, as a job here), {estimate['disk_gib']:.1f} GiB of bags written "
          f"to the driver at {estimate['driver_write_mib_per_s']:.1f} MiB/s, then evaluate "
          f"about {estimate['evaluate_s'] / 60:.1f} min with --jobs {args.jobs} here "
          f"({estimate['evaluate_ms_per_trial']:.2f} ms a trial + "
          f"{estimate['evaluate_fixed_s']:.0f} s; its reading is bound by one machine's "
          "cores, the campaign by workers while conditions outnumber them)")
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
