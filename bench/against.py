"""This checkout against another one, measured in turns in one run: the paper campaign's
wall time in-process and through DDS (``--jobs 2``), and the closed loop's steps per
second (``bench/closed_loop.py``'s loop: plant + MPC + recorder, lockstep), each as the
median of its rounds and as the ratio this / the other. A version's "no slower than the
last" target is read here: the reference is the last version's checkout, built.

    source ros2_ws/setup.bash && python bench/against.py --reference ../previous [--rounds 2]

(``git worktree add ../previous <commit> && make -C ../previous build`` makes one.) The
measurements alternate between the two trees, the order swapped every round, so the
machine's drift falls on both alike. The last line of output is one JSON object.

``--by-role`` measures the DDS campaign alone, and where its CPU goes: every process of the
tree's campaign read from ``/proc`` every ``SAMPLE_EVERY`` s and summed by role (plant,
recorder, the campaign, each controller), the sums over the rounds and their ratios. On a
host whose pace drifts, a role that costs more shows here when the wall clocks disagree.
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


#: Seconds between two reads of the campaign's processes in ``/proc``.
SAMPLE_EVERY = 0.2
#: The words of a command line that are not the role: the interpreter, ros2 run's own.
NOT_A_ROLE = {"bash", "ros2", "run", "c130_bringup", "c130_ftc_controllers", "c130_fuel_sim"}


def _cpu_by_pid(root: int, seen: dict[int, tuple[str, float]]) -> None:
    """The CPU seconds so far of ``root`` and every live process below it, by pid, with its
    role: the first word of its command line that is no interpreter."""
    found: dict[int, tuple[int, str, float]] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            words = (entry / "cmdline").read_bytes().decode(errors="replace").split("\0")
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:  # gone meanwhile
            continue
        role = next((name for name in map(os.path.basename, words) if name and " " not in name
                     and not name.startswith(("python", "-")) and name not in NOT_A_ROLE), "?")
        found[int(entry.name)] = (int(fields[1]), role, (int(fields[11]) + int(fields[12])) / TICKS)
    below = {root}
    while grown := {pid for pid, (parent, _, _) in found.items()
                    if parent in below and pid not in below}:
        below |= grown
    for pid in below & set(found):
        _, role, cpu = found[pid]
        # a process that has exited and awaits its parent has no command line left
        seen[pid] = (seen[pid][0] if role == "?" and pid in seen else role, cpu)


TICKS = os.sysconf("SC_CLK_TCK")


def dds_paper_by_role(tree: Path) -> tuple[float, dict[str, float]]:
    """The DDS paper campaign's wall seconds, and its CPU seconds by role."""
    seen: dict[int, tuple[str, float]] = {}
    with tempfile.TemporaryDirectory() as out:
        started = time.perf_counter()
        campaign = subprocess.Popen(
            ["bash", "-c", f'source "{tree}/ros2_ws/setup.bash" && exec "$@"', "bash", "ros2",
             "run", "c130_bringup", "campaign", "--config",
             str(tree / "src/c130_bringup/config/paper.yaml"), "--out", out, "--jobs", "2",
             "--transport", "dds"], env=CLEAN_ENV, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        while campaign.poll() is None:
            _cpu_by_pid(campaign.pid, seen)
            time.sleep(SAMPLE_EVERY)
        wall = time.perf_counter() - started
    if campaign.returncode:
        raise RuntimeError(f"{tree}: the campaign exited {campaign.returncode}")
    roles: dict[str, float] = {}
    for role, cpu in seen.values():
        roles[role] = roles.get(role, 0.0) + cpu
    return wall, roles


def by_role(trees: dict[str, Path], rounds: int) -> dict:
    """``--by-role``: the DDS campaign's wall and CPU by role, summed over the rounds."""
    sums = {tree: {"wall": 0.0} for tree in trees}
    for round_ in range(rounds):
        for tree in (list(trees) if round_ % 2 == 0 else list(reversed(trees))):
            wall, roles = dds_paper_by_role(trees[tree])
            sums[tree]["wall"] += wall
            for role, cpu in roles.items():
                sums[tree][role] = sums[tree].get(role, 0.0) + cpu
            print(f"round {round_ + 1}: {tree}: {wall:.1f} s wall, {sum(roles.values()):.1f} "
                  "s CPU", file=sys.stderr, flush=True)
    for tree in trees:
        sums[tree]["all processes"] = sum(v for k, v in sums[tree].items() if k != "wall")
    this, other = (sums[tree] for tree in trees)
    for role in sorted(set(this) | set(other), key=lambda r: -this.get(r, 0.0)):
        ratio = this.get(role, 0.0) / other[role] if other.get(role) else float("nan")
        print(f"{role}: this {this.get(role, 0.0):.1f} s, reference {other.get(role, 0.0):.1f} "
              f"s, ratio {ratio:.3f}")
    return sums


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
    parser.add_argument("--by-role", action="store_true",
                        help="the DDS campaign alone, its CPU by role")
    args = parser.parse_args(argv)
    trees = {"this": ROOT, "reference": args.reference.resolve()}
    if args.by_role:
        print(json.dumps(by_role(trees, args.rounds), sort_keys=True))
        return 0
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
