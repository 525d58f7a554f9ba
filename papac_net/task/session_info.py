"""``session.json`` and the configuration copies beside a session's records.

A run folder then says which code ran (package version, git revision), how it was
started (the command line) and with which files (``layout.toml``, ``params.toml``: copies
of the files given, or the defaults written out).
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import papac_net
from papac_net.task.journal import utc_now


def git_revision() -> str | None:
    """``git rev-parse HEAD`` of the checkout the package runs from; None when it is not one."""
    here = Path(papac_net.__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5, check=False
        )
    except (OSError, subprocess.SubprocessError):
        return None
    rev = out.stdout.strip()
    return rev if out.returncode == 0 and len(rev) == 40 else None


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"TOML cannot hold {v}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML form for {type(v).__name__}")


def to_toml(obj: Any) -> str:
    """A dataclass tree (numbers, strings, bools, tuples, nested dataclasses) as TOML that
    :func:`papac_net.config.load_toml` reads back to an equal object."""
    out: list[str] = []

    def table(d: dict[str, Any], name: str) -> None:
        leaves = {k: v for k, v in d.items() if not isinstance(v, dict)}
        subs = {k: v for k, v in d.items() if isinstance(v, dict)}
        if name and leaves:
            out.append(f"\n[{name}]")
        out.extend(f"{k} = {_toml_value(v)}" for k, v in leaves.items())
        for k, v in subs.items():
            table(v, f"{name}.{k}" if name else k)

    table(dataclasses.asdict(obj), "")
    return "\n".join(out).lstrip("\n") + "\n"


def write_config_copy(dest: Path, given: Path | None, default: Any) -> None:
    """``dest`` becomes a copy of the file ``given``, or ``default`` written out as TOML."""
    if given is not None:
        if Path(given).resolve() != dest.resolve():
            shutil.copyfile(given, dest)
    else:
        dest.write_text(to_toml(default), encoding="utf-8")


def write_session_json(folder: Path, extra: dict[str, Any] | None = None) -> Path:
    """Write ``folder/session.json``: version, git revision, command line, start time UTC,
    and ``extra`` (the session id, participant, ...)."""
    info = {
        "package": "papac-net",
        "version": papac_net.__version__,
        "git_revision": git_revision(),
        "command": ["papac", *sys.argv[1:]],
        "python": sys.version.split()[0],
        "written_utc": utc_now(),
        "layout_file": "layout.toml",
        **(extra or {}),
    }
    path = folder / "session.json"
    path.write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")
    return path
