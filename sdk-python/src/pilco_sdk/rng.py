"""The SDK's random numbers: the same generator as the Rust SDK's `pilco_gauss::rng::Rng`
(SplitMix64 seeding xoshiro256**, Box–Muller normals), so that a seed draws the same numbers
in a Python plugin as in a Rust one. The integers are exact (masked to 64 bits); the normals go
through `math.log`, `math.sin` and `math.cos`, which inside a component are wasi-libc's (musl's)
and agree with the Rust SDK's to the last bit or nearly (a test in `tests/tests/python.rs`
compares whole episodes).
"""

import math

_M64 = (1 << 64) - 1


def _rotl(x: int, k: int) -> int:
    return ((x << k) | (x >> (64 - k))) & _M64


def _splitmix(state: list) -> int:
    state[0] = (state[0] + 0x9E3779B97F4A7C15) & _M64
    z = state[0]
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _M64
    return z ^ (z >> 31)


class Rng:
    """xoshiro256** generator; `Rng.with_stream(seed, episode)` as the Rust SDK keys draws."""

    __slots__ = ("_s", "_spare")

    def __init__(self, seed: int):
        x = [seed & _M64]
        self._s = [_splitmix(x) for _ in range(4)]
        self._spare = None

    @classmethod
    def with_stream(cls, seed: int, stream: int) -> "Rng":
        """A generator for a (seed, stream) pair, e.g. (run seed, episode index)."""
        mixed = _rotl((stream * 0xD1B54A32D192ED03) & _M64, 17)
        return cls((seed & _M64) ^ mixed)

    def next_u64(self) -> int:
        """Next 64 random bits."""
        s = self._s
        result = (_rotl((s[1] * 5) & _M64, 7) * 9) & _M64
        t = (s[1] << 17) & _M64
        s[2] ^= s[0]
        s[3] ^= s[1]
        s[1] ^= s[2]
        s[0] ^= s[3]
        s[2] ^= t
        s[3] = _rotl(s[3], 45)
        return result

    def uniform(self) -> float:
        """Uniform in [0, 1)."""
        return (self.next_u64() >> 11) * (1.0 / (1 << 53))

    def range(self, lo: float, hi: float) -> float:
        """Uniform in [lo, hi)."""
        return lo + (hi - lo) * self.uniform()

    def normal(self) -> float:
        """Standard normal (Box–Muller; the second draw of a pair is kept for the next call)."""
        if self._spare is not None:
            z, self._spare = self._spare, None
            return z
        u1 = 1.0 - self.uniform()
        u2 = self.uniform()
        r = math.sqrt(-2.0 * math.log(u1))
        th = math.tau * u2
        self._spare = r * math.sin(th)
        return r * math.cos(th)
