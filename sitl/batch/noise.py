"""The engine's sensor noise: standard normal draws from a counter, each vehicle its own stream.

Bits: SplitMix64 (Steele, Lea and Flood, "Fast splittable pseudorandom number generators",
OOPSLA 2014; its finaliser is Stafford's Mix13) at position ``seed * 2^32 + k`` of its Weyl
sequence. A stream is then two floats of the vehicle's scratch, its seed and its count ``k``, and
the streams of two seeds never overlap within 2^32 draws.

Normals: Marsaglia and Tsang's ziggurat ("The ziggurat method for generating random variables",
J. Stat. Softw. 5(8), 2000) with 128 layers. A draw is one 64-bit word: its low 7 bits pick the
layer and its high 32 the signed abscissa, so the two are independent (the paper's RNOR took
both from one 32-bit word). 98.8 % of draws end at the first comparison; the rest use the
wedge's or the tail's exact test.

Why not numba's ``np.random.standard_normal``: it costs about 28 ns a draw on this machine (a
call into numba's helper library for the thread's Mersenne Twister, then a polar method with a
logarithm). A realistic flight draws nine a tick for its IMU, and those draws were a third of
what a sensing tick cost, more than the EKF's steps. Here a draw costs a few ns.
"""

from __future__ import annotations

import math

import numpy as np

from fc.kernels.jit import njit

_GAMMA = np.uint64(0x9E3779B97F4A7C15)  # 2^64 / the golden ratio, odd: the Weyl sequence's step
_GAMMA_INVERSE = np.uint64(pow(0x9E3779B97F4A7C15, -1, 2**64))  # its inverse modulo 2^64
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S11, _S27, _S30, _S31, _S32 = (np.uint64(n) for n in (11, 27, 30, 31, 32))
_LAYER_MASK = np.uint64(127)
_UNIT = 2.0**-53
_HALF_WORD = 2.0**31

SEED, COUNT = 0, 1
"""A stream's two floats: its seed (an integer in [0, 2^32)) and the draws made from it."""
STREAM_SIZE = 2

ZIGGURAT_R = 3.442619855899
"""Where the base layer's tail starts (128 layers of area 9.91256303526217e-3 each)."""


def _ziggurat_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The layers' acceptance bounds ``k`` (of |abscissa| in units of 2^-31), widths ``w`` (an
    abscissa's scale) and densities ``f`` at their edges (Marsaglia and Tsang's ``zigset``)."""
    v = 9.91256303526217e-3
    k, w, f = np.zeros(128), np.zeros(128), np.zeros(128)
    d = t = ZIGGURAT_R
    q = v / math.exp(-0.5 * d * d)
    k[0] = d / q * _HALF_WORD
    w[0], w[127] = q / _HALF_WORD, d / _HALF_WORD
    f[0], f[127] = 1.0, math.exp(-0.5 * d * d)
    for i in range(126, 0, -1):
        d = math.sqrt(-2.0 * math.log(v / d + math.exp(-0.5 * d * d)))
        k[i + 1] = d / t * _HALF_WORD
        t = d
        f[i] = math.exp(-0.5 * d * d)
        w[i] = d / _HALF_WORD
    return k, w, f


_K, _W, _F = _ziggurat_tables()


@njit
def _word(x: np.uint64) -> np.uint64:
    """The stream's 64 bits at Weyl position ``x`` (SplitMix64's finaliser)."""
    z = (x ^ (x >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    return z ^ (z >> _S31)


@njit
def _unit(x: np.uint64) -> float:
    """A uniform draw on [0, 1), in steps of 2^-53, from the word at ``x``."""
    return float(_word(x) >> _S11) * _UNIT


@njit
def _normal_at(x: np.uint64) -> tuple[float, np.uint64]:
    """A standard normal draw (the ziggurat) from the words at ``x`` on, and the position after
    the words it used."""
    while True:
        z = _word(x)
        x += _GAMMA
        i = int(z & _LAYER_MASK)
        j = float(np.int64(z >> _S32) - 2147483648)  # signed, in [-2^31, 2^31)
        if abs(j) < _K[i]:
            return j * _W[i], x
        if i == 0:  # the tail beyond R, by Marsaglia's exponential test
            while True:
                a = -math.log(1.0 - _unit(x)) / ZIGGURAT_R
                b = -math.log(1.0 - _unit(x + _GAMMA))
                x += _GAMMA + _GAMMA
                if b + b >= a * a:
                    return (ZIGGURAT_R + a if j > 0.0 else -ZIGGURAT_R - a), x
        v = j * _W[i]
        u = _unit(x)
        x += _GAMMA
        if _F[i] + u * (_F[i - 1] - _F[i]) < math.exp(-0.5 * v * v):
            return v, x


@njit
def _position(stream: np.ndarray, at: int) -> np.uint64:
    """The stream's Weyl position: its seed's 2^32 draws, then its count."""
    return ((np.uint64(stream[at + SEED]) << _S32) | np.uint64(stream[at + COUNT])) * _GAMMA


@njit
def _advance(stream: np.ndarray, at: int, start: np.uint64, x: np.uint64) -> None:
    """Count the words drawn between positions ``start`` and ``x`` (the step's inverse brings
    their difference back to a count)."""
    stream[at + COUNT] += float((x - start) * _GAMMA_INVERSE)


@njit
def uniform(stream: np.ndarray, at: int) -> float:
    """The next draw of the stream at ``stream[at : at + STREAM_SIZE]``, uniform on [0, 1) in
    steps of 2^-53."""
    x = _position(stream, at)
    stream[at + COUNT] += 1.0
    return _unit(x)


@njit
def normal(stream: np.ndarray, at: int) -> float:
    """The next standard normal draw of the stream."""
    start = _position(stream, at)
    value, x = _normal_at(start)
    _advance(stream, at, start, x)
    return value


@njit
def normals_into(stream: np.ndarray, at: int, out: np.ndarray, first: int, count: int) -> None:
    """``count`` standard normal draws of the stream into ``out[first : first + count]``: the
    stream's position read and written once (a store and a load a draw cost as much as the draw)."""
    start = _position(stream, at)
    x = start
    for i in range(count):
        out[first + i], x = _normal_at(x)
    _advance(stream, at, start, x)


@njit
def start_stream(stream: np.ndarray, at: int, seed: int) -> None:
    """The stream at ``stream[at]`` started from ``seed``, an integer in [0, 2^32) (a flight's
    noise seed, ``groundstation.campaign.draws``)."""
    stream[at + SEED] = float(seed)
    stream[at + COUNT] = 0.0
