"""What every gcs command shares: its exit codes, and the check that an output can be written."""

from __future__ import annotations

EXIT_OK, EXIT_DIVERGED, EXIT_BAD_INPUT = 0, 1, 2


def check_writable(path: str) -> None:
    """Fail before a long run, not after it, when an output file cannot be written."""
    import os

    try:
        parent = os.path.dirname(path)
        if parent and not os.path.isdir(parent) and path.endswith(".write-test"):
            os.makedirs(parent, exist_ok=True)
        with open(path, "a", encoding="utf-8"):
            pass
    except OSError as exc:
        raise ValueError(f"cannot write {path}: {exc.strerror}") from None
