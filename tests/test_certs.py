"""papac certs: the CA, node certificates, their files' permissions and the refusals."""

from __future__ import annotations

import argparse
import datetime as dt
import ipaddress
import json
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509 import verification as xv
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from papac_net.secure import cli as certs_cli
from papac_net.secure.certs import NodeId

NODES = [NodeId("task", "table"), NodeId("agent", "papac"), NodeId("tracker", "B"), NodeId("viewer", "web")]


def _issue(out: Path, nodes=NODES, hosts=(), **kw) -> list[Path]:
    return certs_cli.issue_all(out, list(nodes), "t1", 17447, list(hosts), **kw)


def _cert(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def _json5(path: Path) -> dict:
    """A generated config: JSON after its ``//`` header."""
    return json.loads("".join(ln for ln in path.read_text().splitlines(keepends=True) if not ln.startswith("//")))


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def _error_lines(stderr: str) -> list[str]:
    """stderr without argparse's usage block: the refusal itself."""
    return [ln for ln in stderr.splitlines() if ln.strip() and not ln.startswith(("usage:", " "))]


def _papac(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "papac_net.cli", "certs", *args], capture_output=True, text=True, timeout=60
    )


def test_private_keys_are_0600_in_0700_folders(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    _issue(out)
    assert _mode(out) == 0o700
    assert _mode(out / "ca-private") == 0o700
    keys = sorted(out.rglob("*.key"))
    assert {k.name for k in keys} == {"ca.key", "router-main.key"} | {f"{n.cn}.key" for n in NODES}
    for k in keys:
        assert _mode(k) == 0o600, k
    # The CA key is apart from what nodes get; no leftovers of the atomic writes.
    assert (out / "ca-private" / "ca.key").is_file() and not (out / "ca.key").exists()
    assert not list(out.rglob("*.tmp"))


def test_common_names_chain_and_expiry(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    _issue(out, days=30)
    ca = _cert(out / "ca.pem")
    store = xv.Store([ca])
    now = dt.datetime.now(dt.UTC)
    for node in NODES:
        cert = _cert(out / f"{node.cn}.pem")
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == f"{node.cn}.1"
        assert cert.issuer == ca.subject
        cert.verify_directly_issued_by(ca)
        # The full chain, as a TLS server checks a client's certificate.
        verified = xv.PolicyBuilder().store(store).build_client_verifier().verify(cert, [])
        assert verified.chain[-1] == ca
        # A client certificate only: a node's certificate cannot pass for the router's.
        assert list(cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value) == [
            ExtendedKeyUsageOID.CLIENT_AUTH
        ]
        assert abs(cert.not_valid_after_utc - (now + dt.timedelta(days=30))) < dt.timedelta(minutes=1)
        assert cert.not_valid_before_utc <= now
        assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    assert ca.not_valid_after_utc > now + dt.timedelta(days=3000)
    # Another CA's certificate does not verify against this one.
    other = tmp_path / "other"
    _issue(other, nodes=NODES[:1])
    with pytest.raises(xv.VerificationError):
        xv.PolicyBuilder().store(store).build_client_verifier().verify(_cert(other / "task-table.pem"), [])


def test_router_certificate_names_its_hosts(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    _issue(out, hosts=["10.1.2.3", "arm-host.lab"])
    cert = _cert(out / "router-main.pem")
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert set(san.get_values_for_type(x509.IPAddress)) == {
        ipaddress.ip_address("127.0.0.1"),
        ipaddress.ip_address("10.1.2.3"),
    }
    assert {"localhost", "arm-host.lab", "router-main.1"} <= set(san.get_values_for_type(x509.DNSName))
    # A server certificate only: the router's key cannot pass for a node's.
    assert list(cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value) == [
        ExtendedKeyUsageOID.SERVER_AUTH
    ]
    store = xv.Store([_cert(out / "ca.pem")])
    for name in (xv.IPAddress(ipaddress.ip_address("127.0.0.1")), xv.DNSName("localhost"), xv.DNSName("arm-host.lab")):
        xv.PolicyBuilder().store(store).build_server_verifier(name).verify(cert, [])
    with pytest.raises(xv.VerificationError):
        xv.PolicyBuilder().store(store).build_server_verifier(xv.DNSName("elsewhere.lab")).verify(cert, [])
    # Nodes dial the first --router-host; the router listens there and on loopback.
    agent = _json5(out / "agent-papac.json5")
    assert agent["connect"]["endpoints"] == ["tls/10.1.2.3:17447"]
    router = _json5(out / "router-main.json5")
    assert router["listen"]["endpoints"] == ["tls/127.0.0.1:17447", "tls/10.1.2.3:17447", "tls/arm-host.lab:17447"]


def test_renewing_one_node_keeps_the_ca_and_everyone_in_the_router_config(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    _issue(out)
    ca_before = (out / "ca.pem").read_bytes()
    router_before = (out / "router-main.pem").read_bytes()
    old = _cert(out / "tracker-B.pem")
    _issue(out, nodes=[NodeId("tracker", "B"), NodeId("bridge", "papac")])
    assert (out / "ca.pem").read_bytes() == ca_before
    assert (out / "router-main.pem").read_bytes() == router_before  # the router's files stay valid
    new = _cert(out / "tracker-B.pem")
    assert new.serial_number != old.serial_number
    new.verify_directly_issued_by(_cert(out / "ca.pem"))
    router = _json5(out / "router-main.json5")
    names = {s["id"] for s in router["access_control"]["subjects"]}
    assert names == {n.cn for n in NODES} | {"bridge-papac"}
    manifest = json.loads((out / "nodes.json").read_text())
    assert set(manifest["nodes"]) == {
        "task:table",
        "agent:papac",
        "tracker:B",
        "viewer:web",
        "router:main",
        "bridge:papac",
    }


def test_new_ca_is_trusted_beside_the_old_one_until_the_switch_is_done(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    _issue(out)
    old_ca = _cert(out / "ca.pem")
    _issue(out, new_ca=True)
    bundle = x509.load_pem_x509_certificates((out / "ca.pem").read_bytes())
    assert len(bundle) == 2 and bundle[1] == old_ca and bundle[0] != old_ca
    _cert(out / "agent-papac.pem").verify_directly_issued_by(bundle[0])
    _cert(out / "router-main.pem").verify_directly_issued_by(bundle[0])
    _issue(out, nodes=NODES[:1], keep_old_ca=True)
    assert len(x509.load_pem_x509_certificates((out / "ca.pem").read_bytes())) == 2
    _issue(out, nodes=NODES[:1])  # the switch is done: the old CA is no longer trusted
    assert x509.load_pem_x509_certificates((out / "ca.pem").read_bytes()) == [bundle[0]]


def test_command_line_writes_the_default_set(tmp_path: Path) -> None:
    out = tmp_path / "c"
    r = _papac("--out", str(out), "--table", "lab1")
    assert r.returncode == 0, r.stderr
    for cn in ("task-table", "agent-papac", "tracker-human", "viewer-recorder", "demo-ctl"):
        assert (out / f"{cn}.json5").is_file() and (out / f"{cn}.key").is_file()
    assert (out / "router-main.json5").is_file()
    # A second run without --node would silently re-key every node: refused.
    r = _papac("--out", str(out))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "--node" in r.stderr


@pytest.mark.parametrize(
    "setup, args, words",
    [
        ("file", [], ["--out", "not a folder"]),
        ("foreign", [], ["--out", "not empty"]),
        ("none", ["--node", "pilot:x"], ["--node", "role must be one of"]),
        ("none", ["--node", "tracker"], ["--node", "ROLE:ID"]),
        ("none", ["--node", "tracker:a/b"], ["--node", "[A-Za-z0-9_-]"]),
        ("none", ["--table", "a*b"], ["--table"]),
        ("none", ["--router-host", "tcp/1.2.3.4"], ["--router-host"]),
        ("none", ["--router-host", "0.0.0.0"], ["--router-host", "unspecified"]),
        ("none", ["--router-host", "::"], ["--router-host", "unspecified"]),
        ("none", ["--router-host", "224.0.0.224"], ["--router-host", "multicast"]),
        ("none", ["--port", "0"], ["--port", "1..65535"]),
        ("none", ["--node", "router:a", "--node", "router:b"], ["--node", "one router"]),
    ],
)
def test_bad_input_is_refused_in_one_line(tmp_path: Path, setup: str, args: list[str], words: list[str]) -> None:
    out = tmp_path / "out"
    if setup == "file":
        out.write_text("x")
    elif setup == "foreign":
        out.mkdir()
        (out / "notes.txt").write_text("mine")
    r = _papac("--out", str(out), *args)
    assert r.returncode == 2, r
    assert len(_error_lines(r.stderr)) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in _error_lines(r.stderr)[0], r.stderr
    if setup == "foreign":
        assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_missing_ca_key_is_named(tmp_path: Path) -> None:
    out = tmp_path / "c"
    _issue(out)
    (out / "ca-private" / "ca.key").rename(tmp_path / "offline.key")  # kept offline
    r = _papac("--out", str(out), "--node", "tracker:C")
    assert r.returncode == 2 and r.stderr.count("\n") == 1
    assert "ca.key: no such file" in r.stderr and "--new-ca" in r.stderr


def test_renewal_is_a_new_generation_and_only_it_has_rights(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    _issue(out)
    _issue(out, nodes=[NodeId("tracker", "B")])
    _issue(out, nodes=[NodeId("tracker", "B")])
    cn = _cert(out / "tracker-B.pem").subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value
    assert cn == "tracker-B.3"
    gens = json.loads((out / "nodes.json").read_text())["generations"]
    assert gens["tracker:B"] == 3 and gens["agent:papac"] == 1
    router = _json5(out / "router-main.json5")
    names = {s["id"]: s["cert_common_names"] for s in router["access_control"]["subjects"]}
    assert names["tracker-B"] == ["tracker-B.3"] and names["agent-papac"] == ["agent-papac.1"]


def test_a_folder_made_before_generations_keeps_its_certificates_rights(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    _issue(out)
    manifest = json.loads((out / "nodes.json").read_text())
    del manifest["generations"]  # as papac certs wrote it before counting generations
    (out / "nodes.json").write_text(json.dumps(manifest))
    _issue(out, nodes=[NodeId("tracker", "B")])
    router = _json5(out / "router-main.json5")
    names = {s["id"]: s["cert_common_names"] for s in router["access_control"]["subjects"]}
    assert names["tracker-B"] == ["tracker-B.1"] and names["agent-papac"] == ["agent-papac"]


def test_a_second_router_name_is_refused_and_changes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "c"
    assert _papac("--out", str(out)).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    r = _papac("--out", str(out), "--node", "router:second")
    assert r.returncode == 2 and len(_error_lines(r.stderr)) == 1, r.stderr
    assert "--node" in r.stderr and "router:main" in r.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_a_new_port_or_router_host_rewrites_every_nodes_config(tmp_path: Path) -> None:
    out = tmp_path / "certs"
    _issue(out)
    keys = {n.cn: (out / f"{n.cn}.key").read_bytes() for n in NODES}
    certs_cli.issue_all(out, [NodeId("viewer", "web")], "t1", 17999, ["10.9.8.7"])
    for node in NODES:
        cfg = _json5(out / f"{node.cn}.json5")
        assert cfg["connect"]["endpoints"] == ["tls/10.9.8.7:17999"], node
    router = _json5(out / "router-main.json5")
    assert router["listen"]["endpoints"] == ["tls/127.0.0.1:17999", "tls/10.9.8.7:17999"]
    # Only the node named was re-keyed (and the router, whose certificate names its hosts).
    assert {n.cn for n in NODES if (out / f"{n.cn}.key").read_bytes() != keys[n.cn]} == {"viewer-web"}
    san = _cert(out / "router-main.pem").extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert ipaddress.ip_address("10.9.8.7") in san.get_values_for_type(x509.IPAddress)


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "224.0.0.224", "ff02::1"])
def test_router_host_is_an_address_of_one_host(host: str) -> None:
    with pytest.raises(argparse.ArgumentTypeError):
        certs_cli._host(host)
    assert certs_cli._host("192.0.2.10") == "192.0.2.10" and certs_cli._host("::1") == "::1"
