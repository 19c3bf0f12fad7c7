"""Tests of vehicle.model (paper eqs. 3-9) against closed forms and finite differences."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from asr_autopilot.errors import DimensionError
from asr_autopilot.vehicle.model import (
    JACOBIAN_PATTERN_A,
    JACOBIAN_PATTERN_B,
    N_INPUT,
    N_STATE,
    InputIndex,
    ModelParams,
    StateIndex,
    discretise,
    dynamics,
    jacobians,
    rk4_step,
)

FloatArray = npt.NDArray[np.float64]

# A RuntimeWarning (overflow, NaN arithmetic) is a failure here.
pytestmark = pytest.mark.filterwarnings("error")

P = ModelParams()
T = 0.05  # s, the paper's control period

SIGN = st.sampled_from([-1.0, 1.0])
ANGLE = st.floats(-2.0 * math.pi, 2.0 * math.pi)
POSITION = st.floats(-10.0, 10.0)


def _state(x: float, y: float, theta: float, u: float, r: float) -> FloatArray:
    return np.array([x, y, theta, u, r], dtype=np.float64)


def _fd_state_jacobian(
    f: Callable[[FloatArray], FloatArray], x0: FloatArray, steps: FloatArray
) -> FloatArray:
    """Central differences of the 5-vector function f(x) along each state."""
    J = np.zeros((N_STATE, x0.size))
    for i in range(x0.size):
        e = np.zeros(x0.size)
        e[i] = steps[i]
        J[:, i] = (f(x0 + e) - f(x0 - e)) / (2.0 * steps[i])
    return J


def _kink_safe_steps(state: FloatArray, h: float = 1e-6) -> FloatArray:
    """FD steps that never straddle u = 0 or r = 0, where |u| u has a second-derivative jump."""
    steps = np.full(N_STATE, h)
    for i in (StateIndex.SURGE, StateIndex.YAW_RATE):
        if state[i] != 0.0:
            steps[i] = min(h, abs(state[i]) / 2.0)
    return steps


# ---------------------------------------------------------------- names and ModelParams


def test_state_and_input_indices_follow_eq_8() -> None:
    assert [int(i) for i in StateIndex] == [0, 1, 2, 3, 4]
    assert [i.name for i in StateIndex] == ["NORTH", "EAST", "HEADING", "SURGE", "YAW_RATE"]
    assert [int(i) for i in InputIndex] == [0, 1]
    assert (N_STATE, N_INPUT) == (5, 2)


@settings(derandomize=True, max_examples=200, deadline=None)
@given(force=st.floats(-50.0, 50.0))
def test_terminal_surge_speed_solves_the_steady_state_of_eq_6(force: float) -> None:
    # given a constant surge force F, the terminal speed u solves d11 u + X_u u|u| = F
    u = P.terminal_surge_speed_m_s(force)
    residual = P.damping_surge_lin_n_s_m * u + P.damping_surge_quad_n_s2_m2 * u * abs(u) - force
    assert abs(residual) <= 1e-12 * max(1.0, abs(force)), f"want 0, got {residual}"
    # and it has the sign of the force (no spurious negative root)
    assert u * force >= 0.0


@settings(derandomize=True, max_examples=200, deadline=None)
@given(moment=st.floats(-5.0, 5.0))
def test_terminal_yaw_rate_solves_the_steady_state_of_eq_6(moment: float) -> None:
    r = P.terminal_yaw_rate_rad_s(moment)
    residual = P.damping_yaw_lin_n_m_s * r + P.damping_yaw_quad_n_m_s2 * r * abs(r) - moment
    assert abs(residual) <= 1e-12 * max(1.0, abs(moment)), f"want 0, got {residual}"
    assert r * moment >= 0.0


def test_terminal_speed_closed_forms_for_pure_linear_and_pure_quadratic_damping() -> None:
    # linear damping only: u = F / d11; quadratic only: u = sqrt(F / X_u)
    linear = ModelParams(damping_surge_lin_n_s_m=2.0, damping_surge_quad_n_s2_m2=0.0)
    quadratic = ModelParams(damping_surge_lin_n_s_m=0.0, damping_surge_quad_n_s2_m2=18.0)
    assert linear.terminal_surge_speed_m_s(1.0) == pytest.approx(0.5, rel=1e-15)
    assert linear.terminal_surge_speed_m_s(-1.0) == pytest.approx(-0.5, rel=1e-15)
    assert quadratic.terminal_surge_speed_m_s(2.0) == pytest.approx(1.0 / 3.0, rel=1e-15)
    assert quadratic.terminal_surge_speed_m_s(-2.0) == pytest.approx(-1.0 / 3.0, rel=1e-15)
    undamped = ModelParams(damping_yaw_lin_n_m_s=0.0, damping_yaw_quad_n_m_s2=0.0)
    assert undamped.terminal_yaw_rate_rad_s(0.1) == math.inf
    assert P.terminal_surge_speed_m_s(0.0) == 0.0


# ---------------------------------------------------------------- dynamics (eq. 8)


def test_dynamics_matches_eq_8_term_by_term() -> None:
    # given a state heading 30 deg at 0.4 m/s turning at -0.5 rad/s, and a wrench
    theta, u, r = math.radians(30.0), 0.4, -0.5
    tau = np.array([1.5, -0.2])
    f = dynamics(P, _state(3.0, -2.0, theta, u, r), tau)
    # then x' = u cos(theta), y' = u sin(theta), theta' = r (eqs. 3-4) and the damped
    # dynamics M v' = tau - D(v) v of eqs. 6-7
    want = [
        u * math.cos(theta),
        u * math.sin(theta),
        r,
        (1.5 - (2.0 + 18.0 * 0.4) * 0.4) / 10.0,
        (-0.2 - (0.08 + 0.02 * 0.5) * -0.5) / 0.08,
    ]
    np.testing.assert_allclose(f, want, rtol=1e-14, atol=1e-15)


def test_dynamics_does_not_depend_on_position() -> None:
    tau = np.array([0.3, 0.05])
    a = dynamics(P, _state(0.0, 0.0, 1.0, 0.2, 0.1), tau)
    b = dynamics(P, _state(-40.0, 77.0, 1.0, 0.2, 0.1), tau)
    np.testing.assert_array_equal(a, b)


# ---------------------------------------------------------------- jacobians


@settings(derandomize=True, max_examples=300, deadline=None)
@given(
    x=POSITION,
    y=POSITION,
    theta=ANGLE,
    u_mag=st.floats(1e-6, 1.5),
    u_sign=SIGN,
    r_mag=st.floats(1e-6, 3.0),
    r_sign=SIGN,
    f_u=st.floats(-4.0, 4.0),
    f_r=st.floats(-4.0, 4.0),
)
def test_jacobians_match_central_differences_of_dynamics(
    x: float,
    y: float,
    theta: float,
    u_mag: float,
    u_sign: float,
    r_mag: float,
    r_sign: float,
    f_u: float,
    f_r: float,
) -> None:
    # given a state with u and r of either sign, possibly within 1e-6 of zero
    state = _state(x, y, theta, u_sign * u_mag, r_sign * r_mag)
    tau = np.array([f_u, f_r])
    A, B = jacobians(P, state)
    # when df/dx is differenced without straddling the |u| and |r| kinks (on each side of
    # zero |u| u is a quadratic, so central differences are exact up to round-off)
    A_fd = _fd_state_jacobian(lambda s: dynamics(P, s, tau), state, _kink_safe_steps(state))
    B_fd = np.zeros((N_STATE, N_INPUT))
    for j in range(N_INPUT):
        e = np.zeros(N_INPUT)
        e[j] = 1e-3  # f is affine in tau: any step is exact
        B_fd[:, j] = (dynamics(P, state, tau + e) - dynamics(P, state, tau - e)) / 2e-3
    # then the analytic Jacobians agree (round-off of |f| ~ 50 over h >= 5e-7: < 1e-7)
    np.testing.assert_allclose(A, A_fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(B, B_fd, rtol=1e-9, atol=1e-9)
    # and nothing outside the declared sparsity pattern is ever non-zero
    assert not np.any(A[~JACOBIAN_PATTERN_A]), f"want zeros off the pattern, got\n{A}"
    assert not np.any(B[~JACOBIAN_PATTERN_B]), f"want zeros off the pattern, got\n{B}"


@pytest.mark.parametrize("magnitude", [1e-9, 1e-6, 1e-3, 0.1, 0.7])
@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_surge_and_yaw_damping_slopes_are_2_abs_v_on_each_side_of_zero(
    magnitude: float, side: float
) -> None:
    # given u and r just on one side of zero (never exactly at the kink)
    u = r = side * magnitude
    state = _state(0.0, 0.0, 0.3, u, r)
    zero = np.zeros(2)
    A, _ = jacobians(P, state)
    # when the slope is differenced inside that side only (h = |v| / 2)
    h = magnitude / 2.0
    e_u = np.array([0.0, 0.0, 0.0, h, 0.0])
    e_r = np.array([0.0, 0.0, 0.0, 0.0, h])
    du = (dynamics(P, state + e_u, zero)[3] - dynamics(P, state - e_u, zero)[3]) / (2 * h)
    dr = (dynamics(P, state + e_r, zero)[4] - dynamics(P, state - e_r, zero)[4]) / (2 * h)
    # then the quadratic part of the slope is -2 X_u |u| / M_u (not -X_u |u| / M_u),
    # compared after removing the linear part so the tiny |u| term is actually seen
    lin_u = -P.damping_surge_lin_n_s_m / P.mass_surge_kg
    lin_r = -P.damping_yaw_lin_n_m_s / P.inertia_yaw_kg_m2
    want_u = -2.0 * P.damping_surge_quad_n_s2_m2 * magnitude / P.mass_surge_kg
    want_r = -2.0 * P.damping_yaw_quad_n_m_s2 * magnitude / P.inertia_yaw_kg_m2
    assert A[3, 3] - lin_u == pytest.approx(want_u, rel=1e-9, abs=1e-15)
    assert A[4, 4] - lin_r == pytest.approx(want_r, rel=1e-9, abs=1e-15)
    assert du - lin_u == pytest.approx(want_u, rel=1e-5)
    assert dr - lin_r == pytest.approx(want_r, rel=1e-5)


def test_jacobian_is_continuous_through_zero_speed() -> None:
    # d(|u| u)/du = 2|u| -> 0 from both sides: the slope at u = 0 is the linear damping
    A0, _ = jacobians(P, np.zeros(5))
    assert A0[3, 3] == -P.damping_surge_lin_n_s_m / P.mass_surge_kg
    assert A0[4, 4] == -P.damping_yaw_lin_n_m_s / P.inertia_yaw_kg_m2
    A_minus, _ = jacobians(P, _state(0.0, 0.0, 0.0, -1e-12, -1e-12))
    A_plus, _ = jacobians(P, _state(0.0, 0.0, 0.0, 1e-12, 1e-12))
    np.testing.assert_allclose(A_minus, A_plus, atol=1e-10)
    np.testing.assert_allclose(A_minus, A0, atol=1e-10)


# ---------------------------------------------------------------- rk4_step


def _rk4_jacobians(
    state: FloatArray, tau: FloatArray, dt_s: float
) -> tuple[FloatArray, FloatArray]:
    """Central differences of the one-step RK4 map x -> rk4_step(x, tau, T)."""
    J = _fd_state_jacobian(lambda s: rk4_step(P, s, tau, dt_s), state, _kink_safe_steps(state))
    JB = np.zeros((N_STATE, N_INPUT))
    for j in range(N_INPUT):
        e = np.zeros(N_INPUT)
        e[j] = 1e-6
        JB[:, j] = (rk4_step(P, state, tau + e, dt_s) - rk4_step(P, state, tau - e, dt_s)) / 2e-6
    return J, JB


def test_rk4_converges_at_fourth_order() -> None:
    # given a 2 s run in which u and r stay positive (no |u| kink crossed, so the solution
    # is smooth) and the heading turns by a few radians
    x0 = _state(0.0, 0.0, 0.3, 0.2, 0.5)
    tau = np.array([2.0, 0.3])
    reference = rk4_step(P, x0, tau, 2.0, substeps=4000)
    errors = [
        float(np.max(np.abs(rk4_step(P, x0, tau, 2.0, substeps=n) - reference)))
        for n in (10, 20, 40, 80)
    ]
    # when h halves, then the global error shrinks by about 2^4 = 16
    ratios = [a / b for a, b in itertools.pairwise(errors)]
    for ratio in ratios:
        assert 13.0 < ratio < 19.0, f"want error ratios near 16, got {ratios} ({errors})"
    assert errors[-1] < 1e-8


def test_rk4_reaches_the_terminal_surge_speed_and_yaw_rate() -> None:
    # given the robot at rest under a constant surge force and yaw moment
    for f_u, f_r in [(1.0, 0.2), (-0.6, -0.05), (4.0, 0.36)]:
        tau = np.array([f_u, f_r])
        state = np.zeros(5)
        # when integrated for 60 s (the slowest time constant, M_u / d11, is 5 s)
        for _ in range(60):
            state = rk4_step(P, state, tau, 1.0, substeps=20)
        # then u and r settle at the closed-form roots of d u + X |u| u = F
        want_u = P.terminal_surge_speed_m_s(f_u)
        want_r = P.terminal_yaw_rate_rad_s(f_r)
        assert state[3] == pytest.approx(want_u, rel=1e-9), f"want u {want_u}, got {state[3]}"
        assert state[4] == pytest.approx(want_r, rel=1e-9), f"want r {want_r}, got {state[4]}"


def test_constant_speed_straight_run_at_45_degrees_ends_on_the_diagonal() -> None:
    # given the robot at its terminal speed heading 45 deg (north-east), no yaw moment
    force = 1.0
    speed = P.terminal_surge_speed_m_s(force)
    state = _state(2.0, -1.0, math.pi / 4.0, speed, 0.0)
    tau = np.array([force, 0.0])
    # when it runs for 200 control periods of T = 0.05 s
    for _ in range(200):
        state = rk4_step(P, state, tau, T)
    # then x' = u cos(theta), y' = u sin(theta): it moved speed * 10 s along the diagonal
    leg = speed * 10.0 / math.sqrt(2.0)
    np.testing.assert_allclose(
        state, [2.0 + leg, -1.0 + leg, math.pi / 4.0, speed, 0.0], atol=1e-12
    )


def test_rk4_substeps_split_the_interval() -> None:
    # n substeps of dt/n equal n chained single steps of dt/n
    x0 = _state(0.0, 0.0, 0.1, 0.3, -0.4)
    tau = np.array([0.5, 0.1])
    chained = x0
    for _ in range(5):
        chained = rk4_step(P, chained, tau, T / 5.0)
    np.testing.assert_allclose(rk4_step(P, x0, tau, T, substeps=5), chained, rtol=0, atol=1e-15)


# ---------------------------------------------------------------- discretise (eq. 9)


@settings(derandomize=True, max_examples=200, deadline=None)
@given(
    theta=ANGLE,
    u=st.floats(-1.0, 1.0),
    r=st.floats(-3.0, 3.0),
)
def test_discretise_is_the_exact_zero_order_hold_of_the_linearisation(
    theta: float, u: float, r: float
) -> None:
    # given the linearisation (A, B) at a state, including u and r at or near zero where
    # the closed forms switch to their Taylor series
    state = _state(0.5, -1.0, theta, u, r)
    A, B = jacobians(P, state)
    # when discretised at T
    model = discretise(P, state, np.array([1.0, 0.1]), T)
    # then A_d = exp(A T) and B_d = int_0^T exp(A s) ds B, from scipy's matrix
    # exponential of the block matrix [[A, B], [0, 0]] T (Van Loan)
    block = np.zeros((N_STATE + 2, N_STATE + 2))
    block[:N_STATE, :N_STATE] = A
    block[:N_STATE, N_STATE:] = B
    E = scipy.linalg.expm(block * T)
    np.testing.assert_allclose(model.A_d, E[:N_STATE, :N_STATE], rtol=0, atol=1e-13)
    np.testing.assert_allclose(model.B_d, E[:N_STATE, N_STATE:], rtol=0, atol=1e-13)


@pytest.mark.parametrize("scale", [0.0, 1e-9, 1e-5, 1e-3])
def test_discretise_is_exact_for_vanishing_damping(scale: float) -> None:
    # The Taylor branch of the hold integrals (|a T| < 1e-4) against the matrix exponential.
    params = ModelParams(
        damping_surge_lin_n_s_m=scale,
        damping_surge_quad_n_s2_m2=0.0,
        damping_yaw_lin_n_m_s=scale / 100.0,
        damping_yaw_quad_n_m_s2=0.0,
    )
    state = _state(0.0, 0.0, 0.7, 0.3, 0.4)
    A, B = jacobians(params, state)
    block = np.zeros((N_STATE + 2, N_STATE + 2))
    block[:N_STATE, :N_STATE] = A
    block[:N_STATE, N_STATE:] = B
    E = scipy.linalg.expm(block * T)
    model = discretise(params, state, np.zeros(2), T)
    np.testing.assert_allclose(model.A_d, E[:N_STATE, :N_STATE], rtol=0, atol=1e-13)
    np.testing.assert_allclose(model.B_d, E[:N_STATE, N_STATE:], rtol=0, atol=1e-13)


@settings(derandomize=True, max_examples=150, deadline=None)
@given(x=POSITION, y=POSITION, theta=ANGLE, u_mag=st.floats(1e-3, 0.8), u_sign=SIGN)
def test_discretise_at_steady_motion_agrees_with_the_rk4_map(
    x: float, y: float, theta: float, u_mag: float, u_sign: float
) -> None:
    # given steady straight motion (r = 0, tau = D(u) u so u' = 0): theta, u and r, the
    # only states A depends on, stay constant over the step, so A is constant along it and
    # the Jacobian of the RK4 map is exactly RK4's polynomial sum_{k<=4} (A T)^k / k!
    u = u_sign * u_mag
    state = _state(x, y, theta, u, 0.0)
    tau = np.array([(P.damping_surge_lin_n_s_m + P.damping_surge_quad_n_s2_m2 * abs(u)) * u, 0.0])
    model = discretise(P, state, tau, T)
    J, JB = _rk4_jacobians(state, tau, T)
    # then exp(A T) differs from that polynomial by its fifth-order term and beyond:
    # |A T| <= 0.2 here, so (0.2)^5 / 120 * e^0.2 = 3.3e-6 bounds it, and the finite
    # differences add 5e-8.
    np.testing.assert_allclose(model.A_d, J, rtol=0, atol=3.3e-6 + 5e-8)
    np.testing.assert_allclose(model.B_d, JB, rtol=0, atol=3.3e-6 * T + 5e-8)


def _along_trajectory_derivative_of_a(state: FloatArray, tau: FloatArray) -> FloatArray:
    """dA/dt = (dA/dx) f(x, tau): how fast the linearisation changes along the motion."""
    theta, u, r = state[2], state[3], state[4]
    du, dr = dynamics(P, state, tau)[3:]
    c, s = math.cos(theta), math.sin(theta)
    Ad = np.zeros((N_STATE, N_STATE))
    Ad[0, 2] = -(du * s + u * r * c)
    Ad[0, 3] = -r * s
    Ad[1, 2] = du * c - u * r * s
    Ad[1, 3] = r * c
    Ad[3, 3] = -2.0 * P.damping_surge_quad_n_s2_m2 * math.copysign(1.0, u) * du / P.mass_surge_kg
    Ad[4, 4] = -2.0 * P.damping_yaw_quad_n_m_s2 * math.copysign(1.0, r) * dr / P.inertia_yaw_kg_m2
    return Ad


@settings(derandomize=True, max_examples=150, deadline=None)
@given(
    theta=ANGLE,
    u_mag=st.floats(0.05, 0.8),
    u_sign=SIGN,
    r_mag=st.floats(0.05, 2.0),
    r_sign=SIGN,
    accel_frac_u=st.floats(-1.0, 1.0),
    accel_frac_r=st.floats(-1.0, 1.0),
)
def test_discretise_matches_the_rk4_map_up_to_the_motion_of_the_linearisation(
    theta: float,
    u_mag: float,
    u_sign: float,
    r_mag: float,
    r_sign: float,
    accel_frac_u: float,
    accel_frac_r: float,
) -> None:
    # given an accelerating, turning state (|u'| <= 2 m/s^2, |r'| <= 20 rad/s^2) whose
    # u and r keep their sign over the step (|v'| T <= |v| / 2), so A(x(t)) is smooth
    u, r = u_sign * u_mag, r_sign * r_mag
    du = accel_frac_u * min(2.0, u_mag / (2.0 * T))
    dr = accel_frac_r * min(20.0, r_mag / (2.0 * T))
    tau = np.array(
        [
            P.mass_surge_kg * du
            + (P.damping_surge_lin_n_s_m + P.damping_surge_quad_n_s2_m2 * abs(u)) * u,
            P.inertia_yaw_kg_m2 * dr
            + (P.damping_yaw_lin_n_m_s + P.damping_yaw_quad_n_m_s2 * abs(r)) * r,
        ]
    )
    state = _state(1.0, -2.0, theta, u, r)
    _, B = jacobians(P, state)
    model = discretise(P, state, tau, T)
    J, JB = _rk4_jacobians(state, tau, T)
    # then the RK4 map's Jacobian Phi solves Phi' = A(x(t)) Phi, whose Taylor series is
    # exp(A T) + A' T^2/2 + O(T^3) with A' = dA/dt; A_d is exp(A T) to third order. The
    # T^3 coefficient (A'' + 2 A'A + A A') is below 150 in this envelope (|A| <= 3.1,
    # |A'| <= 10, |A''| <= 22), so after removing A' T^2/2 what is left is below
    # 150 T^3 / 6 = 3.1e-3. For tau, Psi' = A Psi + B gives the series of B_d plus
    # A'B T^3/3 and a T^4 remainder whose coefficient (3A'' + 5A'A + A^3) B is below 2100
    # (5.5e-4; the worst seen is 4.9e-4), doubled for the T^5 and later terms.
    Ad = _along_trajectory_derivative_of_a(state, tau)
    np.testing.assert_allclose(J - model.A_d, Ad * T**2 / 2.0, rtol=0, atol=150 * T**3 / 6)
    np.testing.assert_allclose(
        JB - model.B_d, Ad @ B * T**3 / 3.0, rtol=0, atol=2 * 2100 * T**4 / 24
    )


@settings(derandomize=True, max_examples=200, deadline=None)
@given(
    x=st.floats(-100.0, 100.0),
    y=st.floats(-100.0, 100.0),
    theta=ANGLE,
    u=st.floats(-1.0, 1.0),
    r=st.floats(-3.0, 3.0),
    f_u=st.floats(-4.0, 4.0),
    f_r=st.floats(-4.0, 4.0),
)
def test_affine_term_makes_the_prediction_from_the_operating_point_exact(
    x: float, y: float, theta: float, u: float, r: float, f_u: float, f_r: float
) -> None:
    # given any operating point (x0, tau0)
    x0 = _state(x, y, theta, u, r)
    tau0 = np.array([f_u, f_r])
    model = discretise(P, x0, tau0, T)
    # when the affine discrete model predicts one step from it
    predicted = model.A_d @ x0 + model.B_d @ tau0 + model.c_d
    # then it lands exactly where RK4 integration of eq. 8 does
    np.testing.assert_allclose(predicted, rk4_step(P, x0, tau0, T), rtol=0, atol=1e-12)
    assert model.A_d.shape == (5, 5)
    assert model.B_d.shape == (5, 2)
    assert model.c_d.shape == (5,)


def test_discretise_uses_rk4_over_the_given_period() -> None:
    # c_d must come from the same dt_s as A_d and B_d: check at a period other than T
    x0 = _state(0.0, 0.0, 0.5, 0.3, 0.2)
    tau0 = np.array([1.0, -0.1])
    model = discretise(P, x0, tau0, 0.2)
    predicted = model.A_d @ x0 + model.B_d @ tau0 + model.c_d
    np.testing.assert_allclose(predicted, rk4_step(P, x0, tau0, 0.2), atol=1e-12)
    assert not np.allclose(predicted, rk4_step(P, x0, tau0, T), atol=1e-6)


# ---------------------------------------------------------------- shapes


@pytest.mark.parametrize("shape", [(4,), (6,), (5, 1), (1, 5), ()])
def test_wrong_state_shape_raises_dimension_error(shape: tuple[int, ...]) -> None:
    bad = np.zeros(shape)
    tau = np.zeros(2)
    with pytest.raises(DimensionError, match=r"state must have shape \(5,\)"):
        dynamics(P, bad, tau)
    with pytest.raises(DimensionError, match=r"state must have shape \(5,\)"):
        jacobians(P, bad)
    with pytest.raises(DimensionError, match=r"state must have shape \(5,\)"):
        rk4_step(P, bad, tau, T)
    with pytest.raises(DimensionError, match=r"state must have shape \(5,\)"):
        discretise(P, bad, tau, T)


@pytest.mark.parametrize("shape", [(1,), (3,), (2, 1), ()])
def test_wrong_tau_shape_raises_dimension_error(shape: tuple[int, ...]) -> None:
    state = np.zeros(5)
    bad = np.zeros(shape)
    with pytest.raises(DimensionError, match=r"tau must have shape \(2,\)"):
        dynamics(P, state, bad)
    with pytest.raises(DimensionError, match=r"tau must have shape \(2,\)"):
        rk4_step(P, state, bad, T)
    with pytest.raises(DimensionError, match=r"tau must have shape \(2,\)"):
        discretise(P, state, bad, T)


def test_dimension_error_is_a_value_error() -> None:
    # callers that only know ValueError still catch it (python-control's convention)
    with pytest.raises(ValueError, match="got"):
        dynamics(P, np.zeros(3), np.zeros(2))
