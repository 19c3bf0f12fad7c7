"""Tests of asr_autopilot.control.adaptive against the closed forms.

The paper law (eqs. 15-17): Q_normal(i) = S_i / (1 + exp(-K_i V(i) + 2.5)), V(i) the mean
(absolute) output error over the prediction horizon. The relative law: w_i = q_i (1 +
(m_i - 1) s_i), s_i the logistic of K_i V(i) normalised to 0 at zero error.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import replace

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asr_autopilot.control.adaptive import (
    AdaptiveSettings,
    adaptive_weights,
    output_error_measure,
    relative_fraction,
)
from asr_autopilot.errors import AsrError, DimensionError
from asr_autopilot.settings.params import DEFAULT_SPECS

FloatArray = npt.NDArray[np.float64]

# A RuntimeWarning (overflow in exp or in the horizon mean) is a failure here.
pytestmark = pytest.mark.filterwarnings("error")

NP = 15  # the paper's prediction horizon
FULL = (0, 1, 2, 3, 4)
POSE = (0, 1, 2)
#: The paper law as printed (eq. 15 on the outputs as they are, absolute errors).
DEFAULT = AdaptiveSettings(law="paper", position_error="output")
SIGNED = replace(DEFAULT, signed=True)
S = np.array(DEFAULT.amplification)
K = np.array(DEFAULT.gain)
FLOOR = 1.0 / (1.0 + math.exp(2.5))  # the weight of a zero error, as a fraction of S


def _logistic(q: FloatArray) -> FloatArray:
    out: FloatArray = 1.0 / (1.0 + np.exp(-q + 2.5))
    return out


def test_defaults_are_the_paper_constants_with_the_relative_law() -> None:
    # S_2 = 10 (section IV.C), the 2.5 of eq. 17, absolute errors by default
    defaults = AdaptiveSettings()
    assert defaults.amplification == (1.0, 10.0, 1.0, 1.0, 1.0)
    assert defaults.offset == 2.5
    assert defaults.signed is False
    assert defaults.enabled is False
    # the relative law is the default, x and y up to 4x, from the error off the path
    assert defaults.law == "relative"
    assert defaults.max_multiple == (4.0, 4.0, 1.0, 1.0, 1.0)
    assert defaults.position_error == "cross-track"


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


# ---------------------------------------------------------------- the relative law

RELATIVE = AdaptiveSettings(law="relative", position_error="output")
BASE = np.array([10.0, 10.0, 1.0, 0.5, 0.25])  # a base Q above S, as in the asr preset
M = np.array(RELATIVE.max_multiple)
S0 = 1.0 / (1.0 + math.exp(2.5))  # sigma(-c), the paper law's floor fraction


def _relative(kv: FloatArray, c: float = 2.5) -> FloatArray:
    """The normalised logistic written as the brief states it."""
    sigma = 1.0 / (1.0 + np.exp(-(kv - c)))
    floor = 1.0 / (1.0 + math.exp(c))
    out: FloatArray = (sigma - floor) / (1.0 - floor)
    return out


def test_relative_law_is_the_base_q_at_zero_error() -> None:
    # given no predicted error, then each weight is exactly the configured Q
    w = adaptive_weights(np.zeros((NP, 5)), RELATIVE, FULL, BASE)
    assert np.array_equal(w, BASE)
    pose = adaptive_weights(np.zeros((NP, 3)), RELATIVE, POSE, BASE[:3])
    assert np.array_equal(pose, BASE[:3])
    # also with cross-track errors, and with any offset
    ct = replace(RELATIVE, position_error="cross-track")
    assert np.array_equal(adaptive_weights(np.zeros((NP, 5)), ct, FULL, BASE, np.ones(NP)), BASE)
    for c in (-100.0, -3.0, 0.0, 7.0, 100.0):
        assert np.array_equal(relative_fraction(np.zeros(5), c), np.zeros(5))


def test_relative_law_matches_its_closed_form() -> None:
    # w_i = q_i (1 + (m_i - 1) s_i), s_i = (sigma(K V - c) - sigma(-c)) / (1 - sigma(-c))
    err = np.tile([0.1, -0.3, 0.5, 0.05, -1.0], (NP, 1))
    kv = K * np.abs(err[0])
    want = BASE * (1.0 + (M - 1.0) * _relative(kv))
    np.testing.assert_allclose(adaptive_weights(err, RELATIVE, FULL, BASE), want, rtol=1e-12)
    # K V = c: halfway up the paper's logistic, (1/2 - sigma(-c)) / (1 - sigma(-c)) of the way
    half = np.tile(2.5 / K, (NP, 1))
    frac = (0.5 - S0) / (1.0 - S0)
    w = adaptive_weights(half, RELATIVE, FULL, BASE)
    np.testing.assert_allclose(w, BASE * (1.0 + (M - 1.0) * frac), rtol=1e-12)
    # another offset and other bounds
    s = replace(RELATIVE, offset=-1.0, max_multiple=(2.0, 3.0, 5.0, 1.0, 1000.0))
    m = np.array(s.max_multiple)
    np.testing.assert_allclose(
        adaptive_weights(err, s, FULL, BASE),
        BASE * (1.0 + (m - 1.0) * _relative(kv, -1.0)),
        rtol=1e-12,
    )


def test_relative_law_uses_the_indices_for_settings_and_the_base_as_given() -> None:
    s = replace(RELATIVE, gain=(1.0, 2.0, 3.0, 4.0, 5.0), max_multiple=(2, 3, 4, 5, 6))
    err = np.tile([0.5, 0.25], (NP, 1))
    base = np.array([7.0, 3.0])
    w = adaptive_weights(err, s, (3, 1), base)
    want = base * (1.0 + np.array([4.0, 2.0]) * _relative(np.array([2.0, 0.5])))
    np.testing.assert_allclose(w, want, rtol=1e-12)


@pytest.mark.parametrize("magnitude", [1e3, 1e300, sys.float_info.max, math.inf, math.nan])
def test_relative_law_saturates_at_the_bound_without_warnings(magnitude: float) -> None:
    err = np.full((NP, 5), magnitude)
    for s in (RELATIVE, replace(RELATIVE, signed=True), replace(RELATIVE, offset=-100.0)):
        w = adaptive_weights(err, s, FULL, BASE)
        np.testing.assert_allclose(w, BASE * M, rtol=1e-12)
    # a huge negative signed mean keeps the base weight (never below it)
    below = adaptive_weights(-np.full((NP, 5), 1e300), replace(RELATIVE, signed=True), FULL, BASE)
    assert np.array_equal(below, BASE)


def test_relative_law_with_a_bound_of_one_is_fixed_q() -> None:
    s = replace(RELATIVE, max_multiple=(1.0,) * 5)
    err = np.tile([3.0, -2.0, 1.0, 0.5, 0.2], (NP, 1))
    assert np.array_equal(adaptive_weights(err, s, FULL, BASE), BASE)


def test_relative_law_needs_the_base_q() -> None:
    with pytest.raises(DimensionError, match="base Q"):
        adaptive_weights(np.zeros((NP, 5)), RELATIVE, FULL)
    with pytest.raises(DimensionError, match="shape"):
        adaptive_weights(np.zeros((NP, 5)), RELATIVE, FULL, BASE[:3])
    assert issubclass(DimensionError, AsrError)


BOUND = st.floats(1.0, 1000.0)


@settings(derandomize=True, max_examples=200, deadline=None)
@given(
    column=st.lists(ERROR, min_size=1, max_size=30),
    scale=st.floats(1.0, 3.0),
    bounds=st.tuples(BOUND, BOUND, BOUND, BOUND, BOUND),
    base=st.tuples(*(st.floats(0.0, 1e4) for _ in range(5))),
    offset=st.floats(-100.0, 100.0),
    signed=st.booleans(),
)
def test_relative_law_is_between_base_and_bound_and_grows_with_the_error(
    column: list[float],
    scale: float,
    bounds: tuple[float, ...],
    base: tuple[float, ...],
    offset: float,
    signed: bool,
) -> None:
    s = replace(RELATIVE, max_multiple=bounds, offset=offset, signed=signed)
    q = np.array(base)
    err = np.tile(np.array(column)[:, None], (1, 5))
    w = adaptive_weights(err, s, FULL, q)
    # then each weight lies in [q_i, m_i q_i] (never below the base, never above the bound)
    assert np.all(w >= q) and np.all(w <= q * np.array(bounds) * (1 + 1e-12)), (w, q)
    # and a larger error (every error scaled up) never lowers a weight
    assert np.all(adaptive_weights(scale * err, s, FULL, q) >= w)
    # and the fraction itself is monotonic in K V
    kv = np.sort(np.abs(np.array(column)))
    frac = relative_fraction(kv, offset)
    assert np.all(np.diff(frac) >= 0.0) and np.all((frac >= 0.0) & (frac <= 1.0))


# ---------------------------------------------------------------- cross-track error


def test_cross_track_keeps_only_the_error_off_the_path() -> None:
    ct = replace(RELATIVE, position_error="cross-track")
    # given a north-going reference (heading 0): x is along the path, y across it
    along = np.tile([0.8, 0.0, 0.0, 0.0, 0.0], (NP, 1))
    across = np.tile([0.0, 0.3, 0.0, 0.0, 0.0], (NP, 1))
    north = np.zeros(NP)
    # then lagging 0.8 m behind raises nothing, being 0.3 m off raises y only
    assert np.array_equal(adaptive_weights(along, ct, FULL, BASE, north), BASE)
    w = adaptive_weights(across, ct, FULL, BASE, north)
    assert w[0] == BASE[0] and w[1] > BASE[1]
    np.testing.assert_allclose(w, adaptive_weights(across, RELATIVE, FULL, BASE), rtol=1e-15)
    # on a 45 degree leg a 0.4 m offset across it shows as 0.4 / sqrt(2) on x and y
    heading = np.full(NP, math.pi / 4)
    off = 0.4 * np.array([-math.sin(math.pi / 4), math.cos(math.pi / 4)])
    err = np.tile([*off, 0.0, 0.0, 0.0], (NP, 1))
    v = output_error_measure(err, ct, heading)
    np.testing.assert_allclose(v[:2], [0.4 / math.sqrt(2)] * 2, rtol=1e-12)
    # and the same error along that leg counts for nothing
    err_along = np.tile(
        [0.4 * math.cos(math.pi / 4), 0.4 * math.sin(math.pi / 4), 0, 0, 0], (NP, 1)
    )
    np.testing.assert_allclose(output_error_measure(err_along, ct, heading)[:2], 0.0, atol=1e-15)
    # the other outputs are untouched
    mixed = np.tile([0.8, 0.3, 0.2, 0.1, 0.05], (NP, 1))
    np.testing.assert_allclose(
        output_error_measure(mixed, ct, north)[2:], [0.2, 0.1, 0.05], rtol=1e-15
    )


def test_cross_track_needs_the_reference_heading() -> None:
    ct = replace(RELATIVE, position_error="cross-track")
    with pytest.raises(DimensionError, match="reference heading"):
        adaptive_weights(np.zeros((NP, 5)), ct, FULL, BASE)
    with pytest.raises(DimensionError, match="shape"):
        adaptive_weights(np.zeros((NP, 5)), ct, FULL, BASE, np.zeros(NP - 1))


# ---------------------------------------------------------------- parameters


def test_every_adaptive_setting_has_a_mavlink_parameter() -> None:
    # every field, and every element of a tuple field, is an ADPT_* parameter
    want: set[tuple[str, int | None]] = set()
    for fld in dataclasses.fields(AdaptiveSettings):
        value = getattr(AdaptiveSettings(), fld.name)
        if isinstance(value, tuple):
            want |= {(fld.name, i) for i in range(len(value))}
        else:
            want.add((fld.name, None))
    have = {(s.field, s.index): s for s in DEFAULT_SPECS if s.section == "adaptive"}
    assert set(have) == want, sorted(want ^ set(have), key=str)
    assert all(s.name.startswith("ADPT_") for s in have.values())
    # the bound, with its unit and range, and the law's choices
    m_y = have[("max_multiple", 1)]
    assert (m_y.name, m_y.unit, m_y.lo, m_y.hi) == ("ADPT_M_Y", "-", 1.0, 1000.0)
    assert have[("law", None)].choices == ("relative", "paper")
    assert have[("position_error", None)].name == "ADPT_POS_ERR"
