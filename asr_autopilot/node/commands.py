"""The command service on the GCS link: COMMAND_LONG and COMMAND_INT, by command.

:class:`CommandService` answers each command of its table (arm and disarm, "go here",
mission start and current item, message requests and intervals, and the commands that
select a mode, which it hands to :class:`~.modes.ModeService`) through the
:class:`Vehicle` operations the node provides. Every command gets one COMMAND_ACK; a
refusal also gets a STATUSTEXT saying why.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

from asr_autopilot.io import telemetry
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.telemetry import Message
from asr_autopilot.io.vehicle_messages import number
from asr_autopilot.mavlink_numbers import (
    MavCmd,
    MavResult,
    MessageId,
    RepositionFlag,
    Severity,
)
from asr_autopilot.mission.wire import is_global, xy_from_int
from asr_autopilot.node import standard_modes
from asr_autopilot.node.modes import Answer, ModeService, outcome_answer
from asr_autopilot.node.streams import Streams
from asr_autopilot.safety.supervisor import CommandOutcome, Health, Mode, Supervisor

# common.xml MAV_CMD numbers
ARM_FORCE_MAGIC = 21196
REPOSITION_CHANGE_MODE = int(RepositionFlag.CHANGE_MODE)


class Vehicle(Protocol):
    """What the protocol needs of the running node."""

    def health(self) -> Health:
        """A health snapshot at the latest vehicle time."""

    def mission_available(self) -> bool:
        """A mission is loaded, so MISSION can be selected."""

    def set_mission_current(self, seq: int) -> bool:
        """Make item ``seq`` the current one; False if the mission has no such item."""

    def begin_mission(self, first_item: int) -> bool:
        """MAV_CMD_MISSION_START, MISSION selected: fly from ``first_item`` (0: go on, or
        start an ended mission from its start); False if there is no such item."""

    def reposition(self, lat_deg: float, lon_deg: float) -> CommandOutcome:
        """Fly to (lat, lon) in GUIDED and hold there, or say why not."""
        ...

    def message(self, name: str) -> Message | None:
        """The current value of a telemetry message (None: not available yet)."""


class CommandService:
    """COMMAND_LONG / COMMAND_INT: one handler per command number."""

    def __init__(
        self,
        supervisor: Supervisor,
        modes: ModeService,
        streams: Streams,
        vehicle: Vehicle,
        uid: int,
    ) -> None:
        self.supervisor = supervisor
        self.modes = modes
        self.streams = streams
        self.vehicle = vehicle
        self.uid = uid
        self._commands: dict[int, Callable[[dict[str, float]], Answer]] = {
            MavCmd.COMPONENT_ARM_DISARM: self._arm_disarm,
            MavCmd.DO_SET_MODE: modes.do_set_mode,
            MavCmd.MISSION_START: self._mission_start,
            MavCmd.DO_SET_MISSION_CURRENT: self._set_mission_current,
            MavCmd.REQUEST_MESSAGE: self._request_message,
            MavCmd.SET_MESSAGE_INTERVAL: self._set_message_interval,
            MavCmd.REQUEST_AUTOPILOT_CAPABILITIES: lambda _p: self._send_message(
                MessageId.AUTOPILOT_VERSION
            ),
            MavCmd.GET_HOME_POSITION: lambda _p: self._send_message(MessageId.HOME_POSITION),
            MavCmd.DO_SET_STANDARD_MODE: modes.set_standard_mode,
            MavCmd.DO_PAUSE_CONTINUE: modes.pause_continue,
            MavCmd.DO_REPOSITION: self._reposition,
            MavCmd.NAV_RETURN_TO_LAUNCH: lambda _p: modes.select(Mode.RTL),
        }
        self.handlers: dict[str, Callable[[Incoming], list[Message]]] = {
            "COMMAND_LONG": self._command,
            "COMMAND_INT": self._command,
        }
        """The answer to each message type served."""

    def _command(self, msg: Incoming) -> list[Message]:
        f = msg.fields
        command = int(f.get("command", -1))
        params = {f"p{i}": number(f.get(f"param{i}")) for i in range(1, 8)}
        if msg.type == "COMMAND_INT":  # x, y are integers (degE7 in a global frame), z a float
            params["p5"], params["p6"] = number(f.get("x")), number(f.get("y"))
            params["p7"] = number(f.get("z"))
            params["frame"] = number(f.get("frame"))
        handler = self._commands.get(command)
        extra: list[Message] = []
        if handler is None:
            result = int(MavResult.UNSUPPORTED)
        else:
            result, extra = handler(params)
        ack = telemetry.command_ack(command, result, msg.src_system, msg.src_component)
        return [ack, *extra]

    def _arm_disarm(self, p: dict[str, float]) -> Answer:
        health = self.vehicle.health()
        if p["p1"] == 1.0:
            return outcome_answer(self.supervisor.arm(health))
        if p["p1"] == 0.0:
            force = p["p2"] == ARM_FORCE_MAGIC
            return outcome_answer(self.supervisor.disarm(health, force=force))
        return int(MavResult.DENIED), [
            telemetry.statustext(Severity.WARNING, "Arm/disarm: param1 must be 0 or 1")
        ]

    def _reposition(self, p: dict[str, float]) -> Answer:
        """MAV_CMD_DO_REPOSITION ("go here"): to (param5, param6) in GUIDED, then hold.
        COMMAND_INT carries degE7 in a global frame; COMMAND_LONG degrees. param2 bit 0
        (MAV_DO_REPOSITION_FLAGS_CHANGE_MODE) lets it select GUIDED; without it the
        robot must be in GUIDED already."""
        frame = p.get("frame")
        if frame is not None and not is_global(frame):
            return int(MavResult.DENIED), [
                telemetry.statustext(Severity.WARNING, "Go here: want a global frame")
            ]
        flags = p["p2"] if math.isfinite(p["p2"]) else 0.0
        if not int(flags) & REPOSITION_CHANGE_MODE and self.supervisor.mode is not Mode.GUIDED:
            return int(MavResult.DENIED), [
                telemetry.statustext(Severity.WARNING, "Go here: not in GUIDED (param2 bit 0)")
            ]
        lat_lon = (p["p5"], p["p6"])
        if frame is not None:
            lat_lon = (xy_from_int(p["p5"], int(frame)), xy_from_int(p["p6"], int(frame)))
        result, messages = outcome_answer(self.vehicle.reposition(*lat_lon))
        if result == int(MavResult.ACCEPTED):
            messages.append(self.modes.selected())
        return result, messages

    def _mission_start(self, p: dict[str, float]) -> Answer:
        """param1 first item (0: from where it is, or from the start once it has ended);
        param2 last item: only 0 (to the end) is supported."""
        first, last = p["p1"], p["p2"]
        if not (math.isfinite(first) and first == int(first) and first >= 0) or last != 0:
            return int(MavResult.DENIED), [
                telemetry.statustext(
                    Severity.WARNING, "Mission start: only param1 first item, param2 0"
                )
            ]
        result, messages = self.modes.select(Mode.MISSION)
        if result == int(MavResult.ACCEPTED) and not self.vehicle.begin_mission(int(first)):
            return int(MavResult.DENIED), [
                telemetry.statustext(Severity.WARNING, f"Mission start: no item {first:g}")
            ]
        return result, messages

    def _set_mission_current(self, p: dict[str, float]) -> Answer:
        seq = p["p1"]
        if math.isfinite(seq) and seq == int(seq) and self.vehicle.set_mission_current(int(seq)):
            return int(MavResult.ACCEPTED), []
        return int(MavResult.DENIED), [
            telemetry.statustext(Severity.WARNING, f"Set mission current: no item {seq:g}")
        ]

    def _send_message(self, message_id: float, index: float = 0.0) -> Answer:
        if message_id == MessageId.AUTOPILOT_VERSION:
            return int(MavResult.ACCEPTED), [telemetry.autopilot_version(self.uid)]
        if message_id == MessageId.AVAILABLE_MODES:  # param2: the 1-based index, 0 for all
            ok = math.isfinite(index) and index == int(index)
            modes = standard_modes.available_modes(int(index)) if ok else None
            return (int(MavResult.ACCEPTED), modes) if modes else (int(MavResult.DENIED), [])
        if message_id == MessageId.CURRENT_MODE:
            return int(MavResult.ACCEPTED), [self.modes.current_mode()]
        name = (
            "heartbeat" if message_id == MessageId.HEARTBEAT else self.streams.name_of(message_id)
        )
        if name is None:
            return int(MavResult.DENIED), []
        message = self.vehicle.message(name)
        if message is None:  # e.g. HOME_POSITION before home is known
            return int(MavResult.TEMPORARILY_REJECTED), []
        return int(MavResult.ACCEPTED), [message]

    def _request_message(self, p: dict[str, float]) -> Answer:
        return self._send_message(p["p1"], p["p2"])

    def _set_message_interval(self, p: dict[str, float]) -> Answer:
        name = self.streams.name_of(p["p1"])
        if name is None or not self.streams.set_interval_us(name, p["p2"]):
            return int(MavResult.DENIED), []
        return int(MavResult.ACCEPTED), []
