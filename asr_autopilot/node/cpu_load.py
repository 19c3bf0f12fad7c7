"""The autopilot's CPU load as SYS_STATUS reports it (``load``, permille of one core).

Load is the process's CPU time over the wall time that passed, averaged over at least
:data:`LOAD_WINDOW_S`: measured between two telemetry messages a few milliseconds apart
it would only say whether a control step happened to fall between them. Pure: it is
told both times (the node passes ``time.process_time()`` and its wall clock).
"""

from __future__ import annotations

#: The shortest wall time a load is measured over, s (SYS_STATUS goes out at 1-10 Hz).
LOAD_WINDOW_S = 0.5


class CpuLoad:
    """Load in permille, refreshed when more than LOAD_WINDOW_S of wall time has passed."""

    def __init__(self, cpu_s: float, wall_s: float) -> None:
        self._since = (cpu_s, wall_s)
        self.permille = 0
        """The load over the last whole window, permille (0 until one has passed)."""

    def update(self, cpu_s: float, wall_s: float) -> int:
        """The load at process CPU time ``cpu_s`` and wall time ``wall_s``, permille."""
        cpu0_s, wall0_s = self._since
        if wall_s - wall0_s > LOAD_WINDOW_S:
            self.permille = round(1000.0 * (cpu_s - cpu0_s) / (wall_s - wall0_s))
            self._since = (cpu_s, wall_s)
        return self.permille
