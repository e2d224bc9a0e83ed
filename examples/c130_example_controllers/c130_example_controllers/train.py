"""Train ``learned_policy`` in Gymnasium with the cross-entropy method: a light,
derivative-free method that needs numpy alone. Each generation draws a population of
weight matrices around a Gaussian, scores each by its mean return (the paper's reward)
over the leaks 1-6, and refits the Gaussian to the best. The whole generation's episodes
(population x 6) run side by side in the vector environment (``gymnasium.make_vec``).

    ros2 run c130_example_controllers train --out policy.npz [--generations 30] [--seed 0]

Seeded throughout: the same command gives the same file.
"""
from __future__ import annotations

import argparse
import sys

import gymnasium
import numpy as np

from c130_fuel_sim import helptext, ties
from c130_fuel_sim.gym_env import ENV_ID  # noqa: F401  (importing it registers the env)

from .learned_policy import N_INPUTS, act

LEAKS = tuple(range(1, 7))


def episode_returns(env, weights: np.ndarray, seeds, faults) -> np.ndarray:
    """The return of one episode per sub-environment of ``env``, each acted on with its
    own weights (``weights[i]``), fault and seed."""
    obs, _ = env.reset(seed=list(seeds), options={"fault": list(faults)})
    totals = np.zeros(len(weights))
    going = np.ones(len(weights), dtype=bool)
    while going.any():
        actions = np.array([act(w, o) for w, o in zip(weights, obs)])
        obs, reward, terminated, truncated, _ = env.step(actions)
        totals += np.where(going, reward, 0.0)
        going &= ~(terminated | truncated)  # the first episode only
    return totals


def elites(candidates: np.ndarray, returns: np.ndarray, elite: int) -> np.ndarray:
    """The ``elite`` candidates of the highest returns, best first, by model.md's tie rule:
    returns within 1e-9 are equal and the earlier candidate goes first."""
    return candidates[np.argsort(ties.snapped(-returns), kind="stable")[:elite]]


def train(generations: int, population: int, elite: int, seed: int, noise: float = 0.0):
    rng = np.random.default_rng(seed)
    env = gymnasium.make_vec(ENV_ID, num_envs=population * len(LEAKS),
                             vectorization_mode="vector_entry_point", noise_sigma=noise)
    shape = (env.single_action_space.n, N_INPUTS)
    mean, std = np.zeros(shape), np.ones(shape)
    history = []
    for generation in range(generations):
        candidates = mean + std * rng.standard_normal((population, *shape))
        returns = episode_returns(
            env, np.repeat(candidates, len(LEAKS), axis=0),
            [1000 * generation + k for k in range(len(LEAKS))] * population,
            list(LEAKS) * population).reshape(population, len(LEAKS)).mean(axis=1)
        best = elites(candidates, returns, elite)
        mean, std = best.mean(axis=0), best.std(axis=0) + 0.05
        history.append(float(returns.max()))
        print(f"generation {generation + 1}/{generations}: best return {returns.max():.3f}, "
              f"mean {returns.mean():.3f}", flush=True)
    return mean, history


def main(argv=None):
    parser = argparse.ArgumentParser(prog="train", description=helptext.summary(__doc__),
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    # (no default to show for the one it must be given)
    parser.add_argument("--out", required=True, default=argparse.SUPPRESS,
                        help="the .npz to write")
    parser.add_argument("--generations", type=int, default=30,
                        help="generations of the method")
    parser.add_argument("--population", type=int, default=40,
                        help="weight matrices drawn per generation, each scored on the leaks 1-6")
    parser.add_argument("--elite", type=int, default=8,
                        help="the best of them, which the next generation's Gaussian is fitted to")
    parser.add_argument("--noise", type=float, default=0.0,
                        help="sensor noise sigma of the episodes")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of every draw: the same seed writes the same file")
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
