"""A self-signed TLS certificate for a field laptop (``auslun cert``), made with ``cryptography``.

Decisions: an ECDSA P-256 key (every current browser and TLS library takes it, and it is quick
to make); the certificate is its own issuer, a leaf (``CA:FALSE``) for TLS servers only, with a
subject alternative name for each host name (DNS) and address (IP) it is to be reached by: a
browser checks the name in the address bar against these, never against the common name.  A
client trusts it by being given ``cert.pem`` (``curl --cacert cert.pem``, Python's
``ssl.create_default_context(cafile=...)``), or by the browser's exception for it.  The key file
is written with mode 0600.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import socket
from collections.abc import Sequence
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

CERT_FILE = "cert.pem"
KEY_FILE = "key.pem"


def default_hosts() -> list[str]:
    """This machine's host name, ``localhost`` and ``127.0.0.1``."""
    names = [socket.gethostname(), "localhost", "127.0.0.1"]
    return list(dict.fromkeys(n for n in names if n))


def _san(host: str) -> x509.GeneralName:
    h = host.strip().strip("[]")
    try:
        return x509.IPAddress(ipaddress.ip_address(h))
    except ValueError:
        pass
    if not h or any(c.isspace() or c in "/:@" for c in h):
        raise ValueError(f"host: {host!r} is neither a host name nor an IP address")
    return x509.DNSName(h.lower())


def self_signed(hosts: Sequence[str], days: int, now: dt.datetime | None = None) -> tuple[bytes, bytes]:
    """A new key and its self-signed certificate for ``hosts`` (names and IP addresses), valid
    ``days`` days from now (an hour back, for clocks a little behind): (cert PEM, key PEM).
    ValueError naming the field for no host, a bad host or a bad number of days."""
    if not hosts:
        raise ValueError("host: at least one host name or address is needed")
    if not 1 <= days <= 3650:
        raise ValueError(f"days: must be 1..3650, got {days}")
    sans = [_san(h) for h in hosts]
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, str(hosts[0])[:64]),
                      x509.NameAttribute(NameOID.ORGANIZATION_NAME, "AUSLUN ground-control station")])
    start = (now or dt.datetime.now(dt.UTC)) - dt.timedelta(hours=1)
    ski = x509.SubjectKeyIdentifier.from_public_key(key.public_key())
    cert = (x509.CertificateBuilder()
            .subject_name(name).issuer_name(name)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start).not_valid_after(start + dt.timedelta(days=days, hours=1))
            .add_extension(x509.SubjectAlternativeName(sans), critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=True, key_cert_sign=False,
                                         crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
            .add_extension(ski, critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_subject_key_identifier(ski), critical=False)
            .sign(key, hashes.SHA256()))
    key_pem = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                serialization.NoEncryption())
    return cert.public_bytes(serialization.Encoding.PEM), key_pem


def write_pair(out_dir: Path, cert_pem: bytes, key_pem: bytes, overwrite: bool = False) -> tuple[Path, Path]:
    """Write ``cert.pem`` (0644) and ``key.pem`` (0600) into ``out_dir``; FileExistsError when
    either exists and not ``overwrite``.  Returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    cert_path, key_path = out_dir / CERT_FILE, out_dir / KEY_FILE
    if not overwrite:
        for p in (cert_path, key_path):
            if p.exists():
                raise FileExistsError(f"{p} exists (--force to replace it)")
    for path, data, mode in ((key_path, key_pem, 0o600), (cert_path, cert_pem, 0o644)):
        tmp = path.with_name(f".{path.name}.tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, mode)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    return cert_path, key_path
