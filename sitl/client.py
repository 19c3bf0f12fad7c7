"""A minimal peer of asr-sitl: sends overrides, answers the lockstep handshake.

The reference implementation of the handshake described in :mod:`sitl.server`, used by
the tests and by ``tools/benchmarks/system/bench_sitl.py``; the autopilot implements
the same contract.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from asr_autopilot.errors import AsrError
from asr_autopilot.io.mavlink_io import Inbox, MavlinkEndpoint
from asr_autopilot.mavlink_numbers import MavAutopilot, MavState, MavType

UINT16_MAX = 65535


def override_fields(target_system: int, pulses_us: Sequence[int]) -> dict[str, int]:
    """RC_CHANNELS_OVERRIDE fields: ``pulses_us`` on channels 1.., the rest ignored."""
    fields = {"target_system": target_system, "target_component": 0}
    for ch in range(1, 19):
        ignore = UINT16_MAX if ch <= 8 else 0
        fields[f"chan{ch}_raw"] = pulses_us[ch - 1] if ch <= len(pulses_us) else ignore
    return fields


Received = Inbox
"""Messages the client kept, by type, in arrival order."""


class SitlGoneError(AsrError, RuntimeError):
    """The SITL stopped answering the lockstep."""


class SitlClient:
    """Talks to one asr-sitl over ``udpout:127.0.0.1:PORT``."""

    def __init__(
        self, url: str, system_id: int = 255, component_id: int = 190, target_system: int = 1
    ) -> None:
        self.link = MavlinkEndpoint(url, system_id=system_id, component_id=component_id)
        self.target_system = target_system
        self.sim_time_ns = 0
        self.alive: Callable[[], bool] = lambda: True
        """Asked when the SITL is silent: False ends a lockstep run with an error."""

    def hello(self) -> None:
        """Send a HEARTBEAT so the SITL learns where we are."""
        self.link.send(
            "heartbeat",
            type=MavType.GCS,
            autopilot=MavAutopilot.INVALID,
            base_mode=0,
            custom_mode=0,
            system_status=MavState.ACTIVE,
        )

    def connect(self, timeout_s: float = 30.0) -> Received:
        """Say hello until the SITL answers (it may still be starting); its first messages."""
        deadline = time.monotonic() + timeout_s
        got = Received()
        while not got.by_type:
            if time.monotonic() > deadline:
                raise TimeoutError(f"no answer from the SITL within {timeout_s} s")
            self.hello()
            self.collect(0.2, got)
        return got

    def override(self, pulses_us: Sequence[int]) -> None:
        """Send RC_CHANNELS_OVERRIDE with ``pulses_us`` on channels 1..n."""
        self.link.send("rc_channels_override", **override_fields(self.target_system, pulses_us))

    def collect(self, seconds: float, keep: Received | None = None) -> Received:
        """Receive for ``seconds`` of wall time (real-time mode)."""
        keep = keep or Received()
        deadline = time.monotonic() + seconds
        while (remaining := deadline - time.monotonic()) > 0:
            if self.link.wait(min(remaining, 0.05)):
                for msg in self.link.receive():
                    keep.add(msg)
        return keep

    def lockstep(
        self,
        until_s: float,
        pulses_at: Callable[[float], Sequence[int]],
        keep: Received | None = None,
        wall_timeout_s: float = 60.0,
        keep_types: frozenset[str] | None = None,
        send_override: Callable[[float], bool] | None = None,
        before_echo: Callable[[float], None] | None = None,
    ) -> Received:
        """Answer every handshake until simulated time ``until_s``.

        Before echoing the SITL's TIMESYNC for time t it sends the override
        ``pulses_at(t)``, which the SITL applies from its next step on, unless
        ``send_override(t)`` says not to (the echo is always sent); ``before_echo(t)``
        runs between the two, for tests that send more in the same frame.
        """
        keep = keep or Received()
        deadline = time.monotonic() + wall_timeout_s
        while self.sim_time_ns < round(until_s * 1e9):
            if time.monotonic() > deadline:
                raise TimeoutError(f"no lockstep progress past {self.sim_time_ns / 1e9:.3f} s")
            if not self.link.wait(0.5, spin_s=0.002):
                if not self.alive():
                    raise SitlGoneError("the SITL is gone")
                self.hello()  # the SITL may not know us yet
                continue
            for msg in self.link.receive():
                if keep_types is None or msg.type in keep_types:
                    keep.add(msg)
                if msg.type == "TIMESYNC" and int(msg.fields["tc1"]) == 0:
                    ts1 = int(msg.fields["ts1"])
                    self.sim_time_ns = ts1
                    t = ts1 / 1e9
                    with self.link.batch():
                        if send_override is None or send_override(t):
                            self.override(pulses_at(t))
                        if before_echo is not None:
                            before_echo(t)
                        self.link.send("timesync", tc1=1, ts1=ts1)
        return keep

    def close(self) -> None:
        self.link.close()
