"""OSC over UDP: what VR engines and motion-capture tools stream (python-osc server).

Messages: address ``/papac/<actor>/hand`` with three floats x, y, z (m, table frame), or
six with the velocity vx, vy, vz (m/s) after them.  The server listens on loopback by
default.  A malformed message (wrong address, argument count or type, non-finite value)
is dropped and counted in :attr:`OscSource.rejected`; it never stops the server.
"""

from __future__ import annotations

import argparse
import math
import re
import threading
from collections import Counter, deque

from pythonosc.dispatcher import Dispatcher
from pythonosc.osc_server import ThreadingOSCUDPServer

from bridges.tracker.sources.base import Sample, World
from papac_net.argtypes import port

_ADDRESS = re.compile(r"^/papac/([A-Za-z0-9_-]{1,64})/hand$")
_MAX_ABS = 10.0  # m or m/s; anything larger is not a hand on a table


class OscSource:
    """Receives OSC hand messages on a UDP port; ``poll`` drains what arrived."""

    name = "osc"

    def __init__(self, host: str = "127.0.0.1", port: int = 9000, actors: set[str] | None = None) -> None:
        self.actors = actors
        self.rejected: Counter[str] = Counter()
        self._queue: deque[Sample] = deque(maxlen=4096)
        disp = Dispatcher()
        disp.set_default_handler(self._on_message)
        self._server = ThreadingOSCUDPServer((host, port), disp)
        self.address = self._server.server_address  # the bound (host, port); port 0 picks one
        self.input_key = f"osc/{self.address[0]}:{self.address[1]}"
        self._thread = threading.Thread(target=self._server.serve_forever, name="osc", daemon=True)
        self._thread.start()

    def _on_message(self, address: str, *args: object) -> None:
        m = _ADDRESS.match(address)
        if m is None:
            self.rejected["address"] += 1
            return
        actor = m.group(1)
        if self.actors is not None and actor not in self.actors:
            self.rejected["actor"] += 1
            return
        if len(args) not in (3, 6):
            self.rejected["arity"] += 1
            return
        vals: list[float] = []
        for a in args:
            if isinstance(a, bool) or not isinstance(a, (int, float)):
                self.rejected["type"] += 1
                return
            if not math.isfinite(a) or abs(a) > _MAX_ABS:
                self.rejected["value"] += 1
                return
            vals.append(float(a))
        vel = (vals[3], vals[4], vals[5]) if len(vals) == 6 else None
        self._queue.append(Sample(actor, (vals[0], vals[1], vals[2]), vel))

    def poll(self, now: float, world: World) -> list[Sample]:
        out = []
        q = self._queue
        while q:
            out.append(q.popleft())
        return out

    def close(self) -> None:
        if self._thread.is_alive():
            self._server.shutdown()
        self._server.server_close()


def add_args(g: argparse._ArgumentGroup) -> None:
    """``--source osc`` options."""
    g.add_argument("--osc-host", default="127.0.0.1", help="osc: address to listen on (default loopback)")
    g.add_argument("--osc-port", type=port, default=9000, help="osc: UDP port")


def make(args: argparse.Namespace) -> OscSource:
    """The ``papac.tracker_sources`` plug-in ``osc``: a VR engine or mocap tool over OSC."""
    try:
        return OscSource(args.osc_host, args.osc_port, actors={args.actor})
    except OSError as e:  # the port is taken, or the address is not this host's
        raise OSError(f"--osc-host/--osc-port {args.osc_host}:{args.osc_port}: {e.strerror or e}") from None
