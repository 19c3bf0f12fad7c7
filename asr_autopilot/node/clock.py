"""The vehicle's clock as the node knows it: which control instant is due, which stamps
to believe.

The loop runs on the vehicle's time, not the wall clock (DESIGN.md): control instants
are the multiples k T of the control period, and the step for an instant runs as soon
as the vehicle's clock is known to have reached it. A sensor message stamped ``t``
says the clock is past every instant strictly before ``t`` (the message's own sample
belongs after the step); a TIMESYNC request stamped ``t`` (the SITL's lockstep) says
the clock is at ``t``, so the instant ``t`` itself is due. After a gap only the latest
instant runs: the steps missed are gone, and replaying them would only lag.

A stamp is one field of one message, so one corrupt or forged stamp must not move the
clock an hour on: a stamp far ahead is believed only when the next stamped message
confirms it. Time going back by more than :data:`REBOOT_S` is the board rebooting and is
believed at once.

Pure: :class:`VehicleClock` is told every stamp; it reads no clock and no link.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from asr_autopilot.errors import UsageError
from asr_autopilot.io import vehicle_messages

#: A TIMESYNC stamp further than this from the sensors' clock is not the vehicle's clock, s.
TIMESYNC_PLAUSIBLE_S = 0.5
#: A stamp further ahead of the vehicle clock than this is believed only when the next
#: stamped message confirms it, s (one corrupt or forged time_boot_ms is one message).
STAMP_JUMP_S = 10.0
#: Time going back by more than this is a reboot of the board, s (less is reordering).
REBOOT_S = 1.0
#: Slack on t / T, so an instant stamped at an exact multiple of T is not lost to the
#: rounding of t (0.15 / 0.05 is 2.9999999999999996), in periods.
INSTANT_SLACK_PERIODS = 1e-9
#: Vehicle messages that carry no stamp of the vehicle's clock.
UNSTAMPED = frozenset({"HEARTBEAT", "STATUSTEXT", "SYS_STATUS", "COMMAND_ACK"})


@dataclass(frozen=True)
class Tick:
    """What one stamped message means for the loop."""

    believed: bool
    """False: a stamp far ahead that nothing confirms yet; drop the whole message."""
    step_s: float | None = None
    """The control instant to run before the message is handled, s; None: none is due."""


class VehicleClock:
    """The latest vehicle time known and the next control instant, for period ``dt_s``."""

    def __init__(self, dt_s: float) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise UsageError(f"the control period must be positive, got {dt_s} s")
        self.dt_s = dt_s
        self.t_s = -math.inf
        """The latest vehicle time known, s (-inf before the first stamp)."""
        self.next_k: int | None = None
        """Index of the next control instant k T (None before the first stamp)."""
        self.implausible_stamps = 0
        """Messages dropped for a stamp far ahead that the next stamp did not confirm."""
        self._jump_to_s: float | None = None
        """A stamp far ahead seen last, waiting for the next stamp to confirm it, s."""

    @property
    def latest_s(self) -> float:
        """The latest vehicle time known, s; 0 before any (what a report is stamped with)."""
        return self.t_s if math.isfinite(self.t_s) else 0.0

    @staticmethod
    def stamp(msg_type: str, fields: Mapping[str, Any]) -> float | None:
        """The vehicle (boot) time a message of ``msg_type`` is stamped with, s; None when
        it carries none: an unstamped type, a GPS fix stamped in UNIX time (which says
        nothing about the board's clock), a stamp that is not a finite number."""
        if msg_type in UNSTAMPED:
            return None
        if msg_type == "GPS_RAW_INT":
            t_s = vehicle_messages.stamp_us(fields)
        elif "time_boot_ms" in fields:
            t_s = vehicle_messages.stamp_ms(fields)
        else:
            return None
        return t_s if math.isfinite(t_s) else None

    def stamped(self, stamp_s: float) -> Tick:
        """A message stamped ``stamp_s`` arrived: believe it or not, and the instant due.

        Believed, it moves the clock on (or back, by more than :data:`REBOOT_S`: a
        reboot); a little back (reordering) leaves the clock where it is.
        """
        if not math.isfinite(stamp_s):
            raise UsageError(f"a vehicle stamp must be finite, got {stamp_s}")
        if not self._plausible(stamp_s):
            self.implausible_stamps += 1
            return Tick(believed=False)
        step_s = self._due(stamp_s, inclusive=False)
        rebooted = stamp_s <= self.t_s - REBOOT_S
        self.t_s = stamp_s if rebooted else max(self.t_s, stamp_s)
        return Tick(believed=True, step_s=step_s)

    def timesync(self, t_s: float) -> float | None:
        """A TIMESYNC request stamped ``t_s`` (the clock is at ``t_s``): the instant due,
        if any. A stamp further than :data:`TIMESYNC_PLAUSIBLE_S` from the sensors' clock
        (or before any sensor) is another clock (a GCS's, a wall clock) and runs nothing."""
        if not abs(t_s - self.t_s) <= TIMESYNC_PLAUSIBLE_S:
            return None
        step_s = self._due(t_s, inclusive=True)
        self.t_s = max(self.t_s, t_s)
        return step_s

    def _plausible(self, stamp_s: float) -> bool:
        """Whether to believe a stamp: one more than STAMP_JUMP_S ahead of the clock is
        believed only if the next stamp is near it too (a board whose clock jumped, or a
        link back after a long cut, goes on from there; one corrupt or forged stamp does
        not). Time going back is a reboot: believed."""
        ahead = stamp_s - self.t_s
        if not math.isfinite(self.t_s) or ahead <= STAMP_JUMP_S:
            self._jump_to_s = None
            return True
        if self._jump_to_s is not None and abs(stamp_s - self._jump_to_s) <= STAMP_JUMP_S:
            self._jump_to_s = None
            return True
        self._jump_to_s = stamp_s
        return False

    def _due(self, t_s: float, inclusive: bool) -> float | None:
        """The latest instant k T the clock has passed that has not run yet, s; None if
        there is none. ``inclusive``: the clock is known to be at ``t_s`` itself, so the
        instant ``t_s`` is due; else only instants strictly before ``t_s`` are. The first
        stamp, and a stamp more than REBOOT_S before the last instant run (a reboot),
        start counting afresh from there: no instant at or before it runs."""
        T = self.dt_s
        slack = INSTANT_SLACK_PERIODS
        if self.next_k is None or t_s < (self.next_k - 1) * T - REBOOT_S:
            self.next_k = math.floor(t_s / T + slack) + 1
        k = math.floor(t_s / T + slack) if inclusive else math.ceil(t_s / T - slack) - 1
        if k < self.next_k:
            return None
        self.next_k = k + 1
        return k * T
