"""The node's missions (asr_autopilot/node/missions.py) flown by MISSION mode
(asr_autopilot/guidance/modes.py) in process: a mission that has ended is flown again
when it is uploaded again (the same one too) or started with MAV_CMD_MISSION_START; a
mission in progress goes on."""

from __future__ import annotations

import math
from typing import Any

from asr_autopilot.estimation import NavState
from asr_autopilot.guidance.mission_runner import MissionSettings
from asr_autopilot.guidance.modes import MissionMode, ModeContext
from asr_autopilot.guidance.settings import GuidanceSettings, TrackSettings
from asr_autopilot.mavlink_numbers import MavFrame, MissionCommand
from asr_autopilot.mission.items import MissionItem, item_fields
from asr_autopilot.node.missions import Missions
from tests.harness.mavlink_fuzz import wire

DT = 0.05
HOME = (47.3977419, 8.5455938)
GCS = (255, 190)


def local_wp(seq: int, north_m: float, east_m: float) -> MissionItem:
    return MissionItem(
        seq=seq,
        frame=MavFrame.LOCAL_NED,
        command=MissionCommand.NAV_WAYPOINT,
        param2=0.2,
        x=round(north_m * 1e4),
        y=round(east_m * 1e4),
    )


MISSION = [local_wp(0, 1.0, 0.0), local_wp(1, 1.0, 1.0)]


def send(missions: Missions, name: str, **fields: Any) -> list[tuple[str, dict[str, Any]]]:
    (msg,) = wire(name, {"target_system": 1, "target_component": 1, **fields}, *GCS)
    return missions.handle(msg, now_s=0.0)


def upload(missions: Missions, items: list[MissionItem]) -> None:
    send(missions, "MISSION_COUNT", count=len(items), mission_type=0)
    for item in items:
        out = send(missions, "MISSION_ITEM_INT", **item_fields(item))
    assert (
        "mission_ack",
        {"target_system": 255, "target_component": 190, "type": 0, "mission_type": 0},
    ) in out


def nav(north_m: float, east_m: float) -> NavState:
    base = {f: 0.0 for f in NavState.__dataclass_fields__ if f != "converged"}
    base.update(north_m=north_m, east_m=east_m, position_sigma_m=0.01)
    return NavState(converged=True, **base)


def flown(missions: Missions) -> MissionMode:
    """MISSION mode flying ``missions`` (cruise 0.2 m/s, corners 0.3 m, Np 20)."""
    guidance = GuidanceSettings(cruise_speed_m_s=0.2, corner_radius_m=0.3)
    context = ModeContext(guidance, TrackSettings(), DT, 20)
    mode = MissionMode(context, missions, lambda: HOME, missions.settings)
    missions.flight = mode
    return mode


def fly(mode: MissionMode, t0_s: float, seconds: float) -> tuple[float, list[Any]]:
    """A robot that is where the reference was a step ago; (end time, messages)."""
    north, east, out = 0.0, 0.0, []
    t = t0_s
    missions = mode.source
    assert isinstance(missions, Missions)
    while t < t0_s + seconds:
        ref = mode.reference(t, nav(north, east), HOME)
        assert ref is not None
        north, east = float(ref.now[0]), float(ref.now[1])
        out += missions.telemetry(t)
        t += DT
    return t, out


def flown_anew(missions: Missions, mode: MissionMode, first: int = 0) -> bool:
    """The next step builds a new run from item ``first``."""
    return missions.server.current == first and mode.runner is None


def completed(out: list[Any]) -> int:
    return sum(1 for name, f in out if name == "statustext" and f["text"] == b"Mission complete")


def test_an_ended_mission_is_flown_again_when_uploaded_again_or_started() -> None:
    missions = Missions(None, MissionSettings(), 1, 1)
    mode = flown(missions)
    upload(missions, MISSION)
    t, out = fly(mode, 0.0, 30.0)
    assert completed(out) == 1
    assert mode.runner is not None and mode.runner.ended
    # The same mission again: flown from its start (the current item is 0 again).
    upload(missions, MISSION)
    assert flown_anew(missions, mode)
    t, out = fly(mode, t, 30.0)
    assert completed(out) == 1
    reached = [f["seq"] for name, f in out if name == "mission_item_reached"]
    assert reached == [0, 1]
    # MISSION_START once it has ended: from the first item again.
    assert missions.begin(0)
    assert flown_anew(missions, mode)
    t, out = fly(mode, t, 30.0)
    assert completed(out) == 1 and [f["seq"] for n, f in out if n == "mission_item_reached"] == [
        0,
        1,
    ]
    # From a given item.
    assert missions.begin(1) and missions.server.current == 1
    assert not missions.begin(7)


def test_mission_start_while_a_mission_is_in_progress_goes_on() -> None:
    missions = Missions(None, MissionSettings(), 1, 1)
    mode = flown(missions)
    upload(missions, MISSION)
    t, out = fly(mode, 0.0, 7.0)  # past the first waypoint, 1 m at 0.2 m/s
    assert [f["seq"] for n, f in out if n == "mission_item_reached"] == [0]
    runner = mode.runner
    assert runner is not None and not runner.ended
    assert missions.begin(0)
    assert mode.runner is runner and missions.server.current == 1
    assert math.isfinite(t)
