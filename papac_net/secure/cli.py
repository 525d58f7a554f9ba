"""papac certs: a lab CA, one certificate and Zenoh config per node, and a router config.

Writes into ``--out``: ``ca.pem`` (the CA's certificate, every node needs it),
``ca-private/ca.key`` (the CA's key: keep it off the nodes, offline if you can),
``<role>-<id>.pem``, ``.key`` and ``.json5`` per node, ``router-<id>.*`` likewise with
the router's config (mutual TLS required, access control generated from the wire
contract for ``--table``), and ``nodes.json`` (what was issued and each node's certificate
generation, so a later run that adds or renews one node keeps the router's access control
for all of them, giving rights to each node's newest certificate only).  Run it again on
the same folder to issue more or renewed certificates from the same CA (docs/deploy.md).
"""

from __future__ import annotations

import argparse
import ipaddress
import json
import os
import sys
from pathlib import Path

from papac_net.argtypes import int_in
from papac_net.secure import acl, configs
from papac_net.secure.certs import (
    CA_CERT,
    CA_KEY,
    CA_KEY_DIR,
    CERT_ROLES,
    NODE_DAYS,
    CertError,
    NodeId,
    cert_pem,
    issue,
    key_pem,
    load_ca,
    make_ca,
    private_dir,
    write_private,
    write_public,
)
from papac_net.wire.contract import validate_id

MANIFEST = "nodes.json"

#: What ``papac demo`` runs (task, PAPAc, the simulated human), a recorder and the
#: experimenter's ``papac ctl``.  Add ``--node bridge:papac`` for a motion bridge.
DEFAULT_NODES = ("task:table", "agent:papac", "tracker:human", "viewer:recorder", "demo:ctl")
ROUTER = NodeId("router", "main")


def _node(text: str) -> NodeId:
    try:
        return NodeId.parse(text)
    except CertError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _table(text: str) -> str:
    try:
        return validate_id(text, "table")
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _host(text: str) -> str:
    if not text or any(ch in text for ch in "/ ?#[]") or text.count(":") == 1:
        raise argparse.ArgumentTypeError(f"must be a host name or an IP address, got {text!r}")
    try:
        ip = ipaddress.ip_address(text)
    except ValueError:
        return text
    # The router listens on every --router-host: never on every interface, and a
    # certificate for a multicast group names no host a node could dial.
    if ip.is_unspecified or ip.is_multicast:
        what = "unspecified (every interface)" if ip.is_unspecified else "multicast"
        raise argparse.ArgumentTypeError(f"{text!r} is a {what} address: give the address of the router's host")
    return text


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"must be a TCP port 1..65535, got {text!r}")
    return port


def out_dir(text: str) -> Path:
    """A folder for ``papac certs``: missing (made 0700), or one it made before, or empty."""
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a folder")
    if p.is_dir() and any(p.iterdir()) and not (p / CA_CERT).is_file():
        raise argparse.ArgumentTypeError(f"{text!r} is not empty and holds no {CA_CERT}: not a papac certs folder")
    try:
        private_dir(p)
        probe = p / ".papac-certs-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise argparse.ArgumentTypeError(f"cannot write in {text!r}: {e.strerror or e}") from None
    return p


def add_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=out_dir, required=True, metavar="DIR", help="folder to write into (made 0700)")
    p.add_argument(
        "--node",
        type=_node,
        action="append",
        default=None,
        metavar="ROLE:ID",
        help=f"a node to issue for, repeatable; ROLE one of {', '.join(CERT_ROLES)} "
        f"(default: {' '.join(DEFAULT_NODES)}, and the router main on a first run)",
    )
    p.add_argument(
        "--table", type=_table, default=None, help="table the access control is for (default: the folder's, or default)"
    )
    p.add_argument(
        "--router-host",
        type=_host,
        action="append",
        default=None,
        metavar="HOST",
        help="a name or address of the router's host besides 127.0.0.1 and localhost, repeatable; "
        "the first is what the nodes connect to (default: 127.0.0.1)",
    )
    p.add_argument(
        "--port",
        type=_port,
        default=None,
        help=f"the router's TLS port (default: the folder's, or {configs.ROUTER_PORT})",
    )
    p.add_argument(
        "--days",
        type=int_in(1, 3650),
        default=NODE_DAYS,
        metavar="N",
        help=f"node certificates' validity (default {NODE_DAYS})",
    )
    p.add_argument(
        "--new-ca",
        action="store_true",
        help="make a new CA even if the folder has one (CA rotation, docs/deploy.md); the old ca.pem is kept "
        "as ca-old.pem and both are trusted until you next run without --keep-old-ca",
    )
    p.add_argument(
        "--keep-old-ca",
        action="store_true",
        help="keep trusting ca-old.pem (the CA before the last --new-ca) while nodes switch over",
    )


def _read_manifest(out: Path) -> dict:
    path = out / MANIFEST
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
        data["nodes"] = [NodeId.parse(n) for n in data.get("nodes", [])]
        # Folders made before generations were counted: every certificate is generation 0.
        data["generations"] = {NodeId.parse(n): int(g) for n, g in data.get("generations", {}).items()}
        return data
    except (ValueError, TypeError, AttributeError, CertError) as e:
        raise CertError(f"{path}: not a papac certs manifest: {e}") from None


def generations(out: Path) -> dict[NodeId, int]:
    """Each node's current certificate generation in the folder ``out`` (its manifest)."""
    return dict(_read_manifest(out).get("generations", {}))


def issue_all(
    out: Path,
    nodes: list[NodeId],
    table: str,
    port: int,
    router_hosts: list[str],
    days: int = NODE_DAYS,
    new_ca: bool = False,
    keep_old_ca: bool = False,
) -> list[Path]:
    """Issue ``nodes`` (a router among them or not) into ``out``, each one generation
    past its last certificate; rewrite the router's config for every node issued so far
    (only their current certificates have rights) and every node's config (they hold no
    secrets, and name the router's port and host).  Returns the files written or changed."""
    private_dir(out)
    manifest = _read_manifest(out)
    known_router = next((n for n in manifest.get("nodes", []) if n.role == "router"), None)
    routers = list(dict.fromkeys(n for n in nodes if n.role == "router"))
    if len(routers) > 1:
        raise CertError(f"--node: one router per folder, got {', '.join(n.cn for n in routers)}")
    if routers and known_router is not None and routers[0] != known_router:
        raise CertError(
            f"--node: {out}'s router is {known_router.role}:{known_router.id}, not "
            f"{routers[0].role}:{routers[0].id} (one router per folder)"
        )
    written: list[Path] = []
    old_ca = out / "ca-old.pem"
    if new_ca or not (out / CA_CERT).is_file():
        if new_ca and (out / CA_CERT).is_file():
            os.replace(out / CA_CERT, old_ca)
        ca_key, ca_cert = make_ca()
        private_dir(out / CA_KEY_DIR)
        write_private(out / CA_KEY, key_pem(ca_key))
        written.append(out / CA_KEY)
    else:
        ca_key, ca_cert = load_ca(out)
    # ca.pem is what every node trusts: this CA, and during a CA rotation the old one too.
    bundle = cert_pem(ca_cert)
    if old_ca.is_file() and (new_ca or keep_old_ca):
        bundle += old_ca.read_bytes()
    write_public(out / CA_CERT, bundle)
    written.append(out / CA_CERT)

    router = routers[0] if routers else known_router or ROUTER
    if router not in nodes and (
        new_ca or not (out / f"{router.cn}.pem").is_file() or router_hosts != manifest.get("router_hosts", [])
    ):
        nodes = [*nodes, router]  # the router's certificate must come from the CA and name its hosts
    everyone = list(dict.fromkeys([*manifest.get("nodes", []), *nodes]))
    generations: dict[NodeId, int] = dict(manifest.get("generations", {}))
    hosts = router_hosts or ["127.0.0.1"]
    connect = [configs.tls_endpoint(hosts[0], port)]
    for node in nodes:
        server = node.role == "router"
        generations[node] = generations.get(node, 0) + 1
        key, cert = issue(
            ca_key,
            ca_cert,
            node.cert_cn(generations[node]),
            hosts=["127.0.0.1", "localhost", *router_hosts] if server else None,
            server=server,
            days=days,
        )
        write_private(out / f"{node.cn}.key", key_pem(key))
        write_public(out / f"{node.cn}.pem", cert_pem(cert))
        written += [out / f"{node.cn}.key", out / f"{node.cn}.pem"]
    for node in everyone:
        if node.role == "router":
            continue
        cfg = out / f"{node.cn}.json5"
        changed = configs.write(
            cfg,
            configs.client_config(node, connect),
            f"papac-net: {node.role} {node.id} on table {table}, a client of the router at {connect[0]}.\n"
            f"Generated by papac certs; certificate paths are relative to this file.\n"
            f"Run: papac <command> --zenoh-config {cfg.name} ...",
        )
        if changed or node in nodes:
            written.append(cfg)
    listen = list(dict.fromkeys(configs.tls_endpoint(h, port) for h in ["127.0.0.1", *router_hosts]))
    router_cfg = out / f"{router.cn}.json5"
    configs.write(
        router_cfg,
        configs.router_config(router, listen, acl.access_control(table, everyone, generations)),
        f"papac-net: the router of table {table}: mutual TLS required, default deny,\n"
        f"each node may publish only its own keys (generated from the wire contract by papac certs).\n"
        f"The router reads this at start-up only: restart it after papac certs rewrites it.",
    )
    written.append(router_cfg)
    write_public(
        out / MANIFEST,
        (
            json.dumps(
                {
                    "table": table,
                    "port": port,
                    "router_hosts": router_hosts,
                    "nodes": [f"{n.role}:{n.id}" for n in everyone],
                    "generations": {f"{n.role}:{n.id}": generations[n] for n in everyone if n in generations},
                },
                indent=2,
            )
            + "\n"
        ).encode(),
    )
    return written


def run(args: argparse.Namespace) -> int:
    try:
        manifest = _read_manifest(args.out)
        first = not manifest
        nodes = args.node if args.node is not None else [NodeId.parse(n) for n in DEFAULT_NODES]
        if args.node is None and not first:
            print(
                f"papac certs: --node: {args.out} already has certificates; name the node(s) to issue or renew",
                file=sys.stderr,
            )
            return 2
        nodes = list(dict.fromkeys(nodes))
        table = args.table or manifest.get("table", "default")
        port = args.port or manifest.get("port", configs.ROUTER_PORT)
        hosts = args.router_host if args.router_host is not None else manifest.get("router_hosts", [])
        written = issue_all(args.out, nodes, table, port, hosts, args.days, args.new_ca, args.keep_old_ca)
    except CertError as e:
        print(f"papac certs: {e}", file=sys.stderr)
        return 2
    print(f"papac certs: {len(written)} files in {args.out} (table {table}, router on port {port})")
    for p in written:
        print(f"  {p.relative_to(args.out)}")
    print(f"  keep {CA_KEY} off the nodes: it is needed only to issue certificates")
    return 0


#: Where the generated examples are shipped (tests/test_secure_acl.py keeps them current).
EXAMPLES_DIR = Path(__file__).resolve().parents[2] / "deploy" / "secure"


def examples() -> dict[str, str]:
    """The shipped example files, by name: what ``papac certs --out DIR`` writes for the
    default nodes on table ``default``, the router's config and one node's."""
    nodes = [NodeId.parse(n) for n in DEFAULT_NODES]
    connect = [configs.tls_endpoint("127.0.0.1", configs.ROUTER_PORT)]
    agent = NodeId("agent", "papac")
    return {
        f"{ROUTER.cn}.json5": configs.dumps(
            configs.router_config(
                ROUTER, connect, acl.access_control("default", [*nodes, ROUTER], dict.fromkeys(nodes, 1))
            ),
            "papac-net: an example router config (table default, the nodes papac certs issues by default).\n"
            "Generated: papac certs --out DIR writes one like it for your own nodes and table.",
        ),
        f"{agent.cn}.json5": configs.dumps(
            configs.client_config(agent, connect),
            f"papac-net: an example node config (agent papac), a client of the router at {connect[0]}.\n"
            "Generated: papac certs --out DIR writes one for each node, next to its certificate and key.",
        ),
    }


def write_examples(folder: Path = EXAMPLES_DIR) -> None:
    """Rewrite the shipped examples (after a change to the contract's publishers)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in examples().items():
        (folder / name).write_text(text)
