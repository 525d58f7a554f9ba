"""Child-process supervision for ``papac demo``, ``papac play`` and the benches.

:class:`Child` is one ``papac`` node process with its own log file.  :class:`Supervisor`
starts a list of them, turns SIGINT, SIGTERM and SIGHUP into a clean stop, polls five times a
second for the end of the run (the session child exiting 0), a dead child (reported
with the last lines of its log, and restarted if asked), a timeout, and stops every
child in reverse order (a recorder last, so it hears everything said) when the run
ends, however it ends.
"""

from __future__ import annotations

import json
import random
import signal
import socket
import subprocess
import sys
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

#: Lines of a dead child's log shown with the report of its death.
LOG_TAIL_LINES = 20
#: How often the supervisor looks at its children (s).
POLL_S = 0.2


def log_tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    """The last ``lines`` lines of the log file ``path`` ("" when it is unreadable)."""
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return ""
    return "\n".join(text.splitlines()[-lines:])


def death_report(prog: str, name: str, rc: int, log_path: Path) -> str:
    """What ``prog`` prints when its child ``name`` exited with ``rc``: the exit code,
    the log's path and its last lines, indented."""
    tail = log_tail(log_path)
    head = f"{prog}: {name} died (exit {rc}); see {log_path}"
    if not tail:
        return head + " (its log is empty)"
    shown = "\n".join("    " + line for line in tail.splitlines())
    return f"{head}; its last lines:\n{shown}"


_GIVEN: deque[int] = deque(maxlen=64)  # handed out lately: not handed out again meanwhile


def _ephemeral_floor() -> int:
    """The lowest port of the kernel's ephemeral range (Linux's ip_local_port_range; 32768
    where it cannot be read)."""
    try:
        return int(Path("/proc/sys/net/ipv4/ip_local_port_range").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return 32768


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A loopback port (TCP, or UDP with ``socket.SOCK_DGRAM``) nobody uses now.

    It is drawn below the kernel's ephemeral range: a port the kernel picked (bind to
    port 0) would be free again once this returns, and the next socket bound to port 0 or
    connecting, another node starting meanwhile, could be given it before the node it is
    meant for binds it ("address already in use")."""
    floor = _ephemeral_floor()
    rng = random.SystemRandom()
    for _ in range(200):
        port = rng.randrange(max(1024, floor - 12000), floor)
        if port in _GIVEN:
            continue
        with socket.socket(socket.AF_INET, kind) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        _GIVEN.append(port)
        return port
    with socket.socket(socket.AF_INET, kind) as s:  # none free down there: the kernel's pick
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def papac_argv(*args: str) -> list[str]:
    """The command line of a ``papac`` subcommand run by this interpreter."""
    return [sys.executable, "-m", "papac_net.cli", *args]


@dataclass
class Child:
    """One supervised node process, its output (stdout and stderr) appended to ``log_path``."""

    name: str
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None
    restarts: int = 0
    log: object = field(default=None, repr=False)

    def start(self) -> None:
        self.log = self.log_path.open("ab")
        # Its own session: a Ctrl-C at the terminal reaches the supervisor only, which
        # then stops the children in order.
        self.proc = subprocess.Popen(
            self.argv, stdout=self.log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True
        )

    def poll(self) -> int | None:
        """The exit code once the process has exited; None while it runs (or before start)."""
        return self.proc.poll() if self.proc is not None else None

    def stop(self, timeout: float = 5.0) -> None:
        """SIGTERM, then SIGKILL after ``timeout`` s; closes the log."""
        p = self.proc
        if p is not None and p.poll() is None:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(timeout)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        if self.log is not None:
            self.log.close()  # type: ignore[attr-defined]
            self.log = None


@dataclass
class Outcome:
    """How a supervised run ended: ``interrupted`` by SIGINT/SIGTERM/SIGHUP, ``failed`` naming
    the child that died for good (or ``"timeout"``), None when the session child
    finished; ``elapsed_s`` since the children were started."""

    interrupted: bool = False
    failed: str | None = None
    elapsed_s: float = 0.0


class Supervisor:
    """Runs ``children`` as a context manager: ``with Supervisor(...) as sup:`` starts
    them (and catches SIGINT, SIGTERM and SIGHUP: a closed terminal), leaving the block stops them and puts the signal
    handlers back.

    ``prog``: the name in messages ("papac demo").  ``session``: the child whose exit 0
    ends the run (None: only a signal, a death or the timeout ends it).  ``restart``:
    start a dead child again, at most ``max_restarts`` times each, else a death ends
    the run.  ``timeout``: seconds before the run is given up (0: never).
    ``pids_file``: where to write ``{name: pid}`` after every (re)start, for operators
    and tests.  ``last``: children stopped after all the others (a recorder).
    """

    def __init__(
        self,
        prog: str,
        children: list[Child],
        *,
        session: str | None = "task",
        restart: bool = False,
        max_restarts: int = 0,
        timeout: float = 0.0,
        pids_file: Path | None = None,
        last: Iterable[str] = ("recorder",),
    ) -> None:
        self.prog, self.children = prog, children
        self.session, self.restart, self.max_restarts = session, restart, max_restarts
        self.timeout, self.pids_file, self.last = timeout, pids_file, frozenset(last)
        self.interrupted = False
        self.started = time.monotonic()
        self._old: dict[int, Any] = {}

    def child(self, name: str) -> Child:
        """The child called ``name`` (KeyError if none)."""
        for ch in self.children:
            if ch.name == name:
                return ch
        raise KeyError(name)

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        self.interrupted = True

    def __enter__(self) -> Supervisor:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            self._old[sig] = signal.signal(sig, self._on_signal)
        try:
            self.started = time.monotonic()
            for ch in self.children:
                ch.start()
            self.write_pids()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()

    def stop_all(self) -> None:
        """Stop every child: in reverse start order, those in ``last`` after the rest."""
        for ch in sorted(reversed(self.children), key=lambda ch: ch.name in self.last):
            ch.stop()

    def write_pids(self) -> None:
        if self.pids_file is not None:
            pids = {ch.name: ch.proc.pid for ch in self.children if ch.proc is not None}
            self.pids_file.write_text(json.dumps(pids))

    def elapsed(self) -> float:
        """Seconds since the children were started."""
        return time.monotonic() - self.started

    def check(self) -> Outcome | None:
        """Look at the children once: the run's :class:`Outcome` if it is over, else None.

        A dead child is reported (``death_report`` on stderr) and, with ``restart`` and
        restarts left, started again."""
        if self.interrupted:
            return Outcome(interrupted=True, elapsed_s=self.elapsed())
        if self.session is not None and self.child(self.session).poll() == 0:
            return Outcome(elapsed_s=self.elapsed())  # the session is over
        for ch in self.children:
            rc = ch.poll()
            if rc is None:
                continue
            print(death_report(self.prog, ch.name, rc, ch.log_path), file=sys.stderr, flush=True)
            if self.restart and ch.restarts < self.max_restarts:
                ch.restarts += 1
                print(f"{self.prog}: restarting {ch.name} ({ch.restarts}/{self.max_restarts})", file=sys.stderr)
                ch.stop()
                ch.start()
                self.write_pids()
            else:
                return Outcome(failed=ch.name, elapsed_s=self.elapsed())
        if self.timeout and self.elapsed() > self.timeout:
            print(f"{self.prog}: timed out after {self.timeout:.0f} s", file=sys.stderr)
            return Outcome(failed="timeout", elapsed_s=self.elapsed())
        return None

    def run(self, tick: Callable[[], None] | None = None) -> Outcome:
        """Poll every :data:`POLL_S` until the run is over; ``tick()`` (progress) is
        called before each look at the children."""
        while True:
            time.sleep(POLL_S)
            if self.interrupted:
                return Outcome(interrupted=True, elapsed_s=self.elapsed())
            if tick is not None:
                tick()
            outcome = self.check()
            if outcome is not None:
                return outcome

    def wait_for(self, pred: Callable[[], Any], timeout: float, step: float = 0.05) -> Any:
        """Poll ``pred`` until it is truthy (returned), ``timeout`` s pass or a signal
        arrives (then its last value is returned)."""
        deadline = time.monotonic() + timeout
        value = pred()
        while not value and time.monotonic() < deadline and not self.interrupted:
            time.sleep(step)
            value = pred()
        return value
