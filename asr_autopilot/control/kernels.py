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

The model's own kernels (eq. 8's slopes, its RK4 step and its Jacobian) are in
:mod:`asr_autopilot.vehicle.kernels`, where an estimator can use them too; model
parameters travel as the flat arrays made there.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from asr_autopilot.vehicle.kernels import compiled, jacobian_into, rk4_into, sway_vector

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Taylor order and largest scaled norm of the hold integral (as linearise.py's series).
TAYLOR_ORDER = 8
TAYLOR_NORM = 0.5


@compiled
def _matmul_into(a: FloatArray, b: FloatArray, out: FloatArray) -> None:
    """out = a @ b for small square matrices (out distinct from a and b)."""
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for m in range(n):
                acc += a[i, m] * b[m, j]
            out[i, j] = acc


@compiled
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


@compiled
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


@compiled
def _identity_plus(m: FloatArray, divisor: float, out: FloatArray) -> None:
    """out = I + m / divisor."""
    n = m.shape[0]
    scale = 1.0 / divisor
    for i in range(n):
        for j in range(n):
            out[i, j] = m[i, j] * scale
        out[i, i] += 1.0


@compiled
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


@compiled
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
        jacobian_into(par, sw, x, a_c)
        for i in range(n):
            for j in range(n):
                a_t[i, j] = a_c[i, j] * dt_s
        _hold_integral(a_t, dt_s, psi, work)
        _sparse_matmul_into(a_c, psi, A_d[p])  # Psi A = A Psi: both series in A
        for i in range(n):
            A_d[p, i, i] += 1.0
            B_d[p, i, 0] = psi[i, 3] / par[0]
            B_d[p, i, 1] = psi[i, 4] / par[1]
        rk4_into(par, sw, x, taus[p], dt_s, slopes, stage, x_next)
        for i in range(n):
            acc = x_next[i] - B_d[p, i, 0] * taus[p, 0] - B_d[p, i, 1] * taus[p, 1]
            for j in range(n):
                acc -= A_d[p, i, j] * x[j]
            c_d[p, i] = acc
    return A_d, B_d, c_d


@compiled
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


@compiled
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


@compiled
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


@compiled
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


@compiled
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
