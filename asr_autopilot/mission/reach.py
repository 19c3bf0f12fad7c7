"""How far from home a mission item takes the robot, and the upload's limit on it.

The geofence failsafe (``[failsafe] geofence_radius_m``, FS_FENCE_R) stops the robot
at its radius, but only once it gets there: a mission whose waypoint is 10 km away used
to be accepted, and the robot flew off towards it until the fence held it (issue 20).
The vehicle now refuses such an item when it is uploaded, naming it, its distance and
the limit, so the operator learns it at the ground station, not out on the water.

Distances are those the geofence failsafe measures: horizontal, on home's tangent plane
(:func:`~asr_autopilot.geodesy.geodetic_to_ned`), which is where the mission runner
places a global item. A point on the far side of the earth would project back close to
home on that plane; it is measured along the sphere instead (it is thousands of km away
either way).

Pure: the caller says where home is (None: not known yet) and what the limit is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from asr_autopilot.geodesy import WGS84_A_M, geodetic_to_ned
from asr_autopilot.mavlink_numbers import MavFrame, MissionResult
from asr_autopilot.mission.items import (
    POSITION_COMMANDS,
    MissionItem,
    MissionItemError,
)
from asr_autopilot.mission.wire import e4_to_m, is_global

#: Beyond this the distances of a refusal read in km (a STATUSTEXT holds 50 characters).
_KM_FROM_M = 100_000.0


@dataclass(frozen=True)
class ReachLimit:
    """The farthest from home an item may lie, and the setting that says so."""

    max_distance_m: float
    """Horizontal distance from home, m; 0: no limit."""
    setting: str
    """What sets it, as the operator would change it (for the STATUSTEXT)."""


def distance_from_home_m(item: MissionItem, home: tuple[float, float] | None) -> float | None:
    """Horizontal distance from home of the point ``item`` flies to, m.

    None when it flies to no point of its own (a DO item, a delay, a return to launch:
    home itself), or when the point is global and ``home`` (lat_deg, lon_deg) is not
    known yet. A LOCAL_NED point is about home by definition: it needs no home.
    """
    if item.command not in POSITION_COMMANDS:
        return None
    if item.frame == MavFrame.LOCAL_NED:
        return math.hypot(e4_to_m(item.x), e4_to_m(item.y))
    if not is_global(item.frame) or home is None:
        return None
    lat_deg, lon_deg = item.lat_deg, item.lon_deg
    angle_rad = _central_angle_rad(lat_deg, lon_deg, *home)
    if angle_rad > math.pi / 2.0:
        return angle_rad * WGS84_A_M
    return math.hypot(*geodetic_to_ned(lat_deg, lon_deg, *home))


def _central_angle_rad(lat_deg: float, lon_deg: float, lat0_deg: float, lon0_deg: float) -> float:
    """Angle between two points seen from the earth's centre (a sphere), rad: beyond a
    quarter turn the tangent plane folds a point back towards home."""
    a, b = math.radians(lat_deg), math.radians(lat0_deg)
    cos_angle = math.sin(a) * math.sin(b) + math.cos(a) * math.cos(b) * math.cos(
        math.radians(lon_deg - lon0_deg)
    )
    return math.acos(max(-1.0, min(1.0, cos_angle)))


def check_reach(item: MissionItem, home: tuple[float, float] | None, limit: ReachLimit) -> None:
    """Raise :class:`MissionItemError` if ``item`` flies to a point at or beyond the limit.

    An item must lie short of the limit, as a "go here" point must lie short of the
    geofence radius: the failsafe triggers at the radius itself. An item whose distance
    cannot be known yet (global, home unknown) passes: the caller checks it again once
    home is known.

    The result is MAV_MISSION_INVALID ("one of the parameters has an invalid value"):
    the distance is a property of x and y together, so neither INVALID_PARAM5_X nor
    INVALID_PARAM6_Y alone is true of it (a point due east of home has home's own
    latitude); ERROR ("not accepting mission commands at all right now") and DENIED
    ("not accepting any mission commands from this communication partner") speak of
    the vehicle or the sender, not of the item.
    """
    if limit.max_distance_m <= 0.0:
        return
    distance_m = distance_from_home_m(item, home)
    if distance_m is None or distance_m < limit.max_distance_m:
        return
    raise MissionItemError(
        MissionResult.INVALID,
        item.seq,
        f"{_metres(distance_m)} from home >= {_metres(limit.max_distance_m)}",
        note=f"Max from home: {limit.setting}",
    )


def _metres(distance_m: float) -> str:
    """A distance short enough for a STATUSTEXT: 50.3 m, 10000 m, 20004 km."""
    if distance_m < 1000.0:
        return f"{distance_m:.1f} m".replace(".0 m", " m")
    if distance_m < _KM_FROM_M:
        return f"{distance_m:.0f} m"
    return f"{distance_m / 1000.0:.0f} km"
