"""The mission in force, on disk: written atomically, reloaded on restart.

One JSON file holds the items exactly as uploaded (integers stay integers, NaN params
are written as null). Saving goes through :func:`asr_autopilot.io.atomic.write_text_atomic`,
so a ``kill -9`` at any moment leaves the old mission or the new one, never a mix. A
file that cannot be read or checked (whatever its bytes: not UTF-8, nested too deep,
larger than its cap, a directory in its place; :mod:`asr_autopilot.io.state_file`) is set
aside as ``<name>.corrupt`` and the robot starts with no mission, saying why
(:attr:`MissionStore.load_warning`). Loading also deletes the temp file a save killed half
way left behind.

The fence is kept the same way in a file of its own (``fence.json`` beside the
mission's), checked by :func:`asr_autopilot.mission.fence.check_fence`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

from asr_autopilot.errors import FormatError
from asr_autopilot.io.atomic import remove_stale_temps, set_aside, write_text_atomic
from asr_autopilot.io.state_file import DamagedStateError, decode_state_json, read_state_bytes
from asr_autopilot.mission.items import MissionItem, MissionItemError, check_mission

STORE_VERSION = 1
_FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "z")

MISSION_FILE_MAX_BYTES = 4 * 1024 * 1024
"""Largest mission file loaded, in bytes; a larger one is damaged, set aside unread. The
largest valid file (MAX_ITEMS = 1000 items, every number at its longest) is about 350 kB:
the cap leaves ten times that, and bounds what a start-up reads and decodes."""
FENCE_FILE_MAX_BYTES = 1024 * 1024
"""Largest fence file loaded, in bytes: a fence holds at most MAX_ITEMS items too
(about 350 kB at the longest), so 1 MiB leaves three times that."""


class MissionStore:
    """Load and save the mission at ``path`` (None: keep it in memory only).

    ``check`` and ``what`` make it the store of another plan type: the fence's is
    ``MissionStore(path, check_fence, "fence", FENCE_FILE_MAX_BYTES)``; a file larger
    than ``max_bytes`` is damaged (set aside without being read whole).
    """

    def __init__(
        self,
        path: Path | None,
        check: Callable[[list[MissionItem]], None] = check_mission,
        what: str = "mission",
        max_bytes: int = MISSION_FILE_MAX_BYTES,
    ) -> None:
        self.path = path
        self.check = check
        self.what = what
        self.max_bytes = max_bytes
        self.load_warning: str | None = None

    def load(self) -> list[MissionItem]:
        """The stored items, or [] (with :attr:`load_warning` set if the file was bad).

        Never raises for what is on disk: a file that cannot be read, decoded or checked
        is set aside as ``<name>.corrupt`` and the load is that of no file.
        """
        if self.path is None:
            return []
        remove_stale_temps(self.path)  # left by a kill -9 mid-save
        try:
            data = read_state_bytes(self.path, self.max_bytes)
            if data is None:  # no file: no mission yet
                return []
            items = _parse(decode_state_json(data))
            self.check(items)
        # OverflowError: an integer too large for a float where a float belongs.
        except (
            DamagedStateError,
            ValueError,
            TypeError,
            KeyError,
            OverflowError,
            MissionItemError,
        ) as err:
            self.load_warning = f"{self.path}: {err}; no {self.what}, {set_aside(self.path)}"
            return []
        return items

    def save(self, items: list[MissionItem]) -> None:
        """Replace the stored items with ``items`` (raises OSError if it cannot)."""
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        doc = {"version": STORE_VERSION, "items": [_row(item) for item in items]}
        write_text_atomic(self.path, json.dumps(doc, indent=1) + "\n")


def _row(item: MissionItem) -> dict[str, Any]:
    row = asdict(item)
    for name in _FLOAT_FIELDS:
        if math.isnan(row[name]):
            row[name] = None
    return row


def _parse(doc: object) -> list[MissionItem]:
    """The items of a decoded mission file (raises ValueError, TypeError or KeyError if
    it is not one; nesting is bounded by :func:`decode_state_json`)."""
    if not isinstance(doc, dict) or doc.get("version") != STORE_VERSION:
        raise FormatError(f"not a version {STORE_VERSION} mission file")
    names = {f.name for f in fields(MissionItem)}
    items = []
    for row in doc["items"]:
        if set(row) != names:
            raise FormatError(f"item fields {sorted(row)} are not {sorted(names)}")
        values: dict[str, Any] = {
            k: (math.nan if v is None and k in _FLOAT_FIELDS else v) for k, v in row.items()
        }
        for k in names - set(_FLOAT_FIELDS):
            if not isinstance(values[k], int):
                raise FormatError(f"item field {k} = {values[k]!r}, want an integer")
        items.append(MissionItem(**{k: values[k] for k in names}))
    return items
