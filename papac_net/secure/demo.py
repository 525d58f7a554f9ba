"""``papac demo --secure``: the demo's nodes as clients of a secure router.

Certificates for exactly the nodes the demo runs, and the experimenter's ``demo:ctl``
(for ``papac ctl``), are made in a temporary folder (0700, removed when the demo ends;
the CA's key is removed as soon as they are issued: the router never needs it), a
``papac router`` child with mutual TLS and the table's access control is put first, and
every node's command line gets its own client config in place of the plain loopback
endpoints.
"""

from __future__ import annotations

import secrets
import shutil
import tempfile
from pathlib import Path

from papac_net.secure import cli as certs_cli
from papac_net.secure.certs import CA_KEY_DIR, NodeId
from papac_net.supervisor import Child, papac_argv

#: The experimenter's certificate, issued beside the demo's nodes for ``papac ctl``.
CTL = NodeId("demo", "ctl")


def certs_dir() -> Path:
    """A fresh name for a run's certificate folder in the temporary folder, not made yet:
    :func:`secure_children` makes it (0700, failing if it exists), so whoever removes it
    at the end knows its name before anything is in it."""
    return Path(tempfile.gettempdir()) / f"papac-certs-{secrets.token_hex(8)}"


def ctl_config(certs: Path) -> Path:
    """The experimenter's client config in ``certs`` (``papac ctl --zenoh-config``)."""
    return certs / f"{CTL.cn}.json5"


#: The options a node's plain command line uses for its endpoints (each takes a value).
ENDPOINT_OPTIONS = ("--connect", "--listen")


def secure_argv(argv: list[str], config: Path) -> list[str]:
    """``argv`` with its ``--connect``/``--listen`` pairs replaced by ``--zenoh-config``."""
    out: list[str] = []
    skip = False
    for arg in argv:
        if skip:
            skip = False
        elif arg in ENDPOINT_OPTIONS:
            skip = True
        else:
            out.append(arg)
    return [*out, "--zenoh-config", str(config)]


def secure_children(
    children: list[Child], nodes: dict[str, NodeId], table: str, port: int, certs: Path, run_dir: Path
) -> list[Child]:
    """The router child first, then ``children`` each with its certificate's config.

    ``nodes``: each child's name -> the node it is (role and wire id), which names its
    certificate and what the router lets it publish.  ``certs`` (:func:`certs_dir`) is
    made here and must not exist; its CA key is gone when this returns."""
    missing = [ch.name for ch in children if ch.name not in nodes]
    if missing:
        raise ValueError(f"no node identity for child(ren) {', '.join(missing)}")
    mine = [nodes[ch.name] for ch in children]
    certs.mkdir(mode=0o700)
    try:
        certs_cli.issue_all(certs, [*mine, CTL], table, port, [])
    finally:
        shutil.rmtree(certs / CA_KEY_DIR, ignore_errors=True)
    router = Child(
        "router",
        papac_argv("router", "--zenoh-config", str(certs / f"{certs_cli.ROUTER.cn}.json5")),
        run_dir / "router.log",
    )
    out = [router]
    for ch in children:
        cfg = certs / f"{nodes[ch.name].cn}.json5"
        out.append(Child(ch.name, secure_argv(ch.argv, cfg), ch.log_path))
    return out
