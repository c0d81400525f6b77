"""The course secret, and the keyed draws of the hidden cases made from it.

A check's unseen cases (parameter sets, weights, noise seeds) come from
:func:`pendlab_grader.checks.rng_for`. While the sandboxed grader grades one submission it sets
a :func:`grading_draws` context in its own process, and every draw is then seeded by
HMAC-SHA256 of (assignment, check label, student id, digest of the submitted answer cells) under
the course secret: each student gets cases of their own, a regrade of the same submission gets
the same ones, any changed submission new ones, and without the secret no one can compute them.
Outside that context — the student's kernel, the book — the draws come from a public seed and
are not the graded ones.

The secret is ``PENDLAB_GRADING_SECRET`` if set, else the file :data:`SECRET_FILE` in the
course root, created with 256 random bits and mode 600 by ``make release`` or by the first
autograde, and git-ignored. It never reaches the child: the checks run in the grader's process.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import hmac
import json
import os
import secrets
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

__all__ = [
    "PUBLIC_NOTICE",
    "SECRET_FILE",
    "SECRET_VARIABLE",
    "course_secret",
    "grading",
    "grading_draws",
    "keyed_rng",
    "submission_digest",
]

SECRET_VARIABLE = "PENDLAB_GRADING_SECRET"
SECRET_FILE = ".pendlab-grading-secret"

#: What a self-check with ``hidden=True`` outside the grader should tell the student.
PUBLIC_NOTICE = (
    "pendlab: hidden=True outside the grader draws its unseen cases from a public seed; the "
    "graded cases are drawn from the course secret, per student, and differ from these"
)


@dataclass(frozen=True)
class _Draws:
    secret: bytes
    assignment: str
    student: str
    submission: str


_active: contextvars.ContextVar[_Draws | None] = contextvars.ContextVar(
    "pendlab_grading_draws", default=None
)


def course_secret(root: str | os.PathLike, *, create: bool = True) -> bytes:
    """The course secret: ``$PENDLAB_GRADING_SECRET``, else the secret file in `root`.

    With `create`, a missing file is made with 256 random bits (hex), mode 600.
    """
    value = os.environ.get(SECRET_VARIABLE, "").strip()
    if value:
        return value.encode()
    path = os.path.join(os.fspath(root), SECRET_FILE)
    try:
        with open(path, "rb") as file:
            value = file.read().strip()
    except FileNotFoundError:
        if not create:
            raise
        value = secrets.token_hex(32).encode()
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:  # another worker made it first
            return course_secret(root, create=False)
        with os.fdopen(fd, "wb") as file:
            file.write(value + b"\n")
    if len(value) < 32:
        raise ValueError(f"the course secret in {path} is too short (at least 32 characters)")
    return value


def submission_digest(sources: Iterable[str]) -> str:
    """SHA-256 of a submission's answer cells, in order (hex): what the draws depend on.

    Each cell is framed by its length, so that no two different lists of cells have one digest.
    """
    digest = hashlib.sha256()
    for source in sources:
        data = source.encode("utf-8", "surrogatepass")
        digest.update(len(data).to_bytes(8, "big"))
        digest.update(data)
    return digest.hexdigest()


@contextlib.contextmanager
def grading_draws(secret: bytes, assignment: str, student: str, submission: str) -> Iterator[None]:
    """Within the block, :func:`pendlab_grader.checks.rng_for` draws the graded cases.

    `submission` is the :func:`submission_digest` of the answer cells being graded: a student
    who resubmits anything changed faces cases they have not seen.
    """
    token = _active.set(_Draws(secret, assignment, student, submission))
    try:
        yield
    finally:
        _active.reset(token)


def keyed_rng(label: str) -> np.random.Generator | None:
    """The generator of the active grading context for `label`, or None outside grading."""
    draws = _active.get()
    if draws is None:
        return None
    message = json.dumps([draws.assignment, label, draws.student, draws.submission]).encode()
    digest = hmac.new(draws.secret, message, hashlib.sha256).digest()
    return np.random.default_rng(int.from_bytes(digest, "big"))


def grading() -> bool:
    """Whether a grading context is active (the draws are the secret ones)."""
    return _active.get() is not None
