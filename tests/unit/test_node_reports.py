"""The node's telemetry: the CPU load of SYS_STATUS, the heartbeat's state, SYS_STATUS's
health bits, the streams a step sends, VFR_HUD's throttle and heights, BATTERY_STATUS's
charge state and EXTENDED_SYS_STATE's landed state."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
import pytest

from asr_autopilot.control.chain import Command
from asr_autopilot.estimation.navigator import Navigator
from asr_autopilot.estimation.samples import BatterySample
from asr_autopilot.estimation.settings import HomeSettings
from asr_autopilot.guidance.targets import Target
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import (
    MavBatteryChargeState,
    MavLandedState,
    MavState,
    SysStatusSensor,
)
from asr_autopilot.node import build
from asr_autopilot.node.cpu_load import LOAD_WINDOW_S, CpuLoad
from asr_autopilot.node.missions import Missions
from asr_autopilot.node.reports import Reports
from asr_autopilot.node.streams import Streams
from asr_autopilot.safety.supervisor import Decision, FailsafeAction, Mode, Supervisor
from asr_autopilot.settings.autopilot import AutopilotConfig, load_autopilot
from asr_autopilot.settings.config import config_dir
from asr_autopilot.settings.param_table import make_store

CONFIG = load_autopilot(config_dir() / "autopilot.toml")


# ------------------------------------------------------------------------ CPU load
def test_the_load_is_cpu_time_over_wall_time_in_permille() -> None:
    # given a process measured from cpu 10 s, wall 100 s
    load = CpuLoad(cpu_s=10.0, wall_s=100.0)
    # when 0.3 s of CPU went into 1 s of wall time, then the load is 300 permille
    assert load.update(cpu_s=10.3, wall_s=101.0) == 300
    assert load.permille == 300


def test_the_load_is_refreshed_at_most_every_half_second() -> None:
    # given a load measured once, 250 permille
    load = CpuLoad(cpu_s=0.0, wall_s=0.0)
    assert load.update(cpu_s=0.25, wall_s=1.0) == 250
    # when asked again within LOAD_WINDOW_S, at a busier moment, then it says the same:
    # a few milliseconds say only whether a step fell in them
    assert load.update(cpu_s=0.25 + 0.4, wall_s=1.0 + LOAD_WINDOW_S) == 250
    # when more than the window has passed, then it is measured over all of it
    assert load.update(cpu_s=0.25 + 0.6, wall_s=1.0 + 2 * LOAD_WINDOW_S) == 600


def test_the_load_is_zero_until_a_window_has_passed() -> None:
    # given a process just started, then its load is 0 until LOAD_WINDOW_S has passed
    load = CpuLoad(cpu_s=5.0, wall_s=50.0)
    assert load.permille == 0
    assert load.update(cpu_s=5.4, wall_s=50.0 + LOAD_WINDOW_S) == 0
    assert load.update(cpu_s=5.4, wall_s=50.0 + LOAD_WINDOW_S + 0.3) == 500


# --------------------------------------------------------------------- the reports
@dataclass
class Outputs:
    """The node's last step, as the reports see it."""

    command: Command
    decision: Decision | None = None
    target: Target | None = None
    battery: BatterySample | None = None
    alive: bool = True

    def vehicle_alive(self, now_s: float | None = None) -> bool:
        return self.alive


@dataclass
class Rig:
    outputs: Outputs
    nav: Navigator
    reports: Reports
    sent: list[Message] = field(default_factory=list)


@pytest.fixture
def rig() -> Rig:
    return make_rig(CONFIG)


def make_rig(config: AutopilotConfig) -> Rig:
    params = make_store(config, None)
    nav = build.navigator(config, params)
    chain = build.control_parts(config, params).chain
    links = config.links
    missions = Missions(None, config.mission, links.gcs_system_id, links.gcs_component_id)
    outputs = Outputs(command=chain.neutral())
    sent: list[Message] = []
    reports = Reports(
        outputs,
        nav,
        chain,
        Supervisor(params.settings("failsafe")),
        params,
        Streams(config.telemetry, config.controller.mpc.dt_s),
        missions,
        links=(),
        load_permille=lambda: 123,
        send=sent.append,
    )
    return Rig(outputs, nav, reports, sent)


def decision(armed: bool, active: tuple[str, ...] = ()) -> Decision:
    action = FailsafeAction.HOLD if active else FailsafeAction.NONE
    return Decision(Mode.HOLD, armed, True, action, active, ())


def test_the_heartbeat_says_boot_then_the_vehicles_state(rig: Rig) -> None:
    def state() -> int:
        return int(rig.reports.heartbeat()[1]["system_status"])

    # given no step yet, then BOOT
    assert state() == MavState.BOOT
    # given a step disarmed, armed, and with a failsafe active
    rig.outputs.decision = decision(armed=False)
    assert state() == MavState.STANDBY
    rig.outputs.decision = decision(armed=True)
    assert state() == MavState.ACTIVE
    rig.outputs.decision = decision(armed=True, active=("depth",))
    assert state() == MavState.CRITICAL


def test_sys_status_says_what_is_healthy(rig: Rig) -> None:
    def bits() -> tuple[int, int, int]:
        message = rig.reports.build("sys_status", 0.0, rig.nav.nav_state())
        assert message is not None
        f = message[1]
        return (
            f["onboard_control_sensors_present"],
            f["onboard_control_sensors_health"],
            f["load"],
        )

    # given a node that has estimated nothing yet and taken no step, the board heard
    present, healthy, load = bits()
    # then every sensor is reported, the load comes from the CPU load, and of the
    # healthy ones only the motor outputs (the board is heard) and the battery (no
    # failsafe active) are; the pre-arm check has not passed before a step
    assert present == sum(SysStatusSensor) - SysStatusSensor.SENSOR_3D_ACCEL
    assert healthy & SysStatusSensor.SENSOR_MOTOR_OUTPUTS
    assert healthy & SysStatusSensor.SENSOR_BATTERY
    assert not healthy & (SysStatusSensor.PREARM_CHECK | SysStatusSensor.SENSOR_GPS)
    assert load == 123
    # when the board goes silent and the battery failsafe is active
    rig.outputs.alive = False
    rig.outputs.decision = decision(armed=True, active=("battery",))
    _, healthy, _ = bits()
    # then the motor outputs, the battery and the pre-arm check are unhealthy
    bad = (
        SysStatusSensor.SENSOR_MOTOR_OUTPUTS
        | SysStatusSensor.SENSOR_BATTERY
        | SysStatusSensor.PREARM_CHECK
    )
    assert not healthy & bad
    # when the failsafe has cleared, then the pre-arm check passes
    rig.outputs.decision = decision(armed=True)
    _, healthy, _ = bits()
    assert healthy & SysStatusSensor.PREARM_CHECK and healthy & SysStatusSensor.SENSOR_BATTERY


def test_a_position_is_not_reported_before_the_home_is_set(rig: Rig) -> None:
    # given no fix yet, then GLOBAL_POSITION_INT and HOME_POSITION are not available,
    # while the local position and unknown names are (the latter as None)
    nav = rig.nav.nav_state()
    assert rig.reports.build("global_position_int", 0.0, nav) is None
    assert rig.reports.build("home_position", 0.0, nav) is None
    assert rig.reports.build("local_position_ned", 0.0, nav) is not None
    assert rig.reports.build("no_such_message", 0.0, nav) is None


def test_a_step_sends_the_streams_due_at_its_vehicle_time(rig: Rig) -> None:
    # given a first step at vehicle time 0, then every stream available is sent once,
    # the servo outputs with the step's command
    rig.reports.step(0.0, rig.nav.nav_state())
    names = [name for name, _ in rig.sent]
    assert "attitude" in names and "sys_status" in names and "servo_output_raw" in names
    assert "global_position_int" not in names  # no home yet
    assert len(names) == len(set(names))
    servo = next(f for name, f in rig.sent if name == "servo_output_raw")
    assert servo["servo1_raw"] == rig.outputs.command.pulses_us[0]


# ------------------------------------------------- VFR_HUD, BATTERY_STATUS, EXTENDED_SYS_STATE
def jet_pulses(rig: Rig, thrust_n: tuple[float, ...]) -> tuple[int, ...]:
    """The pulses the vehicle file's PWM map gives each jet for ``thrust_n``."""
    vehicle = rig.reports.chain.vehicle
    return tuple(
        vehicle.pwm.for_jet(j.max_forward_n, j.max_reverse_n, j.reversed).pulse_us(t)
        for j, t in zip(vehicle.thrusters, thrust_n, strict=True)
    )


def command(pulses_us: tuple[int, ...]) -> Command:
    return Command(pulses_us, np.zeros(2), np.zeros(2), None)


def test_throttle_is_the_mean_effort_of_the_jets_over_their_range(rig: Rig) -> None:
    effort = rig.reports.effort
    vehicle = rig.reports.chain.vehicle
    fwd = tuple(j.max_forward_n for j in vehicle.thrusters)
    rev = tuple(-j.max_reverse_n for j in vehicle.thrusters)
    # at neutral the jets do nothing; at full thrust either way they do all they can
    assert effort.percent(rig.outputs.command.pulses_us) == 0.0
    assert effort.percent(jet_pulses(rig, fwd)) == pytest.approx(100.0)
    assert effort.percent(jet_pulses(rig, rev)) == pytest.approx(100.0)  # 0.8 N is full
    # two of four at full, a turn on the spot, works them as hard as all at half thrust
    turn = (fwd[0], rev[1], 0.0, 0.0)
    assert effort.percent(jet_pulses(rig, turn)) == pytest.approx(50.0)
    half = tuple(0.5 * f for f in fwd)
    assert effort.percent(jet_pulses(rig, half)) == pytest.approx(50.0, abs=1.0)  # 1 us steps
    # a pulse inside the deadband gives no thrust, so no effort
    deadband = vehicle.pwm.neutral_us + vehicle.pwm.deadband_us - 1
    assert effort.percent((deadband,) * len(fwd)) == 0.0


def test_vfr_hud_reports_the_estimate_the_depth_and_the_commanded_effort(rig: Rig) -> None:
    vehicle = rig.reports.chain.vehicle
    fwd = tuple(j.max_forward_n for j in vehicle.thrusters)
    rig.outputs.command = command(jet_pulses(rig, (fwd[0], fwd[1], 0.0, 0.0)))
    rig.nav.depth.reset(depth_m=1.5, depth_rate_m_s=0.25)
    nav = dataclasses.replace(rig.nav.nav_state(), yaw_rad=math.radians(30.0), surge_m_s=0.2)
    message = rig.reports.build("vfr_hud", 0.0, nav)
    assert message is not None
    f = message[1]
    assert (f["heading"], f["throttle"]) == (30, 50)
    assert f["groundspeed"] == pytest.approx(0.2) and f["airspeed"] == pytest.approx(0.2)
    assert f["alt"] == pytest.approx(rig.nav.home_settings.alt_m - 1.5)
    assert f["climb"] == pytest.approx(-0.25)


def test_positions_are_about_the_configured_surface_altitude() -> None:
    # given a home set in the config, on a lake whose surface is 372.5 m above sea level
    home = HomeSettings(source="config", lat_deg=46.5, lon_deg=6.6, alt_m=372.5)
    rig = make_rig(dataclasses.replace(CONFIG, home=home))
    rig.nav.depth.reset(depth_m=2.0)
    nav = rig.nav.nav_state()
    position = rig.reports.build("global_position_int", 0.0, nav)
    home_position = rig.reports.build("home_position", 0.0, nav)
    hud = rig.reports.build("vfr_hud", 0.0, nav)
    assert position is not None and home_position is not None and hud is not None
    # then GLOBAL_POSITION_INT's alt is AMSL and relative_alt is minus the depth, HOME_POSITION
    # is at the surface, and VFR_HUD's alt is GLOBAL_POSITION_INT's in m
    assert (position[1]["alt"], position[1]["relative_alt"]) == (370_500, -2_000)
    assert home_position[1]["altitude"] == 372_500
    assert hud[1]["alt"] == pytest.approx(370.5)


def test_battery_status_waits_for_the_board_and_follows_the_failsafe(rig: Rig) -> None:
    def status() -> dict[str, object] | None:
        message = rig.reports.build("battery_status", 0.0, rig.nav.nav_state())
        return None if message is None else message[1]

    # given no battery report yet, then there is no BATTERY_STATUS to send
    assert status() is None
    # given the board's report before the first step, then its values, the state undefined
    rig.outputs.battery = BatterySample(voltage_v=16.2, remaining_pct=90, current_a=1.5)
    first = status()
    assert first is not None
    assert first["charge_state"] == MavBatteryChargeState.UNDEFINED
    assert first["voltages"] == [16200] + [65535] * 9
    assert (first["current_battery"], first["battery_remaining"]) == (150, 90)
    # given a step: OK, and CRITICAL while the battery failsafe is active
    rig.outputs.decision = decision(armed=True)
    assert (status() or {})["charge_state"] == MavBatteryChargeState.OK
    rig.outputs.decision = decision(armed=True, active=("battery",))
    assert (status() or {})["charge_state"] == MavBatteryChargeState.CRITICAL
    rig.outputs.decision = decision(armed=True, active=("depth",))
    assert (status() or {})["charge_state"] == MavBatteryChargeState.OK


def test_extended_sys_state_follows_the_arming(rig: Rig) -> None:
    def landed() -> object:
        message = rig.reports.build("extended_sys_state", 0.0, rig.nav.nav_state())
        assert message is not None
        return message[1]["landed_state"]

    assert landed() == MavLandedState.UNDEFINED  # no step yet
    rig.outputs.decision = decision(armed=False)
    assert landed() == MavLandedState.ON_GROUND
    rig.outputs.decision = decision(armed=True)
    assert landed() == MavLandedState.IN_AIR


def test_a_step_sends_the_new_streams_once_each(rig: Rig) -> None:
    rig.outputs.battery = BatterySample(voltage_v=12.6, remaining_pct=None)
    rig.reports.step(0.0, rig.nav.nav_state())
    names = [name for name, _ in rig.sent]
    assert {"vfr_hud", "battery_status", "extended_sys_state"} <= set(names)
    assert len(names) == len(set(names))
