"""Train ``learned_policy`` in Gymnasium with the cross-entropy method: a light,
derivative-free method that needs numpy alone. Each generation draws a population of
weight matrices around a Gaussian, scores each by its mean return (the paper's reward)
over the leaks 1-6, and refits the Gaussian to the best.

    ros2 run c130_example_controllers train --out policy.npz [--generations 30] [--seed 0]

Seeded throughout: the same command gives the same file.
"""
from __future__ import annotations

import argparse
import sys

import gymnasium
import numpy as np

from c130_fuel_sim.gym_env import ENV_ID  # noqa: F401  (importing it registers the env)

from .learned_policy import N_INPUTS, act


def episode_return(env, weights, fault: int, seed: int) -> float:
    obs, _ = env.reset(seed=seed, options={"fault": fault})
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(act(weights, obs))
        total += reward
        done = terminated or truncated
    return total


def train(generations: int, population: int, elite: int, seed: int, noise: float = 0.0):
    rng = np.random.default_rng(seed)
    env = gymnasium.make(ENV_ID, noise_sigma=noise)
    shape = (env.action_space.n, N_INPUTS)
    mean, std = np.zeros(shape), np.ones(shape)
    history = []
    for generation in range(generations):
        candidates = mean + std * rng.standard_normal((population, *shape))
        returns = np.array([np.mean([episode_return(env, w, fault, seed=1000 * generation + k)
                                     for k, fault in enumerate(range(1, 7))])
                            for w in candidates])
        best = candidates[np.argsort(returns)[-elite:]]
        mean, std = best.mean(axis=0), best.std(axis=0) + 0.05
        history.append(float(returns.max()))
        print(f"generation {generation + 1}/{generations}: best return {returns.max():.3f}, "
              f"mean {returns.mean():.3f}", flush=True)
    return mean, history


def main(argv=None):
    parser = argparse.ArgumentParser(prog="train", description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="the .npz to write")
    parser.add_argument("--generations", type=int, default=30)
    parser.add_argument("--population", type=int, default=40)
    parser.add_argument("--elite", type=int, default=8)
    parser.add_argument("--noise", type=float, default=0.0, help="sensor noise sigma")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if not 1 <= args.elite <= args.population:
        parser.error("--elite must be between 1 and --population")
    weights, history = train(args.generations, args.population, args.elite, args.seed,
                             args.noise)
    np.savez(args.out, weights=weights, best_returns=np.array(history),
             seed=args.seed, generations=args.generations)
    print(f"train: policy in {args.out}")


if __name__ == "__main__":
    main()
