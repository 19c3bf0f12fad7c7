"""What the vehicle steers to in each mode: :class:`Guidance`'s HOLD and TRACK, and the
mission's MISSION.

A mode's reference starts when the vehicle starts flying it (selected and armed), not
when it is selected: HOLD holds the pose of the step it starts at, TRACK starts its
trajectory there, MISSION flies on from its current item. Disarmed, or in STANDBY,
there is nothing to steer to.
"""

from __future__ import annotations

from asr_autopilot.estimation import NavState
from asr_autopilot.estimation.navigator import Navigator
from asr_autopilot.guidance.targets import Guidance, Target
from asr_autopilot.node.missions import Missions
from asr_autopilot.safety.supervisor import Decision, Mode


class References:
    """The target of each control step, from the supervisor's decision."""

    def __init__(self, guidance: Guidance, missions: Missions, nav: Navigator) -> None:
        self.guidance = guidance
        self.missions = missions
        self.nav = nav
        """Whose home MISSION's items are placed about."""
        self._flying = (Mode.STANDBY, False)
        """(mode, armed) of the last step."""

    def target(self, decision: Decision, t_s: float, nav: NavState) -> Target | None:
        """What the step at ``t_s`` steers to (None: nothing, the thrusters go neutral)."""
        self._start_modes(decision, t_s, nav)
        if decision.armed and decision.mode is Mode.MISSION:
            return self._mission_target(t_s, nav)
        if decision.armed and decision.mode is not Mode.STANDBY:
            return self.guidance.target(decision.mode, t_s, nav)
        return None

    def _start_modes(self, decision: Decision, t_s: float, nav: NavState) -> None:
        """Start the reference of a mode when the vehicle starts flying it."""
        now = (decision.mode, decision.armed)
        if now != self._flying and decision.armed:
            if decision.mode is Mode.HOLD:
                self.guidance.start_hold(nav)
            elif decision.mode is Mode.TRACK:
                self.guidance.start_track(t_s)
            elif decision.mode is Mode.MISSION:
                self.missions.start()
        self._flying = now

    def _mission_target(self, t_s: float, nav: NavState) -> Target | None:
        home = self.nav.home
        if home is None:
            return None
        g = self.guidance.guidance
        return self.missions.target(
            t_s,
            nav,
            (home.lat_deg, home.lon_deg),
            g.cruise_speed_m_s,
            g.corner_radius_m,
            self.guidance.horizon,
        )
