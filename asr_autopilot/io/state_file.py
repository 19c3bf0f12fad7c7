"""Reading a JSON state file that may be damaged in any way, without ever crashing.

The autopilot keeps its state (``params.json``, ``mission.json``, ``fence.json``) in its
state folder and loads it at every start. Whatever is on disk there (a file cut short,
bytes that are not UTF-8, ``"[" * 100000``, a file of gigabytes, a directory or a FIFO
in the file's place) must not stop the start: :func:`read_state_json` turns every such
file into one :class:`DamagedStateError` saying why, and the loader sets the file aside
(:func:`asr_autopilot.io.atomic.set_aside`) and starts from its defaults.

What is read is bounded: the size is checked before reading and the read stops one byte
past the loader's cap, so a huge file (or a device behind a symlink) is never read whole;
and the decoded document is refused if nested deeper than :data:`JSON_MAX_DEPTH_LEVELS`,
so no loader recurses through an adversarial structure after it.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path
from typing import Literal

from asr_autopilot.errors import AsrError

JSON_MAX_DEPTH_LEVELS = 64
"""Deepest nesting (arrays and objects) a state document may have, in levels. The state
files have at most 3 (mission: object, items array, item object); 64 leaves room for any
future format while keeping every walk over a document far from Python's recursion limit."""

_OPEN_FLAGS = (
    os.O_RDONLY
    | getattr(os, "O_CLOEXEC", 0)
    | getattr(os, "O_NOCTTY", 0)
    # A FIFO in the file's place would block the open until a writer came: with
    # O_NONBLOCK the open returns at once, and fstat then refuses the FIFO.
    | getattr(os, "O_NONBLOCK", 0)
)


class DamagedStateError(AsrError):
    """A state file that cannot be used as it is; the message says why in a few words.

    ``stage`` is "read" when the file could not be read (unreadable, not a regular file,
    too large), "decode" when its bytes are not a document. ``decode_error`` is the
    exception of the decoding that failed (UnicodeDecodeError, json.JSONDecodeError,
    ValueError, RecursionError), None for a refusal of this module's own.
    """

    def __init__(
        self,
        reason: str,
        stage: Literal["read", "decode"],
        decode_error: Exception | None = None,
    ) -> None:
        super().__init__(reason)
        self.reason = reason
        self.stage = stage
        self.decode_error = decode_error


def read_state_bytes(path: Path, max_bytes: int) -> bytes | None:
    """The bytes of the state file at ``path``; None if there is no file.

    Raises :class:`DamagedStateError` if it is not a regular file (a directory, a FIFO, a
    device), cannot be opened or read (any OSError but FileNotFoundError), or holds more
    than ``max_bytes``: at most ``max_bytes + 1`` bytes are ever read.
    """
    try:
        fd = os.open(path, _OPEN_FLAGS)
    except FileNotFoundError:
        return None
    except OSError as err:
        raise DamagedStateError(f"unreadable ({err})", "read") from err
    try:
        # fstat before wrapping the descriptor: io refuses a directory with its own error.
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise DamagedStateError("unreadable (a directory, not a file)", "read")
        if not stat.S_ISREG(info.st_mode):
            raise DamagedStateError("unreadable (not a regular file)", "read")
        if info.st_size > max_bytes:
            raise DamagedStateError(
                f"too large ({info.st_size} bytes, at most {max_bytes})", "read"
            )
        with os.fdopen(fd, "rb", closefd=False) as file:
            # One byte past the cap: a file that grew since fstat is still caught.
            data = file.read(max_bytes + 1)
    except OSError as err:
        raise DamagedStateError(f"unreadable ({err})", "read") from err
    finally:
        os.close(fd)
    if len(data) > max_bytes:
        raise DamagedStateError(f"too large (more than {max_bytes} bytes)", "read")
    return data


def decode_state_json(data: bytes) -> object:
    """The JSON document in ``data`` (UTF-8), exactly as :func:`json.loads` reads it.

    Raises :class:`DamagedStateError` for every way the bytes can fail to decode: not
    UTF-8, not JSON, an integer of more digits than Python converts, nesting deeper than
    the decoder's recursion limit or than :data:`JSON_MAX_DEPTH_LEVELS`.
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise DamagedStateError(f"not UTF-8 ({err})", "decode", err) from err
    try:
        doc: object = json.loads(text)
    except RecursionError as err:
        raise DamagedStateError("JSON nested too deep", "decode", err) from err
    except ValueError as err:  # json.JSONDecodeError, and integers of too many digits
        raise DamagedStateError(str(err), "decode", err) from err
    # Each level needs an opening bracket: text with fewer cannot be too deep.
    if text.count("[") + text.count("{") > JSON_MAX_DEPTH_LEVELS and _too_deep(doc):
        raise DamagedStateError(f"JSON nested deeper than {JSON_MAX_DEPTH_LEVELS} levels", "decode")
    return doc


def _too_deep(doc: object) -> bool:
    """Whether ``doc`` nests more than :data:`JSON_MAX_DEPTH_LEVELS`; walked with a
    stack of its own, not by recursion (the point is documents too deep to recurse)."""
    stack: list[tuple[object, int]] = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, dict):
            children: list[object] = list(node.values())
        elif isinstance(node, list):
            children = node
        else:
            continue
        if depth > JSON_MAX_DEPTH_LEVELS:
            return True
        stack.extend((child, depth + 1) for child in children if isinstance(child, (list, dict)))
    return False
