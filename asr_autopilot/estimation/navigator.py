"""Sensor samples -> the navigation estimate, on the samples' own (vehicle) time.

:class:`Navigator` holds the planar EKF, the depth filter and home. Each sample first
advances the filters from their time to the sample's under the wrench the thrusters
are applying (:meth:`Navigator.set_wrench`), then is fused; the control step calls
:meth:`Navigator.predict_to` for its own instant. A sample a little older than the
estimate (a slower stream arriving after a faster one) is fused as if current; one
much older is dropped and counted. Time going back by more than a second is a reboot
of the vehicle: the filters keep their estimate and restart their clock there. So does
a jump forward by more than :data:`MAX_PREDICT_S` (counted): the held wrench says
nothing about minutes of silence, and one corrupt stamp (a time_boot_ms near 2^32 ms,
49 days on) would otherwise cost hours of RK4 substeps and blow up the covariance.

Home is either configured or the mean of the first fixes; until it is known no
position is fused, so the EKF cannot report convergence and arming is refused.
Pure: no sockets, no clocks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from asr_autopilot.estimation import (
    REJECTED_GATE,
    DepthFilter,
    DepthFilterSettings,
    Ekf,
    EkfIndex,
    EkfSettings,
    NavState,
    UpdateResult,
    heading_from_mag,
)
from asr_autopilot.estimation.samples import AttitudeSample, FixSample, ImuSample, PressureSample
from asr_autopilot.estimation.settings import HomeSettings, VehicleIoSettings
from asr_autopilot.geodesy import geodetic_to_ned, ned_to_geodetic
from asr_autopilot.vehicle.model import ModelParams

FloatArray = npt.NDArray[np.float64]

#: Time going back by more than this is a vehicle reboot, not a late sample, s.
REBOOT_JUMP_S = 1.0
#: Time going forward by more than this is a clock jump, not a gap to predict over, s.
MAX_PREDICT_S = 10.0
#: A fitted drift of home's fixes below this many standard errors is taken for noise.
DRIFT_SIGNIFICANCE = 3.0
#: Fewer fixes than this are averaged: too few to tell a drift from noise.
MIN_FIT_FIXES = 10


@dataclass(frozen=True)
class Home:
    """The local NED origin."""

    lat_deg: float
    lon_deg: float


@dataclass
class NavCounters:
    """Samples the navigator could not use (beside the filters' own gate counts)."""

    late_dropped: int = 0
    position_resets: int = 0
    heading_resets: int = 0
    """Times sustained gate rejections put the position back at the fix."""
    non_finite_time: int = 0
    reboots: int = 0
    time_jumps: int = 0
    """Jumps forward by more than MAX_PREDICT_S (the clock restarted, nothing predicted)."""


def home_from_fixes(fixes: list[tuple[float, float, float]]) -> Home:
    """Where the robot was at the first of ``fixes`` (t_s, lat_deg, lon_deg).

    A straight line fitted through the fixes (least squares in local metres), taken at
    the first fix's time: the plain mean would put home where the robot was half-way
    through, off by half the drift (a 0.05 m/s current over 5 s of fixes: 12 cm). But a
    line's end is twice as noisy as a mean (2/sqrt(N) against 1/sqrt(N) of a fix's
    sigma: 0.42 m against 0.21 m for 50 fixes of a 1.5 m GPS), so when the fitted drift
    is not significant on an axis (below :data:`DRIFT_SIGNIFICANCE` standard errors, with
    at least :data:`MIN_FIT_FIXES` fixes to tell) the robot is taken to have been still
    along it and that axis's fixes are averaged. Fixes without distinct finite times are
    averaged too.
    """
    t0, lat0, lon0 = fixes[0]
    t = np.array([f[0] for f in fixes]) - t0
    ne = np.array([geodetic_to_ned(f[1], f[2], lat0, lon0) for f in fixes])
    home_ne = ne.mean(axis=0)
    if len(fixes) >= MIN_FIT_FIXES and np.all(np.isfinite(t)) and float(np.ptp(t)) > 0.0:
        design = np.column_stack([np.ones_like(t), t])
        coef, *_ = np.linalg.lstsq(design, ne, rcond=None)
        residual = ne - design @ coef
        sigma = np.sqrt((residual**2).sum(axis=0) / (len(fixes) - 2))
        slope_se = sigma / math.sqrt(float(((t - t.mean()) ** 2).sum()))
        drifting = np.abs(coef[1]) > DRIFT_SIGNIFICANCE * slope_se
        home_ne = np.where(drifting, coef[0], home_ne)
    lat, lon = ned_to_geodetic(float(home_ne[0]), float(home_ne[1]), lat0, lon0)
    return Home(lat, lon)


class Navigator:
    """EKF, depth filter and home, fed with stamped samples."""

    def __init__(
        self,
        model: ModelParams,
        ekf: EkfSettings,
        depth: DepthFilterSettings,
        io: VehicleIoSettings,
        home: HomeSettings,
    ) -> None:
        self.ekf = Ekf(model, ekf)
        self.depth = DepthFilter(depth)
        self.io = io
        self.home_settings = home
        self.home: Home | None = (
            Home(home.lat_deg, home.lon_deg) if home.source == "config" else None
        )
        self._home_fixes: list[tuple[float, float, float]] = []  # (t_s, lat_deg, lon_deg)
        self._gated_fixes = 0
        self._gated_turns = 0  # consecutive gated heading or gyro samples
        self.innovations: dict[str, FloatArray] = {}
        """The latest innovation z - h(x) of each kind of measurement (for the log)."""
        self.t_s: float | None = None
        """Vehicle time of the estimate (None before the first sample)."""
        self._depth_t_s: float | None = None
        self._tau = np.zeros(2)
        self.counters = NavCounters()
        self.last_attitude: AttitudeSample | None = None
        self.last_sensor_t_s = -math.inf
        """Vehicle time of the freshest IMU or ATTITUDE sample."""

    # ----------------------------------------------------------------- setup
    def set_wrench(self, tau: FloatArray) -> None:
        """The wrench [F_u, F_r] the thrusters apply from now on (for the prediction)."""
        self._tau = np.asarray(tau, dtype=np.float64).copy()

    def reconfigure_ekf(self, settings: EkfSettings) -> None:
        """New EKF settings, keeping the estimate and its covariance."""
        state, cov, sway = self.ekf.state, self.ekf.covariance, self.ekf.sway_m_s
        fix_sigma_m = self.ekf.fix_sigma_m
        self.ekf = Ekf(self.ekf.model, settings)
        self.ekf.reset(state, cov, sway)
        self.ekf.fix_sigma_m = fix_sigma_m

    # ------------------------------------------------------------------ time
    def _advance(self, t_s: float) -> bool:
        """Bring the filters to ``t_s``; False if the sample is to be dropped."""
        if not math.isfinite(t_s):
            self.counters.non_finite_time += 1
            return False
        if self.t_s is None:
            self.t_s = t_s
            return True
        dt = t_s - self.t_s
        if 0.0 <= dt <= MAX_PREDICT_S:
            self.ekf.predict(dt, self._tau)
            self.t_s = t_s
            return True
        if -self.io.late_sample_s <= dt < 0.0:
            return True
        if dt > MAX_PREDICT_S or -dt > REBOOT_JUMP_S:  # the clock jumped: restart it there
            if dt > 0.0:
                self.counters.time_jumps += 1
            else:
                self.counters.reboots += 1
                self.last_sensor_t_s = -math.inf
            self.t_s = t_s
            self._depth_t_s = None
            return True
        self.counters.late_dropped += 1
        return False

    def predict_to(self, t_s: float) -> None:
        """Advance the estimate to the control instant ``t_s``."""
        self._advance(t_s)

    # --------------------------------------------------------------- samples
    def add_imu(self, s: ImuSample) -> None:
        """Fuse the z gyro (and the magnetometer heading when so configured)."""
        if not self._advance(s.t_s):
            return
        self.last_sensor_t_s = max(self.last_sensor_t_s, s.t_s)
        gyro = self.ekf.update_gyro(s.gyro_z_rad_s)
        heading = None
        if self.io.heading_source == "mag":
            yaw = heading_from_mag(s.mag_x_gauss, s.mag_y_gauss)
            heading = yaw if self._gated(self.ekf.update_heading(yaw), "heading") else None
        if self._gated(gyro, "gyro") or heading is not None:
            self._count_gated_turn(heading, s.gyro_z_rad_s)

    def add_attitude(self, s: AttitudeSample) -> None:
        """Fuse the AHRS yaw (when it is the heading source); keep roll and pitch."""
        if not self._advance(s.t_s):
            return
        self.last_sensor_t_s = max(self.last_sensor_t_s, s.t_s)
        self.last_attitude = s
        if self.io.heading_source == "attitude" and self._gated(
            self.ekf.update_heading(s.yaw_rad), "heading"
        ):
            self._count_gated_turn(s.yaw_rad, None)

    def _gated(self, result: UpdateResult, kind: str) -> bool:
        """Whether the gate rejected ``result``; an accepted sample ends a gated run."""
        self.innovations[kind] = result.innovation
        if result.reason == REJECTED_GATE:
            return True
        if result.accepted:
            self._gated_turns = 0
        return False

    def _count_gated_turn(self, yaw_rad: float | None, gyro_rad_s: float | None) -> None:
        """One more gated heading or gyro sample; after ``turn_reset_count`` in a row the
        heading and yaw rate are what have gone astray (a fast turn the model did not
        predict leaves them outside the gate for good), so they restart from the sensors.
        """
        self._gated_turns += 1
        if self._gated_turns < self.io.turn_reset_count:
            return
        self._gated_turns = 0
        self.counters.heading_resets += 1
        P0 = self.ekf.settings.initial_covariance()
        x, P = self.ekf.state, self.ekf.covariance
        turn = [EkfIndex.YAW, EkfIndex.YAW_RATE]
        if yaw_rad is not None:
            x[EkfIndex.YAW] = yaw_rad
        if gyro_rad_s is not None:
            x[EkfIndex.YAW_RATE] = gyro_rad_s - x[EkfIndex.GYRO_BIAS]
        P[turn, :] = 0.0
        P[:, turn] = 0.0
        P[turn, turn] = P0[turn, turn]
        self.ekf.reset(x, P, self.ekf.sway_m_s)

    def add_fix(self, s: FixSample) -> None:
        """Fuse a position fix, converted to local NED about home (or collect it for home)."""
        if not (math.isfinite(s.lat_deg) and math.isfinite(s.lon_deg)):
            self.ekf.update_position(math.nan, math.nan)  # counted as invalid
            return
        if self.home is None:
            self._home_fixes.append((s.t_s, s.lat_deg, s.lon_deg))
            if len(self._home_fixes) >= self.home_settings.fix_count:
                self.home = home_from_fixes(self._home_fixes)
            return
        if not self._advance(s.t_s):
            return
        north_m, east_m = geodetic_to_ned(
            s.lat_deg, s.lon_deg, self.home.lat_deg, self.home.lon_deg
        )
        sigma = s.h_acc_m if math.isfinite(s.h_acc_m) and s.h_acc_m > 0.0 else None
        result = self.ekf.update_position(north_m, east_m, sigma)
        self.innovations["position"] = result.innovation
        if result.reason != REJECTED_GATE:
            self._gated_fixes = 0
            return
        self._gated_fixes += 1
        if self._gated_fixes >= self.io.fix_reset_count:
            self._reset_position(north_m, east_m, sigma)

    def _reset_position(self, north_m: float, east_m: float, sigma_m: float | None) -> None:
        """Put the estimate at the fix, forgetting what tied position to the rest.

        The current, the likeliest culprit of a drift the fixes disagree with, gets its
        initial uncertainty back.
        """
        self._gated_fixes = 0
        self.counters.position_resets += 1
        settings = self.ekf.settings
        x, P = self.ekf.state, self.ekf.covariance
        sigma = settings.position_sigma_m if sigma_m is None else sigma_m
        pos = [EkfIndex.NORTH, EkfIndex.EAST]
        cur = [EkfIndex.CURRENT_NORTH, EkfIndex.CURRENT_EAST]
        x[pos] = (north_m, east_m)
        for block in (pos, cur):
            P[block, :] = 0.0
            P[:, block] = 0.0
        P[pos, pos] = sigma * sigma
        P[cur, cur] = settings.initial_current_sigma_m_s**2
        self.ekf.reset(x, P, self.ekf.sway_m_s)

    def add_pressure(self, s: PressureSample) -> None:
        """Fuse a depth sample (the depth filter keeps its own clock)."""
        if not math.isfinite(s.t_s):
            self.counters.non_finite_time += 1
            return
        if self._depth_t_s is not None and s.t_s >= self._depth_t_s:
            self.depth.predict(min(s.t_s - self._depth_t_s, MAX_PREDICT_S))  # see _advance
        elif self._depth_t_s is not None and self._depth_t_s - s.t_s > self.io.late_sample_s:
            self.counters.late_dropped += 1
            return
        self._depth_t_s = max(s.t_s, self._depth_t_s if self._depth_t_s is not None else s.t_s)
        self.depth.update_pressure(s.press_abs_pa, s.t_s)

    # --------------------------------------------------------------- reading
    def nav_state(self) -> NavState:
        """The planar estimate now."""
        return self.ekf.nav_state()

    @property
    def depth_m(self) -> float:
        """Estimated depth, m (0 until a pressure sample arrived)."""
        return self.depth.depth_m
