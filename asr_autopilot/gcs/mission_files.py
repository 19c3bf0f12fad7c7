"""Mission files: QGroundControl ``.plan`` (JSON) and ``QGC WPL 110`` text, by extension.

* ``.plan``: QGroundControl's plan file (fileType "Plan", mission version 2).
  ``SimpleItem`` items are read as they are. A ``ComplexItem`` whose
  ``TransectStyleComplexItem.Items`` holds the items QGroundControl flies for it (a
  ``survey`` or a ``CorridorScan``: ``TransectStyleComplexItem::_save`` writes every
  item of ``appendMissionItems`` there with ``MissionItem::save``, the SimpleItem form)
  is expanded into those items, in order, where it stands; one that holds none (a
  ``StructureScan``, whose ``save`` writes only its polygon and layers, an old survey
  of version 2 or 3, a landing pattern) is refused: QGroundControl builds its items
  only when it uploads. ``plannedHomePosition`` is not an item: it is returned beside
  the items. A DO_JUMP's param1 is a *doJumpId* in the file and a *seq* in a
  :class:`MissionItem`; both directions are converted (written files number items
  ``doJumpId = seq + 1``, as QGroundControl does; the items of a complex item keep
  theirs). The file has no ``current`` field: items read from it have ``current = 0``.
* ``geoFence`` (version 2; QGroundControl ignores older ones, and so does this) holds
  ``polygons`` (``{"inclusion": bool, "polygon": [[lat, lon], ...], "version": 1}``,
  QGCFencePolygon + QGCMapPolygon) and ``circles`` (``{"circle": {"center": [lat,
  lon], "radius": m}, "inclusion": bool, "version": 1}``, QGCFenceCircle +
  QGCMapCircle), and may hold ``breachReturn`` ([lat, lon, alt]). They are read into
  the fence items QGroundControl's GeoFenceManager::sendToVehicle uploads, in its order:
  every polygon's vertices (NAV_FENCE_POLYGON_VERTEX_INCLUSION / _EXCLUSION, param1 the
  vertex count), then the circles (NAV_FENCE_CIRCLE_INCLUSION / _EXCLUSION, param1 the
  radius), then the return point (NAV_FENCE_RETURN_POINT), in MAV_FRAME_GLOBAL (the
  return point in GLOBAL_RELATIVE_ALT), autocontinue 0. :attr:`MissionFile.fence`
  holds them; writing a plan puts a fence back into ``geoFence``.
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
x and y (global: deg * 1e7, local: m * 1e4, MAV_FRAME_MISSION: not positions; the table
is :mod:`asr_autopilot.mission.wire`'s, and a frame MAVLink does not define is kept as a
raw number). The two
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
from asr_autopilot.mavlink_numbers import (
    FenceCommand,
    MavAutopilot,
    MavFrame,
    MavType,
    MissionCommand,
    MissionType,
)
from asr_autopilot.mission.fence import Circle, Fence, Polygon
from asr_autopilot.mission.items import MissionItem, MissionItemError
from asr_autopilot.mission.wire import (
    UnknownFrameError,
    is_global,
    is_local,
    xy_scale,
    xy_to_int_truncated,
    xy_unit,
)

WPL_HEADER = "QGC WPL 110"
PLAN_SUFFIXES = frozenset({".plan"})
WPL_SUFFIXES = frozenset({".waypoints", ".txt", ".wpl"})

INT32_MIN = -(2**31)
INT32_MAX = 2**31 - 1
"""MISSION_ITEM_INT's "unset" x or y (the MAVLink spec: NaN or INT32_MAX for defaults)."""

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
    """What a mission file holds: the items (seq 0, 1, ...) and, in a .plan, the home
    and the fence."""

    items: list[MissionItem] = field(default_factory=list)
    home: HomePosition | None = None
    fence: list[MissionItem] = field(default_factory=list)
    """The fence items (MAV_MISSION_TYPE_FENCE, seq 0, 1, ...); [] if there is none."""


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
    path: str | Path,
    items: Sequence[MissionItem],
    home: HomePosition | None = None,
    fence: Sequence[MissionItem] = (),
) -> None:
    """Write ``items`` to ``path`` in the format its extension names (``home`` and
    ``fence``: .plan only; a fence cannot be written to a WPL file).

    The file is replaced whole (written beside it, then renamed), never left half-written.
    """
    kind = file_format(path)
    name = str(path)
    if kind == "plan":
        text = format_plan(items, home, name, fence)
    elif fence:
        raise MissionFileError(name, None, "a QGC WPL file cannot hold a fence (write a .plan)")
    else:
        text = format_wpl(items, name)
    target = Path(path)
    partial = target.with_name(f".{target.name}.partial")
    try:
        partial.write_text(text, encoding="utf-8")
        os.replace(partial, target)
    except OSError as err:
        partial.unlink(missing_ok=True)
        raise MissionFileError(name, None, f"cannot write: {err.strerror or err}") from None


# -------------------------------------------------------- positions and numbers


def _is_position(frame: int) -> bool:
    """x, y in ``frame`` are scaled positions (:mod:`asr_autopilot.mission.wire`: global or
    local); in MAV_FRAME_MISSION, or a frame MAVLink does not define, the file holds the
    integer's own number."""
    return is_global(frame) or is_local(frame)


def position_to_int(value: float, frame: int) -> int:
    """A file's x or y (deg, m, or a raw number) as MISSION_ITEM_INT's integer.

    Truncated toward zero after a double multiply, as MAVProxy and QGroundControl do
    (:func:`~asr_autopilot.mission.wire.xy_to_int_truncated`); NaN is INT32_MAX; a frame
    MAVLink does not define keeps the number unscaled. FormatError if the result is not
    an int32.
    """
    if math.isnan(value):
        return INT32_MAX
    try:
        number = xy_to_int_truncated(value, frame)
    except UnknownFrameError:
        number = _raw_int(value)
    if not INT32_MIN <= number <= INT32_MAX:
        unit = f" {xy_unit(frame)}" if _is_position(frame) else ""
        raise FormatError(f"{value!r}{unit} is out of range for MISSION_ITEM_INT")
    return number


def _raw_int(value: float) -> int:
    if not math.isfinite(value):
        raise FormatError(f"{value!r} is not a finite number")
    return int(value)


def int_to_position(number: int, frame: int) -> float:
    """The double a file holds for MISSION_ITEM_INT's ``number``: what
    :func:`position_to_int` turns back into ``number`` (INT32_MAX is NaN)."""
    if not _is_position(frame):
        return float(number)
    if number == INT32_MAX:
        return math.nan
    scale = xy_scale(frame)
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
    wheres: list[str] = []
    for index, raw in enumerate(raw_items):
        for where, simple in _simple_items(raw, source, f"items[{index}]"):
            item, jump_id = _plan_item(simple, len(items), source, where)
            if jump_id is not None:
                if jump_id in jump_ids:
                    raise MissionFileError(
                        source, where, f"doJumpId {jump_id} is also {wheres[jump_ids[jump_id]]}'s"
                    )
                jump_ids[jump_id] = len(items)
            items.append(item)
            wheres.append(where)
    resolved = [_resolve_jump(item, jump_ids, source, wheres) for item in items]
    fence = _plan_fence(root.get("geoFence"), source)
    return MissionFile(resolved, home, fence)


def _simple_items(raw: Any, source: str, where: str) -> list[tuple[str, Any]]:
    """(where, SimpleItem object) of one entry of mission.items: itself, or the items a
    ComplexItem holds in TransectStyleComplexItem.Items (it is refused if it holds none)."""
    if not (isinstance(raw, dict) and raw.get("type") == "ComplexItem"):
        return [(where, raw)]
    complex_type = raw.get("complexItemType", "?")
    transect = raw.get("TransectStyleComplexItem")
    inner = transect.get("Items") if isinstance(transect, dict) else None
    if not isinstance(inner, list):
        raise MissionFileError(
            source,
            where,
            f"ComplexItem {complex_type!r} holds no mission items (no "
            "TransectStyleComplexItem.Items: QGroundControl builds them only when it "
            "uploads); upload the plan from QGroundControl, or save it from QGroundControl "
            "3.5 or later if it is an old survey",
        )
    inside = f"{where}.TransectStyleComplexItem.Items"
    for k, simple in enumerate(inner):
        if not (isinstance(simple, dict) and simple.get("type") == "SimpleItem"):
            raise MissionFileError(source, f"{inside}[{k}]", "not a SimpleItem object")
    return [(f"{inside}[{k}]", simple) for k, simple in enumerate(inner)]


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
    if kind != "SimpleItem":
        raise fail(f"unknown item type {kind!r} (want SimpleItem or ComplexItem)")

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


def _resolve_jump(
    item: MissionItem, jump_ids: dict[int, int], source: str, wheres: list[str]
) -> MissionItem:
    """A DO_JUMP's param1 from the target's doJumpId to its seq."""
    if item.command != MissionCommand.DO_JUMP:
        return item
    where = wheres[item.seq]
    target = item.param1
    if not (math.isfinite(target) and target.is_integer()):
        raise MissionFileError(source, where, f"DO_JUMP param1 {target!r} is not a doJumpId")
    seq = jump_ids.get(int(target))
    if seq is None:
        raise MissionFileError(
            source, where, f"DO_JUMP target doJumpId {int(target)} is no item's doJumpId"
        )
    return replace(item, param1=float(seq))


# ------------------------------------------------------------------ geoFence

PLAN_FENCE_ZONE_VERSION = 1
"""The version of each polygon and circle in geoFence (QGCFencePolygon, QGCFenceCircle)."""


def _plan_fence(raw: Any, source: str) -> list[MissionItem]:
    """The fence items of a plan's geoFence (None: no geoFence)."""
    if raw is None:
        return []
    if not isinstance(raw, dict):
        raise MissionFileError(source, "geoFence", "not an object")
    version = raw.get("version")
    if version is None or version == 1:
        return []  # as GeoFenceController::load: "We just ignore old version 1 or prior data"
    if version != PLAN_FENCE_VERSION:
        raise MissionFileError(
            source, "geoFence.version", f"{version!r}, want {PLAN_FENCE_VERSION}"
        )
    reader = _FenceReader(source)
    for key in ("polygons", "circles"):
        zones = raw.get(key)
        if not isinstance(zones, list):
            raise MissionFileError(source, f"geoFence.{key}", "missing, or not a list")
        for i, zone in enumerate(zones):
            where = f"geoFence.{key}[{i}]"
            if key == "polygons":
                reader.polygon(zone, where)
            else:
                reader.circle(zone, where)
    if raw.get("breachReturn") is not None:
        reader.breach_return(raw["breachReturn"], "geoFence.breachReturn")
    try:
        Fence.from_items(reader.items)
    except MissionItemError as err:
        raise MissionFileError(source, reader.wheres[err.seq], err.problem) from None
    return reader.items


class _FenceReader:
    """The fence items of geoFence's zones, in GeoFenceManager::sendToVehicle's order."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.items: list[MissionItem] = []
        self.wheres: list[str] = []
        """Where in the file each item comes from."""

    def polygon(self, raw: Any, where: str) -> None:
        inclusion = _fence_zone(raw, self.source, where, required_version=True)
        points = raw.get("polygon")
        if not (isinstance(points, list) and all(_is_coordinate(v) for v in points)):
            raise MissionFileError(self.source, where, "polygon is not a list of [lat, lon]")
        if len(points) < 3:
            raise MissionFileError(self.source, where, f"{len(points)} vertices, want at least 3")
        command = (
            FenceCommand.NAV_FENCE_POLYGON_VERTEX_INCLUSION
            if inclusion
            else FenceCommand.NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        )
        for k, point in enumerate(points):
            self._add(f"{where}.polygon[{k}]", command, float(len(points)), point)

    def circle(self, raw: Any, where: str) -> None:
        inclusion = _fence_zone(raw, self.source, where, required_version=False)
        shape = raw.get("circle")
        center = shape.get("center") if isinstance(shape, dict) else None
        radius = shape.get("radius") if isinstance(shape, dict) else None
        if not (_is_coordinate(center) and _is_number(radius)):
            raise MissionFileError(
                self.source, where, 'circle is not {"center": [lat, lon], "radius": m}'
            )
        command = (
            FenceCommand.NAV_FENCE_CIRCLE_INCLUSION
            if inclusion
            else FenceCommand.NAV_FENCE_CIRCLE_EXCLUSION
        )
        assert isinstance(center, list) and radius is not None
        self._add(where, command, float(radius), center)

    def breach_return(self, raw: Any, where: str) -> None:
        if not (_is_coordinate(raw) and len(raw) == 3):
            raise MissionFileError(self.source, where, "not [lat, lon, alt]")
        self._add(
            where,
            FenceCommand.NAV_FENCE_RETURN_POINT,
            0.0,
            raw,
            frame=MavFrame.GLOBAL_RELATIVE_ALT,
            z=float(raw[2]),
        )

    def _add(
        self,
        where: str,
        command: int,
        param1: float,
        lat_lon: list[float],
        frame: int = MavFrame.GLOBAL,
        z: float = 0.0,
    ) -> None:
        try:
            x, y = (position_to_int(float(v), frame) for v in lat_lon[:2])
        except ValueError as err:
            raise MissionFileError(self.source, where, str(err)) from None
        self.items.append(
            MissionItem(
                seq=len(self.items),
                frame=int(frame),
                command=int(command),
                autocontinue=0,
                param1=param1,
                x=x,
                y=y,
                z=z,
                mission_type=MissionType.FENCE,
            )
        )
        self.wheres.append(where)


def _fence_zone(raw: Any, source: str, where: str, required_version: bool) -> bool:
    """A polygon's or circle's ``inclusion`` (its object and version checked)."""
    if not isinstance(raw, dict):
        raise MissionFileError(source, where, "not an object")
    version = raw.get("version")
    # QGCFencePolygon requires version 1; QGCFenceCircle wrote none before it did.
    if version != PLAN_FENCE_ZONE_VERSION and (required_version or version is not None):
        raise MissionFileError(
            source, where, f"version {version!r}, want {PLAN_FENCE_ZONE_VERSION}"
        )
    inclusion = raw.get("inclusion")
    if not isinstance(inclusion, bool):
        raise MissionFileError(source, where, f"inclusion {inclusion!r} is not true or false")
    return inclusion


def _is_coordinate(value: Any) -> bool:
    """[lat, lon] or [lat, lon, alt], as JsonHelper::loadGeoCoordinate reads them."""
    return isinstance(value, list) and len(value) in (2, 3) and all(_is_number(v) for v in value)


def _geofence_json(fence: Sequence[MissionItem], source: str) -> dict[str, Any]:
    """A plan's geoFence for ``fence`` (checked first; inclusion groups other than 0 have
    no place in the format and are refused)."""
    try:
        parsed = Fence.from_items(list(fence))
    except MissionItemError as err:
        raise MissionFileError(source, f"fence item {err.seq}", err.problem) from None
    polygons: list[dict[str, Any]] = []
    circles: list[dict[str, Any]] = []

    def lat_lon(item: MissionItem) -> list[float | int | None]:
        where = f"fence item {item.seq}"
        return [
            _json_number(int_to_position(item.x, item.frame), where, source),
            _json_number(int_to_position(item.y, item.frame), where, source),
        ]

    for zone in parsed.zones:
        if zone.group != 0:
            raise MissionFileError(
                source,
                f"fence item {zone.seq}",
                f"inclusion group {zone.group}: a .plan has no inclusion groups",
            )
        if isinstance(zone, Polygon):
            vertices = fence[zone.seq : zone.seq + len(zone.vertices_deg)]
            polygons.append(
                {
                    "inclusion": zone.inclusion,
                    "polygon": [lat_lon(v) for v in vertices],
                    "version": PLAN_FENCE_ZONE_VERSION,
                }
            )
        else:
            assert isinstance(zone, Circle)
            item = fence[zone.seq]
            radius = _json_number(item.param1, f"fence item {item.seq}", source)
            circles.append(
                {
                    "circle": {"center": lat_lon(item), "radius": radius},
                    "inclusion": zone.inclusion,
                    "version": PLAN_FENCE_ZONE_VERSION,
                }
            )
    out: dict[str, Any] = {"circles": circles, "polygons": polygons, "version": PLAN_FENCE_VERSION}
    for item in fence:
        if item.command == FenceCommand.NAV_FENCE_RETURN_POINT:
            where = f"fence item {item.seq}"
            out["breachReturn"] = [*lat_lon(item), _json_number(item.z, where, source)]
    return out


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
    items: Sequence[MissionItem],
    home: HomePosition | None = None,
    source: str = "<plan>",
    fence: Sequence[MissionItem] = (),
) -> str:
    """``items`` as a QGroundControl .plan text (``home``: the planned home position;
    by default the first item with a global position, at altitude 0; ``fence``: the
    fence items, written as geoFence's polygons, circles and breachReturn)."""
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
        "geoFence": _geofence_json(fence, source),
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
        if is_global(item.frame) and not unset:
            return HomePosition(
                int_to_position(item.x, item.frame), int_to_position(item.y, item.frame), 0.0
            )
    return HomePosition(0.0, 0.0, 0.0)
