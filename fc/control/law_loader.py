"""Finding a control law by name, by file or by module, checking it, and compiling its tick.

``--controller`` (``gcs sim``, ``gcs paper``, ``fc``, a campaign's ``controllers``) takes

- a built-in name (``proposed``, ``nonlinear1``, ...), or a name that an installed package adds
  through the ``quadsitl.controllers`` entry-point group (its value ``package.module`` or
  ``package.module:OBJECT``);
- a path to a ``.py`` file (relative to the campaign file in a campaign);
- ``package.module`` or ``package.module:OBJECT`` of an importable module.

Each is checked before anything flies (``LawError``: one line that names the file, the line
where known, and what was expected): the declarations of ``fc.control.contract``, then one tick
at hover, compiled as it will fly.

A file's law is imported under a module name that carries the hash of its text, so numba's
on-disk cache of a tick (and of the batched engine's loop around it) is the cache of that text,
and a law pickles as its text: Dask workers that cannot see the file rebuild it from that.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import math
import os
import re
import sys
import traceback
from collections.abc import Callable, Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from fc.control import contract
from fc.control.contract import TICK_ARGUMENTS, ControlLaw, Gain
from fc.kernels.jit import backend, cache_root

ENTRY_POINT_GROUP = "quadsitl.controllers"
BUILTIN_LAWS: dict[str, str] = {
    "proposed": "fc.control.controllers.proposed:LAW",
    "nonlinear1": "fc.control.controllers.nonlinear1:LAW",
    "nonlinear2": "fc.control.controllers.nonlinear2:LAW",
    "nonlinear3": "fc.control.controllers.nonlinear3:LAW",
    "nonlinear2-derived": "fc.control.controllers.nonlinear2:LAW_DERIVED",
    "indi": "fc.control.controllers.indi:LAW",
    "proposed-robust": "fc.control.controllers.proposed_robust:LAW",
    "cascade": "fc.control.controllers.cascade:LAW",
}
"""The paper's four, plus Nonlinear2 as derived (its printed law is not the derivation), then the
robust laws of docs/findings.md ("Robust laws"). FC_CTRL numbers them in this order: append only."""
MAX_MEMORY = 4096
USER_PARAMETER_PREFIX = "U_"
MAX_PARAMETER = 16  # MAVLink's param_id


class LawError(ValueError):
    """A law that cannot be flown: the message is one line, where and what was expected."""


def builtin_names() -> tuple[str, ...]:
    return tuple(BUILTIN_LAWS)


def installed_laws() -> dict[str, importlib.metadata.EntryPoint]:
    """The laws installed packages add (entry-point group ``quadsitl.controllers``)."""
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def law_names() -> tuple[str, ...]:
    """Every law that a bare name selects: the built-ins, then the installed ones."""
    return (*BUILTIN_LAWS, *(n for n in installed_laws() if n not in BUILTIN_LAWS))


_LOADED: dict[tuple[str, str], ControlLaw] = {}


def looks_like_name(spec: str) -> bool:
    """A bare name (``proposed``), not a file (``my_law.py``) nor a module (``pkg.mod[:NAME]``)."""
    return not (spec.endswith(".py") or "/" in spec or "\\" in spec or "." in spec or ":" in spec)


def load_law(spec: str | ControlLaw, base: Path | None = None) -> ControlLaw:
    """The law ``spec`` names (see the module docstring); a file path is relative to ``base``."""
    if isinstance(spec, ControlLaw):
        return spec
    if not isinstance(spec, str) or not spec.strip():
        raise LawError(f"controller {spec!r}: expected a name ({', '.join(law_names())}), a .py file or module:NAME")
    spec = spec.strip()
    if spec in BUILTIN_LAWS:
        return _object_law(BUILTIN_LAWS[spec], spec)
    if spec.endswith(".py") or "/" in spec or "\\" in spec:
        path = Path(spec).expanduser()
        if base is not None and not path.is_absolute():
            path = base / path
        return law_from_file(path)
    installed = installed_laws()
    if spec in installed:
        return _object_law(installed[spec].value, f"{spec} (entry point {installed[spec].value})")
    if re.fullmatch(r"[A-Za-z_][\w.]*(:[A-Za-z_]\w*)?", spec) and ("." in spec or ":" in spec):
        return _object_law(spec, spec)
    raise LawError(
        f"unknown controller '{spec}': choose one of {', '.join(law_names())}, a .py file, or package.module[:NAME]"
    )


def law_from_file(path: Path) -> ControlLaw:
    if not path.is_file():
        raise LawError(f"{path}: no such controller file")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise LawError(f"{path}: cannot read it ({exc})") from None
    return law_from_text(text, str(path))


def law_from_text(text: str, filename: str) -> ControlLaw:
    """The law of a file's ``text``; ``filename`` names it in messages (it need not exist here).

    The text is imported from a copy in the user's cache named by its hash, where numba keeps
    its compiled tick; an unchanged file is imported once per process."""
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    key = ("text", digest + filename)
    stem = re.sub(r"\W", "_", Path(filename).stem) or "law"
    module_name = f"quadsitl_law_{stem}_{digest}"
    if key in _LOADED:
        copy = cache_root("laws") / f"{module_name}.py"
        with contextlib.suppress(OSError):
            if copy.exists():
                os.utime(copy)  # used now: the pruning keeps it
            else:  # pruned by another process meanwhile: numba's cache needs the file again
                copy.write_text(text, encoding="utf-8")
        return _LOADED[key]
    try:
        compile(text, filename, "exec")
    except SyntaxError as exc:
        raise LawError(f"{filename}:{exc.lineno}: syntax error: {exc.msg}") from None
    copy = cache_root("laws") / f"{module_name}.py"
    if not copy.exists():
        tmp = copy.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(copy)
        prune_law_cache(stem)
    else:
        with contextlib.suppress(OSError):
            os.utime(copy)  # used now: the pruning keeps the versions used last
    code = compile(text, str(copy), "exec")  # numba's cache needs a file that exists where it runs
    module = ModuleType(module_name)
    module.__file__ = str(copy)
    sys.modules[module_name] = module
    try:
        exec(code, module.__dict__)
    except Exception as exc:
        del sys.modules[module_name]
        raise LawError(f"{filename}:{_line_in(exc, str(copy))}: does not import: {_one_line(exc)}") from None
    law = law_from_namespace(module.__dict__, filename, default_name=Path(filename).stem, file_text=text)
    _LOADED[key] = law
    return law


LAW_VERSIONS_KEPT = 3
"""Versions of one law file whose copies and compiled ticks the cache keeps (docs/controllers.md)."""


def prune_law_cache(stem: str, keep: int = LAW_VERSIONS_KEPT) -> list[str]:
    """Forget all but the ``keep`` versions of the law file named ``stem`` used last: their copies
    in the cache's ``laws/`` and numba's compiled ticks and engine loops of them (``jit/``).
    Returns the module names forgotten. Another process that is flying a forgotten version keeps
    it (its module is loaded); it compiles again only if it loads it again."""
    laws = cache_root("laws")
    pattern = re.compile(rf"^quadsitl_law_{re.escape(stem)}_[0-9a-f]{{16}}\.py$")
    copies = sorted((p for p in laws.iterdir() if pattern.match(p.name)), key=_mtime, reverse=True)
    gone = [p.stem for p in copies[keep:]]
    for name in gone:
        with contextlib.suppress(OSError):
            (laws / f"{name}.py").unlink()
        for compiled in cache_root("jit").glob(f"*/*/{name}.*"):
            with contextlib.suppress(OSError):
                compiled.unlink()
    return gone


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:
        return 0.0


def _object_law(target: str, label: str) -> ControlLaw:
    key = ("object", target)
    if key in _LOADED:
        return _LOADED[key]
    module_name, _, attribute = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:
        raise LawError(f"{label}: module {module_name} does not import: {_one_line(exc)}") from None
    obj: Any = module
    if attribute:
        if not hasattr(module, attribute):
            try:  # package:submodule
                importlib.import_module(f"{module_name}.{attribute}")
            except ModuleNotFoundError:
                raise LawError(f"{label}: module {module_name} has no {attribute}") from None
            except Exception as exc:
                raise LawError(f"{label}: module {module_name}.{attribute} does not import: {_one_line(exc)}") from None
        obj = getattr(module, attribute)
    if isinstance(obj, ControlLaw):
        law = obj
    else:
        namespace = vars(obj) if isinstance(obj, ModuleType) else {n: getattr(obj, n) for n in dir(obj)}
        default = attribute or module_name.rpartition(".")[2]
        law = law_from_namespace(namespace, label, default_name=default)
    _LOADED[key] = law
    return law


def law_from_namespace(
    ns: Mapping[str, Any], where: str, default_name: str, file_text: str | None = None
) -> ControlLaw:
    """A ``ControlLaw`` from a module's declarations (``fc.control.contract``), checked."""
    tick = ns.get("tick")
    if tick is None or not callable(tick):
        raise LawError(f"{where}: no tick function; expected def tick({', '.join(TICK_ARGUMENTS)})")
    line = _def_line(tick)
    py_tick = getattr(tick, "py_func", tick)
    try:
        params = list(inspect.signature(py_tick).parameters.values())
    except (TypeError, ValueError):
        params = []
    positional = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    if len(positional) != len(TICK_ARGUMENTS) or len(params) != len(positional):
        raise LawError(
            f"{where}:{line}: tick takes {len(params)} arguments; expected the {len(TICK_ARGUMENTS)}"
            f" of the contract: tick({', '.join(TICK_ARGUMENTS)})"
        )
    name = ns.get("NAME", default_name)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z][\w.-]*", name):
        raise LawError(f"{where}: NAME = {name!r}: expected a word (letters, digits, '-', '_')")
    gains = ns.get("GAINS", {})
    if not isinstance(gains, Mapping):
        raise LawError(f"{where}: GAINS must be a dict of name -> Gain(default, unit, minimum, maximum, doc)")
    for gain_name, gain in gains.items():
        if not isinstance(gain_name, str) or not gain_name.isidentifier():
            raise LawError(f"{where}: GAINS key {gain_name!r} is not a name")
        if not isinstance(gain, Gain):
            raise LawError(f"{where}: GAINS['{gain_name}'] is {type(gain).__name__}; expected Gain(default, ...)")
        if gain.default is None or not isinstance(gain.default, (int, float)) or not math.isfinite(gain.default):
            raise LawError(f"{where}: gain '{gain_name}' has no default; expected Gain(default=<a finite number>, ...)")
        if not gain.minimum <= gain.default <= gain.maximum:
            raise LawError(
                f"{where}: gain '{gain_name}' default {gain.default:g} is outside its bounds"
                f" [{gain.minimum:g}, {gain.maximum:g}]"
            )
    memory = ns.get("MEMORY", 0)
    if not isinstance(memory, int) or isinstance(memory, bool) or not 0 <= memory <= MAX_MEMORY:
        raise LawError(f"{where}: MEMORY = {memory!r}: expected a whole number of floats in 0..{MAX_MEMORY}")
    check = ns.get("check_rate")
    if check is not None and not callable(check):
        raise LawError(f"{where}: check_rate must be a function check_rate(gains, vehicle, rate_hz)")
    tau = ns.get("CLIMB_TIME_CONSTANT", contract.DEFAULT_CLIMB_TIME_CONSTANT_S)
    if not isinstance(tau, (int, float)) or not (math.isfinite(tau) and tau > 0):
        raise LawError(f"{where}: CLIMB_TIME_CONSTANT = {tau!r}: expected a positive number of seconds")
    law = ControlLaw(
        name=name,
        tick=tick,
        gains=dict(gains),
        memory_size=memory,
        source=where,
        check_rate=check,
        climb_time_constant=lambda values, tau=float(tau): tau,
        doc=(ns.get("__doc__") or "").strip(),
        file_text=file_text,
    )
    parameter_names(law)
    return law


def parameter_names(law: ControlLaw) -> dict[str, str]:
    """Gain -> its MAVLink parameter in ``fc``: declared (``Gain(parameter=...)``) or ``U_<GAIN>``."""
    out: dict[str, str] = {}
    for gain_name, gain in law.gains.items():
        param = gain.parameter or (USER_PARAMETER_PREFIX + gain_name.upper())
        if len(param) > MAX_PARAMETER or not re.fullmatch(r"[A-Z0-9_]+", param):
            raise LawError(
                f"{law.source}: gain '{gain_name}' would be the fc parameter {param}, which is not"
                f" {MAX_PARAMETER} characters of A-Z, 0-9, _ at most; name it with Gain(parameter=...)"
            )
        if param in out.values():
            raise LawError(f"{law.source}: two gains share the fc parameter {param}")
        out[gain_name] = param
    return out


# ---- compiling ----------------------------------------------------------------------------

_JITABLE: set[int] = set()


def _register_jitable(fn: Callable) -> None:
    """Make plain function ``fn`` callable from numba-compiled code, inlined into its caller."""
    if id(fn) in _JITABLE or hasattr(fn, "py_func") or not inspect.isfunction(fn):
        return
    from numba.extending import register_jitable

    register_jitable(inline="always")(fn)
    _JITABLE.add(id(fn))


def _register_law(law: ControlLaw) -> None:
    """The views, the helpers, and every plain function of the law's own module, for numba."""
    for fn in (*contract.VIEWS, *contract.helpers()):
        _register_jitable(fn)
    py_tick = getattr(law.tick, "py_func", law.tick)
    module = sys.modules.get(py_tick.__module__)
    if module is not None and not law.builtin:
        for value in list(vars(module).values()):
            if inspect.isfunction(value) and value.__module__ == module.__name__:
                _register_jitable(value)
    _register_jitable(py_tick)


def engine_tick(law: ControlLaw, caught: bool = False) -> Callable:
    """The tick as the batched engine takes it: a plain function numba knows, which the engine
    compiles alone and calls through its address (``fc.kernels.jit.pointer_kernel``); a function of
    the law's own module, so numba's cache keys it by name (a dispatcher in the engine's closure
    would key it by a random id, and it would never be reused).

    ``caught``: for a guarded law, the tick inside a try, returning 1 when it raised and 0 when it
    returned (``fc.control.contract.CAUGHT_TICK_SIGNATURE``): the engine's guard sees a raise as a
    trip. numba's try/except catches what a called function raises, not what is inlined into the
    try, so the tick is called from it (``_called_tick``)."""
    _register_law(law)
    _restore_copy(law)
    if caught:
        return _caught_tick(law)
    py_tick = getattr(law.tick, "py_func", law.tick)
    if py_tick is not law.tick:
        # a compiled tick (the built-ins'): its module's name for it is the dispatcher, so the plain
        # function would pickle by value, with the random ids of the dispatchers it calls; give it
        # a name of its own in its module, and it pickles by reference, the same in every process
        module = sys.modules[py_tick.__module__]
        alias = f"_{py_tick.__name__}_plain"
        setattr(module, alias, py_tick)
        py_tick.__qualname__ = alias
    return py_tick


def _restore_copy(law: ControlLaw) -> None:
    """numba caches a compiled tick by its source file, which must exist where it compiles: a file
    law's copy (``law_from_text``) removed since it was loaded, by the pruning of another process or
    by hand, is written again from the law's text."""
    module = sys.modules.get(getattr(law.tick, "py_func", law.tick).__module__)
    path = getattr(module, "__file__", None)
    if law.file_text is not None and path and not os.path.exists(path):
        with contextlib.suppress(OSError):
            Path(path).write_text(law.file_text, encoding="utf-8")


_TICK_CALL = "x, sp, w, gains, memory, dt, vp, out"


def _called_tick(law: ControlLaw) -> Callable:
    """The law's tick as a call numba does not inline, in the law's module."""
    py_tick = getattr(law.tick, "py_func", law.tick)
    module = sys.modules[py_tick.__module__]
    name = f"_quadsitl_called_{py_tick.__name__}"
    if name not in vars(module):
        if not hasattr(module, py_tick.__name__):  # an aliased built-in: call it by its alias
            setattr(module, py_tick.__name__, py_tick)
        _define(module, f"def {name}({_TICK_CALL}):\n    {py_tick.__name__}({_TICK_CALL})\n")
        from numba.extending import register_jitable

        register_jitable(inline="never")(vars(module)[name])
    return vars(module)[name]


def _caught_tick(law: ControlLaw) -> Callable:
    """``_called_tick`` inside a try, in the law's module: 1 when it raised, 0 when it returned."""
    called = _called_tick(law)
    module = sys.modules[called.__module__]
    name = called.__name__.replace("_quadsitl_called_", "_quadsitl_caught_", 1)
    if name not in vars(module):
        body = f"try:\n        {called.__name__}({_TICK_CALL})\n    except Exception:\n        return 1\n    return 0\n"
        _define(module, f"def {name}({_TICK_CALL}):\n    {body}")
    return vars(module)[name]


def _define(module, source: str) -> None:
    exec(compile(source, getattr(module, "__file__", "<law>") or "<law>", "exec"), vars(module))


_COMPILED: dict[int, Callable] = {}


def compiled_tick(law: ControlLaw) -> Callable:
    """The tick as Python calls it once a control period (``fc``, ``gcs sim``): a built-in's as
    its kernel backend built it (``fc.kernels.jit``); a user's compiled just in time by numba,
    or plain Python with ``QUADSITL_KERNELS=python``."""
    if law.builtin or backend() == "python":
        return law.tick
    key = id(law.tick)
    if key not in _COMPILED:
        _register_law(law)
        from numba import njit

        from fc.kernels.jit import point_numba_cache

        point_numba_cache()  # the cache of this version of fc's source: the views it inlines

        py_tick = getattr(law.tick, "py_func", law.tick)
        _COMPILED[key] = njit(cache=True, fastmath=False, nogil=True, error_model="numpy")(py_tick)
    return _COMPILED[key]


_SMOKE_TESTED: set = set()


def smoke_test(law: ControlLaw, values: dict[str, float], vehicle, rate_hz: float) -> None:
    """One tick at hover as plain Python (where an index past ``out`` raises), then compiled as
    it will fly: a tick that raises, returns a value, leaves part of the wrench unwritten, or that
    numba cannot compile is refused before anything flies."""
    key = (id(law), tuple(values.items()), rate_hz)
    if key in _SMOKE_TESTED:
        return
    gains = law.gain_array(values, vehicle)
    py_tick = getattr(law.tick, "py_func", law.tick)
    _try_tick(law, py_tick, gains, vehicle, rate_hz, limit_s=PLAIN_TICK_LIMIT_S)
    compiled = compiled_tick(law)
    if compiled is not py_tick:
        _try_tick(law, compiled, gains, vehicle, rate_hz)
    TICK_SECONDS[id(law)] = _time_tick(law, compiled, gains, vehicle, rate_hz)
    _SMOKE_TESTED.add(key)


TICK_SECONDS: dict[int, float] = {}
"""The compiled tick's median time at hover (s), by ``id(law)``, measured by ``smoke_test``."""
TIMING_S = 0.05
"""How long ``smoke_test`` times a tick for at most (a slow tick is timed once)."""
PLAIN_TICK_LIMIT_S = 10.0
"""How long the smoke test's tick as plain Python may run: a hundred times slower than compiled,
a tick at fc's GRD_BUDGET_MS (2 ms) takes a fifth of a second. One that has not returned by then
is an endless loop, refused before it is compiled, let alone flown (compiled, it could not be
stopped: ``groundstation.campaign.watch``)."""


class _TickOverranError(Exception):
    pass


@contextlib.contextmanager
def _time_limit(seconds: float | None):
    """Raise _TickOverranError in the block once ``seconds`` have passed: by SIGALRM in the main
    thread (no cost to the code it stops), by a trace function elsewhere (which slows plain
    Python several times over: a worker's smoke test, not the command line's)."""
    import signal
    import sys
    import threading
    import time

    if seconds is None:
        yield
        return
    if threading.current_thread() is threading.main_thread():

        def overran(signum, frame):
            raise _TickOverranError

        before = signal.signal(signal.SIGALRM, overran)
        signal.setitimer(signal.ITIMER_REAL, seconds)
        try:
            yield
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0.0)
            signal.signal(signal.SIGALRM, before)
        return
    deadline = time.perf_counter() + seconds

    def trace(frame, event, arg):
        if time.perf_counter() > deadline:
            raise _TickOverranError
        return trace

    tracing = sys.gettrace()
    sys.settrace(trace)
    try:
        yield
    finally:
        sys.settrace(tracing)

    return trace


def tick_seconds(law: ControlLaw) -> float | None:
    """The law's tick time at hover as its smoke test measured it (None before one ran)."""
    return TICK_SECONDS.get(id(law))


def _time_tick(law: ControlLaw, tick: Callable, gains: np.ndarray, vehicle, rate_hz: float) -> float:
    """The median of the tick's time at hover, over at most 200 calls or ``TIMING_S``."""
    import time

    from fc.model.signals import hover_state, level_setpoint

    args = (hover_state(1.0), level_setpoint(1.0), np.full(4, vehicle.hover_rotor_speed), gains,
            np.zeros(max(1, law.memory_size)), 1.0 / rate_hz, vehicle.as_array(), np.zeros(4))  # fmt: skip
    times = []
    end = time.perf_counter() + TIMING_S
    with np.errstate(all="ignore"):
        while len(times) < 200 and (not times or time.perf_counter() < end):
            start = time.perf_counter()
            tick(*args)
            times.append(time.perf_counter() - start)
    return float(np.median(times))


def _try_tick(
    law: ControlLaw, tick: Callable, gains: np.ndarray, vehicle, rate_hz: float, limit_s: float | None = None
) -> None:
    """One tick at hover; with ``limit_s`` (plain Python only), stopped and refused past that long."""
    from fc.model.signals import hover_state, level_setpoint

    out = np.full(4, np.nan)
    memory = np.zeros(max(1, law.memory_size))
    rotors = np.full(4, vehicle.hover_rotor_speed)
    where = law.source
    try:
        with np.errstate(all="ignore"), _time_limit(limit_s):
            returned = tick(
                hover_state(1.0), level_setpoint(1.0), rotors, gains, memory, 1.0 / rate_hz, vehicle.as_array(), out
            )
    except _TickOverranError as exc:
        raise LawError(
            f"{where}:{_line_in(exc, where)}: tick did not return within {limit_s:g} s at hover (as plain Python,"
            " before compiling it): an endless loop, or a tick thousands of times slower than fc's"
            " GRD_BUDGET_MS? A tick must return every control period"
        ) from None
    except Exception as exc:
        if type(exc).__module__.startswith("numba"):
            reason = _numba_reason(exc)
            raise LawError(f"{where}:{_numba_line(exc, where)}: numba cannot compile tick: {reason}") from None
        if isinstance(exc, IndexError):
            raise LawError(
                f"{where}:{_line_in(exc, where)}: tick indexes past an array ({_one_line(exc)}): out has 4"
                f" entries [T, tau_x, tau_y, tau_z], memory MEMORY = {law.memory_size}, gains {len(gains)}"
            ) from None
        raise LawError(f"{where}:{_line_in(exc, where)}: tick raised at hover: {_one_line(exc)}") from None
    if returned is not None:
        raise LawError(
            f"{where}:{_def_line(law.tick)}: tick returned {type(returned).__name__}; it must return"
            " nothing and write the wrench [T, tau_x, tau_y, tau_z] into out (4)"
        )
    if not np.all(np.isfinite(out)):
        missing = [i for i in range(4) if not math.isfinite(out[i])]
        raise LawError(
            f"{where}:{_def_line(law.tick)}: tick left out{missing} unwritten or not finite at hover;"
            " it must write all four of [T, tau_x, tau_y, tau_z]"
        )


# ---- messages -----------------------------------------------------------------------------


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _line_in(exc: BaseException, filename: str) -> str:
    """The line of ``filename`` where ``exc`` was raised (the innermost frame in it), or '?'."""
    line = "?"
    copies = str(cache_root("laws"))
    for frame in traceback.extract_tb(exc.__traceback__):
        if frame.filename in (filename, str(Path(filename).resolve())) or frame.filename.startswith(copies):
            line = str(frame.lineno)
    return line


def _def_line(fn: Any) -> str:
    code = getattr(getattr(fn, "py_func", fn), "__code__", None)
    return str(code.co_firstlineno) if code is not None else "?"


def _numba_line(exc: BaseException, filename: str) -> str:
    lines = re.findall(r'File "([^"]+)", line (\d+)', str(exc))
    name = Path(filename).name
    mine = [n for f, n in lines if Path(f).name == name or f.startswith(str(cache_root("laws")))]
    return mine[-1] if mine else (lines[-1][1] if lines else "?")


def _numba_reason(exc: BaseException) -> str:
    text = str(exc)
    text = re.sub(r"\x1b\[[0-9;]*m", "", text)
    for raw in text.splitlines():
        line = raw.strip()
        if line and not line.startswith(("File ", "During:", "^", "- ")) and "Failed in" not in line:
            return line[:200]
    return _one_line(exc)
