"""The long runs of test_ekf: moved out of the unit layer to keep it fast."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.stats

from asr_autopilot.estimation import N_EKF_STATE, Ekf, MeasurementKind
from tests.unit.test_ekf import (
    DT_S,
    GYRO_BIAS,
    IX,
    MODEL,
    N_RUNS,
    NEES_TIMES_S,
    P0_SIGMAS,
    SETTINGS,
    Sim,
    error,
    fly,
    tick,
)


def test_nees_is_consistent_over_monte_carlo_runs() -> None:
    # given N seeded runs whose initial truth is drawn from the filter's own N(x0, P0)
    # and whose model error, bias and current follow the filter's noise model,
    # when flying 60 s with all sensors, then the run-averaged NEES at each check time
    # lies within the two-sided 99 % chi-square bounds of N runs x 8 dof
    P0 = np.diag(P0_SIGMAS**2)
    checks = {round(t / DT_S): t for t in NEES_TIMES_S}
    nees = np.zeros((N_RUNS, len(NEES_TIMES_S)))
    for run in range(N_RUNS):
        rng = np.random.Generator(np.random.PCG64(1000 + run))
        truth0 = P0_SIGMAS * rng.standard_normal(N_EKF_STATE)
        sim = Sim(seed=run, truth0=truth0, random_walks=True)
        ekf = Ekf(MODEL, SETTINGS)
        ekf.reset(np.zeros(N_EKF_STATE), P0)
        col = 0
        for k in range(1, max(checks) + 1):
            tick(ekf, sim)
            if k in checks:
                e = error(ekf, sim)
                nees[run, col] = e @ np.linalg.solve(ekf.covariance, e)
                col += 1
    mean = nees.mean(axis=0)
    lo, hi = scipy.stats.chi2.ppf([0.005, 0.995], N_RUNS * N_EKF_STATE) / N_RUNS
    for t, m in zip(NEES_TIMES_S, mean, strict=True):
        assert lo <= m <= hi, f"at t = {t} s want mean NEES in [{lo:.2f}, {hi:.2f}], got {m:.2f}"


def test_dead_reckoning_through_a_30_s_fix_outage_stays_inside_its_covariance() -> None:
    # given a converged filter in a 0.05 m/s current
    ekf = Ekf(MODEL, SETTINGS)
    sim = Sim(seed=3, current_m_s=(0.04, -0.03))
    fly(ekf, sim, 30.0)
    sigma_at_loss = ekf.position_sigma_m
    gate_2dof = scipy.stats.chi2.ppf(0.9973, 2)
    sigmas = []
    # when the fix is lost for 30 s (model + gyro + heading only)
    for k in range(round(30.0 / DT_S)):
        tick(ekf, sim, fix=False)
        e = error(ekf, sim)[[IX.NORTH, IX.EAST]]
        P = ekf.covariance[:2, :2]
        # then at every tick the true error is inside 3 sigma of the reported covariance
        d2 = float(e @ np.linalg.solve(P, e))
        assert d2 < gate_2dof, f"at {sim.t_s:.2f} s want d^2 < {gate_2dof:.1f}, got {d2:.1f}"
        assert abs(e[0]) < 3.0 * math.sqrt(P[0, 0])
        assert abs(e[1]) < 3.0 * math.sqrt(P[1, 1])
        if k % 50 == 49:
            sigmas.append(ekf.position_sigma_m)
    # and the sigma grows, second by second
    assert all(b > a for a, b in itertools.pairwise(sigmas)), sigmas
    assert sigmas[-1] > 3.0 * sigma_at_loss
    error_at_end = float(np.hypot(*error(ekf, sim)[[IX.NORTH, IX.EAST]]))
    # when the fix returns, then it is accepted and the error collapses within 2 s
    before = ekf.stats[MeasurementKind.POSITION]
    fly(ekf, sim, 2.0)
    after = ekf.stats[MeasurementKind.POSITION]
    assert after.accepted - before.accepted >= 19  # the gate may drop one good fix in 370
    error_after = float(np.hypot(*error(ekf, sim)[[IX.NORTH, IX.EAST]]))
    assert error_after < 0.03, f"want < 0.03 m, got {error_after:.3f} (was {error_at_end:.3f})"
    assert ekf.position_sigma_m < 0.03


def test_the_current_estimate_converges_to_within_1_cm_s() -> None:
    # given a 0.05 m/s current from the south-west, when flying 120 s with fixes
    current = (0.05 * math.cos(0.6), 0.05 * math.sin(0.6))
    ekf = Ekf(MODEL, SETTINGS)
    sim = Sim(seed=5, current_m_s=current)
    fly(ekf, sim, 90.0)
    # then over the last 30 s the estimated current stays within 0.01 m/s
    worst = 0.0
    for _ in range(round(30.0 / DT_S)):
        tick(ekf, sim)
        nav = ekf.nav_state()
        worst = max(worst, float(np.hypot(*(nav.current_m_s() - np.array(current)))))
    assert worst < 0.01, f"want current error < 0.01 m/s, got {worst:.4f}"


def test_the_gyro_bias_estimate_converges_to_the_true_bias() -> None:
    ekf = Ekf(MODEL, SETTINGS)
    sim = Sim(seed=6, bias_rad_s=GYRO_BIAS)
    fly(ekf, sim, 30.0)
    bias = ekf.nav_state().gyro_bias_rad_s
    assert bias == pytest.approx(GYRO_BIAS, abs=0.001), f"want 0.003 +- 0.001, got {bias:.5f}"
    assert ekf.nav_state().gyro_bias_sigma_rad_s < 0.001
