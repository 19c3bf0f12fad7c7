"""PARAM_REQUEST_LIST's answer, sent a few values at a time.

Answering a list request with every value at once, in the loop that drives the jets,
let a flood of requests starve the thrusters (issue 20: overrides at 5-7 Hz under 20k
requests/s). As ArduPilot queues its parameter sending, the values go out at
``PARAM_STREAM_HZ`` from the request on; a request while a list is being sent is
coalesced into it: the list goes on, and then round from the first value to where the
request came, so the requester gets every value (and everyone on the link hears it).
"""

from __future__ import annotations

from collections.abc import Callable

from asr_autopilot.io.telemetry import Message

#: PARAM_VALUEs a second while a parameter list is sent (69 parameters: 0.17 s).
PARAM_STREAM_HZ = 400.0


class ParamStream:
    """The parameter list being sent, if any."""

    def __init__(self, count: Callable[[], int], value: Callable[[int], Message]) -> None:
        """``count()``: how many parameters; ``value(i)``: the PARAM_VALUE of the i-th."""
        self._count = count
        self._value = value
        self._next = 0
        """The index of the next value to send."""
        self._left = 0
        """Values still to send (0: no list is being sent)."""
        self._started_s: float | None = None
        self._sent = 0
        """Values sent since ``_started_s``."""
        self.coalesced = 0
        """Requests that arrived while a list was being sent."""

    @property
    def streaming(self) -> bool:
        """A list is being sent."""
        return self._left > 0

    def request(self) -> None:
        """A PARAM_REQUEST_LIST: a whole list from the next value on (a new list starts
        at the first value)."""
        if self._left > 0:
            self.coalesced += 1
        else:
            self._next, self._started_s, self._sent = 0, None, 0
        self._left = self._count()

    def due(self, now_s: float) -> list[Message]:
        """The values due at wall time ``now_s`` (the first at once)."""
        count = self._count()
        if self._left <= 0 or count == 0:
            self._left = 0
            return []
        if self._started_s is None:
            self._started_s = now_s
        due = 1 + int((now_s - self._started_s) * PARAM_STREAM_HZ) - self._sent
        n = max(0, min(self._left, due))
        out = [self._value((self._next + k) % count) for k in range(n)]
        self._next = (self._next + n) % count
        self._left -= n
        self._sent += n
        return out
