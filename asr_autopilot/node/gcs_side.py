"""The ground-station side of the node's loop: the GCS link's messages in and out.

:class:`GcsSide` hands each message of the GCS link to the part that answers it (the
mission protocol, or :class:`~.gcs.GcsProtocol` for commands and parameters) and sends
what they answer. Everything the node sends the ground station goes through
:meth:`GcsSide.send`, so the Rerun recording's event log holds the same STATUSTEXTs
and mission items reached that the operator saw. It also tells the operator what the
signed links refused, and when the ground station was last heard (its heartbeat
failsafe).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from asr_autopilot.io import telemetry
from asr_autopilot.io.links import Link
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.telemetry import Message
from asr_autopilot.mavlink_numbers import MavType, Severity
from asr_autopilot.node.gcs import GcsProtocol
from asr_autopilot.node.manual import ManualControl
from asr_autopilot.node.missions import Missions
from asr_autopilot.node.refusals import RefusalReporter

if TYPE_CHECKING:  # only the telemetry layer imports rerun, and only when recording
    from asr_autopilot.io.recording import Recording

FloatArray = npt.NDArray[np.float64]

log = logging.getLogger("asr_autopilot")

#: Shortest wall time between two waits on the GCS link: a flood keeps its socket
#: readable, and waking for every datagram would spin the loop (the vehicle's messages
#: still wake it at once, and each wake reads the GCS link too).
GCS_POLL_S = 0.005


class GcsSide:
    """The GCS link's messages to the protocols, and everything sent to the GCS."""

    def __init__(
        self,
        link: Link,
        protocol: GcsProtocol,
        missions: Missions,
        wall_clock: Callable[[], float],
        recording: Recording | None = None,
        manual: ManualControl | None = None,
    ) -> None:
        self.link = link
        self.protocol = protocol
        self.missions = missions
        self.wall_clock = wall_clock
        self.recording = recording
        self.manual = manual
        """MANUAL's joystick (None: MANUAL_CONTROL is ignored)."""
        self.heard_s: float | None = None
        """Wall time of the last HEARTBEAT from a ground station (None: never)."""
        self.pilot_system: int | None = None
        """System id of the ground station whose heartbeat is followed (the last heard)."""
        self.refusals = RefusalReporter()
        self._read_s = -math.inf
        """Wall time the link was last read."""

    def serve(self) -> None:
        """Read the link and answer what came (its flood guard decides how much)."""
        self._read_s = self.wall_clock()
        for msg in self.link.receive():
            self.handle(msg)

    def wait_plan(self, now_s: float, timeout_s: float) -> tuple[bool, float]:
        """Whether the loop's next wait watches this link, and for how long it may
        wait: not within ``GCS_POLL_S`` of the last read (then until that has passed),
        and no longer than ``GCS_POLL_S`` while work waits (:attr:`busy`)."""
        due_s = self._read_s + GCS_POLL_S
        if now_s < due_s:
            return False, min(timeout_s, due_s - now_s)
        return True, min(timeout_s, GCS_POLL_S) if self.busy else timeout_s

    def heartbeat_age_s(self, now_s: float) -> float | None:
        """Wall time since a ground station's last HEARTBEAT, s (None: never heard)."""
        return None if self.heard_s is None else now_s - self.heard_s

    def handle(self, msg: Incoming) -> None:
        """One message from the GCS link, answered."""
        if msg.type == "HEARTBEAT":
            if int(msg.fields.get("type", -1)) == MavType.GCS:
                self.heard_s = self.wall_clock()
                self.pilot_system = msg.src_system
            return
        if msg.type == "MANUAL_CONTROL":
            if self.manual is not None:
                now = self.wall_clock()
                text = self.manual.accept(msg.fields, msg.src_system, self.pilot_system, now)
                if text is not None:
                    self.status(Severity.INFO, text)
            return
        if msg.type == "SETUP_SIGNING":  # a key sent in the clear is not taken
            self.status(Severity.WARNING, "SETUP_SIGNING ignored: key is set in its file")
            return
        if msg.type.startswith("MISSION_"):
            for message in self.missions.handle(msg, self.wall_clock()):
                self.send(message)
            return
        for message in self.protocol.handle(msg):
            self.send(message)

    def manual_wrench(self) -> FloatArray:
        """MANUAL's wrench now (zero once the joystick is silent, with a STATUSTEXT)."""
        if self.manual is None:
            return np.zeros(2)
        tau, text = self.manual.wrench(self.wall_clock())
        if text is not None:
            self.status(Severity.WARNING, text)
        return tau

    def poll(self, now_s: float) -> None:
        """The wall-clock duties: the mission transfers' (retries, timeouts) and the
        parameter list being sent."""
        for message in self.missions.poll(now_s):
            self.send(message)
        for message in self.protocol.param_list.due(now_s):
            self.send(message)

    @property
    def busy(self) -> bool:
        """Work waits that no new message will wake the loop for: a parameter list
        being sent, or messages queued by the link's flood guard."""
        return self.protocol.param_list.streaming or self.link.backlog > 0

    def send(self, message: Message) -> None:
        """``message`` to the ground station; its events into the recording too."""
        name, fields = message
        self.link.send(name, **fields)
        if self.recording is not None:
            if name == "statustext":
                self.recording.text(fields["severity"], fields["text"])
            elif name == "mission_item_reached":
                self.recording.text(int(Severity.INFO), f"mission item {fields['seq']} reached")

    def status(self, severity: int, text: str) -> None:
        """A STATUSTEXT to the operator."""
        self.send(telemetry.statustext(severity, text))

    def report_refusals(self, links: Sequence[Link], now_s: float) -> None:
        """STATUSTEXT and log what the signed links refused since the last report."""
        for link in links:
            if link.signing is None:
                continue
            refusals = self.refusals.check(link.name, link.stats, now_s)
            if refusals is None:
                continue
            log.warning("%s", refusals.log_line())
            for text in refusals.status_texts():
                self.status(Severity.WARNING, text)
