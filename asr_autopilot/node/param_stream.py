"""PARAM_REQUEST_LIST's answer, sent a few values at a time.

Answering a list request with every value at once, in the loop that drives the jets,
let a flood of requests starve the thrusters (issue 20: overrides at 5-7 Hz under 20k
requests/s). As ArduPilot queues its parameter sending, the values go out at
``PARAM_STREAM_HZ`` from the request on; a request while a list is being sent is
coalesced into it (that list reaches everyone on the link, and the requester gets every
value all the same).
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
        self._next: int | None = None
        self._started_s: float | None = None
        self.coalesced = 0
        """Requests that arrived while a list was being sent."""

    @property
    def streaming(self) -> bool:
        """A list is being sent."""
        return self._next is not None

    def request(self) -> None:
        """A PARAM_REQUEST_LIST: start a list, unless one is being sent."""
        if self._next is not None:
            self.coalesced += 1
            return
        self._next, self._started_s = 0, None

    def due(self, now_s: float) -> list[Message]:
        """The values due at wall time ``now_s`` (the first at once)."""
        start = self._next
        if start is None:
            return []
        if self._started_s is None:
            self._started_s = now_s
        count = self._count()
        due = 1 + int((now_s - self._started_s) * PARAM_STREAM_HZ)  # the first at once
        end = min(count, max(start, due))
        self._next = None if end >= count else end
        return [self._value(i) for i in range(start, end)]
