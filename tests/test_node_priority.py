"""Scheduling by role: the agent and the tracker bridge run every thread (Zenoh's
included) round-robin real-time at ROLE_REALTIME; the task stays at the default."""

import os
from pathlib import Path

import pytest
from netutil import wait_for

from papac_net.nodes.node import LOOP_ABOVE, ROLE_REALTIME, set_niceness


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
