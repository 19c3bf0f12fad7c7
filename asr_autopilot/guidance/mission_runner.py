"""Guidance from a mission: the MPC's reference window, item by item, on vehicle time.

:class:`MissionRunner` walks the mission in force from its current item and gives, each
control step, the reference window eta_ref(k+1..k+Np) and what happened (an item
reached, the current item changed, the mission ended). Pure: it takes the vehicle time
and the estimated position, never a clock. It flies the typed commands of
:mod:`asr_autopilot.mission.commands` (SI units, converted once from the wire items when
the mission is put in force), and places global positions about home with ``to_ned``:
it never sees a MAVLink frame, command number, param or scaled integer.

Behaviour (what a user can rely on):

* **Legs.** From where the robot is, the runner looks ahead through the items as they
  will run (following DO_JUMPs with their remaining counts) and joins every waypoint it
  passes without stopping into one polyline, its corners filleted at
  ``corner_radius_m`` (heading along the segments, turning on the fillet). The leg ends
  at the first waypoint with a hold time, a loiter, the home of a return to launch, a
  delay, a speed change or the last item; the reference stops there, at rest, and holds
  that point and heading.
* **Speed.** The reference moves along the leg at the cruise speed (``cruise_speed_m_s``,
  changed by DO_CHANGE_SPEED when the mission reaches it).
* **Reached.** A waypoint is reached when the robot is within its acceptance radius
  (``acceptance_radius_m`` when it gives none), or, for one the leg passes through,
  when the robot's nearest point on the leg is beyond it (a filleted corner does not
  pass through the waypoint itself). A hold or loiter starts once it is reached; a
  delay holds where the robot is.
* **Falling behind, pushed off.** The reference never runs more than ``lead_m`` ahead of
  the robot's nearest point on the leg: a robot held back by a current or pushed off the
  path finds the reference waiting near it (the cross-track error then brings it back to
  the path), instead of a reference far ahead that it would cut across to.
* **The end.** After the last item, or at the home of a return to launch, the runner
  reports the end and holds the last point.
* **Home item.** With ``home_item = "auto"`` an item 0 that is a waypoint whose altitude
  is above mean sea level (``GlobalPosition.alt_is_amsl``: an absolute-altitude global
  frame) is the home position an ArduPilot-style ground station uploads (MAVProxy,
  QGroundControl for ArduPilot) and is not flown; "always" and "never" decide it
  outright. Depth is carried but not flown: the MPC is planar.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from asr_autopilot.errors import UsageError
from asr_autopilot.geodesy import geodetic_to_ned
from asr_autopilot.guidance.trajectory import Path, ReferenceTrajectory, TrajectoryError
from asr_autopilot.mission.commands import (
    ChangeSpeed,
    Delay,
    GlobalPosition,
    Jump,
    LoiterTime,
    MissionCommandT,
    Position,
    ReturnToLaunch,
    Speed,
    Waypoint,
)
from asr_autopilot.schema import param

FloatArray = npt.NDArray[np.float64]

#: Most waypoints joined into one leg (the rest follow in the next leg).
MAX_LEG_POINTS = 32


@dataclass(frozen=True)
class MissionSettings:
    """How missions are flown."""

    acceptance_radius_m: float = param(
        0.3,
        unit="m",
        doc="waypoint acceptance radius when the item's param2 is 0 or NaN",
        lo=0.01,
        hi=100.0,
    )
    lead_m: float = param(
        1.0,
        unit="m",
        doc="farthest the reference runs ahead of the robot along the leg",
        lo=0.05,
        hi=100.0,
    )
    home_item: str = param(
        "auto",
        unit="-",
        doc="item 0 is the home position (ArduPilot style): auto (when it is a waypoint in an "
        "absolute-altitude global frame), always, never",
        choices=("auto", "always", "never"),
    )
    max_distance_m: float = param(
        0.0,
        unit="m",
        doc="farthest from home a mission item's point may lie; an upload with one at or "
        "beyond it is refused (0 = the geofence radius in force, FS_FENCE_R; with that "
        "0 too, no limit)",
        lo=0.0,
        hi=100000.0,
    )


class EventKind(enum.Enum):
    REACHED = "reached"
    """A NAV item was reached (MISSION_ITEM_REACHED)."""
    CURRENT = "current"
    """The current item changed (MISSION_CURRENT)."""
    ENDED = "ended"
    """The mission is over (a STATUSTEXT)."""


@dataclass(frozen=True)
class Event:
    kind: EventKind
    seq: int


@dataclass
class _Leg:
    trajectory: ReferenceTrajectory
    targets: list[tuple[int, float]]
    """(seq, arc length of its waypoint on the leg) of the waypoints still ahead."""
    stop_seq: int
    s_m: float = 0.0
    """The robot's progress along the leg: its nearest point, searched near the last."""


@dataclass
class _Hold:
    point: FloatArray
    """[north, east, heading] held."""
    until_s: float
    then_seq: int | None
    """Item to go on with when the hold ends (None: the mission is over)."""


@dataclass
class MissionRunner:
    """The mission being flown; :meth:`step` once per control step."""

    commands: list[MissionCommandT]
    """The mission, one command per item: ``commands[seq].seq == seq``."""
    to_ned: Callable[[GlobalPosition], tuple[float, float]]
    """(north_m, east_m) about home of a global position (see :func:`ned_of`)."""
    settings: MissionSettings
    cruise_speed_m_s: float
    corner_radius_m: float
    dt_s: float
    horizon: int
    current: int = 0
    speed_m_s: float = 0.0
    jumps_left: dict[int, int] = field(default_factory=dict)
    ended: bool = False
    _leg: _Leg | None = None
    _hold: _Hold | None = None
    _last_point: FloatArray | None = None

    def __post_init__(self) -> None:
        self.speed_m_s = self.cruise_speed_m_s
        self.jumps_left = {c.seq: c.repeats for c in self.commands if isinstance(c, Jump)}
        self.current = max(self.current, 1 if self.skips_home_item() else 0)

    def skips_home_item(self) -> bool:
        """Item 0 is the uploaded home, not a waypoint (see the module notes)."""
        return skips_home_item(self.commands, self.settings)

    # --------------------------------------------------------------- stepping
    def step(
        self, t_s: float, north_m: float, east_m: float, heading_rad: float
    ) -> tuple[FloatArray, list[Event]]:
        """(reference window (Np, 5), events) at vehicle time ``t_s``."""
        events: list[Event] = []
        # DO items, reached waypoints and ended holds take no time: run them all now
        # (bounded: a DO_JUMP loop of DO items only goes on next step).
        for _ in range(2 * len(self.commands) + 4):
            if self._hold is not None:
                then = self._hold.then_seq
                if then is None or t_s < self._hold.until_s:
                    break
                self._hold = None
                self._set_current(then, events)
            elif self._leg is not None:
                self._follow(t_s, north_m, east_m, events)
                if self._leg is not None:
                    break
            elif self.ended:
                break
            else:
                self._begin(t_s, north_m, east_m, heading_rad, events)
        if self._leg is not None:
            return self._leg.trajectory.window(t_s, self.dt_s, self.horizon), events
        point = self._hold.point if self._hold is not None else [north_m, east_m, heading_rad]
        return np.tile(np.array([*point, 0.0, 0.0]), (self.horizon, 1)), events

    @property
    def path(self) -> Path | None:
        """The path of the leg being flown (None: none, the mission has ended)."""
        return None if self._leg is None else self._leg.trajectory.path

    def reference_now(
        self, t_s: float, north_m: float, east_m: float, heading_rad: float
    ) -> tuple[FloatArray, float]:
        """(reference state at ``t_s`` (5,), signed cross-track error from the leg, m).

        Holding, the cross-track error is across the held heading (positive to starboard).
        """
        if self._leg is not None:
            leg = self._leg
            span = (leg.s_m - 1.0, leg.s_m + 1.0 + self.settings.lead_m)
            _, cross = _nearest_near(leg.trajectory.path, (north_m, east_m), *span)
            return leg.trajectory.at(t_s), cross
        here = np.array([north_m, east_m, heading_rad])
        point = self._hold.point if self._hold is not None else here
        dn, de = north_m - float(point[0]), east_m - float(point[1])
        cross = -math.sin(float(point[2])) * dn + math.cos(float(point[2])) * de
        return np.array([*point, 0.0, 0.0]), cross

    def _begin(
        self, t_s: float, north_m: float, east_m: float, heading_rad: float, events: list[Event]
    ) -> None:
        """Start the current item: a DO item acts at once, a NAV item starts a leg or hold."""
        if self.current >= len(self.commands):
            self._finish(t_s, north_m, east_m, heading_rad, events)
            return
        command = self.commands[self.current]
        if isinstance(command, ChangeSpeed):
            speed = command.speed_m_s
            if speed is Speed.CRUISE:
                self.speed_m_s = self.cruise_speed_m_s
            elif speed is not Speed.UNCHANGED:
                self.speed_m_s = speed
            self._set_current(self.current + 1, events)
        elif isinstance(command, Jump):
            left = self.jumps_left.get(command.seq, 0)
            if left > 0:
                self.jumps_left[command.seq] = left - 1
                self._set_current(command.target, events)
            else:
                self._set_current(self.current + 1, events)
        elif isinstance(command, Delay):
            here = np.array([north_m, east_m, heading_rad])
            self._hold = _Hold(here, t_s + command.delay_s, self.current + 1)
        else:
            self._start_leg(t_s, north_m, east_m, heading_rad)

    def _start_leg(self, t_s: float, north_m: float, east_m: float, heading_rad: float) -> None:
        points: list[tuple[float, float]] = [(north_m, east_m)]
        seqs: list[int] = []
        at: list[int] = []  # at[k]: index in points of waypoint seqs[k]
        for seq, point in self._look_ahead():
            if math.hypot(point[0] - points[-1][0], point[1] - points[-1][1]) > 1e-3:
                points.append(point)
            seqs.append(seq)
            at.append(len(points) - 1)
        cut = _reversal(points)
        if cut is not None:
            points = points[: cut + 1]
            seqs = [seq for seq, i in zip(seqs, at, strict=True) if i <= cut]
        stop_seq = seqs[-1]
        if len(points) < 2:  # already there: the leg is the hold at its end
            self._arrive(stop_seq, t_s, np.array([north_m, east_m, heading_rad]), [])
            return
        try:
            path = Path.polyline(points, self.corner_radius_m)
        except TrajectoryError:  # fillets that do not fit between close waypoints
            path = Path.polyline(points, 0.0)
        targets = []
        s_prev, prev = 0.0, points[0]
        for seq in seqs:  # in order along the leg: a leg may cross or close on itself
            point = self._point(seq)
            s_prev, _ = _nearest_near(path, point, s_prev, s_prev + math.dist(prev, point) + 1.0)
            prev = point
            targets.append((seq, s_prev))
        self._leg = _Leg(
            ReferenceTrajectory(path, self.speed_m_s, start_time_s=t_s), targets, stop_seq
        )

    def _look_ahead(self) -> list[tuple[int, tuple[float, float]]]:
        """The waypoints the next leg passes, to the first where it stops (seq, point)."""
        out: list[tuple[int, tuple[float, float]]] = []
        jumps = dict(self.jumps_left)
        seq = self.current
        while seq < len(self.commands) and len(out) < MAX_LEG_POINTS:
            command = self.commands[seq]
            if isinstance(command, Jump):
                if jumps.get(seq, 0) > 0:
                    jumps[seq] -= 1
                    seq = command.target
                    continue
                seq += 1
                continue
            if not isinstance(command, (Waypoint, LoiterTime, ReturnToLaunch)):
                break  # a speed change or a delay: the leg stops before them
            out.append((seq, self._point(seq)))
            if not isinstance(command, Waypoint) or command.hold_s > 0.0:
                break
            if seq + 1 < len(self.commands) and self._stops_before(seq + 1):
                break
            seq += 1
        return out

    def _stops_before(self, seq: int) -> bool:
        return isinstance(self.commands[seq], (ChangeSpeed, Delay))

    def _follow(self, t_s: float, north_m: float, east_m: float, events: list[Event]) -> None:
        leg = self._leg
        assert leg is not None
        traj = leg.trajectory
        s_here, _ = _nearest_near(
            traj.path, (north_m, east_m), leg.s_m - 1.0, leg.s_m + 1.0 + self.settings.lead_m
        )
        leg.s_m = s_here
        # The reference waits for a robot more than lead_m behind it.
        s_ref = self.speed_m_s * (t_s - traj.start_time_s)
        if s_ref - s_here > self.settings.lead_m:
            start = t_s - (s_here + self.settings.lead_m) / self.speed_m_s
            leg.trajectory = ReferenceTrajectory(traj.path, self.speed_m_s, start_time_s=start)
        while leg.targets:
            seq, s_wp = leg.targets[0]
            near = math.dist((north_m, east_m), self._point(seq)) <= self._radius(seq)
            passed = seq != leg.stop_seq and s_here >= s_wp
            if not (near or passed):
                break
            leg.targets.pop(0)
            if seq != leg.stop_seq:
                events.append(Event(EventKind.REACHED, seq))
                self._set_current(seq + 1, events)
                continue
            end = traj.path.sample(traj.path.length_m)[0]
            self._leg = None
            self._arrive(seq, t_s, np.array([*self._point(seq), end[2]]), events)

    def _arrive(self, seq: int, t_s: float, point: FloatArray, events: list[Event]) -> None:
        """The leg's last waypoint is reached: hold it for its time, then go on."""
        command = self.commands[seq]
        events.append(Event(EventKind.REACHED, seq))
        self._last_point = point
        if isinstance(command, ReturnToLaunch):
            self.current = seq
            self._hold = _Hold(point, math.inf, None)
            self.ended = True
            events.append(Event(EventKind.ENDED, seq))
            return
        self._hold = _Hold(point, t_s + _hold_s(command), seq + 1)

    def _finish(
        self, t_s: float, north_m: float, east_m: float, heading_rad: float, events: list[Event]
    ) -> None:
        del t_s
        self.ended = True
        here = np.array([north_m, east_m, heading_rad])
        point = self._last_point if self._last_point is not None else here
        self._hold = _Hold(point, math.inf, None)
        events.append(Event(EventKind.ENDED, len(self.commands) - 1))

    # --------------------------------------------------------------- helpers
    def _set_current(self, seq: int, events: list[Event]) -> None:
        if seq != self.current and seq < len(self.commands):
            events.append(Event(EventKind.CURRENT, seq))
        self.current = seq

    def _point(self, seq: int) -> tuple[float, float]:
        """Where a waypoint, loiter or return to launch (home: the origin) is in NED."""
        command = self.commands[seq]
        if isinstance(command, (Waypoint, LoiterTime)):
            return position_ned(command.position, self.to_ned)
        if isinstance(command, ReturnToLaunch):
            return (0.0, 0.0)
        raise UsageError(f"mission item {seq} ({type(command).__name__}) has no position")

    def _radius(self, seq: int) -> float:
        command = self.commands[seq]
        if isinstance(command, Waypoint) and command.acceptance_radius_m is not None:
            return command.acceptance_radius_m
        return self.settings.acceptance_radius_m


def _hold_s(command: MissionCommandT) -> float:
    """How long the robot stays at a reached waypoint or loiter, s."""
    if isinstance(command, LoiterTime):
        return command.time_s
    if isinstance(command, Waypoint):
        return command.hold_s
    return 0.0


#: Spacing of the points a local nearest-point search compares, m.
_SEARCH_STEP_M = 0.01


def _nearest_near(
    path: Path, point: tuple[float, float], lo_m: float, hi_m: float
) -> tuple[float, float]:
    """(arc length, signed cross-track m) of the point of ``path`` nearest to ``point``
    among arc lengths [lo_m, hi_m]: a local search, so a leg that closes on itself (the
    last waypoint where the first leg began) or crosses itself is followed in order."""
    lo = max(0.0, lo_m)
    hi = min(path.length_m, max(hi_m, lo))
    s = np.linspace(lo, hi, max(2, int((hi - lo) / _SEARCH_STEP_M) + 1))
    rows = path.sample(s)
    dn, de = point[0] - rows[:, 0], point[1] - rows[:, 1]
    best = int(np.argmin(dn * dn + de * de))
    heading = float(rows[best, 2])
    cross = -math.sin(heading) * float(dn[best]) + math.cos(heading) * float(de[best])
    return float(s[best]), cross


def skips_home_item(commands: Sequence[MissionCommandT], settings: MissionSettings) -> bool:
    """Whether item 0 of ``commands`` is the uploaded home, not a waypoint (module notes)."""
    mode = settings.home_item
    if mode != "auto" or not commands:
        return mode == "always" and bool(commands)
    first = commands[0]
    return (
        isinstance(first, Waypoint)
        and isinstance(first.position, GlobalPosition)
        and first.position.alt_is_amsl
    )


def _reversal(points: list[tuple[float, float]]) -> int | None:
    """Index of the first point where the path turns back on itself (by 170 deg or more):
    no fillet fits there and the robot has to stop and turn anyway."""
    for i in range(1, len(points) - 1):
        (n0, e0), (n1, e1), (n2, e2) = points[i - 1], points[i], points[i + 1]
        a = math.atan2(e1 - e0, n1 - n0)
        b = math.atan2(e2 - e1, n2 - n1)
        if abs((b - a + math.pi) % (2.0 * math.pi) - math.pi) >= math.radians(170.0):
            return i
    return None


def ned_of(
    home_lat_deg: float, home_lon_deg: float
) -> Callable[[GlobalPosition], tuple[float, float]]:
    """The runner's ``to_ned``: a global position in local NED about home, (north_m, east_m)."""

    def convert(position: GlobalPosition) -> tuple[float, float]:
        return geodetic_to_ned(position.lat_deg, position.lon_deg, home_lat_deg, home_lon_deg)

    return convert


def position_ned(
    position: Position, to_ned: Callable[[GlobalPosition], tuple[float, float]]
) -> tuple[float, float]:
    """(north_m, east_m) of a local position as it is, of a global one by ``to_ned``."""
    if isinstance(position, GlobalPosition):
        return to_ned(position)
    return (position.north_m, position.east_m)
