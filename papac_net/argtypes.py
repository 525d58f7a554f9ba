"""argparse types that refuse a bad value at parse time, naming the allowed range.

argparse turns the :class:`argparse.ArgumentTypeError` these raise into one line,
``papac sim: error: argument --trials: must be an integer >= 1, got '-3'``, and exit 2:
no traceback, and nothing has started yet.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from papac_net.wire.contract import ID_RE


def _bounds(lo: float | None, hi: float | None, lo_open: bool = False, hi_open: bool = False) -> str:
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '>='} {lo:g}")
    if hi is not None:
        parts.append(f"{'<' if hi_open else '<='} {hi:g}")
    return " and ".join(parts)


def int_in(lo: int | None = None, hi: int | None = None, why: str = "") -> Callable[[str], int]:
    """An integer within [lo, hi] (either end may be open-ended: None)."""

    def parse(text: str) -> int:
        try:
            x = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
        if (lo is not None and x < lo) or (hi is not None and x > hi):
            raise argparse.ArgumentTypeError(f"must be an integer {_bounds(lo, hi)}{why}, got {text!r}")
        return x

    parse.__name__ = "integer"
    return parse


def float_in(
    lo: float | None = None, hi: float | None = None, *, lo_open: bool = False, hi_open: bool = False, why: str = ""
) -> Callable[[str], float]:
    """A finite number within its bounds (``lo_open``: lo itself refused)."""

    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
        bad = not math.isfinite(x)
        bad = bad or (lo is not None and (x <= lo if lo_open else x < lo))
        bad = bad or (hi is not None and (x >= hi if hi_open else x > hi))
        if bad:
            raise argparse.ArgumentTypeError(f"must be a number {_bounds(lo, hi, lo_open, hi_open)}{why}, got {text!r}")
        return x

    parse.__name__ = "number"
    return parse


def identifier(text: str) -> str:
    """A table, actor or node id: one Zenoh key chunk, ``[A-Za-z0-9_-]{1,64}``."""
    if ID_RE.match(text) is None:
        raise argparse.ArgumentTypeError(f"must match [A-Za-z0-9_-]{{1,64}} (one key chunk), got {text!r}")
    return text


#: A UDP or TCP port to listen on (0: the system picks one).
port = int_in(0, 65535)


def output_dir(text: str) -> Path:
    """A folder to write into, made if missing; tried now (a file created and removed
    there), so a long run never ends on an unwritable path."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=p):
            pass
    except OSError as e:
        raise argparse.ArgumentTypeError(f"cannot write in {text!r}: {e.strerror or e}") from None
    return p


def output_file(text: str) -> Path:
    """A file to write or append to: not a folder, its folder writable (made if missing),
    the file itself writable if it exists."""
    p = Path(text)
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder, not a file")
    output_dir(str(p.parent))
    if p.exists():
        try:
            with p.open("ab"):
                pass
        except OSError as e:
            raise argparse.ArgumentTypeError(f"cannot write {text!r}: {e.strerror or e}") from None
    return p


def input_file(text: str) -> Path:
    """A file that exists and can be read."""
    p = Path(text)
    if not p.is_file() or not os.access(p, os.R_OK):
        raise argparse.ArgumentTypeError(f"no readable file {text!r}")
    return p
