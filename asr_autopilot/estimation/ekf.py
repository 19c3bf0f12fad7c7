"""Extended Kalman filter for the robot's planar navigation state.

State (:class:`~asr_autopilot.estimation.measurements.EkfIndex`)
x = [n, e, psi, u, r, b_g, c_n, c_e], local NED about home. Process model::

    n'   = u cos(psi) + c_n + w_p    e' = u sin(psi) + c_e + w_p  psi' = r (eqs. 3-4 + current)
    u'   = (F_u - (d11 + X_u |u|) u) / M_u + w_u                          (eqs. 6-7)
    r'   = (F_r - (d22 + N_r |r|) r) / M_r + w_r
    b_g' = w_b                       c_n' = w_c                  c_e' = w_c

under the commanded wrench tau = [F_u, F_r], with white noises w of the spectral
densities of :class:`EkfSettings`. The prediction integrates this with classic RK4 in
substeps of at most ``max_substep_s``; its transition matrix F is the exact derivative
of that RK4 map (the chain rule through the four stages, with the model's analytic
df/dx), and the discrete process noise of a substep h is the integral
int_0^h e^(A s) Q_c e^(A^T s) ds to third order in h, with A = df/dx at its start::

    Q_d = Q_c h + (A Q_c + Q_c A^T) h^2 / 2 + A Q_c A^T h^3 / 3

The h^3 term matters: heading and position are measured so often that the variance a
white acceleration puts on them in one substep (q^2 h^3 / 3) is what their estimate
error is made of; the trapezoidal (F Q_c F^T + Q_c) h / 2 overstates it 1.5 times.
Updates are the standard EKF update with chi-square innovation gating.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from asr_autopilot.angles import wrap_pi
from asr_autopilot.errors import DimensionError
from asr_autopilot.estimation.measurements import (
    ACCEPTED,
    N_EKF_STATE,
    REJECTED_GATE,
    REJECTED_INVALID,
    EkfIndex,
    EstimatorError,
    FloatArray,
    Innovation,
    KindStats,
    MeasurementKind,
    UpdateResult,
    chi2_quantile,
    gyro_innovation,
    heading_innovation,
    position_innovation,
)
from asr_autopilot.estimation.settings import EkfSettings
from asr_autopilot.vehicle.model import N_INPUT, ModelParams, drift_velocity, dynamics, jacobians

_I = EkfIndex
_MODEL = slice(0, 5)  # [n, e, psi, u, r]: the model's state, eq. 8


@dataclass(frozen=True)
class NavState:
    """The filter's estimate, local NED about home, with 1-sigma uncertainties."""

    north_m: float
    east_m: float
    yaw_rad: float
    """Heading from north, clockwise, in [-pi, pi)."""
    surge_m_s: float
    """Surge speed through the water."""
    yaw_rate_rad_s: float
    gyro_bias_rad_s: float
    current_north_m_s: float
    current_east_m_s: float
    north_sigma_m: float
    east_sigma_m: float
    position_sigma_m: float
    """Semi-major axis of the 1-sigma position ellipse."""
    yaw_sigma_rad: float
    surge_sigma_m_s: float
    yaw_rate_sigma_rad_s: float
    gyro_bias_sigma_rad_s: float
    current_north_sigma_m_s: float
    current_east_sigma_m_s: float
    converged: bool
    sway_m_s: float = 0.0
    """Sway speed through the water (positive to starboard), from the sway model."""

    def mpc_state(self) -> FloatArray:
        """The MPC's state [n, e, psi, u, r] (eq. 8)."""
        return np.array(
            [self.north_m, self.east_m, self.yaw_rad, self.surge_m_s, self.yaw_rate_rad_s]
        )

    def current_m_s(self) -> FloatArray:
        """The estimated water current [c_n, c_e], m/s."""
        return np.array([self.current_north_m_s, self.current_east_m_s])

    def drift_m_s(self) -> FloatArray:
        """Ground velocity the 3-DOF model does not have, [north, east] m/s: the current
        plus the sway R(psi) [0, v] (what the MPC's prediction carries the robot with)."""
        return drift_velocity(
            self.yaw_rad, self.current_north_m_s, self.current_east_m_s, self.sway_m_s
        )


#: NavState's fields that hold the MPC state [n, e, psi, u, r] (eq. 8), in order.
MPC_STATE_FIELDS = ("north_m", "east_m", "yaw_rad", "surge_m_s", "yaw_rate_rad_s")


def known_nav_state(mpc_state: FloatArray | None = None, **fields: float) -> NavState:
    """A converged estimate known exactly: the MPC state [n, e, psi, u, r] (eq. 8) from
    ``mpc_state``, any field given by name, every other field 0 (no uncertainty). What a
    perfect estimator reports; the benchmarks and tests that fly the controller without a
    filter start from it."""
    values = dict.fromkeys(NavState.__dataclass_fields__, 0.0)
    del values["converged"]
    if mpc_state is not None:
        values.update(zip(MPC_STATE_FIELDS, (float(v) for v in mpc_state), strict=True))
    unknown = set(fields) - set(values)
    if unknown:
        raise TypeError(f"NavState has no field {', '.join(sorted(unknown))}")
    values.update(fields)
    return NavState(converged=True, **values)


def continuous_dynamics(model: ModelParams, state: FloatArray, tau: FloatArray) -> FloatArray:
    """f(x, tau) of the EKF's process model: eq. 8 plus the current; b_g, c constant."""
    xdot = np.zeros(N_EKF_STATE)
    xdot[_MODEL] = dynamics(model, state[_MODEL], tau)
    xdot[_I.NORTH] += state[_I.CURRENT_NORTH]
    xdot[_I.EAST] += state[_I.CURRENT_EAST]
    return xdot


def continuous_jacobian(model: ModelParams, state: FloatArray) -> FloatArray:
    """df/dx of :func:`continuous_dynamics` (the model's analytic eq. 8 Jacobian + current)."""
    A = np.zeros((N_EKF_STATE, N_EKF_STATE))
    A[_MODEL, _MODEL] = jacobians(model, state[_MODEL])[0]
    A[_I.NORTH, _I.CURRENT_NORTH] = 1.0
    A[_I.EAST, _I.CURRENT_EAST] = 1.0
    return A


def _substeps(dt_s: float, max_substep_s: float) -> int:
    return max(1, math.ceil(dt_s / max_substep_s - 1e-9))


def predict_state(
    model: ModelParams, state: FloatArray, tau: FloatArray, dt_s: float, max_substep_s: float
) -> tuple[FloatArray, FloatArray]:
    """(x(t + dt), F = dx(t + dt)/dx(t)) by RK4 in equal substeps of at most max_substep_s.

    F is the exact derivative of the RK4 map: for k1..k4 at the stage points x_i with
    stage Jacobians J_i = A(x_i) (I + c_i h J_(i-1)), F_h = I + h/6 (J1 + 2 J2 + 2 J3 + J4).
    dt_s = 0 returns the state and the identity.
    """
    x, F, _ = _propagate(model, state, tau, dt_s, max_substep_s, None)
    return x, F


def _propagate(
    model: ModelParams,
    state: FloatArray,
    tau: FloatArray,
    dt_s: float,
    max_substep_s: float,
    covariance_and_noise: tuple[FloatArray, FloatArray] | None,
    drift_m_s: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """RK4 of the process model; ``drift_m_s`` is a known extra [north, east] velocity."""
    x = np.array(state, dtype=np.float64)
    eye = np.eye(N_EKF_STATE)
    F_total = eye.copy()
    P = None if covariance_and_noise is None else covariance_and_noise[0].copy()
    if dt_s == 0.0:
        return x, F_total, P
    n = _substeps(dt_s, max_substep_s)
    h = dt_s / n
    for _ in range(n):
        k1 = continuous_dynamics(model, x, tau)
        J1 = continuous_jacobian(model, x)
        x2 = x + 0.5 * h * k1
        k2 = continuous_dynamics(model, x2, tau)
        J2 = continuous_jacobian(model, x2) @ (eye + 0.5 * h * J1)
        x3 = x + 0.5 * h * k2
        k3 = continuous_dynamics(model, x3, tau)
        J3 = continuous_jacobian(model, x3) @ (eye + 0.5 * h * J2)
        x4 = x + h * k3
        k4 = continuous_dynamics(model, x4, tau)
        J4 = continuous_jacobian(model, x4) @ (eye + h * J3)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if drift_m_s is not None:
            x[:2] += h * drift_m_s
        F = eye + (h / 6.0) * (J1 + 2.0 * J2 + 2.0 * J3 + J4)
        F_total = F @ F_total
        if P is not None and covariance_and_noise is not None:
            Qc = covariance_and_noise[1]
            AQc = J1 @ Qc
            P = F @ P @ F.T + h * Qc + (0.5 * h * h) * (AQc + AQc.T) + (h**3 / 3.0) * (AQc @ J1.T)
    return x, F_total, P


def _position_sigma(P_pos: FloatArray) -> float:
    """Semi-major axis of the 1-sigma ellipse of a 2x2 covariance (its largest eigenvalue)."""
    a, b, d = float(P_pos[0, 0]), float(P_pos[0, 1]), float(P_pos[1, 1])
    half_trace = 0.5 * (a + d)
    root = math.sqrt(max(0.0, 0.25 * (a - d) ** 2 + b * b))
    return math.sqrt(max(0.0, half_trace + root))


class Ekf:
    """The navigation EKF: predict with the model under the commanded wrench, update from
    position fixes, heading and the z gyro, each gated by its chi-square NIS test.

    Pure: it takes explicit dt and measurement values, never a clock or a socket.
    """

    def __init__(self, model: ModelParams, settings: EkfSettings) -> None:
        self.model = model
        self.settings = settings
        self._Qc = settings.process_noise_density()
        self._gate = {dim: chi2_quantile(settings.gate_probability, dim) for dim in (1, 2)}
        self._counts: dict[MeasurementKind, list[int]] = {
            kind: [0, 0, 0]
            for kind in (MeasurementKind.POSITION, MeasurementKind.HEADING, MeasurementKind.GYRO)
        }
        self._x = np.zeros(N_EKF_STATE)
        self._P = settings.initial_covariance()
        self._v = 0.0
        self.fix_sigma_m = settings.position_sigma_m
        """1-sigma per axis of the last valid position fix offered (the settings' default
        before one): how well the position source itself knows where the robot is."""
        self.reset()

    def reset(
        self,
        state: FloatArray | None = None,
        covariance: FloatArray | None = None,
        sway_m_s: float = 0.0,
    ) -> None:
        """Restart from ``state`` (default zeros) and ``covariance`` (default P0 of settings)
        with the sway model at ``sway_m_s``. The statistics are kept.
        """
        x = np.zeros(N_EKF_STATE) if state is None else np.array(state, dtype=np.float64)
        P = (
            self.settings.initial_covariance()
            if covariance is None
            else np.array(covariance, dtype=np.float64)
        )
        if x.shape != (N_EKF_STATE,):
            raise DimensionError(f"state must have shape ({N_EKF_STATE},), got {x.shape}")
        if P.shape != (N_EKF_STATE, N_EKF_STATE):
            raise DimensionError(
                f"covariance must have shape ({N_EKF_STATE}, {N_EKF_STATE}), got {P.shape}"
            )
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(P))):
            raise EstimatorError("state and covariance must be finite")
        x[_I.YAW] = wrap_pi(float(x[_I.YAW]))
        self._x = x
        self._P = 0.5 * (P + P.T)
        self._v = float(sway_m_s)

    def predict(self, dt_s: float, tau: FloatArray) -> None:
        """Advance the estimate by ``dt_s`` (>= 0, vehicle time) under the wrench tau held."""
        if not (math.isfinite(dt_s) and dt_s >= 0.0):
            raise EstimatorError(f"dt_s must be finite and >= 0, got {dt_s}")
        tau = np.asarray(tau, dtype=np.float64)
        if tau.shape != (N_INPUT,):
            raise DimensionError(f"tau must have shape ({N_INPUT},), got {tau.shape}")
        if not np.all(np.isfinite(tau)):
            raise EstimatorError(f"tau must be finite, got {tau}")
        if dt_s == 0.0:
            return
        drift = self._sway_drift(dt_s)
        x, _, P = _propagate(
            self.model, self._x, tau, dt_s, self.settings.max_substep_s, (self._P, self._Qc), drift
        )
        assert P is not None
        x[_I.YAW] = wrap_pi(float(x[_I.YAW]))
        self._x = x
        self._P = 0.5 * (P + P.T)

    def _sway_drift(self, dt_s: float) -> FloatArray | None:
        """Advance the sway model over ``dt_s``; its mean [north, east] velocity then.

        The sway is not a filter state: it follows from the estimated u and r through
        v' = -k u r - (a + b|v|) v (semi-implicit Euler, stable for any dt), and enters
        the position as a known velocity; its error is part of the position noise.
        """
        s = self.settings
        if s.sway_coupling == 0.0 and self._v == 0.0:
            return None
        x = self._x
        psi, u, r = float(x[_I.YAW]), float(x[_I.SURGE]), float(x[_I.YAW_RATE])
        v0 = self._v
        damping = s.sway_damping_per_s + s.sway_quad_damping_per_m * abs(v0)
        self._v = (v0 - dt_s * s.sway_coupling * u * r) / (1.0 + dt_s * damping)
        v = 0.5 * (v0 + self._v)
        return np.array([-v * math.sin(psi), v * math.cos(psi)])

    def update_position(
        self, north_m: float, east_m: float, sigma_m: float | None = None
    ) -> UpdateResult:
        """Fuse a position fix (m, local NED) with 1-sigma ``sigma_m`` per axis."""
        sigma = self.settings.position_sigma_m if sigma_m is None else sigma_m
        if not _valid(north_m, east_m, sigma=sigma):
            return self._reject_invalid(MeasurementKind.POSITION, 2)
        self.fix_sigma_m = sigma
        return self._update(
            MeasurementKind.POSITION,
            position_innovation(self._x, self._P, north_m, east_m, sigma),
        )

    def update_heading(self, yaw_rad: float, sigma_rad: float | None = None) -> UpdateResult:
        """Fuse a heading (rad from north, clockwise: ATTITUDE yaw or heading_from_mag)."""
        sigma = self.settings.yaw_sigma_rad if sigma_rad is None else sigma_rad
        if not _valid(yaw_rad, sigma=sigma):
            return self._reject_invalid(MeasurementKind.HEADING, 1)
        return self._update(
            MeasurementKind.HEADING, heading_innovation(self._x, self._P, yaw_rad, sigma)
        )

    def update_gyro(self, yaw_rate_rad_s: float, sigma_rad_s: float | None = None) -> UpdateResult:
        """Fuse a raw z gyro sample (rad/s), which reads r + b_g."""
        sigma = self.settings.gyro_sigma_rad_s if sigma_rad_s is None else sigma_rad_s
        if not _valid(yaw_rate_rad_s, sigma=sigma):
            return self._reject_invalid(MeasurementKind.GYRO, 1)
        return self._update(
            MeasurementKind.GYRO, gyro_innovation(self._x, self._P, yaw_rate_rad_s, sigma)
        )

    def _reject_invalid(self, kind: MeasurementKind, dim: int) -> UpdateResult:
        self._counts[kind][1] += 1
        return UpdateResult(False, REJECTED_INVALID, np.full(dim, math.nan), math.nan)

    def _update(self, kind: MeasurementKind, inn: Innovation) -> UpdateResult:
        y, S, H = inn
        # 1x1 and 2x2 S: the closed-form inverse is exact and much cheaper than LAPACK's.
        if len(y) == 1:
            S_inv = np.array([[1.0 / float(S[0, 0])]])
        else:
            a, b, c, d = float(S[0, 0]), float(S[0, 1]), float(S[1, 0]), float(S[1, 1])
            S_inv = np.array([[d, -b], [-c, a]]) / (a * d - b * c)
        nis = float(y @ S_inv @ y)
        if not nis <= self._gate[len(y)]:
            self._counts[kind][2] += 1
            return UpdateResult(False, REJECTED_GATE, y, nis)
        PHt = self._P @ H.T
        K = PHt @ S_inv
        x = self._x + K @ y
        x[_I.YAW] = wrap_pi(float(x[_I.YAW]))
        P = self._P - K @ PHt.T
        self._x = x
        self._P = 0.5 * (P + P.T)
        self._counts[kind][0] += 1
        return UpdateResult(True, ACCEPTED, y, nis)

    @property
    def state(self) -> FloatArray:
        """A copy of x = [n, e, psi, u, r, b_g, c_n, c_e] (index with :class:`EkfIndex`)."""
        out: FloatArray = self._x.copy()
        return out

    @property
    def covariance(self) -> FloatArray:
        """A copy of the 8x8 state covariance P."""
        out: FloatArray = self._P.copy()
        return out

    @property
    def sway_m_s(self) -> float:
        """The sway model's speed now, m/s (positive to starboard)."""
        return self._v

    @property
    def position_sigma_m(self) -> float:
        """Semi-major axis of the 1-sigma horizontal position ellipse, m."""
        return _position_sigma(self._P[:2, :2])

    @property
    def heading_sigma_rad(self) -> float:
        """1-sigma of the heading, rad."""
        return math.sqrt(float(self._P[_I.YAW, _I.YAW]))

    def converged_position_limit_m(self) -> float:
        """The position 1-sigma below which the estimate counts as converged: the
        settings' threshold, or ``converged_fix_ratio`` times the fix's own sigma if that
        is larger (no filter gets a 1.5 m GPS below 0.1 m: it would never arm)."""
        s = self.settings
        return max(s.converged_position_sigma_m, s.converged_fix_ratio * self.fix_sigma_m)

    def converged(self) -> bool:
        """Position and heading sigmas both below their convergence thresholds."""
        return (
            self.position_sigma_m < self.converged_position_limit_m()
            and self.heading_sigma_rad < self.settings.converged_yaw_sigma_rad
        )

    @property
    def stats(self) -> Mapping[MeasurementKind, KindStats]:
        """Accepted and rejected counts per measurement kind (a snapshot)."""
        return {kind: KindStats(*c) for kind, c in self._counts.items()}

    def nav_state(self) -> NavState:
        """The estimate and its 1-sigma uncertainties as a frozen, named value."""
        x = self._x
        sig = np.sqrt(np.maximum(np.diag(self._P), 0.0))
        return NavState(
            north_m=float(x[_I.NORTH]),
            east_m=float(x[_I.EAST]),
            yaw_rad=float(x[_I.YAW]),
            surge_m_s=float(x[_I.SURGE]),
            yaw_rate_rad_s=float(x[_I.YAW_RATE]),
            gyro_bias_rad_s=float(x[_I.GYRO_BIAS]),
            current_north_m_s=float(x[_I.CURRENT_NORTH]),
            current_east_m_s=float(x[_I.CURRENT_EAST]),
            north_sigma_m=float(sig[_I.NORTH]),
            east_sigma_m=float(sig[_I.EAST]),
            position_sigma_m=self.position_sigma_m,
            yaw_sigma_rad=float(sig[_I.YAW]),
            surge_sigma_m_s=float(sig[_I.SURGE]),
            yaw_rate_sigma_rad_s=float(sig[_I.YAW_RATE]),
            gyro_bias_sigma_rad_s=float(sig[_I.GYRO_BIAS]),
            current_north_sigma_m_s=float(sig[_I.CURRENT_NORTH]),
            current_east_sigma_m_s=float(sig[_I.CURRENT_EAST]),
            converged=self.converged(),
            sway_m_s=self._v,
        )


def _valid(*values: float, sigma: float) -> bool:
    return all(math.isfinite(v) for v in values) and math.isfinite(sigma) and sigma > 0.0
