"""Tests of asr_autopilot.control.adaptive (paper eqs. 15-17) against the closed form.

Q_normal(i) = S_i / (1 + exp(-K_i V(i) + 2.5)), V(i) the mean (absolute) output error
over the prediction horizon.
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asr_autopilot.control.adaptive import AdaptiveSettings, adaptive_weights

FloatArray = npt.NDArray[np.float64]

# A RuntimeWarning (overflow in exp or in the horizon mean) is a failure here.
pytestmark = pytest.mark.filterwarnings("error")

NP = 15  # the paper's prediction horizon
FULL = (0, 1, 2, 3, 4)
POSE = (0, 1, 2)
DEFAULT = AdaptiveSettings()
SIGNED = replace(DEFAULT, signed=True)
S = np.array(DEFAULT.amplification)
K = np.array(DEFAULT.gain)
FLOOR = 1.0 / (1.0 + math.exp(2.5))  # the weight of a zero error, as a fraction of S


def _logistic(q: FloatArray) -> FloatArray:
    out: FloatArray = 1.0 / (1.0 + np.exp(-q + 2.5))
    return out


def test_defaults_are_the_paper_settings() -> None:
    # S_2 = 10 (section IV.C), the 2.5 of eq. 17, absolute errors by default
    assert DEFAULT.amplification == (1.0, 10.0, 1.0, 1.0, 1.0)
    assert DEFAULT.offset == 2.5
    assert DEFAULT.signed is False
    assert DEFAULT.enabled is False


def test_zero_error_gives_the_floor_weight() -> None:
    # V = 0 -> Q = 0 -> S / (1 + e^2.5) = 0.0759 S
    w = adaptive_weights(np.zeros((NP, 5)), DEFAULT, FULL)
    np.testing.assert_allclose(w, S * FLOOR, rtol=1e-15)
    np.testing.assert_allclose(w, 0.0759 * S, rtol=1e-3)
    np.testing.assert_allclose(adaptive_weights(np.zeros((NP, 5)), SIGNED, FULL), S * FLOOR)


def test_error_with_k_v_equal_to_the_offset_gives_half_the_amplification() -> None:
    # K V = 2.5 -> exp(0) = 1 -> S / 2
    err = np.tile(2.5 / K, (NP, 1))
    for s in (DEFAULT, SIGNED):
        np.testing.assert_allclose(adaptive_weights(err, s, FULL), S / 2.0, rtol=1e-15)


@pytest.mark.parametrize("magnitude", [1e3, 1e6, 1e300, sys.float_info.max, math.inf])
def test_huge_error_saturates_at_the_amplification_without_warnings(magnitude: float) -> None:
    err = np.full((NP, 5), magnitude)
    for s in (DEFAULT, SIGNED):
        w = adaptive_weights(err, s, FULL)
        np.testing.assert_allclose(w, S, rtol=1e-15)
        # and a huge error of the other sign: S with absolute errors, ~0 with signed ones
        np.testing.assert_allclose(adaptive_weights(-err, DEFAULT, FULL), S, rtol=1e-15)
        below = adaptive_weights(-err, SIGNED, FULL)
        assert np.all(np.isfinite(below))
        assert np.all((below >= 0.0) & (below < 1e-3 * S)), f"want ~0, got {below}"


def test_signed_option_reproduces_the_printed_eq_15() -> None:
    # given an overshoot: every predicted output 0.2 below its reference
    err = np.full((NP, 5), -0.2)
    # then the printed eq. 15 (signed mean) gives V = -0.2 and a weight below the floor ...
    signed = adaptive_weights(err, SIGNED, FULL)
    np.testing.assert_allclose(signed, S * _logistic(-0.2 * K), rtol=1e-14)
    assert np.all(signed < S * FLOOR), f"want below {S * FLOOR}, got {signed}"
    # ... while the default (absolute errors) treats it like an undershoot of 0.2
    absolute = adaptive_weights(err, DEFAULT, FULL)
    np.testing.assert_allclose(absolute, S * _logistic(0.2 * K), rtol=1e-14)
    np.testing.assert_allclose(absolute, adaptive_weights(-err, SIGNED, FULL), rtol=1e-15)


def test_an_error_that_changes_sign_inside_the_horizon_counts_fully() -> None:
    # given a corner: the error runs from -0.3 to +0.3 across the horizon (mean 0,
    # mean of |e| = 0.3 * 8 / 15 for the evenly spaced values -0.3, ..., 0.3)
    ramp = np.linspace(-0.3, 0.3, NP)
    err = np.tile(ramp[:, None], (1, 5))
    mean_abs = float(np.mean(np.abs(ramp)))
    assert mean_abs == pytest.approx(0.3 * 8.0 / 15.0)
    # then absolute errors see it, signed errors average it away to the floor
    np.testing.assert_allclose(
        adaptive_weights(err, DEFAULT, FULL), S * _logistic(K * mean_abs), rtol=1e-14
    )
    np.testing.assert_allclose(adaptive_weights(err, SIGNED, FULL), S * FLOOR, atol=1e-15)
    # and an error alternating +-0.5 step by step counts as 0.5
    alternating = np.tile(np.where(np.arange(NP) % 2 == 0, 0.5, -0.5)[:, None], (1, 5))
    np.testing.assert_allclose(
        adaptive_weights(alternating, DEFAULT, FULL), S * _logistic(0.5 * K), rtol=1e-14
    )


def test_pose_output_uses_the_first_three_settings() -> None:
    # given the pose output eta = [x, y, theta] (errors of shape (Np, 3))
    err = np.tile([0.1, 0.2, 0.4], (NP, 1))
    w = adaptive_weights(err, DEFAULT, POSE)
    # then K and S of x, y, theta apply: S_2 = 10 weighs the east error
    assert w.shape == (3,)
    want = np.array([1.0, 10.0, 1.0]) * _logistic(np.array([5.0 * 0.1, 5.0 * 0.2, 2.5 * 0.4]))
    np.testing.assert_allclose(w, want, rtol=1e-14)


def test_output_indices_pick_settings_not_error_columns() -> None:
    # given distinct per-output settings, indices (3, 1) use entries 3 and 1 for columns 0, 1
    s = replace(DEFAULT, gain=(1.0, 2.0, 3.0, 4.0, 5.0), amplification=(10, 20, 30, 40, 50))
    err = np.tile([0.5, 0.25], (NP, 1))
    w = adaptive_weights(err, s, (3, 1))
    np.testing.assert_allclose(w, [40.0 * _logistic(np.array(2.0)), 20 * _logistic(np.array(0.5))])


def test_offset_and_zero_gain() -> None:
    # offset 0: zero error gives S / 2; gain 0: the error is ignored (floor at any error)
    err = np.full((NP, 5), 3.0)
    np.testing.assert_allclose(
        adaptive_weights(np.zeros((NP, 5)), replace(DEFAULT, offset=0.0), FULL), S / 2.0
    )
    np.testing.assert_allclose(
        adaptive_weights(err, replace(DEFAULT, gain=(0.0,) * 5), FULL), S * FLOOR, rtol=1e-15
    )


def test_single_step_horizon() -> None:
    w = adaptive_weights(np.array([[0.5, -0.5, 0.0, 1.0, -1.0]]), DEFAULT, FULL)
    np.testing.assert_allclose(w, S * _logistic(K * np.array([0.5, 0.5, 0.0, 1.0, 1.0])))


ERROR = st.floats(-10.0, 10.0)


@settings(derandomize=True, max_examples=200, deadline=None)
@given(
    column=st.lists(ERROR, min_size=1, max_size=30),
    scale=st.floats(1.0, 3.0),
)
def test_weight_is_bounded_and_grows_with_the_error(column: list[float], scale: float) -> None:
    err = np.tile(np.array(column)[:, None], (1, 5))
    w = adaptive_weights(err, DEFAULT, FULL)
    # then each weight lies in [floor S, S] and matches eq. 17 with V = mean |e| (eq. 15)
    assert np.all(w >= S * FLOOR * (1 - 1e-15)) and np.all(w <= S)
    v = float(np.mean(np.abs(column)))
    np.testing.assert_allclose(w, S * _logistic(K * v), rtol=1e-12)
    # and scaling every error up never lowers a weight
    assert np.all(adaptive_weights(scale * err, DEFAULT, FULL) >= w)
