"""Modes -> the MPC's reference window, and what NAV_CONTROLLER_OUTPUT reports.

HOLD keeps the pose it was entered with: every row of the window is that position and
heading at rest. TRACK follows one of the paper's trajectories (eqs. 14-17 cases of
Section IV), about home, its reference point starting when TRACK starts. MISSION
follows the trajectory the mission layer hands in (:meth:`Guidance.start_mission`).
Pure: vehicle time in, arrays out.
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
from asr_autopilot.guidance.scenarios import make_scenario
from asr_autopilot.guidance.settings import GuidanceSettings, TrackSettings
from asr_autopilot.guidance.trajectory import Path, ReferenceTrajectory
from asr_autopilot.safety.supervisor import Mode

FloatArray = npt.NDArray[np.float64]

#: A point to go to closer than this is held where the robot is, m.
GOTO_MIN_M = 0.05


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


class Guidance:
    """The reference source of each mode."""

    def __init__(
        self, guidance: GuidanceSettings, track: TrackSettings, dt_s: float, horizon: int
    ) -> None:
        self.guidance = guidance
        self.track_settings = track
        self.dt_s = dt_s
        self.horizon = horizon
        self._hold: FloatArray | None = None
        self._track: ReferenceTrajectory | None = None
        self._mission: ReferenceTrajectory | None = None
        self._goto: ReferenceTrajectory | None = None

    def reconfigure(self, guidance: GuidanceSettings, track: TrackSettings, horizon: int) -> None:
        """New settings; a running TRACK keeps its trajectory until it is started again."""
        self.guidance, self.track_settings, self.horizon = guidance, track, horizon

    def start_hold(self, nav: NavState) -> None:
        """Hold the pose of ``nav`` from now on."""
        self._hold = np.array([nav.north_m, nav.east_m, nav.yaw_rad, 0.0, 0.0])

    def start_track(self, t_s: float) -> None:
        """Start the configured trajectory at vehicle time ``t_s``."""
        scenario = make_scenario(
            self.track_settings.path,
            self.guidance.cruise_speed_m_s,
            self.guidance.corner_radius_m,
        )
        base = scenario.trajectory
        self._track = ReferenceTrajectory(base.path, base.speed_m_s, start_time_s=t_s)

    def start_goto(self, nav: NavState, t_s: float, north_m: float, east_m: float) -> None:
        """From where ``nav`` is to (north_m, east_m) at the cruise speed from ``t_s``,
        then hold there with zero speed (GUIDED's "go here", RTL's home). A point closer
        than :data:`GOTO_MIN_M` is held where the robot is."""
        start = (nav.north_m, nav.east_m)
        if math.hypot(north_m - start[0], east_m - start[1]) < GOTO_MIN_M:
            self._goto = None
            self.start_hold(nav)
            return
        path = Path.line(start, (north_m, east_m))
        self._goto = ReferenceTrajectory(path, self.guidance.cruise_speed_m_s, start_time_s=t_s)

    def start_mission(self, trajectory: ReferenceTrajectory | None) -> None:
        """The trajectory MISSION follows (None: no mission)."""
        self._mission = trajectory

    def target(self, mode: Mode, t_s: float, nav: NavState) -> Target | None:
        """The reference of ``mode`` at ``t_s`` (None: nothing to follow)."""
        going = mode in (Mode.GUIDED, Mode.RTL)
        if mode is Mode.HOLD or (going and self._goto is None):
            if self._hold is None:
                self.start_hold(nav)
            assert self._hold is not None
            return self._hold_target(self._hold, nav)
        trajectories = {Mode.TRACK: self._track, Mode.MISSION: self._mission}
        trajectory = self._goto if going else trajectories.get(mode)
        if trajectory is None:
            return None
        drift = nav.drift_m_s()
        window = crabbed(trajectory.window(t_s, self.dt_s, self.horizon), drift)

        def report() -> TargetReport:
            now = crabbed(trajectory.at(t_s)[None, :], drift)[0]
            projection = trajectory.path.nearest(nav.north_m, nav.east_m)
            return _report(now, projection.cross_track_m, nav)

        return Target(window, report, trajectory.path)

    def _hold_target(self, hold: FloatArray, nav: NavState) -> Target:
        window = np.tile(hold, (self.horizon, 1))
        dn, de = nav.north_m - hold[0], nav.east_m - hold[1]
        # Across the held heading, positive to starboard, as for a path.
        cross = -math.sin(hold[2]) * dn + math.cos(hold[2]) * de
        return _target(window, hold.copy(), cross, nav)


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


def _target(window: FloatArray, now: FloatArray, cross_track_m: float, nav: NavState) -> Target:
    """A target whose report is known already (cheap to compute: no path search)."""
    report = _report(now, cross_track_m, nav)
    return Target(window, lambda: report)


def _report(now: FloatArray, cross_track_m: float, nav: NavState) -> TargetReport:
    dn, de = float(now[0]) - nav.north_m, float(now[1]) - nav.east_m
    return TargetReport(
        now=now,
        cross_track_m=cross_track_m,
        distance_m=math.hypot(dn, de),
        bearing_rad=wrap_pi(math.atan2(de, dn)),
    )
