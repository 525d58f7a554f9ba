"""papac web and papac play in real headless Chromium, against real node processes.

Skipped only when /usr/bin/chromium is absent (CI installs it: .ci/run).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import websockets
from netutil import free_tcp_port, records, wait_for
from websockets.sync.client import connect as ws_connect
from webutil import (
    CHROMIUM,
    TABLE_RGB,
    Person,
    close_to,
    launch,
    open_page,
    page_status,
    pixel,
    settled_pixel,
    start_stack,
    trial_story,
    url_from,
)

from papac_net.task import load_task_config
from papac_net.web import inbound
from papac_net.web.bench import bench_web
from papac_net.wire import contract as c
from papac_net.wire.codec import decode
from papac_net.wire.session import open_session

needs_chromium = pytest.mark.skipif(
    not CHROMIUM.exists(), reason=f"{CHROMIUM} not installed (apt-get install chromium)"
)

LAYOUT = load_task_config(None).layout
#: Where to write the page's screenshots (docs/figures), when asked.
FIGURES = os.environ.get("PAPAC_WEB_FIGURES")


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = launch(pw)
        yield b
        b.close()


def _status_watch(s, table: str) -> dict:
    out: dict = {}

    def on_status(sample):
        out[str(sample.key_expr)] = decode("node_status", bytes(sample.payload.to_bytes()))

    s.declare_subscriber(c.node_status_key(table, "tracker", "human"), on_status)
    return out


@needs_chromium
def test_page_loads_without_errors_and_draws_the_table(procs, tmp_path, browser):
    stack = start_stack(procs, tmp_path)
    page, console = open_page(browser, stack["base"])  # a spectator
    assert page.evaluate("window.papac.role") == "spectator"
    page.wait_for_timeout(500)
    inside = [(0.0, 0.418), (-0.4, 0.2), (0.3, 0.45), (0.75, 0.3)]
    for x, y in inside:
        s = page.evaluate("([x, y]) => window.papac.tableToScreen(x, y)", [x, y])
        got = settled_pixel(page, s["x"], s["y"], TABLE_RGB)
        assert close_to(got, TABLE_RGB), (x, y, got)
    far = page.evaluate("window.papac.tableToScreen(0, -1.5)")  # off the table, in front of it
    assert not close_to(pixel(page, far["x"], min(far["y"], 690)), TABLE_RGB)
    # A target is drawn in its colour where tableToScreen says (red is target 0).
    t0 = page.evaluate(f"window.papac.tableToScreen({LAYOUT.target_x}, {LAYOUT.target_y[0]})")

    def red(rgb: tuple[int, int, int]) -> bool:
        return rgb[0] > 150 and rgb[1] < 100 and rgb[2] < 100

    got = settled_pixel(page, t0["x"], t0["y"], red)
    assert red(got), got
    page.click("#toggle")
    page.wait_for_function("window.papac.topDown === true")
    page.wait_for_timeout(200)
    for x, y in inside:
        s = page.evaluate("([x, y]) => window.papac.tableToScreen(x, y)", [x, y])
        got = settled_pixel(page, s["x"], s["y"], TABLE_RGB)
        assert close_to(got, TABLE_RGB), ("top-down", x, y, got)
    assert console.errors == []
    page.close()


@needs_chromium
def test_spectator_gets_task_state_at_30_hz_or_more(procs, tmp_path, browser):
    stack = start_stack(procs, tmp_path)
    page, console = open_page(browser, stack["base"])
    n0, t0 = page.evaluate("window.papac.stateFrames"), time.monotonic()
    page.wait_for_timeout(3000)
    n1, t1 = page.evaluate("window.papac.stateFrames"), time.monotonic()
    rate = (n1 - n0) / (t1 - t0)
    print(f"spectator: {rate:.1f} task states a second")
    assert rate >= 30, rate
    assert console.errors == []


@needs_chromium
def test_closing_or_leaving_the_page_drops_liveliness_and_the_agent_sees_the_coactor_go(procs, tmp_path, browser):
    stack = start_stack(procs, tmp_path)
    present: list[tuple[float, bool]] = []
    s = open_session(connect=[procs.endpoint])
    try:

        def on_state(sample):
            msg = decode("agent_state", bytes(sample.payload.to_bytes()))
            present.append((time.monotonic(), msg.coactor_present))

        s.declare_subscriber(c.agent_state_key(procs.table, "papac"), on_state)
        page, console = open_page(browser, stack["base"] + f"?token={stack['token']}")
        assert page.evaluate("window.papac.role") == "player"
        person = Person(page, LAYOUT)
        person.play(lambda st: present and present[-1][1], 10)
        assert present and present[-1][1], "the agent never saw the player"
        # Losing focus drops the token too; focus back declares it again.
        t_blur = time.monotonic()
        page.evaluate("window.dispatchEvent(new Event('blur'))")
        assert wait_for(lambda: present[-1][0] > t_blur and not present[-1][1], 3.0), present[-3:]
        t_focus = time.monotonic()
        page.evaluate("window.dispatchEvent(new Event('focus'))")
        assert wait_for(lambda: present[-1][0] > t_focus and present[-1][1], 3.0), present[-3:]
        assert console.errors == []
        page.close()
        t_close = time.monotonic()
        assert wait_for(lambda: present[-1][0] > t_close and not present[-1][1], 3.0), present[-3:]
        gone = next(t for t, p in present if t > t_close and not p)
        print(f"co-actor gone {gone - t_close:.2f} s after the page closed")
        assert procs.alive("web")
    finally:
        s.close()


def _ws(port: int, query: str = "", origin: str | None = "self"):
    origin = f"http://127.0.0.1:{port}" if origin == "self" else origin
    headers = {"Origin": origin} if origin else {}
    return ws_connect(f"ws://127.0.0.1:{port}/ws{query}", additional_headers=headers, open_timeout=10)


@needs_chromium
def test_refused_connections_and_messages_are_counted_and_the_node_stays_up(procs, tmp_path, browser):
    stack = start_stack(procs, tmp_path)
    port, token = stack["port"], stack["token"]
    s = open_session(connect=[procs.endpoint])
    try:
        status = _status_watch(s, procs.table)
        sent: list = []
        s.declare_subscriber(
            c.tracker_hand_key(procs.table, "human"),
            lambda sample: sent.append(decode("tracker_hand", bytes(sample.payload.to_bytes()))),
        )
        refused = {
            "foreign origin": ("?role=player&token=" + token, "http://evil.example:8000"),
            "no origin": ("", None),
            "missing token": ("?role=player", "self"),
            "wrong token": ("?role=player&token=nope", "self"),
        }
        for what, (query, origin) in refused.items():
            with pytest.raises(websockets.exceptions.InvalidStatus) as err:
                _ws(port, query, origin)
            assert err.value.response.status_code == 403, what
        # The player's page, then a second player for the same actor: refused, with a reason.
        page, console = open_page(browser, stack["base"] + f"?token={token}")
        assert page.evaluate("window.papac.role") == "player"
        msgs = []
        with _ws(port, f"?role=player&token={token}") as second:
            with pytest.raises(websockets.exceptions.ConnectionClosed) as closed:
                while True:
                    msgs.append(json.loads(second.recv(timeout=10)))
        assert closed.value.rcvd.code == 4409
        assert msgs[-1]["type"] == "refused" and "already has a player" in msgs[-1]["reason"]
        page.close()
        assert wait_for(lambda: "the player's page left" in procs.log("web"), 10), procs.log("web")
        # Now a player over a raw socket sends everything a broken or hostile page might.
        with _ws(port, f"?role=player&token={token}") as w:
            assert json.loads(w.recv(timeout=10))["type"] == "hello"
            bad = [
                "not json",
                '{"type": "hand", "id": 1, "p": [NaN, 0.3, 0.1], "vel": [0, 0, 0]}',
                '{"type": "hand", "id": 2, "p": [10.0, 0.3, 0.1], "vel": [0, 0, 0]}',  # 10 m away
                '{"type": "hand", "id": 3, "p": [0.1, 0.3, 0.1], "vel": [300, 0, 0]}',
                '{"type": "hand", "id": 4, "p": [0.1, 0.3], "vel": [0, 0, 0]}',
                json.dumps({"type": "hand", "pad": "x" * 2000}),
                "[1, 2, 3]",
                '{"type": "fly"}',
            ]
            for m in bad:
                w.send(m)
            good = {"type": "hand", "id": 9, "p": [0.2, 0.6, 0.1], "vel": [0.0, 0.0, 0.0]}
            # A 10 kHz flood: far beyond the page's budget, refused message by message.
            for _ in range(2000):
                w.send(json.dumps(good))
            w.send(json.dumps({"type": "echo", "id": 77}))
            time.sleep(1.0)
            w.send(json.dumps({"type": "echo", "id": 78}))
            deadline = time.monotonic() + 10
            got = None
            while time.monotonic() < deadline and got is None:
                m = json.loads(w.recv(timeout=10))
                if m["type"] == "echo" and m["id"] == 78:
                    got = m
            assert got is not None, "the node stopped answering"
        key = c.node_status_key(procs.table, "tracker", "human")
        want = {
            "web/origin": 2,
            "web/token": 2,
            "web/second_player": 1,
            "web/not_json": 1,
            "web/value": 2,
            "web/off_table": 1,
            "web/speed": 1,
            "web/oversize": 1,
            "web/not_object": 1,
            "web/type": 1,
            "web/rate": 1000,
        }

        def counted():
            rej = status.get(key).rejected if key in status else {}
            return all(rej.get(k, 0) >= n for k, n in want.items()) and rej

        assert wait_for(counted, 5), (status.get(key), want)
        rej = status[key].rejected
        assert rej["web/rate"] < 2000  # some of the flood fit the bucket: the burst
        assert procs.alive("web")
        # Nothing refused reached the wire: every sample published is a sane one.
        assert sent and all(abs(m.p[0]) < 1.2 and -0.4 < m.p[1] < 1.3 for m in sent)
        assert all(abs(v) < 20 for m in sent for v in m.vel)
        assert console.errors == []
    finally:
        s.close()


@needs_chromium
def test_a_person_plays_against_papac_through_papac_play(tmp_path, browser, watch):
    out, rec = tmp_path / "run", tmp_path / "trials.jsonl"
    trials = 5
    argv = [sys.executable, "-m", "papac_net.cli", "play", "--trials", str(trials), "--port", "0"]
    argv += ["--out", str(out), "--records", str(rec), "--table", f"play{os.getpid()}", "--timeout", "240"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    watch.add(lambda: [("papac play", "".join(lines))])
    watch.add_dir(out)
    try:
        while (url := url_from("".join(lines))) is None:
            line = proc.stdout.readline()
            assert line, "papac play ended before printing its URL:\n" + "".join(lines)
            lines.append(line)
        page, console = open_page(browser, url)
        assert page.evaluate("window.papac.role") == "player"
        person = Person(page, LAYOUT)
        shot = []

        def until(st: dict) -> bool:
            if FIGURES and not shot and st["phase"] == "held" and st["trial"] >= 1:
                shot.append(st)  # the docs' screenshots, mid-trial (the toggle, not the mouse)
                page.screenshot(path=str(Path(FIGURES) / "web-3d.png"))
                page.evaluate("document.getElementById('toggle').click()")
                page.wait_for_timeout(150)
                page.screenshot(path=str(Path(FIGURES) / "web-top.png"))
                page.evaluate("document.getElementById('toggle').click()")
            return st["phase"] == "done"

        assert person.play(until, 200), trial_story(records(rec)) + "\n" + page_status(page)
        status = page_status(page)
        page.close()
        rest, _ = proc.communicate(timeout=60)
        lines.append(rest)
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(10)
    text = "".join(lines)
    assert proc.returncode == 0, text
    recs = records(rec)
    story = f"{text}\n{trial_story(recs)}\npage: {status}\nagent log:\n{(out / 'agent.log').read_text()[-3000:]}"
    assert "this run" in text and f"trials completed: {trials} of {trials}" in text, story
    assert len(recs) == trials
    pickers = [actor for r in recs for _, actor in r["picks"]]
    print("picks:", pickers, "completed by:", [r["completed_by"] for r in recs])
    assert "human" in pickers and "papac" in pickers, pickers
    assert any(r["completed_by"] == "human" for r in recs), [r["completed_by"] for r in recs]
    assert all(r["completed"] for r in recs)
    assert console.errors == []


@needs_chromium
def test_with_a_motion_bridge_the_page_shows_its_mode_and_separation(procs, tmp_path, browser):
    rec = tmp_path / "trials.jsonl"
    procs.start("task", "task", "--trials", "3", "--records", str(rec), listen=True)
    procs.start("agent", "agent", "--bridged")
    procs.start("bridge", "motion-bridge", "--driver", "avatar")
    port = free_tcp_port()
    procs.start("web", "web", "--port", str(port), "--token", "tk")
    assert wait_for(lambda: "papac web: http://" in procs.log("web"), 30), procs.log("web")
    page, console = open_page(browser, f"http://127.0.0.1:{port}/?token=tk")
    Person(page, LAYOUT).play(lambda st: page.evaluate("window.papac.bridge") is not None, 15)
    bridge = page.evaluate("window.papac.bridge")
    assert bridge is not None and bridge["mode"] in ("tracking", "slowed", "protective_stop", "watchdog_stop")
    text = page.inner_text("#bridge")
    assert text.startswith("bridge: ") and "separation" in text and " m" in text, text
    assert console.errors == []


# ---------------------------------------------------------------------------
# The page's input rules, without a browser.


def test_inbound_refuses_what_a_page_must_not_send():
    b = inbound.HandBounds.for_table(1.65, 0.836)
    ok = inbound.hand_sample(inbound.parse('{"type": "hand", "id": 3, "p": [0.1, 0.4, 0.015], "vel": [0.5, 0, 0]}'), b)
    assert ok == inbound.HandSample(3, (0.1, 0.4, 0.015), (0.5, 0.0, 0.0))
    cases = {
        "x" * 2000: "oversize",
        "{nope": "not_json",
        '{"type": "hand", "p": [NaN, 0, 0]}': "value",
        '{"type": "hand", "p": [Infinity, 0, 0]}': "value",
        "[1]": "not_object",
        '{"p": [0, 0, 0]}': "type",
    }
    for text, reason in cases.items():
        with pytest.raises(inbound.PageInputError) as e:
            inbound.hand_sample(inbound.parse(text), b)
        assert e.value.reason == reason, text
    hands = {
        '{"type": "hand", "p": [10.0, 0.4, 0.0], "vel": [0, 0, 0]}': "off_table",
        '{"type": "hand", "p": [0.0, 0.4, -1.0], "vel": [0, 0, 0]}': "off_table",
        '{"type": "hand", "p": [0.0, 0.4, 0.0], "vel": [0, 11, 0]}': "speed",
        '{"type": "hand", "p": [0.0, 0.4], "vel": [0, 0, 0]}': "value",
        '{"type": "hand", "p": [0.0, 0.4, true], "vel": [0, 0, 0]}': "value",
        '{"type": "hand", "id": "7", "p": [0.0, 0.4, 0.0], "vel": [0, 0, 0]}': "value",
    }
    for text, reason in hands.items():
        with pytest.raises(inbound.PageInputError) as e:
            inbound.hand_sample(inbound.parse(text), b)
        assert e.value.reason == reason, text


def test_rate_limit_lets_a_page_through_and_stops_a_flood():
    lim = inbound.RateLimit(rate=250.0, burst=50.0)
    page = sum(lim.allow(i / 120.0) for i in range(1200))  # 10 s at 120 Hz
    assert page == 1200
    flood = inbound.RateLimit(rate=250.0, burst=50.0)
    passed = sum(flood.allow(i / 10000.0) for i in range(10000))  # 1 s at 10 kHz
    assert 250 <= passed <= 310


@needs_chromium
def test_bench_web_reports_both_round_trips(browser, tmp_path, watch):
    watch.add_dir(tmp_path)
    out = bench_web(samples=30, browser=browser, log_dir=tmp_path)
    assert out["hand_samples"] >= 20 and out["echo_samples"] >= 30, out
    assert 0 < out["echo_p50_ms"] < 5000 and 0 < out["web_p50_ms"] < 5000, out


def test_papac_play_hands_the_web_node_a_token_that_begins_with_a_dash(tmp_path):
    """secrets.token_urlsafe draws "-" first once in 64: passed as a separate argument,
    argparse read it as an option and the web node died (exit 2) before its URL."""
    from papac_net.cli import build_parser
    from papac_net.web.play import build_children

    args = build_parser().parse_args(["play", "--trials", "2", "--records", str(tmp_path / "t.jsonl")])
    web = next(ch for ch in build_children(args, tmp_path, 7447, "-Xk9_token") if ch.name == "web")
    argv = list(web.argv)
    parsed = build_parser().parse_args(argv[argv.index("web") :])
    assert parsed.token == "-Xk9_token"
