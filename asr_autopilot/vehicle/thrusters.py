"""The water jets as the vehicle file describes them, and their effectiveness L (eq. 7).

Shared by the allocator (:mod:`asr_autopilot.control.allocation`) and the SITL plant, so
the two cannot disagree on the geometry.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from asr_autopilot.errors import DimensionError
from asr_autopilot.schema import param

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, kw_only=True)
class ThrusterSpec:
    """One water-jet thruster: where it sits, where it pushes, how hard, which channel."""

    name: str = param(unit="-", doc="label used in logs and telemetry")
    channel: int = param(unit="-", doc="RC_CHANNELS_OVERRIDE channel (1-based)", lo=1, hi=18)
    x_m: float = param(unit="m", doc="position forward of the centre", lo=-1.0, hi=1.0)
    y_m: float = param(unit="m", doc="position to starboard of the centre", lo=-1.0, hi=1.0)
    angle_deg: float = param(
        0.0,
        unit="deg",
        doc="thrust direction from forward, clockwise positive",
        lo=-180.0,
        hi=180.0,
    )
    max_forward_n: float = param(
        unit="N", doc="largest thrust along the jet direction", lo=0.0, lo_open=True, hi=100.0
    )
    max_reverse_n: float = param(
        unit="N", doc="largest thrust against the jet direction (magnitude)", lo=0.0, hi=100.0
    )
    reversed: bool = param(
        False, unit="-", doc="PWM below neutral pushes forward (wiring or propeller handedness)"
    )


def effectiveness_matrix(thrusters: Sequence[ThrusterSpec]) -> FloatArray:
    """L of eq. 7: column i maps jet i's thrust (N) to [F_u (N), F_r (N m)].

    A jet at (x, y) pushing along angle a gives F_x = cos a, F_y = sin a per newton and
    a yaw moment about the down axis N = x F_y - y F_x. Sway (F_y) is outside the
    3-DOF model (the paper neglects it), so it does not appear in L.
    """
    cols = []
    for t in thrusters:
        a = np.deg2rad(t.angle_deg)
        cols.append([np.cos(a), t.x_m * np.sin(a) - t.y_m * np.cos(a)])
    L: FloatArray = np.array(cols, dtype=np.float64).T
    return L


def checked_effectiveness(thrusters: Sequence[ThrusterSpec]) -> FloatArray:
    """L of :func:`effectiveness_matrix`, refusing (DimensionError) a set of jets that
    cannot produce both a surge force and a yaw moment (rank of L below 2)."""
    if not thrusters:
        raise DimensionError("at least one thruster is needed")
    L = effectiveness_matrix(thrusters)
    if np.linalg.matrix_rank(L) < 2:
        raise DimensionError("thruster geometry cannot produce both surge force and yaw moment")
    return L
