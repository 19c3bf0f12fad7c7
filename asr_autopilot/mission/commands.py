"""Mission items as typed commands in SI units: what guidance flies.

A :class:`~asr_autopilot.mission.items.MissionItem` keeps MISSION_ITEM_INT's wire form
(param1..4, x/y as scaled integers, a frame number) so that uploads and downloads
round-trip exact to the integer. Guidance should not have to know that param2 of a
waypoint is its acceptance radius, or that -2 in a DO_CHANGE_SPEED means "back to
cruise": :func:`commands_from_items` reads the wire form once, when a mission is put in
force, and gives one frozen command per item, with the units in the field names.

Every command keeps its item's ``seq``, so MISSION_ITEM_REACHED and MISSION_CURRENT
still report the item numbers the ground station uploaded. Depth or altitude (z) is
carried, not flown (the MPC is planar).

The "don't care" values of the spec are resolved here: a waypoint's acceptance radius 0
or NaN is ``None`` (the configured default), a NaN or negative hold is 0 s, a
DO_CHANGE_SPEED of -1 or NaN is :attr:`Speed.UNCHANGED` and -2 :attr:`Speed.CRUISE`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass

from asr_autopilot.mavlink_numbers import MavFrame, MissionCommand, MissionResult
from asr_autopilot.mission.items import (
    ABSOLUTE_ALT_FRAMES,
    MISSION_FRAMES,
    MissionItem,
    MissionItemError,
    check_mission,
)
from asr_autopilot.mission.wire import e4_to_m, is_global

#: DO_CHANGE_SPEED's param2 for "back to the default (cruise) speed".
_SPEED_DEFAULT = -2.0


@dataclass(frozen=True)
class LocalPosition:
    """A point in local NED about home, m (down carried, not flown)."""

    north_m: float
    east_m: float
    down_m: float = 0.0


@dataclass(frozen=True)
class GlobalPosition:
    """A point by latitude and longitude, deg (altitude carried, not flown)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    """Altitude, m: above home, or above mean sea level when ``alt_is_amsl``."""
    alt_is_amsl: bool = False
    """The item's frame gives altitude above mean sea level (GLOBAL, GLOBAL_INT): the
    frame an ArduPilot-style ground station uploads its home item in."""


Position = LocalPosition | GlobalPosition


class Speed(enum.Enum):
    """DO_CHANGE_SPEED's special values: a speed that is not a number of m/s."""

    CRUISE = "cruise"
    """Back to the configured cruise speed (MAVLink's -2)."""
    UNCHANGED = "unchanged"
    """Keep the speed flown now (MAVLink's -1 or NaN)."""


@dataclass(frozen=True)
class Waypoint:
    """Go to ``position`` and hold there ``hold_s`` (0: pass through without stopping)."""

    seq: int
    hold_s: float
    acceptance_radius_m: float | None
    """Reached within this distance; None: the configured default."""
    position: Position


@dataclass(frozen=True)
class LoiterTime:
    """Go to ``position`` and stay there ``time_s``."""

    seq: int
    time_s: float
    position: Position


@dataclass(frozen=True)
class ReturnToLaunch:
    """Go home and end the mission there."""

    seq: int


@dataclass(frozen=True)
class Delay:
    """Hold where the robot is for ``delay_s``."""

    seq: int
    delay_s: float


@dataclass(frozen=True)
class ChangeSpeed:
    """From here on fly at ``speed_m_s`` (or back to cruise, or unchanged)."""

    seq: int
    speed_m_s: float | Speed


@dataclass(frozen=True)
class Jump:
    """Go back to item ``target`` ``repeats`` times, then go on past the jump."""

    seq: int
    target: int
    repeats: int


MissionCommandT = Waypoint | LoiterTime | ReturnToLaunch | Delay | ChangeSpeed | Jump
"""One mission item as guidance flies it."""


def commands_from_items(items: Sequence[MissionItem]) -> list[MissionCommandT]:
    """The typed commands of a mission, one per item in order (raises MissionItemError).

    The items are checked first with :func:`check_mission` (they already were when they
    were uploaded or loaded): a command is never built from an item the vehicle refuses.
    """
    check_mission(list(items))
    return [command_from_item(item) for item in items]


def command_from_item(item: MissionItem) -> MissionCommandT:
    """The typed command of one item that passed
    :func:`~asr_autopilot.mission.items.check_item` (raises MissionItemError
    for a command or frame it has no form for)."""
    command = item.command
    seq = item.seq
    if command == MissionCommand.NAV_WAYPOINT:
        hold = item.param1
        radius = item.param2
        return Waypoint(
            seq=seq,
            hold_s=max(hold, 0.0) if math.isfinite(hold) else 0.0,
            acceptance_radius_m=radius if math.isfinite(radius) and radius > 0.0 else None,
            position=position_of(item),
        )
    if command == MissionCommand.NAV_LOITER_TIME:
        return LoiterTime(seq=seq, time_s=max(item.param1, 0.0), position=position_of(item))
    if command == MissionCommand.NAV_RETURN_TO_LAUNCH:
        return ReturnToLaunch(seq=seq)
    if command == MissionCommand.NAV_DELAY:
        return Delay(seq=seq, delay_s=max(item.param1, 0.0))
    if command == MissionCommand.DO_CHANGE_SPEED:
        return ChangeSpeed(seq=seq, speed_m_s=_speed(item.param2))
    if command == MissionCommand.DO_JUMP:
        return Jump(seq=seq, target=int(item.param1), repeats=int(item.param2))
    raise MissionItemError(MissionResult.UNSUPPORTED, seq, f"command {command} is not supported")


def position_of(item: MissionItem) -> Position:
    """Where ``item`` is, from its frame and scaled x, y (raises MissionItemError for a
    frame a mission may not use, or one without a position)."""
    if item.frame == MavFrame.LOCAL_NED:
        return LocalPosition(north_m=e4_to_m(item.x), east_m=e4_to_m(item.y), down_m=item.z)
    if item.frame in MISSION_FRAMES and is_global(item.frame):
        return GlobalPosition(
            lat_deg=item.lat_deg,
            lon_deg=item.lon_deg,
            alt_m=item.z,
            alt_is_amsl=item.frame in ABSOLUTE_ALT_FRAMES,
        )
    raise MissionItemError(
        MissionResult.UNSUPPORTED_FRAME, item.seq, f"frame {item.frame} has no position"
    )


def _speed(param2: float) -> float | Speed:
    """DO_CHANGE_SPEED's param2 as a speed: m/s when positive, else what -2/-1/NaN mean."""
    if math.isfinite(param2) and param2 > 0.0:
        return param2
    if param2 == _SPEED_DEFAULT:
        return Speed.CRUISE
    return Speed.UNCHANGED
