"""Depth from the pressure sensor: a 2-state constant-velocity Kalman filter.

Depth is not in the planar EKF's state. Hydrostatics give the measurement::

    depth = (p_abs - p_surface) / (rho g)

and the filter state x = [depth_m, depth_rate_m_s] evolves as depth' = depth_rate,
depth_rate' = w (white vertical acceleration), discretised exactly:
F = [[1, dt], [0, 1]], Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]].

A real board is not this model. ArduSub's SITL streams pressure with 14 hPa of noise
(0.14 m of water) where a Bar30 gives 0.2 hPa; with a 20 Pa noise assumed, the first
version's gate rejected 593 of 595 samples and the estimate drifted off at 0.8 m/s. So:

* the sample noise is configured from the sensor (``sensors = "<profile>"`` in the
  autopilot's file sets ``pressure_sigma_pa`` from the profile's noise);
* the gate has a floor: a sample is rejected only when y^2 > chi2 max(S, floor^2), for
  innovation y, its variance S and floor ``gate_floor_m``, so a filter grown confident
  never refuses a sample within 3 floors (at the default gate) of its estimate;
* a run of rejections longer than ``reset_after_s`` of sample time restarts the filter
  at the sample, as the position and heading estimates restart at theirs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from asr_autopilot.estimation.measurements import (
    ACCEPTED,
    REJECTED_GATE,
    REJECTED_INVALID,
    EstimatorError,
    FloatArray,
    KindStats,
    UpdateResult,
    chi2_quantile,
)
from asr_autopilot.schema import param

#: Standard gravity, m/s^2.
GRAVITY_M_S2 = 9.80665


def depth_from_pressure(
    press_abs_pa: float, water_density_kg_m3: float, surface_pressure_pa: float
) -> float:
    """Depth below the surface, m: (p_abs - p_surface) / (rho g)."""
    return (press_abs_pa - surface_pressure_pa) / (water_density_kg_m3 * GRAVITY_M_S2)


@dataclass(frozen=True)
class DepthFilterSettings:
    """Water, sensor noise, process noise, initial uncertainty and gate of the depth filter."""

    water_density_kg_m3: float = param(
        1000.0,
        unit="kg/m^3",
        doc="rho: 1000 fresh water, about 1025 sea water",
        lo=900.0,
        hi=1100.0,
    )
    surface_pressure_pa: float = param(
        101325.0, unit="Pa", doc="absolute pressure at the surface", lo=50000.0, hi=120000.0
    )
    pressure_sigma_pa: float = param(
        20.0, unit="Pa", doc="1-sigma of a pressure sample", lo=0.0, lo_open=True, hi=1e5
    )
    vertical_accel_noise_m_s2_rthz: float = param(
        0.2,
        unit="m/s^2/sqrt(Hz)",
        doc="white vertical acceleration of the constant-velocity model",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )
    initial_depth_sigma_m: float = param(
        1.0, unit="m", doc="1-sigma of depth at reset", lo=0.0, lo_open=True, hi=1e4
    )
    initial_depth_rate_sigma_m_s: float = param(
        0.5, unit="m/s", doc="1-sigma of depth rate at reset", lo=0.0, lo_open=True, hi=100.0
    )
    gate_probability: float = param(
        0.9973,
        unit="-",
        doc="chi-square gate: reject a sample whose NIS exceeds this 1-dof quantile",
        lo=0.5,
        hi=0.999999,
    )
    gate_floor_m: float = param(
        0.3,
        unit="m",
        doc="floor of the gate's innovation sigma: a sample within the gate's multiple of "
        "this is never rejected",
        lo=0.0,
        hi=100.0,
    )
    reset_after_s: float = param(
        1.0,
        unit="s",
        doc="sample time of rejections in a row after which the filter restarts at the sample",
        lo=0.0,
        lo_open=True,
        hi=60.0,
    )


class DepthFilter:
    """Depth and depth rate from absolute pressure; NaN and gated samples are rejected."""

    def __init__(self, settings: DepthFilterSettings) -> None:
        self.settings = settings
        self._gate = chi2_quantile(settings.gate_probability, 1)
        self._counts = [0, 0, 0]
        self._x = np.zeros(2)
        self._P = np.eye(2)
        self._rejected_since_t_s: float | None = None
        self.resets = 0
        """Times a run of rejections restarted the filter at a sample."""
        self.reset()

    def reset(self, depth_m: float = 0.0, depth_rate_m_s: float = 0.0) -> None:
        """Restart at (depth_m, depth_rate_m_s) with the settings' initial sigmas."""
        s = self.settings
        self._rejected_since_t_s = None
        self._x = np.array([depth_m, depth_rate_m_s], dtype=np.float64)
        self._P = np.diag([s.initial_depth_sigma_m**2, s.initial_depth_rate_sigma_m_s**2])

    def predict(self, dt_s: float) -> None:
        """Advance by ``dt_s`` (>= 0) with the constant-velocity model."""
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise EstimatorError(f"dt_s must be finite and >= 0, got {dt_s}")
        q = self.settings.vertical_accel_noise_m_s2_rthz**2
        F = np.array([[1.0, dt_s], [0.0, 1.0]])
        Q = q * np.array([[dt_s**3 / 3.0, dt_s**2 / 2.0], [dt_s**2 / 2.0, dt_s]])
        self._x = F @ self._x
        self._P = F @ self._P @ F.T + Q

    def update_pressure(
        self, press_abs_pa: float, t_s: float, sigma_pa: float | None = None
    ) -> UpdateResult:
        """Fuse one absolute pressure sample, Pa, taken at ``t_s`` (sample time, s; only
        the length of a run of rejections is read from it). The sigma defaults to the
        settings'. A sample that ends a run of gate rejections longer than
        ``reset_after_s`` restarts the filter there, and is accepted."""
        s = self.settings
        sigma = s.pressure_sigma_pa if sigma_pa is None else sigma_pa
        if not (math.isfinite(press_abs_pa) and math.isfinite(sigma) and sigma > 0.0):
            self._counts[1] += 1
            return UpdateResult(False, REJECTED_INVALID, np.array([math.nan]), math.nan)
        rho_g = s.water_density_kg_m3 * GRAVITY_M_S2
        z = depth_from_pressure(press_abs_pa, s.water_density_kg_m3, s.surface_pressure_pa)
        y = z - float(self._x[0])
        S = float(self._P[0, 0]) + (sigma / rho_g) ** 2
        nis = y * y / S
        if not y * y <= self._gate * max(S, s.gate_floor_m**2):
            since = self._rejected_since_t_s
            if not math.isfinite(t_s):  # no time to measure a run by: counted, no restart
                pass
            elif since is None or t_s < since:
                self._rejected_since_t_s = t_s
            elif t_s - since > s.reset_after_s:
                self.resets += 1
                self.reset(z)
                self._counts[0] += 1
                return UpdateResult(True, ACCEPTED, np.array([y]), nis)
            self._counts[2] += 1
            return UpdateResult(False, REJECTED_GATE, np.array([y]), nis)
        self._rejected_since_t_s = None
        K = self._P[:, 0] / S
        self._x = self._x + K * y
        P = self._P - np.outer(K, self._P[0, :])
        self._P = 0.5 * (P + P.T)
        self._counts[0] += 1
        return UpdateResult(True, ACCEPTED, np.array([y]), nis)

    @property
    def depth_m(self) -> float:
        """Estimated depth below the surface, m (positive down)."""
        return float(self._x[0])

    @property
    def depth_rate_m_s(self) -> float:
        """Estimated depth rate, m/s (positive descending)."""
        return float(self._x[1])

    @property
    def depth_sigma_m(self) -> float:
        """1-sigma of the depth, m."""
        return math.sqrt(float(self._P[0, 0]))

    @property
    def covariance(self) -> FloatArray:
        """A copy of the 2x2 covariance of [depth_m, depth_rate_m_s]."""
        out: FloatArray = self._P.copy()
        return out

    @property
    def stats(self) -> KindStats:
        """Accepted and rejected pressure samples since construction."""
        return KindStats(*self._counts)
