"""Certificates for mutual TLS between a run's processes (``swarm compose``, multi-host use).

One throw-away certificate authority per deployment signs a server certificate for the router
(names ``router``, ``localhost`` and ``127.0.0.1``, which the clients check) and one client
certificate per user whose common name is the user: the router's access control then requires
the certificate *and* the password of a user (``security.access_policy(cert_common_names=
True)``). Keys are ECDSA P-256. Nothing is written here; ``credentials`` puts the PEM texts
into the users' identity files and the router's ``router-tls.json``.

Needs the ``cryptography`` package (a dependency of swarmnet).
"""

from __future__ import annotations

import datetime
import ipaddress
from collections.abc import Iterable

from swarmnet.errors import ConfigError
from swarmnet.transport.security import TlsFiles

ROUTER_NAMES = ("router", "localhost")
ROUTER_ADDRESSES = ("127.0.0.1",)
VALID_DAYS = 365


def _pem_key(key: object) -> str:
    from cryptography.hazmat.primitives import serialization

    return key.private_bytes(  # type: ignore[attr-defined]
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    ).decode()


def generate_tls(
    users: Iterable[str], *, authority: str = "swarmnet run CA", router_names: Iterable[str] = ()
) -> tuple[TlsFiles, dict[str, TlsFiles]]:
    """(the router's TLS files, each user's) signed by a new authority named ``authority``;
    ``router_names``: further names the router certificate holds (the host names the routers
    of a multi-host mesh dial each other by, ``swarm compose --hosts``)."""
    extra_names = tuple(router_names)
    try:
        import cryptography  # noqa: F401  (a dependency since mutual TLS came to compose)
    except ImportError:
        raise ConfigError(
            "swarm compose needs the cryptography package for its TLS certificates: "
            "pip install -e . (in a checkout: source scripts/_venv.sh reinstalls)"
        ) from None
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.UTC)
    start, end = now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=VALID_DAYS)

    def name(cn: str) -> x509.Name:
        return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)])

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_cert = (
        x509.CertificateBuilder()
        .subject_name(name(authority))
        .issuer_name(name(authority))
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_cert_sign=True,
                crl_sign=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                encipher_only=False,
                decipher_only=False,
            ),  # fmt: skip
            critical=True,
        )
        .sign(ca_key, hashes.SHA256())
    )
    ca_pem = ca_cert.public_bytes(serialization.Encoding.PEM).decode()

    def leaf(cn: str, *, server: bool) -> TlsFiles:
        key = ec.generate_private_key(ec.SECP256R1())
        builder = (
            x509.CertificateBuilder()
            .subject_name(name(cn))
            .issuer_name(ca_cert.subject)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start)
            .not_valid_after(end)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(
                x509.ExtendedKeyUsage(
                    [ExtendedKeyUsageOID.SERVER_AUTH if server else ExtendedKeyUsageOID.CLIENT_AUTH]
                ),
                critical=False,
            )
        )
        if server:
            names = dict.fromkeys((*ROUTER_NAMES, *extra_names))
            alt: list[x509.GeneralName] = [x509.DNSName(n) for n in names]
            alt += [x509.IPAddress(ipaddress.ip_address(a)) for a in ROUTER_ADDRESSES]
            builder = builder.add_extension(x509.SubjectAlternativeName(alt), critical=False)
        cert = builder.sign(ca_key, hashes.SHA256())
        return TlsFiles(
            ca_pem, cert.public_bytes(serialization.Encoding.PEM).decode(), _pem_key(key)
        )

    return leaf("router", server=True), {user: leaf(user, server=False) for user in users}
