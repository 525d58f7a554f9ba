"""Fixtures for the multi-process tests (plain helpers are in ``netutil.py``).

Every fixture that starts child processes registers them with the test's :class:`Watch`;
when the test body ends, the children are stopped and everything they printed is
scanned: a Python traceback in any child fails the test, naming the child and quoting
the traceback.
"""

from __future__ import annotations

import os
from typing import Any

import pytest
import zenoh
from netutil import Child, Procs, Watch, free_tcp_port

from papac_net.wire import session as ws

WATCH = pytest.StashKey[Watch]()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item):
    try:
        result = yield
    except BaseException as failed:
        _check(item, failed)
        raise
    _check(item, None)
    return result


def _check(item: pytest.Item, failed: BaseException | None) -> None:
    watch = item.stash.get(WATCH, None)
    if watch is None or watch.checked:
        return
    watch.checked = True
    watch.stop()
    problems = watch.problems()
    if problems:
        msg = "a child process printed a Python traceback:\n" + "\n".join(problems)
        if failed is not None:
            raise pytest.fail.Exception(msg + "\n(the test had failed too; see the exception above)") from failed
        pytest.fail(msg, pytrace=False)


@pytest.fixture
def watch(request) -> Any:
    """The test's :class:`Watch` (stopped and scanned when the test body ends)."""
    w = Watch()
    request.node.stash[WATCH] = w
    yield w
    if not w.checked:  # the body never ran (a fixture failed): still clean up
        w.checked = True
        w.stop()


@pytest.fixture
def procs(tmp_path, request, watch) -> Any:
    """:class:`Procs` on a table of its own and a free loopback port, logs in tmp_path."""
    p = Procs(tmp_path, f"t{os.getpid()}x{abs(hash(request.node.name)) % 100000}", free_tcp_port())
    watch.add(p.logs, stop=p.stop_all)
    yield p
    p.stop_all()


@pytest.fixture
def sessions():
    """open(...) -> session, closed at teardown (an unclosed session can hang exit)."""
    opened: list[zenoh.Session] = []

    def open_(**kw: Any) -> zenoh.Session:
        s = ws.open_session(**kw)
        opened.append(s)
        return s

    yield open_
    for s in opened:
        if not s.is_closed():
            s.close()


@pytest.fixture
def children(watch):
    """spawn(code) -> :class:`Child`; all killed, and their output scanned, at the end."""
    made: list[Child] = []

    def spawn(code: str) -> Child:
        ch = Child(code)
        made.append(ch)
        return ch

    def close_all() -> None:
        for ch in made:
            ch.close()

    watch.add(lambda: [(f"python -c #{i}", ch.output()) for i, ch in enumerate(made)], stop=close_all)
    yield spawn
    close_all()
