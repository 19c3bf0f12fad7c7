"""The fence over the mission protocol (MAV_MISSION_TYPE_FENCE): uploaded, downloaded and
cleared apart from the mission, a bad fence refused with its result and the old one kept;
stored beside the mission by the node and placed about home for the geofence failsafe;
QGroundControl's survey plan (tests/data/qgc_survey.plan) uploaded with its fence."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from asr_autopilot.estimation import NavState
from asr_autopilot.estimation.navigator import Home
from asr_autopilot.gcs.mission_files import read_mission
from asr_autopilot.geodesy import geodetic_to_ned
from asr_autopilot.guidance.mission_runner import MissionSettings
from asr_autopilot.mavlink_numbers import FenceCommand, MavFrame, MissionResult, MissionType
from asr_autopilot.mission.items import MissionItem, item_fields
from asr_autopilot.mission.protocol import MissionServer, Outgoing, Peer
from asr_autopilot.node.missions import Missions, fence_path
from tests.harness.mavlink_fuzz import wire

QGC = Peer(255, 190)
MAVPROXY = Peer(254, 1)
T = 1.5
FENCE = MissionType.FENCE
SURVEY_PLAN = Path(__file__).resolve().parents[1] / "data" / "qgc_survey.plan"
HOME = (47.3977419, 8.5455938)


def fence_item(seq: int, command: int, param1: float, x: int, y: int) -> MissionItem:
    return MissionItem(
        seq=seq,
        frame=MavFrame.GLOBAL,
        command=command,
        autocontinue=0,
        param1=param1,
        x=x,
        y=y,
        mission_type=FENCE,
    )


def square_fence() -> list[MissionItem]:
    """An inclusion square of about 22 m about HOME and an exclusion circle of 2 m."""
    corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
    poly = FenceCommand.NAV_FENCE_POLYGON_VERTEX_INCLUSION
    items = [
        fence_item(k, poly, 4.0, 473977419 + 1000 * dn, 85455938 + 1500 * de)
        for k, (dn, de) in enumerate(corners)
    ]
    circle = FenceCommand.NAV_FENCE_CIRCLE_EXCLUSION
    return [*items, fence_item(4, circle, 2.0, 473977419 + 500, 85455938)]


def wp(seq: int) -> MissionItem:
    return MissionItem(
        seq=seq,
        frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
        command=16,
        x=473977419 + 10 * seq,
        y=85455938,
        z=-1.0,
    )


class Vehicle:
    def __init__(
        self, items: list[MissionItem] | None = None, fence: list[MissionItem] | None = None
    ) -> None:
        self.committed: list[list[MissionItem]] = []
        self.fences: list[list[MissionItem]] = []
        self.server = MissionServer(
            items or [],
            self.committed.append,
            timeout_s=T,
            retries=5,
            fence_items=fence,
            commit_fence=self.fences.append,
        )

    def send(self, name: str, peer: Peer = QGC, now_s: float = 0.0, **f: Any) -> list[Outgoing]:
        return self.server.handle(
            name, {"target_system": 1, "target_component": 1, **f}, peer, now_s
        )

    def item(self, item: MissionItem, peer: Peer = QGC, now_s: float = 0.0) -> list[Outgoing]:
        return self.send("MISSION_ITEM_INT", peer, now_s, **item_fields(item))


def upload(v: Vehicle, items: list[MissionItem], kind: int, peer: Peer = QGC) -> list[Outgoing]:
    """MISSION_COUNT, then each item as it is asked for (every request checked)."""
    out = v.send("MISSION_COUNT", peer, count=len(items), mission_type=kind)
    for item in items:
        assert out == [
            (
                "mission_request_int",
                {
                    "target_system": peer.system,
                    "target_component": peer.component,
                    "seq": item.seq,
                    "mission_type": kind,
                },
            )
        ], out
        out = v.item(item, peer)
    return out


def acks(out: list[Outgoing]) -> list[tuple[int, int]]:
    """(result, mission_type) of every MISSION_ACK."""
    return [(f["type"], f["mission_type"]) for name, f in out if name == "mission_ack"]


def texts(out: list[Outgoing]) -> list[str]:
    return [str(f["text"]) for name, f in out if name == "statustext"]


def download(v: Vehicle, kind: int, peer: Peer = QGC) -> list[MissionItem]:
    [(name, count)] = v.send("MISSION_REQUEST_LIST", peer, mission_type=kind)
    assert name == "mission_count" and count["mission_type"] == kind
    got = []
    for seq in range(count["count"]):
        [(name, f)] = v.send("MISSION_REQUEST_INT", peer, seq=seq, mission_type=kind)
        assert name == "mission_item_int" and f["mission_type"] == kind
        got.append(MissionItem(**{k: f[k] for k in item_fields(MissionItem(0, 0, 0))}))
    return got


def test_a_fence_upload_is_taken_apart_from_the_mission_and_downloaded_back() -> None:
    mission = [wp(0), wp(1)]
    v = Vehicle(mission)
    fence = square_fence()
    assert acks(upload(v, fence, FENCE)) == [(MissionResult.ACCEPTED, FENCE)]
    assert v.server.fence_items == fence and v.fences == [fence]
    assert v.server.items == mission and v.committed == []  # the mission is untouched
    assert v.server.version == 0 and v.server.fence_version == 1
    assert download(v, FENCE) == fence
    assert download(v, MissionType.MISSION) == mission


def test_a_fence_is_cleared_alone_and_with_mission_type_all_both_are() -> None:
    v = Vehicle([wp(0)], square_fence())
    assert acks(v.send("MISSION_CLEAR_ALL", mission_type=FENCE)) == [(0, FENCE)]
    assert v.server.fence_items == [] and v.server.items == [wp(0)]
    upload(v, square_fence(), FENCE)
    out = v.send("MISSION_CLEAR_ALL", mission_type=MissionType.ALL)
    assert acks(out) == [(MissionResult.ACCEPTED, MissionType.ALL)]
    assert v.server.fence_items == [] and v.server.items == []
    assert v.fences[-1] == [] and v.committed[-1] == []


def test_an_empty_fence_upload_clears_the_fence() -> None:
    v = Vehicle([], square_fence())
    assert acks(v.send("MISSION_COUNT", count=0, mission_type=FENCE)) == [(0, FENCE)]
    assert v.server.fence_items == []


def test_a_bad_fence_item_is_refused_with_its_result_and_the_old_fence_stays() -> None:
    old = square_fence()
    v = Vehicle([], old)
    bad = [item.with_seq(k) for k, item in enumerate(square_fence()[:2])]
    bad[1] = MissionItem(**{**item_fields(bad[1]), "param1": 2.0})  # a 2-vertex polygon
    v.send("MISSION_COUNT", count=2, mission_type=FENCE)
    v.item(bad[0])
    out = v.item(bad[1])
    assert acks(out) == [(MissionResult.INVALID_PARAM1, FENCE)]
    assert any(t.startswith("Fence item 1 refused: vertex count 2") for t in texts(out)), out
    assert v.server.fence_items == old and v.fences == [] and not v.server.busy


def test_a_polygon_cut_short_is_refused_when_the_last_item_is_in() -> None:
    old = square_fence()
    v = Vehicle([], old)
    out = upload(v, square_fence()[:3], FENCE)  # three of its four vertices
    assert acks(out) == [(MissionResult.INVALID_PARAM1, FENCE)]
    assert "3 of its 4 vertices" in texts(out)[0]
    assert v.server.fence_items == old


@pytest.mark.parametrize("frame", [MavFrame.GLOBAL_TERRAIN_ALT, MavFrame.GLOBAL_TERRAIN_ALT_INT])
def test_a_fence_in_a_terrain_altitude_frame_is_taken_and_its_floats_scaled_by_1e7(
    frame: int,
) -> None:
    """MAVLink's terrain frames are global (mission.wire): a fence in one is lat/lon. They
    were once refused MAV_MISSION_UNSUPPORTED_FRAME, and a MISSION_ITEM's float x, y in
    them stored unscaled (47.39 deg as the integer 47)."""
    v = Vehicle()
    fence = [MissionItem(**{**item_fields(i), "frame": frame}) for i in square_fence()]
    v.send("MISSION_COUNT", count=len(fence), mission_type=FENCE)
    for item in fence:
        floats = {**item_fields(item), "x": item.x * 1e-7, "y": item.y * 1e-7}
        out = v.send("MISSION_ITEM", **floats)
    assert acks(out) == [(MissionResult.ACCEPTED, FENCE)]
    assert v.server.fence_items == fence
    [(name, f)] = v.send("MISSION_REQUEST", seq=4, mission_type=FENCE)
    assert name == "mission_item"
    assert (f["x"], f["y"]) == pytest.approx((47.3977919, 8.5455938), abs=1e-9)


def test_a_fence_in_a_local_frame_is_refused_unsupported_frame() -> None:
    v = Vehicle()
    item = MissionItem(**{**item_fields(square_fence()[4]), "seq": 0, "frame": MavFrame.LOCAL_ENU})
    v.send("MISSION_COUNT", count=1, mission_type=FENCE)
    assert acks(v.item(item)) == [(MissionResult.UNSUPPORTED_FRAME, FENCE)]


def test_a_mission_item_is_not_a_fence_item() -> None:
    v = Vehicle()
    v.send("MISSION_COUNT", count=1, mission_type=FENCE)
    item = MissionItem(**{**item_fields(wp(0)), "mission_type": FENCE})
    assert acks(v.item(item)) == [(MissionResult.UNSUPPORTED, FENCE)]


def test_items_of_another_plan_type_are_not_taken_into_a_fence_upload() -> None:
    v = Vehicle()
    fence = square_fence()
    v.send("MISSION_COUNT", count=len(fence), mission_type=FENCE)
    as_mission = MissionItem(**{**item_fields(fence[0]), "mission_type": MissionType.MISSION})
    assert v.item(as_mission) == []
    assert v.server.busy
    for item in fence:
        out = v.item(item)
    assert acks(out) == [(0, FENCE)]


def test_a_fence_transfer_waits_for_another_clients_mission_transfer() -> None:
    v = Vehicle()
    v.send("MISSION_COUNT", QGC, count=2, mission_type=MissionType.MISSION)
    for name, f in (
        ("MISSION_COUNT", {"count": 1}),
        ("MISSION_REQUEST_LIST", {}),
        ("MISSION_CLEAR_ALL", {}),
    ):
        out = v.send(name, MAVPROXY, mission_type=FENCE, **f)
        assert acks(out) == [(MissionResult.DENIED, FENCE)], name


def test_a_fence_upload_that_times_out_keeps_the_old_fence() -> None:
    old = square_fence()
    v = Vehicle([], old)
    v.send("MISSION_COUNT", count=5, mission_type=FENCE)
    for k in range(5):
        [(name, f)] = v.server.poll((k + 1) * (T + 0.01))
        assert (name, f["seq"], f["mission_type"]) == ("mission_request_int", 0, FENCE)
    out = v.server.poll(7 * T)
    assert acks(out) == [(MissionResult.OPERATION_CANCELLED, FENCE)]
    assert texts(out) == ["Fence upload timed out; previous fence kept"]
    assert v.server.fence_items == old


def test_the_last_fence_item_sent_again_after_a_lost_ack_gets_the_ack_again() -> None:
    v = Vehicle()
    fence = square_fence()
    upload(v, fence, FENCE)
    assert acks(v.item(fence[-1], now_s=1.0)) == [(0, FENCE)]
    assert v.fences == [fence]


def test_a_fence_request_beyond_the_fence_is_an_invalid_sequence() -> None:
    v = Vehicle([wp(0)], [])
    out = v.send("MISSION_REQUEST_INT", seq=0, mission_type=FENCE)
    assert acks(out) == [(MissionResult.INVALID_SEQUENCE, FENCE)]
    assert texts(out) == ["Fence has no item 0"]


# --------------------------------------------------- QGroundControl's survey plan


def test_qgroundcontrols_survey_plan_uploads_its_mission_and_its_fence() -> None:
    plan = read_mission(SURVEY_PLAN)
    v = Vehicle()
    assert acks(upload(v, plan.items, MissionType.MISSION)) == [(0, MissionType.MISSION)]
    assert acks(upload(v, plan.fence, FENCE)) == [(0, FENCE)]
    assert download(v, MissionType.MISSION) == plan.items
    assert download(v, FENCE) == plan.fence


# ------------------------------------------------------------------ the node


GCS = (255, 190)


def node_send(missions: Missions, name: str, **fields: Any) -> list[tuple[str, dict[str, Any]]]:
    (msg,) = wire(name, {"target_system": 1, "target_component": 1, **fields}, *GCS)
    return missions.handle(msg, now_s=0.0)


def node_upload(missions: Missions, items: list[MissionItem], kind: int) -> None:
    node_send(missions, "MISSION_COUNT", count=len(items), mission_type=kind)
    for item in items:
        out = node_send(missions, "MISSION_ITEM_INT", **item_fields(item))
    assert (
        "mission_ack",
        {"target_system": 255, "target_component": 190, "type": 0, "mission_type": kind},
    ) in out


def test_the_node_stores_the_fence_beside_the_mission_and_reloads_it(tmp_path: Path) -> None:
    store = tmp_path / "mission.json"
    assert fence_path(store) == tmp_path / "fence.json"
    assert fence_path(tmp_path / "pool.json") == tmp_path / "pool.fence.json"
    missions = Missions(store, MissionSettings(), 1, 1)
    plan = read_mission(SURVEY_PLAN)
    node_upload(missions, plan.fence, FENCE)
    saved = json.loads((tmp_path / "fence.json").read_text())
    assert [row["command"] for row in saved["items"]] == [item.command for item in plan.fence]
    assert not store.exists()  # the mission was not touched
    again = Missions(store, MissionSettings(), 1, 1)
    assert again.server.fence_items == plan.fence and again.server.items == []


def test_a_corrupt_fence_file_is_set_aside_and_the_robot_starts_without_a_fence(
    tmp_path: Path,
) -> None:
    (tmp_path / "fence.json").write_text('{"version": 1, "items": [{"seq": 3}]}')
    missions = Missions(tmp_path / "mission.json", MissionSettings(), 1, 1)
    assert missions.server.fence_items == []
    assert missions.fence.store.load_warning is not None
    assert "no fence" in missions.fence.store.load_warning
    assert (tmp_path / "fence.json.corrupt").exists()


def nav_at(north_m: float, east_m: float) -> NavState:
    base = {f: 0.0 for f in NavState.__dataclass_fields__ if f != "converged"}
    base.update(north_m=north_m, east_m=east_m, position_sigma_m=0.01)
    return NavState(converged=True, **base)


def test_the_node_tells_the_failsafe_where_the_robot_is_against_the_fence() -> None:
    missions = Missions(None, MissionSettings(), 1, 1)
    home = Home(*HOME)
    assert missions.fence_clearance_m(nav_at(0.0, 0.0), home) is None  # no fence
    plan = read_mission(SURVEY_PLAN)
    node_upload(missions, plan.fence, FENCE)
    assert missions.fence_clearance_m(nav_at(0.0, 0.0), None) is None  # no home yet
    # home is 5 m inside the polygon's south and west edges, well away from the circle
    assert missions.fence_clearance_m(nav_at(0.0, 0.0), home) == pytest.approx(5.0, abs=0.02)
    for item in plan.items:  # the survey stays inside its fence
        if item.frame == MavFrame.GLOBAL_RELATIVE_ALT:
            north, east = geodetic_to_ned(item.lat_deg, item.lon_deg, *HOME)
            clearance = missions.fence_clearance_m(nav_at(north, east), home)
            assert clearance is not None and clearance > 0.0, item
    circle = plan.fence[-1]
    north, east = geodetic_to_ned(circle.lat_deg, circle.lon_deg, *HOME)
    # at the exclusion circle's centre: 2 m (its radius) on the wrong side
    assert missions.fence_clearance_m(nav_at(north, east), home) == pytest.approx(-2.0, abs=0.02)
    # 10 m north of the polygon's north edge (20 m north of home)
    assert missions.fence_clearance_m(nav_at(30.0, 0.0), home) == pytest.approx(-10.0, abs=0.02)
    # a reposition's check: the same fence, and the radius
    assert missions.within_geofence(5.0, 2.0, home, 50.0)
    assert not missions.within_geofence(north, east, home, 50.0)
    assert not missions.within_geofence(5.0, 2.0, None, 50.0)  # a fence, but no home
    node_send(missions, "MISSION_CLEAR_ALL", mission_type=FENCE)
    assert missions.fence_clearance_m(nav_at(30.0, 0.0), home) is None


def test_go_here_is_refused_outside_the_fence_or_the_radius_nan_or_before_home() -> None:
    # the node's check of a MAV_CMD_DO_REPOSITION point (References.place)
    from asr_autopilot.estimation import DepthFilterSettings, EkfSettings  # noqa: PLC0415
    from asr_autopilot.estimation.navigator import Navigator  # noqa: PLC0415
    from asr_autopilot.estimation.settings import HomeSettings, VehicleIoSettings  # noqa: PLC0415
    from asr_autopilot.geodesy import ned_to_geodetic  # noqa: PLC0415
    from asr_autopilot.guidance.modes import ModeContext, ModeTable  # noqa: PLC0415
    from asr_autopilot.guidance.settings import GuidanceSettings, TrackSettings  # noqa: PLC0415
    from asr_autopilot.node.references import References  # noqa: PLC0415
    from asr_autopilot.vehicle.model import ModelParams  # noqa: PLC0415

    missions = Missions(None, MissionSettings(), 1, 1)
    nav = Navigator(
        ModelParams(), EkfSettings(), DepthFilterSettings(), VehicleIoSettings(), HomeSettings()
    )
    context = ModeContext(GuidanceSettings(), TrackSettings(), 0.05, 10)
    modes = ModeTable(context, missions, lambda: None, MissionSettings())
    refs = References(modes, missions, nav)
    inside = ned_to_geodetic(5.0, 2.0, *HOME)
    assert refs.place(*inside, 50.0) == "no home yet"
    nav.home = Home(*HOME)
    placed = refs.place(*inside, 50.0)
    assert not isinstance(placed, str)
    assert placed[0] == pytest.approx(5.0, abs=1e-6)
    assert placed[1] == pytest.approx(2.0, abs=1e-6)
    assert refs.place(float("nan"), inside[1], 50.0) == "point is not a number"
    assert refs.place(95.0, inside[1], 50.0) == "point is off the earth"
    far = ned_to_geodetic(60.0, 0.0, *HOME)
    assert refs.place(*far, 50.0) == "point is outside the geofence"  # the radius
    plan = read_mission(SURVEY_PLAN)
    node_upload(missions, plan.fence, FENCE)
    circle = plan.fence[-1]
    assert refs.place(circle.lat_deg, circle.lon_deg, 50.0) == "point is outside the geofence"
    assert refs.place(*inside, 50.0) != "point is outside the geofence"
