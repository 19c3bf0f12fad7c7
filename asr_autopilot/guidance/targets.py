"""The MPC's reference window of a step, and what NAV_CONTROLLER_OUTPUT reports.

:class:`Target` is what every mode (:mod:`asr_autopilot.guidance.modes`) hands the
controller; :func:`crabbed` flies a path's rows in a current; :func:`hold_target` is a
pose held at rest. Pure: arrays in, arrays out.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import numpy.typing as npt

from asr_autopilot.angles import wrap_pi
from asr_autopilot.estimation import NavState
from asr_autopilot.guidance.trajectory import Path

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TargetReport:
    """Where the robot is against its reference: what NAV_CONTROLLER_OUTPUT reports."""

    now: FloatArray
    """The reference state at this instant, shape (5,)."""
    cross_track_m: float
    """Signed distance from the path (positive: the robot is to starboard of it), m."""
    distance_m: float
    """Distance from the robot to the reference point, m."""
    bearing_rad: float
    """Bearing from the robot to the reference point, rad from north."""


@dataclass(frozen=True)
class Target:
    """The reference for one control step.

    Only :attr:`window` is needed for the command; the rest (the point of the path
    nearest to the robot costs more than the window) is computed on first use, which is
    the telemetry's, after the step's command has gone out.
    """

    window: FloatArray
    """eta_ref(k+1..k+Np), shape (Np, 5): north, east, heading (unwrapped), u, r."""
    make_report: Callable[[], TargetReport] = field(repr=False, compare=False)
    """Computes :attr:`report` for this step's estimate and instant."""
    path: Path | None = field(default=None, repr=False, compare=False)
    """The whole path the window is taken from (None: holding a pose)."""

    @cached_property
    def report(self) -> TargetReport:
        """The reference point and the errors against it (computed once)."""
        return self.make_report()

    @property
    def now(self) -> FloatArray:
        """The reference state at this instant, shape (5,)."""
        return self.report.now

    @property
    def cross_track_m(self) -> float:
        """Signed distance from the path (positive: the robot is to starboard of it), m."""
        return self.report.cross_track_m

    @property
    def distance_m(self) -> float:
        """Distance from the robot to the reference point, m."""
        return self.report.distance_m

    @property
    def bearing_rad(self) -> float:
        """Bearing from the robot to the reference point, rad from north."""
        return self.report.bearing_rad


def crabbed(rows: FloatArray, drift_m_s: FloatArray) -> FloatArray:
    """Reference rows flown in a current: the heading and the speed through the water
    that make the ground velocity the path's (an offset-free reference).

    A row moving at ground speed V along heading theta needs the water-relative
    velocity w = V [cos theta, sin theta] - drift: surge |w| at heading atan2(w_e, w_n),
    the crab angle into the current. Rows at rest, or slower than the drift (which no
    heading can make good), are left as they are.
    """
    out: FloatArray = np.array(rows, dtype=np.float64)
    d_n, d_e = float(drift_m_s[0]), float(drift_m_s[1])
    if d_n == 0.0 and d_e == 0.0:
        return out
    theta, speed = rows[:, 2], rows[:, 3]
    w_n = speed * np.cos(theta) - d_n
    w_e = speed * np.sin(theta) - d_e
    ok = speed > math.hypot(d_n, d_e)
    crab = np.arctan2(w_e, w_n) - theta
    crab = (crab + math.pi) % (2.0 * math.pi) - math.pi
    out[:, 2] = np.where(ok, theta + crab, theta)
    out[:, 3] = np.where(ok, np.hypot(w_n, w_e), speed)
    return out


def hold_target(hold: FloatArray, horizon: int, nav: NavState) -> Target:
    """The pose ``hold`` [north_m, east_m, yaw_rad, 0, 0] held at rest over ``horizon``
    rows; its report is known at once (no path to search)."""
    window = np.tile(hold, (horizon, 1))
    dn, de = nav.north_m - hold[0], nav.east_m - hold[1]
    # Across the held heading, positive to starboard, as for a path.
    cross = -math.sin(hold[2]) * dn + math.cos(hold[2]) * de
    made = report(hold.copy(), cross, nav)
    return Target(window, lambda: made)


def report(now: FloatArray, cross_track_m: float, nav: NavState) -> TargetReport:
    """The report of reference state ``now`` for the robot at ``nav``."""
    dn, de = float(now[0]) - nav.north_m, float(now[1]) - nav.east_m
    return TargetReport(
        now=now,
        cross_track_m=cross_track_m,
        distance_m=math.hypot(dn, de),
        bearing_rad=wrap_pi(math.atan2(de, dn)),
    )
