"""``numpy.random.default_rng(seed)`` for many seeds at a time, without building a
SeedSequence for each: the vector environment starts a trial's noise stream at every
autoreset (dozens per step at N = 1024), and numpy's ``default_rng(seed)`` costs about
14 us, most of it SeedSequence's hashing in Python-level objects.

``reseed`` puts existing generators in the very state ``default_rng(seed)`` starts in:
SeedSequence's entropy mixing and state generation (numpy's
``random/bit_generator.pyx``, a documented, stable algorithm) compiled for an array of
seeds, then PCG64's seeding (``pcg64_set_seed``: two LCG steps around the initial state)
in Python integers, then the state set through the public ``bit_generator.state``. The
streams are numpy's own (tested against ``default_rng`` seed for seed); seeds outside
``[0, 2**32)`` take ``default_rng`` itself.
"""
from __future__ import annotations

import numpy as np
from numba import njit

_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_MULT_L, _MIX_MULT_R = 0xCA01F9DD, 0x4973F715
_PCG_MULTIPLIER = (2549297995355413924 << 64) | 4865540595714422341
_MASK_128 = (1 << 128) - 1


@njit("uint64[:, :](uint32[:])", cache=True)
def seed_words(seeds):
    """``SeedSequence(s).generate_state(4, np.uint64)`` for each 32-bit seed ``s``: the
    pool of four words mixed from the seed's one word of entropy, then eight words drawn
    from the pool (numpy's hashmix and mix, in uint32 arithmetic)."""
    out = np.empty((len(seeds), 4), dtype=np.uint64)
    for n in range(len(seeds)):
        hash_const = np.uint32(_INIT_A)
        pool = np.zeros(4, dtype=np.uint32)
        for i in range(4):
            value = seeds[n] if i == 0 else np.uint32(0)
            value ^= hash_const
            hash_const = np.uint32(hash_const * np.uint32(_MULT_A))
            value = np.uint32(value * hash_const)
            pool[i] = value ^ (value >> np.uint32(16))
        for src in range(4):
            for dst in range(4):
                if src != dst:
                    value = pool[src] ^ hash_const
                    hash_const = np.uint32(hash_const * np.uint32(_MULT_A))
                    value = np.uint32(value * hash_const)
                    value ^= value >> np.uint32(16)
                    mixed = np.uint32(np.uint32(_MIX_MULT_L) * pool[dst]
                                      - np.uint32(_MIX_MULT_R) * value)
                    pool[dst] = mixed ^ (mixed >> np.uint32(16))
        hash_const = np.uint32(_INIT_B)
        for i in range(4):
            halves = np.zeros(2, dtype=np.uint64)
            for half in range(2):
                value = pool[(2 * i + half) % 4] ^ hash_const
                hash_const = np.uint32(hash_const * np.uint32(_MULT_B))
                value = np.uint32(value * hash_const)
                halves[half] = np.uint64(value ^ (value >> np.uint32(16)))
            out[n, i] = halves[0] | (halves[1] << np.uint64(32))  # little-endian pairs
    return out


def pcg64_state(words) -> tuple[int, int]:
    """(state, increment) of a PCG64 seeded with SeedSequence's four words."""
    initial = (int(words[0]) << 64) | int(words[1])
    sequence = (int(words[2]) << 64) | int(words[3])
    increment = ((sequence << 1) | 1) & _MASK_128
    state = (increment + initial) & _MASK_128  # one step from 0, then the initial state
    return (state * _PCG_MULTIPLIER + increment) & _MASK_128, increment


def reseed(generators: list, indices, seeds) -> None:
    """``generators[i]`` becomes ``default_rng(seed)`` for each ``i``, ``seed`` of
    ``indices`` and ``seeds`` (a generator of PCG64 is reused; any other is replaced)."""
    seeds = [int(s) for s in seeds]
    fast = [k for k, s in enumerate(seeds) if 0 <= s < 2**32]
    words = seed_words(np.array([seeds[k] for k in fast], dtype=np.uint32)).tolist()
    for k, row in zip(fast, words):
        generator = generators[indices[k]]
        bit_generator = None if generator is None else generator.bit_generator
        if type(bit_generator) is not np.random.PCG64:
            bit_generator = np.random.PCG64()
            generators[indices[k]] = np.random.Generator(bit_generator)
        state, increment = pcg64_state(row)
        bit_generator.state = {"bit_generator": "PCG64", "has_uint32": 0, "uinteger": 0,
                               "state": {"state": state, "inc": increment}}
    if len(fast) < len(seeds):
        for k in sorted(set(range(len(seeds))) - set(fast)):
            generators[indices[k]] = np.random.default_rng(seeds[k])
