"""Eq. 9 along a trajectory: one affine discrete model per horizon step, in one batch.

The MPC of eq. 10 linearises once and holds that model over the horizon. This module
gives the time-varying alternative: for operating points ``(x_j, tau_j)``, j = 0..N-1
(the previous plan, shifted by one step), it returns ``A_j, B_j, c_j`` with

    x(j+1) = A_j x(j) + B_j tau(j) + c_j

exact to first order about each point and exact at it (``c_j`` makes the one-step
prediction from ``(x_j, tau_j)`` equal the RK4 integration of the nonlinear model).

The state is eq. 8's ``[x, y, theta, u, r]``, or with a :class:`SwayModel` six entries
``[x, y, theta, u, r, v]``: the sway goes last so that indices 0-4 mean the same in both.
Discretisation is zero-order hold, ``exp([[A, B], [0, 0]] T)`` by scaling and squaring
of a Taylor series, batched over the N points.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from asr_autopilot.control.model import (
    JACOBIAN_PATTERN_A,
    JACOBIAN_PATTERN_B,
    N_INPUT,
    N_STATE,
    ModelParams,
    SwayModel,
)

FloatArray = npt.NDArray[np.float64]

#: Index of the sway speed in the extended state.
SWAY = N_STATE
_TAYLOR_ORDER = 8
#: Largest norm of the scaled matrix the Taylor series is used on.
_TAYLOR_NORM = 0.5


def state_size(sway: SwayModel | None) -> int:
    """Entries of the predicted state: 5, or 6 with sway."""
    return N_STATE if sway is None else N_STATE + 1


def jacobian_pattern(sway: SwayModel | None) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
    """Entries of df/dx and df/dtau that can be non-zero at some state."""
    if sway is None:
        return JACOBIAN_PATTERN_A.copy(), JACOBIAN_PATTERN_B.copy()
    n = N_STATE + 1
    a = np.zeros((n, n), dtype=bool)
    a[:N_STATE, :N_STATE] = JACOBIAN_PATTERN_A
    a[0, SWAY] = a[1, SWAY] = True  # position moves with the sway
    a[3, 4] = a[3, SWAY] = True  # u' gets k_u v r
    a[SWAY, 3] = a[SWAY, 4] = a[SWAY, SWAY] = True  # v' = -k_v u r - (a + b|v|) v
    b = np.zeros((n, N_INPUT), dtype=bool)
    b[:N_STATE] = JACOBIAN_PATTERN_B
    return a, b


def derivatives(
    params: ModelParams, sway: SwayModel | None, x: FloatArray, tau: FloatArray
) -> FloatArray:
    """f(x, tau) of eq. 8 (with the sway when given) for a batch of rows x (N, n)."""
    p = params
    theta, u, r = x[:, 2], x[:, 3], x[:, 4]
    c, s = np.cos(theta), np.sin(theta)
    out = np.empty_like(x)
    out[:, 0] = u * c
    out[:, 1] = u * s
    out[:, 2] = r
    out[:, 3] = (
        tau[:, 0] - (p.damping_surge_lin_n_s_m + p.damping_surge_quad_n_s2_m2 * np.abs(u)) * u
    ) / p.mass_surge_kg
    out[:, 4] = (
        tau[:, 1] - (p.damping_yaw_lin_n_m_s + p.damping_yaw_quad_n_m_s2 * np.abs(r)) * r
    ) / p.inertia_yaw_kg_m2
    if sway is not None:
        v = x[:, SWAY]
        out[:, 0] -= v * s
        out[:, 1] += v * c
        out[:, 3] += sway.surge_coupling * v * r
        out[:, SWAY] = (
            -sway.coupling * u * r - (sway.damping_per_s + sway.quad_damping_per_m * np.abs(v)) * v
        )
    return out


def jacobians(
    params: ModelParams, sway: SwayModel | None, x: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """(df/dx (N, n, n), df/dtau (n, 2)) at a batch of rows x (N, n)."""
    p = params
    n_pts, n = x.shape
    theta, u, r = x[:, 2], x[:, 3], x[:, 4]
    c, s = np.cos(theta), np.sin(theta)
    A = np.zeros((n_pts, n, n))
    A[:, 0, 2] = -u * s
    A[:, 0, 3] = c
    A[:, 1, 2] = u * c
    A[:, 1, 3] = s
    A[:, 2, 4] = 1.0
    A[:, 3, 3] = -(p.damping_surge_lin_n_s_m + 2.0 * p.damping_surge_quad_n_s2_m2 * np.abs(u)) / (
        p.mass_surge_kg
    )
    A[:, 4, 4] = -(p.damping_yaw_lin_n_m_s + 2.0 * p.damping_yaw_quad_n_m_s2 * np.abs(r)) / (
        p.inertia_yaw_kg_m2
    )
    if sway is not None:
        v = x[:, SWAY]
        A[:, 0, 2] -= v * c
        A[:, 1, 2] -= v * s
        A[:, 0, SWAY] = -s
        A[:, 1, SWAY] = c
        A[:, 3, 4] = sway.surge_coupling * v
        A[:, 3, SWAY] = sway.surge_coupling * r
        A[:, SWAY, 3] = -sway.coupling * r
        A[:, SWAY, 4] = -sway.coupling * u
        A[:, SWAY, SWAY] = -(sway.damping_per_s + 2.0 * sway.quad_damping_per_m * np.abs(v))
    B = np.zeros((n, N_INPUT))
    B[3, 0] = 1.0 / p.mass_surge_kg
    B[4, 1] = 1.0 / p.inertia_yaw_kg_m2
    return A, B


def rk4(
    params: ModelParams, sway: SwayModel | None, x: FloatArray, tau: FloatArray, dt_s: float
) -> FloatArray:
    """One classic RK4 step of ``dt_s`` from every row of x (N, n), tau (N, 2) held."""
    k1 = derivatives(params, sway, x, tau)
    k2 = derivatives(params, sway, x + 0.5 * dt_s * k1, tau)
    k3 = derivatives(params, sway, x + 0.5 * dt_s * k2, tau)
    k4 = derivatives(params, sway, x + dt_s * k3, tau)
    out: FloatArray = x + (dt_s / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    return out


def expm_batch(m: FloatArray) -> FloatArray:
    """exp of every matrix of a batch (N, k, k): Taylor series with scaling and squaring."""
    norm = float(np.abs(m).sum(axis=2).max()) if m.size else 0.0
    squarings = max(0, math.ceil(math.log2(norm / _TAYLOR_NORM))) if norm > _TAYLOR_NORM else 0
    scaled = m / (2.0**squarings)
    eye = np.broadcast_to(np.eye(m.shape[1]), m.shape)
    # Horner form of sum_{i<=order} M^i / i!: I + M (I + M/2 (I + M/3 (...))).
    out = eye + scaled / _TAYLOR_ORDER
    for i in range(_TAYLOR_ORDER - 1, 0, -1):
        out = eye + (scaled @ out) / i
    for _ in range(squarings):
        out = out @ out
    result: FloatArray = np.ascontiguousarray(out)
    return result


def linearise_along(
    params: ModelParams,
    sway: SwayModel | None,
    states: FloatArray,
    taus: FloatArray,
    dt_s: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Eq. 9 about each operating point: (A_d (N, n, n), B_d (N, n, 2), c_d (N, n)).

    ``states`` (N, n) and ``taus`` (N, 2) are the points; n is :func:`state_size`.
    """
    n_pts, n = states.shape
    A_c, B_c = jacobians(params, sway, states)
    aug = np.zeros((n_pts, n + N_INPUT, n + N_INPUT))
    aug[:, :n, :n] = A_c * dt_s
    aug[:, :n, n:] = B_c * dt_s
    e = expm_batch(aug)
    A_d = e[:, :n, :n]
    B_d = e[:, :n, n:]
    x_next = rk4(params, sway, states, taus, dt_s)
    c_d = x_next - np.einsum("nij,nj->ni", A_d, states) - np.einsum("nij,nj->ni", B_d, taus)
    return A_d, B_d, c_d
