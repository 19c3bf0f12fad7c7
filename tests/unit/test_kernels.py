"""The MPC's compiled kernels (asr_autopilot.control.kernels) against their NumPy twins.

Each kernel is checked against code that computes the same quantity another way: the
batched NumPy linearisation of linearise.py, a plain step-by-step simulation of the
affine models for eq. 10, and the matrix formulas of eqs. 11-13.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg

from asr_autopilot.control import kernels
from asr_autopilot.control.adaptive import AdaptiveSettings
from asr_autopilot.control.linearise import jacobians, linearise_along, rk4
from asr_autopilot.control.mpc import IncrementalMpc, SolveStatus
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.config import config_dir, load_controller, preset_path
from asr_autopilot.vehicle import kernels as vehicle_kernels
from asr_autopilot.vehicle.model import ModelParams, SwayModel

MODEL = ModelParams()
SWAY = SwayModel(coupling=1.1, surge_coupling=0.9, damping_per_s=0.36, quad_damping_per_m=1.6)
PAR = vehicle_kernels.model_vector(MODEL)


def _points(
    rng: np.random.Generator, n: int, sway: bool, speed_scale: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    x = np.column_stack(
        [
            rng.normal(0.0, 2.0, n),
            rng.normal(0.0, 2.0, n),
            rng.uniform(-4.0, 4.0, n),
            speed_scale * rng.uniform(-0.3, 0.6, n),
            speed_scale * rng.normal(0.0, 0.5, n),
            *([speed_scale * rng.normal(0.0, 0.15, n)] if sway else []),
        ]
    )
    return x, rng.uniform(-3.0, 3.0, (n, 2))


@pytest.mark.parametrize("sway", [False, True])
@pytest.mark.parametrize("seed", [3, 4])
def test_linearise_points_is_linearise_along(sway: bool, seed: int) -> None:
    """Same A_d, B_d, c_d as the batched NumPy code at the vehicle's speeds."""
    rng = np.random.default_rng(seed)
    model_sway = SWAY if sway else None
    x, tau = _points(rng, 30, sway)
    A, B, c = kernels.linearise_points(PAR, vehicle_kernels.sway_vector(model_sway), x, tau, 0.05)
    A_ref, B_ref, c_ref = linearise_along(MODEL, model_sway, x, tau, 0.05)
    assert np.abs(A - A_ref).max() < 1e-14, f"seed {seed}"
    assert np.abs(B - B_ref).max() < 1e-14, f"seed {seed}"
    assert np.abs(c - c_ref).max() < 1e-13, f"seed {seed}"


@pytest.mark.parametrize("sway", [False, True])
def test_the_hold_integral_is_exact_where_it_is_scaled_and_squared(sway: bool) -> None:
    """At 40x the vehicle's speeds |A T| > 0.5 and the series is scaled and squared:
    A_d = expm(A T) and B_d = int_0^T expm(A s) ds B as scipy's expm of the augmented
    matrix [[A, B], [0, 0]] T gives them."""
    seed = 6
    rng = np.random.default_rng(seed)
    model_sway = SWAY if sway else None
    sw = vehicle_kernels.sway_vector(model_sway)
    x, tau = _points(rng, 20, sway, speed_scale=40.0)
    A, B, _ = kernels.linearise_points(PAR, sw, x, tau, 0.05)
    A_c, B_c = jacobians(MODEL, model_sway, x)
    n = x.shape[1]
    squared = 0
    for i in range(x.shape[0]):
        aug = np.zeros((n + 2, n + 2))
        aug[:n, :n], aug[:n, n:] = A_c[i], B_c
        exact = scipy.linalg.expm(aug * 0.05)
        assert np.abs(A[i] - exact[:n, :n]).max() < 1e-8, f"seed {seed}, point {i}"
        assert np.abs(B[i] - exact[:n, n:]).max() < 1e-8, f"seed {seed}, point {i}"
        squared += np.abs(A_c[i] * 0.05).sum(axis=1).max() > kernels.TAYLOR_NORM
    assert squared >= 10  # the branch under test ran


@pytest.mark.parametrize("sway", [False, True])
def test_rk4_point_is_the_batched_rk4(sway: bool) -> None:
    rng = np.random.default_rng(5)
    model_sway = SWAY if sway else None
    x, tau = _points(rng, 10, sway)
    ref = rk4(MODEL, model_sway, x, tau, 0.05)
    for i in range(10):
        got = vehicle_kernels.rk4_point(
            PAR, vehicle_kernels.sway_vector(model_sway), x[i], tau[i], 0.05
        )
        assert np.abs(got - ref[i]).max() < 1e-14


def _simulate(
    A: np.ndarray,
    B: np.ndarray,
    c: np.ndarray,
    x0: np.ndarray,
    tau_prev: np.ndarray,
    moves: np.ndarray,
    horizon: int,
) -> np.ndarray:
    """x(k+1..k+Np) of x(j+1) = A_j x(j) + B_j tau(j) + c_j, step by step."""
    x = x0.copy()
    tau = tau_prev.copy()
    out = []
    for j in range(horizon):
        model = min(j, A.shape[0] - 1)
        if j < moves.shape[0]:
            tau = tau + moves[j]
        x = A[model] @ x + B[model] @ tau + c[model]
        out.append(x)
    return np.array(out)


@pytest.mark.parametrize(
    ("n", "n_models", "horizon", "nc"), [(5, 1, 15, 8), (6, 50, 50, 8), (6, 7, 7, 7)]
)
def test_theta_and_free_response_are_the_simulated_models(
    n: int, n_models: int, horizon: int, nc: int
) -> None:
    """x_free + Theta dU is the step-by-step simulation, for any moves and start."""
    seed = 100 + n + n_models
    rng = np.random.default_rng(seed)
    A = np.eye(n) + 0.1 * rng.normal(size=(n_models, n, n))
    B = rng.normal(size=(n_models, n, 2))
    c = rng.normal(size=(n_models, n))
    theta = kernels.theta_along(A, B, horizon, nc)
    assert theta.shape == (horizon * n, 2 * nc)
    for trial in range(3):
        x0, tau_prev = rng.normal(size=n), rng.normal(size=2)
        moves = rng.normal(size=(nc, 2))
        free = kernels.free_along(A, B, c, horizon, x0, tau_prev)
        predicted = free + (theta @ moves.ravel()).reshape(horizon, n)
        ref = _simulate(A, B, c, x0, tau_prev, moves, horizon)
        scale = float(np.abs(ref).max())
        assert np.abs(predicted - ref).max() < 1e-12 * scale, f"seed {seed}, trial {trial}"
        ref_free = _simulate(A, B, c, x0, tau_prev, np.zeros((nc, 2)), horizon)
        assert np.abs(free - ref_free).max() < 1e-12 * scale, f"seed {seed}, trial {trial}"


def test_the_qp_is_eqs_11_to_13() -> None:
    """P, q, the U rows' bounds and the speed rows as the matrix formulas give them."""
    rng = np.random.default_rng(7)
    horizon, n, nc = 12, 6, 4
    n_du = 2 * nc
    out_idx = np.arange(5, dtype=np.int64)
    theta = rng.normal(size=(horizon * n, n_du))
    x_free = rng.normal(size=(horizon, n))
    reference = rng.normal(size=(horizon, 5))
    theta_out, err = kernels.output_errors(theta, x_free, reference, out_idx)
    theta3 = theta.reshape(horizon, n, n_du)
    assert np.array_equal(theta_out, theta3[:, :5, :].reshape(horizon * 5, n_du))
    assert np.array_equal(err, (x_free[:, :5] - reference).ravel())

    q_bar2 = np.tile(2.0 * rng.uniform(0.1, 10.0, 5), horizon)
    r_diag2 = np.diag(rng.uniform(0.1, 1.0, n_du))
    rows = np.array([3, 4, 9, 10, 21], dtype=np.int64)  # flat (step, state) indices
    speed_max, speed_min = rng.uniform(0.1, 1.0, 5), -rng.uniform(0.1, 1.0, 5)
    bounds = np.array([[-2.0, -0.1], [3.0, 0.1]])
    n_var, n_rows = n_du + 4, n_du + 2 * rows.size
    P, q = np.zeros((n_var, n_var)), np.zeros(n_var)
    G = np.zeros((n_rows, n_var))
    gl, gu = np.full(n_rows, -np.inf), np.full(n_rows, np.inf)
    kernels.fill_qp(
        theta, x_free, theta_out, err, q_bar2, r_diag2, rows, speed_max, speed_min, bounds,
        P, q, G, gl, gu,
    )  # fmt: skip
    H2 = 2.0 * theta_out.T @ np.diag(q_bar2 / 2.0) @ theta_out + r_diag2
    assert np.abs(P[:n_du, :n_du] - H2).max() < 1e-12 * np.abs(H2).max()
    g = theta_out.T @ (q_bar2 * err)
    assert np.abs(q[:n_du] - g).max() < 1e-12 * np.abs(g).max()
    assert np.array_equal(gl[:n_du], np.tile(bounds[0], nc))
    assert np.array_equal(gu[:n_du], np.tile(bounds[1], nc))
    k = rows.size
    assert np.array_equal(G[n_du : n_du + k, :n_du], theta[rows])
    assert np.array_equal(G[n_du + k :, :n_du], theta[rows])
    assert np.allclose(gu[n_du : n_du + k], speed_max - x_free.ravel()[rows], rtol=0, atol=1e-15)
    assert np.allclose(gl[n_du + k :], speed_min - x_free.ravel()[rows], rtol=0, atol=1e-15)
    # The other side of each speed row stays open.
    assert np.all(np.isneginf(gl[n_du : n_du + k])) and np.all(np.isposinf(gu[n_du + k :]))


@pytest.mark.parametrize(
    ("name", "solver", "adaptive"),
    [("paper", "daqp", False), ("asr", "osqp", True), ("flown", "daqp", True)],
)
def test_no_control_step_waits_for_the_compiler(name: str, solver: str, adaptive: bool) -> None:
    """Every argument the MPC passes has the dtypes, ranks and order ``warm_up``
    compiled for: a step that met a new signature would stop for seconds in flight."""
    if name == "flown":
        flown = load_autopilot(config_dir() / "autopilot.toml")
        model, settings = flown.controller.vehicle.model, flown.controller.mpc
        sway = flown.ekf.sway_model()
    else:
        preset = load_controller(preset_path(name))
        model, settings, sway = preset.vehicle.model, preset.mpc, None
    settings = dataclasses.replace(settings, solver=solver)
    kernels.warm_up()
    before = kernels.compiled_signatures()
    assert set(before.values()) == {1}
    mpc = IncrementalMpc(model, settings, AdaptiveSettings(enabled=adaptive), sway)
    n = settings.prediction_horizon
    t = 0.05 * np.arange(1, n + 1)
    # A Fortran-ordered reference (a transposed view), as a caller may hand one.
    reference = np.asfortranarray(
        np.column_stack([0.25 * t, np.ones(n), np.zeros(n), np.full(n, 0.25), np.zeros(n)])
    )
    state = np.array([0.0, 0.5, 0.3, 0.1, 0.0])
    for _ in range(5):
        result = mpc.step(state, reference, sway_m_s=0.02)
        mpc.prepare()
        state = state + np.array([0.0125, 0.0, 0.0, 0.0, 0.0])
    assert result.status is SolveStatus.SOLVED
    assert kernels.compiled_signatures() == before
