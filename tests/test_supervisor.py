"""papac_net.supervisor with real (tiny) child processes: the end of a run, a death with
and without restarts, a timeout, a signal, and the order children are stopped in."""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

import pytest

from papac_net.supervisor import Child, Supervisor

# On SIGTERM a child appends its name to the file named in argv[2], then exits.
SLEEPER = (
    "import signal, sys, time\n"
    "def bye(*_):\n"
    "    open(sys.argv[2], 'a').write(sys.argv[1] + '\\n'); sys.exit(0)\n"
    "signal.signal(signal.SIGTERM, bye)\n"
    "print('up', flush=True)\n"
    "time.sleep(60)\n"
)


def _sleeper(tmp_path, name: str) -> Child:
    return Child(name, [sys.executable, "-c", SLEEPER, name, str(tmp_path / "stopped")], tmp_path / f"{name}.log")


def _exits(tmp_path, name: str, rc: int, after: float = 0.3) -> Child:
    code = f"import sys, time; print('bye {name}'); time.sleep({after}); sys.exit({rc})"
    return Child(name, [sys.executable, "-c", code], tmp_path / f"{name}.log")


def test_the_session_child_exiting_0_ends_the_run_and_the_rest_stop_in_reverse_recorder_last(tmp_path):
    kids = [_exits(tmp_path, "task", 0, after=1.0), _sleeper(tmp_path, "recorder"), _sleeper(tmp_path, "a")]
    kids.append(_sleeper(tmp_path, "b"))
    with Supervisor("t", kids, pids_file=tmp_path / "pids.json") as sup:
        assert set((tmp_path / "pids.json").read_text().split('"')) >= {"task", "a", "b", "recorder"}
        time.sleep(0.8)  # let the sleepers install their SIGTERM handlers
        out = sup.run()
    assert not out.interrupted and out.failed is None and out.elapsed_s >= 1.0
    assert (tmp_path / "stopped").read_text().split() == ["b", "a", "recorder"]


def test_a_dead_child_is_reported_and_ends_the_run_without_restart(tmp_path, capsys):
    kids = [_sleeper(tmp_path, "task"), _exits(tmp_path, "agent", 3)]
    with Supervisor("papac t", kids) as sup:
        out = sup.run()
    assert out.failed == "agent" and not out.interrupted
    err = capsys.readouterr().err
    assert "papac t: agent died (exit 3); see " in err and "    bye agent" in err, err


def test_restarts_up_to_the_limit_then_fails(tmp_path, capsys):
    kids = [_sleeper(tmp_path, "task"), _exits(tmp_path, "agent", 1, after=0.1)]
    with Supervisor("t", kids, restart=True, max_restarts=2) as sup:
        out = sup.run()
    assert out.failed == "agent" and kids[1].restarts == 2
    err = capsys.readouterr().err
    assert "t: restarting agent (1/2)" in err and "t: restarting agent (2/2)" in err
    assert err.count("t: agent died (exit 1)") == 3
    assert (tmp_path / "agent.log").read_text().count("bye agent") == 3  # one log, appended


def test_timeout(tmp_path, capsys):
    with Supervisor("t", [_sleeper(tmp_path, "task")], timeout=0.5) as sup:
        out = sup.run()
    assert out.failed == "timeout" and 0.5 <= out.elapsed_s < 3
    assert "t: timed out after" in capsys.readouterr().err


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_or_sighup_to_the_supervisor_stops_the_run_and_handlers_are_put_back(tmp_path, sig):
    handled = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)
    before = [signal.getsignal(s) for s in handled]
    kids = [_sleeper(tmp_path, "task"), _sleeper(tmp_path, "agent")]
    threading.Timer(1.0, os.kill, (os.getpid(), sig)).start()
    with Supervisor("t", kids) as sup:
        out = sup.run()
    assert out.interrupted and out.failed is None
    assert all(ch.poll() is not None for ch in kids)
    assert [signal.getsignal(s) for s in handled] == before


def test_free_ports_lie_below_the_kernels_ephemeral_range_and_are_free():
    import socket

    from papac_net.supervisor import _ephemeral_floor, free_port

    floor = _ephemeral_floor()
    ports = [free_port() for _ in range(20)] + [free_port(socket.SOCK_DGRAM) for _ in range(5)]
    # Below the range the kernel picks from for a socket bound to port 0, so another
    # node starting meanwhile is never given one; and not handed out twice.
    assert all(1024 <= p < floor for p in ports) and len(set(ports)) == len(ports)
    with socket.socket() as s:
        s.bind(("127.0.0.1", ports[0]))  # free: the node it is for can bind it
        s.listen()
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            assert probe.getsockname()[1] >= floor
