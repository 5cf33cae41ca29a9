"""The self-signed certificate that gives the watch a secure context on a LAN.

Browsers expose motion sensors only to secure contexts, so the server speaks HTTPS by
default. On first start it creates a key and a certificate (valid for localhost, the
loopback addresses, the host name and the machine's LAN address) in the data
directory; the user accepts it once in the watch's or phone's browser. A certificate
made with mkcert can be given instead (--cert/--key). If the LAN address changes, the
certificate is made anew so that it names the address the URL uses.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import socket
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from server.db.engine import PRIVATE_FILE_MODE, ensure_data_dir


def lan_address() -> str:
    """The address other devices on the LAN reach this machine at (else 127.0.0.1)."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            # connect() on a UDP socket sends nothing: it only asks the kernel for the
            # route, whose source address is the LAN address. 192.0.2.1 is TEST-NET-1.
            probe.connect(("192.0.2.1", 9))
            return probe.getsockname()[0]
    except OSError:
        return "127.0.0.1"


def _names_in(cert_path: Path) -> set[str]:
    cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
    try:
        san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return set()
    return {str(n) for n in san.get_values_for_type(x509.IPAddress)} | set(
        san.get_values_for_type(x509.DNSName))


def ensure_self_signed(data_dir: Path, address: str) -> tuple[Path, Path]:
    """(certificate, key) in data_dir, created or renewed so that it names `address`."""
    cert_path, key_path = data_dir / "cert.pem", data_dir / "key.pem"
    if cert_path.exists() and key_path.exists() and address in _names_in(cert_path):
        return cert_path, key_path
    ensure_data_dir(data_dir)
    key = ec.generate_private_key(ec.SECP256R1())
    hostname = socket.gethostname()
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"WristPilot on {hostname}"),
                      x509.NameAttribute(NameOID.ORGANIZATION_NAME, "WristPilot")])
    alt_names: list[x509.GeneralName] = [x509.DNSName("localhost"), x509.DNSName(hostname)]
    for ip in {"127.0.0.1", "::1", address}:
        alt_names.append(x509.IPAddress(ipaddress.ip_address(ip)))
    now = dt.datetime.now(dt.UTC)
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(days=1))
        .not_valid_after(now + dt.timedelta(days=825))
        .add_extension(x509.SubjectAlternativeName(alt_names), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.ExtendedKeyUsage([x509.oid.ExtendedKeyUsageOID.SERVER_AUTH]),
                       critical=False)
        .sign(key, hashes.SHA256())
    )
    write_private(key_path, key.private_bytes(serialization.Encoding.PEM,
                                              serialization.PrivateFormat.PKCS8,
                                              serialization.NoEncryption()))
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return cert_path, key_path


def write_private(path: Path, data: bytes) -> None:
    """`data` into `path`, readable by its owner only from the first byte: written to a
    new file created 0600 (never a chmod after, which leaves a moment when others may
    open it), then renamed over the old one."""
    partial = path.with_name(f".{path.name}.{os.getpid()}.partial")
    partial.unlink(missing_ok=True)
    descriptor = os.open(partial, os.O_WRONLY | os.O_CREAT | os.O_EXCL, PRIVATE_FILE_MODE)
    try:
        with os.fdopen(descriptor, "wb") as out:
            out.write(data)
            out.flush()
            os.fsync(out.fileno())
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
