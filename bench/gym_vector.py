"""Environment steps per second of ``C130Fuel-v0`` as one environment and as the vector
environment over N (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``),
with the observation noise (sensor sigma 0.05) and the paper's reward, random actions,
every trial ended and restarted as it comes (the next-step autoreset); beside Gymnasium's
own CartPole, single and vector, measured in turns in the same run.

    source ros2_ws/setup.bash && python bench/gym_vector.py [--seconds 2]

The last line of output is one JSON object with the figures.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import gymnasium
import numpy as np

import c130_fuel_sim.gym_env  # noqa: F401  (registers the environments)

SIZES = (1, 16, 64, 256, 1024, 4096)


def rate(make, n: int, seconds: float) -> float:
    """Environment steps per second (sub-environment steps for a vector one)."""
    env = make(n)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    vector = hasattr(env, "num_envs")
    steps, started = 0, time.perf_counter()
    while time.perf_counter() - started < seconds:
        for _ in range(50):
            if vector:
                env.step(rng.integers(0, env.single_action_space.n, env.num_envs))
                steps += env.num_envs
            else:
                *_, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
                steps += 1
                if terminated or truncated:
                    env.reset()
    return steps / (time.perf_counter() - started)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="per measurement")
    args = parser.parse_args(argv)
    ours = {"single": lambda n: gymnasium.make("C130Fuel-v0", noise_sigma=0.05)}
    theirs = {"single": lambda n: gymnasium.make("CartPole-v1")}
    figures = {"c130": {}, "cartpole": {}}
    figures["c130"]["single"] = rate(ours["single"], 1, args.seconds)
    figures["cartpole"]["single"] = rate(theirs["single"], 1, args.seconds)
    for n in SIZES:
        figures["c130"][n] = rate(lambda n: gymnasium.make_vec(
            "C130Fuel-v0", num_envs=n, vectorization_mode="vector_entry_point",
            noise_sigma=0.05), n, args.seconds)
        figures["cartpole"][n] = rate(lambda n: gymnasium.make_vec(
            "CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point"), n,
            args.seconds)
        print(f"N = {n:5d}: C130Fuel-v0 {figures['c130'][n]:12,.0f} steps/s, CartPole-v1 "
              f"{figures['cartpole'][n]:12,.0f}", flush=True)
    print(f"single environments: C130Fuel-v0 {figures['c130']['single']:,.0f} steps/s, "
          f"CartPole-v1 {figures['cartpole']['single']:,.0f}")
    at = figures["c130"][1024]
    print(f"C130Fuel-v0 at N = 1024: {at:,.0f} steps/s (target >= 1,000,000: "
          f"{'met' if at >= 1e6 else 'MISSED'})")
    print(json.dumps({k: {str(n): v for n, v in d.items()} for k, d in figures.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
