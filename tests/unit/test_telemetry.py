"""asr_autopilot.io.telemetry's builders: every field in MAVLink's unit, encodable by
pymavlink's own packer, and decoded back as sent; the [telemetry] rates and the streams
they set; the board's battery current from SYS_STATUS."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from asr_autopilot.errors import ConfigError
from asr_autopilot.estimation import known_nav_state
from asr_autopilot.estimation.navigator import Home
from asr_autopilot.estimation.samples import BatterySample
from asr_autopilot.geodesy import ned_to_geodetic
from asr_autopilot.io import telemetry, vehicle_messages
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import (
    BATTERY_STATUS_CELLS,
    BATTERY_STATUS_EXT_CELLS,
    MavBatteryChargeState,
    MavLandedState,
    MavVtolState,
    MessageId,
)
from asr_autopilot.node.streams import STREAM_IDS, Streams, default_intervals_s
from asr_autopilot.settings.autopilot import TelemetrySettings, load_autopilot
from asr_autopilot.settings.config import config_dir

UINT16_MAX = 65535
INT16_MAX = 32767
HOME = Home(lat_deg=39.96, lon_deg=116.30)


def wire(message: Message) -> dict[str, Any]:
    """``message`` packed by pymavlink (which refuses a value out of its field's type)
    and decoded again: the fields as a ground station reads them."""
    name, fields = message
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    frame = getattr(mav, f"{name}_encode")(**fields).pack(mav)
    decoded = mav.decode(bytearray(frame))
    assert decoded.get_type() == name.upper()
    return {f: getattr(decoded, f) for f in decoded.get_fieldnames()}


def units(name: str) -> dict[str, str]:
    """pymavlink's units of message ``name``'s fields (common.xml's)."""
    cls = mavlink.mavlink_map[int(MessageId[name.upper()])]
    return dict(cls.fieldunits_by_name)


# ------------------------------------------------------------------ VFR_HUD
def test_vfr_hud_fields_are_in_mavlinks_units() -> None:
    assert units("vfr_hud") == {
        "airspeed": "m/s",
        "groundspeed": "m/s",
        "heading": "deg",
        "throttle": "%",
        "alt": "m",
        "climb": "m/s",
    }
    # given a robot heading 100 deg at 0.3 m/s surge, slipping 0.04 m/s to starboard, in a
    # current of 0.1 m/s to the north, 2.5 m deep and rising at 0.2 m/s, home's surface
    # 120 m above sea level, its jets at 37.4 % effort
    yaw = math.radians(100.0)
    nav = known_nav_state(yaw_rad=yaw, surge_m_s=0.3, sway_m_s=0.04, current_north_m_s=0.1)
    f = wire(telemetry.vfr_hud(nav, 37.4, home_alt_m=120.0, depth_m=2.5, depth_rate_m_s=-0.2))
    # then airspeed is the speed through the water, groundspeed the speed over ground
    assert f["airspeed"] == pytest.approx(math.hypot(0.3, 0.04), rel=1e-6)
    north = 0.3 * math.cos(yaw) - 0.04 * math.sin(yaw) + 0.1
    east = 0.3 * math.sin(yaw) + 0.04 * math.cos(yaw)
    assert f["groundspeed"] == pytest.approx(math.hypot(north, east), rel=1e-6)
    # heading in whole degrees, throttle in whole percent, altitude AMSL, climb up
    assert (f["heading"], f["throttle"]) == (100, 37)
    assert f["alt"] == pytest.approx(117.5)
    assert f["climb"] == pytest.approx(0.2)


@pytest.mark.parametrize(
    ("yaw_deg", "heading"), [(-0.4, 0), (-90.0, 270), (179.6, 180), (-179.6, 180), (359.7, 0)]
)
def test_vfr_hud_heading_is_0_to_359_from_north(yaw_deg: float, heading: int) -> None:
    nav = known_nav_state(yaw_rad=math.radians(yaw_deg))
    assert wire(telemetry.vfr_hud(nav, 0.0, 0.0, 0.0, 0.0))["heading"] == heading


@pytest.mark.parametrize(("effort", "throttle"), [(-3.0, 0), (100.4, 100), (250.0, 100)])
def test_vfr_hud_throttle_stays_in_0_to_100(effort: float, throttle: int) -> None:
    assert wire(telemetry.vfr_hud(known_nav_state(), effort, 0.0, 0.0, 0.0))["throttle"] == throttle


def test_vfr_hud_of_a_non_finite_estimate_still_encodes() -> None:
    nav = known_nav_state(yaw_rad=math.nan, surge_m_s=math.inf)
    f = wire(telemetry.vfr_hud(nav, math.nan, 10.0, math.nan, math.nan))
    assert (f["heading"], f["throttle"], f["airspeed"], f["alt"], f["climb"]) == (
        0,
        0,
        0.0,
        10.0,
        0.0,
    )


# ------------------------------------------------------- GLOBAL_POSITION_INT
def test_global_position_altitude_is_home_altitude_minus_depth() -> None:
    assert units("global_position_int")["alt"] == "mm"
    assert units("global_position_int")["relative_alt"] == "mm"
    # given a robot 3 m north and 4 m east of home, 2.345 m deep and descending 0.1 m/s,
    # heading 45 deg at 0.2 m/s surge, the surface at home 120 m above sea level
    nav = known_nav_state(north_m=3.0, east_m=4.0, yaw_rad=math.radians(45.0), surge_m_s=0.2)
    f = wire(telemetry.global_position_int(12.5, nav, HOME, 120.0, 2.345, 0.1))
    # then alt is mm above mean sea level, relative_alt mm above home (both below 0 m of
    # water: the first version sent minus the depth as both)
    assert f["alt"] == 120_000 - 2_345
    assert f["relative_alt"] == -2_345
    lat, lon = ned_to_geodetic(3.0, 4.0, HOME.lat_deg, HOME.lon_deg)
    assert (f["lat"], f["lon"]) == (round(lat * 1e7), round(lon * 1e7))
    v = 0.2 * math.sqrt(0.5) * 100.0
    assert (f["vx"], f["vy"], f["vz"]) == (round(v), round(v), 10)  # cm/s, z down
    assert (f["hdg"], f["time_boot_ms"]) == (4500, 12500)


def test_global_position_at_a_lake_below_sea_level() -> None:
    f = wire(telemetry.global_position_int(0.0, known_nav_state(), HOME, -430.5, 1.0, 0.0))
    assert (f["alt"], f["relative_alt"]) == (-431_500, -1_000)


def test_home_position_altitude_is_the_surface_at_home() -> None:
    assert units("home_position")["altitude"] == "mm"
    f = wire(telemetry.home_position(HOME, 120.25))
    assert (f["latitude"], f["longitude"], f["altitude"]) == (399600000, 1163000000, 120250)
    assert (f["x"], f["y"], f["z"]) == (0.0, 0.0, 0.0)


# ------------------------------------------------------------- BATTERY_STATUS
def test_battery_status_fields_are_in_mavlinks_units() -> None:
    u = units("battery_status")
    assert (u["voltages"], u["current_battery"], u["battery_remaining"]) == ("mV", "cA", "%")
    assert (u["temperature"], u["current_consumed"], u["energy_consumed"]) == (
        "cdegC",
        "mAh",
        "hJ",
    )
    cls = mavlink.MAVLink_battery_status_message
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    assert (lengths["voltages"], lengths["voltages_ext"]) == (
        BATTERY_STATUS_CELLS,
        BATTERY_STATUS_EXT_CELLS,
    )


def test_battery_status_carries_the_pack_voltage_in_the_first_cell() -> None:
    # given the board's 4S pack at 15.204 V drawing 3.21 A, 80 % left, no failsafe
    battery = BatterySample(voltage_v=15.204, remaining_pct=80, current_a=3.21)
    f = wire(telemetry.battery_status(battery, MavBatteryChargeState.OK))
    # then the cells are not invented: the pack voltage is cell 0, no other cell is
    assert list(f["voltages"]) == [15204] + [UINT16_MAX] * 9
    assert list(f["voltages_ext"]) == [0, 0, 0, 0]  # "not supported", common.xml says
    assert (f["current_battery"], f["battery_remaining"]) == (321, 80)
    assert f["charge_state"] == MavBatteryChargeState.OK
    # what nobody measures is sent as unknown
    assert (f["temperature"], f["current_consumed"], f["energy_consumed"]) == (INT16_MAX, -1, -1)
    assert (f["time_remaining"], f["mode"], f["fault_bitmask"]) == (0, 0, 0)
    assert (f["id"], f["battery_function"], f["type"]) == (0, 0, 0)


def test_battery_status_of_what_the_board_does_not_know() -> None:
    f = wire(telemetry.battery_status(BatterySample(None, None), MavBatteryChargeState.UNDEFINED))
    assert list(f["voltages"]) == [UINT16_MAX] * BATTERY_STATUS_CELLS
    assert (f["current_battery"], f["battery_remaining"], f["charge_state"]) == (-1, -1, 0)


def test_a_pack_over_65_v_spills_into_the_next_cells() -> None:
    # common.xml: cell 0 at UINT16_MAX - 1 and the rest in cell 1 (ArduPilot does so)
    f = wire(telemetry.battery_status(BatterySample(70.0, None), MavBatteryChargeState.OK))
    assert list(f["voltages"][:3]) == [65534, 70000 - 65534, UINT16_MAX]
    assert sum(v for v in f["voltages"] if v != UINT16_MAX) == 70000


def test_a_current_beyond_int16_is_clamped_not_wrapped() -> None:
    f = wire(telemetry.battery_status(BatterySample(12.0, 50, 400.0), MavBatteryChargeState.OK))
    assert f["current_battery"] == INT16_MAX


def test_the_boards_current_comes_in_from_sys_status_and_goes_out_in_both() -> None:
    # given the board's SYS_STATUS with its current (cA) and without one (-1)
    known = vehicle_messages.battery(
        {"voltage_battery": 12600, "current_battery": 250, "battery_remaining": 60}
    )
    unknown = vehicle_messages.battery(
        {"voltage_battery": 12600, "current_battery": -1, "battery_remaining": 60}
    )
    assert known.current_a == pytest.approx(2.5)
    assert unknown.current_a is None
    assert vehicle_messages.battery({"voltage_battery": 12600}).current_a is None
    # then our SYS_STATUS passes the current on (it sent -1 always before)
    assert wire(telemetry.sys_status(known, 0, 0, 0))["current_battery"] == 250
    assert wire(telemetry.sys_status(unknown, 0, 0, 0))["current_battery"] == -1
    assert wire(telemetry.sys_status(None, 0, 0, 0))["current_battery"] == -1


# --------------------------------------------------------- EXTENDED_SYS_STATE
@pytest.mark.parametrize(
    ("armed", "landed"),
    [
        (None, MavLandedState.UNDEFINED),
        (False, MavLandedState.ON_GROUND),
        (True, MavLandedState.IN_AIR),
    ],
)
def test_extended_sys_state_is_under_way_while_armed(
    armed: bool | None, landed: MavLandedState
) -> None:
    f = wire(telemetry.extended_sys_state(armed))
    assert (f["vtol_state"], f["landed_state"]) == (MavVtolState.UNDEFINED, landed)


# ---------------------------------------------------------- rates and streams
def test_every_telemetry_rate_key_is_a_stream_with_its_mavlink_id() -> None:
    keys = [f.name for f in dataclasses.fields(TelemetrySettings)]
    assert set(default_intervals_s(TelemetrySettings())) == set(STREAM_IDS)
    assert len(keys) == len(STREAM_IDS)
    streams = Streams(TelemetrySettings(), min_interval_s=0.05)
    for name, mid in (("vfr_hud", 74), ("battery_status", 147), ("extended_sys_state", 245)):
        assert STREAM_IDS[name] == mid == mavlink.mavlink_map[mid].id
        assert mavlink.mavlink_map[mid].msgname == name.upper()
        assert streams.name_of(mid) == name  # SET_MESSAGE_INTERVAL and REQUEST_MESSAGE


def test_the_new_streams_run_at_their_configured_rates(tmp_path: Path) -> None:
    path = tmp_path / "autopilot.toml"
    path.write_text(
        "[telemetry]\nvfr_hud_hz = 2.0\nbattery_status_hz = 0.5\nextended_sys_state_hz = 0.0\n",
        encoding="utf-8",
    )
    t = load_autopilot(path).telemetry
    assert (t.vfr_hud_hz, t.battery_status_hz, t.extended_sys_state_hz) == (2.0, 0.5, 0.0)
    streams = Streams(t, min_interval_s=0.05)
    counts: dict[str, int] = {}
    for k in range(200):  # 10 s of 50 ms steps
        for name in streams.due(k * 0.05):
            counts[name] = counts.get(name, 0) + 1
    assert (counts["vfr_hud"], counts["battery_status"]) == (20, 5)
    assert "extended_sys_state" not in counts  # 0 Hz: off
    # SET_MESSAGE_INTERVAL starts it, and 0 restores the configured rate (off)
    assert streams.set_interval_us("extended_sys_state", 1e6)
    assert streams.interval_s("extended_sys_state") == 1.0
    assert streams.set_interval_us("extended_sys_state", 0)
    assert streams.interval_s("extended_sys_state") == 0.0


def test_the_shipped_rates_and_a_rate_out_of_range(tmp_path: Path) -> None:
    t = load_autopilot(config_dir() / "autopilot.toml").telemetry
    assert (t.vfr_hud_hz, t.battery_status_hz, t.extended_sys_state_hz) == (4.0, 1.0, 1.0)
    path = tmp_path / "autopilot.toml"
    path.write_text("[telemetry]\nvfr_hud_hz = 500.0\n", encoding="utf-8")
    with pytest.raises(ConfigError) as err:
        load_autopilot(path)
    assert err.value.key == "telemetry.vfr_hud_hz"
    assert "out of range" in str(err.value)


def test_home_altitude_comes_from_the_sensor_profile_unless_the_file_says(
    tmp_path: Path,
) -> None:
    (tmp_path / "sensors").mkdir()
    (tmp_path / "sensors" / "lake.toml").write_text("home_alt_m = 372.5\n", encoding="utf-8")
    path = tmp_path / "autopilot.toml"
    path.write_text('sensors = "lake"\n', encoding="utf-8")
    assert load_autopilot(path).home.alt_m == 372.5
    path.write_text('sensors = "lake"\n[home]\nalt_m = 370.0\n', encoding="utf-8")
    assert load_autopilot(path).home.alt_m == 370.0
    path.write_text("", encoding="utf-8")
    assert load_autopilot(path).home.alt_m == 0.0  # no profile: the surface is sea level
