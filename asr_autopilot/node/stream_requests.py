"""Which sensor streams to ask the board for, at what rate (SET_MESSAGE_INTERVAL).

A board that already streams a message at its own rate (ArduSub's SRn_* groups, a
SITL profile) is not necessarily streaming it at the rate the estimator was set up
for. :class:`StreamRequests` counts the arrivals of every wanted stream on the wall
clock and asks again for a stream that is missing, or whose rate over the last window
is off the wanted one by more than ``tolerance`` (a factor), at most once per
``period_s``. Pure: it is told the times.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field


@dataclass
class StreamRequests:
    """Arrival counting and re-requests for the streams in ``wanted`` (name -> Hz)."""

    wanted: dict[str, float]
    period_s: float
    """Shortest time between two requests for one stream, and the counting window."""
    tolerance: float = 1.5
    """A rate within [wanted / tolerance, wanted * tolerance] is accepted."""
    _arrivals: dict[str, deque[float]] = field(default_factory=dict)
    _asked: dict[str, float] = field(default_factory=dict)
    _since: float | None = None

    def heard(self, name: str, now_s: float) -> None:
        """One message of ``name`` arrived at ``now_s``."""
        if name in self.wanted:
            times = self._arrivals.setdefault(name, deque())
            times.append(now_s)
            while times and now_s - times[0] > self.period_s:
                times.popleft()

    def due(self, now_s: float) -> list[tuple[str, float]]:
        """(name, Hz) of the streams to ask for now; each is then not asked again for
        ``period_s``."""
        if self._since is None:
            self._since = now_s
        out = []
        for name, hz in self.wanted.items():
            if hz <= 0.0:
                continue  # not wanted at all
            if now_s - self._asked.get(name, -float("inf")) < self.period_s:
                continue
            if self._fine(name, hz, now_s):
                continue
            self._asked[name] = now_s
            out.append((name, hz))
        return out

    def rate_hz(self, name: str, now_s: float) -> float:
        """Arrivals of ``name`` over the last ``period_s``, per second."""
        times = self._arrivals.get(name, deque())
        recent = sum(1 for t in times if now_s - t <= self.period_s)
        return recent / self.period_s

    def _fine(self, name: str, hz: float, now_s: float) -> bool:
        times = self._arrivals.get(name)
        if not times or now_s - times[-1] >= self.period_s:
            return False  # missing
        assert self._since is not None
        if (
            now_s - self._since < self.period_s
            or now_s - self._asked.get(name, -1e18) < 2 * self.period_s
        ):
            return True  # too early to judge a rate (or to judge our last request)
        rate = self.rate_hz(name, now_s)
        return hz / self.tolerance <= rate <= hz * self.tolerance
