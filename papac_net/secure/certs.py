"""A lab CA and one certificate per node, made with ``cryptography``.

Keys are ECDSA P-256 (small, fast to make, accepted by Zenoh's rustls).  Private keys
are written 0600 in folders that are 0700.  The CA's private key lives in a folder of
its own (:data:`CA_KEY_DIR`) so a lab can move it offline once the nodes have their
certificates, and bring it back only to issue or rotate one.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from papac_net.wire.contract import ROLES, validate_id

#: Roles a certificate can be issued for: the wire contract's, and the router.
CERT_ROLES = (*ROLES, "router")
CA_CERT = "ca.pem"
#: The CA's private key, in a folder of its own (move it offline between issues).
CA_KEY_DIR = "ca-private"
CA_KEY = f"{CA_KEY_DIR}/ca.key"
#: Node certificates are valid this long; the CA ten times longer.
NODE_DAYS = 365
CA_DAYS = 3650


class CertError(Exception):
    """Something ``papac certs`` cannot do; the message names the option or file and why."""


@dataclass(frozen=True)
class NodeId:
    """One node of a table: its role (:data:`CERT_ROLES`) and its wire id.

    Its files are named ``<role>-<id>`` (:attr:`cn`: ``agent-papac``, ``tracker-human``);
    its certificate's common name adds the certificate's generation
    (:meth:`cert_cn`: ``tracker-human.3``), which is what the router's access control
    matches (``cert_common_names``, an exact match), so a renewed certificate shuts the
    one before it out once the router runs the rewritten access control."""

    role: str
    id: str

    def __post_init__(self) -> None:
        if self.role not in CERT_ROLES:
            raise CertError(f"role must be one of {', '.join(CERT_ROLES)}, got {self.role!r}")
        try:
            validate_id(self.id, "id")
        except ValueError as e:
            raise CertError(str(e)) from None

    @property
    def cn(self) -> str:
        """``<role>-<id>``: the name of the node's files and of its access control subject."""
        return f"{self.role}-{self.id}"

    def cert_cn(self, generation: int) -> str:
        """The common name of the node's ``generation``-th certificate: ``<role>-<id>.<n>``
        (``.`` is never in a role or an id, so no two nodes' names can meet); generation 0
        is a certificate made before generations were counted, named :attr:`cn` alone."""
        return f"{self.cn}.{generation}" if generation else self.cn

    @classmethod
    def parse(cls, text: str) -> NodeId:
        """``role:id`` (``tracker:human``)."""
        role, sep, id_ = text.partition(":")
        if not sep:
            raise CertError(f"expected ROLE:ID (e.g. tracker:human), got {text!r}")
        return cls(role, id_)


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


def _key() -> ec.EllipticCurvePrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _name(cn: str) -> x509.Name:
    return x509.Name(
        [x509.NameAttribute(NameOID.ORGANIZATION_NAME, "papac-net"), x509.NameAttribute(NameOID.COMMON_NAME, cn)]
    )


def make_ca(cn: str = "papac-net lab CA", days: int = CA_DAYS) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A self-signed CA that may sign end-entity certificates only (path length 0)."""
    key = _key()
    now = _now()
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(cn))
        .issuer_name(_name(cn))
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))  # tolerate a little clock skew between hosts
        .not_valid_after(now + dt.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(_key_usage(ca=True), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .sign(key, hashes.SHA256())
    )
    return key, cert


def _key_usage(ca: bool) -> x509.KeyUsage:
    """Signatures only; a CA's also signs certificates and revocation lists."""
    return x509.KeyUsage(
        digital_signature=True,
        key_cert_sign=ca,
        crl_sign=ca,
        content_commitment=False,
        key_encipherment=False,
        data_encipherment=False,
        key_agreement=False,
        encipher_only=False,
        decipher_only=False,
    )


def _san(hosts: list[str]) -> list[x509.GeneralName]:
    out: list[x509.GeneralName] = []
    for h in hosts:
        try:
            out.append(x509.IPAddress(ipaddress.ip_address(h)))
        except ValueError:
            out.append(x509.DNSName(h))
    return out


def issue(
    ca_key: ec.EllipticCurvePrivateKey,
    ca_cert: x509.Certificate,
    cn: str,
    hosts: list[str] | None = None,
    server: bool = False,
    days: int = NODE_DAYS,
) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """An end-entity certificate for ``cn`` signed by the CA.

    ``server``: the router's, a TLS server certificate only (extended key usage
    serverAuth: a node refuses a router presenting a node's certificate, and the router
    refuses a client presenting its own); otherwise a TLS client certificate only
    (clientAuth).  ``hosts``: the names and addresses clients connect to (the router's),
    checked by them.  Every certificate carries its CN as a DNS name too, because some
    TLS stacks refuse an end-entity certificate without a subjectAltName."""
    key = _key()
    now = _now()
    names = _san([cn, *(hosts or [])])
    usages = [ExtendedKeyUsageOID.SERVER_AUTH if server else ExtendedKeyUsageOID.CLIENT_AUTH]
    cert = (
        x509.CertificateBuilder()
        .subject_name(_name(cn))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(min(now + dt.timedelta(days=days), ca_cert.not_valid_after_utc))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(_key_usage(ca=False), critical=True)
        .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
        .add_extension(x509.SubjectAlternativeName(names), critical=False)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_cert.public_key()),  # type: ignore[arg-type]
            critical=False,
        )
        .sign(ca_key, hashes.SHA256())
    )
    return key, cert


def cert_pem(cert: x509.Certificate) -> bytes:
    return cert.public_bytes(serialization.Encoding.PEM)


def key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    """PKCS#8, unencrypted: the node reads it unattended at start-up (the file is 0600)."""
    return key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()
    )


def private_dir(path: Path) -> Path:
    """Make ``path`` (and its parents) if missing and set it to 0700."""
    path.mkdir(parents=True, exist_ok=True)
    os.chmod(path, 0o700)
    return path


def write_private(path: Path, data: bytes) -> None:
    """Write a private key so that it is never readable by others, not even briefly:
    created 0600 (a temporary name, then renamed over any old key)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.unlink(missing_ok=True)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(tmp, 0o600)  # in case the umask was stricter than needed, or odd
    os.replace(tmp, path)


def write_public(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def load_ca(out: Path) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """The CA ``papac certs`` made in ``out`` before (its key must be back in place)."""
    cert_path, key_path = out / CA_CERT, out / CA_KEY
    if not key_path.is_file():
        raise CertError(
            f"{key_path}: no such file; the CA's key is needed to issue certificates "
            f"(put it back from where it is kept, or pass --new-ca to start a new CA)"
        )
    try:
        certs = x509.load_pem_x509_certificates(cert_path.read_bytes())
        key = serialization.load_pem_private_key(key_path.read_bytes(), password=None)
    except (OSError, ValueError) as e:
        raise CertError(f"cannot read the CA in {out}: {e}") from None
    if not isinstance(key, ec.EllipticCurvePrivateKey):
        raise CertError(f"{key_path}: not an EC private key")
    # ca.pem may hold several CAs while one is rotated out: ours is the one our key signs for.
    for cert in certs:
        if cert.public_key() == key.public_key():
            return key, cert
    raise CertError(f"{cert_path}: holds no certificate for the key in {key_path}")
