"""The MPC's QP as the solver sees it, not the command after the guard.

Every row of the QP is checked against a prediction rebuilt here step by step from the
model's own discretisation (``discretise`` without sway; scipy's ``expm`` of the
Jacobians with it), never from the controller's matrices; the solution is checked
against the hard bounds before any clip, the slacks one by one, and the two backends
against each other.
"""

from __future__ import annotations

import dataclasses
from functools import cache

import numpy as np
import numpy.typing as npt
import pytest
import scipy.linalg

from asr_autopilot.control.linearise import jacobians, rk4
from asr_autopilot.control.mpc import (
    IncrementalMpc,
    MpcResult,
    Slack,
    SolveStatus,
)
from asr_autopilot.control.mpc_settings import MpcSettings
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.config import config_dir, load_controller, preset_path
from asr_autopilot.vehicle.model import N_STATE, ModelParams, SwayModel, discretise

FloatArray = npt.NDArray[np.float64]
Models = list[tuple[FloatArray, FloatArray, FloatArray]]


@cache
def configuration(name: str) -> tuple[ModelParams, MpcSettings, SwayModel | None]:
    """The paper preset, the asr preset, and what the robot flies (autopilot.toml's [mpc]
    over asr.toml, with the estimator's sway model)."""
    if name == "flown":
        flown = load_autopilot(config_dir() / "autopilot.toml")
        return flown.controller.vehicle.model, flown.controller.mpc, flown.ekf.sway_model()
    preset = load_controller(preset_path(name))
    return preset.vehicle.model, preset.mpc, None


CONFIGURATIONS = ("paper", "asr", "flown")


def line_reference(n: int, east_m: float = 1.0, speed_m_s: float = 0.25) -> FloatArray:
    t = 0.05 * np.arange(1, n + 1)
    return np.column_stack(
        [speed_m_s * t, np.full(n, east_m), np.zeros(n), np.full(n, speed_m_s), np.zeros(n)]
    )


def models_at(
    model: ModelParams,
    sway: SwayModel | None,
    points: FloatArray,
    taus: FloatArray,
    dt_s: float,
) -> Models:
    """(A_d, B_d, c_d) of eq. 9 at each operating point, one at a time."""
    out: Models = []
    for x, tau in zip(points, taus, strict=True):
        if sway is None:
            dm = discretise(model, x, tau, dt_s)
            out.append((dm.A_d, dm.B_d, dm.c_d))
            continue
        n = x.size
        A_c, B_c = jacobians(model, sway, x[None, :])
        aug = np.zeros((n + 2, n + 2))
        aug[:n, :n] = A_c[0] * dt_s
        aug[:n, n:] = B_c * dt_s
        e = scipy.linalg.expm(aug)
        A, B = e[:n, :n], e[:n, n:]
        c = rk4(model, sway, x[None, :], tau[None, :], dt_s)[0] - A @ x - B @ tau
        out.append((A, B, c))
    return out


def rollout(models: Models, x0: FloatArray, tau0: FloatArray, moves: FloatArray) -> FloatArray:
    """x(k+1..k+Np) under the moves (Nc, 2), the last held (eq. 10's input sequence)."""
    x, tau, out = x0.copy(), tau0.copy(), []
    for j, (A, B, c) in enumerate(models):
        if j < len(moves):
            tau = tau + moves[j]
        x = A @ x + B @ tau + c
        out.append(x)
    return np.array(out)


def superposition(
    models: Models, x0: FloatArray, tau0: FloatArray, nc: int
) -> tuple[FloatArray, FloatArray]:
    """(free response (Np, nx), Theta (Np, nx, Nc*2)) by one rollout per unit move."""
    free = rollout(models, x0, tau0, np.zeros((nc, 2)))
    cols = [
        rollout(models, x0, tau0, np.eye(2 * nc)[i].reshape(nc, 2)) - free for i in range(2 * nc)
    ]
    return free, np.stack(cols, axis=-1)


def check_rows(
    mpc: IncrementalMpc,
    free: FloatArray,
    theta: FloatArray,
    reference: FloatArray,
    tau0: FloatArray,
) -> None:
    """Every row and bound of the last QP against the independent prediction."""
    s, n_du, nc = mpc.settings, mpc.n_du, mpc.nc
    P, q, A, lo, hi = mpc.last_qp()
    n_var = mpc.n_var
    # simple bounds: the dU box and eps >= 0
    np.testing.assert_array_equal(lo[:n_du], np.tile(s.dtau_min, nc))
    np.testing.assert_array_equal(hi[:n_du], np.tile(s.dtau_max, nc))
    np.testing.assert_array_equal(lo[n_du:n_var], 0.0)
    # U rows: tau(k-1) + the running sum of the moves inside U
    U = A[n_var : n_var + n_du, :n_du]
    np.testing.assert_array_equal(U, np.kron(np.tril(np.ones((nc, nc))), np.eye(2)))
    np.testing.assert_allclose(lo[n_var : n_var + n_du], np.tile(s.tau_min - tau0, nc))
    np.testing.assert_allclose(hi[n_var : n_var + n_du], np.tile(s.tau_max - tau0, nc))
    # speed rows at every step where the model changes over the horizon, else 1..Nc, Np
    steps, _, _ = mpc.speed_rows()
    if s.linearisation == "plan" or mpc.sway is not None:
        np.testing.assert_array_equal(steps, np.arange(mpc.np_))
    else:
        np.testing.assert_array_equal(steps, [*range(nc), mpc.np_ - 1])
    rows = A[n_var + n_du :]
    row_lo, row_hi = lo[n_var + n_du :], hi[n_var + n_du :]
    half = len(rows) // 2
    limits = {
        3: (s.surge_min_m_s, s.surge_max_m_s, Slack.SURGE_LOWER, Slack.SURGE_UPPER),
        4: (
            -s.yaw_rate_max_rad_s,
            s.yaw_rate_max_rad_s,
            Slack.YAW_RATE_LOWER,
            Slack.YAW_RATE_UPPER,
        ),
    }
    for i, step in enumerate(steps):
        for k, state in enumerate((3, 4)):
            vmin, vmax, slack_lo, slack_hi = limits[state]
            up, down = 2 * i + k, half + 2 * i + k
            want_slack = np.zeros(4)
            np.testing.assert_allclose(rows[up, :n_du], theta[step, state], atol=1e-9)
            np.testing.assert_allclose(rows[down, :n_du], theta[step, state], atol=1e-9)
            want_slack[slack_hi] = -1.0  # only its own slack softens it
            np.testing.assert_array_equal(rows[up, n_du:], want_slack)
            want_slack[:] = 0.0
            want_slack[slack_lo] = 1.0
            np.testing.assert_array_equal(rows[down, n_du:], want_slack)
            assert row_hi[up] == pytest.approx(vmax - free[step, state], abs=1e-9)
            assert row_lo[down] == pytest.approx(vmin - free[step, state], abs=1e-9)
            assert row_lo[up] <= -1e29 and row_hi[down] >= 1e29
    # cost: P = 2 blkdiag(Theta' Q Theta + R, rho_2 I), q = [2 Theta' Q E; rho_1]
    out = list(s.output_indices)
    th = theta[:, out, :].reshape(-1, n_du)
    qbar = np.tile(np.asarray(s.q_weights)[out], mpc.np_)
    err = (free[:, out] - reference[:, out]).ravel()
    H = th.T @ (qbar[:, None] * th) + np.diag(np.tile(s.r_weights, nc))
    np.testing.assert_allclose(P[:n_du, :n_du], 2.0 * H, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(q[:n_du], 2.0 * th.T @ (qbar * err), rtol=1e-9, atol=1e-8)
    np.testing.assert_array_equal(P[n_du:, n_du:], 2.0 * s.slack_weight * np.eye(4))
    np.testing.assert_array_equal(P[:n_du, n_du:], 0.0)
    np.testing.assert_array_equal(q[n_du:], s.slack_linear_weight)


@pytest.mark.parametrize("name", CONFIGURATIONS)
def test_every_qp_row_is_the_prediction_it_comes_from(name: str) -> None:
    # given each configuration, two consecutive steps (the second along the first's plan)
    model, s, sway = configuration(name)
    mpc = IncrementalMpc(model, s, sway=sway)
    np_, nc, dt = s.prediction_horizon, s.control_horizon, s.dt_s
    ref = line_reference(np_, east_m=0.6)
    x0 = np.array([0.0, 0.0, 0.3, 0.15, 0.1])
    v0 = 0.03 if sway is not None else 0.0
    full0 = x0 if sway is None else np.append(x0, v0)
    tau0 = np.array([0.4, 0.02])
    first = mpc.step(x0, ref, tau_prev=tau0, sway_m_s=v0)
    assert first.status is SolveStatus.SOLVED
    # then the first step's rows are those of the model at the state now, every step
    points, taus = np.tile(full0, (np_, 1)), np.tile(tau0, (np_, 1))
    free, theta = superposition(models_at(model, sway, points, taus, dt), full0, tau0, nc)
    check_rows(mpc, free, theta, ref, tau0)
    # and the second step's are those along the first's plan (plan linearisation) or at
    # the new state (state linearisation)
    planned = free + theta @ first.delta_plan.ravel()
    x1 = full0.copy()
    x1[:2] += [0.01, -0.005]
    x1[3] += 0.02
    ref1 = line_reference(np_, east_m=0.6) + np.array([0.0125, 0, 0, 0, 0])
    second = mpc.step(x1[:N_STATE], ref1, sway_m_s=float(x1[-1]) if sway else 0.0)
    assert second.status is SolveStatus.SOLVED
    tau1 = first.tau
    if s.linearisation == "plan":
        plan_taus = tau0 + np.cumsum(first.delta_plan, axis=0)[np.minimum(np.arange(np_), nc - 1)]
        points, taus = planned, np.vstack([plan_taus[1:], plan_taus[-1:]])
    else:
        points, taus = np.tile(x1, (np_, 1)), np.tile(tau1, (np_, 1))
    free, theta = superposition(models_at(model, sway, points, taus, dt), x1, tau1, nc)
    check_rows(mpc, free, theta, ref1, tau1)


def _forced_surge_violation(s: MpcSettings) -> MpcResult:
    """At 0.5 m/s against a 0.3 m/s limit, braking at most 0.1 N more per step, turning
    towards a line 2 m to starboard: the surge limit cannot hold over the first steps."""
    s = dataclasses.replace(
        s, surge_max_m_s=0.3, yaw_rate_max_rad_s=0.5, dtau_min=(-0.1, -0.3), dtau_max=(0.1, 0.3)
    )
    mpc = IncrementalMpc(ModelParams(), s)
    ref = line_reference(s.prediction_horizon, east_m=2.0, speed_m_s=0.5)
    result = mpc.step(np.array([0.0, 0.0, 0.0, 0.5, 0.2]), ref, tau_prev=np.array([3.0, 0.0]))
    assert result.status is SolveStatus.SOLVED
    return result


def test_a_forced_surge_violation_leaves_the_yaw_rate_limit_whole() -> None:
    result = _forced_surge_violation(MpcSettings())
    # then the surge limit gives, by its own slack only
    u, r = result.predicted_states[:, 3], result.predicted_states[:, 4]
    assert result.slacks[Slack.SURGE_UPPER] > 0.05, result.slacks
    assert u.max() == pytest.approx(0.3 + result.slacks[Slack.SURGE_UPPER], abs=1e-9)
    # and the yaw rate, which the robot can keep within its limit, stays within it
    assert result.slacks[Slack.YAW_RATE_UPPER] == 0.0, result.slacks
    assert np.abs(r).max() <= 0.5 + 1e-9, np.abs(r).max()
    assert np.abs(r).max() > 0.45  # the limit was binding: the case tests something
    assert result.slacks[Slack.SURGE_LOWER] == result.slacks[Slack.YAW_RATE_LOWER] == 0.0


def _forced_yaw_rate_violation(s: MpcSettings) -> MpcResult:
    """Turning at 0.8 rad/s against a 0.5 rad/s limit, the yaw moment changing by at most
    0.02 N m a step, towards a heading that turns at 1.5 rad/s: the yaw-rate limit
    cannot hold over the first steps, and tracking pulls it further."""
    s = dataclasses.replace(s, yaw_rate_max_rad_s=0.5, dtau_min=(-1.0, -0.02), dtau_max=(1.0, 0.02))
    t = s.dt_s * np.arange(1, s.prediction_horizon + 1)
    zeros = np.zeros_like(t)
    ref = np.column_stack([zeros, zeros, 1.5 * t, zeros, np.full_like(t, 1.5)])
    mpc = IncrementalMpc(ModelParams(), s)
    result = mpc.step(np.array([0.0, 0.0, 0.0, 0.0, 0.8]), ref, tau_prev=np.array([0.0, 0.12]))
    assert result.status is SolveStatus.SOLVED
    return result


def test_slack_weights_set_how_far_a_limit_that_must_give_gives() -> None:
    # given the forced yaw-rate violation, with the default (exact) weights: only as far
    # as it must, whatever the weights above the limit's multiplier
    forced = _forced_yaw_rate_violation(MpcSettings()).slacks[Slack.YAW_RATE_UPPER]
    assert forced > 0.1
    for factor in (0.5, 2.0):
        s = MpcSettings(slack_linear_weight=1e4 * factor, slack_weight=1e4 * factor)
        assert _forced_yaw_rate_violation(s).slacks[Slack.YAW_RATE_UPPER] == pytest.approx(
            forced, abs=1e-9
        )
    # when the weights are low enough that tracking pulls beyond the forced violation
    got = {}
    for factor in (0.5, 1.0, 2.0):
        s = MpcSettings(slack_linear_weight=1.0 * factor, slack_weight=10.0 * factor)
        got[factor] = _forced_yaw_rate_violation(s).slacks[Slack.YAW_RATE_UPPER]
    # then halving the weights lets it give more, doubling less, never less than it must
    assert got[0.5] > got[1.0] + 1e-3 > got[2.0] + 2e-3, got
    assert got[2.0] >= forced - 1e-9, (got, forced)


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_with_feasible_limits_every_slack_is_zero(solver: str) -> None:
    # given references faster and turnier than the limits, from states inside them
    rng = np.random.default_rng(21)
    # (OSQP needs up to 2000 iterations on these: cond(P) ~ 1e6 with the paper's R)
    s = MpcSettings(solver=solver, surge_max_m_s=0.35, yaw_rate_max_rad_s=0.4, max_iter=20000)
    active = 0
    for _ in range(20):
        x = np.array([*rng.normal(0.0, 0.5, 2), rng.normal(0.0, 0.4), 0.0, 0.0])
        x[3] = rng.uniform(-0.1, 0.3)
        x[4] = rng.uniform(-0.3, 0.3)
        ref = line_reference(15, east_m=rng.uniform(-3.0, 3.0), speed_m_s=0.6)
        result = IncrementalMpc(ModelParams(), s).step(x, ref, tau_prev=np.zeros(2))
        assert result.status is SolveStatus.SOLVED
        # then no slack is used: a limit that can hold, holds
        tol = 0.0 if solver == "daqp" else 1e-5
        assert np.all(result.slacks <= tol), result.slacks
        pred = result.predicted_states
        assert pred[:, 3].max() <= 0.35 + 1e-5 and np.abs(pred[:, 4]).max() <= 0.4 + 1e-5
        active += bool(pred[:, 3].max() > 0.35 - 1e-4 or np.abs(pred[:, 4]).max() > 0.4 - 1e-4)
    assert active >= 10, f"want most cases on a limit, got {active} of 20"


@pytest.mark.parametrize("name", CONFIGURATIONS)
def test_the_qp_solution_itself_keeps_u_and_du(name: str) -> None:
    # given tight input bounds and states far from the reference
    model, flown, sway = configuration(name)
    s = dataclasses.replace(flown, dtau_min=(-0.2, -0.02), dtau_max=(0.15, 0.02))
    rng = np.random.default_rng(5)
    for _ in range(10):
        mpc = IncrementalMpc(model, s, sway=sway)
        x = np.array([*rng.normal(0.0, 1.0, 2), rng.normal(0.0, 1.0), 0.1, 0.0])
        tau0 = rng.uniform(np.array(s.tau_min), np.array(s.tau_max))
        ref = line_reference(s.prediction_horizon, east_m=rng.uniform(-2.0, 2.0))
        result = mpc.step(x, ref, tau_prev=tau0)
        assert result.status is SolveStatus.SOLVED
        # then the plan the solver returned, before any guard, is inside dU and U
        plan = result.delta_plan
        assert np.all(plan >= np.array(s.dtau_min) - 1e-9), plan
        assert np.all(plan <= np.array(s.dtau_max) + 1e-9), plan
        taus = tau0 + np.cumsum(plan, axis=0)
        assert np.all(taus >= np.array(s.tau_min) - 1e-9), taus
        assert np.all(taus <= np.array(s.tau_max) + 1e-9), taus
        assert not result.clipped
        assert mpc.counters.clip_count == 0
        assert result.active_input_bound


@pytest.mark.parametrize("name", CONFIGURATIONS)
def test_both_backends_solve_the_same_qp_to_the_same_point(name: str) -> None:
    model, s, sway = configuration(name)
    tight = dataclasses.replace(s, eps_abs=1e-8, eps_rel=1e-8, max_iter=100000)
    rng = np.random.default_rng(9)
    for _ in range(5):
        x = np.array([*rng.normal(0.0, 0.5, 2), rng.normal(0.0, 0.4), 0.1, 0.05])
        tau0 = rng.uniform(-0.5, 0.5, 2) * np.array([1.0, 0.05])
        ref = line_reference(s.prediction_horizon, east_m=rng.uniform(-1.0, 1.0))
        daqp_mpc = IncrementalMpc(model, dataclasses.replace(tight, solver="daqp"), sway=sway)
        osqp_mpc = IncrementalMpc(model, dataclasses.replace(tight, solver="osqp"), sway=sway)
        a = daqp_mpc.step(x, ref, tau_prev=tau0, sway_m_s=0.02)
        b = osqp_mpc.step(x, ref, tau_prev=tau0, sway_m_s=0.02)
        assert (a.solver, b.solver) == ("daqp", "osqp")
        assert a.status is SolveStatus.SOLVED and b.status is SolveStatus.SOLVED, b.solver_status
        # the same QP ...
        for got, want in zip(osqp_mpc.last_qp(), daqp_mpc.last_qp(), strict=True):
            np.testing.assert_array_equal(got, want)
        # ... and the same solution, to OSQP's tolerance
        np.testing.assert_allclose(b.delta_plan, a.delta_plan, atol=1e-4)
        np.testing.assert_allclose(b.slacks, a.slacks, atol=1e-5)


def test_a_failed_solve_is_counted_by_kind_and_falls_back() -> None:
    mpc = IncrementalMpc(ModelParams(), MpcSettings())
    ref = line_reference(15, east_m=2.0)
    assert mpc.step(np.zeros(5), ref, tau_prev=np.array([2.0, 0.5])).status is SolveStatus.SOLVED
    mpc.set_iteration_limit(1)
    result = mpc.step(np.array([0.5, 0.5, 1.0, 0.3, 0.4]), ref)
    assert result.status is SolveStatus.FALLBACK_PLAN
    assert result.solver_status == "iteration_limit"
    c = mpc.counters
    assert (c.steps, c.solved, c.fallbacks, c.max_iter_hits, c.fallback_plan) == (2, 1, 1, 1, 1)
    assert c.failure_statuses == {"iteration_limit": 1}
    mpc.step(np.array([np.nan, 0, 0, 0, 0]), ref)
    assert (mpc.counters.fallbacks, mpc.counters.non_finite_inputs) == (2, 1)
    assert mpc.counters.as_dict()["fallbacks"] == 2
