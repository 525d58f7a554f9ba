"""Helpers for the browser tests: headless Chromium, the web stack, a scripted person.

The browser is the system's Chromium (``/usr/bin/chromium``; Playwright's own download
is not used), headless, with SwiftShader for WebGL 2.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from netutil import free_tcp_port, wait_for

from papac_net.web.bench import CHROMIUM_ARGS  # one list of the flags this machine needs

CHROMIUM = Path("/usr/bin/chromium")
#: The table top's colour on the page (scene.js TABLE_COLOUR), RGB.
TABLE_RGB = (0xC8, 0xA4, 0x6E)
VIEWPORT = {"width": 1000, "height": 700}


def launch(playwright: Any) -> Any:
    return playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)


class Console:
    """A page's console errors and uncaught exceptions (the page must have none)."""

    def __init__(self, page: Any) -> None:
        self.errors: list[str] = []
        page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: self.errors.append(f"uncaught: {e}"))


def start_stack(procs: Any, tmp: Path, trials: int = 4, seed: int = 0, token: str = "t0ken-for-tests") -> dict:
    """task (listening), agent and ``papac web`` on free ports; returns url, port, token, records."""
    rec = tmp / "trials.jsonl"
    procs.start("task", "task", "--trials", str(trials), "--seed", str(seed), "--records", str(rec), listen=True)
    procs.start("agent", "agent", "--seed", str(seed + 3))
    port = free_tcp_port()
    procs.start("web", "web", "--port", str(port), "--token", token)
    assert wait_for(lambda: "papac web: http://" in procs.log("web"), 30), procs.log("web")
    return {"port": port, "token": token, "records": rec, "base": f"http://127.0.0.1:{port}/"}


def open_page(browser: Any, url: str) -> tuple[Any, Console]:
    page = browser.new_page(viewport=VIEWPORT)
    console = Console(page)
    page.goto(url)
    page.wait_for_function("window.papac && window.papac.connected && window.papac.state !== null", timeout=30000)
    return page, console


def pixel(page: Any, x: float, y: float) -> tuple[int, int, int]:
    """The canvas's RGB at page pixel (x, y) (the WebGL canvas keeps its drawing buffer)."""
    return tuple(
        page.evaluate(
            """([x, y]) => {
              const c = document.getElementById('view'), r = c.getBoundingClientRect();
              const k = document.createElement('canvas'); k.width = c.width; k.height = c.height;
              const g = k.getContext('2d'); g.drawImage(c, 0, 0);
              const sx = (x - r.left) * c.width / r.width, sy = (y - r.top) * c.height / r.height;
              return Array.from(g.getImageData(Math.round(sx), Math.round(sy), 1, 1).data.slice(0, 3));
            }""",
            [x, y],
        )
    )


def close_to(rgb: tuple[int, ...], want: tuple[int, ...], tol: int = 12) -> bool:
    return all(abs(a - b) <= tol for a, b in zip(rgb, want, strict=True))


class Person:
    """A scripted person at the page: mouse moves at ``speed`` m/s on the table, presses
    to put the hand down on the disc, carries it to the target, releases.

    It picks up on alternate trials and otherwise waits at its rest area, so PAPAc picks
    up on its own too; a disc PAPAc passes (or leaves) it fetches.
    """

    def __init__(self, page: Any, layout: Any, actor: str = "human", speed: float = 1.0, dt: float = 0.016) -> None:
        self.page, self.layout, self.actor, self.speed, self.dt = page, layout, actor, speed, dt
        self.pos: tuple[float, float] | None = None
        self.down = False
        self.trial_seen_at: dict[int, float] = {}

    def rest(self, state: dict) -> tuple[float, float]:
        side = state["sides"].get(self.actor, "B")
        return tuple(self.layout.side(side).rest_centre)  # type: ignore[return-value]

    def move_to_px(self, x: float, y: float) -> None:
        s = self.page.evaluate("([x, y]) => window.papac.tableToScreen(x, y)", [x, y])
        self.page.mouse.move(s["x"], s["y"])

    def press(self, down: bool) -> None:
        if down != self.down:
            (self.page.mouse.down if down else self.page.mouse.up)()
            self.down = down

    def step(self) -> dict | None:
        """One tick: read the task state, choose a goal, move one step towards it."""
        st = self.page.evaluate("window.papac.state")
        if st is None:
            return None
        if self.pos is None:
            self.pos = self.rest(st)
        goal, want_down = self.rest(st), False
        disc, trial = st.get("disc"), st["trial"]
        if st["phase"] in ("free", "held") and disc is not None:
            started = self.trial_seen_at.setdefault(trial, time.monotonic())
            dx, dy = disc["p"][0], disc["p"][1]
            if disc["holder"] == self.actor:
                goal, want_down = tuple(st["target"]["p"]), True
            elif disc["holder"] is None:
                # A disc it passed itself it leaves to PAPAc (the passer does not take it back).
                passed_by = disc["passed_by"]
                mine = passed_by != self.actor and (
                    trial % 2 == 0 or passed_by is not None or time.monotonic() - started > 6.0
                )
                if mine:
                    goal = (dx, dy)
                    # Down only when over the disc: a pass is a release, a pick a press.
                    want_down = math.hypot(dx - self.pos[0], dy - self.pos[1]) < 0.02
        if not want_down:
            self.press(False)
        d = math.hypot(goal[0] - self.pos[0], goal[1] - self.pos[1])
        step = self.speed * self.dt
        if d > 1e-6:
            f = min(1.0, step / d)
            self.pos = (self.pos[0] + f * (goal[0] - self.pos[0]), self.pos[1] + f * (goal[1] - self.pos[1]))
        self.move_to_px(*self.pos)
        if want_down:
            self.press(True)
        return st

    def play(self, until: Any, timeout: float) -> bool:
        """Step until ``until(state)`` or ``timeout`` s; True if reached."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            t0 = time.monotonic()
            st = self.step()
            if st is not None and until(st):
                self.press(False)
                return True
            time.sleep(max(0.0, self.dt - (time.monotonic() - t0)))
        return False


def trial_story(recs: list[dict], every_s: float = 1.0) -> str:
    """Each trial in a line or a few, for a failure message: who picked and passed when
    (s from the disc's appearance), how it ended, and, for a trial left incomplete, where
    each hand was every ``every_s`` s (x, y, z in cm)."""
    out = []
    for r in recs:
        t0 = r["t_start"]
        end = "completed by " + str(r["completed_by"]) if r["completed"] else "INCOMPLETE"
        dur = f"{r['t_end'] - t0:.1f} s" if r.get("t_end") is not None else "running"
        picks = ", ".join(f"{a} {t - t0:.1f}" for t, a in r["picks"]) or "none"
        passes = ", ".join(f"{p[1]} {p[0] - t0:.1f}" for p in r["passes"]) or "none"
        out.append(f"trial {r['trial']}: {end} after {dur}; picks {picks}; passes {passes}")
        if not r["completed"]:
            for actor, path in sorted(r.get("paths", {}).items()):
                seen, pts = -math.inf, []
                for t, x, y, z in path:
                    if t - seen >= every_s:
                        seen = t
                        pts.append(f"{t - t0:.0f}s ({100 * x:.0f},{100 * y:.0f},{100 * z:.0f})")
                out.append(f"  {actor}: " + " ".join(pts))
    return "\n".join(out)


def page_status(page: Any) -> str:
    """What the page itself says: connection, trial, message."""
    ids = ["conn", "trial", "msg", "role"]
    return page.evaluate("(ids) => ids.map((i) => document.getElementById(i)?.textContent).join(' | ')", ids)


def url_from(text: str) -> str | None:
    m = re.search(r"(http://127\.0\.0\.1:\d+/\?token=[A-Za-z0-9_-]+)", text)
    return m.group(1) if m else None


def settled_pixel(
    page: Any,
    x: float,
    y: float,
    want: tuple[int, int, int] | Callable[[tuple[int, int, int]], bool],
    timeout: float = 3.0,
) -> tuple[int, int, int]:
    """The canvas's RGB at (x, y), read until it is close to ``want`` (an RGB, or a test
    of the RGB) or ``timeout`` (s) passes: the page lowers its drawing resolution when
    frames are slow, and the frame right after a resize can be blank."""
    ok = want if callable(want) else (lambda rgb: close_to(rgb, want))
    got = pixel(page, x, y)
    t_end = time.monotonic() + timeout
    while not ok(got) and time.monotonic() < t_end:
        page.wait_for_timeout(50)
        got = pixel(page, x, y)
    return got
