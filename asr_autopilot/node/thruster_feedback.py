"""Do the thrusters follow? The pulses commanded against those the board reports.

An override that never reaches the board (a process that took the board's port, a
link that carries the heartbeats but loses the overrides, a board whose override
timeout has run out) leaves the jets neutral or wherever they were, while the node
believes it steers. The board says what it applies in SERVO_OUTPUT_RAW; with the
ArduSub set-up of ``docs/ardusub.md`` (outputs 1-4 pass RC channels 1-4 through,
function RCINn) output n carries RC channel n, so each jet's commanded pulse must come
back on the output of its channel's number.

:class:`ThrusterFeedback` keeps the commands of the last ``LAG_S`` of vehicle time (the
board applies an override a step or two after it was sent, and reports it up to its
report period later) and calls a report *following* when one of those commands
matches it within the tolerance on every jet. The robot is *not following* from the
first report that matched none of them while armed, or, while armed, once no report has
come for the failsafe's time. It is cleared only by a following report of a command
that moves a jet (not neutral), or by disarming: a failsafe that makes the commands
neutral would otherwise see a board stuck at neutral as following, clear, and trip
again for ever.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping, Sequence

#: Vehicle time a command stays a candidate for the reports, s: the override's way to
#: the board and the board's report period (5 Hz) with margin.
LAG_S = 0.5
#: SERVO_OUTPUT_RAW's outputs (servo1_raw .. servo16_raw).
SERVO_OUTPUTS = 16
#: A jump of the vehicle's time larger than this, ahead or back, starts the
#: comparison afresh, s: an hour's jump is not an hour of silence, and commands stamped
#: before a board's reboot are no candidates after it.
TIME_JUMP_S = 0.5


def reported_pulses(fields: Mapping[str, object], channels: Sequence[int]) -> list[int] | None:
    """The pulses of ``channels``' outputs in a SERVO_OUTPUT_RAW, us; None if one of the
    outputs is beyond the message (or its field is missing or not a number)."""
    out: list[int] = []
    for channel in channels:
        value = fields.get(f"servo{channel}_raw") if 1 <= channel <= SERVO_OUTPUTS else None
        if not isinstance(value, int) or isinstance(value, bool):
            return None
        out.append(value)
    return out


class ThrusterFeedback:
    """Commanded against reported pulses, and since when they disagree."""

    def __init__(self, channels: Sequence[int], neutral_us: int) -> None:
        self.channels = tuple(channels)
        self.neutral_us = neutral_us
        self._commands: deque[tuple[float, tuple[int, ...]]] = deque()
        self._last_report_t_s: float | None = None
        self._bad_since_s: float | None = None
        """Vehicle time of the first report that followed none of the commands."""
        self._armed_since_s: float | None = None
        self._t_s = -math.inf
        """The latest vehicle time seen."""
        self.reports = 0
        """SERVO_OUTPUT_RAW reports compared."""
        self.mismatches = 0
        """Reports that followed none of the recent commands."""

    def _continue(self, t_s: float) -> None:
        """Start afresh if the vehicle's time jumped (see :data:`TIME_JUMP_S`)."""
        last, self._t_s = self._t_s, max(self._t_s, t_s)
        if math.isfinite(last) and abs(t_s - last) > TIME_JUMP_S:
            self._t_s = t_s
            self._commands.clear()
            self._last_report_t_s = None
            self._bad_since_s = None
            if self._armed_since_s is not None:
                self._armed_since_s = t_s

    def commanded(self, t_s: float, pulses_us: Sequence[int]) -> None:
        """The override sent at vehicle time ``t_s``."""
        if not math.isfinite(t_s):
            return  # no vehicle time yet: nothing a report could be compared with
        self._continue(t_s)
        commands = self._commands
        commands.append((t_s, tuple(int(p) for p in pulses_us)))
        while commands and commands[0][0] < t_s - LAG_S:
            commands.popleft()

    def reported(self, t_s: float, fields: Mapping[str, object], tolerance_us: int) -> None:
        """A SERVO_OUTPUT_RAW that arrived at vehicle time ``t_s``."""
        if fields.get("port", 0) != 0:
            return  # outputs 17-32 (SERVO_32_ENABLE): not the jets' outputs 1-16
        pulses = reported_pulses(fields, self.channels)
        if pulses is None or not math.isfinite(t_s):
            return
        self._continue(t_s)
        self._last_report_t_s = t_s
        if not self._commands:
            return  # nothing commanded yet to compare with
        self.reports += 1
        match = next(
            (
                command
                for _, command in reversed(self._commands)
                if all(abs(r - c) <= tolerance_us for r, c in zip(pulses, command, strict=True))
            ),
            None,
        )
        if match is None:
            self.mismatches += 1
            if self._bad_since_s is None:
                self._bad_since_s = t_s
        elif any(abs(c - self.neutral_us) > tolerance_us for c in match):
            self._bad_since_s = None  # it follows a command that moves a jet

    def not_following_s(self, t_s: float, armed: bool, link_alive: bool) -> float | None:
        """How long the thrusters have not followed at vehicle time ``t_s``, s (0 while
        they do; None when disarmed: nothing is asked of them). While the vehicle link
        is silent no report can come: that is the link's failsafe, and the silence of the
        reports counts again from the link's return."""
        if not armed:
            self._armed_since_s = None
            self._bad_since_s = None
            return None
        self._continue(t_s)
        if self._armed_since_s is None or not link_alive:
            self._armed_since_s = t_s
        silent_since = self._last_report_t_s
        if silent_since is None or silent_since < self._armed_since_s:
            silent_since = self._armed_since_s
        silent_s = t_s - silent_since
        bad_s = 0.0 if self._bad_since_s is None else t_s - self._bad_since_s
        return max(bad_s, silent_s, 0.0)
