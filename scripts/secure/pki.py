"""A mission's certificates, made with ``cryptography``: a certificate authority of its own, a
server certificate for the router (its addresses as subject alternative names) and one client
certificate per process identity, its common name the identity (``world``, ``coordinator``,
``recorder``, ``dashboard``, ``foxglove``, or a drone id). Keys are EC P-256, written with mode
0600 into a directory of mode 0700; the clock is passed in."""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

CA, ROUTER = "ca", "router"
VALID_DAYS = 7


@dataclass(frozen=True)
class Credentials:
    """Where one identity's certificate and private key are (PEM)."""

    name: str
    cert: Path
    key: Path


@dataclass(frozen=True)
class Pki:
    directory: Path
    ca: Credentials
    router: Credentials
    clients: dict[str, Credentials]


def _write_key(path: Path, key: ec.EllipticCurvePrivateKey) -> None:
    data = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(path, 0o600)  # also when the file was there before


def _name(common_name: str, mission: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, f"sar-swarm {mission}"),
                      x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _alt_names(hosts: Sequence[str]) -> list[x509.GeneralName]:
    out: list[x509.GeneralName] = []
    for host in hosts:
        try:
            out.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            out.append(x509.DNSName(host))
    return out


def issue(common_name: str, mission: str, ca_key: ec.EllipticCurvePrivateKey,
          ca_cert: x509.Certificate, now: dt.datetime, *, hosts: Sequence[str] = (),
          days: float = VALID_DAYS) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A key and a certificate for ``common_name`` signed by the CA, valid from a minute
    before ``now`` for ``days``; with ``hosts`` a server certificate for those addresses."""
    key = ec.generate_private_key(ec.SECP256R1())
    usage = [ExtendedKeyUsageOID.CLIENT_AUTH, *([ExtendedKeyUsageOID.SERVER_AUTH] if hosts
                                                else [])]
    builder = (x509.CertificateBuilder().subject_name(_name(common_name, mission))
               .issuer_name(ca_cert.subject).public_key(key.public_key())
               .serial_number(x509.random_serial_number())
               .not_valid_before(now - dt.timedelta(minutes=1))
               .not_valid_after(now + dt.timedelta(days=days))
               .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
               .add_extension(x509.ExtendedKeyUsage(usage), critical=False))
    if hosts:
        builder = builder.add_extension(x509.SubjectAlternativeName(_alt_names(hosts)),
                                        critical=False)
    return key, builder.sign(ca_key, hashes.SHA256())


def authority(mission: str, now: dt.datetime, days: float = VALID_DAYS
              ) -> tuple[ec.EllipticCurvePrivateKey, x509.Certificate]:
    """A new certificate authority for ``mission``."""
    key = ec.generate_private_key(ec.SECP256R1())
    name = _name(f"sar-swarm {mission} CA", mission)
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(now - dt.timedelta(minutes=1))
            .not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True,
                                         crl_sign=True, content_commitment=False,
                                         key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, encipher_only=False,
                                         decipher_only=False), critical=True)
            .sign(key, hashes.SHA256()))
    return key, cert


def save(directory: Path, name: str, key: ec.EllipticCurvePrivateKey,
         cert: x509.Certificate) -> Credentials:
    """Write ``name.key`` (0600) and ``name.pem`` into ``directory``."""
    out = Credentials(name, directory / f"{name}.pem", directory / f"{name}.key")
    _write_key(out.key, key)
    out.cert.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return out


def mission_pki(directory: Path, mission: str, identities: Sequence[str],
                router_hosts: Sequence[str], now: dt.datetime) -> Pki:
    """Make ``directory`` (0700) with the mission's CA, the router's certificate for
    ``router_hosts`` and one client certificate per identity."""
    directory.mkdir(parents=True, exist_ok=True)
    os.chmod(directory, 0o700)
    ca_key, ca_cert = authority(mission, now)
    ca = save(directory, CA, ca_key, ca_cert)
    router = save(directory, ROUTER, *issue(ROUTER, mission, ca_key, ca_cert, now,
                                            hosts=router_hosts))
    clients = {name: save(directory, name, *issue(name, mission, ca_key, ca_cert, now))
               for name in identities}
    return Pki(directory, ca, router, clients)
