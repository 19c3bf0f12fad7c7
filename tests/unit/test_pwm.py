"""Tests of asr_autopilot.vehicle.pwm: thrust <-> integer PWM pulse widths of the jets' ESCs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asr_autopilot.errors import SettingError
from asr_autopilot.settings.vehicle_file import load_vehicle
from asr_autopilot.vehicle.pwm import PwmMap

FloatArray = npt.NDArray[np.float64]

# A RuntimeWarning (overflow on a huge thrust, NaN arithmetic) is a failure here.
pytestmark = pytest.mark.filterwarnings("error")

VEHICLE = load_vehicle(Path(__file__).resolve().parents[2] / "config" / "vehicle.toml")
PWM = VEHICLE.pwm
FWD_N = VEHICLE.thrusters[0].max_forward_n  # 1.0
REV_N = VEHICLE.thrusters[0].max_reverse_n  # 0.8


def _steepest_slope_n_per_us(pwm: PwmMap, limit_n: float, span_us: int) -> float:
    """Largest d(thrust)/d(pulse) of the piecewise-linear curve on one side of neutral."""
    knot_spacing_us = (span_us - pwm.deadband_us) / (len(pwm.curve) - 1)
    return float(np.max(np.diff(pwm.curve))) * limit_n / knot_spacing_us


def test_the_shipped_map_is_the_standard_rc_range() -> None:
    assert (PWM.min_us, PWM.neutral_us, PWM.max_us, PWM.deadband_us) == (1100, 1500, 1900, 25)
    assert PwmMap() == PWM  # the dataclass defaults are the shipped values


# ---------------------------------------------------------------- thrust -> PWM


def test_zero_thrust_is_neutral_exactly() -> None:
    out = PWM.thrust_to_pwm([0.0, -0.0], FWD_N, REV_N)
    np.testing.assert_array_equal(out, [1500, 1500])
    assert out.dtype == np.int64


def test_full_thrust_gives_the_ends_of_the_range() -> None:
    # full forward (1 N) -> max_us, full reverse (0.8 N, not 1 N) -> min_us
    np.testing.assert_array_equal(PWM.thrust_to_pwm([FWD_N, -REV_N], FWD_N, REV_N), [1900, 1100])


@pytest.mark.parametrize(
    ("thrust", "want"),
    [
        (1.0001, 1900),
        (7.0, 1900),
        (1e300, 1900),
        (1.7e308, 1900),
        (-0.8001, 1100),
        (-1.0, 1100),
        (-1e300, 1100),
        (-1.7e308, 1100),
    ],
)
def test_thrust_beyond_the_limits_saturates_at_the_ends(thrust: float, want: int) -> None:
    assert int(PWM.thrust_to_pwm(thrust, FWD_N, REV_N)[0]) == want


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_thrust_gives_neutral(bad: float) -> None:
    # a NaN (or inf) command never reaches an ESC as anything but "stop"
    assert int(PWM.thrust_to_pwm(bad, FWD_N, REV_N)[0]) == 1500


def test_knots_of_the_curve_map_to_evenly_spaced_pulses() -> None:
    # curve [0, .18, .4, .68, 1] at 1525 + k * 93.75 us forward, 1475 - k * 93.75 reverse
    fractions = np.array(PWM.curve)
    forward = PWM.thrust_to_pwm(fractions[1:] * FWD_N, FWD_N, REV_N)
    reverse = PWM.thrust_to_pwm(-fractions[1:] * REV_N, FWD_N, REV_N)
    steps = np.arange(1, len(fractions)) * 93.75
    np.testing.assert_array_equal(forward, np.rint(1525 + steps).astype(np.int64))
    np.testing.assert_array_equal(reverse, np.rint(1475 - steps).astype(np.int64))


ANY_THRUST = st.one_of(st.floats(-2.0, 2.0), st.floats(allow_nan=True, allow_infinity=True))


@settings(derandomize=True, max_examples=400, deadline=None)
@given(
    thrust=st.lists(ANY_THRUST, min_size=1, max_size=6),
    reversed_=st.booleans(),
)
def test_output_is_always_an_integer_inside_the_pulse_range(
    thrust: list[float], reversed_: bool
) -> None:
    out = PWM.thrust_to_pwm(thrust, FWD_N, REV_N, reversed_)
    assert out.dtype == np.int64
    assert out.shape == (len(thrust),)
    assert np.all((out >= PWM.min_us) & (out <= PWM.max_us)), f"want in [1100, 1900], got {out}"


@settings(derandomize=True, max_examples=400, deadline=None)
@given(thrust=st.floats(-REV_N, FWD_N), reversed_=st.booleans())
def test_round_trip_is_within_half_a_microsecond_of_thrust(thrust: float, reversed_: bool) -> None:
    # given a thrust inside the jet's limits
    pulse = PWM.thrust_to_pwm(thrust, FWD_N, REV_N, reversed_)
    back = float(PWM.pwm_to_thrust(pulse, FWD_N, REV_N, reversed_)[0])
    # then rounding to whole microseconds costs at most 0.5 us times the curve's steepest
    # slope: 0.32 of the limit over a 93.75 us segment (1.7e-3 N forward, 1.4e-3 N reverse)
    limit = FWD_N if thrust >= 0.0 else REV_N
    bound = 0.5 * _steepest_slope_n_per_us(PWM, limit, 400) + 1e-12
    assert abs(back - thrust) <= bound, f"want {thrust} +- {bound} N back, got {back}"
    # and the jet never pushes the wrong way
    assert back * thrust >= 0.0


@settings(derandomize=True, max_examples=100, deadline=None)
@given(thrust=st.lists(st.floats(-1.5, 1.5), min_size=2, max_size=20))
def test_pulse_width_is_monotonic_in_thrust(thrust: list[float]) -> None:
    ordered = np.sort(np.array(thrust))
    out = PWM.thrust_to_pwm(ordered, FWD_N, REV_N)
    assert np.all(np.diff(out) >= 0), f"want non-decreasing pulses, got {out} for {ordered}"
    mirrored = PWM.thrust_to_pwm(ordered, FWD_N, REV_N, True)
    assert np.all(np.diff(mirrored) <= 0)


@settings(derandomize=True, max_examples=300, deadline=None)
@given(thrust=st.floats(-2.0, 2.0))
def test_reversed_jet_mirrors_the_pulse_about_neutral(thrust: float) -> None:
    # a reversed jet (wiring or propeller handedness) gets 1500 - d where a normal one gets
    # 1500 + d, for the same thrust along the jet direction (the map is symmetric)
    normal = int(PWM.thrust_to_pwm(thrust, FWD_N, REV_N)[0])
    flipped = int(PWM.thrust_to_pwm(thrust, FWD_N, REV_N, reversed_=True)[0])
    assert flipped == 2 * PWM.neutral_us - normal


def test_reversed_flag_broadcasts_per_jet() -> None:
    out = PWM.thrust_to_pwm([0.5, 0.5, -0.8, 0.0], FWD_N, REV_N, [False, True, True, True])
    assert out[0] - 1500 == 1500 - out[1]
    assert out[2] == 1900  # full reverse of a reversed jet is the top of the range
    assert out[3] == 1500


# ---------------------------------------------------------------- PWM -> thrust


def test_pulses_inside_the_deadband_give_no_thrust() -> None:
    pulses = np.arange(1475, 1526)
    np.testing.assert_array_equal(PWM.pwm_to_thrust(pulses, FWD_N, REV_N), np.zeros(pulses.size))
    assert float(PWM.pwm_to_thrust(1526, FWD_N, REV_N)[0]) > 0.0
    assert float(PWM.pwm_to_thrust(1474, FWD_N, REV_N)[0]) < 0.0


def test_ends_of_the_range_give_the_jet_limits() -> None:
    np.testing.assert_allclose(PWM.pwm_to_thrust([1900, 1100], FWD_N, REV_N), [FWD_N, -REV_N])
    np.testing.assert_allclose(PWM.pwm_to_thrust([1900, 1100], FWD_N, REV_N, True), [-REV_N, FWD_N])


def test_thrust_is_monotonic_in_pulse_width() -> None:
    pulses = np.arange(900, 2101)
    thrust = PWM.pwm_to_thrust(pulses, FWD_N, REV_N)
    assert np.all(np.diff(thrust) >= 0.0)
    assert np.all(np.diff(PWM.pwm_to_thrust(pulses, FWD_N, REV_N, True)) <= 0.0)


@pytest.mark.parametrize(
    ("pulse", "want"), [(0, -REV_N), (-100, -REV_N), (65535, FWD_N), (2500, FWD_N), (math.nan, 0.0)]
)
def test_out_of_range_pulses_clamp_and_never_exceed_the_limit(pulse: float, want: float) -> None:
    # e.g. 0 (an ESC that lost its signal) or 65535 (UINT16_MAX, "ignore" in MAVLink)
    for reversed_ in (False, True):
        thrust = float(PWM.pwm_to_thrust(pulse, FWD_N, REV_N, reversed_)[0])
        assert -REV_N <= thrust <= FWD_N, f"want inside [-{REV_N}, {FWD_N}] N, got {thrust}"
    assert float(PWM.pwm_to_thrust(pulse, FWD_N, REV_N)[0]) == pytest.approx(want)


@settings(derandomize=True, max_examples=300, deadline=None)
@given(pulse=st.integers(-(2**31), 2**31), reversed_=st.booleans())
def test_any_pulse_width_gives_thrust_inside_the_limits(pulse: int, reversed_: bool) -> None:
    thrust = float(PWM.pwm_to_thrust(pulse, FWD_N, REV_N, reversed_)[0])
    assert -REV_N <= thrust <= FWD_N


@settings(derandomize=True, max_examples=200, deadline=None)
@given(pulse=st.integers(1100, 1900))
def test_pwm_to_thrust_to_pwm_returns_the_pulse_outside_the_deadband(pulse: int) -> None:
    # the inverse direction: every pulse beyond the deadband is reproduced exactly
    thrust = PWM.pwm_to_thrust(pulse, FWD_N, REV_N)
    back = int(PWM.thrust_to_pwm(thrust, FWD_N, REV_N)[0])
    want = 1500 if abs(pulse - 1500) <= PWM.deadband_us else pulse
    assert back == want


# ---------------------------------------------------------------- PwmMap consistency


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"deadband_us": 200, "min_us": 1400}, "deadband_us"),  # span is only 100 us
        ({"deadband_us": 100, "neutral_us": 1950, "max_us": 2050}, "deadband_us"),
        ({"neutral_us": 1100}, "neutral_us"),  # not strictly inside [min, max]
        ({"min_us": 1500, "neutral_us": 1500}, "neutral_us"),
        ({"curve": (0.0, 0.5, 0.4, 1.0)}, "curve"),  # not increasing
        ({"curve": (0.0, 0.5, 0.5, 1.0)}, "curve"),  # not strictly increasing
        ({"curve": (0.1, 0.5, 1.0)}, "curve"),  # does not start at 0
        ({"curve": (0.0, 0.5, 0.9)}, "curve"),  # does not end at 1
        ({"curve": (1.0,)}, "curve"),  # too short
    ],
)
def test_inconsistent_maps_raise_setting_error(kwargs: dict[str, object], key: str) -> None:
    with pytest.raises(SettingError, match=key) as info:
        PwmMap(**kwargs)  # type: ignore[arg-type]
    assert info.value.key == key


def test_deadband_just_below_the_span_is_allowed() -> None:
    pwm = PwmMap(min_us=1400, deadband_us=99)
    # everything between 1401 and 1599 is in the deadband
    np.testing.assert_array_equal(pwm.pwm_to_thrust([1401, 1599], 1.0, 1.0), [0.0, 0.0])
    np.testing.assert_allclose(pwm.pwm_to_thrust([1400, 1900], 1.0, 1.0), [-1.0, 1.0])


# ---------------------------------------------------------------- the float path
# JetPwm (PwmMap.for_jet) is the per-step path of the control chain; the vectorised
# PwmMap.thrust_to_pwm / pwm_to_thrust are the reference. The pulses must be the same
# integers and the thrusts the same floats, bit for bit. Every failure names its seed.


def _random_map(rng: np.random.Generator) -> PwmMap:
    """A valid map: any neutral inside any range, any deadband below the span, any curve."""
    neutral = int(rng.integers(1300, 1701))
    low = neutral - int(rng.integers(50, 501))
    high = neutral + int(rng.integers(50, 501))
    span = min(neutral - low, high - neutral)
    inner = np.sort(rng.uniform(0.0, 1.0, size=int(rng.integers(0, 7))))
    curve = (0.0, *(float(c) for c in inner if 0.0 < c < 1.0), 1.0)
    return PwmMap(
        neutral_us=neutral,
        min_us=max(low, 800),
        max_us=min(high, 2200),
        deadband_us=int(rng.integers(0, min(span, 200))),
        curve=curve if len(set(curve)) == len(curve) else (0.0, 1.0),
    )


def _edge_thrusts(pwm: PwmMap, fwd_n: float, rev_n: float) -> list[float]:
    """Thrusts at the edges: the knots, the limits, where a pulse rounds to the next
    microsecond (x.5 exactly, the rounding ties), each with its float neighbours, and
    zeros, denormals, huge and non-finite values."""
    edges: list[float] = [0.0, -0.0, 5e-324, -5e-324, 1e-320, -1e-300, 1.7e308, -1.7e308]
    edges += [math.nan, math.inf, -math.inf]
    for limit, sign, span in (
        (fwd_n, 1.0, pwm.max_us - pwm.neutral_us),
        (rev_n, -1.0, pwm.neutral_us - pwm.min_us),
    ):
        c = np.asarray(pwm.curve)
        knots_us = np.linspace(0.0, float(span - pwm.deadband_us), len(c))
        edges += [sign * float(f) * limit for f in c]
        # the thrust of every half microsecond beyond the deadband edge
        half_us = np.arange(0.5, span - pwm.deadband_us, 1.0)
        edges += (sign * limit * np.interp(half_us, knots_us, c)).tolist()
    edges += [math.nextafter(t, d) for t in list(edges) for d in (math.inf, -math.inf)]
    return edges


def _assert_jet_pwm_is_the_map(
    pwm: PwmMap, fwd_n: float, rev_n: float, seed: int, rng: np.random.Generator
) -> None:
    thrust = np.concatenate(
        [
            np.array(_edge_thrusts(pwm, fwd_n, rev_n)),
            rng.uniform(-1.3 * max(rev_n, 0.1), 1.3 * fwd_n, size=3000),
            rng.choice([-1.0, 1.0], size=500) * 10.0 ** rng.uniform(-12, 3, size=500),
        ]
    )
    pulses = np.concatenate([np.arange(pwm.min_us - 300, pwm.max_us + 301), [0, 65535, -(2**31)]])
    for flip in (False, True):
        jet = pwm.for_jet(fwd_n, rev_n, flip)
        where = f"seed {seed}, {pwm}, limits {fwd_n} / {rev_n} N, reversed {flip}"
        want = pwm.thrust_to_pwm(thrust, fwd_n, rev_n, flip).tolist()
        got = [jet.pulse_us(t) for t in thrust.tolist()]
        bad = [(t, w, g) for t, w, g in zip(thrust.tolist(), want, got, strict=True) if w != g]
        assert not bad, f"{where}: (thrust, want pulse, got pulse) {bad[:5]}"
        assert all(type(g) is int and pwm.min_us <= g <= pwm.max_us for g in got), where
        want_n = pwm.pwm_to_thrust(pulses, fwd_n, rev_n, flip).tolist()
        got_n = [jet.thrust_n(p) for p in pulses.tolist()]
        assert got_n == want_n, where


def test_jet_pwm_gives_the_shipped_maps_pulses_and_thrusts_bit_for_bit() -> None:
    # given vehicle.toml's map and limits, at the edges and on 3500 seeded thrusts
    _assert_jet_pwm_is_the_map(PWM, FWD_N, REV_N, 14, np.random.default_rng(14))


def test_jet_pwm_rounds_the_tie_at_a_knot_as_the_map_does() -> None:
    # 0.4 of full forward sits on a knot: 1500 + 25 + 2 * 93.75 = 1712.5 us exactly, which
    # both round half to even (1712; reversed 1287.5 -> 1288), and a little more is 1713
    for flip, tie_us in ((False, 1712), (True, 1288)):
        jet = PWM.for_jet(FWD_N, REV_N, flip)
        assert jet.pulse_us(0.4) == tie_us
        for thrust in (0.4, math.nextafter(0.4, 1.0), math.nextafter(0.4, 0.0), 0.4 + 1e-12):
            want = int(PWM.thrust_to_pwm(thrust, FWD_N, REV_N, flip)[0])
            assert jet.pulse_us(thrust) == want, f"thrust {thrust!r}: want {want}"
    assert PWM.for_jet(FWD_N, REV_N).pulse_us(0.4 + 1e-12) == 1713


@pytest.mark.parametrize("seed", range(1440, 1452))
def test_jet_pwm_gives_any_maps_pulses_and_thrusts_bit_for_bit(seed: int) -> None:
    # given a random valid map and random limits, some jets with no reverse thrust
    rng = np.random.default_rng(seed)
    pwm = _random_map(rng)
    fwd_n = float(rng.uniform(0.1, 5.0))
    rev_n = float(rng.choice([0.0, float(rng.uniform(0.1, 5.0))]))
    _assert_jet_pwm_is_the_map(pwm, fwd_n, rev_n, seed, rng)
