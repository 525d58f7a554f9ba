"""Scheduling by role: the agent and the tracker bridge run every thread (Zenoh's
included) round-robin real-time at ROLE_REALTIME; the task yields (YIELD_NICENESS)."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest
from netutil import free_tcp_port, wait_for

from papac_net.nodes.node import LOOP_ABOVE, ROLE_REALTIME, YIELD_NICENESS, set_niceness


def thread_niceness(pid: int) -> list[int]:
    """The niceness of every thread of process ``pid`` (field 19 of /proc/<pid>/task/*/stat)."""
    out = []
    for stat in Path(f"/proc/{pid}/task").glob("*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # a thread that has just ended
        out.append(int(fields[16]))  # field 19 counted from 1, with pid and comm cut off
    return out


def thread_scheduling(pid: int) -> dict[int, tuple[int, int]]:
    """(policy, real-time priority) of every thread of process ``pid``, by thread id."""
    out = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            tid = int(task.name)
            out[tid] = (os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
        except (OSError, ValueError):
            continue
    return out


def _can_raise() -> bool:
    try:
        os.setpriority(os.PRIO_PROCESS, 0, os.getpriority(os.PRIO_PROCESS, 0) - 1)
    except OSError:
        return False
    os.setpriority(os.PRIO_PROCESS, 0, os.getpriority(os.PRIO_PROCESS, 0) + 1)
    return True


def test_set_niceness_covers_every_thread_of_the_process():
    import threading

    ready, done = threading.Event(), threading.Event()
    t = threading.Thread(target=lambda: (ready.set(), done.wait(5)))
    t.start()
    ready.wait(5)
    before = os.getpriority(os.PRIO_PROCESS, 0)
    try:
        if not set_niceness(before + 1):  # lowering one's priority needs no privilege
            pytest.skip("setpriority refused")
        assert set(thread_niceness(os.getpid())) == {before + 1}
    finally:
        done.set()
        t.join()
        set_niceness(before) if _can_raise() else None


@pytest.mark.skipif(not _can_raise(), reason="raising a priority needs CAP_SYS_NICE")
def test_agent_and_tracker_threads_run_ahead_and_the_task_does_not(procs):
    procs.start("task", "task", "--trials", "2", "--records", str(procs.tmp / "trials.jsonl"), listen=True)
    agent = procs.start("agent", "agent")
    tracker = procs.start("tracker", "tracker-bridge", "--source", "sim")
    assert wait_for(lambda: "is here" in procs.log("agent") and "is here" in procs.log("tracker"), 60)
    for p, role in ((agent, "agent"), (tracker, "tracker")):
        rr = ROLE_REALTIME[role]
        # The node's loop (the main thread, tid = pid) above Zenoh's threads, all real-time:
        # raised once the loop starts, which may be just after the peers are seen.
        loop = (os.SCHED_RR, rr + LOOP_ABOVE)
        assert wait_for(lambda p=p, loop=loop: thread_scheduling(p.pid).get(p.pid) == loop, 30), role
        sched = thread_scheduling(p.pid)
        assert sched.pop(p.pid) == loop, role
        assert len(sched) > 3 and set(sched.values()) == {(os.SCHED_RR, rr)}, (role, sched)
    assert set(thread_scheduling(procs.procs["task"].pid).values()) == {(os.SCHED_OTHER, 0)}


def test_the_task_node_yields_on_every_thread(procs):
    # No privilege needed: a process may always lower its own priority.
    task = procs.start("task", "task", "--trials", "2", "--records", str(procs.tmp / "trials.jsonl"), listen=True)
    assert wait_for(lambda: "up" in procs.log("task"), 30), procs.log("task")
    base = os.getpriority(os.PRIO_PROCESS, 0)  # what the test's children start from
    want = max(base, YIELD_NICENESS)
    assert wait_for(lambda: len(thread_niceness(task.pid)) > 3, 10)
    assert set(thread_niceness(task.pid)) == {want}, thread_niceness(task.pid)


CALL_YIELDING = """
import os, threading, time
from papac_net.nodes.node import call_yielding
from papac_net.wire.session import open_session
got = []


def subscribed():
    s = open_session(listen=["tcp/127.0.0.1:PORT"], connect=[])
    return s, s.declare_subscriber("nice/test", lambda sample: got.append(1))  # its own callback thread


a, sub = call_yielding(subscribed)
b = open_session(connect=["tcp/127.0.0.1:PORT"], listen=[])
time.sleep(1.0)  # the link's reader and writer threads start now, from Zenoh's own
b.put("nice/test", b"1")
time.sleep(0.5)
assert got, "the subscription never ran"
main = threading.get_native_id()
print({int(t): os.getpriority(os.PRIO_PROCESS, int(t)) for t in os.listdir("/proc/self/task")}, main)
b.close(); a.close()
"""


def test_call_yielding_gives_zenohs_threads_its_niceness_and_leaves_the_callers(tmp_path):
    # In a fresh process: Zenoh's threads are the process's, started with its first session.
    port = free_tcp_port()
    code = CALL_YIELDING.replace("PORT", str(port))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    line = out.stdout.strip().splitlines()[-1]
    nice, main = ast.literal_eval(line.rsplit(" ", 1)[0]), int(line.rsplit(" ", 1)[1])
    base = os.getpriority(os.PRIO_PROCESS, 0)
    assert nice.pop(main) == base, (nice, main)
    assert len(nice) > 3 and set(nice.values()) == {max(base, YIELD_NICENESS)}, nice
