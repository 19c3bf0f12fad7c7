"""What the vehicle steers to in each mode: the room of the mode flown
(:class:`~asr_autopilot.guidance.modes.ModeTable`), looked up, never laddered.

A mode's reference starts when the vehicle starts flying it (selected and armed), not
when it is selected, and again when its room asks to (GUIDED given a new point).
Disarmed there is nothing to steer to; STANDBY and MANUAL steer to nothing either (their
room's target is None: MANUAL's wrench is the joystick's, :mod:`.manual`).
"""

from __future__ import annotations

import math

from asr_autopilot.estimation import NavState
from asr_autopilot.estimation.navigator import Navigator
from asr_autopilot.geodesy import geodetic_to_ned
from asr_autopilot.guidance.modes import ModeTable
from asr_autopilot.guidance.targets import Target
from asr_autopilot.node.missions import Missions
from asr_autopilot.safety.supervisor import Decision, Mode


class References:
    """The target of each control step, from the supervisor's decision."""

    def __init__(self, modes: ModeTable, missions: Missions, nav: Navigator) -> None:
        self.modes = modes
        self.missions = missions
        """Whose fence a "go here" point must lie in."""
        self.nav = nav
        """Whose home a "go here" point is placed about."""
        self._flying = (Mode.STANDBY, False)
        """(mode, armed) of the last step."""

    def target(self, decision: Decision, t_s: float, nav: NavState) -> Target | None:
        """What the step at ``t_s`` steers to (None: nothing, the thrusters go neutral)."""
        room = self.modes[decision.mode]
        now = (decision.mode, decision.armed)
        if (now != self._flying or room.restart_due) and decision.armed:
            room.start(t_s, nav)
        self._flying = now
        return room.target(t_s, nav) if decision.armed else None

    def place(
        self, lat_deg: float, lon_deg: float, geofence_radius_m: float
    ) -> str | tuple[float, float]:
        """Where a "go here" point is about home (north_m, east_m), or why it is refused."""
        home = self.nav.home
        if home is None:
            return "no home yet"
        if not (math.isfinite(lat_deg) and math.isfinite(lon_deg)):
            return "point is not a number"
        if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
            return "point is off the earth"
        north_m, east_m = geodetic_to_ned(lat_deg, lon_deg, home.lat_deg, home.lon_deg)
        if not self.missions.within_geofence(north_m, east_m, home, geofence_radius_m):
            return "point is outside the geofence"
        return north_m, east_m

    def go_to(self, north_m: float, east_m: float) -> None:
        """GUIDED's new point: flown from where the robot is at the next GUIDED step."""
        self.modes.guided.go_to(north_m, east_m)
