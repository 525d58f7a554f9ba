"""Helpers for the multi-process tests: real `papac` processes on loopback Zenoh.

Plain functions and classes; the fixtures that use them live in ``conftest.py``.

- ports and endpoints the OS says are free, on 127.0.0.1 only;
- :func:`wait_for`, the one polling loop;
- :class:`Procs` (``papac`` subcommands, one log file each) and :class:`Child`
  (``python -c`` children, stdout and stderr read on threads);
- :class:`Watch`: everything a test's children printed, scanned for Python tracebacks
  when the test ends (a traceback in any child fails the test);
- :func:`malformed` and :func:`absurd`: hostile payloads for every subscribed kind.
"""

from __future__ import annotations

import copy
import queue
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import msgpack

from papac_net.supervisor import free_port
from papac_net.task import journal
from papac_net.wire.codec import encode

TRACEBACK = "Traceback (most recent call last):"


# ---------------------------------------------------------------------------
# Ports, endpoints, waiting.


def free_tcp_port() -> int:
    return free_port()


def free_udp_port() -> int:
    return free_port(socket.SOCK_DGRAM)


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


def wait_for(pred: Callable[[], Any], timeout: float, step: float = 0.02) -> Any:
    """Poll ``pred`` until it returns something truthy (returned) or ``timeout`` s pass
    (then its last value is returned, falsy)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = pred()
        if value:
            return value
        time.sleep(step)
    return pred()


def records(path: Path) -> list[dict]:
    """The task's trial records (JSON lines; the header and markers, which carry a
    ``record`` entry, skipped); [] before the first.  Read while the task writes, the
    last line may be half there: the journal's own parser leaves it out, and raises on a
    bad line anywhere else."""
    if not path.exists():
        return []
    return journal.parse(path.read_text(encoding="utf-8")).trials


# ---------------------------------------------------------------------------
# Tracebacks.


def tracebacks(text: str, max_lines: int = 40) -> list[str]:
    """Every Python traceback in ``text``: from its header to the exception line."""
    out = []
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if TRACEBACK not in line:
            continue
        block = [line]
        for nxt in lines[i + 1 : i + 1 + max_lines]:
            block.append(nxt)
            # The exception line is the first unindented line after the frames.
            if nxt and not nxt[0].isspace() and TRACEBACK not in nxt:
                break
        out.append("\n".join(block))
    return out


class Watch:
    """What a test's children printed, for the end-of-test traceback check.

    Sources are callables returning ``(name, text)`` pairs; stoppers end the children
    first, so what they print while shutting down is checked too.  ``conftest.py``
    stops and scans every watch when its test's body ends and fails the test if any
    child printed a traceback.
    """

    def __init__(self) -> None:
        self._sources: list[Callable[[], Iterable[tuple[str, str]]]] = []
        self._stoppers: list[Callable[[], None]] = []
        self.checked = False

    def add(self, source: Callable[[], Iterable[tuple[str, str]]], stop: Callable[[], None] | None = None) -> None:
        self._sources.append(source)
        if stop is not None:
            self._stoppers.append(stop)

    def add_text(self, name: str, text: str) -> None:
        """Output already captured (``subprocess.run``)."""
        self.add(lambda: [(name, text)])

    def add_dir(self, path: Path, pattern: str = "*.log") -> None:
        """Every log file in ``path`` when the test ends (``papac demo --out``)."""

        def read() -> list[tuple[str, str]]:
            return [
                (str(p.relative_to(path.parent)), p.read_text(errors="replace"))
                for p in sorted(Path(path).glob(pattern))
            ]

        self.add(read)

    def stop(self) -> None:
        for stop in self._stoppers:
            stop()

    def problems(self) -> list[str]:
        """One message per child that printed a traceback, quoting its first one."""
        found = []
        for source in self._sources:
            for name, text in source():
                tbs = tracebacks(text)
                if tbs:
                    found.append(
                        f"child {name!r} printed {len(tbs)} traceback(s); the first:\n"
                        + textwrap.indent(tbs[0], "    ")
                    )
        return found


# ---------------------------------------------------------------------------
# Child processes.


class Procs:
    """Starts `papac` subcommands as processes (one log file each) and cleans them all up."""

    def __init__(self, tmp: Path, table: str, port: int) -> None:
        self.tmp, self.table, self.port = tmp, table, port
        self.procs: dict[str, subprocess.Popen] = {}

    @property
    def endpoint(self) -> str:
        return endpoint(self.port)

    def start(self, name: str, *args: str, listen: bool = False) -> subprocess.Popen:
        net = ["--listen", self.endpoint] if listen else ["--connect", self.endpoint, "--listen", "tcp/127.0.0.1:0"]
        argv = [sys.executable, "-m", "papac_net.cli", args[0], "--table", self.table, *net, *args[1:]]
        with (self.tmp / f"{name}.log").open("ab") as log:
            p = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.procs[name] = p
        return p

    def log(self, name: str) -> str:
        return (self.tmp / f"{name}.log").read_text(errors="replace")

    def logs(self) -> list[tuple[str, str]]:
        return [(name, self.log(name)) for name in self.procs]

    def alive(self, name: str) -> bool:
        return self.procs[name].poll() is None

    def stop_all(self) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs.values():
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


class Child:
    """A ``sys.executable -c`` process whose stdout and stderr lines are read on threads."""

    def __init__(self, code: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-c", textwrap.dedent(code)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.out: list[str] = []  # every stdout line, for the traceback check
        self.err: list[str] = []
        self._readers = [
            threading.Thread(target=self._read, daemon=True),
            threading.Thread(target=self._read_err, daemon=True),
        ]
        for t in self._readers:
            t.start()

    def _read(self) -> None:
        for line in self.proc.stdout:  # type: ignore[union-attr]
            self.out.append(line)
            self.lines.put(line.strip())

    def _read_err(self) -> None:
        for line in self.proc.stderr:  # type: ignore[union-attr]
            self.err.append(line)

    def output(self) -> str:
        return "".join(self.out) + "".join(self.err)

    def expect(self, prefix: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"child never printed {prefix!r}; stderr: {''.join(self.err)[-2000:]}")
            try:
                line = self.lines.get(timeout=left)
            except queue.Empty:
                continue
            if line.startswith(prefix):
                return line

    def kill(self, sig: int = signal.SIGKILL) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.kill(signal.SIGCONT)  # in case a test left it stopped
        self.kill()
        self.proc.wait(5)
        for t in self._readers:
            t.join(2)
        for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            if f is not None:
                f.close()


# ---------------------------------------------------------------------------
# Hostile payloads.


def _set(d: dict, path: tuple[str, ...], value: Any) -> dict:
    """A deep copy of ``d`` with ``path`` set to ``value`` (``...`` deletes it)."""
    d = copy.deepcopy(d)
    node = d
    for k in path[:-1]:
        node = node[k]
    if value is ...:
        node.pop(path[-1], None)
    else:
        node[path[-1]] = value
    return d


# One valid body per subscribed kind, and the vector field each one's damage aims at.
GOOD: dict[str, tuple[dict[str, Any], tuple[str, ...]]] = {
    "tracker_hand": ({"p": [0.1, 0.2, 0.0]}, ("p",)),
    "hand_actual": ({"p": [0.3, 0.15, 0.0], "vel": [0.0, 0.0, 0.0]}, ("p",)),
    "task_state": (
        {
            "trial": 0,
            "block": 0,
            "phase": "free",
            "disc": {"p": [-0.6, 0.4, 0.0], "holder": None, "passed_by": None},
            "target": {"index": 2, "p": [0.6, 0.418]},
            "sides": {"papac": "A", "human": "B"},
            "trials_completed": 0,
            "trials_total": 4,
            "received": False,
            "hands": {"papac": [0.3, 0.15, 0.0], "human": [0.3, 0.686, 0.0]},
        },
        ("disc", "p"),
    ),
    "agent_setpoint": ({"p": [0.3, 0.15, 0.0], "vel": [0.0, 0.0, 0.0], "src_seq": -1}, ("p",)),
    "bridge_state": (
        {"mode": "tracking", "separation_m": 0.5, "s_p_m": 0.2, "v_scale": 1.0, "counters": {}},
        ("separation_m",),
    ),
}


def malformed(kind: str = "tracker_hand") -> dict[str, bytes]:
    """One payload per rejection reason for ``kind``; every one breaks the contract.

    Wrong types, wrong shapes, a missing or nil required field, NaN, inf, huge numbers,
    a wrong version, oversize, not msgpack, not a map.  The default kind's set is also
    malformed as ``hand_actual`` and ``task_state`` (it is the subscribers' common case).
    """
    body, vec = GOOD[kind]
    good = msgpack.unpackb(encode(kind, seq=1, **body))
    first_required = next(k for k in body if k in ("p", "mode", "trial"))

    def pack(path: tuple[str, ...] = (), value: Any = None, **over: Any) -> bytes:
        d = dict(good, **over)
        if path:
            d = _set(d, path, value)
        for k, v in list(d.items()):
            if v is ...:
                del d[k]
        return msgpack.packb(d)

    is_vec = isinstance(_get(good, vec), list)
    n = len(_get(good, vec)) if is_vec else 0
    out = {
        "type": pack(vec, "here"),
        "shape": pack(vec, [0.1] * (n - 1) if is_vec else [0.1, 0.2]),
        "missing": pack(**{first_required: ...}),
        "nil": pack(**{first_required: None}),  # nil for a non-nullable field
        "nan": pack(vec, [float("nan")] + [0.2] * (n - 1) if is_vec else float("nan")),
        "inf": pack(vec, [0.1, float("inf")] + [0.0] * (n - 2) if is_vec else float("inf")),
        "magnitude": pack(vec, [0.1] * (n - 1) + [1e6] if is_vec else 1e300),
        "bool_for_number": pack(vec, [True] * n if is_vec else True),
        "seq_negative": pack(seq=-5),
        "t_str": pack(t="yesterday"),
        "oversize": pack(pad="x" * 70000),
        "version": pack(v=99),
        "version_str": pack(v="1"),
        "not_msgpack": b"\xc1\xc1garbage",
        "empty": b"",
        "not_map": msgpack.packb([1, 2, 3]),
        "deep": msgpack.packb(_nest(200)),
    }
    if kind == "task_state":
        out["phase_value"] = pack(phase="flying")
        out["side_value"] = pack(("sides", "papac"), "C")
        out["hands_shape"] = pack(("hands", "human"), [0.1, 0.2])
        out["trial_float"] = pack(trial=1.5)
    if kind == "bridge_state":
        out["mode_value"] = pack(mode="dancing")
        out["counters_type"] = pack(counters=[1, 2])
    return out


def _get(d: dict, path: tuple[str, ...]) -> Any:
    for k in path:
        d = d[k]
    return d


def _nest(depth: int) -> Any:
    x: Any = 0
    for _ in range(depth):
        x = [x]
    return {"v": 1, "t": 1.0, "seq": 0, "p": x}


def absurd(kind: str) -> dict[str, bytes]:
    """Payloads the codec may let through but no real peer would send: a hand 9 m away,
    a task state that contradicts the real one, nil for optional fields, extra fields.

    A node may accept them (they are well-formed) or reject them; it must not crash
    or print a traceback either way."""
    body, _ = GOOD[kind]
    enc = lambda **kw: encode(kind, **{"seq": 7, **body, **kw})  # noqa: E731

    def raw(**kw: Any) -> bytes:  # a valid payload edited after encoding (``...`` deletes)
        d = {**msgpack.unpackb(enc()), **kw}
        return msgpack.packb({k: v for k, v in d.items() if v is not ...})

    if kind in ("tracker_hand", "hand_actual"):
        return {
            "far": enc(p=[9.0, -9.0, 9.5]),
            "fast": enc(p=[0.1, 0.2, 0.0], vel=[49.0, -49.0, 49.0]),
            "no_vel": enc(p=[0.2, 0.3, 0.0], vel=None) if kind == "tracker_hand" else raw(vel=...),
            "nil_vel": raw(vel=None),
            "extra": raw(colour="red", nested={"a": [1, 2]}),
            "t_zero": enc(t=0.0),
            "seq_max": enc(seq=2**64 - 1),
        }
    if kind == "task_state":
        return {
            "done_far": enc(
                phase="done", trial=2**31 - 1, block=2**31 - 1, trials_completed=2**31 - 1, trials_total=2**31 - 1
            ),
            "disc_far": enc(disc={"p": [9.0, 9.0, 9.0], "holder": "ghost", "passed_by": "ghost"}),
            "sides_swapped": enc(sides={"papac": "B", "human": "A"}),
            "no_disc": enc(phase="held", disc=None, target=None),
            "no_hands": raw(hands=..., received=...),
            "nil_optional": raw(hands=None, received=None),
            "strangers": enc(sides={f"a{i}": "A" for i in range(16)}, hands={}),
            "extra": raw(colour="red"),
        }
    if kind == "agent_setpoint":
        return {
            "far": enc(p=[9.0, 9.0, 9.0], vel=[49.0, 49.0, 49.0]),
            "src_seq_max": enc(src_seq=2**64 - 1),
            "extra": raw(colour="red"),
        }
    if kind == "bridge_state":
        return {
            "stop": enc(mode="protective_stop", held=True, separation_m=0.0, s_p_m=1000.0, v_scale=0.0),
            "keep_out_zero_tail": enc(keep_out={"centre": [0.3, 0.15], "radius": 2.0, "tail": [0.0, 0.0]}),
            "keep_out_huge": enc(keep_out={"centre": [0.3, 0.15], "radius": 2.0, "tail": [1.0, 0.0]}),
            "nil_optional": raw(held=None, keep_out=None),
            "extra": raw(colour="red"),
        }
    raise ValueError(kind)
