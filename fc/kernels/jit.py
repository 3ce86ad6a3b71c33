"""One place that decides how the hot-path kernels run.

The physics step and the control tick must cost a few microseconds, and the kernels stay plain
Python that the tests read. ``QUADSITL_KERNELS`` chooses, per process, how that Python runs:

- ``jit`` (the default): numba compiles each kernel on its first call and caches it on disk
  next to the source. In-process flights (``gcs sim``, ``gcs paper``, the tests) use it. The
  cache lives in a directory named by the hash of every kernel module's source (``cache_key``):
  numba keys its own cache by each file's timestamp alone, so a kernel that calls a kernel of
  another file would keep flying the old callee after that file was edited.
- ``aot``: the ``fc`` and ``sitl`` processes (their entry points select it). The kernels that
  Python calls (``@njit(export=SIGNATURE)``) come from one extension module that numba.pycc
  compiles ahead of time from this same source (``fc/kernels/aot.py``), once, into a cache, in a
  separate process. The running process never imports numba: numba and LLVM cost about
  125 MB resident in any process that runs a JIT-compiled kernel, which a flight controller
  that runs for hours should not carry. Kernels only other kernels call stay plain Python here.
- ``python``: nothing is compiled (slow; a debugger and coverage see every line).

If the ahead-of-time build fails (no C compiler, no Python headers), the process says so once on
stderr and runs the kernels as plain Python: correct, and fast enough for a real-time flight.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import importlib
import importlib.machinery
import importlib.metadata
import importlib.util
import os
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ENV = "QUADSITL_KERNELS"
BACKENDS = ("jit", "aot", "python")
MODULE_NAME = "quadsitl_kernels"
BUILD_TIMEOUT_S = 600
KERNEL_MODULES = (
    "fc.model.frames",
    "fc.control.envelope",
    "fc.model.allocation",
    "fc.control.mixer",
    "fc.control.altitude",
    "fc.model.signals",
    "fc.estimation.alignment",
    "fc.estimation.mahony",
    "fc.estimation.generated",
    "fc.estimation.ekf",
    "fc.control.guard",
    "fc.navigation.position_control",
    "fc.control.controllers.euler",
    "fc.control.controllers.proposed",
    "fc.control.controllers.nonlinear1",
    "fc.control.controllers.nonlinear2",
    "fc.control.controllers.nonlinear3",
    "fc.control.controllers.indi",
    "fc.control.controllers.proposed_robust",
    "fc.control.controllers.cascade",
    "sitl.plant",
    "sitl.sensors",
    "sitl.batch.layout",
    "sitl.batch.air",
    "sitl.batch.noise",
    "sitl.batch.sensing",
    "sitl.batch.loop",
)
"""Every module with ``@njit`` kernels: the ahead-of-time build imports them all, and its cache key
hashes their source."""

EXPORTS: dict[str, tuple[str, Callable]] = {}
"""symbol -> (numba signature, plain Python function), for every ``@njit(export=...)`` kernel."""


def exports() -> dict[str, tuple[str, Callable]]:
    """Every exported kernel, its module imported first."""
    for name in KERNEL_MODULES:
        importlib.import_module(name)
    return EXPORTS


class KernelBuildError(RuntimeError):
    pass


def backend() -> str:
    name = os.environ.get(ENV, "jit")
    if name not in BACKENDS:
        raise SystemExit(f"{ENV}={name!r}: choose one of {', '.join(BACKENDS)}")
    return name


def use(name: str) -> None:
    """Select a backend for this process and its children, unless the environment already chose
    one or a kernel module is already imported (it was decorated under the backend of that time)."""
    if name not in BACKENDS:
        raise ValueError(f"unknown kernel backend {name!r}; choose one of {', '.join(BACKENDS)}")
    if not any(m in sys.modules for m in KERNEL_MODULES):
        os.environ.setdefault(ENV, name)


def njit(
    fn: Callable | None = None,
    *,
    export: str | None = None,
    inline: bool = False,
    refcounted: bool = True,
    signature: tuple[str, ...] = (),
) -> Any:
    """Decorator for hot-path kernels: compiled and cached, no fast-math (results must match the
    plain-Python reading of the same code), and numpy's error model (a division by zero, as in an
    Euler law at pitch 90 deg, gives inf or NaN, which the runner reports, instead of raising).

    ``export``: the numba signature of a kernel that Python code calls, for the ``aot`` backend.
    ``inline``: numba inlines the kernel into every kernel that calls it. For the small kernels of
    the per-tick path (the plant's RK4, the mixer, the control laws): numba otherwise calls them,
    passing each array as a dozen words and checking a status on return, and LLVM cannot
    optimise across the call (the batched engine spent about a third of a tick in such calls).
    ``refcounted=False``: compiled without numba's reference counting of arrays (its ``_nrt``
    flag), and so are the kernels it calls. Every array a kernel passes to an inlined kernel, or
    names twice, costs an atomic increment and decrement, and an atomic is a full barrier to the
    CPU's out-of-order execution: half of the batched engine's time went to them. Such a kernel
    cannot allocate (no ``np.empty``, no slice assignment, no ``copy``): its caller does.
    ``signature``: the numba signatures the kernel is compiled for, when it is loaded (and no
    others). For a kernel that other kernels call with constants (an index, a flag): numba types
    a constant argument as its literal value and compiles the callee once for each value it meets
    (the EKF's scalar fusion was compiled twelve times, 6 s of a cold start).
    """
    if fn is None:
        return lambda f: njit(f, export=export, inline=inline, refcounted=refcounted, signature=signature)
    symbol = f"{fn.__module__}.{fn.__name__}".replace(".", "__")
    if export is not None:
        EXPORTS[symbol] = (export, fn)
    chosen = backend()
    if chosen == "python" or (chosen == "aot" and export is None):
        return fn
    if chosen == "aot":
        return AotKernel(symbol, fn)
    point_numba_cache()
    from numba import njit as numba_njit

    options: dict[str, Any] = {"inline": "always" if inline else "never"}
    if not refcounted:
        options["_nrt"] = False
    compile_now = (list(signature),) if signature else ()
    return numba_njit(*compile_now, cache=True, fastmath=False, nogil=True, error_model="numpy", **options)(fn)


_POINTERS: dict[tuple[Callable, str], Any] = {}


def pointer_kernel(fn: Callable, signature: str) -> Any:
    """``fn`` (a plain function) compiled alone for ``signature`` (numba's ``cfunc``: cached on
    disk, without reference counting), for a kernel that takes it as an argument and calls it
    through its address (numba's first-class functions); under the ``python`` backend, ``fn``.

    So the kernel is compiled once for every function of that signature: the batched engine's
    loop had a law's tick inlined into it, and each law cost the loop's whole compile again (7 s
    of its 12 s on the EKF's loop). The call costs about 20 ns where the inlined tick cost none.
    Made once a process for each function."""
    if backend() == "python":
        return fn
    key = (fn, signature)
    if key not in _POINTERS:
        point_numba_cache()
        from numba import cfunc

        options = {"cache": True, "nopython": True, "fastmath": False, "error_model": "numpy", "_nrt": False}
        _POINTERS[key] = cfunc(signature, **options)(_by_address(fn))
    return _POINTERS[key]


def pointer_cached(fn: Callable) -> bool:
    """Whether numba's on-disk cache holds ``pointer_kernel(fn, ...)`` (loading it then takes a
    fraction of a second); True when nothing is compiled, or numba's cache cannot be read."""
    if backend() != "jit":
        return True
    point_numba_cache()
    try:
        from numba.core.caching import FunctionCache  # what numba's cfunc caches with

        return Path(FunctionCache(_by_address(fn))._cache_file._index_path).exists()
    except Exception:  # numba's cache layout is its own; not knowing, compile where asked
        return True


def _by_address(fn: Callable) -> Callable:
    """``fn`` as a function of its own name in its module: numba's cache names a kernel's files by
    its qualified name, and a kernel compiled from ``fn`` itself is cached under ``fn``'s."""
    import types

    clone = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__, fn.__defaults__, fn.__closure__)
    clone.__qualname__ = f"{fn.__qualname__}_by_address"
    clone.__module__ = fn.__module__
    return clone


_NUMBA_CACHE: str | None = None


def point_numba_cache() -> None:
    """numba's on-disk cache, in a directory of its own for this version of the kernels' source.

    Set in the environment too: numba re-reads its configuration from ``NUMBA_*`` variables
    whenever one changes, and child processes compute the same directory."""
    global _NUMBA_CACHE
    if _NUMBA_CACHE is None:
        root = cache_root("jit")
        key = cache_key()
        directory = root / key
        if not directory.exists():
            directory.mkdir(parents=True, exist_ok=True)
            for old in root.iterdir():  # the caches of earlier sources
                if old.is_dir() and old != directory:
                    shutil.rmtree(old, ignore_errors=True)
        _NUMBA_CACHE = str(directory)
    if os.environ.get("NUMBA_CACHE_DIR") != _NUMBA_CACHE:
        os.environ["NUMBA_CACHE_DIR"] = _NUMBA_CACHE
        from numba.core import config

        config.CACHE_DIR = _NUMBA_CACHE


class AotKernel:
    """A kernel from the ahead-of-time module, loaded (built first if needed) on the first call."""

    __slots__ = ("_fn", "py_func", "symbol")

    def __init__(self, symbol: str, fn: Callable) -> None:
        self.symbol = symbol
        self.py_func = fn
        self._fn: Callable | None = None

    def __call__(self, *args: Any) -> Any:
        fn = self._fn
        if fn is None:
            module = compiled_module()
            fn = self._fn = getattr(module, self.symbol) if module is not None else self.py_func
        return fn(*args)


_MODULE: Any = None
_LOADED = False


def compiled_module() -> Any:
    """The ahead-of-time kernel module, built on first use; None when it cannot be built."""
    global _MODULE, _LOADED
    if not _LOADED:
        _LOADED = True
        try:
            _MODULE = _load_or_build()
        except KernelBuildError as exc:
            print(f"quadsitl: {exc}; running the kernels as plain Python (slower)", file=sys.stderr, flush=True)
    return _MODULE


_CACHE_KEY: str | None = None


def cache_key() -> str:
    """Changes whenever a kernel's source, this file, the build, numba or Python changes."""
    global _CACHE_KEY
    if _CACHE_KEY is None:
        _CACHE_KEY = _hash_sources()
    return _CACHE_KEY


def _kernel_source(name: str) -> Path:
    """The file of kernel module ``name``, found without importing it (this runs while the kernel
    modules are being imported)."""
    package, _, rest = name.partition(".")
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        raise KernelBuildError(f"kernel package {package} not found")
    path = Path(next(iter(spec.submodule_search_locations))).joinpath(*rest.split(".")).with_suffix(".py")
    if not path.is_file():
        raise KernelBuildError(f"kernel module {name} not found at {path}")
    return path


def _hash_sources() -> str:
    h = hashlib.sha256()
    sources = [Path(__file__), Path(__file__).with_name("aot.py")]
    sources += [_kernel_source(name) for name in KERNEL_MODULES]
    for path in sources:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    try:
        numba_version = importlib.metadata.version("numba")
    except importlib.metadata.PackageNotFoundError:
        numba_version = "none"
    h.update(f"{numba_version} {sys.version} {sys.platform} {os.uname().machine}".encode())
    return h.hexdigest()[:16]


def cache_root(kind: str = "aot") -> Path:
    """Next to the source, as numba's cache is; the user's cache when the package is read-only."""
    here = Path(__file__).resolve().parent / "__pycache__" / kind
    with contextlib.suppress(OSError):
        here.mkdir(parents=True, exist_ok=True)
        if os.access(here, os.W_OK):
            return here
    user = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "quadsitl" / kind
    user.mkdir(parents=True, exist_ok=True)
    return user


def _load_or_build() -> Any:
    root = cache_root()
    directory = root / cache_key()
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    path = directory / f"{MODULE_NAME}{suffix}"
    if not path.exists():
        with open(root / "build.lock", "w") as lock:  # fc and its plant start together: one builds
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not path.exists():
                _build(directory)
                for old in root.iterdir():  # earlier sources' builds
                    if old.is_dir() and old != directory:
                        shutil.rmtree(old, ignore_errors=True)
    spec = importlib.util.spec_from_file_location(MODULE_NAME, path)
    if spec is None or spec.loader is None:
        raise KernelBuildError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _build(directory: Path) -> None:
    print("quadsitl: compiling the kernels ahead of time (once, about 20 s)...", file=sys.stderr, flush=True)
    staging = directory.with_name(f"{directory.name}.tmp{os.getpid()}")  # an orphaned build has its own
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    env = {**os.environ, ENV: "jit"}
    try:
        done = subprocess.run(
            [sys.executable, "-m", "fc.kernels.aot", str(staging)],
            env=env,
            capture_output=True,
            text=True,
            check=False,
            timeout=BUILD_TIMEOUT_S,
        )
    except subprocess.TimeoutExpired:
        shutil.rmtree(staging, ignore_errors=True)
        raise KernelBuildError(f"the ahead-of-time kernel build took over {BUILD_TIMEOUT_S} s") from None
    if done.returncode != 0:
        shutil.rmtree(staging, ignore_errors=True)
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
        raise KernelBuildError(f"the ahead-of-time kernel build failed: {tail[0]}")
    shutil.rmtree(directory, ignore_errors=True)
    staging.rename(directory)  # appears whole or not at all
