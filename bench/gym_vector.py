"""Environment steps per second of ``C130Fuel-v0`` as one environment and as the vector
environment over N (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``),
with the observation noise (sensor sigma 0.05) and the paper's reward, random actions,
every trial ended and restarted as it comes (the next-step autoreset); beside the model
core under it (one ``model.step`` of N states, the states' effects and the actions'
valves looked up) and Gymnasium's own CartPole, single and vector. Whatever is compared
is measured in turns (short slices, one after the other, over the same seconds), so a
machine whose load changes weighs on both sides of a ratio alike.

    source ros2_ws/setup.bash && python bench/gym_vector.py [--seconds 2]

The last line of output is one JSON object with the figures and the ratios.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import gymnasium
import numpy as np

import c130_fuel_sim.gym_env  # noqa: F401  (registers the environments)
from c130_fuel_sim import model

SIZES = (1, 16, 64, 256, 1024, 4096)
SLICES = 10
#: the targets of issue 32: the vector environment's steps per second at N = 1024, and
#: the single environment's rate over CartPole-v1's
VECTOR_TARGET, SINGLE_TARGET = 2_000_000, 0.8


def single(env):
    """A slice of single-environment steps, reset when a trial ends."""
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, env.action_space.n, 4096).tolist()

    def run(count: int) -> int:
        for k in range(count):
            *_, terminated, truncated, _ = env.step(actions[k % 4096])
            if terminated or truncated:
                env.reset()
        return count
    return run


def vector(env):
    """A slice of vector steps (sub-environment steps counted)."""
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, env.single_action_space.n,
                                                (64, env.num_envs))

    def run(count: int) -> int:
        for k in range(count):
            env.step(actions[k % 64])
        return count * env.num_envs
    return run


def core(n: int):
    """A slice of ``model.step`` over n states, as the vector environment's step used it."""
    levels = np.full((n, model.N_TANKS), model.FULL_LEVEL)
    effects = np.broadcast_to(model.NOMINAL_EFFECTS, (n, *model.NOMINAL_EFFECTS.shape)).copy()
    actions = np.random.default_rng(0).integers(0, len(model.ACTIONS), (64, n))

    def run(count: int) -> int:
        for k in range(count):
            model.step(levels, model.ACTIONS[actions[k % 64]], effects, 1.0)
        return count * n
    return run


def restart_cost(n: int, restarts: int = 300) -> float:
    """Seconds a trial's restart takes, its first observation included: the fastest of
    ``restarts`` steps that restart all n trials (with ``max_episode_steps=1`` every trial
    ends on the first step after its reset, so every other step restarts all of them)."""
    env = gymnasium.make_vec("C130Fuel-v0", num_envs=n, vectorization_mode="vector_entry_point",
                             noise_sigma=0.05, max_episode_steps=1)
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, env.single_action_space.n, n)
    fastest = float("inf")
    for _ in range(restarts):
        env.step(actions)  # every trial ends
        started = time.perf_counter()
        env.step(actions)  # every trial restarts
        fastest = min(fastest, time.perf_counter() - started)
    return fastest / n


def in_turns(runners: dict, seconds: float) -> dict:
    """Steps per second of each runner, each given ``seconds`` in ``SLICES`` turns of
    calls of about 5 ms."""
    steps = dict.fromkeys(runners, 0)
    spent = dict.fromkeys(runners, 0.0)
    chunk = dict.fromkeys(runners, 1)
    for name, run in runners.items():  # warm up, and find the chunk
        while True:
            started = time.perf_counter()
            run(chunk[name])
            if time.perf_counter() - started >= 0.005:
                break
            chunk[name] *= 2
    for _ in range(SLICES):
        for name, run in runners.items():
            started = time.perf_counter()
            while time.perf_counter() - started < seconds / SLICES:
                steps[name] += run(chunk[name])
            spent[name] += time.perf_counter() - started
    return {name: steps[name] / spent[name] for name in runners}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="per measurement")
    args = parser.parse_args(argv)
    figures: dict = {"c130": {}, "core": {}, "cartpole": {}}
    rates = in_turns({"c130": single(gymnasium.make("C130Fuel-v0", noise_sigma=0.05)),
                      "cartpole": single(gymnasium.make("CartPole-v1"))}, args.seconds)
    figures["c130"]["single"], figures["cartpole"]["single"] = rates["c130"], rates["cartpole"]
    print(f"single environments: C130Fuel-v0 {rates['c130']:,.0f} steps/s, CartPole-v1 "
          f"{rates['cartpole']:,.0f}: ratio {rates['c130'] / rates['cartpole']:.2f}",
          flush=True)
    for n in SIZES:
        rates = in_turns({
            "c130": vector(gymnasium.make_vec("C130Fuel-v0", num_envs=n,
                                              vectorization_mode="vector_entry_point",
                                              noise_sigma=0.05)),
            "core": core(n),
            "cartpole": vector(gymnasium.make_vec("CartPole-v1", num_envs=n,
                                                  vectorization_mode="vector_entry_point"))},
            args.seconds)
        for name, rate in rates.items():
            figures[name][n] = rate
        print(f"N = {n:5d}: C130Fuel-v0 {rates['c130']:12,.0f} steps/s, model core "
              f"{rates['core']:12,.0f} (ratio {rates['c130'] / rates['core']:.2f}), "
              f"CartPole-v1 {rates['cartpole']:12,.0f}", flush=True)
    figures["restart_seconds"] = restart_cost(1024)
    print(f"a trial's restart at N = 1024: {figures['restart_seconds'] * 1e6:.2f} us "
          "(the fastest of 300 steps that restart every trial)")
    ratios = {"single_over_cartpole": figures["c130"]["single"] / figures["cartpole"]["single"],
              **{f"vector_over_core_{n}": figures["c130"][n] / figures["core"][n]
                 for n in SIZES}}
    at = figures["c130"][1024]
    print(f"C130Fuel-v0 at N = 1024: {at:,.0f} steps/s (target >= {VECTOR_TARGET:,}: "
          f"{'met' if at >= VECTOR_TARGET else 'MISSED'}); single over CartPole-v1 "
          f"{ratios['single_over_cartpole']:.2f} (target >= {SINGLE_TARGET}: "
          f"{'met' if ratios['single_over_cartpole'] >= SINGLE_TARGET else 'MISSED'})")
    print(json.dumps({**{k: {str(n): v for n, v in d.items()} if isinstance(d, dict) else d
                         for k, d in figures.items()}, "ratios": ratios}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
