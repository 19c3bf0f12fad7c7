"""Guidance from a mission (asr_autopilot.guidance.mission_runner): legs, reached, holds, jumps,
speed changes, RTL, the end, the home item, and a reference that waits.

The missions are written as the wire items a ground station uploads and converted the way the
node converts them (asr_autopilot.mission.commands), so each test still says what an upload of
those items does."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asr_autopilot.guidance.mission_runner import (
    EventKind,
    MissionRunner,
    MissionSettings,
    ned_of,
    position_ned,
)
from asr_autopilot.mavlink_numbers import MavFrame, MissionCommand
from asr_autopilot.mission.commands import Waypoint, commands_from_items
from asr_autopilot.mission.items import MissionItem

HOME = (47.0, 8.0)
DT = 0.05


def local(seq: int, north_m: float, east_m: float, **kw: float) -> MissionItem:
    return MissionItem(
        seq=seq,
        frame=MavFrame.LOCAL_NED,
        command=MissionCommand.NAV_WAYPOINT,
        x=round(north_m * 1e4),
        y=round(east_m * 1e4),
        **kw,  # type: ignore[arg-type]
    )


def do(seq: int, command: MissionCommand, **kw: float) -> MissionItem:
    return MissionItem(seq=seq, frame=MavFrame.MISSION, command=command, **kw)  # type: ignore[arg-type]


def runner(items: list[MissionItem], **settings: object) -> MissionRunner:
    return MissionRunner(
        commands=commands_from_items(items),
        to_ned=ned_of(*HOME),
        settings=MissionSettings(**settings),  # type: ignore[arg-type]
        cruise_speed_m_s=0.2,
        corner_radius_m=0.3,
        dt_s=DT,
        horizon=20,
    )


def fly(
    r: MissionRunner, seconds: float, lag_steps: int = 0, start: tuple[float, float] = (0.0, 0.0)
) -> tuple[list[tuple[float, EventKind, int]], np.ndarray]:
    """A robot that is where the reference was ``lag_steps`` steps ago; events with times."""
    pos = np.array([*start, 0.0])
    log: list[tuple[float, EventKind, int]] = []
    track = []
    history: list[np.ndarray] = []
    for k in range(round(seconds / DT)):
        t = k * DT
        window, events = r.step(t, *pos)
        log += [(t, e.kind, e.seq) for e in events]
        history.append(window[0, :3])
        pos = history[max(0, len(history) - 1 - lag_steps)]
        track.append(pos)
    return log, np.array(track)


def test_waypoints_passed_without_stopping_are_reached_in_order_then_the_mission_ends() -> None:
    items = [local(0, 2.0, 0.0), local(1, 2.0, 2.0), local(2, 0.0, 2.0)]
    r = runner(items)
    log, track = fly(r, 40.0)
    reached = [(t, s) for t, kind, s in log if kind is EventKind.REACHED]
    assert [s for _, s in reached] == [0, 1, 2]
    assert [s for _, kind, s in log if kind is EventKind.CURRENT] == [1, 2]
    assert [kind for _, kind, _ in log][-1] is EventKind.ENDED and r.ended
    # one leg through the corners at the cruise speed: 6 m of path (less the fillets) in ~30 s
    assert 25.0 < reached[-1][0] < 31.0, reached
    # and it holds the last point
    np.testing.assert_allclose(track[-1][:2], [0.0, 2.0], atol=1e-6)


def test_a_hold_time_stops_the_reference_at_the_waypoint_for_that_long() -> None:
    items = [local(0, 1.0, 0.0, param1=5.0), local(1, 2.0, 0.0)]
    log, track = fly(runner(items), 30.0)
    t0 = next(t for t, kind, s in log if kind is EventKind.REACHED and s == 0)
    t_current = next(t for t, kind, s in log if kind is EventKind.CURRENT and s == 1)
    assert t_current == pytest.approx(t0 + 5.0, abs=DT)
    held = track[round(t0 / DT) + 5 : round((t0 + 4.9) / DT)]
    np.testing.assert_allclose(held[:, :2], np.tile([1.0, 0.0], (len(held), 1)), atol=1e-9)


def test_do_jump_repeats_the_loop_the_given_number_of_times() -> None:
    items = [
        local(0, 1.0, 0.0),
        local(1, 1.0, 1.0),
        do(2, MissionCommand.DO_JUMP, param1=0, param2=2),
        local(3, 0.0, 0.0),
    ]
    log, _ = fly(runner(items), 120.0)
    reached = [s for _, kind, s in log if kind is EventKind.REACHED]
    assert reached == [0, 1, 0, 1, 0, 1, 3]


def test_do_change_speed_changes_the_cruise_speed_when_the_mission_reaches_it() -> None:
    items = [
        local(0, 1.0, 0.0),
        do(1, MissionCommand.DO_CHANGE_SPEED, param2=0.5),
        local(2, 4.0, 0.0),
    ]
    r = runner(items)
    log, _ = fly(r, 30.0)
    t1 = next(t for t, kind, s in log if kind is EventKind.REACHED and s == 0)
    t2 = next(t for t, kind, s in log if kind is EventKind.REACHED and s == 2)
    assert r.speed_m_s == 0.5
    assert t2 - t1 == pytest.approx(3.0 / 0.5, abs=0.5)


def test_loiter_delay_and_return_to_launch() -> None:
    items = [
        local(0, 1.0, 0.0),
        MissionItem(
            seq=1,
            frame=MavFrame.LOCAL_NED,
            command=MissionCommand.NAV_LOITER_TIME,
            param1=3.0,
            x=20000,
            y=0,
        ),
        do(2, MissionCommand.NAV_DELAY, param1=2.0),
        do(3, MissionCommand.NAV_RETURN_TO_LAUNCH),
        local(4, 5.0, 5.0),  # never flown: RTL ends the mission
    ]
    log, track = fly(runner(items), 60.0)
    times = {(kind, s): t for t, kind, s in log}
    assert times[(EventKind.CURRENT, 2)] - times[(EventKind.REACHED, 1)] == pytest.approx(
        3.0, abs=DT
    )
    assert times[(EventKind.CURRENT, 3)] - times[(EventKind.CURRENT, 2)] == pytest.approx(
        2.0, abs=DT
    )
    assert (EventKind.ENDED, 3) in times and (EventKind.REACHED, 4) not in times
    np.testing.assert_allclose(track[-1][:2], [0.0, 0.0], atol=1e-6)


def test_an_ardupilot_home_item_is_not_flown_unless_told_otherwise() -> None:
    home = MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL_INT,
        command=MissionCommand.NAV_WAYPOINT,
        x=470000000,
        y=80000000,
        z=400.0,
    )
    first = local(1, 1.0, 0.0)
    assert runner([home, first]).current == 1
    assert runner([home, first], home_item="never").current == 0
    relative = MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
        command=MissionCommand.NAV_WAYPOINT,
        x=470000100,
        y=80000000,
    )
    assert runner([relative, first]).current == 0  # PX4 style: item 0 is a waypoint
    assert runner([local(0, 1.0, 0.0), first], home_item="always").current == 1


def test_the_reference_waits_for_a_robot_that_falls_behind() -> None:
    items = [local(0, 10.0, 0.0)]
    r = runner(items, lead_m=0.5)
    stuck = (0.0, 0.0, 0.0)
    for k in range(200):  # 10 s held at the start
        window, _ = r.step(k * DT, *stuck)
    # the reference is at most lead_m ahead, not 2 m down the leg
    assert math.hypot(window[0, 0], window[0, 1]) == pytest.approx(0.5 + 0.2 * DT, abs=0.02)


def test_global_waypoints_are_placed_about_home() -> None:
    item = MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
        command=MissionCommand.NAV_WAYPOINT,
        x=470000090,
        y=80000000,
    )
    (command,) = commands_from_items([item])
    assert isinstance(command, Waypoint)
    north, east = position_ned(command.position, ned_of(*HOME))
    assert north == pytest.approx(1.0, abs=0.01) and abs(east) < 1e-9


def test_a_leg_that_ends_where_it_began_is_followed_in_order() -> None:
    # Back to the start: the robot there at the outset is not "past" every waypoint.
    items = [
        local(0, 1.5, 0.0),
        local(1, 1.5, 1.5),
        local(2, 0.0, 1.5),
        local(3, 0.0, 0.0, param1=2.0),
    ]
    # 1 mm closer to the leg's last segment than to its first
    log, _ = fly(runner(items), 60.0, start=(0.001, 0.003))
    times = {s: t for t, kind, s in log if kind is EventKind.REACHED}
    assert list(times) == [0, 1, 2, 3]
    assert times[0] > 5.0 and times[1] - times[0] > 5.0 and times[3] - times[2] > 5.0, times
