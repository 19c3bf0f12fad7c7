"""MAVLink 2 message signing: the secret key's file, and what a signed link refuses.

The key is never given on a command line or logged: it is read from a file only its
owner can read (``chmod 600``), which holds one passphrase on one line. The 32-byte
secret is the passphrase's SHA-256, as MAVProxy's ``signing key PASSPHRASE`` makes it,
so one passphrase configures the autopilot, ``asr-mission`` and MAVProxy alike.

On a link with a key (:class:`~asr_autopilot.io.mavlink_io.MavlinkEndpoint`, ``signing=``)
every message sent is signed, and every message received must carry a valid signature
with a timestamp newer than the last one of its stream (link id, system, component),
or be at most a minute older than our own clock for a new stream (the MAVLink signing
spec): unsigned messages, MAVLink 1 frames, a wrong key and replayed frames are refused
before any handler sees them, and counted in the link's stats by message type.
"""

from __future__ import annotations

import hashlib
import os
import stat
import time
from dataclasses import dataclass, field
from pathlib import Path

from asr_autopilot.errors import AsrError

SECRET_BYTES = 32
"""A MAVLink 2 signing key's length (SETUP_SIGNING.secret_key)."""
EPOCH_2015_S = 1420070400
"""The signing timestamp counts 10 us ticks from 2015-01-01T00:00:00Z."""
TICKS_PER_S = 100_000
MAX_KEY_FILE_BYTES = 1024

COMMAND_TYPES = frozenset({"COMMAND_LONG", "COMMAND_INT", "SET_MODE", "COMMAND_ACK"})
RC_TYPES = frozenset({"RC_CHANNELS_OVERRIDE", "MANUAL_CONTROL"})


class SigningKeyError(AsrError):
    """A key file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class SigningKey:
    """A signing secret and the file it came from (its repr never shows the secret)."""

    secret: bytes = field(repr=False)
    path: Path


def secret_from_passphrase(passphrase: str) -> bytes:
    """The 32-byte secret of ``passphrase``: SHA-256 of its ASCII bytes (as MAVProxy)."""
    return hashlib.sha256(passphrase.encode("ascii")).digest()


def load_key(path: Path) -> SigningKey:
    """Read the passphrase in ``path`` and make the key; :class:`SigningKeyError` if the
    file is missing, not a regular file, readable or writable by anyone but its owner,
    owned by another user, empty, longer than one line, not ASCII or with spaces in it.
    The error never quotes the file's content.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    except FileNotFoundError:
        raise SigningKeyError(f"{path}: signing key file not found") from None
    except OSError as err:
        raise SigningKeyError(f"{path}: cannot open the signing key file: {err.strerror}") from None
    try:
        info = os.fstat(fd)  # of the file opened, not of whatever the name points to later
        _check_file(path, info)
        data = os.read(fd, MAX_KEY_FILE_BYTES + 1)
    finally:
        os.close(fd)
    return SigningKey(_passphrase_secret(path, data), path)


def _check_file(path: Path, info: os.stat_result) -> None:
    if not stat.S_ISREG(info.st_mode):
        raise SigningKeyError(f"{path}: the signing key must be a regular file")
    mode = stat.S_IMODE(info.st_mode)
    if mode & 0o077:
        raise SigningKeyError(
            f"{path}: the signing key file has mode {mode:04o}, so other users can read or "
            f"change it; allowed: readable by its owner only (chmod 600 {path})"
        )
    if info.st_uid not in (os.geteuid(), 0):
        raise SigningKeyError(
            f"{path}: the signing key file belongs to uid {info.st_uid}, not to this user "
            f"(uid {os.geteuid()}) or root"
        )


def _passphrase_secret(path: Path, data: bytes) -> bytes:
    if len(data) > MAX_KEY_FILE_BYTES:
        raise SigningKeyError(f"{path}: over {MAX_KEY_FILE_BYTES} bytes; want one passphrase")
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise SigningKeyError(f"{path}: the passphrase must be ASCII") from None
    lines = text.splitlines()
    passphrase = lines[0].strip() if lines else ""
    if not passphrase:
        raise SigningKeyError(f"{path}: empty; want one passphrase on the first line")
    if any(line.strip() for line in lines[1:]):
        raise SigningKeyError(f"{path}: more than one line; want one passphrase")
    if any(c.isspace() or not c.isprintable() for c in passphrase):
        raise SigningKeyError(
            f"{path}: the passphrase has spaces or control characters "
            "(MAVProxy's `signing key` takes one word)"
        )
    return secret_from_passphrase(passphrase)


def signing_timestamp(now_s: float | None = None) -> int:
    """The signing clock now: 10 us ticks since 2015-01-01 (wall clock)."""
    now = time.time() if now_s is None else now_s
    return int((max(now, EPOCH_2015_S) - EPOCH_2015_S) * TICKS_PER_S)


def category(message_type: str) -> str:
    """What a refused message would have done: "command", "mission", "parameter", "RC"
    or "other" (the words of the STATUSTEXT that reports refusals)."""
    if message_type in COMMAND_TYPES:
        return "command"
    if message_type.startswith("MISSION_"):
        return "mission"
    if message_type.startswith("PARAM_"):
        return "parameter"
    if message_type in RC_TYPES:
        return "RC"
    return "other"
