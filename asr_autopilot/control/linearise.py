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

from asr_autopilot.vehicle.model import (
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
    out: FloatArray = _rk4_columns(params, sway, np.ascontiguousarray(x.T), tau, dt_s).T
    return out


def _rk4_columns(
    p: ModelParams, sway: SwayModel | None, z: FloatArray, tau: FloatArray, dt_s: float
) -> FloatArray:
    """RK4 on the state as rows (n, N), each a contiguous array over the points.

    The position does not enter f, so the stages carry theta, u, r (and v) only, and
    each stage's slopes are written into the rows of one array: the arithmetic of
    :func:`derivatives`, stage by stage, in about a third of its array operations.
    """
    n, n_pts = z.shape
    inv_mu, inv_mr = 1.0 / p.mass_surge_kg, 1.0 / p.inertia_yaw_kg_m2
    f_u, f_r = tau[:, 0] * inv_mu, tau[:, 1] * inv_mr
    d11, x_u = p.damping_surge_lin_n_s_m * inv_mu, p.damping_surge_quad_n_s2_m2 * inv_mu
    d22, n_r = p.damping_yaw_lin_n_m_s * inv_mr, p.damping_yaw_quad_n_m_s2 * inv_mr
    start = z[2:]  # theta, u, r (, v)
    stage = start
    k = np.empty((n, n_pts))
    total = np.zeros((n, n_pts))
    # (weight of the stage's slope, offset of the next stage; the last has none)
    for w, nxt in ((1.0, 0.5 * dt_s), (2.0, 0.5 * dt_s), (2.0, dt_s), (1.0, 0.0)):
        theta, u, r = stage[0], stage[1], stage[2]
        c, s = np.cos(theta), np.sin(theta)
        np.multiply(u, c, out=k[0])
        np.multiply(u, s, out=k[1])
        k[2] = r
        np.subtract(f_u, (d11 + x_u * np.abs(u)) * u, out=k[3])
        np.subtract(f_r, (d22 + n_r * np.abs(r)) * r, out=k[4])
        if sway is not None:
            v = stage[3]
            k[0] -= v * s
            k[1] += v * c
            k[3] += sway.surge_coupling * (v * r)
            np.subtract(
                (-sway.coupling * u) * r,
                (sway.damping_per_s + sway.quad_damping_per_m * np.abs(v)) * v,
                out=k[SWAY],
            )
        if w == 1.0:
            total += k
        else:
            total += w * k
        if nxt:
            stage = start + nxt * k[2:]
    out: FloatArray = z + (dt_s / 6.0) * total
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


def hold_integral_batch(a_t: FloatArray, dt_s: float) -> FloatArray:
    """Psi = int_0^T exp(A s) ds for every matrix of a batch, given A T (N, n, n).

    With it the zero-order hold of ``x' = A x + B tau`` is A_d = I + Psi A and
    B_d = Psi B (``exp([[A, B], [0, 0]] T)`` without its input rows, which are all zero:
    the series runs on n x n matrices, not (n+2) x (n+2), and B's two entries need no
    product at all). Horner form of T sum_k (A T)^k / (k+1)!, scaled and squared
    (Psi(2T) = (I + exp(A T)) Psi(T)) when the norm is large.
    """
    n = a_t.shape[1]
    norm = float(np.abs(a_t).sum(axis=2).max()) if a_t.size else 0.0
    squarings = max(0, math.ceil(math.log2(norm / _TAYLOR_NORM))) if norm > _TAYLOR_NORM else 0
    scaled = a_t / (2.0**squarings) if squarings else a_t
    eye = np.eye(n)
    # I + M/2 (I + M/3 (... (I + M/(K+1)))): the same order as expm_batch's series
    out = eye + scaled / (_TAYLOR_ORDER + 1)
    for i in range(_TAYLOR_ORDER, 1, -1):
        out = scaled @ out
        out /= i
        out += eye
    h = dt_s / (2.0**squarings)
    out *= h
    for _ in range(squarings):
        exp_at = eye + (scaled @ out) / h  # exp(M) = I + M Psi / T at the current scale
        out = out + exp_at @ out
        h *= 2.0
        scaled = scaled * 2.0
    result: FloatArray = out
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
    A_c, B_c = jacobians(params, sway, states)
    psi = hold_integral_batch(A_c * dt_s, dt_s)
    A_d = psi @ A_c
    A_d += np.eye(states.shape[1])
    # B_c has one entry per input: 1/M_u on u, 1/M_r on r (eq. 7).
    B_d = np.empty((states.shape[0], states.shape[1], N_INPUT))
    B_d[:, :, 0] = psi[:, :, 3] * B_c[3, 0]
    B_d[:, :, 1] = psi[:, :, 4] * B_c[4, 1]
    x_next = rk4(params, sway, states, taus, dt_s)
    c_d = x_next - (A_d @ states[:, :, None])[:, :, 0] - (B_d @ taus[:, :, None])[:, :, 0]
    return A_d, B_d, c_d
