"""Thruster feedback (asr_autopilot.node.thruster_feedback): reports that follow the
recent commands, reports that do not, reports that stop, and what clears it; and the
failsafe it feeds (FS_JET_*)."""

from __future__ import annotations

import pytest

from asr_autopilot.node.thruster_feedback import ThrusterFeedback, reported_pulses
from asr_autopilot.safety.supervisor import FailsafeSettings, Health, Mode, Supervisor

CHANNELS = (1, 2, 3, 4)
NEUTRAL = 1500
TOL = 50


def _tick(fb: ThrusterFeedback, t0_s: float, t1_s: float, link_alive: bool = True) -> float:
    """Step ``fb`` from t0 to t1 as the node does, every control period (0.05 s); the
    time not following at t1 (armed)."""
    k0, k1 = round(t0_s / 0.05), round(t1_s / 0.05)
    got = None
    for k in range(k0, k1 + 1):
        got = fb.not_following_s(k * 0.05, armed=True, link_alive=link_alive)
    assert got is not None
    return got


def _report(*pulses: int) -> dict[str, object]:
    return {f"servo{c}_raw": p for c, p in zip(CHANNELS, pulses, strict=True)}


def test_reported_pulses_reads_each_channels_output_and_refuses_what_it_lacks() -> None:
    assert reported_pulses(_report(1, 2, 3, 4), CHANNELS) == [1, 2, 3, 4]
    assert reported_pulses(_report(1, 2, 3, 4), (1, 17)) is None  # beyond servo16
    assert reported_pulses({"servo1_raw": "x"}, (1,)) is None


def test_a_board_that_follows_a_command_of_the_last_half_second_is_following() -> None:
    fb = ThrusterFeedback(CHANNELS, NEUTRAL)
    for k in range(10):
        fb.commanded(k * 0.05, [1600 + k, 1400, 1550, 1450])
    fb.reported(0.5, _report(1603, 1400, 1550, 1450), TOL)  # a command 0.3 s old, within
    assert fb.not_following_s(0.5, armed=True, link_alive=True) == pytest.approx(0.0)
    assert fb.mismatches == 0


def test_a_board_stuck_at_neutral_is_not_following_until_it_follows_a_moving_command() -> None:
    fb = ThrusterFeedback(CHANNELS, NEUTRAL)
    _tick(fb, 0.0, 0.0)
    fb.commanded(0.0, [1700, 1700, 1700, 1700])
    fb.reported(0.1, _report(1500, 1500, 1500, 1500), TOL)
    assert _tick(fb, 0.05, 1.1) == pytest.approx(1.0)
    # The failsafe makes the commands neutral and the board, at neutral, matches them:
    # that proves nothing, and it stays latched.
    fb.commanded(1.2, [NEUTRAL] * 4)
    fb.reported(1.2, _report(1500, 1500, 1500, 1500), TOL)
    assert _tick(fb, 1.15, 1.3) == pytest.approx(1.2)
    fb.commanded(1.4, [1650, 1500, 1500, 1500])
    fb.reported(1.5, _report(1650, 1500, 1500, 1500), TOL)
    assert _tick(fb, 1.35, 1.5) == pytest.approx(0.0)


def test_silence_counts_while_armed_and_the_link_is_up_and_disarming_clears_it() -> None:
    fb = ThrusterFeedback(CHANNELS, NEUTRAL)
    assert fb.not_following_s(0.0, armed=False, link_alive=True) is None
    assert _tick(fb, 1.0, 2.5) == pytest.approx(1.5)  # armed at 1 s, no report ever
    _tick(fb, 2.55, 3.0, link_alive=False)  # the link's own failsafe
    assert _tick(fb, 3.05, 3.4) == pytest.approx(0.4)
    assert fb.not_following_s(3.45, armed=False, link_alive=True) is None


def _health(not_following_s: float | None, t_s: float) -> Health:
    return Health(
        t_s=t_s,
        ekf_converged=True,
        position_sigma_m=0.05,
        last_sensor_t_s=t_s,
        vehicle_link_alive=True,
        gcs_heartbeat_age_s=0.5,
        consecutive_solver_failures=0,
        distance_from_home_m=1.0,
        depth_m=0.0,
        thrusters_not_following_s=not_following_s,
    )


def test_the_failsafe_trips_at_its_time_with_its_action_and_0_turns_it_off() -> None:
    sup = Supervisor(FailsafeSettings())
    assert sup.arm(_health(0.0, 0.0)).result == 0
    sup.set_mode(Mode.TRACK, _health(0.0, 0.0), False)
    assert "thrusters" not in sup.update(_health(0.9, 1.0)).active
    tripped = sup.update(_health(1.0, 1.1))
    assert "thrusters" in tripped.active and not tripped.control_allowed
    assert any("thrusters not following: SURFACE" in e.text for e in tripped.events)
    off = Supervisor(FailsafeSettings(thruster_timeout_s=0.0))
    off.arm(_health(0.0, 0.0))
    assert "thrusters" not in off.update(_health(100.0, 1.0)).active


def test_a_jump_of_the_vehicles_time_is_not_silence_and_old_commands_do_not_survive_it() -> None:
    fb = ThrusterFeedback(CHANNELS, NEUTRAL)
    _tick(fb, 0.0, 0.0)
    fb.commanded(0.0, [1700] * 4)
    fb.reported(0.1, _report(1700, 1700, 1700, 1700), TOL)
    # An hour ahead (a board's clock that jumped): no hour of silence.
    assert _tick(fb, 3600.0, 3600.2) == pytest.approx(0.2)
    # Back to 0.3 s (a board rebooted): the commands of before are gone, so a report of
    # 1700 us now follows nothing.
    _tick(fb, 0.3, 0.3)
    fb.commanded(0.35, [1500] * 4)
    fb.reported(0.4, _report(1700, 1700, 1700, 1700), TOL)
    assert fb.mismatches == 1
    assert _tick(fb, 0.4, 0.6) == pytest.approx(0.2)


def test_a_report_of_outputs_17_to_32_is_not_the_jets() -> None:
    fb = ThrusterFeedback(CHANNELS, NEUTRAL)
    _tick(fb, 0.0, 0.0)
    fb.commanded(0.0, [1700] * 4)
    fb.reported(0.1, {**_report(1500, 1500, 1500, 1500), "port": 1}, TOL)  # SERVO_32_ENABLE
    assert fb.mismatches == 0 and fb.reports == 0
