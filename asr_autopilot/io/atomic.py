"""Files that survive a crash at any moment: written whole or not at all."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

TEMP_SUFFIX = ".tmp"
"""Suffix of the temp file a write goes through (``.<name>.<random>.tmp``)."""


def write_text_atomic(path: Path, text: str) -> None:
    """Replace ``path`` with ``text``: temp file in the same folder, fsync, rename, fsync
    the folder. A reader (or a restart after kill -9) sees the old file or the new one.

    A kill -9 during the write leaves its temp file behind (nothing runs to delete it);
    :func:`remove_stale_temps` clears those when the file is next loaded.
    """
    folder = path.parent
    fd, tmp = tempfile.mkstemp(prefix=_temp_prefix(path), suffix=TEMP_SUFFIX, dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as out:
            out.write(text)
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(folder)


def remove_stale_temps(path: Path) -> list[str]:
    """Delete the temp files that writes of ``path`` left behind when the process was
    killed mid-write; the names removed. Call it where the file is loaded, at start-up,
    while no write of it is in progress (one process owns each file)."""
    prefix = _temp_prefix(path)
    removed = []
    try:
        entries = list(path.parent.iterdir())
    except OSError:
        return []
    for entry in entries:
        middle = entry.name[len(prefix) : -len(TEMP_SUFFIX)]
        # mkstemp's random part has no dot: a temp of "<name>.bak" is not one of ours.
        if (
            entry.name.startswith(prefix)
            and entry.name.endswith(TEMP_SUFFIX)
            and middle
            and "." not in middle
        ):
            try:
                entry.unlink()
            except OSError:
                continue
            removed.append(entry.name)
    return removed


def set_aside(path: Path) -> str:
    """Move an unreadable file out of the way as ``<name>.corrupt``; say what happened."""
    aside = path.with_name(path.name + ".corrupt")
    try:
        os.replace(path, aside)
    except OSError as err:
        return f"could not keep it aside: {err}"
    return f"kept as {aside.name}"


def _temp_prefix(path: Path) -> str:
    return f".{path.name}."


def _fsync_dir(folder: Path) -> None:
    """Make the rename durable; best effort where directories cannot be opened (Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
