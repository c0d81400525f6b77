"""The cluster's TLS: the course's certificates as Dask's ``Security``, and which schedulers to use.

A Dask worker runs whatever task its scheduler hands it, and a grading worker holds the course
secret and writes the gradebook: whoever reaches the scheduler must not be able to hand it
one. So the batch speaks to a ``tls://`` scheduler only, with mutual authentication: every
party — the scheduler, each worker, the batch — presents a certificate of the course's own CA
and accepts only peers that present one (Dask requires the peer's certificate on both ends
of every connection, and trusts the CA named, not host names). A plain ``tcp://`` scheduler
is refused unless the instructor asks for it in so many words.

The certificates directory (made by :mod:`~pendlab_grader.classgrading.certificates`, by
default ``.pendlab-cluster-tls`` in the course directory, every file mode 600):

- ``ca.pem``: the course's CA certificate, which every party trusts (its key is not kept);
- ``scheduler.pem``, ``scheduler-key.pem``: the scheduler's certificate and key;
- ``worker.pem``, ``worker-key.pem``: the workers' certificate and key;
- ``client.pem``, ``client-key.pem``: the batch's certificate and key.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = [
    "CA",
    "DEFAULT_DIRECTORY",
    "ROLES",
    "certificate",
    "course_security",
    "key",
    "scheduler_security",
    "worker_command",
]

#: Where the course's certificates are, relative to the course directory, unless told.
DEFAULT_DIRECTORY = ".pendlab-cluster-tls"
#: The CA certificate's file.
CA = "ca.pem"
#: The parties of a cluster, each with a certificate and a key of its own.
ROLES = ("scheduler", "worker", "client")


def certificate(directory: str | os.PathLike, role: str) -> Path:
    """The certificate file of `role` (one of :data:`ROLES`) in `directory`."""
    return Path(directory) / f"{_role(role)}.pem"


def key(directory: str | os.PathLike, role: str) -> Path:
    """The private key file of `role` (one of :data:`ROLES`) in `directory`."""
    return Path(directory) / f"{_role(role)}-key.pem"


def _role(role: str) -> str:
    if role not in ROLES:
        raise ValueError(f"role must be one of {', '.join(ROLES)}, not {role!r}")
    return role


def course_security(directory: str | os.PathLike, roles: tuple[str, ...] = ("client",)):
    """Dask's ``Security`` for `roles` from the course's certificates in `directory`.

    Encryption is required: a connection without TLS is refused, not made in the clear.

    Raises
    ------
    FileNotFoundError
        If a file of `roles` is missing, with how to make them.
    """
    from distributed.security import Security

    directory = Path(directory)
    paths = {"tls_ca_file": directory / CA}
    for role in roles:
        paths[f"tls_{role}_cert"] = certificate(directory, role)
        paths[f"tls_{role}_key"] = key(directory, role)
    missing = sorted(p.name for p in paths.values() if not p.is_file())
    if missing:
        raise FileNotFoundError(
            f"the course's cluster certificates are not in {directory} (missing "
            f"{', '.join(missing)}): make them with `make cluster-certificates` (python -m "
            "pendlab_grader.classgrading.certificates DIR), or name their directory with --tls"
        )
    return Security(require_encryption=True, **{name: str(p) for name, p in paths.items()})


def scheduler_security(
    address: str, directory: str | os.PathLike, *, insecure_plain_tcp: bool = False
):
    """How to reach the scheduler at `address`: Dask's ``Security``, or None over plain TCP.

    Parameters
    ----------
    address : str
        ``tls://host:port``; ``tcp://host:port`` (or ``host:port``) only with
        `insecure_plain_tcp`.
    directory : path
        The course's certificates (the batch's: ``ca.pem``, ``client.pem``, ``client-key.pem``).
    insecure_plain_tcp : bool
        Grade over plain TCP, unauthenticated and unencrypted, if `address` asks for it.

    Raises
    ------
    ValueError
        If `address` is plain TCP without `insecure_plain_tcp`, or of another protocol.
    FileNotFoundError
        If the certificates of a ``tls://`` scheduler are missing.
    """
    if not isinstance(address, str):
        raise TypeError(
            f"the scheduler's address must be a string tls://host:port, not {address!r}"
        )
    scheme, _, rest = address.partition("://") if "://" in address else ("", "", address)
    if not rest:
        raise ValueError(f"expected the scheduler's address as tls://host:port, not {address!r}")
    if scheme == "tls":
        return course_security(directory)
    if scheme in ("tcp", ""):
        if insecure_plain_tcp:
            return None
        host = rest if scheme else address
        raise ValueError(
            f"refusing the plain TCP scheduler {address}: whoever reaches it can run code on "
            "the workers, which hold the course secret and write the gradebook. Start the "
            f"cluster with the course's certificates and use tls://{host} (make "
            "cluster-certificates; see the chapter for instructors), or pass "
            "--insecure-plain-tcp to grade over plain TCP on a network you trust"
        )
    raise ValueError(f"expected the scheduler's address as tls://host:port, not {address!r}")


def worker_command(address: str, directory: str | os.PathLike) -> str:
    """The ``dask worker`` command line that joins the scheduler at `address` to grade."""
    command = f"dask worker {address} --nworkers auto --nthreads 1"
    if address.startswith("tls://"):
        command += (
            f" --tls-ca-file {Path(directory) / CA} --tls-cert "
            f"{certificate(directory, 'worker')} --tls-key {key(directory, 'worker')}"
        )
    return command
