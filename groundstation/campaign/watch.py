"""A batch whose tick never returns: a deadline per batch, kept in the worker that flies it.

Compiled code cannot be interrupted: a law's tick caught in an endless loop holds its worker's
thread (and Python's lock) for good, so no thread of that process can stop it. A batch therefore
starts a watchdog beside its worker, a shell that kills the worker when the batch's deadline
passes, and is itself killed when the batch ends in time. Dask's nanny starts a new worker and
the scheduler gives the batch to a worker again; that attempt finds the first one's record here
and sends home, in place of a second endless wait, a hang: which flight of the batch was in the
air (the flights' status rows are written, flight by flight, into a file beside the record, and
the first one unwritten is the one that hung) and after how long.

Records are per run (``run_id``): a record left by a campaign stopped with Ctrl-C is not a hang
of the next ``--resume``. They live in the temporary directory of the worker's machine; a retry
on another machine flies the batch again, and once the scheduler's allowed failures are spent
the client is told that the batch killed its workers (``runner.run``).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

WATCH_DIR_NAME = "quadsitl-batches"


@dataclass(frozen=True)
class Hang:
    """What the record of a killed attempt says: how long it flew, and the batch's first flight
    whose status row was never written (its position in the batch; None: every row was)."""

    after_s: float
    deadline_s: float
    flight: int | None


class BatchWatch:
    """The record and status file of one batch of one run, in ``directory`` (the machine's
    temporary directory by default)."""

    def __init__(self, run_id: str, batch_index: int, flights: int, directory: Path | None = None) -> None:
        self.run_id = run_id
        self.flights = flights
        folder = directory or Path(tempfile.gettempdir()) / WATCH_DIR_NAME
        folder.mkdir(parents=True, exist_ok=True)
        stem = f"{run_id}-{batch_index}"
        self.record = folder / f"{stem}.json"
        self.status_path = folder / f"{stem}.npy"

    def left_by_a_killed_attempt(self) -> Hang | None:
        """The hang of an earlier attempt of this run that was killed at its deadline; None when
        there was none (an attempt killed early, by the memory's limit or a lost worker, is no
        hang: the batch flies again). The record is consumed either way."""
        try:
            record = json.loads(self.record.read_text(encoding="utf-8"))
        except (FileNotFoundError, ValueError):
            return None
        flown = time.time() - record["started"]
        hang = None
        if flown >= record["deadline_s"]:
            hang = Hang(flown, record["deadline_s"], self._first_unwritten())
        self.clear()
        return hang

    def _first_unwritten(self) -> int | None:
        try:
            status = np.load(self.status_path, mmap_mode="r")
        except (FileNotFoundError, ValueError, OSError):
            return None
        unwritten = np.nonzero(np.isnan(status[:, 2]))[0]  # the plant steps flown: set when a flight ends
        return int(unwritten[0]) if len(unwritten) else None

    @contextlib.contextmanager
    def watching(self, deadline_s: float, status_size: int) -> Iterator[np.ndarray]:
        """The batch's status rows, in a file a later attempt can read, while a watchdog kills
        this process ``deadline_s`` from now unless the block has ended."""
        shape = (self.flights, status_size)
        status = np.lib.format.open_memmap(self.status_path, mode="w+", dtype=np.float64, shape=shape)
        status[:] = np.nan
        status.flush()
        self.record.write_text(json.dumps({"started": time.time(), "deadline_s": deadline_s}), encoding="utf-8")
        watchdog = subprocess.Popen(
            ["sh", "-c", f"sleep {math.ceil(deadline_s)} && kill -KILL {os.getpid()}"],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,  # its sleep goes with it when the batch ends in time
        )
        try:
            yield np.asarray(status)  # the kernel's plain array, on the file's pages
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(watchdog.pid, signal.SIGKILL)
            watchdog.wait()
            del status
            self.clear()

    def clear(self) -> None:
        for path in (self.record, self.status_path):
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
