"""Tests of asr_autopilot.safety.supervisor: modes, arming checks and failsafes on virtual time.

Every test drives the supervisor with Health snapshots whose times are made up; nothing
here sleeps or reads a clock.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest

from asr_autopilot.errors import ConfigError
from asr_autopilot.mavlink_numbers import STATUSTEXT_MAX_CHARS, MavResult, ModeFlag, Severity
from asr_autopilot.safety.battery import cells_holding, counted_cells
from asr_autopilot.safety.supervisor import (
    FENCE_CLEAR_M,
    CommandOutcome,
    Decision,
    FailsafeAction,
    FailsafeSettings,
    Health,
    Mode,
    Supervisor,
)
from asr_autopilot.schema import from_table

DT_S = 0.05  # control period, s
SETTINGS = FailsafeSettings()


def healthy(t_s: float, **changes: Any) -> Health:
    """A vehicle with nothing wrong at vehicle time ``t_s``, with ``changes`` applied."""
    base = Health(
        t_s=t_s,
        ekf_converged=True,
        position_sigma_m=0.05,
        last_sensor_t_s=t_s,
        vehicle_link_alive=True,
        gcs_heartbeat_age_s=0.2,
        consecutive_solver_failures=0,
        distance_from_home_m=3.0,
        depth_m=1.0,
        battery_v=16.0,
        battery_cells=4,
    )
    return dataclasses.replace(base, **changes)


class Driver:
    """Steps a supervisor on virtual time, one control period at a time."""

    def __init__(self, settings: FailsafeSettings = SETTINGS) -> None:
        self.sup = Supervisor(settings)
        self.t_s = 0.0

    def step(self, **changes: Any) -> Decision:
        self.t_s = round(self.t_s + DT_S, 9)
        return self.sup.update(healthy(self.t_s, **changes))

    def run(self, duration_s: float, **changes: Any) -> list[Decision]:
        return [self.step(**changes) for _ in range(round(duration_s / DT_S))]

    def health(self, **changes: Any) -> Health:
        return healthy(self.t_s, **changes)

    def armed_in(self, mode: Mode) -> Driver:
        self.run(0.5)
        assert self.sup.set_mode(mode, self.health(), mission_available=True).result == 0
        assert self.sup.arm(self.health()).result is MavResult.ACCEPTED
        assert self.step().control_allowed is (mode is not Mode.STANDBY)
        return self


def texts(decisions: list[Decision]) -> list[str]:
    return [e.text for d in decisions for e in d.events]


# ------------------------------------------------------------------ settings


def test_the_defaults_are_the_documented_values() -> None:
    s = FailsafeSettings()
    assert (s.gcs_timeout_s, s.gcs_action) == (5.0, "hold")
    assert s.sensor_timeout_s == 0.5
    assert s.position_sigma_max_m == 0.5
    assert s.solver_failures_max == 10
    assert s.geofence_radius_m == 50.0
    assert s.max_depth_m == 10.0
    assert (s.battery_cells, s.battery_min_cell_v, s.battery_min_remaining_pct) == (0, 3.4, 0)
    assert (s.require_ekf_converged, s.sensor_fresh_s) == (True, 0.5)
    assert from_table(FailsafeSettings, {}, "failsafe.toml", "failsafe") == s


def test_every_setting_documents_its_unit_and_meaning() -> None:
    for fld in dataclasses.fields(FailsafeSettings):
        assert fld.metadata["unit"], fld.name
        assert fld.metadata["doc"], fld.name


def test_a_valid_table_is_loaded() -> None:
    table = {"gcs_timeout_s": 3.0, "gcs_action": "surface", "solver_failures_max": 4}
    s = from_table(FailsafeSettings, table, "failsafe.toml", "failsafe")
    assert (s.gcs_timeout_s, s.gcs_action, s.solver_failures_max) == (3.0, "surface", 4)


@pytest.mark.parametrize(
    ("key", "value", "problem"),
    [
        ("gcs_timeout_s", 0.0, "out of range"),
        ("gcs_timeout_s", 601.0, "out of range"),
        ("sensor_timeout_s", -0.1, "out of range"),
        ("position_sigma_max_m", 0.0, "out of range"),
        ("solver_failures_max", 0, "out of range"),
        ("solver_failures_max", 2.5, "integer"),
        ("geofence_radius_m", -1.0, "out of range"),
        ("max_depth_m", 0.0, "out of range"),
        ("battery_min_cell_v", -1.0, "out of range"),
        ("battery_cells", 25, "out of range"),
        ("battery_cells", 3.5, "integer"),
        ("battery_min_remaining_pct", 101, "out of range"),
        ("clear_margin", 0.9, "out of range"),
        ("sensor_fresh_s", 0.0, "out of range"),
        ("require_ekf_converged", 1, "true or false"),
        ("gcs_action", "land", "not allowed"),
        ("position_action", "HOLD", "not allowed"),
        ("depth_action", 2, "string"),
        ("battery_action", "none", "not allowed"),
        ("gcs_timout_s", 5.0, "unknown key"),
    ],
)
def test_a_bad_value_is_a_config_error_naming_the_key(key: str, value: Any, problem: str) -> None:
    with pytest.raises(ConfigError, match=problem) as err:
        from_table(FailsafeSettings, {key: value}, "failsafe.toml", "failsafe")
    assert err.value.key == f"failsafe.{key}"
    assert "failsafe.toml" in str(err.value)


def test_a_wrong_action_names_the_choices() -> None:
    with pytest.raises(ConfigError, match="'hold', 'surface', 'disarm'"):
        from_table(FailsafeSettings, {"geofence_action": "rtl"}, "f.toml", "failsafe")


# ------------------------------------------------------------------ heartbeat


@pytest.mark.parametrize(
    ("mode", "custom_mode", "mode_bits"),
    [
        (Mode.STANDBY, 0, 0),
        (Mode.HOLD, 1, ModeFlag.GUIDED_ENABLED),
        (Mode.MISSION, 2, ModeFlag.GUIDED_ENABLED | ModeFlag.AUTO_ENABLED),
        (Mode.TRACK, 3, ModeFlag.GUIDED_ENABLED | ModeFlag.AUTO_ENABLED),
    ],
)
@pytest.mark.parametrize("armed", [False, True])
def test_heartbeat_modes_carry_the_mode_and_the_arming_state(
    mode: Mode, custom_mode: int, mode_bits: int, armed: bool
) -> None:
    # given a vehicle in `mode`, armed or not
    d = Driver()
    d.run(0.5)
    d.sup.set_mode(mode, d.health(), mission_available=True)
    if armed:
        d.sup.arm(d.health())
    # when the node builds its HEARTBEAT
    base_mode, custom = d.sup.heartbeat_modes()
    # then
    assert custom == custom_mode == mode.custom_mode
    want = ModeFlag.CUSTOM_MODE_ENABLED | mode_bits | (128 if armed else 0)
    assert base_mode == want
    assert bool(base_mode & ModeFlag.SAFETY_ARMED) is armed


def test_the_mav_constants_have_mavlinks_numbers() -> None:
    assert (ModeFlag.CUSTOM_MODE_ENABLED, ModeFlag.AUTO_ENABLED) == (1, 4)
    assert (ModeFlag.GUIDED_ENABLED, ModeFlag.SAFETY_ARMED) == (8, 128)
    supervisor_results = ("ACCEPTED", "TEMPORARILY_REJECTED", "DENIED", "UNSUPPORTED", "FAILED")
    assert [int(MavResult[name]) for name in supervisor_results] == [0, 1, 2, 3, 4]
    assert (Severity.CRITICAL, Severity.INFO) == (2, 6)


def test_custom_mode_numbers_map_back_to_modes() -> None:
    for mode in Mode:
        assert Mode.from_custom_mode(mode.custom_mode) is mode
    assert Mode.from_custom_mode(17) is None


def test_a_new_supervisor_is_disarmed_in_standby() -> None:
    sup = Supervisor(SETTINGS)
    assert (sup.mode, sup.armed, sup.active) == (Mode.STANDBY, False, ())
    assert sup.heartbeat_modes() == (ModeFlag.CUSTOM_MODE_ENABLED, 0)


# ------------------------------------------------------------------ arming


def test_arming_is_accepted_when_healthy() -> None:
    d = Driver()
    d.run(0.5)
    outcome = d.sup.arm(d.health())
    assert outcome == CommandOutcome(MavResult.ACCEPTED, "Armed")
    assert d.sup.armed
    assert d.sup.arm(d.health()).result is MavResult.ACCEPTED  # arming twice is harmless


@pytest.mark.parametrize(
    ("changes", "result", "reason"),
    [
        ({"ekf_converged": False}, MavResult.TEMPORARILY_REJECTED, "EKF not converged"),
        ({"vehicle_link_alive": False}, MavResult.TEMPORARILY_REJECTED, "vehicle link down"),
        ({"last_sensor_t_s": -1.0}, MavResult.TEMPORARILY_REJECTED, "sensors stale"),
        ({"depth_m": 12.0}, MavResult.DENIED, "failsafe active: depth"),
        ({"battery_v": 13.0}, MavResult.DENIED, "failsafe active: battery"),
        ({"position_sigma_m": 2.0}, MavResult.DENIED, "failsafe active: position"),
        ({"distance_from_home_m": 60.0}, MavResult.DENIED, "failsafe active: geofence"),
        ({"gcs_heartbeat_age_s": 9.0}, MavResult.DENIED, "failsafe active: GCS"),
        ({"consecutive_solver_failures": 10}, MavResult.DENIED, "failsafe active: solver"),
    ],
)
def test_arming_is_refused_with_the_reason(
    changes: dict[str, Any], result: MavResult, reason: str
) -> None:
    # given a vehicle with one thing wrong
    d = Driver()
    d.run(0.5)
    # when the operator arms
    outcome = d.sup.arm(d.health(**changes))
    # then it is refused, saying why
    assert outcome.result is result
    assert reason in outcome.message
    assert outcome.message.startswith("Arming refused")
    assert len(outcome.message) <= STATUSTEXT_MAX_CHARS
    assert not d.sup.armed


def test_arming_is_refused_while_a_failsafe_clears() -> None:
    # given a depth failsafe whose reading is just back to good
    d = Driver()
    d.run(0.5, depth_m=11.0)
    d.step()
    # then arming is refused until the failsafe has cleared
    assert d.sup.arm(d.health()).message == "Arming refused: failsafe active: depth"
    d.run(1.0)
    assert d.sup.arm(d.health()).result is MavResult.ACCEPTED


def test_the_ekf_check_can_be_switched_off() -> None:
    d = Driver(FailsafeSettings(require_ekf_converged=False))
    d.run(0.5)
    assert d.sup.arm(d.health(ekf_converged=False)).result is MavResult.ACCEPTED


def test_a_long_list_of_failsafes_is_cut_to_one_statustext() -> None:
    d = Driver()
    d.run(0.5, depth_m=20.0, battery_v=10.0, position_sigma_m=3.0, distance_from_home_m=99.0)
    outcome = d.sup.arm(d.health())
    assert outcome.result is MavResult.DENIED
    assert len(outcome.message) == STATUSTEXT_MAX_CHARS


@pytest.mark.parametrize(
    "changes",
    [{}, {"vehicle_link_alive": False}, {"ekf_converged": False}, {"depth_m": 30.0}],
)
@pytest.mark.parametrize("force", [False, True])
def test_disarm_always_works(changes: dict[str, Any], force: bool) -> None:
    # given an armed vehicle in TRACK, whatever its health
    d = Driver().armed_in(Mode.TRACK)
    d.step(**changes)
    # when the operator disarms
    outcome = d.sup.disarm(d.health(**changes), force=force)
    # then it is disarmed and stops driving the thrusters
    assert outcome.result is MavResult.ACCEPTED
    assert not d.sup.armed
    assert not d.step(**changes).control_allowed
    assert d.sup.disarm(d.health(), force=force).result is MavResult.ACCEPTED


# ------------------------------------------------------------------ modes


def test_mission_without_a_mission_is_denied() -> None:
    d = Driver()
    outcome = d.sup.set_mode(Mode.MISSION, d.health(), mission_available=False)
    assert outcome.result is MavResult.DENIED
    assert "no mission" in outcome.message
    assert d.sup.mode is Mode.STANDBY
    assert d.sup.set_mode(Mode.MISSION, d.health(), mission_available=True).result == 0
    assert d.step().mode is Mode.MISSION


@pytest.mark.parametrize("mode", list(Mode))
def test_the_mode_changes_while_disarmed_but_nothing_moves(mode: Mode) -> None:
    # given a disarmed vehicle
    d = Driver()
    # when a mode is selected
    outcome = d.sup.set_mode(mode, d.health(), mission_available=True)
    # then it is taken, and the thrusters stay neutral until armed
    assert outcome.result is MavResult.ACCEPTED
    decision = d.step()
    assert (decision.mode, decision.armed, decision.control_allowed) == (mode, False, False)


def test_armed_in_standby_the_thrusters_stay_neutral() -> None:
    d = Driver().armed_in(Mode.STANDBY)
    assert all(not dec.control_allowed and dec.armed for dec in d.run(2.0))
    d.sup.set_mode(Mode.HOLD, d.health(), mission_available=False)
    assert d.step().control_allowed
    d.sup.set_mode(Mode.STANDBY, d.health(), mission_available=False)
    decision = d.step()
    assert decision.armed and not decision.control_allowed


@pytest.mark.parametrize("mode", [Mode.HOLD, Mode.MISSION, Mode.TRACK])
def test_control_is_allowed_only_when_armed_in_a_moving_mode(mode: Mode) -> None:
    d = Driver()
    d.sup.set_mode(mode, d.health(), mission_available=True)
    assert not any(dec.control_allowed for dec in d.run(1.0))
    d.sup.arm(d.health())
    assert all(dec.control_allowed for dec in d.run(1.0))
    d.sup.disarm(d.health())
    assert not any(dec.control_allowed for dec in d.run(1.0))


def test_while_a_failsafe_is_active_only_standby_and_hold_can_be_selected() -> None:
    d = Driver().armed_in(Mode.HOLD)
    d.step(gcs_heartbeat_age_s=6.0)
    for mode in (Mode.TRACK, Mode.MISSION):
        outcome = d.sup.set_mode(mode, d.health(), mission_available=True)
        assert outcome.result is MavResult.TEMPORARILY_REJECTED
        assert "failsafe active: GCS" in outcome.message
    assert d.sup.set_mode(Mode.STANDBY, d.health(), mission_available=False).result == 0
    assert d.sup.set_mode(Mode.HOLD, d.health(), mission_available=False).result == 0


# ------------------------------------------------------------------ failsafes


@dataclass(frozen=True)
class Case:
    """One configurable failsafe and readings around its default threshold."""

    name: str
    trigger_text: str
    action_key: str
    field: str
    short: float
    """Just short of the threshold: no trigger."""
    at: float
    """Exactly the threshold: triggers."""
    between: float
    """Inside the threshold but not by the clear margin: stays active."""
    good: float
    """Inside by more than the margin: clears after the dwell."""


CASES = [
    Case("GCS", "GCS lost", "gcs_action", "gcs_heartbeat_age_s", 4.99, 5.0, 4.6, 0.3),
    Case(
        "position",
        "position uncertain",
        "position_action",
        "position_sigma_m",
        0.49,
        0.5,
        0.46,
        0.1,
    ),
    Case("solver", "solver failing", "solver_action", "consecutive_solver_failures", 9, 10, 9, 0),
    Case(
        "geofence",
        "geofence breached",
        "geofence_action",
        "distance_from_home_m",
        49.9,
        50.0,
        46.0,
        20.0,
    ),
    Case("depth", "depth too deep", "depth_action", "depth_m", 9.99, 10.0, 9.5, 2.0),
    Case("battery", "battery low", "battery_action", "battery_v", 13.61, 13.6, 14.9, 15.5),
]


def _ids(case: Case) -> str:
    return case.name


@pytest.mark.parametrize("case", CASES, ids=_ids)
@pytest.mark.parametrize("action", ["hold", "surface", "disarm"])
def test_each_failsafe_triggers_acts_announces_and_clears(case: Case, action: str) -> None:
    # given an armed vehicle tracking, with this failsafe set to `action`
    settings = from_table(FailsafeSettings, {case.action_key: action}, "test.toml", "failsafe")
    d = Driver(settings).armed_in(Mode.TRACK)

    # when the reading comes just short of the threshold, then nothing happens
    short = d.run(2.0, **{case.field: case.short})
    assert all(dec.control_allowed and dec.action is FailsafeAction.NONE for dec in short)
    assert texts(short) == []

    # when it reaches the threshold, then the failsafe triggers and acts, announced once
    first = d.step(**{case.field: case.at})
    want_action = FailsafeAction(action)
    assert first.active == (case.name,)
    assert first.action is want_action
    assert [(e.severity, e.text) for e in first.events] == [
        (Severity.CRITICAL, f"Failsafe {case.trigger_text}: {want_action.name}")
    ]
    later = d.run(2.0, **{case.field: case.at})
    assert texts(later) == []
    for dec in (first, *later):
        assert dec.mode is Mode.HOLD  # a failsafe leaves TRACK; the operator decides after
        assert dec.armed is (want_action is not FailsafeAction.DISARM)
        assert dec.control_allowed is (want_action is FailsafeAction.HOLD)
    assert d.sup.mode_before_failsafe is Mode.TRACK

    # when the reading is back but not by the margin, then it stays active
    between = d.run(3.0, **{case.field: case.between})
    assert all(dec.active == (case.name,) for dec in between)
    assert texts(between) == []

    # when it is good by the margin, then it clears after 1 s, announced once
    good = d.run(1.0, **{case.field: case.good})  # t = t0 .. t0 + 0.95 s
    assert all(dec.active == (case.name,) for dec in good)
    cleared = d.step(**{case.field: case.good})
    assert cleared.active == ()
    assert cleared.action is FailsafeAction.NONE
    assert [(e.severity, e.text) for e in cleared.events] == [
        (Severity.INFO, f"Failsafe cleared: {case.name}")
    ]
    assert texts(d.run(2.0, **{case.field: case.good})) == []

    # and the vehicle stays in HOLD (or disarmed): it does not resume TRACK by itself
    final = d.step()
    assert final.mode is Mode.HOLD
    assert final.armed is (want_action is not FailsafeAction.DISARM)
    assert final.control_allowed is final.armed


@pytest.mark.parametrize("case", CASES, ids=_ids)
def test_a_bad_reading_during_the_dwell_restarts_it(case: Case) -> None:
    d = Driver().armed_in(Mode.HOLD)
    d.step(**{case.field: case.at})
    d.run(0.8, **{case.field: case.good})
    d.step(**{case.field: case.between})  # not good by the margin: the wait starts over
    assert all(dec.active == (case.name,) for dec in d.run(1.0, **{case.field: case.good}))
    assert d.step(**{case.field: case.good}).active == ()


@pytest.mark.parametrize("case", CASES, ids=_ids)
def test_a_failsafe_is_announced_while_disarmed_without_acting(case: Case) -> None:
    d = Driver()
    d.sup.set_mode(Mode.TRACK, d.health(), mission_available=True)
    decision = d.step(**{case.field: case.at})
    assert decision.active == (case.name,)
    assert len(decision.events) == 1
    assert decision.mode is Mode.TRACK  # nothing moves anyway: the mode is left alone
    assert d.sup.mode_before_failsafe is None


def test_the_operator_resumes_after_a_failsafe() -> None:
    d = Driver().armed_in(Mode.MISSION)
    d.step(position_sigma_m=0.8)
    assert (d.sup.mode, d.sup.mode_before_failsafe) == (Mode.HOLD, Mode.MISSION)
    d.run(1.5)
    resume = d.sup.mode_before_failsafe
    assert resume is Mode.MISSION
    assert d.sup.set_mode(resume, d.health(), mission_available=True).result == 0
    assert d.sup.mode_before_failsafe is None
    assert d.step().control_allowed


def test_unknown_readings_neither_trigger_nor_clear() -> None:
    # given no GCS ever and no battery voltage, then nothing triggers
    d = Driver().armed_in(Mode.TRACK)
    quiet = d.run(10.0, gcs_heartbeat_age_s=None, battery_v=None)
    assert all(dec.control_allowed and dec.active == () for dec in quiet)
    # given a low battery failsafe, when the voltage becomes unknown, then it stays active
    d.step(battery_v=13.0)
    assert all(dec.active == ("battery",) for dec in d.run(3.0, battery_v=None))


@pytest.mark.parametrize("case", CASES, ids=_ids)
def test_a_nan_reading_triggers(case: Case) -> None:
    d = Driver().armed_in(Mode.TRACK)
    decision = d.step(**{case.field: float("nan")})
    assert decision.active == (case.name,)
    assert decision.mode is Mode.HOLD


def test_a_nan_sensor_time_refuses_arming_and_stops_control() -> None:
    d = Driver()
    d.run(0.5)
    assert "sensors stale" in d.sup.arm(d.health(last_sensor_t_s=float("nan"))).message
    d.sup.set_mode(Mode.HOLD, d.health(), mission_available=False)
    d.sup.arm(d.health())
    assert not d.step(last_sensor_t_s=float("nan")).control_allowed


def test_a_zero_geofence_radius_or_battery_minimum_is_off() -> None:
    settings = FailsafeSettings(geofence_radius_m=0.0, battery_min_cell_v=0.0)
    d = Driver(settings).armed_in(Mode.TRACK)
    decisions = d.run(2.0, distance_from_home_m=5000.0, battery_v=0.0)
    assert all(dec.control_allowed and dec.active == () for dec in decisions)


@pytest.mark.parametrize(("cells", "full_v"), [(3, 12.6), (4, 16.8), (3, 13.05), (4, 17.4)])
def test_a_full_3s_or_4s_pack_arms_on_the_default_settings(cells: int, full_v: float) -> None:
    # the first version's 13.6 V refused a full 3S (ArduSub SITL's 12.6 V) at once
    assert cells_holding(full_v) == cells
    d = Driver()
    d.run(0.5, battery_v=full_v, battery_cells=cells_holding(full_v))
    health = d.health(battery_v=full_v, battery_cells=cells)
    assert d.sup.arm(health).result == MavResult.ACCEPTED


@pytest.mark.parametrize(("cells", "empty_v"), [(3, 10.2), (4, 13.6)])
def test_the_limit_is_the_cells_times_the_minimum_cell_voltage(cells: int, empty_v: float) -> None:
    d = Driver().armed_in(Mode.TRACK)
    assert d.run(1.0, battery_v=empty_v + 0.01, battery_cells=cells)[-1].active == ()
    assert d.step(battery_v=empty_v, battery_cells=cells).active == ("battery",)


def test_configured_cells_win_over_the_counted_ones() -> None:
    # a 4S delivered flat (12.9 V) counts as 3 cells; configured as 4S it is empty
    assert cells_holding(12.9) == 3
    d = Driver(FailsafeSettings(battery_cells=4)).armed_in(Mode.TRACK)
    assert d.step(battery_v=12.9, battery_cells=3).active == ("battery",)


def test_without_a_cell_count_the_voltage_is_unknown() -> None:
    d = Driver().armed_in(Mode.TRACK)
    assert all(dec.active == () for dec in d.run(1.0, battery_v=1.0, battery_cells=None))


def test_the_boards_charge_triggers_when_a_minimum_is_set() -> None:
    d = Driver(FailsafeSettings(battery_min_remaining_pct=20)).armed_in(Mode.TRACK)
    assert d.run(1.0, battery_remaining_pct=None)[-1].active == ()  # unknown: no change
    assert d.run(1.0, battery_remaining_pct=21)[-1].active == ()
    assert d.step(battery_remaining_pct=20).active == ("battery",)
    # it clears only past the margin (10 % of 20: above 22 %) and after clear_after_s
    assert d.run(2.0, battery_remaining_pct=22)[-1].active == ("battery",)
    assert d.run(2.0, battery_remaining_pct=23)[-1].active == ()


def test_the_cell_count_grows_with_the_pack_and_never_shrinks() -> None:
    # a board on USB power (0.1 V, 4.9 V), then a 4S plugged in, sagging, draining
    readings = [None, 0.1, 2.9, 4.9, 16.7, 15.0, 13.3, None, 12.9]
    counts = []
    cells = None
    for voltage in readings:
        cells = counted_cells(cells, voltage)
        counts.append(cells)
    assert counts == [None, None, None, 2, 4, 4, 4, 4, 4]
    assert counted_cells(None, float("nan")) is None


def test_a_pack_voltage_that_is_not_positive_has_no_cell_count() -> None:
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="positive pack voltage"):
            cells_holding(bad)


def stale_steps(d: Driver, last_sensor_t_s: float, duration_s: float) -> Iterator[Decision]:
    for _ in range(round(duration_s / DT_S)):
        yield d.step(last_sensor_t_s=last_sensor_t_s)


def test_stale_sensors_stop_control_at_once_and_it_resumes_when_fresh() -> None:
    # given an armed vehicle tracking
    d = Driver().armed_in(Mode.TRACK)
    last_s = d.t_s
    # when the sensor stream stops, then control continues until the data is 0.5 s old
    fresh_enough = list(stale_steps(d, last_s, 0.45))
    assert all(dec.control_allowed for dec in fresh_enough)
    stale = d.step(last_sensor_t_s=last_s)
    assert d.t_s - last_s == pytest.approx(0.5)
    assert not stale.control_allowed
    assert stale.active == ("sensors",)
    assert stale.action is FailsafeAction.SURFACE
    assert texts([stale]) == ["Failsafe vehicle sensors stale: SURFACE"]
    still = list(stale_steps(d, last_s, 2.0))
    assert not any(dec.control_allowed for dec in still)
    assert texts(still) == []
    # when a fresh sample arrives, then control is back in the same step, in the same mode
    back = d.step()
    assert back.control_allowed
    assert back.mode is Mode.TRACK
    assert texts([back]) == ["Failsafe cleared: sensors"]


def test_a_lost_vehicle_link_stops_control_until_it_is_back() -> None:
    d = Driver().armed_in(Mode.MISSION)
    down = d.run(1.0, vehicle_link_alive=False)
    assert not any(dec.control_allowed for dec in down)
    assert texts(down) == ["Failsafe vehicle link lost: SURFACE"]
    back = d.step()
    assert (back.control_allowed, back.mode) == (True, Mode.MISSION)
    assert texts([back]) == ["Failsafe cleared: vehicle link"]


@pytest.mark.parametrize(
    ("first", "second", "winner"),
    [
        ({"gcs_heartbeat_age_s": 6.0}, {"depth_m": 11.0}, FailsafeAction.SURFACE),
        ({"depth_m": 11.0}, {"gcs_heartbeat_age_s": 6.0}, FailsafeAction.SURFACE),
        ({"gcs_heartbeat_age_s": 6.0}, {"position_sigma_m": 1.0}, FailsafeAction.DISARM),
        ({"depth_m": 11.0}, {"position_sigma_m": 1.0}, FailsafeAction.DISARM),
        ({"position_sigma_m": 1.0}, {"depth_m": 11.0}, FailsafeAction.DISARM),
    ],
)
def test_the_most_severe_action_wins(
    first: dict[str, Any], second: dict[str, Any], winner: FailsafeAction
) -> None:
    # given GCS -> hold, depth -> surface, position -> disarm
    settings = FailsafeSettings(gcs_action="hold", depth_action="surface", position_action="disarm")
    d = Driver(settings).armed_in(Mode.TRACK)
    # when two failsafes trigger one after the other
    d.run(0.5, **first)
    decision = d.step(**first, **second)
    # then the more severe action is taken and both are reported
    assert decision.action is winner
    assert len(decision.active) == 2
    assert not decision.control_allowed
    assert decision.armed is (winner is not FailsafeAction.DISARM)


def test_hold_takes_over_when_the_surface_failsafe_clears() -> None:
    d = Driver(FailsafeSettings(gcs_action="hold", depth_action="surface")).armed_in(Mode.TRACK)
    both = d.step(gcs_heartbeat_age_s=6.0, depth_m=11.0)
    assert (both.action, both.control_allowed) == (FailsafeAction.SURFACE, False)
    d.run(1.5, gcs_heartbeat_age_s=6.0)
    decision = d.step(gcs_heartbeat_age_s=6.0)
    assert decision.active == ("GCS",)
    assert (decision.action, decision.mode, decision.control_allowed) == (
        FailsafeAction.HOLD,
        Mode.HOLD,
        True,
    )


def test_stale_sensors_override_a_hold_failsafe() -> None:
    d = Driver().armed_in(Mode.HOLD)
    d.step(gcs_heartbeat_age_s=6.0)
    decision = d.step(gcs_heartbeat_age_s=6.0, last_sensor_t_s=d.t_s - 1.0)
    assert decision.action is FailsafeAction.SURFACE
    assert decision.active == ("sensors", "GCS")
    assert not decision.control_allowed


def test_every_event_fits_one_statustext() -> None:
    d = Driver().armed_in(Mode.TRACK)
    bad = {
        "vehicle_link_alive": False,
        "last_sensor_t_s": -5.0,
        "gcs_heartbeat_age_s": 60.0,
        "position_sigma_m": 9.0,
        "consecutive_solver_failures": 99,
        "distance_from_home_m": 999.0,
        "depth_m": 99.0,
        "battery_v": 1.0,
    }
    decisions = [d.step(**bad), *d.run(2.0)]
    events = texts(decisions)
    assert len(events) == 16  # eight triggers, eight clears
    assert all(len(text) <= STATUSTEXT_MAX_CHARS for text in events)


def test_a_clock_that_jumps_back_restarts_the_clear_wait() -> None:
    # given a depth failsafe good for 0.5 s, when vehicle time jumps back (SITL restart)
    sup = Supervisor(SETTINGS)
    sup.update(healthy(10.0, depth_m=11.0))
    sup.update(healthy(10.05))
    sup.update(healthy(10.55))
    # then the 1 s wait starts over from the new time
    assert sup.update(healthy(2.0)).active == ("depth",)
    assert sup.update(healthy(2.95)).active == ("depth",)
    assert sup.update(healthy(3.0)).active == ()


# ------------------------------------------------------- the uploaded fence (issue 17)


def test_leaving_the_fence_triggers_the_geofence_failsafe_and_it_clears_back_inside() -> None:
    # given an armed vehicle tracking well inside the radius, with a fence uploaded
    d = Driver().armed_in(Mode.TRACK)
    assert d.step(fence_clearance_m=2.0).active == ()
    # when it leaves the fence, then the geofence failsafe holds, announced once
    first = d.step(fence_clearance_m=-0.01, distance_from_home_m=3.0)
    assert first.active == ("geofence",) and first.mode is Mode.HOLD
    assert [(e.severity, e.text) for e in first.events] == [
        (Severity.CRITICAL, "Failsafe geofence breached: HOLD")
    ]
    assert texts(d.run(2.0, fence_clearance_m=-0.5)) == []
    # and TRACK cannot be selected again while it is outside
    assert "geofence" in d.sup.set_mode(Mode.TRACK, d.health(), mission_available=True).message
    # when it is back inside, but not by FENCE_CLEAR_M, then it stays active
    assert all(dec.active == ("geofence",) for dec in d.run(3.0, fence_clearance_m=0.1))
    # when it is back inside by the margin, then it clears after the dwell
    back = d.run(1.0, fence_clearance_m=FENCE_CLEAR_M)
    assert all(dec.active == ("geofence",) for dec in back)
    assert d.step(fence_clearance_m=FENCE_CLEAR_M).events[0].text == "Failsafe cleared: geofence"


def test_the_boundary_of_the_fence_is_inside_and_nan_is_outside() -> None:
    d = Driver().armed_in(Mode.TRACK)
    assert d.step(fence_clearance_m=0.0).active == ()
    assert d.step(fence_clearance_m=float("nan")).active == ("geofence",)


def test_the_fence_is_enforced_with_the_radius_switched_off() -> None:
    d = Driver(FailsafeSettings(geofence_radius_m=0.0)).armed_in(Mode.MISSION)
    assert d.step(fence_clearance_m=-1.0, distance_from_home_m=5000.0).active == ("geofence",)


def test_inside_the_fence_the_radius_still_holds() -> None:
    d = Driver().armed_in(Mode.TRACK)
    assert d.step(fence_clearance_m=10.0, distance_from_home_m=50.0).active == ("geofence",)


def test_without_a_fence_only_the_radius_counts() -> None:
    d = Driver().armed_in(Mode.TRACK)
    assert all(dec.active == () for dec in d.run(2.0, fence_clearance_m=None))
    assert d.step(fence_clearance_m=None, distance_from_home_m=50.0).active == ("geofence",)


def test_arming_outside_the_fence_is_refused() -> None:
    d = Driver()
    d.run(0.5, fence_clearance_m=-3.0)
    outcome = d.sup.arm(d.health(fence_clearance_m=-3.0))
    assert outcome.result is MavResult.DENIED
    assert outcome.message == "Arming refused: failsafe active: geofence"
