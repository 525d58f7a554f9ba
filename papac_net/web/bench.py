"""papac bench web: pointer event -> tracker sample -> PAPAc setpoint -> back on the page.

Starts task, agent and ``papac web`` as processes on loopback and a headless Chromium
(``/usr/bin/chromium``, or ``executable``) on the page in benchmark mode: pointer moves
alternate between a hand sample (answered by the ``sp`` message that carries the agent's
first setpoint computed from it) and an echo (answered by the web node at once, the
WebSocket floor).  Both are timed on the page from the pointer event's timestamp, so
they share the browser, the socket and the server process.  Returns the figures in ms.
"""

from __future__ import annotations

import math
import secrets
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from papac_net.supervisor import Child, free_port, papac_argv

CHROMIUM_ARGS = [
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
]


def _pct(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    s = sorted(xs)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


def _drive(browser: Any, wport: int, token: str, samples: int, rate_hz: float) -> dict[str, list[float]]:
    """Open the page in benchmark mode, move the pointer, return the page's round trips (ms)."""
    page = browser.new_page(viewport={"width": 1000, "height": 700})
    try:
        page.goto(f"http://127.0.0.1:{wport}/?token={token}&bench=1")
        page.wait_for_function("window.papac && window.papac.connected && window.papac.state", timeout=30000)
        page.wait_for_function("window.papac.agentState && window.papac.agentState.coactor_present !== undefined")
        # A circle over the table, lifted (never a pick): one hand sample and one echo per pair.
        period = 1.0 / rate_hz
        next_t = time.monotonic()
        for i in range(2 * int(samples * 1.15) + 20):  # margin: a few samples share a setpoint
            a = 2 * math.pi * i / 240
            s = page.evaluate(
                "([x, y]) => window.papac.tableToScreen(x, y)", [0.25 * math.cos(a), 0.45 + 0.2 * math.sin(a)]
            )
            page.mouse.move(s["x"], s["y"])
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))
        time.sleep(1.0)
        return page.evaluate("window.papac.benchmark.results()")
    finally:
        page.close()


def bench_web(
    samples: int = 1000,
    executable: str = "/usr/bin/chromium",
    rate_hz: float = 60.0,
    browser: Any = None,
    log_dir: Path | None = None,
) -> dict[str, object]:
    """Round trips (ms) for ``samples`` hand samples and as many echoes, p50/p99 of each.

    ``browser``: a Playwright browser to use (else Chromium at ``executable`` is launched);
    ``log_dir``: keep the nodes' logs and records there (else a temporary directory).
    """
    from playwright.sync_api import sync_playwright

    zport, wport, token, table = free_port(), free_port(), secrets.token_urlsafe(12), f"bench{secrets.token_hex(3)}"
    net = ["--connect", f"tcp/127.0.0.1:{zport}", "--listen", "tcp/127.0.0.1:0", "--table", table]
    with tempfile.TemporaryDirectory(prefix="papac-bench-web-") as tmp:
        d = Path(log_dir) if log_dir is not None else Path(tmp)
        children = [
            Child("task", papac_argv("task", "--table", table, "--listen", f"tcp/127.0.0.1:{zport}",
                                     "--trials", "100000", "--records", str(d / "trials.jsonl")), d / "task.log"),
            Child("agent", papac_argv("agent", *net), d / "agent.log"),
            Child("web", papac_argv("web", *net, "--port", str(wport), f"--token={token}"), d / "web.log"),
        ]  # fmt: skip
        try:
            for ch in children:
                ch.start()
            deadline = time.monotonic() + 30
            while "papac web: http://" not in (d / "web.log").read_text(errors="replace"):
                if time.monotonic() > deadline:
                    raise RuntimeError("papac web did not start: " + (d / "web.log").read_text()[-2000:])
                time.sleep(0.05)
            if browser is not None:
                res = _drive(browser, wport, token, samples, rate_hz)
            else:
                with sync_playwright() as pw:
                    own = pw.chromium.launch(executable_path=executable, headless=True, args=CHROMIUM_ARGS)
                    try:
                        res = _drive(own, wport, token, samples, rate_hz)
                    finally:
                        own.close()
        finally:
            for ch in reversed(children):
                ch.stop()
    hand, echo = res["hand"], res["echo"]
    out: dict[str, object] = {
        "bench": "web",
        "hand_samples": len(hand),
        "echo_samples": len(echo),
        "web_p50_ms": round(_pct(hand, 0.5), 2),
        "web_p99_ms": round(_pct(hand, 0.99), 2),
        "echo_p50_ms": round(_pct(echo, 0.5), 2),
        "echo_p99_ms": round(_pct(echo, 0.99), 2),
        "web_mean_ms": round(statistics.fmean(hand), 2) if hand else None,
        "echo_mean_ms": round(statistics.fmean(echo), 2) if echo else None,
    }
    p50e = _pct(echo, 0.5)
    out["web_over_echo_p50"] = round(_pct(hand, 0.5) / p50e, 2) if p50e and p50e > 0 else None
    return out


if __name__ == "__main__":
    import json
    import sys

    print(json.dumps(bench_web(int(sys.argv[1]) if len(sys.argv) > 1 else 1000)))
