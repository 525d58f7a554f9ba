"""The README's examples run as written.

Markers (an HTML comment on the line before a ```sh fence):

- ``<!-- runnable -->``: the block's commands run one after another; each must exit 0.
- ``<!-- runnable: nodes -->``: the block's commands are long-running nodes, started
  together; once each has logged its first line, and :data:`NODES_RUN_S` later, every
  one must still be running (or have exited 0, like ``papac ctl`` once acknowledged);
  then they are stopped with SIGINT.

Unmarked blocks are not run: the two top commands (setup + demo, setup + tests) are what
CI itself runs, and ``papac play`` needs a person at a browser.

Every marked block runs in README order in one temporary folder (so a later block reads
what an earlier one wrote), with these rewrites: ``.venv/bin/papac`` becomes
``python -m papac_net.cli`` of this interpreter; ``--trials N`` becomes ``--trials 2`` and
``--seeds N`` ``--seeds 1`` (and ``papac sim``/``fidelity`` without ``--trials`` get
``--trials 2``); OSC and HTTP ports (``--osc-port``, ``--port``, and
``papac web``'s default) become free ones; the task's loopback port 7447 becomes a free one, and a node
command that names no endpoint gets it (``--listen`` for the task, ``--connect`` for the
others, and the task ``--connect`` to its own endpoint, which it drops), so the test
never meets another run on the default port.  Comments after ``#``
are dropped.  Any child that prints a Python traceback fails the test (``watch``).
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from netutil import endpoint, free_tcp_port, free_udp_port, wait_for

README = Path(__file__).resolve().parent.parent / "README.md"
NODES_RUN_S = 3.0
TRIALS = "2"
#: Subcommands that are Zenoh nodes (they take --connect/--listen).
NETWORKED = {"task", "agent", "tracker-bridge", "motion-bridge", "osc-out", "web", "ctl", "record", "replay"}
ONE_SHOT_TIMEOUT_S = 120
STARTUP_TIMEOUT_S = 60


@dataclass(frozen=True)
class Block:
    kind: str  # "runnable" | "nodes"
    line: int  # README line of the fence
    commands: tuple[str, ...]


def marked_blocks(text: str) -> list[Block]:
    """The marked ```sh blocks of ``text``, in order."""
    lines = text.splitlines()
    out = []
    for i, line in enumerate(lines):
        m = re.fullmatch(r"<!-- runnable(: nodes)? -->", line.strip())
        if m is None:
            continue
        assert i + 1 < len(lines) and lines[i + 1].startswith("```sh"), (
            f"README line {i + 1}: a marker not before ```sh"
        )
        end = next(j for j in range(i + 2, len(lines)) if lines[j].startswith("```"))
        cmds = tuple(cmd for cmd in lines[i + 2 : end] if cmd.strip())
        out.append(Block("nodes" if m.group(1) else "runnable", i + 2, cmds))
    return out


def argv_for(command: str, port: int) -> list[str]:
    """The README command as this test runs it (see the module docstring)."""
    words = shlex.split(command, comments=True)
    assert words and words[0] == ".venv/bin/papac", f"not a papac command: {command!r}"
    args = [w.replace("tcp/127.0.0.1:7447", endpoint(port)) for w in words[1:]]
    for flag, value in (("--trials", TRIALS), ("--seeds", "1")):
        if flag in args:
            args[args.index(flag) + 1] = value
    if args[0] in ("sim", "fidelity") and "--trials" not in args:  # the protocol's 300 trials: a short run instead
        args += ["--trials", TRIALS]
    for flag in ("--osc-port", "--port"):  # OSC and HTTP ports: free ones, not the fixed defaults
        if flag in args:
            args[args.index(flag) + 1] = str(free_udp_port() if args[0] != "web" else free_tcp_port())
    if args[0] == "web" and "--port" not in args:
        args += ["--port", str(free_tcp_port())]
    if args[0] in NETWORKED and "--connect" not in args and "--listen" not in args:
        args += ["--listen", endpoint(port)] if args[0] == "task" else ["--connect", endpoint(port)]
    if args[0] == "task" and "--connect" not in args:
        # The task also connects to the default endpoint unless told otherwise; its own
        # endpoint is dropped from its connect list, so this keeps it off any other run on 7447.
        args += ["--connect", endpoint(port)]
    return [sys.executable, "-m", "papac_net.cli", *args]


def test_the_readme_marks_its_runnable_blocks():
    blocks = marked_blocks(README.read_text())
    assert len(blocks) >= 4 and any(b.kind == "nodes" for b in blocks), blocks
    text = README.read_text()
    assert "papac play" in text and not any("papac play" in c for b in blocks for c in b.commands)


def test_every_marked_readme_block_runs_as_written(tmp_path, watch):
    port = free_tcp_port()
    logs = tmp_path / "logs"
    logs.mkdir()
    watch.add_dir(logs)
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    tmp = tmp_path / "tmp"  # what a command puts in the temp folder (papac demo without --out) stays here
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    started: list[subprocess.Popen] = []

    def stop_all() -> None:
        for p in started:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in started:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    watch.add(lambda: [], stop=stop_all)
    n = 0
    for block in marked_blocks(README.read_text()):
        runs = []
        for command in block.commands:
            n += 1
            log = logs / f"{n:02d}.log"
            argv = argv_for(command, port)
            with log.open("wb") as f:
                p = subprocess.Popen(
                    argv, cwd=cwd, env=env, stdout=f, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
                )
            started.append(p)
            runs.append((command, p, log))
            if block.kind == "runnable":
                t0 = time.monotonic()
                try:
                    rc = p.wait(ONE_SHOT_TIMEOUT_S)
                except subprocess.TimeoutExpired:
                    p.kill()
                    raise AssertionError(
                        f"README line {block.line}: {command!r} ran over {ONE_SHOT_TIMEOUT_S} s"
                    ) from None
                assert rc == 0, f"README line {block.line}: {command!r} exited {rc}:\n{log.read_text()[-3000:]}"
                print(f"README line {block.line}: {time.monotonic() - t0:5.1f} s  {command}")
        if block.kind == "nodes":
            # Up first (a node logs once its imports and session are done; the machine may be busy).
            for command, p, log in runs:
                up = wait_for(lambda p=p, log=log: p.poll() is not None or log.stat().st_size > 0, STARTUP_TIMEOUT_S)
                assert up, f"README line {block.line}: {command!r} printed nothing in {STARTUP_TIMEOUT_S} s"
            time.sleep(NODES_RUN_S)
            for command, p, log in runs:
                rc = p.poll()
                assert rc in (None, 0), f"README line {block.line}: {command!r} died ({rc}):\n{log.read_text()[-3000:]}"
            for _, p, _ in runs:
                if p.poll() is None:
                    p.send_signal(signal.SIGINT)
            for command, p, log in runs:
                rc = p.wait(15)
                # A node stopped by Ctrl-C exits 0 (or 130, the shell's code for SIGINT).
                assert rc in (0, 130), (
                    f"README line {block.line}: {command!r} stopped with {rc}:\n{log.read_text()[-3000:]}"
                )
