"""This checkout against another one, measured in turns in one run: the paper campaign's
wall time in-process and through DDS (``--jobs 2``), and the closed loop's steps per
second (``bench/closed_loop.py``'s loop: plant + MPC + recorder, lockstep), each as the
median of its rounds and as the ratio this / the other. A version's "no slower than the
last" target is read here: the reference is the last version's checkout, built.

    source ros2_ws/setup.bash && python bench/against.py --reference ../previous [--rounds 2]

(``git worktree add ../previous <commit> && make -C ../previous build`` makes one.) The
measurements alternate between the two trees, the order swapped every round, so the
machine's drift falls on both alike. The last line of output is one JSON object.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


#: Wall seconds a measurement may take before the bench gives up on it (a stalled run
#: says so instead of holding the bench for good).
MEASURE_TIMEOUT = 900
#: What a tree's commands start from: no other workspace sourced into them.
CLEAN_ENV = {"PATH": "/usr/local/bin:/usr/bin:/bin", "HOME": os.environ.get("HOME", "/"),
             "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}


def in_tree(tree: Path, argv: list[str], **run) -> subprocess.CompletedProcess:
    """``argv`` with ``tree``'s workspace sourced (its own install, its own ros2)."""
    return subprocess.run(["bash", "-c", f'source "{tree}/ros2_ws/setup.bash" && exec "$@"',
                           "bash", *argv], check=True, env=CLEAN_ENV, timeout=MEASURE_TIMEOUT,
                          **run)


def paper_wall_s(tree: Path, transport: str) -> float:
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        in_tree(tree, ["ros2", "run", "c130_bringup", "campaign", "--config",
                       str(tree / "src/c130_bringup/config/paper.yaml"), "--out", out,
                       "--jobs", "2", "--transport", transport],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - started


def loop_steps_per_s(tree: Path) -> float:
    result = in_tree(tree, ["python", str(tree / "bench/closed_loop.py"), "--changes", "2",
                            "--rounds", "500"], capture_output=True, text=True)
    return json.loads(result.stdout.strip().splitlines()[-1])["closed_loop_steps_per_s"]


MEASURES = {"in_process_paper_s": lambda tree: paper_wall_s(tree, "in-process"),
            "dds_paper_s": lambda tree: paper_wall_s(tree, "dds"),
            "closed_loop_steps_per_s": loop_steps_per_s}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--reference", type=Path, required=True,
                        help="the other checkout (built with make build)")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args(argv)
    trees = {"this": ROOT, "reference": args.reference.resolve()}
    found = {name: {tree: [] for tree in trees} for name in MEASURES}
    for round_ in range(args.rounds):
        order = list(trees) if round_ % 2 == 0 else list(reversed(trees))
        for name, measure in MEASURES.items():
            for tree in order:
                found[name][tree].append(measure(trees[tree]))
                print(f"round {round_ + 1}: {name} {tree}: {found[name][tree][-1]:.2f}",
                      file=sys.stderr, flush=True)
    figures = {}
    for name, by_tree in found.items():
        this, other = (float(np.median(by_tree[t])) for t in trees)
        figures[name] = {"this": this, "reference": other, "ratio": this / other,
                         "rounds": by_tree}
        print(f"{name}: this {this:.2f}, reference {other:.2f}, ratio {this / other:.3f}")
    print(json.dumps(figures, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
