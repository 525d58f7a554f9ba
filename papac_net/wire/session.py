"""Opening Zenoh sessions: peer mode, loopback endpoints, multicast scouting off.

The default topology (docs/keys.md, "Zenoh configuration"): the task node listens on
``tcp/127.0.0.1:7447``; every other node connects there and listens on an ephemeral
loopback port.  Gossip scouting (which rides on those TCP links, never on UDP) tells
each peer the others' loopback locators, and peers then connect to each other directly,
so data between two non-task nodes does not depend on the task node staying up.

The router topology (``papac router``, deploy/zenoh-router.json5 and
deploy/zenoh-client.json5): one router listens on :data:`ROUTER_ENDPOINT`, and every
node, the task node included, is a client of it; all data goes through the router.

Multicast scouting would send UDP to 224.0.0.224 on a real interface, so it is off in
every config this module opens: the built-in defaults, the shipped files, and any file
you pass.  A file that turns it *on* is refused (:class:`ZenohConfigError` naming
``scouting/multicast/enabled``) rather than silently overridden: you asked for
something this project will not do, and you should know it did not happen.
"""

from __future__ import annotations

import argparse
import atexit
import ipaddress
import json
import logging
import re
import threading
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import zenoh

from papac_net.wire.contract import validate_id

log = logging.getLogger("papac_net.wire.session")

TASK_PORT = 7447
#: Where the task node listens and everybody else connects by default.
TASK_ENDPOINT = f"tcp/127.0.0.1:{TASK_PORT}"
#: Every other node's listener: loopback, port chosen by the OS.
EPHEMERAL_ENDPOINT = "tcp/127.0.0.1:0"

#: ``papac router``'s default listener.  Not the task node's port, so a router and a
#: peer-topology task node can run on one host side by side.
ROUTER_PORT = 7448
ROUTER_ENDPOINT = f"tcp/127.0.0.1:{ROUTER_PORT}"

DEPLOY_DIR = Path(__file__).resolve().parents[2] / "deploy"
PEER_CONFIG = DEPLOY_DIR / "zenoh-peer.json5"
LISTEN_CONFIG = DEPLOY_DIR / "zenoh-listen.json5"
ROUTER_CONFIG = DEPLOY_DIR / "zenoh-router.json5"
CLIENT_CONFIG = DEPLOY_DIR / "zenoh-client.json5"

MULTICAST_KEY = "scouting/multicast/enabled"

#: The built-in defaults, key -> JSON value, as zenoh.Config.insert_json5 takes them.
#: deploy/zenoh-peer.json5 says the same thing with comments (a test keeps them equal).
DEFAULTS: dict[str, Any] = {
    "mode": "peer",
    "connect/endpoints": [TASK_ENDPOINT],
    # Nodes start in any order: keep retrying the task node instead of failing open(),
    # and retry quickly so a restarted task node is rejoined within about a second.
    "connect/exit_on_failure": False,
    "connect/retry": {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2},
    "listen/endpoints": [EPHEMERAL_ENDPOINT],
    # A port we cannot bind is a deployment error (e.g. two task nodes): fail loudly.
    "listen/exit_on_failure": True,
    MULTICAST_KEY: False,
    "scouting/multicast/listen": False,
    "scouting/gossip/enabled": True,
    "scouting/gossip/multihop": False,
    "scouting/gossip/autoconnect": ["router", "peer"],
    # Session lease: a peer that hangs (rather than dies, which closes its TCP socket at
    # once) is declared gone, and its liveliness tokens dropped, after this long.
    "transport/link/tx/lease": 2000,
    "transport/link/tx/keep_alive": 4,
}

#: ``papac router``'s built-in defaults; deploy/zenoh-router.json5 says the same thing
#: with comments (a test keeps them equal).
ROUTER_DEFAULTS: dict[str, Any] = {
    **DEFAULTS,
    "mode": "router",
    "connect/endpoints": [],
    "listen/endpoints": [ROUTER_ENDPOINT],
    # The router itself connects to nobody it hears of; peers that connect to it still
    # learn each other's locators through it.
    "scouting/gossip/autoconnect": [],
}

#: What a client's file gets for keys it leaves unset (deploy/zenoh-client.json5 sets
#: them all): a client talks to its router only, so it listens on nothing, and it waits
#: for the router at open() (zenoh's client default fails at once), so nodes and the
#: router start in any order.
CLIENT_DEFAULTS: dict[str, Any] = {
    "connect/endpoints": [ROUTER_ENDPOINT],
    "connect/timeout_ms": -1,
    "connect/exit_on_failure": False,
    "listen/endpoints": [],
}


#: Sessions open_session returned that may still be open; closed at exit (see there).
_OPEN: list[zenoh.Session] = []


def _close_open_sessions() -> None:
    for session in _OPEN:
        try:
            if not session.is_closed():
                session.close()
        except Exception:  # exiting anyway; one bad session must not keep the others open
            pass
    _OPEN.clear()


# zenoh-python runs Python callbacks on a non-daemon thread that lives as long as the
# session, and the interpreter joins non-daemon threads *before* atexit hooks run, so a
# plain atexit hook would never be reached.  threading._register_atexit (what
# concurrent.futures uses) runs before that join.
getattr(threading, "_register_atexit", atexit.register)(_close_open_sessions)


class ZenohConfigError(Exception):
    """A config file or endpoint papac-net cannot use; the message says which and why."""


def _zmsg(e: Exception) -> str:
    # zenoh appends " at <path>/<file>.rs:NN." source locations: noise for users.
    return re.sub(r"\s+at /\S+\.rs:\d+\.?", "", str(e)).strip()


def _get(cfg: zenoh.Config, key: str) -> Any:
    return json.loads(cfg.get_json(key))


def _set(cfg: zenoh.Config, key: str, value: Any, origin: str) -> None:
    try:
        cfg.insert_json5(key, json.dumps(value))
    except zenoh.ZError as e:
        raise ZenohConfigError(f"{origin}: {key} = {json.dumps(value)}: {_zmsg(e)}") from None


def _is_loopback(endpoint: str) -> bool:
    # <proto>/<host>:<port>[?metadata][#config]; hosts may be [v6] literals.
    m = re.match(r"^[a-z0-9-]+/(\[[^\]]*\]|[^:/?#]*):", endpoint)
    if m is None:
        return False
    host = m.group(1).strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


#: The certificate and key files a TLS config names (transport/link/tls/...).
TLS_FILE_KEYS = (
    "root_ca_certificate",
    "listen_certificate",
    "listen_private_key",
    "connect_certificate",
    "connect_private_key",
)


def _resolve_tls_files(cfg: zenoh.Config, path: Path) -> None:
    # Relative paths are the config file's neighbours (papac certs writes them so), not
    # the working directory's: a node's files can then be copied anywhere together.
    # A secure config whose files are missing is refused here, by name, rather than
    # left to fail as a link that silently never comes up.
    for name in TLS_FILE_KEYS:
        key = f"transport/link/tls/{name}"
        value = _get(cfg, key)
        if value is None:
            continue
        f = Path(value) if Path(value).is_absolute() else path.parent / value
        if not f.is_file():
            raise ZenohConfigError(f"zenoh config {path}: {key}: {f}: no such file")
        _set(cfg, key, str(f.resolve()), str(path))


def _endpoints(value: Any, mode: str = "peer") -> list[str]:
    # listen/endpoints may be a list or a {router, peer, client} map.
    if isinstance(value, dict):
        value = value.get(mode) or []
    return [str(e) for e in value or []]


def build_config(
    config_file: str | Path | None = None,
    connect: Iterable[str] | None = None,
    listen: Iterable[str] | None = None,
    defaults: dict[str, Any] | None = None,
) -> zenoh.Config:
    """The zenoh.Config :func:`open_session` would open (see there)."""
    defaults = DEFAULTS if defaults is None else defaults
    if config_file is None:
        cfg = zenoh.Config()
        for key, value in defaults.items():
            _set(cfg, key, value, "built-in defaults")
        origin = "built-in defaults"
    else:
        path = Path(config_file)
        origin = str(path)
        if not path.is_file():
            raise ZenohConfigError(f"zenoh config {path}: no such file")
        try:
            cfg = zenoh.Config.from_file(str(path))
        except zenoh.ZError as e:
            raise ZenohConfigError(f"zenoh config {path}: cannot parse: {_zmsg(e)}") from None
        if _get(cfg, MULTICAST_KEY) is True:
            raise ZenohConfigError(
                f"zenoh config {path}: {MULTICAST_KEY} is true; papac-net never enables multicast "
                f"scouting (it would send UDP off this host). Set it to false, or remove it."
            )
        # Keys left unset would take zenoh's own defaults, which listen on every
        # interface and scout by multicast; give them ours instead.
        for key in ("mode", MULTICAST_KEY, "scouting/multicast/listen"):
            if _get(cfg, key) is None:
                _set(cfg, key, defaults[key], origin)
        unset = zenoh.Config()
        fill = CLIENT_DEFAULTS if _get(cfg, "mode") == "client" else {"listen/endpoints": defaults["listen/endpoints"]}
        for key, value in fill.items():
            if _get(cfg, key) == _get(unset, key):
                _set(cfg, key, value, origin)
        _resolve_tls_files(cfg, path)

    if listen is not None:
        _set(cfg, "listen/endpoints", list(listen), "--listen")
    if connect is not None:
        _set(cfg, "connect/endpoints", list(connect), "--connect")
    # Connecting to the address we listen on is a loop, not a peer: drop it, so the
    # task node can use the default file with just --listen tcp/127.0.0.1:7447.
    mode = str(_get(cfg, "mode"))
    listening = set(_endpoints(_get(cfg, "listen/endpoints"), mode))
    connecting = _endpoints(_get(cfg, "connect/endpoints"), mode)
    if any(e in listening for e in connecting):
        _set(cfg, "connect/endpoints", [e for e in connecting if e not in listening], origin)

    endpoints = _endpoints(_get(cfg, "listen/endpoints"), mode) + _endpoints(_get(cfg, "connect/endpoints"), mode)
    if any(ep.startswith("tls/") for ep in endpoints) and _get(cfg, "transport/link/tls/root_ca_certificate") is None:
        raise ZenohConfigError(
            f"{origin}: a tls/ endpoint needs transport/link/tls/root_ca_certificate (the lab CA, papac certs)"
        )
    for ep in endpoints:
        if not _is_loopback(ep):
            log.warning("zenoh endpoint %s is not loopback: traffic may leave this host", ep)
    _set(cfg, MULTICAST_KEY, False, "papac-net")  # belt and braces; see module docstring
    return cfg


def open_session(
    config_file: str | None = None,
    connect: list[str] | None = None,
    listen: list[str] | None = None,
    defaults: dict[str, Any] | None = None,
) -> zenoh.Session:
    """Open a Zenoh session with multicast scouting off.

    ``config_file``: a zenoh JSON5 file (e.g. deploy/zenoh-peer.json5); None for the
    built-in defaults (:data:`DEFAULTS`: peer, connect to :data:`TASK_ENDPOINT`, listen
    on :data:`EPHEMERAL_ENDPOINT`).  A file that leaves ``mode``, multicast scouting or
    the listen endpoints unset gets papac-net's values, not zenoh's.
    ``connect``/``listen``: if given, replace the file's endpoint lists.  An endpoint
    that is both listened on and connected to is dropped from connect.
    ``defaults``: the built-in values to use instead of :data:`DEFAULTS` (``papac
    router`` passes :data:`ROUTER_DEFAULTS`).  A file in client mode that leaves its
    endpoints unset connects to :data:`ROUTER_ENDPOINT` and listens on nothing.
    A client's ``open()`` waits for its router when the file says so
    (``connect/timeout_ms: -1``, as deploy/zenoh-client.json5 does).

    Raises :class:`ZenohConfigError` for a missing or unparseable file, a file that
    enables multicast scouting, a malformed endpoint or a port that cannot be bound.

    The session stays open until ``close()`` (or ``with``); one still open when the
    interpreter exits is closed then, because a zenoh session with Python callbacks
    declared otherwise hangs the interpreter's shutdown.
    """
    cfg = build_config(config_file, connect, listen, defaults)
    if _get(cfg, MULTICAST_KEY) is not False:  # the one call to zenoh.open in the project
        raise AssertionError("refusing to open a zenoh session with multicast scouting on")
    try:
        session = zenoh.open(cfg)
    except zenoh.ZError as e:
        raise ZenohConfigError(f"cannot open zenoh session: {_zmsg(e)}") from None
    _OPEN[:] = [s for s in _OPEN if not s.is_closed()]
    _OPEN.append(session)
    mode = str(_get(cfg, "mode"))
    log.info(
        "zenoh session %s (%s): listen %s, connect %s",
        session.zid(),
        mode,
        _endpoints(_get(cfg, "listen/endpoints"), mode),
        _endpoints(_get(cfg, "connect/endpoints"), mode),
    )
    return session


def _table(value: str) -> str:
    try:
        return validate_id(value, "table")
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_zenoh_args(parser: argparse.ArgumentParser) -> None:
    """Add ``--zenoh-config``, ``--connect``, ``--listen`` (both repeatable) and ``--table``."""
    g = parser.add_argument_group("zenoh")
    g.add_argument(
        "--zenoh-config",
        metavar="FILE",
        default=None,
        help="zenoh JSON5 config (default: built in, same as deploy/zenoh-peer.json5); "
        "multicast scouting is always off",
    )
    g.add_argument(
        "--connect",
        metavar="ENDPOINT",
        action="append",
        default=None,
        help=f"endpoint to connect to, repeatable; replaces the config's (default {TASK_ENDPOINT})",
    )
    g.add_argument(
        "--listen",
        metavar="ENDPOINT",
        action="append",
        default=None,
        help=f"endpoint to listen on, repeatable; replaces the config's (default {EPHEMERAL_ENDPOINT}; "
        f"the task node uses {TASK_ENDPOINT})",
    )
    g.add_argument(
        "--table",
        metavar="NAME",
        type=_table,
        default="default",
        help="table name: keys are papac/<table>/... (default: default)",
    )


def session_from_args(args: argparse.Namespace) -> zenoh.Session:
    """:func:`open_session` from :func:`add_zenoh_args` options; exits with a one-line
    message (no traceback) on a config error."""
    try:
        return open_session(args.zenoh_config, args.connect, args.listen)
    except ZenohConfigError as e:
        raise SystemExit(f"error: {e}") from None
