"""Mission items as the MAVLink mission protocol carries them, and their checks.

A :class:`MissionItem` holds exactly the fields of MISSION_ITEM_INT (x, y as the
integers the message carries, scaled as :mod:`asr_autopilot.mission.wire` says for the
item's frame: degrees * 1e7 in the global frames, metres * 1e4 in the local ones), so an
upload and a download round-trip exact to the integer. The numeric values of the MAVLink
enums come from :mod:`asr_autopilot.mavlink_numbers`.

:func:`check_item` says what is wrong with an item as the MAV_MISSION_RESULT a vehicle
answers it with, and a sentence for the STATUSTEXT.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

from asr_autopilot.errors import AsrError
from asr_autopilot.mavlink_numbers import MavFrame, MissionCommand, MissionResult, MissionType
from asr_autopilot.mission.wire import LAT_LIMIT_E7, LON_LIMIT_E7, e7_to_deg, is_global

#: The frames a mission item may use: global ones whose altitude is above mean sea level
#: or home, LOCAL_NED (about home), and MISSION for the items without a position. Others
#: (terrain altitude, ENU, body frames) are refused with MAV_MISSION_UNSUPPORTED_FRAME.
MISSION_FRAMES = frozenset(
    {
        MavFrame.GLOBAL,
        MavFrame.LOCAL_NED,
        MavFrame.MISSION,
        MavFrame.GLOBAL_RELATIVE_ALT,
        MavFrame.GLOBAL_INT,
        MavFrame.GLOBAL_RELATIVE_ALT_INT,
    }
)
#: Frames whose z is altitude above mean sea level (not above home): a home item uses one.
ABSOLUTE_ALT_FRAMES = frozenset({MavFrame.GLOBAL, MavFrame.GLOBAL_INT})


#: Commands that move the robot (they need a position frame, except RTL and DELAY).
NAV_COMMANDS = frozenset(
    {
        MissionCommand.NAV_WAYPOINT,
        MissionCommand.NAV_LOITER_TIME,
        MissionCommand.NAV_RETURN_TO_LAUNCH,
        MissionCommand.NAV_DELAY,
    }
)
#: Commands that take a position.
POSITION_COMMANDS = frozenset({MissionCommand.NAV_WAYPOINT, MissionCommand.NAV_LOITER_TIME})


#: Most items a mission may hold (the store and the executor are sized by it).
MAX_ITEMS = 1000
#: Range of MISSION_ITEM_INT's x and y.
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
#: Largest DO_JUMP repeat count accepted (bounded repeats).
MAX_JUMP_REPEATS = 1000
#: Slowest and fastest cruise speed DO_CHANGE_SPEED may set, m/s.
SPEED_RANGE_M_S = (0.01, 2.0)
#: Longest hold, loiter or delay accepted, s (a day).
MAX_HOLD_S = 86400.0


class MissionItemError(AsrError, ValueError):
    """An item the vehicle refuses, with the MAV_MISSION_RESULT that says why.

    ``note``: a second line for the operator (a STATUSTEXT holds 50 characters), e.g.
    which setting a limit comes from; empty: none.
    """

    def __init__(self, result: MissionResult, seq: int, problem: str, note: str = "") -> None:
        super().__init__(f"mission item {seq}: {problem}" + (f" ({note})" if note else ""))
        self.result = result
        self.seq = seq
        self.problem = problem
        self.note = note


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT, field for field (targets aside)."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    """Latitude * 1e7 in the global frames, north * 1e4 m in LOCAL_NED (mission.wire)."""
    y: int = 0
    """Longitude * 1e7 in the global frames, east * 1e4 m in LOCAL_NED (mission.wire)."""
    z: float = 0.0
    """Altitude in m (negative is below the surface), or down in LOCAL_NED."""
    mission_type: int = MissionType.MISSION

    @property
    def lat_deg(self) -> float:
        """x as a latitude (meaningful in a global frame)."""
        return e7_to_deg(self.x)

    @property
    def lon_deg(self) -> float:
        """y as a longitude (meaningful in a global frame)."""
        return e7_to_deg(self.y)

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)


def item_fields(item: MissionItem) -> dict[str, Any]:
    """MISSION_ITEM_INT's fields for ``item`` (targets aside)."""
    return {
        "seq": item.seq,
        "frame": item.frame,
        "command": item.command,
        "current": item.current,
        "autocontinue": item.autocontinue,
        "param1": item.param1,
        "param2": item.param2,
        "param3": item.param3,
        "param4": item.param4,
        "x": item.x,
        "y": item.y,
        "z": item.z,
        "mission_type": item.mission_type,
    }


def item_from_fields(fields: Mapping[str, Any]) -> MissionItem:
    """The :class:`MissionItem` a MISSION_ITEM_INT carries (a missing field: its default)."""
    return MissionItem(
        seq=int(fields.get("seq", 0)),
        frame=int(fields.get("frame", 0)),
        command=int(fields.get("command", 0)),
        current=int(fields.get("current", 0)),
        autocontinue=int(fields.get("autocontinue", 1)),
        param1=float(fields.get("param1", 0.0)),
        param2=float(fields.get("param2", 0.0)),
        param3=float(fields.get("param3", 0.0)),
        param4=float(fields.get("param4", 0.0)),
        x=int(fields.get("x", 0)),
        y=int(fields.get("y", 0)),
        z=float(fields.get("z", 0.0)),
        mission_type=int(fields.get("mission_type", MissionType.MISSION)),
    )


def _finite_or_nan(value: float) -> bool:
    return math.isfinite(value) or math.isnan(value)


def check_item(item: MissionItem) -> None:
    """Raise :class:`MissionItemError` if the autopilot cannot fly ``item``.

    NaN is accepted where the spec lets a param mean "unchanged/default" (every param
    but those that must carry a number: a jump's target and count, a loiter's time).
    """
    seq = item.seq
    try:
        command = MissionCommand(item.command)
    except ValueError:
        raise MissionItemError(
            MissionResult.UNSUPPORTED, seq, f"command {item.command} is not supported"
        ) from None
    if item.frame not in MISSION_FRAMES:
        raise MissionItemError(
            MissionResult.UNSUPPORTED_FRAME, seq, f"frame {item.frame} is not supported"
        )
    params = (item.param1, item.param2, item.param3, item.param4)
    for i, value in enumerate(params):
        if not _finite_or_nan(value):
            raise MissionItemError(
                MissionResult(MissionResult.INVALID_PARAM1 + i), seq, f"param{i + 1} is {value}"
            )
    if not _finite_or_nan(item.z):
        raise MissionItemError(MissionResult.INVALID_PARAM7, seq, f"z is {item.z}")
    # x, y of a MISSION_ITEM (floats, scaled here) can exceed MISSION_ITEM_INT's int32:
    # such an item could never be sent back in a download.
    if not INT32_MIN <= item.x <= INT32_MAX:
        raise MissionItemError(MissionResult.INVALID_PARAM5_X, seq, f"x {item.x:g} beyond int32")
    if not INT32_MIN <= item.y <= INT32_MAX:
        raise MissionItemError(MissionResult.INVALID_PARAM6_Y, seq, f"y {item.y:g} beyond int32")
    if command in POSITION_COMMANDS:
        _check_position(item)
    _PARAM_CHECKS[command](item)


def _check_waypoint(item: MissionItem) -> None:
    _check_range(item, 1, item.param1, 0.0, MAX_HOLD_S, "hold time (s)", nan_ok=True)
    _check_range(item, 2, item.param2, 0.0, 1000.0, "acceptance radius (m)", nan_ok=True)


def _check_loiter(item: MissionItem) -> None:
    _check_range(item, 1, item.param1, 0.0, MAX_HOLD_S, "loiter time (s)", nan_ok=False)


def _check_delay(item: MissionItem) -> None:
    _check_range(item, 1, item.param1, 0.0, MAX_HOLD_S, "delay (s)", nan_ok=False)


def _check_speed(item: MissionItem) -> None:
    speed = item.param2
    if not (math.isnan(speed) or speed in (-1.0, -2.0)):  # -1/NaN no change, -2 default
        _check_range(item, 2, speed, *SPEED_RANGE_M_S, "speed (m/s)", nan_ok=False)


def _check_jump(item: MissionItem) -> None:
    seq = item.seq
    _check_range(item, 1, item.param1, 0.0, MAX_ITEMS - 1, "jump target (seq)", nan_ok=False)
    if item.param1 != int(item.param1):
        raise MissionItemError(MissionResult.INVALID_PARAM1, seq, "jump target must be a whole seq")
    repeats = item.param2
    if not (math.isfinite(repeats) and repeats == int(repeats)):
        raise MissionItemError(
            MissionResult.INVALID_PARAM2, seq, "jump repeats must be a whole number"
        )
    if not 0 <= repeats <= MAX_JUMP_REPEATS:
        raise MissionItemError(
            MissionResult.INVALID_PARAM2,
            seq,
            f"jump repeats {repeats:g} outside [0, {MAX_JUMP_REPEATS}] (-1, for ever, "
            "is refused: repeats are bounded)",
        )


def _no_params(item: MissionItem) -> None:
    del item


_PARAM_CHECKS = {
    MissionCommand.NAV_WAYPOINT: _check_waypoint,
    MissionCommand.NAV_LOITER_TIME: _check_loiter,
    MissionCommand.NAV_DELAY: _check_delay,
    MissionCommand.NAV_RETURN_TO_LAUNCH: _no_params,
    MissionCommand.DO_CHANGE_SPEED: _check_speed,
    MissionCommand.DO_JUMP: _check_jump,
}


def _check_position(item: MissionItem) -> None:
    seq = item.seq
    if item.frame == MavFrame.MISSION:
        raise MissionItemError(
            MissionResult.UNSUPPORTED_FRAME,
            seq,
            f"{MissionCommand(item.command).name} needs a position frame",
        )
    if is_global(item.frame):
        if not -LAT_LIMIT_E7 <= item.x <= LAT_LIMIT_E7:
            raise MissionItemError(
                MissionResult.INVALID_PARAM5_X, seq, f"latitude {item.lat_deg} deg"
            )
        if not -LON_LIMIT_E7 <= item.y <= LON_LIMIT_E7:
            raise MissionItemError(
                MissionResult.INVALID_PARAM6_Y, seq, f"longitude {item.lon_deg} deg"
            )
        if item.x == 0 and item.y == 0:
            raise MissionItemError(
                MissionResult.INVALID_PARAM5_X, seq, "position 0, 0 (lat/lon not set)"
            )


def _check_range(
    item: MissionItem, index: int, value: float, lo: float, hi: float, what: str, nan_ok: bool
) -> None:
    if math.isnan(value) and nan_ok:
        return
    if not (math.isfinite(value) and lo <= value <= hi):
        raise MissionItemError(
            MissionResult(MissionResult.INVALID_PARAM1 + index - 1),
            item.seq,
            f"param{index} {what} = {value:g}, want [{lo:g}, {hi:g}]",
        )


def check_mission(items: list[MissionItem]) -> None:
    """Check every item and the references between them (jump targets, seq order)."""
    if len(items) > MAX_ITEMS:
        raise MissionItemError(
            MissionResult.NO_SPACE, len(items) - 1, f"more than {MAX_ITEMS} items"
        )
    for i, item in enumerate(items):
        if item.seq != i:
            raise MissionItemError(
                MissionResult.INVALID_SEQUENCE, item.seq, f"seq {item.seq} at {i}"
            )
        check_item(item)
    for item in items:
        if item.command == MissionCommand.DO_JUMP and int(item.param1) >= len(items):
            raise MissionItemError(
                MissionResult.INVALID_PARAM1,
                item.seq,
                f"jump target {int(item.param1)} beyond the last item {len(items) - 1}",
            )
