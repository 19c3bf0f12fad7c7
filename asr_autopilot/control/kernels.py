"""The MPC's per-step arithmetic as compiled loops: eqs. 9-13 without NumPy's call cost.

On the small matrices of this controller (n = 5 or 6 states, 16 moves, up to 50 horizon
steps) one NumPy call costs about a microsecond whatever it computes, and a step made of
a few hundred of them spent most of its time in the calls. These kernels do the same
arithmetic in loops compiled by numba (``cache=True``: compiled once per install, loaded
from the cache by later processes). Each has a NumPy twin that stays as its reference
and is checked against it (``tests/unit/test_kernels.py``):

- :func:`linearise_points`: eq. 9 about each operating point, the zero-order hold by the
  same Taylor series as :func:`asr_autopilot.control.linearise.hold_integral_batch`
  and the affine term from one RK4 step (:func:`asr_autopilot.control.linearise.linearise_along`).
- :func:`theta_along`, :func:`free_along`: eq. 10 through those models, x(k+1..k+Np) =
  x_free + Theta dU.
- :func:`output_errors` and :func:`fill_qp`: eqs. 11-13, the cost and the rows of the QP.
- :func:`plan_of_solution`: the solved plan's states and wrenches, the next warm start.

Model parameters travel as flat arrays (:func:`model_vector`, :func:`sway_vector`):
numba compiles plain arrays, not dataclasses.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TypeVar, cast

import numba
import numpy as np
import numpy.typing as npt

from asr_autopilot.control.model import ModelParams, SwayModel

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

_F = TypeVar("_F", bound=Callable[..., object])

#: Taylor order and largest scaled norm of the hold integral (as linearise.py's series).
TAYLOR_ORDER = 8
TAYLOR_NORM = 0.5


def _compiled(function: _F) -> _F:
    """numba's nopython compilation, cached on disk, releasing the GIL."""
    return cast(_F, numba.njit(cache=True, nogil=True)(function))


def model_vector(p: ModelParams) -> FloatArray:
    """[M_u, M_r, d11, X_u, d22, N_r] of eq. 7, the order the kernels read."""
    return np.array(
        [
            p.mass_surge_kg,
            p.inertia_yaw_kg_m2,
            p.damping_surge_lin_n_s_m,
            p.damping_surge_quad_n_s2_m2,
            p.damping_yaw_lin_n_m_s,
            p.damping_yaw_quad_n_m_s2,
        ]
    )


def sway_vector(sway: SwayModel | None) -> FloatArray:
    """[k_v, k_u, a, b] of :class:`SwayModel` (zeros without sway: the kernels then use
    the state's size, 5, to leave it out)."""
    if sway is None:
        return np.zeros(4)
    return np.array(
        [sway.coupling, sway.surge_coupling, sway.damping_per_s, sway.quad_damping_per_m]
    )


@_compiled
def _slopes(
    par: FloatArray, sw: FloatArray, n: int, x: FloatArray, f_u: float, f_r: float, out: FloatArray
) -> None:
    """f(x, tau) of eq. 8 (with the sway when n = 6) into ``out``."""
    theta, u, r = x[2], x[3], x[4]
    c, s = math.cos(theta), math.sin(theta)
    out[0] = u * c
    out[1] = u * s
    out[2] = r
    out[3] = (f_u - (par[2] + par[3] * abs(u)) * u) / par[0]
    out[4] = (f_r - (par[4] + par[5] * abs(r)) * r) / par[1]
    if n == 6:
        v = x[5]
        out[0] -= v * s
        out[1] += v * c
        out[3] += sw[1] * v * r
        out[5] = -sw[0] * u * r - (sw[2] + sw[3] * abs(v)) * v


@_compiled
def _rk4_into(
    par: FloatArray,
    sw: FloatArray,
    x: FloatArray,
    tau: FloatArray,
    dt_s: float,
    k: FloatArray,
    stage: FloatArray,
    out: FloatArray,
) -> None:
    """One classic RK4 step of eq. 8 from ``x`` with ``tau`` held, into ``out``
    (``k`` (4, n) and ``stage`` (n) are work space)."""
    n = x.shape[0]
    _slopes(par, sw, n, x, tau[0], tau[1], k[0])
    for i in range(n):
        stage[i] = x[i] + 0.5 * dt_s * k[0, i]
    _slopes(par, sw, n, stage, tau[0], tau[1], k[1])
    for i in range(n):
        stage[i] = x[i] + 0.5 * dt_s * k[1, i]
    _slopes(par, sw, n, stage, tau[0], tau[1], k[2])
    for i in range(n):
        stage[i] = x[i] + dt_s * k[2, i]
    _slopes(par, sw, n, stage, tau[0], tau[1], k[3])
    for i in range(n):
        out[i] = x[i] + (dt_s / 6.0) * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])


@_compiled
def rk4_point(
    par: FloatArray, sw: FloatArray, x: FloatArray, tau: FloatArray, dt_s: float
) -> FloatArray:
    """One classic RK4 step of eq. 8 from ``x`` with ``tau`` held."""
    n = x.shape[0]
    out = np.empty(n)
    _rk4_into(par, sw, x, tau, dt_s, np.empty((4, n)), np.empty(n), out)
    return out


@_compiled
def _jacobian(par: FloatArray, sw: FloatArray, x: FloatArray, a: FloatArray) -> None:
    """df/dx of eq. 8 at ``x`` into ``a`` (n x n, zeroed here)."""
    n = x.shape[0]
    a[:, :] = 0.0
    theta, u, r = x[2], x[3], x[4]
    c, s = math.cos(theta), math.sin(theta)
    a[0, 2] = -u * s
    a[0, 3] = c
    a[1, 2] = u * c
    a[1, 3] = s
    a[2, 4] = 1.0
    a[3, 3] = -(par[2] + 2.0 * par[3] * abs(u)) / par[0]
    a[4, 4] = -(par[4] + 2.0 * par[5] * abs(r)) / par[1]
    if n == 6:
        v = x[5]
        a[0, 2] -= v * c
        a[1, 2] -= v * s
        a[0, 5] = -s
        a[1, 5] = c
        a[3, 4] = sw[1] * v
        a[3, 5] = sw[1] * r
        a[5, 3] = -sw[0] * r
        a[5, 4] = -sw[0] * u
        a[5, 5] = -(sw[2] + 2.0 * sw[3] * abs(v))


@_compiled
def _matmul_into(a: FloatArray, b: FloatArray, out: FloatArray) -> None:
    """out = a @ b for small square matrices (out distinct from a and b)."""
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for m in range(n):
                acc += a[i, m] * b[m, j]
            out[i, j] = acc


@_compiled
def _sparse_matmul_into(a: FloatArray, b: FloatArray, out: FloatArray) -> None:
    """out = a @ b skipping a's zeros: the Jacobian has 7 (14 with sway) of 25 (36)."""
    n = a.shape[0]
    out[:, :] = 0.0
    for i in range(n):
        for m in range(n):
            a_im = a[i, m]
            if a_im != 0.0:
                for j in range(n):
                    out[i, j] += a_im * b[m, j]


@_compiled
def _squarings(a_t: FloatArray) -> int:
    """Halvings that bring A T's infinity norm to TAYLOR_NORM or below."""
    n = a_t.shape[0]
    norm = 0.0
    for i in range(n):
        row = 0.0
        for j in range(n):
            row += abs(a_t[i, j])
        norm = max(norm, row)
    if norm <= TAYLOR_NORM:
        return 0
    return max(0, math.ceil(math.log2(norm / TAYLOR_NORM)))


@_compiled
def _identity_plus(m: FloatArray, divisor: float, out: FloatArray) -> None:
    """out = I + m / divisor."""
    n = m.shape[0]
    scale = 1.0 / divisor
    for i in range(n):
        for j in range(n):
            out[i, j] = m[i, j] * scale
        out[i, i] += 1.0


@_compiled
def _hold_integral(a_t: FloatArray, dt_s: float, out: FloatArray, work: FloatArray) -> None:
    """Psi = int_0^T exp(A s) ds given A T, into ``out``: linearise.hold_integral_batch
    on one matrix (Horner form of T sum_k (A T)^k / (k+1)!, scaled and squared).
    ``a_t`` is scaled in place; ``work`` is (2, n, n) work space."""
    squarings = _squarings(a_t)
    if squarings:
        a_t /= 2.0**squarings
    _identity_plus(a_t, TAYLOR_ORDER + 1.0, out)
    for k in range(TAYLOR_ORDER, 1, -1):
        _sparse_matmul_into(a_t, out, work[0])
        _identity_plus(work[0], float(k), out)
    h = dt_s / (2.0**squarings)
    out *= h
    for _ in range(squarings):
        # Psi(2T) = (I + exp(A T)) Psi(T), with exp(A T) = I + A Psi(T)
        _sparse_matmul_into(a_t, out, work[0])
        _identity_plus(work[0], h, work[1])
        _matmul_into(work[1], out, work[0])
        out += work[0]
        h *= 2.0
        a_t *= 2.0


@_compiled
def linearise_points(
    par: FloatArray, sw: FloatArray, states: FloatArray, taus: FloatArray, dt_s: float
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Eq. 9 about each row of ``states`` (N, n) and ``taus`` (N, 2): (A_d, B_d, c_d).

    A_d = I + Psi A, B_d = Psi B with B's two entries 1/M_u and 1/M_r, and c_d the
    difference that makes the one-step prediction from the point equal RK4.
    """
    n_pts, n = states.shape
    A_d = np.empty((n_pts, n, n))
    B_d = np.zeros((n_pts, n, 2))
    c_d = np.empty((n_pts, n))
    a_c = np.empty((n, n))
    a_t = np.empty((n, n))
    psi = np.empty((n, n))
    work = np.empty((2, n, n))
    slopes = np.empty((4, n))
    stage = np.empty(n)
    x_next = np.empty(n)
    for p in range(n_pts):
        x = states[p]
        _jacobian(par, sw, x, a_c)
        for i in range(n):
            for j in range(n):
                a_t[i, j] = a_c[i, j] * dt_s
        _hold_integral(a_t, dt_s, psi, work)
        _sparse_matmul_into(a_c, psi, A_d[p])  # Psi A = A Psi: both series in A
        for i in range(n):
            A_d[p, i, i] += 1.0
            B_d[p, i, 0] = psi[i, 3] / par[0]
            B_d[p, i, 1] = psi[i, 4] / par[1]
        _rk4_into(par, sw, x, taus[p], dt_s, slopes, stage, x_next)
        for i in range(n):
            acc = x_next[i] - B_d[p, i, 0] * taus[p, 0] - B_d[p, i, 1] * taus[p, 1]
            for j in range(n):
                acc -= A_d[p, i, j] * x[j]
            c_d[p, i] = acc
    return A_d, B_d, c_d


@_compiled
def theta_along(A: FloatArray, B: FloatArray, horizon: int, moves: int) -> FloatArray:
    """Theta of eq. 10 (Np n, Nc 2) through x(j+1) = A_j x(j) + B_j tau(j) + c_j.

    ``A`` (K, n, n), ``B`` (K, n, 2) with K = Np (a model per step) or 1 (one model
    held). Move m enters the input at step m and stays in it (after the last, Nc - 1,
    the input is held), so the block row of step j is A_j (that of j - 1) plus B_j under
    every move made by then: x(k+j+1) = ... + Theta_j dU.
    """
    n = A.shape[1]
    n_models = A.shape[0]
    theta = np.zeros((horizon * n, 2 * moves))
    for j in range(horizon):
        k = min(j, n_models - 1)
        row = j * n
        cols = 2 * (min(j, moves - 1) + 1)
        for i in range(n):
            if j > 0:
                for q in range(n):
                    a_iq = A[k, i, q]
                    if a_iq != 0.0:
                        for col in range(cols):
                            theta[row + i, col] += a_iq * theta[row - n + q, col]
            b_u, b_r = B[k, i, 0], B[k, i, 1]
            for col in range(0, cols, 2):
                theta[row + i, col] += b_u
                theta[row + i, col + 1] += b_r
    return theta


@_compiled
def free_along(
    A: FloatArray,
    B: FloatArray,
    c: FloatArray,
    horizon: int,
    x0: FloatArray,
    tau_prev: FloatArray,
) -> FloatArray:
    """The free response x_free (Np, n) of eq. 10: x(k+1..k+Np) from x(k) = ``x0`` with
    every move zero (tau(k-1) held), through the models of :func:`theta_along`."""
    n = A.shape[1]
    n_models = A.shape[0]
    out = np.empty((horizon, n))
    x = x0.copy()
    for j in range(horizon):
        k = min(j, n_models - 1)
        for i in range(n):
            acc = B[k, i, 0] * tau_prev[0] + B[k, i, 1] * tau_prev[1] + c[k, i]
            for m in range(n):
                acc += A[k, i, m] * x[m]
            out[j, i] = acc
        x[:] = out[j]
    return out


@_compiled
def output_errors(
    theta: FloatArray, x_free: FloatArray, reference: FloatArray, out_idx: IntArray
) -> tuple[FloatArray, FloatArray]:
    """Theta's output rows (Np ny, Nc 2) and the free output error E (Np ny) of eq. 11."""
    horizon, n = x_free.shape
    ny = out_idx.shape[0]
    n_du = theta.shape[1]
    theta_out = np.empty((horizon * ny, n_du))
    err = np.empty(horizon * ny)
    for j in range(horizon):
        for o in range(ny):
            s = out_idx[o]
            theta_out[j * ny + o] = theta[j * n + s]
            err[j * ny + o] = x_free[j, s] - reference[j, s]
    return theta_out, err


@_compiled
def fill_qp(
    theta: FloatArray,
    x_free: FloatArray,
    theta_out: FloatArray,
    err: FloatArray,
    q_bar2: FloatArray,
    r_diag2: FloatArray,
    speed_state_rows: IntArray,
    speed_max_bar: FloatArray,
    speed_min_bar: FloatArray,
    tau_bounds: FloatArray,
    P: FloatArray,
    q_lin: FloatArray,
    G: FloatArray,
    gl: FloatArray,
    gu: FloatArray,
) -> None:
    """Eqs. 12-13 in place: P's dU block = 2 Theta' Qbar Theta + 2 Rbar, q's dU part =
    2 Theta' Qbar E, the U rows' bounds and the speed rows (upper then lower).

    ``tau_bounds`` is [tau_min - tau0, tau_max - tau0] (2, 2); ``speed_state_rows``
    the rows of Theta (and of the flattened x_free) that are a limited speed.
    """
    n_du = theta_out.shape[1]
    weighted = theta_out.T * q_bar2  # 2 Theta' Qbar (Nc 2, Np ny)
    P[:n_du, :n_du] = np.dot(weighted, theta_out) + r_diag2
    q_lin[:n_du] = np.dot(weighted, err)
    for m in range(n_du):
        gl[m] = tau_bounds[0, m % 2]
        gu[m] = tau_bounds[1, m % 2]
    n_speed = speed_state_rows.shape[0]
    n = x_free.shape[1]
    for i in range(n_speed):
        flat = speed_state_rows[i]
        free = x_free[flat // n, flat % n]
        hi = n_du + i
        lo = n_du + n_speed + i
        for m in range(n_du):
            G[hi, m] = theta[flat, m]
            G[lo, m] = theta[flat, m]
        gu[hi] = speed_max_bar[i] - free
        gl[lo] = speed_min_bar[i] - free


@_compiled
def plan_of_solution(
    z: FloatArray, x_free: FloatArray, theta: FloatArray, tau0: FloatArray, warm: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The solved plan: its states x_free + Theta dU (Np, n) and wrenches tau(k+j),
    j = 0..Np-1 (Np, 2; the last move held), and, in ``warm``, the next step's start:
    the moves shifted by one, the last zero, the slacks kept (clipped at zero)."""
    horizon, n = x_free.shape
    n_du = theta.shape[1]
    moves = n_du // 2
    predicted = x_free.copy()
    for j in range(horizon):
        for i in range(n):
            acc = 0.0
            for m in range(n_du):
                acc += theta[j * n + i, m] * z[m]
            predicted[j, i] += acc
    taus = np.empty((horizon, 2))
    u, r = tau0[0], tau0[1]
    for j in range(horizon):
        if j < moves:
            u += z[2 * j]
            r += z[2 * j + 1]
        taus[j, 0] = u
        taus[j, 1] = r
    for m in range(n_du - 2):
        warm[m] = z[m + 2]
    warm[n_du - 2] = 0.0
    warm[n_du - 1] = 0.0
    for m in range(n_du, z.shape[0]):
        warm[m] = max(z[m], 0.0)
    return predicted, taus


def warm_up() -> None:
    """Compile (or load from the cache) every kernel for the argument types the MPC
    passes, so that no control step waits for the compiler.

    The dimensions do not matter to numba, only the dtypes, ranks and C order, which
    the MPC keeps for every argument.
    """
    par = np.ones(6)
    sw = sway_vector(None)
    x = np.zeros((2, 5))
    tau = np.zeros((2, 2))
    A, B, c = linearise_points(par, sw, x, tau, 0.05)
    theta = theta_along(A, B, 2, 1)
    x_free = free_along(A, B, c, 2, x[0], tau[0])
    out_idx = np.arange(5, dtype=np.int64)
    theta_out, err = output_errors(theta, x_free, x, out_idx)
    n_du = theta.shape[1]
    n_speed = 2
    fill_qp(
        theta,
        x_free,
        theta_out,
        err,
        np.ones(theta_out.shape[0]),
        np.eye(n_du),
        np.array([3, 4], dtype=np.int64),
        np.ones(n_speed),
        -np.ones(n_speed),
        np.zeros((2, 2)),
        np.zeros((n_du + 4, n_du + 4)),
        np.zeros(n_du + 4),
        np.zeros((n_du + 2 * n_speed, n_du + 4)),
        np.zeros(n_du + 2 * n_speed),
        np.zeros(n_du + 2 * n_speed),
    )
    plan_of_solution(np.zeros(n_du + 4), x_free, theta, tau[0], np.zeros(n_du + 4))


def compiled_signatures() -> dict[str, int]:
    """How many argument-type signatures each kernel the MPC calls is compiled for
    (one after :func:`warm_up`; more means a call met types it was not warmed for)."""
    called = (
        linearise_points,
        theta_along,
        free_along,
        output_errors,
        fill_qp,
        plan_of_solution,
    )
    return {k.__name__: len(getattr(k, "signatures", ())) for k in called}
