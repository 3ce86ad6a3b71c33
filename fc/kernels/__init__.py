"""The kernel machinery: numba just in time, ahead of time, or plain Python (``jit``), and the
ahead-of-time build (``aot``)."""
