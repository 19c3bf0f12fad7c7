"""The 3-DOF model of the amphibious spherical robot (paper eqs. 3-9).

State ``x = [x, y, theta, u, r]`` (eq. 8): north and east position in m, heading in
rad (from north, clockwise positive), surge speed in m/s and yaw rate in rad/s.
Input ``tau = [F_u, F_r]``: surge force in N and yaw moment in N m.

Kinematics (eqs. 3-4)::

    x' = u cos(theta),   y' = u sin(theta),   theta' = r

Dynamics (eqs. 6-7), Coriolis and restoring terms dropped as in the paper::

    M_u u' = F_u - (d11 + X_u |u|) u
    M_r r' = F_r - (d22 + N_r |r|) r
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from asr_autopilot.errors import DimensionError
from asr_autopilot.schema import param

FloatArray = npt.NDArray[np.float64]

N_STATE = 5
N_INPUT = 2


class StateIndex(enum.IntEnum):
    """Named positions in the model state vector (eq. 8)."""

    NORTH = 0
    EAST = 1
    HEADING = 2
    SURGE = 3
    YAW_RATE = 4


class InputIndex(enum.IntEnum):
    """Named positions in the wrench vector tau (eq. 7)."""

    SURGE_FORCE = 0
    YAW_MOMENT = 1


@dataclass(frozen=True)
class ModelParams:
    """Rigid-body-plus-added-mass inertia and hydrodynamic damping of eq. 7.

    The paper gives no numbers; the defaults are estimates for a 0.3 m, 6 kg sphere
    (see ``config/vehicle.toml`` for the provenance of each).
    """

    mass_surge_kg: float = param(
        10.0, unit="kg", doc="M_u: mass plus surge added mass", lo=0.0, lo_open=True, hi=1e3
    )
    inertia_yaw_kg_m2: float = param(
        0.08,
        unit="kg m^2",
        doc="M_r: yaw inertia plus added inertia",
        lo=0.0,
        lo_open=True,
        hi=1e2,
    )
    damping_surge_lin_n_s_m: float = param(
        2.0, unit="N s/m", doc="d11: linear surge damping", lo=0.0, hi=1e3
    )
    damping_surge_quad_n_s2_m2: float = param(
        18.0, unit="N s^2/m^2", doc="X_u: quadratic surge damping", lo=0.0, hi=1e4
    )
    damping_yaw_lin_n_m_s: float = param(
        0.08, unit="N m s", doc="d22: linear yaw damping", lo=0.0, hi=1e2
    )
    damping_yaw_quad_n_m_s2: float = param(
        0.02, unit="N m s^2", doc="N_r: quadratic yaw damping", lo=0.0, hi=1e2
    )

    def terminal_surge_speed_m_s(self, surge_force_n: float) -> float:
        """Steady surge speed under constant force: d11 u + X_u u|u| = F (eq. 6, u' = 0)."""
        return _terminal_speed(
            surge_force_n, self.damping_surge_lin_n_s_m, self.damping_surge_quad_n_s2_m2
        )

    def terminal_yaw_rate_rad_s(self, yaw_moment_n_m: float) -> float:
        """Steady yaw rate under constant moment: d22 r + N_r r|r| = F_r."""
        return _terminal_speed(
            yaw_moment_n_m, self.damping_yaw_lin_n_m_s, self.damping_yaw_quad_n_m_s2
        )


@dataclass(frozen=True)
class SwayModel:
    """The sway eq. 8 drops, for predictions that carry it (an extra state ``v``).

    A turning sphere does not carry its velocity round with its heading: with eq. 5's
    Coriolis terms for a diagonal mass matrix the water-relative velocity partly stays
    behind as sway ``v`` (m/s, positive to starboard)::

        v' = -k_v u r - (a + b|v|) v          u' = (eq. 7) + k_u v r
        x' = u cos(theta) - v sin(theta)      y' = u sin(theta) + v cos(theta)

    with k_v = M_u / M_v and k_u = M_v / M_u (both 1 for a sphere, whose added mass is
    the same in every direction), a = d_v / M_v and b = Y_v / M_v.
    """

    coupling: float = param(
        1.0, unit="-", doc="k_v = M_u / M_v: sway per unit of u r", lo=0.0, hi=100.0
    )
    surge_coupling: float = param(
        1.0, unit="-", doc="k_u = M_v / M_u: surge per unit of v r", lo=0.0, hi=100.0
    )
    damping_per_s: float = param(
        0.4, unit="1/s", doc="a = d_v / M_v: linear sway damping", lo=0.0, hi=100.0
    )
    quad_damping_per_m: float = param(
        1.8, unit="1/m", doc="b = Y_v / M_v: quadratic sway damping", lo=0.0, hi=1000.0
    )


def _terminal_speed(force: float, lin: float, quad: float) -> float:
    magnitude = abs(force)
    if quad == 0.0:
        speed = magnitude / lin if lin > 0.0 else float("inf")
    else:
        speed = (-lin + np.sqrt(lin * lin + 4.0 * quad * magnitude)) / (2.0 * quad)
    return float(np.copysign(speed, force))


def _check(vec: FloatArray, n: int, name: str) -> None:
    if vec.shape != (n,):
        raise DimensionError(f"{name} must have shape ({n},), got {vec.shape}")


#: Entries of df/dx and df/dtau that can be non-zero at some state (the rest never are):
#: the structural pattern the MPC's fixed QP sparsity is built from.
JACOBIAN_PATTERN_A = np.array(
    [
        [0, 0, 1, 1, 0],
        [0, 0, 1, 1, 0],
        [0, 0, 0, 0, 1],
        [0, 0, 0, 1, 0],
        [0, 0, 0, 0, 1],
    ],
    dtype=bool,
)
JACOBIAN_PATTERN_B = np.array([[0, 0], [0, 0], [0, 0], [1, 0], [0, 1]], dtype=bool)
JACOBIAN_PATTERN_A.setflags(write=False)
JACOBIAN_PATTERN_B.setflags(write=False)


def _derivative(
    p: ModelParams, theta: float, u: float, r: float, f_u: float, f_r: float
) -> tuple[float, float, float, float, float]:
    """eq. 8 on plain floats: the hot path of RK4 (numpy is slower on 5-vectors)."""
    return (
        u * math.cos(theta),
        u * math.sin(theta),
        r,
        (f_u - (p.damping_surge_lin_n_s_m + p.damping_surge_quad_n_s2_m2 * abs(u)) * u)
        / p.mass_surge_kg,
        (f_r - (p.damping_yaw_lin_n_m_s + p.damping_yaw_quad_n_m_s2 * abs(r)) * r)
        / p.inertia_yaw_kg_m2,
    )


def dynamics(params: ModelParams, state: FloatArray, tau: FloatArray) -> FloatArray:
    """Continuous-time state derivative f(x, tau) of eq. 8."""
    _check(state, N_STATE, "state")
    _check(tau, N_INPUT, "tau")
    return np.array(
        _derivative(
            params,
            float(state[2]),
            float(state[3]),
            float(state[4]),
            float(tau[0]),
            float(tau[1]),
        )
    )


def jacobians(params: ModelParams, state: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Analytic Jacobians (df/dx, df/dtau) of eq. 8 at ``state``.

    d(|u| u)/du = 2|u|, so the linearised surge damping is (d11 + 2 X_u |u|) / M_u.
    The model is affine in tau, so df/dtau does not depend on the input.
    """
    _check(state, N_STATE, "state")
    theta, u, r = float(state[2]), float(state[3]), float(state[4])
    p = params
    c, s = math.cos(theta), math.sin(theta)
    A = np.zeros((N_STATE, N_STATE))
    A[0, 2] = -u * s
    A[0, 3] = c
    A[1, 2] = u * c
    A[1, 3] = s
    A[2, 4] = 1.0
    A[3, 3] = -(p.damping_surge_lin_n_s_m + 2.0 * p.damping_surge_quad_n_s2_m2 * abs(u)) / (
        p.mass_surge_kg
    )
    A[4, 4] = -(p.damping_yaw_lin_n_m_s + 2.0 * p.damping_yaw_quad_n_m_s2 * abs(r)) / (
        p.inertia_yaw_kg_m2
    )
    B = np.zeros((N_STATE, N_INPUT))
    B[3, 0] = 1.0 / p.mass_surge_kg
    B[4, 1] = 1.0 / p.inertia_yaw_kg_m2
    return A, B


def rk4_step(
    params: ModelParams, state: FloatArray, tau: FloatArray, dt_s: float, substeps: int = 1
) -> FloatArray:
    """Integrate eq. 8 over ``dt_s`` with ``tau`` held (zero-order hold), classic RK4."""
    _check(np.asarray(state), N_STATE, "state")
    _check(np.asarray(tau), N_INPUT, "tau")
    return np.array(
        _rk4(params, [float(v) for v in state], float(tau[0]), float(tau[1]), dt_s, substeps)
    )


def _rk4(
    p: ModelParams, x: list[float], f_u: float, f_r: float, dt_s: float, substeps: int
) -> list[float]:
    h = dt_s / substeps
    for _ in range(substeps):
        k1 = _derivative(p, x[2], x[3], x[4], f_u, f_r)
        x2 = [xi + 0.5 * h * ki for xi, ki in zip(x, k1, strict=True)]
        k2 = _derivative(p, x2[2], x2[3], x2[4], f_u, f_r)
        x3 = [xi + 0.5 * h * ki for xi, ki in zip(x, k2, strict=True)]
        k3 = _derivative(p, x3[2], x3[3], x3[4], f_u, f_r)
        x4 = [xi + h * ki for xi, ki in zip(x, k3, strict=True)]
        k4 = _derivative(p, x4[2], x4[3], x4[4], f_u, f_r)
        x = [
            xi + (h / 6.0) * (a + 2.0 * b + 2.0 * c + d)
            for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)
        ]
    return x


@dataclass(frozen=True)
class DiscreteModel:
    """Affine discrete model x(k+1) = A_d x(k) + B_d tau(k) + c_d about an operating point.

    This is eq. 9 with the affine term the textbook form leaves implicit: c_d makes
    the one-step prediction from the operating point (x0, tau0) equal the RK4
    integration of the nonlinear model, so linearisation error starts at zero there.
    """

    A_d: FloatArray
    B_d: FloatArray
    c_d: FloatArray


def _hold_integrals(a: float, T: float) -> tuple[float, float, float]:
    """(phi, psi, chi): the first three repeated integrals of e^(a t) over [0, T].

    phi = int_0^T e^(a s) ds, psi = int_0^T phi(t) dt, chi = int_0^T psi(t) dt; for a
    near zero the Taylor series avoids the cancellation of the closed forms.
    """
    aT = a * T
    if abs(aT) < 1e-4:
        return (
            T * (1.0 + aT / 2.0 + aT * aT / 6.0),
            T * T * (0.5 + aT / 6.0 + aT * aT / 24.0),
            T**3 * (1.0 / 6.0 + aT / 24.0 + aT * aT / 120.0),
        )
    phi = math.expm1(aT) / a
    psi = (phi - T) / a
    chi = (psi - T * T / 2.0) / a
    return phi, psi, chi


def discretise(
    params: ModelParams, state: FloatArray, tau: FloatArray, dt_s: float
) -> DiscreteModel:
    """Linearise eq. 8 about (state, tau) and discretise it at ``dt_s`` (eq. 9).

    A_d = exp(A T) and B_d = int_0^T exp(A s) ds B exactly (zero-order hold), in closed
    form: with a_u = -(d11 + 2 X_u |u|)/M_u and a_r = -(d22 + 2 N_r |r|)/M_r the
    linearised A is upper triangular, u and r decay as e^(a t), theta integrates r, and
    x, y integrate u and theta, so every entry is one of the integrals of
    :func:`_hold_integrals`. c_d = f_RK4(x0, tau0) - A_d x0 - B_d tau0 makes the one-step
    prediction from the operating point equal the RK4 integration of the nonlinear model.
    """
    _check(state, N_STATE, "state")
    _check(tau, N_INPUT, "tau")
    p = params
    T = dt_s
    theta, u, r = float(state[2]), float(state[3]), float(state[4])
    c, s = math.cos(theta), math.sin(theta)
    a_u = -(p.damping_surge_lin_n_s_m + 2.0 * p.damping_surge_quad_n_s2_m2 * abs(u)) / (
        p.mass_surge_kg
    )
    a_r = -(p.damping_yaw_lin_n_m_s + 2.0 * p.damping_yaw_quad_n_m_s2 * abs(r)) / (
        p.inertia_yaw_kg_m2
    )
    phi_u, psi_u, _ = _hold_integrals(a_u, T)
    phi_r, psi_r, chi_r = _hold_integrals(a_r, T)
    A_d = np.array(
        [
            [1.0, 0.0, -u * s * T, c * phi_u, -u * s * psi_r],
            [0.0, 1.0, u * c * T, s * phi_u, u * c * psi_r],
            [0.0, 0.0, 1.0, 0.0, phi_r],
            [0.0, 0.0, 0.0, math.exp(a_u * T), 0.0],
            [0.0, 0.0, 0.0, 0.0, math.exp(a_r * T)],
        ]
    )
    inv_m_u, inv_m_r = 1.0 / p.mass_surge_kg, 1.0 / p.inertia_yaw_kg_m2
    B_d = np.array(
        [
            [c * psi_u * inv_m_u, -u * s * chi_r * inv_m_r],
            [s * psi_u * inv_m_u, u * c * chi_r * inv_m_r],
            [0.0, psi_r * inv_m_r],
            [phi_u * inv_m_u, 0.0],
            [0.0, phi_r * inv_m_r],
        ]
    )
    x_next = np.array(_rk4(p, [float(v) for v in state], float(tau[0]), float(tau[1]), T, 1))
    c_d = x_next - A_d @ state - B_d @ tau
    return DiscreteModel(A_d=A_d, B_d=B_d, c_d=c_d)


def drift_velocity(
    yaw_rad: float, current_north_m_s: float, current_east_m_s: float, sway_m_s: float
) -> FloatArray:
    """Ground velocity the 3-DOF model does not have, [north, east] m/s: the water current
    plus the sway through the water turned to the ground frame, R(psi) [0, v]."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([current_north_m_s - sway_m_s * s, current_east_m_s + sway_m_s * c])
