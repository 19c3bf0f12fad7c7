"""What the robot's I/O board streams and how noisy each sensor is: the sensor profile
the SITL simulates and the autopilot's estimators assume (loaded by
:mod:`asr_autopilot.settings.sensor_profile`)."""

from __future__ import annotations

from dataclasses import dataclass

from asr_autopilot.schema import param


@dataclass(frozen=True)
class SensorProfile:
    """What the robot's I/O board streams and how noisy each sensor is.

    A stream rate of 0 disables the stream. Noise values are 1-sigma of white
    Gaussian noise; the random seed is not part of the profile. The defaults are the
    ``gps`` profile.
    """

    # ---- stream rates
    heartbeat_hz: float = param(1.0, unit="Hz", doc="HEARTBEAT rate", lo=0.0, hi=1000.0)
    scaled_imu_hz: float = param(50.0, unit="Hz", doc="SCALED_IMU rate", lo=0.0, hi=1000.0)
    attitude_hz: float = param(50.0, unit="Hz", doc="ATTITUDE rate", lo=0.0, hi=1000.0)
    gps_raw_int_hz: float = param(5.0, unit="Hz", doc="GPS_RAW_INT rate", lo=0.0, hi=1000.0)
    scaled_pressure_hz: float = param(
        10.0, unit="Hz", doc="SCALED_PRESSURE rate", lo=0.0, hi=1000.0
    )
    sys_status_hz: float = param(2.0, unit="Hz", doc="SYS_STATUS (battery) rate", lo=0.0, hi=1000.0)
    servo_output_raw_hz: float = param(
        10.0, unit="Hz", doc="SERVO_OUTPUT_RAW rate", lo=0.0, hi=1000.0
    )
    sim_state_hz: float = param(
        10.0, unit="Hz", doc="SIM_STATE (ground truth) rate", lo=0.0, hi=1000.0
    )
    # ---- IMU
    accel_noise_mps2: float = param(
        0.02, unit="m/s^2", doc="accelerometer noise, each axis", lo=0.0, hi=10.0
    )
    gyro_noise_rad_s: float = param(
        0.002, unit="rad/s", doc="gyro noise, each axis (also ATTITUDE's rates)", lo=0.0, hi=1.0
    )
    gyro_bias_rad_s: tuple[float, ...] = param(
        (0.0, 0.0, 0.003),
        unit="rad/s",
        doc="constant gyro bias on (p, q, r); the EKF estimates the r one",
        lo=-1.0,
        hi=1.0,
        length=3,
    )
    mag_noise_gauss: float = param(
        0.002, unit="gauss", doc="magnetometer noise, each axis", lo=0.0, hi=1.0
    )
    mag_north_gauss: float = param(
        0.2, unit="gauss", doc="earth field, north component (horizontal field)", lo=-1.0, hi=1.0
    )
    mag_east_gauss: float = param(
        0.0, unit="gauss", doc="earth field, east component (declination)", lo=-1.0, hi=1.0
    )
    mag_down_gauss: float = param(
        0.4, unit="gauss", doc="earth field, down component (inclination)", lo=-1.0, hi=1.0
    )
    # ---- attitude (the board's AHRS)
    yaw_noise_rad: float = param(0.01, unit="rad", doc="ATTITUDE yaw noise", lo=0.0, hi=1.0)
    roll_pitch_noise_rad: float = param(
        0.002, unit="rad", doc="ATTITUDE roll and pitch noise", lo=0.0, hi=1.0
    )
    # ---- position fix
    fix_sigma_m: float = param(
        1.5, unit="m", doc="fix noise on north, east and altitude, each", lo=0.0, hi=100.0
    )
    no_fix_below_depth_m: float = param(
        0.3,
        unit="m",
        doc="deeper than this there is no fix (1000 = a fix everywhere)",
        lo=0.0,
        hi=1e4,
    )
    fix_type: int = param(3, unit="-", doc="GPS_FIX_TYPE reported with a fix (3 = 3D)", lo=2, hi=6)
    satellites: int = param(10, unit="-", doc="satellites visible with a fix", lo=0, hi=255)
    home_lat_deg: float = param(
        39.96, unit="deg", doc="latitude of the local NED origin (Beijing)", lo=-89.0, hi=89.0
    )
    home_lon_deg: float = param(
        116.30, unit="deg", doc="longitude of the local NED origin", lo=-180.0, hi=180.0
    )
    home_alt_m: float = param(
        0.0, unit="m", doc="altitude (AMSL) of the water surface at home", lo=-1e3, hi=1e4
    )
    # ---- pressure
    pressure_noise_pa: float = param(20.0, unit="Pa", doc="absolute pressure noise", lo=0.0, hi=1e4)
    water_density_kg_m3: float = param(
        1000.0, unit="kg/m^3", doc="water density (fresh 1000, sea 1025)", lo=900.0, hi=1100.0
    )
    surface_pressure_pa: float = param(
        101325.0, unit="Pa", doc="air pressure at the surface", lo=5e4, hi=1.2e5
    )
    temperature_c: float = param(
        20.0, unit="degC", doc="water temperature reported by the sensor", lo=-5.0, hi=50.0
    )
