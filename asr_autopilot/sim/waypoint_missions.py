"""Waypoint missions in metres about home, as asr-demo and asr-sweep's SITL runner fly
them (:mod:`asr_autopilot.sim.flight`): the paper's four cases as waypoints, and the
items and the reference path of a mission."""

from __future__ import annotations

from dataclasses import dataclass

from asr_autopilot.geodesy import ned_to_geodetic
from asr_autopilot.guidance.trajectory import Path as RefPath
from asr_autopilot.mavlink_numbers import MavFrame, MissionCommand
from asr_autopilot.mission.items import MissionItem
from asr_autopilot.mission.wire import xy_to_int_truncated

CORNER_RADIUS_M = 0.5  # config/asr.toml [guidance]
ACCEPTANCE_M = 0.3


@dataclass(frozen=True)
class WaypointMission:
    """A waypoint mission in metres about home (north, east, hold s)."""

    name: str
    waypoints: tuple[tuple[float, float, float], ...]
    description: str
    acceptance_m: float = ACCEPTANCE_M
    """Each waypoint's acceptance radius (MISSION_ITEM_INT param2), m."""


SCENARIOS = {
    s.name: s
    for s in (
        WaypointMission(
            "line-y3", ((0.0, 3.0, 0.0), (12.0, 3.0, 0.0)), "the paper's line y = 3 (fig. 5)"
        ),
        WaypointMission(
            "line-yx", ((0.5, 0.5, 0.0), (9.0, 9.0, 0.0)), "the paper's line y = x (fig. 6)"
        ),
        WaypointMission(
            "broken-line",
            ((0.0, 3.0, 0.0), (6.0, 3.0, 0.0), (6.0, -3.0, 0.0)),
            "the paper's broken line (fig. 7)",
        ),
        WaypointMission(
            "rectangle",
            (
                (2.0, 2.0, 0.0),
                (-2.0, 2.0, 0.0),
                (-2.0, -2.0, 0.0),
                (2.0, -2.0, 0.0),
                (2.0, 2.0, 0.0),
            ),
            "the paper's Gazebo rectangle (fig. 8)",
        ),
        WaypointMission(
            "waypoints",
            ((2.0, 0.0, 3.0), (2.0, 2.5, 0.0), (0.0, 2.5, 0.0), (0.0, 0.0, 2.0)),
            "a waypoint mission with holds, back to the start",
        ),
    )
}
"""asr-demo's missions: the paper's four cases as waypoints, and one with holds."""


def mission_items(mission: WaypointMission, home: tuple[float, float]) -> list[MissionItem]:
    """The mission's NAV_WAYPOINT items about ``home`` (lat, lon degrees), 0.5 m deep."""
    items = []
    for seq, (north, east, hold) in enumerate(mission.waypoints):
        lat, lon = ned_to_geodetic(north, east, *home)
        items.append(
            MissionItem(
                seq=seq,
                frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
                command=MissionCommand.NAV_WAYPOINT,
                param1=hold,
                param2=mission.acceptance_m,
                x=xy_to_int_truncated(lat, MavFrame.GLOBAL_RELATIVE_ALT_INT),
                y=xy_to_int_truncated(lon, MavFrame.GLOBAL_RELATIVE_ALT_INT),
                z=-0.5,
            )
        )
    return items


def reference_path(mission: WaypointMission, corner_radius_m: float = CORNER_RADIUS_M) -> RefPath:
    """The path the autopilot flies for ``mission`` from home (corners filleted)."""
    points = [(0.0, 0.0)] + [(n, e) for n, e, _ in mission.waypoints]
    return RefPath.polyline(points, corner_radius_m)
