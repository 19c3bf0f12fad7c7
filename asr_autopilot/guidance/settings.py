"""Guidance's settings: how a path becomes the reference window, and which built-in
trajectory mode TRACK flies (the controller file's ``[guidance]``, the autopilot file's
``[track]``)."""

from __future__ import annotations

from dataclasses import dataclass

from asr_autopilot.guidance.scenarios import SCENARIO_NAMES
from asr_autopilot.schema import param


@dataclass(frozen=True)
class GuidanceSettings:
    """How a path becomes the reference window."""

    cruise_speed_m_s: float = param(
        0.25,
        unit="m/s",
        doc="speed of the reference point along the path",
        lo=0.0,
        lo_open=True,
        hi=5.0,
    )
    corner_radius_m: float = param(
        0.0,
        unit="m",
        doc="fillet radius at polyline corners (0 = sharp corners)",
        lo=0.0,
        hi=100.0,
    )


@dataclass(frozen=True)
class TrackSettings:
    """The built-in trajectory of mode TRACK (parameter TRK_PATH)."""

    path: str = param(
        "line-y3",
        unit="-",
        doc="which of the paper's trajectories TRACK follows, about home",
        choices=SCENARIO_NAMES,
    )
