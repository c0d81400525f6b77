"""Make the course's CA and the certificates of a grading cluster's scheduler, workers and batch.

Run from the course directory::

    python -m pendlab_grader.classgrading.certificates [DIR] [--days N] [--replace]

(``make cluster-certificates``). It writes into ``DIR`` (default ``.pendlab-cluster-tls``)
a new CA's certificate and, signed by it, a certificate and a key for each of the scheduler,
the workers and the batch (:mod:`~pendlab_grader.classgrading.security` names the files), every
file mode 600 and the directory, when made here, mode 700. The CA's own key is thrown away
once they are signed, so nobody can make another certificate that the cluster trusts: for new
ones, make a new set (``--replace``) and restart the scheduler and workers with it. The
directory holds a ``.gitignore`` that ignores it all, so the keys are never committed.

The keys are ECDSA on P-256; the certificates serve both ends of a connection (a scheduler and
a worker also connect to each other), and Dask trusts the CA, not host names, so they name no
host and the cluster may run anywhere.
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
from pathlib import Path

from .security import CA, DEFAULT_DIRECTORY, ROLES, certificate, key

__all__ = ["main", "make_certificates"]


def make_certificates(
    directory: str | os.PathLike, *, days: int = 365, replace: bool = False
) -> list[Path]:
    """Make a new course CA and the scheduler's, workers' and client's certificates and keys.

    Parameters
    ----------
    directory : path
        Where to write them; made (mode 700) if missing.
    days : int
        How long they are valid, from now.
    replace : bool
        Replace a set already there (which every party then stops trusting).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    FileExistsError
        If `directory` already holds certificates and `replace` is false.
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    if isinstance(days, bool) or not isinstance(days, int) or days < 1:
        raise ValueError(f"days must be a positive whole number of days, not {days!r}")
    directory = Path(directory)
    files = [directory / CA] + [f(directory, role) for role in ROLES for f in (certificate, key)]
    present = [p.name for p in files if p.exists()]
    if present and not replace:
        raise FileExistsError(
            f"{directory} already holds the cluster's certificates ({', '.join(present)}): "
            "pass --replace to make a new set (then restart the scheduler and the workers)"
        )
    if not directory.exists():
        directory.mkdir(parents=True, mode=0o700)
    now = datetime.datetime.now(datetime.UTC)
    # A minute back: a machine whose clock is a little behind still accepts them.
    begins, ends = now - datetime.timedelta(minutes=1), now + datetime.timedelta(days=days)

    def name(text: str) -> x509.Name:
        return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, text)])

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = name("pendlab grading cluster CA")
    ca_public = ca_key.public_key()
    ca_cert = (
        x509.CertificateBuilder()
        .subject_name(ca_name)
        .issuer_name(ca_name)
        .public_key(ca_public)
        .serial_number(x509.random_serial_number())
        .not_valid_before(begins)
        .not_valid_after(ends)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(_usage(cert_sign=True), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_public), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    written = [_write(directory / CA, ca_cert.public_bytes(serialization.Encoding.PEM))]
    for role in ROLES:
        role_key = ec.generate_private_key(ec.SECP256R1())
        public = role_key.public_key()
        role_cert = (
            x509.CertificateBuilder()
            .subject_name(name(f"pendlab grading cluster {role}"))
            .issuer_name(ca_name)
            .public_key(public)
            .serial_number(x509.random_serial_number())
            .not_valid_before(begins)
            .not_valid_after(ends)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(_usage(cert_sign=False), critical=True)
            .add_extension(
                x509.ExtendedKeyUsage(
                    [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
                ),
                critical=False,
            )
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(public), critical=False)
            .add_extension(
                x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_public), critical=False
            )
            .sign(ca_key, hashes.SHA256())
        )
        written.append(
            _write(certificate(directory, role), role_cert.public_bytes(serialization.Encoding.PEM))
        )
        private = role_key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            # Unencrypted: a scheduler or worker started unattended reads it without a prompt;
            # the file's mode keeps it to the grader's account.
            serialization.NoEncryption(),
        )
        written.append(_write(key(directory, role), private))
    ignore = directory / ".gitignore"
    if not ignore.exists():
        ignore.write_text("# the grading cluster's keys: never commit them\n*\n")
    return written


def _usage(*, cert_sign: bool):
    from cryptography import x509

    return x509.KeyUsage(
        digital_signature=not cert_sign,
        content_commitment=False,
        key_encipherment=False,
        data_encipherment=False,
        key_agreement=False,
        key_cert_sign=cert_sign,
        crl_sign=cert_sign,
        encipher_only=False,
        decipher_only=False,
    )


def _write(path: Path, content: bytes) -> Path:
    """Write `content` to `path`, readable by its owner only from the first byte on."""
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(descriptor, "wb") as file:
        os.fchmod(file.fileno(), 0o600)  # a file that was there keeps its mode otherwise
        file.write(content)
    return path


def main(argv: list[str] | None = None) -> int:
    """Command line: ``python -m pendlab_grader.classgrading.certificates [DIR]``."""
    parser = argparse.ArgumentParser(
        prog="python -m pendlab_grader.classgrading.certificates",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument(
        "directory", nargs="?", default=DEFAULT_DIRECTORY, help=f"default {DEFAULT_DIRECTORY}"
    )
    parser.add_argument("--days", type=int, default=365, help="valid for this long (365)")
    parser.add_argument("--replace", action="store_true", help="replace the set already there")
    args = parser.parse_args(argv)
    try:
        make_certificates(args.directory, days=args.days, replace=args.replace)
    except (FileExistsError, ValueError) as error:
        print(error, file=sys.stderr)
        return 2
    where = Path(args.directory).resolve()
    print(
        f"the grading cluster's CA and certificates are in {where} (valid {args.days} days)\n"
        "start the scheduler and the workers with them:\n"
        f"  dask scheduler --protocol tls --tls-ca-file {where / CA} "
        f"--tls-cert {certificate(where, 'scheduler')} --tls-key {key(where, 'scheduler')}\n"
        f"  dask worker tls://SCHEDULER-HOST:8786 --nworkers auto --nthreads 1 "
        f"--tls-ca-file {where / CA} --tls-cert {certificate(where, 'worker')} "
        f"--tls-key {key(where, 'worker')}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
