"""Eq. 9 along a trajectory (asr_autopilot.control.linearise): against the closed-form
discretisation, finite differences, scipy's expm and RK4."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from asr_autopilot.control.linearise import (
    derivatives,
    expm_batch,
    jacobian_pattern,
    jacobians,
    linearise_along,
    rk4,
)
from asr_autopilot.vehicle.model import ModelParams, SwayModel, discretise

MODEL = ModelParams()
SWAY = SwayModel(coupling=1.1, surge_coupling=0.9, damping_per_s=0.36, quad_damping_per_m=1.6)


def _points(rng: np.random.Generator, n: int, sway: bool) -> tuple[np.ndarray, np.ndarray]:
    x = np.column_stack(
        [
            rng.normal(0.0, 2.0, n),
            rng.normal(0.0, 2.0, n),
            rng.uniform(-4.0, 4.0, n),
            rng.uniform(-0.3, 0.6, n),
            rng.normal(0.0, 0.5, n),
            *([rng.normal(0.0, 0.15, n)] if sway else []),
        ]
    )
    return x, rng.uniform(-3.0, 3.0, (n, 2))


def test_without_sway_it_is_the_closed_form_discretisation() -> None:
    rng = np.random.default_rng(1)
    x, tau = _points(rng, 12, sway=False)
    for dt_s in (0.05, 1.0):  # 1 s needs the scaling and squaring
        A, B, c = linearise_along(MODEL, None, x, tau, dt_s)
        for j in range(len(x)):
            want = discretise(MODEL, x[j], tau[j], dt_s)
            np.testing.assert_allclose(A[j], want.A_d, atol=1e-12)
            np.testing.assert_allclose(B[j], want.B_d, atol=1e-12)
            np.testing.assert_allclose(c[j], want.c_d, atol=1e-10)


@pytest.mark.parametrize("sway", [None, SWAY])
def test_jacobians_are_the_derivatives_of_the_model(sway: SwayModel | None) -> None:
    rng = np.random.default_rng(2)
    x, tau = _points(rng, 6, sway=sway is not None)
    A, B = jacobians(MODEL, sway, x)
    n = x.shape[1]
    step = 1e-6
    for i in range(n):
        d = np.zeros(n)
        d[i] = step
        fd = (derivatives(MODEL, sway, x + d, tau) - derivatives(MODEL, sway, x - d, tau)) / (
            2 * step
        )
        np.testing.assert_allclose(A[:, :, i], fd, atol=1e-7)
    for i in range(2):
        d = np.zeros(2)
        d[i] = step
        fd = (derivatives(MODEL, sway, x, tau + d) - derivatives(MODEL, sway, x, tau - d)) / (
            2 * step
        )
        np.testing.assert_allclose(np.broadcast_to(B[:, i], fd.shape), fd, atol=1e-7)
    # and the structural pattern covers every entry that is non-zero here
    pattern_a, pattern_b = jacobian_pattern(sway)
    assert not np.any((np.abs(A) > 0) & ~pattern_a)
    assert not np.any((np.abs(B) > 0) & ~pattern_b)


def test_sway_is_the_coriolis_slip_of_a_turning_robot() -> None:
    # Moving ahead and turning to starboard, the robot slips to port (v' < 0) and its
    # ground track is not along its heading.
    x = np.array([[0.0, 0.0, 0.0, 0.3, 0.5, 0.1]])
    f = derivatives(MODEL, SWAY, x, np.zeros((1, 2)))[0]
    assert f[5] == pytest.approx(-1.1 * 0.3 * 0.5 - (0.36 + 1.6 * 0.1) * 0.1)
    assert f[1] == pytest.approx(0.1)  # east' = v cos(0)
    assert f[3] == pytest.approx(
        -(MODEL.damping_surge_lin_n_s_m + MODEL.damping_surge_quad_n_s2_m2 * 0.3)
        * 0.3
        / MODEL.mass_surge_kg
        + 0.9 * 0.1 * 0.5
    )


def test_expm_batch_agrees_with_scipy_for_small_and_large_norms() -> None:
    rng = np.random.default_rng(3)
    m = rng.normal(0.0, 1.0, (5, 8, 8)) * np.array([0.01, 0.3, 1.0, 5.0, 20.0])[:, None, None]
    got = expm_batch(m)
    for j in range(len(m)):
        want = scipy.linalg.expm(m[j])
        np.testing.assert_allclose(got[j], want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_each_model_is_exact_at_its_operating_point() -> None:
    rng = np.random.default_rng(4)
    x, tau = _points(rng, 10, sway=True)
    A, B, c = linearise_along(MODEL, SWAY, x, tau, 0.05)
    one_step = np.einsum("nij,nj->ni", A, x) + np.einsum("nij,nj->ni", B, tau) + c
    np.testing.assert_allclose(one_step, rk4(MODEL, SWAY, x, tau, 0.05), atol=1e-14)


@pytest.mark.parametrize("sway", [None, SWAY])
def test_rk4_is_the_classic_scheme_on_the_derivatives(sway: SwayModel | None) -> None:
    # rk4 carries only theta, u, r (and v) through its stages: the same step as the
    # textbook scheme written on derivatives()
    rng = np.random.default_rng(6)
    x, tau = _points(rng, 9, sway=sway is not None)
    h = 0.05
    k1 = derivatives(MODEL, sway, x, tau)
    k2 = derivatives(MODEL, sway, x + 0.5 * h * k1, tau)
    k3 = derivatives(MODEL, sway, x + 0.5 * h * k2, tau)
    k4 = derivatives(MODEL, sway, x + h * k3, tau)
    want = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    np.testing.assert_allclose(rk4(MODEL, sway, x, tau, h), want, rtol=0.0, atol=1e-14)
