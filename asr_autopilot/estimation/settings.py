"""Settings of the navigation: the EKF's, what the vehicle's messages mean, and home.

:class:`EkfSettings` (process noise, initial covariance, gates, convergence),
:class:`VehicleIoSettings` (which pressure message is depth,
where the heading comes from, the rates asked of the board) and
:class:`HomeSettings` (where home is taken) are read by the estimator and the
navigator beside it; the loaders in :mod:`asr_autopilot.settings` only fill them in.

Each setting is declared with :func:`asr_autopilot.schema.param` (unit, range, meaning);
the process noises are the spectral densities of the white noises of the model in
:mod:`asr_autopilot.estimation.ekf`.

Tuning of the defaults. The model-error accelerations (0.03 m/s^2/sqrt(Hz) surge,
0.05 rad/s^2/sqrt(Hz) yaw) were chosen so that the filter stays consistent against a
truth whose model differs the way asr-sitl's default plant does (M_u x 1.1, M_r x 1.15,
damping x 0.9) on top of a white disturbance of 0.02 / 0.05: mean NEES 5.6-8.5 over 20
runs with a 15 s fix outage and no outage sample outside the 3-sigma ellipse; a filter
at the truth's own 0.02 / 0.05 reached NEES 12 at the end of the outage with 3 % of
the outage samples outside the ellipse. The random walks are
small because the gyro bias and the current are constant over a run: 1e-5 rad/s/sqrt(s)
lets the bias drift 0.6 mrad/s in an hour, 1e-4 m/s/sqrt(s) the current 6 mm/s.
Measurement defaults are the pool sensor profile's (config/sensors/pool.toml).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from asr_autopilot.errors import SettingError
from asr_autopilot.estimation.measurements import N_EKF_STATE, EkfIndex, FloatArray
from asr_autopilot.schema import param
from asr_autopilot.vehicle.model import SwayModel

_I = EkfIndex


@dataclass(frozen=True)
class EkfSettings:
    """Process noise, initial covariance, measurement defaults, gates and convergence."""

    surge_accel_noise_m_s2_rthz: float = param(
        0.03,
        unit="m/s^2/sqrt(Hz)",
        doc="w_u: white surge acceleration the model does not explain (model error)",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )
    yaw_accel_noise_rad_s2_rthz: float = param(
        0.05,
        unit="rad/s^2/sqrt(Hz)",
        doc="w_r: white yaw acceleration the model does not explain (model error)",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )
    position_noise_m_s_rthz: float = param(
        0.0,
        unit="m/s/sqrt(Hz)",
        doc="w_p: white velocity on north and east the model does not explain (sway slip "
        "in turns, waves); 0 = the 3-DOF model's kinematics are exact",
        lo=0.0,
        hi=10.0,
    )
    sway_coupling: float = param(
        0.0,
        unit="-",
        doc="c M_u / M_v of the sway the turning robot slips into, v' = -c (M_u/M_v) u r "
        "- (a + b|v|) v (eq. 5's C(v), which eq. 8 drops); 0 = no sway",
        lo=0.0,
        hi=10.0,
    )
    sway_damping_per_s: float = param(
        0.4, unit="1/s", doc="a = d_v / M_v: linear sway damping over sway mass", lo=0.0, hi=100.0
    )
    sway_quad_damping_per_m: float = param(
        1.8,
        unit="1/m",
        doc="b = Y_v / M_v: quadratic sway damping over sway mass",
        lo=0.0,
        hi=1000.0,
    )
    gyro_bias_random_walk_rad_s_rths: float = param(
        1e-5,
        unit="rad/s/sqrt(s)",
        doc="w_b: random walk of the z gyro bias",
        lo=0.0,
        hi=1.0,
    )
    current_random_walk_m_s_rths: float = param(
        1e-4,
        unit="m/s/sqrt(s)",
        doc="w_c: random walk of each current component",
        lo=0.0,
        hi=1.0,
    )
    initial_position_sigma_m: float = param(
        10.0, unit="m", doc="1-sigma of north and east at reset", lo=0.0, lo_open=True, hi=1e5
    )
    initial_yaw_sigma_rad: float = param(
        math.pi, unit="rad", doc="1-sigma of heading at reset", lo=0.0, lo_open=True, hi=10.0
    )
    initial_surge_sigma_m_s: float = param(
        0.3, unit="m/s", doc="1-sigma of surge speed at reset", lo=0.0, lo_open=True, hi=10.0
    )
    initial_yaw_rate_sigma_rad_s: float = param(
        0.3, unit="rad/s", doc="1-sigma of yaw rate at reset", lo=0.0, lo_open=True, hi=10.0
    )
    initial_gyro_bias_sigma_rad_s: float = param(
        0.02, unit="rad/s", doc="1-sigma of the gyro bias at reset", lo=0.0, lo_open=True, hi=1.0
    )
    initial_current_sigma_m_s: float = param(
        0.1,
        unit="m/s",
        doc="1-sigma of each current component at reset",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )
    position_sigma_m: float = param(
        0.02,
        unit="m",
        doc="default 1-sigma per axis of a position fix (when the caller gives none)",
        lo=0.0,
        lo_open=True,
        hi=1e3,
    )
    yaw_sigma_rad: float = param(
        0.01,
        unit="rad",
        doc="default 1-sigma of a heading measurement",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )
    gyro_sigma_rad_s: float = param(
        0.002,
        unit="rad/s",
        doc="default 1-sigma of a z gyro sample",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )
    gate_probability: float = param(
        0.9973,
        unit="-",
        doc="chi-square gate: reject when the NIS exceeds this quantile for the dimension",
        lo=0.5,
        hi=0.999999,
    )
    converged_position_sigma_m: float = param(
        0.1,
        unit="m",
        doc="converged() needs the position semi-major 1-sigma below this",
        lo=0.0,
        lo_open=True,
        hi=1e3,
    )
    converged_fix_ratio: float = param(
        0.5,
        unit="-",
        doc="converged() also accepts a position 1-sigma below this times the last fix's "
        "own 1-sigma (GPS_RAW_INT h_acc, or position_sigma_m)",
        lo=0.0,
        hi=10.0,
    )
    converged_yaw_sigma_rad: float = param(
        0.05,
        unit="rad",
        doc="converged() needs the heading 1-sigma below this",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )
    max_substep_s: float = param(
        0.05,
        unit="s",
        doc="longest RK4 substep of the prediction (longer dt are split)",
        lo=0.0,
        lo_open=True,
        hi=1.0,
    )

    def __post_init__(self) -> None:
        if not self.converged_position_sigma_m < self.initial_position_sigma_m:
            raise SettingError(
                "converged_position_sigma_m",
                f"{self.converged_position_sigma_m} must be below initial_position_sigma_m "
                f"{self.initial_position_sigma_m}, or the filter reports convergence at reset",
            )
        if not self.converged_yaw_sigma_rad < self.initial_yaw_sigma_rad:
            raise SettingError(
                "converged_yaw_sigma_rad",
                f"{self.converged_yaw_sigma_rad} must be below initial_yaw_sigma_rad "
                f"{self.initial_yaw_sigma_rad}, or the filter reports convergence at reset",
            )

    def sway_model(self) -> SwayModel | None:
        """The same sway for the MPC's prediction (None when off).

        The surge coupling k_u = M_v / M_u is taken equal to k_v = M_u / M_v: a sphere's
        added mass is the same in every direction, so both are 1 (times the coupling).
        """
        if self.sway_coupling == 0.0:
            return None
        return SwayModel(
            coupling=self.sway_coupling,
            surge_coupling=self.sway_coupling,
            damping_per_s=self.sway_damping_per_s,
            quad_damping_per_m=self.sway_quad_damping_per_m,
        )

    def initial_covariance(self) -> FloatArray:
        """P0 = diag of the squared initial sigmas."""
        sig = np.empty(N_EKF_STATE)
        sig[[_I.NORTH, _I.EAST]] = self.initial_position_sigma_m
        sig[_I.YAW] = self.initial_yaw_sigma_rad
        sig[_I.SURGE] = self.initial_surge_sigma_m_s
        sig[_I.YAW_RATE] = self.initial_yaw_rate_sigma_rad_s
        sig[_I.GYRO_BIAS] = self.initial_gyro_bias_sigma_rad_s
        sig[[_I.CURRENT_NORTH, _I.CURRENT_EAST]] = self.initial_current_sigma_m_s
        out: FloatArray = np.diag(sig * sig)
        return out

    def process_noise_density(self) -> FloatArray:
        """Q_c: the continuous white-noise spectral densities on the state derivatives."""
        q = np.zeros(N_EKF_STATE)
        q[[_I.NORTH, _I.EAST]] = self.position_noise_m_s_rthz
        q[_I.SURGE] = self.surge_accel_noise_m_s2_rthz
        q[_I.YAW_RATE] = self.yaw_accel_noise_rad_s2_rthz
        q[_I.GYRO_BIAS] = self.gyro_bias_random_walk_rad_s_rths
        q[[_I.CURRENT_NORTH, _I.CURRENT_EAST]] = self.current_random_walk_m_s_rths
        out: FloatArray = np.diag(q * q)
        return out


PRESSURE_MESSAGES = ("scaled_pressure", "scaled_pressure2", "scaled_pressure3")
"""The SCALED_PRESSURE instances a depth sensor can arrive in (ArduSub: an external
Bar30 on the second barometer bus arrives as SCALED_PRESSURE2)."""


@dataclass(frozen=True)
class VehicleIoSettings:
    """What the autopilot reads from the I/O board and asks it to send."""

    pressure_message: str = param(
        "scaled_pressure",
        unit="-",
        doc="which SCALED_PRESSURE instance carries the depth sensor",
        choices=PRESSURE_MESSAGES,
    )
    heading_source: str = param(
        "attitude",
        unit="-",
        doc="heading from the board's ATTITUDE yaw, or from the SCALED_IMU magnetometer",
        choices=("attitude", "mag"),
    )
    min_fix_type: int = param(
        3, unit="-", doc="GPS_RAW_INT fix_type a position fix needs (3 = 3D)", lo=2, hi=8
    )
    late_sample_s: float = param(
        0.1,
        unit="s",
        doc="a sample older than the estimate by up to this is fused as if current; "
        "older ones are dropped",
        lo=0.0,
        hi=1.0,
    )
    fix_reset_count: int = param(
        10,
        unit="fixes",
        doc="consecutive position fixes the EKF's gate rejects before the position is "
        "reset to the fix (the estimate, not the fixes, has gone astray)",
        lo=1,
        hi=10000,
    )
    turn_reset_count: int = param(
        25,
        unit="samples",
        doc="consecutive heading or gyro samples the EKF's gate rejects before the heading "
        "and yaw rate are reset to the sensors (0.5 s of a 50 Hz stream)",
        lo=1,
        hi=10000,
    )
    imu_hz: float = param(
        50.0, unit="Hz", doc="SCALED_IMU rate requested from the board", lo=1.0, hi=1000.0
    )
    attitude_hz: float = param(
        50.0, unit="Hz", doc="ATTITUDE rate requested from the board", lo=1.0, hi=1000.0
    )
    position_hz: float = param(
        10.0, unit="Hz", doc="GPS_RAW_INT rate requested from the board", lo=0.1, hi=100.0
    )
    pressure_hz: float = param(
        10.0, unit="Hz", doc="SCALED_PRESSURE rate requested from the board", lo=0.1, hi=100.0
    )
    battery_hz: float = param(
        2.0, unit="Hz", doc="SYS_STATUS rate requested from the board", lo=0.1, hi=100.0
    )
    servo_hz: float = param(
        5.0,
        unit="Hz",
        doc="SERVO_OUTPUT_RAW rate requested from the board (the pulses it applies, "
        "compared with the commands: failsafe thruster_timeout_s)",
        lo=0.1,
        hi=100.0,
    )


@dataclass(frozen=True)
class HomeSettings:
    """Where the local NED origin is."""

    source: str = param(
        "fix",
        unit="-",
        doc="fix: where the first fix_count fixes put the robot at the first (a line "
        "through them, or their mean when it did not move); config: lat_deg/lon_deg below",
        choices=("fix", "config"),
    )
    lat_deg: float = param(0.0, unit="deg", doc="home latitude (source = config)", lo=-90, hi=90)
    lon_deg: float = param(0.0, unit="deg", doc="home longitude (source = config)", lo=-180, hi=180)
    fix_count: int = param(
        10, unit="fixes", doc="fixes home is fitted to (source = fix)", lo=1, hi=1000
    )
    alt_m: float = param(
        0.0,
        unit="m",
        doc="altitude (AMSL) of the water surface at home, either source; default the "
        "sensor profile's home_alt_m (GLOBAL_POSITION_INT.alt = alt_m - depth)",
        lo=-1e3,
        hi=1e4,
    )
