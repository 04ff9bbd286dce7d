"""The learners' random numbers: xoshiro256+ (Blackman & Vigna), written out in plain Python.

Each run owns one stream: a state of four 64-bit words, seeded from numpy's `SeedSequence` and kept in the
learner state (`LearnerState.rng`, saved with it). A uniform in [0, 1) is the top 53 bits of the sum of the
first and last words, times 2^-53. `kernels.py` draws the same numbers inline (tested equal), so the readable
learner and the compiled one make the same run from the same state, and a saved run resumes bit for bit.
"""

from __future__ import annotations

import numpy as np

_MASK = (1 << 64) - 1


def seed_state(seed) -> np.ndarray:
    """A stream's initial state (4 uint64 words, never all zero) from a `SeedSequence`, or anything
    `np.random.SeedSequence` accepts as entropy (an int, a list of ints)."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    words = ss.generate_state(4, np.uint64)
    if not words.any():  # the one state xoshiro cannot leave (probability 2^-256)
        words[0] = 1
    return words


def _rotl(x: int, k: int) -> int:
    return ((x << k) | (x >> (64 - k))) & _MASK


class Xoshiro256Plus:
    """`random()` draws the next uniform from a state array (4 uint64), updating it in place."""

    def __init__(self, state: np.ndarray):
        if state.dtype != np.uint64 or state.shape != (4,):
            raise ValueError("a xoshiro256+ state is 4 uint64 words")
        self.state = state
        self._s = [int(w) for w in state]

    def random(self) -> float:
        s = self._s
        result = (s[0] + s[3]) & _MASK
        t = (s[1] << 17) & _MASK
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = _rotl(s[3], 45)
        self.state[:] = s
        return (result >> 11) * 2.0**-53


def uniforms(state: np.ndarray, n: int) -> np.ndarray:
    """The next n uniforms of a stream (advances `state`)."""
    g = Xoshiro256Plus(state)
    return np.array([g.random() for _ in range(n)])
