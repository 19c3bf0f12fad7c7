"""mission/wire.py against the MAVLink definition pymavlink was generated from.

Which frames are global and which local is read from pymavlink's own MAV_FRAME entries
(their descriptions: "Global (WGS84) ..." is global, a local tangent or body frame is
local, "NOT a coordinate frame" is MAV_FRAME_MISSION, RESERVED is no frame), and the
scales from MISSION_ITEM_INT's and COMMAND_INT's x, y field descriptions ("local: x
position in meters * 1e4, global: latitude in degrees * 10^7"). If wire.py's table says a
frame is global where MAVLink says local, or the other way round, this fails.
"""

from __future__ import annotations

import math
import re
from types import ModuleType
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega, common

from asr_autopilot.mavlink_numbers import MavFrame
from asr_autopilot.mission import wire
from asr_autopilot.mission.wire import UnknownFrameError, XyKind

DIALECTS = (common, ardupilotmega)
_LOCAL_WORDS = re.compile(r"\b(local|body)\b", re.IGNORECASE)


_SAME_AS = re.compile(r"\bsame as (MAV_FRAME_\w+)", re.IGNORECASE)


def _mavlink_kind(name: str, description: str, entries: dict[str, str]) -> XyKind | None:
    """What MAVLink's entry says x, y are in this frame (None: no frame, reserved).
    "Same as MAV_FRAME_X" (for positions, said first) is X's kind."""
    text = " ".join(description.split())
    if "RESERVED" in name or name.endswith("ENUM_END"):
        return None
    same = _SAME_AS.search(text)
    if same and text.lower().startswith(("same as", "this is the same as")):
        other = same.group(1)
        return _mavlink_kind(other, entries[other], entries)
    if text.startswith("Global (WGS84)"):
        assert not _LOCAL_WORDS.search(text), (name, text)
        return XyKind.GLOBAL
    if text.startswith("NOT a coordinate frame"):
        return XyKind.PARAMS
    assert _LOCAL_WORDS.search(text), f"{name}: neither global nor local: {text!r}"
    return XyKind.LOCAL


def _frames(dialect: ModuleType) -> dict[int, Any]:
    return dict(dialect.enums["MAV_FRAME"])


@pytest.mark.parametrize("dialect", DIALECTS, ids=lambda d: d.__name__.rsplit(".", 1)[-1])
def test_every_frame_scales_as_mavlink_defines_it(dialect: ModuleType) -> None:
    frames = _frames(dialect)
    entries = {entry.name: entry.description for entry in frames.values()}
    for value, entry in frames.items():
        want = _mavlink_kind(entry.name, entry.description, entries)
        if want is None:
            with pytest.raises(UnknownFrameError, match=f"MAV_FRAME {value} "):
                wire.xy_kind(value)
            assert not wire.is_global(value) and not wire.is_local(value)
            continue
        got = wire.xy_kind(value)
        assert got is want, f"{entry.name} ({value}): MAVLink says {want}, wire.py {got}"
        assert wire.is_global(value) == (want is XyKind.GLOBAL), entry.name
        assert wire.is_local(value) == (want is XyKind.LOCAL), entry.name
        assert MavFrame(value).name == entry.name.removeprefix("MAV_FRAME_")


def test_the_table_holds_no_frame_mavlink_does_not_define() -> None:
    defined = set(_frames(common))
    assert set(wire.FRAME_XY) <= defined
    assert {
        MavFrame.GLOBAL,
        MavFrame.GLOBAL_RELATIVE_ALT,
        MavFrame.GLOBAL_INT,
        MavFrame.GLOBAL_RELATIVE_ALT_INT,
        MavFrame.GLOBAL_TERRAIN_ALT,
        MavFrame.GLOBAL_TERRAIN_ALT_INT,
    } == wire.GLOBAL_FRAMES


def _field_doc(encode: Any, field: str) -> str:
    doc = " ".join((encode.__doc__ or "").split())
    match = re.search(rf"\b{field} : (.*?) \(type:int32_t\)", doc)
    assert match, f"no {field} in {encode.__name__}'s docstring"
    return match.group(1)


def _factor(text: str) -> float:
    """1e4 / 10^7 / 1E7 as a number."""
    text = text.replace(" ", "")
    power = re.fullmatch(r"10\^(\d+)", text)
    return 10.0 ** int(power.group(1)) if power else float(text)


@pytest.mark.parametrize(
    "encode",
    [common.MAVLink.mission_item_int_encode, common.MAVLink.command_int_encode],
    ids=["MISSION_ITEM_INT", "COMMAND_INT"],
)
@pytest.mark.parametrize("field", ["x", "y"])
def test_the_scales_are_those_of_the_x_y_field_descriptions(encode: Any, field: str) -> None:
    text = _field_doc(encode, field)
    local = re.search(r"local:.*?meters\s*\*\s*([0-9.eE^ ]+?)(?:,|$)", text)
    glob = re.search(r"global:.*?degrees\s*\*\s*([0-9.eE^ ]+?)(?:,|$)", text)
    assert local and glob, text
    assert _factor(local.group(1)) == wire.E4_PER_M
    assert _factor(glob.group(1)) == wire.E7_PER_DEG
    for frame in wire.GLOBAL_FRAMES:
        assert wire.xy_scale(frame) == _factor(glob.group(1))
        assert wire.xy_unit(frame) == "deg"
    for frame in wire.LOCAL_FRAMES:
        assert wire.xy_scale(frame) == _factor(local.group(1))
        assert wire.xy_unit(frame) == "m"
    assert wire.xy_scale(MavFrame.MISSION) == 1.0


def test_the_lat_lon_limits_are_90_and_180_degrees() -> None:
    assert wire.deg_to_e7(90.0) == wire.LAT_LIMIT_E7
    assert wire.deg_to_e7(180.0) == wire.LON_LIMIT_E7


def test_degrees_and_metres_encode_to_the_nearest_integer_and_back() -> None:
    assert wire.deg_to_e7(47.3977419) == 473977419
    assert wire.deg_to_e7(-122.0840575) == -1220840575
    assert wire.e7_to_deg(473977419) == pytest.approx(47.3977419, abs=1e-12)
    assert wire.m_to_e4(12.34567) == 123457
    assert wire.e4_to_m(-123457) == pytest.approx(-12.3457, abs=1e-12)
    assert wire.xy_to_int(47.3977419, MavFrame.GLOBAL_TERRAIN_ALT) == 473977419
    assert wire.xy_to_int(-3.25, MavFrame.LOCAL_ENU) == -32500
    assert wire.xy_to_int(7.0, MavFrame.MISSION) == 7
    assert wire.xy_from_int(473977419, MavFrame.GLOBAL_INT) == wire.e7_to_deg(473977419)
    assert wire.xy_from_int(-32500, MavFrame.BODY_FRD) == pytest.approx(-3.25)
    assert wire.xy_from_int(7, MavFrame.MISSION) == 7.0


@pytest.mark.parametrize("frame", sorted(wire.FRAME_XY))
def test_every_integer_sample_round_trips_in_every_frame(frame: int) -> None:
    for number in (-(2**31), -1_800_000_000, -473977419, -1, 0, 1, 85455938, 2**31 - 1):
        assert wire.xy_to_int(wire.xy_from_int(number, frame), frame) == number


def test_truncation_rounds_toward_zero_as_mavproxy_and_qgroundcontrol() -> None:
    assert wire.xy_to_int_truncated(1.00000009, MavFrame.GLOBAL) == 10000000
    assert wire.xy_to_int(1.00000009, MavFrame.GLOBAL) == 10000001
    assert wire.xy_to_int_truncated(-1.00000009, MavFrame.GLOBAL) == -10000000
    assert wire.xy_to_int_truncated(-0.00009, MavFrame.LOCAL_NED) == 0


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf, 1e305])
def test_a_value_that_does_not_scale_to_a_finite_number_is_a_value_error(value: float) -> None:
    with pytest.raises(ValueError, match="not a finite number"):
        wire.xy_to_int(value, MavFrame.GLOBAL)
    with pytest.raises(ValueError, match="not a finite number"):
        wire.xy_to_int_truncated(value, MavFrame.GLOBAL)


@pytest.mark.parametrize("frame", [13, 19, 22, 99, 255, -1])
def test_an_unknown_frame_is_an_error_naming_it(frame: int) -> None:
    for convert in (wire.xy_kind, wire.xy_scale, wire.xy_unit):
        with pytest.raises(UnknownFrameError, match=f"MAV_FRAME {frame} is not a frame"):
            convert(frame)
    with pytest.raises(UnknownFrameError) as err:
        wire.xy_to_int(1.0, frame)
    assert err.value.frame == frame
    with pytest.raises(UnknownFrameError):
        wire.xy_from_int(1, frame)
    assert not wire.is_global(frame) and not wire.is_local(frame)


def test_is_global_takes_a_float_frame_as_command_int_fields_arrive() -> None:
    assert wire.is_global(6.0) and not wire.is_global(1.0) and not wire.is_global(math.nan)
