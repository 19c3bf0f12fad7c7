"""The ground-station side of the autopilot: commands, modes and the parameter protocol.

:class:`GcsProtocol` answers what a ground station sends (COMMAND_LONG / COMMAND_INT,
SET_MODE, PARAM_REQUEST_LIST / READ, PARAM_SET, HEARTBEAT) through the
:class:`Vehicle` operations the node provides, and returns what to send back. Every
command gets one COMMAND_ACK; a refusal also gets a STATUSTEXT saying why.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

from asr_autopilot.io import telemetry
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.telemetry import Message
from asr_autopilot.io.vehicle_messages import number
from asr_autopilot.mavlink_numbers import (
    MavCmd,
    MavResult,
    MessageId,
    ModeFlag,
    RepositionFlag,
    Severity,
)
from asr_autopilot.mission.wire import is_global, xy_from_int
from asr_autopilot.node import standard_modes
from asr_autopilot.node.param_stream import ParamStream
from asr_autopilot.node.streams import Streams
from asr_autopilot.safety.supervisor import CommandOutcome, Health, Mode, Supervisor
from asr_autopilot.settings.params import ParamStore, UnknownParamError

# common.xml MAV_CMD numbers
ARM_FORCE_MAGIC = 21196
REPOSITION_CHANGE_MODE = int(RepositionFlag.CHANGE_MODE)


def addressed_to(fields: dict[str, Any], system_id: int, component_id: int) -> bool:
    """A message with these target fields is for (system_id, component_id): it names it,
    or broadcasts (0); a message without targets is for everyone."""
    system = fields.get("target_system", 0)
    component = fields.get("target_component", 0)
    return system in (0, system_id) and component in (0, component_id)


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


class GcsProtocol:
    """Commands and parameters from the ground station."""

    def __init__(
        self,
        supervisor: Supervisor,
        params: ParamStore,
        streams: Streams,
        vehicle: Vehicle,
        system_id: int,
        component_id: int,
        uid: int,
    ) -> None:
        self.supervisor = supervisor
        self.params = params
        self.streams = streams
        self.vehicle = vehicle
        self.system_id = system_id
        self.component_id = component_id
        self.uid = uid
        self.ignored = 0
        """Messages not for us or not understood."""
        self._commands: dict[int, Callable[[dict[str, float]], tuple[int, list[Message]]]] = {
            MavCmd.COMPONENT_ARM_DISARM: self._arm_disarm,
            MavCmd.DO_SET_MODE: self._do_set_mode,
            MavCmd.MISSION_START: self._mission_start,
            MavCmd.DO_SET_MISSION_CURRENT: self._set_mission_current,
            MavCmd.REQUEST_MESSAGE: self._request_message,
            MavCmd.SET_MESSAGE_INTERVAL: self._set_message_interval,
            MavCmd.REQUEST_AUTOPILOT_CAPABILITIES: lambda _p: self._send_message(
                MessageId.AUTOPILOT_VERSION
            ),
            MavCmd.GET_HOME_POSITION: lambda _p: self._send_message(MessageId.HOME_POSITION),
            MavCmd.DO_SET_STANDARD_MODE: self._set_standard_mode,
            MavCmd.DO_PAUSE_CONTINUE: self._pause_continue,
            MavCmd.DO_REPOSITION: self._reposition,
            MavCmd.NAV_RETURN_TO_LAUNCH: lambda _p: self._select(Mode.RTL),
        }
        self.param_list = ParamStream(lambda: len(self.params), self._value)
        """The parameter list being sent (see :mod:`.param_stream`)."""
        self._paused: Mode | None = None
        """The mode a MAV_CMD_DO_PAUSE_CONTINUE pause left for HOLD (resumed by continue)."""
        self._handlers: dict[str, Callable[[Incoming], list[Message]]] = {
            "COMMAND_LONG": self._command,
            "COMMAND_INT": self._command,
            "SET_MODE": self._set_mode_message,
            "PARAM_REQUEST_LIST": self._param_list,
            "PARAM_REQUEST_READ": self._param_read,
            "PARAM_SET": self._param_set,
        }

    # --------------------------------------------------------------- dispatch
    def handle(self, msg: Incoming) -> list[Message]:
        """The answer to ``msg`` (possibly nothing)."""
        handler = self._handlers.get(msg.type)
        if handler is None:
            return []
        if not self._for_us(msg.fields):
            self.ignored += 1
            return []
        return handler(msg)

    def _for_us(self, f: dict[str, Any]) -> bool:
        return addressed_to(f, self.system_id, self.component_id)

    # --------------------------------------------------------------- commands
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

    def _outcome(self, outcome: CommandOutcome) -> tuple[int, list[Message]]:
        severity = Severity.INFO if outcome.result is MavResult.ACCEPTED else Severity.WARNING
        return int(outcome.result), [telemetry.statustext(severity, outcome.message)]

    def _arm_disarm(self, p: dict[str, float]) -> tuple[int, list[Message]]:
        health = self.vehicle.health()
        if p["p1"] == 1.0:
            return self._outcome(self.supervisor.arm(health))
        if p["p1"] == 0.0:
            force = p["p2"] == ARM_FORCE_MAGIC
            return self._outcome(self.supervisor.disarm(health, force=force))
        return int(MavResult.DENIED), [
            telemetry.statustext(Severity.WARNING, "Arm/disarm: param1 must be 0 or 1")
        ]

    def _select(
        self, mode: Mode | None, unknown: MavResult = MavResult.DENIED
    ) -> tuple[int, list[Message]]:
        """Select ``mode``; None (a mode we do not have) is answered with ``unknown``."""
        if mode is None:
            return int(unknown), [
                telemetry.statustext(Severity.WARNING, "Unknown mode: see AVAILABLE_MODES")
            ]
        outcome = self.supervisor.set_mode(
            mode, self.vehicle.health(), self.vehicle.mission_available()
        )
        result, messages = self._outcome(outcome)
        if outcome.result is MavResult.ACCEPTED:
            self._paused = None
            messages.append(self._current_mode())
        return result, messages

    def _current_mode(self) -> Message:
        s = self.supervisor
        return standard_modes.current_mode(s.mode, s.mode_before_failsafe)

    def _custom_mode(self, base: float, custom: float) -> tuple[int, list[Message]]:
        """MAV_CMD_DO_SET_MODE and SET_MODE: our custom numbers, or PX4's encoding."""
        if not (math.isfinite(base) and int(base) & ModeFlag.CUSTOM_MODE_ENABLED):
            return int(MavResult.DENIED), [
                telemetry.statustext(Severity.WARNING, "Set mode: use custom modes (base_mode 1)")
            ]
        if not (math.isfinite(custom) and custom == int(custom) and custom >= 0):
            return self._select(None)
        number = int(custom)
        if standard_modes.is_px4_encoded(number):  # a library made for PX4
            return self._select(standard_modes.mode_of_px4(number), MavResult.FAILED)
        return self._select(Mode.from_custom_mode(number))

    def _do_set_mode(self, p: dict[str, float]) -> tuple[int, list[Message]]:
        return self._custom_mode(p["p1"], p["p2"])

    def _set_standard_mode(self, p: dict[str, float]) -> tuple[int, list[Message]]:
        """MAV_CMD_DO_SET_STANDARD_MODE: one we do not fly is FAILED, as the spec asks."""
        mode = standard_modes.mode_of_standard(p["p1"]) if math.isfinite(p["p1"]) else None
        return self._select(mode, MavResult.FAILED)

    def _pause_continue(self, p: dict[str, float]) -> tuple[int, list[Message]]:
        """MAV_CMD_DO_PAUSE_CONTINUE: param1 0 holds the pose (the mission keeps its
        place), 1 goes back to the mode paused."""
        s = self.supervisor
        if p["p1"] == 0.0:
            if s.mode not in (Mode.MISSION, Mode.GUIDED, Mode.RTL, Mode.TRACK):
                return int(MavResult.DENIED), [
                    telemetry.statustext(
                        Severity.WARNING, f"Pause: nothing to pause in {s.mode.name}"
                    )
                ]
            paused = s.mode
            result, messages = self._select(Mode.HOLD)
            if result == int(MavResult.ACCEPTED):
                self._paused = paused
            return result, messages
        if p["p1"] == 1.0:
            if self._paused is None or s.mode is not Mode.HOLD:
                return int(MavResult.DENIED), [
                    telemetry.statustext(Severity.WARNING, "Continue: nothing paused")
                ]
            return self._select(self._paused)
        return int(MavResult.DENIED), [
            telemetry.statustext(Severity.WARNING, "Pause/continue: param1 must be 0 or 1")
        ]

    def _reposition(self, p: dict[str, float]) -> tuple[int, list[Message]]:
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
        result, messages = self._outcome(self.vehicle.reposition(*lat_lon))
        if result == int(MavResult.ACCEPTED):
            self._paused = None
            messages.append(self._current_mode())
        return result, messages

    def _mission_start(self, p: dict[str, float]) -> tuple[int, list[Message]]:
        """param1 first item (0: from where it is, or from the start once it has ended);
        param2 last item: only 0 (to the end) is supported."""
        first, last = p["p1"], p["p2"]
        if not (math.isfinite(first) and first == int(first) and first >= 0) or last != 0:
            return int(MavResult.DENIED), [
                telemetry.statustext(
                    Severity.WARNING, "Mission start: only param1 first item, param2 0"
                )
            ]
        result, messages = self._select(Mode.MISSION)
        if result == int(MavResult.ACCEPTED) and not self.vehicle.begin_mission(int(first)):
            return int(MavResult.DENIED), [
                telemetry.statustext(Severity.WARNING, f"Mission start: no item {first:g}")
            ]
        return result, messages

    def _set_mission_current(self, p: dict[str, float]) -> tuple[int, list[Message]]:
        seq = p["p1"]
        if math.isfinite(seq) and seq == int(seq) and self.vehicle.set_mission_current(int(seq)):
            return int(MavResult.ACCEPTED), []
        return int(MavResult.DENIED), [
            telemetry.statustext(Severity.WARNING, f"Set mission current: no item {seq:g}")
        ]

    def _set_mode_message(self, msg: Incoming) -> list[Message]:
        f = msg.fields
        _result, extra = self._custom_mode(number(f.get("base_mode")), number(f.get("custom_mode")))
        return extra

    def _send_message(self, message_id: float, index: float = 0.0) -> tuple[int, list[Message]]:
        if message_id == MessageId.AUTOPILOT_VERSION:
            return int(MavResult.ACCEPTED), [telemetry.autopilot_version(self.uid)]
        if message_id == MessageId.AVAILABLE_MODES:  # param2: the 1-based index, 0 for all
            ok = math.isfinite(index) and index == int(index)
            modes = standard_modes.available_modes(int(index)) if ok else None
            return (int(MavResult.ACCEPTED), modes) if modes else (int(MavResult.DENIED), [])
        if message_id == MessageId.CURRENT_MODE:
            return int(MavResult.ACCEPTED), [self._current_mode()]
        name = (
            "heartbeat" if message_id == MessageId.HEARTBEAT else self.streams.name_of(message_id)
        )
        if name is None:
            return int(MavResult.DENIED), []
        message = self.vehicle.message(name)
        if message is None:  # e.g. HOME_POSITION before home is known
            return int(MavResult.TEMPORARILY_REJECTED), []
        return int(MavResult.ACCEPTED), [message]

    def _request_message(self, p: dict[str, float]) -> tuple[int, list[Message]]:
        return self._send_message(p["p1"], p["p2"])

    def _set_message_interval(self, p: dict[str, float]) -> tuple[int, list[Message]]:
        name = self.streams.name_of(p["p1"])
        if name is None or not self.streams.set_interval_us(name, p["p2"]):
            return int(MavResult.DENIED), []
        return int(MavResult.ACCEPTED), []

    # ------------------------------------------------------------- parameters
    def _value(self, index: int) -> Message:
        name, value, kind = self.params.get_by_index(index)
        return telemetry.param_value(name, value, kind, len(self.params), index)

    def _param_list(self, _msg: Incoming) -> list[Message]:
        """PARAM_REQUEST_LIST: streamed by :attr:`param_list`, not sent at once."""
        self.param_list.request()
        return []

    def _param_read(self, msg: Incoming) -> list[Message]:
        f = msg.fields
        index = int(f.get("param_index", -1))
        try:
            if index < 0:
                index = self.params.index(str(f.get("param_id", "")))
            return [self._value(index)]
        except UnknownParamError:
            self.ignored += 1
            return []

    def _param_set(self, msg: Incoming) -> list[Message]:
        f = msg.fields
        name = str(f.get("param_id", ""))
        result = self.params.set(name, number(f.get("param_value")))
        if name not in self.params:
            return [telemetry.statustext(Severity.WARNING, result.message)]
        out = [self._value(self.params.index(name))]
        if not result.accepted:
            out.append(telemetry.statustext(Severity.WARNING, result.message))
        return out
