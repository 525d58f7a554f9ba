"""Zenoh configs for a secure table: one client config per node, one router config.

Every node is a Zenoh *client* of one router: all traffic passes the router, which
requires mutual TLS and applies the access control (:mod:`.acl`).  Peers would connect
to each other directly and bypass it, so nothing here runs in peer mode, and gossip
scouting is off.  Multicast scouting is off in every file.

Certificate paths are written relative to the config file; :mod:`papac_net.wire.session`
resolves them against the file's folder, so a node's four files (its config, its
certificate and key, ``ca.pem``) can be copied anywhere together.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from papac_net.secure.certs import CA_CERT, NodeId
from papac_net.wire import session as ws

#: Same retry and lease as papac_net.wire.session.DEFAULTS, for the same reasons.
_RETRY = {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}
_TX = {"lease": 2000, "keep_alive": 4}
#: The router's TLS port unless told otherwise: ``papac router``'s.
ROUTER_PORT = ws.ROUTER_PORT
_SCOUTING = {"multicast": {"enabled": False, "listen": False}, "gossip": {"enabled": False}}


def tls_endpoint(host: str, port: int) -> str:
    """``tls/<host>:<port>``, IPv6 literals bracketed."""
    return f"tls/[{host}]:{port}" if ":" in host else f"tls/{host}:{port}"


def client_config(node: NodeId, connect: list[str]) -> dict[str, Any]:
    """A node's client config: connect (mutual TLS) to the router at ``connect``."""
    return {
        "mode": "client",
        "connect": {
            "endpoints": connect,
            # zenoh's client fails open() at once without its router; wait for it instead,
            # so the router and the nodes start in any order.
            "timeout_ms": -1,
            "exit_on_failure": False,
            "retry": _RETRY,
        },
        "listen": {"endpoints": []},
        "scouting": _SCOUTING,
        "transport": {
            "link": {
                "tls": {
                    "root_ca_certificate": CA_CERT,
                    "connect_certificate": f"{node.cn}.pem",
                    "connect_private_key": f"{node.cn}.key",
                    "enable_mtls": True,
                    # The router's certificate must name the host we dial.
                    "verify_name_on_connect": True,
                    "close_link_on_expiration": True,
                },
                "tx": _TX,
            }
        },
    }


def router_config(router: NodeId, listen: list[str], access_control: dict[str, Any]) -> dict[str, Any]:
    """The router's config: TLS listeners only, client certificates required, the table's
    access control."""
    return {
        "mode": "router",
        "listen": {"endpoints": listen, "exit_on_failure": True},
        "connect": {"endpoints": []},
        "scouting": _SCOUTING,
        "transport": {
            "link": {
                "tls": {
                    "root_ca_certificate": CA_CERT,
                    "listen_certificate": f"{router.cn}.pem",
                    "listen_private_key": f"{router.cn}.key",
                    "enable_mtls": True,
                    "close_link_on_expiration": True,
                },
                "tx": _TX,
            }
        },
        "access_control": access_control,
    }


def dumps(config: dict[str, Any], comment: str) -> str:
    """JSON5 text (plain JSON with a ``//`` header, which JSON5 allows)."""
    head = "".join(f"// {line}\n" if line else "//\n" for line in comment.splitlines())
    return head + json.dumps(config, indent=2) + "\n"


def write(path: Path, config: dict[str, Any], comment: str) -> bool:
    """Write ``config`` to ``path``; whether that changed the file."""
    text = dumps(config, comment)
    if path.is_file() and path.read_text() == text:
        return False
    path.write_text(text)
    return True
