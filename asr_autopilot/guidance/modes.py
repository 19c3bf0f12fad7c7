"""Modes as rooms: one class per mode, each with ``start`` and ``target``.

A mode's reference starts when the vehicle starts flying it (selected and armed), not
when it is selected: HOLD holds the pose of the step it starts at, TRACK starts its
trajectory there, GUIDED and RTL go from where the robot is, MISSION flies on from its
current item. :class:`ModeTable` maps every :class:`Mode` to its room, so the node
looks the mode up instead of climbing a ladder of ``if`` s.

STANDBY and MANUAL steer to nothing (:class:`NoTarget`): STANDBY's jets are neutral,
MANUAL's wrench is the pilot's joystick, which goes to the jets without a reference
(:mod:`asr_autopilot.node.manual`). They are in the table all the same, so that every
mode has a room and none is forgotten.

HOLD keeps the pose it was entered with: every row of the window is that position and
heading at rest. TRACK follows one of the paper's trajectories (eqs. 14-17 cases of
Section IV), about home. GUIDED goes to the point of the last "go here", RTL to home
(the origin), each at the cruise speed, then holds there. MISSION flies the mission in
force with a :class:`MissionRunner`, the items taken from the node's store through
:class:`MissionSource`. Pure: vehicle time in, arrays out.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Protocol

import numpy as np
import numpy.typing as npt

from asr_autopilot.estimation import NavState
from asr_autopilot.guidance.mission_runner import Event, MissionRunner, MissionSettings, ned_of
from asr_autopilot.guidance.scenarios import make_scenario
from asr_autopilot.guidance.settings import GuidanceSettings, TrackSettings
from asr_autopilot.guidance.targets import Target, TargetReport, crabbed, hold_target, report
from asr_autopilot.guidance.trajectory import Path, ReferenceTrajectory
from asr_autopilot.mission.commands import MissionCommandT
from asr_autopilot.safety.supervisor import Mode

FloatArray = npt.NDArray[np.float64]

#: A point to go to closer than this is held where the robot is, m.
GOTO_MIN_M = 0.05


@dataclass
class ModeContext:
    """What every mode reads when it starts or steers: shared, so that a PARAM_SET
    (:meth:`reconfigure`) reaches them all at once."""

    guidance: GuidanceSettings
    track: TrackSettings
    dt_s: float
    """The control period T, s."""
    horizon: int
    """Rows of the reference window (the MPC's Np)."""

    def reconfigure(self, guidance: GuidanceSettings, track: TrackSettings, horizon: int) -> None:
        """New settings; a running TRACK keeps its trajectory until it is started again."""
        self.guidance, self.track, self.horizon = guidance, track, horizon


class ModeRoom(Protocol):
    """One mode's reference source."""

    @property
    def restart_due(self) -> bool:
        """The mode must start again at its next step although it is flown already."""

    def start(self, t_s: float, nav: NavState) -> None:
        """The vehicle starts flying the mode at vehicle time ``t_s``, at ``nav``."""

    def target(self, t_s: float, nav: NavState) -> Target | None:
        """The reference at ``t_s`` (None: nothing to follow, the jets go neutral)."""


def follow(
    context: ModeContext, trajectory: ReferenceTrajectory, t_s: float, nav: NavState
) -> Target:
    """The window of ``trajectory`` at ``t_s``, crabbed into the current; its report (the
    nearest point of the path) is computed when asked for."""
    drift = nav.drift_m_s()
    window = crabbed(trajectory.window(t_s, context.dt_s, context.horizon), drift)

    def make_report() -> TargetReport:
        now = crabbed(trajectory.at(t_s)[None, :], drift)[0]
        projection = trajectory.path.nearest(nav.north_m, nav.east_m)
        return report(now, projection.cross_track_m, nav)

    return Target(window, make_report, trajectory.path)


class NoTarget:
    """STANDBY and MANUAL: nothing to steer to (MANUAL's wrench is the joystick's)."""

    restart_due = False

    def start(self, t_s: float, nav: NavState) -> None:
        """Nothing to start."""

    def target(self, t_s: float, nav: NavState) -> Target | None:
        """Always None."""
        return None


class HoldMode:
    """HOLD: the pose the mode was started at, at rest."""

    restart_due = False

    def __init__(self, context: ModeContext) -> None:
        self.context = context
        self.pose: FloatArray | None = None
        """[north_m, east_m, yaw_rad, 0, 0] held (None: not started)."""

    def start(self, t_s: float, nav: NavState) -> None:
        """Hold the pose of ``nav`` from now on."""
        self.pose = np.array([nav.north_m, nav.east_m, nav.yaw_rad, 0.0, 0.0])

    def target(self, t_s: float, nav: NavState) -> Target:
        """The held pose (the pose of ``nav`` if the mode was never started)."""
        if self.pose is None:
            self.start(t_s, nav)
        assert self.pose is not None
        return hold_target(self.pose, self.context.horizon, nav)


class TrackMode:
    """TRACK: the configured trajectory of the paper, its time starting at ``start``."""

    restart_due = False

    def __init__(self, context: ModeContext) -> None:
        self.context = context
        self.trajectory: ReferenceTrajectory | None = None

    def start(self, t_s: float, nav: NavState) -> None:
        """Start the configured trajectory at vehicle time ``t_s``."""
        c = self.context
        scenario = make_scenario(
            c.track.path, c.guidance.cruise_speed_m_s, c.guidance.corner_radius_m
        )
        base = scenario.trajectory
        self.trajectory = ReferenceTrajectory(base.path, base.speed_m_s, start_time_s=t_s)

    def target(self, t_s: float, nav: NavState) -> Target | None:
        """The trajectory's window (None: never started)."""
        if self.trajectory is None:
            return None
        return follow(self.context, self.trajectory, t_s, nav)


class GoToMode:
    """A straight line from where the robot is to a point at the cruise speed, then a
    hold there with zero speed. A point closer than :data:`GOTO_MIN_M` is held where
    the robot is. The point is :meth:`goal`'s, read when the mode starts."""

    restart_due = False

    def __init__(self, context: ModeContext) -> None:
        self.context = context
        self.trajectory: ReferenceTrajectory | None = None
        self.hold = HoldMode(context)
        """Where the robot is held when the point is too close to go to."""

    def goal(self, nav: NavState) -> tuple[float, float]:
        """The point (north_m, east_m about home) to go to from ``nav``."""
        raise NotImplementedError

    def start(self, t_s: float, nav: NavState) -> None:
        """Go from ``nav`` towards :meth:`goal` from ``t_s`` on."""
        north_m, east_m = self.goal(nav)
        start = (nav.north_m, nav.east_m)
        if math.hypot(north_m - start[0], east_m - start[1]) < GOTO_MIN_M:
            self.trajectory = None
            self.hold.start(t_s, nav)
            return
        path = Path.line(start, (north_m, east_m))
        speed = self.context.guidance.cruise_speed_m_s
        self.trajectory = ReferenceTrajectory(path, speed, start_time_s=t_s)

    def target(self, t_s: float, nav: NavState) -> Target:
        """The line's window, or the hold when there is no line to fly."""
        if self.trajectory is None:
            return self.hold.target(t_s, nav)
        return follow(self.context, self.trajectory, t_s, nav)


class GuidedMode(GoToMode):
    """GUIDED: to the point of the last "go here" (where the robot is, if none yet).
    A new point restarts the mode at its next step (:attr:`restart_due`)."""

    def __init__(self, context: ModeContext) -> None:
        super().__init__(context)
        self.point: tuple[float, float] | None = None
        """The last "go here" (north_m, east_m about home); None: none yet."""
        self._new_point = False

    @property
    def restart_due(self) -> bool:  # type: ignore[override]
        """A new point was given since the mode last started."""
        return self._new_point

    def go_to(self, north_m: float, east_m: float) -> None:
        """A new point: flown from where the robot is at the next GUIDED step."""
        self.point = (north_m, east_m)
        self._new_point = True

    def goal(self, nav: NavState) -> tuple[float, float]:
        """The last point given, or where ``nav`` is."""
        return self.point if self.point is not None else (nav.north_m, nav.east_m)

    def start(self, t_s: float, nav: NavState) -> None:
        """Go to the last point given from ``t_s`` on."""
        super().start(t_s, nav)
        self._new_point = False


class ReturnMode(GoToMode):
    """RTL: back to home, the origin of the local frame."""

    def goal(self, nav: NavState) -> tuple[float, float]:
        """Home: (0, 0)."""
        return (0.0, 0.0)


class MissionSource(Protocol):
    """What MISSION needs of the node's mission store (the items live there, with the
    mission protocol that uploads them; the events go back there as MAVLink)."""

    @property
    def commands(self) -> Sequence[MissionCommandT]:
        """The mission in force, one typed command per item."""

    @property
    def current(self) -> int:
        """The current item, where a new run starts."""

    def flying_from(self, current: int, total: int) -> None:
        """A new run starts at item ``current`` of ``total``."""

    def flown(self, events: Sequence[Event], t_s: float) -> None:
        """The events of the step at ``t_s`` (reached, current changed, ended)."""


@dataclass(frozen=True)
class MissionReference:
    """What MISSION follows this step, before the current is allowed for."""

    window: FloatArray
    now: FloatArray
    cross_track_m: float
    path: Path | None = None
    """The whole path of the leg being flown."""


class MissionMode:
    """MISSION: the mission in force, flown from its current item by a
    :class:`MissionRunner` built at the first step after :meth:`start` or
    :meth:`restart`, about the home known then."""

    restart_due = False

    def __init__(
        self,
        context: ModeContext,
        source: MissionSource,
        home: Callable[[], tuple[float, float] | None],
        settings: MissionSettings,
    ) -> None:
        self.context = context
        self.source = source
        self.home = home
        """Home's (lat_deg, lon_deg), None until it is known."""
        self.settings = settings
        self.runner: MissionRunner | None = None
        """The run in progress (None: a new one starts at the next step)."""

    @property
    def ended(self) -> bool:
        """The run in progress has flown the whole mission."""
        return self.runner is not None and self.runner.ended

    def restart(self) -> None:
        """A new run from the current item at the next step."""
        self.runner = None

    def start(self, t_s: float, nav: NavState) -> None:
        """MISSION (re)starts from the current item at the next step."""
        self.restart()

    def target(self, t_s: float, nav: NavState) -> Target | None:
        """MISSION's target this step, crabbed like TRACK's (None: no home yet, or no
        mission in force)."""
        home = self.home()
        if home is None:
            return None
        ref = self.reference(t_s, nav, home)
        if ref is None:
            return None
        drift = nav.drift_m_s()
        now = crabbed(ref.now[None, :], drift)[0]
        made = report(now, ref.cross_track_m, nav)
        return Target(crabbed(ref.window, drift), lambda: made, ref.path)

    def reference(
        self, t_s: float, nav: NavState, home: tuple[float, float]
    ) -> MissionReference | None:
        """MISSION's reference this step about ``home`` (None: no mission in force)."""
        commands = self.source.commands
        if not commands:
            return None
        if self.runner is None:
            current = self.source.current
            self.source.flying_from(current, len(commands))
            guidance = self.context.guidance
            self.runner = MissionRunner(
                commands=list(commands),
                to_ned=ned_of(*home),
                settings=self.settings,
                cruise_speed_m_s=guidance.cruise_speed_m_s,
                corner_radius_m=guidance.corner_radius_m,
                dt_s=self.context.dt_s,
                horizon=self.context.horizon,
                current=current,
            )
        runner = self.runner
        window, events = runner.step(t_s, nav.north_m, nav.east_m, nav.yaw_rad)
        self.source.flown(events, t_s)
        now, cross = runner.reference_now(t_s, nav.north_m, nav.east_m, nav.yaw_rad)
        return MissionReference(window, now, cross, runner.path)


class ModeTable(Mapping[Mode, ModeRoom]):
    """Every mode's room, keyed by :class:`Mode`; GUIDED's and MISSION's by name too,
    for what only they are told (a "go here", a restart from the mission store)."""

    def __init__(
        self,
        context: ModeContext,
        mission_source: MissionSource,
        home: Callable[[], tuple[float, float] | None],
        mission_settings: MissionSettings,
    ) -> None:
        self.context = context
        self.guided = GuidedMode(context)
        self.mission = MissionMode(context, mission_source, home, mission_settings)
        nothing = NoTarget()
        self._rooms: Mapping[Mode, ModeRoom] = MappingProxyType(
            {
                Mode.STANDBY: nothing,
                Mode.MANUAL: nothing,
                Mode.HOLD: HoldMode(context),
                Mode.TRACK: TrackMode(context),
                Mode.GUIDED: self.guided,
                Mode.RTL: ReturnMode(context),
                Mode.MISSION: self.mission,
            }
        )

    def __getitem__(self, mode: Mode) -> ModeRoom:
        return self._rooms[mode]

    def __iter__(self) -> Iterator[Mode]:
        return iter(self._rooms)

    def __len__(self) -> int:
        return len(self._rooms)
