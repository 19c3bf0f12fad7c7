"""The node's vehicle clock: which control instant is due, and which stamps are believed.

T = 0.05 s throughout, the paper's control period. A "message" is a stamped sensor
message (instants strictly before its stamp are due); a "TIMESYNC" is a lockstep
request (the instant at its stamp is due too).
"""

from __future__ import annotations

import math

import pytest

from asr_autopilot.errors import UsageError
from asr_autopilot.node.clock import (
    INSTANT_SLACK_PERIODS,
    REBOOT_S,
    STAMP_JUMP_S,
    TIMESYNC_PLAUSIBLE_S,
    Tick,
    VehicleClock,
)

T = 0.05


def at(t_s: float) -> VehicleClock:
    """A clock whose last message was stamped ``t_s`` and done with every instant up to
    it (the lockstep's TIMESYNC at ``t_s`` came)."""
    clock = VehicleClock(T)
    clock.stamped(t_s)
    clock.timesync(t_s)
    return clock


def steps(clock: VehicleClock, stamps: list[float]) -> list[float | None]:
    """The instant each message of ``stamps`` made due (None: none)."""
    return [clock.stamped(t).step_s for t in stamps]


# ------------------------------------------------------------------ the first message
def test_the_first_message_sets_the_clock_and_runs_no_step() -> None:
    # given a node that has heard nothing
    clock = VehicleClock(T)
    assert clock.t_s == -math.inf and clock.latest_s == 0.0 and clock.next_k is None
    # when the first message comes, stamped 1.0 s
    tick = clock.stamped(1.0)
    # then it is believed, no step runs (nothing is known of the clock before it), and
    # the next instant is the first after it
    assert tick == Tick(believed=True, step_s=None)
    assert clock.t_s == 1.0 and clock.latest_s == 1.0
    assert clock.next_k == 21


def test_the_first_instant_after_the_first_message_runs_once() -> None:
    # given a first message at 1.0 s
    clock = VehicleClock(T)
    clock.stamped(1.0)
    # when messages stamped up to the next instant come, then none runs; the first
    # message past 1.05 runs the instant 1.05, and only once
    assert steps(clock, [1.01, 1.05, 1.051, 1.06, 1.09]) == [
        None,
        None,
        pytest.approx(1.05),
        None,
        None,
    ]


# --------------------------------------------------------- due instants, inclusive or not
def test_a_message_stamped_at_an_instant_does_not_make_that_instant_due() -> None:
    # given a clock at 0.10 s with its steps run
    clock = at(0.10)
    # when a message stamped exactly 0.15 s comes (its sample belongs after the step)
    tick = clock.stamped(0.15)
    # then 0.15 is not due yet: the clock is not known to have passed it
    assert tick.believed and tick.step_s is None
    # and the next message after it, or the TIMESYNC at 0.15, runs it
    assert clock.timesync(0.15) == pytest.approx(0.15)


def test_a_timesync_at_an_instant_runs_that_instant_once() -> None:
    # given a clock at 0.10 s with its steps run, and the frame's samples for 0.15 s
    clock = at(0.10)
    clock.stamped(0.15)
    # when the lockstep's TIMESYNC for 0.15 comes, then the step for 0.15 runs
    assert clock.timesync(0.15) == pytest.approx(0.15)
    # and neither the same TIMESYNC again nor a later message runs it twice
    assert clock.timesync(0.15) is None
    assert clock.stamped(0.16).step_s is None


def test_in_lockstep_every_instant_runs_once_at_its_multiple_of_t() -> None:
    """Stamps come as integers (time_boot_ms, TIMESYNC's ns), and their seconds divided
    by T fall a hair under the multiple for many instants (0.15 / 0.05 is
    2.9999999999999996): without the slack those instants would run a period late."""
    # given a board in lockstep for 1000 s: each frame's samples stamped k T in ms, then
    # the TIMESYNC for k T in ns
    clock = VehicleClock(T)
    ran: list[float] = []
    for k in range(20_001):
        # when the frame's sample comes, then no step runs: its instant is not passed
        assert clock.stamped((50 * k) * 1e-3).step_s is None
        # when its TIMESYNC comes, then the step for k T runs (not k - 1, not twice)
        step_s = clock.timesync((50_000_000 * k) * 1e-9)
        if step_s is not None:
            assert step_s == pytest.approx(k * T, abs=1e-9), k
            ran.append(step_s)
    # then every instant after the first frame ran, once
    assert len(ran) == 20_000 and clock.next_k == 20_001


def test_the_slack_is_a_rounding_tolerance_not_a_time_window() -> None:
    slack_s = INSTANT_SLACK_PERIODS * T
    # given a clock at 0.10 s with its steps run
    # when a message comes within the slack after 0.15 s, then it counts as stamped at
    # 0.15: the instant is not due
    assert at(0.10).stamped(0.15 + 0.1 * slack_s).step_s is None
    # when it comes clearly after (a microsecond), then 0.15 is due
    assert at(0.10).stamped(0.15 + 1e-6).step_s == pytest.approx(0.15)
    # when a TIMESYNC comes within the slack before 0.15, then it counts as at 0.15
    assert at(0.10).timesync(0.15 - 0.1 * slack_s) == pytest.approx(0.15)
    # when it comes clearly before (a microsecond), then 0.15 is not due
    assert at(0.10).timesync(0.15 - 1e-6) is None


# --------------------------------------------------------------------------- a gap
def test_after_a_gap_only_the_latest_instant_runs() -> None:
    # given a clock at 1.0 s with its steps run
    clock = at(1.0)
    # when the next message comes 0.5 s later (ten instants missed)
    tick = clock.stamped(1.52)
    # then only the latest instant before it runs, not the ten missed
    assert tick.step_s == pytest.approx(1.50)
    assert clock.t_s == 1.52
    # and the lockstep goes on from there
    assert steps(clock, [1.55, 1.551]) == [None, pytest.approx(1.55)]


# -------------------------------------------------------------------------- reboots
def test_time_going_back_more_than_a_second_is_a_reboot() -> None:
    # given a clock at 5.0 s with its steps run
    clock = at(5.0)
    # when a message stamped more than REBOOT_S earlier comes (the board rebooted)
    tick = clock.stamped(5.0 - REBOOT_S - 0.8)
    # then it is believed, the clock goes back, and counting starts afresh from there
    assert tick == Tick(believed=True, step_s=None)
    assert clock.t_s == pytest.approx(3.2)
    assert clock.next_k == 65
    # and the instants after it run as after a first message
    assert steps(clock, [3.23, 3.251]) == [None, pytest.approx(3.25)]
    assert clock.implausible_stamps == 0


def test_time_going_back_less_than_a_second_leaves_the_clock_where_it_is() -> None:
    # given a clock at 5.0 s with its steps run
    clock = at(5.0)
    # when a message stamped half a second earlier comes (one late on the link)
    tick = clock.stamped(4.5)
    # then it is believed (its sample is the estimator's to judge), runs nothing, and
    # the clock neither goes back nor restarts its count
    assert tick == Tick(believed=True, step_s=None)
    assert clock.t_s == 5.0 and clock.next_k == 101
    assert clock.stamped(5.051).step_s == pytest.approx(5.05)


# ------------------------------------------------------------------ implausible stamps
def test_a_single_stamp_far_ahead_is_dropped_and_the_next_normal_one_accepted() -> None:
    # given a clock at 5.0 s with its steps run
    clock = at(5.0)
    # when one message is stamped an hour ahead (a corrupt or forged time_boot_ms)
    tick = clock.stamped(5.0 + 3600.0)
    # then it is not believed, counted, and moves nothing: no step at the bogus time
    assert tick == Tick(believed=False)
    assert clock.implausible_stamps == 1
    assert clock.t_s == 5.0 and clock.next_k == 101
    # and the next normal message is believed and runs its instant
    tick = clock.stamped(5.051)
    assert tick.believed and tick.step_s == pytest.approx(5.05)
    assert clock.implausible_stamps == 1


def test_a_stamp_just_within_the_jump_limit_is_believed() -> None:
    # given a clock at 5.0 s
    clock = at(5.0)
    # when a message comes STAMP_JUMP_S later (a link back after a cut), then it is
    # believed at once and runs the latest instant before it
    tick = clock.stamped(5.0 + STAMP_JUMP_S)
    assert tick.believed and tick.step_s == pytest.approx(5.0 + STAMP_JUMP_S - T)
    assert clock.implausible_stamps == 0


def test_a_real_jump_is_confirmed_by_the_next_message() -> None:
    # given a clock at 5.0 s whose board's clock jumps an hour ahead
    clock = at(5.0)
    # when two messages in a row are stamped there
    first = clock.stamped(3605.0)
    second = clock.stamped(3605.02)
    # then the first is dropped (counted), the second confirms it: the clock goes on
    # from there and the latest instant before it runs
    assert first == Tick(believed=False)
    assert second.believed and second.step_s == pytest.approx(3605.0)
    assert clock.t_s == 3605.02 and clock.implausible_stamps == 1
    # and a message back at the old time is now a reboot
    assert clock.stamped(5.1).believed and clock.t_s == 5.1


def test_two_stamps_far_ahead_but_far_apart_confirm_nothing() -> None:
    # given a clock at 5.0 s
    clock = at(5.0)
    # when two forged stamps come, each far ahead and far from the other
    ticks = [clock.stamped(3605.0), clock.stamped(3605.0 + 2 * STAMP_JUMP_S)]
    # then both are dropped, and a normal message after them is believed
    assert ticks == [Tick(believed=False), Tick(believed=False)]
    assert clock.implausible_stamps == 2 and clock.t_s == 5.0
    assert clock.stamped(5.051).step_s == pytest.approx(5.05)


def test_a_normal_stamp_between_two_far_ones_cancels_the_first() -> None:
    # given a clock at 5.0 s and one forged stamp an hour ahead
    clock = at(5.0)
    clock.stamped(3605.0)
    # when a normal message comes, then another stamped near the forged one
    clock.stamped(5.02)
    tick = clock.stamped(3605.02)
    # then the normal one has cleared the pending jump: the second is dropped too
    assert tick == Tick(believed=False)
    assert clock.implausible_stamps == 2


# ------------------------------------------------------------------------- TIMESYNC
def test_a_timesync_far_from_the_sensors_clock_runs_no_step() -> None:
    # given a clock at 5.0 s with its steps run
    clock = at(5.0)
    # when a TIMESYNC request stamped another clock's time comes (a GCS's, a wall clock)
    step_s = clock.timesync(5.0 + TIMESYNC_PLAUSIBLE_S + 0.2)
    # then no step runs and the clock does not move
    assert step_s is None
    assert clock.t_s == 5.0 and clock.next_k == 101
    # while one within TIMESYNC_PLAUSIBLE_S of the sensors' clock runs its instant
    assert clock.timesync(5.0 + TIMESYNC_PLAUSIBLE_S) == pytest.approx(5.5)
    assert clock.t_s == 5.5


def test_a_timesync_before_any_sensor_runs_no_step() -> None:
    # given a node that has heard no stamped message
    clock = VehicleClock(T)
    # when a TIMESYNC request comes, then nothing runs: there is no sensors' clock yet
    assert clock.timesync(1.0) is None
    assert clock.t_s == -math.inf and clock.next_k is None


def test_a_timesync_a_little_behind_runs_nothing_and_keeps_the_clock() -> None:
    # given a clock at 5.0 s with its steps run
    clock = at(5.0)
    # when a TIMESYNC a little behind comes, then it runs nothing and the clock stays
    assert clock.timesync(4.8) is None
    assert clock.t_s == 5.0


# -------------------------------------------------------------- the stamp of a message
def test_the_stamp_of_a_message_is_its_boot_time_in_seconds() -> None:
    stamp = VehicleClock.stamp
    # time_boot_ms (ATTITUDE, SCALED_IMU, SCALED_PRESSURE, SIM_STATE-like messages)
    assert stamp("ATTITUDE", {"time_boot_ms": 1500}) == 1.5
    assert stamp("SCALED_PRESSURE2", {"time_boot_ms": 0}) == 0.0
    # GPS_RAW_INT's time_usec since boot
    assert stamp("GPS_RAW_INT", {"time_usec": 2_500_000}) == 2.5


def test_messages_without_a_boot_time_have_no_stamp() -> None:
    stamp = VehicleClock.stamp
    # a GPS stamped in UNIX time (ArduPilot's UTC fix) says nothing of the board's clock
    assert stamp("GPS_RAW_INT", {"time_usec": 1_781_000_000_000_000}) is None
    # the types that carry no vehicle time, whatever their fields
    for name in ("HEARTBEAT", "STATUSTEXT", "SYS_STATUS", "COMMAND_ACK"):
        assert stamp(name, {"time_boot_ms": 1000}) is None
    # a message without time_boot_ms, or with garbage in it
    assert stamp("SIM_STATE", {"lat": 1.0}) is None
    assert stamp("ATTITUDE", {"time_boot_ms": "x"}) is None
    assert stamp("GPS_RAW_INT", {"time_usec": None}) is None


# --------------------------------------------------------------------- wrong arguments
def test_a_clock_takes_only_a_positive_period_and_finite_stamps() -> None:
    for dt_s in (0.0, -0.05, math.nan, math.inf):
        with pytest.raises(UsageError):
            VehicleClock(dt_s)
    for stamp_s in (math.nan, math.inf, -math.inf):
        with pytest.raises(UsageError):
            VehicleClock(T).stamped(stamp_s)
