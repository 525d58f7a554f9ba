"""A node's close is bounded: a Zenoh session that does not close in time is left behind,
and the node's process ends instead of hanging its supervisor."""

import logging
import threading
import time
from types import SimpleNamespace

from papac_net.nodes import node as node_mod


def _stand_in(close_takes_s: float):
    """What ``Node.close`` uses of a node: ``_close`` (here, one that takes its time) and ``log``."""
    closed = threading.Event()

    def _close() -> None:
        time.sleep(close_takes_s)
        closed.set()

    return SimpleNamespace(_close=_close, log=logging.getLogger("test.close")), closed


def test_a_close_that_hangs_ends_the_process_after_the_timeout(monkeypatch, caplog):
    exits = []
    monkeypatch.setattr(node_mod, "CLOSE_TIMEOUT_S", 0.2)
    monkeypatch.setattr(node_mod.os, "_exit", exits.append)
    monkeypatch.setattr(node_mod.logging, "shutdown", lambda: None)  # (pytest's own handlers stay)
    stuck, closed = _stand_in(5.0)
    t0 = time.monotonic()
    with caplog.at_level(logging.ERROR):
        node_mod.Node.close(stuck)
    assert 0.2 <= time.monotonic() - t0 < 1.0
    assert exits == [0] and not closed.is_set()
    assert "did not close within" in caplog.text


def test_a_close_in_time_returns_and_leaves_the_process_alone(monkeypatch):
    exits = []
    monkeypatch.setattr(node_mod.os, "_exit", exits.append)
    quick, closed = _stand_in(0.05)
    node_mod.Node.close(quick)
    assert closed.is_set() and exits == []
