"""Modes, arming and failsafes of the autopilot as a pure state machine.

The node feeds :meth:`Supervisor.update` once per control step with a :class:`Health`
snapshot (vehicle time passed in; nothing here reads a clock, a socket or MAVLink) and
obeys the :class:`Decision` it returns. Commands from the ground station go through
:meth:`Supervisor.arm`, :meth:`Supervisor.disarm` and :meth:`Supervisor.set_mode`, each
answered with a :class:`CommandOutcome` carrying a MAVLink MAV_RESULT and a short text.

Rules (the ArduSub habits, adapted):

- Mode and arming are independent: the mode can change while disarmed, and nothing
  moves until armed. Arming keeps the mode (arming in STANDBY keeps the thrusters
  neutral until a mode is chosen); disarming keeps the mode too. Disarming always
  works, in any state: with neutral thrusters the sphere just floats up.
- ``control_allowed`` is False (thrusters neutral this step) whenever the vehicle is
  disarmed, in STANDBY, its link is down, its sensors are stale, or the winning
  failsafe action is SURFACE or DISARM.
- A failsafe triggers when its reading *reaches* its threshold (``>=`` for a maximum,
  ``<=`` for a minimum) and clears with hysteresis: the reading must be back inside the
  threshold by ``clear_margin`` (10 % of the threshold) *and* stay there for
  ``clear_after_s`` (1 s of vehicle time, counted from the first good step). A reading
  that is unknown (no battery voltage, no GCS ever seen) neither triggers nor clears;
  a NaN reading is bad.
- Two failsafes are stalls, not actions: "vehicle link" (link down) and "sensors" (the
  freshest IMU/ATTITUDE older than ``sensor_timeout_s``). Their action is always
  SURFACE (neutral at once), they clear as soon as the condition is gone, and they do
  not change the mode, so a MISSION or TRACK resumes when the data is back.
- Every other failsafe (gcs, position, solver, geofence, depth, battery) has a
  configurable action. While one is active and the vehicle is armed in MISSION or
  TRACK, the mode is switched to HOLD (the mode before is kept in
  :attr:`Supervisor.mode_before_failsafe`); it does not switch back when the failsafe
  clears: the operator decides. SURFACE also keeps the thrusters neutral while active;
  DISARM disarms. While any failsafe is active only STANDBY and HOLD can be selected,
  and arming is refused.
- The most severe active action wins: DISARM > SURFACE > HOLD > NONE.
- Failsafes are evaluated while disarmed as well (so arming can be refused and the
  operator told), but their actions only apply while armed.
- Each trigger and each clear is announced once, as a STATUSTEXT event of that step.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from types import MappingProxyType
from typing import NamedTuple

from asr_autopilot.mavlink_numbers import (
    STATUSTEXT_MAX_CHARS,
    CustomMode,
    MavResult,
    ModeFlag,
    Severity,
)
from asr_autopilot.schema import param

#: Longest STATUSTEXT text MAVLink carries in one message.

# MAV_MODE_FLAG bits of HEARTBEAT.base_mode (MAVLink common.xml), as numbers so that
# this module does not depend on pymavlink.

_ACTION_CHOICES = ("hold", "surface", "disarm")


class Mode(str, enum.Enum):
    """What the autopilot does with the thrusters when armed."""

    STANDBY = "standby"
    """No control: thrusters neutral, armed or not."""
    HOLD = "hold"
    """Keep the position and heading held when the mode was entered."""
    MISSION = "mission"
    """Follow the uploaded mission."""
    TRACK = "track"
    """Follow the built-in trajectory chosen by a parameter."""
    MANUAL = "manual"
    """The pilot's joystick (MANUAL_CONTROL) as surge force and yaw moment."""
    GUIDED = "guided"
    """Go to the point a ground station gave ("go here") and hold there."""
    RTL = "rtl"
    """Return to home and hold there."""

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT.custom_mode number of this mode (and MAV_CMD_DO_SET_MODE param2)."""
        return _CUSTOM_MODE[self]

    @classmethod
    def from_custom_mode(cls, number: int) -> Mode | None:
        """The mode whose custom_mode is ``number``, or None for an unknown number."""
        return _MODE_OF_NUMBER.get(number)


_CUSTOM_MODE = MappingProxyType({mode: CustomMode[mode.name] for mode in Mode})
_MODE_OF_NUMBER: MappingProxyType[int, Mode] = MappingProxyType(
    {int(n): m for m, n in _CUSTOM_MODE.items()}
)

# base_mode bits per mode besides CUSTOM_MODE_ENABLED. As in ArduSub, GUIDED marks the
# modes that steer to positions they are given (its POSHOLD, GUIDED, AUTO); AUTO marks
# the modes that find their own goal positions (the mission, the built-in trajectory).
_MODE_FLAGS = MappingProxyType(
    {
        Mode.STANDBY: 0,
        Mode.HOLD: ModeFlag.GUIDED_ENABLED,
        Mode.MISSION: ModeFlag.GUIDED_ENABLED | ModeFlag.AUTO_ENABLED,
        Mode.TRACK: ModeFlag.GUIDED_ENABLED | ModeFlag.AUTO_ENABLED,
        Mode.MANUAL: ModeFlag.MANUAL_INPUT_ENABLED,
        Mode.GUIDED: ModeFlag.GUIDED_ENABLED,
        Mode.RTL: ModeFlag.GUIDED_ENABLED | ModeFlag.AUTO_ENABLED,
    }
)


class FailsafeAction(str, enum.Enum):
    """What a failsafe does; declared from the least to the most severe."""

    NONE = "none"
    """Nothing active."""
    HOLD = "hold"
    """Switch to HOLD and keep position and heading."""
    SURFACE = "surface"
    """Thrusters neutral; the positive buoyancy brings the vehicle up."""
    DISARM = "disarm"
    """Disarm (thrusters neutral until the operator arms again)."""

    @property
    def severity(self) -> int:
        """Rank of the action: the highest rank among the active failsafes wins."""
        return _ACTION_RANK[self]


_ACTION_RANK = MappingProxyType({a: i for i, a in enumerate(FailsafeAction)})
#: Actions with which the vehicle cannot control.
_NEUTRAL_ACTIONS = frozenset({FailsafeAction.SURFACE, FailsafeAction.DISARM})


@dataclass(frozen=True)
class FailsafeSettings:
    """Thresholds and actions of the failsafes, and the arming checks."""

    gcs_timeout_s: float = param(
        5.0, unit="s", doc="GCS heartbeat lost after this long", lo=0.0, lo_open=True, hi=600.0
    )
    gcs_action: str = param(
        "hold", unit="-", doc="action on GCS heartbeat lost", choices=_ACTION_CHOICES
    )
    sensor_timeout_s: float = param(
        0.5,
        unit="s",
        doc="vehicle sensor stream stale after this long (neutral at once)",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )
    position_sigma_max_m: float = param(
        0.5,
        unit="m",
        doc="largest allowed 1-sigma horizontal position uncertainty of the EKF",
        lo=0.0,
        lo_open=True,
        hi=1000.0,
    )
    position_action: str = param(
        "hold", unit="-", doc="action on position uncertainty too large", choices=_ACTION_CHOICES
    )
    solver_failures_max: int = param(
        10, unit="steps", doc="consecutive MPC solver failures that trigger", lo=1, hi=10000
    )
    solver_action: str = param(
        "surface", unit="-", doc="action on repeated solver failures", choices=_ACTION_CHOICES
    )
    geofence_radius_m: float = param(
        50.0, unit="m", doc="horizontal distance from home allowed (0 = off)", lo=0.0, hi=100000.0
    )
    geofence_action: str = param(
        "hold", unit="-", doc="action on leaving the geofence", choices=_ACTION_CHOICES
    )
    max_depth_m: float = param(
        10.0, unit="m", doc="deepest allowed depth", lo=0.0, lo_open=True, hi=1000.0
    )
    depth_action: str = param(
        "surface", unit="-", doc="action on exceeding the maximum depth", choices=_ACTION_CHOICES
    )
    battery_cells: int = param(
        0,
        unit="cells",
        doc="cells in series in the pack (0 = counted from the first voltage the board "
        "reports: the fewest that hold it at 4.35 V each)",
        lo=0,
        hi=24,
    )
    battery_min_cell_v: float = param(
        3.4, unit="V", doc="lowest allowed voltage per cell (0 = off)", lo=0.0, hi=5.0
    )
    battery_min_remaining_pct: int = param(
        0,
        unit="%",
        doc="lowest allowed charge the board reports (SYS_STATUS battery_remaining; 0 = off)",
        lo=0,
        hi=100,
    )
    battery_action: str = param(
        "surface", unit="-", doc="action on a battery too low", choices=_ACTION_CHOICES
    )
    thruster_timeout_s: float = param(
        1.0,
        unit="s",
        doc="the thrusters have not followed the commands (SERVO_OUTPUT_RAW from the board "
        "disagrees, or has not come, while armed) for this long (0 = off: a board that "
        "does not report its outputs)",
        lo=0.0,
        hi=60.0,
    )
    thruster_tolerance_us: int = param(
        50,
        unit="us",
        doc="largest difference between a pulse commanded and the one the board reports",
        lo=1,
        hi=1000,
    )
    thruster_action: str = param(
        "surface",
        unit="-",
        doc="action when the thrusters do not follow (cleared by a report that follows a "
        "command moving a jet, or by disarming)",
        choices=_ACTION_CHOICES,
    )
    clear_margin: float = param(
        0.1,
        unit="-",
        doc="a failsafe clears only this fraction of its threshold inside it",
        lo=0.0,
        hi=0.5,
    )
    clear_after_s: float = param(
        1.0, unit="s", doc="a failsafe clears only after being good this long", lo=0.0, hi=60.0
    )
    require_ekf_converged: bool = param(
        True, unit="-", doc="refuse arming until the EKF has converged"
    )
    sensor_fresh_s: float = param(
        0.5,
        unit="s",
        doc="refuse arming if the freshest IMU/ATTITUDE is older than this",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )


@dataclass(frozen=True)
class Health:
    """What the supervisor looks at in one control step."""

    t_s: float
    """Vehicle time of this step, s."""
    ekf_converged: bool
    """The EKF reports convergence."""
    position_sigma_m: float
    """1-sigma horizontal position uncertainty of the EKF, m."""
    last_sensor_t_s: float
    """Vehicle time of the freshest IMU/ATTITUDE sample, s."""
    vehicle_link_alive: bool
    """The vehicle link is up."""
    gcs_heartbeat_age_s: float | None
    """Wall-clock seconds since the last GCS heartbeat; None if no GCS was ever seen."""
    consecutive_solver_failures: int
    """MPC solves failed in a row up to this step."""
    distance_from_home_m: float
    """Horizontal distance from home, m."""
    depth_m: float
    """Depth below the surface, m (positive down)."""
    battery_v: float | None = None
    """Battery voltage, V; None if unknown."""
    battery_cells: int | None = None
    """Cells of the pack as counted at the board's first voltage (None: none yet)."""
    battery_remaining_pct: int | None = None
    """Charge the board reports, %; None if unknown."""
    fence_clearance_m: float | None = None
    """How far inside the uploaded fence the robot is, m (negative: how far outside;
    :meth:`asr_autopilot.mission.fence.LocalFence.clearance_m`); None: no fence in
    force, or no home yet to place it."""
    thrusters_not_following_s: float | None = None
    """How long the board's reported pulses have not followed the commands (or not come)
    while armed, s (:class:`asr_autopilot.node.thruster_feedback.ThrusterFeedback`); None:
    disarmed."""


@dataclass(frozen=True)
class CommandOutcome:
    """The answer to a command: the COMMAND_ACK result and a STATUSTEXT-sized message."""

    result: MavResult
    """COMMAND_ACK.result."""
    message: str
    """Why, in at most 50 characters (one STATUSTEXT)."""


class Event(NamedTuple):
    """A STATUSTEXT to send."""

    severity: Severity
    text: str


@dataclass(frozen=True)
class Decision:
    """What the node does in this control step."""

    mode: Mode
    """Mode after this step (a failsafe may have switched it to HOLD)."""
    armed: bool
    """Armed after this step (a DISARM failsafe may have disarmed)."""
    control_allowed: bool
    """False: the thrusters must be neutral this step."""
    action: FailsafeAction
    """The most severe action among the active failsafes (NONE if none)."""
    active: tuple[str, ...]
    """Names of the active failsafes, in table order."""
    events: tuple[Event, ...]
    """STATUSTEXT events new in this step."""


class _Verdict(enum.Enum):
    BAD = "bad"
    """At or beyond the threshold: trigger."""
    BETWEEN = "between"
    """Inside the threshold but not by the clear margin, or unknown: no change."""
    GOOD = "good"
    """Inside the threshold by the clear margin: may clear."""


def _upper(value: float | None, limit: float, margin: float) -> _Verdict:
    """Verdict on a reading that must stay below ``limit``; NaN is bad, None unknown."""
    if value is None:
        return _Verdict.BETWEEN
    if math.isnan(value) or value >= limit:
        return _Verdict.BAD
    return _Verdict.GOOD if value < limit * (1.0 - margin) else _Verdict.BETWEEN


def _lower(value: float | None, limit: float, margin: float) -> _Verdict:
    """Verdict on a reading that must stay above ``limit``; NaN is bad, None unknown."""
    if value is None:
        return _Verdict.BETWEEN
    if math.isnan(value) or value <= limit:
        return _Verdict.BAD
    return _Verdict.GOOD if value > limit * (1.0 + margin) else _Verdict.BETWEEN


def _sensor_age_s(h: Health) -> float:
    return h.t_s - h.last_sensor_t_s


def _check_link(h: Health, s: FailsafeSettings) -> _Verdict:
    return _Verdict.GOOD if h.vehicle_link_alive else _Verdict.BAD


def _check_sensors(h: Health, s: FailsafeSettings) -> _Verdict:
    return _upper(_sensor_age_s(h), s.sensor_timeout_s, 0.0)


def _check_gcs(h: Health, s: FailsafeSettings) -> _Verdict:
    return _upper(h.gcs_heartbeat_age_s, s.gcs_timeout_s, s.clear_margin)


def _check_position(h: Health, s: FailsafeSettings) -> _Verdict:
    return _upper(h.position_sigma_m, s.position_sigma_max_m, s.clear_margin)


def _check_solver(h: Health, s: FailsafeSettings) -> _Verdict:
    return _upper(h.consecutive_solver_failures, s.solver_failures_max, s.clear_margin)


def _check_geofence(h: Health, s: FailsafeSettings) -> _Verdict:
    """The radius from home (0 = off) and the uploaded fence, if any: bad when either
    is breached (outside the fence: a negative clearance; its boundary is inside). The
    fence clears once the robot is :data:`FENCE_CLEAR_M` back inside it."""
    verdicts = [_Verdict.GOOD]
    if s.geofence_radius_m != 0.0:
        verdicts.append(_upper(h.distance_from_home_m, s.geofence_radius_m, s.clear_margin))
    clearance_m = h.fence_clearance_m
    if clearance_m is not None:
        if math.isnan(clearance_m) or clearance_m < 0.0:
            verdicts.append(_Verdict.BAD)
        elif clearance_m < FENCE_CLEAR_M:
            verdicts.append(_Verdict.BETWEEN)
    if _Verdict.BAD in verdicts:
        return _Verdict.BAD
    return _Verdict.BETWEEN if _Verdict.BETWEEN in verdicts else _Verdict.GOOD


#: How far back inside the uploaded fence the robot must be for the geofence failsafe to
#: clear, m (the fence has no threshold for ``clear_margin`` to be a fraction of): held at
#: the boundary, the estimate's noise would clear and trigger it again and again.
FENCE_CLEAR_M = 0.25


def _check_depth(h: Health, s: FailsafeSettings) -> _Verdict:
    return _upper(h.depth_m, s.max_depth_m, s.clear_margin)


def _check_battery(h: Health, s: FailsafeSettings) -> _Verdict:
    """The pack's voltage against cells x battery_min_cell_v, and the board's charge."""
    verdicts = [_Verdict.GOOD]
    cells = s.battery_cells if s.battery_cells > 0 else h.battery_cells
    if s.battery_min_cell_v > 0.0 and cells is not None:
        verdicts.append(_lower(h.battery_v, cells * s.battery_min_cell_v, s.clear_margin))
    elif s.battery_min_cell_v > 0.0:  # no voltage yet to count the cells from
        verdicts.append(_Verdict.BETWEEN)
    if s.battery_min_remaining_pct > 0:
        remaining = None if h.battery_remaining_pct is None else float(h.battery_remaining_pct)
        verdicts.append(_lower(remaining, float(s.battery_min_remaining_pct), s.clear_margin))
    if _Verdict.BAD in verdicts:
        return _Verdict.BAD
    return _Verdict.BETWEEN if _Verdict.BETWEEN in verdicts else _Verdict.GOOD


def _check_thrusters(h: Health, s: FailsafeSettings) -> _Verdict:
    """Off at 0; good while disarmed (nothing is asked of the thrusters: disarming
    clears it); no margin: the time is 0 again as soon as the thrusters follow."""
    if s.thruster_timeout_s == 0.0 or h.thrusters_not_following_s is None:
        return _Verdict.GOOD
    return _upper(h.thrusters_not_following_s, s.thruster_timeout_s, 0.0)


def _always_surface(s: FailsafeSettings) -> FailsafeAction:
    return FailsafeAction.SURFACE


@dataclass(frozen=True)
class _Failsafe:
    name: str
    """Key in Decision.active and in the clear text."""
    what: str
    """Trigger text: "Failsafe <what>: <ACTION>"."""
    check: Callable[[Health, FailsafeSettings], _Verdict]
    action: Callable[[FailsafeSettings], FailsafeAction]
    stall: bool = False
    """Fixed neutral action, clears at once, leaves the mode alone."""


_FAILSAFES: tuple[_Failsafe, ...] = (
    _Failsafe("vehicle link", "vehicle link lost", _check_link, _always_surface, stall=True),
    _Failsafe("sensors", "vehicle sensors stale", _check_sensors, _always_surface, stall=True),
    _Failsafe("GCS", "GCS lost", _check_gcs, lambda s: FailsafeAction(s.gcs_action)),
    _Failsafe(
        "position",
        "position uncertain",
        _check_position,
        lambda s: FailsafeAction(s.position_action),
    ),
    _Failsafe("solver", "solver failing", _check_solver, lambda s: FailsafeAction(s.solver_action)),
    _Failsafe(
        "geofence",
        "geofence breached",
        _check_geofence,
        lambda s: FailsafeAction(s.geofence_action),
    ),
    _Failsafe("depth", "depth too deep", _check_depth, lambda s: FailsafeAction(s.depth_action)),
    _Failsafe("battery", "battery low", _check_battery, lambda s: FailsafeAction(s.battery_action)),
    _Failsafe(
        "thrusters",
        "thrusters not following",
        _check_thrusters,
        lambda s: FailsafeAction(s.thruster_action),
    ),
)


class _ArmCheck(NamedTuple):
    failed: Callable[[Health, FailsafeSettings], bool]
    reason: str
    result: MavResult


# Checked in order; the first failing one is the reason given. Each of these clears by
# itself (a link coming back, an EKF converging), hence TEMPORARILY_REJECTED.
_ARM_CHECKS: tuple[_ArmCheck, ...] = (
    _ArmCheck(
        lambda h, s: not h.vehicle_link_alive, "vehicle link down", MavResult.TEMPORARILY_REJECTED
    ),
    _ArmCheck(
        lambda h, s: not _sensor_age_s(h) <= s.sensor_fresh_s,
        "sensors stale",
        MavResult.TEMPORARILY_REJECTED,
    ),
    _ArmCheck(
        lambda h, s: s.require_ekf_converged and not h.ekf_converged,
        "EKF not converged",
        MavResult.TEMPORARILY_REJECTED,
    ),
)

#: Modes that can be selected while a failsafe is active.
_FAILSAFE_MODES = frozenset({Mode.STANDBY, Mode.HOLD, Mode.MANUAL})
#: Modes a configurable failsafe leaves for HOLD.
_MOVING_MODES = frozenset({Mode.MISSION, Mode.TRACK, Mode.GUIDED, Mode.RTL})
#: The failsafe that takes MANUAL's jets away too: nothing reaches a board not heard.
_MANUAL_STOPPERS = frozenset({"vehicle link"})


def _statustext(text: str) -> str:
    """``text`` cut to what one STATUSTEXT carries."""
    return text[:STATUSTEXT_MAX_CHARS]


@dataclass
class _FailsafeState:
    active: bool = False
    good_since_s: float | None = None


class Supervisor:
    """Mode, arming state and failsafes, stepped once per control step."""

    def __init__(self, settings: FailsafeSettings) -> None:
        self._settings = settings
        self._mode = Mode.STANDBY
        self._armed = False
        self._mode_before_failsafe: Mode | None = None
        self._states = {f.name: _FailsafeState() for f in _FAILSAFES}

    @property
    def settings(self) -> FailsafeSettings:
        """The thresholds and actions in use."""
        return self._settings

    def reconfigure(self, settings: FailsafeSettings) -> None:
        """New thresholds and actions from the next :meth:`update` on; states are kept."""
        self._settings = settings

    @property
    def mode(self) -> Mode:
        """The current mode."""
        return self._mode

    @property
    def armed(self) -> bool:
        """Whether the vehicle is armed."""
        return self._armed

    @property
    def mode_before_failsafe(self) -> Mode | None:
        """The mode a failsafe switched away from, until the operator selects a mode."""
        return self._mode_before_failsafe

    @property
    def active(self) -> tuple[str, ...]:
        """Names of the active failsafes, in table order."""
        return tuple(f.name for f in _FAILSAFES if self._states[f.name].active)

    def heartbeat_modes(self) -> tuple[int, int]:
        """HEARTBEAT (base_mode, custom_mode) for the current mode and arming state."""
        base = ModeFlag.CUSTOM_MODE_ENABLED | _MODE_FLAGS[self._mode]
        if self._armed:
            base |= ModeFlag.SAFETY_ARMED
        return base, self._mode.custom_mode

    def arm(self, health: Health) -> CommandOutcome:
        """Arm if the vehicle link is up, sensors are fresh, the EKF converged and no
        failsafe is active (nor would trigger on ``health``). In MANUAL only the vehicle
        link is needed: the pilot steers, nothing is estimated."""
        if self._armed:
            return CommandOutcome(MavResult.ACCEPTED, "Already armed")
        if self._mode is Mode.MANUAL:
            if not health.vehicle_link_alive:
                return CommandOutcome(
                    MavResult.TEMPORARILY_REJECTED, "Arming refused: vehicle link down"
                )
            self._armed = True
            return CommandOutcome(MavResult.ACCEPTED, "Armed")
        for check in _ARM_CHECKS:
            if check.failed(health, self._settings):
                return CommandOutcome(check.result, _statustext(f"Arming refused: {check.reason}"))
        failing = [
            f.name
            for f in _FAILSAFES
            if self._states[f.name].active or f.check(health, self._settings) is _Verdict.BAD
        ]
        if failing:
            text = "Arming refused: failsafe active: " + ", ".join(failing)
            return CommandOutcome(MavResult.DENIED, _statustext(text))
        self._armed = True
        return CommandOutcome(MavResult.ACCEPTED, "Armed")

    def disarm(self, health: Health, force: bool = False) -> CommandOutcome:
        """Disarm, always (``force``, MAV_CMD_COMPONENT_ARM_DISARM's 21196, is accepted
        for compatibility: with neutral thrusters the vehicle floats up, so a disarm is
        never refused)."""
        if not self._armed:
            return CommandOutcome(MavResult.ACCEPTED, "Already disarmed")
        self._armed = False
        return CommandOutcome(MavResult.ACCEPTED, "Disarmed")

    def set_mode(self, mode: Mode, health: Health, mission_available: bool) -> CommandOutcome:
        """Select ``mode``, armed or not. MISSION needs an uploaded mission; while a
        failsafe is active only STANDBY, HOLD and MANUAL are accepted."""
        if mode is Mode.MISSION and not mission_available:
            return CommandOutcome(MavResult.DENIED, "Mode MISSION refused: no mission")
        active = self.active
        if active and mode not in _FAILSAFE_MODES:
            text = f"Mode {mode.name} refused: failsafe active: " + ", ".join(active)
            return CommandOutcome(MavResult.TEMPORARILY_REJECTED, _statustext(text))
        self._mode = mode
        self._mode_before_failsafe = None
        return CommandOutcome(MavResult.ACCEPTED, f"Mode {mode.name}")

    def update(self, health: Health) -> Decision:
        """Evaluate every failsafe on ``health``, apply the winning action, and say what
        the node does in this step."""
        events: list[Event] = []
        action = FailsafeAction.NONE
        leave_for_hold = False
        for failsafe in _FAILSAFES:
            fs_action = failsafe.action(self._settings)
            if self._step(failsafe, health, fs_action, events):
                if fs_action.severity > action.severity:
                    action = fs_action
                leave_for_hold = leave_for_hold or not failsafe.stall
        if self._armed and leave_for_hold and self._mode in _MOVING_MODES:
            self._mode_before_failsafe = self._mode
            self._mode = Mode.HOLD
        if self._armed and action is FailsafeAction.DISARM:
            self._armed = False
        if self._mode is Mode.MANUAL:
            # The pilot is in command: failsafes are announced, and only a disarm or a
            # board that cannot be heard takes the jets away (the node's deadman stops
            # them when the joystick falls silent).
            control_allowed = (
                self._armed
                and action is not FailsafeAction.DISARM
                and not _MANUAL_STOPPERS.intersection(self.active)
            )
        else:
            control_allowed = (
                self._armed and self._mode is not Mode.STANDBY and action not in _NEUTRAL_ACTIONS
            )
        return Decision(
            mode=self._mode,
            armed=self._armed,
            control_allowed=control_allowed,
            action=action,
            active=self.active,
            events=tuple(events),
        )

    def _step(
        self, failsafe: _Failsafe, health: Health, action: FailsafeAction, events: list[Event]
    ) -> bool:
        """Advance one failsafe's trigger/clear state; return whether it is active."""
        state = self._states[failsafe.name]
        verdict = failsafe.check(health, self._settings)
        if verdict is _Verdict.BAD:
            state.good_since_s = None
            if not state.active:
                state.active = True
                text = f"Failsafe {failsafe.what}: {action.name}"
                events.append(Event(Severity.CRITICAL, _statustext(text)))
            return True
        if verdict is _Verdict.BETWEEN or not state.active:
            state.good_since_s = None
            return state.active
        if state.good_since_s is None or health.t_s < state.good_since_s:
            state.good_since_s = health.t_s  # a clock that jumped back restarts the wait
        dwell_s = 0.0 if failsafe.stall else self._settings.clear_after_s
        if health.t_s - state.good_since_s >= dwell_s:
            state.active = False
            state.good_since_s = None
            events.append(Event(Severity.INFO, _statustext(f"Failsafe cleared: {failsafe.name}")))
        return state.active
