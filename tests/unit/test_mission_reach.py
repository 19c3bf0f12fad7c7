"""Far waypoints refused at upload (issue 20, item 6): asr_autopilot.mission.reach, the
protocol's per-item hook and the node's missions (asr_autopilot/node/missions.py), with
a home known and before it is, and the ``[mission] max_distance_m`` setting."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from asr_autopilot.errors import ConfigError
from asr_autopilot.estimation.navigator import Home
from asr_autopilot.geodesy import ned_to_geodetic
from asr_autopilot.guidance.mission_runner import MissionSettings
from asr_autopilot.mavlink_numbers import (
    STATUSTEXT_MAX_CHARS,
    MavFrame,
    MissionCommand,
    MissionResult,
)
from asr_autopilot.mission.items import MissionItem, MissionItemError, item_fields
from asr_autopilot.mission.protocol import MissionServer, Peer
from asr_autopilot.mission.reach import ReachLimit, check_reach, distance_from_home_m
from asr_autopilot.node.mission_transfer import UNMEASURED_TEXT
from asr_autopilot.node.missions import Missions
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.config import config_dir
from tests.harness.mavlink_fuzz import wire

HOME = (47.3977419, 8.5455938)
GCS = (255, 190)
FENCE = ReachLimit(50.0, "FS_FENCE_R (geofence radius)")
KNOWN = Home(*HOME)


def global_wp(seq: int, north_m: float, east_m: float) -> MissionItem:
    lat, lon = ned_to_geodetic(north_m, east_m, *HOME)
    return MissionItem(
        seq=seq,
        frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
        command=MissionCommand.NAV_WAYPOINT,
        x=round(lat * 1e7),
        y=round(lon * 1e7),
        z=-0.5,
    )


def local_wp(seq: int, north_m: float, east_m: float) -> MissionItem:
    return MissionItem(
        seq=seq,
        frame=MavFrame.LOCAL_NED,
        command=MissionCommand.NAV_LOITER_TIME,
        param1=1.0,
        x=round(north_m * 1e4),
        y=round(east_m * 1e4),
    )


def home_item(north_m: float) -> MissionItem:
    """Item 0 as MAVProxy / QGC for ArduPilot upload it: a waypoint at an AMSL altitude."""
    lat, lon = ned_to_geodetic(north_m, 0.0, *HOME)
    return MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL_INT,
        command=MissionCommand.NAV_WAYPOINT,
        x=round(lat * 1e7),
        y=round(lon * 1e7),
        z=488.0,
    )


NEAR = [global_wp(0, 5.0, 0.0), global_wp(1, 5.0, 5.0)]
FAR = [
    global_wp(0, 5.0, 0.0),
    global_wp(1, 5.0, 5.0),
    local_wp(2, 1.0, 1.0),
    global_wp(3, 10e3, 0.0),
]


# ------------------------------------------------------------------------ distances
def test_distances_are_horizontal_from_home_local_points_need_no_home() -> None:
    assert distance_from_home_m(local_wp(0, 3.0, 4.0), None) == pytest.approx(5.0)
    assert distance_from_home_m(global_wp(0, 10e3, 0.0), HOME) == pytest.approx(10e3, abs=0.05)
    assert distance_from_home_m(global_wp(0, 30.0, -40.0), HOME) == pytest.approx(50.0, abs=0.02)
    assert distance_from_home_m(global_wp(0, 10e3, 0.0), None) is None  # home not known yet
    jump = MissionItem(seq=0, frame=MavFrame.MISSION, command=MissionCommand.DO_JUMP, param1=0)
    rtl = MissionItem(seq=0, frame=MavFrame.MISSION, command=MissionCommand.NAV_RETURN_TO_LAUNCH)
    assert distance_from_home_m(jump, HOME) is None and distance_from_home_m(rtl, HOME) is None


def test_a_point_on_the_far_side_of_the_earth_is_far_not_folded_back_onto_home() -> None:
    antipode = MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
        command=MissionCommand.NAV_WAYPOINT,
        x=round(-HOME[0] * 1e7),
        y=round((HOME[1] - 180.0) * 1e7),
    )
    distance_m = distance_from_home_m(antipode, HOME)
    assert distance_m is not None and distance_m > 19_000e3


def test_an_item_at_or_beyond_the_limit_is_refused_naming_it_its_distance_and_the_limit() -> None:
    with pytest.raises(MissionItemError) as err:
        check_reach(global_wp(3, 10e3, 0.0), HOME, FENCE)
    assert err.value.result == MissionResult.INVALID
    assert err.value.seq == 3
    assert err.value.problem == "10000 m from home >= 50 m"
    assert err.value.note == "Max from home: FS_FENCE_R (geofence radius)"
    with pytest.raises(MissionItemError):
        check_reach(local_wp(1, 50.0, 0.0), None, FENCE)  # the limit itself: refused
    check_reach(local_wp(1, 49.9, 0.0), None, FENCE)
    check_reach(global_wp(3, 10e3, 0.0), None, FENCE)  # cannot be measured yet
    check_reach(global_wp(3, 10e3, 0.0), HOME, ReachLimit(0.0, "off"))  # no limit


# --------------------------------------------------------------------- the protocol
def test_the_protocol_refuses_with_the_hooks_result_its_texts_first_and_keeps_the_old() -> None:
    committed: list[list[MissionItem]] = []
    server = MissionServer(
        NEAR, committed.append, check_mission_item=lambda item: check_reach(item, HOME, FENCE)
    )
    peer = Peer(*GCS)
    to = {"target_system": 1, "target_component": 1}
    out = server.handle("MISSION_COUNT", {**to, "count": len(FAR)}, peer, 0.0)
    for item in FAR:
        out = server.handle("MISSION_ITEM_INT", {**to, **item_fields(item)}, peer, 0.0)
    assert [name for name, _ in out] == ["statustext", "statustext", "mission_ack"]
    assert out[0][1]["text"] == "Mission item 3 refused: 10000 m from home >= 50 m"
    assert out[1][1]["text"] == "Max from home: FS_FENCE_R (geofence radius)"
    assert out[2][1]["type"] == MissionResult.INVALID
    assert server.items == NEAR and committed == []


# ---------------------------------------------------------------- the node's missions
class Robot:
    """The node's missions with a home and a geofence radius the test sets."""

    def __init__(self, home: Home | None = KNOWN, **settings: Any) -> None:
        self.home = home
        self.geofence_radius_m = 50.0
        self.missions = Missions(None, MissionSettings(**settings), 1, 1)
        self.missions.measure_from(lambda: self.home, lambda: self.geofence_radius_m)

    def send(self, name: str, **fields: Any) -> list[tuple[str, dict[str, Any]]]:
        (msg,) = wire(name, {"target_system": 1, "target_component": 1, **fields}, *GCS)
        return self.missions.handle(msg, now_s=0.0)

    def upload(self, items: list[MissionItem]) -> tuple[int, list[str]]:
        """(MISSION_ACK type, the STATUSTEXTs before it)."""
        out = self.send("MISSION_COUNT", count=len(items), mission_type=0)
        for item in items:
            out = self.send("MISSION_ITEM_INT", **item_fields(item))
            names = [name for name, _ in out]
            if "mission_ack" in names:  # the end, or a refusal
                break
        ack = names.index("mission_ack")  # a MISSION_CURRENT may follow it
        return int(out[ack][1]["type"]), texts(out[:ack])


def texts(out: list[tuple[str, dict[str, Any]]]) -> list[str]:
    said = [bytes(f["text"]).decode() for name, f in out if name == "statustext"]
    assert all(len(t) <= STATUSTEXT_MAX_CHARS for t in said), said
    return said


def test_a_10_km_waypoint_is_refused_at_upload_and_the_mission_in_force_stays() -> None:
    robot = Robot()
    assert robot.upload(NEAR) == (MissionResult.ACCEPTED, [])
    result, said = robot.upload(FAR)
    assert result == MissionResult.INVALID
    assert said == [
        "Mission item 3 refused: 10000 m from home >= 50 m",
        "Max from home: FS_FENCE_R (geofence radius)",
    ]
    assert robot.missions.items == NEAR and robot.missions.available()


def test_the_limit_is_the_geofence_radius_in_force_unless_max_distance_m_is_set() -> None:
    robot = Robot()
    robot.geofence_radius_m = 20e3  # FS_FENCE_R raised by a PARAM_SET
    assert robot.upload(FAR) == (MissionResult.ACCEPTED, [])
    robot.geofence_radius_m = 0.0  # the radius off: no limit at all
    assert robot.upload(FAR)[0] == MissionResult.ACCEPTED
    own = Robot(max_distance_m=100.0)
    own.geofence_radius_m = 20e3
    assert own.upload(FAR)[1] == [
        "Mission item 3 refused: 10000 m from home >= 100 m",
        "Max from home: [mission] max_distance_m",
    ]


def test_a_local_ned_point_is_measured_with_or_without_a_home() -> None:
    robot = Robot(home=None)
    result, said = robot.upload([local_wp(0, 1.0, 0.0), local_wp(1, 0.0, 60.0)])
    assert result == MissionResult.INVALID
    assert said[0] == "Mission item 1 refused: 60 m from home >= 50 m"


@pytest.mark.parametrize(("home_item_setting", "refused"), [("auto", False), ("never", True)])
def test_the_uploaded_home_item_is_not_measured_as_it_is_not_flown(
    home_item_setting: str, refused: bool
) -> None:
    robot = Robot(home_item=home_item_setting)
    result, _ = robot.upload([home_item(900.0), global_wp(1, 5.0, 0.0)])
    assert (result == MissionResult.INVALID) is refused


def test_before_home_a_global_mission_is_taken_then_measured_when_mission_is_asked_for() -> None:
    robot = Robot(home=None)
    result, said = robot.upload(FAR)
    assert (result, said) == (MissionResult.ACCEPTED, [UNMEASURED_TEXT])
    assert robot.missions.available()  # nothing to measure from (MISSION waits for home)
    robot.home = KNOWN
    assert not robot.missions.available()
    assert texts(robot.missions.telemetry(0.0)) == [
        "Mission item 3 is 10000 m from home >= 50 m",
        "Max from home: FS_FENCE_R (geofence radius)",
    ]
    assert not robot.missions.available()
    assert texts(robot.missions.telemetry(0.1)) == []  # said once
    assert robot.upload(NEAR) == (MissionResult.ACCEPTED, [])
    assert robot.missions.available()


# -------------------------------------------------------------------------- setting
@pytest.mark.parametrize(
    ("value", "want"),
    [("-1.0", "out of range"), ("100001.0", "out of range"), ('"far"', "want a number")],
)
def test_a_bad_max_distance_m_is_refused_naming_file_key_and_range(
    tmp_path: Path, value: str, want: str
) -> None:
    path = tmp_path / "autopilot.toml"
    controller = config_dir() / "asr.toml"
    path.write_text(f'controller = "{controller}"\n[mission]\nmax_distance_m = {value}\n')
    with pytest.raises(ConfigError) as err:
        load_autopilot(path)
    text = str(err.value)
    assert str(path) in text and "mission.max_distance_m" in text and want in text
    assert "[0, 100000] m" in text


def test_max_distance_m_defaults_to_the_geofence_radius() -> None:
    assert MissionSettings().max_distance_m == 0.0
