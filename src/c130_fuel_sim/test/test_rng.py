"""rng's compiled PCG64 against numpy's default_rng and Generator, draw for draw."""
import numpy as np
import pytest

from c130_fuel_sim import rng

EDGES = [0, 1, 2, 255, 2**16, 2**31 - 2, 2**31 - 1, 2**32 - 1]


def rows(seeds) -> np.ndarray:
    states = np.zeros((len(seeds), rng.STATE_WORDS), dtype=np.uint64)
    for k, seed in enumerate(seeds):
        rng.seed(states, k, seed)
    return states


def test_a_seeded_row_is_default_rngs_first_state():
    seeds = EDGES + [int(s) for s in np.random.default_rng(0).integers(0, 2**32, 200)]
    for seed, row in zip(seeds, rows(seeds)):
        np.testing.assert_array_equal(row, rng.state_of(np.random.default_rng(seed)),
                                      err_msg=str(seed))


def test_the_seed_words_are_seed_sequences():
    seeds = np.array(EDGES, dtype=np.uint32)
    for seed, words in zip(seeds, rng.seed_words(seeds)):
        np.testing.assert_array_equal(
            words, np.random.SeedSequence(int(seed)).generate_state(4, np.uint64))


def test_normals_are_generator_normal_draw_for_draw_tail_and_wedge_included():
    seeds = [0, 7, 2**31 - 1]
    states, count = rows(seeds), 400_000
    for k, seed in enumerate(seeds):
        out = np.empty(count)
        rng.normals(states, k, 1.0, 0.05, out)
        expected = np.random.default_rng(seed).normal(1.0, 0.05, count)
        np.testing.assert_array_equal(out, expected)
        # the ziggurat's rare branches were taken: the tail beyond r, and draws whose
        # 64 bits were rejected (more bits drawn than one word per normal)
        assert (np.abs(expected - 1.0) / 0.05 > 3.6541528853610088).sum() > 10
        one_word_each = np.random.default_rng(seed)
        one_word_each.bit_generator.advance(count)
        assert not np.array_equal(states[k], rng.state_of(one_word_each))
    # the streams carry on where they stopped, as numpy's do
    again = np.empty(5)
    rng.normals(states, 0, 0.0, 1.0, again)
    numpy_generator = np.random.default_rng(0)
    numpy_generator.normal(1.0, 0.05, count)
    np.testing.assert_array_equal(again, numpy_generator.standard_normal(5))


@pytest.mark.parametrize("n", [1, 2, 7, 3**19, 2**31 - 1, 2**32 - 1, 2**32])
def test_integers_are_generator_integers_between_normals(n):
    """Lemire's rejection, the 32-bit halves a 64-bit draw leaves for the next integer,
    and the normals between them, which draw whole words and keep the half."""
    states = rows([11])
    expected = np.random.default_rng(11)
    drawn, wanted = [], []
    out = np.empty(3)
    for step in range(2_000):
        drawn.append(rng.integers(states, 0, n))
        wanted.append(int(expected.integers(n)))
        if step % 7 == 0:
            rng.normals(states, 0, 1.0, 0.05, out)
            np.testing.assert_array_equal(out, expected.normal(1.0, 0.05, 3))
    assert drawn == wanted
    np.testing.assert_array_equal(states[0], rng.state_of(expected))


def test_a_row_and_its_generator_are_one_state_midway_too():
    generator = np.random.default_rng(5)
    generator.integers(7)  # leaves a half-word in the buffer
    row = rng.state_of(generator)
    assert row[rng.HAS_UINT32] == 1
    again = rng.generator_of(row)
    assert again.bit_generator.state == generator.bit_generator.state
    np.testing.assert_array_equal(again.integers(1000, size=9), generator.integers(1000, size=9))


def test_a_generator_of_another_kind_is_refused():
    with pytest.raises(ValueError, match="a PCG64 generator, not MT19937"):
        rng.state_of(np.random.Generator(np.random.MT19937(1)))
