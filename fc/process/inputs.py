"""Reading what users give us, with errors that say what was wrong and where: TOML files and
command-line values (one place, for fc, sitl and gcs alike)."""

from __future__ import annotations

import argparse
import hashlib
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def read_toml(path: str | Path, kind: str) -> dict[str, Any]:
    """The table of a TOML file; a missing, unreadable or invalid file is a ValueError naming it."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"{path}: no such {kind} file") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the {kind} file ({exc.__class__.__name__})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML ({exc})") from None


def positive_number(text: str) -> float:
    """argparse type: a finite number above zero."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a positive number, got '{text}'")
    return value


def endpoint(text: str) -> tuple[str, int]:
    """argparse type: ``PORT`` or ``HOST:PORT`` (host defaults to 127.0.0.1)."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host = "127.0.0.1"
    try:
        number = int(port)
    except ValueError:
        number = -1
    if not 0 < number < 65536:
        raise argparse.ArgumentTypeError(f"expected PORT or HOST:PORT with a port in 1-65535, got '{text}'")
    return host or "127.0.0.1", number


def system_id(text: str) -> int:
    """argparse type: a MAVLink system id of a vehicle, 1-254 (255 is a ground station's)."""
    try:
        number = int(text)
    except ValueError:
        number = 0
    if not 1 <= number <= 254:
        raise argparse.ArgumentTypeError(f"expected a system id in 1-254, got '{text}'")
    return number


def signing_key(text: str) -> bytes:
    """argparse type: a MAVLink 2 signing key. 64 hex digits are the 32-byte key itself; any other
    text is a passphrase, hashed with SHA-256 as MAVProxy's ``signing setup`` does; ``@FILE``
    reads either from the first line of FILE (a key on the command line shows in ``ps``)."""
    if text.startswith("@"):
        try:
            text = Path(text[1:]).read_text(encoding="utf-8").splitlines()[0].strip() if text[1:] else ""
        except (OSError, UnicodeDecodeError, IndexError) as exc:
            reason = getattr(exc, "strerror", None) or "empty"
            raise argparse.ArgumentTypeError(f"cannot read a signing key from {text[1:]}: {reason}") from None
    if not text:
        raise argparse.ArgumentTypeError("the signing key is empty")
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode()).digest()


def probability(text: str) -> float:
    """argparse type: a probability in [0, 1)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"expected a probability in [0, 1), got '{text}'")
    return value


def milliseconds(text: str) -> float:
    """argparse type: a delay in milliseconds, 0 to 5000."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0.0 <= value <= 5000.0:
        raise argparse.ArgumentTypeError(f"expected milliseconds in [0, 5000], got '{text}'")
    return value


SENSOR_FAULT_KINDS = ("nan-accel", "inf-gyro", "nan-mag", "nan-baro", "nan-truth", "gps-jump", "gps-loss", "baro-stuck")
"""Bad sensor data the plant can send on demand (``sitl.sensor_faults``)."""


@dataclass(frozen=True)
class SensorFault:
    """One kind of bad data from vehicle time ``start_s`` for ``seconds``."""

    kind: str
    start_s: float
    seconds: float

    def active(self, t: float) -> bool:
        return self.start_s <= t < self.start_s + self.seconds

    def argument(self) -> str:
        return f"{self.kind}:{self.start_s:g}:{self.seconds:g}"


def sensor_fault(text: str) -> SensorFault:
    """argparse type: ``KIND:START:SECONDS``."""
    parts = text.split(":")
    try:
        kind, start, seconds = parts[0], float(parts[1]), float(parts[2])
    except (IndexError, ValueError):
        kind, start, seconds = "", math.nan, math.nan
    if len(parts) != 3 or kind not in SENSOR_FAULT_KINDS or not (start >= 0 and seconds > 0):
        raise argparse.ArgumentTypeError(
            f"expected KIND:START:SECONDS with KIND one of {', '.join(SENSOR_FAULT_KINDS)} and times in"
            f" seconds, got '{text}'"
        )
    return SensorFault(kind, start, seconds)


FAULT_OPTIONS = ("drop", "duplicate", "reorder", "delay_ms", "fault_seed", "sensor_faults")


def add_fault_options(p: argparse.ArgumentParser) -> None:
    """The plant-link fault options of ``sitl``, which ``fc`` takes too and passes on to its plant."""
    g = p.add_argument_group("plant-link faults (seeded, both directions; docs/reliability.md)")
    g.add_argument("--drop", type=probability, default=0.0, metavar="P", help="lose each datagram with probability P")
    g.add_argument("--duplicate", type=probability, default=0.0, metavar="P", help="send a datagram twice (P)")
    g.add_argument("--reorder", type=probability, default=0.0, metavar="P", help="hold one behind the next (P)")
    g.add_argument(
        "--delay", dest="delay_ms", type=milliseconds, default=0.0, metavar="MS", help="deliver each MS ms late"
    )
    g.add_argument("--fault-seed", type=int, default=0, metavar="N", help="seed of the fault draws (default 0)")
    g.add_argument(
        "--sensor-fault",
        dest="sensor_faults",
        type=sensor_fault,
        action="append",
        default=[],
        metavar="KIND:START:S",
        help="spoil the plant's samples from vehicle time START for S seconds (repeatable):"
        f" {', '.join(SENSOR_FAULT_KINDS)}",
    )


def fault_arguments(values: dict) -> list[str]:
    """The command-line words that give a plant process the same faults (only those set)."""
    words = []
    for fault in values.get("sensor_faults", []):
        words += ["--sensor-fault", fault.argument()]
    for name in FAULT_OPTIONS:
        value = values.get(name, 0)
        if name == "sensor_faults":
            continue
        if value:
            flag = "--delay" if name == "delay_ms" else "--" + name.replace("_", "-")
            words += [flag, repr(value)]
    return words


def controller_argument(value: str) -> str:
    """``--controller``: a law's name, a .py file or package.module[:NAME]; an unknown bare name is
    the parser's error (a file or module is checked when it is loaded, before anything flies)."""
    from fc.control.law_loader import law_names, looks_like_name

    if looks_like_name(value) and value not in law_names():
        raise argparse.ArgumentTypeError(
            f"unknown controller '{value}': choose one of {', '.join(law_names())}, a .py file,"
            " or package.module[:NAME]"
        )
    return value
