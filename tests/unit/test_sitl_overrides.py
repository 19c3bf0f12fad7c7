"""RC_CHANNELS_OVERRIDE semantics (common.xml) as sitl.overrides applies them."""

from __future__ import annotations

import pytest

from sitl.overrides import UINT16_MAX, RcOverrides


def board() -> RcOverrides:
    return RcOverrides(
        system_id=1,
        neutral_us=1500,
        min_us=1100,
        max_us=1900,
        plausible_min_us=800,
        plausible_max_us=2200,
        timeout_s=1.0,
    )


def fields(target: int = 1, **chans: int) -> dict[str, int]:
    out = {"target_system": target, "target_component": 0}
    for ch in range(1, 19):
        out[f"chan{ch}_raw"] = chans.get(f"ch{ch}", UINT16_MAX if ch <= 8 else 0)
    return out


@pytest.mark.parametrize(
    ("raw", "want"),
    [
        (1700, 1700),
        (1000, 1100),
        (2100, 1900),
        (1100, 1100),
        (1900, 1900),
        (800, 1100),
        (2200, 1900),
    ],
)
def test_plausible_pulses_are_clamped_into_the_pwm_range(raw: int, want: int) -> None:
    o = board()
    assert o.handle(fields(ch1=raw, ch12=raw), 0.0)
    assert o.pulse_us(1) == want and o.pulse_us(12) == want


@pytest.mark.parametrize("raw", [1, 799, 2201, 5000, UINT16_MAX - 1])
def test_garbage_pulses_on_channels_1_to_8_are_counted_and_ignored(raw: int) -> None:
    o = board()
    o.handle(fields(ch1=1600), 0.0)
    o.handle(fields(ch1=raw), 0.1)
    assert o.pulse_us(1) == 1600
    assert o.stats.garbage_fields == 1


def test_channels_1_to_8_ignore_uint16_max_and_release_on_zero() -> None:
    o = board()
    o.handle(fields(ch1=1600, ch2=1400), 0.0)
    o.handle(fields(ch1=UINT16_MAX, ch2=0), 0.1)
    assert o.pulse_us(1) == 1600  # ignored: kept
    assert o.pulse_us(2) == 1500  # released: no radio, so neutral
    assert o.stats.garbage_fields == 0


def test_channels_9_to_18_ignore_zero_and_uint16_max_and_release_on_uint16_max_minus_1() -> None:
    o = board()
    o.handle(fields(ch9=1600, ch10=1600, ch11=1600), 0.0)
    o.handle(fields(ch9=0, ch10=UINT16_MAX, ch11=UINT16_MAX - 1), 0.1)
    assert o.pulse_us(9) == 1600 and o.pulse_us(10) == 1600
    assert o.pulse_us(11) == 1500
    assert o.stats.garbage_fields == 0


@pytest.mark.parametrize(("target", "accepted"), [(1, True), (0, True), (2, False), (255, False)])
def test_only_our_system_or_broadcast_is_obeyed(target: int, accepted: bool) -> None:
    o = board()
    assert o.handle(fields(target=target, ch1=1700), 0.0) is accepted
    assert o.pulse_us(1) == (1700 if accepted else 1500)
    assert o.stats.wrong_target == (0 if accepted else 1)


def test_the_timeout_releases_every_channel_once() -> None:
    o = board()
    o.handle(fields(ch1=1700, ch4=1300), 0.0)
    assert not o.expire(0.999)
    assert o.pulses_us([1, 4]) == [1700, 1300]
    assert o.expire(1.0)  # released now: the caller announces it
    assert o.pulses_us([1, 2, 3, 4]) == [1500] * 4
    assert not o.expire(5.0)  # nothing left to release, no second announcement
    assert o.stats.timeouts == 1


def test_an_ignore_only_override_still_shows_the_sender_alive() -> None:
    # As in ArduPilot: any override addressed to us refreshes the timeout.
    o = board()
    o.handle(fields(ch1=1700), 0.0)
    o.handle(fields(), 0.9)
    assert not o.expire(1.5)
    assert o.pulse_us(1) == 1700
