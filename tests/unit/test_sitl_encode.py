"""SI readings to MAVLink's scaled integers, with known inputs."""

from __future__ import annotations

import math

import pytest

from sitl import encode
from sitl.plant import PlantState
from sitl.sensors import (
    AttitudeReading,
    BatteryReading,
    FixReading,
    ImuReading,
    PressureReading,
)


def test_scaled_imu_is_in_mg_mrad_s_and_mgauss() -> None:
    r = ImuReading(
        accel_mps2=(0.0, 9.80665 / 2, -9.80665),
        gyro_rad_s=(0.001, -0.5, 0.25),
        mag_gauss=(0.2, -0.05, 0.4),
    )
    f = encode.scaled_imu(1.234, r)
    assert (f["xacc"], f["yacc"], f["zacc"]) == (0, 500, -1000)
    assert (f["xgyro"], f["ygyro"], f["zgyro"]) == (1, -500, 250)
    assert (f["xmag"], f["ymag"], f["zmag"]) == (200, -50, 400)
    assert f["time_boot_ms"] == 1234


def test_scaled_imu_saturates_instead_of_wrapping() -> None:
    r = ImuReading(
        accel_mps2=(1e6, -1e6, 0.0), gyro_rad_s=(100.0, 0.0, 0.0), mag_gauss=(0.0, 0.0, 0.0)
    )
    f = encode.scaled_imu(0.0, r)
    assert (f["xacc"], f["yacc"], f["xgyro"]) == (32767, -32768, 32767)


def test_gps_raw_int_is_in_dege7_mm_and_cm_s() -> None:
    r = FixReading(
        fix_type=3,
        lat_deg=39.96,
        lon_deg=116.3,
        alt_m=-0.5,
        h_acc_m=0.02,
        v_acc_m=0.03,
        ground_speed_m_s=0.25,
        course_rad=math.pi / 2,
        satellites=10,
    )
    f = encode.gps_raw_int(2.5, r)
    assert (f["lat"], f["lon"], f["alt"]) == (399600000, 1163000000, -500)
    assert (f["h_acc"], f["v_acc"]) == (20, 30)
    assert (f["vel"], f["cog"]) == (25, 9000)
    assert f["time_usec"] == 2_500_000 and f["fix_type"] == 3 and f["satellites_visible"] == 10


def test_gps_raw_int_without_a_fix_has_no_position() -> None:
    nan = float("nan")
    r = FixReading(
        fix_type=1,
        lat_deg=nan,
        lon_deg=nan,
        alt_m=nan,
        h_acc_m=math.inf,
        v_acc_m=math.inf,
        ground_speed_m_s=nan,
        course_rad=nan,
        satellites=0,
    )
    f = encode.gps_raw_int(0.0, r)
    assert (f["lat"], f["lon"], f["fix_type"], f["satellites_visible"]) == (0, 0, 1, 0)
    assert (f["eph"], f["vel"], f["cog"]) == (65535, 65535, 65535)
    assert f["h_acc"] == 2**32 - 1


def test_scaled_pressure_is_in_hpa_and_cdegc() -> None:
    f = encode.scaled_pressure(0.1, PressureReading(press_abs_pa=106230.0, temperature_c=20.5))
    assert f["press_abs"] == pytest.approx(1062.30)
    assert f["temperature"] == 2050 and f["time_boot_ms"] == 100


def test_sys_status_battery_is_in_mv_ca_and_percent() -> None:
    f = encode.sys_status(BatteryReading(voltage_v=16.774, current_a=0.5, remaining_pct=99.6))
    assert (f["voltage_battery"], f["current_battery"], f["battery_remaining"]) == (16774, 50, 100)


def test_attitude_and_sim_state_carry_radians_and_the_true_state() -> None:
    f = encode.attitude(
        0.02,
        AttitudeReading(
            roll_rad=0.0,
            pitch_rad=0.0,
            yaw_rad=-3.0,
            rollspeed_rad_s=0.0,
            pitchspeed_rad_s=0.0,
            yawspeed_rad_s=0.1,
        ),
    )
    assert (f["yaw"], f["yawspeed"], f["time_boot_ms"]) == (-3.0, 0.1, 20)
    state = PlantState(
        north_m=1.0,
        east_m=2.0,
        depth_m=0.3,
        heading_rad=2 * math.pi + 0.5,
        surge_m_s=0.2,
        sway_m_s=0.0,
        heave_m_s=0.0,
        yaw_rate_rad_s=0.1,
        thrust_n=(0.0, 0.0, 0.0, 0.0),
    )
    s = encode.sim_state(state, 39.96, 116.3, 0.0)
    assert s["yaw"] == pytest.approx(0.5)
    assert s["alt"] == pytest.approx(-0.3)
    assert s["vn"] == pytest.approx(0.2 * math.cos(0.5))
    assert s["lat"] > 39.96 and s["lon"] > 116.3  # north and east of home
    assert s["lat_int"] == round(s["lat"] * 1e7)


def test_statustext_is_ascii_and_at_most_50_characters() -> None:
    f = encode.statustext(4, "ü" + "x" * 80)
    assert len(f["text"]) == 50 and f["text"].startswith(b"?")
