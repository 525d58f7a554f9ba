"""The HTTP and WebSocket side of ``papac web``: the page's files and one socket per page.

One asyncio server (the ``websockets`` package) on loopback serves the static page and
upgrades ``/ws`` to a WebSocket.  A socket is a spectator (``/ws``) or the player
(``/ws?role=player&token=...``).  Refused, and counted in the node's status under
``web/<reason>``: a handshake whose Origin is not this server's own page, a player
without the run's token, a second player for the actor, and every page message that
:mod:`papac_net.web.inbound` refuses.  Frames go out at the display rate, coalesced.
"""

from __future__ import annotations

import asyncio
import http
import ipaddress
import json
import logging
import secrets
import time
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import msgspec
from websockets.asyncio.server import ServerConnection, broadcast, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

from papac_net.sim import PAPER
from papac_net.web import inbound
from papac_net.web.node import WebNode

log = logging.getLogger("papac.web")

STATIC = Path(__file__).parent / "static"
#: The files the page may fetch, path -> (file under static/, content type); nothing else is served.
FILES: dict[str, tuple[str, str]] = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/app.js": ("app.js", "text/javascript; charset=utf-8"),
    "/scene.js": ("scene.js", "text/javascript; charset=utf-8"),
    "/input.js": ("input.js", "text/javascript; charset=utf-8"),
    "/xr.js": ("xr.js", "text/javascript; charset=utf-8"),
    "/results.js": ("results.js", "text/javascript; charset=utf-8"),
    "/vendor/three/three.module.min.js": ("vendor/three/three.module.min.js", "text/javascript; charset=utf-8"),
    "/vendor/three/three.core.min.js": ("vendor/three/three.core.min.js", "text/javascript; charset=utf-8"),
    "/vendor/three/LICENSE": ("vendor/three/LICENSE", "text/plain; charset=utf-8"),
}
#: A WebSocket may carry at most this much before the library closes it (1009); the
#: page's own limit (inbound.MAX_MESSAGE_BYTES) refuses and counts anything above 1 KiB.
WS_MAX_SIZE = 64 * 1024
#: Close code for a refused second player (application range).
CLOSE_REFUSED = 4409


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or address) is this machine only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class WebServer:
    """Serves one :class:`WebNode` to browsers on ``host:port``; ``token`` admits the player."""

    def __init__(self, node: WebNode, host: str, port: int, token: str, rate_hz: float = 60.0) -> None:
        self.node, self.host, self.port, self.token = node, host, port, token
        self.period = 1.0 / max(1.0, min(rate_hz, 240.0))
        self.origins = {f"http://127.0.0.1:{port}", f"http://localhost:{port}", f"http://[::1]:{port}"}
        if not is_loopback(host):
            self.origins.add(f"http://{host}:{port}")
            log.warning("web: serving on %s, not loopback: other machines can reach this page", host)
        self.clients: set[ServerConnection] = set()
        self.player: ServerConnection | None = None
        self._away: dict[ServerConnection, bool] = {}
        self._layout_version = 0
        self._files = {path: ((STATIC / name).read_bytes(), ctype) for path, (name, ctype) in FILES.items()}
        self.loop: asyncio.AbstractEventLoop | None = None

    @property
    def url(self) -> str:
        host = "127.0.0.1" if is_loopback(self.host) else self.host
        return f"http://{host}:{self.port}/?token={self.token}"

    # ------------------------------------------------------------ handshake
    def _refuse(self, conn: ServerConnection, status: http.HTTPStatus, what: str, detail: str) -> Response:
        self.node.count_refused(what, detail)
        log.warning("web: refused %s: %s", what, detail)
        return conn.respond(status, f"{detail}\n")

    def process_request(self, conn: ServerConnection, request: Request) -> Response | None:
        url = urlsplit(request.path)
        if url.path != "/ws":
            entry = self._files.get(url.path)
            if url.path == "/favicon.ico":
                return Response(204, "No Content", Headers([("Content-Length", "0")]), b"")
            if entry is None:
                return conn.respond(http.HTTPStatus.NOT_FOUND, "not found\n")
            body, ctype = entry
            headers = Headers(
                [("Content-Type", ctype), ("Content-Length", str(len(body))), ("Cache-Control", "no-store")]
            )
            return Response(200, "OK", headers, body)
        origin = request.headers.get("Origin")
        if origin not in self.origins:
            return self._refuse(conn, http.HTTPStatus.FORBIDDEN, "origin", f"origin {origin!r} is not this page's")
        query = parse_qs(url.query)
        role = query.get("role", ["spectator"])[0]
        if role not in ("player", "spectator"):
            return self._refuse(
                conn, http.HTTPStatus.BAD_REQUEST, "role", f"role {role[:32]!r} is not player or spectator"
            )
        if role == "player":
            given = query.get("token", [""])[0]
            if not given:
                return self._refuse(conn, http.HTTPStatus.FORBIDDEN, "token", "a player needs the run's token")
            if not secrets.compare_digest(given.encode(), self.token.encode()):
                return self._refuse(conn, http.HTTPStatus.FORBIDDEN, "token", "wrong token")
        return None

    # ------------------------------------------------------------ sockets
    async def handler(self, conn: ServerConnection) -> None:
        role = parse_qs(urlsplit(conn.request.path).query).get("role", ["spectator"])[0]  # type: ignore[union-attr]
        if role == "player":
            if self.player is not None:
                reason = f"actor {self.node.actor} already has a player; this page can watch only"
                self.node.count_refused("second_player", reason)
                log.warning("web: refused a second player for %s", self.node.actor)
                await conn.send(json.dumps({"type": "refused", "reason": reason}))
                await conn.close(CLOSE_REFUSED, "actor already has a player")
                return
            self.player = conn
            self._away[conn] = False
            self.node.set_playing(True)
            log.info("web: a player's page joined")
        hello = {
            "type": "hello",
            "role": role,
            "actor": self.node.actor,
            "agent": self.node.agent,
            "table": self.node.table,
            "layout": self.node.mirror.layout,
            "rate_hz": 1.0 / self.period,
            "paper": PAPER,
        }
        await conn.send(json.dumps(hello))
        self.clients.add(conn)
        limit = inbound.RateLimit()
        try:
            async for data in conn:
                self._on_message(conn, role, data, limit)
        except ConnectionClosed as e:
            if e.rcvd is not None and e.rcvd.code == 1009 or (e.sent is not None and e.sent.code == 1009):
                self.node.count_refused("oversize", "message beyond the socket's limit")
        finally:
            self.clients.discard(conn)
            self._away.pop(conn, None)
            if self.player is conn:
                self.player = None
                self.node.set_playing(False)
                log.info("web: the player's page left")

    def _on_message(self, conn: ServerConnection, role: str, data: str | bytes, limit: inbound.RateLimit) -> None:
        try:
            if not limit.allow(time.monotonic()):
                raise inbound.PageInputError("rate", "more messages a second than a page sends")
            msg = inbound.parse(data)
            kind = msg["type"]
            if kind == "echo":
                sid = msg.get("id")
                if isinstance(sid, bool) or not isinstance(sid, int):
                    raise inbound.PageInputError("value", "echo id must be an integer")
                broadcast([conn], json.dumps({"type": "echo", "id": sid}))
                return
            if kind not in ("hand", "away", "back"):
                raise inbound.PageInputError("type", f"unknown type {kind[:32]!r}")
            if role != "player" or self.player is not conn:
                raise inbound.PageInputError("role", f"a spectator cannot send {kind!r}")
            if kind == "hand":
                sample = inbound.hand_sample(msg, self._bounds())
                if not self._away.get(conn):
                    self.node.send_hand(sample.id, sample.p, sample.vel)
            else:
                self._away[conn] = kind == "away"
                self.node.set_playing(kind == "back")
        except inbound.PageInputError as e:
            self.node.count_refused(e.reason, str(e))

    def _bounds(self) -> inbound.HandBounds:
        lay = self.node.mirror.layout.get("layout", {})
        return inbound.HandBounds.for_table(float(lay.get("length", 1.65)), float(lay.get("width", 0.836)))

    def _on_setpoint(self, page_id: int, p: list[float]) -> None:
        # Zenoh's thread: hand the answer to the event loop, which owns the socket.
        if self.loop is not None:
            self.loop.call_soon_threadsafe(self._send_sp, page_id, p)

    def _send_sp(self, page_id: int, p: list[float]) -> None:
        if self.player is not None:
            broadcast([self.player], json.dumps({"type": "sp", "id": page_id, "p": p}))

    # ------------------------------------------------------------ loops
    async def _frames(self) -> None:
        seen = -1
        enc = msgspec.json.Encoder()
        next_t = time.monotonic()
        while not self.node.stopping.is_set():
            now = time.monotonic()
            self.node.publish_status(now)
            m = self.node.mirror
            if m.version != seen and self.clients:
                seen = m.version
                broadcast(self.clients, enc.encode(m.frame()).decode())
            next_t += self.period
            if next_t < now:
                next_t = now + self.period
            await asyncio.sleep(max(0.0, next_t - time.monotonic()))

    async def _layout(self) -> None:
        # The task may start after us: ask until it answers, then tell every page.
        while not self.node.stopping.is_set():
            if await asyncio.to_thread(self.node.query_layout):
                broadcast(self.clients, json.dumps({"type": "layout", "layout": self.node.mirror.layout}))
                return
            await asyncio.sleep(1.0)

    async def serve(self) -> None:
        """Serve until the node is asked to stop (SIGINT/SIGTERM)."""
        self.loop = asyncio.get_running_loop()
        self.node.on_setpoint = self._on_setpoint
        async with serve(
            self.handler,
            self.host,
            self.port,
            process_request=self.process_request,
            max_size=WS_MAX_SIZE,
            compression=None,
        ) as server:
            port = server.sockets[0].getsockname()[1] if self.port == 0 else self.port
            if self.port == 0:
                self.port = port
                self.origins = {f"http://127.0.0.1:{port}", f"http://localhost:{port}", f"http://[::1]:{port}"}
            print(f"papac web: {self.url}", flush=True)
            tasks = [asyncio.create_task(self._frames()), asyncio.create_task(self._layout())]
            while not self.node.stopping.is_set():
                await asyncio.sleep(0.1)
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
