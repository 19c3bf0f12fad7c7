"""The incremental MPC (eqs. 10-13) against independent solutions of the same QP.

The independent reference builds the prediction of eq. 10 by superposition: it rolls
the discretised affine model forward once with every increment zero (the free
response) and once per unit increment (the columns of Theta), with plain loops and
none of the controller's index tricks. The unconstrained optimum is then the closed
form dU* = -(Theta' Q Theta + R)^-1 Theta' Q E; constrained solutions are checked
through the KKT conditions of the QP the controller hands to OSQP.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import strategies as st

from asr_autopilot.control.adaptive import AdaptiveSettings, adaptive_weights
from asr_autopilot.control.linearise import rk4
from asr_autopilot.control.mpc import IncrementalMpc, MpcResult, SolveStatus
from asr_autopilot.control.mpc_settings import MpcSettings
from asr_autopilot.errors import DimensionError, SettingError
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.config import config_dir
from asr_autopilot.vehicle.model import N_STATE, ModelParams, SwayModel, discretise, rk4_step

FloatArray = npt.NDArray[np.float64]

MODEL = ModelParams()
PAPER = MpcSettings()
#: Bounds so wide that nothing is ever active: the closed form applies.
LOOSE = dataclasses.replace(
    PAPER,
    tau_min=(-1e3, -1e3),
    tau_max=(1e3, 1e3),
    dtau_min=(-1e3, -1e3),
    dtau_max=(1e3, 1e3),
    surge_min_m_s=-10.0,
    surge_max_m_s=10.0,
    yaw_rate_max_rad_s=50.0,
    eps_abs=1e-9,
    eps_rel=1e-9,
    max_iter=100000,
)
#: Bounds tight enough to be active from the random states below.
TIGHT = dataclasses.replace(
    PAPER,
    tau_min=(-2.0, -0.5),
    tau_max=(2.0, 0.5),
    dtau_min=(-0.3, -0.3),
    dtau_max=(0.3, 0.3),
    eps_abs=1e-9,
    eps_rel=1e-9,
    max_iter=200000,
)


def line_reference(t0_s: float, n: int, north0_m: float = 0.0, east_m: float = 1.0) -> FloatArray:
    """eta_ref(k+1..k+n) for a line east = const, north at 0.25 m/s, heading north."""
    t = t0_s + 0.05 * np.arange(1, n + 1)
    return np.column_stack(
        [north0_m + 0.25 * t, np.full(n, east_m), np.zeros(n), np.full(n, 0.25), np.zeros(n)]
    )


def independent_prediction(
    state: FloatArray, tau_prev: FloatArray, s: MpcSettings
) -> tuple[FloatArray, FloatArray]:
    """(free response (Np*5,), Theta (Np*5, Nc*2)) of eq. 10 by superposition."""
    dm = discretise(MODEL, state, tau_prev, s.dt_s)

    def rollout(moves: FloatArray) -> FloatArray:
        x = state.copy()
        tau = tau_prev.copy()
        out = []
        for i in range(s.prediction_horizon):
            if i < s.control_horizon:
                tau = tau + moves[2 * i : 2 * i + 2]
            x = dm.A_d @ x + dm.B_d @ tau + dm.c_d
            out.append(x)
        return np.concatenate(out)

    n_du = 2 * s.control_horizon
    free = rollout(np.zeros(n_du))
    theta = np.column_stack([rollout(np.eye(n_du)[j]) - free for j in range(n_du)])
    return free, theta


def closed_form(
    state: FloatArray, reference: FloatArray, tau_prev: FloatArray, s: MpcSettings
) -> FloatArray:
    """The unconstrained minimiser of eq. 11 (slack zero), from the independent prediction."""
    free, theta = independent_prediction(state, tau_prev, s)
    q = np.tile(np.asarray(s.q_weights), s.prediction_horizon)
    r = np.tile(np.asarray(s.r_weights), s.control_horizon)
    err = free - reference.ravel()
    H = theta.T @ (q[:, None] * theta) + np.diag(r)
    return np.asarray(-np.linalg.solve(H, theta.T @ (q * err)))


def random_state(rng: np.random.Generator) -> FloatArray:
    return np.array(
        [
            rng.normal(0.0, 0.5),
            rng.normal(0.0, 0.5),
            rng.normal(0.0, 0.4),
            rng.uniform(-0.1, 0.4),
            rng.normal(0.0, 0.3),
        ]
    )


@pytest.mark.parametrize("seed", range(20))
def test_unconstrained_solution_matches_closed_form(seed: int) -> None:
    # given a random state and wide bounds
    rng = np.random.default_rng(seed)
    state = random_state(rng)
    tau_prev = rng.uniform(-1.0, 1.0, 2)
    reference = line_reference(0.0, PAPER.prediction_horizon, east_m=rng.uniform(-1.0, 1.0))
    mpc = IncrementalMpc(MODEL, LOOSE)
    # when the MPC solves
    result = mpc.step(state, reference, tau_prev=tau_prev)
    # then its plan is the closed-form optimum (so P and q are doubled consistently)
    want = closed_form(state, reference, tau_prev, LOOSE)
    got = result.delta_plan.ravel()
    assert result.status is SolveStatus.SOLVED
    assert not result.constrained
    scale = max(1.0, float(np.max(np.abs(want))))
    assert np.max(np.abs(got - want)) < 1e-6 * scale, f"want {want[:2]}, got {got[:2]}"
    np.testing.assert_allclose(result.tau, tau_prev + want[:2], atol=1e-6 * scale)


def test_prediction_matches_independent_superposition() -> None:
    rng = np.random.default_rng(7)
    mpc = IncrementalMpc(MODEL, PAPER)
    for _ in range(10):
        state, tau_prev = random_state(rng), rng.uniform(-2.0, 2.0, 2)
        free_want, theta_want = independent_prediction(state, tau_prev, PAPER)
        free_got, theta_got = mpc.prediction(state, tau_prev)
        np.testing.assert_allclose(free_got.ravel(), free_want, atol=1e-12)
        np.testing.assert_allclose(theta_got, theta_want, atol=1e-12)


def test_linear_prediction_tracks_the_nonlinear_model_over_the_horizon() -> None:
    # The held linearisation is the documented approximation: over the 0.75 s horizon
    # from a turning, moving state its position error stays in the millimetres.
    state = np.array([0.0, 0.0, 0.3, 0.3, 0.5])
    tau_prev = np.array([1.5, 0.02])
    mpc = IncrementalMpc(MODEL, PAPER)
    free, _ = mpc.prediction(state, tau_prev)
    x = state.copy()
    for i in range(PAPER.prediction_horizon):
        x = rk4_step(MODEL, x, tau_prev, PAPER.dt_s)
        assert np.hypot(*(free[i, :2] - x[:2])) < 5e-3, f"step {i}: {free[i]} vs {x}"


def kkt_residuals(mpc: IncrementalMpc, z: FloatArray, y: FloatArray) -> dict[str, float]:
    P, q, A, lo, hi = mpc.last_qp()
    Az = A @ z
    scale = max(1.0, float(np.max(np.abs(q))))
    # A row pushing on a bound that is absent (OSQP infinity) must carry no multiplier.
    upper_active = (y > 0) & (hi < 1e29)
    lower_active = (y < 0) & (lo > -1e29)
    absent = ((y > 0) & (hi >= 1e29)) | ((y < 0) & (lo <= -1e29))
    return {
        "stationarity": float(np.max(np.abs(P @ z + q + A.T @ y))) / scale,
        "primal": float(max(np.max(lo - Az), np.max(Az - hi), 0.0)),
        "complementarity_upper": float(
            np.max(np.abs(y[upper_active] * (hi - Az)[upper_active]), initial=0.0)
        ),
        "complementarity_lower": float(
            np.max(np.abs(y[lower_active] * (Az - lo)[lower_active]), initial=0.0)
        ),
        "multiplier_on_absent_bound": float(np.max(np.abs(y[absent]), initial=0.0)),
    }


@pytest.mark.parametrize("seed", range(20))
def test_constrained_solution_satisfies_kkt(seed: int) -> None:
    # given states from which the thrust and increment bounds bind
    rng = np.random.default_rng(100 + seed)
    state = random_state(rng) * 2.0
    tau_prev = rng.uniform(-0.5, 0.5, 2)
    reference = line_reference(0.0, PAPER.prediction_horizon, east_m=1.5)
    mpc = IncrementalMpc(MODEL, TIGHT)
    result = mpc.step(state, reference, tau_prev=tau_prev)
    assert result.status is SolveStatus.SOLVED
    # then the solver's point is a KKT point of the QP: optimal, not just feasible
    z, y = mpc.last_solution()
    np.testing.assert_allclose(z[: mpc.n_du], result.delta_plan.ravel())
    res = kkt_residuals(mpc, z, y)
    assert res["stationarity"] < 1e-6, res
    assert res["primal"] < 1e-7, res
    assert res["complementarity_upper"] < 1e-7, res
    assert res["complementarity_lower"] < 1e-7, res
    assert res["multiplier_on_absent_bound"] < 1e-9, res


def test_some_constrained_cases_really_are_constrained() -> None:
    # Guard for the KKT test above: its cases must exercise active bounds.
    active = 0
    for seed in range(20):
        rng = np.random.default_rng(100 + seed)
        state = random_state(rng) * 2.0
        result = IncrementalMpc(MODEL, TIGHT).step(
            state, line_reference(0.0, 15, east_m=1.5), tau_prev=rng.uniform(-0.5, 0.5, 2)
        )
        active += result.active_input_bound
    assert active >= 10, f"want most cases with an active bound, got {active} of 20"


def test_default_tolerance_is_accurate_where_osqp_default_is_not() -> None:
    # DESIGN.md: OSQP's default 1e-3 gives errors of the order of the output; the
    # shipped 1e-6 does not. Compared with DAQP's exact solve of the same QP.
    rng = np.random.default_rng(3)
    worst = {1e-3: 0.0, 1e-6: 0.0}
    for _ in range(30):
        state = random_state(rng) * 2.0
        tau_prev = rng.uniform(-0.5, 0.5, 2)
        ref = line_reference(0.0, 15, east_m=1.0)
        exact = IncrementalMpc(MODEL, TIGHT).step(state, ref, tau_prev=tau_prev).tau
        for eps, so_far in worst.items():
            s = dataclasses.replace(TIGHT, solver="osqp", eps_abs=eps, eps_rel=eps, max_iter=4000)
            got = IncrementalMpc(MODEL, s).step(state, ref, tau_prev=tau_prev).tau
            worst[eps] = max(so_far, float(np.max(np.abs(got - exact))))
    assert worst[1e-6] < 5e-4, worst  # measured 1.9e-4 N over these 30 cases
    assert worst[1e-3] > 10 * worst[1e-6], worst


def test_braking_uses_the_lower_increment_bound_with_the_right_sign() -> None:
    # given full forward thrust and a reference far behind the robot
    s = dataclasses.replace(PAPER, dtau_min=(-0.2, -0.2), dtau_max=(0.5, 0.5))
    mpc = IncrementalMpc(MODEL, s)
    state = np.array([5.0, 1.0, 0.0, 0.4, 0.0])
    reference = line_reference(0.0, 15, north0_m=0.0)  # 5 m behind
    result = mpc.step(state, reference, tau_prev=np.array([3.0, 0.0]))
    # then it cuts thrust as fast as allowed: exactly dtau_min, not -dtau_min
    assert result.tau[0] == pytest.approx(3.0 - 0.2, abs=1e-9)
    assert result.active_input_bound


def test_slack_softens_the_surge_limit_and_only_as_much_as_needed() -> None:
    # given a reference faster than the surge limit
    s = dataclasses.replace(PAPER, surge_max_m_s=0.3)
    mpc = IncrementalMpc(MODEL, s)
    fast = line_reference(0.0, 15)
    fast[:, 0] = 0.8 * 0.05 * np.arange(1, 16) + 0.0
    fast[:, 3] = 0.8
    x = np.array([0.0, 1.0, 0.0, 0.3, 0.0])
    result = mpc.step(x, fast, tau_prev=np.array([2.0, 0.0]))
    # then every predicted surge is within the limit plus the slack
    assert result.status is SolveStatus.SOLVED
    u_pred = result.predicted_states[:, 3]
    assert np.all(u_pred <= 0.3 + result.slack + 1e-6), (u_pred.max(), result.slack)
    # and with a cheap slack (both weights: the default linear one alone holds the limit
    # exactly) the limit gives way more than with the default
    cheap_s = dataclasses.replace(s, slack_weight=1e-3, slack_linear_weight=0.0)
    cheap = IncrementalMpc(MODEL, cheap_s)
    cheap_result = cheap.step(x, fast, tau_prev=np.array([2.0, 0.0]))
    assert cheap_result.slack > result.slack
    assert cheap_result.predicted_states[:, 3].max() > u_pred.max()


def test_speed_rows_at_steps_one_to_nc_and_np_bound_every_predicted_step() -> None:
    # The limits are imposed at steps 1..Nc and Np only (monotone after the last move).
    rng = np.random.default_rng(11)
    s = dataclasses.replace(PAPER, surge_max_m_s=0.35, yaw_rate_max_rad_s=0.4)
    for _ in range(30):
        mpc = IncrementalMpc(MODEL, s)
        x = random_state(rng)
        x[3] = min(x[3], 0.35)
        x[4] = float(np.clip(x[4], -0.4, 0.4))
        ref = line_reference(0.0, 15, east_m=rng.uniform(-3.0, 3.0))
        ref[:, 3] = 0.6
        result = mpc.step(x, ref, tau_prev=rng.uniform(-1.0, 1.0, 2))
        pred = result.predicted_states
        slack = result.slack + 2e-5  # the solver's 1e-6 tolerance on scaled rows
        assert np.all(pred[:, 3] <= 0.35 + slack), pred[:, 3]
        assert np.all(np.abs(pred[:, 4]) <= 0.4 + slack), pred[:, 4]


bounded_floats = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False)


def test_heading_wraps_to_the_shortest_turn() -> None:
    ref = line_reference(0.0, 15)
    state = np.array([0.0, 1.0, 0.2, 0.2, 0.0])
    turned = state.copy()
    turned[2] += 4 * np.pi
    a = IncrementalMpc(MODEL, PAPER).step(state, ref).tau
    b = IncrementalMpc(MODEL, PAPER).step(turned, ref).tau
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_reused_controller_agrees_with_a_fresh_one() -> None:
    # The in-place update path (fixed sparsity, Px/Ax refresh, warm start) must give
    # the same answer as a newly set-up problem.
    rng = np.random.default_rng(5)
    used = IncrementalMpc(MODEL, TIGHT)
    x = np.zeros(5)
    for k in range(30):
        used.step(x, line_reference(0.05 * k, 15), tau_prev=rng.uniform(-0.5, 0.5, 2))
        x = random_state(rng)
    tau_prev = np.array([0.3, -0.1])
    ref = line_reference(2.0, 15, east_m=-0.5)
    got = used.step(x, ref, tau_prev=tau_prev)
    want = IncrementalMpc(MODEL, TIGHT).step(x, ref, tau_prev=tau_prev)
    np.testing.assert_allclose(got.delta_plan, want.delta_plan, atol=1e-6)


def test_pose_output_tracks_only_x_y_theta() -> None:
    s = dataclasses.replace(LOOSE, output="pose")
    mpc = IncrementalMpc(MODEL, s)
    ref = line_reference(0.0, 15)
    ref_with_other_speeds = ref.copy()
    ref_with_other_speeds[:, 3:] = [5.0, 2.0]  # ignored by the pose output
    a = mpc.step(np.zeros(5), ref, tau_prev=np.zeros(2))
    b = IncrementalMpc(MODEL, s).step(np.zeros(5), ref_with_other_speeds, tau_prev=np.zeros(2))
    np.testing.assert_allclose(a.tau, b.tau, atol=1e-9)
    assert a.q_weights.shape == (3,)


def test_adaptive_weights_come_from_the_predicted_error() -> None:
    adaptive = AdaptiveSettings(enabled=True)
    mpc = IncrementalMpc(MODEL, LOOSE, adaptive)
    ref = line_reference(0.0, 15, east_m=3.0)
    state = np.zeros(5)
    result = mpc.step(state, ref, tau_prev=np.zeros(2))
    # With no previous plan the prediction is the free response.
    free, _ = mpc.prediction(state, np.zeros(2))
    want = adaptive_weights(free - ref, adaptive, range(5), mpc.q_fixed, ref[:, 2])
    np.testing.assert_allclose(result.q_weights, want, rtol=1e-12)
    assert result.q_weights[1] > result.q_weights[0], "the 3 m east error should weigh most"


def test_solver_failure_falls_back_to_the_plan_then_ramps_to_neutral() -> None:
    # given a good plan from a normal solve
    s = dataclasses.replace(PAPER, dtau_min=(-0.3, -0.3), dtau_max=(0.3, 0.3))
    mpc = IncrementalMpc(MODEL, s)
    ref = line_reference(0.0, 15, east_m=2.0)
    first = mpc.step(np.zeros(5), ref, tau_prev=np.array([2.0, 0.5]))
    assert first.status is SolveStatus.SOLVED
    # when the solver can no longer solve (one active-set change cannot reach the optimum)
    mpc.set_iteration_limit(1)
    statuses = []
    taus = [first.tau]
    for k in range(1, 30):  # 4 N at 0.3 N per step takes 14 steps to reach zero
        result = mpc.step(np.array([0.5, 0.5, 1.0, 0.3, 0.4]) * k / 10, ref)
        statuses.append(result.status)
        taus.append(result.tau)
    # then it uses the remaining Nc - 1 moves of the plan, then ramps to zero
    nc = s.control_horizon
    assert statuses[: nc - 1] == [SolveStatus.FALLBACK_PLAN] * (nc - 1)
    assert all(st_ is SolveStatus.FALLBACK_NEUTRAL for st_ in statuses[nc - 1 :])
    np.testing.assert_allclose(
        taus[nc - 1], first.tau + first.delta_plan[1:].sum(axis=0), atol=1e-5
    )
    steps = np.diff(np.array(taus), axis=0)
    assert np.all(steps >= -0.3 - 1e-9) and np.all(steps <= 0.3 + 1e-9)
    np.testing.assert_allclose(taus[-1], 0.0, atol=1e-12)


def test_non_finite_state_never_reaches_the_command() -> None:
    mpc = IncrementalMpc(MODEL, PAPER)
    ref = line_reference(0.0, 15)
    for bad in (np.nan, np.inf, -np.inf):
        state = np.array([0.0, bad, 0.0, 0.0, 0.0])
        result = mpc.step(state, ref, tau_prev=np.array([1.0, 0.0]))
        assert result.status is not SolveStatus.SOLVED
        assert np.all(np.isfinite(result.tau))
        assert abs(result.tau[0] - 1.0) <= 1.0 + 1e-12  # within one increment of tau(k-1)
    nan_ref = ref.copy()
    nan_ref[3, 1] = np.nan
    assert np.all(np.isfinite(mpc.step(np.zeros(5), nan_ref).tau))


def test_shapes_and_inconsistent_settings_are_refused() -> None:
    mpc = IncrementalMpc(MODEL, PAPER)
    with pytest.raises(DimensionError, match=r"state must have shape \(5,\)"):
        mpc.step(np.zeros(4), line_reference(0.0, 15))
    with pytest.raises(DimensionError, match=r"reference must have shape \(15, 5\)"):
        mpc.step(np.zeros(5), line_reference(0.0, 14))
    with pytest.raises(SettingError, match="control_horizon"):
        dataclasses.replace(PAPER, control_horizon=20)
    with pytest.raises(SettingError, match="tau_min"):
        dataclasses.replace(PAPER, tau_min=(5.0, -4.0))


# ------------------------------------------- per-step linearisation and sway
LONG_PLAN = dataclasses.replace(PAPER, prediction_horizon=50, linearisation="plan")


def _planned_rollout(mpc: IncrementalMpc, state: FloatArray, result: MpcResult) -> FloatArray:
    """The nonlinear model (with the MPC's sway, if any) run under the optimal plan."""
    taus = mpc.tau_prev - result.delta_plan[0] + np.cumsum(result.delta_plan, axis=0)
    x = state[None, :].copy()
    out = []
    for j in range(mpc.np_):
        tau = taus[min(j, mpc.nc - 1)][None, :]
        x = rk4(mpc.model, mpc.sway, x, tau, mpc.settings.dt_s)
        out.append(x[0, :N_STATE])
    return np.array(out)


def test_relinearising_along_the_plan_predicts_a_long_turn_where_one_model_cannot() -> None:
    # given a robot turning hard while it moves, and a 2.5 s horizon through the turn
    state = np.array([0.0, 0.0, 0.0, 0.3, 0.6])
    ref = np.column_stack(
        [
            0.3 * np.sin(0.6 * 0.05 * np.arange(1, 51)) / 0.6,
            0.3 * (1 - np.cos(0.6 * 0.05 * np.arange(1, 51))) / 0.6,
            0.6 * 0.05 * np.arange(1, 51),
            np.full(50, 0.3),
            np.full(50, 0.6),
        ]
    )
    errors = {}
    for lin in ("state", "plan"):
        s = dataclasses.replace(LONG_PLAN, linearisation=lin)
        mpc = IncrementalMpc(MODEL, s)
        mpc.reset(np.array([2.0, 0.05]))
        x = state
        for _ in range(3):  # the plan linearisation needs a previous plan
            result = mpc.step(x, ref)
            x = rk4_step(MODEL, x, result.tau, s.dt_s)
        result = mpc.step(x, ref)
        truth = _planned_rollout(mpc, x, result)
        errors[lin] = float(np.max(np.hypot(*(result.predicted_states[:, :2] - truth[:, :2]).T)))
    # then the plan's models predict the turn to millimetres, the held one is off by far more
    assert errors["plan"] < 2e-3, errors
    assert errors["state"] > 10 * errors["plan"], errors


def test_the_sway_state_starts_exact_and_zero_sway_changes_nothing() -> None:
    state = np.array([1.0, 2.0, 0.4, 0.3, 0.3])
    tau = np.array([1.0, 0.02])
    sway = SwayModel()
    mpc = IncrementalMpc(MODEL, LONG_PLAN, sway=sway)
    x_free, theta = mpc.prediction(np.append(state, 0.08), tau)
    assert x_free.shape == (50, 6) and theta.shape == (50 * 6, 16)
    # the first predicted step is the nonlinear model's from the operating point
    one = rk4(MODEL, sway, np.append(state, 0.08)[None, :], tau[None, :], 0.05)[0]
    np.testing.assert_allclose(x_free[0], one, atol=1e-14)
    # a sway model with no coupling, from no sway, predicts what the 5-state model does
    still = IncrementalMpc(MODEL, LONG_PLAN, sway=SwayModel(coupling=0.0, surge_coupling=0.0))
    plain = IncrementalMpc(MODEL, LONG_PLAN)
    free6, theta6 = still.prediction(np.append(state, 0.0), tau)
    free5, theta5 = plain.prediction(state, tau)
    np.testing.assert_allclose(free6[:, :5], free5, atol=1e-12)
    np.testing.assert_allclose(theta6.reshape(50, 6, 16)[:, :5], theta5.reshape(50, 5, 16))
    result = mpc.step(state, line_reference(0.0, 50), sway_m_s=0.08)
    assert result.status is SolveStatus.SOLVED
    assert result.predicted_states.shape == (50, 5)


def _track_line_on_a_slipping_robot(sway: SwayModel | None) -> FloatArray:
    """|cross-track| of 40 s from rest at the origin onto east = 1 m, the plant slipping.

    With ``sway`` the MPC predicts the slip as a state; without, it gets the slip now as
    a drift R(psi) [0, v] held over the horizon.
    """
    mpc = IncrementalMpc(MODEL, LONG_PLAN, sway=sway)
    x = np.zeros((1, 6))
    xte = []
    for k in range(800):
        psi, v = float(x[0, 2]), float(x[0, 5])
        ref = line_reference(0.05 * k, 50)
        if sway is None:
            drift = np.array([-v * np.sin(psi), v * np.cos(psi)])
            result = mpc.step(x[0, :5], ref, current_m_s=drift)
        else:
            result = mpc.step(x[0, :5], ref, sway_m_s=v)
        x = rk4(MODEL, SwayModel(), x, result.tau[None, :], 0.05)
        xte.append(abs(float(x[0, 1]) - 1.0))
    return np.array(xte)


def test_with_sway_the_speed_rows_every_nc_steps_keep_every_predicted_step_near_the_limit() -> None:
    # With sway the speeds are coupled, so the rows after the last move sit every Nc
    # steps instead of only at Np: between them the limits may give, by millimetres/s.
    # (The autopilot's weights: with the paper's R = 0.01 a 50-step horizon is so badly
    # conditioned that OSQP often stops at its iteration limit and the plan is reused.)
    rng = np.random.default_rng(12)
    flown = load_autopilot(config_dir() / "autopilot.toml").controller.mpc
    s = dataclasses.replace(flown, surge_max_m_s=0.35, yaw_rate_max_rad_s=0.4)
    assert s.prediction_horizon == 50 and s.control_horizon == 8
    for _ in range(20):
        mpc = IncrementalMpc(MODEL, s, sway=SwayModel())
        x = random_state(rng)
        x[3] = min(x[3], 0.35)
        x[4] = float(np.clip(x[4], -0.4, 0.4))
        ref = line_reference(0.0, 50, east_m=rng.uniform(-3.0, 3.0))
        ref[:, 3] = 0.6
        tau_prev = rng.uniform(-1.0, 1.0, 2) * np.array([1.0, 0.1])
        result = mpc.step(x, ref, tau_prev=tau_prev, sway_m_s=rng.normal(0.0, 0.1))
        assert result.status is SolveStatus.SOLVED
        pred = result.predicted_states
        slack = result.slack + 2e-5
        rows = [*range(s.control_horizon), *range(8, 50, 8), 49]
        assert np.all(pred[rows, 3] <= 0.35 + slack), pred[rows, 3]
        assert np.all(np.abs(pred[rows, 4]) <= 0.4 + slack), pred[rows, 4]
        assert np.all(pred[:, 3] <= 0.35 + slack + 5e-3), pred[:, 3]
        assert np.all(np.abs(pred[:, 4]) <= 0.4 + slack + 5e-3), pred[:, 4]


def test_preparing_the_next_step_ahead_changes_nothing_but_when_the_work_is_done() -> None:
    ahead, inline = (IncrementalMpc(MODEL, LONG_PLAN, sway=SwayModel()) for _ in range(2))
    x = np.array([0.0, 0.0, 0.3, 0.2, 0.1])
    for k in range(30):
        ref = line_reference(0.05 * k, 50, east_m=1.0)
        a = ahead.step(x, ref, sway_m_s=0.02)
        b = inline.step(x, ref, sway_m_s=0.02)
        np.testing.assert_array_equal(a.tau, b.tau)
        np.testing.assert_allclose(a.predicted_states, b.predicted_states, atol=1e-12)
        ahead.prepare()  # what the autopilot does after sending the command
        x = rk4_step(MODEL, x, a.tau, 0.05)
        x[2] += 2.0 * np.pi if k == 10 else 0.0  # a heading a whole turn away
