"""A sweep's scenarios: the paper's four cases, or a mission file's waypoints.

The offline runner flies the paper's cases as asr-sim does (their timed trajectories,
:mod:`asr_autopilot.guidance.scenarios`) and the SITL runner as asr-demo does (their
waypoint missions, :data:`asr_autopilot.sim.flight.SCENARIOS`). A mission file (a
QGroundControl ``.plan`` or a ``QGC WPL 110`` file) is flown by both as its NAV_WAYPOINT
items (position, hold time, acceptance radius) about the file's home: the plan's
planned home, else an ArduPilot-style home in item 0, else the first waypoint. The SITL
runner puts that home at the SITL's.
"""

from __future__ import annotations

import math
from pathlib import Path

from asr_autopilot.gcs.mission_files import MissionFileError, int_to_position, read_mission
from asr_autopilot.geodesy import geodetic_to_ned
from asr_autopilot.guidance.scenarios import Scenario
from asr_autopilot.guidance.trajectory import Path as RefPath
from asr_autopilot.guidance.trajectory import ReferenceTrajectory
from asr_autopilot.mavlink_numbers import MissionCommand
from asr_autopilot.mission.items import ABSOLUTE_ALT_FRAMES, MissionItem
from asr_autopilot.mission.wire import is_global
from asr_autopilot.sim.waypoint_missions import ACCEPTANCE_M, WaypointMission

#: Simulated seconds an offline run of a mission file gets beyond its path at the
#: cruise speed (and its holds).
SLACK_S = 30.0


class SweepMissionError(MissionFileError):
    """A mission file a sweep cannot fly."""


def read_waypoints(path: Path) -> WaypointMission:
    """The NAV_WAYPOINT items of the mission file at ``path`` in metres about its home."""
    mission = read_mission(path)
    items = list(mission.items)
    if mission.home is not None:
        home = (mission.home.lat_deg, mission.home.lon_deg)
    elif (
        items
        and items[0].command == MissionCommand.NAV_WAYPOINT
        and items[0].frame in ABSOLUTE_ALT_FRAMES
    ):
        first = items.pop(0)
        home = (int_to_position(first.x, first.frame), int_to_position(first.y, first.frame))
    elif items:
        home = (
            int_to_position(items[0].x, items[0].frame),
            int_to_position(items[0].y, items[0].frame),
        )
    else:
        raise SweepMissionError(str(path), None, "holds no items")
    waypoints = []
    radius = ACCEPTANCE_M
    for item in items:
        where = f"item {item.seq}"
        if item.command != MissionCommand.NAV_WAYPOINT:
            raise SweepMissionError(
                str(path),
                where,
                f"a sweep flies NAV_WAYPOINT items only, not command {item.command}",
            )
        if not is_global(item.frame):
            raise SweepMissionError(str(path), where, f"want a global frame, got {item.frame}")
        north, east = geodetic_to_ned(*_lat_lon(item), *home)
        hold = item.param1 if math.isfinite(item.param1) and item.param1 > 0 else 0.0
        waypoints.append((north, east, hold))
        if math.isfinite(item.param2) and item.param2 > 0:
            radius = item.param2
    if not waypoints:
        raise SweepMissionError(str(path), None, "holds no waypoints")
    return WaypointMission(str(path), tuple(waypoints), f"the waypoints of {path}", radius)


def _lat_lon(item: MissionItem) -> tuple[float, float]:
    return int_to_position(item.x, item.frame), int_to_position(item.y, item.frame)


def offline_scenario(
    mission: WaypointMission, speed_m_s: float, corner_radius_m: float
) -> Scenario:
    """A mission's waypoints as asr-sim flies a path: from home at rest, the reference
    moving along the polyline at ``speed_m_s`` (holds are not flown offline)."""
    points = [(0.0, 0.0)] + [(n, e) for n, e, _ in mission.waypoints]
    path = RefPath.polyline(points, corner_radius_m)
    return Scenario(
        name=mission.name,
        trajectory=ReferenceTrajectory(path, speed_m_s),
        initial_state=(0.0, 0.0, 0.0, 0.0, 0.0),
        duration_s=path.length_m / speed_m_s + SLACK_S,
        description=mission.description,
    )
