"""``papac record`` closes its file and prints its summary even when its Zenoh session does
not close in time (once in a full test run, the recorder sat over 30 s after SIGTERM), as
a node leaves a hung close behind (tests/test_node_close.py)."""

import argparse
import json
import threading
import time

from papac_net.record import node as rnode
from papac_net.record.reader import read, summary


class _HangsOnClose:
    """A real session whose ``close`` does not return (the fault), delegating all else."""

    def __init__(self, session):
        self.real, self.asked = session, threading.Event()

    def __getattr__(self, name):
        return getattr(self.real, name)

    def close(self):
        self.asked.set()
        time.sleep(60)


def _args(tmp_path, *extra):
    p = argparse.ArgumentParser()
    rnode.add_args(p)
    return p.parse_args(["--table", "tclose", "--listen", "tcp/127.0.0.1:0", "--out", str(tmp_path / "r.mcap"), *extra])


def test_a_recorder_whose_session_hangs_on_close_still_writes_a_whole_file(tmp_path, monkeypatch, capsys):
    made = []

    def hanging(args):
        made.append(_HangsOnClose(real(args)))
        return made[-1]

    real = rnode.session_from_args
    exits = []
    monkeypatch.setattr(rnode, "session_from_args", hanging)
    monkeypatch.setattr(rnode, "CLOSE_TIMEOUT_S", 0.3)
    monkeypatch.setattr(rnode.os, "_exit", exits.append)
    monkeypatch.setattr(rnode.logging, "shutdown", lambda: None)  # (pytest's own handlers stay)
    monkeypatch.setattr(rnode.signal, "signal", lambda *a: None)  # (pytest's own handlers stay)
    try:
        t0 = time.monotonic()
        rnode.run(_args(tmp_path, "--duration", "0.5"))
        took = time.monotonic() - t0
    finally:
        for s in made:
            s.real.close()
    assert made and made[0].asked.is_set()
    assert exits == [0] and 0.8 <= took < 3.0, (exits, took)  # 0.5 s recording, 0.3 s for the close
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])  # its summary, printed
    assert line["table"] == "tclose" and line["lost"] == 0, line
    assert summary(tmp_path / "r.mcap") is not None  # closed whole: the summary section is there
    assert not read(tmp_path / "r.mcap").truncated


def test_a_recorder_whose_session_closes_returns_and_leaves_the_process_alone(tmp_path, monkeypatch, capsys):
    exits = []
    monkeypatch.setattr(rnode.os, "_exit", exits.append)
    monkeypatch.setattr(rnode.signal, "signal", lambda *a: None)
    assert rnode.run(_args(tmp_path, "--duration", "0.3")) == 0
    assert exits == [] and summary(tmp_path / "r.mcap") is not None
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["table"] == "tclose"
