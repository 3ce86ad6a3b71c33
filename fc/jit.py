"""One place that decides how the hot-path kernels are compiled.

The physics step and the control tick must cost a few microseconds; numba compiles the same
Python the tests read. ``NUMBA_DISABLE_JIT=1`` runs every kernel as plain Python (slow, but a
debugger and coverage see it). Kernels are cached next to their source after the first compile.
"""

from numba import njit as _njit

njit = _njit(cache=True, fastmath=False, nogil=True, error_model="numpy")
"""Decorator for hot-path kernels: compiled, cached on disk, no fast-math (results must match
the plain-Python reading of the same code), and numpy's error model: a division by zero (an
Euler law at pitch 90 deg) gives inf or NaN, which the runner reports, instead of raising."""
