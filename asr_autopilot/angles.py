"""Angle wrapping: the one scalar implementation every module uses."""

from __future__ import annotations

import math

_TWO_PI = 2.0 * math.pi


def wrap_pi(angle_rad: float) -> float:
    """``angle_rad`` wrapped to [-pi, pi) (plain floats: cheap on the hot paths)."""
    wrapped = (angle_rad + math.pi) % _TWO_PI - math.pi
    # % can round up to exactly 2 pi (e.g. for -1e-17); keep the interval half-open.
    return wrapped - _TWO_PI if wrapped >= math.pi else wrapped
