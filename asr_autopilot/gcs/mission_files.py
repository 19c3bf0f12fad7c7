"""Mission files: QGroundControl ``.plan`` (JSON) and ``QGC WPL 110`` text, by extension.

* ``.plan``: QGroundControl's plan file (fileType "Plan", mission version 2). Only
  ``SimpleItem`` items are read; a ``ComplexItem`` (survey, corridor scan, ...) is
  refused. ``plannedHomePosition`` is not an item: it is returned beside the items. A
  DO_JUMP's param1 is a *doJumpId* in the file and a *seq* in a :class:`MissionItem`;
  both directions are converted (written files number items ``doJumpId = seq + 1``, as
  QGroundControl does). The file has no ``current`` field: items read from it have
  ``current = 0``.
* ``.waypoints``, ``.txt``, ``.wpl``: ``QGC WPL 110``, the tab-separated text MAVProxy and
  Mission Planner write, one item a line: ``seq current frame command p1 p2 p3 p4 x y z
  autocontinue``. Items are kept exactly as in the file (ArduPilot's tools put the home
  position in item 0; the vehicle decides what item 0 means).

x and y are degrees in the global frames, metres in the local ones (``MissionItem``
holds them as MISSION_ITEM_INT's integers, degrees * 1e7 and metres * 1e4), and raw
numbers in MAV_FRAME_MISSION. Reading converts as MAVProxy (``int(wp.x*1.0e7)`` in
``wp_to_mission_item_int``) and QGroundControl (``param5() * 1e7`` passed to an
``int32_t`` in ``PlanManager::_handleMissionRequest``) convert on upload: multiply in
double precision and truncate toward zero, so a file gives the vehicle the same
integers whichever of the three uploads it. Writing stores, for each integer, the double
nearest n / 1e7 that this conversion turns back into n (n / 1e7 itself or a neighbour
one or two ulps away from zero), so ``read(write(items)) == items`` to the integer. NaN,
or null in a .plan, in x or y is INT32_MAX, MAVLink's "unset" integer, and back.

Which values are scaled follows the frame, as the MAVLink spec defines MISSION_ITEM_INT's
x and y (global: deg * 1e7, local: m * 1e4, MAV_FRAME_MISSION: not positions). The two
tools differ from it at the edges: QGroundControl scales every frame but MISSION by 1e7
(local frames too), MAVProxy scales by the command (``has_location``) whatever the
frame. For positions in global frames, what missions hold, all three agree.

Every malformed file raises :class:`MissionFileError`, naming the file, the line (WPL) or
the item index (.plan) and the problem.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from decimal import Decimal
from pathlib import Path
from typing import Any

from asr_autopilot.errors import AsrError, FormatError
from asr_autopilot.mavlink_numbers import MavAutopilot, MavType, MissionCommand, MissionType
from asr_autopilot.mission.items import MissionItem

WPL_HEADER = "QGC WPL 110"
PLAN_SUFFIXES = frozenset({".plan"})
WPL_SUFFIXES = frozenset({".waypoints", ".txt", ".wpl"})

INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1
"""MISSION_ITEM_INT's "unset" x or y (the MAVLink spec: NaN or INT32_MAX for defaults)."""

#: MAV_FRAME values whose x, y are latitude, longitude (deg * 1e7 in MISSION_ITEM_INT).
GLOBAL_POSITION_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
#: MAV_FRAME values whose x, y are metres (m * 1e4 in MISSION_ITEM_INT).
LOCAL_POSITION_FRAMES = frozenset({1, 4, 7, 8, 9, 12, 20, 21})

# What QGroundControl writes around the items (PlanMasterController / MissionController).
PLAN_FILE_VERSION = 1
PLAN_MISSION_VERSION = 2
PLAN_FENCE_VERSION = 2
PLAN_RALLY_VERSION = 2
PLAN_GROUND_STATION = "asr-mission"
"""firmwareType: what asr-autopilot's HEARTBEAT says (no home item sent before the mission)."""
PLAN_CRUISE_SPEED_M_S = 0.2
"""cruiseSpeed and hoverSpeed: QGroundControl's planning speeds (config/asr.toml's cruise)."""
QGC_ALTITUDE_MODE_MIXED = 0
"""globalPlanAltitudeMode: every item keeps its own frame."""


class MissionFileError(AsrError, ValueError):
    """A mission file that cannot be read or written: the file, where in it, what is wrong."""

    def __init__(self, file: str, where: str | None, problem: str) -> None:
        self.file = file
        self.where = where
        """``"line 4"`` (WPL), ``"items[2]"`` (.plan), or None for the whole file."""
        self.problem = problem
        super().__init__(f"{file}: {problem}" if where is None else f"{file}: {where}: {problem}")


@dataclass(frozen=True)
class HomePosition:
    """A .plan's plannedHomePosition."""

    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True)
class MissionFile:
    """What a mission file holds: the items (seq 0, 1, ...) and, in a .plan, the home."""

    items: list[MissionItem] = field(default_factory=list)
    home: HomePosition | None = None


# ----------------------------------------------------------------- by extension


def file_format(path: str | Path) -> str:
    """``"plan"`` or ``"wpl"`` from the file's extension, else MissionFileError."""
    suffix = Path(path).suffix.lower()
    if suffix in PLAN_SUFFIXES:
        return "plan"
    if suffix in WPL_SUFFIXES:
        return "wpl"
    known = ", ".join(sorted(PLAN_SUFFIXES | WPL_SUFFIXES))
    raise MissionFileError(
        str(path), None, f"unknown mission file type {suffix or '(no extension)'!r} (want {known})"
    )


def read_mission(path: str | Path) -> MissionFile:
    """The mission in ``path``, a .plan or a QGC WPL 110 file by its extension."""
    kind = file_format(path)
    name = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")
    except OSError as err:
        raise MissionFileError(name, None, f"cannot read: {err.strerror or err}") from None
    except UnicodeDecodeError as err:
        raise MissionFileError(name, None, f"not UTF-8 text (byte {err.start})") from None
    if kind == "plan":
        return parse_plan(text, name)
    return MissionFile(parse_wpl(text, name))


def write_mission(
    path: str | Path, items: Sequence[MissionItem], home: HomePosition | None = None
) -> None:
    """Write ``items`` to ``path`` in the format its extension names (``home``: .plan only).

    The file is replaced whole (written beside it, then renamed), never left half-written.
    """
    kind = file_format(path)
    name = str(path)
    text = format_plan(items, home, name) if kind == "plan" else format_wpl(items, name)
    target = Path(path)
    partial = target.with_name(f".{target.name}.partial")
    try:
        partial.write_text(text, encoding="utf-8")
        os.replace(partial, target)
    except OSError as err:
        partial.unlink(missing_ok=True)
        raise MissionFileError(name, None, f"cannot write: {err.strerror or err}") from None


# -------------------------------------------------------- positions and numbers


def _scale(frame: int) -> float | None:
    """MISSION_ITEM_INT's factor for x, y in ``frame``; None where they are raw numbers."""
    if frame in GLOBAL_POSITION_FRAMES:
        return 1e7
    if frame in LOCAL_POSITION_FRAMES:
        return 1e4
    return None


def position_to_int(value: float, frame: int) -> int:
    """A file's x or y (deg, m, or a raw number) as MISSION_ITEM_INT's integer.

    Truncated toward zero after a double multiply, as MAVProxy and QGroundControl do;
    NaN is INT32_MAX. ValueError if the result is not an int32.
    """
    if math.isnan(value):
        return INT32_MAX
    scale = _scale(frame)
    scaled = value if scale is None else value * scale
    if not math.isfinite(scaled):
        raise FormatError(f"{value!r} is not a finite number")
    number = int(scaled)
    if not INT32_MIN <= number <= INT32_MAX:
        unit = {1e7: " deg", 1e4: " m"}.get(scale or 0.0, "")
        raise FormatError(f"{value!r}{unit} is out of range for MISSION_ITEM_INT")
    return number


def int_to_position(number: int, frame: int) -> float:
    """The double a file holds for MISSION_ITEM_INT's ``number``: what
    :func:`position_to_int` turns back into ``number`` (INT32_MAX is NaN)."""
    scale = _scale(frame)
    if scale is None:
        return float(number)
    if number == INT32_MAX:
        return math.nan
    value = number / scale
    away = math.copysign(math.inf, number)
    for _ in range(8):  # one or two steps in practice: the product is off by an ulp at most
        if int(value * scale) == number:
            return value
        value = math.nextafter(value, away)
    raise AssertionError(f"no double converts back to {number}")  # pragma: no cover


def _decimal_text(value: float) -> str:
    """The shortest text that reads back as ``value``, without an exponent (``1e-05`` is
    ``0.00001``), ``nan``/``inf`` as MAVProxy writes them."""
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    text = format(Decimal(repr(value)), "f")
    return text if "." in text else f"{text}.0"


# ------------------------------------------------------------------------ WPL

_WPL_COLUMNS = (
    "seq",
    "current",
    "frame",
    "command",
    "param1",
    "param2",
    "param3",
    "param4",
    "x",
    "y",
    "z",
    "autocontinue",
)
_WPL_INT_RANGES = {
    "seq": (0, 65535),
    "current": (0, 255),
    "frame": (0, 255),
    "command": (0, 65535),
    "autocontinue": (0, 255),
}


def parse_wpl(text: str, source: str = "<wpl>") -> list[MissionItem]:
    """The items of a QGC WPL 110 text, as pymavlink's ``MAVWPLoader.load`` reads it
    (``#`` comment lines and blank lines skipped, fields split on whitespace)."""
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise MissionFileError(source, "line 1", f"empty, want the header {WPL_HEADER!r}")
    header = lines[0].strip()
    if header != WPL_HEADER:
        if header.startswith("QGC WPL"):
            problem = f"{header!r} is not supported (only {WPL_HEADER!r})"
        else:
            problem = f"header {header[:40]!r} is not {WPL_HEADER!r}"
        raise MissionFileError(source, "line 1", problem)
    items: list[MissionItem] = []
    for number, line in enumerate(lines[1:], start=2):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        items.append(_wpl_item(stripped.split(), len(items), source, f"line {number}"))
    return items


def _wpl_item(values: list[str], index: int, source: str, where: str) -> MissionItem:
    if len(values) != len(_WPL_COLUMNS):
        raise MissionFileError(
            source,
            where,
            f"{len(values)} values, want {len(_WPL_COLUMNS)} ({' '.join(_WPL_COLUMNS)})",
        )
    row = dict(zip(_WPL_COLUMNS, values, strict=True))

    def integer(name: str) -> int:
        try:
            value = int(row[name])
        except ValueError:
            raise MissionFileError(
                source, where, f"{name} {row[name]!r} is not an integer"
            ) from None
        lo, hi = _WPL_INT_RANGES[name]
        if not lo <= value <= hi:
            raise MissionFileError(source, where, f"{name} {value} is outside {lo}..{hi}")
        return value

    def number(name: str) -> float:
        try:
            return float(row[name])
        except ValueError:
            raise MissionFileError(source, where, f"{name} {row[name]!r} is not a number") from None

    seq = integer("seq")
    if seq != index:
        raise MissionFileError(
            source, where, f"seq {seq}, want {index} (items are numbered 0, 1, 2, ... in order)"
        )
    frame = integer("frame")
    xy: list[int] = []
    for name in ("x", "y"):
        try:
            xy.append(position_to_int(number(name), frame))
        except ValueError as err:
            raise MissionFileError(source, where, f"{name} {err}") from None
    return MissionItem(
        seq=seq,
        frame=frame,
        command=integer("command"),
        current=integer("current"),
        autocontinue=integer("autocontinue"),
        param1=number("param1"),
        param2=number("param2"),
        param3=number("param3"),
        param4=number("param4"),
        x=xy[0],
        y=xy[1],
        z=number("z"),
        mission_type=MissionType.MISSION,
    )


def format_wpl(items: Sequence[MissionItem], source: str = "<wpl>") -> str:
    """``items`` as a QGC WPL 110 text, in the column order and tab separation of
    pymavlink's ``MAVWPLoader.save`` (numbers written in full, not ``%f``'s 6 decimals)."""
    _check_numbering(items, source)
    lines = [WPL_HEADER]
    for item in items:
        floats = (
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            int_to_position(item.x, item.frame),
            int_to_position(item.y, item.frame),
            item.z,
        )
        fields = [str(item.seq), str(item.current), str(item.frame), str(item.command)]
        fields += [_decimal_text(value) for value in floats]
        fields.append(str(item.autocontinue))
        lines.append("\t".join(fields))
    return "\n".join(lines) + "\n"


def _check_numbering(items: Sequence[MissionItem], source: str) -> None:
    for index, item in enumerate(items):
        if item.seq != index:
            raise MissionFileError(source, f"item {index}", f"seq {item.seq}, want {index}")


# ----------------------------------------------------------------------- .plan


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _whole(value: Any) -> int | None:
    """``value`` as an int if it is a JSON number with no fraction, else None."""
    if not _is_number(value):
        return None
    if isinstance(value, float) and not value.is_integer():
        return None
    return int(value)


def _no_constant(name: str) -> float:
    raise FormatError(f"{name} is not JSON (write null for NaN)")


def parse_plan(text: str, source: str = "<plan>") -> MissionFile:
    """The items and planned home position of a QGroundControl .plan text."""
    try:
        root = json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as err:
        raise MissionFileError(
            source, f"line {err.lineno} column {err.colno}", f"not valid JSON: {err.msg}"
        ) from None
    except ValueError as err:
        raise MissionFileError(source, None, str(err)) from None
    if not isinstance(root, dict):
        raise MissionFileError(source, None, "not a plan: the top level is not a JSON object")
    if root.get("fileType") != "Plan":
        raise MissionFileError(
            source, "fileType", f"{root.get('fileType')!r} is not 'Plan' (not a QGC plan file)"
        )
    if root.get("version") != PLAN_FILE_VERSION:
        raise MissionFileError(
            source, "version", f"{root.get('version')!r}, want {PLAN_FILE_VERSION}"
        )
    mission = root.get("mission")
    if not isinstance(mission, dict):
        raise MissionFileError(source, "mission", "missing, or not an object")
    if mission.get("version") != PLAN_MISSION_VERSION:
        raise MissionFileError(
            source,
            "mission.version",
            f"{mission.get('version')!r}, want {PLAN_MISSION_VERSION} (QGroundControl 3.3 on)",
        )
    home = _plan_home(mission.get("plannedHomePosition"), source)
    raw_items = mission.get("items")
    if not isinstance(raw_items, list):
        raise MissionFileError(source, "mission.items", "missing, or not a list")
    jump_ids: dict[int, int] = {}
    items: list[MissionItem] = []
    for index, raw in enumerate(raw_items):
        where = f"items[{index}]"
        item, jump_id = _plan_item(raw, index, source, where)
        if jump_id is not None:
            if jump_id in jump_ids:
                raise MissionFileError(
                    source, where, f"doJumpId {jump_id} is also items[{jump_ids[jump_id]}]'s"
                )
            jump_ids[jump_id] = index
        items.append(item)
    return MissionFile([_resolve_jump(item, jump_ids, source) for item in items], home)


def _plan_home(raw: Any, source: str) -> HomePosition:
    where = "mission.plannedHomePosition"
    if raw is None:
        raise MissionFileError(source, where, "missing (want [lat_deg, lon_deg, alt_m])")
    if not (isinstance(raw, list) and len(raw) == 3 and all(_is_number(v) for v in raw)):
        raise MissionFileError(source, where, f"{raw!r} is not [lat_deg, lon_deg, alt_m]")
    return HomePosition(float(raw[0]), float(raw[1]), float(raw[2]))


def _plan_item(raw: Any, index: int, source: str, where: str) -> tuple[MissionItem, int | None]:
    def fail(problem: str) -> MissionFileError:
        return MissionFileError(source, where, problem)

    if not isinstance(raw, dict):
        raise fail("not an object")
    kind = raw.get("type")
    if kind == "ComplexItem":
        complex_type = raw.get("complexItemType", "?")
        raise fail(
            f"ComplexItem {complex_type!r} is not supported: only SimpleItem items can be "
            "read (upload the plan from QGroundControl, which expands it into waypoints)"
        )
    if kind != "SimpleItem":
        raise fail(f"unknown item type {kind!r} (want SimpleItem)")

    def whole(key: str, lo: int, hi: int) -> int:
        if key not in raw:
            raise fail(f"{key} missing")
        value = _whole(raw[key])
        if value is None:
            raise fail(f"{key} {raw[key]!r} is not a whole number")
        if not lo <= value <= hi:
            raise fail(f"{key} {value} is outside {lo}..{hi}")
        return value

    command = whole("command", 0, 65535)
    frame = whole("frame", 0, 255)
    auto = raw.get("autoContinue")
    if not isinstance(auto, bool):
        raise fail(f"autoContinue {auto!r} is not true or false")
    jump_id = whole("doJumpId", 0, 2**31 - 1) if "doJumpId" in raw else None
    params = raw.get("params")
    if not (isinstance(params, list) and len(params) == 7):
        raise fail(f"params {params!r} is not a list of 7 numbers or nulls")
    values: list[float] = []
    for i, value in enumerate(params):
        if value is None:
            values.append(math.nan)
        elif _is_number(value):
            values.append(float(value))
        else:
            raise fail(f"params[{i}] {value!r} is not a number or null")
    xy: list[int] = []
    for i in (4, 5):
        try:
            xy.append(position_to_int(values[i], frame))
        except ValueError as err:
            raise fail(f"params[{i}] {err}") from None
    item = MissionItem(
        seq=index,
        frame=frame,
        command=command,
        current=0,
        autocontinue=int(auto),
        param1=values[0],
        param2=values[1],
        param3=values[2],
        param4=values[3],
        x=xy[0],
        y=xy[1],
        z=values[6],
        mission_type=MissionType.MISSION,
    )
    return item, jump_id


def _resolve_jump(item: MissionItem, jump_ids: dict[int, int], source: str) -> MissionItem:
    """A DO_JUMP's param1 from the target's doJumpId to its seq."""
    if item.command != MissionCommand.DO_JUMP:
        return item
    where = f"items[{item.seq}]"
    target = item.param1
    if not (math.isfinite(target) and target.is_integer()):
        raise MissionFileError(source, where, f"DO_JUMP param1 {target!r} is not a doJumpId")
    seq = jump_ids.get(int(target))
    if seq is None:
        raise MissionFileError(
            source, where, f"DO_JUMP target doJumpId {int(target)} is no item's doJumpId"
        )
    return replace(item, param1=float(seq))


def _json_number(value: float, where: str, source: str) -> float | int | None:
    """A float as QGroundControl writes it: null for NaN, integral values without ``.0``."""
    if math.isnan(value):
        return None
    if math.isinf(value):
        raise MissionFileError(source, where, f"{value} cannot be written to JSON")
    if value.is_integer() and abs(value) < 2**53:
        return int(value)
    return value


def format_plan(
    items: Sequence[MissionItem], home: HomePosition | None = None, source: str = "<plan>"
) -> str:
    """``items`` as a QGroundControl .plan text (``home``: the planned home position;
    by default the first item with a global position, at altitude 0)."""
    _check_numbering(items, source)
    count = len(items)
    plan_items: list[dict[str, Any]] = []
    for item in items:
        where = f"item {item.seq}"
        param1 = item.param1
        if item.command == MissionCommand.DO_JUMP:
            if not (param1.is_integer() and 0 <= param1 < count):
                raise MissionFileError(
                    source, where, f"DO_JUMP target {param1!r} is not a seq of the mission"
                )
            param1 = param1 + 1  # the target's doJumpId
        values = (
            param1,
            item.param2,
            item.param3,
            item.param4,
            int_to_position(item.x, item.frame),
            int_to_position(item.y, item.frame),
            item.z,
        )
        params = [_json_number(value, where, source) for value in values]
        plan_items.append(
            {
                "autoContinue": bool(item.autocontinue),
                "command": item.command,
                "doJumpId": item.seq + 1,
                "frame": item.frame,
                "params": params,
                "type": "SimpleItem",
            }
        )
    where_home = home or _default_home(items)
    plan = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": PLAN_FENCE_VERSION},
        "groundStation": PLAN_GROUND_STATION,
        "mission": {
            "cruiseSpeed": PLAN_CRUISE_SPEED_M_S,
            "firmwareType": MavAutopilot.GENERIC,
            "globalPlanAltitudeMode": QGC_ALTITUDE_MODE_MIXED,
            "hoverSpeed": PLAN_CRUISE_SPEED_M_S,
            "items": plan_items,
            "plannedHomePosition": [
                _json_number(where_home.lat_deg, "home", source),
                _json_number(where_home.lon_deg, "home", source),
                _json_number(where_home.alt_m, "home", source),
            ],
            "vehicleType": MavType.SUBMARINE,
            "version": PLAN_MISSION_VERSION,
        },
        "rallyPoints": {"points": [], "version": PLAN_RALLY_VERSION},
        "version": PLAN_FILE_VERSION,
    }
    return json.dumps(plan, indent=4, sort_keys=True, allow_nan=False) + "\n"


def _default_home(items: Sequence[MissionItem]) -> HomePosition:
    for item in items:
        unset = INT32_MAX in (item.x, item.y) or (item.x, item.y) == (0, 0)
        if item.frame in GLOBAL_POSITION_FRAMES and not unset:
            return HomePosition(
                int_to_position(item.x, item.frame), int_to_position(item.y, item.frame), 0.0
            )
    return HomePosition(0.0, 0.0, 0.0)
