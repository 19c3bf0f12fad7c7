"""RC_CHANNELS_OVERRIDE semantics, as the robot's I/O board applies them.

MAVLink's rules for the 18 channels (common.xml, RC_CHANNELS_OVERRIDE):

* channels 1-8: UINT16_MAX means "ignore this field" (keep what the channel has),
  0 means "release the channel back to the RC radio";
* channels 9-18: 0 or UINT16_MAX mean "ignore this field", UINT16_MAX - 1 means
  "release".

The simulated robot has no RC radio, so a released channel has no override: its
thruster goes to neutral. Any other value is a pulse width: inside the plausible range
it is clamped to the PWM map's [min_us, max_us]; outside it (a corrupt or hostile
value) it is counted and ignored. When no override has arrived for ``timeout_s`` of
simulated time every channel is released (ArduPilot's RC_OVERRIDE_TIME).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from asr_autopilot.mavlink_numbers import RC_OVERRIDE_CHANNELS

UINT16_MAX = 65535


@dataclass
class OverrideStats:
    """Counters of what the override handler did with the fields it saw."""

    accepted: int = 0
    """Messages addressed to us that set or released at least one channel."""
    garbage_fields: int = 0
    """Pulse widths outside the plausible range, ignored."""
    wrong_target: int = 0
    """Messages addressed to another system, dropped."""
    timeouts: int = 0
    """Times the override timeout released every channel."""


class RcOverrides:
    """The override state of the 18 RC channels, driven by simulated time."""

    def __init__(
        self,
        system_id: int,
        neutral_us: int,
        min_us: int,
        max_us: int,
        plausible_min_us: int,
        plausible_max_us: int,
        timeout_s: float,
    ) -> None:
        self.system_id = system_id
        self.neutral_us = neutral_us
        self.min_us = min_us
        self.max_us = max_us
        self.plausible_min_us = plausible_min_us
        self.plausible_max_us = plausible_max_us
        self.timeout_s = timeout_s
        self._value: list[int | None] = [None] * RC_OVERRIDE_CHANNELS  # None = no override
        self._last_s: float | None = None
        self.stats = OverrideStats()

    def handle(self, fields: Mapping[str, int], now_s: float) -> bool:
        """Apply one RC_CHANNELS_OVERRIDE (its fields by name); False if not for us."""
        target = int(fields.get("target_system", 0))
        if target not in (0, self.system_id):
            self.stats.wrong_target += 1
            return False
        changed = False
        for ch in range(1, RC_OVERRIDE_CHANNELS + 1):
            raw = fields.get(f"chan{ch}_raw")
            if raw is None:
                continue
            raw = int(raw)
            if ch <= 8:
                ignore, release = raw == UINT16_MAX, raw == 0
            else:
                ignore, release = raw in (0, UINT16_MAX), raw == UINT16_MAX - 1
            if ignore:
                continue
            if release:
                self._value[ch - 1] = None
                changed = True
            elif self.plausible_min_us <= raw <= self.plausible_max_us:
                self._value[ch - 1] = min(max(raw, self.min_us), self.max_us)
                changed = True
            else:
                self.stats.garbage_fields += 1
        # Any override addressed to us, even one that only says "ignore", shows the
        # sender is alive: it refreshes the timeout, as ArduPilot does.
        self._last_s = now_s
        if changed:
            self.stats.accepted += 1
        return True

    def expire(self, now_s: float) -> bool:
        """Release every channel if the timeout passed; True when that just happened."""
        if self._last_s is None or now_s - self._last_s < self.timeout_s:
            return False
        self._last_s = None
        had_any = any(v is not None for v in self._value)
        self._value = [None] * RC_OVERRIDE_CHANNELS
        if had_any:
            self.stats.timeouts += 1
        return had_any

    @property
    def active(self) -> bool:
        """Some channel is overridden."""
        return any(v is not None for v in self._value)

    def pulse_us(self, channel: int) -> int:
        """Pulse width applied on ``channel`` (1-based): its override, else neutral."""
        value = self._value[channel - 1]
        return self.neutral_us if value is None else value

    def pulses_us(self, channels: Sequence[int]) -> list[int]:
        """Pulse widths applied on ``channels``, in that order."""
        return [self.pulse_us(ch) for ch in channels]
