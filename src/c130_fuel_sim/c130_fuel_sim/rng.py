"""numpy's PCG64 generator compiled over an array of generator states, so that the
environments draw a trial's noise and start its stream inside their compiled step: at
N = 1024 the vector environment starts dozens of trials a step, and numpy's
``default_rng(seed)`` costs about 14 us, most of it SeedSequence's hashing in Python-level
objects, then a Python call per draw.

A generator is a row of ``STATE_WORDS`` uint64 (``STATE_HI`` ... ``UINTEGER``): PCG64's
128-bit state and increment in 64-bit halves and its buffered half-word, as
``bit_generator.state`` holds them. The algorithms are numpy's own (``random/src``:
``pcg64.h``, the ziggurat of ``distributions.c``, Lemire's bounded integers of
``distributions.c``, SeedSequence of ``bit_generator.pyx``), and every stream is numpy's
bit for bit (tested against ``default_rng`` and ``Generator`` draw for draw):

- ``seed(states, k, s)``: row ``k`` becomes ``default_rng(s)`` for a seed in ``[0, 2**32)``
  (``state_of`` takes any generator, so any seed);
- ``normals(states, k, loc, scale, out)``: ``Generator.normal(loc, scale, len(out))``;
- ``integers(states, k, n)``: ``Generator.integers(n)`` for ``1 <= n <= 2**32`` (what
  ``choice(n)`` draws too).
"""
from __future__ import annotations

from typing import Any

import numpy as np
from llvmlite import ir  # type: ignore[import-untyped]  # no type information, as numba
from numba import njit, types
from numba.extending import intrinsic
from numba.np.random._constants import (  # numpy's ziggurat tables, as numba copies them
    fi_double,
    ki_double,
    wi_double,
    ziggurat_nor_inv_r,
    ziggurat_nor_r,
)

STATE_HI, STATE_LO, INC_HI, INC_LO, HAS_UINT32, UINTEGER = range(6)
STATE_WORDS = 6

_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_MULT_L, _MIX_MULT_R = 0xCA01F9DD, 0x4973F715
_U0, _U1, _U8, _U11, _U16 = (np.uint64(v) for v in (0, 1, 8, 11, 16))
_U32, _U58, _U63, _U64 = (np.uint64(v) for v in (32, 58, 63, 64))
_LOW_32 = np.uint64(0xFFFFFFFF)
_LOW_52 = np.uint64(0x000FFFFFFFFFFFFF)
_BYTE = np.uint64(0xFF)
#: PCG64's multiplier (PCG_DEFAULT_MULTIPLIER_128)
_MULTIPLIER = (2549297995355413924 << 64) | 4865540595714422341
_TO_DOUBLE = 1.0 / 9007199254740992.0
_MASK_64 = (1 << 64) - 1


@njit(cache=True)
def _seed_words_of(seed: np.uint32, out: np.ndarray) -> None:
    """``SeedSequence(seed).generate_state(4, np.uint64)`` into ``out``: the pool of four
    words mixed from the seed's one word of entropy, then eight words drawn from the pool
    (numpy's hashmix and mix, in uint32 arithmetic)."""
    hash_const = np.uint32(_INIT_A)
    pool = np.zeros(4, dtype=np.uint32)
    for i in range(4):
        value = seed if i == 0 else np.uint32(0)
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
        out[i] = halves[0] | (halves[1] << _U32)  # little-endian pairs


@njit("uint64[:, :](uint32[:])", cache=True)
def seed_words(seeds: np.ndarray) -> np.ndarray:
    """SeedSequence's four words for each 32-bit seed."""
    out = np.empty((len(seeds), 4), dtype=np.uint64)
    for n in range(len(seeds)):
        _seed_words_of(seeds[n], out[n])
    return out


def _lcg_step(typingctx, hi, lo, inc_hi, inc_lo):
    """The LCG's next state, state * multiplier + increment (mod 2**128), in halves:
    LLVM's 128-bit integers, which compile to the machine's 64x64->128 multiply, as
    numpy's C does."""
    u64 = types.uint64
    signature = types.UniTuple(u64, 2)(u64, u64, u64, u64)

    def codegen(context, builder, sig, args):
        wide = ir.IntType(128)

        def joined(high, low):
            return builder.or_(builder.shl(builder.zext(high, wide), ir.Constant(wide, 64)),
                               builder.zext(low, wide))
        state = builder.add(builder.mul(joined(args[0], args[1]),
                                        ir.Constant(wide, _MULTIPLIER)),
                            joined(args[2], args[3]))
        halves = [builder.trunc(builder.lshr(state, ir.Constant(wide, 64)), ir.IntType(64)),
                  builder.trunc(state, ir.IntType(64))]
        return context.make_tuple(builder, sig.return_type, halves)
    return signature, codegen


_advanced: Any = intrinsic(_lcg_step)  # Any: mypy reads numba's decorator, not the call


@njit(cache=True, inline="always")
def _output(hi: np.uint64, lo: np.uint64) -> np.uint64:
    """PCG64's XSL-RR output of a state."""
    xored, rotation = hi ^ lo, hi >> _U58
    return (xored >> rotation) | (xored << ((_U64 - rotation) & _U63))


@njit(cache=True, inline="always")
def _to_double(bits: np.uint64) -> float:
    return np.float64(bits >> _U11) * _TO_DOUBLE


@njit(cache=True)
def next_uint64(states: np.ndarray, k: int) -> np.uint64:
    """PCG64's next 64 bits: a step, then the output of the new state."""
    hi, lo = _advanced(states[k, STATE_HI], states[k, STATE_LO], states[k, INC_HI],
                       states[k, INC_LO])
    states[k, STATE_HI], states[k, STATE_LO] = hi, lo
    return _output(hi, lo)


@njit(cache=True)
def next_uint32(states: np.ndarray, k: int) -> np.uint64:
    """The low half of a fresh 64-bit draw, or the high half a previous call kept."""
    if states[k, HAS_UINT32]:
        states[k, HAS_UINT32] = _U0
        return states[k, UINTEGER]
    drawn = next_uint64(states, k)
    states[k, HAS_UINT32] = _U1
    states[k, UINTEGER] = drawn >> _U32
    return drawn & _LOW_32


@njit(cache=True)
def next_double(states: np.ndarray, k: int) -> float:
    return _to_double(next_uint64(states, k))


@njit(cache=True, inline="always")
def _ziggurat(hi, lo, inc_hi, inc_lo):
    """numpy's ziggurat (``random_standard_normal``) from the state (hi, lo): (the draw,
    the state after it)."""
    while True:
        hi, lo = _advanced(hi, lo, inc_hi, inc_lo)
        r = _output(hi, lo)
        idx = np.int64(r & _BYTE)
        r >>= _U8
        rabs = (r >> _U1) & _LOW_52
        x = np.float64(rabs) * wi_double[idx]
        if r & _U1:
            x = -x
        if rabs < ki_double[idx]:
            return x, hi, lo
        if idx == 0:
            while True:
                hi, lo = _advanced(hi, lo, inc_hi, inc_lo)
                xx = -ziggurat_nor_inv_r * np.log1p(-_to_double(_output(hi, lo)))
                hi, lo = _advanced(hi, lo, inc_hi, inc_lo)
                yy = -np.log1p(-_to_double(_output(hi, lo)))
                if yy + yy > xx * xx:
                    if (rabs >> _U8) & _U1:
                        return -(ziggurat_nor_r + xx), hi, lo
                    return ziggurat_nor_r + xx, hi, lo
        hi, lo = _advanced(hi, lo, inc_hi, inc_lo)
        if ((fi_double[idx - 1] - fi_double[idx]) * _to_double(_output(hi, lo))
                + fi_double[idx]) < np.exp(-0.5 * x * x):
            return x, hi, lo


@njit(cache=True)
def normals(states: np.ndarray, k: int, loc: float, scale: float, out: np.ndarray) -> None:
    """``out[:] = Generator.normal(loc, scale, len(out))`` from row ``k``."""
    hi, lo = states[k, STATE_HI], states[k, STATE_LO]
    inc_hi, inc_lo = states[k, INC_HI], states[k, INC_LO]
    for i in range(len(out)):
        x, hi, lo = _ziggurat(hi, lo, inc_hi, inc_lo)
        out[i] = loc + scale * x
    states[k, STATE_HI], states[k, STATE_LO] = hi, lo


@njit(cache=True)
def integers(states: np.ndarray, k: int, n: int) -> int | np.int64:
    """``Generator.integers(n)``, ``1 <= n <= 2**32``: Lemire's method on 32-bit draws
    (none for n = 1)."""
    span = np.uint64(n - 1)  # numpy's inclusive range
    if span == _U0:
        return 0
    if span == _LOW_32:
        return np.int64(next_uint32(states, k))
    bound = span + _U1
    product = next_uint32(states, k) * bound
    leftover = product & _LOW_32
    if leftover < bound:
        threshold = (_LOW_32 - span) % bound
        while leftover < threshold:
            product = next_uint32(states, k) * bound
            leftover = product & _LOW_32
    return np.int64(product >> _U32)


@njit(cache=True)
def seed(states: np.ndarray, k: int, value: int) -> None:
    """Row ``k`` becomes ``default_rng(value)``'s state, ``0 <= value < 2**32``: PCG64's
    seeding (``pcg64_set_seed``) from SeedSequence's words, an LCG step around the
    initial state."""
    words = np.empty(4, dtype=np.uint64)
    _seed_words_of(np.uint32(value), words)
    states[k, INC_HI] = (words[2] << _U1) | (words[3] >> _U63)
    states[k, INC_LO] = (words[3] << _U1) | _U1
    hi, lo = _advanced(_U0, _U0, states[k, INC_HI], states[k, INC_LO])
    lo += words[1]
    hi += words[0] + (_U1 if lo < words[1] else _U0)
    states[k, STATE_HI], states[k, STATE_LO] = _advanced(hi, lo, states[k, INC_HI],
                                                         states[k, INC_LO])
    states[k, HAS_UINT32], states[k, UINTEGER] = _U0, _U0


def state_of(generator: np.random.Generator) -> np.ndarray:
    """A PCG64 generator's state as a row (ValueError for another bit generator)."""
    state = generator.bit_generator.state
    if state["bit_generator"] != "PCG64":
        raise ValueError(f"a PCG64 generator, not {state['bit_generator']}")
    words = state["state"]
    return np.array([words["state"] >> 64, words["state"] & _MASK_64, words["inc"] >> 64,
                     words["inc"] & _MASK_64, state["has_uint32"], state["uinteger"]],
                    dtype=np.uint64)


def generator_of(row: np.ndarray) -> np.random.Generator:
    """The numpy generator in the state ``row`` holds."""
    bit_generator = np.random.PCG64()
    bit_generator.state = {
        "bit_generator": "PCG64", "has_uint32": int(row[HAS_UINT32]),
        "uinteger": int(row[UINTEGER]),
        "state": {"state": (int(row[STATE_HI]) << 64) | int(row[STATE_LO]),
                  "inc": (int(row[INC_HI]) << 64) | int(row[INC_LO])}}
    return np.random.Generator(bit_generator)
