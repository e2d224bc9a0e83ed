"""Train the neural_rl controller's Q-network, seeded, and write its weights.

    ros2 run c130_ftc_controllers train_neural_rl --seed 0 --out neural_rl.npz

The packaged weights (``c130_ftc_controllers/data/neural_rl.npz``) are this command with
its defaults; their metadata records the command, the training statistics and the
validation score. Progress goes to stderr; the last line of stdout is one JSON object.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import fields

from c130_fuel_sim import helptext

from .neural_rl import TrainingConfig, train


def main(argv=None):
    parser = argparse.ArgumentParser(prog="train_neural_rl", description=helptext.summary(__doc__))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", required=True, help="the .npz file to write")
    defaults = TrainingConfig()
    for item in fields(TrainingConfig):
        if item.name != "noise_sigmas":
            parser.add_argument(f"--{item.name.replace('_', '-')}", type=type(item.default),
                                default=item.default)
    parser.add_argument("--noise-sigmas", type=float, nargs="+",
                        default=list(defaults.noise_sigmas))
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    values = {item.name: getattr(args, item.name) for item in fields(TrainingConfig)}
    values["noise_sigmas"] = tuple(values["noise_sigmas"])
    config = TrainingConfig(**values)
    if config.iterations < 1 or config.epochs < 1 or config.batch < 1:
        parser.error("--iterations, --epochs and --batch must be >= 1")
    started = time.perf_counter()

    def progress(row):
        print(f"train_neural_rl: iteration {row['iteration']}: {row['transitions']} "
              f"transitions, loss {row['loss']:.4f}, validation max imbalance "
              f"{row['validation']:.2f} ({time.perf_counter() - started:.0f} s)",
              file=sys.stderr, flush=True)

    network, stats = train(config, args.seed, progress)
    stats["command"] = " ".join(["train_neural_rl", *(sys.argv[1:] if argv is None else argv)])
    stats["seconds"] = round(time.perf_counter() - started, 1)
    network.save(args.out, stats)
    print(json.dumps({k: stats[k] for k in ("seed", "best_iteration",
                                             "validation_max_imbalance", "transitions",
                                             "model_evaluations", "seconds")}))
