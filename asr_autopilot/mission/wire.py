"""MISSION_ITEM_INT's and COMMAND_INT's x and y: their scale in each MAV_FRAME.

MAVLink defines the two int32 fields by the frame they are in (common.xml, MISSION_ITEM_INT
and COMMAND_INT): "local: x position in meters * 1e4, global: latitude in degrees * 10^7"
(y: longitude). :data:`FRAME_XY` says which each frame is:

* global (:attr:`XyKind.GLOBAL`): the frames common.xml calls "Global (WGS84)":
  GLOBAL, GLOBAL_RELATIVE_ALT, GLOBAL_INT, GLOBAL_RELATIVE_ALT_INT, GLOBAL_TERRAIN_ALT,
  GLOBAL_TERRAIN_ALT_INT. x, y are latitude, longitude in degrees * 1e7 (degE7);
* local (:attr:`XyKind.LOCAL`): the local tangent and body frames, LOCAL_NED, LOCAL_ENU,
  LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED, BODY_FRD, LOCAL_FRD, LOCAL_FLU. x, y are
  metres * 1e4;
* MAV_FRAME_MISSION (:attr:`XyKind.PARAMS`), "NOT a coordinate frame": x, y are the
  command's param5, param6 as they are (MISSION_ITEM's floats and MISSION_ITEM_INT's
  integers hold the same number).

Any other number (the reserved 13-19, 22 and beyond) is no frame MAVLink defines: its
x, y have no known scale, and :func:`xy_kind`, :func:`xy_scale`, :func:`xy_to_int` and
:func:`xy_from_int` raise :class:`UnknownFrameError` for it. :func:`is_global` and
:func:`is_local` answer False for it (it is neither), never raise.

The deg/m functions convert a number whose frame the caller already knows; the ``xy_``
ones take the frame. Encoding rounds to the nearest integer (the vehicle's reading of
MISSION_ITEM floats) or truncates toward zero (what MAVProxy and QGroundControl do on
upload: files written for them read back the same). Neither checks the int32 range:
:func:`~asr_autopilot.mission.items.check_item` refuses an item beyond it.

Only the mission and command paths use this; telemetry's scaled integers
(GLOBAL_POSITION_INT, GPS_RAW_INT, HOME_POSITION) are converted in ``io/``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from types import MappingProxyType

from asr_autopilot.errors import AsrError, FormatError
from asr_autopilot.mavlink_numbers import MavFrame


class XyKind(enum.Enum):
    """What x and y hold in a frame."""

    GLOBAL = "global"
    """Latitude, longitude: degrees * 1e7."""
    LOCAL = "local"
    """Positions on the frame's axes: metres * 1e4."""
    PARAMS = "params"
    """param5, param6 unscaled (MAV_FRAME_MISSION)."""


#: x, y integer units per degree of latitude / longitude in a global frame (degE7).
E7_PER_DEG = 1e7
#: Degrees per x, y integer unit in a global frame (1 / E7_PER_DEG, what decoding multiplies by).
DEG_PER_E7 = 1e-7
#: x, y integer units per metre in a local frame.
E4_PER_M = 1e4
#: Metres per x, y integer unit in a local frame (1 / E4_PER_M).
M_PER_E4 = 1e-4

#: Largest magnitude of a latitude in degE7 (90 deg).
LAT_LIMIT_E7 = 900_000_000
#: Largest magnitude of a longitude in degE7 (180 deg).
LON_LIMIT_E7 = 1_800_000_000

#: Every MAV_FRAME common.xml defines, and what its x, y hold.
FRAME_XY: Mapping[int, XyKind] = MappingProxyType(
    {
        MavFrame.GLOBAL: XyKind.GLOBAL,
        MavFrame.LOCAL_NED: XyKind.LOCAL,
        MavFrame.MISSION: XyKind.PARAMS,
        MavFrame.GLOBAL_RELATIVE_ALT: XyKind.GLOBAL,
        MavFrame.LOCAL_ENU: XyKind.LOCAL,
        MavFrame.GLOBAL_INT: XyKind.GLOBAL,
        MavFrame.GLOBAL_RELATIVE_ALT_INT: XyKind.GLOBAL,
        MavFrame.LOCAL_OFFSET_NED: XyKind.LOCAL,
        MavFrame.BODY_NED: XyKind.LOCAL,
        MavFrame.BODY_OFFSET_NED: XyKind.LOCAL,
        MavFrame.GLOBAL_TERRAIN_ALT: XyKind.GLOBAL,
        MavFrame.GLOBAL_TERRAIN_ALT_INT: XyKind.GLOBAL,
        MavFrame.BODY_FRD: XyKind.LOCAL,
        MavFrame.LOCAL_FRD: XyKind.LOCAL,
        MavFrame.LOCAL_FLU: XyKind.LOCAL,
    }
)
#: The frames whose x, y are latitude, longitude (degE7).
GLOBAL_FRAMES = frozenset(f for f, kind in FRAME_XY.items() if kind is XyKind.GLOBAL)
#: The frames whose x, y are metres * 1e4.
LOCAL_FRAMES = frozenset(f for f, kind in FRAME_XY.items() if kind is XyKind.LOCAL)

_SCALE = {XyKind.GLOBAL: E7_PER_DEG, XyKind.LOCAL: E4_PER_M, XyKind.PARAMS: 1.0}
_UNSCALE = {XyKind.GLOBAL: DEG_PER_E7, XyKind.LOCAL: M_PER_E4, XyKind.PARAMS: 1.0}
_UNIT = {XyKind.GLOBAL: "deg", XyKind.LOCAL: "m", XyKind.PARAMS: ""}


class UnknownFrameError(AsrError, ValueError):
    """A frame number MAVLink does not define: nothing says how its x, y are scaled."""

    def __init__(self, frame: int) -> None:
        self.frame = frame
        super().__init__(
            f"MAV_FRAME {frame} is not a frame MAVLink defines: its x, y have no known scale"
        )


def xy_kind(frame: int) -> XyKind:
    """What x, y hold in ``frame`` (raises :class:`UnknownFrameError`)."""
    kind = FRAME_XY.get(frame)
    if kind is None:
        raise UnknownFrameError(frame)
    return kind


def is_global(frame: float) -> bool:
    """x, y are latitude, longitude (degE7) in ``frame``; False for an unknown frame."""
    return frame in GLOBAL_FRAMES


def is_local(frame: float) -> bool:
    """x, y are metres * 1e4 in ``frame``; False for an unknown frame."""
    return frame in LOCAL_FRAMES


def xy_scale(frame: int) -> float:
    """MISSION_ITEM_INT's x, y per unit of MISSION_ITEM's: 1e7 (global), 1e4 (local) or 1
    (MAV_FRAME_MISSION); raises :class:`UnknownFrameError`."""
    return _SCALE[xy_kind(frame)]


def xy_unit(frame: int) -> str:
    """The unit of x, y once decoded: "deg", "m", or "" (MISSION); raises UnknownFrameError."""
    return _UNIT[xy_kind(frame)]


def deg_to_e7(deg: float) -> int:
    """Latitude or longitude in degrees as degE7, to the nearest integer."""
    return _nearest(deg * E7_PER_DEG, deg)


def e7_to_deg(e7: float) -> float:
    """degE7 as degrees."""
    return e7 * DEG_PER_E7


def m_to_e4(m: float) -> int:
    """A local position in metres as metres * 1e4, to the nearest integer."""
    return _nearest(m * E4_PER_M, m)


def e4_to_m(e4: float) -> float:
    """Metres * 1e4 as metres."""
    return e4 * M_PER_E4


def xy_to_int(value: float, frame: int) -> int:
    """x or y as MISSION_ITEM / COMMAND_LONG carry it (deg, m, or a param) -> the int32
    field's integer in ``frame``, to the nearest (raises UnknownFrameError, and FormatError,
    a ValueError, for a value that is not finite once scaled)."""
    return _nearest(value * xy_scale(frame), value)


def xy_to_int_truncated(value: float, frame: int) -> int:
    """As :func:`xy_to_int`, but truncated toward zero after a double multiply, as MAVProxy
    (``int(wp.x*1.0e7)``) and QGroundControl (``param5() * 1e7`` into an int32) do."""
    scaled = value * xy_scale(frame)
    if not math.isfinite(scaled):
        raise FormatError(f"{value!r} is not a finite number")
    return int(scaled)


def xy_from_int(number: float, frame: int) -> float:
    """The int32 field's x or y in ``frame`` as deg, m or the param itself (raises
    UnknownFrameError)."""
    return number * _UNSCALE[xy_kind(frame)]


def _nearest(scaled: float, value: float) -> int:
    if not math.isfinite(scaled):
        raise FormatError(f"{value!r} is not a finite number")
    return round(scaled)
