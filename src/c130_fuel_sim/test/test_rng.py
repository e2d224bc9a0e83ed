"""rng.reseed against numpy's default_rng, seed for seed."""
import numpy as np
import pytest

from c130_fuel_sim import rng

EDGES = [0, 1, 2, 255, 2**16, 2**31 - 2, 2**31 - 1, 2**32 - 1, 2**32, 2**40 + 3]


def test_reseed_puts_each_generator_in_default_rngs_first_state():
    seeds = EDGES + [int(s) for s in np.random.default_rng(0).integers(0, 2**32, 200)]
    generators = [None] * len(seeds)
    rng.reseed(generators, list(range(len(seeds))), seeds)
    for seed, generator in zip(seeds, generators):
        expected = np.random.default_rng(seed)
        assert generator.bit_generator.state == expected.bit_generator.state, seed
        np.testing.assert_array_equal(generator.normal(1.0, 0.05, (34, 6)),
                                      expected.normal(1.0, 0.05, (34, 6)))


def test_the_seed_words_are_seed_sequences():
    seeds = np.array(EDGES[:8], dtype=np.uint32)
    for seed, words in zip(seeds, rng.seed_words(seeds)):
        np.testing.assert_array_equal(
            words, np.random.SeedSequence(int(seed)).generate_state(4, np.uint64))


def test_reseed_reuses_a_generator_midway_and_replaces_one_of_another_kind():
    generators = [np.random.default_rng(5), np.random.Generator(np.random.MT19937(1)), None]
    generators[0].normal(size=17)  # midway through its stream
    kept = generators[0]
    rng.reseed(generators, [2, 0, 1], [30, 10, 20])
    assert generators[0] is kept
    assert type(generators[1].bit_generator) is np.random.PCG64
    for generator, seed in zip(generators, (10, 20, 30)):
        np.testing.assert_array_equal(generator.random(8), np.random.default_rng(seed).random(8))


def test_a_negative_seed_is_refused_as_default_rng_refuses_it():
    with pytest.raises(ValueError):
        rng.reseed([None], [0], [-1])
