"""Wire items to typed commands (asr_autopilot.mission.commands): each command from its
MISSION_ITEM_INT form, the "default" values resolved, positions local and global, and the
item numbers kept."""

from __future__ import annotations

import pytest

from asr_autopilot.guidance.mission_runner import MissionSettings, skips_home_item
from asr_autopilot.mavlink_numbers import MavFrame, MissionCommand, MissionResult
from asr_autopilot.mission.commands import (
    ChangeSpeed,
    Delay,
    GlobalPosition,
    Jump,
    LocalPosition,
    LoiterTime,
    ReturnToLaunch,
    Speed,
    Waypoint,
    command_from_item,
    commands_from_items,
)
from asr_autopilot.mission.items import MissionItem, MissionItemError

NAN = float("nan")


def local_wp(seq: int = 0, **kw: float) -> MissionItem:
    return MissionItem(
        seq=seq,
        frame=MavFrame.LOCAL_NED,
        command=MissionCommand.NAV_WAYPOINT,
        x=15000,
        y=-25000,
        z=1.5,
        **kw,  # type: ignore[arg-type]
    )


def do(command: MissionCommand, seq: int = 0, **kw: float) -> MissionItem:
    return MissionItem(seq=seq, frame=MavFrame.MISSION, command=command, **kw)  # type: ignore[arg-type]


def test_a_local_waypoint_has_its_hold_radius_and_position_in_metres() -> None:
    command = command_from_item(local_wp(3, param1=2.5, param2=0.4))
    assert command == Waypoint(
        seq=3,
        hold_s=2.5,
        acceptance_radius_m=0.4,
        position=LocalPosition(north_m=1.5, east_m=-2.5, down_m=1.5),
    )


@pytest.mark.parametrize("radius", [0.0, NAN])
def test_a_waypoint_radius_of_0_or_nan_is_the_configured_default(radius: float) -> None:
    command = command_from_item(local_wp(param2=radius))
    assert isinstance(command, Waypoint) and command.acceptance_radius_m is None


def test_a_nan_hold_is_no_hold() -> None:
    command = command_from_item(local_wp(param1=NAN))
    assert isinstance(command, Waypoint) and command.hold_s == 0.0


@pytest.mark.parametrize(
    ("frame", "amsl"),
    [
        (MavFrame.GLOBAL_RELATIVE_ALT_INT, False),
        (MavFrame.GLOBAL_RELATIVE_ALT, False),
        (MavFrame.GLOBAL_INT, True),
        (MavFrame.GLOBAL, True),
    ],
)
def test_a_global_waypoint_has_degrees_and_says_whether_its_altitude_is_amsl(
    frame: MavFrame, amsl: bool
) -> None:
    item = MissionItem(
        seq=0, frame=frame, command=MissionCommand.NAV_WAYPOINT, x=473977419, y=85455938, z=-2.0
    )
    command = command_from_item(item)
    assert isinstance(command, Waypoint)
    assert command.position == GlobalPosition(
        lat_deg=473977419 * 1e-7, lon_deg=85455938 * 1e-7, alt_m=-2.0, alt_is_amsl=amsl
    )
    assert command.position.lat_deg == pytest.approx(47.3977419, abs=1e-12)
    assert command.position.lon_deg == pytest.approx(8.5455938, abs=1e-12)


def test_a_loiter_has_its_time_and_position() -> None:
    item = MissionItem(
        seq=1,
        frame=MavFrame.LOCAL_NED,
        command=MissionCommand.NAV_LOITER_TIME,
        param1=3.0,
        x=20000,
        y=5000,
    )
    assert command_from_item(item) == LoiterTime(
        seq=1, time_s=3.0, position=LocalPosition(north_m=2.0, east_m=0.5)
    )


def test_return_to_launch_and_delay() -> None:
    assert command_from_item(do(MissionCommand.NAV_RETURN_TO_LAUNCH, 4)) == ReturnToLaunch(4)
    rtl_local = MissionItem(
        seq=2, frame=MavFrame.LOCAL_NED, command=MissionCommand.NAV_RETURN_TO_LAUNCH
    )
    assert command_from_item(rtl_local) == ReturnToLaunch(2)
    assert command_from_item(do(MissionCommand.NAV_DELAY, 5, param1=2.0)) == Delay(5, 2.0)


@pytest.mark.parametrize(
    ("param2", "speed"),
    [(0.5, 0.5), (-1.0, Speed.UNCHANGED), (NAN, Speed.UNCHANGED), (-2.0, Speed.CRUISE)],
)
def test_do_change_speed(param2: float, speed: float | Speed) -> None:
    command = command_from_item(do(MissionCommand.DO_CHANGE_SPEED, 6, param1=1.0, param2=param2))
    assert command == ChangeSpeed(6, speed)


def test_do_jump_has_its_target_and_repeats() -> None:
    command = command_from_item(do(MissionCommand.DO_JUMP, 7, param1=2.0, param2=3.0))
    assert command == Jump(seq=7, target=2, repeats=3)
    assert isinstance(command.target, int) and isinstance(command.repeats, int)


def test_a_mission_converts_item_by_item_keeping_the_seq() -> None:
    items = [
        local_wp(0),
        do(MissionCommand.DO_CHANGE_SPEED, 1, param2=0.3),
        local_wp(2, param1=1.0),
        do(MissionCommand.DO_JUMP, 3, param1=0, param2=1),
        do(MissionCommand.NAV_RETURN_TO_LAUNCH, 4),
    ]
    commands = commands_from_items(items)
    assert [c.seq for c in commands] == [0, 1, 2, 3, 4]
    assert [type(c) for c in commands] == [Waypoint, ChangeSpeed, Waypoint, Jump, ReturnToLaunch]
    assert commands_from_items([]) == []


def test_a_mission_the_vehicle_refuses_is_not_converted() -> None:
    # The same checks as an upload: a jump beyond the end, a seq out of place.
    with pytest.raises(MissionItemError, match="beyond the last item"):
        commands_from_items([local_wp(0), do(MissionCommand.DO_JUMP, 1, param1=5, param2=1)])
    with pytest.raises(MissionItemError, match="seq 1 at 0"):
        commands_from_items([local_wp(1)])
    with pytest.raises(MissionItemError, match="not supported"):
        command_from_item(MissionItem(seq=0, frame=MavFrame.MISSION, command=31337))


def test_the_home_item_is_a_waypoint_with_an_amsl_altitude() -> None:
    first = local_wp(1)
    home = MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL_INT,
        command=MissionCommand.NAV_WAYPOINT,
        x=470000000,
        y=80000000,
        z=400.0,
    )
    relative = MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
        command=MissionCommand.NAV_WAYPOINT,
        x=470000000,
        y=80000000,
    )
    auto = MissionSettings()
    assert skips_home_item(commands_from_items([home, first]), auto)
    assert not skips_home_item(commands_from_items([relative, first]), auto)
    assert not skips_home_item(
        commands_from_items([home, first]), MissionSettings(home_item="never")
    )
    assert not skips_home_item([], MissionSettings(home_item="always"))


@pytest.mark.parametrize(
    "frame",
    [
        MavFrame.LOCAL_ENU,
        MavFrame.LOCAL_OFFSET_NED,
        MavFrame.BODY_FRD,
        MavFrame.GLOBAL_TERRAIN_ALT,
        MavFrame.GLOBAL_TERRAIN_ALT_INT,
        13,
    ],
)
def test_a_mission_in_a_frame_it_may_not_use_is_refused_unsupported_frame(frame: int) -> None:
    """MavFrame now names every MAVLink frame; a mission still takes only MISSION_FRAMES
    (GLOBAL(_INT), GLOBAL_RELATIVE_ALT(_INT), LOCAL_NED, MISSION)."""
    item = MissionItem(
        seq=0, frame=frame, command=MissionCommand.NAV_WAYPOINT, x=473977419, y=85455938
    )
    with pytest.raises(MissionItemError, match=f"frame {frame} is not supported") as err:
        commands_from_items([item])
    assert err.value.result == MissionResult.UNSUPPORTED_FRAME
