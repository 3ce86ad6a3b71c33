"""Build the ahead-of-time kernel module of the ``aot`` backend (see ``fc.kernels.jit``).

    QUADSITL_KERNELS=jit python -m fc.kernels.aot OUT_DIR

``fc.kernels.jit`` runs this in a child process the first time an ``fc`` or ``sitl`` process needs the
kernels, so that numba and LLVM are loaded only here, and freed when the build ends. Every
``@njit(export=SIGNATURE)`` kernel becomes a function of one extension module, compiled by
numba.pycc from the same Python source and with the same options as the JIT kernels.
"""

from __future__ import annotations

import sys
import warnings

from fc.kernels import jit


def build(out_dir: str) -> None:
    if jit.backend() != "jit":
        raise SystemExit(f"fc.kernels.aot: run with {jit.ENV}=jit (the build compiles the kernels with numba)")
    kernels = jit.exports()
    warnings.simplefilter("ignore")  # numba.pycc is deprecated in favour of a successor not yet released
    from numba.pycc import CC, compiler

    class NumpyErrorFlags(compiler.Flags):
        """pycc compiles the exported bodies with Python's error model; the JIT kernels use numpy's."""

        def __init__(self, *args, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self.error_model = "numpy"

    compiler.Flags = NumpyErrorFlags
    cc = CC(jit.MODULE_NAME)
    cc.output_dir = out_dir
    for symbol, (signature, fn) in kernels.items():
        cc.export(symbol, signature)(fn)
    cc.compile()


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    build(sys.argv[1])
